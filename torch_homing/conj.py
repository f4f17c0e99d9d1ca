"""The math of TD-conj(0), in one place.

TD-conj(0) moves θ along conjugate-gradient directions. Theorem 1 of the paper shows this is
TD(λ) with a λ that sets itself every step (eq. 29-31)::

    λ_t = clip(form(δ_t, δ_{t-1}, g_t, g_{t-1}, e_{t-1}, γ))    # not on an episode's first step
    e_t = γ λ_t e_{t-1} + g_t                                  # e_0 = g_0 (eq. 37)
    θ  ← θ + α δ_t e_t

where g_t = ∇_θ Q(s_t, a_t) over the whole parameter vector. The forms are eq. 54 as printed,
with D = δ_t g_t − δ_{t-1} g_{t-1}:

========================  ============================================
``hs`` (Hestenes–Stiefel)  Dᵀg_t / (γ Dᵀe_{t-1})
``fr`` (Fletcher–Reeves)   δ_t ‖g_t‖² / (γ δ_{t-1} ‖g_{t-1}‖²)
``pr`` (Polak–Ribière)     Dᵀg_t / (γ δ_{t-1} ‖g_{t-1}‖²)
``hs_true_gradient``       −Dᵀg_t / (γ Dᵀe_{t-1}): HS written with the true gradient −2δg
``fixed``                  λ (the TD(λ)/Sarsa(λ) baseline)
========================  ============================================

Trace kinds (:data:`TRACE_KINDS`), each usable with every λ form, in :func:`trace_update`:

==================  ==============================================================================
``accumulating``    e_t = γλ_t e_{t-1} + g_t (the paper's; Theorem 1 holds for this kind only)
``replacing``       e_t,i = g_t,i where |g_t,i| ≥ |γλ_t e_{t-1},i|, else γλ_t e_{t-1},i: for 0/1
                    features exactly Sutton & Barto's replacing trace (e_i = 1 on active features,
                    decay elsewhere), max(γλe, φ) for non-negative features
``dutch``           e_t = γλ_t e_{t-1} + (1 − α_t γλ_t e_{t-1}ᵀg_t) g_t with the true-online step
                    θ ← θ + α(δ_t + Q_t − Q_old) e_t − α(Q_t − Q_old) g_t (van Seijen et al., 2016)
==================  ==============================================================================

Where λ_t comes from (``lambda_from`` of :class:`~torch_homing.loss.TDConjLoss`): SPEC §1 computes
it from g over the whole θ (``gradient``, the default). For a per-action linear Q, eq. 54 can also
be read with the *state* features φ_t, φ_{t-1} and the state part of the trace (``state``): pass
``project`` to :func:`conj_trace_step`, and λ is computed from project(g_t), project(g_{t-1}),
project(e_{t-1}) while the trace itself stays per action.

Every function is batched: the leading dimension holds independent runs that never mix.
Vectors are flattened parameters, shape ``[runs, P]``; scalars are ``[runs]``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal, NamedTuple, get_args

import torch
from torch import Tensor

from torch_homing.binary_inputs import RowOnes

LambdaForm = Literal["hs", "fr", "pr", "hs_true_gradient", "fixed"]
LAMBDA_FORMS: tuple[str, ...] = get_args(LambdaForm)
BoundRule = Literal["clip", "xi", "none"]
BOUND_RULES: tuple[str, ...] = get_args(BoundRule)
TraceKind = Literal["accumulating", "replacing", "dutch"]
TRACE_KINDS: tuple[str, ...] = get_args(TraceKind)
# λ from g over the whole θ (SPEC §1), or eq. 54 read with the state features (see above)
LambdaFrom = Literal["gradient", "state"]
# θ ← θ + αδe over every row (SPEC §1), or only the taken action's row θ(a_t) (eq. 53/56)
UpdateRows = Literal["all", "taken"]
Reading = Literal["gradient", "paper"]  # SPEC §1: (lambda_from, update_rows) of READINGS


def check_choice(name: str, value: Any, choices: Any, what: str | None = None) -> Any:
    """``value`` if it is one of the ``Literal`` type ``choices``, else a ValueError naming
    ``name`` (and ``what`` it is), the value and the choices. Every choice argument of the
    library and every choice field of the trainer's config is checked here."""
    allowed = get_args(choices)
    if value not in allowed:
        listed = ", ".join(str(c) for c in allowed)
        head = f"unknown {what} {value!r}: {name}" if what else f"{name}={value!r}:"
        raise ValueError(f"{head} must be one of {listed}")
    return value


