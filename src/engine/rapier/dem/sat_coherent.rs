//! What the penetration depth's search (the parent module) keeps of a touching pair from one step
//! to the next: the axes that may be near the least while the two hulls move little relative to
//! each other, so that a step tries those instead of every axis and gives the same contact bit
//! for bit.
//!
//! At a search that finds the pair touching with least overlap L, the candidates are every axis
//! whose overlap then may lie within `R = ROUND_REACH L + slack + MARGIN` (units): each face
//! whose lower bound and deepest depth are within R, each edge whose cap may hold an axis within
//! R (the pruned search's own bounds), and each pair of those edges whose Gauss arcs lie within
//! [`TURN`] of each other. At a later step the relative pose has moved by D (the other hull's
//! origin in each hull's frame) and θ (the relative rotation):
//! - a face's lower bound d_f + ρ - n·c moves by at most D, its deepest depth by at most
//!   D + θ r (a vertex of the other hull at r from its origin), and its overlap is at least its
//!   deepest depth;
//! - an edge's bound of its pairs' overlaps, twice (offset + ρ - n·c) over the normals n of its
//!   cap, moves by at most twice D;
//! - two edges whose Gauss arcs were more than TURN apart have no axis while θ stays below TURN:
//!   a turn θ moves each point of an arc by θ, so the arcs cannot cross.
//!
//! So while θ ≤ TURN every axis left out has an overlap above R - moved (moved = twice D + θ
//! r), and where the candidates' least L' has ROUND_REACH L' + slack ≤ R - moved, no axis left
//! out is near the least or separates the hulls: the candidates, tried in the full search's
//! order, give its contact. Otherwise the pair is searched again and its candidates remade.
//!
//! A pair found apart keeps the axis that separated it (a [`Hint`], tried first at its next
//! step) and its gap g along it. Along a direction fixed in either hull's frame the gap closes by
//! at most D + θ r, so while that stays below g the pair is still apart and no axis is tried.

use super::axes::{face_bound, slack, Axes};
use super::{
    arcs_cross, deepest, edge_overlap, plane_offset, search_axes, twice, Axis, Found, Placed, World, WorldEdge,
    ROUND_REACH,
};
use crate::material::manifold::{Along, Point};
use rapier3d_f64::glamx::{DQuat, DVec3};

/// How far beyond the reach of the least the candidates go, units (one unit is the smallest
/// particle's diameter): at 1 m/s and a step of 2e-5 s a pair of 3 mm grains moves 7e-3 units
/// a step, so the candidates of a flowing pair last a few steps, and those of a pair at rest
/// until it moves.
const MARGIN: f64 = 0.03;

/// How far the hulls may turn relative to each other before their candidate edge pairs are
/// remade, rad.
const TURN: f64 = 0.05;

/// The relative pose of two hulls.
#[derive(Debug, Clone, Copy)]
pub(super) struct Relative {
    /// The second hull's origin in the first hull's frame, units.
    c1: DVec3,
    /// The first hull's origin in the second hull's frame, units.
    c2: DVec3,
    /// The second hull's rotation relative to the first's.
    rel: DQuat,
}

impl Relative {
    /// The relative pose of `h1` and `h2`.
    fn of((h1, h2): (&Placed, &Placed)) -> Relative {
        let (r1, r2) = (h1.pose.rotation, h2.pose.rotation);
        let c = h2.pose.translation - h1.pose.translation;
        Relative { c1: r1.inverse() * c, c2: r2.inverse() * -c, rel: r1.inverse() * r2 }
    }

    /// How far the pair `(h1, h2)` moved since this pose: the largest shift D of either hull's
    /// origin in the other's frame (units), and the relative turn θ (rad, with its round-off's
    /// allowance: θ is 2 asin |q.xyz| of the turn's quaternion q).
    fn moved(&self, pair: (&Placed, &Placed)) -> (f64, f64) {
        let now = Relative::of(pair);
        let shift = (now.c1 - self.c1).length().max((now.c2 - self.c2).length());
        let turn = (self.rel.inverse() * now.rel).xyz().length();
        (shift, 2.0 * turn.min(1.0).asin() + 1e-12)
    }
}

