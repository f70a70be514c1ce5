//! The `wong-reece` model: the standard Wong–Reece rigid-wheel model (the formulation of
//! the paper's authors' later code and of Ishigami 2007), with projections, for one wheel.
//!
//! Equations (docs/wong-reece.md has them in full, with sources):
//!
//! * contact angles: z = r(1 − cos θ_en), θ_ex = −acos(1 − κ(1 − cos θ_en)) (rear sinkage
//!   κ·z), θ_max = (a1 + a2·s)·θ_en, sinkage exponent n = n0 + n1·|s|;
//! * normal stress (Eq. 4, two regions), with the pressure prefactor of the soil form
//!   (Bekker (k_c/b + k_φ)·r^n, Reece (c·k_c' + ρ·g·b·k_φ')·(r/b)^n, Wong & Reece 1967
//!   (k1 + k2·b)·(r/b)^n);
//! * shear (Janosi–Hanamoto, odd in j): τ = (c + σ tan φ)·sgn(j)·(1 − e^(−|j|/k_x)),
//!   j = r_s[(θ_en − θ) − v_r(sin θ_en − sin θ)], v_r = v/(rω) = 1 − s (s ≥ 0) or 1/(1 + s)
//!   (s < 0), so both branches of Eq. 6 meet at s = 0; s = −1 (locked wheel) is the limit
//!   τ = −τ_max; r_s = r + λ·h_g is the effective shear radius;
//! * W = b(r∫σ cos θ dθ + r_s∫τ sin θ dθ), DP = b(r_s∫τ cos θ dθ − r∫σ sin θ dθ),
//!   T = b·r_s²∫τ dθ, integrals over [θ_ex, θ_en];
//! * lateral force (β ≠ 0, Ishigami 2007): F_y = b·r_s∫τ_y dθ + S(β)∫R_b(h)(r − h cos θ) dθ
//!   with j_y = r_s·v_r·(θ_en − θ)·tan β, h = r(cos θ − cos θ_en) and Ishigami's sidewall
//!   bulldozing R_b = D1(c·h + D2·ρ·g·h²/2); S(β) = sin β by default (so F_y is continuous
//!   and vanishes at β = 0), or sgn β as Ishigami applies it;
//! * optional Wong grouser thrust F_g = b(½ρ g h_g² N_φ + 2c h_g √N_φ)·n_g(θ_en − θ_ex)/2π
//!   added to DP (and F_g·r_s to T).
//!
//! Given the vertical load instead of the entry angle, the model solves W(θ_en) = load by a
//! bracketed root finder (Brent's method in ln θ_en, see `solve_entry_angle`) and fails with
//! `SinkageError::NoEquilibrium` when the wheel cannot carry the load at the largest entry
//! angle allowed. Derivatives through the solve are exact (implicit function theorem on the
//! AD derivatives).
//!
//! One generic implementation serves plain `f64` and `num_dual::Dual64`; the quadrature is
//! that of `paper-2023` (t³ substitution and Gauss–Legendre per σ region).

use super::quadrature::CubicRule;
use super::{Invalid, Model, OutputSpec, Smoothness, check_finite};
use crate::params::Registry;
use crate::params::wong::{Layout, SinkageInput, SlipInput, SoilForm, layout, slot};
use num_dual::{Dual64, DualNum};
use std::f64::consts::{FRAC_PI_2, FRAC_PI_4, PI};

/// How the sidewall bulldozing term enters the lateral force.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Sidewall {
    /// No sidewall term: F_y is the lateral shear alone.
    Off,
    /// Scaled by sin β: continuous, zero at β = 0 (default).
    SinBeta,
    /// Applied in full whenever β ≠ 0, with the sign of β, as Ishigami (2007) does: F_y
    /// jumps at β = 0.
    Ishigami,
}

/// Options of the `wong-reece` model.
#[derive(Debug, Clone, PartialEq)]
pub struct WongReeceOptions {
    pub form: SoilForm,
    pub slip: SlipInput,
    pub sinkage: SinkageInput,
    /// Add Wong's grouser thrust term to DP and T (off by default: the authors' later code
    /// and the calibration do without it).
    pub grouser_thrust: bool,
    pub sidewall: Sidewall,
    /// Gauss–Legendre nodes per σ region.
    pub nodes: usize,
    /// Largest entry angle the sinkage solve may return, rad (≤ π/2).
    pub max_entry_angle: f64,
}

/// Default node count (see the `quadrature_converges` test: within 1e-9 of a 400-node
/// reference for the presets and slips tested).
pub const DEFAULT_NODES: usize = 20;

