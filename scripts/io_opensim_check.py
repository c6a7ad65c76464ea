#!/usr/bin/env python3
"""Check that OpenSim opens the files genu-io writes, and reads the same numbers.

    cargo run -p genu-io --release --example io_samples -- OUT_DIR
    python3 scripts/io_opensim_check.py OUT_DIR

Needs the opensim Python package (4.x). Prints one line per check and exits
non-zero if any disagrees. The C3D is read by OpenSim's C3DFileAdapter (when the
OpenSim build has one) and by ezc3d (when installed), and compared with the GRF
.mot genu-io computed from the same C3D; markers with the TRC.
"""
import math
import os
import sys

import opensim as osim

out = sys.argv[1]
p = lambda name: os.path.join(out, name)
fails = 0


def check(what, ok, detail=""):
    global fails
    print(("ok   " if ok else "FAIL ") + what + (f"  ({detail})" if detail else ""))
    fails += 0 if ok else 1


trc = osim.TimeSeriesTableVec3(p("trial.trc"))
check("TRC opens", trc.getNumRows() == 100 and trc.getNumColumns() == 3, f"{trc.getNumRows()} x {trc.getNumColumns()}")
md = osim.MarkerData(p("trial.trc"))
check("TRC as MarkerData", md.getNumFrames() == 100 and md.getUnits().getAbbreviation() == "mm")
knee = trc.getDependentColumn("RKNE")
check("TRC gap is NaN", math.isnan(knee[41][0]) and not math.isnan(knee[39][0]))

grf = osim.Storage(p("trial_grf.mot"))
check("GRF .mot opens as Storage", grf.getSize() == 1000, f"{grf.getSize()} rows")
q = osim.Storage(p("trial_coordinates.mot"))
check("coordinates .mot in degrees", q.isInDegrees() and q.getSize() == 100)
sto = osim.TimeSeriesTable(p("trial_coordinates.mot"))
check("coordinates via STOFileAdapter", abs(sto.getDependentColumn("pelvis_ty")[5] - 0.93) < 1e-12)
el = osim.ExternalLoads(p("trial_ext_loads.xml"), True)
check("ExternalLoads XML opens", el.getSize() == 1 and el.get(0).get_applied_to_body() == "calcn_r")

def grf_column(name):
    a = osim.ArrayDouble()
    grf.getDataColumn(name, a)
    return [a.get(i) for i in range(a.getSize())]


vy, px, pz, ty = (grf_column(n) for n in ("ground_force_1_vy", "ground_force_1_px", "ground_force_1_pz", "ground_torque_1_y"))
loaded = range(100, 1000)


def compare_c3d(reader, rasi, f, cop, tz):
    """rasi: (frames, 3) mm; f, cop, tz: per sample, load on the plate (N), COP (mm), free moment (N mm)."""
    rasi_trc = trc.getDependentColumn("RASI")
    worst = max(abs(rasi[i][k] - rasi_trc[i][k]) for i in range(100) for k in range(3))
    check(f"{reader}: C3D markers = TRC markers", worst < 1e-3, f"worst {worst:.2e} mm")
    wf = max(abs(-f[i][1] - vy[i]) for i in loaded)
    wp = max(max(abs(cop[i][0] * 1e-3 - px[i]), abs(cop[i][2] * 1e-3 - pz[i])) for i in loaded)
    wt = max(abs(-tz[i][1] * 1e-3 - ty[i]) for i in loaded)
    check(f"{reader}: C3D vertical force = genu's (reaction sign)", wf < 1e-2, f"worst {wf:.2e} N")
    check(f"{reader}: C3D centre of pressure = genu's", wp < 1e-5, f"worst {wp:.2e} m")
    check(f"{reader}: C3D free moment = genu's", wt < 1e-3, f"worst {wt:.2e} N m")


if hasattr(osim, "C3DFileAdapter"):
    adapter = osim.C3DFileAdapter()
    adapter.setLocationForForceExpression(osim.C3DFileAdapter.ForceLocation_CenterOfPressure)
    tables = adapter.read(p("trial.c3d"))
    markers = adapter.getMarkersTable(tables)
    forces = adapter.getForcesTable(tables)
    labels = list(forces.getColumnLabels())
    col = lambda k: forces.getDependentColumn(labels[k])
    r = markers.getDependentColumn("RASI")
    compare_c3d("OpenSim", [[r[i][k] for k in range(3)] for i in range(100)], col(0), col(1), col(2))
else:
    print("skip OpenSim C3D: this OpenSim build has no C3DFileAdapter")

try:
    import ezc3d
except ImportError:
    ezc3d = None
if ezc3d is not None:
    c = ezc3d.c3d(p("trial.c3d"), extract_forceplat_data=True)
    pts = c["data"]["points"]
    k = list(c["parameters"]["POINT"]["LABELS"]["value"]).index("RASI")
    pf = c["data"]["platform"][0]
    check("ezc3d: plate units", pf["unit_moment"] == "Nmm" and pf["unit_position"] == "mm")
    compare_c3d("ezc3d", pts[:3, k, :].T.tolist(), pf["force"].T.tolist(), pf["center_of_pressure"].T.tolist(), pf["Tz"].T.tolist())
    long = ezc3d.c3d(p("long.c3d"))["data"]["points"]
    n = long.shape[2]
    check("ezc3d: 70001-frame C3D", n == 70001 and abs(long[0, 0, n - 1] - (n - 1) * 0.01) < 1e-3, f"{n} frames read, x at the last {long[0, 0, n - 1]:.4f} mm")
sys.exit(1 if fails else 0)
