//! `grouser local`: local sensitivity at the study's base point, as ranked tables and
//! `local.parquet`.

use super::common::{Fail, check_out, load, lock_folder};
use grouser::analysis::local::local_analysis;
use grouser::output;
use std::path::{Path, PathBuf};

pub(super) fn cmd_local(path: &Path, out: Option<PathBuf>) -> Result<u8, Fail> {
    let study = load(path)?;
    let model = study.model.build();
    let opts = study.analyses.local.clone().unwrap_or_default();
    let r = local_analysis(
        model.as_ref(),
        &study.base.values,
        &study.base.uncertainty,
        &opts,
    )
    .map_err(|e| {
        Fail::input(format!(
            "{}: the base point is invalid: {e}",
            path.display()
        ))
    })?;
    for &j in &study.outputs {
        if opts.eq17_outputs.contains(&j) || study.outputs.len() <= 3 {
            println!("{}", output::tables::render_local(model.as_ref(), &r, j));
        }
    }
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
