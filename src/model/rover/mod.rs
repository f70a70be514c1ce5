//! The `rover` model: a time-stepped multi-wheel rover on deformable soil — the paper's
//! 12-state model (3-D position, linear velocity, orientation, angular velocity), with
//! slip, sinkage and forces that evolve along a traverse.
//!
//! Rooms: `body` (3-D rigid-body math), `contact` (the wheel–soil `Contact` trait and its
//! two implementations, `paper-2023` and `wong-reece`), `drive` (speed commands and DC
//! motors), `terrain` (a plane with grade and side slope, gravity), `dynamics` (the
//! equations of motion), `integrate` (RK4 and Dormand–Prince 5(4) with dense output),
//! `traverse` (initial static equilibrium, events, records, outputs).
//!
//! Like every model here it is pure and generic over the scalar: `evaluate` runs the
//! traverse in f64, `derivative` runs the same code in dual numbers, giving exact
//! derivatives of every output (and of every record along the trajectory) with respect to
//! every parameter. docs/rover.md documents the physics, the options and the tests.

pub mod body;
pub mod contact;
pub mod drive;
pub mod dynamics;
pub mod integrate;
pub mod terrain;
pub mod traverse;

use super::paper::{GrouserCount, PaperOptions};
use super::wong_reece::WongReeceOptions;
use super::{Invalid, Model, OutputSpec, Smoothness, check_finite};
use crate::params::Registry;
use crate::params::rover::{ContactKind, RoverLayout, Variant, layout};
use contact::{PaperContact, WongContact};
use integrate::Method;
use num_dual::Dual64;
use std::collections::HashMap;
use std::sync::{Mutex, OnceLock};

/// Events that end a traverse early, and the target distance.
#[derive(Debug, Clone, PartialEq)]
pub struct Events {
    /// Stuck: forward speed below `stuck_speed` while the wheels' mean slip exceeds
    /// `stuck_slip` in magnitude (spinning in place, or a rover sliding down a slope it
    /// cannot climb and slewing round), for `stuck_time` seconds without a break.
    pub stuck_speed: f64,
    pub stuck_slip: f64,
    pub stuck_time: f64,
    /// Tipped over: |roll| or |pitch| beyond these, rad.
    pub tip_roll: f64,
    pub tip_pitch: f64,
    /// The distance whose reaching time is an output, m.
    pub target_distance: f64,
    /// End the traverse when the target distance is reached.
    pub stop_at_target: bool,
}

impl Default for Events {
    fn default() -> Self {
        Events {
            stuck_speed: 0.01,
            stuck_slip: 0.9,
            stuck_time: 1.0,
            tip_roll: 1.0,
            tip_pitch: 1.0,
            target_distance: 0.5,
            stop_at_target: false,
        }
    }
}

/// The contact model's own options.
#[derive(Debug, Clone, PartialEq)]
pub enum ContactOptions {
    Paper(PaperOptions),
    WongReece(WongReeceOptions),
}

/// Options of the `rover` model.
#[derive(Debug, Clone, PartialEq)]
pub struct RoverOptions {
    pub variant: Variant,
    pub contact: ContactOptions,
    /// Number of wheels: 1 (at the CG), 2 (one axle), 4 or 6 (two or three axles).
    pub wheels: usize,
    pub method: Method,
    /// Length of the traverse, s.
    pub t_end: f64,
    pub events: Events,
}

/// Default fixed step of RK4, s (see docs/rover.md for its convergence study).
pub const DEFAULT_DT: f64 = 0.005;

/// The default integrator: Dormand–Prince 5(4) at rtol 1e-6 (docs/rover.md: within 2e-9
/// of a 1e-11 reference on the default traverse, faster than RK4 at 5 ms, which the
/// start-up's kinks hold to 1e-6).
pub const DEFAULT_METHOD: Method = Method::Dopri5 {
    rtol: 1e-6,
    atol: 1e-9,
    h_max: 0.1,
    h_init: 1e-3,
};

/// Default Gauss–Legendre nodes per σ region of the rover's Wong–Reece contact: within
/// about 1e-9 of 20 nodes on the default traverse (docs/rover.md), well inside the
/// integrator's tolerance.
pub const DEFAULT_CONTACT_NODES: usize = 10;

impl RoverOptions {
    /// The default options for a variant: four wheels, Wong–Reece defaults (with
    /// `DEFAULT_CONTACT_NODES`) or the paper's best-supported reading, `DEFAULT_METHOD`, a
    /// 10 s traverse.
    pub fn new(variant: Variant) -> Self {
        let contact = match variant.contact {
            // The literal reading adds the whole normal force to the drawbar pull, which
            // drives a dynamic traverse away; the best-supported reading projects it.
            ContactKind::Paper => ContactOptions::Paper(PaperOptions::best_supported()),
            ContactKind::WongReece(form) => ContactOptions::WongReece(WongReeceOptions {
                form,
                nodes: DEFAULT_CONTACT_NODES,
                ..WongReeceOptions::default()
            }),
        };
        RoverOptions {
            variant,
            contact,
            wheels: 4,
            method: DEFAULT_METHOD,
            t_end: 10.0,
            events: Events::default(),
        }
    }
}

