//! Wheel–soil contact for the rover: one trait, `Contact`, that both wheel models
//! implement — the paper's forces (`paper-2023`, Eqs. 3–15) and the standard Wong–Reece
//! wheel (`wong-reece`) — so that the rover's dynamics never depend on which one is used.
//!
//! A contact model turns the kinematic state of one wheel — its penetration into the
//! terrain, its slip ratio and its slip angle — into the soil's reaction in the wheel's
//! contact frame: the load W along the terrain normal, the drawbar pull DP along the
//! wheel's heading, the lateral force F_y (with the sign of the slip angle; the rover
//! applies it against the lateral slip) and the resistive torque T about the axle. The
//! rover composes these into forces and moments on the body (`super::dynamics`).
//!
//! Both implementations are the single-wheel models' own generic code, called with the
//! entry angle that the penetration implies (θ_en = 2·asin(√(δ/2r)), i.e. δ = r(1 − cos θ_en),
//! written so that it is accurate for small δ); nothing is re-implemented here.

use super::body::Scalar;
use crate::model::Invalid;
use crate::model::paper::{PaperModel, PaperOptions, Projection};
use crate::model::wong_reece::{self, WongReeceModel, WongReeceOptions};
use crate::params::paper::idx;
use crate::params::rover::RoverLayout;
use crate::params::wong::{SinkageInput, SlipInput, slot};

/// The kinematic state of one wheel in contact, in the wheel's direction frame (the frame
/// mirrored when the wheel spins backwards, so that driving is always s > 0).
#[derive(Debug, Clone, Copy)]
pub struct ContactInput<T> {
    /// Penetration δ of the rim's lowest point below the terrain plane, m (> 0).
    pub sinkage: T,
    /// Slip ratio s ∈ (−1, 1): > 0 driving, < 0 braking.
    pub slip: T,
    /// Slip angle β, rad, positive when the wheel slides to its left.
    pub slip_angle: T,
}

/// The soil's reaction on one wheel, in the contact frame.
#[derive(Debug, Clone, Copy)]
pub struct ContactForces<T> {
    /// Load along the terrain normal, N.
    pub load: T,
    /// Drawbar pull along the wheel's direction of travel, N.
    pub drawbar: T,
    /// Lateral force, N, with the sign of the slip angle (it opposes the lateral slip).
    pub lateral: T,
    /// Resistive torque about the axle, N·m (opposes the wheel's spin when > 0).
    pub torque: T,
    /// Entry angle used, rad (for records).
    pub theta_en: T,
}

impl<T: Scalar> ContactForces<T> {
    pub fn zero() -> Self {
        ContactForces {
            load: T::zero(),
            drawbar: T::zero(),
            lateral: T::zero(),
            torque: T::zero(),
            theta_en: T::zero(),
        }
    }
}

/// A wheel–soil contact model.
pub trait Contact: Send + Sync {
    /// The model's own parameter vector, built once per traverse from the rover's.
    type Params<T: Scalar>: Clone;
    /// The contact's name as used in study files.
    fn name(&self) -> &'static str;
    /// Gather the contact's parameters from a rover parameter vector.
    fn params<T: Scalar>(&self, x: &[T]) -> Self::Params<T>;
    /// The soil's reaction at one wheel. Fails (a failed sample, not a panic) when the state
    /// leaves the model's domain, e.g. a wheel sunk to its axle.
    fn forces<T: Scalar>(
        &self,
        p: &Self::Params<T>,
        input: &ContactInput<T>,
    ) -> Result<ContactForces<T>, Invalid>;
}

/// θ_en = 2·asin(√(δ/2r)) (δ = r(1 − cos θ_en)), with δ ≥ r (sunk to the axle) refused.
fn entry_angle<T: Scalar>(sinkage: T, r: T) -> Result<T, Invalid> {
    let ratio = sinkage / (r * 2.0);
    if ratio.re().is_nan() || ratio.re() >= 0.5 {
        return Err(Invalid::Domain {
            key: "w_r",
            value: r.re(),
            requirement: format!(
                "a wheel sank to its axle (sinkage {:.4} m ≥ radius {:.4} m): the soil cannot carry this rover",
                sinkage.re(),
                r.re()
            ),
        });
    }
    Ok(ratio.sqrt().asin() * 2.0)
}

/// θ_ex = −2·asin(√κ·sin(θ_en/2)) (rear sinkage κ·z), exactly 0 for κ = 0.
fn exit_angle<T: Scalar>(kappa: T, t_en: T) -> T {
    if kappa.re() == 0.0 {
        T::zero()
    } else {
        -((t_en * 0.5).sin() * kappa.sqrt()).asin() * 2.0
    }
}

fn theta_max_error(t_max: f64, t_ex: f64, t_en: f64, slip: f64) -> Invalid {
    Invalid::Domain {
        key: "a1",
        value: t_max,
        requirement: format!(
            "θ_max = (a1 + a2·s)·θ_en = {t_max:.5} left (θ_ex, θ_en) = ({t_ex:.5}, {t_en:.5}) at slip {slip:.4}: a1 and a2 do not fit this slip range"
        ),
    }
}

/// The standard Wong–Reece wheel as a rover contact.
#[derive(Debug, Clone)]
pub struct WongContact {
    model: WongReeceModel,
    /// (rover registry position, Wong–Reece canonical slot).
    map: &'static [(usize, usize)],
}

impl WongContact {
    /// `options.slip` and `options.sinkage` are overridden: the rover gives the slip ratio
    /// and the entry angle.
    pub fn new(mut options: WongReeceOptions, layout: &RoverLayout) -> Self {
        options.slip = SlipInput::Ratio;
        options.sinkage = SinkageInput::EntryAngle;
        WongContact {
            model: WongReeceModel::new(options),
            map: layout.contact_map,
        }
    }
}

