//! The query dispatcher of the hull pair table and of the hull-wall pair table:
//! parry's own, with manifold reuse bounded by the gap error it may cause, and two convex
//! polyhedra searched by [`super::search`] (parry's search with fewer allocations).
//!
//! Parry reuses a polyhedral manifold (keeps its points, updates their gaps) while each point
//! slid less than 1e-3 length units and the normal turned less than 1°. Those bounds assume a
//! solver that corrects a missed point in the next step; under an explicit force law a point
//! that should have appeared is a force that jumps when it does. Reuse here is bounded so that
//! no gap the law sees is off by more than a gap error g of a length unit (detection runs at
//! one unit per smallest diameter, [`super::DemEngine::scale`]), the scene's `hull_reuse_gap`:
//! - The gaps of a kept point are recomputed by the law from the current poses along the
//!   current face normal ([`super::manifolds`]). A vertex's gap to a face plane is then exact
//!   however far the point slid, since any point of the plane gives the same distance; an edge
//!   crossing's gap is off by its slide times the angle between the faces, below the slide.
//! - The slide of every point is held below g, so the points that clipping would add
//!   or drop (a vertex crossing the other face's outline, an edge crossing moving along its edge)
//!   are at most that far from where they would appear.
//! - The normal may tilt by at most g / (twice the largest bounding radius of a
//!   hull): a tilt turns one body's vertices relative to the other's about the contact, and a
//!   vertex outside the manifold that becomes the deepest point comes down by at most its lever
//!   (below a diameter) times the tilt.
//! - A point that changes between touching and apart rebuilds the manifold (parry's own rule).
//!
//! Why the default g is 1e-4 ([`crate::scene::DEFAULT_HULL_REUSE_GAP`]): only a kept edge
//! crossing or a point not yet added can carry the error (a vertex's gap to a face is exact
//! however far it slid), and a point below the deepest adds almost nothing to the P-norm δ
//! ([`crate::material::manifold`]), so δ is off by at most g and mostly by far less. That is of
//! the order of the law's own jump where a manifold's points change (2.2% of δ, 2e-4 D at a
//! flowing collision's overlap of 1e-2 D). A bed at rest, where nothing slides or tilts, is
//! reused exactly whatever the bound; g = 0 reuses only such pairs. `hopper-dem tradeoff
//! --only reuse` measures what looser and tighter bounds cost and change.
//!
//! A pair of polyhedra whose manifold came out empty (farther apart than the prediction
//! distance, though their bounding volumes overlap: half the candidate pairs of a bed) keeps
//! its GJK distance and is not searched again while its relative motion since could not have
//! closed that gap to the prediction distance ([`still_apart`]); the manifold a search would
//! give is the same empty one. Under [`CoherentManifolds::recording_near`] (pairs of two
//! hulls), a manifold whose points are all apart (within the prediction distance, a quarter of
//! a bed's candidates) is recorded too, and not searched again while the gap could not have
//! closed to contact: its gaps are left as they were, positive, where a search would give other
//! positive gaps, so no force either way. The search
//! direction parry caches in an empty manifold is older when the pair is searched again, so a
//! new contact's normal can differ within GJK's tolerance from searching at every step: a
//! flowing charge is another realisation, a bed at rest stays bit-identical.
//!
//! Only pairs of polyhedra (hulls and box walls) are reused. A ball's contact point moves with
//! every roll, and composite shapes (mesh walls) keep a manifold per triangle: both are rebuilt
//! from the current poses every step.

use rapier3d_f64::parry::math::{Pose, Real, Vector};
use rapier3d_f64::parry::query::details::NormalConstraints;
use rapier3d_f64::parry::query::{
    ClosestPoints, Contact, ContactManifold, ContactManifoldsWorkspace, DefaultQueryDispatcher, NonlinearRigidMotion,
    PersistentQueryDispatcher, QueryDispatcher, ShapeCastHit, ShapeCastOptions, Unsupported,
};
use rapier3d_f64::parry::shape::Shape;
use serde::{Deserialize, Serialize};

