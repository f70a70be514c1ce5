//! `Model::evaluate_batch` through the runner: a chunk that paper-2023 evaluates with its
//! batched fast path (one row per SIMD lane) is identical, bit for bit, to the same chunk
//! evaluated row by row (parameters, outputs, statuses, reasons), with valid,
//! out-of-domain and derived-error rows mixed, whatever the chunk boundaries; and a study
//! that records trajectories (which the runner evaluates row by row through
//! `Model::evaluate_trajectory`) gets the same rows, plus one record per ok row and time.

use grouser::model::{Invalid, Model, OutputSpec, Smoothness};
use grouser::params::Registry;
use grouser::runner::{ChunkResult, evaluate_chunk, trajectory_columns};
use std::path::Path;

/// A model that forwards everything to the wrapped model but keeps the per-row default of
/// `evaluate_batch`.
struct RowByRow(Box<dyn Model>);

impl Model for RowByRow {
    fn name(&self) -> &'static str {
        self.0.name()
    }
    fn registry(&self) -> Registry {
        self.0.registry()
    }
    fn outputs(&self) -> &'static [OutputSpec] {
        self.0.outputs()
    }
    fn evaluate(&self, x: &[f64], out: &mut [f64]) -> Result<(), Invalid> {
        self.0.evaluate(x, out)
    }
    fn evaluate_at(&self, x: &[f64], t: f64, out: &mut [f64]) -> Option<Result<(), Invalid>> {
        self.0.evaluate_at(x, t, out)
    }
    fn smoothness(&self, x: &[f64], k: usize) -> Smoothness {
        self.0.smoothness(x, k)
    }
}

/// The reference study's inputs, widened so that some rows leave the model's domain
/// (s ≥ 1, θ_ex ≥ θ_en) or fall back to the generic path (θ_en − θ_ex > π/4), with a
/// derived mass that fails (log of a negative number) for some rows and trajectories.
const STUDY: &str = r#"
[study]
name = "batch"
seed = 11

[model]
name = "paper-2023"
preset = "PRESET"
wheels = 4

[base]
sets = ["../data/rovers/khm.toml", "../data/soils/paper-table2.toml"]

[vary]
w_w = { dist = "uniform", low = 0.006, high = 0.009 }
h_g = { dist = "uniform", low = 0.010, high = 0.020 }
phi = { dist = "truncated-normal", mean = 0.5236, sd = 0.05, low = 0.35, high = 0.70 }
k_x = { dist = "relative", spread = 0.2 }
n0 = { dist = "triangular", low = 1.2, mode = 1.4, high = 1.6 }
s = { dist = "uniform", low = -0.5, high = 1.2 }
theta_en = { dist = "uniform", low = 0.02, high = 1.3 }
theta_ex = { dist = "uniform", low = -0.2, high = 0.05 }
beta = { dist = "uniform", low = -0.02, high = 0.06 }

[derived]
m = "2.5 + 0.1 * math::ln(w_w - 0.0065)"

[outputs]
keep = ["p", "v", "F_n", "F_tx", "F_ty", "F_g", "F_x", "chi"]

[design]
kind = "monte-carlo"
n = 3000

[run]
chunk = 1000
TRAJECTORY
allow_outside_domain = true
"#;

fn bits(c: &ChunkResult) -> Vec<Vec<Option<u64>>> {
    (0..c.outputs.len())
        .map(|o| c.output(o).map(|v| v.map(f64::to_bits)).collect())
        .collect()
}

fn pbits(c: &ChunkResult) -> Vec<Vec<u64>> {
    c.params
        .iter()
        .map(|col| col.iter().map(|v| v.to_bits()).collect())
        .collect()
}

/// The same rows, bit for bit: blocks, parameters, outputs, statuses, reasons.
fn assert_same_rows(a: &ChunkResult, b: &ChunkResult, what: &str) {
    assert_eq!(a.block, b.block, "{what}: blocks");
    assert_eq!(pbits(a), pbits(b), "{what}: parameters");
    assert_eq!(bits(a), bits(b), "{what}: outputs");
    assert_eq!(a.status, b.status, "{what}: statuses");
    assert_eq!(a.reason, b.reason, "{what}: reasons");
}

