//! What the user sees on stderr while a command runs: progress and warnings.
//!
//! - Progress goes through indicatif's stderr draw target, which draws a bar on a terminal and
//!   nothing when stderr is a pipe or a file (a CI log or `2> err.txt` stays free of carriage
//!   returns).
//! - Warnings come in two levels: those that change the result or its trust are printed one by
//!   one; routine ones (saturated spot pixels fitted as censored, unrefined corners left out,
//!   the orientation convention), recognised by their [`lrfcal::error::WarningKind`], are counted
//!   in one line per kind with the views named (the result file and the report list them too:
//!   `Calibration::routine`).

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use lrfcal::error::Warning;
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
            if k % n.div_ceil(20).max(1) == 0 || k == n {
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
            let step = n.div_ceil(20).max(1);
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

/// Run `work` over `n` items behind a [`progress`] labelled `what`: `work` gets the per-item
/// `done` (safe to call from worker threads); the bar is removed when it returns.
pub fn counted<T>(n: usize, what: &str, work: impl FnOnce(&(dyn Fn() + Sync)) -> T) -> T {
    let bar = progress(n, what);
    let r = work(&|| bar.inc());
    bar.finish();
    r
}

/// Lines to print for `warnings`: the ones that change the result one by one, the routine ones
/// ([`lrfcal::error::WarningLevel::Routine`], by their kind) one line per kind with up to 8 views
/// named, then a count ([`lrfcal::error::routine_notes`]); `level` 0 (quiet) drops the routine
/// ones, 2 (verbose) prints them one by one.
pub fn warning_lines<'a, I>(warnings: I, level: u8) -> Vec<String>
where
    I: IntoIterator<Item = &'a Warning>,
{
    let mut lines = Vec::new();
    let mut routine = Vec::new();
    for w in warnings {
        match (w.is_routine(), &w.view) {
            (true, _) if level == 0 => {}
            (true, Some(v)) if level >= 2 => lines.push(format!("note: {v}: {}", w.message)),
            (true, None) if level >= 2 => lines.push(format!("note: {}", w.message)),
            (true, _) => routine.push(w),
            (false, Some(v)) => lines.push(format!("warning: {v}: {}", w.message)),
            (false, None) => lines.push(format!("warning: {}", w.message)),
        }
    }
    lines.extend(
        lrfcal::error::routine_notes(routine)
            .iter()
            .map(|n| format!("note: {n}")),
    );
    lines
}

/// Print [`warning_lines`] to stderr.
pub fn print_warnings<'a, I>(warnings: I)
where
    I: IntoIterator<Item = &'a Warning>,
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
        use lrfcal::error::WarningKind;
        let ws = vec![
            Warning::spot_saturated(Some("a.png"), 3),
            Warning::spot_saturated(Some("b.png"), 9),
            Warning::corners_unrefined("b.png", 2, false),
            Warning::view("c.png", "range is an outlier".into()).of_kind(WarningKind::Outlier),
            Warning::orientation_chosen("c.png", "the ends look alike"),
            Warning::global("range model misfit".into()).of_kind(WarningKind::RangeModel),
        ];
        let l = warning_lines(&ws, 1);
        assert_eq!(l.len(), 5, "{l:?}");
        // a result-changing warning is printed as it is, in the order met
        assert_eq!(l[0], "warning: c.png: range is an outlier");
        assert_eq!(l[1], "warning: range model misfit");
        // a routine one is counted: one line per kind, its views named
        assert!(
            l[2].starts_with("note: spot saturated") && l[2].ends_with("2 view(s): a.png, b.png"),
            "{}",
            l[2]
        );
        assert!(l[3].contains("1 view(s): b.png"), "{}", l[3]);
        assert!(
            l[4].starts_with("note: orientation chosen") && l[4].ends_with("1 view(s): c.png"),
            "{}",
            l[4]
        );
        // --quiet keeps what changes the result, drops the routine notes.
        let q = warning_lines(&ws, 0);
        assert_eq!(q, l[..2].to_vec());
        // --verbose lists the routine ones one by one.
        let v = warning_lines(&ws, 2);
        assert_eq!(v.len(), 6, "{v:?}");
        assert!(v
            .iter()
            .any(|x| x == "note: b.png: 2 corner(s) could not be refined (left out)"));
    }

    #[test]
    fn kept_unrefined_corners_are_printed_not_counted() {
        let ws = [Warning::corners_unrefined("a.png", 4, true)];
        let l = warning_lines(&ws, 1);
        assert_eq!(
            l,
            ["warning: a.png: 4 corner(s) could not be refined (kept at the detector's position)"]
        );
    }

    #[test]
    fn long_view_lists_are_cut_with_a_count() {
        let ws: Vec<Warning> = (0..20)
            .map(|k| Warning::spot_saturated(Some(&format!("{k:04}")), 1))
            .collect();
        let l = warning_lines(&ws, 1);
        assert_eq!(l.len(), 1);
        assert!(
            l[0].contains("20 view(s)") && l[0].ends_with(" and 12 more"),
            "{}",
            l[0]
        );
    }
}
