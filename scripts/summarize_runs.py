"""Print the learning curve of one or more runs as blocks of mean steps and success share.

Usage: python scripts/summarize_runs.py RUN_DIR_OR_CSV... [--block 10]
A quick look while runs train; `homing-report` draws the full figures.
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path


def summarize(path: Path, block: int) -> str:
    table = path / "episodes.csv" if path.is_dir() else path
    if not table.is_file():
        return f"{path}: no episodes.csv yet"
    with open(table) as f:
        rows = list(csv.DictReader(f))
    if not rows:
        return f"{path}: no episodes yet"
    last = max(int(r["episode"]) for r in rows)
    parts = []
    for lo in range(0, last, block):
        sel = [r for r in rows if lo < int(r["episode"]) <= lo + block]
        steps = sum(float(r["steps"]) for r in sel) / len(sel)
        success = sum(float(r["success"]) for r in sel) / len(sel)
        parts.append(f"{lo + 1}: {steps:.0f} {success:.2f}")
    return f"{path} (episode: mean steps, success)\n  " + " | ".join(parts)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("paths", nargs="+", type=Path)
    p.add_argument("--block", type=int, default=10)
    args = p.parse_args()
    for path in args.paths:
        print(summarize(path, args.block))


if __name__ == "__main__":
    main()
