//! Models: the `Model` trait every evaluable model implements (terramechanics models and
//! analytic test functions), the typed invalid-result error, and output descriptions.
//!
//! Models are pure: no I/O, no threads, no printing. A model evaluates one parameter vector
//! (in its registry's order) into a vector of outputs, or explains why the point is outside
//! the model's domain.

pub mod external;
pub mod paper;
pub mod quadrature;
pub mod rover;
pub mod simd;
pub mod testfns;
pub mod wong_reece;

use crate::params::{Registry, column_name};
use num_dual::Dual64;

/// One scalar output of a model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OutputSpec {
    /// Stable key (`p`, `F_n`).
    pub key: &'static str,
    /// SI unit, `"1"` when dimensionless.
    pub unit: &'static str,
    /// What it is.
    pub description: &'static str,
}

impl OutputSpec {
    /// Column name carrying the unit (`p_m`, `F_n_N`).
    pub fn column(&self) -> String {
        column_name(self.key, self.unit)
    }
}

/// Why a point cannot be evaluated. Never a panic, never a silent NaN.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Invalid {
    /// A parameter, or a combination of parameters, is outside the model's domain.
    #[error("{key} = {value} is outside the model's domain: {requirement}")]
    Domain {
        key: &'static str,
        value: f64,
        requirement: String,
    },
    /// The model produced a non-finite output.
    #[error("output `{output}` is not finite ({value})")]
    NonFinite { output: &'static str, value: f64 },
}

impl Invalid {
    /// The status string written in output tables.
    pub fn status(&self) -> &'static str {
        match self {
            Invalid::Domain { .. } => "invalid_domain",
            Invalid::NonFinite { .. } => "non_finite",
        }
    }
}

