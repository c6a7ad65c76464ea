"""Fixture D (issue 5, acceptance 4): OpenSim 4.6 StaticOptimization
(AnalyzeTool) on the IK result of gen_ik.py with the trial's ground reaction
forces and the model's reserve actuators.

Writes tests/fixtures/opensim/so/ (formats in scripts/opensim/README.md).
"""
import json
import os
import shutil
import sys
import tempfile
import time

import xml.etree.ElementTree as ET

import numpy as np

from common import FIXTURES, filtered_splines, read_sto, write_table, LOCKED, MODEL_DIR, TRIAL_DIR, fmt, osim, stripped_model_path

CUTOFF_HZ = 6.0
TRIAL = "overground_17"
EXPONENT = 3.0
CONVERGENCE = float(os.environ.get("GENU_SO_CONVERGENCE", "1e-10"))
MAX_ITER = 1000
# Muscles are the only model forces left on: ligaments and the knee springs
# are switched off so that the problem is the pure recruitment one.
DISABLED_FORCES = ["Blankevoort1991Ligament", "SpringGeneralizedForce"]
# OpenSim SO bounds muscle activations by the muscle's min_control, which
# for Millard2012EquilibriumMuscle is at least minimum_activation (0.01 in
# this model). Issue 5 states 0 <= f <= F_max, so the SO copy sets both to 0.
ZERO_MIN_ACTIVATION = os.environ.get("GENU_SO_ZERO_MIN_ACTIVATION", "1") == "1"
WINDOW = (1.2, 2.0)  # s: right-foot stance (1.265 to 1.94 s) with margins
RESERVES = os.path.join(MODEL_DIR, "lenhart2015_reserve_actuators.xml")
# Coordinates some muscle crosses (nonzero moment arm somewhere in the
# kinematics fixture). Every other unlocked coordinate is carried by its
# reserve alone, whose value the equations fix whatever its optimal force;
# with optimal force 1 its cost (hundreds of N cubed for the pelvis) swamps
# IPOPT's gradient scaling and the optimiser stops far from the muscle
# optimum, so those reserves get RESERVE_ONLY_OPTIMAL_FORCE instead.
MUSCLE_COORDS = ["hip_flex_r", "hip_add_r", "hip_rot_r", "knee_flex_r",
                 "ankle_flex_r", "subt_angle_r", "mtp_angle_r"]
RESERVE_ONLY_OPTIMAL_FORCE = float(os.environ.get("GENU_RESERVE_ONLY_FORCE", "10000"))
# Optimal force of the reserves on MUSCLE_COORDS. The file has 1, which
# makes the problem useless for a solver comparison: with the patella locked
# the knee extension moment (up to 30 N m here) falls to knee_flex_r_reserve,
# its cubic cost (up to 27000) dwarfs the muscles' and the muscle allocation
# becomes so flat that OpenSim and an independent solver differ by up to 80 %
# of F_max in single frames with objectives equal to 1e-4 relative (see the
# README). 100 N m keeps the reserves comparable to a strong muscle.
MUSCLE_COORD_RESERVE_FORCE = float(os.environ.get("GENU_MUSCLE_RESERVE_FORCE", "100"))


def write_reserves(path):
    tree = ET.parse(RESERVES)
    changed = []
    objects = tree.getroot().find("ForceSet").find("objects")
    for act in list(objects.iter("CoordinateActuator")):
        coord = act.find("coordinate")
        if coord is None or not coord.text:
            continue
        if coord.text.strip() in LOCKED:
            # A reserve on a locked coordinate acts on nothing; with the
            # cubic cost its Hessian is zero at zero and IPOPT fails.
            objects.remove(act)
            changed.append((act.get("name"), "removed"))
            continue
        if coord.text.strip() in MUSCLE_COORDS:
            force = MUSCLE_COORD_RESERVE_FORCE
        else:
            force = RESERVE_ONLY_OPTIMAL_FORCE
        act.find("optimal_force").text = repr(force)
        changed.append((act.get("name"), force))
    tree.write(path, encoding="UTF-8", xml_declaration=True)
    return changed


def tree_order(model):
    cs = model.getCoordinateSet()
    return sorted((cs.get(i) for i in range(cs.getSize())),
                  key=lambda c: (int(c.getBodyIndex()), int(c.getMobilizerQIndex())))


