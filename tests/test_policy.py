"""The ½ Gibbs + ½ ε-greedy policy and the per-episode schedules (SPEC §3)."""

from __future__ import annotations

import pytest
import torch

from torch_homing.policy import GibbsEpsilonGreedy, decay_schedule


def test_schedule_matches_table_1():
    episodes = 500
    # α_ep = α_0 (n_0 + 1)/(n_0 + ep), n_0 = 0.75·EP
    assert float(decay_schedule(2e-6, 0.75 * episodes, 1)) == pytest.approx(2e-6)
    assert float(decay_schedule(2e-6, 375, 500)) == pytest.approx(2e-6 * 376 / 875)
    eps = decay_schedule(0.5, 250, torch.arange(1, 501))
    assert float(eps[0]) == pytest.approx(0.5) and (eps.diff() < 0).all()
    with pytest.raises(ValueError, match="counted from 1"):
        decay_schedule(0.5, 250, 0)


def test_probabilities_are_half_gibbs_half_epsilon_greedy():
    q = torch.tensor([[1.0, 3.0, 2.0]])
    policy = GibbsEpsilonGreedy(tau=1.0)
    p = policy.probabilities(q, torch.tensor([0.3]))
    gibbs = torch.softmax(q, -1)
    eps_greedy = torch.tensor([[0.1, 0.8, 0.1]])
    torch.testing.assert_close(p, 0.5 * gibbs + 0.5 * eps_greedy)
    torch.testing.assert_close(p.sum(-1), torch.ones(1))


def test_gibbs_is_stable_for_huge_values():
    p = GibbsEpsilonGreedy().probabilities(torch.tensor([[1e6, -1e6, 0.0]]), torch.tensor([0.0]))
    assert torch.isfinite(p).all() and p[0, 0] == pytest.approx(1.0)


def test_epsilon_greedy_only_and_sampling_frequencies():
    policy = GibbsEpsilonGreedy(gibbs_weight=0.0, seed=1)
    q = torch.tensor([[0.0, 1.0, 0.0]]).expand(20_000, 3)
    action, explored = policy(q, torch.full((20_000,), 0.3))
    share = torch.bincount(action, minlength=3).double() / 20_000
    torch.testing.assert_close(
        share, torch.tensor([0.1, 0.8, 0.1], dtype=torch.float64), atol=0.015, rtol=0
    )
    assert explored.double().mean().item() == pytest.approx(0.2, abs=0.015)


def test_seeded_policy_reproduces_and_rng_state_round_trips():
    q = torch.randn(5, 3)
    a = GibbsEpsilonGreedy(seed=7)
    b = GibbsEpsilonGreedy(seed=7)
    assert torch.equal(a(q, torch.full((5,), 0.5))[0], b(q, torch.full((5,), 0.5))[0])
    state = a.get_rng_state()
    first = a(q, torch.full((5,), 0.5))[0]
    a.set_rng_state(state)
    assert torch.equal(a(q, torch.full((5,), 0.5))[0], first)


def test_bad_policy_settings():
    with pytest.raises(ValueError, match="tau must be > 0"):
        GibbsEpsilonGreedy(tau=0)
    with pytest.raises(ValueError, match="gibbs_weight"):
        GibbsEpsilonGreedy(gibbs_weight=1.5)


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
@pytest.mark.parametrize("runs", [1, 32])
def test_sampling_draws_what_torch_multinomial_draws(runs, dtype):
    """The policy's exponential race gives multinomial's actions and leaves its generator in
    the same state, so every logged run is the one multinomial made (zero-probability actions
    included: ε = 0 without Gibbs)."""
    for gibbs_weight, eps in ((0.5, 0.3), (0.0, 0.0), (0.0, 0.2)):
        policy = GibbsEpsilonGreedy(gibbs_weight=gibbs_weight, seed=3)
        reference = torch.Generator().manual_seed(3)
        data = torch.Generator().manual_seed(0)
        epsilon = torch.full((runs,), eps, dtype=dtype)
        for _ in range(300):
            q = torch.randn(runs, 3, generator=data, dtype=dtype)
            probs = policy.probabilities(q, epsilon)
            expected = torch.multinomial(probs, 1, generator=reference).squeeze(-1)
            action, explored = policy(q, epsilon)
            assert torch.equal(action, expected)
            assert torch.equal(explored, expected != q.argmax(-1))
        assert torch.equal(policy.get_rng_state(), reference.get_state())


@pytest.mark.parametrize("gibbs_weight", [0.0, 0.5])
def test_ties_are_broken_at_random_from_the_policy_generator(gibbs_weight):
    """Tied greedy actions share the ε-greedy part's 1 − ε equally, so with θ = 0 every action
    is as likely; a tied action counts as greedy, not explored."""
    policy = GibbsEpsilonGreedy(gibbs_weight=gibbs_weight, seed=4)
    q = torch.tensor([[2.0, 2.0, 0.0]]).expand(30_000, 3)
    p = policy.probabilities(q, torch.zeros(30_000))
    assert p[0, 0] == pytest.approx(p[0, 1]) and p[0].sum().item() == pytest.approx(1.0)
    action, explored = policy(q, torch.zeros(30_000))
    share = torch.bincount(action, minlength=3).double() / 30_000
    assert share[0].item() == pytest.approx(p[0, 0].item(), abs=0.01)
    assert share[1].item() == pytest.approx(p[0, 1].item(), abs=0.01)
    assert not explored[action < 2].any() and explored[action == 2].all()
    flat = GibbsEpsilonGreedy(gibbs_weight=0.0, seed=5)(torch.zeros(30_000, 3), torch.zeros(30_000))
    share = torch.bincount(flat[0], minlength=3).double() / 30_000
    torch.testing.assert_close(
        share, torch.full((3,), 1 / 3, dtype=torch.float64), atol=0.01, rtol=0
    )
    assert not flat[1].any()


def test_ties_first_takes_the_first_tied_maximum_as_qvalueactor():
    policy = GibbsEpsilonGreedy(gibbs_weight=0.0, seed=0, ties="first")
    action, explored = policy(torch.zeros(500, 3), torch.zeros(500))
    assert (action == 0).all() and not explored.any()
    with pytest.raises(ValueError, match="ties must be"):
        GibbsEpsilonGreedy(ties="last")


def test_each_run_draws_from_its_own_stream_whoever_shares_its_batch():
    """run_seeds: a run's actions are the same alone or beside others, and a run left out of
    ``draws`` does not use its stream up."""
    q = torch.zeros(3, 3)
    batch = GibbsEpsilonGreedy(gibbs_weight=0.0, seed=2, run_seeds=[5, 6, 7])
    alone = GibbsEpsilonGreedy(gibbs_weight=0.0, seed=2, run_seeds=[6])
    skip = torch.tensor([True, True, False])
    for t in range(150):  # past a block of draws
        a = batch(q, torch.zeros(3), skip if t % 3 else None)[0]
        assert a[1] == alone(q[:1], torch.zeros(1))[0][0]
    state = batch.get_rng_state()
    first = batch(q, torch.zeros(3))[0]
    batch.set_rng_state(state)
    assert torch.equal(batch(q, torch.zeros(3))[0], first)
