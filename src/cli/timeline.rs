//! Sensitivities along the trajectory at the end of `run` and `local`: writes
//! `sobol_t.parquet`, `probabilities.parquet` and `local_t.parquet` for studies that record
//! trajectories, and prints a short summary of them.

use super::common::Fail;
use grouser::model::Model;
use grouser::output;
use grouser::runner::timeline;
use grouser::study::Study;
use std::path::Path;

/// The files this module may write.
pub(super) const FILES: [&str; 3] = [
    "sobol_t.parquet",
    "probabilities.parquet",
    "local_t.parquet",
];

/// The time-resolved tables of a finished run in `root` (samples.parquet and
/// trajectories.parquet written). Returns the file names written.
pub(super) fn run_tables(
    study: &Study,
    model: &dyn Model,
    root: &Path,
    md: &[(String, String)],
) -> Result<Vec<String>, Fail> {
    let mut written = Vec::new();
    if study.run.trajectory_times.is_empty() {
        return Ok(written);
    }
    let rec = output::timeline::read_records(&root.join("trajectories.parquet"), study, model)?;
    let rows = output::timeline::read_samples(&root.join("samples.parquet"), study, model)?;
    let mut warnings = Vec::new();
    let indices = timeline::time_indices(study, &rec, rows.valid.len(), &mut warnings);
    for w in &warnings {
        eprintln!("warning: {w}");
    }
    if !indices.is_empty() {
        output::timeline::write_time_indices(&root.join("sobol_t.parquet"), &indices, md)?;
        written.push("sobol_t.parquet".to_string());
    }
    let confidence = study
        .analyses
        .sobol
        .as_ref()
        .map(|s| s.confidence)
        .unwrap_or(0.95);
    let probs = timeline::probabilities(
        study,
        model,
        &rows.independent,
        &rows.valid,
        &rows.values,
        &rec,
        confidence,
    );
    if !probs.is_empty() {
        output::timeline::write_probabilities(&root.join("probabilities.parquet"), &probs, md)?;
        written.push("probabilities.parquet".to_string());
        for p in probs.iter().filter(|p| p.t.is_none()) {
            println!(
                "P({}) = {:.3} ({:.0} % interval {:.3}..{:.3}, {} of {} samples)",
                p.output,
                p.estimate,
                confidence * 100.0,
                p.ci_low,
                p.ci_high,
                p.events,
                p.n
            );
        }
    }
    written.extend(local_tables(study, model, root, md)?);
    Ok(written)
}

/// `local_t.parquet`: AD derivatives of the recorded kept outputs along the trajectory at
/// the base point, when the study asks for the local analysis.
pub(super) fn local_tables(
    study: &Study,
    model: &dyn Model,
    root: &Path,
    md: &[(String, String)],
) -> Result<Vec<String>, Fail> {
    if study.analyses.local.is_none() {
        return Ok(Vec::new());
    }
    match timeline::local_along(study, model) {
        None => Ok(Vec::new()),
        Some(Err(e)) => Err(Fail(
            2,
            format!(
                "error: {}: the base point cannot be evaluated along its trajectory: {e}",
                study.file.display()
            ),
        )),
        Some(Ok(rows)) => {
            output::timeline::write_time_derivatives(&root.join("local_t.parquet"), &rows, md)?;
            Ok(vec!["local_t.parquet".to_string()])
        }
    }
}
