//! `lrfcal lrf ...`: 2-D line-scan LRFs and 3-D LiDARs with the same board.
//! `calibrate` (dataset folder or observations + scans), `simulate` (writes a dataset of
//! observations + scan files + truth), `study` (Monte Carlo errors against the Cramer-Rao bound).

use crate::calibrate_cmd::CalibFlags;
use crate::fsutil::{read_json, write_atomic};
use anyhow::{Context, Result};
use clap::{Subcommand, ValueEnum};
use lrfcal::geometry::Pose;
use lrfcal::lrf::io::Unit;
use lrfcal::lrf::sim::{LrfRig, LrfTruth, Scanner};
use lrfcal::lrf::{
    calibrate_scans, cramer_rao_of, extrinsic_errors, LrfCalibration, LrfKind, LrfOptions, Region,
};
use lrfcal::Observations;
use std::path::PathBuf;

#[derive(Clone, Copy, ValueEnum, PartialEq)]
pub enum Kind {
    #[value(name = "1d")]
    One,
    #[value(name = "2d")]
    Two,
    #[value(name = "3d")]
    Three,
}

#[derive(Clone, Copy, ValueEnum)]
pub enum UnitArg {
    Mm,
    M,
}

/// Arguments of `lrfcal lrf`.
#[derive(clap::Args)]
pub struct Args {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Calibrate camera + 2-D/3-D scanner from a dataset folder (images/, scans/, board.toml).
    Calibrate(CalArgs),
    /// Write a simulated 2-D/3-D dataset (observations.json, scans/*.xyz|csv, truth.json).
    Simulate(SimArgs),
    /// Monte Carlo study: extrinsic errors against the Cramer-Rao bound.
    Study(StudyArgs),
}

#[derive(clap::Args)]
pub struct CalArgs {
    /// Dataset folder: board.toml, images/, scans/NAME.{csv,pcd,ply,xyz}.
    pub dataset: Option<PathBuf>,
    /// Observation file (corners) instead of detecting the images; scans from --scans.
    #[arg(long)]
    pub observations: Option<PathBuf>,
    /// Folder holding scans/ for --observations (default: the observation file's folder).
    #[arg(long)]
    pub scans: Option<PathBuf>,
    /// Sensor kind (default: inferred: 2d when every point has z = 0).
    #[arg(long, value_enum)]
    pub lrf: Option<Kind>,
    /// Unit of the scan files (default: board.toml `scan_unit`, else guessed per file).
    #[arg(long, value_enum)]
    pub scan_unit: Option<UnitArg>,
    /// Scan noise in mm (default: estimated).
    #[arg(long)]
    pub scan_sigma: Option<f64>,
    /// Only points with bearing in FROM,TO degrees (about the laser z axis).
    #[arg(long, value_delimiter = ',', num_args = 2)]
    pub region_angle: Option<Vec<f64>>,
    /// Only points inside XMIN,XMAX,YMIN,YMAX,ZMIN,ZMAX (mm, laser frame).
    #[arg(long, value_delimiter = ',', num_args = 6)]
    pub region_box: Option<Vec<f64>>,
    /// Physical board size LONG,SHORT in mm (size gate of the board search).
    #[arg(long, value_delimiter = ',', num_args = 2)]
    pub board_size: Option<Vec<f64>>,
    /// Hold the camera at its camera-only calibration (no joint refinement).
    #[arg(long)]
    pub fixed_camera: bool,
    /// Result JSON to write.
    #[arg(short, long)]
    pub output: Option<PathBuf>,
    /// Also write the self-contained HTML report here (with the board points of every scan).
    #[arg(long)]
    pub report: Option<PathBuf>,
    #[command(flatten)]
    pub flags: CalibFlags,
}

