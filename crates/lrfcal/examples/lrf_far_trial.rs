//! One trial of the `VLP16-far` clutter study, taken apart (issue #14):
//! `cargo run --release -p lrfcal --example lrf_far_trial -- [TRIAL] [DRAWS] [VIEWS]`.
//!
//! Re-creates trial TRIAL of `lrf_clutter_study -- 100 VIEWS VLP16-far` exactly (same seeds, the
//! board-less extra view included), then asks whether its error is a defect or a tail:
//!
//! 1. **The board points** the pipeline kept in every used view against the truth: range
//!    residual to the true board (mean, RMS, > 4 sigma), points off the true board, points
//!    within the beam footprint of its outline (mixed returns), points outside the printed
//!    pattern;
//! 2. **Oracle**: the same scans reduced to the true board hits inside the printed pattern (no
//!    clutter, no mixed returns, no stand) through the same pipeline: if the error stays, the
//!    extraction is not what makes it;
//! 3. **The error in its own units**: the Mahalanobis distance of the translation error under
//!    the trial's own Cramer-Rao covariance (chi-square, 3 dof) and of the 6-vector;
//! 4. **Noise redraws**: the same board poses and the same extrinsic with DRAWS new noise draws
//!    (corners and ranges): RMS error / RMS bound over the draws (1 for an efficient
//!    estimator in this geometry) and where the original trial's error falls among them.
use lrfcal::geometry::Pose;
use lrfcal::lrf::sim::{LrfRig, LrfTruth, Scanner};
use lrfcal::lrf::{calibrate_scans, cramer_rao_of, extrinsic_errors, LrfKind, LrfOptions};
use lrfcal::obs::Observations;
use nalgebra::Vector3;
use rand::SeedableRng;
use rand_distr::Distribution;

/// Translation error, its Mahalanobis chi-square (3 dof) under the bound, rotation error and the
/// 6-dof chi-square, and the bound's trace (mm^2).
struct Outcome {
    et: f64,
    er: f64,
    chi2_t: f64,
    chi2_6: f64,
    crb_t2: f64,
    crb_r2: f64,
    used: usize,
}

fn chi2(cov: &nalgebra::DMatrix<f64>, dx: &[f64], idx: &[usize]) -> f64 {
    let k = idx.len();
    let c = nalgebra::DMatrix::from_fn(k, k, |i, j| cov[(idx[i], idx[j])]);
    let x = nalgebra::DVector::from_fn(k, |i, _| dx[i]);
    match c.try_inverse() {
        Some(ci) => (x.transpose() * ci * &x)[(0, 0)],
        None => f64::NAN,
    }
}

fn run(obs: &Observations, truth: &LrfTruth, opts: &LrfOptions, verbose: bool) -> Option<Outcome> {
    let cal = match calibrate_scans(obs, opts) {
        Ok(c) => c,
        Err(e) => {
            if verbose {
                println!("  calibration failed: {e}");
            }
            return None;
        }
    };
    let te = Pose::from(&truth.extrinsic);
    let est = cal.extrinsic();
    let (er, et) = extrinsic_errors(&est, &te);
    let (rs, ts, cov) = cramer_rao_of(obs, truth, &cal, opts)?;
    // the rotation error as a rotation vector in camera axes, the translation error in mm
    let dr = nalgebra::Rotation3::from_matrix_unchecked(est.r * te.r.transpose()).scaled_axis();
    let dt = est.t - te.t;
    // the bound's 6x6 block: rotation vector (rad), translation (mm), as in `extrinsic_cov`
    let i0 = lrfcal::lrf::problem::I_ER;
    let sc = |k: usize| if k < 3 { 2.0 } else { 1.0 };
    let c6 = nalgebra::DMatrix::from_fn(6, 6, |i, j| cov[(i0 + i, i0 + j)] * sc(i) * sc(j));
    let chi2_t = chi2(&c6, &[dt.x, dt.y, dt.z], &[3, 4, 5]);
    let chi2_6 = chi2(
        &c6,
        &[dr.x, dr.y, dr.z, dt.x, dt.y, dt.z],
        &[0, 1, 2, 3, 4, 5],
    );
    let used = cal.views.iter().filter(|v| v.laser_used).count();
    if verbose {
        println!(
            "  error: rotation {er:.3} deg (bound {:.3}), translation {et:.1} mm (bound {:.1}) = {:.2}x; dt ({:+.1}, {:+.1}, {:+.1}) mm, bound std ({:.1}, {:.1}, {:.1}) mm; chi2 t {chi2_t:.1} (3 dof), chi2 6 {chi2_6:.1} (6 dof); {used} views with laser data",
            rs.iter().map(|x| x * x).sum::<f64>().sqrt(),
            ts.iter().map(|x| x * x).sum::<f64>().sqrt(),
            et / ts.iter().map(|x| x * x).sum::<f64>().sqrt(),
            dt.x, dt.y, dt.z, ts[0], ts[1], ts[2]
        );
        let pts_audit = |i: usize| audit(obs, truth, i, &cal.views[i].board_point_indices);
        for (i, v) in cal.views.iter().enumerate() {
            let rng = truth.board_rings[i];
            let d = Pose::from(&truth.poses[i]).t.norm();
            if v.laser_used {
                let a = pts_audit(i);
                println!(
                    "  view {i}: {rng} rings, {:.0} mm, {} board points: range residual mean {:+.1} mm, RMS {:.1} mm, > 4 sigma {}, off the board {}, in the footprint of the outline {}, outside the pattern {}",
                    d, v.n_board_points, a.0, a.1, a.2, a.3, a.4, a.5
                );
            } else {
                println!(
                    "  view {i}: {rng} rings, {:.0} mm, {} true hits: NOT USED ({})",
                    d,
                    truth.board_hits[i],
                    v.reason.as_deref().unwrap_or("-")
                );
            }
        }
    }
    Some(Outcome {
        et,
        er,
        chi2_t,
        chi2_6,
        crb_t2: ts.iter().map(|x| x * x).sum(),
        crb_r2: rs.iter().map(|x| x * x).sum(),
        used,
    })
}

