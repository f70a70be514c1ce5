//! Explicit Runge–Kutta integrators for the rover, generic over the scalar: classical RK4
//! with a fixed step, and Dormand–Prince 5(4) with adaptive steps (Dormand & Prince 1980;
//! step control and the 4th-order dense output as in Hairer, Nørsett & Wanner, *Solving
//! Ordinary Differential Equations I*, §II.4–II.6 and their DOPRI5 code).
//!
//! Both offer dense output on every accepted step (cubic Hermite for RK4, the native
//! continuous extension for DOPRI5), so that records at requested times and event
//! locations never change the step sequence: outputs do not depend on output sampling.
//!
//! With dual numbers RK4's fixed steps make the derivative parts the exact derivatives of
//! the discrete map that the real parts follow. DOPRI5 controls the error of the
//! derivative parts too (scaled by the parameter's magnitude, as CVODES scales its
//! sensitivity tolerances): a symmetric traverse has lateral modes whose real parts stay
//! exactly 0, so the real parts alone would let the steps grow past the stability limit
//! of the derivatives' dynamics.

use super::body::Scalar;
use crate::model::Invalid;

/// A system y' = f(t, y).
pub trait OdeSystem<T: Scalar> {
    /// Evaluate f(t, y) into `dy`.
    fn rhs(&self, t: f64, y: &[T], dy: &mut [T]) -> Result<(), Invalid>;
    /// The scale of the parameter the derivative parts are taken with respect to, so
    /// that a derivative part times it is in the state's units (see `dopri5`).
    fn tangent_scale(&self) -> f64 {
        1.0
    }
}

/// The integration method and its settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Method {
    /// Classical 4th-order Runge–Kutta with a fixed step `dt` (the last step is shortened
    /// to end exactly at the end time).
    Rk4 { dt: f64 },
    /// Dormand–Prince 5(4), error per step ≤ atol + rtol·|y| (RMS norm), steps ≤ `h_max`.
    Dopri5 {
        rtol: f64,
        atol: f64,
        h_max: f64,
        h_init: f64,
    },
}

/// What the step callback wants next.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Flow {
    Continue,
    /// Stop after this step (an event ended the traverse).
    Stop,
}

/// Work counters of one integration.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Stats {
    pub accepted: usize,
    pub rejected: usize,
    pub evaluations: usize,
}

/// One accepted step, with its dense output.
pub struct StepView<'a, T> {
    pub t0: f64,
    pub t1: f64,
    pub y0: &'a [T],
    pub y1: &'a [T],
    dense: Dense<'a, T>,
}

enum Dense<'a, T> {
    /// Cubic Hermite from the end values and slopes.
    Hermite { f0: &'a [T], f1: &'a [T] },
    /// DOPRI5's continuous extension: y = r1 + θ(r2 + (1−θ)(r3 + θ(r4 + (1−θ) r5))).
    Dopri { r: &'a [Vec<T>; 5] },
}

