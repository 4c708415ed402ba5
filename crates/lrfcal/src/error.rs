//! Library errors and warnings. Every error variant names what is wrong and, where it can, the
//! view and the fix; a [`Warning`] is what a run reports and goes on.

#![warn(missing_docs)]

use serde::{Deserialize, Serialize};
use thiserror::Error;

/// The library's errors: what is wrong and, where it can, the view and the fix.
#[derive(Debug, Error)]
pub enum Error {
    /// Fewer usable views than the calibration needs.
    #[error("too few usable views: {usable} (need at least {needed}); {hint}")]
    TooFewViews {
        /// Views left after the checks.
        usable: usize,
        /// Views the run needs.
        needed: usize,
        /// What to add or change.
        hint: String,
    },
    /// A view that cannot be used, and why.
    #[error("view '{view}': {reason}")]
    BadView {
        /// The view's name.
        view: String,
        /// Why it cannot be used.
        reason: String,
    },
    /// Observations or options that are not valid (the message names them).
    #[error("invalid observations: {0}")]
    Invalid(String),
    /// The views do not constrain the geometry (all boards parallel, ...).
    #[error("degenerate geometry: {what}; leaves {unobserved} unobserved. Fix: {fix}")]
    Degenerate {
        /// What is degenerate.
        what: String,
        /// The parameters it leaves unobserved.
        unobserved: String,
        /// How to get views that constrain them.
        fix: String,
    },
    /// A parameter the run set out to estimate is not determined by the data (infinite or absurd
    /// std, or a direction the views cannot observe): no calibration is reported (exit 3).
    #[error("not determined: {params}; {cause}. Fix: {fix}")]
    Undetermined {
        /// The parameters not determined.
        params: String,
        /// Why (an infinite std, an unobservable direction, ...).
        cause: String,
        /// What data would determine them.
        fix: String,
    },
    /// A numerical failure (a singular system, a non-finite cost) in a stage.
    #[error("numerical failure in {stage}: {reason}")]
    Numerical {
        /// The stage (init, refine, covariance, ...).
        stage: &'static str,
        /// What failed.
        reason: String,
    },
    /// The beam was declared visible but too few views show its spot.
    #[error("laser: the beam is declared visible but only {spots} views have a spot pixel (needs >= 2); calibrate it as invisible (needs >= 6 views with ranges)")]
    TooFewSpots {
        /// Views with a spot pixel.
        spots: usize,
    },
    /// A 2-D / 3-D calibration without any scan point.
    #[error(
        "laser: no view has scan points: give a scan (NAME.csv|pcd|ply|xyz) beside each image"
    )]
    NoScans,
    /// The board was found in too few scans to place the scanner.
    #[error("laser: fewer than 3 views with a board found in the scan and the image ({candidates} views with a candidate{hints}); the extrinsic needs >= 3 boards with non-parallel planes")]
    BoardNotInScans {
        /// Views whose scan holds a board candidate.
        candidates: usize,
        /// Which hints restricted the candidates ("" without hints).
        hints: String,
    },
    /// The closed-form scanner extrinsic (Zhang-Pless / plane-to-plane) has no solution.
    #[error("laser: closed-form extrinsic failed on {views} views with board points (needs >= 3 non-parallel boards)")]
    ClosedFormFailed {
        /// Views with board points.
        views: usize,
    },
    /// No scan point lies on a board, so nothing constrains the scanner.
    #[error("laser: no view has board points in its scan ({what})")]
    NoBoardPoints {
        /// What needed them.
        what: &'static str,
    },
    /// A range-model study found no laser to study.
    #[error("laser: no beam calibrated: a range model needs ranges on at least 6 views (invisible beam) or spots and ranges")]
    NoBeam,
    /// No range model of a comparison could be fitted.
    #[error("laser: no range model could be fitted")]
    NoRangeModel,
}

/// The library's result type.
pub type Result<T> = std::result::Result<T, Error>;