/// The scans reduced to the board points guided by a calibration's own poses and extrinsic.
fn retake(obs: &Observations, cal: &lrfcal::lrf::LrfCalibration, gz: f64) -> Observations {
    let e = cal.extrinsic();
    let b = obs.board;
    let sq = b.square_mm;
    let g = 15.0;
    let (x0, x1, y1) = (-sq + g, b.cols as f64 * sq - g, b.rows as f64 * sq - g);
    let mut red = obs.clone();
    for (i, v) in red.views.iter_mut().enumerate() {
        let Some(p) = cal.views[i].pose.as_ref().filter(|_| cal.views[i].used) else {
            v.scan_points.clear();
            continue;
        };
        let inv = Pose::from(p).inverse();
        let o_b = inv.apply(&e.t);
        v.scan_points.retain(|q| {
            let q = Vector3::from(*q);
            let bq = inv.apply(&(e.r * q + e.t));
            let v_b = inv.r * (e.r * q);
            if bq.z.abs() >= gz || v_b.z.abs() < 1e-12 {
                return false;
            }
            let x = o_b + v_b * (-o_b.z / v_b.z);
            x.x >= x0 && x.x <= x1 && x.y >= x0 && x.y <= y1
        });
        if v.scan_points.len() < 10 {
            v.scan_points.clear();
        }
    }
    red
}

fn run_seg(obs: &Observations, truth: &LrfTruth, opts: &LrfOptions) -> Option<Outcome> {
    let cal = lrfcal::lrf::calibrate_segmented(obs, LrfKind::ThreeD, opts).ok()?;
    let (er, et) = extrinsic_errors(&cal.extrinsic(), &Pose::from(&truth.extrinsic));
    let (rs, ts, _) = cramer_rao_of(obs, truth, &cal, opts)?;
    let used = cal.views.iter().filter(|v| v.laser_used).count();
    let crb_t2: f64 = ts.iter().map(|x| x * x).sum();
    println!(
        "  error: rotation {er:.3} deg, translation {et:.1} mm (bound {:.1}) = {:.2}x; {used} views with laser data; points per view {:?}",
        crb_t2.sqrt(),
        et / crb_t2.sqrt(),
        cal.views.iter().map(|v| v.n_board_points).collect::<Vec<_>>()
    );
    Some(Outcome {
        et,
        er,
        chi2_t: f64::NAN,
        chi2_6: f64::NAN,
        crb_t2,
        crb_r2: rs.iter().map(|x| x * x).sum(),
        used,
    })
}

