"""Sarsa-conj(0) on MountainCar-v0 under a TorchRL ``Collector``: QValueActor + EGreedyModule.

    python examples/collector_mountaincar.py --episodes 30 --form fr --epsilon 0.0

The collector plays; :class:`~torch_homing.collect.SarsaActor` gives each frame Sarsa's a'
(its ``pair`` is the collector's postproc); TDConjLoss learns from each frame in time order.
S&B's settings: 8 tilings of 8x8 tiles, α = 0.5/8, γ = 1, greedy (ε = 0: the zero initial Q is
optimistic, which explores). With ε = 0 and ``frames_per_batch=1`` this is, number for number,
``homing-train env=mountaincar runs=1`` (tests/test_collect.py checks it on CartPole).
"""

from __future__ import annotations

import argparse

import torch
from tensordict.nn import TensorDictSequential
from torchrl.collectors import Collector
from torchrl.envs import GymEnv, SerialEnv, TransformedEnv
from torchrl.modules import EGreedyModule, QValueActor

from torch_homing import LinearQNetwork, TDConjLoss
from torch_homing.collect import SarsaActor, time_steps
from torch_homing.transforms import TileCoding


def make_env(max_steps: int) -> TransformedEnv:
    env = GymEnv("MountainCar-v0", categorical_action_encoding=True, max_episode_steps=max_steps)
    space = env.observation_spec["observation"].space
    return TransformedEnv(env, TileCoding(space.low, space.high, n_tilings=8, tiles=8))


def main(
    episodes: int = 10,
    form: str = "fr",
    epsilon: float = 0.0,
    frames_per_batch: int = 1,
    max_steps: int = 1000,
    seed: int = 0,
) -> list[int]:
    torch.manual_seed(seed)
    env = SerialEnv(1, lambda: make_env(max_steps))  # env batch [1] = one run of the learner
    spec = env.action_spec_unbatched
    alpha = 0.5 / 8
    q = LinearQNetwork(env.observation_spec["features"].shape[-1], num_actions=3, num_runs=1)
    actor = SarsaActor(
        TensorDictSequential(
            QValueActor(q, in_keys=["features"], spec=spec),
            EGreedyModule(spec, eps_init=epsilon, eps_end=epsilon),
        )
    )
    loss = TDConjLoss(q, form=form, lam=0.9, gamma=1.0)
    optim = torch.optim.SGD(q.parameters(), lr=alpha)
    collector = Collector(
        env,
        actor,
        frames_per_batch=frames_per_batch,
        total_frames=-1,
        postproc=actor.pair,
        auto_register_policy_transforms=False,
    )
    collector.reset(seed=seed)

    steps_per_episode, steps = [], 0
    for batch in collector:
        for td in time_steps(batch):  # one TD-conj step per frame, in time order
            out = loss(td)
            optim.zero_grad()
            out["loss_td"].backward()
            optim.step()
            steps += 1
            if td["next", "done"].item():
                steps_per_episode.append(steps)
                reached = "reached the flag" if td["next", "terminated"].item() else "truncated"
                print(f"episode {len(steps_per_episode)}: {steps} steps ({reached})")
                steps = 0
                if len(steps_per_episode) == episodes:
                    break
        if len(steps_per_episode) == episodes:
            break
    collector.shutdown()
    return steps_per_episode


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument("--form", default="fr", help="hs | fr | pr | fixed (Sarsa(0.9))")
    parser.add_argument("--epsilon", type=float, default=0.0, help="EGreedyModule's ε")
    parser.add_argument("--frames-per-batch", type=int, default=1)
    parser.add_argument("--max-steps", type=int, default=1000, help="the TimeLimit (truncation)")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    main(args.episodes, args.form, args.epsilon, args.frames_per_batch, args.max_steps, args.seed)
