//! Analytic test functions for sensitivity analysis (Ishigami, Sobol' G-function, linear
//! model) with their exact variances, Sobol' indices and DGSM values, computed from formulas.

use std::f64::consts::PI;

/// Ishigami parameter `a` used throughout the literature (and by SALib).
pub const ISHIGAMI_A: f64 = 7.0;
/// Ishigami parameter `b`.
pub const ISHIGAMI_B: f64 = 0.1;
/// Coefficients of the six-input G-function of Saltelli & Sobol' (1995) used in the tests.
pub const G_FUNCTION_A: [f64; 6] = [78.0, 12.0, 0.5, 2.0, 97.0, 33.0];

/// Ishigami & Homma (1990) function `sin x1 + a sin² x2 + b x3⁴ sin x1`, inputs
/// independent `U(-π, π)`.
pub fn ishigami_ab(x: &[f64], a: f64, b: f64) -> f64 {
    x[0].sin() + a * x[1].sin().powi(2) + b * x[2].powi(4) * x[0].sin()
}

/// Ishigami with `a = 7`, `b = 0.1`.
pub fn ishigami(x: &[f64]) -> f64 {
    ishigami_ab(x, ISHIGAMI_A, ISHIGAMI_B)
}

/// Exact gradient of the Ishigami function (`a = 7`, `b = 0.1`).
pub fn ishigami_gradient(x: &[f64]) -> [f64; 3] {
    let (a, b) = (ISHIGAMI_A, ISHIGAMI_B);
    [
        x[0].cos() * (1.0 + b * x[2].powi(4)),
        2.0 * a * x[1].sin() * x[1].cos(),
        4.0 * b * x[2].powi(3) * x[0].sin(),
    ]
}

/// Exact partial variances of Ishigami: `(V1, V2, V13, V)` (V3 = V12 = V23 = V123 = 0).
pub fn ishigami_partial_variances(a: f64, b: f64) -> (f64, f64, f64, f64) {
    let pi4 = PI.powi(4);
    let pi8 = PI.powi(8);
    let v1 = 0.5 * (1.0 + b * pi4 / 5.0).powi(2);
    let v2 = a * a / 8.0;
    let v13 = b * b * pi8 * (1.0 / 18.0 - 1.0 / 50.0);
    (v1, v2, v13, v1 + v2 + v13)
}

/// Exact output variance of Ishigami (13.844588... for a = 7, b = 0.1).
pub fn ishigami_variance(a: f64, b: f64) -> f64 {
    ishigami_partial_variances(a, b).3
}

/// Exact first-order indices of Ishigami.
pub fn ishigami_s1(a: f64, b: f64) -> [f64; 3] {
    let (v1, v2, _, v) = ishigami_partial_variances(a, b);
    [v1 / v, v2 / v, 0.0]
}

/// Exact total indices of Ishigami.
pub fn ishigami_st(a: f64, b: f64) -> [f64; 3] {
    let (v1, v2, v13, v) = ishigami_partial_variances(a, b);
    [(v1 + v13) / v, v2 / v, v13 / v]
}

/// Exact second-order index `S13` of Ishigami (the only non-zero interaction).
pub fn ishigami_s13(a: f64, b: f64) -> f64 {
    let (_, _, v13, v) = ishigami_partial_variances(a, b);
    v13 / v
}

/// Exact DGSM `ν_i = E[(∂f/∂x_i)²]` of Ishigami on `U(-π, π)³`.
pub fn ishigami_dgsm(a: f64, b: f64) -> [f64; 3] {
    // E[cos²] = E[sin²] = 1/2, E[x^k] = π^k / (k + 1) for even k, E[sin²(2x)] = 1/2.
    let ex4 = PI.powi(4) / 5.0;
    let ex6 = PI.powi(6) / 7.0;
    let ex8 = PI.powi(8) / 9.0;
    [
        0.5 * (1.0 + 2.0 * b * ex4 + b * b * ex8),
        a * a * 0.5,
        16.0 * b * b * ex6 * 0.5,
    ]
}

/// Sobol' G-function `Π (|4x_i − 2| + a_i) / (1 + a_i)` on `U(0, 1)^d`.
pub fn g_function(x: &[f64], a: &[f64]) -> f64 {
    x.iter()
        .zip(a)
        .map(|(&xi, &ai)| ((4.0 * xi - 2.0).abs() + ai) / (1.0 + ai))
        .product()
}

/// Partial first-order variances of the G-function, `V_i = 1 / (3 (1 + a_i)²)`.
pub fn g_function_partial_variances(a: &[f64]) -> Vec<f64> {
    a.iter()
        .map(|ai| 1.0 / (3.0 * (1.0 + ai).powi(2)))
        .collect()
}

/// Exact variance of the G-function, `Π (1 + V_i) − 1`.
pub fn g_function_variance(a: &[f64]) -> f64 {
    g_function_partial_variances(a)
        .iter()
        .map(|v| 1.0 + v)
        .product::<f64>()
        - 1.0
}

/// Exact first-order indices of the G-function.
pub fn g_function_s1(a: &[f64]) -> Vec<f64> {
    let v = g_function_variance(a);
    g_function_partial_variances(a)
        .iter()
        .map(|vi| vi / v)
        .collect()
}

