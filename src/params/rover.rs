//! Parameters of the time-stepped `rover` model (`model::rover`): the rigid body (mass,
//! wheel layout, CG, inertia tensor), the wheel–soil contact's wheel and soil parameters
//! (taken from the `paper-2023` or `wong-reece` registries, so that keys, units and
//! domains are the same as in the single-wheel models), terrain, drive and initial state.
//!
//! The registry depends on the model's options (contact model and soil form, slip and
//! angle modes, vertical handling, drive), so one registry is built per combination, once,
//! and kept for the life of the process. `RoverLayout::ix` names the position of every
//! parameter the rover itself reads; `contact_map` maps registry positions to the contact
//! model's own parameter vector.

use super::wong::{self, SinkageInput, SlipInput, SoilForm, slot};
use super::{Domain, ParamSpec, Registry, paper};
use std::collections::HashMap;
use std::f64::consts::FRAC_PI_2;
use std::sync::{Mutex, OnceLock};

/// Which wheel–soil model gives the contact forces.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ContactKind {
    /// Hopkins & Zhu's forces (`paper-2023`, Eqs. 3–15).
    Paper,
    /// The standard Wong–Reece wheel (`wong-reece`) in a soil form.
    WongReece(SoilForm),
}

/// Where each wheel's slip ratio and slip angle come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SlipMode {
    /// From the wheel's spin and the contact point's velocity, at every instant.
    Kinematic,
    /// Held at the parameters `s` and `beta` (the paper's reading: slip is a parameter).
    Fixed,
}

/// Where the paper contact's entry and exit angles come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum AngleMode {
    /// From each wheel's penetration into the terrain (exit angle from `kappa_ex`).
    Sinkage,
    /// Held at the parameters `theta_en` and `theta_ex`, as in the paper (needs the
    /// vertical motion frozen: fixed angles carry no load information).
    Fixed,
}

/// How the vertical direction (heave, roll, pitch) is handled.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Vertical {
    /// Integrated with the body: the soil is a stiff nonlinear spring (the contact model's
    /// load at the wheel's penetration) with viscous damping `zeta_z`.
    Dynamic,
    /// Heave, roll and pitch held at their initial values (a planar rover).
    Frozen,
}

/// How the wheels are driven.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum DriveKind {
    /// Commanded wheel speeds (an ideal speed controller supplies whatever torque it takes).
    Speed,
    /// A DC-motor torque–speed law per wheel, with one spin state per wheel.
    Motor,
}

/// One option combination of the rover model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Variant {
    pub contact: ContactKind,
    pub slip: SlipMode,
    pub angles: AngleMode,
    pub vertical: Vertical,
    pub drive: DriveKind,
}

const BODY: [ParamSpec; 12] = [
    p!(
        "m",
        "m",
        "rover mass (body and wheels)",
        "kg",
        Domain::Positive,
        Rover
    ),
    p!(
        "wheelbase",
        "L",
        "distance between the front and rear axles",
        "m",
        Domain::NonNegative,
        Rover
    ),
    p!(
        "track",
        "B",
        "distance between the left and right wheel planes",
        "m",
        Domain::NonNegative,
        Rover
    ),
    p!(
        "cg_x",
        "x_cg",
        "CG ahead of the wheel layout's centre",
        "m",
        Domain::Real,
        Rover
    ),
    p!(
        "cg_y",
        "y_cg",
        "CG left of the wheel layout's centre",
        "m",
        Domain::Real,
        Rover
    ),
    p!(
        "cg_z",
        "z_cg",
        "CG height above the plane of the wheel axles",
        "m",
        Domain::Real,
        Rover
    ),
    p!(
        "I_xx",
        "I_xx",
        "roll moment of inertia about the CG",
        "kg·m^2",
        Domain::Positive,
        Rover
    ),
    p!(
        "I_yy",
        "I_yy",
        "pitch moment of inertia about the CG",
        "kg·m^2",
        Domain::Positive,
        Rover
    ),
    p!(
        "I_zz",
        "I_zz",
        "yaw moment of inertia about the CG",
        "kg·m^2",
        Domain::Positive,
        Rover
    ),
    p!(
        "I_xy",
        "I_xy",
        "product of inertia xy (tensor entry, not the negated product)",
        "kg·m^2",
        Domain::Real,
        Rover
    ),
    p!(
        "I_xz",
        "I_xz",
        "product of inertia xz (tensor entry)",
        "kg·m^2",
        Domain::Real,
        Rover
    ),
    p!(
        "I_yz",
        "I_yz",
        "product of inertia yz (tensor entry)",
        "kg·m^2",
        Domain::Real,
        Rover
    ),
];

