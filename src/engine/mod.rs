//! The one boundary between engines and the rest: the [`Engine`] trait and the plain data that
//! crosses it ([`NewParticle`], [`Frame`], [`StepStats`], [`WallCommand`]).
//!
//! Stages, insertion, measurements and outputs see only this module; each engine keeps its
//! own state layout behind it.

pub mod motion;
pub mod rapier;
pub mod sphere;
pub mod wall_contact;

use crate::scene::schema::ContactModel;
use crate::scene::{EngineKind, Scene};
use serde::{Deserialize, Serialize};

/// Stable identity of a particle for the whole run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub struct ParticleId(pub u64);

/// A particle to insert.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NewParticle {
    /// Class id (index into `Scene::classes`).
    pub class: u16,
    /// Centre, m.
    pub position_m: [f64; 3],
    /// Velocity, m/s.
    pub velocity_m_per_s: [f64; 3],
    /// Angular velocity, rad/s.
    pub angular_velocity_rad_per_s: [f64; 3],
    /// Orientation quaternion (w, x, y, z).
    pub orientation: [f64; 4],
}

impl NewParticle {
    /// Whether position, velocity and angular velocity are all finite.
    pub fn motion_is_finite(&self) -> bool {
        self.position_m
            .iter()
            .chain(&self.velocity_m_per_s)
            .chain(&self.angular_velocity_rad_per_s)
            .all(|c| c.is_finite())
    }

    /// Whether the motion and the orientation are all finite (what a rigid body needs).
    pub fn pose_is_finite(&self) -> bool {
        self.motion_is_finite() && self.orientation.iter().all(|c| c.is_finite())
    }
}

/// What an insertion did.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
pub struct InsertReport {
    /// Particles placed.
    pub placed: usize,
    /// Particles refused (invalid data).
    pub rejected: usize,
}

/// A change to the walls, issued by a stage.
#[derive(Debug, Clone, PartialEq)]
pub enum WallCommand {
    /// Remove the wall of that name (opening a gate).
    Remove(String),
}

/// Figures of one step.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct StepStats {
    /// Particle-particle and particle-wall contacts.
    pub contacts: usize,
    /// Largest overlap over the smaller diameter of its contact, dimensionless.
    pub max_overlap_ratio: f64,
}

/// Engine-neutral snapshot of the particles, SI, struct-of-arrays; reused between calls.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Frame {
    /// Simulated time, s.
    pub time_s: f64,
    /// Particle ids.
    pub id: Vec<ParticleId>,
    /// Class ids.
    pub class: Vec<u16>,
    /// Centres, m.
    pub position_m: Vec<[f64; 3]>,
    /// Velocities, m/s.
    pub velocity_m_per_s: Vec<[f64; 3]>,
    /// Angular velocities, rad/s.
    pub angular_velocity_rad_per_s: Vec<[f64; 3]>,
    /// Orientations (w, x, y, z).
    pub orientation: Vec<[f64; 4]>,
    /// Equivalent-volume radii, m.
    pub radius_m: Vec<f64>,
    /// Masses, kg.
    pub mass_kg: Vec<f64>,
    /// Moment of inertia about the current rotation axis through the centre (isotropic for
    /// spheres), kg m², so that ½ I ω² is the rotational kinetic energy.
    pub inertia_kg_m2: Vec<f64>,
    /// Force on each wall of the scene (in scene order; zero for removed walls), N.
    pub wall_force_n: Vec<[f64; 3]>,
}

impl Frame {
    /// Number of particles.
    pub fn len(&self) -> usize {
        self.id.len()
    }

    /// Whether there are no particles.
    pub fn is_empty(&self) -> bool {
        self.id.is_empty()
    }

    /// Total mass, kg.
    pub fn total_mass_kg(&self) -> f64 {
        self.mass_kg.iter().fold(0.0, |a, b| a + b)
    }

    /// Translational plus rotational kinetic energy, J.
    pub fn kinetic_energy_j(&self) -> f64 {
        let sq = |v: &[f64; 3]| v[0] * v[0] + v[1] * v[1] + v[2] * v[2];
        (0..self.len())
            .map(|i| {
                0.5 * self.mass_kg[i] * sq(&self.velocity_m_per_s[i])
                    + 0.5 * self.inertia_kg_m2[i] * sq(&self.angular_velocity_rad_per_s[i])
            })
            .sum()
    }
}

