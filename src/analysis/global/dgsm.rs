//! Derivative-based global sensitivity measures (DGSM) `ν_i = E[(∂f/∂x_i)²]` from gradients
//! or from a forward-difference design, and their upper bounds on total Sobol' indices.

use super::error::{GsaError, check_len};
use super::pce::Germ;
use super::stats::variance;

/// DGSM estimates.
#[derive(Debug, Clone, PartialEq)]
pub struct DgsmResult {
    /// `ν_i`, mean of the squared partial derivatives over the used points.
    pub nu: Vec<f64>,
    /// Standard error of `ν_i`, `sd(g_i², ddof 1) / √n_used` (`NaN` with one point).
    pub nu_se: Vec<f64>,
    /// Points used.
    pub n_used: usize,
    /// Points dropped (invalid or non-finite gradient / output).
    pub n_dropped: usize,
    /// Population variance of the base-point outputs (as SALib's `dgsm.analyze`), only for
    /// [`dgsm_forward_difference`].
    pub output_variance: Option<f64>,
}

/// DGSM of Sobol' & Kucherenko (2009), *Derivative based global sensitivity measures and
/// their link with global sensitivity indices*, Math. Comput. Simul. 79(10):
/// `ν_i = E[(∂f/∂x_i)²]`, from an `n x d` row-major matrix of gradients (finite differences
/// or automatic differentiation) in the physical units of the inputs. A row that is not
/// `valid` or contains a non-finite value is dropped.
pub fn dgsm(gradients: &[f64], valid: &[bool], n: usize, d: usize) -> Result<DgsmResult, GsaError> {
    if d == 0 {
        return Err(GsaError::InvalidArgument("DGSM needs d >= 1".into()));
    }
    check_len("gradients", n * d, gradients.len())?;
    check_len("valid", n, valid.len())?;
    let rows: Vec<&[f64]> = gradients
        .chunks_exact(d)
        .zip(valid)
        .filter(|(g, ok)| **ok && g.iter().all(|v| v.is_finite()))
        .map(|(g, _)| g)
        .collect();
    summarise(&rows, n, d, None)
}

fn summarise(
    rows: &[&[f64]],
    n: usize,
    d: usize,
    output_variance: Option<f64>,
) -> Result<DgsmResult, GsaError> {
    let n_used = rows.len();
    if n_used == 0 {
        return Err(GsaError::NotEnoughSamples { needed: 1, got: 0 });
    }
    let mut nu = Vec::with_capacity(d);
    let mut nu_se = Vec::with_capacity(d);
    let mut sq = vec![0.0; n_used];
    for i in 0..d {
        for (s, g) in sq.iter_mut().zip(rows) {
            *s = g[i] * g[i];
        }
        nu.push(sq.iter().sum::<f64>() / n_used as f64);
        nu_se.push((variance(&sq, 1) / n_used as f64).sqrt());
    }
    Ok(DgsmResult {
        nu,
        nu_se,
        n_used,
        n_dropped: n - n_used,
        output_variance,
    })
}

/// Upper bound on the total index from `ν_i`: for `x_i ~ U(a, b)`,
/// `ST_i ≤ ν_i (b − a)² / (π² V)` (Sobol' & Kucherenko 2009); for `x_i ~ N(μ, σ²)`,
/// `ST_i ≤ ν_i σ² / V` (Lamboni, Iooss, Popelin & Gamboa 2013, *Derivative-based global
/// sensitivity measures: general links with Sobol' indices and numerical tests*, Math.
/// Comput. Simul. 87). `V` is the output variance.
pub fn total_index_bound(nu: f64, germ: &Germ, output_variance: f64) -> Result<f64, GsaError> {
    germ.validate()?;
    if !(output_variance > 0.0 && output_variance.is_finite()) {
        return Err(GsaError::Degenerate(format!(
            "output variance must be positive, got {output_variance}"
        )));
    }
    let poincare = match *germ {
        Germ::Uniform { low, high } => (high - low).powi(2) / (std::f64::consts::PI.powi(2)),
        Germ::Normal { sd, .. } => sd * sd,
    };
    Ok(nu * poincare / output_variance)
}

