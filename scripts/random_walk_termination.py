"""How often does a uniform-random policy reach each ψ from the training start?

Termination must be reachable by early, near-random behaviour or Sarsa never sees a success.
Usage: python scripts/random_walk_termination.py [--episodes 30] [--freeze-sigma2]
"""

from __future__ import annotations

import argparse

import numpy as np

import torch_homing.envs  # noqa: F401  (headless GL)
from torch_homing.envs.khepera_homing_v0 import KheperaHomingEnv

PSIS = (0.94, 0.95, 0.96, 0.97, 0.98, 0.99, 0.995, 0.997)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--episodes", type=int, default=30)
    p.add_argument("--steps", type=int, default=1000)
    p.add_argument("--freeze-sigma2", action="store_true", help="keep σ̂² at the stored views'")
    args = p.parse_args()
    env = KheperaHomingEnv(psi_upper=1.01, psi_lower=1.0,
                           sigma2_freeze_after=0 if args.freeze_sigma2 else None)  # fmt: skip
    rng = np.random.default_rng(0)
    first: dict[float, list[int]] = {p: [] for p in PSIS}
    env.reset(seed=0)
    for _ in range(args.episodes):
        env.reset()
        hit: dict[float, int | None] = dict.fromkeys(PSIS)
        for t in range(args.steps):
            obs, _, _, _, _ = env.step(int(rng.integers(3)))
            nrb = float(obs["nrb"][0])
            for psi in PSIS:
                if hit[psi] is None and nrb >= psi:
                    hit[psi] = t + 1
        for psi in PSIS:
            if hit[psi] is not None:
                first[psi].append(hit[psi])
    print(f"sigma2 at the end: {float(env.features.sigma2):.3g}")
    for psi in PSIS:
        steps = first[psi]
        median = f"{np.median(steps):.0f}" if steps else "-"
        print(f"psi {psi}: reached in {len(steps)}/{args.episodes} episodes, median step {median}")


if __name__ == "__main__":
    main()
