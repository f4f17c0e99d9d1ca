#!/usr/bin/env bash
# Issue 13's homing chain, resumable at every stage (rerun it after an interruption):
# 1. the 150-episode α study of the final's ten algorithm x trace pairs (/work/exp2 @ 2d4e543):
#    the final10 script, then TD(0.5) accumulating, the paper-faithful hs's control;
# 2. its report (this worktree's homing-report) over those ten folders -> study_best.csv;
# 3. the 10 x 500 final on fresh seeds at their best α₀ (this worktree, run_homing_final.sh).
set -u
cd "$(dirname "$0")"
export MUJOCO_GL=egl
STUDY=/work/exp2/outputs/param_study/khepera_calibrated_150
/work/exp2/run_homing_study150_final10.sh
/work/exp2/run_homing_study150_control.sh
PAIRS=(sarsa_lambda_0.0_dutch sarsa_lambda_0.4_dutch sarsa_lambda_0.5_accumulating sarsa_lambda_0.8_dutch
  sarsa_lambda_0.9_dutch sarsa_lambda_0.95_dutch td_conj_hs_dutch td_conj_pr_paper_dutch
  td_conj_fr_accumulating td_conj_hs_paper_accumulating)
for p in "${PAIRS[@]}"; do
  [ -f "$STUDY/$p/results.json" ] || { echo "$(date -Is) study job $p unfinished: stop" >> outputs/homing_chain.log; exit 1; }
done
mkdir -p outputs
.venv/bin/homing-report "${PAIRS[@]/#/$STUDY/}" --out "$STUDY/report_final10" >> outputs/homing_chain.log 2>&1 || exit 1
STUDY_BEST="$STUDY/report_final10/study_best.csv" ./run_homing_final.sh