#[derive(clap::Args)]
pub struct SimArgs {
    #[arg(long, value_enum, default_value = "3d")]
    pub lrf: Kind,
    #[arg(long, default_value_t = 12)]
    pub views: usize,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Corner noise (px).
    #[arg(long, default_value_t = 0.3)]
    pub corner_noise: f64,
    /// Scan range noise (mm).
    #[arg(long, default_value_t = 10.0)]
    pub scan_noise: f64,
    /// Angular step of the scanner (deg).
    #[arg(long)]
    pub step_deg: Option<f64>,
    /// Output folder.
    #[arg(long)]
    pub out: PathBuf,
    /// Scanner model (default: a 270-degree 2-D scanner for --lrf 2d, a 16-beam LiDAR for 3d).
    #[arg(long, value_enum)]
    pub scanner: Option<ScannerArg>,
    /// A cluttered room (tables, boxes, a second board-sized panel, the board on a stand, any
    /// roll incl. diamonds) instead of an empty one.
    #[arg(long)]
    pub clutter: bool,
    /// Every board vertical (the degenerate set of a horizontal 2-D scanner).
    #[arg(long)]
    pub vertical_boards: bool,
}

#[derive(Clone, Copy, ValueEnum)]
pub enum ScannerArg {
    /// Velodyne VLP-16 (16 rings 2 deg apart, 0.2 deg azimuth).
    Vlp16,
    /// Ouster OS1-64 (64 rings over +-16.6 deg, 1024 columns).
    Os1_64,
    /// 360-degree 2-D scanner, 0.7 deg steps.
    Line360,
}

#[derive(clap::Args)]
pub struct StudyArgs {
    #[arg(long, value_enum, default_value = "3d")]
    pub lrf: Kind,
    #[arg(long, default_value_t = 12)]
    pub views: usize,
    #[arg(long, default_value_t = 100)]
    pub trials: usize,
    #[arg(long, default_value_t = 0.3)]
    pub corner_noise: f64,
    #[arg(long, default_value_t = 10.0)]
    pub scan_noise: f64,
    #[arg(long)]
    pub step_deg: Option<f64>,
    /// JSON with the per-trial numbers.
    #[arg(short, long)]
    pub output: Option<PathBuf>,
    /// Also re-solve from the truth and with oracle board points (diagnostics of efficiency).
    #[arg(long)]
    pub diag: bool,
    /// Scan residual of the estimator and the bound: `range` (noise along the ray, the
    /// simulator's model: the maximum-likelihood weighting) or `isotropic` (plain
    /// point-to-plane distances, equal weights; for comparison).
    #[arg(long, value_enum, default_value = "range")]
    pub noise: NoiseArg,
}

#[derive(Clone, Copy, ValueEnum)]
pub enum NoiseArg {
    Range,
    Isotropic,
}

/// Ratio `sqrt(sum e_k / sum c_k)` of RMS error to RMS bound over trials (`e_k`, `c_k`: squared
/// error and squared bound of trial k) with its 95 % confidence interval by the delta method on
/// `log` of the ratio of means (trials are independent; the per-trial bound varies with the
/// random geometry, so the interval is wider than the chi-square one of a fixed bound).
pub fn ratio_ci(e: &[f64], c: &[f64]) -> (f64, f64, f64) {
    let n = e.len().min(c.len());
    if n < 2 {
        return (f64::NAN, f64::NAN, f64::NAN);
    }
    let me = e.iter().sum::<f64>() / n as f64;
    let mc = c.iter().sum::<f64>() / n as f64;
    let z: Vec<f64> = (0..n).map(|k| e[k] / me - c[k] / mc).collect();
    let mz = z.iter().sum::<f64>() / n as f64;
    let var = z.iter().map(|x| (x - mz).powi(2)).sum::<f64>() / (n - 1) as f64;
    // se of log(ratio) = se of log(me / mc) / 2
    let se = (var / n as f64).sqrt() / 2.0;
    let r = (me / mc).sqrt();
    (r, r * (-1.96 * se).exp(), r * (1.96 * se).exp())
}

