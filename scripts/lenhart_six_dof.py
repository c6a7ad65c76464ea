"""Inputs of `genu mechanism six-dof` for the Lenhart 2015 knee, from the
converted model and its passive-flexion sweep (formats in
crates/genu-mechanisms/src/six_dof.rs):

- path.csv: tests/fixtures/passive/coupling.csv (knee_add_r, knee_rot_r,
  knee_tx/ty/tz_r against knee flexion), in deg and mm;
- frame.csv: the knee_r CustomJoint (rotations about -z (flexion enters
  with slope -1), x, y; translations along x, y, z; origin at the joint);
- attachments.csv: per ligament the mean femoral and tibial attachment (mm,
  femur_distal_r and tibia_proximal_r frames) of its bundles' end points:
  ACL = ACLam* + ACLpl*, PCL = PCLal* + PCLpm*, MCL = MCLs*, LCL = LCL*.

Run from the project folder: python3 scripts/lenhart_six_dof.py
"""
import csv
import math
import os
import tomllib

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), ".."))
OUT = os.path.join(ROOT, "models", "lenhart2015", "six_dof")
GROUPS = {"ACL": ("ACLam", "ACLpl"), "PCL": ("PCLal", "PCLpm"), "MCL": ("MCLs",), "LCL": ("LCL",)}

model = tomllib.load(open(os.path.join(ROOT, "models", "lenhart2015", "model.toml"), "rb"))
os.makedirs(OUT, exist_ok=True)

rows = list(csv.DictReader(open(os.path.join(ROOT, "tests", "fixtures", "passive", "coupling.csv"))))
with open(os.path.join(OUT, "path.csv"), "w") as f:
    f.write("flexion_deg,valgus_deg,internal_deg,tx_mm,ty_mm,tz_mm\n")
    for r in rows:
        deg = lambda k: math.degrees(float(r[k]))
        mm = lambda k: 1e3 * float(r[k])
        f.write("%s,%.12g,%.12g,%.12g,%.12g,%.12g\n" % (r["flexion_deg"], deg("knee_add_r"), deg("knee_rot_r"), mm("knee_tx_r"), mm("knee_ty_r"), mm("knee_tz_r")))

with open(os.path.join(OUT, "frame.csv"), "w") as f:
    f.write("name,x,y,z\nrot1,0,0,-1\nrot2,1,0,0\nrot3,0,1,0\ntrans1,1,0,0\ntrans2,0,1,0\ntrans3,0,0,1\norigin_mm,0,0,0\n")

with open(os.path.join(OUT, "attachments.csv"), "w") as f:
    f.write("ligament,femur_x_mm,femur_y_mm,femur_z_mm,tibia_x_mm,tibia_y_mm,tibia_z_mm\n")
    for name, prefixes in GROUPS.items():
        fem, tib = [], []
        for l in model["ligaments"]:
            if l["name"].rstrip("0123456789") in prefixes:
                pts = l["path"]["points"]
                for p in (pts[0], pts[-1]):
                    (fem if p["body"] == "femur_distal_r" else tib if p["body"] == "tibia_proximal_r" else []).append(p["location"])
        assert fem and tib and len(fem) == len(tib), name
        mean = lambda ps: [1e3 * sum(p[i] for p in ps) / len(ps) for i in range(3)]
        f.write(name + "," + ",".join("%.12g" % v for v in mean(fem) + mean(tib)) + "\n")
print("wrote", OUT)
