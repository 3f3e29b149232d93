//! The run driver: the only code that holds both an [`Engine`] and the outputs. It places the
//! scene's particles, runs the stages in order, samples the time series, guards against
//! instability and energy growth, and assembles the [`Summary`].

pub mod checkpoint;
mod guard;
mod progress;
mod stages;

use crate::engine::{self, Engine, EngineError, Frame};
use crate::geometry::Wall;
use crate::measure;
use crate::output::summary::{MassBalance, ParticleState, Stability, StageKind, Summary};
use crate::scene::schema::StageSpec;
use crate::scene::Scene;
use rand::SeedableRng;
use rand_pcg::Pcg64;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

/// Set by the Ctrl-C / SIGTERM handler (see `cli`): the run writes a checkpoint at the next
/// step boundary and stops with [`RunError::Interrupted`].
pub static INTERRUPT: AtomicBool = AtomicBool::new(false);

/// Interval between ParaView frames when the scene does not set `output.frame_every`, s.
pub const DEFAULT_FRAME_EVERY_S: f64 = 0.05;
/// Half side of a plane wall as drawn in the frames, m.
pub const VTK_PLANE_SPAN_M: f64 = 0.25;

/// Wall time between checkpoints a run writes without being asked, s: an hours-long run
/// killed by accident loses at most this much work, and a run shorter than it writes none.
pub const AUTO_CHECKPOINT_WALL_S: f64 = 600.0;

/// How to run.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// Print no progress lines.
    pub quiet: bool,
    /// Write ParaView frames into this folder (`DIR/vtk`), every `output.frame_every`.
    pub vtk_dir: Option<PathBuf>,
    /// The run's output folder: checkpoints go to `DIR/checkpoints` (every
    /// `checkpoint_every_s`, and when the run is interrupted). `None`: no checkpoints.
    pub run_dir: Option<PathBuf>,
    /// Interval between checkpoints, s of simulated time (overrides `output.checkpoint_every`;
    /// given to [`resume`], it also replaces the saved schedule).
    pub checkpoint_every_s: Option<f64>,
    /// Stop as if interrupted at the first step boundary at or after this simulated time, s.
    pub stop_at_s: Option<f64>,
    /// Also checkpoint whenever this much wall time has passed since the last checkpoint (or
    /// the start), s; `None`: only by simulated time. Needs `run_dir`.
    pub checkpoint_wall_s: Option<f64>,
}

impl Default for RunOptions {
    fn default() -> Self {
        Self {
            quiet: false,
            vtk_dir: None,
            run_dir: None,
            checkpoint_every_s: None,
            stop_at_s: None,
            checkpoint_wall_s: Some(AUTO_CHECKPOINT_WALL_S),
        }
    }
}

/// Why a run stopped early.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The engine failed (unstable, unsupported).
    #[error(transparent)]
    Engine(#[from] EngineError),
    /// A frame could not be written. Fix: as the message says (path, permissions, space).
    #[error(transparent)]
    Output(#[from] crate::output::OutputError),
    /// Stopped by Ctrl-C, SIGTERM or `stop_at_s`, with a checkpoint to resume from.
    #[error("interrupted at t = {time_s:.6e} s (step {step}); {}", match checkpoint {
        Some(p) => format!("checkpoint {} written; continue with `hopper-dem resume {}`", p.display(), p.parent().and_then(Path::parent).unwrap_or(Path::new(".")).display()),
        None => "no checkpoint (the run has no output folder)".to_string(),
    })]
    Interrupted {
        /// Simulated time, s.
        time_s: f64,
        /// Step.
        step: u64,
        /// The checkpoint written.
        checkpoint: Option<PathBuf>,
    },
    /// A particle moves faster than the scene's energy allows: the integration is unstable.
    #[error("unstable at step {step} (t = {time_s:.6e} s): particle {particle} at ({:.4e}, {:.4e}, {:.4e}) m moves at {speed_m_per_s:.3e} m/s, above the {bound_m_per_s:.3e} m/s that a fall through the whole scene could give it. Likely cause: dt too large for the contact stiffness (lower dt or shear_modulus; see `hopper-dem check`)", position_m[0], position_m[1], position_m[2])]
    TooFast {
        /// Simulated time, s.
        time_s: f64,
        /// Step.
        step: u64,
        /// The particle.
        particle: u64,
        /// Its position, m.
        position_m: [f64; 3],
        /// Its speed, m/s.
        speed_m_per_s: f64,
        /// The bound, m/s.
        bound_m_per_s: f64,
    },
    /// A particle left every wall that should hold it in a scene where that fails the run.
    #[error("particle {particle} escaped at t = {time_s:.6e} s (stage {stage}) at ({:.4e}, {:.4e}, {:.4e}) m: it went through a wall or out of the walls' reach. Likely cause: dt too large for the wall contacts, or a wall thinner than a step's travel; lower dt (see `hopper-dem check`)", position_m[0], position_m[1], position_m[2])]
    Escaped {
        /// Simulated time, s.
        time_s: f64,
        /// Stage index.
        stage: usize,
        /// The particle.
        particle: u64,
        /// Where it was found, m.
        position_m: [f64; 3],
    },
    /// Mechanical energy grew with no input: the integration is unstable.
    #[error("unstable at t = {time_s:.6e} s (stage {stage}): kinetic + potential energy grew by {growth_j:.3e} J above its lowest value since the last particle or wall change ({reference_j:.3e} J), more than the kinetic energy that contacts could have stored. Likely cause: dt too large or contacts too stiff for it; lower dt (see `hopper-dem check`)")]
    EnergyGrowth {
        /// Simulated time, s.
        time_s: f64,
        /// Stage index.
        stage: usize,
        /// Growth, J.
        growth_j: f64,
        /// Energy at the reference point, J.
        reference_j: f64,
    },
}

