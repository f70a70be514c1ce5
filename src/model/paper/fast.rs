//! The fast `f64` path of `paper-2023`: Eqs. 3–15 with the polynomial kernels of
//! `model::simd`, vectorised across evaluations (one evaluation per SIMD lane).
//!
//! Same function and same arrangement as `PaperModel::wheel_forces` (see "Rounding" in the
//! parent module's docs), computed so that `N` evaluations run side by side in the lanes of
//! a vector register (`N` = 8 with AVX-512, 4 with AVX2+FMA or the baseline, chosen by
//! `simd::dispatch`):
//!
//! * **Per-lane arithmetic does not depend on the other lanes, nor on `N`.** Every
//!   operation is lane-wise; each lane sums its quadrature nodes in `NODE_LANES` = 4
//!   interleaved partial sums combined in a fixed order; nothing is chosen per group except
//!   whether the lateral integrals are computed at all, and a lane with β = 0 gets F_τy = 0
//!   whichever way that goes. A single evaluation (`evaluate`, `evaluate_at`,
//!   `wheel_forces_fast`) is the same arithmetic with its nodes in the vector lanes
//!   instead (`forces_one`: node k in lane k mod 4, which is where the partial sums come
//!   from). So `Model::evaluate_batch` is bit-identical to `evaluate` row by row, whatever
//!   the batch boundaries (tests check N = 4, 8, 16 against single evaluations, and
//!   `tests/batch.rs` whole runner chunks). Results do depend on whether `mad` fuses (`F`):
//!   FMA CPUs (every x86-64 with AVX2) agree with each other, the baseline copy differs in
//!   the last bits (as any non-FMA build would).
//! * **Kernels.** a = d1·u and b = d2·u are in [0, π/4] on this path, so sin and
//!   vers = 1 − cos come from polynomials without range reduction. σ = k·base^n with
//!   k = (c·K_c + ρ·g·w_w·K_p)·(w_r/w_w)^n is (c·K_c + ρ·g·w_w·K_p)·exp(n·ln(base·w_r/w_w)):
//!   one ln (division-free) and one exp per node. The four shear exponentials are `exp_m1`
//!   with full range reduction, so no argument bound is needed. The per-evaluation angles
//!   (θ_en, θ_ex, φ, β) go through `sin_cos`; tan(φ/2 + π/4) = (1 + sin φ)/cos φ;
//!   sin θ_max = sin θ_en − (sin θ_en·vers d1 + cos θ_en·sin d1).
//! * **Domain.** The 22 per-parameter tests of `check_domain` run as a lane-wise interval
//!   test (`Bounds`; a test checks it accepts exactly what `Domain::contains_relaxed`
//!   accepts) and its combined constraints are computed lane-wise by the same expressions;
//!   a lane that fails goes to `check_domain` for the diagnostic.
//!
//! A lane falls back to the generic path (the one AD differentiates), row by row, where the
//! kernels would not apply (a or b beyond π/4, w_r/w_w outside [1e-150, 1e150]) or where a
//! result is not finite, so that errors are exactly the generic path's errors. A test checks
//! that this path agrees with the generic path to 1e-12 relative over many points.

use super::{GrouserCount, OUTPUTS, PaperModel, Projection, ShearDisplacement, WheelForces, out};
use crate::model::simd::{self, Kernel, exp, exp_m1, ln, mad, sin_cos, sin_vers};
use crate::model::{Invalid, check_finite};
use crate::params::paper::idx;
use crate::params::{Domain, Registry};
use std::f64::consts::{FRAC_PI_4, PI};

/// Parameters of `paper-2023` (registry order).
pub const NP: usize = 22;
/// Outputs of `paper-2023`.
const NO: usize = OUTPUTS.len();

/// Each parameter's `Domain::contains_relaxed` as a closed interval [lo, hi] of
/// finite values (open ends moved by one ulp); NaN fails every comparison.
#[derive(Debug, Clone)]
pub struct Bounds {
    lo: [f64; NP],
    hi: [f64; NP],
}

