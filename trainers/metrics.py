"""Per-episode measures (SPEC §5): accumulated per run, written to CSV and TensorBoard."""

from __future__ import annotations

import csv
import math
from pathlib import Path
from typing import Any

import numpy as np
import torch

EPISODE_COLUMNS = [
    "run",
    "episode",
    "return",
    "steps",
    "success",
    "sum_abs_dtheta",
    "wall_time",
    "positional_rms",
    "vectorial_rms",
    "exploration_share",
    "reactive_share",
    "lambda_mean",
    "lambda_out_of_bounds_share",
    "alpha",
    "alpha0",
    "epsilon",
    "sigma2",
    "total_steps",
]
SAMPLE_COLUMNS = [
    "t", "alpha", "epsilon", "td_error", "lambda", "lambda_raw", "action", "explored",
    "reactive", "reward", "nrb", "x", "y", "yaw",
]  # fmt: skip


class EpisodeAccumulator:
    """Running sums of one episode per run.

    The learner's measures (Σ|Δθ|, exploration, λ, out-of-bounds λ) stay a tensor on the
    learner's device, added to with one op per step (:meth:`add_learner`) and read only when an
    episode ends; the env's (return, steps, reactive share, route errors) are numpy, like the
    env's outputs.
    """

    FIELDS = ("ret", "steps", "dtheta", "explored", "reactive", "lam", "oob", "pos2", "vec2")
    LEARNER = ("dtheta", "explored", "lam", "oob")  # columns of :attr:`learner`
    ENV = ("ret", "steps", "reactive", "pos2", "vec2")

    def __init__(self, runs: int, device: torch.device | str = "cpu") -> None:
        self.runs = runs
        for name in self.ENV:
            setattr(self, name, np.zeros(runs))
        self.learner = torch.zeros(len(self.LEARNER), runs, dtype=torch.float64, device=device)
        self.start_time = np.zeros(runs)

    def add_learner(self, measures: torch.Tensor, active: torch.Tensor) -> None:
        """One step's ``[4, runs]`` learner measures (in :attr:`LEARNER` order), where active."""
        self.learner.addcmul_(measures, active)

    def add_env(self, reward: np.ndarray, active: np.ndarray, info: dict[str, np.ndarray]) -> None:
        """One step's env measures (``info``: the homing env's step_info, or empty)."""
        self.ret += reward * active
        self.steps += active
        if info:
            self.reactive += info["reactive"] * active
            self.pos2 += info["positional_error"] ** 2 * active
            self.vec2 += info["vectorial_error"] ** 2 * active

    def _learner_fields(self) -> dict[str, np.ndarray]:
        values = self.learner.cpu().numpy()
        return dict(zip(self.LEARNER, values, strict=True))

    def reset(self, mask: np.ndarray, now: float) -> None:
        for name in self.ENV:
            getattr(self, name)[mask] = 0.0
        self.learner[:, torch.as_tensor(mask, device=self.learner.device)] = 0.0
        self.start_time[mask] = now

    def state(self) -> dict[str, list[float]]:
        fields = {name: getattr(self, name) for name in self.ENV} | self._learner_fields()
        return {name: fields[name].tolist() for name in self.FIELDS} | {
            "start_time": self.start_time.tolist()
        }

    def load_state(self, state: dict[str, list[float]], now: float, elapsed: list[float]) -> None:
        for name in self.ENV:
            setattr(self, name, np.asarray(state[name], dtype=float))
        learned = torch.tensor([state[name] for name in self.LEARNER], dtype=torch.float64)
        self.learner.copy_(learned)
        # wall time resumes where it stopped, not where the old process's clock stood
        self.start_time = now - np.asarray(elapsed, dtype=float)

    def rows(self, runs: np.ndarray, now: float) -> dict[int, dict[str, float]]:
        """The measures of the episodes that just ended in ``runs``, by run."""
        learned = self._learner_fields()
        out = {}
        for r in runs:
            steps = max(self.steps[r], 1.0)
            out[int(r)] = {
                "return": self.ret[r],
                "steps": int(self.steps[r]),
                "sum_abs_dtheta": learned["dtheta"][r],
                "wall_time": now - self.start_time[r],
                "positional_rms": math.sqrt(self.pos2[r] / steps),
                "vectorial_rms": math.sqrt(self.vec2[r] / steps),
                "exploration_share": learned["explored"][r] / steps,
                "reactive_share": self.reactive[r] / steps,
                "lambda_mean": learned["lam"][r] / steps,
                "lambda_out_of_bounds_share": learned["oob"][r] / steps,
            }
        return out


