//! Studies behind docs/validation.md (ignored: `cargo test --release -p lrfcal --test
//! validate_study -- --ignored --nocapture`), and the real-data check on the shared altimeter set
//! (skipped when the data are absent).

mod validate_common;
use validate_common as common;

use lrfcal::calib::{LaserMode, RangeModel};
use lrfcal::sim::{Noise, Rig, Scenario};
use lrfcal::validate::*;
use lrfcal::{calibrate, Observations, Options};
use rayon::prelude::*;
use std::path::PathBuf;

fn spread(vals: &[Vec<(String, f64)>], k: usize) -> f64 {
    common::std_dev(&vals.iter().map(|v| v[k].1).collect::<Vec<_>>())
}

fn agreement(name: &str, rig: Rig, invisible: bool, rm: RangeModel) {
    let noise = Noise::new(0.2, 0.3, 5.0);
    let (clean, _) = rig.simulate(37, Noise::none(), 7, invisible).unwrap();
    let opts = Options {
        laser: if invisible {
            LaserMode::Invisible
        } else {
            LaserMode::Auto
        },
        sigma_range_mm: noise.range_mm,
        range_model: rm,
        ..Options::default()
    };
    let o0 = common::noisy(&clean, noise, 1000);
    let base = calibrate(&o0, &opts).unwrap();
    let t = std::time::Instant::now();
    // the classical bootstrap (n views per resample), as in the docs' tables
    let b = bootstrap(
        &o0,
        &opts,
        &base,
        &BootstrapOptions {
            oversample: 1,
            ..Default::default()
        },
    )
    .unwrap();
    let tb = t.elapsed().as_secs_f64();
    let cond: Vec<Vec<(String, f64)>> =
        common::values_over_noise_seeds(&clean, noise, 0..60, &base, &opts);
    let uncond: Vec<Vec<(String, f64)>> = (0..60u64)
        .into_par_iter()
        .map(|s| {
            let (o, _) = rig.simulate(37, noise, 100 + s, invisible).unwrap();
            param_values(&calibrate(&o, &opts).unwrap(), &base, &opts).unwrap()
        })
        .collect();
    println!("\n### {name}: 37 views, noise 0.2 px / 0.3 px / 5 mm; bootstrap 200 in {tb:.1} s");
    println!("| param | formal std | bootstrap std | spread, 60 noise seeds | spread, 60 pose+noise seeds | boot/formal | seeds/formal | pose+noise/formal |");
    println!("|---|---|---|---|---|---|---|---|");
    for (k, p) in b.params.iter().enumerate() {
        let (c, u) = (spread(&cond, k), spread(&uncond, k));
        println!(
            "| {} {} | {:.3e} | {:.3e} | {:.3e} | {:.3e} | {:.2} | {:.2} | {:.2} |",
            p.name,
            p.unit,
            p.formal_std,
            p.bootstrap_std,
            c,
            u,
            p.ratio,
            c / p.formal_std,
            u / p.formal_std
        );
    }
    let s = split_half(
        &o0,
        &opts,
        &SplitHalfOptions {
            repeats: 10,
            ..Default::default()
        },
    )
    .unwrap();
    println!(
        "split-half, 10 splits: median chi2/dof camera {:.2}, projection {:.2}, laser {:?}",
        s.camera_ratio, s.projection_ratio, s.laser_ratio
    );
}

#[test]
#[ignore]
fn study_agreement_tables() {
    agreement(
        "Table 2 rig, visible spot",
        Rig::table2(),
        false,
        RangeModel::None,
    );
    agreement(
        "wide-angle rig, invisible beam, range scale",
        Rig::scenario(Scenario::WideAngle),
        true,
        RangeModel::Scale,
    );
}

use lrfcal::cputime::process_cpu_seconds as cpu_seconds;

fn data_dir() -> PathBuf {
    std::env::var_os("LRFCAL_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../../shared/data"))
        })
}

fn altimeter_obs() -> Option<Observations> {
    let dir = data_dir().join("giubilato-odd");
    if !dir.join("board.toml").exists() {
        eprintln!("skipping: {} not found", dir.display());
        return None;
    }
    let ds = lrfcal::io::Dataset::open(&dir).ok()?;
    let det = lrfcal::detect::DetectOptions {
        laser: lrfcal::detect::LaserMode::Invisible,
        ..Default::default()
    };
    Some(lrfcal::detect::detect_dataset(&ds, &det, |_| {}).0)
}

