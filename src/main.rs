//! The `genu` command line: thin wrappers over the library crates (the
//! runs themselves in genu-pipeline).
//!
//! Exit codes: 0 done; 1 an error (its message on stderr, without a
//! backtrace: errors here are the user's input, not the program's); 2 a
//! command line clap cannot parse; 3 done, but a trial has no valid frame.

use std::process::ExitCode;

use anyhow::Result;
use clap::{Parser, Subcommand};
use genu_pipeline::log::{set_verbosity, Verbosity};
use genu_pipeline::Outcome;

#[path = "cmd/analyze.rs"]
mod cmd_analyze;
#[path = "cmd/fdk.rs"]
mod cmd_fdk;
#[path = "cmd/import_osim.rs"]
mod cmd_import_osim;
#[path = "cmd/info.rs"]
mod cmd_info;
#[path = "cmd/mechanism.rs"]
mod cmd_mechanism;
#[path = "cmd/mko.rs"]
mod cmd_mko;
#[path = "cmd/passive_flexion.rs"]
mod cmd_passive_flexion;
#[path = "cmd/recruit.rs"]
mod cmd_recruit;
#[path = "cmd/report.rs"]
mod cmd_report;
#[path = "cmd/run_all.rs"]
mod cmd_run_all;
#[path = "cmd/scale.rs"]
mod cmd_scale;
#[path = "cmd/sensitivity.rs"]
mod cmd_sensitivity;
#[path = "cmd/synth.rs"]
mod cmd_synth;
#[path = "cmd/validate.rs"]
mod cmd_validate;
#[path = "cmd/validate_jam.rs"]
mod cmd_validate_jam;

#[derive(Parser)]
#[command(
    name = "genu",
    version,
    about = "Knee musculoskeletal inverse dynamics: MKO, FDK, recruitment, evaluation"
)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
    /// Print nothing on stdout and no progress bar; errors and the summary
    /// of flagged frames still go to stderr.
    #[arg(short, long, global = true, conflicts_with = "verbose")]
    quiet: bool,
    /// Also list every flagged frame with its reason.
    #[arg(short, long, global = true)]
    verbose: bool,
}

#[derive(Subcommand)]
enum Command {
    // Subcommands are added here, one variant per command, each handled in src/cmd/<name>.rs.
    /// Convert an OpenSim 4 model (.osim) to the project's model folder.
    ImportOsim(cmd_import_osim::Args),
    /// Print what a model holds (bodies, coordinates, muscles, ligaments, contact meshes, markers).
    Info(cmd_info::Args),
    /// The main job: every trial folder through the pipeline into results/ (the default without a command).
    RunAll(cmd_run_all::Args),
    /// Body poses, marker positions, muscle and ligament lengths and moment arms along a coordinate file.
    Analyze(cmd_analyze::Args),
    /// Multibody kinematics optimisation of a trial folder (trial.toml): coordinates, marker errors, derivatives.
    Mko(cmd_mko::Args),
    /// The virtual lab: synthetic trials with known truth (`genu synth lunge --out DIR`).
    Synth(cmd_synth::Args),
    /// The classic knee mechanisms (docs/method.md section 10): four-bar, spatial, six-dof.
    Mechanism(cmd_mechanism::Args),
    /// Passive knee flexion (cadaver protocol): knee-only equilibrium per degree, ligament and contact forces, coupling curves.
    PassiveFlexion(cmd_passive_flexion::Args),
    /// Inverse dynamics and cubic muscle recruitment per frame, revolute knee (MKO results or --coordinates with --loads).
    Recruit(cmd_recruit::Args),
    /// Rebuild results/report.html from existing results without recomputing.
    Report(cmd_report::Args),
    /// FDK (the 11-DOF knee in equilibrium with recruitment inside) from the MKO results in TRIAL_DIR/mko.
    Fdk(cmd_fdk::Args),
    /// A trial folder end to end: standing calibration, MKO, FDK with recruitment inside.
    Run(cmd_fdk::Args),
    /// Validation cases against measurements (`genu validate dynamic-mri`).
    Validate(cmd_validate::Args),
    /// Global sensitivity of a trial's FDK outputs to uncertain parameters (Sobol indices or PRCC, bands), in shards (`--shard K/N`, then `genu sensitivity merge`).
    Sensitivity(cmd_sensitivity::Args),
    /// Scale a model to a subject's standing trial (as OpenSim's ScaleTool), into a new model folder.
    Scale(cmd_scale::Args),
}

/// Exit code of a run that finished with a trial without a valid frame.
const NO_VALID_FRAME: u8 = 3;

fn main() -> ExitCode {
    let cli = Cli::parse();
    set_verbosity(match (cli.quiet, cli.verbose) {
        (true, _) => Verbosity::Quiet,
        (_, true) => Verbosity::Verbose,
        _ => Verbosity::Normal,
    });
    // Without a command, the main job runs with its default arguments.
    let command = cli.command.unwrap_or_else(|| {
        Cli::parse_from(["genu", "run-all"])
            .command
            .expect("run-all parses")
    });
    match dispatch(command) {
        Ok(outcome) if outcome.success() => ExitCode::SUCCESS,
        Ok(outcome) => {
            eprintln!(
                "Error: no valid frame in {} of {} trials: {}",
                outcome.without_valid_frame.len(),
                outcome.trials,
                outcome.without_valid_frame.join(", ")
            );
            ExitCode::from(NO_VALID_FRAME)
        }
        Err(err) => {
            // The chain of causes, never a backtrace (even with RUST_BACKTRACE set).
            eprintln!("Error: {}", message(&err));
            ExitCode::FAILURE
        }
    }
}

/// An error and its causes, each cause left out when an earlier message
/// already quotes it (many library errors repeat their source).
fn message(err: &anyhow::Error) -> String {
    let mut text = String::new();
    for cause in err.chain().map(|c| c.to_string()) {
        if text.contains(&cause) {
            continue;
        }
        if !text.is_empty() {
            text.push_str(": ");
        }
        text.push_str(&cause);
    }
    text
}

/// Runs a command; commands that run no trial have nothing to report but errors.
fn dispatch(command: Command) -> Result<Outcome> {
    let none = |r: Result<()>| r.map(|()| Outcome::default());
    match command {
        Command::ImportOsim(args) => none(cmd_import_osim::run(args)),
        Command::Info(args) => none(cmd_info::run(args)),
        Command::RunAll(args) => cmd_run_all::run(args),
        Command::Analyze(args) => none(cmd_analyze::run(args)),
        Command::Mechanism(args) => none(cmd_mechanism::run(args)),
        Command::PassiveFlexion(args) => none(cmd_passive_flexion::run(args)),
        Command::Recruit(args) => cmd_recruit::run(args),
        Command::Report(args) => none(cmd_report::run(args)),
        Command::Fdk(args) => cmd_fdk::run_fdk(args),
        Command::Run(args) => cmd_fdk::run(args),
        Command::Validate(args) => none(cmd_validate::run(args)),
        Command::Mko(args) => none(cmd_mko::run(args)),
        Command::Synth(args) => none(cmd_synth::run(args)),
        Command::Scale(args) => none(cmd_scale::run(args)),
        Command::Sensitivity(args) => none(cmd_sensitivity::run(args)),
    }
}
