//! A convex polyhedron as face planes and face outlines, for the one query a ball's contact
//! with a hull needs: the closest point of the hull's surface to the ball's centre.
//!
//! The query is exact (round-off aside) and needs no iteration: a point inside is nearest the
//! face plane it is least far below; a point outside is nearest a face it lies above (the
//! closest point q of a convex solid to a point c has c − q in the normal cone at q, a
//! non-negative sum of the normals of the faces through q, and |c − q|² = Σ λ_f (n_f·c − o_f)
//! then needs one of those faces to have c above its plane), either inside that face's outline
//! or on one of its edges. So only the faces c lies above are searched, and a point farther
//! above some face plane than the reach asked for is refused at that plane. The face tried
//! first is the one facing c's direction from the origin (looked up in a cube map): its plane
//! alone refuses most points out of reach, and a point above it whose foot on its plane falls
//! within its outline is answered by it alone (no point of the solid, which lies below that
//! plane, can be nearer).

use crate::math::V3;
use parry3d_f64::shape::ConvexPolyhedron;

/// One face: its outward unit normal, its plane's offset and its outline.
#[derive(Debug, Clone, PartialEq)]
struct Face {
    /// Outward unit normal.
    normal: V3,
    /// Offset of the face plane along the normal, m (n·x = offset on the plane).
    offset_m: f64,
    /// Vertex indices of the outline, counter-clockwise seen from outside.
    outline: Vec<u32>,
}

/// A convex polyhedron in its body frame, m.
#[derive(Debug, Clone, PartialEq)]
pub struct ConvexSolid {
    vertices: Vec<V3>,
    faces: Vec<Face>,
    /// For each cell of a cube map of directions ([`cube_cell`]), the face whose normal is
    /// nearest the cell's central direction.
    facing: Vec<u16>,
    /// Largest distance of a vertex from the frame's origin, m.
    pub bounding_radius_m: f64,
}

/// Cells along each edge of a cube map's face.
const CUBE: usize = 8;

/// The cell of the cube map that direction `u` falls in: the face of the cube its largest
/// component points through, and the cell of that face the other two components give.
fn cube_cell(u: &V3) -> usize {
    let a = u.iamax();
    let m = u[a].abs();
    if m <= 0.0 || !m.is_finite() {
        return 0;
    }
    let side = 2 * a + usize::from(u[a] < 0.0);
    let cell = |k: usize| (((u[(a + k) % 3] / m + 1.0) * 0.5 * CUBE as f64) as usize).min(CUBE - 1);
    (side * CUBE + cell(1)) * CUBE + cell(2)
}

/// The central direction of cube-map cell `c`.
fn cube_direction(c: usize) -> V3 {
    let (side, s, t) = (c / (CUBE * CUBE), (c / CUBE) % CUBE, c % CUBE);
    let (a, sign) = (side / 2, if side % 2 == 0 { 1.0 } else { -1.0 });
    let at = |k: usize| (k as f64 + 0.5) / CUBE as f64 * 2.0 - 1.0;
    let mut u = V3::zeros();
    u[a] = sign;
    u[(a + 1) % 3] = at(s);
    u[(a + 2) % 3] = at(t);
    u
}

/// The surface point nearest a query point, with the signed distance to it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Closest {
    /// Distance from the surface to the query point, m: negative inside the solid.
    pub distance_m: f64,
    /// Unit direction from the surface point to the query point (the outward face normal
    /// for a point inside or on a face).
    pub normal: V3,
    /// The surface point, body frame, m.
    pub point: V3,
}

impl ConvexSolid {
    /// The solid of a parry polyhedron (its vertices in the body frame, m).
    pub fn from_parry(p: &ConvexPolyhedron) -> ConvexSolid {
        let vertices: Vec<V3> = p.points().iter().map(|v| V3::new(v.x, v.y, v.z)).collect();
        let adj = p.vertices_adj_to_face();
        let faces: Vec<Face> = p
            .faces()
            .iter()
            .map(|f| {
                let first = f.first_vertex_or_edge as usize;
                let outline = adj[first..first + f.num_vertices_or_edges as usize].to_vec();
                let normal = V3::new(f.normal.x, f.normal.y, f.normal.z);
                // The outermost vertex of the face sets the plane: parry merges triangles whose
                // normals agree within its tolerance, so a face's vertices may sit a round-off
                // apart across its plane, and the solid must lie below every plane.
                let offset_m =
                    outline.iter().map(|&k| normal.dot(&vertices[k as usize])).fold(f64::NEG_INFINITY, f64::max);
                Face { normal, offset_m, outline }
            })
            .collect();
        let bounding_radius_m = vertices.iter().map(|v| v.norm()).fold(0.0, f64::max);
        let facing = (0..6 * CUBE * CUBE)
            .map(|c| {
                let u = cube_direction(c);
                let best =
                    (0..faces.len()).max_by(|&a, &b| faces[a].normal.dot(&u).total_cmp(&faces[b].normal.dot(&u)));
                best.unwrap_or(0) as u16
            })
            .collect();
        ConvexSolid { vertices, faces, facing, bounding_radius_m }
    }

