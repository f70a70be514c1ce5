#!/usr/bin/env bash
# start-local.sh: bring up a real single-node Slurm cluster (munged + slurmctld + slurmd) on
# this machine, for grouser's sharded-study tests (Debian 12, root, no systemd, no
# cgroups: munge and the Slurm daemons are started directly, as the steps below say).
#
# What it does, in order:
#   1. installs slurmctld slurmd slurm-client munge with apt if any is missing
#      (apt-get update first; --no-install-recommends);
#   2. munge: reuses an already-working munged (and does NOT record it, so stop-local.sh
#      leaves it alone); otherwise prepares /etc/munge, /var/lib/munge, /var/log/munge,
#      /run/munge and the key, and starts munged as the munge user;
#   3. writes /etc/slurm/slurm.conf (NodeName = `hostname -s`, topology and RealMemory from
#      `slurmd -C`, all state/spool/log/pid paths under $SLURM_LOCAL_BASE). A foreign
#      slurm.conf (one without this script's marker line) is first backed up to
#      slurm.conf.grouser-bak; stop-local.sh --purge restores it;
#   4. starts slurmctld -c (empty state) and slurmd, and waits for `scontrol ping` UP, the
#      node `idle`, and the first main scheduling cycle;
#   5. records "PID COMM STARTTIME" of exactly the daemons it started in
#      $SLURM_LOCAL_BASE/run/started.pids (stop-local.sh reads it).
# If this script's own cluster is already up (the PIDs in started.pids are alive and
# `scontrol ping` is UP) it changes nothing and exits 0. Its last stdout line is
# `slurm_local=started` or `slurm_local=reused`.
#
# On failure it prints the relevant logs and exits non-zero: 3 = Slurm/munge could not be
# installed, 1 = anything else. Daemons started before a failure are left running and
# recorded; run stop-local.sh to clean up a partial start. Redirect the output to a file
# rather than piping it into `head` (SIGPIPE would kill the script part way through).
#
# Knobs (environment):
#   SLURM_LOCAL_BASE          state/spool/log/run directory (default /tmp/slurm_local)
#   SLURM_LOCAL_WAIT          seconds to wait for each readiness step (default 60)
#   SLURM_LOCAL_PROCTRACK     proctrack/linuxproc (default) or proctrack/pgid
#   SLURM_LOCAL_NO_SCHED_WAIT 1 = don't wait ~3 s for the first scheduling cycle
set -euo pipefail

BASE=${SLURM_LOCAL_BASE:-/tmp/slurm_local}
WAIT=${SLURM_LOCAL_WAIT:-60}
PROCTRACK=${SLURM_LOCAL_PROCTRACK:-proctrack/linuxproc}
NO_SCHED_WAIT=${SLURM_LOCAL_NO_SCHED_WAIT:-0}
CONF=/etc/slurm/slurm.conf
MARKER='# Written by grouser scripts/slurm/start-local.sh'
PIDS_FILE=$BASE/run/started.pids
MUNGE_LOG=/var/log/munge/munged.log
T0=$(date +%s%N)

log() {
  local ms=$((($(date +%s%N) - T0) / 1000000))
  printf '[start-local %d.%03ds] %s\n' $((ms / 1000)) $((ms % 1000)) "$*"
}

LOGS=() # the logs that belong to this run, filled in as each daemon is set up
show_logs() {
  local f
  for f in "${LOGS[@]}"; do
    if [[ -s $f ]]; then
      echo "----- last 40 lines of $f -----" >&2
      tail -n 40 "$f" >&2 || true
    fi
  done
  if [[ -s $PIDS_FILE ]]; then
    echo "----- $PIDS_FILE (run scripts/slurm/stop-local.sh to clean up) -----" >&2
    cat "$PIDS_FILE" >&2
  fi
}

die() {
  local code=1
  if [[ $1 =~ ^[0-9]+$ ]]; then code=$1; shift; fi
  trap - ERR
  echo "start-local.sh: ERROR: $*" >&2
  show_logs
  exit "$code"
}
trap 'die "command failed (line $LINENO): $BASH_COMMAND"' ERR

[[ $WAIT =~ ^[0-9]+$ && $WAIT -gt 0 ]] || die "SLURM_LOCAL_WAIT must be a positive integer, got '$WAIT'"
case $PROCTRACK in
  proctrack/linuxproc | proctrack/pgid) ;;
  *) die "SLURM_LOCAL_PROCTRACK must be proctrack/linuxproc or proctrack/pgid, got '$PROCTRACK'" ;;
