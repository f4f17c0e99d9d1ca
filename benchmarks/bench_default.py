"""The default ``homing-train`` run, this code against an older commit, timed in turns.

Each round runs the trainer as a subprocess twice, once per code (the older one from a
``git archive`` laid out as the installed package and put first on ``PYTHONPATH``), on the
same fixed budget: the default config with ``episodes`` of exactly ``max_episode_steps`` steps
(ψ above 1, so no episode ends early), no evaluation and no plots. Measured per run:

* agent-steps/s of the training loop (``results.json``: total steps × runs / loop wall time);
* cores used while the loop runs: CPU seconds of the trainer and all its processes (read from
  ``/proc`` every 0.1 s) over the wall time, from the first worker process to the end.

    python benchmarks/bench_default.py --baseline 0d8be07 [--rounds 3] [--steps 1000]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = {
    "torch_homing": "torch_homing",
    "envs": "torch_homing/envs",
    "trainers": "torch_homing/trainers",
    "conf": "torch_homing/conf",
}
TICK = os.sysconf("SC_CLK_TCK")


def baseline_tree(rev: str, into: Path) -> Path:
    """``rev``'s sources laid out as the installed package (pyproject's package-dir)."""
    archive = into / "src.tar"
    with open(archive, "wb") as f:
        subprocess.run(["git", "archive", rev], cwd=ROOT, stdout=f, check=True)
    src = into / "src"
    with tarfile.open(archive) as tar:
        tar.extractall(src, filter="data")
    pkg = into / "pkg"
    for folder, target in PACKAGES.items():
        shutil.copytree(src / folder, pkg / target, dirs_exist_ok=True)
    return pkg


def _tree_cpu(root: int, seen: dict[int, float]) -> float:
    """CPU seconds of ``root`` and its descendants (the last value seen of each process)."""
    parents = {}
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            fields = Path(f"/proc/{entry}/stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        parents[int(entry)] = (int(fields[1]), (int(fields[11]) + int(fields[12])) / TICK)
    for pid, (_, cpu) in parents.items():
        p, depth = pid, 0
        while p in parents and p != root and depth < 20:
            p, depth = parents[p][0], depth + 1
        if p == root:
            seen[pid] = max(seen.get(pid, 0.0), cpu)
    return sum(seen.values())


def run_default(
    pythonpath: Path | None, runs: int, episodes: int, steps: int, extra: list[str]
) -> dict[str, float]:
    """One default training run; its loop rate and the cores its processes used."""
    with tempfile.TemporaryDirectory() as out:
        env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
        if pythonpath is not None:
            env["PYTHONPATH"] = str(pythonpath)
        cmd = [
            sys.executable,
            "-m",
            "torch_homing.trainers.train",
            f"runs={runs}",
            f"episodes={episodes}",
            f"env.kwargs.max_episode_steps={steps}",
            "env.kwargs.psi_upper=1.01",
            "eval.episodes=0",
            "logger.plots=false",
            "progress=false",
            "checkpoint_every=0",
            f"hydra.run.dir={out}",
            *extra,
        ]
        proc = subprocess.Popen(
            cmd, env=env, cwd=out, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE
        )
        seen: dict[int, float] = {}
        start = cpu0 = None
        while proc.poll() is None:
            cpu = _tree_cpu(proc.pid, seen)
            if start is None and len(seen) > 2:  # the trainer and its env processes are up
                start, cpu0 = time.perf_counter(), cpu
            time.sleep(0.1)
        end = time.perf_counter()
        err = proc.stderr.read().decode()
        if proc.returncode != 0:
            raise RuntimeError(f"{' '.join(cmd)} failed:\n{err[-2000:]}")
        results = json.loads((Path(out) / "results.json").read_text())
    cpu = sum(seen.values())
    return {
        "agent_steps_per_s": results["steps_per_second"] * runs,
        "cores_used": (cpu - cpu0) / (end - start) if start else float("nan"),
        "loop_wall_s": results["wall_time"],
    }


def compare(
    baseline: str, rounds: int, runs: int, episodes: int, steps: int, extra: list[str]
) -> dict:
    """``rounds`` × (baseline, this code), alternating; the median of each."""
    with tempfile.TemporaryDirectory() as tmp:
        tree = baseline_tree(baseline, Path(tmp))
        out: dict[str, list[dict[str, float]]] = {"before": [], "after": []}
        for _ in range(rounds):
            out["before"].append(run_default(tree, runs, episodes, steps, extra))
            out["after"].append(run_default(None, runs, episodes, steps, extra))

    def median(label: str, key: str) -> float:
        values = sorted(r[key] for r in out[label])
        return values[len(values) // 2]

    summary = {
        label: {k: median(label, k) for k in ("agent_steps_per_s", "cores_used")} for label in out
    }
    return {
        "baseline": baseline,
        "runs": runs,
        "episodes": episodes,
        "steps": steps,
        "extra": extra,
        "rounds": out,
        "median": summary,
        "speedup": summary["after"]["agent_steps_per_s"] / summary["before"]["agent_steps_per_s"],
    }


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--baseline", required=True, help="the older commit to compare with")
    p.add_argument("--rounds", type=int, default=3)
    p.add_argument("--runs", type=int, default=2, help="the default config's runs")
    p.add_argument("--episodes", type=int, default=2)
    p.add_argument("--steps", type=int, default=1000, help="steps per episode")
    p.add_argument("overrides", nargs="*", help="more Hydra overrides for both sides")
    args = p.parse_args()
    r = compare(args.baseline, args.rounds, args.runs, args.episodes, args.steps, args.overrides)
    for label in ("before", "after"):
        m = r["median"][label]
        print(
            f"{label:>7}: {m['agent_steps_per_s']:7.0f} agent-steps/s, {m['cores_used']:.2f} cores"
        )
    print(f"speed-up: {r['speedup']:.2f}x")


if __name__ == "__main__":
    main()
