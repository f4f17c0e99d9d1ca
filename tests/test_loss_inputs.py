"""TDConjLoss's input contract: unbatched steps, one-hot actions, missing keys named."""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict

from torch_homing import LinearQNetwork, TDConjLoss
from torch_homing.loss import MissingKeyError


def step(runs=2, n=5, action=None, next_action=None, drop=()):
    g = torch.Generator().manual_seed(0)
    td = TensorDict(
        {
            "features": torch.rand(runs, n, generator=g),
            "action": torch.tensor([0, 2][:runs]) if action is None else action,
            "next": {
                "features": torch.rand(runs, n, generator=g),
                "action": torch.tensor([1, 1][:runs]) if next_action is None else next_action,
                "reward": -torch.ones(runs, 1),
                "done": torch.zeros(runs, 1, dtype=torch.bool),
                "terminated": torch.zeros(runs, 1, dtype=torch.bool),
            },
        },
        batch_size=[runs],
    )
    for key in drop:
        del td[key]
    return td


def learn(td, runs=2, steps=3, **kw):
    torch.manual_seed(0)
    q = LinearQNetwork(5, 3, runs)
    q.weight.data.normal_()
    loss = TDConjLoss(q, **kw)
    outs = [loss(td) for _ in range(steps)]
    return q, loss, outs


def test_an_unbatched_step_is_one_run():
    batched = step(runs=1)
    unbatched = TensorDict(
        {
            "features": batched["features"][0],
            "action": batched["action"][0],
            "next": {k: v[0] for k, v in batched["next"].items()},
        },
        batch_size=[],
    )
    assert unbatched["features"].shape == (5,) and unbatched["action"].shape == ()
    _, _, a = learn(batched, runs=1)
    _, _, b = learn(unbatched, runs=1)
    for x, y in zip(a, b, strict=True):
        assert torch.equal(x["td_error"], y["td_error"]) and torch.equal(x["lambda"], y["lambda"])
    # the network answers an unbatched φ too (a TorchRL QValueActor on env.reset())
    q = LinearQNetwork(5, 3, 1)
    assert q(torch.rand(5)).shape == (3,)
    with pytest.raises(ValueError, match="features must have shape"):
        LinearQNetwork(5, 3, 2)(torch.rand(5))


def test_one_hot_actions_are_read_by_their_argmax():
    onehot = step(
        action=torch.tensor([[1, 0, 0], [0, 0, 1]], dtype=torch.bool),
        next_action=torch.tensor([[0, 1, 0], [0, 1, 0]]),
    )
    _, la, a = learn(step())
    _, lb, b = learn(onehot)
    for x, y in zip(a, b, strict=True):
        assert torch.equal(x["td_error"], y["td_error"]) and torch.equal(x["lambda"], y["lambda"])
    assert torch.equal(la.trace, lb.trace)


@pytest.mark.parametrize(
    "action",
    [
        torch.tensor([[1, 1, 0], [0, 0, 1]]),  # two actions at once
        torch.tensor([[0.5, 0.5, 0.0], [0.0, 0.0, 1.0]]),  # probabilities, not one-hot
        torch.tensor([[0, 1], [1, 0]]),  # two columns for three actions
    ],
)
def test_other_action_shapes_name_the_fix(action):
    with pytest.raises(ValueError, match="categorical_action_encoding=True"):
        learn(step(action=action), steps=1)


@pytest.mark.parametrize(
    "drop, key, fix",
    [
        ("features", "'features'", "set_keys(features="),
        ("action", "'action'", "set_keys(action="),
        (("next", "reward"), "('next', 'reward')", "set_keys(reward="),
        (("next", "done"), "('next', 'done')", "set_keys(done="),
        (("next", "terminated"), "('next', 'terminated')", "set_keys(terminated="),
        (("next", "features"), "('next', 'features')", "set_keys(features="),
    ],
)
def test_a_missing_key_names_the_key_and_the_set_keys_call(drop, key, fix):
    with pytest.raises(MissingKeyError) as info:
        learn(step(drop=[drop]), steps=1)
    message = str(info.value)
    assert key in message and fix in message and "NoneType" not in message


def test_a_missing_next_action_says_where_sarsa_gets_it():
    with pytest.raises(MissingKeyError, match=r"\('next', 'action'\).*collector does not write"):
        learn(step(drop=[("next", "action")]), steps=1)


