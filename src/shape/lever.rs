//! How much lighter a hull is at a vertex contact than at its centre: the lever factor that
//! sets how fast its stiffest normal contact vibrates (see
//! [`crate::material::timestep::normal_stability`]).
//!
//! A contact with unit normal n at a point r from the centre of mass moves, along n, the mass
//! m_eff with 1/m_eff = 1/m + (r × n)ᵀ I⁻¹ (r × n). A ball's normal passes through its centre,
//! so m_eff = m. A hull touching a face with a vertex has n in that vertex's normal cone (the
//! directions whose support point it is), and r × n need not vanish: its contact vibrates
//! √(m/m_eff) times faster than a ball's of the same mass and stiffness. The lever factor is
//! κ = max over vertices and their normal cones of m/m_eff ≥ 1 (scale-free: m r² / I does not
//! depend on the size or the density).
//!
//! The maximum is found exactly: on a vertex's cone the quadratic form nᵀ Q n, Q = [r]×ᵀ I⁻¹
//! [r]×, peaks at Q's top eigenvector when that lies in the cone, and otherwise on the cone's
//! boundary, whose arcs (one per hull edge at the vertex, between the two triangles' normals)
//! are maximised in closed form.

use super::Hull;
use crate::math::V3;
use nalgebra::Matrix3;
use std::collections::HashMap;

/// The lever factor κ = max m/m_eff of a vertex contact of the hull, dimensionless (≥ 1).
pub fn lever_factor(h: &Hull) -> f64 {
    let (mass, com, inertia) = mass_properties(h);
    let Some(inv) = inertia.try_inverse() else {
        return 1.0;
    };
    let r: Vec<V3> = h.vertices.iter().map(|p| p - com).collect();
    let q: Vec<Matrix3<f64>> = r.iter().map(|r| r.cross_matrix().transpose() * inv * r.cross_matrix()).collect();
    let normal = |t: &[u32; 3]| {
        let (a, b, c) = (r[t[0] as usize], r[t[1] as usize], r[t[2] as usize]);
        (b - a).cross(&(c - a)).normalize()
    };
    let normals: Vec<V3> = h.triangles.iter().map(normal).collect();
    let mut best = 0.0f64;
    // The boundary: every hull edge's normal arc, for both of its vertices.
    let mut edges: HashMap<(u32, u32), Vec<usize>> = HashMap::new();
    for (k, t) in h.triangles.iter().enumerate() {
        for e in 0..3 {
            let (a, b) = (t[e], t[(e + 1) % 3]);
            edges.entry((a.min(b), a.max(b))).or_default().push(k);
        }
    }
    for ((a, b), ts) in &edges {
        for pair in ts.windows(2) {
            let (n1, n2) = (normals[pair[0]], normals[pair[1]]);
            for v in [*a, *b] {
                best = best.max(arc_max(&q[v as usize], n1, n2));
            }
        }
    }
    // The interior: each vertex's top direction, where that vertex supports it.
    for (k, qk) in q.iter().enumerate() {
        let eig = qk.symmetric_eigen();
        let top = eig.eigenvalues.imax();
        let e = eig.eigenvectors.column(top).into_owned();
        for d in [e, -e] {
            let support = r.iter().map(|p| p.dot(&d)).fold(f64::NEG_INFINITY, f64::max);
            if r[k].dot(&d) >= support - 1e-12 * r[k].norm() {
                best = best.max(eig.eigenvalues[top]);
            }
        }
    }
    1.0 + mass * best
}

/// The largest nᵀ Q n on the great-circle arc from unit `a` to unit `b` (the shorter one).
fn arc_max(q: &Matrix3<f64>, a: V3, b: V3) -> f64 {
    let f = |n: &V3| n.dot(&(q * n));
    let ends = f(&a).max(f(&b));
    let w = b - a * a.dot(&b);
    if w.norm() < 1e-12 {
        return ends;
    }
    // n(θ) = cos θ a + sin θ u, θ in [0, θ_b]: f = A cos² + 2B sin cos + C sin², extreme where
    // tan 2θ = 2B / (A - C).
    let u = w.normalize();
    let theta_b = a.dot(&b).clamp(-1.0, 1.0).acos();
    let (ca, cb, cc) = (f(&a), a.dot(&(q * u)), f(&u));
    let t0 = 0.5 * (2.0 * cb).atan2(ca - cc);
    let mut out = ends;
    for t in [t0, t0 + std::f64::consts::FRAC_PI_2, t0 - std::f64::consts::FRAC_PI_2, t0 + std::f64::consts::PI] {
        if (0.0..=theta_b).contains(&t) {
            out = out.max(f(&(a * t.cos() + u * t.sin())));
        }
    }
    out
}

