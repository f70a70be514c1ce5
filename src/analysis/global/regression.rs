//! Regression-based sensitivity measures: standardised regression coefficients (SRC, with
//! R²), their rank version (SRRC) and partial rank correlation coefficients (PRCC), all by
//! least squares with faer QR.

use faer::Mat;

use super::error::{GsaError, check_len};
use super::rank::average_ranks;
use super::stats::{least_squares, mean, pearson, variance};

/// Standardised (rank) regression coefficients and the coefficient of determination.
#[derive(Debug, Clone, PartialEq)]
pub struct Regression {
    /// `β_i σ_{x_i} / σ_y` per input.
    pub coefficients: Vec<f64>,
    /// R² of the linear fit.
    pub r2: f64,
}

fn check_inputs(x: &[f64], y: &[f64], n: usize, d: usize) -> Result<(), GsaError> {
    if d == 0 {
        return Err(GsaError::InvalidArgument("regression needs d >= 1".into()));
    }
    check_len("x", n * d, x.len())?;
    check_len("y", n, y.len())?;
    if n < d + 2 {
        return Err(GsaError::NotEnoughSamples {
            needed: d + 2,
            got: n,
        });
    }
    if !x.iter().chain(y).all(|v| v.is_finite()) {
        return Err(GsaError::InvalidArgument(
            "regression inputs must be finite".into(),
        ));
    }
    Ok(())
}

fn column(x: &[f64], d: usize, i: usize) -> Vec<f64> {
    x.iter().skip(i).step_by(d).copied().collect()
}

fn standardise(v: &[f64], what: &str) -> Result<Vec<f64>, GsaError> {
    let (m, s) = (mean(v), variance(v, 1).sqrt());
    if s.is_nan() || s <= 0.0 {
        return Err(GsaError::Degenerate(format!("{what} has zero variance")));
    }
    Ok(v.iter().map(|x| (x - m) / s).collect())
}

fn standardised_regression(cols: &[Vec<f64>], y: &[f64]) -> Result<Regression, GsaError> {
    let n = y.len();
    let z: Vec<Vec<f64>> = cols
        .iter()
        .enumerate()
        .map(|(i, c)| standardise(c, &format!("input {i}")))
        .collect::<Result<_, _>>()?;
    let yz = standardise(y, "output")?;
    // Centred data: the intercept is zero, so it is left out.
    let a = Mat::from_fn(n, z.len(), |r, c| z[c][r]);
    let b = Mat::from_fn(n, 1, |r, _| yz[r]);
    let fit = least_squares(a.as_ref(), b.as_ref(), false)?;
    let sse: f64 = (0..n).map(|r| fit.residuals[(r, 0)].powi(2)).sum();
    let sst: f64 = yz.iter().map(|v| v * v).sum();
    Ok(Regression {
        coefficients: (0..z.len()).map(|i| fit.coefficients[(i, 0)]).collect(),
        r2: 1.0 - sse / sst,
    })
}

/// Standardised regression coefficients (Saltelli et al. 2008, *Global Sensitivity
/// Analysis: The Primer*, §1.2.5): least-squares fit of the standardised output on the
/// standardised inputs. `x` is row-major `n x d`. For a linear model with independent
/// inputs `SRC_i² = S_i`.
pub fn src(x: &[f64], y: &[f64], n: usize, d: usize) -> Result<Regression, GsaError> {
    check_inputs(x, y, n, d)?;
    let cols: Vec<Vec<f64>> = (0..d).map(|i| column(x, d, i)).collect();
    standardised_regression(&cols, y)
}

/// Standardised rank regression coefficients: [`src`] on average ranks of every input and
/// of the output (Iman & Conover 1979).
pub fn srrc(x: &[f64], y: &[f64], n: usize, d: usize) -> Result<Regression, GsaError> {
    check_inputs(x, y, n, d)?;
    let cols: Vec<Vec<f64>> = (0..d).map(|i| average_ranks(&column(x, d, i))).collect();
    standardised_regression(&cols, &average_ranks(y))
}

