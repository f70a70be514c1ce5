//! grouser binary.
fn main() {}
