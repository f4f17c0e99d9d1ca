"""Structured (dataclass) configs for the Hydra trainer.

Registered in Hydra's ConfigStore as schemas, so a misspelt key or a wrong type in a YAML file or
a command-line override fails at once with Hydra's message naming the key. Defaults are the
paper's Table 1 (SPEC §3).

A choice field is ``Annotated[str, <Literal type>]`` and a numeric field with a range is
``Annotated[float, Range(...)]``: OmegaConf sees the plain type (it cannot check a ``Literal``),
and :func:`validate` checks every annotated field in one pass before any env starts.
"""

from __future__ import annotations

import math
import typing
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields, is_dataclass
from importlib import resources
from typing import Annotated, Any, Literal

from hydra.core.config_store import ConfigStore
from omegaconf import MISSING, DictConfig, OmegaConf

from torch_homing.conj import (
    BoundRule,
    LambdaForm,
    LambdaFrom,
    Reading,
    StepBound,
    TraceKind,
    UpdateRows,
    check_choice,
)
from torch_homing.policy import TieBreak
from torch_homing.qnet import CenterBias

FeatureKind = Literal["none", "tile_coding", "rbf"]
EvalTheta = Literal["mean", "per_run", "best"]
DType = Literal["float32", "float64"]
VectorKind = Literal["workers", "sync", "async", "native"]
QKind = Literal["linear", "mlp"]  # the Q-network (conf/q)
LoggerBackend = Literal["tensorboard", "csv", "wandb", "mlflow", "none"]  # torchrl.record.loggers


class ConfigError(ValueError):
    """A config value outside its range or choices; the message names every bad key."""


@dataclass(frozen=True)
class Range:
    """The interval a numeric field must lie in (``None``: unbounded on that side)."""

    low: float | None = None
    high: float | None = None
    low_open: bool = False  # low itself excluded
    high_open: bool = False

    def __contains__(self, value: float) -> bool:
        if not isinstance(value, (int, float)) or math.isnan(value):
            return False
        if self.low is not None and (value <= self.low if self.low_open else value < self.low):
            return False
        return self.high is None or (value < self.high if self.high_open else value <= self.high)

    def __str__(self) -> str:
        if self.high is None:
            return f"{'>' if self.low_open else '>='} {self.low:g}"
        left, right = "(" if self.low_open else "[", ")" if self.high_open else "]"
        return f"in {left}{self.low:g}, {self.high:g}{right}"


POSITIVE = Range(0, low_open=True)
NON_NEGATIVE = Range(0)
AT_LEAST_ONE = Range(1)
UNIT = Range(0, 1)


@dataclass
class AlgoConfig:
    """How λ_t is chosen (``torch_homing.conj.LambdaSpec``)."""

    name: str = MISSING
    form: Annotated[str, LambdaForm] = "hs"
    lam: Annotated[float, UNIT] = 0.0  # the fixed λ of Sarsa(λ)
    bounds: Annotated[str, BoundRule] = "clip"  # clip (eq. 61) | xi (eq. 62) | none
    xi: Annotated[float, Range(0, 1, high_open=True)] = 0.01
    # accumulating (the paper's) | replacing | dutch (true online)
    trace: Annotated[str, TraceKind] = "accumulating"
    # SPEC §1's reading of eq. 54 (torch_homing.conj.READINGS): gradient (λ from g over the whole
    # θ, θ ← θ + αδe) | paper (λ from the state features and the state trace, only θ(a_t) moves)
    # | state_lambda, taken_row (each part of paper alone)
    reading: Annotated[str, Reading] = "gradient"
    # 0.3's two parts of a reading (null: as the reading says), with a warning until 0.5:
    # gradient | state, and all | taken
    lambda_from: Annotated[str | None, LambdaFrom] = None
    update_rows: Annotated[str | None, UpdateRows] = None
    # advantage learning's κ (Baird 1999): δ − κ(max_b Q(s,b) − Q(s,a)) widens the action gap;
    # with every λ form and trace kind (0: plain TD)
    action_gap: Annotated[float, Range(0, 1, high_open=True)] = 0.0
    # none | obgd: the streaming paper's bound on each step (α shrinks where α κ max(|δ|,1) ‖e‖₁
    # passes 1), with every λ form; not with the dutch trace
    step_bound: Annotated[str, StepBound] = "none"
    kappa: Annotated[float, POSITIVE] = 2.0  # ObGD's κ


