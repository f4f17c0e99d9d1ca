"""The math of TD-conj(0), each equation once.

TD-conj(0) moves θ along conjugate-gradient directions. Theorem 1 of the paper shows this is
TD(λ) with a λ that sets itself every step (eq. 29-31)::

    δ_t = r_{t+1} + γ Q(s_{t+1}, a_{t+1}) − Q(s_t, a_t)          # td_error
    λ_t = bound(form(δ_t, δ_{t-1}, g_t, g_{t-1}, e_{t-1}, γ))    # choose_lambda; 0 on first steps
    e_t = γ λ_t e_{t-1} + g_t                                     # TRACE_RULES (e_0 = g_0, eq. 37)
    θ  ← θ + α δ_t e_t                                            # theta_step_

where g_t = ∇_θ Q(s_t, a_t) over the whole parameter vector. :func:`update_` is that step,
read top to bottom. The forms (:data:`FORMS`) are eq. 54 as printed, with
D = δ_t g_t − δ_{t-1} g_{t-1}:

========================  ============================================
``hs`` (Hestenes–Stiefel)  Dᵀg_t / (γ Dᵀe_{t-1})
``fr`` (Fletcher–Reeves)   δ_t ‖g_t‖² / (γ δ_{t-1} ‖g_{t-1}‖²)
``pr`` (Polak–Ribière)     Dᵀg_t / (γ δ_{t-1} ‖g_{t-1}‖²)
``hs_true_gradient``       −Dᵀg_t / (γ Dᵀe_{t-1}): HS written with the true gradient −2δg
``fixed``                  λ (the TD(λ)/Sarsa(λ) baseline)
========================  ============================================

The trace kinds (:data:`TRACE_RULES`), each usable with every form:

==================  ==============================================================================
``accumulating``    e_t = γλ_t e_{t-1} + g_t (the paper's; Theorem 1 holds for this kind only)
``replacing``       e_t,i = g_t,i where |g_t,i| ≥ |γλ_t e_{t-1},i|, else γλ_t e_{t-1},i (for 0/1
                    features Sutton & Barto's replacing trace)
``dutch``           e_t = γλ_t e_{t-1} + (1 − α γλ_t e_{t-1}ᵀg_t) g_t with the true-online step
                    θ ← θ + α(δ_t + Q_t − Q_old) e_t − α(Q_t − Q_old) g_t (van Seijen et al., 2016)
==================  ==============================================================================

A step bound composes with every form (not with ``dutch``, whose trace is built with α):
``step_bound="obgd"`` replaces α by :func:`obgd_alpha`, the streaming paper's
α / max(1, α κ max(|δ_t|, 1) ‖e_t‖₁), which keeps a deep Q's step from overshooting.

Every product runs on a per-action linear Q's rows (:class:`~torch_homing.support.Support`): g_t
is u_t in row a_t, so g is never built; any other Q's flat gradient is one row. SPEC §1's
``paper`` reading takes eq. 54's products on the state parts (u and Σ_a e(a)) and moves θ(a_t)
only. The leading dimension holds independent runs that never mix: vectors ``[runs, P]`` (rows
``[runs, A, m]``), scalars ``[runs]``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cached_property
from typing import Literal, NamedTuple, get_args

import torch
from torch import Tensor

from torch_homing.checks import check_choice
from torch_homing.support import Support
from torch_homing.trace_norm import TraceNorm
from torch_homing.traces import (  # noqa: F401  (conj's names for them too)
    TRACE_KINDS,
    TRACE_RULES,
    TraceKind,
    extend_trace_,
    trace_rule,
)

LambdaForm = Literal["hs", "fr", "pr", "hs_true_gradient", "fixed"]
LAMBDA_FORMS: tuple[str, ...] = get_args(LambdaForm)
BoundRule = Literal["clip", "xi", "none"]
# SPEC §1's two readings of eq. 54, and the two mixed ones (expert): see READINGS
Reading = Literal["gradient", "paper", "state_lambda", "taken_row"]
StepBound = Literal["none", "obgd"]  # ObGD: the streaming paper's overshoot bound
LambdaFrom = Literal["gradient", "state"]  # 0.3's first part of a reading
UpdateRows = Literal["all", "taken"]  # 0.3's second part


class ReadingParts(NamedTuple):
    """What a reading of eq. 54 fixes: where λ comes from, and which rows of θ move."""

    lambda_from: LambdaFrom  # g over the whole θ (SPEC §1), or the state features
    update_rows: UpdateRows  # every row (SPEC §1), or only θ(a_t) (eq. 53/56)


#: The readings: SPEC §1's ``gradient`` (the default) and ``paper``, and each part alone.
READINGS: dict[Reading, ReadingParts] = {
    "gradient": ReadingParts("gradient", "all"),
    "paper": ReadingParts("state", "taken"),
    "state_lambda": ReadingParts("state", "all"),
    "taken_row": ReadingParts("gradient", "taken"),
}


def reading_of(parts: tuple[str, str]) -> Reading:
    """The reading whose parts these are."""
    return next(r for r, own in READINGS.items() if own == tuple(parts))


@dataclass(frozen=True)
class LambdaSpec:
    """How λ_t is chosen: the form, its bounding rule (eq. 38/61, eq. 62, or none), and γ.

    Attributes:
        form: one of :data:`LAMBDA_FORMS`.
        lam: the constant λ of the ``fixed`` form (ignored otherwise).
        gamma: the reward discount γ.
        bounds: ``clip`` maps λ>1 to 1 and λ<0 to 0 (eq. 61); ``xi`` maps λ>1 to 1−ξ (eq. 62);
            ``none`` keeps the raw value (needed to check Theorem 1, which holds unclipped).
        xi: the ξ of eq. 62.
    """

    form: LambdaForm = "hs"
    lam: float = 0.0
    gamma: float = 1.0
    bounds: BoundRule = "clip"
    xi: float = 0.01

    def __post_init__(self) -> None:
        check_choice("form", self.form, FORMS, "λ form")
        check_choice("bounds", self.bounds, BoundRule, "λ bound rule")
        if not 0.0 <= self.gamma <= 1.0:
            raise ValueError(f"gamma must lie in [0, 1], got {self.gamma}")
        if self.form == "fixed" and not 0.0 <= self.lam <= 1.0:
            raise ValueError(f"the fixed λ must lie in [0, 1], got {self.lam}")
        if not 0.0 <= self.xi < 1.0:
            raise ValueError(f"xi must lie in [0, 1), got {self.xi}")


# -- eq. 54: each form's dot products and ratio ----------------------------------------------


class Form(NamedTuple):
    """A λ form: the dot products of eq. 54 it reads, with g = g_t, p = g_{t-1}, e = e_{t-1}
    (``gg`` = gᵀg, ``pp`` = pᵀp, ``gp`` = gᵀp, ``ge`` = gᵀe, ``pe`` = pᵀe), and its
    ``ratio(δ_t, δ_{t-1}, γ, dots) -> (numerator, denominator)``; ``fixed`` has none."""

    dots: tuple[str, ...]
    ratio: Callable[[Tensor, Tensor, float, dict[str, Tensor]], tuple[Tensor, Tensor]] | None


def _hs(delta, delta_prev, gamma, d):  # Dᵀg = δ_t gg − δ_{t-1} gp, Dᵀe = δ_t ge − δ_{t-1} pe
    return delta * d["gg"] - delta_prev * d["gp"], gamma * (delta * d["ge"] - delta_prev * d["pe"])


def _fr(delta, delta_prev, gamma, d):
    return delta * d["gg"], gamma * delta_prev * d["pp"]


def _pr(delta, delta_prev, gamma, d):
    return delta * d["gg"] - delta_prev * d["gp"], gamma * delta_prev * d["pp"]


def _hs_true_gradient(delta, delta_prev, gamma, d):
    num, den = _hs(delta, delta_prev, gamma, d)
    return -num, den


FORMS: dict[str, Form] = {
    "hs": Form(("gg", "gp", "ge", "pe"), _hs),
    "fr": Form(("gg", "pp"), _fr),
    "pr": Form(("gg", "pp", "gp"), _pr),
    "hs_true_gradient": Form(("gg", "gp", "ge", "pe"), _hs_true_gradient),
    "fixed": Form((), None),
}


def lambda_dots(
    needs: tuple[str, ...], at: Support, prev: Support, trace: Tensor, state: bool
) -> dict[str, Tensor]:
    """The dot products ``needs`` names, on u's support: g_t is u_t in row a_t (``at``),
    g_{t-1} is u_{t-1} in row a_{t-1} (``prev``), e_{t-1} is ``trace`` ``[runs, A, m]``.
    With ``state`` they are those of u_t, u_{t-1} and the state trace Σ_a e(a) (SPEC §1)."""
    return {name: _PRODUCTS[name](at, prev, trace, state) for name in needs}


def _trace_part(s: Support, trace: Tensor, state: bool) -> Tensor:
    return s.state(trace) if state else s.row(trace)


_PRODUCTS = {  # (at, prev, trace, state) -> the product
    "gg": lambda at, prev, trace, state: at.dot(at.uk),
    "pp": lambda at, prev, trace, state: prev.dot(prev.uk),
    # g_t and g_{t-1} share a row only where a_t = a_{t-1} (the state parts: always)
    "gp": lambda at, prev, trace, state: _same_row(at, prev, state, at.dot(at.on(prev.u))),
    "ge": lambda at, prev, trace, state: at.dot(_trace_part(at, trace, state)),
    "pe": lambda at, prev, trace, state: prev.dot(_trace_part(prev, trace, state)),
}


def _same_row(at: Support, prev: Support, state: bool, gp: Tensor) -> Tensor:
    return gp if state else torch.where(at.action == prev.action, gp, 0.0)


class LambdaStep(NamedTuple):
    """λ_t as :func:`choose_lambda` chose it, per run."""

    lam: Tensor  # after bounding; 0 on first steps
    lam_raw: Tensor  # before bounding
    out_of_bounds: Tensor  # raw λ outside [0, 1] (bool)
    degenerate: Tensor  # zero/tiny/non-finite denominator or quotient (bool)


def choose_lambda(
    spec: LambdaSpec, delta: Tensor, delta_prev: Tensor, dots: dict[str, Tensor], first: Tensor
) -> LambdaStep:
    """λ_t of eq. 54 from its form's ``dots``, bounded (eq. 61/62); 0 on an episode's first
    step (``first``), where there is no e_{t-1}.

    A step is degenerate where the denominator is zero, subnormal or non-finite, or the
    quotient is not finite (δ_{t-1} = 0, Dᵀe_{t-1} = 0, ...): its λ is 0, so the trace
    restarts from g_t instead of turning θ into NaN.
    """
    if spec.form == "fixed":  # a constant in [0, 1]: its own bound, never degenerate
        lam = torch.where(first, 0.0, torch.full_like(delta, spec.lam))
        never = torch.zeros_like(first)
        return LambdaStep(lam, lam, never, never)
    num, den = FORMS[spec.form].ratio(delta, delta_prev, spec.gamma, dots)
    info = torch.finfo(den.dtype)
    size = den.abs()  # NaN fails both comparisons
    ok = (size >= info.tiny) & (size <= info.max)
    lam = num / torch.where(ok, den, 1.0)
    ok &= lam.abs() <= info.max  # isfinite(λ) in two ops, not four
    lam_raw = torch.where(ok & ~first, lam, 0.0)
    lam = bound_lambda(spec, lam_raw)
    out = lam_raw != (lam if spec.bounds == "clip" else lam_raw.clamp(0.0, 1.0))
    return LambdaStep(lam, lam_raw, out, ~ok & ~first)


def bound_lambda(spec: LambdaSpec, lam_raw: Tensor) -> Tensor:
    """Force λ into [0, 1] (eq. 38/61), or into [0, 1−ξ] for λ>1 (eq. 62), or not at all."""
    if spec.bounds == "none":
        return lam_raw
    if spec.bounds == "clip":
        return lam_raw.clamp(0.0, 1.0)
    return torch.where(lam_raw > 1.0, 1.0 - spec.xi, lam_raw).clamp_min(0.0)


# -- δ and θ's step -----------------------------------------------------------------------------


def td_error(reward: Tensor, terminated: Tensor, q_next: Tensor, q: Tensor, gamma: float) -> Tensor:
    """δ_t = r_{t+1} + γ Q(s_{t+1}, a_{t+1}) − Q(s_t, a_t), with no bootstrap where the episode
    terminated (a truncation bootstraps). All ``[runs]``; ``terminated`` bool."""
    bootstrap = torch.where(terminated, 0.0, q_next)
    return reward + (bootstrap if gamma == 1.0 else gamma * bootstrap) - q


def advantage_td_error(delta: Tensor, q: Tensor, q_max: Tensor, kappa: float) -> Tensor:
    """Advantage learning's δ_t − κ (max_b Q(s_t, b) − Q(s_t, a_t)) (Baird 1999; Bellemare et
    al. 2016): a non-greedy action's value is pulled down by κ times its gap to the greedy
    one, which widens the action gap; the greedy action's δ_t is unchanged. κ in [0, 1)."""
    return delta - kappa * (q_max - q)


