"""Fixture A (issue 2, acceptance 2): model kinematics of lenhart2015 at
random poses, computed by OpenSim 4.6.

Writes tests/fixtures/opensim/kinematics/ (formats in scripts/opensim/README.md).
Pose 0 is the model's default pose; poses 1..N_POSES are random (fixed seed).
"""
import math
import os
import sys

import numpy as np

from common import FIXTURES, fmt, osim, stripped_model_path

SEED = 20150517
N_POSES = 120
DETAIL_POSES = range(0, 13)  # poses whose full current path is written
D = math.pi / 180.0
MA_COORDS = ["knee_flex_r", "hip_flex_r", "ankle_flex_r"]
FD_STEP = 1e-6  # rad, central differences of OpenSim's own path lengths
# Extra moment-arm columns: every other right-leg coordinate.
MA_EXTRA = [
    "hip_add_r", "hip_rot_r",
    "knee_add_r", "knee_rot_r", "knee_tx_r", "knee_ty_r", "knee_tz_r",
    "pf_flex_r", "pf_rot_r", "pf_tilt_r", "pf_tx_r", "pf_ty_r", "pf_tz_r",
    "subt_angle_r", "mtp_angle_r",
]

# Sampling: ("abs", lo, hi) uniform in [lo, hi]; ("near", half) uniform in
# default +- half. Angles in degrees here (converted to rad), lengths in m.
ROT, TRA = "rot", "tra"
SAMPLING = {
    "pelvis_tilt": (ROT, "abs", -20, 20), "pelvis_list": (ROT, "abs", -20, 20),
    "pelvis_rot": (ROT, "abs", -20, 20),
    "pelvis_tx": (TRA, "abs", -0.5, 0.5), "pelvis_ty": (TRA, "abs", 0.85, 1.05),
    "pelvis_tz": (TRA, "abs", -0.5, 0.5),
    "hip_flex_r": (ROT, "abs", -20, 90), "hip_add_r": (ROT, "abs", -20, 20),
    "hip_rot_r": (ROT, "abs", -30, 30),
    "knee_flex_r": (ROT, "abs", 0, 120),
    "knee_add_r": (ROT, "near", 10), "knee_rot_r": (ROT, "near", 10),
    "knee_tx_r": (TRA, "near", 0.010), "knee_ty_r": (TRA, "near", 0.010),
    "knee_tz_r": (TRA, "near", 0.010),
    "pf_flex_r": (ROT, "near", 10), "pf_rot_r": (ROT, "near", 10),
    "pf_tilt_r": (ROT, "near", 10),
    "pf_tx_r": (TRA, "near", 0.010), "pf_ty_r": (TRA, "near", 0.010),
    "pf_tz_r": (TRA, "near", 0.010),
    "ankle_flex_r": (ROT, "abs", -40, 25), "subt_angle_r": (ROT, "abs", -15, 15),
    "mtp_angle_r": (ROT, "abs", -20, 20),
    "hip_flex_l": (ROT, "abs", -15, 60), "hip_add_l": (ROT, "abs", -15, 15),
    "hip_rot_l": (ROT, "abs", -20, 20),
    "pf_l_r3": (ROT, "near", 10), "pf_l_tx": (TRA, "near", 0.010),
    "pf_l_ty": (TRA, "near", 0.010),
    "knee_flex_l": (ROT, "abs", 0, 90), "ankle_flex_l": (ROT, "abs", -30, 20),
    "subt_angle_l": (ROT, "abs", -15, 15), "mtp_angle_l": (ROT, "abs", -20, 20),
    "lumbar_ext": (ROT, "abs", -15, 15), "lumbar_latbend": (ROT, "abs", -15, 15),
    "lumbar_rot": (ROT, "abs", -15, 15),
    "neck_ext": (ROT, "abs", -15, 15), "neck_latbend": (ROT, "abs", -15, 15),
    "neck_rot": (ROT, "abs", -15, 15),
}
for side in "rl":
    SAMPLING.update({
        f"arm_add_{side}": (ROT, "abs", -30, 30), f"arm_flex_{side}": (ROT, "abs", -30, 30),
        f"arm_rot_{side}": (ROT, "abs", -30, 30), f"elbow_flex_{side}": (ROT, "abs", 0, 90),
        f"pro_sup_{side}": (ROT, "abs", 20, 85), f"wrist_flex_{side}": (ROT, "abs", -30, 30),
    })


