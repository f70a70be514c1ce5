//! The `paper-2023` model: Hopkins & Zhu's wheel–soil forces (Reece–Wong normal stress,
//! Janosi–Hanamoto shear, Wong grouser force; Eqs. 3–15) summed over the wheels and
//! propagated by Newton's second law (Eq. 1) from rest to p(T), v(T).
//!
//! The default options are the literal reading of the printed equations. Every choice the
//! paper leaves open is a named option (see `PaperOptions` and `docs/model-paper.md`):
//! the alternatives are those `docs/paper-notes.md` derives from the
//! paper's own tables.
//!
//! One generic implementation serves both plain `f64` evaluation (the fast path) and
//! forward-mode automatic differentiation (`num_dual::Dual64`), so the derivatives are
//! exact derivatives of exactly the function that is evaluated.
//!
//! ## Quadrature
//! Both σ regions are integrated with the substitution θ = θ_en − (θ_en − θ_max)·t³
//! (region 1) and θ = θ_ex + (θ_max − θ_ex)·t³ (region 2) and Gauss–Legendre in t. With it
//! the endpoint behaviour (cos θ − cos θ_en)^n becomes t^(3n+2), and — because Eq. 4's
//! second branch maps θ_ex..θ_max linearly onto θ_en..θ_max — σ at the k-th node of
//! region 2 *equals* σ at the k-th node of region 1. One ln and one exp per node serve both
//! regions, and the same σ values feed the shear integrals (Eqs. 8–10).
//!
//! ## Rounding
//! The node angles enter only through a = d1·u and b = d2·u (θ1 = θ_en − a, θ2 = θ_ex + b).
//! The differences the integrands need are formed from sin a and vers a = 1 − cos a
//! (= sin²a/(1 + cos a)), not by subtracting nearly equal cosines and sines:
//! cos θ1 − cos θ_en = sin θ_en·sin a − cos θ_en·vers a,
//! sin θ_en − sin θ1 = sin θ_en·vers a + cos θ_en·sin a,
//! sin θ_en − sin θ2 = (sin θ_en − sin θ_ex) + sin θ_ex·vers b − cos θ_ex·sin b.
//! Subtracting the cosines directly loses ~|log10(cos θ − cos θ_en)| digits at the nodes
//! near θ_en. Likewise 1 − e^(−j/k) is −expm1(−j/k): near s = 0 the printed Eq. 11 makes
//! j second-order small, and 1 − exp(·) then lost up to 1e-10 relative in F_τx.
//!
//! ## Fast path
//! `evaluate` uses a separate `f64` path (module `fast`) with the same arrangement,
//! polynomial kernels (`model::simd`) and SIMD lanes; a test checks that it agrees with
//! this generic path (the one AD differentiates) to 1e-12 relative.

use super::quadrature::CubicRule;
use super::simd;
use super::{Invalid, Model, OutputSpec, Smoothness, check_finite, seed_duals};
use crate::params::Registry;
use crate::params::paper::{REGISTRY, idx};
use num_dual::{Dual64, DualNum};
use std::f64::consts::{FRAC_PI_4, PI};

/// How the normal and grouser forces enter the x direction (docs/paper-notes.md: "Direction of forces").
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Projection {
    /// As printed: F_n and F_g are added to x without projection.
    None,
    /// Projected onto x by sin θ_max (reproduces the paper's large dp/da1).
    SinThetaMax,
}

/// The slip factor in the shear displacement, Eq. 11.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ShearDisplacement {
    /// As printed: j = w_r(θ_en − θ − (1 − s)(sin θ_en − sin θ)) for s ≥ 0,
    /// j = w_r(θ_en − θ − (sin θ_en − sin θ)/(1 + s)) for s < 0.
    Printed,
    /// The slip factor s instead of (1 − s): j = w_r(θ_en − θ − s(sin θ_en − sin θ)) for
    /// every s (docs/paper-notes.md: reproduces the paper's sign of dp/ds and Fig. 6's caption).
    SlipFactor,
}

