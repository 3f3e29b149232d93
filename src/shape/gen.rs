//! Shape figures (`hopper-dem shapes info`) and the coke-like shape generator
//! (`hopper-dem shapes gen`).
//!
//! Figures of a hull normalised to unit equivalent-volume diameter d_v:
//! - sphericity Ψ = π^(1/3) (6V)^(2/3) / A (Wadell: the surface of the equal-volume sphere over the
//!   surface of the particle; 1 for a sphere, 0.806 for a cube);
//! - extents L ≥ I ≥ S along the principal axes of inertia, elongation I/L and flatness S/I
//!   (Zingg's ratios);
//! - principal moments of inertia over m d_v² (0.1 for a sphere), from parry's mass properties.
//!
//! The generator draws directions uniformly on the unit sphere from a PCG64 stream seeded by
//! `seed`, pulls each point inward by a uniform fraction of `roughness` (which makes the facets
//! irregular, as on crushed coke), stretches the cloud to the aspect ratios, and adds points one at
//! a time until the convex hull has exactly `vertices` vertices; the hull is then centred on its
//! centroid and scaled to unit equivalent-volume diameter.

use super::{hull_of_cloud, Hull, ShapeFile};
use crate::math::{arr, V3};
use parry3d_f64::math::Vector;
use parry3d_f64::shape::SharedShape;
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;
use serde::Serialize;

/// Figures of a hull.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct ShapeInfo {
    /// Shape name.
    pub name: String,
    /// Hull vertices.
    pub vertices: usize,
    /// Hull faces (triangles).
    pub triangles: usize,
    /// Volume, in file units cubed.
    pub volume: f64,
    /// Equivalent-volume diameter, file units.
    pub equivalent_diameter: f64,
    /// Surface area, file units squared.
    pub surface_area: f64,
    /// Wadell sphericity.
    pub sphericity: f64,
    /// Extents along the principal axes, longest first (L, I, S), file units.
    pub extents: [f64; 3],
    /// Elongation I/L.
    pub elongation: f64,
    /// Flatness S/I.
    pub flatness: f64,
    /// Principal moments of inertia over m d_v², ascending.
    pub inertia_over_m_d2: [f64; 3],
    /// Largest centroid-to-vertex distance over d_v (bounding-sphere radius).
    pub circumradius_over_d: f64,
    /// Lever factor κ = max m/m_eff of a vertex contact ([`super::lever`]), dimensionless.
    pub lever_factor: f64,
}

/// Computes the figures of a hull.
pub fn info(h: &Hull) -> ShapeInfo {
    let v = &h.vertices;
    let area: f64 = h
        .triangles
        .iter()
        .map(|t| {
            let (a, b, c) = (v[t[0] as usize], v[t[1] as usize], v[t[2] as usize]);
            0.5 * (b - a).cross(&(c - a)).norm()
        })
        .sum();
    let pi = std::f64::consts::PI;
    let sphericity = pi.cbrt() * (6.0 * h.volume).powf(2.0 / 3.0) / area;
    let d = h.equivalent_diameter();
    let pts: Vec<Vector> = v.iter().map(|p| Vector::new(p[0], p[1], p[2])).collect();
    let (mut inertia, mut extents) = ([0.0; 3], [0.0; 3]);
    if let Some(shape) = SharedShape::convex_hull(&pts) {
        let mp = shape.mass_properties(1.0);
        let pr = mp.principal_inertia();
        let m = mp.mass();
        inertia = [pr.x, pr.y, pr.z].map(|x| x / (m * d * d));
        // An isotropic body (cube, octahedron) has every frame principal: use the file's axes.
        let spread = (pr.max_element() - pr.min_element()) / pr.max_element();
        let frame =
            if spread < 1e-9 { parry3d_f64::math::Rotation::IDENTITY } else { mp.principal_inertia_local_frame };
        for k in 0..3 {
            let axis = frame * [Vector::X, Vector::Y, Vector::Z][k];
            let proj = pts.iter().map(|p| p.dot(axis));
            let (lo, hi) = proj.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), x| (lo.min(x), hi.max(x)));
            extents[k] = hi - lo;
        }
    }
    inertia.sort_by(f64::total_cmp);
    extents.sort_by(|a, b| b.total_cmp(a));
    ShapeInfo {
        name: h.name.clone(),
        vertices: v.len(),
        triangles: h.triangles.len(),
        volume: h.volume,
        equivalent_diameter: d,
        surface_area: area,
        sphericity,
        extents,
        elongation: extents[1] / extents[0],
        flatness: extents[2] / extents[1],
        inertia_over_m_d2: inertia,
        circumradius_over_d: h.circumradius() / d,
        lever_factor: super::lever::lever_factor(h),
    }
}