fn next_up(x: f64) -> f64 {
    if x.is_nan() || x == f64::INFINITY {
        x
    } else if x == 0.0 {
        f64::from_bits(1)
    } else if x > 0.0 {
        f64::from_bits(x.to_bits() + 1)
    } else {
        f64::from_bits(x.to_bits() - 1)
    }
}

fn next_down(x: f64) -> f64 {
    -next_up(-x)
}

#[cfg(test)]
pub fn next_up_for_tests(x: f64) -> f64 {
    next_up(x)
}

impl Bounds {
    pub fn new(reg: &Registry) -> Bounds {
        assert_eq!(reg.len(), NP, "paper-2023 has {NP} parameters");
        let (mut lo, mut hi) = ([0.0; NP], [0.0; NP]);
        for (k, spec) in reg.specs.iter().enumerate() {
            let (l, h) = match spec.domain {
                Domain::Real => (f64::MIN, f64::MAX),
                Domain::Positive => (next_up(0.0), f64::MAX),
                Domain::NonNegative => (0.0, f64::MAX),
                Domain::Open(l, h) => (next_up(l), next_down(h)),
                Domain::ClosedOpen(l, h) => (l, next_down(h)),
                Domain::OpenClosed(l, h) => (next_up(l), h),
                Domain::Closed(l, h) => (l, h),
                Domain::IntegerAtLeast(l) => (l as f64, f64::MAX),
            };
            lo[k] = l.max(f64::MIN);
            hi[k] = h.min(f64::MAX);
        }
        Bounds { lo, hi }
    }

    /// Whether every x[k] is within its interval (`x` shorter than the registry:
    /// the missing entries count as inside, as with `zip`).
    #[inline(always)]
    pub fn contains(&self, x: &[f64]) -> bool {
        let mut ok = true;
        for ((&v, &l), &h) in x.iter().zip(&self.lo).zip(&self.hi) {
            ok &= (l <= v) & (v <= h);
        }
        ok
    }
}

/// `N` evaluations' parameters, one lane each: `x[k][l]` is parameter `k` of lane `l`.
type Params<const N: usize> = [[f64; N]; NP];

/// Positions in `Pre`, the per-evaluation scalars of the node loop.
mod pre {
    pub const D1: usize = 0;
    pub const D2: usize = 1;
    pub const SIN_EN: usize = 2;
    pub const COS_EN: usize = 3;
    pub const SIN_EX: usize = 4;
    pub const COS_EX: usize = 5;
    /// θ_en − θ_ex.
    pub const SPAN: usize = 6;
    /// sin θ_en − sin θ_ex.
    pub const DSIN: usize = 7;
    /// Eq. 11's slip factor.
    pub const F: usize = 8;
    pub const W_R: usize = 9;
    pub const NEG_INV_KX: usize = 10;
    /// −w_r·f_y·tan β/k_y: the lateral expm1 argument is κ·(θ_en − θ).
    pub const KAPPA: usize = 11;
    pub const N: usize = 12;
    /// w_r/w_w.
    pub const RATIO: usize = 13;
    /// c·K_c + ρ·g·w_w·K_p.
    pub const PRESSURE: usize = 14;
    pub const C: usize = 15;
    pub const TAN_PHI: usize = 16;
    /// tan(φ/2 + π/4).
    pub const KP: usize = 17;
    pub const T_MAX: usize = 18;
    /// 1.0 where the domain check passed and the fast path applies, else 0.0.
    pub const OK: usize = 19;
    pub const LEN: usize = 20;
}

/// The per-evaluation scalars of `N` evaluations, one lane each (see `pre`).
type Pre<const N: usize> = [[f64; N]; pre::LEN];

/// Node sums: `acc[j][q][l]` is partial sum `j` of quantity `q` (Σσw, Σ−τw·e1, Σ−τw·e2,
/// Σ−τw·ey1, Σ−τw·ey2) of lane `l`.
type Partials<const N: usize> = [[[f64; N]; 5]; NODE_LANES];

