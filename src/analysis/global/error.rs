//! Error type shared by every global sensitivity analysis estimator in this module.

/// Why an estimator could not produce a result.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GsaError {
    /// An input slice does not have the length implied by the other arguments.
    #[error("length mismatch for {what}: expected {expected}, got {got}")]
    Length {
        /// Which argument is wrong.
        what: &'static str,
        /// Length implied by the other arguments.
        expected: usize,
        /// Length actually passed.
        got: usize,
    },
    /// An argument is outside its admissible range.
    #[error("invalid argument: {0}")]
    InvalidArgument(String),
    /// The design (rows of inputs) does not have the structure the estimator needs.
    #[error("invalid design: {0}")]
    InvalidDesign(String),
    /// Too few usable (valid, finite) samples remain after dropping failed runs.
    #[error("not enough usable samples: need at least {needed}, have {got}")]
    NotEnoughSamples {
        /// Minimum number of usable units (rows, base rows or trajectories).
        needed: usize,
        /// Number actually usable.
        got: usize,
    },
    /// A statistic is undefined for these data (e.g. a correlation with a constant vector).
    #[error("degenerate data: {0}")]
    Degenerate(String),
    /// A linear algebra step failed (rank-deficient least squares, eigensolver failure).
    #[error("linear algebra failure: {0}")]
    LinearAlgebra(String),
}

/// Returns an error unless `got == expected`.
pub(crate) fn check_len(what: &'static str, expected: usize, got: usize) -> Result<(), GsaError> {
    if expected == got {
        Ok(())
    } else {
        Err(GsaError::Length {
            what,
            expected,
            got,
        })
    }
}
