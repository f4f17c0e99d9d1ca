#!/usr/bin/env bash
# A one-node SLURM cluster on localhost, for trying hydra/launcher=submitit_slurm for real.
#   bash scripts/slurm_local.sh up       # munged + slurmctld + slurmd; waits until the node is idle
#   bash scripts/slurm_local.sh status   # sinfo and squeue of this cluster
#   bash scripts/slurm_local.sh env      # the line to eval so sbatch/sinfo talk to this cluster
#   bash scripts/slurm_local.sh down     # cancels its jobs, stops its daemons, removes its folder
#
# Everything lives in one folder, $SLURM_LOCAL_DIR (default $TMPDIR/torch-homing-slurm, TMPDIR being /tmp where unset): key, config,
# sockets, state, logs. Nothing goes to /etc, no system service is started, and only 127.0.0.1 is
# used, on two free ports chosen at `up` (or SLURM_LOCAL_PORT and SLURM_LOCAL_PORT+1). Clients find
# the cluster through SLURM_CONF=$SLURM_LOCAL_DIR/slurm.conf. `up` and `down` are idempotent.
# Needs the Debian packages `slurmctld slurmd slurm-client munge`, and root (slurmd runs the jobs
# as their submitter). No accounting database: `sacct` answers "accounting storage is disabled",
# and submitit then tells a finished job by its result file (it logs "Bypassing sacct error").
set -euo pipefail

DIR=${SLURM_LOCAL_DIR:-${TMPDIR:-/tmp}/torch-homing-slurm}
CONF=$DIR/slurm.conf
PARTITION=${SLURM_LOCAL_PARTITION:-local}
CLUSTER=torchhoming
# Clients and daemons get SLURM_CONF one command at a time: this script itself must not carry it,
# since `down` finds the cluster's processes (slurmstepd, jobs) by that variable.
on_cluster() { SLURM_CONF=$CONF "$@"; }

die() { echo "slurm_local: $*" >&2; exit 1; }

