#!/usr/bin/env bash
# Starts Acrobot's study (run_acrobot_study.sh) once the homing chain (pid $1) has exited with
# all ten jobs of the homing final finished; does nothing if the chain was stopped before.
set -u
cd "$(dirname "$0")"
while kill -0 "$1" 2> /dev/null; do sleep 60; done
FINAL=/work/exp3/outputs/final/khepera_homing
n=$(grep -l '"status": "finished"' "$FINAL"/*/results.json 2> /dev/null | wc -l)
mkdir -p outputs
echo "$(date -Is) homing chain $1 gone; $n of 10 final jobs finished" >> outputs/after_homing.log
[ "$n" -ge 10 ] && exec ./run_acrobot_study.sh
