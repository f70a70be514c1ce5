#!/usr/bin/env bash
# chromium.sh: make sure a headless-capable Chromium is installed, and print its path on
# the last line of stdout:
#     CHROMIUM=$(bash scripts/browser/chromium.sh | tail -n 1)
#
# Uses $GROUSER_CHROMIUM, or `chromium` / `chromium-browser` on PATH; when none is found,
# installs Debian's `chromium` package with apt-get (apt-get update first;
# --no-install-recommends), as scripts/slurm/start-local.sh does for Slurm. Needs root
# (or sudo without a password) for the install.
set -euo pipefail
log() { echo "[chromium] $*" >&2; }
die() { echo "chromium.sh: ERROR: $*" >&2; exit 1; }

find_it() {
  if [[ -n ${GROUSER_CHROMIUM:-} ]]; then
    command -v "$GROUSER_CHROMIUM" && return 0
    die "GROUSER_CHROMIUM=$GROUSER_CHROMIUM is not an executable"
  fi
  command -v chromium || command -v chromium-browser || return 1
}

if path=$(find_it); then
  echo "$path"
  exit 0
fi
command -v apt-get >/dev/null || die "no chromium on PATH and no apt-get to install it: install Chromium and set GROUSER_CHROMIUM"
SUDO=()
if [[ $(id -u) -ne 0 ]]; then
  command -v sudo >/dev/null || die "installing chromium needs root (or sudo)"
  SUDO=(sudo -n)
fi
log "installing Debian's chromium package (apt-get output follows on stderr)"
"${SUDO[@]}" apt-get update >&2 || die "apt-get update failed"
DEBIAN_FRONTEND=noninteractive "${SUDO[@]}" apt-get install -y --no-install-recommends chromium >&2 ||
  die "apt-get install chromium failed"
path=$(find_it) || die "chromium was installed but is not on PATH"
log "installed: $("$path" --version 2>/dev/null | head -n 1)"
echo "$path"