/// Per view: (mean, RMS range residual to the true board, n > 4 sigma, n off the board, n in
/// the outline's footprint, n outside the printed pattern).
fn audit(
    obs: &Observations,
    truth: &LrfTruth,
    i: usize,
    idx: &[usize],
) -> (f64, f64, usize, usize, usize, usize) {
    let rig = LrfRig::far(Scanner::vlp16());
    let e = Pose::from(&truth.extrinsic);
    let p = Pose::from(&truth.poses[i]);
    let inv = p.inverse();
    let [x0, x1, y0, y1] = rig.board_rect();
    let b = &obs.board;
    let sq = b.square_mm;
    let (px1, py1) = (b.cols as f64 * sq, b.rows as f64 * sq);
    let (mut s, mut s2, mut n4, mut off, mut mixed, mut outp) = (0.0, 0.0, 0, 0, 0, 0);
    for &k in idx {
        let q = Vector3::from(obs.views[i].scan_points[k]);
        let rho = q.norm();
        let u = q / rho;
        let o_b = inv.apply(&e.t);
        let v_b = inv.r * (e.r * u);
        let sdist = -o_b.z / v_b.z;
        let hit = o_b + v_b * sdist;
        let r = rho - sdist;
        s += r;
        s2 += r * r;
        if r.abs() > 4.0 * truth.noise_scan_mm {
            n4 += 1;
        }
        let inside = hit.x >= x0 && hit.x <= x1 && hit.y >= y0 && hit.y <= y1;
        let dedge = (hit.x - x0).min(x1 - hit.x).min(hit.y - y0).min(y1 - hit.y);
        if !inside {
            off += 1;
            if std::env::var("LRF_TRIAL_OFF").is_ok() {
                println!(
                    "    off the board: view {i} point {k}: board-frame ray hit ({:.0}, {:.0}) (board {x0:.0}..{x1:.0} x {y0:.0}..{y1:.0}), range residual {r:+.0} mm, laser ({:.0}, {:.0}, {:.0})",
                    hit.x, hit.y, q.x, q.y, q.z
                );
            }
        } else if dedge < sdist * 1.5e-3 * rig.scanner.divergence_mrad / 3.0 {
            mixed += 1;
        }
        if hit.x < -sq || hit.x > px1 || hit.y < -sq || hit.y > py1 {
            outp += 1;
        }
    }
    let n = idx.len().max(1) as f64;
    (s / n, (s2 / n).sqrt(), n4, off, mixed, outp)
}

/// The trial's observations as the clutter study makes them (the board-less view last).
fn trial_obs(rig: &LrfRig, nv: usize, trial: u64) -> Option<(Observations, LrfTruth)> {
    let (mut obs, mut truth) = rig.simulate(nv + 1, 0.3, 1000 + trial)?;
    let mut rng = rand_pcg::Pcg64::seed_from_u64(77 + trial);
    let gr = rand_distr::Normal::new(0.0, rig.scanner.noise_mm).ok()?;
    let rays = rig.scanner.rays();
    let (pts, _, _) = rig.scan(None, &rays, &gr, &mut rng);
    obs.views[nv].scan_points = pts;
    truth.board_hits[nv] = 0;
    truth.board_rings[nv] = 0;
    Some((obs, truth))
}

/// New corner and range noise for the same board poses.
fn redraw(rig: &LrfRig, base: &Observations, truth: &LrfTruth, seed: u64) -> Observations {
    let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
    let gc = rand_distr::Normal::new(0.0, truth.noise_corner_px).expect("noise");
    let gr = rand_distr::Normal::new(0.0, rig.scanner.noise_mm).expect("noise");
    let rays = rig.scanner.rays();
    let mut obs = base.clone();
    let n = obs.views.len();
    for (i, v) in obs.views.iter_mut().enumerate() {
        let board = i + 1 < n;
        let pose = Pose::from(&truth.poses[i.min(truth.poses.len() - 1)]);
        if board {
            v.corners = (0..obs.board.len())
                .map(|k| {
                    let x = rig.camera.project(&pose.apply(&obs.board.point(k)))?;
                    Some([x.x + gc.sample(&mut rng), x.y + gc.sample(&mut rng)])
                })
                .collect();
        }
        let (pts, _, _) = rig.scan(board.then_some(&pose), &rays, &gr, &mut rng);
        v.scan_points = pts;
    }
    obs
}