#[test]
fn batched_chunks_equal_row_by_row_chunks() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("studies");
    let times = [0.0, 0.5, 1.0];
    for preset in ["literal", "best-supported"] {
        let parse = |trajectory: &str| {
            let text = STUDY
                .replace("PRESET", preset)
                .replace("TRAJECTORY", trajectory);
            grouser::study::parse(&dir.join("batch.toml"), &text)
                .unwrap_or_else(|d| panic!("{d:?}"))
        };
        let study = parse("");
        let traj = parse("trajectory_times = [0.0, 0.5, 1.0]");
        assert_eq!(traj.run.trajectory_times, times);
        let design = study.design.build(study.inputs.len(), study.seed).unwrap();
        let batched = study.model.build();
        assert_eq!(batched.name(), "paper-2023");
        let rows = RowByRow(study.model.build());
        let tcols = trajectory_columns(&traj, batched.as_ref());
        let n = design.len();
        // Chunks that start and end mid-batch and mid-lane-group.
        for (c, range) in [(0, 0..n), (1, 5..1290), (2, 1290..1291), (3, 1291..n)] {
            let what = format!("{preset} {range:?}");
            let a = evaluate_chunk(&study, batched.as_ref(), design.as_ref(), c, range.clone());
            let b = evaluate_chunk(&study, &rows, design.as_ref(), c, range.clone());
            assert_same_rows(&a, &b, &what);
            assert!(a.trajectory.is_empty() && b.trajectory.is_empty());
            // With trajectory times: the per-row path, the same rows, and one record per
            // ok row and time holding the model's outputs at that time.
            let t = evaluate_chunk(&traj, batched.as_ref(), design.as_ref(), c, range.clone());
            assert_same_rows(&a, &t, &format!("{what} with trajectories"));
            let ok: Vec<u64> = range
                .clone()
                .zip(&t.status)
                .filter(|(_, s)| **s == "ok")
                .map(|(i, _)| i)
                .collect();
            let tr = &t.trajectory;
            assert_eq!(tr.len(), ok.len() * times.len(), "{what}: records");
            assert_eq!(tr.values.len(), tcols.len());
            let mut y = vec![0.0; batched.outputs().len()];
            for (r, (&i, &tt)) in tr.sample.iter().zip(&tr.t).enumerate() {
                assert_eq!(i, ok[r / times.len()]);
                assert_eq!(tt, times[r % times.len()]);
                if r % 97 == 0 {
                    let mut x = vec![0.0; traj.registry.len()];
                    t.row_into((i - range.start) as usize, &traj.base.values, &mut x);
                    batched.evaluate_at(&x, tt, &mut y).unwrap().unwrap();
                    for (col, &j) in tr.values.iter().zip(&tcols) {
                        assert_eq!(col[r].to_bits(), y[j].to_bits(), "{what}: record {r}");
                    }
                }
            }
            if c == 0 {
                // Every kind of row is present.
                for status in ["ok", "invalid_domain", "derived_error"] {
                    let k = a.status.iter().filter(|s| **s == status).count();
                    assert!(k >= 20, "{preset}: {k} rows {status}");
                }
            }
        }
    }
}

/// `Study::points_on_base` (the batched runner's mapping: inputs column by column) gives
/// `Study::point` row by row, bit for bit, with the same derived-parameter errors: on the
/// batch study (a derived mass that fails in some rows) and on every bundled study (their
/// distributions, grid and list levels, derived parameters).
#[test]
fn a_run_of_rows_maps_as_its_rows_one_by_one() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("studies");
    let mut studies = vec![(
        "batch".to_string(),
        grouser::study::parse(
            &dir.join("batch.toml"),
            &STUDY.replace("PRESET", "literal").replace("TRAJECTORY", ""),
        )
        .unwrap_or_else(|d| panic!("{d:?}")),
    )];
    for e in std::fs::read_dir(&dir).unwrap() {
        let path = e.unwrap().path();
        if path.extension().is_some_and(|x| x == "toml") {
            let text = std::fs::read_to_string(&path).unwrap();
            if let Ok(study) = grouser::study::parse(&path, &text) {
                studies.push((path.display().to_string(), study));
            }
        }
    }
    assert!(studies.len() >= 10, "{} studies", studies.len());
    let with_levels = (studies.iter())
        .filter(|(_, s)| s.inputs.iter().any(|i| i.levels.is_some()))
        .count();
    assert!(with_levels >= 1, "no study with grid or list levels");
    let mut failed = 0;
    for (name, study) in &studies {
        let Ok(design) = study.design.build(study.inputs.len(), study.seed) else {
            continue;
        };
        let d = design.dim();
        if d == 0 {
            continue;
        }
        let np = study.registry.len();
        let rows = design.len().min(1500) as usize;
        let mut us = vec![0.0; rows * d];
        design.points(0, &mut us);
        let mut xs: Vec<f64> = (0..rows).flat_map(|_| study.base.values.clone()).collect();
        let mut mapped = Vec::new();
        study.points_on_base(&us, d, &mut xs, &mut mapped);
        assert_eq!(mapped.len(), rows, "{name}");
        let mut x = vec![0.0; np];
        for (r, u) in us.chunks_exact(d).enumerate() {
            let want = study.point(u, &mut x);
            assert_eq!(mapped[r], want, "{name}: row {r}");
            failed += usize::from(want.is_err());
            let got = &xs[r * np..][..np];
            assert!(
                got.iter().zip(&x).all(|(a, b)| a.to_bits() == b.to_bits()),
                "{name}: row {r}: {got:?} against {x:?}"
            );
        }
    }
    assert!(
        failed >= 20,
        "{failed} rows with a failed derived parameter"
    );
}
