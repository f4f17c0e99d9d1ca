"""TD-conj(0) as a TorchRL ``LossModule``: Sarsa-conj(0) control and TD-conj(0) prediction."""

from __future__ import annotations

import math
import warnings
import weakref
from dataclasses import dataclass

import torch
from tensordict import NestedKey, TensorDict, TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torch import Tensor
from torch.optim.optimizer import register_optimizer_step_pre_hook
from torchrl.objectives import LossModule

from torch_homing import compat, conj
from torch_homing.autograd_step import autograd_step, autograd_step_
from torch_homing.batched import warn_if_copies
from torch_homing.checks import check_choice
from torch_homing.conj import (
    BoundRule,
    ConjStep,
    LambdaForm,
    LambdaFrom,
    LambdaSpec,
    Reading,
    Rule,
    StepBound,
    TraceKind,
    UpdateRows,
)
from torch_homing.divergence import DivergenceError, OnDivergence, register_frozen
from torch_homing.qnet import LinearQNetwork, RunBatchedValue
from torch_homing.support import Support, ones_of
from torch_homing.td_target import LossMode, mode_td
from torch_homing.transition import (
    MissingKeyError,
    RowTransition,
    Transition,
    nonfinite_runs,
    read_transition,
)

__all__ = [
    "DivergenceError",
    "MissingKeyError",
    "RowTransition",
    "TDConjLoss",
    "autograd_step_",
    "nonfinite_runs",
]


