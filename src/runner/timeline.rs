//! Sensitivities along the trajectory: time-resolved Sobol' indices S1(t), ST(t) of every
//! kept output that the model records along its trajectory, the local (AD) derivatives of
//! the same outputs at the same times at the base point, and indicator outputs (stuck,
//! tipped over, target reached) as probabilities with Wilson score intervals, at the end of
//! the traverse and along it. Knows no file format: `output::timeline` reads the records
//! and writes the tables.

use crate::analysis::global::sobol;
use crate::model::{Invalid, Model};
use crate::study::{DesignSpec, Study};

/// The trajectory records of a run, as plain columns.
#[derive(Debug, Clone, Default)]
pub struct Records {
    pub sample: Vec<u64>,
    pub t: Vec<f64>,
    /// Named columns (output keys), one value per record.
    pub columns: Vec<(String, Vec<f64>)>,
}

/// One time-resolved index.
#[derive(Debug, Clone, PartialEq)]
pub struct TimeIndex {
    pub output: String,
    pub t: f64,
    pub parameter: String,
    pub measure: String,
    pub estimate: f64,
    pub ci_low: f64,
    pub ci_high: f64,
    pub n_used: u64,
}

/// One local derivative along the trajectory.
#[derive(Debug, Clone, PartialEq)]
pub struct TimeDerivative {
    pub output: String,
    pub t: f64,
    pub parameter: String,
    /// ∂output/∂parameter, SI units of output per parameter.
    pub derivative: f64,
    /// (x/f)·∂f/∂x, where f ≠ 0.
    pub elasticity: Option<f64>,
    /// |∂f/∂x|·sd(x) with the data file's standard uncertainty of x, where it has one.
    pub contribution: Option<f64>,
}

/// The probability of an indicator output (1 = event happened).
#[derive(Debug, Clone, PartialEq)]
pub struct Probability {
    pub output: String,
    /// Record time, or `None` for the per-sample output (the end of each traverse).
    pub t: Option<f64>,
    pub estimate: f64,
    pub ci_low: f64,
    pub ci_high: f64,
    /// Samples counted (for a Saltelli design: the independent A rows).
    pub n: u64,
    pub events: u64,
}

/// Wilson's score interval for `k` events in `n` trials at `confidence`.
pub fn wilson(k: u64, n: u64, confidence: f64) -> (f64, f64, f64) {
    if n == 0 {
        return (f64::NAN, f64::NAN, f64::NAN);
    }
    let z = crate::analysis::global::stats::normal_quantile(0.5 + confidence / 2.0);
    let (n, p) = (n as f64, k as f64 / n as f64);
    let den = 1.0 + z * z / n;
    let centre = (p + z * z / (2.0 * n)) / den;
    let half = z * (p * (1.0 - p) / n + z * z / (4.0 * n * n)).sqrt() / den;
    (p, (centre - half).max(0.0), (centre + half).min(1.0))
}

/// Indices of the record times `times` in `rec` per design row: `at[i][row]`.
fn by_time(rec: &Records, times: &[f64], n_rows: usize) -> Vec<Vec<Option<usize>>> {
    let mut at = vec![vec![None; n_rows]; times.len()];
    for (r, (&s, &t)) in rec.sample.iter().zip(&rec.t).enumerate() {
        if let Some(i) = times.iter().position(|&x| x == t)
            && (s as usize) < n_rows
        {
            at[i][s as usize] = Some(r);
        }
    }
    at
}

