//! Shared numerical helpers for the sensitivity estimators: bootstrap summaries, quantiles,
//! moments, seeded resampling streams and least squares by Householder QR (faer).

use faer::linalg::solvers::SolveLstsq;
use faer::{Mat, MatRef};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use statrs::distribution::{ContinuousCDF, Normal, StudentsT};

use super::error::GsaError;

/// A point estimate with its bootstrap uncertainty.
///
/// When no bootstrap was requested, every interval field and `se` are `NaN`
/// (meaning "not computed"); `value` is always finite for finite data.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    /// Estimate on the full (used) sample.
    pub value: f64,
    /// Lower bound of the percentile bootstrap interval.
    pub ci_low: f64,
    /// Upper bound of the percentile bootstrap interval.
    pub ci_high: f64,
    /// `value - z * se` with `z` the normal quantile of the confidence level.
    pub ci_normal_low: f64,
    /// `value + z * se`.
    pub ci_normal_high: f64,
    /// Standard deviation (ddof 1) of the bootstrap replicates.
    pub se: f64,
}

impl Estimate {
    /// An estimate without uncertainty information (intervals and `se` are `NaN`).
    pub fn point(value: f64) -> Self {
        Self {
            value,
            ci_low: f64::NAN,
            ci_high: f64::NAN,
            ci_normal_low: f64::NAN,
            ci_normal_high: f64::NAN,
            se: f64::NAN,
        }
    }

    /// Summarises bootstrap replicates: percentile interval (linear interpolation between
    /// order statistics, as `numpy.quantile`) and normal interval `value ± z·sd` where
    /// `sd` is the ddof-1 standard deviation of the replicates (SALib's `*_conf` is `z·sd`).
    /// With fewer than two replicates the result is [`Estimate::point`].
    pub fn from_replicates(value: f64, replicates: &mut [f64], confidence: f64) -> Self {
        if replicates.len() < 2 {
            return Self::point(value);
        }
        let se = variance(replicates, 1).sqrt();
        replicates.sort_by(f64::total_cmp);
        let alpha = 0.5 * (1.0 - confidence);
        let z = normal_quantile(0.5 + 0.5 * confidence);
        Self {
            value,
            ci_low: quantile_sorted(replicates, alpha),
            ci_high: quantile_sorted(replicates, 1.0 - alpha),
            ci_normal_low: value - z * se,
            ci_normal_high: value + z * se,
            se,
        }
    }

    /// Summarises independent, identically distributed replicate estimates (replicated
    /// randomised QMC): `se = sd/√R` (sd with ddof 1 over the R replicates), and both
    /// intervals are the Student-t interval `value ± t(R−1)·se` around the estimate on all
    /// rows. With fewer than two replicates the result is [`Estimate::point`].
    ///
    /// Reference: L'Ecuyer & Lemieux, "Recent advances in randomized quasi-Monte Carlo
    /// methods" (2002), section 2; Owen, *Monte Carlo theory, methods and examples*,
    /// ch. 17 (replicated RQMC).
    pub fn from_independent_replicates(value: f64, replicates: &[f64], confidence: f64) -> Self {
        let r = replicates.len();
        if r < 2 {
            return Self::point(value);
        }
        let se = (variance(replicates, 1) / r as f64).sqrt();
        let t = student_t_quantile(0.5 + 0.5 * confidence, (r - 1) as f64);
        Self {
            value,
            ci_low: value - t * se,
            ci_high: value + t * se,
            ci_normal_low: value - t * se,
            ci_normal_high: value + t * se,
            se,
        }
    }

    /// True when the interval fields were computed (bootstrap was run).
    pub fn has_interval(&self) -> bool {
        !self.se.is_nan()
    }
}

/// Checks that a confidence level lies strictly between 0 and 1.
pub(crate) fn check_confidence(confidence: f64) -> Result<(), GsaError> {
    if confidence > 0.0 && confidence < 1.0 {
        Ok(())
    } else {
        Err(GsaError::InvalidArgument(format!(
            "confidence level must be in (0, 1), got {confidence}"
        )))
    }
}

