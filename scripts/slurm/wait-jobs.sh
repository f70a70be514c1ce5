#!/usr/bin/env bash
# wait-jobs.sh [--timeout SECONDS] [--max-interval SECONDS] JOBID...: wait for Slurm jobs to
# finish, then report them.
#
# Polls `squeue -h -j JOBID,...` until none of the jobs is pending, running or completing:
# first after 0.2 s, then backing off by half each time up to --max-interval seconds
# between polls (default 30), so that a long wait costs the scheduler little and a short
# job is still seen at once. There is no time limit unless --timeout SECONDS is given.
# A JOBID may be a plain job, a whole job array (its array job id) or one task (ID_K).
# Then it prints one line per job / array task:
#     JOBID[_TASK] STATE exit=N:S reason=REASON
# taken from `sacct` where accounting is enabled (real clusters: sacct keeps every job),
# else from `scontrol -o show job` (which keeps finished jobs for MinJobAge, 300 s by
# default) or, for jobs slurmctld has already forgotten, from the jobcomp/filetxt log
# $SLURM_LOCAL_BASE/log/jobcomp.txt (the local cluster of start-local.sh has no
# accounting). A job cancelled because its afterok dependency failed shows
# `CANCELLED ... reason=DependencyNeverSatisfied`.
#
# Exit status: 0 if every job and task is COMPLETED; 1 otherwise (a failed, cancelled or
# unknown job, or the timeout); 2 on a usage error.
#
# Knobs (environment):
#   SLURM_LOCAL_BASE  where start-local.sh keeps its logs (default /tmp/slurm_local)
#   WAIT_JOBS_SACCT   0 to never ask sacct (default: ask it when it is installed)
set -euo pipefail

BASE=${SLURM_LOCAL_BASE:-/tmp/slurm_local}
JOBCOMP=$BASE/log/jobcomp.txt
TIMEOUT=0
MAX_INTERVAL=30
usage() { echo "usage: wait-jobs.sh [--timeout SECONDS] [--max-interval SECONDS] JOBID..." >&2; exit 2; }

