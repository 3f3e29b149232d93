//! Guards of a run: the energy check, the capture plane and the walls' reach (discharged and
//! escaped particles), and the speed bound.

use super::checkpoint::EnergyRef;
use super::{RunError, Runner};
use crate::engine::ParticleId;
use crate::geometry::Wall;
use crate::measure::DischargeRecord;
use crate::scene::Scene;

/// Lateral extent of the scene's walls, widened by two largest diameters, m; `None` when a
/// wall (a plane) has no lateral bound.
pub(crate) fn wall_reach(scene: &Scene) -> Option<[f64; 4]> {
    let mut b = [f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY];
    let mut grow = |x0: f64, x1: f64, y0: f64, y1: f64| {
        b = [b[0].min(x0), b[1].max(x1), b[2].min(y0), b[3].max(y1)];
    };
    for w in scene.file.walls.iter().filter_map(crate::scene::schema::WallSpec::wall) {
        match w {
            Wall::Plane { .. } => return None,
            Wall::Box { min, max, .. } => grow(min.x, max.x, min.y, max.y),
            Wall::Cylinder { radius, .. } => grow(-radius, radius, -radius, radius),
            Wall::Cone { r_bottom, r_top, .. } => {
                let r = r_bottom.max(r_top);
                grow(-r, r, -r, r)
            }
            Wall::Disk { center, radius, .. } => {
                grow(center.x - radius, center.x + radius, center.y - radius, center.y + radius)
            }
            Wall::Mesh(m) => {
                let (lo, hi) = m.bounds();
                grow(lo.x, hi.x, lo.y, hi.y)
            }
        }
    }
    let margin = 2.0 * scene.classes.iter().map(|c| c.diameter_m).fold(0.0, f64::max);
    (b[0] <= b[1]).then(|| [b[0] - margin, b[1] + margin, b[2] - margin, b[3] + margin])
}

/// Speed no particle can reach without energy from nowhere, m/s: five times the speed of a
/// free fall from the highest point of the scene (walls, inlets, fill regions, placed
/// particles) to the capture plane `z_low_m`, starting at the fastest entry speed, plus 0.1
/// m/s. (Contacts only take energy out; five times leaves room for an elastic gas, where one
/// particle can gather its neighbours' energy.) Infinite when the scene has no floor.
pub(crate) fn speed_bound_m_per_s(scene: &Scene, z_low_m: f64) -> f64 {
    let (_, z_top) = crate::scene::derive::z_extent_m(&scene.file);
    let v0 = crate::scene::derive::entry_speed_m_per_s(&scene.file);
    let g = scene.file.gravity_m_per_s2();
    let h = (z_top - z_low_m).max(0.0);
    5.0 * (v0 * v0 + 2.0 * g * h).sqrt() + 0.1
}

impl Runner<'_> {
    /// Kinetic plus gravitational potential energy of the current frame, J.
    pub(crate) fn mechanical_energy_j(&self) -> f64 {
        let g = self.scene.file.gravity;
        let pe: f64 = self
            .frame
            .position_m
            .iter()
            .zip(&self.frame.mass_kg)
            .map(|(x, m)| -m * (g[0] * x[0] + g[1] * x[1] + g[2] * x[2]))
            .sum();
        self.frame.kinetic_energy_j() + pe
    }

    /// Checks that energy has not grown since the last input; call with a fresh frame.
    ///
    /// Kinetic + potential energy may rise again when contacts give back elastic energy, but
    /// never by more than the kinetic energy that was there to be stored: growth above the
    /// lowest value since the last input beyond the largest kinetic energy seen since then
    /// (plus the charge lifted by 1% of the smallest diameter) is energy from nowhere.
    pub(crate) fn check_energy(&mut self) -> Result<(), RunError> {
        let e = self.mechanical_energy_j();
        let ke = self.frame.kinetic_energy_j();
        let Some(EnergyRef { lowest_j: e_min, highest_kinetic_j: ke_max }) = self.st.energy_ref else {
            self.st.energy_ref = Some(EnergyRef { lowest_j: e, highest_kinetic_j: ke });
            return Ok(());
        };
        let g = self.scene.file.gravity_m_per_s2();
        let allowance = ke_max + self.frame.total_mass_kg() * g * 0.01 * self.scene.min_diameter_m() + 1e-12;
        if e - e_min > allowance.max(1e-6 * e_min.abs()) {
            return Err(RunError::EnergyGrowth {
                time_s: self.engine.time_s(),
                stage: self.st.stage,
                growth_j: e - e_min,
                reference_j: e_min,
            });
        }
        self.st.energy_ref = Some(EnergyRef { lowest_j: e_min.min(e), highest_kinetic_j: ke_max.max(ke) });
        Ok(())
    }

    /// Removes particles below the capture plane, and those outside the walls' reach; books
    /// them as discharged or escaped. An escape fails the run when the scene says so.
    pub(crate) fn capture(&mut self, z_capture_m: f64, discharging: bool) -> Result<(), RunError> {
        let mut ids: Vec<ParticleId> = vec![];
        let mut first_escape = None;
        for i in 0..self.frame.len() {
            let x = self.frame.position_m[i];
            let v = self.frame.velocity_m_per_s[i];
            let speed = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
            if speed > self.speed_bound_m_per_s {
                return Err(RunError::TooFast {
                    time_s: self.frame.time_s,
                    step: self.engine.steps(),
                    particle: self.frame.id[i].0,
                    position_m: x,
                    speed_m_per_s: speed,
                    bound_m_per_s: self.speed_bound_m_per_s,
                });
            }
            let outside = self.reach_m.is_some_and(|b| x[0] < b[0] || x[0] > b[1] || x[1] < b[2] || x[1] > b[3]);
            if !(outside || x[2] < z_capture_m) {
                continue;
            }
            ids.push(self.frame.id[i]);
            let rec = DischargeRecord {
                time_s: self.frame.time_s,
                class: self.frame.class[i],
                mass_kg: self.frame.mass_kg[i],
            };
            if discharging && !outside {
                self.st.discharged.push(rec);
            } else {
                self.st.escaped.push(rec);
                first_escape.get_or_insert((self.frame.id[i].0, x));
            }
        }
        if let Some((particle, position_m)) = first_escape.filter(|_| self.scene.fail_on_escape()) {
            return Err(RunError::Escaped { time_s: self.frame.time_s, stage: self.st.stage, particle, position_m });
        }
        if !ids.is_empty() {
            self.engine.remove(&ids);
            self.engine.frame(&mut self.frame);
            self.st.energy_ref = None;
        }
        Ok(())
    }
}
