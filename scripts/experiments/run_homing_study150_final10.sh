#!/usr/bin/env bash
# The homing α study at 150 episodes (issue 13), first for the ten algorithm x trace pairs the
# 10 x 500 final will run (SPEC §6, <= 10 jobs): the six TD(λ) with the tuning's dutch traces
# (one trace kind for every TD(λ): settings other than α identical), each conj form in its best
# variant of the reduced study (hs [gradient] dutch, fr [gradient] accumulating, pr [paper]
# dutch), and the paper-faithful hs (accumulating, reading=paper). Same sweep folder and
# settings as run_homing_study150.sh, which completes the other 14 pairs afterwards.
# Rerun to continue (resume=auto; checkpoints every 5 episodes).
set -u
cd "$(dirname "$0")"
export MUJOCO_GL=egl
mkdir -p outputs; git rev-parse HEAD > outputs/commit_homing_study150.txt
COMMON=(+experiment=param_study env=khepera_homing tuning=calibrated
  'study.alphas=[0.005,0.01,0.02]' study.seeds_per_alpha=4 episodes=150 env.kwargs.max_episode_steps=1000
  checkpoint_every=5 resume=auto hydra.sweep.dir=outputs/param_study/khepera_calibrated_150)
echo "$(date -Is) start final10" >> outputs/homing_study150.log
nice -n 19 .venv/bin/homing-train -m "${COMMON[@]}" algo.trace=dutch \
  +study_algo=sarsa_lambda_0,sarsa_lambda_0.4,sarsa_lambda_0.5,sarsa_lambda_0.8,sarsa_lambda_0.9,sarsa_lambda_0.95,td_conj_hs,td_conj_pr_paper \
  >> outputs/homing_study150.log 2>&1
echo "$(date -Is) dutch part: exit $?" >> outputs/homing_study150.log
nice -n 19 .venv/bin/homing-train -m "${COMMON[@]}" algo.trace=accumulating \
  +study_algo=td_conj_fr,td_conj_hs_paper >> outputs/homing_study150.log 2>&1
echo "$(date -Is) accumulating part: exit $?" >> outputs/homing_study150.log
