"""Levers on the catchment grid: each arm's runs against a baseline's, the run as the unit.

Per run: the grid's four measures (:data:`~.catchment_versus.MEASURES`, from the run's
``catchment.csv``) and the **training-start goal**, the share of the run's evaluation episodes
from the training start that homed within ``--goal-steps`` (185) steps (its job's
``eval_episodes.csv``, evaluated with ``eval.theta=per_run``: the env index is the run). Per arm:
the mean over its runs, with a Wilson interval over the pooled starts or episodes for a share
(labelled so) and Student t over the runs otherwise. Against the baseline (the first ``--arm``):
Welch and Mann–Whitney on the per-run values, both **Holm-corrected over the arms compared with
it** (these are further comparisons, not SPEC §6's fixed pairs), and the verdict on "the arm is
better" from the corrected p values.

Command::

    python -m torch_homing.trainers.report.levers --arm NAME FOLDER [FOLDER ...] \
        --arm NAME FOLDER [FOLDER ...] ... [--runs-csv runs.csv]

An arm's folders are its ``homing-train`` job folders (with ``eval_episodes.csv``; their runs in
order, job after job) and one ``homing-catchment`` folder per run (with ``catchment.csv``), in
the same order.
"""

from __future__ import annotations

import argparse
import csv
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from torch_homing.trainers import stats
from torch_homing.trainers.report import catchment_versus as cv

GOAL_STEPS = 185  # the flagship's goal: home from the training start within 185 steps
GOAL = cv.GridMeasure("train_goal", "training start: home ≤ 185 steps", True, True, (0.0, 1.0))


@dataclass
class Arm:
    """One lever setting: its name, its runs' per-start grid rows and training-start outcomes."""

    name: str
    grids: list[cv.Starts]
    episodes: list[list[bool]]  # per run: each training-start episode homed within the goal

    def values(self, m: cv.GridMeasure) -> np.ndarray:
        if m is GOAL:
            return np.array([np.mean(e) for e in self.episodes], dtype=float)
        return cv.per_run(self.grids, m.key)

    def interval(self, m: cv.GridMeasure) -> stats.MeanCI:
        if m is GOAL:  # Wilson over the pooled episodes (labelled so in the table's note)
            pooled = [x for e in self.episodes for x in e]
            return stats.wilson(float(sum(pooled)), len(pooled))
        return cv.interval(self.grids, m)


def training_start_goal(job: Path, goal_steps: int = GOAL_STEPS) -> list[list[bool]]:
    """Per run of a job, whether each of its evaluation episodes from the training start homed
    within ``goal_steps`` steps (a per_run evaluation: ``env`` is the run)."""
    episodes: dict[int, list[bool]] = {}
    with open(Path(job) / "eval_episodes.csv", newline="") as f:
        for row in csv.DictReader(f):
            if row["start"] == "train_start":
                homed = bool(int(row["success"])) and int(row["steps"]) <= goal_steps
                episodes.setdefault(int(row["env"]), []).append(homed)
    if sorted(episodes) != list(range(len(episodes))):
        raise ValueError(
            f"{job}: the training-start episodes are not per run (eval.theta=per_run?)"
        )
    return [episodes[r] for r in range(len(episodes))]


def read_arm(name: str, folders: list[Path], goal_steps: int = GOAL_STEPS) -> Arm:
    """An arm from its job folders and its runs' catchment folders (told apart by their files)."""
    jobs = [f for f in folders if (Path(f) / "eval_episodes.csv").is_file()]
    grids = [f for f in folders if (Path(f) / cv.FILES[1]).is_file()]
    if len(jobs) + len(grids) != len(folders) or not jobs:
        odd = [str(f) for f in folders if f not in jobs and f not in grids] or ["(no job folder)"]
        raise FileNotFoundError(
            f"arm {name}: {', '.join(odd)} holds neither eval_episodes.csv (a finished "
            "homing-train folder) nor catchment.csv (a homing-catchment folder)"
        )
    episodes = [e for job in jobs for e in training_start_goal(job, goal_steps)]
    if len(episodes) != len(grids):
        raise ValueError(
            f"arm {name}: {len(episodes)} runs in its jobs but {len(grids)} catchment folders"
        )
    return Arm(name, [cv.read_starts(g) for g in grids], episodes)


def compare(arms: list[Arm]) -> list[dict[str, Any]]:
    """Every arm after the first against the first, per measure, with Holm over the arms."""
    base, others = arms[0], arms[1:]
    if len(base.grids) < 2 or any(len(a.grids) < 2 for a in others):
        raise ValueError("a comparison needs >= 2 runs per arm")
    out = []
    for m in (*cv.MEASURES, GOAL):
        y = base.values(m)
        tests = [
            (stats.welch_t_test(a.values(m), y), stats.mann_whitney_u(a.values(m), y))
            for a in others
        ]
        welch_adj = stats.holm([w.p_value for w, _ in tests])
        mwu_adj = stats.holm([u.p_value for _, u in tests])
        for arm, (w, u), pw, pu in zip(others, tests, welch_adj, mwu_adj, strict=True):
            diff = float(np.mean(arm.values(m)) - np.mean(y))
            better = diff > 0 if m.higher else diff < 0
            out.append(
                {
                    "measure": m.title,
                    "arm": arm.name,
                    "arm_ci": arm.interval(m),
                    "base_ci": base.interval(m),
                    "difference": diff,
                    "welch": w.p_value,
                    "mwu": u.p_value,
                    "welch_holm": pw,
                    "mwu_holm": pu,
                    "verdict": stats.verdict(pw, pu, better),
                }
            )
    return out


