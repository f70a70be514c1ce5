//! Local sensitivity at one point: exact derivatives by forward-mode AD, central
//! differences (Eq. 16) with a step that never leaves the model's domain, the paper's
//! iterated step-size procedure (Eq. 17), elasticities, and first-order uncertainty
//! contributions |∂f/∂x|·σ_x with their FOSM variance shares.
//!
//! ## How Eq. 17 is read
//! The paper sets h = 2·√(ε·|f(x)/f″(x)|), starting from h₀ = 1e-6, iterating 1000 times,
//! discarding the first 10 iterates, and reporting the mean and standard deviation of the
//! remaining derivative estimates. It calls f″ "the slope of the secant line going through
//! the points f(x+h) and f(x−h)". Two loops are offered (`Eq17Loop`, the study key
//! `analysis.local.eq17`), and `local.parquet` names the one used:
//!
//! - **printed** (`printed`, `printed-secant`): the update as printed, every iteration, with
//!   f″ either the second central difference (f(x+h) − 2f(x) + f(x−h))/h² or, word for
//!   word, the secant slope (f(x+h) − f(x−h))/(2h). ε is the f64 machine epsilon (2.2e-16,
//!   what Python floats use); steps are absolute, as printed.
//! - **guarded** (the default): ε|f| in the formula is the absolute rounding error of f when
//!   f is computed to full relative precision. When f results from cancellation, its
//!   rounding error is far above ε|f|; and at the fixed point h* = 2√(ε_f/|f″|) the second
//!   difference f″·h*² is 4ε_f, at the noise level, so f″ cannot be resolved at the step it
//!   defines. The guarded loop uses max(ε|f|, σ_f), with σ_f estimated from a difference
//!   table (Moré & Wild 2011), applies the update only when the second difference exceeds
//!   100 noise levels (otherwise the step doubles), and caps the step at
//!   `max_relative_step`·|x|. It then oscillates between h* and the smallest resolvable
//!   step, and the standard deviation measures that spread.
//!
//! What the guard protects against is measured by the test
//! `eq17_guard_protects_against_step_collapse_under_cancellation`: on the uncalibrated
//! best-supported reading (p = 6.6e-5 m, a difference of larger force terms) the printed
//! loop's step random-walks down to about 1e-15·|x| and its worst derivatives come out
//! wrong by more than 10 %, while the guarded loop stays within 1e-8 of the exact
//! derivative for every entry and the secant reading within 1e-5. Which entries the
//! collapse hits depends on the model's rounding: θ_en's error is about 4e-8 with the
//! batched kernels (5e-5 with the per-evaluation ones). Where f is computed to full
//! relative precision the printed loop is accurate too: docs/paper-reproduction.md
//! ("Eq. 17 and central differences versus the exact derivative") gives its current worst
//! errors at the paper's reference point, 3.2e-7 on the literal reading and 1.3e-7 on the
//! calibrated best-supported one (the guarded loop's: 8.3e-10 and 2.4e-10).
//!
//! Further guards:
//! - the step never exceeds `max_relative_step`·|x| (1 at x = 0);
//! - the step never leaves the domain: near a boundary the differences become one-sided
//!   (forward or backward 2nd-order three-point formulas), and the result records which
//!   stencil was used.

use crate::model::{Invalid, Model, Smoothness};

/// Which Eq. 17 step loop runs (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Eq17Loop {
    /// grouser's guarded loop: ε|f| replaced by the measured rounding noise of f, the
    /// update applied only when the second difference is resolved (else the step doubles),
    /// and the step capped at `max_relative_step`·|x|.
    Guarded,
    /// The loop as printed: h ← 2√(ε|f/f″|) at every iteration, f″ the second central
    /// difference (f(x+h) − 2f(x) + f(x−h))/h². Only the domain is guarded (a step that
    /// would leave it is halved, and the stencil turns one-sided at a boundary).
    Printed,
    /// As printed, with f″ read word for word as "the slope of the secant line going
    /// through the points f(x+h) and f(x−h)": (f(x+h) − f(x−h))/(2h).
    PrintedSecant,
}

impl Eq17Loop {
    /// Stable label, stored in `local.parquet`.
    pub fn label(&self) -> &'static str {
        match self {
            Eq17Loop::Guarded => "guarded",
            Eq17Loop::Printed => "printed",
            Eq17Loop::PrintedSecant => "printed-secant",
        }
    }
}

