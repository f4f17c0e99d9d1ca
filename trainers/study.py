"""Parameter studies in one batch: each run's α₀ and env seed, and stopping a run that diverges.

A study (``+experiment=param_study``, SPEC §6) runs every α of one algorithm's grid, each with
``study.seeds_per_alpha`` seeds, as the independent runs of one job: run r learns with
α₀ = ``alphas[r // seeds_per_alpha]`` (through the loss's per-run ``step_weight``) from the env
seed of its seed index ``r % seeds_per_alpha``, so every α of the grid meets the same start
states. Under a policy that draws no random numbers (MountainCar's greedy one) run r is bit for
bit the run ``r % seeds_per_alpha`` of a job with ``alpha0=alphas[r // seeds_per_alpha]``; with
exploration the batch's one policy generator gives it other (equally independent) draws.

Seeds: a job's env seeds are ``seed * 10_007 + index``; the study uses ``seed=0`` (indices
0..seeds_per_alpha-1), a final comparison ``seed=1000`` or above, so the two never share a start.
"""

from __future__ import annotations

import math

import numpy as np
import torch
from omegaconf import DictConfig

from torch_homing.loss import TDConjLoss
from torch_homing.policy import decay_schedule
from torch_homing.qnet import LinearQNetwork


def is_study(cfg: DictConfig) -> bool:
    study = cfg.get("study")
    return bool(study is not None and study.get("alphas"))


def check_study(cfg: DictConfig) -> None:
    """A ValueError naming the fix unless ``study`` and ``runs`` agree."""
    if not is_study(cfg):
        return
    alphas, per = list(cfg.study.alphas), int(cfg.study.seeds_per_alpha)
    if per < 1:
        raise ValueError(f"study.seeds_per_alpha must be >= 1, got {per}")
    if any(not a > 0 for a in alphas):
        raise ValueError(f"study.alphas must all be > 0, got {alphas}")
    if cfg.runs != len(alphas) * per:
        raise ValueError(
            f"runs={cfg.runs}, but a study of {len(alphas)} alphas x {per} seeds has "
            f"{len(alphas) * per} runs: set runs={len(alphas) * per} (or leave runs to "
            "+experiment=param_study, which sets it from the grid)"
        )


def run_alpha0(cfg: DictConfig) -> np.ndarray:
    """α₀ of every run ``[runs]``: the study's grid, or ``alpha0`` for all."""
    check_study(cfg)
    if not is_study(cfg):
        return np.full(cfg.runs, float(cfg.alpha0))
    return np.repeat(np.asarray(cfg.study.alphas, dtype=np.float64), cfg.study.seeds_per_alpha)


def alpha_table(cfg: DictConfig) -> np.ndarray:
    """α_ep of every episode number 1..EP+1 and run, ``[EP + 1, runs]`` (eq. 60 per run)."""
    numbers = torch.arange(1, cfg.episodes + 2).unsqueeze(-1)
    alpha0 = torch.as_tensor(run_alpha0(cfg))
    return decay_schedule(alpha0, cfg.n0 * cfg.episodes, numbers).numpy()


def run_seeds(cfg: DictConfig) -> list[int]:
    """The reset seed of every run: its seed index is r (r mod seeds_per_alpha in a study)."""
    per = int(cfg.study.seeds_per_alpha) if is_study(cfg) else cfg.runs
    return [cfg.seed * 10_007 + r % per for r in range(cfg.runs)]


def theta_extent(weight: torch.Tensor) -> torch.Tensor:
    """Per run, max|θ| ``[runs]`` (NaN where θ holds a NaN): from amax and amin, so no θ-sized
    |θ| is built."""
    flat = weight.detach().flatten(1)
    return torch.maximum(flat.amax(1), flat.amin(1).neg())


#: below this share of the divergence bound, the bound on max|θ| needs no read of θ (the
#: margin covers the rounding of the bound's sums and of θ's updates over any run length)
EXTENT_MARGIN = 0.999


class DivergenceWatch:
    """A study's watch on each run's max|θ| against ``study.divergence_bound``. θ is read (a
    pass over it) only where a bound on max|θ|, grown by each step's bound on |Δθ|, could have
    passed the limit, so the same runs stop at the same step as with a read every step."""

    def __init__(self, limit: float, dtype: torch.dtype, device: torch.device) -> None:
        self.limit = limit
        self.extent: torch.Tensor | None = None  # ≥ max|θ| per run [runs]; None: unknown
        self._infinity = torch.tensor(math.inf, dtype=dtype, device=device)

    def passed(self, theta: torch.Tensor, change: torch.Tensor | None) -> np.ndarray | None:
        """The runs (bool ``[runs]``) whose max|θ| is past the limit or NaN after a step that
        moved θ by at most ``change`` per run (None: unknown, read θ); None where none can be."""
        if self.extent is not None and change is not None:
            # one ulp up per step: θ's fused updates may round up by that much
            self.extent = torch.nextafter(self.extent + change, self._infinity)
            if bool((self.extent <= EXTENT_MARGIN * self.limit).all()):  # (NaN: read θ)
                return None
        self.extent = theta_extent(theta)
        return (~(self.extent <= self.limit)).cpu().numpy()  # NaN: diverged too

    def zeroed(self, runs: np.ndarray) -> None:
        """The runs (bool ``[runs]``) whose θ was zeroed (:func:`freeze_runs`)."""
        self.extent[torch.as_tensor(runs, device=self.extent.device)] = 0.0


@torch.no_grad()
def freeze_runs(q: LinearQNetwork, loss: TDConjLoss, runs: np.ndarray) -> None:
    """Zero θ and the loss's per-run state of ``runs`` (a bool mask), so a stopped run's numbers
    stay finite while the batch goes on (its step weight is 0 from now on)."""
    mask = torch.as_tensor(runs, device=q.theta.device)
    for p in q.parameters():
        p[mask] = 0.0
    loss.zero_runs_(mask)
