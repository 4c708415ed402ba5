//! `lrfcal demo`: the embedded default. Renders the paper's Table-2 rig as images into a temporary
//! folder, runs the whole image pipeline (detect corners and laser spots, calibrate) and prints
//! estimate vs truth with the errors of eq. 36 and the Cramer-Rao bound. `--points` skips the
//! images (point-level simulation, 0.5 px noise).

use anyhow::{Context, Result};
use lrfcal::metrics::truth_errors;
use lrfcal::sim::render::{render_dataset, DatasetOptions, RenderOptions};
use lrfcal::sim::{Noise, Rig, Truth};
use lrfcal::{Observations, Options};
use std::path::PathBuf;

/// Arguments of `lrfcal demo`.
#[derive(clap::Args)]
pub struct Args {
    #[arg(long, default_value_t = 12)]
    pub views: usize,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Point-level simulation (0.5 px corner and spot noise) instead of rendered images.
    #[arg(long)]
    pub points: bool,
    /// Keep the dataset, the observations, the result and the report in this folder.
    #[arg(short, long)]
    pub output: Option<PathBuf>,
}

/// A temporary folder removed on drop (unless kept).
struct Scratch(PathBuf, bool);

impl Drop for Scratch {
    fn drop(&mut self) {
        if !self.1 {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }
}

pub fn run(a: Args) -> Result<()> {
    if a.views < 3 || a.views > 200 {
        anyhow::bail!("--views {} must be between 3 and 200", a.views);
    }
    let rig = Rig::table2();
    let t0 = std::time::Instant::now();
    let (obs, truth, noise, scratch) = if a.points {
        let noise = Noise::new(0.5, 0.5, 1.0);
        let (obs, truth) = rig
            .simulate(a.views, noise, a.seed, false)
            .context("simulation failed")?;
        println!(
            "lrfcal demo (points): paper Table-2 rig, {} views, noise 0.5 px corners / 0.5 px spot / 1 mm range, seed {}\n",
            a.views, a.seed
        );
        (obs, truth, Some(noise), None)
    } else {
        let (dir, keep) = match &a.output {
            Some(d) => (d.clone(), true),
            None => (
                std::env::temp_dir().join(format!("lrfcal-demo-{}", std::process::id())),
                false,
            ),
        };
        let scratch = Scratch(dir.clone(), keep);
        println!(
            "lrfcal demo: rendering the paper's Table-2 rig ({} views of a 10x7-corner board, 1024x768, blur 0.6 px, noise 2 levels, red laser spot, 1 mm range noise) into {}",
            a.views,
            dir.display()
        );
        let opts = DatasetOptions {
            render: RenderOptions::default(),
            range_noise_mm: 1.0,
        };
        let truth =
            render_dataset(&rig, a.views, &opts, a.seed, &dir).context("rendering failed")?;
        let t1 = std::time::Instant::now();
        let obs = detect_all(&dir)?;
        println!(
            "rendered in {:.2} s, detected in {:.2} s\n",
            (t1 - t0).as_secs_f64(),
            t1.elapsed().as_secs_f64()
        );
        (obs, truth, None, Some(scratch))
    };
    let opts = Options::default();
    let t2 = std::time::Instant::now();
    let cal = lrfcal::calibrate(&obs, &opts)?;
    let dt = t2.elapsed();
    print!("{}", cal.summary());
    // the bound at the true parameters, with the noise levels of this data (estimated from the
    // residuals for images: the detector's own noise)
    let noise = noise.unwrap_or(Noise::new(
        cal.metrics.sigma_corner_px,
        cal.metrics.sigma_spot_px,
        1.0,
    ));
    print_vs_truth(&cal, &obs, &truth, &noise, &opts, dt)?;
    if let Some(dir) = &a.output {
        let w = |name: &str, bytes: &[u8]| crate::fsutil::write_atomic(&dir.join(name), bytes);
        w(
            "observations.json",
            serde_json::to_string_pretty(&obs)?.as_bytes(),
        )?;
        w(
            "truth.json",
            serde_json::to_string_pretty(&truth)?.as_bytes(),
        )?;
        w(
            "result.json",
            serde_json::to_string_pretty(&cal)?.as_bytes(),
        )?;
        w(
            "report.html",
            lrfcal::report::render_html(&cal, Some(&obs)).as_bytes(),
        )?;
        println!(
            "kept the dataset, observations.json, result.json and report.html in {}",
            dir.display()
        );
    }
    drop(scratch);
    println!("total {:.2} s", t0.elapsed().as_secs_f64());
    Ok(())
}

/// Detect every view, keeping views without a board (so they line up with the truth).
fn detect_all(dir: &std::path::Path) -> Result<Observations> {
    use lrfcal::detect::{detect_dataset, DetectOptions, LaserMode};
    let ds =
        lrfcal::io::Dataset::open(dir).with_context(|| format!("cannot open {}", dir.display()))?;
    let opts = DetectOptions {
        laser: LaserMode::Auto,
        retry: true,
        overlay_dir: None,
        ..Default::default()
    };
    let (obs, warnings) = detect_dataset(&ds, &opts, |_| {});
    // The demo's spot is as bright as a real one, so it clips on white squares: that is
    // expected here and said once below, not warned about (any other warning is printed).
    let (clipped, others): (Vec<_>, Vec<_>) = warnings
        .into_iter()
        .partition(|w| w.kind == lrfcal::error::WarningKind::SpotSaturated);
    crate::ui::print_warnings(&others);
    let boards = obs.views.iter().filter(|v| v.n_corners() > 0).count();
    let spots = obs.views.iter().filter(|v| v.laser_px.is_some()).count();
    println!(
        "detected the board in {boards} of {} images and the laser spot in {spots}",
        obs.views.len()
    );
    if !clipped.is_empty() {
        println!(
            "(expected: the spot clips on white squares in {} views; its clipped pixels are fitted as censored observations)",
            clipped.len()
        );
    }
    Ok(obs)
}

fn print_vs_truth(
    cal: &lrfcal::Calibration,
    obs: &Observations,
    truth: &Truth,
    noise: &Noise,
    opts: &Options,
    dt: std::time::Duration,
) -> Result<()> {
    let (crb, _) = lrfcal::calib::cramer_rao(obs, truth, noise, opts).context("bound")?;
    let cam = cal.camera();
    let beam = cal.beam().context("no beam was calibrated")?;
    let e = truth_errors(&cam, &beam, &truth.camera, &truth.beam);
    let k = &truth.camera.intrinsics;
    println!(
        "\nestimate vs truth (calibration took {:.1} ms)",
        dt.as_secs_f64() * 1e3
    );
    println!(
        "  {:<10} {:>12} {:>12} {:>10} {:>12}",
        "param", "estimate", "truth", "error", "CRB std"
    );
    let row = |n: &str, est: f64, tru: f64, b: f64| {
        println!(
            "  {n:<10} {est:12.4} {tru:12.4} {:10.4} {b:12.4}",
            est - tru
        )
    };
    row("fu", cam.intrinsics.fu, k.fu, crb.fx);
    row("fv", cam.intrinsics.fv, k.fv, crb.fy);
    row("u0", cam.intrinsics.u0, k.u0, crb.cx);
    row("v0", cam.intrinsics.v0, k.v0, crb.cy);
    for i in 0..3 {
        row(
            &format!("O[{i}] mm"),
            beam.origin[i],
            truth.beam.origin[i],
            crb.origin_mm[i],
        );
    }
    println!(
        "  eq. 36: E_fu {:.4}%  E_fv {:.4}%  E_u0 {:.4}%  E_v0 {:.4}%  E_t {:.3} mm  E_R {:.4} deg (CRB of the direction {:.4} deg)",
        e.e_fu, e.e_fv, e.e_u0, e.e_v0, e.e_t, e.e_r, crb.direction_deg
    );
    println!(
        "  (bound at the noise levels of this data: corners {:.4} px, spot {:.4} px, range {} mm)",
        noise.corner_px, noise.spot_px, noise.range_mm
    );
    Ok(())
}