class TDConjLoss(LossModule):
    """TD(λ_t) with the conjugate λ of Theorem 1 (TD-conj(0)), or a fixed λ (TD(λ), Sarsa(λ)).

    Each call consumes **one transition per run** — Sarsa's (s, a, r, s', a') — and returns
    ``loss_td``, a surrogate whose gradient with respect to θ is −Δθ/α (Δθ: the step of
    :func:`torch_homing.conj.update_`). So::

        out = loss(td); out["loss_td"].backward(); torch.optim.SGD(q.parameters(), lr=α).step()

    performs the update (the paper's θ ← θ + α δ_t e_t with the default trace); :meth:`step`
    does it in place for a linear Q. The traces e, g_{t-1}, δ_{t-1} and Q_old are buffers
    (saved in ``state_dict``) and restart for a run whose transition ends its episode
    (``("next", "done")``), while the other runs carry on. A terminal transition
    (``("next", "terminated")``) does not bootstrap; a truncated one does.

    Args:
        value_network: a :class:`~torch_homing.qnet.RunBatchedValue` (or a ``TensorDictModule``
            wrapping one) with ``num_runs`` independent parameter sets.
        form: ``"hs"`` (default), ``"fr"``, ``"pr"``, ``"hs_true_gradient"`` or ``"fixed"``.
        lam: the constant λ of ``form="fixed"``.
        gamma: the discount γ (the paper: 1).
        bounds: ``"clip"`` (eq. 61, default), ``"xi"`` (eq. 62) or ``"none"`` (Theorem 1's raw λ).
        xi: the ξ of eq. 62.
        mode: ``"control"`` (Sarsa: Q(s, a)), ``"q_learning"`` (Watkins: the target's
            max_a Q(s', a), the trace cut after a non-greedy a_t; reads no a'; Stream Q(λ) is
            this with ``form="fixed"`` and ``step_bound="obgd"``) or ``"prediction"`` (TD: V(s),
            a one-output network).
        trace: ``"accumulating"`` (default, the paper's), ``"replacing"`` or ``"dutch"`` (true
            online; see :mod:`torch_homing.conj`). Dutch traces assume each call's (s, a) is the
            previous call's (s', a'), as in Sarsa, and need ``alpha``.
        alpha: the step size α (the optimizer's SGD ``lr``; each run's α is ``alpha`` ×
            ``step_weight``). Required by ``trace="dutch"`` and by :meth:`step`.
        reading: SPEC §1's reading of eq. 54: ``"gradient"`` (default: λ from g over the whole
            θ, every row moves; Theorem 1 holds exactly, any Q) or ``"paper"`` (section 4.6: λ
            from the state features and Σ_a e(a), only θ(a_t) moves, eq. 53/56; a linear Q
            only); each part alone: ``"state_lambda"``, ``"taken_row"``.
        lambda_from: 0.3's first part of ``reading`` (deprecated until 0.5).
        update_rows: 0.3's second part of ``reading`` (deprecated until 0.5).
        binary_inputs: u is 0/1 with as many ones in every run (tile coding, uncentred): every
            product reads only its ones (a linear Q only; faster at thousands of features,
            and the sums run in another order, so the last bits differ).
        action_gap: advantage learning's κ in [0, 1) (:func:`~torch_homing.conj.advantage_td_error`;
            0: plain TD, the same bits).
        step_bound: ``"none"`` (default: α as given, the same bits) or ``"obgd"`` (the streaming
            paper's bound, :func:`~torch_homing.conj.obgd_alpha`: α shrinks where
            α κ max(|δ|, 1) ‖e‖₁ > 1); with every form, not with ``trace="dutch"``.
        kappa: ObGD's κ (the paper's 2 for Q-learning).
        on_divergence: ``"freeze"`` (default: a run whose δ_t is not finite stops moving, is
            named in a ``RuntimeWarning`` and listed in the buffers ``frozen`` ``[runs]`` and
            ``frozen_at`` (its update count then, −1 while it learns); the others go on) or
            ``"raise"`` (a :class:`DivergenceError` naming the runs).
        check_copies: on the first call, warn where every run starts from the same continuous
            observation (runs that are copies, see :mod:`torch_homing.batched`); False for an
            env whose start is deterministic on purpose.

    Keys read (:meth:`set_keys`): ``features``, ``action``, and under ``"next"`` ``features``,
    ``reward``, ``done``, ``terminated`` and ``action`` (a'), and the optional ``step_weight``,
    a factor of each run's α (0 freezes a run); one value (or row) per run, an unbatched step
    being one run; actions as indices or one-hot rows. :mod:`torch_homing.transition` checks
    them, naming the key and the fix; no refusal moves θ or a trace. Entries written:
    ``loss_td`` (scalar) and, per run, ``td_error`` (δ_t), ``lambda`` (λ_t used),
    ``lambda_raw`` and ``lambda_clipped`` (raw λ left [0, 1], or a degenerate denominator
    forced it to 0).

    Example:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from torch_homing import LinearQNetwork, TDConjLoss
        >>> q = LinearQNetwork(in_features=5, num_actions=3, num_runs=2)
        >>> loss = TDConjLoss(q, form="hs")
        >>> opt = torch.optim.SGD(q.parameters(), lr=0.1)
        >>> td = TensorDict({
        ...     "features": torch.rand(2, 5), "action": torch.tensor([0, 2]),
        ...     "next": {"features": torch.rand(2, 5), "action": torch.tensor([1, 1]),
        ...              "reward": -torch.ones(2, 1),
        ...              "done": torch.zeros(2, 1, dtype=torch.bool),
        ...              "terminated": torch.zeros(2, 1, dtype=torch.bool)},
        ... }, batch_size=[2])
        >>> out = loss(td)
        >>> out["loss_td"].backward(); opt.step(); opt.zero_grad()
        >>> out["td_error"]
        tensor([-1., -1.])
        >>> bool((q.weight[0, 0] < 0).all())
        True
    """

    @dataclass
    class _AcceptedKeys:
        """Configurable tensordict keys (the ``next`` ones are read under ``"next"``)."""

        features: NestedKey = "features"
        action: NestedKey = "action"
        reward: NestedKey = "reward"
        done: NestedKey = "done"
        terminated: NestedKey = "terminated"
        step_weight: NestedKey = "step_weight"

    default_keys = _AcceptedKeys
    tensor_keys: _AcceptedKeys
    out_keys = ["loss_td", "td_error", "lambda", "lambda_raw", "lambda_clipped"]

    def __init__(
        self,
        value_network: RunBatchedValue | TensorDictModuleBase,
        *,
        form: LambdaForm = "hs",
        lam: float = 0.0,
        gamma: float = 1.0,
        bounds: BoundRule = "clip",
        xi: float = 0.01,
        mode: LossMode = "control",
        trace: TraceKind = "accumulating",
        alpha: float | None = None,
        reading: Reading = "gradient",
        lambda_from: LambdaFrom | None = None,
        update_rows: UpdateRows | None = None,
        binary_inputs: bool = False,
        action_gap: float = 0.0,
        step_bound: StepBound = "none",
        kappa: float = 2.0,
        on_divergence: OnDivergence = "freeze",
        check_copies: bool = True,
    ) -> None:
        super().__init__()
        net = getattr(value_network, "module", value_network)
        reading = compat.reading(reading, lambda_from, update_rows)
        spec = LambdaSpec(form, lam, gamma, bounds, xi)
        self.rule = Rule(spec, trace, reading, step_bound, kappa)
        _check_arguments(net, mode, self.rule, alpha, action_gap, binary_inputs)
        check_choice("on_divergence", on_divergence, OnDivergence)
        self.value_network, self.mode, self.alpha = net, mode, alpha
        self.on_divergence = on_divergence
        self.binary_inputs, self.action_gap = bool(binary_inputs), float(action_gap)
        self.linear = isinstance(net, LinearQNetwork)
        self._starts_checked = not check_copies  # the first call looks for runs that are copies
        _register_state(self, net)
        if conj.trace_rule(trace).true_online:  # its trace depends on α: check the optimizer
            _watch_optimizers(self)

    @property
    def spec(self) -> LambdaSpec:
        return self.rule.spec

    @property
    def in_keys(self) -> list[NestedKey]:
        k = self.tensor_keys
        keys = [k.features, ("next", k.features), ("next", k.reward)]
        keys += [("next", k.done), ("next", k.terminated)]
        if self.mode != "prediction":  # Q-learning reads a_t, Sarsa a_t and a'
            keys.append(k.action)
        if self.mode == "control":
            keys.append(("next", k.action))
        return keys

    def forward(self, tensordict: TensorDictBase) -> TensorDict:
        """One TD(λ_t) step of every run, for an optimizer to apply: the traces move, θ does not.

        Returns a TensorDict (batch ``[]``) with ``loss_td``, whose gradient with respect to θ
        is −Δθ/α, so ``loss_td.backward()`` and ``SGD(lr=α).step()`` perform the update, and
        per run ``td_error``, ``lambda``, ``lambda_raw`` and ``lambda_clipped``. Any
        :class:`~torch_homing.qnet.RunBatchedValue` (g_t by autograd), any optimizer for the
        accumulating and replacing traces; a dutch trace needs ``SGD(lr=alpha)``, checked
        before the optimizer's first step. An episode's first step has no e_{t-1}: a conj form
        reports λ = 0 there, ``form="fixed"`` its λ.
        """
        x = self._read(tensordict)
        unit = 1.0 if self.alpha is None else self.alpha
        alpha = unit * x.step_weight
        net = self.value_network
        if self.linear:
            with torch.no_grad():
                step = self.step_(_row_transition(net, x), alpha, move=False)
            theta, update = net.theta.flatten(1), step.update.flatten(1)
        else:
            step = autograd_step(self, x, alpha)
            theta, update = net.flat_params(), step.update.view(net.num_runs, -1)
        if self._any_frozen:  # a frozen run's θ may not be finite, its Δθ is 0
            theta = theta.where(~self.frozen.unsqueeze(-1), 0.0)
        loss_td = -(update * theta).sum() / unit
        return TensorDict({"loss_td": loss_td, **_logged(step)}, batch_size=[])

    @torch.no_grad()
    def step(self, tensordict: TensorDictBase) -> TensorDict:
        """One TD(λ_t) step of every run, θ moved in place by ``alpha`` × ``step_weight``: the
        update of ``loss(td)["loss_td"].backward()`` and ``SGD(lr=alpha).step()``, to rounding,
        with no optimizer (and for a linear Q without autograd). Needs ``alpha``; returns
        forward's per-run entries (no ``loss_td``).

        Example:
            >>> import torch
            >>> from tensordict import TensorDict
            >>> from torch_homing import LinearQNetwork, TDConjLoss
            >>> q = LinearQNetwork(in_features=5, num_actions=3, num_runs=2)
            >>> loss = TDConjLoss(q, form="hs", alpha=0.1)
            >>> td = TensorDict({
            ...     "features": torch.rand(2, 5), "action": torch.tensor([0, 2]),
            ...     "next": {"features": torch.rand(2, 5), "action": torch.tensor([1, 1]),
            ...              "reward": -torch.ones(2, 1),
            ...              "done": torch.zeros(2, 1, dtype=torch.bool),
            ...              "terminated": torch.zeros(2, 1, dtype=torch.bool)},
            ... }, batch_size=[2])
            >>> loss.step(td)["td_error"]
            tensor([-1., -1.])
            >>> bool((q.weight[0, 0] < 0).all())
            True
        """
        if self.alpha is None:
            raise ValueError(
                "loss.step(td) moves θ by the loss's own step size: build "
                "TDConjLoss(..., alpha=<α>), or use loss(td)['loss_td'].backward() and an optimizer"
            )
        x = self._read(tensordict)
        if self.linear:
            step = self.step_(_row_transition(self.value_network, x), self.alpha * x.step_weight)
        else:
            step = autograd_step_(self, x, self.alpha * x.step_weight)
        return TensorDict(_logged(step), batch_size=[])

    def step_(self, x: RowTransition, alpha: Tensor, move: bool = True) -> ConjStep:
        """One Sarsa step of TD(λ_t) for a :class:`~torch_homing.qnet.LinearQNetwork` on raw,
        unchecked tensors (the kernel of :meth:`forward`, :meth:`step` and the trainer): θ
        moves in place by each run's α ``[runs]`` (θ's dtype; 0 freezes a run) × its step, or
        with ``move=False`` not at all (Δθ in the result's ``update``). Returns what the step
        did: λ_t, δ_t, ‖e‖₁ and a bound on max|Δθ| per run."""
        b, net = self._buffers, self._modules["value_network"]  # (nn.Module's lookup costs µs)
        theta = net._parameters["theta"].detach()
        ones = None
        if self.binary_inputs:  # the indices of u's ones: the caller's, or found in u
            ones = ones_of(x.u) if x.ones is None else x.ones
        at = Support(b["_rows"], x.action, x.u, ones)
        q = at.dot(at.row(theta))  # Q(s_t, a_t)
        values = lambda: net.values(x.u, ones).detach()  # noqa: E731 (Q(s_t, ·), when read)
        td, alpha, cut = mode_td(self, x, q, x.next_values, values, alpha)
        step = conj.update_(self.rule, b, at, td, alpha, theta if move else None)
        if cut is not None:
            self.reset_traces(cut)
        return step

    def reset_traces(self, runs: Tensor | None = None) -> None:
        """Forget the trace of the given runs (a bool mask ``[runs]``; all runs when None)."""
        if runs is None:
            self.has_prev.zero_()
        else:
            self.has_prev &= ~runs.to(self.has_prev.device)

    @torch.no_grad()
    def zero_runs_(self, runs: Tensor) -> None:
        """Zero every per-run number of ``runs`` (a bool mask ``[runs]``): the trace, step
        t − 1 and Q_old, as for a study's run stopped by divergence, whose θ is zeroed too."""
        for name in ("trace", "u_prev", "delta_prev", "q_old", "row_l1"):
            if self._buffers.get(name) is not None:
                self._buffers[name][runs] = 0.0
        self.reset_traces(runs)

    def out_of_bounds_share(self) -> Tensor:
        """Per run, the share of updates whose raw λ fell outside [0, 1] (the paper: 0.0058 %)."""
        return self.n_out_of_bounds.double() / self.n_updates.clamp_min(1).double()

    def check_optimizer(self, optimizer: torch.optim.Optimizer) -> None:
        """Refuse an optimizer that would not move θ by exactly α × the step where the trace
        depends on α (dutch): plain ``SGD(lr=alpha)``, no momentum, weight decay or
        ``maximize``. Called before the first ``step()`` of any optimizer over this loss's
        network; θ and the traces are untouched by a refusal."""
        mine = {id(p) for p in self.value_network.parameters()}
        for group in optimizer.param_groups:
            if not mine & {id(p) for p in group["params"]}:
                continue
            wrong = [f"{type(optimizer).__name__} is not torch.optim.SGD"] * (
                not isinstance(optimizer, torch.optim.SGD)
            )
            wrong += [f"lr={group.get('lr')!r}"] * (group.get("lr") != self.alpha)
            wrong += [f"{k}={group[k]!r}" for k in ("momentum", "weight_decay") if group.get(k)]
            wrong += ["maximize=True"] * bool(group.get("maximize", False))
            if wrong:
                raise ValueError(
                    f"trace='{self.rule.trace}' with alpha={self.alpha}: the trace assumes θ "
                    f"moves by alpha × the step, but the optimizer has {', '.join(wrong)}. "
                    f"Build it as torch.optim.SGD(params, lr={self.alpha}), or use "
                    "loss.step(td), which moves θ by the loss's own alpha"
                )

    def __getattr__(self, name: str):
        if name in compat.RETIRED:
            new, why = compat.RETIRED[name]
            raise AttributeError(f"TDConjLoss.{name} is gone in 0.4: {why} ({new})")
        return super().__getattr__(name)

    def _read(self, tensordict: TensorDictBase) -> Transition:
        """The checked transition; on the first call, a warning where the runs are copies."""
        if not self._starts_checked:
            self._starts_checked = True
            warn_if_copies(tensordict, ignore=(self.tensor_keys.step_weight,))
        return read_transition(tensordict, self.tensor_keys, self.value_network, self.mode)


