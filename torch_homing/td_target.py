"""δ_t of each loss mode: Sarsa's, Watkins Q-learning's or TD's target, with the action gap,
and each run's α (0 for a frozen run)."""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Literal

from torch import Tensor

from torch_homing import conj
from torch_homing.conj import TD
from torch_homing.divergence import diverged
from torch_homing.transition import Transition, nonfinite_runs

if TYPE_CHECKING:
    from torch_homing.loss import TDConjLoss

LossMode = Literal["control", "q_learning", "prediction"]  # Sarsa | Watkins Q | TD: V(s)


def mode_td(
    loss: TDConjLoss,
    x: Transition,
    q: Tensor,
    next_values: Tensor,
    values: Callable[[], Tensor],
    alpha: Tensor,
) -> tuple[TD, Tensor, Tensor | None]:
    """``(TD, α, cut)``: δ_t with q = Q(s_t, a_t) ``[runs]``, ``next_values`` Q(s', ·)
    ``[runs, A]`` and ``values()`` Q(s_t, ·) (read only where needed); each run's α, 0 for a
    frozen run; in Q-learning the runs whose a_t is not greedy, whose trace is cut after the
    step (Watkins, as Stream Q(λ))."""
    if loss.mode == "q_learning":
        q_next = next_values.amax(-1)
    else:
        q_next = next_values.gather(-1, x.next_action.unsqueeze(-1)).squeeze(-1)
    delta = conj.td_error(x.reward, x.terminated, q_next, q, loss.rule.spec.gamma)
    here = values() if loss.action_gap or loss.mode == "q_learning" else None
    if loss.action_gap:
        delta = conj.advantage_td_error(delta, q, here.amax(-1), loss.action_gap)
    cut = None
    if loss.mode == "q_learning":
        cut = here.gather(-1, x.action.unsqueeze(-1)).squeeze(-1) < here.amax(-1)
    if bad := nonfinite_runs(delta.unsqueeze(-1)):
        diverged(loss, bad)
    td = TD(delta, q, q_next, x.done)
    if not loss._any_frozen:
        return td, alpha, cut
    keep = ~loss.frozen
    loss.reset_traces(loss.frozen)  # e_t = g_t, finite for a linear Q, 0 for another
    zeroed = (v.where(keep, 0.0) for v in (delta, q, q_next))
    return TD(*zeroed, x.done), alpha.where(keep, 0.0), cut
