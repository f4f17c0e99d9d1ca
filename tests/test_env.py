"""KheperaHoming-v0: spaces, reward cases, episode end, reactive layer, seeding, σ̂², checkers."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import torch_homing.envs  # noqa: F401  (registers the env)
from torch_homing.envs import geometry as geo
from torch_homing.envs.khepera_homing_v0 import KheperaHomingEnv

SMALL = {"camera_width": 32, "camera_height": 24}
OPERATING_SIGMA2 = 5e-3  # σ̂² after a few random episodes (docs/env.md)


@pytest.fixture(scope="module")
def env():
    e = KheperaHomingEnv(**SMALL)
    yield e
    e.close()


def test_gym_make_and_spaces():
    e = gym.make("torch_homing/KheperaHoming-v0")
    obs, info = e.reset(seed=0)
    assert e.action_space == gym.spaces.Discrete(3)
    assert e.observation_space["image"].shape == (60, 80, 3)
    assert e.observation_space["features"].shape == (774,)
    assert e.observation_space.contains(obs)
    obs, r, term, trunc, info = e.step(2)
    assert e.observation_space.contains(obs)
    for k in (
        "pose",
        "reactive",
        "nrb_per_view",
        "positional_error",
        "vectorial_error",
        "home_at_perspective",
        "is_success",
    ):
        assert k in info
    assert info["nrb_per_view"].shape == (3,)
    assert float(obs["nrb"][0]) == pytest.approx(float(info["nrb_per_view"].max()), abs=1e-6)
    e.close()


def test_home_not_visible_from_training_start(env):
    obs, info = env.reset(seed=0)
    np.testing.assert_allclose(info["pose"], geo.START_POSE[:2] + (-math.pi,), atol=1e-9)
    assert float(obs["nrb"][0]) < env.psi_lower
    assert info["positional_error"] == pytest.approx(0.0, abs=1e-9)


def _two_steps(**kw):
    e = KheperaHomingEnv(**SMALL, **kw)
    hx, hy, hyaw = e.home_pose()
    obs0, _ = e.reset(options={"pose": (hx, hy - 0.06, hyaw)})
    obs1, r, *_ = e.step(2)
    e.close()
    return float(obs0["nrb"][0]), float(obs1["nrb"][0]), r


def test_reward_cases():
    # both NRB >= psi_lower: -1 + (NRB_t - NRB_{t-1}) + NRB_t
    n0, n1, r = _two_steps(psi_lower=0.0)
    assert n1 > n0  # driving towards home
    assert r == pytest.approx(-1 + (n1 - n0) + n1, abs=1e-6)
    # neither: cost only
    _, _, r = _two_steps(psi_lower=0.9999, psi_upper=0.9999)
    assert r == -1.0
    # only NRB_t above psi_lower (NRB_{t-1} below): still cost only
    _, _, r = _two_steps(psi_lower=(n0 + n1) / 2)
    assert r == -1.0


def test_termination_at_home():
    e = KheperaHomingEnv(**SMALL)
    st = e.feature_state
    st["sigma2"] = OPERATING_SIGMA2
    e.feature_state = st
    hx, hy, hyaw = e.home_pose()
    e.reset(options={"pose": (hx, hy - 0.0075, hyaw)})  # one Go_Forward step short of home
    obs, r, term, trunc, info = e.step(2)
    assert term and not trunc and info["is_success"] and info["home_at_perspective"]
    assert float(obs["nrb"][0]) >= e.psi_upper
    assert math.hypot(info["pose"][0] - hx, info["pose"][1] - hy) < 0.005
    # the same step taken 20 cm away from home does not terminate
    e.reset(options={"pose": (hx, hy - 0.2, hyaw)})
    _, _, term, _, info = e.step(2)
    assert not term and not info["is_success"]
    e.close()


def test_truncation_is_not_termination():
    assert gym.spec("torch_homing/KheperaHoming-v0").max_episode_steps == 1000
    e = gym.make("torch_homing/KheperaHoming-v0", max_episode_steps=4, **SMALL)
    e.reset(seed=0)
    flags = [e.step(2)[2:4] for _ in range(4)]
    assert flags == [(False, False)] * 3 + [(False, True)]  # the TimeLimit's truncation
    e.close()
    bare = KheperaHomingEnv(**SMALL)  # the env itself counts no time limit
    bare.reset(seed=0)
    assert not any(bare.step(2)[3] for _ in range(5))
    bare.close()


def test_reactive_layer_overrides_near_walls():
    e = KheperaHomingEnv(**SMALL)
    x_wall = geo.ARENA_BOUNDS[0][0]
    e.reset(options={"pose": (x_wall + 0.06, 0.0, math.pi)})  # facing the west wall, 2.5 cm
    _, _, _, _, info = e.step(2)
    assert info["reactive"] and info["action"] in (3, 4)
    # the override turns the robot away instead of driving it forward into the wall
    assert info["pose"][0] == pytest.approx(x_wall + 0.06, abs=1e-3)
    assert abs(geo.wrap_angle(info["pose"][2] - math.pi)) > math.radians(5)
    # without it the robot drives on and the wall stops it (physical contact)
    e2 = KheperaHomingEnv(**SMALL, reactive=False)
    e2.reset(options={"pose": (x_wall + 0.06, 0.0, math.pi)})
    for _ in range(10):
        _, _, _, _, info = e2.step(2)
        assert not info["reactive"]
    assert info["pose"][0] - x_wall == pytest.approx(0.035, abs=0.003)  # body radius
    e.close()
    e2.close()


def test_far_from_walls_the_policy_acts(env):
    env.reset(seed=0)
    for a in (0, 1, 2):
        _, _, _, _, info = env.step(a)
        assert not info["reactive"] and info["action"] == a


def test_turn_and_speed_per_step(env):
    env.reset(options={"pose": (0.0, -0.3, 0.0)})
    env.step(2)
    p0 = env.pose()
    _, _, _, _, info = env.step(2)
    assert np.hypot(*(info["pose"][:2] - p0[:2])) == pytest.approx(0.0075, rel=0.02)
    _, _, _, _, info = env.step(0)
    assert math.degrees(info["pose"][2] - p0[2]) == pytest.approx(4.3, abs=0.3)


def _trajectory(seed: int, actions):
    e = KheperaHomingEnv(**SMALL, start="random")
    obs, info = e.reset(seed=seed)
    out = [(obs["image"].copy(), obs["features"].copy(), info["pose"].copy())]
    for a in actions:
        obs, r, *_, info = e.step(a)
        out.append((obs["image"].copy(), obs["features"].copy(), info["pose"].copy()))
    e.close()
    return out


def test_seeding_is_reproducible():
    actions = [0, 2, 2, 1, 2, 0]
    a, b, c = _trajectory(7, actions), _trajectory(7, actions), _trajectory(8, actions)
    for (ia, fa, pa), (ib, fb, pb) in zip(a, b, strict=True):
        np.testing.assert_array_equal(ia, ib)
        np.testing.assert_array_equal(fa, fb)
        np.testing.assert_array_equal(pa, pb)
    assert not np.allclose(a[0][2], c[0][2])


def test_random_starts_are_free_and_not_home():
    e = KheperaHomingEnv(**SMALL, start="random")
    for s in range(5):
        obs, info = e.reset(seed=s)
        assert float(obs["nrb"][0]) < e.psi_lower
        assert not e.reactive_action(e.ir_ranges())
    e.close()


def test_kidnapping_moves_the_robot():
    e = KheperaHomingEnv(**SMALL, kidnap_step=2)
    e.reset(seed=3)
    poses = []
    for _ in range(4):
        *_, info = e.step(2)
        poses.append((info["pose"].copy(), bool(info["kidnapped"])))
    assert [k for _, k in poses] == [False, False, True, False]
    assert np.hypot(*(poses[2][0][:2] - poses[1][0][:2])) > 0.02
    e.close()


def test_sigma2_updates_at_reset_after_an_episode_and_freezes():
    e = KheperaHomingEnv(**SMALL)
    s0 = float(e.features.sigma2)
    e.reset(seed=0)
    e.reset(seed=0)  # no step: no episode, no update
    assert float(e.features.sigma2) == s0 and e.feature_state["episodes"] == 0
    for _ in range(5):
        e.step(2)
    e.reset()
    st = e.feature_state
    # the last seeded reset's view + 5 steps made σ̂² (a seeded reset starts the statistics
    # afresh); the new reset view is already counted for the next one
    assert st["episodes"] == 1 and st["dh2_count"] == 7
    assert st["sigma2"] != s0 and st["sigma2"] > 0
    f = KheperaHomingEnv(**SMALL, sigma2_freeze_after=0)
    f.reset(seed=0)
    for _ in range(5):
        f.step(2)
    f.reset()
    assert float(f.features.sigma2) == s0
    e.close()
    f.close()


def test_vector_env_calls():
    venv = gym.vector.SyncVectorEnv([lambda: KheperaHomingEnv(**SMALL) for _ in range(2)])
    venv.reset(seed=0)
    states = venv.call("feature_state")
    assert len(states) == 2 and all("sigma2" in s for s in states)
    venv.set_attr("feature_state", {**states[0], "sigma2": 1e-3})  # one state for all
    assert all(s["sigma2"] == 1e-3 for s in venv.call("feature_state"))
    routes = venv.call("route")
    assert routes[0].shape[1] == 2 and np.allclose(routes[0][0], geo.START_POSE[:2])
    assert np.allclose(routes[0][-1], geo.HOME_POSE[:2])
    venv.close()


def test_a_seeded_reset_reproduces_after_sigma2_adapted():
    from gymnasium.utils.env_checker import data_equivalence

    e = KheperaHomingEnv(**SMALL)
    initial = e.feature_state

    def episode(seed):
        first = e.reset(seed=seed)[0]
        return first, [e.step(a)[0] for a in (2, 0, 2, 1)]

    a = episode(3)
    e.reset()  # unseeded: the episode updates σ̂²
    adapted = e.feature_state
    assert adapted["sigma2"] != initial["sigma2"] and adapted["episodes"] == 1
    e.step(2)
    assert data_equivalence(episode(3), a)  # back to the initial σ̂², the same episode
    e.feature_state = adapted  # a state set is what later seeded resets restore
    b = episode(3)
    assert e.feature_state["sigma2"] == adapted["sigma2"]
    assert not data_equivalence(b, a) and data_equivalence(episode(3), b)
    f = KheperaHomingEnv(**SMALL)
    f.sim_state = e.sim_state  # the restore target travels with the env state (resume)
    f.reset()
    assert f.feature_state["episodes"] == adapted["episodes"] + 1
    assert data_equivalence(f.reset(seed=3)[0], b[0])
    e.close()
    f.close()


def test_gymnasium_env_checker_passes_the_default_env():
    from gymnasium.utils.env_checker import check_env

    env = gym.make("torch_homing/KheperaHoming-v0")  # σ̂² adapts: a seeded reset restores it
    check_env(env.unwrapped)
    env.close()
    e = KheperaHomingEnv(**SMALL, render_mode="rgb_array", render_width=64, render_height=56)
    check_env(e, skip_render_check=False)
    img = e.render()
    assert img.shape == (56, 64, 3) and img.dtype == np.uint8 and img.std() > 5
    e.close()


def test_positional_and_vectorial_error():
    route = geo.optimal_route()
    assert geo.positional_error(route, np.array([0.0, -0.15])) == pytest.approx(0.05, abs=1e-9)
    # moving east on the lane: aligned; moving north there: 90 deg off
    assert geo.vectorial_error(route, [0.0, -0.1], [-0.01, -0.1], 0.0) == pytest.approx(0.0)
    assert geo.vectorial_error(route, [0.0, -0.1], [0.0, -0.11], 0.0) == pytest.approx(math.pi / 2)
    # turning in place: the heading stands for the movement
    assert geo.vectorial_error(route, [0.0, -0.1], [0.0, -0.1], math.pi) == pytest.approx(math.pi)


def test_a_restored_env_truncates_where_the_saved_one_would():
    """The TimeLimit's count travels with sim_state (vector.TimeLimitState), mid-episode too;
    a state saved when the env counted its own limit gives its step counter to the TimeLimit."""
    from omegaconf import OmegaConf

    from torch_homing.trainers import checkpoint, vector

    env_cfg = OmegaConf.create(
        {"id": "torch_homing/KheperaHoming-v0", "kwargs": {**SMALL, "max_episode_steps": 5}}
    )
    saved, restored, old = (vector.make(env_cfg, 1, "sync") for _ in range(3))
    try:
        for envs, seed in ((saved, 0), (restored, 1), (old, 1)):
            envs.reset(seed=seed)
        for _ in range(3):
            saved.step(np.array([2]))
        states = checkpoint.get_states(saved)
        checkpoint.set_states(restored, states)
        checkpoint.set_states(old, [states[0]["env"]])  # the layout before TimeLimitState
        truncated = [
            [bool(e.step(np.array([2]))[3][0]) for e in (saved, restored, old)] for _ in range(2)
        ]
        assert truncated == [[False] * 3, [True] * 3]
    finally:
        for envs in (saved, restored, old):
            envs.close()


def test_strip_features_are_each_strips_rbf_against_the_same_strip_of_every_view():
    """feature_strips=S: the paper's RBF (eq. 41–47) per vertical strip, checked against the
    torch histogram path on each strip; the strips' histograms average to the whole view's,
    and the NRB (reward, episode end) is the whole view's, as with S = 1."""
    import torch

    strips, shape = 4, {"camera_width": 32, "camera_height": 24}
    e = KheperaHomingEnv(**shape, feature_strips=strips)
    plain = KheperaHomingEnv(**shape)
    obs, _ = e.reset(seed=0)
    ref, _ = plain.reset(seed=0)
    rbf, m, b = e.features, e.n_views, e.features.n_bins
    assert obs["features"].shape == (m * strips * 3 * b,) and e.n_features == strips * 774
    assert obs["nrb"] == ref["nrb"]
    image = obs["image"]
    phi = obs["features"].reshape(m, strips, 3, b)
    for s in range(strips):
        cols = slice(8 * s, 8 * (s + 1))
        hist = rbf.histograms(torch.from_numpy(image[:, cols].copy()))
        stored = rbf.histograms(torch.from_numpy(e.stored_views[:, :, cols].copy()))
        want = torch.exp(-((hist - stored) ** 2) / (2 * rbf.sigma2)).numpy()
        np.testing.assert_allclose(phi[:, s], want, rtol=1e-6, atol=1e-30)
    whole = rbf.histogram_numpy(image)
    np.testing.assert_allclose(rbf.strip_histograms_numpy(image, strips).mean(0), whole)
    for _ in range(5):  # the same episode: reward and its end come from the whole view
        a, b_ = e.step(2), plain.step(2)
        assert a[1:3] == b_[1:3] and a[0]["nrb"] == b_[0]["nrb"]
    e.close()
    plain.close()


def test_strip_features_pass_both_env_checkers():
    from gymnasium.utils.env_checker import check_env
    from torchrl.envs.utils import check_env_specs

    from torch_homing.envs.torchrl_env import make_torchrl_env

    e = KheperaHomingEnv(**SMALL, feature_strips=3)
    check_env(e)
    e.close()
    env = make_torchrl_env(**SMALL, feature_strips=3)
    check_env_specs(env)
    assert env.rollout(3)["next", "features"].shape == (3, 3 * 774)
    env.close()


@pytest.mark.parametrize("strips", [0, 33, 2.5])
def test_a_bad_number_of_strips_is_named(strips):
    with pytest.raises(ValueError, match=f"feature_strips={strips!r}: must be an integer from 1"):
        KheperaHomingEnv(**SMALL, feature_strips=strips)
