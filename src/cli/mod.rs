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
    /// Time the benchmark beds (settled 10,000-particle beds) and print particle-steps/s.
    Bench {
        /// Thread counts to time (default: 1 and 2).
        #[arg(long, value_delimiter = ',')]
        threads: Vec<usize>,
        /// Steps to time per bed.
        #[arg(long, default_value_t = 5000)]
        steps: u64,
        /// Print JSON (`{"benchmarks": [...]}`) instead of a table.
        #[arg(long)]
        json: bool,
        /// Beds to run (default: all).
        #[arg(long, value_delimiter = ',')]
        only: Vec<String>,
        /// Run in this process instead of one child process per bed (peak memory then
        /// covers every bed run so far).
        #[arg(long)]
        in_process: bool,
    },
    /// Run the built-in verification suite against analytic answers; exit 1 if any fails.
    Verify {
        /// Print JSON instead of the table.
        #[arg(long)]
        json: bool,
    },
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
                println!("{}", serde_json::to_string_pretty(&r).map_err(|e| miette::miette!("{e}"))?);
            } else {
                check::print_text(&r);
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Run { scene, out, threads, quiet } => {
            let s = crate::scene::load(&scene)?;
            for w in &s.warnings {
                eprintln!("warning: {}: {w}", scene.display());
            }
            let dir = out.unwrap_or_else(|| PathBuf::from("out").join(&s.file.name));
            crate::output::prepare_dir(&dir).into_diagnostic()?;
            let opts = crate::run::RunOptions { quiet };
            let outcome = with_threads(threads, || crate::run::run(&s, &opts))?.into_diagnostic()?;
            crate::output::write_run(&dir, &outcome.summary, &outcome.samples).into_diagnostic()?;
            let feed = crate::measure::feed_fractions(&s);
            crate::output::write_pictures(&dir, &outcome.summary, &outcome.samples, &feed).into_diagnostic()?;
            report::print_run(&outcome.summary, &dir);
            Ok(ExitCode::SUCCESS)
        }
        Command::Bench { threads, steps, json, only, in_process } => bench_cmd(threads, steps, json, only, in_process),
        Command::Verify { json } => {
            let checks = crate::verify::suite();
            if json {
                println!("{}", serde_json::to_string_pretty(&checks).into_diagnostic()?);
            } else {
                crate::verify::print_table(&checks);
            }
            Ok(if checks.iter().all(|c| c.pass) { ExitCode::SUCCESS } else { ExitCode::FAILURE })
        }
    }
}

fn bench_cmd(
    threads: Vec<usize>,
    steps: u64,
    json: bool,
    only: Vec<String>,
    in_process: bool,
) -> miette::Result<ExitCode> {
    use crate::bench;
    let threads = if threads.is_empty() { vec![1, 2] } else { threads };
    let beds: Vec<String> = if only.is_empty() { bench::BEDS.iter().map(|s| s.to_string()).collect() } else { only };
    let mut results = vec![];
    for bed in &beds {
        if let Err(why) = bench::bed_scene(bed) {
            eprintln!("skipped: {why}");
            continue;
        }
        for &t in &threads {
            let r = if in_process {
                bench::run_bed(bed, t, steps).map_err(|e| miette::miette!("{e}"))?
            } else {
                // One child per bed and thread count, so each peak-memory figure is its own.
                let exe = std::env::current_exe().into_diagnostic()?;
                let out = std::process::Command::new(exe)
                    .args([
                        "bench",
                        "--in-process",
                        "--json",
                        "--only",
                        bed,
                        "--threads",
                        &t.to_string(),
                        "--steps",
                        &steps.to_string(),
                    ])
                    .output()
                    .into_diagnostic()?;
                if !out.status.success() {
                    return Err(miette::miette!("bench {bed} failed: {}", String::from_utf8_lossy(&out.stderr)));
                }
                let v: serde_json::Value = serde_json::from_slice(&out.stdout).into_diagnostic()?;
                serde_json::from_value(v["benchmarks"][0].clone()).into_diagnostic()?
            };
            if !json {
                eprintln!("{}: {} threads, {:.3e} particle-steps/s", r.name, r.threads, r.particle_steps_per_second);
            }
            results.push(r);
        }
    }
    if json {
        println!("{}", serde_json::json!({ "benchmarks": results }));
    } else {
        bench::print_table(&results);
    }
    Ok(ExitCode::SUCCESS)
}
