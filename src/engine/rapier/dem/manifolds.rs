//! From a parry contact manifold to the points and normal of the polyhedral law.
//!
//! Parry builds a convex pair's manifold by clipping the two touching features against each
//! other, with the normal of its penetration search (GJK/EPA), and appends that search's
//! witness point (feature id UNKNOWN). Three corrections make the law see the geometry:
//! - The search's normal is accurate only to its tolerance: for an edge on a face it came out
//!   0.16° off the face normal, which pushes a symmetric landing sideways and spins it. When
//!   the normal is within [`SNAP_COS`] of a face normal of either body, that face normal is
//!   used, and every point's gap is measured along it from the current poses.
//! - The witness point duplicates a clipped point when a vertex or an edge lies on a face, at a
//!   depth equal to it up to the search's round-off, and is the only point of an edge-edge
//!   crossing. It is kept only when it is deeper than every clipped point by more than
//!   [`WITNESS_MARGIN`]; kept whenever it was deeper at all (round-off), a vertex would count
//!   twice on some steps and once on others.
//! - Parry clips one face of each body, the one best aligned with the normal. A hull rocking on
//!   a plate touches with vertices of two neighbouring faces; the one not clipped would be
//!   missing until it became the deepest, and then enter at non-zero overlap. When the normal
//!   is a face normal, every vertex of the other hull that lies within that face and below its
//!   plane is a point of the manifold ([`complete`]), at most as deep as its deepest point.

use crate::material::manifold::Point;
use crate::math::V3;
use rapier3d_f64::glamx::DVec3;
use rapier3d_f64::parry::query::ContactManifold;
use rapier3d_f64::parry::shape::{PackedFeatureId, Shape};
use rapier3d_f64::prelude::*;

/// A manifold normal within this cosine of a face normal (1°) is taken to be that normal.
pub const SNAP_COS: f64 = 0.999_847_695_156_391_3;

/// How much deeper than every clipped point the witness point must be to be kept, relative.
pub const WITNESS_MARGIN: f64 = 1.0e-3;

/// Outward face normals of a collider shape in its local frame (none for a ball).
pub fn face_normals(shape: &dyn Shape) -> Vec<DVec3> {
    if let Some(p) = shape.as_convex_polyhedron() {
        p.faces().iter().map(|f| f.normal).collect()
    } else if shape.as_cuboid().is_some() {
        vec![DVec3::X, -DVec3::X, DVec3::Y, -DVec3::Y, DVec3::Z, -DVec3::Z]
    } else {
        vec![]
    }
}

/// Margin of the completion's quick test of a vertex's gap, detection units: with vertices and
/// relative translations below 1e3 units, its round-off is below 1e-12.
const SCREEN: f64 = 1.0e-9;

/// One side of a manifold: its collider's pose and shape, and its face normals (local).
pub struct Body<'a> {
    /// World pose of the collider.
    pub pose: Pose,
    /// The collider's shape (for a mesh, the triangle normal is looked up per manifold).
    pub shape: &'a dyn Shape,
    /// Outward face normals in the collider's frame.
    pub faces: &'a [DVec3],
}