/// How many grousers are in contact, Eq. 15.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GrouserCount {
    /// As printed: χ = ceil((|θ_en| + |θ_ex|)·n_g / 2π), a step function of n_g.
    Ceil,
    /// Fractional contact χ = (|θ_en| + |θ_ex|)·n_g / 2π: grousers in partial contact
    /// count by their share, the smooth model the paper's Limitations section asks for.
    Fractional,
}

/// Per-term force weights (default 1), for calibration against the paper's tables.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Weights {
    pub normal: f64,
    pub shear: f64,
    pub grouser: f64,
}

impl Default for Weights {
    fn default() -> Self {
        Weights {
            normal: 1.0,
            shear: 1.0,
            grouser: 1.0,
        }
    }
}

/// Every open choice of the paper's model, with the literal reading as default.
#[derive(Debug, Clone, PartialEq)]
pub struct PaperOptions {
    pub projection: Projection,
    pub shear_displacement: ShearDisplacement,
    /// Keep the cohesion term 2·c·h_g·√K_p' of Eq. 14 (printed: yes).
    pub grouser_cohesion: bool,
    pub grouser_count: GrouserCount,
    /// Number of identical wheels summed in Eq. 2 (the paper does not state it; the literal
    /// reading in docs/paper-notes.md uses 1).
    pub wheels: u32,
    /// Net x force per wheel = P·w_n·F_n − w_τ·F_τx + P·w_g·F_g, P from `projection`; the
    /// longitudinal shear opposes motion (docs/paper-notes.md, Fig. 6's caption).
    pub weights: Weights,
    /// Propagation time T in s (the paper: 1 s).
    pub time: f64,
    /// Gauss–Legendre nodes per σ region.
    pub nodes: usize,
    /// Grouser–soil angle β_g in Eq. 14, rad (the paper's numbers fit β_g = 0).
    pub grouser_angle: f64,
}

/// Default node count: within 2e-8 relative of a converged reference over the domain
/// tested in `tests` (see `quadrature_converges`).
pub const DEFAULT_NODES: usize = 10;

impl Default for PaperOptions {
    fn default() -> Self {
        PaperOptions {
            projection: Projection::None,
            shear_displacement: ShearDisplacement::Printed,
            grouser_cohesion: true,
            grouser_count: GrouserCount::Ceil,
            wheels: 1,
            weights: Weights::default(),
            time: 1.0,
            nodes: DEFAULT_NODES,
            grouser_angle: 0.0,
        }
    }
}

impl PaperOptions {
    /// The literal reading of Eqs. 1–15 (the default).
    pub fn literal() -> Self {
        Self::default()
    }

    /// The interpretation docs/paper-notes.md finds best supported by the paper's tables: projection by
    /// sin θ_max, slip factor s in Eq. 11, no grouser cohesion term. Weights stay 1 here;
    /// `analysis::reproduction` calibrates them.
    pub fn best_supported() -> Self {
        PaperOptions {
            projection: Projection::SinThetaMax,
            shear_displacement: ShearDisplacement::SlipFactor,
            grouser_cohesion: false,
            ..Self::default()
        }
    }
}

/// Outputs of `paper-2023`, in order.
pub static OUTPUTS: [OutputSpec; 14] = [
    OutputSpec {
        key: "p",
        unit: "m",
        description: "position along x at time T, from rest",
    },
    OutputSpec {
        key: "v",
        unit: "m/s",
        description: "velocity along x at time T, from rest",
    },
    OutputSpec {
        key: "F_n",
        unit: "N",
        description: "normal force per wheel (Eq. 3)",
    },
    OutputSpec {
        key: "F_tx",
        unit: "N",
        description: "longitudinal shear force per wheel (Eq. 8, α = x)",
    },
    OutputSpec {
        key: "F_ty",
        unit: "N",
        description: "lateral shear force per wheel (Eq. 8, α = y)",
    },
    OutputSpec {
        key: "F_g",
        unit: "N",
        description: "grouser force per wheel (Eqs. 13–15)",
    },
    OutputSpec {
        key: "F_n_total",
        unit: "N",
        description: "normal force summed over the wheels",
    },
    OutputSpec {
        key: "F_tx_total",
        unit: "N",
        description: "longitudinal shear force summed over the wheels",
    },
    OutputSpec {
        key: "F_ty_total",
        unit: "N",
        description: "lateral shear force summed over the wheels",
    },
    OutputSpec {
        key: "F_g_total",
        unit: "N",
        description: "grouser force summed over the wheels",
    },
    OutputSpec {
        key: "F_x",
        unit: "N",
        description: "net x force on the rover (weighted, projected, all wheels)",
    },
    OutputSpec {
        key: "theta_max",
        unit: "rad",
        description: "angle of maximum normal stress (Eq. 7)",
    },
    OutputSpec {
        key: "n",
        unit: "1",
        description: "sinkage exponent (Eq. 5)",
    },
    OutputSpec {
        key: "chi",
        unit: "1",
        description: "grousers in contact (Eq. 15)",
    },
];