/// Why an engine cannot go on.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum EngineError {
    /// The state blew up. Fix: usually a smaller dt or a softer material (see the message).
    #[error("unstable at step {step} (t = {time_s:.6e} s): {what}; particle {particle} at ({:.4e}, {:.4e}, {:.4e}) m. Likely cause: {cause}", position_m[0], position_m[1], position_m[2])]
    Unstable {
        /// Step number.
        step: u64,
        /// Simulated time, s.
        time_s: f64,
        /// What was found (NaN, overlap, speed).
        what: String,
        /// The particle involved.
        particle: u64,
        /// Its position, m.
        position_m: [f64; 3],
        /// The likely cause and fix.
        cause: String,
    },
    /// The scene asks for something this engine does not do. Fix: as the message says.
    #[error("engine {engine} cannot run this scene: {what}")]
    Unsupported {
        /// Engine name.
        engine: &'static str,
        /// What is missing.
        what: String,
    },
    /// A wall command named no wall. Fix: use a wall name from the scene.
    #[error("no wall named \"{0}\"")]
    NoSuchWall(String),
    /// A state snapshot could not be made or does not fit this engine and scene.
    #[error("engine {engine} state snapshot: {what}")]
    Snapshot {
        /// Engine name.
        engine: &'static str,
        /// What went wrong.
        what: String,
    },
}

/// A running simulation. Implemented by [`sphere::SphereEngine`] and [`rapier::RapierEngine`].
pub trait Engine: Send {
    /// "sphere" or "rapier", used in outputs.
    fn name(&self) -> &'static str;
    /// Largest stable time step for the current scene, s.
    fn max_stable_dt_s(&self) -> f64;
    /// Adds particles; invalid ones (non-finite data, unknown class) are rejected and counted.
    fn insert(&mut self, batch: &[NewParticle]) -> InsertReport;
    /// Removes particles by id (discharged ones); unknown ids are ignored.
    fn remove(&mut self, ids: &[ParticleId]);
    /// Applies a wall command.
    fn command(&mut self, cmd: &WallCommand) -> Result<(), EngineError>;
    /// Advances by one step of `dt_s`.
    fn step(&mut self, dt_s: f64) -> Result<StepStats, EngineError>;
    /// Simulated time, s.
    fn time_s(&self) -> f64;
    /// Steps taken.
    fn steps(&self) -> u64;
    /// Number of particles.
    fn len(&self) -> usize;
    /// Whether there are no particles.
    fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Fills `out` with the current state.
    fn frame(&self, out: &mut Frame);
    /// Bytes of simulation state the engine holds (particles and contacts).
    fn memory_bytes(&self) -> usize;
    /// The whole dynamic state (particles, contact history, walls present, clocks) as bytes,
    /// for a checkpoint. Stepping on from [`Engine::restore`] of it is bit-identical.
    fn snapshot(&self) -> Result<Vec<u8>, EngineError>;
    /// Writes [`Engine::snapshot`]'s bytes into `out`; an engine that can serialise in place
    /// overrides it, so that a checkpoint of a large charge holds no copy of its state.
    fn write_snapshot(&self, out: &mut dyn std::io::Write) -> Result<(), EngineError> {
        let bytes = self.snapshot()?;
        out.write_all(&bytes).map_err(|e| EngineError::Snapshot { engine: self.name(), what: e.to_string() })
    }
    /// Replaces the dynamic state by a [`Engine::snapshot`] of an engine built from the same
    /// scene.
    fn restore(&mut self, bytes: &[u8]) -> Result<(), EngineError>;
}

/// An engine's clock as its snapshot saves it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Clock {
    /// Simulated time, s.
    pub time_s: f64,
    /// Steps taken.
    pub steps: u64,
    /// The id the next inserted particle gets.
    pub next_id: u64,
}

/// Overlap over the smaller (equivalent) diameter above which every engine refuses a step as
/// unstable, rather than run on into nonsense.
pub const MAX_OVERLAP_RATIO: f64 = 0.5;

/// Builds the engine a scene asks for.
pub fn build(scene: &Scene) -> Result<Box<dyn Engine>, EngineError> {
    match scene.engine {
        EngineKind::Sphere => Ok(Box::new(sphere::SphereEngine::new(scene)?)),
        EngineKind::Rapier => match scene.file.contact {
            ContactModel::Dem => Ok(Box::new(rapier::dem::DemEngine::new(scene)?)),
            ContactModel::Solver => Ok(Box::new(rapier::RapierEngine::new(scene)?)),
        },
    }
}
