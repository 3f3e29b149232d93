//! Triangle-mesh walls read from STL (binary or ASCII, via `stl_io`), scaled and offset; a
//! uniform grid of triangles for lookup; and the contact of a sphere with the mesh's faces,
//! edges and vertices, each touching feature counted once.
//!
//! Counting once: the candidate contacts (closest point on each triangle within the radius)
//! are taken nearest first, and one is dropped when its closest point lies on a triangle
//! already in contact. So a sphere on a flat patch of several triangles, or on the shared edge
//! or vertex of a ridge, gets one contact, while one in a concave corner (two faces, each
//! touched inside) gets both.

use crate::math::V3;
use std::path::Path;

/// A mesh wall: triangles (m) and a grid that lists, per cell, the triangles within reach.
#[derive(Clone)]
pub struct MeshData {
    /// Triangles, m.
    pub tris: Vec<[V3; 3]>,
    /// Unit normal and offset (n . x) of each triangle's plane, for a cheap rejection.
    planes: Vec<(V3, f64)>,
    /// Lower corner of the grid, m.
    lo: V3,
    /// Cell side, m.
    cell_m: f64,
    dims: [usize; 3],
    /// `start[c]..start[c + 1]` index `items` for cell c.
    start: Vec<u32>,
    items: Vec<u32>,
    /// Where it was read from, for messages and equality.
    pub source: String,
}

impl std::fmt::Debug for MeshData {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "MeshData({} triangles from {})", self.tris.len(), self.source)
    }
}

impl PartialEq for MeshData {
    fn eq(&self, o: &MeshData) -> bool {
        self.source == o.source && self.tris == o.tris
    }
}

