//! The rover through `grouser run`: time-resolved Sobol' indices at the end of the
//! traverse equal the indices of the final outputs, local derivatives along the trajectory
//! at the end equal the AD derivatives of the final outputs, probabilities of the
//! indicator outputs count the independent rows, and every table is byte-identical
//! whatever the thread count, chunk size or shard split; a run prints its results (the sweep table of
//! a small grid, the local tables of a local study) on stdout.

use polars_core::prelude::*;
use polars_io::prelude::*;
use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn run(args: &[&str]) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_grouser"))
        .args(args)
        .current_dir(root())
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "grouser {args:?}: {}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

fn read(dir: &Path, f: &str) -> DataFrame {
    let file = std::fs::File::open(dir.join(f)).unwrap();
    ParquetReader::new(file).finish().unwrap()
}

fn strs(df: &DataFrame, c: &str) -> Vec<String> {
    df.column(c)
        .unwrap()
        .str()
        .unwrap()
        .iter()
        .map(|s| s.unwrap_or("").to_string())
        .collect()
}

fn f64s(df: &DataFrame, c: &str) -> Vec<Option<f64>> {
    df.column(c).unwrap().f64().unwrap().iter().collect()
}

#[test]
fn time_resolved_tables_agree_with_the_final_ones_and_are_deterministic() {
    let tmp = std::env::temp_dir().join(format!("grouser-rover-study-{}", std::process::id()));
    let (a, b) = (tmp.join("a"), tmp.join("b"));
    let study = "tests/studies/rover-saltelli.toml";
    run(&[
        "run",
        study,
        "--out",
        a.to_str().unwrap(),
        "--threads",
        "1",
        "--chunk",
        "7",
    ]);
    run(&[
        "run",
        study,
        "--out",
        b.to_str().unwrap(),
        "--threads",
        "2",
        "--chunk",
        "16",
    ]);
    // The same study split into 3 shards (as a Slurm job array runs it), merged.
    let c = tmp.join("c");
    for k in 0..3 {
        run(&[
            "run",
            study,
            "--out",
            c.to_str().unwrap(),
            "--shard",
            &format!("{k}/3"),
            "--chunk",
            "10",
        ]);
    }
    run(&[
        "merge",
        "--out",
        c.to_str().unwrap(),
        c.join("shards").to_str().unwrap(),
    ]);
    for f in [
        "samples.parquet",
        "trajectories.parquet",
        "sobol.parquet",
        "sobol_t.parquet",
        "local.parquet",
        "local_t.parquet",
        "probabilities.parquet",
    ] {
        let x = std::fs::read(a.join(f)).unwrap();
        for (other, what) in [
            (&b, "thread counts and chunk sizes"),
            (&c, "a 3-shard split"),
        ] {
            let y = std::fs::read(other.join(f)).unwrap_or_else(|e| panic!("{f}: {e}"));
            assert!(x == y, "{f} differs between {what}");
        }
    }

    // S1(t_end), ST(t_end) of the running outputs are the final outputs' indices.
    let sob = read(&a, "sobol.parquet");
    let sot = read(&a, "sobol_t.parquet");
    let measure = if sob.column("measure").is_ok() {
        "measure"
    } else {
        "index"
    };
    let key = |df: &DataFrame, i: usize, with_t: bool| -> Option<(String, String, String)> {
        if with_t && f64s(df, "t_s")[i] != Some(2.0) {
            return None;
        }
        Some((
            strs(df, "output")[i].clone(),
            strs(df, "parameter")[i].clone(),
            strs(df, measure)[i].clone(),
        ))
    };
    let mut checked = 0;
    for i in 0..sot.height() {
        let Some(k) = key(&sot, i, true) else {
            continue;
        };
        if k.0 == "stuck" {
            continue;
        }
        let j = (0..sob.height())
            .find(|&j| key(&sob, j, false).as_ref() == Some(&k))
            .unwrap_or_else(|| panic!("{k:?} in sobol.parquet"));
        for c in ["estimate", "ci_low", "ci_high"] {
            assert_eq!(f64s(&sot, c)[i], f64s(&sob, c)[j], "{k:?} {c}");
        }
        checked += 1;
    }
    assert_eq!(
        checked,
        3 * 3 * 2,
        "x, energy, slip_mean × 3 inputs × S1, ST"
    );
    // At t = 0 every traverse stands at the start: no indices there.
    assert!(f64s(&sot, "t_s").iter().all(|t| *t != Some(0.0)));

    // Local derivatives at t_end are the AD derivatives of the final outputs.
    let loc = read(&a, "local.parquet");
    let lot = read(&a, "local_t.parquet");
    let mut checked = 0;
    for i in 0..lot.height() {
        if f64s(&lot, "t_s")[i] != Some(2.0) {
            continue;
        }
        let (o, p) = (&strs(&lot, "output")[i], &strs(&lot, "parameter")[i]);
        let j = (0..loc.height())
            .find(|&j| &strs(&loc, "output")[j] == o && &strs(&loc, "parameter")[j] == p)
            .unwrap_or_else(|| panic!("{o}/{p} in local.parquet"));
        assert_eq!(
            f64s(&lot, "derivative")[i],
            f64s(&loc, "derivative_ad")[j],
            "d{o}/d{p}"
        );
        checked += 1;
    }
    let mut params = strs(&loc, "parameter");
    params.sort();
    params.dedup();
    assert_eq!(
        checked,
        4 * params.len(),
        "every kept output × every parameter"
    );

    // P(stuck): the 32 independent (A) rows of the Saltelli design.
    let pr = read(&a, "probabilities.parquet");
    let n: Vec<u64> = pr
        .column("n")
        .unwrap()
        .u64()
        .unwrap()
        .iter()
        .flatten()
        .collect();
    assert!(n.iter().all(|&n| n == 32), "{n:?}");
    std::fs::remove_dir_all(&tmp).ok();
}

