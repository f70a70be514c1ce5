//! The 22 parameters of Hopkins & Zhu's rover model (Tables I and II), in the order the
//! paper lists them, with SI units and the domain in which the model is defined.

use super::{Domain, ParamSpec, Registry};
use std::f64::consts::FRAC_PI_2;

/// Parameters in the paper's table order: Table I (rover) then Table II (environment).
pub static SPECS: [ParamSpec; 22] = [
    p!("w_w", "w_w", "wheel width", "m", Domain::Positive, Rover),
    p!(
        "h_g",
        "h_g",
        "grouser height",
        "m",
        Domain::NonNegative,
        Rover
    ),
    p!("w_r", "w_r", "wheel radius", "m", Domain::Positive, Rover),
    p!(
        "n_g",
        "n_g",
        "number of grousers",
        "1",
        Domain::IntegerAtLeast(1),
        Rover
    ),
    p!("m", "m", "rover mass", "kg", Domain::Positive, Rover),
    p!(
        "theta_en",
        "θ_en",
        "wheel entry angle",
        "rad",
        Domain::OpenClosed(0.0, FRAC_PI_2),
        Environment
    ),
    p!(
        "k_x",
        "k_x",
        "longitudinal shear deformation modulus",
        "m",
        Domain::Positive,
        Environment
    ),
    p!(
        "a1",
        "a_1",
        "θ_max model parameter a1",
        "1",
        Domain::Real,
        Environment
    ),
    p!(
        "phi",
        "φ",
        "internal friction angle",
        "rad",
        Domain::ClosedOpen(0.0, FRAC_PI_2),
        Environment
    ),
    p!(
        "theta_ex",
        "θ_ex",
        "wheel exit angle",
        "rad",
        Domain::Open(-FRAC_PI_2, FRAC_PI_2),
        Environment
    ),
    p!(
        "s",
        "s",
        "slip ratio",
        "1",
        Domain::Open(-1.0, 1.0),
        Environment
    ),
    p!(
        "a2",
        "a_2",
        "θ_max model parameter a2",
        "1",
        Domain::Real,
        Environment
    ),
    p!(
        "g",
        "g",
        "gravitational acceleration",
        "m/s^2",
        Domain::Positive,
        Environment
    ),
    p!(
        "q",
        "q",
        "surcharge",
        "Pa",
        Domain::NonNegative,
        Environment
    ),
    p!("c", "c", "cohesion", "Pa", Domain::NonNegative, Environment),
    p!(
        "rho",
        "ρ",
        "soil mass density",
        "kg/m^3",
        Domain::Positive,
        Environment
    ),
    p!(
        "K_p",
        "K_p",
        "Bekker (Reece) coefficient of density",
        "1",
        Domain::NonNegative,
        Environment
    ),
    p!(
        "K_c",
        "K_c",
        "Bekker (Reece) coefficient of cohesion",
        "1",
        Domain::NonNegative,
        Environment
    ),
    p!(
        "beta",
        "β",
        "lateral slip angle",
        "rad",
        Domain::Open(-FRAC_PI_2, FRAC_PI_2),
        Environment
    ),
    p!(
        "k_y",
        "k_y",
        "lateral shear deformation modulus",
        "m",
        Domain::Positive,
        Environment
    ),
    p!(
        "n0",
        "n_0",
        "nominal sinkage exponent",
        "1",
        Domain::Positive,
        Environment
    ),
    p!(
        "n1",
        "n_1",
        "slip-sinkage exponent",
        "1",
        Domain::Real,
        Environment
    ),
];

/// The registry of the `paper-2023` model.
pub const REGISTRY: Registry = Registry { specs: &SPECS };

/// Positions in `SPECS`, for the model's inner loop.
pub mod idx {
    pub const W_W: usize = 0;
    pub const H_G: usize = 1;
    pub const W_R: usize = 2;
    pub const N_G: usize = 3;
    pub const M: usize = 4;
    pub const THETA_EN: usize = 5;
    pub const K_X: usize = 6;
    pub const A1: usize = 7;
    pub const PHI: usize = 8;
    pub const THETA_EX: usize = 9;
    pub const S: usize = 10;
    pub const A2: usize = 11;
    pub const G: usize = 12;
    pub const Q: usize = 13;
    pub const C: usize = 14;
    pub const RHO: usize = 15;
    pub const K_P: usize = 16;
    pub const K_C: usize = 17;
    pub const BETA: usize = 18;
    pub const K_Y: usize = 19;
    pub const N0: usize = 20;
    pub const N1: usize = 21;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn indices_match_keys() {
        let keys = [
            (idx::W_W, "w_w"),
            (idx::H_G, "h_g"),
            (idx::W_R, "w_r"),
            (idx::N_G, "n_g"),
            (idx::M, "m"),
            (idx::THETA_EN, "theta_en"),
            (idx::K_X, "k_x"),
            (idx::A1, "a1"),
            (idx::PHI, "phi"),
            (idx::THETA_EX, "theta_ex"),
            (idx::S, "s"),
            (idx::A2, "a2"),
            (idx::G, "g"),
            (idx::Q, "q"),
            (idx::C, "c"),
            (idx::RHO, "rho"),
            (idx::K_P, "K_p"),
            (idx::K_C, "K_c"),
            (idx::BETA, "beta"),
            (idx::K_Y, "k_y"),
            (idx::N0, "n0"),
            (idx::N1, "n1"),
        ];
        for (i, k) in keys {
            assert_eq!(SPECS[i].key, k);
        }
        assert_eq!(SPECS.len(), 22);
    }
}
