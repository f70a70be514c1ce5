#!/usr/bin/env python3
"""Vectorised NumPy implementation of the paper-2023 model (literal reading), timed on one core.

The comparison point of issue 2 ("Speed"): a straight vectorised NumPy port of Eqs. 1-15
with plain Gauss-Legendre quadrature, NODES nodes per sigma region (default 32), evaluated
over a large batch of points. It reports

* evaluations per second on one core (BLAS/OpenMP thread pools pinned to 1 thread; NumPy
  ufuncs are single-threaded anyway), best of REPEATS runs over a batch of BATCH points
  evaluated in chunks of CHUNK;
* the worst-case relative error of F_n, F_tx and p against a converged reference (the same
  code with REF_NODES nodes after the t^3 endpoint substitution grouser uses), over the
  quadrature test's points and POINTS points spread over studies/reference.toml's ranges;
* F_n, F_tx, F_g, p at the paper's reference point, to compare with grouser's (see
  docs/performance.md).

Literal reading (grouser's default `PaperOptions::literal()`): no projection, Eq. 11 as
printed (1 - s for s >= 0, 1/(1 + s) for s < 0), grouser cohesion term on, ceil in Eq. 15,
one wheel, unit weights, T = 1 s, beta_g = 0.

Usage: bench_numpy.py [--nodes 32] [--batch 400000] [--chunk 20000] [--repeats 5]
                      [--points 2000] [--ref-nodes 400]
Run with the venv from scripts/pyenv.sh:  PY=$(bash scripts/pyenv.sh | tail -n 1); $PY scripts/bench_numpy.py
Prints one "key: value" line per figure (machine-readable with grep).
"""
import argparse
import os

for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS"):
    os.environ[var] = "1"

import math  # noqa: E402
import platform  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

# Registry order (src/params/paper.rs) and the paper's reference point (Tables I-II).
KEYS = ["w_w", "h_g", "w_r", "n_g", "m", "theta_en", "k_x", "a1", "phi", "theta_ex", "s", "a2",
        "g", "q", "c", "rho", "K_p", "K_c", "beta", "k_y", "n0", "n1"]
I = {k: i for i, k in enumerate(KEYS)}
REFERENCE = np.array([0.00762, 0.015, 0.1, 24.0, 2.28, 0.0873, 0.029, 0.33, 0.5236, -0.0349, 0.1,
                      0.11, 9.81, 0.0, 0.2, 1650.0, 212.2, 677.5, 0.0175, 0.029, 1.4, 0.32])


def plain_rule(n):
    """Gauss-Legendre on [0, 1]: (u, w)."""
    t, w = np.polynomial.legendre.leggauss(n)
    return 0.5 * (t + 1.0), 0.5 * w


def cubic_rule(n):
    """Gauss-Legendre after u = t^3 (grouser's CubicRule), for the converged reference."""
    t, w = plain_rule(n)
    return t ** 3, 3.0 * t * t * w