    /// Number of faces.
    pub fn face_count(&self) -> usize {
        self.faces.len()
    }

    /// The surface point nearest `c` (body frame, m), if `c` is less than `reach_m` above the
    /// surface; `None` otherwise.
    pub fn closest(&self, c: &V3, reach_m: f64) -> Option<Closest> {
        if let Some(f) = self.facing.get(cube_cell(c)).and_then(|&k| self.faces.get(k as usize)) {
            let d = f.normal.dot(c) - f.offset_m;
            if d >= reach_m {
                return None;
            }
            // Above the face and over its outline: the solid lies below the face's plane, so no
            // point of it is nearer than d, and the foot of the perpendicular is one at d.
            let on_plane = c - f.normal * d;
            if d > 0.0 && self.within(f, &on_plane) {
                return Some(Closest { distance_m: d, normal: f.normal, point: on_plane });
            }
        }
        let (mut top, mut top_k) = (f64::NEG_INFINITY, 0);
        for (k, f) in self.faces.iter().enumerate() {
            let d = f.normal.dot(c) - f.offset_m;
            if d >= reach_m {
                return None;
            }
            if d > top {
                (top, top_k) = (d, k);
            }
        }
        let f = self.faces.get(top_k)?;
        if top <= 0.0 {
            return Some(Closest { distance_m: top, normal: f.normal, point: c - f.normal * top });
        }
        // Outside: inside the outline of a face it lies above (most often the one it is
        // farthest above, tried first), or on an edge of one.
        let on_top = c - f.normal * top;
        if self.within(f, &on_top) {
            return Some(Closest { distance_m: top, normal: f.normal, point: on_top });
        }
        let mut best: Option<(f64, V3)> = None;
        for (k, f) in self.faces.iter().enumerate() {
            let d = f.normal.dot(c) - f.offset_m;
            if d <= 0.0 {
                continue;
            }
            let on_plane = c - f.normal * d;
            // The top face's outline was tested above; its edges are still candidates.
            if k != top_k && self.within(f, &on_plane) {
                return Some(Closest { distance_m: d, normal: f.normal, point: on_plane });
            }
            for (a, b) in self.edges(f) {
                let q = closest_on_segment(c, a, b);
                let d2 = (c - q).norm_squared();
                if best.is_none_or(|(b2, _)| d2 < b2) {
                    best = Some((d2, q));
                }
            }
        }
        let (d2, q) = best?;
        let distance_m = d2.sqrt();
        if distance_m >= reach_m || distance_m <= 0.0 {
            return None;
        }
        Some(Closest { distance_m, normal: (c - q) / distance_m, point: q })
    }

    /// The outline's edges of face `f`, as vertex pairs.
    fn edges<'a>(&'a self, f: &'a Face) -> impl Iterator<Item = (&'a V3, &'a V3)> + 'a {
        let n = f.outline.len();
        (0..n).map(move |i| (&self.vertices[f.outline[i] as usize], &self.vertices[f.outline[(i + 1) % n] as usize]))
    }

    /// Whether `p` (on the plane of `f`) lies within the face's outline.
    fn within(&self, f: &Face, p: &V3) -> bool {
        self.edges(f).all(|(a, b)| (b - a).cross(&(p - a)).dot(&f.normal) >= 0.0)
    }
}

/// The point of segment a-b nearest c.
fn closest_on_segment(c: &V3, a: &V3, b: &V3) -> V3 {
    let ab = b - a;
    let len2 = ab.norm_squared();
    if len2 <= 0.0 {
        return *a;
    }
    let t = ((c - a).dot(&ab) / len2).clamp(0.0, 1.0);
    a + ab * t
}

/// Shipped shape `name` as a parry hull about its centroid, at the library's unit size (for
/// tests).
#[cfg(test)]
pub(crate) fn shipped_hull(name: &str) -> ConvexPolyhedron {
    let h = crate::shape::shipped(name).expect("a shipped shape");
    let com = h.centroid();
    let pts: Vec<parry3d_f64::math::Vector> =
        h.vertices.iter().map(|v| parry3d_f64::math::Vector::new(v.x - com.x, v.y - com.y, v.z - com.z)).collect();
    ConvexPolyhedron::from_convex_hull(&pts).expect("a shipped shape's hull")
}