def step_coefficients(
    kind: TraceKind, delta: Tensor, q: Tensor | None = None, q_old: Tensor | None = None
) -> tuple[Tensor, Tensor | None]:
    """``(c_e, c_g)`` per run with Δθ = α (c_e e_t + c_g g_t): (δ_t, None) — the paper's
    θ ← θ + α δ_t e_t — or, for a true-online trace, (δ_t + Q_t − Q_old, −(Q_t − Q_old)), with
    Q_old the same state-action's value under θ_{t-1} (Q_t on an episode's first step)."""
    if not trace_rule(kind).true_online:
        return delta, None
    if q is None or q_old is None:
        raise ValueError(f"the true-online step of {kind} traces needs Q_t and Q_old")
    diff = q - q_old
    return delta + diff, -diff


def theta_step_(
    theta: Tensor | None,
    trace: Tensor,
    at: Support,
    scale: Tensor,
    g_scale: Tensor | None = None,
    taken: bool = False,
    out: Tensor | None = None,
) -> Tensor | None:
    """Δθ = scale·e_t + g_scale·g_t (``[runs]`` each; g_t = u_t in row a_t), added to θ
    ``[runs, A, m]`` in place, or returned (θ-shaped) where ``theta`` is None. ``taken``: only
    row a_t moves (the ``paper`` reading, eq. 53/56). ``out``: a reused work tensor for a dense
    Δθ (a fresh one each step costs more in page faults than the arithmetic)."""
    g = None if g_scale is None else g_scale.unsqueeze(-1)
    if taken:
        actions, m = trace.shape[1:]
        index = at.rows * actions + at.action  # rows a_t of the [runs·A, m] view
        row = trace.view(-1, m).index_select(0, index).mul_(scale.unsqueeze(-1))
        if g is not None:
            row.add_(g * at.u)
        if theta is None:
            return torch.zeros_like(trace).index_put_((at.rows, at.action), row)
        return theta.view(-1, m).index_add_(0, index, row)
    if theta is not None and at.ones is not None:  # 0/1 u: one fused pass, then its k entries
        theta.addcmul_(trace, scale.view(-1, 1, 1))
        if g is not None:
            at.add_row_(theta, g * at.uk)
        return theta
    update = torch.mul(trace, scale.view(-1, 1, 1), out=out)
    if g is not None:
        at.add_row_(update, g * at.uk)
    return update if theta is None else theta.add_(update)


