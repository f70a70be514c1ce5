#!/usr/bin/env bash
# pyenv.sh: create (idempotently) the Python virtualenv used to analyse grouser's outputs,
# with pinned pandas, pyarrow, polars, numpy, SALib and matplotlib from PyPI.
#
# The venv lives at ${GROUSER_VENV:-.venv}; a relative path is taken relative to the repo
# root (found from this script's location, not the current directory). A stamp file
# (<venv>/.grouser-pins) records the pins and the interpreter; when it matches, the venv is
# reused as is (no network). When it does not match, the venv is rebuilt with
# `python -m venv --clear` (only if the directory is a venv or empty, never anything else).
# pip's output goes to stderr; the last line of stdout is the venv's python path, so
#     PY=$(scripts/pyenv.sh | tail -n 1)
#
# Knobs (environment):
#   GROUSER_VENV    venv directory (default .venv under the repo root)
#   GROUSER_PYTHON  interpreter to build it with (default python3.11, else python3); the
#                   pins below were checked on CPython 3.11
#   PIP_*           pip's own settings (index, cache, ...) pass through
set -euo pipefail

PINS=(
  numpy==2.4.6
  pandas==3.1.2
  pyarrow==26.0.1
  polars==2.2.0
  SALib==1.6.0
  matplotlib==3.11.2
)

SCRIPT_DIR=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
REPO_ROOT=$(cd "$SCRIPT_DIR/.." && pwd)
VENV=${GROUSER_VENV:-.venv}
[[ $VENV == /* ]] || VENV=$REPO_ROOT/$VENV
VENV=$(realpath -m -- "$VENV")
STAMP=$VENV/.grouser-pins

log() { echo "[pyenv] $*" >&2; }
die() { echo "pyenv.sh: ERROR: $*" >&2; exit 1; }

if [[ -n ${GROUSER_PYTHON:-} ]]; then
  PY=$GROUSER_PYTHON
elif command -v python3.11 >/dev/null; then
  PY=python3.11
else
  PY=python3
fi
command -v "$PY" >/dev/null || die "no interpreter '$PY' (set GROUSER_PYTHON)"
PY_ID=$("$PY" -c 'import platform, sys; print(platform.python_implementation(), platform.python_version(), sys.base_prefix)') ||
  die "'$PY' does not run"
case $PY_ID in
  "CPython 3.11."*) ;;
  *) log "warning: the pins were checked on CPython 3.11, this is $PY_ID" ;;
esac

want_stamp() {
  echo "python: $PY_ID"
  printf 'pin: %s\n' "${PINS[@]}"
}

# One build at a time: tests run in parallel and each asks for the venv; the others wait
# here for the first to finish (then reuse it), instead of clearing it under its feet.
mkdir -p -- "$(dirname -- "$VENV")"
exec 9>"$VENV.lock"
if command -v flock >/dev/null; then
  flock 9
else
  log "warning: no flock: concurrent callers may race while the venv is built"
fi

VPY=$VENV/bin/python
if [[ -x $VPY && -f $STAMP ]] && [[ $(cat "$STAMP") == "$(want_stamp)" ]] && "$VPY" -c '' 2>/dev/null; then
  log "reusing $VENV (pins match $STAMP)"
  echo "$VPY"
  exit 0
fi

clear=(--clear)
if [[ -e $VENV ]]; then
  if [[ -f $VENV/pyvenv.cfg ]]; then
    if [[ ! -f $STAMP ]] && [[ $("$VPY" -c 'import platform, sys; print(platform.python_implementation(), platform.python_version(), sys.base_prefix)' 2>/dev/null) == "$PY_ID" ]]; then
      log "finishing the install into $VENV (an earlier run did not complete)"
      clear=()
    else
      log "rebuilding $VENV: its pins or interpreter differ from $STAMP"
    fi
  elif [[ -d $VENV && -z $(ls -A "$VENV") ]]; then
    :
  else
    die "$VENV exists and is not a virtualenv; move it away or set GROUSER_VENV"
  fi
fi
rm -f "$STAMP"
"$PY" -m venv "${clear[@]}" "$VENV" >&2 || die "python -m venv $VENV failed"
log "installing ${PINS[*]} (pip output follows on stderr)"
"$VPY" -m pip install --disable-pip-version-check --no-input -q "${PINS[@]}" >&2 ||
  die "pip install ${PINS[*]} failed"
"$VPY" - "${PINS[@]}" >&2 <<'EOF' || die "the installed packages do not import or do not match the pins"
import importlib, importlib.metadata as md, sys
bad = []
for pin in sys.argv[1:]:
    name, want = pin.split("==")
    importlib.import_module(name)
    have = md.version(name)
    print(f"[pyenv] {name} {have}")
    if have != want:
        bad.append(f"{name}: want {want}, have {have}")
sys.exit("; ".join(bad) or None)
EOF
"$VPY" -m pip freeze --disable-pip-version-check >"$VENV/requirements.lock" 2>/dev/null || true
want_stamp >"$STAMP"
log "ready: $VENV (full freeze in $VENV/requirements.lock)"
echo "$VPY"
