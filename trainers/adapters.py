"""Where the loop, the evaluation, the plots, the summary and the report meet an env's own
measures: one adapter per kind of env, chosen once from ``cfg.env`` by :func:`adapter_for`.

An env that reports nothing but its reward and its end uses :class:`PlainAdapter`. An env with
measures of its own (a pose, route errors, a feature map to freeze, starts to evaluate from)
plugs in by writing one adapter that follows :class:`EnvAdapter`, as
:class:`~torch_homing.trainers.homing.HomingAdapter` does, and a branch in :func:`adapter_for`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Protocol

import numpy as np
from omegaconf import DictConfig

from torch_homing.trainers.metrics import EPISODE_COLUMNS

if TYPE_CHECKING:
    from gymnasium.vector import VectorEnv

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


def adapter_for(env_cfg: DictConfig) -> EnvAdapter:
    """The one place an env's kind is chosen: ``env.homing`` (true where a saved config
    predates the key) picks the homing adapter, anything else the plain one."""
    if env_cfg.get("homing", True):
        from torch_homing.trainers.homing import HomingAdapter

        return HomingAdapter(env_cfg)
    return PlainAdapter(env_cfg)
