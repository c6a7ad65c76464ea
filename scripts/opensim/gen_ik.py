"""Fixture B (issue 3, acceptances 3 and 4): OpenSim 4.6 inverse kinematics
of the Lenhart walking trial (and the static trial), with the knee secondary
and patellofemoral coordinates locked at their defaults.

Writes tests/fixtures/opensim/ik/ (formats in scripts/opensim/README.md).
"""
import json
import math
import os
import platform
import shutil
import sys
import tempfile
import time

import numpy as np

from common import FIXTURES, LOCKED, TRIAL_DIR, fmt, osim, stripped_model_path

ACCURACY = 1e-8
WEIGHT = 1.0
TRIALS = ["overground_17", "static1"]


def write_task_set(model, path):
    tasks = osim.IKTaskSet()
    for i in range(model.getMarkerSet().getSize()):
        t = osim.IKMarkerTask()
        t.setName(model.getMarkerSet().get(i).getName())
        t.setApply(True)
        t.setWeight(WEIGHT)
        tasks.cloneAndAppend(t)
    tasks.printToXML(path)


def trc_times(path):
    rows = [l.split("\t") for l in open(path).read().splitlines()[5:] if l.strip()]
    return np.array([float(r[1]) for r in rows])


def run_tool(model_path, tasks_path, trc, out_dir, name, t0, t1):
    tool = osim.InverseKinematicsTool()
    tool.setName(name)
    tool.set_model_file(model_path)
    tool.set_marker_file(trc)
    tool.set_IKTaskSet(osim.IKTaskSet(tasks_path))
    tool.set_accuracy(ACCURACY)
    tool.set_constraint_weight(math.inf)
    tool.setStartTime(t0)
    tool.setEndTime(t1)
    tool.set_report_errors(True)
    tool.set_report_marker_locations(False)
    tool.setResultsDir(out_dir)
    mot = os.path.join(out_dir, name + "_ik.mot")
    tool.setOutputMotionFileName(mot)
    setup = os.path.join(out_dir, name + "_setup_ik.xml")
    tool.printToXML(setup)
    # Time the tool run alone (it loads the model and the TRC itself).
    tool = osim.InverseKinematicsTool(setup)
    t = time.perf_counter()
    tool.run()
    return time.perf_counter() - t, mot, os.path.join(out_dir, name + "_ik_marker_errors.sto")


def run_solver(model_path, tasks_path, trc, times):
    """The tool's inner loop (assemble the first frame, track the others),
    timed without file input/output; returns q per frame and marker errors."""
    model = osim.Model(model_path)
    state = model.initSystem()
    tasks = osim.IKTaskSet(tasks_path)
    weights = osim.SetMarkerWeights()
    for i in range(tasks.getSize()):
        weights.cloneAndAppend(osim.MarkerWeight(tasks.get(i).getName(), tasks.get(i).getWeight()))
    mref = osim.MarkersReference(trc, weights)
    solver = osim.InverseKinematicsSolver(model, mref, osim.SimTKArrayCoordinateReference(), math.inf)
    solver.setAccuracy(ACCURACY)
    cs = model.getCoordinateSet()
    ncoord = cs.getSize()
    qs, rms, mx = [], [], []
    t = time.perf_counter()
    for k, tk in enumerate(times):
        state.setTime(float(tk))
        if k == 0:
            solver.assemble(state)
        else:
            solver.track(state)
        qs.append([cs.get(i).getValue(state) for i in range(ncoord)])
        e = osim.SimTKArrayDouble()
        solver.computeCurrentMarkerErrors(e)
        ev = np.array([e.getElt(i) for i in range(e.size())])
        rms.append(math.sqrt(np.mean(ev ** 2)))
        mx.append(ev.max())
    elapsed = time.perf_counter() - t
    names = [cs.get(i).getName() for i in range(ncoord)]
    rot = [cs.get(i).getMotionType() == 1 for i in range(ncoord)]
    return elapsed, names, rot, np.array(qs), np.array(rms), np.array(mx), solver.getNumMarkersInUse()


def read_sto(path):
    lines = open(path).read().splitlines()
    h = next(i for i, l in enumerate(lines) if l.strip() == "endheader")
    in_deg = any(l.strip() == "inDegrees=yes" for l in lines[:h])
    cols = lines[h + 1].split("\t")
    data = np.array([[float(v) for v in l.split("\t")] for l in lines[h + 2:] if l.strip()])
    return [c.strip() for c in cols], data, in_deg


