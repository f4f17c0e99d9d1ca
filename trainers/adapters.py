"""Where the loop, the evaluation, the plots, the summary and the report meet an env: its
observations, and its own measures through one adapter per kind of env, chosen once from
``cfg.env`` by :func:`adapter_for`.

Observations: with same-step autoreset (:mod:`.vector`) a finished episode's last observation
is in ``info["final_obs"]`` while ``obs`` already holds the next episode's first;
:func:`observation` and :func:`final_observation` read them.

An env that reports nothing but its reward and its end uses :class:`PlainAdapter`. An env with
measures of its own (a pose, route errors, a feature map to freeze, starts to evaluate from)
plugs in by writing one adapter class that follows :class:`EnvAdapter`, as
:class:`HomingAdapter` does below, and a branch in :func:`adapter_for`.

Nothing here imports Gymnasium at run time (a Gymnasium ``Dict`` space is a ``Mapping``), so
the report can ask an env's adapter what it has without loading the env machinery.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np
from omegaconf import DictConfig, OmegaConf

from torch_homing.trainers.metrics import EPISODE_COLUMNS

if TYPE_CHECKING:
    from gymnasium.vector import VectorEnv

# -- observations ---------------------------------------------------------------------------------


def observation(obs: Any, key: str) -> Any:
    """The entry ``key`` of a dict observation (or Dict space); a plain array is itself."""
    return obs[key] if isinstance(obs, Mapping) else obs


def final_observation(obs: dict | np.ndarray, info: dict, done: np.ndarray, key: str) -> np.ndarray:
    """s' of every run: the step's observation, or the episode's last one where it ended."""
    values = observation(obs, key)
    if done.any():
        values = values.copy()
        for i in np.flatnonzero(done):
            values[i] = observation(info["final_obs"][i], key)
    return values


# -- what the trainer asks of an env ---------------------------------------------------------------


# the episodes.csv columns only an env with a pose, a reactive layer and a feature map fills
ENV_COLUMNS = ("positional_rms", "vectorial_rms", "reactive_share", "sigma2")


class EvalMeasures(Protocol):
    """An env's own sums over one evaluation's episodes, one slot per env."""

    def add(self, info: dict, done: np.ndarray, counting: np.ndarray) -> None:
        """One step's measures, where an env still counts towards its quota."""

    def row(self, i: int, steps: float) -> dict[str, Any]:
        """The columns of ``eval_episodes.csv`` for the episode env ``i`` just ended."""

    def clear(self, done: np.ndarray) -> None:
        """Start the sums afresh where an episode ended."""

    def summary(self, rows: list[dict[str, Any]]) -> dict[str, float]:
        """What ``eval.json`` adds for this env, over the evaluation's rows."""


class EnvAdapter(Protocol):
    """What the trainer asks of an env beyond Gymnasium's step and reset.

    Attributes:
        goal: how the closing summary names what an episode that terminates reached.
        has_pose: the env reports a GPS pose and an arena (the report's Fig. 7 a–c).
        can_kidnap: the evaluation can move the robot mid-episode (``eval.kidnap_step``).
        episode_columns: the columns of ``episodes.csv`` and of the logged measures.
    """

    goal: str
    has_pose: bool
    can_kidnap: bool
    episode_columns: tuple[str, ...]

    def loop_keys(self) -> dict[str, tuple[str, ...]]:
        """``obs_keys`` and ``info_keys`` of ``vector.make`` that the trainer reads."""

    def step_info(self, info: dict, done: np.ndarray) -> dict[str, np.ndarray]:
        """This step's measures per run for the accumulator (empty: none)."""

    def sample_info(
        self, obs: Any, info: dict, done: np.ndarray, step_info: dict[str, np.ndarray]
    ) -> dict[str, np.ndarray]:
        """What a sample episode's rows record besides the learner's values."""

    def episode_info(self, envs: VectorEnv) -> dict[str, list[float]]:
        """Columns of each run's row read from the env where an episode ends."""

    def eval_starts(self, eval_cfg: DictConfig) -> dict[str, dict[str, Any]]:
        """Each evaluation's name and the env arguments it is made with."""

    def eval_keys(self) -> dict[str, tuple[str, ...]]:
        """:meth:`loop_keys` for the evaluation's envs."""

    def eval_feature_state(self, train_envs: VectorEnv, theta: str) -> Any:
        """What the evaluated θ's feature map is (None: nothing to carry over)."""

    def load_eval_state(self, envs: VectorEnv, state: Any) -> None:
        """Load :meth:`eval_feature_state` into an evaluation's envs."""

    def eval_measures(self, n: int) -> EvalMeasures:
        """Fresh sums for an evaluation over ``n`` envs."""

    def arena(self, envs: VectorEnv) -> tuple[np.ndarray, Any] | None:
        """The optimal route and the arena's walls for the trajectory plot (None: no plot)."""