pub use crate::output::summary::Sample;

/// A run in progress.
pub struct Runner<'a> {
    pub(crate) scene: &'a Scene,
    pub(crate) engine: Box<dyn Engine>,
    pub(crate) frame: Frame,
    /// What the run has done so far, as a checkpoint holds it.
    pub(crate) st: checkpoint::RunnerState,
    pub(crate) walls: Vec<Option<Wall>>,
    pub(crate) dt_s: f64,
    pub(crate) sample_every_s: f64,
    pub(crate) started: Instant,
    /// When the last checkpoint was written (or this leg started), for `checkpoint_wall_s`.
    pub(crate) checkpoint_clock: Instant,
    pub(crate) progress: progress::Progress,
    pub(crate) cursor: Option<stages::Cursor>,
    pub(crate) vtk: Option<crate::output::vtk::VtkWriter>,
    pub(crate) opts: RunOptions,
    /// Wall time of the run's earlier legs (before a resume), s.
    pub(crate) wall_time_before_s: f64,
    /// The last checkpoint written or resumed from.
    pub(crate) last_checkpoint: Option<PathBuf>,
    /// The checkpoint this leg of the run started from.
    pub(crate) resumed_from: Option<PathBuf>,
    /// Lateral extent of the walls (x_min, x_max, y_min, y_max) widened by two largest
    /// diameters, m; a particle outside it has escaped. `None` when a wall is unbounded.
    pub(crate) reach_m: Option<[f64; 4]>,
    /// Speed above which a particle means an unstable run, m/s.
    pub(crate) speed_bound_m_per_s: f64,
}

/// What a finished run leaves: its summary, time series and final frame.
pub struct Outcome {
    /// The summary (summary.json).
    pub summary: Summary,
    /// The time series (timeseries.csv).
    pub samples: Vec<Sample>,
    /// The particles at the end.
    pub frame: Frame,
}

/// Runs a scene to the end.
pub fn run(scene: &Scene, opts: &RunOptions) -> Result<Outcome, RunError> {
    run_keep(scene, opts).map(|(o, _)| o)
}

/// Runs a scene to the end and hands back the engine too (benchmarks go on stepping it).
pub fn run_keep(scene: &Scene, opts: &RunOptions) -> Result<(Outcome, Box<dyn Engine>), RunError> {
    let engine = engine::build(scene)?;
    let mut r = Runner::new(scene, engine, opts.clone());
    r.open_vtk()?;
    r.place_particles();
    r.drive()
}

/// Resumes from the newest checkpoint in `opts.run_dir` if it holds this very scene, else
/// starts afresh (deleting checkpoints of another scene). For sweeps: an interrupted variant
/// goes on where it stopped.
pub fn run_or_resume(scene: &Scene, opts: &RunOptions) -> Result<Outcome, RunError> {
    if let Some(dir) = &opts.run_dir {
        let same = ron::ser::to_string_pretty(&scene.file, ron::ser::PrettyConfig::default()).ok();
        let files = checkpoint::list(dir);
        for f in &files {
            match checkpoint::load(f) {
                Ok(c) if same.as_deref() == Some(c.scene_ron.as_str()) => {
                    return resume(scene, c, f.clone(), opts).map(|(o, _)| o);
                }
                _ => {}
            }
        }
        for f in files {
            let _ = std::fs::remove_file(f);
        }
    }
    run(scene, opts)
}

