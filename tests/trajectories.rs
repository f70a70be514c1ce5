//! Per-sample trajectories recorded at chosen times: long format (sample, t_s, outputs),
//! consistent with the end state in samples.parquet, and identical whatever the chunking.

use std::process::Command;

fn col(df: &polars_core::prelude::DataFrame, c: &str) -> Vec<f64> {
    df.column(c)
        .unwrap()
        .f64()
        .unwrap()
        .iter()
        .map(|v| v.unwrap())
        .collect()
}

#[test]
fn trajectories_follow_newton_from_rest_and_match_the_end_state() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let out = std::env::temp_dir().join(format!("grouser-traj-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let st = Command::new(env!("CARGO_BIN_EXE_grouser"))
        .arg("run")
        .arg(root.join("tests/studies/trajectory.toml"))
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        st.status.success(),
        "{}",
        String::from_utf8_lossy(&st.stderr)
    );
    let s = grouser::output::read(&out.join("samples.parquet")).unwrap();
    let t = grouser::output::read(&out.join("trajectories.parquet")).unwrap();
    assert_eq!(t.height(), 50 * 4, "one row per sample and time");
    let (sp, sv, sf, sm) = (
        col(&s, "p_m"),
        col(&s, "v_m_s"),
        col(&s, "F_x_N"),
        col(&s, "m_kg"),
    );
    let (tp, tv, tt) = (col(&t, "p_m"), col(&t, "v_m_s"), col(&t, "t_s"));
    let sample: Vec<u64> = t
        .column("sample")
        .unwrap()
        .u64()
        .unwrap()
        .iter()
        .map(|v| v.unwrap())
        .collect();
    for r in 0..t.height() {
        let i = sample[r] as usize;
        let time = tt[r];
        // constant force from rest: p(t) = F t²/(2m), v(t) = F t/m
        let p = sf[i] * time * time / (2.0 * sm[i]);
        let v = sf[i] * time / sm[i];
        assert!(
            (tp[r] - p).abs() <= 1e-14 * p.abs().max(1e-300),
            "p({time}) of sample {i}"
        );
        assert!(
            (tv[r] - v).abs() <= 1e-14 * v.abs().max(1e-300),
            "v({time}) of sample {i}"
        );
        if time == 2.0 {
            assert_eq!(
                tp[r], sp[i],
                "the last recorded time is T: same as samples.parquet"
            );
            assert_eq!(tv[r], sv[i]);
        }
    }
    // byte-identical with another chunk size
    let out2 = out.with_extension("b");
    let st = Command::new(env!("CARGO_BIN_EXE_grouser"))
        .arg("run")
        .arg(root.join("tests/studies/trajectory.toml"))
        .args(["--chunk", "7", "--threads", "1", "--out"])
        .arg(&out2)
        .output()
        .unwrap();
    assert!(st.status.success());
    assert_eq!(
        std::fs::read(out.join("trajectories.parquet")).unwrap(),
        std::fs::read(out2.join("trajectories.parquet")).unwrap()
    );
    let _ = std::fs::remove_dir_all(&out);
    let _ = std::fs::remove_dir_all(&out2);
}
