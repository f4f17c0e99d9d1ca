"""The α-study figure and table of ``homing-report`` (SPEC §6, Sutton & Barto's Fig. 12.10 style).

Input: the job folders of ``homing-train -m +experiment=param_study``, each one algorithm whose
runs learnt with the α₀ of their ``alpha0`` column. Per run, the measure is its mean over the
episodes 1..N (N: the jobs' ``episodes`` unless ``first_n`` is given); per α₀, the mean over its
runs with a Student-t interval (:func:`torch_homing.trainers.stats.mean_ci`). An α₀ at which any
run diverged is marked diverged, drawn as a cross on the worse edge and never chosen as the best.

Outputs in the report folder: ``study.png`` (one curve per algorithm against α₀ on a log axis, a
column per trace kind, a row per measure), ``study_points.csv`` (every point),
``study_best.csv`` and ``study_best.md`` (each algorithm's best α₀ with its mean ± CI).
"""

from __future__ import annotations

import csv
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from omegaconf import OmegaConf

import torch_homing.config  # noqa: F401  (registers the study_runs and study_grid resolvers)
from torch_homing.trainers import plots, stats
from torch_homing.trainers.labels import study_label
from torch_homing.trainers.report.jobs import (
    Job,
    commits_text,
    every_job_is,
    expand_job_dirs,
    job_folders,
    load_job,
    sweep_command,
)

plt = plots.plt

#: measure key, its title, and whether higher is better; the best α₀ is chosen by the first
MEASURES = (("return", "return per episode", True), ("steps", "steps per episode", False))
#: in the tables only: the share of a run's episodes that succeeded (MountainCar: reached the
#: flag, not truncated by the cap)
TABLE_ONLY = (("success", "success share", True),)
#: measures that are shares in [0, 1]: a Wilson interval (SPEC §6), not a t-interval below 0
SHARES = frozenset({"success"})


@dataclass(frozen=True)
class StudyPoint:
    algorithm: str  # label without the trace kind
    trace: str
    alpha0: float
    measure: str
    ci: stats.MeanCI
    diverged: int  # runs that diverged at this α₀
    runs: int


def is_study_dir(path: Path) -> bool:
    """Whether a job folder is a parameter-study job (its config has ``study.alphas``)."""
    config = Path(path) / ".hydra" / "config.yaml"
    if not config.is_file():
        return False
    study = OmegaConf.load(config).get("study")
    return bool(study is not None and study.get("alphas"))


def is_study(paths: Sequence[str | Path]) -> bool:
    """Whether every job folder the arguments name is a parameter-study job."""
    return every_job_is(paths, is_study_dir)


def _base(label: str) -> str:
    """A label without its reading, so both readings of a form share a colour."""
    return label.removesuffix(" [paper]").removesuffix(" [gradient]")


def run_alpha0(job: Job) -> np.ndarray:
    """α₀ of every run of a job: its ``alpha0`` column, else the config's grid (run order)."""
    seen: dict[int, float] = {}
    for row in job.rows:
        a = row.get("alpha0", math.nan)
        if isinstance(a, (int, float)) and math.isfinite(a):
            seen.setdefault(int(row["run"]), float(a))
    if len(seen) == job.runs:
        return np.array([seen[r] for r in range(job.runs)])
    study = job.cfg.study
    return np.repeat(np.asarray(list(study.alphas), dtype=float), int(study.seeds_per_alpha))


def per_run_means(job: Job, key: str, first_n: int) -> tuple[np.ndarray, np.ndarray]:
    """Per run: the mean of ``key`` over episodes 1..first_n, and whether the run diverged."""
    data = plots.by_episode(job.rows, key, job.runs)[:, :first_n]
    complete = np.isfinite(data).all(1) & (data.shape[1] == first_n)
    diverged_at = np.asarray(job.results.get("diverged_at", [0] * job.runs))
    diverged = (diverged_at > 0) & (diverged_at <= first_n)
    means = np.full(job.runs, math.nan)
    means[complete] = data[complete].mean(1)
    return means, diverged


def study_points(jobs: list[Job], first_n: int | None, confidence: float) -> list[StudyPoint]:
    points = []
    for job in jobs:
        n = first_n or int(job.cfg.episodes)
        if n > int(job.cfg.episodes):
            raise ValueError(
                f"first_n={n} is more than the {job.cfg.episodes} episodes of {job.path}"
            )
        alpha0 = run_alpha0(job)
        trace = job.trace
        for key, _, _ in (*MEASURES, *TABLE_ONLY):
            means, diverged = per_run_means(job, key, n)
            for a in sorted(set(alpha0.tolist())):
                mine = alpha0 == a
                interval = stats.proportion_ci if key in SHARES else stats.mean_ci
                ci = interval(means[mine & ~diverged], confidence)
                points.append(
                    StudyPoint(
                        study_label(job.cfg.algo),
                        trace,
                        a,
                        key,
                        ci,
                        int(diverged[mine].sum()),
                        int(mine.sum()),
                    )
                )
    return points


