"""Sarsa-conj(0), 8 independent runs in one plain TorchRL loop: CartPole-v1 or Acrobot-v1.

    python examples/batched_loop.py --env cartpole --runs 8 --episodes 30   # --q0 50 (default)
    python examples/batched_loop.py --env acrobot --runs 8 --episodes 20

The features, α, ε and time limit are ``homing-train env=<env>``'s (``classic_preset`` reads
conf/env/<env>.yaml). The env has batch ``[runs]``, each sub-env seeded apart
(``independent_runs``); ``step_and_maybe_reset`` resets the runs whose episode ended, and
``loss.step`` moves each run's θ in place. a' is drawn at s' before the update (at a
truncation: at the final observation, never executed); where an episode ended, the next
episode's first action comes from the updated θ, as in ``homing-train``. ``--q0`` starts every
Q(s, a) at q0 (``LinearQNetwork(init=q0 / n_tilings)``): CartPole's +1 rewards need an
optimistic start to learn greedily.
"""

from __future__ import annotations

import argparse

import torch
from torchrl.envs import GymEnv, TransformedEnv

from torch_homing import LinearQNetwork, TDConjLoss
from torch_homing.batched import independent_runs
from torch_homing.policy import GibbsEpsilonGreedy
from torch_homing.presets import ClassicPreset, classic_preset

#: Q's start where θ = 0 does not explore: CartPole's +1 rewards (elsewhere −1 rewards make
#: Q = 0 optimistic already)
OPTIMISTIC_Q0 = {"cartpole": 50.0}


def make_env(preset: ClassicPreset, max_steps: int | None = None) -> TransformedEnv:
    """One env: Gymnasium's, its time limit (the preset's unless given), the preset's tiles."""
    limit = preset.max_episode_steps if max_steps is None else max_steps
    env = GymEnv(preset.gym_id, categorical_action_encoding=True, max_episode_steps=limit)
    return TransformedEnv(env, preset.features())


def count_steps(lengths: list[list[int]], steps: torch.Tensor, done: torch.Tensor) -> None:
    """One more step for every run; the runs ``done`` close their episode in ``lengths``."""
    steps += 1
    for r in done.nonzero().flatten().tolist():
        lengths[r].append(int(steps[r]))
    steps[done] = 0


def print_curve(lengths: list[list[int]], printed: int, episodes: int) -> int:
    """Print the learning curve's next points (episode k once every run has ended it): the
    mean steps over runs and each run's; returns how many are printed."""
    while printed < min(episodes, *map(len, lengths)):
        per_run = [run[printed] for run in lengths]
        printed += 1
        print(f"episode {printed}: mean {sum(per_run) / len(per_run):.1f} steps, per run {per_run}")
    return printed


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
    n_features = env.observation_spec["features"].shape[-1]
    n_tilings = preset.env.features.n_tilings
    q = LinearQNetwork(
        n_features, int(env.action_spec_unbatched.n), num_runs=runs, init=q0 / n_tilings
    )
    # products over the ones of u only where the config asks for it (Acrobot's 20,736 tiles)
    loss = TDConjLoss(
        q, form=form, alpha=preset.alpha, binary_inputs=preset.env.features.binary_inputs
    )
    policy = GibbsEpsilonGreedy(gibbs_weight=0.0, seed=seed)  # ε-greedy, ties at random
    epsilon = torch.full((runs,), preset.epsilon)

    def act(features: torch.Tensor) -> torch.Tensor:
        with torch.no_grad():
            return policy(q(features), epsilon)[0]

    td = env.reset()
    print("first observations:", [[round(x, 3) for x in row] for row in td["observation"].tolist()])
    td["action"] = act(td["features"])
    lengths: list[list[int]] = [[] for _ in range(runs)]
    printed = 0  # episodes of the curve printed so far
    steps = torch.zeros(runs, dtype=torch.long)
    while min(map(len, lengths)) < episodes:
        td, root = env.step_and_maybe_reset(td)  # td: (s, a, r, s'); root: s' or a reset state
        td["next", "action"] = act(td["next", "features"])  # Sarsa's a'
        loss.step(td)
        done = td["next", "done"].reshape(runs)
        count_steps(lengths, steps, done)
        printed = print_curve(lengths, printed, episodes)
        next_action = td["next", "action"]
        if done.any():  # a new episode's first action, from the updated θ
            next_action = torch.where(done, act(root["features"]), next_action)
        td = root
        td["action"] = next_action
    env.close()
    return lengths


def cli(main, doc: str) -> None:
    """The recipes' command line: ``main(env, runs, episodes, form, q0, seed, max_steps)``."""
    parser = argparse.ArgumentParser(description=doc.splitlines()[0])
    parser.add_argument("--env", default="cartpole", help="cartpole | acrobot | mountaincar")
    parser.add_argument("--runs", type=int, default=8)
    parser.add_argument("--episodes", type=int, default=30)
    parser.add_argument("--form", default="hs", help="hs | fr | pr")
    parser.add_argument(
        "--q0",
        type=float,
        default=None,
        help="every Q(s, a)'s start (default: 50 on CartPole, else 0)",
    )
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--max-steps", type=int, default=None, help="TimeLimit (the preset's)")
    args = parser.parse_args()
    main(args.env, args.runs, args.episodes, args.form, args.q0, args.seed, args.max_steps)


if __name__ == "__main__":
    cli(main, __doc__)
