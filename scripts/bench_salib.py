#!/usr/bin/env python3
"""SALib 1.6 against grouser on the same Sobol' analyses (issue 4, "Speed and memory").

1. Ishigami (D = 3) on SALib's Saltelli/Sobol' design with second order, N = 2^16 and 2^18
   (524,288 and 2,097,152 rows): `SALib.analyze.sobol.analyze(calc_second_order=True,
   num_resamples=100)` timed (best of --repeats) in a fresh subprocess per N, with the
   subprocess's peak RSS (ru_maxrss) and the RSS growth during `analyze`. The same outputs
   are written to a file and analysed by grouser (`benches/sobol.rs` in its
   GROUSER_SOBOL_N mode, which calls `grouser::analysis::global::sobol::sobol` with 100
   resamples) under `/usr/bin/time -v`, with 1 and 2 rayon threads; the point estimates of
   S1, ST and S2 are compared (they must agree to 1e-10: same estimators, same rows).
2. The paper's own problem as a SALib + vectorised-NumPy pipeline: 22 parameters varied
   about +-10 % (q in [0, 10] Pa, n_g in [22, 26]; the same ranges as the study in
   scripts/bench.sh), Saltelli N = 4096 with second order (188,416 runs), the NumPy model of
   scripts/bench_numpy.py (literal reading, 32 Gauss-Legendre nodes per region) for p,
   then `sobol.analyze` with 100 resamples: wall time of each stage and in total.

Usage: bench_salib.py [--repeats 1] [--skip-2e18] [--grouser-bench PATH]
Run with the venv from scripts/pyenv.sh:  PY=$(bash scripts/pyenv.sh | tail -n 1); $PY scripts/bench_salib.py
The grouser bench binary is built with `cargo bench --bench sobol --no-run` if not given.
Prints one "key: value" line per figure.
"""
import argparse
import json
import os
import re
import resource
import subprocess
import sys
import tempfile
import time

for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS"):
    os.environ.setdefault(var, "1")

import numpy as np  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
ISHIGAMI = {"num_vars": 3, "names": ["x1", "x2", "x3"], "bounds": [[-np.pi, np.pi]] * 3}


def rss_mb():
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def salib_one(k, ypath, repeats):
    """Child process: SALib analyze on the outputs in ypath; prints one JSON line."""
    from SALib.analyze import sobol

    y = np.fromfile(ypath, dtype="<f8")
    before = rss_mb()
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        res = sobol.analyze(ISHIGAMI, y, calc_second_order=True, num_resamples=100,
                            conf_level=0.95, print_to_console=False, seed=1)
        best = min(best, time.perf_counter() - t0)
    s2 = [res["S2"][0, 1], res["S2"][0, 2], res["S2"][1, 2]]
    print(json.dumps({"seconds": best, "peak_rss_mb": rss_mb(), "rss_before_mb": before,
                      "S1": list(map(float, res["S1"])), "ST": list(map(float, res["ST"])),
                      "S2": list(map(float, s2))}))


def grouser_bench_binary():
    r = subprocess.run(["cargo", "bench", "--bench", "sobol", "--no-run"], cwd=ROOT,
                       capture_output=True, text=True)
    m = re.search(r"Executable .*\((.*sobol-[0-9a-f]+)\)", r.stderr + r.stdout)
    if r.returncode != 0 or not m:
        sys.exit(f"cannot build the sobol bench:\n{r.stderr}")
    return os.path.join(ROOT, m.group(1))


def grouser_one(binary, n, ypath, threads, repeats):
    env = dict(os.environ, GROUSER_SOBOL_N=str(n), GROUSER_SOBOL_Y=ypath,
               GROUSER_SOBOL_REPS=str(max(repeats, 3)), RAYON_NUM_THREADS=str(threads))
    with tempfile.NamedTemporaryFile("r", suffix=".time") as tf:
        r = subprocess.run(["/usr/bin/time", "-v", "-o", tf.name, binary, "--bench"], env=env,
                           capture_output=True, text=True)
        if r.returncode != 0:
            sys.exit(f"grouser sobol bench failed:\n{r.stderr}")
        tv = open(tf.name).read()
    rss = int(re.search(r"Maximum resident set size \(kbytes\): (\d+)", tv).group(1)) / 1024.0
    out = {"peak_rss_mb": rss}
    for line in r.stdout.splitlines():
        if line.startswith("grouser_sobol_seconds:"):
            out["seconds"] = float(line.split()[1])
        for key in ("S1", "ST", "S2"):
            if line.startswith(key + ":"):
                out[key] = [float(v) for v in line.split(":", 1)[1].split(",")]
    return out


