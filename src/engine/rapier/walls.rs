//! The scene's analytic walls as fixed Rapier colliders: solid slabs, never half-spaces or thin
//! triangle shells.
//!
//! Each wall becomes convex pieces with real thickness behind the face the particles touch, so
//! a particle that goes deep into a wall in one step is still pushed back out the way it came:
//! - `Plane`: one cuboid whose top face is the plane (extent `span`, the scene's size).
//! - `Box` (inside): one cuboid slab outside each face (five with an open top).
//! - `Cylinder`, `Cone` (inside): `n` facets; facet k is the convex hull of a planar quad whose
//!   middle is tangent to the analytic surface, and of the same quad moved outward by the
//!   thickness. The polygon circumscribes the circle, so the bin is never narrower than the
//!   analytic one; the widest gap, at a facet's corner, is the sagitta r (1/cos(π/n) - 1).
//! - `Disk`: a prism (no hole) or `n` annular sectors (hole) on the side opposite the normal,
//!   so particles rest on the normal side; the hole polygon is circumscribed too (never narrower).
//!
//! `n` is chosen per wall so that the sagitta stays below [`FACET_SAGITTA_FRACTION`] of the
//! smallest particle diameter (at least 24, at most 512 facets).

use crate::geometry::Wall;
use crate::math::V3;
use rapier3d_f64::glamx::{DQuat, DVec3};
use rapier3d_f64::prelude::*;

/// Largest gap between a facet polygon and the analytic circle, as a fraction of the smallest
/// particle diameter.
pub const FACET_SAGITTA_FRACTION: f64 = 0.01;

/// Facets for a circle of radius `r_m` so that the sagitta r(1/cos(π/n) - 1) ≈ r (π/n)²/2 stays
/// below `FACET_SAGITTA_FRACTION` d_min.
pub fn facet_count(r_m: f64, d_min_m: f64) -> usize {
    let s = FACET_SAGITTA_FRACTION * d_min_m;
    let n = std::f64::consts::PI * (r_m / (2.0 * s)).sqrt();
    (n.ceil() as usize).clamp(24, 512)
}

/// Rapier's vector of a [`V3`].
pub(super) fn dv(v: &V3) -> DVec3 {
    DVec3::new(v.x, v.y, v.z)
}

fn hull(points: &[DVec3]) -> Option<ColliderBuilder> {
    ColliderBuilder::convex_hull(points)
}

/// Colliders of one wall. `thickness_m` is the slab depth behind the face, `span_m` the size of
/// the scene (for planes), `d_min_m` the smallest particle diameter (for the facet count).
/// Returns `None` only if a facet hull fails, which valid scene walls cannot produce.
pub fn colliders(wall: &Wall, thickness_m: f64, span_m: f64, d_min_m: f64) -> Option<Vec<ColliderBuilder>> {
    let t = thickness_m;
    Some(match wall {
        Wall::Plane { point, normal } => {
            let n = dv(normal);
            let rot = DQuat::from_rotation_arc(DVec3::Z, n);
            let centre = dv(point) - n * (0.5 * t);
            vec![ColliderBuilder::cuboid(span_m, span_m, 0.5 * t).position(Pose::from_parts(centre, rot))]
        }
        Wall::Box { min, max, open_top } => box_slabs(dv(min), dv(max), *open_top, t),
        Wall::Cylinder { radius, z_min, z_max } => {
            let n = facet_count(*radius, d_min_m);
            frustum_facets(*z_min, *radius, *z_max, *radius, n, t)?
        }
        Wall::Cone { z_bottom, r_bottom, z_top, r_top } => {
            let n = facet_count(r_bottom.max(*r_top), d_min_m);
            frustum_facets(*z_bottom, *r_bottom, *z_top, *r_top, n, t)?
        }
        Wall::Disk { center, normal, radius, hole_radius } => {
            let n = facet_count(*radius, d_min_m);
            disk_pieces(dv(center), dv(normal), *radius, *hole_radius, n, t)?
        }
        // A mesh has no inside to thicken: a triangle shell (parry's TriMesh, internal edges
        // fixed so grains slide across them). It holds at the engine's step, where a grain moves
        // at most a tenth of the smallest radius per step.
        Wall::Mesh(m) => {
            let v: Vec<DVec3> = m.tris.iter().flatten().map(dv).collect();
            let idx: Vec<[u32; 3]> = (0..m.tris.len() as u32).map(|k| [3 * k, 3 * k + 1, 3 * k + 2]).collect();
            vec![ColliderBuilder::trimesh_with_flags(
                v,
                idx,
                TriMeshFlags::FIX_INTERNAL_EDGES | TriMeshFlags::MERGE_DUPLICATE_VERTICES,
            )
            .ok()?]
        }
    })
}