def solve_dual(C, r, lb, ub, tol=1e-11, max_iter=200):
    """min sum |x|^3 s.t. C x = r, lb <= x <= ub by Newton on the equality
    multipliers: for multipliers l the minimiser of the Lagrangian is, per
    unknown, x = clip(sign(g) sqrt(|g|/3), lb, ub) with g = C^T l, so only
    C x(l) = r is left to solve; the dual is concave, so a backtracking line
    search on it makes Newton converge. Returns x and the final residual."""
    m = C.shape[0]
    lam = np.zeros(m)

    def x_of(lam):
        g = C.T @ lam
        return np.clip(np.sign(g) * np.sqrt(np.abs(g) / 3.0), lb, ub), g

    def dual(lam):
        x, g = x_of(lam)
        return np.sum(np.abs(x) ** 3) - g @ x + lam @ r

    scale = 1.0 + np.abs(r).max()
    for _ in range(max_iter):
        x, _ = x_of(lam)
        res = r - C @ x
        if np.abs(res).max() < tol * scale:
            break
        free = (x > lb) & (x < ub)
        d = np.where(free, 1.0 / (6.0 * np.maximum(np.abs(x), 1e-12)), 0.0)
        H = (C * d) @ C.T + 1e-14 * np.eye(m)
        step = np.linalg.solve(H, res)
        t, d0, slope = 1.0, dual(lam), res @ step
        while dual(lam + t * step) < d0 + 1e-4 * t * slope and t > 1e-12:
            t *= 0.5
        lam = lam + t * step
    x, _ = x_of(lam)
    return x, float(np.abs(r - C @ x).max())


def solve_cubic(C, r, lb, ub, x0):
    """min sum |x|^3 s.t. C x = r, lb <= x <= ub, to tight tolerance."""
    from scipy.optimize import minimize
    cons = {"type": "eq", "fun": lambda x: C @ x - r, "jac": lambda x: C}
    res = minimize(lambda x: np.sum(np.abs(x) ** 3), np.clip(x0, lb, ub),
                   jac=lambda x: 3 * x * np.abs(x), bounds=list(zip(lb, ub)),
                   constraints=[cons], method="SLSQP",
                   options={"ftol": 1e-16, "maxiter": 2000})
    return res.x, res


