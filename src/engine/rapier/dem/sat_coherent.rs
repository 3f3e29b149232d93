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

use super::{arcs_cross, face_bound, slack, twice, Placed, World, WorldEdge, ROUND_REACH};
use rapier3d_f64::glamx::{DQuat, DVec3};

/// How far beyond the reach of the least the candidates go, units (one unit is the smallest
/// particle's diameter): at 1 m/s and a step of 2e-5 s a pair of 3 mm grains moves 7e-3 units
/// a step, so the candidates of a flowing pair last a few steps, and those of a pair at rest
/// until it moves.
const MARGIN: f64 = 0.03;

/// How far the hulls may turn relative to each other before their candidate edge pairs are
/// remade, rad.
const TURN: f64 = 0.05;

/// A touching pair's candidate axes and the relative pose they were found at.
#[derive(Debug, Clone)]
pub struct Candidates {
    /// The second hull's origin in the first hull's frame, units.
    c1: DVec3,
    /// The first hull's origin in the second hull's frame, units.
    c2: DVec3,
    /// The second hull's rotation relative to the first's.
    rel: DQuat,
    /// R: every axis left out had an overlap above this, units.
    pub(super) reach: f64,
    /// Faces: index, the high bit set for the second hull's.
    faces: Box<[u16]>,
    /// The first hull's edges that may hold an axis, ascending.
    edges1: Box<[u16]>,
    /// The second hull's, ascending.
    edges2: Box<[u16]>,
    /// The edge pairs that may hold an axis, as indices into `edges1` and `edges2`, ascending.
    pairs: Box<[(u16, u16)]>,
}

/// The high bit of a candidate face: the second hull's.
const SECOND: u16 = 1 << 15;

/// The relative pose of `h1` and `h2`: the second's origin in the first's frame, the first's in
/// the second's, and the second's rotation relative to the first's.
fn relative((h1, h2): (&Placed, &Placed)) -> (DVec3, DVec3, DQuat) {
    let (r1, r2) = (h1.pose.rotation, h2.pose.rotation);
    let c = h2.pose.translation - h1.pose.translation;
    (r1.inverse() * c, r2.inverse() * -c, r1.inverse() * r2)
}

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
                let d = wa.offset(ha, k, n);
                let deepest = wb.v.iter().map(|p| d - n.dot(*p)).fold(f64::NEG_INFINITY, f64::max);
                if deepest <= reach {
                    faces.push(k as u16 | if first { 0 } else { SECOND });
                }
            }
        }
        let c = h2.pose.translation - h1.pose.translation;
        w1.keep_edges(h1, 1.0, c, p2.inradius - reach / twice(), true);
        w2.keep_edges(h2, -1.0, c, p1.inradius - reach / twice(), true);
        let mut pairs = vec![];
        for (ia, ea) in w1.edges.iter().enumerate() {
            for (ib, eb) in w2.edges.iter().enumerate() {
                if arcs_near(ea, eb) {
                    pairs.push((ia as u16, ib as u16));
                }
            }
        }
        let (c1, c2, rel) = relative((h1, h2));
        let ks = |w: &World| w.edges.iter().map(|e| e.k as u16).collect();
        Some(Candidates {
            c1,
            c2,
            rel,
            reach,
            faces: faces.into(),
            edges1: ks(w1),
            edges2: ks(w2),
            pairs: pairs.into(),
        })
    }

    /// The largest least overlap (units) at which the candidates give the contact of `h1`, `h2`
    /// at their poses now, or none where the hulls moved too far for them.
    pub fn limit(&self, (h1, h2): (&Placed, &Placed)) -> Option<f64> {
        let (c1, c2, rel) = relative((h1, h2));
        let turn = (self.rel.inverse() * rel).xyz().length();
        // The angle of the turn, 2 asin |q.xyz|, and its round-off's allowance.
        let theta = 2.0 * turn.min(1.0).asin() + 1e-12;
        if theta > TURN {
            return None;
        }
        let (p1, p2) = (h1.prep, h2.prep);
        let moved = twice() * (c1 - self.c1).length().max((c2 - self.c2).length()) + theta * p1.radius.max(p2.radius);
        // Round-off in the relative pose and the bounds is far below the slack (units).
        let limit = (self.reach - moved - 2.0 * slack(p1, p2)) / ROUND_REACH;
        (limit > 0.0).then_some(limit)
    }

    /// The candidate faces, in the full search's order: (of the first hull, index).
    pub fn faces(&self) -> impl Iterator<Item = (bool, usize)> + '_ {
        self.faces.iter().map(|&f| (f & SECOND == 0, (f & !SECOND) as usize))
    }

    /// The first hull's candidate edges (`first`) or the second's, ascending.
    pub fn edges(&self, first: bool) -> impl Iterator<Item = usize> + '_ {
        if first { &self.edges1 } else { &self.edges2 }.iter().map(|&k| k as usize)
    }

    /// The candidate edge pairs, indices into [`Candidates::edges`] of each hull, in the full
    /// search's order.
    pub fn pairs(&self) -> impl Iterator<Item = (usize, usize)> + '_ {
        self.pairs.iter().map(|&(a, b)| (a as usize, b as usize))
    }

    /// Heap bytes these candidates hold.
    pub fn bytes(&self) -> usize {
        std::mem::size_of::<Self>()
            + 2 * (self.faces.len() + self.edges1.len() + self.edges2.len())
            + 4 * self.pairs.len()
    }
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
