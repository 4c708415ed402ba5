//! Issue #3 target "end to end on rendered Table-2 images: the calibrated parameters within 1.5x
//! the errors of the point-level calibration at the same noise". Renders 12-view Table-2
//! datasets (0.6 px blur, vignetting, sensor noise, red spot, 1 mm range noise), detects corners
//! and spots, calibrates, and compares the RMS errors over seeds with the Cramer-Rao bound at the
//! noise the detector actually produced (the point-level ML estimate reaches that bound:
//! `core_truth::ml_estimate_is_efficient_table2`). A detector bias (corners or spot pulled one
//! way) shows here as errors well above the bound.
//!
//! `cargo test --release -p lrfcal --test pipeline_end_to_end -- --nocapture`

use lrfcal::calib::cramer_rao;
use lrfcal::detect::{detect_dataset, DetectOptions};
use lrfcal::sim::render::{render_dataset, DatasetOptions};
use lrfcal::sim::{Noise, Rig};
use lrfcal::{calibrate, Options};
use rayon::prelude::*;

/// Per seed: errors and bounds of fu, fv, u0, v0, origin (mm), direction (deg).
type Row = ([f64; 6], [f64; 6]);

#[test]
fn rendered_pipeline_is_within_1_5x_of_the_point_level_bound() {
    let rig = Rig::table2();
    let opts = Options::default();
    let seeds: Vec<u64> = (1..=8).collect();
    let res: Vec<Row> = seeds
        .par_iter()
        .map(|&seed| {
            let dir = tempfile::tempdir().expect("tempdir");
            let ds_opts = DatasetOptions {
                range_noise_mm: 1.0,
                ..DatasetOptions::default()
            };
            let truth = render_dataset(&rig, 12, &ds_opts, seed, dir.path()).expect("render");
            let ds = lrfcal::io::Dataset::open(dir.path()).expect("dataset");
            let (obs, _) = detect_dataset(&ds, &DetectOptions::default(), |_| {});
            assert_eq!(
                obs.views.iter().filter(|v| v.n_corners() > 0).count(),
                12,
                "seed {seed}: a board was missed"
            );
            let cal = calibrate(&obs, &opts).expect("calibrate");
            let noise = Noise::new(cal.metrics.sigma_corner_px, cal.metrics.sigma_spot_px, 1.0);
            let (crb, _) = cramer_rao(&obs, &truth, &noise, &opts).expect("bound");
            let (c, b) = (cal.camera(), cal.beam().expect("beam"));
            let k = &truth.camera.intrinsics;
            let norm3 = |v: [f64; 3]| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
            (
                [
                    c.intrinsics.fu - k.fu,
                    c.intrinsics.fv - k.fv,
                    c.intrinsics.u0 - k.u0,
                    c.intrinsics.v0 - k.v0,
                    (b.origin - truth.beam.origin).norm(),
                    b.angle_deg(&truth.beam),
                ],
                [
                    crb.fx,
                    crb.fy,
                    crb.cx,
                    crb.cy,
                    norm3(crb.origin_mm),
                    crb.direction_deg,
                ],
            )
        })
        .collect();
    let rms = |f: &dyn Fn(&Row) -> f64| {
        (res.iter().map(|r| f(r).powi(2)).sum::<f64>() / res.len() as f64).sqrt()
    };
    let mut worst = 0.0f64;
    for (k, name) in ["fu", "fv", "u0", "v0", "origin", "direction"]
        .iter()
        .enumerate()
    {
        let err = rms(&|r| r.0[k]);
        let bound = rms(&|r| r.1[k]);
        eprintln!(
            "{name:>9}: RMS error {err:.4}  point-level CRB {bound:.4}  ratio {:.2}",
            err / bound
        );
        worst = worst.max(err / bound);
    }
    // 8 seeds: an RMS ratio's sampling spread is ~25 %; 1.5 is the target, and a
    // detector bias of the order of the bound (~0.1 px on the focal) already reaches it
    assert!(worst <= 1.5, "worst RMS error / bound {worst:.2} > 1.5");
}
