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
        if kind == LrfKind::ThreeD && !rosette {
            println!(
                "{name:8} found by rings on the board: 3 rings {}/{}, 4 rings {}/{}, >= 5 rings {}/{}",
                by_rings[0].1, by_rings[0].0, by_rings[1].1, by_rings[1].0, by_rings[2].1, by_rings[2].0
            );
        }
    }
}
