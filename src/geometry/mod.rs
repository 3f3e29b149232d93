//! Walls as exact analytic surfaces, and the closest-point queries contact detection needs.
//!
//! Every query returns, for a sphere of centre `x` and radius `r`, the contacts it has with the
//! wall: the unit normal `n` pointing from the centre towards the wall, the distance from the
//! centre to the surface, a key that identifies the contact feature (for tangential history),
//! and whether the closest point lies on an edge or rim rather than a face. Planes and boxes are
//! one-sided (particles on the normal side / inside); cylinders, cones and disks are thin
//! two-sided shells whose rims are edges. A rim contact whose normal nearly matches a face
//! contact of the same particle is the same touch seen twice at a seam and is dropped by the
//! engine (see [`drop_seam_duplicates`]).

pub mod mesh;

use crate::math::V3;

/// An analytic wall, ready for queries.
#[derive(Debug, Clone, PartialEq)]
pub enum Wall {
    /// One-sided plane through `point` with unit `normal` towards the particles.
    Plane {
        /// A point of the plane, m.
        point: V3,
        /// Unit normal towards the particles.
        normal: V3,
    },
    /// Inside of an axis-aligned box (top face optional).
    Box {
        /// Lower corner, m.
        min: V3,
        /// Upper corner, m.
        max: V3,
        /// Whether the z = max face is absent.
        open_top: bool,
    },
    /// Side of a vertical cylinder about the z axis.
    Cylinder {
        /// Radius, m.
        radius: f64,
        /// Lower end, m.
        z_min: f64,
        /// Upper end, m.
        z_max: f64,
    },
    /// Side of a cone frustum about the z axis.
    Cone {
        /// Lower rim height, m.
        z_bottom: f64,
        /// Lower rim radius, m.
        r_bottom: f64,
        /// Upper rim height, m.
        z_top: f64,
        /// Upper rim radius, m.
        r_top: f64,
    },
    /// Flat annulus (a disk when `hole_radius` is 0).
    Disk {
        /// Centre, m.
        center: V3,
        /// Unit normal.
        normal: V3,
        /// Outer radius, m.
        radius: f64,
        /// Hole radius, m.
        hole_radius: f64,
    },
    /// A triangle mesh (two-sided; faces, edges and vertices each touched once).
    Mesh(std::sync::Arc<mesh::MeshData>),
}

/// One sphere-wall contact candidate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WallHit {
    /// Feature within the wall (face or rim index), for history keys.
    pub feature: u8,
    /// Distance from the sphere centre to the surface, m.
    pub distance_m: f64,
    /// Unit normal from the centre towards the wall.
    pub normal: V3,
    /// The closest point is on an edge or rim.
    pub edge: bool,
}

impl Wall {
    /// Appends the contacts of a sphere (centre `x`, radius `r`) with this wall to `out`.
    #[inline]
    pub fn contacts(&self, x: &V3, r: f64, out: &mut Vec<WallHit>) {
        match self {
            Wall::Plane { point, normal } => {
                let s = (x - point).dot(normal);
                if s < r {
                    out.push(WallHit { feature: 0, distance_m: s, normal: -normal, edge: false });
                }
            }
            Wall::Box { min, max, open_top } => {
                for k in 0..3 {
                    let lo = x[k] - min[k];
                    if lo < r {
                        let mut n = V3::zeros();
                        n[k] = -1.0;
                        out.push(WallHit { feature: 2 * k as u8, distance_m: lo, normal: n, edge: false });
                    }
                    let hi = max[k] - x[k];
                    if hi < r && !(k == 2 && *open_top) {
                        let mut n = V3::zeros();
                        n[k] = 1.0;
                        out.push(WallHit { feature: 2 * k as u8 + 1, distance_m: hi, normal: n, edge: false });
                    }
                }
            }
            Wall::Cylinder { radius, z_min, z_max } => {
                let hit = closest_on_profile(x, r, (*radius, *z_min), (*radius, *z_max));
                if let Some(h) = hit {
                    out.push(h);
                }
            }
            Wall::Cone { z_bottom, r_bottom, z_top, r_top } => {
                let hit = closest_on_profile(x, r, (*r_bottom, *z_bottom), (*r_top, *z_top));
                if let Some(h) = hit {
                    out.push(h);
                }
            }
            Wall::Disk { center, normal, radius, hole_radius } => {
                let d = x - center;
                let h = d.dot(normal);
                if h.abs() >= r {
                    return;
                }
                let q = d - h * normal;
                let rho = q.norm();
                let dir = if rho > 1e-300 { q / rho } else { any_perpendicular(normal) };
                let (cp, edge, feature) = if rho > *radius {
                    (center + *radius * dir, true, 1)
                } else if rho < *hole_radius {
                    (center + *hole_radius * dir, true, 2)
                } else {
                    (center + q, false, 0)
                };
                out.extend(point_hit(x, r, &cp, feature, edge));
            }
            Wall::Mesh(m) => m.contacts(x, r, out),
        }
    }

