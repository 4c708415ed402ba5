//! File input/output of the image front-end: the dataset folder
//! (`board.toml`, `ranges.csv`, `images/`), observation JSON, and an atomic file write.
//!
//! Dataset folder layout:
//! ```text
//! DATASET/
//!   board.toml    cols = 10, rows = 7 (inner corners), square_mm = 15.0
//!   ranges.csv    header `image,range_mm`; an empty range means "no reading"
//!   images/       *.png | *.jpg | *.jpeg
//! ```
//! A UTF-8 BOM and CRLF line ends are tolerated. An image listed in `ranges.csv` but absent, or
//! present but not listed, is a [`DatasetWarning`] and the view is skipped; everything else that
//! is wrong is an [`IoError`] naming the file (and line).

#![warn(missing_docs)]

#[cfg(feature = "io")]
mod dataset;

#[cfg(feature = "io")]
pub use dataset::{
    load_image, load_pixels, parse_board_toml, parse_ranges_csv, Dataset, DatasetWarning,
    ImageEntry, Pixels,
};

use crate::obs::Observations;
use std::io::Write;
use std::path::{Path, PathBuf};
use thiserror::Error;

/// Errors of the file layer. Every variant names the file; parse errors also the line.
#[derive(Debug, Error)]
pub enum IoError {
    /// A file or folder that is not there.
    #[error("{path}: not found{hint}")]
    NotFound {
        /// The path.
        path: PathBuf,
        /// What to give instead ("" without a hint).
        hint: String,
    },
    /// The operating system refused (permissions, a folder where a file was expected, ...).
    #[error("{path}: {source}")]
    Io {
        /// The path.
        path: PathBuf,
        /// What the system said.
        #[source]
        source: std::io::Error,
    },
    /// A file that does not parse.
    #[error("{path}{}: {msg}", line.map(|l| format!(" line {l}")).unwrap_or_default())]
    Parse {
        /// The file.
        path: PathBuf,
        /// The line (1-based), where known.
        line: Option<usize>,
        /// What is wrong there.
        msg: String,
    },
    /// An image that does not decode.
    #[error("{path}: cannot read image: {msg}")]
    Image {
        /// The image file.
        path: PathBuf,
        /// The decoder's message.
        msg: String,
    },
    /// An image of another size than the others.
    #[error("{path}: image is {got_w}x{got_h} but the other images are {want_w}x{want_h} (all views must come from one camera setting)")]
    ImageSize {
        /// The image file.
        path: PathBuf,
        /// Its width (px).
        got_w: u32,
        /// Its height (px).
        got_h: u32,
        /// The other images' width (px).
        want_w: u32,
        /// The other images' height (px).
        want_h: u32,
    },
    /// A dataset without a usable view.
    #[error("{path}: no usable views: {msg}")]
    Empty {
        /// The dataset folder.
        path: PathBuf,
        /// Why no view is usable.
        msg: String,
    },
}

impl IoError {
    /// A `Parse` error of `path` (at `line`, 1-based, where known).
    pub(crate) fn parse(path: &Path, line: Option<usize>, msg: impl Into<String>) -> Self {
        IoError::Parse {
            path: path.to_path_buf(),
            line,
            msg: msg.into(),
        }
    }

    pub(crate) fn io(path: &Path, source: std::io::Error) -> Self {
        if source.kind() == std::io::ErrorKind::NotFound {
            IoError::NotFound {
                path: path.to_path_buf(),
                hint: String::new(),
            }
        } else {
            IoError::Io {
                path: path.to_path_buf(),
                source,
            }
        }
    }
}

/// Write `bytes` to `path` atomically: a temporary file in the same folder, flushed and synced,
/// then renamed over `path`. Readers never see a half-written file.
pub fn write_atomic(path: impl AsRef<Path>, bytes: &[u8]) -> Result<(), IoError> {
    let path = path.as_ref();
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .ok_or_else(|| IoError::Parse {
            path: path.to_path_buf(),
            line: None,
            msg: "not a file path".into(),
        })?;
    let tmp = dir.join(format!(".{name}.tmp.{}", std::process::id()));
    let result = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        drop(f);
        std::fs::rename(&tmp, path)
    })();
    if let Err(e) = result {
        let _ = std::fs::remove_file(&tmp);
        return Err(IoError::io(path, e));
    }
    Ok(())
}

/// Write observations as pretty JSON (atomically).
pub fn write_observations(path: impl AsRef<Path>, obs: &Observations) -> Result<(), IoError> {
    let path = path.as_ref();
    let json = serde_json::to_vec_pretty(obs).map_err(|e| IoError::Parse {
        path: path.to_path_buf(),
        line: None,
        msg: e.to_string(),
    })?;
    write_atomic(path, &json)
}

/// Read and validate an observation file (`corners` length must match the board).
pub fn read_observations(path: impl AsRef<Path>) -> Result<Observations, IoError> {
    let path = path.as_ref();
    let text = std::fs::read_to_string(path).map_err(|e| IoError::io(path, e))?;
    let text = text.strip_prefix('\u{feff}').unwrap_or(&text);
    let obs: Observations = serde_json::from_str(text).map_err(|e| IoError::Parse {
        path: path.to_path_buf(),
        line: Some(e.line()),
        msg: e.to_string(),
    })?;
    let n = obs.board.cols * obs.board.rows;
    for v in &obs.views {
        if v.corners.len() != n {
            return Err(IoError::Parse {
                path: path.to_path_buf(),
                line: None,
                msg: format!(
                    "view '{}' has {} corner entries, the {}x{} board needs {n}",
                    v.name,
                    v.corners.len(),
                    obs.board.cols,
                    obs.board.rows
                ),
            });
        }
    }
    Ok(obs)
}