/// S1(t) and ST(t) of every recorded kept output, for a Saltelli study with Sobol'
/// indices; empty otherwise. Times where an output does not vary (e.g. t = 0) are skipped
/// with a warning.
pub fn time_indices(
    study: &Study,
    rec: &Records,
    n_rows: usize,
    warnings: &mut Vec<String>,
) -> Vec<TimeIndex> {
    let (
        Some(spec),
        DesignSpec::Saltelli {
            n,
            second_order,
            base,
            replicates,
        },
    ) = (&study.analyses.sobol, &study.design)
    else {
        return Vec::new();
    };
    let layout = sobol::SaltelliLayout {
        n: *n as usize,
        d: study.inputs.len(),
        second_order: *second_order,
    };
    if n_rows != layout.n_rows() {
        warnings.push(format!(
            "time-resolved Sobol' indices not computed: {n_rows} rows, the design has {}",
            layout.n_rows()
        ));
        return Vec::new();
    }
    let names: Vec<&str> = study
        .inputs
        .iter()
        .map(|i| study.registry.specs[i.param].key)
        .collect();
    let times = &study.run.trajectory_times;
    let at = by_time(rec, times, n_rows);
    // The intervals that fit the design, as for the end-of-run indices: replicated RQMC on
    // a Sobol' base, the bootstrap on a Monte Carlo base.
    let reps = crate::runner::analyze::design_replicates(base, *replicates);
    let mut out = Vec::new();
    let mut flat: Vec<(String, Vec<f64>)> = Vec::new();
    for (name, col) in &rec.columns {
        for (ti, &t) in times.iter().enumerate() {
            let mut y = vec![f64::NAN; n_rows];
            let mut valid = vec![false; n_rows];
            for (row, r) in at[ti].iter().enumerate() {
                if let Some(r) = r {
                    y[row] = col[*r];
                    valid[row] = y[row].is_finite();
                }
            }
            match crate::runner::analyze::sobol_by_design(
                &layout,
                &y,
                &valid,
                reps,
                spec,
                spec.bootstrap.min(1000),
                study.seed,
                false, // sobol_t.parquet holds S1 and ST
            ) {
                Ok(res) if res.zero_variance => {
                    if let Some(f) = flat.iter_mut().find(|f| f.0 == *name) {
                        f.1.push(t);
                    } else {
                        flat.push((name.clone(), vec![t]));
                    }
                }
                Ok(res) => {
                    for (i, p) in names.iter().enumerate() {
                        for (idx, e) in [("S1", &res.s1[i]), ("ST", &res.st[i])] {
                            out.push(TimeIndex {
                                output: name.clone(),
                                t,
                                parameter: p.to_string(),
                                measure: idx.into(),
                                estimate: e.value,
                                ci_low: e.ci_low,
                                ci_high: e.ci_high,
                                n_used: res.n_used as u64,
                            });
                        }
                    }
                }
                Err(e) => warnings.push(format!(
                    "output {name} at t = {t} s: time-resolved Sobol' indices not computed: {e}"
                )),
            }
        }
    }
    for (name, ts) in flat {
        warnings.push(format!(
            "output {name} does not vary over the design at t = {} s: no Sobol' indices there",
            ts.iter()
                .map(|t| format!("{t}"))
                .collect::<Vec<_>>()
                .join(", ")
        ));
    }
    out
}

