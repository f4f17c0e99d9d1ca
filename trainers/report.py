"""``homing-report RUN_DIRS...``: the paper's Fig. 5–9 and its comparison table, from logged runs.

Reads what ``homing-train`` wrote into each run folder — ``episodes.csv``, ``samples/*.csv``,
``eval.json`` / ``eval_episodes.csv``, ``results.json`` and ``.hydra/config.yaml`` — and writes
PNG figures, ``table.csv`` and ``report.md`` into one output folder::

    homing-train -m +experiment=paper                # the sweep: one folder per algorithm
    homing-report outputs/paper/2026-12-14_18-40-00   # a sweep folder, or run folders

Figures (SPEC §5): ``fig5_learning.png`` (return, steps, Σ|Δθ| of one algorithm with fitted
curves), ``fig6_internals.png`` (α, ε, exploration share; δ_t and λ_t of a sample episode),
``fig7_trajectories.png`` and ``fig7_timing.png`` (GPS paths of early, middle and late episodes;
run timings), ``fig8_returns.png`` (the fitted return curves of every algorithm) and
``fig9_measures.png`` (the nine measures in the paper's layout, plus the after-learning row for
the random-start and kidnapped evaluations). Statistics: :mod:`.stats`; verdicts in SPEC §6's
words ("holds" only at p < 0.05).
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from omegaconf import DictConfig, OmegaConf

from torch_homing.loss import READINGS, reading_parts
from torch_homing.trainers import plots, stats
from torch_homing.trainers.metrics import EPISODE_COLUMNS

plt = plots.plt  # matplotlib with the Agg backend, as plots.py set it up

#: Where Fig. 9 puts the conj forms on its λ axis (the paper's section 6.2.1): beside TD(0.8),
#: TD(0.9) and TD(0.95), in the order of eq. 54.
CONJ_POSITIONS = {"hs": 0.8, "fr": 0.9, "pr": 0.95}
#: The paper's names of the three forms: ¹λ, ²λ, ³λ (Hestenes–Stiefel, Fletcher–Reeves, Polak–R.)
CONJ_ORDER = ("hs", "fr", "pr", "hs_true_gradient")


#: The after-learning evaluations (``start`` in ``eval_episodes.csv``), SPEC §6: from the
#: training start, from random starts, and kidnapped (moved to a random pose mid-episode).
STARTS = {"train_start": "from the training start", "random_start": "from random starts",
          "kidnapped": "kidnapped mid-episode"}  # fmt: skip


@dataclass(frozen=True)
class Measure:
    key: str
    title: str
    better: str  # "higher" | "lower" | "neither"
    during: bool = True  # during learning (per run set) or after learning (per eval episode)
    start: str = "train_start"  # after learning: which evaluation (STARTS)

    @property
    def arrow(self) -> str:
        return {"higher": "↑", "lower": "↓"}.get(self.better, "·")

    @property
    def column(self) -> str:
        """Its name in ``table.csv`` and the table rows (the training start keeps the old one)."""
        own = self.during or self.start == "train_start"
        return self.key if own else f"{self.key}_{self.start}"

    @property
    def is_share(self) -> bool:
        return self.key.startswith("eval_success")


#: Fig. 9's nine measures, in its layout: two rows during learning, one row after.
MEASURES = (
    Measure("return", "Mean(R_T): return", "higher"),
    Measure("steps", "Mean(T): steps", "lower"),
    Measure("sum_abs_dtheta", "Mean(Σ|Δθ|)", "lower"),
    Measure("positional_rms", "RMS(p): positional (m)", "lower"),
    Measure("vectorial_rms", "RMS(w): vectorial (rad)", "lower"),
    Measure("wall_time", "Mean(Time): s per episode", "lower"),
    Measure("eval_steps", "after: mean steps", "lower", during=False),
    Measure("eval_success_0", "after: success ≤ {0} steps", "higher", during=False),
    Measure("eval_success_1", "after: success ≤ {1} steps", "higher", during=False),
)
#: Fig. 9's after-learning row again for the other evaluations (its extra rows, and the table's).
OTHER_STARTS = tuple(
    replace(m, start=start, title=m.title.replace("after:", f"after ({start.split('_')[0]}):"))
    for start in STARTS if start != "train_start" for m in MEASURES if not m.during
)  # fmt: skip
#: Reported in the table beside the nine (not in Fig. 9): how often an episode reached home, the
#: mean λ_t, and the share of steps whose raw λ fell outside [0, 1] (the paper: 0.0058 % for hs).
EXTRA = (
    Measure("success", "reached home (share of episodes)", "higher"),
    Measure("lambda_mean", "mean λ_t", "neither"),
    Measure("lambda_out_of_bounds_share", "raw λ outside [0, 1] (share of steps)", "neither"),
)


class ReportError(ValueError):
    """Input the report cannot use; the message says what is wrong and what to pass."""


@dataclass
class RunSet:
    """One ``homing-train`` run folder: one algorithm, ``runs`` independent run sets."""

    path: Path
    cfg: DictConfig
    rows: list[dict[str, Any]]
    evaluation: dict[str, Any] = field(default_factory=dict)
    eval_rows: list[dict[str, Any]] = field(default_factory=list)
    results: dict[str, Any] = field(default_factory=dict)
    label: str = ""

    @property
    def runs(self) -> int:
        return int(self.cfg.runs)

    @property
    def form(self) -> str:
        return str(self.cfg.algo.form)

    @property
    def is_lambda(self) -> bool:
        return self.form == "fixed"

    @property
    def lam(self) -> float:
        return float(self.cfg.algo.lam)

    @property
    def position(self) -> float:
        """The x of Fig. 9: λ for TD(λ), the paper's neighbour for a conj form."""
        return self.lam if self.is_lambda else CONJ_POSITIONS.get(self.form, 1.0)

    @property
    def sort_key(self) -> tuple:
        if self.is_lambda:
            return (0, self.lam, self.label)
        order = CONJ_ORDER.index(self.form) if self.form in CONJ_ORDER else len(CONJ_ORDER)
        return (1, order, self.label)

    @property
    def per_run_eval(self) -> bool:
        """Evaluated with each run set's own θ (``eval.theta=per_run``), not their mean."""
        return self.cfg.eval.get("theta", "mean") == "per_run"

    @property
    def success_steps(self) -> list[int]:
        return [int(k) for k in self.cfg.eval.success_steps]

    def samples(self) -> dict[tuple[int, int], Path]:
        """``(run, episode) -> CSV`` of the logged sample episodes."""
        out = {}
        for p in (self.path / "samples").glob("run*_episode*.csv"):
            run, episode = p.stem.removeprefix("run").split("_episode")
            out[(int(run), int(episode))] = p
        return dict(sorted(out.items()))


