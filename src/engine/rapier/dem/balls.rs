//! The particles' Verlet lists, and the contacts of the DEM rapier engine's pairs with a ball
//! (ball-ball and hull-ball), found and kept as the sphere engine keeps them: lists with a skin
//! ([`crate::engine::sphere::neighbors::PairLists`]) over every particle (a hull by its bounding
//! sphere about its centre of mass, which turning does not move), rebuilt when a particle has
//! moved half a skin since the last build or the particles changed, with each ball pair's
//! tangential and rolling springs stored in the lists.
//!
//! Balls have no Rapier collider, so a scene of sphere fines and hull coarse grains pays parry
//! only for the pairs of hulls, and no hash map for the fines' springs. The pairs of two hulls
//! a build finds are left out of the lists (their springs live in the manifold histories):
//! they are the candidates of the hull pair table ([`super::hulls`]), which
//! [`BallPairs::take_hull_pairs`] hands them to after each build. Each pair
//! is owned as on the sphere engine (the larger, by the radius the lists use, the lower id
//! between equal ones) and evaluated from the owner, so the normal of a ball pair points the
//! same way on both engines.
//! The lists hold every pair within the skin whenever a pair can touch, and the touching pairs
//! are summed in (owner, partner) order, so the forces do not depend on when the lists were
//! built. A rebuild with the same balls carries the springs by index (the lists' merge); after
//! particles were inserted, removed or restored, by the pair's ids: a restored run, which
//! builds the lists afresh from the saved springs, goes on bit for bit.
//!
//! Pairs of two balls go through the sphere engine's lane kernel, four contacts at a time
//! ([`crate::engine::sphere::batch`]), as on the sphere engine; under EPSD rolling, whose
//! rolling spring the lane kernel lacks, through the scalar kernel. Both give the same bits.

use super::ledger::Partner;
use super::{DClass, DemEngine, PairKey, Parts};
use crate::engine::sphere::batch::{evaluate_batch, in_lanes, BallContact, BallResult, Balls};
use crate::engine::sphere::neighbors::{block_starts, split_at_ends, PairLists};
use crate::material::contact::{evaluate, ContactOut, Kin, Springs};
use crate::material::manifold::{self, History, Point};
use crate::math::V3;
use rayon::prelude::*;
use std::collections::HashMap;

/// A pair's springs: tangential ξ (m) and rolling θ (rad).
type Held = ([f64; 3], [f64; 3]);

/// One touching pair with a ball of a step.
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
    /// Lists over the listed particles (position in `slots`), with each pair's springs.
    lists: PairLists,
    /// Particle slot of each listed particle (every particle, in slot order).
    slots: Vec<u32>,
    /// Particle id of each listed particle at the last build (the springs' keys, whatever
    /// changed since).
    ids: Vec<u64>,
    /// Centres of the listed particles at the last build, m.
    built_at: Vec<V3>,
    /// Springs by pair ids, given by a restore, taken into the lists at the next build.
    pending: HashMap<PairKey, Held>,
    /// Whether the lists must be rebuilt (particles inserted, removed or restored).
    stale: bool,
    /// Skin, m.
    skin_m: f64,
    /// Builds so far.
    builds: u64,
    /// Each block of owners' buffers of the last evaluation.
    blocks: Vec<BlockBuffers>,
    /// The pairs of two hulls of the last build, as (owner, partner) positions in `slots`,
    /// until [`BallPairs::take_hull_pairs`] takes them.
    hulls: Vec<(u32, u32)>,
}

/// One block of owners' touching pairs and its contacts for the lane kernel.
#[derive(Debug, Default)]
struct BlockBuffers {
    /// The block's touching pairs, in (owner, partner) order.
    hits: Vec<BallHit>,
    /// (hit, pair within the block) of each contact in `batch`.
    lanes: Vec<(u32, u32)>,
    /// Touching pairs of two balls for the lane kernel.
    batch: Vec<BallContact>,
    /// Their results.
    results: Vec<BallResult>,
}

/// No force and no torques: a hit whose contact the lane kernel has yet to evaluate.
const NO_FORCE: ContactOut =
    ContactOut { f: V3::new(0.0, 0.0, 0.0), ti: V3::new(0.0, 0.0, 0.0), tj: V3::new(0.0, 0.0, 0.0) };

