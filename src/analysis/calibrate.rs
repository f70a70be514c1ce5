//! Calibration: fit chosen model parameters to measurements by weighted nonlinear least
//! squares, with a bounded Levenberg–Marquardt method.
//!
//! * Residuals r_i = (model_i − measured_i)/σ_i for every target of every observation; an
//!   observation sets some parameters (slip, load, slip angle ...) on top of a base point.
//! * Jacobian from the model's exact AD derivatives (`Model::derivative`).
//! * Steps solve the damped problem min ‖J δ + r‖² + μ‖D δ‖² by Householder QR (faer, via
//!   `global::stats::least_squares`) in coordinates scaled to each parameter's bounds;
//!   bounds are respected by projection (a step is clipped to the box, and a parameter on
//!   a bound whose gradient points outward is held for that step). μ follows Nielsen's
//!   update; D is Moré's running column-norm scaling.
//! * At the solution: standard errors from s²(JᵀJ)⁻¹ over the parameters not on a bound
//!   (s² the reduced χ², i.e. the σ's are taken as relative weights), the correlation
//!   matrix, and every residual.
//!
//! Deterministic: the same inputs give bit-identical results. Pure: no I/O; the measured
//! single-wheel data are parsed from text (`parse_single_wheel_csv`).

use super::global::stats::least_squares;
use crate::model::{Invalid, Model};
use crate::params::Registry;
use faer::Mat;

/// One measured quantity of an observation.
#[derive(Debug, Clone, PartialEq)]
pub struct Target {
    /// Index into the model's outputs.
    pub output: usize,
    pub measured: f64,
    /// Standard uncertainty (weight 1/σ), in the output's unit.
    pub sigma: f64,
}

/// One experiment: parameter values that differ from the base point, and what was measured.
#[derive(Debug, Clone, PartialEq)]
pub struct Observation {
    pub label: String,
    /// `(registry index, value)` pairs set on top of the base point.
    pub values: Vec<(usize, f64)>,
    pub targets: Vec<Target>,
}

/// A fitted parameter with its bounds and start value (SI).
#[derive(Debug, Clone, PartialEq)]
pub struct FitParam {
    pub param: usize,
    pub low: f64,
    pub high: f64,
    pub start: f64,
}

/// Levenberg–Marquardt settings.
#[derive(Debug, Clone, PartialEq)]
pub struct LmOptions {
    pub max_iterations: usize,
    /// μ₀ = τ·max diag(JᵀJ).
    pub tau: f64,
    /// Stop when an accepted step lowers the cost by less than `ftol`·cost.
    pub ftol: f64,
    /// Stop when the step (in bound-scaled coordinates) is below `xtol`.
    pub xtol: f64,
    /// Stop when the projected gradient (bound-scaled) is below `gtol`.
    pub gtol: f64,
}

impl Default for LmOptions {
    fn default() -> Self {
        LmOptions {
            max_iterations: 500,
            tau: 1e-3,
            ftol: 1e-15,
            xtol: 1e-13,
            gtol: 1e-13,
        }
    }
}

/// One residual at the solution (or at any evaluated point).
#[derive(Debug, Clone, PartialEq)]
pub struct Residual {
    pub observation: usize,
    pub output: usize,
    pub measured: f64,
    pub model: f64,
    pub sigma: f64,
}

impl Residual {
    /// model − measured, in the output's unit.
    pub fn error(&self) -> f64 {
        self.model - self.measured
    }
}

/// The result of a calibration.
#[derive(Debug, Clone, PartialEq)]
pub struct Calibration {
    /// Registry indices of the fitted parameters.
    pub params: Vec<usize>,
    pub start: Vec<f64>,
    pub values: Vec<f64>,
    pub low: Vec<f64>,
    pub high: Vec<f64>,
    /// Whether each fitted value ended on one of its bounds.
    pub at_bound: Vec<bool>,
    /// Standard errors (None on a bound, or when JᵀJ is singular).
    pub std_errors: Vec<Option<f64>>,
    /// Correlations (NaN for parameters on a bound).
    pub correlation: Vec<Vec<f64>>,
    pub residuals: Vec<Residual>,
    /// ½Σr² of the weighted residuals.
    pub cost: f64,
    /// Degrees of freedom: residuals − parameters not on a bound.
    pub dof: usize,
    pub iterations: usize,
    /// Model evaluations (plain and derivative calls).
    pub evaluations: usize,
    /// Why the iteration stopped.
    pub stop: &'static str,
    pub converged: bool,
}

