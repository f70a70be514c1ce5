//! grouser: design studies of wheeled rovers on deformable soil.
//!
//! The crate is layered (see `ARCHITECTURE.md`): `params` (the parameter registry),
//! `model` (terramechanics models and test functions, pure), `sampling` (distributions and
//! designs, pure and seeded), `analysis` (local and global sensitivity, pure), `study`
//! (study files: the only module that knows TOML), `runner` (parallel deterministic
//! evaluation, checkpoints, shards), `output` (Parquet files: with `tables`, the only
//! modules that know polars), `tables` (CSV, `.npy` and Parquet by extension, as bytes).

pub mod analysis;
pub mod model;
pub mod output;
pub mod params;
pub mod report;
pub mod runner;
pub mod sampling;
pub mod study;
pub mod tables;
