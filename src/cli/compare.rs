//! `compare`: one scene over shapes and engines, with seeds, written as a sweep folder and run
//! here or on Slurm (see [`super::sweep`]).

use super::sweep::{execute, positive_scale, Backend};
use clap::Args;
use hopper_dem::scene::schema::EngineChoice;
use hopper_dem::study::compare;
use miette::IntoDiagnostic;
use std::path::PathBuf;
use std::process::ExitCode;

/// `compare`'s arguments.
#[derive(Debug, Args)]
pub struct CompareArgs {
    /// Scene file (RON).
    pub scene: PathBuf,
    /// Shapes: `sphere`, a shipped shape (coke-a, coke-b, coke-c, cube, octahedron) or a
    /// shape file, for every class, or per class as `large=coke-a+medium=cube`.
    #[arg(long, value_delimiter = ',', required = true)]
    pub shapes: Vec<String>,
    /// Engines (default, and `auto`: sphere for spheres, rapier for hulls), e.g. `sphere,rapier`.
    #[arg(long, value_delimiter = ',', value_parser = engine_parser())]
    pub engines: Vec<EngineChoice>,
    /// Output folder, the sweep folder (default: out/compare-<scene name>).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Scale the charge (total_mass or counts) by this factor, e.g. 0.1 for a quick look.
    #[arg(long, default_value_t = 1.0)]
    pub mass_scale: f64,
    /// Seeds per variant (the scene's seed, +1, ...): the table gives means, 95% intervals
    /// and verdicts over them.
    #[arg(long, default_value_t = 3)]
    pub seeds: usize,
    /// Keep each variant's step even where its stiffest contact is above the explicit
    /// stability limit (by default all DEM-law variants run at the one step that keeps every
    /// variant within it; `hopper-dem check` gives each scene's).
    #[arg(long)]
    pub keep_dt: bool,
    /// Where the runs go.
    #[command(flatten)]
    pub backend: Backend,
}

/// `--engines` values: the scene's engine names in lower case.
fn engine_parser() -> impl clap::builder::TypedValueParser<Value = EngineChoice> {
    use clap::builder::TypedValueParser;
    clap::builder::PossibleValuesParser::new(["sphere", "rapier", "auto"]).map(|s| match s.as_str() {
        "sphere" => EngineChoice::Sphere,
        "rapier" => EngineChoice::Rapier,
        _ => EngineChoice::Auto,
    })
}

/// `compare`.
pub fn cmd(a: CompareArgs) -> miette::Result<ExitCode> {
    positive_scale(a.mass_scale)?;
    if a.seeds == 0 {
        return Err(miette::miette!("--seeds 0: give at least 1 (3 or more for confidence intervals and verdicts)"));
    }
    let s = hopper_dem::scene::load(&a.scene)?;
    let vs = compare::variants(&a.shapes, &a.engines).map_err(|e| miette::miette!("{e}"))?;
    let dir = a.out.unwrap_or_else(|| PathBuf::from("out").join(format!("compare-{}", s.file.name)));
    hopper_dem::output::prepare_dir(&dir).into_diagnostic()?;
    let (sw, note) =
        compare::sweep(&s, &vs, &dir, a.mass_scale, a.seeds, a.keep_dt).map_err(|e| miette::miette!("{e}"))?;
    if let Some(n) = note {
        eprintln!("note: {n}");
    }
    execute(&dir, sw, &a.backend, 1)
}
