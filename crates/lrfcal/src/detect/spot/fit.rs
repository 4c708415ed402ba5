//! The fine fit (step 3 of the module docs): the edge-free Gaussian, then the full model.

use super::coords::Coords;
use super::decide::{joint_score, lr_to_z, misfit_inflation, spot_dof, MAX_NEAR_MISFIT};
use super::model::fit_full;
use super::model_mult::fit_full as fit_full_mult;
use super::{Candidate, Spot};
use crate::detect::imgops::Plane;
use crate::obs::Board;
use nalgebra::{SMatrix, SVector};

thread_local! {
    /// Wall seconds per stage of [`fit`] on this thread (see [`take_stage_seconds`]).
    static STAGES: std::cell::Cell<[f64; 4]> = const { std::cell::Cell::new([0.0; 4]) };
}

/// Wall seconds this thread spent in the stages of [`fit`] since the last call (then reset):
/// the edge-free fit (with the glare refit), the single-channel full model (`model_mult`), the
/// joint full model (`model`, both albedo mixes and the no-spot refit), the rest. For the
/// per-stage shares of `examples/spot_cpu.rs`.
pub fn take_stage_seconds() -> [f64; 4] {
    STAGES.with(|s| s.replace([0.0; 4]))
}

/// Adds the time since `*t` to stage `k` and restarts `*t`.
fn lap(t: &mut std::time::Instant, k: usize) {
    let now = std::time::Instant::now();
    let dt = (now - *t).as_secs_f64();
    *t = now;
    STAGES.with(|s| {
        let mut a = s.get();
        a[k] += dt;
        s.set(a);
    });
}

/// Largest sigma (mm) on the board of a laser spot, its blur taken out ([`Spot::sigma_mm`]):
/// the spots of the study are 0.5-3 mm, glare is broader (>= 4.5 mm in the study); the same as
/// the default `SpotParams::max_sigma_mm`, which `detect` applies to the blurred size.
pub const LASER_MAX_MM: f64 = 4.0;