/// [`total_index_bound`] for every input.
pub fn total_index_bounds(
    nu: &[f64],
    germs: &[Germ],
    output_variance: f64,
) -> Result<Vec<f64>, GsaError> {
    check_len("germs", nu.len(), germs.len())?;
    nu.iter()
        .zip(germs)
        .map(|(&v, g)| total_index_bound(v, g, output_variance))
        .collect()
}

/// The `(d+1) x d` forward-difference rows for base point `x` (SALib `finite_diff` style):
/// `x` itself, then `x + δ_i e_i` for each input `i`. `delta` has length `d` (a common step
/// is `&[δ; d]`); a negative step gives a backward difference (e.g. near an upper bound).
pub fn forward_difference_rows(x: &[f64], delta: &[f64]) -> Result<Vec<f64>, GsaError> {
    let d = x.len();
    check_len("delta", d, delta.len())?;
    if delta.iter().any(|s| *s == 0.0 || !s.is_finite()) {
        return Err(GsaError::InvalidArgument(
            "finite-difference steps must be finite and non-zero".into(),
        ));
    }
    let mut out = Vec::with_capacity((d + 1) * d);
    out.extend_from_slice(x);
    for (i, step) in delta.iter().enumerate() {
        out.extend(
            x.iter()
                .enumerate()
                .map(|(c, &v)| if c == i { v + step } else { v }),
        );
    }
    Ok(out)
}

/// [`forward_difference_rows`] for `n` base points (`base` row-major `n x d`): an
/// `n(d+1) x d` design.
pub fn forward_difference_design(
    base: &[f64],
    n: usize,
    d: usize,
    delta: &[f64],
) -> Result<Vec<f64>, GsaError> {
    check_len("base", n * d, base.len())?;
    let mut out = Vec::with_capacity(n * (d + 1) * d);
    for x in base.chunks_exact(d.max(1)).take(n) {
        out.extend(forward_difference_rows(x, delta)?);
    }
    Ok(out)
}

/// DGSM from model runs on a [`forward_difference_design`]: `x` is the `n(d+1) x d` design,
/// `y` its outputs. Each partial derivative is `(y_i − y_0) / (x_i,i − x_0,i)` with the step
/// read from the design; a block with any invalid or non-finite run is dropped. Also returns
/// the population variance of the used base outputs for [`total_index_bound`].
pub fn dgsm_forward_difference(
    x: &[f64],
    y: &[f64],
    valid: &[bool],
    n: usize,
    d: usize,
) -> Result<DgsmResult, GsaError> {
    if d == 0 {
        return Err(GsaError::InvalidArgument("DGSM needs d >= 1".into()));
    }
    let rows = n * (d + 1);
    check_len("x", rows * d, x.len())?;
    check_len("y", rows, y.len())?;
    check_len("valid", rows, valid.len())?;
    let mut grads: Vec<Vec<f64>> = Vec::with_capacity(n);
    let mut base_y = Vec::with_capacity(n);
    for b in 0..n {
        let r0 = b * (d + 1);
        let ok = (r0..r0 + d + 1).all(|r| valid[r] && y[r].is_finite());
        if !ok {
            continue;
        }
        let x0 = &x[r0 * d..(r0 + 1) * d];
        let mut g = Vec::with_capacity(d);
        for i in 0..d {
            let step = x[(r0 + 1 + i) * d + i] - x0[i];
            if step == 0.0 || !step.is_finite() {
                return Err(GsaError::InvalidDesign(format!(
                    "base point {b}: input {i} is not perturbed in row {}",
                    r0 + 1 + i
                )));
            }
            g.push((y[r0 + 1 + i] - y[r0]) / step);
        }
        if g.iter().all(|v| v.is_finite()) {
            grads.push(g);
            base_y.push(y[r0]);
        }
    }
    let refs: Vec<&[f64]> = grads.iter().map(Vec::as_slice).collect();
    let v = if base_y.is_empty() {
        f64::NAN
    } else {
        variance(&base_y, 0)
    };
    summarise(&refs, n, d, Some(v))
}

