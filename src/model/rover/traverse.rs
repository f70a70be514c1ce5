//! One traverse of the rover: the initial state (at rest or rolling, in static vertical
//! equilibrium on the soil), the integration with its events (stuck, tipped over, target
//! distance reached, end time), records at the requested times from the integrator's
//! dense output, and the per-sample outputs.
//!
//! Everything is generic over the scalar. Decisions (step sizes, events, branches) are
//! taken on real parts; event times that are outputs (the time to the target distance)
//! carry their exact derivative through one Newton correction on the dual dense output.

use super::body::{Inertia, Quat, Scalar, V3};
use super::contact::{Contact, ContactInput};
use super::drive::Drive;
use super::dynamics::{Frame, Rover, WheelGeom, WheelState, aux, initial_slip, st};
use super::integrate::{Flow, Method, Stats, StepView, integrate};
use super::terrain::Terrain;
use super::{RUNNING, RoverModel, WHEEL_COLUMNS, out, trajectory_columns};
use crate::model::Invalid;
use crate::model::wong_reece::brent;
use crate::params::rover::{DriveKind, Vertical};
use std::cell::RefCell;
use std::f64::consts::PI;

/// The result of one traverse.
#[derive(Debug, Clone)]
pub struct Traverse<T> {
    /// Per-sample outputs, in `OUTPUTS` order.
    pub outputs: Vec<T>,
    /// One record per requested time, `trajectory_columns` values each, row-major.
    pub records: Vec<T>,
    pub stats: Stats,
}

/// Wheel positions (x, y) relative to the layout's centre, and each wheel's side.
fn positions<T: Scalar>(n: usize, wheelbase: T, track: T) -> Vec<(T, T, f64)> {
    let (hl, hb) = (wheelbase * 0.5, track * 0.5);
    let z = T::zero();
    match n {
        1 => vec![(z, z, 0.0)],
        2 => vec![(z, hb, 1.0), (z, -hb, -1.0)],
        4 => vec![
            (hl, hb, 1.0),
            (hl, -hb, -1.0),
            (-hl, hb, 1.0),
            (-hl, -hb, -1.0),
        ],
        _ => vec![
            (hl, hb, 1.0),
            (hl, -hb, -1.0),
            (z, hb, 1.0),
            (z, -hb, -1.0),
            (-hl, hb, 1.0),
            (-hl, -hb, -1.0),
        ],
    }
}

/// The state at rest in pose (z, roll, pitch), heading 0.
fn pose_state<T: Scalar>(dim: usize, u: &[T; 3]) -> Vec<T> {
    let mut y = vec![T::zero(); dim];
    y[st::R + 2] = u[0];
    let q = Quat::from_euler(u[1], u[2], T::zero());
    y[st::Q] = q.w;
    y[st::Q + 1..st::Q + 4].copy_from_slice(&q.v.0);
    y
}

/// Residual of vertical equilibrium (no damping, wheels at their initial slips `slips`):
/// [Σ N + m·g_z, M_x, M_y] with the moments of the normal loads about the CG.
fn static_residual<C: Contact, T: Scalar>(
    rover: &Rover<'_, C, T>,
    u: &[T; 3],
    slips: &[T],
) -> Result<[T; 3], Invalid> {
    let y = pose_state(rover.dim(), u);
    let fr = Frame::new(&y);
    let mut fz = T::zero();
    let mut m = V3::zero();
    for (wheel, &slip) in rover.wheels.iter().zip(slips) {
        let g = fr.geometry(wheel, rover.r_w);
        if g.sinkage.re() > 0.0 {
            let f = load_at(rover, g.sinkage, slip)?;
            fz += f;
            m = m + g.arm.cross(&V3::new(T::zero(), T::zero(), f));
        }
    }
    Ok([fz + rover.m * rover.terrain.gravity.z(), m.x(), m.y()])
}

/// A wheel's load at sinkage δ and slip s (no damping, no slip angle).
fn load_at<C: Contact, T: Scalar>(
    rover: &Rover<'_, C, T>,
    sinkage: T,
    slip: T,
) -> Result<T, Invalid> {
    Ok(rover
        .contact
        .forces(
            &rover.cp,
            &ContactInput {
                sinkage,
                slip,
                slip_angle: T::zero(),
            },
        )?
        .load)
}

