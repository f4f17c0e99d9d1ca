"""Can a linear function of the homing features represent a homing policy at all?

Fits Q_a = θ_a·φ by least squares to the actions of the scripted route driver (which uses the
true pose) on views it visits (with 30% random actions, so off-route views are seen too), then
drives greedily with that θ from the training start and from random starts. If this fails,
no linear Sarsa can succeed; if it works, failures of RL are failures of learning, not of
representation. Usage: python scripts/imitate_route.py [--episodes 60]
"""

from __future__ import annotations

import argparse

import numpy as np

import torch_homing.envs  # noqa: F401  (headless GL)
from torch_homing.envs.diagnostics import RouteDriver
from torch_homing.envs.khepera_homing_v0 import KheperaHomingEnv


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--episodes", type=int, default=60)
    p.add_argument("--trials", type=int, default=5, help="closed-loop episodes per start kind")
    p.add_argument("--psi-upper", type=float, default=None)
    args = p.parse_args()
    kwargs = {} if args.psi_upper is None else {"psi_upper": args.psi_upper}
    env = KheperaHomingEnv(sigma2_freeze_after=2, **kwargs)
    driver, rng = RouteDriver(env), np.random.default_rng(0)
    X, Y = [], []
    env.reset(seed=0)
    for ep in range(args.episodes):
        options = {"pose": env.random_free_pose()} if ep % 2 else None
        obs, info = env.reset(options=options)
        for _ in range(600):
            expert = driver(info["pose"])
            X.append(obs["features"].astype(np.float64))
            Y.append(expert)
            a = expert if rng.random() > 0.3 else int(rng.integers(3))
            obs, _, terminated, _, info = env.step(a)
            if terminated:  # else the loop's step limit
                break
    X, Y = np.array(X), np.array(Y)
    W, *_ = np.linalg.lstsq(X, np.eye(3)[Y], rcond=1e-10)
    print(
        f"{len(X)} views, σ̂² {float(env.features.sigma2):.3g}; "
        f"linear fit reproduces the driver's action on {(np.argmax(X @ W, 1) == Y).mean():.1%}"
    )
    for kind in ("train", "random"):
        results = []
        for _ in range(args.trials):
            start = {"pose": env.random_free_pose()} if kind == "random" else None
            obs, _ = env.reset(options=start)
            t = 0
            for t in range(600):  # noqa: B007  (t is the episode length below)
                greedy = int(np.argmax(obs["features"].astype(np.float64) @ W))
                a = greedy if rng.random() > 0.05 else int(rng.integers(3))
                obs, _, terminated, _, _ = env.step(a)
                if terminated:  # else the loop's step limit
                    break
            results.append(f"{t + 1}{'*' if terminated else ''}")
        print(f"greedy linear policy from {kind} starts (steps, * = home): {' '.join(results)}")


if __name__ == "__main__":
    main()
