"""Acrobot's study step: the dense products against the binary-input ones, timed in turns.

``homing-train +experiment=param_study env=acrobot`` (20,736 tile features per action and the
bias, 9 α₀ x 20 seeds = 180 runs in one batch), TD-conj hs with dutch traces, one episode of
``--steps`` steps, with ``env.features.binary_inputs=false`` (every product over all features) and
``true`` (over the 17 ones of u, ``TDConjLoss(binary_inputs=True)``), ``--rounds`` times each in
turns: wall seconds per batched step of the loop (set-up and the final checkpoint not counted).

    python benchmarks/bench_acrobot.py [--steps 60] [--rounds 2]
    python benchmarks/bench_acrobot.py --baseline REV [--steps 60] [--rounds 3]

``benchmarks/run_all.py`` runs it and prints the ratio binary / dense. With ``--baseline``, the
binary-input step of this code against an older commit's (``git archive``, first on
``PYTHONPATH``, as :mod:`bench_default` does), each a fresh process, in turns.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from hydra import compose, initialize_config_module

from torch_homing.config import register_configs
from torch_homing.trainers.train import train


def study_step(binary: bool, steps: int, algo: str = "td_conj_hs", trace: str = "dutch") -> float:
    """Wall seconds per batched step of one Acrobot study job (180 runs): the loop alone
    (``Loop.run``), not the set-up nor the final checkpoint."""
    from torch_homing.trainers import train as train_module

    register_configs()
    with initialize_config_module("torch_homing.conf", version_base="1.3"):
        cfg = compose(
            "config",
            overrides=[
                "+experiment=param_study",
                "env=acrobot",
                f"+study_algo={algo}",
                f"algo.trace={trace}",
                "episodes=1",
                f"env.kwargs.max_episode_steps={steps}",
                f"env.features.binary_inputs={str(binary).lower()}",
                "checkpoint_every=0",
            ],
        )
    run, loop_s = train_module.Loop.run, []

    def timed_run(loop) -> str:
        start = time.perf_counter()
        try:
            return run(loop)
        finally:
            loop_s.append(time.perf_counter() - start)

    train_module.Loop.run = timed_run
    try:
        with tempfile.TemporaryDirectory() as tmp:
            out = train(cfg, tmp)
    finally:
        train_module.Loop.run = run
    return loop_s[0] / out["total_steps"]


def binary_vs_dense(steps: int = 60, rounds: int = 2) -> dict:
    """Seconds per study step with dense and with binary-input products (medians of
    ``rounds`` in turns), and their ratio."""
    times: dict[str, list[float]] = {"dense": [], "binary": []}
    for _ in range(rounds):
        for name, binary in (("dense", False), ("binary", True)):
            times[name].append(study_step(binary, steps))
    median = {k: float(np.median(v)) for k, v in times.items()}
    return {
        "runs": 180,
        "steps": steps,
        "rounds": times,
        "median_s": median,
        "ratio_binary_to_dense": median["binary"] / median["dense"],
    }


def _step_in_process(pythonpath: Path | None, steps: int, algo: str, trace: str) -> float:
    """:func:`study_step` (binary inputs) in a fresh process, with ``pythonpath`` first."""
    env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
    if pythonpath is not None:
        env["PYTHONPATH"] = str(pythonpath)
    cmd = [
        sys.executable,
        __file__,
        "--one",
        "--steps",
        str(steps),
        "--algo",
        algo,
        "--trace",
        trace,
    ]
    out = subprocess.run(cmd, env=env, capture_output=True, text=True, check=True)
    return float(out.stdout.strip().splitlines()[-1])


def versus(
    baseline: str, steps: int = 60, rounds: int = 3, algo: str = "td_conj_hs", trace: str = "dutch"
) -> dict:
    """Seconds per binary-input study step of ``baseline`` and of this code, in turns."""
    from bench_default import baseline_tree

    times: dict[str, list[float]] = {"before": [], "after": []}
    with tempfile.TemporaryDirectory() as tmp:
        tree = baseline_tree(baseline, Path(tmp))
        for _ in range(rounds):
            times["before"].append(_step_in_process(tree, steps, algo, trace))
            times["after"].append(_step_in_process(None, steps, algo, trace))
    median = {k: float(np.median(v)) for k, v in times.items()}
    ratio = median["after"] / median["before"]
    return {
        "baseline": baseline,
        "algo": algo,
        "trace": trace,
        "runs": 180,
        "steps": steps,
        "rounds": times,
        "median_s": median,
        "ratio_after_to_before": ratio,
    }


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=60)
    p.add_argument("--rounds", type=int, default=2)
    p.add_argument("--json", default=None)
    p.add_argument("--baseline", default=None, help="an older commit to time against")
    p.add_argument("--algo", default="td_conj_hs", help="+study_algo (with --baseline)")
    p.add_argument("--trace", default="dutch", help="algo.trace (with --baseline)")
    p.add_argument("--one", action="store_true", help=argparse.SUPPRESS)  # (a versus round)
    args = p.parse_args()
    if args.one:
        import torch

        torch.set_num_threads(1)
        print(study_step(True, args.steps, args.algo, args.trace))
        return
    if args.baseline:
        r = versus(args.baseline, args.steps, args.rounds, args.algo, args.trace)
        m = r["median_s"]
        print(
            f"Acrobot study step, 180 runs, {args.algo} {args.trace}: {args.baseline} "
            f"{m['before'] * 1e3:.1f} ms, this code {m['after'] * 1e3:.1f} ms, ratio "
            f"{r['ratio_after_to_before']:.2f} (rounds: {r['rounds']})"
        )
        if args.json:
            Path(args.json).write_text(json.dumps(r, indent=2))
        return
    r = binary_vs_dense(args.steps, args.rounds)
    m = r["median_s"]
    print(
        f"Acrobot study step, 180 runs: dense {m['dense'] * 1e3:.1f} ms, binary inputs "
        f"{m['binary'] * 1e3:.1f} ms, ratio {r['ratio_binary_to_dense']:.2f}"
    )
    if args.json:
        with open(args.json, "w") as f:
            json.dump(r, f, indent=2)


if __name__ == "__main__":
    main()