/// Quadrature nodes are summed in `NODE_LANES` interleaved partial sums (node k into
/// partial k mod 4), combined as (s0 + s1) + (s2 + s3): the order of a single evaluation
/// vectorised across nodes, which every lane of a batch reproduces exactly.
const NODE_LANES: usize = 4;

/// Results per lane: normal, shear_x, shear_y, grouser, theta_max, n, chi, projection.
type Forces<const N: usize> = [[f64; N]; 8];

/// The per-evaluation part of the fast path before the node loop, lane by lane: the domain
/// check (`inside[l]`: lane `l` passed `Bounds::contains`; then `check_domain`'s combined
/// constraints by the same expressions), whether the fast path applies, and the scalars
/// of `pre`.
#[inline(always)]
fn prepare<const F: bool, const N: usize>(
    m: &PaperModel,
    x: &Params<N>,
    inside: &[bool; N],
) -> Pre<N> {
    let o = &m.options;
    let mut p = [[0.0f64; N]; pre::LEN];
    for l in 0..N {
        let (w_w, w_r, t_en) = (x[idx::W_W][l], x[idx::W_R][l], x[idx::THETA_EN][l]);
        let (k_x, a1, phi) = (x[idx::K_X][l], x[idx::A1][l], x[idx::PHI][l]);
        let (t_ex, s, a2, g) = (
            x[idx::THETA_EX][l],
            x[idx::S][l],
            x[idx::A2][l],
            x[idx::G][l],
        );
        let (c, rho, k_p, k_c) = (x[idx::C][l], x[idx::RHO][l], x[idx::K_P][l], x[idx::K_C][l]);
        let (beta, k_y) = (x[idx::BETA][l], x[idx::K_Y][l]);
        let n = x[idx::N0][l] + x[idx::N1][l] * s.abs(); // Eq. 5
        let t_max = (a1 + a2 * s) * t_en; // Eq. 7
        let pressure = c * k_c + rho * g * w_w * k_p;
        // `check_domain`'s combined constraints (stricter where a value is NaN: such a
        // lane goes to `check_domain` itself).
        let domain = (n > 0.0)
            & (t_ex < t_en)
            & (t_ex < t_max && t_max < t_en)
            & (t_max > -t_en)
            & (pressure > 0.0);
        let d1 = t_en - t_max;
        let d2 = t_max - t_ex;
        let (inv_kx, inv_ky, ratio, inv_1ps) = (1.0 / k_x, 1.0 / k_y, w_r / w_w, 1.0 / (1.0 + s));
        let applies = (d1 > 0.0)
            & (d1 <= FRAC_PI_4)
            & (d2 > 0.0)
            & (d2 <= FRAC_PI_4)
            & (1e-150..=1e150).contains(&ratio);
        let (sin_en, cos_en) = sin_cos::<F>(t_en);
        let (sin_ex, cos_ex) = sin_cos::<F>(t_ex);
        let (sin_phi, cos_phi) = sin_cos::<F>(phi);
        let (sin_b, cos_b) = sin_cos::<F>(beta);
        // tan φ, tan(φ/2 + π/4) = (1 + sin φ)/cos φ, tan β
        let tan_phi = sin_phi / cos_phi;
        let kp = (1.0 + sin_phi) / cos_phi;
        let tan_beta = sin_b / cos_b;
        let f = match (o.shear_displacement, s >= 0.0) {
            (ShearDisplacement::Printed, true) => 1.0 - s,
            (ShearDisplacement::Printed, false) => inv_1ps,
            (ShearDisplacement::SlipFactor, _) => s,
        };
        let fy = if s >= 0.0 { 1.0 - s } else { inv_1ps };
        p[pre::D1][l] = d1;
        p[pre::D2][l] = d2;
        p[pre::SIN_EN][l] = sin_en;
        p[pre::COS_EN][l] = cos_en;
        p[pre::SIN_EX][l] = sin_ex;
        p[pre::COS_EX][l] = cos_ex;
        p[pre::SPAN][l] = t_en - t_ex;
        p[pre::DSIN][l] = sin_en - sin_ex;
        p[pre::F][l] = f;
        p[pre::W_R][l] = w_r;
        p[pre::NEG_INV_KX][l] = -inv_kx;
        p[pre::KAPPA][l] = -(w_r * fy * tan_beta) * inv_ky;
        p[pre::N][l] = n;
        p[pre::RATIO][l] = ratio;
        p[pre::PRESSURE][l] = pressure;
        p[pre::C][l] = c;
        p[pre::TAN_PHI][l] = tan_phi;
        p[pre::KP][l] = kp;
        p[pre::T_MAX][l] = t_max;
        p[pre::OK][l] = if inside[l] & domain & applies {
            1.0
        } else {
            0.0
        };
    }
    p
}

