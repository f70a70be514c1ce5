//! `grouser calibrate` end to end on the bundled calibration study: the joint drawbar-pull
//! and sinkage fit regularised towards published values is identified and exits 0, reports
//! the held-out errors next to the fit, and writes residuals keyed by the measured trials;
//! the same study fitting drawbar pull alone without priors reports what the data do not
//! determine and exits 3, and with `refit = "identifiable"` refits until the data determine
//! every refitted parameter.

mod common;

use polars_io::prelude::*;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn calibrate(study: &Path, out: &Path) -> (Output, String) {
    let r = Command::new(env!("CARGO_BIN_EXE_grouser"))
        .arg("calibrate")
        .arg(study)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap();
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&r.stdout),
        String::from_utf8_lossy(&r.stderr)
    );
    (r, text)
}

/// The numbers of the error table's row `label`: n, DP rms, DP max, z rms, z max.
fn row(text: &str, label: &str) -> Vec<f64> {
    let line = text
        .lines()
        .find(|l| l.starts_with(label))
        .unwrap_or_else(|| panic!("no `{label}` row in\n{text}"));
    line[label.len()..]
        .split_whitespace()
        .map(|v| v.parse().unwrap())
        .collect()
}

fn value(text: &str, key: &str) -> f64 {
    let line = text
        .lines()
        .find(|l| l.split_whitespace().next() == Some(key) && l.contains('e'))
        .unwrap_or_else(|| panic!("no parameter row {key} in\n{text}"));
    line.split_whitespace().nth(1).unwrap().parse().unwrap()
}