fn box_slabs(lo: DVec3, hi: DVec3, open_top: bool, t: f64) -> Vec<ColliderBuilder> {
    let c = 0.5 * (lo + hi);
    let h = 0.5 * (hi - lo) + DVec3::splat(t);
    let mut out = vec![];
    for axis in 0..3 {
        for side in [-1.0, 1.0] {
            if axis == 2 && side > 0.0 && open_top {
                continue;
            }
            let mut half = h;
            half[axis] = 0.5 * t;
            let mut centre = c;
            centre[axis] = if side < 0.0 { lo[axis] - 0.5 * t } else { hi[axis] + 0.5 * t };
            out.push(ColliderBuilder::cuboid(half.x, half.y, half.z).translation(centre));
        }
    }
    out
}

/// Point on a circle of radius `r` at angle `a`, height `z`.
fn ring(r: f64, a: f64, z: f64) -> DVec3 {
    DVec3::new(r * a.cos(), r * a.sin(), z)
}

fn frustum_facets(zb: f64, rb: f64, zt: f64, rt: f64, n: usize, t: f64) -> Option<Vec<ColliderBuilder>> {
    let step = std::f64::consts::TAU / n as f64;
    let k = 1.0 / (0.5 * step).cos();
    // Outward normal of the frustum surface in the (r, z) plane: (dz, -dr) normalised.
    let (dr, dz) = (rt - rb, zt - zb);
    let len = (dr * dr + dz * dz).sqrt();
    let (nr, nz) = (dz / len, -dr / len);
    let mut out = Vec::with_capacity(n);
    for i in 0..n {
        let (a0, a1) = (i as f64 * step, (i + 1) as f64 * step);
        let am = 0.5 * (a0 + a1);
        let out_dir = DVec3::new(nr * am.cos(), nr * am.sin(), nz) * t;
        let inner = [ring(rb * k, a0, zb), ring(rb * k, a1, zb), ring(rt * k, a0, zt), ring(rt * k, a1, zt)];
        let pts: Vec<DVec3> = inner.iter().copied().chain(inner.iter().map(|p| *p + out_dir)).collect();
        out.push(hull(&pts)?);
    }
    Some(out)
}

fn disk_pieces(c: DVec3, normal: DVec3, r: f64, hole: f64, n: usize, t: f64) -> Option<Vec<ColliderBuilder>> {
    let nrm = normal.normalize();
    let rot = DQuat::from_rotation_arc(DVec3::Z, nrm);
    let place = |p: DVec3| c + rot * p;
    let step = std::f64::consts::TAU / n as f64;
    let k = 1.0 / (0.5 * step).cos();
    if hole <= 0.0 {
        let pts: Vec<DVec3> = (0..n).flat_map(|i| [0.0, -t].map(|z| place(ring(r * k, i as f64 * step, z)))).collect();
        return Some(vec![hull(&pts)?]);
    }
    let mut out = Vec::with_capacity(n);
    for i in 0..n {
        let (a0, a1) = (i as f64 * step, (i + 1) as f64 * step);
        let pts: Vec<DVec3> = [0.0, -t]
            .into_iter()
            .flat_map(|z| [ring(hole * k, a0, z), ring(hole * k, a1, z), ring(r * k, a0, z), ring(r * k, a1, z)])
            .map(place)
            .collect();
        out.push(hull(&pts)?);
    }
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn facet_sagitta_is_within_the_stated_fraction() {
        for r in [0.01, 0.09, 0.5] {
            let n = facet_count(r, 0.003);
            let sagitta = r * (1.0 / (std::f64::consts::PI / n as f64).cos() - 1.0);
            assert!(n == 512 || sagitta <= 1.01 * FACET_SAGITTA_FRACTION * 0.003, "r {r}: n {n}, sagitta {sagitta}");
        }
    }

    #[test]
    fn every_wall_kind_builds() {
        let walls = [
            Wall::Plane { point: V3::zeros(), normal: V3::new(0.0, 0.3, 1.0).normalize() },
            Wall::Box { min: V3::zeros(), max: V3::new(0.1, 0.1, 0.2), open_top: true },
            Wall::Cylinder { radius: 0.09, z_min: 0.1, z_max: 0.3 },
            Wall::Cone { z_bottom: 0.0, r_bottom: 0.04, z_top: 0.1, r_top: 0.09 },
            Wall::Disk { center: V3::zeros(), normal: V3::z(), radius: 0.05, hole_radius: 0.0 },
            Wall::Disk { center: V3::zeros(), normal: V3::z(), radius: 0.05, hole_radius: 0.012 },
        ];
        let counts: Vec<usize> = walls.iter().map(|w| colliders(w, 0.01, 0.5, 0.003).unwrap().len()).collect();
        assert_eq!(counts[0], 1);
        assert_eq!(counts[1], 5);
        assert!(counts[2] >= 24 && counts[3] >= 24 && counts[5] >= 24);
        assert_eq!(counts[4], 1);
    }
}
