#!/usr/bin/env bash
# The parameter studies of issue 13, from this fixed worktree (commit in commit.txt).
# Rerun the same script to continue: every job resumes with resume=auto in its own folder.
set -u
cd "$(dirname "$0")"
export MUJOCO_GL=egl
git rev-parse HEAD > outputs/commit.txt
run() {  # name, overrides...
  local name=$1; shift
  echo "$(date -Is) start $name: homing-train -m +experiment=param_study $*" >> outputs/studies.log
  .venv/bin/homing-train -m +experiment=param_study "$@" resume=auto \
      hydra.sweep.dir=outputs/param_study/$name >> outputs/$name.log 2>&1
  echo "$(date -Is) end $name: exit $?" >> outputs/studies.log
}
# done 05:31 (24 jobs, exit 0): run mountaincar env=mountaincar
run khepera_calibrated env=khepera_homing tuning=calibrated checkpoint_every=5