/// Options of the local analysis.
#[derive(Debug, Clone, PartialEq)]
pub struct LocalOptions {
    /// Eq. 17: starting step (paper: 1e-6).
    pub h0: f64,
    /// Eq. 17: iterations (paper: 1000).
    pub iterations: usize,
    /// Eq. 17: leading iterates discarded (paper: 10).
    pub discard: usize,
    /// Largest step, relative to |x| (or to 1 at x = 0).
    pub max_relative_step: f64,
    /// Outputs on which the Eq. 17 loop runs (AD and central differences run on all).
    pub eq17_outputs: Vec<usize>,
    /// Which Eq. 17 loop.
    pub eq17_loop: Eq17Loop,
}

impl Default for LocalOptions {
    fn default() -> Self {
        LocalOptions {
            h0: 1e-6,
            iterations: 1000,
            discard: 10,
            max_relative_step: 0.01,
            eq17_outputs: vec![0],
            eq17_loop: Eq17Loop::Guarded,
        }
    }
}

/// Which finite-difference stencil was used.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stencil {
    Central,
    /// One-sided into x + h (the point sits at or near a lower domain boundary).
    Forward,
    /// One-sided into x − h (near an upper boundary).
    Backward,
}

impl Stencil {
    pub fn label(&self) -> &'static str {
        match self {
            Stencil::Central => "central",
            Stencil::Forward => "forward",
            Stencil::Backward => "backward",
        }
    }
}

/// The Eq. 17 procedure's result for one parameter and output.
#[derive(Debug, Clone, PartialEq)]
pub struct Eq17 {
    pub mean: f64,
    pub sd: f64,
    pub final_step: f64,
    pub stencil: Stencil,
}

/// One row of the local analysis: one parameter, one output.
#[derive(Debug, Clone, PartialEq)]
pub struct LocalRow {
    pub param: usize,
    pub output: usize,
    /// Parameter value at the point.
    pub x: f64,
    /// Output value at the point.
    pub f: f64,
    /// Exact derivative (AD), when the model has an AD path.
    pub ad: Option<f64>,
    /// Finite difference with step h = ε^(1/3)·|x| (ε^(1/3) at x = 0), domain-aware stencil.
    pub fd: f64,
    pub fd_step: f64,
    pub fd_stencil: Stencil,
    /// The paper's Eq. 17 procedure, for the outputs it was asked for.
    pub eq17: Option<Eq17>,
    /// x/f·∂f/∂x (None where f = 0).
    pub elasticity: Option<f64>,
    /// Standard uncertainty σ_x of the parameter, where the data gives one.
    pub sigma: Option<f64>,
    /// |∂f/∂x|·σ_x.
    pub uncertainty: Option<f64>,
    /// (∂f/∂x·σ_x)² / Σ_k (∂f/∂x_k·σ_k)²: the first-order (FOSM) variance share.
    pub fosm_share: Option<f64>,
    pub smoothness: Smoothness,
}

impl LocalRow {
    /// The best available derivative: AD where available, else the finite difference.
    pub fn derivative(&self) -> f64 {
        self.ad.unwrap_or(self.fd)
    }
}

/// Result of a local analysis.
#[derive(Debug, Clone, PartialEq)]
pub struct LocalResult {
    pub point: Vec<f64>,
    pub values: Vec<f64>,
    /// Rows ordered by parameter, then output.
    pub rows: Vec<LocalRow>,
    pub n_outputs: usize,
    /// Model evaluations the finite differences and Eq. 17 used.
    pub evaluations: u64,
    /// The Eq. 17 loop that ran (for the outputs in `eq17_outputs`).
    pub eq17_loop: Eq17Loop,
}

impl LocalResult {
    pub fn row(&self, param: usize, output: usize) -> &LocalRow {
        &self.rows[param * self.n_outputs + output]
    }
}

/// Evaluation counter and helper around a model.
struct Probe<'a> {
    model: &'a dyn Model,
    x: Vec<f64>,
    out: Vec<f64>,
    count: u64,
    /// Evaluations at the current parameter's recent values: (k, v's bits, outputs), so
    /// that the differences of every output reuse one evaluation per point.
    cache: Vec<(usize, u64, Result<Vec<f64>, Invalid>)>,
}

