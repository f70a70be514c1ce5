#!/usr/bin/env python3
"""Compare grouser's Sobol' indices with SALib's on the same design and outputs.

Bring-your-own-model path, end to end: `grouser sample` writes a Saltelli design for the
Ishigami function, this script evaluates the function in NumPy (the "external model"),
`grouser analyze` computes the indices, and SALib 1.6 `sobol.analyze` computes them from
the same rows. The point estimates of S1 (Saltelli 2010), ST (Jansen) and S2 (Saltelli
2002) must agree to 1e-10 (grouser's intervals come from the design's 8 independent
scramblings, SALib's from a bootstrap: they differ by construction). Then the other way round: a SALib ProblemSpec is imported (`grouser salib
import`), SALib's own sampler (`SALib.sample.sobol.sample`) writes the design as X.npy, and
`grouser analyze --design X.npy --outputs Y.npy` must give SALib's indices on those rows,
ungrouped (S1, ST, S2) and with `groups` (S1, ST of the groups). Last, Morris mu, mu* and
sigma on grouser's Morris design equal SALib's `morris.analyze`, plain and `scaled=True`.

Usage: salib_compare.py [GROUSER_BIN]   (default: target/release/grouser)
Run with the venv from scripts/pyenv.sh. Exits non-zero on any disagreement.
"""
import json
import math
import os
import subprocess
import sys
import tempfile

import numpy as np
import pandas as pd
from SALib.analyze import morris as salib_morris
from SALib.analyze import sobol as salib_sobol
from SALib.sample import sobol as salib_sobol_sample

TOL = 1e-10
root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
grouser = sys.argv[1] if len(sys.argv) > 1 else os.path.join(root, "target", "release", "grouser")

STUDY = """
[study]
name = "salib-compare"
seed = 7

[model]
name = "ishigami"

[base]
values = { x1 = 0.0, x2 = 0.0, x3 = 0.0 }

[vary]
x1 = { dist = "uniform", low = -3.141592653589793, high = 3.141592653589793 }
x2 = { dist = "uniform", low = -3.141592653589793, high = 3.141592653589793 }
x3 = { dist = "uniform", low = -3.141592653589793, high = 3.141592653589793 }

[design]
kind = "saltelli"
n = 1024
second_order = true

[analysis]
sobol = true
"""


MORRIS = """
[study]
name = "salib-compare-morris"
seed = 11

[model]
name = "ishigami"

[base]
values = {{ x1 = 0.0, x2 = 0.0, x3 = 0.0 }}

[vary]
x1 = {{ dist = "uniform", low = -3.141592653589793, high = 3.141592653589793 }}
x2 = {{ dist = "uniform", low = -3.141592653589793, high = 3.141592653589793 }}
x3 = {{ dist = "uniform", low = -3.141592653589793, high = 3.141592653589793 }}

[design]
kind = "morris"
trajectories = 50
levels = 4

[analysis]
morris = {morris}
"""


def ishigami(x):
    return np.sin(x[:, 0]) + 7.0 * np.sin(x[:, 1]) ** 2 + 0.1 * x[:, 2] ** 4 * np.sin(x[:, 0])


def run(*args):
    r = subprocess.run([grouser, *args], capture_output=True, text=True)
    if r.returncode != 0:
        sys.exit(f"grouser {' '.join(args)} failed ({r.returncode}):\n{r.stderr}")
    return r