use super::search;

/// The gap (detection units) a pair recorded apart with points must keep from touching to be
/// skipped: far above GJK's tolerance, far below any overlap the law acts on.
const APART_MARGIN: f64 = 1.0e-4;

/// Parry's default dispatcher with manifold reuse bounded by a gap error.
#[derive(Debug, Clone, Copy)]
pub struct CoherentManifolds {
    /// Cosine of the largest tilt of the normal over which a manifold is reused.
    cos_tilt: Real,
    /// Square of the largest slide of a point over which a manifold is reused, units².
    slide_sq: Real,
    /// Whether a manifold with points none of which touches is recorded apart too (the hull
    /// pair table's dispatcher), not only an empty one.
    near: bool,
    /// Shape 2's [`reach`], when the caller knows it (else computed at each record).
    reach2: Option<Real>,
}

/// A bound on the distance of any point of `g` from its origin, detection units: the centre's
/// distance plus the radius of parry's bounding sphere (which walks a hull's vertices).
pub fn reach(g: &dyn Shape) -> Real {
    let b = g.compute_local_bounding_sphere();
    b.center.length() + b.radius
}

impl CoherentManifolds {
    /// The dispatcher for hulls of at most `max_radius` (bounding radius, detection units) whose
    /// reused manifolds change no gap by more than `gap_error` (detection units, >= 0).
    pub fn new(max_radius: Real, gap_error: Real) -> CoherentManifolds {
        let tilt = gap_error / (2.0 * max_radius.max(gap_error));
        CoherentManifolds { cos_tilt: tilt.cos(), slide_sq: gap_error * gap_error, near: false, reach2: None }
    }

    /// The same dispatcher recording apart manifolds with points none of which touches, not
    /// only empty ones: for pairs of two hulls. With hull-wall pairs recorded so (in Rapier's
    /// narrow phase, which held them then), the reduced hopper at 5% of its charge on coke-a
    /// hulls blew up at 0.22 s (a hull driven at 21 m/s) where it runs through with hull pairs
    /// alone; the cause was not found, so hull-wall pairs keep the rule for empty manifolds
    /// only.
    pub fn recording_near(self) -> CoherentManifolds {
        CoherentManifolds { near: true, ..self }
    }

    /// The same dispatcher for pairs whose shape 2 has [`reach`] `r` (kept per class by the
    /// hull pair table, so that a separation record does not walk the hull's vertices).
    pub fn reaching(self, r: Real) -> CoherentManifolds {
        CoherentManifolds { reach2: Some(r), ..self }
    }
}

/// Whether parry builds this pair's manifold from polygonal features (hulls, boxes), the pairs
/// whose manifolds may be reused: balls and composite shapes are not polygonal feature maps.
fn polyhedral(g: &dyn Shape) -> bool {
    g.as_polygonal_feature_map().is_some()
}

/// What a manifold's points may carry (the engine's pair tables carry nothing per point; the
/// manifold itself carries [`Apart`]).
pub trait Data: Default + Clone + Send + Sync {}
impl<T: Default + Clone + Send + Sync> Data for T {}

/// How far apart two convex shapes that do not touch were found: the relative pose the
/// distance was measured at, their distance (GJK) and the reach of shape 2 about its origin,
/// detection units.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Separation {
    /// Pose of shape 2 in shape 1's frame when measured.
    pub then: Pose,
    /// Distance between the shapes then, units.
    pub distance: Real,
    /// Largest distance of a point of shape 2 from its origin, units.
    pub reach: Real,
}

/// Manifold data that holds the manifold's separation record, if any, and nothing else (72
/// bytes boxed; the box is kept while the pair is searched again, a stale record marked by a
/// NaN distance).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Apart(pub Option<Box<Separation>>);

