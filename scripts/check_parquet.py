#!/usr/bin/env python3
"""check_parquet.py DIR...: check that grouser's Parquet files read the same in pandas and polars.

Run it with the project's venv (scripts/pyenv.sh prints its python on the last line):

    PY=$(bash scripts/pyenv.sh | tail -n 1)
    "$PY" scripts/check_parquet.py runs/reference [more run dirs...]

For every `*.parquet` directly inside each DIR (not chunks/ or shards/: checkpoint files
carry no metadata by design), it reads the file with pandas (pyarrow engine) and with polars,
and checks:

- key-value metadata: grouser.study_hash (64 hex digits), grouser.seed (an unsigned
  integer), grouser.version and grouser.json (a JSON object with the study, the model
  options and a map from each parameter and output key to its column and unit) are present,
  read the same through pyarrow and polars, pandas puts the same JSON in
  `DataFrame.attrs["grouser"]`, and every file of one DIR has the same study hash;
  grouser.study_text (non-empty) is in samples.parquet, and only there when a DIR has a
  samples.parquet (the other files carry the hash, not another copy of the text);
- the same column names in the same order, and the same number of rows, in both readers;
- dtypes: in samples.parquet `sample` is an unsigned integer (uint64), `block`, `status`
  and `reason` are strings, every parameter and output column is float64 in both readers
  (the float columns are exactly the parameter and output columns listed in grouser.json),
  and nullable outputs come
  out of pandas as float64 with NaN, not as object or an extension dtype; local.parquet has
  its documented string and float64 columns; other files (global analyses) have only
  string, float64, unsigned-integer and boolean columns;
- samples.parquet rows: `sample` is 0..n-1, `status` is one of the known statuses,
  `reason` is null exactly where status is "ok", and outputs are finite where status is
  "ok" and null (NaN in pandas) elsewhere;
- values: pandas and polars agree on every cell (floats bit for bit, nulls in the same
  places).

Exits 0 when every file passes, 1 with one line per problem otherwise, 2 on bad usage.
"""

from __future__ import annotations

import json
import re
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import polars as pl
import pyarrow
import pyarrow.parquet as pq

REQUIRED_METADATA = ("grouser.study_hash", "grouser.seed", "grouser.version", "grouser.json")
STATUSES = {"ok", "invalid_domain", "non_finite", "derived_error"}
LOCAL_STRINGS = {
    "parameter", "symbol", "unit", "output", "output_unit", "fd_stencil", "eq17_stencil",
    "eq17_loop", "smoothness", "note",
}


class Problems:
    def __init__(self) -> None:
        self.items: list[str] = []

    def add(self, path: Path, what: str) -> None:
        self.items.append(f"{path}: {what}")


