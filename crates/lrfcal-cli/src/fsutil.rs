//! File helpers shared by the subcommands: atomic writes, reading JSON with errors naming the file,
//! and exit codes.

use anyhow::{Context, Result};
use std::path::Path;

/// Exit codes: 1 = bad input (file, value), 2 = usage (clap), 3 = calibration failed.
pub fn exit_code(e: &anyhow::Error) -> u8 {
    if e.downcast_ref::<lrfcal::Error>().is_some() {
        3
    } else {
        1
    }
}

/// Write `bytes` to `path` atomically: a temporary file in the same folder, then rename, so a
/// failed run never leaves a partial output behind.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let dir = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create folder {}", dir.display()))?;
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| "out".into());
    let tmp = dir.join(format!(".{name}.{}.tmp", std::process::id()));
    std::fs::write(&tmp, bytes).with_context(|| format!("cannot write {}", tmp.display()))?;
    std::fs::rename(&tmp, path).with_context(|| {
        let _ = std::fs::remove_file(&tmp);
        format!("cannot move the output into place at {}", path.display())
    })
}

/// Read and parse a JSON file, naming the file (and line/column) on failure.
pub fn read_json<T: serde::de::DeserializeOwned>(path: &Path, what: &str) -> Result<T> {
    let text = std::fs::read_to_string(path).with_context(|| format!("cannot read {what} file {}", path.display()))?;
    serde_json::from_str(&text).with_context(|| format!("{} is not a valid {what} file", path.display()))
}