    /// Whether a sphere (centre `x`, radius `r`, of any size) may touch this wall: exact for
    /// the analytic walls; always for a mesh, whose grid answers only for spheres up to the
    /// reach it was built with. `tmp` is scratch space.
    pub fn may_touch(&self, x: &V3, r: f64, tmp: &mut Vec<WallHit>) -> bool {
        if let Wall::Mesh(_) = self {
            return true;
        }
        tmp.clear();
        self.contacts(x, r, tmp);
        !tmp.is_empty()
    }

    /// Whether a point lies on the wall's contained side (for escape counting); two-sided
    /// shells contain nothing by themselves and answer `None`.
    pub fn contains(&self, x: &V3) -> Option<bool> {
        match self {
            Wall::Plane { point, normal } => Some((x - point).dot(normal) >= 0.0),
            Wall::Box { min, max, open_top } => {
                Some((0..3).all(|k| x[k] >= min[k] && (x[k] <= max[k] || (k == 2 && *open_top))))
            }
            _ => None,
        }
    }
}

/// Closest point of a sphere centre to a segment of an axisymmetric profile (ρ, z).
#[inline]
fn closest_on_profile(x: &V3, r: f64, a: (f64, f64), b: (f64, f64)) -> Option<WallHit> {
    let rho = (x.x * x.x + x.y * x.y).sqrt();
    // Quick reject: distance to the segment's bounding box in (ρ, z).
    let (rlo, rhi) = (a.0.min(b.0), a.0.max(b.0));
    let (zlo, zhi) = (a.1.min(b.1), a.1.max(b.1));
    if rho < rlo - r && (rlo - rho) > r + (rhi - rlo) || rho > rhi + r || x.z < zlo - r || x.z > zhi + r {
        return None;
    }
    let (dr, dz) = (b.0 - a.0, b.1 - a.1);
    let len2 = dr * dr + dz * dz;
    let t = (((rho - a.0) * dr + (x.z - a.1) * dz) / len2).clamp(0.0, 1.0);
    let (cr, cz) = (a.0 + t * dr, a.1 + t * dz);
    let dir = if rho > 1e-300 { V3::new(x.x / rho, x.y / rho, 0.0) } else { V3::x() };
    let cp = V3::new(cr * dir.x, cr * dir.y, cz);
    let edge = t <= 0.0 || t >= 1.0;
    let feature = if t <= 0.0 {
        1
    } else if t >= 1.0 {
        2
    } else {
        0
    };
    point_hit(x, r, &cp, feature, edge)
}

/// The contact of a sphere with a single closest surface point, if it touches.
#[inline]
fn point_hit(x: &V3, r: f64, cp: &V3, feature: u8, edge: bool) -> Option<WallHit> {
    let d = cp - x;
    let dist = d.norm();
    (dist < r && dist > 1e-300).then(|| WallHit { feature, distance_m: dist, normal: d / dist, edge })
}

fn any_perpendicular(n: &V3) -> V3 {
    let a = if n.x.abs() < 0.9 { V3::x() } else { V3::y() };
    (a - a.dot(n) * n).normalize()
}

/// Cosine above which a rim contact is taken as the same touch as a face contact (25°).
pub const SEAM_COS: f64 = 0.906;

/// Removes rim contacts that duplicate a face contact of another wall at a seam (for instance
/// where a cylinder meets a cone): a sphere touching the face near the seam also finds the
/// other wall's rim at almost the same normal, and must not be pushed twice.
pub fn drop_seam_duplicates(hits: &mut Vec<(u16, WallHit)>) {
    if hits.len() < 2 || !hits.iter().any(|h| h.1.edge) {
        return;
    }
    let faces: Vec<(u16, V3)> = hits.iter().filter(|h| !h.1.edge).map(|h| (h.0, h.1.normal)).collect();
    hits.retain(|(w, h)| !h.edge || !faces.iter().any(|(fw, n)| fw != w && n.dot(&h.normal) > SEAM_COS));
}

