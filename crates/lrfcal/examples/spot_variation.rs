//! Spot detection on the independent renderer of `sim::render::variation` (issue 15):
//! `cargo run --release -p lrfcal --example spot_variation -- [N] [FREE] [SEED]`
//! (default N = 20 renders per condition, FREE = 200 spot-free renders).
//!
//! Conditions: spot place (black / white / edge / corner) x colour (red, green, mono NIR); per
//! render the other factors are drawn uniformly: white level 180-255, black 10-60, spot sigma
//! 0.5-3 mm, peak 0.5-10 x saturation (log-uniform, in units of 255 added at the spot centre),
//! noise 1-4 levels, blur 0.5-1.5 px, shading 0-20 %, the Table-2 rig at 1024x768 or its
//! 1280x1024 variant, a random pose. The detector is told the colour (`SpotColor`).
//!
//! Per condition: renders, eligible (the noise-free peak excess over the spot-free image, after
//! clipping, in the best channel >= 3 noise sigma), missed % of the eligible, wrong (reported
//! more than 1.5 px from the truth), RMS error of the rest, the Cramer-Rao bound of the spot centre
//! (Fisher information of centre, amplitude and shape over all channels with the spot-free
//! albedo known, censored where the noise-free value clips, noise sigma^2 + 1/12) and the
//! ratio RMS / bound (env `NOISE=s`: every render at noise `s`, for the bias; `ONLY=Red/Edge`:
//! one condition; `DIAG=1`: the stage of each missed spot; `ERRS=1`: each located spot). Then
//! the spot-free renders (half with glare on the board, a quarter
//! with a saturated object beside it): false spots.
use lrfcal::detect::imgops::Plane;
use lrfcal::detect::{
    detect_image_with, spot, ChessboardDetector, LaserMode, SpotColor, SpotParams,
};
use lrfcal::sim::render::variation::{
    project_board, quantize, render_linear, spot_free_case, spot_point, SpotPlace, VarColour,
    VarOptions,
};
use lrfcal::sim::Rig;
use nalgebra::{SMatrix, SVector};
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;

#[path = "common/censored.rs"]
mod censored;
use censored::censored_weight;
#[path = "../tests/spot_common/mod.rs"]
mod spot_common;

#[path = "common/args.rs"]
mod args;