/// Output positions.
pub mod out {
    pub const P: usize = 0;
    pub const V: usize = 1;
    pub const F_N: usize = 2;
    pub const F_TX: usize = 3;
    pub const F_TY: usize = 4;
    pub const F_G: usize = 5;
    pub const F_X: usize = 10;
    pub const THETA_MAX: usize = 11;
    pub const N: usize = 12;
    pub const CHI: usize = 13;
}

/// The four per-wheel force components before projection and weighting.
#[derive(Debug, Clone, Copy, Default)]
pub struct WheelForces<T> {
    pub normal: T,
    pub shear_x: T,
    pub shear_y: T,
    pub grouser: T,
    pub theta_max: T,
    pub n: T,
    pub chi: T,
}

/// The paper's model with its options and a precomputed quadrature rule.
#[derive(Debug, Clone)]
pub struct PaperModel {
    pub options: PaperOptions,
    rule: CubicRule,
    /// The registry's per-parameter domains as closed intervals, for a quick check.
    bounds: fast::Bounds,
}

impl PaperModel {
    pub fn new(options: PaperOptions) -> PaperModel {
        let rule = CubicRule::new(options.nodes.max(1));
        let bounds = fast::Bounds::new(&REGISTRY);
        PaperModel {
            options,
            rule,
            bounds,
        }
    }

    /// Check the model's domain, parameter by parameter and the combined constraints.
    pub fn check_domain(&self, x: &[f64]) -> Result<(), Invalid> {
        // The per-parameter check by `Domain::contains_relaxed`, skipped when the
        // equivalent interval test passes (a test checks the two agree).
        if !self.bounds.contains(x) {
            for (spec, &v) in REGISTRY.specs.iter().zip(x) {
                if !spec.domain.contains_relaxed(v) {
                    return Err(Invalid::Domain {
                        key: spec.key,
                        value: v,
                        requirement: format!("{} must be {}", spec.symbol, spec.domain),
                    });
                }
            }
        }
        let s = x[idx::S];
        let n = x[idx::N0] + x[idx::N1] * s.abs();
        if n <= 0.0 {
            return Err(Invalid::Domain {
                key: "n1",
                value: x[idx::N1],
                requirement: format!("the sinkage exponent n = n0 + n1·|s| must be > 0, got {n}"),
            });
        }
        let (ten, tex) = (x[idx::THETA_EN], x[idx::THETA_EX]);
        if tex >= ten {
            return Err(Invalid::Domain {
                key: "theta_ex",
                value: tex,
                requirement: format!("θ_ex must be < θ_en = {ten}"),
            });
        }
        let tmax = (x[idx::A1] + x[idx::A2] * s) * ten;
        if !(tex < tmax && tmax < ten) {
            return Err(Invalid::Domain {
                key: "a1",
                value: x[idx::A1],
                requirement: format!(
                    "θ_max = (a1 + a2·s)·θ_en = {tmax} must lie in (θ_ex, θ_en) = ({tex}, {ten})"
                ),
            });
        }
        if tmax <= -ten {
            return Err(Invalid::Domain {
                key: "a1",
                value: x[idx::A1],
                requirement: format!("θ_max = {tmax} must be > −θ_en so that cos θ ≥ cos θ_en"),
            });
        }
        let pressure =
            x[idx::C] * x[idx::K_C] + x[idx::RHO] * x[idx::G] * x[idx::W_W] * x[idx::K_P];
        if pressure <= 0.0 {
            return Err(Invalid::Domain {
                key: "K_p",
                value: x[idx::K_P],
                requirement: "c·K_c + ρ·g·w_w·K_p must be > 0".into(),
            });
        }
        Ok(())
    }