def check_trace_kind(kind: str) -> TraceKind:
    """``kind`` if it names a trace kind (:data:`TRACE_RULES`), else a ValueError listing them."""
    return _check_named("trace", kind, TRACE_RULES, "trace kind")


def _check_named(name: str, value: Any, table: dict, what: str) -> Any:
    """``value`` if it is a key of ``table`` (a registry of rules), else a ValueError."""
    if value not in table:
        raise ValueError(f"unknown {what} {value!r}: {name} must be one of {', '.join(table)}")
    return value


#: SPEC §1's two readings of eq. 54 as ``(lambda_from, update_rows)``.
READINGS: dict[Reading, tuple[LambdaFrom, UpdateRows]] = {
    "gradient": ("gradient", "all"),
    "paper": ("state", "taken"),
}


def reading_parts(
    reading: Reading = "gradient",
    lambda_from: LambdaFrom | None = None,
    update_rows: UpdateRows | None = None,
) -> tuple[LambdaFrom, UpdateRows]:
    """``(lambda_from, update_rows)`` of a reading, with the parts given as expert overrides.

    ``gradient`` is the base whose parts may be changed one at a time (a mixed reading);
    ``paper`` fixes both, so a part that contradicts it is an error, not a silent mix.
    """
    check_choice("reading", reading, Reading)
    if lambda_from is not None:
        check_choice("lambda_from", lambda_from, LambdaFrom)
    if update_rows is not None:
        check_choice("update_rows", update_rows, UpdateRows)
    own_lambda, own_rows = READINGS[reading]
    if reading == "paper":
        given = (("lambda_from", lambda_from, own_lambda), ("update_rows", update_rows, own_rows))
        clash = [f"{key}={value!r}" for key, value, own in given if value not in (None, own)]
        if clash:
            raise ValueError(
                f"reading='paper' means lambda_from='state' and update_rows='taken', but "
                f"{' and '.join(clash)} was given: drop it, or mix the parts under "
                "reading='gradient' (e.g. lambda_from='state' alone)"
            )
    return lambda_from or own_lambda, update_rows or own_rows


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
        _check_named("form", self.form, LAMBDA_DOTS, "λ form")
        check_choice("bounds", self.bounds, BoundRule, "λ bound rule")
        if not 0.0 <= self.gamma <= 1.0:
            raise ValueError(f"gamma must lie in [0, 1], got {self.gamma}")
        if self.form == "fixed" and not 0.0 <= self.lam <= 1.0:
            raise ValueError(f"the fixed λ must lie in [0, 1], got {self.lam}")
        if not 0.0 <= self.xi < 1.0:
            raise ValueError(f"xi must lie in [0, 1), got {self.xi}")


def _dot(a: Tensor, b: Tensor) -> Tensor:
    return (a * b).sum(-1)


#: The dot products of eq. 54 each λ form reads, with g = g_t, p = g_{t-1}, e = e_{t-1}:
#: ``gg`` = gᵀg, ``pp`` = pᵀp, ``gp`` = gᵀp, ``ge`` = gᵀe, ``pe`` = pᵀe. Both ways in (flat
#: vectors and a linear Q's rows) compute exactly these, so they cannot disagree on a form.
LAMBDA_DOTS: dict[str, tuple[str, ...]] = {
    "hs": ("gg", "gp", "ge", "pe"),
    "fr": ("gg", "pp"),
    "pr": ("gg", "pp", "gp"),
    "hs_true_gradient": ("gg", "gp", "ge", "pe"),
    "fixed": (),
}


def _hs(delta: Tensor, delta_prev: Tensor, gamma: float, d: dict[str, Tensor]):
    return delta * d["gg"] - delta_prev * d["gp"], gamma * (delta * d["ge"] - delta_prev * d["pe"])


def _fr(delta: Tensor, delta_prev: Tensor, gamma: float, d: dict[str, Tensor]):
    return delta * d["gg"], gamma * delta_prev * d["pp"]


def _pr(delta: Tensor, delta_prev: Tensor, gamma: float, d: dict[str, Tensor]):
    return delta * d["gg"] - delta_prev * d["gp"], gamma * delta_prev * d["pp"]


def _hs_true_gradient(delta: Tensor, delta_prev: Tensor, gamma: float, d: dict[str, Tensor]):
    num, den = _hs(delta, delta_prev, gamma, d)
    return -num, den