impl Default for WongReeceOptions {
    fn default() -> Self {
        WongReeceOptions {
            form: SoilForm::Reece,
            slip: SlipInput::Ratio,
            sinkage: SinkageInput::Load,
            grouser_thrust: false,
            sidewall: Sidewall::SinBeta,
            nodes: DEFAULT_NODES,
            max_entry_angle: FRAC_PI_2,
        }
    }
}

/// Outputs of `wong-reece`, in order.
pub static OUTPUTS: [OutputSpec; 10] = [
    OutputSpec {
        key: "W",
        unit: "N",
        description: "vertical load carried by the wheel",
    },
    OutputSpec {
        key: "DP",
        unit: "N",
        description: "drawbar pull (net longitudinal force)",
    },
    OutputSpec {
        key: "T",
        unit: "N·m",
        description: "resistive torque about the axle",
    },
    OutputSpec {
        key: "z",
        unit: "m",
        description: "sinkage z = r(1 − cos θ_en)",
    },
    OutputSpec {
        key: "F_y",
        unit: "N",
        description: "lateral force (lateral shear + sidewall bulldozing)",
    },
    OutputSpec {
        key: "theta_en",
        unit: "rad",
        description: "entry angle",
    },
    OutputSpec {
        key: "theta_ex",
        unit: "rad",
        description: "exit angle",
    },
    OutputSpec {
        key: "theta_max",
        unit: "rad",
        description: "angle of maximum normal stress",
    },
    OutputSpec {
        key: "s",
        unit: "1",
        description: "slip ratio in force (Eq. 6 when computed from v and ω)",
    },
    OutputSpec {
        key: "n",
        unit: "1",
        description: "sinkage exponent n0 + n1·|s|",
    },
];

/// Output positions.
pub mod out {
    pub const W: usize = 0;
    pub const DP: usize = 1;
    pub const T: usize = 2;
    pub const Z: usize = 3;
    pub const F_Y: usize = 4;
    pub const THETA_EN: usize = 5;
    pub const THETA_EX: usize = 6;
    pub const THETA_MAX: usize = 7;
    pub const S: usize = 8;
    pub const N: usize = 9;
    pub const COUNT: usize = 10;
}

/// Why the sinkage solve failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SinkageError {
    /// The wheel cannot carry the load at any entry angle up to the bracket's end.
    #[error(
        "no equilibrium sinkage: the wheel carries at most W = {max_load} N at θ_en = {max_entry_angle} rad (sinkage {max_sinkage} m), less than the load {load} N; lower the load, or the soil is too weak for this wheel"
    )]
    NoEquilibrium {
        load: f64,
        max_load: f64,
        max_entry_angle: f64,
        max_sinkage: f64,
    },
    /// The root finder did not reach the tolerance (a non-smooth or non-monotone W).
    #[error(
        "the sinkage solve did not converge for load {load} N: best θ_en = {theta_en} rad gives W = {w} N"
    )]
    NotConverged { load: f64, theta_en: f64, w: f64 },
    /// A point evaluated during the solve is outside the model's domain.
    #[error("{0}")]
    Domain(Invalid),
}

impl From<SinkageError> for Invalid {
    fn from(e: SinkageError) -> Invalid {
        match e {
            SinkageError::Domain(i) => i,
            SinkageError::NoEquilibrium { load, .. } | SinkageError::NotConverged { load, .. } => {
                Invalid::Domain {
                    key: "W",
                    value: load,
                    requirement: e.to_string(),
                }
            }
        }
    }
}

/// A solved entry angle and what it cost.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SinkageSolution {
    pub theta_en: f64,
    /// Plain evaluations of the wheel integrals used.
    pub evaluations: usize,
}

/// Relative tolerance on W reached by the sinkage solve.
pub const SINKAGE_RTOL: f64 = 1e-11;

/// The `wong-reece` model with its options and quadrature rule.
#[derive(Debug, Clone)]
pub struct WongReeceModel {
    pub options: WongReeceOptions,
    layout: Layout,
    rule: CubicRule,
}

fn dom(key: &'static str, value: f64, requirement: String) -> Invalid {
    Invalid::Domain {
        key,
        value,
        requirement,
    }
}

impl WongReeceModel {
    pub fn new(options: WongReeceOptions) -> WongReeceModel {
        let layout = layout(options.form, options.slip, options.sinkage);
        let rule = CubicRule::new(options.nodes.max(2));
        WongReeceModel {
            options,
            layout,
            rule,
        }
    }

