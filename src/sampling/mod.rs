//! Sampling for sensitivity studies: input distributions and lazy unit-hypercube designs.

pub mod cross;
pub mod designs;
pub mod distributions;
mod feistel;
pub mod grid;
pub mod sobol;
