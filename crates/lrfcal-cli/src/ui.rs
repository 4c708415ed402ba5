//! What the user sees on stderr while a command runs: progress and warnings.
//!
//! - Progress goes through indicatif's stderr draw target, which draws a bar on a terminal and
//!   nothing when stderr is a pipe or a file (a CI log or `2> err.txt` stays free of carriage
//!   returns).
//! - Warnings come in two levels: those that change the result or its trust are printed one by
//!   one; routine ones (saturated spot pixels fitted as censored, corners left unrefined) are
//!   counted in one line per kind with the views named (all of them stay in the result file).

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

/// A progress bar over `n` items, hidden when `quiet` or when stderr is not a terminal.
pub fn progress(n: usize, what: &str, quiet: bool) -> ProgressBar {
    if quiet {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::with_draw_target(Some(n as u64), ProgressDrawTarget::stderr());
    if let Ok(st) = ProgressStyle::with_template(&format!("{what} [{{bar:30}}] {{pos}}/{{len}}")) {
        bar.set_style(st.progress_chars("=> "));
    }
    bar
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
/// ones one line per kind (up to 8 views named, then a count).
pub fn warning_lines<I>(warnings: I) -> Vec<String>
where
    I: IntoIterator<Item = (Option<String>, String)>,
{
    let mut lines = Vec::new();
    let mut routine: Vec<Vec<String>> = vec![Vec::new(); ROUTINE.len()];
    for (view, message) in warnings {
        match (routine_kind(&message), view) {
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
    for l in warning_lines(warnings) {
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
        let l = warning_lines(ws);
        assert_eq!(l.len(), 4, "{l:?}");
        assert_eq!(l[0], "warning: c.png: range is an outlier");
        assert_eq!(l[1], "warning: orientation of 1 of 3 boards chosen");
        assert!(
            l[2].starts_with("note: spot saturated") && l[2].ends_with("2 view(s): a.png, b.png")
        );
        assert!(l[3].contains("1 view(s): b.png"));
    }

    #[test]
    fn long_view_lists_are_cut_with_a_count() {
        let ws = (0..20).map(|k| (Some(format!("{k:04}")), "spot saturated".to_string()));
        let l = warning_lines(ws);
        assert_eq!(l.len(), 1);
        assert!(
            l[0].contains("20 view(s)") && l[0].ends_with(" and 12 more"),
            "{}",
            l[0]
        );
    }
}