class _NoEvalMeasures:
    """The evaluation columns of an env with no route: unmeasured, and never moved."""

    def add(self, info: dict, done: np.ndarray, counting: np.ndarray) -> None:
        pass

    def row(self, i: int, steps: float) -> dict[str, Any]:
        return {"positional_rms": None, "kidnapped": 0}

    def clear(self, done: np.ndarray) -> None:
        pass

    def summary(self, rows: list[dict[str, Any]]) -> dict[str, float]:
        return {}


class PlainAdapter:
    """Any Gymnasium env: φ from ``env.features_key``, no measures of its own, one evaluation
    from the training start."""

    goal = "the goal"
    has_pose = False
    can_kidnap = False
    episode_columns = tuple(c for c in EPISODE_COLUMNS if c not in ENV_COLUMNS)

    def __init__(self, env_cfg: DictConfig) -> None:
        self.env_cfg = env_cfg

    def loop_keys(self) -> dict[str, tuple[str, ...]]:
        return {"obs_keys": (self.env_cfg.features_key,), "info_keys": ()}

    def step_info(self, info: dict, done: np.ndarray) -> dict[str, np.ndarray]:
        return {}

    def sample_info(
        self, obs: Any, info: dict, done: np.ndarray, step_info: dict[str, np.ndarray]
    ) -> dict[str, np.ndarray]:
        return step_info

    def episode_info(self, envs: VectorEnv) -> dict[str, list[float]]:
        return {}

    def eval_starts(self, eval_cfg: DictConfig) -> dict[str, dict[str, Any]]:
        return {"train_start": {}}

    def eval_keys(self) -> dict[str, tuple[str, ...]]:
        return self.loop_keys()

    def eval_feature_state(self, train_envs: VectorEnv, theta: str) -> Any:
        return None

    def load_eval_state(self, envs: VectorEnv, state: Any) -> None:
        pass

    def eval_measures(self, n: int) -> EvalMeasures:
        return _NoEvalMeasures()

    def arena(self, envs: VectorEnv) -> tuple[np.ndarray, Any] | None:
        return None


# -- the homing world ------------------------------------------------------------------------------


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
        return {
            "positional_rms": float(np.sqrt(self.pos2[i] / steps)),
            "kidnapped": int(self.moved[i]),
        }

    def clear(self, done: np.ndarray) -> None:
        self.pos2[done], self.moved[done] = 0, False

    def summary(self, rows: list[dict[str, Any]]) -> dict[str, float]:
        return {
            "positional_rms": float(np.mean([r["positional_rms"] for r in rows])),
            "kidnapped_share": float(np.mean([r["kidnapped"] for r in rows])),
        }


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
        return {**step_info, "nrb": final_observation(obs, info, done, "nrb").reshape(-1)}

    def episode_info(self, envs: VectorEnv) -> dict[str, list[float]]:
        return {"sigma2": sigma2(envs)}

    def eval_starts(self, eval_cfg: DictConfig) -> dict[str, dict[str, Any]]:
        # no learning: σ̂² stays fixed too; the training start whatever start training drew
        frozen = {"sigma2_freeze_after": 0, "start": "train"}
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


# -- the one choice --------------------------------------------------------------------------------


def adapter_for(env_cfg: DictConfig) -> EnvAdapter:
    """The one place an env's kind is chosen: ``env.homing`` (true where a saved config
    predates the key) picks the homing adapter, anything else the plain one."""
    if env_cfg.get("homing", True):
        return HomingAdapter(env_cfg)
    return PlainAdapter(env_cfg)
