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
from typing import Any, Literal, get_args

import torch
from torch import Tensor

from torch_homing.binary_inputs import RowInputs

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
    """``kind`` if it names a trace kind, else a ValueError listing the choices."""
    return check_choice("trace", kind, TraceKind, "trace kind")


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
        check_choice("form", self.form, LambdaForm, "λ form")
        check_choice("bounds", self.bounds, BoundRule, "λ bound rule")
        if not 0.0 <= self.gamma <= 1.0:
            raise ValueError(f"gamma must lie in [0, 1], got {self.gamma}")
        if self.form == "fixed" and not 0.0 <= self.lam <= 1.0:
            raise ValueError(f"the fixed λ must lie in [0, 1], got {self.lam}")
        if not 0.0 <= self.xi < 1.0:
            raise ValueError(f"xi must lie in [0, 1), got {self.xi}")


def _dot(a: Tensor, b: Tensor) -> Tensor:
    return (a * b).sum(-1)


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
    if spec.form == "fixed":
        return lambda_from_dots(spec, delta, delta_prev)
    gg, pp = _dot(grad, grad), _dot(grad_prev, grad_prev)
    if spec.form == "fr":
        return lambda_from_dots(spec, delta, delta_prev, gg=gg, pp=pp)
    gp = _dot(grad, grad_prev)
    if spec.form == "pr":
        return lambda_from_dots(spec, delta, delta_prev, gg=gg, pp=pp, gp=gp)
    ge, pe = _dot(grad, trace_prev), _dot(grad_prev, trace_prev)
    return lambda_from_dots(spec, delta, delta_prev, gg=gg, gp=gp, ge=ge, pe=pe)


def lambda_from_dots(
    spec: LambdaSpec,
    delta: Tensor,
    delta_prev: Tensor,
    *,
    gg: Tensor | None = None,
    pp: Tensor | None = None,
    gp: Tensor | None = None,
    ge: Tensor | None = None,
    pe: Tensor | None = None,
) -> tuple[Tensor, Tensor]:
    """λ_t of eq. 54 from the dot products it needs, and a mask of degenerate steps.

    With g = g_t, p = g_{t-1}, e = e_{t-1}: ``gg`` = gᵀg, ``pp`` = pᵀp, ``gp`` = gᵀp,
    ``ge`` = gᵀe, ``pe`` = pᵀe (each ``[runs]``; a form reads only the ones it needs). Since
    D = δ_t g − δ_{t-1} p, Dᵀg = δ_t gg − δ_{t-1} gp and Dᵀe = δ_t ge − δ_{t-1} pe, so every
    form is a ratio of these scalars, whatever the shape of θ.

    A step is degenerate when the denominator is zero, subnormal or non-finite, or the quotient
    is not finite (δ_{t-1} = 0, Dᵀe_{t-1} = 0, ...). Its λ is 0, so the trace restarts from
    g_t instead of turning θ into NaN.
    """
    if spec.form == "fixed":
        return torch.full_like(delta, spec.lam), torch.zeros_like(delta, dtype=torch.bool)
    gamma = spec.gamma
    if spec.form == "fr":
        num, den = delta * gg, gamma * delta_prev * pp
    else:
        num = delta * gg - delta_prev * gp  # Dᵀg_t
        if spec.form == "pr":
            den = gamma * delta_prev * pp
        else:  # hs and hs_true_gradient
            den = gamma * (delta * ge - delta_prev * pe)  # γ Dᵀe_{t-1}
            if spec.form == "hs_true_gradient":
                num = -num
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