    /// The canonical parameter vector for registry vector `x`.
    pub fn canonical<T: DualNum<Primitive = f64> + Copy>(&self, x: &[T]) -> [T; slot::COUNT] {
        let mut p = [T::zero(); slot::COUNT];
        for (v, &sl) in x.iter().zip(self.layout.slots) {
            p[sl] = *v;
        }
        p
    }

    /// Per-parameter domains and the constraints that do not depend on the entry angle.
    pub fn check_params(&self, x: &[f64]) -> Result<(), Invalid> {
        for (spec, &v) in self.layout.registry.specs.iter().zip(x) {
            if !spec.domain.contains_relaxed(v) {
                return Err(dom(
                    spec.key,
                    v,
                    format!("{} must be {}", spec.symbol, spec.domain),
                ));
            }
        }
        let p = self.canonical(x);
        if p[slot::KAPPA_EX] > 1.0 {
            return Err(dom(
                "kappa_ex",
                p[slot::KAPPA_EX],
                "the exit sinkage ratio κ must be in [0, 1]".into(),
            ));
        }
        if self.options.slip == SlipInput::Kinematic && p[slot::V] == 0.0 && p[slot::OMEGA] == 0.0 {
            return Err(dom(
                "omega",
                0.0,
                "v and ω cannot both be 0: the slip is undefined".into(),
            ));
        }
        let s = self.slip(&p);
        let n = p[slot::N0] + p[slot::N1] * s.abs();
        if n <= 0.0 {
            return Err(dom(
                "n1",
                p[slot::N1],
                format!("the sinkage exponent n = n0 + n1·|s| must be > 0, got {n}"),
            ));
        }
        let pre = self.pressure_modulus(&p);
        if pre <= 0.0 {
            let [k1, k2] = self.options.form.modulus_keys();
            return Err(dom(
                if p[slot::MOD2] == 0.0 { k2 } else { k1 },
                p[slot::MOD2],
                format!(
                    "the pressure modulus of the {} form must be > 0",
                    self.options.form.tag()
                ),
            ));
        }
        let tm = p[slot::A1] + p[slot::A2] * s;
        if tm >= 1.0 {
            return Err(dom(
                "a1",
                p[slot::A1],
                format!("θ_max/θ_en = a1 + a2·s = {tm} must be < 1"),
            ));
        }
        Ok(())
    }

    /// Constraints at a given entry angle.
    fn check_angles(&self, p: &[f64; slot::COUNT], t_en: f64) -> Result<(), Invalid> {
        if !(t_en > 0.0 && t_en <= FRAC_PI_2) {
            return Err(dom("theta_en", t_en, "θ_en must be in (0, π/2]".into()));
        }
        let s = self.slip(p);
        let t_ex = exit_angle(p[slot::KAPPA_EX], t_en);
        let t_max = (p[slot::A1] + p[slot::A2] * s) * t_en;
        if !(t_ex < t_max && t_max < t_en) {
            return Err(dom(
                "a1",
                p[slot::A1],
                format!(
                    "θ_max = (a1 + a2·s)·θ_en = {t_max} must lie in (θ_ex, θ_en) = ({t_ex}, {t_en})"
                ),
            ));
        }
        Ok(())
    }

    /// The slip ratio: the parameter, or Eq. 6 from v and ω (both branches).
    fn slip<T: DualNum<Primitive = f64> + Copy>(&self, p: &[T; slot::COUNT]) -> T {
        match self.options.slip {
            SlipInput::Ratio => p[slot::S],
            SlipInput::Kinematic => slip_from_speeds(p[slot::V], p[slot::OMEGA], p[slot::W_R]),
        }
    }

    /// The pressure prefactor without the (r/b)^n or r^n factor.
    fn pressure_modulus<T: DualNum<Primitive = f64> + Copy>(&self, p: &[T; slot::COUNT]) -> T {
        let b = p[slot::W_W];
        match self.options.form {
            SoilForm::Bekker => p[slot::MOD1] / b + p[slot::MOD2],
            SoilForm::Reece => {
                p[slot::C] * p[slot::MOD1] + p[slot::RHO] * p[slot::G] * b * p[slot::MOD2]
            }
            SoilForm::ReeceK => p[slot::MOD1] + p[slot::MOD2] * b,
        }
    }

