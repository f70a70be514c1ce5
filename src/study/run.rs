//! The `[run]` section: run-time settings that do not change results (`RunSpec`).

use super::diag::{Source, Table};

/// The most rows in one chunk: a chunk is held in memory while it is evaluated and is
/// the unit of checkpoints, so larger chunks only lose more work when a run is killed.
pub const MAX_CHUNK: u64 = 1 << 20;

/// Run-time settings that do not change results.
#[derive(Debug, Clone, PartialEq)]
pub struct RunSpec {
    /// Rows per chunk (the unit of parallel work and of checkpoints). Results do not depend
    /// on it.
    pub chunk: u64,
    /// Times at which each sample's trajectory is recorded (empty: none).
    pub trajectory_times: Vec<f64>,
    /// Let sampled values leave the parameter's domain (sweeps across a boundary, such as
    /// the paper's Fig. 3): such rows are recorded as invalid instead of rejecting the study.
    pub allow_outside_domain: bool,
}

/// `allow_outside_domain` under `[run]`, read ahead of the other sections (the `[vary]`
/// checks depend on it) without diagnostics: `[run]` reports its own problems.
pub(super) fn allow_outside_domain(top: &Table<'_, '_>) -> bool {
    top.table
        .get("run")
        .and_then(|r| match r.get_ref() {
            toml::de::DeValue::Table(t) => t
                .get("allow_outside_domain")
                .map(|v| matches!(v.get_ref(), toml::de::DeValue::Boolean(true))),
            _ => None,
        })
        .unwrap_or(false)
}

/// Parse `[run]`.
pub(super) fn parse(src: &mut Source<'_>, top: &mut Table<'_, '_>, allow_outside: bool) -> RunSpec {
    let mut run = RunSpec {
        chunk: 4096,
        trajectory_times: Vec::new(),
        allow_outside_domain: allow_outside,
    };
    if let Some(mut t) = top.table(src, "run") {
        if let Some((c, span)) = t.unsigned(src, "chunk") {
            if c == 0 || c > MAX_CHUNK {
                src.error(
                    span,
                    "run.chunk",
                    format!("chunk must be between 1 and {MAX_CHUNK} rows, got {c}"),
                    "use e.g. chunk = 4096",
                );
            } else {
                run.chunk = c;
            }
        }
        if let Some(times) = t.numbers(src, "trajectory_times") {
            for (v, span) in &times {
                if *v < 0.0 {
                    src.error(
                        span.clone(),
                        "run.trajectory_times",
                        format!("times must be >= 0 s, got {v}"),
                        "give times in seconds from the start",
                    );
                }
            }
            run.trajectory_times = times.into_iter().map(|v| v.0).collect();
        }
        let _ = t.boolean(src, "allow_outside_domain");
        t.finish(src, &["chunk", "trajectory_times", "allow_outside_domain"]);
    }
    run
}