# -- one step ----------------------------------------------------------------------------------


def obgd_alpha(alpha: Tensor, delta: Tensor, trace_l1: Tensor, kappa: float) -> Tensor:
    """ObGD's step size (Elsayed, Vasan & Mahmood 2024, Algorithm 3), per run ``[runs]``:
    α / max(1, α κ max(|δ_t|, 1) ‖e_t‖₁), so that one step cannot overshoot its TD target."""
    overshoot = alpha * kappa * delta.abs().clamp_min(1.0) * trace_l1
    return alpha / overshoot.clamp_min(1.0)


@dataclass(frozen=True)
class Rule:
    """What an update does: the λ form, the trace kind, the reading of eq. 54 and the step
    bound (``"obgd"``: :func:`obgd_alpha` with ``kappa``; ``"none"``: α as given)."""

    spec: LambdaSpec
    trace: TraceKind = "accumulating"
    reading: Reading = "gradient"
    step_bound: StepBound = "none"
    kappa: float = 2.0

    def __post_init__(self) -> None:
        trace_rule(self.trace)
        check_choice("reading", self.reading, Reading)
        check_choice("step_bound", self.step_bound, StepBound)
        if not (math.isfinite(self.kappa) and self.kappa > 0):
            raise ValueError(f"kappa={self.kappa!r}: ObGD's κ must be a finite number > 0")
        if self.step_bound != "none" and trace_rule(self.trace).true_online:
            raise ValueError(
                f"step_bound={self.step_bound!r} with trace={self.trace!r}: a dutch trace is "
                "built with α before the bound shrinks it; use trace='accumulating' or "
                "'replacing' with a step bound"
            )


