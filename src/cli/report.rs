//! `grouser report RUN_DIR`: the figures of a run directory as `RUN_DIR/report.html` and
//! `RUN_DIR/figures/*.svg` (see `grouser::report`); also called by `grouser run --report`.

use super::common::Fail;
use grouser::report::{self, ReportError};
use std::path::Path;

/// Write the report of `dir`; prints what was written on stdout.
pub(super) fn cmd_report(dir: &Path) -> Result<u8, Fail> {
    let r = report::write(dir).map_err(|e| match e {
        ReportError::NotADirectory(_) | ReportError::NoTables(_) | ReportError::NoMetadata(_) => {
            Fail(2, format!("error: {e}"))
        }
        ReportError::Io(_) | ReportError::Draw(_) => Fail(1, format!("error: {e}")),
    })?;
    for n in &r.notes {
        eprintln!("note: {n}");
    }
    super::common::say(&format!(
        "wrote {} ({} figures from {}; SVG files in {})",
        dir.join("report.html").display(),
        r.figures.len(),
        r.tables.join(", "),
        dir.join("figures").display()
    ));
    Ok(0)
}
