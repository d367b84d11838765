//! `vbi-server`: see `vbi-server --help`.

use clap::Parser;
use std::io::IsTerminal;
use std::process::ExitCode;
use vbi_server::config::{Command, Config, LogFormat};
use vbi_server::{shutdown_signal, Application};

fn main() -> ExitCode {
    let config = Config::parse();
    if let Some(Command::Backup { path }) = &config.command {
        return match vbi_server::backup::backup(&config.database, path) {
            Ok(()) => {
                println!(
                    "backed up {} to {}",
                    config.database.display(),
                    path.display()
                );
                ExitCode::SUCCESS
            }
            Err(e) => {
                eprintln!("error: {e:#}");
                ExitCode::FAILURE
            }
        };
    }
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info"));
    // Colours only for a person at a terminal: a file or a collector gets plain lines.
    let logs = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_ansi(std::io::stderr().is_terminal())
        .with_writer(std::io::stderr);
    match config.log_format {
        LogFormat::Text => logs.init(),
        LogFormat::Json => logs.json().init(),
    }
    let runtime = match tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
    {
        Ok(rt) => rt,
        Err(e) => {
            eprintln!("error: starting the async runtime: {e}");
            return ExitCode::FAILURE;
        }
    };
    let listen = config.listen;
    let served = runtime.block_on(async {
        let app = Application::build(config).await?;
        // Scripts and the end-to-end tests read the bound address from this line.
        println!("listening on http://{}", app.address());
        app.run_until(shutdown_signal()).await
    });
    match served {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) if in_use(&e) => {
            eprintln!(
                "error: address {listen} is already in use ({e:#}): stop the other server or \
                 pass --listen"
            );
            ExitCode::FAILURE
        }
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

/// Whether `error` is a listen address taken by another process.
fn in_use(error: &anyhow::Error) -> bool {
    error.chain().any(|cause| {
        cause
            .downcast_ref::<std::io::Error>()
            .is_some_and(|e| e.kind() == std::io::ErrorKind::AddrInUse)
    })
}
