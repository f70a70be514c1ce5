//! End-to-end tests of the `grouser` executable: bad study files, deterministic results
//! across threads, chunk sizes and shards, kill-and-resume, refused resumes, merges with a
//! missing shard, out-of-domain rows, and the example studies.
//!
//! Every test works in its own directory under `std::env::temp_dir()` (removed when the
//! test ends, also on failure) and runs the binary with that directory as the working
//! directory, so nothing is written into the repository.

use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

const BIN: &str = env!("CARGO_BIN_EXE_grouser");

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// A unique temporary directory, removed on drop.
struct TempDir(PathBuf);

impl TempDir {
    fn new(tag: &str) -> TempDir {
        static COUNTER: AtomicU64 = AtomicU64::new(0);
        let nanos = SystemTime::now()
            .duration_since(UNIX_EPOCH)
            .map(|d| d.as_nanos())
            .unwrap_or(0);
        let p = std::env::temp_dir().join(format!(
            "grouser-cli-{tag}-{}-{nanos}-{}",
            std::process::id(),
            COUNTER.fetch_add(1, Ordering::Relaxed)
        ));
        fs::create_dir_all(&p).expect("create temp dir");
        TempDir(p)
    }

    fn path(&self) -> &Path {
        &self.0
    }

    fn join(&self, p: &str) -> PathBuf {
        self.0.join(p)
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = fs::remove_dir_all(&self.0);
    }
}