/// Parameters of a generated coke-like shape.
#[derive(Debug, Clone, PartialEq)]
pub struct GenParams {
    /// Shape name.
    pub name: String,
    /// Seed of the PCG64 stream.
    pub seed: u64,
    /// Hull vertices wanted (4 to 200).
    pub vertices: usize,
    /// Axis ratios of the point cloud before roughening: (1, I/L, S/L), each in (0, 1].
    pub aspect: [f64; 3],
    /// Largest inward pull of a point, as a fraction of its radius, in [0, 0.6].
    pub roughness: f64,
}

/// Why no shape was generated: a parameter out of range (named as `shapes gen` names it), or
/// a draw that did not reach the asked vertex count.
#[derive(Debug, Clone, thiserror::Error, PartialEq)]
pub enum GenError {
    /// `vertices` outside 4..=200.
    #[error("vertices: {0} is outside 4..=200")]
    Vertices(usize),
    /// An `aspect` ratio outside (0.05, 1].
    #[error("aspect: {0:?}: each ratio must be in (0.05, 1]")]
    Aspect([f64; 3]),
    /// `roughness` outside [0, 0.6].
    #[error("roughness: {0} is outside [0, 0.6]")]
    Roughness(f64),
    /// No draw made a solid.
    #[error("no solid hull from the points drawn")]
    NoSolid,
    /// The hull reached another vertex count.
    #[error("reached {reached} hull vertices, not {asked}; change the seed or the roughness")]
    Count {
        /// Vertices the hull has.
        reached: usize,
        /// Vertices asked for.
        asked: usize,
    },
}

/// Generates a coke-like shape; the error says which parameter is out of range.
pub fn generate(p: &GenParams) -> Result<ShapeFile, GenError> {
    if !(4..=200).contains(&p.vertices) {
        return Err(GenError::Vertices(p.vertices));
    }
    if p.aspect.iter().any(|a| !(a.is_finite() && *a > 0.05 && *a <= 1.0)) {
        return Err(GenError::Aspect(p.aspect));
    }
    if !(0.0..=0.6).contains(&p.roughness) {
        return Err(GenError::Roughness(p.roughness));
    }
    let mut rng = Pcg64::seed_from_u64(p.seed);
    let mut pts: Vec<[f64; 3]> = vec![];
    let mut best: Option<Hull> = None;
    for _ in 0..20 * p.vertices + 1000 {
        let z: f64 = rng.random_range(-1.0..1.0);
        let phi: f64 = rng.random_range(0.0..std::f64::consts::TAU);
        let s = (1.0 - z * z).sqrt();
        let r = 1.0 - p.roughness * rng.random::<f64>();
        pts.push([r * s * phi.cos() * p.aspect[0], r * s * phi.sin() * p.aspect[1], r * z * p.aspect[2]]);
        if pts.len() < 4 {
            continue;
        }
        let Ok(h) = hull_of_cloud(&p.name, &pts) else { continue };
        let n = h.vertices.len();
        best = Some(h);
        if n >= p.vertices {
            break;
        }
    }
    let h = best.ok_or(GenError::NoSolid)?;
    if h.vertices.len() != p.vertices {
        return Err(GenError::Count { reached: h.vertices.len(), asked: p.vertices });
    }
    let c = h.centroid();
    let k = 1.0 / h.equivalent_diameter();
    let vertices = h.vertices.iter().map(|v| arr(&((v - c) * k)).map(round12)).collect();
    Ok(ShapeFile {
        name: p.name.clone(),
        vertices,
        provenance: format!(
            "hopper-dem shapes gen --name {} --seed {} --vertices {} --aspect {}:{}:{} --roughness {}",
            p.name, p.seed, p.vertices, p.aspect[0], p.aspect[1], p.aspect[2], p.roughness
        ),
    })
}

