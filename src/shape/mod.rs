//! Particle shapes: convex hulls read from `shapes/*.ron`, checked, with their volume and
//! equivalent-volume diameter.
//!
//! A shape file holds the vertices of a convex polyhedron normalised to unit equivalent-volume
//! diameter (a sphere of diameter 1 has the same volume), so that a class's `diameter` scales
//! it and its mass is ρ π d³/6 whatever the shape. The hull is recomputed with parry.

pub mod convex;
pub mod gen;
pub mod lever;

use crate::math::{v3, V3};
use parry3d_f64::math::Vector;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The contents of a shape file.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, rename = "Shape")]
pub struct ShapeFile {
    /// Shape name.
    pub name: String,
    /// Vertices of the convex polyhedron, in units of the equivalent-volume diameter.
    pub vertices: Vec<[f64; 3]>,
    /// How the vertices were made (generator, parameters, seed).
    #[serde(default)]
    pub provenance: String,
}

/// A checked convex hull.
#[derive(Debug, Clone, PartialEq)]
pub struct Hull {
    /// Shape name.
    pub name: String,
    /// Hull vertices, in units of the equivalent-volume diameter.
    pub vertices: Vec<V3>,
    /// Triangles of the hull surface, outward-oriented.
    pub triangles: Vec<[u32; 3]>,
    /// Volume in units of the equivalent-volume diameter cubed (π/6 when normalised).
    pub volume: f64,
}

impl Hull {
    /// Equivalent-volume diameter of the hull as stored (1 when normalised), dimensionless.
    pub fn equivalent_diameter(&self) -> f64 {
        (6.0 * self.volume / std::f64::consts::PI).cbrt()
    }

    /// Centre of volume (the centre of mass at uniform density), in the file's units.
    pub fn centroid(&self) -> V3 {
        // Each tetrahedron's centroid is (0 + a + b + c) / 4, weighted by its signed volume.
        let mut c = V3::zeros();
        let mut vol = 0.0;
        for (w, [a, b, d]) in tetrahedra(&self.vertices, &self.triangles) {
            vol += w;
            c += w * (a + b + d) / 4.0;
        }
        c / vol
    }

    /// Largest distance from the centroid to a vertex, in the file's units (the bounding radius).
    pub fn circumradius(&self) -> f64 {
        let c = self.centroid();
        self.vertices.iter().map(|p| (p - c).norm()).fold(0.0, f64::max)
    }
}

/// The shapes shipped in `shapes/`, by name, their files embedded so that `verify`, `bench` and
/// `compare` run from any folder.
pub const SHIPPED: [(&str, &str); 5] = [
    ("coke-a", include_str!("../../shapes/coke-a.ron")),
    ("coke-b", include_str!("../../shapes/coke-b.ron")),
    ("coke-c", include_str!("../../shapes/coke-c.ron")),
    ("cube", include_str!("../../shapes/cube.ron")),
    ("octahedron", include_str!("../../shapes/octahedron.ron")),
];

/// A shipped shape's checked hull, or `None` for a name not in [`SHIPPED`].
pub fn shipped(name: &str) -> Option<std::sync::Arc<Hull>> {
    let text = SHIPPED.iter().find(|(n, _)| *n == name)?.1;
    let f: ShapeFile = crate::format::ron_options().from_str(text).expect("shipped shape parses");
    Some(std::sync::Arc::new(hull_from_points(&f.name, &f.vertices).expect("shipped shape is a solid")))
}

/// Why a shape file cannot be used.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum ShapeError {
    /// The file cannot be read. Fix: check the path (relative to the scene file).
    #[error("{path}: cannot read shape file: {reason}")]
    Unreadable {
        /// The file.
        path: PathBuf,
        /// The operating system's reason.
        reason: String,
    },
    /// The file is not a valid shape RON. Fix: follow `shapes/README.md`.
    #[error("{path}:{line}:{col}: not a shape file: {reason}")]
    Syntax {
        /// The file.
        path: PathBuf,
        /// Line, 1-based.
        line: usize,
        /// Column, 1-based.
        col: usize,
        /// What the parser said.
        reason: String,
    },
    /// The vertices do not make a solid. Fix: give at least 4 points not all in one plane.
    #[error("{path}: vertices: {source}")]
    Degenerate {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        #[source]
        source: HullError,
    },
}

