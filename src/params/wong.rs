//! Parameters of the `wong-reece` wheel model (`model::wong_reece`).
//!
//! The registry depends on three model options, so there is one registry per combination:
//!
//! * the **soil form** of the pressure–sinkage law: Bekker (`k_c`, `k_phi`, dimensional),
//!   Reece (`K_c`, `K_phi`, dimensionless) or Wong & Reece 1967's (`k1`, `k2`);
//! * the **slip input**: the slip ratio `s` itself, or the wheel's travel speed `v` and
//!   angular speed `omega` (slip from Eq. 6, both branches);
//! * the **sinkage input**: the entry angle `theta_en` (as in the paper), or the vertical
//!   load `W` (the model solves for the entry angle).
//!
//! Every registry lists the parameters in the same order: wheel, operating point, soil.
//! Internally the model works on a fixed canonical vector (`slot`); `Layout` maps a
//! registry position to its slot.

use super::{Domain, ParamSpec, Registry};
use std::f64::consts::FRAC_PI_2;
use std::sync::OnceLock;

/// Which pressure–sinkage law a soil set is written in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SoilForm {
    /// Bekker: p = (k_c/b + k_φ)·z^n, k_c in N/m^(n+1), k_φ in N/m^(n+2).
    Bekker,
    /// Reece: p = (c·k_c' + ρ·g·b·k_φ')·(z/b)^n, k_c' and k_φ' dimensionless.
    Reece,
    /// Wong & Reece 1967: p = (k1 + k2·b)·(z/b)^n, k1 in Pa, k2 in Pa/m (the Reece form with
    /// k1 = c·k_c' and k2 = ρ·g·k_φ' lumped, as their Table 1 publishes it).
    ReeceK,
}

impl SoilForm {
    /// The tag used in data files (`form = "bekker"`).
    pub fn tag(self) -> &'static str {
        match self {
            SoilForm::Bekker => "bekker",
            SoilForm::Reece => "reece",
            SoilForm::ReeceK => "reece-k",
        }
    }

    /// Parse a data-file tag.
    pub fn from_tag(tag: &str) -> Option<SoilForm> {
        match tag {
            "bekker" => Some(SoilForm::Bekker),
            "reece" => Some(SoilForm::Reece),
            "reece-k" => Some(SoilForm::ReeceK),
            _ => None,
        }
    }

    pub const ALL: [SoilForm; 3] = [SoilForm::Bekker, SoilForm::Reece, SoilForm::ReeceK];

    /// The two pressure-modulus keys of this form.
    pub fn modulus_keys(self) -> [&'static str; 2] {
        match self {
            SoilForm::Bekker => ["k_c", "k_phi"],
            SoilForm::Reece => ["K_c", "K_phi"],
            SoilForm::ReeceK => ["k1", "k2"],
        }
    }

    /// The form a pressure-modulus key belongs to, if it is one.
    pub fn of_key(key: &str) -> Option<SoilForm> {
        SoilForm::ALL
            .into_iter()
            .find(|f| f.modulus_keys().contains(&key))
    }
}

/// How the slip enters.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SlipInput {
    /// The slip ratio `s` is a parameter.
    Ratio,
    /// Travel speed `v` and angular speed `omega` are parameters; s follows from Eq. 6.
    Kinematic,
}

/// How the sinkage is set.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SinkageInput {
    /// The entry angle `theta_en` is a parameter (as in the paper).
    EntryAngle,
    /// The vertical load `W` is a parameter; the entry angle is solved for.
    Load,
}

