//! grouser's Parquet files read the same in pandas (pyarrow engine) and polars: builds (or
//! reuses) the project's venv with `scripts/pyenv.sh`, runs two small studies, and runs
//! `scripts/check_parquet.py` on their output directories. Building the venv needs network
//! once, so the tests are `#[ignore]`d in a plain `cargo test` (listed with the reason) and
//! run by the full suite (`cargo test --release -- --include-ignored`): there nothing is
//! skipped, and if the venv cannot be created the test fails with pyenv.sh's output.

mod common;

use common::{BIN, TempDir, root};
use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

fn text(o: &Output) -> String {
    format!(
        "--- stdout\n{}\n--- stderr\n{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

fn s(p: &Path) -> &str {
    p.to_str().expect("utf-8 path")
}

/// The venv's python, from the last stdout line of `bash scripts/pyenv.sh`.
fn venv_python() -> PathBuf {
    let o = Command::new("bash")
        .arg(root().join("scripts/pyenv.sh"))
        .current_dir(root())
        .stdin(Stdio::null())
        .output()
        .expect("run bash scripts/pyenv.sh");
    assert!(
        o.status.success(),
        "scripts/pyenv.sh could not create the venv ({}):\n{}",
        o.status,
        text(&o)
    );
    let out = String::from_utf8_lossy(&o.stdout);
    let py = PathBuf::from(out.lines().last().unwrap_or_default().trim());
    assert!(
        py.is_file(),
        "pyenv.sh's last line is not the venv python: {py:?}\n{}",
        text(&o)
    );
    py
}

/// Run a study, keeping its chunks (the checker must reject one).
fn run_study(study: &Path, out: &Path, want: i32) {
    let o = Command::new(BIN)
        .args(["run", s(study), "--out", s(out), "--keep-chunks"])
        .current_dir(out.parent().unwrap())
        .stdin(Stdio::null())
        .output()
        .expect("run grouser");
    assert_eq!(
        o.status.code(),
        Some(want),
        "grouser run {}:\n{}",
        study.display(),
        text(&o)
    );
}

fn check(py: &Path, dirs: &[&Path]) -> Output {
    let mut cmd = Command::new(py);
    cmd.arg(root().join("scripts/check_parquet.py"));
    for d in dirs {
        cmd.arg(d);
    }
    cmd.stdin(Stdio::null())
        .output()
        .expect("run check_parquet.py")
}

#[test]
#[ignore = "needs network once: builds the Python venv from PyPI (scripts/pyenv.sh); the full suite runs it: cargo test --release -- --include-ignored (bash .ci/run)"]
fn pandas_and_polars_read_grouser_files_alike() {
    let py = venv_python();
    let tmp = TempDir::new("interop");
    // A Saltelli study with local.parquet, and a sweep with failed rows (null outputs).
    let small = tmp.0.join("small");
    let fig3 = tmp.0.join("fig3");
    run_study(&root().join("tests/studies/small.toml"), &small, 0);
    run_study(&root().join("studies/fig3-mass-sweep.toml"), &fig3, 3);

    let o = check(&py, &[&small, &fig3]);
    assert!(o.status.success(), "check_parquet.py failed:\n{}", text(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    for f in [
        small.join("samples.parquet"),
        small.join("local.parquet"),
        fig3.join("samples.parquet"),
    ] {
        assert!(
            out.contains(&format!("ok: {}", f.display())),
            "{} not checked:\n{}",
            f.display(),
            text(&o)
        );
    }
    assert!(out.contains("check_parquet: 3 file(s) ok"), "{}", text(&o));

    // The checker fails loudly on a file without grouser's metadata (a checkpoint chunk).
    let bare = tmp.0.join("bare");
    fs::create_dir_all(&bare).unwrap();
    fs::copy(
        small.join("chunks/chunk-00000000.parquet"),
        bare.join("samples.parquet"),
    )
    .unwrap();
    let o = check(&py, &[&bare]);
    assert_eq!(
        o.status.code(),
        Some(1),
        "check_parquet.py must reject a file without metadata:\n{}",
        text(&o)
    );
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("grouser.study_hash"),
        "{}",
        text(&o)
    );

    // And on a directory with no Parquet files at all.
    let empty = tmp.0.join("empty");
    fs::create_dir_all(&empty).unwrap();
    let o = check(&py, &[&empty]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
}

/// The README's notebook recipes (scripts/examples/*.py) run as written against a fresh
/// run, and the matplotlib figure is written.
#[test]
#[ignore = "needs network once: builds the Python venv from PyPI (scripts/pyenv.sh); the full suite runs it: cargo test --release -- --include-ignored (bash .ci/run)"]
fn notebook_examples_run_against_a_fresh_run() {
    let py = venv_python();
    let tmp = TempDir::new("examples");
    let run = tmp.0.join("run");
    run_study(&root().join("tests/studies/report.toml"), &run, 0);
    let mut scripts: Vec<PathBuf> = fs::read_dir(root().join("scripts/examples"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "py"))
        .collect();
    scripts.sort();
    assert!(scripts.len() >= 3, "{scripts:?}");
    for script in &scripts {
        let o = Command::new(&py)
            .arg(script)
            .arg(&run)
            .env("MPLBACKEND", "Agg")
            .env("MPLCONFIGDIR", tmp.0.join("mpl"))
            .stdin(Stdio::null())
            .output()
            .expect("run an example");
        assert!(
            o.status.success(),
            "{} failed:\n{}",
            script.display(),
            text(&o)
        );
    }
    let png = run.join("sobol-matplotlib.png");
    let size = fs::metadata(&png).map(|m| m.len()).unwrap_or(0);
    assert!(
        size > 10_000,
        "{} is missing or empty ({size} bytes)",
        png.display()
    );
}

/// `scripts/examples/external/external_wheel.py`: an external model (NumPy) driven end to end
/// through `grouser sample` (CSV, .npy) and `grouser analyze`, as a user would.
#[test]
#[ignore = "needs network once: builds the Python venv from PyPI (scripts/pyenv.sh); the full suite runs it: cargo test --release -- --include-ignored (bash .ci/run)"]
fn external_model_example_runs_end_to_end() {
    let py = venv_python();
    let tmp = TempDir::new("external");
    let o = Command::new(&py)
        .arg(root().join("scripts/examples/external/external_wheel.py"))
        .arg(BIN)
        .arg(&tmp.0)
        .current_dir(root())
        .stdin(Stdio::null())
        .output()
        .expect("run external_wheel.py");
    assert!(
        o.status.success(),
        "external_wheel.py failed:\n{}",
        text(&o)
    );
    assert!(
        String::from_utf8_lossy(&o.stdout).contains("external model example: ok"),
        "{}",
        text(&o)
    );
}