/// Adds node (u, w)'s terms to the partial sums `acc` of lane `l`: σw, −τw·e1, −τw·e2 and,
/// with `LAT`, the lateral pair −τw·ey1, −τw·ey2 (regions 1 and 2; τ·(1 − e^(−j/k)) =
/// −τ·expm1(−j/k)).
#[inline(always)]
fn node<const F: bool, const N: usize, const LAT: bool>(
    p: &Pre<N>,
    l: usize,
    u: f64,
    w: f64,
    acc: &mut [[f64; N]; 5],
) {
    // region 1: θ1 = θ_en − a, a = d1·u; region 2: θ2 = θ_ex + b, b = d2·u, same σ
    let a = p[pre::D1][l] * u;
    let b = p[pre::D2][l] * u;
    let (sa, va) = sin_vers::<F>(a);
    let (sb, vb) = sin_vers::<F>(b);
    let (sin_en, cos_en) = (p[pre::SIN_EN][l], p[pre::COS_EN][l]);
    // cos θ − cos θ_en at θ = θ_en − a
    let base = mad::<F>(sin_en, sa, -(cos_en * va));
    let pos = base > 0.0;
    let lb = ln::<F>(if pos { base * p[pre::RATIO][l] } else { 1.0 });
    // computed unconditionally, then selected (keeps the lanes branch-free)
    let sigma = p[pre::PRESSURE][l] * exp::<F>(p[pre::N][l] * lb);
    let sigma = if pos { sigma } else { 0.0 };
    let tau = mad::<F>(sigma, p[pre::TAN_PHI][l], p[pre::C][l]); // Eq. 10
    // j1 = w_r(a − f(sin θ_en − sin θ1)), j2 = w_r(θ_en − θ2 − f(sin θ_en − sin θ2))
    let (f, w_r) = (p[pre::F][l], p[pre::W_R][l]);
    let ds1 = mad::<F>(sin_en, va, cos_en * sa);
    let j1 = w_r * mad::<F>(-f, ds1, a);
    let ds2 = mad::<F>(
        p[pre::SIN_EX][l],
        vb,
        mad::<F>(-p[pre::COS_EX][l], sb, p[pre::DSIN][l]),
    );
    let back = p[pre::SPAN][l] - b;
    let j2 = w_r * mad::<F>(-f, ds2, back);
    let e1 = exp_m1::<F>(j1 * p[pre::NEG_INV_KX][l]);
    let e2 = exp_m1::<F>(j2 * p[pre::NEG_INV_KX][l]);
    let tw = tau * w;
    acc[0][l] = mad::<F>(sigma, w, acc[0][l]);
    acc[1][l] = mad::<F>(-tw, e1, acc[1][l]);
    acc[2][l] = mad::<F>(-tw, e2, acc[2][l]);
    if LAT {
        let ey1 = exp_m1::<F>(p[pre::KAPPA][l] * a);
        let ey2 = exp_m1::<F>(p[pre::KAPPA][l] * back);
        acc[3][l] = mad::<F>(-tw, ey1, acc[3][l]);
        acc[4][l] = mad::<F>(-tw, ey2, acc[4][l]);
    }
}

/// Node sums of `N` evaluations, one per lane, each in the canonical order.
#[inline(always)]
fn node_sums_lanes<const F: bool, const N: usize, const LAT: bool>(
    p: &Pre<N>,
    u: &[f64],
    w: &[f64],
    acc: &mut Partials<N>,
) {
    for (ub, wb) in u.chunks(NODE_LANES).zip(w.chunks(NODE_LANES)) {
        for (j, part) in acc.iter_mut().enumerate().take(ub.len()) {
            let (u, w) = (ub[j], wb[j]);
            for l in 0..N {
                node::<F, N, LAT>(p, l, u, w, part);
            }
        }
    }
}

