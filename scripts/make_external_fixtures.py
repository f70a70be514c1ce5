"""Write the external-outputs fixtures of tests/reliability.rs (tests/data/external/):
Parquet files as another tool (pyarrow) writes them, one per column type `grouser analyze`
must refuse with a message naming the file and the column, or analyse.

Run once with the project's venv: `$(scripts/pyenv.sh | tail -n 1) scripts/make_external_fixtures.py`.
The design has 64 rows (tests/studies/external.toml); y is any smooth function of the row.
"""
import decimal
import math
import pathlib

import pyarrow as pa
import pyarrow.parquet as pq

N = 64
OUT = pathlib.Path(__file__).resolve().parent.parent / "tests" / "data" / "external"
OUT.mkdir(parents=True, exist_ok=True)
sample = pa.array(range(N), type=pa.int64())
y = [math.sin(0.3 * i) + 0.01 * i for i in range(N)]


def write(name, **cols):
    pq.write_table(pa.table(cols), OUT / f"{name}.parquet")


write("ok", sample=sample, y=pa.array(y, type=pa.float64()))
write("int32", sample=pa.array(range(N), type=pa.int32()), y=pa.array([int(10 * v) for v in y], type=pa.int32()))
write(
    "decimal",
    sample=sample,
    y=pa.array([decimal.Decimal(f"{v:.3f}") for v in y], type=pa.decimal128(10, 3)),
)
write("string", sample=sample, y=pa.array(y), label=pa.array([f"run{i}" for i in range(N)]))
write("float-sample", sample=pa.array([i + 0.25 for i in range(N)], type=pa.float64()), y=pa.array(y))
write("int8", sample=sample, y=pa.array([i % 100 for i in range(N)], type=pa.int8()))
write(
    "timestamp",
    sample=sample,
    y=pa.array([1_700_000_000_000 + i for i in range(N)], type=pa.timestamp("ms")),
)
write("all-nan", sample=sample, y=pa.array([math.nan] * N, type=pa.float64()))
write("huge", sample=sample, y=pa.array([1e308 if i % 2 else -1e308 for i in range(N)]))
print(f"wrote {len(list(OUT.glob('*.parquet')))} files in {OUT}")
