#!/usr/bin/env bash
# Session start: resume the long runs of issue 13 (each is resumable, resume=auto), unless they
# still run (they outlive a session's stop: a second copy would run the same jobs twice).
# 1. the homing study's last grid extension (/work/exp2/extend_edges.py, under its lock)
# 2. the homing 10 x 500 final, a two-slot queue (/work/exp3/run_homing_final.sh); its hs [paper]
#    job waits for 1 (the lock), the other nine read outputs/study_best_nine.csv
# 3. Acrobot's chain (/work/exp4/acrobot_chain.py): study, grid edges and final, once the homing
#    final no longer fills both cores
# 4. pause_for_ci.sh: pauses all of them while a test run (.ci/run, pytest) is alive
done_in() { grep -l '"status": "finished"' "$1"/*/results.json 2>/dev/null | wc -l; }
if [ "$(done_in /work/exp3/outputs/final/khepera_homing)" -ge 10 ] &&
   [ "$(done_in /work/exp4/outputs/final/acrobot)" -ge 24 ]; then
  echo "issue 13's runs are complete (homing final 10 of 10, Acrobot final 24 of 24): nothing to start"
  exit 0
fi
if ! pgrep -f pause_for_ci.sh > /dev/null; then  # (it resumes whatever a dead one left paused)
  (cd / && setsid nohup /work/wt/notes/pause_for_ci.sh > /dev/null 2>&1 &)
  echo "started: pause_for_ci.sh"
fi
if pgrep -f "bin/homing-train|run_homing_final|extend_edges|acrobot_chain" > /dev/null; then
  echo "still running, nothing started:"
  pgrep -af "run_homing|extend_edges|acrobot_chain|homing-train -m" | cut -c1-160
  exit 0
fi
cd /work/exp2 && setsid nohup flock outputs/extend.lock .venv/bin/python extend_edges.py \
  >> outputs/extend_edges.out 2>&1 &
sleep 5  # the lock is taken before the final's hs [paper] job asks for it
final=/work/exp3/outputs/final/khepera_homing
if [ "$(done_in $final)" -lt 10 ]; then
  cd /work/exp3 && setsid nohup ./run_homing_final.sh > /dev/null 2>&1 &
  sleep 2
else
  echo "the homing final is complete (10 of 10 finished): not restarted"
fi
cd /work/exp4 && setsid nohup .venv/bin/python acrobot_chain.py >> outputs/acrobot_chain.out 2>&1 &
echo "started: extend_edges, the homing final, Acrobot's chain"
echo "logs: /work/exp3/outputs/homing_final.log, /work/exp3/outputs/homing_final_<algo>_<trace>.log,"
echo "      /work/exp4/outputs/acrobot_chain.log, /work/exp3/outputs/pause_for_ci.log"
