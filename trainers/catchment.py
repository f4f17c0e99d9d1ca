"""Catchment evaluation: how a homing policy does from a fixed grid of starts over the room.

The visual-homing field's measures (docs/benchmark.md), for any policy (a trained run's agent,
the classical snapshot homing of :mod:`torch_homing.envs.snapshot_homing`, the shortest-route
oracle, its linear imitations of :mod:`torch_homing.envs.imitation`): one episode from every
start of a grid over the free floor (every ``spacing`` m × ``headings`` headings, clear of walls
and furniture by the robot radius + 3 cm, the IR layer silent, and not already
home-at-perspective at the route table's σ̂², as the env's random starts), and per start the
outcome, steps, path length, the shortest route's steps (:mod:`torch_homing.envs.routes`) and
the angle between the first ``first_move_steps`` steps' displacement and the shortest route's.

Summaries, each with a 95 % interval over the starts (the independent units): **return ratio**
(share home within ``max_steps``; Wilson), **share within 1.25 × the shortest route** (Wilson),
**median route efficiency** (shortest / actual steps, 0 for a start that did not get home;
distribution-free order-statistic interval), **average angular error** of the first move (deg;
Student t). A map (``catchment.png``) shows the room from above with each start coloured by its
route efficiency, failures marked.

Command: ``homing-catchment <job folder>`` (or ``python -m torch_homing.trainers.catchment``);
the trainer runs it after learning with ``eval.catchment.enabled=true``.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from torch_homing.envs import geometry as geo

__all__ = [
    "Policy",
    "CatchmentSettings",
    "grid_starts",
    "run_catchment",
    "summarise",
    "draw_map",
    "AgentPolicy",
    "evaluate_job_folder",
    "after_learning",
    "main",
]

FILES = ("catchment.json", "catchment.csv", "catchment.png")
#: the published grid's ground truth: shortest routes at this σ̂² for every policy
ROUTE_SIGMA2 = 0.0045


class Policy(Protocol):
    """What the evaluation drives: ``reset`` at each start, then an action per observation.

    ``obs`` is the env's observation, ``info`` its info (``info["pose"]`` is the true pose: a
    visual method must not read it; the shortest-route oracle does)."""

    name: str

    def reset(self, obs: dict, info: dict) -> None: ...

    def __call__(self, obs: dict, info: dict) -> int: ...


@dataclass(frozen=True)
class CatchmentSettings:
    """The grid and the episode limit (``eval.catchment`` in the trainer's config)."""

    spacing: float = 0.15
    headings: int = 4
    max_steps: int = 400
    first_move_steps: int = 13  # ~10 cm of travel
    seed: int = 0
    #: ``(x0, x1, y0, y1)``: grid and planner in this part of the room only (quick checks)
    region: tuple[float, float, float, float] | None = None
    #: σ̂² of the shortest routes' home set (None: the evaluated env's own), so that policies
    #: evaluated with different σ̂² share one ground truth; episodes end by the env's own test.
    #: The default is the published grid's (docs/benchmark.md): 100 starts with these defaults
    route_sigma2: float | None = ROUTE_SIGMA2

    def __post_init__(self) -> None:
        if not self.spacing > 0:
            raise ValueError(f"catchment spacing must be > 0 m, got {self.spacing}")
        for name in ("headings", "max_steps", "first_move_steps"):
            if int(getattr(self, name)) < 1:
                raise ValueError(f"catchment {name} must be >= 1, got {getattr(self, name)}")
        if self.region is not None:
            x0, x1, y0, y1 = self.region
            if not (x0 < x1 and y0 < y1):
                raise ValueError(
                    f"catchment region must be (x0, x1, y0, y1) with x0 < x1 and "
                    f"y0 < y1, got {self.region}"
                )

    @property
    def bounds(self) -> np.ndarray:
        """``[[x0, x1], [y0, y1]]`` of the grid and the planner (the room, or ``region``)."""
        if self.region is None:
            return geo.ARENA_BOUNDS.copy()
        return np.array(self.region, dtype=float).reshape(2, 2)


def grid_starts(env, table, settings: CatchmentSettings) -> list[tuple[float, float, float]]:
    """The start poses: a grid over the free floor (see the module docstring), centred in the
    room, ``settings.headings`` headings from east, each with a finite shortest route. "Not
    already home" is judged at the route table's σ̂², not the evaluated agent's, so that every
    policy evaluated against one table meets the same starts."""
    from torch_homing.envs.routes import ir_fires

    (x0, x1), (y0, y1) = settings.bounds
    clear = geo.ROBOT_RADIUS + 0.03
    s = settings.spacing
    xs = _centred(x0 + clear, x1 - clear, s)
    ys = _centred(y0 + clear, y1 - clear, s)
    cand = np.array([(x, y) for y in ys for x in xs])
    cand = cand[geo.clearance(env.obstacles, cand) >= clear]
    yaws = [2 * math.pi * k / settings.headings for k in range(settings.headings)]
    poses = np.array([(x, y, float(geo.wrap_angle(a))) for x, y in cand for a in yaws])
    if len(poses) == 0:
        return []
    poses = poses[~ir_fires(env, poses)]
    out, own = [], env.feature_state
    env.feature_state = {**own, "sigma2": table.info["sigma2"]}
    try:
        for p in poses:
            pose = tuple(float(v) for v in p)
            if math.isfinite(table.steps_home(pose)) and env.nrb_at(pose)[0] < env.psi_lower:
                out.append(pose)
    finally:
        env.feature_state = own
    return out


def _centred(low: float, high: float, step: float) -> np.ndarray:
    n = int(math.floor((high - low) / step + 1e-9))
    return (low + high) / 2 + step * (np.arange(n + 1) - n / 2)


def _angle(a: np.ndarray, b: np.ndarray) -> float:
    """Unsigned angle (deg) between two planar vectors."""
    ang = math.atan2(a[0] * b[1] - a[1] * b[0], a[0] * b[0] + a[1] * b[1])
    return abs(math.degrees(ang))


def run_catchment(
    env,
    policy: Policy,
    starts,
    table,
    settings: CatchmentSettings,
    progress: Callable[[int, int], None] | None = None,
) -> list[dict[str, Any]]:
    """One episode of ``policy`` from each start; a row per start (see the module docstring)."""
    rows = []
    k = settings.first_move_steps
    for n, start in enumerate(starts):
        obs, info = env.reset(seed=settings.seed + n, options={"pose": start})
        policy.reset(obs, info)
        xy = [np.asarray(info["pose"][:2], dtype=float)]
        reactive, home = 0, False
        for _ in range(settings.max_steps):
            obs, _, home, _, info = env.step(policy(obs, info))
            xy.append(np.asarray(info["pose"][:2], dtype=float))
            reactive += bool(info["reactive"])
            if home:
                break
        xy = np.array(xy)
        steps = len(xy) - 1
        shortest = float(table.steps_home(start))
        best = table.route(start, k)
        mine = xy[min(k, steps)] - xy[0]
        theirs = best[-1, :2] - best[0, :2]
        rows.append(
            {
                "x": start[0],
                "y": start[1],
                "yaw_deg": math.degrees(start[2]),
                "home": int(home),
                "steps": steps,
                "path_m": float(np.linalg.norm(np.diff(xy, axis=0), axis=1).sum()),
                "shortest": shortest,
                "efficiency": min(1.0, shortest / steps) if home else 0.0,
                "within_125": int(home and steps <= 1.25 * shortest),
                "angle_error_deg": _angle(mine, theirs),
                "reactive_share": reactive / max(steps, 1),
            }
        )
        if progress is not None:
            progress(n + 1, len(starts))
    return rows


def median_ci(values, confidence: float = 0.95) -> tuple[float, float, float]:
    """Median and its distribution-free interval: the order statistics ``x_(l), x_(u)`` with
    ``P(l ≤ B < u) ≥ confidence`` for B ~ Binomial(n, 1/2)."""
    from scipy import stats

    x = np.sort(np.asarray(values, dtype=float))
    n = len(x)
    if n == 0:
        return math.nan, math.nan, math.nan
    med = float(np.median(x))
    lo = int(stats.binom.ppf((1 - confidence) / 2, n, 0.5))
    hi = int(stats.binom.isf((1 - confidence) / 2, n, 0.5))
    lo, hi = max(lo - 1, 0), min(hi, n - 1)  # x_(l) is x[l - 1]
    return med, float(x[lo]), float(x[hi])


def summarise(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """The four measures with their 95 % intervals over the starts, plus counts."""
    from torch_homing.trainers.stats import mean_ci, wilson

    n = len(rows)
    if n == 0:
        raise ValueError("no catchment starts: the grid is empty (use a smaller spacing)")
    home = sum(r["home"] for r in rows)
    within = sum(r["within_125"] for r in rows)
    rr, w = wilson(home, n), wilson(within, n)
    med, lo, hi = median_ci([r["efficiency"] for r in rows])
    ang = mean_ci([r["angle_error_deg"] for r in rows])
    homed = [r["steps"] for r in rows if r["home"]]
    return {
        "starts": n,
        "return_ratio": rr.mean,
        "return_ratio_ci": [rr.low, rr.high],
        "within_125": w.mean,
        "within_125_ci": [w.low, w.high],
        "median_efficiency": med,
        "median_efficiency_ci": [lo, hi],
        "angular_error_deg": ang.mean,
        "angular_error_deg_ci": [ang.low, ang.high],
        "median_steps_home": float(np.median(homed)) if homed else None,
        "median_shortest": float(np.median([r["shortest"] for r in rows])),
        "reactive_share": float(np.mean([r["reactive_share"] for r in rows])),
        "intervals": "95 %: Wilson (shares), order statistics (median), Student t (mean)",
    }


def summary_line(summary: dict[str, Any], name: str = "") -> str:
    """One readable line of :func:`summarise`'s numbers."""

    def iv(key: str, fmt: str = ".2f") -> str:
        lo, hi = summary[f"{key}_ci"]
        return f"{summary[key]:{fmt}} [{lo:{fmt}}, {hi:{fmt}}]"

    who = f"{name}: " if name else ""
    return (
        f"Catchment {who}{summary['starts']} starts: return ratio {iv('return_ratio')}, "
        f"within 1.25x shortest {iv('within_125')}, median route efficiency "
        f"{iv('median_efficiency')}, angular error {iv('angular_error_deg', '.0f')} deg"
    )


def draw_map(rows, env, path: Path, title: str) -> Path:
    """:func:`map_figure` saved to ``path``."""
    figure = map_figure(rows, env, title)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path)
    _close(figure)
    return path


def _close(figure) -> None:
    import matplotlib.pyplot as plt

    plt.close(figure)


def _map_title(name: str, summary: dict[str, Any]) -> str:
    rr, eff = summary["return_ratio"], summary["median_efficiency"]
    return (
        f"{name}\nreturn ratio {rr:.2f}, median route efficiency {eff:.2f}, "
        f"angular error {summary['angular_error_deg']:.0f}°"
    )


def map_figure(rows, env, title: str):
    """The room from above: furniture, each start an arrow coloured by route efficiency (a red
    cross where it did not get home), home and the stored views marked."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle, Rectangle

    fig, ax = plt.subplots(figsize=(6.2, 5.0), dpi=90)
    (x0, x1), (y0, y1) = geo.ARENA_BOUNDS
    ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, lw=2, color="k"))
    for kind, c, s in env.obstacles:
        if kind == "box":
            ax.add_patch(Rectangle(c - s, 2 * s[0], 2 * s[1], color="0.75", zorder=1))
        else:
            ax.add_patch(Circle(c, s[0], color="0.75", zorder=1))
    cmap = plt.get_cmap("viridis")
    for r in rows:
        yaw = math.radians(r["yaw_deg"])
        dx, dy = 0.03 * math.cos(yaw), 0.03 * math.sin(yaw)
        if r["home"]:
            ax.arrow(
                r["x"],
                r["y"],
                dx,
                dy,
                width=0.004,
                head_width=0.012,
                lw=0,
                color=cmap(r["efficiency"]),
                zorder=3,
                length_includes_head=True,
            )
        else:
            ax.plot(
                r["x"] + dx * 0.7, r["y"] + dy * 0.7, "x", color="tab:red", ms=4, mew=1.2, zorder=3
            )
    for i, (px, py, pyaw) in enumerate(env.stored_view_poses()):
        ax.plot(
            px,
            py,
            marker=(3, 0, math.degrees(pyaw) - 90),
            color="k",
            ms=9,
            ls="",
            label="stored views" if i == 0 else None,
            zorder=4,
        )
    hx, hy, _ = geo.HOME_POSE
    ax.plot(hx, hy, "*", color="gold", mec="k", ms=14, label="home", zorder=5)
    sm = plt.cm.ScalarMappable(cmap=cmap, norm=plt.Normalize(0, 1))
    fig.colorbar(sm, ax=ax, fraction=0.04, pad=0.02, label="route efficiency (shortest / steps)")
    ax.plot([], [], "x", color="tab:red", label="not home")
    ax.set_xlim(x0 - 0.02, x1 + 0.02)
    ax.set_ylim(y0 - 0.02, y1 + 0.02)
    ax.set_aspect("equal")
    ax.set_title(title, fontsize=9)
    ax.legend(loc="lower left", fontsize=7, framealpha=0.8)
    ax.set_xticks([])
    ax.set_yticks([])
    fig.tight_layout()
    return fig


def write(folder: Path, name: str, rows, summary, env, extra: dict[str, Any] | None = None):
    """``catchment.json`` (summary and settings), ``catchment.csv`` (a row per start) and
    ``catchment.png`` in ``folder``; returns the map's figure, still open, for other places."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    (folder / FILES[0]).write_text(
        json.dumps({"policy": name, **summary, **(extra or {})}, indent=2)
    )
    with open(folder / FILES[1], "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    figure = map_figure(rows, env, _map_title(name, summary))
    figure.savefig(folder / FILES[2])
    return figure


# ------------------------------------------------------------------------------- agents
class AgentPolicy:
    """A trained linear Q agent, ε-greedy (the after-learning evaluation's policy, SPEC §3)."""

    def __init__(self, q, transform, features_key: str, epsilon: float, seed: int, name: str):
        import torch

        from torch_homing.policy import GibbsEpsilonGreedy

        self.q, self.transform, self.key, self.name = q, transform, features_key, name
        self.run: int | None = None  # which run's θ (None: a mean)
        self.policy = GibbsEpsilonGreedy(gibbs_weight=0.0, seed=seed)
        self.dtype = next(q.parameters()).dtype
        self.eps = torch.full((1,), float(epsilon), dtype=self.dtype)

    def reset(self, obs: dict, info: dict) -> None:
        pass

    def __call__(self, obs: dict, info: dict) -> int:
        import torch

        with torch.no_grad():
            x = torch.as_tensor(np.asarray(obs[self.key]))[None]
            if self.transform is not None:
                x = self.transform.features(x)
            values = self.q(x.to(self.dtype).reshape(1, -1))
            action, _ = self.policy(values, self.eps)
        return int(action[0])


def _env_kwargs(cfg) -> dict[str, Any]:
    from omegaconf import OmegaConf

    kwargs = dict(OmegaConf.to_container(cfg.env.kwargs, resolve=True))
    kwargs.pop("max_episode_steps", None)  # the catchment's own limit
    return {**kwargs, "start": "train", "kidnap_step": None, "sigma2_freeze_after": 0}


def make_env(cfg, feature_state: dict[str, Any]):
    """The homing env of a run's config, its σ̂² frozen at ``feature_state``."""
    if not cfg.env.get("homing", False):
        raise ValueError(f"the catchment evaluation needs the homing world, not env={cfg.env.name}")
    from torch_homing.envs.khepera_homing_v0 import KheperaHomingEnv

    env = KheperaHomingEnv(**_env_kwargs(cfg))
    env.feature_state = dict(feature_state)
    return env


def _evaluate(env, policy: Policy, settings: CatchmentSettings, log=print):
    """Plan, lay out the grid, run: (rows, summary, seconds)."""
    from torch_homing.envs.routes import plan_routes

    started = time.perf_counter()
    table = plan_routes(env, settings.route_sigma2, bounds=_region(settings))
    starts = grid_starts(env, table, settings)
    rows = run_catchment(env, policy, starts, table, settings)
    summary = summarise(rows)
    summary.update(
        settings=vars(settings),
        seconds=round(time.perf_counter() - started, 1),
        steps_total=int(sum(r["steps"] for r in rows)),
        training_start_shortest=float(table.steps_home(geo.START_POSE)),
    )
    log(summary_line(summary, policy.name))
    return rows, summary


def _region(settings: CatchmentSettings) -> np.ndarray | None:
    return None if settings.region is None else settings.bounds


def after_learning(cfg, q, train_envs, adapter, logger, run_dir: Path) -> list[dict[str, Any]]:
    """The trainer's hook (``eval.catchment.enabled``): the agents the evaluation evaluates
    (``eval.theta``: the runs' mean θ with the mean σ̂², the best run's or each run's own θ and
    σ̂²) on the grid. Files in ``run_dir/catchment`` (``catchment/run<k>`` per run), the map
    beside the learning curves (``plots/catchment*.png``) and in the logger, the numbers in
    ``eval.json``; returns one summary per agent."""
    from torch_homing import transforms
    from torch_homing.trainers.evaluate import epsilon_for

    c = cfg.eval.catchment
    region = None if c.region is None else tuple(c.region)
    settings = CatchmentSettings(
        c.spacing,
        c.headings,
        c.max_steps,
        c.first_move_steps,
        cfg.seed + 77_777,
        region,
        c.route_sigma2,
    )
    transform = transforms.from_config(cfg.env, train_envs.single_observation_space)
    summaries = []
    for label, network, feature_state, run in _evaluated_agents(
        cfg, q, train_envs, adapter, logger
    ):
        policy = AgentPolicy(
            network, transform, cfg.env.features_key, epsilon_for(cfg), settings.seed, label
        )
        policy.run = run
        suffix = "" if run is None or cfg.eval.theta == "best" else f"_run{run}"
        env = make_env(cfg, feature_state)
        try:
            rows, summary = _evaluate(env, policy, settings)
            summary["run"] = run
            folder = Path(run_dir) / "catchment" / suffix.lstrip("_")
            figure = write(folder, policy.name, rows, summary, env)  # drawn once, shown thrice
        finally:
            env.close()
        plots = Path(run_dir) / "plots"
        plots.mkdir(exist_ok=True)
        figure.savefig(plots / f"catchment{suffix}.png")
        logger.add_figure(f"plots/catchment{suffix}", figure)
        _close(figure)
        logger.log_scalars(f"eval/catchment{suffix}", _scalars(summary))
        summaries.append({"policy": policy.name, **summary})
    _add_to_eval_json(Path(run_dir), summaries)
    return summaries


def _evaluated_agents(cfg, q, train_envs, adapter, logger):
    """(name, one-run network, feature state, run or None) of each agent ``eval.theta``
    evaluates, as :func:`~torch_homing.trainers.evaluate.evaluate` chooses them."""
    from torch_homing.trainers.evaluate import best_run, mean_network, run_network

    name = cfg.algo.name
    if cfg.eval.theta == "mean":
        mean_state = adapter.eval_feature_state(train_envs, "mean")
        return [(f"{name} (mean θ)", mean_network(q, 1), mean_state, None)]
    own = adapter.eval_feature_state(train_envs, "per_run")
    if cfg.eval.theta == "best":
        chosen = best_run(logger.rows, cfg.runs, int(cfg.eval.best_window))
        runs = [chosen]
    else:
        runs = list(range(cfg.runs))
    return [(f"{name} (run {r})", run_network(q, r, 1), own[r], r) for r in runs]


def _scalars(summary: dict[str, Any]) -> dict[str, float]:
    keys = ("return_ratio", "within_125", "median_efficiency", "angular_error_deg")
    return {k: float(summary[k]) for k in keys}


def _add_to_eval_json(run_dir: Path, summaries: list[dict[str, Any]]) -> None:
    """``eval.json``'s ``catchment``: one summary per evaluated agent (its policy and run)."""
    from torch_homing.trainers.atomic import write_atomic

    path = run_dir / "eval.json"
    data = json.loads(path.read_text()) if path.is_file() else {}
    data["catchment"] = summaries
    write_atomic(path, json.dumps(data, indent=2))


def load_world(run_dir: Path, theta: str = "mean", run: int = 0):
    """(config, Q, run, env) of a finished job folder: its trained Q, the run ``theta`` names
    (None for ``"mean"``; ``"best"``: the run ``eval.theta=best`` picks) and the run's world
    with that run's σ̂² (the runs' mean σ̂² for ``"mean"``, SPEC §3)."""
    import torch
    from omegaconf import OmegaConf

    from torch_homing.trainers.agent import build_q
    from torch_homing.trainers.checkpoint import load_checkpoint
    from torch_homing.trainers.evaluate import best_run

    payload = load_checkpoint(run_dir)
    cfg = OmegaConf.create(payload["config"])
    if not cfg.env.get("homing", True):  # (before the env states: a classic env has no σ̂²)
        raise ValueError(
            f"{run_dir} trained env={cfg.env.name}: the catchment grid is the homing world's "
            "measure; evaluate a homing-train run of env=khepera_homing"
        )
    n_features, n_actions = (int(payload["fingerprint"][k]) for k in ("n_features", "n_actions"))
    q = build_q(cfg, n_features, n_actions, cfg.runs, getattr(torch, cfg.dtype), "cpu")
    q.load_state_dict(payload["q"])
    # each run's env state (under "env" where a wrapper such as the time limit added its own)
    states = [dict(s.get("env", s)["features"]) for s in payload["env_states"]]
    if theta == "mean":
        feature_state = {**states[0]}
        feature_state["sigma2"] = float(np.mean([s["sigma2"] for s in states]))
        return cfg, q, None, make_env(cfg, feature_state)
    if theta not in ("run", "best"):
        raise ValueError(f"theta must be 'mean', 'run' or 'best', got {theta!r}")
    if theta == "best":  # as eval.theta=best: the run that homed most at the end
        run = best_run(payload["rows"], cfg.runs, int(cfg.eval.best_window))
    if not 0 <= run < cfg.runs:
        raise ValueError(f"--run must be in [0, {cfg.runs - 1}] for this folder, got {run}")
    return cfg, q, run, make_env(cfg, states[run])


def load_agent(run_dir: Path, theta: str = "mean", run: int = 0):
    """(config, policy, env) of a finished job folder's agent: the runs' mean θ with the mean
    σ̂² (``theta="mean"``, SPEC §3), run ``run``'s own θ and σ̂² (``"run"``), or those of the
    run ``eval.theta=best`` picks (``"best"``); the env is the run's world with that σ̂²."""
    from torch_homing import transforms
    from torch_homing.trainers.evaluate import epsilon_for, mean_network, run_network

    cfg, q, run, env = load_world(run_dir, theta, run)
    try:
        net = mean_network(q, 1) if run is None else run_network(q, run, 1)
    except ValueError:
        env.close()
        raise
    name = (
        f"{cfg.algo.name} (mean θ of {cfg.runs})" if run is None else f"{cfg.algo.name} (run {run})"
    )
    transform = transforms.from_config(cfg.env, env.observation_space)
    policy = AgentPolicy(net, transform, cfg.env.features_key, epsilon_for(cfg), cfg.seed, name)
    policy.run = run
    return cfg, policy, env


POLICIES = ("agent", "shortest", "snapshot", "imitate-actions", "imitate-values")


def evaluate_job_folder(
    run_dir: Path,
    settings: CatchmentSettings,
    theta: str = "mean",
    run: int = 0,
    out: Path | None = None,
    policy: str = "agent",
    fit_episodes: int = 200,
    fit_gamma: float = 1.0,
) -> dict[str, Any]:
    """Evaluate a finished job folder's agent (or, ``policy``, in the same world, with its env
    settings, σ̂² and snapshots: the shortest-route oracle, classical snapshot homing, or the
    oracle's linear imitation, a probe of the features: :mod:`~torch_homing.envs.imitation`);
    files in ``out`` (default ``run_dir/catchment``, ``catchment-<what>`` otherwise), numbers
    in ``eval.json`` and TensorBoard (the agent's mean θ); ``fit_episodes``: the oracle's episodes
    an ``imitate-*`` policy is fitted to, ``fit_gamma`` the discount of ``imitate-values``."""
    from torch_homing.envs.imitation import fit_oracle_imitation
    from torch_homing.envs.routes import PlannerPolicy, plan_routes
    from torch_homing.envs.snapshot_homing import RunAndTumble

    if policy not in POLICIES:
        raise ValueError(f"policy must be one of {', '.join(POLICIES)}, got {policy!r}")
    run_dir = Path(run_dir)
    if policy == "agent":
        _, agent, env = load_agent(run_dir, theta, run)
    else:  # the job's world and σ̂² only: any Q's job folder serves
        env = load_world(run_dir, theta, run)[3]
    try:
        if policy == "shortest":
            agent = PlannerPolicy(plan_routes(env, settings.route_sigma2, bounds=_region(settings)))
        elif policy == "snapshot":
            agent = RunAndTumble(env.stored_views, seed=settings.seed)
        elif policy.startswith("imitate-"):  # in a region (quick checks) from the grid's starts
            table = plan_routes(env, settings.route_sigma2, bounds=_region(settings))
            starts = None if settings.region is None else grid_starts(env, table, settings)
            target = policy.removeprefix("imitate-")
            agent = fit_oracle_imitation(
                env, table, target, fit_episodes, seed=settings.seed, starts=starts, gamma=fit_gamma
            )
        rows, summary = _evaluate(env, agent, settings)
        if policy.startswith("imitate-"):
            summary.update(
                fit_views=agent.views, fit_agreement=round(agent.agreement, 4), fit_gamma=fit_gamma
            )
        run = getattr(agent, "run", None)
        own = "catchment" if run is None else f"catchment-run{run}"
        folder = out or run_dir / (own if policy == "agent" else f"catchment-{policy}")
        _close(write(folder, agent.name, rows, summary, env))
    finally:
        env.close()
    if policy == "agent" and theta == "mean" and out is None:
        _add_to_eval_json(run_dir, [{"policy": agent.name, **summary, "run": None}])
        _log_tensorboard(run_dir, summary)
    return summary


def _log_tensorboard(run_dir: Path, summary: dict[str, Any]) -> None:
    try:
        from torch.utils.tensorboard import SummaryWriter
    except ImportError:  # tensorboard is a dependency; a trimmed install still gets the files
        return
    writer = SummaryWriter(log_dir=str(run_dir / "tb"))
    for k, v in _scalars(summary).items():
        writer.add_scalar(f"eval/catchment/{k}", v, 0)
    writer.close()


def main(argv: list[str] | None = None) -> int:
    """``homing-catchment JOB_FOLDER``: the catchment evaluation of a trained job folder."""
    p = argparse.ArgumentParser(prog="homing-catchment", description=__doc__.split("\n")[0])
    p.add_argument("job_folder", type=Path, help="a finished homing-train job folder")
    p.add_argument(
        "--theta",
        choices=("mean", "run", "best"),
        default="mean",
        help="the runs' mean θ (SPEC §3), one run's own θ (--run), or the run "
        "eval.theta=best picks",
    )
    p.add_argument("--run", type=int, default=0, help="which run, with --theta run")
    # the defaults are the published 100-start grid (docs/benchmark.md)
    p.add_argument("--spacing", type=float, default=0.15, help="grid spacing (m)")
    p.add_argument("--headings", type=int, default=4, help="headings per grid point")
    p.add_argument("--max-steps", type=int, default=400, help="steps before a start fails")
    p.add_argument(
        "--region",
        type=float,
        nargs=4,
        default=None,
        metavar=("X0", "X1", "Y0", "Y1"),
        help="grid and planner in this part of the room only (m)",
    )
    p.add_argument(
        "--policy",
        choices=POLICIES,
        default="agent",
        help="the run's agent, or in its world the shortest-route oracle, "
        "classical snapshot homing (image-difference run-and-tumble), or a linear Q over the "
        "run's features fitted by least squares to the oracle's actions or action values "
        "(a probe of what the features allow)",
    )
    p.add_argument(
        "--route-sigma2",
        type=float,
        default=ROUTE_SIGMA2,
        help=f"σ̂² of the shortest routes' home set (default: the published grid's "
        f"{ROUTE_SIGMA2}; 0: the evaluated agent's own)",
    )
    p.add_argument(
        "--fit-episodes",
        type=int,
        default=200,
        help="the oracle's episodes that the imitate-* policies are fitted to",
    )
    p.add_argument(
        "--fit-gamma",
        type=float,
        default=1.0,
        help="the discount of imitate-values' target (1: minus the steps home)",
    )
    p.add_argument("--out", type=Path, default=None, help="folder for the files")
    args = p.parse_args(argv)
    from torch_homing.trainers.atomic import describe_io_error, is_io_error
    from torch_homing.trainers.checkpoint import CheckpointError

    try:
        region = None if args.region is None else tuple(args.region)
        settings = CatchmentSettings(
            args.spacing,
            args.headings,
            args.max_steps,
            region=region,
            route_sigma2=args.route_sigma2 or None,
        )
        evaluate_job_folder(
            args.job_folder,
            settings,
            args.theta,
            args.run,
            args.out,
            args.policy,
            args.fit_episodes,
            args.fit_gamma,
        )
    except (ValueError, FileNotFoundError, CheckpointError) as err:
        print(f"homing-catchment: {err}", file=sys.stderr)
        return 2
    except OSError as err:
        if not is_io_error(err):
            raise
        print(f"homing-catchment: {describe_io_error(err)}", file=sys.stderr)
        return 5
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
