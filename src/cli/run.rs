//! `run` and `resume`: a scene through its stages into its output folder, and an interrupted
//! run from its newest checkpoint.

use super::{install_interrupt_handler, report, with_threads};
use hopper_dem::run::RunOptions;
use miette::IntoDiagnostic;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// `run`'s arguments.
#[derive(Debug, clap::Args)]
pub struct RunArgs {
    /// Scene file (RON).
    pub scene: PathBuf,
    /// Output folder (default: out/<scene name>).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Threads, progress, stopping and checkpoints.
    #[command(flatten)]
    pub control: Control,
    /// Write ParaView frames to DIR/vtk (also `output: (vtk: true)` in the scene).
    #[arg(long)]
    pub vtk: bool,
    /// Start again even if DIR holds checkpoints of an earlier run (they are deleted).
    #[arg(long)]
    pub fresh: bool,
}

/// The arguments `run` and `resume` share: how a run is driven, not what it simulates.
#[derive(Debug, clap::Args)]
pub struct Control {
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// No progress lines.
    #[arg(long)]
    pub quiet: bool,
    /// Write a checkpoint every S seconds of simulated time into DIR/checkpoints
    /// (overrides `output.checkpoint_every`).
    #[arg(long, value_name = "S")]
    pub checkpoint_every: Option<f64>,
    /// Stop at simulated time T as if interrupted (a checkpoint is written; `resume` goes on).
    #[arg(long, value_name = "T")]
    pub stop_at: Option<f64>,
    /// Do not checkpoint every 10 minutes of wall time (the default, so that a long run
    /// killed by accident loses at most 10 minutes; a shorter run writes none).
    #[arg(long)]
    pub no_auto_checkpoint: bool,
}

impl Control {
    /// The run options these give, writing into `dir` (frames into `vtk_dir`); the error
    /// names a flag out of range.
    fn options(&self, dir: &Path, vtk_dir: Option<PathBuf>) -> miette::Result<RunOptions> {
        if let Some(e) = self.checkpoint_every.filter(|e| !(e.is_finite() && *e > 0.0)) {
            return Err(miette::miette!("--checkpoint-every {e}: must be a positive number of seconds"));
        }
        Ok(RunOptions {
            quiet: self.quiet,
            vtk_dir,
            run_dir: Some(dir.to_path_buf()),
            checkpoint_every_s: self.checkpoint_every,
            stop_at_s: self.stop_at,
            checkpoint_wall_s: (!self.no_auto_checkpoint).then_some(hopper_dem::run::AUTO_CHECKPOINT_WALL_S),
        })
    }
}

/// `resume`'s arguments.
#[derive(Debug, clap::Args)]
pub struct ResumeArgs {
    /// The run's output folder.
    pub dir: PathBuf,
    /// Resume from this checkpoint file instead of the newest.
    #[arg(long)]
    pub checkpoint: Option<PathBuf>,
    /// Threads, progress, stopping and checkpoints.
    #[command(flatten)]
    pub control: Control,
}

/// Writes the outputs of a finished run, or explains a stopped one.
fn finish_run(
    s: &hopper_dem::scene::Scene,
    dir: &std::path::Path,
    result: Result<hopper_dem::run::Outcome, hopper_dem::run::RunError>,
) -> miette::Result<ExitCode> {
    let outcome = match result {
        Ok(o) => o,
        Err(e @ hopper_dem::run::RunError::Interrupted { .. }) => {
            eprintln!("{e}");
            return Ok(ExitCode::from(130));
        }
        Err(e) => {
            let last = hopper_dem::run::checkpoint::list(dir).into_iter().next();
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
    hopper_dem::output::write_run(dir, &outcome.summary, &outcome.samples).into_diagnostic()?;
    let feed = hopper_dem::measure::feed_fractions(s);
    hopper_dem::output::write_pictures(dir, &outcome.summary, &outcome.samples, &feed).into_diagnostic()?;
    report::print_run(&outcome.summary, dir);
    Ok(ExitCode::SUCCESS)
}

/// Runs a scene into its output folder (`run`).
pub fn run_cmd(a: RunArgs) -> miette::Result<ExitCode> {
    let RunArgs { scene, out, control, vtk, fresh } = a;
    let s = hopper_dem::scene::load(&scene)?;
    for w in &s.warnings {
        eprintln!("warning: {}: {w}", scene.display());
    }
    let dir = out.unwrap_or_else(|| PathBuf::from("out").join(&s.file.name));
    // Flags are checked before the folder is touched.
    let opts = control.options(&dir, (vtk || s.file.output.vtk).then(|| dir.join("vtk")))?;
    hopper_dem::output::prepare_dir(&dir).into_diagnostic()?;
    let old = hopper_dem::run::checkpoint::list(&dir);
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
    install_interrupt_handler();
    let result = with_threads(control.threads, || hopper_dem::run::run(&s, &opts))?;
    finish_run(&s, &dir, result)
}

/// Continues a run from a checkpoint (`resume`).
pub fn resume_cmd(a: ResumeArgs) -> miette::Result<ExitCode> {
    let ResumeArgs { dir, checkpoint, control } = a;
    use hopper_dem::run::checkpoint as ck;
    let (c, from) = match checkpoint {
        Some(p) => (ck::load(&p).map_err(|why| miette::miette!("{}: {why}", p.display()))?, p),
        None => ck::load_latest(&dir).map_err(|e| miette::miette!("{e}"))?,
    };
    let file: hopper_dem::scene::schema::SceneFile = hopper_dem::scene::ron_options()
        .from_str(&c.scene_ron)
        .map_err(|e| miette::miette!("{}: the scene it holds does not parse: {e}", from.display()))?;
    let s = hopper_dem::scene::from_file(&c.scene_path, file)?;
    eprintln!("resuming {} from {} (t = {:.4} s, step {})", s.file.name, from.display(), c.time_s, c.steps);
    let opts = control.options(&dir, c.vtk.is_some().then(|| dir.join("vtk")))?;
    install_interrupt_handler();
    let result = with_threads(control.threads, || hopper_dem::run::resume(&s, c, from, &opts).map(|(o, _)| o))?;
    finish_run(&s, &dir, result)
}