need_tools() {
  local missing=()
  for tool in munged slurmctld slurmd sinfo sbatch scancel squeue; do
    command -v "$tool" >/dev/null || missing+=("$tool")
  done
  [ ${#missing[@]} = 0 ] ||
    die "missing ${missing[*]}: install them with: apt-get install -y --no-install-recommends slurmctld slurmd slurm-client munge"
  [ "$(id -u)" = 0 ] || die "run as root: slurmd must be able to start jobs as their submitter"
}

port_free() { ! (exec 3<>"/dev/tcp/127.0.0.1/$1") 2>/dev/null; }

pick_ports() {
  local p
  if [ -n "${SLURM_LOCAL_PORT:-}" ]; then
    CTLD_PORT=$SLURM_LOCAL_PORT
    SLURMD_PORT=$((SLURM_LOCAL_PORT + 1))
    port_free "$CTLD_PORT" && port_free "$SLURMD_PORT" ||
      die "port $CTLD_PORT or $SLURMD_PORT is in use: choose another SLURM_LOCAL_PORT"
    return
  fi
  for ((p = 16817 + RANDOM % 2000; p < 30000; p += 2)); do
    if port_free "$p" && port_free $((p + 1)); then
      CTLD_PORT=$p
      SLURMD_PORT=$((p + 1))
      return
    fi
  done
  die "no two free ports found on 127.0.0.1"
}

# The pid in pid file $1 if that process still runs and is the daemon $2 (a recycled pid is not).
daemon_pid() {
  local pid
  pid=$(cat "$1" 2>/dev/null) || return 1
  [ "$(cat "/proc/$pid/comm" 2>/dev/null)" = "$2" ] && echo "$pid"
}
pid_alive() { daemon_pid "$@" >/dev/null; }

node_state() { on_cluster sinfo -h -N -n localhost -o %T 2>/dev/null | head -1; }

write_conf() {
  # The node as slurmd itself measures it (CPUs, sockets, cores, threads, RealMemory), so the
  # controller never drains it for claiming more than is there.
  local hw cpus mem
  hw=$(slurmd -C | head -1 | sed -e 's/^NodeName=[^ ]* //')
  cpus=$(sed -n 's/.*CPUs=\([0-9]*\).*/\1/p' <<<"$hw")
  mem=$(sed -n 's/.*RealMemory=\([0-9]*\).*/\1/p' <<<"$hw")
  cat >"$CONF" <<EOF
# Written by scripts/slurm_local.sh: a one-node cluster on 127.0.0.1 (delete with \`down\`).
ClusterName=$CLUSTER
SlurmctldHost=localhost(127.0.0.1)
SlurmctldPort=$CTLD_PORT
SlurmdPort=$SLURMD_PORT
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$DIR/munge/munge.socket
StateSaveLocation=$DIR/ctld
SlurmdSpoolDir=$DIR/slurmd
SlurmctldPidFile=$DIR/slurmctld.pid
SlurmdPidFile=$DIR/slurmd.pid
SlurmctldLogFile=$DIR/log/slurmctld.log
SlurmdLogFile=$DIR/log/slurmd.log
# no cgroups (a container may not delegate them), no accounting database
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
MpiDefault=none
MailProg=/bin/true
SwitchType=switch/none
# jobs share the node by CPU and memory, so a sweep's jobs run side by side
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU_Memory
DefMemPerCPU=$((mem / cpus))  # a job without --mem takes its CPUs' share, not the whole node
ReturnToService=2
SlurmdTimeout=30
InactiveLimit=0
KillWait=5
MinJobAge=300
NodeName=localhost NodeAddr=127.0.0.1 $hw State=UNKNOWN
PartitionName=$PARTITION Nodes=localhost Default=YES MaxTime=INFINITE State=UP
EOF
}

start_munge() {
  pid_alive "$DIR/munge/munged.pid" munged && return
  [ -f "$DIR/munge/munge.key" ] || {
    dd if=/dev/urandom of="$DIR/munge/munge.key" bs=1024 count=1 status=none
    chmod 0400 "$DIR/munge/munge.key"
  }
  on_cluster munged --force --socket="$DIR/munge/munge.socket" --key-file="$DIR/munge/munge.key" \
    --pid-file="$DIR/munge/munged.pid" --log-file="$DIR/log/munged.log" \
    --seed-file="$DIR/munge/munged.seed"
}

up() {
  need_tools
  if [ -f "$CONF" ] && pid_alive "$DIR/munge/munged.pid" munged &&
    pid_alive "$DIR/slurmctld.pid" slurmctld && pid_alive "$DIR/slurmd.pid" slurmd; then
    echo "slurm_local: already up ($DIR)"
  else
    stop_daemons
    rm -rf "$DIR/ctld" "$DIR/slurmd"  # a fresh queue: no job of a cluster that died comes back
    mkdir -p "$DIR"/{munge,ctld,slurmd,log}
    touch "$DIR/.slurm_local"  # `down` removes only a folder with this mark
    chmod 0711 "$DIR/munge"  # munged: clients of any user reach the socket; the key stays 0400
    pick_ports
    write_conf
    start_munge
    on_cluster slurmctld -f "$CONF"
    on_cluster slurmd -f "$CONF" -N localhost
  fi
  local state="" i
  for ((i = 0; i < 60; i++)); do
    state=$(node_state)
    case "$state" in
      idle | mixed | allocated) break ;;
      down* | drain*) on_cluster scontrol update nodename=localhost state=resume 2>/dev/null || true ;;
    esac
    sleep 0.5
  done
  case "$state" in
    idle | mixed | allocated) ;;
    *) tail -n 20 "$DIR"/log/*.log >&2 || true
       stop_daemons
       die "node localhost is '${state:-unknown}' after 30 s; daemons stopped (logs above, in $DIR/log)" ;;
  esac
  echo "slurm_local: up, node localhost $state, partition $PARTITION, SLURM_CONF=$CONF"
}

# Every process this cluster started: its daemons (pid files), and the slurmstepd and job
# processes that carry its SLURM_CONF (a shell that merely exported it is left alone).
cluster_pids() {
  local f pid environ self=" " p=$$
  while [ "$p" -gt 1 ] 2>/dev/null; do
    self+="$p "
    p=$(awk '{print $4}' "/proc/$p/stat" 2>/dev/null || echo 0)
  done
  daemon_pid "$DIR/slurmd.pid" slurmd || true
  daemon_pid "$DIR/slurmctld.pid" slurmctld || true
  daemon_pid "$DIR/munge/munged.pid" munged || true
  for f in /proc/[0-9]*/environ; do
    pid=${f#/proc/}
    pid=${pid%/environ}
    [[ "$self" == *" $pid "* ]] && continue
    environ=$({ tr '\0' '\n' <"$f"; } 2>/dev/null) || continue
    grep -qxF "SLURM_CONF=$CONF" <<<"$environ" || continue
    if grep -q '^SLURM_JOB_ID=' <<<"$environ" ||
      [ "$(cat "/proc/$pid/comm" 2>/dev/null)" = slurmstepd ]; then
      echo "$pid"
    fi
  done
  return 0
}

stop_daemons() {
  local pids i
  if [ -f "$CONF" ] && pid_alive "$DIR/slurmctld.pid" slurmctld; then
    on_cluster scancel --full "--partition=$PARTITION" 2>/dev/null || true
  fi
  pids=$(cluster_pids | sort -u)
  [ -z "$pids" ] && return 0
  kill $pids 2>/dev/null || true
  for ((i = 0; i < 40; i++)); do
    pids=$(for p in $pids; do if kill -0 "$p" 2>/dev/null; then echo "$p"; fi; done)
    [ -z "$pids" ] && return 0
    sleep 0.25
  done
  kill -9 $pids 2>/dev/null || true
}

down() {
  [ -d "$DIR" ] || { echo "slurm_local: down (nothing at $DIR)"; return; }
  [ -f "$DIR/.slurm_local" ] || die "$DIR was not made by this script (no .slurm_local): not touching it"
  stop_daemons
  rm -rf "$DIR"
  echo "slurm_local: down, $DIR removed"
}

status() {
  [ -f "$CONF" ] || die "not up (no $CONF)"
  on_cluster sinfo
  on_cluster squeue
}

case "${1:-}" in
  up) up ;;
  down) down ;;
  status) status ;;
  env) echo "export SLURM_CONF=$CONF" ;;
  *) echo "usage: bash scripts/slurm_local.sh {up|down|status|env}" >&2; exit 2 ;;
esac
