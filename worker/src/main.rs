//! `vbi-worker`: joins a vbi-server and runs its batches (the default command), runs the
//! physics and the sensitivity engine locally without a server, or submits and follows studies
//! on a server as a client (`submit`, `status`, `results`, `export`, `cancel`, `list`).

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

use clap::parser::ValueSource;
use clap::{Args, CommandFactory, FromArgMatches, Parser, Subcommand};
use std::process::ExitCode;

/// Command line of `vbi-worker`.
#[derive(Debug, Parser)]
#[command(
    name = "vbi-worker",
    version,
    about = "Runs vbi simulations: pulls batches from a vbi-server, or runs studies, single \
             simulations and analyses locally."
)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
    /// Without a subcommand, `vbi-worker` joins a server (same flags as `vbi-worker run`).
    #[command(flatten)]
    run: run::Args,
    /// The server and its token, for `run` and the client commands (global flags).
    #[command(flatten)]
    remote: connection::Endpoint,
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

/// The command line parsed from `args`; the flags of the default command (`run`'s) are refused
/// before a subcommand, which would ignore them, while the global server flags go anywhere.
fn parse_from<I, T>(args: I) -> Result<Cli, clap::Error>
where
    I: IntoIterator<Item = T>,
    T: Into<std::ffi::OsString> + Clone,
{
    let mut command = Cli::command();
    let matches = command.try_get_matches_from_mut(args)?;
    if let Some((name, _)) = matches.subcommand() {
        let run_flags = run::Args::augment_args(clap::Command::new("run"));
        let given = run_flags
            .get_arguments()
            .find(|a| matches.value_source(a.get_id().as_str()) == Some(ValueSource::CommandLine))
            .and_then(|a| a.get_long().map(str::to_string));
        if let Some(long) = given {
            return Err(command.error(
                clap::error::ErrorKind::ArgumentConflict,
                format!("--{long} is a flag of `vbi-worker run`: it cannot come before `{name}`"),
            ));
        }
    }
    Cli::from_arg_matches(&matches)
}

fn main() -> ExitCode {
    let cli = parse_from(std::env::args_os()).unwrap_or_else(|e| e.exit());
    let result = match cli.command {
        Some(Command::Run(args)) => run::execute(args, &cli.remote),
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
        Some(Command::Client(command)) => client::execute(command, &cli.remote),
        None => run::execute(cli.run, &cli.remote),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(err) => {
            eprintln!("error: {err:#}");
            ExitCode::FAILURE
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_server_flags_go_before_or_after_a_subcommand() {
        for args in [
            &["vbi-worker", "--server", "http://h:1", "list"][..],
            &["vbi-worker", "list", "--server", "http://h:1"][..],
        ] {
            let cli = parse_from(args).unwrap();
            assert!(matches!(
                cli.command,
                Some(Command::Client(client::Command::List))
            ));
            assert_eq!(cli.remote.server, "http://h:1");
        }
        let cli = parse_from(["vbi-worker", "--token", "t", "status", "x"]).unwrap();
        assert_eq!(cli.remote.token.as_deref(), Some("t"));
        let cli = parse_from(["vbi-worker", "--server", "http://h:2", "--threads", "3"]).unwrap();
        assert!(cli.command.is_none());
        assert_eq!(
            (cli.remote.server.as_str(), cli.run.threads),
            ("http://h:2", Some(3))
        );
    }

    #[test]
    fn a_flag_of_run_before_another_subcommand_is_refused_by_name() {
        let e = parse_from(["vbi-worker", "--threads", "2", "list"]).unwrap_err();
        assert!(
            e.to_string()
                .contains("--threads is a flag of `vbi-worker run`"),
            "{e}"
        );
    }
}
