#!/usr/bin/env python3
"""Write the small C3D and filter fixtures of the genu-io tests with independent tools.

C3D files come from ezc3d (pip install ezc3d), one integer-format file from
the independent pure-Python writer py-c3d (pip install c3d); the values the Rust tests compare
against are what ezc3d itself reads back (points in the file's units, analog
after scale/offset, and ezc3d's own force-platform module for force, centre of
pressure and free moment), stored in a JSON beside each file. The Butterworth
fixture comes from scipy.signal (butter + filtfilt with its default odd
padding of 3*(max(len(a),len(b))-1) samples).

Run from the repository root:  python3 scripts/io_fixtures.py
"""
import json
import os

import numpy as np
import c3d as pyc3d
import ezc3d
import scipy.signal

OUT = os.path.join("tests", "fixtures", "io")


def points_array(xyz):
    """xyz: (frames, markers, 3) with NaN for missing -> ezc3d (4, markers, frames)."""
    f, m, _ = xyz.shape
    arr = np.ones((4, m, f))
    arr[:3] = np.transpose(xyz, (2, 1, 0))
    return arr


def readback(path, platforms=False):
    c = ezc3d.c3d(path, extract_forceplat_data=platforms)
    p = c["data"]["points"]
    res = c["data"]["meta_points"]["residuals"]
    out = {
        "point_rate": float(c["parameters"]["POINT"]["RATE"]["value"][0]),
        "point_units": c["parameters"]["POINT"]["UNITS"]["value"][0] if c["parameters"]["POINT"]["UNITS"]["value"] else "",
        "labels": list(c["parameters"]["POINT"]["LABELS"]["value"]),
        # [frame][marker] = [x, y, z] or null, in the file's units
        "points": [
            [
                None if (np.isnan(p[0, m, f]) or res[0, m, f] < 0) else [float(p[0, m, f]), float(p[1, m, f]), float(p[2, m, f])]
                for m in range(p.shape[1])
            ]
            for f in range(p.shape[2])
        ],
    }
    a = c["data"]["analogs"]
    if a.size:
        out["analog_rate"] = float(c["parameters"]["ANALOG"]["RATE"]["value"][0])
        out["analog_labels"] = list(c["parameters"]["ANALOG"]["LABELS"]["value"])
        out["analogs"] = a[0].tolist()  # [channel][sample]
    if platforms:
        out["platforms"] = []
        for pf in c["data"]["platform"]:
            out["platforms"].append({
                "unit_force": pf["unit_force"],
                "unit_moment": pf["unit_moment"],
                "unit_position": pf["unit_position"],
                # [sample][xyz], force on the plate, lab frame, as ezc3d computes it
                "force": pf["force"].T.tolist(),
                "moment": pf["moment"].T.tolist(),
                "center_of_pressure": pf["center_of_pressure"].T.tolist(),
                "Tz": pf["Tz"].T.tolist(),
            })
    return out


def nan_to_none(obj):
    """JSON has no NaN: write null (ezc3d gives NaN COP where the vertical force is 0)."""
    if isinstance(obj, float) and np.isnan(obj):
        return None
    if isinstance(obj, list):
        return [nan_to_none(v) for v in obj]
    if isinstance(obj, dict):
        return {k: nan_to_none(v) for k, v in obj.items()}
    return obj


def write_json(name, obj):
    obj = nan_to_none(obj)
    with open(os.path.join(OUT, name), "w") as fh:
        json.dump(obj, fh, indent=None, separators=(",", ":"))
        fh.write("\n")


def markers_mm():
    """Three markers in mm at 100 Hz; marker 2 missing on frames 3-4 (NaN)."""
    nf = 12
    t = np.arange(nf) / 100.0
    xyz = np.zeros((nf, 3, 3))
    xyz[:, 0] = np.c_[100 + 10 * t, 200 + 0 * t, 900 + 50 * np.sin(2 * np.pi * t)]
    xyz[:, 1] = np.c_[-50.5 + 0 * t, 320.25 + 5 * t, 1000 - 30 * t]
    xyz[:, 2] = np.c_[12.0 + t, -7.5 + t, 80.0 + t]
    xyz[3:5, 1] = np.nan
    c = ezc3d.c3d()
    c["parameters"]["POINT"]["RATE"]["value"] = [100.0]
    c["parameters"]["POINT"]["LABELS"]["value"] = ("RASI", "LASI", "RTOE")
    c["parameters"]["POINT"]["UNITS"]["value"] = ["mm"]
    c["data"]["points"] = points_array(xyz)
    path = os.path.join(OUT, "markers_mm.c3d")
    c.write(path)
    write_json("markers_mm.json", readback(path))