def trace_update(
    trace_prev: Tensor,
    grad: Tensor,
    gamma_lambda: Tensor,
    first: Tensor,
    kind: TraceKind = "accumulating",
    alpha: Tensor | float | None = None,
) -> Tensor:
    """e_t from e_{t-1}, g_t and γλ_t, for one trace kind; e_t = g_t on an episode's first step.

    ``accumulating`` (eq. 37, the default): γλe + g. ``replacing``: each component is replaced by
    g_i where |g_i| ≥ |γλe_i|, else decays, which for binary features is Sutton & Barto's
    replacing trace. ``dutch``: γλe + (1 − α γλ eᵀg) g, the trace of true online TD(λ) (van
    Seijen et al., 2016); it needs ``alpha`` (``[runs]`` or a float: the step size of this
    update) and is kept without the α factor of their eq. so every kind has the same scale for
    the λ forms (exact for an α constant within an episode, as in the trainer).

    ``torch.where`` (not a product with 0) makes the reset immune to a non-finite old trace.
    """
    check_trace_kind(kind)
    gl = gamma_lambda.unsqueeze(-1)
    decayed = gl * trace_prev
    if kind == "accumulating":
        new = decayed + grad
    elif kind == "replacing":
        new = torch.where(grad.abs() >= decayed.abs(), grad, decayed)
    else:
        if alpha is None:
            raise ValueError("the dutch trace needs the step size alpha of the update")
        a = torch.as_tensor(alpha, dtype=grad.dtype, device=grad.device)
        a = a.reshape(-1, 1) if a.ndim else a
        new = decayed + (1.0 - a * gl * _dot(trace_prev, grad).unsqueeze(-1)) * grad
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
    check_trace_kind(kind)
    if kind != "dutch":
        return delta, torch.zeros_like(delta)
    if q is None or q_old is None:
        raise ValueError("the true-online step of dutch traces needs Q_t and Q_old")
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


def _decay_(trace: Tensor, decay: Tensor, first: Tensor) -> None:
    """trace ← γλ_t · trace in place, and 0 in the runs whose episode starts (a fill, so that a
    non-finite old trace cannot leak); the fill touches those runs' rows only, not the whole
    trace (a big batch has some run starting an episode nearly every step)."""
    trace.mul_(decay)
    if first.any():
        trace.index_fill_(0, first.nonzero().squeeze(1), 0.0)


