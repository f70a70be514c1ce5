//! Deterministic fuzzing of study files: every file in `studies/`, `tests/studies/` and
//! `tests/bad_studies/` is mutated (byte flips, token deletions, duplicated, deleted and
//! swapped lines, splices of two studies, interesting numbers such as 0, -0, 1e308, NaN,
//! 2^32, 2^63, 2^64, hostile values and deep expressions); each mutant is validated
//! (`study::parse`, the model and the design, as `grouser validate` does) and, if it
//! validates, run in-process on a capped design (evaluation, chunk frames, the local
//! analysis, its Eq. 17 loop capped too, and the global analyses). No case may panic, abort or take longer than
//! `CASE_LIMIT`; a failing case is written to `target/fuzz-failures/` to reproduce it.
//!
//! The cases are the same on every run (seeded); `GROUSER_FUZZ_CASES` changes their
//! number (default 6000).

use grouser::runner::analyze::Evaluated;
use grouser::runner::{self, ChunkResult, ChunkStore, Plan, Silent};
use grouser::study::{self, DesignSpec, Study};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

const CASE_LIMIT: Duration = Duration::from_secs(10);

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn corpus() -> Vec<(PathBuf, String)> {
    let mut files = Vec::new();
    for dir in ["studies", "tests/studies", "tests/bad_studies"] {
        for e in std::fs::read_dir(root().join(dir)).unwrap() {
            let p = e.unwrap().path();
            if p.extension().is_some_and(|x| x == "toml") {
                let t = shorten_traverses(&std::fs::read_to_string(&p).unwrap());
                files.push((p, t));
            }
        }
    }
    files.sort();
    files
}

/// A rover study with its traverse shortened to 0.2 s before mutation: parsing evaluates
/// and differentiates the base point (a traverse per parameter), which for a 10 s traverse
/// costs ~0.6 s a case; the study paths, not long traverses, are what this test exercises
/// (the rover's physics is tested in tests/rover.rs). Mutations may still change t_end.
fn shorten_traverses(text: &str) -> String {
    if !text.contains("name = \"rover\"") {
        return text.to_string();
    }
    let mut out = String::with_capacity(text.len() + 16);
    let mut has_t_end = false;
    for line in text.lines() {
        if line.trim_start().starts_with("t_end") {
            out.push_str("t_end = 0.2");
            has_t_end = true;
        } else {
            out.push_str(line);
        }
        out.push('\n');
    }
    if !has_t_end {
        out = out.replacen("name = \"rover\"\n", "name = \"rover\"\nt_end = 0.2\n", 1);
    }
    out
}

const NUMBERS: &[&str] = &[
    "0",
    "-0",
    "-0.0",
    "1e308",
    "-1e308",
    "1e-308",
    "nan",
    "-nan",
    "inf",
    "-inf",
    "4294967296",
    "4294967295",
    "9223372036854775807",
    "9223372036854775808",
    "18446744073709551615",
    "18446744073709551616",
    "-1",
    "-5",
    "16.5",
    "1e12",
    "1000000000000",
    "100000000000000",
    "65537",
    "3",
    "1",
    "2",
];

const VALUES: &[&str] = &[
    "\"\"",
    "\"x\"",
    "[]",
    "{}",
    "true",
    "false",
    "1979-05-27T07:32:00Z",
    "[1, 2, 3]",
    "{ dist = \"uniform\", low = 0, high = 1 }",
    "\"../../../../dev/zero\"",
];

fn number_spans(text: &str) -> Vec<(usize, usize)> {
    let b = text.as_bytes();
    let mut out = Vec::new();
    let mut i = 0;
    while i < b.len() {
        let starts = b[i].is_ascii_digit() && (i == 0 || !b[i - 1].is_ascii_alphanumeric());
        if starts {
            let s = if i > 0 && b[i - 1] == b'-' { i - 1 } else { i };
            let mut j = i;
            while j < b.len() && (b[j].is_ascii_alphanumeric() || b[j] == b'.' || b[j] == b'_') {
                j += 1;
            }
            out.push((s, j));
            i = j;
        } else {
            i += 1;
        }
    }
    out
}

fn value_spans(text: &str) -> Vec<(usize, usize)> {
    // `key = VALUE` to the end of the line.
    let mut out = Vec::new();
    let mut off = 0;
    for line in text.split_inclusive('\n') {
        if let Some(eq) = line.find(" = ") {
            let end = line.trim_end().len();
            if eq + 3 < end {
                out.push((off + eq + 3, off + end));
            }
        }
        off += line.len();
    }
    out
}