@dataclass
class QConfig:
    """The Q-network over φ(s) (``torch_homing.nets``): linear (the paper's) or an MLP."""

    kind: Annotated[str, QKind] = "linear"
    hidden: list[int] = field(default_factory=lambda: [32, 32])  # mlp: units per hidden layer
    layer_norm: bool = True  # mlp: each hidden layer normalised (the streaming paper's)
    sparsity: Annotated[float, Range(0, 1, high_open=True)] = 0.9  # mlp: zeroed inputs per unit


@dataclass
class FeaturesConfig:
    """φ(s) made by the trainer from a raw Box observation (``torch_homing.transforms``)."""

    # none: the env gives φ under features_key | tile_coding | rbf
    kind: Annotated[str, FeatureKind] = "none"
    n_tilings: Annotated[int, AT_LEAST_ONE] = 8  # tile_coding
    tiles: list[int] = field(default_factory=lambda: [8])  # per dimension, or one for all
    centers: list[int] = field(default_factory=lambda: [5])  # rbf: per dimension, or one
    # rbf width in unit-box coordinates (None: the centre spacing)
    sigma: Annotated[float | None, POSITIVE] = None
    low: list[float] | None = None  # None: the observation space's bounds (must be finite)
    high: list[float] | None = None
    # tile_coding: the learner touches only the entries of u's ones in each product with u
    # (several times faster at thousands of features; the sums' last bits differ from dense)
    binary_inputs: bool = False
    sparse: bool | None = None  # 0.2.0's name of binary_inputs (see RENAMED_KEYS)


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
    backend: Annotated[str, LoggerBackend] = "tensorboard"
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
class CatchmentConfig:
    """The catchment evaluation after learning (homing env; ``torch_homing.trainers.catchment``):
    one episode from every start of a grid over the free floor, with the field's measures."""

    enabled: bool = False
    # the defaults are the published grid (docs/benchmark.md): 100 starts, 400 steps each
    spacing: Annotated[float, POSITIVE] = 0.15  # m between grid points
    headings: Annotated[int, AT_LEAST_ONE] = 4  # per grid point
    max_steps: Annotated[int, AT_LEAST_ONE] = 400  # a start that is not home by then fails
    first_move_steps: Annotated[int, AT_LEAST_ONE] = 13  # the first move: ~10 cm of travel
    region: list[float] | None = None  # [x0, x1, y0, y1]: only this part of the room (tests)
    # σ̂² of the shortest routes (one ground truth for every policy); null: the agent's own
    route_sigma2: Annotated[float | None, POSITIVE] = 0.0045


@dataclass
class EvalConfig:
    """After-learning evaluation (SPEC §3): no learning, ε-greedy only, θ = the runs' mean."""

    episodes: Annotated[int, NON_NEGATIVE] = 100
    epsilon: Annotated[float | None, UNIT] = None  # None: the last training ε
    random_starts: bool = True  # also evaluate from random start poses
    # mean: θ = the runs' mean θ (SPEC §3) | per_run: each run's own θ (independent learners can
    # learn different paths, and the mean of two good Q functions need not be a good one)
    # best: the θ of the one run whose last ``best_window`` training episodes homed most often
    # (ties: fewer steps), the agent a user keeps when training several
    theta: Annotated[str, EvalTheta] = "mean"
    best_window: Annotated[int, AT_LEAST_ONE] = 50
    success_steps: list[int] = field(default_factory=lambda: [175, 185])
    # kidnapped robot (SPEC §6): from the training start, moved to a random free pose at this
    # step (homing env; null: no kidnapped evaluation)
    kidnap_step: Annotated[int | None, AT_LEAST_ONE] = 60
    catchment: CatchmentConfig = field(default_factory=CatchmentConfig)