/// Mass (the volume: unit density), centre of mass and inertia tensor about it. The moments
/// are taken about the vertices' mean, so that a small hull far from the origin loses no digits.
fn mass_properties(h: &Hull) -> (f64, V3, Matrix3<f64>) {
    let n = h.vertices.len() as f64;
    let mean = h.vertices.iter().fold(V3::zeros(), |acc, p| acc + p / n);
    let local: Vec<V3> = h.vertices.iter().map(|p| p - mean).collect();
    let (mut vol, mut first, mut second) = (0.0, V3::zeros(), Matrix3::zeros());
    for (w, [a, b, c]) in super::tetrahedra(&local, &h.triangles) {
        let s = a + b + c;
        vol += w;
        first += s * (w / 4.0);
        // ∫ x xᵀ over the tetrahedron (0, a, b, c) = V/20 (a aᵀ + b bᵀ + c cᵀ + s sᵀ).
        second += (a * a.transpose() + b * b.transpose() + c * c.transpose() + s * s.transpose()) * (w / 20.0);
    }
    let com = first / vol;
    let about_com = second - com * com.transpose() * vol;
    (vol, mean + com, Matrix3::identity() * about_com.trace() - about_com)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::shape::hull_from_points;

    fn cube(side: f64) -> Hull {
        let mut pts = vec![];
        for x in [0.0, side] {
            for y in [0.0, side] {
                for z in [0.0, side] {
                    pts.push([x + 3.0, y - 1.0, z]);
                }
            }
        }
        hull_from_points("cube", &pts).unwrap()
    }

    #[test]
    fn a_cube_has_the_analytic_lever_factor_at_any_size_and_place() {
        // Cube of side a: I = m a²/6 about any axis. Vertex (a/2)(1,1,1) with n in its cone
        // (the positive octant): |r × n|² = |r|² sin²θ, largest at a face normal, cos θ = 1/√3:
        // (3a²/4)(2/3) = a²/2, so κ = 1 + m (a²/2) · 6/(m a²) = 4.
        for side in [1.0, 0.01, 7.0] {
            let k = lever_factor(&cube(side));
            assert!((k - 4.0).abs() < 1e-9, "side {side}: {k}");
        }
    }

    #[test]
    fn a_fine_round_hull_is_nearly_a_ball() {
        // A geodesic-like cloud on the unit sphere: every vertex's cone is narrow around its own
        // radius, so r × n is small and κ close to 1 (a ball's is exactly 1).
        let mut pts = vec![];
        let n = 400;
        for i in 0..n {
            let z = 1.0 - 2.0 * (i as f64 + 0.5) / n as f64;
            let phi = std::f64::consts::PI * (1.0 + 5f64.sqrt()) * i as f64;
            let s = (1.0 - z * z).sqrt();
            pts.push([s * phi.cos(), s * phi.sin(), z]);
        }
        let h = crate::shape::hull_of_cloud("round", &pts).unwrap();
        let k = lever_factor(&h);
        assert!((1.0..1.2).contains(&k), "{k}");
    }

    #[test]
    fn the_arc_maximum_is_the_sampled_one() {
        let q = Matrix3::new(2.0, 0.3, -0.1, 0.3, 1.0, 0.4, -0.1, 0.4, 0.5);
        let (a, b) = (V3::new(1.0, 0.2, 0.1).normalize(), V3::new(-0.3, 1.0, 0.6).normalize());
        let u = (b - a * a.dot(&b)).normalize();
        let tb = a.dot(&b).acos();
        let sampled = (0..=100_000)
            .map(|i| {
                let t = tb * i as f64 / 100_000.0;
                let n = a * t.cos() + u * t.sin();
                n.dot(&(q * n))
            })
            .fold(f64::NEG_INFINITY, f64::max);
        assert!((arc_max(&q, a, b) - sampled).abs() < 1e-9, "{} {sampled}", arc_max(&q, a, b));
    }
}
