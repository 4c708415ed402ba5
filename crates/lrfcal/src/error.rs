//! Library errors. Every variant names what is wrong and, where it can, the view and the fix.

use thiserror::Error;

#[derive(Debug, Error)]
pub enum Error {
    #[error("too few usable views: {usable} (need at least {needed}); {hint}")]
    TooFewViews {
        usable: usize,
        needed: usize,
        hint: String,
    },
    #[error("view '{view}': {reason}")]
    BadView { view: String, reason: String },
    #[error("invalid observations: {0}")]
    Invalid(String),
    #[error("degenerate geometry: {what}; leaves {unobserved} unobserved. Fix: {fix}")]
    Degenerate {
        what: String,
        unobserved: String,
        fix: String,
    },
    /// A parameter the run set out to estimate is not determined by the data (infinite or absurd
    /// std, or a direction the views cannot observe): no calibration is reported (exit 3).
    #[error("not determined: {params}; {cause}. Fix: {fix}")]
    Undetermined {
        params: String,
        cause: String,
        fix: String,
    },
    #[error("numerical failure in {stage}: {reason}")]
    Numerical { stage: &'static str, reason: String },
    #[error("laser: {0}")]
    Laser(String),
}

pub type Result<T> = std::result::Result<T, Error>;