/// A touching pair's candidate axes and the relative pose they were found at.
#[derive(Debug, Clone)]
pub struct Candidates {
    /// The relative pose.
    at: Relative,
    /// R: every axis left out had an overlap above this, units.
    pub(super) reach: f64,
    /// How many of `ids` each list holds, in their order: faces, each hull's edges, each hull's
    /// faces whose normals the candidates read, edge pairs (two ids each).
    counts: [u16; 6],
    /// The lists, in one allocation: the faces (index, the high bit set for the second hull's);
    /// the first hull's edges that may hold an axis, then the second's (ascending); the first
    /// hull's faces whose normals the faces and edges read, then the second's (ascending); the
    /// edge pairs that may hold an axis, as indices into the two edge lists, in the full search's
    /// order.
    ids: Box<[u16]>,
}

/// The high bit of a candidate face: the second hull's.
const SECOND: u16 = 1 << 15;

impl Candidates {
    /// The candidates of hulls `h1`, `h2`, placed in `w1`, `w2` (whose edges they overwrite), at
    /// least overlap `least` (units); none where a hull has no inradius bound or too many faces
    /// or edges for the indices.
    pub fn new((h1, h2): (&Placed, &Placed), (w1, w2): (&mut World, &mut World), least: f64) -> Option<Candidates> {
        let (p1, p2) = (h1.prep, h2.prep);
        let small = |h: &Placed| h.hull.faces().len() < SECOND as usize && h.hull.edges().len() < SECOND as usize;
        if !(p1.inradius > 0.0 && p2.inradius > 0.0 && small(h1) && small(h2)) {
            return None;
        }
        let reach = ROUND_REACH * least + slack(p1, p2) + MARGIN;
        let mut faces = vec![];
        for (first, ha, wa, wb) in [(true, h1, &*w1, &*w2), (false, h2, &*w2, &*w1)] {
            for (k, &n) in wa.n.iter().enumerate() {
                if face_bound((h1, h2), (&*w1, &*w2), first, k) > reach {
                    continue;
                }
                if deepest(n, wa.offset(ha, k, n), &wb.v) <= reach {
                    faces.push(k as u16 | if first { 0 } else { SECOND });
                }
            }
        }
        let c = h2.pose.translation - h1.pose.translation;
        w1.keep_edges(h1, 1.0, c, p2.inradius - reach / twice(), true);
        w2.keep_edges(h2, -1.0, c, p1.inradius - reach / twice(), true);
        // The second hull's kept caps' centres in the first hull's frame, negated as its arcs'
        // ends are: against them the first hull's caps need no rotation.
        let rel = h1.pose.rotation.inverse() * h2.pose.rotation;
        w2.centres.clear();
        w2.centres.extend(w2.edges.iter().map(|e| -(rel * p2.caps[e.k].centre)));
        let mut pairs = vec![];
        for (ia, ea) in w1.edges.iter().enumerate() {
            let ca = &p1.caps[ea.k];
            for (ib, (eb, cb)) in w2.edges.iter().zip(&w2.centres).enumerate() {
                if !caps_apart(ca, cb, &p2.caps[eb.k]) && arcs_near(ea, eb) {
                    pairs.extend([ia as u16, ib as u16]);
                }
            }
        }
        let edges = |w: &World| w.edges.iter().map(|e| e.k as u16).collect::<Vec<_>>();
        let normals = |h: &Placed, w: &World, second: u16| {
            let of_faces = faces.iter().filter(|&&f| f & SECOND == second).map(|&f| f & !SECOND);
            let of_edges = w.edges.iter().flat_map(|e| h.hull.edges()[e.k].faces.map(|f| f as u16));
            let mut all: Vec<u16> = of_faces.chain(of_edges).collect();
            all.sort_unstable();
            all.dedup();
            all
        };
        let lists = [edges(w1), edges(w2), normals(h1, w1, 0), normals(h2, w2, SECOND)];
        let counts = [faces.len(), lists[0].len(), lists[1].len(), lists[2].len(), lists[3].len(), pairs.len()];
        let ids: Vec<u16> = faces.iter().chain(lists.iter().flatten()).chain(&pairs).copied().collect();
        Some(Candidates { at: Relative::of((h1, h2)), reach, counts: counts.map(|n| n as u16), ids: ids.into() })
    }