const WHEEL_INERTIA: ParamSpec = p!(
    "I_w",
    "I_w",
    "spin moment of inertia of one wheel (and its gear train, at the wheel)",
    "kg·m^2",
    Domain::Positive,
    Rover
);

const TERRAIN: [ParamSpec; 2] = [
    p!(
        "grade",
        "α",
        "terrain grade: the plane rises along the rover's initial heading",
        "rad",
        Domain::Open(-FRAC_PI_2, FRAC_PI_2),
        Environment
    ),
    p!(
        "side_slope",
        "γ",
        "terrain side slope: the plane rises to the rover's initial left",
        "rad",
        Domain::Open(-FRAC_PI_2, FRAC_PI_2),
        Environment
    ),
];

const DAMPING: ParamSpec = p!(
    "zeta_z",
    "ζ_z",
    "damping ratio of the soil's vertical reaction (per wheel, at the static sinkage)",
    "1",
    Domain::NonNegative,
    Environment
);

const RELAXATION: ParamSpec = p!(
    "relax_length",
    "σ_r",
    "relaxation length of the wheel's slip: the distance it rolls before its slip ratio and slip angle settle to the kinematic values",
    "m",
    Domain::Positive,
    Environment
);

const EXIT_RATIO: ParamSpec = p!(
    "kappa_ex",
    "κ",
    "exit sinkage ratio: rear sinkage = κ·z (0 ≤ κ ≤ 1)",
    "1",
    Domain::NonNegative,
    Environment
);

const SPEED_DRIVE: [ParamSpec; 3] = [
    p!(
        "omega",
        "ω",
        "commanded wheel speed (mean of the two sides)",
        "rad/s",
        Domain::Real,
        Operation
    ),
    p!(
        "d_omega",
        "Δω",
        "right minus left commanded wheel speed (skid-steer turn to the left when > 0)",
        "rad/s",
        Domain::Real,
        Operation
    ),
    p!(
        "t_ramp",
        "t_ramp",
        "time over which the command ramps linearly from 0 (0: a step)",
        "s",
        Domain::NonNegative,
        Operation
    ),
];

const MOTOR_DRIVE: [ParamSpec; 5] = [
    p!(
        "tau_stall",
        "τ_s",
        "motor stall torque at the wheel",
        "N·m",
        Domain::Positive,
        Operation
    ),
    p!(
        "omega_0",
        "ω_0",
        "motor no-load speed at the wheel",
        "rad/s",
        Domain::Positive,
        Operation
    ),
    p!(
        "duty",
        "u",
        "motor voltage command as a fraction of the rated voltage (mean of the two sides)",
        "1",
        Domain::Real,
        Operation
    ),
    p!(
        "d_duty",
        "Δu",
        "right minus left voltage command",
        "1",
        Domain::Real,
        Operation
    ),
    p!(
        "t_ramp",
        "t_ramp",
        "time over which the command ramps linearly from 0 (0: a step)",
        "s",
        Domain::NonNegative,
        Operation
    ),
];

const INITIAL: ParamSpec = p!(
    "v0",
    "v_0",
    "initial forward speed (wheels rolling without slip)",
    "m/s",
    Domain::Real,
    Operation
);

/// Named positions in a rover registry (`None` where the variant has no such parameter).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Ix {
    pub m: usize,
    pub w_r: usize,
    pub w_w: usize,
    pub h_g: usize,
    pub n_g: usize,
    pub wheelbase: usize,
    pub track: usize,
    pub cg: [usize; 3],
    /// I_xx, I_yy, I_zz, I_xy, I_xz, I_yz.
    pub inertia: [usize; 6],
    pub i_w: Option<usize>,
    pub g: usize,
    pub grade: usize,
    pub side_slope: usize,
    pub zeta_z: Option<usize>,
    pub relax_length: Option<usize>,
    pub kappa_ex: Option<usize>,
    pub omega: Option<usize>,
    pub d_omega: Option<usize>,
    pub tau_stall: Option<usize>,
    pub omega_0: Option<usize>,
    pub duty: Option<usize>,
    pub d_duty: Option<usize>,
    pub t_ramp: usize,
    pub v0: usize,
    pub s: Option<usize>,
    pub beta: Option<usize>,
    pub theta_en: Option<usize>,
    pub theta_ex: Option<usize>,
}

/// A rover registry for one variant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RoverLayout {
    pub variant: Variant,
    pub registry: Registry,
    pub ix: Ix,
    /// (registry position, position in the contact model's own vector): `paper::idx` for
    /// the paper contact, `wong::slot` for Wong–Reece.
    pub contact_map: &'static [(usize, usize)],
}

