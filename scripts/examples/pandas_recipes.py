#!/usr/bin/env python3
"""pandas_recipes.py [RUN_DIR]: the README's notebook recipes with pandas, runnable.

    PY=$(bash scripts/pyenv.sh | tail -n 1)
    "$PY" scripts/examples/pandas_recipes.py runs/reference

The same questions as polars_recipes.py, answered with pandas (pyarrow engine): the
metadata arrives in DataFrame.attrs["grouser"].
"""

import sys
from pathlib import Path

import pandas as pd

run = Path(sys.argv[1] if len(sys.argv) > 1 else "runs/reference")

s = pd.read_parquet(run / "samples.parquet")
meta = s.attrs["grouser"]  # the JSON metadata, restored by pandas
print(f"{len(s)} samples of study {meta['study']['name']!r}; statuses:")
print(s["status"].value_counts())

# Parameter key -> column name and unit, e.g. h_g -> h_g_m (m).
for k in meta["varied"]:
    p = meta["parameters"][k]
    print(f"  {k:<10} column {p['column']:<14} unit {p['unit']:<6} {p['distribution']}")

# The obvious pivot: S1 and ST as parameters x outputs.
sobol = pd.read_parquet(run / "sobol.parquet")
first = meta["kept_outputs"][0]
for measure in ("S1", "ST"):
    wide = sobol[sobol.measure == measure].pivot(columns="output", index="parameter", values="estimate")
    assert len(wide) == len(meta["varied"]), wide
    print(f"\n{measure}:")
    print(wide.sort_values(first, ascending=False).round(4))

# One output's rankings, local and global side by side.
r = pd.read_parquet(run / "rankings.parquet").query("output == @first")
print(r.pivot(index="parameter", columns="measure", values="rank").sort_values("ST"))

# The samples of one parameter band, filtered by its column name from the metadata.
col = meta["parameters"][meta["varied"][0]]["column"]
lo, hi = s[col].quantile([0.25, 0.75])
band = s[(s[col] >= lo) & (s[col] <= hi) & (s.status == "ok")]
out_col = meta["outputs"][first]["column"]
print(f"\n{first} over the middle half of {col}: mean {band[out_col].mean():.4g}, sd {band[out_col].std():.4g}")