#[cfg(test)]
mod tests {
    use super::*;

    fn hits(w: &Wall, x: V3, r: f64) -> Vec<WallHit> {
        let mut v = vec![];
        w.contacts(&x, r, &mut v);
        v
    }

    #[test]
    fn cylinder_face_and_rim() {
        let w = Wall::Cylinder { radius: 1.0, z_min: 0.0, z_max: 1.0 };
        let h = hits(&w, V3::new(0.95, 0.0, 0.5), 0.1);
        assert_eq!(h.len(), 1);
        assert!((h[0].distance_m - 0.05).abs() < 1e-12 && !h[0].edge);
        assert!((h[0].normal - V3::x()).norm() < 1e-12);
        let h = hits(&w, V3::new(0.95, 0.0, 1.05), 0.1);
        assert!(h[0].edge && (h[0].distance_m - (0.05f64 * 2.0f64.sqrt())).abs() < 1e-12);
        assert!(hits(&w, V3::new(0.5, 0.0, 0.5), 0.1).is_empty());
    }

    #[test]
    fn cone_normal_is_perpendicular_to_the_side() {
        // 45° cone: r = z.
        let w = Wall::Cone { z_bottom: 0.0, r_bottom: 0.0, z_top: 1.0, r_top: 1.0 };
        let x = V3::new(0.45, 0.0, 0.55);
        let h = hits(&w, x, 0.1);
        assert_eq!(h.len(), 1);
        let expect = V3::new(1.0, 0.0, -1.0).normalize();
        assert!((h[0].normal - expect).norm() < 1e-12);
        assert!((h[0].distance_m - 0.1 / 2.0f64.sqrt()).abs() < 1e-12);
    }

    #[test]
    fn disk_with_hole_has_face_and_hole_rim() {
        let w = Wall::Disk { center: V3::zeros(), normal: V3::z(), radius: 1.0, hole_radius: 0.2 };
        assert!(!hits(&w, V3::new(0.5, 0.0, 0.05), 0.1)[0].edge);
        let h = hits(&w, V3::new(0.15, 0.0, 0.0), 0.1);
        assert!(h[0].edge && (h[0].distance_m - 0.05).abs() < 1e-12);
        assert!(hits(&w, V3::new(0.0, 0.0, 0.0), 0.1).is_empty());
    }

    #[test]
    fn seams_count_once() {
        // A gate disk of radius 0.5 closing the hole of an annulus: a sphere resting on the gate
        // next to the seam (overlap 1% of r) also reaches the annulus's hole rim.
        let gate = Wall::Disk { center: V3::zeros(), normal: V3::z(), radius: 0.5, hole_radius: 0.0 };
        let floor = Wall::Disk { center: V3::zeros(), normal: V3::z(), radius: 2.0, hole_radius: 0.5 };
        let x = V3::new(0.49, 0.0, 0.099);
        let mut all = vec![];
        for (i, w) in [gate, floor].iter().enumerate() {
            let mut v = vec![];
            w.contacts(&x, 0.1, &mut v);
            all.extend(v.into_iter().map(|h| (i as u16, h)));
        }
        assert_eq!(all.len(), 2, "{all:?}");
        drop_seam_duplicates(&mut all);
        assert_eq!(all.len(), 1);
        assert_eq!(all[0].0, 0);
        // Cylinder over a cone is a concave corner: a sphere in the corner truly overlaps both
        // faces, and both face contacts stay.
        let cyl = Wall::Cylinder { radius: 1.0, z_min: 1.0, z_max: 2.0 };
        let cone = Wall::Cone { z_bottom: 0.0, r_bottom: 0.5, z_top: 1.0, r_top: 1.0 };
        let x = V3::new(0.901, 0.0, 1.005);
        let mut all = vec![];
        for (i, w) in [cyl, cone].iter().enumerate() {
            let mut v = vec![];
            w.contacts(&x, 0.1, &mut v);
            all.extend(v.into_iter().map(|h| (i as u16, h)));
        }
        drop_seam_duplicates(&mut all);
        assert_eq!(all.len(), 2, "{all:?}");
        assert!(all.iter().all(|h| !h.1.edge));
    }
}