/// Partial rank correlation coefficients (Iman & Conover 1979; Marino et al. 2008, *A
/// methodology for performing global uncertainty and sensitivity analysis in systems
/// biology*, J. Theor. Biol. 254): for each input, the Pearson correlation of the residuals
/// of `rank(x_i)` and of `rank(y)` after least-squares regression (with intercept) on the
/// other ranked inputs.
pub fn prcc(x: &[f64], y: &[f64], n: usize, d: usize) -> Result<Vec<f64>, GsaError> {
    check_inputs(x, y, n, d)?;
    let ranks: Vec<Vec<f64>> = (0..d).map(|i| average_ranks(&column(x, d, i))).collect();
    let ry = average_ranks(y);
    (0..d)
        .map(|i| {
            let others: Vec<&Vec<f64>> = (0..d).filter(|&j| j != i).map(|j| &ranks[j]).collect();
            let a = Mat::from_fn(n, d, |r, c| if c == 0 { 1.0 } else { others[c - 1][r] });
            let b = Mat::from_fn(n, 2, |r, c| if c == 0 { ranks[i][r] } else { ry[r] });
            let fit = least_squares(a.as_ref(), b.as_ref(), false)?;
            let ex: Vec<f64> = (0..n).map(|r| fit.residuals[(r, 0)]).collect();
            let ey: Vec<f64> = (0..n).map(|r| fit.residuals[(r, 1)]).collect();
            pearson(&ex, &ey).ok_or_else(|| {
                GsaError::Degenerate(format!(
                    "input {i}: residuals have zero variance (input or output explained by the others)"
                ))
            })
        })
        .collect()
}

#[cfg(test)]
#[allow(clippy::needless_range_loop)]
mod tests {
    use super::super::testfns::{self, points};
    use super::*;

    fn design(n: usize, d: usize) -> Vec<f64> {
        points::sobol(n, d, 0, 13)
    }

    #[test]
    fn src_of_linear_model_gives_variance_shares() {
        let (n, d) = (1024, 3);
        let w = [1.0, -2.0, 3.0];
        let x = design(n, d);
        let y: Vec<f64> = x.chunks_exact(d).map(|p| testfns::linear(p, &w)).collect();
        let r = src(&x, &y, n, d).unwrap();
        assert!((r.r2 - 1.0).abs() < 1e-12);
        let exact = testfns::linear_indices(&w, &[1.0 / 12.0; 3]);
        for i in 0..d {
            assert!((r.coefficients[i].powi(2) - exact[i]).abs() < 0.01);
            assert_eq!(r.coefficients[i].signum(), w[i].signum());
        }
    }

    #[test]
    fn srrc_sees_through_monotone_transforms() {
        let (n, d) = (1024, 2);
        let x = design(n, d);
        let y: Vec<f64> = x
            .chunks_exact(d)
            .map(|p| (4.0 * p[0] + 0.5 * p[1]).exp())
            .collect();
        let raw = src(&x, &y, n, d).unwrap();
        let ranked = srrc(&x, &y, n, d).unwrap();
        assert!(ranked.r2 > raw.r2);
        assert!(ranked.coefficients[0] > 0.9 && ranked.coefficients[1] > 0.0);
    }

    #[test]
    fn prcc_matches_inverse_correlation_formula() {
        // PRCC_i = −P_iy / √(P_ii P_yy), P the inverse correlation matrix of the ranks.
        let (n, d) = (300, 3);
        let x = design(n, d);
        let y: Vec<f64> = x
            .chunks_exact(d)
            .map(|p| p[0] + (3.0 * p[1]).sin() + 0.3 * p[2] * p[0])
            .collect();
        let got = prcc(&x, &y, n, d).unwrap();
        let mut cols: Vec<Vec<f64>> = (0..d).map(|i| average_ranks(&column(&x, d, i))).collect();
        cols.push(average_ranks(&y));
        let m = d + 1;
        let corr = Mat::from_fn(m, m, |i, j| pearson(&cols[i], &cols[j]).unwrap());
        let p = faer::linalg::solvers::DenseSolveCore::inverse(&corr.partial_piv_lu());
        for i in 0..d {
            let want = -p[(i, d)] / (p[(i, i)] * p[(d, d)]).sqrt();
            assert!((got[i] - want).abs() < 1e-10, "{} vs {want}", got[i]);
        }
        assert!(got[0] > 0.5 && got[1].abs() < 1.0);
    }

    #[test]
    fn degenerate_inputs_are_reported() {
        let (n, d) = (20, 2);
        let mut x = design(n, d);
        let y: Vec<f64> = x.chunks_exact(d).map(|p| p[0]).collect();
        for r in 0..n {
            x[r * d + 1] = 1.0;
        }
        assert!(matches!(src(&x, &y, n, d), Err(GsaError::Degenerate(_))));
        assert!(matches!(
            src(&x[..10], &y, n, d),
            Err(GsaError::Length { .. })
        ));
    }
}