def plate(kind):
    """One plate of type 2 (or 4 with a CAL_MATRIX), 6 channels at 1000 Hz under
    two markers at 100 Hz, mm units; one extra analog channel with scale 2."""
    nf, spf = 8, 10
    ns = nf * spf
    ts = np.arange(ns) / 1000.0
    # Raw channel values in plate coordinates (plate z points down): Fx Fy Fz Mx My Mz (N, N mm).
    fz = 600 + 100 * np.sin(2 * np.pi * 5 * ts)
    fz[:7] = 0.0  # unloaded start: COP undefined there
    fx = 20 * np.cos(2 * np.pi * 3 * ts)
    fy = -15 + 5 * ts
    mx = 600 * (40 + 30 * ts) + 0 * fz
    my = -600 * (-25 + 60 * ts)
    mz = 1500 * np.sin(2 * np.pi * 2 * ts)
    ch = np.vstack([fx, fy, fz, mx, my, mz])
    extra = 0.5 * np.arange(ns) / ns
    c = ezc3d.c3d()
    xyz = np.zeros((nf, 2, 3))
    xyz[:, 0] = [100.0, 200.0, 50.0]
    xyz[:, 1] = [-100.0, 250.0, 60.0]
    c["parameters"]["POINT"]["RATE"]["value"] = [100.0]
    c["parameters"]["POINT"]["LABELS"]["value"] = ("RHEE", "RTOE")
    c["parameters"]["POINT"]["UNITS"]["value"] = ["mm"]
    c["data"]["points"] = points_array(xyz)
    c["parameters"]["ANALOG"]["RATE"]["value"] = [1000.0]
    c["parameters"]["ANALOG"]["LABELS"]["value"] = ("Fx1", "Fy1", "Fz1", "Mx1", "My1", "Mz1", "EMG1")
    c["parameters"]["ANALOG"]["UNITS"]["value"] = ["N", "N", "N", "Nmm", "Nmm", "Nmm", "V"]
    c["parameters"]["ANALOG"]["SCALE"]["value"] = [1.0] * 6 + [2.0]
    c["parameters"]["ANALOG"]["OFFSET"]["value"] = [0] * 7
    if kind == 4:
        cal = np.eye(6)
        cal[0, 1] = 0.02
        cal[2, 2] = 1.05
        cal[5, 0] = 0.5
        # The file holds raw channels; data_lab = CAL @ raw, so store raw = CAL^-1 @ ch.
        raw = np.linalg.solve(cal, ch)
    else:
        raw = ch
    c["data"]["analogs"] = np.vstack([raw, extra[None, :] / 2.0])[None, :, :]
    fp = c["parameters"]["FORCE_PLATFORM"]
    fp["USED"]["value"] = [1]
    fp["TYPE"]["value"] = [kind]
    # Corners +x+y, -x+y, -x-y, +x-y of the plate frame, in the lab (mm), plate z down.
    corners = np.array([[232.0, 508.0, 0.0], [-232.0, 508.0, 0.0], [-232.0, 0.0, 0.0], [232.0, 0.0, 0.0]])
    # Rotate the plate in the lab so plate x = -lab y, plate y = -lab x (z down), offset.
    rot = np.array([[0.0, -1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
    local = np.array([[232.0, 254.0, 0.0], [-232.0, 254.0, 0.0], [-232.0, -254.0, 0.0], [232.0, -254.0, 0.0]])
    corners = (rot @ local.T).T + np.array([300.0, 500.0, 0.0])
    fp["CORNERS"]["value"] = corners.T[:, :, None]
    fp["ORIGIN"]["value"] = np.array([[1.5], [-2.0], [-38.0]])
    fp["CHANNEL"]["value"] = np.array([[1], [2], [3], [4], [5], [6]], dtype=np.int32)
    if kind == 4:
        fp["CAL_MATRIX"]["value"] = cal.reshape(6, 6, 1)
    fp["ZERO"]["value"] = [1, 0]
    path = os.path.join(OUT, f"plate_type{kind}.c3d")
    c.write(path)
    write_json(f"plate_type{kind}.json", readback(path, platforms=True))


def unusual():
    """Metres, empty DESCRIPTIONS and UNITS of ANALOG, a user group with an empty
    parameter and a long description, no analog data."""
    nf = 5
    xyz = np.zeros((nf, 2, 3))
    xyz[:, 0] = [0.1, 0.2, 0.3]
    xyz[:, 1] = [1.0, -1.0, 0.5]
    xyz[:, 1, 2] += np.arange(nf) * 0.001
    xyz[2, 0] = np.nan
    c = ezc3d.c3d()
    c["parameters"]["POINT"]["RATE"]["value"] = [50.0]
    c["parameters"]["POINT"]["LABELS"]["value"] = ("A", "B")
    c["parameters"]["POINT"]["UNITS"]["value"] = ["m"]
    c["parameters"]["POINT"]["DESCRIPTIONS"]["value"] = ()
    c["data"]["points"] = points_array(xyz)
    c.add_parameter("SUBJECTS", "NAMES", ["subj"], "who")
    c.add_parameter("SUBJECTS", "EMPTY_NUMBERS", np.zeros((0,)), "an empty float array")
    c.add_parameter("MANUFACTURER", "SOFTWARE", "genu fixture " + "x" * 60, "d" * 100)
    path = os.path.join(OUT, "unusual_m.c3d")
    c.write(path)
    write_json("unusual_m.json", readback(path))


def integer_format():
    """Integer data (positive POINT:SCALE 0.1) in cm, written by py-c3d, with analog
    offsets, scales and a general scale; marker P2 invalid (residual -1) on frame 3.
    Expected points are ezc3d's reading. For analog data the two readers
    disagree on the channel with a negative offset (A2, offset -3): py-c3d
    applies the C3D manual's (raw - offset) * scale * gen_scale with the signed
    offset, ezc3d 1.7.2 acts as if the offset were +3. Both readings are stored;
    the tests follow the manual (py-c3d) and check ezc3d on the other channels."""
    w = pyc3d.Writer(point_rate=50.0, analog_rate=200.0, point_scale=0.1, point_units="cm  ")
    w.set_point_labels(["P1", "P2"])
    w.set_analog_labels(["A1", "A2", "A3"])
    w.set_analog_scales([0.5, 2.0, 1.0])
    w.set_analog_offsets([10, -3, 0])
    w.set_analog_general_scale(0.1)
    frames = []
    for f in range(6):
        pts = np.array([[10.0 + f, 20.5, -3.2, 0.5, 0], [1.0, 2.0, 3.0, -1.0 if f == 2 else 0.2, 0]])
        an = np.array([[100 + f, 101, 102, 103], [5, 6, 7, 8 + f], [0, 1, 2, 3]], dtype=float)
        frames.append((pts, an))
    w.add_frames(frames)
    path = os.path.join(OUT, "integer_cm.c3d")
    with open(path, "wb") as fh:
        w.write(fh)
    out = readback(path)
    with open(path, "rb") as fh:
        r = pyc3d.Reader(fh)
        per_frame = [a for _, _, a in r.read_frames()]
    out["analogs_pyc3d"] = np.hstack(per_frame).tolist()
    write_json("integer_cm.json", out)


def butterworth():
    """scipy filtfilt of a 4th-order (2x2nd-order zero lag) low-pass: the signal is
    a step plus two sines, 200 samples at 100 Hz, cut-off 6 Hz."""
    fs, fc, n = 100.0, 6.0, 200
    t = np.arange(n) / fs
    x = np.sin(2 * np.pi * 1.5 * t) + 0.3 * np.sin(2 * np.pi * 20 * t) + (t > 1.0) * 0.5 + 0.2 * t
    b, a = scipy.signal.butter(2, fc / (fs / 2.0))
    y = scipy.signal.filtfilt(b, a, x)
    # Our edge handling (odd reflection of a longer pad) differs from scipy's default 6-sample pad;
    # also store scipy with padlen = 3 * fs / fc (the same as ours) to compare the whole record.
    pad = int(round(3 * fs / fc))
    y_pad = scipy.signal.filtfilt(b, a, x, padtype="odd", padlen=pad)
    write_json("butterworth_scipy.json", {
        "fs": fs, "fc": fc, "b": b.tolist(), "a": a.tolist(), "x": x.tolist(),
        "y_default": y.tolist(), "padlen": pad, "y_padlen": y_pad.tolist(),
        "scipy": scipy.__version__,
    })


if __name__ == "__main__":
    os.makedirs(OUT, exist_ok=True)
    markers_mm()
    plate(2)
    plate(4)
    unusual()
    integer_format()
    butterworth()
    print("fixtures written to", OUT)
