//! Halves of a 3-D scanner dataset against their bootstrap std, with diagnostics (issue #14):
//! which systematic makes the extrinsics of two halves of the views disagree by more than their
//! own bootstrap std.
//!
//! `cargo run --release -p lrfcal --example lrf_halves -- [DATASET] [B] [flags]`
//! (default `/work/shared/data/vlp16-odd`, B = 200). Flags:
//! `model=auto|none|offset|scale|os` range model (default auto, per half as the CLI does);
//! `edge=MM` edge guard; `fixed` camera held at its camera-only calibration; `rings` the per-ring
//! range offset model; `random=N` also N random splits; `jack` the std of each half by the
//! delete-one-view jackknife ([`lrfcal::validate::jackknife_scans`]) instead of the bootstrap
//! (B resamples, [`lrfcal::validate::bootstrap_scans`]). Rotations are compared as
//! `R_b R_a^T` in camera axes, the coordinates the bootstrap's std is in.
//!
//! Prints: the per-ring range residual (mean over the board points of each ring, and its
//! consistency over views), the residual against the distance to the pattern's edge, each half's
//! extrinsic and bootstrap std, and the difference in units of the combined bootstrap std.
#![allow(clippy::needless_range_loop)]
use lrfcal::calib::RangeModel;
use lrfcal::geometry::Pose;
use lrfcal::lrf::{self, LrfCalibration, LrfOptions};
use lrfcal::obs::Observations;
use lrfcal::validate::BootstrapOptions;
use nalgebra::Vector3;
use std::path::PathBuf;

fn num_of(name: &str) -> u32 {
    name.chars()
        .filter(|c| c.is_ascii_digit())
        .collect::<String>()
        .parse()
        .unwrap_or(0)
}

fn calib(obs: &Observations, o: &LrfOptions, auto: bool) -> Option<(LrfCalibration, LrfOptions)> {
    if auto {
        let (c, sel) = lrf::range_model::calibrate_scans_with_range_selection(obs, o).ok()?;
        let mut o2 = o.clone();
        o2.camera.range_model = sel.chosen;
        Some((c, o2))
    } else {
        lrf::calibrate_scans(obs, o).ok().map(|c| (c, o.clone()))
    }
}

/// A half's extrinsic and the std of its 6 components (rotation vector of a small rotation
/// about the camera axes, deg; t mm) by the chosen method.
type Half = (Pose, [f64; 6]);

/// Extrinsic and its std (bootstrap, or the view jackknife with `jack`).
fn half(obs: &Observations, o: &LrfOptions, auto: bool, b: usize) -> Option<Half> {
    let (c, o2) = calib(obs, o, auto)?;
    let bo = BootstrapOptions {
        samples: b,
        ..Default::default()
    };
    let (boot, failed) = if FULL.load(std::sync::atomic::Ordering::Relaxed) {
        full_boot(obs, o, auto, &c, b)
    } else if JACK.load(std::sync::atomic::Ordering::Relaxed) {
        let (_, _, jack, failed) = lrfcal::validate::jackknife_scans(obs, &o2, &c).ok()?;
        (jack, failed)
    } else {
        let (_, _, boot, failed) = lrfcal::validate::bootstrap_scans(obs, &o2, &c, &bo).ok()?;
        (boot, failed)
    };
    let e = c.extrinsic();
    let used = c.views.iter().filter(|v| v.laser_used).count();
    let m = &c.laser.base;
    println!(
        "  {} views ({used} with laser), range model {:?} (scale {:.4}, offset {:.1} mm), fx {:.1}, t = ({:.1}, {:.1}, {:.1}), boot std t ({:.1}, {:.1}, {:.1}) rot ({:.2}, {:.2}, {:.2}) deg, {failed} failed",
        obs.views.len(),
        o2.camera.range_model,
        m.range_scale,
        m.range_offset_mm,
        c.camera.fx,
        e.t.x,
        e.t.y,
        e.t.z,
        boot[3],
        boot[4],
        boot[5],
        boot[0],
        boot[1],
        boot[2]
    );
    Some((e, [boot[0], boot[1], boot[2], boot[3], boot[4], boot[5]]))
}

