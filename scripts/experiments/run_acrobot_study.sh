#!/usr/bin/env bash
# Acrobot's α study (issue 13) on the active tiles (env.features.sparse, conf/env/acrobot.yaml):
# 24 jobs, each 9 α₀ x 20 seeds, 50 episodes, the 500-step cap; seed 0 (env seeds 0-19).
# Rerun to continue (resume=auto; checkpoints every 5 episodes). Then:
#   homing-report outputs/param_study/acrobot   -> report/study_best.csv for +experiment=final
set -u
cd "$(dirname "$0")"
export MUJOCO_GL=egl
mkdir -p outputs; git rev-parse HEAD > outputs/commit_acrobot_study.txt
echo "$(date -Is) start" >> outputs/acrobot_study.log
nice -n 19 .venv/bin/homing-train -m +experiment=param_study env=acrobot checkpoint_every=5 \
  resume=auto hydra.sweep.dir=outputs/param_study/acrobot >> outputs/acrobot_study.log 2>&1
echo "$(date -Is) end: exit $?" >> outputs/acrobot_study.log
