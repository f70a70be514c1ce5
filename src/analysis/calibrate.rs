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
//! * Optional Gaussian priors (`Prior`, from published values) regularise the fit: each adds
//!   the residual (x − mean)/sd, so the data decide where they can and the published value
//!   where they cannot.
//! * At the solution: standard errors from s²(JᵀJ)⁻¹ over the parameters not on a bound
//!   (s² the reduced χ², i.e. the σ's are taken as relative weights), the correlation
//!   matrix, every residual (keyed by the measured trial), and the **identifiability** of
//!   the fit from the data alone (`Identifiability`): the singular values of the weighted
//!   Jacobian in relative units, its condition number, the parameter combinations the data
//!   do not determine, and an identifiable subset.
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
    /// The measurement's zero is unknown (a constant offset common to every target of
    /// this output, e.g. a hand-set sinkage reference): the fit profiles the offset out
    /// (weighted least squares over it) and reports it.
    pub free_offset: bool,
}

/// One experiment: parameter values that differ from the base point, and what was measured.
#[derive(Debug, Clone, PartialEq)]
pub struct Observation {
    pub label: String,
    /// The measured trial's identifiers, when it came from single-wheel data.
    pub trial: Option<TrialKey>,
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
    /// A Gaussian prior (regularisation towards a published value), if any.
    pub prior: Option<Prior>,
}

/// A Gaussian prior on a fitted parameter (SI): the fit adds the residual (x − mean)/sd.
#[derive(Debug, Clone, PartialEq)]
pub struct Prior {
    pub mean: f64,
    pub sd: f64,
}

/// A direction in parameter space along which the data constrain the fit weakly.
#[derive(Debug, Clone, PartialEq)]
pub struct WeakDirection {
    /// Singular value over the largest one.
    pub ratio: f64,
    /// One-standard-deviation *relative* uncertainty along the direction (s/σ_i, with s²
    /// the reduced χ²): 1 means the data fix this combination only to ±100 %.
    pub relative_sd: f64,
    /// The unit direction, one loading per fitted parameter (relative changes δx_j/|x_j|).
    pub loadings: Vec<f64>,
}

/// What the measured data alone determine (priors left out), at the solution.
#[derive(Debug, Clone, PartialEq)]
pub struct Identifiability {
    /// Singular values of the weighted Jacobian with each column scaled to a relative
    /// change of its parameter (s_j·∂r/∂x_j, s_j = max(|x_j|, 1 % of its bound span), so a
    /// value near 0 is judged on the scale of its range), descending.
    pub singular_values: Vec<f64>,
    /// Largest over smallest singular value (∞ when one is 0).
    pub condition: f64,
    /// Directions whose relative sd exceeds `UNDETERMINED`, weakest first.
    pub weak: Vec<WeakDirection>,
    /// Per fitted parameter: why the data do not determine it, or `None`.
    pub undetermined: Vec<Option<String>>,
    /// The parameters an identifiable subset keeps (not on a bound, and the data determine
    /// every direction of the subset): fit these, fix or regularise the others.
    pub identifiable: Vec<bool>,
}

impl Identifiability {
    /// True when the data determine every fitted parameter.
    pub fn is_identified(&self) -> bool {
        self.undetermined.iter().all(Option::is_none)
    }
}

/// One-sd relative uncertainty above which a direction counts as not determined by the
/// data (±50 %).
pub const UNDETERMINED: f64 = 0.5;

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

/// The measured data's own identifiers of a trial (`Trial`'s key columns).
#[derive(Debug, Clone, PartialEq)]
pub struct TrialKey {
    /// Line of the trial in the measurement file (1-based, the header is line 1).
    pub line: u32,
    pub wheel: String,
    pub beta_deg: f64,
    pub vry_mm_s: f64,
    pub trial: u32,
    pub slip: f64,
}