#: Each λ form's ratio ``(numerator, denominator)`` of eq. 54 from δ_t, δ_{t-1}, γ and its
#: :data:`LAMBDA_DOTS`; D = δ_t g − δ_{t-1} p, so Dᵀg = δ_t gg − δ_{t-1} gp and
#: Dᵀe = δ_t ge − δ_{t-1} pe. ``fixed`` has none: its λ is the constant.
LAMBDA_RATIOS: dict[str, Callable[..., tuple[Tensor, Tensor]]] = {
    "hs": _hs,
    "fr": _fr,
    "pr": _pr,
    "hs_true_gradient": _hs_true_gradient,
}


def flat_dots(needs: tuple[str, ...], grad: Tensor, grad_prev: Tensor, trace_prev: Tensor):
    """The dot products ``needs`` names (:data:`LAMBDA_DOTS`) of flat vectors ``[runs, P]``."""
    pairs = {
        "gg": (grad, grad),
        "pp": (grad_prev, grad_prev),
        "gp": (grad, grad_prev),
        "ge": (grad, trace_prev),
        "pe": (grad_prev, trace_prev),
    }
    return {name: _dot(*pairs[name]) for name in needs}


def raw_lambda(
    spec: LambdaSpec,
    delta: Tensor,
    delta_prev: Tensor,
    grad: Tensor,
    grad_prev: Tensor,
    trace_prev: Tensor,
) -> tuple[Tensor, Tensor]:
    """λ_t before bounding, and a mask of degenerate steps (see :func:`lambda_from_dots`).

    Returns:
        ``(lam_raw, degenerate)``, both ``[runs]``; ``lam_raw`` is 0 where degenerate.
    """
    dots = flat_dots(LAMBDA_DOTS[spec.form], grad, grad_prev, trace_prev)
    return lambda_from_dots(spec, delta, delta_prev, **dots)


def lambda_from_dots(
    spec: LambdaSpec, delta: Tensor, delta_prev: Tensor, **dots: Tensor
) -> tuple[Tensor, Tensor]:
    """λ_t of eq. 54 from the dot products its form needs, and a mask of degenerate steps.

    Args:
        delta, delta_prev: δ_t, δ_{t-1} ``[runs]``.
        dots: the form's :data:`LAMBDA_DOTS`, each ``[runs]``, whatever the shape of θ.

    A step is degenerate when the denominator is zero, subnormal or non-finite, or the quotient
    is not finite (δ_{t-1} = 0, Dᵀe_{t-1} = 0, ...). Its λ is 0, so the trace restarts from
    g_t instead of turning θ into NaN.
    """
    if spec.form == "fixed":
        return torch.full_like(delta, spec.lam), torch.zeros_like(delta, dtype=torch.bool)
    num, den = LAMBDA_RATIOS[spec.form](delta, delta_prev, spec.gamma, dots)
    info = torch.finfo(den.dtype)
    size = den.abs()  # NaN fails both comparisons
    ok = (size >= info.tiny) & (size <= info.max)
    lam = num / torch.where(ok, den, 1.0)
    ok &= lam.abs() <= info.max  # isfinite(λ) in two ops, not four (NaN fails the comparison)
    return torch.where(ok, lam, 0.0), ~ok


def bound_lambda(spec: LambdaSpec, lam_raw: Tensor) -> Tensor:
    """Force λ into [0, 1] (eq. 38/61), or into [0, 1−ξ] for λ>1 (eq. 62), or not at all."""
    if spec.bounds == "none":
        return lam_raw
    if spec.bounds == "clip":
        return lam_raw.clamp(0.0, 1.0)
    return torch.where(lam_raw > 1.0, 1.0 - spec.xi, lam_raw).clamp_min(0.0)


class RowStep(NamedTuple):
    """What a trace rule reads on a per-action linear Q's rows: g_t is u_t in row a_t."""

    trace: Tensor  # e_{t-1} [runs, A, m], replaced by e_t in place
    u: Tensor  # u_t [runs, m]
    rows: Tensor  # arange(runs)
    action: Tensor  # a_t [runs]
    gl: Tensor  # γλ_t [runs]
    first: Tensor  # an episode's first step [runs] (bool)
    alpha: Tensor | float | None  # the step size of this update (dutch)


