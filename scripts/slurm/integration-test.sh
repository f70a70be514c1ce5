#!/usr/bin/env bash
# integration-test.sh: end-to-end test of the real grouser binary on a real local Slurm
# cluster (start-local.sh), driven through submit.sh and wait-jobs.sh. Builds nothing: it
# uses $GROUSER_BIN, else <repo>/target/release/grouser (cargo build --release first;
# tests/slurm.rs runs this script with the binary cargo built).
#
#   0. start-local.sh (installs Slurm with apt if needed). If Slurm cannot be installed or
#      started this FAILS loudly (banner, exit 1): it never skips;
#   a. unsharded reference run: grouser run studies/reference.toml --out TMP/unsharded;
#   b. submit.sh studies/reference.toml 4 (4-shard array + afterok merge job), wait with
#      wait-jobs.sh; the merged samples.parquet (and every other *.parquet the unsharded
#      run wrote, e.g. local.parquet) must be byte-identical (cmp) to the unsharded one;
#   c. failure path: the same study with --chunk 2048 through a wrapper (--grouser) that
#      makes shard 2 exit 1; the merge job must be CANCELLED (DependencyNeverSatisfied);
#      a hand-run `grouser merge` must exit 1 naming 2/4, the `grouser run ... --shard 2/4
#      --chunk 2048` command and the `submit.sh ... --only 2` line; that line, run as
#      printed, must rerun only shard 2, and the merge must then succeed, byte-identical;
#   d. resume: a bigger study (written to TMP, using <repo>/data) as 2 shards with small
#      chunks; both shards are scancel'ed mid-way (as a time limit or pre-emption would);
#      chunks must be committed but no shard.done written; resubmitting the same command
#      must complete, the second run's run.log line must show resumed= > 0 (exactly the
#      committed rows), and the merge must equal an unsharded run of that study;
#   e. stop-local.sh (also on failure or interruption, via a trap) if this script started
#      the cluster; a cluster that was already running is reused and left running (only
#      this script's jobs are cancelled).
# Prints PASS/FAIL per check, a summary, the wall time, and as its last line
# `N passed, M failed`. Exit 0 only if every check passed. Work files go to a temp dir,
# removed on success and kept (and named) on failure.
#
# Knobs (environment): those of start-local.sh (SLURM_LOCAL_BASE, SLURM_LOCAL_WAIT, ...);
#   GROUSER_BIN  the grouser binary (default <repo>/target/release/grouser)
#   IT_TIMEOUT   seconds wait-jobs.sh may wait per step (default 90)
#   IT_KEEP=1    keep the work dir even on success
#   IT_LOCK      lock file that serializes concurrent runs on one machine, e.g. two
#                `cargo test` runs (default /tmp/grouser-slurm-it.lock; waits <= 300 s)
set -euo pipefail

SCRIPT_DIR=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
REPO_ROOT=$(cd "$SCRIPT_DIR/../.." && pwd)
BASE=${SLURM_LOCAL_BASE:-/tmp/slurm_local}
TIMEOUT=${IT_TIMEOUT:-90}
GROUSER=${GROUSER_BIN:-$REPO_ROOT/target/release/grouser}
STUDY=$REPO_ROOT/studies/reference.toml
T0=$(date +%s%N)
WORK=$(mktemp -d /tmp/grouser-slurm-it.XXXXXX)
passed=0 failed=0 we_started=0 cluster_up=0 finished=0
RESULTS=() OUR_JOBS=()

elapsed() { local ms=$((($(date +%s%N) - T0) / 1000000)); printf '%d.%03ds' $((ms / 1000)) $((ms % 1000)); }
say() { echo "[it $(elapsed)] $*"; }
ok() { passed=$((passed + 1)); RESULTS+=("PASS: $*"); say "PASS: $*"; }
bad() { failed=$((failed + 1)); RESULTS+=("FAIL: $*"); say "FAIL: $*"; }
check() { # check DESCRIPTION CMD...
  local desc=$1; shift
  if "$@"; then ok "$desc"; else bad "$desc"; fi
}

