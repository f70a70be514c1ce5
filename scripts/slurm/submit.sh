#!/usr/bin/env bash
# submit.sh STUDY SHARDS [options]: run a grouser study on Slurm as a sharded job array plus
# a merge job.
#
#   array job  sbatch --array=0-(SHARDS-1)[%K] (or --array=K1,K2,... with --only)
#                --cpus-per-task=C [site options] TEMPLATE run GROUSER STUDY SHARDS DIR [CHUNK]
#              TEMPLATE (default scripts/slurm/grouser.sbatch, a batch script a site may
#              edit) runs "grouser run STUDY --shard $SLURM_ARRAY_TASK_ID/SHARDS --out DIR
#              [--chunk C]" (0-based shard ids K/N, K in 0..N-1; each task writes
#              DIR/shards/shard-K-of-N/ and sizes its threads from SLURM_CPUS_PER_TASK by
#              itself; N is written into the command, not taken from
#              SLURM_ARRAY_TASK_COUNT, so --only stays correct)
#   merge job  sbatch --dependency=afterok:ARRAYJOB --kill-on-invalid-dep=yes
#                [merge sizing] [site options] TEMPLATE merge GROUSER DIR
#              runs "grouser merge --out DIR DIR/shards" (only if every submitted shard
#              succeeded; otherwise Slurm cancels it with Reason=DependencyNeverSatisfied.
#              The merge itself checks that all N shards are complete and, if not, exits 1
#              naming the missing ones and the `submit.sh ... --only K1,K2` line that
#              reruns just those). The merge assembles every shard and runs every analysis
#              of the study on one node, so it is sized on its own: --merge-cpus,
#              --merge-mem, --merge-time (default: the shards' --cpus-per-task, --mem, --time).
# Prints `array_job=ID` and `merge_job=ID` (then wait with wait-jobs.sh ID ID).
# Slurm logs go to DIR/slurm/run-ARRAYJOB_TASK.log and DIR/slurm/merge-JOB.log.
# Jobs inherit the submitter's environment and run in the current directory.
#
# Site setup (module load): --module NAME (repeatable) loads modules, --setup FILE sources
# a shell file at the start of every job, before grouser runs; for anything else, edit the
# setup block of grouser.sbatch (or a copy, passed with --template FILE).
#
# Resuming (time limit, pre-emption, scancel, node failure): every shard commits its work
# chunk by chunk (DIR/shards/shard-K-of-N/chunks/, each file renamed into place when
# complete) and writes shard.done only at the end. Resubmitting with the SAME STUDY, SHARDS
# and --out (all shards, or just the unfinished ones with --only K1,K2) therefore resumes:
# committed chunks are skipped and only the rest is evaluated (the shard's run.log line
# then shows resumed=ROWS > 0). A shard that already finished is skipped almost at once.
# Without --chunk, a (re)submission into an OUT that already holds shards uses their chunk
# size, and a different --chunk is refused (one merge needs one chunk size). A different
# --out starts from scratch; a changed study file is refused (grouser exits 1), so keep
# the study file unchanged between the runs. A job requeued by Slurm (--requeue,
# pre-emption with requeue) reruns the same command and so resumes the same way.
#
# Options:
#   --only K1,K2,...    submit only these shard indices (0-based, each < SHARDS), e.g. the
#                       ones `grouser merge` reported missing, plus a new merge job
#   --chunk C           rows per chunk (checkpoint unit), passed to `grouser run --chunk`
#                       (default: the study's [run] chunk); results do not depend on it
#   --throttle K        at most K shards run at once (--array=...%K)
#   --cpus-per-task C   CPUs per shard (default 1)
#   --out DIR           output directory (default ./runs/<study file name without extension>)
#   --grouser PATH      grouser binary (default $GROUSER_BIN, else <repo>/target/release/grouser,
#                       else `grouser` on PATH)
#   --partition P       Slurm partition (default: the cluster's default partition)
#   --time T            time limit per shard, any sbatch --time format
#   --mem M             memory per shard node, any sbatch --mem format (e.g. 4G)
#   --account A, --qos Q, --constraint C, --mail-type T, --mail-user U
#                       passed to sbatch for both jobs (sbatch's own meaning)
#   --merge-cpus C, --merge-mem M, --merge-time T
#                       the merge job's size (default: --cpus-per-task, --mem, --time)
#   --module NAME       `module load NAME` at the start of every job (repeatable)
#   --setup FILE        source FILE at the start of every job (e.g. module loads, a venv)
#   --template FILE     the batch script to submit (default scripts/slurm/grouser.sbatch)
#   --dry-run           print the sbatch commands instead of running them
#   -- SBATCH_OPTION... any further sbatch options, for both jobs, after a `--`
#                       (e.g. -- --exclusive --gres=gpu:0 --reservation=R)
# Exit status: 0 submitted (or printed); 1 sbatch failed or a file is missing; 2 bad usage.
set -euo pipefail