def _decay_(trace: Tensor, gl: Tensor, first: Tensor) -> None:
    """trace ← γλ_t · trace in place, and 0 in the runs whose episode starts (a fill, so that a
    non-finite old trace cannot leak); the fill touches those runs' rows only, not the whole
    trace (a big batch has some run starting an episode nearly every step)."""
    trace.mul_(gl.view(-1, 1, 1))
    if first.any():
        trace.index_fill_(0, first.nonzero().squeeze(1), 0.0)


class Accumulating:
    """e_t = γλ_t e_{t-1} + g_t (eq. 37): the paper's, and the only kind Theorem 1 covers."""

    needs_alpha = False  # the trace needs the step size α
    true_online = False  # θ moves by (δ + Q − Q_old) e − (Q − Q_old) g, not δ e

    def flat(self, trace_prev: Tensor, grad: Tensor, gl: Tensor, alpha) -> Tensor:
        return gl * trace_prev + grad

    def rows_(self, r: RowStep) -> None:
        _decay_(r.trace, r.gl, r.first)
        r.trace.index_put_((r.rows, r.action), r.u, accumulate=True)

    def ones_(self, r: RowStep, at: RowOnes) -> Tensor:
        _decay_(r.trace, r.gl, r.first)
        before = at.row_values(r.trace)
        at.row_add_(r.trace, at.dot_values(r.u))
        return before


class Replacing:
    """e_t,i = g_t,i where |g_t,i| ≥ |γλ_t e_{t-1},i|, else γλ_t e_{t-1},i: for 0/1 features
    Sutton & Barto's replacing trace."""

    needs_alpha = False
    true_online = False

    def flat(self, trace_prev: Tensor, grad: Tensor, gl: Tensor, alpha) -> Tensor:
        decayed = gl * trace_prev
        return torch.where(grad.abs() >= decayed.abs(), grad, decayed)

    def rows_(self, r: RowStep) -> None:
        decayed = r.gl.unsqueeze(-1) * r.trace[r.rows, r.action]
        _decay_(r.trace, r.gl, r.first)
        new = torch.where(r.u.abs() >= decayed.abs(), r.u, decayed)
        r.trace[r.rows, r.action] = torch.where(r.first.unsqueeze(-1), r.u, new)

    def ones_(self, r: RowStep, at: RowOnes) -> Tensor:
        decayed = r.gl.unsqueeze(-1) * at.row_values(r.trace)  # u is 0 off its ones
        _decay_(r.trace, r.gl, r.first)
        before, ones = at.row_values(r.trace), at.dot_values(r.u)
        new = torch.where(ones.abs() >= decayed.abs(), ones, decayed)
        at.row_set_(r.trace, torch.where(r.first.unsqueeze(-1), ones, new))
        return before


class Dutch:
    """e_t = γλ_t e_{t-1} + (1 − α γλ_t e_{t-1}ᵀg_t) g_t: true online TD(λ)'s trace (van Seijen
    et al., 2016), without their α factor, so every kind has the same scale for the λ forms."""

    needs_alpha = True
    true_online = True

    def flat(self, trace_prev: Tensor, grad: Tensor, gl: Tensor, alpha) -> Tensor:
        a = torch.as_tensor(alpha, dtype=grad.dtype, device=grad.device)
        a = a.reshape(-1, 1) if a.ndim else a
        return gl * trace_prev + (1.0 - a * gl * _dot(trace_prev, grad).unsqueeze(-1)) * grad

    def rows_(self, r: RowStep) -> None:
        coef = self._coef(r, torch.linalg.vecdot(r.trace[r.rows, r.action], r.u))
        _decay_(r.trace, r.gl, r.first)
        r.trace.index_put_((r.rows, r.action), coef.unsqueeze(-1) * r.u, accumulate=True)

    def ones_(self, r: RowStep, at: RowOnes) -> Tensor:
        coef = self._coef(r, at.row_dot(r.trace, r.u))
        _decay_(r.trace, r.gl, r.first)
        before = at.row_values(r.trace)
        at.row_add_(r.trace, coef.unsqueeze(-1) * at.dot_values(r.u))
        return before

    @staticmethod
    def _coef(r: RowStep, e_u: Tensor) -> Tensor:
        a = torch.as_tensor(r.alpha, dtype=r.u.dtype, device=r.u.device)
        return torch.where(r.first, 1.0, 1.0 - a * r.gl * e_u)