/// What the lane kernel's pairs are read from: the particles as [`Balls`], which classes are
/// balls, and the step, s.
pub(super) struct BallsView<'a> {
    /// The particles, their classes' radii and the pair constants.
    pub balls: Balls<'a>,
    /// Whether each class is a ball.
    pub ball: &'a [bool],
    /// Step, s.
    pub dt: f64,
}

impl BallsView<'_> {
    /// Whether listed particles `i` (the owner) and `j` are two balls whose law the lane kernel
    /// has ([`in_lanes`]): a lane pair.
    fn lane_pair(&self, i: usize, j: usize) -> bool {
        let b = &self.balls;
        self.ball[b.class[i] as usize] && self.ball[b.class[j] as usize] && in_lanes(b.konst(i, j))
    }

    /// Whether lane pair `i`, `j` touches.
    fn touching(&self, i: usize, j: usize) -> bool {
        let b = &self.balls;
        overlapping(&(b.x[j] - b.x[i]), b.radius(i) + b.radius(j))
    }
}

/// Whether two balls whose centres are `d` apart (m) and whose radii sum to `rs_m` overlap: the
/// test of both ball kernels, the lane kernel's ([`BallsView::touching`]) and the scalar one's
/// ([`DemEngine::ball_pair`]).
#[inline(always)]
fn overlapping(d: &V3, rs_m: f64) -> bool {
    d.norm_squared() < rs_m * rs_m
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
    /// once some listed particle has moved more than half a skin since the last build (two
    /// closing from the skin's edge need a full skin between them). Returns whether it rebuilt.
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
            self.build(p, classes);
            return true;
        }
        let mut carried = std::mem::take(&mut self.pending);
        carried.extend(self.held());
        self.slots = (0..p.id.len() as u32).collect();
        self.ids = self.slots.iter().map(|&s| p.id[s as usize].0).collect();
        self.built_at = self.slots.iter().map(|&s| p.x[s as usize]).collect();
        self.lists = PairLists::new(self.slots.len(), true);
        self.build(p, classes);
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
        true
    }

    /// Builds the lists at `built_at`, the pairs of two hulls set aside for the hull pair table.
    fn build(&mut self, p: &Parts, classes: &[DClass]) {
        let slots = &self.slots;
        let hull = |b: usize| !classes[p.class[slots[b] as usize] as usize].ball;
        let radii = self.radii(p, classes);
        self.hulls =
            self.lists.rebuild_keeping(&self.built_at, &radii, &self.ids, self.skin_m, |i, j| hull(i) && hull(j));
        self.builds += 1;
    }

    /// Skin, m: no ball moves more than half of it between two builds.
    pub fn skin_m(&self) -> f64 {
        self.skin_m
    }

    /// Each listed particle's radius, m: a ball's, a hull's bounding radius.
    fn radii(&self, p: &Parts, classes: &[DClass]) -> Vec<f64> {
        let reach = |c: &DClass| c.solid.as_ref().map_or(c.radius_m, |s| s.bounding_radius_m);
        self.slots.iter().map(|&s| reach(&classes[p.class[s as usize] as usize])).collect()
    }

    /// Evaluates every listed pair (each has a ball): two balls whose law is in the lane kernel by
    /// [`evaluate_batch`] (the sphere engine's kernel, four contacts at a time), every other pair
    /// by `eval(owner slot, partner slot, springs)`, which returns the contact and its overlap
    /// ratio if the pair touches (advancing the springs) and `None` otherwise. A pair not
    /// touching has its springs cleared. Owners go in parallel blocks; the touching pairs are
    /// then [`BallPairs::hits`], in (owner, partner) order. Each block's buffers are kept from
    /// step to step: allocated afresh, they would be mapped and zeroed by the system at every
    /// step.
    pub fn evaluate<F>(&mut self, on: &BallsView, eval: F)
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
        self.blocks.resize_with(owners.len().saturating_sub(1), Default::default);
        self.blocks.par_iter_mut().zip(xi_b).zip(th_b).zip(act_b).enumerate().for_each(
            |(blk, (((buf, xi), theta), active))| {
                buf.hits.clear();
                buf.lanes.clear();
                buf.batch.clear();
                for b in owners[blk]..owners[blk + 1] {
                    let i = slots[b] as usize;
                    for q in start[b] as usize..start[b + 1] as usize {
                        let k = q - bounds[blk];
                        let jj = slots[j[q] as usize] as usize;
                        debug_assert!(
                            on.ball[on.balls.class[i] as usize] || on.ball[on.balls.class[jj] as usize],
                            "pairs of two hulls are the hull pair table's"
                        );
                        if on.lane_pair(i, jj) {
                            if on.touching(i, jj) {
                                // The contact goes to the batch; its hit waits for it.
                                active[k] = true;
                                buf.lanes.push((buf.hits.len() as u32, k as u32));
                                buf.batch.push(BallContact { i: i as u32, j: jj as u32, xi: xi[k] });
                                buf.hits.push(BallHit { i, j: jj, c: NO_FORCE, ratio: 0.0 });
                            } else {
                                (xi[k], theta[k], active[k]) = ([0.0; 3], [0.0; 3], false);
                            }
                            continue;
                        }
                        match eval(i, jj, Springs { xi: &mut xi[k], theta: &mut theta[k] }) {
                            Some((c, ratio)) => {
                                active[k] = true;
                                buf.hits.push(BallHit { i, j: jj, c, ratio });
                            }
                            None => (xi[k], theta[k], active[k]) = ([0.0; 3], [0.0; 3], false),
                        }
                    }
                }
                evaluate_batch(&on.balls, &buf.batch, on.dt, &mut buf.results);
                for (&(h, k), r) in buf.lanes.iter().zip(&buf.results) {
                    let hit = &mut buf.hits[h as usize];
                    let d_min = 2.0 * on.balls.radius(hit.i).min(on.balls.radius(hit.j));
                    (hit.c, hit.ratio) = (r.c, r.overlap_m / d_min);
                    xi[k as usize] = r.xi;
                }
            },
        );
    }

    /// The pairs of two hulls the last build found, as (owner slot, partner slot), owners'
    /// positions ascending: every pair of hulls whose bounding spheres can overlap before the
    /// next build. Taken once per build (empty until the next one).
    pub fn take_hull_pairs(&mut self) -> Vec<(u32, u32)> {
        let slots = &self.slots;
        let mut out = std::mem::take(&mut self.hulls);
        for (i, j) in &mut out {
            (*i, *j) = (slots[*i as usize], slots[*j as usize]);
        }
        out
    }

    /// The touching pairs of the last [`BallPairs::evaluate`], in (owner, partner) order.
    pub fn hits(&self) -> impl Iterator<Item = &BallHit> + '_ {
        self.blocks.iter().flat_map(|b| &b.hits)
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

    /// Starts afresh from a snapshot's histories of pairs with a ball (slot 0 of each); the next
    /// refresh rebuilds the lists and takes them.
    pub fn restore(&mut self, saved: impl Iterator<Item = (PairKey, History)>) {
        *self = BallPairs { builds: self.builds, ..BallPairs::new(self.skin_m) };
        self.pending = saved.map(|(k, h)| (k, (h.xi[0], h.theta))).collect();
    }

    /// Number of touching pairs (springs held).
    pub fn touching(&self) -> usize {
        self.lists.active.iter().filter(|&&a| a).count() + self.pending.len()
    }

    /// Bytes held, for memory reports.
    pub fn bytes(&self) -> usize {
        let blocks: usize = self
            .blocks
            .iter()
            .map(|b| {
                b.hits.capacity() * size_of::<BallHit>()
                    + b.lanes.capacity() * 8
                    + b.batch.capacity() * size_of::<BallContact>()
                    + b.results.capacity() * size_of::<BallResult>()
            })
            .sum();
        self.lists.bytes()
            + self.hulls.capacity() * 8
            + self.slots.capacity() * 4
            + self.ids.capacity() * 8
            + self.built_at.capacity() * 24
            + blocks
    }
}

