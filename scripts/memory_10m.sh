#!/usr/bin/env bash
# memory_10m.sh: peak resident memory of a 10-million-evaluation study (issue 3: under
# 500 MB), measured with GNU time (`/usr/bin/time -v`, installed with apt if missing).
#
# The study: paper-2023 (literal preset) on a Monte Carlo design of MEM_ROWS rows (default
# 10,000,000), s ~ U[0.05, 0.3] and theta_en ~ U[0.07, 0.11], every output kept, written to
# a temporary directory (about 1 GB of Parquet; removed at the end unless MEM_KEEP=1).
# Prints "key: value" lines: peak RSS, wall time, throughput, the samples.parquet size.
#
# Knobs (environment): MEM_ROWS, MEM_THREADS (default: all cores), MEM_KEEP,
# GROUSER (binary; default target/release/grouser, built with `cargo build --release` if
# missing).
set -euo pipefail

ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
ROWS=${MEM_ROWS:-10000000}
GROUSER=${GROUSER:-$ROOT/target/release/grouser}
TMP=$(mktemp -d "${TMPDIR:-/tmp}/grouser-mem.XXXXXX")
cleanup() { [[ ${MEM_KEEP:-0} == 1 ]] || rm -rf "$TMP"; }
trap cleanup EXIT

if [[ ! -x /usr/bin/time ]]; then
  echo "installing GNU time (apt-get install -y time)" >&2
  if [[ $(id -u) == 0 ]]; then apt-get install -y time >&2; else sudo apt-get install -y time >&2; fi
fi
if [[ ! -x $GROUSER ]]; then
  (cd "$ROOT" && cargo build --release) >&2
fi

cat >"$TMP/mem.toml" <<EOF
[study]
name = "memory-10m"
seed = 10

[model]
name = "paper-2023"
preset = "literal"

[base]
sets = ["$ROOT/data/rovers/khm.toml", "$ROOT/data/soils/paper-table2.toml"]

[vary]
s = { dist = "uniform", low = 0.05, high = 0.3 }
theta_en = { dist = "uniform", low = 0.07, high = 0.11 }

[design]
kind = "monte-carlo"
n = $ROWS
EOF

threads=()
[[ -n ${MEM_THREADS:-} ]] && threads=(--threads "$MEM_THREADS")
echo "nproc: $(nproc) load_before: $(cut -d' ' -f1-3 /proc/loadavg) rows: $ROWS"
/usr/bin/time -v -o "$TMP/time.txt" "$GROUSER" run "$TMP/mem.toml" --out "$TMP/out" "${threads[@]}" \
  >"$TMP/stdout" 2>"$TMP/stderr" || { cat "$TMP/stderr" "$TMP/time.txt" >&2; exit 1; }
rss_kb=$(sed -n 's/.*Maximum resident set size (kbytes): *//p' "$TMP/time.txt")
wall=$(sed -n 's/.*Elapsed (wall clock) time (h:mm:ss or m:ss): *//p' "$TMP/time.txt")
echo "peak_rss_mb: $(awk -v k="$rss_kb" 'BEGIN { printf "%.1f", k / 1024 }') (target < 500)"
echo "wall: $wall"
echo "run_log: $(cat "$TMP/out/run.log")"
echo "samples_parquet_mb: $(du -m "$TMP/out/samples.parquet" | cut -f1)"
echo "load_after: $(cut -d' ' -f1-3 /proc/loadavg)"
