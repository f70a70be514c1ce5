#!/usr/bin/env python3
"""Reference values of grouser's SALib agreement tests, recomputed with SALib 1.6.

- `agrees_with_salib_without_bootstrap` (src/analysis/global/sobol.rs): a Weyl-sequence
  Saltelli design (n = 64 base rows, d = 3, second order) of the Ishigami function on
  [-pi, pi]^3, analysed by `SALib.analyze.sobol.analyze(calc_second_order=True)`.
- `agrees_with_salib` (src/analysis/global/morris.rs): a deterministic Morris design
  (10 trajectories, 4 levels) of the same function, analysed by
  `SALib.analyze.morris.analyze(num_levels=4)`.

Both designs are built here exactly as the Rust tests build them, so the printed values
are the constants those tests compare with (to 1e-10). Run with the venv of
scripts/pyenv.sh:  $(scripts/pyenv.sh | tail -n 1) scripts/salib_reference.py
"""
import math

import numpy as np
from SALib.analyze import morris as salib_morris
from SALib.analyze import sobol as salib_sobol

PRIMES = [2.0, 3.0, 5.0, 7.0, 11.0, 13.0, 17.0, 19.0, 23.0, 29.0, 31.0, 37.0]


def ishigami(x):
    return np.sin(x[:, 0]) + 7.0 * np.sin(x[:, 1]) ** 2 + 0.1 * x[:, 2] ** 4 * np.sin(x[:, 0])


def weyl_ab(n, d):
    """`weyl_ab` of sobol.rs: A and B from a Weyl sequence, mapped to [-pi, pi]."""
    unit = lambda j, c: ((j + 1) * (math.sqrt(PRIMES[c]) % 1.0)) % 1.0
    a = np.array([[-math.pi + 2 * math.pi * unit(j, c) for c in range(d)] for j in range(n)])
    b = np.array([[-math.pi + 2 * math.pi * unit(j, d + c) for c in range(d)] for j in range(n)])
    return a, b


def saltelli_rows(a, b):
    """SALib's saltelli.sample layout: A, AB_0..AB_{d-1}, BA_0..BA_{d-1}, B per base row."""
    n, d = a.shape
    rows = []
    for j in range(n):
        rows.append(a[j])
        for i in range(d):
            r = a[j].copy()
            r[i] = b[j, i]
            rows.append(r)
        for i in range(d):
            r = b[j].copy()
            r[i] = a[j, i]
            rows.append(r)
        rows.append(b[j])
    return np.array(rows)


def morris_design(r=10, d=3):
    """The trajectories of `agrees_with_salib` in morris.rs, on the unit grid {0, 1/3, 2/3, 1}."""
    x = []
    for t in range(r):
        k = [(t * 7 + c * 3) % 4 for c in range(d)]
        x.append([l / 3.0 for l in k])
        for s in range(d):
            i = (s + t) % d
            k[i] += 2 if k[i] + 2 <= 3 else -2
            x.append([l / 3.0 for l in k])
    return np.array(x)


def main():
    a, b = weyl_ab(64, 3)
    y = ishigami(saltelli_rows(a, b))
    problem = {"num_vars": 3, "names": ["x1", "x2", "x3"], "bounds": [[-math.pi, math.pi]] * 3}
    si = salib_sobol.analyze(problem, y, calc_second_order=True, num_resamples=10, seed=1,
                             print_to_console=False)
    print("sobol S1", [float(v) for v in si["S1"]])
    print("sobol ST", [float(v) for v in si["ST"]])
    print("sobol S2", [float(si["S2"][i][j]) for i, j in ((0, 1), (0, 2), (1, 2))])

    x = morris_design()
    ym = ishigami(-math.pi + 2 * math.pi * x)
    unit = {"num_vars": 3, "names": ["x1", "x2", "x3"], "bounds": [[0.0, 1.0]] * 3}
    mi = salib_morris.analyze(unit, x, ym, num_levels=4, num_resamples=10, seed=1,
                              print_to_console=False)
    print("morris mu", [float(v) for v in mi["mu"]])
    print("morris mu_star", [float(v) for v in mi["mu_star"]])
    print("morris sigma", [float(v) for v in mi["sigma"]])


if __name__ == "__main__":
    main()