#: The trace kinds, each a rule on flat vectors (``flat``: e_t before the episode-start reset)
#: and in place on a linear Q's rows, for a dense u (``rows_``) and a 0/1 u through its ones
#: (``ones_``, which returns row a_t's k entries after the decay, for ‖e(a)‖₁).
TRACE_RULES: dict[str, Accumulating | Replacing | Dutch] = {
    "accumulating": Accumulating(),
    "replacing": Replacing(),
    "dutch": Dutch(),
}


def trace_rule(kind: str, alpha: Tensor | float | None = 0.0):
    """The rule of trace kind ``kind``: a ValueError lists the kinds, or names a missing α
    (``alpha=None`` for a kind whose trace needs the step size)."""
    rule = TRACE_RULES.get(check_trace_kind(kind))
    if rule.needs_alpha and alpha is None:
        raise ValueError(f"the {kind} trace needs the step size alpha of the update")
    return rule


def trace_update(
    trace_prev: Tensor,
    grad: Tensor,
    gamma_lambda: Tensor,
    first: Tensor,
    kind: TraceKind = "accumulating",
    alpha: Tensor | float | None = None,
) -> Tensor:
    """e_t from e_{t-1}, g_t and γλ_t by the rule of ``kind`` (:data:`TRACE_RULES`); e_t = g_t
    on an episode's first step.

    Args:
        trace_prev, grad: e_{t-1}, g_t ``[runs, P]``; gamma_lambda: γλ_t ``[runs]``.
        first: ``[runs]`` bool; alpha: ``[runs]`` or a float, the step size (dutch only; the
            trace is exact for an α constant within an episode, as in the trainer).

    ``torch.where`` (not a product with 0) makes the reset immune to a non-finite old trace.
    """
    rule = trace_rule(kind, alpha)
    new = rule.flat(trace_prev, grad, gamma_lambda.unsqueeze(-1), alpha)
    return torch.where(first.unsqueeze(-1), grad, new)


def step_coefficients(
    kind: TraceKind, delta: Tensor, q: Tensor | None = None, q_old: Tensor | None = None
) -> tuple[Tensor, Tensor]:
    """``(c_e, c_g)``, per run, such that the parameter step is Δθ = α (c_e e_t + c_g g_t).

    Accumulating and replacing traces: (δ_t, 0), the paper's θ ← θ + α δ_t e_t. Dutch traces
    (true online TD(λ)): (δ_t + Q_t − Q_old, −(Q_t − Q_old)), where Q_t is Q(s_t, a_t) under
    θ_t and Q_old the same state-action's value under θ_{t-1}, i.e. the previous step's
    bootstrap value (set Q_old = Q_t on an episode's first step, where e_t = g_t).
    """
    if not trace_rule(kind).true_online:
        return delta, torch.zeros_like(delta)
    if q is None or q_old is None:
        raise ValueError(f"the true-online step of {kind} traces needs Q_t and Q_old")
    diff = q - q_old
    return delta + diff, -diff


def td_update_(params: Tensor, alpha: Tensor | float, delta: Tensor, trace: Tensor) -> Tensor:
    """The in-place step θ ← θ + α δ_t e_t on flattened per-run parameters ``[runs, P]``."""
    alpha = torch.as_tensor(alpha, dtype=params.dtype, device=params.device)
    scale = (alpha * delta).reshape(-1, 1) if alpha.ndim else alpha * delta.unsqueeze(-1)
    return params.add_(scale * trace)


def true_online_update_(
    params: Tensor,
    alpha: Tensor | float,
    delta: Tensor,
    q: Tensor,
    q_old: Tensor,
    trace: Tensor,
    grad: Tensor,
) -> Tensor:
    """In place, θ ← θ + α(δ_t + Q_t − Q_old) e_t − α(Q_t − Q_old) g_t (true online TD(λ)).

    With the dutch trace of :func:`trace_update` this equals the online λ-return algorithm
    for a linear value function (van Seijen et al., 2016); ``params`` is ``[runs, P]``.
    """
    c_e, c_g = step_coefficients("dutch", delta, q, q_old)
    alpha = torch.as_tensor(alpha, dtype=params.dtype, device=params.device)
    a = alpha.reshape(-1, 1) if alpha.ndim else alpha
    return params.add_(a * (c_e.unsqueeze(-1) * trace + c_g.unsqueeze(-1) * grad))