SCRIPT_DIR=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
REPO_ROOT=$(cd "$SCRIPT_DIR/../.." && pwd)

usage() {
  echo "usage: submit.sh STUDY SHARDS [--only K1,K2,...] [--chunk C] [--throttle K]" \
    "[--cpus-per-task C] [--out DIR] [--grouser PATH] [--partition P] [--time T] [--mem M]" \
    "[--account A] [--qos Q] [--constraint C] [--mail-type T] [--mail-user U]" \
    "[--merge-cpus C] [--merge-mem M] [--merge-time T] [--module NAME]... [--setup FILE]" \
    "[--template FILE] [--dry-run] [-- SBATCH_OPTION...]  (--help for details)" >&2
  exit 2
}
die() { echo "submit.sh: ERROR: $*" >&2; exit 1; }
bad_usage() { echo "submit.sh: $*" >&2; usage; }

positional=()
THROTTLE='' CPUS=1 OUT='' GROUSER=${GROUSER_BIN:-} PARTITION='' TIME='' DRY_RUN=0 ONLY='' CHUNK=''
MEM='' ACCOUNT='' QOS='' CONSTRAINT='' MAIL_TYPE='' MAIL_USER=''
MERGE_CPUS='' MERGE_MEM='' MERGE_TIME='' SETUP='' TEMPLATE=$SCRIPT_DIR/grouser.sbatch
modules=() extra=()
valued='--throttle|--cpus-per-task|--out|--grouser|--partition|--time|--only|--chunk|--mem|--account|--qos|--constraint|--mail-type|--mail-user|--merge-cpus|--merge-mem|--merge-time|--module|--setup|--template'
while (($#)); do
  if [[ $1 == --*=* && ${1%%=*} =~ ^($valued)$ ]]; then
    set -- "${1%%=*}" "${1#*=}" "${@:2}"
  fi
  if [[ $1 =~ ^($valued)$ ]]; then
    (($# >= 2)) || { echo "submit.sh: $1 needs a value" >&2; usage; }
    case $1 in
      --throttle) THROTTLE=$2 ;;
      --cpus-per-task) CPUS=$2 ;;
      --out) OUT=$2 ;;
      --grouser) GROUSER=$2 ;;
      --partition) PARTITION=$2 ;;
      --time) TIME=$2 ;;
      --only) ONLY=$2 ;;
      --chunk) CHUNK=$2 ;;
      --mem) MEM=$2 ;;
      --account) ACCOUNT=$2 ;;
      --qos) QOS=$2 ;;
      --constraint) CONSTRAINT=$2 ;;
      --mail-type) MAIL_TYPE=$2 ;;
      --mail-user) MAIL_USER=$2 ;;
      --merge-cpus) MERGE_CPUS=$2 ;;
      --merge-mem) MERGE_MEM=$2 ;;
      --merge-time) MERGE_TIME=$2 ;;
      --module) modules+=("$2") ;;
      --setup) SETUP=$2 ;;
      --template) TEMPLATE=$2 ;;
    esac
    shift 2
    continue
  fi
  case $1 in
    --dry-run) DRY_RUN=1; shift ;;
    -h | --help) sed -n '2,/^set -euo/p' "$0" | sed '$d; s/^# \{0,1\}//'; exit 0 ;;
    --) shift; extra=("$@"); break ;;
    -*) echo "submit.sh: unknown option '$1' (sbatch options go after --)" >&2; usage ;;
    *) positional+=("$1"); shift ;;
  esac
