//! `grouser sample`: write a study's design, for an external model to evaluate: Parquet
//! (with the study in its metadata), CSV or NumPy `.npy`, by the file's extension.

use super::common::{Fail, load, lock_folder};
use grouser::output;
use grouser::output::files;
use grouser::runner;
use grouser::tables::Format;
use std::path::{Path, PathBuf};

pub(super) fn cmd_sample(path: &Path, out: Option<PathBuf>) -> Result<u8, Fail> {
    let study = load(path)?;
    let model = study.model.build();
    let file = out.unwrap_or_else(|| study.output.join("design.parquet"));
    if file.as_os_str().is_empty() {
        return Err(Fail::input(
            "--out is empty: name the design file, e.g. --out design.parquet",
        ));
    }
    let format = Format::of(&file).map_err(|e| Fail::input(format!("--out {e}")))?;
    let design = study
        .build_design()
        .map_err(|e| Fail::input(format!("{}: {e}", path.display())))?;
    if design.is_empty() {
        return Err(Fail::input(format!(
            "{}: the {} design has no rows to sample: give a [design] with rows (monte-carlo, sobol, saltelli, grid, ...)",
            path.display(),
            study.design.kind()
        )));
    }
    let dir = match file.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => std::path::PathBuf::from("."),
    };
    files::create_dir_all(&dir)?;
    let _lock = lock_folder(&dir)?;
    // The whole design is held in memory (one row per sample): check it fits first.
    let cols = study.registry.len() as u64 + 4;
    super::common::check_memory(design.len(), cols, "the design of `grouser sample`")
        .map_err(Fail::input)?;
    let ch = runner::sample_chunk(&study, design.as_ref(), 0, 0..design.len());
    output::write_design(&file, &study, model.as_ref(), &ch)?;
    let columns = match format {
        Format::Npy => format!(
            "columns: {}",
            study
                .registry
                .specs
                .iter()
                .map(|p| p.column())
                .collect::<Vec<_>>()
                .join(", ")
        ),
        _ => "columns: sample, block, the parameters, status, reason".to_string(),
    };
    println!(
        "wrote {} ({} rows, {} design, {} varied inputs; {columns})",
        file.display(),
        design.len(),
        study.design.kind(),
        study.inputs.len()
    );
    Ok(0)
}