static FULL: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);
static JACK: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// Bootstrap that repeats the whole calibration per resample (segmentation, board choice and,
/// with `auto`, the range-model choice); classical (m = n views), as `bootstrap_scans`.
fn full_boot(
    obs: &Observations,
    o: &LrfOptions,
    auto: bool,
    base: &LrfCalibration,
    b: usize,
) -> (Vec<f64>, usize) {
    use rayon::prelude::*;
    let eb = base.extrinsic();
    let runs: Vec<Option<[f64; 6]>> = (0..b as u64)
        .into_par_iter()
        .map(|i| {
            let r = lrfcal::validate::resample_m(obs, 1, i, obs.views.len());
            let (c, _) = calib(&r, o, auto)?;
            let e = c.extrinsic();
            let rv = rel_rot_deg(&eb, &e);
            Some([
                rv.x,
                rv.y,
                rv.z,
                e.t.x - eb.t.x,
                e.t.y - eb.t.y,
                e.t.z - eb.t.z,
            ])
        })
        .collect();
    let ok: Vec<[f64; 6]> = runs.iter().flatten().copied().collect();
    let sd = (0..6)
        .map(|k| {
            let m = ok.iter().map(|v| v[k]).sum::<f64>() / ok.len().max(1) as f64;
            (ok.iter().map(|v| (v[k] - m).powi(2)).sum::<f64>() / (ok.len().max(2) - 1) as f64)
                .sqrt()
        })
        .collect();
    (sd, b - ok.len())
}

/// Rotation vector (deg, camera axes) of `R_b R_a^T`: the rotation taking `a` to `b`, in the
/// coordinates the bootstrap reports its std in ([`lrfcal::validate::bootstrap_scans`]). (The
/// difference of the two absolute rotation vectors is not: at the ~120 deg of vlp16-odd's
/// extrinsic it stretches and turns the components perpendicular to the axis.)
fn rel_rot_deg(a: &Pose, b: &Pose) -> Vector3<f64> {
    let m = b.r * a.r.transpose();
    nalgebra::Rotation3::from_matrix_unchecked(m)
        .scaled_axis()
        .map(f64::to_degrees)
}

fn compare(label: &str, a: &Half, b: &Half) -> [f64; 6] {
    let dr = rel_rot_deg(&a.0, &b.0);
    let dt = b.0.t - a.0.t;
    let d = [dr.x, dr.y, dr.z, dt.x, dt.y, dt.z];
    let mut r = [0.0; 6];
    for k in 0..6 {
        r[k] = d[k] / a.1[k].hypot(b.1[k]);
    }
    let dr = dr.norm();
    let sr: f64 = (0..3)
        .map(|k| a.1[k].powi(2) + b.1[k].powi(2))
        .sum::<f64>()
        .sqrt();
    println!(
        "{label}: halves differ by rot ({:.2}, {:.2}, {:.2}) deg = ({:.2}, {:.2}, {:.2}) x, t ({:.1}, {:.1}, {:.1}) mm = ({:.2}, {:.2}, {:.2}) x combined std; rotation {:.2} deg = {:.2} x",
        d[0],
        d[1],
        d[2],
        r[0].abs(),
        r[1].abs(),
        r[2].abs(),
        d[3],
        d[4],
        d[5],
        r[3].abs(),
        r[4].abs(),
        r[5].abs(),
        dr,
        dr / sr
    );
    r
}

