//! `bench`: the benchmark beds timed, one child process per bed and thread count.

use clap::builder::PossibleValuesParser;
use hopper_dem::study::bench;
use miette::IntoDiagnostic;
use std::process::ExitCode;

/// `bench`'s arguments.
#[derive(Debug, clap::Args)]
pub struct BenchArgs {
    /// Thread counts to time (default: 1 and 2).
    #[arg(long, value_delimiter = ',')]
    pub threads: Vec<usize>,
    /// Steps to time per bed.
    #[arg(long, default_value_t = 5000)]
    pub steps: u64,
    /// Print JSON (`{"benchmarks": [...]}`) instead of a table.
    #[arg(long)]
    pub json: bool,
    /// Beds to run (default: all).
    #[arg(long, value_delimiter = ',', value_parser = PossibleValuesParser::new(bench::BEDS))]
    pub only: Vec<String>,
    /// Run in this process instead of one child process per bed (peak memory then
    /// covers every bed run so far).
    #[arg(long)]
    pub in_process: bool,
}

/// `bench`.
pub fn cmd(a: BenchArgs) -> miette::Result<ExitCode> {
    let BenchArgs { threads, steps, json, only, in_process } = a;
    let threads = if threads.is_empty() { vec![1, 2] } else { threads };
    let beds: Vec<String> = if only.is_empty() { bench::BEDS.iter().map(|s| s.to_string()).collect() } else { only };
    let mut results = vec![];
    for bed in &beds {
        // Names are checked by clap, so a failure here is a broken built-in bed: stop, not skip.
        bench::bed_scene(bed).map_err(|e| miette::miette!("bench {bed}: {e}"))?;
        for &t in &threads {
            let r = if in_process {
                bench::run_bed(bed, t, steps).map_err(|e| miette::miette!("{e}"))?
            } else {
                // One child per bed and thread count, so each peak-memory figure is its own.
                let exe = std::env::current_exe().into_diagnostic()?;
                let (t, n) = (t.to_string(), steps.to_string());
                let out = std::process::Command::new(exe)
                    .args(["bench", "--in-process", "--json", "--only", bed, "--threads", &t, "--steps", &n])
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