def test_set_keys_maps_other_names():
    td = step()
    td.rename_key_("features", "observation")
    td.rename_key_(("next", "features"), ("next", "observation"))
    q = LinearQNetwork(5, 3, 2)
    loss = TDConjLoss(q)
    with pytest.raises(MissingKeyError, match="set_keys\\(features="):
        loss(td)
    loss.set_keys(features="observation")
    assert loss(td)["td_error"].shape == (2,)


def test_a_torchrl_gym_env_step_with_its_default_one_hot_actions():
    """GymEnv's own unbatched, one-hot steps go into the loss as they come."""
    from torchrl.envs import GymEnv
    from torchrl.modules import QValueActor

    env = GymEnv("MountainCar-v0")  # one-hot actions, unbatched [2] observations
    env.set_seed(0)
    q = LinearQNetwork(2, 3, 1)
    actor = QValueActor(q, in_keys=["observation"], spec=env.action_spec)
    loss = TDConjLoss(q)
    loss.set_keys(features="observation")
    td = env.step(actor(env.reset()))
    td["next", "action"] = actor(td["next"].clone())["action"]
    # with θ = 0 every action ties, and TorchRL's one-hot argmax marks all of them
    assert td["action"].tolist() == [1, 1, 1]
    with pytest.raises(ValueError, match="3 ones: every tied maximum.*categorical_action_enc"):
        loss(td)
    with torch.no_grad():
        q.weight.copy_(torch.tensor([[[0.0, 1.0], [1.0, 0.0], [-1.0, 0.0]]]))
    td = env.step(actor(env.reset()))
    td["next", "action"] = actor(td["next"].clone())["action"]
    assert td["action"].shape == (3,) and td["action"].sum() == 1
    assert td["observation"].shape == (2,)  # unbatched
    out = loss(td)
    expected = -1.0 + q(td["next", "observation"]).max() - q(td["observation"]).max()
    assert out["td_error"].shape == (1,)
    assert out["td_error"].item() == pytest.approx(expected.item())


# -- the boundary: every bad input is named, θ and the traces untouched ------------------------


def fresh(runs=2, **kw):
    q = LinearQNetwork(5, 3, runs)
    with torch.no_grad():
        q.weight.normal_(generator=torch.Generator().manual_seed(0))
    return q, TDConjLoss(q, form="hs", alpha=0.1, **kw)


@pytest.mark.parametrize(
    "weight, message",
    [
        (torch.tensor([0.5, float("nan")]), r"step_weight for runs \[1\] is \[nan\]"),
        (torch.tensor([-1.0, 0.5]), r"step_weight for runs \[0\] is \[-1.0\]"),
        (torch.ones(3), r"'step_weight' must hold one value per run \(2\), got shape \(3,\)"),
    ],
)
def test_a_bad_step_weight_is_named_and_moves_nothing(weight, message):
    q, loss = fresh()
    theta, trace = q.theta.detach().clone(), loss.trace.clone()
    td = step().to_dict()
    td["step_weight"] = weight
    td = TensorDict(td, batch_size=[])  # (a wrong shape cannot sit in a [runs] batch)
    with pytest.raises(ValueError, match=message):
        loss.step(td)
    assert torch.equal(q.theta, theta) and torch.equal(loss.trace, trace)


@pytest.mark.parametrize("alpha", [-0.1, 0.0, float("nan"), float("inf")])
def test_a_step_size_that_is_not_positive_and_finite_is_refused(alpha):
    with pytest.raises(ValueError, match=r"the step size must be a finite number > 0"):
        TDConjLoss(LinearQNetwork(5, 3, 2), alpha=alpha)


def test_a_runs_mismatch_names_both_counts():
    _, loss = fresh(runs=3)
    with pytest.raises(ValueError, match=r"the tensordict holds 2 runs .* the value network 3"):
        loss.step(step(runs=2))


def test_the_copies_warning_has_an_opt_out():
    import warnings

    td = step()
    td["features"] = td["features"][:1].expand(2, 5).clone()  # every run starts the same
    with pytest.warns(UserWarning, match="cop"):
        fresh()[1].step(td.clone())
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        fresh(check_copies=False)[1].step(td.clone())


def test_missing_key_error_is_public():
    import torch_homing

    assert torch_homing.MissingKeyError is MissingKeyError
