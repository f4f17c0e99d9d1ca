"""The homing env's hooks for the loop and the evaluation: its per-step measures and its
feature state (σ̂², the histogram normaliser), read from and loaded into a vector env."""

from __future__ import annotations

import numpy as np
from gymnasium.vector import VectorEnv

HOMING_INFO = ("reactive", "positional_error", "vectorial_error", "pose")


def step_info(info: dict, done: np.ndarray) -> dict[str, np.ndarray]:
    """This step's homing measures per run, taken from ``final_info`` where an episode ended."""
    out = {}
    final = info.get("final_info", {})
    for key in (*HOMING_INFO, "nrb"):
        if key not in info:
            continue
        values = np.asarray(info[key], dtype=float)
        if done.any() and key in final:
            values = values.copy()
            values[done] = np.asarray(final[key], dtype=float)[done]
        out[key] = values
    return out


def sigma2(envs: VectorEnv) -> list[float]:
    """Each run's σ̂², as its env's feature state holds it now."""
    return [float(s["sigma2"]) for s in envs.call("feature_state")]


def mean_feature_state(envs: VectorEnv) -> dict[str, float | int]:
    """The runs' feature state with σ̂² averaged: what the mean θ is evaluated with."""
    states = envs.call("feature_state")
    mean = dict(states[0])
    mean["sigma2"] = float(np.mean([s["sigma2"] for s in states]))
    return mean


def freeze_features(
    envs: VectorEnv, state: dict[str, float | int] | list[dict[str, float | int]]
) -> None:
    """Load ``state`` into every env, or ``state[i]`` into env i (a list: each run's own σ̂²);
    envs made with ``sigma2_freeze_after=0`` then keep it."""
    envs.set_attr("feature_state", state)
