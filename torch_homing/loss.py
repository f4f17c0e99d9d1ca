"""TD-conj(0) as a TorchRL ``LossModule``: Sarsa-conj(0) control and TD-conj(0) prediction."""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import Literal, NamedTuple

import torch
from tensordict import NestedKey, TensorDict, TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torch import Tensor
from torchrl.objectives import LossModule

from torch_homing.batched import warn_if_copies
from torch_homing.binary_inputs import RowOnes, ones_of
from torch_homing.conj import READINGS as _READINGS
from torch_homing.conj import (
    BoundRule,
    ConjStep,
    LambdaForm,
    LambdaFrom,
    LambdaSpec,
    Previous,
    Reading,
    TraceKind,
    UpdateRows,
    advantage_td_error,
    check_choice,
    check_trace_kind,
    conj_trace_step,
    linear_conj_step_,
    linear_theta_step_,
    linear_theta_update,
    reading_parts,
    step_coefficients,
    td_error,
    trace_rule,
)
from torch_homing.qnet import LinearQNetwork, RunBatchedValue

LossMode = Literal["control", "prediction"]  # Sarsa: Q(s, a) | TD: V(s)


class MissingKeyError(KeyError):
    """A key the loss reads is absent; the message names it and the ``set_keys`` call."""

    def __str__(self) -> str:  # KeyError would print the message quoted, on one line
        return str(self.args[0])


class _Transition(NamedTuple):
    """One step of every run, as :meth:`TDConjLoss._read_transition` hands it to the update."""

    features: Tensor  # [runs, n]
    action: Tensor  # [runs] indices
    reward: Tensor  # [runs]
    next_features: Tensor
    next_action: Tensor
    done: Tensor  # [runs] bool
    terminated: Tensor
    step_weight: Tensor | None


class DivergenceError(FloatingPointError):
    """The TD error became non-finite: θ has diverged (lower α, or check the rewards)."""


def nonfinite_runs(values: Tensor) -> list[int]:
    """The runs (first dim) with a non-finite entry in ``values``; ``[]`` costs one float64
    sum (which no finite float32 values overflow) and one host sync."""
    if math.isfinite(values.sum(dtype=torch.float64)):
        return []
    return (~torch.isfinite(values)).flatten(1).any(1).nonzero().flatten().tolist()


def _check_finite(delta: Tensor) -> None:
    """Raise :class:`DivergenceError` naming the runs whose δ_t is not finite."""
    if bad := nonfinite_runs(delta.unsqueeze(-1)):
        raise DivergenceError(
            f"TD error is not finite for runs {bad}: θ has diverged; lower the step size α"
        )


def _check_arguments(net, mode: str, form: str, lam: float, trace: str, alpha) -> None:
    """TDConjLoss's arguments that do not fit together: a clear error (or warning) now."""
    if not isinstance(net, RunBatchedValue):
        raise TypeError(
            "value_network must be a torch_homing.qnet.RunBatchedValue (LinearQNetwork, "
            f"EnsembleValue) or a TensorDictModule wrapping one, got {type(net).__name__}"
        )
    check_choice("mode", mode, LossMode)
    if mode == "prediction" and net.num_actions != 1:
        raise ValueError(
            f"prediction mode learns V(s): the network needs num_actions=1, got {net.num_actions}"
        )
    if form != "fixed" and lam != 0.0:
        warnings.warn(
            f"lam={lam!r} is ignored: form={form!r} sets λ_t itself at every step (lam is "
            "the constant λ of form='fixed'); drop lam, or use form='fixed' for TD(λ)",
            UserWarning,
            stacklevel=3,
        )
    if alpha is not None and not (math.isfinite(alpha) and alpha > 0):
        raise ValueError(
            f"alpha={alpha!r}: the step size must be a finite number > 0 (None: the optimizer's "
            "lr moves θ)"
        )
    if trace_rule(check_trace_kind(trace)).needs_alpha and (alpha is None or not alpha > 0):
        raise ValueError(
            f"trace={trace!r} needs alpha > 0, the optimizer's step size (SGD lr; each run's "
            f"step is alpha * step_weight), got alpha={alpha!r}"
        )


def _check_network_can(net, lambda_from: str, update_rows: str, binary_inputs: bool) -> None:
    """Fail now, not at the first step, if the network cannot do what the reading asks."""
    flat = net.flat_params().detach()
    try:
        if lambda_from == "state":
            net.state_part(torch.zeros_like(flat))
        if update_rows == "taken":
            net.action_rows(torch.zeros(net.num_runs, dtype=torch.long, device=flat.device))
    except NotImplementedError as err:
        raise ValueError(str(err)) from None
    if binary_inputs and not isinstance(net, LinearQNetwork):
        raise ValueError("binary_inputs=True needs a LinearQNetwork (a Q with rows of u)")


