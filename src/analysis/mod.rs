//! Sensitivity analyses: local (derivatives at one point) and global (variance-based and
//! screening methods over distributions). Pure: no I/O, no printing.

pub mod calibrate;
pub mod global;
pub mod local;
pub mod reproduction;
