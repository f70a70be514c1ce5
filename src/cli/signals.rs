//! SIGINT and SIGTERM: a thread (signal-hook) waits for them; on one it removes the
//! temporary files this process has open, releases its folder locks, prints one line
//! (how many chunks are committed and the command that resumes) and exits 130 or 143.
//! Committed chunks are never touched: a commit is a rename, so an interrupted run
//! resumes exactly like a killed one.

use super::exit;
use grouser::output::{checkpoint, files, lock};
use signal_hook::consts::{SIGINT, SIGTERM};
use signal_hook::iterator::Signals;
use std::io::IsTerminal;
use std::ops::Range;
use std::path::PathBuf;
use std::sync::Mutex;

/// What an interrupted run reports.
pub(super) struct RunProgress {
    pub chunk_dir: PathBuf,
    pub chunks: Range<u64>,
    pub resume: String,
    /// Said after the count (the checkpoint policy of the run), or empty.
    pub note: String,
}

static PROGRESS: Mutex<Option<RunProgress>> = Mutex::new(None);

/// Tell the handler about the run in progress (`None`: no run, e.g. a merge).
pub(super) fn set_progress(p: Option<RunProgress>) {
    *PROGRESS.lock().unwrap_or_else(|e| e.into_inner()) = p;
}

/// Start the thread that handles SIGINT and SIGTERM. Without it (the signals cannot be
/// registered) the default action applies: the process ends at once, as on SIGKILL.
pub(super) fn install() {
    let Ok(mut signals) = Signals::new([SIGINT, SIGTERM]) else {
        return;
    };
    let _ = std::thread::Builder::new()
        .name("signals".into())
        .spawn(move || {
            if let Some(sig) = signals.forever().next() {
                on_signal(sig);
            }
        });
}

fn on_signal(sig: i32) -> ! {
    let (name, code) = if sig == SIGINT {
        ("SIGINT", exit::SIGINT)
    } else {
        ("SIGTERM", exit::SIGTERM)
    };
    // Held until exit: no new temporary file can be created after the clean-up.
    let (_removed, _guard) = files::remove_live_temp_files();
    lock::release_all_on_exit();
    let line = match &*PROGRESS.lock().unwrap_or_else(|e| e.into_inner()) {
        Some(p) => {
            let done = checkpoint::chunk_indices(&p.chunk_dir)
                .map(|s| s.range(p.chunks.clone()).count())
                .unwrap_or(0);
            format!(
                "interrupted by {name}: {done} of {} chunks committed in {}{}; resume with: {}",
                p.chunks.end - p.chunks.start,
                p.chunk_dir.display(),
                p.note,
                p.resume
            )
        }
        None => format!("interrupted by {name}: stopped before finishing; temporary files removed"),
    };
    // Clear a progress bar's line first when stderr is a terminal.
    let clear = if std::io::stderr().is_terminal() {
        "\r\x1b[2K"
    } else {
        ""
    };
    eprintln!("{clear}{line}");
    std::process::exit(code.into())
}