/// What a [`Warning`] is about: one spelling each, in the result file (serde, snake_case) and in
/// [`std::fmt::Display`]. The [`WarningLevel`] follows from the kind. A warning of a file written
/// before kinds existed reads back as [`WarningKind::Other`].
#[derive(
    Clone, Copy, Debug, Default, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize,
)]
#[serde(rename_all = "snake_case")]
pub enum WarningKind {
    /// Clipped spot pixels, fitted as censored observations (routine).
    SpotSaturated,
    /// Corners the sub-pixel fit could not refine, left out of the view (routine).
    CornersLeftOut,
    /// The 180-degree board orientation was chosen by convention, not read from the board
    /// (routine).
    OrientationChosen,
    /// Corners the sub-pixel fit could not refine, kept at the coarse detector's position with
    /// the weight of a refined corner.
    CornersKeptUnrefined,
    /// A view was skipped (unreadable image, no board, ...).
    ViewSkipped,
    /// The beam was declared visible but a view shows no spot.
    SpotNotFound,
    /// A dataset entry (ranges.csv, images/) was inconsistent and skipped.
    DatasetEntry,
    /// A side output (an overlay image) could not be written.
    OutputNotWritten,
    /// A datum (a view, a spot, a range, a scan) was set aside as an outlier or not used.
    Outlier,
    /// A parameter or direction is poorly determined by the data.
    Degenerate,
    /// The range model does not fit the ranges (or was chosen by a test).
    RangeModel,
    /// The run fell back to a simpler model or method.
    Fallback,
    /// Anything else (and every warning of a file written before kinds existed).
    #[default]
    Other,
}

/// How much a warning matters: routine ones are counted in one line per kind, the others are
/// printed one by one.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WarningLevel {
    /// Expected on good data; the result stands as it is (saturated spot pixels fitted as
    /// censored, unrefined corners left out, the orientation convention).
    Routine,
    /// Changes the result or its trust (outliers set aside, degenerate directions, a range
    /// model misfit, a fallback, a view skipped).
    ResultChanging,
}

impl WarningKind {
    /// Every kind, routine ones first.
    pub const ALL: [WarningKind; 13] = [
        WarningKind::SpotSaturated,
        WarningKind::CornersLeftOut,
        WarningKind::OrientationChosen,
        WarningKind::CornersKeptUnrefined,
        WarningKind::ViewSkipped,
        WarningKind::SpotNotFound,
        WarningKind::DatasetEntry,
        WarningKind::OutputNotWritten,
        WarningKind::Outlier,
        WarningKind::Degenerate,
        WarningKind::RangeModel,
        WarningKind::Fallback,
        WarningKind::Other,
    ];

    /// The level of warnings of this kind.
    pub fn level(self) -> WarningLevel {
        match self {
            WarningKind::SpotSaturated
            | WarningKind::CornersLeftOut
            | WarningKind::OrientationChosen => WarningLevel::Routine,
            _ => WarningLevel::ResultChanging,
        }
    }

    /// The one spelling of the kind (the same as in the result file).
    pub fn as_str(self) -> &'static str {
        match self {
            WarningKind::SpotSaturated => "spot_saturated",
            WarningKind::CornersLeftOut => "corners_left_out",
            WarningKind::OrientationChosen => "orientation_chosen",
            WarningKind::CornersKeptUnrefined => "corners_kept_unrefined",
            WarningKind::ViewSkipped => "view_skipped",
            WarningKind::SpotNotFound => "spot_not_found",
            WarningKind::DatasetEntry => "dataset_entry",
            WarningKind::OutputNotWritten => "output_not_written",
            WarningKind::Outlier => "outlier",
            WarningKind::Degenerate => "degenerate",
            WarningKind::RangeModel => "range_model",
            WarningKind::Fallback => "fallback",
            WarningKind::Other => "other",
        }
    }

    /// One line that says what warnings of this kind are about (the head of a routine count).
    pub fn describe(self) -> &'static str {
        match self {
            WarningKind::SpotSaturated => {
                "spot saturated (clipped pixels fitted as censored observations)"
            }
            WarningKind::CornersLeftOut => "corner(s) the sub-pixel fit could not refine, left out",
            WarningKind::OrientationChosen => {
                "board orientation chosen with corner 0 towards the image top-left"
            }
            WarningKind::CornersKeptUnrefined => {
                "corner(s) the sub-pixel fit could not refine, kept at the detector's position"
            }
            WarningKind::ViewSkipped => "view skipped",
            WarningKind::SpotNotFound => "no laser spot found on the board",
            WarningKind::DatasetEntry => "dataset entry skipped",
            WarningKind::OutputNotWritten => "output not written",
            WarningKind::Outlier => "datum set aside",
            WarningKind::Degenerate => "poorly determined",
            WarningKind::RangeModel => "range model",
            WarningKind::Fallback => "fell back",
            WarningKind::Other => "warning",
        }
    }
}

impl std::fmt::Display for WarningKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// A warning, optionally tied to a view, with its [`WarningKind`].
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Warning {
    /// The view it is about (`None`: the whole run).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub view: Option<String>,
    /// What it is about; [`WarningKind::Other`] in files written before kinds existed.
    #[serde(default)]
    pub kind: WarningKind,
    /// The sentence the user reads.
    pub message: String,
}