summary() {
  local r
  echo ""
  echo "==================== integration-test summary ===================="
  for r in "${RESULTS[@]}"; do echo "  $r"; done
  echo "=================================================================="
  if ((failed == 0)); then echo "RESULT: PASS"; else echo "RESULT: FAIL (work files kept in $WORK)"; fi
  echo "wall time $(elapsed)"
  echo "$passed passed, $failed failed"
}

fatal() { # a failure after which nothing else can be tested
  failed=$((failed + 1))
  RESULTS+=("FAIL: FATAL: $*")
  {
    echo ""
    echo "################################################################"
    echo "#  integration-test.sh: FATAL: $*"
    echo "################################################################"
  } >&2
  finished=1
  summary
  exit 1
}

cleanup() {
  local rc=$?
  trap - EXIT INT TERM
  if ((!finished)); then # killed or a bug in this script: still report
    bad "integration-test.sh stopped early (exit $rc)"
    summary
    rc=1
  fi
  if ((we_started)); then
    bash "$SCRIPT_DIR/stop-local.sh" >"$WORK/stop.log" 2>&1 9>&- || { cat "$WORK/stop.log" >&2; rc=1; }
  elif ((cluster_up && ${#OUR_JOBS[@]})); then
    timeout 15 scancel "${OUR_JOBS[@]}" 2>/dev/null || true
  fi
  if ((rc == 0 && failed == 0)) && [[ ${IT_KEEP:-0} != 1 ]]; then
    rm -rf "$WORK"
  else
    echo "integration-test.sh: work files kept in $WORK" >&2
  fi
  exit "$rc"
}
trap cleanup EXIT
trap 'exit 143' TERM
trap 'exit 130' INT

wait_jobs() { bash "$SCRIPT_DIR/wait-jobs.sh" --timeout "$TIMEOUT" "$@"; }

# submit_in CWD DIR ARGS...: run submit.sh ARGS in directory CWD, keep its output in
# DIR/submit.txt, set AJ and MJ (array and merge job ids). Returns 1 if submit.sh failed.
AJ='' MJ=''
submit_in() {
  local cwd=$1 dir=$2; shift 2
  AJ='' MJ=''
  if ! (cd "$cwd" && bash "$SCRIPT_DIR/submit.sh" "$@") >"$dir/submit.txt" 2>&1; then
    cat "$dir/submit.txt" >&2
    return 1
  fi
  sed 's/^/    /' "$dir/submit.txt"
  AJ=$(sed -n 's/^array_job=//p' "$dir/submit.txt")
  MJ=$(sed -n 's/^merge_job=//p' "$dir/submit.txt")
  if [[ -n $AJ ]]; then OUR_JOBS+=("$AJ"); fi
  if [[ -n $MJ ]]; then OUR_JOBS+=("$MJ"); fi
  [[ $AJ =~ ^[0-9]+$ && $MJ =~ ^[0-9]+$ ]]
}

# same_outputs REF OUT: OUT/samples.parquet and each *.parquet in REF equal (cmp) REF's.
same_outputs() {
  local ref=$1 out=$2 f name rc=0
  if [[ ! -s $ref/samples.parquet ]]; then say "  no $ref/samples.parquet"; return 1; fi
  for f in "$ref"/*.parquet; do
    name=$(basename "$f")
    if cmp -s "$f" "$out/$name"; then
      say "  $name: identical ($(stat -c %s "$f") bytes)"
    else
      say "  $name: DIFFERS or missing: $(cmp "$f" "$out/$name" 2>&1 | head -n 1)"
      rc=1
    fi
  done
  return $rc
}

count_chunks() { find "$1" -maxdepth 1 -name 'chunk-*.parquet' 2>/dev/null | wc -l; }

# ------------------------------------------------------------------ 0. preflight + start
say "work dir $WORK; grouser $GROUSER"
# One run at a time per machine: a second run would reuse (and the first one then stop)
# the same cluster. fd 9 is closed for the daemons start-local.sh starts (9>&-), so only
# this script holds the lock.
LOCK=${IT_LOCK:-/tmp/grouser-slurm-it.lock}
exec 9>>"$LOCK" || fatal "cannot open the lock file $LOCK"
if ! flock -n 9; then
  say "another integration-test.sh holds $LOCK: waiting (at most 300 s)"
  flock -w 300 9 || fatal "another integration-test.sh still holds $LOCK after 300 s"
fi
[[ -x $GROUSER ]] || fatal "grouser binary '$GROUSER' not found or not executable: run 'cargo build --release' (or set GROUSER_BIN)"
GROUSER=$(realpath -- "$GROUSER")
export GROUSER_BIN=$GROUSER
[[ -r $STUDY ]] || fatal "$STUDY not found"

say "starting the local Slurm cluster (log: $WORK/start.log)"
set +e
bash "$SCRIPT_DIR/start-local.sh" >"$WORK/start.log" 2>&1 9>&-
rc=$?
set -e
if ((rc != 0)); then
  cat "$WORK/start.log" >&2
  we_started=1 # let stop-local.sh clean up a partial start
  if ((rc == 3)); then
    fatal "Slurm could not be INSTALLED (apt-get install slurmctld slurmd slurm-client munge failed; see the log above). This test needs a real Slurm: it does not skip."
  fi
  fatal "the local Slurm cluster could not be STARTED (start-local.sh exit $rc; see the log above). This test needs a real Slurm: it does not skip."
fi
cluster_up=1
if [[ $(tail -n 1 "$WORK/start.log") == slurm_local=started ]]; then we_started=1; fi
ok "start-local.sh ($(tail -n 1 "$WORK/start.log"))"

# ------------------------------------------------------------------ a. unsharded
U=$WORK/unsharded
say "a. unsharded reference run"
if (cd "$REPO_ROOT" && "$GROUSER" run "$STUDY" --out "$U") >"$WORK/unsharded.log" 2>&1; then
  ok "a. unsharded grouser run studies/reference.toml (exit 0)"
else
  rc=$?
  cat "$WORK/unsharded.log" >&2
  fatal "a. unsharded grouser run studies/reference.toml failed with exit $rc"
fi
check "a. unsharded run wrote samples.parquet" test -s "$U/samples.parquet"

# submit.sh argument handling (no cluster needed)
dry=$(bash "$SCRIPT_DIR/submit.sh" "$STUDY" 4 --only 3,1,1 --chunk 512 --throttle 2 --out "$WORK/dry" --dry-run 2>&1) || true
# shellcheck disable=SC2016 # a literal $ARRAY_JOB in the dry-run text
dry_ok() {
  grep -qF -- '--array=1\,3%2' <<<"$dry" &&
    grep -qE -- "grouser\.sbatch run [^ ]+ [^ ]+ 4 [^ ]+/dry 512\)\$" <<<"$dry" &&
    grep -qF -- '--dependency=afterok:"$ARRAY_JOB" --kill-on-invalid-dep=yes' <<<"$dry" &&
    grep -qE -- "grouser\.sbatch merge [^ ]+ [^ ]+/dry\$" <<<"$dry"
}
check "submit.sh --dry-run --only 3,1,1 --chunk 512: --array=1,3%2, shards of 4, chunk 512, afterok + kill-on-invalid-dep" dry_ok
site=$(bash "$SCRIPT_DIR/submit.sh" "$STUDY" 4 --out "$WORK/dry" --account proj --qos=long --mem 2G \
  --constraint avx2 --mail-type END,FAIL --mail-user me@example.org --time 1:00:00 \
  --merge-cpus 2 --merge-mem 8G --merge-time 3:00:00 --module gcc/13 --setup "$WORK/setup.sh" \
  --dry-run -- --exclusive --reservation=r1 2>&1) || true
site_ok() {
  local array merge
  array=$(grep '^ARRAY_JOB=' <<<"$site") merge=$(grep -- '--dependency=' <<<"$site")
  for o in --account=proj --qos=long --constraint=avx2 '--mail-type=END\,FAIL' --mail-user=me@example.org --exclusive --reservation=r1; do
    grep -qF -- " $o " <<<"$array" && grep -qF -- " $o " <<<"$merge" || return 1
  done
  grep -qF -- ' --cpus-per-task=1 --mem=2G --time=1:00:00 ' <<<"$array" &&
    grep -qF -- ' --cpus-per-task=2 --mem=8G --time=3:00:00 ' <<<"$merge" &&
    grep -qF -- "GROUSER_MODULES=gcc/13 GROUSER_SETUP=$WORK/setup.sh" <<<"$site"
}
check "submit.sh passes --account/--qos/--constraint/--mail-*/-- options to both jobs, sizes the merge on its own, exports the setup hooks" site_ok
rejects() { ! bash "$SCRIPT_DIR/submit.sh" "$@" --dry-run >/dev/null 2>&1; }
bad_args_rejected() {
  rejects "$STUDY" 4 --only 4 && rejects "$STUDY" 4 --only 1,,2 && rejects "$STUDY" 4 --chunk 0
}
check "submit.sh rejects --only 4 for 4 shards, --only 1,,2 and --chunk 0" bad_args_rejected

# ------------------------------------------------------------------ b. 4 shards + merge
B=$WORK/sharded
mkdir -p "$B"
say "b. submit.sh studies/reference.toml 4 --out $B --setup setup.sh --merge-cpus 2"
# The site hook: sourced at the start of every job (here it only leaves a mark).
printf 'echo "${SLURM_ARRAY_TASK_ID:-merge}:${SLURM_CPUS_PER_TASK:-?}" >>%q\n' "$B/setup-ran" >"$WORK/setup.sh"
if ! submit_in "$WORK" "$B" "$STUDY" 4 --out "$B" --setup "$WORK/setup.sh" --merge-cpus 2; then
  bad "b. submit.sh studies/reference.toml 4"
else
  ok "b. submit.sh: array_job=$AJ merge_job=$MJ"
  dep=$(scontrol -o show job "$MJ" 2>/dev/null | grep -o 'Dependency=[^ ]*' | head -n 1 || true)
  check "b. merge job $MJ depends afterok on array $AJ ($dep)" grep -qE "^Dependency=afterok:${AJ}(_\*)?(\(|$)" <<<"$dep"
  if wait_jobs "$AJ" "$MJ" >"$B/wait.txt"; then wrc=0; else wrc=$?; fi
  sed 's/^/    /' "$B/wait.txt"
  check "b. 4 shards and the merge COMPLETED (wait-jobs.sh exit $wrc)" test "$wrc" -eq 0
  check "b. wait-jobs.sh listed ${AJ}_0..3 and $MJ COMPLETED" \
    test "$(grep -Ec "^${AJ}_[0-3] COMPLETED exit=0:0|^$MJ COMPLETED exit=0:0" "$B/wait.txt")" -eq 5
  all_done() { local k; for k in 0 1 2 3; do [[ -e $B/shards/shard-$k-of-4/shard.done ]] || return 1; done; }
  check "b. shard-0..3-of-4 each have shard.done" all_done
  threads_one() { local k; for k in 0 1 2 3; do grep -q ' threads=1 ' "$B/shards/shard-$k-of-4/run.log" || return 1; done; }
  check "b. each shard ran on 1 thread (SLURM_CPUS_PER_TASK=1, per run.log)" threads_one
  check "b. merged samples.parquet (and the other outputs) byte-identical to the unsharded run" same_outputs "$U" "$B"
  check "b. the --setup file ran in each of the 4 shards (1 CPU) and in the merge (--merge-cpus 2)" \
    test "$(sort "$B/setup-ran" 2>/dev/null | paste -sd, -)" = "0:1,1:1,2:1,3:1,merge:2"
fi

# ------------------------------------------------------------------ c. a failing shard
C=$WORK/failing
mkdir -p "$C"
cat >"$WORK/fail-wrapper.sh" <<'EOF'
#!/bin/sh
# Test wrapper around grouser: `run` in the array task GROUSER_IT_FAIL_TASK exits 1 before
# doing anything; everything else runs the real binary $GROUSER_IT_REAL.
if [ "${1:-}" = run ] && [ -n "${GROUSER_IT_FAIL_TASK:-}" ] &&
  [ "${SLURM_ARRAY_TASK_ID:-}" = "$GROUSER_IT_FAIL_TASK" ]; then
  echo "fail-wrapper: shard $SLURM_ARRAY_TASK_ID fails on purpose (GROUSER_IT_FAIL_TASK)" >&2
  exit 1
fi
exec "$GROUSER_IT_REAL" "$@"
EOF
chmod +x "$WORK/fail-wrapper.sh"
say "c. submit.sh studies/reference.toml 4 --chunk 2048 --grouser fail-wrapper.sh (shard 2 fails)"
if ! GROUSER_IT_FAIL_TASK=2 GROUSER_IT_REAL=$GROUSER \
  submit_in "$WORK" "$C" "$STUDY" 4 --out "$C" --chunk 2048 --grouser "$WORK/fail-wrapper.sh"; then
  bad "c. submit.sh with the failing wrapper"
else
  ok "c. submit.sh: array_job=$AJ merge_job=$MJ"
  if wait_jobs "$AJ" "$MJ" >"$C/wait.txt"; then wrc=0; else wrc=$?; fi
  sed 's/^/    /' "$C/wait.txt"
  check "c. wait-jobs.sh exits 1 (exit $wrc)" test "$wrc" -eq 1
  check "c. shard task ${AJ}_2 FAILED with exit 1" grep -q "^${AJ}_2 FAILED exit=1:0" "$C/wait.txt"
  check "c. shard tasks ${AJ}_0,1,3 COMPLETED" test "$(grep -Ec "^${AJ}_[013] COMPLETED exit=0:0" "$C/wait.txt")" -eq 3
  check "c. merge job $MJ CANCELLED with reason DependencyNeverSatisfied (never ran)" \
    grep -q "^$MJ CANCELLED .*reason=DependencyNeverSatisfied" "$C/wait.txt"
  check "c. no samples.parquet after the cancelled merge" test ! -e "$C/samples.parquet"

  set +e
  "$GROUSER" merge --out "$C" "$C/shards" >"$C/merge-by-hand.txt" 2>&1
  mrc=$?
  set -e
  sed 's/^/    /' "$C/merge-by-hand.txt"
  check "c. grouser merge by hand exits 1 (exit $mrc)" test "$mrc" -eq 1
  check "c. the merge message names the missing shard 2/4" \
    grep -qE "missing or incomplete: 2/4$" "$C/merge-by-hand.txt"
  check "c. the merge message gives 'grouser run ... --shard 2/4 --chunk 2048'" \
    grep -qF "grouser run $STUDY --out $C --shard 2/4 --chunk 2048" "$C/merge-by-hand.txt"
  check "c. the merge message gives 'scripts/slurm/submit.sh ... 4 --out ... --chunk 2048 --only 2'" \
    grep -qF "scripts/slurm/submit.sh $STUDY 4 --out $C --chunk 2048 --only 2" "$C/merge-by-hand.txt"

  # Run the suggested Slurm line as printed (from the repo root; its path is relative),
  # with the real grouser and without the failure switch.
  line=$(sed -n 's/^.*on Slurm: //p' "$C/merge-by-hand.txt" | head -n 1)
  read -r -a words <<<"$line"
  if [[ ${words[0]:-} != scripts/slurm/submit.sh ]]; then
    bad "c. no 'on Slurm: scripts/slurm/submit.sh ...' line to rerun"
  else
    say "c. rerunning as printed: $line"
    if ! submit_in "$REPO_ROOT" "$C" "${words[@]:1}"; then
      bad "c. $line"
    else
      ok "c. resubmitted only shard 2: array_job=$AJ merge_job=$MJ"
      if wait_jobs "$AJ" "$MJ" >"$C/wait2.txt"; then wrc=0; else wrc=$?; fi
      sed 's/^/    /' "$C/wait2.txt"
      check "c. shard 2 and the new merge COMPLETED (exit $wrc)" test "$wrc" -eq 0
      check "c. wait-jobs.sh listed only ${AJ}_2 and $MJ" \
        test "$(grep -Ec "^${AJ}_2 COMPLETED exit=0:0|^$MJ COMPLETED exit=0:0" "$C/wait2.txt")" -eq 2 -a \
        "$(grep -c '^[0-9]' "$C/wait2.txt")" -eq 2
      check "c. shard 2 reran with the other shards' chunk size (chunk=2048 in its run.log)" \
        grep -q ' chunk=2048 ' "$C/shards/shard-2-of-4/run.log"
      check "c. the merged result is byte-identical to the unsharded run" same_outputs "$U" "$C"
    fi
  fi
fi

# ------------------------------------------------------------------ d. cancel + resume
D=$WORK/resume
mkdir -p "$D"
BIG=$D/big.toml
cat >"$BIG" <<EOF
# A bigger study for the resume test: Saltelli with second-order indices, 10 inputs:
# 22 x 65536 = 1441792 rows, 352 chunks of 4096, 176 per shard (about 3 s per shard).
[study]
name = "resume-test"
seed = 7
output = "$D/default-out"

[model]
name = "paper-2023"
preset = "best-supported"
wheels = 4
time = 1.0

[base]
sets = ["$REPO_ROOT/data/rovers/khm.toml", "$REPO_ROOT/data/soils/paper-table2.toml"]

[vary]
w_w = { dist = "uniform", low = 0.006, high = 0.009 }
h_g = { dist = "uniform", low = 0.010, high = 0.020 }
w_r = { dist = "relative", spread = 0.1 }
phi = { dist = "truncated-normal", mean = 0.5236, sd = 0.05, low = 0.35, high = 0.70 }
k_x = { dist = "relative", spread = 0.2 }
rho = { dist = "truncated-normal", mean = 1650, sd = 50, low = 1450, high = 1850 }
K_p = { dist = "relative", spread = 0.2 }
n0 = { dist = "triangular", low = 1.2, mode = 1.4, high = 1.6 }
s = { dist = "uniform", low = 0.05, high = 0.3 }
theta_en = { dist = "uniform", low = 0.07, high = 0.11 }

[outputs]
keep = ["p", "v", "F_n", "F_tx", "F_g", "F_x"]

[design]
kind = "saltelli"
n = 65536
second_order = true

[run]
chunk = 4096
EOF
CHUNK=4096 ROWS=1441792
PER_SHARD=$((ROWS / CHUNK / 2)) # chunks per shard (ROWS is a multiple of 2 * CHUNK)
OUTD=$D/out
if ! "$GROUSER" validate "$BIG" >"$D/validate.txt" 2>&1 || ! grep -q " $ROWS rows)" "$D/validate.txt"; then
  cat "$D/validate.txt" >&2
  bad "d. the resume study $BIG is valid and has $ROWS rows"
elif ! submit_in "$WORK" "$D" "$BIG" 2 --out "$OUTD" --chunk "$CHUNK"; then
  bad "d. submit.sh big.toml 2 --chunk $CHUNK"
else
  ok "d. submit.sh big.toml 2 --chunk $CHUNK: array_job=$AJ merge_job=$MJ"
  S0=$OUTD/shards/shard-0-of-2 S1=$OUTD/shards/shard-1-of-2
  # Cancel as soon as both shards have committed at least 2 chunks (of $PER_SHARD each).
  deadline=$((SECONDS + TIMEOUT)) state=waiting
  while :; do
    if [[ -e $S0/shard.done || -e $S1/shard.done ]]; then state=too-fast; break; fi
    if (($(count_chunks "$S0/chunks") >= 2 && $(count_chunks "$S1/chunks") >= 2)); then state=ready; break; fi
    if ((SECONDS >= deadline)); then state=timeout; break; fi
    sleep 0.05
  done
  say "d. shards at cancel time: $(count_chunks "$S0/chunks") and $(count_chunks "$S1/chunks") chunks ($state)"
  scancel "$AJ" || true
  if wait_jobs "$AJ" "$MJ" >"$D/wait.txt"; then wrc=0; else wrc=$?; fi
  sed 's/^/    /' "$D/wait.txt"
  check "d. both shards were running with chunks committed when cancelled ($state)" test "$state" = ready
  check "d. shard tasks ${AJ}_0,1 CANCELLED" test "$(grep -Ec "^${AJ}_[01] CANCELLED " "$D/wait.txt")" -eq 2
  check "d. merge job $MJ CANCELLED (DependencyNeverSatisfied)" \
    grep -q "^$MJ CANCELLED .*reason=DependencyNeverSatisfied" "$D/wait.txt"
  n0=$(count_chunks "$S0/chunks") n1=$(count_chunks "$S1/chunks")
  say "d. after the cancel: shard 0 has $n0, shard 1 has $n1 committed chunks (of $PER_SHARD each)"
  check "d. chunks committed but incomplete (0 < $n0, $n1 < $PER_SHARD)" \
    test "$n0" -gt 0 -a "$n0" -lt "$PER_SHARD" -a "$n1" -gt 0 -a "$n1" -lt "$PER_SHARD"
  check "d. no shard.done after the cancel" test ! -e "$S0/shard.done" -a ! -e "$S1/shard.done"
  check "d. no samples.parquet after the cancel" test ! -e "$OUTD/samples.parquet"

  say "d. resubmitting the same command"
  if ! submit_in "$WORK" "$D" "$BIG" 2 --out "$OUTD" --chunk "$CHUNK"; then
    bad "d. resubmit submit.sh big.toml 2 --chunk $CHUNK"
  else
    ok "d. resubmitted: array_job=$AJ merge_job=$MJ"
    if wait_jobs "$AJ" "$MJ" >"$D/wait2.txt"; then wrc=0; else wrc=$?; fi
    sed 's/^/    /' "$D/wait2.txt"
    check "d. the resubmitted shards and merge COMPLETED (exit $wrc)" test "$wrc" -eq 0
    check "d. both shards have shard.done" test -e "$S0/shard.done" -a -e "$S1/shard.done"
    resumed_ok() { # resumed_ok SHARD_DIR COMMITTED_CHUNKS
      local line resumed evaluated
      line=$(tail -n 1 "$1/run.log" 2>/dev/null) || return 1
      say "  $(basename "$1") run.log: $line"
      [[ $(wc -l <"$1/run.log") -eq 1 ]] || return 1 # the cancelled run logged nothing
      resumed=$(sed -nE 's/.* resumed=([0-9]+) .*/\1/p' <<<"$line")
      evaluated=$(sed -nE 's/.* evaluated=([0-9]+) .*/\1/p' <<<"$line")
      [[ -n $resumed && -n $evaluated ]] || return 1
      ((resumed > 0 && resumed == $2 * CHUNK && resumed + evaluated == PER_SHARD * CHUNK))
    }
    check "d. shard 0's second run resumed: resumed=$((n0 * CHUNK)) (> 0) in run.log" resumed_ok "$S0" "$n0"
    check "d. shard 1's second run resumed: resumed=$((n1 * CHUNK)) (> 0) in run.log" resumed_ok "$S1" "$n1"
    say "d. unsharded run of the resume study, for comparison"
    if "$GROUSER" run "$BIG" --out "$D/unsharded" --chunk "$CHUNK" >"$D/unsharded.log" 2>&1; then
      check "d. the resumed, merged samples.parquet equals an unsharded run" same_outputs "$D/unsharded" "$OUTD"
    else
      cat "$D/unsharded.log" >&2
      bad "d. unsharded run of the resume study"
    fi
  fi
fi

# ------------------------------------------------------------------ e. stop
if ((we_started)); then
  cp "$BASE/run/started.pids" "$WORK/started.pids" 2>/dev/null || true
  if bash "$SCRIPT_DIR/stop-local.sh" >"$WORK/stop.log" 2>&1 9>&-; then
    we_started=0 cluster_up=0
    ok "stop-local.sh"
  else
    cat "$WORK/stop.log" >&2
    bad "stop-local.sh"
  fi
else
  say "the cluster was already running before this test: leaving it running"
  if ((${#OUR_JOBS[@]})); then timeout 15 scancel "${OUR_JOBS[@]}" 2>/dev/null || true; fi
  OUR_JOBS=()
fi

finished=1
summary
((failed == 0))
