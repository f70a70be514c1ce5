//! The rover's equations of motion: a rigid body with 12 states (CG position and velocity
//! in the terrain frame, attitude quaternion, body angular velocity), one spin state per
//! wheel when the wheels are motor-driven, two slip states per wheel when the slip is
//! kinematic, and four integrated quantities (motor work, energy dissipated in the soil,
//! path length, ∫ mean slip dt).
//!
//! Per wheel and evaluation: the hub's position from the body pose; the penetration δ of
//! the rim's lowest point below the terrain plane; the contact frame (heading t_x in the
//! terrain plane, lateral t_y, normal n); the hub's velocity (longitudinal u, lateral w);
//! the slip ratio and slip angle; then the contact model's load, drawbar pull, lateral
//! force and resistive torque.
//!
//! Slip with relaxation: the instantaneous kinematic slip s = (rΩ − u)/max(|rΩ|, |u|)
//! (both branches of the paper's Eq. 6) makes the equations stiff at low speed, since the
//! contact then acts as a damper of strength ∂DP/∂s / speed. As in transient tyre models
//! (Pacejka 2012, §7.2), each wheel carries a longitudinal and a lateral slip deflection,
//! q̇_x = (rΩ − u) − (V/σ_r)·q_x with V = max(|rΩ|, |u|), and q̇_y = w − (|u|/σ_r)·q_y; the
//! slip is s = q_x/σ_r and tan β = q_y/σ_r. In steady rolling they equal Eq. 6 and
//! atan(w/|u|) exactly; they settle over the relaxation length σ_r of rolling; at
//! standstill the deflection integrates the slip velocity, like a contact spring. The
//! slip is mirrored (σ = −1) for a wheel spinning backwards, so that driving is s > 0.
//! A traverse that starts at rest with the wheels commanded to turn starts at s = 1, the
//! value Eq. 6 gives at v = 0 for any ω > 0 (`initial_slip`). The soil's action on the wheel is applied as the force
//! F = σ·DP·t_x − F_y·t_y + N·n at the rim's lowest point plus a couple about the axle that
//! makes the total moment about the axle −σ·T (docs/rover.md derives it); N = W + c·δ̇ is
//! the load with the soil's vertical damping, never negative.
//!
//! At standstill (wheel and hub speeds below `V_REG`) the tangential reactions fade out
//! smoothly (C² smoothstep): the terramechanics formulas describe a rolling wheel, and a
//! wheel at rest carries its load without shear. Above `V_REG` (1 mm/s) they apply in full.

use super::body::{Inertia, Quat, Scalar, V3, mat_t_vec, mat_vec};
use super::contact::{Contact, ContactForces, ContactInput};
use super::drive::Drive;
use super::integrate::OdeSystem;
use super::terrain::Terrain;
use crate::model::Invalid;
use crate::params::rover::DriveKind;
use std::cell::RefCell;

/// Speed below which the tangential reactions fade out, m/s.
pub const V_REG: f64 = 1e-3;
/// Largest slip angle magnitude used, rad (|tan β| ≤ 14).
pub const BETA_MAX: f64 = 1.5;
/// Slip ratios are kept inside (−1, 1) by this margin (the paper's braking branch divides
/// by 1 + s).
pub const SLIP_MARGIN: f64 = 1e-9;

/// State layout.
pub mod st {
    pub const R: usize = 0;
    pub const V: usize = 3;
    pub const Q: usize = 6;
    pub const W: usize = 10;
    /// First wheel-spin state (motor drive only).
    pub const SPIN: usize = 13;
}

/// Offsets of the integrated quantities after the dynamic states.
pub mod aux {
    pub const ENERGY: usize = 0;
    pub const DISSIPATED: usize = 1;
    pub const DISTANCE: usize = 2;
    pub const SLIP: usize = 3;
    pub const COUNT: usize = 4;
}

/// One wheel of the layout.
#[derive(Debug, Clone, Copy)]
pub struct WheelGeom<T> {
    /// Hub position relative to the CG, body frame.
    pub hub: V3<T>,
    /// +1 left, −1 right, 0 centre line (for per-side commands).
    pub side: f64,
}

