//! The engine's own table of hull-hull pairs: each pair of hulls in the particles' Verlet lists
//! ([`super::balls`]) with its parry contact manifold, found by the engine's dispatcher
//! ([`super::dispatcher::CoherentManifolds`]) straight from the particles' poses.
//!
//! (Hulls' pairs with wall pieces are [`super::wall_pairs`]'.) A pair of the table holds
//! its two slots, while the bounding spheres overlap one boxed manifold without solver data
//! (with a boxed separation record while it is recorded apart), and while it touches its boxed
//! contact history (40 bytes a pair, 96 bytes and 64 per point a manifold, 72 bytes a record,
//! 280 bytes a history; on the penetration depth no manifold, and instead a boxed
//! [`super::sat::Memory`] of the pair's candidate axes or its gap), where a Rapier pair held its graph edge, solver contacts and
//! per-collider records and the history lived in a map rebuilt at every step. The pass reads
//! and updates the table in order. Most listed pairs are apart (in a settled hull bed 158,000
//! listed, 66,000 with overlapping spheres, 22,000 touching), so the table keeps no key, no
//! manifold and no history for them: a key is the two slots' ids at the table's build.
//!
//! - The table is rebuilt with the lists, from the pairs of two hulls they set aside, carrying
//!   each manifold by the pair's ids; it is read in (owner id, partner id) order, so the sum over
//!   its pairs does not depend on the slots.
//! - A pair whose bounding spheres do not overlap cannot touch: its manifold is dropped. So a
//!   manifold exists only while its pair is certainly in the lists (no particle moves half a
//!   skin between builds), and it depends only on the poses since the bounding spheres last
//!   came to overlap, not on when the lists were built: a restored run, whose lists are built
//!   at the restore, goes on bit for bit from the saved manifolds.

use super::dispatcher::{Apart, CoherentManifolds, Separation};
use super::forces::{Contribution, Scratch};
use super::ledger::Partner;
use super::manifolds::{penetrating_points, to_v3, Body};
use super::sat::{depth_points, Memory, Placed};
use super::{pose, DemEngine, PairKey};
use crate::material::contact::ContactOut;
use crate::material::manifold::{self, History};
use rapier3d_f64::parry::math::Pose;
use rapier3d_f64::parry::query::{ContactManifold, PersistentQueryDispatcher};
use rapier3d_f64::parry::shape::Shape;
use std::collections::HashMap;

/// A hull pair's manifold: points without solver data, and the pair's separation record while
/// it is recorded apart.
pub(super) type Manifold = ContactManifold<Apart, ()>;

/// One pair of hulls in the lists.
#[derive(Debug)]
pub(super) struct HullPair {
    /// Owner's slot (the manifold's first body).
    pub i: u32,
    /// Partner's slot.
    pub j: u32,
    /// The pair's manifold (one for two convex shapes), none while the bounding spheres are
    /// apart, and none on the penetration depth (`hull_overlap: Depth`), which needs none.
    pub manifold: Option<Box<Manifold>>,
    /// The contact's history after the last step, none while the pair does not touch.
    pub history: Option<Box<History>>,
    /// What the penetration depth's search keeps of the pair (`hull_overlap: Depth`): the axis it
    /// tries first and, while the pair touches, its candidate axes.
    pub depth: Memory,
}

/// The table of hull pairs.
#[derive(Debug, Default)]
pub(super) struct HullPairs {
    /// The pairs, by key.
    pub pairs: Vec<HullPair>,
    /// Particle id of each slot at the last build: the pairs' keys whatever changed since.
    pub ids: Vec<u64>,
    /// Manifolds by pair ids, given by a restore, taken at the next build.
    pending: Vec<(PairKey, Vec<Manifold>)>,
    /// Histories by pair ids, given by a restore, taken at the next build.
    pending_histories: Vec<(PairKey, History)>,
}

/// What a pair carries across a rebuild.
type Held = (Option<Box<Manifold>>, Option<Box<History>>);