/// Range residual of every board point: measured range minus the range at which its ray meets
/// the view's board plane (calibrated pose and extrinsic).
fn ring_table(obs: &Observations, cal: &LrfCalibration) -> Vec<(f64, usize)> {
    let e = cal.extrinsic();
    let nr = 64usize;
    // per ring: (sum, sum2, n); per (view, ring) mean
    let mut acc = vec![(0.0f64, 0.0f64, 0usize); nr];
    let mut per_view: Vec<Vec<(f64, usize)>> = vec![];
    let mut edge = [(0.0f64, 0usize); 5];
    let sq = cal.board.square_mm;
    let (x0, x1) = (-sq, cal.board.cols as f64 * sq);
    let (y0, y1) = (-sq, cal.board.rows as f64 * sq);
    for v in &cal.views {
        if !v.laser_used {
            continue;
        }
        let Some(ov) = obs.views.iter().find(|o| o.name == v.name) else {
            continue;
        };
        let (pts, _, _) = lrf::io::clean_points(&ov.scan_points);
        let Some(rings) = lrf::segment::rings(&pts) else {
            continue;
        };
        let Some(pose) = v.pose.as_ref().map(Pose::from) else {
            continue;
        };
        let inv = pose.inverse();
        let mut pv = vec![(0.0, 0usize); nr];
        for &k in &v.board_point_indices {
            let p = Vector3::from(pts[k]);
            let rho = p.norm();
            let u = p / rho;
            // ray in the board frame: o + s w
            let o = inv.apply(&e.t);
            let w = inv.r * (e.r * u);
            if w.z.abs() < 1e-9 {
                continue;
            }
            let s = -o.z / w.z;
            let res = rho - s;
            let hit = o + w * s;
            let r = (rings[k] as usize).min(nr - 1);
            acc[r].0 += res;
            acc[r].1 += res * res;
            acc[r].2 += 1;
            pv[r].0 += res;
            pv[r].1 += 1;
            let de = (hit.x - x0).min(x1 - hit.x).min(hit.y - y0).min(y1 - hit.y);
            let b = match de {
                d if d < 40.0 => 0,
                d if d < 80.0 => 1,
                d if d < 150.0 => 2,
                d if d < 250.0 => 3,
                _ => 4,
            };
            edge[b].0 += res;
            edge[b].1 += 1;
        }
        per_view.push(pv);
    }
    println!("per-ring range residual (mm) of the board points, full set:");
    println!(
        "{:>4} {:>6} {:>8} {:>8} {:>7} {:>6} {:>9}",
        "ring", "n", "mean", "std", "se", "views", "view-sd"
    );
    for r in 0..nr {
        let (s, s2, n) = acc[r];
        if n < 10 {
            continue;
        }
        let m = s / n as f64;
        let sd = (s2 / n as f64 - m * m).max(0.0).sqrt();
        let vm: Vec<f64> = per_view
            .iter()
            .filter(|pv| pv[r].1 >= 5)
            .map(|pv| pv[r].0 / pv[r].1 as f64)
            .collect();
        let vmean = vm.iter().sum::<f64>() / vm.len().max(1) as f64;
        let vsd = (vm.iter().map(|x| (x - vmean).powi(2)).sum::<f64>()
            / (vm.len().max(2) - 1) as f64)
            .sqrt();
        println!(
            "{r:>4} {n:>6} {m:>8.2} {sd:>8.2} {:>7.2} {:>6} {vsd:>9.2}",
            sd / (n as f64).sqrt(),
            vm.len()
        );
    }
    let out: Vec<(f64, usize)> = acc.iter().map(|a| (a.0 / a.2.max(1) as f64, a.2)).collect();
    println!("range residual against the distance of the ray's hit to the pattern's edge:");
    for (b, lab) in ["<40", "40-80", "80-150", "150-250", ">250"]
        .iter()
        .enumerate()
    {
        let (s, n) = edge[b];
        if n > 0 {
            println!("  {lab:>8} mm: {n:>6} points, mean {:+.2} mm", s / n as f64);
        }
    }
    out
}