@dataclass
class StudyConfig:
    """A parameter study in one batch (``+experiment=param_study``): run r learns with
    α₀ = ``alphas[r // seeds_per_alpha]`` and the env seed of its seed index
    ``r % seeds_per_alpha``, so every α meets the same start states (common random numbers)."""

    alphas: list[float] = field(default_factory=list)  # empty: every run learns with alpha0
    seeds_per_alpha: int = 1
    # a run whose largest |θ| passes this has diverged: in a study it stops (the others go on)
    # and the report marks its α as diverged; without a study a divergence stops the job
    divergence_bound: float = 1.0e12
    # per-domain scales and grids of +experiment=param_study, chosen by env.name
    domains: dict[str, Any] = field(default_factory=dict)


@dataclass
class FinalConfig:
    """The final comparison (``+experiment=final``, SPEC §6): every algorithm at the best α₀ its
    parameter study found (``torch_homing.trainers.final``), on fresh seeds."""

    best: str | None = None  # the study report's study_best.csv (its best_alpha0 per algorithm)
    # per-domain scales of +experiment=final, chosen by env.name
    domains: dict[str, Any] = field(default_factory=dict)


@dataclass
class TrainConfig:
    algo: AlgoConfig = field(default_factory=AlgoConfig)
    q: QConfig = field(default_factory=QConfig)
    env: EnvConfig = field(default_factory=EnvConfig)
    logger: LoggerConfig = field(default_factory=LoggerConfig)
    eval: EvalConfig = field(default_factory=EvalConfig)
    study: StudyConfig = field(default_factory=StudyConfig)
    final: FinalConfig = field(default_factory=FinalConfig)

    episodes: Annotated[int, AT_LEAST_ONE] = 500  # EP
    runs: Annotated[int, AT_LEAST_ONE] = 10  # independent agents trained side by side
    seed: Annotated[int, NON_NEGATIVE] = 0
    device: str = "cpu"  # cpu | cuda | cuda:N (checked by validate)
    dtype: Annotated[str, DType] = "float32"
    alpha0: Annotated[float, POSITIVE] = 2e-6  # α_0 ≈ 1/(EP·n)
    # n_0 as a fraction of EP (α schedule; 0: α_0/episode)
    n0: Annotated[float, NON_NEGATIVE] = 0.75
    epsilon0: Annotated[float, UNIT] = 0.5
    n0_epsilon: Annotated[float, NON_NEGATIVE] = 0.5  # n_0ε as a fraction of EP (ε schedule)
    tau: Annotated[float, POSITIVE] = 1.0  # Gibbs temperature
    gamma: Annotated[float, UNIT] = 1.0
    gibbs_weight: Annotated[float, UNIT] = 0.5  # π = w·Gibbs + (1−w)·ε-greedy (SPEC §3: ½ and ½)
    # the greedy part's ties: random (each run's own stream) | first (TorchRL's QValueActor)
    ties: Annotated[str, TieBreak] = "random"
    bias: bool = False
    # learn on φ − (running mean of φ) with a bias: a preconditioner, not the paper's (see
    # torch_homing.qnet.LinearQNetwork and docs/learning.md)
    feature_centering: bool = False
    # the centred bias's input: rms (its steps match the informative features') | mean_norm (‖μ‖)
    centering_bias: Annotated[str, CenterBias] = "rms"
    # workers: a few processes (vector_workers; 0: this process steps a core's share and one
    # worker per other core the rest) that step slices of the envs | sync: all in this
    # process | async: one per run |
    # native: the id's batched twin, one env for all runs (classic control's default)
    vector: Annotated[str, VectorKind] = "workers"
    vector_workers: Annotated[int, NON_NEGATIVE] = 0
    pipeline: bool = True  # process envs step while the learner updates (the same results)
    # intra-op threads of the learner (its tensors are small)
    torch_threads: Annotated[int, AT_LEAST_ONE] = 1
    # episodes (of the slowest run) between checkpoints; 0 = only at end
    checkpoint_every: Annotated[int, NON_NEGATIVE] = 25
    # path to a checkpoint (.pt) or a job folder; "auto": this run's own folder if it holds a
    # checkpoint (a fresh start if not, nothing to do if it finished): restarts a whole sweep
    resume: str | None = None
    # testing aid: stop (and checkpoint) after N episodes
    stop_after_episodes: Annotated[int | None, AT_LEAST_ONE] = None
    progress: bool = True
    # check every setting (each job of a -m sweep) and exit 0 without running or writing
    dry_run: bool = False