def model(X, rule):
    """Outputs (F_n, F_tx, F_ty, F_g, p) for points X (B x 22), literal reading.

    Region 1 is theta in [theta_max, theta_en], mapped as theta = theta_en - d1*u; region 2
    is [theta_ex, theta_max] as theta = theta_ex + d2*u, so both rules integrate from the
    endpoint where sigma vanishes (u = 0).
    """
    u, w = rule
    col = lambda k: X[:, I[k]][:, None]  # noqa: E731
    w_w, h_g, w_r, n_g, m = col("w_w"), col("h_g"), col("w_r"), col("n_g"), col("m")
    t_en, k_x, a1, phi, t_ex = col("theta_en"), col("k_x"), col("a1"), col("phi"), col("theta_ex")
    s, a2, g, q, c, rho = col("s"), col("a2"), col("g"), col("q"), col("c"), col("rho")
    K_p, K_c, beta, k_y, n0, n1 = col("K_p"), col("K_c"), col("beta"), col("k_y"), col("n0"), col("n1")

    n = n0 + n1 * np.abs(s)  # Eq. 5
    t_max = (a1 + a2 * s) * t_en  # Eq. 7
    k = (c * K_c + rho * g * w_w * K_p) * (w_r / w_w) ** n  # Eq. 4 prefactor
    cos_en, sin_en = np.cos(t_en), np.sin(t_en)
    d1, d2 = t_en - t_max, t_max - t_ex
    th1 = t_en - d1 * u  # region 1 nodes (B x N)
    th2 = t_ex + d2 * u  # region 2 nodes
    # Eq. 4: region 2 maps linearly onto region 1, so sigma(th2_k) = sigma(th1_k).
    sigma = k * np.maximum(np.cos(th1) - cos_en, 0.0) ** n
    tau_max = c + sigma * np.tan(phi)  # Eq. 10
    f = np.where(s >= 0.0, 1.0 - s, 1.0 / (1.0 + s))  # Eq. 11 as printed
    j1 = w_r * (t_en - th1 - f * (sin_en - np.sin(th1)))
    j2 = w_r * (t_en - th2 - f * (sin_en - np.sin(th2)))
    tx1 = tau_max * (1.0 - np.exp(-j1 / k_x))  # Eq. 9
    tx2 = tau_max * (1.0 - np.exp(-j2 / k_x))
    fy = np.where(s >= 0.0, 1.0 - s, 1.0 / (1.0 + s))  # Eq. 12
    jy1 = w_r * fy * (t_en - th1) * np.tan(beta)
    jy2 = w_r * fy * (t_en - th2) * np.tan(beta)
    ty1 = tau_max * (1.0 - np.exp(-jy1 / k_y))
    ty2 = tau_max * (1.0 - np.exp(-jy2 / k_y))
    area = (w_w * w_r)[:, 0]
    F_n = area * (d1 + d2)[:, 0] * (sigma @ w)  # Eq. 3
    F_tx = area * (d1[:, 0] * (tx1 @ w) + d2[:, 0] * (tx2 @ w))  # Eq. 8
    F_ty = area * (d1[:, 0] * (ty1 @ w) + d2[:, 0] * (ty2 @ w))
    # Eqs. 13-15 (h_b = h_g, beta_g = 0, cohesion term on, ceil)
    kp = np.tan(phi * 0.5 + math.pi / 4.0)[:, 0]
    hg, cc = h_g[:, 0], c[:, 0]
    per = rho[:, 0] * g[:, 0] * hg * hg * kp * kp * 0.5 + q[:, 0] * hg * kp * kp + 2.0 * cc * hg * kp
    chi = np.ceil((np.abs(t_en) + np.abs(t_ex))[:, 0] * n_g[:, 0] / (2.0 * math.pi))
    F_g = w_w[:, 0] * per * chi
    F_x = F_n - F_tx + F_g  # literal: no projection, unit weights, one wheel
    p = F_x * 0.5 / m[:, 0]  # Eq. 1 from rest, T = 1 s
    return F_n, F_tx, F_ty, F_g, p


def spread_points(count):
    """The quadrature test's points, then `count` points over studies/reference.toml's ranges
    (additive low-discrepancy sequences, as in benches/model.rs)."""
    pts = [REFERENCE.copy()]
    for key, v in [("theta_en", 0.5), ("n0", 0.5), ("n0", 2.5), ("s", 0.8), ("s", -0.6),
                   ("a1", 0.05), ("theta_ex", -0.08), ("k_x", 0.005), ("beta", 0.3)]:
        x = REFERENCE.copy()
        x[I[key]] = v
        pts.append(x)
    g = [0.7548776662466927, 0.5698402909980533, 0.4385796172614734, 0.3373045692803561,
         0.2594375065499466, 0.1997334788832855, 0.1537390625674708, 0.1183421080252825,
         0.0910912795416362, 0.0701180126282793]
    r = REFERENCE
    for i in range(1, count + 1):
        uu = [(i * gj) % 1.0 for gj in g]
        x = REFERENCE.copy()
        x[I["w_w"]] = 0.006 + 0.003 * uu[0]
        x[I["h_g"]] = 0.010 + 0.010 * uu[1]
        x[I["w_r"]] = r[I["w_r"]] * (0.9 + 0.2 * uu[2])
        x[I["phi"]] = 0.35 + 0.35 * uu[3]
        x[I["k_x"]] = r[I["k_x"]] * (0.8 + 0.4 * uu[4])
        x[I["rho"]] = 1450.0 + 400.0 * uu[5]
        x[I["K_p"]] = r[I["K_p"]] * (0.8 + 0.4 * uu[6])
        x[I["n0"]] = 1.2 + 0.4 * uu[7]
        x[I["s"]] = 0.05 + 0.25 * uu[8]
        x[I["theta_en"]] = 0.07 + 0.04 * uu[9]
        pts.append(x)
    return np.array(pts)


