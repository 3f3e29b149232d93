//! Ball-ball contacts of the DEM rapier engine, found and kept as the sphere engine keeps them:
//! Verlet lists with a skin over the balls alone ([`crate::engine::sphere::neighbors::PairLists`]),
//! rebuilt when a ball has moved half a skin since the last build or the particles changed,
//! with each pair's tangential and rolling springs stored in the lists.
//!
//! Rapier's collision groups keep ball pairs out of its broad and narrow phase (a ball's
//! collider meets hulls only), so a scene of sphere fines and hull coarse grains pays parry and
//! Rapier's pair bookkeeping only for the pairs with a hull, and no hash map for the fines'
//! springs. Each pair is owned as on the sphere engine (the larger ball, the lower id between
//! equal ones) and evaluated from the owner, so the normal points the same way on both engines.
//! The lists hold every pair within the skin whenever a pair can touch, and the touching pairs
//! are summed in (owner, partner) order, so the forces do not depend on when the lists were
//! built. A rebuild with the same balls carries the springs by index (the lists' merge); after
//! particles were inserted, removed or restored, by the pair's ids: a restored run, which
//! builds the lists afresh from the saved springs, goes on bit for bit.

use super::{DClass, PairKey, Parts};
use crate::engine::sphere::neighbors::{block_starts, split_at_ends, PairLists};
use crate::material::contact::{ContactOut, Springs};
use crate::material::manifold::History;
use crate::math::V3;
use rayon::prelude::*;
use std::collections::HashMap;

/// A pair's springs: tangential ξ (m) and rolling θ (rad).
type Held = ([f64; 3], [f64; 3]);

/// One touching ball pair of a step.
#[derive(Debug, Clone, Copy)]
pub(super) struct BallHit {
    /// Owner's slot.
    pub i: usize,
    /// Partner's slot.
    pub j: usize,
    /// Force and torques (on i; j gets the opposite force).
    pub c: ContactOut,
    /// Overlap over the smaller diameter.
    pub ratio: f64,
}

/// The balls' Verlet lists and what they were built from.
#[derive(Debug, Default)]
pub(super) struct BallPairs {
    /// Lists over the balls, indexed by ball (position in `slots`), with each pair's springs.
    lists: PairLists,
    /// Particle slot of each ball.
    slots: Vec<u32>,
    /// Particle id of each ball at the last build (the springs' keys, whatever changed since).
    ids: Vec<u64>,
    /// Centres of the balls at the last build, m.
    built_at: Vec<V3>,
    /// Springs by pair ids, given by a restore, taken into the lists at the next build.
    pending: HashMap<PairKey, Held>,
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

    /// The particles changed: the next refresh rebuilds, carrying the springs by ids.
    pub fn invalidate(&mut self) {
        self.stale = true;
    }

    /// Rebuilds the lists if they may miss a touching pair: after a change of the particles, or
    /// once some ball has moved more than half a skin since the last build (two balls closing
    /// from the skin's edge need a full skin between them). Returns whether it rebuilt.
    pub fn refresh(&mut self, p: &Parts, classes: &[DClass]) -> bool {
        if !self.stale {
            let half = 0.5 * self.skin_m;
            let moved = self
                .slots
                .iter()
                .zip(&self.built_at)
                .any(|(&s, x0)| (p.x[s as usize] - x0).norm_squared() > half * half);
            if !moved {
                return false;
            }
            // The same balls in the same slots: the lists carry the springs by index.
            self.built_at = self.slots.iter().map(|&s| p.x[s as usize]).collect();
            self.lists.rebuild(&self.built_at, &self.radii(p, classes), &self.ids, self.skin_m);
            self.builds += 1;
            return true;
        }
        let mut carried = std::mem::take(&mut self.pending);
        carried.extend(self.held());
        self.slots = (0..p.id.len()).filter(|&k| classes[p.class[k] as usize].ball).map(|k| k as u32).collect();
        self.ids = self.slots.iter().map(|&s| p.id[s as usize].0).collect();
        self.built_at = self.slots.iter().map(|&s| p.x[s as usize]).collect();
        self.lists = PairLists::new(self.slots.len(), true);
        self.lists.rebuild(&self.built_at, &self.radii(p, classes), &self.ids, self.skin_m);
        if !carried.is_empty() {
            let l = &mut self.lists;
            for b in 0..self.slots.len() {
                for q in l.start[b] as usize..l.start[b + 1] as usize {
                    if let Some(&(xi, theta)) = carried.get(&(self.ids[b], self.ids[l.j[q] as usize])) {
                        (l.xi[q], l.theta[q], l.active[q]) = (xi, theta, true);
                    }
                }
            }
        }
        self.stale = false;
        self.builds += 1;
        true
    }