esac
[[ -n $BASE && $BASE == /* ]] || die "SLURM_LOCAL_BASE must be an absolute path, got '$BASE'"
[[ $(id -u) -eq 0 ]] || die "must run as root (slurmd and munge setup need it)"

# wait_until DESCRIPTION CMD...: run CMD every 0.1 s until it succeeds, at most $WAIT s.
wait_until() {
  local desc=$1; shift
  local deadline=$((SECONDS + WAIT))
  until "$@"; do
    if ((SECONDS >= deadline)); then
      return 1
    fi
    sleep 0.1
  done
  log "$desc"
}

# proc_starttime PID: field 22 of /proc/PID/stat (start time in clock ticks since boot).
proc_starttime() {
  local stat
  stat=$(cat "/proc/$1/stat" 2>/dev/null) || return 1
  stat=${stat##*) }           # drop "pid (comm) ", comm may contain spaces
  # shellcheck disable=SC2086
  set -- $stat                # now $1 is field 3 (state)
  echo "${20}"
}

# alive_as PID COMM [STARTTIME]: PID exists, is not a zombie, has that comm (and start time).
alive_as() {
  local pid=$1 comm=$2 start=${3:-} c st
  [[ -r /proc/$pid/comm ]] || return 1
  c=$(cat "/proc/$pid/comm" 2>/dev/null) || return 1
  [[ $c == "$comm" ]] || return 1
  st=$(awk '/^State:/{print $2; exit}' "/proc/$pid/status" 2>/dev/null) || return 1
  [[ $st != Z ]] || return 1
  if [[ -n $start ]]; then
    [[ $(proc_starttime "$pid") == "$start" ]] || return 1
  fi
}

# live_pids COMM: PIDs of non-zombie processes named COMM (zombies linger ~2 s after a stop).
live_pids() {
  local pid out=()
  for pid in $(pgrep -x "$1" || true); do
    if alive_as "$pid" "$1"; then out+=("$pid"); fi
  done
  ((${#out[@]})) && echo "${out[*]}"
}

record_pid() { # record_pid PIDFILE COMM
  local pidfile=$1 comm=$2 pid deadline=$((SECONDS + WAIT))
  until [[ -s $pidfile ]] && pid=$(tr -dc 0-9 <"$pidfile") && [[ -n $pid ]] && alive_as "$pid" "$comm"; do
    ((SECONDS < deadline)) || die "$comm did not write a live PID to $pidfile within ${WAIT}s"
    sleep 0.05
  done
  echo "$pid $comm $(proc_starttime "$pid")" >>"$PIDS_FILE"
  log "started $comm (pid $pid)"
}

# ---------------------------------------------------------------- already running?
if [[ -s $PIDS_FILE ]]; then
  all_alive=1
  have_ctld=0
  while read -r pid comm start; do
    [[ -n ${pid:-} ]] || continue
    alive_as "$pid" "$comm" "$start" || all_alive=0
    if [[ $comm == slurmctld ]]; then have_ctld=1; fi
  done <"$PIDS_FILE"
  if ((all_alive && have_ctld)) && timeout 5 scontrol ping 2>/dev/null | grep -q 'is UP'; then
    log "cluster from a previous start-local.sh is already running; nothing to do"
    echo "slurm_local=reused"
    exit 0
  fi
  die "$PIDS_FILE exists but its daemons are not all running; run scripts/slurm/stop-local.sh first"
fi
for d in slurmctld slurmd; do
  if other=$(live_pids "$d"); then
    die "a $d not started by this script is already running (pid(s) $other); stop it first"
  fi
done

# ---------------------------------------------------------------- 1. install
missing=0
for f in /usr/sbin/slurmctld /usr/sbin/slurmd /usr/bin/sbatch /usr/bin/scontrol /usr/sbin/munged /usr/bin/munge; do
  [[ -x $f ]] || missing=1
done
if ((missing)); then
  log "installing slurmctld slurmd slurm-client munge with apt"
  apt_log=$(mktemp /tmp/slurm-apt.XXXXXX.log)
  if ! { apt-get update && DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends \
    slurmctld slurmd slurm-client munge; } >"$apt_log" 2>&1; then
    tail -n 40 "$apt_log" >&2
    die 3 "could not install Slurm with apt (full log: $apt_log)"
  fi
  rm -f "$apt_log"
  log "installed: $(dpkg-query -W -f='${Package} ${Version}; ' slurmctld slurmd slurm-client munge)"
fi

# ---------------------------------------------------------------- state directories
mkdir -p "$BASE"/{state,spool,log,run}
rm -rf "${BASE:?}/state/"* "${BASE:?}/spool/"*
# slurmctld -c restarts job ids at 1: rotate old logs so jobcomp.txt only describes this cluster.
for f in "$BASE"/log/*.log "$BASE"/log/jobcomp.txt; do
  if [[ -e $f ]]; then mv -f "$f" "$f.prev"; fi
done
: >"$PIDS_FILE"
LOGS+=("$MUNGE_LOG" "$BASE/log/slurmctld.log" "$BASE/log/slurmd.log")

# ---------------------------------------------------------------- 2. munge
munge_works() { timeout 5 munge -n 2>/dev/null | timeout 5 unmunge >/dev/null 2>&1; }
if munge_works; then
  log "reusing the munged that is already running (stop-local.sh will not stop it)"
else
  install -d -o munge -g munge -m 0700 /etc/munge /var/lib/munge /var/log/munge
  install -d -o munge -g munge -m 0755 /run/munge
  [[ -s /etc/munge/munge.key ]] || mungekey --create --keyfile=/etc/munge/munge.key
  chown munge:munge /etc/munge/munge.key
  chmod 0400 /etc/munge/munge.key
  if live_pids munged >/dev/null; then
    die "a munged is running but 'munge -n | unmunge' fails; stop it or fix it first"
  fi
  rm -f /run/munge/munged.pid
  runuser -u munge -- /usr/sbin/munged || die "munged failed to start"
  record_pid /run/munge/munged.pid munged
  wait_until "munge works" munge_works || die "munge -n | unmunge still fails after ${WAIT}s"
fi

# ---------------------------------------------------------------- 3. slurm.conf
HOST=$(hostname -s)
[[ -n $HOST ]] || die "hostname -s is empty"
# e.g. "NodeName=vm CPUs=2 Boards=1 SocketsPerBoard=1 CoresPerSocket=2 ThreadsPerCore=1 RealMemory=24105"
TOPO=$(/usr/sbin/slurmd -C 2>/dev/null | head -n 1 | sed -E 's/^NodeName=[^ ]+ *//') || true
[[ $TOPO == *CPUs=*RealMemory=* ]] || die "could not read the node topology from 'slurmd -C' (got '$TOPO')"
mkdir -p /etc/slurm
if [[ -e $CONF ]] && ! grep -qxF "$MARKER" "$CONF" && [[ ! -e $CONF.grouser-bak ]]; then
  cp -p "$CONF" "$CONF.grouser-bak"
  log "backed up the existing $CONF to $CONF.grouser-bak"
fi
cat >"$CONF.tmp.$$" <<EOF
$MARKER
# (state under $BASE; stop-local.sh --purge removes this file)
ClusterName=localcluster
SlurmctldHost=$HOST(127.0.0.1)
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
MpiDefault=none
SlurmctldPort=6817
SlurmdPort=6818
StateSaveLocation=$BASE/state
SlurmdSpoolDir=$BASE/spool
SlurmctldPidFile=$BASE/run/slurmctld.pid
SlurmdPidFile=$BASE/run/slurmd.pid
SlurmctldLogFile=$BASE/log/slurmctld.log
SlurmdLogFile=$BASE/log/slurmd.log
SlurmctldDebug=info
SlurmdDebug=info
ProctrackType=$PROCTRACK
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/filetxt
JobCompLoc=$BASE/log/jobcomp.txt
SwitchType=switch/none
SchedulerType=sched/backfill
SchedulerParameters=batch_sched_delay=0
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
ReturnToService=2
SlurmctldTimeout=30
SlurmdTimeout=30
InactiveLimit=0
KillWait=5
MinJobAge=300
MessageTimeout=10
MailProg=/bin/true
NodeName=$HOST NodeAddr=127.0.0.1 $TOPO State=UNKNOWN
PartitionName=debug Nodes=$HOST Default=YES MaxTime=INFINITE State=UP
EOF
mv -f "$CONF.tmp.$$" "$CONF"
log "wrote $CONF (NodeName=$HOST $TOPO)"

# ---------------------------------------------------------------- 4. daemons
rm -f "$BASE/run/slurmctld.pid" "$BASE/run/slurmd.pid"
/usr/sbin/slurmctld -c || die "slurmctld -c failed to start"
record_pid "$BASE/run/slurmctld.pid" slurmctld
ctld_up() { timeout 5 scontrol ping 2>/dev/null | grep -q 'is UP'; }
wait_until "slurmctld is UP" ctld_up || die "slurmctld is not UP after ${WAIT}s (scontrol ping)"

/usr/sbin/slurmd || die "slurmd failed to start"
record_pid "$BASE/run/slurmd.pid" slurmd
node_state() { timeout 5 sinfo -h -n "$HOST" -o %T 2>/dev/null | head -n 1; }
node_idle() { [[ $(node_state) == idle ]]; }
wait_until "node $HOST is idle" node_idle ||
  die "node $HOST is '$(node_state || true)', not idle, after ${WAIT}s"

if [[ $NO_SCHED_WAIT != 1 ]]; then
  sched_cycles() {
    timeout 5 sdiag 2>/dev/null | awk '/^Main schedule/{f=1} f&&/Total cycles:/{print $3; exit}'
  }
  sched_ready() { local n; n=$(sched_cycles); [[ -n $n && $n -ge 1 ]]; }
  wait_until "first main scheduling cycle done" sched_ready ||
    die "slurmctld ran no main scheduling cycle within ${WAIT}s (sdiag)"
fi

log "Slurm is ready: $(sinfo -h -o '%P %D %T %C' | head -n 1) (partition nodes state cpus A/I/O/T)"
echo "slurm_local=started"
