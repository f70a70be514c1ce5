//! Polynomial-chaos surrogate: orthonormal Legendre/Hermite bases per input distribution,
//! total-degree or hyperbolic (q-norm) truncation, least squares by faer QR, leave-one-out
//! error from the hat matrix, and Sobol' indices read off the coefficients.

use faer::Mat;

use super::error::{GsaError, check_len};
use super::stats::least_squares;

/// Distribution of one input, which fixes its orthonormal polynomial family.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Germ {
    /// `U(low, high)`: Legendre polynomials, orthonormal for `ξ = 2(x−low)/(high−low) − 1`
    /// uniform on `[-1, 1]`, `ψ_n = √(2n+1) P_n(ξ)`.
    Uniform {
        /// Lower bound.
        low: f64,
        /// Upper bound (> low).
        high: f64,
    },
    /// `N(mean, sd²)`: probabilists' Hermite polynomials, `ψ_n = He_n(ξ) / √(n!)`,
    /// `ξ = (x − mean) / sd`.
    Normal {
        /// Mean.
        mean: f64,
        /// Standard deviation (> 0).
        sd: f64,
    },
}

impl Germ {
    /// Checks the parameters (finite, `high > low`, `sd > 0`).
    pub fn validate(&self) -> Result<(), GsaError> {
        let ok = match *self {
            Germ::Uniform { low, high } => low.is_finite() && high.is_finite() && high > low,
            Germ::Normal { mean, sd } => mean.is_finite() && sd.is_finite() && sd > 0.0,
        };
        if ok {
            Ok(())
        } else {
            Err(GsaError::InvalidArgument(format!(
                "invalid input distribution {self:?}"
            )))
        }
    }

    /// Maps a physical value to the standard variable of the family.
    pub fn to_standard(&self, x: f64) -> f64 {
        match *self {
            Germ::Uniform { low, high } => 2.0 * (x - low) / (high - low) - 1.0,
            Germ::Normal { mean, sd } => (x - mean) / sd,
        }
    }

    /// Variance of the input, `(high − low)² / 12` or `sd²`.
    pub fn variance(&self) -> f64 {
        match *self {
            Germ::Uniform { low, high } => (high - low).powi(2) / 12.0,
            Germ::Normal { sd, .. } => sd * sd,
        }
    }

    /// Writes the orthonormal polynomials `ψ_0(x) … ψ_{out.len()−1}(x)` of the physical
    /// value `x` into `out` (three-term recurrences).
    pub fn basis(&self, x: f64, out: &mut [f64]) {
        let xi = self.to_standard(x);
        let Some(first) = out.first_mut() else {
            return;
        };
        *first = 1.0;
        if out.len() == 1 {
            return;
        }
        out[1] = xi;
        // Raw polynomials first, normalised afterwards.
        for n in 1..out.len() - 1 {
            let nf = n as f64;
            out[n + 1] = match self {
                // (n+1) P_{n+1} = (2n+1) ξ P_n − n P_{n−1}
                Germ::Uniform { .. } => {
                    ((2.0 * nf + 1.0) * xi * out[n] - nf * out[n - 1]) / (nf + 1.0)
                }
                // He_{n+1} = ξ He_n − n He_{n−1}
                Germ::Normal { .. } => xi * out[n] - nf * out[n - 1],
            };
        }
        let mut factorial = 1.0;
        for (n, v) in out.iter_mut().enumerate() {
            match self {
                Germ::Uniform { .. } => *v *= ((2 * n + 1) as f64).sqrt(),
                Germ::Normal { .. } => {
                    if n > 0 {
                        factorial *= n as f64;
                    }
                    *v /= factorial.sqrt();
                }
            }
        }
    }
}

/// Multi-indices `α ∈ ℕ^d` with `(Σ α_i^q)^{1/q} ≤ degree` (q = 1: total degree;
/// 0 < q < 1: hyperbolic truncation of Blatman & Sudret 2011), graded by total degree and
/// lexicographically decreasing within a degree; the first is the constant term.
pub fn multi_indices(d: usize, degree: usize, q: f64) -> Result<Vec<Vec<u32>>, GsaError> {
    if d == 0 {
        return Err(GsaError::InvalidArgument("PCE needs d >= 1".into()));
    }
    if !(q > 0.0 && q <= 1.0) {
        return Err(GsaError::InvalidArgument(format!(
            "q-norm must be in (0, 1], got {q}"
        )));
    }
    fn compositions(rest: usize, d: usize, prefix: &mut Vec<u32>, out: &mut Vec<Vec<u32>>) {
        if prefix.len() == d - 1 {
            prefix.push(rest as u32);
            out.push(prefix.clone());
            prefix.pop();
            return;
        }
        for a in (0..=rest).rev() {
            prefix.push(a as u32);
            compositions(rest - a, d, prefix, out);
            prefix.pop();
        }
    }
    let mut out = Vec::new();
    for total in 0..=degree {
        let mut level = Vec::new();
        compositions(total, d, &mut Vec::with_capacity(d), &mut level);
        out.extend(level.into_iter().filter(|a| {
            q == 1.0
                || a.iter()
                    .map(|&ai| f64::from(ai).powf(q))
                    .sum::<f64>()
                    .powf(1.0 / q)
                    <= degree as f64 * (1.0 + 1e-12)
        }));
    }
    Ok(out)
}