/// Fine fit (step 3 of the module docs) around a [`Candidate`], with the given corners (the
/// albedo prediction uses them, so corners refined again near the spot improve it): the
/// edge-free fit on `chan` (the channel searched), then the full model on every channel of
/// `chans` jointly (R, G, B of a colour image, the gray plane of a mono one; `chan` alone when
/// empty).
pub fn fit(
    chan: &Plane,
    chans: &[Plane],
    board: &Board,
    corners: &[[f64; 2]],
    edge_w: f64,
    cand: &Candidate,
) -> Option<Spot> {
    let (cols, rows) = (board.cols, board.rows);
    if corners.len() != cols * rows || cols < 2 || rows < 2 {
        return None;
    }
    let mut clock = std::time::Instant::now();
    let peak = cand.peak;
    let [le, lo] = cand.levels;
    let mut sigma0 = 2.5;
    let mut p = SVector::<f64, 6>::new(
        peak[0],
        peak[1],
        1.0,
        1.0 / (sigma0 * sigma0),
        0.0,
        1.0 / (sigma0 * sigma0),
    );
    let mut saturated = 0;
    let mut full = None;
    let mut colour = None;
    let mut edge_free = None;
    let mut sigma_mm = f64::NAN;
    let mut lr_z = f64::NAN;
    let mut clip_excess = 0;
    let mut near_misfit = f64::NAN;
    let mut no_joint_mono = false;
    // the edge-free fit's board sigma (mm) on the wider window (NaN: not tried)
    let mut broad_mm = f64::NAN;
    // one pass away from the edges for the size (a second one changed nothing measurable once
    // the full model follows)
    let ok = {
        let mut rw = (4.0 * sigma0).clamp(6.0, 40.0);
        let c = [p[0], p[1]];
        // the channel the candidate was found in: the laser's, or the mean of R, G and B
        // (clipped where any of them is)
        let summed = |x: usize, y: usize| {
            let v = [0, 1, 2].map(|k| chans[k].at(x, y));
            (
                f64::from(v[0] + v[1] + v[2]) / 3.0,
                v.iter().any(|&u| u >= 253.0),
            )
        };
        let single = |x: usize, y: usize| {
            let v = chan.at(x, y);
            (f64::from(v), v >= 253.0)
        };
        let get: &dyn Fn(usize, usize) -> (f64, bool) = if cand.summed && chans.len() >= 3 {
            &summed
        } else {
            &single
        };
        // the window of radius `r` (every other pixel beyond `sparse`), its clipped pixels
        let window = |r: f64, grid: &Coords, sparse: f64, sat: &mut usize| {
            spot_window(
                get,
                [chan.w, chan.h],
                c,
                r,
                grid,
                edge_w,
                [le, lo],
                sat,
                sparse,
            )
        };
        // a spot clipped over a plateau wider than the window leaves too few pixels: the
        // window grows until its unclipped rim is enough for the fit
        let pts = loop {
            let grid = grid_around(board, corners, c, rw, [chan.w, chan.h])?;
            let pts = window(rw, &grid, f64::INFINITY, &mut saturated);
            let unclipped = pts.iter().filter(|q| q[4] == 0.0).count();
            if unclipped >= 40 || saturated == 0 || rw >= 40.0 {
                break pts;
            }
            rw = (1.5 * rw).min(40.0);
        };
        if pts.iter().filter(|q| q[4] == 0.0).count() < 10 {
            return None;
        }
        let ok = fit_gauss(&pts, &mut p);
        if ok {
            let det = p[3] * p[5] - p[4] * p[4];
            if det <= 0.0 || p[3] <= 0.0 {
                return None;
            }
            sigma0 = det.powf(-0.25);
            edge_free = gauss_score(&pts, &p, le - lo);
            // "no spot" also covers glare, broader on the board than the laser's spot: on a
            // mono image (a colour one has the colour test) the spot is refitted on a window
            // three times wider (every other pixel beyond the first window), where a spot keeps
            // its size while glare grows towards its own
            if chans.len() < 3 && ok {
                let rb = (3.0 * rw).clamp(18.0, 48.0);
                if let Some(big) = grid_around(board, corners, c, rb, [chan.w, chan.h]) {
                    // unclipped pixels only, as before the censoring: with the clipped core
                    // censored, glare clipped on a white square (seed-0 spot-free render 44 of
                    // `spot_variation`) refitted narrower than the laser's largest spot
                    let mut pts = window(rb, &big, rw, &mut 0);
                    pts.retain(|q| q[4] == 0.0);
                    let mut pb = p;
                    let cell = big
                        .get(c[0].round() as i64, c[1].round() as i64)
                        .map_or(f64::NAN, |b| f64::from(b[2]));
                    if pts.len() >= 30 && fit_gauss(&pts, &mut pb) && pb[2] > 0.0 {
                        let det = pb[3] * pb[5] - pb[4] * pb[4];
                        if det > 0.0 && pb[3] > 0.0 {
                            let s2 = det.powf(-0.5) - (0.8 * edge_w).powi(2);
                            let mm = s2.max(0.0).sqrt() / cell * board.square_mm;
                            broad_mm = mm;
                        }
                    }
                }
            }
        }
        ok
    };
    lap(&mut clock, 0);
    if ok && p[2] > 0.0 && (0.3..60.0).contains(&sigma0) {
        // full model on the whole window, edge bands included (see `fit_full`)
        let rw = (4.0 * sigma0).clamp(6.0, 40.0);
        let c = [p[0], p[1]];
        if let Some(grid) = grid_around(board, corners, c, rw + 1.0, [chan.w, chan.h]) {
            let joint = if chans.is_empty() {
                std::slice::from_ref(chan)
            } else {
                chans
            };
            let sig = edge_free.map_or(2.0, |f: ([[f64; 2]; 2], f64, f64)| f.2);
            // a fit is kept when its spot is a proper Gaussian near the edge-free one's
            let near_p = p;
            let gate = |pf: &SVector<f64, 6>| {
                let det = pf[3] * pf[5] - pf[4] * pf[4];
                det > 0.0
                    && pf[3] > 0.0
                    && pf[2] > 0.0
                    && (pf[0] - near_p[0]).hypot(pf[1] - near_p[1]) < 0.5 * sigma0 + 1.0
            };
            // main's decision path, unchanged: the single-channel model of `model_mult` (light
            // scaling with the printed albedo) on the searched channel, its amplitude's t
            // statistic the score (the edge-free fit's when it fails)
            lap(&mut clock, 3);
            let ffm =
                fit_full_mult(chan, &grid, c, rw, &p, [le, lo], edge_w).filter(|m| gate(&m.p));
            lap(&mut clock, 1);
            let main_score = ffm
                .as_ref()
                .map(|m| m.t)
                .or(edge_free.map(|f| f.1))
                .unwrap_or(0.0)
                .max(0.0);
            let ffj = fit_full(joint, &grid, c, rw, &p, sig, edge_w).filter(|f| gate(&f.p));
            lap(&mut clock, 2);
            // the joint fit's channel that is the searched one (`None`: the searched channel
            // is a mix, e.g. luminance for an infrared laser on a colour image)
            let same = |k: usize| {
                let (x, y) = (c[0].round() as usize, c[1].round() as usize);
                (0..9).all(|i| {
                    let (u, v) = (
                        (x + i % 3).saturating_sub(1).min(chan.w - 1),
                        (y + i / 3).saturating_sub(1).min(chan.h - 1),
                    );
                    chan.at(u, v) == joint[k].at(u, v)
                })
            };
            let kl = (0..joint.len().min(3)).find(|&k| same(k));
            match (ffj, ffm) {
                (Some(ff), m) => {
                    // where light scales with the printed albedo the multiplicative model
                    // locates the spot better: its location is kept when its residual in the
                    // laser's channel is the lower (the colour stays the joint fit's). Keeping
                    // it only where the joint fit keeps kappa 1 took spot_variation's red/edge
                    // RMS from 0.256 to 0.124 px but detect_accuracy's
                    // spot_rms_over_noise_draws from 0.137 to 0.400 px (the joint fit keeps
                    // kappa 0 on 93 of 261 of those multiplicative spots): not done
                    let (pf, cov) = match (&m, kl) {
                        (Some(m), Some(k)) if m.rss <= ff.rss_ch[k] => (m.p, m.cov),
                        _ => (ff.p, ff.cov),
                    };
                    p = pf;
                    sigma0 = (pf[3] * pf[5] - pf[4] * pf[4]).powf(-0.25);
                    saturated = ff.saturated;
                    // a spot must stand out in both models: the joint fit's likelihood ratio
                    // alone, with its two albedo mixes, passed board corners and halos of the
                    // real opencv-left photos (4 of 14) that main's amplitude test rejects; the
                    // smaller of the two keeps every decision at most as permissive as main's
                    // "no spot" also covers glare: a blob larger on the board than the
                    // laser's spot (its size with the blur taken out) is not the laser,
                    // whatever its likelihood ratio
                    sigma_mm = ff.sigma_sq * board.square_mm;
                    let t = if sigma_mm > LASER_MAX_MM {
                        0.0
                    } else {
                        joint_score(
                            main_score,
                            ff.t,
                            ff.t_local,
                            joint.len(),
                            if ff.near_misfit <= MAX_NEAR_MISFIT {
                                ff.clip_excess
                            } else {
                                0
                            },
                        )
                    };
                    full = Some((cov, t, ff.noise));
                    lr_z = lr_to_z(ff.t_local * ff.t_local, spot_dof(joint.len()));
                    clip_excess = ff.clip_excess;
                    near_misfit = ff.near_misfit;
                    colour = Some((ff.colour, ff.colour_sd));
                }
                // a mono image with no joint fit: no decision (glare clipped on a white square,
                // seed-0 spot-free render 44 of `spot_variation`, passed main's test alone; no
                // laser spot of that study lacked the joint fit)
                (None, Some(_)) if chans.len() < 3 => no_joint_mono = true,
                (None, Some(m)) => {
                    p = m.p;
                    sigma0 = (m.p[3] * m.p[5] - m.p[4] * m.p[4]).powf(-0.25);
                    sigma_mm = m.sigma_sq * board.square_mm;
                    let t = if sigma_mm > LASER_MAX_MM {
                        0.0
                    } else {
                        main_score
                    };
                    full = Some((m.cov, t, m.noise));
                }
                (None, None) => {}
            }
        }
    }
    if !ok
        || !p[0].is_finite()
        || (p[0] - peak[0]).hypot(p[1] - peak[1]) > 3.0 * sigma0 + 3.0
        || !(0.3..60.0).contains(&sigma0)
        || p[2] <= 0.0
    {
        return None;
    }
    lap(&mut clock, 3);
    let snr = cand.snr;
    let confidence = (1.0 - (-(snr / 10.0).powi(2)).exp()).clamp(0.0, 1.0);
    Some(Spot {
        px: [p[0], p[1]],
        snr,
        sigma_px: sigma0,
        saturated,
        clip_excess,
        near_misfit,
        confidence,
        q: [p[3], p[4], p[5]],
        amplitude: p[2],
        cov: full.or(edge_free).map(|f| f.0),
        score: if broad_mm > LASER_MAX_MM || (chans.len() < 3 && broad_mm.is_nan()) || no_joint_mono
        {
            0.0
        } else {
            full.or(edge_free).map_or(0.0, |f| f.1)
        },
        noise: full.or(edge_free).map_or(f64::NAN, |f| f.2),
        sigma_mm,
        lr_z,
        broad_mm,
        colour: colour.map(|c| c.0),
        colour_sd: colour.map(|c| c.1),
        cells: cand.cells,
    })
}