struct Tmp(PathBuf);
impl Drop for Tmp {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

#[test]
fn calibrate_command_fits_the_grousered_wheel() {
    let tmp = Tmp(std::env::temp_dir().join(format!("grouser-cal-{}", std::process::id())));
    std::fs::create_dir_all(&tmp.0).unwrap();
    let study = root().join("studies/wong-calibrate-grouser.toml");
    let (r, text) = calibrate(&study, &tmp.0.join("joint"));
    assert!(r.status.success(), "{text}");
    // Joint DP and sinkage fit, the sinkage up to its reference offset.
    let fit = row(&text, "fit ");
    assert_eq!(fit[0], 15.0, "15 trials");
    assert!(
        fit[1] <= 0.7 && fit[2] <= 1.1,
        "DP rms {} max {} N",
        fit[1],
        fit[2]
    );
    assert!(fit[3] <= 2.0, "z rms {} mm", fit[3]);
    assert!(
        text.contains("reference: model − measured offset"),
        "{text}"
    );
    // Held out next to the fit, and the validation sets.
    assert!(
        text.lines()
            .nth(1)
            .unwrap()
            .contains("held out (leave one slip level out): DP RMS"),
        "{text}"
    );
    assert!(text.contains("validate: wheel smooth"), "{text}");
    assert!(row(&text, "held-out slip levels")[0] == 15.0, "{text}");
    // What the data do not fix is held by the priors, and said so; a1, a2 land near
    // Wong & Reece's sands (c1 0.18-0.43, c2 0.32).
    assert!(text.contains("held by a prior"), "{text}");
    assert!(text.contains("determined by its prior instead"), "{text}");
    let (a1, a2) = (value(&text, "a1"), value(&text, "a2"));
    assert!(
        (0.15..=0.5).contains(&a1) && (0.15..=0.6).contains(&a2),
        "a1 {a1}, a2 {a2}"
    );

    // Residuals are keyed by the measured data's own identifiers: every row joins to
    // exactly one trial of the CSV, and its measured DP is that trial's.
    let df = ParquetReader::new(
        std::fs::File::open(tmp.0.join("joint/calibration-residuals.parquet")).unwrap(),
    )
    .finish()
    .unwrap();
    let csv = grouser::analysis::calibrate::parse_single_wheel_csv(
        &std::fs::read_to_string(root().join("data/measurements/pavlov-johnson-single-wheel.csv"))
            .unwrap(),
    )
    .unwrap();
    let s = |c: &str| -> Vec<String> {
        df.column(c)
            .unwrap()
            .str()
            .unwrap()
            .iter()
            .map(|v| v.unwrap().to_string())
            .collect()
    };
    let f = |c: &str| -> Vec<f64> {
        df.column(c)
            .unwrap()
            .f64()
            .unwrap()
            .iter()
            .map(|v| v.unwrap())
            .collect()
    };
    let u = |c: &str| -> Vec<u32> {
        df.column(c)
            .unwrap()
            .u32()
            .unwrap()
            .iter()
            .map(|v| v.unwrap())
            .collect()
    };
    let (trial, line) = (u("trial"), u("line"));
    let (set, wheel, output) = (s("set"), s("wheel"), s("output"));
    let (beta, vry, slip, measured) = (f("beta_deg"), f("Vry_mm_s"), f("slip"), f("measured"));
    let mut seen = std::collections::HashSet::new();
    for i in 0..df.height() {
        // `line` is unique; the other key columns say which trial it is (they alone are
        // not unique: replicates at s = -1 repeat every column but the line).
        let m: Vec<_> = csv.iter().filter(|t| t.line == line[i]).collect();
        assert_eq!(
            m.len(),
            1,
            "row {i}: line {} joins {} trials",
            line[i],
            m.len()
        );
        let t = m[0];
        assert!(
            t.wheel == wheel[i]
                && t.beta_deg == beta[i]
                && t.vry_mm_s == vry[i]
                && t.trial == trial[i]
                && t.slip == slip[i],
            "row {i}: key columns disagree with line {}",
            line[i]
        );
        if output[i] == "DP_N" {
            assert_eq!(measured[i], m[0].fx_n, "row {i}");
        }
        assert!(
            seen.insert((set[i].clone(), output[i].clone(), line[i])),
            "row {i}: the key repeats within its set"
        );
    }

    // The same study fitting DP alone without priors: not identified, says why, exits 3.
    let text_dp = std::fs::read_to_string(&study)
        .unwrap()
        .replace(
            "targets = { DP = 0.33, z = 0.002 }",
            "targets = { DP = 0.33 }",
        )
        .replace("free_offset = [\"z\"]\n", "")
        .replace("fit.c = [0.0, 5000.0]", "fit.c = [0.0, 1000.0]")
        .replace("fit.a1 = [0.05, 0.95]", "fit.a1 = [0.2, 0.7]")
        .replace("fit.a2 = [-0.5, 0.8]", "fit.a2 = [0.0, 0.6]")
        .lines()
        .filter(|l| !l.starts_with("prior."))
        .collect::<Vec<_>>()
        .join("\n")
        .replace("\"../data/", &format!("\"{}/data/", root().display()));
    let dp_only = tmp.0.join("dp-only.toml");
    std::fs::write(&dp_only, text_dp).unwrap();
    let (r, text) = calibrate(&dp_only, &tmp.0.join("dp"));
    assert_eq!(r.status.code(), Some(3), "{text}");
    assert!(
        text.contains("IDENTIFIABILITY: the data do not determine"),
        "{text}"
    );
    for k in ["c", "a1", "a2"] {
        assert!(
            text.lines()
                .any(|l| l.trim_start().starts_with(k) && l.contains("on its bound")),
            "{k} not reported on its bound:\n{text}"
        );
    }
    assert!(text.contains("condition number"), "{text}");
    assert!(text.contains("identifiable subset:"), "{text}");
    let fit = row(&text, "fit ");
    assert!(
        fit[1] <= 0.5 && fit[2] <= 1.0,
        "DP-only: rms {} max {}",
        fit[1],
        fit[2]
    );

    // refit = "identifiable": the subset is refitted, again without what a refit leaves
    // undetermined, until the data determine every refitted parameter; then exit 0, and
    // calibration.parquet marks exactly the refitted parameters as fitted.
    let refit = tmp.0.join("dp-refit.toml");
    std::fs::write(
        &refit,
        std::fs::read_to_string(&dp_only)
            .unwrap()
            .replace("[calibration]", "[calibration]\nrefit = \"identifiable\""),
    )
    .unwrap();
    let (r, text) = calibrate(&refit, &tmp.0.join("dp-refit"));
    assert_eq!(r.status.code(), Some(0), "{text}");
    let line = text
        .lines()
        .find(|l| l.starts_with("refit of the identifiable subset ("))
        .unwrap_or_else(|| panic!("no refit line:\n{text}"));
    let subset: Vec<&str> = line["refit of the identifiable subset (".len()..]
        .split(')')
        .next()
        .unwrap()
        .split(", ")
        .collect();
    assert!(!subset.is_empty() && subset.len() < 7, "{line}");
    assert!(
        text.contains(&format!(
            "identifiability: the data determine all {} fitted parameters",
            subset.len()
        )),
        "{text}"
    );
    let cal = grouser::output::read(&tmp.0.join("dp-refit/calibration.parquet")).unwrap();
    let col = |name: &str| common::strings(&cal, name);
    assert_eq!(cal.height(), 7, "every parameter of the full fit is listed");
    let mut got: Vec<String> = col("parameter")
        .into_iter()
        .zip(col("fitted"))
        .filter(|(_, f)| f == "true")
        .map(|(p, _)| p)
        .collect();
    got.sort();
    let mut want: Vec<String> = subset.iter().map(|s| s.to_string()).collect();
    want.sort();
    assert_eq!(got, want, "calibration.parquet's fitted parameters");
}