impl<T: Scalar> StepView<'_, T> {
    /// The solution at `t` ∈ [t0, t1] into `out` (the step's end values exactly at t0 and t1).
    pub fn interpolate(&self, t: f64, out: &mut [T]) {
        if t == self.t1 {
            out.copy_from_slice(self.y1);
            return;
        }
        if t == self.t0 {
            out.copy_from_slice(self.y0);
            return;
        }
        let h = self.t1 - self.t0;
        let th = if h > 0.0 { (t - self.t0) / h } else { 1.0 };
        match &self.dense {
            Dense::Hermite { f0, f1 } => {
                let th2 = th * th;
                let th3 = th2 * th;
                let h00 = 2.0 * th3 - 3.0 * th2 + 1.0;
                let h10 = th3 - 2.0 * th2 + th;
                let h01 = -2.0 * th3 + 3.0 * th2;
                let h11 = th3 - th2;
                for i in 0..out.len() {
                    out[i] =
                        self.y0[i] * h00 + f0[i] * (h10 * h) + self.y1[i] * h01 + f1[i] * (h11 * h);
                }
            }
            Dense::Dopri { r } => {
                let th1 = 1.0 - th;
                for i in 0..out.len() {
                    out[i] =
                        r[0][i] + (r[1][i] + (r[2][i] + (r[3][i] + r[4][i] * th1) * th) * th1) * th;
                }
            }
        }
    }

    /// The time derivative of component `i` of the dense output at `t` (for event
    /// location), by differentiating the interpolant.
    pub fn slope(&self, t: f64, i: usize) -> T {
        let h = self.t1 - self.t0;
        let th = if h > 0.0 { (t - self.t0) / h } else { 1.0 };
        match &self.dense {
            Dense::Hermite { f0, f1 } => {
                let d00 = (6.0 * th * th - 6.0 * th) / h;
                let d10 = 3.0 * th * th - 4.0 * th + 1.0;
                let d01 = (-6.0 * th * th + 6.0 * th) / h;
                let d11 = 3.0 * th * th - 2.0 * th;
                self.y0[i] * d00 + f0[i] * d10 + self.y1[i] * d01 + f1[i] * d11
            }
            Dense::Dopri { r } => {
                // p(θ) = r1 + θ r2 + θ(1−θ) r3 + θ²(1−θ) r4 + θ²(1−θ)² r5
                let dq3 = 1.0 - 2.0 * th;
                let dq4 = 2.0 * th - 3.0 * th * th;
                let dq5 = 2.0 * th * (1.0 - th) * (1.0 - 2.0 * th);
                (r[1][i] + r[2][i] * dq3 + r[3][i] * dq4 + r[4][i] * dq5) * (1.0 / h)
            }
        }
    }
}

/// Most steps an integration may take before the sample is declared failed.
pub const MAX_STEPS: usize = 5_000_000;

fn too_many_steps(t: f64) -> Invalid {
    Invalid::Domain {
        key: "t_end",
        value: t,
        requirement: format!(
            "the integration took more than {MAX_STEPS} steps before t = {t:.6} s: the rover's dynamics are too stiff for this step (lower dt or the tolerance's floor, or check the soil's stiffness)"
        ),
    }
}

/// Integrate `sys` from `t0` (state `y`) to `t_end`. After every accepted step `on_step`
/// sees the step and its dense output; it may stop the integration. On return `y` holds
/// the state at the end of the last step.
pub fn integrate<T: Scalar, S: OdeSystem<T>>(
    sys: &S,
    method: &Method,
    t0: f64,
    y: &mut [T],
    t_end: f64,
    mut on_step: impl FnMut(&StepView<'_, T>) -> Result<Flow, Invalid>,
) -> Result<Stats, Invalid> {
    match *method {
        Method::Rk4 { dt } => rk4(sys, dt, t0, y, t_end, &mut on_step),
        Method::Dopri5 {
            rtol,
            atol,
            h_max,
            h_init,
        } => dopri5(sys, rtol, atol, h_max, h_init, t0, y, t_end, &mut on_step),
    }
}

fn axpy<T: Scalar>(out: &mut [T], y: &[T], terms: &[(f64, &[T])], h: f64) {
    for i in 0..out.len() {
        let mut acc = y[i];
        for (c, k) in terms {
            if *c != 0.0 {
                acc += k[i] * (c * h);
            }
        }
        out[i] = acc;
    }
}

type StepFn<'f, T> = dyn FnMut(&StepView<'_, T>) -> Result<Flow, Invalid> + 'f;