/// The pose (z, roll, pitch) of vertical equilibrium with the wheels at their initial
/// slips (the loads the dynamics see at t = 0, so that a traverse starts without a jolt):
/// a uniform sinkage by Brent's method first, then Newton on all three (only z when
/// `level`), in the scalar T so that the solution carries its derivatives (implicit
/// function theorem: Newton's update with the real Jacobian converges the dual parts too).
fn static_pose<C: Contact, T: Scalar>(
    rover: &Rover<'_, C, T>,
    level: bool,
    slips: &[T],
) -> Result<[T; 3], Invalid> {
    let nw = rover.wheels.len() as f64;
    let weight = -(rover.m * rover.terrain.gravity.z());
    let w_re = weight.re();
    let r = rover.r_w.re();
    if w_re <= 0.0 {
        return Err(Invalid::Domain {
            key: "grade",
            value: 0.0,
            requirement:
                "gravity must press the rover onto the terrain (|grade|, |side slope| < 90°)".into(),
        });
    }
    let _ = nw;
    let mut f = |delta: f64| -> Result<f64, Invalid> {
        let mut total = 0.0;
        for &s in slips {
            total += load_at(rover, T::from(delta), T::from(s.re()))?.re();
        }
        Ok(total - w_re)
    };
    let (a, b) = (1e-12 * r, r * (1.0 - 1e-6));
    let fa = f(a)?;
    let fb = f(b).unwrap_or(f64::NAN);
    if fb.is_nan() || fb <= 0.0 {
        return Err(Invalid::Domain {
            key: "w_r",
            value: r,
            requirement: format!(
                "no static sinkage: the wheels cannot carry the rover's weight ({w_re:.4} N) before sinking to their axles on this soil"
            ),
        });
    }
    let delta0 = brent(&mut f, a, b, fa, fb, 1e-15 * r, 1e-13 * w_re, 300)?;
    let hub_z = rover.wheels[0].hub.z();
    let mut u = [rover.r_w - T::from(delta0) - hub_z, T::zero(), T::zero()];
    let dims = if level { 1 } else { 3 };
    let scale = [w_re, w_re * r, w_re * r];
    let steps = [1e-7 * r, 1e-7, 1e-7];
    let mut converged = 0;
    for _ in 0..80 {
        let res = static_residual(rover, &u, slips)?;
        let norm = (0..dims)
            .map(|k| (res[k].re() / scale[k]).abs())
            .fold(0.0, f64::max);
        if norm < 1e-13 {
            converged += 1;
            if converged > 2 {
                return Ok(u);
            }
        }
        // Real Jacobian by central differences.
        let mut jac = [[0.0; 3]; 3];
        for k in 0..dims {
            let mut up = u;
            let mut dn = u;
            up[k] += steps[k];
            dn[k] -= steps[k];
            let (rp, rm) = (
                static_residual(rover, &up, slips)?,
                static_residual(rover, &dn, slips)?,
            );
            for i in 0..dims {
                jac[i][k] = (rp[i].re() - rm[i].re()) / (2.0 * steps[k]);
            }
        }
        let delta = solve(&jac, &res, dims).ok_or_else(|| Invalid::Domain {
            key: "cg_z",
            value: 0.0,
            requirement: "the static equilibrium of the rover on the soil is singular".into(),
        })?;
        for k in 0..dims {
            u[k] -= delta[k];
        }
    }
    Err(Invalid::Domain {
        key: "m",
        value: rover.m.re(),
        requirement:
            "no static equilibrium of the rover on the soil was found (Newton did not converge)"
                .into(),
    })
}

/// Solve the leading `n`×`n` block of J·Δ = r (real J, scalar r).
fn solve<T: Scalar>(j: &[[f64; 3]; 3], r: &[T; 3], n: usize) -> Option<[T; 3]> {
    let z = T::zero();
    if n == 1 {
        return (j[0][0] != 0.0).then(|| [r[0] * (1.0 / j[0][0]), z, z]);
    }
    let c = |a: usize, b: usize, c: usize, d: usize| j[a][b] * j[c][d] - j[a][d] * j[c][b];
    // Adjugate (transposed cofactors).
    let adj = [
        [c(1, 1, 2, 2), -c(0, 1, 2, 2), c(0, 1, 1, 2)],
        [-c(1, 0, 2, 2), c(0, 0, 2, 2), -c(0, 0, 1, 2)],
        [c(1, 0, 2, 1), -c(0, 0, 2, 1), c(0, 0, 1, 1)],
    ];
    let det = j[0][0] * adj[0][0] + j[0][1] * adj[1][0] + j[0][2] * adj[2][0];
    if det == 0.0 || !det.is_finite() {
        return None;
    }
    Some(std::array::from_fn(|i| {
        (r[0] * adj[i][0] + r[1] * adj[i][1] + r[2] * adj[i][2]) * (1.0 / det)
    }))
}