def _parts(algo: DictConfig) -> tuple[str, str]:
    return reading_parts(algo.get("reading", "gradient"), algo.get("lambda_from"),
                         algo.get("update_rows"))  # fmt: skip


def reading_name(algo: DictConfig) -> str:
    """SPEC §1's reading a run used: ``gradient``, ``paper``, or its parts where it mixed them."""
    parts = _parts(algo)
    names = [name for name, own in READINGS.items() if own == parts]
    return names[0] if names else f"λ from {parts[0]}, {parts[1]} rows"


def algorithm_label(cfg: DictConfig) -> str:
    """``TD(0.9)`` for Sarsa(λ) (the paper's TD(λ)), ``TD-conj hs [gradient]`` for a conj form.

    A conj form always names its reading; a trace other than accumulating makes it this
    project's extension (Theorem 1 is for accumulating traces), so its label says "ours". TD(λ)
    names only what changes it: the paper's update of θ(a_t) alone, and its trace kind.
    """
    algo = cfg.algo
    trace = algo.get("trace", "accumulating")
    tags = []
    if algo.form == "fixed":
        label = f"TD({float(algo.lam):g})"
        if _parts(algo)[1] == "taken":  # a fixed λ has no λ source: the update is all it reads
            tags.append("paper")
        if trace != "accumulating":
            tags.append(trace)
    else:
        label = f"TD-conj {algo.form}"
        if algo.bounds != "clip":
            label += f" ({algo.bounds})"
        tags.append(reading_name(algo))
        if trace != "accumulating":
            tags.append(f"{trace}, ours")
    return label + (f" [{', '.join(tags)}]" if tags else "")


# -- reading -----------------------------------------------------------------------------------


def _number(value: str) -> float | int:
    try:
        return int(value)
    except ValueError:
        try:
            return float(value)
        except ValueError:
            return math.nan


def read_table(path: Path) -> list[dict[str, Any]]:
    with open(path, newline="") as f:
        return [{k: _number(v) if k != "start" else v for k, v in row.items()}
                for row in csv.DictReader(f)]  # fmt: skip


def expand_run_dirs(paths: Sequence[str | Path]) -> list[Path]:
    """Run folders from the arguments: a run folder itself, or a sweep folder holding some."""
    if not paths:
        raise ReportError("no run folders given: pass homing-train run folders or a sweep folder")
    found: list[Path] = []
    for arg in paths:
        path = Path(arg)
        if not path.exists():
            raise ReportError(f"{path} does not exist")
        if not path.is_dir():
            raise ReportError(f"{path} is not a folder: pass a homing-train run or sweep folder")
        if (path / "episodes.csv").is_file():
            found.append(path)
            continue
        children = sorted(p.parent for p in path.glob("*/episodes.csv"))
        if not children:
            raise ReportError(
                f"{path} has no episodes.csv, and no sub-folder has one: pass the folder of a "
                "homing-train run (it writes episodes.csv) or a sweep folder that holds such "
                "runs (logger.csv=false writes no table the report can read)"
            )
        found.extend(children)
    unique = list(dict.fromkeys(p.resolve() for p in found))
    return unique


def load_run(path: Path) -> RunSet:
    """One run folder; a clear :class:`ReportError` for anything the report cannot use."""
    path = Path(path)
    table = path / "episodes.csv"
    if not table.is_file():
        raise ReportError(f"{path} has no episodes.csv: is it a homing-train run folder?")
    config = path / ".hydra" / "config.yaml"
    if not config.is_file():
        raise ReportError(
            f"{path} has no .hydra/config.yaml: the report reads the algorithm and the settings "
            "from it (run homing-train with Hydra's default hydra.output_subdir)"
        )
    cfg = OmegaConf.load(config)
    for key in ("algo", "runs", "episodes", "eval"):
        if key not in cfg:
            raise ReportError(f"{config} has no '{key}': not a homing-train config")
    rows = read_table(table)
    if not rows:
        raise ReportError(f"{table} has no episodes yet (only its header)")
    missing = {"run", "episode", "return", "steps"} - set(rows[0])
    if missing:
        raise ReportError(f"{table} lacks the columns {sorted(missing)}: not a homing-train table")
    for row in rows:
        for key in EPISODE_COLUMNS:
            row.setdefault(key, math.nan)  # a classic-control run has no route errors
    run = RunSet(path, cfg, rows)
    if (path / "eval.json").is_file():
        run.evaluation = json.loads((path / "eval.json").read_text())
    if (path / "eval_episodes.csv").is_file():
        run.eval_rows = read_table(path / "eval_episodes.csv")
    if (path / "results.json").is_file():
        run.results = json.loads((path / "results.json").read_text())
    run.label = algorithm_label(cfg)
    return run


