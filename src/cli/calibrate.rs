//! `grouser calibrate`: fit a wheel model's parameters to measured single-wheel data (the
//! study's `[calibration]` section), validate the fit and write the calibration tables.

use super::common::{Fail, check_out, load, lock_folder};
use grouser::output;
use std::path::{Path, PathBuf};

pub(super) fn cmd_calibrate(path: &Path, out: Option<PathBuf>) -> Result<u8, Fail> {
    use grouser::analysis::calibrate::{self, FitParam, LmOptions, Trial, TrialMapping};
    use grouser::model::wong_reece::out as wr;
    let study = load(path)?;
    let spec = study.calibration.clone().ok_or_else(|| {
        Fail(
            2,
            format!(
                "error: {}: no [calibration] section: add one (see docs/wong-reece.md)",
                path.display()
            ),
        )
    })?;
    let model = study.model.build();
    let text =
        grouser::study::read_text(&spec.data, grouser::study::MAX_DATA_BYTES).map_err(|e| {
            Fail::input(format!(
                "cannot read the measurements {}: {e}",
                spec.data.display()
            ))
        })?;
    let trials = calibrate::parse_single_wheel_csv(&text)
        .map_err(|e| Fail(2, format!("error: {}: {e}", spec.data.display())))?;
    let pick = |sel: &grouser::study::Selection| -> Vec<&Trial> {
        trials
            .iter()
            .filter(|t| sel.wheel.as_ref().is_none_or(|w| &t.wheel == w))
            .filter(|t| sel.beta_deg.is_none_or(|b| t.beta_deg == b))
            .filter(|t| sel.vry_min_mm_s.is_none_or(|v| t.vry_mm_s >= v))
            .filter(|t| sel.vry_max_mm_s.is_none_or(|v| t.vry_mm_s <= v))
            .collect()
    };
    let with = |base: &[f64], ov: &[(usize, f64)]| -> Vec<f64> {
        let mut b = base.to_vec();
        for &(i, v) in ov {
            b[i] = v;
        }
        b
    };
    let base = with(&study.base.values, &spec.select.overrides);
    let fit: Vec<FitParam> = spec
        .fit
        .iter()
        .map(|&(param, low, high)| FitParam {
            param,
            low,
            high,
            start: base[param].clamp(low, high),
        })
        .collect();
    let map = TrialMapping {
        sigma_dp: spec.sigma_dp,
        sigma_z: spec.sigma_z,
    };
    let both = TrialMapping {
        sigma_dp: Some(1.0),
        sigma_z: Some(1.0),
    };
    let sel = pick(&spec.select);
    if sel.is_empty() {
        return Err(Fail(
            2,
            format!(
                "error: {}: [calibration] select matches no trial of {}",
                path.display(),
                spec.data.display()
            ),
        ));
    }
    let obs = calibrate::observations_from_trials(model.as_ref(), &sel, &map)
        .map_err(|e| Fail(2, format!("error: {e}")))?;
    let fail = |e: calibrate::CalibrationError| match e {
        calibrate::CalibrationError::Setup(_) => Fail(2, format!("error: {e}")),
        _ => Fail(1, format!("error: {e}")),
    };
    let c = calibrate::calibrate(model.as_ref(), &base, &obs, &fit, &LmOptions::default())
        .map_err(fail)?;
    let keys: Vec<&str> = c
        .params
        .iter()
        .map(|&i| study.registry.specs[i].key)
        .collect();
    println!(
        "calibration of {} on {} trials ({}): {} after {} iterations",
        study.name,
        sel.len(),
        spec.select.label,
        c.stop,
        c.iterations
    );
    println!(
        "{:<10} {:>12} {:>12} {:>12} {:>12}  bound",
        "parameter", "value", "std error", "low", "high"
    );
    for (k, name) in keys.iter().enumerate() {
        println!(
            "{name:<10} {:>12.5e} {:>12} {:>12.4e} {:>12.4e}  {}",
            c.values[k],
            c.std_errors[k]
                .map(|s| format!("{s:.3e}"))
                .unwrap_or_else(|| "-".into()),
            c.low[k],
            c.high[k],
            if c.at_bound[k] {
                "at bound: fixed by the bound, not the data"
            } else {
                ""
            }
        );
    }
    println!("correlations:");
    for (k, row) in c.correlation.iter().enumerate() {
        println!(
            "  {:<10} {}",
            keys[k],
            row.iter()
                .map(|v| if v.is_finite() {
                    format!("{v:>6.2}")
                } else {
                    format!("{:>6}", "-")
                })
                .collect::<Vec<_>>()
                .join(" ")
        );
    }
    // Each residual with the slip of its trial, for the report's figure.
    let s_idx = model.registry().index("s");
    let with_slip = |obs: &[calibrate::Observation], r: Vec<calibrate::Residual>| {
        r.into_iter()
            .map(|x| {
                let slip = obs.get(x.observation).and_then(|o| {
                    o.values
                        .iter()
                        .find(|(i, _)| Some(*i) == s_idx)
                        .map(|(_, v)| *v)
                });
                (x, slip)
            })
            .collect::<Vec<_>>()
    };
    let mut sets: Vec<(String, Vec<SlipResidual>)> = Vec::new();
    let fitted_obs = calibrate::observations_from_trials(model.as_ref(), &sel, &both)
        .map_err(|e| Fail(2, format!("error: {e}")))?;
    let r = calibrate::residuals(model.as_ref(), &base, &fitted_obs, &c.params, &c.values)
        .map_err(|(i, e)| Fail(1, format!("error: trial {i}: {e}")))?;
    sets.push(("fit".into(), with_slip(&fitted_obs, r)));
    for v in &spec.validate {
        let vb = with(&study.base.values, &v.overrides);
        let vsel = pick(v);
        if vsel.is_empty() {
            eprintln!("warning: validation set `{}` matches no trial", v.label);
            continue;
        }
        let vobs = calibrate::observations_from_trials(model.as_ref(), &vsel, &both)
            .map_err(|e| Fail(2, format!("error: {e}")))?;
        match calibrate::residuals(model.as_ref(), &vb, &vobs, &c.params, &c.values) {
            Ok(r) => sets.push((format!("validate: {}", v.label), with_slip(&vobs, r))),
            Err((i, e)) => eprintln!(
                "warning: validation `{}`: trial {i} cannot be evaluated: {e}",
                v.label
            ),
        }
    }
    if spec.hold_out_vry {
        let mut levels: Vec<f64> = sel.iter().map(|t| t.vry_mm_s).collect();
        levels.sort_by(|a, b| a.total_cmp(b));
        levels.dedup();
        let mut held = Vec::new();
        for lv in levels {
            let train: Vec<&Trial> = sel.iter().copied().filter(|t| t.vry_mm_s != lv).collect();
            let test: Vec<&Trial> = sel.iter().copied().filter(|t| t.vry_mm_s == lv).collect();
            let tobs = calibrate::observations_from_trials(model.as_ref(), &train, &map)
                .map_err(|e| Fail(2, format!("error: {e}")))?;
            let Ok(cc) =
                calibrate::calibrate(model.as_ref(), &base, &tobs, &fit, &LmOptions::default())
            else {
                continue;
            };
            let hobs = calibrate::observations_from_trials(model.as_ref(), &test, &both)
                .map_err(|e| Fail(2, format!("error: {e}")))?;
            if let Ok(r) =
                calibrate::residuals(model.as_ref(), &base, &hobs, &cc.params, &cc.values)
            {
                held.extend(with_slip(&hobs, r));
            }
        }
        sets.push(("held-out slip levels".into(), held));
    }
    println!(
        "{:<48} {:>6} {:>10} {:>10} {:>12} {:>12}",
        "trials", "n", "DP rms N", "DP max N", "z rms mm", "z max mm"
    );
    for (label, r) in &sets {
        let r: Vec<calibrate::Residual> = r.iter().map(|x| x.0.clone()).collect();
        let (drms, dmax, n) = calibrate::error_summary(&r, wr::DP);
        let (zrms, zmax, _) = calibrate::error_summary(&r, wr::Z);
        println!(
            "{label:<48} {n:>6} {drms:>10.3} {dmax:>10.3} {:>12.2} {:>12.2}",
            zrms * 1e3,
            zmax * 1e3
        );
    }
    let dir = out.unwrap_or_else(|| study.output.clone());
    check_out(&dir, "the output folder")?;
    let _lock = lock_folder(&dir)?;
    let md = output::study_metadata(&study, model.as_ref(), 0);
    output::write_table(
        &dir.join("calibration.parquet"),
        vec![
            ("parameter", keys.iter().map(|k| k.to_string()).collect()),
            (
                "at_bound",
                c.at_bound.iter().map(|b| b.to_string()).collect(),
            ),
        ],
        vec![
            ("start", c.start.iter().map(|v| Some(*v)).collect()),
            ("value", c.values.iter().map(|v| Some(*v)).collect()),
            ("std_error", c.std_errors.clone()),
            ("low", c.low.iter().map(|v| Some(*v)).collect()),
            ("high", c.high.iter().map(|v| Some(*v)).collect()),
        ],
        md.clone(),
    )?;
    let outs = model.outputs();
    let rows: Vec<(&str, &calibrate::Residual, Option<f64>)> = sets
        .iter()
        .flat_map(|(l, r)| r.iter().map(move |x| (l.as_str(), &x.0, x.1)))
        .collect();
    output::write_table(
        &dir.join("calibration-residuals.parquet"),
        vec![
            ("set", rows.iter().map(|r| r.0.to_string()).collect()),
            (
                "output",
                rows.iter().map(|r| outs[r.1.output].column()).collect(),
            ),
        ],
        vec![
            (
                "observation",
                rows.iter().map(|r| Some(r.1.observation as f64)).collect(),
            ),
            ("slip", rows.iter().map(|r| r.2).collect()),
            (
                "measured",
                rows.iter().map(|r| Some(r.1.measured)).collect(),
            ),
            ("model", rows.iter().map(|r| Some(r.1.model)).collect()),
            ("error", rows.iter().map(|r| Some(r.1.error())).collect()),
        ],
        md.clone(),
    )?;
    // The fitted model along the slip range of the fit trials, at their mean load.
    let curve = fitted_curve(
        model.as_ref(),
        &base,
        &fitted_obs,
        &c.params,
        &c.values,
        &sel,
    );
    output::write_table(
        &dir.join("calibration-curve.parquet"),
        vec![
            ("set", curve.iter().map(|r| r.0.clone()).collect()),
            ("output", curve.iter().map(|r| outs[r.1].column()).collect()),
        ],
        vec![
            ("slip", curve.iter().map(|r| Some(r.2)).collect()),
            ("model", curve.iter().map(|r| Some(r.3)).collect()),
        ],
        md,
    )?;
    println!(
        "wrote calibration.parquet, calibration-residuals.parquet and calibration-curve.parquet in {}",
        dir.display()
    );
    Ok(0)
}