ids=()
while (($#)); do
  case $1 in
    --timeout) (($# >= 2)) || usage; TIMEOUT=$2; shift 2 ;;
    --timeout=*) TIMEOUT=${1#*=}; shift ;;
    --max-interval) (($# >= 2)) || usage; MAX_INTERVAL=$2; shift 2 ;;
    --max-interval=*) MAX_INTERVAL=${1#*=}; shift ;;
    -h | --help) sed -n '2,/^set -euo/p' "$0" | sed '$d; s/^# \{0,1\}//'; exit 0 ;;
    -*) echo "wait-jobs.sh: unknown option '$1'" >&2; usage ;;
    *)
      [[ $1 =~ ^[0-9]+(_[0-9]+)?$ ]] || { echo "wait-jobs.sh: bad job id '$1'" >&2; usage; }
      ids+=("$1"); shift ;;
  esac
done
((${#ids[@]})) || usage
[[ $TIMEOUT =~ ^[0-9]+$ && $TIMEOUT -gt 0 ]] || [[ $TIMEOUT == 0 ]] ||
  { echo "wait-jobs.sh: --timeout must be a positive integer (seconds)" >&2; exit 2; }
[[ $MAX_INTERVAL =~ ^[0-9]+$ && $MAX_INTERVAL -gt 0 ]] ||
  { echo "wait-jobs.sh: --max-interval must be a positive integer (seconds)" >&2; exit 2; }

joined=$(IFS=,; echo "${ids[*]}")
start_ns=$(date +%s%N)
deadline_ns=$((start_ns + TIMEOUT * 1000000000))
interval_ms=200
warned=0
timed_out=0
while :; do
  err=$(mktemp)
  if out=$(squeue -h -j "$joined" -o %i 2>"$err"); then
    rm -f "$err"
    [[ -z $out ]] && break
  else
    if grep -q 'Invalid job id' "$err"; then # none of the ids is known any more: all done
      rm -f "$err"
      break
    fi
    if ((!warned)); then
      echo "wait-jobs.sh: squeue failed, retrying: $(tr '\n' ' ' <"$err")" >&2
      warned=1
    fi
    rm -f "$err"
  fi
  if ((TIMEOUT > 0 && $(date +%s%N) >= deadline_ns)); then
    timed_out=1
    echo "wait-jobs.sh: TIMEOUT after ${TIMEOUT}s; still queued or running:" >&2
    squeue -j "$joined" >&2 || true
    break
  fi
  sleep "$((interval_ms / 1000)).$(printf %03d $((interval_ms % 1000)))"
  interval_ms=$((interval_ms * 3 / 2))
  ((interval_ms <= MAX_INTERVAL * 1000)) || interval_ms=$((MAX_INTERVAL * 1000))
done
elapsed_ms=$((($(date +%s%N) - start_ns) / 1000000))

# field LINE KEY: the value of " KEY=value" in a one-line Slurm record.
field() { sed -nE "s/^(.* )?$2=([^ ]*).*/\\2/p" <<<"$1"; }

# One record per line, KEY=value fields: scontrol first, then the jobcomp log.
records_for() {
  local id=$1 base=${1%%_*} task='' recs=''
  [[ $id == *_* ]] && task=${id#*_}
  recs=$(scontrol -o show job "$id" 2>/dev/null | grep '^JobId=' || true)
  if [[ -z $recs && -r $JOBCOMP ]]; then
    if [[ -n $task ]]; then
      recs=$(grep -E "(^| )ArrayJobId=$base " "$JOBCOMP" | grep -E " ArrayTaskId=$task( |$)" || true)
    else
      recs=$(grep -E "^JobId=$base |(^| )ArrayJobId=$base " "$JOBCOMP" || true)
    fi
  fi
  printf '%s' "$recs"
}

# summarize RECORDS: "NAME STATE EXIT REASON" per job/task, sorted, the last record of a task
# winning (jobcomp holds a requeued task more than once).
summarize() {
  local rec jid ajid atid name state exitc reason
  while IFS= read -r rec; do
    [[ -n $rec ]] || continue
    jid=$(field "$rec" JobId)
    ajid=$(field "$rec" ArrayJobId)
    atid=$(field "$rec" ArrayTaskId)
    name=$jid
    if [[ -n $ajid && -n $atid ]]; then name=${ajid}_${atid}; fi
    # " ExitCode=", not DerivedExitCode=: field() anchors the key on a space.
    state=$(field "$rec" JobState) exitc=$(field "$rec" ExitCode) reason=$(field "$rec" Reason)
    printf '%s %s exit=%s reason=%s\n' "$name" "${state:-UNKNOWN}" "${exitc:-?}" "${reason:--}"
  done <<<"$1" | tac | sort -s -u -t_ -k1,1n -k2,2n
}

# sacct_lines ID: "NAME STATE exit=N:S reason=R" per job/task from accounting, or nothing
# (no sacct, accounting disabled, or the job not recorded).
SACCT_FIELDS=''
if [[ ${WAIT_JOBS_SACCT:-1} != 0 ]] && command -v sacct >/dev/null; then
  if sacct --helpformat 2>/dev/null | grep -qw Reason; then
    SACCT_FIELDS=JobID,State,ExitCode,Reason
  else
    SACCT_FIELDS=JobID,State,ExitCode
  fi
fi
sacct_lines() {
  [[ -n $SACCT_FIELDS ]] || return 0
  local out
  out=$(sacct -n -P -X -j "$1" --format="$SACCT_FIELDS" 2>/dev/null) || return 0
  # State may read "CANCELLED by 1000": keep the first word.
  awk -F'|' 'NF >= 3 && $1 ~ /^[0-9]+(_[0-9]+)?$/ {
      split($2, st, " "); r = (NF >= 4 && $4 != "") ? $4 : "-"; gsub(/ /, "_", r)
      printf "%s %s exit=%s reason=%s\n", $1, st[1], $3, r }' <<<"$out" |
    sort -s -u -t_ -k1,1n -k2,2n
}

total=0
bad=0
for id in "${ids[@]}"; do
  lines=$(sacct_lines "$id")
  if [[ -n $lines ]]; then
    while read -r name state exitc reason; do
      echo "$name ${state:-UNKNOWN} ${exitc} ${reason}"
      total=$((total + 1))
      if [[ $state != COMPLETED ]]; then bad=$((bad + 1)); fi
    done <<<"$lines"
    continue
  fi
  recs=$(records_for "$id")
  if [[ -z $recs ]]; then
    echo "$id UNKNOWN exit=? reason=not-found-in-scontrol-or-jobcomp"
    total=$((total + 1)); bad=$((bad + 1))
    continue
  fi
  while read -r name state exitc reason; do
    echo "$name ${state:-UNKNOWN} ${exitc} ${reason}"
    total=$((total + 1))
    if [[ $state != COMPLETED ]]; then bad=$((bad + 1)); fi
  done < <(summarize "$recs")
done

echo "wait-jobs: $((total - bad)) completed, $bad not completed, waited $((elapsed_ms / 1000)).$(printf %03d $((elapsed_ms % 1000)))s"
((timed_out == 0 && bad == 0))