    /// Skin, m: no ball moves more than half of it between two builds.
    pub fn skin_m(&self) -> f64 {
        self.skin_m
    }

    /// Each ball's radius, m.
    fn radii(&self, p: &Parts, classes: &[DClass]) -> Vec<f64> {
        self.slots.iter().map(|&s| classes[p.class[s as usize] as usize].radius_m).collect()
    }

    /// Evaluates every listed pair by `eval(owner slot, partner slot, springs)`, which returns
    /// the contact and its overlap ratio if the pair touches (advancing the springs) and `None`
    /// otherwise; a pair not touching has its springs cleared. Owners go in parallel blocks;
    /// the touching pairs come back in `hits`, in (owner, partner) order (the buffer is reused
    /// from step to step: allocated afresh, it would be mapped and zeroed by the system at every
    /// step).
    pub fn evaluate<F>(&mut self, eval: F, hits: &mut Vec<BallHit>)
    where
        F: Fn(usize, usize, Springs) -> Option<(ContactOut, f64)> + Sync,
    {
        let owners = block_starts(self.slots.len());
        let l = &mut self.lists;
        let bounds: Vec<usize> = owners.iter().map(|&o| l.start[o] as usize).collect();
        let (start, j, slots) = (&l.start, &l.j, &self.slots);
        let xi_b = split_at_ends(&mut l.xi, &bounds);
        let th_b = split_at_ends(&mut l.theta, &bounds);
        let act_b = split_at_ends(&mut l.active, &bounds);
        let blocks: Vec<Vec<BallHit>> = xi_b
            .into_par_iter()
            .zip(th_b)
            .zip(act_b)
            .enumerate()
            .map(|(blk, ((xi, theta), active))| {
                let mut hits = vec![];
                for b in owners[blk]..owners[blk + 1] {
                    let i = slots[b] as usize;
                    for q in start[b] as usize..start[b + 1] as usize {
                        let k = q - bounds[blk];
                        let jj = slots[j[q] as usize] as usize;
                        match eval(i, jj, Springs { xi: &mut xi[k], theta: &mut theta[k] }) {
                            Some((c, ratio)) => {
                                active[k] = true;
                                hits.push(BallHit { i, j: jj, c, ratio });
                            }
                            None => (xi[k], theta[k], active[k]) = ([0.0; 3], [0.0; 3], false),
                        }
                    }
                }
                hits
            })
            .collect();
        hits.clear();
        blocks.into_iter().for_each(|b| hits.extend(b));
    }