/// What one wheel does at one instant (for records and events).
#[derive(Debug, Clone, Copy)]
pub struct WheelState<T> {
    pub slip: T,
    pub slip_angle: T,
    pub sinkage: T,
    /// Normal load including damping, N.
    pub load: T,
    /// Drawbar pull along the wheel's heading, N.
    pub drawbar: T,
    /// Drive torque at the wheel, N·m.
    pub torque: T,
    /// Wheel speed relative to the chassis, rad/s.
    pub omega: T,
    pub in_contact: bool,
}

impl<T: Scalar> WheelState<T> {
    pub fn zero() -> Self {
        WheelState {
            slip: T::zero(),
            slip_angle: T::zero(),
            sinkage: T::zero(),
            load: T::zero(),
            drawbar: T::zero(),
            torque: T::zero(),
            omega: T::zero(),
            in_contact: false,
        }
    }
}

/// Sums over the wheels.
#[derive(Debug, Clone, Copy)]
pub struct Totals<T> {
    /// Force on the body, terrain frame.
    pub force: V3<T>,
    /// Moment about the CG, terrain frame.
    pub moment: V3<T>,
    /// Mechanical power of the drive, W.
    pub motor_power: T,
    /// Power of the soil's action on the wheels (≤ 0: the soil dissipates), W.
    pub soil_power: T,
    /// Mean slip over the wheels.
    pub mean_slip: T,
}

/// The rover's ODE system for one parameter point.
pub struct Rover<'a, C: Contact, T: Scalar> {
    pub contact: &'a C,
    pub cp: C::Params<T>,
    pub m: T,
    pub inertia: Inertia<T>,
    pub terrain: Terrain<T>,
    pub wheels: Vec<WheelGeom<T>>,
    pub r_w: T,
    /// Vertical damping coefficient per wheel, N·s/m (set after the static solve).
    pub damping: Vec<T>,
    pub drive: Drive<T>,
    /// Slip ratio and slip angle held fixed (the paper's reading), or `None`.
    pub fixed_slip: Option<(T, T)>,
    /// Relaxation length σ_r and the index of the first slip state (kinematic slip).
    pub relax: Option<(T, usize)>,
    /// Heave, roll and pitch frozen.
    pub frozen: bool,
    /// Index of the first integrated quantity in the state.
    pub aux0: usize,
    /// Magnitude of the parameter the derivative parts are taken with respect to (1 for
    /// plain values or a zero parameter).
    pub tangent_scale: f64,
    /// The wheel states of the most recent right-hand side evaluation (the integrators'
    /// last evaluation before each step callback is at the step's end state).
    pub last: RefCell<Vec<WheelState<T>>>,
}

/// The body pose and the wheels' common contact frame at one state.
pub struct Frame<T> {
    pub r: V3<T>,
    pub v: V3<T>,
    pub rot: [[T; 3]; 3],
    /// Angular velocity in the terrain frame.
    pub omega_w: V3<T>,
    /// Axle direction (body y) in the terrain frame.
    pub a: V3<T>,
    /// √(1 − a_z²): the rim's lowest point is r·s_ax below the hub.
    pub s_ax: T,
    /// Downward unit vector in the wheel plane.
    pub d: V3<T>,
    /// Wheel heading in the terrain plane, and its left.
    pub t_x: V3<T>,
    pub t_y: V3<T>,
}

/// One wheel's place at one state.
pub struct Geometry<T> {
    /// Hub relative to the CG, terrain frame.
    pub p_w: V3<T>,
    /// Hub position.
    pub c: V3<T>,
    /// Penetration of the rim's lowest point below the terrain plane (> 0 in contact).
    pub sinkage: T,
    /// The rim's lowest point.
    pub p_c: V3<T>,
    /// Contact point relative to the CG.
    pub arm: V3<T>,
}

impl<T: Scalar> Frame<T> {
    pub fn new(y: &[T]) -> Self {
        let r = V3([y[st::R], y[st::R + 1], y[st::R + 2]]);
        let v = V3([y[st::V], y[st::V + 1], y[st::V + 2]]);
        let q = Quat {
            w: y[st::Q],
            v: V3([y[st::Q + 1], y[st::Q + 2], y[st::Q + 3]]),
        };
        let omega_b = V3([y[st::W], y[st::W + 1], y[st::W + 2]]);
        let rot = q.matrix();
        let omega_w = mat_vec(&rot, &omega_b);
        let a = V3([rot[0][1], rot[1][1], rot[2][1]]);
        let s_ax = (T::one() - a.z() * a.z()).sqrt();
        let inv_s = s_ax.recip();
        let d = V3::new(a.x() * a.z(), a.y() * a.z(), a.z() * a.z() - T::one()).scale(inv_s);
        let t_x = V3::new(a.y() * inv_s, -a.x() * inv_s, T::zero());
        let t_y = V3::new(-t_x.y(), t_x.x(), T::zero());
        Frame {
            r,
            v,
            rot,
            omega_w,
            a,
            s_ax,
            d,
            t_x,
            t_y,
        }
    }

