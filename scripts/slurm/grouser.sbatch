#!/bin/bash
# grouser.sbatch: the batch script scripts/slurm/submit.sh submits, once as the shard array
# and once as the merge job. A site edits this file (or a copy, passed to submit.sh with
# --template FILE) to suit its cluster: the #SBATCH defaults below, and the setup block
# (module load, a conda or spack environment, scratch folders). Options given to submit.sh
# on the command line override the #SBATCH lines here.
#
# submit.sh calls it with one of
#     run   GROUSER STUDY SHARDS OUT [CHUNK]    (an array task: shard $SLURM_ARRAY_TASK_ID)
#     merge GROUSER OUT                         (after every shard succeeded)
# and these in the environment (jobs inherit the submitter's environment):
#     GROUSER_MODULES  space-separated modules to `module load` (submit.sh --module NAME)
#     GROUSER_SETUP    a shell file to source before grouser runs (submit.sh --setup FILE)
#
# Site defaults: uncomment and edit (a "#SBATCH" line must start the line to count).
##SBATCH --account=myproject
##SBATCH --qos=normal
##SBATCH --constraint=intel
##SBATCH --mail-type=END,FAIL

set -u

# ---------------------------------------------------------------- site setup (edit here)
# e.g.  module purge; module load gcc/13
for m in ${GROUSER_MODULES:-}; do
  module load "$m" || { echo "grouser.sbatch: module load $m failed" >&2; exit 1; }
done
if [ -n "${GROUSER_SETUP:-}" ]; then
  # shellcheck disable=SC1090 # a site file, named at submission
  . "$GROUSER_SETUP" || { echo "grouser.sbatch: sourcing $GROUSER_SETUP failed" >&2; exit 1; }
fi
# ---------------------------------------------------------------- end of site setup

role=${1:-}
shift || true
case $role in
  run)
    grouser=$1 study=$2 shards=$3 out=$4 chunk=${5:-}
    set -- "$grouser" run "$study" --shard "$SLURM_ARRAY_TASK_ID/$shards" --out "$out"
    if [ -n "$chunk" ]; then set -- "$@" --chunk "$chunk"; fi
    "$@"
    rc=$?
    # Exit status 3 means "complete, some samples failed": those are rows with a status in
    # the shard's output, so the shard counts as done for the afterok merge.
    if [ "$rc" -eq 3 ]; then
      echo "grouser: some samples failed (recorded as rows); shard complete" >&2
      rc=0
    fi
    exit "$rc"
    ;;
  merge)
    exec "$1" merge --out "$2" "$2/shards"
    ;;
  *)
    echo "grouser.sbatch: unknown role '$role' (want run or merge); submit it with scripts/slurm/submit.sh" >&2
    exit 2
    ;;
esac
