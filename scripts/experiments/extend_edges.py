#!/usr/bin/env python3
"""Extend the 150-episode homing study's grid where a best α₀ sits on its edge.

SPEC §6 asks for a grid that brackets each algorithm's optimum. The study ran α₀ = 0.005, 0.01,
0.02; where one of the final's ten algorithm x trace pairs is best at an end, this runs the next
α₀ beyond it (0.0025 then 0.00125 below, 0.04 then 0.08 above) for that pair, with the same
seeds (seed=0, env seeds 0-3) and settings, in its own sweep folder per α₀, and repeats until
no pair of the ten is at an open edge. Every finished folder goes into one report:
khepera_calibrated_150/report_final10 (its study_best.csv is the final's final.best).
Resumable: each job is resume=auto; rerun to continue. Runs with this worktree's code (2d4e543).
"""

import csv
import datetime
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
STUDY = HERE / "outputs/param_study"
MAIN = STUDY / "khepera_calibrated_150"
OUT = MAIN / "report_final10"
REPORT = "/work/exp3/.venv/bin/homing-report"  # the report code of the chain (29e5c4c)
LOG = HERE / "outputs/homing_study150.log"
# label in study_best.csv -> +study_algo, for the final's ten pairs (label, trace)
TEN = {
    ("TD(0)", "dutch"): "sarsa_lambda_0", ("TD(0.4)", "dutch"): "sarsa_lambda_0.4",
    ("TD(0.8)", "dutch"): "sarsa_lambda_0.8", ("TD(0.9)", "dutch"): "sarsa_lambda_0.9",
    ("TD(0.95)", "dutch"): "sarsa_lambda_0.95", ("TD(0.5)", "accumulating"): "sarsa_lambda_0.5",
    ("TD-conj hs [gradient]", "dutch"): "td_conj_hs",
    ("TD-conj pr [paper]", "dutch"): "td_conj_pr_paper",
    ("TD-conj fr [gradient]", "accumulating"): "td_conj_fr",
    ("TD-conj hs [paper]", "accumulating"): "td_conj_hs_paper",
}
FOLDER = {a: "sarsa_lambda_0.0" if a == "sarsa_lambda_0" else a for a in TEN.values()}  # algo.name
LOWER, UPPER = [0.0025, 0.00125], [0.04, 0.08]


def log(msg: str) -> None:
    with open(LOG, "a") as f:
        f.write(f"{datetime.datetime.now().isoformat(timespec='seconds')} extend_edges: {msg}\n")


def finished(path: Path) -> bool:
    results = path / "results.json"
    return results.exists() and '"status": "finished"' in results.read_text()


def folders() -> tuple[list[Path], int]:
    """Every finished folder of the ten pairs (main study and extensions), and how many of the
    ten main jobs are finished."""
    mains = [MAIN / f"{FOLDER[a]}_{t}" for (_, t), a in TEN.items()]
    done = [p for p in mains if finished(p)]
    ext = sorted(p for d in STUDY.glob("khepera_calibrated_150_ext_*") for p in d.iterdir()
                 if p.is_dir() and finished(p))
    return done + ext, len(done)


def report() -> list[dict]:
    paths, _ = folders()
    subprocess.run([REPORT, *map(str, paths), "--out", str(OUT)], check=True,
                   stdout=subprocess.DEVNULL)
    with open(OUT / "study_best.csv") as f:
        return list(csv.DictReader(f))


def next_alpha(row: dict) -> float | None:
    grid = [float(a) for a in row["alphas"].split()]
    edge = row["edge"]
    side = LOWER if edge.startswith("lowest") else UPPER if edge.startswith("highest") else []
    return next((a for a in side if not any(abs(a - g) < 1e-12 for g in grid)), None)


def train(alpha: float, trace: str, algos: list[str]) -> None:
    log(f"α₀ = {alpha:g}, {trace}: {', '.join(algos)}")
    subprocess.run([
        "nice", "-n", "19", str(HERE / ".venv/bin/homing-train"), "-m", "+experiment=param_study",
        "env=khepera_homing", "tuning=calibrated", f"study.alphas=[{alpha:g}]",
        "study.seeds_per_alpha=4", "episodes=150", "env.kwargs.max_episode_steps=1000",
        "checkpoint_every=5", "resume=auto",
        f"hydra.sweep.dir=outputs/param_study/khepera_calibrated_150_ext_{alpha:g}",
        f"algo.trace={trace}", f"+study_algo={','.join(algos)}",
    ], cwd=HERE, check=True, stdout=open(LOG, "a"), stderr=subprocess.STDOUT)


def main() -> int:
    while True:
        _, mains_done = folders()
        if mains_done == 0:
            time.sleep(60)
            continue
        todo: dict[tuple[float, str], list[str]] = {}
        for row in report():
            key = (row["algorithm"], row["trace"])
            if key in TEN and row["edge"] and (alpha := next_alpha(row)) is not None:
                todo.setdefault((alpha, row["trace"]), []).append(TEN[key])
        if todo:
            for (alpha, trace), algos in sorted(todo.items()):
                train(alpha, trace, algos)
            continue
        if mains_done == len(TEN):
            log(f"no open edge left; report in {OUT}")
            return 0
        time.sleep(120)  # the rest of the ten still run


if __name__ == "__main__":
    sys.exit(main())
