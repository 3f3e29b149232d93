//! The stages: Fill (packed or pour), Settle, Discharge, Run. Each returns a record of what it
//! did; a stage that hits its time limit says so in the record instead of failing silently.

use super::{RunError, Runner};
use crate::engine::WallCommand;
use crate::insert::{self, pour::Pour, Occupancy};
use crate::measure;
use crate::output::summary::StageRecord;
use crate::scene::schema::{DischargeUntil, FillSource, SettleUntil, StageSpec, WallSpec};

/// Simulated time between checks of stage criteria, energy and the capture plane, s.
pub const CHECK_INTERVAL_S: f64 = 1.0e-3;

/// Seconds without outflow (with the charge at rest) after which a discharge counts as stopped.
pub const STALL_TIMEOUT_S: f64 = 0.5;

/// The stage's kind as written in scene files.
pub fn stage_name(s: &StageSpec) -> &'static str {
    match s {
        StageSpec::Fill { .. } => "Fill",
        StageSpec::Settle { .. } => "Settle",
        StageSpec::Discharge { .. } => "Discharge",
        StageSpec::Run { .. } => "Run",
    }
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

    /// Runs stage `k`.
    pub(crate) fn run_stage(&mut self, k: usize, st: &StageSpec) -> Result<StageRecord, RunError> {
        let t0 = self.engine.time_s();
        let s0 = self.engine.steps();
        let n0 = (self.inserted.0, self.rejected);
        let (completed, ended_by) = match st {
            StageSpec::Run { time } => {
                let n = (time / self.dt_s).round() as u64;
                self.steps_checked(n)?;
                (true, format!("ran {time} s"))
            }
            StageSpec::Fill { source: FillSource::Packed { region }, .. } => {
                self.engine.frame(&mut self.frame);
                let mut occ = Occupancy::new(self.d_max());
                let factor = self.bound_factors();
                for ((x, r), c) in self.frame.position_m.iter().zip(&self.frame.radius_m).zip(&self.frame.class) {
                    occ.add(crate::geometry::V3::new(x[0], x[1], x[2]), r * factor[*c as usize]);
                }
                let todo: Vec<(u16, f64, u64)> = self
                    .scene
                    .classes
                    .iter()
                    .enumerate()
                    .map(|(i, c)| (i as u16, c.bounding_radius_m(), c.fill_count))
                    .collect();
                let walls = self.active_walls();
                let (batch, rejected) = insert::packed(region, &todo, &mut occ, &walls, &mut self.rng);
                self.insert(&batch);
                self.rejected += rejected;
                self.after_fill();
                (rejected == 0, format!("packed {} particles, {rejected} found no room", batch.len()))
            }
            StageSpec::Fill { source: FillSource::Pour { center, radius, mass_rate, speed }, max_time } => {
                let r = self.pour(k, *center, *radius, *mass_rate, *speed, *max_time)?;
                self.after_fill();
                r
            }
            StageSpec::Settle { until: SettleUntil::KineticEnergyPerMassBelow(limit), max_time } => {
                self.settle(*limit, *max_time)?
            }
            StageSpec::Discharge { open, until, max_time, capture_below } => {
                self.discharge(open, *until, *max_time, *capture_below)?
            }
        };
        self.sample();
        Ok(StageRecord {
            kind: stage_name(st).to_string(),
            start_time: t0,
            end_time: self.engine.time_s(),
            steps: self.engine.steps() - s0,
            completed,
            ended_by,
            inserted: self.inserted.0 - n0.0,
            rejected: self.rejected - n0.1,
        })
    }

    /// Takes `n` steps, checking energy and escapes at every check interval.
    fn steps_checked(&mut self, n: u64) -> Result<(), RunError> {
        let every = self.check_steps();
        let z_cap = self.capture_z(None);
        for s in 1..=n {
            self.step()?;
            if s % every == 0 || s == n {
                self.engine.frame(&mut self.frame);
                self.capture(z_cap, false);
                self.check_energy()?;
            }
        }
        Ok(())
    }

    /// Radial profile of the current frame (refresh the frame first).
    fn radial_now(&self) -> Option<measure::Radial> {
        let names: Vec<String> = self.scene.classes.iter().map(|c| c.name.clone()).collect();
        let feed = measure::feed_fractions(self.scene);
        measure::radial(&self.frame, names.len(), self.scene.file.measure.radial_bins, &names, &feed)
    }

    fn after_fill(&mut self) {
        self.engine.frame(&mut self.frame);
        self.radial_after_fill = self.radial_now();
    }

    #[allow(clippy::too_many_arguments)]
    fn pour(
        &mut self,
        _k: usize,
        center: [f64; 3],
        radius: f64,
        mass_rate: f64,
        speed: f64,
        max_time: Option<f64>,
    ) -> Result<(bool, String), RunError> {
        let g = self.scene.file.gravity_m_per_s2();
        let classes = self
            .scene
            .classes
            .iter()
            .enumerate()
            .map(|(i, c)| (i as u16, c.bounding_radius_m(), c.mass_kg, c.fill_count))
            .collect();
        let mut pour = Pour::new(center, radius, mass_rate, speed, g, classes);
        pour.bound_factor = self.bound_factors();
        let total: f64 = self.scene.classes.iter().map(|c| c.fill_count as f64 * c.mass_kg).sum();
        let limit = max_time.unwrap_or(2.0 * total / mass_rate + 1.0);
        let event_steps = ((pour.interval_s / self.dt_s).floor() as u64).max(1);
        let every = self.check_steps();
        let z_cap = self.capture_z(None);
        let t0 = self.engine.time_s();
        let mut s = 0u64;
        while pour.remaining() > 0 && self.engine.time_s() - t0 < limit {
            if s % event_steps == 0 {
                self.engine.frame(&mut self.frame);
                let walls = self.active_walls();
                let batch = pour.event(self.engine.time_s() - t0, &self.frame, &walls, &mut self.rng);
                self.insert(&batch);
            }
            self.step()?;
            s += 1;
            if s % every == 0 {
                self.engine.frame(&mut self.frame);
                self.capture(z_cap, false);
            }
        }
        // The stream is in when it has landed: one free-fall time from the inlet to the lowest
        // wall after the last insertion.
        let height = (center[2] - self.capture_z(None)).max(0.0);
        let fall = (-speed + (speed * speed + 2.0 * g * height).sqrt()) / g.max(1e-9);
        let land_steps = (fall / self.dt_s).ceil() as u64;
        for s in 1..=land_steps {
            self.step()?;
            if s % every == 0 {
                self.engine.frame(&mut self.frame);
                self.capture(z_cap, false);
            }
        }
        let left = pour.remaining() as usize;
        self.rejected += left;
        let msg = format!(
            "poured {:.4} kg in {} events ({} placements deferred for room){}",
            pour.inserted_mass_kg(),
            pour.events,
            pour.deferred,
            if left > 0 { format!("; time limit reached with {left} particles not inserted") } else { String::new() }
        );
        Ok((left == 0, msg))
    }

    fn settle(&mut self, limit: f64, max_time: f64) -> Result<(bool, String), RunError> {
        let every = self.check_steps();
        let z_cap = self.capture_z(None);
        let t0 = self.engine.time_s();
        let mut ke_m = f64::INFINITY;
        let mut s = 0u64;
        while self.engine.time_s() - t0 < max_time {
            self.step()?;
            s += 1;
            if s % every == 0 {
                self.engine.frame(&mut self.frame);
                self.capture(z_cap, false);
                self.check_energy()?;
                let m = self.frame.total_mass_kg();
                ke_m = if m > 0.0 { self.frame.kinetic_energy_j() / m } else { 0.0 };
                if ke_m < limit {
                    break;
                }
            }
        }
        self.engine.frame(&mut self.frame);
        self.bulk_density = measure::bulk_density(&self.frame).or(self.bulk_density);
        self.radial_after_settle = self.radial_now();
        let t = self.engine.time_s() - t0;
        Ok(if ke_m < limit {
            (true, format!("kinetic energy {ke_m:.3e} J/kg below {limit:.3e} after {t:.4} s"))
        } else {
            (
                false,
                format!(
                    "NOT SETTLED: kinetic energy still {ke_m:.3e} J/kg (limit {limit:.3e}) at max_time {max_time} s"
                ),
            )
        })
    }

    fn discharge(
        &mut self,
        open: &[String],
        until: DischargeUntil,
        max_time: f64,
        capture_below: Option<f64>,
    ) -> Result<(bool, String), RunError> {
        for name in open {
            self.engine.command(&WallCommand::Remove(name.clone()))?;
            if let Some(i) = self.scene.file.walls.iter().position(|w| w.name() == name) {
                self.walls[i] = None;
            }
        }
        self.energy_ref = None;
        let every = self.check_steps();
        let z_cap = self.capture_z(capture_below);
        let t0 = self.engine.time_s();
        self.engine.frame(&mut self.frame);
        let charge = self.frame.total_mass_kg() + self.discharged.iter().map(|d| d.mass_kg).sum::<f64>();
        let mut last_out = t0;
        let mut s = 0u64;
        let outcome = loop {
            if self.engine.time_s() - t0 >= max_time {
                break (false, format!("time limit {max_time} s reached with {} particles left", self.engine.len()));
            }
            self.step()?;
            s += 1;
            if s % every != 0 {
                continue;
            }
            self.engine.frame(&mut self.frame);
            let before = self.discharged.len();
            self.capture(z_cap, true);
            if self.discharged.len() > before {
                last_out = self.engine.time_s();
            }
            let out: f64 = self.discharged.iter().map(|d| d.mass_kg).sum();
            match until {
                DischargeUntil::Empty if self.engine.is_empty() => {
                    break (true, format!("empty after {:.4} s", self.engine.time_s() - t0))
                }
                DischargeUntil::DischargedFraction(x) if out >= x * charge => {
                    break (
                        true,
                        format!("{:.3} of the charge out after {:.4} s", out / charge, self.engine.time_s() - t0),
                    )
                }
                _ => {}
            }
            let m = self.frame.total_mass_kg();
            let ke_m = if m > 0.0 { self.frame.kinetic_energy_j() / m } else { 0.0 };
            if self.engine.time_s() - last_out > STALL_TIMEOUT_S && ke_m < 1e-6 {
                break (false, format!("flow stopped: nothing discharged for {STALL_TIMEOUT_S} s, {} particles ({m:.4} kg) remain at rest", self.engine.len()));
            }
        };
        Ok(outcome)
    }
}
