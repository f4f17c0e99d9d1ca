"""Where training episodes start (``env.kwargs.start``): the training pose, the whole room, a mix
of both, and a curriculum that spreads the starts as episodes home."""

from __future__ import annotations

import numpy as np
import pytest

import torch_homing.envs  # noqa: F401  (headless GL)
from torch_homing.envs import geometry as geo
from torch_homing.envs import routes
from torch_homing.envs.khepera_homing_v0 import KheperaHomingEnv

from .test_routes import NEAR_HOME, SIGMA2


@pytest.fixture(scope="module")
def table():
    env = KheperaHomingEnv(sigma2_freeze_after=0)
    env.feature_state = {**env.feature_state, "sigma2": SIGMA2}
    yield routes.plan_routes(env, bounds=NEAR_HOME)  # the quick tests' part of the room
    env.close()


def curriculum_env(table, **kwargs) -> KheperaHomingEnv:
    env = KheperaHomingEnv(start="curriculum", sigma2_freeze_after=0, **kwargs)
    env.curriculum_routes = table
    return env


def test_mix_draws_both_starts_in_its_share():
    env = KheperaHomingEnv(start="mix", start_mix=0.5)
    env.reset(seed=3)
    at_train = []
    for _ in range(24):
        _, info = env.reset()
        at_train.append(np.allclose(info["pose"][:2], geo.START_POSE[:2], atol=1e-6))
    env.close()
    assert 4 <= sum(at_train) <= 20, sum(at_train)


def test_curriculum_starts_within_its_limit_and_grows_when_an_episode_homes(table):
    env = curriculum_env(table, curriculum_steps=25, curriculum_growth=10)
    env.reset(seed=0)
    for _ in range(6):
        _, info = env.reset()
        assert table.steps_home(info["pose"]) <= 25 + 3  # (moved within its lattice cell)
        assert not info["home_at_perspective"]
    assert env.curriculum_limit == 25
    env.step(0)
    env._homed = True  # as step() records when NRB reaches ψ_upper
    env.reset()
    assert env.curriculum_limit == 35
    env.step(0)  # an episode that does not home leaves the limit
    env.reset()
    assert env.curriculum_limit == 35
    env.close()


def test_curriculum_limit_travels_in_sim_state(table):
    a, b = curriculum_env(table), curriculum_env(table)
    a.reset(seed=1)
    a.curriculum_limit = 70.0
    b.sim_state = a.sim_state
    assert b.curriculum_limit == 70.0
    pose_a, pose_b = a.reset()[1]["pose"], b.reset()[1]["pose"]
    np.testing.assert_allclose(pose_a, pose_b)
    a.close(), b.close()


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"start": "anywhere"}, "start"),
        ({"start": "mix", "start_mix": 1.5}, "start_mix"),
        ({"start": "curriculum", "curriculum_steps": 0}, "curriculum_steps"),
    ],
)
def test_bad_start_settings_are_named(kwargs, message):
    with pytest.raises(ValueError, match=message):
        KheperaHomingEnv(**kwargs)