pub fn run(a: Args) -> Result<()> {
    match a.cmd {
        Cmd::Calibrate(c) => calibrate(c).map(|_| ()),
        Cmd::Simulate(s) => simulate(s),
        Cmd::Study(s) => study(s),
    }
}

pub fn unit(u: Option<UnitArg>) -> Option<Unit> {
    u.map(|u| match u {
        UnitArg::Mm => Unit::Mm,
        UnitArg::M => Unit::M,
    })
}

/// Options of `lrf calibrate`.
pub fn options(c: &CalArgs) -> Result<LrfOptions> {
    let mut o = LrfOptions {
        camera: c.flags.options()?,
        ..Default::default()
    };
    o.kind = match c.lrf {
        Some(Kind::Two) => Some(LrfKind::TwoD),
        Some(Kind::Three) => Some(LrfKind::ThreeD),
        Some(Kind::One) => {
            anyhow::bail!("--lrf 1d: use `lrfcal calibrate` (single-beam LRF with ranges.csv)")
        }
        None => None,
    };
    if let Some(s) = c.scan_sigma {
        anyhow::ensure!(
            s.is_finite() && s > 0.0,
            "--scan-sigma {s} must be a positive number of mm"
        );
        o.sigma_scan_mm = Some(s);
    }
    o.region = Region {
        angle_deg: c.region_angle.as_ref().map(|v| [v[0], v[1]]),
        box_mm: c
            .region_box
            .as_ref()
            .map(|v| [v[0], v[1], v[2], v[3], v[4], v[5]]),
    };
    o.board_size_mm = c.board_size.as_ref().map(|v| [v[0], v[1]]);
    o.joint = !c.fixed_camera;
    o.allow_degenerate = c.flags.allow_degenerate;
    Ok(o)
}

/// `lrf calibrate`; returns the options the result was computed with (with `--range-model auto`,
/// the chosen model), for a bootstrap after it.
pub fn calibrate(c: CalArgs) -> Result<LrfOptions> {
    let mut opts = options(&c)?;
    let (obs, mut warns) = match (&c.observations, &c.dataset) {
        (Some(p), _) => {
            let mut obs: Observations = read_json(p, "observation")?;
            let dir = c
                .scans
                .clone()
                .or_else(|| p.parent().map(|d| d.to_path_buf()))
                .unwrap_or_default();
            let rep = lrfcal::lrf::dataset::attach_scans(&mut obs, &dir, unit(c.scan_unit));
            (obs, rep.warnings)
        }
        (None, Some(d)) => lrfcal::lrf::dataset::load(d, unit(c.scan_unit))
            .with_context(|| format!("cannot load dataset {}", d.display()))?,
        (None, None) => anyhow::bail!("give a DATASET folder or --observations OBS.json"),
    };
    // the loading warnings (a scan that could not be read, named by file) go out first, so
    // they are seen even when the calibration then fails for want of those scans
    for w in &warns {
        eprintln!("warning: {w}");
    }
    let cal = if matches!(c.flags.range_model, crate::calibrate_cmd::RangeM::Auto) {
        let (cal, sel) =
            lrfcal::lrf::range_model::calibrate_scans_with_range_selection(&obs, &opts)
                .context("calibration failed")?;
        print!("{}", sel.table());
        opts.camera.range_model = sel.chosen;
        cal
    } else {
        calibrate_scans(&obs, &opts).context("calibration failed")?
    };
    warns = cal.warnings.clone();
    print!("{}", summary(&cal));
    for w in &warns {
        println!("warning: {w}");
    }
    if let Some(o) = &c.output {
        write_atomic(o, serde_json::to_string_pretty(&cal)?.as_bytes())?;
        println!("wrote {}", o.display());
    }
    if let Some(r) = &c.report {
        write_atomic(
            r,
            lrfcal::report::render_lrf_html(&cal, Some(&obs)).as_bytes(),
        )?;
        println!("report written to {}", r.display());
    }
    Ok(opts)
}