def check_and_refine(model_path, id_path, mot, loads, reserves, out_dir, fcols, fdata, acols, adata):
    """Rebuild the SO problem in generalised-force form (moment arms times
    F_max, reserves, and the inverse-dynamics generalised force of gravity,
    inertia and the ground reaction), check OpenSim's solution against it and
    solve it again to tight tolerance."""
    idm = osim.Model(id_path)
    ext = osim.ExternalLoads(loads, True)
    idm.addModelComponent(ext)
    s = idm.initSystem()
    coords = tree_order(idm)
    for c in coords:
        c.setLocked(s, False)
    names = [c.getName() for c in coords]
    som = osim.Model(model_path)
    som.initSystem()
    muscles = [som.getMuscles().get(i) for i in range(som.getMuscles().getSize())]
    mnames = [m.getName() for m in muscles]
    fmax = np.array([m.getMaxIsometricForce() for m in muscles])
    lbm = np.array([m.getMinControl() for m in muscles])
    ubm = np.array([m.getMaxControl() for m in muscles])
    # Paths in the unlocked ID model (same geometry) for moment arms.
    idpaths = {}
    fs = idm.getForceSet()
    for n in mnames:
        idpaths[n] = osim.Muscle.safeDownCast(fs.get(n)).getGeometryPath()
    rtree = ET.parse(reserves)
    racts = list(rtree.getroot().find("ForceSet").find("objects").iter("CoordinateActuator"))
    rforce = {a.find("coordinate").text.strip(): float(a.find("optimal_force").text) for a in racts}
    rname = {a.find("coordinate").text.strip(): a.get("name") for a in racts}

    splines = filtered_splines(mot, idm, CUTOFF_HZ)
    ustore = splines.constructStorage(1)
    usplines = osim.GCVSplineSet(5, ustore)
    d1 = osim.StdVectorInt()
    d1.push_back(0)
    d2 = osim.StdVectorInt()
    d2.push_back(0)
    d2.push_back(0)
    times = fdata[:, 0]
    solver = osim.InverseDynamicsSolver(idm)
    mc = [names.index(c) for c in MUSCLE_COORDS]
    rows_problem, rows_ref, rows_kin = [], [], []
    worst_other_ma = 0.0
    res_id, res_so = [], []
    diffs = []
    slsqp_vs_dual = []
    for k, t in enumerate(times):
        tv = osim.Vector(1, float(t))
        q = [splines.get(n).calcValue(tv) for n in names]
        u = [splines.get(n).calcDerivative(d1, tv) for n in names]
        a_id = [splines.get(n).calcDerivative(d2, tv) for n in names]
        a_so = [usplines.get(n).calcDerivative(d1, tv) for n in names]
        rows_kin.append(q + u + a_so)
        s.setTime(float(t))
        for j, c in enumerate(coords):
            c.setValue(s, q[j], False)
            c.setSpeedValue(s, u[j])
        idm.realizeVelocity(s)
        taus = {}
        for key, acc in (("id", a_id), ("so", a_so)):
            v = osim.Vector(len(names), 0.0)
            for j in range(len(names)):
                v.set(j, acc[j])
            r = solver.solve(s, v)
            taus[key] = np.array([r.get(j) for j in mc])
        R = np.array([[idpaths[n].computeMomentArm(s, coords[j]) for n in mnames] for j in mc])
        if k == 0:
            for j, c in enumerate(coords):
                if j in mc or c.getName() in LOCKED:
                    continue
                for n in mnames:
                    worst_other_ma = max(worst_other_ma, abs(idpaths[n].computeMomentArm(s, c)))
        act = np.array([adata[k, acols.index(n)] for n in mnames])
        res_act = np.array([adata[k, acols.index(rname[c])] for c in MUSCLE_COORDS])
        fres = np.array([rforce[c] for c in MUSCLE_COORDS])
        C = np.hstack([R * fmax, np.diag(fres)])
        x_os = np.concatenate([act, res_act])
        res_id.append(np.abs(C @ x_os - taus["id"]).max())
        res_so.append(np.abs(C @ x_os - taus["so"]).max())
        lb = np.concatenate([lbm, np.full(len(fres), -np.inf)])
        ub = np.concatenate([ubm, np.full(len(fres), np.inf)])
        # Independent of OpenSim's answer: exact dual Newton, and SLSQP from
        # zero as a cross-check of the reference itself.
        x, _ = solve_dual(C, taus["so"], lb, ub)
        x_sq, _ = solve_cubic(C, taus["so"], lb, ub, np.zeros(len(x_os)))
        slsqp_vs_dual.append(float(np.abs(x_sq - x)[:len(mnames)].max()))
        diffs.append((x[:len(mnames)] - act))
        rows_ref.append(list(x) + [float(np.sum(np.abs(x_os) ** 3)), float(np.sum(np.abs(x) ** 3)),
                                   float(np.abs(C @ x - taus["so"]).max())])
        for i, c in enumerate(MUSCLE_COORDS):
            rows_problem.append((t, c, taus["so"][i], fres[i], R[i]))
    diffs = np.array(diffs)
    rms_pct = np.sqrt(np.mean(diffs ** 2, axis=0)) * 100
    with open(os.path.join(out_dir, TRIAL + "_so_problem.csv"), "w") as f:
        f.write("time,coordinate,generalized_force,reserve_optimal_force," + ",".join(mnames) + "\n")
        for t, c, tau, fr, Rrow in rows_problem:
            f.write(f"{fmt(t)},{c},{fmt(tau)},{fmt(fr)}," + ",".join(fmt(v) for v in Rrow) + "\n")
    with open(os.path.join(out_dir, "muscles.csv"), "w") as f:
        f.write("muscle,max_isometric_force,min_activation,max_activation\n")
        for n, F, lo, hi in zip(mnames, fmax, lbm, ubm):
            f.write(f"{n},{fmt(F)},{fmt(lo)},{fmt(hi)}\n")
    write_table(os.path.join(out_dir, TRIAL + "_so_reference.csv"), times,
                mnames + [rname[c] for c in MUSCLE_COORDS] +
                ["objective_opensim", "objective_reference", "max_constraint_residual"], rows_ref)
    write_table(os.path.join(out_dir, TRIAL + "_so_kinematics.csv"), times,
                [f"q_{n}" for n in names] + [f"u_{n}" for n in names] + [f"udot_{n}" for n in names],
                rows_kin)
    ref = np.array(rows_ref)
    return {
        "max_abs_muscle_moment_arm_on_other_unlocked_coordinates_m": worst_other_ma,
        "opensim_residual_max_with_id_accelerations": float(np.max(res_id)),
        "opensim_residual_max_with_so_accelerations": float(np.max(res_so)),
        "opensim_residual_median_with_id_accelerations": float(np.median(res_id)),
        "opensim_residual_median_with_so_accelerations": float(np.median(res_so)),
        "reference_max_constraint_residual": float(ref[:, -1].max()),
        "reference_slsqp_vs_dual_newton_max_activation_diff": float(np.max(slsqp_vs_dual)),
        "frames_reference_objective_lower": int(np.sum(ref[:, -2] < ref[:, -3] - 1e-12)),
        "objective_opensim_minus_reference_max": float(np.max(ref[:, -3] - ref[:, -2])),
        "activation_rms_diff_opensim_vs_reference_pct_fmax_max": float(rms_pct.max()),
        "activation_rms_diff_opensim_vs_reference_pct_fmax": dict(zip(mnames, map(float, rms_pct))),
    }


