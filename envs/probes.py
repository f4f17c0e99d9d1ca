"""Probes of the homing world that need no training run: what the features and ψ allow.

Each answers one question; the findings are in docs/learning.md and docs/env.md. They are
subcommands of ``python -m torch_homing.envs.diagnostics`` (:func:`add_parsers`):

* ``probe-features``: how much do the features say about where home is?
* ``imitate-route``: can a linear Q over the features represent a homing policy at all?
* ``random-walk``: how often does a uniform-random policy reach each ψ from the training start?
* ``value-fit``: how well can linear TD fit the value of the features offline, on fixed data?

They use only the env layer (the env, its geometry, the scripted route driver), so they live
here and not beside the trainers.
"""

from __future__ import annotations

import argparse
import math
import re
import tempfile
from collections.abc import Callable
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from torch_homing.envs import geometry as geo

__all__ = [
    "probe_features",
    "imitate_route",
    "random_walk",
    "value_fit",
    "add_parsers",
]

Emit = Callable[[str], None]


class RouteDriver:
    """Pure-pursuit driver of the optimal route with the env's three actions.

    It aims at the point ``lookahead`` metres further along the route than the robot's nearest
    point (past home, along the home heading) and turns when the heading error exceeds half a
    turn step.  Uses the true pose: it is a measuring stick, not a policy.
    """

    def __init__(self, env: Any, lookahead: float = 0.05) -> None:
        route = env.route()
        tail = route[-1] - route[-2]
        tail = tail / np.linalg.norm(tail)
        self.route = np.concatenate([route, route[-1] + 0.5 * tail[None]], axis=0)
        seg = np.linalg.norm(np.diff(self.route, axis=0), axis=1)
        self.cum = np.concatenate([[0.0], np.cumsum(seg)])
        self.lookahead = lookahead
        self.half_turn = 0.5 * math.radians(env.turn_rate * env.control_period)

    def _point_at(self, s: float) -> np.ndarray:
        i = int(np.clip(np.searchsorted(self.cum, s) - 1, 0, len(self.route) - 2))
        t = (s - self.cum[i]) / max(self.cum[i + 1] - self.cum[i], 1e-12)
        return self.route[i] + min(max(t, 0.0), 1.0) * (self.route[i + 1] - self.route[i])

    def __call__(self, pose: np.ndarray) -> int:
        _, i, q = geo.nearest_on_polyline(self.route, pose[:2])
        s = self.cum[i] + np.linalg.norm(q - self.route[i]) + self.lookahead
        target = self._point_at(s)
        err = geo.wrap_angle(math.atan2(target[1] - pose[1], target[0] - pose[0]) - pose[2])
        if err > self.half_turn:
            return 0
        if err < -self.half_turn:
            return 1
        return 2


def _env(**kwargs: Any):  # imported lazily so --help works without a GL backend
    from torch_homing.envs.khepera_homing_v0 import KheperaHomingEnv

    return KheperaHomingEnv(**kwargs)


def _emit(line: str) -> None:
    print(line, flush=True)


# --------------------------------------------------------------------------- probe-features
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