/// Why a calibration cannot run.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CalibrationError {
    #[error("calibration setup: {0}")]
    Setup(String),
    #[error("observation `{observation}` cannot be evaluated at the start point: {reason}")]
    Start {
        observation: String,
        reason: Invalid,
    },
    #[error("calibration linear algebra: {0}")]
    Linear(String),
}

/// RMS and maximum absolute error (model − measured) of the residuals for one output.
pub fn error_summary(res: &[Residual], output: usize) -> (f64, f64, usize) {
    let e: Vec<f64> = res
        .iter()
        .filter(|r| r.output == output)
        .map(Residual::error)
        .collect();
    if e.is_empty() {
        return (f64::NAN, f64::NAN, 0);
    }
    let rms = (e.iter().map(|v| v * v).sum::<f64>() / e.len() as f64).sqrt();
    let max = e.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    (rms, max, e.len())
}

/// The point of observation `o` with fitted values `values` for `params`.
fn point(base: &[f64], params: &[usize], values: &[f64], o: &Observation) -> Vec<f64> {
    let mut x = base.to_vec();
    for (&p, &v) in params.iter().zip(values) {
        x[p] = v;
    }
    for &(p, v) in &o.values {
        x[p] = v;
    }
    x
}

/// Residuals of every observation at `values` (a model error names the observation).
pub fn residuals(
    model: &dyn Model,
    base: &[f64],
    observations: &[Observation],
    params: &[usize],
    values: &[f64],
) -> Result<Vec<Residual>, (usize, Invalid)> {
    let mut out = vec![0.0; model.outputs().len()];
    let mut res = Vec::new();
    for (i, o) in observations.iter().enumerate() {
        let x = point(base, params, values, o);
        model.evaluate(&x, &mut out).map_err(|e| (i, e))?;
        for t in &o.targets {
            res.push(Residual {
                observation: i,
                output: t.output,
                measured: t.measured,
                model: out[t.output],
                sigma: t.sigma,
            });
        }
    }
    Ok(res)
}

/// Weighted Jacobian (rows: residuals, columns: fitted parameters), in parameter units.
fn jacobian(
    model: &dyn Model,
    base: &[f64],
    observations: &[Observation],
    params: &[usize],
    values: &[f64],
    evals: &mut usize,
) -> Result<Mat<f64>, (usize, Invalid)> {
    let m: usize = observations.iter().map(|o| o.targets.len()).sum();
    let mut j = Mat::<f64>::zeros(m, params.len());
    let mut d = vec![0.0; model.outputs().len()];
    let mut row = 0;
    for (i, o) in observations.iter().enumerate() {
        let x = point(base, params, values, o);
        for (c, &p) in params.iter().enumerate() {
            *evals += 1;
            match model.derivative(&x, p, &mut d) {
                Some(Ok(())) => {}
                Some(Err(e)) => return Err((i, e)),
                None => {
                    return Err((
                        i,
                        Invalid::Domain {
                            key: "model",
                            value: f64::NAN,
                            requirement: format!(
                                "{} has no AD derivative; calibration needs one",
                                model.name()
                            ),
                        },
                    ));
                }
            }
            for (k, t) in o.targets.iter().enumerate() {
                j[(row + k, c)] = d[t.output] / t.sigma;
            }
        }
        row += o.targets.len();
    }
    Ok(j)
}

fn weighted(res: &[Residual]) -> Vec<f64> {
    res.iter()
        .map(|r| (r.model - r.measured) / r.sigma)
        .collect()
}

fn half_sq(r: &[f64]) -> f64 {
    0.5 * r.iter().map(|v| v * v).sum::<f64>()
}