def sample_poses(model, rng):
    cs = model.getCoordinateSet()
    names = [cs.get(i).getName() for i in range(cs.getSize())]
    missing = set(names) ^ set(SAMPLING)
    if missing:
        sys.exit(f"sampling table and model coordinates differ: {sorted(missing)}")
    defaults = np.array([cs.get(i).getDefaultValue() for i in range(cs.getSize())])
    poses = [defaults.copy()]
    for _ in range(N_POSES):
        q = np.empty(len(names))
        for i, n in enumerate(names):
            kind, mode, *a = SAMPLING[n]
            scale = D if kind == ROT else 1.0
            if mode == "abs":
                q[i] = rng.uniform(a[0] * scale, a[1] * scale)
            else:
                q[i] = defaults[i] + rng.uniform(-a[0] * scale, a[0] * scale)
        poses.append(q)
    return names, poses


def all_paths(model):
    """(name, kind, GeometryPath) for every muscle and ligament."""
    out = []
    fs = model.getForceSet()
    for i in range(fs.getSize()):
        f = fs.get(i)
        cls = f.getConcreteClassName()
        if cls == "Millard2012EquilibriumMuscle":
            out.append((f.getName(), "muscle", osim.Muscle.safeDownCast(f).getGeometryPath()))
        elif cls == "Blankevoort1991Ligament":
            out.append((f.getName(), "ligament",
                        osim.Blankevoort1991Ligament.safeDownCast(f).getGeometryPath()))
    return out


def set_pose(model, state, names, q):
    cs = model.getCoordinateSet()
    for i, n in enumerate(names):
        cs.get(n).setValue(state, float(q[i]), False)
    model.realizePosition(state)


def vec(v):
    return [v.get(0), v.get(1), v.get(2)]


def active_wraps(gp, state):
    cp = gp.getCurrentPath(state)
    names, kinds = [], []
    for k in range(cp.getSize()):
        pp = cp.get(k)
        if pp.getConcreteClassName() == "PathWrapPoint":
            wo = osim.PathWrapPoint.safeDownCast(pp).getWrapObject()
            if wo.getName() not in names:
                names.append(wo.getName())
                kinds.append(wo.getConcreteClassName())
    return names, kinds