    /// Per-wheel forces (Eqs. 3–15), generic over the scalar so that duals give exact
    /// derivatives. The domain must have been checked on the real parts.
    pub fn wheel_forces<T: DualNum<Primitive = f64> + Copy>(&self, x: &[T]) -> WheelForces<T> {
        let o = &self.options;
        let (w_w, h_g, w_r, n_g) = (x[idx::W_W], x[idx::H_G], x[idx::W_R], x[idx::N_G]);
        let (t_en, k_x, a1, phi) = (x[idx::THETA_EN], x[idx::K_X], x[idx::A1], x[idx::PHI]);
        let (t_ex, s, a2, g) = (x[idx::THETA_EX], x[idx::S], x[idx::A2], x[idx::G]);
        let (q, c, rho, k_p) = (x[idx::Q], x[idx::C], x[idx::RHO], x[idx::K_P]);
        let (k_c, beta, k_y) = (x[idx::K_C], x[idx::BETA], x[idx::K_Y]);
        let (n0, n1) = (x[idx::N0], x[idx::N1]);

        let s_re = s.re();
        let n = n0 + n1 * s.abs(); // Eq. 5
        let t_max = (a1 + a2 * s) * t_en; // Eq. 7
        let k = (c * k_c + rho * g * w_w * k_p) * ((w_r / w_w).ln() * n).exp(); // Eq. 4 prefactor
        let (sin_en, cos_en) = t_en.sin_cos();
        let (sin_ex, cos_ex) = t_ex.sin_cos();
        let d1 = t_en - t_max;
        let d2 = t_max - t_ex;
        let span = t_en - t_ex;
        let dsin = sin_en - sin_ex;
        let tan_phi = phi.tan();
        // Eq. 11 slip factor f (j = w_r(θ_en − θ − f·(sin θ_en − sin θ)))
        let f = match (o.shear_displacement, s_re >= 0.0) {
            (ShearDisplacement::Printed, true) => T::one() - s,
            (ShearDisplacement::Printed, false) => (T::one() + s).recip(),
            (ShearDisplacement::SlipFactor, _) => s,
        };
        // Eq. 12 factor
        let fy = if s_re >= 0.0 {
            T::one() - s
        } else {
            (T::one() + s).recip()
        };
        let tan_beta = beta.tan();
        // The lateral terms vanish at β = 0, but not their derivatives: with dual numbers
        // (any scalar wider than f64) they are computed at β = 0 too.
        let lateral = beta.re() != 0.0 || std::mem::size_of::<T>() > std::mem::size_of::<f64>();
        let inv_kx = k_x.recip();
        let inv_ky = k_y.recip();

        let mut sum_sigma = T::zero();
        let mut sum_tx1 = T::zero();
        let mut sum_tx2 = T::zero();
        let mut sum_ty1 = T::zero();
        let mut sum_ty2 = T::zero();
        for (&u, &w) in self.rule.u.iter().zip(&self.rule.w) {
            // region 1: θ1 = θ_en − a, a = d1·u; region 2: θ2 = θ_ex + b, b = d2·u, same σ
            // (see module docs). With vers = 1 − cos = sin²/(1 + cos), the differences
            // cos θ1 − cos θ_en, sin θ_en − sin θ1 and sin θ_en − sin θ2 are formed
            // without cancellation (see "Rounding" in the module docs).
            let a = d1 * u;
            let b = d2 * u;
            let (sa, ca) = a.sin_cos();
            let (sb, cb) = b.sin_cos();
            let va = sa * sa / (ca + 1.0);
            let vb = sb * sb / (cb + 1.0);
            let base = sin_en * sa - cos_en * va; // cos θ1 − cos θ_en
            let sigma = if base.re() > 0.0 {
                k * (base.ln() * n).exp()
            } else {
                T::zero()
            };
            let tau_max = c + sigma * tan_phi; // Eq. 10
            let ds1 = sin_en * va + cos_en * sa; // sin θ_en − sin θ1
            let ds2 = dsin + sin_ex * vb - cos_ex * sb; // sin θ_en − sin θ2
            let back = span - b; // θ_en − θ2
            let j1 = w_r * (a - f * ds1);
            let j2 = w_r * (back - f * ds2);
            sum_sigma += sigma * w;
            // Eq. 9: τ = τ_max·(1 − e^(−j/k)), 1 − e^(−x) = −expm1(−x)
            sum_tx1 -= tau_max * (-j1 * inv_kx).exp_m1() * w;
            sum_tx2 -= tau_max * (-j2 * inv_kx).exp_m1() * w;
            if lateral {
                let jy1 = w_r * fy * a * tan_beta;
                let jy2 = w_r * fy * back * tan_beta;
                sum_ty1 -= tau_max * (-jy1 * inv_ky).exp_m1() * w;
                sum_ty2 -= tau_max * (-jy2 * inv_ky).exp_m1() * w;
            }
        }
        let area = w_w * w_r;
        let normal = area * (d1 + d2) * sum_sigma; // Eq. 3
        let shear_x = area * (d1 * sum_tx1 + d2 * sum_tx2); // Eq. 8
        let shear_y = area * (d1 * sum_ty1 + d2 * sum_ty2);

        // Eqs. 13–15: Wong's grouser force; h_b = h_g (docs/paper-notes.md), β_g an option.
        let kp = (phi * 0.5 + FRAC_PI_4).tan();
        let kp2 = kp * kp;
        let mut per = rho * g * h_g * h_g * kp2 * (0.5 * o.grouser_angle.cos()) + q * h_g * kp2;
        if o.grouser_cohesion {
            per += c * h_g * kp * 2.0;
        }
        let contact = (t_en.abs() + t_ex.abs()) * n_g / (2.0 * PI);
        let chi = match o.grouser_count {
            GrouserCount::Ceil => T::from(contact.re().ceil()),
            GrouserCount::Fractional => contact,
        };
        WheelForces {
            normal,
            shear_x,
            shear_y,
            grouser: w_w * per * chi,
            theta_max: t_max,
            n,
            chi,
        }
    }

