"""The device story: a CPU env with a CUDA learner. Runs where a GPU is present."""

from __future__ import annotations

import pytest
import torch
from torchrl.envs import GymEnv, TransformedEnv

from torch_homing import LinearQNetwork, TDConjLoss
from torch_homing.batched import independent_runs
from torch_homing.presets import classic_preset

pytestmark = pytest.mark.skipif(
    not torch.cuda.is_available(),
    reason="no CUDA device on this machine: the CPU env + CUDA learner test runs where one is",
)
RUNS = 4


def learner(device: str, n: int):
    q = LinearQNetwork(n, 2, num_runs=RUNS, init=50.0 / 8)
    loss = TDConjLoss(q, form="hs", trace="dutch", alpha=0.5 / 8).to(device)
    return q, loss


def test_loss_to_cuda_moves_theta_and_every_buffer():
    q, loss = learner("cuda", 10)
    assert q.theta.is_cuda and q.bias_input.is_cuda
    for name, buf in loss.named_buffers():
        assert buf.is_cuda, name


def test_a_cpu_env_drives_a_cuda_learner_like_a_cpu_one():
    """The same CartPole transitions (actions from the CPU learner) through a CPU learner and
    a CUDA one fed ``td.to("cuda")``: the same θ, to float32 rounding."""
    preset = classic_preset("cartpole")

    def make_env():
        env = GymEnv(preset.gym_id, categorical_action_encoding=True)
        return TransformedEnv(env, preset.features())

    env = independent_runs(make_env, RUNS, seed=0)
    n = env.observation_spec["features"].shape[-1]
    (q_cpu, cpu), (q_gpu, gpu) = learner("cpu", n), learner("cuda", n)
    td = env.reset()
    td["action"] = q_cpu(td["features"]).argmax(-1)
    for _ in range(60):
        td, root = env.step_and_maybe_reset(td)
        td["next", "action"] = q_cpu(td["next", "features"]).detach().argmax(-1)
        cpu.step(td)
        out = gpu.step(td.to("cuda"))
        assert out["td_error"].is_cuda
        done = td["next", "done"].reshape(RUNS)
        root["action"] = torch.where(done, q_cpu(root["features"]).argmax(-1), td["next", "action"])
        td = root
    env.close()
    torch.testing.assert_close(q_gpu.theta.cpu(), q_cpu.theta, rtol=1e-4, atol=1e-4)
    assert not torch.equal(q_cpu.theta, torch.full_like(q_cpu.theta, 50.0 / 8))
