//! `grouser sample`: write a study's design as Parquet, for an external model to evaluate.

use super::common::{Fail, load};
use grouser::output;
use grouser::runner;
use std::path::{Path, PathBuf};

pub(super) fn cmd_sample(path: &Path, out: Option<PathBuf>) -> Result<u8, Fail> {
    let study = load(path)?;
    let model = study.model.build();
    let design = study
        .design
        .build(study.inputs.len(), study.seed)
        .map_err(|e| Fail(2, format!("error: {}: {e}", path.display())))?;
    let file = out.unwrap_or_else(|| study.output.join("design.parquet"));
    if let Some(dir) = file.parent() {
        std::fs::create_dir_all(dir)?;
    }
    let ch = runner::sample_chunk(&study, design.as_ref(), 0, 0..design.len());
    output::write_design(&file, &study, model.as_ref(), &ch)?;
    eprintln!(
        "wrote {} ({} rows, {} design, {} varied inputs)",
        file.display(),
        design.len(),
        study.design.kind(),
        study.inputs.len()
    );
    Ok(0)
}
