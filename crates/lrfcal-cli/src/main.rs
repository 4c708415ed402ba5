mod detect_cmd;
use clap::{Parser, Subcommand};
#[derive(Parser)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}
#[derive(Subcommand)]
enum Cmd {
    Detect(detect_cmd::DetectArgs),
    Render(detect_cmd::RenderArgs),
}
fn main() -> anyhow::Result<()> {
    match Cli::parse().cmd {
        Cmd::Detect(a) => detect_cmd::run(a),
        Cmd::Render(a) => detect_cmd::run_render(a),
    }
}