/// Positions in the canonical parameter vector the model works on.
pub mod slot {
    pub const W_R: usize = 0;
    pub const W_W: usize = 1;
    pub const H_G: usize = 2;
    pub const N_G: usize = 3;
    pub const LAMBDA_S: usize = 4;
    pub const S: usize = 5;
    pub const V: usize = 6;
    pub const OMEGA: usize = 7;
    pub const BETA: usize = 8;
    pub const THETA_EN: usize = 9;
    pub const LOAD: usize = 10;
    /// k_c, K_c or k1 (by form).
    pub const MOD1: usize = 11;
    /// k_phi, K_phi or k2 (by form).
    pub const MOD2: usize = 12;
    pub const N0: usize = 13;
    pub const N1: usize = 14;
    pub const C: usize = 15;
    pub const PHI: usize = 16;
    pub const RHO: usize = 17;
    pub const G: usize = 18;
    pub const K_X: usize = 19;
    pub const K_Y: usize = 20;
    pub const A1: usize = 21;
    pub const A2: usize = 22;
    pub const KAPPA_EX: usize = 23;
    /// Number of canonical slots.
    pub const COUNT: usize = 24;
}

const WHEEL: [(usize, ParamSpec); 5] = [
    (
        slot::W_R,
        p!(
            "w_r",
            "r",
            "wheel radius (to the rim, grousers excluded)",
            "m",
            Domain::Positive,
            Rover
        ),
    ),
    (
        slot::W_W,
        p!("w_w", "b", "wheel width", "m", Domain::Positive, Rover),
    ),
    (
        slot::H_G,
        p!(
            "h_g",
            "h_g",
            "grouser height",
            "m",
            Domain::NonNegative,
            Rover
        ),
    ),
    (
        slot::N_G,
        p!(
            "n_g",
            "n_g",
            "number of grousers (used by the optional grouser thrust term)",
            "1",
            Domain::IntegerAtLeast(0),
            Rover
        ),
    ),
    (
        slot::LAMBDA_S,
        p!(
            "lambda_s",
            "λ",
            "shear radius factor: r_s = r + λ·h_g",
            "1",
            Domain::NonNegative,
            Rover
        ),
    ),
];

const SLIP_RATIO: [(usize, ParamSpec); 1] = [(
    slot::S,
    p!(
        "s",
        "s",
        "slip ratio (Eq. 6; s < 0 braking, s = -1 locked wheel)",
        "1",
        Domain::ClosedOpen(-1.0, 1.0),
        Environment
    ),
)];

const SLIP_KINEMATIC: [(usize, ParamSpec); 2] = [
    (
        slot::V,
        p!(
            "v",
            "v",
            "wheel travel speed",
            "m/s",
            Domain::NonNegative,
            Environment
        ),
    ),
    (
        slot::OMEGA,
        p!(
            "omega",
            "ω",
            "wheel angular speed",
            "rad/s",
            Domain::NonNegative,
            Environment
        ),
    ),
];

const BETA: [(usize, ParamSpec); 1] = [(
    slot::BETA,
    p!(
        "beta",
        "β",
        "slip angle",
        "rad",
        Domain::Open(-FRAC_PI_2, FRAC_PI_2),
        Environment
    ),
)];

const ENTRY: [(usize, ParamSpec); 1] = [(
    slot::THETA_EN,
    p!(
        "theta_en",
        "θ_en",
        "wheel entry angle",
        "rad",
        Domain::OpenClosed(0.0, FRAC_PI_2),
        Environment
    ),
)];

const LOAD: [(usize, ParamSpec); 1] = [(
    slot::LOAD,
    p!(
        "W",
        "W",
        "vertical load on the wheel",
        "N",
        Domain::Positive,
        Environment
    ),
)];

const BEKKER: [(usize, ParamSpec); 2] = [
    (
        slot::MOD1,
        p!(
            "k_c",
            "k_c",
            "Bekker cohesive modulus of deformation",
            "N/m^(n+1)",
            Domain::NonNegative,
            Environment
        ),
    ),
    (
        slot::MOD2,
        p!(
            "k_phi",
            "k_φ",
            "Bekker frictional modulus of deformation",
            "N/m^(n+2)",
            Domain::NonNegative,
            Environment
        ),
    ),
];