def markdown(result: list[dict[str, Any]], arms: list[Arm]) -> str:
    """One table: a row per (measure, arm), the baseline's interval beside each."""
    base = arms[0].name
    lines = [
        f"| measure | arm | arm: mean [95 % CI] | {base} | arm − {base} | Welch p (Holm) | "
        "Mann–Whitney p (Holm) | arm better? |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in result:
        d = 0 if "angular" in r["measure"] else 2
        lines.append(
            f"| {r['measure']} | {r['arm']} | {cv._fmt(r['arm_ci'], d)} | "
            f"{cv._fmt(r['base_ci'], d)} | {r['difference']:+.{d}f} | "
            f"{r['welch']:.2g} ({r['welch_holm']:.2g}) | "
            f"{r['mwu']:.2g} ({r['mwu_holm']:.2g}) | {r['verdict']} |"
        )
    runs = ", ".join(f"{a.name} {len(a.grids)}" for a in arms)
    lines += [
        "",
        f"Runs: {runs}. Further comparisons (SPEC §6): {len(arms) - 1} arms against {base} per "
        "measure, p values Holm-corrected over them (in brackets), the verdict from the corrected "
        "ones. 95 % intervals: for the shares Wilson over the starts (or the training-start "
        "episodes) pooled across an arm's runs, for the others Student t over the runs.",
    ]
    return "\n".join(lines)


def run_rows(arms: list[Arm], policies: list[list[str]] | None = None) -> list[dict[str, Any]]:
    """The tidy per-run table: a row per (arm, run) with each measure, the training-start
    episodes counted (``goal_homed`` of ``goal_episodes``) and, given, the run's grid policy
    name (its rows in the per-start table)."""
    rows = []
    for i, arm in enumerate(arms):
        values = {m.key: arm.values(m) for m in (*cv.MEASURES, GOAL)}
        for run, episodes in enumerate(arm.episodes):
            rows.append(
                {
                    "arm": arm.name,
                    "run": run,
                    "policy": "" if policies is None else policies[i][run],
                    **{k: f"{v[run]:.6g}" for k, v in values.items()},
                    "goal_homed": int(sum(episodes)),
                    "goal_episodes": len(episodes),
                }
            )
    return rows


def arms_from_tables(runs: list[dict[str, str]], starts: list[dict[str, str]]) -> list[Arm]:
    """The arms again from the two tidy tables (:func:`run_rows`'s, and the per-start one of
    ``scripts/tidy_tables.py --catchment``), in the runs table's order."""
    by_policy: dict[str, cv.Starts] = {}
    for row in starts:
        by_policy.setdefault(row["policy"], []).append(
            {k: float(v) for k, v in row.items() if k != "policy"}
        )
    arms: dict[str, Arm] = {}
    for row in runs:
        arm = arms.setdefault(row["arm"], Arm(row["arm"], [], []))
        arm.grids.append(by_policy[row["policy"]])
        homed, n = int(row["goal_homed"]), int(row["goal_episodes"])
        arm.episodes.append([True] * homed + [False] * (n - homed))
    return list(arms.values())


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument(
        "--arm",
        nargs="+",
        action="append",
        required=True,
        metavar="NAME FOLDER",
        help="an arm: its name, its homing-train folders and its runs' catchment folders",
    )
    p.add_argument("--goal-steps", type=int, default=GOAL_STEPS, help="the training-start goal")
    p.add_argument("--runs-csv", type=Path, default=None, help="write the per-run table here")
    args = p.parse_args(argv)
    try:
        if len(args.arm) < 2 or any(len(a) < 3 for a in args.arm):
            raise ValueError("give a baseline and >= 1 arm, each as --arm NAME JOB GRID [GRID ...]")
        arms = [read_arm(a[0], [Path(f) for f in a[1:]], args.goal_steps) for a in args.arm]
        result = compare(arms)
    except (ValueError, FileNotFoundError) as err:
        print(f"levers: {err}")
        return 2
    print(markdown(result, arms))
    if args.runs_csv is not None:  # each run's grid folder's name is its policy name
        names = [
            [Path(f).name for f in a[1:] if (Path(f) / cv.FILES[1]).is_file()] for a in args.arm
        ]
        rows = run_rows(arms, names)
        with open(args.runs_csv, "w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=list(rows[0]))
            writer.writeheader()
            writer.writerows(rows)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