def load_runs(paths: Sequence[str | Path]) -> list[RunSet]:
    runs = [load_run(p) for p in expand_run_dirs(paths)]
    labels = [r.label for r in runs]
    for r in runs:  # the same algorithm twice (another seed, another sweep): tell them apart
        if labels.count(r.label) > 1:
            r.label = f"{r.label} · {r.path.name}"
    return sorted(runs, key=lambda r: r.sort_key)


# -- per run set values --------------------------------------------------------------------------


def per_run(run: RunSet, key: str, first: int = 2) -> np.ndarray:
    """One value per run set: the mean of ``key`` over its episodes ``first``..EP."""
    data = plots.by_episode(run.rows, key, run.runs)[:, first - 1 :]
    out = np.full(run.runs, np.nan)
    for r in range(run.runs):
        x = data[r][np.isfinite(data[r])]
        if len(x):
            out[r] = x.mean()
    return out


def eval_samples(run: RunSet, key: str, start: str = "train_start") -> np.ndarray:
    """Per evaluation episode: its steps, or 1/0 for success within the k-th step limit.

    With ``eval.theta=per_run`` (each run set evaluated with its own θ) the unit is the run set:
    one value per run set, the mean over its evaluation episodes.
    """
    rows = [r for r in run.eval_rows if r.get("start") == start]
    if not rows:
        return np.array([])
    steps = np.array([r["steps"] for r in rows], dtype=float)
    if key == "eval_steps":
        values = steps
    else:
        k = run.success_steps[int(key.rsplit("_", 1)[1])]
        success = np.array([r["success"] for r in rows], dtype=float)
        values = ((success == 1) & (steps <= k)).astype(float)
    if not run.per_run_eval:
        return values
    envs = np.array([r["env"] for r in rows])
    return np.array([values[envs == e].mean() for e in np.unique(envs)])