/// How an output depends on one parameter near a point, for honest derivative reports.
#[derive(Debug, Clone, PartialEq)]
pub enum Smoothness {
    /// Differentiable at the point.
    Smooth,
    /// The parameter enters only through a step function (derivative 0 almost everywhere,
    /// the output jumps at isolated values): a derivative of 0 is not a sensitivity.
    StepOnly(&'static str),
    /// The point sits on a kink or a jump (e.g. s = 0, or a χ boundary).
    Kink(&'static str),
}

/// A model that can be evaluated at a parameter vector.
pub trait Model: Send + Sync {
    /// The model's name as used in study files (`paper-2023`).
    fn name(&self) -> &'static str;
    /// The model's parameters, in the order `evaluate` expects them.
    fn registry(&self) -> Registry;
    /// The model's outputs, in the order `evaluate` writes them.
    fn outputs(&self) -> &'static [OutputSpec];
    /// Evaluate at `x` (registry order) into `out` (output order).
    fn evaluate(&self, x: &[f64], out: &mut [f64]) -> Result<(), Invalid>;
    /// Evaluate `status.len()` rows at once: row `i` of `xs` (row-major, `registry().len()`
    /// values per row) into row `i` of `out` (row-major, `outputs().len()` values per row),
    /// its result into `status[i]`; the outputs of a failed row are unspecified.
    ///
    /// Must give exactly what `evaluate` gives row by row (same bits, same errors), whatever
    /// the batch size and boundaries; the default does exactly that. Models override it to
    /// evaluate several rows side by side (`paper-2023`: one row per SIMD lane).
    ///
    /// Panics if the slice lengths do not match `status.len()` rows.
    fn evaluate_batch(&self, xs: &[f64], out: &mut [f64], status: &mut [Result<(), Invalid>]) {
        let (np, no) = (self.registry().len(), self.outputs().len());
        let n = status.len();
        assert!(
            xs.len() == n * np && out.len() == n * no,
            "{}: batch of {n} rows needs {} inputs and {} outputs, got {} and {}",
            self.name(),
            n * np,
            n * no,
            xs.len(),
            out.len()
        );
        for ((x, y), s) in xs
            .chunks_exact(np)
            .zip(out.chunks_exact_mut(no))
            .zip(status)
        {
            *s = self.evaluate(x, y);
        }
    }
    /// Exact derivatives of every output with respect to parameter `k`, by forward-mode
    /// automatic differentiation. `None` when the model has no AD path.
    fn derivative(&self, x: &[f64], k: usize, out: &mut [f64]) -> Option<Result<(), Invalid>> {
        let _ = (x, k, out);
        None
    }
    /// The outputs at time `t` along the trajectory (for models with time dependence), or
    /// `None` when the model has no trajectory.
    fn evaluate_at(&self, x: &[f64], t: f64, out: &mut [f64]) -> Option<Result<(), Invalid>> {
        let _ = (x, t, out);
        None
    }
    /// The columns of trajectory records, in the order `evaluate_trajectory` writes them.
    /// By default the outputs themselves (evaluated at each record time).
    fn trajectory_columns(&self) -> &'static [OutputSpec] {
        self.outputs()
    }
    /// Evaluate at `x` into `out` and append one record of `trajectory_columns()` values per
    /// time in `times` (ascending) to `records`. The default evaluates `evaluate_at` at
    /// each time; models that integrate in time record along one integration.
    fn evaluate_trajectory(
        &self,
        x: &[f64],
        times: &[f64],
        out: &mut [f64],
        records: &mut Vec<f64>,
    ) -> Result<(), Invalid> {
        self.evaluate(x, out)?;
        if times.is_empty() {
            return Ok(());
        }
        let mut at = vec![0.0; self.outputs().len()];
        for &t in times {
            match self.evaluate_at(x, t, &mut at) {
                Some(Ok(())) => records.extend_from_slice(&at),
                Some(Err(e)) => return Err(e),
                None => return Ok(()),
            }
        }
        Ok(())
    }
    /// Exact derivatives with respect to parameter `k` of the outputs and of the records
    /// `evaluate_trajectory` would write. `None` when the model has no such AD path.
    fn derivative_trajectory(
        &self,
        x: &[f64],
        k: usize,
        times: &[f64],
        out: &mut [f64],
        records: &mut Vec<f64>,
    ) -> Option<Result<(), Invalid>> {
        let _ = (x, k, times, out, records);
        None
    }
    /// Outputs that are indicators (0 or 1: an event happened), reported as probabilities.
    fn indicators(&self) -> &'static [usize] {
        &[]
    }
    /// How the outputs depend on parameter `k` near `x`.
    fn smoothness(&self, x: &[f64], k: usize) -> Smoothness {
        let _ = (x, k);
        Smoothness::Smooth
    }
    /// A short description of the model options in force, for metadata and reports.
    fn describe_options(&self) -> String {
        String::new()
    }
    /// The model options in force as (name, value) pairs, for the JSON metadata. Values
    /// that parse as integers, numbers or booleans are written as such.
    fn options(&self) -> Vec<(&'static str, String)> {
        Vec::new()
    }
    /// Why the value `value` of output `output` at the point `x` is physically impossible
    /// although the model evaluates it (e.g. a rover moving backwards under its own drive),
    /// or `None`. Such rows stay in the results and the analyses; runs count and report them.
    fn implausible(&self, x: &[f64], output: usize, value: f64) -> Option<&'static str> {
        let _ = (x, output, value);
        None
    }
    /// `implausible` over one output column: calls `found(r, reason)`, in ascending `r`, for
    /// every ok row `r` (`ok[r]`) whose value `values[r]` of output `output` is implausible.
    /// `row(r, x)` puts row `r`'s parameters into `x` (a whole parameter vector the caller
    /// owns). The default asks `implausible` about every ok row; a model whose check
    /// depends on the value first overrides it to skip rows by value alone. Same results
    /// either way.
    fn implausible_column(
        &self,
        output: usize,
        values: &[f64],
        ok: &[bool],
        x: &mut [f64],
        row: &dyn Fn(usize, &mut [f64]),
        found: &mut dyn FnMut(usize, &'static str),
    ) {
        let check = |x: &[f64], y: f64| self.implausible(x, output, y);
        implausible_rows(values, ok, x, row, |_| true, check, found);
    }
    /// Whether `implausible` can give a reason for output `output` at all: a run asks
    /// `implausible` about every ok row of the outputs for which this is true, and skips
    /// the others. The default, `true`, is right for any model; a model that checks a few
    /// outputs names them and saves the calls.
    fn checks_plausibility(&self, output: usize) -> bool {
        let _ = output;
        true
    }
}

/// The loop of `Model::implausible_column`: for each ok row `r` whose value passes
/// `candidate`, row `r`'s parameters into `x` (`row`), then `check(x, value)`; every
/// reason found goes to `found(r, reason)`, in ascending `r`.
pub fn implausible_rows(
    values: &[f64],
    ok: &[bool],
    x: &mut [f64],
    row: &dyn Fn(usize, &mut [f64]),
    candidate: impl Fn(f64) -> bool,
    check: impl Fn(&[f64], f64) -> Option<&'static str>,
    found: &mut dyn FnMut(usize, &'static str),
) {
    for (r, (&y, &ok)) in values.iter().zip(ok).enumerate() {
        if ok && candidate(y) {
            row(r, x);
            if let Some(why) = check(x, y) {
                found(r, why);
            }
        }
    }
}

/// Seed a vector of duals with derivative direction `k`.
pub(crate) fn seed_duals(x: &[f64], k: usize) -> Vec<Dual64> {
    x.iter()
        .enumerate()
        .map(|(i, &v)| Dual64::new(v, if i == k { 1.0 } else { 0.0 }))
        .collect()
}

/// Check that every output is finite.
pub(crate) fn check_finite(outputs: &[OutputSpec], out: &[f64]) -> Result<(), Invalid> {
    for (spec, &v) in outputs.iter().zip(out) {
        if !v.is_finite() {
            return Err(Invalid::NonFinite {
                output: spec.key,
                value: v,
            });
        }
    }
    Ok(())
}