/// The layout of a variant, built once.
pub fn layout(variant: Variant) -> RoverLayout {
    static CACHE: OnceLock<Mutex<HashMap<Variant, RoverLayout>>> = OnceLock::new();
    let cache = CACHE.get_or_init(|| Mutex::new(HashMap::new()));
    let mut guard = cache.lock().unwrap_or_else(|e| e.into_inner());
    *guard.entry(variant).or_insert_with(|| build(variant))
}

/// The registry of a variant.
pub fn registry(variant: Variant) -> Registry {
    layout(variant).registry
}

fn paper_spec(key: &str) -> (ParamSpec, usize) {
    let i = paper::REGISTRY
        .index(key)
        .unwrap_or_else(|| panic!("paper registry has {key}"));
    (paper::SPECS[i], i)
}

fn build(v: Variant) -> RoverLayout {
    // (spec, contact position) — contact position usize::MAX for rover-only parameters.
    const NONE: usize = usize::MAX;
    let mut list: Vec<(ParamSpec, usize)> = Vec::new();
    list.push((BODY[0], NONE));
    // Wheel geometry from the contact model's registry.
    let wong_reg = match v.contact {
        ContactKind::WongReece(form) => Some(wong::layout(
            form,
            SlipInput::Ratio,
            SinkageInput::EntryAngle,
        )),
        ContactKind::Paper => None,
    };
    let wheel_keys: &[&str] = match v.contact {
        ContactKind::Paper => &["w_r", "w_w", "h_g", "n_g"],
        ContactKind::WongReece(_) => &["w_r", "w_w", "h_g", "n_g", "lambda_s"],
    };
    let contact_spec = |key: &str| -> (ParamSpec, usize) {
        match &wong_reg {
            Some(l) => {
                let i = l
                    .registry
                    .index(key)
                    .unwrap_or_else(|| panic!("wong registry has {key}"));
                (l.registry.specs[i], l.slots[i])
            }
            None => paper_spec(key),
        }
    };
    for k in wheel_keys {
        let (mut spec, pos) = contact_spec(k);
        if *k == "n_g" {
            // A smooth wheel (no grousers) is a rover wheel too.
            spec.domain = Domain::IntegerAtLeast(0);
        }
        list.push((spec, pos));
    }
    for spec in &BODY[1..] {
        list.push((*spec, NONE));
    }
    if v.drive == DriveKind::Motor {
        list.push((WHEEL_INERTIA, NONE));
    }
    // Soil.
    match (&wong_reg, v.contact) {
        (Some(l), _) => {
            for (spec, &sl) in l.registry.specs.iter().zip(l.slots) {
                let wheel_or_op = matches!(
                    sl,
                    slot::W_R
                        | slot::W_W
                        | slot::H_G
                        | slot::N_G
                        | slot::LAMBDA_S
                        | slot::S
                        | slot::BETA
                        | slot::THETA_EN
                );
                if !wheel_or_op {
                    list.push((*spec, sl));
                }
            }
        }
        (None, _) => {
            for k in [
                "k_x", "a1", "phi", "a2", "g", "q", "c", "rho", "K_p", "K_c", "k_y", "n0", "n1",
            ] {
                list.push(paper_spec(k));
            }
            if v.angles == AngleMode::Sinkage {
                list.push((EXIT_RATIO, NONE));
            }
        }
    }
    list.extend(TERRAIN.iter().map(|s| (*s, NONE)));
    if v.vertical == Vertical::Dynamic {
        list.push((DAMPING, NONE));
    }
    if v.slip == SlipMode::Kinematic {
        list.push((RELAXATION, NONE));
    }
    match v.drive {
        DriveKind::Speed => list.extend(SPEED_DRIVE.iter().map(|s| (*s, NONE))),
        DriveKind::Motor => list.extend(MOTOR_DRIVE.iter().map(|s| (*s, NONE))),
    }
    list.push((INITIAL, NONE));
    if v.slip == SlipMode::Fixed {
        for k in ["s", "beta"] {
            let (mut spec, pos) = contact_spec(k);
            spec.group = super::Group::Operation;
            list.push((spec, pos));
        }
    }
    if v.contact == ContactKind::Paper && v.angles == AngleMode::Fixed {
        for k in ["theta_en", "theta_ex"] {
            list.push(paper_spec(k));
        }
    }

    let specs: &'static [ParamSpec] = Box::leak(
        list.iter()
            .map(|(s, _)| *s)
            .collect::<Vec<_>>()
            .into_boxed_slice(),
    );
    let registry = Registry { specs };
    let map: &'static [(usize, usize)] = Box::leak(
        list.iter()
            .enumerate()
            .filter(|(_, (_, p))| *p != NONE)
            .map(|(i, (_, p))| (i, *p))
            .collect::<Vec<_>>()
            .into_boxed_slice(),
    );
    let at = |k: &str| registry.index(k);
    let need = |k: &str| at(k).unwrap_or_else(|| panic!("rover registry has {k}"));
    let ix = Ix {
        m: need("m"),
        w_r: need("w_r"),
        w_w: need("w_w"),
        h_g: need("h_g"),
        n_g: need("n_g"),
        wheelbase: need("wheelbase"),
        track: need("track"),
        cg: [need("cg_x"), need("cg_y"), need("cg_z")],
        inertia: [
            need("I_xx"),
            need("I_yy"),
            need("I_zz"),
            need("I_xy"),
            need("I_xz"),
            need("I_yz"),
        ],
        i_w: at("I_w"),
        g: need("g"),
        grade: need("grade"),
        side_slope: need("side_slope"),
        zeta_z: at("zeta_z"),
        relax_length: at("relax_length"),
        kappa_ex: at("kappa_ex"),
        omega: at("omega"),
        d_omega: at("d_omega"),
        tau_stall: at("tau_stall"),
        omega_0: at("omega_0"),
        duty: at("duty"),
        d_duty: at("d_duty"),
        t_ramp: need("t_ramp"),
        v0: need("v0"),
        s: at("s"),
        beta: at("beta"),
        theta_en: at("theta_en"),
        theta_ex: at("theta_ex"),
    };
    RoverLayout {
        variant: v,
        registry,
        ix,
        contact_map: map,
    }
}