/// The scans reduced to the true board hits inside the printed pattern, off its outline.
fn oracle(base: &Observations, truth: &LrfTruth) -> Observations {
    let e = Pose::from(&truth.extrinsic);
    let b = base.board;
    let sq = b.square_mm;
    let guard = 15.0;
    let (px0, px1, py1) = (
        -sq + guard,
        b.cols as f64 * sq - guard,
        b.rows as f64 * sq - guard,
    );
    let mut obs = base.clone();
    let n = obs.views.len();
    for (i, v) in obs.views.iter_mut().enumerate() {
        if i + 1 == n {
            continue;
        }
        let inv = Pose::from(&truth.poses[i]).inverse();
        v.scan_points.retain(|q| {
            let q = Vector3::from(*q);
            let u = q.normalize();
            let o_b = inv.apply(&e.t);
            let v_b = inv.r * (e.r * u);
            let s = -o_b.z / v_b.z;
            let h = o_b + v_b * s;
            s > 0.0
                && (q.norm() - s).abs() < 5.0 * truth.noise_scan_mm
                && h.x >= px0
                && h.x <= px1
                && h.y >= px0
                && h.y <= py1
        });
    }
    obs
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let trial: u64 = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(14);
    let draws: u64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(50);
    let nv: usize = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(10);
    let rig = LrfRig::far(Scanner::vlp16());
    let opts = LrfOptions {
        kind: Some(LrfKind::ThreeD),
        sigma_prior_mm: rig.scanner.noise_mm,
        ..Default::default()
    };
    let Some((obs, truth)) = trial_obs(&rig, nv, trial) else {
        println!("trial {trial}: the simulator found no poses");
        return;
    };
    println!("VLP16-far trial {trial} ({nv} views + 1 board-less), as in the clutter study:");
    let Some(orig) = run(&obs, &truth, &opts, true) else {
        return;
    };
    println!(
        "oracle (the true board hits inside the printed pattern, less the 15 mm edge guard, only):"
    );
    let _ = run(&oracle(&obs, &truth), &truth, &opts, true);
    // LRF_TRIAL_DROP=3,6,9: the oracle without these views' scans
    if let Ok(d) = std::env::var("LRF_TRIAL_DROP") {
        let mut o = oracle(&obs, &truth);
        for k in d.split(',').filter_map(|x| x.parse::<usize>().ok()) {
            if let Some(v) = o.views.get_mut(k) {
                v.scan_points.clear();
            }
        }
        println!("oracle without the scans of views {d}:");
        let _ = run(&o, &truth, &opts, true);
        let mut o = obs.clone();
        for k in d.split(',').filter_map(|x| x.parse::<usize>().ok()) {
            if let Some(v) = o.views.get_mut(k) {
                v.scan_points.clear();
            }
        }
        println!("the pipeline without the scans of views {d}:");
        let _ = run(&o, &truth, &opts, true);
    }
    // the board points re-taken with the joint refinement's poses and extrinsic, re-solved
    if let Ok(cal) = calibrate_scans(&obs, &opts) {
        let mut cur = cal;
        for it in 0..4 {
            let red = retake(&obs, &cur, 3.0 * cur.metrics.sigma_scan_mm.max(5.0));
            println!("re-taken with the refined poses and extrinsic, pass {it}:");
            let _ = run_seg(&red, &truth, &opts);
            match lrfcal::lrf::calibrate_segmented(&red, LrfKind::ThreeD, &opts) {
                Ok(c) => cur = c,
                Err(e) => {
                    println!("  {e}");
                    break;
                }
            }
        }
    }
    println!("the same scans with the true extrinsic as the --initial-extrinsic hint:");
    let mut ho = opts.clone();
    ho.hints.initial_extrinsic = Some(truth.extrinsic);
    let _ = run(&obs, &truth, &ho, true);
    if draws == 0 {
        return;
    }
    let t0 = std::time::Instant::now();
    let (mut e2, mut c2, mut re2, mut rc2, mut nok, mut worse) = (0.0, 0.0, 0.0, 0.0, 0, 0);
    let (mut chis, mut chis6) = (vec![], vec![]);
    for d in 0..draws {
        let o = redraw(&rig, &obs, &truth, 500_000 + d);
        if let Some(r) = run(&o, &truth, &opts, false) {
            e2 += r.et * r.et;
            c2 += r.crb_t2;
            re2 += r.er * r.er;
            rc2 += r.crb_r2;
            nok += 1;
            if r.et >= orig.et {
                worse += 1;
            }
            chis.push(r.chi2_t);
            chis6.push(r.chi2_6);
            if r.used != orig.used {
                eprintln!("  draw {d}: {} views with laser data", r.used);
            }
        }
    }
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
    println!(
        "{nok}/{draws} noise redraws of the same geometry: translation RMS error / RMS bound {:.2}, rotation {:.2}; mean chi2 t {:.2} (3 if efficient), chi2 6 {:.2} (6); translation error >= the trial's {:.1} mm in {worse} of {nok}; {:.0} s",
        (e2 / c2.max(1e-300)).sqrt(),
        (re2 / rc2.max(1e-300)).sqrt(),
        mean(&chis),
        mean(&chis6),
        orig.et,
        t0.elapsed().as_secs_f64()
    );
}
