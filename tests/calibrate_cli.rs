//! `grouser calibrate` end to end on the bundled calibration study: the grousered wheel at
//! β = 0 reaches the acceptance (RMS drawbar-pull error ≤ 0.5 N, max ≤ 1.0 N), the report
//! lists the validation sets, and the tables are written.

use std::process::Command;

#[test]
fn calibrate_command_fits_the_grousered_wheel() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let out = std::env::temp_dir().join(format!("grouser-cal-{}", std::process::id()));
    let r = Command::new(env!("CARGO_BIN_EXE_grouser"))
        .arg("calibrate")
        .arg(root.join("studies/wong-calibrate-grouser.toml"))
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&r.stdout).to_string();
    assert!(
        r.status.success(),
        "{text}{}",
        String::from_utf8_lossy(&r.stderr)
    );
    let fit = text
        .lines()
        .find(|l| l.starts_with("fit "))
        .expect("a fit line");
    let f: Vec<f64> = fit
        .split_whitespace()
        .skip(1)
        .map(|v| v.parse().unwrap())
        .collect();
    assert_eq!(f[0], 15.0, "15 trials");
    assert!(f[1] <= 0.5, "DP rms {} N", f[1]);
    assert!(f[2] <= 1.0, "DP max {} N", f[2]);
    assert!(text.contains("validate: wheel smooth"), "{text}");
    assert!(text.contains("held-out slip levels"), "{text}");
    assert!(out.join("calibration.parquet").exists());
    assert!(out.join("calibration-residuals.parquet").exists());
    let _ = std::fs::remove_dir_all(&out);
}