impl Probe<'_> {
    /// All outputs at x with parameter k set to v.
    fn at(&mut self, k: usize, v: f64) -> Result<&[f64], Invalid> {
        let hit = self
            .cache
            .iter()
            .position(|(ck, bits, _)| *ck == k && *bits == v.to_bits());
        let i = match hit {
            Some(i) => i,
            None => {
                let old = self.x[k];
                self.x[k] = v;
                self.count += 1;
                let r = self.model.evaluate(&self.x, &mut self.out);
                self.x[k] = old;
                if self.cache.len() >= 16 || self.cache.first().is_some_and(|c| c.0 != k) {
                    self.cache.clear();
                }
                self.cache
                    .push((k, v.to_bits(), r.map(|_| self.out.clone())));
                self.cache.len() - 1
            }
        };
        match &self.cache[i].2 {
            Ok(o) => Ok(&o[..]),
            Err(e) => Err(e.clone()),
        }
    }

    fn ok(&mut self, k: usize, v: f64) -> bool {
        let spec = self.model.registry().specs[k];
        spec.domain.contains_relaxed(v) && self.at(k, v).is_ok()
    }

    /// Choose the stencil for step h at parameter k: central if both x ± h (and, for the
    /// one-sided variants, x ± 2h) are evaluable.
    fn stencil(&mut self, k: usize, h: f64) -> Option<Stencil> {
        let x = self.x[k];
        let up = self.ok(k, x + h);
        let down = self.ok(k, x - h);
        match (up, down) {
            (true, true) => Some(Stencil::Central),
            (true, false) if self.ok(k, x + 2.0 * h) => Some(Stencil::Forward),
            (false, true) if self.ok(k, x - 2.0 * h) => Some(Stencil::Backward),
            _ => None,
        }
    }

    /// First and second difference of output j with step h and the given stencil.
    fn diff(&mut self, k: usize, j: usize, h: f64, st: Stencil, f0: f64) -> (f64, f64) {
        let x = self.x[k];
        let f = |v: f64, p: &mut Self| p.at(k, v).map(|o| o[j]).unwrap_or(f64::NAN);
        match st {
            Stencil::Central => {
                let (fp, fm) = (f(x + h, self), f(x - h, self));
                ((fp - fm) / (2.0 * h), (fp - 2.0 * f0 + fm) / (h * h))
            }
            Stencil::Forward => {
                let (f1, f2) = (f(x + h, self), f(x + 2.0 * h, self));
                (
                    (-3.0 * f0 + 4.0 * f1 - f2) / (2.0 * h),
                    (f0 - 2.0 * f1 + f2) / (h * h),
                )
            }
            Stencil::Backward => {
                let (f1, f2) = (f(x - h, self), f(x - 2.0 * h, self));
                (
                    (3.0 * f0 - 4.0 * f1 + f2) / (2.0 * h),
                    (f0 - 2.0 * f1 + f2) / (h * h),
                )
            }
        }
    }
}

/// How many noise levels the second difference must exceed before Eq. 17 trusts f″.
const RESOLVED: f64 = 100.0;

/// Absolute rounding noise of output j as a function of parameter k, estimated from the
/// 6th differences of 9 points spaced 1e-6·scale apart (Hamming's difference table, as
/// in Moré & Wild 2011, "Estimating computational noise"): for white noise of level σ,
/// E[(Δ⁶f)²] = C(12, 6)·σ² = 924σ², and the smooth part of Δ⁶f is negligible at that
/// spacing.
fn noise_level(p: &mut Probe<'_>, k: usize, j: usize, st: Stencil) -> f64 {
    let x = p.x[k];
    let d = 1e-6 * scale(x);
    let offsets: Vec<f64> = match st {
        Stencil::Central => (-4..=4).map(|i| i as f64).collect(),
        Stencil::Forward => (0..9).map(|i| i as f64).collect(),
        Stencil::Backward => (0..9).map(|i| -(i as f64)).collect(),
    };
    let mut f: Vec<f64> = Vec::with_capacity(9);
    for o in offsets {
        match p.at(k, x + o * d) {
            Ok(out) => f.push(out[j]),
            Err(_) => return 0.0,
        }
    }
    for _ in 0..6 {
        f = f.windows(2).map(|w| w[1] - w[0]).collect();
    }
    let ms = f.iter().map(|v| v * v).sum::<f64>() / f.len() as f64;
    (ms / 924.0).sqrt()
}

/// The scale a step is relative to: |x|, or 1 (in the parameter's SI unit) at x = 0.
fn scale(x: f64) -> f64 {
    if x == 0.0 { 1.0 } else { x.abs() }
}