/// Key of pair `hp` from each slot's particle id `ids`: (owner id, partner id).
pub(super) fn key(ids: &[u64], hp: &HullPair) -> PairKey {
    (ids[hp.i as usize], ids[hp.j as usize])
}

impl HullPairs {
    /// The table of `found` (owner slot, partner slot) for particles of ids `ids` (by slot), each
    /// pair with the manifold and history it had (or a restore gave it) if any.
    pub fn rebuild(&mut self, found: Vec<(u32, u32)>, ids: Vec<u64>) {
        let old = std::mem::replace(&mut self.ids, ids);
        let mut held: HashMap<PairKey, Held, foldhash::fast::FixedState> = HashMap::default();
        for (k, ms) in std::mem::take(&mut self.pending) {
            held.entry(k).or_default().0 = ms.into_iter().next().map(Box::new);
        }
        for (k, h) in std::mem::take(&mut self.pending_histories) {
            held.entry(k).or_default().1 = Some(Box::new(h));
        }
        for p in self.pairs.drain(..).filter(|p| p.manifold.is_some() || p.history.is_some()) {
            held.insert(key(&old, &p), (p.manifold, p.history));
        }
        let mut keyed: Vec<(PairKey, u32, u32)> =
            found.into_iter().map(|(i, j)| ((self.ids[i as usize], self.ids[j as usize]), i, j)).collect();
        keyed.sort_unstable();
        // Sized exactly: collected in place, the table would keep the keyed pairs' larger
        // allocation.
        self.pairs = Vec::with_capacity(keyed.len());
        self.pairs.extend(keyed.into_iter().map(|(k, i, j)| {
            let (manifold, history) = held.remove(&k).unwrap_or_default();
            HullPair { i, j, manifold, history, depth: Memory::default() }
        }));
    }

    /// The pairs that hold a manifold, by key, for a snapshot.
    pub fn saved(&self) -> Vec<(PairKey, Vec<Manifold>)> {
        let held = self.pairs.iter().filter_map(|p| Some((key(&self.ids, p), vec![(**p.manifold.as_ref()?).clone()])));
        let mut out: Vec<_> = held.chain(self.pending.iter().cloned()).collect();
        out.sort_by_key(|p| p.0);
        out
    }

    /// The touching pairs' histories by key (and those a restore gave, until a build takes
    /// them), for a snapshot.
    pub fn histories(&self) -> impl Iterator<Item = (PairKey, History)> + '_ {
        let held = self.pairs.iter().filter_map(|p| Some((key(&self.ids, p), **p.history.as_ref()?)));
        held.chain(self.pending_histories.iter().copied())
    }

    /// Number of touching pairs (histories held).
    pub fn touching(&self) -> usize {
        self.pairs.iter().filter(|p| p.history.is_some()).count() + self.pending_histories.len()
    }

    /// Starts afresh from a snapshot's manifolds and histories of hull pairs: the next build
    /// takes them.
    pub fn restore(&mut self, saved: Vec<(PairKey, Vec<Manifold>)>, histories: Vec<(PairKey, History)>) {
        *self = HullPairs { pairs: vec![], ids: vec![], pending: saved, pending_histories: histories };
    }

    /// Bytes held, for memory reports.
    pub fn bytes(&self) -> usize {
        self.pairs.capacity() * size_of::<HullPair>()
            + self.ids.capacity() * 8
            + self.pairs.iter().filter_map(|p| p.manifold.as_deref()).map(manifold_bytes).sum::<usize>()
            + self.pairs.iter().map(|p| p.depth.bytes()).sum::<usize>()
            + self.touching() * size_of::<History>()
            + self
                .pending
                .iter()
                .map(|p| size_of::<(PairKey, Vec<Manifold>)>() + p.1.iter().map(manifold_bytes).sum::<usize>())
                .sum::<usize>()
    }
}

