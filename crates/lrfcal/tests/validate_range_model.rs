//! Range model `measured = s * true + b`: recovery of a known scale and offset, and selection.

mod validate_common;
use validate_common as common;

use lrfcal::calib::{LaserMode, RangeModel};
use lrfcal::sim::Noise;
use lrfcal::validate::select_range_model;
use lrfcal::{calibrate, Options};
use nalgebra::Vector3;

const S: f64 = 1.015;
const B: f64 = -30.0;

fn data(
    scale: f64,
    offset: f64,
    invisible: bool,
    seed: u64,
) -> (lrfcal::Observations, lrfcal::sim::Truth) {
    let rig = if invisible {
        common::small_wide()
    } else {
        common::small_table2()
    };
    let (mut obs, t) = rig
        .simulate(30, Noise::new(0.2, 0.3, 3.0), seed, invisible)
        .unwrap();
    for v in &mut obs.views {
        v.range_mm = v.range_mm.map(|r| scale * r + offset);
    }
    (obs, t)
}

/// On a 1-D beam the offset is absorbed into the origin: the estimated origin slides along the
/// beam by `delta` so that `b_eq = b - s * delta` is the offset relative to the true origin.
fn check_recovery(invisible: bool) {
    let (obs, truth) = data(S, B, invisible, 3);
    let opts = Options {
        laser: if invisible {
            LaserMode::Invisible
        } else {
            LaserMode::Visible
        },
        sigma_range_mm: 3.0,
        range_model: RangeModel::Scale,
        ..Options::default()
    };
    let cal = calibrate(&obs, &opts).unwrap();
    let l = cal.laser.as_ref().unwrap();
    let sd_s = cal.uncertainty.range_scale;
    assert!(sd_s > 0.0 && sd_s < 0.02, "scale std {sd_s}");
    assert!(
        (l.range_scale - S).abs() < 3.0 * sd_s,
        "scale {} +- {sd_s}, true {S}",
        l.range_scale
    );
    let d = truth.beam.direction;
    let delta = (Vector3::from(l.origin) - truth.beam.origin).dot(&d);
    let b_eq = l.range_offset_mm - l.range_scale * delta;
    // std of b_eq through the covariance (origin block and scale)
    let c = &cal.covariance;
    let mut jac = [0.0; 17];
    for k in 0..3 {
        jac[10 + k] = -l.range_scale * d[k];
    }
    jac[15] = -delta;
    let var: f64 = (0..17)
        .map(|i| (0..17).map(|j| jac[i] * c[i][j] * jac[j]).sum::<f64>())
        .sum();
    let sd_b = var.sqrt();
    assert!(sd_b > 0.0 && sd_b < 20.0, "offset std {sd_b}");
    assert!(
        (b_eq - B).abs() < 3.0 * sd_b,
        "equivalent offset {b_eq} +- {sd_b}, true {B}"
    );
}

#[test]
fn scale_and_offset_recovered_invisible_beam() {
    check_recovery(true);
}

#[test]
fn scale_and_offset_recovered_visible_beam() {
    check_recovery(false);
}

#[test]
fn selection_picks_scale_when_ranges_are_long() {
    let (obs, _) = data(1.03, B, false, 5);
    let opts = Options {
        sigma_range_mm: 3.0,
        ..Options::default()
    };
    let sel = select_range_model(&obs, &opts).unwrap();
    assert_eq!(sel.chosen, RangeModel::Scale, "{}", sel.table());
    let t = sel.tests.iter().find(|t| t.term == "scale").unwrap();
    assert!(t.p_value < 1e-4, "{}", sel.table());
    // 1-D: offsets are reported as not identifiable and never chosen
    for f in &sel.fits {
        let has_offset = matches!(f.model, RangeModel::Offset | RangeModel::OffsetScale);
        assert_eq!(f.identifiable, !has_offset, "{}", sel.table());
    }
    // the range sigma used for the common weights is the noise (3 mm, times the scale)
    assert!(
        sel.sigma_range_mm > 2.0 && sel.sigma_range_mm < 4.5,
        "{}",
        sel.table()
    );
}

#[test]
fn selection_keeps_none_when_ranges_are_true() {
    let (obs, _) = data(1.0, 0.0, false, 6);
    let opts = Options {
        sigma_range_mm: 3.0,
        ..Options::default()
    };
    let sel = select_range_model(&obs, &opts).unwrap();
    assert_eq!(sel.chosen, RangeModel::None, "{}", sel.table());
    let t = sel.tests.iter().find(|t| t.term == "scale").unwrap();
    assert!(t.statistic < 10.0, "{}", sel.table());
}
