"""How much do the features say about where home is? A probe of the world that needs no training.

For each world variant: draw random free poses, take φ there (σ̂² set from those views, as
training sets it from the views it visits), fit ridge regression of the distance to home on φ
on 80 % of the poses and report the held-out R² on the rest, the share of features at exactly 1
(empty in both histograms: they carry nothing) and what feature centring changes for SGD: the
mean ‖φ‖² and ‖φ − μ‖² and the largest eigenvalue of E[φφᵀ] against that of Cov(φ).

Ridge regression with an intercept is unchanged by centring φ, so centring shows up only in
the conditioning columns, which are what it is for (docs/learning.md, first findings, point 2).

    MUJOCO_GL=egl python scripts/probe_features.py                 # fovy 45 (now), 60, 90
    MUJOCO_GL=egl python scripts/probe_features.py --fovy 45 120 --poses 300
"""

from __future__ import annotations

import argparse
import math
import re
import tempfile
from importlib import resources
from pathlib import Path

import numpy as np

from torch_homing.envs import geometry as geo
from torch_homing.envs.khepera_homing_v0 import KheperaHomingEnv


def world_xml(fovy: float, out_dir: Path) -> Path:
    """The shipped MJCF with the robot's camera ("eye") given another vertical field of view."""
    xml = (resources.files("torch_homing.envs") / "assets" / "khepera_homing.xml").read_text()
    eye = r'(<camera name="eye"[^>]*fovy=")[0-9.]+(")'
    xml, n = re.subn(eye, rf"\g<1>{fovy:g}\g<2>", xml)
    if n != 1:
        raise RuntimeError("could not find the eye camera's fovy in khepera_homing.xml")
    path = out_dir / f"khepera_homing_fovy{fovy:g}.xml"
    path.write_text(xml)
    return path


def sample(env: KheperaHomingEnv, n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """φ at ``n`` random free poses (σ̂² from the same views) and their distances to home (m)."""
    env.reset(seed=seed)
    poses = [env.random_free_pose() for _ in range(n)]
    for p in poses:  # first pass: the views' Δh² set σ̂², as training's episode ends do
        env._mujoco_reset_pose(p)
        env._observe(accumulate=True)
    env.features.end_episode()
    phi = np.empty((n, env.features.n_features))
    for i, p in enumerate(poses):
        env._mujoco_reset_pose(p)
        obs, _, _ = env._observe(accumulate=False)
        phi[i] = obs["features"]
    hx, hy, _ = geo.HOME_POSE
    dist = np.array([math.hypot(x - hx, y - hy) for x, y, _ in poses])
    return phi, dist


def ridge_r2(phi: np.ndarray, y: np.ndarray, seed: int, train_share: float = 0.8) -> float:
    """Held-out R² of ridge regression (with intercept; penalty picked on a validation split)."""
    rng = np.random.default_rng(seed)
    order = rng.permutation(len(y))
    cut = int(train_share * len(y))
    tr, te = order[:cut], order[cut:]
    fit, val = tr[: int(0.75 * cut)], tr[int(0.75 * cut) :]

    def solve(idx: np.ndarray, penalty: float):
        mu, ym = phi[idx].mean(0), y[idx].mean()
        x = phi[idx] - mu
        w = np.linalg.solve(x.T @ x + penalty * np.eye(x.shape[1]), x.T @ (y[idx] - ym))
        return lambda rows: (phi[rows] - mu) @ w + ym

    def r2(pred: np.ndarray, rows: np.ndarray) -> float:
        return 1.0 - np.mean((y[rows] - pred) ** 2) / np.var(y[rows])

    penalties = 10.0 ** np.arange(-3, 4)
    best = max(penalties, key=lambda a: r2(solve(fit, a)(val), val))
    return r2(solve(tr, best)(te), te)


def probe(fovy: float, n: int, seed: int, out_dir: Path) -> dict[str, float]:
    env = KheperaHomingEnv(xml_file=str(world_xml(fovy, out_dir)))
    try:
        phi, dist = sample(env, n, seed)
    finally:
        env.close()
    mu = phi.mean(0)
    second = phi.T @ phi / len(phi)
    return {
        "fovy": fovy,
        "r2": ridge_r2(phi, dist, seed),
        "ones": float((phi == 1.0).mean()),
        "always_one": float((phi == 1.0).all(0).mean()),
        "norm2": float((phi**2).sum(1).mean()),
        "norm2_centred": float(((phi - mu) ** 2).sum(1).mean()),
        "eig": float(np.linalg.eigvalsh(second)[-1]),
        "eig_centred": float(np.linalg.eigvalsh(second - np.outer(mu, mu))[-1]),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fovy", type=float, nargs="+", default=[45, 60, 90])
    parser.add_argument("--poses", type=int, default=1000)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    print(f"{args.poses} random free poses, seed {args.seed}; "
          "ridge R² of distance to home, held out (20 %)")  # fmt: skip
    print("| fovy | held-out R² | share of φ at 1 | features at 1 in every view | "
          "mean ‖φ‖² | mean ‖φ−μ‖² | top eig E[φφᵀ] | top eig Cov(φ) |")  # fmt: skip
    print("|---|---|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        for fovy in args.fovy:
            r = probe(fovy, args.poses, args.seed, Path(tmp))
            print(f"| {fovy:g}° | {r['r2']:.3f} | {r['ones']:.3f} | {r['always_one']:.3f} | "
                  f"{r['norm2']:.0f} | {r['norm2_centred']:.1f} | {r['eig']:.0f} | "
                  f"{r['eig_centred']:.1f} |", flush=True)  # fmt: skip


if __name__ == "__main__":
    main()