impl Warning {
    /// A warning of kind [`WarningKind::Other`] about view `name` (set a kind with
    /// [`Warning::of_kind`]).
    pub fn view(name: &str, message: String) -> Self {
        Self {
            view: Some(name.to_string()),
            kind: WarningKind::Other,
            message,
        }
    }
    /// A warning of kind [`WarningKind::Other`] about the whole run.
    pub fn global(message: String) -> Self {
        Self {
            view: None,
            kind: WarningKind::Other,
            message,
        }
    }
    /// A warning of `kind`, about view `view` where there is one.
    pub fn new(kind: WarningKind, view: Option<&str>, message: String) -> Self {
        Self {
            view: view.map(str::to_string),
            kind,
            message,
        }
    }
    /// The same warning with another kind.
    pub fn of_kind(self, kind: WarningKind) -> Self {
        Self { kind, ..self }
    }
    /// The same warning tied to view `name`.
    pub fn in_view(self, name: &str) -> Self {
        Self {
            view: Some(name.to_string()),
            ..self
        }
    }
    /// `clipped` spot pixels fitted as censored observations (routine).
    pub fn spot_saturated(view: Option<&str>, clipped: usize) -> Self {
        Self::new(
            WarningKind::SpotSaturated,
            view,
            format!("spot saturated ({clipped} px clipped, fitted as censored)"),
        )
    }
    /// `n` corners the sub-pixel fit could not refine: left out (routine) or kept at the
    /// detector's position (result-changing).
    pub fn corners_unrefined(view: &str, n: usize, kept: bool) -> Self {
        let (kind, how) = if kept {
            (
                WarningKind::CornersKeptUnrefined,
                "kept at the detector's position",
            )
        } else {
            (WarningKind::CornersLeftOut, "left out")
        };
        Self::new(
            kind,
            Some(view),
            format!("{n} corner(s) could not be refined ({how})"),
        )
    }
    /// The board orientation of `view` was chosen by convention because `why` (routine).
    pub fn orientation_chosen(view: &str, why: &str) -> Self {
        Self::new(
            WarningKind::OrientationChosen,
            Some(view),
            format!("orientation chosen with corner 0 towards the image top-left: {why}; a board turned by more than 90 degrees between views would be labelled inconsistently"),
        )
    }
    /// The level of this warning (from its kind).
    pub fn level(&self) -> WarningLevel {
        self.kind.level()
    }
    /// Routine: counted, not printed one by one.
    pub fn is_routine(&self) -> bool {
        self.level() == WarningLevel::Routine
    }
}

impl std::fmt::Display for Warning {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match &self.view {
            Some(v) => write!(f, "view '{v}': {}", self.message),
            None => write!(f, "{}", self.message),
        }
    }
}

/// The routine warnings of one kind, counted: the views they name (in the order met) and one
/// line that says what they are. In the result file ([`crate::Calibration::routine`]) and the
/// HTML report.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct RoutineNote {
    /// The kind (always of [`WarningLevel::Routine`]).
    pub kind: WarningKind,
    /// What they say: the message when every warning of the kind says the same, else the
    /// kind's [`WarningKind::describe`].
    pub message: String,
    /// The views named, each once.
    pub views: Vec<String>,
    /// How many warnings were counted (a view may have more than one).
    pub count: usize,
}

impl RoutineNote {
    /// Views named in [`std::fmt::Display`] before the rest is only counted.
    pub const SHOWN: usize = 8;
}

impl std::fmt::Display for RoutineNote {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.views.is_empty() {
            return write!(f, "{} ({}x)", self.message, self.count);
        }
        let shown: Vec<&str> = self
            .views
            .iter()
            .take(Self::SHOWN)
            .map(String::as_str)
            .collect();
        write!(
            f,
            "{} in {} view(s): {}",
            self.message,
            self.views.len(),
            shown.join(", ")
        )?;
        if self.views.len() > Self::SHOWN {
            write!(f, " and {} more", self.views.len() - Self::SHOWN)?;
        }
        Ok(())
    }
}

