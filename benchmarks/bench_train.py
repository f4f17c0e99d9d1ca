"""Training-loop throughput against the env alone, measured in one run.

For each ``runs``: agent-steps/s of the trainer's own vector env (same kind, same worker
processes) driven by random actions (env only), and of ``homing-train``'s loop (policy +
TD-conj + logging) on it; the ratio is what the learner costs. Episodes never terminate
(ψ_upper > 1), so every run makes ``--steps`` steps (rounded down to equal episodes of at
most 1000). The two are timed in turns (``--rounds`` each) and their medians compared.

    python benchmarks/bench_train.py [--runs 1 10] [--steps 2000] [--vector sync|async|workers]

``benchmarks/run_all.py`` runs it at runs = 1, 10, 32.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time

import numpy as np
from hydra import compose, initialize_config_module

from torch_homing.config import register_configs
from torch_homing.trainers import vector
from torch_homing.trainers.train import train


def config(runs: int, steps: int, *overrides: str):
    """The default trainer config for ``runs`` runs of ``steps`` steps, no eval or plots."""
    register_configs()
    episodes = -(-steps // 1000)  # the env's 1000-step limit: equal episodes of at most 1000
    episode = steps // episodes
    with initialize_config_module("torch_homing.conf", version_base="1.3"):
        return compose(
            "config",
            overrides=[
                f"runs={runs}",
                f"episodes={episodes}",
                "eval.episodes=0",
                "progress=false",
                "checkpoint_every=0",
                "logger.plots=false",
                "logger.sample_runs=[]",  # 3 episodes of 500 in a real run: not worth timing
                f"env.kwargs.max_episode_steps={episode}",
                "env.kwargs.psi_upper=1.01",
                *overrides,
            ],
        )


def _make(cfg):
    """The trainer's vector env for ``cfg`` (also with the code of before vector=workers, so
    that older commits can be benchmarked by this script)."""
    if not hasattr(vector, "loop_keys"):
        return vector.make(cfg.env, cfg.runs, cfg.vector)
    keys = vector.loop_keys(cfg.env)
    return vector.make(cfg.env, cfg.runs, cfg.vector, cfg.vector_workers, **keys)


def env_only(cfg, steps: int) -> float:
    """Agent-steps/s of ``cfg``'s vector env (as the trainer makes it) under random actions."""
    envs = _make(cfg)
    try:
        rng = np.random.default_rng(0)
        envs.reset(seed=0)
        envs.step(rng.integers(0, 3, cfg.runs))  # warm up
        start = time.perf_counter()
        for _ in range(steps):
            envs.step(rng.integers(0, 3, cfg.runs))
        elapsed = time.perf_counter() - start
    finally:
        envs.close()
    return steps * cfg.runs / elapsed


def loop(cfg) -> float:
    """Agent-steps/s of ``train(cfg)``'s loop (building the envs is not timed)."""
    with tempfile.TemporaryDirectory() as tmp:
        out = train(cfg, tmp)
    return out["steps_per_second"] * cfg.runs


def bench(runs: int, steps: int, *overrides: str, rounds: int = 2) -> dict[str, float]:
    """The loop, its own vector env alone, and (for process envs) the envs in this process.

    The loop and the env alone are timed in turns, ``rounds`` times each, and the ratio is
    taken between their medians, so that both sides see the same machine (it is shared)."""
    cfg = config(runs, steps, *overrides)
    loops, envs = [], []
    for _ in range(rounds):
        loops.append(loop(cfg))
        envs.append(env_only(cfg, steps))
    trained, alone = float(np.median(loops)), float(np.median(envs))
    workers, local = cfg.get("vector_workers"), 0
    if not workers and hasattr(vector, "default_split"):  # this process steps `local` envs
        local, workers = vector.default_split(runs)
    elif not workers:  # the code of before the local slice
        workers = getattr(vector, "default_workers", lambda r: 0)(runs)
    out = {
        "runs": runs,
        "steps_per_run": steps,
        "vector": cfg.vector,
        "workers": workers if cfg.vector == "workers" else None,
        "local_envs": local if cfg.vector == "workers" else None,
        "env_steps_per_s": alone,
        "train_steps_per_s": trained,
        "ratio": trained / alone,
        "rounds": {"train": loops, "env": envs},
    }
    if cfg.vector != "sync":  # one core, no messages: what the processes must beat
        sync = env_only(config(runs, steps, *overrides, "vector=sync"), steps)
        out |= {"env_sync_steps_per_s": sync, "ratio_to_sync_env": trained / sync}
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--runs", type=int, nargs="+", default=[1, 10])
    p.add_argument("--steps", type=int, default=2000, help="steps per run")
    p.add_argument("--vector", default=None, help="the vector env kind (default: the config's)")
    p.add_argument("--rounds", type=int, default=2, help="turns of loop and env-only each")
    p.add_argument("--json", default=None)
    args = p.parse_args()
    extra = [f"vector={args.vector}"] if args.vector else []
    results = []
    print(
        f"{'runs':>5}{'env-only steps/s':>18}{'train steps/s':>15}{'ratio':>8}"
        f"{'env-only in 1 process':>23}"
    )
    for runs in args.runs:
        r = bench(runs, args.steps, *extra, rounds=args.rounds)
        results.append(r)
        sync = r.get("env_sync_steps_per_s", float("nan"))
        print(
            f"{runs:>5}{r['env_steps_per_s']:>18.0f}{r['train_steps_per_s']:>15.0f}"
            f"{r['ratio']:>8.2f}{sync:>23.0f}"
        )
    if args.json:
        with open(args.json, "w") as f:
            json.dump(results, f, indent=2)


if __name__ == "__main__":
    main()