/// Truncation of [`fit_pce`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PceOptions {
    /// Maximal (q-norm) degree `p`.
    pub degree: usize,
    /// q-norm of the truncation, in (0, 1]; 1 = total degree.
    pub q_norm: f64,
}

impl Default for PceOptions {
    fn default() -> Self {
        Self {
            degree: 8,
            q_norm: 1.0,
        }
    }
}

/// Sobol' indices of a PCE (Sudret 2008).
#[derive(Debug, Clone, PartialEq)]
pub struct PceSobol {
    /// First order: terms in input `i` only.
    pub s1: Vec<f64>,
    /// Total: terms containing input `i`.
    pub st: Vec<f64>,
    /// Second order `(j, k, S_jk)`, `j < k`: terms in exactly `j` and `k`.
    pub s2: Vec<(usize, usize, f64)>,
}

/// A fitted polynomial-chaos expansion.
#[derive(Debug, Clone, PartialEq)]
pub struct Pce {
    /// Input distributions.
    pub germs: Vec<Germ>,
    /// Multi-indices of the terms (the first is the constant).
    pub indices: Vec<Vec<u32>>,
    /// Coefficients of the orthonormal terms.
    pub coefficients: Vec<f64>,
    /// Relative leave-one-out error `Σ((y−ŷ)/(1−h))² / Σ(y−ȳ)²` (Blatman & Sudret 2010);
    /// `+∞` if some hat value is 1 (interpolating fit); 0 for constant data fitted exactly.
    pub loo_error: f64,
    /// Relative empirical (training) error `Σ(y−ŷ)² / Σ(y−ȳ)²`.
    pub empirical_error: f64,
    /// Number of training points.
    pub n_train: usize,
}

impl Pce {
    fn max_degree(&self) -> usize {
        self.indices.iter().flatten().copied().max().unwrap_or(0) as usize
    }

    /// Evaluates the surrogate at a physical point `x`.
    ///
    /// # Panics
    /// If `x.len()` is not the number of inputs.
    pub fn predict(&self, x: &[f64]) -> f64 {
        assert_eq!(x.len(), self.germs.len(), "point dimension");
        let p = self.max_degree() + 1;
        let mut table = vec![0.0; x.len() * p];
        for (i, (g, &xi)) in self.germs.iter().zip(x).enumerate() {
            g.basis(xi, &mut table[i * p..(i + 1) * p]);
        }
        self.indices
            .iter()
            .zip(&self.coefficients)
            .map(|(a, c)| {
                c * a
                    .iter()
                    .enumerate()
                    .map(|(i, &ai)| table[i * p + ai as usize])
                    .product::<f64>()
            })
            .sum()
    }

    /// Mean of the surrogate (the constant coefficient).
    pub fn mean(&self) -> f64 {
        self.coefficients[0]
    }

    /// Variance of the surrogate, `Σ_{α≠0} c_α²`.
    pub fn variance(&self) -> f64 {
        self.coefficients[1..].iter().map(|c| c * c).sum()
    }

    /// Sobol' indices from the coefficients, Sudret (2008), *Global sensitivity analysis
    /// using polynomial chaos expansions*, RESS 93(7). All zero if the variance is zero.
    pub fn sobol(&self) -> PceSobol {
        let d = self.germs.len();
        let v = self.variance();
        let mut s1 = vec![0.0; d];
        let mut st = vec![0.0; d];
        let mut s2 = Vec::new();
        for j in 0..d {
            for k in j + 1..d {
                s2.push((j, k, 0.0));
            }
        }
        if v <= 0.0 {
            return PceSobol { s1, st, s2 };
        }
        let pair_index = |j: usize, k: usize| j * d - j * (j + 1) / 2 + (k - j - 1);
        for (a, c) in self.indices.iter().zip(&self.coefficients).skip(1) {
            let share = c * c / v;
            let active: Vec<usize> = (0..d).filter(|&i| a[i] > 0).collect();
            for &i in &active {
                st[i] += share;
            }
            match active[..] {
                [i] => s1[i] += share,
                [j, k] => s2[pair_index(j, k)].2 += share,
                _ => {}
            }
        }
        PceSobol { s1, st, s2 }
    }
}

