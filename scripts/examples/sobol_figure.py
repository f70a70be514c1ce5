#!/usr/bin/env python3
"""sobol_figure.py [RUN_DIR] [OUT.png]: S1 and ST bars with their confidence intervals, one
panel per output, drawn with matplotlib from sobol.parquet.

    PY=$(bash scripts/pyenv.sh | tail -n 1)
    "$PY" scripts/examples/sobol_figure.py runs/reference sobol.png

`grouser report` draws the same figure natively (RUN_DIR/report.html); this is the
starting point for a figure of your own in a notebook.
"""

import sys
import tomllib
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # no display needed
import matplotlib.pyplot as plt
import numpy as np
import polars as pl

run = Path(sys.argv[1] if len(sys.argv) > 1 else "runs/reference")
out = Path(sys.argv[2] if len(sys.argv) > 2 else run / "sobol-matplotlib.png")


def confidence(run, meta):
    """The study's [analysis] sobol confidence (grouser's default 0.95 when unset), from the
    study text that samples.parquet carries: in RUN_DIR, or in its parent for the folder of
    a `grouser analyze` (the same study: the study hashes agree)."""
    for f in (run / "samples.parquet", run.parent / "samples.parquet"):
        if not f.exists():
            continue
        samples = pl.read_parquet_metadata(f)
        text = samples.get("grouser.study_text")
        if text and samples.get("grouser.study_hash") == meta.get("grouser.study_hash"):
            sobol = tomllib.loads(text).get("analysis", {}).get("sobol")
            return sobol.get("confidence", 0.95) if isinstance(sobol, dict) else 0.95
    return 0.95


def intervals(d, meta, level):
    """How the intervals of the rows d were made, from the data: the ci_method column
    (`rqmc-student-t(R)`, `bootstrap-percentile(B)`, `none`), else the table's
    grouser.sobol_intervals metadata; tables older than both had bootstrap intervals only."""
    method = ""
    if "ci_method" in d.columns:
        method = ", ".join(d["ci_method"].drop_nulls().unique(maintain_order=True).to_list())
    method = method or meta.get("grouser.sobol_intervals", "bootstrap")
    count = method.partition("(")[2].rstrip(")")
    if method.startswith("rqmc-student-t("):
        return f"{level} replicated-RQMC intervals, {count} scramblings"
    if method.startswith("bootstrap-percentile("):
        return f"{level} bootstrap intervals, {count} resamples"
    if method == "none":
        return "no confidence intervals"
    return f"{level} {method} intervals"


meta = pl.read_parquet_metadata(run / "sobol.parquet")
level = f"{100 * confidence(run, meta):g} %"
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
        has_ci = np.isfinite(lo).all() and np.isfinite(hi).all()
        ax.bar(x + (k - 0.5) * 0.38, est, 0.36, color=color, label=measure,
               yerr=[est - lo, hi - est] if has_ci else None, capsize=3)
    ax.set_xticks(x, params)
    ax.set_ylabel(f"share of Var[{output}]")
    ax.set_title(f"Sobol' indices of {output} ({intervals(d, meta, level)})")
    ax.axhline(0, color="black", linewidth=0.5)
    ax.legend()
fig.tight_layout()
fig.savefig(out, dpi=100)
print(f"wrote {out} ({len(outputs)} outputs)")
