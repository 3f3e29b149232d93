//! `sweep run-task | run | status | collect`, and what `compare` and `tradeoff` share: a sweep
//! folder written once, run on this machine (`--jobs`) or as a Slurm job array (`--slurm`),
//! and collected from the folder, so rerunning the same command, or `sweep collect`, gives the
//! table of whatever has finished.

use super::install_interrupt_handler;
use clap::{Args, Subcommand};
use hopper_dem::study::status::{self, TaskState};
use hopper_dem::study::sweep::{self, Manifest, Study, Sweep};
use hopper_dem::study::{compare, slurm, tradeoff};
use miette::IntoDiagnostic;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// Where a sweep runs: here, or as a Slurm job array.
#[derive(Debug, Clone, Args)]
pub struct Backend {
    /// Variants run at once on this machine (compare default: 1; tradeoff: the cores); each
    /// gets cores / jobs threads.
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Threads per run on this machine (default: cores / jobs).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Submit the runs as a Slurm job array (one task per variant and seed) instead of running
    /// them here.
    #[arg(long)]
    pub slurm: bool,
    /// Slurm partition.
    #[arg(long, requires = "slurm")]
    pub partition: Option<String>,
    /// Slurm time limit per task (e.g. 02:00:00); tasks checkpoint 120 s before it.
    #[arg(long, requires = "slurm")]
    pub time: Option<String>,
    /// CPUs per Slurm task (the threads each run gets).
    #[arg(long, default_value_t = 1, requires = "slurm")]
    pub cpus_per_task: usize,
    /// A further #SBATCH argument, e.g. --sbatch-arg=--account=dem (repeatable).
    #[arg(long, allow_hyphen_values = true, requires = "slurm")]
    pub sbatch_arg: Vec<String>,
    /// Write the sweep folder and sweep.sbatch, but do not submit.
    #[arg(long, requires = "slurm")]
    pub dry_run: bool,
    /// Submit, follow the queue until the array is done, then collect.
    #[arg(long, requires = "slurm")]
    pub wait: bool,
}

