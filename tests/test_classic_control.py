"""Classic control in the homing trainer: configs, homing-only measures skipped, exact resume."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest
import torch

from tests.helpers import compose_config
from tests.helpers import episode_rows as rows
from torch_homing.config import register_configs
from torch_homing.trainers import checkpoint, vector
from torch_homing.trainers.train import train

register_configs()

FAST = [
    "runs=2",
    "episodes=3",
    "eval.episodes=2",
    "progress=false",
    "checkpoint_every=1",
    "logger=csv",
    "logger.plots=false",
    "env.kwargs.max_episode_steps=60",
]


def config(*overrides):
    return compose_config(*FAST, *overrides)


def test_mountaincar_trains_with_the_homing_trainer(tmp_path):
    results = train(config("env=mountaincar", "algo=td_conj_fr"), tmp_path)
    assert results["status"] == "finished"
    table = rows(tmp_path)
    assert len(table) == 6
    for column in ("positional_rms", "vectorial_rms", "reactive_share", "sigma2"):
        assert column not in table[0]  # homing-only measures are skipped, not faked
    assert all(1 <= int(r["steps"]) <= 60 and float(r["sum_abs_dtheta"]) > 0 for r in table)
    ev = json.loads((tmp_path / "eval.json").read_text())
    assert set(ev) == {"train_start"} and ev["train_start"]["episodes"] == 2
    ckpt = torch.load(tmp_path / "checkpoint.pt", weights_only=True)
    assert ckpt["q"]["theta"].shape == (2, 3, 8 * 81)  # 8 tilings of (8 + 1)² tiles, 3 actions


@pytest.mark.parametrize("trace", ["accumulating", "dutch"])
def test_mountaincar_resume_is_exact(tmp_path, trace):
    over = ["env=mountaincar", "algo=td_conj_hs", f"algo.trace={trace}", "episodes=4"]
    full, part = tmp_path / "full", tmp_path / "part"
    train(config(*over), full)
    first = train(config(*over, "stop_after_episodes=2"), part)
    assert first["status"] == "interrupted"
    train(config(*over, f"resume={part}"), part)
    a = torch.load(full / "checkpoint.pt", weights_only=True)
    b = torch.load(part / "checkpoint.pt", weights_only=True)
    assert torch.equal(a["q"]["theta"], b["q"]["theta"])
    assert torch.equal(a["loss"]["trace"], b["loss"]["trace"])
    drop = ("wall_time",)
    strip = [{k: v for k, v in r.items() if k not in drop} for r in rows(full)]
    again = [{k: v for k, v in r.items() if k not in drop} for r in rows(part)]
    assert sorted(strip, key=str) == sorted(again, key=str)


def test_classic_state_round_trip_continues_the_same_episode():
    env = vector.ClassicState(gym.make("CartPole-v1", disable_env_checker=True))
    env.reset(seed=3)
    for _ in range(5):
        env.step(1)
    saved = checkpoint._to_safe(env.sim_state)
    after = [env.step(a)[0] for a in (0, 0, 1)]
    elapsed = env.get_wrapper_attr("_elapsed_steps")
    other = vector.ClassicState(gym.make("CartPole-v1", disable_env_checker=True))
    other.reset(seed=99)
    other.sim_state = saved
    assert [other.step(a)[0].tolist() for a in (0, 0, 1)] == [o.tolist() for o in after]
    assert other.get_wrapper_attr("_elapsed_steps") == elapsed == 8
    # the random generator came along too: the next resets match
    assert np.array_equal(env.reset()[0], other.reset()[0])


def test_cartpole_config_trains(tmp_path):
    results = train(config("env=cartpole", "algo=sarsa_lambda", "episodes=2"), tmp_path)
    assert results["status"] == "finished" and len(rows(tmp_path)) == 4


def test_bad_feature_settings_are_clear_errors(tmp_path):
    with pytest.raises(ValueError, match="not all finite: set env.features.low"):
        train(config("env=cartpole", "env.features.low=null", "env.features.high=null"), tmp_path)
    with pytest.raises(
        ValueError, match="env.features.kind='fourier': must be one of none, tile_coding, rbf"
    ):
        train(config("env=mountaincar", "env.features.kind=fourier"), tmp_path)
    with pytest.raises(ValueError, match="algo.trace='dutchy': must be one of accumulating"):
        train(config("env=mountaincar", "algo.trace=dutchy"), tmp_path)


def test_rbf_features_from_the_config(tmp_path):
    over = ["env=mountaincar", "env.features.kind=rbf", "env.features.centers=[4,3]", "episodes=1"]
    train(config(*over), tmp_path)
    ckpt = torch.load(tmp_path / "checkpoint.pt", weights_only=True)
    assert ckpt["q"]["theta"].shape == (2, 3, 12)
