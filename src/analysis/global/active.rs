//! Active subspaces: eigendecomposition of the gradient outer-product matrix
//! `C = E[∇f ∇fᵀ]` and activity scores of the parameters.

use faer::{Mat, Side};

use super::error::{GsaError, check_len};

/// Eigen-structure of `C = (1/n) Σ ∇f ∇fᵀ`.
#[derive(Debug, Clone, PartialEq)]
pub struct ActiveSubspace {
    /// Eigenvalues in descending order.
    pub eigenvalues: Vec<f64>,
    /// `eigenvectors[j]` is the unit eigenvector of `eigenvalues[j]`, sign-normalised so
    /// that its largest-magnitude component is positive.
    pub eigenvectors: Vec<Vec<f64>>,
    /// The matrix `C` itself, row-major `d x d`.
    pub c: Vec<f64>,
    /// Gradient rows used.
    pub n_used: usize,
}

impl ActiveSubspace {
    /// Activity scores for the `k` leading directions, `α_i(k) = Σ_{j<k} λ_j w_{ij}²`
    /// (Constantine & Diaz 2017, *Global sensitivity metrics from active subspaces*, RESS
    /// 162); with `k = d` they equal the DGSM `ν_i = C_ii`.
    pub fn activity_scores(&self, k: usize) -> Vec<f64> {
        let d = self.eigenvalues.len();
        let k = k.min(d);
        (0..d)
            .map(|i| {
                (0..k)
                    .map(|j| self.eigenvalues[j] * self.eigenvectors[j][i].powi(2))
                    .sum()
            })
            .collect()
    }
}

/// Active subspace of Constantine (2015), *Active Subspaces: Emerging Ideas for Dimension
/// Reduction in Parameter Studies*, SIAM, from an `n x d` row-major gradient matrix; rows
/// that are not `valid` or contain non-finite values are dropped. Symmetric
/// eigendecomposition by faer.
pub fn active_subspace(
    gradients: &[f64],
    valid: &[bool],
    n: usize,
    d: usize,
) -> Result<ActiveSubspace, GsaError> {
    if d == 0 {
        return Err(GsaError::InvalidArgument(
            "active subspace needs d >= 1".into(),
        ));
    }
    check_len("gradients", n * d, gradients.len())?;
    check_len("valid", n, valid.len())?;
    let mut c = Mat::<f64>::zeros(d, d);
    let mut n_used = 0usize;
    for (g, _) in gradients
        .chunks_exact(d)
        .zip(valid)
        .filter(|(g, ok)| **ok && g.iter().all(|v| v.is_finite()))
    {
        n_used += 1;
        for i in 0..d {
            for j in 0..=i {
                c[(i, j)] += g[i] * g[j];
            }
        }
    }
    if n_used == 0 {
        return Err(GsaError::NotEnoughSamples { needed: 1, got: 0 });
    }
    for i in 0..d {
        for j in 0..=i {
            let v = c[(i, j)] / n_used as f64;
            c[(i, j)] = v;
            c[(j, i)] = v;
        }
    }
    let evd = c
        .self_adjoint_eigen(Side::Lower)
        .map_err(|e| GsaError::LinearAlgebra(format!("symmetric eigendecomposition: {e:?}")))?;
    let (s, u) = (evd.S(), evd.U());
    let mut eigenvalues = Vec::with_capacity(d);
    let mut eigenvectors = Vec::with_capacity(d);
    for j in (0..d).rev() {
        eigenvalues.push(s[j]);
        let mut v: Vec<f64> = (0..d).map(|i| u[(i, j)]).collect();
        let big = v
            .iter()
            .copied()
            .fold(0.0f64, |m, x| if x.abs() > m.abs() { x } else { m });
        if big < 0.0 {
            v.iter_mut().for_each(|x| *x = -*x);
        }
        eigenvectors.push(v);
    }
    Ok(ActiveSubspace {
        eigenvalues,
        eigenvectors,
        c: (0..d * d).map(|q| c[(q / d, q % d)]).collect(),
        n_used,
    })
}

#[cfg(test)]
#[allow(clippy::needless_range_loop)]
mod tests {
    use super::super::testfns::points;
    use super::*;

    #[test]
    fn recovers_direction_of_ridge_function() {
        // f(x) = (a·x)², ∇f = 2 (a·x) a: C has rank one along a.
        let a = [0.5, -2.0, 1.0, 0.25];
        let n = 512;
        let x = points::sobol(n, 4, 0, 5);
        let g: Vec<f64> = x
            .chunks_exact(4)
            .flat_map(|p| {
                let s: f64 = p.iter().zip(&a).map(|(u, w)| (2.0 * u - 1.0) * w).sum();
                a.map(|w| 2.0 * s * w)
            })
            .collect();
        let mut valid = vec![true; n];
        valid[3] = false;
        let r = active_subspace(&g, &valid, n, 4).unwrap();
        assert_eq!(r.n_used, n - 1);
        let norm = a.iter().map(|v| v * v).sum::<f64>().sqrt();
        // leading direction is ±a/|a|, sign-normalised: largest component (−2) positive
        for (w, ai) in r.eigenvectors[0].iter().zip(&a) {
            assert!((w + ai / norm).abs() < 1e-10, "{w} vs {}", -ai / norm);
        }
        assert!(r.eigenvalues[0] > 0.0);
        for l in &r.eigenvalues[1..] {
            assert!(l.abs() < 1e-10 * r.eigenvalues[0]);
        }
        assert!(r.eigenvalues.windows(2).all(|w| w[0] >= w[1]));
        // activity scores with k = d equal diag(C); with k = 1 they are ∝ a_i²
        let full = r.activity_scores(4);
        for i in 0..4 {
            assert!((full[i] - r.c[i * 4 + i]).abs() < 1e-10 * r.eigenvalues[0]);
        }
        let one = r.activity_scores(1);
        assert!((one[1] / one[0] - 16.0).abs() < 1e-8);
    }
}
