#!/usr/bin/env python3
"""Fixtures for the scaling tests (crates/genu-scale/tests), from the
published OpenSim-JAM scaling chain of the Lenhart 2015 model.

Usage: python3 scripts/scale_fixtures.py DATA_DIR

DATA_DIR holds opensim-jam-examples/scale_generic_model/ (the unscaled model,
its marker set, the ScaleTool settings, scale_factors.xml and the model
OpenSim's ScaleTool wrote before marker placement),
lenhart2015-experiments/motion_analysis/static1.trc (the standing trial) and
lenhart2015/lenhart2015.osim (the model after marker placement).

Writes (with the licence files beside), with the Python standard library only (an independent reading of the
OpenSim files, not genu's importer):
- models/lenhart2015/opensim/: lenhart2015_unscaled.osim (its credits' bare
  '&' escaped), lenhart2015_unscaled_markers.xml, scale_settings.xml (copied;
  the unscaled model finds its meshes in Geometry/ there);
- tests/fixtures/scale/static1_0.95-1.15s.trc: the standing trial's frames
  from 0.95 to 1.15 s (the ScaleTool averages 1-1.1 s);
- tests/fixtures/scale/static1_opensim_pose.mot: the static pose OpenSim's
  MarkerPlacer fitted (copied);
- tests/fixtures/scale/lenhart2015_scaled_expected.json: what the ScaleTool
  produced: the scale factors at full precision (recovered from the scaled
  model: scaled / unscaled coordinates of every point fixed in a body, which
  agree to rounding) beside the 6 digits of scale_factors.xml; per body mass,
  mass centre and inertia; every joint's parent and child frame; the scale of
  each translational transform axis; every wrap object; every path point of
  every muscle and ligament; optimal fibre, tendon slack and ligament slack
  lengths; the markers scaled (no marker movement) and the markers placed
  (lenhart2015.osim).
"""

import json
import re
import shutil
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def nums(text):
    return [float(v) for v in text.split()]


def objects(parent, set_tag):
    s = parent.find(set_tag)
    if s is None:
        return []
    o = s.find("objects")
    return list(o) if o is not None else []


def body_of(socket):
    """'/bodyset/femur_r' -> 'femur_r'; '/ground' -> 'ground'; None for offsets."""
    socket = socket.strip()
    if socket.startswith("/bodyset/"):
        return socket[len("/bodyset/"):]
    if socket in ("/ground", "ground"):
        return "ground"
    if socket.startswith("../"):
        return body_of("/bodyset/" + socket.split("/")[-1])
    return None


def escape_amp(text):
    return re.sub(r"&(?!amp;|lt;|gt;|quot;|apos;|#)", "&amp;", text)


def parse(path):
    # The unscaled model's credits hold a bare '&', which OpenSim accepts.
    return ET.fromstring(escape_amp(Path(path).read_text()))


