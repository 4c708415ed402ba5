//! Input validation before any estimate: views and laser data that cannot be used are set aside
//! with a warning; `--laser auto` decides whether the beam is visible.

use super::*;

/// Validate and clean observations: bad values become "not seen" with a warning naming the view.
pub fn sanitize(obs: &Observations) -> Result<(Observations, Vec<Warning>)> {
    let [w, h] = obs.image_size;
    if w == 0 || h == 0 {
        return Err(Error::Invalid(format!(
            "image_size {w}x{h}: both must be positive"
        )));
    }
    let b = &obs.board;
    if b.cols < 2 || b.rows < 2 || !(b.square_mm.is_finite() && b.square_mm > 0.0) {
        return Err(Error::Invalid(format!(
            "board {}x{} inner corners, square {} mm: need at least 2x2 corners and a positive square size",
            b.cols, b.rows, b.square_mm
        )));
    }
    if obs.views.is_empty() {
        return Err(Error::TooFewViews {
            usable: 0,
            needed: 3,
            hint: "the observation file has no views".into(),
        });
    }
    let mut out = obs.clone();
    let mut warns = Vec::new();
    let mut names = std::collections::HashSet::new();
    let inside = |p: &[f64; 2]| {
        p[0] >= -0.5 && p[1] >= -0.5 && p[0] <= w as f64 - 0.5 && p[1] <= h as f64 - 0.5
    };
    for v in &mut out.views {
        if !names.insert(v.name.clone()) {
            warns.push(Warning::view(
                &v.name,
                "duplicate view name: names in reports will be ambiguous".into(),
            ));
        }
        if v.corners.len() != b.len() {
            return Err(Error::BadView {
                view: v.name.clone(),
                reason: format!(
                    "{} corner entries but the board has {}x{} = {} inner corners; fix the board size or the file",
                    v.corners.len(),
                    b.cols,
                    b.rows,
                    b.len()
                ),
            });
        }
        let mut bad = 0;
        for c in &mut v.corners {
            if let Some(p) = c {
                if !(p[0].is_finite() && p[1].is_finite() && inside(p)) {
                    *c = None;
                    bad += 1;
                }
            }
        }
        if bad > 0 {
            warns.push(
                Warning::view(
                    &v.name,
                    format!("{bad} corners NaN or outside the image: ignored"),
                )
                .of_kind(WarningKind::DatasetEntry),
            );
        }
        if let Some(p) = v.laser_px {
            if !(p[0].is_finite() && p[1].is_finite() && inside(&p)) {
                warns.push(
                    Warning::view(
                        &v.name,
                        format!(
                            "laser spot ({}, {}) NaN or outside the image: ignored",
                            p[0], p[1]
                        ),
                    )
                    .of_kind(WarningKind::DatasetEntry),
                );
                v.laser_px = None;
            }
        }
        if let Some(r) = v.range_mm {
            if !(r.is_finite() && r > 0.0) {
                warns.push(
                    Warning::view(
                        &v.name,
                        format!("range {r} mm is not a positive number: ignored"),
                    )
                    .of_kind(WarningKind::DatasetEntry),
                );
                v.range_mm = None;
            }
        }
    }
    Ok((out, warns))
}

/// The `--laser auto` decision: `(visible, boards, spots)`. Visible with spots on at least 2
/// boards and at least half of them, or, failing half, when fewer than 6 views have a range (the
/// invisible-beam solve needs 6). Boards: views with at least 4 corners.
pub fn auto_laser_visible(obs: &Observations) -> (bool, usize, usize) {
    let board = |v: &crate::obs::View| v.n_corners() >= 4;
    let boards = obs.views.iter().filter(|v| board(v)).count();
    let spots = obs
        .views
        .iter()
        .filter(|v| board(v) && v.laser_px.is_some())
        .count();
    let ranges = obs
        .views
        .iter()
        .filter(|v| board(v) && v.range_mm.is_some())
        .count();
    let visible = spots >= 2 && (2 * spots >= boards || ranges < 6);
    (visible, boards, spots)
}

/// `--laser auto`: a beam is taken as visible when at least half of the boards show a spot. A
/// few "spots" in a set with an invisible beam are reflections or glints (the real altimeter set
/// has 3-5 in 35 views); with ranges on at least 6 views the invisible-beam solve is then the sound
/// one, so those spots are dropped, and said so.
pub(super) fn auto_invisible(obs: &mut Observations, warnings: &mut Vec<Warning>) {
    let (visible, boards, spots) = auto_laser_visible(obs);
    if spots > 0 && !visible {
        for v in &mut obs.views {
            v.laser_px = None;
        }
        warnings.push(Warning::global(format!(
            "--laser auto: only {spots} of {boards} boards show a laser spot, so the beam is taken as invisible and those spots are ignored (reflections?); use --laser visible to use them"
        )).of_kind(WarningKind::Fallback));
    }
}