impl Apart {
    /// The record `m` holds, if any.
    fn record<C>(m: &ContactManifold<Apart, C>) -> Option<Separation> {
        m.data.0.as_deref().copied().filter(|r| !r.distance.is_nan())
    }

    /// Replaces the record of `m`, in the box it has if any.
    fn set_record<C>(m: &mut ContactManifold<Apart, C>, r: Option<Separation>) {
        match (&mut m.data.0, r) {
            (Some(b), Some(r)) => **b = r,
            (slot, r) => *slot = r.map(Box::new),
        }
    }

    /// Makes `m` hold no record until [`Apart::set_record`] gives it one or none, keeping the
    /// box for the next one (for a search, after which a pair still apart is recorded again).
    fn stale_record<C>(m: &mut ContactManifold<Apart, C>) {
        if let Some(b) = m.data.0.as_deref_mut() {
            b.distance = Real::NAN;
        }
    }
}

/// Records in a manifold of two convex shapes that do not touch how far apart they are
/// ([`Separation`]) at relative pose `pos12`, `reach2` the [`reach`] of `g2` if known; false, and
/// `m` left as it was, if that distance could not be measured.
fn remember_separation<C: Data + Copy>(
    m: &mut ContactManifold<Apart, C>,
    pos12: &Pose,
    g1: &dyn Shape,
    g2: &dyn Shape,
    reach2: Option<Real>,
) -> bool {
    let Ok(d) = DefaultQueryDispatcher.distance(pos12, g1, g2).map(|s| s.distance) else { return false };
    debug_assert!(reach2.is_none_or(|r| r == reach(g2)), "the reach handed in is another shape's");
    let reach = reach2.unwrap_or_else(|| reach(g2));
    let measured = d.is_finite() && reach.is_finite();
    if measured {
        Apart::set_record(m, Some(Separation { then: *pos12, distance: d, reach }));
    }
    measured
}

/// Whether the pair recorded apart by [`remember_separation`] is still farther apart than
/// `prediction` (a manifold without points) or than touching (one with points): no point of
/// shape 2 moved (in shape 1's frame) by more than |Δt| + 2 sin(θ/2) r since, θ the relative
/// turn, so their distance is at least d minus that.
fn still_apart<C>(m: &ContactManifold<Apart, C>, pos12: &Pose, prediction: Real) -> bool {
    let Some(Separation { then, distance: d, reach }) = Apart::record(m) else {
        return false;
    };
    let turn = then.rotation.inverse() * pos12.rotation;
    let chord = 2.0 * Vector::new(turn.x, turn.y, turn.z).length();
    let moved = (pos12.translation - then.translation).length() + chord * reach;
    // Without points: nothing may have come within the prediction distance (the empty manifold
    // is what a search would give). With points: nothing may touch (their gaps stay positive,
    // as a search's would), GJK's tolerance well inside the margin.
    let margin = if m.points.is_empty() { prediction * (1.0 + 1.0e-9) } else { APART_MARGIN };
    d - moved > margin
}

impl<C: Data + Copy> PersistentQueryDispatcher<Apart, C> for CoherentManifolds {
    fn contact_manifolds(
        &self,
        pos12: &Pose,
        g1: &dyn Shape,
        g2: &dyn Shape,
        prediction: Real,
        manifolds: &mut Vec<ContactManifold<Apart, C>>,
        workspace: &mut Option<ContactManifoldsWorkspace>,
    ) -> Result<(), Unsupported> {
        let convex = polyhedral(g1) && polyhedral(g2);
        if let ([m], true) = (&mut manifolds[..], convex) {
            if still_apart(m, pos12, prediction) {
                return Ok(());
            }
            if m.try_update_contacts_eps(pos12, self.cos_tilt, self.slide_sq) {
                Apart::set_record(m, None);
                return Ok(());
            }
        }
        for m in manifolds.iter_mut() {
            m.mark_shapes_deformed();
            if convex {
                Apart::stale_record(m);
            }
        }
        if manifolds.len() <= 1 && search::searched_here(g1, g2) {
            if manifolds.is_empty() {
                manifolds.push(ContactManifold::new());
            }
            search::pfm_pfm(pos12, g1, g2, prediction, &mut manifolds[0]);
        } else {
            DefaultQueryDispatcher.contact_manifolds(pos12, g1, g2, prediction, manifolds, workspace)?;
        }
        if let ([m], true) = (&mut manifolds[..], convex) {
            let apart = m.points.is_empty() || (self.near && m.points.iter().all(|p| p.dist > 0.0));
            if !(apart && remember_separation(m, pos12, g1, g2, self.reach2)) {
                Apart::set_record(m, None);
            }
        }
        Ok(())
    }