fn replace(text: &str, (a, b): (usize, usize), with: &str) -> String {
    let mut s = String::with_capacity(text.len() + with.len());
    s.push_str(&text[..a]);
    s.push_str(with);
    s.push_str(&text[b..]);
    s
}

fn mutate_once(rng: &mut ChaCha8Rng, text: &str, other: &str) -> Vec<u8> {
    let lines: Vec<&str> = text.split_inclusive('\n').collect();
    let n = lines.len().max(1);
    match rng.random_range(0..11u32) {
        0 => {
            let mut b = text.as_bytes().to_vec();
            if !b.is_empty() {
                let rounds = [1, 1, 1, 1, 1, 1, 2, 2, 2, 3][rng.random_range(0..10)];
                for _ in 0..rounds {
                    let i = rng.random_range(0..b.len());
                    b[i] ^= 1 << rng.random_range(0..8);
                }
            }
            b
        }
        1 => {
            // Delete one token (a run of non-space characters).
            let toks: Vec<(usize, usize)> = {
                let mut v = Vec::new();
                let mut start = None;
                for (i, c) in text.char_indices() {
                    match (c.is_whitespace(), start) {
                        (false, None) => start = Some(i),
                        (true, Some(s)) => {
                            v.push((s, i));
                            start = None;
                        }
                        _ => {}
                    }
                }
                v
            };
            if toks.is_empty() {
                return text.as_bytes().to_vec();
            }
            let t = toks[rng.random_range(0..toks.len())];
            replace(text, t, "").into_bytes()
        }
        2 => {
            let i = rng.random_range(0..n);
            let mut v: Vec<&str> = lines.clone();
            if let Some(l) = lines.get(i) {
                v.insert(i, l);
            }
            v.concat().into_bytes()
        }
        3 => {
            let (i, j) = (rng.random_range(0..n), rng.random_range(0..n));
            let mut v = lines.clone();
            if i < v.len() && j < v.len() {
                v.swap(i, j);
            }
            v.concat().into_bytes()
        }
        4 => {
            let ol: Vec<&str> = other.split_inclusive('\n').collect();
            let a = rng.random_range(0..=lines.len());
            let b = rng.random_range(0..=ol.len());
            let mut s = lines[..a].concat();
            s.push_str(&ol[b..].concat());
            s.into_bytes()
        }
        5..=6 => {
            let spans = number_spans(text);
            if spans.is_empty() {
                return text.as_bytes().to_vec();
            }
            let sp = spans[rng.random_range(0..spans.len())];
            replace(text, sp, NUMBERS[rng.random_range(0..NUMBERS.len())]).into_bytes()
        }
        7 => {
            let i = rng.random_range(0..n);
            let mut v = lines.clone();
            if i < v.len() {
                v.remove(i);
            }
            v.concat().into_bytes()
        }
        8 => {
            let ol: Vec<&str> = other.split_inclusive('\n').collect();
            let mut v = lines.clone();
            if !ol.is_empty() {
                let l = ol[rng.random_range(0..ol.len())];
                v.insert(rng.random_range(0..=v.len()), l);
            }
            v.concat().into_bytes()
        }
        9 => {
            let spans = value_spans(text);
            if spans.is_empty() {
                return text.as_bytes().to_vec();
            }
            let sp = spans[rng.random_range(0..spans.len())];
            replace(text, sp, VALUES[rng.random_range(0..VALUES.len())]).into_bytes()
        }
        _ => {
            // A hostile derived expression: long, deep, or both.
            // Log-uniform in 1..131072: short, long and far too long.
            let k = 1usize << rng.random_range(0..17);
            let k = rng.random_range(k..2 * k);
            let e = match rng.random_range(0..4u32) {
                0 => "1+".repeat(k) + "1",
                1 => "(".repeat(k) + "w_w" + &")".repeat(k),
                2 => "-".repeat(k) + "1",
                _ => "math::sqrt(".repeat(k % 300) + "2" + &")".repeat(k % 300),
            };
            let line = format!("m = \"{e}\"\n");
            if let Some(p) = text.find("\nm = \"") {
                let end = text[p + 1..].find('\n').map_or(text.len(), |q| p + 2 + q);
                return replace(text, (p + 1, end), &line).into_bytes();
            }
            match text.find("[derived]\n") {
                Some(p) => replace(text, (p + 10, p + 10), &line).into_bytes(),
                None => format!("{text}\n[derived]\n{line}").into_bytes(),
            }
        }
    }
}

