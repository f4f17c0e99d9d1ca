#!/usr/bin/env bash
# MountainCar, SPEC §6 from scratch: the α study on study seeds (seed 0), the final at each
# algorithm's best α₀ on fresh seeds (seed 1000), the reports and the per-run table.
# Resumable: run it again after an interruption (resume=auto skips finished jobs).
# Extra arguments go to both sweeps, e.g. hydra/launcher=submitit_slurm (docs/reproduce.md).
set -euo pipefail
cd "$(dirname "$0")/../.."
OUT=${OUT:-outputs/reproduce/mountaincar}
BIN=${BIN:-.venv/bin}

$BIN/homing-train -m +experiment=param_study env=mountaincar resume=auto hydra.sweep.dir=$OUT/study "$@"
$BIN/homing-report $OUT/study                                   # study.png, study_best.csv
$BIN/homing-train -m +experiment=final env=mountaincar final.best=$OUT/study/report/study_best.csv \
  resume=auto hydra.sweep.dir=$OUT/final "$@"
$BIN/homing-report $OUT/final                                   # final.md: the answer rows
$BIN/python scripts/tidy_tables.py $OUT/final --out $OUT/tables/mountaincar_final.csv
cp $OUT/study/report/study_points.csv $OUT/tables/mountaincar_study.csv
TORCH_HOMING_EVIDENCE=$OUT/tables $BIN/python tests/test_results_drift.py   # the answer rows, recomputed
echo "report: $OUT/final/report/final.md; tables: $OUT/tables/mountaincar_final.csv, $OUT/tables/mountaincar_study.csv"
