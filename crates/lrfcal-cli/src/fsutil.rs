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
    // the library's writer (temp file, fsync, rename; the temp file removed on failure)
    lrfcal::io::write_atomic(path, bytes).map_err(|e| match e {
        lrfcal::io::IoError::Io { source, .. } => {
            anyhow::anyhow!("cannot write the output {}: {source}", path.display())
        }
        e => anyhow::anyhow!(e),
    })
}

/// Write `bytes` to `path` ([`write_atomic`]) and say so on stdout (`wrote PATH`).
pub fn write_noted(path: &Path, bytes: &[u8]) -> Result<()> {
    write_atomic(path, bytes)?;
    println!("wrote {}", path.display());
    Ok(())
}

/// Write `value` as pretty JSON to `path` and say so ([`write_noted`]).
pub fn write_json(path: &Path, value: &impl serde::Serialize) -> Result<()> {
    write_noted(path, serde_json::to_string_pretty(value)?.as_bytes())
}

/// Read and parse a JSON file, naming the file (and line/column) on failure. An observation
/// file (`what` = "observation") gets the library's checks too
/// ([`lrfcal::Observations::from_json`]: no `format_version`, corners inside `image_size`).
pub fn read_json<T: serde::de::DeserializeOwned>(path: &Path, what: &str) -> Result<T> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("cannot read {what} file {}", path.display()))?;
    let text = text.strip_prefix('\u{feff}').unwrap_or(&text);
    if what == "observation" {
        lrfcal::Observations::from_json(text, &path.display().to_string())?;
    }
    if text.trim().is_empty() {
        anyhow::bail!("{what} file {} is empty", path.display());
    }
    serde_json::from_str(text).map_err(|e| {
        anyhow::Error::new(e).context(format!("{} is not a valid {what} file", path.display()))
    })
}

/// The error and its causes joined by ": ", skipping a cause whose text the message before it
/// already ends with (library errors such as `path: No such file` print their source in their
/// own message, and anyhow's `{:#}` would print it a second time).
pub fn error_chain(e: &anyhow::Error) -> String {
    let mut out = String::new();
    for cause in e.chain() {
        let c = cause.to_string();
        if out.ends_with(&c) {
            continue;
        }
        if !out.is_empty() {
            out.push_str(": ");
        }
        out.push_str(&c);
    }
    out
}

#[cfg(test)]
mod chain_tests {
    #[test]
    fn repeated_cause_is_printed_once() {
        let io = std::io::Error::new(std::io::ErrorKind::NotFound, "No such file");
        let e = anyhow::Error::new(lrfcal::io::IoError::Io {
            path: "ds/board.toml".into(),
            source: io,
        })
        .context("cannot load dataset ds");
        assert_eq!(
            super::error_chain(&e),
            "cannot load dataset ds: ds/board.toml: No such file"
        );
        let plain = anyhow::anyhow!("inner").context("outer");
        assert_eq!(super::error_chain(&plain), "outer: inner");
    }
}