def td_error(reward: Tensor, terminated: Tensor, q_next: Tensor, q: Tensor, gamma: float) -> Tensor:
    """δ_t = r_{t+1} + γ Q(s_{t+1}, a_{t+1}) − Q(s_t, a_t), with no bootstrap where the episode
    terminated (a truncation bootstraps).

    Args:
        reward: r_{t+1} ``[runs]``; terminated: bool ``[runs]``.
        q_next: Q(s_{t+1}, a_{t+1}) ``[runs]``; q: Q(s_t, a_t) ``[runs]``; gamma: γ.
    """
    bootstrap = torch.where(terminated, 0.0, q_next)
    return reward + (bootstrap if gamma == 1.0 else gamma * bootstrap) - q


def advantage_td_error(delta: Tensor, q: Tensor, q_max: Tensor, kappa: float) -> Tensor:
    """Advantage learning's δ_t − κ (max_b Q(s_t, b) − Q(s_t, a_t)) (Baird 1999; Bellemare et
    al. 2016's operator): a non-greedy action's value is pulled down by κ times its gap to the
    greedy one, which widens the action gap; the greedy action's δ_t is unchanged.

    Args:
        delta: δ_t ``[runs]``; q: Q(s_t, a_t) ``[runs]``; q_max: max_b Q(s_t, b) ``[runs]``;
        kappa: κ in [0, 1) (0: plain TD).
    """
    return delta - kappa * (q_max - q)


def linear_theta_step_(
    theta: Tensor,
    trace: Tensor,
    scale: Tensor,
    g_scale: Tensor | None,
    u: Tensor,
    rows: Tensor,
    action: Tensor,
    ones: RowOnes | None = None,
    taken: bool = False,
    out: Tensor | None = None,
) -> None:
    """θ ← θ + scale·e_t + g_scale·g_t in place, for a per-action linear Q (g_t: u_t in row a_t).

    Args:
        theta, trace: ``[runs, A, m]``; scale: ``[runs]`` (w·c_e of :func:`step_coefficients`);
            g_scale: ``[runs, 1]`` (w·c_g), or None where c_g = 0.
        u: u_t ``[runs, m]``; rows, action: ``arange(runs)``, a_t ``[runs]``.
        ones: u's ones where u is 0/1: then θ moves by one fused multiply-add (its own bits).
        taken: only row a_t moves (the ``paper`` reading, eq. 53/56).
        out: a reused work tensor (trace-shaped, or ``[runs, m]`` with ``taken``): a fresh one
            each step costs more in page faults than the arithmetic.
    """
    if taken:  # rows a_t of θ's [runs·A, m] view
        actions, m = theta.shape[1:]
        index = rows * actions + action
        row = torch.index_select(trace.view(-1, m), 0, index, out=out).mul_(scale.unsqueeze(-1))
        if g_scale is not None:
            row.add_(g_scale * u)
        theta.view(-1, m).index_add_(0, index, row)
    elif ones is not None:
        theta.addcmul_(trace, scale.view(-1, 1, 1))
        if g_scale is not None:
            ones.row_add_(theta, g_scale * ones.dot_values(u))
    else:
        theta.add_(linear_theta_update(trace, scale, g_scale, u, rows, action, out=out))


def linear_theta_update(
    trace: Tensor,
    scale: Tensor,
    g_scale: Tensor | None,
    u: Tensor,
    rows: Tensor,
    action: Tensor,
    ones: RowOnes | None = None,
    taken: bool = False,
    out: Tensor | None = None,
) -> Tensor:
    """The step :func:`linear_theta_step_` adds to θ, θ-shaped (arguments as there), for a
    caller that moves θ itself (an optimizer through :meth:`TDConjLoss.forward`)."""
    if taken:
        row = trace[rows, action] * scale.unsqueeze(-1)
        row = row if g_scale is None else row + g_scale * u
        return torch.zeros_like(trace).index_put_((rows, action), row)
    update = torch.mul(trace, scale.view(-1, 1, 1), out=out)
    if g_scale is not None and ones is not None:
        ones.row_add_(update, g_scale * ones.dot_values(u))
    elif g_scale is not None:
        update.index_put_((rows, action), g_scale * u, accumulate=True)
    return update


