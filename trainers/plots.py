"""Plots written at the end of a training run: learning curves and GPS trajectories."""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def by_episode(rows: list[dict], key: str, runs: int) -> np.ndarray:
    """``[runs, episodes]`` array of one measure (NaN where a run has not got that far)."""
    episodes = max((r["episode"] for r in rows), default=0)
    out = np.full((runs, episodes), np.nan)
    for r in rows:
        out[r["run"], r["episode"] - 1] = float(r[key])
    return out


def smooth(y: np.ndarray, window: int) -> np.ndarray:
    if window <= 1 or len(y) < window:
        return y
    kernel = np.ones(window) / window
    padded = np.concatenate([np.full(window - 1, y[0]), y])
    return np.convolve(padded, kernel, mode="valid")


def learning_curves(
    rows: list[dict],
    runs: int,
    keys=("return", "steps", "sum_abs_dtheta"),
    trend=None,
    first: int = 1,
    titles: dict[str, str] | None = None,
):
    """Mean over runs with a band of ± one standard deviation, and a trend line.

    ``trend(x, mean) -> (curve, label)`` draws a fitted trend instead of the running mean
    (``homing-report`` passes its curve fit); ``first`` is the first episode drawn (the paper
    leaves out episode 1, whose σ̂² start makes it unlike the rest).
    """
    fig, axes = plt.subplots(1, len(keys), figsize=(4.2 * len(keys), 3.4))
    for ax, key in zip(np.atleast_1d(axes), keys, strict=True):
        data = by_episode(rows, key, runs)[:, first - 1 :]
        if data.size == 0:
            continue
        x = np.arange(first, first + data.shape[1])
        with np.errstate(invalid="ignore"):
            mean, std = np.nanmean(data, 0), np.nanstd(data, 0)
        ax.fill_between(x, mean - std, mean + std, alpha=0.2, label="± 1 s.d. over runs")
        ax.plot(x, mean, lw=0.8, label=f"mean of {runs} runs")
        if trend is None:
            ax.plot(x, smooth(mean, max(1, len(x) // 10)), lw=2, label="running mean")
        else:
            curve, label = trend(x, mean)
            ax.plot(x, curve, lw=2, label=label)
            ax.legend(fontsize=6)
        ax.set_xlabel("episode")
        ax.set_title((titles or {}).get(key, key.replace("_", " ")))
    if trend is None:
        np.atleast_1d(axes)[0].legend(fontsize=7)
    fig.tight_layout()
    return fig


def read_sample(path: Path) -> dict[str, np.ndarray]:
    with open(path) as f:
        rows = list(csv.DictReader(f))
    return {k: np.array([float(r[k]) for r in rows]) for k in rows[0]} if rows else {}


def trajectories(run_dir: Path, route: np.ndarray | None, bounds) -> plt.Figure | None:
    """GPS paths of the sample episodes (early, middle, late), over the optimal route."""
    files = sorted(
        (run_dir / "samples").glob("run*_episode*.csv"),
        key=lambda p: int(p.stem.split("episode")[1]),
    )
    if not files:
        return None
    fig, axes = plt.subplots(1, len(files), figsize=(3.6 * len(files), 3.4), squeeze=False)
    for ax, path in zip(axes[0], files, strict=True):
        s = read_sample(path)
        if not s or np.isnan(s["x"]).all():
            continue
        if bounds is not None:  # the arena's walls
            (x0, x1), (y0, y1) = bounds
            ax.plot([x0, x1, x1, x0, x0], [y0, y0, y1, y1, y0], color="0.4", lw=1.5)
        if route is not None:
            ax.plot(route[:, 0], route[:, 1], "k--", lw=1, label="optimal route")
        ax.plot(s["x"], s["y"], lw=1, label="robot")
        ax.plot(s["x"][0], s["y"][0], "go", ms=4, label="start")
        ax.plot(s["x"][-1], s["y"][-1], "r*", ms=8, label="end")
        if bounds is not None:
            (x0, x1), (y0, y1) = bounds
            ax.set_xlim(x0 - 0.02, x1 + 0.02)
            ax.set_ylim(y0 - 0.02, y1 + 0.02)
        ax.set_aspect("equal")
        ax.set_title(f"{path.stem.replace('_', ' ')} ({len(s['x'])} steps)", fontsize=9)
    axes[0][0].legend(fontsize=6)
    fig.tight_layout()
    return fig


def write_training_plots(
    run_dir: Path, logger, arena: tuple[np.ndarray, Any] | None = None
) -> list[Path]:
    """Write ``plots/learning_curves.png``, and ``plots/trajectories.png`` where the env has an
    ``arena`` (its optimal route and walls: the env adapter's ``arena``)."""
    run_dir = Path(run_dir)
    out = run_dir / "plots"
    out.mkdir(exist_ok=True)
    written = []
    fig = learning_curves(logger.rows, logger.runs)
    fig.savefig(out / "learning_curves.png", dpi=110)
    logger.add_figure("plots/learning_curves", fig)
    plt.close(fig)
    written.append(out / "learning_curves.png")
    if arena is not None:
        route, bounds = arena
        fig = trajectories(run_dir, route, bounds)
        if fig is not None:
            fig.savefig(out / "trajectories.png", dpi=110)
            logger.add_figure("plots/trajectories", fig)
            plt.close(fig)
            written.append(out / "trajectories.png")
    return written
