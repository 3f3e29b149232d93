//! The stages: Fill (packed or pour), Settle, Discharge, Run. Each stage is a [`Cursor`] that
//! the driver advances one step at a time, so that everything a stage has done so far lives in
//! data a checkpoint can hold. A stage returns a record of what it did; one that hits its time
//! limit says so in the record instead of failing silently.

use super::{RunError, Runner};
use crate::engine::WallCommand;
use crate::insert::{self, pour::Pour, Occupancy};
use crate::measure;
use crate::output::summary::{StageKind, StageRecord};
use crate::scene::schema::{DischargeUntil, FillSource, InletBound, SettleUntil, StageSpec, WallSpec};
use serde::{Deserialize, Serialize};

/// Simulated time between checks of stage criteria, energy and the capture plane, s.
pub const CHECK_INTERVAL_S: f64 = 1.0e-3;

/// Seconds without outflow (with the charge at rest) after which a discharge counts as stopped.
pub const STALL_TIMEOUT_S: f64 = 0.5;

/// How the record of a discharge that stopped with particles at rest begins.
pub const FLOW_STOPPED: &str = "flow stopped";

/// The stage's kind.
pub fn stage_kind(s: &StageSpec) -> StageKind {
    match s {
        StageSpec::Fill { .. } => StageKind::Fill,
        StageSpec::Settle { .. } => StageKind::Settle,
        StageSpec::Discharge { .. } => StageKind::Discharge,
        StageSpec::Run { .. } => StageKind::Run,
    }
}

/// The stage's kind as written in scene files.
pub fn stage_name(s: &StageSpec) -> &'static str {
    match stage_kind(s) {
        StageKind::Fill => "Fill",
        StageKind::Settle => "Settle",
        StageKind::Discharge => "Discharge",
        StageKind::Run => "Run",
    }
}

/// Where a stage stands: its start, the steps it has taken in its current phase, and the
/// phase's own state.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Cursor {
    /// Stage index.
    pub stage: usize,
    /// Simulated time at the stage's start, s.
    t0_s: f64,
    /// Engine steps at the stage's start.
    steps_at_start: u64,
    /// Particles inserted before the stage.
    inserted_at_start: usize,
    /// Placements refused before the stage.
    rejected_at_start: usize,
    /// Steps taken in the current phase.
    phase_steps: u64,
    phase: Phase,
}

/// The phase of a stage and what it carries between steps.
#[derive(Debug, Clone, Serialize, Deserialize)]
enum Phase {
    /// `Run`: `n` steps in all.
    Run { n: u64 },
    /// A pour stream inserting.
    Pour { pour: Box<Pour>, limit_s: f64, event_steps: u64 },
    /// The stream is in; `n` steps for the last of it to land.
    Land { pour: Box<Pour>, n: u64 },
    /// `Settle`: the kinetic energy per unit mass at the last check, J/kg.
    Settle { ke_per_kg: f64 },
    /// `Discharge`: the charge at the gate's opening, kg, and the last outflow time, s.
    Discharge { charge_kg: f64, last_out_s: f64 },
    /// Finished (a packed fill finishes at once).
    Done { completed: bool, ended_by: String },
}

/// What a phase checks every check interval, besides refreshing the frame.
struct Checks {
    /// Particles below this height are captured, m.
    z_cap: f64,
    /// Particles below the plane are booked as the discharge's outflow (else as escaped).
    discharging: bool,
    /// The energy guard runs.
    energy: bool,
}

/// The settle criterion: the kinetic energy per unit mass is below the limit and has fallen since
/// the check before (or is exactly zero). A charge placed at rest in the air starts below any
/// limit, but while it falls freely its kinetic energy rises from check to check, so it counts as
/// settled only once it has landed and the energy it gained has been dissipated again.
pub fn at_rest(ke_per_kg: f64, previous_ke_per_kg: f64, limit: f64) -> bool {
    ke_per_kg < limit && (ke_per_kg < previous_ke_per_kg || ke_per_kg == 0.0)
}