/// A residual with the slip of its trial.
type SlipResidual = (grouser::analysis::calibrate::Residual, Option<f64>);

/// (set, output, slip, model value) of the fitted model over 91 slips spanning the fit
/// trials, at the trials' mean measured load and the first trial's other settings.
fn fitted_curve(
    model: &dyn grouser::model::Model,
    base: &[f64],
    obs: &[grouser::analysis::calibrate::Observation],
    params: &[usize],
    values: &[f64],
    trials: &[&grouser::analysis::calibrate::Trial],
) -> Vec<(String, usize, f64, f64)> {
    let reg = model.registry();
    let (Some(s), Some(w), Some(first)) = (reg.index("s"), reg.index("W"), obs.first()) else {
        return Vec::new();
    };
    let slips: Vec<f64> = trials.iter().map(|t| t.slip).collect();
    let lo = slips.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = slips.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let load = trials.iter().map(|t| t.fz_n).sum::<f64>() / trials.len().max(1) as f64;
    let mut x = base.to_vec();
    for &(i, v) in &first.values {
        x[i] = v;
    }
    for (&p, &v) in params.iter().zip(values) {
        x[p] = v;
    }
    x[w] = load;
    let label = format!("fit (mean load {load:.1} N)");
    let mut y = vec![0.0; model.outputs().len()];
    let mut out = Vec::new();
    if lo >= hi || !lo.is_finite() {
        return out;
    }
    for k in 0..=90 {
        x[s] = lo + (hi - lo) * k as f64 / 90.0;
        if model.evaluate(&x, &mut y).is_ok() {
            for t in &first.targets {
                out.push((label.clone(), t.output, x[s], y[t.output]));
            }
        }
    }
    out
}
