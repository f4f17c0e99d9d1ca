#!/usr/bin/env bash
# Stream Q(λ) against TD-conj with an MLP on a classic-control env (issue 41,
# docs/streaming.md): the same streaming learner (examples/stream_q.py: mlp_q 32 × 32, ObGD
# κ = 2, Watkins Q-learning, observation and reward normalisation, the time input), the
# algorithms differing only in λ_t; `sarsa` is Sarsa(0.8) without those ingredients.
#   study: each of STUDY_ALGOS at each α of ALPHAS ("algo:α,α" gives an algorithm its own),
#          4 runs on study seed 100, STUDY_STEPS steps per run;
#   final: each algorithm at its study's best α (FINAL="algo=α ..."), 8 runs on seed 1000,
#          STEPS steps per run.
# ENV: CartPole-v1 (default) or Acrobot-v1. A cell is one CSV (one row per finished episode)
# and is skipped once written (resumable per cell); JOBS cells run at once. About 10 min per
# 4-run cell of 100k steps and 16 min per 8-run cell on one core.
# Then: python scripts/tidy_stream.py OUT > docs/evidence/stream_<env>_runs.csv
set -euo pipefail
cd "$(dirname "$0")/../.."
ENV=${ENV:-CartPole-v1}
OUT=${OUT:-outputs/reproduce/stream_$ENV}
PY=${PY:-.venv/bin/python}
PART=${1:-study}
ALPHAS=${ALPHAS:-"0.3 1 3"}
STUDY_ALGOS=${STUDY_ALGOS:-"stream_q hs fr"}
FINAL=${FINAL:-"stream_q=1 hs=1 fr=1"}
STEPS=${STEPS:-100000}
STUDY_STEPS=${STUDY_STEPS:-$STEPS}
JOBS=${JOBS:-2}
mkdir -p "$OUT"

cells() {
  if [ "$PART" = study ]; then
    for entry in $STUDY_ALGOS; do
      algo=${entry%%:*}
      alphas=$ALPHAS
      [ "$entry" = "$algo" ] || alphas=${entry#*:}
      for a in ${alphas//,/ }; do echo "study $algo $a 4 100 $STUDY_STEPS"; done
    done
  else
    for cell in $FINAL; do echo "final ${cell%%=*} ${cell#*=} 8 1000 $STEPS"; done
  fi
}

run_cell() { # run_cell PHASE ALGO ALPHA RUNS SEED STEPS
  local csv="$OUT/$1_$2_a$3_s$5.csv"
  [ -f "$csv" ] && return 0
  "$PY" examples/stream_q.py --env "$ENV" --algo "$2" --alpha "$3" --runs "$4" --seed "$5" \
    --steps "$6" --out "$csv.part" --summary && mv "$csv.part" "$csv"
}
export -f run_cell
export OUT PY ENV
cells | xargs -P "$JOBS" -L 1 bash -c 'run_cell "$@"' _
