"""The homing env's adapter (:class:`HomingAdapter`): its per-step measures, its feature state
(σ̂², the histogram normaliser) read from and loaded into a vector env, the evaluation's extra
starts (random, kidnapped) and the trajectory plot's arena."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
from omegaconf import DictConfig, OmegaConf

from torch_homing.trainers.metrics import EPISODE_COLUMNS

if TYPE_CHECKING:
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


def kidnapped(info: dict, done: np.ndarray) -> np.ndarray:
    """Per env, whether this step moved it (from ``final_info`` where an episode ended)."""
    moved = np.asarray(info.get("kidnapped", np.zeros(len(done))), dtype=bool).copy()
    final = info.get("final_info", {})
    if done.any() and "kidnapped" in final:
        moved[done] = np.asarray(final["kidnapped"], dtype=bool)[done]
    return moved


class HomingEvalMeasures:
    """The route error and whether the robot was moved, per evaluation episode."""

    def __init__(self, n: int) -> None:
        self.pos2 = np.zeros(n)
        self.moved = np.zeros(n, dtype=bool)  # kidnapped in this episode

    def add(self, info: dict, done: np.ndarray, counting: np.ndarray) -> None:
        self.pos2 += step_info(info, done)["positional_error"] ** 2 * counting
        self.moved |= kidnapped(info, done)

    def row(self, i: int, steps: float) -> dict[str, Any]:
        return {"positional_rms": float(np.sqrt(self.pos2[i] / steps)),
                "kidnapped": int(self.moved[i])}  # fmt: skip

    def clear(self, done: np.ndarray) -> None:
        self.pos2[done], self.moved[done] = 0, False

    def summary(self, rows: list[dict[str, Any]]) -> dict[str, float]:
        return {"positional_rms": float(np.mean([r["positional_rms"] for r in rows])),
                "kidnapped_share": float(np.mean([r["kidnapped"] for r in rows]))}  # fmt: skip


class HomingAdapter:
    """The MuJoCo homing world (``env.homing=true``): pose, route errors, the reactive layer's
    share and σ̂² per episode; evaluation also from random starts and kidnapped (SPEC §6)."""

    goal = "home"
    has_pose = True
    can_kidnap = True
    episode_columns = tuple(EPISODE_COLUMNS)

    def __init__(self, env_cfg: DictConfig) -> None:
        self.env_cfg = env_cfg

    def loop_keys(self) -> dict[str, tuple[str, ...]]:
        return {"obs_keys": (self.env_cfg.features_key, "nrb"), "info_keys": HOMING_INFO}

    def step_info(self, info: dict, done: np.ndarray) -> dict[str, np.ndarray]:
        return step_info(info, done)

    def sample_info(
        self, obs: Any, info: dict, done: np.ndarray, step_info: dict[str, np.ndarray]
    ) -> dict[str, np.ndarray]:
        from torch_homing.trainers.vector import final_observation  # (the report needs no gym)

        return {**step_info, "nrb": final_observation(obs, info, done, "nrb").reshape(-1)}

    def episode_info(self, envs: VectorEnv) -> dict[str, list[float]]:
        return {"sigma2": sigma2(envs)}

    def eval_starts(self, eval_cfg: DictConfig) -> dict[str, dict[str, Any]]:
        frozen = {"sigma2_freeze_after": 0}  # no learning: σ̂² stays fixed too
        starts: dict[str, dict[str, Any]] = {"train_start": frozen}
        if eval_cfg.random_starts and self.env_cfg.eval_kwargs:
            eval_kwargs = OmegaConf.to_container(self.env_cfg.eval_kwargs, resolve=True)
            starts["random_start"] = {**frozen, **eval_kwargs}
        if eval_cfg.get("kidnap_step") is not None:  # from the training start, moved mid-episode
            starts["kidnapped"] = {**frozen, "kidnap_step": int(eval_cfg.kidnap_step)}
        return starts

    def eval_keys(self) -> dict[str, tuple[str, ...]]:
        keys = self.loop_keys()  # the evaluation also reads whether an env was moved
        return {**keys, "info_keys": (*keys["info_keys"], "kidnapped")}

    def eval_feature_state(self, train_envs: VectorEnv, theta: str) -> Any:
        if theta == "mean":  # the mean θ goes with the mean σ̂²
            return mean_feature_state(train_envs)
        return [dict(s) for s in train_envs.call("feature_state")]  # each run's own map

    def load_eval_state(self, envs: VectorEnv, state: Any) -> None:
        freeze_features(envs, state)

    def eval_measures(self, n: int) -> HomingEvalMeasures:
        return HomingEvalMeasures(n)

    def arena(self, envs: VectorEnv) -> tuple[np.ndarray, Any]:
        return np.asarray(envs.call("route")[0]), envs.call("arena_bounds")[0]
