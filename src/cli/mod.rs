//! The `hopper-dem` command line, the binary's own: argument parsing (clap, one `Args` struct
//! per command, one file per command) and pretty errors (miette). The library holds no terminal
//! code; every command here parses, calls the library and prints.

mod bench;
mod check;
mod compare;
mod report;
mod run;
mod shapes;
mod sweep;
mod tradeoff;
mod verify;

use clap::{Parser, Subcommand};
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
    Check(check::CheckArgs),
    /// Run a scene: fill, settle, discharge, and write the summary and curves.
    Run(run::RunArgs),
    /// Continue an interrupted run from the newest checkpoint in DIR/checkpoints.
    Resume(run::ResumeArgs),
    /// Time the benchmark beds (settled 10,000-particle beds, the flowing 20,000-sphere bin) and
    /// print particle-steps/s.
    Bench(bench::BenchArgs),
    /// Run one scene per shape and engine variant and seed, and print the figures side by side
    /// (here with --jobs, or as a Slurm job array with --slurm).
    Compare(compare::CompareArgs),
    /// Sweep the speed knobs (dt, stiffness, engine, hull resolution) each alone from the most
    /// accurate setting and print each variant's cost and error.
    Tradeoff(tradeoff::TradeoffArgs),
    /// Follow, run and collect a sweep folder (what compare and tradeoff write).
    Sweep {
        /// `run-task`, `run`, `status` or `collect`.
        #[command(subcommand)]
        what: sweep::SweepCmd,
    },
    /// Make a coke-like shape, or print a shape's figures.
    Shapes {
        /// `gen` or `info`.
        #[command(subcommand)]
        what: shapes::ShapesCmd,
    },
    /// Run the built-in verification suite against analytic answers; exit 1 if any fails.
    Verify(verify::VerifyArgs),
}

/// Runs `f` on a rayon pool of `threads` workers (all cores when `None`).
pub fn with_threads<T: Send>(threads: Option<usize>, f: impl FnOnce() -> T + Send) -> miette::Result<T> {
    let mut b = rayon::ThreadPoolBuilder::new();
    if let Some(n) = threads {
        b = b.num_threads(n.max(1));
    }
    let pool = b.build().map_err(|e| miette::miette!("cannot start {threads:?} threads: {e}"))?;
    Ok(pool.install(f))
}

/// Entry point of the binary.
pub fn main() -> ExitCode {
    // Unwrapped lines: a path or a command in a message stays whole for copy and paste.
    let _ = miette::set_hook(Box::new(|_| Box::new(miette::MietteHandlerOpts::new().wrap_lines(false).build())));
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Check(a) => check::cmd(a),
        Command::Run(a) => run::run_cmd(a),
        Command::Resume(a) => run::resume_cmd(a),
        Command::Bench(a) => bench::cmd(a),
        Command::Shapes { what } => shapes::cmd(what),
        Command::Compare(a) => compare::cmd(a),
        Command::Tradeoff(a) => tradeoff::cmd(a),
        Command::Sweep { what } => sweep::cmd(what),
        Command::Verify(a) => verify::cmd(a),
    };
    match result {
        Ok(code) => code,
        Err(report) => {
            eprintln!("{report:?}");
            ExitCode::from(2)
        }
    }
}

/// Ctrl-C and SIGTERM: the first asks the run for a checkpoint at the next step boundary,
/// the second exits at once (the last checkpoint is whole: it was renamed into place).
fn install_interrupt_handler() {
    use std::sync::atomic::Ordering;
    let _ = ctrlc::set_handler(|| {
        if hopper_dem::run::INTERRUPT.swap(true, Ordering::SeqCst) {
            eprintln!("\ninterrupted again: exiting now; the last checkpoint is intact");
            std::process::exit(130);
        }
        eprintln!("\ninterrupt: writing a checkpoint at the next step (press Ctrl-C again to exit at once)");
    });
}