def main():
    t0, t1 = (float(sys.argv[1]), float(sys.argv[2])) if len(sys.argv) == 3 else WINDOW
    out_dir = os.path.join(FIXTURES, "so")
    os.makedirs(out_dir, exist_ok=True)
    tmp = tempfile.mkdtemp(prefix="genu_so_")
    model_path, removed = stripped_model_path(tmp, lock=LOCKED, disable=DISABLED_FORCES)
    if ZERO_MIN_ACTIVATION:
        tree = ET.parse(model_path)
        for m in tree.getroot().iter("Millard2012EquilibriumMuscle"):
            m.find("minimum_activation").text = "0"
            el = m.find("min_control")
            if el is None:
                el = ET.SubElement(m, "min_control")
            el.text = "0"
        tree.write(model_path, encoding="UTF-8", xml_declaration=True)
    id_path, _ = stripped_model_path(tempfile.mkdtemp(prefix="genu_so_id_"), lock=LOCKED,
                                     disable=DISABLED_FORCES + ["Millard2012EquilibriumMuscle"])
    mot = os.path.join(FIXTURES, "ik", TRIAL + "_ik.mot")
    loads = os.path.join(TRIAL_DIR, TRIAL + "_ext_loads.xml")
    st = osim.Storage(mot)

    tool = osim.AnalyzeTool()
    tool.setName(TRIAL)
    tool.setModelFilename(model_path)
    tool.setCoordinatesFileName(mot)
    tool.setLowpassCutoffFrequency(CUTOFF_HZ)
    tool.setExternalLoadsFileName(loads)
    fsf = osim.ArrayStr()
    reserves = os.path.join(out_dir, "reserve_actuators_used.xml")
    changed = write_reserves(reserves)
    fsf.append(reserves)
    tool.setForceSetFiles(fsf)
    tool.setReplaceForceSet(False)
    tool.setInitialTime(t0)
    tool.setFinalTime(t1)
    tool.setResultsDir(tmp)
    tool.setOutputPrecision(16)
    so = osim.StaticOptimization()
    so.setName("StaticOptimization")
    so.setUseModelForceSet(True)
    so.setActivationExponent(EXPONENT)
    so.setUseMusclePhysiology(False)
    so.setConvergenceCriterion(CONVERGENCE)
    so.setMaxIterations(MAX_ITER)
    so.setStartTime(t0)
    so.setEndTime(t1)
    tool.getAnalysisSet().cloneAndAppend(so)
    setup = os.path.join(tmp, TRIAL + "_setup_so.xml")
    tool.printToXML(setup)
    tic = time.perf_counter()
    skip = os.environ.get("GENU_SO_SKIP_TOOL") == "1"  # debugging the check only
    if not skip:
        osim.AnalyzeTool(setup).run()
    wall = time.perf_counter() - tic
    if skip:
        with open(os.path.join(out_dir, "so_summary.json")) as f:
            wall = json.load(f)["analyze_tool_wall_s"]
    for kind in ("force", "activation") if not skip else ():
        src = os.path.join(tmp, f"{TRIAL}_StaticOptimization_{kind}.sto")
        shutil.copy(src, os.path.join(out_dir, f"{TRIAL}_so_{kind}.sto"))
    fcols, fdata = read_sto(os.path.join(out_dir, f"{TRIAL}_so_force.sto"))
    acols, adata = read_sto(os.path.join(out_dir, f"{TRIAL}_so_activation.sto"))
    check = check_and_refine(model_path, id_path, mot, loads, reserves, out_dir, fcols, fdata,
                             acols, adata)
    summary = {
        "trial": TRIAL,
        "time_window_s": [t0, t1],
        "frames": int(fdata.shape[0]),
        "activation_exponent": EXPONENT,
        "use_muscle_physiology": False,
        "convergence_criterion": CONVERGENCE,
        "max_iterations": MAX_ITER,
        "lowpass_cutoff_hz_coordinates": CUTOFF_HZ,
        "locked_coordinates": LOCKED,
        "disabled_force_classes": DISABLED_FORCES,
        "stripped_classes": sorted(set(c for c, _ in removed)),
        "zero_min_activation": ZERO_MIN_ACTIVATION,
        "reserves_changed": changed,
        "analyze_tool_wall_s": wall,
        "check": check,
    }
    print(json.dumps(summary, indent=1))
    with open(os.path.join(out_dir, "so_summary.json"), "w") as f:
        json.dump(summary, f, indent=1)
        f.write("\n")


if __name__ == "__main__":
    main()
