//! `tradeoff`: the speed knobs each turned alone from the most accurate setting, written as a
//! sweep folder and run here or on Slurm (see [`super::sweep`]).

use super::sweep::{execute, positive_scale, Backend};
use clap::builder::TypedValueParser as _;
use clap::Args;
use hopper_dem::study::tradeoff::{self, Knob};
use miette::IntoDiagnostic;
use std::path::PathBuf;
use std::process::ExitCode;

/// `tradeoff`'s arguments.
#[derive(Debug, Args)]
pub struct TradeoffArgs {
    /// Scene file (RON).
    pub scene: PathBuf,
    /// Output folder, the sweep folder (default: out/tradeoff-<scene name>).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Scale the charge (total_mass or counts) by this factor, e.g. 0.05 for a quick sweep.
    #[arg(long, default_value_t = 1.0)]
    pub mass_scale: f64,
    /// Knobs to sweep (default: all).
    #[arg(long, value_delimiter = ',', value_parser = knob_parser())]
    pub only: Vec<Knob>,
    /// Seeds of the reference (the scene's, +1, ...): the reseeded references are the
    /// noise floor, the seed scatter of every error measure.
    #[arg(long, default_value_t = 2)]
    pub seeds: usize,
    /// Where the runs go.
    #[command(flatten)]
    pub backend: Backend,
}

/// `tradeoff`.
pub fn cmd(a: TradeoffArgs) -> miette::Result<ExitCode> {
    positive_scale(a.mass_scale)?;
    let s = hopper_dem::scene::load(&a.scene)?;
    let dir = a.out.unwrap_or_else(|| PathBuf::from("out").join(format!("tradeoff-{}", s.file.name)));
    hopper_dem::output::prepare_dir(&dir).into_diagnostic()?;
    let vs = tradeoff::variants(&s, &dir, a.mass_scale, &a.only, a.seeds).map_err(|e| miette::miette!("{e}"))?;
    let cores = std::thread::available_parallelism().map_or(2, |n| n.get());
    execute(&dir, tradeoff::sweep(&s, vs, a.mass_scale), &a.backend, cores)
}

/// Parses a knob `--only` may sweep, listing them in `--help` and in the error.
fn knob_parser() -> impl clap::builder::TypedValueParser<Value = Knob> {
    clap::builder::PossibleValuesParser::new(tradeoff::SWEEPABLE.map(Knob::name))
        .map(|name| tradeoff::SWEEPABLE.into_iter().find(|k| k.name() == name).expect("a listed knob"))
}
