//! Issue 13: noise from the data, outliers by standardized residuals, a result or an error.

use lrfcal::calib::Options;
use lrfcal::sim::{Noise, Rig};
use lrfcal::{calibrate, Error};

fn range_noise(cal: &lrfcal::Calibration) -> lrfcal::calib::NoiseLevel {
    cal.metrics
        .noise
        .as_ref()
        .and_then(|n| n.range_mm.clone())
        .expect("range noise reported")
}

#[test]
fn range_noise_of_15_mm_is_estimated_from_the_data() {
    // visible beam, 20 views, 15 mm range noise, --range-sigma not given (prior 1 mm)
    let mut est = Vec::new();
    for seed in 1..=4 {
        let (obs, _) = Rig::table2()
            .simulate(20, Noise::new(0.5, 0.5, 15.0), seed, false)
            .expect("simulate");
        let cal = calibrate(&obs, &Options::default()).expect("calibrate");
        let n = range_noise(&cal);
        assert!(n.estimated && n.source == "estimated", "{n:?}");
        est.push(n.value);
    }
    let mean = est.iter().sum::<f64>() / est.len() as f64;
    assert!(
        (mean - 15.0).abs() < 3.0,
        "estimated range sigma {est:?}, mean {mean:.2} mm"
    );
    // imposed: reported as given
    let (obs, _) = Rig::table2()
        .simulate(12, Noise::new(0.5, 0.5, 15.0), 1, false)
        .expect("simulate");
    let opts = Options {
        sigma_range_mm: 7.0,
        estimate_range_noise: false,
        ..Options::default()
    };
    let n = range_noise(&calibrate(&obs, &opts).expect("calibrate"));
    assert!(
        !n.estimated && n.source == "given" && n.value == 7.0,
        "{n:?}"
    );
}

/// Planted: a range 150 mm off and a spot 12 px off, in three sets. Both are caught in every
/// set. Good data: at the stated false-alarm rate (0.001 per datum) a good datum may fail its
/// test by chance, so the test allows at most one of the 3 x 22 good ranges and spots set aside,
/// and only as a borderline case (p above alpha / 10); a good datum thrown out grossly fails.
#[test]
fn planted_range_and_spot_outliers_are_caught_and_no_good_datum_dropped() {
    let alpha = Options::default().outlier_alpha;
    let mut good_set_aside = Vec::new();
    for seed in [1u64, 2, 3] {
        let (mut obs, _) = Rig::table2()
            .simulate(12, Noise::new(0.5, 0.5, 1.0), seed, false)
            .expect("simulate");
        // a range 150 mm off on view 3, a spot 12 px off on view 7
        *obs.views[3].range_mm.as_mut().expect("range") += 150.0;
        obs.views[7].laser_px.as_mut().expect("spot")[0] += 12.0;
        let cal = calibrate(&obs, &Options::default()).expect("calibrate");
        for (i, v) in cal.views.iter().enumerate() {
            assert!(v.used, "seed {seed}: view {i} dropped");
            for (what, used, planted, test) in [
                ("range", v.range_used, i == 3, &v.range_test),
                ("spot", v.spot_used, i == 7, &v.spot_test),
            ] {
                if planted {
                    assert!(
                        !used,
                        "seed {seed}: planted {what} of view {i} kept: {test:?}"
                    );
                } else if !used {
                    let p = test.as_ref().map_or(0.0, |t| t.p_value);
                    assert!(
                        p > alpha / 10.0,
                        "seed {seed}: good {what} of view {i} set aside grossly: {test:?}"
                    );
                    good_set_aside.push(format!("seed {seed} view {i} {what} (p {p:.2e})"));
                }
            }
        }
        let t = cal.views[3].range_test.as_ref().expect("range test");
        assert!(!t.passes() && t.standardized.abs() > 10.0, "{t:?}");
        let t = cal.views[7].spot_test.as_ref().expect("spot test");
        assert!(!t.passes(), "{t:?}");
        let good = cal.views[0].range_test.as_ref().expect("range test");
        assert!(good.passes() && good.in_fit, "{good:?}");
    }
    assert!(
        good_set_aside.len() <= 1,
        "good data set aside: {good_set_aside:?}"
    );
}