def linear_conj_step_(
    spec: LambdaSpec,
    delta: Tensor,
    u: Tensor,
    action: Tensor,
    delta_prev: Tensor,
    u_prev: Tensor,
    action_prev: Tensor,
    trace: Tensor,
    first: Tensor,
    kind: TraceKind = "accumulating",
    alpha: Tensor | float | None = None,
    lambda_from: LambdaFrom = "gradient",
    rows: Tensor | None = None,
    active: Tensor | None = None,
    active_prev: Tensor | None = None,
    row_l1: Tensor | None = None,
) -> ConjStep:
    """:func:`conj_trace_step` for a per-action linear Q, updating ``trace`` in place.

    θ is ``[runs, A, m]`` (a row per action) and g_t is u_t in row a_t, zero elsewhere
    (eq. 55), so g is never built: its dot products are those of rows, and the trace decays as
    a whole and grows in one row. The numbers are those of :func:`conj_trace_step` on the
    flattened vectors (to rounding). ``lambda_from="state"`` computes λ from u_t, u_{t-1} and
    the state trace Σ_a e_{t-1}(a) (SPEC §1, the ``paper`` reading).

    Args:
        u, u_prev: u_t, u_{t-1} ``[runs, m]``; action, action_prev: a_t, a_{t-1} ``[runs]``.
        trace: e_{t-1} ``[runs, A, m]``, replaced by e_t.
        delta, delta_prev, first, kind, alpha: as :func:`conj_trace_step`.
        rows: ``arange(runs)`` on the trace's device (made here if not given).
        active, active_prev: for a 0/1 input (tile coding), the indices ``[runs, k]`` of the
            ones of u_t and u_{t-1} (:mod:`torch_homing.binary_inputs`): every product with u
            then reads k entries, not m. The sums run in another order, so the last bits
            differ from the dense path's.
        row_l1: with ``active``, ‖e_{t-1}(a)‖₁ per run and row ``[runs, A]``, replaced by
            ‖e_t(a)‖₁: the decay scales every row's norm by |γλ_t| and only the k entries of
            row a_t change otherwise, so the norm costs k entries, not a pass over the trace
            (equal to the norm of the trace to rounding).
    """
    if rows is None:
        rows = torch.arange(trace.shape[0], device=trace.device)
    sparse = active is not None
    if sparse:
        at, at_prev = RowInputs(rows, action, active), RowInputs(rows, action_prev, active_prev)
        trace_row = None
    else:
        trace_row = trace[rows, action]  # e_{t-1}(a_t)
    dots: dict[str, Tensor] = {}
    if spec.form != "fixed":
        dots["gg"] = at.dot(u) if sparse else torch.linalg.vecdot(u, u)
        if spec.form in ("fr", "pr"):
            dots["pp"] = at_prev.dot(u_prev) if sparse else torch.linalg.vecdot(u_prev, u_prev)
        if spec.form != "fr":
            gp = at.dot(u_prev) if sparse else torch.linalg.vecdot(u, u_prev)
            same_row = lambda_from == "state"  # else g_t, g_{t-1} share a row only if a_t = a_{t-1}
            dots["gp"] = gp if same_row else torch.where(action == action_prev, gp, 0.0)
        if spec.form in ("hs", "hs_true_gradient"):
            if lambda_from == "state" and sparse:
                dots["ge"], dots["pe"] = at.state_dot(trace), at_prev.state_dot(trace)
            elif lambda_from == "state":
                state_trace = trace.sum(1)
                dots["ge"] = torch.linalg.vecdot(u, state_trace)
                dots["pe"] = torch.linalg.vecdot(u_prev, state_trace)
            elif sparse:
                dots["ge"], dots["pe"] = at.row_dot(trace), at_prev.row_dot(trace)
            else:
                dots["ge"] = torch.linalg.vecdot(u, trace_row)
                dots["pe"] = torch.linalg.vecdot(u_prev, trace[rows, action_prev])
    step = _bounded(spec, *lambda_from_dots(spec, delta, delta_prev, **dots), first)
    gl = spec.gamma * step.lam
    decay = gl.view(-1, 1, 1)
    before = None  # row a_t's k entries after the decay (row_l1)
    if kind == "accumulating":
        _decay_(trace, decay, first)
        if sparse:
            before = at.row_values(trace) if row_l1 is not None else None
            at.row_add_(trace, at.dot_values(u))
        else:
            trace.index_put_((rows, action), u, accumulate=True)
    elif kind == "replacing":
        if sparse:  # u is 0 off its ones: only they can replace a decayed entry
            decayed = gl.unsqueeze(-1) * at.row_values(trace)
            _decay_(trace, decay, first)
            before = at.row_values(trace) if row_l1 is not None else None
            ones = at.dot_values(u)
            new = torch.where(ones.abs() >= decayed.abs(), ones, decayed)
            at.row_set_(trace, torch.where(first.unsqueeze(-1), ones, new))
        else:
            decayed_row = gl.unsqueeze(-1) * trace_row
            _decay_(trace, decay, first)
            new_row = torch.where(u.abs() >= decayed_row.abs(), u, decayed_row)
            trace[rows, action] = torch.where(first.unsqueeze(-1), u, new_row)
    elif kind == "dutch":
        if alpha is None:
            raise ValueError("the dutch trace needs the step size alpha of the update")
        a = torch.as_tensor(alpha, dtype=u.dtype, device=u.device)
        e_u = at.row_dot(trace, u) if sparse else torch.linalg.vecdot(trace_row, u)
        coef = torch.where(first, 1.0, 1.0 - a * gl * e_u)
        _decay_(trace, decay, first)
        if sparse:
            before = at.row_values(trace) if row_l1 is not None else None
            at.row_add_(trace, coef.unsqueeze(-1) * at.dot_values(u))
        else:
            trace.index_put_((rows, action), coef.unsqueeze(-1) * u, accumulate=True)
    else:
        check_trace_kind(kind)
    if row_l1 is not None and sparse:
        _track_row_l1_(row_l1, gl, first, action, before, at.row_values(trace))
    step.trace = trace
    return step


def _track_row_l1_(row_l1: Tensor, gl: Tensor, first: Tensor, action: Tensor, before: Tensor,
                   after: Tensor) -> None:  # fmt: skip
    """‖e(a)‖₁ ``[runs, A]`` after a step: every row scaled by |γλ_t| (0 where an episode
    starts), then row a_t's change at its k entries, ``before`` (decayed) → ``after``, summed
    in ``row_l1``'s dtype (float64 keeps a float32 trace's norm from drifting over a long
    episode)."""
    row_l1.mul_(gl.abs().unsqueeze(-1)).masked_fill_(first.unsqueeze(-1), 0.0)
    change = after.abs().sum(-1, dtype=row_l1.dtype) - before.abs().sum(-1, dtype=row_l1.dtype)
    row_l1.scatter_add_(1, action.unsqueeze(-1), change.unsqueeze(-1)).clamp_min_(0.0)