def _sample_poses(env: Any, n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """φ at ``n`` random free poses (σ̂² from the same views) and their distances to home (m)."""
    env.reset(seed=seed)
    poses = [env.random_free_pose() for _ in range(n)]
    for p in poses:  # first pass: the views' Δh² set σ̂², as training's episode ends do
        env._mujoco_reset_pose(p)
        env._observe(accumulate=True)
    env.features.end_episode()
    phi = np.empty((n, env.n_features))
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


def _probe_one(fovy: float, n: int, seed: int, out_dir: Path) -> dict[str, float]:
    env = _env(xml_file=str(world_xml(fovy, out_dir)))
    try:
        phi, dist = _sample_poses(env, n, seed)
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


def probe_features(
    fovys: list[float], poses: int = 1000, seed: int = 0, emit: Emit = _emit
) -> list[dict[str, float]]:
    """How much do the features say about where home is, per camera field of view?

    For each fovy: draw random free poses, take φ there (σ̂² set from those views, as training
    sets it from the views it visits), fit ridge regression of the distance to home on φ on
    80 % of the poses and report the held-out R² on the rest, the share of features at exactly 1
    (empty in both histograms: they carry nothing) and what feature centring changes for SGD:
    the mean ‖φ‖² and ‖φ − μ‖² and the largest eigenvalue of E[φφᵀ] against that of Cov(φ).
    Ridge with an intercept is unchanged by centring φ, so centring shows up only in the
    conditioning columns, which are what it is for (docs/learning.md, first findings, point 2).
    """
    if poses < 10:
        raise ValueError(f"--poses {poses}: the held-out R² needs at least 10 poses")
    emit(f"{poses} random free poses, seed {seed}; ridge R² of distance to home, held out (20 %)")
    emit(
        "| fovy | held-out R² | share of φ at 1 | features at 1 in every view | "
        "mean ‖φ‖² | mean ‖φ−μ‖² | top eig E[φφᵀ] | top eig Cov(φ) |"
    )
    emit("|---|---|---|---|---|---|---|---|")
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for fovy in fovys:
            r = _probe_one(fovy, poses, seed, Path(tmp))
            rows.append(r)
            emit(
                f"| {fovy:g}° | {r['r2']:.3f} | {r['ones']:.3f} | {r['always_one']:.3f} | "
                f"{r['norm2']:.0f} | {r['norm2_centred']:.1f} | {r['eig']:.0f} | "
                f"{r['eig_centred']:.1f} |"
            )
    return rows


# ---------------------------------------------------------------------------- imitate-route
def imitate_route(
    episodes: int = 60,
    trials: int = 5,
    psi_upper: float | None = None,
    max_steps: int = 600,
    feature_strips: int = 1,
    emit: Emit = _emit,
) -> float:
    """Can a linear function of the homing features represent a homing policy at all?

    Fits Q_a = θ_a·φ by least squares to the actions of the scripted route driver (which uses
    the true pose) on views it visits (with 30 % random actions, so off-route views are seen
    too), then drives ε-greedily (ε = 0.05) with that θ from the training start and from random
    starts. If this fails, no linear Sarsa can succeed; if it works, failures of RL are failures
    of learning, not of representation. Returns the share of the driver's actions reproduced.
    ``feature_strips``: the env's features of that many vertical strips per view (bearing).
    """
    psi = {} if psi_upper is None else {"psi_upper": psi_upper}
    env = _env(sigma2_freeze_after=2, feature_strips=feature_strips, **psi)
    driver, rng = RouteDriver(env), np.random.default_rng(0)
    views, actions = [], []
    env.reset(seed=0)
    for ep in range(episodes):
        options = {"pose": env.random_free_pose()} if ep % 2 else None
        obs, info = env.reset(options=options)
        for _ in range(max_steps):
            expert = driver(info["pose"])
            views.append(obs["features"].astype(np.float64))
            actions.append(expert)
            a = expert if rng.random() > 0.3 else int(rng.integers(3))
            obs, _, terminated, _, info = env.step(a)
            if terminated:  # else the loop's step limit
                break
    X, Y = np.array(views), np.array(actions)
    W, *_ = np.linalg.lstsq(X, np.eye(3)[Y], rcond=1e-10)
    agree = float((np.argmax(X @ W, 1) == Y).mean())
    emit(
        f"{len(X)} views of {X.shape[1]} features, σ̂² {float(env.features.sigma2):.3g}; "
        f"linear fit reproduces the driver's action on {agree:.1%}"
    )
    for kind in ("train", "random"):
        results = []
        for _ in range(trials):
            start = {"pose": env.random_free_pose()} if kind == "random" else None
            obs, _ = env.reset(options=start)
            t, terminated = 0, False
            for t in range(max_steps):  # noqa: B007  (t is the episode length below)
                greedy = int(np.argmax(obs["features"].astype(np.float64) @ W))
                a = greedy if rng.random() > 0.05 else int(rng.integers(3))
                obs, _, terminated, _, _ = env.step(a)
                if terminated:  # else the loop's step limit
                    break
            results.append(f"{t + 1}{'*' if terminated else ''}")
        emit(f"greedy linear policy from {kind} starts (steps, * = home): {' '.join(results)}")
    env.close()
    return agree


# ------------------------------------------------------------------------------ random-walk
PSIS = (0.94, 0.95, 0.96, 0.97, 0.98, 0.99, 0.995, 0.997)


def random_walk(
    episodes: int = 30, steps: int = 1000, freeze_sigma2: bool = False, emit: Emit = _emit
) -> dict[float, list[int]]:
    """How often does a uniform-random policy reach each ψ from the training start?

    Termination must be reachable by early, near-random behaviour or Sarsa never sees a
    success. The walk never terminates (ψ_upper above 1); it records the first step at which
    the NRB reaches each ψ of ``PSIS``. Returns those first steps per ψ.
    """
    env = _env(psi_upper=1.01, psi_lower=1.0, sigma2_freeze_after=0 if freeze_sigma2 else None)
    rng = np.random.default_rng(0)
    first: dict[float, list[int]] = {p: [] for p in PSIS}
    env.reset(seed=0)
    for _ in range(episodes):
        env.reset()
        hit: dict[float, int | None] = dict.fromkeys(PSIS)
        for t in range(steps):
            obs, _, _, _, _ = env.step(int(rng.integers(3)))
            nrb = float(obs["nrb"][0])
            for psi in PSIS:
                if hit[psi] is None and nrb >= psi:
                    hit[psi] = t + 1
        for psi in PSIS:
            if hit[psi] is not None:
                first[psi].append(hit[psi])
    emit(f"sigma2 at the end: {float(env.features.sigma2):.3g}")
    env.close()
    for psi in PSIS:
        reached = first[psi]
        median = f"{np.median(reached):.0f}" if reached else "-"
        emit(f"psi {psi}: reached in {len(reached)}/{episodes} episodes, median step {median}")
    return first


# -------------------------------------------------------------------------------- value-fit
def _record_homing_episodes(episodes: int, psi_upper: float, max_steps: int, seed: int = 0):
    """Views, returns-to-go and episode ends of the random-policy episodes that reached home."""
    env = _env(psi_upper=psi_upper, psi_lower=min(0.94, psi_upper), sigma2_freeze_after=2)
    rng = np.random.default_rng(seed)
    views, returns, ends = [], [], []
    env.reset(seed=seed)
    for _ in range(episodes):
        obs, _ = env.reset()
        feats, rewards, terminated = [], [], False
        for _ in range(max_steps):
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


def _r2(pred: np.ndarray, target: np.ndarray) -> float:
    return float(1 - ((pred - target) ** 2).sum() / ((target - target.mean()) ** 2).sum())


def lstd(Z: np.ndarray, G: np.ndarray, ends: np.ndarray, lam: float, ridge: float = 1e-3):
    """LSTD(λ)'s fixed point on episodes that end at ``ends`` (rewards recovered from G)."""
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


def online_td(
    Z: np.ndarray, G: np.ndarray, ends: np.ndarray, lam: float, alpha: float, passes: int
) -> np.ndarray:
    """Linear TD(λ) with accumulating traces replayed ``passes`` times over the episodes."""
    w = np.zeros(Z.shape[1])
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


def value_fit(
    episodes: int = 40,
    psi_upper: float = 0.96,
    passes: int = 5,
    max_steps: int = 1000,
    emit: Emit = _emit,
) -> dict[str, float]:
    """How well can linear TD fit the value of the homing features, offline, on fixed data?

    Records random-policy episodes that reach home (ψ_upper 0.96 by default, so many do), with
    their Monte-Carlo returns-to-go G, then reports R² = 1 − SSE/SST of V against G on held-out
    views for: the ridge least-squares fit of G on φ (the best a linear V can do on this data);
    LSTD(λ) fixed points (where linear TD(λ) converges) for several λ; online linear TD(λ)
    replayed over the episodes for a few passes at several step sizes. Returns those R².
    """
    X, G, ends = _record_homing_episodes(episodes, psi_upper, max_steps)
    if len(X) < 8:
        raise ValueError(
            f"{len(ends)} of {episodes} random-policy episodes reached home ({len(X)} views): "
            "too few to fit; raise --episodes or --max-steps, or lower --psi-upper"
        )
    rng = np.random.default_rng(1)
    test = rng.permutation(len(X))[: len(X) // 4]
    train = np.setdiff1d(np.arange(len(X)), test)
    emit(
        f"{len(ends)} episodes reached home, {len(X)} views; G from {G.min():.0f} to {G.max():.0f}"
    )
    scores: dict[str, float] = {}
    Z = np.c_[X, np.ones(len(X))]
    # ridge: many features are constant 1 (empty bins), collinear with the bias
    A = Z[train]
    w = np.linalg.solve(A.T @ A + 1e-2 * np.eye(A.shape[1]), A.T @ G[train])
    scores["ridge"] = _r2(Z[test] @ w, G[test])
    emit(f"ridge least squares of G on φ (+bias): held-out R² {scores['ridge']:.3f}")
    for lam in (0.0, 0.5, 0.9, 1.0):
        scores[f"lstd_{lam}"] = _r2(Z[test] @ lstd(Z, G, ends, lam), G[test])
        emit(f"LSTD(λ={lam}) fixed point: R² {scores[f'lstd_{lam}']:.3f}")
    with np.errstate(over="ignore", invalid="ignore"):
        for lam in (0.5, 0.9):
            for alpha in (1e-6, 1e-5, 1e-4):
                w = online_td(X, G, ends, lam, alpha, passes)
                score = _r2(X[test] @ w, G[test]) if np.isfinite(w).all() else float("nan")
                scores[f"td_{lam}_{alpha:g}"] = score
                emit(f"online TD(λ={lam}), α={alpha:g}, {passes} passes: R² {score:.3f}")
    return scores


# ------------------------------------------------------------------------------------- CLI
def add_parsers(sub: Any) -> None:
    """Add the four probes to the diagnostics CLI's subparsers; each sets ``probe`` to its run."""
    f = sub.add_parser("probe-features", help="ridge R² of the distance to home on φ, per fovy")
    f.add_argument("--fovy", type=float, nargs="+", default=[45, 60, 90])
    f.add_argument("--poses", type=int, default=1000)
    f.add_argument("--seed", type=int, default=0)
    f.set_defaults(probe=lambda a: probe_features(a.fovy, a.poses, a.seed))
    i = sub.add_parser("imitate-route", help="least squares of a linear Q on the route's actions")
    i.add_argument("--episodes", type=int, default=60)
    i.add_argument("--trials", type=int, default=5, help="closed-loop episodes per start kind")
    i.add_argument("--psi-upper", type=float, default=None)
    i.add_argument("--max-steps", type=int, default=600, help="step limit of every episode")
    i.add_argument(
        "--feature-strips", type=int, default=1, help="vertical strips per view (1: the paper's)"
    )
    i.set_defaults(
        probe=lambda a: imitate_route(
            a.episodes, a.trials, a.psi_upper, a.max_steps, a.feature_strips
        )
    )
    r = sub.add_parser("random-walk", help="how often a random policy reaches each ψ")
    r.add_argument("--episodes", type=int, default=30)
    r.add_argument("--steps", type=int, default=1000)
    r.add_argument("--freeze-sigma2", action="store_true", help="keep σ̂² at the stored views'")
    r.set_defaults(probe=lambda a: random_walk(a.episodes, a.steps, a.freeze_sigma2))
    v = sub.add_parser("value-fit", help="R² of linear TD's value fit on random-policy data")
    v.add_argument("--episodes", type=int, default=40)
    v.add_argument("--psi-upper", type=float, default=0.96)
    v.add_argument("--passes", type=int, default=5)
    v.add_argument("--max-steps", type=int, default=1000, help="step limit of every episode")
    v.set_defaults(probe=lambda a: value_fit(a.episodes, a.psi_upper, a.passes, a.max_steps))


def run(args: argparse.Namespace) -> int:
    """Run the probe the parsed ``args`` name; a bad size is a message and exit status 2."""
    try:
        args.probe(args)
    except ValueError as err:
        import sys

        print(f"error: {err}", file=sys.stderr)
        return 2
    return 0
