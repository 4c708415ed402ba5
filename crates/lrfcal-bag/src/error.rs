//! Errors of the bag import. Every variant names the bag; those about a message also name the
//! topic and the time (header stamp, seconds since the epoch).

use std::path::PathBuf;
use thiserror::Error;

/// A stamp in nanoseconds, printed as seconds with 3 decimals.
pub fn secs(ns: i64) -> String {
    format!("{:.3} s", ns as f64 * 1e-9)
}

#[derive(Debug, Error)]
pub enum BagError {
    #[error("{bag}: {source}")]
    Io {
        bag: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// The container itself is unreadable (truncated, corrupt, unsupported version).
    #[error("{bag}: {msg}")]
    Container { bag: PathBuf, msg: String },
    /// A message that does not decode as its type says.
    #[error("{bag}: topic {topic}, message at {}: {msg}", secs(*stamp_ns))]
    Message {
        bag: PathBuf,
        topic: String,
        stamp_ns: i64,
        msg: String,
    },
    /// A topic asked for (or needed) is missing, ambiguous or of a type we do not read.
    #[error("{bag}: {msg}")]
    Topic { bag: PathBuf, msg: String },
    /// The recording holds no usable view (no still segment, no overlap in time, ...).
    #[error("{bag}: {msg}")]
    NoViews { bag: PathBuf, msg: String },
    /// Writing the dataset folder failed.
    #[error("{path}: {msg}")]
    Write { path: PathBuf, msg: String },
}
