//! Sampling for sensitivity studies: input distributions and lazy unit-hypercube designs.

mod chacha;
pub mod copula;
pub mod cross;
pub mod designs;
pub mod distributions;
mod feistel;
pub mod foreign;
pub mod grid;
pub mod grouped;
pub mod sobol;