/// The penetrating points of `m` (side 1 and side 2 as in the manifold) with their side-1 and
/// side-2 feature ids, into `out`, in metres (`unit`: metres per detection unit); returns the
/// unit normal from 1 to 2, world frame, or `None` when nothing penetrates.
pub fn penetrating_points<M, C>(
    m: &ContactManifold<M, C>,
    b1: &Body,
    b2: &Body,
    unit: f64,
    out: &mut Vec<(PackedFeatureId, PackedFeatureId, Point)>,
) -> Option<DVec3> {
    out.clear();
    let p1 = m.subshape_pos1().map_or(b1.pose, |s| b1.pose * *s);
    let p2 = m.subshape_pos2().map_or(b2.pose, |s| b2.pose * *s);
    let mut n = p1.rotation * m.local_n1;
    if !m.points.iter().any(|pt| pt.dist < 0.0) || !n.is_finite() || n.length_squared() == 0.0 {
        return None;
    }
    let owner;
    (n, owner) = snap(n, &p1, &p2, b1, b2, m);
    let mut bound = 0.0f64;
    let mut witness = None;
    for pt in &m.points {
        let (a, b) = (p1 * pt.local_p1, p2 * pt.local_p2);
        let gap = (b - a).dot(n) * unit;
        if gap >= 0.0 {
            continue;
        }
        bound = bound.max(-gap);
        // The witness point (unknown features) is one per manifold: it keeps its spring by a
        // key of its own.
        let features = if pt.fid1 == PackedFeatureId::UNKNOWN && pt.fid2 == PackedFeatureId::UNKNOWN {
            u64::MAX
        } else {
            (pt.fid1.0 as u64) << 32 | pt.fid2.0 as u64
        };
        let point = Point { at: to_v3(0.5 * (a + b) * unit), overlap_m: -gap, features };
        if pt.fid1 == PackedFeatureId::UNKNOWN && pt.fid2 == PackedFeatureId::UNKNOWN {
            witness = Some(point);
        } else {
            out.push((pt.fid1, pt.fid2, point));
        }
    }
    // Only whole bodies are completed: without sub-shapes p1 and p2 are the bodies' poses.
    let whole = m.subshape_pos1().is_none() && m.subshape_pos2().is_none();
    match owner.filter(|_| whole) {
        Some((Owner::First, k)) => complete(b2, b1, FaceOf { k, outward: n }, unit, bound, false, out),
        Some((Owner::Second, k)) => complete(b1, b2, FaceOf { k, outward: -n }, unit, bound, true, out),
        None => {}
    }
    let known_deepest = out.iter().map(|p| p.2.overlap_m).fold(0.0, f64::max);
    if let Some(w) = witness.filter(|w| w.overlap_m > known_deepest * (1.0 + WITNESS_MARGIN)) {
        out.push((PackedFeatureId::UNKNOWN, PackedFeatureId::UNKNOWN, w));
    }
    (!out.is_empty()).then_some(n)
}

/// Face `k` of `p` as parry's support feature gives it (its first four vertices).
fn polyhedron_face(
    p: &rapier3d_f64::parry::shape::ConvexPolyhedron,
    k: usize,
    out: &mut rapier3d_f64::parry::shape::PolygonalFeature,
) {
    let f = &p.faces()[k];
    let first = f.first_vertex_or_edge as usize;
    let count = (f.num_vertices_or_edges as usize).min(4);
    for (i, vid) in p.vertices_adj_to_face()[first..first + count].iter().enumerate() {
        out.vertices[i] = p.points()[*vid as usize];
    }
    out.fid = PackedFeatureId::face(k as u32);
    out.num_vertices = count;
}

/// Which body's face the manifold normal was snapped to.
#[derive(Clone, Copy, PartialEq, Debug)]
enum Owner {
    First,
    Second,
}

/// A face of a body: its index among the body's faces and its outward normal, world frame.
struct FaceOf {
    k: usize,
    outward: DVec3,
}

