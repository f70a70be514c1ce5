#!/usr/bin/env python3
"""Drive an external model end to end: grouser writes the design, Python evaluates it,
grouser analyses the outputs.

The "external model" is a Bekker-Wong rigid wheel written in NumPy below (Bekker sinkage,
compaction resistance, Janosi-Hanamoto thrust): the kind of model a researcher has in a
notebook or a solver of their own. The study `studies/external-wheel.toml` names its
inputs with SI units and domains (`[inputs]`), gives distributions in published units
(mm, kPa, kN/m^(n+1), deg: converted to SI once by grouser) and names its outputs.

Steps (each a plain command a user would type):

  1. grouser sample studies/external-wheel.toml --out DIR/design.csv
  2. evaluate every row in NumPy, write DIR/outputs.csv (sample + one column per output)
     and the same outputs as DIR/outputs.npy (one column per output, in sample order)
  3. grouser analyze studies/external-wheel.toml --outputs DIR/outputs.csv --design DIR/design.csv
     grouser analyze ... --outputs DIR/outputs.npy --design DIR/design.npy
  4. read the Sobol' indices with pandas: the CSV and .npy routes must agree exactly, the
     first-order indices must sum to at most 1 (within their intervals), and the
     metadata must name the outputs file and its SHA-256.

Usage: external_wheel.py [GROUSER_BIN] [WORK_DIR]   (defaults: target/release/grouser, a temp dir)
Run with the venv from scripts/pyenv.sh. Exits non-zero on any failure.
"""
import hashlib
import json
import os
import subprocess
import sys
import tempfile

import numpy as np
import pandas as pd
import pyarrow.parquet as pq

root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))
grouser = sys.argv[1] if len(sys.argv) > 1 else os.path.join(root, "target", "release", "grouser")
study = os.path.join(root, "studies", "external-wheel.toml")


def run(*args):
    print("$ grouser " + " ".join(args), flush=True)
    r = subprocess.run([grouser, *args], capture_output=True, text=True)
    sys.stderr.write(r.stderr)
    if r.returncode != 0:
        sys.exit(f"grouser {args[0]} failed with exit {r.returncode}")
    return r


def wheel(b, D, W, n, k_c, k_phi, c, phi, K, s):
    """Drawbar pull (N) and sinkage (m) of a rigid wheel, SI units in and out."""
    k = k_c / b + k_phi                                   # Bekker, N/m^(n+2)
    z = (3.0 * W / ((3.0 - n) * b * k * np.sqrt(D))) ** (2.0 / (2.0 * n + 1.0))
    L = np.sqrt(D * z)                                    # contact length, m
    R_c = b * k * z ** (n + 1.0) / (n + 1.0)              # compaction resistance, N
    j = s * L                                             # shear displacement at the rear
    H = (b * L * c + W * np.tan(phi)) * (1.0 - K / j * (1.0 - np.exp(-j / K)))
    return H - R_c, z


def main():
    work = sys.argv[2] if len(sys.argv) > 2 else tempfile.mkdtemp(prefix="grouser-external-")
    os.makedirs(work, exist_ok=True)
    design_csv = os.path.join(work, "design.csv")
    design_npy = os.path.join(work, "design.npy")
    run("sample", study, "--out", design_csv)
    run("sample", study, "--out", design_npy)

    design = pd.read_csv(design_csv)
    inputs = ["b", "D", "W", "n", "k_c", "k_phi", "c", "phi", "K", "s"]
    # Columns carry their SI units: b_m, k_c_N_m(n+1), phi_rad, ...
    cols = {k: next(c for c in design.columns if c == k or c.startswith(k + "_")) for k in inputs}
    x = {k: design[cols[k]].to_numpy() for k in inputs}
    assert 0.08 <= x["b"].min() and x["b"].max() <= 0.16, "b was converted from mm to m"
    assert np.allclose(np.load(design_npy)[:, 0], x["b"]), "design.npy holds the same rows"
    dp, z = wheel(**x)

    outputs_csv = os.path.join(work, "outputs.csv")
    pd.DataFrame({"sample": design["sample"], "drawbar_pull": dp, "sinkage_m": z}).to_csv(
        outputs_csv, index=False)
    outputs_npy = os.path.join(work, "outputs.npy")
    np.save(outputs_npy, np.column_stack([dp, z]))

    out_csv = os.path.join(work, "analysis-csv")
    out_npy = os.path.join(work, "analysis-npy")
    run("analyze", study, "--outputs", outputs_csv, "--design", design_csv, "--out", out_csv)
    run("analyze", study, "--outputs", outputs_npy, "--design", design_npy, "--out", out_npy)

    a = pd.read_parquet(os.path.join(out_csv, "sobol.parquet"))
    b = pd.read_parquet(os.path.join(out_npy, "sobol.parquet"))
    assert a["estimate"].tolist() == b["estimate"].tolist(), "CSV and .npy routes agree exactly"
    st = a[a["method"] == "jansen-1999"].pivot(index="parameter", columns="output", values="estimate")
    print("\nST (Jansen) of the external wheel model:\n" + st.round(3).to_string())
    s1 = a[a["method"] == "saltelli-2010"]
    for out, g in s1.groupby("output"):
        total = g["estimate"].sum()
        assert total <= 1.0 + 0.1, f"{out}: sum of S1 = {total}"
    # The most influential input of the drawbar pull is a soil parameter, not the width.
    top = st["drawbar_pull"].idxmax()
    assert top in ("phi", "k_phi", "k_c", "c"), top

    md = pq.read_metadata(os.path.join(out_csv, "sobol.parquet")).metadata
    md = {k.decode(): v.decode() for k, v in md.items()}
    sha = hashlib.sha256(open(outputs_csv, "rb").read()).hexdigest()
    assert md["grouser.analyzed_outputs_sha256"] == sha, "metadata records the outputs' hash"
    assert md["grouser.analyzed_outputs"].endswith("outputs.csv")
    doc = json.loads(md["grouser.json"])
    b = doc["parameters"]["b"]
    assert (b["column"], b["unit"]) == ("b_m", "m"), b
    assert b["given_unit"] == {"unit": "mm", "factor_to_si": 0.001}, b
    print(json.dumps({"work": work, "rows": len(design), "top_input_of_drawbar_pull": top}))
    print("external model example: ok")


if __name__ == "__main__":
    main()