/// Why a mesh wall cannot be read or written. Messages leave out the path where the caller
/// names it (a scene's `walls[i].file`).
#[derive(Debug, thiserror::Error)]
pub enum MeshError {
    /// The file cannot be opened. Fix: check the path (relative to the scene file).
    #[error("cannot read: {0}")]
    Unreadable(#[source] std::io::Error),
    /// The bytes are not STL. Fix: export binary or ASCII STL.
    #[error("not a readable STL file (binary or ASCII): {0}")]
    NotStl(#[source] std::io::Error),
    /// A vertex is NaN or infinite (after scale and offset). Fix: repair the mesh.
    #[error("a vertex is not finite")]
    NotFinite,
    /// Every triangle has zero area. Fix: export the surface, not an empty or collapsed mesh.
    #[error("no triangle with an area")]
    NoArea,
    /// The file cannot be written.
    #[error("{}: cannot write: {source}", path.display())]
    Write {
        /// The file.
        path: std::path::PathBuf,
        /// The cause.
        #[source]
        source: std::io::Error,
    },
}

/// Reads an STL file, scales it, then offsets it (m); `reach_m` is the largest particle
/// radius the lookup must serve (a larger one would miss triangles).
pub fn load_stl(path: &Path, scale: f64, offset: [f64; 3], reach_m: f64) -> Result<MeshData, MeshError> {
    let mut f = std::fs::File::open(path).map_err(MeshError::Unreadable)?;
    let m = stl_io::read_stl(&mut f).map_err(MeshError::NotStl)?;
    let off = V3::new(offset[0], offset[1], offset[2]);
    let v: Vec<V3> = m.vertices.iter().map(|p| V3::new(p[0] as f64, p[1] as f64, p[2] as f64) * scale + off).collect();
    let mut tris = Vec::with_capacity(m.faces.len());
    for face in &m.faces {
        let t = face.vertices.map(|i| v[i]);
        if t.iter().any(|p| !p.iter().all(|c| c.is_finite())) {
            return Err(MeshError::NotFinite);
        }
        // Degenerate (zero-area) triangles carry no surface: left out.
        if (t[1] - t[0]).cross(&(t[2] - t[0])).norm() > 0.0 {
            tris.push(t);
        }
    }
    if tris.is_empty() {
        return Err(MeshError::NoArea);
    }
    Ok(MeshData::new(tris, reach_m, path.display().to_string()))
}

impl MeshData {
    /// Builds the grid: cells of side 2 `reach_m` (at least 1/64 of the mesh's extent), each
    /// listing the triangles whose box, widened by `reach_m`, overlaps it.
    pub fn new(tris: Vec<[V3; 3]>, reach_m: f64, source: String) -> MeshData {
        let (mut lo, mut hi) = (V3::repeat(f64::INFINITY), V3::repeat(f64::NEG_INFINITY));
        for p in tris.iter().flatten() {
            lo = lo.inf(p);
            hi = hi.sup(p);
        }
        let reach = reach_m.max(1e-9);
        lo -= V3::repeat(reach);
        hi += V3::repeat(reach);
        let extent = (hi - lo).max();
        let cell_m = (2.0 * reach).max(extent / 64.0);
        let dims = [0, 1, 2].map(|k| (((hi[k] - lo[k]) / cell_m).ceil() as usize).max(1));
        let n_cells = dims[0] * dims[1] * dims[2];
        let mut lists: Vec<Vec<u32>> = vec![vec![]; n_cells];
        for (ti, t) in tris.iter().enumerate() {
            let (mut a, mut b) = (t[0], t[0]);
            for p in &t[1..] {
                a = a.inf(p);
                b = b.sup(p);
            }
            let c0 = [0, 1, 2].map(|k| (((a[k] - reach - lo[k]) / cell_m).floor().max(0.0) as usize).min(dims[k] - 1));
            let c1 = [0, 1, 2].map(|k| (((b[k] + reach - lo[k]) / cell_m).floor().max(0.0) as usize).min(dims[k] - 1));
            for i in c0[0]..=c1[0] {
                for j in c0[1]..=c1[1] {
                    for k in c0[2]..=c1[2] {
                        lists[(k * dims[1] + j) * dims[0] + i].push(ti as u32);
                    }
                }
            }
        }
        let mut start = Vec::with_capacity(n_cells + 1);
        let mut items = vec![];
        start.push(0);
        for l in lists {
            items.extend(l);
            start.push(items.len() as u32);
        }
        let planes = tris
            .iter()
            .map(|t| {
                let n = (t[1] - t[0]).cross(&(t[2] - t[0])).normalize();
                (n, n.dot(&t[0]))
            })
            .collect();
        MeshData { tris, planes, lo, cell_m, dims, start, items, source }
    }

    /// Lower and upper corners of the triangles, m.
    pub fn bounds(&self) -> (V3, V3) {
        let (mut lo, mut hi) = (V3::repeat(f64::INFINITY), V3::repeat(f64::NEG_INFINITY));
        for p in self.tris.iter().flatten() {
            lo = lo.inf(p);
            hi = hi.sup(p);
        }
        (lo, hi)
    }

    /// Appends the contacts of a sphere (centre `x`, radius `r` no larger than the reach the
    /// grid was built for) with the mesh to `out`.
    pub fn contacts(&self, x: &V3, r: f64, out: &mut Vec<super::WallHit>) {
        let c = [0, 1, 2].map(|k| ((x[k] - self.lo[k]) / self.cell_m).floor());
        if (0..3).any(|k| c[k] < 0.0 || c[k] >= self.dims[k] as f64) {
            return;
        }
        let cell = (c[2] as usize * self.dims[1] + c[1] as usize) * self.dims[0] + c[0] as usize;
        let mut cand: Vec<(f64, u32, V3, bool)> = vec![];
        for &ti in &self.items[self.start[cell] as usize..self.start[cell + 1] as usize] {
            let (n, off) = self.planes[ti as usize];
            if (n.dot(x) - off).abs() >= r {
                continue;
            }
            let t = &self.tris[ti as usize];
            let (cp, on_face) = closest_on_triangle(x, t);
            let d2 = (x - cp).norm_squared();
            if d2 < r * r && d2 > 1e-300 {
                cand.push((d2, ti, cp, on_face));
            }
        }
        cand.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        let mut taken: Vec<u32> = vec![];
        for (d2, ti, cp, on_face) in cand {
            let tol = 1e-9 * r;
            if taken.iter().any(|&tj| (closest_on_triangle(&cp, &self.tris[tj as usize]).0 - cp).norm() < tol) {
                continue;
            }
            taken.push(ti);
            let dist = d2.sqrt();
            // History keys cycle over 7 features: a particle crossing triangles gets a fresh
            // tangential spring at each new one (the mesh's triangles are not a smooth surface).
            out.push(super::WallHit {
                feature: (ti % 7) as u8,
                distance_m: dist,
                normal: (cp - x) / dist,
                edge: !on_face,
            });
        }
    }
}

/// Closest point of triangle `t` to `p` (Ericson, Real-Time Collision Detection 5.1.5), and
/// whether it lies inside the face (not on an edge or a vertex).
pub fn closest_on_triangle(p: &V3, t: &[V3; 3]) -> (V3, bool) {
    let (a, b, c) = (t[0], t[1], t[2]);
    let (ab, ac, ap) = (b - a, c - a, p - a);
    let (d1, d2) = (ab.dot(&ap), ac.dot(&ap));
    if d1 <= 0.0 && d2 <= 0.0 {
        return (a, false);
    }
    let bp = p - b;
    let (d3, d4) = (ab.dot(&bp), ac.dot(&bp));
    if d3 >= 0.0 && d4 <= d3 {
        return (b, false);
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        return (a + ab * (d1 / (d1 - d3)), false);
    }
    let cp = p - c;
    let (d5, d6) = (ab.dot(&cp), ac.dot(&cp));
    if d6 >= 0.0 && d5 <= d6 {
        return (c, false);
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        return (a + ac * (d2 / (d2 - d6)), false);
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        return (b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6))), false);
    }
    let denom = 1.0 / (va + vb + vc);
    (a + ab * (vb * denom) + ac * (vc * denom), true)
}

