//! Parameter studies on exact values: grid levels are the decimal values as written
//! (s = 0.1 is 0.1, the endpoints are the bounds, integer grids are integral), grids have
//! any number of dimensions, `values = [...]` lists are used exactly, and `kind = "list"`
//! zips the lists row by row (Dakota's multidim and list parameter studies).

mod common;

use common::{BIN, TempDir, root};
use grouser::output::table::read_table;
use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

fn run(study: &Path, out: &Path, want: i32) {
    let o = Command::new(BIN)
        .arg("run")
        .arg(study)
        .arg("--out")
        .arg(out)
        .stdin(Stdio::null())
        .output()
        .expect("run grouser");
    assert_eq!(
        o.status.code(),
        Some(want),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
}

fn column(dir: &Path, name: &str) -> Vec<f64> {
    let t = read_table(&dir.join("samples.parquet")).unwrap();
    t.nums(name)
        .unwrap_or_else(|| panic!("no column {name}"))
        .iter()
        .map(|v| v.unwrap())
        .collect()
}

fn sorted_unique(mut v: Vec<f64>) -> Vec<f64> {
    v.sort_by(f64::total_cmp);
    v.dedup();
    v
}

#[test]
fn the_paper_sweeps_hold_their_grid_values_as_written() {
    let tmp = TempDir::new("sweeps");
    let fig6 = tmp.0.join("fig6");
    run(&root().join("studies/fig6-forces-vs-slip.toml"), &fig6, 0);
    let s = column(&fig6, "s");
    assert_eq!(s.len(), 96);
    for (k, v) in s.iter().enumerate() {
        let want: f64 = format!("0.{k:02}").parse().unwrap();
        assert_eq!(*v, want, "row {k}: s = {v:?}, written {want}");
    }
    assert!(s.contains(&0.1), "filter(s == 0.1) must find the row");

    let fig5 = tmp.0.join("fig5");
    run(&root().join("studies/fig5-grouser-force.toml"), &fig5, 0);
    let ng = sorted_unique(column(&fig5, "n_g"));
    assert_eq!(
        ng,
        (1..=60).map(f64::from).collect::<Vec<_>>(),
        "n_g is integral"
    );
    let th = sorted_unique(column(&fig5, "theta_en_rad"));
    assert_eq!((th[0], th[1], th[40]), (0.05, 0.055, 0.25));

    let fig2 = tmp.0.join("fig2");
    run(&root().join("studies/fig2-a1-sweep.toml"), &fig2, 3);
    let a1 = column(&fig2, "a1");
    assert_eq!((a1[0], a1[1], a1[100], a1[200]), (-1.0, -0.99, 0.0, 1.0));
}

#[test]
fn grids_of_any_dimension_and_value_lists_are_exact() {
    let tmp = TempDir::new("lists");
    let sets = format!(
        "sets = [\"{}\", \"{}\"]",
        root().join("data/rovers/khm.toml").display(),
        root().join("data/soils/paper-table2.toml").display()
    );
    let study = |name: &str, vary: &str, design: &str| -> PathBuf {
        let p = tmp.0.join(format!("{name}.toml"));
        fs::write(
            &p,
            format!(
                "[study]\nname = \"{name}\"\nseed = 1\n[model]\nname = \"paper-2023\"\npreset = \"best-supported\"\n[base]\n{sets}\n[vary]\n{vary}\n[outputs]\nkeep = [\"p\"]\n[design]\n{design}\n"
            ),
        )
        .unwrap();
        p
    };
    // Three dimensions, row-major in [vary]'s order as written: s, h_g, w_w.
    let g = study(
        "grid3",
        "s = { values = [0.05, 0.1, 0.3] }\nh_g = { dist = \"uniform\", low = 0.01, high = 0.02 }\nw_w = { values = [0.006, 0.00762, 0.009] }",
        "kind = \"grid\"\npoints = [3, 11, 3]",
    );
    let out = tmp.0.join("grid3-out");
    run(&g, &out, 0);
    let (h, s, w) = (
        column(&out, "h_g_m"),
        column(&out, "s"),
        column(&out, "w_w_m"),
    );
    assert_eq!(h.len(), 99);
    let hs = [
        0.01, 0.011, 0.012, 0.013, 0.014, 0.015, 0.016, 0.017, 0.018, 0.019, 0.02,
    ];
    let ss = [0.05, 0.1, 0.3];
    let ws = [0.006, 0.00762, 0.009];
    for i in 0..99 {
        assert_eq!(
            (h[i], s[i], w[i]),
            (hs[(i / 3) % 11], ss[i / 33], ws[i % 3]),
            "row {i}"
        );
    }
    // Without `points`, value lists give the counts.
    let g2 = study(
        "grid2",
        "s = { values = [0.05, 0.1] }\nw_w = { values = [0.006, 0.007, 0.009] }",
        "kind = \"grid\"",
    );
    let out2 = tmp.0.join("grid2-out");
    run(&g2, &out2, 0);
    assert_eq!(column(&out2, "s"), vec![0.05, 0.05, 0.05, 0.1, 0.1, 0.1]);
    // A list design zips the lists.
    let l = study(
        "list",
        "s = { values = [0.3, 0.05, 0.1] }\nw_w = { values = [0.009, 0.006, 0.00762] }",
        "kind = \"list\"",
    );
    let out3 = tmp.0.join("list-out");
    run(&l, &out3, 0);
    assert_eq!(column(&out3, "s"), vec![0.3, 0.05, 0.1]);
    assert_eq!(column(&out3, "w_w_m"), vec![0.009, 0.006, 0.00762]);
    let md = read_table(&out3.join("samples.parquet")).unwrap();
    let json: serde_json::Value = serde_json::from_str(md.meta("grouser.json").unwrap()).unwrap();
    assert_eq!(json["design"]["kind"], "list");
    assert_eq!(json["design"]["rows"], 3);
}
