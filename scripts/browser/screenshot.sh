#!/usr/bin/env bash
# screenshot.sh HTML PNG [DOM]: open HTML in headless Chromium, save a screenshot of the
# first WIDTHxHEIGHT pixels (GROUSER_SHOT_SIZE, default 1100,2600) as PNG, and, with a
# third argument, the DOM after loading (--dump-dom) as DOM.
#
#     bash scripts/browser/screenshot.sh runs/reference/report.html docs/report-reference.png
#
# Installs Chromium first if needed (scripts/browser/chromium.sh). Every run uses a fresh
# profile directory (removed afterwards), no network services, no GPU, no sandbox (the
# sandbox needs user namespaces, which containers and CI machines often lack).
set -euo pipefail
[[ $# -ge 2 ]] || { echo "usage: screenshot.sh HTML PNG [DOM]" >&2; exit 2; }
HTML=$(realpath -- "$1")
PNG=$(realpath -m -- "$2")
DOM=${3:+$(realpath -m -- "$3")}
[[ -f $HTML ]] || { echo "screenshot.sh: $HTML does not exist" >&2; exit 2; }
HERE=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
CHROMIUM=$(bash "$HERE/chromium.sh" | tail -n 1)
PROFILE=$(mktemp -d "${TMPDIR:-/tmp}/grouser-chromium-XXXXXX")
trap 'rm -rf "$PROFILE"' EXIT
FLAGS=(--headless --no-sandbox --disable-gpu --disable-quic --no-first-run
  --disable-background-networking --disable-component-update --disable-sync
  --hide-scrollbars --user-data-dir="$PROFILE")
SIZE=${GROUSER_SHOT_SIZE:-1100,2600}
rm -f "$PNG"
timeout 120 "$CHROMIUM" "${FLAGS[@]}" --window-size="$SIZE" --screenshot="$PNG" "file://$HTML" \
  >"$PROFILE/shot.log" 2>&1 || { cat "$PROFILE/shot.log" >&2; echo "screenshot.sh: chromium failed" >&2; exit 1; }
[[ -s $PNG ]] || { cat "$PROFILE/shot.log" >&2; echo "screenshot.sh: no screenshot written" >&2; exit 1; }
if [[ -n $DOM ]]; then
  timeout 120 "$CHROMIUM" "${FLAGS[@]}" --dump-dom "file://$HTML" >"$DOM" 2>"$PROFILE/dom.log" ||
    { cat "$PROFILE/dom.log" >&2; echo "screenshot.sh: chromium --dump-dom failed" >&2; exit 1; }
fi
echo "$PNG"
