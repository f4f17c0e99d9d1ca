"""``homing-report --status``: how far each job of a long sweep is, read from its files alone.

For checking on background runs (a study or a final that takes hours): per job, its status,
the episodes logged of those asked for, when it last wrote a file, and an estimate of the
training time left from the median wall time of each run's last episodes (runs a study
stopped for divergence left out). Nothing is drawn or written.
"""

from __future__ import annotations

import math
import re
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from omegaconf import OmegaConf

from torch_homing.trainers.runs import (
    ReportError,
    algorithm_label,
    expand_run_dirs,
    read_json,
    read_table,
)

#: a table written to within this many seconds belongs to a job that is running now
LIVE_S = 600.0
#: the last episodes of a run whose wall times give its pace
PACE_EPISODES = 10
#: what a job writes as it goes: training, evaluation, its log, its checkpoints
WRITTEN = ("episodes.csv", "eval_episodes.csv", "train.log", "checkpoint.pt", "results.json")


@dataclass(frozen=True)
class Progress:
    label: str
    folder: Path
    status: str  # finished, diverged, starting, running, evaluating, interrupted, stopped
    logged: int  # episode rows in episodes.csv
    planned: int  # runs x episodes
    diverged: int  # runs stopped by divergence (a study's)
    idle_s: float  # seconds since the job last wrote a file
    left_s: float  # estimated seconds of training left (NaN: unknown)


def diverged_runs(path: Path, results: dict) -> set[int]:
    """The runs a study stopped: from ``results.json`` once it is written, and from the
    trainer's log lines while the job runs (``runs [4, 5] diverged ...``)."""
    runs = {r for r, at in enumerate(results.get("diverged_at") or []) if at > 0}
    log = path / "train.log"
    if log.is_file():
        for found in re.findall(r"runs \[([\d, ]+)\] diverged", log.read_text()):
            runs |= {int(r) for r in found.split(",")}
    return runs


def job_progress(path: Path, now: float | None = None) -> Progress:
    """One job folder's progress (``now``: the clock to measure idleness against)."""
    config = path / ".hydra" / "config.yaml"
    if not config.is_file():
        raise ReportError(f"{path} has no .hydra/config.yaml: is it a homing-train run folder?")
    cfg = OmegaConf.load(config)
    runs, episodes = int(cfg.runs), int(cfg.episodes)
    rows = read_table(path / "episodes.csv", live=True)  # a line being written: left out
    results = read_json(r) if (r := path / "results.json").is_file() else {}
    written = [f.stat().st_mtime for f in map(path.joinpath, WRITTEN) if f.is_file()]
    idle = (time.time() if now is None else now) - max(written)
    diverged = diverged_runs(path, results)
    left = _time_left(rows, runs, episodes, diverged) if rows else math.nan
    status = str(results.get("status", "stopped"))
    if status not in ("finished", "diverged") and idle < LIVE_S:
        status = "starting" if not rows else "evaluating" if left == 0.0 else "running"
    if status in ("finished", "diverged"):
        left = 0.0
    return Progress(algorithm_label(cfg), path, status, len(rows), runs * episodes,
                    len(diverged), idle, left)  # fmt: skip


def _time_left(rows: list[dict], runs: int, episodes: int, diverged: set[int]) -> float:
    """The slowest run's episodes left × the median wall time of its last episodes (the runs of a
    job step together, so the job ends with its slowest run); stopped runs do not count."""
    walls_of: dict[int, list[float]] = {r: [] for r in range(runs)}  # one pass over the rows
    for row in rows:
        walls_of.setdefault(int(row["run"]), []).append(float(row.get("wall_time", math.nan)))
    left = [0.0]
    for r in set(range(runs)) - diverged:
        mine = walls_of[r]
        remaining = episodes - len(mine)
        if remaining <= 0:
            continue
        walls = mine[-PACE_EPISODES:]
        pace = float(np.median(walls)) if walls else math.nan  # (an episode paused is long)
        left.append(remaining * pace)
    return max(left)


def _duration(seconds: float) -> str:
    if not math.isfinite(seconds):
        return "–"
    minutes = round(seconds / 60)
    return f"{minutes // 60} h {minutes % 60:02d} min" if minutes >= 60 else f"{minutes} min"


def status_lines(paths: Sequence[str | Path], now: float | None = None) -> list[str]:
    """The ``--status`` table: a line per job, then the total."""
    jobs = [job_progress(p, now) for p in expand_run_dirs(paths)]
    lines = ["| job | folder | status | episodes logged | last written | training left (est.) |",
             "|---|---|---|---|---|---|"]  # fmt: skip
    for j in jobs:
        share = j.logged / j.planned if j.planned else math.nan
        runs = f"{j.diverged} run{'s' if j.diverged > 1 else ''} diverged"
        status = j.status + (f" ({runs})" if j.diverged else "")
        lines.append(f"| {j.label} | `{j.folder.name}` | {status} | {j.logged} / {j.planned} "
                     f"({100 * share:.0f} %) | {_duration(j.idle_s)} ago | "
                     f"{_duration(j.left_s)} |")  # fmt: skip
    done = sum(j.status in ("finished", "diverged") for j in jobs)
    lines += ["", f"{done} of {len(jobs)} jobs done; the estimates count training only (an "
              "evaluation follows it) at each run's recent pace."]  # fmt: skip
    return lines
