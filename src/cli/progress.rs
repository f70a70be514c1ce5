//! Progress on stderr: an indicatif bar (evaluation) and spinner (analysis phases) on a
//! terminal; when stderr is not a terminal (Slurm logs, CI), one plain line every
//! `GROUSER_PROGRESS_SECS` seconds (default 30) with rows done, rate and ETA, and one line
//! per analysis phase. Results go to stdout, never here.

use grouser::runner::Observer;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::io::IsTerminal as _;
use std::sync::Mutex;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

/// The plain-line interval: `GROUSER_PROGRESS_SECS` (seconds, > 0), default 30.
fn interval() -> Duration {
    std::env::var("GROUSER_PROGRESS_SECS")
        .ok()
        .and_then(|v| v.trim().parse::<f64>().ok())
        .filter(|s| *s > 0.0 && s.is_finite())
        .map(Duration::from_secs_f64)
        .unwrap_or(Duration::from_secs(30))
}

/// `1 h 02 min`, `3 min 05 s`, `12.3 s`.
pub(super) fn duration(secs: f64) -> String {
    if !secs.is_finite() || secs < 0.0 {
        return "-".into();
    }
    let s = secs.round() as u64;
    if secs < 60.0 {
        format!("{secs:.1} s")
    } else if s < 3600 {
        format!("{} min {:02} s", s / 60, s % 60)
    } else {
        format!("{} h {:02} min", s / 3600, (s % 3600) / 60)
    }
}

/// A rate with three significant digits and a k/M suffix: `15.2k/s`, `193/s`.
pub(super) fn rate(per_s: f64) -> String {
    if !per_s.is_finite() || per_s <= 0.0 {
        return "-".into();
    }
    let (v, suffix) = if per_s >= 1e6 {
        (per_s / 1e6, "M")
    } else if per_s >= 1e3 {
        (per_s / 1e3, "k")
    } else {
        (per_s, "")
    };
    let digits = if v >= 100.0 {
        0
    } else if v >= 10.0 {
        1
    } else {
        2
    };
    format!("{v:.digits$}{suffix}/s")
}

struct Plain {
    every: Duration,
    start: Mutex<Instant>,
    last: Mutex<Instant>,
    done: AtomicU64,
    resumed: AtomicU64,
    total: AtomicU64,
}

/// Progress of one command.
pub(super) struct Progress {
    bar: ProgressBar,
    plain: Option<Plain>,
    started: Instant,
}

impl Progress {
    /// The evaluation bar, or plain lines when stderr is not a terminal.
    pub(super) fn new() -> Progress {
        let tty = std::io::stderr().is_terminal();
        let bar = ProgressBar::with_draw_target(
            Some(0),
            if tty {
                ProgressDrawTarget::stderr()
            } else {
                ProgressDrawTarget::hidden()
            },
        );
        bar.set_style(
            ProgressStyle::with_template(
                "{spinner} [{elapsed_precise}] {wide_bar} {pos}/{len} samples ({per_sec}, ETA {eta})",
            )
            .expect("valid progress template"),
        );
        let now = Instant::now();
        Progress {
            bar,
            plain: (!tty).then(|| Plain {
                every: interval(),
                start: Mutex::new(now),
                last: Mutex::new(now),
                done: AtomicU64::new(0),
                resumed: AtomicU64::new(0),
                total: AtomicU64::new(0),
            }),
            started: now,
        }
    }

    /// Announce an analysis phase: a spinner message on a terminal, a line otherwise.
    pub(super) fn phase(&self, what: &str) {
        let t = self.started.elapsed().as_secs_f64();
        if self.plain.is_some() {
            eprintln!("progress: [{}] {what}", duration(t));
        } else {
            if self.bar.is_finished() || self.bar.length() == Some(0) {
                self.bar.reset();
                self.bar.set_style(
                    ProgressStyle::with_template("{spinner} [{elapsed_precise}] {msg}")
                        .expect("valid spinner template"),
                );
                self.bar.enable_steady_tick(Duration::from_millis(200));
            }
            self.bar.set_message(what.to_string());
        }
    }

    /// Clear the spinner (before results are printed).
    pub(super) fn done(&self) {
        self.bar.finish_and_clear();
    }
}

impl Observer for Progress {
    fn start(&self, total: u64, done: u64) {
        self.bar.set_length(total);
        self.bar.set_position(done);
        self.bar.reset_eta();
        if let Some(p) = &self.plain {
            p.total.store(total, Ordering::Relaxed);
            p.done.store(done, Ordering::Relaxed);
            p.resumed.store(done, Ordering::Relaxed);
            let now = Instant::now();
            *p.start.lock().unwrap_or_else(|e| e.into_inner()) = now;
            *p.last.lock().unwrap_or_else(|e| e.into_inner()) = now;
            if total == 0 {
                return; // a local design: no rows to evaluate, the phases say what runs
            }
            eprintln!(
                "progress: evaluating {} of {total} rows ({done} done by an earlier run); a line every {}",
                total - done.min(total),
                duration(p.every.as_secs_f64())
            );
        }
    }

    fn advance(&self, rows: u64) {
        self.bar.inc(rows);
        let Some(p) = &self.plain else {
            return;
        };
        let done = p.done.fetch_add(rows, Ordering::Relaxed) + rows;
        let now = Instant::now();
        let mut last = p.last.lock().unwrap_or_else(|e| e.into_inner());
        if now.duration_since(*last) < p.every {
            return;
        }
        *last = now;
        drop(last);
        let total = p.total.load(Ordering::Relaxed).max(1);
        let start = *p.start.lock().unwrap_or_else(|e| e.into_inner());
        let secs = now.duration_since(start).as_secs_f64();
        let fresh = done.saturating_sub(p.resumed.load(Ordering::Relaxed));
        let per_s = fresh as f64 / secs.max(1e-9);
        let eta = (total.saturating_sub(done)) as f64 / per_s;
        eprintln!(
            "progress: {done}/{total} rows ({:.1} %), {}, ETA {}",
            100.0 * done as f64 / total as f64,
            rate(per_s),
            duration(eta)
        );
    }

    fn finish(&self) {
        self.bar.finish_and_clear();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn durations_and_rates_read_plainly() {
        assert_eq!(duration(12.34), "12.3 s");
        assert_eq!(duration(185.0), "3 min 05 s");
        assert_eq!(duration(3725.0), "1 h 02 min");
        assert_eq!(rate(15234.0), "15.2k/s");
        assert_eq!(rate(193828.0), "194k/s");
        assert_eq!(rate(4.3e6), "4.30M/s");
        assert_eq!(rate(12.0), "12.0/s");
        assert_eq!(rate(0.0), "-");
    }
}