/// Goes on with a run from a checkpoint (`scene` is the one it holds, see
/// [`checkpoint::Checkpoint::scene_ron`]).
pub fn resume(
    scene: &Scene,
    ckpt: checkpoint::Checkpoint<'static>,
    from: PathBuf,
    opts: &RunOptions,
) -> Result<(Outcome, Box<dyn Engine>), RunError> {
    let mut engine = engine::build(scene)?;
    if engine.name() != ckpt.engine {
        return Err(RunError::Engine(EngineError::Snapshot {
            engine: engine.name(),
            what: format!("the checkpoint was written by the {} engine", ckpt.engine),
        }));
    }
    engine.restore(&ckpt.engine_state)?;
    let mut r = Runner::new(scene, engine, opts.clone());
    r.open_vtk()?;
    r.restore_state(ckpt);
    if let Some(e) = opts.checkpoint_every_s.filter(|e| *e > 0.0) {
        // An interval given to the resume replaces the saved schedule: checkpoints at its
        // multiples of simulated time from here on.
        r.st.next_checkpoint_s = ((r.engine.time_s() / e).floor() + 1.0) * e;
    }
    r.resumed_from = Some(from.clone());
    r.last_checkpoint = Some(from);
    r.drive()
}

impl Runner<'_> {
    fn open_vtk(&mut self) -> Result<(), RunError> {
        if let Some(dir) = &self.opts.vtk_dir {
            let every = self.scene.file.output.frame_every.unwrap_or(DEFAULT_FRAME_EVERY_S);
            self.vtk = Some(crate::output::vtk::VtkWriter::new(dir, self.scene, every)?);
        }
        Ok(())
    }

    /// Runs the stages from where the runner stands to the end.
    fn drive(mut self) -> Result<(Outcome, Box<dyn Engine>), RunError> {
        if let Err(e) = self.stages_to_end() {
            self.progress.finish();
            // What was measured up to the failure stays (an interruption has its checkpoint).
            if let (Some(dir), false) = (&self.opts.run_dir, matches!(e, RunError::Interrupted { .. })) {
                let _ = crate::output::write_timeseries(&dir.join("timeseries-until-failure.csv"), &self.st.samples);
            }
            return Err(e);
        }
        // The end state, unless a frame was just written at this time.
        if self.vtk.as_ref().is_some_and(|w| w.last_time_s() != Some(self.engine.time_s())) {
            self.write_frame()?;
        }
        self.progress.finish();
        let summary = self.summary();
        Ok((Outcome { summary, samples: self.st.samples, frame: self.frame }, self.engine))
    }

    fn stages_to_end(&mut self) -> Result<(), RunError> {
        let n_stages = self.scene.file.stages.len();
        while self.st.stage < n_stages {
            let mut c = match self.cursor.take() {
                Some(c) => c,
                None => {
                    self.st.stage_t0_s = self.engine.time_s();
                    self.begin_stage(self.st.stage)?
                }
            };
            loop {
                if let Some(rec) = self.tick(&mut c)? {
                    self.st.records.push(rec);
                    break;
                }
                self.between_steps(&c)?;
            }
            self.st.stage += 1;
        }
        Ok(())
    }

    /// At a step boundary: a checkpoint when one is due or the run is asked to stop.
    fn between_steps(&mut self, c: &stages::Cursor) -> Result<(), RunError> {
        let t = self.engine.time_s();
        let stop = INTERRUPT.load(Ordering::Relaxed) || self.opts.stop_at_s.is_some_and(|s| t >= s);
        let every = self.opts.checkpoint_every_s.or(self.scene.file.output.checkpoint_every);
        let due = every.is_some_and(|_| t + 1e-12 >= self.st.next_checkpoint_s);
        let wall_due = self.opts.run_dir.is_some()
            && self.opts.checkpoint_wall_s.is_some_and(|w| self.checkpoint_clock.elapsed().as_secs_f64() >= w);
        if !(due || wall_due || stop) {
            return Ok(());
        }
        if let Some(e) = every.filter(|e| *e > 0.0) {
            while self.st.next_checkpoint_s <= t + 1e-12 {
                self.st.next_checkpoint_s += e;
            }
        }
        if self.opts.run_dir.is_some() {
            self.write_checkpoint(c)?;
            self.checkpoint_clock = Instant::now();
        }
        if stop {
            self.progress.finish();
            return Err(RunError::Interrupted {
                time_s: t,
                step: self.engine.steps(),
                checkpoint: self.last_checkpoint.clone(),
            });
        }
        Ok(())
    }

    /// Wall time of the whole run so far, all legs, s.
    fn wall_time_s(&self) -> f64 {
        self.wall_time_before_s + self.started.elapsed().as_secs_f64()
    }
}

