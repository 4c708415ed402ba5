//! `lrfcal report` (not implemented yet).

/// Arguments of `lrfcal report`.
#[derive(clap::Args)]
pub struct Args {}

pub fn run(_a: Args) -> anyhow::Result<()> {
    anyhow::bail!("'lrfcal report' is not implemented in this build")
}
