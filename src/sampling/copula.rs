//! The Gaussian copula: correlated inputs with any marginals. A design point `u` (open unit
//! cube, independent coordinates) becomes `u'` with the same uniform marginals and the
//! dependence of a multivariate normal with correlation matrix `R`: `z = Φ^-1(u)` on the
//! correlated coordinates, `z' = L z` with `R = L Lᵀ` (Cholesky, faer), `u' = Φ(z')`. The
//! inputs' inverse CDFs then give the marginals the study asks for.
//!
//! `R` is the correlation of the normal scores `Φ^-1(F_i(x_i))`, not of the inputs
//! themselves: Spearman's rank correlation of two inputs is `(6/π) asin(r/2)` whatever
//! their marginals, and Pearson's equals `r` only for normal marginals (Nelsen, *An
//! Introduction to Copulas*, 2006, §5.1; Liu & Der Kiureghian, Prob. Eng. Mech. 1, 1986).

use super::designs::{Block, Design};
use super::distributions::{std_normal_cdf, std_normal_inv_cdf};
use faer::{Mat, Side};

/// Why a correlation matrix cannot be used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CorrelationError {
    #[error(
        "the matrix is {rows} x {cols}: it must be square, one row and column per correlated input"
    )]
    NotSquare { rows: usize, cols: usize },
    #[error("entry [{i}][{j}] is {value}: it must be finite")]
    NotFinite { i: usize, j: usize, value: f64 },
    #[error("the diagonal entry [{i}][{i}] is {value}: a correlation matrix has 1 on its diagonal")]
    Diagonal { i: usize, value: f64 },
    #[error(
        "entries [{i}][{j}] = {a} and [{j}][{i}] = {b} differ: a correlation matrix is symmetric"
    )]
    NotSymmetric { i: usize, j: usize, a: f64, b: f64 },
    #[error("entry [{i}][{j}] is {value}: correlations lie strictly between -1 and 1")]
    OutOfRange { i: usize, j: usize, value: f64 },
    #[error(
        "the matrix is not positive definite (smallest eigenvalue {min_eigenvalue:.3e}): these correlations cannot hold together"
    )]
    NotPositiveDefinite { min_eigenvalue: f64 },
}

/// A validated Gaussian copula over some coordinates of a design.
#[derive(Debug, Clone, PartialEq)]
pub struct GaussianCopula {
    /// The correlated coordinates (positions among the design's dimensions).
    pub coords: Vec<usize>,
    /// The correlation matrix, row-major, `coords.len()` square.
    pub matrix: Vec<f64>,
    /// Its lower Cholesky factor, row-major.
    chol: Vec<f64>,
}

impl GaussianCopula {
    /// Validate `matrix` (row by row) and factor it.
    pub fn new(coords: Vec<usize>, matrix: Vec<Vec<f64>>) -> Result<Self, CorrelationError> {
        let n = matrix.len();
        for row in &matrix {
            if row.len() != n {
                return Err(CorrelationError::NotSquare {
                    rows: n,
                    cols: row.len(),
                });
            }
        }
        if n != coords.len() {
            return Err(CorrelationError::NotSquare {
                rows: n,
                cols: coords.len(),
            });
        }
        for (i, row) in matrix.iter().enumerate() {
            if let Some((j, &value)) = row.iter().enumerate().find(|(_, v)| !v.is_finite()) {
                return Err(CorrelationError::NotFinite { i, j, value });
            }
            if row[i] != 1.0 {
                return Err(CorrelationError::Diagonal { i, value: row[i] });
            }
        }
        for (i, row) in matrix.iter().enumerate() {
            for (j, &a) in row.iter().enumerate().take(i) {
                let b = matrix[j][i];
                if (a - b).abs() > 1e-12 {
                    return Err(CorrelationError::NotSymmetric {
                        i: j,
                        j: i,
                        a: b,
                        b: a,
                    });
                }
                if a.abs() >= 1.0 {
                    return Err(CorrelationError::OutOfRange {
                        i: j,
                        j: i,
                        value: b,
                    });
                }
            }
        }
        let m = Mat::from_fn(n, n, |i, j| matrix[i][j]);
        let min_eig = m
            .self_adjoint_eigen(Side::Lower)
            .map(|e| (0..n).map(|k| e.S()[k]).fold(f64::INFINITY, f64::min))
            .unwrap_or(f64::NAN);
        // Positive definite, with room: a near-singular R makes the copula degenerate.
        let llt = match m.llt(Side::Lower) {
            Ok(l) if min_eig > 1e-10 => l,
            _ => {
                return Err(CorrelationError::NotPositiveDefinite {
                    min_eigenvalue: min_eig,
                });
            }
        };
        let l = llt.L();
        let chol = (0..n * n)
            .map(|k| {
                if k % n <= k / n {
                    l[(k / n, k % n)]
                } else {
                    0.0
                }
            })
            .collect();
        Ok(GaussianCopula {
            coords,
            matrix: matrix.into_iter().flatten().collect(),
            chol,
        })
    }

    pub fn len(&self) -> usize {
        self.coords.len()
    }

    pub fn is_empty(&self) -> bool {
        self.coords.is_empty()
    }

    /// Correlation between correlated coordinates `a` and `b` (positions in `coords`).
    pub fn r(&self, a: usize, b: usize) -> f64 {
        self.matrix[a * self.len() + b]
    }