    /// All outputs, generic over the scalar.
    fn outputs_generic<T: DualNum<Primitive = f64> + Copy>(&self, x: &[T], out: &mut [T], t: f64) {
        let wf = self.wheel_forces(x);
        let proj = match self.options.projection {
            Projection::None => T::one(),
            Projection::SinThetaMax => wf.theta_max.sin(),
        };
        self.combine(x, &wf, proj, out, t);
    }

    /// Eqs. 1–2 from the per-wheel forces: projection `proj`, weights, wheels, p and v.
    #[inline(always)]
    fn combine<T: DualNum<Primitive = f64> + Copy>(
        &self,
        x: &[T],
        wf: &WheelForces<T>,
        proj: T,
        out: &mut [T],
        t: f64,
    ) {
        let o = &self.options;
        let wheels = f64::from(o.wheels);
        let per_wheel_x = proj * (wf.normal * o.weights.normal + wf.grouser * o.weights.grouser)
            - wf.shear_x * o.weights.shear;
        let f_x = per_wheel_x * wheels;
        let m = x[idx::M];
        out[out::P] = f_x * (0.5 * t * t) / m; // Eq. 1 with constant force, from rest
        out[out::V] = f_x * t / m;
        out[out::F_N] = wf.normal;
        out[out::F_TX] = wf.shear_x;
        out[out::F_TY] = wf.shear_y;
        out[out::F_G] = wf.grouser;
        out[6] = wf.normal * wheels;
        out[7] = wf.shear_x * wheels;
        out[8] = wf.shear_y * wheels;
        out[9] = wf.grouser * wheels;
        out[out::F_X] = f_x;
        out[out::THETA_MAX] = wf.theta_max;
        out[out::N] = wf.n;
        out[out::CHI] = wf.chi;
    }
}