def read_model(path):
    m = parse(path).find("Model")
    out = {"bodies": {}, "joints": {}, "transform_scales": {}, "wraps": {},
           "paths": {}, "muscles": {}, "ligaments": {}, "markers": {}}
    for b in objects(m, "BodySet"):
        name = b.get("name")
        out["bodies"][name] = {
            "mass": float(b.findtext("mass")),
            "mass_center": nums(b.findtext("mass_center")),
            "inertia": nums(b.findtext("inertia")),
        }
        ws = b.find("WrapObjectSet")
        for w in (objects(b, "WrapObjectSet") if ws is not None else []):
            rec = {"body": name, "type": w.tag,
                   "translation": nums(w.findtext("translation") or "0 0 0"),
                   "xyz_body_rotation": nums(w.findtext("xyz_body_rotation") or "0 0 0")}
            for key in ("dimensions", "radius", "length", "inner_radius", "outer_radius"):
                if w.find(key) is not None:
                    rec[key] = nums(w.findtext(key))
                    # Digits as printed: the ScaleTool writes some dimensions
                    # with 6 significant digits only.
                    rec[key + "_text"] = w.findtext(key).strip()
            out["wraps"][w.get("name")] = rec
    for j in objects(m, "JointSet"):
        frames = {}
        for f in (j.find("frames") if j.find("frames") is not None else []):
            frames[f.get("name")] = {
                "body": body_of(f.findtext("socket_parent")),
                "translation": nums(f.findtext("translation")),
                "orientation": nums(f.findtext("orientation")),
            }
        rec = {}
        for side in ("parent", "child"):
            sock = j.findtext("socket_%s_frame" % side).strip()
            if sock in frames:
                rec[side] = frames[sock]
            else:
                rec[side] = {"body": body_of(sock), "translation": [0.0] * 3,
                             "orientation": [0.0] * 3}
            if rec[side]["body"] is None:
                sys.exit("%s: joint %s frame %s is not fixed in a body" % (path, j.get("name"), sock))
        out["joints"][j.get("name")] = rec
        st = j.find("SpatialTransform")
        if st is not None:
            scales = []
            for ax in ("translation1", "translation2", "translation3"):
                t = st.find("TransformAxis[@name='%s']" % ax)
                mf = t.find("MultiplierFunction")
                scales.append(float(mf.findtext("scale")) if mf is not None else 1.0)
            out["transform_scales"][j.get("name")] = scales
    for f in objects(m, "ForceSet"):
        gp = f.find("GeometryPath")
        if gp is None:
            continue
        pts = []
        for p in objects(gp, "PathPointSet"):
            pts.append({"body": body_of(p.findtext("socket_parent_frame")),
                        "location": nums(p.findtext("location"))})
        out["paths"][f.get("name")] = pts
        if f.find("tendon_slack_length") is not None:
            out["muscles"][f.get("name")] = {
                "optimal_fiber_length": float(f.findtext("optimal_fiber_length")),
                "tendon_slack_length": float(f.findtext("tendon_slack_length")),
            }
        elif f.find("slack_length") is not None:
            out["ligaments"][f.get("name")] = float(f.findtext("slack_length"))
    for mk in objects(m, "MarkerSet"):
        out["markers"][mk.get("name")] = {
            "body": body_of(mk.findtext("socket_parent_frame")),
            "location": nums(mk.findtext("location")),
            "fixed": (mk.findtext("fixed") or "false").strip() == "true",
        }
    return out


def read_markers(path):
    ms = parse(path).find("MarkerSet")
    out = {}
    for mk in ms.find("objects"):
        out[mk.get("name")] = {
            "body": body_of(mk.findtext("socket_parent_frame")),
            "location": nums(mk.findtext("location")),
            "fixed": (mk.findtext("fixed") or "false").strip() == "true",
        }
    return out


