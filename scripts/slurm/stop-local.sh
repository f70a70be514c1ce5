#!/usr/bin/env bash
# stop-local.sh [--purge]: stop the local Slurm cluster that start-local.sh started.
#
# It signals only the processes listed in $SLURM_LOCAL_BASE/run/started.pids ("PID COMM
# STARTTIME" lines written by start-local.sh), never anything found by name:
#   1. if that slurmctld is still up, cancels the jobs that remain and waits (<= 10 s)
#      for squeue to be empty;
#   2. sends SIGTERM to each recorded PID (slurmd, slurmctld, then munged) after checking
#      that /proc/PID/comm (and the start time) still match, so a reused PID is never hit;
#   3. waits up to 15 s, treating a zombie (State: Z in /proc/PID/status; PID 1 here
#      reaps only every ~2 s) as stopped, then sends SIGKILL to whatever is left;
#   4. removes started.pids.
# A munged that start-local.sh reused is not in the file and keeps running.
# --purge also removes $SLURM_LOCAL_BASE and the /etc/slurm/slurm.conf that start-local.sh
# wrote (only if it carries start-local.sh's marker line), restoring slurm.conf.grouser-bak
# if start-local.sh had backed up a foreign one.
# Idempotent: with nothing running (or no pids file) it just says so and exits 0.
#
# Knobs (environment):
#   SLURM_LOCAL_BASE  the directory start-local.sh used (default /tmp/slurm_local)
set -euo pipefail

BASE=${SLURM_LOCAL_BASE:-/tmp/slurm_local}
PIDS_FILE=$BASE/run/started.pids
CONF=/etc/slurm/slurm.conf
MARKER='# Written by grouser scripts/slurm/start-local.sh'
TERM_WAIT=15

PURGE=0
for arg in "$@"; do
  case $arg in
    --purge) PURGE=1 ;;
    -h | --help) sed -n '2,/^set -euo/p' "$0" | sed '$d; s/^# \{0,1\}//'; exit 0 ;;
    *) echo "stop-local.sh: unknown argument '$arg' (usage: stop-local.sh [--purge])" >&2; exit 2 ;;
  esac
done
[[ -n $BASE && $BASE == /* && $BASE != / ]] || {
  echo "stop-local.sh: SLURM_LOCAL_BASE must be an absolute path other than /, got '$BASE'" >&2
  exit 2
}

log() { echo "[stop-local] $*"; }

proc_starttime() {
  local stat
  stat=$(cat "/proc/$1/stat" 2>/dev/null) || return 1
  stat=${stat##*) }
  # shellcheck disable=SC2086
  set -- $stat
  echo "${20}"
}

# alive_as PID COMM [STARTTIME]: running (not a zombie) with that comm and start time.
alive_as() {
  local pid=$1 comm=$2 start=${3:-} c st
  [[ $pid =~ ^[0-9]+$ ]] || return 1
  c=$(cat "/proc/$pid/comm" 2>/dev/null) || return 1
  [[ $c == "$comm" ]] || return 1
  st=$(awk '/^State:/{print $2; exit}' "/proc/$pid/status" 2>/dev/null) || return 1
  [[ -n $st && $st != Z ]] || return 1
  if [[ -n $start ]]; then
    [[ $(proc_starttime "$pid" || true) == "$start" ]] || return 1
  fi
}

pids=() comms=() starts=()
if [[ -s $PIDS_FILE ]]; then
  # Reverse order of start: slurmd, slurmctld, munged.
  while read -r pid comm start; do
    [[ -n ${pid:-} ]] || continue
    pids+=("$pid") comms+=("$comm") starts+=("${start:-}")
  done < <(tac "$PIDS_FILE")
fi

live=0
ctld_live=0
for i in "${!pids[@]}"; do
  if alive_as "${pids[i]}" "${comms[i]}" "${starts[i]}"; then
    live=$((live + 1))
    if [[ ${comms[i]} == slurmctld ]]; then ctld_live=1; fi
  fi
done

if ((live == 0)); then
  log "nothing to stop (no live daemon recorded in $PIDS_FILE)"
else
  # 1. Cancel the jobs that are left, while our slurmctld can still do it.
  if ((ctld_live)) && timeout 5 scontrol ping 2>/dev/null | grep -q 'is UP'; then
    jobs_left=$(timeout 10 squeue -h -o %A 2>/dev/null | sort -u | tr '\n' ' ' || true)
    if [[ -n ${jobs_left// /} ]]; then
      log "cancelling remaining jobs: $jobs_left"
      # shellcheck disable=SC2086
      timeout 10 scancel $jobs_left || true
      deadline=$((SECONDS + 10))
      while [[ -n $(timeout 5 squeue -h -o %A 2>/dev/null || true) ]] && ((SECONDS < deadline)); do
        sleep 0.1
      done
    fi
  fi

  # 2. SIGTERM, in reverse start order.
  for i in "${!pids[@]}"; do
    if alive_as "${pids[i]}" "${comms[i]}" "${starts[i]}"; then
      log "SIGTERM ${comms[i]} (pid ${pids[i]})"
      kill -TERM "${pids[i]}" 2>/dev/null || true
    fi
  done

  # 3. Wait (zombies count as stopped), then SIGKILL.
  deadline=$((SECONDS + TERM_WAIT))
  while :; do
    left=()
    for i in "${!pids[@]}"; do
      if alive_as "${pids[i]}" "${comms[i]}" "${starts[i]}"; then left+=("$i"); fi
    done
    ((${#left[@]} == 0)) && break
    if ((SECONDS >= deadline)); then
      for i in "${left[@]}"; do
        log "SIGKILL ${comms[i]} (pid ${pids[i]}): still running after ${TERM_WAIT}s"
        kill -KILL "${pids[i]}" 2>/dev/null || true
      done
      sleep 0.5
      for i in "${left[@]}"; do
        if alive_as "${pids[i]}" "${comms[i]}" "${starts[i]}"; then
          echo "stop-local.sh: ERROR: ${comms[i]} (pid ${pids[i]}) survived SIGKILL" >&2
          exit 1
        fi
      done
      break
    fi
    sleep 0.05
  done
  log "stopped ${live} daemon(s)"
fi
rm -f "$PIDS_FILE"

if ((PURGE)); then
  rm -rf -- "$BASE"
  log "removed $BASE"
  if [[ -f $CONF ]] && grep -qxF "$MARKER" "$CONF"; then
    rm -f "$CONF"
    log "removed $CONF"
    if [[ -f $CONF.grouser-bak ]]; then
      mv -f "$CONF.grouser-bak" "$CONF"
      log "restored the previous $CONF from $CONF.grouser-bak"
    fi
  fi
fi
exit 0