/// The forces after the node loop (Eqs. 3, 8, 13–15) and the projection factor, lane by
/// lane, from the partial sums.
#[inline(always)]
fn finish<const F: bool, const N: usize>(
    m: &PaperModel,
    x: &Params<N>,
    p: &Pre<N>,
    acc: &Partials<N>,
) -> Forces<N> {
    let o = &m.options;
    let half_cos_bg = if o.grouser_angle == 0.0 {
        0.5
    } else {
        0.5 * o.grouser_angle.cos()
    };
    let mut r = [[0.0f64; N]; 8];
    for l in 0..N {
        let sum = |q: usize| (acc[0][q][l] + acc[1][q][l]) + (acc[2][q][l] + acc[3][q][l]);
        let (w_w, h_g, w_r, n_g) = (
            x[idx::W_W][l],
            x[idx::H_G][l],
            x[idx::W_R][l],
            x[idx::N_G][l],
        );
        let (t_en, t_ex, q, c) = (
            x[idx::THETA_EN][l],
            x[idx::THETA_EX][l],
            x[idx::Q][l],
            x[idx::C][l],
        );
        let (rho, g) = (x[idx::RHO][l], x[idx::G][l]);
        let (d1, d2) = (p[pre::D1][l], p[pre::D2][l]);
        let area = w_w * w_r;
        let normal = area * (d1 + d2) * sum(0); // Eq. 3
        let shear_x = area * (d1 * sum(1) + d2 * sum(2)); // Eq. 8
        // β = 0: no lateral shear (as in the generic path), whether or not it was summed.
        let shear_y = area * (d1 * sum(3) + d2 * sum(4));
        let shear_y = if x[idx::BETA][l] != 0.0 { shear_y } else { 0.0 };
        // Eqs. 13–15 as in `wheel_forces`.
        let kp = p[pre::KP][l];
        let kp2 = kp * kp;
        let mut per = rho * g * h_g * h_g * kp2 * half_cos_bg + q * h_g * kp2;
        if o.grouser_cohesion {
            per += c * h_g * kp * 2.0;
        }
        let contact = (t_en.abs() + t_ex.abs()) * n_g / (2.0 * PI);
        let chi = match o.grouser_count {
            GrouserCount::Ceil => contact.ceil(),
            GrouserCount::Fractional => contact,
        };
        let proj = match o.projection {
            Projection::None => 1.0,
            // sin θ_max = sin(θ_en − d1) = sin θ_en − (sin θ_en·vers d1 + cos θ_en·sin d1)
            Projection::SinThetaMax => {
                let (s1, v1) = sin_vers::<F>(d1);
                let (sin_en, cos_en) = (p[pre::SIN_EN][l], p[pre::COS_EN][l]);
                sin_en - mad::<F>(sin_en, v1, cos_en * s1)
            }
        };
        r[0][l] = normal;
        r[1][l] = shear_x;
        r[2][l] = shear_y;
        r[3][l] = w_w * per * chi;
        r[4][l] = p[pre::T_MAX][l];
        r[5][l] = p[pre::N][l];
        r[6][l] = chi;
        r[7][l] = proj;
    }
    r
}

/// Lane `l` of `Forces` as the model's per-wheel forces and projection factor.
#[inline(always)]
fn lane<const N: usize>(r: &Forces<N>, l: usize) -> (WheelForces<f64>, f64) {
    let wf = WheelForces {
        normal: r[0][l],
        shear_x: r[1][l],
        shear_y: r[2][l],
        grouser: r[3][l],
        theta_max: r[4][l],
        n: r[5][l],
        chi: r[6][l],
    };
    (wf, r[7][l])
}