done
((${#positional[@]} == 2)) || usage
STUDY=${positional[0]} SHARDS=${positional[1]}

is_posint() { [[ $1 =~ ^[1-9][0-9]*$ ]]; }
is_posint "$SHARDS" || bad_usage "SHARDS must be a positive integer, got '$SHARDS'"
[[ -z $THROTTLE ]] || is_posint "$THROTTLE" || bad_usage "--throttle must be a positive integer, got '$THROTTLE'"
is_posint "$CPUS" || bad_usage "--cpus-per-task must be a positive integer, got '$CPUS'"
[[ -z $MERGE_CPUS ]] || is_posint "$MERGE_CPUS" || bad_usage "--merge-cpus must be a positive integer, got '$MERGE_CPUS'"
for m in "${modules[@]}"; do
  [[ $m =~ ^[A-Za-z0-9._/+@-]+$ ]] || bad_usage "--module '$m' is not a module name (letters, digits, . _ / + @ -)"
done
[[ -z $CHUNK ]] || is_posint "$CHUNK" || bad_usage "--chunk must be a positive integer, got '$CHUNK'"
[[ -n $STUDY ]] || bad_usage "STUDY is empty"

# --only K1,K2,...: 0-based shard ids, each < SHARDS; sorted, duplicates dropped.
if [[ -n $ONLY ]]; then
  [[ $ONLY =~ ^[0-9]+(,[0-9]+)*$ ]] ||
    bad_usage "--only wants comma-separated shard indices like 1,3 (0-based), got '$ONLY'"
  only_ids=()
  IFS=, read -r -a only_raw <<<"$ONLY"
  for k in "${only_raw[@]}"; do
    k=$((10#$k))
    ((k < SHARDS)) || bad_usage "--only: shard index $k is out of range for $SHARDS shards (0..$((SHARDS - 1)))"
    only_ids+=("$k")
  done
  ONLY=$(printf '%s\n' "${only_ids[@]}" | sort -n -u | paste -sd, -)
fi

# Absolute paths, so that the jobs do not depend on their working directory.
if [[ -e $STUDY ]]; then
  STUDY=$(realpath -- "$STUDY")
elif ((!DRY_RUN)); then
  die "study file '$STUDY' not found"
fi
if [[ -z $OUT ]]; then
  name=$(basename -- "$STUDY")
  OUT=runs/${name%.*}
fi
OUT=$(realpath -m -- "$OUT")
if [[ -z $GROUSER ]]; then
  if [[ -x $REPO_ROOT/target/release/grouser ]]; then
    GROUSER=$REPO_ROOT/target/release/grouser
  else
    GROUSER=$(command -v grouser || echo grouser)
  fi
fi
if [[ $GROUSER == */* ]]; then GROUSER=$(realpath -m -- "$GROUSER"); fi
TEMPLATE=$(realpath -m -- "$TEMPLATE")
[[ -z $SETUP ]] || SETUP=$(realpath -m -- "$SETUP")
if ((!DRY_RUN)); then
  [[ -r $TEMPLATE ]] || die "batch template '$TEMPLATE' is not readable (--template FILE)"
  [[ -z $SETUP || -r $SETUP ]] || die "setup file '$SETUP' is not readable (--setup FILE)"
  [[ -x $GROUSER ]] || die "grouser binary '$GROUSER' is not executable (build it or pass --grouser PATH)"
  command -v sbatch >/dev/null || die "sbatch not found (start a cluster with scripts/slurm/start-local.sh)"
fi

LOGDIR=$OUT/slurm
# One chunk size per sharded run: the merge takes chunk K of the study from whichever shard
# holds it, so every shard of OUT must use the same chunk size. Shards already in
# OUT/shards fix it: without --chunk, use theirs (so a rerun of missing shards matches the
# finished ones); a different --chunk is refused.
existing_chunk='' existing_from=''
for m in "$OUT"/shards/shard-*-of-"$SHARDS"/manifest.txt; do
  [[ -r $m ]] || continue
  c=$(sed -n 's/^chunk[[:space:]]*=[[:space:]]*\([0-9][0-9]*\)[[:space:]]*$/\1/p' "$m" | head -n 1)
  if [[ -n $c ]]; then existing_chunk=$c existing_from=$m; break; fi
done
if [[ -n $existing_chunk ]]; then
  if [[ -z $CHUNK ]]; then
    CHUNK=$existing_chunk
    echo "submit.sh: using chunk size $CHUNK of the existing shards (from $existing_from)" >&2
  elif ((CHUNK != existing_chunk)); then
    die "--chunk $CHUNK differs from the chunk size $existing_chunk of the shards already in" \
      "$OUT/shards ($existing_from); all shards of one merge need the same chunk size:" \
      "drop --chunk (or pass --chunk $existing_chunk), or use another --out"
  fi
fi

if [[ -n $ONLY ]]; then
  array_spec=$ONLY${THROTTLE:+%$THROTTLE}
else
  array_spec=0-$((SHARDS - 1))${THROTTLE:+%$THROTTLE}
fi
# Options of both jobs: the site's (account, qos, ...), then anything after `--`.
site=()
[[ -n $PARTITION ]] && site+=(--partition="$PARTITION")
[[ -n $ACCOUNT ]] && site+=(--account="$ACCOUNT")
[[ -n $QOS ]] && site+=(--qos="$QOS")
[[ -n $CONSTRAINT ]] && site+=(--constraint="$CONSTRAINT")
[[ -n $MAIL_TYPE ]] && site+=(--mail-type="$MAIL_TYPE")
[[ -n $MAIL_USER ]] && site+=(--mail-user="$MAIL_USER")
shard_size=(--cpus-per-task="$CPUS")
[[ -n $MEM ]] && shard_size+=(--mem="$MEM")
[[ -n $TIME ]] && shard_size+=(--time="$TIME")
merge_size=(--cpus-per-task="${MERGE_CPUS:-$CPUS}")
[[ -n ${MERGE_MEM:-$MEM} ]] && merge_size+=(--mem="${MERGE_MEM:-$MEM}")
[[ -n ${MERGE_TIME:-$TIME} ]] && merge_size+=(--time="${MERGE_TIME:-$TIME}")
study_name=$(basename -- "$STUDY")
study_name=${study_name%.*}

# The jobs' environment: the submitter's, plus the setup hooks for the template.
export GROUSER_MODULES="${modules[*]}"
export GROUSER_SETUP="$SETUP"

array_cmd=(sbatch --parsable "${shard_size[@]}" "${site[@]}" "${extra[@]}"
  --job-name="grouser-run-$study_name" --array="$array_spec"
  --output="$LOGDIR/run-%A_%a.log" "$TEMPLATE" run "$GROUSER" "$STUDY" "$SHARDS" "$OUT")
[[ -z $CHUNK ]] || array_cmd+=("$CHUNK")

merge_cmd() { # merge_cmd ARRAYJOB
  printf '%s\0' sbatch --parsable "${merge_size[@]}" "${site[@]}" "${extra[@]}" \
    --job-name="grouser-merge-$study_name" \
    --dependency="afterok:$1" --kill-on-invalid-dep=yes \
    --output="$LOGDIR/merge-%j.log" "$TEMPLATE" merge "$GROUSER" "$OUT"
}

# shellcheck disable=SC2016 # the dry run prints shell text, unexpanded on purpose
if ((DRY_RUN)); then
  echo "# dry run: the commands submit.sh would run${ONLY:+ (only shards $ONLY of $SHARDS)}"
  printf 'export GROUSER_MODULES=%q GROUSER_SETUP=%q\n' "$GROUSER_MODULES" "$GROUSER_SETUP"
  printf 'mkdir -p %q\n' "$LOGDIR"
  printf 'ARRAY_JOB=$('; printf ' %q' "${array_cmd[@]}"; echo ')'
  mapfile -d '' m < <(merge_cmd @ARRAY_JOB@)
  printf ' %q' "${m[@]}" | sed 's/^ //; s/afterok:@ARRAY_JOB@/afterok:"$ARRAY_JOB"/'; echo
  exit 0
fi

mkdir -p "$LOGDIR" || die "cannot create $LOGDIR"
array_out=$("${array_cmd[@]}") || die "sbatch of the shard array failed"
ARRAY_JOB=${array_out%%;*}
[[ $ARRAY_JOB =~ ^[0-9]+$ ]] || die "unexpected sbatch output: '$array_out'"
echo "array_job=$ARRAY_JOB"

mapfile -d '' m < <(merge_cmd "$ARRAY_JOB")
if ! merge_out=$("${m[@]}"); then
  scancel "$ARRAY_JOB" || true
  die "sbatch of the merge job failed; cancelled array job $ARRAY_JOB"
fi
MERGE_JOB=${merge_out%%;*}
[[ $MERGE_JOB =~ ^[0-9]+$ ]] || die "unexpected sbatch output: '$merge_out'"
echo "merge_job=$MERGE_JOB"