def main():
    with tempfile.TemporaryDirectory() as tmp:
        study = os.path.join(tmp, "study.toml")
        with open(study, "w") as f:
            f.write(STUDY)
        design_file = os.path.join(tmp, "design.parquet")
        run("sample", study, "--out", design_file)
        design = pd.read_parquet(design_file)
        x = design[["x1", "x2", "x3"]].to_numpy()
        y = ishigami(x)
        outputs = pd.DataFrame({"sample": design["sample"].to_numpy(), "y": y})
        # shuffle the rows: grouser must order them by `sample`, not by position
        outputs = outputs.sample(frac=1.0, random_state=1)
        out_file = os.path.join(tmp, "outputs.parquet")
        outputs.to_parquet(out_file, index=False)
        out_dir = os.path.join(tmp, "out")
        run("analyze", study, "--outputs", out_file, "--design", design_file, "--out", out_dir)
        g = pd.read_parquet(os.path.join(out_dir, "sobol.parquet"))

        problem = {"num_vars": 3, "names": ["x1", "x2", "x3"], "bounds": [[-math.pi, math.pi]] * 3}
        si = salib_sobol.analyze(problem, y, calc_second_order=True, num_resamples=10, seed=1,
                                 print_to_console=False)
        worst = 0.0
        failures = []

        def check(label, ours, theirs):
            nonlocal worst
            err = abs(ours - theirs)
            worst = max(worst, err)
            if not err <= TOL:
                failures.append(f"{label}: grouser {ours!r} vs SALib {theirs!r} (|diff| {err:.3e})")

        for i, p in enumerate(problem["names"]):
            s1 = g.query("parameter == @p and measure == 'S1' and method == 'saltelli-2010'")["estimate"].item()
            st = g.query("parameter == @p and measure == 'ST' and method == 'jansen-1999'")["estimate"].item()
            check(f"S1[{p}]", s1, si["S1"][i])
            check(f"ST[{p}]", st, si["ST"][i])
        for i in range(3):
            for j in range(i + 1, 3):
                pair = f"x{i + 1}:x{j + 1}"
                s2 = g.query("parameter == @pair and measure == 'S2'")["estimate"].item()
                check(f"S2[{pair}]", s2, si["S2"][i][j])
        # SALib's own Saltelli design, read by `grouser analyze --design X.npy` for a study
        # imported from the SALib ProblemSpec: ungrouped with S2, then grouped.
        for label, extra, second in (("SALib design", {}, True),
                                     ("SALib grouped design", {"groups": ["a", "b", "a"]}, False)):
            sub = os.path.join(tmp, label.replace(" ", "-"))
            os.makedirs(sub)
            prob = {"num_vars": 3, "names": ["x1", "x2", "x3"], "bounds": [[-math.pi, math.pi]] * 3,
                    "outputs": ["y"], **extra}
            pfile = os.path.join(sub, "problem.json")
            with open(pfile, "w") as f:
                json.dump(prob, f)
            sfile = os.path.join(sub, "study.toml")
            args = ["salib", "import", pfile, "--out", sfile, "--n", "256"]
            if not second:
                args.append("--first-order-only")
            run(*args)
            X = salib_sobol_sample.sample(prob, 256, calc_second_order=second, seed=3)
            Y = ishigami(X)
            np.save(os.path.join(sub, "X.npy"), X)
            np.save(os.path.join(sub, "Y.npy"), Y)
            out = os.path.join(sub, "out")
            run("analyze", sfile, "--design", os.path.join(sub, "X.npy"),
                "--outputs", os.path.join(sub, "Y.npy"), "--out", out)
            gs = pd.read_parquet(os.path.join(out, "sobol.parquet"))
            ref = salib_sobol.analyze(prob, Y, calc_second_order=second, num_resamples=10, seed=1,
                                      print_to_console=False)
            factors = list(dict.fromkeys(prob["groups"])) if "groups" in prob else prob["names"]
            for i, p in enumerate(factors):
                s1 = gs.query("parameter == @p and measure == 'S1' and method == 'saltelli-2010'")["estimate"].item()
                st = gs.query("parameter == @p and measure == 'ST' and method == 'jansen-1999'")["estimate"].item()
                check(f"{label}: S1[{p}]", s1, ref["S1"][i])
                check(f"{label}: ST[{p}]", st, ref["ST"][i])
            if second:
                for i in range(3):
                    for j in range(i + 1, 3):
                        pair = f"x{i + 1}:x{j + 1}"
                        s2 = gs.query("parameter == @pair and measure == 'S2'")["estimate"].item()
                        check(f"{label}: S2[{pair}]", s2, ref["S2"][i][j])
        # Morris on grouser's design, plain and scaled (SALib's scaled=True): mu, mu*, sigma.
        for scaled in (False, True):
            sub = os.path.join(tmp, f"morris-{scaled}")
            os.makedirs(sub)
            mstudy = os.path.join(sub, "study.toml")
            with open(mstudy, "w") as f:
                f.write(MORRIS.format(morris="{ scaled = true }" if scaled else "true"))
            dfile = os.path.join(sub, "design.parquet")
            run("sample", mstudy, "--out", dfile)
            d = pd.read_parquet(dfile)
            X = d[["x1", "x2", "x3"]].to_numpy()
            Y = ishigami(X)
            ofile = os.path.join(sub, "outputs.parquet")
            pd.DataFrame({"sample": d["sample"].to_numpy(), "y": Y}).to_parquet(ofile, index=False)
            out = os.path.join(sub, "out")
            run("analyze", mstudy, "--outputs", ofile, "--design", dfile, "--out", out)
            gm = pd.read_parquet(os.path.join(out, "morris.parquet"))
            ref = salib_morris.analyze(problem, X, Y, num_levels=4, scaled=scaled,
                                       num_resamples=10, seed=1)
            for i, p in enumerate(problem["names"]):
                for m in ("mu", "mu_star", "sigma"):
                    ours = gm.query("parameter == @p and measure == @m")["estimate"].item()
                    check(f"Morris{' scaled' if scaled else ''}: {m}[{p}]", ours, ref[m][i])
        if failures:
            print("grouser and SALib disagree:\n  " + "\n  ".join(failures))
            sys.exit(1)
        print(f"grouser and SALib agree on S1, ST and S2 of Ishigami (N = 1024, 8192 rows; and on "
              f"SALib's own Saltelli design, N = 256, ungrouped and grouped), and on Morris mu, mu*, "
              f"sigma, plain and scaled (50 trajectories): "
              f"largest |difference| {worst:.2e} <= {TOL:g}")


if __name__ == "__main__":
    main()