    /// Map independent uniforms `u` (all design coordinates) to correlated ones, in place.
    pub fn apply(&self, u: &mut [f64]) {
        let n = self.len();
        let z: Vec<f64> = self
            .coords
            .iter()
            .map(|&c| std_normal_inv_cdf(u[c]))
            .collect();
        for (i, &c) in self.coords.iter().enumerate() {
            let zi: f64 = (0..=i).map(|k| self.chol[i * n + k] * z[k]).sum();
            u[c] = to_open_unit(std_normal_cdf(zi));
        }
    }
}

/// Keep `Φ(z)` inside the open unit interval (far tails round to 0 or 1, where an
/// unbounded marginal's quantile would be infinite).
pub fn to_open_unit(p: f64) -> f64 {
    p.clamp(f64::MIN_POSITIVE, 1.0 - f64::EPSILON / 2.0)
}

/// A design whose points pass through a Gaussian copula.
pub struct CopulaDesign {
    pub inner: Box<dyn Design>,
    pub copula: GaussianCopula,
}

impl Design for CopulaDesign {
    fn len(&self) -> u64 {
        self.inner.len()
    }
    fn dim(&self) -> usize {
        self.inner.dim()
    }
    fn point(&self, index: u64, out: &mut [f64]) {
        self.inner.point(index, out);
        self.copula.apply(out);
    }
    fn points(&self, start: u64, out: &mut [f64]) {
        self.inner.points(start, out);
        for row in out.chunks_exact_mut(self.dim()) {
            self.copula.apply(row);
        }
    }
    fn block(&self, index: u64) -> Block {
        self.inner.block(index)
    }
    fn name(&self) -> &'static str {
        self.inner.name()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampling::designs::MonteCarlo;

    #[test]
    fn validation_names_what_is_wrong() {
        let e = |m: Vec<Vec<f64>>| GaussianCopula::new((0..m.len()).collect(), m).unwrap_err();
        assert!(matches!(
            e(vec![vec![1.0, 0.5], vec![0.4, 1.0]]),
            CorrelationError::NotSymmetric { i: 0, j: 1, .. }
        ));
        assert!(matches!(
            e(vec![vec![1.0, 0.5], vec![0.5, 0.9]]),
            CorrelationError::Diagonal { i: 1, .. }
        ));
        assert!(matches!(
            e(vec![vec![1.0, 1.0], vec![1.0, 1.0]]),
            CorrelationError::OutOfRange { .. }
        ));
        assert!(matches!(
            e(vec![vec![1.0, 0.5]]),
            CorrelationError::NotSquare { .. }
        ));
        // Pairwise valid, jointly impossible: r12 = r13 = 0.9, r23 = -0.9.
        let m = vec![
            vec![1.0, 0.9, 0.9],
            vec![0.9, 1.0, -0.9],
            vec![0.9, -0.9, 1.0],
        ];
        match e(m) {
            CorrelationError::NotPositiveDefinite { min_eigenvalue } => {
                assert!(min_eigenvalue < 0.0, "{min_eigenvalue}")
            }
            other => panic!("{other}"),
        }
    }

    #[test]
    fn a_copula_designs_run_of_rows_is_its_rows_one_by_one() {
        let r = vec![vec![1.0, 0.5], vec![0.5, 1.0]];
        let design = CopulaDesign {
            inner: Box::new(MonteCarlo::new(100, 3, 5).unwrap()),
            copula: GaussianCopula::new(vec![0, 2], r).unwrap(),
        };
        let mut run = vec![0.0; 37 * 3];
        design.points(9, &mut run);
        for (k, row) in run.chunks_exact(3).enumerate() {
            let mut want = [0.0; 3];
            design.point(9 + k as u64, &mut want);
            assert_eq!(row, want, "row {}", 9 + k);
        }
    }

    #[test]
    fn normal_scores_have_the_asked_correlation() {
        // 200k Monte Carlo points; the sample correlation's SE is (1 - r²)/sqrt(n) < 0.0023.
        let r = vec![
            vec![1.0, -0.6, 0.3],
            vec![-0.6, 1.0, 0.0],
            vec![0.3, 0.0, 1.0],
        ];
        let c = GaussianCopula::new(vec![0, 2, 3], r.clone()).unwrap();
        let n = 200_000u64;
        let design = MonteCarlo::new(n, 4, 11).unwrap();
        let mut z: Vec<Vec<f64>> = (0..4).map(|_| Vec::with_capacity(n as usize)).collect();
        let mut u = vec![0.0; 4];
        for i in 0..n {
            design.point(i, &mut u);
            c.apply(&mut u);
            for (zk, &uk) in z.iter_mut().zip(&u) {
                assert!(uk > 0.0 && uk < 1.0);
                zk.push(std_normal_inv_cdf(uk));
            }
        }
        let corr = |a: &[f64], b: &[f64]| {
            let m = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
            let (ma, mb) = (m(a), m(b));
            let cov: f64 = a.iter().zip(b).map(|(x, y)| (x - ma) * (y - mb)).sum();
            let va: f64 = a.iter().map(|x| (x - ma) * (x - ma)).sum();
            let vb: f64 = b.iter().map(|y| (y - mb) * (y - mb)).sum();
            cov / (va * vb).sqrt()
        };
        let idx = [0, 2, 3];
        for i in 0..3 {
            for j in 0..3 {
                let got = corr(&z[idx[i]], &z[idx[j]]);
                assert!((got - r[i][j]).abs() < 0.012, "r[{i}][{j}]: {got}");
            }
            // The uncorrelated coordinate 1 stays independent.
            assert!(corr(&z[1], &z[idx[i]]).abs() < 0.012);
        }
    }
}