def main():
    out_dir = os.path.join(FIXTURES, "kinematics")
    os.makedirs(out_dir, exist_ok=True)
    path, removed = stripped_model_path()
    print("stripped from the model copy:", removed)
    model = osim.Model(path)
    state = model.initSystem()
    cs = model.getCoordinateSet()

    names, poses = sample_poses(model, np.random.default_rng(SEED))
    bodies = [model.getBodySet().get(i) for i in range(model.getBodySet().getSize())]
    markers = [model.getMarkerSet().get(i) for i in range(model.getMarkerSet().getSize())]
    paths = all_paths(model)
    ma_coords = [cs.get(n) for n in MA_COORDS + MA_EXTRA]

    f_q = open(os.path.join(out_dir, "poses.csv"), "w")
    f_q.write("pose," + ",".join(names) + "\n")
    f_b = open(os.path.join(out_dir, "bodies.csv"), "w")
    f_b.write("pose,body,x,y,z,r00,r01,r02,r10,r11,r12,r20,r21,r22\n")
    f_m = open(os.path.join(out_dir, "markers.csv"), "w")
    f_m.write("pose,marker,x,y,z\n")
    f_p = open(os.path.join(out_dir, "paths.csv"), "w")
    f_p.write("pose,path,kind,length,active_wraps,active_wrap_types\n")
    f_a = open(os.path.join(out_dir, "moment_arms.csv"), "w")
    f_a.write("pose,path," + ",".join(MA_COORDS + MA_EXTRA) + "\n")
    f_fd = open(os.path.join(out_dir, "moment_arms_fd.csv"), "w")
    f_fd.write("pose,path," + ",".join(MA_COORDS) + "\n")
    f_d = open(os.path.join(out_dir, "path_points.csv"), "w")
    f_d.write("pose,path,index,type,name,frame,local_x,local_y,local_z,x,y,z,wrap_object,wrap_length\n")
    f_w = open(os.path.join(out_dir, "wrap_arcs.csv"), "w")
    f_w.write("pose,path,wrap_object,index,x,y,z\n")

    lengths = {}
    wrap_counts = {}
    for pi, q in enumerate(poses):
        set_pose(model, state, names, q)
        f_q.write(f"{pi}," + ",".join(fmt(v) for v in q) + "\n")
        for b in bodies:
            X = b.getTransformInGround(state)
            p = vec(X.p())
            R = X.R().asMat33()
            r = [R.get(i, j) for i in range(3) for j in range(3)]
            f_b.write(f"{pi},{b.getName()}," + ",".join(fmt(v) for v in p + r) + "\n")
        for mk in markers:
            f_m.write(f"{pi},{mk.getName()}," +
                      ",".join(fmt(v) for v in vec(mk.getLocationInGround(state))) + "\n")
        for name, kind, gp in paths:
            L = gp.getLength(state)
            lengths[(pi, name)] = L
            wn, wk = active_wraps(gp, state)
            for w in wn:
                wrap_counts[w] = wrap_counts.get(w, 0) + 1
            f_p.write(f"{pi},{name},{kind},{fmt(L)},{';'.join(wn)},{';'.join(wk)}\n")
            if pi in DETAIL_POSES:
                cp = gp.getCurrentPath(state)
                for k in range(cp.getSize()):
                    pp = cp.get(k)
                    cls = pp.getConcreteClassName()
                    wo, wl = "", ""
                    if cls == "PathWrapPoint":
                        pw = osim.PathWrapPoint.safeDownCast(pp)
                        wo = pw.getWrapObject().getName()
                        wl = fmt(pw.getWrapLength(state))
                        arc = pw.getWrapPath(state)
                        frame = pp.getParentFrame()
                        for j in range(arc.getSize()):
                            g = frame.findStationLocationInGround(state, arc.get(j))
                            f_w.write(f"{pi},{name},{wo},{j}," +
                                      ",".join(fmt(v) for v in vec(g)) + "\n")
                    loc = vec(pp.getLocation(state))
                    gl = vec(pp.getLocationInGround(state))
                    f_d.write(f"{pi},{name},{k},{cls},{pp.getName()},"
                              f"{pp.getParentFrame().getName()}," +
                              ",".join(fmt(v) for v in loc + gl) + f",{wo},{wl}\n")
            mas = [gp.computeMomentArm(state, c) for c in ma_coords]
            f_a.write(f"{pi},{name}," + ",".join(fmt(v) for v in mas) + "\n")
        # -dL/dq by central differences of OpenSim's lengths (compare with
        # computeMomentArm: they differ where a wrap surface is active).
        fd = {}
        for cn in MA_COORDS:
            j = names.index(cn)
            Ls = []
            for sign in (1.0, -1.0):
                qq = q.copy()
                qq[j] += sign * FD_STEP
                set_pose(model, state, names, qq)
                Ls.append([gp.getLength(state) for _, _, gp in paths])
            fd[cn] = [-(a - b) / (2 * FD_STEP) for a, b in zip(*Ls)]
        for k, (name, _, _) in enumerate(paths):
            f_fd.write(f"{pi},{name}," + ",".join(fmt(fd[cn][k]) for cn in MA_COORDS) + "\n")
        if pi % 20 == 0:
            print("pose", pi, flush=True)
    for f in (f_q, f_b, f_m, f_p, f_a, f_fd, f_d, f_w):
        f.close()

    # OpenSim's ellipsoid wrap seeds itself from the previous evaluation;
    # check that these lengths do not depend on the evaluation order.
    worst = 0.0
    for pi in reversed(range(len(poses))):
        set_pose(model, state, names, poses[pi])
        for name, _, gp in paths:
            worst = max(worst, abs(gp.getLength(state) - lengths[(pi, name)]))
    print(f"max |length(reverse order) - length| = {worst:.3e} m")
    print("poses with each wrap object active (path-poses):", dict(sorted(wrap_counts.items())))


if __name__ == "__main__":
    main()
