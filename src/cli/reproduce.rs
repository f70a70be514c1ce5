//! `grouser reproduce`: the paper's Tables III-IV side by side, optionally as a Markdown
//! report.

use super::common::Fail;
use std::path::PathBuf;

pub(super) fn cmd_reproduce(write: Option<PathBuf>) -> Result<u8, Fail> {
    use grouser::analysis::reproduction;
    let r =
        reproduction::try_reproduce(&reproduction::DEFAULT_CALIBRATION).map_err(Fail::runtime)?;
    print!("{}", reproduction::render_terminal(&r));
    if let Some(path) = write {
        let text = reproduction::render_markdown(&r);
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            grouser::output::files::create_dir_all(dir)?;
        }
        grouser::output::files::write_bytes_atomic(&path, text.as_bytes())?;
        println!("wrote {}", path.display());
    }
    Ok(0)
}