    pub fn geometry(&self, wheel: &WheelGeom<T>, r_w: T) -> Geometry<T> {
        let p_w = mat_vec(&self.rot, &wheel.hub);
        let c = self.r + p_w;
        let sinkage = r_w * self.s_ax - c.z();
        let p_c = c + self.d.scale(r_w);
        Geometry {
            p_w,
            c,
            sinkage,
            p_c,
            arm: p_c - self.r,
        }
    }

    /// Forward speed of the CG (along the body x axis).
    pub fn forward_speed(&self) -> T {
        let ex = V3([self.rot[0][0], self.rot[1][0], self.rot[2][0]]);
        self.v.dot(&ex)
    }
}

/// The slip ratio at the start of a traverse, from Eq. 6 for rim speed `rim` and travel
/// speed `u`; at rest (both 0) the limit for a wheel commanded in direction `command`
/// (s = ±1, just inside the clamp), or 0 without a command.
pub fn initial_slip<T: Scalar>(rim: T, u: T, command: f64) -> T {
    let lim = 1.0 - 2.0 * SLIP_MARGIN;
    let den = max3(abs(rim), abs(u), T::zero());
    if den.re() == 0.0 {
        return T::from(if command > 0.0 {
            lim
        } else if command < 0.0 {
            -lim
        } else {
            0.0
        });
    }
    let s = (rim - u) / den;
    if s.re() > lim {
        T::from(lim)
    } else if s.re() < -lim {
        T::from(-lim)
    } else {
        s
    }
}

fn smoothstep<T: Scalar>(x: T) -> T {
    if x.re() >= 1.0 {
        T::one()
    } else if x.re() <= 0.0 {
        T::zero()
    } else {
        x * x * x * (x * (x * 6.0 - 15.0) + 10.0)
    }
}

fn abs<T: Scalar>(x: T) -> T {
    if x.re() < 0.0 { -x } else { x }
}

fn max3<T: Scalar>(a: T, b: T, c: T) -> T {
    let m = if a.re() >= b.re() { a } else { b };
    if m.re() >= c.re() { m } else { c }
}