/// Fit `fit` parameters of `model` (base point `base`, registry order) to `observations`.
pub fn calibrate(
    model: &dyn Model,
    base: &[f64],
    observations: &[Observation],
    fit: &[FitParam],
    opts: &LmOptions,
) -> Result<Calibration, CalibrationError> {
    let reg = model.registry();
    check_setup(reg, base, observations, fit)?;
    let p = fit.len();
    let params: Vec<usize> = fit.iter().map(|f| f.param).collect();
    let low: Vec<f64> = fit.iter().map(|f| f.low).collect();
    let high: Vec<f64> = fit.iter().map(|f| f.high).collect();
    let span: Vec<f64> = fit.iter().map(|f| f.high - f.low).collect();
    let to_x = |u: &[f64]| -> Vec<f64> { (0..p).map(|j| low[j] + span[j] * u[j]).collect() };
    let mut u: Vec<f64> = fit
        .iter()
        .map(|f| ((f.start - f.low) / (f.high - f.low)).clamp(0.0, 1.0))
        .collect();
    let mut evals = 0usize;
    let start_err = |(i, e): (usize, Invalid)| CalibrationError::Start {
        observation: observations[i].label.clone(),
        reason: e,
    };
    let mut x = to_x(&u);
    let mut res = residuals(model, base, observations, &params, &x).map_err(start_err)?;
    evals += observations.len();
    let mut r = weighted(&res);
    let mut cost = half_sq(&r);
    let mut jx = jacobian(model, base, observations, &params, &x, &mut evals).map_err(start_err)?;
    let scale_u = |jx: &Mat<f64>| Mat::from_fn(jx.nrows(), p, |i, j| jx[(i, j)] * span[j]);
    let mut ju = scale_u(&jx);
    let m = r.len();
    let col_norm = |j: &Mat<f64>, c: usize| {
        (0..j.nrows())
            .map(|i| j[(i, c)] * j[(i, c)])
            .sum::<f64>()
            .sqrt()
    };
    let mut dscale: Vec<f64> = (0..p).map(|c| col_norm(&ju, c)).collect();
    let dmax = dscale.iter().cloned().fold(0.0, f64::max).max(1e-300);
    for d in dscale.iter_mut() {
        *d = d.max(1e-8 * dmax);
    }
    let mut mu = opts.tau * dscale.iter().map(|d| d * d).fold(0.0, f64::max);
    let mut nu = 2.0;
    let mut stop = "max_iterations";
    let mut converged = false;
    let mut iterations = 0;
    for it in 0..opts.max_iterations {
        iterations = it + 1;
        let g: Vec<f64> = (0..p)
            .map(|c| (0..m).map(|i| ju[(i, c)] * r[i]).sum())
            .collect();
        let free: Vec<usize> = (0..p)
            .filter(|&c| !((u[c] <= 0.0 && g[c] > 0.0) || (u[c] >= 1.0 && g[c] < 0.0)))
            .collect();
        let pg = free.iter().map(|&c| g[c].abs()).fold(0.0, f64::max);
        if free.is_empty() || pg <= opts.gtol {
            stop = "gradient";
            converged = true;
            break;
        }
        let nf = free.len();
        let sq = mu.sqrt();
        let a = Mat::from_fn(m + nf, nf, |i, c| {
            if i < m {
                ju[(i, free[c])]
            } else if i - m == c {
                sq * dscale[free[c]]
            } else {
                0.0
            }
        });
        let b = Mat::from_fn(m + nf, 1, |i, _| if i < m { -r[i] } else { 0.0 });
        let sol = least_squares(a.as_ref(), b.as_ref(), false)
            .map_err(|e| CalibrationError::Linear(e.to_string()))?;
        let mut un = u.clone();
        for (k, &c) in free.iter().enumerate() {
            un[c] = (u[c] + sol.coefficients[(k, 0)]).clamp(0.0, 1.0);
        }
        let step: Vec<f64> = (0..p).map(|c| un[c] - u[c]).collect();
        let step_norm = step.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        if step_norm <= opts.xtol {
            stop = "step";
            converged = true;
            break;
        }
        // Predicted reduction of the linear model for the (projected) step.
        let lin: Vec<f64> = (0..m)
            .map(|i| r[i] + (0..p).map(|c| ju[(i, c)] * step[c]).sum::<f64>())
            .collect();
        let pred = cost - half_sq(&lin);
        let xn = to_x(&un);
        evals += observations.len();
        let trial = residuals(model, base, observations, &params, &xn);
        let accepted = match &trial {
            Ok(res_n) => {
                let rn = weighted(res_n);
                let cn = half_sq(&rn);
                if cn < cost && pred > 0.0 {
                    let rho = (cost - cn) / pred;
                    let small = cost - cn <= opts.ftol * cost;
                    u = un;
                    x = xn;
                    res = res_n.clone();
                    r = rn;
                    cost = cn;
                    jx = jacobian(model, base, observations, &params, &x, &mut evals)
                        .map_err(start_err)?;
                    ju = scale_u(&jx);
                    for (c, d) in dscale.iter_mut().enumerate() {
                        *d = d.max(col_norm(&ju, c));
                    }
                    mu *= (1.0 / 3.0f64).max(1.0 - (2.0 * rho - 1.0).powi(3));
                    nu = 2.0;
                    if small {
                        stop = "cost";
                        converged = true;
                    }
                    true
                } else {
                    false
                }
            }
            Err(_) => false,
        };
        if converged {
            break;
        }
        if !accepted {
            mu *= nu;
            nu *= 2.0;
            if !mu.is_finite() {
                stop = "damping";
                break;
            }
        }
    }

    // Uncertainties over the parameters that are not on a bound.
    let at_bound: Vec<bool> = u.iter().map(|&v| v <= 1e-12 || v >= 1.0 - 1e-12).collect();
    let interior: Vec<usize> = (0..p).filter(|&c| !at_bound[c]).collect();
    let dof = m.saturating_sub(interior.len());
    let s2 = if dof > 0 {
        2.0 * cost / dof as f64
    } else {
        f64::NAN
    };
    let mut std_errors = vec![None; p];
    let mut correlation = vec![vec![f64::NAN; p]; p];
    if !interior.is_empty() {
        let ji = Mat::from_fn(m, interior.len(), |i, c| jx[(i, interior[c])]);
        let eye = Mat::from_fn(m, m, |i, j| if i == j { 1.0 } else { 0.0 });
        if let Ok(pinv) = least_squares(ji.as_ref(), eye.as_ref(), false) {
            let pm = &pinv.coefficients;
            let k = interior.len();
            let cov = Mat::from_fn(k, k, |a, b| {
                (0..m).map(|i| pm[(a, i)] * pm[(b, i)]).sum::<f64>() * s2
            });
            for a in 0..k {
                std_errors[interior[a]] = Some(cov[(a, a)].sqrt());
                for b in 0..k {
                    correlation[interior[a]][interior[b]] =
                        cov[(a, b)] / (cov[(a, a)] * cov[(b, b)]).sqrt();
                }
            }
        }
    }
    Ok(Calibration {
        params,
        start: fit.iter().map(|f| f.start).collect(),
        values: x,
        low,
        high,
        at_bound,
        std_errors,
        correlation,
        residuals: res,
        cost,
        dof,
        iterations,
        evaluations: evals,
        stop,
        converged,
    })
}

