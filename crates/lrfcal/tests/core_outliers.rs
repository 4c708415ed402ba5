//! Outliers among 12 views (issue #2 rejection, issue #7 targets): each is flagged by name and
//! the result stays close to the clean one.

use lrfcal::sim::{Noise, Rig, Truth};
use lrfcal::{calibrate, Calibration, Observations, Options};

fn errors(cal: &Calibration, truth: &Truth) -> (f64, f64) {
    let b = cal.beam().expect("beam");
    (
        (cal.camera.fx - truth.camera.intrinsics.fu).abs(),
        (b.origin - truth.beam.origin).norm(),
    )
}

/// Clean vs corrupted over several seeds: flagged every time, errors within 1.2x of clean (RMS).
fn check(corrupt: impl Fn(&mut Observations), view: &str, needle: &str) {
    let rig = Rig::table2();
    let (mut se_c, mut se_o, mut so_c, mut so_o) = (0.0, 0.0, 0.0, 0.0);
    // issue 13: good spots and ranges are tested at a 0.1 % false-alarm rate per datum, so over
    // 10 sets of 24 laser data about 0.24 false alarms are expected; at most 1 is allowed
    let mut false_alarms = 0;
    for seed in 0..10u64 {
        let (obs, truth) = rig
            .simulate(12, Noise::new(0.5, 0.5, 1.0), 300 + seed, false)
            .expect("sim");
        let clean = calibrate(&obs, &Options::default()).expect("clean");
        let mut bad = obs.clone();
        corrupt(&mut bad);
        let cal = calibrate(&bad, &Options::default()).expect("corrupted");
        assert!(
            cal.warnings
                .iter()
                .any(|w| w.view.as_deref() == Some(view) && w.message.contains(needle)),
            "seed {seed}: not flagged: {:?}",
            cal.warnings
        );
        let other: Vec<_> = cal
            .warnings
            .iter()
            .filter(|w| w.view.as_deref().is_some_and(|v| v != view))
            .collect();
        false_alarms += other.len();
        assert!(
            other
                .iter()
                .all(|w| w.message.contains("fails the outlier test")),
            "seed {seed}: good views flagged: {:?}",
            cal.warnings
        );
        assert!(
            false_alarms <= 1,
            "seed {seed}: {false_alarms} good data flagged: {:?}",
            cal.warnings
        );
        let (c1, o1) = errors(&clean, &truth);
        let (c2, o2) = errors(&cal, &truth);
        se_c += c1 * c1;
        se_o += o1 * o1;
        so_c += c2 * c2;
        so_o += o2 * o2;
    }
    let (rc, ro) = ((so_c / se_c).sqrt(), (so_o / se_o).sqrt());
    eprintln!("{needle}: focal error ratio {rc:.3}, origin error ratio {ro:.3} (corrupted / clean, RMS over 10 seeds)");
    assert!(
        rc < 1.2 && ro < 1.2,
        "errors grew: focal x{rc:.2}, origin x{ro:.2}"
    );
}

#[test]
fn range_off_by_100_mm_is_rejected() {
    check(
        |o| *o.views[4].range_mm.as_mut().expect("range") += 100.0,
        "0005",
        "range not used",
    );
}

#[test]
fn spot_on_a_reflection_is_rejected() {
    check(
        |o| {
            let p = o.views[7].laser_px.as_mut().expect("spot");
            p[0] += 35.0;
            p[1] -= 20.0;
        },
        "0008",
        "spot not used",
    );
}

#[test]
fn partly_mislabelled_board_is_rejected() {
    // one row of corners labelled one square off (a typical grid-growing failure)
    check(
        |o| {
            let v = &mut o.views[2];
            let row = 3 * 10;
            let first = v.corners[row];
            for c in 0..9 {
                v.corners[row + c] = v.corners[row + c + 1];
            }
            v.corners[row + 9] = first;
        },
        "0003",
        "view rejected",
    );
}

#[test]
fn board_shifted_by_one_square_is_harmless() {
    // The whole grid labelled one column off is the same board plane with a translated pose:
    // nothing in the data can tell, and nothing needs to: the calibration equals that of the
    // correctly labelled view without its first column (the same pixels).
    let (obs, _) = Rig::table2()
        .simulate(12, Noise::new(0.5, 0.5, 1.0), 11, false)
        .expect("sim");
    let mut dropped = obs.clone();
    let mut shifted = obs.clone();
    for r in 0..7 {
        dropped.views[5].corners[r * 10] = None;
        for c in 0..9 {
            shifted.views[5].corners[r * 10 + c] = obs.views[5].corners[r * 10 + c + 1];
        }
        shifted.views[5].corners[r * 10 + 9] = None;
    }
    let a = calibrate(&dropped, &Options::default()).expect("dropped");
    let b = calibrate(&shifted, &Options::default()).expect("shifted");
    assert!(b.warnings.is_empty(), "{:?}", b.warnings);
    assert!(
        (a.camera.fx - b.camera.fx).abs() < 1e-6,
        "{} vs {}",
        a.camera.fx,
        b.camera.fx
    );
    let (oa, ob) = (
        a.beam().expect("beam").origin,
        b.beam().expect("beam").origin,
    );
    assert!((oa - ob).norm() < 1e-6);
}