@dataclass
class ConjStep:
    """What one step of :func:`conj_trace_step` decided, per run."""

    trace: Tensor  # e_t  [runs, P]
    lam: Tensor  # λ_t used (after bounding; 0 on first steps)  [runs]
    lam_raw: Tensor  # λ_t before bounding  [runs]
    out_of_bounds: Tensor  # raw λ outside [0, 1] (bool)  [runs]
    degenerate: Tensor  # zero/tiny/non-finite denominator (bool)  [runs]
    td_error: Tensor | None = None  # δ_t, where the step computed it  [runs]
    update: Tensor | None = None  # the θ-shaped parameter step, where asked for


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
    """One backward-view step of TD(λ_t): choose λ_t, then decay and extend the trace.

    Args:
        spec: the λ form and bounds.
        delta: δ_t ``[runs]``.
        grad: g_t ``[runs, P]``.
        delta_prev, grad_prev, trace_prev: δ_{t-1}, g_{t-1}, e_{t-1} (ignored where ``first``).
        first: ``[runs]`` bool, True on an episode's first step.
        kind: the trace kind (:data:`TRACE_KINDS`); ``dutch`` also needs ``alpha``.
        alpha: the step size of this update, ``[runs]`` or a float (dutch traces only).
        project: None (SPEC §1: λ from the vectors themselves), or a map ``[runs, P] ->
            [runs, k]`` applied to g_t, g_{t-1} and e_{t-1} before λ is computed (e.g.
            :meth:`~torch_homing.qnet.LinearQNetwork.state_part`: λ from the state features).
    """
    views = (grad, grad_prev, trace_prev)
    if project is not None:
        views = tuple(project(v) for v in views)
    step = _bounded(spec, *raw_lambda(spec, delta, delta_prev, *views), first)
    step.trace = trace_update(trace_prev, grad, spec.gamma * step.lam, first, kind, alpha)
    return step


def _bounded(spec: LambdaSpec, lam_raw: Tensor, degenerate: Tensor, first: Tensor) -> ConjStep:
    """The ConjStep of a raw λ (no trace yet): λ_t bounded, and nothing counted on first steps."""
    lam_raw = torch.where(first, 0.0, lam_raw)  # so nothing is out of bounds on first steps
    if spec.form == "fixed":  # a constant λ in [0, 1]: its own bound, never degenerate
        return ConjStep(lam_raw, lam_raw, lam_raw, degenerate, degenerate)
    lam = bound_lambda(spec, lam_raw)  # bound(0) = 0 on first steps
    out = lam_raw != (lam if spec.bounds == "clip" else lam_raw.clamp(0.0, 1.0))
    return ConjStep(lam, lam, lam_raw, out, degenerate & ~first)  # trace: set by the caller


class DenseRows:
    """The dot products of eq. 54 (:data:`LAMBDA_DOTS`) on a per-action linear Q's rows, where
    g_t is u_t in row a_t and zero elsewhere (eq. 55), so g is never built. With ``state``
    (SPEC §1's ``paper`` reading) they are those of u_t, u_{t-1} and the state trace Σ_a e(a)."""

    def __init__(self, trace, rows, u, action, u_prev, action_prev, state: bool) -> None:
        self.trace, self.rows, self.state = trace, rows, state
        self.u, self.action, self.u_prev, self.action_prev = u, action, u_prev, action_prev
        self._state_trace: Tensor | None = None

    def gg(self) -> Tensor:
        return torch.linalg.vecdot(self.u, self.u)

    def pp(self) -> Tensor:
        return torch.linalg.vecdot(self.u_prev, self.u_prev)

    def gp(self) -> Tensor:
        return self._same_row(torch.linalg.vecdot(self.u, self.u_prev))

    def ge(self) -> Tensor:
        return torch.linalg.vecdot(self.u, self._trace_of(self.action))

    def pe(self) -> Tensor:
        return torch.linalg.vecdot(self.u_prev, self._trace_of(self.action_prev))

    def _same_row(self, gp: Tensor) -> Tensor:
        """g_t and g_{t-1} share a row only where a_t = a_{t-1} (the state reading: always)."""
        return gp if self.state else torch.where(self.action == self.action_prev, gp, 0.0)

    def _trace_of(self, action: Tensor) -> Tensor:
        if not self.state:
            return self.trace[self.rows, action]
        if self._state_trace is None:
            self._state_trace = self.trace.sum(1)
        return self._state_trace