class TD(NamedTuple):
    """The TD part of one transition, per run: δ_t, Q(s_t, a_t), Q(s_{t+1}, a_{t+1}), done."""

    delta: Tensor
    q: Tensor
    q_next: Tensor
    done: Tensor


@dataclass
class ConjStep:
    """What one step did, per run ``[runs]``. ``trace_l1`` (‖e‖₁ θ moved along: e_t, or
    e_t(a_t) with a taken row) and ``theta_bound`` (max|Δθ| ≤ |α c_e|·‖e‖₁ + |α c_g|·‖u‖∞)
    are measured when first read (a pass over a dense e): read them before the next step."""

    trace: Tensor  # e_t [runs, P]
    lam: Tensor  # λ_t used
    lam_raw: Tensor  # λ_t before bounding
    out_of_bounds: Tensor  # raw λ outside [0, 1] (bool)
    degenerate: Tensor  # λ_t forced to 0 by a degenerate denominator (bool)
    td_error: Tensor | None = None  # δ_t
    update: Tensor | None = None  # Δθ, θ-shaped, where θ was not moved in place
    measure: Callable[[], tuple[Tensor, Tensor]] | None = field(default=None, repr=False)

    @cached_property
    def _measured(self) -> tuple[Tensor, Tensor]:
        return self.measure()

    trace_l1 = property(lambda self: self._measured[0])
    theta_bound = property(lambda self: self._measured[1])