#: env arguments that are sizes (pixels, bins, views, physics steps): whole numbers ≥ 1, checked
#: here since a 0 fails only deep in the renderer (with a misleading EGL message)
ENV_SIZES = (
    "camera_width",
    "camera_height",
    "render_width",
    "render_height",
    "bin_size",
    "n_views",
    "frame_skip",
    "max_episode_steps",
)


def _env_size_problems(cfg: Any) -> list[str]:
    problems = []
    for group in ("kwargs", "eval_kwargs"):
        given = OmegaConf.select(cfg, f"env.{group}") if isinstance(cfg, DictConfig) else None
        for name in ENV_SIZES:
            value = (given or {}).get(name)
            if value is not None and (
                isinstance(value, bool) or not isinstance(value, int) or value < 1
            ):
                problems.append(f"env.{group}.{name}={value!r}: must be a whole number >= 1")
    return problems


#: config keys renamed since a released version: old → new (the old name works until 0.4)
RENAMED_KEYS = {"env.features.sparse": "env.features.binary_inputs"}


def upgrade_renamed_keys(cfg: DictConfig) -> None:
    """Move each old key's value to its new name (:data:`RENAMED_KEYS`), with a warning that
    names the new one; the old key is left None, so a run's record holds one name."""
    for old, new in RENAMED_KEYS.items():
        value = OmegaConf.select(cfg, old)
        if value is None:
            continue
        warnings.warn(
            f"{old} is now {new}: use {new}={str(value).lower()} (the old name goes in 0.4)",
            FutureWarning,  # (shown to a command-line user, unlike a DeprecationWarning)
            stacklevel=2,
        )
        OmegaConf.update(cfg, new, value, merge=False)
        OmegaConf.update(cfg, old, None, merge=False)


#: config choices renamed since 0.2.0 by what they are, ``(group, old): new`` (the old name
#: works until 0.4, with a warning naming the new one)
RENAMED_CHOICES = {
    ("tuning", "paper"): "table1",  # Table 1's learning settings as printed
    ("preset", "paper"): "paper_scale",  # the paper's budget: 10 runs x 500 episodes
    ("experiment", "paper"): "paper_figures",  # the Fig. 5-9 comparison sweep
}
#: config groups merged since 0.2.0: old → new (the same choices)
RENAMED_GROUPS = {"paper_algo": "study_algo"}


def renamed_choices(choices: Mapping[str, Any], overrides: Sequence[str] = ()) -> list[str]:
    """A message for each old choice name among Hydra's ``choices`` (``hydra.runtime.choices``)
    and the command line's ``overrides`` (a sweep's lists), naming the new one."""
    used = {(str(k).lstrip("+"), str(v)) for k, v in choices.items() if v is not None}
    for override in overrides:
        key, _, values = str(override).partition("=")
        used |= {(key.lstrip("+~"), v.strip()) for v in values.split(",")}
    messages = [
        f"{group}={old} is now {group}={RENAMED_CHOICES[group, old]} (the old name goes in 0.4)"
        for group, old in sorted(used)
        if (group, old) in RENAMED_CHOICES
    ]
    messages += [
        f"+{old}= is now +{new}= (the groups were merged; the old name goes in 0.4)"
        for old, new in RENAMED_GROUPS.items()
        if any(group == old for group, _ in used)
    ]
    return messages