impl<'a> Runner<'a> {
    /// A runner over an engine built for the scene.
    pub fn new(scene: &'a Scene, engine: Box<dyn Engine>, opts: RunOptions) -> Runner<'a> {
        let sample_every_s = scene.file.output.every.unwrap_or(0.01);
        let quiet = opts.quiet;
        let mut r = Runner {
            scene,
            engine,
            frame: Frame::default(),
            st: checkpoint::RunnerState::new(Pcg64::seed_from_u64(scene.file.seed)),
            walls: scene.file.walls.iter().map(crate::scene::schema::WallSpec::wall).collect(),
            dt_s: scene.dt_s,
            sample_every_s,
            progress: progress::Progress::new(quiet),
            started: Instant::now(),
            checkpoint_clock: Instant::now(),
            vtk: None,
            cursor: None,
            opts,
            wall_time_before_s: 0.0,
            last_checkpoint: None,
            resumed_from: None,
            reach_m: guard::wall_reach(scene),
            speed_bound_m_per_s: f64::INFINITY,
        };
        r.speed_bound_m_per_s = guard::speed_bound_m_per_s(scene, r.capture_z(None));
        r
    }

    /// Writes a ParaView frame of the current state.
    pub(crate) fn write_frame(&mut self) -> Result<(), RunError> {
        self.engine.frame(&mut self.frame);
        if let Some(w) = &mut self.vtk {
            w.write(&self.frame, &self.walls, VTK_PLANE_SPAN_M)?;
        }
        Ok(())
    }

    /// Active analytic walls (for insertion checks).
    pub(crate) fn active_walls(&self) -> Vec<Wall> {
        self.walls.iter().flatten().cloned().collect()
    }

    fn place_particles(&mut self) {
        let batch: Vec<engine::NewParticle> = self
            .scene
            .file
            .particles
            .iter()
            .map(|p| engine::NewParticle {
                class: self.scene.class_id(&p.class).unwrap_or(0) as u16,
                position_m: p.position,
                velocity_m_per_s: p.velocity,
                angular_velocity_rad_per_s: p.angular_velocity,
                orientation: [1.0, 0.0, 0.0, 0.0],
            })
            .collect();
        self.insert(&batch);
    }

    /// Inserts particles and books them; resets the energy reference (an input).
    pub(crate) fn insert(&mut self, batch: &[engine::NewParticle]) {
        if batch.is_empty() {
            return;
        }
        let rep = self.engine.insert(batch);
        let mass: f64 = batch.iter().map(|p| self.scene.classes[p.class as usize].mass_kg).sum();
        self.st.inserted += rep.placed;
        self.st.inserted_kg += mass;
        self.st.rejected += rep.rejected;
        self.st.energy_ref = None;
    }

    /// One step, with bookkeeping.
    pub(crate) fn step(&mut self) -> Result<(), RunError> {
        let n = self.engine.len();
        let stats = self.engine.step(self.dt_s)?;
        self.st.particle_steps += n as f64;
        self.st.max_overlap_ratio = self.st.max_overlap_ratio.max(stats.max_overlap_ratio);
        self.st.last_stats = stats;
        if self.engine.time_s() + 1e-12 >= self.st.next_sample_s {
            self.sample();
            self.st.next_sample_s += self.sample_every_s;
        }
        if self.vtk.as_ref().is_some_and(|w| w.due(self.engine.time_s())) {
            self.write_frame()?;
        }
        Ok(())
    }

    /// Refreshes the frame and records a time-series row.
    pub(crate) fn sample(&mut self) {
        self.engine.frame(&mut self.frame);
        let row = Sample {
            time_s: self.engine.time_s(),
            stage: self.st.stage,
            particles: self.frame.len(),
            in_bin_mass_kg: self.frame.total_mass_kg(),
            discharged_mass_kg: self.st.discharged.iter().map(|d| d.mass_kg).fold(0.0, |a, b| a + b),
            kinetic_energy_j: self.frame.kinetic_energy_j(),
            max_overlap_ratio: self.st.last_stats.max_overlap_ratio,
            contacts: self.st.last_stats.contacts,
        };
        self.st.samples.push(row);
        self.progress();
    }

    fn progress(&mut self) {
        let Some(row) = self.st.samples.last() else { return };
        let st = &self.scene.file.stages[row.stage];
        let elapsed = row.time_s - self.st.stage_t0_s;
        let fraction = match st {
            StageSpec::Fill { .. } => {
                let total: f64 = self.scene.classes.iter().map(|c| c.fill_count as f64 * c.mass_kg).sum();
                if total > 0.0 {
                    self.st.inserted_kg / total
                } else {
                    1.0
                }
            }
            StageSpec::Settle { max_time, .. } => elapsed / max_time,
            StageSpec::Discharge { .. } => {
                if self.st.inserted_kg > 0.0 {
                    row.discharged_mass_kg / self.st.inserted_kg
                } else {
                    1.0
                }
            }
            StageSpec::Run { time } => elapsed / time,
        };
        self.progress.update(&progress::Status {
            stage: row.stage,
            kind: stages::stage_name(st),
            fraction,
            time_s: row.time_s,
            particles: row.particles,
            discharged_kg: row.discharged_mass_kg,
            kinetic_energy_j: row.kinetic_energy_j,
        });
    }

    fn summary(&mut self) -> Summary {
        self.engine.frame(&mut self.frame);
        let wall_time = self.wall_time_s();
        let s = self.scene;
        let placed = !s.file.particles.is_empty();
        let classes: Vec<String> = s.classes.iter().map(|c| c.name.clone()).collect();
        let discharge =
            measure::discharge_curve(&self.st.discharged, s.classes.len(), s.file.measure.discharge_samples, &classes);
        let feed = measure::feed_fractions(s);
        let segregation_index = discharge.as_ref().map(|d| measure::segregation_index(d, &feed));
        let m = &s.file.measure;
        let flow =
            measure::flow_continuity(&self.st.discharged, self.dt_s, m.stall_threshold, m.rate_window).map(|f| {
                let stopped = self
                    .st
                    .records
                    .iter()
                    .any(|r| r.kind == StageKind::Discharge && r.ended_by.starts_with(stages::FLOW_STOPPED));
                measure::Flow { flow_stopped: stopped, ..f }
            });
        let escaped_mass: f64 = self.st.escaped.iter().map(|d| d.mass_kg).fold(0.0, |a, b| a + b);
        Summary {
            scene: s.file.name.clone(),
            engine: self.engine.name().to_string(),
            n_particles: self.st.inserted,
            steps: self.engine.steps(),
            dt: self.dt_s,
            simulated_time: self.engine.time_s(),
            wall_time,
            particle_steps_per_second: self.st.particle_steps / wall_time.max(1e-9),
            resumed_from: self.resumed_from.as_ref().map(|p| p.display().to_string()),
            stages: self.st.records.clone(),
            radial: self.st.radial_after_fill.clone(),
            radial_after_settle: self.st.radial_after_settle.clone(),
            discharge,
            segregation_index,
            discharge_rate: flow,
            mass_balance: MassBalance {
                inserted_kg: self.st.inserted_kg,
                in_bin_kg: self.frame.total_mass_kg(),
                discharged_kg: self.st.discharged.iter().map(|d| d.mass_kg).fold(0.0, |a, b| a + b),
                escaped_kg: escaped_mass,
                inserted: self.st.inserted,
                in_bin: self.frame.len(),
                discharged: self.st.discharged.len(),
                escaped: self.st.escaped.len(),
                rejected: self.st.rejected,
            },
            bulk_density: self.st.bulk_density,
            stability: Stability {
                max_overlap_ratio: self.st.max_overlap_ratio,
                escaped: self.st.escaped.len(),
                final_kinetic_energy_j: self.frame.kinetic_energy_j(),
            },
            // Listed by id, which is placement order (the engine may renumber internally).
            particles: placed.then(|| {
                let mut v: Vec<ParticleState> = (0..self.frame.len())
                    .map(|i| ParticleState {
                        id: self.frame.id[i].0,
                        class: classes[self.frame.class[i] as usize].clone(),
                        position: self.frame.position_m[i],
                        velocity: self.frame.velocity_m_per_s[i],
                        angular_velocity: self.frame.angular_velocity_rad_per_s[i],
                    })
                    .collect();
                v.sort_by_key(|p| p.id);
                v
            }),
        }
    }
}
