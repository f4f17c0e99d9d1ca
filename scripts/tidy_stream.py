"""The streaming experiments' tidy tables: one row per run from the cells'
per-episode CSVs (scripts/reproduce/stream.sh), and the SPEC §6 comparisons.

    python scripts/tidy_stream.py OUT_DIR [--commit SHA] > docs/evidence/stream_cartpole_runs.csv
    python scripts/tidy_stream.py --compare docs/evidence/stream_cartpole_runs.csv

A run's measures are ``last20``, the mean return of its last 20 episodes (CartPole's goal:
≥ 450 in ≥ 7 of 8 runs), and ``mean_return``, its mean return over all its steps (how fast it
learnt). ``--compare`` picks each algorithm's study α (best mean ``mean_return``), then tests
the finals' runs: TD-conj hs and fr against Stream Q(λ) and, where the table has it, against
Sarsa(λ) without the ingredients (Welch and Mann-Whitney, both below 0.05 for "holds", SPEC §6),
Holm over the comparisons of each measure. ``--env`` sets the returns' range (and CartPole's
goal share).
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
#: env -> the returns' range (the CIs are clipped to it) and the last-20 goal (None: none)
RANGES = {"CartPole-v1": (0.0, 500.0, 450.0), "Acrobot-v1": (-500.0, 0.0, None)}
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


def compare(table: Path, env: str = "CartPole-v1") -> None:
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
    bases = [b for b in ("stream_q", "sarsa") if b in final]
    pairs = [(a, b) for b in bases for a in ("hs", "fr") if a in final]
    low, high, goal = RANGES[env]
    for measure in ("last20", "mean_return"):
        values = {a: [float(r[measure]) for r in final[a]] for a in final}
        shown = f"runs ≥ {goal:g}" if goal is not None else "runs"
        head = f"mean [95% CI] | {shown} | Welch p | MW p | Holm (W, MW) | verdict"
        print(f"\n| {measure} | {head} |")
        print("|---|---|---|---|---|---|---|")
        tests = [(welch_t_test(values[a], values[b]), mann_whitney_u(values[a], values[b]))
                 for a, b in pairs]  # fmt: skip
        hw, hm = holm([t[0].p_value for t in tests]), holm([t[1].p_value for t in tests])
        for b in bases:
            print(_row(b, final, values[b], measure, (low, high, goal)) + " | | | | |")
        for (a, b), (w, m), pw, pm in zip(pairs, tests, hw, hm, strict=True):
            call = verdict(pw, pm, np.mean(values[a]) > np.mean(values[b]))
            label = a if len(bases) == 1 else f"{a} vs {b}"
            ps = f"{w.p_value:.3g} | {m.p_value:.3g} | {pw:.3g}, {pm:.3g}"
            row = _row(a, final, values[a], measure, (low, high, goal), label)
            print(f"{row} | {ps} | {call} |")


def _row(algo: str, final: dict, values: list[float], measure: str, limits, label=None) -> str:
    low, high, goal = limits
    ci = mean_ci(values)
    lo, hi = max(ci.low, low), min(ci.high, high)  # the env's returns lie in [low, high]
    share = ""
    if measure == "last20":
        n = len(values)
        share = f"{sum(v >= goal for v in values)} of {n}" if goal is not None else f"{n}"
    alpha = float(final[algo][0]["alpha"])
    return f"| {label or algo} (α={alpha:g}) | {ci.mean:.1f} [{lo:.1f}, {hi:.1f}] | {share}"


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("out", type=Path, nargs="?")
    p.add_argument("--commit", default="")
    p.add_argument("--compare", type=Path)
    p.add_argument("--env", choices=sorted(RANGES), default="CartPole-v1")
    a = p.parse_args()
    if a.compare:
        compare(a.compare, a.env)
        return
    w = csv.DictWriter(sys.stdout, COLUMNS, lineterminator="\n")
    w.writeheader()
    w.writerows(tidy(a.out, a.commit))


if __name__ == "__main__":
    main()