    /// The springs of the pairs touching at the last evaluation (and those a restore handed
    /// over, until the lists take them), by the pair's ids.
    fn held(&self) -> impl Iterator<Item = (PairKey, Held)> + '_ {
        let l = &self.lists;
        let listed = (0..self.ids.len().min(l.start.len().saturating_sub(1))).flat_map(move |b| {
            (l.start[b] as usize..l.start[b + 1] as usize)
                .filter(|&q| l.active[q])
                .map(move |q| ((self.ids[b], self.ids[l.j[q] as usize]), (l.xi[q], l.theta[q])))
        });
        listed.chain(self.pending.iter().map(|(k, h)| (*k, *h)))
    }

    /// The touching pairs' springs as manifold histories (slot 0), for a snapshot.
    pub fn histories(&self) -> impl Iterator<Item = (PairKey, History)> + '_ {
        self.held().map(|(k, (xi, theta))| {
            let mut h = History { theta, ..Default::default() };
            h.xi[0] = xi;
            (k, h)
        })
    }

    /// Starts afresh from a snapshot's ball-pair histories (slot 0 of each); the next refresh
    /// rebuilds the lists and takes them.
    pub fn restore(&mut self, saved: impl Iterator<Item = (PairKey, History)>) {
        *self = BallPairs { builds: self.builds, ..BallPairs::new(self.skin_m) };
        self.pending = saved.map(|(k, h)| (k, (h.xi[0], h.theta))).collect();
    }

    /// Number of touching ball pairs (springs held).
    pub fn touching(&self) -> usize {
        self.lists.active.iter().filter(|&&a| a).count() + self.pending.len()
    }

    /// Bytes held, for memory reports.
    pub fn bytes(&self) -> usize {
        self.lists.bytes() + self.slots.capacity() * 4 + self.ids.capacity() * 8 + self.built_at.capacity() * 24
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
    /// a box for 400 steps, with particles removed and added and the springs saved and
    /// restored on the way: at every step the lists give exactly the touching pairs that
    /// testing every pair gives, and each touching pair's springs have seen every step of its
    /// contact.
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
        let (mut touching_seen, mut longest) = (0, 0.0f64);
        let mut streak: HashMap<PairKey, f64> = HashMap::new();
        let mut hits = vec![];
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
            // Each touching pair's spring counts the steps it has touched without a break.
            pairs.evaluate(
                |i, j, s| {
                    ((p.x[j] - p.x[i]).norm_squared() < rs(i, j).powi(2)).then(|| {
                        s.xi[0] += 1.0;
                        s.theta[2] -= 1.0;
                        (ContactOut { f: V3::zeros(), ti: V3::zeros(), tj: V3::zeros() }, 0.0)
                    })
                },
                &mut hits,
            );
            let mut found: Vec<(usize, usize)> = hits.iter().map(|h| (h.i, h.j)).collect();
            assert!(found.windows(2).all(|w| w[0] < w[1]), "step {step}: hits not in (owner, partner) order");
            found.sort_unstable();
            let expected = touching_brute(&p, &classes);
            assert_eq!(found, expected, "step {step}");
            touching_seen += expected.len();
            let key = |(i, j): (usize, usize)| (p.id[i].0, p.id[j].0);
            streak = expected.iter().map(|&ij| (key(ij), streak.get(&key(ij)).unwrap_or(&0.0) + 1.0)).collect();
            let held: HashMap<PairKey, History> = pairs.histories().collect();
            assert_eq!(held.len(), streak.len(), "step {step}");
            for (k, n) in &streak {
                let h = held.get(k).unwrap_or_else(|| panic!("step {step}: no springs for {k:?}"));
                assert_eq!((h.xi[0][0], h.theta[2]), (*n, -*n), "step {step}, pair {k:?}");
                longest = longest.max(*n);
            }
            // A checkpoint and restore now and then: the springs come back by ids.
            if step % 61 == 30 {
                let saved: Vec<(PairKey, History)> = pairs.histories().collect();
                pairs.restore(saved.into_iter());
                pairs.invalidate();
            }
        }
        // The test means something only if pairs touched and the lists were rebuilt on the way.
        // Rebuilt by motion too, not only after the removals (4 of them).
        assert!(touching_seen > 1000 && pairs.builds > 8, "{touching_seen} touching, {} builds", pairs.builds);
        // And springs were carried through rebuilds, removals and restores.
        assert!(longest > 100.0, "longest contact {longest} steps");
    }
}
