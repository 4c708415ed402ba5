//! `lrfcal study` (not implemented yet).

/// Arguments of `lrfcal study`.
#[derive(clap::Args)]
pub struct Args {}

pub fn run(_a: Args) -> anyhow::Result<()> {
    anyhow::bail!("'lrfcal study' is not implemented in this build")
}
