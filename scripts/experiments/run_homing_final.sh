#!/usr/bin/env bash
# The homing world's final comparison (issue 13, SPEC §6) at the paper's scale: 10 runs x 500
# episodes (the 1000-step cap) + 100 evaluation episodes from each start, <= 10 jobs: the six
# TD(λ), five with the tuning's dutch traces and TD(0.5) with accumulating ones (the control of
# the paper-faithful hs: its mean λ, its trace kind), each conj form in its best variant of the
# reduced study (hs [gradient] dutch, fr [gradient] accumulating, pr [paper] dutch) and the
# paper-faithful hs (accumulating, reading=paper), each at its best α₀ of the 150-episode study.
# seed=1000 (fresh seeds). Rerun to continue (resume=auto; checkpoints every 5 episodes).
#
# The ten jobs run as a queue with two slots (one job per core), the likely longest first, each
# its own `-m` call of one combination into one sweep folder (subdir algo.name_algo.trace).
# Nine pairs' best α₀ are bracketed: they read a copy of the study report made then
# (outputs/study_best_nine.csv, 13:37 UTC). The paper-faithful hs's grid is still being extended
# (/work/exp2/extend_edges.py): its job waits for that (the extend lock), then reads the report
# extend_edges.py leaves (report_final10/study_best.csv), so it runs at its bracketed α₀ too.
set -u
cd "$(dirname "$0")"
export MUJOCO_GL=egl
mkdir -p outputs; git rev-parse HEAD > outputs/commit_homing_final.txt
echo "$(date -Is) start (queue of 10, 2 slots)" >> outputs/homing_final.log
job() {  # $1 trace, $2 study_algo
  local best="$PWD/outputs/study_best_nine.csv"
  if [ "$2" = td_conj_hs_paper ]; then  # waits for the grid extension, then its report
    flock /work/exp2/outputs/extend.lock /work/exp2/.venv/bin/python /work/exp2/extend_edges.py \
      || { echo "$(date -Is) job $2 $1: extend_edges failed" >> outputs/homing_final.log; return; }
    best=/work/exp2/outputs/param_study/khepera_calibrated_150/report_final10/study_best.csv
  fi
  echo "$(date -Is) job $2 $1: start (final.best=$best)" >> outputs/homing_final.log
  nice -n 19 .venv/bin/homing-train -m +experiment=final env=khepera_homing tuning=calibrated \
    "final.best=$best" checkpoint_every=5 resume=auto hydra.sweep.dir=outputs/final/khepera_homing \
    hydra.launcher.n_jobs=1 algo.trace="$1" +study_algo="$2" >> "outputs/homing_final_$2_$1.log" 2>&1
  echo "$(date -Is) job $2 $1: exit $?" >> outputs/homing_final.log
}
export -f job
printf '%s\n' "dutch td_conj_pr_paper" "dutch sarsa_lambda_0" "dutch td_conj_hs" \
  "accumulating td_conj_fr" "accumulating sarsa_lambda_0.5" "dutch sarsa_lambda_0.4" \
  "dutch sarsa_lambda_0.8" "dutch sarsa_lambda_0.9" "dutch sarsa_lambda_0.95" \
  "accumulating td_conj_hs_paper" |
  xargs -P 2 -L 1 bash -c 'job "$0" "$1"'
echo "$(date -Is) queue: done" >> outputs/homing_final.log