def check_metadata(path: Path, probs: Problems) -> dict[str, str]:
    raw = pq.ParquetFile(path).metadata.metadata or {}
    arrow_md = {k.decode(): v.decode() for k, v in raw.items()}
    polars_md = pl.read_parquet_metadata(path)
    for key in REQUIRED_METADATA:
        if key not in arrow_md:
            probs.add(path, f"key-value metadata has no `{key}` (pyarrow sees: {sorted(arrow_md)})")
            continue
        if polars_md.get(key) != arrow_md[key]:
            probs.add(path, f"metadata `{key}` differs between pyarrow and polars")
    h = arrow_md.get("grouser.study_hash", "")
    if h and not re.fullmatch(r"[0-9a-f]{64}", h):
        probs.add(path, f"grouser.study_hash is not 64 hex digits: {h!r}")
    if "grouser.study_text" in arrow_md and not arrow_md["grouser.study_text"].strip():
        probs.add(path, "grouser.study_text is empty")
    if "grouser.study_text" in arrow_md and polars_md.get("grouser.study_text") != arrow_md["grouser.study_text"]:
        probs.add(path, "metadata `grouser.study_text` differs between pyarrow and polars")
    with_samples = (path.parent / "samples.parquet").exists()
    if path.name == "samples.parquet" and "grouser.study_text" not in arrow_md:
        probs.add(path, "samples.parquet has no `grouser.study_text`")
    if with_samples and path.name != "samples.parquet" and "grouser.study_text" in arrow_md:
        probs.add(path, "grouser.study_text is copied beyond samples.parquet")
    seed = arrow_md.get("grouser.seed")
    if seed is not None and not seed.isdigit():
        probs.add(path, f"grouser.seed is not an unsigned integer: {seed!r}")
    if "grouser.version" in arrow_md and not arrow_md["grouser.version"].strip():
        probs.add(path, "grouser.version is empty")
    doc = study_json(arrow_md)
    if "grouser.json" in arrow_md and doc is None:
        probs.add(path, "grouser.json is not a JSON object")
    elif doc is not None:
        for key in ("study", "model", "design", "parameters", "outputs", "varied", "kept_outputs"):
            if key not in doc:
                probs.add(path, f"grouser.json has no `{key}`")
        for k, p in doc.get("parameters", {}).items():
            if not isinstance(p, dict) or not {"column", "unit"} <= p.keys():
                probs.add(path, f"grouser.json parameter `{k}` has no column and unit")
        if ("file" in doc.get("study", {})) != ("grouser.study_text" in arrow_md):
            probs.add(path, "grouser.json carries the study (`study.file`) exactly where grouser.study_text is")
        if doc.get("study", {}).get("hash") != arrow_md.get("grouser.study_hash"):
            probs.add(path, "grouser.json's study hash differs from grouser.study_hash")
        attrs = pd.read_parquet(path, engine="pyarrow").attrs
        if attrs.get("grouser") != doc:
            probs.add(path, "pandas' DataFrame.attrs['grouser'] is not grouser.json")
    return arrow_md


def study_json(md: dict[str, str]) -> dict | None:
    try:
        doc = json.loads(md.get("grouser.json", ""))
    except ValueError:
        return None
    return doc if isinstance(doc, dict) else None


def float_columns_from_json(md: dict[str, str]) -> tuple[list[str], list[str]]:
    """(parameter columns, output columns) listed in grouser.json."""
    doc = study_json(md) or {}
    params = [p["column"] for p in doc.get("parameters", {}).values() if isinstance(p, dict) and "column" in p]
    outputs = [o["column"] for o in doc.get("outputs", {}).values() if isinstance(o, dict) and "column" in o]
    return params, outputs


def expect_pl(path, probs, pdf_name, s: pl.Series, allowed, what):
    if s.dtype not in allowed:
        probs.add(path, f"column `{pdf_name}`: polars dtype {s.dtype}, expected {what}")


def expect_pd_float(path, probs, name, col: pd.Series):
    if col.dtype != np.dtype("float64"):
        probs.add(path, f"column `{name}`: pandas dtype {col.dtype}, expected float64 (nulls as NaN)")


def expect_pd_string(path, probs, name, col: pd.Series):
    if not pd.api.types.is_string_dtype(col.dtype):
        probs.add(path, f"column `{name}`: pandas dtype {col.dtype}, expected a string dtype")


def compare_values(path: Path, probs: Problems, pdf: pd.DataFrame, plf: pl.DataFrame) -> None:
    for name in plf.columns:
        s = plf[name]
        c = pdf[name]
        pd_null = c.isna().to_numpy()
        if s.dtype.is_float():
            a = s.to_numpy()  # nulls become NaN
            pl_null = s.is_null().to_numpy() | np.isnan(a)
            b = c.to_numpy(dtype="float64", na_value=np.nan)
            if not np.array_equal(pl_null, pd_null):
                probs.add(path, f"column `{name}`: pandas and polars disagree on which cells are null/NaN ({int((pl_null != pd_null).sum())} cells)")
                continue
            ok = ~pl_null
            # bitwise equality of the non-null cells
            if not np.array_equal(a[ok].view(np.uint64), b[ok].view(np.uint64)):
                bad = int((a[ok].view(np.uint64) != b[ok].view(np.uint64)).sum())
                probs.add(path, f"column `{name}`: {bad} values differ between pandas and polars")
        else:
            pl_null = s.is_null().to_numpy()
            if not np.array_equal(pl_null, pd_null):
                probs.add(path, f"column `{name}`: pandas and polars disagree on which cells are null ({int((pl_null != pd_null).sum())} cells)")
                continue
            a = s.to_list()
            b = [None if n else v for v, n in zip(c.tolist(), pd_null)]
            if s.dtype.is_integer():
                b = [None if v is None else int(v) for v in b]
            elif s.dtype == pl.Boolean:
                b = [None if v is None else bool(v) for v in b]
            if a != b:
                bad = sum(1 for x, y in zip(a, b) if x != y)
                probs.add(path, f"column `{name}`: {bad} values differ between pandas and polars")