def best_alphas(points: list[StudyPoint]) -> list[dict[str, Any]]:
    """Each algorithm's best α₀ by the first measure (diverged α₀ excluded), with all measures."""
    key0, _, higher = MEASURES[0]
    table = []
    for algorithm, trace in dict.fromkeys((p.algorithm, p.trace) for p in points):
        mine = [p for p in points if (p.algorithm, p.trace) == (algorithm, trace)]
        grid = sorted({p.alpha0 for p in mine})
        ok = [p for p in mine if p.measure == key0 and not p.diverged and math.isfinite(p.ci.mean)]
        row: dict[str, Any] = {
            "algorithm": algorithm,
            "trace": trace,
            "alphas": " ".join(f"{a:g}" for a in grid),
        }
        if not ok:
            row.update(best_alpha0=math.nan, edge="all diverged")
            table.append(row)
            continue
        best = max(ok, key=lambda p: p.ci.mean if higher else -p.ci.mean)
        at_edge = best.alpha0 in (grid[0], grid[-1])
        row.update(
            best_alpha0=best.alpha0,
            edge=("lowest α of the grid" if best.alpha0 == grid[0] else "highest α of the grid")
            if at_edge
            else "",
        )
        for p in mine:
            if p.alpha0 == best.alpha0:
                row[p.measure] = p.ci.mean
                row[f"{p.measure}_low"], row[f"{p.measure}_high"] = p.ci.low, p.ci.high
                row["runs"] = p.ci.n
        row["diverged_alphas"] = " ".join(
            f"{p.alpha0:g}" for p in mine if p.measure == key0 and p.diverged
        )
        table.append(row)
    return table


def draw(points: list[StudyPoint], first_n: str, confidence: float) -> Any:
    traces = list(dict.fromkeys(p.trace for p in points))
    algorithms = list(dict.fromkeys(p.algorithm for p in points))
    # one colour per algorithm, the same for both readings (the paper's is dashed)
    bases = list(dict.fromkeys(_base(a) for a in algorithms))
    cmap = plt.get_cmap("tab10" if len(bases) <= 10 else "tab20")
    colours = [cmap(bases.index(_base(a)) % cmap.N) for a in algorithms]
    fig, axes = plt.subplots(
        len(MEASURES), len(traces), figsize=(4 + 5 * len(traces), 8), squeeze=False, sharex=True
    )
    grid = sorted({p.alpha0 for p in points})
    for i, (key, title, higher) in enumerate(MEASURES):
        for j, trace in enumerate(traces):
            ax = axes[i, j]
            for k, algorithm in enumerate(algorithms):
                mine = sorted(
                    (
                        p
                        for p in points
                        if p.measure == key and p.trace == trace and p.algorithm == algorithm
                    ),
                    key=lambda p: p.alpha0,
                )
                if not mine:
                    continue
                good = [p for p in mine if not p.diverged and math.isfinite(p.ci.mean)]
                x = np.array([p.alpha0 for p in good])
                y = np.array([p.ci.mean for p in good])
                ls = "--" if algorithm.endswith("[paper]") else "-"
                ax.plot(x, y, ls, marker="o", ms=3, color=colours[k], label=algorithm)
                low = np.array([p.ci.low for p in good])
                high = np.array([p.ci.high for p in good])
                finite = np.isfinite(low) & np.isfinite(high)
                ax.fill_between(x[finite], low[finite], high[finite], color=colours[k], alpha=0.15)
                bad = [p.alpha0 for p in mine if p.diverged]
                if bad:  # diverged: a cross on the edge where "worse" is
                    ax.plot(
                        bad,
                        [0.0 if higher else 1.0] * len(bad),
                        "x",
                        color=colours[k],
                        transform=ax.get_xaxis_transform(),
                        clip_on=False,
                    )
            ax.set_xscale("log")
            ax.set_xticks(grid, [f"{a:g}" for a in grid], rotation=45)
            ax.xaxis.set_minor_formatter(plt.NullFormatter())
            ax.set_title(f"{trace} traces" if i == 0 else "")
            ax.set_ylabel(f"{title}, episodes 1–{first_n}")
            if i == len(MEASURES) - 1:
                ax.set_xlabel("α₀ (log scale)")
            ax.grid(True, which="both", alpha=0.3)
    # one entry per algorithm of any column: each trace kind may have run other algorithms
    entries: dict[str, Any] = {}
    for ax in axes[0]:
        for handle, label in zip(*ax.get_legend_handles_labels(), strict=True):
            entries.setdefault(label, handle)
    axes[0, -1].legend(
        entries.values(), entries.keys(), fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0)
    )
    fig.suptitle(
        f"Parameter study: mean over runs, {100 * confidence:g} % Student-t CI\n"
        "(dashed: the paper's reading; × on the worse edge: an α₀ at which a run diverged)"
    )
    fig.tight_layout()
    return fig


