//! `lrfcal export` (not implemented yet).

/// Arguments of `lrfcal export`.
#[derive(clap::Args)]
pub struct Args {}

pub fn run(_a: Args) -> anyhow::Result<()> {
    anyhow::bail!("'lrfcal export' is not implemented in this build")
}
