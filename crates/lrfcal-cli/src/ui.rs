//! What the user sees on stderr while a command runs: progress and warnings.
//!
//! - Progress goes through indicatif's stderr draw target, which draws a bar on a terminal and
//!   nothing when stderr is a pipe or a file (a CI log or `2> err.txt` stays free of carriage
//!   returns).
//! - Warnings come in two levels: those that change the result or its trust are printed one by
//!   one; routine ones (saturated spot pixels fitted as censored, corners left unrefined) are
//!   counted in one line per kind with the views named (all of them stay in the result file).

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicU8, Ordering};
use std::sync::Arc;

/// How much goes to stderr: 0 quiet, 1 normal, 2 verbose (set once by `main` from the global flags).
static LEVEL: AtomicU8 = AtomicU8::new(1);
/// `--progress`: plain progress lines even when stderr is not a terminal.
static PLAIN: AtomicBool = AtomicBool::new(false);

/// Set the global output level from `--quiet`, `--verbose` and `--progress`.
pub fn init(quiet: bool, verbose: bool, plain_progress: bool) {
    let level = if quiet {
        0
    } else if verbose {
        2
    } else {
        1
    };
    LEVEL.store(level, Ordering::Relaxed);
    PLAIN.store(plain_progress && !quiet, Ordering::Relaxed);
}

/// `--quiet` was given: no progress, no routine notes.
pub fn quiet() -> bool {
    LEVEL.load(Ordering::Relaxed) == 0
}

/// Progress over `n` items: a bar on a terminal (indicatif's stderr target, which draws nothing
/// into a pipe or a file), plain `what: k/n` lines with `--progress` (about 20 of them, for logs),
/// nothing with `--quiet`. Cheap to clone and safe to advance from worker threads.
#[derive(Clone)]
pub struct Progress {
    bar: ProgressBar,
    plain: Option<Arc<Plain>>,
}

struct Plain {
    what: String,
    n: AtomicU64,
    done: AtomicU64,
}

impl Progress {
    /// One more item done.
    pub fn inc(&self) {
        self.bar.inc(1);
        if let Some(p) = &self.plain {
            let n = p.n.load(Ordering::Relaxed);
            let k = p.done.fetch_add(1, Ordering::Relaxed) + 1;
            if k % (n / 20).max(1) == 0 || k == n {
                eprintln!("{}: {k}/{n}", p.what);
            }
        }
    }

    /// `k` items done (for callers that report a position rather than single steps).
    pub fn set_position(&self, k: usize) {
        self.bar.set_position(k as u64);
        if let Some(p) = &self.plain {
            let (k, n) = (k as u64, p.n.load(Ordering::Relaxed));
            let prev = p.done.swap(k, Ordering::Relaxed);
            let step = (n / 20).max(1);
            if k > prev && (k / step > prev / step || k == n) {
                eprintln!("{}: {k}/{n}", p.what);
            }
        }
    }

    /// The number of items, when it is known only once the work has begun (a bag's frames).
    pub fn set_length(&self, n: usize) {
        self.bar.set_length(n as u64);
        if let Some(p) = &self.plain {
            p.n.store(n as u64, Ordering::Relaxed);
        }
    }

    /// Remove the bar (plain lines stay: they are a log).
    pub fn finish(&self) {
        self.bar.finish_and_clear();
    }
}

/// A [`Progress`] over `n` items labelled `what`.
pub fn progress(n: usize, what: &str) -> Progress {
    if quiet() {
        return Progress {
            bar: ProgressBar::hidden(),
            plain: None,
        };
    }
    if PLAIN.load(Ordering::Relaxed) {
        return Progress {
            bar: ProgressBar::hidden(),
            plain: Some(Arc::new(Plain {
                what: what.to_string(),
                n: AtomicU64::new(n as u64),
                done: AtomicU64::new(0),
            })),
        };
    }
    let bar = ProgressBar::with_draw_target(Some(n as u64), ProgressDrawTarget::stderr());
    if let Ok(st) = ProgressStyle::with_template(&format!(
        "{what} [{{bar:30}}] {{pos}}/{{len}} ({{elapsed}}, eta {{eta}})"
    )) {
        bar.set_style(st.progress_chars("=> "));
    }
    Progress { bar, plain: None }
}

