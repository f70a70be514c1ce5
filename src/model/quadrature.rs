//! Gauss–Legendre nodes and weights on [0, 1], computed by Newton's method on the Legendre
//! recurrence (Golub & Welsch give the same nodes; this is the classical Newton form,
//! accurate to a few ulp for the node counts used here), and the endpoint-smoothing
//! substitution used by the wheel models.

/// Gauss–Legendre rule with `n` nodes on [0, 1]: `(nodes, weights)`, nodes ascending.
pub fn gauss_legendre_01(n: usize) -> (Vec<f64>, Vec<f64>) {
    assert!(n >= 1, "a quadrature rule needs at least one node");
    let mut x = vec![0.0; n];
    let mut w = vec![0.0; n];
    let nf = n as f64;
    for i in 0..n.div_ceil(2) {
        // Initial guess (Tricomi), then Newton on P_n.
        let mut z = (std::f64::consts::PI * (i as f64 + 0.75) / (nf + 0.5)).cos();
        let mut dp = 0.0;
        for _ in 0..100 {
            let (mut p0, mut p1) = (1.0, z);
            for k in 2..=n {
                let kf = k as f64;
                let p2 = ((2.0 * kf - 1.0) * z * p1 - (kf - 1.0) * p0) / kf;
                p0 = p1;
                p1 = p2;
            }
            let pn = if n == 1 { z } else { p1 };
            let pm1 = if n == 1 { 1.0 } else { p0 };
            dp = nf * (z * pn - pm1) / (z * z - 1.0);
            let dz = pn / dp;
            z -= dz;
            if dz.abs() < 1e-16 {
                break;
            }
        }
        let wi = 2.0 / ((1.0 - z * z) * dp * dp);
        // map [-1, 1] -> [0, 1]
        x[i] = 0.5 * (1.0 - z);
        x[n - 1 - i] = 0.5 * (1.0 + z);
        w[i] = 0.5 * wi;
        w[n - 1 - i] = 0.5 * wi;
    }
    (x, w)
}

/// Nodes and weights for ∫₀¹ f(t³)·3t² dt form: the substitution u = t³ clusters nodes at
/// u = 0, where the wheel integrands behave like u^n with non-integer n (the
/// (cos θ − cos θ_en)^n endpoint). After it, the integrand behaves like t^(3n+2), smooth
/// enough for Gauss–Legendre to converge fast. Returns `(u_i, W_i)` with
/// ∫₀¹ g(u) du ≈ Σ W_i g(u_i).
#[derive(Debug, Clone, PartialEq)]
pub struct CubicRule {
    pub u: Vec<f64>,
    pub w: Vec<f64>,
}

impl CubicRule {
    pub fn new(n: usize) -> CubicRule {
        let (t, wt) = gauss_legendre_01(n);
        let u = t.iter().map(|t| t * t * t).collect();
        let w = t.iter().zip(&wt).map(|(t, w)| 3.0 * t * t * w).collect();
        CubicRule { u, w }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn integrates_polynomials_exactly() {
        for n in [1usize, 2, 5, 8, 16, 33] {
            let (x, w) = gauss_legendre_01(n);
            for deg in 0..(2 * n) {
                let q: f64 = x.iter().zip(&w).map(|(x, w)| w * x.powi(deg as i32)).sum();
                let exact = 1.0 / (deg as f64 + 1.0);
                assert!((q - exact).abs() < 1e-14, "n={n} deg={deg} q={q}");
            }
        }
    }

    #[test]
    fn cubic_rule_handles_fractional_power() {
        // ∫₀¹ u^1.432 du = 1/2.432
        let exact = 1.0 / 2.432;
        let r = CubicRule::new(12);
        let q: f64 = r.u.iter().zip(&r.w).map(|(u, w)| w * u.powf(1.432)).sum();
        assert!(((q - exact) / exact).abs() < 1e-10, "{q} vs {exact}");
    }
}
