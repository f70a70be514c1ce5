#!/usr/bin/env bash
# submit.sh STUDY SHARDS [options]: run a grouser study on Slurm as a sharded job array plus
# a merge job.
#
#   array job  sbatch --array=0-(SHARDS-1)[%K] --cpus-per-task=C ... --wrap
#                "grouser run STUDY --shard $SLURM_ARRAY_TASK_ID/$SLURM_ARRAY_TASK_COUNT --out DIR"
#              (0-based shard ids K/N, K in 0..N-1; each task writes DIR/shards/shard-K-of-N/
#              and sizes its threads from SLURM_CPUS_PER_TASK by itself)
#   merge job  sbatch --dependency=afterok:ARRAYJOB --kill-on-invalid-dep=yes ... --wrap
#                "grouser merge --out DIR DIR/shards"
#              (runs only if every shard succeeded; otherwise Slurm cancels it with
#              Reason=DependencyNeverSatisfied)
# Prints `array_job=ID` and `merge_job=ID` (then wait with wait-jobs.sh ID ID).
# Slurm logs go to DIR/slurm/run-ARRAYJOB_TASK.log and DIR/slurm/merge-JOB.log.
# Jobs inherit the submitter's environment and run in the current directory.
#
# Options:
#   --throttle K        at most K shards run at once (--array=...%K)
#   --cpus-per-task C   CPUs per shard and for the merge job (default 1)
#   --out DIR           output directory (default ./runs/<study file name without extension>)
#   --grouser PATH      grouser binary (default $GROUSER_BIN, else <repo>/target/release/grouser,
#                       else `grouser` on PATH)
#   --partition P       Slurm partition (default: the cluster's default partition)
#   --time T            time limit per job, any sbatch --time format
#   --dry-run           print the sbatch commands instead of running them
set -euo pipefail

SCRIPT_DIR=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
REPO_ROOT=$(cd "$SCRIPT_DIR/../.." && pwd)

usage() {
  echo "usage: submit.sh STUDY SHARDS [--throttle K] [--cpus-per-task C] [--out DIR]" \
    "[--grouser PATH] [--partition P] [--time T] [--dry-run]" >&2
  exit 2
}
die() { echo "submit.sh: ERROR: $*" >&2; exit 1; }

positional=()
THROTTLE='' CPUS=1 OUT='' GROUSER=${GROUSER_BIN:-} PARTITION='' TIME='' DRY_RUN=0
while (($#)); do
  case $1 in
    --throttle | --cpus-per-task | --out | --grouser | --partition | --time)
      (($# >= 2)) || { echo "submit.sh: $1 needs a value" >&2; usage; }
      case $1 in
        --throttle) THROTTLE=$2 ;;
        --cpus-per-task) CPUS=$2 ;;
        --out) OUT=$2 ;;
        --grouser) GROUSER=$2 ;;
        --partition) PARTITION=$2 ;;
        --time) TIME=$2 ;;
      esac
      shift 2 ;;
    --throttle=* | --cpus-per-task=* | --out=* | --grouser=* | --partition=* | --time=*)
      set -- "${1%%=*}" "${1#*=}" "${@:2}" ;;
    --dry-run) DRY_RUN=1; shift ;;
    -h | --help) sed -n '2,/^set -euo/p' "$0" | sed '$d; s/^# \{0,1\}//'; exit 0 ;;
    --) shift; positional+=("$@"); break ;;
    -*) echo "submit.sh: unknown option '$1'" >&2; usage ;;
    *) positional+=("$1"); shift ;;
  esac
done
((${#positional[@]} == 2)) || usage
STUDY=${positional[0]} SHARDS=${positional[1]}

is_posint() { [[ $1 =~ ^[1-9][0-9]*$ ]]; }
is_posint "$SHARDS" || die "SHARDS must be a positive integer, got '$SHARDS'"
[[ -z $THROTTLE ]] || is_posint "$THROTTLE" || die "--throttle must be a positive integer, got '$THROTTLE'"
is_posint "$CPUS" || die "--cpus-per-task must be a positive integer, got '$CPUS'"
[[ -n $STUDY ]] || die "STUDY is empty"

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
if ((!DRY_RUN)); then
  [[ -x $GROUSER ]] || die "grouser binary '$GROUSER' is not executable (build it or pass --grouser PATH)"
  command -v sbatch >/dev/null || die "sbatch not found (start a cluster with scripts/slurm/start-local.sh)"
fi

# POSIX single-quoting for the --wrap command line (sbatch runs it with /bin/sh).
shq() { local s=${1//\'/\'\\\'\'}; printf "'%s'" "$s"; }

LOGDIR=$OUT/slurm
array_spec=0-$((SHARDS - 1))${THROTTLE:+%$THROTTLE}
common=(--parsable --cpus-per-task="$CPUS")
[[ -n $PARTITION ]] && common+=(--partition="$PARTITION")
[[ -n $TIME ]] && common+=(--time="$TIME")
study_name=$(basename -- "$STUDY")
study_name=${study_name%.*}

run_wrap="exec $(shq "$GROUSER") run $(shq "$STUDY")"
# shellcheck disable=SC2016 # expanded by the job's shell, per array task
run_wrap+=' --shard "$SLURM_ARRAY_TASK_ID/$SLURM_ARRAY_TASK_COUNT"'
run_wrap+=" --out $(shq "$OUT")"
array_cmd=(sbatch "${common[@]}" --job-name="grouser-run-$study_name" --array="$array_spec"
  --output="$LOGDIR/run-%A_%a.log" --wrap "$run_wrap")

merge_wrap="exec $(shq "$GROUSER") merge --out $(shq "$OUT") $(shq "$OUT/shards")"
merge_cmd() { # merge_cmd ARRAYJOB
  printf '%s\0' sbatch "${common[@]}" --job-name="grouser-merge-$study_name" \
    --dependency="afterok:$1" --kill-on-invalid-dep=yes \
    --output="$LOGDIR/merge-%j.log" --wrap "$merge_wrap"
}

# shellcheck disable=SC2016 # the dry run prints shell text, unexpanded on purpose
if ((DRY_RUN)); then
  echo "# dry run: the commands submit.sh would run"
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
