#!/usr/bin/env bash
# The training-start lever (issue 39, docs/benchmark.md): the default agent (bare homing-train:
# Sarsa(0.98), dutch traces, tuning=default, 150 episodes) trained from each choice of
# env.kwargs.start, 4 independent runs per job (runs=4) and one job per seed in SEEDS, every
# run evaluated from the training start (eval.theta=per_run, 10 episodes) and on the published
# 100-start catchment grid; then each arm against start=train (levers.md, runs.csv).
# ARMS picks the arms (e.g. two chains in parallel: ARMS="train random" and ARMS="mix
# curriculum", then REPORT=1 alone); resumable (resume=auto), a finished step is skipped.
# About 25 min per job on 2 cores.
set -euo pipefail
cd "$(dirname "$0")/../.."
OUT=${OUT:-outputs/reproduce/training_starts}
BIN=${BIN:-.venv/bin}
ARMS=${ARMS:-train random mix curriculum}
SEEDS=${SEEDS:-2000 2001}
RUNS=4

grids() { # grids ARM: every run's catchment folder of the arm, in seed and run order
  for seed in $SEEDS; do for run in $(seq 0 $((RUNS - 1))); do
    echo "$OUT/grid/starts_${1}_s${seed}_run$run"
  done; done
}

for arm in $ARMS; do
  for seed in $SEEDS; do
    dir=$OUT/starts_${arm}_s$seed
    [ -f "$dir/results.json" ] || $BIN/homing-train env.kwargs.start="$arm" runs=$RUNS \
      seed="$seed" eval.theta=per_run eval.catchment.enabled=false checkpoint_every=5 \
      progress=false logger=csv \
      resume=auto hydra.run.dir="$dir"
    for run in $(seq 0 $((RUNS - 1))); do
      grid=$OUT/grid/starts_${arm}_s${seed}_run$run
      [ -f "$grid/catchment.json" ] || $BIN/homing-catchment "$dir" --theta run --run "$run" \
        --out "$grid"
    done
  done
done

if [ -n "${REPORT:-}" ]; then # the levers' table: every arm against start=train
  args=()
  for arm in train random mix curriculum; do
    # shellcheck disable=SC2207  # the folders: the arm's jobs, then its runs' grids in order
    args+=(--arm "start=$arm" $(for s in $SEEDS; do echo "$OUT/starts_${arm}_s$s"; done)
      $(grids "$arm"))
  done
  $BIN/python -m torch_homing.trainers.report.levers "${args[@]}" --runs-csv "$OUT/runs.csv" \
    | tee "$OUT/levers.md"
  $BIN/python scripts/tidy_tables.py "$OUT"/grid/* --catchment --out "$OUT/starts.csv"
fi
