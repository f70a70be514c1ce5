//! Global-analysis tables: tidy long-format Parquet files (`sobol.parquet`,
//! `morris.parquet`, `regression.parquet`, `dgsm.parquet`, `pce.parquet`, `active.parquet`
//! with columns output, parameter, measure, estimate, ci_low, ci_high, n_used, method),
//! `convergence.parquet`, `rankings.parquet` and `agreement.parquet`; reading a samples file
//! back into the runner's plain columns (the terminal tables are in `summary`).

use super::{column, pl, write_columns};
use crate::model::Model;
use crate::runner::analyze::{Evaluated, GlobalResults, Tidy, VerdictStatus};
use crate::study::Study;
use polars_core::prelude::*;
use polars_io::prelude::*;
use std::io;
use std::path::Path;

fn f64_col(df: &DataFrame, name: &str) -> io::Result<Vec<f64>> {
    let c = df.column(name).map_err(pl)?.f64().map_err(pl)?;
    Ok(c.iter().map(|v| v.unwrap_or(f64::NAN)).collect())
}

/// Whether the study's analyses need the varied inputs of every row (Morris, regression,
/// DGSM, PCE); Sobol' indices need only the outputs.
pub fn analyses_need_inputs(study: &Study) -> bool {
    let a = &study.analyses;
    a.morris || a.regression || a.dgsm || a.pce.is_some()
}

/// Read the columns the analyses need from a samples file, and only those: every kept
/// output and `status`, and the varied inputs when `analyses_need_inputs` (otherwise
/// `inputs` is left empty). The other parameters are never read.
pub fn read_evaluated(path: &Path, study: &Study, model: &dyn Model) -> io::Result<Evaluated> {
    let with_inputs = analyses_need_inputs(study);
    let input_cols: Vec<String> = if with_inputs {
        study
            .inputs
            .iter()
            .map(|i| study.registry.specs[i.param].column())
            .collect()
    } else {
        Vec::new()
    };
    let output_cols: Vec<String> = study
        .outputs
        .iter()
        .map(|&k| model.outputs()[k].column())
        .collect();
    let mut want: Vec<String> = input_cols.clone();
    want.extend(output_cols.iter().cloned());
    want.push("status".into());
    let open = || {
        std::fs::File::open(path)
            .map(ParquetReader::new)
            .map_err(|e| super::files::io_kind_at("open", path, e))
    };
    let rows = open()?
        .num_rows()
        .map_err(|e| super::files::io_at("read the Parquet metadata of", path, e))?;
    // Read a row group's worth at a time: the memory is the columns kept, plus one slice.
    let mut inputs: Vec<Vec<f64>> = vec![Vec::with_capacity(rows); input_cols.len()];
    let mut outputs: Vec<Vec<f64>> = vec![Vec::with_capacity(rows); output_cols.len()];
    let mut valid: Vec<bool> = Vec::with_capacity(rows);
    let mut start = 0;
    while start < rows {
        let len = super::ROW_GROUP.min(rows - start);
        let df = open()?
            .with_columns(Some(want.clone()))
            .with_slice(Some((start, len)))
            .finish()
            .map_err(|e| super::files::io_at("read the Parquet file", path, e))?;
        for (v, c) in inputs.iter_mut().zip(&input_cols) {
            v.extend(f64_col(&df, c)?);
        }
        for (v, c) in outputs.iter_mut().zip(&output_cols) {
            v.extend(f64_col(&df, c)?);
        }
        let st = df.column("status").map_err(pl)?.str().map_err(pl)?;
        valid.extend(st.iter().map(|s| s == Some(crate::runner::STATUS_OK)));
        start += len;
    }
    Ok(Evaluated {
        inputs,
        outputs,
        valid,
    })
}

fn tidy_columns(rows: &[Tidy]) -> Vec<Column> {
    vec![
        column("output", rows, |r| r.output.clone()),
        column("parameter", rows, |r| r.parameter.clone()),
        column("measure", rows, |r| r.index.clone()),
        column("estimate", rows, |r| r.estimate),
        column("ci_low", rows, |r| r.ci_low),
        column("ci_high", rows, |r| r.ci_high),
        column("n_used", rows, |r| r.n_used),
        column("method", rows, |r| r.method.clone()),
        column("ci_method", rows, |r| r.ci_method.clone()),
    ]
}

/// Every file `write_global` may write.
pub const GLOBAL_FILES: [&str; 10] = [
    "sobol.parquet",
    "morris.parquet",
    "regression.parquet",
    "dgsm.parquet",
    "pce.parquet",
    "active.parquet",
    "convergence.parquet",
    "verdicts.parquet",
    "rankings.parquet",
    "agreement.parquet",
];

