"""Shortest routes as ground truth (envs/routes.py): against the env's own motion, IR layer and
termination, and against the scripted route from the training start."""

from __future__ import annotations

import math

import numpy as np
import pytest

import torch_homing.envs  # noqa: F401  (headless GL)
from torch_homing.envs import geometry as geo
from torch_homing.envs import routes
from torch_homing.envs.khepera_homing_v0 import KheperaHomingEnv

#: the part of the room south of home that the quick tests plan in
NEAR_HOME = np.array([[0.10, 0.50], [-0.15, 0.34]])
#: σ̂² after a few episodes (docs/env.md's calibration): plans and drives use the same
SIGMA2 = 4.92e-3


@pytest.fixture(scope="module")
def env():
    e = KheperaHomingEnv(sigma2_freeze_after=0)
    e.feature_state = {**e.feature_state, "sigma2": SIGMA2}
    yield e
    e.close()


@pytest.fixture(scope="module")
def near_home(env):
    return routes.plan_routes(env, bounds=NEAR_HOME)


def drive(env, policy, pose, max_steps):
    """Steps until the env terminates from ``pose`` (None: it did not), and the reactive steps."""
    obs, info = env.reset(options={"pose": pose})
    reactive = 0
    for t in range(1, max_steps + 1):
        obs, _, terminated, _, info = env.step(policy(obs, info))
        reactive += bool(info["reactive"])
        if terminated:
            return t, reactive
    return None, reactive


def test_motion_is_the_documented_step(env):
    m = routes.motion_primitives(env)
    np.testing.assert_allclose(m[:, 0], 0.0075, atol=2e-5)  # 7.5 mm forward every action
    np.testing.assert_allclose(np.degrees(m[:, 2]), [4.3, -4.3, 0.0], atol=0.01)


def test_ir_model_agrees_with_the_env(env):
    rng = np.random.default_rng(0)
    poses, fires_env = [], []
    while len(poses) < 150:  # poses close to walls and furniture, where the layer may fire
        x, y = rng.uniform(-0.55, 0.55), rng.uniform(-0.48, 0.48)
        c = geo.clearance(env.obstacles, np.array([[x, y]]))[0]
        if not geo.ROBOT_RADIUS + 0.002 < c < 0.09:
            continue
        pose = (x, y, rng.uniform(-math.pi, math.pi))
        env.reset(options={"pose": pose})
        poses.append(pose)
        fires_env.append(env.reactive_action(env.ir_ranges()) is not None)
    fires = routes.ir_fires(env, np.array(poses))
    assert 20 < sum(fires_env) < 130  # both kinds of pose were drawn
    assert np.mean(fires == np.array(fires_env)) >= 0.98


def test_planned_steps_are_what_the_env_takes(env, near_home):
    policy = routes.PlannerPolicy(near_home)
    for pose in [(0.30, -0.05, math.pi / 2), (0.20, 0.0, 0.3), (0.40, -0.10, 2.5)]:
        planned = near_home.steps_home(pose)
        straight = math.dist(pose[:2], geo.HOME_POSE[:2]) / 0.0075
        assert planned >= straight - 6  # home is a zone of a few cm around the stored views
        taken, reactive = drive(env, policy, pose, 200)
        assert taken is not None and reactive == 0
        assert abs(taken - planned) <= 3, (pose, planned, taken)


def test_first_moves_point_home(near_home):
    route = near_home.route((0.30, -0.05, math.pi / 2), 13)
    step = route[-1, :2] - route[0, :2]
    assert len(route) == 14 and abs(math.degrees(math.atan2(step[1], step[0])) - 90) < 10


def test_tables_are_cached(env, near_home):
    again = routes.plan_routes(env, bounds=NEAR_HOME)
    np.testing.assert_array_equal(again.cost, near_home.cost)
    assert list(routes.cache_dir().glob("*.npz"))


@pytest.mark.slow
def test_shortest_route_from_the_training_start_beats_the_scripted_one(env):
    """The scripted driver takes 162 steps along the designated route (docs/env.md); the
    shortest route (144.6) is no longer, and driving the planner's actions gets home in about
    its count. The whole room at 5 mm (a 1 cm lattice misses the env's small ψ 0.997 home
    zone): under a minute on a quiet core, then cached."""
    table = routes.plan_routes(env)
    planned = table.steps_home(geo.START_POSE)
    assert 120 < planned <= 162
    taken, reactive = drive(env, routes.PlannerPolicy(table), geo.START_POSE, 250)
    assert taken is not None and reactive == 0
    assert abs(taken - planned) <= 5, (planned, taken)