/// Fits a PCE by ordinary least squares (Householder QR, faer) on `n` points `x`
/// (row-major `n x d`, physical space, `d = germs.len()`) with outputs `y`.
///
/// Leave-one-out error by the hat-matrix shortcut of Blatman & Sudret (2010), *An adaptive
/// algorithm to build up sparse polynomial chaos expansions for stochastic finite element
/// analysis*, Probabilistic Engineering Mechanics 25(2).
pub fn fit_pce(
    x: &[f64],
    y: &[f64],
    n: usize,
    germs: &[Germ],
    opts: &PceOptions,
) -> Result<Pce, GsaError> {
    let d = germs.len();
    for g in germs {
        g.validate()?;
    }
    check_len("x", n * d, x.len())?;
    check_len("y", n, y.len())?;
    let indices = multi_indices(d, opts.degree, opts.q_norm)?;
    let n_terms = indices.len();
    if n < n_terms {
        return Err(GsaError::NotEnoughSamples {
            needed: n_terms,
            got: n,
        });
    }
    let p = opts.degree + 1;
    let mut psi = Mat::<f64>::zeros(n, n_terms);
    let mut table = vec![0.0; d * p];
    for r in 0..n {
        for (i, g) in germs.iter().enumerate() {
            g.basis(x[r * d + i], &mut table[i * p..(i + 1) * p]);
        }
        for (t, a) in indices.iter().enumerate() {
            psi[(r, t)] = a
                .iter()
                .enumerate()
                .map(|(i, &ai)| table[i * p + ai as usize])
                .product();
        }
    }
    let rhs = Mat::from_fn(n, 1, |r, _| y[r]);
    let fit = least_squares(psi.as_ref(), rhs.as_ref(), true)?;
    let coefficients: Vec<f64> = (0..n_terms).map(|t| fit.coefficients[(t, 0)]).collect();
    let hat = fit.hat_diagonal.unwrap_or_default();
    let ybar = y.iter().sum::<f64>() / n as f64;
    let sst: f64 = y.iter().map(|v| (v - ybar) * (v - ybar)).sum();
    let mut press = 0.0;
    let mut sse = 0.0;
    for (r, &h) in hat.iter().enumerate() {
        let e = fit.residuals[(r, 0)];
        sse += e * e;
        press += if h < 1.0 - 1e-12 {
            (e / (1.0 - h)).powi(2)
        } else {
            f64::INFINITY
        };
    }
    let rel = |s: f64| {
        if sst > 0.0 {
            s / sst
        } else if s == 0.0 {
            0.0
        } else {
            f64::INFINITY
        }
    };
    Ok(Pce {
        germs: germs.to_vec(),
        indices,
        coefficients,
        loo_error: rel(press),
        empirical_error: rel(sse),
        n_train: n,
    })
}

#[cfg(test)]
#[allow(clippy::needless_range_loop)]
mod tests {
    use super::super::testfns::{self, points};
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn multi_index_counts() {
        // C(d + p, p) terms for total degree
        assert_eq!(multi_indices(3, 10, 1.0).unwrap().len(), 286);
        assert_eq!(multi_indices(2, 3, 1.0).unwrap().len(), 10);
        let hyper = multi_indices(3, 10, 0.5).unwrap();
        assert!(hyper.len() < 286 && hyper.len() > 31);
        assert_eq!(multi_indices(4, 5, 1.0).unwrap()[0], vec![0; 4]);
        assert!(multi_indices(3, 3, 0.0).is_err());
    }

    #[test]
    fn bases_are_orthonormal() {
        // Gauss–Legendre would be exact; a fine midpoint rule is plenty for degree ≤ 6.
        let g = Germ::Uniform {
            low: 2.0,
            high: 5.0,
        };
        let m = 20_000;
        let mut gram = [[0.0; 7]; 7];
        let mut b = [0.0; 7];
        for s in 0..m {
            g.basis(2.0 + 3.0 * (s as f64 + 0.5) / m as f64, &mut b);
            for i in 0..7 {
                for j in 0..7 {
                    gram[i][j] += b[i] * b[j] / m as f64;
                }
            }
        }
        for i in 0..7 {
            for j in 0..7 {
                let want = if i == j { 1.0 } else { 0.0 };
                assert!((gram[i][j] - want).abs() < 1e-3, "{i} {j} {}", gram[i][j]);
            }
        }
        // Hermite: He_3(ξ) = ξ³ − 3ξ, normalised by √6
        let h = Germ::Normal { mean: 1.0, sd: 2.0 };
        let mut b = [0.0; 4];
        h.basis(1.0 + 2.0 * 1.5, &mut b);
        assert!((b[3] - (1.5f64.powi(3) - 4.5) / 6f64.sqrt()).abs() < 1e-14);
    }