impl<C: Contact, T: Scalar> Rover<'_, C, T> {
    /// The number of states.
    pub fn dim(&self) -> usize {
        self.aux0 + aux::COUNT
    }

    fn spins(&self) -> bool {
        self.drive.kind == DriveKind::Motor
    }

    /// Wheel speed relative to the chassis at time t.
    fn wheel_speed(&self, t: f64, y: &[T], i: usize) -> T {
        if self.spins() {
            y[st::SPIN + i]
        } else {
            self.drive.command(t, self.wheels[i].side)
        }
    }

    /// Every wheel's contact at (t, y): per-wheel states into `out` (if given), and the
    /// sums the equations of motion need. Spin accelerations go to `spin_acc`, the rates
    /// of the slip deflections to `defl_rate`.
    pub fn wheels(
        &self,
        t: f64,
        y: &[T],
        mut out: Option<&mut [WheelState<T>]>,
        mut spin_acc: Option<&mut [T]>,
        mut defl_rate: Option<&mut [T]>,
    ) -> Result<Totals<T>, Invalid> {
        let fr = Frame::new(y);
        if fr.s_ax.re().is_nan() || fr.s_ax.re() <= 1e-6 {
            return Err(Invalid::Domain {
                key: "t_end",
                value: t,
                requirement: format!(
                    "the wheel axles stand vertical at t = {t:.4} s (the rover lies on its side, state {:?}): the traverse left the range the model describes",
                    y.iter().map(|v| v.re()).collect::<Vec<_>>()
                ),
            });
        }
        let (v, omega_w, a, d, t_x, t_y) = (fr.v, fr.omega_w, fr.a, fr.d, fr.t_x, fr.t_y);
        let e_z = V3::new(T::zero(), T::zero(), T::one());
        let r_w = self.r_w;
        let nw = self.wheels.len();
        let mut tot = Totals {
            force: V3::zero(),
            moment: V3::zero(),
            motor_power: T::zero(),
            soil_power: T::zero(),
            mean_slip: T::zero(),
        };
        for (i, wheel) in self.wheels.iter().enumerate() {
            let Geometry {
                p_w,
                c: _,
                sinkage,
                p_c: _,
                arm,
            } = fr.geometry(wheel, r_w);
            let omega_rel = self.wheel_speed(t, y, i);
            let v_hub = v + omega_w.cross(&p_w);
            let u = v_hub.dot(&t_x);
            let w = v_hub.dot(&t_y);
            let spin_abs = omega_rel + a.dot(&omega_w);
            let rim = r_w * spin_abs;
            // Slip ratio, slip angle, direction sign and standstill factor.
            let (slip, beta, sigma, fade) = match (self.fixed_slip, self.relax) {
                (Some((s, b)), _) => (s, b, 1.0, T::one()),
                (None, Some((len, q0))) => {
                    // The wheel's direction: its commanded spin relative to the chassis (not
                    // the absolute spin, which the chassis' pitch rate can flip at start-up).
                    let dir = if omega_rel.re() != 0.0 { omega_rel } else { u };
                    let sigma = if dir.re() < 0.0 { -1.0 } else { 1.0 };
                    let (qx, qy) = (y[q0 + 2 * i], y[q0 + 2 * i + 1]);
                    let inv_len = len.recip();
                    if let Some(rate) = defl_rate.as_deref_mut() {
                        let vref = max3(abs(rim), abs(u), T::zero());
                        rate[2 * i] = (rim - u) - vref * inv_len * qx;
                        rate[2 * i + 1] = w - abs(u) * inv_len * qy;
                    }
                    let raw = qx * inv_len * sigma;
                    let lim = 1.0 - SLIP_MARGIN;
                    let s = if raw.re() > lim {
                        T::from(lim)
                    } else if raw.re() < -lim {
                        T::from(-lim)
                    } else {
                        raw
                    };
                    let mut b = (qy * inv_len * sigma).atan();
                    if b.re() > BETA_MAX {
                        b = T::from(BETA_MAX);
                    } else if b.re() < -BETA_MAX {
                        b = T::from(-BETA_MAX);
                    }
                    let fade = smoothstep(max3(abs(rim), abs(u), abs(w)) * (1.0 / V_REG));
                    (s, b, sigma, fade)
                }
                (None, None) => unreachable!("a rover has fixed or relaxed slip"),
            };
            if !(slip.re().is_finite() && beta.re().is_finite() && sinkage.re().is_finite()) {
                return Err(Invalid::Domain {
                    key: "t_end",
                    value: t,
                    requirement: format!(
                        "the state of wheel {i} stopped being finite at t = {t:.4} s (slip {}, slip angle {}, sinkage {}): the traverse left the range the model describes",
                        slip.re(),
                        beta.re(),
                        sinkage.re()
                    ),
                });
            }
            let in_contact = sinkage.re() > 0.0;
            let f = if in_contact {
                self.contact.forces(
                    &self.cp,
                    &ContactInput {
                        sinkage,
                        slip,
                        slip_angle: beta,
                    },
                )?
            } else {
                ContactForces::zero()
            };
            // Velocity of the chassis-fixed point at the contact, and of the rim there.
            let v_pc = v + omega_w.cross(&arm);
            let mut load = f.load;
            if in_contact && !self.frozen {
                // δ̇ = −(velocity of the contact point)·n
                load -= self.damping[i] * v_pc.z();
                if load.re() < 0.0 {
                    load = T::zero();
                }
            }
            let dp = f.drawbar * (fade * sigma);
            let force = t_x.scale(dp) - t_y.scale(f.lateral * (fade * sigma)) + e_z.scale(load);
            // The soil's moment about the axle on the wheel: −σ·T.
            let m_axle = -(f.torque * (fade * sigma));
            let lever = d.scale(r_w);
            let couple = m_axle - lever.cross(&force).dot(&a);
            let moment = arm.cross(&force) + a.scale(couple);
            let torque = if self.spins() {
                let u_cmd = self.drive.command(t, wheel.side);
                let tau = self.drive.motor_torque(u_cmd, omega_rel);
                if let Some(acc) = spin_acc.as_deref_mut() {
                    acc[i] = (tau + m_axle) / self.drive.i_w;
                }
                tau
            } else {
                -m_axle
            };
            let v_rim = v_pc + a.cross(&lever).scale(omega_rel);
            tot.force = tot.force + force;
            tot.moment = tot.moment + moment;
            tot.motor_power += torque * omega_rel;
            tot.soil_power += force.dot(&v_rim) + couple * spin_abs;
            tot.mean_slip += slip;
            if let Some(o) = out.as_deref_mut() {
                o[i] = WheelState {
                    slip,
                    slip_angle: beta,
                    sinkage,
                    load,
                    drawbar: dp,
                    torque,
                    omega: omega_rel,
                    in_contact,
                };
            }
        }
        tot.mean_slip *= 1.0 / nw as f64;
        Ok(tot)
    }

    /// Kinetic energy (body translation and rotation, wheel spin) and potential energy
    /// (gravity, zero at the terrain frame's origin).
    pub fn energies(&self, y: &[T]) -> (T, T) {
        let v = V3([y[st::V], y[st::V + 1], y[st::V + 2]]);
        let omega_b = V3([y[st::W], y[st::W + 1], y[st::W + 2]]);
        let r = V3([y[st::R], y[st::R + 1], y[st::R + 2]]);
        let mut ke = v.dot(&v) * self.m * 0.5 + self.inertia.energy(&omega_b);
        if self.spins() {
            for i in 0..self.wheels.len() {
                ke += y[st::SPIN + i] * y[st::SPIN + i] * self.drive.i_w * 0.5;
            }
        }
        let pe = -(self.terrain.gravity.dot(&r) * self.m);
        (ke, pe)
    }
}

