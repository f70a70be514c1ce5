#!/usr/bin/env bash
# smoke-test.sh: standalone self-test of the local Slurm scripts on a real cluster.
#
#   1. start-local.sh (installs Slurm with apt if needed; exits non-zero, loudly, if Slurm
#      cannot be installed or started);
#   2. a trivial 4-task array (--wrap) plus an afterok job that concatenates the tasks'
#      outputs; wait-jobs.sh must report all COMPLETED, each task must have written its id
#      and SLURM_ARRAY_TASK_COUNT, and the dependent job must have seen all 4 outputs;
#   3. a 2-task array whose task 1 exits 3, plus an afterok job with
#      --kill-on-invalid-dep=yes: wait-jobs.sh must exit 1, task 1 must be FAILED exit=3:0
#      and the dependent job CANCELLED with reason DependencyNeverSatisfied, never run;
#   4. submit.sh with a stub `grouser` (a shell script, so no cargo build is needed):
#      4 shards, --throttle 2, --cpus-per-task 1; the shards and the merge must run with
#      the expected --shard K/N, --out and SLURM_CPUS_PER_TASK;
#   5. srun hostname;
#   6. stop-local.sh, and checks that the daemons it recorded are gone.
# If a cluster started by start-local.sh was already running, it is reused and left
# running. Prints "smoke-test: N passed, M failed" and the wall time; exit 0 only if all
# passed. Work files go to a temp dir, kept (and named) on failure.
#
# Knobs (environment): those of start-local.sh (SLURM_LOCAL_BASE, SLURM_LOCAL_WAIT, ...);
#   SMOKE_TIMEOUT  seconds wait-jobs.sh may wait per step (default 120)
set -euo pipefail

SCRIPT_DIR=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
BASE=${SLURM_LOCAL_BASE:-/tmp/slurm_local}
TIMEOUT=${SMOKE_TIMEOUT:-120}
T0=$(date +%s%N)
WORK=$(mktemp -d /tmp/grouser-slurm-smoke.XXXXXX)
passed=0 failed=0 we_started=0 stopped=0

elapsed() { local ms=$((($(date +%s%N) - T0) / 1000000)); printf '%d.%03ds' $((ms / 1000)) $((ms % 1000)); }
say() { echo "[smoke $(elapsed)] $*"; }
ok() { passed=$((passed + 1)); say "PASS: $*"; }
bad() { failed=$((failed + 1)); say "FAIL: $*" >&2; }
check() { # check DESCRIPTION CMD...
  local desc=$1; shift
  if "$@"; then ok "$desc"; else bad "$desc"; fi
}
fatal() {
  echo "" >&2
  echo "################################################################" >&2
  echo "smoke-test.sh: FATAL: $*" >&2
  echo "################################################################" >&2
  exit 1
}

cleanup() {
  local rc=$?
  if ((we_started && !stopped)); then
    bash "$SCRIPT_DIR/stop-local.sh" >"$WORK/stop.log" 2>&1 || cat "$WORK/stop.log" >&2
  fi
  if ((rc == 0)); then rm -rf "$WORK"; else echo "smoke-test.sh: work files kept in $WORK" >&2; fi
}
trap cleanup EXIT

# ------------------------------------------------------------------ 1. start
say "starting the local cluster (log: $WORK/start.log)"
set +e
bash "$SCRIPT_DIR/start-local.sh" >"$WORK/start.log" 2>&1
rc=$?
set -e
if ((rc != 0)); then
  cat "$WORK/start.log" >&2
  if ((rc == 3)); then
    fatal "Slurm could not be installed (apt-get install slurmctld slurmd slurm-client munge failed)"
  fi
  we_started=1 # clean up a partial start
  fatal "start-local.sh failed with exit $rc (see the log above)"
fi
if [[ $(tail -n 1 "$WORK/start.log") == slurm_local=started ]]; then we_started=1; fi
ok "start-local.sh ($(tail -n 1 "$WORK/start.log"))"