    /// All outputs at entry angle `t_en`, generic over the scalar. Domains must have been
    /// checked on the real parts.
    pub fn forces<T: DualNum<Primitive = f64> + Copy>(
        &self,
        p: &[T; slot::COUNT],
        t_en: T,
    ) -> [T; out::COUNT] {
        let o = &self.options;
        let (r, b) = (p[slot::W_R], p[slot::W_W]);
        let h_g = p[slot::H_G];
        let rs = r + p[slot::LAMBDA_S] * h_g;
        let s = self.slip(p);
        let s_re = s.re();
        let abs_s = if s_re >= 0.0 { s } else { -s };
        let n = p[slot::N0] + p[slot::N1] * abs_s;
        let locked = s_re <= -1.0;
        // v_r = v/(rω): 1 − s when driving, 1/(1 + s) when braking (Eq. 6 inverted).
        let vr = if s_re >= 0.0 {
            T::one() - s
        } else if !locked {
            (T::one() + s).recip()
        } else {
            T::zero() // unused: locked wheel handled explicitly
        };
        let (c, phi, rho, g) = (p[slot::C], p[slot::PHI], p[slot::RHO], p[slot::G]);
        let (k_x, k_y) = (p[slot::K_X], p[slot::K_Y]);
        let beta = p[slot::BETA];
        let t_ex = exit_angle(p[slot::KAPPA_EX], t_en);
        let t_max = (p[slot::A1] + p[slot::A2] * s) * t_en;
        let ratio = match o.form {
            SoilForm::Bekker => r,
            _ => r / b,
        };
        let pre = self.pressure_modulus(p) * (ratio.ln() * n).exp();
        let (sin_en, cos_en) = t_en.sin_cos();
        let tan_phi = phi.tan();
        let d1 = t_en - t_max;
        let d2 = t_max - t_ex;
        // The lateral terms vanish at β = 0, but not their derivatives: with dual numbers
        // (any scalar wider than f64) they are computed at β = 0 too.
        let lateral = beta.re() != 0.0 || std::mem::size_of::<T>() > std::mem::size_of::<f64>();
        let side = lateral && o.sidewall != Sidewall::Off;
        let tan_beta = beta.tan();
        let beta_sign = if beta.re() > 0.0 { 1.0 } else { -1.0 };
        // Ishigami's sidewall coefficients, destructive angle X_c = π/4 − φ/2.
        let xc = -phi * 0.5 + FRAC_PI_4;
        let cot_xc = xc.tan().recip();
        let dd1 = cot_xc + (xc + phi).tan();
        let dd2 = cot_xc + cot_xc * cot_xc * tan_phi;
        let gamma = rho * g;

        let janosi = |j: T, k: T| -> T {
            if j.re() >= 0.0 {
                T::one() - (-j / k).exp()
            } else {
                (j / k).exp() - T::one()
            }
        };

        // [σcos, σsin, τcos, τsin, τ, τy, side] per region
        let mut a1 = [T::zero(); 7];
        let mut a2 = [T::zero(); 7];
        for (&u, &w) in self.rule.u.iter().zip(&self.rule.w) {
            let th1 = t_en - d1 * u;
            let th2 = t_ex + d2 * u;
            let (sn1, cs1) = th1.sin_cos();
            let (sn2, cs2) = th2.sin_cos();
            let base = cs1 - cos_en;
            let sigma = if base.re() > 0.0 {
                pre * (base.ln() * n).exp()
            } else {
                T::zero()
            };
            let tau_max = c + sigma * tan_phi;
            for (acc, th, sn, cs) in [(&mut a1, th1, sn1, cs1), (&mut a2, th2, sn2, cs2)] {
                let tau = if locked {
                    -tau_max
                } else {
                    let j = rs * ((t_en - th) - vr * (sin_en - sn));
                    tau_max * janosi(j, k_x)
                };
                acc[0] += sigma * cs * w;
                acc[1] += sigma * sn * w;
                acc[2] += tau * cs * w;
                acc[3] += tau * sn * w;
                acc[4] += tau * w;
                if lateral {
                    let tau_y = if locked {
                        tau_max * beta_sign
                    } else {
                        let jy = rs * vr * (t_en - th) * tan_beta;
                        tau_max * janosi(jy, k_y)
                    };
                    acc[5] += tau_y * w;
                }
                if side {
                    let h = r * (cs - cos_en);
                    let rb = dd1 * (c * h + dd2 * gamma * h * h * 0.5);
                    acc[6] += rb * (r - h * cs) * w;
                }
            }
        }
        let i = |k: usize| a1[k] * d1 + a2[k] * d2;
        let w_load = b * (r * i(0) + rs * i(3));
        let mut dp = b * (rs * i(2) - r * i(1));
        let mut torque = b * rs * rs * i(4);
        let mut f_y = b * rs * i(5);
        if side {
            let scale = match o.sidewall {
                Sidewall::SinBeta => beta.sin(),
                _ => T::from(beta_sign),
            };
            f_y += i(6) * scale;
        }
        if o.grouser_thrust {
            let kp = (phi * 0.5 + FRAC_PI_4).tan();
            let per = gamma * h_g * h_g * kp * kp * 0.5 + c * h_g * kp * 2.0;
            let chi = p[slot::N_G] * (t_en - t_ex) / (2.0 * PI);
            let fg = b * per * chi;
            dp += fg;
            torque += fg * rs;
        }
        let mut res = [T::zero(); out::COUNT];
        res[out::W] = w_load;
        res[out::DP] = dp;
        res[out::T] = torque;
        res[out::Z] = r * (T::one() - cos_en);
        res[out::F_Y] = f_y;
        res[out::THETA_EN] = t_en;
        res[out::THETA_EX] = t_ex;
        res[out::THETA_MAX] = t_max;
        res[out::S] = s;
        res[out::N] = n;
        res
    }

