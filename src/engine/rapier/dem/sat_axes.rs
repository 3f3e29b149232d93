//! Which axes of two hulls the penetration depth's search (the parent module) tries, and what
//! it finds of them: every axis, those the exact pruning keeps, or a pair's candidates; the least
//! effective overlap, the axes near it, and the axis that separates the hulls where one does.

use super::coherent::Candidates;
use super::rounded::{soft_minimum, taper, Near};
use super::{edge_overlap, face_overlap, twice, Axis, FaceOverlap, Placed, Prepared, World, WorldEdge, ROUND_REACH};
use rapier3d_f64::glamx::DVec3;

/// What the search found of the axes: the least (the hint's), and the rounded contact's overlap
/// (units) where the contact is one.
pub(super) struct Least {
    pub axis: Axis,
    pub least: f64,
    pub rounded: Option<f64>,
}

/// A lower bound of the overlap along face `k` of the first hull (`first`) or of the second,
/// placed in `world`: d_k + ρ_other - n·c, c from that hull's origin to the other's.
pub(super) fn face_bound((h1, h2): (&Placed, &Placed), (w1, w2): (&World, &World), first: bool, k: usize) -> f64 {
    let c = h2.pose.translation - h1.pose.translation;
    let (wa, pa, pb, c) = if first { (w1, h1.prep, h2.prep, c) } else { (w2, h2.prep, h1.prep, -c) };
    pa.body_offset[k] + pb.inradius - wa.n[k].dot(c)
}

/// A first bound of the least overlap (units): that along each hull's face that faces the other
/// most squarely; or the axis that separates them (none for a hull without faces).
fn first_bound((h1, h2): (&Placed, &Placed), (w1, w2): (&World, &World)) -> Result<f64, Option<Axis>> {
    let mut bound = f64::INFINITY;
    for (first, ha, wa, wb) in [(true, h1, w1, w2), (false, h2, w2, w1)] {
        let lower = |k: usize| face_bound((h1, h2), (w1, w2), first, k);
        let facing = (0..wa.n.len()).min_by(|&a, &b| lower(a).total_cmp(&lower(b))).ok_or(None)?;
        let n = wa.n[facing];
        match face_overlap(n, wa.offset(ha, facing, n), &wb.v, f64::INFINITY) {
            FaceOverlap::Separates => return Err(Some(Axis::Face { first, k: facing })),
            FaceOverlap::At(o) => bound = bound.min(o),
            FaceOverlap::Beyond => unreachable!("no bound"),
        }
    }
    Ok(bound)
}

/// Which axes a search tries.
#[derive(Clone, Copy)]
pub(super) enum Axes<'a> {
    /// Every axis.
    #[cfg(test)]
    Every,
    /// Every axis that may be near the least (the full search's exact pruning).
    Pruned,
    /// The axes a pair's [`Candidates`] hold, all those that may be near the least while its
    /// poses moved as little as they have.
    Near(&'a Candidates),
}

/// The least axis of hulls `h1`, `h2` placed in `w1`, `w2` (with `near` the axes within
/// [`ROUND_REACH`] of the least), or the axis that separates them (none for hulls without
/// faces), trying `axes`. The contact is rounded, the soft minimum over `near`, unless that is
/// one axis at its whole weight.
pub(super) fn least_axes(
    (h1, h2): (&Placed, &Placed),
    (w1, w2): (&mut World, &mut World),
    axes: Axes,
    near: &mut Vec<Near>,
) -> Result<Least, Option<Axis>> {
    near.clear();
    // Two points at an edge axis's distance: their P-norm, as the face axes count an edge.
    let twice = twice();
    let c1 = h1.pose.translation;
    let mut least: (f64, Option<Axis>) = (f64::INFINITY, None);
    if let Axes::Near(kept) = axes {
        let slack = slack(h1.prep, h2.prep);
        for (first, k) in kept.faces() {
            let (ha, wa, wb) = if first { (h1, &*w1, &*w2) } else { (h2, &*w2, &*w1) };
            let n = wa.n[k];
            // A face deeper than the reach of the least so far is not near the final least.
            let beyond = ROUND_REACH * least.0 + slack;
            try_face(Axis::Face { first, k }, face_overlap(n, wa.offset(ha, k, n), &wb.v, beyond), near, &mut least)?;
        }
        w1.edges_of(h1, 1.0, kept.edges(true));
        w2.edges_of(h2, -1.0, kept.edges(false));
        for (a, b) in kept.pairs() {
            try_edges(&w1.edges[a], &w2.edges[b], c1, twice, near, &mut least)?;
        }
    } else {
        gather((h1, h2), (w1, w2), matches!(axes, Axes::Pruned), near, &mut least)?;
    }
    let (least, least_axis) = least;
    near.retain(|f| f.effective() <= ROUND_REACH * least);
    let axis = least_axis.ok_or(None)?;
    // One axis near the least at its whole weight is the hard least.
    let hard = near.len() == 1 && near[0].taper == 1.0;
    Ok(Least { axis, least, rounded: (!hard).then(|| soft_minimum(near, least)) })
}