def run_set_lines(run: RunSet) -> list[str]:
    """Per run set: mean steps over its last tenth of episodes and, where each run set was
    evaluated with its own θ, its after-learning mean steps and how many episodes homed within
    the last success limit. The means over run sets hide how far apart run sets end up."""
    data = plots.by_episode(run.rows, "steps", run.runs)
    tail = max(1, int(run.cfg.episodes) // 10)
    cells = [f"{np.nanmean(d[np.isfinite(d)][-tail:]):.0f}" if np.isfinite(d).any() else "–"
             for d in data]  # fmt: skip
    last = f"last {tail} episodes" if tail > 1 else "last episode"
    lines = [f"| {_md(run.label)}: steps, {last} | " + " | ".join(cells) + " |"]
    rows = [r for r in run.eval_rows if r.get("start") == "train_start"]
    if run.per_run_eval and rows:
        k = run.success_steps[-1]
        cells = []
        for r in range(run.runs):
            mine = [x for x in rows if int(x["env"]) == r]
            homed = sum(1 for x in mine if x["success"] == 1 and x["steps"] <= k)
            cells.append(f"{np.mean([x['steps'] for x in mine]):.0f} ({homed}/{len(mine)})"
                         if mine else "–")  # fmt: skip
        lines.append(f"| {_md(run.label)}: after, steps (≤ {k} steps) | " + " | ".join(cells)
                     + " |")  # fmt: skip
    return lines


def samples_of(run: RunSet, measure: Measure, first: int) -> np.ndarray:
    if measure.during:
        return per_run(run, measure.key, first)
    return eval_samples(run, measure.key, measure.start)


def summarise(run: RunSet, measure: Measure, first: int, confidence: float) -> stats.MeanCI:
    """Student t for means; Wilson for the success shares, which keeps them inside [0, 1]
    (over evaluation episodes, or over run sets' shares with ``eval.theta=per_run``)."""
    x = samples_of(run, measure, first)
    if measure.is_share:
        return stats.proportion_ci(x, confidence)
    return stats.mean_ci(x, confidence)


def has_start(runs: list[RunSet], start: str) -> bool:
    """Whether any run has evaluation episodes of this kind (older runs lack the kidnapped)."""
    return any(r.get("start") == start for run in runs for r in run.eval_rows)


def measure_title(measure: Measure, run: RunSet | None) -> str:
    steps = run.success_steps if run is not None else [175, 185]
    return measure.title.format(*steps, *([""] * 2))


# -- fitted trends -------------------------------------------------------------------------------


def _exponential(x, a, b, c):
    return a + b * np.exp(-x / c)


def fit_trend(x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, str]:
    """The paper's "exponential shape": least squares of y = a + b·exp(−(x − x₀)/c).

    scipy's ``curve_fit`` from a start that reads a, b, c off the curve, with 0.3 ≤ c ≤ 10·span.
    Where it fails (too few points, no convergence, non-finite parameters) or fits worse than a
    straight line, the trend is a running mean over a tenth of the episodes instead, and the
    label says so.
    """
    from scipy.optimize import curve_fit

    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    ok = np.isfinite(y)
    curve = np.full_like(y, np.nan)
    if ok.sum() >= 4 and np.ptp(y[ok]) > 0:
        xs, ys = x[ok] - x[ok][0], y[ok]
        span = max(xs[-1], 1.0)
        tail = ys[-max(1, len(ys) // 5) :].mean()
        try:
            params, _ = curve_fit(_exponential, xs, ys, p0=(tail, ys[0] - tail, span / 3),
                                  bounds=([-np.inf, -np.inf, 0.3], [np.inf, np.inf, 10 * span]),
                                  maxfev=5000)  # fmt: skip
            fitted = _exponential(xs, *params)
            line = np.polyval(np.polyfit(xs, ys, 1), xs)
            if np.isfinite(fitted).all() and ((ys - fitted) ** 2).sum() <= (
                (ys - line) ** 2
            ).sum() * (1 + 1e-9):
                curve[ok] = fitted
                return curve, f"fit a + b·exp(−x/c), c = {params[2]:.3g}"
        except (RuntimeError, ValueError):
            pass
    window = max(1, int(ok.sum()) // 10)
    if ok.any():
        curve[ok] = plots.smooth(y[ok], window)
    return curve, f"running mean ({window} episodes)"


# -- figures -------------------------------------------------------------------------------------


def _save(fig, path: Path) -> Path:
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _colour(run: RunSet, runs: list[RunSet]) -> Any:
    lambdas = [r for r in runs if r.is_lambda]
    conj = [r for r in runs if not r.is_lambda]
    group, cmap = (lambdas, plt.cm.Blues) if run.is_lambda else (conj, plt.cm.Reds)
    i = group.index(run)
    return cmap(0.45 + 0.55 * (i + 1) / (len(group) + 0.5))


def fig5_learning(run: RunSet, first: int) -> Any:
    titles = {"return": "(a) return", "steps": "(b) steps", "sum_abs_dtheta": "(c) Σ|Δθ|"}
    fig = plots.learning_curves(run.rows, run.runs, trend=fit_trend, first=first, titles=titles)
    fig.suptitle(f"Fig. 5 — {run.label}: learning ({run.runs} run sets)", fontsize=10)
    fig.tight_layout()
    return fig


def _sample_episode(run: RunSet) -> tuple[tuple[int, int], Path] | None:
    samples = run.samples()
    if not samples:
        return None
    keys = list(samples)
    key = keys[len(keys) // 2]  # the middle one of early, middle, late
    return key, samples[key]


def fig6_internals(run: RunSet, first: int) -> Any:
    fig, axes = plt.subplots(1, 5, figsize=(19, 3.4))
    for ax, key, title in zip(axes[:3], ("alpha", "epsilon", "exploration_share"),
                              ("(a) α per episode", "(b) ε per episode",
                               "(c) exploration share"), strict=True):  # fmt: skip
        data = plots.by_episode(run.rows, key, run.runs)[:, first - 1 :]
        x = np.arange(first, first + data.shape[1])
        ax.plot(x, np.nanmean(data, 0), lw=1)
        ax.set_xlabel("episode")
        ax.set_title(title, fontsize=9)
    share = float(np.nanmean([r["exploration_share"] for r in run.rows]))
    axes[2].set_title(
        f"(c) exploration {100 * share:.1f} % / exploitation {100 * (1 - share):.1f} %", fontsize=9
    )
    axes[2].set_ylim(0, 1)
    sample = _sample_episode(run)
    if sample is not None:
        (r, ep), path = sample
        s = plots.read_sample(path)
        for ax, key, title in ((axes[3], "td_error", "(d) δ_t"), (axes[4], "lambda", "(e) λ_t")):
            if s:
                ax.plot(s["t"], s[key], lw=0.6)
            ax.set_xlabel("step")
            ax.set_title(f"{title}, run {r} episode {ep}", fontsize=9)
        if s:
            axes[4].set_ylim(-0.05, 1.05)
            above = float(np.mean(s["lambda"] > 0.5))
            axes[4].text(0.02, 0.03, f"{100 * above:.0f} % of steps above 0.5",
                         transform=axes[4].transAxes, fontsize=7)  # fmt: skip
    else:
        for ax in axes[3:]:
            ax.text(0.5, 0.5, "no sample episode logged", ha="center", transform=ax.transAxes)
    fig.suptitle(f"Fig. 6 — {run.label}: internal variables", fontsize=10)
    fig.tight_layout()
    return fig


def fig7_trajectories(run: RunSet) -> Any:
    from torch_homing.envs.geometry import ARENA_BOUNDS, optimal_route

    fig = plots.trajectories(run.path, optimal_route(), ARENA_BOUNDS)
    if fig is None:
        fig, ax = plt.subplots(figsize=(4, 3))
        ax.text(0.5, 0.5, "no sample episode logged", ha="center", transform=ax.transAxes)
    fig.suptitle(f"Fig. 7 (a–c) — {run.label}: GPS paths, early to late", fontsize=10)
    fig.tight_layout()
    return fig


def fig7_timing(runs: list[RunSet], focus: RunSet) -> Any:
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 3.6))
    data = plots.by_episode(focus.rows, "wall_time", focus.runs)
    x = np.arange(1, data.shape[1] + 1)
    for r in range(focus.runs):
        ax1.plot(x, np.nancumsum(data[r]), lw=1, label=f"run set {r}")
    ax1.set_xlabel("episode")
    ax1.set_ylabel("cumulative wall time (s)")
    ax1.set_title(f"(d) {focus.label}: time of each run set", fontsize=9)
    if focus.runs <= 10:
        ax1.legend(fontsize=6)
    totals = [float(r.results.get("wall_time", math.nan)) for r in runs]
    ax2.bar(range(len(runs)), totals, color=[_colour(r, runs) for r in runs])
    ax2.set_xticks(range(len(runs)), [r.label for r in runs], rotation=45, ha="right", fontsize=7)
    ax2.set_ylabel("wall time of the job (s)")
    ax2.set_title("every algorithm: training wall time (its run sets side by side)", fontsize=9)
    fig.tight_layout()
    return fig


def fig8_returns(runs: list[RunSet], first: int) -> Any:
    fig, ax = plt.subplots(figsize=(7.5, 4.5))
    for run in runs:
        data = plots.by_episode(run.rows, "return", run.runs)[:, first - 1 :]
        x = np.arange(first, first + data.shape[1])
        mean = np.nanmean(data, 0)
        curve, how = fit_trend(x, mean)
        style = "-" if run.is_lambda else "--"
        ax.plot(x, curve, style, lw=2, color=_colour(run, runs),
                label=f"{run.label} ({how.split(',')[0]})")  # fmt: skip
    ax.set_xlabel("episode")
    ax.set_ylabel("return (fitted)")
    ax.set_title(f"Fig. 8 — fitted return curves, mean of each algorithm's run sets "
                 f"(episodes {first}..)", fontsize=10)  # fmt: skip
    ax.legend(fontsize=7)
    fig.tight_layout()
    return fig


def fig9_measures(runs: list[RunSet], first: int, confidence: float) -> Any:
    """The nine measures in the paper's layout, plus a row of the after-learning three for each
    further evaluation the runs hold (random starts, kidnapped)."""
    starts = [s for s in STARTS if s == "train_start" or has_start(runs, s)]
    measures = [*MEASURES, *(m for m in OTHER_STARTS if m.start in starts)]
    rows = len(starts)
    fig = plt.figure(figsize=(12, 7 + 3.5 * rows), layout="constrained")
    top, bottom = fig.subfigures(2, 1, height_ratios=(2, 1.05 * rows))
    axes = [*top.subplots(2, 3).flat, *np.ravel(bottom.subplots(rows, 3))]
    lambdas = [r for r in runs if r.is_lambda]
    conj = [r for r in runs if not r.is_lambda]
    # conj runs at the same position (two readings, two traces) side by side, not on top
    beside = {id(r): 0.015 * (1 + [c.position for c in conj[:i]].count(r.position))
              for i, r in enumerate(conj)}  # fmt: skip
    # name each conj point by what tells it apart; tags all of them share go into the legend
    tags = {r.label.removeprefix("TD-conj ").partition(" [")[2] for r in conj}
    common = len(tags) == 1
    conj_names = {id(r): r.label.removeprefix("TD-conj ").partition(" [")[0] if common
                  else r.label.removeprefix("TD-conj ") for r in conj}  # fmt: skip
    conj_legend = f"TD-conj [{tags.pop()}" if common and conj else "TD-conj"
    ticks = sorted({0.0, 0.4, 0.8, 0.9, 0.95} | {r.position for r in runs})
    for i, (ax, measure) in enumerate(zip(axes, measures, strict=True)):
        for group, colour, marker in ((lambdas, "tab:blue", "o"), (conj, "tab:red", "s")):
            if not group:
                continue
            cis = [summarise(r, measure, first, confidence) for r in group]
            xs = np.array([r.position for r in group])
            if group is conj:  # beside, not on top of, the TD(λ) point it is compared with
                xs = xs + np.array([beside[id(r)] for r in group])
            means = np.array([c.mean for c in cis])
            lo = np.array([c.mean - c.low if math.isfinite(c.low) else np.nan for c in cis])
            hi = np.array([c.high - c.mean if math.isfinite(c.high) else np.nan for c in cis])
            ax.errorbar(xs, means, yerr=np.vstack([lo, hi]), fmt=marker,
                        ls="-" if group is lambdas else "none", color=colour, capsize=3,
                        ms=5, lw=1, label="TD(λ)" if group is lambdas else conj_legend)  # fmt: skip
            if group is conj:
                for x, m, r in zip(xs, means, group, strict=True):
                    ax.annotate(conj_names[id(r)], (x, m), fontsize=6, textcoords="offset points",
                                xytext=(4, 4), color=colour)  # fmt: skip
        ax.set_title(f"{measure.arrow} {measure_title(measure, runs[0])}", fontsize=9)
        values = np.array([summarise(r, measure, first, confidence).mean for r in runs])
        values = values[np.isfinite(values)]
        if len(values) and values.min() > 0 and values.max() / values.min() > 1e3:
            ax.set_yscale("log")  # a diverged run's Σ|Δθ| would flatten every other point
        ax.set_xticks(ticks, [f"{t:g}" for t in ticks], rotation=60)
        ax.tick_params(labelsize=7)
        if 3 <= i < 6 or i >= len(measures) - 3:  # the bottom row of each block
            ax.set_xlabel("λ of TD(λ); the conj forms sit beside 0.8, 0.9, 0.95", fontsize=7)
    axes[0].legend(fontsize=7)
    top.suptitle(f"during learning: each run set's mean over episodes {first}..EP, "
                 f"± {100 * confidence:g} % CI over run sets", fontsize=10)  # fmt: skip
    per_run = all(r.per_run_eval for r in runs)
    bottom.suptitle("after learning, ε-greedy; rows: " + ", ".join(STARTS[s] for s in starts)
                    + "; "
                    + ("each run set's own θ; " if per_run else "θ = the run sets' mean; ")
                    + f"± {100 * confidence:g} % CI (Student t; Wilson for the shares) over "
                    + ("run sets" if per_run else "evaluation episodes"), fontsize=10)  # fmt: skip
    fig.suptitle("Fig. 9 — the nine measures (arrows: the better direction)", fontsize=11)
    return fig


# -- tables --------------------------------------------------------------------------------------


def best_lambda(runs: list[RunSet], first: int) -> RunSet | None:
    """The TD(λ) with the highest mean return during learning (the paper's criterion)."""
    lambdas = [r for r in runs if r.is_lambda]
    if not lambdas:
        return None
    return max(lambdas, key=lambda r: np.nan_to_num(np.nanmean(per_run(r, "return", first)),
                                                    nan=-np.inf))  # fmt: skip


def find_focus(runs: list[RunSet], name: str | None) -> RunSet:
    if name is None:
        hs = [r for r in runs if r.form == "hs" and r.cfg.algo.bounds == "clip"]
        return hs[0] if hs else runs[0]
    for r in runs:
        if name in (r.label, r.path.name, str(r.cfg.algo.name)):
            return r
    raise ReportError(f"--focus {name!r} matches no run: choose one of "
                      f"{[r.label for r in runs]} or a folder name")  # fmt: skip


def table_measures(runs: list[RunSet] | None = None) -> tuple[Measure, ...]:
    """The table's rows: the nine, the after-learning ones of the other evaluations (all of them
    for ``table.csv``; with ``runs``, those some run has), then the extra ones."""
    others = [m for m in OTHER_STARTS if runs is None or has_start(runs, m.start)]
    return (*MEASURES, *others, *EXTRA)


def comparison_table(runs: list[RunSet], first: int, confidence: float) -> list[dict[str, Any]]:
    table = []
    for run in runs:
        row = {"algorithm": run.label, "folder": run.path.name, "run_sets": run.runs}
        for m in table_measures():
            row[m.column] = summarise(run, m, first, confidence)
        table.append(row)
    return table


def significance(a: RunSet, b: RunSet, first: int) -> list[dict[str, Any]]:
    """Welch and Mann–Whitney of a against b per measure, and SPEC §6's verdict on "a is better"
    (from Welch's p)."""
    out = []
    for m in (*MEASURES, *(m for m in OTHER_STARTS if has_start([a, b], m.start))):
        x, y = samples_of(a, m, first), samples_of(b, m, first)
        welch = stats.welch_t_test(x, y)
        mean_a, mean_b = (float(np.mean(v)) if len(v) else math.nan for v in (x, y))
        better = mean_a > mean_b if m.better == "higher" else mean_a < mean_b
        out.append({"measure": m, "welch": welch, "mwu": stats.mann_whitney_u(x, y),
                    "verdict": stats.verdict(welch.p_value, better)})  # fmt: skip
    return out


def _md(text: str) -> str:
    return text.replace("|", "\\|")


def _g(x: float) -> str:
    return (f"{x:.0f}" if abs(x) >= 100 else f"{x:.3g}") if math.isfinite(x) else "–"


def _p(p: float) -> str:
    return "–" if not math.isfinite(p) else (f"{p:.3f}" if p >= 0.001 else f"{p:.1e}")


def write_table_csv(table: list[dict[str, Any]], path: Path) -> Path:
    keys = [m.column for m in table_measures()]
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["algorithm", "folder", "run_sets",
                    *[f"{k}_{s}" for k in keys for s in ("mean", "low", "high", "n")]])  # fmt: skip
        for row in table:
            cells = [row["algorithm"], row["folder"], row["run_sets"]]
            for k in keys:
                ci = row[k]
                cells += [ci.mean, ci.low, ci.high, ci.n]
            w.writerow(cells)
    return path


# -- the report ----------------------------------------------------------------------------------


def write_report(
    paths: Sequence[str | Path], out: str | Path | None = None, focus: str | None = None,
    first: int = 2, confidence: float = 0.95,
) -> Path:  # fmt: skip
    """Load the run folders, draw every figure, write ``table.csv`` and ``report.md``."""
    if first < 1:
        raise ReportError(f"--first must be ≥ 1, got {first}")
    if not 0 < confidence < 1:
        raise ReportError(f"--confidence must lie in (0, 1), got {confidence}")
    runs = load_runs(paths)
    if out is None:
        parents = {r.path.parent for r in runs}
        out = (parents.pop() if len(parents) == 1 else Path.cwd()) / "report"
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    lead = find_focus(runs, focus)
    shortest = min(int(r.cfg.episodes) for r in runs)
    if first > shortest:
        first = 1  # too few episodes to leave the first out
    figures: dict[str, tuple[Path, str]] = {}

    def figure(name: str, draw: Callable[[], Any], caption: str) -> None:
        figures[name] = (_save(draw(), out / f"{name}.png"), caption)

    figure(
        "fig5_learning",
        lambda: fig5_learning(lead, first),
        f"Fig. 5: {lead.label}, mean over run sets ± 1 s.d., with the fitted trend.",
    )
    figure(
        "fig6_internals",
        lambda: fig6_internals(lead, first),
        f"Fig. 6: {lead.label}'s α, ε and exploration share per episode; δ_t and λ_t of a "
        "sample episode.",
    )
    homing = bool(lead.cfg.env.get("homing", True))
    if homing:
        figure(
            "fig7_trajectories",
            lambda: fig7_trajectories(lead),
            f"Fig. 7 (a–c): {lead.label}'s GPS paths of the logged early, middle and late "
            "episodes (run set 0), over the arena and the designated optimal route.",
        )
    figure(
        "fig7_timing",
        lambda: fig7_timing(runs, lead),
        "Fig. 7 (d): wall time of each run set, and of each algorithm's job.",
    )
    figure(
        "fig8_returns",
        lambda: fig8_returns(runs, first),
        "Fig. 8: the fitted return curves of every algorithm.",
    )
    figure(
        "fig9_measures",
        lambda: fig9_measures(runs, first, confidence),
        f"Fig. 9: the nine measures, ± {100 * confidence:g} % confidence intervals.",
    )
    table = comparison_table(runs, first, confidence)
    write_table_csv(table, out / "table.csv")
    best = best_lambda(runs, first)
    tests = significance(lead, best, first) if best is not None and best is not lead else []
    md = _markdown(runs, lead, best, table, tests, figures, out, first, confidence, homing)
    (out / "report.md").write_text(md)
    return out / "report.md"


def _shown(path: Path) -> Path:
    """A folder as the reader would type it: relative to the working folder when inside it."""
    try:
        return path.relative_to(Path.cwd().resolve())
    except ValueError:
        return path


def _settings(run: RunSet) -> str:
    """The constants that decide whether anything learns: Table 1's, or a calibration's."""
    c, kw = run.cfg, run.cfg.env.get("kwargs", {})
    parts = [f"α₀={c.alpha0:g}", f"ε₀={c.epsilon0:g}", f"Gibbs weight={c.gibbs_weight:g}",
             f"γ={c.gamma:g}"]  # fmt: skip
    if "psi_upper" in kw:
        parts.append(f"ψ={kw.psi_upper:g}/{kw.get('psi_lower', math.nan):g}")
    if c.get("feature_centering", False):
        parts.append("centred features")
    parts.append(f"eval θ={c.eval.get('theta', 'mean')}")
    if c.env.get("homing", True) and c.eval.get("kidnap_step") is not None:
        parts.append(f"kidnapped at step {c.eval.kidnap_step}")
    return ", ".join(parts)


def _markdown(runs, lead, best, table, tests, figures, out, first, confidence, homing) -> str:
    c = f"{100 * confidence:g} %"
    lines = ["# TD-conj against TD(λ): the paper's sections 5–6 for this world", ""]
    lines += ["Made by `homing-report` from these run folders:", "",
              "| algorithm | folder | run sets × episodes | step cap | status | job wall time "
              "| agent-steps/s |", "|---|---|---|---|---|---|---|"]  # fmt: skip
    for r in runs:
        cap = r.cfg.env.get("kwargs", {}).get("max_episode_steps", "–")
        wall = r.results.get("wall_time", math.nan)
        # from the totals, not results' own rate: older trainers divided a resumed run's steps
        # by its last session's wall time alone
        sps = r.results.get("total_steps", math.nan) * r.runs / wall if wall else math.nan
        status = r.results.get("status", "no results.json")
        lines.append(f"| {r.label} | `{_shown(r.path)}` | {r.runs} × {r.cfg.episodes} | {cap} | "
                     f"{status} | {_g(wall)} s | {_g(sps)} |")  # fmt: skip
    unfinished = [f"{r.label} ({r.results.get('status', 'no results.json: stopped or running')}"
                  f", {len(r.rows)} of {r.runs * int(r.cfg.episodes)} episodes)"
                  for r in runs if r.results.get("status") != "finished"]  # fmt: skip
    if unfinished:
        lines += ["", "**Not finished:** " + "; ".join(unfinished) + ". Their curves stop where "
                  "they stopped and they have no after-learning measures."]  # fmt: skip
    starts = [(r.path / ".hydra" / "config.yaml").stat().st_mtime for r in runs]
    ends = [(r.path / "results.json").stat().st_mtime for r in runs
            if (r.path / "results.json").is_file()]  # fmt: skip
    longest = max([float(r.results.get("wall_time", 0.0)) for r in runs] + [0.0])
    span = max(ends) - min(starts) if ends else 0.0
    # Hydra writes the config as a job starts, the trainer its results as it ends; copied or
    # checked-out folders lose those times (then the span is shorter than a job, and not shown)
    if span >= longest > 0:
        lines += ["", f"Wall time from the first job's start to the last job's end: "
                  f"{span / 60:.1f} min ({span:.0f} s; from the folders' file times, so only "
                  "meaningful for one uninterrupted sweep)."]  # fmt: skip
    settings = sorted({_settings(r) for r in runs})
    lines += ["", "Settings: " + "; ".join(f"`{x}`" for x in settings)
              + (" (they differ between runs!)" if len(settings) > 1 else ""), ""]  # fmt: skip
    lines += ["## Figures", ""]
    for name, (path, caption) in figures.items():
        lines += [f"![{name}]({path.relative_to(out)})", "", caption, ""]
    if not homing:
        lines += ["No Fig. 7 (a–c): this env has no GPS pose.", ""]
    lines += ["## Table", "",
              f"Mean ± half-width of the {c} confidence interval. During learning: over run sets "
              "(Student t, n − 1 degrees of freedom), each run set's value being its mean over "
              f"episodes {first}..EP. After learning (the run sets' mean θ, ε-greedy, "
              "from the training start, from random starts and kidnapped: moved to a random "
              "pose at step eval.kidnap_step): over evaluation episodes — t for the steps, "
              "Wilson score intervals for the success shares; a run evaluated with "
              "eval.theta=per_run (each run set's own θ) is summarised over run sets instead "
              "(the shares' Wilson interval then over run sets, conservative).", ""]  # fmt: skip
    keys = table_measures(runs)
    lines.append("| measure | " + " | ".join(row["algorithm"] for row in table) + " |")
    lines.append("|---" * (len(table) + 1) + "|")
    for m in keys:  # one row per measure: eight algorithms fit across, twelve measures do not
        lines.append(f"| {_md(f'{m.arrow} {measure_title(m, runs[0])}')} | "
                     + " | ".join(row[m.column].format() for row in table) + " |")  # fmt: skip
    lines += ["", "## TD-conj hs against the best TD(λ)", ""]
    if not tests:
        lines += ["Not tested: the report needs a TD-conj run and at least one TD(λ) run.", ""]
    else:
        lines += [f"Best TD(λ) by mean return during learning: **{best.label}**. Two-sided tests "
                  f"of {lead.label} against it: Welch's t-test (unequal variances) and the "
                  "Mann–Whitney U test, over run sets during learning and over evaluation "
                  "episodes after learning (run sets with eval.theta=per_run). Verdict on the "
                  f"claim \"{lead.label} is better\" (SPEC §6, from Welch's p): **holds** only at "
                  "p < 0.05, **reversed** where it is significantly worse, **not significant** "
                  "otherwise. With few run sets these tests have little power; a p-value above "
                  "0.05 is no evidence of equality."
                  + ("" if all(r.results.get("status") == "finished" for r in (lead, best)) else
                     " **One of the two is not finished: they cover different episodes.**"),
                  "",
                  f"| measure | {lead.label} | {best.label} | Welch t | p | "
                  "Mann–Whitney U | p | verdict |", "|---" * 8 + "|"]  # fmt: skip
        for t in tests:
            m = t["measure"]
            a = summarise(lead, m, first, confidence).format()
            b = summarise(best, m, first, confidence).format()
            w, u = t["welch"], t["mwu"]
            lines.append(f"| {_md(f'{m.arrow} {measure_title(m, lead)}')} | {a} | {b} "
                         f"| {_g(w.statistic)} "
                         f"| {_p(w.p_value)} | {_g(u.statistic)} | {_p(u.p_value)} "
                         f"| {t['verdict']} |")  # fmt: skip
    width = max(r.runs for r in runs)
    lines += ["", "## Each run set", "",
              "Mean steps over each run set's last tenth of episodes; after learning (where each "
              "run set was evaluated with its own θ), its mean steps from the training start and "
              "how many of its evaluation episodes homed within the limit.", "",
              "| | " + " | ".join(f"run set {i}" for i in range(width)) + " |",
              "|---" * (width + 1) + "|"]  # fmt: skip
    for r in runs:
        lines += [line + " – |" * (width - r.runs) for line in run_set_lines(r)]
    lines += ["", "## How the numbers are made", "",
              f"- Episode 1 is left out of the curves and the during-learning means (episodes "
              f"{first}..EP), as the paper does: σ̂² starts from the stored views' spread and "
              "makes the first episode unlike the rest.",
              "- Trends: least squares of y = a + b·exp(−x/c) (scipy.optimize.curve_fit) to the "
              "mean curve over run sets; where that fails or fits worse than a straight line, a "
              "running mean over a tenth of the episodes (each curve's label says which).",
              "- Fig. 9 puts TD-conj hs, fr and pr beside TD(0.8), TD(0.9) and TD(0.95), as the "
              "paper does; their λ varies every step.",
              "- Σ|Δθ| is Σ_t α|δ_t|‖e_t‖₁ per episode; RMS(p) is the distance to the optimal "
              "route, RMS(w) the angle between the robot's motion and the route's direction.",
              "- `table.csv` holds every cell's mean, interval and n."]  # fmt: skip
    return "\n".join(lines) + "\n"


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="homing-report",
        description="The paper's Fig. 5-9 and the comparison table from homing-train run folders.",
    )
    parser.add_argument("run_dirs", nargs="+", metavar="RUN_DIR",
                        help="run folders, or sweep folders holding them")  # fmt: skip
    parser.add_argument("--out", help="output folder (default: <the runs' parent>/report)")
    parser.add_argument("--focus", help="the algorithm of Fig. 5-7 (default: TD-conj hs)")
    parser.add_argument(
        "--first",
        type=int,
        default=2,
        help="first episode used (default 2: the paper leaves out episode 1)",
    )
    parser.add_argument("--confidence", type=float, default=0.95)
    args = parser.parse_args(argv)
    try:
        path = write_report(args.run_dirs, args.out, args.focus, args.first, args.confidence)
    except ReportError as err:
        parser.error(str(err))
    print(f"wrote {path} and its figures")
    return 0


if __name__ == "__main__":
    sys.exit(main())
