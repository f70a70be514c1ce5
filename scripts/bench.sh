#!/usr/bin/env bash
# bench.sh: runner throughput against the bare model rate, and the paper's whole problem
# as one `grouser run` (issues 3 and 4, "Speed"). Results are printed as "key: value"
# lines; docs/performance.md records a run of this script.
#
# What it does (in a temporary directory, removed at the end unless BENCH_KEEP=1):
#  1. the bare model rate per thread: `cargo bench --bench model` (best of 15 x 200k
#     evaluations of paper-2023, literal preset, s and theta_en varied), one thread;
#  2. `grouser run` on a Monte Carlo study of BENCH_ROWS rows (default 2,000,000) of the
#     same model and the same varied inputs (s ~ U[0.05, 0.3], theta_en ~ U[0.07, 0.11],
#     the rest at the paper's reference point), with --threads 1 and --threads 2, best of
#     BENCH_REPEATS (default 3) runs each, throughput = rows / wall time of the whole
#     process (checkpoints and samples.parquet included);
#  3. the same with the 10 varied inputs and the derived mass of studies/reference.toml
#     (best-supported preset, 4 wheels), --threads 1 and 2;
#  4. the paper's own problem as one study: all 22 parameters varied (about +-10 %),
#     Saltelli design with N = 4096 and second order (188,416 runs) on Monte Carlo base
#     points, Sobol' indices of p with 100 bootstrap resamples, nothing else: wall time of the whole `grouser run`,
#     --threads 2 (the issue's target: under 0.5 s).
#
# Knobs (environment): BENCH_ROWS, BENCH_REPEATS, BENCH_KEEP, GROUSER (binary; default
# target/release/grouser, built with `cargo build --release` if missing), BENCH_SKIP_MODEL=1
# (skip step 1).
set -euo pipefail

ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
ROWS=${BENCH_ROWS:-2000000}
REPEATS=${BENCH_REPEATS:-3}
GROUSER=${GROUSER:-$ROOT/target/release/grouser}
TMP=$(mktemp -d "${TMPDIR:-/tmp}/grouser-bench.XXXXXX")
cleanup() { [[ ${BENCH_KEEP:-0} == 1 ]] || rm -rf "$TMP"; }
trap cleanup EXIT

echo "host: $(uname -n) cpu: $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2- | sed 's/^ *//') nproc: $(nproc)"
echo "load_before: $(cut -d' ' -f1-3 /proc/loadavg)"

if [[ ! -x $GROUSER ]]; then
  (cd "$ROOT" && cargo build --release) >&2
fi

if [[ ${BENCH_SKIP_MODEL:-0} != 1 ]]; then
  # The best-of-N rates are printed before criterion starts; the filter keeps criterion short.
  (cd "$ROOT" && cargo bench --bench model -- --quick 'paper/eval/literal') 2>/dev/null |
    grep -E '^(paper/best_rate|accuracy)' | sed 's/^/model: /'
fi

SETS='["'$ROOT'/data/rovers/khm.toml", "'$ROOT'/data/soils/paper-table2.toml"]'

write_mc_small() { # $1 = file
  cat >"$1" <<EOF
[study]
name = "bench-mc-2"
seed = 1

[model]
name = "paper-2023"
preset = "literal"

[base]
sets = $SETS

[vary]
s = { dist = "uniform", low = 0.05, high = 0.3 }
theta_en = { dist = "uniform", low = 0.07, high = 0.11 }

[design]
kind = "monte-carlo"
n = $ROWS
EOF
}

write_mc_reference() { # $1 = file: studies/reference.toml's inputs, Monte Carlo, no analyses
  cat >"$1" <<EOF
[study]
name = "bench-mc-10"
seed = 2023

[model]
name = "paper-2023"
preset = "best-supported"
wheels = 4
time = 1.0

[base]
sets = $SETS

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

[derived]
m = "2.0 + 4 * 0.06925 * w_w / 0.00762"

[outputs]
keep = ["p", "v", "F_n", "F_tx", "F_g", "F_x"]

[design]
kind = "monte-carlo"
n = $ROWS
EOF
}

