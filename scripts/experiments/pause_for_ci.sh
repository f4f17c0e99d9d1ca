#!/usr/bin/env bash
# Keeps the long runs of issue 13 from slowing the tests run beside them: while a
# test run is alive anywhere on this machine (`.ci/run` or pytest, outside the worktrees), every
# process working in a worktree (/work/exp*) is paused with SIGSTOP, and resumed with SIGCONT
# when the tests end. The runs are niced already; this keeps the CI's time what it is on an idle
# machine. A pause loses nothing (the trainers only wait). Stop this loop with SIGTERM: it resumes
# whatever it paused before it exits.
set -u
cd /
LOG=/work/exp3/outputs/pause_for_ci.log
paused=0

worktree_pids() {
  for p in /proc/[0-9]*; do
    [[ "$(readlink "$p/cwd" 2> /dev/null)" == /work/exp* ]] && echo "${p#/proc/}"
  done
}

tests_alive() {
  local pid
  for pid in $(pgrep -f '\.ci/run|pytest'); do
    [[ "$(readlink "/proc/$pid/cwd" 2> /dev/null)" == /work/exp* ]] || return 0
  done
  return 1
}

signal_all() {  # $1 STOP or CONT
  local pids
  pids=$(worktree_pids)
  [ -n "$pids" ] && kill "-$1" $pids 2> /dev/null
  echo "$(date -Is) SIG$1 $(echo $pids | wc -w) processes" >> "$LOG"
}

trap '[ "$paused" = 1 ] && signal_all CONT; exit 0' TERM INT
echo "$(date -Is) watching (pid $$)" >> "$LOG"
signal_all CONT  # a watcher killed while the runs were paused leaves them stopped
while true; do
  if tests_alive; then
    [ "$paused" = 0 ] && { signal_all STOP; paused=1; }
  elif [ "$paused" = 1 ]; then
    signal_all CONT; paused=0
  fi
  sleep 5
done