    /// The largest least overlap (units) at which the candidates give the contact of `h1`, `h2`
    /// at their poses now, or none where the hulls moved too far for them.
    pub fn limit(&self, pair: (&Placed, &Placed)) -> Option<f64> {
        let (shift, theta) = self.at.moved(pair);
        if theta > TURN {
            return None;
        }
        let (p1, p2) = (pair.0.prep, pair.1.prep);
        let moved = twice() * shift + theta * p1.radius.max(p2.radius);
        // Round-off in the relative pose and the bounds is far below the slack (units).
        let limit = (self.reach - moved - 2.0 * slack(p1, p2)) / ROUND_REACH;
        (limit > 0.0).then_some(limit)
    }

    /// List `k` of `ids` (in the order of `counts`).
    fn list(&self, k: usize) -> &[u16] {
        let start: usize = self.counts[..k].iter().map(|&n| n as usize).sum();
        &self.ids[start..start + self.counts[k] as usize]
    }

    /// The candidate faces, in the full search's order: (of the first hull, index).
    pub fn faces(&self) -> impl Iterator<Item = (bool, usize)> + '_ {
        self.list(0).iter().map(|&f| (f & SECOND == 0, (f & !SECOND) as usize))
    }

    /// The first hull's candidate edges (`first`) or the second's, ascending.
    pub fn edges(&self, first: bool) -> impl Iterator<Item = usize> + '_ {
        self.list(if first { 1 } else { 2 }).iter().map(|&k| k as usize)
    }

    /// The first hull's faces (`first`) or the second's whose normals the candidates read.
    pub fn normals(&self, first: bool) -> impl Iterator<Item = usize> + '_ {
        self.list(if first { 3 } else { 4 }).iter().map(|&k| k as usize)
    }

    /// The candidate edge pairs, indices into [`Candidates::edges`] of each hull, in the full
    /// search's order.
    pub fn pairs(&self) -> impl Iterator<Item = (usize, usize)> + '_ {
        self.list(5).chunks_exact(2).map(|p| (p[0] as usize, p[1] as usize))
    }

    /// The heap bytes of these candidates' lists.
    pub fn bytes(&self) -> usize {
        2 * self.ids.len()
    }
}

/// Whether two Gauss arcs lie farther apart than [`arcs_near`] looks (its [`TURN`] and 1e-6
/// rad) by their caps alone: cap `a`, and cap `b` whose centre is `b_centre` in `a`'s frame (a
/// hull's caps are in its own frame). Two points of the arcs within an angle T of each other
/// put the centres within a + b + T (the half angles), so caps farther apart than that hold
/// no such points: one dot product rules out most of a pair's edge pairs before the exact
/// test. The cosines are compared with 1e-9 to spare for round-off, and never where the angles
/// add up to π or more.
fn caps_apart(a: &super::Cap, b_centre: &DVec3, b: &super::Cap) -> bool {
    let (cos_t, sin_t) = ((TURN + 1e-6).cos(), (TURN + 1e-6).sin());
    // cos and sin of a + b, then of a + b + T; a solid's caps are below π/2 each.
    let (cos_ab, sin_ab) = (a.cos * b.cos - a.sin * b.sin, a.sin * b.cos + a.cos * b.sin);
    let (cos_all, sin_all) = (cos_ab * cos_t - sin_ab * sin_t, sin_ab * cos_t + cos_ab * sin_t);
    a.cos > 0.0 && b.cos > 0.0 && sin_all > 0.0 && a.centre.dot(*b_centre) < cos_all - 1e-9
}