def _ci_text(row: dict[str, Any], key: str, confidence: float) -> str:
    if key not in row:
        return "–"
    low, high = row[f"{key}_low"], row[f"{key}_high"]
    return stats.MeanCI(row[key], low, high, row["runs"], confidence).format()


def _provenance(jobs: list[Job]) -> list[str]:
    seeds = sorted({(int(j.cfg.seed), int(j.cfg.study.seeds_per_alpha)) for j in jobs})
    return [
        f"- jobs: {job_folders(jobs)}",
        f"- command: `{sweep_command(jobs)}`",
        f"- commit: {commits_text(jobs)}",
        "- seeds: "
        + "; ".join(
            f"seed={s} (env seeds {s * 10_007}..{s * 10_007 + k - 1}, {k} per α₀)" for s, k in seeds
        ),
    ]


POINT_COLUMNS = [
    "algorithm",
    "trace",
    "alpha0",
    "measure",
    "mean",
    "low",
    "high",
    "runs",
    "diverged",
]
BEST_COLUMNS = [
    "algorithm",
    "trace",
    "best_alpha0",
    "edge",
    "return",
    "return_low",
    "return_high",
    "steps",
    "steps_low",
    "steps_high",
    "success",
    "success_low",
    "success_high",
    "runs",
    "diverged_alphas",
    "alphas",
]


def write_study_report(
    paths: Sequence[str | Path],
    out: str | Path | None = None,
    confidence: float = 0.95,
    first_n: int | None = None,
) -> Path:
    """Draw ``study.png`` and write the tables; returns the path of ``study_best.md``."""
    jobs = [load_job(p) for p in expand_job_dirs(paths)]
    out = Path(out) if out else jobs[0].path.parent / "report"
    # TD(λ) by λ, then the conj forms, as the final's report: folder names sort TD(0.95) first
    jobs.sort(key=lambda j: j.sort_key)
    out.mkdir(parents=True, exist_ok=True)
    points = study_points(jobs, first_n, confidence)
    n_label = str(first_n) if first_n else "/".join(sorted({str(r.cfg.episodes) for r in jobs}))
    fig = draw(points, n_label, confidence)
    fig.savefig(out / "study.png", dpi=120)
    plt.close(fig)
    with open(out / "study_points.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(POINT_COLUMNS)
        for p in points:
            w.writerow(
                [
                    p.algorithm,
                    p.trace,
                    f"{p.alpha0:g}",
                    p.measure,
                    p.ci.mean,
                    p.ci.low,
                    p.ci.high,
                    p.ci.n,
                    p.diverged,
                ]
            )
    table = best_alphas(points)
    with open(out / "study_best.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=BEST_COLUMNS, restval="")
        w.writeheader()
        w.writerows(table)
    path = out / "study_best.md"
    path.write_text(best_markdown(table, jobs, n_label, confidence))
    return path


def best_markdown(
    table: list[dict[str, Any]], jobs: list[Job], n_label: str, confidence: float
) -> str:
    """``study_best.md``: the figure, each algorithm's best α₀ with its CIs, the provenance."""
    c = f"{100 * confidence:g} %"
    lines = [
        f"# Parameter study: each algorithm's best α₀ (episodes 1–{n_label})",
        "",
        "![study](study.png)",
        "",
        f"| algorithm | trace | best α₀ | return ± {c} CI | steps ± {c} CI | success share "
        f"± {c} CI | runs | note |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for row in table:
        note = [row.get("edge", "")]
        if row.get("diverged_alphas"):
            note.append(f"diverged at α₀ {row['diverged_alphas']}")
        cells = [
            row["algorithm"],
            row["trace"],
            f"{row['best_alpha0']:g}",
            _ci_text(row, "return", confidence),
            _ci_text(row, "steps", confidence),
            _ci_text(row, "success", confidence),
            str(row.get("runs", 0)),
            "; ".join(x for x in note if x),
        ]
        lines.append("| " + " | ".join(cells) + " |")
    lines += ["", "A best α₀ at the edge of its grid is not bracketed: extend the grid.", ""]
    lines += [*_provenance(jobs), ""]
    return "\n".join(lines)
