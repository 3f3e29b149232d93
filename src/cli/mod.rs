//! The `hopper-dem` command line: argument parsing (clap) and pretty errors (miette) live here
//! and nowhere else.

pub mod check;
pub mod report;

use clap::{Parser, Subcommand};
use miette::IntoDiagnostic;
use std::path::PathBuf;
use std::process::ExitCode;

/// Discrete-element simulation of hopper charging, discharging and size segregation.
#[derive(Debug, Parser)]
#[command(name = "hopper-dem", version, about)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// Subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Validate a scene and print what will run (counts, masses, time step, engine, estimates).
    Check {
        /// Scene file (RON).
        scene: PathBuf,
        /// Print JSON instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Run a scene: fill, settle, discharge, and write the summary and curves.
    Run {
        /// Scene file (RON).
        scene: PathBuf,
        /// Output folder (default: out/<scene name>).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Worker threads (default: all cores).
        #[arg(long)]
        threads: Option<usize>,
        /// No progress lines.
        #[arg(long)]
        quiet: bool,
    },
    /// Run the built-in verification suite against analytic answers; exit 1 if any fails.
    Verify {
        /// Print JSON instead of the table.
        #[arg(long)]
        json: bool,
    },
}

/// Runs `f` on a rayon pool of `threads` workers (all cores when `None`).
pub fn with_threads<T: Send>(
    threads: Option<usize>,
    f: impl FnOnce() -> T + Send,
) -> miette::Result<T> {
    let mut b = rayon::ThreadPoolBuilder::new();
    if let Some(n) = threads {
        b = b.num_threads(n.max(1));
    }
    let pool = b
        .build()
        .map_err(|e| miette::miette!("cannot start {threads:?} threads: {e}"))?;
    Ok(pool.install(f))
}

/// Entry point of the binary.
pub fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(cli) {
        Ok(code) => code,
        Err(report) => {
            eprintln!("{report:?}");
            ExitCode::from(2)
        }
    }
}

fn run(cli: Cli) -> miette::Result<ExitCode> {
    match cli.command {
        Command::Check { scene, json } => {
            let s = crate::scene::load(&scene)?;
            let r = check::report(&s);
            if json {
                println!(
                    "{}",
                    serde_json::to_string_pretty(&r).map_err(|e| miette::miette!("{e}"))?
                );
            } else {
                check::print_text(&r);
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Run {
            scene,
            out,
            threads,
            quiet,
        } => {
            let s = crate::scene::load(&scene)?;
            for w in &s.warnings {
                eprintln!("warning: {}: {w}", scene.display());
            }
            let dir = out.unwrap_or_else(|| PathBuf::from("out").join(&s.file.name));
            crate::output::prepare_dir(&dir).into_diagnostic()?;
            let opts = crate::run::RunOptions { quiet };
            let (summary, samples) =
                with_threads(threads, || crate::run::run(&s, &opts))?.into_diagnostic()?;
            crate::output::write_run(&dir, &summary, &samples).into_diagnostic()?;
            report::print_run(&summary, &dir);
            Ok(ExitCode::SUCCESS)
        }
        Command::Verify { json } => {
            let checks = crate::verify::suite();
            if json {
                println!(
                    "{}",
                    serde_json::to_string_pretty(&checks).into_diagnostic()?
                );
            } else {
                crate::verify::print_table(&checks);
            }
            Ok(if checks.iter().all(|c| c.pass) {
                ExitCode::SUCCESS
            } else {
                ExitCode::FAILURE
            })
        }
    }
}
