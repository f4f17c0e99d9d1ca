#!/usr/bin/env bash
# The larger homing α study (issue 13): the reduced one (30 episodes, 4 seeds) bracketed no
# optimum. 3 alphas x 4 seeds x 150 episodes, the env's 1000-step cap, every algorithm x trace.
# Rerun to continue (resume=auto; checkpoints every 5 episodes).
set -u
cd "$(dirname "$0")"
export MUJOCO_GL=egl
mkdir -p outputs; git rev-parse HEAD > outputs/commit_homing_study150.txt
echo "$(date -Is) start" >> outputs/homing_study150.log
nice -n 19 .venv/bin/homing-train -m +experiment=param_study env=khepera_homing tuning=calibrated \
  'study.alphas=[0.005,0.01,0.02]' study.seeds_per_alpha=4 episodes=150 env.kwargs.max_episode_steps=1000 \
  checkpoint_every=5 resume=auto hydra.sweep.dir=outputs/param_study/khepera_calibrated_150 >> outputs/homing_study150.log 2>&1
echo "$(date -Is) end: exit $?" >> outputs/homing_study150.log