/// Whether the Gauss arcs of edges `ea` and `eb` cross or lie within [`TURN`] of each other
/// (and 1e-6 rad for round-off): where two arcs shorter than π do not cross, their closest
/// points include an end of one of them.
fn arcs_near(ea: &WorldEdge, eb: &WorldEdge) -> bool {
    let ([a, b], [c, d]) = (ea.ends, eb.ends);
    arcs_cross(a, b, ea.arc, c, d, eb.arc) || near_arc(c, ea) || near_arc(d, ea) || near_arc(a, eb) || near_arc(b, eb)
}

/// Whether unit vector `p` lies within [`TURN`] (and 1e-6 rad) of edge `e`'s Gauss arc, from e0
/// to e1 (shorter than π; its `arc` is e1 × e0): of its great circle where p's projection falls
/// between the ends, else of an end.
fn near_arc(p: DVec3, e: &WorldEdge) -> bool {
    let ([e0, e1], arc) = (e.ends, e.arc);
    let (cos, sin) = ((TURN + 1e-6).cos(), (TURN + 1e-6).sin());
    // Between the ends p's projection q turns from e0 and towards e1 as the arc does (about
    // -arc); e0 × q and q × e1 along arc are e0 × p's and p × e1's, q and p differing along arc.
    if e0.cross(p).dot(arc) <= 0.0 && p.cross(e1).dot(arc) <= 0.0 {
        p.dot(arc).powi(2) <= sin * sin * arc.length_squared()
    } else {
        p.dot(e0).max(p.dot(e1)) >= cos
    }
}

/// A pair's axis from its last search, tried first: the one that separated the hulls, or the
/// least. Only a hint: the search gives the same contact whatever it holds (unit test), so a
/// pair table may drop it (a rebuild does) and a snapshot does not keep it.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Hint(pub(super) u32);

/// Face flag of a [`Hint`]; an edge pair's hint is (a + 1) << 15 | b.
const HINT_FACE: u32 = 1 << 31;

impl Hint {
    /// The hint of `axis`, none for edges beyond the encoding (2^15 - 1 of them).
    fn of(axis: Axis) -> Hint {
        match axis {
            Axis::Face { first, k } if k < 1 << 30 => Hint(HINT_FACE | (first as u32) << 30 | k as u32),
            Axis::Edges { a, b, .. } if a < (1 << 15) - 1 && b < 1 << 15 => Hint(((a as u32) + 1) << 15 | b as u32),
            _ => Hint(0),
        }
    }
}

/// What a pair of hulls keeps from one search to the next: the axis it found, whether the pair
/// touched, and its candidate axes or its gap. None changes what a search gives (unit test), so
/// a pair table may drop it (a rebuild does) and a snapshot does not keep it.
#[derive(Debug, Default, Clone)]
pub struct Memory {
    /// The axis that separated the hulls, or their least.
    pub(super) hint: Hint,
    /// Whether the last search found them touching.
    pub(super) touching: bool,
    /// What the pair keeps of its last search (none before its first).
    pub(super) kept: Option<Box<Kept>>,
}

/// What a pair keeps of its last search.
#[derive(Debug, Clone)]
pub(super) enum Kept {
    /// A touching pair's candidate axes.
    Near(Candidates),
    /// A pair apart: its gap along the hint's axis, units, at the relative pose.
    Apart(f64, Relative),
}

impl Memory {
    /// Heap bytes this memory holds.
    pub fn bytes(&self) -> usize {
        self.kept.as_deref().map_or(0, |k| match k {
            Kept::Near(c) => size_of::<Kept>() + c.bytes(),
            Kept::Apart(..) => size_of::<Kept>(),
        })
    }

