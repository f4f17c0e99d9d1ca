#!/usr/bin/env bash
# The homing world, SPEC §6: a 150-episode α study of the final's ten algorithm × trace pairs
# (seed 0, 4 runs per α₀, each pair on the grid that brackets its optimum), then the paper's
# 10 runs × 500 episodes per pair at its best α₀ on fresh seeds (seed 1000) with the
# after-learning evaluations, the reports and the per-run table. Resumable (resume=auto).
# Extra arguments go to every sweep, e.g. hydra/launcher=submitit_slurm (docs/reproduce.md).
set -euo pipefail
cd "$(dirname "$0")/../.."
OUT=${OUT:-outputs/reproduce/homing}
BIN=${BIN:-.venv/bin}
PAIRS="sarsa_lambda_0:dutch:[0.0025,0.005,0.01,0.02] sarsa_lambda_0.4:dutch:[0.005,0.01,0.02,0.04]
sarsa_lambda_0.5:accumulating:[0.005,0.01,0.02,0.04] sarsa_lambda_0.8:dutch:[0.005,0.01,0.02]
sarsa_lambda_0.9:dutch:[0.005,0.01,0.02] sarsa_lambda_0.95:dutch:[0.0025,0.005,0.01,0.02]
td_conj_fr:accumulating:[0.005,0.01,0.02,0.04] td_conj_hs:dutch:[0.005,0.01,0.02,0.04]
td_conj_hs_paper:accumulating:[0.0025,0.005,0.01,0.02] td_conj_pr_paper:dutch:[0.005,0.01,0.02]"

for pair in $PAIRS; do
  IFS=: read -r algo trace alphas <<< "$pair"
  $BIN/homing-train -m +experiment=param_study env=khepera_homing tuning=calibrated \
    +study_algo=$algo algo.trace=$trace "study.alphas=$alphas" study.seeds_per_alpha=4 \
    episodes=150 env.kwargs.max_episode_steps=1000 checkpoint_every=5 resume=auto \
    hydra.sweep.dir=$OUT/study "$@"
done
$BIN/homing-report $OUT/study
for pair in $PAIRS; do
  IFS=: read -r algo trace _ <<< "$pair"
  $BIN/homing-train -m +experiment=final env=khepera_homing tuning=calibrated \
    final.best=$OUT/study/report/study_best.csv +study_algo=$algo algo.trace=$trace \
    checkpoint_every=5 resume=auto hydra.sweep.dir=$OUT/final "$@"
done
$BIN/homing-report $OUT/final
$BIN/python scripts/tidy_tables.py $OUT/final --out $OUT/tables/homing_final.csv
cp $OUT/study/report/study_points.csv $OUT/tables/homing_study.csv
TORCH_HOMING_EVIDENCE=$OUT/tables $BIN/python tests/test_results_drift.py   # the answer rows, recomputed
echo "report: $OUT/final/report/final.md; tables: $OUT/tables/homing_final.csv, $OUT/tables/homing_study.csv"
