//! `lrfcal demo`: the embedded default. Simulates the paper's Table-2 rig, calibrates it and prints
//! estimate vs truth with the errors of eq. 36 and the Cramer-Rao bound.

use anyhow::{Context, Result};
use lrfcal::metrics::truth_errors;
use lrfcal::sim::{Noise, Rig};
use lrfcal::Options;
use std::path::PathBuf;

/// Arguments of `lrfcal demo`.
#[derive(clap::Args)]
pub struct Args {
    #[arg(long, default_value_t = 12)]
    pub views: usize,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Keep the simulated data and the result in this folder.
    #[arg(short, long)]
    pub output: Option<PathBuf>,
}

pub fn run(a: Args) -> Result<()> {
    let rig = Rig::table2();
    let noise = Noise::new(0.5, 0.5, 1.0);
    let (obs, truth) = rig.simulate(a.views.max(3), noise, a.seed, false).context("simulation failed")?;
    println!(
        "lrfcal demo: paper Table-2 rig, {} views, noise {} px corners / {} px spot / {} mm range, seed {}\n",
        obs.views.len(),
        noise.corner_px,
        noise.spot_px,
        noise.range_mm,
        a.seed
    );
    let opts = Options::default();
    let t0 = std::time::Instant::now();
    let cal = lrfcal::calibrate(&obs, &opts)?;
    let dt = t0.elapsed();
    print!("{}", cal.summary());
    let (crb, _) = lrfcal::calib::cramer_rao(&obs, &truth, &noise, &opts).context("bound")?;
    let cam = cal.camera();
    let beam = cal.beam().context("no beam")?;
    let e = truth_errors(&cam, &beam, &truth.camera, &truth.beam);
    let k = &truth.camera.intrinsics;
    println!("\nestimate vs truth (calibrated in {:.1} ms)", dt.as_secs_f64() * 1e3);
    println!("  {:<10} {:>12} {:>12} {:>10} {:>12}", "param", "estimate", "truth", "error", "CRB std");
    let row = |n: &str, est: f64, tru: f64, b: f64| println!("  {n:<10} {est:12.4} {tru:12.4} {:10.4} {b:12.4}", est - tru);
    row("fu", cam.intrinsics.fu, k.fu, crb.fx);
    row("fv", cam.intrinsics.fv, k.fv, crb.fy);
    row("u0", cam.intrinsics.u0, k.u0, crb.cx);
    row("v0", cam.intrinsics.v0, k.v0, crb.cy);
    for i in 0..3 {
        row(&format!("O[{i}] mm"), beam.origin[i], truth.beam.origin[i], crb.origin_mm[i]);
    }
    println!(
        "  eq. 36: E_fu {:.3}%  E_fv {:.3}%  E_u0 {:.3}%  E_v0 {:.3}%  E_t {:.3} mm  E_R {:.4} deg (CRB dir {:.4} deg)",
        e.e_fu, e.e_fv, e.e_u0, e.e_v0, e.e_t, e.e_r, crb.direction_deg
    );
    if let Some(dir) = &a.output {
        crate::fsutil::write_atomic(&dir.join("observations.json"), serde_json::to_string_pretty(&obs)?.as_bytes())?;
        crate::fsutil::write_atomic(&dir.join("truth.json"), serde_json::to_string_pretty(&truth)?.as_bytes())?;
        crate::fsutil::write_atomic(&dir.join("result.json"), serde_json::to_string_pretty(&cal)?.as_bytes())?;
        println!("kept data and result in {}", dir.display());
    }
    Ok(())
}
