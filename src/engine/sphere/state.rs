//! Particle state of the sphere engine, struct-of-arrays, f64, SI, and the wall-contact
//! history of the particles near a wall.

use crate::engine::wall_contact::WallHistory;
use crate::engine::{Frame, NewParticle, ParticleId};
use crate::math::V3;
use serde::{Deserialize, Serialize};

/// Defines [`Particles`] from its one list of columns, and every operation that touches each
/// column alike: reserving, removing, permuting, the byte count and the length check. A new
/// column is one line here (and its value in [`Particles::push`]).
macro_rules! particle_columns {
    ($( $(#[$doc:meta])* $name:ident: $ty:ty, )*) => {
        /// All particles.
        #[derive(Debug, Clone, Default, Serialize, Deserialize)]
        pub struct Particles {
            $( $(#[$doc])* pub $name: Vec<$ty>, )*
        }

        impl Particles {
            /// Reserves room for exactly `k` more particles (no doubling slack: memory is per
            /// particle).
            pub fn reserve(&mut self, k: usize) {
                $( self.$name.reserve_exact(k); )*
            }

            /// Keeps the rows `map` keeps, in order.
            fn keep_rows(&mut self, map: &[Option<u32>]) {
                $( keep(&mut self.$name, map); )*
            }

            /// Reorders every column: `order[new] = old`.
            fn permute_rows(&mut self, order: &[u32]) {
                $( apply(&mut self.$name, order); )*
            }

            /// Bytes held (every column's capacity).
            pub fn bytes(&self) -> usize {
                0 $( + self.$name.capacity() * std::mem::size_of::<$ty>() )*
            }

            /// Every column has one row per particle.
            fn rows_agree(&self) -> bool {
                let n = self.id.len();
                true $( && self.$name.len() == n )*
            }
        }
    };
}

particle_columns! {
    /// Ids.
    id: ParticleId,
    /// Class indices.
    class: u16,
    /// Material indices.
    material: u16,
    /// Centres, m.
    x: V3,
    /// Velocities, m/s.
    v: V3,
    /// Angular velocities, rad/s.
    w: V3,
    /// Orientations (w, x, y, z).
    q: [f64; 4],
    /// Forces of the last evaluation, N.
    f: V3,
    /// Torques of the last evaluation, N·m.
    t: V3,
    /// Radii, m.
    r: f64,
    /// Masses, kg.
    m: f64,
    /// Centres at the last list rebuild, m.
    x_build: V3,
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

fn apply<T: Copy>(v: &mut Vec<T>, order: &[u32]) {
    *v = order.iter().map(|&o| v[o as usize]).collect();
}

impl Particles {
    /// Number of particles.
    pub fn len(&self) -> usize {
        self.id.len()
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
        debug_assert!(self.rows_agree(), "push missed a column");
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
        self.keep_rows(&map);
        map
    }

    /// Reorders the particles: `order[new] = old`.
    pub fn permute(&mut self, order: &[u32]) {
        self.permute_rows(order);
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

/// The particles that can touch an active wall before the next list rebuild, and their
/// wall-contact history. Every other particle holds no wall contact, so it keeps no history:
/// a particle out of every wall's reach gets its history cleared at its first step there, and
/// starts a new one from nothing when it comes back.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct NearWalls {
    /// Their particle indices, ascending.
    pub index: Vec<u32>,
    /// Their ids (the history follows a particle through renumbering and removals).
    pub id: Vec<ParticleId>,
    /// Their wall-contact history.
    pub hist: Vec<WallHistory>,
}

impl NearWalls {
    /// Replaces the set by the particles `near` marks (one flag per particle of `ids`), each
    /// keeping the history it held if it was in the set before.
    pub fn remark(&mut self, near: impl Iterator<Item = bool>, ids: &[ParticleId]) {
        let kept: std::collections::HashMap<ParticleId, WallHistory> = self
            .id
            .iter()
            .zip(&self.hist)
            .filter(|(_, h)| **h != WallHistory::default())
            .map(|(i, h)| (*i, *h))
            .collect();
        self.index.clear();
        self.index.extend(near.enumerate().filter(|(_, n)| *n).map(|(i, _)| i as u32));
        self.id.clear();
        self.id.extend(self.index.iter().map(|&i| ids[i as usize]));
        self.hist.clear();
        self.hist.extend(self.id.iter().map(|i| kept.get(i).copied().unwrap_or_default()));
    }

    /// How many of the set are particles before particle `i`.
    pub fn before(&self, i: usize) -> usize {
        self.index.partition_point(|&k| (k as usize) < i)
    }

    /// Whether the set fits `n` particles (indices in range, one id and history each).
    pub fn fits(&self, n: usize) -> bool {
        self.id.len() == self.index.len()
            && self.hist.len() == self.index.len()
            && self.index.windows(2).all(|w| w[0] < w[1])
            && self.index.last().is_none_or(|&i| (i as usize) < n)
    }

    /// Bytes held.
    pub fn bytes(&self) -> usize {
        self.index.capacity() * 4
            + self.id.capacity() * std::mem::size_of::<ParticleId>()
            + self.hist.capacity() * std::mem::size_of::<WallHistory>()
    }
}
