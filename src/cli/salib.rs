//! `grouser salib import | export`: SALib ProblemSpecs (JSON) to study files and back.

use super::common::{Fail, load};
use grouser::output::write_bytes_atomic;
use grouser::study::salib::{ImportOptions, export_problem, import_problem};
use std::path::{Path, PathBuf};

/// Write `text` to `out` (refusing to replace a file), or print it.
fn emit(text: &str, out: Option<PathBuf>, what: &str) -> Result<(), Fail> {
    match out {
        None => print!("{text}"),
        Some(p) => {
            if p.exists() {
                return Err(Fail::input(format!(
                    "{} exists: choose another --out, or remove it first",
                    p.display()
                )));
            }
            write_bytes_atomic(&p, text.as_bytes())?;
            eprintln!("wrote {what} {}", p.display());
        }
    }
    Ok(())
}

pub(super) fn cmd_import(
    problem: &Path,
    out: Option<PathBuf>,
    n: u64,
    second_order: bool,
    seed: u64,
) -> Result<u8, Fail> {
    let json = grouser::study::read_text(problem, grouser::study::MAX_STUDY_BYTES)
        .map_err(|e| Fail::input(format!("cannot read {}: {e}", problem.display())))?;
    let name = out
        .as_deref()
        .unwrap_or(problem)
        .file_stem()
        .map(|s| s.to_string_lossy().to_string())
        .unwrap_or_else(|| "salib".into());
    let text = import_problem(
        &json,
        &ImportOptions {
            name,
            n,
            second_order,
            seed,
            source: problem.display().to_string(),
        },
    )
    .map_err(|e| Fail::input(format!("{}: {e}", problem.display())))?;
    // The study must be valid as written (names that are no keys, bounds out of order...).
    let at = out
        .clone()
        .unwrap_or_else(|| PathBuf::from("imported.toml"));
    if let Err(d) = grouser::study::parse(&at, &text) {
        return Err(Fail::input(format!(
            "{}: the ProblemSpec does not make a valid study:\n{}",
            problem.display(),
            grouser::study::diag::Diagnostics(d)
        )));
    }
    emit(&text, out, "the study")?;
    Ok(0)
}

pub(super) fn cmd_export(path: &Path, out: Option<PathBuf>) -> Result<u8, Fail> {
    let study = load(path)?;
    let json =
        export_problem(&study).map_err(|e| Fail::input(format!("{}: {e}", path.display())))?;
    emit(&json, out, "the SALib ProblemSpec")?;
    Ok(0)
}