/// The wheel names of a layout.
pub fn wheel_names(wheels: usize) -> &'static [&'static str] {
    match wheels {
        1 => &["w"],
        2 => &["l", "r"],
        4 => &["fl", "fr", "rl", "rr"],
        6 => &["fl", "fr", "ml", "mr", "rl", "rr"],
        _ => &[],
    }
}

/// Wheel counts the model supports.
pub const WHEEL_COUNTS: [usize; 4] = [1, 2, 4, 6];

macro_rules! o {
    ($key:literal, $unit:literal, $desc:literal) => {
        OutputSpec {
            key: $key,
            unit: $unit,
            description: $desc,
        }
    };
}

/// Outputs of `rover`, in order (per sample).
pub static OUTPUTS: [OutputSpec; 21] = [
    o!("x", "m", "final CG position along the initial heading"),
    o!("y", "m", "final CG position to the initial left"),
    o!("z", "m", "final CG height above the terrain plane"),
    o!(
        "distance",
        "m",
        "path length of the CG in the terrain plane"
    ),
    o!("heading", "rad", "change of heading (yaw), unwrapped"),
    o!("roll", "rad", "final roll"),
    o!("pitch", "rad", "final pitch (positive nose down)"),
    o!("speed", "m/s", "final forward speed of the CG"),
    o!(
        "slip_mean",
        "1",
        "time average of the wheels' mean slip ratio"
    ),
    o!(
        "slip_max",
        "1",
        "largest slip ratio of any wheel (at step ends)"
    ),
    o!(
        "sinkage_max",
        "m",
        "largest sinkage of any wheel (at step ends)"
    ),
    o!("energy", "J", "mechanical work of the drive: ∫ Σ τ·ω dt"),
    o!("energy_per_m", "J/m", "energy per metre of path"),
    o!(
        "dissipated",
        "J",
        "energy dissipated in the soil (from the contact forces)"
    ),
    o!(
        "t_target",
        "s",
        "time the path length reached the target distance (the end time if never)"
    ),
    o!(
        "reached",
        "1",
        "1 if the target distance was reached, else 0"
    ),
    o!("stuck", "1", "1 if the traverse ended stuck, else 0"),
    o!("tipped", "1", "1 if the rover tipped over, else 0"),
    o!("t_stop", "s", "time the traverse ended (end time or event)"),
    o!(
        "tilt_max",
        "rad",
        "largest |roll| or |pitch| (at step ends)"
    ),
    o!(
        "energy_residual",
        "J",
        "energy balance: work of the drive − ΔKE − ΔPE − dissipated (0 up to integration error)"
    ),
];

/// Output positions.
pub mod out {
    pub const X: usize = 0;
    pub const Y: usize = 1;
    pub const Z: usize = 2;
    pub const DISTANCE: usize = 3;
    pub const HEADING: usize = 4;
    pub const ROLL: usize = 5;
    pub const PITCH: usize = 6;
    pub const SPEED: usize = 7;
    pub const SLIP_MEAN: usize = 8;
    pub const SLIP_MAX: usize = 9;
    pub const SINKAGE_MAX: usize = 10;
    pub const ENERGY: usize = 11;
    pub const ENERGY_PER_M: usize = 12;
    pub const DISSIPATED: usize = 13;
    pub const T_TARGET: usize = 14;
    pub const REACHED: usize = 15;
    pub const STUCK: usize = 16;
    pub const TIPPED: usize = 17;
    pub const T_STOP: usize = 18;
    pub const TILT_MAX: usize = 19;
    pub const ENERGY_RESIDUAL: usize = 20;
    pub const COUNT: usize = 21;
}

/// Outputs that are also trajectory columns (their running values at each record time).
pub const RUNNING: [usize; 18] = [
    out::X,
    out::Y,
    out::Z,
    out::DISTANCE,
    out::HEADING,
    out::ROLL,
    out::PITCH,
    out::SPEED,
    out::SLIP_MEAN,
    out::SLIP_MAX,
    out::SINKAGE_MAX,
    out::ENERGY,
    out::ENERGY_PER_M,
    out::DISSIPATED,
    out::REACHED,
    out::STUCK,
    out::TIPPED,
    out::TILT_MAX,
];

