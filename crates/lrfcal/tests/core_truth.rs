//! Calibration core against ground truth from the point-level simulator (issue #2 targets).
#![allow(clippy::type_complexity)]

use lrfcal::calib::{cramer_rao, CenterMode, CostKind, ModelOptions};
use lrfcal::camera::{Brown, Camera, Distortion, Intrinsics, ModelKind};
use lrfcal::sim::{Noise, Rig, Scenario};
use lrfcal::{calibrate, Options};
use rayon::prelude::*;

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(1e-12)
}

/// Every parameter of the camera and the beam against truth, relative (origin against 50 mm).
fn max_rel_error(cal: &lrfcal::Calibration, truth: &lrfcal::sim::Truth) -> f64 {
    let c = cal.camera();
    let (a, b) = (&c.intrinsics, &truth.camera.intrinsics);
    let mut e = [
        rel(a.fu, b.fu),
        rel(a.fv, b.fv),
        rel(a.u0, b.u0),
        rel(a.v0, b.v0),
    ]
    .into_iter()
    .fold(0.0, f64::max);
    if let (Distortion::Division(d), Distortion::Division(t)) =
        (c.distortion, truth.camera.distortion)
    {
        e = e
            .max(rel(d.l1, t.l1))
            .max(rel(d.l2, t.l2))
            .max(rel(d.center[0], t.center[0]))
            .max(rel(d.center[1], t.center[1]));
    }
    let beam = cal.beam().expect("beam");
    e.max((beam.origin - truth.beam.origin).norm() / 50.0)
        .max(beam.angle_deg(&truth.beam).to_radians())
}

#[test]
fn zero_noise_recovers_every_parameter() {
    for scenario in [Scenario::Table2, Scenario::WideAngle, Scenario::TiltedBeam] {
        let rig = Rig::scenario(scenario);
        let (obs, truth) = rig.simulate(12, Noise::none(), 3, false).expect("sim");
        let cal = calibrate(&obs, &Options::default()).expect("calibrate");
        let e = max_rel_error(&cal, &truth);
        assert!(e < 1e-6, "{scenario:?}: refined max relative error {e:e}");
        let lin = calibrate(
            &obs,
            &Options {
                linear_only: true,
                ..Options::default()
            },
        )
        .expect("linear");
        let e = max_rel_error(&lin, &truth);
        assert!(e < 1e-3, "{scenario:?}: linear max relative error {e:e}");
        assert!(cal.metrics.reprojection_rms_px < 1e-6);
    }
}

#[test]
fn zero_noise_invisible_beam() {
    let rig = Rig::table2();
    let (obs, truth) = rig.simulate(12, Noise::none(), 4, true).expect("sim");
    assert!(obs.views.iter().all(|v| v.laser_px.is_none()));
    let cal = calibrate(&obs, &Options::default()).expect("calibrate");
    assert!(!cal.laser.as_ref().expect("laser").visible);
    assert!(max_rel_error(&cal, &truth) < 1e-6);
}

#[test]
fn model_options_recover_truth() {
    // distortion centre tied to the principal point, one coefficient, estimated skew
    let mut rig = Rig::table2();
    let Distortion::Division(mut d) = rig.camera.distortion else {
        unreachable!()
    };
    d.center = [512.0, 384.0];
    d.l2 = 0.0;
    rig.camera.distortion = Distortion::Division(d);
    rig.camera.intrinsics.skew = 0.8;
    let (obs, truth) = rig.simulate(12, Noise::none(), 5, false).expect("sim");
    let opts = Options {
        model: ModelOptions {
            kind: ModelKind::Division,
            estimate_skew: true,
            center: CenterMode::Tied,
            two_coeffs: false,
        },
        ..Options::default()
    };
    let cal = calibrate(&obs, &opts).expect("calibrate");
    assert!(
        (cal.camera.skew - 0.8).abs() < 1e-6,
        "skew {}",
        cal.camera.skew
    );
    assert_eq!(cal.camera.lambda.expect("lambda")[1], 0.0);
    assert!(max_rel_error(&cal, &truth) < 1e-6);
}