def recover_factors(unscaled, scaled, printed):
    """Per body and axis: scaled / unscaled over every point fixed in the body."""
    samples = {}

    def add(body, a, b):
        for k in range(3):
            if abs(a[k]) > 1e-3:
                samples.setdefault(body, [[], [], []])[k].append(b[k] / a[k])

    for name, b in unscaled["bodies"].items():
        add(name, b["mass_center"], scaled["bodies"][name]["mass_center"])
    for name, j in unscaled["joints"].items():
        for side in ("parent", "child"):
            add(j[side]["body"], j[side]["translation"], scaled["joints"][name][side]["translation"])
    for name, w in unscaled["wraps"].items():
        add(w["body"], w["translation"], scaled["wraps"][name]["translation"])
    for name, pts in unscaled["paths"].items():
        for p, q in zip(pts, scaled["paths"][name]):
            add(p["body"], p["location"], q["location"])
    for name, mk in unscaled["markers"].items():
        add(mk["body"], mk["location"], scaled["markers"][name]["location"])
    factors = {}
    for body in unscaled["bodies"]:
        f = []
        for k in range(3):
            s = samples.get(body, [[], [], []])[k]
            if not s:
                f.append(None)
                continue
            s.sort()
            mid = s[len(s) // 2]
            spread = max(abs(v - mid) for v in s)
            if spread > 1e-12 * abs(mid):
                sys.exit("body %s axis %d: ratios disagree by %g" % (body, k, spread))
            if abs(mid - printed[body][k]) > 5e-6 * abs(mid):
                sys.exit("body %s axis %d: %r is not %r to 6 digits" % (body, k, mid, printed[body][k]))
            f.append(mid)
        # An axis without a sample (no point off that axis) of a body scaled
        # alike on all axes (as printed) takes the other axes' factor.
        known = [v for v in f if v is not None]
        if None in f:
            if not known or len(set(printed[body])) != 1:
                sys.exit("body %s: no sample for an axis" % body)
            f = [known[0] if v is None else v for v in f]
        factors[body] = f
    return factors


def main():
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    data = Path(sys.argv[1])
    chain = data / "opensim-jam-examples" / "scale_generic_model"
    osim_dir = ROOT / "models" / "lenhart2015" / "opensim"
    for f in ("lenhart2015_unscaled_markers.xml", "scale_settings.xml"):
        shutil.copyfile(chain / f, osim_dir / f)
    licence = data / "opensim-jam-examples" / "LICENSE-opensim-jam.txt"
    shutil.copyfile(licence, osim_dir / licence.name)
    # The unscaled model with its credits' bare '&' escaped (OpenSim's reader
    # accepts it, XML does not); nothing else changes.
    raw = (chain / "lenhart2015_unscaled.osim").read_bytes()
    (osim_dir / "lenhart2015_unscaled.osim").write_bytes(re.sub(rb"&(?!amp;|lt;|gt;|quot;|apos;|#)", b"&amp;", raw))
    out_dir = ROOT / "tests" / "fixtures" / "scale"
    out_dir.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(licence, out_dir / licence.name)
    shutil.copyfile(data / "lenhart2015-experiments" / "LICENSE", out_dir / "LICENSE-jam-resources.txt")
    # The static pose OpenSim's MarkerPlacer wrote.
    shutil.copyfile(chain / "static1.mot", out_dir / "static1_opensim_pose.mot")

    # The standing trial, 0.95-1.15 s, header rewritten for the frame count.
    lines = (data / "lenhart2015-experiments" / "motion_analysis" / "static1.trc").read_text().splitlines()
    rows = [l for l in lines[5:] if l.strip() and 0.95 - 1e-9 <= float(l.split("\t")[1]) <= 1.15 + 1e-9]
    head = lines[2].split("\t")
    keys = lines[1].split("\t")
    head[keys.index("NumFrames")] = str(len(rows))
    (out_dir / "static1_0.95-1.15s.trc").write_text(
        "\n".join(lines[:2] + ["\t".join(head)] + lines[3:5] + rows) + "\n")

    printed = {}
    for s in ET.parse(chain / "scale_factors.xml").getroot().iter("Scale"):
        printed[s.findtext("segment").strip()] = nums(s.findtext("scales"))
    unscaled = read_model(chain / "lenhart2015_unscaled.osim")
    unscaled["markers"] = read_markers(chain / "lenhart2015_unscaled_markers.xml")
    scaled = read_model(chain / "lenhart2015_scaled_no_marker_movement.osim")
    placed = read_model(data / "lenhart2015" / "lenhart2015.osim")["markers"]
    factors = recover_factors(unscaled, scaled, printed)
    expected = {
        "source": "OpenSim-JAM scale_generic_model: ScaleTool on static1.trc, 1-1.1 s, 62 kg",
        "factors": factors,
        "factors_printed": {b: printed[b] for b in unscaled["bodies"]},
        "scaled": scaled,
        "placed_markers": placed,
    }
    (out_dir / "lenhart2015_scaled_expected.json").write_text(json.dumps(expected, indent=1) + "\n")
    print("wrote", out_dir, "and", osim_dir)


if __name__ == "__main__":
    main()