/// Routine warning kinds: (substring of the message, one-line description).
const ROUTINE: &[(&str, &str)] = &[
    (
        "spot saturated",
        "spot saturated (clipped pixels fitted as censored observations)",
    ),
    (
        "could not be refined",
        "corner(s) the sub-pixel fit could not refine",
    ),
];

/// The routine kind of a message, if it is one.
fn routine_kind(message: &str) -> Option<usize> {
    ROUTINE.iter().position(|(pat, _)| message.contains(pat))
}

/// Lines to print for `(view, message)` warnings: the ones that matter one by one, the routine
/// ones one line per kind (up to 8 views named, then a count); `level` 0 (quiet) drops the
/// routine ones, 2 (verbose) prints them one by one.
pub fn warning_lines<I>(warnings: I, level: u8) -> Vec<String>
where
    I: IntoIterator<Item = (Option<String>, String)>,
{
    let mut lines = Vec::new();
    let mut routine: Vec<Vec<String>> = vec![Vec::new(); ROUTINE.len()];
    for (view, message) in warnings {
        match (routine_kind(&message), view) {
            (Some(_), _) if level == 0 => {}
            (Some(_), Some(v)) if level >= 2 => lines.push(format!("note: {v}: {message}")),
            (Some(k), Some(v)) => routine[k].push(v),
            (_, Some(v)) => lines.push(format!("warning: {v}: {message}")),
            (_, None) => lines.push(format!("warning: {message}")),
        }
    }
    for (k, views) in routine.iter().enumerate() {
        if views.is_empty() {
            continue;
        }
        let shown: Vec<&str> = views.iter().take(8).map(String::as_str).collect();
        let more = if views.len() > 8 {
            format!(" and {} more", views.len() - 8)
        } else {
            String::new()
        };
        lines.push(format!(
            "note: {} in {} view(s): {}{more}",
            ROUTINE[k].1,
            views.len(),
            shown.join(", ")
        ));
    }
    lines
}

/// Print [`warning_lines`] to stderr.
pub fn print_warnings<I>(warnings: I)
where
    I: IntoIterator<Item = (Option<String>, String)>,
{
    for l in warning_lines(warnings, LEVEL.load(Ordering::Relaxed)) {
        eprintln!("{l}");
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn routine_warnings_are_counted_in_one_line_and_others_kept() {
        let ws = vec![
            (
                Some("a.png".into()),
                "spot saturated (3 px clipped, fitted as censored)".into(),
            ),
            (
                Some("b.png".into()),
                "spot saturated (9 px clipped, fitted as censored)".into(),
            ),
            (
                Some("b.png".into()),
                "2 corner(s) could not be refined (left out)".into(),
            ),
            (Some("c.png".into()), "range is an outlier".into()),
            (None, "orientation of 1 of 3 boards chosen".into()),
        ];
        let l = warning_lines(ws.clone(), 1);
        assert_eq!(l.len(), 4, "{l:?}");
        assert_eq!(l[0], "warning: c.png: range is an outlier");
        assert_eq!(l[1], "warning: orientation of 1 of 3 boards chosen");
        assert!(
            l[2].starts_with("note: spot saturated") && l[2].ends_with("2 view(s): a.png, b.png")
        );
        assert!(l[3].contains("1 view(s): b.png"));
        // --quiet keeps what changes the result, drops the routine notes.
        let q = warning_lines(ws.clone(), 0);
        assert_eq!(q, l[..2].to_vec());
        // --verbose lists the routine ones one by one.
        let v = warning_lines(ws, 2);
        assert_eq!(v.len(), 5, "{v:?}");
        assert!(v
            .iter()
            .any(|x| x == "note: b.png: 2 corner(s) could not be refined (left out)"));
    }

    #[test]
    fn long_view_lists_are_cut_with_a_count() {
        let ws = (0..20).map(|k| (Some(format!("{k:04}")), "spot saturated".to_string()));
        let l = warning_lines(ws, 1);
        assert_eq!(l.len(), 1);
        assert!(
            l[0].contains("20 view(s)") && l[0].ends_with(" and 12 more"),
            "{}",
            l[0]
        );
    }
}