/// All outputs of `N` evaluations at time `t` (Eqs. 1–2, as `PaperModel::combine`), lane
/// by lane, and whether each lane is usable: it passed the domain check, the fast path
/// applies, and every output is finite.
#[inline(always)]
fn outputs<const N: usize>(
    m: &PaperModel,
    x: &Params<N>,
    r: &Forces<N>,
    p: &Pre<N>,
    t: f64,
) -> ([[f64; N]; NO], [bool; N]) {
    let o = &m.options;
    let wheels = f64::from(o.wheels);
    let (w_n, w_s, w_g) = (o.weights.normal, o.weights.shear, o.weights.grouser);
    let mut y = [[0.0f64; N]; NO];
    let mut good = [false; N];
    for l in 0..N {
        let (normal, shear_x, shear_y, grouser) = (r[0][l], r[1][l], r[2][l], r[3][l]);
        let per_wheel_x = r[7][l] * (normal * w_n + grouser * w_g) - shear_x * w_s;
        let f_x = per_wheel_x * wheels;
        let mass = x[idx::M][l];
        y[out::P][l] = f_x * (0.5 * t * t) / mass; // Eq. 1 with constant force, from rest
        y[out::V][l] = f_x * t / mass;
        y[out::F_N][l] = normal;
        y[out::F_TX][l] = shear_x;
        y[out::F_TY][l] = shear_y;
        y[out::F_G][l] = grouser;
        y[6][l] = normal * wheels;
        y[7][l] = shear_x * wheels;
        y[8][l] = shear_y * wheels;
        y[9][l] = grouser * wheels;
        y[out::F_X][l] = f_x;
        y[out::THETA_MAX][l] = r[4][l];
        y[out::N][l] = r[5][l];
        y[out::CHI][l] = r[6][l];
    }
    // v·0 is 0 for finite v and NaN otherwise: one branch-free pass.
    let mut z = [0.0f64; N];
    for yk in &y {
        for l in 0..N {
            z[l] += yk[l] * 0.0;
        }
    }
    for l in 0..N {
        good[l] = (z[l] == 0.0) & (p[pre::OK][l] != 0.0);
    }
    (y, good)
}

/// Per-wheel forces and projection factors of `N` evaluations, one per lane, and whether
/// each lane passed the domain check and the fast path applies to it.
#[inline(always)]
fn forces_lanes<const F: bool, const N: usize>(
    m: &PaperModel,
    x: &Params<N>,
    inside: &[bool; N],
) -> (Forces<N>, Pre<N>) {
    let p = prepare::<F, N>(m, x, inside);
    // The lateral integrals only where some lane has β ≠ 0; a lane with β = 0 gets
    // F_τy = 0 in `finish` either way, so this choice per group changes no lane's result.
    let lateral = x[idx::BETA].iter().any(|&b| b != 0.0);
    let (u, w) = (&m.rule.u[..], &m.rule.w[..]);
    let mut acc = [[[0.0f64; N]; 5]; NODE_LANES];
    if lateral {
        node_sums_lanes::<F, N, true>(&p, u, w, &mut acc);
    } else {
        node_sums_lanes::<F, N, false>(&p, u, w, &mut acc);
    }
    (finish::<F, N>(m, x, &p, &acc), p)
}

