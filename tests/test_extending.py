"""The recipes of docs/architecture.md ("Where a new thing goes") followed to the letter: a toy
λ form and a toy trace kind, added only where the page says, work on both ways in (flat
vectors and a linear Q's rows, dense and 0/1 inputs) and in the loss, and agree."""

from __future__ import annotations

from typing import get_args

import pytest
import torch

from torch_homing import LinearQNetwork, TDConjLoss, conj, traces
from torch_homing.loss import RowTransition
from torch_homing.support import Support, ones_of

RUNS, ACTIONS, FEATURES, STEPS = 3, 3, 12, 60
F64 = torch.float64


def _toy_ratio(delta, delta_prev, gamma, d):
    """A made-up form: λ = δ_t gᵀp / (γ δ_{t-1} gᵀg)."""
    return delta * d["gp"], gamma * delta_prev * d["gg"]


class Doubling:
    """A made-up kind: e_t = γλ_t e_{t-1} + 2 g_t (where g = 0 an entry only decays, as in
    every row but a_t: the one condition on a kind)."""

    true_online = False
    reads_row = False  # (e_{t-1}(a_t) before the decay: not needed)

    def row(self, decayed, row, u, gl, first, alpha, at):
        return decayed + 2.0 * u


@pytest.fixture
def toys(monkeypatch):
    """The documented steps: the form's dots and ratio, the kind's rule, nothing else."""
    monkeypatch.setitem(conj.FORMS, "toy", conj.Form(("gg", "gp"), _toy_ratio))
    monkeypatch.setitem(traces.TRACE_RULES, "doubling", Doubling())


def test_the_registries_name_the_choices_of_the_types():
    assert tuple(conj.FORMS) == get_args(conj.LambdaForm)
    assert tuple(traces.TRACE_RULES) == get_args(traces.TraceKind)
    assert tuple(conj.READINGS) == get_args(conj.Reading)


def _rows_state() -> dict:
    """The state :func:`conj.update_` reads and writes, as the loss keeps it."""
    zeros = torch.zeros(RUNS, dtype=F64)
    state = {"trace": torch.zeros(RUNS, ACTIONS * FEATURES, dtype=F64)}
    state |= {"u_prev": torch.zeros(RUNS, FEATURES, dtype=F64), "delta_prev": zeros.clone()}
    state |= {"a_prev": torch.zeros(RUNS, dtype=torch.long), "q_old": zeros.clone()}
    state |= {"has_prev": torch.zeros(RUNS, dtype=torch.bool)}
    for name in ("n_updates", "n_out_of_bounds", "n_degenerate"):
        state[name] = torch.zeros(RUNS, dtype=torch.long)
    return state


def _flat_g(u: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
    g = torch.zeros(RUNS, ACTIONS, u.shape[1], dtype=u.dtype)
    g[torch.arange(RUNS), action] = u
    return g.view(RUNS, -1)


@pytest.mark.parametrize("binary", [False, True])
@pytest.mark.parametrize("form,kind", [("toy", "doubling"), ("toy", "dutch"), ("hs", "doubling")])
def test_a_new_form_and_kind_run_both_ways_in_and_agree(toys, form, kind, binary):
    gen = torch.Generator().manual_seed(5)
    rule = conj.Rule(conj.LambdaSpec(form=form, gamma=0.9), kind)
    state, flat_trace = _rows_state(), torch.zeros(RUNS, ACTIONS * FEATURES, dtype=F64)
    rows, prev, lam_seen = torch.arange(RUNS), None, 0.0
    for t in range(STEPS):
        if binary:
            idx = torch.stack([torch.randperm(FEATURES, generator=gen)[:4] for _ in range(RUNS)])
            u = torch.zeros(RUNS, FEATURES, dtype=F64).scatter_(-1, idx, 1.0)
        else:
            u = torch.rand(RUNS, FEATURES, generator=gen, dtype=F64)
        action = torch.randint(ACTIONS, (RUNS,), generator=gen)
        delta = torch.randn(RUNS, generator=gen, dtype=F64)
        first = torch.full((RUNS,), t == 0) | (torch.rand(RUNS, generator=gen) < 0.1)
        prev = (delta, u, action) if prev is None else prev
        alpha = torch.full((RUNS,), 0.05, dtype=F64)
        flat = conj.conj_trace_step(
            rule.spec, delta, _flat_g(u, action), prev[0], _flat_g(prev[1], prev[2]),
            flat_trace, first, kind, alpha,
        )  # fmt: skip
        state["has_prev"] = ~first
        at = Support(rows, action, u, ones_of(u) if binary else None)
        zero = torch.zeros(RUNS, dtype=F64)
        step = conj.update_(rule, state, at, conj.TD(delta, zero, zero, ~first), alpha)
        torch.testing.assert_close(step.lam, flat.lam, rtol=1e-12, atol=1e-12)
        flat_trace = flat.trace
        torch.testing.assert_close(state["trace"], flat_trace, rtol=1e-10, atol=1e-12)
        prev, lam_seen = (delta, u, action), lam_seen + float(flat.lam.abs().sum())
    assert lam_seen > 0 and state["trace"].abs().sum() > 0  # λ_t was not always 0


@torch.no_grad()
def test_the_loss_takes_the_new_form_and_kind(toys):
    q = LinearQNetwork(FEATURES, ACTIONS, RUNS, dtype=F64)
    loss = TDConjLoss(q, form="toy", trace="doubling", gamma=0.9, alpha=0.1)
    gen = torch.Generator().manual_seed(2)
    for _ in range(5):
        u = q.net_input(torch.rand(RUNS, FEATURES, generator=gen, dtype=F64))
        action = torch.randint(ACTIONS, (RUNS,), generator=gen)
        never = torch.zeros(RUNS, dtype=torch.bool)
        x = RowTransition(
            u, action, -torch.ones(RUNS, dtype=F64), never, never, q.values(u), action
        )
        step = loss.step_(x, torch.full((RUNS,), 0.1, dtype=F64))
    assert bool((step.lam != 0).any()) and q.theta.abs().sum() > 0


def test_an_unknown_form_or_kind_names_the_registered_ones():
    with pytest.raises(ValueError, match="form must be one of hs, fr, pr, hs_true_gradient, fixed"):
        conj.LambdaSpec(form="toy")
    with pytest.raises(ValueError, match="trace must be one of accumulating, replacing, dutch"):
        traces.trace_rule("doubling")
