//! The `genu` command line: thin wrappers over the library crates.

use anyhow::Result;
use clap::{Parser, Subcommand};

#[path = "cmd/mechanism.rs"]
mod cmd_mechanism;

#[derive(Parser)]
#[command(name = "genu", version, about = "Knee musculoskeletal inverse dynamics: MKO, FDK, recruitment, evaluation")]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Subcommand)]
enum Command {
    // Subcommands are added here, one variant per command, each handled in src/cmd/<name>.rs.
    /// The classic knee mechanisms (METHOD section 10): four-bar, spatial, six-dof.
    Mechanism(cmd_mechanism::Args),
}

fn main() -> Result<()> {
    let cli = Cli::parse();
    match cli.command {
        None => {
            println!("genu: no command given; see `genu --help`");
            Ok(())
        }
        Some(Command::Mechanism(args)) => cmd_mechanism::run(args),
        #[allow(unreachable_patterns)]
        Some(_) => Ok(()),
    }
}
