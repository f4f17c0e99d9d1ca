"""Sarsa-conj(0), 8 independent runs under a TorchRL ``Collector``: CartPole-v1 or Acrobot-v1.

    python examples/batched_collector.py --env cartpole --runs 8 --episodes 30
    python examples/batched_collector.py --env acrobot --runs 8 --episodes 20

The collector plays all runs at once (an env of batch ``[runs]``, each sub-env seeded apart by
``independent_runs``; the collector resets it unseeded); ``QValueActor`` + ``EGreedyModule``
act, :class:`~torch_homing.collect.SarsaActor` adds Sarsa's a' to each frame, and
``loss.step`` learns from each frame in time order, θ in place. ``frames_per_batch=runs`` is
one step of every run per batch, so each batch is learnt from before the next is gathered
(on-policy). Features, α, ε and the time limit: ``classic_preset``, as ``homing-train
env=<env>``. ``--q0`` starts every Q(s, a) at q0 (``LinearQNetwork(init=q0 / n_tilings)``).
"""

from __future__ import annotations

import torch
from batched_loop import OPTIMISTIC_Q0, cli, count_steps, make_env, print_curve
from tensordict.nn import TensorDictSequential
from torchrl.collectors import Collector
from torchrl.modules import EGreedyModule, QValueActor

from torch_homing import LinearQNetwork, TDConjLoss
from torch_homing.batched import independent_runs
from torch_homing.collect import SarsaActor, time_steps
from torch_homing.presets import classic_preset


def main(
    env_name: str = "cartpole",
    runs: int = 8,
    episodes: int = 30,
    form: str = "hs",
    q0: float | None = None,
    seed: int = 0,
    max_steps: int | None = None,
) -> list[list[int]]:
    """Steps of each run's first ``episodes`` episodes, ``[runs][episodes]``."""
    torch.manual_seed(seed)
    preset = classic_preset(env_name)
    q0 = OPTIMISTIC_Q0.get(env_name, 0.0) if q0 is None else q0
    env = independent_runs(lambda: make_env(preset, max_steps), runs, seed)
    spec = env.action_spec_unbatched  # the policy modules take the per-env spec
    n_tilings = preset.env.features.n_tilings
    q = LinearQNetwork(
        env.observation_spec["features"].shape[-1], int(spec.n), num_runs=runs, init=q0 / n_tilings
    )
    eps = preset.epsilon
    actor = SarsaActor(
        TensorDictSequential(
            QValueActor(q, in_keys=["features"], spec=spec),
            EGreedyModule(spec, eps_init=eps, eps_end=eps),
        )
    )
    # products over the ones of u only where the config asks for it (Acrobot's 20,736 tiles)
    loss = TDConjLoss(
        q, form=form, alpha=preset.alpha, binary_inputs=preset.env.features.binary_inputs
    )
    collector = Collector(
        env,
        actor,
        frames_per_batch=runs,
        total_frames=-1,
        postproc=actor.pair,
        auto_register_policy_transforms=False,
    )

    lengths: list[list[int]] = [[] for _ in range(runs)]
    printed = 0  # episodes of the curve printed so far
    steps, frames = torch.zeros(runs, dtype=torch.long), 0
    for batch in collector:
        for td in time_steps(batch):  # one step of every run, [runs]
            if frames == 0:  # the runs' first observations
                starts = [[round(x, 3) for x in row] for row in td["observation"].tolist()]
                print("first observations:", starts)
            frames += 1
            loss.step(td)
            done = td["next", "done"].reshape(runs)
            count_steps(lengths, steps, done)
            printed = print_curve(lengths, printed, episodes)
        if min(map(len, lengths)) >= episodes:
            break
    collector.shutdown()
    return lengths


if __name__ == "__main__":
    cli(main, __doc__)
