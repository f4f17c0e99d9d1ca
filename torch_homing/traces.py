"""The trace kinds: e_t(a_t) on u's support from e_{t-1}(a_t), one small class per kind.

A kind is a class with ``row(decayed, row, u, gl, first, alpha, at)`` (its rule for row a_t)
and two flags; :data:`TRACE_RULES` is the factory :func:`extend_trace_` reads, so a new kind is
one class and one entry (docs/api.md, "Extending").
"""

from __future__ import annotations

from typing import Literal, get_args

import torch
from torch import Tensor

from torch_homing.checks import check_choice
from torch_homing.support import Support

TraceKind = Literal["accumulating", "replacing", "dutch"]
TRACE_KINDS: tuple[str, ...] = get_args(TraceKind)


class Accumulating:
    """e_t = γλ_t e_{t-1} + g_t (eq. 37): the paper's, and the only kind Theorem 1 covers."""

    true_online = False  # θ moves by (δ + Q − Q_old) e − (Q − Q_old) g, not δ e
    reads_row = False  # the rule reads e_{t-1}(a_t) before the decay

    def row(self, decayed, row, u, gl, first, alpha, at):
        return decayed + u


class Replacing:
    """e_t,i = g_t,i where |g_t,i| ≥ |γλ_t e_{t-1},i|, else γλ_t e_{t-1},i."""

    true_online = False
    reads_row = False

    def row(self, decayed, row, u, gl, first, alpha, at):
        new = torch.where(u.abs() >= decayed.abs(), u, decayed)
        return torch.where(first.unsqueeze(-1), u, new)


class Dutch:
    """e_t = γλ_t e_{t-1} + (1 − α γλ_t e_{t-1}ᵀg_t) g_t: true online TD(λ)'s trace (van Seijen
    et al., 2016), without their α factor, so every kind has the same scale for the forms."""

    true_online = True
    reads_row = True

    def row(self, decayed, row, u, gl, first, alpha, at):
        a = torch.as_tensor(alpha, dtype=u.dtype, device=u.device)
        coef = torch.where(first, 1.0, 1.0 - a * gl * at.dot(row))
        return decayed + coef.unsqueeze(-1) * u


#: Each kind's rule ``row(decayed, row, u, gl, first, alpha, at) -> e_t(a_t)``, on u's support:
#: ``row`` = e_{t-1}(a_t), ``decayed`` = γλ_t e_{t-1}(a_t) (0 where an episode starts), ``u``
#: its values, ``gl`` = γλ_t; the other rows only decay.
TRACE_RULES: dict[str, Accumulating | Replacing | Dutch] = {
    "accumulating": Accumulating(),
    "replacing": Replacing(),
    "dutch": Dutch(),
}


def trace_rule(kind: str):
    """The rule of trace kind ``kind``, or a ValueError listing the kinds."""
    rule = TRACE_RULES.get(kind)
    return rule if rule is not None else check_choice("trace", kind, TRACE_RULES, "trace kind")


def extend_trace_(kind: str, trace: Tensor, at: Support, gl: Tensor, first: Tensor, alpha):
    """e_{t-1} → e_t in place on ``trace`` ``[runs, A, m]``: every row decays by γλ_t (0 where
    an episode starts: a fill, so a non-finite old trace cannot leak), row a_t by the kind's
    rule. ``alpha``: the step size ``[runs]`` or a float (dutch). Returns row a_t on u's support
    after the decay and after the rule (for ‖e(a)‖₁)."""
    rule = trace_rule(kind)
    row = at.row(trace) if rule.reads_row else None
    trace.mul_(gl.view(-1, 1, 1))
    if first.any():
        trace.index_fill_(0, first.nonzero().squeeze(1), 0.0)
    decayed = at.row(trace)
    new = rule.row(decayed, row, at.uk, gl, first, alpha, at)
    at.set_row_(trace, new)
    return decayed, new