def _store_renamed_choices(cs: ConfigStore) -> None:
    """The old names of :data:`RENAMED_CHOICES` and :data:`RENAMED_GROUPS` as copies of the new
    configs, so they still compose (every one is a ``_global_`` package)."""
    root = resources.files("torch_homing.conf")
    for (group, old), new in RENAMED_CHOICES.items():
        node = OmegaConf.create((root / group / f"{new}.yaml").read_text(encoding="utf-8"))
        cs.store(group=group, name=old, node=node, package="_global_")
    for old, new in RENAMED_GROUPS.items():
        for path in (root / new).iterdir():
            if path.name.endswith(".yaml"):
                node = OmegaConf.create(path.read_text(encoding="utf-8"))
                cs.store(group=old, name=path.name[:-5], node=node, package="_global_")


def validate(cfg: DictConfig | TrainConfig) -> None:
    """Check every choice and range of the schema (and ``device``) in one pass.

    Raises:
        ConfigError: naming each bad key, its value and what it must be.
    """
    problems = _check_fields(TrainConfig, cfg, "") + _unknown_keys(cfg)
    device = str(OmegaConf.select(cfg, "device") if isinstance(cfg, DictConfig) else cfg.device)
    if not _is_device(device):
        problems.append(f"device={device!r}: must be cpu, cuda or cuda:N")
    features, centering = OmegaConf.select(cfg, "env.features"), cfg.get("feature_centering")
    if (
        features is not None
        and features.get("binary_inputs")
        and (features.get("kind") != "tile_coding" or centering)
    ):
        problems.append(
            f"env.features.binary_inputs=true needs 0/1 inputs: tile coding (env.features.kind="
            f"tile_coding, got {features.get('kind')}) without centring (feature_centering="
            f"false, got {centering}); set env.features.binary_inputs=false"
        )
    problems += _env_size_problems(cfg)
    catchment = OmegaConf.select(cfg, "eval.catchment.enabled")
    if catchment and not OmegaConf.select(cfg, "env.homing"):
        problems.append(
            f"eval.catchment.enabled=true needs the homing world (env.homing=true), not "
            f"env={OmegaConf.select(cfg, 'env.name')}; set eval.catchment.enabled=false"
        )
    problems += _q_problems(cfg)
    if problems:
        raise ConfigError("bad config: " + "; ".join(problems))


def _q_problems(cfg: Any) -> list[str]:
    """What a neural Q (``q.kind`` other than linear) cannot do, each with the fix."""
    kind = OmegaConf.select(cfg, "q.kind") if isinstance(cfg, DictConfig) else cfg.q.kind
    if kind in (None, "linear"):
        return []
    linear_only = {
        "eval.theta=mean": OmegaConf.select(cfg, "eval.theta") == "mean",
        "bias=true": bool(cfg.get("bias")),
        "feature_centering=true": bool(cfg.get("feature_centering")),
        "env.features.binary_inputs=true": bool(
            OmegaConf.select(cfg, "env.features.binary_inputs")
        ),
        f"algo.reading={OmegaConf.select(cfg, 'algo.reading')}": OmegaConf.select(
            cfg, "algo.reading"
        )
        not in (None, "gradient"),
    }
    hidden = OmegaConf.select(cfg, "q.hidden") or []
    problems = [
        f"{what} needs q=linear (a network's rows of u, or a mean of runs' θ), not q={kind}"
        + (": use eval.theta=best or per_run" if what == "eval.theta=mean" else "")
        for what, used in linear_only.items()
        if used
    ]
    if not hidden or any(int(h) < 1 for h in hidden):
        problems.append(f"q.hidden={list(hidden)}: one or more layer widths >= 1")
    return problems


def _check_fields(schema: type, cfg: Any, prefix: str) -> list[str]:
    problems = []
    hints = typing.get_type_hints(schema, include_extras=True)
    for f in fields(schema):
        key, hint = prefix + f.name, hints[f.name]
        value = cfg.get(f.name) if isinstance(cfg, DictConfig) else getattr(cfg, f.name)
        base = typing.get_args(hint)[0] if typing.get_origin(hint) is Annotated else hint
        if is_dataclass(base):
            problems += _check_fields(base, value, key + ".")
            continue
        for rule in getattr(hint, "__metadata__", ()):
            if isinstance(rule, Range):
                if isinstance(value, float) and not math.isfinite(value):
                    problems.append(f"{key}={value!r}: must be a finite number ({rule})")
                elif value is not None and value not in rule:
                    problems.append(f"{key}={value!r}: must be {rule}")
            elif value is not None or f.default is not None:  # None: an optional choice unset
                try:
                    check_choice(key, value, rule)
                except ValueError as err:
                    problems.append(str(err))
    return problems