fn wrap(a: f64) -> f64 {
    a - 2.0 * PI * (a / (2.0 * PI)).round()
}

fn tmax<T: Scalar>(a: T, b: T) -> T {
    if b.re() > a.re() { b } else { a }
}

fn tabs<T: Scalar>(a: T) -> T {
    if a.re() < 0.0 { -a } else { a }
}

/// What the step callback carries from step to step.
struct Track<T> {
    /// Unwrapped heading and the raw yaw it was last updated with.
    heading: T,
    yaw_prev: T,
    slip_max: T,
    sinkage_max: T,
    tilt_max: T,
    stuck_timer: f64,
    stuck: bool,
    tipped: bool,
    t_target: Option<T>,
}

impl<T: Scalar> Track<T> {
    /// Heading at a state with raw yaw `yaw`, continued from the last update.
    fn heading_at(&self, yaw: T) -> T {
        let d = yaw - self.yaw_prev;
        let k = (d.re() - wrap(d.re())) / (2.0 * PI);
        self.heading + d - 2.0 * PI * k
    }
}

/// Simulate one traverse of `model` at parameters `x`, with records at `times`.
pub fn simulate<C: Contact, T: Scalar>(
    model: &RoverModel,
    contact: &C,
    x: &[T],
    times: &[f64],
) -> Result<Traverse<T>, Invalid> {
    let o = &model.options;
    let ix = &model.layout.ix;
    let v = o.variant;
    let nw = o.wheels;
    let cg = [x[ix.cg[0]], x[ix.cg[1]], x[ix.cg[2]]];
    let wheels: Vec<WheelGeom<T>> = positions(nw, x[ix.wheelbase], x[ix.track])
        .into_iter()
        .map(|(px, py, side)| WheelGeom {
            hub: V3::new(px - cg[0], py - cg[1], -cg[2]),
            side,
        })
        .collect();
    let inertia =
        Inertia::new(std::array::from_fn(|k| x[ix.inertia[k]])).ok_or_else(|| Invalid::Domain {
            key: "I_xy",
            value: x[ix.inertia[3]].re(),
            requirement: "the inertia tensor must be positive definite".into(),
        })?;
    let drive = Drive::new(v.drive, ix, x);
    let spins = v.drive == DriveKind::Motor;
    let q0 = st::SPIN + if spins { nw } else { 0 };
    let relax = ix.relax_length.map(|k| (x[k], q0));
    let aux0 = q0 + if relax.is_some() { 2 * nw } else { 0 };
    let mut rover = Rover {
        contact,
        cp: contact.params(x),
        m: x[ix.m],
        inertia,
        terrain: Terrain::new(ix, x),
        wheels,
        r_w: x[ix.w_r],
        damping: vec![T::zero(); nw],
        drive,
        fixed_slip: ix.s.map(|s| (x[s], x[ix.beta.expect("beta with s")])),
        relax,
        frozen: v.vertical == Vertical::Frozen,
        aux0,
        tangent_scale: {
            let s = x
                .iter()
                .filter(|v| v.tangent() != 0.0)
                .map(|v| v.re().abs())
                .fold(0.0, f64::max);
            if s > 0.0 && s.is_finite() { s } else { 1.0 }
        },
        last: RefCell::new(vec![WheelState::zero(); nw]),
    };

    // Initial slips: Eq. 6 at the initial speed (s = 1 for wheels commanded to turn at
    // rest), or the fixed slip.
    let v0 = x[ix.v0];
    let slips: Vec<T> = (0..nw)
        .map(|i| match rover.fixed_slip {
            Some((s, _)) => s,
            None => {
                let side = rover.wheels[i].side;
                let omega_rel = if spins {
                    v0 / rover.r_w
                } else {
                    rover.drive.command(0.0, side)
                };
                let command = rover.drive.command(o.t_end, side).re();
                initial_slip(rover.r_w * omega_rel, v0, command)
            }
        })
        .collect();
    // Initial pose.
    let pose = match ix.theta_en {
        // Fixed angles (paper contact, vertical frozen): the sinkage the angle implies.
        Some(ten) => {
            let delta = rover.r_w * (T::one() - x[ten].cos());
            [
                rover.r_w - delta - rover.wheels[0].hub.z(),
                T::zero(),
                T::zero(),
            ]
        }
        None => static_pose(&rover, rover.frozen, &slips)?,
    };
    let mut y = pose_state(rover.dim(), &pose);
    // Each wheel's vertical stiffness at its initial sinkage: the damping ζ of its share
    // of the heave mode, and the stability limit of a fixed step.
    if !rover.frozen {
        let zeta = x[ix.zeta_z.expect("zeta_z with dynamic vertical")];
        let fr = Frame::new(&y);
        let share = rover.m * (1.0 / nw as f64);
        for (i, &s0) in slips.iter().enumerate() {
            let d = fr.geometry(&rover.wheels[i], rover.r_w).sinkage;
            let eta = 1e-5;
            let k = (load_at(&rover, d * (1.0 + eta), s0)? - load_at(&rover, d * (1.0 - eta), s0)?)
                / (d * (2.0 * eta));
            rover.damping[i] = if k.re() > 0.0 {
                (k * share).sqrt() * zeta * 2.0
            } else {
                T::zero()
            };
            let omega = (k.re().max(0.0) / share.re()).sqrt();
            if let Method::Rk4 { dt } = o.method
                && dt * omega > 2.0
            {
                // Beyond the explicit method's stability limit the run would blow up:
                // refuse it with the step that would work.
                return Err(Invalid::Domain {
                    key: "dt",
                    value: dt,
                    requirement: format!(
                        "the soil's vertical stiffness under a wheel ({:.4e} N/m at sinkage {:.3e} m) gives a heave frequency of {omega:.1} rad/s; RK4 is stable for dt ≤ 2/ω = {:.2e} s: lower dt or use the adaptive integrator",
                        k.re(),
                        d.re(),
                        2.0 / omega
                    ),
                });
            }
        }
    }
    if let Method::Rk4 { dt } = o.method
        && spins
    {
        let tau = rover.drive.i_w.re() * rover.drive.omega_0.re() / rover.drive.tau_stall.re();
        if dt > 2.0 * tau {
            return Err(Invalid::Domain {
                key: "dt",
                value: dt,
                requirement: format!(
                    "the motor's spin time constant I_w·ω_0/τ_s = {tau:.3e} s is too short for the step; RK4 is stable for dt ≤ {:.2e} s: lower dt, use the adaptive integrator, or include the gear train's reflected inertia in I_w",
                    2.0 * tau
                ),
            });
        }
    }
    // Initial speed along the heading.
    y[st::V] = v0;
    if spins {
        for i in 0..nw {
            y[st::SPIN + i] = v0 / rover.r_w;
        }
    }
    // Slip deflections at the initial slips.
    if let Some((len, q0)) = rover.relax {
        for (i, &s0) in slips.iter().enumerate() {
            y[q0 + 2 * i] = s0 * len;
        }
    }
    let y0 = y.clone();
    let (ke0, pe0) = rover.energies(&y0);

    let cols = trajectory_columns(nw);
    let ncol = cols.len();
    let mut records: Vec<T> = Vec::with_capacity(times.len() * ncol);
    let mut ws = vec![WheelState::zero(); nw];
    // Initial wheel states (also the running maxima's start).
    rover.wheels(0.0, &y0, Some(&mut ws), None, None)?;
    let q0 = Quat {
        w: y0[st::Q],
        v: V3([y0[st::Q + 1], y0[st::Q + 2], y0[st::Q + 3]]),
    };
    let (roll0, pitch0, yaw0) = q0.euler();
    let mut track = Track {
        heading: T::zero(),
        yaw_prev: yaw0,
        slip_max: ws
            .iter()
            .map(|w| w.slip)
            .fold(T::from(f64::NEG_INFINITY), tmax),
        sinkage_max: ws
            .iter()
            .map(|w| w.sinkage)
            .fold(T::from(f64::NEG_INFINITY), tmax),
        tilt_max: tmax(tabs(roll0), tabs(pitch0)),
        stuck_timer: 0.0,
        stuck: false,
        tipped: false,
        t_target: None,
    };
    let ev = &o.events;
    let dist = aux0 + aux::DISTANCE;
    let mut next_time = 0usize;
    let mut stop: Option<(f64, Vec<T>)> = None;
    let mut tmp = vec![T::zero(); y.len()];

    // A record at time t and state s.
    let record = |rover: &Rover<'_, C, T>,
                  t: f64,
                  s: &[T],
                  track: &Track<T>,
                  t_stop: Option<f64>,
                  ws: &mut [WheelState<T>],
                  rec: &mut Vec<T>|
     -> Result<(), Invalid> {
        let tot = rover.wheels(t, s, Some(ws), None, None)?;
        let fr = Frame::new(s);
        let q = Quat {
            w: s[st::Q],
            v: V3([s[st::Q + 1], s[st::Q + 2], s[st::Q + 3]]),
        };
        let (roll, pitch, yaw) = q.euler();
        let l = s[aux0 + aux::DISTANCE];
        let e = s[aux0 + aux::ENERGY];
        let ended = t_stop.is_some_and(|ts| t >= ts);
        let mut row = [T::zero(); out::COUNT];
        row[out::X] = s[st::R];
        row[out::Y] = s[st::R + 1];
        row[out::Z] = s[st::R + 2];
        row[out::DISTANCE] = l;
        row[out::HEADING] = track.heading_at(yaw);
        row[out::ROLL] = roll;
        row[out::PITCH] = pitch;
        row[out::SPEED] = fr.forward_speed();
        row[out::SLIP_MEAN] = if t > 0.0 {
            s[aux0 + aux::SLIP] * (1.0 / t)
        } else {
            tot.mean_slip
        };
        row[out::SLIP_MAX] = ws.iter().map(|w| w.slip).fold(track.slip_max, tmax);
        row[out::SINKAGE_MAX] = ws.iter().map(|w| w.sinkage).fold(track.sinkage_max, tmax);
        row[out::ENERGY] = e;
        row[out::ENERGY_PER_M] = e / tmax(l, T::from(1e-9));
        row[out::DISSIPATED] = s[aux0 + aux::DISSIPATED];
        row[out::REACHED] = T::from(f64::from(u8::from(
            track.t_target.is_some_and(|tt| tt.re() <= t),
        )));
        row[out::STUCK] = T::from(f64::from(u8::from(ended && track.stuck)));
        row[out::TIPPED] = T::from(f64::from(u8::from(ended && track.tipped)));
        row[out::TILT_MAX] = tmax(track.tilt_max, tmax(tabs(roll), tabs(pitch)));
        for &k in &RUNNING {
            rec.push(row[k]);
        }
        rec.extend_from_slice(&s[st::V..st::V + 3]);
        rec.extend_from_slice(&s[st::W..st::W + 3]);
        for stem in 0..WHEEL_COLUMNS.len() {
            for w in ws.iter() {
                rec.push(match stem {
                    0 => w.slip,
                    1 => w.slip_angle,
                    2 => w.sinkage,
                    3 => w.load,
                    4 => w.drawbar,
                    _ => w.torque,
                });
            }
        }
        Ok(())
    };

    while next_time < times.len() && times[next_time] <= 0.0 {
        record(&rover, 0.0, &y0, &track, None, &mut ws, &mut records)?;
        next_time += 1;
    }

    let stats = integrate(
        &rover,
        &o.method,
        0.0,
        &mut y,
        o.t_end,
        |step: &StepView<'_, T>| {
            let (t0, t1) = (step.t0, step.t1);
            // 1. Events at the step's end.
            let fr = Frame::new(step.y1);
            let speed = fr.forward_speed().re();
            let last = rover.last.borrow().clone();
            let contact_slips: Vec<f64> = last
                .iter()
                .filter(|w| w.in_contact)
                .map(|w| w.slip.re())
                .collect();
            let mean_slip = if contact_slips.is_empty() {
                0.0
            } else {
                contact_slips.iter().sum::<f64>() / contact_slips.len() as f64
            };
            if !contact_slips.is_empty()
                && speed < ev.stuck_speed
                && mean_slip.abs() > ev.stuck_slip
            {
                track.stuck_timer += t1 - t0;
            } else {
                track.stuck_timer = 0.0;
            }
            let q1 = Quat {
                w: step.y1[st::Q],
                v: V3([step.y1[st::Q + 1], step.y1[st::Q + 2], step.y1[st::Q + 3]]),
            };
            let (roll1, pitch1, yaw1) = q1.euler();
            if roll1.re().abs() > ev.tip_roll || pitch1.re().abs() > ev.tip_pitch {
                track.tipped = true;
                stop = Some((t1, step.y1.to_vec()));
            } else if track.stuck_timer >= ev.stuck_time {
                track.stuck = true;
                stop = Some((t1, step.y1.to_vec()));
            }
            // 2. The target distance, located on the dense output.
            if track.t_target.is_none() && step.y1[dist].re() >= ev.target_distance {
                let (mut lo, mut hi) = (t0, t1);
                for _ in 0..60 {
                    let mid = 0.5 * (lo + hi);
                    step.interpolate(mid, &mut tmp);
                    if tmp[dist].re() >= ev.target_distance {
                        hi = mid;
                    } else {
                        lo = mid;
                    }
                }
                step.interpolate(hi, &mut tmp);
                let slope = step.slope(hi, dist).re();
                let t_hit = if slope > 0.0 {
                    T::from(hi) - (tmp[dist] - ev.target_distance) * (1.0 / slope)
                } else {
                    T::from(hi)
                };
                track.t_target = Some(t_hit);
                if ev.stop_at_target && stop.as_ref().is_none_or(|s| hi <= s.0) {
                    stop = Some((hi, tmp.clone()));
                }
            }
            // 3. Records inside the step (up to the stop).
            let t_stop = stop.as_ref().map(|s| s.0);
            let upto = t_stop.unwrap_or(t1).min(t1);
            while next_time < times.len() && times[next_time] <= upto {
                let t = times[next_time];
                step.interpolate(t, &mut tmp);
                record(&rover, t, &tmp, &track, t_stop, &mut ws, &mut records)?;
                next_time += 1;
            }
            // 4. Running maxima and heading at the step's end.
            for w in &last {
                track.slip_max = tmax(track.slip_max, w.slip);
                track.sinkage_max = tmax(track.sinkage_max, w.sinkage);
            }
            track.tilt_max = tmax(track.tilt_max, tmax(tabs(roll1), tabs(pitch1)));
            track.heading = track.heading_at(yaw1);
            track.yaw_prev = yaw1;
            Ok(if stop.is_some() {
                Flow::Stop
            } else {
                Flow::Continue
            })
        },
    )?;

    let (t_stop, y_f) = match stop.take() {
        Some((t, s)) => (t, s),
        None => (o.t_end, y.clone()),
    };
    // Records after the traverse ended: the final state, held.
    if next_time < times.len() {
        let mut last_rec = Vec::with_capacity(ncol);
        record(
            &rover,
            t_stop,
            &y_f,
            &track,
            Some(t_stop),
            &mut ws,
            &mut last_rec,
        )?;
        while next_time < times.len() {
            records.extend_from_slice(&last_rec);
            next_time += 1;
        }
    }

    // Outputs.
    let mut fin = Vec::with_capacity(ncol);
    record(
        &rover,
        t_stop,
        &y_f,
        &track,
        Some(t_stop),
        &mut ws,
        &mut fin,
    )?;
    let mut outputs = vec![T::zero(); out::COUNT];
    for (j, &k) in RUNNING.iter().enumerate() {
        outputs[k] = fin[j];
    }
    let (ke, pe) = rover.energies(&y_f);
    let e = y_f[aux0 + aux::ENERGY];
    let d = y_f[aux0 + aux::DISSIPATED];
    outputs[out::T_TARGET] = track.t_target.unwrap_or(T::from(o.t_end));
    outputs[out::T_STOP] = T::from(t_stop);
    outputs[out::ENERGY_RESIDUAL] = e - d - (ke - ke0) - (pe - pe0);
    Ok(Traverse {
        outputs,
        records,
        stats,
    })
}
