#!/usr/bin/env bash
# The 150-episode homing study's job for TD(0.5) with accumulating traces: the control of the
# paper-faithful hs (accumulating, reading=paper) in the 10 x 500 final (SPEC §6: a TD(λ) at hs's
# mean λ, same trace kind). Same settings and sweep folder as run_homing_study150_final10.sh.
# flock: a second start (the chain) waits for a running one, then finds the job finished.
set -u
cd "$(dirname "$0")"
export MUJOCO_GL=egl
echo "$(date -Is) start control" >> outputs/homing_study150.log
flock outputs/control.lock nice -n 19 .venv/bin/homing-train -m +experiment=param_study env=khepera_homing tuning=calibrated \
  'study.alphas=[0.005,0.01,0.02]' study.seeds_per_alpha=4 episodes=150 env.kwargs.max_episode_steps=1000 \
  checkpoint_every=5 resume=auto hydra.sweep.dir=outputs/param_study/khepera_calibrated_150 \
  algo.trace=accumulating +study_algo=sarsa_lambda_0.5 >> outputs/homing_study150.log 2>&1
echo "$(date -Is) control: exit $?" >> outputs/homing_study150.log