/// Per-wheel forces and projection factor of one evaluation, its nodes `NODE_LANES` at a
/// time in vector lanes (padding nodes repeat node 0 with weight 0, which leaves the
/// partial sums unchanged), and whether it passed the domain check and the fast path
/// applies. The same arithmetic as one lane of `forces_lanes`.
#[inline(always)]
fn forces_one<const F: bool>(m: &PaperModel, x: &[f64; NP]) -> (Forces<1>, Pre<1>) {
    let xl: Params<1> = x.map(|v| [v]);
    let p1 = prepare::<F, 1>(m, &xl, &[m.bounds.contains(x)]);
    // The same scalars in every node lane.
    let p: Pre<NODE_LANES> = p1.map(|v| [v[0]; NODE_LANES]);
    let (u, w) = (&m.rule.u[..], &m.rule.w[..]);
    // acc[q][j]: partial sum j of quantity q.
    let mut acc = [[0.0f64; NODE_LANES]; 5];
    let lateral = x[idx::BETA] != 0.0;
    for (ub, wb) in u.chunks(NODE_LANES).zip(w.chunks(NODE_LANES)) {
        let mut uj = [u[0]; NODE_LANES];
        let mut wj = [0.0; NODE_LANES];
        uj[..ub.len()].copy_from_slice(ub);
        wj[..wb.len()].copy_from_slice(wb);
        for j in 0..NODE_LANES {
            if lateral {
                node::<F, NODE_LANES, true>(&p, j, uj[j], wj[j], &mut acc);
            } else {
                node::<F, NODE_LANES, false>(&p, j, uj[j], wj[j], &mut acc);
            }
        }
    }
    let mut acc1 = [[[0.0f64; 1]; 5]; NODE_LANES];
    for (j, part) in acc1.iter_mut().enumerate() {
        for q in 0..5 {
            part[q][0] = acc[q][j];
        }
    }
    (finish::<F, 1>(m, &xl, &p1, &acc1), p1)
}

/// Lanes of the `len` rows of `xs` (row-major, `NP` columns) into `x`, and whether each
/// passes `Bounds::contains`; lanes past `len` repeat the last row.
#[inline(always)]
fn gather<const N: usize>(
    m: &PaperModel,
    xs: &[f64],
    len: usize,
    x: &mut Params<N>,
    inside: &mut [bool; N],
) {
    for l in 0..N {
        let row: &[f64; NP] = xs[l.min(len - 1) * NP..][..NP].try_into().unwrap();
        inside[l] = m.bounds.contains(row);
        for k in 0..NP {
            x[k][l] = row[k];
        }
    }
}

/// One row where the fast path does not apply or its result is not finite: the domain
/// check, then the generic path (so that every error is the generic path's error).
fn slow_row(m: &PaperModel, x: &[f64], out: &mut [f64], t: f64) -> Result<(), Invalid> {
    m.check_domain(x)?;
    m.outputs_generic(x, out, t);
    check_finite(&OUTPUTS, out)
}

/// Evaluates `status.len()` rows at time `t`, `N` at a time (see the module docs).
#[inline(always)]
fn rows<const F: bool, const N: usize>(
    m: &PaperModel,
    xs: &[f64],
    out: &mut [f64],
    status: &mut [Result<(), Invalid>],
    t: f64,
) {
    let groups = status.chunks_mut(N).zip(out.chunks_mut(N * NO));
    let mut x = [[0.0f64; N]; NP];
    let mut inside = [false; N];
    for ((st, og), xg) in groups.zip(xs.chunks(N * NP)) {
        gather::<N>(m, xg, st.len(), &mut x, &mut inside);
        let (r, p) = forces_lanes::<F, N>(m, &x, &inside);
        let (y, good) = outputs::<N>(m, &x, &r, &p, t);
        for (l, (s, o)) in st.iter_mut().zip(og.chunks_exact_mut(NO)).enumerate() {
            *s = if good[l] {
                let o: &mut [f64; NO] = o.try_into().unwrap();
                for k in 0..NO {
                    o[k] = y[k][l];
                }
                Ok(())
            } else {
                slow_row(m, &xg[l * NP..][..NP], o, t)
            };
        }
    }
}

/// One evaluation at time `t` (the same arithmetic as a lane of `rows`).
#[inline(always)]
fn one<const F: bool>(m: &PaperModel, x: &[f64], out: &mut [f64], t: f64) -> Result<(), Invalid> {
    let xa: &[f64; NP] = x.try_into().expect("paper-2023 has 22 parameters");
    let xl: Params<1> = xa.map(|v| [v]);
    let (r, p) = forces_one::<F>(m, xa);
    let (y, good) = outputs::<1>(m, &xl, &r, &p, t);
    if good[0] {
        for (o, yk) in out.iter_mut().zip(&y) {
            *o = yk[0];
        }
        Ok(())
    } else {
        slow_row(m, x, out, t)
    }
}

