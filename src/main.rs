//! `ptc-brake`: the command line over the engine (and, with `serve`, the service).
#![forbid(unsafe_code)]

use clap::{Parser, Subcommand};
use ptc_brake::api::PredictRequest;
use ptc_brake::engine::{predict, Budget};
use ptc_brake::service::routes::openapi::openapi_pretty_json;
use ptc_brake::service::{startup, telemetry, Application, Settings};
use std::io::{Read, Write};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(name = "ptc-brake", version, about = "Freight-train braking-distance prediction")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Read one PredictRequest (JSON; `-` for stdin) and print the Prediction.
    Predict {
        /// Request file, or `-` for standard input.
        file: String,
    },
    /// Run the HTTP service.
    Serve {
        /// Configuration file (TOML) overriding the embedded defaults.
        #[arg(long)]
        config: Option<PathBuf>,
        /// Listen address, overriding `server.bind` (default 127.0.0.1:8080).
        #[arg(long)]
        bind: Option<String>,
    },
    /// Print the OpenAPI document of the service.
    Openapi,
    /// Run the dissertation's studies.
    Study {
        #[command(subcommand)]
        which: Study,
    },
}

#[derive(Subcommand)]
enum Study {
    /// Chapter-4 and chapter-5 cases of the seed validation file, computed beside reported, and
    /// a comparison of controls: CSV, Markdown and SVG.
    Seed {
        /// Output directory for CSV and SVG files.
        #[arg(long, default_value = "study-out")]
        out: PathBuf,
        /// The cases file (default: the embedded copy of tests/data/seed-cases.json).
        #[arg(long)]
        cases: Option<PathBuf>,
    },
    /// The automatic air brake on a 100-car train: emergency, full service, ECP and distributed
    /// power compared (summary and figures).
    Airbrake {
        /// Output directory for CSV, Markdown and SVG files.
        #[arg(long, default_value = "study-out")]
        out: PathBuf,
    },
    /// What a PTC enforcement asks of a 50-car air-braked train: the stop-location distribution
    /// with its quantiles, the braking curve to a target with its warning and enforcement points.
    Ptc {
        /// Output directory for Markdown and SVG files.
        #[arg(long, default_value = "study-out")]
        out: PathBuf,
    },
    /// The N/S_T calibration of chapter 5.3.2 by ramping torque to slip: table and Figures 5.5–5.9.
    Calibrate {
        /// Output directory for CSV and SVG files.
        #[arg(long, default_value = "study-out")]
        out: PathBuf,
    },
}

fn read_input(file: &str) -> Result<String, String> {
    if file == "-" {
        let mut s = String::new();
        std::io::stdin().read_to_string(&mut s).map_err(|e| format!("reading stdin: {e}"))?;
        Ok(s)
    } else {
        std::fs::read_to_string(file).map_err(|e| format!("reading {file}: {e}"))
    }
}

/// Writes to standard output. A reader that went away (`ptc-brake openapi | head`) ends the
/// program quietly, as other command-line tools do, instead of `println!`'s panic.
fn write_stdout(text: &str) -> ExitCode {
    let mut out = std::io::stdout().lock();
    match out.write_all(text.as_bytes()).and_then(|()| out.flush()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: writing standard output: {e}");
            ExitCode::FAILURE
        }
    }
}

fn run_predict(file: &str) -> ExitCode {
    let text = match read_input(file) {
        Ok(t) => t,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(2);
        }
    };
    let req = match PredictRequest::from_json(&text) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("error: malformed request: {e}");
            return ExitCode::from(2);
        }
    };
    let scenario = match req.into_scenario() {
        Ok(s) => s,
        Err(e) => {
            eprintln!("error: invalid request: {e}");
            return ExitCode::from(2);
        }
    };
    match predict(&scenario, &Budget::unlimited()) {
        Ok(p) => match serde_json::to_string_pretty(&p) {
            Ok(s) => write_stdout(&format!("{s}\n")),
            Err(e) => {
                eprintln!("error: {e}");
                ExitCode::FAILURE
            }
        },
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}

fn run_serve(config: Option<PathBuf>, bind: Option<String>) -> ExitCode {
    let mut settings = match Settings::load(config.as_deref()) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(2);
        }
    };
    if let Some(b) = bind {
        settings.server.bind = b;
    }
    telemetry::init_tracing(&settings.telemetry);
    let runtime = match tokio::runtime::Builder::new_multi_thread()
        .worker_threads(settings.http_threads())
        .thread_name("ptc-http")
        .enable_all()
        .build()
    {
        Ok(r) => r,
        Err(e) => {
            eprintln!("error: starting the runtime: {e}");
            return ExitCode::FAILURE;
        }
    };
    let result = runtime.block_on(async move {
        let app = Application::build(settings).await?;
        let handle = app.shutdown_handle();
        tokio::spawn(async move {
            startup::shutdown_signal().await;
            handle.shutdown();
        });
        app.run_until_stopped().await
    });
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            tracing::error!(error = %e, "service failed");
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        Command::Predict { file } => run_predict(&file),
        Command::Serve { config, bind } => run_serve(config, bind),
        Command::Openapi => write_stdout(&openapi_pretty_json()),
        Command::Study { which: Study::Airbrake { out } } => match ptc_brake::study::airbrake::run(&out) {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => {
                eprintln!("error: {e}");
                ExitCode::FAILURE
            }
        },
        Command::Study { which: Study::Ptc { out } } => match ptc_brake::study::ptc::run(&out) {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => {
                eprintln!("error: {e}");
                ExitCode::FAILURE
            }
        },
        Command::Study { which: Study::Calibrate { out } } => match ptc_brake::study::calibrate::run(&out) {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => {
                eprintln!("error: {e}");
                ExitCode::FAILURE
            }
        },
        Command::Study { which: Study::Seed { out, cases } } => {
            match ptc_brake::study::seed::run(cases.as_deref(), &out) {
                Ok(()) => ExitCode::SUCCESS,
                Err(e) => {
                    eprintln!("error: {e}");
                    ExitCode::FAILURE
                }
            }
        }
    }
}
