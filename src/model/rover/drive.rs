//! Drive commands of the rover: commanded wheel speeds (an ideal speed controller) or a
//! DC-motor torque–speed law per wheel, each with a linear ramp (from rest, or for a speed
//! drive from the initial rolling speed) and a left/right difference for skid-steer turns.

use super::body::Scalar;
use crate::params::rover::{DriveKind, Ix};

/// The drive of one traverse, with its parameters.
#[derive(Debug, Clone, Copy)]
pub struct Drive<T> {
    pub kind: DriveKind,
    /// Mean command: wheel speed in rad/s (speed drive) or voltage fraction (motor drive).
    pub mean: T,
    /// Right minus left command.
    pub diff: T,
    pub t_ramp: T,
    /// Where the ramp starts: the rolling speed v0/r for a speed drive (0 from rest), 0 for
    /// a motor drive.
    pub start: T,
    /// Motor stall torque and no-load speed at the wheel (motor drive only).
    pub tau_stall: T,
    pub omega_0: T,
    /// Spin inertia of one wheel (motor drive only).
    pub i_w: T,
}

impl<T: Scalar> Drive<T> {
    pub fn new(kind: DriveKind, ix: &Ix, x: &[T]) -> Self {
        let start = match kind {
            DriveKind::Speed => x[ix.v0] / x[ix.w_r],
            DriveKind::Motor => T::zero(),
        };
        let get = |i: Option<usize>| i.map(|i| x[i]).unwrap_or(T::zero());
        let (mean, diff) = match kind {
            DriveKind::Speed => (get(ix.omega), get(ix.d_omega)),
            DriveKind::Motor => (get(ix.duty), get(ix.d_duty)),
        };
        Drive {
            kind,
            mean,
            diff,
            t_ramp: x[ix.t_ramp],
            start,
            tau_stall: get(ix.tau_stall),
            omega_0: get(ix.omega_0),
            i_w: get(ix.i_w),
        }
    }

    /// The ramp factor at time t: t/t_ramp until t_ramp, then 1 (1 throughout for t_ramp = 0).
    pub fn ramp(&self, t: f64) -> T {
        let tr = self.t_ramp.re();
        if tr <= 0.0 || t >= tr {
            T::one()
        } else {
            self.t_ramp.recip() * t
        }
    }

    /// The command of a wheel on `side` (+1 left, −1 right, 0 on the centre line) at time
    /// t: from `start` to the side's command along the ramp.
    pub fn command(&self, t: f64, side: f64) -> T {
        let c = if side > 0.0 {
            self.mean - self.diff * 0.5
        } else if side < 0.0 {
            self.mean + self.diff * 0.5
        } else {
            self.mean
        };
        self.start + (c - self.start) * self.ramp(t)
    }

    /// The DC motor's torque at the wheel for voltage fraction `u` and wheel speed `omega`
    /// (relative to the chassis): τ = τ_s·(u − ω/ω_0).
    pub fn motor_torque(&self, u: T, omega: T) -> T {
        self.tau_stall * (u - omega / self.omega_0)
    }
}