def batch_points(count):
    """The timing batch: the reference point with s and theta_en varied (as benches/model.rs)."""
    i = np.arange(count, dtype=np.float64)
    X = np.tile(REFERENCE, (count, 1))
    X[:, I["s"]] = 0.05 + 0.25 * np.mod(i * 0.6180339887498949, 1.0)
    X[:, I["theta_en"]] = 0.07 + 0.04 * np.mod(i * 0.4142135623730951, 1.0)
    return X


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--nodes", type=int, default=32)
    ap.add_argument("--batch", type=int, default=400_000)
    ap.add_argument("--chunk", type=int, default=20_000)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--points", type=int, default=2000)
    ap.add_argument("--ref-nodes", type=int, default=400)
    a = ap.parse_args()

    print(f"python: {platform.python_version()} numpy: {np.__version__} cpus: {os.cpu_count()} "
          f"load: {' '.join(f'{v:.2f}' for v in os.getloadavg())}")
    rule = plain_rule(a.nodes)

    # Accuracy against a converged reference.
    P = spread_points(a.points)
    got = model(P, rule)
    ref = model(P, cubic_rule(a.ref_nodes))
    # The first 10 points are the quadrature test's (harder: n0 = 0.5 and 2.5, s = -0.6, ...),
    # the rest the study spread.
    worst_all = worst_spread = 0.0
    for name, gi, ri in zip(["F_n", "F_tx", "p"], [got[0], got[1], got[4]], [ref[0], ref[1], ref[4]]):
        rel = np.abs((gi - ri) / ri)
        worst_all, worst_spread = max(worst_all, rel.max()), max(worst_spread, rel[10:].max())
        print(f"worst_rel_err_{name}: {rel.max():.2e} (test points {rel[:10].max():.2e}, "
              f"study spread {rel[10:].max():.2e}, reference point {rel[0]:.2e})")
    print(f"worst_rel_err: {worst_all:.2e} all {len(P)} points, {worst_spread:.2e} study spread "
          f"({a.nodes} nodes per region vs {a.ref_nodes}-node t^3 reference)")

    # Values at the reference point (the converged reference).
    r0 = model(REFERENCE[None, :], cubic_rule(a.ref_nodes))
    print("reference_point: " + " ".join(f"{k}={float(v[0]):.12e}" for k, v in zip(["F_n", "F_tx", "F_ty", "F_g", "p"], r0)))

    # Throughput on one core.
    X = batch_points(a.batch)
    model(X[: a.chunk], rule)  # warm-up
    best = math.inf
    times = []
    for _ in range(a.repeats):
        t0 = time.perf_counter()
        acc = 0.0
        for lo in range(0, a.batch, a.chunk):
            acc += float(model(X[lo:lo + a.chunk], rule)[4].sum())
        dt = time.perf_counter() - t0
        times.append(dt)
        best = min(best, dt)
    rates = sorted(a.batch / t for t in times)
    print(f"evals_per_s: {a.batch / best:.0f}  (best of {a.repeats}; median {rates[len(rates) // 2]:.0f}; "
          f"batch {a.batch} in chunks of {a.chunk}, {a.nodes} nodes per region, 1 thread)")
    print(f"checksum_p: {acc:.6e}")


if __name__ == "__main__":
    main()