    /// Whether the pair, apart at its last search, is still apart by its gap: it moved and turned
    /// less than the gap could close.
    pub(super) fn apart_by_gap(&self, pair: (&Placed, &Placed)) -> bool {
        let Some(Kept::Apart(gap, at)) = self.kept.as_deref().filter(|_| !self.touching) else {
            return false;
        };
        let (shift, theta) = at.moved(pair);
        shift + theta * pair.0.prep.radius.max(pair.1.prep.radius) < *gap
    }

    /// The pair's candidates, where it keeps them.
    pub(super) fn near(&self) -> Option<&Candidates> {
        match self.kept.as_deref() {
            Some(Kept::Near(c)) => Some(c),
            _ => None,
        }
    }

    /// The address of what the pair keeps, and of its candidates' lists where it has them: what a
    /// pass over the pairs may ask the cache for ahead of the pair.
    pub fn heap(&self) -> (Option<*const u8>, Option<*const u8>) {
        let kept = self.kept.as_deref();
        (kept.map(|k| (k as *const Kept).cast()), self.near().map(|c| c.ids.as_ptr().cast()))
    }

    /// Keeps `kept`, in the box the pair has where it has one.
    fn keep(&mut self, kept: Kept) {
        match self.kept.as_deref_mut() {
            Some(k) => *k = kept,
            None => self.kept = Some(Box::new(kept)),
        }
    }
}

/// The points of hulls `h1`, `h2` along their axis of least overlap, into `out` in metres
/// (`unit`: metres per detection unit), through the buffers `world`; returns the contact, or
/// `None` when an axis separates the hulls. On a rounded contact each point's own normal and share
/// go into `along` (left empty otherwise). `memory` is the pair's from its last search, and is
/// updated: a pair that was apart is still apart while it moved less than its gap, and tries the
/// axis that separated it first; a pair that touched tries its candidate axes while they hold.
pub fn depth_points(
    pair: (&Placed, &Placed),
    unit: f64,
    world: (&mut World, &mut World),
    (out, along): (&mut Vec<Point>, &mut Vec<Along>),
    memory: &mut Memory,
) -> Option<Found> {
    out.clear();
    along.clear();
    let (w1, w2) = world;
    if !memory.touching {
        if memory.apart_by_gap(pair) {
            return None;
        }
        if let Some(gap) = gap_along(pair, (&mut *w1, &mut *w2), memory.hint) {
            memory.keep(Kept::Apart(gap, Relative::of(pair)));
            return None;
        }
    }
    let kept = memory.near().and_then(|c| Some((c, c.limit(pair)?)));
    let coherent = kept.and_then(|(c, limit)| {
        let s = search_axes(pair, unit, (&mut *w1, &mut *w2), (&mut *out, &mut *along), Axes::Near(c));
        // A separating axis among them separates the hulls whatever the others.
        s.least.is_none_or(|l| l <= limit).then_some(s)
    });
    let s = coherent.unwrap_or_else(|| {
        let s = search_axes(pair, unit, (&mut *w1, &mut *w2), (&mut *out, &mut *along), Axes::Pruned);
        if let Some(least) = s.least {
            match Candidates::new(pair, (w1, w2), least) {
                Some(c) => memory.keep(Kept::Near(c)),
                None => memory.kept = None,
            }
        }
        s
    });
    memory.hint = s.axis.map_or(Hint(0), Hint::of);
    memory.touching = s.found.is_some();
    s.found
}