/// Exact total indices of the G-function, `V_i Π_{j≠i} (1 + V_j) / V`.
pub fn g_function_st(a: &[f64]) -> Vec<f64> {
    let v = g_function_variance(a);
    let vi = g_function_partial_variances(a);
    (0..a.len())
        .map(|i| {
            let others: f64 = (0..a.len())
                .filter(|&j| j != i)
                .map(|j| 1.0 + vi[j])
                .product();
            vi[i] * others / v
        })
        .collect()
}

/// Exact second-order index `S_ij = V_i V_j / V` of the G-function.
pub fn g_function_s2(a: &[f64], i: usize, j: usize) -> f64 {
    let vi = g_function_partial_variances(a);
    vi[i] * vi[j] / g_function_variance(a)
}

/// Linear model `Σ w_i x_i`.
pub fn linear(x: &[f64], w: &[f64]) -> f64 {
    x.iter().zip(w).map(|(xi, wi)| xi * wi).sum()
}

/// Exact Sobol' indices of the linear model with independent inputs of variances
/// `input_variance`: `S_i = ST_i = w_i² σ_i² / Σ_j w_j² σ_j²`.
pub fn linear_indices(w: &[f64], input_variance: &[f64]) -> Vec<f64> {
    let parts: Vec<f64> = w
        .iter()
        .zip(input_variance)
        .map(|(wi, vi)| wi * wi * vi)
        .collect();
    let total: f64 = parts.iter().sum();
    parts.iter().map(|p| p / total).collect()
}

/// Test-only point sets: Owen-scrambled Sobol' points (`sampling::sobol`).
#[cfg(test)]
pub(crate) mod points {
    use crate::sampling::sobol::Scrambler;

    /// `n x dims` row-major points in `(0, 1)`, dimensions `offset..offset + dims` of the
    /// sequence seeded by `seed`.
    pub(crate) fn sobol(n: usize, dims: usize, offset: usize, seed: u32) -> Vec<f64> {
        let sc = Scrambler::new(u64::from(seed), offset + dims);
        let mut out = Vec::with_capacity(n * dims);
        for i in 0..n {
            let s = sc.shuffled(i as u32);
            for k in 0..dims {
                out.push(sc.coord(s, offset + k));
            }
        }
        out
    }

    /// Independent matrices `A` and `B` (`n x d` each) from one `2d`-dimensional
    /// scrambled Sobol' sequence, mapped affinely to `[low, high)`.
    pub(crate) fn sobol_ab(
        n: usize,
        d: usize,
        seed: u32,
        low: f64,
        high: f64,
    ) -> (Vec<f64>, Vec<f64>) {
        let map = |v: Vec<f64>| -> Vec<f64> { v.iter().map(|u| low + (high - low) * u).collect() };
        (map(sobol(n, d, 0, seed)), map(sobol(n, d, d, seed)))
    }
}

#[cfg(test)]
#[allow(clippy::needless_range_loop)]
mod tests {
    use super::*;

    #[test]
    fn ishigami_exact_values_match_literature() {
        let (a, b) = (ISHIGAMI_A, ISHIGAMI_B);
        assert!((ishigami_variance(a, b) - 13.844_588).abs() < 1e-5);
        let s1 = ishigami_s1(a, b);
        let st = ishigami_st(a, b);
        for (got, want) in s1.iter().zip([0.313_905, 0.442_411, 0.0]) {
            assert!((got - want).abs() < 1e-6, "{got} vs {want}");
        }
        for (got, want) in st.iter().zip([0.557_589, 0.442_411, 0.243_684]) {
            assert!((got - want).abs() < 1e-6, "{got} vs {want}");
        }
        assert!((ishigami_s13(a, b) - 0.243_684).abs() < 1e-6);
        for (got, want) in ishigami_dgsm(a, b)
            .iter()
            .zip([7.719_588, 24.5, 10.987_305])
        {
            assert!((got - want).abs() < 1e-6, "{got} vs {want}");
        }
    }

    #[test]
    fn g_function_indices_are_consistent() {
        let a = G_FUNCTION_A;
        let s1 = g_function_s1(&a);
        let st = g_function_st(&a);
        let s2_sum: f64 = (0..6)
            .flat_map(|i| (i + 1..6).map(move |j| (i, j)))
            .map(|(i, j)| g_function_s2(&a, i, j))
            .sum();
        assert!(s1.iter().sum::<f64>() + s2_sum < 1.0);
        for (f, t) in s1.iter().zip(&st) {
            assert!(t >= f);
        }
        // x3 (a = 0.5) dominates
        assert!(s1[2] > 0.5 && s1[2] < 0.8);
        assert!(
            (g_function(&[0.5; 6], &a) - a.iter().map(|ai| ai / (1.0 + ai)).product::<f64>()).abs()
                < 1e-15
        );
    }

    #[test]
    fn linear_indices_are_shares() {
        let s = linear_indices(&[1.0, 2.0, 3.0], &[1.0, 1.0, 1.0]);
        assert!((s[2] - 9.0 / 14.0).abs() < 1e-15);
        assert!((s.iter().sum::<f64>() - 1.0).abs() < 1e-15);
    }
}