/// Write every non-empty table of `res` into `dir`. Returns the file names written.
pub fn write_global(
    dir: &Path,
    res: &GlobalResults,
    md: &[(String, String)],
) -> io::Result<Vec<String>> {
    let mut written = Vec::new();
    for (name, rows) in [
        ("sobol", &res.sobol),
        ("morris", &res.morris),
        ("regression", &res.regression),
        ("dgsm", &res.dgsm),
        ("pce", &res.pce),
        ("active", &res.active),
    ] {
        if rows.is_empty() {
            continue;
        }
        let f = format!("{name}.parquet");
        let mut md = md.to_vec();
        if name == "sobol" {
            md.push((
                "grouser.sobol_intervals".into(),
                res.sobol_intervals.clone(),
            ));
        }
        write_columns(&dir.join(&f), rows.len(), tidy_columns(rows), md)?;
        written.push(f);
    }
    if !res.convergence.is_empty() {
        let c = &res.convergence;
        let cols = vec![
            column("output", c, |r| r.output.clone()),
            column("parameter", c, |r| r.parameter.clone()),
            column("measure", c, |r| r.index.clone()),
            column("n_base", c, |r| r.n_base),
            column("estimate", c, |r| r.estimate),
            column("ci_low", c, |r| r.ci_low),
            column("ci_high", c, |r| r.ci_high),
            column("converged", c, |r| r.converged),
        ];
        let mut md = md.to_vec();
        md.push((
            "grouser.convergence_rule".into(),
            crate::runner::analyze::CONVERGENCE_RULE.into(),
        ));
        md.push((
            "grouser.sobol_intervals".into(),
            res.sobol_intervals.clone(),
        ));
        write_columns(&dir.join("convergence.parquet"), c.len(), cols, md)?;
        written.push("convergence.parquet".into());
    }
    if !res.verdicts.is_empty() {
        let v = &res.verdicts;
        write_columns(
            &dir.join("verdicts.parquet"),
            v.len(),
            vec![
                column("output", v, |x| x.output.clone()),
                column("measure", v, |x| x.measure.clone()),
                column("verdict", v, |x| {
                    match x.status {
                        VerdictStatus::Converged => "converged",
                        VerdictStatus::NotConverged => "not_converged",
                        VerdictStatus::NotAssessed => "not_assessed",
                    }
                    .to_string()
                }),
                column("n", v, |x| x.n),
                column("unit", v, |x| x.unit.to_string()),
                column("ratio", v, |x| x.ratio.is_finite().then_some(x.ratio)),
                column("limiting_parameter", v, |x| x.limiting_parameter.clone()),
                column("suggested_n", v, |x| x.suggested_n),
                column("rule", v, |x| x.rule.clone()),
                column("note", v, |x| x.note.clone()),
            ],
            md.to_vec(),
        )?;
        written.push("verdicts.parquet".into());
    }
    if !res.rankings.is_empty() {
        let r = &res.rankings;
        write_columns(
            &dir.join("rankings.parquet"),
            r.len(),
            vec![
                column("output", r, |x| x.output.clone()),
                column("parameter", r, |x| x.parameter.clone()),
                column("measure", r, |x| x.measure.clone()),
                column("value", r, |x| x.value),
                column("rank", r, |x| x.rank),
            ],
            md.to_vec(),
        )?;
        written.push("rankings.parquet".into());
    }
    if !res.agreement.is_empty() {
        let a = &res.agreement;
        write_columns(
            &dir.join("agreement.parquet"),
            a.len(),
            vec![
                column("output", a, |x| x.output.clone()),
                column("measure_a", a, |x| x.measure_a.clone()),
                column("measure_b", a, |x| x.measure_b.clone()),
                column("spearman", a, |x| x.spearman),
                column("kendall", a, |x| x.kendall),
                column("top3_overlap", a, |x| x.top3_overlap),
            ],
            md.to_vec(),
        )?;
        written.push("agreement.parquet".into());
    }
    Ok(written)
}

/// What `read_external_outputs` read: the output names, their columns ordered by
/// sample, and the file's SHA-256 (recorded in the analysis tables' metadata).
#[derive(Debug, Clone, PartialEq)]
pub struct ExternalOutputs {
    pub names: Vec<String>,
    pub cols: Vec<Vec<f64>>,
    pub sha256: String,
}