    /// W at entry angle `t_en` (plain), with the angle constraints checked.
    fn load_at(&self, p: &[f64; slot::COUNT], t_en: f64) -> Result<f64, Invalid> {
        self.check_angles(p, t_en)?;
        Ok(self.forces(p, t_en)[out::W])
    }

    /// Solve W(θ_en) = p[LOAD] for the entry angle: Brent's method on
    /// ψ(ln θ_en) = ln(W/load) (linearly extended below W/load = 1e-3), bracketed by a
    /// power-law first guess and the largest entry angle allowed.
    pub fn solve_entry_angle(
        &self,
        p: &[f64; slot::COUNT],
    ) -> Result<SinkageSolution, SinkageError> {
        let load = p[slot::LOAD];
        let hi = self.options.max_entry_angle.min(FRAC_PI_2);
        let mut evals = 0usize;
        let mut eval = |t: f64| -> Result<f64, SinkageError> {
            evals += 1;
            self.load_at(p, t).map_err(SinkageError::Domain)
        };
        let psi = |w: f64| -> f64 {
            let q = w / load;
            const EPS: f64 = 1e-3;
            if q >= EPS {
                q.ln()
            } else {
                EPS.ln() + (q - EPS) / EPS
            }
        };
        let w_hi = eval(hi)?;
        if w_hi < load {
            return Err(SinkageError::NoEquilibrium {
                load,
                max_load: w_hi,
                max_entry_angle: hi,
                max_sinkage: p[slot::W_R] * (1.0 - hi.cos()),
            });
        }
        if w_hi == load {
            return Ok(SinkageSolution {
                theta_en: hi,
                evaluations: evals,
            });
        }
        // Power-law guess W ∝ θ^(2n+1).
        let n = p[slot::N0] + p[slot::N1] * self.slip(p).abs();
        let expo = 2.0 * n + 1.0;
        let mut ub = hi.ln();
        let mut fub = psi(w_hi);
        let mut t0 = hi * (load / w_hi).powf(1.0 / expo);
        let lb;
        let flb;
        let mut tries = 0;
        loop {
            t0 = t0.clamp(1e-9 * hi, hi * (1.0 - 1e-12));
            let w0 = eval(t0)?;
            let f0 = psi(w0);
            if f0 == 0.0 {
                return Ok(SinkageSolution {
                    theta_en: t0,
                    evaluations: evals,
                });
            }
            if f0 < 0.0 {
                lb = t0.ln();
                flb = f0;
                break;
            }
            // Above the load: this is a better upper end; step down.
            ub = t0.ln();
            fub = f0;
            tries += 1;
            t0 *= if w0 > 0.0 {
                (load / w0).powf(1.0 / expo) * 0.9
            } else {
                0.5
            };
            if tries > 60 {
                return Err(SinkageError::NotConverged {
                    load,
                    theta_en: t0,
                    w: w0,
                });
            }
        }
        let mut f = |u: f64| -> Result<f64, SinkageError> { Ok(psi(eval(u.exp())?)) };
        let u = brent(&mut f, lb, ub, flb, fub, 1e-14, SINKAGE_RTOL * 0.1, 100)?;
        let theta = u.exp();
        let w = self.load_at(p, theta).map_err(SinkageError::Domain)?;
        evals += 1;
        if ((w - load) / load).abs() > SINKAGE_RTOL {
            return Err(SinkageError::NotConverged {
                load,
                theta_en: theta,
                w,
            });
        }
        Ok(SinkageSolution {
            theta_en: theta,
            evaluations: evals,
        })
    }

    /// The entry angle for registry vector `x`: given, or solved from the load.
    fn entry_angle(&self, p: &[f64; slot::COUNT]) -> Result<f64, Invalid> {
        match self.options.sinkage {
            SinkageInput::EntryAngle => Ok(p[slot::THETA_EN]),
            SinkageInput::Load => Ok(self.solve_entry_angle(p)?.theta_en),
        }
    }