/// The board coordinates (`Coords`, stride 1) of the pixels within `r` of `c` (a square
/// clipped to the image `wh`); `None` when that is empty.
pub(super) fn grid_around(
    board: &Board,
    corners: &[[f64; 2]],
    c: [f64; 2],
    r: f64,
    wh: [usize; 2],
) -> Option<Coords> {
    let lo = [
        (c[0] - r).ceil().max(0.0) as usize,
        (c[1] - r).ceil().max(0.0) as usize,
    ];
    let hi = [
        ((c[0] + r).floor().max(0.0) as usize).min(wh[0] - 1),
        ((c[1] + r).floor().max(0.0) as usize).min(wh[1] - 1),
    ];
    if lo[0] >= hi[0] || lo[1] >= hi[1] {
        return None;
    }
    let size = [hi[0] - lo[0] + 1, hi[1] - lo[1] + 1];
    Some(Coords::new(
        corners, board.cols, board.rows, lo, size, 1, 0.0,
    ))
}

/// Pixels (x, y, value, predicted albedo level, clipped 1 / unclipped 0) of the fit window;
/// `get` gives a pixel's value and whether it is clipped. A clipped pixel is kept (also in the
/// edge band, where its albedo level is only roughly predicted: as a censored observation it
/// says only that the model reaches [`GAUSS_CLIP`]); its value is that bound.
#[allow(clippy::too_many_arguments)]
fn spot_window(
    get: impl Fn(usize, usize) -> (f64, bool),
    wh: [usize; 2],
    c: [f64; 2],
    r: f64,
    grid: &Coords,
    edge_w: f64,
    [le, lo]: [f64; 2],
    saturated: &mut usize,
    sparse_beyond: f64,
) -> Vec<[f64; 5]> {
    *saturated = 0;
    let x0 = (c[0] - r).ceil().max(0.0) as i64;
    let x1 = (c[0] + r).floor().min(wh[0] as f64 - 1.0) as i64;
    let y0 = (c[1] - r).ceil().max(0.0) as i64;
    let y1 = (c[1] + r).floor().min(wh[1] as f64 - 1.0) as i64;
    let w = edge_w.max(0.3);
    let mut out = Vec::new();
    for y in y0..=y1 {
        for x in x0..=x1 {
            let d2 = (x as f64 - c[0]).powi(2) + (y as f64 - c[1]).powi(2);
            if d2 > r * r || (d2 > sparse_beyond * sparse_beyond && (x | y) & 1 == 1) {
                continue;
            }
            let (v, clipped) = get(x as usize, y as usize);
            if clipped {
                *saturated += 1;
            }
            let Some(b) = grid.get(x, y) else { continue };
            let (bx, by, cell) = (b[0] as f64, b[1] as f64, b[2] as f64);
            // smooth parity: +1 on "even" squares (floor(bx) + floor(by) even)
            let sp = |t: f64| {
                let k = t.round();
                let right = if (k as i64).rem_euclid(2) == 0 {
                    1.0
                } else {
                    -1.0
                };
                right * crate::detect::imgops::tanh_fast((t - k) * cell / w)
            };
            // the edge profile is only approximately predicted: leave the edge band out
            // (least squares on a subset stays unbiased where the model holds)
            let dl = (bx - bx.round()).abs().min((by - by.round()).abs()) * cell;
            if dl < 1.0 + 1.5 * w && !clipped {
                continue;
            }
            let par = sp(bx) * sp(by);
            let level = 0.5 * (le + lo) + 0.5 * (le - lo) * par;
            if level < 1.0 {
                continue;
            }
            if clipped {
                out.push([x as f64, y as f64, GAUSS_CLIP, level, 1.0]);
            } else {
                out.push([x as f64, y as f64, v, level, 0.0]);
            }
        }
    }
    out
}