/// Subtract a per-ring range offset (relative to the points' mean) from every scan point.
fn ring_correct(obs: &Observations, off: &[(f64, usize)]) -> Observations {
    let tot: usize = off.iter().map(|o| o.1).sum();
    let mean = off.iter().map(|o| o.0 * o.1 as f64).sum::<f64>() / tot.max(1) as f64;
    let mut o = obs.clone();
    for v in &mut o.views {
        let (pts, _, _) = lrf::io::clean_points(&v.scan_points);
        let Some(rings) = lrf::segment::rings(&pts) else {
            continue;
        };
        v.scan_points = pts
            .iter()
            .zip(&rings)
            .map(|(p, &r)| {
                let (b, n) = off.get(r as usize).copied().unwrap_or((0.0, 0));
                let d = if n >= 30 { b - mean } else { 0.0 };
                let q = Vector3::from(*p);
                let rho = q.norm();
                let q = q * ((rho - d) / rho);
                [q.x, q.y, q.z]
            })
            .collect();
    }
    o
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let dir = PathBuf::from(
        args.first()
            .filter(|a| !a.contains('=') && a.parse::<usize>().is_err())
            .cloned()
            .unwrap_or("/work/shared/data/vlp16-odd".into()),
    );
    let b: usize = args.iter().find_map(|a| a.parse().ok()).unwrap_or(200);
    let flag = |k: &str| {
        args.iter()
            .find_map(|a| a.strip_prefix(&format!("{k}=")).map(str::to_string))
    };
    let (obs, _w) = lrf::dataset::load(&dir, None)?;
    let mut o = LrfOptions::default();
    let mut auto = true;
    if let Some(m) = flag("model") {
        auto = m == "auto";
        o.camera.range_model = match m.as_str() {
            "none" => RangeModel::None,
            "offset" => RangeModel::Offset,
            "scale" => RangeModel::Scale,
            "os" => RangeModel::OffsetScale,
            _ => RangeModel::None,
        };
    }
    if let Some(e) = flag("edge") {
        o.edge_guard_mm = e.parse()?;
    }
    if args.iter().any(|a| a == "fixed") {
        o.joint = false;
    }
    FULL.store(
        args.iter().any(|a| a == "fullboot"),
        std::sync::atomic::Ordering::Relaxed,
    );
    JACK.store(
        args.iter().any(|a| a == "jack"),
        std::sync::atomic::Ordering::Relaxed,
    );

    let t0 = std::time::Instant::now();
    let Some((full, ofull)) = calib(&obs, &o, auto) else {
        return Err("full calibration failed".into());
    };
    println!(
        "full set: {} views, model {:?}, fx {:.1} (camera only {:.1}), t = ({:.1}, {:.1}, {:.1}) ({:.1} s)",
        obs.views.len(),
        ofull.camera.range_model,
        full.camera.fx,
        full.camera_only.fx,
        full.laser.base.translation[0],
        full.laser.base.translation[1],
        full.laser.base.translation[2],
        t0.elapsed().as_secs_f64()
    );
    let off = ring_table(&obs, &full);
    let obs = if args.iter().any(|a| a == "rings") {
        println!("per-ring offsets of the full set removed from the scans; again:");
        let o2 = ring_correct(&obs, &off);
        if let Some((f2, _)) = calib(&o2, &o, auto) {
            ring_table(&o2, &f2);
        }
        o2
    } else {
        obs
    };
    let mut idx: Vec<usize> = (0..obs.views.len()).collect();
    idx.sort_by_key(|&i| num_of(&obs.views[i].name));
    let h = idx.len() / 2;
    let sub = |ix: &[usize]| lrfcal::validate::subset(&obs, ix);
    println!(
        "first half (poses {:?})",
        idx[..h]
            .iter()
            .map(|&i| num_of(&obs.views[i].name))
            .collect::<Vec<_>>()
    );
    let a = half(&sub(&idx[..h]), &o, auto, b).ok_or("first half failed")?;
    println!("second half");
    let c = half(&sub(&idx[h..]), &o, auto, b).ok_or("second half failed")?;
    compare("order halves", &a, &c);
    if let Some(n) = flag("random").and_then(|s| s.parse::<u64>().ok()) {
        let mut sum2 = [0.0; 6];
        let mut k = 0;
        for r in 0..n {
            let p = lrfcal::validate::permutation(idx.len(), 100 + r);
            let (mut i1, mut i2) = (p[..h].to_vec(), p[h..].to_vec());
            i1.sort_unstable();
            i2.sort_unstable();
            let (Some(x), Some(y)) = (half(&sub(&i1), &o, auto, b), half(&sub(&i2), &o, auto, b))
            else {
                continue;
            };
            let z = compare(&format!("random split {r}"), &x, &y);
            for j in 0..6 {
                sum2[j] += z[j] * z[j];
            }
            k += 1;
        }
        let rms: Vec<String> = sum2
            .iter()
            .map(|s| format!("{:.2}", (s / k.max(1) as f64).sqrt()))
            .collect();
        println!("random splits: RMS difference / combined boot std (rot x y z, t x y z) = {rms:?} over {k} splits");
    }
    Ok(())
}