    /// Evaluate and also return the number of plain wheel evaluations used (1 with the entry
    /// angle given; the solve's count plus the final evaluation with a load given).
    pub fn evaluate_counted(&self, x: &[f64], res: &mut [f64]) -> Result<usize, Invalid> {
        self.check_params(x)?;
        let p = self.canonical(x);
        let (t, n) = match self.options.sinkage {
            SinkageInput::EntryAngle => {
                self.check_angles(&p, p[slot::THETA_EN])?;
                (p[slot::THETA_EN], 0)
            }
            SinkageInput::Load => {
                let sol = self.solve_entry_angle(&p)?;
                (sol.theta_en, sol.evaluations)
            }
        };
        let o = self.forces(&p, t);
        res[..out::COUNT].copy_from_slice(&o);
        check_finite(&OUTPUTS, res)?;
        Ok(n + 1)
    }
}

/// θ_ex = −acos(1 − κ(1 − cos θ_en)); exactly 0 for κ = 0 (where the acos has an infinite
/// derivative in κ).
fn exit_angle<T: DualNum<Primitive = f64> + Copy>(kappa: T, t_en: T) -> T {
    if kappa.re() == 0.0 {
        T::zero()
    } else {
        -(T::one() - kappa * (T::one() - t_en.cos())).acos()
    }
}

/// Eq. 6: s = 1 − v/(rω) if v < rω (driving), s = rω/v − 1 if v > rω (braking), 0 if equal.
pub fn slip_from_speeds<T: DualNum<Primitive = f64> + Copy>(v: T, omega: T, r: T) -> T {
    let rw = r * omega;
    if v.re() < rw.re() {
        T::one() - v / rw
    } else if v.re() > rw.re() {
        rw / v - T::one()
    } else {
        T::zero()
    }
}

/// Brent's bracketed root finder (Brent 1973, in the zbrent arrangement): `fa`, `fb` are
/// f(a), f(b) with opposite signs. Stops when |f| ≤ `ftol` or the bracket is below `xtol`.
#[allow(clippy::too_many_arguments)]
pub fn brent<E>(
    f: &mut dyn FnMut(f64) -> Result<f64, E>,
    a: f64,
    b: f64,
    fa: f64,
    fb: f64,
    xtol: f64,
    ftol: f64,
    max_iter: usize,
) -> Result<f64, E> {
    let (mut a, mut b, mut fa, mut fb) = (a, b, fa, fb);
    debug_assert!(fa * fb <= 0.0, "brent needs a bracket");
    let (mut c, mut fc) = (b, fb);
    let mut d = b - a;
    let mut e = d;
    for _ in 0..max_iter {
        if (fb > 0.0 && fc > 0.0) || (fb < 0.0 && fc < 0.0) {
            c = a;
            fc = fa;
            d = b - a;
            e = d;
        }
        if fc.abs() < fb.abs() {
            a = b;
            b = c;
            c = a;
            fa = fb;
            fb = fc;
            fc = fa;
        }
        let tol1 = 2.0 * f64::EPSILON * b.abs() + 0.5 * xtol;
        let xm = 0.5 * (c - b);
        if xm.abs() <= tol1 || fb.abs() <= ftol {
            return Ok(b);
        }
        if e.abs() >= tol1 && fa.abs() > fb.abs() {
            let s = fb / fa;
            let (mut p, mut q);
            if a == c {
                p = 2.0 * xm * s;
                q = 1.0 - s;
            } else {
                let qq = fa / fc;
                let r = fb / fc;
                p = s * (2.0 * xm * qq * (qq - r) - (b - a) * (r - 1.0));
                q = (qq - 1.0) * (r - 1.0) * (s - 1.0);
            }
            if p > 0.0 {
                q = -q;
            }
            p = p.abs();
            let min1 = 3.0 * xm * q - (tol1 * q).abs();
            let min2 = (e * q).abs();
            if 2.0 * p < min1.min(min2) {
                e = d;
                d = p / q;
            } else {
                d = xm;
                e = d;
            }
        } else {
            d = xm;
            e = d;
        }
        a = b;
        fa = fb;
        b += if d.abs() > tol1 { d } else { tol1.copysign(xm) };
        fb = f(b)?;
    }
    Ok(b)
}