/// Probabilities of the model's indicator outputs among the kept ones: at the end (from
/// the per-sample values `final_values[j]` of kept output `study.outputs[j]`) and at each
/// record time. Only the design's independent rows (`independent`, e.g. the A rows of a
/// Saltelli design) are counted.
pub fn probabilities(
    study: &Study,
    model: &dyn Model,
    independent: &[bool],
    valid: &[bool],
    final_values: &[Vec<f64>],
    rec: &Records,
    confidence: f64,
) -> Vec<Probability> {
    if matches!(
        study.design,
        DesignSpec::Grid { .. } | DesignSpec::Morris { .. } | DesignSpec::Local
    ) {
        return Vec::new();
    }
    let outputs = model.outputs();
    let n_rows = valid.len();
    let keep: Vec<bool> = (0..n_rows)
        .map(|i| valid[i] && independent.get(i).copied().unwrap_or(false))
        .collect();
    let at = by_time(rec, &study.run.trajectory_times, n_rows);
    let mut out = Vec::new();
    for (j, &k) in study.outputs.iter().enumerate() {
        if !model.indicators().contains(&k) {
            continue;
        }
        let key = outputs[k].key;
        let count = |vals: &mut dyn Iterator<Item = f64>| -> (u64, u64) {
            let (mut n, mut e) = (0u64, 0u64);
            for v in vals {
                n += 1;
                e += u64::from(v > 0.5);
            }
            (n, e)
        };
        let (n, e) = count(&mut (0..n_rows).filter(|&i| keep[i]).map(|i| final_values[j][i]));
        let (p, lo, hi) = wilson(e, n, confidence);
        out.push(Probability {
            output: key.into(),
            t: None,
            estimate: p,
            ci_low: lo,
            ci_high: hi,
            n,
            events: e,
        });
        if let Some((_, col)) = rec.columns.iter().find(|c| c.0 == key) {
            for (ti, &t) in study.run.trajectory_times.iter().enumerate() {
                let (n, e) = count(
                    &mut (0..n_rows)
                        .filter(|&i| keep[i])
                        .filter_map(|i| at[ti][i].map(|r| col[r])),
                );
                let (p, lo, hi) = wilson(e, n, confidence);
                out.push(Probability {
                    output: key.into(),
                    t: Some(t),
                    estimate: p,
                    ci_low: lo,
                    ci_high: hi,
                    n,
                    events: e,
                });
            }
        }
    }
    out
}

/// The local derivatives of the recorded kept outputs along the trajectory at the base
/// point, for every parameter the model can differentiate (AD through the integrator).
/// `None` when the model has no AD path along its trajectory.
pub fn local_along(
    study: &Study,
    model: &dyn Model,
) -> Option<Result<Vec<TimeDerivative>, Invalid>> {
    let times = &study.run.trajectory_times;
    if times.is_empty() {
        return None;
    }
    let x = &study.base.values;
    let cols = model.trajectory_columns();
    let outputs = model.outputs();
    let wanted: Vec<usize> = cols
        .iter()
        .enumerate()
        .filter(|(_, c)| {
            outputs
                .iter()
                .position(|o| o.key == c.key)
                .is_some_and(|k| study.outputs.contains(&k))
        })
        .map(|(j, _)| j)
        .collect();
    let mut values = vec![0.0; outputs.len()];
    let mut base = Vec::new();
    if let Err(e) = model.evaluate_trajectory(x, times, &mut values, &mut base) {
        return Some(Err(e));
    }
    let mut out = Vec::new();
    let mut dvals = vec![0.0; outputs.len()];
    for (k, spec) in study.registry.specs.iter().enumerate() {
        let mut rec = Vec::new();
        match model.derivative_trajectory(x, k, times, &mut dvals, &mut rec) {
            None => return None,
            Some(Err(e)) => return Some(Err(e)),
            Some(Ok(())) => {}
        }
        for (ti, &t) in times.iter().enumerate() {
            for &j in &wanted {
                let d = rec[ti * cols.len() + j];
                let f = base[ti * cols.len() + j];
                out.push(TimeDerivative {
                    output: cols[j].key.into(),
                    t,
                    parameter: spec.key.into(),
                    derivative: d,
                    elasticity: (f != 0.0).then(|| d * x[k] / f),
                    contribution: study.base.uncertainty[k].map(|sd| d.abs() * sd),
                });
            }
        }
    }
    Some(Ok(out))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wilson_interval_matches_known_values() {
        // 10 of 100 at 95 %: (0.0552, 0.1744) (Wilson 1927; e.g. Brown, Cai & DasGupta 2001)
        let (p, lo, hi) = wilson(10, 100, 0.95);
        assert!((p - 0.1).abs() < 1e-15);
        assert!((lo - 0.05523).abs() < 5e-5, "{lo}");
        assert!((hi - 0.17437).abs() < 5e-5, "{hi}");
        // no events: the interval still has width
        let (p, lo, hi) = wilson(0, 50, 0.95);
        assert_eq!((p, lo), (0.0, 0.0));
        assert!(hi > 0.05 && hi < 0.08, "{hi}");
    }
}