/// Adds the vertices of hull `a` that penetrate face `face_of` of `b`, lie within that face, and
/// are missing from `out`, at most `bound` deep (m; a vertex deeper than the manifold's deepest
/// point is on the far side of the face, not touching it): parry clips one face of each body, so
/// a vertex of a neighbouring face of `a` that reaches the face is not in its manifold.
/// `a_first`: a is the manifold's first body (fixes the order of the feature key).
fn complete(
    a: &Body,
    b: &Body,
    face_of: FaceOf,
    unit: f64,
    bound: f64,
    a_first: bool,
    out: &mut Vec<(PackedFeatureId, PackedFeatureId, Point)>,
) {
    let (Some(hull), Some((pfm, _))) = (a.shape.as_convex_polyhedron(), b.shape.as_polygonal_feature_map()) else {
        return;
    };
    let (pa, pb) = (&a.pose, &b.pose);
    let outward = face_of.outward;
    let nl = pb.rotation.inverse() * outward;
    let mut face = rapier3d_f64::parry::shape::PolygonalFeature::default();
    match b.shape.as_convex_polyhedron() {
        // The face snap chose: the one parry's support feature along it would find, unsearched.
        Some(p) if face_of.k < p.faces().len() => polyhedron_face(p, face_of.k, &mut face),
        _ => pfm.local_support_feature(nl, &mut face),
    }
    if face.num_vertices < 3 {
        return;
    }
    let fv = &face.vertices[..face.num_vertices];
    let limit = bound * (1.0 + WITNESS_MARGIN) / unit;
    let to_b = pb.inverse() * *pa;
    // The gap in a's frame, one dot product a vertex, rejects the vertices clearly above the
    // plane or too deep; the others are measured as before, in b's frame, so that the points
    // do not depend on this test (its round-off is far below [`SCREEN`]).
    let (na, c0) = (to_b.rotation.inverse() * nl, (to_b.translation - fv[0]).dot(nl));
    for (k, v) in hull.points().iter().enumerate() {
        let screened = v.dot(na) + c0;
        if screened >= SCREEN || -screened > limit + SCREEN {
            continue;
        }
        let vid = PackedFeatureId::vertex(k as u32);
        let (f1, f2) = if a_first { (vid, face.fid) } else { (face.fid, vid) };
        let wl = to_b * *v;
        let gap = (wl - fv[0]).dot(nl);
        let listed =
            |(x, y, _): &(PackedFeatureId, PackedFeatureId, Point)| if a_first { *x == vid } else { *y == vid };
        if gap >= 0.0 || -gap > limit || out.iter().any(listed) {
            continue;
        }
        let side = |i: usize| (fv[(i + 1) % fv.len()] - fv[i]).cross(wl - fv[i]).dot(nl);
        let s0 = side(0);
        if (1..fv.len()).any(|i| side(i) * s0 < 0.0) {
            continue;
        }
        let at = *pb * (wl - nl * (0.5 * gap));
        let features = (f1.0 as u64) << 32 | f2.0 as u64;
        out.push((f1, f2, Point { at: to_v3(at * unit), overlap_m: -gap * unit, features }));
    }
}

/// The face normal of either body nearest to `n` if within [`SNAP_COS`], with the body it is a
/// face of and its index in that body's faces; else `n`.
fn snap<M, C>(
    n: DVec3,
    p1: &Pose,
    p2: &Pose,
    b1: &Body,
    b2: &Body,
    m: &ContactManifold<M, C>,
) -> (DVec3, Option<(Owner, usize)>) {
    let n = n.normalize();
    let mut best = (SNAP_COS, n);
    let mut owner = None;
    // A face of body 1 faces along n; a face of body 2 along -n. Compared in each body's frame
    // (one rotation of n instead of one per face), the winner turned to the world.
    for (body, pose, sign, who) in [(b1, p1, 1.0, Owner::First), (b2, p2, -1.0, Owner::Second)] {
        let local = pose.rotation.inverse() * (sign * n);
        let mut top: Option<(f64, usize)> = None;
        for (k, f) in body.faces.iter().enumerate() {
            let c = f.dot(local);
            if c > top.map_or(best.0, |t| t.0) {
                top = Some((c, k));
            }
        }
        if let Some((c, k)) = top {
            (best, owner) = ((c, sign * (pose.rotation * body.faces[k])), Some((who, k)));
        }
    }
    // A mesh triangle is two-sided: either of its normals.
    for (shape, pose, sub, sign) in [(b1.shape, &b1.pose, m.subshape1, 1.0), (b2.shape, &b2.pose, m.subshape2, -1.0)] {
        if let Some(tn) = shape.as_trimesh().and_then(|t| t.triangle(sub).normal()) {
            let w = pose.rotation * tn;
            for s in [1.0, -1.0] {
                let c = sign * s * w.dot(n);
                if c > best.0 {
                    (best, owner) = ((c, sign * s * w), None);
                }
            }
        }
    }
    (best.1, owner)
}

/// nalgebra vector of a glam one.
pub fn to_v3(v: DVec3) -> V3 {
    V3::new(v.x, v.y, v.z)
}
