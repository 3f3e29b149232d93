//! The `hopper-dem` command line: argument parsing (clap) and pretty errors (miette) live here
//! and nowhere else.

pub mod check;
pub mod report;
pub mod study;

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
    Run(RunArgs),
    /// Continue an interrupted run from the newest checkpoint in DIR/checkpoints.
    Resume(ResumeArgs),
    /// Time the benchmark beds (settled 10,000-particle beds, the flowing 20,000-sphere bin) and
    /// print particle-steps/s.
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
    /// Run one scene per shape and engine variant and seed, and print the figures side by side
    /// (here with --jobs, or as a Slurm job array with --slurm).
    Compare(study::CompareArgs),
    /// Sweep the speed knobs (dt, stiffness, engine, hull resolution) each alone from the most
    /// accurate setting and print each variant's cost and error.
    Tradeoff(study::TradeoffArgs),
    /// Follow, run and collect a sweep folder (what compare and tradeoff write).
    Sweep {
        /// `run-task`, `run`, `status` or `collect`.
        #[command(subcommand)]
        what: study::SweepCmd,
    },
    /// Make a coke-like shape, or print a shape's figures.
    Shapes {
        /// `gen` or `info`.
        #[command(subcommand)]
        what: ShapesCmd,
    },
    /// Run the built-in verification suite against analytic answers; exit 1 if any fails.
    Verify {
        /// Print JSON instead of the table.
        #[arg(long)]
        json: bool,
        /// Groups to run (default: all), e.g. `--only hertz,rapier-rest`.
        #[arg(long, value_delimiter = ',')]
        only: Vec<String>,
    },
}

/// `run`'s arguments.
#[derive(Debug, clap::Args)]
pub struct RunArgs {
    /// Scene file (RON).
    pub scene: PathBuf,
    /// Output folder (default: out/<scene name>).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// No progress lines.
    #[arg(long)]
    pub quiet: bool,
    /// Write ParaView frames to DIR/vtk (also `output: (vtk: true)` in the scene).
    #[arg(long)]
    pub vtk: bool,
    /// Write a checkpoint every S seconds of simulated time into DIR/checkpoints
    /// (overrides `output.checkpoint_every`).
    #[arg(long, value_name = "S")]
    pub checkpoint_every: Option<f64>,
    /// Stop at simulated time T as if interrupted (a checkpoint is written; `resume` goes on).
    #[arg(long, value_name = "T")]
    pub stop_at: Option<f64>,
    /// Start again even if DIR holds checkpoints of an earlier run (they are deleted).
    #[arg(long)]
    pub fresh: bool,
    /// Do not checkpoint every 10 minutes of wall time (the default, so that a long run
    /// killed by accident loses at most 10 minutes; a shorter run writes none).
    #[arg(long)]
    pub no_auto_checkpoint: bool,
}

/// `resume`'s arguments.
#[derive(Debug, clap::Args)]
pub struct ResumeArgs {
    /// The run's output folder.
    pub dir: PathBuf,
    /// Resume from this checkpoint file instead of the newest.
    #[arg(long)]
    pub checkpoint: Option<PathBuf>,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// No progress lines.
    #[arg(long)]
    pub quiet: bool,
    /// Stop at simulated time T as if interrupted.
    #[arg(long, value_name = "T")]
    pub stop_at: Option<f64>,
    /// Do not checkpoint every 10 minutes of wall time.
    #[arg(long)]
    pub no_auto_checkpoint: bool,
}

