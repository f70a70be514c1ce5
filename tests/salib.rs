//! Bring-your-own-model check against SALib: `grouser sample` → NumPy model → `grouser
//! analyze`, compared with SALib 1.6's `sobol.analyze` on the same rows (S1, ST, S2 to
//! 1e-10). Creates the project's venv with `scripts/pyenv.sh` (network, once), so the
//! tests are `#[ignore]`d in a plain `cargo test` and run by the full suite
//! (`cargo test --release -- --include-ignored`), where they fail loudly if it cannot.

use std::path::Path;
use std::process::Command;

#[test]
#[ignore = "needs network once: builds the Python venv from PyPI (scripts/pyenv.sh); the full suite runs it: cargo test --release -- --include-ignored (bash .ci/run)"]
fn grouser_matches_salib_on_the_same_design_and_outputs() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let venv = Command::new("bash")
        .arg(root.join("scripts/pyenv.sh"))
        .output()
        .expect("bash runs");
    assert!(
        venv.status.success(),
        "scripts/pyenv.sh failed: cannot create the Python venv for the SALib check\n{}",
        String::from_utf8_lossy(&venv.stderr)
    );
    let stdout = String::from_utf8_lossy(&venv.stdout);
    let python = stdout
        .lines()
        .last()
        .expect("pyenv.sh prints the python path")
        .trim()
        .to_string();
    let out = Command::new(&python)
        .arg(root.join("scripts/salib_compare.py"))
        .arg(env!("CARGO_BIN_EXE_grouser"))
        .output()
        .expect("python runs");
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    println!("{text}");
    assert!(out.status.success(), "SALib comparison failed:\n{text}");
    assert!(text.contains("agree"), "{text}");
}
