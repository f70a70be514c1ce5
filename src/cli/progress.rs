//! Progress on stderr: an indicatif bar (evaluation) and spinner (analysis phases) on a
//! terminal; when stderr is not a terminal (Slurm logs, CI), one plain line every
//! `GROUSER_PROGRESS_SECS` seconds (default 30) with rows done, rate and ETA, one line per
//! analysis phase, and, while a phase lasts longer than that, a line every interval saying
//! it still runs (a thread named `progress`). Results go to stdout, never here.

use grouser::runner::Observer;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::io::IsTerminal as _;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{self, RecvTimeoutError};
use std::sync::{Arc, Mutex};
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

/// `1 h 02 min`, `3 min 05 s`, `12.3 s`, `0.04 s` (two decimals under a second, so that
/// a short phase does not read `0.0 s`).
pub(super) fn duration(secs: f64) -> String {
    if !secs.is_finite() || secs < 0.0 {
        return "-".into();
    }
    let s = secs.round() as u64;
    if secs < 0.995 {
        format!("{secs:.2} s")
    } else if secs < 60.0 {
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

/// The current analysis phase and when it began (None while rows are evaluated).
type Phase = Arc<Mutex<Option<(String, Instant)>>>;

struct Plain {
    every: Duration,
    phase: Phase,
    /// Dropped with the progress: the heartbeat thread then ends.
    _stop: mpsc::Sender<()>,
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
            plain: (!tty).then(|| {
                let every = interval();
                let phase: Phase = Arc::new(Mutex::new(None));
                let (stop, stopped) = mpsc::channel::<()>();
                // Without the thread (it cannot be created) the phase lines still come.
                let _ = heartbeat(every, now, Arc::clone(&phase), stopped, |l| {
                    eprintln!("{l}")
                });
                Plain {
                    every,
                    phase,
                    _stop: stop,
                    start: Mutex::new(now),
                    last: Mutex::new(now),
                    done: AtomicU64::new(0),
                    resumed: AtomicU64::new(0),
                    total: AtomicU64::new(0),
                }
            }),
            started: now,
        }
    }

    /// Announce an analysis phase: a spinner message on a terminal, a line otherwise.
    pub(super) fn phase(&self, what: &str) {
        let t = self.started.elapsed().as_secs_f64();
        if let Some(p) = &self.plain {
            eprintln!("progress: [{}] {what}", duration(t));
            *p.phase.lock().unwrap_or_else(|e| e.into_inner()) =
                Some((what.to_string(), Instant::now()));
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

    /// Clear the spinner (before results are printed); the phase is over.
    pub(super) fn done(&self) {
        self.bar.finish_and_clear();
        if let Some(p) = &self.plain {
            *p.phase.lock().unwrap_or_else(|e| e.into_inner()) = None;
        }
    }
}

/// Plain mode: every `every`, while an analysis phase has run for at least that long, one
/// line saying it still runs (a long Sobol' or PCE phase is otherwise silent in a Slurm
/// log). The thread ends when the progress is dropped (its sender with it).
fn heartbeat(
    every: Duration,
    started: Instant,
    phase: Phase,
    stopped: mpsc::Receiver<()>,
    mut say: impl FnMut(String) + Send + 'static,
) -> std::io::Result<std::thread::JoinHandle<()>> {
    // At most 10 lines a second, whatever the interval asked for.
    let every = every.max(Duration::from_millis(100));
    let beat = move || {
        while let Err(RecvTimeoutError::Timeout) = stopped.recv_timeout(every) {
            let current = phase.lock().unwrap_or_else(|e| e.into_inner()).clone();
            if let Some((what, since)) = current
                && since.elapsed() >= every
            {
                say(format!(
                    "progress: [{}] still running: {what} ({} in this phase)",
                    duration(started.elapsed().as_secs_f64()),
                    duration(since.elapsed().as_secs_f64())
                ));
            }
        }
    };
    std::thread::Builder::new()
        .name("progress".into())
        .spawn(beat)
}

impl Observer for Progress {
    fn start(&self, total: u64, done: u64) {
        self.bar.set_length(total);
        self.bar.set_position(done);
        self.bar.reset_eta();
        if let Some(p) = &self.plain {
            *p.phase.lock().unwrap_or_else(|e| e.into_inner()) = None; // rows report themselves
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
        assert_eq!(duration(0.041), "0.04 s");
        assert_eq!(duration(0.994), "0.99 s");
        assert_eq!(duration(0.996), "1.0 s");
        assert_eq!(duration(185.0), "3 min 05 s");
        assert_eq!(duration(3725.0), "1 h 02 min");
        assert_eq!(rate(15234.0), "15.2k/s");
        assert_eq!(rate(193828.0), "194k/s");
        assert_eq!(rate(4.3e6), "4.30M/s");
        assert_eq!(rate(12.0), "12.0/s");
        assert_eq!(rate(0.0), "-");
    }

    /// A phase that outlasts the interval gets "still running" lines, one per interval; no
    /// phase, no line; the thread ends when the progress (the sender) is dropped.
    #[test]
    fn a_long_phase_says_it_still_runs() {
        let phase: Phase = Arc::new(Mutex::new(None));
        let (stop, stopped) = mpsc::channel::<()>();
        let (tx, lines) = mpsc::channel::<String>();
        let t0 = Instant::now();
        let h = heartbeat(
            Duration::from_millis(1), // raised to the 100 ms floor
            t0,
            Arc::clone(&phase),
            stopped,
            move |l| {
                let _ = tx.send(l);
            },
        )
        .unwrap();
        *phase.lock().unwrap() = Some(("global analyses".into(), t0));
        let first = lines.recv_timeout(Duration::from_secs(5)).unwrap();
        assert!(
            first.starts_with("progress: [")
                && first.contains("] still running: global analyses (")
                && first.ends_with(" in this phase)"),
            "{first}"
        );
        let second = lines.recv_timeout(Duration::from_secs(5)).unwrap();
        assert!(second.contains("still running: global analyses"));
        *phase.lock().unwrap() = None;
        while lines.recv_timeout(Duration::from_millis(50)).is_ok() {} // one may be in flight
        assert!(lines.recv_timeout(Duration::from_millis(300)).is_err());
        drop(stop);
        h.join().unwrap();
    }
}
