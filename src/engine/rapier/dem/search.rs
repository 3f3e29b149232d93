//! The manifold search of two convex polyhedra (hulls, box walls): parry's own
//! (`contact_manifold_pfm_pfm`, unconstrained normals), step for step, with two costs taken out.
//!
//! - Parry builds a new EPA for every search of two shapes that overlap, and its buffers grow
//!   from empty each time; here each thread keeps one EPA and reuses its buffers. EPA clears
//!   them at the start of every search, so what it finds does not depend on the last one.
//! - Parry copies the old points before a search to carry their data to the points that keep
//!   their features. Points without data (the hull pair table's, `()`) have nothing to carry,
//!   so neither the copy nor the matching is made for them.
//!
//! Every other step is parry 0.31's, in its order (reuse test, GJK from the cached normal, EPA
//! when the shapes overlap, support features along the normal, clipping, the witness point), so
//! a search gives the same points in the same order, bit for bit (the 5% reduced hopper on
//! coke-a hulls writes the same CSVs and summary with either).

use rapier3d_f64::parry::math::{Pose, Real, Vector};
use rapier3d_f64::parry::query::epa::EPA;
use rapier3d_f64::parry::query::gjk::{self, CsoPoint, GJKResult, VoronoiSimplex};
use rapier3d_f64::parry::query::{ContactManifold, TrackedContact};
use rapier3d_f64::parry::shape::{PackedFeatureId, PolygonalFeature, PolygonalFeatureMap, Shape, ShapeType};
use std::cell::RefCell;

/// Parry's own bound on the normal's turn for reusing a manifold's points: its
/// `utils::COS_1_DEGREES` (crate-private), cos 1° to eleven digits, the same literal.
const COS_1_DEGREES: Real = 0.999_847_695_15;

/// Parry's own bound on a point's slide for reusing a manifold's points, squared, units².
const SLIDE_SQ: Real = 1.0e-6;

thread_local! {
    /// This thread's EPA: its buffers keep their capacity from one search to the next.
    static EPA_BUFFERS: RefCell<EPA> = RefCell::new(EPA::new());
}

/// Whether parry's dispatcher would search this pair with `contact_manifold_pfm_pfm`: two
/// convex polyhedra, or a convex polyhedron and a cuboid (two cuboids have a search of their
/// own).
pub fn searched_here(g1: &dyn Shape, g2: &dyn Shape) -> bool {
    let kind = |g: &dyn Shape| matches!(g.shape_type(), ShapeType::ConvexPolyhedron | ShapeType::Cuboid);
    kind(g1) && kind(g2) && !(g1.shape_type() == ShapeType::Cuboid && g2.shape_type() == ShapeType::Cuboid)
}

/// GJK from `init_dir`, then EPA with this thread's buffers where the shapes overlap: parry's
/// `contact_support_map_support_map_with_params`.
fn closest<S1, S2>(pos12: &Pose, g1: &S1, g2: &S2, prediction: Real, init_dir: Option<Vector>) -> GJKResult
where
    S1: ?Sized + PolygonalFeatureMap,
    S2: ?Sized + PolygonalFeatureMap,
{
    let dir = init_dir.or_else(|| pos12.translation.try_normalize()).unwrap_or(Vector::X);
    let mut simplex = VoronoiSimplex::new();
    simplex.reset(CsoPoint::from_shapes(pos12, g1, g2, dir));
    let found = gjk::closest_points(pos12, g1, g2, prediction, true, &mut simplex);
    if found != GJKResult::Intersection {
        return found;
    }
    let deepest = EPA_BUFFERS.with(|e| e.borrow_mut().closest_points(pos12, g1, g2, &simplex));
    match deepest {
        Some((p1, p2, n)) => GJKResult::ClosestPoints(p1, p2, n),
        None => GJKResult::NoIntersection(Vector::X),
    }
}

