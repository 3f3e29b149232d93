//! Ball-ball contacts of the DEM rapier engine, found as the sphere engine finds them: Verlet
//! lists with a skin over the balls alone ([`crate::engine::sphere::neighbors::PairLists`]),
//! rebuilt when a ball has moved half a skin since the last build or the particles changed.
//!
//! Rapier's collision groups keep ball pairs out of its broad and narrow phase (a ball's
//! collider meets hulls only), so a scene of sphere fines and hull coarse grains pays parry and
//! Rapier's pair bookkeeping only for the pairs with a hull. Each pair is owned as on the sphere
//! engine (the larger ball, the lower id between equal ones) and evaluated from the owner, so
//! the normal points the same way on both engines. The lists hold every pair within the skin
//! whenever a pair can touch, and the touching pairs are summed in (owner, partner) order, so
//! the forces do not depend on when the lists were built: a restored run, which builds them
//! afresh, goes on bit for bit.

use super::{DClass, Parts};
use crate::engine::sphere::neighbors::PairLists;
use crate::math::V3;

/// The balls' Verlet lists and what they were built from.
#[derive(Debug, Default)]
pub(super) struct BallPairs {
    /// Lists over the balls, indexed by ball (position in `slots`).
    lists: PairLists,
    /// Particle slot of each ball.
    slots: Vec<u32>,
    /// Centres of the balls at the last build, m.
    built_at: Vec<V3>,
    /// Whether the lists must be rebuilt (particles inserted, removed or restored).
    stale: bool,
    /// Skin, m.
    skin_m: f64,
    /// Builds so far.
    builds: u64,
}

impl BallPairs {
    /// Lists with a skin of `skin_m` (m), built at the first [`BallPairs::refresh`].
    pub fn new(skin_m: f64) -> BallPairs {
        BallPairs { skin_m, stale: true, ..Default::default() }
    }

    /// The particles changed: the next refresh rebuilds.
    pub fn invalidate(&mut self) {
        self.stale = true;
    }

    /// Rebuilds the lists if they may miss a touching pair: after a change of the particles, or
    /// once some ball has moved more than half a skin since the last build (two balls closing
    /// from the skin's edge need a full skin between them).
    pub fn refresh(&mut self, p: &Parts, classes: &[DClass]) {
        if !self.stale {
            let half = 0.5 * self.skin_m;
            let moved = self
                .slots
                .iter()
                .zip(&self.built_at)
                .any(|(&s, x0)| (p.x[s as usize] - x0).norm_squared() > half * half);
            if !moved {
                return;
            }
        }
        self.slots = (0..p.id.len()).filter(|&k| classes[p.class[k] as usize].ball).map(|k| k as u32).collect();
        self.built_at = self.slots.iter().map(|&s| p.x[s as usize]).collect();
        let r: Vec<f64> = self.slots.iter().map(|&s| classes[p.class[s as usize] as usize].radius_m).collect();
        let id: Vec<u64> = self.slots.iter().map(|&s| p.id[s as usize].0).collect();
        self.lists = PairLists::new(self.slots.len(), false);
        self.lists.rebuild(&self.built_at, &r, &id, self.skin_m);
        self.stale = false;
        self.builds += 1;
    }

    /// Number of balls in the lists.
    pub fn balls(&self) -> usize {
        self.slots.len()
    }

