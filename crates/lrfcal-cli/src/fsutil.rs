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
                check_observation_extent(path, text)?;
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
            Err(anyhow::Error::new(e).context(format!(
                "{} is not a valid {what} file{hint}",
                path.display()
            )))
        }
    }
}

/// An observation file whose corners all lie outside its `image_size` has the wrong image size
/// (or corners of another camera): say so, naming a view, instead of "too few usable views".
fn check_observation_extent(path: &Path, text: &str) -> Result<()> {
    let Ok(obs) = serde_json::from_str::<lrfcal::Observations>(text) else {
        return Ok(());
    };
    let [w, h] = obs.image_size;
    if w == 0 || h == 0 {
        return Ok(()); // the library's own message names the zero size
    }
    let inside = |p: &[f64; 2]| {
        p[0] >= -0.5 && p[1] >= -0.5 && p[0] <= w as f64 - 0.5 && p[1] <= h as f64 - 0.5
    };
    let mut seen = 0usize;
    let mut first_out: Option<(&str, [f64; 2])> = None;
    for v in &obs.views {
        for p in v.corners.iter().flatten() {
            if !(p[0].is_finite() && p[1].is_finite()) {
                continue;
            }
            seen += 1;
            if inside(p) {
                return Ok(());
            }
            first_out.get_or_insert((v.name.as_str(), *p));
        }
    }
    if let Some((view, p)) = first_out {
        anyhow::bail!(
            "{}: every corner ({seen} of them) lies outside the {w}x{h} image of image_size \
             (view '{view}' has one at ({:.1}, {:.1})): fix image_size to the size of the \
             images the corners were detected in",
            path.display(),
            p[0],
            p[1]
        );
    }
    Ok(())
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
