//! The `hopper-dem` command line: argument parsing (clap) and pretty errors (miette) live here
//! and nowhere else.

pub mod check;

use clap::{Parser, Subcommand};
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
    }
}