const REECE: [(usize, ParamSpec); 2] = [
    (
        slot::MOD1,
        p!(
            "K_c",
            "k_c'",
            "Reece cohesive modulus (dimensionless)",
            "1",
            Domain::NonNegative,
            Environment
        ),
    ),
    (
        slot::MOD2,
        p!(
            "K_phi",
            "k_φ'",
            "Reece frictional modulus (dimensionless)",
            "1",
            Domain::NonNegative,
            Environment
        ),
    ),
];

const REECE_K: [(usize, ParamSpec); 2] = [
    (
        slot::MOD1,
        p!(
            "k1",
            "k_1",
            "Wong & Reece (1967) cohesive term k1 = c·k_c'",
            "Pa",
            Domain::NonNegative,
            Environment
        ),
    ),
    (
        slot::MOD2,
        p!(
            "k2",
            "k_2",
            "Wong & Reece (1967) frictional term k2 = ρ·g·k_φ'",
            "Pa/m",
            Domain::NonNegative,
            Environment
        ),
    ),
];

const SOIL: [(usize, ParamSpec); 11] = [
    (
        slot::N0,
        p!(
            "n0",
            "n_0",
            "sinkage exponent at zero slip",
            "1",
            Domain::Positive,
            Environment
        ),
    ),
    (
        slot::N1,
        p!(
            "n1",
            "n_1",
            "slip-sinkage exponent: n = n0 + n1·|s|",
            "1",
            Domain::Real,
            Environment
        ),
    ),
    (
        slot::C,
        p!("c", "c", "cohesion", "Pa", Domain::NonNegative, Environment),
    ),
    (
        slot::PHI,
        p!(
            "phi",
            "φ",
            "internal friction angle",
            "rad",
            Domain::Open(0.0, FRAC_PI_2),
            Environment
        ),
    ),
    (
        slot::RHO,
        p!(
            "rho",
            "ρ",
            "soil bulk density",
            "kg/m^3",
            Domain::Positive,
            Environment
        ),
    ),
    (
        slot::G,
        p!(
            "g",
            "g",
            "gravitational acceleration",
            "m/s^2",
            Domain::Positive,
            Environment
        ),
    ),
    (
        slot::K_X,
        p!(
            "k_x",
            "k_x",
            "longitudinal shear deformation modulus",
            "m",
            Domain::Positive,
            Environment
        ),
    ),
    (
        slot::K_Y,
        p!(
            "k_y",
            "k_y",
            "lateral shear deformation modulus",
            "m",
            Domain::Positive,
            Environment
        ),
    ),
    (
        slot::A1,
        p!(
            "a1",
            "a_1",
            "θ_max = (a1 + a2·s)·θ_en",
            "1",
            Domain::Real,
            Environment
        ),
    ),
    (
        slot::A2,
        p!(
            "a2",
            "a_2",
            "θ_max = (a1 + a2·s)·θ_en",
            "1",
            Domain::Real,
            Environment
        ),
    ),
    (
        slot::KAPPA_EX,
        p!(
            "kappa_ex",
            "κ",
            "exit sinkage ratio: rear sinkage = κ·z (0 ≤ κ ≤ 1)",
            "1",
            Domain::NonNegative,
            Environment
        ),
    ),
];

/// A registry for one option combination and the slot of each of its parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Layout {
    pub registry: Registry,
    /// `slots[i]` is the canonical slot of registry parameter `i`.
    pub slots: &'static [usize],
}

