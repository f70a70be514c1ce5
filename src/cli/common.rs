//! Pieces the commands share: the `Fail` error with its exit code, loading a study, the
//! progress bar, the host name and the run log.

use grouser::runner::Observer;
use grouser::study::{self, Study, StudyError};
use indicatif::{ProgressBar, ProgressStyle};
use std::io::Write as _;
use std::path::Path;

/// An error with its exit code.
pub(super) struct Fail(pub(super) u8, pub(super) String);

impl From<std::io::Error> for Fail {
    fn from(e: std::io::Error) -> Self {
        Fail(1, format!("error: {e}"))
    }
}

pub(super) fn load(path: &Path) -> Result<Study, Fail> {
    study::load(path).map_err(|e| match e {
        StudyError::Read { .. } => Fail(2, format!("error: {e}")),
        StudyError::Invalid(d) => Fail(2, d.to_string()),
    })
}

/// The indicatif progress bar, as a runner observer.
pub(super) struct Bar(ProgressBar);

impl Observer for Bar {
    fn start(&self, total: u64, done: u64) {
        self.0.set_length(total);
        self.0.set_position(done);
        self.0.reset_eta();
    }
    fn advance(&self, rows: u64) {
        self.0.inc(rows);
    }
    fn finish(&self) {
        self.0.finish_and_clear();
    }
}

pub(super) fn bar() -> Bar {
    let pb = ProgressBar::new(0);
    pb.set_style(
        ProgressStyle::with_template(
            "{spinner} [{elapsed_precise}] {wide_bar} {pos}/{len} samples ({per_sec}, ETA {eta})",
        )
        .expect("valid progress template"),
    );
    Bar(pb)
}

pub(super) fn hostname() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .map(|h| h.trim().to_string())
        .unwrap_or_else(|_| "unknown".into())
}

pub(super) fn append_run_log(dir: &Path, line: &str) -> std::io::Result<()> {
    let mut f = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(dir.join("run.log"))?;
    writeln!(f, "{line}")
}
