#!/usr/bin/env bash
# The homing world's final comparison (issue 13, SPEC §6) at the paper's scale: 10 runs x 500
# episodes (the 1000-step cap) + 100 evaluation episodes from each start, <= 10 jobs: the six
# TD(λ), five with the tuning's dutch traces and TD(0.5) with accumulating ones (the control of
# the paper-faithful hs: its mean λ, its trace kind), each conj form in its best variant of the
# reduced study (hs [gradient] dutch, fr [gradient] accumulating, pr [paper] dutch) and the
# paper-faithful hs (accumulating, reading=paper), each at its best α₀ of the 150-episode study
# (STUDY_BEST).
# seed=1000 (fresh seeds). Rerun to continue (resume=auto; checkpoints every 5 episodes).
# The ten jobs run as a queue with two slots (one job per core), the likely longest first, so
# no core idles while an odd job out of a sweep runs alone. Each job is its own `-m` call of one
# combination; the sweep's subdir (algo.name_algo.trace) makes the folders those of one sweep.
set -u
cd "$(dirname "$0")"
export MUJOCO_GL=egl
STUDY_BEST=${STUDY_BEST:-/work/exp2/outputs/param_study/khepera_calibrated_150/report/study_best.csv}
export STUDY_BEST
# first the study's grid is extended where a best α₀ sits on its edge (SPEC §6: bracketed);
# extend_edges.py rewrites $STUDY_BEST's report with every finished folder (flock: a running
# one is waited for, then this one finds nothing left to do)
flock /work/exp2/outputs/extend.lock /work/exp2/.venv/bin/python /work/exp2/extend_edges.py || exit 1
mkdir -p outputs; git rev-parse HEAD > outputs/commit_homing_final.txt
echo "$(date -Is) start (queue of 10, 2 slots)" >> outputs/homing_final.log
job() {  # $1 trace, $2 study_algo
  echo "$(date -Is) job $2 $1: start" >> outputs/homing_final.log
  nice -n 19 .venv/bin/homing-train -m +experiment=final env=khepera_homing tuning=calibrated \
    "final.best=$STUDY_BEST" checkpoint_every=5 resume=auto hydra.sweep.dir=outputs/final/khepera_homing \
    hydra.launcher.n_jobs=1 algo.trace="$1" +study_algo="$2" >> "outputs/homing_final_$2_$1.log" 2>&1
  echo "$(date -Is) job $2 $1: exit $?" >> outputs/homing_final.log
}
export -f job
printf '%s\n' "accumulating td_conj_hs_paper" "dutch td_conj_pr_paper" "dutch sarsa_lambda_0" \
  "dutch td_conj_hs" "accumulating td_conj_fr" "accumulating sarsa_lambda_0.5" \
  "dutch sarsa_lambda_0.4" "dutch sarsa_lambda_0.8" "dutch sarsa_lambda_0.9" "dutch sarsa_lambda_0.95" |
  xargs -P 2 -L 1 bash -c 'job "$0" "$1"'
echo "$(date -Is) queue: done" >> outputs/homing_final.log