fn check_setup(
    reg: Registry,
    base: &[f64],
    observations: &[Observation],
    fit: &[FitParam],
) -> Result<(), CalibrationError> {
    let bad = |m: String| Err(CalibrationError::Setup(m));
    if base.len() != reg.len() {
        return bad(format!(
            "the base point has {} values, the model has {} parameters",
            base.len(),
            reg.len()
        ));
    }
    if fit.is_empty() {
        return bad("no parameters to fit".into());
    }
    for (i, f) in fit.iter().enumerate() {
        if f.param >= reg.len() {
            return bad(format!("fitted parameter index {} out of range", f.param));
        }
        let key = reg.specs[f.param].key;
        if fit[..i].iter().any(|g| g.param == f.param) {
            return bad(format!("`{key}` is fitted twice"));
        }
        if f.low.partial_cmp(&f.high) != Some(std::cmp::Ordering::Less)
            || !f.low.is_finite()
            || !f.high.is_finite()
        {
            return bad(format!(
                "`{key}`: bounds must be finite with low < high, got [{}, {}]",
                f.low, f.high
            ));
        }
        if !(f.low <= f.start && f.start <= f.high) {
            return bad(format!(
                "`{key}`: start {} is outside its bounds [{}, {}]",
                f.start, f.low, f.high
            ));
        }
        if observations
            .iter()
            .any(|o| o.values.iter().any(|v| v.0 == f.param))
        {
            return bad(format!("`{key}` is both fitted and set by an observation"));
        }
    }
    let m: usize = observations.iter().map(|o| o.targets.len()).sum();
    if m < fit.len() {
        return bad(format!(
            "{m} measured values cannot determine {} parameters",
            fit.len()
        ));
    }
    for o in observations {
        for t in &o.targets {
            if t.sigma.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater)
                || !t.measured.is_finite()
            {
                return bad(format!(
                    "observation `{}`: every target needs a finite value and σ > 0",
                    o.label
                ));
            }
        }
    }
    Ok(())
}

