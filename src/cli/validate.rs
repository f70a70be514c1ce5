//! `grouser validate`: check study files without running them.

use super::common::{Fail, load};
use std::path::PathBuf;

pub(super) fn cmd_validate(studies: &[PathBuf]) -> Result<u8, Fail> {
    if studies.is_empty() {
        return Err(Fail(
            2,
            "error: no study files given: grouser validate STUDY... (e.g. grouser validate studies/*.toml)".into(),
        ));
    }
    let mut bad = false;
    for p in studies {
        match load(p) {
            Ok(s) => {
                let model = s.model.build();
                let d = s.build_design().map(|d| d.len()).unwrap_or(0);
                println!(
                    "{}: ok ({} model, {} design, {} varied, {} derived, {d} rows)",
                    p.display(),
                    model.name(),
                    s.design.kind(),
                    s.inputs.len(),
                    s.derived.len()
                );
            }
            Err(Fail(_, msg)) => {
                eprintln!("{msg}");
                bad = true;
            }
        }
    }
    Ok(if bad { 2 } else { 0 })
}