/// An in-memory chunk store.
struct Memory(Mutex<Vec<ChunkResult>>);

impl ChunkStore for Memory {
    fn committed(&self) -> std::io::Result<BTreeSet<u64>> {
        Ok(BTreeSet::new())
    }
    fn commit(&self, chunk: &ChunkResult) -> std::io::Result<()> {
        self.0.lock().unwrap().push(chunk.clone());
        Ok(())
    }
}

/// The design capped to a few rows, keeping its kind (and so its layout).
fn capped(d: &DesignSpec) -> DesignSpec {
    match d.clone() {
        DesignSpec::MonteCarlo { n } => DesignSpec::MonteCarlo { n: n.min(32) },
        DesignSpec::LatinHypercube { n } => DesignSpec::LatinHypercube { n: n.min(32) },
        DesignSpec::Sobol { n } => DesignSpec::Sobol { n: n.min(32) },
        DesignSpec::Saltelli {
            n,
            second_order,
            base,
            replicates,
        } => {
            // Keep n a multiple of the replicates (each replicate is its own sequence).
            let r = u64::from(replicates.max(1));
            DesignSpec::Saltelli {
                n: (n / r).clamp(1, (16 / r).max(1)) * r,
                second_order,
                base,
                replicates,
            }
        }
        DesignSpec::Grid { points } => DesignSpec::Grid {
            points: points.iter().map(|&p| p.min(8)).collect(),
        },
        DesignSpec::List { n } => DesignSpec::List { n: n.min(32) },
        DesignSpec::Morris {
            trajectories,
            levels,
        } => DesignSpec::Morris {
            trajectories: trajectories.min(4),
            levels,
        },
        DesignSpec::Local => DesignSpec::Local,
    }
}

/// What `grouser validate` and then `grouser run` do with a study, in-process and capped.
fn exercise(path: &Path, bytes: &[u8]) -> bool {
    let Ok(text) = std::str::from_utf8(bytes) else {
        return false; // `load` refuses non-UTF-8 before parsing (tested in tests/cli.rs)
    };
    let mut s: Study = match study::parse(path, text) {
        Ok(s) => s,
        Err(diags) => {
            assert!(!diags.is_empty(), "a rejected study reports why");
            let _ = study::diag::Diagnostics(diags).to_string();
            return false;
        }
    };
    let d = s.inputs.len();
    if s.design.build(d, s.seed).is_err() {
        return true;
    }
    s.design = capped(&s.design);
    // A rover traverse is capped to 0.2 s (its physics and its local analysis are tested
    // in tests/rover.rs; here the study paths matter, not long traverses).
    if let study::ModelSpec::Rover(o) = &mut s.model {
        o.t_end = o.t_end.min(0.2);
        s.analyses.local = None;
    }
    let model = s.model.build();
    // The Eq. 17 loop is capped like the design (validation bounds it; a legitimate
    // 1000-iteration loop of the Wong-Reece model takes seconds and finds nothing more).
    if let Some(l) = s.analyses.local.as_mut() {
        l.iterations = l.iterations.min(50);
        l.discard = l.discard.min(l.iterations - 1);
    }
    let Ok(design) = s.design.build(d, s.seed) else {
        return true;
    };
    let plan = Plan::new(design.len(), 8, None);
    let store = Memory(Mutex::new(Vec::new()));
    runner::run(
        &s,
        model.as_ref(),
        design.as_ref(),
        &plan,
        &store,
        &runner::Discard,
        &Silent,
    )
    .unwrap();
    let mut chunks = store.0.into_inner().unwrap();
    chunks.sort_by_key(|c| c.index);
    for c in &chunks {
        grouser::output::chunk_frame(&s, model.as_ref(), c).unwrap();
    }
    let local = s.analyses.local.as_ref().and_then(|o| {
        grouser::analysis::local::local_analysis(
            model.as_ref(),
            &s.base.values,
            &s.base.uncertainty,
            o,
        )
        .ok()
    });
    let ev = Evaluated {
        inputs: s
            .inputs
            .iter()
            .map(|i| {
                chunks
                    .iter()
                    .flat_map(|c| c.param(i.param).expect("a varied input is held").to_vec())
                    .collect()
            })
            .collect(),
        outputs: (0..s.outputs.len())
            .map(|j| {
                chunks
                    .iter()
                    .flat_map(|c| c.outputs[j].iter().copied())
                    .collect()
            })
            .collect(),
        valid: chunks
            .iter()
            .flat_map(|c| c.status.iter().map(|st| *st == runner::STATUS_OK))
            .collect(),
    };
    if !design.is_empty() {
        let names: Vec<String> = s
            .outputs
            .iter()
            .map(|&k| model.outputs()[k].key.to_string())
            .collect();
        let _ = runner::analyze::analyze(&s, Some(model.as_ref()), &names, &ev, local.as_ref());
    }
    true
}