/// Feature key of a ball's one point on a hull: the same whatever feature of the hull is
/// nearest, so the pair's spring carries over as the ball rolls from a face over an edge.
const BALL_POINT: u64 = 1;

impl DemEngine {
    /// The contact of listed particles `i` (the owner) and `j` with springs `springs`, and its
    /// overlap over the smaller diameter, if they touch: two balls by [`DemEngine::ball_pair`],
    /// a ball and a hull by [`DemEngine::ball_on_hull`]; two hulls are the hull pair table's.
    pub(super) fn listed_pair(&self, i: usize, j: usize, springs: Springs, dt: f64) -> Option<(ContactOut, f64)> {
        let (ci, cj) = (&self.classes[self.p.class[i] as usize], &self.classes[self.p.class[j] as usize]);
        match (ci.ball, cj.ball) {
            (true, true) => self.ball_pair(i, j, springs, dt),
            (false, true) => self.ball_on_hull(i, j, springs, dt),
            (true, false) => self.ball_on_hull(j, i, springs, dt).map(|(c, r)| {
                // Evaluated from the hull: the owner's force and torque are the ball's.
                (ContactOut { f: -c.f, ti: c.tj, tj: c.ti }, r)
            }),
            (false, false) => None,
        }
    }

    /// The contact of hull `h` and ball `b` (force and torques on the hull, `ti`, and on the
    /// ball, `tj`), if the ball reaches the hull's surface: one point, the surface point nearest
    /// the ball's centre, overlap the radius less the centre's distance to the surface, normal
    /// from the surface point to the centre (the face normal while the centre is inside), and
    /// the polyhedral law on that one point (the sphere law, with the hull's lever arm in the
    /// dashpot's mass). The springs are the pair's whatever feature of the hull is nearest.
    fn ball_on_hull(&self, h: usize, b: usize, springs: Springs, dt: f64) -> Option<(ContactOut, f64)> {
        let p = &self.p;
        let (ch, cb) = (&self.classes[p.class[h] as usize], &self.classes[p.class[b] as usize]);
        let solid = ch.solid.as_ref()?;
        let rb = cb.radius_m;
        let d = p.x[b] - p.x[h];
        let reach = solid.bounding_radius_m + rb;
        if d.norm_squared() >= reach * reach {
            return None;
        }
        let q = &p.q[h];
        let turn = nalgebra::UnitQuaternion::new_unchecked(nalgebra::Quaternion::new(q[0], q[1], q[2], q[3]));
        let near = solid.closest(&turn.inverse_transform_vector(&d), rb)?;
        let overlap_m = rb - near.distance_m;
        let n = turn * near.normal;
        let surface = p.x[h] + turn * near.point;
        let at = (surface + p.x[b] - n * rb) * 0.5;
        let pc = &self.pair_consts[p.class[h] as usize * self.n_class + p.class[b] as usize];
        let mut hist = History { theta: *springs.theta, ..Default::default() };
        (hist.features[0], hist.xi[0]) = (BALL_POINT, *springs.xi);
        let point = Point { at, overlap_m, features: BALL_POINT };
        let (mh, mb) = (self.motion(h), self.motion(b));
        let out = manifold::evaluate(pc, n, &[point], &mh, &mb, &mut hist, dt);
        self.ledger.note(p.id[h].0, Partner::Particle(p.id[b].0), &out, &[point], n, &mh, &mb);
        (*springs.xi, *springs.theta) = (hist.xi[0], hist.theta);
        let c = ContactOut { f: out.f, ti: out.ti, tj: out.tj };
        Some((c, overlap_m / (2.0 * ch.radius_m.min(rb))))
    }