/// Lowest point of the scene's walls, m (for the default capture plane).
fn lowest_wall_z(walls: &[WallSpec]) -> Option<f64> {
    walls
        .iter()
        .filter_map(|w| match w {
            WallSpec::Plane { point, .. } => Some(point[2]),
            WallSpec::Box { min, .. } => Some(min[2]),
            WallSpec::Cylinder { z_min, .. } => Some(*z_min),
            WallSpec::Cone { z_bottom, .. } => Some(*z_bottom),
            WallSpec::Disk { center, .. } => Some(center[2]),
            WallSpec::Mesh { data: Some(m), .. } => Some(m.bounds().0.z),
            WallSpec::Mesh { .. } | WallSpec::PwHopper { .. } => None,
        })
        .reduce(f64::min)
}

impl Runner<'_> {
    fn check_steps(&self) -> u64 {
        ((CHECK_INTERVAL_S / self.dt_s).round() as u64).max(1)
    }

    /// Bounding over equivalent radius per class (1 for spheres): insertion keeps hulls apart
    /// by their bounding spheres.
    fn bound_factors(&self) -> Vec<f64> {
        self.scene.classes.iter().map(|c| c.bounding_radius_m() / c.radius_m()).collect()
    }

    fn d_max(&self) -> f64 {
        self.scene.classes.iter().map(|c| c.diameter_m).fold(0.0, f64::max)
    }

    /// Default capture plane: two largest diameters below the lowest wall.
    pub(crate) fn capture_z(&self, given: Option<f64>) -> f64 {
        given.unwrap_or_else(|| lowest_wall_z(&self.scene.file.walls).unwrap_or(f64::NEG_INFINITY) - 2.0 * self.d_max())
    }

    /// Starts stage `k`: what happens before its first step (a packed fill happens whole).
    pub(crate) fn begin_stage(&mut self, k: usize) -> Result<Cursor, RunError> {
        let scene = self.scene;
        let st = &scene.file.stages[k];
        let t0_s = self.engine.time_s();
        let (inserted_at_start, rejected_at_start) = (self.st.inserted, self.st.rejected);
        let phase = match st {
            StageSpec::Run { time } => Phase::Run { n: (time / self.dt_s).round() as u64 },
            StageSpec::Fill { source: FillSource::Packed { region }, .. } => {
                let rejected = self.packed_fill(region.clone());
                let placed = self.st.inserted - inserted_at_start;
                Phase::Done {
                    completed: rejected == 0,
                    ended_by: format!("packed {placed} particles, {rejected} found no room"),
                }
            }
            StageSpec::Fill { source: FillSource::Pour { center, radius, mass_rate, speed, bound }, max_time } => {
                let classes = self
                    .scene
                    .classes
                    .iter()
                    .enumerate()
                    .map(|(i, c)| (i as u16, c.bounding_radius_m(), c.mass_kg, c.fill_count))
                    .collect();
                let g = self.scene.file.gravity_m_per_s2();
                let centres = *bound == InletBound::Centres;
                let mut pour = Pour::new(*center, *radius, centres, *mass_rate, *speed, g, classes);
                pour.bound_factor = self.bound_factors();
                let total: f64 = self.scene.classes.iter().map(|c| c.fill_count as f64 * c.mass_kg).sum();
                let limit_s = max_time.unwrap_or(2.0 * total / mass_rate + 1.0);
                let event_steps = ((pour.interval_s / self.dt_s).floor() as u64).max(1);
                Phase::Pour { pour: Box::new(pour), limit_s, event_steps }
            }
            StageSpec::Settle { .. } => {
                self.engine.frame(&mut self.frame);
                Phase::Settle { ke_per_kg: self.frame_ke_per_kg() }
            }
            StageSpec::Discharge { open, .. } => {
                for name in open {
                    self.engine.command(&WallCommand::Remove(name.clone()))?;
                    if let Some(i) = self.scene.file.walls.iter().position(|w| w.name() == name) {
                        self.walls[i] = None;
                    }
                }
                self.st.energy_ref = None;
                self.engine.frame(&mut self.frame);
                let charge_kg = self.frame.total_mass_kg() + self.st.discharged.iter().map(|d| d.mass_kg).sum::<f64>();
                Phase::Discharge { charge_kg, last_out_s: t0_s }
            }
        };
        Ok(Cursor {
            stage: k,
            t0_s,
            steps_at_start: self.engine.steps(),
            inserted_at_start,
            rejected_at_start,
            phase_steps: 0,
            phase,
        })
    }

    /// Packs the region; returns the count that found no room.
    fn packed_fill(&mut self, region: crate::scene::schema::Region) -> usize {
        self.engine.frame(&mut self.frame);
        let mut occ = Occupancy::new(self.d_max());
        let factor = self.bound_factors();
        for ((x, r), c) in self.frame.position_m.iter().zip(&self.frame.radius_m).zip(&self.frame.class) {
            occ.add(crate::math::v3(*x), r * factor[*c as usize]);
        }
        let todo: Vec<(u16, f64, u64)> = self
            .scene
            .classes
            .iter()
            .enumerate()
            .map(|(i, c)| (i as u16, c.bounding_radius_m(), c.fill_count))
            .collect();
        let walls = self.active_walls();
        let (batch, rejected) = insert::packed(&region, &todo, &mut occ, &walls, &mut self.st.rng);
        self.insert(&batch);
        self.st.rejected += rejected;
        self.after_fill();
        rejected
    }

    /// Advances the stage by at most one step (a change of phase takes none). Returns the
    /// stage's record once it is over.
    pub(crate) fn tick(&mut self, c: &mut Cursor) -> Result<Option<StageRecord>, RunError> {
        if let Phase::Done { completed, ended_by } = &mut c.phase {
            let (completed, ended_by) = (*completed, std::mem::take(ended_by));
            return Ok(Some(self.end_stage(c, completed, ended_by)));
        }
        // The phase is taken by value and the next one put back: a failed step ends the run, and
        // no checkpoint is written inside a tick.
        let phase = std::mem::replace(&mut c.phase, Phase::Done { completed: false, ended_by: String::new() });
        c.phase = self.next_phase(c, phase)?;
        Ok(None)
    }

    /// One step of `phase`, or its change: the phase the stage is in afterwards.
    fn next_phase(&mut self, c: &mut Cursor, phase: Phase) -> Result<Phase, RunError> {
        let z_cap = self.capture_z(None);
        // Every phase captures; the energy guard runs where no particle comes or goes (not in
        // the pour, whose stream feeds energy in, nor in the discharge).
        let guarded = Checks { z_cap, discharging: false, energy: true };
        let t = self.engine.time_s() - c.t0_s;
        let scene = self.scene;
        let st = &scene.file.stages[c.stage];
        let s = &mut c.phase_steps;
        Ok(match phase {
            Phase::Done { .. } => unreachable!("tick ends a finished stage"),
            Phase::Run { n } if *s >= n => {
                let StageSpec::Run { time } = st else { unreachable!("a Run cursor on a {}", stage_name(st)) };
                Phase::Done { completed: true, ended_by: format!("ran {time} s") }
            }
            Phase::Run { n } => {
                self.phase_step(s, &guarded, Some(n))?;
                Phase::Run { n }
            }
            Phase::Pour { pour, limit_s, .. } if pour.remaining() == 0 || t >= limit_s => {
                *s = 0;
                Phase::Land { pour, n: self.landing_steps(st) }
            }
            Phase::Pour { mut pour, limit_s, event_steps } => {
                if *s % event_steps == 0 {
                    self.engine.frame(&mut self.frame);
                    let walls = self.active_walls();
                    let batch = pour.event(t, &self.frame, &walls, &mut self.st.rng);
                    self.insert(&batch);
                }
                self.phase_step(s, &Checks { z_cap, discharging: false, energy: false }, None)?;
                Phase::Pour { pour, limit_s, event_steps }
            }
            Phase::Land { pour, n } if *s >= n => {
                let (completed, ended_by) = self.end_pour(&pour);
                Phase::Done { completed, ended_by }
            }
            Phase::Land { pour, n } => {
                self.phase_step(s, &guarded, None)?;
                Phase::Land { pour, n }
            }
            Phase::Settle { ke_per_kg } => {
                let StageSpec::Settle { until: SettleUntil::KineticEnergyPerMassBelow(limit), max_time } = st else {
                    unreachable!("a Settle cursor on a {}", stage_name(st))
                };
                if t >= *max_time {
                    let (completed, ended_by) = self.end_settle(ke_per_kg, *limit, *max_time, t);
                    return Ok(Phase::Done { completed, ended_by });
                }
                if !self.phase_step(s, &guarded, None)? {
                    return Ok(Phase::Settle { ke_per_kg });
                }
                // The energy of this check against that of the one before.
                let ke = self.frame_ke_per_kg();
                if at_rest(ke, ke_per_kg, *limit) {
                    let t = self.engine.time_s() - c.t0_s;
                    let (completed, ended_by) = self.end_settle(ke, *limit, *max_time, t);
                    Phase::Done { completed, ended_by }
                } else {
                    Phase::Settle { ke_per_kg: ke }
                }
            }
            Phase::Discharge { charge_kg, last_out_s } => self.discharge_tick(s, c.t0_s, st, charge_kg, last_out_s)?,
        })
    }

    /// One step of a phase whose steps `s` counts; then, every check interval and at step
    /// `last`, the frame refreshed, the captures and the energy guard as `checks` says. Returns
    /// whether it checked (the frame is then this step's).
    fn phase_step(&mut self, s: &mut u64, checks: &Checks, last: Option<u64>) -> Result<bool, RunError> {
        self.step()?;
        *s += 1;
        if *s % self.check_steps() != 0 && Some(*s) != last {
            return Ok(false);
        }
        self.engine.frame(&mut self.frame);
        self.capture(checks.z_cap, checks.discharging)?;
        if checks.energy {
            self.check_energy()?;
        }
        Ok(true)
    }

    /// The stage's record; samples the end state.
    fn end_stage(&mut self, c: &Cursor, completed: bool, ended_by: String) -> StageRecord {
        self.sample();
        StageRecord {
            kind: stage_kind(&self.scene.file.stages[c.stage]),
            start_time: c.t0_s,
            end_time: self.engine.time_s(),
            steps: self.engine.steps() - c.steps_at_start,
            completed,
            ended_by,
            inserted: self.st.inserted - c.inserted_at_start,
            rejected: self.st.rejected - c.rejected_at_start,
        }
    }

    /// Steps for the stream to land: one free-fall time from the inlet to the lowest wall.
    fn landing_steps(&self, st: &StageSpec) -> u64 {
        let StageSpec::Fill { source: FillSource::Pour { center, speed, .. }, .. } = st else { return 0 };
        let g = self.scene.file.gravity_m_per_s2();
        let height = (center[2] - self.capture_z(None)).max(0.0);
        let fall = (-speed + (speed * speed + 2.0 * g * height).sqrt()) / g.max(1e-9);
        (fall / self.dt_s).ceil() as u64
    }

    /// Radial profile of the current frame (refresh the frame first).
    fn radial_now(&self) -> Option<measure::Radial> {
        let names: Vec<String> = self.scene.classes.iter().map(|c| c.name.clone()).collect();
        let feed = measure::feed_fractions(self.scene);
        measure::radial(&self.frame, names.len(), self.scene.file.measure.radial_bins, &names, &feed)
    }

    fn after_fill(&mut self) {
        self.engine.frame(&mut self.frame);
        self.st.radial_after_fill = self.radial_now();
    }

    /// Kinetic energy per unit mass of the current frame, J/kg (0 for an empty scene).
    fn frame_ke_per_kg(&self) -> f64 {
        let m = self.frame.total_mass_kg();
        if m > 0.0 {
            self.frame.kinetic_energy_j() / m
        } else {
            0.0
        }
    }

    /// The pour's record once its stream has landed; particles never inserted count as rejected.
    fn end_pour(&mut self, pour: &Pour) -> (bool, String) {
        let left = pour.remaining() as usize;
        self.st.rejected += left;
        let msg = format!(
            "poured {:.4} kg in {} events ({} placements deferred for room){}",
            pour.inserted_mass_kg(),
            pour.events,
            pour.deferred,
            if left > 0 { format!("; time limit reached with {left} particles not inserted") } else { String::new() }
        );
        self.after_fill();
        (left == 0, msg)
    }

    fn end_settle(&mut self, ke_m: f64, limit: f64, max_time: f64, t: f64) -> (bool, String) {
        self.engine.frame(&mut self.frame);
        self.st.bulk_density = measure::bulk_density(&self.frame).or(self.st.bulk_density.take());
        self.st.radial_after_settle = self.radial_now();
        if ke_m < limit {
            (true, format!("kinetic energy {ke_m:.3e} J/kg below {limit:.3e} after {t:.4} s"))
        } else {
            (
                false,
                format!(
                    "NOT SETTLED: kinetic energy still {ke_m:.3e} J/kg (limit {limit:.3e}) at max_time {max_time} s"
                ),
            )
        }
    }

    /// One step of a discharge (stage `st`, started at `t0_s`, s; `charge_kg` in the bin at the
    /// gate's opening; the last outflow at `last_out_s`, s): the phase afterwards.
    fn discharge_tick(
        &mut self,
        s: &mut u64,
        t0_s: f64,
        st: &StageSpec,
        charge_kg: f64,
        mut last_out_s: f64,
    ) -> Result<Phase, RunError> {
        let StageSpec::Discharge { until, max_time, capture_below, .. } = st else {
            unreachable!("a Discharge cursor on a {}", stage_name(st))
        };
        let done = |completed: bool, ended_by: String| Ok(Phase::Done { completed, ended_by });
        if self.engine.time_s() - t0_s >= *max_time {
            return done(false, format!("time limit {max_time} s reached with {} particles left", self.engine.len()));
        }
        let before = self.st.discharged.len();
        // The outflow is booked as discharged; removals reset the energy guard, so none here.
        let checks = Checks { z_cap: self.capture_z(*capture_below), discharging: true, energy: false };
        if !self.phase_step(s, &checks, None)? {
            return Ok(Phase::Discharge { charge_kg, last_out_s });
        }
        if self.st.discharged.len() > before {
            last_out_s = self.engine.time_s();
        }
        let out: f64 = self.st.discharged.iter().map(|d| d.mass_kg).sum();
        let elapsed = self.engine.time_s() - t0_s;
        match until {
            DischargeUntil::Empty if self.engine.is_empty() => {
                return done(true, format!("empty after {elapsed:.4} s"));
            }
            DischargeUntil::DischargedFraction(x) if out >= x * charge_kg => {
                return done(true, format!("{:.3} of the charge out after {elapsed:.4} s", out / charge_kg));
            }
            _ => {}
        }
        let m = self.frame.total_mass_kg();
        if self.engine.time_s() - last_out_s > STALL_TIMEOUT_S && self.frame_ke_per_kg() < 1e-6 {
            return done(
                false,
                format!(
                    "{FLOW_STOPPED}: nothing discharged for {STALL_TIMEOUT_S} s, {} particles ({m:.4} kg) remain at rest",
                    self.engine.len()
                ),
            );
        }
        Ok(Phase::Discharge { charge_kg, last_out_s })
    }
}