impl Model for PaperModel {
    fn name(&self) -> &'static str {
        "paper-2023"
    }

    fn registry(&self) -> Registry {
        REGISTRY
    }

    fn outputs(&self) -> &'static [OutputSpec] {
        &OUTPUTS
    }

    fn evaluate(&self, x: &[f64], out: &mut [f64]) -> Result<(), Invalid> {
        fast::evaluate_one(self, x, out, self.options.time)
    }

    /// The fast path across evaluations (one per SIMD lane, see `fast`): bit-identical to
    /// `evaluate` row by row.
    fn evaluate_batch(&self, xs: &[f64], out: &mut [f64], status: &mut [Result<(), Invalid>]) {
        fast::evaluate_rows(self, simd::level(), xs, out, status, self.options.time);
    }

    fn evaluate_at(&self, x: &[f64], t: f64, out: &mut [f64]) -> Option<Result<(), Invalid>> {
        Some(fast::evaluate_one(self, x, out, t))
    }

    fn derivative(&self, x: &[f64], k: usize, out: &mut [f64]) -> Option<Result<(), Invalid>> {
        if let Err(e) = self.check_domain(x) {
            return Some(Err(e));
        }
        let xd = seed_duals(x, k);
        let mut od = vec![Dual64::from(0.0); OUTPUTS.len()];
        self.outputs_generic(&xd, &mut od, self.options.time);
        for (o, d) in out.iter_mut().zip(&od) {
            *o = d.eps;
        }
        Some(check_finite(&OUTPUTS, out))
    }

    fn smoothness(&self, x: &[f64], k: usize) -> Smoothness {
        let ceil = self.options.grouser_count == GrouserCount::Ceil;
        if ceil && k == idx::N_G {
            return Smoothness::StepOnly(
                "n_g enters only through χ = ceil((|θ_en|+|θ_ex|)·n_g/2π) (Eq. 15): the derivative is 0 almost everywhere and the output jumps where χ changes",
            );
        }
        let contact = (x[idx::THETA_EN].abs() + x[idx::THETA_EX].abs()) * x[idx::N_G] / (2.0 * PI);
        if ceil
            && (k == idx::THETA_EN || k == idx::THETA_EX)
            && (contact - contact.round()).abs() < 1e-12
        {
            return Smoothness::Kink("χ = ceil(...) jumps at this point");
        }
        if k == idx::S && x[idx::S] == 0.0 {
            return Smoothness::Kink("|s| in Eq. 5 and the branches of Eqs. 11–12 meet at s = 0");
        }
        if k == idx::THETA_EX && x[idx::THETA_EX] == 0.0 {
            return Smoothness::Kink("|θ_ex| in Eq. 15 has a kink at θ_ex = 0");
        }
        Smoothness::Smooth
    }

    fn describe_options(&self) -> String {
        let o = &self.options;
        format!(
            "projection={:?} shear_displacement={:?} grouser_cohesion={} grouser_count={:?} wheels={} weights=({}, {}, {}) time={} nodes={} grouser_angle={}",
            o.projection,
            o.shear_displacement,
            o.grouser_cohesion,
            o.grouser_count,
            o.wheels,
            o.weights.normal,
            o.weights.shear,
            o.weights.grouser,
            o.time,
            o.nodes,
            o.grouser_angle
        )
    }

    fn options(&self) -> Vec<(&'static str, String)> {
        let o = &self.options;
        vec![
            ("projection", format!("{:?}", o.projection)),
            ("shear_displacement", format!("{:?}", o.shear_displacement)),
            ("grouser_cohesion", o.grouser_cohesion.to_string()),
            ("grouser_count", format!("{:?}", o.grouser_count)),
            ("wheels", o.wheels.to_string()),
            ("weight_normal", o.weights.normal.to_string()),
            ("weight_shear", o.weights.shear.to_string()),
            ("weight_grouser", o.weights.grouser.to_string()),
            ("time", o.time.to_string()),
            ("nodes", o.nodes.to_string()),
            ("grouser_angle", o.grouser_angle.to_string()),
        ]
    }

    fn checks_plausibility(&self, output: usize) -> bool {
        matches!(output, out::P | out::V | out::F_X)
    }
    fn implausible(&self, x: &[f64], output: usize, value: f64) -> Option<&'static str> {
        (self.checks_plausibility(output) && value < 0.0 && x[idx::S] >= 0.0).then_some(
            "negative under a driving slip (s >= 0): the net force opposes the drive, so p(T) = F_x·T²/(2m) has the rover move backwards under its own drive, which no real rover does (it would stall); the fixed-slip propagation of Eq. 1 cannot represent that",
        )
    }
    fn implausible_column(
        &self,
        output: usize,
        values: &[f64],
        ok: &[bool],
        x: &mut [f64],
        row: &dyn Fn(usize, &mut [f64]),
        found: &mut dyn FnMut(usize, &'static str),
    ) {
        if !self.checks_plausibility(output) {
            return;
        }
        // Only a negative value can be implausible: the parameters of those rows alone.
        let check = |x: &[f64], y: f64| self.implausible(x, output, y);
        crate::model::implausible_rows(values, ok, x, row, |y| y < 0.0, check, found);
    }
}