/// One trial of a single-wheel testbed data set (the columns of
/// `data/measurements/pavlov-johnson-single-wheel.csv`, units as in its header).
#[derive(Debug, Clone, PartialEq)]
pub struct Trial {
    pub wheel: String,
    pub beta_deg: f64,
    /// Commanded rim speed, mm/s (the set-point that groups replicate trials).
    pub vry_mm_s: f64,
    pub trial: u32,
    pub slip: f64,
    /// Drawbar pull (forward force), N.
    pub fx_n: f64,
    pub fy_n: f64,
    /// Normal load, N.
    pub fz_n: f64,
    pub z_mm: f64,
    pub vx_mm_s: f64,
}

/// The header the parser expects.
pub const SINGLE_WHEEL_HEADER: &str =
    "wheel,beta_deg,Vry_mm_s,trial,slip,Fx_forward_N,Fy_lateral_N,Fz_N,Z_mm,Vx_mm_s";

/// Parse the single-wheel CSV text (header required, `#` comment lines allowed).
pub fn parse_single_wheel_csv(text: &str) -> Result<Vec<Trial>, String> {
    let mut lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty() && !l.starts_with('#'));
    let Some((_, header)) = lines.next() else {
        return Err("empty measurement file".into());
    };
    if header.trim() != SINGLE_WHEEL_HEADER {
        return Err(format!(
            "unexpected header `{}`: expected `{SINGLE_WHEEL_HEADER}`",
            header.trim()
        ));
    }
    let mut out = Vec::new();
    for (i, line) in lines {
        let f: Vec<&str> = line.split(',').map(str::trim).collect();
        if f.len() != 10 {
            return Err(format!(
                "line {}: expected 10 fields, found {}",
                i + 1,
                f.len()
            ));
        }
        let num = |k: usize| -> Result<f64, String> {
            f[k].parse::<f64>().map_err(|_| {
                format!(
                    "line {}: field {} (`{}`) is not a number",
                    i + 1,
                    k + 1,
                    f[k]
                )
            })
        };
        out.push(Trial {
            wheel: f[0].to_string(),
            beta_deg: num(1)?,
            vry_mm_s: num(2)?,
            trial: f[3]
                .parse()
                .map_err(|_| format!("line {}: trial `{}` is not an integer", i + 1, f[3]))?,
            slip: num(4)?,
            fx_n: num(5)?,
            fy_n: num(6)?,
            fz_n: num(7)?,
            z_mm: num(8)?,
            vx_mm_s: num(9)?,
        });
    }
    Ok(out)
}

/// How trials become observations of a wheel model with registry keys `s`, `W`, `beta`
/// and outputs `DP`, `z`.
#[derive(Debug, Clone, PartialEq)]
pub struct TrialMapping {
    /// σ of the drawbar pull, N (None: DP is not a target).
    pub sigma_dp: Option<f64>,
    /// σ of the sinkage, m (None: sinkage is not a target).
    pub sigma_z: Option<f64>,
}