/// One residual at the solution (or at any evaluated point).
#[derive(Debug, Clone, PartialEq)]
pub struct Residual {
    /// Position of the observation in the list it was computed from.
    pub observation: usize,
    /// The measured trial it belongs to, when the observation came from one.
    pub trial: Option<TrialKey>,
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
    /// What the data alone determine.
    pub identifiability: Identifiability,
    /// Fitted offsets (model − measured) of the outputs with `free_offset` targets.
    pub offsets: Vec<(usize, f64)>,
    /// Residual rows added by priors.
    pub prior_rows: usize,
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
                trial: o.trial.clone(),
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

/// Residual rows of each output whose targets have a free offset: (output, [(row, 1/σ)]).
fn offset_groups(observations: &[Observation]) -> Vec<(usize, Vec<(usize, f64)>)> {
    let mut groups: Vec<(usize, Vec<(usize, f64)>)> = Vec::new();
    let mut row = 0;
    for o in observations {
        for t in &o.targets {
            if t.free_offset {
                match groups.iter_mut().find(|g| g.0 == t.output) {
                    Some(g) => g.1.push((row, 1.0 / t.sigma)),
                    None => groups.push((t.output, vec![(row, 1.0 / t.sigma)])),
                }
            }
            row += 1;
        }
    }
    groups
}

/// Profile the free offsets out of weighted residuals `r` (r_i = w_i·e_i): with
/// δ = Σ w_i² e_i / Σ w_i², r_i ← w_i (e_i − δ). Returns each group's δ.
fn profile_residuals(r: &mut [f64], groups: &[(usize, Vec<(usize, f64)>)]) -> Vec<(usize, f64)> {
    groups
        .iter()
        .map(|(out, rows)| {
            let ww: f64 = rows.iter().map(|(_, w)| w * w).sum();
            let delta = rows.iter().map(|&(i, w)| w * r[i]).sum::<f64>() / ww;
            for &(i, w) in rows {
                r[i] -= w * delta;
            }
            (*out, delta)
        })
        .collect()
}

/// The same projection on the weighted Jacobian's rows: J_i ← J_i − w_i Σ_j w_j J_j / Σ w_j².
fn profile_jacobian(j: &mut Mat<f64>, groups: &[(usize, Vec<(usize, f64)>)]) {
    for (_, rows) in groups {
        let ww: f64 = rows.iter().map(|(_, w)| w * w).sum();
        for c in 0..j.ncols() {
            let m = rows.iter().map(|&(i, w)| w * j[(i, c)]).sum::<f64>() / ww;
            for &(i, w) in rows {
                j[(i, c)] -= w * m;
            }
        }
    }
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
    let priors: Vec<(usize, f64, f64)> = fit
        .iter()
        .enumerate()
        .filter_map(|(j, f)| f.prior.as_ref().map(|p| (j, p.mean, p.sd)))
        .collect();
    // Weighted residuals: the data's (free offsets profiled out), then one row per prior.
    let groups = offset_groups(observations);
    let weighted_all = |res: &[Residual], x: &[f64]| -> Vec<f64> {
        let mut r = weighted(res);
        profile_residuals(&mut r, &groups);
        r.extend(priors.iter().map(|&(j, mean, sd)| (x[j] - mean) / sd));
        r
    };
    let with_priors = |jd: &Mat<f64>| -> Mat<f64> {
        let mut jd = jd.clone();
        profile_jacobian(&mut jd, &groups);
        let md = jd.nrows();
        Mat::from_fn(md + priors.len(), p, |i, c| {
            if i < md {
                jd[(i, c)]
            } else {
                let (j, _, sd) = priors[i - md];
                if j == c { 1.0 / sd } else { 0.0 }
            }
        })
    };
    let mut x = to_x(&u);
    let mut res = residuals(model, base, observations, &params, &x).map_err(start_err)?;
    evals += observations.len();
    let mut r = weighted_all(&res, &x);
    let mut cost = half_sq(&r);
    let mut jd = jacobian(model, base, observations, &params, &x, &mut evals).map_err(start_err)?;
    let mut jx = with_priors(&jd);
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
                let rn = weighted_all(res_n, &xn);
                let cn = half_sq(&rn);
                if cn < cost && pred > 0.0 {
                    let rho = (cost - cn) / pred;
                    let small = cost - cn <= opts.ftol * cost;
                    u = un;
                    x = xn;
                    res = res_n.clone();
                    r = rn;
                    cost = cn;
                    jd = jacobian(model, base, observations, &params, &x, &mut evals)
                        .map_err(start_err)?;
                    jx = with_priors(&jd);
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
    let mut jdp = jd.clone();
    profile_jacobian(&mut jdp, &groups);
    let identifiability = identifiability(&jdp, &x, &span, &at_bound, s2);
    let offsets = profile_residuals(&mut weighted(&res), &groups);
    Ok(Calibration {
        params,
        start: fit.iter().map(|f| f.start).collect(),
        values: x,
        low,
        high,
        at_bound,
        std_errors,
        correlation,
        identifiability,
        offsets,
        prior_rows: priors.len(),
        residuals: res,
        cost,
        dof,
        iterations,
        evaluations: evals,
        stop,
        converged,
    })
}

/// Singular values and right singular vectors (columns of V) of `a`, descending.
fn svd_desc(a: &Mat<f64>) -> Option<(Vec<f64>, Mat<f64>)> {
    let svd = a.as_ref().thin_svd().ok()?;
    let sv: Vec<f64> = (0..a.ncols().min(a.nrows()))
        .map(|i| svd.S().column_vector()[i])
        .collect();
    let mut order: Vec<usize> = (0..sv.len()).collect();
    order.sort_by(|&i, &j| sv[j].total_cmp(&sv[i]));
    let v = svd.V();
    let vs = Mat::from_fn(a.ncols(), order.len(), |r, c| v[(r, order[c])]);
    Some((order.iter().map(|&i| sv[i]).collect(), vs))
}

/// The identifiability of a fit from the data's weighted Jacobian `jd` (parameter units)
/// at `x` (see `Identifiability`).
fn identifiability(
    jd: &Mat<f64>,
    x: &[f64],
    span: &[f64],
    at_bound: &[bool],
    s2: f64,
) -> Identifiability {
    let p = x.len();
    let scale: Vec<f64> = (0..p).map(|j| x[j].abs().max(0.01 * span[j])).collect();
    let s = if s2.is_finite() && s2 > 0.0 {
        s2.sqrt()
    } else {
        1.0
    };
    let scaled = |cols: &[usize]| {
        Mat::from_fn(jd.nrows(), cols.len(), |i, c| {
            jd[(i, cols[c])] * scale[cols[c]]
        })
    };
    let all: Vec<usize> = (0..p).collect();
    let (singular_values, v) =
        svd_desc(&scaled(&all)).unwrap_or_else(|| (vec![0.0; p], Mat::zeros(p, p)));
    let smax = singular_values.first().copied().unwrap_or(0.0);
    let smin = singular_values.last().copied().unwrap_or(0.0);
    let condition = if smin > 0.0 {
        smax / smin
    } else {
        f64::INFINITY
    };
    let rel_sd = |sv: f64| if sv > 0.0 { s / sv } else { f64::INFINITY };
    let mut weak: Vec<WeakDirection> = (0..singular_values.len())
        .filter(|&i| rel_sd(singular_values[i]) > UNDETERMINED)
        .map(|i| WeakDirection {
            ratio: if smax > 0.0 {
                singular_values[i] / smax
            } else {
                0.0
            },
            relative_sd: rel_sd(singular_values[i]),
            loadings: (0..p).map(|j| v[(j, i)]).collect(),
        })
        .collect();
    weak.reverse();
    // Greedy identifiable subset: drop parameters on a bound, then, while the subset's
    // weakest direction is not determined, the parameter that loads it most.
    let mut undetermined: Vec<Option<String>> = (0..p)
        .map(|j| at_bound[j].then(|| "on its bound: the bound, not the data, fixes it".to_string()))
        .collect();
    let mut keep: Vec<usize> = (0..p).filter(|&j| !at_bound[j]).collect();
    while !keep.is_empty() {
        let Some((sv, vk)) = svd_desc(&scaled(&keep)) else {
            break;
        };
        let k = sv.len() - 1;
        let weakest = rel_sd(sv[k]);
        if weakest <= UNDETERMINED {
            break;
        }
        let (pos, _) = (0..keep.len())
            .map(|c| (c, vk[(c, k)].abs()))
            .fold((0, -1.0), |b, e| if e.1 > b.1 { e } else { b });
        let j = keep.remove(pos);
        undetermined[j] = Some(format!(
            "not determined by the data: the combination it dominates is fixed only to ±{:.0} % (1 sd, relative)",
            100.0 * weakest.min(1e6)
        ));
    }
    let identifiable = (0..p).map(|j| keep.contains(&j)).collect();
    Identifiability {
        singular_values,
        condition,
        weak,
        undetermined,
        identifiable,
    }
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
    /// Line of the trial in the measurement file (1-based, the header is line 1).
    pub line: u32,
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
            line: (i + 1) as u32,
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
    /// The sinkage's zero is unknown (a hand-set reference): fit it up to a constant offset.
    pub z_free_offset: bool,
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
                    free_offset: false,
                });
            }
            if let Some(sig) = map.sigma_z {
                targets.push(Target {
                    output: z,
                    measured: t.z_mm * 1e-3,
                    sigma: sig,
                    free_offset: map.z_free_offset,
                });
            }
            Observation {
                label: format!(
                    "{} β={}° Vry={} mm/s trial {} (s={})",
                    t.wheel, t.beta_deg, t.vry_mm_s, t.trial, t.slip
                ),
                trial: Some(TrialKey {
                    line: t.line,
                    wheel: t.wheel.clone(),
                    beta_deg: t.beta_deg,
                    vry_mm_s: t.vry_mm_s,
                    trial: t.trial,
                    slip: t.slip,
                }),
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
                    trial: None,
                    values: vec![(2, v)],
                    targets: vec![Target {
                        output: 0,
                        measured: y,
                        sigma: 0.01,
                        free_offset: false,
                    }],
                }
            })
            .collect();
        let fit = [FitParam {
            param: 0,
            low: 0.0,
            high: 1.0,
            start: 0.9,
            prior: None,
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
            prior: None,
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
                prior: None,
            }],
            &LmOptions::default(),
        )
        .unwrap_err();
        assert!(e.to_string().contains("both fitted and set"), "{e}");
    }

    /// y = Σ x_i of `Linear`: with x2 set per observation, x0 and x1 enter only as their
    /// sum, so the data determine x0 + x1 but not x0 and x1 apart.
    fn sum_problem(offset: f64, free_offset: bool) -> Vec<Observation> {
        (0..8)
            .map(|k| {
                let v = 0.1 * k as f64;
                Observation {
                    label: format!("o{k}"),
                    trial: None,
                    values: vec![(2, v)],
                    targets: vec![Target {
                        output: 0,
                        measured: 0.2
                            + 0.3
                            + v
                            + 0.5
                            + 0.5
                            + offset
                            + 0.001 * ((k % 3) as f64 - 1.0),
                        sigma: 0.01,
                        free_offset,
                    }],
                }
            })
            .collect()
    }

    fn fp(param: usize, start: f64, prior: Option<Prior>) -> FitParam {
        FitParam {
            param,
            low: -1.0,
            high: 2.0,
            start,
            prior,
        }
    }

    #[test]
    fn identifiability_names_what_the_data_do_not_determine() {
        let m = Linear::default();
        let base = vec![0.5; 5];
        let obs = sum_problem(0.0, false);
        let c = calibrate(
            &m,
            &base,
            &obs,
            &[fp(0, 0.4, None), fp(1, 0.4, None)],
            &LmOptions::default(),
        )
        .unwrap();
        let id = &c.identifiability;
        assert!(
            (c.values[0] + c.values[1] - 0.5).abs() < 1e-3,
            "{:?}",
            c.values
        );
        assert!(id.condition > 1e8, "{}", id.condition);
        assert!(!id.is_identified());
        // One weak direction, x0 − x1 (relative units), and an identifiable subset of one.
        assert_eq!(id.weak.len(), 1);
        let l = &id.weak[0].loadings;
        assert!(
            l[0] * l[1] < 0.0 && (l[0].abs() - l[1].abs()).abs() < 0.2,
            "{l:?}"
        );
        assert_eq!(id.identifiable.iter().filter(|&&k| k).count(), 1);
        assert_eq!(id.undetermined.iter().filter(|u| u.is_some()).count(), 1);
        // A prior on x1 decides the split (regularisation towards a published value); the
        // data still determine the sum.
        let prior = Some(Prior {
            mean: 0.1,
            sd: 0.01,
        });
        let c = calibrate(
            &m,
            &base,
            &obs,
            &[fp(0, 0.4, None), fp(1, 0.4, prior)],
            &LmOptions::default(),
        )
        .unwrap();
        assert_eq!(c.prior_rows, 1);
        assert!(
            (c.values[1] - 0.1).abs() < 1e-3 && (c.values[0] - 0.4).abs() < 1e-3,
            "{:?}",
            c.values
        );
        // One parameter alone is identified.
        let c = calibrate(&m, &base, &obs, &[fp(0, 0.4, None)], &LmOptions::default()).unwrap();
        assert!(c.identifiability.is_identified(), "{:?}", c.identifiability);
        assert!(c.identifiability.condition.is_finite());
    }

    #[test]
    fn a_free_offset_is_profiled_out_and_reported() {
        // Ishigami with x1 set per observation and x3 fitted (it scales the x1-dependent
        // term 0.1·x3⁴·sin x1): data with an unknown zero (+0.7). With a free offset the
        // fit recovers x3 = 1.5 and reports the offset; without one x3 is biased.
        use crate::model::testfns::Ishigami;
        let m = Ishigami::default();
        let base = vec![0.0, 0.5, 1.0];
        let truth = |x1: f64| {
            let mut out = [0.0];
            m.evaluate(&[x1, 0.5, 1.5], &mut out).unwrap();
            out[0]
        };
        let obs = |free_offset: bool| -> Vec<Observation> {
            (0..9)
                .map(|k| {
                    let x1 = -1.2 + 0.3 * k as f64;
                    Observation {
                        label: format!("o{k}"),
                        trial: None,
                        values: vec![(0, x1)],
                        targets: vec![Target {
                            output: 0,
                            measured: truth(x1) + 0.7,
                            sigma: 0.01,
                            free_offset,
                        }],
                    }
                })
                .collect()
        };
        let fit = [FitParam {
            param: 2,
            low: 0.5,
            high: 2.5,
            start: 1.0,
            prior: None,
        }];
        let c = calibrate(&m, &base, &obs(true), &fit, &LmOptions::default()).unwrap();
        assert!((c.values[0] - 1.5).abs() < 1e-6, "{}", c.values[0]);
        assert_eq!(c.offsets.len(), 1);
        assert!((c.offsets[0].1 + 0.7).abs() < 1e-6, "{:?}", c.offsets);
        assert!(c.identifiability.is_identified());
        assert!(c.cost < 1e-12, "{}", c.cost);
        // Without the free offset the 0.7 stays in every residual (70 σ each).
        let c = calibrate(&m, &base, &obs(false), &fit, &LmOptions::default()).unwrap();
        assert!(c.offsets.is_empty());
        assert!(c.cost > 0.5 * 9.0 * 60.0 * 60.0, "{}", c.cost);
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