def _check_arguments(net, mode: str, rule: Rule, alpha, action_gap: float, binary: bool):
    """TDConjLoss's arguments that do not fit together: a clear error (or warning) now."""
    if not isinstance(net, RunBatchedValue):
        raise TypeError(
            "value_network must be a torch_homing.qnet.RunBatchedValue (LinearQNetwork, "
            f"EnsembleValue) or a TensorDictModule wrapping one, got {type(net).__name__}"
        )
    check_choice("mode", mode, LossMode)
    if mode == "prediction" and net.num_actions != 1:
        raise ValueError(f"prediction mode learns V(s): needs num_actions=1, got {net.num_actions}")
    if rule.spec.form != "fixed" and rule.spec.lam != 0.0:
        warnings.warn(
            f"lam={rule.spec.lam!r} is ignored: form={rule.spec.form!r} sets λ_t itself at "
            "every step (lam is the constant λ of form='fixed'); drop lam, or use "
            "form='fixed' for TD(λ)",
            UserWarning,
            stacklevel=4,
        )
    if alpha is not None and not (math.isfinite(alpha) and alpha > 0):
        raise ValueError(
            f"alpha={alpha!r}: the step size must be a finite number > 0 (None: the optimizer's "
            "lr moves θ)"
        )
    if conj.trace_rule(rule.trace).true_online and alpha is None:
        raise ValueError(
            f"trace={rule.trace!r} needs alpha > 0, the optimizer's step size (SGD lr; each "
            "run's step is alpha * step_weight), got alpha=None"
        )
    if not 0.0 <= action_gap < 1.0:
        raise ValueError(
            f"action_gap={action_gap!r}: advantage learning's κ lies in [0, 1) (0: plain TD)"
        )
    given = {f"reading={rule.reading!r}": rule.reading != "gradient", "binary_inputs=True": binary}
    rows = [name for name, asked in given.items() if asked]
    if rows and not isinstance(net, LinearQNetwork):
        raise ValueError(
            f"{' and '.join(rows)} needs a LinearQNetwork (per-action rows of u), got "
            f"{type(net).__name__}: use reading='gradient' and binary_inputs=False"
        )