#: config groups whose keys are free (an env's own arguments) or not the trainer's (Hydra's)
FREE_KEYS = ("env.kwargs", "env.eval_kwargs", "hydra")


def _schema_keys(schema: type | None = None, prefix: str = "") -> dict[str, bool]:
    """Every dotted key of the schema (``TrainConfig``), and whether it is a group of keys (a
    dataclass, expanded); a dict-typed key holds free keys of its own."""
    keys: dict[str, bool] = {}
    hints = typing.get_type_hints(schema or TrainConfig, include_extras=True)
    for f in fields(schema or TrainConfig):
        hint = hints[f.name]
        base = typing.get_args(hint)[0] if typing.get_origin(hint) is Annotated else hint
        keys[prefix + f.name] = is_dataclass(base)
        if is_dataclass(base):
            keys.update(_schema_keys(base, prefix + f.name + "."))
    return keys


def _unknown_keys(cfg: Any) -> list[str]:
    """Keys of ``cfg`` the schema does not have (a ``+key=value`` typo), each with the closest
    key it does have: a misspelt ``+algo.lamda`` would otherwise train with the yaml's λ."""
    if not isinstance(cfg, DictConfig):
        return []
    import difflib

    known = _schema_keys()
    problems = []

    def walk(node: DictConfig, prefix: str) -> None:
        for name in node.keys():
            key = f"{prefix}{name}"
            if key.startswith(FREE_KEYS):
                continue
            if key not in known:
                close = difflib.get_close_matches(key, sorted(known), n=1, cutoff=0.6)
                hint = f"did you mean {close[0]}?" if close else "see homing-train --cfg job"
                problems.append(f"{key}: no such setting ({hint})")
                continue
            child = node._get_node(name)
            if known[key] and isinstance(child, DictConfig) and not child._is_none():
                walk(child, key + ".")

    walk(cfg, "")
    return problems


def _is_device(name: str) -> bool:
    import torch

    try:
        return torch.device(name).type in ("cpu", "cuda", "mps")
    except (RuntimeError, ValueError):
        return False


def _study_runs(alphas: list[float], seeds_per_alpha: int) -> int:
    """``runs`` of a parameter study: ``${study_runs:${study.alphas},${study.seeds_per_alpha}}``."""
    if not alphas:
        raise ValueError("runs=${study_runs:...} needs study.alphas: set study.alphas=[a1,a2,...]")
    return len(alphas) * int(seeds_per_alpha)


def _study_grid(alpha0: float, factors: list[float]) -> list[float]:
    """A grid around a tuning's α₀: ``${study_grid:${alpha0},[0.25,0.5,1,2,4]}``."""
    return [float(alpha0) * float(f) for f in factors]


OmegaConf.register_new_resolver("study_runs", _study_runs, replace=True)
OmegaConf.register_new_resolver("study_grid", _study_grid, replace=True)


def register_configs() -> None:
    """Put the schemas into Hydra's ConfigStore (YAML files under conf/ extend them).

    The schemas sit at the root, outside the ``algo``/``env``/``logger`` groups, so ``--help``
    and tab completion offer only real choices; a group's YAML extends its schema with
    ``- /algo_schema@_here_`` in its defaults list.
    """
    cs = ConfigStore.instance()
    _store_renamed_choices(cs)
    cs.store(name="train_schema", node=TrainConfig)
    cs.store(name="algo_schema", node=AlgoConfig)
    cs.store(name="q_schema", node=QConfig)
    cs.store(name="env_schema", node=EnvConfig)
    cs.store(name="logger_schema", node=LoggerConfig)
