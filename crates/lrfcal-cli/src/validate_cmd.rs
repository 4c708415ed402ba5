//! `lrfcal validate` (not implemented yet).

/// Arguments of `lrfcal validate`.
#[derive(clap::Args)]
pub struct Args {}

pub fn run(_a: Args) -> anyhow::Result<()> {
    anyhow::bail!("'lrfcal validate' is not implemented in this build")
}