fn rk4<T: Scalar, S: OdeSystem<T>>(
    sys: &S,
    dt: f64,
    t0: f64,
    y: &mut [T],
    t_end: f64,
    on_step: &mut StepFn<'_, T>,
) -> Result<Stats, Invalid> {
    let n = y.len();
    let z = T::zero();
    let (mut k1, mut k2, mut k3, mut k4) = (vec![z; n], vec![z; n], vec![z; n], vec![z; n]);
    let mut tmp = vec![z; n];
    let mut y1 = vec![z; n];
    let mut f1 = vec![z; n];
    let mut stats = Stats::default();
    sys.rhs(t0, y, &mut k1)?;
    stats.evaluations += 1;
    let mut step = 0u64;
    let mut t = t0;
    // Steps end at t0 + k·dt exactly (no accumulated rounding), the last one at t_end.
    while t < t_end {
        if stats.accepted >= MAX_STEPS {
            return Err(too_many_steps(t));
        }
        step += 1;
        let mut t1 = t0 + step as f64 * dt;
        if t1 > t_end || (t_end - t1) < 1e-9 * dt {
            t1 = t_end;
        }
        let h = t1 - t;
        axpy(&mut tmp, y, &[(0.5, &k1)], h);
        sys.rhs(t + 0.5 * h, &tmp, &mut k2)?;
        axpy(&mut tmp, y, &[(0.5, &k2)], h);
        sys.rhs(t + 0.5 * h, &tmp, &mut k3)?;
        axpy(&mut tmp, y, &[(1.0, &k3)], h);
        sys.rhs(t1, &tmp, &mut k4)?;
        for i in 0..n {
            y1[i] = y[i] + (k1[i] + (k2[i] + k3[i]) * 2.0 + k4[i]) * (h / 6.0);
        }
        sys.rhs(t1, &y1, &mut f1)?;
        stats.evaluations += 4;
        stats.accepted += 1;
        let flow = on_step(&StepView {
            t0: t,
            t1,
            y0: y,
            y1: &y1,
            dense: Dense::Hermite { f0: &k1, f1: &f1 },
        })?;
        y.copy_from_slice(&y1);
        std::mem::swap(&mut k1, &mut f1);
        t = t1;
        if flow == Flow::Stop {
            break;
        }
    }
    Ok(stats)
}

// Dormand–Prince 5(4) coefficients.
const C2: f64 = 1.0 / 5.0;
const C3: f64 = 3.0 / 10.0;
const C4: f64 = 4.0 / 5.0;
const C5: f64 = 8.0 / 9.0;
const A21: f64 = 1.0 / 5.0;
const A31: f64 = 3.0 / 40.0;
const A32: f64 = 9.0 / 40.0;
const A41: f64 = 44.0 / 45.0;
const A42: f64 = -56.0 / 15.0;
const A43: f64 = 32.0 / 9.0;
const A51: f64 = 19372.0 / 6561.0;
const A52: f64 = -25360.0 / 2187.0;
const A53: f64 = 64448.0 / 6561.0;
const A54: f64 = -212.0 / 729.0;
const A61: f64 = 9017.0 / 3168.0;
const A62: f64 = -355.0 / 33.0;
const A63: f64 = 46732.0 / 5247.0;
const A64: f64 = 49.0 / 176.0;
const A65: f64 = -5103.0 / 18656.0;
const A71: f64 = 35.0 / 384.0;
const A73: f64 = 500.0 / 1113.0;
const A74: f64 = 125.0 / 192.0;
const A75: f64 = -2187.0 / 6784.0;
const A76: f64 = 11.0 / 84.0;
// Error coefficients: 5th-order weights minus the embedded 4th-order weights.
const E1: f64 = 71.0 / 57600.0;
const E3: f64 = -71.0 / 16695.0;
const E4: f64 = 71.0 / 1920.0;
const E5: f64 = -17253.0 / 339200.0;
const E6: f64 = 22.0 / 525.0;
const E7: f64 = -1.0 / 40.0;
// Dense output (Hairer's DOPRI5 `contd5`).
const D1: f64 = -12715105075.0 / 11282082432.0;
const D3: f64 = 87487479700.0 / 32700410799.0;
const D4: f64 = -10690763975.0 / 1880347072.0;
const D5: f64 = 701980252875.0 / 199316789632.0;
const D6: f64 = -1453857185.0 / 822651844.0;
const D7: f64 = 69997945.0 / 29380423.0;

