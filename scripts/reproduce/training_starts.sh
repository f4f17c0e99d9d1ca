#!/usr/bin/env bash
# The training-start lever (issue 39, docs/benchmark.md): the default agent (bare homing-train:
# Sarsa(0.98), dutch traces, tuning=default, 150 episodes) trained from each choice of
# env.kwargs.start, 4 independent runs each (one job, seed 2000, runs=4), every run evaluated
# from the training start (eval.theta=per_run, 10 episodes) and on the published 100-start
# catchment grid. ARMS picks the arms (two chains in parallel: ARMS="train random" and
# ARMS="mix curriculum"); resumable (resume=auto), a finished step is skipped.
# About 25 min per arm on 2 cores.
set -euo pipefail
cd "$(dirname "$0")/../.."
OUT=${OUT:-outputs/reproduce/training_starts}
BIN=${BIN:-.venv/bin}
ARMS=${ARMS:-train random mix curriculum}
RUNS=4

for arm in $ARMS; do
  dir=$OUT/starts_$arm
  [ -f "$dir/results.json" ] || $BIN/homing-train env.kwargs.start="$arm" runs=$RUNS seed=2000 \
    eval.theta=per_run checkpoint_every=5 progress=false logger=csv resume=auto \
    hydra.run.dir="$dir"
  for run in $(seq 0 $((RUNS - 1))); do
    grid=$OUT/grid/starts_${arm}_run$run
    [ -f "$grid/catchment.json" ] || $BIN/homing-catchment "$dir" --theta run --run "$run" \
      --out "$grid"
  done
done
