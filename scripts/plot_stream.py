"""Learning curves of the streaming finals: each algorithm's return per episode against the
step it ended at, the mean over runs in bins of steps with a ±1 s.d. band.

    python scripts/plot_stream.py OUT_DIR --out docs/figures/streaming/<env>.png [--title T]

OUT_DIR holds the finals' per-episode CSVs (``final_<algo>_a<α>_s<seed>.csv``, columns run,
episode, step, return) that ``scripts/reproduce/stream.sh final`` writes.
"""

from __future__ import annotations

import argparse
import csv
import re
from collections import defaultdict
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

CELL = re.compile(r"final_(\w+?)_a([0-9.]+)_s(\d+)\.csv$")


def curves(path: Path, bins: int) -> tuple[np.ndarray, np.ndarray]:
    """Per bin of steps: each run's mean return of the episodes ending there, then the runs'
    mean and s.d. (a run with no episode ending in a bin carries its last value on)."""
    runs: dict[int, list[tuple[int, float]]] = defaultdict(list)
    with path.open() as f:
        for r in csv.DictReader(f):
            runs[int(r["run"])].append((int(r["step"]), float(r["return"])))
    end = max(s for run in runs.values() for s, _ in run)
    edges = np.linspace(0, end, bins + 1)
    per_run = []
    for run in runs.values():
        steps, returns = np.array(run).T
        values, last = [], np.nan
        for lo, hi in zip(edges[:-1], edges[1:], strict=True):
            here = returns[(steps > lo) & (steps <= hi)]
            last = here.mean() if len(here) else last
            values.append(last)
        per_run.append(values)
    return (edges[1:] + edges[:-1]) / 2, np.array(per_run)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("out_dir", type=Path)
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--title", default="")
    p.add_argument("--bins", type=int, default=40)
    a = p.parse_args()
    fig, ax = plt.subplots(figsize=(6, 3.6))
    for path in sorted(a.out_dir.glob("final_*.csv")):
        algo, alpha, _ = CELL.search(path.name).groups()
        x, runs = curves(path, a.bins)
        mean, sd = np.nanmean(runs, 0), np.nanstd(runs, 0)
        ax.plot(x, mean, label=f"{algo} (α={float(alpha):g}, {len(runs)} runs)")
        ax.fill_between(x, mean - sd, mean + sd, alpha=0.2)
    ax.set(xlabel="step", ylabel="return per episode", title=a.title)
    ax.legend(fontsize=8)
    fig.tight_layout()
    a.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(a.out, dpi=110)
    print(a.out)


if __name__ == "__main__":
    main()
