"""Shared helpers for the OpenSim 4.6 fixture scripts.

The committed Lenhart 2015 model uses the Smith2018 contact classes, which the
OpenSim 4.6 Python package does not register. `stripped_model_path` writes a
temporary copy without every element whose class OpenSim cannot instantiate,
so the committed .osim is never touched.
"""
import os
import tempfile
import xml.etree.ElementTree as ET

import numpy as np
import opensim as osim

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
MODEL_DIR = os.path.join(ROOT, "models", "lenhart2015", "opensim")
MODEL = os.path.join(MODEL_DIR, "lenhart2015.osim")
TRIAL_DIR = os.path.join(ROOT, "trials", "lenhart2015_walk")
FIXTURES = os.path.join(ROOT, "tests", "fixtures", "opensim")

osim.Logger.setLevelString(os.environ.get("GENU_OSIM_LOG", "error"))


def fmt(x):
    """Full-precision float text (round-trips through f64 parsing)."""
    return "%.17g" % (x + 0.0)  # + 0.0 turns -0 into 0


def _registered(tag):
    try:
        return osim.OpenSimObject.getDefaultInstanceOfType(tag) is not None
    except Exception:
        return False


# Coordinates the IK/ID/SO fixtures lock at their defaults: the knee_r
# secondary coordinates, all pf_r coordinates (issues 3 and 5), and the left
# patella's pf_l coordinates (no marker or load sees them).
LOCKED = [
    "knee_add_r", "knee_rot_r", "knee_tx_r", "knee_ty_r", "knee_tz_r",
    "pf_flex_r", "pf_rot_r", "pf_tilt_r", "pf_tx_r", "pf_ty_r", "pf_tz_r",
    "pf_l_r3", "pf_l_tx", "pf_l_ty",
]


def stripped_model_path(tmpdir=None, drop=(), lock=(), disable=()):
    """Write a copy of the model without the classes OpenSim 4.6 lacks.

    `drop` names extra element classes to remove; `lock` names coordinates to
    lock at their default values; `disable` names force classes whose
    appliesForce is set false. Returns (path of the copy, list of
    (class, name) removed).
    """
    tmpdir = tmpdir or tempfile.mkdtemp(prefix="genu_osim_")
    tree = ET.parse(MODEL)
    removed = []
    cache = {}

    def walk(parent):
        for child in list(parent):
            tag = child.tag
            if isinstance(tag, str) and tag[:1].isupper() and tag != "OpenSimDocument":
                if tag not in cache:
                    cache[tag] = _registered(tag)
                if not cache[tag] or tag in drop:
                    removed.append((tag, child.get("name")))
                    parent.remove(child)
                    continue
            walk(child)

    walk(tree.getroot())
    found = set()
    for c in tree.getroot().iter("Coordinate"):
        if c.get("name") in lock:
            c.find("locked").text = "true"
            found.add(c.get("name"))
    if set(lock) - found:
        raise ValueError(f"coordinates to lock not in the model: {set(lock) - found}")
    for cls in disable:
        for f in tree.getroot().iter(cls):
            el = f.find("appliesForce")
            if el is None:
                el = ET.SubElement(f, "appliesForce")
            el.text = "false"
    out = os.path.join(tmpdir, "lenhart2015_stripped.osim")
    tree.write(out, encoding="UTF-8", xml_declaration=True)
    geo = os.path.join(tmpdir, "Geometry")
    if not os.path.exists(geo):
        os.symlink(os.path.join(MODEL_DIR, "Geometry"), geo)
    return out, removed


def filtered_splines(mot_path, model, cutoff_hz):
    """The coordinates as InverseDynamicsTool and AnalyzeTool (4.x) filter
    them: pad by half the length, lowpassIIR at the cut-off, degrees to
    radians, then quintic GCV splines (smoothing 0: interpolating)."""
    st = osim.Storage(mot_path)
    st.pad(st.getSize() // 2)
    st.lowpassIIR(cutoff_hz)
    if st.isInDegrees():
        model.getSimbodyEngine().convertDegreesToRadians(st)
    return osim.GCVSplineSet(5, st)


def write_table(path, times, names, rows):
    """A full-precision CSV: time, then one column per name."""
    with open(path, "w") as f:
        f.write("time," + ",".join(names) + "\n")
        for t, r in zip(times, rows):
            f.write(fmt(t) + "," + ",".join(fmt(v) for v in r) + "\n")


def read_sto(path):
    """Column labels and the numbers of an OpenSim .sto/.mot file."""
    lines = open(path).read().splitlines()
    h = next(i for i, l in enumerate(lines) if l.strip() == "endheader")
    cols = [c.strip() for c in lines[h + 1].split("\t")]
    data = np.array([[float(v) for v in l.split("\t")] for l in lines[h + 2:] if l.strip()])
    return cols, data