/// Censoring bound of the edge-free fit: [`spot_window`] takes a pixel at or above 253 as
/// clipped, so it says "at least 252.5".
const GAUSS_CLIP: f64 = 252.5;

/// LM fit of v = L (1 + a exp(-0.5 d^T Q d)); p = (x0, y0, a, q11, q12, q22). A clipped pixel
/// (`q[4]` = 1) is censored: no term where the model reaches its bound, the plain residual to
/// the bound below it (a spot clipped over a plateau was fitted on its unclipped rim alone,
/// which left the centre free to wander: errors of 4-16 px on white squares).
fn fit_gauss(pts: &[[f64; 5]], p: &mut SVector<f64, 6>) -> bool {
    let eval = |p: &SVector<f64, 6>, q: &[f64; 5], g: Option<&mut [f64; 6]>| -> f64 {
        let (dx, dy) = (q[0] - p[0], q[1] - p[1]);
        let e = 0.5 * (p[3] * dx * dx + 2.0 * p[4] * dx * dy + p[5] * dy * dy);
        let ex = (-e.min(50.0)).exp();
        let l = q[3];
        if q[4] > 0.0 && l * (1.0 + p[2] * ex) >= q[2] {
            if let Some(g) = g {
                *g = [0.0; 6];
            }
            return 0.0;
        }
        if let Some(g) = g {
            let ae = l * p[2] * ex;
            g[0] = ae * (p[3] * dx + p[4] * dy);
            g[1] = ae * (p[4] * dx + p[5] * dy);
            g[2] = l * ex;
            g[3] = -ae * 0.5 * dx * dx;
            g[4] = -ae * dx * dy;
            g[5] = -ae * 0.5 * dy * dy;
        }
        l * (1.0 + p[2] * ex) - q[2]
    };
    // linear init of amplitude a on the unclipped pixels, at least what the clipped ones near
    // the centre need
    {
        let (mut num, mut den, mut need) = (0.0, 0.0, 0.0f64);
        let mut g = [0.0; 6];
        for q in pts {
            let mut q0 = *q;
            q0[4] = 0.0;
            eval(p, &q0, Some(&mut g));
            let gn = g[2] / q[3];
            if q[4] > 0.0 {
                if gn > 0.3 {
                    need = need.max((q[2] / q[3] - 1.0) / gn);
                }
            } else {
                num += g[2] * (q[2] - q[3]);
                den += g[2] * g[2];
            }
        }
        if den > 0.0 {
            p[2] = (num / den).max(0.05).max(need);
        }
    }
    let cost = |p: &SVector<f64, 6>| pts.iter().map(|q| eval(p, q, None).powi(2)).sum::<f64>();
    let mut c0 = cost(p);
    let mut lambda = 1e-3;
    let mut g = [0.0; 6];
    for _ in 0..30 {
        let mut jtj = SMatrix::<f64, 6, 6>::zeros();
        let mut jtr = SVector::<f64, 6>::zeros();
        for q in pts {
            let r = eval(p, q, Some(&mut g));
            let gv = SVector::<f64, 6>::from_column_slice(&g);
            jtj += gv * gv.transpose();
            jtr += gv * r;
        }
        let mut improved = false;
        for _ in 0..8 {
            let mut a = jtj;
            for i in 0..6 {
                a[(i, i)] += lambda * (jtj[(i, i)] + 1e-12);
            }
            let Some(ch) = a.cholesky() else {
                lambda *= 10.0;
                continue;
            };
            let step = ch.solve(&jtr);
            let np = *p - step;
            let c1 = cost(&np);
            if c1.is_finite() && c1 <= c0 && np[3] > 0.0 && np[5] > 0.0 {
                let small = step[0].abs() < 1e-6 && step[1].abs() < 1e-6;
                *p = np;
                c0 = c1;
                lambda = (lambda * 0.3).max(1e-10);
                improved = true;
                if small {
                    return true;
                }
                break;
            }
            lambda *= 10.0;
        }
        if !improved {
            break;
        }
    }
    p.iter().all(|v| v.is_finite())
}