def update_(
    rule: Rule, state: dict, at: Support, td: TD, alpha: Tensor, theta: Tensor | None = None
) -> ConjStep:
    """One step of TD(λ_t) on Q's rows ``[runs, A, m]``: λ_t (eq. 54), e_t, and θ moved by
    α × (its step) in place (or Δθ returned in ``update`` where ``theta`` is None). ``state``
    holds the trace and what step t − 1 left (:func:`remember_` writes it for step t + 1)."""
    spec, parts = rule.spec, READINGS[rule.reading]
    first, trace = ~state["has_prev"], state["trace"].view(at.rows.shape[0], -1, at.u.shape[-1])
    prev = Support(at.rows, state["a_prev"], state["u_prev"], _ones_prev(state, at.ones))
    state_lambda = parts.lambda_from == "state"
    dots = lambda_dots(FORMS[spec.form].dots, at, prev, trace, state_lambda)
    lam = choose_lambda(spec, td.delta, state["delta_prev"], dots, first)  # λ_t
    gl = spec.gamma * lam.lam
    norms = TraceNorm(state, trace, at, taken=parts.update_rows == "taken")
    rows = extend_trace_(rule.trace, trace, at, gl, first, alpha)  # e_t
    l1 = norms.after_step(gl, first, rows)  # ‖e_t‖₁, measured when first read
    if rule.step_bound == "obgd":
        alpha = obgd_alpha(alpha, td.delta, l1(), rule.kappa)
    q_old = torch.where(first, td.q, state["q_old"])
    c_e, c_g = step_coefficients(rule.trace, td.delta, td.q, q_old)
    scale, g_scale = alpha * c_e, None if c_g is None else alpha * c_g  # Δθ = scale e + g_scale g
    work = norms.work() if theta is not None and at.ones is None else None
    moved = theta_step_(theta, trace, at, scale, g_scale, norms.taken, work)
    measure = lambda: (l1(), norms.theta_bound(l1(), scale, g_scale))  # noqa: E731
    step = ConjStep(state["trace"], *lam, td.delta, moved if theta is None else None, measure)
    remember_(state, spec, at, td, step)
    return step


def _ones_prev(state: dict, ones: Tensor | None) -> Tensor | None:
    """The ones of u_{t-1} (binary inputs): kept by the last step, or found in u_{t-1}."""
    prev = state.get("ones_prev")
    if ones is None or (prev is not None and prev.shape == ones.shape):
        return None if ones is None else prev
    return state["u_prev"].abs().topk(ones.shape[1], dim=-1).indices.sort(-1).values