#[cfg(test)]
#[allow(clippy::needless_range_loop)]
mod tests {
    use super::super::testfns::{self, points};
    use super::*;
    use std::f64::consts::PI;

    fn ishigami_points(n: usize, seed: u32) -> Vec<f64> {
        points::sobol(n, 3, 0, seed)
            .iter()
            .map(|u| -PI + 2.0 * PI * u)
            .collect()
    }

    #[test]
    fn ishigami_exact_gradients_within_two_percent() {
        let n = 1 << 14;
        let x = ishigami_points(n, 8);
        let g: Vec<f64> = x
            .chunks_exact(3)
            .flat_map(testfns::ishigami_gradient)
            .collect();
        let r = dgsm(&g, &vec![true; n], n, 3).unwrap();
        let exact = testfns::ishigami_dgsm(testfns::ISHIGAMI_A, testfns::ISHIGAMI_B);
        for i in 0..3 {
            assert!(
                (r.nu[i] / exact[i] - 1.0).abs() < 0.02,
                "nu[{i}] {} vs {}",
                r.nu[i],
                exact[i]
            );
            assert!(r.nu_se[i] > 0.0 && r.nu_se[i] < 0.05 * exact[i]);
        }
        assert_eq!((r.n_used, r.n_dropped, r.output_variance), (n, 0, None));
    }

    #[test]
    fn bounds_dominate_total_indices() {
        let (a, b) = (testfns::ISHIGAMI_A, testfns::ISHIGAMI_B);
        let nu = testfns::ishigami_dgsm(a, b);
        let germs = [Germ::Uniform { low: -PI, high: PI }; 3];
        let v = testfns::ishigami_variance(a, b);
        let bounds = total_index_bounds(&nu, &germs, v).unwrap();
        for (bd, st) in bounds.iter().zip(testfns::ishigami_st(a, b)) {
            assert!(*bd >= st);
        }
        // x2 ↦ 7 sin² x2: ν2 (2π)² / (π² V) = 4 · 24.5 / V
        assert!((bounds[1] - 98.0 / v).abs() < 1e-12);
        // linear model y = 3 x with x ~ N(0, 2²): ν = 9, V = 36 → bound 1 = ST (tight)
        let bn = total_index_bound(9.0, &Germ::Normal { mean: 0.0, sd: 2.0 }, 36.0).unwrap();
        assert!((bn - 1.0).abs() < 1e-15);
        assert!(total_index_bound(1.0, &germs[0], 0.0).is_err());
    }

    #[test]
    fn forward_difference_design_approximates_nu() {
        let (n, d) = (1 << 12, 3);
        let base = ishigami_points(n, 2);
        // step backwards near the upper bound is not needed for Ishigami (smooth on ℝ)
        let x = forward_difference_design(&base, n, d, &[1e-6; 3]).unwrap();
        assert_eq!(&x[..3], &base[..3]);
        assert_eq!(x[(1 + 1) * 3 + 1], base[1] + 1e-6);
        let mut y: Vec<f64> = x.chunks_exact(d).map(testfns::ishigami).collect();
        let mut valid = vec![true; y.len()];
        y[5 * (d + 1) + 2] = f64::NAN;
        valid[7 * (d + 1)] = false;
        let r = dgsm_forward_difference(&x, &y, &valid, n, d).unwrap();
        assert_eq!((r.n_used, r.n_dropped), (n - 2, 2));
        let exact = testfns::ishigami_dgsm(testfns::ISHIGAMI_A, testfns::ISHIGAMI_B);
        for i in 0..3 {
            assert!(
                (r.nu[i] / exact[i] - 1.0).abs() < 0.03,
                "nu[{i}] {} vs {}",
                r.nu[i],
                exact[i]
            );
        }
        let v = r.output_variance.unwrap();
        assert!((v / testfns::ishigami_variance(7.0, 0.1) - 1.0).abs() < 0.05);
        assert!(forward_difference_rows(&[0.0, 1.0], &[0.1, 0.0]).is_err());
    }
}
