"""Linear policies fitted to the shortest-route oracle: how well the features *can* home.

A probe, not a learner: it asks whether a linear Q over the env's features (whole-view or strip
histograms, ``feature_strips``) has a policy with the catchment the benchmark asks for, so that a
learner's shortfall splits into what the features allow and what learning found.

:func:`fit_oracle_imitation` drives the oracle (:class:`~torch_homing.envs.routes.RouteTable`'s
best action at the true pose) from random free starts, with a share of random actions so that
views off the shortest routes are seen too, and fits Q_a = θ_a·φ + b_a by least squares, to one
of two targets:

* ``"actions"``: one-hot of the oracle's action, a linear classifier (as ``diagnostics
  imitate-route`` does for the scripted route from the training start): the best a linear
  *policy* over these features can do;
* ``"values"``: the true action values, Q*(s, a) = −(steps home after a), which is what a linear
  value learner (γ = 1, −1 per step) at best converges to: its greedy policy shows whether the
  value fit's errors are small against the action gaps (a turn costs a step or two). With
  ``gamma`` < 1 the discounted values −(1 − γ^c)/(1 − γ) of c steps home, which a learner
  with that γ would fit.

:class:`LinearImitation` then drives ε-greedily from the features alone, a catchment ``Policy``
like any other (``homing-catchment RUN --policy imitate-actions`` or ``imitate-values``).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Literal

import numpy as np

if TYPE_CHECKING:
    from torch_homing.envs.khepera_homing_v0 import KheperaHomingEnv
    from torch_homing.envs.routes import RouteTable

__all__ = ["LinearImitation", "ImitationTarget", "fit_oracle_imitation"]

ImitationTarget = Literal["actions", "values"]


class LinearImitation:
    """ε-greedy on Q = φ·W + b (a catchment ``Policy``); ``agreement``: the share of the oracle's
    actions the fit's greedy action reproduces on the views it was fitted to."""

    def __init__(
        self,
        weights: np.ndarray,
        bias: np.ndarray,
        target: ImitationTarget,
        agreement: float,
        views: int,
        epsilon: float,
        seed: int,
    ) -> None:
        self.weights, self.bias, self.target = weights, bias, target
        self.agreement, self.views, self.epsilon, self.seed = agreement, views, epsilon, seed
        self.name = f"linear fit to the shortest route's {target} ({weights.shape[0]} features)"
        self._episode = 0
        self._rng = np.random.default_rng(seed)

    def values(self, features: np.ndarray) -> np.ndarray:
        return features.astype(np.float64) @ self.weights + self.bias

    def reset(self, obs: dict, info: dict) -> None:
        self._rng = np.random.default_rng([self.seed, self._episode])
        self._episode += 1

    def __call__(self, obs: dict, info: dict) -> int:
        if self._rng.random() < self.epsilon:
            return int(self._rng.integers(3))
        return int(np.argmax(self.values(obs["features"])))


def fit_oracle_imitation(
    env: KheperaHomingEnv,
    table: RouteTable,
    target: ImitationTarget = "actions",
    episodes: int = 200,
    max_steps: int = 250,
    random_share: float = 0.3,
    epsilon: float = 0.05,
    seed: int = 0,
    starts: list | None = None,
    gamma: float = 1.0,
) -> LinearImitation:
    """Fit a :class:`LinearImitation` to ``table``'s oracle in ``env`` (moved around).

    Args:
        env: the homing env whose features the policy reads (its σ̂² as it is).
        table: the shortest routes of that world (:func:`~torch_homing.envs.routes.plan_routes`).
        target: ``"actions"`` (one-hot of the oracle's action) or ``"values"`` (−steps home
            after each action).
        episodes, max_steps: the oracle's episodes (each from a random free start, or from
            ``starts`` in turn) and their step limit; each visited view where every action has a
            route home is one row of the fit.
        random_share: the share of steps that take a uniform random action instead.
        epsilon: the fitted policy's exploration when it drives.
        seed: the starts' and the random actions' stream.
        gamma: the discount of the ``"values"`` target (1: undiscounted steps home).
    """
    if target not in ("actions", "values"):
        raise ValueError(f"target must be 'actions' or 'values', got {target!r}")
    if episodes < 1 or max_steps < 1:
        raise ValueError(f"episodes and max_steps must be ≥ 1, got {episodes} and {max_steps}")
    if not 0.0 < gamma <= 1.0:
        raise ValueError(f"gamma must be in (0, 1], got {gamma}")
    if not 0.0 <= random_share < 1.0:
        raise ValueError(f"random_share must be in [0, 1), got {random_share}")
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    views, costs = [], []
    for ep in range(episodes):
        pose = env.random_free_pose() if starts is None else starts[ep % len(starts)]
        obs, info = env.reset(options={"pose": pose})
        for _ in range(max_steps):
            c = table.action_costs(info["pose"])
            if np.isfinite(c).all():  # else the oracle cannot rank every action here
                views.append(obs["features"].astype(np.float64))
                costs.append(c)
            best = int(np.argmin(c))
            a = best if rng.random() >= random_share else int(rng.integers(3))
            obs, _, terminated, _, info = env.step(a)
            if terminated:
                break
    if not views:
        raise ValueError("the oracle has a route from none of the visited views: plan the room")
    x, c = np.asarray(views), np.asarray(costs)
    best = np.argmin(c, axis=1)
    if target == "actions":
        y = np.eye(3)[best]
    else:  # −Σ_{k<c} γ^k: −c at γ = 1
        y = -c if gamma == 1.0 else -(1.0 - gamma**c) / (1.0 - gamma)
    x1 = np.hstack([x, np.ones((len(x), 1))])
    w, *_ = np.linalg.lstsq(x1, y, rcond=1e-10)
    agreement = float((np.argmax(x1 @ w, axis=1) == best).mean())
    return LinearImitation(w[:-1], w[-1], target, agreement, len(x), epsilon, seed)