/// Standard normal quantile `Φ⁻¹(p)`.
pub fn normal_quantile(p: f64) -> f64 {
    // Normal::new(0, 1) cannot fail.
    Normal::standard().inverse_cdf(p)
}

/// Quantile `p` of Student's t distribution with `dof` degrees of freedom.
pub fn student_t_quantile(p: f64, dof: f64) -> f64 {
    // StudentsT::new(0, 1, dof) fails only for dof <= 0 or NaN.
    StudentsT::new(0.0, 1.0, dof)
        .map(|t| t.inverse_cdf(p))
        .unwrap_or(f64::NAN)
}

/// Quantile of already sorted data by linear interpolation between order statistics
/// (Hyndman & Fan type 7, the default of `numpy.quantile`). `NaN` for empty input.
pub fn quantile_sorted(sorted: &[f64], p: f64) -> f64 {
    match sorted.len() {
        0 => f64::NAN,
        1 => sorted[0],
        n => {
            let h = p.clamp(0.0, 1.0) * (n - 1) as f64;
            let lo = h.floor() as usize;
            let hi = (lo + 1).min(n - 1);
            sorted[lo] + (h - lo as f64) * (sorted[hi] - sorted[lo])
        }
    }
}

/// Arithmetic mean (`NaN` for empty input).
pub fn mean(x: &[f64]) -> f64 {
    x.iter().sum::<f64>() / x.len() as f64
}

/// Variance with `ddof` delta degrees of freedom (two-pass; `NaN` if `len <= ddof`).
pub fn variance(x: &[f64], ddof: usize) -> f64 {
    if x.len() <= ddof {
        return f64::NAN;
    }
    let m = mean(x);
    x.iter().map(|v| (v - m) * (v - m)).sum::<f64>() / (x.len() - ddof) as f64
}

/// Pearson correlation; `None` when either input has zero variance or lengths differ.
pub fn pearson(a: &[f64], b: &[f64]) -> Option<f64> {
    if a.len() != b.len() || a.len() < 2 {
        return None;
    }
    let (ma, mb) = (mean(a), mean(b));
    let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
    for (x, y) in a.iter().zip(b) {
        let (dx, dy) = (x - ma, y - mb);
        sab += dx * dy;
        saa += dx * dx;
        sbb += dy * dy;
    }
    if saa > 0.0 && sbb > 0.0 {
        Some((sab / (saa.sqrt() * sbb.sqrt())).clamp(-1.0, 1.0))
    } else {
        None
    }
}

/// The random stream used for bootstrap replicate `replicate` (and, optionally, sub-stream
/// `sub`, e.g. a factor index): ChaCha8 seeded with `seed`, stream
/// `replicate * 2^20 + sub`. Each replicate owns its stream, so results never depend on the
/// number of threads that computed them.
pub(crate) fn replicate_rng(seed: u64, replicate: usize, sub: usize) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(((replicate as u64) << 20) ^ sub as u64);
    rng
}

/// Result of a least-squares fit `A c ≈ B` (several right-hand sides at once).
#[derive(Debug, Clone)]
pub struct LeastSquares {
    /// Coefficients, `p x m` for `A: n x p`, `B: n x m`.
    pub coefficients: Mat<f64>,
    /// Residuals `B - A c`, `n x m`.
    pub residuals: Mat<f64>,
    /// Diagonal of the hat matrix `A (AᵀA)⁻¹ Aᵀ` (squared row norms of the thin `Q`), if
    /// requested.
    pub hat_diagonal: Option<Vec<f64>>,
}