def _register_state(loss: TDConjLoss, net: RunBatchedValue) -> None:
    """The buffers a checkpoint holds: e, what step t − 1 left (g_{t-1} as u_{t-1} in row
    a_{t-1}; any other Q's flat gradient is one row), Q_old and the counters."""
    runs, flat = net.num_runs, net.flat_params().detach()
    like = {"dtype": flat.dtype, "device": flat.device}
    row = net.row_size if loss.linear else flat.shape[1]
    loss.register_buffer("trace", torch.zeros_like(flat))
    loss.register_buffer("u_prev", torch.zeros(runs, row, **like))
    loss.register_buffer("a_prev", torch.zeros(runs, dtype=torch.long, device=flat.device))
    loss.register_buffer("delta_prev", torch.zeros(runs, **like))
    loss.register_buffer("has_prev", torch.zeros(runs, dtype=torch.bool, device=flat.device))
    loss.register_buffer("q_old", torch.zeros(runs, **like))  # this step's Q under the last θ
    for name in ("n_updates", "n_out_of_bounds", "n_degenerate"):
        loss.register_buffer(name, torch.zeros(runs, dtype=torch.long, device=flat.device))
    register_frozen(loss, runs, flat.device)  # the runs stopped by a non-finite δ
    loss.register_buffer("_rows", torch.arange(runs, device=flat.device), persistent=False)
    # not state: u_{t-1}'s ones and ‖e(a)‖₁ (binary inputs), found again after a load
    loss.register_buffer("ones_prev", None, persistent=False)
    loss.register_buffer("row_l1", None, persistent=False)
    loss.register_buffer("work", None, persistent=False)
    loss._register_load_state_dict_pre_hook(compat.load_older_state, with_module=True)


