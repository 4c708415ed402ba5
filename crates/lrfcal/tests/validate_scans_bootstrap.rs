//! Bootstrap of a 2-D / 3-D scanner extrinsic from board points segmented once (issue #8):
//! the re-solve from the segmented points reproduces the full pipeline, and on simulated data
//! (our model) the bootstrap std is near the formal one.

use lrfcal::lrf::sim::{LrfRig, Scanner};
use lrfcal::lrf::{calibrate_scans, calibrate_segmented, LrfKind, LrfOptions};
use lrfcal::validate::{bootstrap_scans, compare_extrinsics, segmented_observations};

fn check(scanner: Scanner, kind: LrfKind, views: usize, seed: u64) {
    let rig = LrfRig::new(scanner);
    let (obs, _) = rig.simulate(views, 0.3, seed).unwrap();
    let opts = LrfOptions::default();
    let base = calibrate_scans(&obs, &opts).unwrap();
    let seg = segmented_observations(&obs, &base);
    assert!(seg
        .views
        .iter()
        .zip(&base.views)
        .all(|(v, b)| v.scan_points.len() == b.board_point_indices.len()));
    let again = calibrate_segmented(&seg, kind, &opts).unwrap();
    let d = compare_extrinsics(&base, &again).unwrap();
    // the same points and the same refinement: the same optimum, far inside the uncertainty
    assert!(
        d.rotation_deg < 0.1 * d.rotation_predicted_deg
            && d.translation_mm < 0.1 * d.translation_predicted_mm,
        "{d:?}"
    );
    let (names, formal, boot, failed) = bootstrap_scans(
        &obs,
        &opts,
        &base,
        &lrfcal::validate::BootstrapOptions {
            samples: 60,
            seed: 4,
            ..Default::default()
        },
    )
    .unwrap();
    assert_eq!(failed, 0);
    let mut ratios = vec![];
    for k in 0..6 {
        let r = boot[k] / formal[k];
        eprintln!(
            "{:?} {:<10} formal {:.4} boot {:.4} ratio {r:.2}",
            kind, names[k], formal[k], boot[k]
        );
        // one data set of 12-24 views, 60 resamples: the ratio of one data set scatters by
        // 20-40 % (docs/validation.md); a band that still catches a unit or scaling error
        assert!(r > 0.5 && r < 2.0, "{}: bootstrap/formal {r:.2}", names[k]);
        ratios.push(r);
    }
    ratios.sort_by(f64::total_cmp);
    let med = 0.5 * (ratios[2] + ratios[3]);
    // the scanner bootstrap is the classical one (m = n, docs/lidar.md): with 12 views it is
    // inflated by resamples that lack the views informing a weak direction, 1.45x the formal
    // std (right on this simulation) for the 3-D set of seed 1; on real data (vlp16-odd) it is
    // the one that matches the halves' spread (1.04x), the m = 2n one 1.39x too small
    assert!(med > 0.7 && med < 1.7, "median bootstrap/formal {med:.2}");
}

#[test]
fn lidar_3d_bootstrap_from_segmented_points() {
    check(Scanner::lidar16(), LrfKind::ThreeD, 12, 1);
}

#[test]
fn line_scanner_2d_bootstrap_from_segmented_points() {
    check(Scanner::line_scanner(), LrfKind::TwoD, 24, 2);
}

/// Formal std vs spread over simulated data sets (pose + noise) vs the bootstrap, for several view
/// counts (ignored: `cargo test --release -p lrfcal --test validate_scans_bootstrap -- --ignored
/// --nocapture`).
#[test]
#[ignore]
fn study_scanner_bootstrap() {
    use rayon::prelude::*;
    for views in [12usize, 24] {
        let rig = LrfRig::new(Scanner::lidar16());
        let opts = LrfOptions::default();
        let (obs, _) = rig.simulate(views, 0.3, 1).unwrap();
        let base = calibrate_scans(&obs, &opts).unwrap();
        let eb = base.extrinsic();
        let vals: Vec<[f64; 6]> = (0..40u64)
            .into_par_iter()
            .filter_map(|s| {
                let (o, t) = rig.simulate(views, 0.3, 100 + s)?;
                let c = calibrate_scans(&o, &opts).ok()?;
                let e = c.extrinsic();
                let tr = lrfcal::geometry::Pose::from(&t.extrinsic);
                let _ = eb;
                // error against the truth, in the base's parametrisation
                let dr = lrfcal::geometry::rotation::matrix_to_cgr(&(e.r * tr.r.transpose()))?;
                let d = dr.map(|x| (2.0 * x).to_degrees());
                let dt = e.t - tr.t;
                Some([d.x, d.y, d.z, dt.x, dt.y, dt.z])
            })
            .collect();
        let (names, formal, boot, failed) = bootstrap_scans(
            &obs,
            &opts,
            &base,
            &lrfcal::validate::BootstrapOptions {
                samples: 100,
                seed: 4,
                ..Default::default()
            },
        )
        .unwrap();
        println!(
            "{views} views ({} seeds ok, {failed} resamples failed)",
            vals.len()
        );
        for k in 0..6 {
            let x: Vec<f64> = vals.iter().map(|v| v[k]).collect();
            let m = x.iter().sum::<f64>() / x.len() as f64;
            let sd = (x.iter().map(|a| (a - m).powi(2)).sum::<f64>() / (x.len() - 1) as f64).sqrt();
            println!(
                "  {:<10} formal {:.4} seeds {:.4} ({:.2}) boot {:.4} ({:.2})",
                names[k],
                formal[k],
                sd,
                sd / formal[k],
                boot[k],
                boot[k] / formal[k]
            );
        }
    }
}