/// How to match an outputs file's columns to a study.
pub struct OutputColumns<'a> {
    /// The study's outputs (the kept outputs of its model), in order: a `.npy` file holds
    /// one column per output in this order.
    pub outputs: &'a [crate::model::OutputSpec],
    /// Only these outputs, each present (by key or by column name with unit), and nothing
    /// else: an external model's declared outputs. Otherwise every numeric column is an
    /// output, named as in the file.
    pub strict: bool,
    /// Columns that may be present and are not outputs (the design's own columns).
    pub ignore: &'a [String],
}

/// Outputs of an external model, by the file's extension:
///
/// * Parquet or CSV (with a header line): a `sample` column (integer, each design row
///   exactly once, in any order) and one numeric column per output (null, empty or NaN =
///   failed); the design's own columns (`block`, `status`, `reason`, the parameters) may
///   be there too and are ignored.
/// * NumPy `.npy`: a 1-D array (one output) or a 2-D array with one column per output in
///   the study's order; row i is design sample i.
///
/// Every column is checked before anything is used: `sample` must be an integer column;
/// each other column must be a float or an integer column of at most 32 bits or 64 bits
/// (converted to f64; integers beyond 2^53 are refused as not exactly representable).
/// Any other column (strings, decimals, timestamps, 8- and 16-bit integers, ...) is an
/// error naming the file and the column. Finite values so large that the estimators'
/// sums of squares would overflow are refused too.
pub fn read_external_outputs(
    path: &Path,
    rows: usize,
    want: &OutputColumns<'_>,
) -> io::Result<ExternalOutputs> {
    use crate::tables::{Format, decode_csv, decode_npy};
    let bad = |m: String| {
        io::Error::new(
            io::ErrorKind::InvalidData,
            format!("{}: {m}", path.display()),
        )
    };
    let format = Format::of(path).map_err(|m| io::Error::new(io::ErrorKind::InvalidData, m))?;
    let bytes = std::fs::read(path).map_err(|e| super::files::io_kind_at("read", path, e))?;
    let sha256 = super::files::sha256_hex(&bytes);
    // sqrt(MAX / (4 n)): sums of n products of two centred values stay finite.
    let limit = (f64::MAX / (4.0 * rows.max(1) as f64)).sqrt();
    let check_range = |name: &str, v: &[f64]| -> io::Result<()> {
        if let Some(x) = v.iter().find(|x| x.is_finite() && x.abs() > limit) {
            return Err(bad(format!(
                "column `{name}` holds {x:e}: values beyond ±{limit:.1e} overflow the variance of {rows} rows (every index would be inf or 0): rescale the column"
            )));
        }
        Ok(())
    };
    let df = match format {
        Format::Npy => {
            let a = decode_npy(&bytes).map_err(bad)?;
            let keys: Vec<&str> = want.outputs.iter().map(|o| o.key).collect();
            if a.rows != rows {
                return Err(bad(format!(
                    "{} rows, but the design has {rows}: give one row per design sample, in sample order",
                    a.rows
                )));
            }
            if a.cols != keys.len() {
                return Err(bad(format!(
                    "{} column(s), but the study has {} output(s) ({}): a .npy of outputs holds one column per output, in that order",
                    a.cols,
                    keys.len(),
                    keys.join(", ")
                )));
            }
            let cols: Vec<Vec<f64>> = (0..a.cols).map(|j| a.column(j)).collect();
            for (k, c) in keys.iter().zip(&cols) {
                check_range(k, c)?;
            }
            return Ok(ExternalOutputs {
                names: keys.iter().map(|k| k.to_string()).collect(),
                cols,
                sha256,
            });
        }
        Format::Parquet => {
            use polars_core::prelude::ArrowDataType as A;
            let mut reader = ParquetReader::new(std::io::Cursor::new(bytes));
            let schema = reader
                .schema()
                .map_err(|e| super::files::io_at("read the Parquet schema of", path, e))?;
            for (name, field) in schema.iter() {
                let dt = field.dtype();
                if want.ignore.iter().any(|c| c == name.as_str()) {
                    continue;
                }
                if name.as_str() == "sample" {
                    if !matches!(dt, A::Int32 | A::Int64 | A::UInt32 | A::UInt64) {
                        return Err(bad(format!(
                            "column `sample` is {dt:?}: it must be an integer column (32 or 64 bits) of design row numbers"
                        )));
                    }
                    continue;
                }
                if !matches!(
                    dt,
                    A::Float32 | A::Float64 | A::Int32 | A::Int64 | A::UInt32 | A::UInt64
                ) {
                    return Err(bad(format!(
                        "column `{name}` is {dt:?}: outputs must be float or integer (32/64-bit) columns; convert it to float64, or drop it if it is not an output"
                    )));
                }
            }
            reader
                .finish()
                .map_err(|e| super::files::io_at("read the Parquet file", path, e))?
        }
        Format::Csv => {
            let df = decode_csv(bytes).map_err(bad)?;
            for c in df.columns() {
                let name = c.name().as_str();
                if want.ignore.iter().any(|i| i == name) {
                    continue;
                }
                let dt = c.dtype();
                let ok = if name == "sample" {
                    dt.is_integer()
                } else {
                    matches!(
                        dt,
                        DataType::Float32
                            | DataType::Float64
                            | DataType::Int32
                            | DataType::Int64
                            | DataType::UInt32
                            | DataType::UInt64
                    )
                };
                if !ok {
                    return Err(bad(format!(
                        "column `{name}` is {dt}: {}",
                        if name == "sample" {
                            "it must hold the design's row numbers (integers)"
                        } else {
                            "outputs must be numbers (empty or NaN for a failed sample); fix or drop the column"
                        }
                    )));
                }
            }
            df
        }
    };
    let Ok(sample) = df.column("sample") else {
        return Err(bad(
            "no `sample` column: add the design's sample index to every row".into(),
        ));
    };
    if df.height() != rows {
        return Err(bad(format!(
            "{} rows, but the design has {rows}: give one row per design sample",
            df.height()
        )));
    }
    let sample = sample.cast(&DataType::Int64).map_err(pl)?;
    let sample = sample.i64().map_err(pl)?;
    let mut order = vec![usize::MAX; rows];
    for (pos, s) in sample.iter().enumerate() {
        let s = s.ok_or_else(|| bad(format!("row {pos} has no sample index")))?;
        if s < 0 || s as u64 >= rows as u64 || order[s as usize] != usize::MAX {
            return Err(bad(format!(
                "sample {s} is out of range or repeated: each of 0..{rows} must appear once"
            )));
        }
        order[s as usize] = pos;
    }
    let mut names = Vec::new();
    let mut cols = Vec::new();
    for c in df.columns() {
        let name = c.name().to_string();
        if name == "sample" || want.ignore.contains(&name) {
            continue;
        }
        if matches!(c.dtype(), DataType::Int64 | DataType::UInt64) {
            let wide = c.cast(&DataType::Float64).map_err(pl)?;
            let back = wide.cast(c.dtype()).map_err(pl)?;
            if !back.equals_missing(c) {
                return Err(bad(format!(
                    "column `{name}` holds integers beyond 2^53, which f64 cannot represent exactly: convert it to float64 yourself"
                )));
            }
        }
        let f = c.cast(&DataType::Float64).map_err(pl)?;
        let v: Vec<f64> = f
            .f64()
            .map_err(pl)?
            .iter()
            .map(|x| x.unwrap_or(f64::NAN))
            .collect();
        check_range(&name, &v)?;
        names.push(name);
        cols.push(order.iter().map(|&p| v[p]).collect());
    }
    if want.strict {
        // Exactly the declared outputs, found by key or by column name with unit.
        let mut picked_names = Vec::new();
        let mut picked = Vec::new();
        let mut used = vec![false; names.len()];
        for o in want.outputs {
            let col = o.column();
            match names.iter().position(|n| n == o.key || *n == col) {
                Some(i) => {
                    used[i] = true;
                    picked_names.push(o.key.to_string());
                    picked.push(std::mem::take(&mut cols[i]));
                }
                None => {
                    return Err(bad(format!(
                        "no column for the output `{}` (a column `{}` or `{col}`): the study's outputs are {}",
                        o.key,
                        o.key,
                        want.outputs
                            .iter()
                            .map(|o| o.key)
                            .collect::<Vec<_>>()
                            .join(", ")
                    )));
                }
            }
        }
        if let Some(i) = used.iter().position(|u| !u) {
            return Err(bad(format!(
                "column `{}` is neither an output of the study ({}) nor a column of its design: declare it under [model] outputs, or drop it",
                names[i],
                want.outputs
                    .iter()
                    .map(|o| o.key)
                    .collect::<Vec<_>>()
                    .join(", ")
            )));
        }
        return Ok(ExternalOutputs {
            names: picked_names,
            cols: picked,
            sha256,
        });
    }
    if names.is_empty() {
        return Err(bad("no numeric output columns besides `sample`".into()));
    }
    Ok(ExternalOutputs {
        names,
        cols,
        sha256,
    })
}