def remember_(state: dict, spec: LambdaSpec, at: Support, td: TD, step: ConjStep) -> None:
    """What the next step reads as t − 1 (Q_old: this step's bootstrap value), the counters; a
    fixed λ is reported on first steps too, so a run's mean logged λ is λ (the trace used 0)."""
    state["q_old"].copy_(td.q_next)
    state["u_prev"].copy_(at.u)
    state["ones_prev"] = at.ones
    state["a_prev"].copy_(at.action)
    state["delta_prev"].copy_(td.delta)
    torch.logical_not(td.done, out=state["has_prev"])
    state["n_updates"].add_(1)
    if spec.form == "fixed":
        step.lam = step.lam_raw = torch.full_like(step.lam, spec.lam)
    else:
        state["n_out_of_bounds"].add_(step.out_of_bounds)
        state["n_degenerate"].add_(step.degenerate)


# -- flat vectors: any Q's gradient as one row ---------------------------------------------


def conj_trace_step(
    spec: LambdaSpec,
    delta: Tensor,
    grad: Tensor,
    delta_prev: Tensor,
    grad_prev: Tensor,
    trace_prev: Tensor,
    first: Tensor,
    kind: TraceKind = "accumulating",
    alpha: Tensor | float | None = None,
    project: Callable[[Tensor], Tensor] | None = None,
) -> ConjStep:
    """One backward-view step of TD(λ_t) on flat vectors ``[runs, P]``: λ_t, then e_t (a new
    tensor). δ_t, δ_{t-1}, ``first`` (an episode's first step) are ``[runs]``; ``alpha`` the
    step size (dutch only); ``project`` maps g_t, g_{t-1} and e_{t-1} before λ is computed
    (e.g. :meth:`~torch_homing.qnet.LinearQNetwork.state_part`: λ from the state features)."""
    views = (grad, grad_prev, trace_prev)
    lam = _flat_lambda(
        spec, delta, delta_prev, views if project is None else map(project, views), first
    )
    return ConjStep(trace_update(trace_prev, grad, spec.gamma * lam.lam, first, kind, alpha), *lam)


def raw_lambda(spec: LambdaSpec, delta, delta_prev, grad, grad_prev, trace_prev):
    """λ_t of eq. 54 before bounding on flat vectors ``[runs, P]``, and the mask of degenerate
    steps (:func:`choose_lambda`): ``(lam_raw, degenerate)``, both ``[runs]``."""
    never = torch.zeros_like(delta, dtype=torch.bool)
    lam = _flat_lambda(spec, delta, delta_prev, (grad, grad_prev, trace_prev), never)
    return lam.lam_raw, lam.degenerate


def _one_row(vector: Tensor) -> Support:
    """A flat vector ``[runs, P]`` as g_t of a one-row Q (A = 1, a_t = 0)."""
    rows = torch.arange(vector.shape[0], device=vector.device)
    return Support(rows, torch.zeros_like(rows), vector)


def _flat_lambda(spec, delta, delta_prev, views, first) -> LambdaStep:
    grad, grad_prev, trace_prev = views
    at, prev = _one_row(grad), _one_row(grad_prev)
    dots = lambda_dots(FORMS[spec.form].dots, at, prev, trace_prev.unsqueeze(1), False)
    return choose_lambda(spec, delta, delta_prev, dots, first)


def trace_update(
    trace_prev: Tensor,
    grad: Tensor,
    gamma_lambda: Tensor,
    first: Tensor,
    kind: TraceKind = "accumulating",
    alpha: Tensor | float | None = None,
) -> Tensor:
    """e_t from e_{t-1}, g_t ``[runs, P]`` and γλ_t ``[runs]`` by the rule of ``kind``; e_t =
    g_t where ``first``. ``alpha``: the step size (dutch only; the trace is exact for an α
    constant within an episode, as in the trainer)."""
    if trace_rule(kind).true_online and alpha is None:
        raise ValueError(f"the {kind} trace needs the step size alpha of the update")
    trace = trace_prev.clone().unsqueeze(1)
    extend_trace_(kind, trace, _one_row(grad), gamma_lambda, first, alpha)
    return trace.squeeze(1)
