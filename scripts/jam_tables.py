#!/usr/bin/env python3
"""The tables of crates/genu-pipeline/validation/jam/README.md from the
folders scripts/validate_jam.sh writes (results/jam and its ablations),
standard library only:

    python3 scripts/jam_tables.py [RESULTS_DIR]

Per case one markdown table: quantity, unit, bound, then the RMS of every
run that has the case, in bold where it is outside its bound. Also copies
each run's rms.csv (and translation.csv where it has rows) into the
validation folder under the names the README gives.
"""
import csv
import pathlib
import shutil
import sys

ROOT = pathlib.Path(__file__).resolve().parent.parent
OUT = ROOT / "crates/genu-pipeline/validation/jam"
# (folder under RESULTS_DIR, column title, file stem in OUT)
RUNS = [
    ("jam", "default", "rms"),
    ("jam_ablation_no_dampers", "no dampers", "rms_ablation_no_dampers"),
    ("jam_ablation_tone0", "tone 0", "rms_ablation_tone0"),
    ("jam_ablation_no_gravity", "gravity off", "rms_ablation_nogravity"),
    ("jam_ablation_max_isometric", "a F_max muscles", "rms_ablation_max_isometric"),
    ("jam_ablation_opensim_wrap", "OpenSim's wrap", "rms_ablation_opensim_wrap"),
    ("jam_millard", "Millard 2012 muscles", "rms_millard"),
    ("jam_ablation_nonlinear", "nonlinear", "rms_ablation_nonlinear"),
    ("jam_ablation_variable_thickness", "variable thickness", "rms_ablation_variable_thickness"),
    ("jam_main_job_model", "main job's model", "rms_main_job_model"),
    ("jam_all_frames", "all frames", "rms_all_frames"),
    ("jam_all_frames_no_dampers", "all frames, no dampers", "rms_all_frames_no_dampers"),
    ("jam_ablation_volume_weighted", "cubic volume-weighted", "rms_ablation_volume_weighted"),
    ("jam_ablation_no_reserves", "no reserves", "rms_ablation_no_reserves"),
    ("jam_ablation_reference_muscle_forces", "COMAK's muscle forces", "rms_ablation_reference_muscle_forces"),
]


def read(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def main():
    results = pathlib.Path(sys.argv[1]) if len(sys.argv) > 1 else ROOT / "results"
    runs = []
    for folder, title, stem in RUNS:
        d = results / folder
        if not (d / "rms.csv").is_file():
            print(f"missing {d / 'rms.csv'}", file=sys.stderr)
            continue
        shutil.copyfile(d / "rms.csv", OUT / f"{stem}.csv")
        t = d / "translation.csv"
        if t.is_file() and len(read(t)) > 0:
            shutil.copyfile(t, OUT / f"{stem.replace('rms', 'translation', 1)}.csv")
        runs.append((title, {(r["case"], r["quantity"]): r for r in read(d / "rms.csv")}))
    cases = []
    for _, rows in runs:
        for case, _ in rows:
            if case not in cases:
                cases.append(case)
    for case in cases:
        have = [(t, rows) for t, rows in runs if any(c == case for c, _ in rows)]
        quantities = [q for c, q in have[0][1] if c == case]
        print(f"#### {case}\n")
        print("| quantity | unit | bound | " + " | ".join(t for t, _ in have) + " |")
        print("|---|---|---|" + "---:|" * len(have))
        for q in quantities:
            first = have[0][1][(case, q)]
            cells = []
            for _, rows in have:
                r = rows.get((case, q))
                if r is None:
                    cells.append("")
                    continue
                v = f"{float(r['rms']):.3f}"
                cells.append(f"**{v}**" if r["within"] == "false" else v)
            bound = f"{float(first['bound']):.2f}"
            print(f"| {q} | {first['unit']} | {bound} | " + " | ".join(cells) + " |")
        print()


if __name__ == "__main__":
    main()
