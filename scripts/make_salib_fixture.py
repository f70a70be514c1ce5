"""Write the SALib fixture of tests/salib.rs (tests/data/salib/): designs made by SALib's own
Saltelli sampler, the Ishigami outputs on them, and SALib's indices, so that the plain
(offline) test suite checks `grouser analyze --design X.npy` on another tool's rows against
SALib without a Python venv.

Run once with the project's venv: `$(scripts/pyenv.sh | tail -n 1) scripts/make_salib_fixture.py`.
Two cases, each a ProblemSpec (problem.json), SALib's rows (X.npy), the outputs (Y.npy) and
SALib 1.6's `sobol.analyze` point estimates (indices.csv, 17 significant digits):
  plain:   3 inputs, N = 256 with second order (2048 rows): S1, ST, S2;
  grouped: groups = [a, b, a], N = 256 first order only (1024 rows): S1, ST of the groups.
"""
import csv
import json
import math
import pathlib

import numpy as np
from SALib.analyze import sobol as salib_sobol
from SALib.sample import sobol as salib_sobol_sample

OUT = pathlib.Path(__file__).resolve().parent.parent / "tests" / "data" / "salib"


def ishigami(x):
    return np.sin(x[:, 0]) + 7.0 * np.sin(x[:, 1]) ** 2 + 0.1 * x[:, 2] ** 4 * np.sin(x[:, 0])


for case, extra, second in (("plain", {}, True), ("grouped", {"groups": ["a", "b", "a"]}, False)):
    d = OUT / case
    d.mkdir(parents=True, exist_ok=True)
    prob = {"num_vars": 3, "names": ["x1", "x2", "x3"], "bounds": [[-math.pi, math.pi]] * 3,
            "outputs": ["y"], **extra}
    (d / "problem.json").write_text(json.dumps(prob, indent=1) + "\n")
    X = salib_sobol_sample.sample(prob, 256, calc_second_order=second, seed=3)
    Y = ishigami(X)
    np.save(d / "X.npy", X)
    np.save(d / "Y.npy", Y)
    si = salib_sobol.analyze(prob, Y, calc_second_order=second, num_resamples=10, seed=1,
                             print_to_console=False)
    factors = list(dict.fromkeys(prob["groups"])) if "groups" in prob else prob["names"]
    with open(d / "indices.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["parameter", "measure", "estimate"])
        for i, p in enumerate(factors):
            w.writerow([p, "S1", repr(float(si["S1"][i]))])
            w.writerow([p, "ST", repr(float(si["ST"][i]))])
        if second:
            for i in range(3):
                for j in range(i + 1, 3):
                    w.writerow([f"x{i + 1}:x{j + 1}", "S2", repr(float(si["S2"][i][j]))])
    print(f"{d}: {len(X)} rows")