#[test]
fn identical_views_are_undetermined() {
    let (mut obs, _) = Rig::table2()
        .simulate(12, Noise::new(0.3, 0.3, 1.0), 1, false)
        .expect("simulate");
    let first = obs.views[0].clone();
    for (k, v) in obs.views.iter_mut().enumerate() {
        *v = lrfcal::obs::View {
            name: format!("v{k}"),
            ..first.clone()
        };
    }
    match calibrate(&obs, &Options::default()) {
        Err(Error::Undetermined { params, .. }) => assert!(params.contains("fx"), "{params}"),
        other => panic!(
            "expected Undetermined, got {:?}",
            other.map(|c| c.uncertainty.fx)
        ),
    }
    // --allow-degenerate writes it, marked
    let opts = Options {
        allow_degenerate: true,
        ..Options::default()
    };
    if let Ok(cal) = calibrate(&obs, &opts) {
        assert_eq!(cal.status, "degenerate");
    }
}

#[test]
fn no_ranges_is_undetermined_unless_camera_only() {
    let (mut obs, _) = Rig::table2()
        .simulate(10, Noise::new(0.3, 0.3, 1.0), 2, false)
        .expect("simulate");
    for v in &mut obs.views {
        v.range_mm = None;
    }
    match calibrate(&obs, &Options::default()) {
        Err(Error::Undetermined { params, .. }) => assert!(params.contains("laser"), "{params}"),
        other => panic!("expected Undetermined, got {:?}", other.map(|c| c.status)),
    }
    let opts = Options {
        camera_only: true,
        ..Options::default()
    };
    let cal = calibrate(&obs, &opts).expect("camera-only calibrates");
    assert!(cal.laser.is_none());
    assert_eq!(cal.status, "ok");
    assert!((cal.camera.fx - 850.0).abs() < 20.0, "fx {}", cal.camera.fx);
}

/// Issue 15 item 3: a spot's covariance from the spot fit is its weight, not only its shape.
/// The same set twice, one spot moved 4 px off; in the second set that spot's covariance is
/// 100x the others'. The moved spot pulls the beam (against the clean set's fit) in the first;
/// with its covariance 100x it must pull less than a third as much (weight 1/100: about 1/100 of
/// the pull; with the covariance used as a shape only, the pull is the same).
#[test]
fn a_spot_with_a_larger_covariance_moves_the_beam_less() {
    let (mut clean, _) = Rig::table2()
        .simulate(12, Noise::new(0.5, 0.5, 1.0), 5, false)
        .expect("simulate");
    for v in &mut clean.views {
        v.laser_px_cov = Some([[0.25, 0.02], [0.02, 0.3]]);
    }
    let opts = Options {
        reject_outliers: false,
        ..Options::default()
    };
    let j = 3;
    let mut moved = clean.clone();
    let p = moved.views[j].laser_px.as_mut().expect("spot");
    p[0] += 4.0;
    let mut wide = moved.clone();
    wide.views[j].laser_px_cov = Some([[25.0, 2.0], [2.0, 30.0]]);
    let beam = |o: &lrfcal::obs::Observations| {
        let c = calibrate(o, &opts).expect("calibrate");
        let b = c.beam().expect("beam");
        (b.origin, b.direction.normalize())
    };
    let (o0, d0) = beam(&clean);
    let pull = |o: &lrfcal::obs::Observations| {
        let (o1, d1) = beam(o);
        ((o1 - o0).norm(), d1.angle(&d0))
    };
    let (po, pd) = pull(&moved);
    let (wo, wd) = pull(&wide);
    assert!(
        po > 0.05 && pd > 1e-5,
        "the moved spot pulls: {po} mm, {pd} rad"
    );
    assert!(
        wo < po / 3.0 && wd < pd / 3.0,
        "covariance 100x: pull {wo:.3} mm / {wd:.2e} rad vs {po:.3} mm / {pd:.2e} rad"
    );
}

/// Two gross ranges among 12 of an invisible beam (the wide rig of `study robust`, trial 9:
/// -286 mm and +121 mm) masked each other before the robust range start: they inflated the
/// estimated range noise to 64 mm and both passed. The start (corners-only poses, a trimmed beam)
/// sets both aside and keeps every good range.
#[test]
fn masked_gross_ranges_of_an_invisible_beam_are_caught() {
    let set = study_set("wide", 9, true);
    let cal = match calibrate(&set.obs, &defaults()) {
        Ok(c) => c,
        Err(e) => panic!("calibrate: {e}"),
    };
    let planted: Vec<usize> = (0..set.obs.views.len())
        .filter(|&i| set.bad_range[i])
        .collect();
    assert_eq!(planted.len(), 2, "the set plants two ranges");
    for (i, v) in cal.views.iter().enumerate() {
        if set.bad_range[i] {
            assert!(!v.range_used, "planted range of view {i} kept");
        } else if set.obs.views[i].range_mm.is_some() {
            assert!(v.range_used, "good range of view {i} set aside");
        }
    }
}