    fn contact_manifold_convex_convex(
        &self,
        pos12: &Pose,
        g1: &dyn Shape,
        g2: &dyn Shape,
        normal_constraints1: Option<&dyn NormalConstraints>,
        normal_constraints2: Option<&dyn NormalConstraints>,
        prediction: Real,
        manifold: &mut ContactManifold<Apart, C>,
    ) -> Result<(), Unsupported> {
        manifold.mark_shapes_deformed();
        DefaultQueryDispatcher.contact_manifold_convex_convex(
            pos12,
            g1,
            g2,
            normal_constraints1,
            normal_constraints2,
            prediction,
            manifold,
        )
    }
}

impl QueryDispatcher for CoherentManifolds {
    fn intersection_test(
        &self,
        pos12: &Pose,
        g1: &dyn Shape,
        g2: &dyn Shape,
    ) -> Result<rapier3d_f64::parry::query::details::ShapeIntersection, Unsupported> {
        DefaultQueryDispatcher.intersection_test(pos12, g1, g2)
    }

    fn distance(
        &self,
        pos12: &Pose,
        g1: &dyn Shape,
        g2: &dyn Shape,
    ) -> Result<rapier3d_f64::parry::query::details::ShapeDistance, Unsupported> {
        DefaultQueryDispatcher.distance(pos12, g1, g2)
    }

    fn contact(
        &self,
        pos12: &Pose,
        g1: &dyn Shape,
        g2: &dyn Shape,
        prediction: Real,
    ) -> Result<Option<Contact>, Unsupported> {
        DefaultQueryDispatcher.contact(pos12, g1, g2, prediction)
    }

    fn closest_points(
        &self,
        pos12: &Pose,
        g1: &dyn Shape,
        g2: &dyn Shape,
        max_dist: Real,
    ) -> Result<ClosestPoints, Unsupported> {
        DefaultQueryDispatcher.closest_points(pos12, g1, g2, max_dist)
    }

    fn cast_shapes(
        &self,
        pos12: &Pose,
        local_vel12: Vector,
        g1: &dyn Shape,
        g2: &dyn Shape,
        options: ShapeCastOptions,
    ) -> Result<Option<ShapeCastHit>, Unsupported> {
        DefaultQueryDispatcher.cast_shapes(pos12, local_vel12, g1, g2, options)
    }

