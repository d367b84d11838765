//! `spawn_app`: the whole application in this process, on a random loopback port with a fresh
//! temporary database, for tests of the HTTP behaviour that need no separate process.

use clap::Parser;
use std::sync::mpsc;
use std::thread::JoinHandle;
use std::time::Duration;
use vbi_server::config::Config;
use vbi_server::Application;
use vbi_tests::Api;

/// A running in-process server; stopped (and every background task joined) when dropped.
pub struct TestApp {
    /// `http://127.0.0.1:PORT`.
    pub url: String,
    shutdown: Option<tokio::sync::oneshot::Sender<()>>,
    server: Option<JoinHandle<anyhow::Result<()>>>,
    _dir: tempfile::TempDir,
}

/// Starts the application as `vbi-server ARGS` would, on `127.0.0.1:0` with a fresh database
/// and no embedded workers unless `args` has `--local-workers`.
pub fn spawn_app(args: &[&str]) -> TestApp {
    let dir = tempfile::tempdir().expect("temporary directory");
    let database = dir.path().join("vbi.sqlite");
    let mut argv = vec!["vbi-server", "--listen", "127.0.0.1:0"];
    if !args.contains(&"--local-workers") {
        argv.extend(["--local-workers", "0"]);
    }
    argv.extend(["--database", database.to_str().expect("UTF-8 path")]);
    argv.extend(args);
    let config = Config::try_parse_from(argv).expect("valid flags");
    let (port_tx, port_rx) = mpsc::channel();
    let (shutdown, stop) = tokio::sync::oneshot::channel::<()>();
    let server = std::thread::spawn(move || {
        let runtime = tokio::runtime::Runtime::new()?;
        runtime.block_on(async move {
            let app = Application::build(config).await?;
            let _ = port_tx.send(app.port());
            app.run_until(async {
                let _ = stop.await;
            })
            .await
        })
    });
    let port = port_rx
        .recv_timeout(Duration::from_secs(30))
        .expect("the application did not start");
    TestApp {
        url: format!("http://127.0.0.1:{port}"),
        shutdown: Some(shutdown),
        server: Some(server),
        _dir: dir,
    }
}

impl TestApp {
    /// Shuts the application down and returns how `run_until` ended.
    pub fn stop(mut self) -> anyhow::Result<()> {
        self.shut_down()
    }

    fn shut_down(&mut self) -> anyhow::Result<()> {
        if let Some(tx) = self.shutdown.take() {
            let _ = tx.send(());
        }
        match self.server.take() {
            Some(thread) => thread.join().expect("the server thread panicked"),
            None => Ok(()),
        }
    }
}

impl Api for TestApp {
    fn url(&self) -> &str {
        &self.url
    }
}

impl Drop for TestApp {
    fn drop(&mut self) {
        let _ = self.shut_down();
    }
}