wait_jobs() { bash "$SCRIPT_DIR/wait-jobs.sh" --timeout "$TIMEOUT" "$@"; }

# ------------------------------------------------------------------ 2. array + afterok
A=$WORK/a
mkdir -p "$A"
J=$(sbatch --parsable --array=0-3 --output="$A/slurm-%A_%a.log" \
  --wrap "echo \$SLURM_ARRAY_TASK_ID \$SLURM_ARRAY_TASK_COUNT > '$A'/out_\$SLURM_ARRAY_TASK_ID") ||
  fatal "sbatch of the 4-task array failed"
D=$(sbatch --parsable --dependency="afterok:$J" --kill-on-invalid-dep=yes --output="$A/dep.log" \
  --wrap "cat '$A'/out_0 '$A'/out_1 '$A'/out_2 '$A'/out_3 > '$A'/merged") ||
  fatal "sbatch of the afterok job failed"
say "submitted array $J (4 tasks) and afterok job $D"
if wait_jobs "$J" "$D" >"$A/wait.txt"; then wrc=0; else wrc=$?; fi
cat "$A/wait.txt"
check "wait-jobs.sh: array $J and job $D all COMPLETED (exit $wrc)" test "$wrc" -eq 0
check "wait-jobs.sh listed 4 tasks and the dependent job" \
  test "$(grep -Ec "^${J}_[0-3] COMPLETED exit=0:0|^$D COMPLETED exit=0:0" "$A/wait.txt")" -eq 5
outs_ok() {
  local k
  for k in 0 1 2 3; do [[ $(cat "$A/out_$k" 2>/dev/null) == "$k 4" ]] || return 1; done
}
check "each task wrote '\$SLURM_ARRAY_TASK_ID \$SLURM_ARRAY_TASK_COUNT'" outs_ok
check "the afterok job ran after all 4 tasks" \
  test "$(tr '\n' ' ' <"$A/merged" 2>/dev/null)" = "0 4 1 4 2 4 3 4 "
check "jobcomp.txt has 4 COMPLETED tasks of array $J" \
  test "$(grep " ArrayJobId=$J " "$BASE/log/jobcomp.txt" | grep -c ' JobState=COMPLETED .* ExitCode=0:0')" -eq 4

# ------------------------------------------------------------------ 3. a failing task
B=$WORK/b
mkdir -p "$B"
# shellcheck disable=SC2016 # expanded by the job's shell
JF=$(sbatch --parsable --array=0-1 --output="$B/slurm-%A_%a.log" \
  --wrap 'if [ "$SLURM_ARRAY_TASK_ID" = 1 ]; then exit 3; fi; echo fine') ||
  fatal "sbatch of the failing array failed"
DF=$(sbatch --parsable --dependency="afterok:$JF" --kill-on-invalid-dep=yes --output="$B/dep.log" \
  --wrap "touch '$B'/dependent-ran") || fatal "sbatch of the afterok job failed"
say "submitted array $JF (task 1 fails) and afterok job $DF"
if wait_jobs "$JF" "$DF" >"$B/wait.txt"; then wrc=0; else wrc=$?; fi
cat "$B/wait.txt"
check "wait-jobs.sh exits 1 when a task failed (exit $wrc)" test "$wrc" -eq 1
check "task ${JF}_0 COMPLETED" grep -q "^${JF}_0 COMPLETED exit=0:0" "$B/wait.txt"
check "task ${JF}_1 FAILED with exit 3" grep -q "^${JF}_1 FAILED exit=3:0" "$B/wait.txt"
check "dependent job $DF CANCELLED, DependencyNeverSatisfied" \
  grep -q "^$DF CANCELLED .*reason=DependencyNeverSatisfied" "$B/wait.txt"
check "dependent job $DF never ran" test ! -e "$B/dependent-ran"

