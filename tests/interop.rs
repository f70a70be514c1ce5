//! Interchange from the command line: an external model (`[inputs]`, named outputs),
//! `[vary]` units, `sample`/`analyze` in CSV and `.npy`, analyze's own folder and the
//! outputs' hash, SALib ProblemSpec import and export, and correlated inputs refused by
//! Sobol'. No network, no Python: these run in a plain `cargo test`.

mod common;

use common::{TempDir, expect_code, grouser, s, stderr};
use grouser::output::files::sha256_hex;
use grouser::output::read_metadata;
use std::fs;
use std::path::Path;

/// An external model y = a + 2 b (+ a width in mm), written as a study in `dir`.
fn external_study(dir: &Path, design: &str, extra: &str) -> String {
    let text = format!(
        r#"[study]
name = "ext"
seed = 5
output = "{out}"

[model]
name = "external"
outputs = {{ y = "N", z = "m" }}

[inputs]
b = {{ unit = "1", domain = [0.0, 1.0] }}
a = {{ unit = "1", domain = [0.0, 1.0] }}
w = {{ unit = "m", domain = "positive", value = 0.1, description = "wheel width" }}

[vary]
a = {{ dist = "uniform", low = 0.0, high = 1.0 }}
b = {{ dist = "uniform", low = 0.0, high = 1.0 }}
w = {{ dist = "uniform", low = 80, high = 160, unit = "mm" }}

{design}
{extra}
"#,
        out = s(&dir.join("runs"))
    );
    let p = dir.join("ext.toml");
    fs::write(&p, text).unwrap();
    p.to_string_lossy().into_owned()
}

const SALTELLI: &str =
    "[design]\nkind = \"saltelli\"\nn = 256\nsecond_order = false\n\n[analysis]\nsobol = {}";

/// The CSV rows of a design: header names and one Vec<String> per row.
fn csv(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let head = lines.next().unwrap().split(',').map(String::from).collect();
    let rows = lines
        .map(|l| l.split(',').map(String::from).collect())
        .collect();
    (head, rows)
}