class TDConjLoss(LossModule):
    """TD(λ_t) with the conjugate λ of Theorem 1 (TD-conj(0)), or a fixed λ (TD(λ), Sarsa(λ)).

    Each call consumes **one transition per run** — Sarsa's (s, a, r, s', a') — and returns
    ``loss_td``, a surrogate whose gradient with respect to θ is −(parameter step)/α: −δ_t e_t
    for accumulating and replacing traces, −(δ_t + Q_t − Q_old) e_t + (Q_t − Q_old) g_t for
    dutch traces (true online TD(λ)/Sarsa(λ)). So::

        out = loss(td); out["loss_td"].backward(); torch.optim.SGD(q.parameters(), lr=α).step()

    performs the update exactly (the paper's θ ← θ + α δ_t e_t with the default trace). The
    traces e, g_{t-1}, δ_{t-1} (and Q_old) live in this module as buffers (saved in
    ``state_dict``) and restart for a run whose transition ends its episode
    (``("next", "done")``), while the other runs carry on. A terminal
    transition (``("next", "terminated")``) does not bootstrap; a truncated one does.

    Args:
        value_network: a :class:`~torch_homing.qnet.RunBatchedValue` (or a ``TensorDictModule``
            wrapping one) with ``num_runs`` independent parameter sets.
        form: ``"hs"`` (default), ``"fr"``, ``"pr"``, ``"hs_true_gradient"`` or ``"fixed"``.
        lam: the constant λ of ``form="fixed"``.
        gamma: the discount γ (the paper: 1).
        bounds: ``"clip"`` (eq. 61, default), ``"xi"`` (eq. 62) or ``"none"`` (Theorem 1's raw λ).
        xi: the ξ of eq. 62.
        mode: ``"control"`` (Sarsa: Q(s, a)) or ``"prediction"`` (TD: V(s), a one-output network).
        trace: ``"accumulating"`` (default, the paper's), ``"replacing"`` or ``"dutch"`` (true
            online; see :mod:`torch_homing.conj`). Dutch traces assume each call's (s, a) is the
            previous call's (s', a'), as in Sarsa.
        alpha: the optimizer's step size (SGD ``lr``); required by ``trace="dutch"``, whose
            trace depends on α. Each run's α is ``alpha * step_weight``.
        reading: SPEC §1's reading of eq. 54. ``"gradient"`` (default: λ from g_t, g_{t-1} and
            e_{t-1} over the whole θ, θ ← θ + α δ_t e_t; Theorem 1 holds exactly, any Q) or
            ``"paper"`` (section 4.6 as the paper ran it: λ from the state features φ_t,
            φ_{t-1} and the state trace Σ_a e_{t-1}(a), and only θ(a_t) moves, by
            α δ_t e_t(a_t), eq. 53/56; needs a :class:`~torch_homing.qnet.LinearQNetwork`).
            It names the two parts below; ``None`` for a part means "as the reading says".
        lambda_from: expert override of the reading's λ source: ``"gradient"`` or ``"state"``.
            Under ``gradient`` the hs λ is negative whenever the action changes, since the two
            gradients are orthogonal (docs/learning.md).
        update_rows: expert override of the reading's update: ``"all"`` or ``"taken"``. Either
            override mixes the parts under ``reading="gradient"``; with ``reading="paper"`` a
            contradicting part is a ``ValueError``.
        binary_inputs: the Q input u is 0/1 with as many ones in every run (tile coding,
            uncentred, with its bias input): the trainer's step then reads and writes only the
            ones' entries of θ and the trace in each product with u, several times faster at
            thousands of features (a :class:`~torch_homing.qnet.LinearQNetwork` only). The sums
            run in another order, so the last bits differ from the default dense path's.
        action_gap: advantage learning's κ in [0, 1) (Baird 1999; Bellemare et al. 2016): δ_t
            becomes δ_t − κ (max_b Q(s_t, b) − Q(s_t, a_t)) before any λ form or trace reads
            it, which widens the gap between the greedy action and the others (0: plain TD,
            the same bits as without it).
        check_copies: on the first call, warn where every run starts from the same
            observation (runs that are copies, see :mod:`torch_homing.batched`); False for an
            env whose start is deterministic on purpose.

    Keys read (set with :meth:`set_keys`): ``features``, ``action``, ``("next", features)``,
    ``("next", reward)``, ``("next", done)``, ``("next", terminated)``, ``("next", action)`` (a'),
    and the optional per-run ``step_weight`` multiplying each run's step (e.g. α_ep/lr, or 0 to
    freeze a run). Every per-run entry holds one value per run (``[runs]`` or ``[runs, 1]``),
    features are ``[runs, n]``; with ``num_runs=1`` an unbatched step (features ``[n]``, scalars
    ``[]``) is read as one run. Actions are indices, or one-hot rows ``[runs, A]`` (TorchRL's
    default encoding), read by their argmax. A missing key is a :class:`MissingKeyError` naming
    the key and the ``set_keys`` call that maps it. Entries written: ``loss_td`` (scalar) and,
    per run, ``td_error`` (δ_t), ``lambda`` (λ_t used), ``lambda_raw`` and ``lambda_clipped``
    (raw λ left [0, 1], or a degenerate denominator forced it to 0).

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
        check_copies: bool = True,
    ) -> None:
        super().__init__()
        net = getattr(value_network, "module", value_network)
        _check_arguments(net, mode, form, lam, trace, alpha)
        if not 0.0 <= action_gap < 1.0:
            raise ValueError(
                f"action_gap={action_gap!r}: advantage learning's κ lies in [0, 1) (0: plain TD)"
            )
        self.action_gap = float(action_gap)
        self.spec = LambdaSpec(form=form, lam=lam, gamma=gamma, bounds=bounds, xi=xi)
        self.trace_kind = check_trace_kind(trace)
        self._trace_rule = trace_rule(self.trace_kind)
        lambda_from, update_rows = reading_parts(reading, lambda_from, update_rows)
        _check_network_can(net, lambda_from, update_rows, binary_inputs)
        self.reading, self.alpha, self.mode = reading, alpha, mode
        self.lambda_from, self.update_rows = lambda_from, update_rows
        self.value_network = net
        self.linear = isinstance(net, LinearQNetwork)
        self.binary_inputs = bool(binary_inputs)
        # the first call looks for runs that are copies (check_copies=False: never)
        self._starts_checked = not check_copies
        # dutch traces under forward + an optimizer: θ and the step of a first forward, to see
        # once that the optimizer moved θ by alpha × the step (() until that step; None: done)
        self._dutch_pending: tuple[Tensor, Tensor] | tuple[()] | None = (
            () if self._trace_rule.needs_alpha and self.linear else None
        )
        self._ones_prev: Tensor | None = None  # binary inputs: the ones of u_{t-1}
        # |weight·c_e| and |weight·c_g| (or None) of the last in-place step_: θ moved by c_e·e
        # (+ c_g·u in row a_t, dutch); None where θ moved otherwise (theta_change_bound)
        self._moved_by: tuple[Tensor, Tensor | None] | None = None
        # binary inputs: ‖e(a)‖₁ per run and row, kept by step_ (conj.linear_conj_step_);
        # None where the trace was written otherwise (zero_runs_, a load): found again from it
        self._row_l1: Tensor | None = None
        self._register_state(net)

    def _register_state(self, net: RunBatchedValue) -> None:
        """The buffers a checkpoint holds: e, what step t − 1 left, and the counters."""
        runs, flat = net.num_runs, net.flat_params().detach()
        like = {"dtype": flat.dtype, "device": flat.device}
        self.register_buffer("trace", torch.zeros_like(flat))
        if self.linear:  # g_{t-1} is u_{t-1} in row a_{t-1}: kept as that pair
            self.register_buffer("u_prev", torch.zeros(runs, net.row_size, **like))
            self.register_buffer("a_prev", torch.zeros(runs, dtype=torch.long, device=flat.device))
            self._register_load_state_dict_pre_hook(_load_flat_gradient_state, with_module=True)
        else:
            self.register_buffer("grad_prev", torch.zeros_like(flat))
        self.register_buffer("delta_prev", torch.zeros(runs, **like))
        self.register_buffer("has_prev", torch.zeros(runs, dtype=torch.bool, device=flat.device))
        # dutch traces: Q_old (this step's Q under the previous θ) and the last step's Q_t − Q_old
        self.register_buffer("q_old", torch.zeros(runs, **like))
        self.register_buffer("q_diff", torch.zeros(runs, **like))
        for name in ("n_updates", "n_out_of_bounds", "n_degenerate"):
            self.register_buffer(name, torch.zeros(runs, dtype=torch.long, device=flat.device))
        self.register_buffer("_rows", torch.arange(runs, device=flat.device), persistent=False)

    def _forward_value_estimator_keys(self, **kwargs) -> None:
        pass  # the TD target is computed here, not by a value estimator

    @property
    def in_keys(self) -> list[NestedKey]:
        k = self.tensor_keys
        keys = [k.features, ("next", k.features), ("next", k.reward)]
        keys += [("next", k.done), ("next", k.terminated)]
        if self.mode == "control":
            keys += [k.action, ("next", k.action)]
        return keys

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
        for name in ("trace", "u_prev", "grad_prev", "delta_prev", "q_old", "q_diff"):
            if name in self._buffers:  # u_prev: a linear Q's last gradient; grad_prev: any other's
                self._buffers[name][runs] = 0.0
        self.reset_traces(runs)
        self._row_l1 = None

    def _get(self, td: TensorDictBase, key: NestedKey, field_name: str) -> Tensor:
        value = td.get(key, None)
        if value is not None:
            return value
        where = "under 'next', " if isinstance(key, tuple) and key[0] == "next" else ""
        hint = (
            " Sarsa's a' is the next transition's action: a TorchRL collector does not write "
            "it, so pair each transition with the next one's action first."
            if field_name == "action" and where
            else ""
        )
        raise MissingKeyError(
            f"TDConjLoss reads {key!r}, which this tensordict lacks (its keys: "
            f"{sorted(map(str, td.keys(True, True)))}). If your data names it otherwise, map "
            f"it with loss.set_keys({field_name}=<your key>) (read {where}as given).{hint}"
        )

    def _per_run(self, td: TensorDictBase, key: NestedKey, field_name: str) -> Tensor:
        value = self._get(td, key, field_name)
        runs = self.value_network.num_runs
        if value.numel() != runs:
            raise ValueError(
                f"{key!r} must hold one value per run ({runs}), got shape {tuple(value.shape)}"
            )
        return value.reshape(runs)

    def _action(self, td: TensorDictBase, key: NestedKey) -> Tensor:
        """Indices ``[runs]``; a one-hot ``[runs, A]`` action (TorchRL's default) is read by its
        argmax, anything else is an error naming the two shapes accepted."""
        value = self._get(td, key, "action")
        runs, actions = self.value_network.num_runs, self.value_network.num_actions
        if value.numel() == runs:
            return value.reshape(runs)
        got = f"got shape {tuple(value.shape)}"
        if actions > 1 and value.shape[-1] == actions and value.numel() == runs * actions:
            rows = value.reshape(runs, actions)
            ones = rows.sum(-1)
            if bool(((rows == 0) | (rows == 1)).all() and (ones == 1).all()):
                return rows.to(torch.uint8).argmax(-1)
            if bool(((rows == 0) | (rows == 1)).all()):  # TorchRL's one-hot QValueActor marks
                got = (
                    f"got rows with {ones.max().item()} ones: every tied maximum is marked "
                    "(a zero θ ties them all)"
                )
        raise ValueError(
            f"{key!r} must hold one action index per run, shape [{runs}], or one one-hot row per "
            f"run, shape [{runs}, {actions}]; {got}. With TorchRL's GymEnv, "
            "GymEnv(..., categorical_action_encoding=True) gives index actions"
        )

    def _read_transition(self, td: TensorDictBase) -> _Transition:
        """The keys of one step as plain tensors, each checked: one value (or row) per run.

        An unbatched transition (features ``[n]``, scalars ``[]`` or ``[1]``) is one run.
        """
        k, net = self.tensor_keys, self.value_network
        runs = net.num_runs
        features = self._get(td, k.features, "features")
        next_features = self._get(td, ("next", k.features), "features")
        if features.ndim == 1 and runs == 1:  # one unbatched run, e.g. straight from env.reset()
            features, next_features = features.unsqueeze(0), next_features.reshape(1, -1)
        if features.ndim >= 2 and features.shape[0] != runs:
            raise ValueError(
                f"the tensordict holds {features.shape[0]} runs ({k.features!r} has shape "
                f"{tuple(features.shape)}), the value network {runs}: build the env and the "
                f"network with the same number of runs"
            )
        if next_features.shape != features.shape:
            raise ValueError(
                f"('next', {k.features!r}) has shape {tuple(next_features.shape)}, but "
                f"{k.features!r} has {tuple(features.shape)}"
            )
        for key, value in ((k.features, features), (("next", k.features), next_features)):
            if not torch.isfinite(value).all():  # named here, not later as "θ has diverged"
                bad = (~torch.isfinite(value)).flatten(1).any(1).nonzero().flatten().tolist()
                raise ValueError(f"non-finite {key!r} for runs {bad}: features must be finite")
        reward = self._per_run(td, ("next", k.reward), "reward").to(self.trace.dtype)
        if not torch.isfinite(reward).all():
            bad = torch.nonzero(~torch.isfinite(reward)).flatten().tolist()
            raise ValueError(f"non-finite reward for runs {bad}: rewards must be finite numbers")
        done = self._per_run(td, ("next", k.done), "done").bool()
        terminated = self._per_run(td, ("next", k.terminated), "terminated").bool()
        if self.mode == "prediction":
            action = next_action = torch.zeros(runs, dtype=torch.long, device=self.trace.device)
        else:
            action, next_action = self._action(td, k.action), self._action(td, ("next", k.action))
        weight = None
        if k.step_weight in td.keys(True, True):
            weight = self._per_run(td, k.step_weight, "step_weight").to(reward.dtype)
            if not (torch.isfinite(weight) & (weight >= 0)).all():
                bad = torch.nonzero(~(torch.isfinite(weight) & (weight >= 0))).flatten().tolist()
                raise ValueError(
                    f"step_weight for runs {bad} is {weight[bad].tolist()}: each run's step "
                    "weight must be a finite number >= 0 (0 freezes that run); θ and the traces "
                    "are untouched"
                )
        return _Transition(
            features, action, reward, next_features, next_action, done, terminated, weight
        )

    def forward(self, tensordict: TensorDictBase) -> TensorDict:
        """One TD(λ_t) step of every run, for an optimizer to apply: the traces move, θ does not.

        Reads and checks the keys of the class docstring (one transition per run, batch
        ``[runs]``), updates e, g_{t-1}, δ_{t-1} (and Q_old) and returns a TensorDict (batch
        ``[]``) with ``loss_td``, a scalar whose gradient with respect to θ is
        −(parameter step)/α, so ``loss_td.backward()`` and ``SGD(lr=α).step()`` perform the
        update; and per run ``td_error`` (δ_t), ``lambda`` (λ_t), ``lambda_raw`` and
        ``lambda_clipped``. Any :class:`~torch_homing.qnet.RunBatchedValue`, so any optimizer
        or a nonlinear Q. For a :class:`~torch_homing.qnet.LinearQNetwork`, :meth:`step` does
        the same update in place without autograd, several times faster.

        An episode's first step has no e_{t-1}: a conj form reports λ = 0 there (the direction
        restarts), ``form="fixed"`` its λ. The first call warns if every run starts from the
        same observation (runs that are copies; :func:`torch_homing.batched.independent_runs`
        seeds them apart).
        """
        net = self.value_network
        self._moved_by = None  # θ moves by the caller's optimizer, not here
        self._check_starts(tensordict)
        features, action, reward, next_features, next_action, done, terminated, weight = (
            self._read_transition(tensordict)
        )
        weight = torch.ones_like(reward) if weight is None else weight.reshape(-1).to(reward)
        if self.linear:
            with torch.no_grad():
                u, action, next_values, next_action = self._linear_inputs(
                    features, action, next_features, next_action
                )
                self._check_dutch_step_size()
                step = self.step_(
                    u,
                    action,
                    reward,
                    terminated,
                    done,
                    next_values,
                    next_action,
                    weight,
                    return_update=True,
                )
                if self._dutch_pending is not None and step.update.any():
                    self._dutch_pending = (net.theta.detach().clone(), step.update.clone())
            loss_td = -(step.update * net.theta).sum()
        else:
            step, loss_td = self._autograd_step(
                features, action, next_action, reward, terminated, done, next_features, weight
            )
        return TensorDict({"loss_td": loss_td, **_logged(step)}, batch_size=[])

    @torch.no_grad()
    def step(self, tensordict: TensorDictBase) -> TensorDict:
        """One TD(λ_t) step of every run, θ moved in place by the loss's own α: no autograd.

        The keys and checks of :meth:`forward`, then the trainer's kernel (:meth:`step_`):
        θ ← θ + α·``step_weight``·(step), the update that ``loss(td)["loss_td"].backward()``
        and ``SGD(lr=α).step()`` perform (the same to rounding: α multiplies first). The
        dutch trace's α is this same α, so the two cannot disagree. Needs a
        :class:`~torch_homing.qnet.LinearQNetwork` and ``alpha``; returns forward's per-run
        entries ``td_error``, ``lambda``, ``lambda_raw``, ``lambda_clipped`` (no ``loss_td``).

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
        if not self.linear:
            raise TypeError(
                "loss.step(td) needs a LinearQNetwork; for another Q use "
                "loss(td)['loss_td'].backward() and an optimizer"
            )
        if self.alpha is None:
            raise ValueError(
                "loss.step(td) moves θ by the loss's own step size: build "
                "TDConjLoss(..., alpha=<α>), or use loss(td)['loss_td'].backward() and an optimizer"
            )
        self._check_starts(tensordict)
        features, action, reward, next_features, next_action, done, terminated, weight = (
            self._read_transition(tensordict)
        )
        weight = torch.ones_like(reward) if weight is None else weight.reshape(-1).to(reward)
        size = self.alpha * weight  # each run's step size: α × its step weight
        u, action, next_values, next_action = self._linear_inputs(
            features, action, next_features, next_action
        )
        transition = (u, action, reward, terminated, done, next_values, next_action)
        step = self.step_(*transition, size, step_size=size)
        return TensorDict(_logged(step), batch_size=[])

    def _linear_inputs(
        self, features: Tensor, action: Tensor, next_features: Tensor, next_action: Tensor
    ) -> tuple[Tensor, Tensor, Tensor, Tensor]:
        """:meth:`step_`'s u, a, Q(s', ·) and a' from a transition's checked tensors."""
        net = self.value_network
        net._check_features(features)
        action, next_action = net._check_action(action), net._check_action(next_action)
        return net.net_input(features), action, net(next_features), next_action

    def _check_dutch_step_size(self) -> None:
        """Once, for a dutch trace under forward + an optimizer: θ must have moved by
        ``alpha`` × the last step (the trace assumed that α), or the update is wrong."""
        pending = self._dutch_pending
        if not pending:  # not dutch, checked already, or no step to compare yet
            return
        theta_then, update = pending
        moved = self.value_network.theta.detach() - theta_then
        if not moved.any():  # the optimizer has not stepped yet: wait for it
            return
        self._dutch_pending = None
        want = self.alpha * update
        scale = want.abs().max()
        if not torch.allclose(moved, want, rtol=1e-3, atol=1e-5 * float(scale)):
            ratio = float((moved * update).sum() / (update * update).sum())
            raise ValueError(
                f"trace='dutch' with alpha={self.alpha}, but θ moved by about {ratio:.4g} × "
                "the step: the dutch trace depends on α, so the update is wrong. Build the "
                f"optimizer as SGD(params, lr={self.alpha}) (no momentum or weight decay), or "
                "use loss.step(td), which moves θ by the loss's own alpha"
            )

    def _check_starts(self, tensordict: TensorDictBase) -> None:
        """On the first call only: warn if the runs are copies (see :mod:`torch_homing.batched`)."""
        if self._starts_checked:
            return
        self._starts_checked = True
        warn_if_copies(tensordict, ignore=(self.tensor_keys.step_weight,), stacklevel=4)

    def ones_of(self, u: Tensor, ones: Tensor | None = None) -> Tensor | None:
        """With ``binary_inputs``, the indices ``[runs, k]`` of u's ones: ``ones`` where the
        caller has them (a tile coder's own), else found in u; None for a dense input."""
        if not self.binary_inputs:
            return None
        return ones_of(u) if ones is None else ones

    def active_of(self, u: Tensor) -> Tensor | None:  # 0.2.0's name, for one version
        warnings.warn(
            "TDConjLoss.active_of(u) is now ones_of(u) (the old name goes in 0.4)",
            DeprecationWarning,
            stacklevel=2,
        )
        return self.ones_of(u)

    def remember_active(self, u: Tensor, active: Tensor) -> None:  # 0.2.0's, for one version
        warnings.warn(
            "TDConjLoss.remember_active is gone: pass the indices of u's ones to the step "
            "(step_(..., ones=...)); without them the step finds them in u",
            DeprecationWarning,
            stacklevel=2,
        )

    def _previous_ones(self, ones: Tensor | None) -> Tensor | None:
        """The ones of u_{t-1} (binary inputs): kept from the last step, or found in the saved
        u_{t-1} after a load, in ascending order as
        :func:`~torch_homing.binary_inputs.ones_of` gives them."""
        if ones is None:
            return None
        prev = self._ones_prev
        if prev is None or prev.shape != ones.shape:
            k = ones.shape[1]
            prev = self._buffers["u_prev"].abs().topk(k, dim=-1).indices.sort(-1).values
        return prev

    def _step_size(self, weight: Tensor) -> Tensor | None:
        """α × the per-run step weight (the weight itself at α = 1, as the trainer runs)."""
        if self.alpha is None:
            return None
        return weight if self.alpha == 1.0 else self.alpha * weight

    def step_(
        self,
        u: Tensor,
        action: Tensor,
        reward: Tensor,
        terminated: Tensor,
        done: Tensor,
        next_values: Tensor,
        next_action: Tensor,
        weight: Tensor,
        return_update: bool = False,
        step_size: Tensor | None = None,
        ones: Tensor | None = None,
    ) -> ConjStep:
        """One Sarsa step of TD(λ_t) for a :class:`~torch_homing.qnet.LinearQNetwork` on raw,
        unchecked tensors: the kernel of :meth:`forward`, :meth:`step` and the trainer. ``u`` =
        ``net_input(features)`` ``[runs, m]``, ``next_values`` Q(s', ·) ``[runs, A]`` under the
        same θ, actions long, ``reward``, ``weight`` in θ's dtype, ``terminated``, ``done`` bool
        (all ``[runs]``, none requiring grad). θ moves in place by ``weight`` × the step (the
        bits of SGD at lr = 1 on ``loss_td``; to rounding with ``binary_inputs``), or not at all
        with ``return_update`` (the step is returned as ``ConjStep.update``). ``step_size``:
        the dutch trace's α per run (None: ``alpha`` × ``weight``). ``ones``: the indices
        ``[runs, k]`` of u's ones (``binary_inputs``) where the caller has them.
        """
        b, spec = self._buffers, self.spec  # straight from the dicts: nn.Module's lookup costs µs
        theta = self._modules["value_network"]._parameters["theta"].detach()
        rows, ones = b["_rows"], self.ones_of(u, ones)
        at = None if ones is None else RowOnes(rows, action, ones)
        q = torch.linalg.vecdot(theta[rows, action], u) if at is None else at.row_dot(theta, u)
        q_next = next_values.gather(-1, next_action.unsqueeze(-1)).squeeze(-1)
        delta = td_error(reward, terminated, q_next, q, spec.gamma)  # δ_t
        if self.action_gap:
            with torch.no_grad():
                q_max = self._modules["value_network"].values(u, ones).amax(-1)
            delta = advantage_td_error(delta, q, q_max, self.action_gap)
        _check_finite(delta)
        first, trace = ~b["has_prev"], b["trace"].view(theta.shape)
        alpha = self._step_size(weight) if step_size is None else step_size
        prev = Previous(b["delta_prev"], b["u_prev"], b["a_prev"], self._previous_ones(ones))
        row_l1 = None if ones is None else self._tracked_row_l1()
        kind, reads = self.trace_kind, self.lambda_from
        step = linear_conj_step_(
            spec, delta, u, action, prev, trace, first, kind, alpha, reads, rows, ones, row_l1
        )  # λ_t and e_t
        scale, g_scale = self._theta_scales(weight, delta, q, first)  # Δθ = scale·e + g_scale·g
        taken = self.update_rows == "taken"
        if return_update:
            step.update = linear_theta_update(trace, scale, g_scale, u, rows, action, at, taken)
        else:
            out = self._work_tensor(theta, taken, at is not None)
            linear_theta_step_(theta, trace, scale, g_scale, u, rows, action, at, taken, out)
        self._moved_by = None if return_update else (scale, g_scale)
        self._remember_(step, u, ones, action, delta, q_next, done)
        return step

    def _work_tensor(self, theta: Tensor, taken: bool, binary: bool) -> Tensor | None:
        """The reused work tensor :func:`~.conj.linear_theta_step_` writes to (a 0/1 u moving
        every row needs none: θ moves by one fused multiply-add)."""
        if taken:
            return self._scratch(rows_only=True)
        return None if binary else self._scratch().view(theta.shape)

    def _theta_scales(self, weight: Tensor, delta: Tensor, q: Tensor, first: Tensor):
        """(w·c_e, w·c_g as ``[runs, 1]`` or None) of :func:`~.conj.step_coefficients`; for
        a true-online trace, Q_t − Q_old is kept for :meth:`apply_update_`."""
        if not self._trace_rule.true_online:
            return weight * delta, None
        q_old = torch.where(first, q, self._buffers["q_old"])
        c_e, c_g = step_coefficients(self.trace_kind, delta, q, q_old)
        torch.neg(c_g, out=self._buffers["q_diff"])  # Q_t − Q_old
        return weight * c_e, (weight * c_g).unsqueeze(-1)

    def _remember_(self, step: ConjStep, u, ones, action, delta, q_next, done) -> None:
        """What the next step reads as t − 1, and the λ counters."""
        b = self._buffers
        b["q_old"].copy_(q_next)
        b["u_prev"].copy_(u)
        self._ones_prev = ones
        b["a_prev"].copy_(action)
        b["delta_prev"].copy_(delta)
        torch.logical_not(done, out=b["has_prev"])
        b["n_updates"].add_(1)
        if self.spec.form != "fixed":  # (a fixed λ is never out of bounds nor degenerate)
            b["n_out_of_bounds"].add_(step.out_of_bounds)
            b["n_degenerate"].add_(step.degenerate)
        else:
            _report_fixed_lambda(step, self.spec)
        step.td_error = delta

    def _autograd_step(
        self, features, action, next_action, reward, terminated, done, next_features, weight
    ) -> tuple[ConjStep, Tensor]:
        """Any :class:`~torch_homing.qnet.RunBatchedValue`: g_t by autograd, flattened vectors."""
        net = self.value_network
        q, grad = net.value_and_grad(features, action)
        with torch.no_grad():
            next_action = net._check_action(next_action)
            q_next = net(next_features).gather(-1, next_action.unsqueeze(-1)).squeeze(-1)
            delta = td_error(reward, terminated, q_next, q, self.spec.gamma)
            if self.action_gap:
                q_max = net(features).amax(-1)
                delta = advantage_td_error(delta, q, q_max, self.action_gap)
        _check_finite(delta)
        first = ~self.has_prev
        alpha = self._step_size(weight)
        step = conj_trace_step(
            self.spec,
            delta,
            grad,
            self.delta_prev,
            self.grad_prev,
            self.trace,
            first,
            self.trace_kind,
            alpha,
        )
        q_old = torch.where(first, q, self.q_old)
        c_e, c_g = step_coefficients(self.trace_kind, delta, q, q_old)
        direction = c_e.unsqueeze(-1) * step.trace + c_g.unsqueeze(-1) * grad
        loss_td = -(weight * (direction * net.flat_params()).sum(-1)).sum()
        self.q_diff.copy_(q - q_old)
        self.q_old.copy_(q_next)
        self.trace.copy_(step.trace)
        self.grad_prev.copy_(grad)
        self.delta_prev.copy_(delta)
        self.has_prev.copy_(~done)
        self.n_updates.add_(1)
        self.n_out_of_bounds.add_(step.out_of_bounds)
        self.n_degenerate.add_(step.degenerate)
        if self.spec.form == "fixed":
            _report_fixed_lambda(step, self.spec)
        step.td_error = delta
        return step, loss_td

    @torch.no_grad()
    def apply_update_(self, td_error: Tensor, alpha: Tensor | float) -> None:
        """The last forward's update done in place, without autograd (same result as SGD).

        θ ← θ + α δ_t e_t; for dutch traces θ ← θ + α(δ_t + Q_t − Q_old) e_t − α(Q_t − Q_old) g_t.
        """
        self._moved_by = None
        net = self.value_network
        flat = net.flat_params().detach().clone()
        alpha = torch.as_tensor(alpha, dtype=flat.dtype, device=flat.device)
        a = alpha.reshape(-1, 1) if alpha.ndim else alpha
        true_online = self._trace_rule.true_online
        c_e = td_error + self.q_diff if true_online else td_error
        step = c_e.unsqueeze(-1) * self.applied_trace()
        if true_online:
            step = step - self.q_diff.unsqueeze(-1) * self.last_gradient()
        flat.add_(a * step)
        offset = 0
        for p in net.parameters():
            size = p[0].numel()
            p.copy_(flat[:, offset : offset + size].reshape(p.shape))
            offset += size

    def last_gradient(self) -> Tensor:
        """g_t of the last step, flattened ``[runs, P]``."""
        if not self.linear:
            return self.grad_prev
        grad = torch.zeros_like(self.value_network.theta)
        grad[self._rows, self.a_prev] = self.u_prev
        return grad.view(self.trace.shape)

    def applied_trace(self) -> Tensor:
        """The trace the last step moved θ along: e_t, or e_t(a_t) with ``update_rows="taken"``."""
        if self.update_rows == "all":
            return self.trace
        rows = self.value_network.action_rows(self.a_prev)
        return self.trace * rows

    def _tracked_row_l1(self) -> Tensor:
        """‖e(a)‖₁ ``[runs, A]`` in float64 as :meth:`step_` keeps it (binary inputs), found
        again from the trace (one pass) after :meth:`zero_runs_`, a load or a move."""
        trace, row_l1 = self._buffers["trace"], self._row_l1
        if row_l1 is None or row_l1.device != trace.device:
            rows = trace.view(self.value_network.theta.shape)
            row_l1 = self._row_l1 = torch.linalg.vector_norm(rows, 1, dim=-1, dtype=torch.float64)
        return row_l1

    def applied_trace_l1(self) -> Tensor:
        """‖:meth:`applied_trace`‖₁ per run ``[runs]``, without building it (with binary inputs,
        from the rows' norms :meth:`step_` keeps: k entries a step, not a pass over e)."""
        if self.binary_inputs:
            row_l1, dtype = self._tracked_row_l1(), self._buffers["trace"].dtype
            if self.update_rows == "all":
                return row_l1.sum(-1).to(dtype)
            return row_l1.gather(-1, self._buffers["a_prev"].unsqueeze(-1)).squeeze(-1).to(dtype)
        if self.update_rows == "all":
            return torch.abs(self.trace, out=self._scratch()).sum(-1)
        trace = self.trace.view(self.value_network.theta.shape)
        return trace[self._rows, self.a_prev].abs().sum(-1)

    def theta_change_bound(self, trace_l1: Tensor) -> Tensor | None:
        """Per run, an upper bound on max|Δθ| of the last in-place :meth:`step_` ``[runs]``:
        |w c_e|·‖e‖₁ (+ |w c_g|·‖u‖∞ for dutch traces), with ``trace_l1`` the caller's
        :meth:`applied_trace_l1`. None when the last step did not move θ itself. It lets a
        caller watch max|θ| without reading θ every step (the trainer's divergence check)."""
        if self._moved_by is None:
            return None
        scale, g_scale = self._moved_by
        bound = scale.abs() * trace_l1
        if g_scale is None:
            return bound
        u = self._buffers["u_prev"]  # the u of that step
        u_max = 1.0 if self.binary_inputs else u.abs().amax(-1)
        return bound + g_scale.squeeze(-1).abs() * u_max

    def _scratch(self, rows_only: bool = False) -> Tensor:
        """A work tensor reused between steps (not state: never saved or loaded): trace-shaped,
        or ``[runs, m]`` (one row of θ per run) with ``rows_only``."""
        trace = self._buffers["trace"]
        shape = (trace.shape[0], self.value_network.theta.shape[-1]) if rows_only else trace.shape
        key = "_row_work" if rows_only else "_work"
        work = self.__dict__.get(key)
        if (
            work is None
            or work.shape != shape
            or work.dtype != trace.dtype
            or work.device != trace.device
        ):
            work = self.__dict__[key] = trace.new_empty(shape)
        return work

    def out_of_bounds_share(self) -> Tensor:
        """Per run, the share of updates whose raw λ fell outside [0, 1] (the paper: 0.0058 %)."""
        return self.n_out_of_bounds.double() / self.n_updates.clamp_min(1).double()