write_paper_problem() { # $1 = file: all 22 parameters, Saltelli N = 4096 with S2, Sobol' of p
  cat >"$1" <<EOF
[study]
name = "bench-paper-problem"
seed = 2023

[model]
name = "paper-2023"
preset = "literal"

[base]
sets = $SETS

[vary]
w_w = { dist = "relative", spread = 0.1 }
h_g = { dist = "relative", spread = 0.1 }
w_r = { dist = "relative", spread = 0.1 }
n_g = { dist = "discrete-uniform", low = 22, high = 26 }
m = { dist = "relative", spread = 0.1 }
theta_en = { dist = "relative", spread = 0.1 }
k_x = { dist = "relative", spread = 0.1 }
a1 = { dist = "relative", spread = 0.1 }
phi = { dist = "relative", spread = 0.1 }
theta_ex = { dist = "relative", spread = 0.1 }
s = { dist = "relative", spread = 0.1 }
a2 = { dist = "relative", spread = 0.1 }
g = { dist = "relative", spread = 0.1 }
q = { dist = "uniform", low = 0.0, high = 10.0 }
c = { dist = "relative", spread = 0.1 }
rho = { dist = "relative", spread = 0.1 }
K_p = { dist = "relative", spread = 0.1 }
K_c = { dist = "relative", spread = 0.1 }
beta = { dist = "relative", spread = 0.1 }
k_y = { dist = "relative", spread = 0.1 }
n0 = { dist = "relative", spread = 0.1 }
n1 = { dist = "relative", spread = 0.1 }

[outputs]
keep = ["p"]

[design]
kind = "saltelli"
n = 4096
second_order = true
base = "monte-carlo"   # 100 bootstrap resamples, like SALib's; the bootstrap needs independent rows

[analysis]
sobol = { bootstrap = 100, confidence = 0.95 }
EOF
}

wall_of() {
  sed -n 's/.*wall_s=\([0-9.]*\).*/\1/p' "$1/run.log" | tail -n 1
}

bench_study() { # $1 = label, $2 = study file, $3 = threads -> prints best rate
  # rows / wall time of the whole process: design, model, checkpoints, samples.parquet
  # (run.log's eval_rate_per_s covers the evaluation phase only, whose extent changed
  # when the assembly moved into it).
  local best=0 r i start end rows
  for ((i = 1; i <= REPEATS; i++)); do
    rm -rf "$TMP/out"
    start=$(date +%s.%N)
    "$GROUSER" run "$2" --out "$TMP/out" --threads "$3" >/dev/null 2>"$TMP/stderr" ||
      { cat "$TMP/stderr" >&2; exit 1; }
    end=$(date +%s.%N)
    rows=$(sed -n 's/.*evaluated=\([0-9]*\).*/\1/p' "$TMP/out/run.log" | tail -n 1)
    r=$(awk -v n="$rows" -v a="$start" -v b="$end" 'BEGIN { printf "%.0f", n / (b - a) }')
    best=$(awk -v a="$best" -v b="$r" 'BEGIN { print (b > a ? b : a) }')
  done
  echo "$best"
}

write_mc_small "$TMP/mc2.toml"
write_mc_reference "$TMP/mc10.toml"
write_paper_problem "$TMP/paper.toml"
"$GROUSER" validate "$TMP/mc2.toml" "$TMP/mc10.toml" "$TMP/paper.toml" >/dev/null

for spec in "mc2:2 varied inputs, literal" "mc10:reference.toml inputs, best-supported, 4 wheels"; do
  name=${spec%%:*}
  desc=${spec#*:}
  r1=$(bench_study "$name" "$TMP/$name.toml" 1)
  r2=$(bench_study "$name" "$TMP/$name.toml" 2)
  speedup=$(awk -v a="$r1" -v b="$r2" 'BEGIN { printf "%.2f", b / a }')
  echo "runner_$name: rows=$ROWS ($desc) threads1=${r1}/s threads2=${r2}/s speedup_2v1=$speedup (best of $REPEATS, whole process wall, Parquet included)"
done

best_wall=1e9
for ((i = 1; i <= REPEATS; i++)); do
  rm -rf "$TMP/out"
  start=$(date +%s.%N)
  "$GROUSER" run "$TMP/paper.toml" --out "$TMP/out" --threads 2 >/dev/null 2>"$TMP/stderr" ||
    { cat "$TMP/stderr" >&2; exit 1; }
  end=$(date +%s.%N)
  w=$(awk -v a="$start" -v b="$end" 'BEGIN { printf "%.3f", b - a }')
  best_wall=$(awk -v a="$best_wall" -v b="$w" 'BEGIN { print (b < a ? b : a) }')
  echo "paper_problem_run_$i: total_wall_s=$w run_log_wall_s=$(wall_of "$TMP/out") rows=$(sed -n 's/.*evaluated=\([0-9]*\).*/\1/p' "$TMP/out/run.log")"
done
echo "paper_problem: best total wall $best_wall s for grouser run (22 params, Saltelli N=4096 + S2 = 188416 runs, Sobol' of p with 100 resamples, 2 threads; target 0.5 s)"
ls "$TMP/out" | tr '\n' ' ' | sed 's/^/paper_problem_files: /'
echo
echo "load_after: $(cut -d' ' -f1-3 /proc/loadavg)"