#[cfg(test)]
mod tests {
    use super::at_rest;
    use crate::engine::{Engine, EngineError, Frame, InsertReport, NewParticle, ParticleId, StepStats, WallCommand};
    use crate::run::{RunError, RunOptions, Runner};
    use std::cell::Cell;

    /// An engine that reports energy from nowhere: once every particle of the charge is in,
    /// its frames lift all particles at 50 m/s (potential energy no contact supplied).
    struct Lifting {
        inner: Box<dyn Engine>,
        charge: usize,
        since_s: Cell<Option<f64>>,
    }

    impl Engine for Lifting {
        fn name(&self) -> &'static str {
            self.inner.name()
        }
        fn max_stable_dt_s(&self) -> f64 {
            self.inner.max_stable_dt_s()
        }
        fn insert(&mut self, batch: &[NewParticle]) -> InsertReport {
            self.inner.insert(batch)
        }
        fn remove(&mut self, ids: &[ParticleId]) {
            self.inner.remove(ids)
        }
        fn command(&mut self, cmd: &WallCommand) -> Result<(), EngineError> {
            self.inner.command(cmd)
        }
        fn step(&mut self, dt_s: f64) -> Result<StepStats, EngineError> {
            self.inner.step(dt_s)
        }
        fn time_s(&self) -> f64 {
            self.inner.time_s()
        }
        fn steps(&self) -> u64 {
            self.inner.steps()
        }
        fn len(&self) -> usize {
            self.inner.len()
        }
        fn frame(&self, out: &mut Frame) {
            self.inner.frame(out);
            let t = self.inner.time_s();
            if self.inner.len() >= self.charge {
                let t0 = self.since_s.get().unwrap_or(t);
                self.since_s.set(Some(t0));
                out.position_m.iter_mut().for_each(|x| x[2] += 50.0 * (t - t0));
            }
        }
        fn memory_bytes(&self) -> usize {
            self.inner.memory_bytes()
        }
        fn snapshot(&self) -> Result<Vec<u8>, EngineError> {
            self.inner.snapshot()
        }
        fn restore(&mut self, bytes: &[u8]) -> Result<(), EngineError> {
            self.inner.restore(bytes)
        }
    }

    /// The pour's landing phase runs the energy guard, as the other phases do: energy that no
    /// contact supplied while the last of the stream lands stops the run in the fill stage.
    #[test]
    fn energy_from_nowhere_while_a_pour_lands_stops_the_run() {
        let text = r#"Scene(
            name: "pour-lands",
            dt: Fixed(2.0e-5),
            materials: { "glass": (density: 2500.0, shear_modulus: 1.0e7, poisson: 0.25) },
            interactions: [ (a: "glass", b: "glass", restitution: 0.5, friction: 0.3, rolling_friction: 0.0) ],
            classes: [ (name: "ball", material: "glass", diameter: 0.004, shape: Sphere, count: 40) ],
            walls: [ Box(name: "bin", material: "glass", min: (-0.03, -0.03, 0.0), max: (0.03, 0.03, 0.2), open_top: true) ],
            stages: [ Fill(source: Pour(center: (0.0, 0.0, 0.1), radius: 0.01, mass_rate: 0.05, speed: 1.0)) ],
        )"#;
        let scene = crate::scene::load_str(std::path::Path::new("pour-lands.ron"), text).expect("a valid scene");
        let inner = crate::engine::build(&scene).expect("an engine");
        let engine = Lifting { inner, charge: 40, since_s: Cell::new(None) };
        let runner = Runner::new(&scene, Box::new(engine), RunOptions { quiet: true, ..Default::default() });
        match runner.drive() {
            Err(RunError::EnergyGrowth { stage: 0, .. }) => {}
            Err(e) => panic!("stopped for another reason: {e}"),
            Ok(_) => panic!("the landing phase let energy from nowhere through"),
        }
    }

    #[test]
    fn a_free_fall_from_rest_never_counts_as_settled_and_a_landed_bed_does() {
        // Free fall from rest, checked every 1 ms: KE/m = (g t)^2 / 2 rises from zero and is below
        // 1e-4 J/kg at the first check.
        let ke = |t: f64| 0.5 * (9.81 * t).powi(2);
        assert!(ke(1e-3) < 1e-4);
        assert!((1..200).all(|k| !at_rest(ke(k as f64 * 1e-3), ke((k - 1) as f64 * 1e-3), 1e-4)));
        // Landed: the energy decays through the limit.
        assert!(at_rest(0.9e-4, 1.1e-4, 1e-4));
        assert!(!at_rest(1.1e-4, 1.3e-4, 1e-4));
        // Nothing moved over a whole check: at rest.
        assert!(at_rest(0.0, 0.0, 1e-4));
    }
}
