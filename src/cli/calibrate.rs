//! `grouser calibrate`: fit a wheel model's parameters to measured single-wheel data (the
//! study's `[calibration]` section), say what the data determine, validate the fit and write
//! the calibration tables.

use super::common::{Fail, check_out, load, lock_folder};
use grouser::analysis::calibrate::{
    self, Calibration, FitParam, LmOptions, Prior, Residual, Trial, TrialMapping,
};
use grouser::model::Model;
use grouser::output;
use std::path::{Path, PathBuf};

/// Exit code when the fit completed but the data (and priors) do not determine every
/// fitted parameter: the contract's 3, "finished, but not all of it can be trusted".
const NOT_IDENTIFIED: u8 = super::exit::FAILED_SAMPLES;

pub(super) fn cmd_calibrate(path: &Path, out: Option<PathBuf>) -> Result<u8, Fail> {
    let study = load(path)?;
    super::common::refuse_external(&study, path, "calibrate")?;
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
    let model = model.as_ref();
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
    let key = |i: usize| study.registry.specs[i].key;
    let base = with(&study.base.values, &spec.select.overrides);
    let all_fit: Vec<FitParam> = spec
        .fit
        .iter()
        .map(|&(param, low, high)| FitParam {
            param,
            low,
            high,
            start: base[param].clamp(low, high),
            prior: spec
                .priors
                .iter()
                .find(|p| p.0 == param)
                .map(|&(_, mean, sd)| Prior { mean, sd }),
        })
        .collect();
    let map = TrialMapping {
        sigma_dp: spec.sigma_dp,
        sigma_z: spec.sigma_z,
        z_free_offset: spec.z_free_offset,
    };
    let both = TrialMapping {
        sigma_dp: Some(1.0),
        sigma_z: Some(1.0),
        z_free_offset: false,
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
    let observe = |ts: &[&Trial], m: &TrialMapping| {
        calibrate::observations_from_trials(model, ts, m)
            .map_err(|e| Fail(2, format!("error: {e}")))
    };
    let fail = |e: calibrate::CalibrationError| match e {
        calibrate::CalibrationError::Setup(_) => Fail(2, format!("error: {e}")),
        _ => Fail(1, format!("error: {e}")),
    };
    let obs = observe(&sel, &map)?;
    let run = |base: &[f64], obs: &[calibrate::Observation], fit: &[FitParam]| {
        calibrate::calibrate(model, base, obs, fit, &LmOptions::default())
    };
    let full = run(&base, &obs, &all_fit).map_err(fail)?;
    // The fit that is reported, validated and held out: the full one, or (refit =
    // "identifiable") the parameters the data determine, the others fixed at their starts.
    // A refit can leave a parameter undetermined that looked determined beside the others
    // (two parameters that trade off once a third is fixed): refit again without it, until
    // every refitted parameter is determined (at most one pass per parameter).
    let mut fit = all_fit.clone();
    let mut c = full.clone();
    let mut passes: Vec<String> = Vec::new();
    if spec.refit_identifiable {
        while c.identifiability.identifiable.iter().any(|k| !k) {
            let keep: Vec<FitParam> = fit
                .iter()
                .zip(&c.identifiability.identifiable)
                .filter(|(_, keep)| **keep)
                .map(|(f, _)| f.clone())
                .collect();
            if keep.is_empty() {
                return Err(Fail(
                    1,
                    "error: the data determine none of the fitted parameters: nothing to refit"
                        .into(),
                ));
            }
            fit = keep;
            c = run(&base, &obs, &fit).map_err(fail)?;
            passes.push(
                c.params
                    .iter()
                    .map(|&i| key(i))
                    .collect::<Vec<_>>()
                    .join(", "),
            );
        }
    }

    // Predictions on the fitted trials, the validation sets and the held-out slip levels.
    let mut sets: Vec<(String, Vec<Residual>)> = Vec::new();
    let r = calibrate::residuals(model, &base, &observe(&sel, &both)?, &c.params, &c.values)
        .map_err(|(i, e)| Fail(1, format!("error: trial {i}: {e}")))?;
    sets.push(("fit".into(), r));
    for v in &spec.validate {
        let vb = with(&study.base.values, &v.overrides);
        let vsel = pick(v);
        if vsel.is_empty() {
            eprintln!("warning: validation set `{}` matches no trial", v.label);
            continue;
        }
        match calibrate::residuals(model, &vb, &observe(&vsel, &both)?, &c.params, &c.values) {
            Ok(r) => sets.push((format!("validate: {}", v.label), r)),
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
            let Ok(cc) = run(&base, &observe(&train, &map)?, &fit) else {
                continue;
            };
            if let Ok(r) = calibrate::residuals(
                model,
                &base,
                &observe(&test, &both)?,
                &cc.params,
                &cc.values,
            ) {
                held.extend(r);
            }
        }
        sets.push(("held-out slip levels".into(), held));
    }
    let dp = output_index(model, "DP");
    let z = output_index(model, "z");
    // A free sinkage offset: report z errors with the fit's offset removed.
    let z_offset = c.offsets.iter().find(|o| o.0 == z).map(|o| o.1);
    if let Some(delta) = z_offset {
        for (_, r) in sets.iter_mut() {
            for x in r.iter_mut().filter(|x| x.output == z) {
                x.measured += delta;
            }
        }
    }
    let summary = |label: &str| -> String {
        sets.iter()
            .find(|(l, _)| l == label)
            .map(|(_, r)| {
                let (rms, max, _) = calibrate::error_summary(r, dp);
                format!("DP RMS {rms:.3} N, max {max:.3} N")
            })
            .unwrap_or_else(|| "-".into())
    };

    // The report: what was fitted, what the data determine, then the numbers.
    println!(
        "calibration of {} on {} trials ({}): {} after {} iterations",
        study.name,
        sel.len(),
        spec.select.label,
        c.stop,
        c.iterations
    );
    println!(
        "  fit: {}; held out (leave one slip level out): {}",
        summary("fit"),
        summary("held-out slip levels")
    );
    let (mut undetermined, mut by_prior) = report_identifiability(&full, &all_fit, &key);
    if spec.refit_identifiable {
        println!(
            "refit of the identifiable subset ({}), the others fixed at their start values{}:",
            c.params
                .iter()
                .map(|&i| key(i))
                .collect::<Vec<_>>()
                .join(", "),
            if passes.len() > 1 {
                format!(
                    " ({} passes: {}; a pass drops what the previous one left undetermined)",
                    passes.len(),
                    passes.join(" -> ")
                )
            } else {
                String::new()
            }
        );
        (undetermined, by_prior) = report_identifiability(&c, &fit, &key);
    }
    print_parameters(&c, &fit, &key);
    if let Some(delta) = z_offset {
        println!(
            "sinkage fitted up to its unknown reference: model − measured offset {:.2} mm, removed from the z errors below (and from `measured` in calibration-residuals.parquet)",
            delta * 1e3
        );
    }
    println!(
        "{:<48} {:>6} {:>10} {:>10} {:>12} {:>12}",
        "trials", "n", "DP rms N", "DP max N", "z rms mm", "z max mm"
    );
    for (label, r) in &sets {
        let (drms, dmax, n) = calibrate::error_summary(r, dp);
        let (zrms, zmax, _) = calibrate::error_summary(r, z);
        println!(
            "{label:<48} {n:>6} {drms:>10.3} {dmax:>10.3} {:>12.2} {:>12.2}",
            zrms * 1e3,
            zmax * 1e3
        );
    }

    // The tables.
    let dir = out.unwrap_or_else(|| study.output.clone());
    check_out(&dir, "the output folder")?;
    let _lock = lock_folder(&dir)?;
    let mut md = output::study_metadata(&study, model, 0);
    let id = &full.identifiability;
    md.push((
        "grouser.calibration_identifiability".into(),
        format!(
            "condition number {:.3e} of the data's weighted Jacobian in relative units; singular values {}",
            id.condition,
            id.singular_values
                .iter()
                .map(|v| format!("{v:.3e}"))
                .collect::<Vec<_>>()
                .join(", ")
        ),
    ));
    let rows: Vec<usize> = (0..all_fit.len()).collect();
    let fitted_value = |j: usize| {
        c.params
            .iter()
            .position(|&p| p == all_fit[j].param)
            .map(|k| c.values[k])
    };
    output::write_table(
        &dir.join("calibration.parquet"),
        vec![
            (
                "parameter",
                rows.iter()
                    .map(|&j| key(all_fit[j].param).to_string())
                    .collect(),
            ),
            (
                "determined",
                rows.iter()
                    .map(|&j| match &id.undetermined[j] {
                        None => "data".to_string(),
                        Some(_) if all_fit[j].prior.is_some() => "prior".to_string(),
                        Some(_) => "no".to_string(),
                    })
                    .collect(),
            ),
            (
                "why",
                rows.iter()
                    .map(|&j| id.undetermined[j].clone().unwrap_or_default())
                    .collect(),
            ),
            (
                "at_bound",
                rows.iter().map(|&j| full.at_bound[j].to_string()).collect(),
            ),
            (
                // false: held at its start value by refit = "identifiable".
                "fitted",
                rows.iter()
                    .map(|&j| fitted_value(j).is_some().to_string())
                    .collect(),
            ),
        ],
        vec![],
        vec![
            (
                "start",
                rows.iter().map(|&j| Some(all_fit[j].start)).collect(),
            ),
            (
                "value",
                rows.iter()
                    .map(|&j| fitted_value(j).or(Some(all_fit[j].start)))
                    .collect(),
            ),
            (
                "std_error",
                rows.iter()
                    .map(|&j| {
                        c.params
                            .iter()
                            .position(|&p| p == all_fit[j].param)
                            .and_then(|k| c.std_errors[k])
                    })
                    .collect(),
            ),
            ("low", rows.iter().map(|&j| Some(all_fit[j].low)).collect()),
            (
                "high",
                rows.iter().map(|&j| Some(all_fit[j].high)).collect(),
            ),
            (
                "prior_mean",
                rows.iter()
                    .map(|&j| all_fit[j].prior.as_ref().map(|p| p.mean))
                    .collect(),
            ),
            (
                "prior_sd",
                rows.iter()
                    .map(|&j| all_fit[j].prior.as_ref().map(|p| p.sd))
                    .collect(),
            ),
        ],
        md.clone(),
    )?;
    let outs = model.outputs();
    let res: Vec<(&str, &Residual)> = sets
        .iter()
        .flat_map(|(l, r)| r.iter().map(move |x| (l.as_str(), x)))
        .collect();
    let tk = |f: &dyn Fn(&calibrate::TrialKey) -> f64| -> Vec<Option<f64>> {
        res.iter().map(|r| r.1.trial.as_ref().map(f)).collect()
    };
    output::write_table(
        &dir.join("calibration-residuals.parquet"),
        vec![
            ("set", res.iter().map(|r| r.0.to_string()).collect()),
            (
                "wheel",
                res.iter()
                    .map(|r| {
                        r.1.trial
                            .as_ref()
                            .map(|t| t.wheel.clone())
                            .unwrap_or_default()
                    })
                    .collect(),
            ),
            (
                "output",
                res.iter().map(|r| outs[r.1.output].column()).collect(),
            ),
        ],
        vec![
            (
                "line",
                res.iter()
                    .map(|r| r.1.trial.as_ref().map(|t| t.line))
                    .collect(),
            ),
            (
                "trial",
                res.iter()
                    .map(|r| r.1.trial.as_ref().map(|t| t.trial))
                    .collect(),
            ),
        ],
        vec![
            ("beta_deg", tk(&|t| t.beta_deg)),
            ("Vry_mm_s", tk(&|t| t.vry_mm_s)),
            ("slip", tk(&|t| t.slip)),
            ("measured", res.iter().map(|r| Some(r.1.measured)).collect()),
            ("model", res.iter().map(|r| Some(r.1.model)).collect()),
            ("error", res.iter().map(|r| Some(r.1.error())).collect()),
        ],
        md.clone(),
    )?;
    let md_curve = md;
    // The fitted model along the slip range of the fit trials, at their mean load (the
    // report's calibration figure).
    let fitted_obs = observe(&sel, &both)?;
    let curve = fitted_curve(model, &base, &fitted_obs, &c.params, &c.values, &sel);
    output::write_table(
        &dir.join("calibration-curve.parquet"),
        vec![
            ("set", curve.iter().map(|r| r.0.clone()).collect()),
            ("output", curve.iter().map(|r| outs[r.1].column()).collect()),
        ],
        vec![],
        vec![
            ("slip", curve.iter().map(|r| Some(r.2)).collect()),
            ("model", curve.iter().map(|r| Some(r.3)).collect()),
        ],
        md_curve,
    )?;
    println!(
        "wrote calibration.parquet, calibration-residuals.parquet and calibration-curve.parquet in {}",
        dir.display()
    );
    if undetermined > 0 {
        eprintln!(
            "calibrate: {undetermined} fitted parameter(s) not determined by the data or a prior (exit status {NOT_IDENTIFIED})"
        );
        return Ok(NOT_IDENTIFIED);
    }
    if by_prior > 0 {
        eprintln!(
            "calibrate: {by_prior} fitted parameter(s) determined by their prior, not by the data"
        );
    }
    Ok(0)
}

fn output_index(model: &dyn Model, key: &str) -> usize {
    model
        .outputs()
        .iter()
        .position(|o| o.key == key)
        .unwrap_or(usize::MAX)
}

/// Print the identifiability block of the full fit; returns (parameters determined by
/// neither the data nor a prior, parameters determined only by their prior).
fn report_identifiability(
    c: &Calibration,
    fit: &[FitParam],
    key: &dyn Fn(usize) -> &'static str,
) -> (usize, usize) {
    let id = &c.identifiability;
    let names: Vec<&str> = c.params.iter().map(|&i| key(i)).collect();
    let not: Vec<usize> = (0..fit.len())
        .filter(|&j| id.undetermined[j].is_some())
        .collect();
    let by_prior = not.iter().filter(|&&j| fit[j].prior.is_some()).count();
    let undetermined = not.len() - by_prior;
    if not.is_empty() {
        println!(
            "identifiability: the data determine all {} fitted parameters (condition number {:.2e})",
            fit.len(),
            id.condition
        );
        return (0, 0);
    }
    println!(
        "IDENTIFIABILITY: the data do not determine {} of the {} fitted parameters{}:",
        not.len(),
        fit.len(),
        if by_prior > 0 {
            format!(" ({by_prior} of them held by a prior on a published value)")
        } else {
            String::new()
        }
    );
    for &j in &not {
        println!(
            "  {:<8} {}{}",
            names[j],
            id.undetermined[j].as_deref().unwrap_or(""),
            if fit[j].prior.is_some() {
                "; determined by its prior instead"
            } else {
                ""
            }
        );
    }
    println!(
        "  weighted Jacobian in relative units: condition number {:.2e}, singular values {}",
        id.condition,
        id.singular_values
            .iter()
            .map(|v| format!("{v:.2e}"))
            .collect::<Vec<_>>()
            .join(" ")
    );
    for w in &id.weak {
        let mut terms: Vec<(usize, f64)> = w
            .loadings
            .iter()
            .copied()
            .enumerate()
            .filter(|(_, l)| l.abs() >= 0.2)
            .collect();
        terms.sort_by(|a, b| b.1.abs().total_cmp(&a.1.abs()));
        println!(
            "  fixed only to ±{:.0} % (1 sd, relative): {}",
            100.0 * w.relative_sd.min(1e6),
            terms
                .iter()
                .map(|(j, l)| format!("{l:+.2}·{}", names[*j]))
                .collect::<Vec<_>>()
                .join(" ")
        );
    }
    let mut pairs = Vec::new();
    for a in 0..fit.len() {
        for b in a + 1..fit.len() {
            let r = c.correlation[a][b];
            if r.is_finite() && r.abs() >= 0.95 {
                pairs.push(format!("{}–{} {r:+.2}", names[a], names[b]));
            }
        }
    }
    if !pairs.is_empty() {
        println!(
            "  correlated at |r| ≥ 0.95 (the data fix only their combination): {}",
            pairs.join(", ")
        );
    }
    let subset: Vec<&str> = (0..fit.len())
        .filter(|&j| id.identifiable[j])
        .map(|j| names[j])
        .collect();
    println!(
        "  identifiable subset: {}. Fit only these (refit = \"identifiable\" under [calibration]) or regularise the others towards published values (prior.<key> = [mean, sd]).",
        if subset.is_empty() {
            "none".to_string()
        } else {
            subset.join(", ")
        }
    );
    (undetermined, by_prior)
}

/// The parameter table and the correlations of `c`.
fn print_parameters(c: &Calibration, fit: &[FitParam], key: &dyn Fn(usize) -> &'static str) {
    println!(
        "{:<10} {:>12} {:>12} {:>12} {:>12} {:>16}  note",
        "parameter", "value", "std error", "low", "high", "prior"
    );
    for (k, &p) in c.params.iter().enumerate() {
        let prior = fit
            .iter()
            .find(|f| f.param == p)
            .and_then(|f| f.prior.as_ref())
            .map(|pr| format!("{:.3e}±{:.1e}", pr.mean, pr.sd))
            .unwrap_or_else(|| "-".into());
        println!(
            "{:<10} {:>12.5e} {:>12} {:>12.4e} {:>12.4e} {:>16}  {}",
            key(p),
            c.values[k],
            c.std_errors[k]
                .map(|s| format!("{s:.3e}"))
                .unwrap_or_else(|| "-".into()),
            c.low[k],
            c.high[k],
            prior,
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
            key(c.params[k]),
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
}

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