    /// The contact of balls `i` (the owner) and `j` with springs `springs`, the sphere engine's
    /// from the centres, and its overlap over the smaller diameter, if they touch: the scalar
    /// kernel, for the pairs the lane kernel does not take (EPSD rolling).
    fn ball_pair(&self, i: usize, j: usize, springs: Springs, dt: f64) -> Option<(ContactOut, f64)> {
        let p = &self.p;
        let (ci, cj) = (&self.classes[p.class[i] as usize], &self.classes[p.class[j] as usize]);
        let (ri, rj) = (ci.radius_m, cj.radius_m);
        let d = p.x[j] - p.x[i];
        let rs = ri + rj;
        if !overlapping(&d, rs) {
            return None;
        }
        let pc = &self.pair_consts[p.class[i] as usize * self.n_class + p.class[j] as usize];
        let dist = d.norm_squared().sqrt();
        let overlap = rs - dist;
        let (bi, bj) = (Kin { v: p.v[i], w: p.w[i], lever: ri }, Kin { v: p.v[j], w: p.w[j], lever: rj });
        let c = evaluate(pc, d * (1.0 / dist), overlap, &bi, &bj, springs, dt);
        Some((c, overlap / (2.0 * ri.min(rj))))
    }
}

#[cfg(test)]
#[path = "balls_tests.rs"]
mod tests;