class RunLogger:
    """Writes the per-episode table (``episodes.csv``), sample episodes and TensorBoard events.

    Every measure is a named TensorBoard scalar ``run_<r>/<measure>`` at step = episode, and
    ``mean/<measure>`` once every run has finished that episode.
    """

    def __init__(
        self,
        run_dir: Path,
        runs: int,
        tensorboard: bool = True,
        write_csv: bool = True,
        rows: list[dict[str, Any]] | None = None,
        homing: bool = True,
    ) -> None:
        self.run_dir = Path(run_dir)
        self.run_dir.mkdir(parents=True, exist_ok=True)
        self.runs, self.homing = runs, homing
        self.rows: list[dict[str, Any]] = list(rows or [])
        self.columns = [
            c for c in EPISODE_COLUMNS
            if homing or c not in ("positional_rms", "vectorial_rms", "reactive_share", "sigma2")
        ]  # fmt: skip
        self.csv_path = self.run_dir / "episodes.csv" if write_csv else None
        if self.csv_path is not None:  # (re)written from the rows kept so far: a resume drops
            with open(self.csv_path, "w", newline="") as f:  # rows past the checkpoint
                writer = csv.DictWriter(f, fieldnames=self.columns, extrasaction="ignore")
                writer.writeheader()
                writer.writerows(self.rows)
        self._pending: dict[int, list[dict[str, Any]]] = {}
        for row in self.rows:
            self._pending.setdefault(row["episode"], []).append(row)
        self._pending = {k: v for k, v in self._pending.items() if len(v) < runs}
        self.writer = None
        if tensorboard:
            from torch.utils.tensorboard import SummaryWriter

            done = min((self._count(r) for r in range(runs)), default=0)
            self.writer = SummaryWriter(str(self.run_dir / "tb"), purge_step=done + 1)

    def _count(self, run: int) -> int:
        return sum(1 for row in self.rows if row["run"] == run)

    def log_episode(self, row: dict[str, Any]) -> None:
        row = {k: (float(v) if isinstance(v, np.floating) else v) for k, v in row.items()}
        self.rows.append(row)
        if self.csv_path is not None:
            with open(self.csv_path, "a", newline="") as f:
                csv.DictWriter(f, fieldnames=self.columns, extrasaction="ignore").writerow(row)
        if self.writer is None:
            return
        episode = row["episode"]
        for key in self.columns[2:]:
            self.writer.add_scalar(f"run_{row['run']}/{key}", row[key], episode)
        group = self._pending.setdefault(episode, [])
        group.append(row)
        if len(group) == self.runs:
            for key in self.columns[2:]:
                self.writer.add_scalar(f"mean/{key}", np.mean([g[key] for g in group]), episode)
            del self._pending[episode]

    def log_scalars(self, prefix: str, values: dict[str, float], step: int = 0) -> None:
        if self.writer is not None:
            for key, value in values.items():
                self.writer.add_scalar(f"{prefix}/{key}", value, step)

    def log_sample_episode(self, run: int, episode: int, steps: list[dict[str, float]]) -> Path:
        """Per-step α, ε, δ_t, λ_t, pose... of one episode: a CSV file and TensorBoard scalars."""
        folder = self.run_dir / "samples"
        folder.mkdir(exist_ok=True)
        path = folder / f"run{run}_episode{episode}.csv"
        with open(path, "w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=SAMPLE_COLUMNS, extrasaction="ignore")
            writer.writeheader()
            writer.writerows(steps)
        if self.writer is not None:
            for s in steps:
                for key in ("alpha", "epsilon", "td_error", "lambda"):
                    self.writer.add_scalar(f"sample_run{run}_ep{episode}/{key}", s[key], s["t"])
        return path

    def add_figure(self, tag: str, figure, step: int = 0) -> None:
        if self.writer is not None:
            self.writer.add_figure(tag, figure, step, close=False)

    def close(self) -> None:
        if self.writer is not None:
            self.writer.flush()
            self.writer.close()
