//! End-to-end acceptance of the global analyses through the real binary, against the
//! analytic values of `docs/sensitivity-benchmarks.md`: Ishigami Sobol' indices with the
//! coverage of their (replicated RQMC) intervals, PCE from at most 2000 runs, DGSM from exact gradients,
//! Morris μ*₂ = 7.875, a linear model's shares, and failed rows dropped and counted.

use polars_core::prelude::*;
use polars_io::prelude::*;
use std::path::{Path, PathBuf};
use std::process::Command;

const PI: f64 = std::f64::consts::PI;
// Ishigami exact values (a = 7, b = 0.1)
const S1: [f64; 3] = [0.313905, 0.442411, 0.0];
const ST: [f64; 3] = [0.557589, 0.442411, 0.243684];
const S13: f64 = 0.243684;
const NU: [f64; 3] = [7.719588, 24.5, 10.987305];

struct Tmp(PathBuf);
impl Tmp {
    fn new(tag: &str) -> Tmp {
        let p = std::env::temp_dir().join(format!("grouser-global-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&p);
        std::fs::create_dir_all(&p).unwrap();
        Tmp(p)
    }
}
impl Drop for Tmp {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn ishigami_study(design: &str, analysis: &str) -> String {
    format!(
        "[study]\nname = \"t\"\nseed = 11\n[model]\nname = \"ishigami\"\n[base]\nvalues = {{ x1 = 0.0, x2 = 0.0, x3 = 0.0 }}\n[vary]\n\
         x1 = {{ dist = \"uniform\", low = {lo}, high = {hi} }}\nx2 = {{ dist = \"uniform\", low = {lo}, high = {hi} }}\nx3 = {{ dist = \"uniform\", low = {lo}, high = {hi} }}\n\
         [design]\n{design}\n[analysis]\n{analysis}\n",
        lo = -PI,
        hi = PI
    )
}

fn run(dir: &Path, study: &str, extra: &[&str]) -> std::process::Output {
    let f = dir.join("study.toml");
    std::fs::write(&f, study).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_grouser"))
        .arg("run")
        .arg(&f)
        .arg("--out")
        .arg(dir.join("out"))
        .args(extra)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "grouser run failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// (parameter, measure, method, estimate, ci_low, ci_high, n_used)
type Row = (String, String, String, f64, Option<f64>, Option<f64>, u64);

fn tidy(path: &Path) -> Vec<Row> {
    let df = grouser::output::read(path).unwrap();
    let s = |c: &str| {
        df.column(c)
            .unwrap()
            .str()
            .unwrap()
            .iter()
            .map(|v| v.unwrap_or("").to_string())
            .collect::<Vec<_>>()
    };
    let f = |c: &str| {
        df.column(c)
            .unwrap()
            .f64()
            .unwrap()
            .iter()
            .collect::<Vec<_>>()
    };
    let (p, i, m) = (s("parameter"), s("measure"), s("method"));
    let (e, lo, hi) = (f("estimate"), f("ci_low"), f("ci_high"));
    let n: Vec<u64> = df
        .column("n_used")
        .unwrap()
        .u64()
        .unwrap()
        .iter()
        .map(|v| v.unwrap())
        .collect();
    (0..df.height())
        .map(|k| {
            (
                p[k].clone(),
                i[k].clone(),
                m[k].clone(),
                e[k].unwrap(),
                lo[k],
                hi[k],
                n[k],
            )
        })
        .collect()
}

/// Each (parameter, measure) appears once in a one-output table, so that
/// `pivot(on="output", index="parameter", values="estimate")` works for every measure.
fn assert_one_estimate_per_measure(rows: &[Row], table: &str) {
    let mut keys: Vec<(&str, &str)> = rows.iter().map(|r| (r.0.as_str(), r.1.as_str())).collect();
    let n = keys.len();
    keys.sort();
    keys.dedup();
    assert_eq!(
        keys.len(),
        n,
        "{table}: a (parameter, measure) pair appears twice"
    );
}

fn find<'a>(rows: &'a [Row], p: &str, i: &str, m: &str) -> &'a Row {
    rows.iter()
        .find(|r| r.0 == p && r.1 == i && r.2 == m)
        .unwrap_or_else(|| panic!("no {p} {i} {m}"))
}

#[test]
fn ishigami_sobol_indices_match_exact_values_and_lie_in_their_intervals() {
    let t = Tmp::new("sobol");
    run(
        &t.0,
        &ishigami_study(
            "kind = \"saltelli\"\nn = 16384\nsecond_order = true",
            "sobol = { confidence = 0.95 }\ndgsm = true",
        ),
        &[],
    );
    let rows = tidy(&t.0.join("out/sobol.parquet"));
    assert_one_estimate_per_measure(&rows, "sobol.parquet");
    // Ten nominal 95 % intervals (honest ones: the replicates'): expect about one miss in
    // twenty, allow two of ten; every estimate within 0.01 of the exact value.
    let mut outside = Vec::new();
    for (k, p) in ["x1", "x2", "x3"].iter().enumerate() {
        for (idx, m, exact) in [
            ("S1", "saltelli-2010", S1[k]),
            ("S1_janon", "janon-2014", S1[k]),
            ("ST", "jansen-1999", ST[k]),
        ] {
            let r = find(&rows, p, idx, m);
            assert!(
                (r.3 - exact).abs() < 0.01,
                "{p} {idx} {m}: {} vs {exact}",
                r.3
            );
            let (lo, hi) = (r.4.unwrap(), r.5.unwrap());
            assert!(
                lo < r.3 && r.3 < hi && hi - lo < 0.05,
                "{p} {idx} {m}: [{lo}, {hi}]"
            );
            if !(lo <= exact && exact <= hi) {
                outside.push(format!("{p} {idx} {m}: exact {exact} outside [{lo}, {hi}]"));
            }
            assert_eq!(r.6, 16384);
        }
    }
    let s13 = find(&rows, "x1:x3", "S2", "saltelli-2002");
    assert!((s13.3 - S13).abs() < 0.01, "S13 {}", s13.3);
    if !(s13.4.unwrap() <= S13 && S13 <= s13.5.unwrap()) {
        outside.push(format!(
            "S13: exact {S13} outside [{:?}, {:?}]",
            s13.4, s13.5
        ));
    }
    assert!(outside.len() <= 2, "{outside:?}");
    // DGSM from exact gradients on the A and B rows, within 2 %
    let d = tidy(&t.0.join("out/dgsm.parquet"));
    assert_one_estimate_per_measure(&d, "dgsm.parquet");
    for (k, p) in ["x1", "x2", "x3"].iter().enumerate() {
        let r = find(&d, p, "nu", "sobol-kucherenko-2009");
        assert!(
            ((r.3 - NU[k]) / NU[k]).abs() < 0.02,
            "nu {p}: {} vs {}",
            r.3,
            NU[k]
        );
        // the bound must hold
        let b = find(&d, p, "ST_upper_bound", "sobol-kucherenko-2009");
        assert!(
            b.3 >= ST[k] - 0.01,
            "DGSM bound {p}: {} < ST {}",
            b.3,
            ST[k]
        );
    }
    // The intervals come from the design's 8 independent scramblings, and say so.
    let md = grouser::output::read_metadata(&t.0.join("out/sobol.parquet")).unwrap();
    assert!(
        md.iter()
            .any(|(k, v)| k == "grouser.sobol_intervals" && v == "rqmc-student-t(8)"),
        "{md:?}"
    );
    // convergence table exists with the stated rule
    let md = grouser::output::read_metadata(&t.0.join("out/convergence.parquet")).unwrap();
    assert!(
        md.iter()
            .any(|(k, v)| k == "grouser.convergence_rule" && v.contains("10 %"))
    );
}

#[test]
fn g_function_first_and_total_order() {
    let t = Tmp::new("gfun");
    let mut s = String::from(
        "[study]\nname = \"g\"\nseed = 3\n[model]\nname = \"g-function\"\n[base]\nvalues = { x1 = 0.5, x2 = 0.5, x3 = 0.5, x4 = 0.5, x5 = 0.5, x6 = 0.5 }\n[vary]\n",
    );
    for i in 1..=6 {
        s.push_str(&format!(
            "x{i} = {{ dist = \"uniform\", low = 0.0, high = 1.0 }}\n"
        ));
    }
    s.push_str("[design]\nkind = \"saltelli\"\nn = 16384\n[analysis]\nsobol = true\n");
    run(&t.0, &s, &[]);
    let rows = tidy(&t.0.join("out/sobol.parquet"));
    let a = [78.0f64, 12.0, 0.5, 2.0, 97.0, 33.0];
    let vi: Vec<f64> = a
        .iter()
        .map(|a| 1.0 / (3.0 * (1.0 + a) * (1.0 + a)))
        .collect();
    let v: f64 = vi.iter().map(|v| 1.0 + v).product::<f64>() - 1.0;
    for k in 0..6 {
        let s1 = vi[k] / v;
        let st = vi[k]
            * vi.iter()
                .enumerate()
                .filter(|(j, _)| *j != k)
                .map(|(_, v)| 1.0 + v)
                .product::<f64>()
            / v;
        let p = format!("x{}", k + 1);
        let r1 = find(&rows, &p, "S1", "saltelli-2010");
        let rt = find(&rows, &p, "ST", "jansen-1999");
        assert!((r1.3 - s1).abs() < 0.005, "{p} S1 {} vs {s1}", r1.3);
        assert!((rt.3 - st).abs() < 0.005, "{p} ST {} vs {st}", rt.3);
    }
}

#[test]
fn pce_gives_ishigami_indices_from_1500_runs() {
    let t = Tmp::new("pce");
    run(
        &t.0,
        &ishigami_study(
            "kind = \"sobol\"\nn = 1500",
            "pce = { degree = 10 }\nregression = true",
        ),
        &[],
    );
    let rows = tidy(&t.0.join("out/pce.parquet"));
    for (k, p) in ["x1", "x2", "x3"].iter().enumerate() {
        let s1 = find(&rows, p, "S1", "pce-sudret-2008");
        let st = find(&rows, p, "ST", "pce-sudret-2008");
        assert!((s1.3 - S1[k]).abs() < 0.01, "PCE S1 {p} {}", s1.3);
        assert!((st.3 - ST[k]).abs() < 0.01, "PCE ST {p} {}", st.3);
        assert_eq!(s1.6, 1500);
    }
    let loo = find(&rows, "", "loo_error", "blatman-sudret-2010");
    assert!(loo.3 < 1e-3, "LOO error {}", loo.3);
    assert_one_estimate_per_measure(&rows, "pce.parquet");
    let reg = tidy(&t.0.join("out/regression.parquet"));
    assert_one_estimate_per_measure(&reg, "regression.parquet");
    assert!(find(&reg, "", "R2", "src").3 > 0.0);
    assert!(find(&reg, "", "R2_rank", "srrc").3 > 0.0);
}

#[test]
fn morris_mu_star_of_x2_is_exact() {
    let t = Tmp::new("morris");
    run(
        &t.0,
        &ishigami_study(
            "kind = \"morris\"\ntrajectories = 50\nlevels = 4",
            "morris = true",
        ),
        &[],
    );
    let rows = tidy(&t.0.join("out/morris.parquet"));
    let r = find(&rows, "x2", "mu_star", "campolongo-2007");
    assert!((r.3 - 7.875).abs() < 1e-9, "mu*_2 = {}", r.3);
}

#[test]
fn linear_model_shares_are_analytic() {
    let t = Tmp::new("linear");
    let mut s = String::from(
        "[study]\nname = \"lin\"\nseed = 5\n[model]\nname = \"linear\"\n[base]\nvalues = { x1 = 0.0, x2 = 0.0, x3 = 0.0, x4 = 0.0, x5 = 0.0 }\n[vary]\n",
    );
    for i in 1..=5 {
        s.push_str(&format!(
            "x{i} = {{ dist = \"uniform\", low = 0.0, high = 1.0 }}\n"
        ));
    }
    s.push_str("[design]\nkind = \"saltelli\"\nn = 4096\n[analysis]\nsobol = true\n");
    run(&t.0, &s, &[]);
    let rows = tidy(&t.0.join("out/sobol.parquet"));
    for k in 1..=5 {
        let p = format!("x{k}");
        assert!((find(&rows, &p, "S1", "saltelli-2010").3 - 0.2).abs() < 0.01);
        assert!((find(&rows, &p, "ST", "jansen-1999").3 - 0.2).abs() < 0.01);
    }
}

#[test]
fn failed_rows_are_dropped_consistently_and_counted() {
    // Bring your own model: sample, evaluate Ishigami here with NaN in some rows, analyse.
    let t = Tmp::new("nan");
    let study = t.0.join("study.toml");
    std::fs::write(
        &study,
        ishigami_study("kind = \"saltelli\"\nn = 1024", "sobol = true"),
    )
    .unwrap();
    let design = t.0.join("design.parquet");
    let bin = env!("CARGO_BIN_EXE_grouser");
    let st = Command::new(bin)
        .args(["sample"])
        .arg(&study)
        .arg("--out")
        .arg(&design)
        .output()
        .unwrap();
    assert!(
        st.status.success(),
        "{}",
        String::from_utf8_lossy(&st.stderr)
    );
    let df = grouser::output::read(&design).unwrap();
    let col = |c: &str| {
        df.column(c)
            .unwrap()
            .f64()
            .unwrap()
            .iter()
            .map(|v| v.unwrap())
            .collect::<Vec<f64>>()
    };
    let (x1, x2, x3) = (col("x1"), col("x2"), col("x3"));
    let step = 3 + 2;
    let mut y: Vec<f64> = (0..x1.len())
        .map(|i| x1[i].sin() + 7.0 * x2[i].sin().powi(2) + 0.1 * x3[i].powi(4) * x1[i].sin())
        .collect();
    // poison one AB row of base rows 3, 10 and 500, and the B row of base row 700
    for r in [3 * step + 1, 10 * step + 2, 500 * step + 3, 700 * step + 4] {
        y[r] = f64::NAN;
    }
    let sample: Vec<u64> = (0..y.len() as u64).collect();
    let mut out = DataFrame::new(
        y.len(),
        vec![
            Column::new("sample".into(), sample),
            Column::new("y".into(), y),
        ],
    )
    .unwrap();
    let outputs = t.0.join("outputs.parquet");
    ParquetWriter::new(std::fs::File::create(&outputs).unwrap())
        .finish(&mut out)
        .unwrap();
    let st = Command::new(bin)
        .arg("analyze")
        .arg(&study)
        .arg("--outputs")
        .arg(&outputs)
        .arg("--design")
        .arg(&design)
        .arg("--out")
        .arg(t.0.join("out"))
        .output()
        .unwrap();
    assert!(
        st.status.success(),
        "{}",
        String::from_utf8_lossy(&st.stderr)
    );
    let err = String::from_utf8_lossy(&st.stderr);
    assert!(err.contains("4 of 1024 base rows dropped"), "{err}");
    let rows = tidy(&t.0.join("out/sobol.parquet"));
    assert!(
        rows.iter().all(|r| r.6 == 1020),
        "every index uses the same 1020 base rows"
    );
    assert!(rows.iter().all(|r| r.3.is_finite()));
}
