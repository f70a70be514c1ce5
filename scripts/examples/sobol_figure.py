#!/usr/bin/env python3
"""sobol_figure.py [RUN_DIR] [OUT.png]: S1 and ST bars with their confidence intervals, one
panel per output, drawn with matplotlib from sobol.parquet.

    PY=$(bash scripts/pyenv.sh | tail -n 1)
    "$PY" scripts/examples/sobol_figure.py runs/reference sobol.png

`grouser report` draws the same figure natively (RUN_DIR/report.html); this is the
starting point for a figure of your own in a notebook.
"""

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # no display needed
import matplotlib.pyplot as plt
import numpy as np
import polars as pl

run = Path(sys.argv[1] if len(sys.argv) > 1 else "runs/reference")
out = Path(sys.argv[2] if len(sys.argv) > 2 else run / "sobol-matplotlib.png")

sobol = pl.read_parquet(run / "sobol.parquet").filter(pl.col("measure").is_in(["S1", "ST"]))
outputs = sobol["output"].unique(maintain_order=True).to_list()
fig, axes = plt.subplots(len(outputs), 1, figsize=(8, 3 * len(outputs)), squeeze=False)
for ax, output in zip(axes[:, 0], outputs):
    d = sobol.filter(pl.col("output") == output)
    st = d.filter(pl.col("measure") == "ST").sort("estimate", descending=True)
    params = st["parameter"].to_list()
    x = np.arange(len(params))
    for k, (measure, color) in enumerate((("S1", "#0072B2"), ("ST", "#D55E00"))):
        m = d.filter(pl.col("measure") == measure)
        m = dict(zip(m["parameter"], zip(m["estimate"], m["ci_low"], m["ci_high"])))
        est = np.array([m[p][0] for p in params])
        lo = np.array([m[p][1] for p in params], dtype=float)
        hi = np.array([m[p][2] for p in params], dtype=float)
        ax.bar(x + (k - 0.5) * 0.38, est, 0.36, color=color, label=measure,
               yerr=[est - lo, hi - est], capsize=3)
    ax.set_xticks(x, params)
    ax.set_ylabel(f"share of Var[{output}]")
    ax.set_title(f"Sobol' indices of {output} (95 % bootstrap intervals)")
    ax.axhline(0, color="black", linewidth=0.5)
    ax.legend()
fig.tight_layout()
fig.savefig(out, dpi=100)
print(f"wrote {out} ({len(outputs)} outputs)")
