//! The `genu` command line: thin wrappers over the library crates.

use anyhow::Result;
use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(name = "genu", version, about = "Knee musculoskeletal inverse dynamics: MKO, FDK, recruitment, evaluation")]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Subcommand)]
enum Command {
    // Subcommands are added here, one variant per command, each handled in src/cmd/<name>.rs.
}

fn main() -> Result<()> {
    let cli = Cli::parse();
    match cli.command {
        None => {
            println!("genu: no command given; see `genu --help`");
            Ok(())
        }
        #[allow(unreachable_patterns)]
        Some(_) => Ok(()),
    }
}
