"""Fixture C (issue 5, acceptance 3): OpenSim 4.6 InverseDynamicsTool on the
IK result of gen_ik.py, with the trial's ground reaction forces, and the
filtered kinematics the tool used (so a comparison can use identical q, u,
udot).

Writes tests/fixtures/opensim/id/ (formats in scripts/opensim/README.md).
"""
import json
import os
import shutil
import tempfile

import numpy as np

from common import FIXTURES, filtered_splines, read_sto, write_table, LOCKED, TRIAL_DIR, fmt, osim, stripped_model_path

CUTOFF_HZ = 6.0
TRIAL = "overground_17"
# Pure multibody inverse dynamics: no muscle, ligament or spring forces.
DISABLED_FORCES = ["Millard2012EquilibriumMuscle", "Blankevoort1991Ligament",
                   "SpringGeneralizedForce"]


def main():
    out_dir = os.path.join(FIXTURES, "id")
    os.makedirs(out_dir, exist_ok=True)
    tmp = tempfile.mkdtemp(prefix="genu_id_")
    model_path, removed = stripped_model_path(tmp, lock=LOCKED, disable=DISABLED_FORCES)
    mot = os.path.join(FIXTURES, "ik", TRIAL + "_ik.mot")
    loads = os.path.join(TRIAL_DIR, TRIAL + "_ext_loads.xml")

    tool = osim.InverseDynamicsTool()
    tool.setName(TRIAL)
    tool.setModelFileName(model_path)
    tool.setCoordinatesFileName(mot)
    tool.setExternalLoadsFileName(loads)
    tool.setLowpassCutoffFrequency(CUTOFF_HZ)
    ex = osim.ArrayStr()
    ex.append("Muscles")
    tool.setExcludedForces(ex)
    st = osim.Storage(mot)
    tool.setStartTime(st.getFirstTime())
    tool.setEndTime(st.getLastTime())
    tool.setResultsDir(tmp)
    tool.setOutputGenForceFileName(TRIAL + "_id.sto")
    setup = os.path.join(tmp, TRIAL + "_setup_id.xml")
    tool.printToXML(setup)
    osim.InverseDynamicsTool(setup).run()
    sto = os.path.join(tmp, TRIAL + "_id.sto")
    shutil.copy(sto, os.path.join(out_dir, TRIAL + "_id.sto"))

    # The kinematics the tool used, at the frame times, full precision.
    model = osim.Model(model_path)
    ext = osim.ExternalLoads(loads, True)
    model.addModelComponent(ext)
    state = model.initSystem()
    # Multibody tree order (the order of the state's q and u, and of the
    # tool's output columns); nq == nu in this model.
    cs = model.getCoordinateSet()
    coords = sorted((cs.get(i) for i in range(cs.getSize())),
                    key=lambda c: (int(c.getBodyIndex()), int(c.getMobilizerQIndex())))
    names = [c.getName() for c in coords]
    splines = filtered_splines(mot, model, CUTOFF_HZ)
    times = [st.getStateVector(i).getTime() for i in range(st.getSize())]
    q = np.array([[splines.get(n).calcValue(osim.Vector(1, t)) for n in names] for t in times])
    d1 = osim.StdVectorInt()
    d1.push_back(0)
    d2 = osim.StdVectorInt()
    d2.push_back(0)
    d2.push_back(0)
    u = np.array([[splines.get(n).calcDerivative(d1, osim.Vector(1, t)) for n in names] for t in times])
    a = np.array([[splines.get(n).calcDerivative(d2, osim.Vector(1, t)) for n in names] for t in times])
    write_table(os.path.join(out_dir, TRIAL + "_id_q.csv"), times, names, q)
    write_table(os.path.join(out_dir, TRIAL + "_id_u.csv"), times, names, u)
    write_table(os.path.join(out_dir, TRIAL + "_id_udot.csv"), times, names, a)

    # Ground reaction loads as OpenSim applies them at the frame times
    # (force and point in ground; torque is the free moment), per ExternalForce.
    gnames, grows = [], []
    for i in range(ext.getSize()):
        ef = ext.get(i)
        for what in ("F", "p", "T"):
            gnames += [f"{ef.getName()}_{ef.get_applied_to_body()}_{what}{c}" for c in "xyz"]
    for t in times:
        row = []
        for i in range(ext.getSize()):
            ef = ext.get(i)
            for v in (ef.getForceAtTime(t), ef.getPointAtTime(t), ef.getTorqueAtTime(t)):
                row += [v.get(0), v.get(1), v.get(2)]
        grows.append(row)
    write_table(os.path.join(out_dir, TRIAL + "_grf_at_frames.csv"), times, gnames, grows)

    # Check: InverseDynamicsSolver on these kinematics reproduces the tool.
    for c in coords:
        c.setLocked(state, False)
    solver = osim.InverseDynamicsSolver(model)
    tau = []
    for k, t in enumerate(times):
        state.setTime(t)
        for j, c in enumerate(coords):
            c.setValue(state, q[k, j], False)
            c.setSpeedValue(state, u[k, j])
        model.realizeVelocity(state)
        udot = osim.Vector(len(names), 0.0)
        for j in range(len(names)):
            udot.set(j, a[k, j])
        r = solver.solve(state, udot)
        tau.append([r.get(j) for j in range(r.size())])
    tau = np.array(tau)
    cols, data = read_sto(sto)
    worst = 0.0
    for j, c in enumerate(coords):
        suffix = "_moment" if c.getMotionType() == 1 else "_force"
        worst = max(worst, float(np.abs(data[:, cols.index(c.getName() + suffix)] - tau[:, j]).max()))
    write_table(os.path.join(out_dir, TRIAL + "_id_full_precision.csv"), times,
                [c.getName() + ("_moment" if c.getMotionType() == 1 else "_force") for c in coords], tau)
    summary = {
        "trial": TRIAL,
        "frames": len(times),
        "time_range_s": [times[0], times[-1]],
        "lowpass_cutoff_hz_coordinates": CUTOFF_HZ,
        "locked_coordinates": LOCKED,
        "disabled_force_classes": DISABLED_FORCES,
        "stripped_classes": sorted(set(c for c, _ in removed)),
        "max_abs_diff_tool_vs_solver_on_written_kinematics": worst,
    }
    print(json.dumps(summary, indent=1))
    with open(os.path.join(out_dir, "id_summary.json"), "w") as f:
        json.dump(summary, f, indent=1)
        f.write("\n")


if __name__ == "__main__":
    main()