def _report_fixed_lambda(step: ConjStep, spec: LambdaSpec) -> None:
    """A fixed λ is reported at every step, an episode's first included (where the kernel
    decays no e_{t-1} and used 0), so a run's mean logged λ is λ. Only the report changes."""
    step.lam = step.lam_raw = torch.full_like(step.lam, spec.lam)


def _logged(step: ConjStep) -> dict[str, Tensor]:
    """The per-run entries :meth:`TDConjLoss.forward` and :meth:`TDConjLoss.step` return."""
    return {
        "td_error": step.td_error,
        "lambda": step.lam,
        "lambda_raw": step.lam_raw,
        "lambda_clipped": step.out_of_bounds | step.degenerate,
    }


def _load_flat_gradient_state(
    module: TDConjLoss, state_dict, prefix, local_metadata, *_args
) -> None:
    """Load a state dict saved before the linear kernel: ``grad_prev`` ``[runs, P]`` becomes
    (u_{t-1}, a_{t-1}), and a bias network's ``[W | b]`` layout becomes θ's rows."""
    module._ones_prev = module._row_l1 = None  # found again from the loaded u_{t-1} and trace
    grad = state_dict.pop(prefix + "grad_prev", None)
    if grad is None:
        return
    net = module.value_network
    runs, actions, m, n = net.num_runs, net.num_actions, net.row_size, net.in_features

    def rows(flat: Tensor) -> Tensor:
        if not net.has_bias:
            return flat.view(runs, actions, m)
        return torch.cat(
            [flat[:, : actions * n].view(runs, actions, n), flat[:, actions * n :].unsqueeze(-1)],
            -1,
        )

    grad_rows = rows(grad)
    state_dict[prefix + "a_prev"] = grad_rows.abs().sum(-1).argmax(-1)
    state_dict[prefix + "u_prev"] = grad_rows[torch.arange(runs), state_dict[prefix + "a_prev"]]
    trace = state_dict.get(prefix + "trace")
    if trace is not None:
        state_dict[prefix + "trace"] = rows(trace).reshape(runs, -1)


def __getattr__(name: str):  # the old home of READINGS (docs/api.md named it), for one version
    if name == "READINGS":
        msg = "torch_homing.loss.READINGS moved to torch_homing.conj.READINGS"
        warnings.warn(msg, DeprecationWarning, stacklevel=2)
        return _READINGS
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