#[test]
fn brown_model_recovers_brown_camera() {
    let mut rig = Rig::table2();
    rig.camera = Camera {
        intrinsics: Intrinsics::new(850.0, 852.0, 0.0, 515.0, 380.0),
        distortion: Distortion::Brown(Brown {
            k1: -0.12,
            k2: 0.05,
            p1: 0.001,
            p2: -0.0008,
            k3: 0.0,
        }),
    };
    let (obs, _) = rig.simulate(12, Noise::none(), 6, false).expect("sim");
    let opts = Options {
        model: ModelOptions {
            kind: ModelKind::Brown,
            ..ModelOptions::default()
        },
        ..Options::default()
    };
    let cal = calibrate(&obs, &opts).expect("calibrate");
    let b = cal.camera.brown.expect("brown");
    assert!(
        (cal.camera.fx - 850.0).abs() < 1e-5 && (cal.camera.cy - 380.0).abs() < 1e-5,
        "{:?}",
        cal.camera
    );
    assert!(
        (b[0] + 0.12).abs() < 1e-7 && (b[2] - 0.001).abs() < 1e-8,
        "{b:?}"
    );
    assert!(cal.metrics.reprojection_rms_px < 1e-6);
}

/// Monte Carlo over 100 seeds at the Table-2 rig (12 views, 0.5 px, 1 mm): the ML estimate's RMS
/// errors against the Cramer-Rao bound of the same model, and the formal std against both.
#[test]
fn ml_estimate_is_efficient_table2() {
    let rig = Rig::table2();
    let noise = Noise::new(0.5, 0.5, 1.0);
    let opts = Options::default();
    let res: Vec<([f64; 6], [f64; 6], [f64; 6])> = (0..100u64)
        .into_par_iter()
        .map(|seed| {
            let (obs, truth) = rig.simulate(12, noise, 1000 + seed, false).expect("sim");
            let cal = calibrate(&obs, &opts).expect("calibrate");
            let (crb, _) = cramer_rao(&obs, &truth, &noise, &opts).expect("bound");
            let (c, b) = (cal.camera(), cal.beam().expect("beam"));
            let k = &truth.camera.intrinsics;
            let norm3 = |v: [f64; 3]| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
            let e = [
                c.intrinsics.fu - k.fu,
                c.intrinsics.fv - k.fv,
                c.intrinsics.u0 - k.u0,
                c.intrinsics.v0 - k.v0,
                (b.origin - truth.beam.origin).norm(),
                b.angle_deg(&truth.beam),
            ];
            let bound = [
                crb.fx,
                crb.fy,
                crb.cx,
                crb.cy,
                norm3(crb.origin_mm),
                crb.direction_deg,
            ];
            let u = &cal.uncertainty;
            let formal = [u.fx, u.fy, u.cx, u.cy, norm3(u.origin_mm), u.direction_deg];
            (e, bound, formal)
        })
        .collect();
    let rms = |f: &dyn Fn(&([f64; 6], [f64; 6], [f64; 6])) -> f64| {
        (res.iter().map(|r| f(r).powi(2)).sum::<f64>() / res.len() as f64).sqrt()
    };
    for (k, name) in ["fu", "fv", "u0", "v0", "origin", "direction"]
        .iter()
        .enumerate()
    {
        let err = rms(&|r| r.0[k]);
        let bound = rms(&|r| r.1[k]);
        let formal = rms(&|r| r.2[k]);
        eprintln!(
            "{name:>9}: RMS error {err:.4}  CRB {bound:.4}  ratio {:.3}  formal std {formal:.4}",
            err / bound
        );
        // 100 trials: the ratio's own sampling spread is ~7 %; 1.2 fails any inefficient estimator
        assert!(
            err / bound < 1.2,
            "{name}: RMS error {err} vs bound {bound}"
        );
        assert!(
            err / bound > 0.8,
            "{name}: error below the bound: the bound is wrong"
        );
        assert!(
            (formal / bound - 1.0).abs() < 0.15,
            "{name}: formal std {formal} vs bound {bound}"
        );
    }
}

