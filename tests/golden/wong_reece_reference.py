#!/usr/bin/env python3
"""Independent reference implementation of grouser's `wong-reece` wheel model.

Written separately from src/model/wong_reece.rs (same equations, docs/wong-reece.md;
different numerics): adaptive quadrature (scipy.integrate.quad, splitting at θ_max) instead
of Gauss–Legendre with the t³ substitution, and scipy's brentq for the sinkage solve instead
of the Rust bracketed solver. It produces tests/golden/ishigami-regolith.csv, which
tests/wong_reece.rs compares against the Rust model.

    python3 tests/golden/wong_reece_reference.py > tests/golden/ishigami-regolith.csv

Needs numpy and scipy (pip install numpy scipy); the Rust tests do not run this script.
"""
import math
import sys

from scipy.integrate import quad
from scipy.optimize import brentq


def sgn_janosi(j, k):
    """τ/τ_max for shear displacement j (odd in j)."""
    if math.isinf(j):
        return math.copysign(1.0, j)
    return math.copysign(1.0 - math.exp(-abs(j) / k), j) if j != 0.0 else 0.0


def forces(p, theta_en):
    r, b, hg, lam = p["w_r"], p["w_w"], p["h_g"], p["lambda_s"]
    s, beta = p["s"], p["beta"]
    rs = r + lam * hg
    n = p["n0"] + p["n1"] * abs(s)
    if s >= 0:
        vr = 1.0 - s
    elif s > -1:
        vr = 1.0 / (1.0 + s)
    else:
        vr = math.inf
    kap = p["kappa_ex"]
    theta_ex = -math.acos(1.0 - kap * (1.0 - math.cos(theta_en))) if kap > 0 else 0.0
    theta_m = (p["a1"] + p["a2"] * s) * theta_en
    c, phi, rho, g = p["c"], p["phi"], p["rho"], p["g"]
    form = p["form"]
    if form == "bekker":
        pre = (p["k_c"] / b + p["k_phi"]) * r**n
    elif form == "reece":
        pre = (c * p["K_c"] + rho * g * b * p["K_phi"]) * (r / b) ** n
    else:
        pre = (p["k1"] + p["k2"] * b) * (r / b) ** n
    ce = math.cos(theta_en)
    se = math.sin(theta_en)
    tphi = math.tan(phi)

    def sigma(th):
        if th >= theta_m:
            a = th
        else:
            a = theta_en - (th - theta_ex) / (theta_m - theta_ex) * (theta_en - theta_m)
        base = math.cos(a) - ce
        return pre * base**n if base > 0 else 0.0

    def tau_x(th):
        tmax = c + sigma(th) * tphi
        if math.isinf(vr):
            return -tmax if th < theta_en else 0.0
        j = rs * ((theta_en - th) - vr * (se - math.sin(th)))
        return tmax * sgn_janosi(j, p["k_x"])

    def tau_y(th):
        if beta == 0.0:
            return 0.0
        tmax = c + sigma(th) * tphi
        if math.isinf(vr):
            return tmax * math.copysign(1.0, beta) if th < theta_en else 0.0
        j = rs * vr * (theta_en - th) * math.tan(beta)
        return tmax * sgn_janosi(j, p["k_y"])

    xc = math.pi / 4 - phi / 2
    d1 = 1 / math.tan(xc) + math.tan(xc + phi)
    d2 = 1 / math.tan(xc) + (1 / math.tan(xc)) ** 2 / (1 / math.tan(phi))

    def side(th):
        h = r * (math.cos(th) - ce)
        rb = d1 * (c * h + d2 * rho * g * h * h / 2)
        return rb * (r - h * math.cos(th))

    def integ(f):
        kw = dict(epsabs=0.0, epsrel=1e-12, limit=400)
        return quad(f, theta_ex, theta_m, **kw)[0] + quad(f, theta_m, theta_en, **kw)[0]

    s_cos = integ(lambda t: sigma(t) * math.cos(t))
    s_sin = integ(lambda t: sigma(t) * math.sin(t))
    t_cos = integ(lambda t: tau_x(t) * math.cos(t))
    t_sin = integ(lambda t: tau_x(t) * math.sin(t))
    t_one = integ(tau_x)
    ty = integ(tau_y)
    sw = integ(side) * math.sin(beta) if beta != 0.0 else 0.0
    W = b * (r * s_cos + rs * t_sin)
    DP = b * (rs * t_cos - r * s_sin)
    T = b * rs * rs * t_one
    Fy = b * rs * ty + sw
    z = r * (1 - ce)
    return dict(W=W, DP=DP, T=T, z=z, F_y=Fy, theta_en=theta_en, theta_ex=theta_ex)


def solve(p, load, hi=math.pi / 2):
    f = lambda t: forces(p, t)["W"] - load
    t = brentq(f, 1e-9, hi, xtol=1e-15, rtol=8.9e-16, maxiter=200)
    return forces(p, t)


# Ishigami et al. (2007) lunar regolith simulant and wheel, soils.md / data/soils/ishigami-2007-regolith.toml.
ISHIGAMI = dict(
    form="bekker", w_r=0.09, w_w=0.11, h_g=0.0, lambda_s=0.0, n0=1.0, n1=0.0,
    k_c=1.37e3, k_phi=8.14e5, c=800.0, phi=math.radians(37.2), rho=1600.0, g=9.81,
    k_x=0.036, k_y=0.013, a1=0.40, a2=0.15, kappa_ex=0.9, beta=0.0,
)

if __name__ == "__main__":
    load = 64.68
    out = sys.stdout
    out.write("# Ishigami 2007 regolith simulant wheel (r 0.09 m, b 0.11 m, load 64.68 N), beta = 0\n")
    out.write("# computed by tests/golden/wong_reece_reference.py (scipy quad + brentq), see docs/wong-reece.md\n")
    out.write("s,theta_en_rad,z_m,W_N,DP_N,T_Nm\n")
    for i in range(10):
        s = round(0.1 * i, 10)
        p = dict(ISHIGAMI, s=s)
        o = solve(p, load)
        out.write(f"{s:.1f},{o['theta_en']:.15e},{o['z']:.15e},{o['W']:.15e},{o['DP']:.15e},{o['T']:.15e}\n")
