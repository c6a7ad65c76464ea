#!/usr/bin/env python3
"""Compares two genu results folders cell by cell.

    python3 scripts/compare_results.py BEFORE AFTER [--rtol 1e-9]

Every CSV, STO, MOT and TOML file of either folder is matched by its path
relative to the folder. Tables (CSV comma-separated; STO and MOT after their
`endheader`, tab-separated) are compared by header and cell: numbers by the
relative difference |a - b| / max(|a|, |b|) (0 when both are 0; NaN equal to
NaN), text exactly. Other files (TOML) are compared token by token in the
same way. Columns and files that record the run rather than its results
(timings, dates) are left out by name (--exclude-column, --exclude-file).

Prints the largest relative difference per file kind (the file name's
longest `_`-suffix shared by at least two files), and each file or cell
beyond the tolerance; the exit code is 1 when any is found, else 0.
"""

import argparse
import math
import re
import sys
from pathlib import Path

DEFAULT_COLUMNS = ["elapsed_ms", "mko_s", "fdk_s", "wall_s"]
DEFAULT_FILES = ["run.toml", "report.html", "INCOMPLETE"]
SUFFIXES = {".csv", ".sto", ".mot", ".toml"}


def number(text):
    try:
        return float(text)
    except ValueError:
        return None


def relative(a, b):
    if math.isnan(a) and math.isnan(b):
        return 0.0
    if a == b:
        return 0.0
    scale = max(abs(a), abs(b))
    return math.inf if not math.isfinite(scale) else abs(a - b) / scale


def read_table(path):
    lines = path.read_text().splitlines()
    if path.suffix in (".sto", ".mot"):
        end = next((i for i, l in enumerate(lines) if l.strip() == "endheader"), None)
        if end is None:
            return None
        rows = [l.split("\t") for l in lines[end + 1 :] if l.strip()]
    else:
        rows = [l.split(",") for l in lines if l.strip()]
    return rows


def kind_of(name, names):
    candidates = [name] + [name[i:] for i, c in enumerate(name) if c == "_"]
    for c in candidates:
        if sum(1 for n in names if n.endswith(c)) >= 2:
            return c
    return name


def compare_cells(a, b, where, rtol, problems):
    """Largest relative difference of two cells; differences beyond rtol recorded."""
    x, y = number(a), number(b)
    if x is None or y is None:
        if a.strip() != b.strip():
            problems.append(f"{where}: '{a}' != '{b}'")
            return math.inf
        return 0.0
    r = relative(x, y)
    if r > rtol:
        problems.append(f"{where}: {a} != {b} (relative {r:.3g})")
    return r


def compare_tables(ta, tb, rel, excluded, rtol, problems):
    if not ta or not tb:
        problems.append(f"{rel}: no table")
        return math.inf
    ha, hb = ta[0], tb[0]
    if ha != hb:
        problems.append(f"{rel}: headers differ")
        return math.inf
    if len(ta) != len(tb):
        problems.append(f"{rel}: {len(ta) - 1} rows against {len(tb) - 1}")
        return math.inf
    keep = [k for k, h in enumerate(ha) if h.strip() not in excluded]
    worst = 0.0
    for i, (ra, rb) in enumerate(zip(ta[1:], tb[1:]), start=1):
        if len(ra) != len(rb):
            problems.append(f"{rel} row {i}: {len(ra)} cells against {len(rb)}")
            worst = math.inf
            continue
        for k in keep:
            if k < len(ra):
                where = f"{rel} row {i} column {ha[k].strip()}"
                worst = max(worst, compare_cells(ra[k], rb[k], where, rtol, problems))
    return worst


def compare_tokens(pa, pb, rel, rtol, problems):
    split = re.compile(r"[\s=,\[\]\"']+")
    a = [t for t in split.split(pa.read_text()) if t]
    b = [t for t in split.split(pb.read_text()) if t]
    if len(a) != len(b):
        problems.append(f"{rel}: {len(a)} tokens against {len(b)}")
        return math.inf
    worst = 0.0
    for k, (x, y) in enumerate(zip(a, b)):
        worst = max(worst, compare_cells(x, y, f"{rel} token {k + 1}", rtol, problems))
    return worst


def files(root, excluded):
    return {
        p.relative_to(root).as_posix(): p
        for p in root.rglob("*")
        if p.is_file() and p.suffix in SUFFIXES and p.name not in excluded
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("before", type=Path)
    ap.add_argument("after", type=Path)
    ap.add_argument("--rtol", type=float, default=1e-9)
    ap.add_argument("--exclude-column", action="append", default=list(DEFAULT_COLUMNS))
    ap.add_argument("--exclude-file", action="append", default=list(DEFAULT_FILES))
    ap.add_argument("--max-listed", type=int, default=20, help="differences listed at most")
    args = ap.parse_args()
    for d in (args.before, args.after):
        if not d.is_dir():
            sys.exit(f"error: no results folder {d}")
    fa = files(args.before, set(args.exclude_file))
    fb = files(args.after, set(args.exclude_file))
    problems = [f"only in {args.before}: {r}" for r in sorted(fa.keys() - fb.keys())]
    problems += [f"only in {args.after}: {r}" for r in sorted(fb.keys() - fa.keys())]
    names = [Path(r).name for r in fa]
    worst = {}
    counts = {}
    excluded = set(args.exclude_column)
    for rel in sorted(fa.keys() & fb.keys()):
        pa, pb = fa[rel], fb[rel]
        if pa.suffix == ".toml":
            w = compare_tokens(pa, pb, rel, args.rtol, problems)
        else:
            w = compare_tables(read_table(pa), read_table(pb), rel, excluded, args.rtol, problems)
        kind = kind_of(pa.name, names)
        worst[kind] = max(worst.get(kind, 0.0), w)
        counts[kind] = counts.get(kind, 0) + 1
    print(f"{'file kind':<32} {'files':>5} {'largest relative difference':>28}")
    for kind in sorted(worst):
        print(f"{kind:<32} {counts[kind]:>5} {worst[kind]:>28.3g}")
    print(f"{len(fa.keys() & fb.keys())} files compared (tolerance {args.rtol:g} relative; "
          f"columns left out: {', '.join(sorted(excluded))})")
    for p in problems[: args.max_listed]:
        print("DIFFERENT " + p)
    if len(problems) > args.max_listed:
        print(f"... and {len(problems) - args.max_listed} more")
    print(f"{len(problems)} differences beyond the tolerance")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
