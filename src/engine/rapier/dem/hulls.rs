//! The engine's own table of hull-hull pairs: each pair of hulls in the particles' Verlet lists
//! ([`super::balls`]) with its parry contact manifold, found by the engine's dispatcher
//! ([`super::dispatcher::CoherentManifolds`]) straight from the particles' poses.
//!
//! Rapier's narrow phase is left the hulls' pairs with wall pieces. A pair of the table holds
//! the pair's ids and slots and one manifold without solver data (88 bytes and 64 per point)
//! where a Rapier pair held its graph edge, solver contacts and per-collider records, and the
//! pass reads the table in order instead of the narrow phase's pair and collider arenas.
//!
//! - The table is rebuilt with the lists, from their hull pairs, carrying each manifold by the
//!   pair's ids; it is read in (owner id, partner id) order, so the sum over its pairs does not
//!   depend on the slots.
//! - A pair whose bounding spheres do not overlap cannot touch: its manifold is dropped. So a
//!   manifold exists only while its pair is certainly in the lists (no particle moves half a
//!   skin between builds), and it depends only on the poses since the bounding spheres last
//!   came to overlap, not on when the lists were built: a restored run, whose lists are built
//!   at the restore, goes on bit for bit from the saved manifolds.

use super::forces::{Contribution, Scratch};
use super::manifolds::{penetrating_points, to_v3, Body};
use super::{pose, DemEngine, PairKey};
use crate::material::contact::ContactOut;
use crate::material::manifold;
use rapier3d_f64::parry::query::{ContactManifold, PersistentQueryDispatcher};
use serde::{Deserialize, Serialize};
use std::collections::HashMap;

/// A hull pair's manifold: points without solver data.
pub(super) type Manifold = ContactManifold<(), ()>;

/// One pair of hulls in the lists.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub(super) struct HullPair {
    /// (owner id, partner id): the history's key, the table's order.
    pub key: PairKey,
    /// Owner's slot (the manifold's first body).
    pub i: u32,
    /// Partner's slot.
    pub j: u32,
    /// The pair's manifold (one at most for two convex shapes; none while the bounding spheres
    /// are apart).
    pub manifolds: Vec<Manifold>,
}

/// The table of hull pairs.
#[derive(Debug, Default)]
pub(super) struct HullPairs {
    /// The pairs, by key.
    pub pairs: Vec<HullPair>,
    /// Manifolds by pair ids, given by a restore, taken at the next build.
    pending: Vec<(PairKey, Vec<Manifold>)>,
}

impl HullPairs {
    /// The table of `found` (owner slot, partner slot, key), each pair with the manifold it had
    /// (or a restore gave it) if any.
    pub fn rebuild(&mut self, found: impl Iterator<Item = (u32, u32, PairKey)>) {
        let mut held: HashMap<PairKey, Vec<Manifold>, foldhash::fast::FixedState> = std::mem::take(&mut self.pending)
            .into_iter()
            .chain(self.pairs.drain(..).filter(|p| !p.manifolds.is_empty()).map(|p| (p.key, p.manifolds)))
            .collect();
        self.pairs =
            found.map(|(i, j, key)| HullPair { key, i, j, manifolds: held.remove(&key).unwrap_or_default() }).collect();
        self.pairs.sort_unstable_by_key(|p| p.key);
    }

    /// The pairs that hold a manifold, by key, for a snapshot.
    pub fn saved(&self) -> Vec<(PairKey, Vec<Manifold>)> {
        let mut out: Vec<_> =
            self.pairs.iter().filter(|p| !p.manifolds.is_empty()).map(|p| (p.key, p.manifolds.clone())).collect();
        out.extend(self.pending.iter().cloned());
        out.sort_by_key(|p| p.0);
        out
    }

    /// Starts afresh from a snapshot's manifolds: the next build takes them.
    pub fn restore(&mut self, saved: Vec<(PairKey, Vec<Manifold>)>) {
        *self = HullPairs { pairs: vec![], pending: saved };
    }

    /// Bytes held, for memory reports.
    pub fn bytes(&self) -> usize {
        let manifold = |m: &Manifold| {
            size_of::<Manifold>()
                + m.points.capacity() * size_of::<rapier3d_f64::parry::query::TrackedContact<()>>()
                + m.subshape_poses.as_ref().map_or(0, |_| 2 * size_of::<Option<rapier3d_f64::parry::math::Pose>>())
        };
        let of = |ms: &Vec<Manifold>| {
            ms.capacity().saturating_sub(ms.len()) * size_of::<Manifold>() + ms.iter().map(manifold).sum::<usize>()
        };
        self.pairs.capacity() * size_of::<HullPair>()
            + self.pairs.iter().map(|p| of(&p.manifolds)).sum::<usize>()
            + self.pending.iter().map(|p| size_of::<(PairKey, Vec<Manifold>)>() + of(&p.1)).sum::<usize>()
    }
}

impl DemEngine {
    /// What hull pair `hp` contributes this step (`s`: this thread's buffers): its manifold
    /// brought to the current poses, and the polyhedral law on its penetrating points.
    pub(super) fn hull_pair(&self, hp: &mut HullPair, dt: f64, s: &mut Scratch) -> Contribution {
        let p = &self.p;
        let (i, j) = (hp.i as usize, hp.j as usize);
        let (ci, cj) = (&self.classes[p.class[i] as usize], &self.classes[p.class[j] as usize]);
        let (Some(si), Some(sj)) = (&ci.solid, &cj.solid) else {
            return Contribution::None;
        };
        let reach = si.bounding_radius_m + sj.bounding_radius_m;
        if (p.x[j] - p.x[i]).norm_squared() >= reach * reach {
            if !hp.manifolds.is_empty() {
                hp.manifolds = Vec::new();
            }
            return Contribution::None;
        }
        let (p1, p2) = (pose(&p.x[i], &p.q[i], self.scale), pose(&p.x[j], &p.q[j], self.scale));
        let pos12 = p1.inv_mul(&p2);
        let (g1, g2) = (&*ci.shape, &*cj.shape);
        // Two convex shapes: the dispatcher supports them and needs no workspace.
        let _ = self.dispatcher.recording_near().contact_manifolds(
            &pos12,
            g1,
            g2,
            self.prediction,
            &mut hp.manifolds,
            &mut None,
        );
        let Some(m) = hp.manifolds.first() else {
            return Contribution::None;
        };
        let b1 = Body { pose: p1, shape: g1, faces: &ci.faces };
        let b2 = Body { pose: p2, shape: g2, faces: &cj.faces };
        let Some(n) = penetrating_points(m, &b1, &b2, 1.0 / self.scale, &mut s.pts) else {
            return Contribution::None;
        };
        s.points.clear();
        s.points.extend(s.pts.iter().map(|p| p.2));
        let points = &s.points;
        let pc = &self.pair_consts[p.class[i] as usize * self.n_class + p.class[j] as usize];
        let mut hist = self.history.get(&hp.key).copied().unwrap_or_default();
        let deepest = points.iter().map(|p| p.overlap_m).fold(0.0, f64::max);
        let out = manifold::evaluate(pc, to_v3(n), points, &self.motion(i), &self.motion(j), &mut hist, dt);
        let c = ContactOut { f: out.f, ti: out.ti, tj: out.tj };
        let ratio = deepest / (2.0 * ci.radius_m.min(cj.radius_m));
        Contribution::Pair { i, j, c, key: hp.key, hist, ratio }
    }
}
