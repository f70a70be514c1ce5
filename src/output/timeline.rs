//! Tables of sensitivities along the trajectory: `sobol_t.parquet` (S1(t), ST(t) per
//! output and record time), `local_t.parquet` (AD derivatives at the base point per output,
//! record time and parameter) and `probabilities.parquet` (indicator outputs as
//! probabilities with Wilson intervals, at the end and along the traverse); reading the
//! records they are computed from.

use super::{column, pl, read, write_columns};
use crate::model::Model;
use crate::runner::timeline::{Probability, Records, TimeDerivative, TimeIndex};
use crate::study::Study;
use polars_core::prelude::*;
use std::io;
use std::path::Path;

fn f64_col(df: &DataFrame, name: &str) -> io::Result<Vec<f64>> {
    let c = df.column(name).map_err(pl)?.f64().map_err(pl)?;
    Ok(c.iter().map(|v| v.unwrap_or(f64::NAN)).collect())
}

/// The kept outputs that the model records along its trajectory, as (key, column name).
pub fn recorded_outputs(study: &Study, model: &dyn Model) -> Vec<(String, String)> {
    let cols = model.trajectory_columns();
    study
        .outputs
        .iter()
        .filter_map(|&k| {
            let key = model.outputs()[k].key;
            cols.iter()
                .find(|c| c.key == key)
                .map(|c| (key.to_string(), c.column()))
        })
        .collect()
}

/// Read the records of the recorded kept outputs from a trajectories file.
pub fn read_records(path: &Path, study: &Study, model: &dyn Model) -> io::Result<Records> {
    let df = read(path)?;
    let sample = df
        .column("sample")
        .map_err(pl)?
        .u64()
        .map_err(pl)?
        .iter()
        .map(|v| v.unwrap_or(u64::MAX))
        .collect();
    let t = f64_col(&df, "t_s")?;
    let columns = recorded_outputs(study, model)
        .into_iter()
        .map(|(key, col)| Ok((key, f64_col(&df, &col)?)))
        .collect::<io::Result<Vec<_>>>()?;
    Ok(Records { sample, t, columns })
}

/// A samples file's rows as the probabilities need them.
pub struct SampleRows {
    /// Independent samples of the design (for a Saltelli design the A rows: B, AB_i and
    /// BA_i rows reuse their coordinates).
    pub independent: Vec<bool>,
    /// Status ok.
    pub valid: Vec<bool>,
    /// The kept outputs' values, one column per kept output.
    pub values: Vec<Vec<f64>>,
}

/// Read which rows of a samples file are independent and ok, and the kept outputs.
pub fn read_samples(path: &Path, study: &Study, model: &dyn Model) -> io::Result<SampleRows> {
    let df = read(path)?;
    let independent = df
        .column("block")
        .map_err(pl)?
        .str()
        .map_err(pl)?
        .iter()
        .map(|b| {
            let b = b.unwrap_or("");
            !(b == "B" || b.starts_with("AB_") || b.starts_with("BA_"))
        })
        .collect();
    let st = df.column("status").map_err(pl)?.str().map_err(pl)?;
    let valid = st
        .iter()
        .map(|s| s == Some(crate::runner::STATUS_OK))
        .collect();
    let values = study
        .outputs
        .iter()
        .map(|&k| f64_col(&df, &model.outputs()[k].column()))
        .collect::<io::Result<Vec<_>>>()?;
    Ok(SampleRows {
        independent,
        valid,
        values,
    })
}

/// Write `sobol_t.parquet`.
pub fn write_time_indices(
    path: &Path,
    rows: &[TimeIndex],
    md: &[(String, String)],
) -> io::Result<()> {
    write_columns(
        path,
        rows.len(),
        vec![
            column("output", rows, |r| r.output.clone()),
            column("t_s", rows, |r| r.t),
            column("parameter", rows, |r| r.parameter.clone()),
            column("measure", rows, |r| r.measure.clone()),
            column("estimate", rows, |r| r.estimate),
            column("ci_low", rows, |r| r.ci_low.is_finite().then_some(r.ci_low)),
            column("ci_high", rows, |r| {
                r.ci_high.is_finite().then_some(r.ci_high)
            }),
            column("n_used", rows, |r| r.n_used),
        ],
        md.to_vec(),
    )
}

/// Write `local_t.parquet`.
pub fn write_time_derivatives(
    path: &Path,
    rows: &[TimeDerivative],
    md: &[(String, String)],
) -> io::Result<()> {
    write_columns(
        path,
        rows.len(),
        vec![
            column("output", rows, |r| r.output.clone()),
            column("t_s", rows, |r| r.t),
            column("parameter", rows, |r| r.parameter.clone()),
            column("derivative", rows, |r| r.derivative),
            column("elasticity", rows, |r| r.elasticity),
            column("uncertainty_contribution", rows, |r| r.contribution),
        ],
        md.to_vec(),
    )
}

/// Write `probabilities.parquet`.
pub fn write_probabilities(
    path: &Path,
    rows: &[Probability],
    md: &[(String, String)],
) -> io::Result<()> {
    write_columns(
        path,
        rows.len(),
        vec![
            column("output", rows, |r| r.output.clone()),
            column("t_s", rows, |r| r.t),
            column("estimate", rows, |r| r.estimate),
            column("ci_low", rows, |r| r.ci_low),
            column("ci_high", rows, |r| r.ci_high),
            column("n", rows, |r| r.n),
            column("events", rows, |r| r.events),
        ],
        md.to_vec(),
    )
}
