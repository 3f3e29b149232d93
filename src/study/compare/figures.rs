//! The figures of a comparison: what each seed of each variant measured, and over the seeds
//! their mean, 95% confidence interval and the verdict against the variant's reference (Welch's
//! t-test, see [`crate::measure::stats`]).
//!
//! The reference of a variant is the first all-sphere variant on the same engine, or, for that
//! variant itself, the first variant of the comparison (so `sphere@rapier` against
//! `sphere@sphere` measures the engine, `coke-a@rapier` against `sphere@rapier` the shape).
//! The discharge-curve RMS of a seed is taken against the mean curve of the reference's seeds;
//! for the reference's own seeds against the mean of its other seeds (leave one out), which is
//! the seed scatter the other variants' RMS is tested against.

use super::{curve_rms, Variant};
use crate::measure::stats::{self, Difference, Sample};
use crate::measure::Discharge;
use crate::output::summary::Summary;
use crate::scene::schema::EngineChoice;
use serde::Serialize;
use std::path::PathBuf;

/// Name and unit of each figure, in table order.
pub const FIGURES: [(&str, &str); 14] = [
    ("segregation index", "-"),
    ("fines at centre", "-"),
    ("fines at wall", "-"),
    ("discharge RMS vs reference", "-"),
    ("mean rate 20-80%", "kg/s"),
    ("rate cv, 20 bins", "-"),
    ("rate cv, fixed windows", "-"),
    ("stalls", "count"),
    ("stall time", "s"),
    ("longest stall", "s"),
    ("blocked fraction", "-"),
    ("mean avalanche", "kg"),
    ("flow stopped (arch held)", "0/1"),
    ("wall time", "s"),
];

/// Index of the discharge RMS among [`FIGURES`].
const RMS: usize = 3;

/// One seed of one variant.
#[derive(Debug, Clone, Serialize)]
pub struct SeedRun {
    /// The scene's seed for this run.
    pub seed: u64,
    /// Output folder.
    pub dir: PathBuf,
    /// Particles inserted.
    pub particles: usize,
    /// Particle-steps per second.
    pub particle_steps_per_second: f64,
    /// Each figure of [`FIGURES`] (NaN where the run did not give it).
    pub figures: Vec<f64>,
    /// RMS difference of each class's discharge curve from the reference's mean curve.
    pub discharge_rms_per_class: Vec<f64>,
    /// Why the run failed (its figures are then NaN).
    pub error: Option<String>,
}

/// One figure of a variant over its seeds.
#[derive(Debug, Clone, Serialize)]
pub struct FigureStat {
    /// Figure name (see [`FIGURES`]).
    pub figure: String,
    /// Unit.
    pub unit: String,
    /// Over the seeds.
    pub sample: Sample,
    /// Against the reference's seeds (`None` for the first variant).
    pub vs_reference: Option<Difference>,
}

/// One variant of the comparison with its seeds.
#[derive(Debug, Clone, Serialize)]
pub struct Row {
    /// Variant label.
    pub variant: String,
    /// Engine that ran.
    pub engine: String,
    /// The variant its verdicts are against (itself for the first variant).
    pub reference: String,
    /// Every seed.
    pub seeds: Vec<SeedRun>,
    /// Every figure over the seeds.
    pub figures: Vec<FigureStat>,
}

impl Row {
    /// The figure named `name`.
    pub fn figure(&self, name: &str) -> Option<&FigureStat> {
        self.figures.iter().find(|f| f.figure == name)
    }

    /// Seeds that failed, with the reason.
    pub fn failures(&self) -> Vec<(u64, &str)> {
        self.seeds.iter().filter_map(|s| s.error.as_deref().map(|e| (s.seed, e))).collect()
    }
}

use crate::study::status::Outcome;

/// The figures of one summary, the RMS left for later.
fn figures_of(s: &Summary) -> Vec<f64> {
    let nan = f64::NAN;
    let fines = |b: usize| s.radial.as_ref().and_then(|r| r.mass_fraction.get(b).map(|row| row[0])).unwrap_or(nan);
    let n_bins = s.radial.as_ref().map_or(0, |r| r.mass_fraction.len());
    let f = s.discharge_rate.as_ref();
    let flow = |g: &dyn Fn(&crate::measure::Flow) -> f64| f.map_or(nan, g);
    vec![
        s.segregation_index.unwrap_or(nan),
        fines(0),
        if n_bins > 0 { fines(n_bins - 1) } else { nan },
        nan,
        flow(&|f| f.mean),
        flow(&|f| f.cv),
        flow(&|f| f.cv_windows.unwrap_or(nan)),
        flow(&|f| f.stalls as f64),
        flow(&|f| f.stall_total_s),
        flow(&|f| f.longest_stall_s),
        flow(&|f| f.blocked_fraction),
        flow(&|f| f.mean_avalanche_kg),
        flow(&|f| if f.flow_stopped { 1.0 } else { 0.0 }),
        s.wall_time,
    ]
}