/// Bytes a boxed manifold holds: the manifold, its points' capacity and its separation record.
pub(super) fn manifold_bytes(m: &Manifold) -> usize {
    size_of::<Manifold>()
        + m.points.capacity() * size_of::<rapier3d_f64::parry::query::TrackedContact<()>>()
        + m.data.0.as_ref().map_or(0, |_| size_of::<Separation>())
}

/// Brings the boxed manifold `boxed` of shapes `g1`, `g2` at relative pose `pos12` to that
/// pose under dispatcher `d` (two convex shapes: one manifold, no workspace), through this
/// thread's vector `scratch`, since the dispatcher works on a vector of manifolds; the box is
/// kept when there was one.
pub(super) fn update_boxed(
    d: &CoherentManifolds,
    pos12: &Pose,
    g1: &dyn Shape,
    g2: &dyn Shape,
    prediction: f64,
    boxed: &mut Option<Box<Manifold>>,
    scratch: &mut Vec<Manifold>,
) {
    scratch.clear();
    if let Some(m) = boxed.as_deref_mut() {
        scratch.push(std::mem::replace(m, Manifold::new()));
    }
    let _ = d.contact_manifolds(pos12, g1, g2, prediction, scratch, &mut None);
    debug_assert!(scratch.len() <= 1, "two convex shapes have one manifold");
    if let Some(m) = scratch.first_mut() {
        // Points are pushed one by one, so their vector's capacity doubles past what it holds
        // (a third of the points' bytes in a hull bed); it is trimmed, which reallocates only
        // when a manifold's point count falls. Nothing reads a capacity.
        m.points.shrink_to_fit();
    }
    match (scratch.pop(), boxed.as_deref_mut()) {
        (Some(m), Some(b)) => *b = m,
        (Some(m), None) => *boxed = Some(Box::new(m)),
        (None, _) => *boxed = None,
    }
}

/// How many pairs ahead of the one evaluated the pass asks for a pair's boxes, and half as
/// many for the separation record inside its manifold's box.
const AHEAD: usize = 8;

/// Asks the processor to bring the memory at `p` into its caches and goes on without waiting:
/// the boxes of the pair table lie all over the heap, and waiting for them was about 12% of a
/// flowing charge's step (`docs/RAPIER-NOTES.md`).
#[inline(always)]
fn prefetch<T>(p: *const T) {
    #[cfg(target_arch = "x86_64")]
    #[allow(unsafe_code)]
    // SAFETY: SSE is part of the x86_64 baseline, and a prefetch is a hint: it reads nothing the
    // program sees and does not fault, whatever the address.
    unsafe {
        std::arch::x86_64::_mm_prefetch::<{ std::arch::x86_64::_MM_HINT_T0 }>(p.cast())
    };
    #[cfg(not(target_arch = "x86_64"))]
    let _ = p;
}

impl DemEngine {
    /// What the pairs of `run` contribute this step, in order, without the pairs that do not
    /// touch ([`DemEngine::hull_pair`] on each; `s`: this thread's buffers). The pairs' boxes are
    /// asked for [`AHEAD`] pairs ahead, so that loading them overlaps the work on the pairs
    /// before.
    pub(super) fn hull_run(&self, run: &mut [HullPair], dt: f64, s: &mut Scratch) -> Vec<Contribution> {
        // Sized for the run, so that it is allocated once and never grows.
        let mut out = Vec::with_capacity(run.len());
        for k in 0..run.len() {
            if let Some(ahead) = run.get(k + AHEAD) {
                if let Some(m) = ahead.manifold.as_deref() {
                    prefetch(m);
                }
                if let Some(h) = ahead.history.as_deref() {
                    prefetch(h);
                }
                if let (Some(kept), _) = ahead.depth.heap() {
                    prefetch(kept);
                }
            }
            // The manifold's box came AHEAD / 2 pairs ago: its separation record and the first
            // of its points (the law's first read of the pair, a miss otherwise).
            if let Some(m) = run.get(k + AHEAD / 2).and_then(|p| p.manifold.as_deref()) {
                if let Some(r) = m.data.0.as_deref() {
                    prefetch(r);
                }
                if let Some(pt) = m.points.first() {
                    prefetch(pt);
                }
            }
            if let Some(ids) = run.get(k + AHEAD / 2).and_then(|p| p.depth.heap().1) {
                prefetch(ids);
            }
            let c = self.hull_pair(&mut run[k], dt, s);
            if !c.is_none() {
                out.push(c);
            }
        }
        out
    }

