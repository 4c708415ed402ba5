//! `lrfcal lrf` (not implemented yet).

/// Arguments of `lrfcal lrf`.
#[derive(clap::Args)]
pub struct Args {}

pub fn run(_a: Args) -> anyhow::Result<()> {
    anyhow::bail!("'lrfcal lrf' is not implemented in this build")
}
