//! Bring-your-own-model check against SALib: `grouser sample` → NumPy model → `grouser
//! analyze`, compared with SALib 1.6's `sobol.analyze` on the same rows (S1, ST, S2 to
//! 1e-10). Creates the project's venv with `scripts/pyenv.sh` (network, once), so the
//! tests are `#[ignore]`d in a plain `cargo test` and run by the full suite
//! (`cargo test --release -- --include-ignored`), where they fail loudly if it cannot.
//! Offline, SALib's own rows and indices from a committed fixture (tests/data/salib/) are
//! analysed in every plain `cargo test`.

mod common;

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

/// Offline, without Python: SALib's own Saltelli rows (tests/data/salib/, written by
/// `scripts/make_salib_fixture.py` with SALib 1.6's `SALib.sample.sobol`), the study imported
/// from the same ProblemSpec (`grouser salib import`), and `grouser analyze --design X.npy
/// --outputs Y.npy` give SALib's `sobol.analyze` point estimates to 1e-10: S1 (Saltelli
/// 2010), ST (Jansen) and S2 on the plain problem, S1 and ST of the groups on the grouped one.
#[test]
fn salib_designs_from_the_fixture_give_salibs_indices() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let tmp = common::TempDir::new("salib-fixture");
    for (case, second) in [("plain", true), ("grouped", false)] {
        let data = root.join("tests/data/salib").join(case);
        let study = tmp.join(&format!("{case}.toml"));
        let mut args = vec![
            "salib".to_string(),
            "import".into(),
            data.join("problem.json").display().to_string(),
            "--out".into(),
            study.display().to_string(),
            "--n".into(),
            "256".into(),
        ];
        if !second {
            args.push("--first-order-only".into());
        }
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        common::expect_code(&common::grouser(tmp.path(), &args), 0, "salib import");
        let out = tmp.join(&format!("{case}-out"));
        let o = common::grouser(
            tmp.path(),
            &[
                "analyze",
                common::s(&study),
                "--design",
                common::s(&data.join("X.npy")),
                "--outputs",
                common::s(&data.join("Y.npy")),
                "--out",
                common::s(&out),
            ],
        );
        common::expect_code(&o, 0, "analyze SALib's rows");
        assert!(
            common::stderr(&o).contains("is not grouser's design of this study"),
            "{}",
            common::stderr(&o)
        );
        let df = grouser::output::read(&out.join("sobol.parquet")).unwrap();
        let col = |c: &str| common::strings(&df, c);
        let (param, measure, method) = (col("parameter"), col("measure"), col("method"));
        let est: Vec<f64> = df
            .column("estimate")
            .unwrap()
            .f64()
            .unwrap()
            .iter()
            .map(|v| v.unwrap_or(f64::NAN))
            .collect();
        let want = std::fs::read_to_string(data.join("indices.csv")).unwrap();
        let mut checked = 0;
        for line in want.lines().skip(1) {
            let f: Vec<&str> = line.split(',').collect();
            let (p, m, v) = (f[0], f[1], f[2].parse::<f64>().unwrap());
            let method_of = match m {
                "S1" => "saltelli-2010",
                "ST" => "jansen-1999",
                _ => "saltelli-2002",
            };
            let i = (0..df.height())
                .find(|&i| {
                    param[i] == p && measure[i] == m && (m == "S2" || method[i] == method_of)
                })
                .unwrap_or_else(|| panic!("{case}: no {m} of {p} in sobol.parquet"));
            assert!(
                (est[i] - v).abs() <= 1e-10,
                "{case}: {m}[{p}] = {} against SALib's {v}",
                est[i]
            );
            checked += 1;
        }
        assert_eq!(checked, if second { 9 } else { 4 }, "{case}");
    }
}
