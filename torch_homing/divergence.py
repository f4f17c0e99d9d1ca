"""A run whose TD error turns non-finite: an error that stops, or the run frozen while the rest
learn on (``TDConjLoss(on_divergence=...)``)."""

from __future__ import annotations

import warnings
from typing import TYPE_CHECKING, Literal

import torch

from torch_homing.batched import _user_stacklevel

if TYPE_CHECKING:
    from torch_homing.loss import TDConjLoss

OnDivergence = Literal["freeze", "raise"]


class DivergenceError(FloatingPointError):
    """The TD error became non-finite: θ has diverged (lower α). Raised by
    ``TDConjLoss(on_divergence="raise")`` and by the trainer."""


def register_frozen(loss: TDConjLoss, runs: int, device: torch.device) -> None:
    """``loss.frozen`` (the runs stopped by a non-finite δ) and ``loss.frozen_at`` (their
    update count then) as buffers, restored by a load."""
    loss.register_buffer("frozen", torch.zeros(runs, dtype=torch.bool, device=device))
    loss.register_buffer("frozen_at", torch.full((runs,), -1, device=device))
    loss._any_frozen = False  # (a Python flag: no host sync per step while no run is frozen)
    loss.register_load_state_dict_post_hook(_frozen_flag)


def _frozen_flag(loss: TDConjLoss, _keys) -> None:
    loss._any_frozen = bool(loss.frozen.any())


def diverged(loss: TDConjLoss, bad: list[int]) -> None:
    """Runs whose δ_t is not finite: a :class:`DivergenceError`, or (``on_divergence="freeze"``)
    frozen from this step on, named in a warning with the update where it happened."""
    if loss.on_divergence == "raise":
        raise DivergenceError(
            f"TD error is not finite for runs {bad}: θ has diverged; lower the step size α"
        )
    new = [r for r in bad if not bool(loss.frozen[r])]
    if not new:
        return
    loss.frozen[new] = True
    loss.frozen_at[new] = loss.n_updates[new]
    loss._any_frozen = True
    steps = loss.n_updates[new].tolist()
    warnings.warn(
        f"runs {new} diverged (TD error not finite) after {steps} updates: they are frozen, "
        "their θ no longer moves, while the other runs learn on; loss.frozen and "
        "loss.frozen_at name them (on_divergence='raise' stops instead; lower α)",
        RuntimeWarning,
        stacklevel=_user_stacklevel(),
    )
