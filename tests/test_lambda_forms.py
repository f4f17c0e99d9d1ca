"""The λ forms of eq. 54 on flat vectors: hand-computed steps, the bounds (eq. 61/62), the
degenerate denominators, and λ_t finite and bounded for any input."""

from __future__ import annotations

import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from torch_homing import LambdaSpec, LinearQNetwork, TDConjLoss, conj_trace_step
from torch_homing.conj import bound_lambda, raw_lambda


def test_forms_on_a_hand_computed_step():
    g_prev = torch.tensor([[1.0, 0.0]])
    g = torch.tensor([[1.0, 1.0]])
    e_prev = torch.tensor([[2.0, 0.0]])
    d_prev, d = torch.tensor([1.0]), torch.tensor([2.0])
    # D = 2*(1,1) - 1*(1,0) = (1, 2);  Dᵀg = 3;  Dᵀe = 2;  ‖g‖² = 2;  ‖g_prev‖² = 1
    expected = {"hs": 3 / 2, "fr": 2 * 2 / (1 * 1), "pr": 3 / 1, "hs_true_gradient": -3 / 2}
    for form, value in expected.items():
        lam, degenerate = raw_lambda(LambdaSpec(form=form), d, d_prev, g, g_prev, e_prev)
        assert lam.item() == pytest.approx(value) and not degenerate.item()
    # γ divides every form
    lam, _ = raw_lambda(LambdaSpec(form="hs", gamma=0.5), d, d_prev, g, g_prev, e_prev)
    assert lam.item() == pytest.approx(3.0)


@pytest.mark.parametrize("gamma", [1.0, 0.9])
def test_hs_lambda_settles_at_one_over_two_gamma_while_the_gradient_repeats(gamma):
    """While g_t stays the same (consecutive camera frames nearly alike, one action repeated),
    D ∝ g and hs's λ_t = ‖g‖² / (γ gᵀe_{t-1}) whatever the δ's; the trace then settles at
    e = 2g and λ_t at 1/(2γ). This is why TD-conj hs's mean λ_t is about 0.5 in the homing world
    (0.52 in docs/results.md), a property of the form, not of the task."""
    spec = LambdaSpec(form="hs", gamma=gamma)
    g = torch.tensor([[0.3, -1.2, 0.7]], dtype=torch.float64)
    deltas = [-1.0, 0.4, -2.5, 3.0, -0.2, 1.7, -0.9, 0.05, 2.2, -1.4, 0.8, -3.1]
    trace, delta_prev = torch.zeros_like(g), torch.zeros(1, dtype=torch.float64)
    lams = []
    for t, d in enumerate(deltas):
        step = conj_trace_step(
            spec,
            torch.tensor([d], dtype=torch.float64),
            g,
            delta_prev,
            g,
            trace,
            torch.tensor([t == 0]),
        )
        trace, delta_prev = step.trace, torch.tensor([d], dtype=torch.float64)
        lams.append(step.lam.item())
    assert lams[0] == 0.0 and lams[1] == pytest.approx(min(1.0, 1 / gamma))  # e_0 = g
    assert lams[-1] == pytest.approx(1 / (2 * gamma), rel=1e-6)
    assert torch.allclose(trace, 2 * g, rtol=1e-6)
    if gamma == 1.0:  # exactly from the second step on
        assert lams[2:] == pytest.approx([0.5] * (len(deltas) - 2))


def test_bounds_rules():
    raw = torch.tensor([-0.5, 0.3, 1.7])
    assert bound_lambda(LambdaSpec(bounds="clip"), raw).tolist() == pytest.approx([0, 0.3, 1])
    assert bound_lambda(LambdaSpec(bounds="xi", xi=0.05), raw).tolist() == pytest.approx(
        [0, 0.3, 0.95]
    )
    assert bound_lambda(LambdaSpec(bounds="none"), raw).tolist() == pytest.approx(raw.tolist())


def test_degenerate_denominators_give_zero_lambda_and_are_counted():
    g = torch.tensor([[1.0, 0.0], [0.0, 0.0]])
    ones, zero = torch.ones(2), torch.zeros(2)
    # δ_{t-1} = 0 zeroes the fr and pr denominators (and the all-zero gradient row everywhere)
    for form in ("fr", "pr"):
        lam, degenerate = raw_lambda(LambdaSpec(form=form), ones, zero, g, g, g)
        assert lam.tolist() == [0.0, 0.0] and degenerate.all()
    # δ_t g_t = δ_{t-1} g_{t-1} gives D = 0, so Dᵀe_{t-1} = 0 for hs
    lam, degenerate = raw_lambda(LambdaSpec(form="hs"), ones, ones, g, g, g)
    assert lam.tolist() == [0.0, 0.0] and degenerate.all()
    # a non-finite denominator is degenerate too
    big = torch.tensor([[3e38, 3e38]])
    lam, degenerate = raw_lambda(LambdaSpec(form="fr"), torch.ones(1), torch.ones(1), big, big, big)
    assert lam.tolist() == [0.0] and degenerate.all()


finite = st.floats(allow_nan=False, allow_infinity=False, width=32)


adversarial = st.one_of(
    st.just(0.0),
    st.just(1e-38),
    st.just(-1e-38),
    st.just(1e30),
    st.just(-1e30),
    finite,
    st.floats(min_value=-1e-6, max_value=1e-6),
)


@settings(max_examples=300, deadline=None)
@given(
    form=st.sampled_from(["hs", "fr", "pr", "hs_true_gradient"]),
    bounds=st.sampled_from(["clip", "xi"]),
    d=adversarial,
    d_prev=adversarial,
    g=st.lists(adversarial, min_size=3, max_size=3),
    g_prev=st.lists(adversarial, min_size=3, max_size=3),
    e_prev=st.lists(adversarial, min_size=3, max_size=3),
    same_grad=st.booleans(),
)
def test_lambda_is_finite_and_bounded(form, bounds, d, d_prev, g, g_prev, e_prev, same_grad):
    g = torch.tensor([g])
    g_prev = g.clone() if same_grad else torch.tensor([g_prev])
    step = conj_trace_step(
        LambdaSpec(form=form, bounds=bounds),
        torch.tensor([d]),
        g,
        torch.tensor([d_prev]),
        g_prev,
        torch.tensor([e_prev]),
        first=torch.tensor([False]),
    )
    assert torch.isfinite(step.lam).all()
    assert 0.0 <= step.lam.item() <= 1.0
    assert torch.isfinite(step.lam_raw).all()


def test_first_step_starts_the_trace_from_the_gradient_even_after_nan():
    g = torch.tensor([[0.5, 2.0]])
    step = conj_trace_step(
        LambdaSpec(form="fixed", lam=0.9),
        torch.ones(1),
        g,
        torch.ones(1),
        g,
        torch.full((1, 2), float("nan")),
        first=torch.tensor([True]),
    )
    assert step.trace.tolist() == g.tolist() and step.lam.item() == 0.0


def test_unknown_form_and_bounds_are_clear_errors():
    with pytest.raises(ValueError, match="unknown λ form 'bogus'.*hs, fr, pr"):
        LambdaSpec(form="bogus")
    with pytest.raises(ValueError, match="unknown λ bound rule"):
        LambdaSpec(bounds="cap")
    with pytest.raises(ValueError, match="fixed λ must lie in"):
        LambdaSpec(form="fixed", lam=1.5)
    net = LinearQNetwork(4, 3)
    with pytest.raises(ValueError, match="unknown λ form"):
        TDConjLoss(net, form="hestenes")