/// Count the routine warnings of `warnings` in one [`RoutineNote`] per kind (in the order of
/// [`WarningKind::ALL`]); the result-changing ones are not counted.
pub fn routine_notes<'a>(warnings: impl IntoIterator<Item = &'a Warning>) -> Vec<RoutineNote> {
    let mut notes: Vec<RoutineNote> = Vec::new();
    let mut same: Vec<bool> = Vec::new();
    for w in warnings.into_iter().filter(|w| w.is_routine()) {
        let i = match notes.iter().position(|n| n.kind == w.kind) {
            Some(i) => i,
            None => {
                notes.push(RoutineNote {
                    kind: w.kind,
                    message: w.message.clone(),
                    views: vec![],
                    count: 0,
                });
                same.push(true);
                notes.len() - 1
            }
        };
        let n = &mut notes[i];
        n.count += 1;
        same[i] &= n.message == w.message;
        if let Some(v) = &w.view {
            if !n.views.contains(v) {
                n.views.push(v.clone());
            }
        }
    }
    for (n, same) in notes.iter_mut().zip(same) {
        if !same {
            n.message = n.kind.describe().to_string();
        }
    }
    notes.sort_by_key(|n| n.kind);
    notes
}

/// Add the counts of `more` to `into`, kind by kind (a view named by both counted once).
pub fn merge_routine(into: &mut Vec<RoutineNote>, more: Vec<RoutineNote>) {
    for m in more {
        match into.iter_mut().find(|n| n.kind == m.kind) {
            Some(n) => {
                if n.message != m.message {
                    n.message = n.kind.describe().to_string();
                }
                n.count += m.count;
                for v in m.views {
                    if !n.views.contains(&v) {
                        n.views.push(v);
                    }
                }
            }
            None => into.push(m),
        }
    }
    into.sort_by_key(|n| n.kind);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kind_spelling_is_the_serde_one_and_old_files_read_as_other() {
        for k in WarningKind::ALL {
            let j = serde_json::to_string(&k).unwrap_or_default();
            assert_eq!(j, format!("\"{}\"", k.as_str()));
            assert_eq!(k.to_string(), k.as_str());
        }
        let old: Warning =
            serde_json::from_str(r#"{"view":"a.png","message":"x"}"#).expect("old warning");
        assert_eq!(old.kind, WarningKind::Other);
        assert_eq!(old.level(), WarningLevel::ResultChanging);
    }

    #[test]
    fn warning_round_trips_through_json_with_its_kind() {
        let ws = vec![
            Warning::spot_saturated(Some("a.png"), 3),
            Warning::corners_unrefined("b.png", 2, false),
            Warning::global("range model misfit".into()).of_kind(WarningKind::RangeModel),
        ];
        let j = serde_json::to_string(&ws).unwrap_or_default();
        assert!(j.contains(r#""kind":"spot_saturated""#), "{j}");
        let back: Vec<Warning> = serde_json::from_str(&j).expect("warnings read back");
        assert_eq!(back, ws);
        let notes = routine_notes(&ws);
        let j = serde_json::to_string(&notes).unwrap_or_default();
        let back: Vec<RoutineNote> = serde_json::from_str(&j).expect("notes read back");
        assert_eq!(back, notes);
    }

    #[test]
    fn routine_ones_are_counted_per_kind_with_their_views() {
        let ws = vec![
            Warning::spot_saturated(Some("a.png"), 3),
            Warning::spot_saturated(Some("b.png"), 9),
            Warning::corners_unrefined("b.png", 2, false),
            Warning::corners_unrefined("c.png", 5, true),
            Warning::orientation_chosen("a.png", "the ends look alike"),
            Warning::orientation_chosen("c.png", "the ends look alike"),
            Warning::view("c.png", "range is an outlier".into()).of_kind(WarningKind::Outlier),
        ];
        let n = routine_notes(&ws);
        assert_eq!(n.len(), 3, "{n:?}");
        assert_eq!(n[0].kind, WarningKind::SpotSaturated);
        assert_eq!(n[0].views, ["a.png", "b.png"]);
        // the messages differ: the kind's description heads the line
        assert_eq!(
            n[0].to_string(),
            format!(
                "{} in 2 view(s): a.png, b.png",
                WarningKind::SpotSaturated.describe()
            )
        );
        assert_eq!(n[1].kind, WarningKind::CornersLeftOut);
        assert_eq!((n[1].count, n[1].views.len()), (1, 1));
        // the same message every time: the message itself heads the line
        assert_eq!(n[2].kind, WarningKind::OrientationChosen);
        assert!(n[2]
            .to_string()
            .starts_with("orientation chosen with corner 0"));
        assert!(n[2].to_string().ends_with("2 view(s): a.png, c.png"));
        // kept unrefined corners change the result: not counted
        assert!(ws[3].level() == WarningLevel::ResultChanging);
        let many: Vec<Warning> = (0..20)
            .map(|k| Warning::spot_saturated(Some(&format!("{k:04}")), 1))
            .collect();
        let line = routine_notes(&many)[0].to_string();
        assert!(
            line.contains("20 view(s)") && line.ends_with(" and 12 more"),
            "{line}"
        );
    }
}