/// Instantaneous state columns of a record, after the running outputs.
pub const STATE_COLUMNS: [OutputSpec; 6] = [
    o!("vx", "m/s", "CG velocity along x (terrain frame)"),
    o!("vy", "m/s", "CG velocity along y (terrain frame)"),
    o!("vz", "m/s", "CG velocity along z (terrain frame)"),
    o!("wx", "rad/s", "body roll rate"),
    o!("wy", "rad/s", "body pitch rate"),
    o!("wz", "rad/s", "body yaw rate"),
];

/// Per-wheel columns of a record: (key stem, unit, description).
pub const WHEEL_COLUMNS: [(&str, &str, &str); 6] = [
    ("slip", "1", "slip ratio"),
    ("slip_angle", "rad", "slip angle"),
    ("sinkage", "m", "sinkage"),
    ("load", "N", "normal load (with damping)"),
    ("DP", "N", "drawbar pull"),
    ("torque", "N·m", "drive torque"),
];

/// The trajectory columns of a rover with `wheels` wheels, built once per count.
pub fn trajectory_columns(wheels: usize) -> &'static [OutputSpec] {
    static CACHE: OnceLock<Mutex<HashMap<usize, &'static [OutputSpec]>>> = OnceLock::new();
    let cache = CACHE.get_or_init(|| Mutex::new(HashMap::new()));
    let mut guard = cache.lock().unwrap_or_else(|e| e.into_inner());
    guard.entry(wheels).or_insert_with(|| {
        let mut cols: Vec<OutputSpec> = RUNNING.iter().map(|&k| OUTPUTS[k]).collect();
        cols.extend(STATE_COLUMNS);
        for stem in WHEEL_COLUMNS {
            for name in wheel_names(wheels) {
                let key: &'static str = Box::leak(format!("{}_{name}", stem.0).into_boxed_str());
                let description: &'static str =
                    Box::leak(format!("{} of wheel {name}", stem.2).into_boxed_str());
                cols.push(OutputSpec {
                    key,
                    unit: stem.1,
                    description,
                });
            }
        }
        Box::leak(cols.into_boxed_slice())
    })
}

/// The contact model in force (enum dispatch; the traverse is generic over it).
///
/// One per model, never in a collection, and read in the traverse's innermost loop: the
/// paper contact's size (it holds the whole `paper-2023` model) is
/// kept inline rather than behind a box.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone)]
pub enum ContactModel {
    Paper(PaperContact),
    WongReece(WongContact),
}

/// The rover model with its options.
#[derive(Debug, Clone)]
pub struct RoverModel {
    pub options: RoverOptions,
    pub layout: RoverLayout,
    contact: ContactModel,
}

impl RoverModel {
    pub fn new(options: RoverOptions) -> RoverModel {
        let layout = layout(options.variant);
        let contact = match &options.contact {
            ContactOptions::Paper(o) => ContactModel::Paper(PaperContact::new(o.clone(), &layout)),
            ContactOptions::WongReece(o) => {
                ContactModel::WongReece(WongContact::new(o.clone(), &layout))
            }
        };
        RoverModel {
            options,
            layout,
            contact,
        }
    }

    /// Per-parameter domains and the constraints that do not need a traverse.
    pub fn check_params(&self, x: &[f64]) -> Result<(), Invalid> {
        for (spec, &v) in self.layout.registry.specs.iter().zip(x) {
            if !spec.domain.contains_relaxed(v) {
                return Err(Invalid::Domain {
                    key: spec.key,
                    value: v,
                    requirement: format!("{} must be {}", spec.symbol, spec.domain),
                });
            }
        }
        let ix = &self.layout.ix;
        let e: [f64; 6] = std::array::from_fn(|k| x[ix.inertia[k]]);
        if body::Inertia::<f64>::new(e).is_none() {
            return Err(Invalid::Domain {
                key: "I_xy",
                value: e[3],
                requirement: "the inertia tensor must be positive definite".into(),
            });
        }
        if let Some(k) = ix.kappa_ex
            && x[k] > 1.0
        {
            return Err(Invalid::Domain {
                key: "kappa_ex",
                value: x[k],
                requirement: "the exit sinkage ratio κ must be in [0, 1]".into(),
            });
        }
        if self.options.wheels > 2 && x[ix.wheelbase] <= 0.0 {
            return Err(Invalid::Domain {
                key: "wheelbase",
                value: x[ix.wheelbase],
                requirement: "a rover with more than one axle needs a wheelbase > 0".into(),
            });
        }
        if self.options.wheels > 1 && x[ix.track] <= 0.0 {
            return Err(Invalid::Domain {
                key: "track",
                value: x[ix.track],
                requirement: "a rover with wheels on both sides needs a track > 0".into(),
            });
        }
        Ok(())
    }