/// The default options (the robust range start is on by default: `Options::robust_range_start`;
/// asserted so that these tests check the default).
fn defaults() -> Options {
    let o = Options::default();
    assert!(
        o.robust_range_start,
        "the robust range start is the default"
    );
    o
}

/// Trial `trial` of the `study robust` rig `rig` (12 views, seed 1), planted or clean.
fn study_set(rig: &str, trial: usize, plant: bool) -> lrfcal::study::robust::PlantedSet {
    use lrfcal::study::robust::{planted_set, RobustConfig, RobustRig};
    let Some(rig) = RobustRig::from_name(rig) else {
        panic!("rig {rig}");
    };
    let cfg = RobustConfig {
        rig,
        trials: 1,
        views: 12,
        seed: 1,
        plant,
        options: defaults(),
    };
    let seed = lrfcal::study::trial_seed(1, rig as usize, trial);
    match planted_set(&cfg, seed) {
        Some(set) => set,
        None => panic!("simulated set"),
    }
}

/// Clean altimeter sets (`study robust`, 15 mm noise, 1 cm quantisation) that the robust range
/// start (the default) once spoiled; each must be determined with every range kept.
/// - Trial 96: the start set aside two good ranges (at 0.97 and 1.81 m; F 24 and 51 against
///   10.8 in the final fit) when it took its range-noise estimate, with `inliers - 5` dof, as
///   nearly exact (the corners' common camera mode explained most of the plane residuals); with
///   the estimate's own dof (restricted-likelihood information) every good range is kept.
/// - Trial 0: the start re-admitted the linear stage's four suspects without a refit, so the
///   final covariance weighted 12 ranges of 15 mm noise at the 1 mm prior of the 8-range fit
///   (sandwich x19, "not determined", exit 3).
#[test]
fn clean_altimeter_sets_keep_every_range_with_the_defaults() {
    for trial in [96, 0] {
        let set = study_set("altimeter", trial, false);
        let cal = match calibrate(&set.obs, &defaults()) {
            Ok(c) => c,
            Err(e) => panic!("trial {trial}: calibrate: {e}"),
        };
        for (i, v) in cal.views.iter().enumerate() {
            if set.obs.views[i].range_mm.is_some() {
                assert!(
                    v.range_used,
                    "trial {trial}: good range of view {i} set aside"
                );
            }
        }
    }
}

/// `Options::range_sigma_prior_dof`: `sigma_range_mm` as a prior worth `nu0` residuals. With a
/// weight far beyond the data's (1e6 pseudo-dof) the estimate is the prior whatever the data
/// say; with none it is the data's (15 mm noise, prior 1 mm); with as many pseudo-dof as the
/// data's redundancy it lies strictly between the two; the source says a prior was pooled.
#[test]
fn a_range_noise_prior_with_pseudo_dof_pools_with_the_data() {
    let (obs, _) = Rig::table2()
        .simulate(12, Noise::new(0.5, 0.5, 15.0), 2, false)
        .expect("simulate");
    let with = |nu0: f64| {
        let opts = Options {
            sigma_range_mm: 1.0,
            range_sigma_prior_dof: nu0,
            reject_outliers: false,
            range_model_auto: false,
            ..Options::default()
        };
        range_noise(&calibrate(&obs, &opts).expect("calibrate"))
    };
    let data = with(0.0);
    assert_eq!(data.source, "estimated", "{data:?}");
    assert!(data.value > 8.0, "data alone: {data:?}");
    let strong = with(1e6);
    assert!((strong.value - 1.0).abs() < 0.01, "{strong:?}");
    assert_eq!(strong.source, "estimated with prior");
    let even = with(data.redundancy);
    assert!(
        even.value > 1.5 && even.value < data.value - 1.0,
        "pooled {even:?} between the prior 1 mm and the data {data:?}"
    );
}
