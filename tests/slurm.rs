//! End-to-end test on a real local Slurm cluster: runs `scripts/slurm/integration-test.sh`
//! with the grouser binary cargo just built (`GROUSER_BIN`), streams its output, and
//! asserts that it exits 0.
//!
//! The script starts the cluster itself (`start-local.sh` installs Slurm with apt when it is
//! missing; that needs root and network, as in CI), so the test is `#[ignore]`d: a plain
//! `cargo test --release` lists it as ignored with the reason, and the full suite
//! (`cargo test --release -- --include-ignored`, what `.ci/run` runs) runs it, where it
//! FAILS, never skips, when Slurm cannot be installed or started. It takes about 30-45 s;
//! run it alone with `cargo test --release --test slurm -- --include-ignored`.

use std::io::{BufRead, BufReader, Read, Write};
use std::path::Path;
use std::process::{Command, Stdio};
use std::sync::{Arc, Mutex};
use std::thread;
use std::time::{Duration, Instant};

/// The whole script must finish well within this (it normally takes under a minute, plus up to 300 s waiting for another run's lock).
const TIMEOUT: Duration = Duration::from_secs(900);

/// Copy `src` line by line to this process's real stderr (not captured by the test
/// harness, so the output streams live) and keep every line for the failure message.
fn pump(src: impl Read + Send + 'static, log: Arc<Mutex<Vec<String>>>) -> thread::JoinHandle<()> {
    thread::spawn(move || {
        for line in BufReader::new(src).lines() {
            let Ok(line) = line else { break };
            let mut err = std::io::stderr().lock();
            let _ = writeln!(err, "{line}");
            log.lock().unwrap().push(line);
        }
    })
}

#[test]
#[ignore = "needs root and network: installs Slurm with apt and starts a local cluster; the full suite runs it: cargo test --release -- --include-ignored (bash .ci/run)"]
fn slurm_integration() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let script = root.join("scripts/slurm/integration-test.sh");
    let bin = env!("CARGO_BIN_EXE_grouser");
    assert!(script.is_file(), "{} is missing", script.display());
    assert!(
        Path::new(bin).is_file(),
        "the grouser binary {bin} is missing"
    );

    let mut child = Command::new("bash")
        .arg(&script)
        .current_dir(root)
        .env("GROUSER_BIN", bin)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap_or_else(|e| panic!("cannot run bash {}: {e}", script.display()));
    let log = Arc::new(Mutex::new(Vec::new()));
    let out = pump(child.stdout.take().unwrap(), log.clone());
    let err = pump(child.stderr.take().unwrap(), log.clone());

    let started = Instant::now();
    let status = loop {
        if let Some(status) = child.try_wait().expect("waiting for integration-test.sh") {
            break status;
        }
        if started.elapsed() > TIMEOUT {
            // SIGTERM first: the script's trap then stops the cluster it started.
            let _ = Command::new("kill")
                .arg("-TERM")
                .arg(child.id().to_string())
                .status();
            let deadline = Instant::now() + Duration::from_secs(60);
            while child.try_wait().ok().flatten().is_none() && Instant::now() < deadline {
                thread::sleep(Duration::from_millis(200));
            }
            let _ = child.kill();
            let _ = child.wait();
            panic!("integration-test.sh did not finish within {TIMEOUT:?} and was stopped");
        }
        thread::sleep(Duration::from_millis(100));
    };
    out.join().unwrap();
    err.join().unwrap();

    let lines = log.lock().unwrap();
    let failures: Vec<&String> = lines.iter().filter(|l| l.contains("FAIL")).collect();
    let last = lines
        .iter()
        .rev()
        .find(|l| l.ends_with(" failed"))
        .cloned()
        .unwrap_or_default();
    assert!(
        status.success(),
        "scripts/slurm/integration-test.sh failed ({status}): {last}\n{}\n(full output above)",
        failures
            .iter()
            .map(|l| l.as_str())
            .collect::<Vec<_>>()
            .join("\n")
    );
    assert!(
        last.ends_with(", 0 failed"),
        "unexpected summary line: '{last}'"
    );
}