impl Model for WongReeceModel {
    fn name(&self) -> &'static str {
        "wong-reece"
    }

    fn registry(&self) -> Registry {
        self.layout.registry
    }

    fn outputs(&self) -> &'static [OutputSpec] {
        &OUTPUTS
    }

    fn evaluate(&self, x: &[f64], res: &mut [f64]) -> Result<(), Invalid> {
        self.evaluate_counted(x, res).map(|_| ())
    }

    fn derivative(&self, x: &[f64], k: usize, res: &mut [f64]) -> Option<Result<(), Invalid>> {
        Some(self.derivative_inner(x, k, res))
    }

    fn smoothness(&self, x: &[f64], k: usize) -> Smoothness {
        let Some(&sl) = self.layout.slots.get(k) else {
            return Smoothness::Smooth;
        };
        let p = self.canonical(x);
        let s = self.slip(&p);
        let slip_param = matches!(sl, slot::S | slot::V | slot::OMEGA);
        if slip_param && s == 0.0 {
            return Smoothness::Kink(
                "|s| in n = n0 + n1·|s| and the two branches of Eq. 6 meet at s = 0",
            );
        }
        if slip_param && s <= -1.0 {
            return Smoothness::Kink("s = −1 is the locked wheel, the end of the braking branch");
        }
        if sl == slot::KAPPA_EX && p[slot::KAPPA_EX] == 0.0 {
            return Smoothness::Kink(
                "θ_ex = −acos(1 − κ(1 − cos θ_en)) has an infinite derivative at κ = 0",
            );
        }
        if sl == slot::BETA && p[slot::BETA] == 0.0 {
            return match self.options.sidewall {
                Sidewall::Ishigami => Smoothness::Kink(
                    "the sidewall term switches on at β ≠ 0 (Ishigami): F_y jumps at β = 0",
                ),
                _ => Smoothness::Kink(
                    "the lateral shear sgn(j_y)(1 − e^(−|j_y|/k_y)) has a kink in β at β = 0 for F_y's derivative in other outputs",
                ),
            };
        }
        Smoothness::Smooth
    }

    fn describe_options(&self) -> String {
        let o = &self.options;
        format!(
            "form={} slip={:?} sinkage={:?} grouser_thrust={} sidewall={:?} nodes={} max_entry_angle={}",
            o.form.tag(),
            o.slip,
            o.sinkage,
            o.grouser_thrust,
            o.sidewall,
            o.nodes,
            o.max_entry_angle
        )
    }

    fn options(&self) -> Vec<(&'static str, String)> {
        let o = &self.options;
        vec![
            ("form", o.form.tag().to_string()),
            ("slip", format!("{:?}", o.slip)),
            ("sinkage", format!("{:?}", o.sinkage)),
            ("grouser_thrust", o.grouser_thrust.to_string()),
            ("sidewall", format!("{:?}", o.sidewall)),
            ("nodes", o.nodes.to_string()),
            ("max_entry_angle", o.max_entry_angle.to_string()),
        ]
    }
}