impl Contact for WongContact {
    type Params<T: Scalar> = [T; slot::COUNT];

    fn name(&self) -> &'static str {
        "wong-reece"
    }

    fn params<T: Scalar>(&self, x: &[T]) -> [T; slot::COUNT] {
        let mut p = [T::zero(); slot::COUNT];
        for &(i, s) in self.map {
            p[s] = x[i];
        }
        p
    }

    fn forces<T: Scalar>(
        &self,
        p: &[T; slot::COUNT],
        c: &ContactInput<T>,
    ) -> Result<ContactForces<T>, Invalid> {
        let r = p[slot::W_R];
        let t_en = entry_angle(c.sinkage, r)?;
        let mut q = *p;
        q[slot::S] = c.slip;
        q[slot::BETA] = c.slip_angle;
        let f = self.model.forces(&q, t_en);
        let (tmax, tex) = (
            f[wong_reece::out::THETA_MAX].re(),
            f[wong_reece::out::THETA_EX].re(),
        );
        if !(tex < tmax && tmax < t_en.re()) {
            return Err(theta_max_error(tmax, tex, t_en.re(), c.slip.re()));
        }
        Ok(ContactForces {
            load: f[wong_reece::out::W],
            drawbar: f[wong_reece::out::DP],
            lateral: f[wong_reece::out::F_Y],
            torque: f[wong_reece::out::T],
            theta_en: t_en,
        })
    }
}

/// Hopkins & Zhu's forces as a rover contact.
///
/// The paper gives per-wheel F_n (normal, "in the θ_max direction"), F_τx, F_τy and F_g and
/// combines them along x as P·w_n·F_n − w_τ·F_τx + P·w_g·F_g (P = 1 or sin θ_max, by the
/// `projection` option). The rover takes exactly that as the drawbar pull, the vertical
/// component F_n·cos θ_max as the load, F_τy as the lateral force, and −w_r·w_τ·F_τx as
/// the resistive torque (the moment of the paper's shear force, which opposes motion,
/// about the axle). The paper's shear sign makes the motors brake; see docs/rover.md.
#[derive(Debug, Clone)]
pub struct PaperContact {
    model: PaperModel,
    map: &'static [(usize, usize)],
    kappa: Option<usize>,
    /// Angles from the wheel's penetration (false: the fixed parameters θ_en, θ_ex).
    from_sinkage: bool,
}

impl PaperContact {
    pub fn new(options: PaperOptions, layout: &RoverLayout) -> Self {
        PaperContact {
            model: PaperModel::new(options),
            map: layout.contact_map,
            kappa: layout.ix.kappa_ex,
            from_sinkage: layout.ix.theta_en.is_none(),
        }
    }
}

/// The paper contact's parameters: the paper's 22-vector and the exit sinkage ratio.
#[derive(Debug, Clone)]
pub struct PaperParams<T> {
    x: [T; 22],
    kappa: T,
}

impl Contact for PaperContact {
    type Params<T: Scalar> = PaperParams<T>;

    fn name(&self) -> &'static str {
        "paper-2023"
    }

    fn params<T: Scalar>(&self, x: &[T]) -> PaperParams<T> {
        let mut p = [T::zero(); 22];
        for &(i, s) in self.map {
            p[s] = x[i];
        }
        p[idx::M] = T::one();
        PaperParams {
            x: p,
            kappa: self.kappa.map(|k| x[k]).unwrap_or(T::zero()),
        }
    }

    fn forces<T: Scalar>(
        &self,
        p: &PaperParams<T>,
        c: &ContactInput<T>,
    ) -> Result<ContactForces<T>, Invalid> {
        let mut x = p.x;
        x[idx::S] = c.slip;
        x[idx::BETA] = c.slip_angle;
        if self.from_sinkage {
            let t_en = entry_angle(c.sinkage, x[idx::W_R])?;
            x[idx::THETA_EN] = t_en;
            x[idx::THETA_EX] = exit_angle(p.kappa, t_en);
        }
        let (t_en, t_ex) = (x[idx::THETA_EN], x[idx::THETA_EX]);
        let t_max = (x[idx::A1] + x[idx::A2] * c.slip) * t_en;
        if !(t_ex.re() < t_max.re() && t_max.re() < t_en.re()) {
            return Err(theta_max_error(
                t_max.re(),
                t_ex.re(),
                t_en.re(),
                c.slip.re(),
            ));
        }
        let n = x[idx::N0] + x[idx::N1] * if c.slip.re() >= 0.0 { c.slip } else { -c.slip };
        if n.re() <= 0.0 {
            return Err(Invalid::Domain {
                key: "n1",
                value: x[idx::N1].re(),
                requirement: format!(
                    "the sinkage exponent n = n0 + n1·|s| must be > 0, got {} at slip {}",
                    n.re(),
                    c.slip.re()
                ),
            });
        }
        let wf = self.model.wheel_forces(&x);
        let o = &self.model.options;
        let proj = match o.projection {
            Projection::None => T::one(),
            Projection::SinThetaMax => wf.theta_max.sin(),
        };
        let shear = wf.shear_x * o.weights.shear;
        Ok(ContactForces {
            load: wf.normal * wf.theta_max.cos(),
            drawbar: proj * (wf.normal * o.weights.normal + wf.grouser * o.weights.grouser) - shear,
            lateral: wf.shear_y,
            torque: -(x[idx::W_R] * shear),
            theta_en: t_en,
        })
    }
}
