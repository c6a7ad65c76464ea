#!/usr/bin/env python3
"""Makes tests/fixtures/opensim-jam/walking_comak from OpenSim-JAM's COMAK
walking example (DATA_DIR/opensim-jam-examples: walking_comak and the
Lenhart 2015 reserve actuators), standard library only:

    python3 scripts/jam_walking_fixture.py DATA_DIR

- inputs/comak_settings.xml: the settings as run, with the three file
  paths pointing at the copies beside it and at the walking trial the
  repository ships (trials/lenhart2015_walk: its ExternalLoads and GRF);
- inputs/comak_ik/overground_17_ik.mot: COMAK's inverse kinematics output,
  every row and column, values rounded to 1e-6;
- inputs/lenhart2015_reserve_actuators.xml: the reserve actuators as run;
- results/walking_values.sto: the knee_r and pf_r coordinates of COMAK's
  results (degrees and metres);
- results/walking_force.sto: the muscle forces and every reserve that
  carries force in some frame.
"""
import pathlib
import re
import shutil
import sys

ROOT = pathlib.Path(__file__).resolve().parent.parent
OUT = ROOT / "tests/fixtures/opensim-jam/walking_comak"
KNEE = ("knee_flex_r", "knee_add_r", "knee_rot_r", "knee_tx_r", "knee_ty_r",
        "knee_tz_r", "pf_flex_r", "pf_rot_r", "pf_tilt_r", "pf_tx_r", "pf_ty_r",
        "pf_tz_r")


def read_sto(path):
    lines = path.read_text().splitlines()
    end = next(i for i, l in enumerate(lines) if l.strip() == "endheader")
    header = lines[end + 1].split("\t")
    rows = [[float(x) for x in l.split()] for l in lines[end + 2:] if l.strip()]
    return lines[:end + 1], header, rows


def write_sto(path, head, header, rows, keep, digits):
    cols = [i for i, h in enumerate(header) if keep(h)]
    head = [re.sub(r"^nColumns=\d+", f"nColumns={len(cols)}", l) for l in head]
    with path.open("w") as f:
        f.write("\n".join(head) + "\n")
        f.write("\t".join(header[i] for i in cols) + "\n")
        for r in rows:
            f.write("\t".join(f"{r[i]:.{digits}f}" for i in cols) + "\n")


def main():
    data = pathlib.Path(sys.argv[1]) / "opensim-jam-examples"
    src = data / "walking_comak"
    for d in ("inputs/comak_ik", "results"):
        (OUT / d).mkdir(parents=True, exist_ok=True)
    settings = (src / "inputs/comak_settings.xml").read_text()
    for tag, path in (
        ("coordinates_file", "comak_ik/overground_17_ik.mot"),
        ("external_loads_file",
         "../../../../../trials/lenhart2015_walk/overground_17_ext_loads.xml"),
        ("force_set_file", "lenhart2015_reserve_actuators.xml"),
    ):
        settings, n = re.subn(f"<{tag}>[^<]*</{tag}>", f"<{tag}>{path}</{tag}>", settings)
        assert n == 1, tag
    (OUT / "inputs/comak_settings.xml").write_text(settings)
    shutil.copyfile(data / "models-lenhart2015-reserve-actuators.xml",
                    OUT / "inputs/lenhart2015_reserve_actuators.xml")
    head, header, rows = read_sto(src / "inputs/comak_ik/overground_17_ik.mot")
    write_sto(OUT / "inputs/comak_ik/overground_17_ik.mot", head, header, rows,
              lambda h: True, 6)
    head, header, rows = read_sto(src / "results/walking_values.sto")
    write_sto(OUT / "results/walking_values.sto", head, header, rows,
              lambda h: h == "time" or h in KNEE, 8)
    head, header, rows = read_sto(src / "results/walking_force.sto")
    carries = {h for i, h in enumerate(header) if any(r[i] != 0.0 for r in rows)}
    write_sto(OUT / "results/walking_force.sto", head, header, rows,
              lambda h: h == "time" or not h.endswith("_reserve") or h in carries, 6)
    shutil.copyfile(src / "README-opensim-jam.md", OUT / "README-opensim-jam.md")


if __name__ == "__main__":
    main()