    fn cast_shapes_nonlinear(
        &self,
        motion1: &NonlinearRigidMotion,
        g1: &dyn Shape,
        motion2: &NonlinearRigidMotion,
        g2: &dyn Shape,
        start_time: Real,
        end_time: Real,
        stop_at_penetration: bool,
    ) -> Result<Option<ShapeCastHit>, Unsupported> {
        DefaultQueryDispatcher.cast_shapes_nonlinear(
            motion1,
            g1,
            motion2,
            g2,
            start_time,
            end_time,
            stop_at_penetration,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rapier3d_f64::glamx::DQuat;
    use rapier3d_f64::parry::shape::ConvexPolyhedron;

    fn cube() -> ConvexPolyhedron {
        let c: Vec<Vector> = (0..8)
            .map(|k| Vector::new((k & 1) as Real, ((k >> 1) & 1) as Real, ((k >> 2) & 1) as Real) - Vector::splat(0.5))
            .collect();
        ConvexPolyhedron::from_convex_hull(&c).expect("a cube's hull")
    }

    type M = ContactManifold<Apart, ()>;

    /// Two unit cubes approaching along x while the second turns, from a gap of 0.6 to an
    /// overlap of 0.2 (turning up to 0.4 rad about z), under dispatcher `d`: at each of the 400
    /// steps, `seen(step, manifolds, parry's own manifolds of the same pose, whether the step
    /// left the record of an earlier pose in place)`.
    fn approach(d: CoherentManifolds, mut seen: impl FnMut(usize, &Vec<M>, &Vec<M>, bool)) {
        let (a, b) = (cube(), cube());
        let prediction = 0.1;
        let (mut ms, mut ws): (Vec<M>, _) = (vec![], None);
        for k in 0..400 {
            let x = 1.6 - 0.002 * k as f64;
            let pos12 = Pose::from_parts(Vector::new(x, 0.05, 0.0), DQuat::from_rotation_z(0.001 * k as f64));
            let before = ms.first().and_then(Apart::record);
            d.contact_manifolds(&pos12, &a, &b, prediction, &mut ms, &mut ws).expect("convex pair");
            let mut fresh: Vec<M> = vec![];
            DefaultQueryDispatcher.contact_manifolds(&pos12, &a, &b, prediction, &mut fresh, &mut None).unwrap();
            let after = ms.first().and_then(Apart::record);
            seen(k, &ms, &fresh, before.is_some() && after == before);
        }
    }

    /// Whether or not the dispatcher searches a pair it recorded apart, its manifold has points
    /// exactly when parry's own has (nothing within the prediction distance is ever skipped),
    /// and it does skip.
    #[test]
    fn a_pair_recorded_apart_is_searched_again_before_it_can_touch() {
        let (mut skipped, mut touching) = (0, 0);
        let has = |v: &Vec<M>| v.iter().any(|m| !m.points.is_empty());
        approach(CoherentManifolds::new(1.0, 1.0e-4), |k, ms, fresh, kept| {
            assert_eq!(has(ms), has(fresh), "step {k}");
            touching += has(ms) as u32;
            skipped += (kept && !has(ms)) as u32;
        });
        assert!(touching > 100, "only {touching} steps touching");
        // The gap closes by 0.002 per step and the turn adds at most 0.001 * reach: a record of
        // a gap g lasts about (g - 0.1) / 0.003 steps, so most apart steps are skipped.
        assert!(skipped > 100, "only {skipped} steps skipped");
    }

    /// The same approach under [`CoherentManifolds::recording_near`]: a pair whose manifold has
    /// points none of which touches is skipped too, yet it touches exactly when parry's own
    /// manifold of the same poses does, and the steps within the prediction distance but apart
    /// are skipped (most of the 50 such steps: the gap closes by 0.002 + 0.001 * reach a step).
    /// Without near records no such step is skipped.
    #[test]
    fn a_pair_near_but_apart_is_searched_again_before_it_can_touch() {
        fn near_skips(d: CoherentManifolds) -> u32 {
            let touches = |v: &Vec<M>| v.iter().any(|m| m.points.iter().any(|p| p.dist < 0.0));
            let (mut near_skipped, mut touching) = (0, 0);
            approach(d, |k, ms, fresh, kept| {
                assert_eq!(touches(ms), touches(fresh), "step {k}");
                touching += touches(ms) as u32;
                near_skipped += (kept && ms.iter().any(|m| !m.points.is_empty())) as u32;
            });
            assert!(touching > 100, "only {touching} steps touching");
            near_skipped
        }
        let n = near_skips(CoherentManifolds::new(1.0, 1.0e-4).recording_near());
        assert!(n > 10, "only {n} steps near but apart skipped");
        assert_eq!(near_skips(CoherentManifolds::new(1.0, 1.0e-4)), 0);
    }

    /// Two cubes touching face to face, the second sliding by 2e-6 units a step: the bound 1e-4
    /// keeps the manifold's points for 50 steps at a time (a slide of 1e-4), the bound 0 searches
    /// at every step, and either way the deepest gap is that of parry's own manifold of the pose
    /// (parallel faces: every point's gap is their distance, however far it slid).
    #[test]
    fn the_gap_bound_sets_how_long_a_sliding_manifold_is_kept() {
        fn kept_steps(gap: Real) -> usize {
            let (a, b) = (cube(), cube());
            let d = CoherentManifolds::new(1.0, gap);
            let (mut ms, mut ws): (Vec<M>, _) = (vec![], None);
            let mut kept = 0;
            let mut last: Option<Vec<Vector>> = None;
            for k in 0..200 {
                let pos12 = Pose::from_parts(Vector::new(0.99, 0.1 + 2.0e-6 * k as Real, 0.05), DQuat::IDENTITY);
                d.contact_manifolds(&pos12, &a, &b, 0.1, &mut ms, &mut ws).expect("convex pair");
                let mut fresh: Vec<M> = vec![];
                DefaultQueryDispatcher.contact_manifolds(&pos12, &a, &b, 0.1, &mut fresh, &mut None).unwrap();
                let deepest = |v: &Vec<M>| v[0].points.iter().map(|p| p.dist).fold(Real::INFINITY, Real::min);
                assert!(
                    (deepest(&ms) - deepest(&fresh)).abs() < 1e-12,
                    "step {k}: {} vs {}",
                    deepest(&ms),
                    deepest(&fresh)
                );
                let points: Vec<Vector> = ms[0].points.iter().map(|p| p.local_p2).collect();
                kept += (last.as_ref() == Some(&points)) as usize;
                last = Some(points);
            }
            kept
        }
        assert_eq!(kept_steps(0.0), 0);
        // Of the 199 steps after the first, all but one in 51 are kept: a manifold lasts while it
        // slid at most 1e-4, 50 slides of 2e-6 (196 at this build; the 50th is at the bound to
        // round-off, so 195 or 197 would be as right).
        let k = kept_steps(1.0e-4);
        assert!((194..=197).contains(&k), "{k} steps kept");
    }

    /// A pair recorded apart and searched again while still apart is recorded again in the box
    /// it had (a search allocates nothing), and every record is true: its distance is parry's
    /// at the pose it holds, and its reach the shape's.
    #[test]
    fn a_pair_recorded_again_keeps_its_record_box() {
        let d = CoherentManifolds::new(1.0, 1.0e-4).recording_near();
        let c = cube();
        let (mut again, mut last): (u32, Option<*const Separation>) = (0, None);
        approach(d, |k, ms, _, kept| {
            let record = ms.first().and_then(Apart::record);
            if let Some(r) = record {
                let truth = DefaultQueryDispatcher.distance(&r.then, &c, &c).expect("convex pair").distance;
                assert_eq!((r.distance, r.reach), (truth, reach(&c)), "step {k}");
            }
            let held = ms.first().and_then(|m| m.data.0.as_deref()).map(|r| r as *const Separation);
            if let (Some(before), Some(now), Some(_), false) = (last, held, record, kept) {
                assert_eq!(before, now, "step {k}: recorded again in another box");
                again += 1;
            }
            last = held.filter(|_| record.is_some());
        });
        // The gap closes by 0.002 a step and the record's bound by 0.002 + 0.001 * reach (reach
        // 0.87), so a pair is searched again with about 0.3 of its excess over the margin left,
        // still apart: recorded again a few times on the way in (6 at this build), each a test
        // of the box above.
        assert!(again >= 4, "recorded again only {again} times");
    }
}
