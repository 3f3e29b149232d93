//! The run's record: the summary written to `summary.json` (field names follow
//! `docs/DESIGN.md`) and the time-series rows of `timeseries.csv`. Plain data, so that `output`
//! writes what `run` produces without depending on it.

use crate::measure::{Discharge, Flow, Radial};
use serde::{Deserialize, Serialize};

/// A stage's kind, written in `summary.json` as in scene files.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum StageKind {
    /// Insertion (packed or pour).
    Fill,
    /// Coming to rest.
    Settle,
    /// Gate open, outflow.
    Discharge,
    /// A fixed time.
    Run,
}

impl std::fmt::Display for StageKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        std::fmt::Debug::fmt(self, f)
    }
}

/// What one stage did.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StageRecord {
    /// Stage kind.
    pub kind: StageKind,
    /// Simulated time at its start, s.
    pub start_time: f64,
    /// Simulated time at its end, s.
    pub end_time: f64,
    /// Steps taken.
    pub steps: u64,
    /// Whether it met its criterion (false: it hit its time limit).
    pub completed: bool,
    /// How it ended, in words, with the figures.
    pub ended_by: String,
    /// Particles inserted by the stage.
    pub inserted: usize,
    /// Particles the stage could not insert.
    pub rejected: usize,
}

/// One row of the time series.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Sample {
    /// Simulated time, s.
    pub time_s: f64,
    /// Stage index.
    pub stage: usize,
    /// Particles in the simulation.
    pub particles: usize,
    /// Mass in the simulation, kg.
    pub in_bin_mass_kg: f64,
    /// Mass discharged so far, kg.
    pub discharged_mass_kg: f64,
    /// Kinetic energy, J.
    pub kinetic_energy_j: f64,
    /// Largest overlap ratio of the last step.
    pub max_overlap_ratio: f64,
    /// Contacts in the last step.
    pub contacts: usize,
}

/// Mass balance, kg and counts.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MassBalance {
    /// Mass inserted, kg.
    pub inserted_kg: f64,
    /// Mass still in the simulation, kg.
    pub in_bin_kg: f64,
    /// Mass discharged through the outlet, kg.
    pub discharged_kg: f64,
    /// Mass lost below the capture plane outside a discharge, kg.
    pub escaped_kg: f64,
    /// Particles inserted.
    pub inserted: usize,
    /// Particles in the simulation.
    pub in_bin: usize,
    /// Particles discharged.
    pub discharged: usize,
    /// Particles escaped.
    pub escaped: usize,
    /// Particles that could not be inserted.
    pub rejected: usize,
}

/// Stability figures.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Stability {
    /// Largest overlap over the smaller diameter, at any step.
    pub max_overlap_ratio: f64,
    /// Particles found outside the walls that should hold them.
    pub escaped: usize,
    /// Kinetic energy at the end, J.
    pub final_kinetic_energy_j: f64,
}

/// Final state of one particle (placed-particle scenes).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ParticleState {
    /// Particle id (order of placement).
    pub id: u64,
    /// Class name.
    pub class: String,
    /// Centre, m.
    pub position: [f64; 3],
    /// Velocity, m/s.
    pub velocity: [f64; 3],
    /// Angular velocity, rad/s.
    pub angular_velocity: [f64; 3],
}

/// Everything `summary.json` holds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Scene name.
    pub scene: String,
    /// Engine name.
    pub engine: String,
    /// Particles inserted.
    pub n_particles: usize,
    /// Steps.
    pub steps: u64,
    /// Time step, s.
    pub dt: f64,
    /// Simulated time, s.
    pub simulated_time: f64,
    /// Wall-clock time, s.
    pub wall_time: f64,
    /// Particle-steps per wall-clock second.
    pub particle_steps_per_second: f64,
    /// The checkpoint this run was last resumed from, if it was.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub resumed_from: Option<String>,
    /// Stage records.
    pub stages: Vec<StageRecord>,
    /// Radial profile after the (last) fill.
    pub radial: Option<Radial>,
    /// Radial profile after the last settle.
    pub radial_after_settle: Option<Radial>,
    /// Discharge curve.
    pub discharge: Option<Discharge>,
    /// Segregation index of the discharge.
    pub segregation_index: Option<f64>,
    /// Flow continuity.
    pub discharge_rate: Option<Flow>,
    /// Mass balance.
    pub mass_balance: MassBalance,
    /// Bulk density and solid fraction after the last settle, with the column measured.
    pub bulk_density: Option<crate::measure::BulkDensity>,
    /// Stability.
    pub stability: Stability,
    /// Final particle states (placed-particle scenes only).
    pub particles: Option<Vec<ParticleState>>,
}