/// Covariance of the centre, amplitude t statistic and residual noise sigma of the edge-free
/// fit [`fit_gauss`] at its solution `p` (the fallback of [`fit_full`]), from its unclipped
/// pixels.
fn gauss_score(
    pts: &[[f64; 5]],
    p: &SVector<f64, 6>,
    contrast: f64,
) -> Option<([[f64; 2]; 2], f64, f64)> {
    let mut jtj = SMatrix::<f64, 6, 6>::zeros();
    let mut rss = 0.0;
    // the unclipped pixels (a censored one carries little information; main's statistic)
    let pts: Vec<&[f64; 5]> = pts.iter().filter(|q| q[4] == 0.0).collect();
    for q in &pts {
        let (dx, dy) = (q[0] - p[0], q[1] - p[1]);
        let e = 0.5 * (p[3] * dx * dx + 2.0 * p[4] * dx * dy + p[5] * dy * dy);
        let ex = (-e.min(50.0)).exp();
        let l = q[3];
        let ae = l * p[2] * ex;
        let g = SVector::<f64, 6>::from_column_slice(&[
            ae * (p[3] * dx + p[4] * dy),
            ae * (p[4] * dx + p[5] * dy),
            l * ex,
            -ae * 0.5 * dx * dx,
            -ae * dx * dy,
            -ae * 0.5 * dy * dy,
        ]);
        jtj += g * g.transpose();
        rss += (l * (1.0 + p[2] * ex) - q[2]).powi(2);
    }
    if pts.len() <= 12 {
        return None;
    }
    let s2 = (rss / (pts.len() - 6) as f64).max(0.25);
    let ci = jtj.try_inverse()?;
    let t = p[2]
        / (s2 * ci[(2, 2)] * misfit_inflation(s2, contrast))
            .max(1e-300)
            .sqrt();
    Some((
        [
            [s2 * ci[(0, 0)], s2 * ci[(0, 1)]],
            [s2 * ci[(1, 0)], s2 * ci[(1, 1)]],
        ],
        t,
        s2.sqrt(),
    ))
}
