"""Acrobot's study step: the dense products against the binary-input ones, timed in turns.

``homing-train +experiment=param_study env=acrobot`` (20,736 tile features per action and the
bias, 9 α₀ x 20 seeds = 180 runs in one batch), TD-conj hs with dutch traces, one episode of
``--steps`` steps, with ``env.features.sparse=false`` (every product over all features) and
``true`` (over the 17 ones of u, ``TDConjLoss(binary_inputs=True)``), ``--rounds`` times each in
turns: wall seconds per batched step (the loop's own ``wall_time``, set-up not counted).

    python benchmarks/bench_acrobot.py [--steps 60] [--rounds 2]

``benchmarks/run_all.py`` runs it and prints the ratio binary / dense.
"""

from __future__ import annotations

import argparse
import json
import tempfile

import numpy as np
from hydra import compose, initialize_config_module

from torch_homing.config import register_configs
from torch_homing.trainers.train import train


def study_step(sparse: bool, steps: int) -> float:
    """Wall seconds per batched step of one Acrobot study job (180 runs)."""
    register_configs()
    with initialize_config_module("torch_homing.conf", version_base="1.3"):
        cfg = compose("config", overrides=[
            "+experiment=param_study", "env=acrobot", "+study_algo=td_conj_hs",
            "algo.trace=dutch", "episodes=1", f"env.kwargs.max_episode_steps={steps}",
            f"env.features.sparse={str(sparse).lower()}", "checkpoint_every=0",
        ])  # fmt: skip
    with tempfile.TemporaryDirectory() as tmp:
        out = train(cfg, tmp)
    return out["wall_time"] / out["total_steps"]


def binary_vs_dense(steps: int = 60, rounds: int = 2) -> dict:
    """Seconds per study step with dense and with binary-input products (medians of
    ``rounds`` in turns), and their ratio."""
    times: dict[str, list[float]] = {"dense": [], "binary": []}
    for _ in range(rounds):
        for name, sparse in (("dense", False), ("binary", True)):
            times[name].append(study_step(sparse, steps))
    median = {k: float(np.median(v)) for k, v in times.items()}
    return {"runs": 180, "steps": steps, "rounds": times, "median_s": median,
            "ratio_binary_to_dense": median["binary"] / median["dense"]}  # fmt: skip


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=60)
    p.add_argument("--rounds", type=int, default=2)
    p.add_argument("--json", default=None)
    args = p.parse_args()
    r = binary_vs_dense(args.steps, args.rounds)
    m = r["median_s"]
    print(f"Acrobot study step, 180 runs: dense {m['dense'] * 1e3:.1f} ms, binary inputs "
          f"{m['binary'] * 1e3:.1f} ms, ratio {r['ratio_binary_to_dense']:.2f}")  # fmt: skip
    if args.json:
        with open(args.json, "w") as f:
            json.dump(r, f, indent=2)


if __name__ == "__main__":
    main()
