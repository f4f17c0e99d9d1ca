"""The batched classic-control envs (vector=native) against Gymnasium's own, step for step."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch
from gymnasium.vector import AutoresetMode, SyncVectorEnv

import torch_homing.envs  # noqa: F401  (registers the ids)
from tests.helpers import compose_config
from torch_homing.config import register_configs
from torch_homing.trainers import checkpoint, vector
from torch_homing.trainers.train import train

register_configs()

PAIRS = [
    ("torch_homing/MountainCar-v0", "MountainCar-v0", 200),
    ("torch_homing/Acrobot-v1", "Acrobot-v1", 500),
]


def batched(env_id: str, n: int, **kwargs) -> gym.vector.VectorEnv:
    return gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", **kwargs)


def reference(gym_id: str, n: int, limit: int) -> SyncVectorEnv:
    """What vector=sync builds: Gymnasium's envs in the trainer's wrappers."""
    factory = lambda: vector.Pausable(  # noqa: E731
        vector.ClassicState(gym.make(gym_id, max_episode_steps=limit, disable_env_checker=True))
    )
    return SyncVectorEnv([factory] * n, autoreset_mode=AutoresetMode.SAME_STEP)


def pumping(obs: np.ndarray, rng: np.random.Generator, acrobot: bool) -> np.ndarray:
    """Even envs push along the velocity (their episodes terminate), odd ones act at random
    (theirs are truncated)."""
    velocity = obs[:, 5] if acrobot else obs[:, 1]  # Acrobot: the second joint's
    push = np.where(velocity > 0, 2, 0)
    return np.where(np.arange(len(obs)) % 2 == 0, push, rng.integers(0, 3, len(obs)))


def assert_same_step(mine, theirs) -> None:
    for a, b in zip(mine[:4], theirs[:4], strict=True):
        np.testing.assert_array_equal(a, b)
        assert a.dtype == b.dtype
    info, ref = mine[4], theirs[4]
    assert set(info) == set(ref)
    if "_final_obs" in ref:
        np.testing.assert_array_equal(info["_final_obs"], ref["_final_obs"])
        np.testing.assert_array_equal(info["_final_info"], ref["_final_info"])
        for i in np.flatnonzero(ref["_final_obs"]):
            np.testing.assert_array_equal(info["final_obs"][i], ref["final_obs"][i])
        assert info["final_obs"][~ref["_final_obs"]].tolist() == [None] * (~ref["_final_obs"]).sum()


@pytest.mark.parametrize(("env_id", "gym_id", "limit"), PAIRS)
def test_batched_env_is_gymnasiums_bit_for_bit(env_id, gym_id, limit):
    """Same seeds, same actions: the same observations, rewards, ends, final observations and
    next episodes (the initial states come from the same generators), over terminations and
    truncations (a short limit, so that both happen)."""
    n, steps, short = 6, 700, 200  # Acrobot: shorter than its 500, so that both ends happen
    mine, ref = batched(env_id, n, max_episode_steps=short), reference(gym_id, n, short)
    obs, _ = mine.reset(seed=11)
    ref_obs, _ = ref.reset(seed=11)
    np.testing.assert_array_equal(obs, ref_obs)
    rng = np.random.default_rng(0)
    ends = {"terminated": 0, "truncated": 0}
    for _ in range(steps):
        actions = pumping(obs, rng, "Acrobot" in gym_id)
        out, ref_out = mine.step(actions), ref.step(actions)
        assert_same_step(out, ref_out)
        obs = out[0]
        ends["terminated"] += out[2].sum()
        ends["truncated"] += out[3].sum()
    assert ends["terminated"] > 3 and ends["truncated"] > 3, ends  # both ends were compared


@pytest.mark.parametrize(("env_id", "gym_id", "limit"), PAIRS)
def test_torch_backend_matches_to_float_tolerance(env_id, gym_id, limit):
    """The torch code path (what CUDA runs) on the CPU: Gymnasium's dynamics to rounding, from
    the same state each step (torch's sin/cos differ from libm's in the last bit)."""
    n = 8
    mine = batched(env_id, n, backend="torch")
    ref = batched(env_id, n)  # numpy: bit-exact with Gymnasium (the test above)
    mine.reset(seed=3)
    ref.reset(seed=3)
    rng = np.random.default_rng(1)
    for _ in range(150):
        actions = rng.integers(0, 3, n)
        out, ref_out = mine.step(actions), ref.step(actions)
        np.testing.assert_allclose(out[0], ref_out[0], rtol=1e-5, atol=1e-6)
        np.testing.assert_array_equal(out[2] | out[3], ref_out[2] | ref_out[3])
        mine.set_attr("sim_state", list(ref.get_attr("sim_state")))  # no chaotic drift


def test_registration_and_kwargs():
    envs = batched("torch_homing/MountainCar-v0", 3)
    assert envs.max_episode_steps == 200
    assert envs.metadata["autoreset_mode"] is AutoresetMode.SAME_STEP
    assert batched("torch_homing/Acrobot-v1", 2).max_episode_steps == 500
    assert isinstance(
        gym.make("torch_homing/MountainCar-v0").unwrapped, gym.envs.classic_control.MountainCarEnv
    )
    with pytest.raises(ValueError, match="takes no argument.*accepted are"):
        vector._make_native("torch_homing/MountainCar-v0", 2, {"gravity": 1.0})
    with pytest.raises(ValueError, match="has none: use one of torch_homing/Acrobot-v1"):
        vector._make_native("MountainCar-v0", 2, {})
    with pytest.raises(ValueError, match="needs same-step autoreset"):  # Gymnasium's own
        vector._make_native("CartPole-v1", 2, {})
    with pytest.raises(ValueError, match="actions must lie in 0..2"):
        envs.reset(seed=0)
        envs.step(np.array([0, 3, 1]))


def test_sim_state_round_trip_and_exchange_with_gymnasium():
    """sim_state continues the same episodes and the same next resets, and it is the layout of
    ClassicState: a vector=sync checkpoint resumes in the batched env."""
    n = 4
    ref = reference("Acrobot-v1", n, 500)
    ref.reset(seed=5)
    rng = np.random.default_rng(2)
    for _ in range(30):
        ref.step(rng.integers(0, 3, n))
    states = checkpoint.get_states(ref)
    mine = batched("torch_homing/Acrobot-v1", n)
    mine.reset(seed=123)
    checkpoint.set_states(mine, states)
    again = batched("torch_homing/Acrobot-v1", n)
    again.reset(seed=7)
    checkpoint.set_states(again, checkpoint.get_states(mine))
    for _ in range(500):  # past the time limit: the resets come from the restored generators
        actions = rng.integers(0, 3, n)
        theirs, out, out2 = ref.step(actions), mine.step(actions), again.step(actions)
        assert_same_step(out, theirs)
        assert_same_step(out2, theirs)


def test_paused_env_holds_still():
    envs = batched("torch_homing/MountainCar-v0", 3, max_episode_steps=5)
    obs, _ = envs.reset(seed=0)
    vector.pause(envs, np.array([False, True, False]))
    assert envs.get_attr("paused") == (False, True, False)
    for _ in range(12):
        out, reward, terminated, truncated, _ = envs.step(np.array([2, 2, 2]))
        assert np.array_equal(out[1], obs[1]) and reward[1] == 0.0
        assert not terminated[1] and not truncated[1]
        assert reward[0] == reward[2] == -1.0
    assert envs.get_attr("elapsed_steps")[1] == 0
    envs.reset()
    assert envs.get_attr("paused") == (False, False, False)


def config(*overrides):
    fast = [
        "runs=3",
        "episodes=3",
        "eval.episodes=3",
        "progress=false",
        "checkpoint_every=1",
        "logger=csv",
        "logger.plots=false",
    ]
    return compose_config(*fast, *overrides)


@pytest.mark.parametrize("env", ["mountaincar", "acrobot"])
def test_native_training_equals_sync_training(tmp_path, env):
    """homing-train env=... runs on the batched env by default, and gives the same θ, traces,
    episodes and evaluation as on Gymnasium's own envs (same dynamics, same seeds' starts)."""
    over = [f"env={env}", "algo=td_conj_hs", "env.kwargs.max_episode_steps=80"]
    assert config(*over).vector == "native"
    native = train(config(*over), tmp_path / "native")
    sync = train(config(*over, "vector=sync"), tmp_path / "sync")
    a = torch.load(tmp_path / "native" / "checkpoint.pt", weights_only=True)
    b = torch.load(tmp_path / "sync" / "checkpoint.pt", weights_only=True)
    assert torch.equal(a["q"]["theta"], b["q"]["theta"])
    assert torch.equal(a["loss"]["trace"], b["loss"]["trace"])

    def table(rows):  # repr: NaN (σ̂², not measured here) equals itself
        return repr([{k: v for k, v in r.items() if k != "wall_time"} for r in rows])

    assert len(a["rows"]) == 9 and table(a["rows"]) == table(b["rows"])
    assert native["evaluation"] == sync["evaluation"]
    assert native["total_steps"] == sync["total_steps"]


@pytest.mark.parametrize(
    "env,trace",
    # Acrobot's 20,736 tile features go through the binary-input kernel, whose ones of
    # u_{t-1} a resumed run finds again
    [("mountaincar", "accumulating"), ("acrobot", "dutch")],
)
def test_native_resume_is_exact(tmp_path, env, trace):
    over = [
        f"env={env}",
        "algo=td_conj_hs",
        f"algo.trace={trace}",
        "episodes=4",
        "env.kwargs.max_episode_steps=60",
    ]
    assert config(*over).env.features.binary_inputs == (env == "acrobot")
    full, part = tmp_path / "full", tmp_path / "part"
    train(config(*over), full)
    assert train(config(*over, "stop_after_episodes=2"), part)["status"] == "interrupted"
    train(config(*over, f"resume={part}"), part)
    a = torch.load(full / "checkpoint.pt", weights_only=True)
    b = torch.load(part / "checkpoint.pt", weights_only=True)
    assert torch.equal(a["q"]["theta"], b["q"]["theta"])
    assert torch.equal(a["loss"]["trace"], b["loss"]["trace"])
    assert a["q"]["theta"].abs().sum() > 0  # it learnt something


def test_binary_inputs_need_uncentred_tile_coding(tmp_path):
    from torch_homing.config import ConfigError

    with pytest.raises(ConfigError, match="feature_centering=false"):
        train(
            config("env=mountaincar", "env.features.binary_inputs=true", "feature_centering=true"),
            tmp_path,
        )


def test_the_old_name_of_binary_inputs_still_works_and_names_the_new_one(tmp_path):
    """env.features.sparse (0.2.0) moves to env.features.binary_inputs, with a warning; the
    new name is the one checked and recorded."""
    from torch_homing.config import ConfigError, upgrade_renamed_keys

    cfg = config("env=mountaincar", "env.features.sparse=true")
    with pytest.warns(FutureWarning, match=r"env.features.binary_inputs=true"):
        upgrade_renamed_keys(cfg)
    assert cfg.env.features.binary_inputs is True and cfg.env.features.sparse is None
    with pytest.raises(ConfigError, match="env.features.binary_inputs=true needs 0/1"):
        with pytest.warns(FutureWarning):
            train(
                config("env=mountaincar", "env.features.sparse=true", "feature_centering=true"),
                tmp_path,
            )


def test_docstring_examples_run():
    import doctest

    from torch_homing.envs import acrobot_batched, mountain_car_batched

    for module in (mountain_car_batched, acrobot_batched):
        result = doctest.testmod(module)
        assert result.attempted > 0 and result.failed == 0
