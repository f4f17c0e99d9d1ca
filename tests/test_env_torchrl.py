"""The homing env through TorchRL: GymEnv specs, info entries, batched (serial and parallel)."""

from __future__ import annotations

import pytest
from torchrl.envs.utils import check_env_specs

from torch_homing.envs.torchrl_env import make_torchrl_env

SMALL = {"camera_width": 32, "camera_height": 24}


def test_gymenv_passes_check_env_specs():
    env = make_torchrl_env(**SMALL)
    check_env_specs(env)
    td = env.rollout(4)
    assert td["next", "features"].shape == (4, 774)
    assert td["next", "image"].shape == (4, 24, 32, 3)
    assert td["next", "reactive"].dtype.is_floating_point is False
    assert td["next", "pose"].shape == (4, 3)
    env.close()


@pytest.mark.parametrize("parallel", [False, True])
def test_batched_env_passes_check_env_specs(parallel: bool):
    env = make_torchrl_env(num_envs=2, parallel=parallel, **SMALL)
    try:
        check_env_specs(env)
        td = env.rollout(3)
        assert td.batch_size == (2, 3)
        assert td["next", "nrb"].shape == (2, 3, 1)
        assert td["next", "positional_error"].shape == (2, 3)
    finally:
        env.close()


def test_a_seeded_torchrl_env_reproduces_after_sigma2_adapted():
    import torch

    env = make_torchrl_env(max_episode_steps=3, **SMALL)
    check_env_specs(env, seed=0)

    def seeded_rollout():
        env.set_seed(0)  # TorchRL's seed is a seeded reset of the Gymnasium env
        torch.manual_seed(0)  # the random actions of rollout()
        return env.rollout(3, auto_reset=False, tensordict=env.reset())

    first = seeded_rollout()
    sigma2 = env._env.unwrapped.feature_state["sigma2"]
    env.rollout(5, break_when_any_done=False)  # unseeded resets after episodes: σ̂² adapts
    assert env._env.unwrapped.feature_state["sigma2"] != sigma2
    again = seeded_rollout()
    assert (first == again).all()
    env.close()