/// Ignoring the ranges when fitting the camera (camera-only calibration, then the beam from the
/// fixed camera, as with OpenCV glue) is several times worse on the focal length and the origin.
#[test]
fn joint_estimate_beats_camera_only() {
    let rig = Rig::table2();
    let noise = Noise::new(0.5, 0.5, 1.0);
    let res: Vec<(f64, f64, f64, f64)> = (0..40u64)
        .into_par_iter()
        .map(|seed| {
            let (obs, truth) = rig.simulate(12, noise, 2000 + seed, false).expect("sim");
            let joint = calibrate(&obs, &Options::default()).expect("joint");
            // camera only: no laser data at all
            let mut cam_obs = obs.clone();
            for v in &mut cam_obs.views {
                v.laser_px = None;
                v.range_mm = None;
            }
            let cam_only = calibrate(
                &cam_obs,
                &Options {
                    camera_only: true,
                    ..Options::default()
                },
            )
            .expect("camera only");
            // then the beam with that camera held: linear spots + ranges
            let cam = cam_only.camera();
            let mut spots = vec![];
            let mut ranges = vec![];
            for (v, vr) in obs.views.iter().zip(&cam_only.views) {
                let pose = lrfcal::geometry::Pose::from(&vr.pose.expect("pose"));
                let px = v.laser_px.expect("spot");
                spots.push(
                    lrfcal::init::laser::spot_point(
                        &cam,
                        &pose,
                        &nalgebra::Vector2::new(px[0], px[1]),
                    )
                    .expect("spot"),
                );
                ranges.push(v.range_mm);
            }
            let beam = lrfcal::init::laser::beam_from_spots(&spots, &ranges).expect("beam");
            let k = truth.camera.intrinsics.fu;
            (
                (joint.camera.fx - k).powi(2),
                (cam_only.camera.fx - k).powi(2),
                (joint.beam().expect("beam").origin - truth.beam.origin).norm_squared(),
                (beam.origin - truth.beam.origin).norm_squared(),
            )
        })
        .collect();
    let n = res.len() as f64;
    let f = |g: &dyn Fn(&(f64, f64, f64, f64)) -> f64| (res.iter().map(g).sum::<f64>() / n).sqrt();
    let (fj, fc, oj, oc) = (f(&|r| r.0), f(&|r| r.1), f(&|r| r.2), f(&|r| r.3));
    eprintln!("focal RMS: joint {fj:.3} px, camera-only {fc:.3} px ({:.1}x); origin RMS: joint {oj:.3} mm, camera-only {oc:.3} mm ({:.1}x)", fc / fj, oc / oj);
    // measured 1.9x on focal and origin for these poses (see the issue note); 1.5 fails an
    // estimator that ignores the ranges
    assert!(fc / fj > 1.5, "focal: camera-only {fc} vs joint {fj}");
    assert!(oc / oj > 1.5, "origin: camera-only {oc} vs joint {oj}");
}

#[test]
fn paper_cost_runs_and_is_close() {
    let (obs, truth) = Rig::table2()
        .simulate(12, Noise::new(0.5, 0.5, 1.0), 7, false)
        .expect("sim");
    let cal = calibrate(
        &obs,
        &Options {
            cost: CostKind::Paper,
            ..Options::default()
        },
    )
    .expect("paper");
    assert!(rel(cal.camera.fx, truth.camera.intrinsics.fu) < 0.02);
    assert!(cal.metrics.e_dr > cal.metrics.e_rp * 0.5);
}