/// Why a point set is not a usable convex polyhedron; each message says what to change.
#[derive(Debug, Clone, thiserror::Error, PartialEq)]
pub enum HullError {
    /// Fewer than 4 points.
    #[error("{0} points given; a polyhedron needs at least 4")]
    TooFew(usize),
    /// A coordinate is NaN or infinite.
    #[error("point {0:?} is not finite")]
    NotFinite([f64; 3]),
    /// Two points coincide.
    #[error("points {0} and {1} are the same ({2:?}); remove duplicates")]
    Duplicate(usize, usize, [f64; 3]),
    /// parry found no hull (its reason, as it gives it).
    #[error("convex hull failed ({0}); are the points coplanar?")]
    HullFailed(String),
    /// The hull has (nearly) no volume.
    #[error("hull volume {volume:.3e} is near zero for an extent of {extent:.3e}: the points are (nearly) coplanar")]
    Flat {
        /// Hull volume, in the points' units cubed.
        volume: f64,
        /// Largest extent of the points, in their units.
        extent: f64,
    },
    /// Points lie inside the hull of the others (the indices, all of them).
    #[error("not convex: point(s) {} lie inside the hull of the others (particles are convex hulls, so the shape would silently lose its concavities); remove them, or make a coke-like shape with `hopper-dem shapes gen`", listed(.0))]
    NotConvex(Vec<usize>),
}

/// The first 8 indices, and how many more.
fn listed(inside: &[usize]) -> String {
    let list: Vec<String> = inside.iter().take(8).map(|i| i.to_string()).collect();
    let more = if inside.len() > 8 { format!(" and {} more", inside.len() - 8) } else { String::new() };
    format!("{}{more}", list.join(", "))
}

/// Reads and checks a hull file.
pub fn load_hull(path: &Path) -> Result<Hull, ShapeError> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| ShapeError::Unreadable { path: path.to_path_buf(), reason: e.to_string() })?;
    let file: ShapeFile = crate::format::ron_options().from_str(&text).map_err(|e| ShapeError::Syntax {
        path: path.to_path_buf(),
        line: e.position.line,
        col: e.position.col,
        reason: e.code.to_string(),
    })?;
    hull_from_points(&file.name, &file.vertices)
        .map_err(|source| ShapeError::Degenerate { path: path.to_path_buf(), source })
}

/// Builds a checked hull from the vertices of a convex polyhedron; the error says what is
/// degenerate or which points are not on the hull (a concave shape).
pub fn hull_from_points(name: &str, points: &[[f64; 3]]) -> Result<Hull, HullError> {
    let h = hull_of_cloud(name, points)?;
    let inside = interior_points(points, &h.vertices, &h.triangles, 1e-6 * bounding_extent(points));
    if !inside.is_empty() {
        return Err(HullError::NotConvex(inside));
    }
    Ok(h)
}

/// The convex hull of a point cloud (interior points are dropped); the error says what is
/// degenerate.
pub fn hull_of_cloud(name: &str, points: &[[f64; 3]]) -> Result<Hull, HullError> {
    if points.len() < 4 {
        return Err(HullError::TooFew(points.len()));
    }
    if let Some(p) = points.iter().find(|p| p.iter().any(|c| !c.is_finite())) {
        return Err(HullError::NotFinite(*p));
    }
    for (i, a) in points.iter().enumerate() {
        for (j, b) in points.iter().enumerate().skip(i + 1) {
            if a == b {
                return Err(HullError::Duplicate(i, j, *a));
            }
        }
    }
    let pts: Vec<Vector> = points.iter().map(|p| Vector::new(p[0], p[1], p[2])).collect();
    let (verts, tris) =
        parry3d_f64::transformation::try_convex_hull(&pts).map_err(|e| HullError::HullFailed(format!("{e:?}")))?;
    let vertices: Vec<V3> = verts.iter().map(|v| V3::new(v.x, v.y, v.z)).collect();
    let volume = signed_volume(&vertices, &tris).abs();
    let extent = bounding_extent(points);
    if tris.len() < 4 || volume <= 1.0e-9 * extent.powi(3) {
        return Err(HullError::Flat { volume, extent });
    }
    Ok(Hull { name: name.to_string(), vertices, triangles: tris, volume })
}