/// `rows` as a `simd::Kernel` (`N` lanes as the dispatched copy suggests).
struct Batch<'a> {
    m: &'a PaperModel,
    xs: &'a [f64],
    out: &'a mut [f64],
    status: &'a mut [Result<(), Invalid>],
    t: f64,
}

impl Kernel for Batch<'_> {
    type Output = ();
    #[inline(always)]
    fn run<const F: bool, const N: usize>(self) {
        rows::<F, N>(self.m, self.xs, self.out, self.status, self.t);
    }
}

/// Evaluates the rows of `xs` (row-major, 22 columns) into `out` (row-major, 14 columns)
/// at time `t` in the copy for `level` (see `simd::dispatch_at`); `status[i]` is row `i`'s
/// result.
pub fn evaluate_rows(
    m: &PaperModel,
    level: simd::Level,
    xs: &[f64],
    out: &mut [f64],
    status: &mut [Result<(), Invalid>],
    t: f64,
) {
    let n = status.len();
    assert!(
        xs.len() == n * NP && out.len() == n * NO,
        "paper-2023: batch of {n} rows needs {} inputs and {} outputs, got {} and {}",
        n * NP,
        n * NO,
        xs.len(),
        out.len()
    );
    if n == 1 {
        status[0] = evaluate_one(m, xs, out, t);
        return;
    }
    let k = Batch {
        m,
        xs,
        out,
        status,
        t,
    };
    simd::dispatch_at(level, k);
}

/// `forces_one` and the outputs as a `simd::Kernel`.
struct One<'a> {
    m: &'a PaperModel,
    x: &'a [f64],
    out: &'a mut [f64],
    t: f64,
}

impl Kernel for One<'_> {
    type Output = Result<(), Invalid>;
    #[inline(always)]
    fn run<const F: bool, const N: usize>(self) -> Self::Output {
        one::<F>(self.m, self.x, self.out, self.t)
    }
}

/// One evaluation at time `t`: the same arithmetic as a lane of `evaluate_rows`.
pub fn evaluate_one(m: &PaperModel, x: &[f64], out: &mut [f64], t: f64) -> Result<(), Invalid> {
    assert!(
        x.len() == NP && out.len() >= NO,
        "paper-2023: {NP} inputs and {NO} outputs, got {} and {}",
        x.len(),
        out.len()
    );
    simd::dispatch(One { m, x, out, t })
}

/// `forces_one` as a `simd::Kernel`.
struct ForcesKernel<'a> {
    m: &'a PaperModel,
    x: &'a [f64],
}

impl Kernel for ForcesKernel<'_> {
    type Output = Option<(WheelForces<f64>, f64)>;
    #[inline(always)]
    fn run<const F: bool, const N: usize>(self) -> Self::Output {
        let (r, p) = forces_one::<F>(self.m, self.x.try_into().expect("22 parameters"));
        (p[pre::OK][0] != 0.0).then(|| lane(&r, 0))
    }
}

/// Per-wheel forces and projection factor of one point, or `None` where this path does not
/// apply (or the point is outside the domain).
pub fn wheel_forces(m: &PaperModel, x: &[f64]) -> Option<(WheelForces<f64>, f64)> {
    simd::dispatch(ForcesKernel { m, x })
}

/// `rows` at a chosen lane count and fusion setting, bypassing the dispatch (tests only:
/// with `fused` the FMA is computed by `f64::mul_add`, exactly rounded either way). `N = 1`
/// runs `forces_one` row by row.
#[cfg(test)]
pub fn evaluate_rows_with<const N: usize>(
    m: &PaperModel,
    xs: &[f64],
    out: &mut [f64],
    status: &mut [Result<(), Invalid>],
    fused: bool,
) {
    let t = m.options.time;
    if N == 1 {
        for ((x, o), s) in xs.chunks(NP).zip(out.chunks_mut(NO)).zip(status) {
            *s = if fused {
                one::<true>(m, x, o, t)
            } else {
                one::<false>(m, x, o, t)
            };
        }
    } else if fused {
        rows::<true, N>(m, xs, out, status, t);
    } else {
        rows::<false, N>(m, xs, out, status, t);
    }
}
