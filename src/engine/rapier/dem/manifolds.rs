//! From a parry contact manifold to the points and normal of the polyhedral law.
//!
//! Parry builds a convex pair's manifold by clipping the two touching features against each
//! other, with the normal of its penetration search (GJK/EPA), and appends that search's
//! witness point (feature id UNKNOWN). Two corrections make the law see the geometry:
//! - The search's normal is accurate only to its tolerance: for an edge on a face it came out
//!   0.16° off the face normal, which pushes a symmetric landing sideways and spins it. When
//!   the normal is within [`SNAP_COS`] of a face normal of either body, that face normal is
//!   used, and every point's gap is measured along it from the current poses.
//! - The witness point duplicates a clipped point when a vertex or an edge lies on a face, at a
//!   depth equal to it up to the search's round-off, and is the only point of an edge-edge
//!   crossing. It is kept only when it is deeper than every clipped point by more than
//!   [`WITNESS_MARGIN`]; kept whenever it was deeper at all (round-off), a vertex would count
//!   twice on some steps and once on others.

use crate::material::contact::V3;
use crate::material::manifold::Point;
use rapier3d_f64::geometry::ContactManifold;
use rapier3d_f64::glamx::DVec3;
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
pub fn penetrating_points(
    m: &ContactManifold,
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
    n = snap(n, &p1, &p2, b1, b2, m);
    let mut known_deepest = 0.0f64;
    let mut witness = None;
    for pt in &m.points {
        let (a, b) = (p1 * pt.local_p1, p2 * pt.local_p2);
        let gap = (b - a).dot(n) * unit;
        if gap >= 0.0 {
            continue;
        }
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
            known_deepest = known_deepest.max(-gap);
            out.push((pt.fid1, pt.fid2, point));
        }
    }
    if let Some(w) = witness.filter(|w| w.overlap_m > known_deepest * (1.0 + WITNESS_MARGIN)) {
        out.push((PackedFeatureId::UNKNOWN, PackedFeatureId::UNKNOWN, w));
    }
    (!out.is_empty()).then_some(n)
}

/// The face normal of either body nearest to `n` if within [`SNAP_COS`], else `n`.
fn snap(n: DVec3, p1: &Pose, p2: &Pose, b1: &Body, b2: &Body, m: &ContactManifold) -> DVec3 {
    let n = n.normalize();
    let mut best = (SNAP_COS, n);
    // A face of body 1 faces along n; a face of body 2 along -n.
    for f in b1.faces {
        let w = p1.rotation * *f;
        let c = w.dot(n);
        if c > best.0 {
            best = (c, w);
        }
    }
    for f in b2.faces {
        let w = p2.rotation * *f;
        let c = -w.dot(n);
        if c > best.0 {
            best = (c, -w);
        }
    }
    // A mesh triangle is two-sided: either of its normals.
    for (shape, pose, sub, sign) in [(b1.shape, &b1.pose, m.subshape1, 1.0), (b2.shape, &b2.pose, m.subshape2, -1.0)] {
        if let Some(tn) = shape.as_trimesh().and_then(|t| t.triangle(sub).normal()) {
            let w = pose.rotation * tn;
            for s in [1.0, -1.0] {
                let c = sign * s * w.dot(n);
                if c > best.0 {
                    best = (c, sign * s * w);
                }
            }
        }
    }
    best.1
}

/// nalgebra vector of a glam one.
pub fn to_v3(v: DVec3) -> V3 {
    V3::new(v.x, v.y, v.z)
}