/// Run grouser with `args` in working directory `cwd`.
fn grouser(cwd: &Path, args: &[&str]) -> Output {
    Command::new(BIN)
        .args(args)
        .current_dir(cwd)
        .stdin(Stdio::null())
        .output()
        .expect("run grouser")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn code(o: &Output) -> Option<i32> {
    o.status.code()
}

#[track_caller]
fn expect_code(o: &Output, want: i32, what: &str) {
    assert_eq!(
        code(o),
        Some(want),
        "{what}: expected exit status {want}, got {:?}\n--- stdout\n{}\n--- stderr\n{}",
        o.status,
        stdout(o),
        stderr(o)
    );
    assert!(
        !stderr(o).contains("panicked"),
        "{what}: panic\n{}",
        stderr(o)
    );
}

fn s(p: &Path) -> &str {
    p.to_str().expect("utf-8 path")
}

fn bytes(p: &Path) -> Vec<u8> {
    fs::read(p).unwrap_or_else(|e| panic!("read {}: {e}", p.display()))
}

#[track_caller]
fn assert_same_bytes(a: &Path, b: &Path) {
    let (x, y) = (bytes(a), bytes(b));
    assert!(!x.is_empty(), "{} is empty", a.display());
    assert!(
        x == y,
        "{} ({} bytes) and {} ({} bytes) differ",
        a.display(),
        x.len(),
        b.display(),
        y.len()
    );
}

/// A copy of a study from `tests/studies/` with its `../../data/` paths made absolute, so
/// that it can live in a temp dir (and be edited there).
fn study_copy(dir: &TempDir, name: &str, edit: impl Fn(String) -> String) -> PathBuf {
    let text = fs::read_to_string(root().join("tests/studies").join(name)).expect("read study");
    let data = root().join("data");
    let text = text.replace("../../data", s(&data));
    let p = dir.join(name);
    fs::write(&p, edit(text)).expect("write study");
    p
}

fn chunk_files(dir: &Path) -> usize {
    fs::read_dir(dir)
        .map(|rd| {
            rd.filter_map(|e| e.ok())
                .filter(|e| {
                    let n = e.file_name().to_string_lossy().to_string();
                    n.starts_with("chunk-") && n.ends_with(".parquet")
                })
                .count()
        })
        .unwrap_or(0)
}

// ---------------------------------------------------------------------------------------
// Bad studies

/// One diagnostic as printed: `error: FILE:LINE:COL: `KEY`: MESSAGE` then `  help: HELP`.
#[derive(Debug, Clone, PartialEq)]
struct Diag {
    file: String,
    line: usize,
    col: usize,
    key: String,
    message: String,
    help: Option<String>,
}

fn parse_diagnostics(stderr: &str, file: &str) -> Result<Vec<Diag>, String> {
    let lines: Vec<&str> = stderr.lines().collect();
    let mut out = Vec::new();
    for (i, l) in lines.iter().enumerate() {
        let Some(rest) = l.strip_prefix("error: ") else {
            continue;
        };
        let Some(rest) = rest.strip_prefix(file).and_then(|r| r.strip_prefix(':')) else {
            return Err(format!("diagnostic does not name the file {file}: {l}"));
        };
        let mut parts = rest.splitn(3, ':');
        let line = parts.next().and_then(|v| v.parse().ok());
        let col = parts.next().and_then(|v| v.parse().ok());
        let (Some(line), Some(col), Some(tail)) = (line, col, parts.next()) else {
            return Err(format!("diagnostic has no :line:col: position: {l}"));
        };
        let tail = tail.strip_prefix(' ').unwrap_or(tail);
        let (key, message) = match tail.strip_prefix('`').and_then(|t| t.split_once("`: ")) {
            Some((k, m)) => (k.to_string(), m.to_string()),
            None => (String::new(), tail.to_string()),
        };
        let help = lines
            .get(i + 1)
            .and_then(|n| n.strip_prefix("  help: "))
            .map(str::to_string);
        out.push(Diag {
            file: file.to_string(),
            line,
            col,
            key,
            message,
            help,
        });
    }
    Ok(out)
}

/// What a bad study's header says must be reported.
struct Expectation {
    /// (dotted key or "-" for none, message substring)
    expects: Vec<(String, String)>,
    problems: Option<usize>,
    /// The line marked `# <-`, where the (single) expected diagnostic must point.
    marker: Option<usize>,
}

fn expectation(text: &str) -> Result<Expectation, String> {
    let first = text.lines().next().unwrap_or_default();
    if !first.starts_with("# expect: ") {
        return Err("the first line must be `# expect: <dotted key> | <message substring>`".into());
    }
    let mut expects = Vec::new();
    let mut problems = None;
    for l in text.lines() {
        if let Some(e) = l.strip_prefix("# expect: ") {
            let (k, m) = e
                .split_once(" | ")
                .ok_or_else(|| format!("bad expect line: {l}"))?;
            expects.push((k.trim().to_string(), m.trim().to_string()));
        } else if let Some(n) = l.strip_prefix("# problems: ") {
            problems = Some(
                n.trim()
                    .parse()
                    .map_err(|_| format!("bad problems line: {l}"))?,
            );
        }
    }
    let marker = text.lines().position(|l| l.contains("# <-")).map(|i| i + 1);
    Ok(Expectation {
        expects,
        problems,
        marker,
    })
}

fn bad_study_files() -> Vec<PathBuf> {
    let mut files: Vec<PathBuf> = fs::read_dir(root().join("tests/bad_studies"))
        .expect("tests/bad_studies")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    files.sort();
    files
}

/// Check one command's output against a bad study's expectations.
fn check_rejection(o: &Output, file: &str, exp: &Expectation) -> Result<Vec<Diag>, String> {
    let err = stderr(o);
    let ctx = || format!("\n--- stderr\n{err}");
    if code(o) != Some(2) {
        return Err(format!("exit status {:?}, expected 2{}", o.status, ctx()));
    }
    if err.contains("panicked") {
        return Err(format!("panic text in stderr{}", ctx()));
    }
    let diags = parse_diagnostics(&err, file).map_err(|e| format!("{e}{}", ctx()))?;
    if diags.is_empty() {
        return Err(format!("no `error: {file}:LINE:COL:` diagnostic{}", ctx()));
    }
    for d in &diags {
        if d.line == 0 || d.col == 0 {
            return Err(format!(
                "position {}:{} is not 1-based{}",
                d.line,
                d.col,
                ctx()
            ));
        }
        if d.help.as_deref().is_none_or(|h| h.trim().is_empty()) {
            return Err(format!("diagnostic without a `help:` line: {d:?}{}", ctx()));
        }
    }
    if !err.contains("help:") {
        return Err(format!("no `help:` in stderr{}", ctx()));
    }
    for (key, msg) in &exp.expects {
        let want_key = if key == "-" { "" } else { key.as_str() };
        let mentions = |d: &Diag| {
            d.message.contains(msg.as_str())
                || d.help.as_deref().is_some_and(|h| h.contains(msg.as_str()))
        };
        let Some(d) = diags.iter().find(|d| d.key == want_key && mentions(d)) else {
            return Err(format!(
                "no diagnostic with key `{key}` whose message or help contains {msg:?}{}",
                ctx()
            ));
        };
        if !want_key.is_empty() && !err.contains(&format!("`{want_key}`")) {
            return Err(format!("stderr does not name the key `{key}`{}", ctx()));
        }
        if let (Some(m), 1) = (exp.marker, exp.expects.len())
            && d.line != m
        {
            return Err(format!(
                "the diagnostic points at line {}, the problem is on line {m} (marked `# <-`){}",
                d.line,
                ctx()
            ));
        }
    }
    if let Some(n) = exp.problems {
        let summary = if n == 1 {
            "1 problem found".to_string()
        } else {
            format!("{n} problems found")
        };
        if diags.len() != n || !err.contains(&summary) {
            return Err(format!(
                "expected {n} problems reported at once, parsed {}{}",
                diags.len(),
                ctx()
            ));
        }
    }
    Ok(diags)
}

#[test]
fn bad_studies_are_rejected_with_position_key_message_and_help() {
    let files = bad_study_files();
    assert!(
        files.len() >= 28,
        "expected at least 28 bad studies, found {}",
        files.len()
    );
    let mut failures = Vec::new();
    for f in &files {
        let text = fs::read_to_string(f).expect("read bad study");
        let exp = match expectation(&text) {
            Ok(e) => e,
            Err(e) => {
                failures.push(format!("{}: {e}", f.display()));
                continue;
            }
        };
        // Run from an empty working directory: set paths must resolve from the study file,
        // and nothing may be written anywhere.
        let tmp = TempDir::new("bad");
        let cwd = tmp.join("cwd");
        fs::create_dir_all(&cwd).unwrap();
        let out = tmp.join("out");
        let file = s(f);

        let v = grouser(&cwd, &["validate", file]);
        let from_validate = match check_rejection(&v, file, &exp) {
            Ok(d) => d,
            Err(e) => {
                failures.push(format!("{}: validate: {e}", f.display()));
                continue;
            }
        };
        let r = grouser(&cwd, &["run", file, "--out", s(&out)]);
        match check_rejection(&r, file, &exp) {
            Ok(d) if d != from_validate => failures.push(format!(
                "{}: run reports other problems than validate",
                f.display()
            )),
            Ok(_) => {}
            Err(e) => failures.push(format!("{}: run: {e}", f.display())),
        }
        if out.exists() {
            failures.push(format!(
                "{}: `grouser run` created the --out directory",
                f.display()
            ));
        }
        if fs::read_dir(&cwd)
            .map(|mut d| d.next().is_some())
            .unwrap_or(true)
        {
            failures.push(format!(
                "{}: `grouser run` wrote into its working directory",
                f.display()
            ));
        }
    }
    assert!(
        failures.is_empty(),
        "{} of {} bad studies not rejected as expected:\n\n{}",
        failures.len(),
        files.len(),
        failures.join("\n\n")
    );
}

#[test]
fn three_problems_are_reported_at_once() {
    let f = root().join("tests/bad_studies/33-three-problems.toml");
    let o = grouser(&root(), &["validate", s(&f)]);
    expect_code(&o, 2, "validate three-problem study");
    let diags = parse_diagnostics(&stderr(&o), s(&f)).unwrap();
    assert_eq!(diags.len(), 3, "{}", stderr(&o));
    assert!(stderr(&o).contains("3 problems found"), "{}", stderr(&o));
    let keys: Vec<&str> = diags.iter().map(|d| d.key.as_str()).collect();
    assert_eq!(keys, ["study.seed", "vary.h_g", "design.kind"]);
    let lines: Vec<usize> = diags.iter().map(|d| d.line).collect();
    assert!(
        lines.windows(2).all(|w| w[0] < w[1]),
        "diagnostics in file order: {lines:?}"
    );
}

/// evalexpr's `build_operator_tree` accepts an incomplete expression such as "w_w +" (it
/// only fails when evaluated): validation evaluates each derived expression once at the
/// base point so that such a study is rejected before it runs.
#[test]
fn incomplete_derived_expression_is_rejected() {
    let tmp = TempDir::new("expr");
    let f = study_copy(&tmp, "small.toml", |t| {
        t.replace("m = \"2.0 + 4 * 0.06925 * w_w / 0.00762\"", "m = \"w_w +\"")
    });
    let o = grouser(tmp.path(), &["validate", s(&f)]);
    expect_code(&o, 2, "validate an incomplete expression");
    assert!(stderr(&o).contains("derived.m"), "{}", stderr(&o));
}

// ---------------------------------------------------------------------------------------
// Example studies

#[test]
fn every_example_study_validates() {
    let tmp = TempDir::new("examples");
    let mut files: Vec<PathBuf> = Vec::new();
    for dir in ["studies", "tests/studies"] {
        for e in fs::read_dir(root().join(dir)).unwrap() {
            let p = e.unwrap().path();
            if p.extension().is_some_and(|x| x == "toml") {
                files.push(p);
            }
        }
    }
    files.sort();
    for name in [
        "fig2-a1-sweep",
        "fig3-mass-sweep",
        "fig5-grouser-force",
        "fig6-forces-vs-slip",
        "fig7-p-vs-slip",
        "local-paper",
        "morris-screening",
        "ishigami",
        "reference",
    ] {
        assert!(
            files.iter().any(|f| f.file_stem().unwrap() == name),
            "studies/{name}.toml is missing"
        );
    }
    let mut failures = Vec::new();
    for f in &files {
        // From an unrelated working directory: data paths are relative to the study file.
        let o = grouser(tmp.path(), &["validate", s(f)]);
        if code(&o) != Some(0) || !stdout(&o).contains(": ok (") {
            failures.push(format!(
                "{}: {:?}\n{}{}",
                f.display(),
                o.status,
                stdout(&o),
                stderr(&o)
            ));
        }
    }
    assert!(
        failures.is_empty(),
        "studies that do not validate:\n{}",
        failures.join("\n")
    );
    // All at once too.
    let mut args = vec!["validate"];
    args.extend(files.iter().map(|f| s(f)));
    expect_code(&grouser(tmp.path(), &args), 0, "validate all studies");
}

// ---------------------------------------------------------------------------------------
// Determinism

#[test]
fn results_do_not_depend_on_threads_chunks_or_shards() {
    let tmp = TempDir::new("determinism");
    let study = root().join("tests/studies/small.toml");
    let st = s(&study);
    let a = tmp.join("a");
    let b = tmp.join("b");
    let c = tmp.join("c");
    expect_code(
        &grouser(
            tmp.path(),
            &[
                "run",
                st,
                "--out",
                s(&a),
                "--threads",
                "1",
                "--chunk",
                "100",
            ],
        ),
        0,
        "threads 1 chunk 100",
    );
    expect_code(
        &grouser(
            tmp.path(),
            &[
                "run",
                st,
                "--out",
                s(&b),
                "--threads",
                "2",
                "--chunk",
                "333",
            ],
        ),
        0,
        "threads 2 chunk 333",
    );
    for k in 0..3 {
        let shard = format!("{k}/3");
        expect_code(
            &grouser(
                tmp.path(),
                &[
                    "run",
                    st,
                    "--out",
                    s(&c),
                    "--shard",
                    &shard,
                    "--chunk",
                    "100",
                ],
            ),
            0,
            "shard",
        );
        assert!(
            !c.join("samples.parquet").exists(),
            "a shard must not write the final samples.parquet"
        );
    }
    let m = grouser(tmp.path(), &["merge", "--out", s(&c), s(&c.join("shards"))]);
    expect_code(&m, 0, "merge 3 shards");
    for f in ["samples.parquet", "local.parquet"] {
        assert_same_bytes(&a.join(f), &b.join(f));
        assert_same_bytes(&a.join(f), &c.join(f));
    }
    // The files hold the whole design: 256 * (4 + 2) rows, every one evaluated.
    let df = grouser::output::read(&a.join("samples.parquet")).unwrap();
    assert_eq!(df.height(), 1536);
    let status = df.column("status").unwrap().str().unwrap();
    assert!((0..df.height()).all(|i| status.get(i) == Some("ok")));
    let md = grouser::output::read_metadata(&a.join("samples.parquet")).unwrap();
    let get = |k: &str| md.iter().find(|(key, _)| key == k).map(|(_, v)| v.clone());
    assert_eq!(get("grouser.seed").as_deref(), Some("11"));
    assert_eq!(
        get("grouser.study_text").as_deref(),
        Some(fs::read_to_string(&study).unwrap().as_str())
    );
}

// ---------------------------------------------------------------------------------------
// Kill and resume

#[test]
fn killed_run_resumes_to_identical_bytes() {
    let tmp = TempDir::new("resume");
    let study = root().join("tests/studies/resume.toml");
    let st = s(&study);
    let reference = tmp.join("reference");
    let killed = tmp.join("killed");

    let mut child = Command::new(BIN)
        .args(["run", st, "--out", s(&killed), "--threads", "1"])
        // Every chunk checkpointed (not only those after the run's first 30 s).
        .args(["--checkpoint-after", "0"])
        .current_dir(tmp.path())
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("spawn grouser run");
    let chunks = killed.join("chunks");
    let started = Instant::now();
    loop {
        if chunk_files(&chunks) >= 3 {
            break;
        }
        if let Some(st) = child.try_wait().unwrap() {
            panic!(
                "the run finished ({st}) before it could be killed: make tests/studies/resume.toml bigger"
            );
        }
        assert!(
            started.elapsed() < Duration::from_secs(120),
            "no checkpoints after 120 s"
        );
        std::thread::sleep(Duration::from_millis(2));
    }
    child.kill().expect("SIGKILL the run");
    let status = child.wait().unwrap();
    {
        use std::os::unix::process::ExitStatusExt;
        assert_eq!(
            status.signal(),
            Some(9),
            "the run was not killed but ended with {status}"
        );
    }
    let manifest =
        fs::read_to_string(killed.join("manifest.txt")).expect("manifest of the killed run");
    let total: usize = manifest
        .lines()
        .find_map(|l| l.strip_prefix("n_chunks = "))
        .and_then(|v| v.trim().parse().ok())
        .expect("n_chunks in the manifest");
    assert_eq!(total, 128, "resume.toml: 2^15 rows in chunks of 256");
    let done = chunk_files(&chunks);
    assert!(
        done >= 3 && done < total,
        "killed after {done} of {total} chunks: the kill must come before completion"
    );
    assert!(
        !killed.join("samples.parquet").exists(),
        "a killed run must not leave samples.parquet"
    );

    let resumed = grouser(
        tmp.path(),
        &["run", st, "--out", s(&killed), "--threads", "1"],
    );
    expect_code(&resumed, 0, "resumed run");
    let want = format!("\n  {} resumed from checkpoints", done * 256);
    assert!(
        stdout(&resumed).contains(&want),
        "expected {want:?} in\n{}",
        stdout(&resumed)
    );

    let full = grouser(
        tmp.path(),
        &["run", st, "--out", s(&reference), "--threads", "1"],
    );
    expect_code(&full, 0, "uninterrupted run");
    assert!(
        stdout(&full).contains("\n  0 resumed from checkpoints"),
        "{}",
        stdout(&full)
    );
    assert_same_bytes(
        &killed.join("samples.parquet"),
        &reference.join("samples.parquet"),
    );
}

// ---------------------------------------------------------------------------------------
// Refused resume

#[test]
fn changed_study_refuses_to_resume_until_fresh() {
    let tmp = TempDir::new("fresh");
    let out = tmp.join("out");
    let f = study_copy(&tmp, "small.toml", |t| t);
    expect_code(
        &grouser(
            tmp.path(),
            &["run", s(&f), "--out", s(&out), "--chunk", "200"],
        ),
        0,
        "first run",
    );
    let first = bytes(&out.join("samples.parquet"));

    // The same study with another chunk size on the command line resumes (with a note).
    let again = grouser(
        tmp.path(),
        &["run", s(&f), "--out", s(&out), "--chunk", "50"],
    );
    expect_code(&again, 0, "rerun with another --chunk");
    assert!(
        stderr(&again).contains("note: resuming with the checkpoint's chunk size 200"),
        "{}",
        stderr(&again)
    );
    assert_eq!(bytes(&out.join("samples.parquet")), first);

    // A changed study is refused, and nothing in OUT changes.
    fs::write(
        &f,
        fs::read_to_string(&f)
            .unwrap()
            .replace("seed = 11", "seed = 12"),
    )
    .unwrap();
    let refused = grouser(tmp.path(), &["run", s(&f), "--out", s(&out)]);
    expect_code(&refused, 1, "resume of a changed study");
    assert!(stderr(&refused).contains("--fresh"), "{}", stderr(&refused));
    assert!(
        stderr(&refused).contains(s(&out)),
        "the message names the directory: {}",
        stderr(&refused)
    );
    assert_eq!(
        bytes(&out.join("samples.parquet")),
        first,
        "a refused resume must not touch the results"
    );

    let fresh = grouser(tmp.path(), &["run", s(&f), "--out", s(&out), "--fresh"]);
    expect_code(&fresh, 0, "--fresh");
    assert!(
        stdout(&fresh).contains("\n  0 resumed from checkpoints"),
        "{}",
        stdout(&fresh)
    );
    let clean = tmp.join("clean");
    expect_code(
        &grouser(tmp.path(), &["run", s(&f), "--out", s(&clean)]),
        0,
        "clean run of the changed study",
    );
    assert_same_bytes(&out.join("samples.parquet"), &clean.join("samples.parquet"));
    assert_ne!(
        bytes(&out.join("samples.parquet")),
        first,
        "the changed seed changes the results"
    );
}

// ---------------------------------------------------------------------------------------
// Merge with a missing shard

#[test]
fn merge_names_the_missing_shard_and_the_command_to_rerun_it() {
    let tmp = TempDir::new("merge");
    let study = root().join("tests/studies/small.toml");
    let st = s(&study);
    let out = tmp.join("out");
    for k in [0, 2] {
        let shard = format!("{k}/3");
        expect_code(
            &grouser(
                tmp.path(),
                &["run", st, "--out", s(&out), "--shard", &shard],
            ),
            0,
            "shard",
        );
    }
    let shards = out.join("shards");
    let m = grouser(tmp.path(), &["merge", "--out", s(&out), s(&shards)]);
    expect_code(&m, 1, "merge with shard 1/3 missing");
    let err = stderr(&m);
    assert!(
        err.contains("1 of 3 shards missing or incomplete: 1/3"),
        "{err}"
    );
    assert!(
        !out.join("samples.parquet").exists(),
        "a failed merge must not write samples.parquet"
    );
    // The message's own rerun command, run as printed.
    let cmd = err
        .lines()
        .map(str::trim)
        .find(|l| l.starts_with("grouser run ") && l.contains("--shard 1/3"))
        .unwrap_or_else(|| panic!("no rerun command in:\n{err}"));
    let args: Vec<&str> = cmd.split_whitespace().skip(1).collect();
    assert!(
        args.contains(&st) && args.contains(&s(&out)),
        "rerun command names the study and --out: {cmd}"
    );
    expect_code(&grouser(tmp.path(), &args), 0, "the printed rerun command");
    let m = grouser(tmp.path(), &["merge", "--out", s(&out), s(&shards)]);
    expect_code(&m, 0, "merge after rerunning the missing shard");
    assert!(stdout(&m).contains("merged 3 shards"), "{}", stdout(&m));

    let single = tmp.join("single");
    expect_code(
        &grouser(tmp.path(), &["run", st, "--out", s(&single)]),
        0,
        "unsharded run",
    );
    assert_same_bytes(
        &out.join("samples.parquet"),
        &single.join("samples.parquet"),
    );
    assert_same_bytes(&out.join("local.parquet"), &single.join("local.parquet"));
}

// ---------------------------------------------------------------------------------------
// Invalid regions

#[test]
fn rows_outside_the_domain_are_recorded_and_exit_3() {
    let tmp = TempDir::new("fig3");
    let study = root().join("studies/fig3-mass-sweep.toml");
    let out = tmp.join("out");
    let o = grouser(tmp.path(), &["run", s(&study), "--out", s(&out)]);
    expect_code(&o, 3, "fig3 mass sweep");

    let df = grouser::output::read(&out.join("samples.parquet")).unwrap();
    assert_eq!(df.height(), 81);
    let m = df.column("m_kg").unwrap().f64().unwrap();
    let p = df.column("p_m").unwrap().f64().unwrap();
    let status = df.column("status").unwrap().str().unwrap();
    let reason = df.column("reason").unwrap().str().unwrap();
    let mut failed = 0;
    for i in 0..df.height() {
        let (mi, pi, si, ri) = (
            m.get(i).unwrap(),
            p.get(i),
            status.get(i).unwrap(),
            reason.get(i),
        );
        if mi <= 0.0 {
            failed += 1;
            assert_eq!(si, "invalid_domain", "row {i} (m = {mi})");
            let r = ri.unwrap_or_else(|| panic!("row {i}: no reason"));
            assert!(
                r.starts_with("m = ") && r.contains("m must be > 0"),
                "row {i}: reason {r:?}"
            );
            assert_eq!(pi, None, "row {i}: a failed row has no output");
        } else {
            assert_eq!(si, "ok", "row {i} (m = {mi}): {ri:?}");
            assert_eq!(ri, None);
            assert!(pi.is_some_and(f64::is_finite), "row {i}: p = {pi:?}");
        }
    }
    assert_eq!(failed, 21, "m = -1.00, -0.95, ..., 0.00");
    let out = stdout(&o);
    assert!(
        out.contains(&format!(" resumed from checkpoints, {failed} failed;")),
        "summary counts the failures:\n{out}"
    );
    // The breakdown groups the reasons without their values, with an example.
    assert!(
        out.contains(&format!("failed rows: {failed} of 81")),
        "{out}"
    );
    assert!(
        out.contains(&format!("{failed} × m = … is outside the model's domain")),
        "{out}"
    );
    assert!(out.contains("e.g. m = -1 is outside"), "{out}");

    // Without allow_outside_domain the same sweep is rejected before it runs.
    let strict = tmp.join("strict.toml");
    let text = fs::read_to_string(&study)
        .unwrap()
        .replace("\nallow_outside_domain = true", "\n")
        .replace("../data", s(&root().join("data")));
    fs::write(&strict, text).unwrap();
    let v = grouser(tmp.path(), &["validate", s(&strict)]);
    expect_code(&v, 2, "strict fig3");
    assert!(
        stderr(&v).contains("`vary.m`") && stderr(&v).contains("allow_outside_domain"),
        "{}",
        stderr(&v)
    );
}

#[test]
fn commands_that_do_nothing_say_so_and_fail() {
    let tmp = TempDir::new("nothing");
    let st = |p: &str| root().join(p).to_string_lossy().to_string();
    // A calibration-only study has nothing for `run`.
    let o = grouser(
        tmp.path(),
        &["run", &st("studies/wong-calibrate-grouser.toml")],
    );
    assert_eq!(code(&o), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("nothing to run"), "{}", stderr(&o));
    assert!(stderr(&o).contains("grouser calibrate"), "{}", stderr(&o));
    // A local design has no rows to sample, and `run` says it ran the local analysis only.
    let o = grouser(
        tmp.path(),
        &[
            "sample",
            &st("studies/local-paper.toml"),
            "--out",
            "d.parquet",
        ],
    );
    assert_eq!(code(&o), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("no rows to sample"), "{}", stderr(&o));
    assert!(!tmp.join("d.parquet").exists());
    let o = grouser(
        tmp.path(),
        &["run", &st("studies/local-paper.toml"), "--out", "lp"],
    );
    assert_eq!(code(&o), Some(0), "{}", stderr(&o));
    assert!(
        stdout(&o).contains("local design, no sampled rows"),
        "{}",
        stdout(&o)
    );
    assert!(!stdout(&o).contains("0 rows evaluated"), "{}", stdout(&o));
    // `validate` without a file is a usage error.
    let o = grouser(tmp.path(), &["validate"]);
    assert_eq!(code(&o), Some(2));
    assert!(
        stderr(&o).contains("no study files given"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn run_prints_results_on_stdout_and_plain_progress_on_stderr() {
    let tmp = TempDir::new("streams");
    let study = root().join("tests/studies/report.toml");
    let o = Command::new(BIN)
        .args(["run", s(&study), "--out", "out", "--threads", "1"])
        .current_dir(tmp.path())
        .env("GROUSER_PROGRESS_SECS", "0.000001")
        .stdin(Stdio::null())
        .output()
        .expect("run grouser");
    assert_eq!(code(&o), Some(0), "{}", stderr(&o));
    let (out, err) = (stdout(&o), stderr(&o));
    // Rankings of every kept output, with intervals, on stdout; none on stderr.
    for label in ["p (m): ranked by ST", "F_n (N): ranked by ST"] {
        assert!(out.contains(label), "{label} missing from stdout:\n{out}");
        assert!(!err.contains(label), "{label} on stderr");
    }
    assert!(
        out.contains("ST [95 % CI]") && out.contains("convergence: "),
        "{out}"
    );
    assert!(
        out.contains("rows evaluated in") && out.contains("total wall time"),
        "{out}"
    );
    assert!(
        out.lines().all(|l| l.chars().count() <= 100),
        "a line over 100 columns:\n{out}"
    );
    // stderr is not a terminal here: plain progress lines with rows, rate and ETA, and
    // the analysis phases.
    assert!(
        err.lines()
            .any(|l| l.starts_with("progress: ") && l.contains(" rows (") && l.contains("ETA")),
        "{err}"
    );
    assert!(
        err.contains("progress: [") && err.contains("global analyses"),
        "{err}"
    );
}

// ---------------------------------------------------------------------------------------
// Design layout

/// The Saltelli blocks follow the order of `[vary]` as written, not sorted keys: with k_x
/// listed before K_c (which sorts first), AB_0 is A with k_x taken from B.
#[test]
fn saltelli_blocks_follow_the_vary_order() {
    use polars_io::prelude::*;
    let tmp = TempDir::new("vary-order");
    let f = tmp.join("order.toml");
    fs::write(
        &f,
        format!(
            r#"[study]
name = "order"
seed = 3
output = "out"

[model]
name = "paper-2023"

[base]
sets = ["{root}/data/rovers/khm.toml", "{root}/data/soils/paper-table2.toml"]

[vary]
k_x = {{ dist = "relative", spread = 0.2 }}
K_c = {{ dist = "relative", spread = 0.2 }}
phi = {{ dist = "uniform", low = 0.5, high = 0.55 }}
a1 = {{ dist = "uniform", low = 0.3, high = 0.35 }}

[design]
kind = "saltelli"
n = 8
"#,
            root = root().display()
        ),
    )
    .unwrap();
    let o = grouser(tmp.path(), &["sample", s(&f), "--out", "design.parquet"]);
    expect_code(&o, 0, "sample");
    let file = fs::File::open(tmp.join("design.parquet")).unwrap();
    let df = ParquetReader::new(file).finish().unwrap();
    let blocks: Vec<String> = df
        .column("block")
        .unwrap()
        .str()
        .unwrap()
        .iter()
        .map(|b| b.unwrap().to_string())
        .collect();
    let cols = ["k_x_m", "K_c", "phi_rad", "a1"];
    let value = |c: &str, r: usize| df.column(c).unwrap().f64().unwrap().get(r).unwrap();
    let step = 4 + 2;
    for base in 0..8 {
        let a = base * step;
        let b = a + step - 1;
        assert_eq!((blocks[a].as_str(), blocks[b].as_str()), ("A", "B"));
        for (i, varied) in cols.iter().enumerate() {
            let ab = a + 1 + i;
            assert_eq!(blocks[ab], format!("AB_{i}"));
            for c in cols {
                let want = if c == *varied {
                    value(c, b)
                } else {
                    value(c, a)
                };
                assert_eq!(
                    value(c, ab),
                    want,
                    "base {base}, {}, column {c}",
                    blocks[ab]
                );
            }
        }
    }
    // The metadata lists the inputs in the same order.
    let md = grouser::output::read_metadata(&tmp.join("design.parquet")).unwrap();
    let doc: serde_json::Value =
        serde_json::from_str(&md.iter().find(|(k, _)| k == "grouser.json").unwrap().1).unwrap();
    assert_eq!(
        doc["varied"],
        serde_json::json!(["k_x", "K_c", "phi", "a1"])
    );
}

// ---------------------------------------------------------------------------------------
// Default outputs of every model configuration

/// Every model × mode runs a sampling study with its default outputs and writes a
/// samples.parquet whose column names are unique (an output never takes a parameter's
/// name), and keeping an output that only echoes an input is refused by `validate`.
#[test]
fn every_model_and_mode_runs_with_its_default_outputs() {
    use polars_io::prelude::*;
    let tmp = TempDir::new("outputs");
    let r = root();
    let wheel = r.join("data/measurements/pavlov-johnson-grouser-wheel.toml");
    let mut cases: Vec<(String, String, String, String)> = Vec::new();
    for (form, soil) in [
        ("bekker", "ishigami-2007-regolith"),
        ("reece", "mars-sand-reece"),
        ("reece-k", "wong-reece-1967-loose-sand"),
    ] {
        for slip in ["ratio", "kinematic"] {
            for sinkage in ["entry-angle", "load"] {
                let sv = if slip == "ratio" {
                    "s = 0.2"
                } else {
                    "v = 0.04, omega = 1.0"
                };
                let kv = if sinkage == "load" {
                    "W = 20.0"
                } else {
                    "theta_en = 0.4"
                };
                cases.push((
                    format!("wong-{form}-{slip}-{sinkage}"),
                    format!(
                        "name = \"wong-reece\"\nform = \"{form}\"\nslip = \"{slip}\"\nsinkage = \"{sinkage}\""
                    ),
                    format!(
                        "sets = [\"{}\", \"{}\"]\nvalues = {{ beta = 0.0, kappa_ex = 0.5, rho = 1600.0, {sv}, {kv} }}",
                        wheel.display(),
                        r.join(format!("data/soils/{soil}.toml")).display()
                    ),
                    "phi = { dist = \"relative\", spread = 0.05 }".into(),
                ));
            }
        }
    }
    let paper_sets = format!(
        "sets = [\"{}\", \"{}\"]",
        r.join("data/rovers/khm.toml").display(),
        r.join("data/soils/paper-table2.toml").display()
    );
    for preset in ["literal", "best-supported", "paper-calibrated"] {
        cases.push((
            format!("paper-{preset}"),
            format!("name = \"paper-2023\"\npreset = \"{preset}\""),
            paper_sets.clone(),
            "w_w = { dist = \"relative\", spread = 0.05 }".into(),
        ));
    }
    for (name, n) in [("ishigami", 3), ("g-function", 6), ("linear", 5)] {
        let values = (1..=n)
            .map(|i| format!("x{i} = 0.5"))
            .collect::<Vec<_>>()
            .join(", ");
        cases.push((
            name.into(),
            format!("name = \"{name}\""),
            format!("values = {{ {values} }}"),
            "x1 = { dist = \"uniform\", low = 0.1, high = 0.9 }".into(),
        ));
    }
    let mut failures = Vec::new();
    for (tag, model, base, vary) in &cases {
        let f = tmp.join(&format!("{tag}.toml"));
        fs::write(
            &f,
            format!(
                "[study]\nname = \"{tag}\"\nseed = 1\noutput = \"{tag}\"\n[model]\n{model}\n[base]\n{base}\n[vary]\n{vary}\n[design]\nkind = \"monte-carlo\"\nn = 8\n"
            ),
        )
        .unwrap();
        let o = grouser(tmp.path(), &["run", s(&f)]);
        if code(&o) != Some(0) {
            failures.push(format!("{tag}: {:?}\n{}", o.status, stderr(&o)));
            continue;
        }
        let file = fs::File::open(tmp.join(tag).join("samples.parquet")).unwrap();
        let df = ParquetReader::new(file).finish().unwrap();
        let mut names: Vec<String> = df
            .get_column_names()
            .iter()
            .map(|c| c.to_string())
            .collect();
        let n = names.len();
        names.sort();
        names.dedup();
        if names.len() != n {
            failures.push(format!("{tag}: duplicate columns in {names:?}"));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));

    // Keeping an echo of an input is an error that names it and the fix.
    let (tag, model, base, vary) = &cases[1]; // wong-reece, bekker, ratio, load
    assert!(tag.ends_with("ratio-load"), "{tag}");
    let f = tmp.join("echo.toml");
    fs::write(
        &f,
        format!(
            "[study]\nname = \"echo\"\nseed = 1\n[model]\n{model}\n[base]\n{base}\n[vary]\n{vary}\n[outputs]\nkeep = [\"DP\", \"W\"]\n[design]\nkind = \"monte-carlo\"\nn = 8\n"
        ),
    )
    .unwrap();
    let o = grouser(tmp.path(), &["validate", s(&f)]);
    expect_code(&o, 2, "validate a study keeping an echoed input");
    let e = stderr(&o);
    assert!(
        e.contains("outputs.keep") && e.contains("`W` is an input") && e.contains("W_N"),
        "{e}"
    );
}

// ---------------------------------------------------------------------------------------
// The reference study

/// The bundled reference study runs the paper-calibrated reading: p > 0 in every sample,
/// p at the base point is the reproduction report's, every kept output is converged by the
/// stated rule, the Sobol' intervals come from the design's replicates, and nothing is
/// reported physically impossible.
#[test]
fn reference_study_is_coherent_converged_and_matches_the_report() {
    use grouser::model::Model;
    use polars_io::prelude::*;
    let tmp = TempDir::new("reference");
    let study = root().join("studies/reference.toml");
    let o = grouser(tmp.path(), &["run", s(&study), "--out", "ref"]);
    expect_code(&o, 0, "run the reference study");
    let (err, terminal) = (stderr(&o), stdout(&o));
    let read = |f: &str| {
        ParquetReader::new(fs::File::open(tmp.join("ref").join(f)).unwrap())
            .finish()
            .unwrap()
    };
    let samples = read("samples.parquet");
    let p = samples.column("p_m").unwrap().f64().unwrap();
    assert_eq!(p.null_count(), 0);
    let neg = p.iter().filter(|v| v.unwrap() <= 0.0).count();
    assert_eq!(neg, 0, "{neg} of {} samples have p <= 0", samples.height());
    assert!(!err.contains("physically impossible"), "{err}");

    // p at the base point: the reproduction's best-supported (calibrated) value.
    let model =
        grouser::model::paper::PaperModel::new(grouser::analysis::reproduction::paper_calibrated());
    let mut out = vec![0.0; model.outputs().len()];
    model
        .evaluate(&grouser::model::paper::REFERENCE, &mut out)
        .unwrap();
    let local = read("local.parquet");
    let f = local
        .column("f")
        .unwrap()
        .f64()
        .unwrap()
        .get(
            local
                .column("output")
                .unwrap()
                .str()
                .unwrap()
                .iter()
                .position(|o| o == Some("p"))
                .unwrap(),
        )
        .unwrap();
    assert_eq!(f, out[grouser::model::paper::out::P]);
    let report = fs::read_to_string(root().join("docs/paper-reproduction.md")).unwrap();
    let line = report
        .lines()
        .find(|l| l.starts_with("| p at the reference, m |"))
        .unwrap();
    let printed: f64 = line
        .trim_end_matches('|')
        .rsplit('|')
        .next()
        .unwrap()
        .trim()
        .parse()
        .unwrap();
    assert!(
        ((f - printed) / printed).abs() < 0.006,
        "p = {f} at the base point, the report prints {printed}"
    );

    // A converged verdict for every kept output, printed (in its ranking table on stdout)
    // and written.
    for key in ["p", "v", "F_n", "F_tx", "F_g", "F_x"] {
        let table = terminal
            .split("\n\n")
            .find(|t| t.starts_with(&format!("{key} (")))
            .unwrap_or_else(|| panic!("no ranking table for {key}:\n{terminal}"));
        assert!(
            table.contains("  convergence: converged at n = 2048 base rows"),
            "no converged verdict for {key}:\n{table}"
        );
    }
    assert!(
        terminal.contains("convergence rule: every ST has a 95 % half-width"),
        "{terminal}"
    );
    let v = read("verdicts.parquet");
    let verdicts: Vec<&str> = v
        .column("verdict")
        .unwrap()
        .str()
        .unwrap()
        .iter()
        .map(|x| x.unwrap())
        .collect();
    assert_eq!(verdicts, vec!["converged"; 6]);
    let sobol = read("sobol.parquet");
    let ci = sobol.column("ci_method").unwrap().str().unwrap();
    assert!(ci.iter().all(|c| c == Some("rqmc-student-t(8)")));
}

/// Item 8 of issue 10: each varied parameter's distribution is centred on the base value
/// (the local point is the centre of the global study) and its sd is the data file's sd
/// (one spread for both analyses), and docs/uncertainty.md covers every one of them.
#[test]
fn reference_study_spreads_match_the_data_and_are_centred() {
    let study = grouser::study::load(&root().join("studies/reference.toml")).unwrap();
    let doc = fs::read_to_string(root().join("docs/uncertainty.md")).unwrap();
    assert!(!study.inputs.is_empty());
    for i in &study.inputs {
        let spec = study.registry.specs[i.param];
        let base = study.base.values[i.param];
        let mean = i.dist.mean();
        assert!(
            ((mean - base) / base).abs() < 2e-3,
            "{}: distribution mean {mean} vs base value {base}",
            spec.key
        );
        let sd = i.dist.variance().sqrt();
        let data = study.base.uncertainty[i.param]
            .unwrap_or_else(|| panic!("{}: the data file gives no sd", spec.key));
        assert!(
            ((sd - data) / data).abs() < 0.01,
            "{}: distribution sd {sd} vs data sd {data}",
            spec.key
        );
        assert!(
            doc.contains(&format!("| {}, ", spec.symbol))
                || doc.contains(&format!("| {}, ", spec.key)),
            "docs/uncertainty.md has no row for {} ({})",
            spec.key,
            spec.symbol
        );
    }
    // The local point is the paper's reference point, derived mass included.
    assert_eq!(
        study.base_point(),
        grouser::model::paper::REFERENCE.to_vec()
    );
}

/// The paper's printed Eq. 17 loop can be selected next to the guarded one, and
/// local.parquet and the terminal table say which ran.
#[test]
fn eq17_loop_is_selectable_and_recorded() {
    use polars_io::prelude::*;
    let tmp = TempDir::new("eq17");
    for (lp, label) in [
        ("", "guarded"),
        ("printed", "printed"),
        ("printed-secant", "printed-secant"),
    ] {
        let f = tmp.join(&format!("eq17-{label}.toml"));
        let opt = if lp.is_empty() {
            String::new()
        } else {
            format!(", eq17 = \"{lp}\"")
        };
        fs::write(
            &f,
            format!(
                "[study]\nname = \"e\"\nseed = 1\noutput = \"{label}\"\n[model]\nname = \"paper-2023\"\npreset = \"literal\"\n[base]\nsets = [\"{r}/data/rovers/khm.toml\", \"{r}/data/soils/paper-table2.toml\"]\n[outputs]\nkeep = [\"p\"]\n[design]\nkind = \"local\"\n[analysis]\nlocal = {{ eq17_outputs = [\"p\"]{opt} }}\n",
                r = root().display()
            ),
        )
        .unwrap();
        let o = grouser(tmp.path(), &["local", s(&f)]);
        expect_code(&o, 0, "grouser local");
        assert!(
            stdout(&o).contains(&format!("Eq. 17: the {label} loop")),
            "{}",
            stdout(&o)
        );
        let df = ParquetReader::new(fs::File::open(tmp.join(label).join("local.parquet")).unwrap())
            .finish()
            .unwrap();
        let col = df.column("eq17_loop").unwrap().str().unwrap();
        let out = df.column("output").unwrap().str().unwrap();
        for (v, o) in col.iter().zip(out.iter()) {
            let want = (o == Some("p")).then_some(label);
            assert_eq!(v, want, "{label}: output {o:?}");
        }
    }
}

// ---------------------------------------------------------------------------------------
// Documentation

/// Every repository path cited in docs/, studies/, README.md and ARCHITECTURE.md exists,
/// no file there cites the non-project `../shared`, and every example study in docs/ (a
/// `toml` block with a `[study]` table) validates.
#[test]
fn docs_examples_validate_and_cited_paths_exist() {
    let r = root();
    let mut files: Vec<PathBuf> = vec![r.join("README.md"), r.join("ARCHITECTURE.md")];
    for dir in ["docs", "studies"] {
        for e in fs::read_dir(r.join(dir)).unwrap() {
            let p = e.unwrap().path();
            if p.extension().is_some_and(|x| x == "md" || x == "toml") {
                files.push(p);
            }
        }
    }
    files.sort();
    const TOP: [&str; 8] = [
        "data/", "docs/", "studies/", "src/", "tests/", "scripts/", "benches/", ".ci/",
    ];
    let mut missing = Vec::new();
    for f in &files {
        let text = fs::read_to_string(f).unwrap();
        let rel = f.strip_prefix(&r).unwrap().display().to_string();
        if text.contains("../shared") || text.contains("/work/shared") {
            missing.push(format!(
                "{rel}: cites ../shared, which is not part of the project"
            ));
        }
        // Tokens that start like a repository path (optionally after ../), up to a
        // character that cannot be part of one.
        let bytes = text.as_bytes();
        for (i, _) in text.char_indices() {
            let rest = &text[i..];
            let (ups, after) = {
                let mut k = 0;
                while rest[k..].starts_with("../") {
                    k += 3;
                }
                (k, &rest[k..])
            };
            let Some(top) = TOP.iter().find(|t| after.starts_with(*t)) else {
                continue;
            };
            if i > 0 {
                let prev = bytes[i - 1] as char;
                if prev.is_alphanumeric() || "_-./".contains(prev) {
                    continue;
                }
            }
            let len = after
                .find(|c: char| !(c.is_alphanumeric() || "_-./".contains(c)))
                .unwrap_or(after.len());
            let path = after[..len].trim_end_matches(['.', '/']);
            if path.len() <= top.len() || path.contains("...") {
                continue;
            }
            // ../ paths are relative to the citing file; others to the repository root.
            let base = if ups > 0 {
                f.parent().unwrap().join(&rest[..ups])
            } else {
                r.clone()
            };
            // `studies/rover-*.toml`: a glob, cited correctly when some file matches it.
            if after[len..].starts_with('*') {
                let full = after[..len].to_string();
                let (dir, prefix) = full.rsplit_once('/').unwrap_or(("", full.as_str()));
                let matches = [base.join(dir), r.join(dir)].iter().any(|d| {
                    fs::read_dir(d).is_ok_and(|es| {
                        es.filter_map(Result::ok)
                            .any(|e| e.file_name().to_string_lossy().starts_with(prefix))
                    })
                });
                if !matches {
                    missing.push(format!("{rel}: `{}{full}*` matches no file", &rest[..ups]));
                }
                continue;
            }
            if !base.join(path).exists() && !r.join(path).exists() {
                missing.push(format!("{rel}: `{}{path}` does not exist", &rest[..ups]));
            }
        }
    }
    missing.dedup();
    assert!(missing.is_empty(), "cited paths:\n{}", missing.join("\n"));

    // The example studies of docs/.
    let tmp = TempDir::new("doc-examples");
    let mut n = 0;
    let mut failures = Vec::new();
    for f in files.iter().filter(|f| f.starts_with(r.join("docs"))) {
        let text = fs::read_to_string(f).unwrap();
        for (k, block) in text.split("```toml\n").skip(1).enumerate() {
            let block = &block[..block.find("```").unwrap()];
            if !block.contains("[study]") {
                continue;
            }
            n += 1;
            let study = tmp.join(&format!(
                "{}-{k}.toml",
                f.file_stem().unwrap().to_string_lossy()
            ));
            fs::write(
                &study,
                block.replace("\"../data/", &format!("\"{}/data/", r.display())),
            )
            .unwrap();
            let o = grouser(tmp.path(), &["validate", s(&study)]);
            if code(&o) != Some(0) {
                failures.push(format!("{} block {k}:\n{}", f.display(), stderr(&o)));
            }
        }
    }
    assert!(
        n >= 3,
        "expected the example studies of docs/study-files.md, found {n}"
    );
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// No bundled study produces a physically impossible output without saying so: every
/// study in studies/ runs, and where the run reports physically impossible rows, the study
/// file says so itself. Every study with global indices is converged by its own rule, and
/// what a run prints on stdout fits 100 columns.
#[test]
fn bundled_studies_say_when_outputs_are_physically_impossible() {
    let tmp = TempDir::new("bundled");
    let mut said = Vec::new();
    for e in fs::read_dir(root().join("studies")).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_none_or(|x| x != "toml") {
            continue;
        }
        let text = fs::read_to_string(&p).unwrap();
        if text.contains("[calibration]") {
            continue; // grouser calibrate, not run
        }
        if text.contains("name = \"external\"") {
            continue; // grouser sample / analyze (tests/interop.rs and the external example)
        }
        let name = p.file_stem().unwrap().to_string_lossy().to_string();
        let o = grouser(tmp.path(), &["run", s(&p), "--out", &name]);
        assert!(
            matches!(code(&o), Some(0) | Some(3)),
            "{name}: {:?}\n{}",
            o.status,
            stderr(&o)
        );
        let err = stderr(&o);
        let out = stdout(&o);
        // Bundled studies are sized to converge: a study with global indices (Sobol' or
        // Morris) prints a verdict per ranked output, and every verdict says converged.
        let ranked = out
            .lines()
            .filter(|l| l.contains(": ranked by ST (") || l.contains(": ranked by mu* ("))
            .count();
        if ranked > 0 {
            let verdicts: Vec<&str> = out
                .lines()
                .filter(|l| l.trim_start().starts_with("convergence: "))
                .collect();
            assert_eq!(
                verdicts.len(),
                ranked,
                "{name}: one verdict per ranked output\n{out}"
            );
            assert!(
                verdicts
                    .iter()
                    .all(|v| v.trim_start().starts_with("convergence: converged at n = ")),
                "{name} is not converged by its own rule:\n{out}"
            );
        }
        assert!(out.contains("convergence"), "{name}: no verdict\n{out}");
        // The results on stdout fit 100 columns (tables, verdicts, the run's summary).
        let wide: Vec<&str> = out.lines().filter(|l| l.chars().count() > 100).collect();
        assert!(
            wide.is_empty(),
            "{name}: lines wider than 100 columns:\n{}",
            wide.join("\n")
        );
        if name == "reference" {
            // docs/report-reference.png (shown in the README) is this study's report: its
            // hash, recorded beside it, must be the study's as it is today.
            let recorded = fs::read_to_string(root().join("docs/report-reference.txt")).unwrap();
            let hash = grouser::output::read_metadata(&tmp.join("reference/samples.parquet"))
                .unwrap()
                .into_iter()
                .find(|(k, _)| k == "grouser.study_hash")
                .map(|(_, v)| v)
                .unwrap();
            assert!(
                recorded.contains(&format!("study_hash = {hash}")),
                "docs/report-reference.png shows another version of the reference study: regenerate it as docs/report-reference.txt says"
            );
        }
        if err.contains("physically impossible") {
            assert!(
                text.to_lowercase().contains("physically impossible"),
                "{name} reports physically impossible rows but its study file does not say so:\n{err}"
            );
            said.push(name);
        }
    }
    // The a1 sweep of Fig. 2 has them (a1 <= 0.03) and says so.
    assert_eq!(said, vec!["fig2-a1-sweep".to_string()]);
}

/// `--threads 1` bounds every pool in the process (issue 12): while a run of a Saltelli
/// study with local and Sobol' analyses goes on, its threads (`/proc/PID/task/*/comm`,
/// sampled every few ms) never exceed main + 1 run worker (`grouser-0`) + 1 polars pool
/// thread (`polars-N`) + polars' unmapping thread + the signal thread = 5, besides the
/// plain-progress heartbeat (`progress`, asleep but once an interval). rayon's global
/// pool (unnamed threads, which show the binary's name like main) must never start: the
/// analyses run in the run's pool. Before the fix there were 8 on 2 cores (2 polars, 2
/// global-pool threads); on a 1-core machine only the global-pool part can fail.
#[test]
fn threads_1_bounds_every_pool_including_the_analyses_and_polars() {
    let tmp = TempDir::new("threads");
    let study = tmp.join("threads.toml");
    let sets = format!(
        "[\"{}\", \"{}\"]",
        s(&root().join("data/rovers/khm.toml")),
        s(&root().join("data/soils/paper-table2.toml"))
    );
    fs::write(
        &study,
        format!(
            r#"[study]
name = "threads"
seed = 3

[model]
name = "paper-2023"
preset = "literal"

[base]
sets = {sets}

[vary]
s = {{ dist = "uniform", low = 0.05, high = 0.3 }}
theta_en = {{ dist = "uniform", low = 0.07, high = 0.11 }}
phi = {{ dist = "relative", spread = 0.1 }}
k_x = {{ dist = "relative", spread = 0.1 }}

[design]
kind = "saltelli"
n = 4096
second_order = true
base = "monte-carlo"

[analysis]
local = {{}}
sobol = {{ bootstrap = 200, confidence = 0.95 }}
"#
        ),
    )
    .unwrap();
    let mut cmd = Command::new(BIN);
    cmd.args([
        "run",
        s(&study),
        "--out",
        s(&tmp.join("out")),
        "--threads",
        "1",
    ])
    .current_dir(tmp.path())
    .stdin(Stdio::null())
    .stdout(Stdio::null())
    .stderr(Stdio::null());
    for (var, _) in std::env::vars() {
        if var.starts_with("SLURM_") || var == "POLARS_MAX_THREADS" || var == "RAYON_NUM_THREADS" {
            cmd.env_remove(var);
        }
    }
    /// Kills the run if an assertion fails while it goes on.
    struct Kill(std::process::Child);
    impl Drop for Kill {
        fn drop(&mut self) {
            let _ = self.0.kill();
            let _ = self.0.wait();
        }
    }
    let mut run = Kill(cmd.spawn().expect("run grouser"));
    let child = &mut run.0;
    let tasks = PathBuf::from(format!("/proc/{}/task", child.id()));
    let numbered = |names: &[String], prefix: &str| {
        names
            .iter()
            .filter(|n| {
                n.strip_prefix(prefix)
                    .is_some_and(|r| !r.is_empty() && r.bytes().all(|b| b.is_ascii_digit()))
            })
            .count()
    };
    let pid = child.id().to_string();
    let mut kept: std::collections::HashMap<String, (String, Instant)> = Default::default();
    let (mut samples, mut worst, mut saw_worker) = (0, Vec::new(), false);
    while child.try_wait().unwrap().is_none() {
        let threads: Vec<(String, String)> = fs::read_dir(&tasks)
            .into_iter()
            .flatten()
            .flatten()
            .filter_map(|t| {
                let comm = fs::read_to_string(t.path().join("comm")).ok()?;
                Some((
                    t.file_name().to_string_lossy().to_string(),
                    comm.trim().to_string(),
                ))
            })
            .collect();
        if threads.is_empty() {
            continue; // exited between try_wait and read_dir
        }
        samples += 1;
        // A new thread shows its creator's name until it names itself (later under load):
        // a thread counts under the name it has kept for 30 ms (tid -> (name, since)).
        let now = Instant::now();
        for (tid, n) in &threads {
            let e = kept.entry(tid.clone()).or_insert((n.clone(), now));
            if e.0 != *n {
                *e = (n.clone(), now);
            }
        }
        let settled = |tid: &String| now.duration_since(kept[tid].1) >= Duration::from_millis(30);
        let names: Vec<String> = threads
            .iter()
            .filter(|(tid, _)| settled(tid))
            .map(|(tid, _)| kept[tid].0.clone())
            .collect();
        let unnamed = threads
            .iter()
            .filter(|(tid, _)| *tid != pid && settled(tid) && kept[tid].0 == "grouser")
            .count();
        saw_worker |= numbered(&names, "grouser-") == 1;
        // The plain-progress heartbeat (stderr is not a terminal here) and the thread that
        // fsyncs and renames committed chunks (`commit`) compute nothing.
        let named = |name: &str| threads.iter().filter(|(_, n)| n == name).count();
        let (beat, commit) = (named("progress"), named("commit"));
        assert!(
            numbered(&names, "grouser-") <= 1
                && numbered(&names, "polars-") <= 1
                && unnamed == 0
                && beat <= 1
                && commit <= 1
                && threads.len() - beat - commit <= 5,
            "--threads 1 but these threads run at once: {threads:?}"
        );
        if names.len() > worst.len() {
            worst = names;
        }
        std::thread::sleep(Duration::from_millis(3));
    }
    assert!(child.wait().unwrap().success());
    assert!(
        samples >= 20 && saw_worker,
        "the run was sampled {samples} times (worker seen: {saw_worker}); most threads seen: {worst:?}"
    );
}

/// `grouser completions` and `grouser man` print what their names say, and a reader that
/// closes the pipe early (`grouser completions bash | head`) ends the process quietly, by
/// SIGPIPE as for any Unix filter, not by a panic (exit 101) in the write.
#[test]
fn completions_and_man_page_print_and_a_closed_pipe_is_not_a_panic() {
    let o = Command::new(BIN)
        .args(["completions", "bash"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(0));
    assert!(stdout(&o).contains("_grouser()") && stdout(&o).contains("complete -F _grouser"));
    let o = Command::new(BIN).arg("man").output().unwrap();
    assert_eq!(o.status.code(), Some(0));
    assert!(stdout(&o).contains(".TH grouser 1"), "{}", stdout(&o));
    for args in [&["completions", "bash"][..], &["man"][..]] {
        // A pipe whose reader is closed before grouser starts: every write fails (EPIPE).
        let (reader, writer) = std::io::pipe().unwrap();
        drop(reader);
        let o = Command::new(BIN)
            .args(args)
            .stdout(writer)
            .stderr(Stdio::piped())
            .output()
            .unwrap();
        use std::os::unix::process::ExitStatusExt;
        assert!(
            o.status.signal() == Some(13),
            "{args:?} into a closed pipe: {:?}\n{}",
            o.status,
            stderr(&o)
        );
        assert!(!stderr(&o).contains("panicked"), "{}", stderr(&o));
    }
}

/// `--version` names the commit the binary was built from: in a git checkout of this
/// package, the checkout's HEAD (with `-dirty` for uncommitted changes), taken when cargo
/// runs the build script in this checkout.
#[test]
fn version_names_the_checkouts_commit() {
    let tmp = TempDir::new("version");
    let o = grouser(tmp.path(), &["--version"]);
    expect_code(&o, 0, "--version");
    let v = stdout(&o);
    let git = |args: &[&str]| {
        Command::new("git")
            .args(args)
            .current_dir(root())
            .output()
            .ok()
            .filter(|o| o.status.success())
            .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
    };
    let top = git(&["rev-parse", "--show-toplevel"]);
    let here = root().canonicalize().unwrap();
    match (top, git(&["rev-parse", "--short=12", "HEAD"])) {
        (Some(top), Some(head)) if Path::new(&top).canonicalize().unwrap() == here => {
            assert!(
                v.contains(&format!("(commit {head}")),
                "{v} is not built from {head}"
            );
        }
        // Not a git checkout of this package (a source tarball): the commit is unknown
        // unless the packager set GROUSER_GIT_COMMIT.
        _ => assert!(v.starts_with("grouser "), "{v}"),
    }
}