/// What an `analyze --design` file turned out to be.
#[derive(Debug, Clone, PartialEq)]
pub enum DesignFile {
    /// A Parquet design written by `grouser sample` for this very study (its metadata's
    /// study hash matches): the rows are regenerated from the study.
    Grouser { sha256: String },
    /// Rows from elsewhere (a CSV or `.npy` design, SALib's sampler, a Parquet file
    /// without grouser's metadata): each varied input's values, in the study's order (an external model's [inputs] order).
    Rows {
        inputs: Vec<Vec<f64>>,
        sha256: String,
    },
}

/// Read an `analyze --design` file by its extension. CSV and Parquet name the inputs'
/// columns (by key, e.g. `w_w`, or with the unit, `w_w_m`); a `.npy` holds either the
/// varied inputs in the study's order (an external model's [inputs] order) (SALib's `X`) or every parameter in registry order (what
/// `grouser sample --out design.npy` writes).
pub fn read_design_file(path: &Path, study: &Study) -> io::Result<DesignFile> {
    use crate::tables::{Format, decode_csv, decode_npy, decode_parquet};
    let bad = |m: String| {
        io::Error::new(
            io::ErrorKind::InvalidData,
            format!("{}: {m}", path.display()),
        )
    };
    let format = Format::of(path).map_err(|m| io::Error::new(io::ErrorKind::InvalidData, m))?;
    let bytes = std::fs::read(path).map_err(|e| super::files::io_kind_at("read", path, e))?;
    let sha256 = super::files::sha256_hex(&bytes);
    let varied: Vec<&crate::params::ParamSpec> = study
        .inputs
        .iter()
        .map(|i| &study.registry.specs[i.param])
        .collect();
    let df = match format {
        Format::Npy => {
            let a = decode_npy(&bytes).map_err(bad)?;
            let pick: Vec<usize> = if a.cols == varied.len() {
                (0..a.cols).collect()
            } else if a.cols == study.registry.len() {
                study.inputs.iter().map(|i| i.param).collect()
            } else {
                return Err(bad(format!(
                    "{} column(s): a .npy design holds the {} varied inputs in this order ({}), or all {} parameters in the model's order",
                    a.cols,
                    varied.len(),
                    varied.iter().map(|p| p.key).collect::<Vec<_>>().join(", "),
                    study.registry.len()
                )));
            };
            return Ok(DesignFile::Rows {
                inputs: pick.iter().map(|&j| a.column(j)).collect(),
                sha256,
            });
        }
        Format::Parquet => {
            let md = super::read_metadata(path)?;
            if let Some((_, hash)) = md.iter().find(|(k, _)| k == "grouser.study_hash") {
                if *hash != study.hash {
                    return Err(bad(format!(
                        "was not written by `grouser sample {}` (study hash differs): regenerate the design",
                        study.file.display()
                    )));
                }
                return Ok(DesignFile::Grouser { sha256 });
            }
            decode_parquet(bytes).map_err(bad)?
        }
        Format::Csv => decode_csv(bytes).map_err(bad)?,
    };
    let mut inputs = Vec::new();
    for p in &varied {
        let col = p.column();
        let Some(c) = df.column(p.key).ok().or_else(|| df.column(&col).ok()) else {
            return Err(bad(format!(
                "no column for the varied input `{}` (`{}` or `{col}`)",
                p.key, p.key
            )));
        };
        if !c.dtype().is_primitive_numeric() {
            return Err(bad(format!(
                "column `{}` is {}, not numbers",
                c.name(),
                c.dtype()
            )));
        }
        let f = c.cast(&DataType::Float64).map_err(pl)?;
        let v: Vec<f64> = f
            .f64()
            .map_err(pl)?
            .iter()
            .map(|x| x.unwrap_or(f64::NAN))
            .collect();
        if let Some(r) = v.iter().position(|x| !x.is_finite()) {
            return Err(bad(format!(
                "column `{}` has no finite value in row {r}: a design gives every input a value",
                c.name()
            )));
        }
        inputs.push(v);
    }
    if df.column("sample").is_ok() {
        // Rows in sample order, as the outputs are.
        let s = df
            .column("sample")
            .map_err(pl)?
            .cast(&DataType::Int64)
            .map_err(pl)?;
        let s: Vec<Option<i64>> = s.i64().map_err(pl)?.iter().collect();
        if s.iter().enumerate().any(|(i, v)| *v != Some(i as i64)) {
            return Err(bad(
                "its `sample` column is not 0, 1, 2, ... in order: give the design's rows in sample order".into(),
            ));
        }
    }
    Ok(DesignFile::Rows { inputs, sha256 })
}