/// An observation file with its scans for `lrfcal report` on a 2-D / 3-D result: when its
/// views have no scan points, the scans come from `scans_dir/scans/` (default: the observation
/// file's folder). Warnings of the loading are printed.
pub fn load_with_scans(
    observations: &std::path::Path,
    scans_dir: Option<&std::path::Path>,
    scan_unit: Option<UnitArg>,
) -> Result<Observations> {
    let mut obs: Observations = read_json(observations, "observation")?;
    if obs.views.iter().all(|v| v.scan_points.is_empty()) {
        let dir = scans_dir
            .map(|d| d.to_path_buf())
            .or_else(|| observations.parent().map(|d| d.to_path_buf()))
            .unwrap_or_default();
        for w in lrfcal::lrf::dataset::attach_scans(&mut obs, &dir, unit(scan_unit)).warnings {
            eprintln!("warning: {w}");
        }
    }
    Ok(obs)
}

/// A std for the summary: never `0.000` for an estimated quantity: `undet.` when it could not
/// be computed (a degenerate result), `held` when the parameter was not estimated.
fn std_str(x: f64, prec: usize) -> String {
    if !x.is_finite() {
        "undet.".into()
    } else if x <= 0.0 {
        "held".into()
    } else {
        format!("{x:.prec$}")
    }
}

/// Text summary of a 2-D / 3-D result.
pub fn summary(c: &LrfCalibration) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let (k, u, k0, u0) = (
        &c.camera,
        &c.uncertainty,
        &c.camera_only,
        &c.camera_only_uncertainty,
    );
    let _ = writeln!(
        s,
        "camera ({:?}, {}x{})        joint                 camera only",
        k.model, k.image_size[0], k.image_size[1]
    );
    for (n, a, sa, b, sb) in [
        ("fx", k.fx, u.fx, k0.fx, u0.fx),
        ("fy", k.fy, u.fy, k0.fy, u0.fy),
        ("cx", k.cx, u.cx, k0.cx, u0.cx),
        ("cy", k.cy, u.cy, k0.cy, u0.cy),
    ] {
        let _ = writeln!(
            s,
            "  {n}  {a:12.3} +- {:>8} px   {b:12.3} +- {:>8} px",
            std_str(sa, 3),
            std_str(sb, 3)
        );
    }
    let l = &c.laser;
    let _ = writeln!(s, "laser ({}): X_c = R X_l + t", l.base.kind);
    for row in &l.base.rotation {
        let _ = writeln!(s, "  R  [{:+.6} {:+.6} {:+.6}]", row[0], row[1], row[2]);
    }
    let t = l.base.translation;
    let ts = l.translation_std_mm.map(|x| std_str(x, 2));
    let rs = l.rotation_std_deg.map(|x| std_str(x, 4));
    let _ = writeln!(
        s,
        "  t  ({:.2} +- {}, {:.2} +- {}, {:.2} +- {}) mm",
        t[0], ts[0], t[1], ts[1], t[2], ts[2]
    );
    let _ = writeln!(
        s,
        "  rotation std about camera x/y/z: {} / {} / {} deg",
        rs[0], rs[1], rs[2]
    );
    if c.status != "ok" {
        let _ = writeln!(
            s,
            "  STATUS {}: not determined: {}",
            c.status.to_uppercase(),
            c.undetermined.join("; ")
        );
    }
    if l.base.range_model != lrfcal::calib::RangeModel::None {
        let _ = writeln!(
            s,
            "  range model (measured = scale * true + offset) {}",
            l.base.range_model.describe(
                l.base.range_scale,
                c.uncertainty.range_scale,
                l.base.range_offset_mm,
                c.uncertainty.range_offset_mm
            )
        );
    }
    let m = &c.metrics;
    let _ = writeln!(s, "corner RMS {:.3} px; point-to-plane median {:.2} mm, RMS {:.2} mm ({} board points, {} outliers); sigma scan {:.2} mm", m.reprojection_rms_px, m.point_plane_median_mm, m.point_plane_rms_mm, m.n_board_points, m.n_outlier_points, m.sigma_scan_mm);
    let _ = writeln!(
        s,
        "{:<16} {:>7} {:>6} {:>8} {:>6} {:>8} {:>9} {:>9}  laser",
        "view", "corners", "cands", "board", "rings", "outliers", "med mm", "rms mm"
    );
    for v in &c.views {
        let f = |x: Option<f64>| x.map(|x| format!("{x:.2}")).unwrap_or_else(|| "-".into());
        let why = if v.laser_used {
            "used".to_string()
        } else {
            format!(
                "NOT USED: {}",
                v.reason.as_deref().unwrap_or(if v.used {
                    "no board points"
                } else {
                    "the board was not found in the image"
                })
            )
        };
        let _ = writeln!(
            s,
            "{:<16} {:>7} {:>6} {:>8} {:>6} {:>8} {:>9} {:>9}  {why}",
            v.name,
            v.n_corners,
            v.n_candidates,
            v.n_board_points,
            v.n_rings
                .map(|r| r.to_string())
                .unwrap_or_else(|| "-".into()),
            v.n_outliers,
            f(v.point_plane_median_mm),
            f(v.point_plane_rms_mm)
        );
    }
    s
}

