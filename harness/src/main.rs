//! `debrisflow`: the command-line harness.

use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(
    name = "debrisflow",
    version,
    about = "Stony debris flows: non-Newtonian mud with DEM boulders"
)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Subcommand)]
enum Command {
    /// Kernel version, features, scalar backends and state sizes.
    Info,
}

fn main() {
    let cli = Cli::parse();
    match cli.command.unwrap_or(Command::Info) {
        Command::Info => print!("{}", debrisflow::info::kernel_info()),
    }
}
