"""Single-segment wrapping fixture for crates/genu-kinematics/tests/paths_wrap_opensim.rs.

OpenSim 4.6 wraps one straight segment over a wrap object fixed in ground:
two bodies on free joints carry the two path points of a PathActuator, their
joint translations are set to random end points (within 2.5 times the
object's largest dimension, seed 7), and OpenSim's path length and whether
its current path holds wrap points are recorded. Per case, the first 14
wrapped rows and the first 6 unwrapped ones are printed as the Rust rows of
the test's ROWS table (`python3 gen_wrap_segments.py > rows.txt`).
"""
import opensim as osim, numpy as np
osim.Logger.setLevelString("error")
rng = np.random.default_rng(7)
rows = []
cases = [
  ("cylinder", dict(radius=0.02, length=0.2), "all"),
  ("cylinder", dict(radius=0.02, length=0.2), "x"),
  ("cylinder", dict(radius=0.02, length=0.2), "-y"),
  ("sphere", dict(radius=0.03), "all"),
  ("sphere", dict(radius=0.03), "y"),
  ("ellipsoid", dict(dims=(0.03, 0.018, 0.012)), "all"),
  ("ellipsoid", dict(dims=(0.03, 0.018, 0.012)), "-z"),
  ("ellipsoid", dict(dims=(0.025, 0.0054, 0.0053)), "all"),
]
for ci, (shape, dims, quad) in enumerate(cases):
    m = osim.Model()
    g = m.getGround()
    bs = []
    for nm in ["A", "B"]:
        b = osim.Body(nm, 1.0, osim.Vec3(0), osim.Inertia(1e-3))
        j = osim.FreeJoint("j" + nm, g, b)
        m.addBody(b); m.addJoint(j); bs.append((b, j))
    if shape == "cylinder":
        w = osim.WrapCylinder(); w.set_radius(dims["radius"]); w.set_length(dims["length"]); d = (dims["radius"], dims["length"], 0)
    elif shape == "sphere":
        w = osim.WrapSphere(); w.set_radius(dims["radius"]); d = (dims["radius"], 0, 0)
    else:
        w = osim.WrapEllipsoid(); w.set_dimensions(osim.Vec3(*dims["dims"])); d = dims["dims"]
    w.setName("W"); w.set_quadrant(quad)
    g.addWrapObject(w)
    mus = osim.PathActuator(); mus.setName("P")
    m.addForce(mus)
    mus.addNewPathPoint("p1", bs[0][0], osim.Vec3(0))
    mus.addNewPathPoint("p2", bs[1][0], osim.Vec3(0))
    mus.updGeometryPath().addPathWrap(w)
    s = m.initSystem()
    gp = mus.getGeometryPath()
    scale = max(d)
    for k in range(150):
        p1 = rng.uniform(-2.5, 2.5, 3) * scale
        p2 = rng.uniform(-2.5, 2.5, 3) * scale
        for (b, j), p in zip(bs, (p1, p2)):
            for c in range(3):
                j.get_coordinates(3 + c).setValue(s, float(p[c]), False)
        m.realizePosition(s)
        L = gp.getLength(s)
        cp = gp.getCurrentPath(s)
        wr = int(cp.getSize() > 2)
        rows.append((ci, shape, quad, [float(v) for v in d], [float(v) for v in p1], [float(v) for v in p2], L, bool(wr)))

for ci in range(len(cases)):
    mine = [r for r in rows if r[0] == ci]
    chosen = [r for r in mine if r[7]][:14] + [r for r in mine if not r[7]][:6]
    for _, shape, quad, d, p1, p2, L, wr in chosen:
        v = lambda xs: "[" + ", ".join(repr(x) for x in xs) + "]"
        print(f'    ("{shape}", "{quad}", {v(d)}, {v(p1)}, {v(p2)}, {L!r}, {str(wr).lower()}),')
