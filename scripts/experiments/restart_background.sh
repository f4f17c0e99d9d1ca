#!/usr/bin/env bash
# Session start: resume the long runs of issue 13 (each is resumable, resume=auto), unless they
# still run (they may outlive a session: a second copy would run the same jobs twice).
# 1. the homing study's last grid extension (/work/exp2/extend_edges.py, under its lock)
# 2. the homing 10 x 500 final, a two-slot queue (/work/exp3/run_homing_final.sh); its hs [paper]
#    job waits for 1 (the lock), the other nine read outputs/study_best_nine.csv
# 3. a watcher that starts Acrobot's study (/work/exp4) once the final's ten jobs are finished
if pgrep -f "bin/homing-train" > /dev/null || pgrep -f "run_homing_final|extend_edges" > /dev/null; then
  echo "still running, nothing started:"; pgrep -af "run_homing|extend_edges|homing-train -m" | cut -c1-160
  exit 0
fi
cd /work/exp2 && setsid nohup flock outputs/extend.lock .venv/bin/python extend_edges.py \
  >> outputs/extend_edges.out 2>&1 &
sleep 5  # the lock is taken before the final's hs [paper] job asks for it
cd /work/exp3 && setsid nohup ./run_homing_final.sh > /dev/null 2>&1 &
sleep 2
FINAL_PID=$(pgrep -f "bash ./run_homing_final.sh" | head -1)
cd /work/exp4 && setsid nohup ./run_after_homing.sh "$FINAL_PID" > /dev/null 2>&1 &
echo "started: extend_edges, the homing final (pid $FINAL_PID), the Acrobot watcher"
echo "logs: /work/exp2/outputs/homing_study150.log, /work/exp3/outputs/homing_final.log,"
echo "      /work/exp3/outputs/homing_final_<algo>_<trace>.log, /work/exp4/outputs/after_homing.log"