class BinaryRows(DenseRows):
    """:class:`DenseRows` for a 0/1 u (tile coding): every product reads u's k ones, not m
    entries (:mod:`torch_homing.binary_inputs`), so the sums run in another order."""

    def __init__(
        self,
        trace,
        rows,
        u,
        action,
        u_prev,
        action_prev,
        state: bool,
        ones: Tensor,
        ones_prev: Tensor,
    ) -> None:
        super().__init__(trace, rows, u, action, u_prev, action_prev, state)
        self.at, self.at_prev = (
            RowOnes(rows, action, ones),
            RowOnes(rows, action_prev, ones_prev),
        )

    def gg(self) -> Tensor:
        return self.at.dot(self.u)

    def pp(self) -> Tensor:
        return self.at_prev.dot(self.u_prev)

    def gp(self) -> Tensor:
        return self._same_row(self.at.dot(self.u_prev))

    def ge(self) -> Tensor:
        return self.at.state_dot(self.trace) if self.state else self.at.row_dot(self.trace)

    def pe(self) -> Tensor:
        return (
            self.at_prev.state_dot(self.trace) if self.state else self.at_prev.row_dot(self.trace)
        )


class Previous(NamedTuple):
    """Step t − 1 as the row kernel reads it."""

    delta: Tensor  # δ_{t-1} [runs]
    u: Tensor  # u_{t-1} [runs, m]
    action: Tensor  # a_{t-1} [runs]
    ones: Tensor | None = None  # binary inputs: the indices of the ones of u_{t-1} [runs, k]


def linear_conj_step_(
    spec: LambdaSpec,
    delta: Tensor,
    u: Tensor,
    action: Tensor,
    prev: Previous,
    trace: Tensor,
    first: Tensor,
    kind: TraceKind = "accumulating",
    alpha: Tensor | float | None = None,
    lambda_from: LambdaFrom = "gradient",
    rows: Tensor | None = None,
    ones: Tensor | None = None,
    row_l1: Tensor | None = None,
) -> ConjStep:
    """:func:`conj_trace_step` for a per-action linear Q (θ ``[runs, A, m]``), ``trace`` in
    place: λ_t from the rows' products (:class:`DenseRows`, :class:`BinaryRows`), e_t by the
    kind's rule (:data:`TRACE_RULES`); the numbers of the flat path, to rounding.

    Args:
        u: u_t ``[runs, m]``; action: a_t ``[runs]``; prev: δ, u, a (and u's ones) of t − 1.
        trace: e_{t-1} ``[runs, A, m]``, replaced by e_t.
        delta, first, kind, alpha: as :func:`conj_trace_step`.
        lambda_from: ``gradient`` (g over the whole θ) or ``state`` (u and Σ_a e(a): SPEC §1).
        rows: ``arange(runs)`` on the trace's device (made here if not given).
        ones: for a 0/1 input, the indices ``[runs, k]`` of the ones of u_t
            (:mod:`torch_homing.binary_inputs`); then ``prev.ones`` is needed too.
        row_l1: with ``ones``, ‖e_{t-1}(a)‖₁ ``[runs, A]``, replaced by ‖e_t(a)‖₁ from the k
            entries that change (:func:`_track_row_l1_`), not a pass over the trace.
    """
    rows = torch.arange(trace.shape[0], device=trace.device) if rows is None else rows
    rule = trace_rule(kind, alpha)
    args = (trace, rows, u, action, prev.u, prev.action, lambda_from == "state")
    products = DenseRows(*args) if ones is None else BinaryRows(*args, ones, prev.ones)
    dots = {name: getattr(products, name)() for name in LAMBDA_DOTS[spec.form]}
    step = _bounded(spec, *lambda_from_dots(spec, delta, prev.delta, **dots), first)
    r = RowStep(trace, u, rows, action, spec.gamma * step.lam, first, alpha)
    if ones is None:
        rule.rows_(r)
    else:
        before = rule.ones_(r, products.at)
        if row_l1 is not None:
            _track_row_l1_(row_l1, r.gl, first, action, before, products.at.row_values(trace))
    step.trace = trace
    return step


def _track_row_l1_(
    row_l1: Tensor, gl: Tensor, first: Tensor, action: Tensor, before: Tensor, after: Tensor
) -> None:
    """‖e(a)‖₁ ``[runs, A]`` after a step: every row scaled by |γλ_t| (0 where an episode
    starts), then row a_t's change at its k entries, ``before`` (decayed) → ``after``, summed
    in ``row_l1``'s dtype (float64 keeps a float32 trace's norm from drifting over a long
    episode)."""
    row_l1.mul_(gl.abs().unsqueeze(-1)).masked_fill_(first.unsqueeze(-1), 0.0)
    change = after.abs().sum(-1, dtype=row_l1.dtype) - before.abs().sum(-1, dtype=row_l1.dtype)
    row_l1.scatter_add_(1, action.unsqueeze(-1), change.unsqueeze(-1)).clamp_min_(0.0)