# ------------------------------------------------------------------ 4. submit.sh
C=$WORK/c
mkdir -p "$C"
cat >"$C/grouser" <<'EOF'
#!/bin/sh
# stub grouser for the smoke test: `run STUDY --shard K/N --out DIR`, `merge --out DIR SRC`
set -eu
cmd=$1; shift
case $cmd in
  run)
    study=$1; shift
    [ "$1" = --shard ] && [ "$3" = --out ] || { echo "bad args: $*" >&2; exit 64; }
    k=${2%/*} n=${2#*/}
    d=$4/shards/shard-$k-of-$n
    mkdir -p "$d"
    echo "study=$(basename "$study") shard=$k/$n cpus=${SLURM_CPUS_PER_TASK:-unset}" >"$d/result.txt" ;;
  merge)
    [ "$1" = --out ] || { echo "bad args: $*" >&2; exit 64; }
    cat "$3"/shard-*-of-*/result.txt | sort >"$2/merged.txt" ;;
  *) exit 64 ;;
esac
EOF
chmod +x "$C/grouser"
echo 'name = "smoke"' >"$C/smoke.toml"
if ! (cd "$C" && bash "$SCRIPT_DIR/submit.sh" smoke.toml 4 --throttle 2 --cpus-per-task 1 \
  --grouser ./grouser --out out) >"$C/submit.txt" 2>&1; then
  cat "$C/submit.txt" >&2
  bad "submit.sh failed"
else
  cat "$C/submit.txt"
  AJ=$(sed -n 's/^array_job=//p' "$C/submit.txt")
  MJ=$(sed -n 's/^merge_job=//p' "$C/submit.txt")
  check "submit.sh printed array_job= and merge_job=" test -n "$AJ" -a -n "$MJ"
  check "array $AJ has --array=0-3%2" \
    grep -q 'ArrayTaskThrottle=2' <(scontrol -o show job "$AJ" 2>/dev/null | head -n 1; echo)
  if wait_jobs "$AJ" "$MJ" >"$C/wait.txt"; then wrc=0; else wrc=$?; fi
  cat "$C/wait.txt"
  check "submit.sh: 4 shards and the merge COMPLETED (exit $wrc)" test "$wrc" -eq 0
  expected=$(for k in 0 1 2 3; do echo "study=smoke.toml shard=$k/4 cpus=1"; done)
  check "merge saw shard-0..3-of-4 with SLURM_CPUS_PER_TASK=1" \
    test "$(cat "$C/out/merged.txt" 2>/dev/null)" = "$expected"
  check "slurm logs in OUT/slurm/" test -e "$C/out/slurm/run-${AJ}_0.log" -a -e "$C/out/slurm/merge-$MJ.log"
fi

# ------------------------------------------------------------------ 5. srun
check "srun hostname" test "$(timeout 30 srun hostname 2>/dev/null)" = "$(hostname)"

# ------------------------------------------------------------------ 6. stop
if ((we_started)); then
  cp "$BASE/run/started.pids" "$WORK/started.pids"
  s0=$(date +%s%N)
  if bash "$SCRIPT_DIR/stop-local.sh" >"$WORK/stop.log" 2>&1; then stopped=1; fi
  cat "$WORK/stop.log"
  say "stop-local.sh took $((($(date +%s%N) - s0) / 1000000)) ms"
  all_gone() {
    local pid comm _
    while read -r pid comm _; do
      if [[ -r /proc/$pid/comm && $(cat "/proc/$pid/comm" 2>/dev/null) == "$comm" ]] &&
        ! grep -q '^State:.*Z' "/proc/$pid/status" 2>/dev/null; then
        return 1
      fi
    done <"$WORK/started.pids"
  }
  check "stop-local.sh stopped every daemon it recorded" all_gone
  check "stop-local.sh again is a no-op" bash "$SCRIPT_DIR/stop-local.sh"
else
  say "cluster was already running before the test: leaving it running"
fi

say "wall time $(elapsed)"
echo "smoke-test: $passed passed, $failed failed"
((failed == 0))
