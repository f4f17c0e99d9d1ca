"""The final comparison's numbers (SPEC §6): which job folders are a final, each algorithm's
per-run measures and intervals, and the answer's tests. :mod:`.final_report` draws and writes them.

The run is the unit: per run, a measure's mean over episodes 1..N, and per algorithm the mean
over runs with a Student-t interval; success shares with Wilson intervals (:mod:`.stats`); for
the homing world the after-learning success from the training start, from random starts and
kidnapped (each run's own θ, :mod:`.measures`). The answer: the best TD-conj (over forms,
readings and traces) against the best TD(λ), the paper-faithful hs (accumulating traces,
``reading=paper``) against the best TD(λ), and that hs against its TD(0.5) control (same trace
kind), by Welch and Mann–Whitney with SPEC §6's verdict ("holds" only at p < 0.05).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
from omegaconf import OmegaConf

from torch_homing.trainers import final, stats
from torch_homing.trainers.labels import reading_name
from torch_homing.trainers.report.jobs import Job, ReportError, every_job_is, find_job
from torch_homing.trainers.report.measures import MEASURES, STARTS, has_start, samples_of, summarise
from torch_homing.trainers.report.study_report import per_run_means


@dataclass(frozen=True)
class Quantity:
    """A during-learning measure of the final: each run's mean over episodes 1..N."""

    key: str
    title: str
    higher: bool  # whether higher is better
    share: bool = False  # a share in [0, 1]: Wilson, not Student t

    @property
    def arrow(self) -> str:
        return "↑" if self.higher else "↓"


STEPS = Quantity("steps", "steps per episode", False)
RETURN = Quantity("return", "return per episode", True)
SUCCESS = Quantity("success", "success share of episodes", True, share=True)

#: after learning, the share of episodes home within the last success limit, per evaluation
_AFTER = next(m for m in MEASURES if m.key == "eval_success_1")
AFTER = {start: replace(_AFTER, start=start) for start in STARTS}


def curve_quantities(homing: bool) -> tuple[Quantity, ...]:
    """The performance over episodes 1..N: steps for classic control, return and steps for the
    homing world; the first decides "best"."""
    return (RETURN, STEPS) if homing else (STEPS,)


# -- which folders ---------------------------------------------------------------------------------


def is_final_dir(path: Path) -> bool:
    """Whether a job folder's ``alpha0`` came from a study's table (``+experiment=final``)."""
    config = Path(path) / ".hydra" / "config.yaml"
    if not config.is_file():
        return False
    return final.is_final(OmegaConf.load(config))


def is_final(paths: Sequence[str | Path]) -> bool:
    """Whether every job folder the arguments name is a final-comparison job."""
    return every_job_is(paths, is_final_dir)


# -- one algorithm ---------------------------------------------------------------------------------


def is_homing(job: Job) -> bool:
    return bool(job.cfg.env.get("homing", True))


def finished(job: Job) -> bool:
    return job.results.get("status") == "finished"


def episodes_n(jobs: list[Job]) -> int:
    """N: the episodes every job was asked for (the shortest, if they differ)."""
    return min(int(j.cfg.episodes) for j in jobs)


def per_run(job: Job, quantity: Quantity, n: int) -> np.ndarray:
    """Per run, its mean over episodes 1..n (NaN for a run that did not get there)."""
    return per_run_means(job, quantity.key, n)[0]


def interval(values: np.ndarray, quantity: Quantity, confidence: float) -> stats.MeanCI:
    if quantity.share:
        return stats.proportion_ci(values, confidence)
    return stats.mean_ci(values, confidence)


def choice(job: Job) -> dict[str, Any]:
    """The study row that gave this job its α₀: its record, else the table it names (if it is
    still there), else nothing."""
    row = final.record(job.path)
    if row:
        return row
    try:
        return final.best_row(job.cfg.final.best, job.cfg.algo)
    except (ValueError, AttributeError):
        return {}


def job_alpha0(job: Job) -> float:
    alphas = sorted({float(a) for r in job.rows if math.isfinite(a := r.get("alpha0", math.nan))})
    if len(alphas) != 1:
        raise ReportError(f"{job.path}: a final job learns with one α₀, its runs had {alphas}")
    return alphas[0]


def summary_rows(jobs: list[Job], n: int, confidence: float) -> list[dict[str, Any]]:
    """Per algorithm: α₀, the performance over episodes 1..n and success ± CI, and (homing)
    the after-learning success from each evaluation it has."""
    homing = any(is_homing(j) for j in jobs)
    quantities = (*curve_quantities(homing), SUCCESS)
    starts = [s for s in STARTS if has_start(jobs, s)]
    rows = []
    for job in jobs:
        picked = choice(job)
        row: dict[str, Any] = {
            "algorithm": job.label,
            "trace": job.trace,
            "folder": job.path.name,
            "status": job.results.get("status", "no results.json"),
            "alpha0": job_alpha0(job),
            "edge": picked.get("edge", ""),
            "runs": job.runs,
            "job": job,
        }
        for q in quantities:
            row[q.key] = interval(per_run(job, q, n), q, confidence)
        for s in starts:
            row[AFTER[s].column] = summarise(job, AFTER[s], 1, confidence)
        rows.append(row)
    return rows


# -- the answer ------------------------------------------------------------------------------------


def _mean(job: Job, quantity: Quantity, n: int) -> float:
    x = per_run(job, quantity, n)
    x = x[np.isfinite(x)]
    return float(x.mean()) if len(x) else math.nan