/// The shared altimeter set favours a range scale 1-3 % above 1 (issue #8), whatever the range
/// sigma given.
#[test]
fn altimeter_set_favours_a_range_scale() {
    let Some(obs) = altimeter_obs() else { return };
    let opts = Options {
        laser: LaserMode::Invisible,
        sigma_range_mm: 1.0,
        ..Options::default()
    };
    let sel = select_range_model(&obs, &opts).unwrap();
    println!("{}", sel.table());
    assert_eq!(sel.chosen, RangeModel::Scale, "{}", sel.table());
    let f = sel.fit(RangeModel::Scale).unwrap();
    assert!(
        f.range_scale > 1.005 && f.range_scale < 1.04,
        "{}",
        sel.table()
    );
    let t = sel.tests.iter().find(|t| t.term == "scale").unwrap();
    assert!(t.p_value < 1e-3, "{}", sel.table());
}

#[test]
#[ignore]
fn study_altimeter() {
    let Some(obs) = altimeter_obs() else { return };
    let opts = Options {
        laser: LaserMode::Invisible,
        sigma_range_mm: 15.0,
        range_model: RangeModel::Scale,
        ..Options::default()
    };
    let mut t = vec![];
    for _ in 0..5 {
        let s = std::time::Instant::now();
        calibrate(&obs, &opts).unwrap();
        t.push(s.elapsed().as_secs_f64() * 1e3);
    }
    t.sort_by(f64::total_cmp);
    println!("calibrate(): min {:.0} ms, median {:.0} ms", t[0], t[2]);
    let base = calibrate(&obs, &opts).unwrap();
    let s = std::time::Instant::now();
    let b = bootstrap(&obs, &opts, &base, &BootstrapOptions::default()).unwrap();
    println!(
        "bootstrap 200: {:.1} s on {} threads\n{}",
        s.elapsed().as_secs_f64(),
        rayon::current_num_threads(),
        b.table()
    );
}

#[test]
#[ignore]
fn study_lcct() {
    let dir = data_dir().join("lcct-3d");
    if !dir.join("scans").is_dir() {
        eprintln!("skipping: {} not found", dir.display());
        return;
    }
    let (obs, _) = lrfcal::lrf::dataset::load(&dir, None).unwrap();
    let opts = lrfcal::lrf::LrfOptions::default();
    let t = std::time::Instant::now();
    let c0 = cpu_seconds();
    let base = lrfcal::lrf::calibrate_scans(&obs, &opts).unwrap();
    println!(
        "calibrate_scans: {:.2} s CPU, {:.2} s wall; in-sample point-to-plane rms {:.2} mm median {:.2} mm",
        cpu_seconds() - c0,
        t.elapsed().as_secs_f64(),
        base.metrics.point_plane_rms_mm,
        base.metrics.point_plane_median_mm
    );
    if std::env::var_os("LCCT_LOO").is_some() {
        let t = std::time::Instant::now();
        let k = kfold_scans(
            &obs,
            &opts,
            &KFoldOptions {
                folds: obs.views.len(),
                ..Default::default()
            },
        )
        .unwrap();
        println!("LOO ({:.1} s): held-out point-to-plane RMS {:?} mm, corner {:?} px, flagged {:?}, failed {:?}", t.elapsed().as_secs_f64(), k.plane_rms_mm, k.corner_rms_px, k.flagged, k.failed_folds);
        for v in &k.views {
            let ins = base
                .views
                .iter()
                .find(|b| b.name == v.name)
                .and_then(|b| b.point_plane_rms_mm);
            println!(
                "  {} held-out {:?} in-sample {:?} {:?}",
                v.name, v.plane_rms_mm, ins, v.flags
            );
        }
    }
    let (d, ratio, failed) = split_half_scans(&obs, &opts, 1, 5).unwrap();
    println!("split-half: median chi2/dof {ratio:.2}, failed {failed:?}");
    for x in &d {
        println!("  {x}");
    }
    // the re-solve from the segmented board points reproduces the full pipeline
    let seg = segmented_observations(&obs, &base);
    let c0 = cpu_seconds();
    let kind = lrfcal::lrf::LrfKind::ThreeD;
    let again = lrfcal::lrf::calibrate_segmented(&seg, kind, &opts).unwrap();
    let d = compare_extrinsics(&base, &again).unwrap();
    println!(
        "calibrate_segmented: {:.2} s CPU; differs from calibrate_scans by {:.4} deg, {:.3} mm",
        cpu_seconds() - c0,
        d.rotation_deg,
        d.translation_mm
    );
    let nb: usize = std::env::var("LCCT_BOOT")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(200);
    let c0 = cpu_seconds();
    let (names, formal, boot, failed) = bootstrap_scans(
        &obs,
        &opts,
        &base,
        &BootstrapOptions {
            samples: nb,
            ..Default::default()
        },
    )
    .unwrap();
    println!(
        "bootstrap {nb} ({:.1} s CPU on {} threads, {failed} failed):",
        cpu_seconds() - c0,
        rayon::current_num_threads()
    );
    for k in 0..6 {
        println!(
            "  {:<10} formal {:.4} boot {:.4} ratio {:.2}",
            names[k],
            formal[k],
            boot[k],
            boot[k] / formal[k]
        );
    }
}