fn rig(kind: Kind, scan_noise: f64, step: Option<f64>) -> Result<LrfRig> {
    let mut sc = match kind {
        Kind::Two => Scanner::line_scanner(),
        Kind::Three => Scanner::lidar16(),
        Kind::One => anyhow::bail!("--lrf 1d: use `lrfcal simulate`"),
    };
    anyhow::ensure!(
        scan_noise.is_finite() && scan_noise >= 0.0,
        "--scan-noise must be >= 0"
    );
    sc.noise_mm = scan_noise;
    if let Some(s) = step {
        anyhow::ensure!(s > 0.0 && s < 10.0, "--step-deg {s} out of range");
        sc.step_deg = s;
    }
    Ok(LrfRig::new(sc))
}

fn simulate(a: SimArgs) -> Result<()> {
    let mut rig = rig(a.lrf, a.scan_noise, a.step_deg)?;
    if let Some(sc) = a.scanner {
        let mut s = match sc {
            ScannerArg::Vlp16 => Scanner::vlp16(),
            ScannerArg::Os1_64 => Scanner::os1_64(),
            ScannerArg::Line360 => Scanner::line_scanner_360(),
        };
        anyhow::ensure!(
            (s.kind == LrfKind::TwoD) == (a.lrf == Kind::Two),
            "--scanner does not match --lrf"
        );
        s.noise_mm = a.scan_noise;
        if let Some(st) = a.step_deg {
            s.step_deg = st;
        }
        rig.scanner = s;
    }
    if a.clutter {
        rig = LrfRig {
            scanner: rig.scanner.clone(),
            ..LrfRig::cluttered(rig.scanner)
        };
    }
    if a.vertical_boards {
        rig.vertical_boards = true;
        rig.diamond = false;
        rig.max_roll_deg = rig.max_roll_deg.min(10.0);
    }
    let (mut obs, truth) = rig
        .simulate(a.views, a.corner_noise, a.seed)
        .context("could not place the boards")?;
    std::fs::create_dir_all(a.out.join("scans"))?;
    for v in &mut obs.views {
        let (name, bytes) = match a.lrf {
            Kind::Two => (
                format!("{}.csv", v.name),
                lrfcal::lrf::io::write_csv_2d(&v.scan_points, true),
            ),
            _ => (
                format!("{}.xyz", v.name),
                lrfcal::lrf::io::write_xyz(&v.scan_points),
            ),
        };
        write_atomic(&a.out.join("scans").join(name), &bytes)?;
        v.scan_points.clear();
    }
    write_atomic(
        &a.out.join("observations.json"),
        serde_json::to_string_pretty(&obs)?.as_bytes(),
    )?;
    write_atomic(
        &a.out.join("truth.json"),
        serde_json::to_string_pretty(&truth)?.as_bytes(),
    )?;
    println!(
        "wrote {} views to {} (observations.json, scans/, truth.json)",
        obs.views.len(),
        a.out.display()
    );
    Ok(())
}

