"""Learning curves of the calibration runs (docs/learning.md) from their episodes.csv tables.

Usage: python scripts/plot_calibration.py [docs/data/calibration] [--out docs/figures/...png]
    [--only 19 23 24 25]    # runs whose file names start with these numbers
Each CSV is one `homing-train` run's `episodes.csv`; its file name says the settings.
docs/learning.md's figures: the default (runs 01-18), and
`--only 19 20 23 24 25 27 28 --out docs/figures/calibration_oracle_vs_vision.png`.
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def blocks(path: Path, size: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per block of ``size`` episodes (all runs): first episode, mean steps, success share."""
    with open(path) as f:
        rows = list(csv.DictReader(f))
    episodes = np.array([int(r["episode"]) for r in rows])
    steps = np.array([int(r["steps"]) for r in rows])
    success = np.array([int(r["success"]) for r in rows])
    starts = np.arange(1, episodes.max() + 1, size)
    keep = [s for s in starts if ((episodes >= s) & (episodes < s + size)).any()]
    mask = [(episodes >= s) & (episodes < s + size) for s in keep]
    return (np.array(keep), np.array([steps[m].mean() for m in mask]),
            np.array([success[m].mean() for m in mask]))  # fmt: skip


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("folder", nargs="?", default="docs/data/calibration")
    p.add_argument("--out", default="docs/figures/calibration_learning_curves.png")
    p.add_argument("--block", type=int, default=20)
    p.add_argument("--only", nargs="*", help="run numbers (file-name prefixes) to draw")
    args = p.parse_args()
    files = sorted(Path(args.folder).glob("*.csv"))
    if args.only:
        files = [f for f in files if f.name.split("_")[0] in args.only]
    elif args.only is None:
        files = [f for f in files if int(f.name.split("_")[0]) <= 18]  # the first session's
    if not files:
        raise SystemExit(f"no runs selected in {args.folder}")
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(12, 4.5))
    for path in files:
        x, steps, success = blocks(path, args.block)
        a1.plot(x, steps, marker="o", ms=3, label=path.stem)
        a2.plot(x, success, marker="o", ms=3, label=path.stem)
    a1.set(xlabel=f"episode (blocks of {args.block}, all runs)", ylabel="steps per episode",
           title="steps (1000 = truncated)")  # fmt: skip
    a2.set(xlabel=f"episode (blocks of {args.block}, all runs)", ylabel="share reaching home",
           title="success", ylim=(-0.02, 1.02))  # fmt: skip
    a2.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    fig.tight_layout()
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=110)
    print(f"wrote {args.out} from {len(files)} runs")


if __name__ == "__main__":
    main()