#[cfg(test)]
mod tests {
    use super::*;
    use parry3d_f64::math::Vector;
    use parry3d_f64::query::PointQuery;
    use rand::{Rng, SeedableRng};

    fn coke_a() -> (ConvexPolyhedron, ConvexSolid) {
        let p = shipped_hull("coke-a");
        let s = ConvexSolid::from_parry(&p);
        (p, s)
    }

    /// Points all around coke-a, inside and out, within and beyond reach: the distance agrees
    /// with parry's projection (GJK) to 1e-9 of the hull's size (GJK stops at a relative
    /// tolerance near 1e-10; the planes and edges here are exact up to round-off), the point
    /// is on the surface at that distance along the normal, and a refused point is at least
    /// the reach away.
    #[test]
    fn the_closest_point_is_parrys_projection() {
        let (p, s) = coke_a();
        assert!(s.face_count() >= 4);
        let mut rng = rand_pcg::Pcg64::seed_from_u64(3);
        let (mut inside, mut on_edges, mut refused) = (0, 0, 0);
        let reach = 0.3;
        for _ in 0..20_000 {
            let c = V3::new(rng.random::<f64>() - 0.5, rng.random::<f64>() - 0.5, rng.random::<f64>() - 0.5) * 1.8;
            let proj = p.project_local_point(Vector::new(c.x, c.y, c.z), false);
            let q = V3::new(proj.point.x, proj.point.y, proj.point.z);
            let expected = if proj.is_inside { -(c - q).norm() } else { (c - q).norm() };
            match s.closest(&c, reach) {
                Some(k) => {
                    assert!((k.distance_m - expected).abs() < 1e-9, "{c:?}: {} against {expected}", k.distance_m);
                    assert!((k.point + k.normal * k.distance_m - c).norm() < 1e-12);
                    assert!((k.normal.norm() - 1.0).abs() < 1e-12);
                    inside += (k.distance_m < 0.0) as u32;
                    let on_face = s.faces.iter().any(|f| (f.normal - k.normal).norm() < 1e-12);
                    on_edges += (!on_face) as u32;
                }
                None => {
                    assert!(expected >= reach - 1e-9, "{c:?} refused at {expected}");
                    refused += 1;
                }
            }
        }
        // Every kind of answer was seen many times.
        assert!(inside > 1000 && on_edges > 1000 && refused > 1000, "{inside} {on_edges} {refused}");
    }

    /// The distance is continuous across the surface and across the edges' and vertices'
    /// regions: along a line through the solid, no step of 1e-4 changes it by more than 1e-4
    /// (it is 1-Lipschitz).
    #[test]
    fn the_distance_is_continuous_along_a_line() {
        let (_, s) = coke_a();
        let mut rng = rand_pcg::Pcg64::seed_from_u64(5);
        for _ in 0..50 {
            let a = V3::new(rng.random::<f64>() - 0.5, rng.random::<f64>() - 0.5, rng.random::<f64>() - 0.5) * 2.0;
            let dir =
                (V3::new(rng.random::<f64>(), rng.random::<f64>(), rng.random::<f64>()) - V3::repeat(0.5)).normalize();
            let mut last: Option<f64> = None;
            for k in 0..20_000 {
                let c = a + dir * (k as f64 * 1e-4);
                let d = s.closest(&c, 10.0).expect("within reach").distance_m;
                if let Some(l) = last {
                    assert!((d - l).abs() <= 1e-4 * (1.0 + 1e-9), "jump {l} -> {d} at {c:?}");
                }
                last = Some(d);
            }
        }
    }

    /// Every direction falls in a cell whose central direction is within the cell's size of
    /// it, and each cell's face is the face best aligned with that centre.
    #[test]
    fn the_cube_map_covers_every_direction() {
        let (_, s) = coke_a();
        let mut rng = rand_pcg::Pcg64::seed_from_u64(9);
        for _ in 0..10_000 {
            let u = V3::new(rng.random::<f64>() - 0.5, rng.random::<f64>() - 0.5, rng.random::<f64>() - 0.5);
            let c = cube_cell(&u);
            let centre = cube_direction(c);
            // Both scaled to the cube's surface: within half a cell (2 / CUBE wide) per axis.
            let on_cube = u / u.amax();
            assert!((on_cube - centre).amax() <= 1.0 / CUBE as f64 + 1e-12, "{u:?} in cell {c}");
        }
        for c in 0..6 * CUBE * CUBE {
            let u = cube_direction(c);
            assert_eq!(cube_cell(&u), c);
            let k = s.facing[c] as usize;
            assert!(s.faces.iter().all(|f| f.normal.dot(&u) <= s.faces[k].normal.dot(&u)));
        }
    }
}