/// Least squares by Householder QR (faer, no pivoting). Fails when `A` has fewer rows than
/// columns or is numerically rank deficient (`|R_ii| <= max(n, p)·ε·max|R_jj|`).
pub fn least_squares(
    a: MatRef<'_, f64>,
    b: MatRef<'_, f64>,
    want_hat: bool,
) -> Result<LeastSquares, GsaError> {
    let (n, p) = (a.nrows(), a.ncols());
    if b.nrows() != n {
        return Err(GsaError::Length {
            what: "least squares right-hand side rows",
            expected: n,
            got: b.nrows(),
        });
    }
    if n < p || p == 0 {
        return Err(GsaError::NotEnoughSamples {
            needed: p.max(1),
            got: n,
        });
    }
    if a.has_nan() || b.has_nan() || !a.is_all_finite() || !b.is_all_finite() {
        return Err(GsaError::InvalidArgument(
            "least squares input contains non-finite values".into(),
        ));
    }
    let qr = a.qr();
    let r = qr.thin_R();
    let diag_max = (0..p).map(|i| r[(i, i)].abs()).fold(0.0, f64::max);
    let tol = n.max(p) as f64 * f64::EPSILON * diag_max;
    if let Some(i) = (0..p).find(|&i| r[(i, i)].abs() <= tol) {
        return Err(GsaError::LinearAlgebra(format!(
            "design matrix is rank deficient (column {i} is a linear combination of others)"
        )));
    }
    let coefficients = qr.solve_lstsq(b);
    let residuals = b - a * &coefficients;
    let hat_diagonal = want_hat.then(|| {
        let q = qr.compute_thin_Q();
        (0..n)
            .map(|i| (0..p).map(|j| q[(i, j)] * q[(i, j)]).sum())
            .collect()
    });
    Ok(LeastSquares {
        coefficients,
        residuals,
        hat_diagonal,
    })
}

#[cfg(test)]
#[allow(clippy::needless_range_loop)]
mod tests {
    use super::*;

    #[test]
    fn quantile_matches_numpy_linear() {
        let s = [1.0, 2.0, 4.0, 8.0];
        assert_eq!(quantile_sorted(&s, 0.0), 1.0);
        assert_eq!(quantile_sorted(&s, 1.0), 8.0);
        // numpy.quantile([1,2,4,8], 0.5) == 3.0 ; 0.25 -> 1.75
        assert!((quantile_sorted(&s, 0.5) - 3.0).abs() < 1e-15);
        assert!((quantile_sorted(&s, 0.25) - 1.75).abs() < 1e-15);
    }

    #[test]
    fn normal_quantile_95() {
        assert!((normal_quantile(0.975) - 1.959_963_984_540_054).abs() < 1e-9);
    }

    #[test]
    fn student_t_quantiles_match_tables() {
        // scipy.stats.t.ppf(0.975, [1, 7, 15, 100])
        assert!((student_t_quantile(0.975, 1.0) - 12.706_204_736_174_7).abs() < 1e-8);
        assert!((student_t_quantile(0.975, 7.0) - 2.364_624_251_592_785).abs() < 1e-9);
        assert!((student_t_quantile(0.975, 15.0) - 2.131_449_545_559_323).abs() < 1e-9);
        assert!((student_t_quantile(0.975, 100.0) - 1.983_971_518_523_552).abs() < 1e-9);
        let e = Estimate::from_independent_replicates(1.0, &[0.9, 1.1, 1.0, 1.0], 0.95);
        // sd = sqrt(0.02/3), se = sd/2, t(3) = 3.182446305284263
        let se = (0.02f64 / 3.0).sqrt() / 2.0;
        assert!((e.se - se).abs() < 1e-15);
        assert!((e.ci_high - (1.0 + 3.182_446_305_284_263 * se)).abs() < 1e-9);
        assert_eq!(e.ci_low, e.ci_normal_low);
    }

    #[test]
    fn least_squares_exact_fit_and_rank_check() {
        // y = 1 + 2 t exactly
        let a = Mat::from_fn(5, 2, |i, j| if j == 0 { 1.0 } else { i as f64 });
        let b = Mat::from_fn(5, 1, |i, _| 1.0 + 2.0 * i as f64);
        let fit = least_squares(a.as_ref(), b.as_ref(), true).unwrap();
        assert!((fit.coefficients[(0, 0)] - 1.0).abs() < 1e-12);
        assert!((fit.coefficients[(1, 0)] - 2.0).abs() < 1e-12);
        let h = fit.hat_diagonal.unwrap();
        // trace of the hat matrix equals the number of columns
        assert!((h.iter().sum::<f64>() - 2.0).abs() < 1e-12);
        let dup = Mat::from_fn(5, 2, |i, _| i as f64 + 1.0);
        assert!(matches!(
            least_squares(dup.as_ref(), b.as_ref(), false),
            Err(GsaError::LinearAlgebra(_))
        ));
    }
}
