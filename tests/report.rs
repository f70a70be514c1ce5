//! The study report (`grouser::report`): figures chosen by the tables a run directory
//! holds, deterministic SVG (the same run gives the same bytes, and the structure of every
//! figure matches the golden file `tests/golden/report-structure.txt`), a self-contained
//! report.html, and clear errors for directories without results.
//!
//! Regenerate the golden file after an intended change with
//! `GROUSER_BLESS=1 cargo test --release --test report`, and look at the diff.

mod common;

use common::{BIN, TempDir, root};
use std::fs;
use std::path::Path;
use std::process::{Command, Stdio};

/// Run `study` into `out`, expecting exit code `want`.
fn run_study(study: &str, out: &Path, want: i32) {
    let o = Command::new(BIN)
        .arg("run")
        .arg(root().join(study))
        .arg("--out")
        .arg(out)
        .stdin(Stdio::null())
        .output()
        .expect("run grouser");
    assert_eq!(
        o.status.code(),
        Some(want),
        "grouser run {study}:\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
}

/// Every `<text>` of an SVG document, unescaped.
fn svg_texts(svg: &str) -> Vec<String> {
    svg.split("<text")
        .skip(1)
        .filter_map(|t| Some(t[t.find('>')? + 1..t.find("</text>")?].trim()))
        .map(|t| {
            t.replace("&lt;", "<")
                .replace("&gt;", ">")
                .replace("&apos;", "'")
                .replace("&quot;", "\"")
                .replace("&amp;", "&")
        })
        .collect()
}

/// The structure of an SVG document: how many of each element, and every text in order.
fn svg_structure(svg: &str) -> String {
    let mut counts: Vec<(String, usize)> = Vec::new();
    let mut texts: Vec<String> = Vec::new();
    let mut rest = svg;
    while let Some(i) = rest.find('<') {
        rest = &rest[i + 1..];
        if rest.starts_with('/') {
            continue;
        }
        let name: String = rest
            .chars()
            .take_while(|c| c.is_ascii_alphanumeric())
            .collect();
        match counts.iter_mut().find(|(n, _)| *n == name) {
            Some(c) => c.1 += 1,
            None => counts.push((name.clone(), 1)),
        }
    }
    texts.extend(svg_texts(svg));
    counts.sort();
    format!(
        "  elements: {}\n  texts: {}\n",
        counts
            .iter()
            .map(|(n, c)| format!("{n}={c}"))
            .collect::<Vec<_>>()
            .join(" "),
        texts.join(" | ")
    )
}

#[test]
fn report_figures_are_chosen_by_tables_deterministic_and_golden() {
    let tmp = TempDir::new("golden");
    let runs = [
        ("report", "tests/studies/report.toml", 0),
        ("fig7", "studies/fig7-p-vs-slip.toml", 0),
        ("fig5", "studies/fig5-grouser-force.toml", 0),
        ("fig3", "studies/fig3-mass-sweep.toml", 3),
        ("rover", "tests/studies/rover-saltelli.toml", 0),
    ];
    let mut golden = String::from(
        "# Structure of the report figures of tests/report.rs (regenerate: GROUSER_BLESS=1 cargo test --release --test report)\n",
    );
    // A calibration run: `grouser calibrate` writes the residual and curve tables.
    let cal = tmp.0.join("calibration");
    let o = Command::new(BIN)
        .arg("calibrate")
        .arg(root().join("studies/wong-calibrate-grouser.toml"))
        .arg("--out")
        .arg(&cal)
        .stdin(Stdio::null())
        .output()
        .expect("run grouser calibrate");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for (name, study, code) in
        runs.into_iter()
            .chain([("calibration", "studies/wong-calibrate-grouser.toml", -1)])
    {
        let dir = tmp.0.join(name);
        if code >= 0 {
            run_study(study, &dir, code);
        }
        let a = grouser::report::write(&dir).expect("report");
        let b = grouser::report::build(&dir).expect("report again");
        assert_eq!(
            a.html, b.html,
            "{name}: report.html differs between two builds"
        );
        assert_eq!(fs::read_to_string(dir.join("report.html")).unwrap(), a.html);
        // Self-contained: no script, no linked or embedded external resource.
        for bad in ["<script", "<link", "src=", "href=\"http", "url("] {
            assert!(
                !a.html.contains(bad),
                "{name}: report.html contains `{bad}`"
            );
        }
        let mut svgs: Vec<String> = fs::read_dir(dir.join("figures"))
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
            .collect();
        svgs.sort();
        let mut ids: Vec<String> = a.figures.iter().map(|f| format!("{}.svg", f.id)).collect();
        ids.sort();
        assert_eq!(
            svgs, ids,
            "{name}: figures/ holds exactly the report's figures"
        );
        golden.push_str(&format!(
            "\n## {name} ({study}): tables {}\n",
            a.tables.join(", ")
        ));
        for f in &a.figures {
            let file =
                fs::read_to_string(dir.join("figures").join(format!("{}.svg", f.id))).unwrap();
            assert_eq!(file, f.svg, "{}: the SVG file is the inlined figure", f.id);
            assert!(a.html.contains(&format!("<figure id=\"fig-{}\"", f.id)));
            let texts = svg_texts(&f.svg);
            for label in std::iter::once(&f.title).chain(&f.axis_labels) {
                assert!(
                    texts.contains(label),
                    "{}: `{label}` is not a text of the SVG",
                    f.id
                );
            }
            golden.push_str(&format!(
                "{} [{}] {}\n  axes: {}\n{}",
                f.id,
                f.section,
                f.title,
                f.axis_labels.join(" | "),
                svg_structure(&f.svg)
            ));
        }
    }
    // The expected figures of each kind of run.
    for id in [
        "sobol-p",
        "sobol-F_n",
        "convergence-p",
        "tornado-p",
        "ranks-p",
        "paper-fig7",
        "paper-fig5",
        "paper-fig3",
        "calibration-DP",
        "traverse",
        "sobol_t-x",
    ] {
        assert!(golden.contains(&format!("\n{id} [")), "no figure {id}");
    }
    // The paper's captions come with the paper figures, quoted.
    let r = grouser::report::build(&tmp.0.join("fig7")).unwrap();
    let f7 = r.figures.iter().find(|f| f.id == "paper-fig7").unwrap();
    assert!(
        f7.caption.contains("Hopkins & Zhu (2023), Fig. 7"),
        "{}",
        f7.caption
    );
    assert!(
        f7.caption
            .contains("The vertical line is the reference value")
    );
    // The Sobol' captions name the intervals the run made (replicated RQMC on the report
    // study's Sobol' base: grouser.sobol_intervals = rqmc-student-t(8)), not a bootstrap.
    let rep = grouser::report::build(&tmp.0.join("report")).unwrap();
    for id in ["sobol-p", "convergence-p"] {
        let f = rep.figures.iter().find(|f| f.id == id).unwrap();
        assert!(
            f.caption.contains("replicated-RQMC")
                && f.caption.contains("over 8 independent scramblings")
                && !f.caption.contains("bootstrap"),
            "{id}: {}",
            f.caption
        );
    }
    let f3 = grouser::report::build(&tmp.0.join("fig3")).unwrap();
    let f3 = f3.figures.iter().find(|f| f.id == "paper-fig3").unwrap();
    assert!(
        f3.caption.contains("21 of 81 grid points failed"),
        "{}",
        f3.caption
    );

    let c = grouser::report::build(&cal).unwrap();
    let dp = c.figures.iter().find(|f| f.id == "calibration-DP").unwrap();
    assert!(
        dp.caption.contains("held-out slip levels"),
        "{}",
        dp.caption
    );
    assert!(dp.axis_labels.contains(&"slip ratio s".to_string()));

    // A rover traverse: fan charts of x(t) and slip(t), S1(t) and ST(t) per output.
    let r = grouser::report::build(&tmp.0.join("rover")).unwrap();
    let fan = r.figures.iter().find(|f| f.id == "traverse").unwrap();
    assert_eq!(fan.chart.panels.len(), 2);
    assert_eq!(fan.chart.panels[0].title, "x (m)");
    assert_eq!(fan.chart.panels[1].title, "mean slip ratio");
    assert!(fan.caption.contains("over 160 samples"), "{}", fan.caption);
    let st = r.figures.iter().find(|f| f.id == "sobol_t-x").unwrap();
    let titles: Vec<&str> = st.chart.panels.iter().map(|p| p.title.as_str()).collect();
    assert_eq!(titles, ["S1(t)", "ST(t)"]);
    assert!(st.axis_labels.contains(&"t (s)".to_string()));

    let path = root().join("tests/golden/report-structure.txt");
    if std::env::var_os("GROUSER_BLESS").is_some() {
        fs::write(&path, &golden).unwrap();
    }
    let committed = fs::read_to_string(&path).unwrap_or_default();
    if committed != golden {
        let fresh = std::env::temp_dir().join("report-structure.fresh.txt");
        fs::write(&fresh, &golden).unwrap();
        panic!(
            "the report's figures differ from {}: compare with {} (GROUSER_BLESS=1 regenerates it)",
            path.display(),
            fresh.display()
        );
    }
}

#[test]
fn a_directory_without_results_is_refused_with_a_fix() {
    let tmp = TempDir::new("empty");
    let e = grouser::report::build(&tmp.0).unwrap_err().to_string();
    assert!(
        e.contains("no result tables") && e.contains("grouser run"),
        "{e}"
    );
    let e = grouser::report::build(&tmp.0.join("missing"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("not a directory"), "{e}");
    assert!(!tmp.0.join("report.html").exists());
}
