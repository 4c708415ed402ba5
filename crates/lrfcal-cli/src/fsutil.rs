//! File helpers shared by the subcommands: atomic writes, reading JSON with errors naming the file,
//! and exit codes.

use anyhow::{Context, Result};
use std::path::Path;

/// Exit codes: 1 = bad input (file, value; also observations the library refuses as invalid:
/// image or board size, a view's corner count), 2 = usage (clap), 3 = calibration failed (too few
/// usable views, degenerate geometry, numerical or laser failure). docs/bad-input.md lists cases.
pub fn exit_code(e: &anyhow::Error) -> u8 {
    match e.downcast_ref::<lrfcal::Error>() {
        Some(lrfcal::Error::Invalid(_) | lrfcal::Error::BadView { .. }) => 1,
        Some(_) => 3,
        None => 1,
    }
}

/// Write `bytes` to `path` atomically: a temporary file in the same folder, then rename, so a
/// failed run never leaves a partial output behind.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir)
        .with_context(|| format!("cannot create folder {}", dir.display()))?;
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "out".into());
    let tmp = dir.join(format!(".{name}.{}.tmp", std::process::id()));
    std::fs::write(&tmp, bytes).with_context(|| format!("cannot write {}", tmp.display()))?;
    std::fs::rename(&tmp, path).with_context(|| {
        let _ = std::fs::remove_file(&tmp);
        format!("cannot move the output into place at {}", path.display())
    })
}

/// Read and parse a JSON file, naming the file (and line/column) on failure.
pub fn read_json<T: serde::de::DeserializeOwned>(path: &Path, what: &str) -> Result<T> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("cannot read {what} file {}", path.display()))?;
    let text = text.strip_prefix('\u{feff}').unwrap_or(&text);
    if text.trim().is_empty() {
        anyhow::bail!("{what} file {} is empty", path.display());
    }
    // Observation files carry no format_version: one that does is a result file or comes from
    // a newer lrfcal whose format this version cannot vouch for.
    let version = || {
        serde_json::from_str::<serde_json::Value>(text)
            .ok()
            .and_then(|v| v.get("format_version").cloned())
    };
    match serde_json::from_str(text) {
        Ok(v) => {
            if what == "observation" {
                if let Some(n) = version() {
                    anyhow::bail!(
                        "{} has format_version {n}, but observation files of this lrfcal {} have \
                         none: a result file, or written by a newer lrfcal (update lrfcal)",
                        path.display(),
                        env!("CARGO_PKG_VERSION")
                    );
                }
            }
            Ok(v)
        }
        Err(e) => {
            let hint = match version() {
                Some(v) if what == "observation" => format!(
                    " (it has format_version {v}: an lrfcal result file? observations come from \
                     `lrfcal simulate` or the detector)"
                ),
                _ => String::new(),
            };
            Err(anyhow::Error::new(e)
                .context(format!("{} is not a valid {what} file{hint}", path.display())))
        }
    }
}