fn study(a: StudyArgs) -> Result<()> {
    let rig = rig(a.lrf, a.scan_noise, a.step_deg)?;
    let opts = LrfOptions {
        noise: match a.noise {
            NoiseArg::Range => lrfcal::lrf::problem::NoiseModel::Range,
            NoiseArg::Isotropic => lrfcal::lrf::problem::NoiseModel::Isotropic,
        },
        ..Default::default()
    };
    let mut rows = vec![];
    // per trial: squared errors and squared bounds (rotation, translation), normalised errors
    let (mut e2r, mut e2t, mut c2r, mut c2t, mut ner, mut net) =
        (vec![], vec![], vec![], vec![], vec![], vec![]);
    let mut dg = [0.0f64; 6];
    let mut nees = [0.0f64; 2];
    let (mut n_truth_lower, mut n_better) = (0usize, 0usize);
    let (mut se_r, mut se_t, mut sc_r, mut sc_t, mut n) = (0.0, 0.0, 0.0, 0.0, 0usize);
    for k in 0..a.trials {
        let Some((obs, truth)) = rig.simulate(a.views, a.corner_noise, 1000 + k as u64) else {
            continue;
        };
        let cal = match calibrate_scans(&obs, &opts) {
            Ok(c) => c,
            Err(e) => {
                eprintln!("trial {k}: {e}");
                continue;
            }
        };
        let tp = Pose::from(&truth.extrinsic);
        let (er, et) = extrinsic_errors(&cal.extrinsic(), &tp);
        // the bound of the *true* noise model (range noise along the ray) over the same data
        let bound_opts = LrfOptions {
            noise: lrfcal::lrf::problem::NoiseModel::Range,
            ..opts.clone()
        };
        let Some((rs, ts, cov)) = cramer_rao_of(&obs, &truth, &cal, &bound_opts) else {
            continue;
        };
        // normalised errors e' C^-1 e against the bound (mean 3 for an efficient estimator)
        let ep = cal.extrinsic();
        let rv = nalgebra::Rotation3::from_matrix_unchecked(ep.r * tp.r.transpose()).scaled_axis();
        let dt = ep.t - tp.t;
        let sc = |k: usize| if k < 3 { 2.0 } else { 1.0 };
        let c6 = nalgebra::Matrix6::from_fn(|i, j| cov[(10 + i, 10 + j)] * sc(i) * sc(j));
        let cr = c6.fixed_view::<3, 3>(0, 0).into_owned();
        let ct = c6.fixed_view::<3, 3>(3, 3).into_owned();
        if let (Some(ir), Some(it)) = (cr.try_inverse(), ct.try_inverse()) {
            let (a, b) = ((rv.transpose() * ir * rv)[0], (dt.transpose() * it * dt)[0]);
            nees[0] += a;
            nees[1] += b;
            ner.push(a / 3.0);
            net.push(b / 3.0);
        }
        if a.diag {
            let d = lrfcal::lrf::diagnose(&obs, &truth, &cal, &opts);
            let oc_r: f64 = d.oracle_crb.0.iter().map(|x| x * x).sum();
            let oc_t: f64 = d.oracle_crb.1.iter().map(|x| x * x).sum();
            dg[0] += d.from_truth_err.0.powi(2);
            dg[1] += d.from_truth_err.1.powi(2);
            dg[2] += d.oracle_err.0.powi(2);
            dg[3] += d.oracle_err.1.powi(2);
            dg[4] += oc_r;
            dg[5] += oc_t;
            if d.cost_truth < d.cost_est - 1e-6 {
                n_truth_lower += 1;
            }
            if d.cost_from_truth < d.cost_est - 1e-3 {
                n_better += 1;
            }
        }
        let cr2: f64 = rs.iter().map(|x| x * x).sum();
        let ct2: f64 = ts.iter().map(|x| x * x).sum();
        se_r += er * er;
        se_t += et * et;
        sc_r += cr2;
        sc_t += ct2;
        e2r.push(er * er);
        e2t.push(et * et);
        c2r.push(cr2);
        c2t.push(ct2);
        n += 1;
        rows.push(serde_json::json!({"trial": k, "rot_err_deg": er, "trans_err_mm": et, "crb_rot_deg": cr2.sqrt(), "crb_trans_mm": ct2.sqrt()}));
    }
    anyhow::ensure!(n > 0, "no trial succeeded");
    let (rr, rt) = ((se_r / n as f64).sqrt(), (se_t / n as f64).sqrt());
    let (br, bt) = ((sc_r / n as f64).sqrt(), (sc_t / n as f64).sqrt());
    println!(
        "{} views, {} trials ({} ok), corner noise {} px, scan noise {} mm",
        a.views, a.trials, n, a.corner_noise, a.scan_noise
    );
    let (_, rlo, rhi) = ratio_ci(&e2r, &c2r);
    let (_, tlo, thi) = ratio_ci(&e2t, &c2t);
    println!(
        "rotation:    RMS error {rr:.4} deg, Cramer-Rao {br:.4} deg, ratio {:.3} (95 % CI {rlo:.3}-{rhi:.3})",
        rr / br
    );
    println!(
        "translation: RMS error {rt:.3} mm, Cramer-Rao {bt:.3} mm, ratio {:.3} (95 % CI {tlo:.3}-{thi:.3})",
        rt / bt
    );
    if a.diag {
        let m = |x: f64| (x / n as f64).sqrt();
        println!(
            "diag: re-solved from the truth: rotation {:.4} deg ({:.3} of CRB), translation {:.3} mm ({:.3}); cost at truth < at estimate in {n_truth_lower} trials, lower minimum from the truth in {n_better}",
            m(dg[0]), m(dg[0]) / br, m(dg[1]), m(dg[1]) / bt
        );
        println!(
            "diag: oracle points + true weights: rotation {:.4} deg, CRB {:.4} (ratio {:.3}); translation {:.3} mm, CRB {:.3} (ratio {:.3})",
            m(dg[2]), m(dg[4]), m(dg[2]) / m(dg[4]), m(dg[3]), m(dg[5]), m(dg[3]) / m(dg[5])
        );
    }
    let ones = vec![1.0; ner.len()];
    let (nr, nrlo, nrhi) = ratio_ci(&ner, &ones);
    let (nt, ntlo, nthi) = ratio_ci(&net, &ones);
    println!(
        "normalised (sqrt(mean e' C_crb^-1 e / 3), 1 = efficient): rotation {nr:.3} (95 % CI {nrlo:.3}-{nrhi:.3}), translation {nt:.3} (95 % CI {ntlo:.3}-{nthi:.3})",
    );
    let _ = nees;
    let _: Option<LrfTruth> = None;
    if let Some(o) = &a.output {
        let j = serde_json::json!({"views": a.views, "trials": rows, "rms_rot_deg": rr, "crb_rot_deg": br, "rms_trans_mm": rt, "crb_trans_mm": bt, "ratio_rot_ci95": [rlo, rhi], "ratio_trans_ci95": [tlo, thi]});
        write_atomic(o, serde_json::to_string_pretty(&j)?.as_bytes())?;
    }
    Ok(())
}
