#!/usr/bin/env python3
"""Acrobot's half of issue 13, end to end: α study → report → grid edges → final → report.

1. Waits until the homing final (/work/exp3) no longer fills both cores: all ten of its jobs
   finished, or its queue has handed out its last job and at most one still runs (so no core
   idles through the final's last job). Exits if the final's queue is gone unfinished.
2. The α study (run_acrobot_study.sh: 24 jobs x 9 α₀ x 20 seeds, seed 0), then its report.
3. SPEC §6's bracket: wherever a best α₀ sits on an end of the grid (or every α₀ diverged: below
   it), the next α₀ beyond it
   (x√2 steps) for that algorithm and trace, same seeds, one folder per α₀
   (outputs/param_study/acrobot_ext_<α₀>); repeats until no best α₀ is at an open edge.
4. The final: every algorithm at its best α₀, 30 runs on fresh seeds (seed 1000), then its report.
Every step is resume=auto: rerun this to continue; nothing finished is redone. Runs with this
worktree's code: f076e75 since session 9 (c59488c before, no job had run), af13d3d from 23:35 UTC and 8bcfa6d from 01:24 UTC in session 12 (the same bits; outputs/commits_acrobot_study.log). Log: outputs/acrobot_chain.log.
"""

import csv
import datetime
import re
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
BIN = HERE / ".venv/bin"
STUDY = HERE / "outputs/param_study"
REPORT = STUDY / "acrobot/report"
FINAL = HERE / "outputs/final/acrobot"
LOG = HERE / "outputs/acrobot_chain.log"
HOMING_FINAL = Path("/work/exp3/outputs/final/khepera_homing")
HOMING_LOG = Path("/work/exp3/outputs/homing_final.log")
LOWER, UPPER = [0.00625, 0.00442], [0.2, 0.283]  # the study grid's x√2 steps, continued


def log(msg: str) -> None:
    with open(LOG, "a") as f:
        f.write(f"{datetime.datetime.now().isoformat(timespec='seconds')} {msg}\n")


def finished(path: Path) -> bool:
    results = path / "results.json"
    return results.exists() and '"status": "finished"' in results.read_text()


def pgrep(pattern: str) -> int:
    out = subprocess.run(["pgrep", "-f", pattern], capture_output=True, text=True).stdout
    return len(out.split())


def wait_for_homing_final() -> bool:
    while True:
        done = sum(finished(p) for p in HOMING_FINAL.iterdir() if p.is_dir())
        if done >= 10:
            return True
        if pgrep("run_homing_final.sh") == 0:
            log(f"the homing final's queue is gone with {done} of 10 jobs finished: not starting")
            return False
        last_start = HOMING_LOG.read_text().rsplit("start (queue of 10", 1)[-1]
        if "job td_conj_hs_paper accumulating: start" in last_start:
            if pgrep("experiment=final env=khepera_homing") <= 1:
                log(f"the homing final runs its last job ({done} of 10 finished): starting")
                return True
        time.sleep(60)


def run(args: list[str]) -> None:
    log(" ".join(args))
    with open(LOG, "a") as out:
        subprocess.run(["nice", "-n", "19", *args], cwd=HERE, check=True, stdout=out,
                       stderr=subprocess.STDOUT)


def study_folders() -> list[Path]:
    dirs = [STUDY / "acrobot", *sorted(STUDY.glob("acrobot_ext_*"))]
    return [p for d in dirs for p in sorted(d.iterdir()) if p.is_dir() and finished(p)]


def report() -> list[dict]:
    run([str(BIN / "homing-report"), *map(str, study_folders()), "--out", str(REPORT)])
    with open(REPORT / "study_best.csv") as f:
        return list(csv.DictReader(f))


def study_algo(label: str) -> str:
    """The +study_algo of a report label: 'TD(0.4)' → sarsa_lambda_0.4, 'TD-conj hs [paper]' →
    td_conj_hs_paper."""
    if m := re.fullmatch(r"TD\(([\d.]+)\)", label):
        return f"sarsa_lambda_{m[1]}"
    m = re.fullmatch(r"TD-conj (\w+) \[(gradient|paper)\]", label)
    if m is None:
        raise ValueError(f"unknown study label {label!r}")
    return f"td_conj_{m[1]}" + ("_paper" if m[2] == "paper" else "")


def next_alpha(row: dict) -> float | None:
    grid = [float(a) for a in row["alphas"].split()]
    # every α₀ diverged: the optimum lies below the grid, as for a best α₀ at its lowest
    side = {"lowest": LOWER, "all": LOWER, "highest": UPPER}.get(row["edge"].split(" ")[0], [])
    return next((a for a in side if not any(abs(a - g) < 1e-12 for g in grid)), None)


def extend_edges() -> None:
    while True:
        todo: dict[tuple[float, str], list[str]] = {}
        for row in report():
            if row["edge"] and (alpha := next_alpha(row)) is not None:
                todo.setdefault((alpha, row["trace"]), []).append(study_algo(row["algorithm"]))
        if not todo:
            return
        for (alpha, trace), algos in sorted(todo.items()):
            run([str(BIN / "homing-train"), "-m", "+experiment=param_study", "env=acrobot",
                 f"study.alphas=[{alpha:g}]", "checkpoint_every=5", "resume=auto",
                 f"hydra.sweep.dir=outputs/param_study/acrobot_ext_{alpha:g}",
                 f"algo.trace={trace}", f"+study_algo={','.join(algos)}"])


def main() -> int:
    if not wait_for_homing_final():
        return 1
    run(["bash", "./run_acrobot_study.sh"])
    extend_edges()
    log(f"no open edge left; study report in {REPORT}")
    run([str(BIN / "homing-train"), "-m", "+experiment=final", "env=acrobot",
         f"final.best={REPORT / 'study_best.csv'}", "checkpoint_every=5", "resume=auto",
         f"hydra.sweep.dir={FINAL}"])
    jobs = sorted(p for p in FINAL.iterdir() if p.is_dir() and finished(p))
    run([str(BIN / "homing-report"), *map(str, jobs), "--out", str(FINAL / "report")])
    log(f"done: final report in {FINAL / 'report'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
