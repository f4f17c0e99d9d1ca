"""The streaming experiments' tidy tables: one row per run from the cells'
per-episode CSVs (scripts/reproduce/stream.sh), and the SPEC §6 comparisons.

    python scripts/tidy_stream.py OUT_DIR [--commit SHA] > docs/evidence/stream_cartpole_runs.csv
    python scripts/tidy_stream.py --compare docs/evidence/stream_cartpole_runs.csv

A run's measures are ``last20``, the mean return of its last 20 episodes (the issue's goal:
≥ 450 in ≥ 7 of 8 runs), and ``mean_return``, its mean return over the whole 100k steps (how
fast it learnt). ``--compare`` picks each algorithm's study α (best mean ``mean_return``), then
tests the finals' runs: TD-conj hs and fr against Stream Q(λ) (Welch and Mann-Whitney, both
below 0.05 for "holds", SPEC §6), Holm over the comparisons of each measure.
"""

from __future__ import annotations

import argparse
import csv
import re
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from torch_homing.trainers.stats import (  # noqa: E402
    holm,
    mann_whitney_u,
    mean_ci,
    verdict,
    welch_t_test,
)

CELL = re.compile(r"(study|final)_(\w+?)_a([0-9.]+)_s(\d+)\.csv$")
COLUMNS = ["phase", "algo", "alpha", "seed", "run", "episodes", "last20", "mean_return", "commit"]


def tidy(out: Path, commit: str) -> list[dict]:
    rows = []
    for path in sorted(out.glob("*.csv")):
        match = CELL.search(path.name)
        if not match:
            continue
        phase, algo, alpha, seed = match.groups()
        returns: dict[int, list[float]] = defaultdict(list)
        with path.open() as f:
            for row in csv.DictReader(f):
                returns[int(row["run"])].append(float(row["return"]))
        for run in sorted(returns):
            r = returns[run]
            rows.append(
                {
                    "phase": phase, "algo": algo, "alpha": float(alpha), "seed": int(seed),
                    "run": run, "episodes": len(r), "last20": round(float(np.mean(r[-20:])), 2),
                    "mean_return": round(float(np.mean(r)), 2), "commit": commit,
                }
            )  # fmt: skip
    return rows


def compare(table: Path) -> None:
    rows = list(csv.DictReader(table.open()))
    study = defaultdict(list)
    for r in rows:
        if r["phase"] == "study":
            study[(r["algo"], float(r["alpha"]))].append(float(r["mean_return"]))
    for algo in sorted({a for a, _ in study}):
        best = max((a for a in study if a[0] == algo), key=lambda k: np.mean(study[k]))
        cells = ", ".join(f"α={a:g}: {np.mean(v):.0f}" for (x, a), v in study.items() if x == algo)
        print(f"study {algo}: mean return {cells}; best α = {best[1]:g}")
    final = defaultdict(list)
    for r in rows:
        if r["phase"] == "final":
            final[r["algo"]].append(r)
    for measure in ("last20", "mean_return"):
        head = "mean [95% CI] | runs ≥ 450 | Welch p | MW p | Holm (W, MW) | verdict"
        print(f"\n| {measure} | {head} |")
        print("|---|---|---|---|---|---|---|")
        base = [float(r[measure]) for r in final["stream_q"]]
        tests = []
        for algo in ("hs", "fr"):
            if algo in final:
                values = [float(r[measure]) for r in final[algo]]
                tests.append(
                    (algo, values, welch_t_test(values, base), mann_whitney_u(values, base))
                )
        hw, hm = holm([t[2].p_value for t in tests]), holm([t[3].p_value for t in tests])
        print(_row("stream_q", final, base, measure) + " | | | | |")
        for (algo, values, _, _), pw, pm in zip(tests, hw, hm, strict=True):
            call = verdict(pw, pm, np.mean(values) > np.mean(base))
            print(_row(algo, final, values, measure) + f" | {_p(tests, algo, 2)} | "
                  f"{_p(tests, algo, 3)} | {pw:.3g}, {pm:.3g} | {call} |")  # fmt: skip


def _row(algo: str, final: dict, values: list[float], measure: str) -> str:
    ci = mean_ci(values)
    low, high = max(ci.low, 0.0), min(ci.high, 500.0)  # CartPole's returns lie in [0, 500]
    share = f"{sum(v >= 450 for v in values)} of {len(values)}" if measure == "last20" else ""
    alpha = float(final[algo][0]["alpha"])
    return f"| {algo} (α={alpha:g}) | {ci.mean:.1f} [{low:.1f}, {high:.1f}] | {share}"


def _p(tests: list, algo: str, which: int) -> str:
    return next(f"{t[which].p_value:.3g}" for t in tests if t[0] == algo)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("out", type=Path, nargs="?")
    p.add_argument("--commit", default="")
    p.add_argument("--compare", type=Path)
    a = p.parse_args()
    if a.compare:
        compare(a.compare)
        return
    w = csv.DictWriter(sys.stdout, COLUMNS, lineterminator="\n")
    w.writeheader()
    w.writerows(tidy(a.out, a.commit))


if __name__ == "__main__":
    main()
