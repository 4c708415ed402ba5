//! `lrfcal report`: self-contained HTML report of a result file ([`lrfcal::report::render_html`]).

use crate::fsutil::{read_json, write_atomic};
use anyhow::Result;
use std::path::PathBuf;

/// Arguments of `lrfcal report`.
#[derive(clap::Args)]
pub struct Args {
    /// Result file of `lrfcal calibrate`.
    pub result: PathBuf,
    /// Output HTML file.
    #[arg(short, long, default_value = "report.html")]
    pub output: PathBuf,
    /// The observation file the result came from (adds rejected views' corners to the coverage).
    #[arg(long)]
    pub obs: Option<PathBuf>,
}

pub fn run(a: Args) -> Result<()> {
    let cal = crate::project_cmd::load_result(&a.result)?;
    let obs: Option<lrfcal::Observations> = match &a.obs {
        Some(p) => Some(read_json(p, "observation")?),
        None => None,
    };
    if let Some(o) = &obs {
        if o.image_size != cal.camera.image_size {
            anyhow::bail!(
                "observations are {}x{} but the result is for {}x{}: not the same data",
                o.image_size[0],
                o.image_size[1],
                cal.camera.image_size[0],
                cal.camera.image_size[1]
            );
        }
    }
    let html = lrfcal::report::render_html(&cal, obs.as_ref());
    write_atomic(&a.output, html.as_bytes())?;
    eprintln!("report written to {}", a.output.display());
    Ok(())
}
