//! Golden files: the committed paper-reproduction report must be exactly what
//! `grouser reproduce --write` produces now.

use std::process::Command;

#[test]
fn paper_reproduction_report_is_current() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let tmp = std::env::temp_dir().join(format!("grouser-golden-{}", std::process::id()));
    std::fs::create_dir_all(&tmp).unwrap();
    let out = tmp.join("paper-reproduction.md");
    let st = Command::new(env!("CARGO_BIN_EXE_grouser"))
        .args(["reproduce", "--write"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        st.status.success(),
        "{}",
        String::from_utf8_lossy(&st.stderr)
    );
    let fresh = std::fs::read_to_string(&out).unwrap();
    let committed = std::fs::read_to_string(root.join("docs/paper-reproduction.md")).unwrap();
    std::fs::remove_dir_all(&tmp).ok();
    assert!(
        fresh == committed,
        "docs/paper-reproduction.md is out of date: regenerate it with `cargo run --release -- reproduce --write docs/paper-reproduction.md`"
    );
    // The terminal table names the calibration and both readings' rank correlations.
    let term = String::from_utf8_lossy(&st.stdout);
    assert!(term.contains("Spearman"), "{term}");
    assert!(term.contains("calibrated on"), "{term}");
}
