#!/usr/bin/env python3
"""polars_recipes.py [RUN_DIR]: the README's notebook recipes with polars, runnable.

    PY=$(bash scripts/pyenv.sh | tail -n 1)
    "$PY" scripts/examples/polars_recipes.py runs/reference

Reads a run directory (default runs/reference) written by `grouser run`, and prints: the
samples that failed and why, the S1 and ST tables (parameters x outputs), the rankings of
the first output, and the parameter -> column map from the JSON metadata.
"""

import json
import sys
from pathlib import Path

import polars as pl

run = Path(sys.argv[1] if len(sys.argv) > 1 else "runs/reference")

# The samples: one row per design row, parameters and outputs with units in the names.
s = pl.read_parquet(run / "samples.parquet")
print(f"{s.height} samples, {s.filter(pl.col('status') != 'ok').height} failed")
print(s.group_by("status").len().sort("status"))

# Which column holds a parameter, in which unit: the JSON metadata.
meta = json.loads(pl.read_parquet_metadata(run / "samples.parquet")["grouser.json"])
columns = {k: (p["column"], p["unit"]) for k, p in meta["parameters"].items()}
print("varied:", {k: columns[k] for k in meta["varied"]})

# Sobol' indices: one preferred estimate per (output, parameter, measure), so the pivot works.
sobol = pl.read_parquet(run / "sobol.parquet")
for measure in ("S1", "ST"):
    wide = sobol.filter(pl.col("measure") == measure).pivot(
        on="output", index="parameter", values="estimate"
    )
    assert wide.height == len(meta["varied"]), wide
    print(f"\n{measure}:")
    print(wide.sort(meta["kept_outputs"][0], descending=True))

# Intervals next to the estimates, for one output.
first = meta["kept_outputs"][0]
print(
    sobol.filter((pl.col("output") == first) & pl.col("measure").is_in(["S1", "ST"]))
    .select("parameter", "measure", "estimate", "ci_low", "ci_high")
    .sort("measure", "estimate", descending=[False, True])
)

# Local versus global: the rankings of the first output, and their agreement.
r = pl.read_parquet(run / "rankings.parquet").filter(pl.col("output") == first)
print(r.pivot(on="measure", index="parameter", values="rank").sort("ST"))
print(pl.read_parquet(run / "agreement.parquet").filter(pl.col("output") == first))