#[test]
fn an_external_model_is_sampled_in_its_inputs_order_with_units_converted_once() {
    let t = TempDir::new("ext-sample");
    let study = external_study(t.path(), SALTELLI, "");
    let o = grouser(t.path(), &["validate", &study]);
    expect_code(&o, 0, "validate");
    assert!(
        String::from_utf8_lossy(&o.stdout).contains("external model"),
        "{}",
        String::from_utf8_lossy(&o.stdout)
    );

    let csv_path = t.join("design.csv");
    expect_code(
        &grouser(t.path(), &["sample", &study, "--out", s(&csv_path)]),
        0,
        "sample csv",
    );
    let (head, rows) = csv(&csv_path);
    // [inputs] order (b, a, w), not TOML's sorted [vary] order; SI units in the names.
    assert_eq!(
        head,
        ["sample", "block", "b", "a", "w_m", "status", "reason"],
        "{head:?}"
    );
    assert_eq!(rows.len(), 256 * 5);
    let w: Vec<f64> = rows.iter().map(|r| r[4].parse().unwrap()).collect();
    assert!(
        w.iter().all(|&x| (0.08..=0.16).contains(&x)),
        "w given in mm is sampled in metres"
    );

    let npy_path = t.join("design.npy");
    expect_code(
        &grouser(t.path(), &["sample", &study, "--out", s(&npy_path)]),
        0,
        "sample npy",
    );
    let a = grouser::tables::decode_npy(&fs::read(&npy_path).unwrap()).unwrap();
    assert_eq!((a.rows, a.cols), (256 * 5, 3));
    assert_eq!(a.column(2), w, "the .npy holds the CSV's values exactly");

    // The Parquet design records the unit the study gave and the factor to SI.
    let pq = t.join("design.parquet");
    expect_code(
        &grouser(t.path(), &["sample", &study, "--out", s(&pq)]),
        0,
        "sample parquet",
    );
    let md = read_metadata(&pq).unwrap();
    let doc: serde_json::Value =
        serde_json::from_str(&md.iter().find(|(k, _)| k == "grouser.json").unwrap().1).unwrap();
    let w = &doc["parameters"]["w"];
    assert_eq!(
        w["given_unit"],
        serde_json::json!({"unit": "mm", "factor_to_si": 0.001})
    );
    assert_eq!(w["distribution"]["low"], 0.08);
    assert_eq!(doc["varied"], serde_json::json!(["b", "a", "w"]));
    let model = &md.iter().find(|(k, _)| k == "grouser.model").unwrap().1;
    assert_eq!(model, "external");

    // grouser cannot evaluate it: run says what to do instead.
    let o = grouser(t.path(), &["run", &study]);
    expect_code(&o, 2, "run external");
    assert!(
        stderr(&o)
            .contains("`grouser run` evaluates the model, and this study's model is external"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn vary_units_that_do_not_convert_are_refused_with_the_key() {
    let t = TempDir::new("ext-unit");
    let study = external_study(t.path(), SALTELLI, "");
    let text = fs::read_to_string(&study)
        .unwrap()
        .replace("unit = \"mm\"", "unit = \"kPa\"");
    fs::write(&study, text).unwrap();
    let o = grouser(t.path(), &["validate", &study]);
    expect_code(&o, 2, "validate");
    let e = stderr(&o);
    assert!(e.contains("vary.w.unit"), "{e}");
    assert!(
        e.contains("unit `kPa` does not convert to this parameter's SI unit `m`"),
        "{e}"
    );
}

#[test]
fn analyze_reads_csv_and_npy_outputs_into_its_own_folder_and_records_their_hash() {
    let t = TempDir::new("ext-analyze");
    let study = external_study(t.path(), SALTELLI, "");
    let design = t.join("design.csv");
    expect_code(
        &grouser(t.path(), &["sample", &study, "--out", s(&design)]),
        0,
        "sample",
    );
    let (_, rows) = csv(&design);
    // y = a + 2 b: S1(a) = 1/5, S1(b) = 4/5, w has no effect; z = w.
    let mut out = String::from("sample,y,z_m\n");
    let mut flat = Vec::new();
    for r in &rows {
        let (b, a, w): (f64, f64, f64) = (
            r[2].parse().unwrap(),
            r[3].parse().unwrap(),
            r[4].parse().unwrap(),
        );
        out.push_str(&format!("{},{},{}\n", r[0], a + 2.0 * b, w));
        flat.extend([a + 2.0 * b, w]);
    }
    let outputs = t.join("outputs.csv");
    fs::write(&outputs, &out).unwrap();
    let o = grouser(
        t.path(),
        &[
            "analyze",
            &study,
            "--outputs",
            s(&outputs),
            "--design",
            s(&design),
        ],
    );
    expect_code(&o, 0, "analyze csv");
    // Its own folder, named after the outputs file, inside the study's output.
    let sobol = t.join("runs/analyze-outputs/sobol.parquet");
    assert!(sobol.exists(), "{}", stderr(&o));
    let md = read_metadata(&sobol).unwrap();
    let get = |k: &str| md.iter().find(|(n, _)| n == k).map(|(_, v)| v.clone());
    assert_eq!(
        get("grouser.analyzed_outputs_sha256"),
        Some(sha256_hex(out.as_bytes()))
    );
    assert_eq!(
        get("grouser.analyzed_outputs"),
        Some(s(&outputs).to_string())
    );
    assert_eq!(
        get("grouser.analyzed_design_sha256"),
        Some(sha256_hex(&fs::read(&design).unwrap()))
    );
    assert_eq!(
        get("grouser.analyzed_design_source").as_deref(),
        Some("grouser")
    );

    // The same outputs as .npy (one column per declared output, in sample order) give
    // identical tables (the .npy route writes into the same analyze-outputs/).
    let from_csv = grouser::tables::decode_parquet(fs::read(&sobol).unwrap()).unwrap();
    let npy = t.join("outputs.npy");
    fs::write(&npy, grouser::tables::encode_npy(rows.len(), 2, &flat)).unwrap();
    let o = grouser(t.path(), &["analyze", &study, "--outputs", s(&npy)]);
    expect_code(&o, 0, "analyze npy");
    let from_npy = grouser::tables::decode_parquet(fs::read(&sobol).unwrap()).unwrap();
    assert!(from_csv.equals_missing(&from_npy));
    assert!(from_csv.height() > 0);

    // --out naming a run's folder (it holds the run's manifest.txt) is refused: the
    // analysis would replace the run's tables beside its own samples.
    let run_dir = t.join("a-run");
    fs::create_dir_all(&run_dir).unwrap();
    fs::write(run_dir.join("manifest.txt"), "grouser manifest\n").unwrap();
    let o = grouser(
        t.path(),
        &[
            "analyze",
            &study,
            "--outputs",
            s(&npy),
            "--out",
            s(&run_dir),
        ],
    );
    expect_code(&o, 2, "analyze into a run folder");
    assert!(
        stderr(&o).contains(&format!(
            "--out {}: this is the output folder of a `grouser run`",
            s(&run_dir)
        )),
        "{}",
        stderr(&o)
    );
    assert!(!run_dir.join("sobol.parquet").exists());

    // A wrong extension and a missing output column are errors naming the file.
    let txt = t.join("outputs.txt");
    fs::write(&txt, &out).unwrap();
    let o = grouser(t.path(), &["analyze", &study, "--outputs", s(&txt)]);
    expect_code(&o, 2, "analyze txt");
    assert!(
        stderr(&o).contains(&format!(
            "{}: cannot tell the format from the extension `.txt`",
            s(&txt)
        )),
        "{}",
        stderr(&o)
    );
    let bad = t.join("bad.csv");
    fs::write(&bad, out.replace("z_m", "q")).unwrap();
    let o = grouser(t.path(), &["analyze", &study, "--outputs", s(&bad)]);
    expect_code(&o, 2, "analyze bad");
    assert!(
        stderr(&o).contains(&format!("{}: no column for the output `z`", s(&bad))),
        "{}",
        stderr(&o)
    );
    assert!(!t.join("runs/analyze-bad").exists(), "no partial output");
}

#[test]
fn a_salib_problem_spec_imports_as_a_study_and_exports_back() {
    let t = TempDir::new("salib-io");
    let problem = t.join("problem.json");
    fs::write(
        &problem,
        r#"{"num_vars": 3, "names": ["x1", "x2", "x3"],
            "bounds": [[-3.141592653589793, 3.141592653589793], [-3.141592653589793, 3.141592653589793], [-3.141592653589793, 3.141592653589793]],
            "groups": ["g1", "g2", "g1"], "outputs": ["Y"]}"#,
    )
    .unwrap();
    let study = t.join("imported.toml");
    let o = grouser(
        t.path(),
        &[
            "salib",
            "import",
            s(&problem),
            "--out",
            s(&study),
            "--n",
            "128",
        ],
    );
    expect_code(&o, 0, "import");
    expect_code(&grouser(t.path(), &["validate", s(&study)]), 0, "validate");
    let o = grouser(t.path(), &["salib", "export", s(&study)]);
    expect_code(&o, 0, "export");
    let back: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(back["names"], serde_json::json!(["x1", "x2", "x3"]));
    assert_eq!(back["groups"], serde_json::json!(["g1", "g2", "g1"]));
    assert_eq!(back["num_vars"], 3);
    assert_eq!(back["bounds"][0][1], std::f64::consts::PI);
    // Refuses to overwrite.
    let o = grouser(
        t.path(),
        &["salib", "import", s(&problem), "--out", s(&study)],
    );
    expect_code(&o, 2, "import again");
    assert!(stderr(&o).contains("exists"), "{}", stderr(&o));
    // A broken ProblemSpec names the file and the key.
    fs::write(&problem, r#"{"names": ["a"], "bounds": [[1.0]]}"#).unwrap();
    let o = grouser(t.path(), &["salib", "import", s(&problem)]);
    expect_code(&o, 2, "bad problem");
    assert!(stderr(&o).contains(s(&problem)), "{}", stderr(&o));
}

#[test]
fn correlated_inputs_are_refused_by_sobol_and_a_bad_matrix_is_named() {
    let t = TempDir::new("corr");
    let corr = "[correlation]\ninputs = [\"a\", \"b\"]\nmatrix = [[1.0, 0.5], [0.5, 1.0]]";
    let study = external_study(t.path(), SALTELLI, corr);
    let o = grouser(t.path(), &["validate", &study]);
    expect_code(&o, 2, "saltelli with correlation");
    assert!(
        stderr(&o).contains("Sobol' indices assume independent inputs"),
        "{}",
        stderr(&o)
    );
    assert!(stderr(&o).contains("Shapley effects yet"), "{}", stderr(&o));

    // With a Monte Carlo design the copula applies: the ranks of a and b correlate.
    let mc = "[design]\nkind = \"monte-carlo\"\nn = 4000\n\n[analysis]\nregression = true";
    let study = external_study(t.path(), mc, corr);
    let d = t.join("mc.csv");
    expect_code(
        &grouser(t.path(), &["sample", &study, "--out", s(&d)]),
        0,
        "sample mc",
    );
    let (_, rows) = csv(&d);
    let col = |j: usize| -> Vec<f64> { rows.iter().map(|r| r[j].parse().unwrap()).collect() };
    let (b, a) = (col(2), col(3));
    let n = a.len() as f64;
    let mean = |v: &[f64]| v.iter().sum::<f64>() / n;
    let (ma, mb) = (mean(&a), mean(&b));
    let cov: f64 = a
        .iter()
        .zip(&b)
        .map(|(x, y)| (x - ma) * (y - mb))
        .sum::<f64>()
        / n;
    let r = cov / (1.0f64 / 12.0); // uniform(0, 1) marginals: variance 1/12
    // Pearson correlation of uniform marginals under a Gaussian copula with rho = 0.5:
    // (6/pi) asin(rho/2) = 0.4826; 4000 rows give a standard error of about 0.012.
    let want = 6.0 / std::f64::consts::PI * (0.25f64).asin();
    assert!((r - want).abs() < 0.05, "correlation {r}, want {want}");

    let bad = "[correlation]\ninputs = [\"a\", \"b\"]\nmatrix = [[1.0, 0.5], [0.4, 1.0]]";
    let study = external_study(t.path(), mc, bad);
    let o = grouser(t.path(), &["validate", &study]);
    expect_code(&o, 2, "asymmetric");
    assert!(
        stderr(&o).contains("correlation.matrix[0][1]"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn beta_log_uniform_weibull_and_empirical_inputs_sample_within_their_supports() {
    let t = TempDir::new("dists");
    fs::write(t.join("phi.csv"), "site,phi_deg\nA,28\nB,31\nC,35\nD,30\n").unwrap();
    let text = format!(
        r#"[study]
name = "dists"
seed = 9
output = "{out}"

[model]
name = "external"
outputs = {{ y = "1" }}

[inputs]
k = {{ unit = "Pa", domain = "positive" }}
n = {{ unit = "1", domain = [0.0, 2.0] }}
c = {{ unit = "Pa", domain = "non-negative" }}
phi = {{ unit = "rad", domain = [0.0, 1.2] }}

[vary]
k = {{ dist = "log-uniform", low = 1, high = 1000, unit = "kPa" }}
n = {{ dist = "beta", alpha = 2, beta = 5, low = 0.5, high = 1.5 }}
c = {{ dist = "weibull", shape = 1.5, scale = 2, unit = "kPa" }}
phi = {{ dist = "empirical", file = "phi.csv", column = "phi_deg", unit = "deg" }}

[design]
kind = "latin-hypercube"
n = 4000
"#,
        out = s(&t.join("runs"))
    );
    let study = t.join("d.toml");
    fs::write(&study, &text).unwrap();
    let d = t.join("d.csv");
    let o = grouser(t.path(), &["sample", s(&study), "--out", s(&d)]);
    expect_code(&o, 0, "sample");
    let (head, rows) = csv(&d);
    let col = |name: &str| -> Vec<f64> {
        let j = head.iter().position(|h| h == name).unwrap();
        let mut v: Vec<f64> = rows.iter().map(|r| r[j].parse().unwrap()).collect();
        v.sort_by(f64::total_cmp);
        v
    };
    let median = |v: &[f64]| 0.5 * (v[v.len() / 2 - 1] + v[v.len() / 2]);
    let k = col("k_Pa");
    assert!(
        k[0] >= 1e3 && *k.last().unwrap() <= 1e6,
        "log-uniform in SI"
    );
    // LHS strata: the sample median is within one stratum of sqrt(lo hi) = 31623 Pa.
    assert!(
        (median(&k) / 31_622.776 - 1.0).abs() < 0.01,
        "{}",
        median(&k)
    );
    let n = col("n");
    assert!(n[0] >= 0.5 && *n.last().unwrap() <= 1.5);
    // Beta(2, 5) mean 2/7 on [0.5, 1.5].
    let mean = n.iter().sum::<f64>() / n.len() as f64;
    assert!((mean - (0.5 + 2.0 / 7.0)).abs() < 2e-3, "{mean}");
    // Weibull median scale (ln 2)^(1/k), in Pa.
    let c = col("c_Pa");
    let want = 2000.0 * std::f64::consts::LN_2.powf(1.0 / 1.5);
    assert!((median(&c) / want - 1.0).abs() < 0.01, "{}", median(&c));
    // Empirical: within the data's range, converted from degrees.
    let phi = col("phi_rad");
    assert!(
        phi[0] >= 28f64.to_radians() - 1e-15 && *phi.last().unwrap() <= 35f64.to_radians() + 1e-15
    );

    // A data column that is not there names the file and lists its columns.
    fs::write(
        &study,
        text.replace("column = \"phi_deg\"", "column = \"phi\""),
    )
    .unwrap();
    let o = grouser(t.path(), &["validate", s(&study)]);
    expect_code(&o, 2, "missing column");
    assert!(
        stderr(&o).contains("phi.csv has no column `phi`: its columns are site, phi_deg"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn a_values_list_in_mm_is_the_exact_metre_values() {
    let t = TempDir::new("values-mm");
    let study = t.join("v.toml");
    fs::write(
        &study,
        format!(
            r#"[study]
name = "v"
seed = 1
output = "{}"

[model]
name = "external"
outputs = {{ y = "N" }}

[inputs]
b = {{ unit = "m", domain = "positive" }}

[vary]
b = {{ values = [80, 100, 125.5], unit = "mm" }}

[design]
kind = "list"
"#,
            s(&t.join("runs"))
        ),
    )
    .unwrap();
    let d = t.join("v.csv");
    expect_code(
        &grouser(t.path(), &["sample", s(&study), "--out", s(&d)]),
        0,
        "sample",
    );
    let (head, rows) = csv(&d);
    assert_eq!(head[2], "b_m");
    let b: Vec<f64> = rows.iter().map(|r| r[2].parse().unwrap()).collect();
    assert_eq!(b, vec![0.08, 0.1, 0.1255], "as if written in metres");
}
