//! Particle state of the sphere engine, struct-of-arrays, f64, SI.

use super::V3;
use crate::engine::wall_contact::WallHistory;
use crate::engine::{Frame, NewParticle, ParticleId};
use serde::{Deserialize, Serialize};

/// All particles.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct Particles {
    pub id: Vec<ParticleId>,
    pub class: Vec<u16>,
    pub material: Vec<u16>,
    /// Centres, m.
    pub x: Vec<V3>,
    /// Velocities, m/s.
    pub v: Vec<V3>,
    /// Angular velocities, rad/s.
    pub w: Vec<V3>,
    /// Orientations (w, x, y, z).
    pub q: Vec<[f64; 4]>,
    /// Forces of the last evaluation, N.
    pub f: Vec<V3>,
    /// Torques of the last evaluation, N·m.
    pub t: Vec<V3>,
    /// Radii, m.
    pub r: Vec<f64>,
    /// Masses, kg.
    pub m: Vec<f64>,
    /// Centres at the last list rebuild, m.
    pub x_build: Vec<V3>,
    /// Wall-contact history.
    pub wall_hist: Vec<WallHistory>,
}

impl Particles {
    /// Number of particles.
    pub fn len(&self) -> usize {
        self.id.len()
    }

    /// Reserves room for exactly `k` more particles (no doubling slack: memory is per particle).
    pub fn reserve(&mut self, k: usize) {
        self.id.reserve_exact(k);
        self.class.reserve_exact(k);
        self.material.reserve_exact(k);
        self.x.reserve_exact(k);
        self.v.reserve_exact(k);
        self.w.reserve_exact(k);
        self.q.reserve_exact(k);
        self.f.reserve_exact(k);
        self.t.reserve_exact(k);
        self.r.reserve_exact(k);
        self.m.reserve_exact(k);
        self.x_build.reserve_exact(k);
        self.wall_hist.reserve_exact(k);
    }

    /// Appends one particle.
    pub fn push(&mut self, id: ParticleId, np: &NewParticle, radius_m: f64, mass_kg: f64, material: u16) {
        let v3 = |a: [f64; 3]| V3::new(a[0], a[1], a[2]);
        self.id.push(id);
        self.class.push(np.class);
        self.material.push(material);
        self.x.push(v3(np.position_m));
        self.v.push(v3(np.velocity_m_per_s));
        self.w.push(v3(np.angular_velocity_rad_per_s));
        let q = np.orientation;
        let nq = (q.iter().map(|c| c * c).sum::<f64>()).sqrt();
        self.q.push(if nq > 0.0 { q.map(|c| c / nq) } else { [1.0, 0.0, 0.0, 0.0] });
        self.f.push(V3::zeros());
        self.t.push(V3::zeros());
        self.r.push(radius_m);
        self.m.push(mass_kg);
        self.x_build.push(v3(np.position_m));
        self.wall_hist.push(WallHistory::default());
    }

    /// Removes the given ids, keeping order; returns `map[old] = Some(new)` or `None`.
    pub fn remove(&mut self, ids: &[ParticleId]) -> Vec<Option<u32>> {
        let gone: std::collections::HashSet<ParticleId> = ids.iter().copied().collect();
        let mut map = Vec::with_capacity(self.len());
        let mut next = 0u32;
        for id in &self.id {
            if gone.contains(id) {
                map.push(None);
            } else {
                map.push(Some(next));
                next += 1;
            }
        }
        fn keep<T: Copy>(v: &mut Vec<T>, map: &[Option<u32>]) {
            let mut k = 0;
            for i in 0..v.len() {
                if map[i].is_some() {
                    v[k] = v[i];
                    k += 1;
                }
            }
            v.truncate(k);
        }
        keep(&mut self.id, &map);
        keep(&mut self.class, &map);
        keep(&mut self.material, &map);
        keep(&mut self.x, &map);
        keep(&mut self.v, &map);
        keep(&mut self.w, &map);
        keep(&mut self.q, &map);
        keep(&mut self.f, &map);
        keep(&mut self.t, &map);
        keep(&mut self.r, &map);
        keep(&mut self.m, &map);
        keep(&mut self.x_build, &map);
        keep(&mut self.wall_hist, &map);
        map
    }

    /// Reorders the particles: `order[new] = old`.
    pub fn permute(&mut self, order: &[u32]) {
        fn apply<T: Copy>(v: &mut Vec<T>, order: &[u32]) {
            *v = order.iter().map(|&o| v[o as usize]).collect();
        }
        apply(&mut self.id, order);
        apply(&mut self.class, order);
        apply(&mut self.material, order);
        apply(&mut self.x, order);
        apply(&mut self.v, order);
        apply(&mut self.w, order);
        apply(&mut self.q, order);
        apply(&mut self.f, order);
        apply(&mut self.t, order);
        apply(&mut self.r, order);
        apply(&mut self.m, order);
        apply(&mut self.x_build, order);
        apply(&mut self.wall_hist, order);
    }

    /// Bytes held.
    pub fn bytes(&self) -> usize {
        let n = self.id.capacity();
        n * (8 + 2 + 2 + 24 * 6 + 32 + 8 * 2) + self.wall_hist.capacity() * std::mem::size_of::<WallHistory>()
    }

    /// Copies the state into an engine-neutral frame.
    pub fn frame(&self, out: &mut Frame) {
        let a = |v: &V3| [v.x, v.y, v.z];
        out.id.clone_from(&self.id);
        out.class.clone_from(&self.class);
        out.position_m.clear();
        out.position_m.extend(self.x.iter().map(a));
        out.velocity_m_per_s.clear();
        out.velocity_m_per_s.extend(self.v.iter().map(a));
        out.angular_velocity_rad_per_s.clear();
        out.angular_velocity_rad_per_s.extend(self.w.iter().map(a));
        out.orientation.clone_from(&self.q);
        out.radius_m.clone_from(&self.r);
        out.mass_kg.clone_from(&self.m);
        out.inertia_kg_m2.clear();
        out.inertia_kg_m2.extend(self.m.iter().zip(&self.r).map(|(m, r)| 0.4 * m * r * r));
    }
}