def ishigami_part(args, binary):
    from SALib.sample import sobol as sobol_sample
    from SALib.test_functions import Ishigami

    ks = [16] if args.skip_2e18 else [16, 18]
    with tempfile.TemporaryDirectory() as tmp:
        for k in ks:
            n = 1 << k
            X = sobol_sample.sample(ISHIGAMI, n, calc_second_order=True, seed=1)
            y = Ishigami.evaluate(X)
            ypath = os.path.join(tmp, f"y{k}.f64")
            y.astype("<f8").tofile(ypath)
            del X
            r = subprocess.run([sys.executable, os.path.abspath(__file__), "--salib-one", str(k), ypath,
                                "--repeats", str(args.repeats)], capture_output=True, text=True)
            if r.returncode != 0:
                sys.exit(f"SALib child failed:\n{r.stderr}")
            s = json.loads(r.stdout.strip().splitlines()[-1])
            print(f"salib_2e{k}: {s['seconds']:.3f} s, peak RSS {s['peak_rss_mb']:.0f} MB "
                  f"(RSS before analyze {s['rss_before_mb']:.0f} MB), rows {len(y)}, 1 thread")
            for threads in (1, 2):
                g = grouser_one(binary, n, ypath, threads, args.repeats)
                diff = max(abs(a - b) for key in ("S1", "ST", "S2") for a, b in zip(g[key], s[key]))
                print(f"grouser_2e{k}_threads{threads}: {g['seconds']:.3f} s, peak RSS {g['peak_rss_mb']:.0f} MB "
                      f"(whole process incl. the {len(y) * 8 / 2**20:.0f} MB of outputs), "
                      f"speedup vs SALib {s['seconds'] / g['seconds']:.1f}x, "
                      f"max |point estimate difference| {diff:.1e}")


def paper_problem_part():
    sys.path.insert(0, os.path.join(ROOT, "scripts"))
    import bench_numpy as bn
    from SALib.analyze import sobol
    from SALib.sample import sobol as sobol_sample

    ref = bn.REFERENCE
    bounds = []
    for k, v in zip(bn.KEYS, ref):
        if k == "q":
            bounds.append([0.0, 10.0])
        elif k == "n_g":
            bounds.append([22.0, 26.0])
        else:
            lo, hi = sorted([0.9 * v, 1.1 * v])
            bounds.append([lo, hi])
    problem = {"num_vars": 22, "names": list(bn.KEYS), "bounds": bounds}
    t0 = time.perf_counter()
    X = sobol_sample.sample(problem, 4096, calc_second_order=True, seed=1)
    t1 = time.perf_counter()
    rule = bn.plain_rule(32)
    p = np.concatenate([bn.model(X[i:i + 20000], rule)[4] for i in range(0, len(X), 20000)])
    t2 = time.perf_counter()
    sobol.analyze(problem, p, calc_second_order=True, num_resamples=100, conf_level=0.95,
                  print_to_console=False, seed=1)
    t3 = time.perf_counter()
    print(f"salib_numpy_paper_problem: total {t3 - t0:.2f} s = sample {t1 - t0:.2f} s + NumPy model "
          f"{t2 - t1:.2f} s ({len(X)} runs, 32 nodes) + sobol.analyze {t3 - t2:.2f} s "
          f"(22 params, N=4096, second order, 100 resamples, 1 thread)")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument("--skip-2e18", action="store_true")
    ap.add_argument("--grouser-bench", default=None)
    ap.add_argument("--salib-one", nargs=2, metavar=("K", "YPATH"))
    args = ap.parse_args()
    if args.salib_one:
        salib_one(int(args.salib_one[0]), args.salib_one[1], args.repeats)
        return
    import importlib.metadata as md

    print(f"salib: {md.version('SALib')} numpy: {np.__version__} cpus: {os.cpu_count()} "
          f"load: {' '.join(f'{v:.2f}' for v in os.getloadavg())}")
    binary = args.grouser_bench or grouser_bench_binary()
    ishigami_part(args, binary)
    paper_problem_part()
    print(f"load_after: {' '.join(f'{v:.2f}' for v in os.getloadavg())}")


if __name__ == "__main__":
    main()