/// [`least_axes`] of every axis, or of those that may be near the least (`prune`), into `near`
/// and `least` (the least effective overlap and its axis); the axis that separates the hulls as
/// the error.
fn gather(
    (h1, h2): (&Placed, &Placed),
    (w1, w2): (&mut World, &mut World),
    prune: bool,
    near: &mut Vec<Near>,
    least: &mut (f64, Option<Axis>),
) -> Result<(), Option<Axis>> {
    // The bounds need each hull's origin inside it (a body's is its centroid).
    let (p1, p2) = (h1.prep, h2.prep);
    let prune = prune && p1.inradius > 0.0 && p2.inradius > 0.0;
    let c = h2.pose.translation - h1.pose.translation;
    let slack = slack(p1, p2);
    let lower = |first: bool, k: usize| face_bound((h1, h2), (&*w1, &*w2), first, k);
    let mut bound = if prune { first_bound((h1, h2), (&*w1, &*w2))? } else { f64::INFINITY };
    for (first, ha, wa, wb) in [(true, h1, &*w1, &*w2), (false, h2, &*w2, &*w1)] {
        for (k, &n) in wa.n.iter().enumerate() {
            // A face beyond the reach of the least is neither the least nor near it.
            let beyond = if prune { ROUND_REACH * bound + slack } else { f64::INFINITY };
            if prune && lower(first, k) > beyond {
                continue;
            }
            try_face(Axis::Face { first, k }, face_overlap(n, wa.offset(ha, k, n), &wb.v, beyond), near, least)?;
            bound = bound.min(least.0);
        }
    }
    let twice = twice();
    // An edge pair's overlap along its axis n is at least twice (the two edges' offsets -
    // n·c): each hull's support along n is at least its edge's offset, and at least its
    // inradius whatever the edge. It is near the least only within reach of `bound`.
    let reach = (ROUND_REACH * bound + slack) / twice;
    w1.keep_edges(h1, 1.0, c, p2.inradius - reach, prune);
    w2.keep_edges(h2, -1.0, c, p1.inradius - reach, prune);
    let c1 = h1.pose.translation;
    for ea in &w1.edges {
        for eb in &w2.edges {
            try_edges(ea, eb, c1, twice, near, least)?;
        }
    }
    Ok(())
}

/// Round-off in the search's bounds is far below this (units: the hulls are about one across).
pub(super) fn slack(p1: &Prepared, p2: &Prepared) -> f64 {
    1e-9 * (p1.inradius + p2.inradius)
}

/// Adds face axis `axis` of overlap `overlap` to `near` and `least`; the axis as the error where
/// it separates the hulls.
fn try_face(
    axis: Axis,
    overlap: FaceOverlap,
    near: &mut Vec<Near>,
    least: &mut (f64, Option<Axis>),
) -> Result<(), Option<Axis>> {
    match overlap {
        FaceOverlap::Separates => return Err(Some(axis)),
        FaceOverlap::Beyond => {}
        FaceOverlap::At(o) => {
            near.push(Near::face(axis, o));
            if o < least.0 {
                *least = (o, Some(axis));
            }
        }
    }
    Ok(())
}

/// Adds the axis of edges `ea` (first hull, origin `c1`) and `eb` (second), if their arcs cross,
/// to `near` (where within reach of the least so far) and `least`; the axis as the error where it
/// separates the hulls.
fn try_edges(
    ea: &WorldEdge,
    eb: &WorldEdge,
    c1: DVec3,
    twice: f64,
    near: &mut Vec<Near>,
    least: &mut (f64, Option<Axis>),
) -> Result<(), Option<Axis>> {
    let Some((o, n)) = edge_overlap(ea, eb, c1, twice) else {
        return Ok(());
    };
    let axis = Axis::Edges { a: ea.k, b: eb.k, n };
    if o <= 0.0 {
        return Err(Some(axis));
    }
    let (taper, grad) = taper(ea, eb);
    if taper <= 0.0 {
        return Ok(());
    }
    let edge = Near { axis, o, taper, grad };
    let o = edge.effective();
    if o <= ROUND_REACH * least.0 {
        near.push(edge);
    }
    if o < least.0 {
        *least = (o, Some(axis));
    }
    Ok(())
}