/// Writes triangles as a binary STL file (f32, as the format stores them).
pub fn write_stl(path: &Path, tris: &[[V3; 3]]) -> Result<(), MeshError> {
    let mesh: Vec<stl_io::Triangle> = tris
        .iter()
        .map(|t| {
            let n = (t[1] - t[0]).cross(&(t[2] - t[0])).normalize();
            let v = |p: &V3| stl_io::Vertex::new([p.x as f32, p.y as f32, p.z as f32]);
            stl_io::Triangle {
                normal: stl_io::Normal::new([n.x as f32, n.y as f32, n.z as f32]),
                vertices: [v(&t[0]), v(&t[1]), v(&t[2])],
            }
        })
        .collect();
    let fail = |source| MeshError::Write { path: path.to_path_buf(), source };
    let mut f = std::fs::File::create(path).map_err(fail)?;
    stl_io::write_stl(&mut f, mesh.iter()).map_err(fail)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A unit square of two triangles in z = 0.
    fn square() -> MeshData {
        let (a, b, c, d) =
            (V3::new(0.0, 0.0, 0.0), V3::new(1.0, 0.0, 0.0), V3::new(1.0, 1.0, 0.0), V3::new(0.0, 1.0, 0.0));
        MeshData::new(vec![[a, b, c], [a, c, d]], 0.1, "square".into())
    }

    fn hits(m: &MeshData, x: V3, r: f64) -> Vec<super::super::WallHit> {
        let mut v = vec![];
        m.contacts(&x, r, &mut v);
        v
    }

    #[test]
    fn a_sphere_on_the_shared_edge_or_vertex_of_a_flat_patch_touches_once() {
        let m = square();
        // Over the diagonal (the shared edge), over a face, and over the shared corner (0, 0).
        for x in [V3::new(0.5, 0.5, 0.05), V3::new(0.7, 0.2, 0.05), V3::new(0.0, 0.0, 0.05)] {
            let h = hits(&m, x, 0.1);
            assert_eq!(h.len(), 1, "at {x:?}: {h:?}");
            assert!((h[0].distance_m - 0.05).abs() < 1e-12 && (h[0].normal - V3::new(0.0, 0.0, -1.0)).norm() < 1e-12);
        }
        // Near the edge of triangle 1 while over triangle 0: the edge point of 1 lies on 0.
        assert_eq!(hits(&m, V3::new(0.52, 0.5, 0.05), 0.1).len(), 1);
        assert!(hits(&m, V3::new(0.5, 0.5, 0.2), 0.1).is_empty());
    }

    #[test]
    fn a_sphere_in_a_concave_corner_touches_both_faces() {
        // Floor z = 0 and wall x = 0 meeting at a right angle.
        let (o, x1, y1, z1) = (V3::zeros(), V3::new(1.0, 0.0, 0.0), V3::new(0.0, 1.0, 0.0), V3::new(0.0, 0.0, 1.0));
        let m = MeshData::new(vec![[o, x1, y1], [o, y1, z1]], 0.1, "corner".into());
        let h = hits(&m, V3::new(0.05, 0.3, 0.05), 0.1);
        assert_eq!(h.len(), 2, "{h:?}");
    }

    #[test]
    fn closest_point_regions() {
        let t = [V3::new(0.0, 0.0, 0.0), V3::new(1.0, 0.0, 0.0), V3::new(0.0, 1.0, 0.0)];
        let (p, face) = closest_on_triangle(&V3::new(0.2, 0.2, 1.0), &t);
        assert!(face && (p - V3::new(0.2, 0.2, 0.0)).norm() < 1e-15);
        assert_eq!(closest_on_triangle(&V3::new(-1.0, -1.0, 0.0), &t), (t[0], false));
        let (p, face) = closest_on_triangle(&V3::new(1.0, 1.0, 0.0), &t);
        assert!(!face && (p - V3::new(0.5, 0.5, 0.0)).norm() < 1e-12);
    }

    #[test]
    fn stl_round_trip_with_scale_and_offset() {
        let dir = std::env::temp_dir().join(format!("hopper-dem-stl-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("sq.stl");
        write_stl(&p, &square().tris).unwrap();
        let m = load_stl(&p, 0.5, [0.0, 0.0, 1.0], 0.1).unwrap();
        assert_eq!(m.tris.len(), 2);
        let (lo, hi) = m.bounds();
        assert_eq!((lo, hi), (V3::new(0.0, 0.0, 1.0), V3::new(0.5, 0.5, 1.0)));
        std::fs::write(&p, b"solid broken\nfacet normal 0 0 1\n").unwrap();
        assert!(load_stl(&p, 1.0, [0.0; 3], 0.1).is_err());
        let _ = std::fs::remove_dir_all(dir);
    }
}