def best_of(jobs: list[Job], quantity: Quantity, n: int) -> Job | None:
    """The finished job with the best mean of ``quantity`` over runs (on these data)."""
    ok = [j for j in jobs if finished(j) and math.isfinite(_mean(j, quantity, n))]
    if not ok:
        return None
    sign = 1.0 if quantity.higher else -1.0
    return max(ok, key=lambda j: sign * _mean(j, quantity, n))


def paper_hs(jobs: list[Job]) -> Job | None:
    """The paper's own TD-conj: hs, clipped λ, accumulating traces, ``reading=paper``."""
    mine = [
        j
        for j in jobs
        if j.form == "hs"
        and str(j.cfg.algo.get("bounds", "clip")) == "clip"
        and j.trace == "accumulating"
        and reading_name(j.cfg.algo) == "paper"
    ]
    return mine[0] if mine else None


def control_of(jobs: list[Job], hs: Job | None) -> Job | None:
    """TD(0.5), the control for hs's mean λ, with hs's trace kind and the whole-θ update."""
    if hs is None:
        return None
    mine = [
        j
        for j in jobs
        if j.is_lambda
        and j.lam == 0.5
        and j.trace == hs.trace
        and reading_name(j.cfg.algo) == "gradient"
    ]
    return mine[0] if mine else None


def comparisons(jobs: list[Job], n: int) -> list[tuple[str, Job | None, Job | None]]:
    """(what is compared, A, B): the claim is "A is better than B". The answer's three."""
    first = curve_quantities(any(is_homing(j) for j in jobs))[0]
    conj = [j for j in jobs if not j.is_lambda]
    lambdas = [j for j in jobs if j.is_lambda]
    best_lambda = best_of(lambdas, first, n)
    hs = paper_hs(jobs)
    return [
        ("best TD-conj vs best TD(λ)", best_of(conj, first, n), best_lambda),
        ("paper-faithful hs vs best TD(λ)", hs, best_lambda),
        ("hs vs its TD(0.5) control", hs, control_of(jobs, hs)),
    ]


def compare(a: Job, b: Job, n: int, confidence: float) -> list[dict[str, Any]]:
    """Per answer measure: both means ± CI, A − B, Welch and Mann–Whitney, and the verdict on
    "A is better" (from Welch's p, SPEC §6)."""
    homing = is_homing(a) or is_homing(b)
    out = []
    for q in curve_quantities(homing):
        x, y = per_run(a, q, n), per_run(b, q, n)
        out.append(
            _test(
                q.title + f", episodes 1–{n}",
                q.arrow,
                q.higher,
                x,
                y,
                interval(x, q, confidence),
                interval(y, q, confidence),
            )
        )
    for s in STARTS:
        if not has_start([a, b], s):
            continue
        m = AFTER[s]
        x, y = samples_of(a, m, 1), samples_of(b, m, 1)
        title = f"after: home ≤ {a.success_steps[-1]} steps, {STARTS[s]}"
        out.append(
            _test(
                title,
                m.arrow,
                True,
                x,
                y,
                summarise(a, m, 1, confidence),
                summarise(b, m, 1, confidence),
            )
        )
    return out


def _test(
    title: str,
    arrow: str,
    higher: bool,
    x: np.ndarray,
    y: np.ndarray,
    ci_a: stats.MeanCI,
    ci_b: stats.MeanCI,
) -> dict[str, Any]:
    welch, mwu = stats.welch_t_test(x, y), stats.mann_whitney_u(x, y)
    diff = ci_a.mean - ci_b.mean
    better = diff > 0 if higher else diff < 0
    return {
        "measure": title,
        "arrow": arrow,
        "a": ci_a,
        "b": ci_b,
        "difference": diff,
        "welch": welch,
        "mwu": mwu,
        "verdict": stats.verdict(welch.p_value, mwu.p_value, better),
    }


def asked(jobs: list[Job], versus: Sequence[tuple[str, str]]) -> list[tuple[str, Job, Job]]:
    """The comparisons a reader asked for (``--versus A B``: "A is better than B"), by label or
    folder name; a name that matches no job is a :class:`ReportError` listing the labels."""
    pairs = [(find_job(jobs, a, "--versus"), find_job(jobs, b, "--versus")) for a, b in versus]
    return [(f"asked #{i}", a, b) for i, (a, b) in enumerate(pairs, 1)]


def answer(
    jobs: list[Job],
    n: int,
    confidence: float,
    pairs: Sequence[tuple[str, Job | None, Job | None]] | None = None,
) -> list[dict[str, Any]]:
    """Rows per comparison (default: the answer's, :func:`comparisons`) and measure of
    :func:`compare`; a comparison whose A or B is not in the sweep, or not finished, gets one row
    saying so (``why``)."""
    rows = []
    for what, a, b in comparisons(jobs, n) if pairs is None else pairs:
        missing = " and ".join(x for x, j in (("A", a), ("B", b)) if j is None)
        unfinished = " and ".join(x for x, j in (("A", a), ("B", b)) if j and not finished(j))
        if missing or unfinished:
            why = f"{missing} not in this sweep" if missing else f"{unfinished} not finished"
            rows.append({"comparison": what, "a": a, "b": b, "test": None, "why": why})
            continue
        for test in compare(a, b, n, confidence):
            rows.append({"comparison": what, "a": a, "b": b, "test": test})
    return rows
