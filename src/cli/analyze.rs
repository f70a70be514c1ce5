//! `grouser analyze`: run a study's analyses on outputs produced by an external model.

use super::common::{Fail, check_memory, check_out, load, lock_folder};
use super::exit;
use grouser::output;
use grouser::runner;
use std::path::{Path, PathBuf};

pub(super) fn cmd_analyze(
    path: &Path,
    outputs: &Path,
    design_file: Option<PathBuf>,
    out: Option<PathBuf>,
) -> Result<u8, Fail> {
    let study = load(path)?;
    let model = study.model.build();
    let design = study
        .design
        .build(study.inputs.len(), study.seed)
        .map_err(|e| Fail::input(format!("{}: {e}", path.display())))?;
    if let Some(df) = design_file {
        let md = output::read_metadata(&df).map_err(|e| Fail::input(format!("--design: {e}")))?;
        let hash = md
            .iter()
            .find(|(k, _)| k == "grouser.study_hash")
            .map(|(_, v)| v.clone())
            .unwrap_or_default();
        if hash != study.hash {
            return Err(Fail::input(format!(
                "{} was not written by `grouser sample {}` (study hash differs): regenerate the design",
                df.display(),
                path.display()
            )));
        }
    }
    let rows = design.len() as usize;
    let cols = (study.registry.len() + 8) as u64;
    check_memory(design.len(), cols, "the analyses").map_err(Fail::input)?;
    let (names, cols) = output::global::read_external_outputs(outputs, rows)
        .map_err(|e| Fail::input(format!("--outputs: {e}")))?;
    // Inputs are regenerated from the study (deterministic), not trusted from a file.
    let ch = runner::sample_chunk(&study, design.as_ref(), 0, 0..design.len());
    let inputs: Vec<Vec<f64>> = study
        .inputs
        .iter()
        .map(|i| ch.params[i.param].clone())
        .collect();
    let valid: Vec<bool> = (0..rows)
        .map(|r| ch.status[r] == runner::STATUS_OK && cols.iter().all(|c| c[r].is_finite()))
        .collect();
    let ev = grouser::runner::analyze::Evaluated {
        inputs,
        outputs: cols,
        valid,
    };
    let usable = ev.valid.iter().filter(|v| **v).count();
    if usable == 0 {
        return Err(Fail(
            exit::FAILED_SAMPLES,
            format!(
                "error: {}: no row has finite values in every output column (and a valid design row): nothing could be analysed",
                outputs.display()
            ),
        ));
    }
    let res = grouser::runner::analyze::analyze(&study, None, &names, &ev, None);
    for w in &res.warnings {
        eprintln!("warning: {w}");
    }
    let dir = out.unwrap_or_else(|| study.output.clone());
    check_out(&dir, "the output folder")?;
    let _lock = lock_folder(&dir)?;
    let md = output::study_metadata(&study, model.as_ref(), rows as u64);
    let files = output::global::write_global(&dir, &res, &md)?;
    let mut tabled: Vec<&str> = Vec::new();
    for n in &names {
        let t = output::summary::rankings(&res, n, n);
        if !t.is_empty() {
            println!("{t}");
            tabled.push(n);
        }
    }
    print!("{}", output::summary::verdicts(&res.verdicts, &tabled));
    println!(
        "analysed {} outputs of {rows} rows; wrote {} in {}",
        names.len(),
        files.join(", "),
        dir.display()
    );
    if files.is_empty() {
        eprintln!("error: no analysis produced a result: nothing was written");
        return Ok(exit::FAILED_SAMPLES);
    }
    Ok(exit::OK)
}