/// Observations for `trials`: each sets slip, load and slip angle from the trial.
pub fn observations_from_trials(
    model: &dyn Model,
    trials: &[&Trial],
    map: &TrialMapping,
) -> Result<Vec<Observation>, String> {
    let reg = model.registry();
    let idx = |k: &str| {
        reg.index(k)
            .ok_or_else(|| format!("model {} has no parameter `{k}`", model.name()))
    };
    let out = |k: &str| {
        model
            .outputs()
            .iter()
            .position(|o| o.key == k)
            .ok_or_else(|| format!("model {} has no output `{k}`", model.name()))
    };
    let (s, w, beta) = (idx("s")?, idx("W")?, idx("beta")?);
    let (dp, z) = (out("DP")?, out("z")?);
    Ok(trials
        .iter()
        .map(|t| {
            let mut targets = Vec::new();
            if let Some(sig) = map.sigma_dp {
                targets.push(Target {
                    output: dp,
                    measured: t.fx_n,
                    sigma: sig,
                });
            }
            if let Some(sig) = map.sigma_z {
                targets.push(Target {
                    output: z,
                    measured: t.z_mm * 1e-3,
                    sigma: sig,
                });
            }
            Observation {
                label: format!(
                    "{} β={}° Vry={} mm/s trial {} (s={})",
                    t.wheel, t.beta_deg, t.vry_mm_s, t.trial, t.slip
                ),
                values: vec![(s, t.slip), (w, t.fz_n), (beta, t.beta_deg.to_radians())],
                targets,
            }
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::testfns::Linear;

    #[test]
    fn calibrate_recovers_truth_and_respects_bounds() {
        // y = Σ x_i: fit x0 to data generated with x0 = 0.2 while x2 varies per observation.
        let m = Linear::default();
        let base = vec![0.5; 5];
        let obs: Vec<Observation> = (0..6)
            .map(|k| {
                let v = 0.1 * k as f64;
                let y = 0.2 + 0.5 + v + 0.5 + 0.5 + 0.01 * ((k % 2) as f64 - 0.5);
                Observation {
                    label: format!("o{k}"),
                    values: vec![(2, v)],
                    targets: vec![Target {
                        output: 0,
                        measured: y,
                        sigma: 0.01,
                    }],
                }
            })
            .collect();
        let fit = [FitParam {
            param: 0,
            low: 0.0,
            high: 1.0,
            start: 0.9,
        }];
        let c = calibrate(&m, &base, &obs, &fit, &LmOptions::default()).unwrap();
        assert!(c.converged, "{}", c.stop);
        assert!((c.values[0] - 0.2).abs() < 1e-9, "{}", c.values[0]);
        // residuals ±0.005, σ 0.01: reduced χ² = 6·0.25/5, SE = sqrt(0.3/6)·0.01
        let se = c.std_errors[0].unwrap();
        assert!((se - (0.3f64 / 6.0).sqrt() * 0.01).abs() < 1e-9, "{se}");
        assert_eq!(c.correlation[0][0], 1.0);
        // The truth outside the bounds: the fit ends on the bound, without a standard error.
        let fitb = [FitParam {
            param: 0,
            low: 0.5,
            high: 1.0,
            start: 0.9,
        }];
        let cb = calibrate(&m, &base, &obs, &fitb, &LmOptions::default()).unwrap();
        assert_eq!(cb.values[0], 0.5);
        assert!(cb.at_bound[0] && cb.std_errors[0].is_none());
        // Setup errors are named.
        let e = calibrate(
            &m,
            &base,
            &obs,
            &[FitParam {
                param: 2,
                low: 0.0,
                high: 1.0,
                start: 0.5,
            }],
            &LmOptions::default(),
        )
        .unwrap_err();
        assert!(e.to_string().contains("both fitted and set"), "{e}");
    }

    #[test]
    fn csv_parser_checks_header_and_fields() {
        let ok = format!(
            "{SINGLE_WHEEL_HEADER}\ngrouser,0.0,10.0,1,0.0033,-1.6113,-0.8614,25.6773,16.17,9.9953\n"
        );
        let t = parse_single_wheel_csv(&ok).unwrap();
        assert_eq!(t.len(), 1);
        assert_eq!(t[0].fz_n, 25.6773);
        assert!(
            parse_single_wheel_csv("a,b\n")
                .unwrap_err()
                .contains("unexpected header")
        );
        let bad = format!("{SINGLE_WHEEL_HEADER}\ngrouser,0.0,10.0,1,x,-1.6,-0.8,25.6,16.1,9.9\n");
        assert!(parse_single_wheel_csv(&bad).unwrap_err().contains("line 2"));
    }
}