/// `sweep` subcommands.
#[derive(Debug, Subcommand)]
pub enum SweepCmd {
    /// Run one task of a sweep (what each Slurm array task runs), resuming it from its checkpoint.
    RunTask {
        /// The sweep folder.
        dir: PathBuf,
        /// Task index (Slurm: $SLURM_ARRAY_TASK_ID).
        #[arg(long)]
        index: usize,
        /// Threads (default: all cores).
        #[arg(long)]
        threads: Option<usize>,
    },
    /// Run every unfinished task of a sweep on this machine, then collect.
    Run {
        /// The sweep folder.
        dir: PathBuf,
        /// Tasks at once (default: 1).
        #[arg(long, default_value_t = 1)]
        jobs: usize,
        /// Threads per task (default: cores / jobs).
        #[arg(long)]
        threads: Option<usize>,
    },
    /// List each task's state: finished, queued, running, interrupted, failed or missing.
    Status {
        /// The sweep folder.
        dir: PathBuf,
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
    /// Write the table, JSON, CSV and pictures from the tasks that finished, naming the others.
    Collect {
        /// The sweep folder.
        dir: PathBuf,
        /// First wait until none of the sweep's tasks is in the Slurm queue.
        #[arg(long)]
        wait: bool,
    },
}

/// Refuses a `--mass-scale` that is not a positive number.
pub fn positive_scale(mass_scale: f64) -> miette::Result<()> {
    if !(mass_scale.is_finite() && mass_scale > 0.0) {
        return Err(miette::miette!("--mass-scale {mass_scale}: must be a positive number"));
    }
    Ok(())
}

/// Writes the sweep into `dir` and runs it on the chosen backend.
pub fn execute(dir: &Path, sw: Sweep, b: &Backend, default_jobs: usize) -> miette::Result<ExitCode> {
    sw.write(dir).map_err(|e| miette::miette!("{e}"))?;
    let m = &sw.manifest;
    if !b.slurm {
        install_interrupt_handler();
        sweep::run_local(dir, m, b.jobs.unwrap_or(default_jobs), b.threads);
        return collect(dir, m);
    }
    let opts = slurm::SlurmOptions {
        partition: b.partition.clone(),
        time: b.time.clone(),
        cpus_per_task: b.cpus_per_task,
        sbatch_args: b.sbatch_arg.clone(),
    };
    let states = status::states(dir, m, &slurm::queue(dir, m));
    let todo: Vec<usize> = states
        .iter()
        .enumerate()
        .filter(|(_, st)| matches!(st, TaskState::Missing | TaskState::Interrupted { .. } | TaskState::Failed { .. }))
        .map(|(i, _)| i)
        .collect();
    if todo.is_empty() {
        eprintln!("{}: no task to submit (every task is finished, queued or running)", dir.display());
    } else {
        let script = slurm::write_script(dir, m, &todo, &opts).map_err(|e| miette::miette!("{e}"))?;
        if b.dry_run {
            println!(
                "wrote {} ({} tasks, array {}); submit it with: sbatch {}",
                script.display(),
                todo.len(),
                slurm::array_spec(&todo),
                script.display()
            );
            return Ok(ExitCode::SUCCESS);
        }
        let job = slurm::submit(dir, &script, &todo).map_err(|e| miette::miette!("{e}"))?;
        println!("submitted job {job}: {} tasks (array {})", todo.len(), slurm::array_spec(&todo));
    }
    if b.wait {
        slurm::wait(dir, m, std::time::Duration::from_secs(2)).map_err(|e| miette::miette!("{e}"))?;
        return collect(dir, m);
    }
    println!(
        "follow it with: hopper-dem sweep status {d}\ncollect it with: hopper-dem sweep collect {d} [--wait]",
        d = dir.display()
    );
    Ok(ExitCode::SUCCESS)
}

/// Collects the sweep in `dir`: the table, JSON, CSV and pictures from what finished.
fn collect(dir: &Path, m: &Manifest) -> miette::Result<ExitCode> {
    let states = status::states(dir, m, &slurm::queue(dir, m));
    let done = status::outcomes(dir, m, &states);
    let open: Vec<String> = m
        .tasks
        .iter()
        .zip(&states)
        .filter(|(_, st)| **st != TaskState::Finished)
        .map(|(t, st)| format!("  {} {}: {} {}", t.index, t.label, st.name(), st.detail()))
        .collect();
    if open.len() == m.tasks.len() {
        eprint!("{}", status::table(dir, m, &states));
        return Err(miette::miette!("{}: no task has finished yet, so there is nothing to collect", dir.display()));
    }
    let names = match &m.study {
        Study::Compare { .. } => {
            let (rows, sums) = compare::collect(dir, m, done).map_err(|e| miette::miette!("{e}"))?;
            let json = serde_json::to_vec_pretty(&rows).into_diagnostic()?;
            hopper_dem::output::write_atomic(&dir.join("compare.json"), &json).into_diagnostic()?;
            let csv = compare::csv(&rows).map_err(|e| miette::miette!("compare.csv: {e}"))?;
            hopper_dem::output::write_atomic(&dir.join("compare.csv"), csv.as_bytes()).into_diagnostic()?;
            compare::write_overlays(dir, &rows, &sums).map_err(|e| miette::miette!("{e}"))?;
            print!("{}", compare::table(&rows));
            "compare.json, compare.csv, compare_discharge.png, compare_radial.png"
        }
        Study::Tradeoff { .. } => {
            let rows = tradeoff::collect(dir, m, &done).map_err(|e| miette::miette!("{e}"))?;
            let json = serde_json::to_vec_pretty(&rows).into_diagnostic()?;
            hopper_dem::output::write_atomic(&dir.join("tradeoff.json"), &json).into_diagnostic()?;
            let csv = tradeoff::csv(&rows).map_err(|e| miette::miette!("tradeoff.csv: {e}"))?;
            hopper_dem::output::write_atomic(&dir.join("tradeoff.csv"), csv.as_bytes()).into_diagnostic()?;
            tradeoff::write_picture(dir, &rows).map_err(|e| miette::miette!("{e}"))?;
            print!("{}", tradeoff::table(&rows));
            "tradeoff.json, tradeoff.csv, tradeoff.png"
        }
    };
    println!("outputs in {} ({names})", dir.display());
    if open.is_empty() {
        return Ok(ExitCode::SUCCESS);
    }
    eprintln!(
        "{} of {} tasks not in the table:\n{}\nrerunning the same command (or `hopper-dem sweep run {}`) runs what is missing or failed and resumes what was interrupted",
        open.len(),
        m.tasks.len(),
        open.join("\n"),
        dir.display()
    );
    Ok(ExitCode::from(1))
}

/// `sweep ...`.
pub fn cmd(what: SweepCmd) -> miette::Result<ExitCode> {
    let load = |dir: &Path| sweep::load_manifest(dir).map_err(|e| miette::miette!("{e}"));
    match what {
        SweepCmd::RunTask { dir, index, threads } => {
            let m = load(&dir)?;
            install_interrupt_handler();
            let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
            match sweep::run_task(&dir, &m, index, threads.unwrap_or(cores)) {
                Ok(_) => Ok(ExitCode::SUCCESS),
                Err(e @ sweep::RunFailure::Interrupted(_)) => {
                    eprintln!("{e}");
                    Ok(ExitCode::from(130))
                }
                Err(e) => Err(miette::miette!("{e}")),
            }
        }
        SweepCmd::Run { dir, jobs, threads } => {
            let m = load(&dir)?;
            install_interrupt_handler();
            sweep::run_local(&dir, &m, jobs, threads);
            collect(&dir, &m)
        }
        SweepCmd::Status { dir, json } => {
            let m = load(&dir)?;
            let states = status::states(&dir, &m, &slurm::queue(&dir, &m));
            if json {
                let tasks: Vec<serde_json::Value> = m
                    .tasks
                    .iter()
                    .zip(&states)
                    .map(
                        |(t, st)| serde_json::json!({ "index": t.index, "label": t.label, "dir": t.dir, "status": st }),
                    )
                    .collect();
                let v = serde_json::json!({ "id": m.id, "study": m.study.describe(), "tasks": tasks });
                println!("{}", serde_json::to_string_pretty(&v).into_diagnostic()?);
            } else {
                print!("{}", status::table(&dir, &m, &states));
            }
            Ok(ExitCode::SUCCESS)
        }
        SweepCmd::Collect { dir, wait } => {
            let m = load(&dir)?;
            if wait {
                slurm::wait(&dir, &m, std::time::Duration::from_secs(2)).map_err(|e| miette::miette!("{e}"))?;
            }
            collect(&dir, &m)
        }
    }
}
