"""How well can (linear) TD fit the value of the homing features, offline, on fixed data?

Records random-policy episodes that reach home (ψ_upper 0.96 by default, so many do), with
their Monte-Carlo returns-to-go G, then reports on held-out views:

* the least-squares fit of G on φ (the best a linear V can do on this data);
* LSTD(λ) fixed points (where linear TD(λ) converges, for several λ);
* online linear TD(λ) replayed over the episodes for a few passes at several step sizes.

R² is 1 − SSE/SST of V against G. Usage: python scripts/value_fit_check.py [--episodes 40]
"""

from __future__ import annotations

import argparse

import numpy as np

import torch_homing.envs  # noqa: F401  (headless GL)
from torch_homing.envs.khepera_homing_v0 import KheperaHomingEnv


def record(episodes: int, psi_upper: float, seed: int = 0):
    """Views, returns-to-go and episode ends of the random-policy episodes that reached home."""
    env = KheperaHomingEnv(psi_upper=psi_upper, psi_lower=min(0.94, psi_upper),
                           sigma2_freeze_after=2)  # fmt: skip
    rng = np.random.default_rng(seed)
    views, returns, ends = [], [], []
    env.reset(seed=seed)
    for _ in range(episodes):
        obs, _ = env.reset()
        feats, rewards, terminated = [], [], False
        for _ in range(1000):
            feats.append(obs["features"].astype(np.float64))
            obs, reward, terminated, _, _ = env.step(int(rng.integers(3)))
            rewards.append(reward)
            if terminated:  # else the loop's step limit
                break
        if terminated:
            views += feats
            returns += list(np.cumsum(rewards[::-1])[::-1])
            ends.append(len(views) - 1)
    env.close()
    return np.array(views), np.array(returns), np.array(ends)


def r2(pred: np.ndarray, target: np.ndarray) -> float:
    return float(1 - ((pred - target) ** 2).sum() / ((target - target.mean()) ** 2).sum())


def lstd(Z, G, ends, lam: float, ridge: float = 1e-3) -> np.ndarray:
    A, b, start = np.zeros((Z.shape[1],) * 2), np.zeros(Z.shape[1]), 0
    for end in ends:
        z = np.zeros(Z.shape[1])
        for t in range(start, end + 1):
            last = t == end
            reward = G[t] - (0.0 if last else G[t + 1])
            z = lam * z + Z[t]
            A += np.outer(z, Z[t] - (0.0 if last else Z[t + 1]))
            b += z * reward
        start = end + 1
    return np.linalg.solve(A + ridge * np.eye(len(b)), b)


def online_td(Z, G, ends, lam: float, alpha: float, passes: int) -> np.ndarray:
    w, start = np.zeros(Z.shape[1]), 0
    for _ in range(passes):
        start = 0
        for end in ends:
            z = np.zeros_like(w)
            for t in range(start, end + 1):
                last = t == end
                reward = G[t] - (0.0 if last else G[t + 1])
                delta = reward + (0.0 if last else Z[t + 1] @ w) - Z[t] @ w
                z = lam * z + Z[t]
                w += alpha * delta * z
            start = end + 1
    return w


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--episodes", type=int, default=40)
    p.add_argument("--psi-upper", type=float, default=0.96)
    p.add_argument("--passes", type=int, default=5)
    args = p.parse_args()
    X, G, ends = record(args.episodes, args.psi_upper)
    rng = np.random.default_rng(1)
    test = rng.permutation(len(X))[: len(X) // 4]
    train = np.setdiff1d(np.arange(len(X)), test)
    print(
        f"{len(ends)} episodes reached home, {len(X)} views; G from {G.min():.0f} to {G.max():.0f}"
    )
    Z = np.c_[X, np.ones(len(X))]
    # ridge: many features are constant 1 (empty bins), collinear with the bias
    A = Z[train]
    w = np.linalg.solve(A.T @ A + 1e-2 * np.eye(A.shape[1]), A.T @ G[train])
    print(f"ridge least squares of G on φ (+bias): held-out R² {r2(Z[test] @ w, G[test]):.3f}")
    for lam in (0.0, 0.5, 0.9, 1.0):
        w = lstd(Z, G, ends, lam)
        print(f"LSTD(λ={lam}) fixed point: R² {r2(Z[test] @ w, G[test]):.3f}")
    with np.errstate(over="ignore", invalid="ignore"):
        for lam in (0.5, 0.9):
            for alpha in (1e-6, 1e-5, 1e-4):
                w = online_td(X, G, ends, lam, alpha, args.passes)
                score = r2(X[test] @ w, G[test]) if np.isfinite(w).all() else float("nan")
                print(f"online TD(λ={lam}), α={alpha:g}, {args.passes} passes: R² {score:.3f}")


if __name__ == "__main__":
    main()