    /// The candidate pairs owned by ball `b`, as particle slots (owner, partner), in partner
    /// order.
    pub fn owned_by(&self, b: usize) -> impl Iterator<Item = (usize, usize)> + '_ {
        let (lo, hi) = (self.lists.start[b] as usize, self.lists.start[b + 1] as usize);
        let owner = self.slots[b] as usize;
        self.lists.j[lo..hi].iter().map(move |&j| (owner, self.slots[j as usize] as usize))
    }

    /// Bytes held, for memory reports.
    pub fn bytes(&self) -> usize {
        self.lists.bytes() + self.slots.capacity() * 4 + self.built_at.capacity() * 24
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::motion::Inertia;
    use crate::engine::ParticleId;
    use rapier3d_f64::prelude::SharedShape;

    fn class(radius_m: f64, ball: bool) -> DClass {
        DClass {
            shape: SharedShape::ball(1.0),
            faces: vec![],
            ball,
            material: 0,
            radius_m,
            mass_kg: 1.0,
            inertia: Inertia { moments_kg_m2: V3::repeat(1.0), axes: nalgebra::UnitQuaternion::identity() },
            ball_inertia_kg_m2: 1.0,
        }
    }

    /// Touching ball pairs (slot pairs, owner first) by testing every pair.
    fn touching_brute(p: &Parts, classes: &[DClass]) -> Vec<(usize, usize)> {
        let mut out = vec![];
        for i in 0..p.id.len() {
            for j in 0..p.id.len() {
                let (ci, cj) = (&classes[p.class[i] as usize], &classes[p.class[j] as usize]);
                let owns = ci.radius_m > cj.radius_m || (ci.radius_m == cj.radius_m && p.id[i].0 < p.id[j].0);
                let rs = ci.radius_m + cj.radius_m;
                if i != j && ci.ball && cj.ball && owns && (p.x[j] - p.x[i]).norm_squared() < rs * rs {
                    out.push((i, j));
                }
            }
        }
        out.sort_unstable();
        out
    }

    /// Balls of two sizes (and a few hulls, which the lists leave out) jiggle and drift through
    /// a box for 400 steps, with particles removed and added on the way: at every step the
    /// lists give exactly the touching pairs that testing every pair gives.
    #[test]
    fn the_lists_hold_every_touching_pair_at_every_step() {
        let classes = [class(1.0e-3, true), class(2.5e-3, true), class(2.0e-3, false)];
        let mut rng = rand_pcg::Pcg64::new(7, 0xa02bdbf7bb3c0a7);
        use rand::Rng;
        let mut p = Parts::default();
        let mut next_id = 0;
        let add = |p: &mut Parts, rng: &mut rand_pcg::Pcg64, next_id: &mut u64| {
            p.id.push(ParticleId(*next_id));
            *next_id += 1;
            p.class.push(rng.random_range(0..3u16));
            p.x.push(V3::new(rng.random::<f64>(), rng.random::<f64>(), rng.random::<f64>()) * 0.02);
            p.v.push(V3::new(rng.random::<f64>() - 0.5, rng.random::<f64>() - 0.5, rng.random::<f64>() - 0.5) * 0.4);
        };
        for _ in 0..300 {
            add(&mut p, &mut rng, &mut next_id);
        }
        let mut pairs = BallPairs::new(1.0e-3);
        let mut touching_seen = 0;
        for step in 0..400 {
            for k in 0..p.id.len() {
                let jiggle = V3::new(rng.random::<f64>() - 0.5, rng.random::<f64>() - 0.5, rng.random::<f64>() - 0.5);
                let v = p.v[k];
                p.x[k] += v * 1.0e-4 + jiggle * 2.0e-5;
            }
            if step % 97 == 50 {
                let keep: Vec<bool> = (0..p.id.len()).map(|k| k % 7 != 3).collect();
                let mut it = keep.iter();
                p.id.retain(|_| *it.next().unwrap());
                for v in [&mut p.x, &mut p.v] {
                    let mut it = keep.iter();
                    v.retain(|_| *it.next().unwrap());
                }
                let mut it = keep.iter();
                p.class.retain(|_| *it.next().unwrap());
                for _ in 0..20 {
                    add(&mut p, &mut rng, &mut next_id);
                }
                pairs.invalidate();
            }
            pairs.refresh(&p, &classes);
            let rs = |a: usize, b: usize| classes[p.class[a] as usize].radius_m + classes[p.class[b] as usize].radius_m;
            let mut found: Vec<(usize, usize)> = (0..pairs.balls())
                .flat_map(|b| pairs.owned_by(b).collect::<Vec<_>>())
                .filter(|&(i, j)| (p.x[j] - p.x[i]).norm_squared() < rs(i, j).powi(2))
                .collect();
            found.sort_unstable();
            let expected = touching_brute(&p, &classes);
            assert_eq!(found, expected, "step {step}");
            touching_seen += expected.len();
        }
        // The test means something only if pairs touched and the lists were rebuilt on the way.
        // Rebuilt by motion too, not only after the removals (4 of them).
        assert!(touching_seen > 1000 && pairs.builds > 8, "{touching_seen} touching, {} builds", pairs.builds);
    }
}
