"""Print the learning curve of runs as blocks of mean steps and success share, with progress.

Usage: python scripts/summarize_runs.py RUN_DIR_OR_SWEEP_DIR_OR_CSV... [--block 10]
A sweep folder (one holding run folders) stands for each of its runs. A quick look while runs
train, also at a background sweep; `homing-report` draws the full figures.
"""

from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path

import yaml


def run_tables(path: Path) -> list[Path]:
    """The episodes.csv files that ``path`` names: itself, its own, or its run folders'."""
    if path.is_file():
        return [path] if path.suffix == ".csv" else []
    if (path / "episodes.csv").is_file() or (path / ".hydra").is_dir():
        return [path / "episodes.csv"]
    return sorted(p / "episodes.csv" for p in path.iterdir() if (p / ".hydra").is_dir())


def progress(run_dir: Path, done: int) -> str:
    """'done of planned episodes (status)' from the run's Hydra config and results.json."""
    try:
        cfg = yaml.safe_load((run_dir / ".hydra" / "config.yaml").read_text())
        planned = f" of {int(cfg['runs']) * int(cfg['episodes'])}"
    except (OSError, KeyError, TypeError, ValueError, yaml.YAMLError):
        planned = ""
    results, table = run_dir / "results.json", run_dir / "episodes.csv"
    try:
        status = json.loads(results.read_text())["status"]
    except (OSError, KeyError, ValueError):
        status = "running or stopped"
    else:  # a resumed job logs episodes after its old results.json said "interrupted"
        if status != "finished" and table.stat().st_mtime > results.stat().st_mtime + 1:
            status = f"{status} earlier, running again or stopped hard"
    return f"{done}{planned} episodes, {status}"


def summarize(table: Path, block: int) -> str:
    if not table.is_file():
        return f"{table.parent}: no episodes.csv yet"
    with open(table) as f:
        rows = list(csv.DictReader(f))
    if not rows:
        return f"{table.parent}: no episodes yet"
    last = max(int(r["episode"]) for r in rows)
    parts = []
    for lo in range(0, last, block):
        sel = [r for r in rows if lo < int(r["episode"]) <= lo + block]
        steps = sum(float(r["steps"]) for r in sel) / len(sel)
        success = sum(float(r["success"]) for r in sel) / len(sel)
        parts.append(f"{lo + 1}: {steps:.0f} {success:.2f}")
    return (
        f"{table.parent} ({progress(table.parent, len(rows))}; episode: mean steps, "
        f"success)\n  " + " | ".join(parts)
    )


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("paths", nargs="+", type=Path)
    p.add_argument("--block", type=int, default=10)
    args = p.parse_args()
    for path in args.paths:
        tables = run_tables(path)
        if not tables:
            print(f"{path}: no run folder or episodes table here")
        for table in tables:
            print(summarize(table, args.block))


if __name__ == "__main__":
    main()