/// Brings `manifold` of convex shapes `g1`, `g2` (for which [`searched_here`] holds) to
/// relative pose `pos12`, as parry's `contact_manifold_pfm_pfm` without normal constraints
/// does.
pub fn pfm_pfm<M, C>(
    pos12: &Pose,
    g1: &dyn Shape,
    g2: &dyn Shape,
    prediction: Real,
    manifold: &mut ContactManifold<M, C>,
) where
    C: Default + Copy,
{
    let (Some((pfm1, border1)), Some((pfm2, border2))) = (g1.as_polygonal_feature_map(), g2.as_polygonal_feature_map())
    else {
        return;
    };
    if manifold.try_update_contacts_eps(pos12, COS_1_DEGREES, SLIDE_SQ) {
        return;
    }
    let init_dir = manifold.local_n1.try_normalize();
    let contact = closest(pos12, pfm1, pfm2, prediction + border1 + border2, init_dir);
    // Only points with data have something to carry to the new points.
    let old = (size_of::<C>() > 0).then(|| manifold.points.clone());
    manifold.clear();
    match contact {
        GJKResult::ClosestPoints(p1, p2_1, dir) => {
            let local_n1 = dir;
            let local_n2 = pos12.rotation.inverse() * -dir;
            let mut feature1 = PolygonalFeature::default();
            let mut feature2 = PolygonalFeature::default();
            let p2 = pos12.inverse_transform_point(p2_1);
            pfm1.local_support_feature_toward(local_n1, p1, &mut feature1);
            pfm2.local_support_feature_toward(local_n2, p2, &mut feature2);
            PolygonalFeature::contacts(
                pos12,
                &pos12.inverse(),
                local_n1,
                local_n2,
                &feature1,
                &feature2,
                manifold,
                false,
            );
            // The search's own closest points, features unknown, after the clipped ones.
            let dist = (p2_1 - p1).dot(local_n1);
            let unknown = PackedFeatureId::UNKNOWN;
            manifold.points.push(TrackedContact::new(p1, p2, unknown, unknown, dist));
            if border1 != 0.0 || border2 != 0.0 {
                for contact in &mut manifold.points {
                    contact.local_p1 += local_n1 * border1;
                    contact.local_p2 += local_n2 * border2;
                    contact.dist -= border1 + border2;
                }
            }
            manifold.local_n1 = local_n1;
            manifold.local_n2 = local_n2;
        }
        // The direction is kept as the next search's start.
        GJKResult::NoIntersection(dir) => manifold.local_n1 = dir,
        _ => manifold.local_n1 = Vector::ZERO,
    }
    if let Some(old) = old {
        manifold.match_contacts(&old);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rapier3d_f64::parry::math::Rotation;
    use rapier3d_f64::parry::query::{DefaultQueryDispatcher, PersistentQueryDispatcher};
    use rapier3d_f64::parry::shape::Cuboid;

    /// Manifolds of parry and of [`pfm_pfm`] side by side: the same normals, and the same
    /// points (positions, gaps, features, carried data) in the same order, bit for bit.
    fn same(a: &ContactManifold<(), f64>, b: &ContactManifold<(), f64>, step: usize) {
        assert_eq!(a.local_n1, b.local_n1, "step {step}");
        assert_eq!(a.local_n2, b.local_n2, "step {step}");
        assert_eq!(a.points.len(), b.points.len(), "step {step}");
        for (p, q) in a.points.iter().zip(&b.points) {
            let fields = |t: &TrackedContact<f64>| (t.local_p1, t.local_p2, t.dist, t.fid1, t.fid2, t.data);
            assert_eq!(fields(p), fields(q), "step {step}");
        }
    }

    /// Two shapes meet, overlap and part ten times along a walk of 3,000 steps (slides up to
    /// 0.03 and turns up to 0.05 rad a step, so the manifolds are searched, emptied and
    /// refilled): parry's search and this one give the same manifolds at every step. The
    /// points carry data (a number per point, renewed at each step) to check the carrying too.
    #[test]
    fn the_search_gives_parrys_manifolds_bit_for_bit() {
        let hull = crate::shape::convex::shipped_hull("coke-a");
        let slab = Cuboid::new(Vector::new(1.0, 0.3, 0.8));
        let pairs: [(&dyn Shape, &dyn Shape); 3] = [(&hull, &hull), (&hull, &slab), (&slab, &hull)];
        let mut rng = rand_pcg::Pcg64::seed_from_u64(5);
        let (mut searched, mut touching) = (0, 0);
        for (g1, g2) in pairs {
            assert!(searched_here(g1, g2));
            let (mut a, mut b) = (ContactManifold::<(), f64>::new(), ContactManifold::<(), f64>::new());
            let mut dir = Vector::X;
            let mut turn = Rotation::IDENTITY;
            for step in 0..3000 {
                // The centres 0.5 to 1.4 apart, in and out every 300 steps, from a direction
                // and a turn that wander.
                let mut wander = || {
                    Vector::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0))
                };
                dir = (dir + 0.03 * wander()).normalize();
                turn = Rotation::from_scaled_axis(0.05 * wander()) * turn;
                let at = dir * (0.95 + 0.45 * (step as Real * std::f64::consts::TAU / 300.0).sin());
                let pos12 = Pose::from_parts(at, turn);
                let _ = DefaultQueryDispatcher.contact_manifold_convex_convex(&pos12, g1, g2, None, None, 0.05, &mut a);
                pfm_pfm(&pos12, g1, g2, 0.05, &mut b);
                same(&a, &b, step);
                searched += usize::from(!a.points.is_empty());
                touching += usize::from(a.points.iter().any(|p| p.dist < 0.0));
                for (k, (p, q)) in a.points.iter_mut().zip(b.points.iter_mut()).enumerate() {
                    (p.data, q.data) = ((step * 8 + k) as f64, (step * 8 + k) as f64);
                }
            }
        }
        // The walk met every kind of manifold: overlapping (EPA; 7,480 of the 9,000 steps),
        // near without overlap (GJK; 222) and empty (1,298).
        let steps = 3 * 3000;
        assert!(
            touching > 5000 && searched > touching + 100 && steps > searched + 500,
            "touching {touching}, with points {searched}"
        );
    }
}
