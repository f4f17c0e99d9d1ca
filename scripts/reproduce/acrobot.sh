#!/usr/bin/env bash
# Acrobot, SPEC §6 from scratch: the α study on study seeds (seed 0), the final at each
# algorithm's best α₀ on fresh seeds (seed 1000), the reports and the per-run table.
# Resumable: run it again after an interruption (resume=auto; a checkpoint every 5 episodes).
# Extra arguments go to both sweeps, e.g. hydra/launcher=submitit_slurm (docs/reproduce.md).
set -euo pipefail
cd "$(dirname "$0")/../.."
OUT=${OUT:-outputs/reproduce/acrobot}
BIN=${BIN:-.venv/bin}

$BIN/homing-train -m +experiment=param_study env=acrobot checkpoint_every=5 resume=auto \
  hydra.sweep.dir=$OUT/study "$@"
$BIN/homing-report $OUT/study
$BIN/homing-train -m +experiment=final env=acrobot final.best=$OUT/study/report/study_best.csv \
  checkpoint_every=5 resume=auto hydra.sweep.dir=$OUT/final "$@"
$BIN/homing-report $OUT/final
$BIN/python scripts/tidy_tables.py $OUT/final --out $OUT/tables/acrobot_final.csv
cp $OUT/study/report/study_points.csv $OUT/tables/acrobot_study.csv
TORCH_HOMING_EVIDENCE=$OUT/tables $BIN/python tests/test_results_drift.py   # the answer rows, recomputed
echo "report: $OUT/final/report/final.md; tables: $OUT/tables/acrobot_final.csv, $OUT/tables/acrobot_study.csv"
