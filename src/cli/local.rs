//! `grouser local`: local sensitivity at the study's base point, as ranked tables and
//! `local.parquet`.

use super::common::{Fail, check_out, load, lock_folder};
use grouser::analysis::local::{LocalResult, local_analysis};
use grouser::model::Model;
use grouser::output;
use grouser::study::Study;
use std::path::{Path, PathBuf};

pub(super) fn cmd_local(path: &Path, out: Option<PathBuf>) -> Result<u8, Fail> {
    let study = load(path)?;
    super::common::refuse_external(&study, path, "local")?;
    let model = study.model.build();
    let opts = study.analyses.local.clone().unwrap_or_default();
    let r = local_analysis(
        model.as_ref(),
        &study.base_point(),
        &study.base.uncertainty,
        &opts,
    )
    .map_err(|e| {
        Fail::input(format!(
            "{}: the base point is invalid: {e}",
            path.display()
        ))
    })?;
    print_tables(&study, model.as_ref(), &r);
    let root = out.unwrap_or_else(|| study.output.clone());
    check_out(&root, "the output folder")?;
    let _lock = lock_folder(&root)?;
    let md = output::study_metadata_with_text(&study, model.as_ref(), 0);
    output::tables::write_local(&root.join("local.parquet"), model.as_ref(), &r, md.clone())?;
    for f in super::timeline::local_tables(&study, model.as_ref(), &root, &md)? {
        println!("wrote {}", root.join(f).display());
    }
    println!(
        "wrote {} ({} rows, {} model evaluations)",
        root.join("local.parquet").display(),
        r.rows.len(),
        r.evaluations
    );
    Ok(0)
}

/// At most this many local tables are printed when the study names no Eq. 17 output.
const PRINTED_TABLES: usize = 3;

/// The local tables on stdout: those of the outputs with the Eq. 17 loop, or (when the
/// study names none) of the first kept outputs, with a line naming the others and where
/// they are.
pub(super) fn print_tables(study: &Study, model: &dyn Model, r: &LocalResult) {
    let opts = study.analyses.local.clone().unwrap_or_default();
    let eq17: Vec<usize> = study
        .outputs
        .iter()
        .copied()
        .filter(|j| opts.eq17_outputs.contains(j))
        .collect();
    let shown: Vec<usize> = if eq17.is_empty() {
        study.outputs.iter().copied().take(PRINTED_TABLES).collect()
    } else {
        eq17
    };
    for &j in &shown {
        println!("{}", output::tables::render_local(model, r, j));
    }
    let rest: Vec<&str> = study
        .outputs
        .iter()
        .filter(|j| !shown.contains(j))
        .map(|&j| model.outputs()[j].key)
        .collect();
    if !rest.is_empty() {
        super::common::say(&format!(
            "(the tables of {} are in local.parquet)",
            rest.join(", ")
        ));
    }
}