fn main() {
    let arg = args::arg_u64;
    let (n, n_free, seed) = (arg(1, 20), arg(2, 200), arg(3, 1));
    let det = ChessboardDetector::default();
    let rigs = [Rig::table2(), Rig::table2_1280()];
    let mut rng = Pcg64::seed_from_u64(seed);
    println!(
        "{:<14} {:>5} {:>5} {:>8} {:>6} {:>8} {:>8} {:>6} {:>8} {:>6} {:>9} {:>7}",
        "condition",
        "n",
        "elig",
        "missed%",
        "wrong",
        "RMS px",
        "CRB0 px",
        "ratio0",
        "CRB px",
        "ratio",
        "max err",
        "max mm"
    );
    let (mut all_se, mut all_n, mut all_missed, mut all_elig, mut all_wrong) = (0.0, 0, 0, 0, 0);
    for colour in [VarColour::Red, VarColour::Green, VarColour::Nir] {
        let sc = match colour {
            VarColour::Red => SpotColor::Red,
            VarColour::Green => SpotColor::Green,
            VarColour::Nir => SpotColor::Ir,
        };
        let params = SpotParams {
            color: sc,
            ..SpotParams::default()
        };
        for place in [
            SpotPlace::Black,
            SpotPlace::White,
            SpotPlace::Edge,
            SpotPlace::Corner,
        ] {
            let (mut se, mut crb2, mut found, mut elig, mut missed, mut wrong, mut maxe) =
                (0.0, 0.0, 0usize, 0usize, 0usize, 0usize, 0.0f64);
            // the bound of the fit's own model: its centre covariance at the fitted parameters
            // with the sensor's noise in place of the residual estimate
            let mut fit_crb2 = 0.0;
            // largest ratio of the fitted board sigma (blur out) to the true one
            let mut max_mm = 0.0f64;
            for _ in 0..n {
                let rig = &rigs[rng.random_range(0..2)];
                let Some((pose, _)) = rig.sample_pose(&mut rng) else {
                    continue;
                };
                let mut o = VarOptions::study(&mut rng, colour);
                // NOISE=s: every render at noise s (the bias, with s small)
                if let Some(s) = std::env::var("NOISE").ok().and_then(|v| v.parse().ok()) {
                    o.noise = s;
                }
                let b = spot_point(&rig.board, place, &mut rng);
                let Some((t, jac)) = project_board(rig, &pose, b) else {
                    continue;
                };
                if std::env::var("ONLY").is_ok_and(|c| c != format!("{colour:?}/{place:?}")) {
                    continue;
                }
                let [w, h] = rig.image_size;
                let (w, h) = (w as usize, h as usize);
                let lin = render_linear(rig, &pose, Some(b), &o);
                let free = render_linear(rig, &pose, None, &o);
                // shape of the spot in pixels: J S J^T + blur^2
                let s2 = o.spot_sigma_mm * o.spot_sigma_mm;
                let cov = nalgebra::Matrix2::new(
                    s2 * (jac[0][0].powi(2) + jac[0][1].powi(2)) + o.blur_px.powi(2),
                    s2 * (jac[0][0] * jac[1][0] + jac[0][1] * jac[1][1]),
                    s2 * (jac[0][0] * jac[1][0] + jac[0][1] * jac[1][1]),
                    s2 * (jac[1][0].powi(2) + jac[1][1].powi(2)) + o.blur_px.powi(2),
                );
                let Some(q) = cov.try_inverse() else { continue };
                let sig = cov.determinant().powf(0.25);
                let r = 4.0 * sig + 3.0;
                let nch = if colour == VarColour::Nir { 1 } else { 3 };
                let sn2 = o.noise * o.noise + 1.0 / 12.0;
                let mut f = SMatrix::<f64, 6, 6>::zeros();
                let mut peak_excess = 0.0f64;
                for y in (t[1] - r).floor() as i64..=(t[1] + r).ceil() as i64 {
                    for x in (t[0] - r).floor() as i64..=(t[0] + r).ceil() as i64 {
                        if x < 0 || y < 0 || x >= w as i64 || y >= h as i64 {
                            continue;
                        }
                        let i = 3 * (y as usize * w + x as usize);
                        let (dx, dy) = (x as f64 - t[0], y as f64 - t[1]);
                        let qd = [
                            q[(0, 0)] * dx + q[(0, 1)] * dy,
                            q[(1, 0)] * dx + q[(1, 1)] * dy,
                        ];
                        for k in 0..nch {
                            let mu = lin[i + k] as f64;
                            let b0 = free[i + k] as f64;
                            let s = mu - b0; // the spot's (blurred) contribution
                            peak_excess = peak_excess.max(mu.min(255.0) - b0.min(255.0));
                            if s <= 1e-9 {
                                continue;
                            }
                            let wgt = censored_weight(mu, 254.5, sn2.sqrt()) / sn2;
                            // s = A g(d): d s / d centre = s Q d, d s / d A = s / A, d s / d Q
                            let g = SVector::<f64, 6>::from_column_slice(&[
                                s * qd[0],
                                s * qd[1],
                                s,
                                -0.5 * s * dx * dx,
                                -s * dx * dy,
                                -0.5 * s * dy * dy,
                            ]);
                            f += g * g.transpose() * wgt;
                        }
                    }
                }
                let bound = f
                    .try_inverse()
                    .map(|c| (c[(0, 0)] + c[(1, 1)]).max(0.0).sqrt())
                    .unwrap_or(f64::NAN);
                let eligible = peak_excess >= 3.0 * o.noise;
                let img = quantize(&lin, w, h, &o);
                let got = detect_image_with(&img, &rig.board, LaserMode::Auto, true, &det, &params)
                    .ok()
                    .and_then(|d| d.spot);
                match got {
                    None => {
                        if eligible {
                            elig += 1;
                            missed += 1;
                            if std::env::var("DIAG").is_ok() {
                                let v = detect_image_with(
                                    &img,
                                    &rig.board,
                                    LaserMode::Visible,
                                    true,
                                    &det,
                                    &params,
                                );
                                let why = match v {
                                    Err(e) => format!("no board: {e}"),
                                    Ok(d) => match d.spot {
                                        None => {
                                            // which stage: the coarse search or the fit
                                            let corners: Vec<[f64; 2]> =
                                                d.corners.iter().flatten().copied().collect();
                                            let wts = match colour {
                                                VarColour::Red => [1.0, 0.0, 0.0],
                                                VarColour::Green => [0.0, 1.0, 0.0],
                                                VarColour::Nir => [1.0, 0.0, 0.0],
                                            };
                                            let ch = Plane::from_rgb(&img, wts);
                                            let fit_chans: Vec<Plane> = if colour == VarColour::Nir {
                                                vec![ch]
                                            } else {
                                                [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
                                                    .map(|w| Plane::from_rgb(&img, w))
                                                    .to_vec()
                                            };
                                            if corners.len() != rig.board.cols * rig.board.rows {
                                                "corners incomplete".into()
                                            } else {
                                                match spot::search_with(&ch, &fit_chans, &rig.board, &corners, d.edge_width_px) {
                                                    None => "no candidate".into(),
                                                    Some(c) => format!(
                                                        "candidate at {:.1} px from the truth (snr {:.1}, summed {}), fit failed",
                                                        (c.peak[0] - t[0]).hypot(c.peak[1] - t[1]),
                                                        c.snr,
                                                        c.summed
                                                    ),
                                                }
                                            }
                                        }
                                        Some(s) => format!(
                                            "{}score {:.1} (lr_z {:.1}, broad {:.2} mm, clip excess {}/{}, near misfit {:.2}) vs {:.1}, error {:.2} px, sigma {:.2} px {:.2} mm, snr {:.1}, colour {:?} ok {:?}",
                                            // the size check of `detect` (blur taken as 1 px)
                                            if detect_image_with(&img, &rig.board, LaserMode::Auto, true, &det, &SpotParams { max_sigma_mm: f64::INFINITY, ..params }).is_ok_and(|d| d.spot.is_some()) { "size rejected: " } else { "" },
                                            s.score,
                                            s.lr_z,
                                            s.broad_mm,
                                            s.clip_excess,
                                            s.saturated,
                                            s.near_misfit,
                                            lrfcal::detect::spot_threshold(1e-4, s.cells, 1),
                                            (s.px[0] - t[0]).hypot(s.px[1] - t[1]),
                                            s.sigma_px,
                                            s.sigma_mm,
                                            s.snr,
                                            s.colour.map(|c| c.map(|v| v.round())),
                                            match colour {
                                                VarColour::Red => lrfcal::detect::spot::colour_ok(&s, [0, 2]),
                                                VarColour::Green => lrfcal::detect::spot::colour_ok(&s, [1, 0]),
                                                VarColour::Nir => None,
                                            }
                                        ),
                                    },
                                };
                                eprintln!(
                                    "  {colour:?}/{place:?}: missed (white {:.0}, black {:.0}, sigma {:.2} mm, peak {:.2}, noise {:.1}, excess {peak_excess:.0}): {why}",
                                    o.white, o.black, o.spot_sigma_mm, o.peak, o.noise
                                );
                            }
                        }
                    }
                    Some(s) => {
                        if eligible {
                            elig += 1;
                        }
                        let e = (s.px[0] - t[0]).hypot(s.px[1] - t[1]);
                        if e > 1.5 {
                            wrong += 1;
                            eprintln!(
                                "  {colour:?}/{place:?}: wrong by {e:.2} px (white {:.0}, black {:.0}, sigma {:.2} mm, peak {:.2}, noise {:.1})",
                                o.white, o.black, o.spot_sigma_mm, o.peak, o.noise
                            );
                        } else {
                            if std::env::var("ERRS").is_ok() {
                                eprintln!(
                                    "  {colour:?}/{place:?}: error {e:.3} px at ({:.2}, {:.2}) (white {:.0}, black {:.0}, sigma {:.2} mm, peak {:.2}, noise {:.1}, blur {:.2}): {} clipped, clip excess {}, near misfit {:.2}, sigma {:.2} px, score {:.1}, light {:?}",
                                    t[0], t[1], o.white, o.black, o.spot_sigma_mm, o.peak, o.noise, o.blur_px, s.saturated, s.clip_excess, s.near_misfit, s.sigma_px, s.score, s.colour.map(|c| c.map(|v| v.round()))
                                );
                            }
                            se += e * e;
                            crb2 += bound * bound;
                            let tr = s.cov.map_or(f64::NAN, |c| c[0][0] + c[1][1]);
                            fit_crb2 += tr * sn2 / (s.noise * s.noise);
                            found += 1;
                            maxe = maxe.max(e);
                            max_mm = max_mm.max(s.sigma_mm / o.spot_sigma_mm);
                        }
                    }
                }
            }
            let rms = (se / found.max(1) as f64).sqrt();
            let crb = (crb2 / found.max(1) as f64).sqrt();
            let fit_crb = (fit_crb2 / found.max(1) as f64).sqrt();
            println!(
                "{:<14} {:>5} {:>5} {:>8.1} {:>6} {:>8.3} {:>8.3} {:>6.2} {:>8.3} {:>6.2} {:>9.3} {:>7.2}",
                format!("{colour:?}/{place:?}"),
                n,
                elig,
                100.0 * missed as f64 / elig.max(1) as f64,
                wrong,
                rms,
                crb,
                rms / crb,
                fit_crb,
                rms / fit_crb,
                maxe,
                max_mm
            );
            all_se += se;
            all_n += found;
            all_missed += missed;
            all_elig += elig;
            all_wrong += wrong;
        }
    }
    println!(
        "all: {all_n} located, RMS {:.3} px; missed {all_missed} of {all_elig} eligible ({:.1} %); {all_wrong} wrong (> 1.5 px)",
        (all_se / all_n.max(1) as f64).sqrt(),
        100.0 * all_missed as f64 / all_elig.max(1) as f64
    );
    // spot-free renders
    let mut false_spots = 0;
    let mut boards = 0;
    for k in 0..n_free {
        let Some((rig, pose, o)) = spot_free_case(&rigs, k, &mut rng) else {
            continue;
        };
        if std::env::var("FREE_ONLY").is_ok_and(|l| !l.split(',').any(|v| v.parse() == Ok(k))) {
            continue;
        }
        let [w, h] = rig.image_size;
        let img = quantize(
            &render_linear(rig, &pose, None, &o),
            w as usize,
            h as usize,
            &o,
        );
        let params = SpotParams {
            color: SpotColor::Auto,
            ..SpotParams::default()
        };
        if let Ok(d) = detect_image_with(&img, &rig.board, LaserMode::Auto, true, &det, &params) {
            boards += 1;
            if let Some(s) = d.spot {
                false_spots += 1;
                eprintln!(
                    "  spot-free render {k} ({:?}, glare {:.0} sigma {:.2} sq): false spot at ({:.1}, {:.1}), snr {:.1}, score {:.1}, sigma {:.2} px {:.2} mm, {} clipped, amplitude {:.2}, noise {:.2}, clip excess {}, near misfit {:.2}, light {:?}",
                    o.colour, o.glare, o.glare_sigma_sq, s.px[0], s.px[1], s.snr, s.score, s.sigma_px, s.sigma_mm, s.saturated, s.amplitude, s.noise, s.clip_excess, s.near_misfit, s.colour.map(|c| c.map(|v| v.round()))
                );
                if std::env::var("FREE_ONLY").is_ok() {
                    let _ = img.save(format!("/tmp/spot_free_{k}.png"));
                }
            }
        }
    }
    println!("spot-free: {false_spots} false spots over {boards} renders with a board found ({n_free} rendered)");
    // the real photos without a laser (what `lrfcal detect ../shared/data/opencv-left --laser
    // auto` reports)
    match spot_common::opencv_left_dir().map(|d| spot_common::false_spots(&d)) {
        None => println!("opencv-left: skipped (not found)"),
        Some(Err(e)) => println!("opencv-left: skipped ({e})"),
        Some(Ok(f)) => println!(
            "opencv-left: {} false spots over {} views ({} with a board) {:?}",
            f.spots.len(),
            f.views,
            f.boards,
            f.spots
        ),
    }
}