impl WongReeceModel {
    fn derivative_inner(&self, x: &[f64], k: usize, res: &mut [f64]) -> Result<(), Invalid> {
        self.check_params(x)?;
        let p = self.canonical(x);
        let t = self.entry_angle(&p)?;
        self.check_angles(&p, t)?;
        let mut seed = [Dual64::from(0.0); slot::COUNT];
        for (i, v) in p.iter().enumerate() {
            seed[i] = Dual64::from(*v);
        }
        let sl = self.layout.slots[k];
        seed[sl].eps = 1.0;
        match self.options.sinkage {
            SinkageInput::EntryAngle => {
                let o = self.forces(&seed, seed[slot::THETA_EN]);
                for (r, d) in res.iter_mut().zip(&o) {
                    *r = d.eps;
                }
            }
            SinkageInput::Load => {
                // ∂/∂p at fixed θ_en, and ∂/∂θ_en; dθ/dp from W(θ(p), p) = load.
                let dp = self.forces(&seed, Dual64::from(t));
                let plain: [Dual64; slot::COUNT] = std::array::from_fn(|i| Dual64::from(p[i]));
                let dt = self.forces(&plain, Dual64::new(t, 1.0));
                let dw_dt = dt[out::W].eps;
                if dw_dt == 0.0 || !dw_dt.is_finite() {
                    return Err(Invalid::NonFinite {
                        output: "theta_en",
                        value: dw_dt,
                    });
                }
                let dload = if sl == slot::LOAD { 1.0 } else { 0.0 };
                let dtheta = (dload - dp[out::W].eps) / dw_dt;
                for (j, r) in res.iter_mut().enumerate().take(out::COUNT) {
                    *r = dp[j].eps + dt[j].eps * dtheta;
                }
            }
        }
        check_finite(&OUTPUTS, res)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Ishigami 2007's regolith simulant and wheel, Bekker form, load given.
    pub(crate) fn ishigami(s: f64) -> (WongReeceModel, Vec<f64>) {
        let m = WongReeceModel::new(WongReeceOptions {
            form: SoilForm::Bekker,
            ..Default::default()
        });
        let reg = m.registry();
        let mut x = vec![0.0; reg.len()];
        for (k, v) in [
            ("w_r", 0.09),
            ("w_w", 0.11),
            ("h_g", 0.0),
            ("n_g", 0.0),
            ("lambda_s", 0.0),
            ("s", s),
            ("beta", 0.0),
            ("W", 64.68),
            ("k_c", 1.37e3),
            ("k_phi", 8.14e5),
            ("n0", 1.0),
            ("n1", 0.0),
            ("c", 800.0),
            ("phi", 37.2f64.to_radians()),
            ("rho", 1600.0),
            ("g", 9.81),
            ("k_x", 0.036),
            ("k_y", 0.013),
            ("a1", 0.4),
            ("a2", 0.15),
            ("kappa_ex", 0.9),
        ] {
            x[reg.index(k).unwrap_or_else(|| panic!("{k}"))] = v;
        }
        (m, x)
    }

    #[test]
    fn wong_brent_finds_roots() {
        let mut n = 0;
        let mut f = |x: f64| -> Result<f64, ()> {
            n += 1;
            Ok(x * x * x - 2.0)
        };
        let r = brent(&mut f, 0.0, 2.0, -2.0, 6.0, 1e-15, 0.0, 100).unwrap();
        assert!((r - 2f64.cbrt()).abs() < 1e-14, "{r}");
        assert!(n < 40, "{n} evaluations");
    }

    #[test]
    fn wong_solve_hits_load() {
        for s in [0.0, 0.3, 0.9, -0.4] {
            let (m, x) = ishigami(s);
            let mut o = vec![0.0; out::COUNT];
            let evals = m.evaluate_counted(&x, &mut o).unwrap();
            assert!(
                ((o[out::W] - 64.68) / 64.68).abs() < 1e-9,
                "s={s}: W={}",
                o[out::W]
            );
            assert!(evals <= 20, "s={s}: {evals} evaluations");
        }
    }

    #[test]
    fn wong_quadrature_converges() {
        for s in [0.0, 0.5, 0.9, -0.5] {
            let (m, x) = ishigami(s);
            let mut a = vec![0.0; out::COUNT];
            m.evaluate(&x, &mut a).unwrap();
            let fine = WongReeceModel::new(WongReeceOptions {
                nodes: 400,
                ..m.options.clone()
            });
            let mut b = vec![0.0; out::COUNT];
            fine.evaluate(&x, &mut b).unwrap();
            for k in [out::DP, out::T, out::Z] {
                let rel = ((a[k] - b[k]) / b[k]).abs();
                assert!(
                    rel < 1e-9,
                    "s={s} output {k}: {} vs {} ({rel:e})",
                    a[k],
                    b[k]
                );
            }
        }
    }

    #[test]
    fn wong_ad_matches_central_differences() {
        for s in [0.3, -0.3] {
            let (m, mut x) = ishigami(s);
            for (key, v) in [
                ("beta", 0.1),
                ("h_g", 0.005),
                ("lambda_s", 0.7),
                ("n1", 0.2),
            ] {
                x[m.registry().index(key).unwrap()] = v;
            }
            let mut d = vec![0.0; out::COUNT];
            for k in 0..x.len() {
                if m.registry().specs[k].key == "n_g" {
                    continue;
                }
                m.derivative(&x, k, &mut d).unwrap().unwrap();
                let h = 1e-6 * x[k].abs().max(1e-3);
                let (mut xp, mut xm) = (x.clone(), x.clone());
                xp[k] += h;
                xm[k] -= h;
                let (mut op, mut om) = (vec![0.0; out::COUNT], vec![0.0; out::COUNT]);
                m.evaluate(&xp, &mut op).unwrap();
                m.evaluate(&xm, &mut om).unwrap();
                for j in [out::DP, out::T, out::Z, out::F_Y] {
                    let fd = (op[j] - om[j]) / (2.0 * h);
                    let scale = fd.abs().max(d[j].abs()).max(1e-8);
                    assert!(
                        (fd - d[j]).abs() / scale < 2e-5,
                        "s={s} d{}/d{}: AD {} FD {fd}",
                        OUTPUTS[j].key,
                        m.registry().specs[k].key,
                        d[j]
                    );
                }
            }
        }
    }
}