fn build(form: SoilForm, slip: SlipInput, sinkage: SinkageInput) -> Layout {
    let mut v: Vec<(usize, ParamSpec)> = Vec::new();
    v.extend(WHEEL);
    match slip {
        SlipInput::Ratio => v.extend(SLIP_RATIO),
        SlipInput::Kinematic => v.extend(SLIP_KINEMATIC),
    }
    v.extend(BETA);
    match sinkage {
        SinkageInput::EntryAngle => v.extend(ENTRY),
        SinkageInput::Load => v.extend(LOAD),
    }
    match form {
        SoilForm::Bekker => v.extend(BEKKER),
        SoilForm::Reece => v.extend(REECE),
        SoilForm::ReeceK => v.extend(REECE_K),
    }
    v.extend(SOIL);
    let specs: &'static [ParamSpec] = Box::leak(
        v.iter()
            .map(|(_, s)| *s)
            .collect::<Vec<_>>()
            .into_boxed_slice(),
    );
    let slots: &'static [usize] = Box::leak(
        v.iter()
            .map(|(k, _)| *k)
            .collect::<Vec<_>>()
            .into_boxed_slice(),
    );
    Layout {
        registry: Registry { specs },
        slots,
    }
}

fn combo(form: SoilForm, slip: SlipInput, sinkage: SinkageInput) -> usize {
    let f = match form {
        SoilForm::Bekker => 0,
        SoilForm::Reece => 1,
        SoilForm::ReeceK => 2,
    };
    let s = usize::from(slip == SlipInput::Kinematic);
    let k = usize::from(sinkage == SinkageInput::Load);
    f * 4 + s * 2 + k
}

/// The layout (registry and slots) for an option combination, built once.
pub fn layout(form: SoilForm, slip: SlipInput, sinkage: SinkageInput) -> Layout {
    static CACHE: OnceLock<Vec<Layout>> = OnceLock::new();
    let all = CACHE.get_or_init(|| {
        let mut out = Vec::with_capacity(12);
        for f in SoilForm::ALL {
            for s in [SlipInput::Ratio, SlipInput::Kinematic] {
                for k in [SinkageInput::EntryAngle, SinkageInput::Load] {
                    out.push(build(f, s, k));
                }
            }
        }
        out
    });
    all[combo(form, slip, sinkage)]
}

/// The registry for an option combination.
pub fn registry(form: SoilForm, slip: SlipInput, sinkage: SinkageInput) -> Registry {
    layout(form, slip, sinkage).registry
}

/// The soil form a registry is written in, recognised by its pressure-modulus keys
/// (`None` for registries without any, e.g. test functions). The paper's registry
/// (`K_c`, `K_p`) is Reece-form.
pub fn form_of_registry(registry: Registry) -> Option<SoilForm> {
    if registry.index("K_p").is_some() && registry.index("K_c").is_some() {
        return Some(SoilForm::Reece);
    }
    SoilForm::ALL
        .into_iter()
        .find(|f| f.modulus_keys().iter().all(|k| registry.index(k).is_some()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wong_registries_are_consistent() {
        for f in SoilForm::ALL {
            for s in [SlipInput::Ratio, SlipInput::Kinematic] {
                for k in [SinkageInput::EntryAngle, SinkageInput::Load] {
                    let l = layout(f, s, k);
                    assert_eq!(l.registry.len(), l.slots.len());
                    // keys unique, slots unique
                    let mut keys: Vec<_> = l.registry.keys().collect();
                    keys.sort();
                    keys.dedup();
                    assert_eq!(keys.len(), l.registry.len());
                    let mut sl = l.slots.to_vec();
                    sl.sort();
                    sl.dedup();
                    assert_eq!(sl.len(), l.slots.len());
                    assert_eq!(form_of_registry(l.registry), Some(f));
                    assert_eq!(l.registry.index("W").is_some(), k == SinkageInput::Load);
                    assert_eq!(
                        l.registry.index("omega").is_some(),
                        s == SlipInput::Kinematic
                    );
                }
            }
        }
        assert_eq!(
            form_of_registry(super::super::paper::REGISTRY),
            Some(SoilForm::Reece)
        );
        assert_eq!(SoilForm::of_key("k_phi"), Some(SoilForm::Bekker));
        assert_eq!(SoilForm::of_key("K_phi"), Some(SoilForm::Reece));
        assert_eq!(SoilForm::of_key("phi"), None);
    }
}