/// The mean of discharge curves, sampled at the first one's discharged fractions.
pub fn mean_curve(curves: &[&Discharge]) -> Option<Discharge> {
    let first = *curves.first()?;
    let mut m = first.clone();
    for (k, &x) in first.discharged_fraction.iter().enumerate() {
        for c in 0..first.classes.len() {
            m.mass_fraction[k][c] = curves.iter().map(|d| super::interp(d, c, x)).sum::<f64>() / curves.len() as f64;
        }
    }
    Some(m)
}

/// Index of each variant's reference (see the module docs).
pub fn references(vs: &[Variant]) -> Vec<usize> {
    let spheres = |v: &Variant| v.shapes.iter().all(|(_, s)| s == "sphere");
    (0..vs.len())
        .map(|i| match vs.iter().position(|v| v.engine == vs[i].engine && spheres(v)) {
            Some(r) if r != i => r,
            _ => 0,
        })
        .collect()
}

/// The rows: `done[i][k]` is seed `seeds[k]` of variant `i`.
pub fn rows(vs: &[Variant], seeds: &[u64], done: &[Vec<Outcome>], dirs: &[Vec<PathBuf>]) -> Vec<Row> {
    let refs = references(vs);
    let curves = |i: usize| -> Vec<Option<&Discharge>> {
        done[i].iter().map(|d| d.as_ref().ok().and_then(|(s, _)| s.discharge.as_ref())).collect()
    };
    let mut out: Vec<Row> = vs
        .iter()
        .enumerate()
        .map(|(i, v)| {
            let own = curves(i);
            let theirs = curves(refs[i]);
            let runs = done[i]
                .iter()
                .zip(seeds)
                .zip(&dirs[i])
                .enumerate()
                .map(|(k, ((d, &seed), dir))| {
                    let (s, _) = match d {
                        Ok(x) => x,
                        Err(e) => return failed(seed, dir.clone(), e.clone()),
                    };
                    // Leave this seed out when the reference is the variant itself.
                    let others: Vec<&Discharge> = theirs
                        .iter()
                        .enumerate()
                        .filter(|(j, _)| !(refs[i] == i && *j == k))
                        .filter_map(|(_, c)| *c)
                        .collect();
                    let rms: Vec<f64> = match (mean_curve(&others), own[k]) {
                        (Some(a), Some(b)) => (0..a.classes.len()).map(|c| curve_rms(&a, b, c)).collect(),
                        _ => vec![],
                    };
                    let mut figures = figures_of(s);
                    figures[RMS] = if rms.is_empty() { f64::NAN } else { rms.iter().sum::<f64>() / rms.len() as f64 };
                    SeedRun {
                        seed,
                        dir: dir.clone(),
                        particles: s.n_particles,
                        particle_steps_per_second: s.particle_steps_per_second,
                        figures,
                        discharge_rms_per_class: rms,
                        error: None,
                    }
                })
                .collect();
            Row {
                variant: v.label.clone(),
                engine: if v.engine == EngineChoice::Rapier { "rapier" } else { "sphere" }.into(),
                reference: vs[refs[i]].label.clone(),
                seeds: runs,
                figures: vec![],
            }
        })
        .collect();
    let samples: Vec<Vec<Sample>> = out
        .iter()
        .map(|r| {
            (0..FIGURES.len())
                .map(|f| stats::sample(&r.seeds.iter().map(|s| s.figures[f]).collect::<Vec<_>>()))
                .collect()
        })
        .collect();
    for (i, row) in out.iter_mut().enumerate() {
        row.figures = FIGURES
            .iter()
            .enumerate()
            .map(|(f, (name, unit))| FigureStat {
                figure: name.to_string(),
                unit: unit.to_string(),
                sample: samples[i][f].clone(),
                vs_reference: (i != 0).then(|| stats::welch(&samples[i][f], &samples[refs[i]][f])),
            })
            .collect();
    }
    out
}

/// The one constructor of a seed that failed.
fn failed(seed: u64, dir: PathBuf, error: String) -> SeedRun {
    SeedRun {
        seed,
        dir,
        particles: 0,
        particle_steps_per_second: f64::NAN,
        figures: vec![f64::NAN; FIGURES.len()],
        discharge_rms_per_class: vec![],
        error: Some(error),
    }
}