impl<C: Contact, T: Scalar> OdeSystem<T> for Rover<'_, C, T> {
    fn tangent_scale(&self) -> f64 {
        self.tangent_scale
    }

    fn rhs(&self, t: f64, y: &[T], dy: &mut [T]) -> Result<(), Invalid> {
        let nw = self.wheels.len();
        let mut spin = [T::zero(); 8];
        let mut defl = [T::zero(); 16];
        let tot = {
            let mut last = self.last.borrow_mut();
            self.wheels(
                t,
                y,
                Some(&mut last[..]),
                Some(&mut spin[..nw]),
                Some(&mut defl[..2 * nw]),
            )?
        };
        let q = Quat {
            w: y[st::Q],
            v: V3([y[st::Q + 1], y[st::Q + 2], y[st::Q + 3]]),
        };
        let omega_b = V3([y[st::W], y[st::W + 1], y[st::W + 2]]);
        let rot = q.matrix();
        let acc = tot.force.scale(self.m.recip()) + self.terrain.gravity;
        let m_b = mat_t_vec(&rot, &tot.moment);
        let mut alpha = self.inertia.angular_acceleration(&omega_b, &m_b);
        let qd = q.derivative(&omega_b);
        dy[st::R..st::R + 3].copy_from_slice(&y[st::V..st::V + 3]);
        dy[st::V..st::V + 3].copy_from_slice(&acc.0);
        if self.frozen {
            dy[st::R + 2] = T::zero();
            dy[st::V + 2] = T::zero();
            alpha.0[0] = T::zero();
            alpha.0[1] = T::zero();
        }
        dy[st::Q] = qd.w;
        for k in 0..3 {
            dy[st::Q + 1 + k] = qd.v.0[k];
            dy[st::W + k] = alpha.0[k];
        }
        if self.spins() {
            dy[st::SPIN..st::SPIN + nw].copy_from_slice(&spin[..nw]);
        }
        if let Some((_, q0)) = self.relax {
            dy[q0..q0 + 2 * nw].copy_from_slice(&defl[..2 * nw]);
        }
        let a0 = self.aux0;
        dy[a0 + aux::ENERGY] = tot.motor_power;
        dy[a0 + aux::DISSIPATED] = -tot.soil_power;
        // Path length in the terrain plane, regularised at standstill (finite derivative).
        let eps = 1e-9;
        dy[a0 + aux::DISTANCE] =
            (y[st::V] * y[st::V] + y[st::V + 1] * y[st::V + 1] + eps * eps).sqrt() - eps;
        dy[a0 + aux::SLIP] = tot.mean_slip;
        Ok(())
    }
}