/// Indices of the points deeper than `tol` inside the hull (outside no face's plane).
fn interior_points(points: &[[f64; 3]], v: &[V3], tris: &[[u32; 3]], tol: f64) -> Vec<usize> {
    let planes: Vec<(V3, V3)> = tris
        .iter()
        .filter_map(|t| {
            let (a, b, c) = (v[t[0] as usize], v[t[1] as usize], v[t[2] as usize]);
            let n = (b - a).cross(&(c - a));
            let len = n.dot(&n).sqrt();
            (len > 0.0).then(|| (a, n / len))
        })
        .collect();
    // Parry orients faces outwards, but the sign is taken from the centroid to be safe.
    let m = v.len() as f64;
    let centre = v.iter().fold(V3::zeros(), |acc, p| acc + p / m);
    (0..points.len())
        .filter(|&i| {
            planes.iter().all(|(a, n)| {
                let out = if (centre - a).dot(n) > 0.0 { -1.0 } else { 1.0 };
                out * (v3(points[i]) - a).dot(n) < -tol
            })
        })
        .collect()
}

/// Signed volume of the tetrahedron (origin, a, b, c) of each triangle, with its three corners.
fn tetrahedra<'a>(v: &'a [V3], tris: &'a [[u32; 3]]) -> impl Iterator<Item = (f64, [V3; 3])> + 'a {
    tris.iter().map(move |t| {
        let (a, b, c) = (v[t[0] as usize], v[t[1] as usize], v[t[2] as usize]);
        (a.dot(&b.cross(&c)) / 6.0, [a, b, c])
    })
}

fn signed_volume(v: &[V3], tris: &[[u32; 3]]) -> f64 {
    tetrahedra(v, tris).map(|(w, _)| w).sum()
}

fn bounding_extent(points: &[[f64; 3]]) -> f64 {
    (0..3)
        .map(|k| {
            let lo = points.iter().map(|p| p[k]).fold(f64::INFINITY, f64::min);
            let hi = points.iter().map(|p| p[k]).fold(f64::NEG_INFINITY, f64::max);
            hi - lo
        })
        .fold(0.0, f64::max)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unit_cube_has_unit_volume() {
        let mut pts = vec![];
        for x in [0.0, 1.0] {
            for y in [0.0, 1.0] {
                for z in [0.0, 1.0] {
                    pts.push([x, y, z]);
                }
            }
        }
        let h = hull_from_points("cube", &pts).unwrap();
        assert!((h.volume - 1.0).abs() < 1e-12);
    }

    #[test]
    fn degenerate_inputs_are_refused_with_a_reason() {
        let flat = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [1.0, 1.0, 0.0]];
        assert!(hull_from_points("flat", &flat).is_err());
        let three = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]];
        assert_eq!(hull_from_points("three", &three), Err(HullError::TooFew(3)));
        let dup = [[0.0; 3], [0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
        assert_eq!(hull_from_points("dup", &dup), Err(HullError::Duplicate(0, 1, [0.0; 3])));
        // A tetrahedron with a fifth point inside it: the hull would drop it.
        let dent = [[0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.1, 0.1, 0.1]];
        let e = hull_from_points("dent", &dent).unwrap_err();
        assert_eq!(e, HullError::NotConvex(vec![4]));
        assert!(e.to_string().contains("not convex: point(s) 4 lie inside"), "{e}");
        // A point on a face is on the surface, not inside: accepted.
        let on_face = [[0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.2, 0.2, 0.0]];
        assert!(hull_from_points("on-face", &on_face).is_ok());
    }

    #[test]
    fn every_shipped_shape_loads_under_its_own_name() {
        for (name, _) in SHIPPED {
            let h = shipped(name).unwrap();
            assert_eq!(h.name, name);
            assert!((h.equivalent_diameter() - 1.0).abs() < 1e-6, "{name}: {}", h.equivalent_diameter());
        }
        assert!(shipped("coke-z").is_none());
    }
}