/// A small grid sweep prints its rows (the varied parameter, then the kept outputs) and a
/// local study its ranked derivative tables, on stdout.
#[test]
fn runs_print_their_results() {
    let tmp = std::env::temp_dir().join(format!("grouser-rover-print-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&tmp);
    let sweep = tmp.join("sweep");
    let out = run(&[
        "run",
        "studies/rover-slope-sweep.toml",
        "--out",
        sweep.to_str().unwrap(),
    ]);
    let lines: Vec<&str> = out.lines().collect();
    let header: Vec<&str> = lines[0].split_whitespace().collect();
    assert_eq!(&header[..3], ["grade_rad", "x_m", "speed_m_s"], "{out}");
    let stuck = header
        .iter()
        .position(|c| *c == "stuck")
        .expect("stuck column");
    // One line per grid row, in grid order; each value is the row's own.
    let df = read(&sweep, "samples.parquet");
    let grade = f64s(&df, "grade_rad");
    let stuck_col = f64s(&df, "stuck");
    assert_eq!(grade.len(), 25);
    for (i, (g, s)) in grade.iter().zip(&stuck_col).enumerate() {
        let cells: Vec<&str> = lines[1 + i].split_whitespace().collect();
        let printed: f64 = cells[0].parse().unwrap();
        assert!(
            (printed - g.unwrap()).abs() <= 5e-3 * g.unwrap().abs().max(1e-9),
            "{}",
            lines[1 + i]
        );
        assert_eq!(cells[stuck].parse::<f64>().unwrap(), s.unwrap());
    }
    // The sweep crosses the traction limit: flat ground is not stuck, 24° is.
    assert_eq!(stuck_col[0], Some(0.0));
    assert_eq!(stuck_col[24], Some(1.0));

    let turn = tmp.join("turn");
    let out = run(&[
        "run",
        "studies/rover-turn.toml",
        "--out",
        turn.to_str().unwrap(),
    ]);
    assert!(out.contains("∂x/∂x at the base point"), "{out}");
    assert!(out.contains("largest |∂heading/∂x| first"), "{out}");
    assert!(
        !out.contains("Eq. 17"),
        "no Eq. 17 columns without the loop:\n{out}"
    );
    assert!(out.contains("(the tables of"), "{out}");
    // Rows are ordered by |derivative|.
    let table: Vec<f64> = out
        .split("\n\n")
        .next()
        .unwrap()
        .lines()
        .skip_while(|l| !l.starts_with("parameter "))
        .skip(1)
        .filter(|l| !l.starts_with(' ')) // a note on lines of its own below its row
        .map(|l| {
            l.split_whitespace()
                .nth(1)
                .unwrap()
                .parse::<f64>()
                .unwrap()
                .abs()
        })
        .collect();
    assert!(table.len() > 20);
    assert!(table.windows(2).all(|w| w[0] >= w[1]), "{table:?}");
    let _ = std::fs::remove_dir_all(&tmp);
}
