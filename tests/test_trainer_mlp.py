"""``homing-train q=mlp``: a neural Q in the trainer (CartPole's raw observation and the homing
world's features), with checkpoints, exact resume, evaluation of one run, and the settings a
neural Q cannot take refused by name."""

from __future__ import annotations

import pytest
import torch

from tests.helpers import compose_config
from tests.helpers import episode_rows as rows
from torch_homing.config import ConfigError, validate
from torch_homing.trainers.train import train

FAST = [
    "q=mlp",
    "q.hidden=[8,8]",
    "runs=2",
    "episodes=4",
    "eval.episodes=2",
    "progress=false",
    "checkpoint_every=1",
    "logger=csv",
    "logger.plots=false",
]
CARTPOLE = ["env=cartpole", "env.features.kind=none", "env.kwargs.max_episode_steps=60"]


def config(*overrides):
    return compose_config(*FAST, *overrides)


@pytest.mark.parametrize("bound", ["none", "obgd"])
def test_cartpole_with_an_mlp_resumes_exactly(tmp_path, bound):
    over = [*CARTPOLE, "alpha0=0.05", f"algo.step_bound={bound}"]
    full, part = tmp_path / "full", tmp_path / "part"
    done = train(config(*over), full)
    assert done["status"] == "finished" and done["evaluation"]["train_start"]["episodes"] == 2
    assert train(config(*over, "stop_after_episodes=2"), part)["status"] == "interrupted"
    train(config(*over, f"resume={part}"), part)
    a = torch.load(full / "checkpoint.pt", weights_only=True)
    b = torch.load(part / "checkpoint.pt", weights_only=True)
    assert a["q"]["p0"].shape == (2, 8, 4)  # two runs' first layers: 4 inputs → 8 units
    for key in a["q"]:
        assert torch.equal(a["q"][key], b["q"][key]), key
    assert torch.equal(a["loss"]["trace"], b["loss"]["trace"])
    start = torch.load(full / "checkpoint.pt", weights_only=True)["q"]["p0"]
    assert not torch.equal(start[0], start[1])  # the runs' networks start apart
    strip = [{k: v for k, v in r.items() if k != "wall_time"} for r in rows(full)]
    again = [{k: v for k, v in r.items() if k != "wall_time"} for r in rows(part)]
    assert sorted(strip, key=str) == sorted(again, key=str)


def test_the_homing_world_learns_with_an_mlp_over_its_features(tmp_path, capsys):
    over = ["preset=quick", "episodes=2", "env.kwargs.max_episode_steps=30"]
    over += ["eval.kidnap_step=null"]
    results = train(config(*over, "eval.random_starts=false"), tmp_path)
    assert results["status"] == "finished"
    ckpt = torch.load(tmp_path / "checkpoint.pt", weights_only=True)
    assert ckpt["q"]["p0"].shape[:2] == (2, 8)
    assert all(float(r["sum_abs_dtheta"]) > 0 for r in rows(tmp_path))
    # homing-catchment on a neural Q's job: its world serves any policy, its runs one by one
    from torch_homing.trainers import catchment as cm

    grid = [str(tmp_path), "--spacing", "0.3", "--headings", "1", "--max-steps", "10"]
    grid += ["--region", "-0.6", "0.6", "-0.6", "0.6"]
    assert cm.main([*grid, "--policy", "snapshot"]) == 0  # the default --theta mean: its σ̂²
    assert (tmp_path / "catchment-snapshot" / "catchment.csv").is_file()
    assert cm.main([*grid, "--theta", "run", "--run", "1"]) == 0
    assert (tmp_path / "catchment-run1" / "catchment.csv").is_file()
    assert cm.main(grid) == 2  # the agent's mean θ: refused by name
    assert "mean θ is no network's" in capsys.readouterr().err


@pytest.mark.parametrize(
    "override, named",
    [
        ("eval.theta=mean", "eval.theta=mean needs q=linear"),
        ("feature_centering=true", "feature_centering=true needs q=linear"),
        ("algo.reading=paper", "algo.reading=paper needs q=linear"),
        ("q.hidden=[]", "q.hidden=[]"),
        ("q.kind=mpl", "q.kind"),
    ],
)
def test_what_a_neural_q_cannot_take_is_refused_by_name(override, named):
    with pytest.raises(ConfigError, match=named.replace("[", r"\[").replace("]", r"\]")):
        validate(config(*CARTPOLE, override))


def test_a_step_bound_with_the_dutch_trace_is_refused_before_training(tmp_path):
    with pytest.raises(ValueError, match="dutch trace is built with α"):
        train(config(*CARTPOLE, "algo.trace=dutch", "algo.step_bound=obgd"), tmp_path)