/// Every key any rover variant can have, for parameter-set files that serve several
/// models (`models = ["paper-2023", "rover"]`).
pub fn all_keys() -> Vec<&'static str> {
    let mut keys: Vec<&'static str> = Vec::new();
    let contacts = [
        ContactKind::Paper,
        ContactKind::WongReece(SoilForm::Bekker),
        ContactKind::WongReece(SoilForm::Reece),
        ContactKind::WongReece(SoilForm::ReeceK),
    ];
    for contact in contacts {
        for slip in [SlipMode::Kinematic, SlipMode::Fixed] {
            for angles in [AngleMode::Sinkage, AngleMode::Fixed] {
                for drive in [DriveKind::Speed, DriveKind::Motor] {
                    let v = Variant {
                        contact,
                        slip,
                        angles,
                        vertical: Vertical::Dynamic,
                        drive,
                    };
                    for k in registry(v).keys() {
                        if !keys.contains(&k) {
                            keys.push(k);
                        }
                    }
                }
            }
        }
    }
    keys
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rover_registries_are_consistent() {
        for contact in [
            ContactKind::Paper,
            ContactKind::WongReece(SoilForm::Bekker),
            ContactKind::WongReece(SoilForm::Reece),
        ] {
            for slip in [SlipMode::Kinematic, SlipMode::Fixed] {
                for drive in [DriveKind::Speed, DriveKind::Motor] {
                    for vertical in [Vertical::Dynamic, Vertical::Frozen] {
                        let v = Variant {
                            contact,
                            slip,
                            angles: AngleMode::Sinkage,
                            vertical,
                            drive,
                        };
                        let l = layout(v);
                        let mut keys: Vec<_> = l.registry.keys().collect();
                        keys.sort();
                        let n = keys.len();
                        keys.dedup();
                        assert_eq!(keys.len(), n, "{v:?}: duplicate keys");
                        assert_eq!(l.ix.s.is_some(), slip == SlipMode::Fixed);
                        assert_eq!(l.ix.i_w.is_some(), drive == DriveKind::Motor);
                        assert_eq!(l.ix.zeta_z.is_some(), vertical == Vertical::Dynamic);
                        assert_eq!(l.ix.relax_length.is_some(), slip == SlipMode::Kinematic);
                        // every contact-map entry points at a distinct contact slot
                        let mut slots: Vec<_> = l.contact_map.iter().map(|p| p.1).collect();
                        slots.sort();
                        slots.dedup();
                        assert_eq!(slots.len(), l.contact_map.len());
                        assert_eq!(layout(v), l, "cached layout is the same");
                    }
                }
            }
        }
        let keys = all_keys();
        for k in [
            "m",
            "wheelbase",
            "I_w",
            "K_phi",
            "k_c",
            "K_p",
            "theta_en",
            "kappa_ex",
        ] {
            assert!(keys.contains(&k), "{k}");
        }
    }
}