/// Find a step no larger than `h` for which a stencil exists (halving up to 60 times).
fn usable_step(p: &mut Probe<'_>, k: usize, mut h: f64) -> Option<(f64, Stencil)> {
    for _ in 0..60 {
        if let Some(st) = p.stencil(k, h) {
            return Some((h, st));
        }
        h *= 0.5;
    }
    None
}

/// The paper's Eq. 17 loop for parameter k and output j.
fn eq17(p: &mut Probe<'_>, k: usize, j: usize, f0: f64, opts: &LocalOptions) -> Option<Eq17> {
    if opts.eq17_loop != Eq17Loop::Guarded {
        return eq17_printed(p, k, j, f0, opts);
    }
    let x = p.x[k];
    let cap = opts.max_relative_step * scale(x);
    let (mut h, mut st) = usable_step(p, k, opts.h0.min(cap))?;
    let ef = f64::EPSILON * f0.abs();
    let noise = noise_level(p, k, j, st).max(ef);
    let mut kept = Vec::with_capacity(opts.iterations.saturating_sub(opts.discard));
    for it in 0..opts.iterations {
        let (d1, d2) = p.diff(k, j, h, st, f0);
        if it >= opts.discard {
            kept.push(d1);
        }
        // The second difference must stand clear of rounding (RESOLVED ulps of f) before
        // the paper's update is applied; otherwise the step doubles (see module docs).
        let resolved = (d2 * h * h).abs() > RESOLVED * noise && d2.is_finite();
        let next = if resolved {
            2.0 * (noise / d2.abs()).sqrt()
        } else {
            2.0 * h
        };
        let next = next.min(cap);
        if next > 0.0 && next.is_finite() && next != h {
            match usable_step(p, k, next) {
                Some((hn, sn)) => {
                    h = hn;
                    st = sn;
                }
                None => break,
            }
        }
    }
    summarise(kept, h, st)
}

/// Eq. 17 as printed (`Eq17Loop::Printed`, `Eq17Loop::PrintedSecant`): every iteration
/// sets h = 2√(ε|f/f″|) from the current step's differences; nothing but the domain is
/// guarded.
fn eq17_printed(
    p: &mut Probe<'_>,
    k: usize,
    j: usize,
    f0: f64,
    opts: &LocalOptions,
) -> Option<Eq17> {
    let (mut h, mut st) = usable_step(p, k, opts.h0)?;
    let mut kept = Vec::with_capacity(opts.iterations.saturating_sub(opts.discard));
    for it in 0..opts.iterations {
        let (d1, d2) = p.diff(k, j, h, st, f0);
        if it >= opts.discard {
            kept.push(d1);
        }
        let curvature = match opts.eq17_loop {
            Eq17Loop::PrintedSecant => d1,
            _ => d2,
        };
        let next = 2.0 * (f64::EPSILON * (f0 / curvature).abs()).sqrt();
        if next > 0.0 && next.is_finite() && next != h {
            match usable_step(p, k, next) {
                Some((hn, sn)) => {
                    h = hn;
                    st = sn;
                }
                None => break,
            }
        }
    }
    summarise(kept, h, st)
}

fn summarise(kept: Vec<f64>, h: f64, st: Stencil) -> Option<Eq17> {
    if kept.is_empty() {
        return None;
    }
    let n = kept.len() as f64;
    let mean = kept.iter().sum::<f64>() / n;
    let var = kept.iter().map(|d| (d - mean).powi(2)).sum::<f64>() / n;
    Some(Eq17 {
        mean,
        sd: var.sqrt(),
        final_step: h,
        stencil: st,
    })
}