/// `hopper-dem shapes` subcommands.
#[derive(Debug, Subcommand)]
pub enum ShapesCmd {
    /// Generate a coke-like convex polyhedron (unit equivalent-volume diameter) as RON.
    Gen {
        /// Shape name.
        #[arg(long)]
        name: String,
        /// Seed of the random stream.
        #[arg(long)]
        seed: u64,
        /// Hull vertices (4 to 200; coke-like shapes use 12 to 40).
        #[arg(long)]
        vertices: usize,
        /// Axis ratios 1:I/L:S/L of the point cloud, e.g. 1:0.7:0.5.
        #[arg(long, default_value = "1:0.8:0.6")]
        aspect: String,
        /// Largest inward pull of a point (0 to 0.6).
        #[arg(long, default_value_t = 0.3)]
        roughness: f64,
        /// Write here instead of standard output.
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Print volume, equivalent diameter, sphericity, aspect ratios and principal moments.
    Info {
        /// Shape file (RON).
        file: PathBuf,
        /// Print JSON.
        #[arg(long)]
        json: bool,
        /// Also write a picture of the shape (SVG) here.
        #[arg(long)]
        svg: Option<PathBuf>,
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
    // Unwrapped lines: a path or a command in a message stays whole for copy and paste.
    let _ = miette::set_hook(Box::new(|_| Box::new(miette::MietteHandlerOpts::new().wrap_lines(false).build())));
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
        Command::Run(a) => run_cmd(a),
        Command::Resume(a) => resume_cmd(a),
        Command::Bench { threads, steps, json, only, in_process } => {
            study::bench_cmd(threads, steps, json, only, in_process)
        }
        Command::Shapes { what } => shapes_cmd(what),
        Command::Compare(a) => study::compare_cmd(a),
        Command::Tradeoff(a) => study::tradeoff_cmd(a),
        Command::Sweep { what } => study::sweep_cmd(what),
        Command::Verify { json, only } => {
            if let Some(bad) = only.iter().find(|g| !crate::verify::GROUPS.contains(&g.as_str())) {
                return Err(miette::miette!(
                    "verify --only: no group {bad:?}; groups: {}",
                    crate::verify::GROUPS.join(", ")
                ));
            }
            // A case whose run fails becomes a failed check with its reason (verify::checked);
            // the default hook would also print it as a panic.
            std::panic::set_hook(Box::new(|_| {}));
            let checks = if only.is_empty() {
                crate::verify::suite()
            } else {
                only.iter().flat_map(|g| crate::verify::group_checked(g)).collect()
            };
            let _ = std::panic::take_hook();
            if json {
                println!("{}", serde_json::to_string_pretty(&checks).into_diagnostic()?);
            } else {
                crate::verify::print_table(&checks);
            }
            Ok(if checks.iter().all(|c| c.pass) { ExitCode::SUCCESS } else { ExitCode::FAILURE })
        }
    }
}

/// Ctrl-C and SIGTERM: the first asks the run for a checkpoint at the next step boundary,
/// the second exits at once (the last checkpoint is whole: it was renamed into place).
pub(crate) fn install_interrupt_handler() {
    use std::sync::atomic::Ordering;
    let _ = ctrlc::set_handler(|| {
        if crate::run::INTERRUPT.swap(true, Ordering::SeqCst) {
            eprintln!("\ninterrupted again: exiting now; the last checkpoint is intact");
            std::process::exit(130);
        }
        eprintln!("\ninterrupt: writing a checkpoint at the next step (press Ctrl-C again to exit at once)");
    });
}

/// Writes the outputs of a finished run, or explains a stopped one.
fn finish_run(
    s: &crate::scene::Scene,
    dir: &std::path::Path,
    result: Result<crate::run::Outcome, crate::run::RunError>,
) -> miette::Result<ExitCode> {
    let outcome = match result {
        Ok(o) => o,
        Err(e @ crate::run::RunError::Interrupted { .. }) => {
            eprintln!("{e}");
            return Ok(ExitCode::from(130));
        }
        Err(e) => {
            let last = crate::run::checkpoint::list(dir).into_iter().next();
            let hint = match last {
                Some(p) => format!(
                    "\nThe last good checkpoint is {} and the frames and the time series so far (timeseries-until-failure.csv) are kept; fix the cause first (a resumed run repeats the same steps).",
                    p.display()
                ),
                None => String::new(),
            };
            return Err(miette::miette!("{}: {e}{hint}", s.path.display()));
        }
    };
    crate::output::write_run(dir, &outcome.summary, &outcome.samples).into_diagnostic()?;
    let feed = crate::measure::feed_fractions(s);
    crate::output::write_pictures(dir, &outcome.summary, &outcome.samples, &feed).into_diagnostic()?;
    report::print_run(&outcome.summary, dir);
    Ok(ExitCode::SUCCESS)
}

/// Runs a scene into its output folder (`run`).
fn run_cmd(a: RunArgs) -> miette::Result<ExitCode> {
    let RunArgs { scene, out, threads, quiet, vtk, checkpoint_every, stop_at, fresh, no_auto_checkpoint } = a;
    let s = crate::scene::load(&scene)?;
    for w in &s.warnings {
        eprintln!("warning: {}: {w}", scene.display());
    }
    if let Some(e) = checkpoint_every.filter(|e| !(e.is_finite() && *e > 0.0)) {
        return Err(miette::miette!("--checkpoint-every {e}: must be a positive number of seconds"));
    }
    let dir = out.unwrap_or_else(|| PathBuf::from("out").join(&s.file.name));
    crate::output::prepare_dir(&dir).into_diagnostic()?;
    let old = crate::run::checkpoint::list(&dir);
    if !old.is_empty() && !fresh {
        return Err(miette::miette!(
            "{} holds {} checkpoint(s) of an earlier run (newest {}): continue it with `hopper-dem resume {}`, or pass --fresh to start again and delete them",
            dir.display(),
            old.len(),
            old[0].display(),
            dir.display()
        ));
    }
    for f in old {
        std::fs::remove_file(&f).into_diagnostic()?;
    }
    let opts = crate::run::RunOptions {
        quiet,
        vtk_dir: (vtk || s.file.output.vtk).then(|| dir.join("vtk")),
        run_dir: Some(dir.clone()),
        checkpoint_every_s: checkpoint_every,
        stop_at_s: stop_at,
        checkpoint_wall_s: auto_checkpoint(no_auto_checkpoint),
    };
    install_interrupt_handler();
    let result = with_threads(threads, || crate::run::run(&s, &opts))?;
    finish_run(&s, &dir, result)
}

/// The wall-time checkpoint interval of `run` and `resume`, s (`None` with --no-auto-checkpoint).
fn auto_checkpoint(off: bool) -> Option<f64> {
    (!off).then_some(crate::run::AUTO_CHECKPOINT_WALL_S)
}

/// Continues a run from a checkpoint (`resume`).
fn resume_cmd(a: ResumeArgs) -> miette::Result<ExitCode> {
    let ResumeArgs { dir, checkpoint, threads, quiet, stop_at, no_auto_checkpoint } = a;
    use crate::run::checkpoint as ck;
    let (c, from) = match checkpoint {
        Some(p) => (ck::load(&p).map_err(|why| miette::miette!("{}: {why}", p.display()))?, p),
        None => ck::load_latest(&dir).map_err(|e| miette::miette!("{e}"))?,
    };
    let file: crate::scene::schema::SceneFile = crate::scene::ron_options()
        .from_str(&c.scene_ron)
        .map_err(|e| miette::miette!("{}: the scene it holds does not parse: {e}", from.display()))?;
    let s = crate::scene::from_file(&c.scene_path, file)?;
    eprintln!("resuming {} from {} (t = {:.4} s, step {})", s.file.name, from.display(), c.time_s, c.steps);
    let opts = crate::run::RunOptions {
        quiet,
        vtk_dir: c.vtk.is_some().then(|| dir.join("vtk")),
        run_dir: Some(dir.clone()),
        checkpoint_every_s: None,
        stop_at_s: stop_at,
        checkpoint_wall_s: auto_checkpoint(no_auto_checkpoint),
    };
    install_interrupt_handler();
    let result = with_threads(threads, || crate::run::resume(&s, c, from, &opts).map(|(o, _)| o))?;
    finish_run(&s, &dir, result)
}

fn shapes_cmd(what: ShapesCmd) -> miette::Result<ExitCode> {
    use crate::shape::gen;
    match what {
        ShapesCmd::Gen { name, seed, vertices, aspect, roughness, out } => {
            let parts: Vec<f64> = aspect
                .split(':')
                .map(|x| x.trim().parse::<f64>())
                .collect::<Result<_, _>>()
                .map_err(|e| miette::miette!("--aspect {aspect:?}: {e}; write three ratios such as 1:0.7:0.5"))?;
            let [a, b, c] = parts[..] else {
                return Err(miette::miette!("--aspect {aspect:?}: give three ratios such as 1:0.7:0.5"));
            };
            let f = gen::generate(&gen::GenParams { name, seed, vertices, aspect: [a, b, c], roughness })
                .map_err(|e| miette::miette!("shapes gen: {e}"))?;
            let text = gen::to_ron(&f);
            match out {
                Some(p) => crate::output::write_atomic(&p, text.as_bytes()).into_diagnostic()?,
                None => print!("{text}"),
            }
            Ok(ExitCode::SUCCESS)
        }
        ShapesCmd::Info { file, json, svg } => {
            let h = crate::shape::load_hull(&file).map_err(|e| miette::miette!("{e}"))?;
            if let Some(p) = svg {
                crate::output::write_atomic(&p, gen::svg(&h, 240).as_bytes()).into_diagnostic()?;
            }
            let i = gen::info(&h);
            if json {
                println!("{}", serde_json::to_string_pretty(&i).into_diagnostic()?);
            } else {
                report::print_shape(&i);
            }
            Ok(ExitCode::SUCCESS)
        }
    }
}
