"""The recipes of docs/architecture.md ("Where a new thing goes") followed to the letter: a toy
λ form and a toy trace kind, added only where the page says, work on both ways in (flat
vectors and a linear Q's rows, dense and 0/1 inputs) and in the loss, and agree."""

from __future__ import annotations

from typing import get_args

import pytest
import torch

from torch_homing import LinearQNetwork, TDConjLoss, conj
from torch_homing.binary_inputs import RowOnes, ones_of

RUNS, ACTIONS, FEATURES, STEPS = 3, 3, 12, 60


def _toy_ratio(delta, delta_prev, gamma, d):
    """A made-up form: λ = δ_t gᵀp / (γ δ_{t-1} gᵀg)."""
    return delta * d["gp"], gamma * delta_prev * d["gg"]


class Halving:
    """A made-up kind: e_t = ½ γλ_t e_{t-1} + g_t."""

    needs_alpha = False
    true_online = False

    def flat(self, trace_prev, grad, gl, alpha):
        return 0.5 * gl * trace_prev + grad

    def rows_(self, r):
        conj._decay_(r.trace, 0.5 * r.gl, r.first)
        r.trace.index_put_((r.rows, r.action), r.u, accumulate=True)

    def ones_(self, r, at: RowOnes):
        conj._decay_(r.trace, 0.5 * r.gl, r.first)
        before = at.row_values(r.trace)
        at.row_add_(r.trace, at.dot_values(r.u))
        return before


@pytest.fixture
def toys(monkeypatch):
    """The documented steps: the form's dots and ratio, the kind's rule, nothing else."""
    monkeypatch.setitem(conj.LAMBDA_DOTS, "toy", ("gg", "gp"))
    monkeypatch.setitem(conj.LAMBDA_RATIOS, "toy", _toy_ratio)
    monkeypatch.setitem(conj.TRACE_RULES, "halving", Halving())


def test_the_registries_name_the_choices_of_the_types():
    assert tuple(conj.LAMBDA_DOTS) == get_args(conj.LambdaForm)
    assert set(conj.LAMBDA_RATIOS) | {"fixed"} == set(conj.LAMBDA_FORMS)
    assert tuple(conj.TRACE_RULES) == get_args(conj.TraceKind)


def _flat_g(u: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
    g = torch.zeros(RUNS, ACTIONS, u.shape[1], dtype=u.dtype)
    g[torch.arange(RUNS), action] = u
    return g.view(RUNS, -1)


@pytest.mark.parametrize("binary", [False, True])
@pytest.mark.parametrize("form,kind", [("toy", "halving"), ("toy", "dutch"), ("hs", "halving")])
def test_a_new_form_and_kind_run_both_ways_in_and_agree(toys, form, kind, binary):
    gen = torch.Generator().manual_seed(5)
    spec = conj.LambdaSpec(form=form, gamma=0.9)
    rows_trace = torch.zeros(RUNS, ACTIONS, FEATURES, dtype=torch.float64)
    flat_trace = torch.zeros(RUNS, ACTIONS * FEATURES, dtype=torch.float64)
    prev, lam_seen = None, 0.0
    for t in range(STEPS):
        if binary:
            idx = torch.stack([torch.randperm(FEATURES, generator=gen)[:4] for _ in range(RUNS)])
            u = torch.zeros(RUNS, FEATURES, dtype=torch.float64).scatter_(-1, idx, 1.0)
        else:
            u = torch.rand(RUNS, FEATURES, generator=gen, dtype=torch.float64)
        action = torch.randint(ACTIONS, (RUNS,), generator=gen)
        delta = torch.randn(RUNS, generator=gen, dtype=torch.float64)
        first = torch.full((RUNS,), t == 0) | (torch.rand(RUNS, generator=gen) < 0.1)
        if prev is None:
            prev = (delta, u, action)
        alpha = torch.full((RUNS,), 0.05, dtype=torch.float64)
        flat = conj.conj_trace_step(
            spec,
            delta,
            _flat_g(u, action),
            prev[0],
            _flat_g(prev[1], prev[2]),
            flat_trace,
            first,
            kind,
            alpha,
        )
        ones = ones_of(u) if binary else None
        ones_prev = ones_of(prev[1]) if binary else None
        prev_step = conj.Previous(prev[0], prev[1], prev[2], ones_prev)
        rows = conj.linear_conj_step_(
            spec, delta, u, action, prev_step, rows_trace, first, kind, alpha, ones=ones
        )
        torch.testing.assert_close(rows.lam, flat.lam, rtol=1e-12, atol=1e-12)
        flat_trace = flat.trace
        torch.testing.assert_close(rows_trace.view(RUNS, -1), flat_trace, rtol=1e-10, atol=1e-12)
        prev, lam_seen = (delta, u, action), lam_seen + float(flat.lam.abs().sum())
    assert lam_seen > 0 and rows_trace.abs().sum() > 0  # λ_t was not always 0


@torch.no_grad()
def test_the_loss_takes_the_new_form_and_kind(toys):
    q = LinearQNetwork(FEATURES, ACTIONS, RUNS, dtype=torch.float64)
    loss = TDConjLoss(q, form="toy", trace="halving", gamma=0.9, alpha=0.1)
    gen = torch.Generator().manual_seed(2)
    for _ in range(5):
        u = q.net_input(torch.rand(RUNS, FEATURES, generator=gen, dtype=torch.float64))
        action = torch.randint(ACTIONS, (RUNS,), generator=gen)
        step = loss.step_(
            u,
            action,
            -torch.ones(RUNS, dtype=torch.float64),
            torch.zeros(RUNS, dtype=torch.bool),
            torch.zeros(RUNS, dtype=torch.bool),
            q.values(u),
            action,
            torch.full((RUNS,), 0.1, dtype=torch.float64),
        )
    assert bool((step.lam != 0).any()) and q.theta.abs().sum() > 0


def test_an_unknown_form_or_kind_names_the_registered_ones():
    with pytest.raises(ValueError, match="form must be one of hs, fr, pr, hs_true_gradient, fixed"):
        conj.LambdaSpec(form="toy")
    with pytest.raises(ValueError, match="trace must be one of accumulating, replacing, dutch"):
        conj.trace_rule("halving")
