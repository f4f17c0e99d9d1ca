#!/usr/bin/env bash
# The homing world as a benchmark (docs/benchmark.md): every row of the catchment grid. It trains
# the homing final's TD-conj hs [gradient, dutch] and TD(0.95) [dutch], one run per seed
# 1000-1005 at the final's settings, the study's best TD-conj fr [gradient] and the paper's
# hs [paper], both with accumulating traces (seeds 1000-1003), then the flagship (bare homing-train) and its levers, then the feature probes. Each policy is evaluated on the 100-start grid. The two learners are
# compared by SPEC §6 (their maps in one figure), and the per-start table is collected.
# Resumable: a finished training is skipped, an interrupted one continues (resume=auto).
# About 8 h on one core for the twenty learners, 2 h more for the rest.
set -euo pipefail
cd "$(dirname "$0")/../.."
OUT=${OUT:-outputs/reproduce/catchment}
BIN=${BIN:-.venv/bin}
GRID="--spacing 0.15 --headings 4 --max-steps 400 --route-sigma2 0.0045"
FINAL="tuning=calibrated runs=1 episodes=500 env.kwargs.max_episode_steps=1000 vector=sync
eval.theta=per_run eval.episodes=10 logger=csv"

train() { # train NAME [OVERRIDES...]: the run folder OUT/NAME, skipped once finished
  local dir=$OUT/$1
  shift
  [ -f "$dir/results.json" ] || $BIN/homing-train "$@" checkpoint_every=5 progress=false \
    resume=auto hydra.run.dir="$dir"
}
grid() { # grid RUN POLICY [homing-catchment ARGS...]: RUN's catchment into OUT/grid/POLICY
  $BIN/homing-catchment "$OUT/$1" $GRID --out "$OUT/grid/$2" "${@:3}"
}
best() { # best RUN PREFIX: the run eval.theta=best picks, as OUT/grid/PREFIX_run<N>
  grid "$1" "$2_best" --theta best
  local n
  n=$(sed -n 's/.*"policy": ".*(run \([0-9]*\))".*/\1/p' "$OUT/grid/$2_best/catchment.json")
  rm -rf "$OUT/grid/$2_run$n" && mv "$OUT/grid/$2_best" "$OUT/grid/$2_run$n"
}

for seed in 1000 1001 1002 1003 1004 1005; do
  tag=$([ $seed = 1000 ] && echo "" || echo "_s$seed")
  # shellcheck disable=SC2086  # FINAL is a list of overrides
  train hs_s$seed $FINAL seed=$seed algo=td_conj_hs algo.trace=dutch alpha0=0.02
  grid hs_s$seed "td_conj_hs_dutch$tag" --theta run --run 0
  # shellcheck disable=SC2086
  train td095_s$seed $FINAL seed=$seed algo=sarsa_lambda algo.lam=0.95 algo.trace=dutch \
    alpha0=0.005
  grid td095_s$seed "sarsa_lambda_0.95_dutch$tag" --theta run --run 0
done
for seed in 1000 1001 1002 1003; do # the study's best TD-conj here: fr, accumulating traces
  tag=$([ $seed = 1000 ] && echo "" || echo "_s$seed")
  # shellcheck disable=SC2086
  train fr_s$seed $FINAL seed=$seed algo=td_conj_fr algo.trace=accumulating alpha0=0.02
  grid fr_s$seed "td_conj_fr$tag" --theta run --run 0
done
for seed in 1000 1001 1002 1003; do # the paper's hs: accumulating traces, reading=paper
  tag=$([ $seed = 1000 ] && echo "" || echo "_s$seed")
  # shellcheck disable=SC2086
  train hs_paper_s$seed $FINAL seed=$seed algo=td_conj_hs_paper algo.trace=accumulating \
    alpha0=0.005
  grid hs_paper_s$seed "td_conj_hs_paper$tag" --theta run --run 0
done
$BIN/python -m torch_homing.trainers.report.catchment_versus \
  --a "$OUT"/grid/td_conj_fr "$OUT"/grid/td_conj_fr_s* \
  --b "$OUT"/grid/sarsa_lambda_0.95_dutch "$OUT"/grid/sarsa_lambda_0.95_dutch_s* \
  --names "TD-conj fr [gradient]" "TD(0.95) [dutch]" | tee "$OUT/versus.md"
$BIN/python -m torch_homing.trainers.report.catchment_versus \
  --a "$OUT"/grid/td_conj_hs_dutch "$OUT"/grid/td_conj_hs_dutch_s* \
  --b "$OUT"/grid/sarsa_lambda_0.95_dutch "$OUT"/grid/sarsa_lambda_0.95_dutch_s* \
  --names "TD-conj hs [gradient, dutch, ours]" "TD(0.95) [dutch]" \
  --montage "$OUT/final_learners.png" | tee -a "$OUT/versus.md"
$BIN/python -m torch_homing.trainers.report.catchment_versus \
  --a "$OUT"/grid/td_conj_hs_paper "$OUT"/grid/td_conj_hs_paper_s* \
  --b "$OUT"/grid/sarsa_lambda_0.95_dutch "$OUT"/grid/sarsa_lambda_0.95_dutch_s* \
  --names "TD-conj hs [paper]" "TD(0.95) [dutch]" | tee -a "$OUT/versus.md"

train flagship # the default: Sarsa(0.98), dutch, 2 runs x 150 episodes, seed 0
grid flagship flagship_run0 --theta run --run 0
grid flagship flagship_run1 --theta run --run 1
grid flagship flagship_mean_theta --theta mean
grid flagship shortest_route --policy shortest
grid flagship snapshot_run_and_tumble --policy snapshot
train flagship_e300 episodes=300
best flagship_e300 flagship_300_episodes
for lever in lambda0.9:algo.lam=0.9 lambda0.8:algo.lam=0.8 greedy:epsilon0=0.0 alpha_flat:n0=10 \
  strips4:env.kwargs.feature_strips=4,alpha0=0.0025 no_reactive:env.kwargs.reactive=false; do
  IFS=: read -r name overrides <<<"$lever"
  train flagship_$name ${overrides//,/ }
  [ "$name" = no_reactive ] || best flagship_$name flagship_$name # its σ̂² changes the grid
done

for strips in 1 4; do # the probes: a linear Q fitted to the shortest-route oracle
  train probe_s$strips episodes=2 runs=1 eval.episodes=1 env.kwargs.feature_strips=$strips
  grid probe_s$strips imitate_actions_s$strips --policy imitate-actions
  grid probe_s$strips imitate_values_s$strips --policy imitate-values
done
for gamma in 0.98 0.9; do
  grid probe_s1 imitate_values_s1_gamma$gamma --policy imitate-values --fit-gamma $gamma
done

$BIN/python scripts/tidy_tables.py "$OUT"/grid/* --catchment --out "$OUT/tables/catchment_starts.csv"
echo "comparison: $OUT/versus.md; maps: $OUT/final_learners.png, $OUT/grid/*/catchment.png"
echo "table: $OUT/tables/catchment_starts.csv"