/// Run the local analysis of every output with respect to every parameter at `x`.
/// `sigma[k]` is the parameter's standard uncertainty, where known.
pub fn local_analysis(
    model: &dyn Model,
    x: &[f64],
    sigma: &[Option<f64>],
    opts: &LocalOptions,
) -> Result<LocalResult, Invalid> {
    let d = model.registry().len();
    let m = model.outputs().len();
    let mut values = vec![0.0; m];
    model.evaluate(x, &mut values)?;
    let mut probe = Probe {
        model,
        x: x.to_vec(),
        out: vec![0.0; m],
        count: 0,
        cache: Vec::new(),
    };
    let mut rows = Vec::with_capacity(d * m);
    let mut ad = vec![0.0; m];
    for k in 0..d {
        let has_ad = match model.derivative(x, k, &mut ad) {
            Some(r) => {
                r?;
                true
            }
            None => false,
        };
        let smooth = model.smoothness(x, k);
        let h_fd = f64::EPSILON.cbrt() * scale(x[k]);
        let fd = usable_step(&mut probe, k, h_fd);
        for j in 0..m {
            let (fdv, fd_step, fd_st) = match fd {
                Some((h, st)) => (probe.diff(k, j, h, st, values[j]).0, h, st),
                None => (f64::NAN, 0.0, Stencil::Central),
            };
            let e17 = if opts.eq17_outputs.contains(&j) {
                eq17(&mut probe, k, j, values[j], opts)
            } else {
                None
            };
            let der = if has_ad { ad[j] } else { fdv };
            let elasticity = (values[j] != 0.0).then(|| x[k] / values[j] * der);
            let unc = sigma.get(k).copied().flatten().map(|s| der.abs() * s);
            rows.push(LocalRow {
                param: k,
                output: j,
                x: x[k],
                f: values[j],
                ad: has_ad.then_some(ad[j]),
                fd: fdv,
                fd_step,
                fd_stencil: fd_st,
                eq17: e17,
                elasticity,
                sigma: sigma.get(k).copied().flatten(),
                uncertainty: unc,
                fosm_share: None,
                smoothness: smooth.clone(),
            });
        }
    }
    // FOSM variance shares per output.
    for j in 0..m {
        let total: f64 = (0..d)
            .filter_map(|k| rows[k * m + j].uncertainty)
            .map(|u| u * u)
            .sum();
        for k in 0..d {
            let r = &mut rows[k * m + j];
            r.fosm_share = r
                .uncertainty
                .map(|u| if total > 0.0 { u * u / total } else { 0.0 });
        }
    }
    Ok(LocalResult {
        point: x.to_vec(),
        values,
        rows,
        n_outputs: m,
        evaluations: probe.count,
        eq17_loop: opts.eq17_loop,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::paper::{PaperModel, PaperOptions, REFERENCE, out};
    use crate::params::paper::idx;

    fn run(opts: PaperOptions) -> LocalResult {
        let m = PaperModel::new(opts);
        local_analysis(&m, &REFERENCE, &[None; 22], &LocalOptions::default()).unwrap()
    }

    fn rel(a: f64, b: f64) -> f64 {
        ((a - b) / b).abs()
    }

    #[test]
    fn identities_hold_with_ad_and_fd() {
        for opts in [PaperOptions::literal(), PaperOptions::best_supported()] {
            let r = run(opts);
            let p = out::P;
            let s = REFERENCE[idx::S];
            let d = |k: usize| r.row(k, p);
            let (c, rho, g, ww) = (
                REFERENCE[idx::C],
                REFERENCE[idx::RHO],
                REFERENCE[idx::G],
                REFERENCE[idx::W_W],
            );
            // AD to 1e-12 relative
            let ad = |k: usize| d(k).ad.unwrap();
            assert!(rel(ad(idx::A2), s * ad(idx::A1)) < 1e-12);
            assert!(rel(ad(idx::N1), s.abs() * ad(idx::N0)) < 1e-12);
            assert!(rel(ad(idx::K_C) / ad(idx::K_P), c / (rho * g * ww)) < 1e-12);
            assert_eq!(ad(idx::BETA), 0.0);
            assert_eq!(ad(idx::K_Y), 0.0);
            // finite differences to 1e-6 relative
            let fd = |k: usize| d(k).fd;
            assert!(rel(fd(idx::A2), s * fd(idx::A1)) < 1e-6);
            assert!(rel(fd(idx::N1), s.abs() * fd(idx::N0)) < 1e-6);
            assert!(rel(fd(idx::K_C) / fd(idx::K_P), c / (rho * g * ww)) < 1e-6);
            assert_eq!(fd(idx::BETA), 0.0);
            assert_eq!(fd(idx::K_Y), 0.0);
            // n_g: zero from the finite differences, flagged as a step function
            assert_eq!(fd(idx::N_G), 0.0);
            assert!(matches!(d(idx::N_G).smoothness, Smoothness::StepOnly(_)));
        }
    }

    #[test]
    fn eq17_agrees_with_ad() {
        for opts in [PaperOptions::literal(), PaperOptions::best_supported()] {
            let r = run(opts);
            for k in 0..22 {
                let row = r.row(k, out::P);
                let e = row.eq17.as_ref().unwrap();
                let ad = row.ad.unwrap();
                if ad == 0.0 {
                    assert!(e.mean.abs() < 1e-15, "param {k}: {}", e.mean);
                } else {
                    assert!(rel(e.mean, ad) < 1e-6, "param {k}: {} vs {ad}", e.mean);
                }
            }
        }
    }

    #[test]
    fn boundary_steps_are_one_sided() {
        // q = 0 at the reference: q ≥ 0, so the stencil must be forward.
        let r = run(PaperOptions::literal());
        let row = r.row(idx::Q, out::P);
        assert_eq!(row.fd_stencil, Stencil::Forward);
        assert_eq!(row.eq17.as_ref().unwrap().stencil, Stencil::Forward);
        assert!(rel(row.fd, row.ad.unwrap()) < 1e-8);
    }

    #[test]
    fn fosm_shares_sum_to_one() {
        let m = PaperModel::new(PaperOptions::literal());
        let mut sigma = [None; 22];
        sigma[idx::W_W] = Some(0.0005);
        sigma[idx::M] = Some(0.05);
        sigma[idx::PHI] = Some(0.02);
        let r = local_analysis(&m, &REFERENCE, &sigma, &LocalOptions::default()).unwrap();
        let total: f64 = (0..22).filter_map(|k| r.row(k, out::P).fosm_share).sum();
        assert!((total - 1.0).abs() < 1e-12);
        let u = r.row(idx::M, out::P);
        assert!(rel(u.uncertainty.unwrap(), u.ad.unwrap().abs() * 0.05) < 1e-15);
    }

    fn eq17_errors(opts: PaperOptions, lp: Eq17Loop) -> Vec<(usize, f64, f64)> {
        let m = PaperModel::new(opts);
        let lo = LocalOptions {
            eq17_loop: lp,
            ..LocalOptions::default()
        };
        let r = local_analysis(&m, &REFERENCE, &[None; 22], &lo).unwrap();
        (0..22)
            .filter_map(|k| {
                let row = r.row(k, out::P);
                let (ad, e) = (row.ad.unwrap(), row.eq17.as_ref().unwrap());
                (ad != 0.0).then(|| (k, rel(e.mean, ad), e.final_step / scale(REFERENCE[k])))
            })
            .collect()
    }

    /// What the guard protects against. The uncalibrated best-supported reading's p
    /// (6.6e-5 m) is a difference of much larger force terms, so its rounding error is far
    /// above ε|p|. The printed loop's h = 2√(ε|f/f″|) then sits where f″ is pure noise, and
    /// the step random-walks down to ~1e-15·|x|, where the difference quotient is noise too.
    /// The guarded loop (measured noise, resolved f″ only) keeps every entry within 1e-8.
    #[test]
    fn eq17_guard_protects_against_step_collapse_under_cancellation() {
        let name = |k: usize| crate::params::paper::SPECS[k].key;
        let printed = eq17_errors(PaperOptions::best_supported(), Eq17Loop::Printed);
        let (k, err, step) = printed
            .iter()
            .copied()
            .fold((0, 0.0, 0.0), |w, e| if e.1 > w.1 { e } else { w });
        assert!(err > 0.1, "printed loop: worst {} error {err:e}", name(k));
        assert!(
            step < 1e-12,
            "printed loop: {} ends at a step of {step:e}·|x|",
            name(k)
        );
        // Which entries the collapse hits depends on the model's rounding (θ_en's error was
        // 5e-5 with the per-evaluation SIMD kernels, 4e-8 with the batched ones); that the
        // worst one is off by more than 10 % and the step collapses does not.
        for lp in [Eq17Loop::Guarded, Eq17Loop::PrintedSecant] {
            for (k, err, _) in eq17_errors(PaperOptions::best_supported(), lp) {
                assert!(err < 1e-5, "{}: {} error {err:e}", lp.label(), name(k));
            }
        }
        for (k, err, _) in eq17_errors(PaperOptions::best_supported(), Eq17Loop::Guarded) {
            assert!(err < 1e-8, "guarded: {} error {err:e}", name(k));
        }
        // Where f is computed to full relative precision (the literal reading), the printed
        // loop is accurate too: the guard is not needed there, only harmless.
        for (k, err, _) in eq17_errors(PaperOptions::literal(), Eq17Loop::Printed) {
            assert!(
                err < 1e-5,
                "printed, literal reading: {} error {err:e}",
                name(k)
            );
        }
    }
}