def timing_only():
    """Time OpenSim's IK loop on the walking trial without writing anything,
    so it can be measured in the same session as genu's MKO."""
    tmp = tempfile.mkdtemp(prefix="genu_ik_")
    model_path, _ = stripped_model_path(tmp, lock=LOCKED)
    tasks_path = os.path.join(FIXTURES, "ik", "ik_tasks.xml")
    trc = os.path.join(TRIAL_DIR, TRIALS[0] + ".trc")
    times = trc_times(trc)
    wall = run_solver(model_path, tasks_path, trc, times)[0]
    print(f"OpenSim {osim.__version__} IK, {TRIALS[0]}: {len(times)} frames in {wall:.3f} s "
          f"= {len(times) / wall:.2f} frames/s (accuracy {ACCURACY}, "
          f"load average {os.getloadavg()[0]:.2f}, {os.cpu_count()} CPUs)")


def main():
    if "--timing" in sys.argv:
        timing_only()
        return
    out_dir = os.path.join(FIXTURES, "ik")
    os.makedirs(out_dir, exist_ok=True)
    tmp = tempfile.mkdtemp(prefix="genu_ik_")
    model_path, removed = stripped_model_path(tmp, lock=LOCKED)
    print("stripped:", removed)
    model = osim.Model(model_path)
    model.initSystem()
    tasks_path = os.path.join(out_dir, "ik_tasks.xml")
    write_task_set(model, tasks_path)

    summary = {
        "opensim_version": osim.__version__,
        "accuracy": ACCURACY,
        "marker_weight": WEIGHT,
        "locked_coordinates": LOCKED,
        "stripped_classes": sorted(set(c for c, _ in removed)),
        "cpu": platform.processor() or platform.machine(),
        "cpu_count": os.cpu_count(),
        "load_average_at_start": list(os.getloadavg()),
        "trials": {},
    }
    for trial in TRIALS:
        trc = os.path.join(TRIAL_DIR, trial + ".trc")
        times = trc_times(trc)
        t_tool, mot, err = run_tool(model_path, tasks_path, trc, tmp, trial, times[0], times[-1])
        t_solver, names, rot, q, rms, mx, nmk = run_solver(model_path, tasks_path, trc, times)
        shutil.copy(mot, os.path.join(out_dir, trial + "_ik.mot"))
        shutil.copy(err, os.path.join(out_dir, trial + "_ik_marker_errors.sto"))

        # Full-precision copy of the solver loop (rad / m), and its check
        # against the tool's .mot (degrees, 8 decimals).
        if trial == TRIALS[0]:
            with open(os.path.join(out_dir, trial + "_ik_q.csv"), "w") as f:
                f.write("time," + ",".join(names) + ",marker_rms,marker_max\n")
                for k in range(len(times)):
                    f.write(fmt(times[k]) + "," + ",".join(fmt(v) for v in q[k]) +
                            f",{fmt(rms[k])},{fmt(mx[k])}\n")
        cols, data, in_deg = read_sto(mot)
        worst = 0.0
        for j, n in enumerate(names):
            col = data[:, cols.index(n)]
            ref = np.degrees(q[:, j]) if (rot[j] and in_deg) else q[:, j]
            worst = max(worst, float(np.abs(col - ref).max()) * (math.pi / 180 if rot[j] and in_deg else 1))
        ecols, edata, _ = read_sto(err)
        d_rms = float(np.abs(edata[:, ecols.index("marker_error_RMS")] - rms).max())
        n = len(times)
        summary["trials"][trial] = {
            "frames": n,
            "time_range_s": [float(times[0]), float(times[-1])],
            "markers_in_use": int(nmk),
            "tool_run_wall_s": t_tool,
            "tool_frames_per_s": n / t_tool,
            "solver_loop_wall_s": t_solver,
            "solver_frames_per_s": n / t_solver,
            "marker_rms_mean_m": float(rms.mean()),
            "marker_rms_max_m": float(rms.max()),
            "marker_max_max_m": float(mx.max()),
            "max_abs_diff_tool_vs_loop_rad_or_m": worst,
            "max_abs_diff_tool_vs_loop_marker_rms_m": d_rms,
        }
        print(trial, json.dumps(summary["trials"][trial], indent=1), flush=True)
    summary["load_average_at_end"] = list(os.getloadavg())
    with open(os.path.join(out_dir, "ik_summary.json"), "w") as f:
        json.dump(summary, f, indent=1)
        f.write("\n")


if __name__ == "__main__":
    main()