    #[test]
    fn ishigami_sobol_indices() {
        let n = 1500;
        let x: Vec<f64> = points::sobol(n, 3, 0, 21)
            .iter()
            .map(|u| -PI + 2.0 * PI * u)
            .collect();
        let y: Vec<f64> = x.chunks_exact(3).map(testfns::ishigami).collect();
        let germs = [Germ::Uniform { low: -PI, high: PI }; 3];
        let pce = fit_pce(
            &x,
            &y,
            n,
            &germs,
            &PceOptions {
                degree: 10,
                q_norm: 1.0,
            },
        )
        .unwrap();
        assert!(pce.loo_error < 1e-3, "LOO {}", pce.loo_error);
        assert!(pce.empirical_error <= pce.loo_error);
        let s = pce.sobol();
        let (a, b) = (testfns::ISHIGAMI_A, testfns::ISHIGAMI_B);
        let (s1, st) = (testfns::ishigami_s1(a, b), testfns::ishigami_st(a, b));
        for i in 0..3 {
            assert!(
                (s.s1[i] - s1[i]).abs() < 0.01,
                "S1[{i}] {} vs {}",
                s.s1[i],
                s1[i]
            );
            assert!(
                (s.st[i] - st[i]).abs() < 0.01,
                "ST[{i}] {} vs {}",
                s.st[i],
                st[i]
            );
        }
        assert_eq!((s.s2[1].0, s.s2[1].1), (0, 2));
        assert!((s.s2[1].2 - testfns::ishigami_s13(a, b)).abs() < 0.01);
        assert!((pce.variance() - testfns::ishigami_variance(a, b)).abs() / 13.84 < 0.01);
        assert!((pce.mean() - 3.5).abs() < 0.02);
        let p = [0.3, -1.2, 2.0];
        assert!((pce.predict(&p) - testfns::ishigami(&p)).abs() < 0.1);
    }

    #[test]
    fn hermite_recovers_polynomial_exactly() {
        // y = 2 + 3 x1 − x2² with x1 ~ N(1, 0.5²), x2 ~ N(0, 2²)
        let germs = [
            Germ::Normal { mean: 1.0, sd: 0.5 },
            Germ::Normal { mean: 0.0, sd: 2.0 },
        ];
        let n = 40;
        let u = points::sobol(n, 2, 0, 4);
        let x: Vec<f64> = u
            .chunks_exact(2)
            .flat_map(|p| [1.0 + 0.5 * (6.0 * p[0] - 3.0), 2.0 * (6.0 * p[1] - 3.0)])
            .collect();
        let y: Vec<f64> = x
            .chunks_exact(2)
            .map(|p| 2.0 + 3.0 * p[0] - p[1] * p[1])
            .collect();
        let pce = fit_pce(
            &x,
            &y,
            n,
            &germs,
            &PceOptions {
                degree: 3,
                q_norm: 1.0,
            },
        )
        .unwrap();
        assert!(pce.loo_error < 1e-20);
        // mean 2 + 3 − 4 = 1; variance 9·0.25 + Var(x2²) = 2.25 + 2·16
        assert!((pce.mean() - 1.0).abs() < 1e-10);
        assert!((pce.variance() - 34.25).abs() < 1e-9);
        let s = pce.sobol();
        assert!((s.s1[0] - 2.25 / 34.25).abs() < 1e-12);
        assert!((s.st[1] - 32.0 / 34.25).abs() < 1e-12);
        assert!(s.s2[0].2.abs() < 1e-12);
    }

    #[test]
    fn rejects_too_few_points_and_bad_germs() {
        let germs = [Germ::Uniform {
            low: 0.0,
            high: 1.0,
        }; 2];
        let x = vec![0.5; 10];
        let y = vec![1.0; 5];
        assert!(matches!(
            fit_pce(
                &x,
                &y,
                5,
                &germs,
                &PceOptions {
                    degree: 3,
                    q_norm: 1.0
                }
            ),
            Err(GsaError::NotEnoughSamples { needed: 10, got: 5 })
        ));
        let bad = [Germ::Normal { mean: 0.0, sd: 0.0 }; 2];
        assert!(fit_pce(&x, &y, 5, &bad, &PceOptions::default()).is_err());
    }
}