#[test]
fn mutated_studies_never_panic_abort_or_hang() {
    let files = corpus();
    assert!(files.len() >= 40, "the corpus: {} files", files.len());
    let cases: u64 = std::env::var("GROUSER_FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(6000);
    // Panics are caught and counted; keep their messages off the terminal.
    let messages: &'static Mutex<Vec<String>> = Box::leak(Box::new(Mutex::new(Vec::new())));
    std::panic::set_hook(Box::new(move |info| {
        messages.lock().unwrap().push(info.to_string());
    }));
    // The watchdog: a case that runs longer than CASE_LIMIT ends the test with its text.
    let current: &'static AtomicU64 = Box::leak(Box::new(AtomicU64::new(u64::MAX)));
    let started_at: &'static Mutex<Instant> = Box::leak(Box::new(Mutex::new(Instant::now())));
    let dump = root().join("target/fuzz-failures");
    let dump2 = dump.clone();
    std::thread::spawn(move || {
        loop {
            std::thread::sleep(Duration::from_millis(200));
            let c = current.load(Ordering::SeqCst);
            if c != u64::MAX && started_at.lock().unwrap().elapsed() > CASE_LIMIT {
                eprintln!(
                    "fuzz case {c} ran longer than {CASE_LIMIT:?}: see {}",
                    dump2.display()
                );
                std::process::abort();
            }
        }
    });
    let _ = std::fs::create_dir_all(&dump);
    let t0 = Instant::now();
    let mut failures = Vec::new();
    let mut validated = 0u64;
    let mut slow = Vec::new();
    for case in 0..cases {
        let mut rng = ChaCha8Rng::seed_from_u64(case);
        let (path, text) = &files[rng.random_range(0..files.len())];
        let other = &files[rng.random_range(0..files.len())].1;
        let mut bytes = text.as_bytes().to_vec();
        let rounds = [1, 1, 1, 1, 1, 1, 2, 2, 2, 3][rng.random_range(0..10)];
        for _ in 0..rounds {
            let t = String::from_utf8_lossy(&bytes).into_owned();
            bytes = mutate_once(&mut rng, &t, other);
        }
        // Written before the case runs, so that an abort leaves it behind.
        let file = dump.join(format!("case-{case}.toml"));
        let _ = std::fs::write(&file, &bytes);
        *started_at.lock().unwrap() = Instant::now();
        current.store(case, Ordering::SeqCst);
        let before = messages.lock().unwrap().len();
        let r = std::panic::catch_unwind(|| exercise(path, &bytes));
        current.store(u64::MAX, Ordering::SeqCst);
        let took = started_at.lock().unwrap().elapsed();
        if took > Duration::from_millis(300) {
            slow.push((
                took,
                case,
                path.file_name().unwrap().to_string_lossy().to_string(),
            ));
        }
        if let Ok(ok) = r {
            let _ = std::fs::remove_file(&file);
            validated += u64::from(ok);
        } else {
            let msg = messages.lock().unwrap()[before..].join("; ");
            failures.push(format!(
                "case {case} (from {}, in {}): {msg}",
                path.display(),
                file.display()
            ));
        }
    }
    let _ = std::panic::take_hook();
    slow.sort();
    for (t, case, f) in slow.iter().rev().take(5) {
        eprintln!(
            "fuzz: slowest: case {case} (from {f}) took {:.2} s",
            t.as_secs_f64()
        );
    }
    eprintln!(
        "fuzz: {cases} mutated studies ({validated} validated and ran) in {:.1} s",
        t0.elapsed().as_secs_f64()
    );
    assert!(
        failures.is_empty(),
        "{} of {cases} cases panicked:\n{}",
        failures.len(),
        failures.join("\n")
    );
    assert!(
        validated * 20 >= cases,
        "only {validated} of {cases} mutants validated: the mutations are too destructive to reach the run"
    );
}