// ---------------------------------------------------------------------------------------
// The fast f64 path
// ---------------------------------------------------------------------------------------

impl PaperModel {
    /// Per-wheel forces and the projection factor by the fast path, or `None` where the
    /// fast path does not apply or `x` is outside the domain (then the generic path must be
    /// used). Same equations as `wheel_forces`, rearranged for accuracy and vector lanes
    /// (see `fast`); the same arithmetic as one lane of `evaluate_batch`.
    #[inline]
    pub fn wheel_forces_fast(&self, x: &[f64]) -> Option<(WheelForces<f64>, f64)> {
        fast::wheel_forces(self, x)
    }

    /// Per-wheel forces and projection factor by the generic path at `f64` (for tests and
    /// benchmarks comparing the two paths).
    pub fn wheel_forces_generic(&self, x: &[f64]) -> (WheelForces<f64>, f64) {
        let wf = self.wheel_forces(x);
        let proj = match self.options.projection {
            Projection::None => 1.0,
            Projection::SinThetaMax => wf.theta_max.sin(),
        };
        (wf, proj)
    }

    /// `evaluate_batch` in the copy for instruction-set level `level` (or the best this CPU
    /// has, if lower), for benchmarks comparing the levels on one machine.
    pub fn evaluate_batch_at(
        &self,
        level: simd::Level,
        xs: &[f64],
        out: &mut [f64],
        status: &mut [Result<(), Invalid>],
    ) {
        fast::evaluate_rows(self, level, xs, out, status, self.options.time);
    }

    /// All outputs by the generic path only (no fast path), for tests and benchmarks.
    pub fn evaluate_generic(&self, x: &[f64], out: &mut [f64]) -> Result<(), Invalid> {
        self.check_domain(x)?;
        self.outputs_generic(x, out, self.options.time);
        check_finite(&OUTPUTS, out)
    }
}

mod fast;

/// The paper's reference point and nine points spread over the domain (a large entry
/// angle, low and high sinkage exponents, high and braking slips, a small a1, a deeper exit
/// angle, a stiff shear modulus, a large slip angle): the points the quadrature test and the
/// accuracy report of `benches/model.rs` check.
pub fn check_points() -> Vec<Vec<f64>> {
    let mut points = vec![REFERENCE.to_vec()];
    for (k, v) in [
        (idx::THETA_EN, 0.5),
        (idx::N0, 0.5),
        (idx::N0, 2.5),
        (idx::S, 0.8),
        (idx::S, -0.6),
        (idx::A1, 0.05),
        (idx::THETA_EX, -0.08),
        (idx::K_X, 0.005),
        (idx::BETA, 0.3),
    ] {
        let mut x = REFERENCE.to_vec();
        x[k] = v;
        points.push(x);
    }
    points
}

/// The paper's reference point (Tables I and II, c as the bare number 0.2 read as Pa),
/// in registry order. The same values live, with provenance, in `data/`; a test checks that
/// the two agree. φ = 0.5236 is the paper's printed value, not π/6.
#[allow(clippy::approx_constant)]
pub const REFERENCE: [f64; 22] = [
    0.00762, 0.015, 0.1, 24.0, 2.28, 0.0873, 0.029, 0.33, 0.5236, -0.0349, 0.1, 0.11, 9.81, 0.0,
    0.2, 1650.0, 212.2, 677.5, 0.0175, 0.029, 1.4, 0.32,
];

#[cfg(test)]
mod tests;