#[allow(clippy::too_many_arguments)]
fn dopri5<T: Scalar, S: OdeSystem<T>>(
    sys: &S,
    rtol: f64,
    atol: f64,
    h_max: f64,
    h_init: f64,
    t0: f64,
    y: &mut [T],
    t_end: f64,
    on_step: &mut StepFn<'_, T>,
) -> Result<Stats, Invalid> {
    let n = y.len();
    let z = T::zero();
    let mut k: [Vec<T>; 7] = std::array::from_fn(|_| vec![z; n]);
    let mut tmp = vec![z; n];
    let mut y1 = vec![z; n];
    let mut r: [Vec<T>; 5] = std::array::from_fn(|_| vec![z; n]);
    let mut stats = Stats::default();
    sys.rhs(t0, y, &mut k[0])?;
    stats.evaluations += 1;
    let mut t = t0;
    let mut h = h_init.min(h_max).min(t_end - t0);
    let mut err_old: f64 = 1e-4;
    let tscale = sys.tangent_scale();
    let mut last_rejected = false;
    // PI step-size control (Hairer & Wanner's DOPRI5 defaults).
    const SAFE: f64 = 0.9;
    const FAC_MIN: f64 = 0.2;
    const FAC_MAX: f64 = 10.0;
    const BETA: f64 = 0.04;
    let expo = 0.2 - BETA * 0.75;
    while t < t_end {
        if stats.accepted + stats.rejected >= MAX_STEPS {
            return Err(too_many_steps(t));
        }
        if t + 1.01 * h >= t_end {
            h = t_end - t;
        }
        if h <= 1e-14 * t.abs().max(1.0) {
            return Err(Invalid::Domain {
                key: "rtol",
                value: rtol,
                requirement: format!(
                    "the adaptive step fell below {h:.3e} s at t = {t:.6} s: the tolerance cannot be met (a discontinuity or a stiff contact)"
                ),
            });
        }
        // The stages; a stage that fails (a state outside the model's domain, reached
        // only because the step is too long) rejects the step like a large error.
        let stages = (|| -> Result<(), Invalid> {
            let [k1, k2, k3, k4, k5, k6, k7] = &mut k;
            axpy(&mut tmp, y, &[(A21, k1)], h);
            sys.rhs(t + C2 * h, &tmp, k2)?;
            axpy(&mut tmp, y, &[(A31, k1), (A32, k2)], h);
            sys.rhs(t + C3 * h, &tmp, k3)?;
            axpy(&mut tmp, y, &[(A41, k1), (A42, k2), (A43, k3)], h);
            sys.rhs(t + C4 * h, &tmp, k4)?;
            axpy(
                &mut tmp,
                y,
                &[(A51, k1), (A52, k2), (A53, k3), (A54, k4)],
                h,
            );
            sys.rhs(t + C5 * h, &tmp, k5)?;
            axpy(
                &mut tmp,
                y,
                &[(A61, k1), (A62, k2), (A63, k3), (A64, k4), (A65, k5)],
                h,
            );
            sys.rhs(t + h, &tmp, k6)?;
            axpy(
                &mut y1,
                y,
                &[(A71, k1), (A73, k3), (A74, k4), (A75, k5), (A76, k6)],
                h,
            );
            sys.rhs(t + h, &y1, k7)
        })();
        if let Err(e) = stages {
            stats.rejected += 1;
            h *= 0.25;
            last_rejected = true;
            if h <= 1e-12 * t.abs().max(1.0) {
                return Err(e);
            }
            continue;
        }
        stats.evaluations += 6;
        // Error estimate (RMS norm) of the real parts and of the derivative parts.
        let mut err = 0.0;
        let mut err_t = 0.0;
        let atol_t = atol / tscale;
        for i in 0..n {
            let e = (k[0][i] * E1
                + k[2][i] * E3
                + k[3][i] * E4
                + k[4][i] * E5
                + k[5][i] * E6
                + k[6][i] * E7)
                * h;
            let sc = atol + rtol * y[i].re().abs().max(y1[i].re().abs());
            err += (e.re() / sc) * (e.re() / sc);
            let sct = atol_t + rtol * y[i].tangent().abs().max(y1[i].tangent().abs());
            err_t += (e.tangent() / sct) * (e.tangent() / sct);
        }
        let err = (err / n as f64).sqrt().max((err_t / n as f64).sqrt());
        let err = if err.is_finite() { err } else { 1e10 };
        if err <= 1.0 {
            // Accepted: dense output, then the callback.
            let fac11 = err.powf(expo);
            let mut fac = fac11 / err_old.powf(BETA);
            fac = (fac / SAFE).clamp(1.0 / FAC_MAX, 1.0 / FAC_MIN);
            let mut h_new = h / fac;
            err_old = err.max(1e-4);
            let t1 = t + h;
            for i in 0..n {
                let dy = y1[i] - y[i];
                let bspl = k[0][i] * h - dy;
                r[0][i] = y[i];
                r[1][i] = dy;
                r[2][i] = bspl;
                r[3][i] = dy - k[6][i] * h - bspl;
                r[4][i] = (k[0][i] * D1
                    + k[2][i] * D3
                    + k[3][i] * D4
                    + k[4][i] * D5
                    + k[5][i] * D6
                    + k[6][i] * D7)
                    * h;
            }
            stats.accepted += 1;
            let flow = on_step(&StepView {
                t0: t,
                t1,
                y0: y,
                y1: &y1,
                dense: Dense::Dopri { r: &r },
            })?;
            y.copy_from_slice(&y1);
            // First same as last: f(t1, y1) is the next step's first stage.
            k.swap(0, 6);
            t = t1;
            if last_rejected {
                h_new = h_new.min(h);
            }
            last_rejected = false;
            h = h_new.min(h_max);
            if flow == Flow::Stop {
                break;
            }
        } else {
            stats.rejected += 1;
            let fac11 = err.powf(expo);
            h /= (fac11 / SAFE).min(1.0 / FAC_MIN);
            last_rejected = true;
        }
    }
    Ok(stats)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// y'' = −y (as a first-order system), y(0) = 0, y'(0) = 1: y = sin t.
    struct Oscillator;
    impl OdeSystem<f64> for Oscillator {
        fn rhs(&self, _t: f64, y: &[f64], dy: &mut [f64]) -> Result<(), Invalid> {
            dy[0] = y[1];
            dy[1] = -y[0];
            Ok(())
        }
    }

    fn run(method: Method, t_end: f64, probe: &[f64]) -> (Vec<f64>, Vec<f64>, Stats) {
        let mut y = vec![0.0, 1.0];
        let mut at = Vec::new();
        let stats = integrate(&Oscillator, &method, 0.0, &mut y, t_end, |s| {
            for &t in probe {
                if t > s.t0 && t <= s.t1 {
                    let mut o = [0.0; 2];
                    s.interpolate(t, &mut o);
                    at.push(o[0]);
                }
            }
            Ok(Flow::Continue)
        })
        .unwrap();
        (y, at, stats)
    }

    #[test]
    fn rk4_is_fourth_order_with_third_order_dense_output() {
        let mut prev = None;
        for k in 0..4 {
            let dt = 0.1 / f64::powi(2.0, k);
            let (y, _, _) = run(Method::Rk4 { dt }, 2.0, &[]);
            let e = (y[0] - 2f64.sin()).abs();
            if let Some(p) = prev {
                let ratio: f64 = p / e;
                assert!((ratio / 16.0 - 1.0).abs() < 0.2, "ratio {ratio}");
            }
            prev = Some(e);
        }
        let (_, at, _) = run(Method::Rk4 { dt: 0.01 }, 2.0, &[0.555, 1.2345]);
        assert!((at[0] - 0.555f64.sin()).abs() < 1e-8);
        assert!((at[1] - 1.2345f64.sin()).abs() < 1e-8);
    }

    #[test]
    fn dopri5_meets_its_tolerance_and_dense_output_is_accurate() {
        for &tol in &[1e-4, 1e-6, 1e-8, 1e-10] {
            let m = Method::Dopri5 {
                rtol: tol,
                atol: tol,
                h_max: 1.0,
                h_init: 1e-3,
            };
            let (y, at, stats) = run(m, 10.0, &[3.3, 7.77]);
            let e = (y[0] - 10f64.sin()).abs();
            assert!(e < 20.0 * tol, "tol {tol}: error {e} ({stats:?})");
            for (t, v) in [3.3f64, 7.77].iter().zip(&at) {
                assert!((v - t.sin()).abs() < 50.0 * tol, "dense at {t}: {v}");
            }
        }
    }

    #[test]
    fn slope_of_dense_output_matches_the_rhs() {
        for m in [
            Method::Rk4 { dt: 0.01 },
            Method::Dopri5 {
                rtol: 1e-10,
                atol: 1e-10,
                h_max: 0.5,
                h_init: 1e-3,
            },
        ] {
            let mut y = vec![0.0, 1.0];
            let mut worst: f64 = 0.0;
            integrate(&Oscillator, &m, 0.0, &mut y, 3.0, |s| {
                let tm = 0.5 * (s.t0 + s.t1);
                worst = worst.max((s.slope(tm, 0) - tm.cos()).abs());
                Ok(Flow::Continue)
            })
            .unwrap();
            assert!(worst < 1e-5, "{m:?}: {worst}");
        }
    }
}
