//! `grouser reproduce`: the paper's Tables III-IV side by side, optionally as a Markdown
//! report.

use super::common::Fail;
use std::path::PathBuf;

pub(super) fn cmd_reproduce(write: Option<PathBuf>) -> Result<u8, Fail> {
    use grouser::analysis::reproduction;
    let r = reproduction::try_reproduce(&reproduction::DEFAULT_CALIBRATION)
        .map_err(|e| Fail(1, format!("error: {e}")))?;
    print!("{}", reproduction::render_terminal(&r));
    if let Some(path) = write {
        let text = reproduction::render_markdown(&r);
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir)?;
        }
        std::fs::write(&path, text)?;
        eprintln!("wrote {}", path.display());
    }
    Ok(0)
}