    /// What hull pair `hp` contributes this step (`s`: this thread's buffers): the polyhedral
    /// law on the points of the pair's penetration depth (`hull_overlap: Depth`), or of its
    /// manifold brought to the current poses, which updates the pair's history; a pair that
    /// does not touch drops its history.
    fn hull_pair(&self, hp: &mut HullPair, dt: f64, s: &mut Scratch) -> Contribution {
        let c = self.hull_contact(hp, dt, s);
        if c.is_none() {
            hp.history = None;
        }
        c
    }

    /// [`DemEngine::hull_pair`] but for dropping the history of a pair that does not touch.
    fn hull_contact(&self, hp: &mut HullPair, dt: f64, s: &mut Scratch) -> Contribution {
        let p = &self.p;
        let (i, j) = (hp.i as usize, hp.j as usize);
        let (ci, cj) = (&self.classes[p.class[i] as usize], &self.classes[p.class[j] as usize]);
        let (Some(si), Some(sj)) = (&ci.solid, &cj.solid) else {
            unreachable!("the table holds pairs of two hulls, and every hull class has its solid");
        };
        let reach = si.bounding_radius_m + sj.bounding_radius_m;
        if (p.x[j] - p.x[i]).norm_squared() >= reach * reach {
            hp.manifold = None;
            return Contribution::None;
        }
        let (p1, p2) = (pose(&p.x[i], &p.q[i], self.scale), pose(&p.x[j], &p.q[j], self.scale));
        let (g1, g2) = (&*ci.shape, &*cj.shape);
        let pc = &self.pair_consts[p.class[i] as usize * self.n_class + p.class[j] as usize];
        let hulls =
            (g1.as_convex_polyhedron().zip(ci.sat.as_deref()), g2.as_convex_polyhedron().zip(cj.sat.as_deref()));
        let (n, rounded, couple) = match (self.depth, hulls) {
            (true, (Some((c1, q1)), Some((c2, q2)))) => {
                // The depth tells from the poses alone whether the pair touches: no manifold.
                hp.manifold = None;
                let (h1, h2) = (Placed { hull: c1, prep: q1, pose: p1 }, Placed { hull: c2, prep: q2, pose: p2 });
                let Some(found) = depth_points(
                    (&h1, &h2),
                    1.0 / self.scale,
                    (&mut s.world.0, &mut s.world.1),
                    (&mut s.points, &mut s.along),
                    &mut hp.depth,
                ) else {
                    return Contribution::None;
                };
                (found.n, found.rounded, found.couple)
            }
            _ => {
                // Two convex shapes: the dispatcher supports them and needs no workspace.
                let d = self.dispatcher.recording_near().reaching(cj.reach);
                update_boxed(&d, &p1.inv_mul(&p2), g1, g2, self.prediction, &mut hp.manifold, &mut s.manifolds);
                let Some(m) = hp.manifold.as_deref() else {
                    return Contribution::None;
                };
                let b1 = Body { pose: p1, shape: g1, faces: &ci.faces };
                let b2 = Body { pose: p2, shape: g2, faces: &cj.faces };
                let Some(n) = penetrating_points(m, &b1, &b2, 1.0 / self.scale, &mut s.pts) else {
                    return Contribution::None;
                };
                s.points.clear();
                s.points.extend(s.pts.iter().map(|p| p.2));
                (to_v3(n), None, crate::math::V3::zeros())
            }
        };
        let points = &s.points;
        // The law updates the history in its box (a new contact's starts empty).
        let hist = hp.history.get_or_insert_with(Box::default);
        // A rounded contact's points include vertices below faces up to ROUND_REACH times its
        // overlap: its overlap is the δ the law acts on.
        let deepest = rounded.unwrap_or_else(|| points.iter().map(|p| p.overlap_m).fold(0.0, f64::max));
        let (mi, mj) = (self.motion(i), self.motion(j));
        let out = match rounded {
            Some(delta) => manifold::evaluate_along(pc, (delta, n, couple), (points, &s.along), (&mi, &mj), hist, dt),
            None => manifold::evaluate(pc, n, points, &mi, &mj, hist, dt),
        };
        self.ledger.note(p.id[i].0, Partner::Particle(p.id[j].0), &out, points, n, &mi, &mj);
        let c = ContactOut { f: out.f, ti: out.ti, tj: out.tj };
        let ratio = deepest / (2.0 * ci.radius_m.min(cj.radius_m));
        Contribution::Pair { i, j, c, ratio }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A history told apart by its first spring.
    fn marked(x: f64) -> History {
        let mut h = History::default();
        h.xi[0] = [x, 0.0, 0.0];
        h
    }

    /// The sizes the module doc gives (what the memory figures of `hopper-dem bench` are made
    /// of), so that a change of layout here or in parry shows.
    #[test]
    fn a_pair_manifold_record_and_history_have_the_sizes_the_doc_gives() {
        let point = size_of::<rapier3d_f64::parry::query::TrackedContact<()>>();
        let sizes = (size_of::<HullPair>(), size_of::<Manifold>(), point, size_of::<Separation>());
        assert_eq!(sizes, (40, 96, 64, 72));
        assert_eq!(size_of::<History>(), 280);
    }

    /// Particles are removed and the slots shift: a rebuild carries each pair's manifold and
    /// history by the ids at the last build, orders the pairs by key, and a pair that left the
    /// lists takes its state with it; a restore's state comes back at the next build.
    #[test]
    fn a_rebuild_carries_manifolds_and_histories_by_ids_and_orders_by_key() {
        let mut t = HullPairs::default();
        t.rebuild(vec![(0, 1), (2, 1), (0, 2)], vec![30, 10, 20]);
        let keys: Vec<PairKey> = t.pairs.iter().map(|p| key(&t.ids, p)).collect();
        assert_eq!(keys, vec![(20, 10), (30, 10), (30, 20)]);
        t.pairs[1].manifold = Some(Box::new(Manifold::with_data(7, 9, Apart::default())));
        t.pairs[1].history = Some(Box::new(marked(1.5)));
        t.pairs[2].history = Some(Box::new(marked(2.5)));
        assert_eq!(t.touching(), 2);
        // Id 20 is removed: ids 30 and 10 move to slots 1 and 0; (30, 10) is listed again.
        t.rebuild(vec![(1, 0)], vec![10, 30]);
        assert_eq!(t.pairs.len(), 1);
        let p = &t.pairs[0];
        assert_eq!((key(&t.ids, p), p.i, p.j), ((30, 10), 1, 0));
        assert_eq!(p.manifold.as_ref().map(|m| (m.subshape1, m.subshape2)), Some((7, 9)));
        assert_eq!(p.history.as_deref(), Some(&marked(1.5)));
        let (saved, histories): (Vec<_>, Vec<_>) = (t.saved(), t.histories().collect());
        assert_eq!((saved.len(), histories), (1, vec![((30, 10), marked(1.5))]));
        // A restore: nothing is listed until the next build, which takes the saved state.
        t.restore(saved, vec![((30, 10), marked(1.5))]);
        assert_eq!((t.pairs.len(), t.touching(), t.histories().count()), (0, 1, 1));
        t.rebuild(vec![(0, 1)], vec![30, 10]);
        let p = &t.pairs[0];
        assert!(p.manifold.is_some());
        assert_eq!(p.history.as_deref(), Some(&marked(1.5)));
    }
}
