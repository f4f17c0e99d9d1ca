#!/usr/bin/env python3
"""Acrobot's chain, split over both cores (session 13): acrobot_chain.py's steps, reordered.

Core 1: the study's last three jobs (run_acrobot_study.sh, already running: pgid 17511), then
its report, grid edges (acrobot_chain.extend_edges), then the final of those three jobs.
Core 2 (now): the final of the 21 jobs whose study was complete at the start of session 13, at
the best α₀ of report/study_best.csv (the interim 21-row table; the full report rewrites the
same rows). Then the full final command (resume=auto: every job finished, nothing redone) and
its report. Same worktree, same commit (8bcfa6d), same seeds (final: seed 1000).
"""

import subprocess
import sys
import threading
import time

import acrobot_chain as chain

BEST = chain.REPORT / "study_best.csv"
FINAL_CMD = [str(chain.BIN / "homing-train"), "-m", "+experiment=final", "env=acrobot",
             f"final.best={BEST}", "checkpoint_every=5", "resume=auto",
             f"hydra.sweep.dir={chain.FINAL}"]
READY = ("sarsa_lambda_0,sarsa_lambda_0.4,sarsa_lambda_0.5,sarsa_lambda_0.8,sarsa_lambda_0.9,"
         "sarsa_lambda_0.95,td_conj_hs,td_conj_fr,td_conj_pr,td_conj_hs_paper")


def core2() -> None:
    chain.run([*FINAL_CMD, f"+study_algo={READY}", "algo.trace=accumulating,dutch"])
    chain.run([*FINAL_CMD, "+study_algo=td_conj_fr_paper", "algo.trace=accumulating"])


def main() -> int:
    ready = threading.Thread(target=core2)
    ready.start()
    while chain.pgrep("run_acrobot_study.sh"):
        time.sleep(30)
    chain.log("the study's last jobs are done")
    chain.extend_edges()
    chain.log(f"no open edge left; study report in {chain.REPORT}")
    chain.run([*FINAL_CMD, "+study_algo=td_conj_fr_paper", "algo.trace=dutch"])
    chain.run([*FINAL_CMD, "+study_algo=td_conj_pr_paper", "algo.trace=accumulating,dutch"])
    ready.join()
    chain.run(FINAL_CMD)  # all 24 finished: checks that nothing is missing
    jobs = sorted(p for p in chain.FINAL.iterdir() if p.is_dir() and chain.finished(p))
    chain.run([str(chain.BIN / "homing-report"), *map(str, jobs), "--out",
               str(chain.FINAL / "report")])
    chain.log(f"done: final report in {chain.FINAL / 'report'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
