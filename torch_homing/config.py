"""Structured (dataclass) configs for the Hydra trainer.

Registered in Hydra's ConfigStore as schemas, so a misspelt key or a wrong type in a YAML file or
a command-line override fails at once with Hydra's message naming the key. Defaults are the
paper's Table 1 (SPEC §3).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from hydra.core.config_store import ConfigStore
from omegaconf import MISSING


@dataclass
class AlgoConfig:
    """How λ_t is chosen (``torch_homing.conj.LambdaSpec``)."""

    name: str = MISSING
    form: str = "hs"  # hs | fr | pr | hs_true_gradient | fixed
    lam: float = 0.0  # the fixed λ of Sarsa(λ)
    bounds: str = "clip"  # clip (eq. 61) | xi (eq. 62) | none
    xi: float = 0.01
    trace: str = "accumulating"  # accumulating (the paper's) | replacing | dutch (true online)
    # SPEC §1's reading of eq. 54 (torch_homing.loss.READINGS): gradient (λ from g over the whole
    # θ, θ ← θ + αδe) | paper (λ from the state features and the state trace, only θ(a_t) moves)
    reading: str = "gradient"
    # expert overrides of the reading's parts (null: as the reading says; under reading=paper a
    # contradicting part fails): gradient | state (λ from φ_t, φ_{t-1}, eq. 54's notation)
    lambda_from: str | None = None
    update_rows: str | None = None  # all: θ ← θ + αδe | taken: only θ(a_t), eq. 53/56


@dataclass
class FeaturesConfig:
    """φ(s) made by the trainer from a raw Box observation (``torch_homing.transforms``)."""

    kind: str = "none"  # none: the env gives φ under features_key | tile_coding | rbf
    n_tilings: int = 8  # tile_coding
    tiles: list[int] = field(default_factory=lambda: [8])  # per dimension, or one for all
    centers: list[int] = field(default_factory=lambda: [5])  # rbf: per dimension, or one
    sigma: float | None = None  # rbf width in unit-box coordinates (None: the centre spacing)
    low: list[float] | None = None  # None: the observation space's bounds (must be finite)
    high: list[float] | None = None


@dataclass
class EnvConfig:
    """Which Gymnasium env each run gets, and its constructor arguments."""

    name: str = MISSING
    id: str = MISSING
    homing: bool = True  # the env reports pose, route errors and the reactive layer
    features_key: str = "features"  # the observation entry that holds φ(s) (or the raw input)
    features: FeaturesConfig = field(default_factory=FeaturesConfig)
    kwargs: dict[str, Any] = field(default_factory=dict)
    eval_kwargs: dict[str, Any] = field(default_factory=dict)  # overrides for random-start eval


@dataclass
class LoggerConfig:
    """Where the measures go: a ``torchrl.record.loggers`` logger, plus the CSV tables."""

    name: str = "tensorboard"
    backend: str = "tensorboard"  # tensorboard | csv | wandb | mlflow | none
    csv: bool = True  # episodes.csv, the table homing-report reads
    project: str = "torch-homing"  # wandb project, mlflow experiment
    offline: bool = False  # wandb: write under <run>/wandb only, send nothing
    tracking_uri: str | None = None  # mlflow (None: <run>/mlruns)
    sample_episodes: list[int] = field(
        default_factory=lambda: [1, -2, -1]
    )  # -1 = last, -2 = middle
    sample_runs: list[int] = field(default_factory=lambda: [0])
    plots: bool = True


@dataclass
class EvalConfig:
    """After-learning evaluation (SPEC §3): no learning, ε-greedy only, θ = the runs' mean."""

    episodes: int = 100
    epsilon: float | None = None  # None: the last training ε
    random_starts: bool = True  # also evaluate from random start poses
    # mean: θ = the runs' mean θ (SPEC §3) | per_run: each run's own θ (independent learners can
    # learn different paths, and the mean of two good Q functions need not be a good one)
    theta: str = "mean"
    success_steps: list[int] = field(default_factory=lambda: [175, 185])
    # kidnapped robot (SPEC §6): from the training start, moved to a random free pose at this
    # step (homing env; null: no kidnapped evaluation)
    kidnap_step: int | None = 60


@dataclass
class TrainConfig:
    algo: AlgoConfig = field(default_factory=AlgoConfig)
    env: EnvConfig = field(default_factory=EnvConfig)
    logger: LoggerConfig = field(default_factory=LoggerConfig)
    eval: EvalConfig = field(default_factory=EvalConfig)

    episodes: int = 500  # EP
    runs: int = 10  # independent agents trained side by side
    seed: int = 0
    device: str = "cpu"  # cpu | cuda | cuda:N
    dtype: str = "float32"
    alpha0: float = 2e-6  # α_0 ≈ 1/(EP·n)
    n0: float = 0.75  # n_0 as a fraction of EP (α schedule)
    epsilon0: float = 0.5
    n0_epsilon: float = 0.5  # n_0ε as a fraction of EP (ε schedule)
    tau: float = 1.0  # Gibbs temperature
    gamma: float = 1.0
    gibbs_weight: float = 0.5  # π = w·Gibbs + (1−w)·ε-greedy (SPEC §3: ½ and ½)
    bias: bool = False
    # learn on φ − (running mean of φ) with a bias: a preconditioner, not the paper's (see
    # torch_homing.qnet.LinearQNetwork and docs/learning.md)
    feature_centering: bool = False
    # the centred bias's input: rms (its steps match the informative features') | mean_norm (‖μ‖)
    centering_bias: str = "rms"
    # workers: a few processes (vector_workers; 0: one per core plus one, at most one per
    # run) that step slices of the envs | sync: all in this process | async: one per run |
    # native: the id's batched twin, one env for all runs (classic control's default)
    vector: str = "workers"
    vector_workers: int = 0
    pipeline: bool = True  # process envs step while the learner updates (the same results)
    torch_threads: int = 1  # intra-op threads of the learner (its tensors are small)
    checkpoint_every: int = 25  # episodes (of the slowest run) between checkpoints; 0 = only at end
    # path to a checkpoint (.pt) or a run folder; "auto": this run's own folder if it holds a
    # checkpoint (a fresh start if not, nothing to do if it finished): restarts a whole sweep
    resume: str | None = None
    stop_after_episodes: int | None = None  # testing aid: stop (and checkpoint) after N episodes
    progress: bool = True


def register_configs() -> None:
    """Put the schemas into Hydra's ConfigStore (YAML files under conf/ extend them)."""
    cs = ConfigStore.instance()
    cs.store(name="train_schema", node=TrainConfig)
    cs.store(group="algo", name="algo_schema", node=AlgoConfig)
    cs.store(group="env", name="env_schema", node=EnvConfig)
    cs.store(group="logger", name="logger_schema", node=LoggerConfig)