    /// One traverse in f64 with its work counters (for benchmarks and diagnostics).
    pub fn traverse(&self, x: &[f64], times: &[f64]) -> Result<traverse::Traverse<f64>, Invalid> {
        self.check_params(x)?;
        self.run(x, times)
    }

    /// Run one traverse in scalar T, with records at `times`.
    fn run<T: body::Scalar>(
        &self,
        x: &[T],
        times: &[f64],
    ) -> Result<traverse::Traverse<T>, Invalid> {
        match &self.contact {
            ContactModel::Paper(c) => traverse::simulate(self, c, x, times),
            ContactModel::WongReece(c) => traverse::simulate(self, c, x, times),
        }
    }

    fn derivative_run(
        &self,
        x: &[f64],
        k: usize,
        times: &[f64],
        out: &mut [f64],
        records: &mut Vec<f64>,
    ) -> Result<(), Invalid> {
        self.check_params(x)?;
        let xd = super::seed_duals(x, k);
        let tr = self.run::<Dual64>(&xd, times)?;
        for (o, d) in out.iter_mut().zip(&tr.outputs) {
            *o = d.eps;
        }
        records.extend(tr.records.iter().map(|d| d.eps));
        check_finite(&OUTPUTS, out)
    }
}

impl Model for RoverModel {
    fn name(&self) -> &'static str {
        "rover"
    }

    fn registry(&self) -> Registry {
        self.layout.registry
    }

    fn outputs(&self) -> &'static [OutputSpec] {
        &OUTPUTS
    }

    fn evaluate(&self, x: &[f64], out: &mut [f64]) -> Result<(), Invalid> {
        self.check_params(x)?;
        let tr = self.run::<f64>(x, &[])?;
        out.copy_from_slice(&tr.outputs);
        check_finite(&OUTPUTS, out)
    }

    fn derivative(&self, x: &[f64], k: usize, out: &mut [f64]) -> Option<Result<(), Invalid>> {
        let mut rec = Vec::new();
        Some(self.derivative_run(x, k, &[], out, &mut rec))
    }

    fn trajectory_columns(&self) -> &'static [OutputSpec] {
        trajectory_columns(self.options.wheels)
    }

    fn evaluate_trajectory(
        &self,
        x: &[f64],
        times: &[f64],
        out: &mut [f64],
        records: &mut Vec<f64>,
    ) -> Result<(), Invalid> {
        self.check_params(x)?;
        let tr = self.run::<f64>(x, times)?;
        out.copy_from_slice(&tr.outputs);
        check_finite(&OUTPUTS, out)?;
        if let Some(bad) = tr.records.iter().position(|v| !v.is_finite()) {
            let cols = self.trajectory_columns();
            return Err(Invalid::NonFinite {
                output: cols[bad % cols.len()].key,
                value: tr.records[bad],
            });
        }
        records.extend_from_slice(&tr.records);
        Ok(())
    }

    fn derivative_trajectory(
        &self,
        x: &[f64],
        k: usize,
        times: &[f64],
        out: &mut [f64],
        records: &mut Vec<f64>,
    ) -> Option<Result<(), Invalid>> {
        Some(self.derivative_run(x, k, times, out, records))
    }

    fn indicators(&self) -> &'static [usize] {
        &[out::REACHED, out::STUCK, out::TIPPED]
    }

    fn smoothness(&self, _x: &[f64], k: usize) -> Smoothness {
        let ceil = matches!(&self.options.contact, ContactOptions::Paper(o) if o.grouser_count == GrouserCount::Ceil);
        if ceil && k == self.layout.ix.n_g {
            return Smoothness::StepOnly(
                "n_g enters only through χ = ceil((|θ_en|+|θ_ex|)·n_g/2π) (Eq. 15): the derivative is 0 almost everywhere",
            );
        }
        Smoothness::Smooth
    }

    fn describe_options(&self) -> String {
        let o = &self.options;
        let contact = match &o.contact {
            ContactOptions::Paper(p) => format!(
                "paper-2023(projection={:?} shear_displacement={:?} grouser_cohesion={} grouser_count={:?} weights=({}, {}, {}) nodes={})",
                p.projection,
                p.shear_displacement,
                p.grouser_cohesion,
                p.grouser_count,
                p.weights.normal,
                p.weights.shear,
                p.weights.grouser,
                p.nodes
            ),
            ContactOptions::WongReece(w) => format!(
                "wong-reece(form={} grouser_thrust={} sidewall={:?} nodes={})",
                w.form.tag(),
                w.grouser_thrust,
                w.sidewall,
                w.nodes
            ),
        };
        let v = &o.variant;
        format!(
            "contact={contact} wheels={} slip={:?} angles={:?} vertical={:?} drive={:?} method={:?} t_end={} events={:?}",
            o.wheels, v.slip, v.angles, v.vertical, v.drive, o.method, o.t_end, o.events
        )
    }
}