def _row_transition(net: LinearQNetwork, x: Transition) -> RowTransition:
    """:meth:`TDConjLoss.step_`'s inputs from a checked transition."""
    net._check_features(x.features)
    u, next_values = net.net_input(x.features), net(x.next_features)
    return RowTransition(u, x.action, x.reward, x.terminated, x.done, next_values, x.next_action)


def _logged(step: ConjStep) -> dict[str, Tensor]:
    """The per-run entries :meth:`TDConjLoss.forward` and :meth:`TDConjLoss.step` return."""
    return {
        "td_error": step.td_error,
        "lambda": step.lam,
        "lambda_raw": step.lam_raw,
        "lambda_clipped": step.out_of_bounds | step.degenerate,
    }


_WATCHED: weakref.WeakSet = weakref.WeakSet()  # losses whose trace depends on α
_CHECKED: weakref.WeakSet = weakref.WeakSet()  # optimizers already checked
_HOOK: list = []  # the one global hook, once registered


def _watch_optimizers(loss: TDConjLoss) -> None:
    """Check every optimizer over the loss's network before its first step (one global hook)."""
    if not _HOOK:
        _HOOK.append(register_optimizer_step_pre_hook(_check_before_step))
    _WATCHED.add(loss)


def _check_before_step(optimizer, args, kwargs) -> None:
    if optimizer in _CHECKED:
        return
    for loss in list(_WATCHED):
        loss.check_optimizer(optimizer)
    _CHECKED.add(optimizer)


def __getattr__(name: str):  # the old homes of READINGS and MissingKeyError's neighbours
    if name == "READINGS":
        msg = "torch_homing.loss.READINGS moved to torch_homing.conj.READINGS"
        warnings.warn(msg, DeprecationWarning, stacklevel=2)
        return conj.READINGS
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
