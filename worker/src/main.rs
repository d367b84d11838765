//! `vbi-worker`: joins a vbi-server and runs its batches (the default command), runs the
//! physics and the sensitivity engine locally without a server, or submits and follows studies
//! on a server as a client (`submit`, `status`, `results`, `cancel`, `list`).

mod analyze;
mod check;
mod client;
mod connection;
mod eigen;
mod format;
mod plan;
mod run;
mod simulate;
mod study;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

/// Command line of `vbi-worker`.
#[derive(Debug, Parser)]
#[command(
    name = "vbi-worker",
    version,
    about = "Runs vbi simulations: pulls batches from a vbi-server, or runs studies, single \
             simulations and analyses locally.",
    args_conflicts_with_subcommands = true
)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
    /// Without a subcommand, `vbi-worker` joins a server (same flags as `vbi-worker run`).
    #[command(flatten)]
    run: run::Args,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Pull batches from a vbi-server and run them (the default).
    Run(run::Args),
    /// Run one simulation described by a scenario file and print its summary as JSON.
    Simulate(simulate::Args),
    /// Print the eigenfrequencies and modes of a scenario's vehicle and bridge as JSON.
    Eigen(eigen::Args),
    /// Run a whole study (sensitivity or speed sweep) on this machine and print its results as
    /// JSON.
    Study(study::Args),
    /// Compute Sobol' indices from outputs in SALib's layout.
    Analyze(analyze::Args),
    /// Check that a scenario's or a study's outputs converge in modes, time step and harmonics.
    Check(check::Args),
    /// Recommend base rows and phase sets for a run budget or a target half-width.
    Plan(plan::Args),
    #[command(flatten)]
    Client(client::Command),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Some(Command::Run(args)) => run::execute(args),
        Some(Command::Simulate(args)) => simulate::execute(args),
        Some(Command::Eigen(args)) => eigen::execute(args),
        Some(Command::Study(args)) => study::execute(args),
        Some(Command::Analyze(args)) => analyze::execute(args),
        Some(Command::Check(args)) => match check::execute(args) {
            Ok(true) => Ok(()),
            Ok(false) => return ExitCode::from(2),
            Err(e) => Err(e),
        },
        Some(Command::Plan(args)) => plan::execute(args),
        Some(Command::Client(command)) => client::execute(command),
        None => run::execute(cli.run),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(err) => {
            eprintln!("error: {err:#}");
            ExitCode::FAILURE
        }
    }
}