/// The gap (units, zero or more) along the axis of `hint` where it separates hulls `h1` and
/// `h2`, by the search's own arithmetic (so that it separates them exactly where the search finds
/// it does), or none: the least distance of the other hull's vertices above a face's plane, or
/// the distance of two edges' lines along their common normal.
fn gap_along((h1, h2): (&Placed, &Placed), (w1, w2): (&mut World, &mut World), hint: Hint) -> Option<f64> {
    let world_vertex = |h: &Placed, k: usize| h.pose * h.hull.points()[k];
    if hint.0 & HINT_FACE != 0 {
        let (first, k) = (hint.0 & 1 << 30 != 0, (hint.0 & ((1 << 30) - 1)) as usize);
        let (ha, hb, wb) = if first { (h1, h2, w2) } else { (h2, h1, w1) };
        let f = ha.hull.faces().get(k)?;
        let n = ha.pose.rotation * f.normal;
        let d = plane_offset(ha, k, n, |v| world_vertex(ha, v));
        wb.place_vertices(hb);
        // No depth above zero is the search's `FaceOverlap::Separates`.
        let deepest = deepest(n, d, &wb.v);
        return (deepest <= 0.0).then_some(-deepest);
    }
    if hint.0 == 0 {
        return None;
    }
    let (a, b) = (((hint.0 >> 15) - 1) as usize, (hint.0 & ((1 << 15) - 1)) as usize);
    if a >= h1.hull.edges().len() || b >= h2.hull.edges().len() {
        return None;
    }
    let edge = |h: &Placed, k: usize, sign: f64| {
        WorldEdge::of(h, k, sign, |f| h.pose.rotation * h.hull.faces()[f].normal, |v| world_vertex(h, v))
    };
    let (o, _) = edge_overlap(&edge(h1, a, 1.0), &edge(h2, b, -1.0), h1.pose.translation, twice())?;
    (o <= 0.0).then_some(-o / twice())
}

#[cfg(test)]
mod tests {
    use super::super::tests::random_rotation;
    use super::super::{Prepared, World};
    use super::*;
    use rand::SeedableRng;
    use rapier3d_f64::parry::math::Pose;

    /// The caps' test rules out only edge pairs that the exact test finds not near, and most
    /// of them: every pair of edges (54 by 54) of two coke-a hulls at 400 random orientations,
    /// about 1.2 million pairs, spread over every angle between two arcs, those just beyond
    /// [`TURN`] included. A cap test that ruled out a near pair would drop an edge pair from a
    /// contact's candidates, and with it the axis the full search could find.
    #[test]
    fn the_caps_rule_out_only_arcs_that_are_not_near() {
        let hull = crate::shape::convex::shipped_hull("coke-a");
        let prep = Prepared::new(&hull);
        let mut rng = rand_pcg::Pcg64::seed_from_u64(17);
        let (mut w1, mut w2) = (World::default(), World::default());
        let (mut total, mut near, mut ruled_out) = (0usize, 0usize, 0usize);
        for _ in 0..400 {
            let (r1, r2) = (random_rotation(&mut rng), random_rotation(&mut rng));
            let h1 = Placed { hull: &hull, prep: &prep, pose: Pose::from_parts(DVec3::ZERO, r1) };
            let h2 = Placed { hull: &hull, prep: &prep, pose: Pose::from_parts(DVec3::X, r2) };
            w1.place(&h1);
            w2.place(&h2);
            w1.keep_edges(&h1, 1.0, DVec3::X, 0.0, false);
            w2.keep_edges(&h2, -1.0, DVec3::X, 0.0, false);
            let rel = r1.inverse() * r2;
            for ea in &w1.edges {
                for eb in &w2.edges {
                    let apart = caps_apart(&prep.caps[ea.k], &-(rel * prep.caps[eb.k].centre), &prep.caps[eb.k]);
                    let is_near = arcs_near(ea, eb);
                    assert!(!(apart && is_near), "edges {} and {}: near, and ruled out by their caps", ea.k, eb.k);
                    (total, near, ruled_out) = (total + 1, near + is_near as usize, ruled_out + apart as usize);
                }
            }
        }
        assert_eq!(total, 400 * hull.edges().len().pow(2));
        assert!(near > total / 100, "{near} of {total} pairs near: too few to test the bound");
        assert!(ruled_out > total / 2, "{ruled_out} of {total} pairs ruled out by their caps");
        println!("{near} of {total} edge pairs near, {ruled_out} ruled out by their caps");
    }
}
