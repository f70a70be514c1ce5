//! Global sensitivity analyses over distributions: Sobol' indices, Morris, DGSM, regression, PCE, active subspaces, rank comparisons. Pure numerical core.
pub mod active;
pub mod dgsm;
pub mod error;
pub mod morris;
pub mod pce;
pub mod rank;
pub mod regression;
pub mod sobol;
pub mod stats;
pub mod testfns;