/// An SVG picture of a hull: an oblique orthographic view (30° azimuth, 25° elevation), faces
/// shaded by their angle to a light from the upper left, back faces culled.
pub fn svg(h: &Hull, size_px: u32) -> String {
    let (az, el) = (30f64.to_radians(), 25f64.to_radians());
    // View basis: right, up, towards the viewer.
    let right = V3::new(az.cos(), -az.sin(), 0.0);
    let towards = V3::new(az.sin() * el.cos(), az.cos() * el.cos(), el.sin());
    let up = right.cross(&towards);
    let c = h.centroid();
    let k = 1.0 / h.equivalent_diameter();
    let p: Vec<V3> = h.vertices.iter().map(|v| (v - c) * k).collect();
    let scale = 0.45 * size_px as f64 / p.iter().map(|v| v.norm()).fold(1e-9, f64::max);
    let light = V3::new(-0.5, 0.3, 0.8).normalize();
    let mid = 0.5 * size_px as f64;
    let mut faces: Vec<(f64, String)> = vec![];
    for t in &h.triangles {
        let (a, b, d) = (p[t[0] as usize], p[t[1] as usize], p[t[2] as usize]);
        let n = (b - a).cross(&(d - a));
        let n = n / n.norm().max(1e-300);
        if n.dot(&towards) <= 0.0 {
            continue;
        }
        let shade = (0.35 + 0.65 * n.dot(&light).max(0.0)).min(1.0);
        let g = (60.0 + 150.0 * shade) as u8;
        let pts: Vec<String> = [a, b, d]
            .iter()
            .map(|v| format!("{:.1},{:.1}", mid + scale * v.dot(&right), mid - scale * v.dot(&up)))
            .collect();
        let depth = ((a + b + d) / 3.0).dot(&towards);
        let fill = format!("rgb({},{},{})", g, (g as f64 * 0.92) as u8, (g as f64 * 0.85) as u8);
        faces.push((
            depth,
            format!("<polygon points=\"{}\" fill=\"{fill}\" stroke=\"{fill}\" stroke-width=\"0.6\"/>", pts.join(" ")),
        ));
    }
    faces.sort_by(|a, b| a.0.total_cmp(&b.0));
    let body: String = faces.into_iter().map(|f| f.1 + "\n").collect();
    format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{size_px}\" height=\"{size_px}\" viewBox=\"0 0 {size_px} {size_px}\">\n<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n{body}</svg>\n"
    )
}

fn round12(x: f64) -> f64 {
    (x * 1e12).round() / 1e12
}

/// Writes a shape file as RON.
pub fn to_ron(f: &ShapeFile) -> String {
    let mut s = format!("// {}: convex polyhedron, unit equivalent-volume diameter.\nShape(\n", f.name);
    s += &format!("    name: {:?},\n    provenance: {:?},\n    vertices: [\n", f.name, f.provenance);
    for v in &f.vertices {
        s += &format!("        ({:.12}, {:.12}, {:.12}),\n", v[0], v[1], v[2]);
    }
    s + "    ],\n)\n"
}

#[cfg(test)]
mod tests {
    use super::*;

    fn gen(seed: u64, n: usize, aspect: [f64; 3]) -> Hull {
        let p = GenParams { name: "t".into(), seed, vertices: n, aspect, roughness: 0.3 };
        let f = generate(&p).unwrap();
        crate::shape::hull_from_points("t", &f.vertices).unwrap()
    }

    #[test]
    fn generated_shape_has_the_vertex_count_and_unit_diameter() {
        for n in [12, 20, 40] {
            let h = gen(3, n, [1.0, 0.7, 0.5]);
            assert_eq!(h.vertices.len(), n);
            assert!((h.equivalent_diameter() - 1.0).abs() < 1e-9);
            let c = h.centroid();
            assert!(c.iter().all(|x| x.abs() < 1e-9), "centroid {c:?}");
        }
    }

    #[test]
    fn same_seed_same_shape_and_aspect_is_followed() {
        assert_eq!(gen(5, 20, [1.0, 0.8, 0.4]).vertices, gen(5, 20, [1.0, 0.8, 0.4]).vertices);
        let flat = info(&gen(5, 30, [1.0, 0.9, 0.4]));
        // Roughness 0.3 perturbs each ratio by at most a factor 1/0.7 either way.
        assert!(flat.flatness < 0.6 && flat.flatness > 0.3, "flatness {}", flat.flatness);
    }

    #[test]
    fn cube_figures_are_analytic() {
        let mut pts = vec![];
        for x in [0.0, 1.0] {
            for y in [0.0, 1.0] {
                for z in [0.0, 1.0] {
                    pts.push([x, y, z]);
                }
            }
        }
        let i = info(&crate::shape::hull_from_points("cube", &pts).unwrap());
        // Cube: Ψ = (π/6)^(1/3) · 6^(2/3)·... = 0.805996; I/(m a²) = 1/6, d_v = a (6/π)^(1/3).
        assert!((i.sphericity - 0.805_996).abs() < 1e-5, "{}", i.sphericity);
        let dv2 = (6.0 / std::f64::consts::PI).powf(2.0 / 3.0);
        assert!(i.inertia_over_m_d2.iter().all(|x| (x - 1.0 / 6.0 / dv2).abs() < 1e-9), "{:?}", i.inertia_over_m_d2);
        assert!((i.elongation - 1.0).abs() < 1e-9 && (i.flatness - 1.0).abs() < 1e-9);
    }

    #[test]
    fn bad_parameters_are_named() {
        let p = GenParams { name: "t".into(), seed: 1, vertices: 3, aspect: [1.0; 3], roughness: 0.2 };
        assert_eq!(generate(&p), Err(GenError::Vertices(3)));
        assert!(generate(&p).unwrap_err().to_string().starts_with("vertices: 3"));
        let p = GenParams { vertices: 10, aspect: [1.0, 0.0, 1.0], ..p };
        assert_eq!(generate(&p), Err(GenError::Aspect([1.0, 0.0, 1.0])));
    }
}
