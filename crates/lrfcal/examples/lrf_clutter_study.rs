//! Monte Carlo study of the 3-D / 2-D board search in a cluttered room (issue #14):
//! `cargo run --release -p lrfcal --example lrf_clutter_study -- [TRIALS] [VIEWS] [SENSOR]`.
//!
//! Per sensor (VLP-16, OS1-64, 360-degree 2-D scanner; `VLP16-far`: the vlp16-odd board 4-8 m
//! away, [`LrfRig::far`], crossed by as few as 3 rings; `Livox`: a non-repetitive rosette
//! scanner, no rings, [`Scanner::livox`]), TRIALS simulated sets of VIEWS views in
//! `LrfRig::cluttered` (walls, floor, tables, boxes, a second board-sized panel, the board on a
//! stand at any roll incl. diamonds, mixed returns at the edges) plus one extra view per trial
//! whose scan holds no board. Prints: the board found in % of the views with >= 3 rings crossing
//! it (>= 8 board points for 2-D), false boards in the board-less views, and the extrinsic's RMS
//! error over the RMS Cramer-Rao bound (rotation, translation), and the RMS over trials of each
//! trial's error over its own bound (1 for an efficient estimator; the bound differs between
//! trials with the geometry). A trial refused as undetermined counts as failed.
use lrfcal::geometry::Pose;
use lrfcal::lrf::sim::{LrfRig, Scanner};
use lrfcal::lrf::{calibrate_scans, cramer_rao_of, extrinsic_errors, LrfKind, LrfOptions};
use rand::SeedableRng;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let trials: u64 = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(100);
    let nv: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(10);
    let only = args.get(3).cloned();
    // LRF_STUDY_VERBOSE=1: why each missed view was missed
    let verbose = std::env::var("LRF_STUDY_VERBOSE").is_ok();
    // LRF_STUDY_TRIALS=N: the N trials with the largest translation bound, one line each
    let worst: usize = std::env::var("LRF_STUDY_TRIALS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(0);
    for (name, sc) in [
        ("VLP-16", Scanner::vlp16()),
        ("OS1-64", Scanner::os1_64()),
        ("2-D 360", Scanner::line_scanner_360()),
        ("VLP16-far", Scanner::vlp16()),
        ("Livox", Scanner::livox()),
    ] {
        if only.as_deref().is_some_and(|o| o != name) {
            continue;
        }
        let kind = sc.kind;
        let rosette = sc.rosette.is_some();
        let mut rig = if name == "VLP16-far" {
            LrfRig::far(sc)
        } else {
            LrfRig::cluttered(sc)
        };
        if kind == LrfKind::TwoD {
            rig.max_tilt_deg = 40.0;
        }
        let t0 = std::time::Instant::now();
        let (mut elig, mut found, mut false_b, mut absent, mut failed) = (0, 0, 0, 0, 0);
        let (mut er2, mut et2, mut cr2, mut ct2, mut n_ok) = (0.0, 0.0, 0.0, 0.0, 0);
        let (mut nr2, mut nt2, mut undet) = (0.0, 0.0, 0);
        // views found by the number of rings crossing the board (3, 4, 5+)
        let mut by_rings = [(0usize, 0usize); 3];
        // per trial: (trial, squared rot / trans error, squared bounds, views used, min rings,
        // translation error per camera axis, its bound per axis, median board distance)
        type Rec = (
            u64,
            f64,
            f64,
            f64,
            f64,
            usize,
            usize,
            [f64; 3],
            [f64; 3],
            f64,
        );
        let mut recs: Vec<Rec> = vec![];
        for trial in 0..trials {
            let Some((mut obs, mut truth)) = rig.simulate(nv + 1, 0.3, 1000 + trial) else {
                failed += 1;
                continue;
            };
            // the last view: its scan without the board
            let mut rng = rand_pcg::Pcg64::seed_from_u64(77 + trial);
            let gr = rand_distr::Normal::new(0.0, rig.scanner.noise_mm).expect("noise");
            let rays = rig.scanner.rays();
            let (pts, _, _) = rig.scan(None, &rays, &gr, &mut rng);
            obs.views[nv].scan_points = pts;
            truth.board_hits[nv] = 0;
            truth.board_rings[nv] = 0;
            let opts = LrfOptions {
                kind: Some(kind),
                sigma_prior_mm: rig.scanner.noise_mm,
                ..Default::default()
            };
            let cal = match calibrate_scans(&obs, &opts) {
                Ok(c) => c,
                Err(e) => {
                    if matches!(e, lrfcal::Error::Undetermined { .. }) {
                        undet += 1;
                    }
                    eprintln!("{name} trial {trial}: {e}");
                    failed += 1;
                    continue;
                }
            };
            for (i, v) in cal.views.iter().enumerate() {
                let eligible = if kind == LrfKind::TwoD {
                    truth.board_hits[i] >= 8
                } else if rosette {
                    // no rings: every board view (>= 60 hits by construction)
                    truth.board_hits[i] >= 60
                } else {
                    truth.board_rings[i] >= 3
                };
                if i != nv && eligible && !rosette && kind == LrfKind::ThreeD {
                    let b = &mut by_rings[(truth.board_rings[i] - 3).min(2)];
                    b.0 += 1;
                    if v.laser_used {
                        b.1 += 1;
                    }
                }
                if i == nv {
                    absent += 1;
                    if v.laser_used {
                        false_b += 1;
                    }
                } else if eligible {
                    elig += 1;
                    if v.laser_used {
                        found += 1;
                    } else if verbose {
                        eprintln!(
                            "{name} trial {trial} view {i}: missed ({} rings, {} hits, {} candidates, {} board points): {}",
                            truth.board_rings[i],
                            truth.board_hits[i],
                            v.n_candidates,
                            v.n_board_points,
                            v.reason.as_deref().unwrap_or("-")
                        );
                    }
                }
            }
            let (er, et) = extrinsic_errors(&cal.extrinsic(), &Pose::from(&truth.extrinsic));
            if let Some((rs, ts, _)) = cramer_rao_of(&obs, &truth, &cal, &opts) {
                er2 += er * er;
                et2 += et * et;
                let (cr, ct) = (
                    rs.iter().map(|x| x * x).sum::<f64>(),
                    ts.iter().map(|x| x * x).sum::<f64>(),
                );
                cr2 += cr;
                ct2 += ct;
                nr2 += er * er / cr.max(1e-300);
                nt2 += et * et / ct.max(1e-300);
                n_ok += 1;
                let used: Vec<usize> = (0..nv).filter(|&i| cal.views[i].laser_used).collect();
                let dt = cal.extrinsic().t - Pose::from(&truth.extrinsic).t;
                let dist: Vec<f64> = used
                    .iter()
                    .filter_map(|&i| cal.views[i].pose.as_ref().map(|p| Pose::from(p).t.norm()))
                    .collect();
                recs.push((
                    trial,
                    er * er,
                    et * et,
                    cr,
                    ct,
                    used.len(),
                    used.iter()
                        .map(|&i| truth.board_rings[i])
                        .min()
                        .unwrap_or(0),
                    [dt.x, dt.y, dt.z],
                    ts,
                    lrfcal::stats::median_owned(dist),
                ));
            }
        }
        let k = n_ok.max(1) as f64;
        println!(
            "{name:8} trials {trials} x {nv} views: board found {found}/{elig} ({:.1} %) of views with >= 3 rings on it; false boards {false_b}/{absent} board-less views; failed trials {failed} ({undet} undetermined); extrinsic RMS error / RMS CRB: rotation {:.3} deg / {:.3} deg = {:.2}, translation {:.2} mm / {:.2} mm = {:.2}; RMS of error/CRB per trial: rotation {:.2}, translation {:.2}; {:.1} s",
            100.0 * found as f64 / elig.max(1) as f64,
            (er2 / k).sqrt(),
            (cr2 / k).sqrt(),
            (er2 / cr2.max(1e-300)).sqrt(),
            (et2 / k).sqrt(),
            (ct2 / k).sqrt(),
            (et2 / ct2.max(1e-300)).sqrt(),
            (nr2 / k).sqrt(),
            (nt2 / k).sqrt(),
            t0.elapsed().as_secs_f64()
        );
        let col = |f: fn(&Rec) -> f64| recs.iter().map(f).collect::<Vec<f64>>();
        let (_, rlo, rhi) = lrfcal::study::scan::ratio_ci(&col(|r| r.1), &col(|r| r.3));
        let (_, tlo, thi) = lrfcal::study::scan::ratio_ci(&col(|r| r.2), &col(|r| r.4));
        println!(
            "{name:8} 95 % CI of the pooled ratios: rotation [{rlo:.2}, {rhi:.2}], translation [{tlo:.2}, {thi:.2}]"
        );
        if worst > 0 {
            let mut by = recs.clone();
            by.sort_by(|a, b| b.4.total_cmp(&a.4));
            let tot: f64 = recs.iter().map(|r| r.2).sum();
            println!("{name:8} trials by translation bound: trial, views used, min rings, median board distance (mm), |dt| / CRB (mm), ratio, share of the summed squared error, dt (x, y, z) / CRB (x, y, z) per camera axis");
            for r in by.iter().take(worst) {
                println!(
                    "  {:3} {:2} {} {:5.0} {:6.1} / {:5.1} = {:4.2}  {:4.1} %  ({:+6.1} {:+6.1} {:+6.1}) / ({:5.1} {:5.1} {:5.1})",
                    r.0, r.5, r.6, r.9, r.2.sqrt(), r.4.sqrt(), (r.2 / r.4).sqrt(), 100.0 * r.2 / tot,
                    r.7[0], r.7[1], r.7[2], r.8[0], r.8[1], r.8[2]
                );
            }
            // the pooled ratio without the trials of the largest bound
            for drop in [1usize, 3, 5, 10] {
                let rest = &by[drop.min(by.len())..];
                let (e, c) = rest.iter().fold((0.0, 0.0), |a, r| (a.0 + r.2, a.1 + r.4));
                println!("{name:8} translation pooled ratio without the {drop} largest-bound trials: {:.2}", (e / c.max(1e-300)).sqrt());
            }
            // signed mean error per axis over the trials, in units of the mean bound (a bias)
            for k in 0..3 {
                let m = recs.iter().map(|r| r.7[k]).sum::<f64>() / recs.len().max(1) as f64;
                let sd = (recs.iter().map(|r| (r.7[k] - m).powi(2)).sum::<f64>()
                    / (recs.len().max(2) - 1) as f64)
                    .sqrt();
                let cb = (recs.iter().map(|r| r.8[k].powi(2)).sum::<f64>()
                    / recs.len().max(1) as f64)
                    .sqrt();
                println!("{name:8} translation error axis {}: mean {m:+.2} mm (se {:.2}), std {sd:.2} mm, RMS bound {cb:.2} mm", ["x", "y", "z"][k], sd / (recs.len().max(1) as f64).sqrt());
            }
        }
        if kind == LrfKind::ThreeD && !rosette {
            println!(
                "{name:8} found by rings on the board: 3 rings {}/{}, 4 rings {}/{}, >= 5 rings {}/{}",
                by_rings[0].1, by_rings[0].0, by_rings[1].1, by_rings[1].0, by_rings[2].1, by_rings[2].0
            );
        }
    }
}