def check_samples(path: Path, probs: Problems, pdf: pd.DataFrame, plf: pl.DataFrame, md: dict[str, str]) -> None:
    cols = plf.columns
    for name in ("sample", "block", "status", "reason"):
        if name not in cols:
            probs.add(path, f"samples table has no `{name}` column")
            return
    if cols[:2] != ["sample", "block"] or cols[-2:] != ["status", "reason"]:
        probs.add(path, f"columns are not sample, block, <parameters>, <outputs>, status, reason: {cols}")
    expect_pl(path, probs, "sample", plf["sample"], {pl.UInt64}, "UInt64")
    if not pd.api.types.is_unsigned_integer_dtype(pdf["sample"].dtype):
        probs.add(path, f"column `sample`: pandas dtype {pdf['sample'].dtype}, expected uint64")
    for name in ("block", "status", "reason"):
        expect_pl(path, probs, name, plf[name], {pl.String}, "String")
        expect_pd_string(path, probs, name, pdf[name])
    numeric = [c for c in cols if c not in ("sample", "block", "status", "reason")]
    for name in numeric:
        expect_pl(path, probs, name, plf[name], {pl.Float64}, "Float64")
        expect_pd_float(path, probs, name, pdf[name])
    params, outputs = float_columns_from_json(md)
    if sorted(params + outputs) != sorted(numeric):
        probs.add(path, f"float columns {numeric} do not match grouser.json's columns {params + outputs}")
    if numeric[len(params):] and sorted(numeric[len(params):]) != sorted(outputs):
        probs.add(path, f"the columns after the parameters {numeric[len(params):]} are not the outputs {outputs}")
    outputs = [c for c in outputs if c in cols]
    if params and not outputs:
        probs.add(path, "no output columns after the parameter columns")
    n = plf.height
    if plf["sample"].dtype.is_integer() and plf["sample"].to_list() != list(range(n)):
        probs.add(path, "`sample` is not 0..n-1 in order")
    status = plf["status"]
    unknown = set(status.drop_nulls().unique().to_list()) - STATUSES
    if unknown or status.null_count():
        probs.add(path, f"`status` has unknown or null values: {sorted(unknown)}")
    ok = (status == "ok").fill_null(False).to_numpy()
    reason_null = plf["reason"].is_null().to_numpy()
    if not np.array_equal(reason_null, ok):
        probs.add(path, f"`reason` is not null exactly where status is \"ok\" ({int((reason_null != ok).sum())} rows)")
    for name in outputs:
        vals = pdf[name].to_numpy(dtype="float64", na_value=np.nan)
        if not np.all(np.isfinite(vals[ok])):
            probs.add(path, f"output `{name}` is not finite on some ok rows")
        if not np.all(np.isnan(vals[~ok])):
            probs.add(path, f"output `{name}` is not NaN (null) on some failed rows")
        if plf[name].null_count() != int((~ok).sum()):
            probs.add(path, f"output `{name}`: polars has {plf[name].null_count()} nulls, {int((~ok).sum())} rows failed")


def check_trajectories(path, probs, pdf, plf):
    expect_pl(path, probs, "sample", plf["sample"], {pl.UInt64}, "UInt64")
    for name in plf.columns[1:]:
        expect_pl(path, probs, name, plf[name], {pl.Float64}, "Float64")
        expect_pd_float(path, probs, name, pdf[name])


