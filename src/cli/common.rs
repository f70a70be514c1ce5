//! Pieces the commands share: the `Fail` error with its exit code, loading a study, the
//! output folder's lock, the host name and the run log (progress is in `progress.rs`).

use super::exit;
use grouser::output::files;
use grouser::output::lock::{self, LockError, OutputLock};
use grouser::study::{self, Study, StudyError};
use std::io::Write as _;
use std::path::Path;

/// An error with its exit code.
pub(super) struct Fail(pub(super) u8, pub(super) String);

impl Fail {
    /// Bad input (exit 2): `msg` is printed after `error: `.
    pub(super) fn input(msg: impl std::fmt::Display) -> Fail {
        Fail(exit::INPUT, format!("error: {msg}"))
    }
    /// A run-time failure (exit 1).
    pub(super) fn runtime(msg: impl std::fmt::Display) -> Fail {
        Fail(exit::RUNTIME, format!("error: {msg}"))
    }
}

impl From<std::io::Error> for Fail {
    fn from(e: std::io::Error) -> Self {
        Fail::runtime(e)
    }
}

impl From<LockError> for Fail {
    fn from(e: LockError) -> Self {
        Fail::runtime(e)
    }
}

pub(super) fn load(path: &Path) -> Result<Study, Fail> {
    study::load(path).map_err(|e| match e {
        StudyError::Invalid(d) => Fail(exit::INPUT, d.to_string()),
        e => Fail::input(e),
    })
}

/// `run`, `local` and `calibrate` evaluate the model: refuse an external one (exit 2),
/// saying what to do instead.
pub(super) fn refuse_external(study: &Study, path: &Path, command: &str) -> Result<(), Fail> {
    if study.model.is_external() {
        return Err(Fail::input(format!(
            "{}: `grouser {command}` evaluates the model, and this study's model is external (evaluated outside grouser): write its design with `grouser sample {} --out design.csv` (or .parquet, .npy), evaluate it, then `grouser analyze {} --outputs outputs.csv`",
            path.display(),
            path.display(),
            path.display()
        )));
    }
    Ok(())
}

/// An output folder given on the command line or in a study must name a folder.
pub(super) fn check_out(dir: &Path, what: &str) -> Result<(), Fail> {
    if dir.as_os_str().is_empty() {
        return Err(Fail::input(format!(
            "{what} is empty: name an output folder, e.g. --out runs/mystudy"
        )));
    }
    if std::fs::metadata(dir).is_ok_and(|m| !m.is_dir()) {
        return Err(Fail::input(format!(
            "cannot use {} as {what}: it is a file, not a folder; choose another --out",
            dir.display()
        )));
    }
    Ok(())
}

/// Create `dir` if needed and take its lock (exit 1 naming the holder if another process
/// has it); temporary files a killed run left there are removed.
pub(super) fn lock_folder(dir: &Path) -> Result<OutputLock, Fail> {
    files::create_dir_all(dir)?;
    let command: Vec<String> = std::env::args().collect();
    let l = lock::acquire(dir, &command.join(" "))?;
    if let Some(old) = &l.stale {
        eprintln!(
            "note: {} had a stale lock ({old}, no longer running): taken over",
            dir.display()
        );
    }
    files::remove_stale_temp_files(dir)?;
    files::remove_stale_temp_files(&dir.join("chunks"))?;
    Ok(l)
}

pub(super) use grouser::output::lock::hostname;

/// Memory this machine has available now (`MemAvailable`), in bytes.
fn available_memory() -> Option<u64> {
    mem_available(&std::fs::read_to_string("/proc/meminfo").ok()?)
}

/// `MemAvailable` of a /proc/meminfo text, in bytes.
fn mem_available(text: &str) -> Option<u64> {
    let kb: u64 = text
        .lines()
        .find_map(|l| l.strip_prefix("MemAvailable:"))?
        .trim()
        .trim_end_matches("kB")
        .trim()
        .parse()
        .ok()?;
    Some(kb * 1024)
}

/// Before holding `rows` rows of `cols` 8-byte values in memory, check that they fit in
/// the memory available now; `Err` gives both figures and what to do.
pub(super) fn check_memory(rows: u64, cols: u64, what: &str) -> Result<(), String> {
    memory_fits(rows, cols, what, available_memory())
}

/// The decision of `check_memory` for `have` bytes available (None: unknown, no check).
fn memory_fits(rows: u64, cols: u64, what: &str, have: Option<u64>) -> Result<(), String> {
    let need = rows.saturating_mul(cols).saturating_mul(8);
    match have {
        Some(have) if need > have => Err(format!(
            "{what} needs about {:.1} GiB in memory ({rows} rows x {cols} values), but this machine has {:.1} GiB available: reduce n in [design]",
            need as f64 / (1u64 << 30) as f64,
            have as f64 / (1u64 << 30) as f64
        )),
        _ => Ok(()),
    }
}

/// Append a line to `DIR/run.log` (never through a symbolic link).
pub(super) fn append_run_log(dir: &Path, line: &str) -> std::io::Result<()> {
    let path = dir.join("run.log");
    let mut f = files::append_nofollow(&path)?;
    writeln!(f, "{line}").map_err(|e| files::io_kind_at("append to", &path, e))
}

/// Print `text` on stdout in lines of at most 100 columns: each of its lines broken at
/// spaces, continuation lines indented two spaces more than the line they continue.
pub(super) fn say(text: &str) {
    for line in text.lines() {
        let indent = line.len() - line.trim_start().len();
        for l in grouser::output::summary::wrap(line.trim_start(), indent, indent + 2) {
            println!("{l}");
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn memory_needs_beyond_what_is_available_are_refused_with_both_figures() {
        let meminfo =
            "MemTotal:       24000000 kB\nMemFree:  100 kB\nMemAvailable:    2097152 kB\n";
        let have = mem_available(meminfo);
        assert_eq!(have, Some(2 << 30));
        // 2^25 rows x 8 values x 8 B = 2 GiB fits exactly; one more row does not.
        assert!(memory_fits(1 << 25, 8, "the global analyses", have).is_ok());
        let e = memory_fits((1 << 25) + 1, 8, "the global analyses", have).unwrap_err();
        assert!(
            e.starts_with("the global analyses needs about 2.0 GiB in memory (33554433 rows x 8 values), but this machine has 2.0 GiB available: reduce n in [design]"),
            "{e}"
        );
        // Overflowing products saturate (refused), and an unknown amount is not checked.
        assert!(memory_fits(u64::MAX, u64::MAX, "x", have).is_err());
        assert!(memory_fits(u64::MAX, 8, "x", None).is_ok());
        assert_eq!(mem_available("MemTotal: 1 kB\n"), None);
        assert!(
            available_memory().is_some(),
            "/proc/meminfo has MemAvailable on Linux"
        );
    }
}