def check_local(path, probs, pdf, plf):
    for name in plf.columns:
        if name in LOCAL_STRINGS:
            expect_pl(path, probs, name, plf[name], {pl.String}, "String")
            expect_pd_string(path, probs, name, pdf[name])
        else:
            expect_pl(path, probs, name, plf[name], {pl.Float64}, "Float64")
            expect_pd_float(path, probs, name, pdf[name])


def check_generic(path, probs, pdf, plf):
    for name in plf.columns:
        dt = plf[name].dtype
        if dt == pl.String:
            expect_pd_string(path, probs, name, pdf[name])
        elif dt == pl.Float64:
            expect_pd_float(path, probs, name, pdf[name])
        elif dt in (pl.UInt64, pl.UInt32):
            if plf[name].null_count() == 0 and not pd.api.types.is_unsigned_integer_dtype(pdf[name].dtype):
                probs.add(path, f"column `{name}`: pandas dtype {pdf[name].dtype}, expected an unsigned integer")
        elif dt == pl.Boolean:
            if plf[name].null_count() == 0 and not pd.api.types.is_bool_dtype(pdf[name].dtype):
                probs.add(path, f"column `{name}`: pandas dtype {pdf[name].dtype}, expected bool")
        else:
            probs.add(path, f"column `{name}`: unexpected polars dtype {dt}")


def check_file(path: Path, probs: Problems) -> tuple[int, int, str] | None:
    try:
        pdf = pd.read_parquet(path, engine="pyarrow")
    except Exception as e:  # noqa: BLE001 - report any reader failure
        probs.add(path, f"pandas (pyarrow) cannot read it: {e}")
        return None
    try:
        plf = pl.read_parquet(path)
    except Exception as e:  # noqa: BLE001
        probs.add(path, f"polars cannot read it: {e}")
        return None
    md = check_metadata(path, probs)
    if list(pdf.columns) != plf.columns:
        probs.add(path, f"column names differ: pandas {list(pdf.columns)} vs polars {plf.columns}")
        return None
    if len(pdf) != plf.height:
        probs.add(path, f"row counts differ: pandas {len(pdf)} vs polars {plf.height}")
        return None
    name = path.name
    if name == "samples.parquet":
        check_samples(path, probs, pdf, plf, md)
    elif name == "trajectories.parquet":
        check_trajectories(path, probs, pdf, plf)
    elif name == "local.parquet":
        check_local(path, probs, pdf, plf)
    else:
        check_generic(path, probs, pdf, plf)
    compare_values(path, probs, pdf, plf)
    return plf.height, plf.width, md.get("grouser.study_hash", "")


def main(argv: list[str]) -> int:
    if not argv or any(a in ("-h", "--help") for a in argv):
        print(__doc__.strip().splitlines()[0], file=sys.stderr)
        print("usage: check_parquet.py DIR...", file=sys.stderr)
        return 2
    probs = Problems()
    checked = 0
    for d in map(Path, argv):
        if not d.is_dir():
            probs.add(d, "not a directory")
            continue
        files = sorted(d.glob("*.parquet"))
        if not files:
            probs.add(d, "no *.parquet files in this directory")
            continue
        hashes = set()
        for f in files:
            before = len(probs.items)
            r = check_file(f, probs)
            checked += 1
            if r is not None:
                rows, cols, h = r
                hashes.add(h)
                status = "ok" if len(probs.items) == before else "FAILED"
                print(f"{status}: {f} ({rows} rows, {cols} columns)")
        if len(hashes) > 1:
            probs.add(d, f"files of one run carry different study hashes: {sorted(hashes)}")
    if probs.items:
        for p in probs.items:
            print(f"error: {p}", file=sys.stderr)
        print(f"check_parquet: {len(probs.items)} problem(s) in {checked} file(s)", file=sys.stderr)
        return 1
    print(f"check_parquet: {checked} file(s) ok (pandas {pd.__version__}, pyarrow {pyarrow.__version__}, polars {pl.__version__})")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
