//! The contact law of two convex bodies touching at several points (a contact manifold), built
//! from the same normal, tangential and rolling functions as the sphere kernel
//! ([`super::contact::evaluate`]).
//!
//! # The normal law for polyhedra
//! A manifold has one normal `n` (from body i towards body j) and points k with overlaps
//! δ_k > 0, measured from the bodies' current poses. The pair's constants are those of two
//! spheres of the bodies' equivalent-volume radii: R* = R_i R_j / (R_i + R_j), m* = m_i m_j /
//! (m_i + m_j) ([`super::contact::PairConst`]).
//! - The normal force is the sphere law at the deepest overlap δ = max δ_k (the penetration
//!   depth of the two convex bodies): F = max(0, 4/3 E* √R* δ^{3/2} + γ δ̇), S_n = 2 E* √(R* δ),
//!   γ = -2 √(5/6) β √(S_n m*), with δ̇ the weighted approach speed of the points.
//! - It is shared among the points with weights w_k = (δ_k / δ)^[`WEIGHT_EXPONENT`] / Σ, each
//!   share applied at its point along -n on i.
//!
//! Why this form:
//! - One point (a vertex on a face, or two balls) is exactly the sphere law.
//! - The penetration depth of two convex bodies is a continuous function of their poses, so the
//!   total force does not jump when the manifold gains or loses points, whatever the points
//!   parry reports (it adds clipped edge crossings at non-zero depth when a contact's incident
//!   feature turns from a vertex to a face). A law summing a Hertz force per point jumped
//!   there.
//! - The elastic force is the gradient of 8/15 E* √R* δ^{5/2} when it acts at the deepest
//!   point; the weights put it there as soon as one point is clearly the deepest (a point at
//!   half the depth gets 6% of a deepest one's share), and at the centre of a face that lands
//!   flat, where all depths are equal, so a symmetric landing rebounds straight. Where the
//!   weights move the point of application (a manifold whose points parry changes mid-contact)
//!   the law is not exactly conservative: an elastic coke-a gas in a box ends 0.5 s 5% off its
//!   energy (`tests/it/analytic_contacts.rs`, ignored).
//! - Restitution depends on β alone for this law (it is scale-free, see [`super::normal`]): a
//!   face, an edge or a vertex landing rebounds at the input e.
//!
use super::contact::{PairConst, V3};
use super::{rolling, tangential};
use crate::scene::schema::RollingModel;

/// A point of a manifold: where it is, how deep, and which features touch there.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Point {
    /// Contact point (midway between the two surfaces), world frame, m.
    pub at: V3,
    /// Overlap, m (> 0; points that do not overlap are left out by the caller).
    pub overlap_m: f64,
    /// The pair of features that touch at this point (keys its tangential spring).
    pub features: u64,
}

/// Exponent of the weights that share a manifold's normal force among its points.
pub const WEIGHT_EXPONENT: i32 = 4;

/// Points of one manifold that keep a tangential spring (a face on a face has 4 to 8; a
/// further point gets its force with a fresh spring each step).
pub const SPRINGS: usize = 8;

/// A body's motion as the law sees it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Motion {
    /// Centre of mass, m.
    pub x: V3,
    /// Velocity, m/s.
    pub v: V3,
    /// Angular velocity, rad/s.
    pub w: V3,
    /// Equivalent-volume radius, m: the lever arm of rolling resistance (0 for a wall).
    pub radius_m: f64,
}

impl Motion {
    /// A fixed wall: at rest, no lever arm.
    pub const WALL: Motion =
        Motion { x: V3::new(0.0, 0.0, 0.0), v: V3::new(0.0, 0.0, 0.0), w: V3::new(0.0, 0.0, 0.0), radius_m: 0.0 };

    /// Velocity of the material point at `p`, m/s.
    #[inline]
    fn velocity_at(&self, p: &V3) -> V3 {
        self.v + self.w.cross(&(p - self.x))
    }
}

/// The history a manifold keeps from step to step (two balls use slot 0 of `xi`).
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct History {
    /// Features of each point with a spring (0: free slot).
    pub features: [u64; SPRINGS],
    /// Tangential spring displacement of each point, m.
    pub xi: [[f64; 3]; SPRINGS],
    /// EPSD rolling rotation, rad.
    pub theta: [f64; 3],
}

/// Force and torques of one manifold.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ManifoldOut {
    /// Force on i, N (j gets its opposite).
    pub f: V3,
    /// Torque on i about its centre, N·m.
    pub ti: V3,
    /// Torque on j about its centre, N·m.
    pub tj: V3,
    /// Total normal force, N.
    pub normal_n: f64,
}

/// Evaluates one manifold (`points` non-empty, unit normal `n` from i to j), updating its
/// history. `j` is [`Motion::WALL`] for a wall.
pub fn evaluate(
    pc: &PairConst,
    n: V3,
    points: &[Point],
    i: &Motion,
    j: &Motion,
    h: &mut History,
    dt: f64,
) -> ManifoldOut {
    let deepest = points.iter().map(|p| p.overlap_m).fold(0.0, f64::max);
    let weight = |p: &Point| (p.overlap_m / deepest).powi(WEIGHT_EXPONENT);
    let sum_w: f64 = points.iter().map(weight).sum();
    let rel = |p: &Point| i.velocity_at(&p.at) - j.velocity_at(&p.at);
    let vn: f64 = points.iter().map(|p| weight(p) / sum_w * rel(p).dot(&n)).sum();
    let s = deepest.sqrt();
    let q = s.sqrt();
    let raw = pc.kn * deepest * s + pc.cn * q * vn;
    let fn_total = if raw > 0.0 { raw } else { 0.0 };
    let mut f = V3::zeros();
    let (mut ti, mut tj) = (V3::zeros(), V3::zeros());
    let old = *h;
    let mut slot = 0;
    h.features = [0; SPRINGS];
    for p in points {
        let w = weight(p) / sum_w;
        let v_rel = rel(p);
        let fk = w * fn_total;
        // This point's spring, found by its features.
        let found = old.features.iter().position(|&k| k == p.features && k != 0);
        let mut x = tangential::rotate_into_plane(found.map_or([0.0; 3], |k| old.xi[k]), [n.x, n.y, n.z]);
        let vt = v_rel - n * v_rel.dot(&n);
        x[0] += vt.x * dt;
        x[1] += vt.y * dt;
        x[2] += vt.z * dt;
        // Stiffness share w, mass share w: the dashpot scales as √(w · w) = w.
        let ft = tangential::mindlin_force(&mut x, [vt.x, vt.y, vt.z], w * pc.kt * s, w * pc.ct * q, pc.mu * fk);
        if slot < SPRINGS && p.features != 0 {
            h.features[slot] = p.features;
            h.xi[slot] = x;
            slot += 1;
        }
        let fv = V3::new(ft[0], ft[1], ft[2]) - n * fk;
        f += fv;
        ti += (p.at - i.x).cross(&fv);
        tj -= (p.at - j.x).cross(&fv);
    }
    let w_rel = i.w - j.w;
    let w_roll = w_rel - n * w_rel.dot(&n);
    match pc.rolling {
        RollingModel::None => {}
        RollingModel::Cdt => {
            let m = rolling::cdt_torque(pc.mu_r, fn_total, 1.0, [w_roll.x, w_roll.y, w_roll.z]);
            let m = V3::new(m[0], m[1], m[2]);
            ti += m * i.radius_m;
            tj -= m * j.radius_m;
        }
        RollingModel::Epsd => {
            let mut th = tangential::rotate_into_plane(h.theta, [n.x, n.y, n.z]);
            th[0] += w_roll.x * dt;
            th[1] += w_roll.y * dt;
            th[2] += w_roll.z * dt;
            let kr = rolling::epsd_stiffness(pc.sn * s, pc.mu_r, pc.r_star);
            let cap = pc.mu_r * pc.r_star * fn_total;
            let m = rolling::epsd_torque(&mut th, kr, cap, pc.inertia, [w_roll.x, w_roll.y, w_roll.z]);
            h.theta = th;
            let m = V3::new(m[0], m[1], m[2]);
            ti += m;
            tj -= m;
        }
    }
    ManifoldOut { f, ti, tj, normal_n: fn_total }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::material::contact::{self, Law, Other};

    fn law(rolling: RollingModel) -> Law {
        Law { e_star: 1.3e7, g_star: 5.1e6, damp: 0.8, mu: 0.5, mu_r: 0.2, rolling }
    }

    /// One point between two balls is the sphere kernel: same force and torques to round-off
    /// (the two differ only in the order of a few additions and in the lever arm, here taken
    /// at the same point), for every rolling model and in slip; the spring is found by its
    /// features.
    #[test]
    fn one_point_is_the_sphere_kernel() {
        for rolling in [RollingModel::None, RollingModel::Cdt, RollingModel::Epsd] {
            let (ri, rj) = (1.5e-3, 2.5e-3);
            let pc = PairConst::new(&law(rolling), ri, 1.4e-5, rj, 6.5e-5);
            let n = V3::new(0.3, -0.2, 0.9).normalize();
            let overlap = 2.0e-5;
            let xi_c = V3::new(0.01, 0.02, 0.03);
            // The kernel takes i's contact point at ri along n and j's at rj back: put both
            // centres so that the midpoint is at those distances.
            let at = xi_c + n * ri;
            let xj_c = at + n * rj;
            for (vscale, xi0) in [(0.01, [1e-7, -2e-7, 0.0]), (2.0, [0.0; 3])] {
                let (vi, wi) = (V3::new(0.1, 0.0, -0.3) * vscale, V3::new(5.0, -3.0, 1.0));
                let (vj, wj) = (V3::new(-0.05, 0.2, 0.1) * vscale, V3::new(-1.0, 2.0, 4.0));
                let (mut x1, mut t1) = (xi0, [1e-4, 0.0, -2e-4]);
                let k = contact::evaluate(
                    &pc,
                    n,
                    overlap,
                    vi,
                    wi,
                    ri,
                    &Other { v: vj, w: wj, lever: rj },
                    &mut x1,
                    &mut t1,
                    1e-6,
                );
                let mut h = History { theta: [1e-4, 0.0, -2e-4], ..Default::default() };
                (h.features[0], h.xi[0]) = (7, xi0);
                let pts = [Point { at, overlap_m: overlap, features: 7 }];
                let mi = Motion { x: xi_c, v: vi, w: wi, radius_m: ri };
                let mj = Motion { x: xj_c, v: vj, w: wj, radius_m: rj };
                let m = evaluate(&pc, n, &pts, &mi, &mj, &mut h, 1e-6);
                let close = |a: V3, b: V3| (a - b).norm() <= 1e-12 * b.norm().max(1e-30);
                assert!(close(m.f, k.f), "{rolling:?}: {} vs {}", m.f, k.f);
                assert!(close(m.ti, k.ti), "{rolling:?}: {} vs {}", m.ti, k.ti);
                assert!(close(m.tj, k.tj), "{rolling:?}: {} vs {}", m.tj, k.tj);
                assert!(close(V3::from(h.xi[0]), V3::from(x1)));
            }
        }
    }

    /// Four points at one depth are one contact at their centre: the sphere law's force at
    /// that depth, straight along the normal, no torque.
    #[test]
    fn equal_points_are_one_contact_at_their_centre() {
        let pc = PairConst::new(&law(RollingModel::None), 5e-3, 1e-3, f64::INFINITY, f64::INFINITY);
        let n = V3::new(0.0, 0.0, -1.0);
        let i = Motion { x: V3::zeros(), v: V3::new(0.0, 0.0, -0.5), w: V3::zeros(), radius_m: 5e-3 };
        let d = 1e-5;
        let pts: Vec<Point> = [(1.0, 1.0), (-1.0, 1.0), (-1.0, -1.0), (1.0, -1.0)]
            .iter()
            .map(|(x, y)| Point { at: V3::new(x * 3e-3, y * 3e-3, -5e-3), overlap_m: d, features: 1 })
            .collect();
        let m = evaluate(&pc, n, &pts, &i, &Motion::WALL, &mut History::default(), 1e-6);
        let want = pc.kn * d * d.sqrt() + pc.cn * d.sqrt().sqrt() * 0.5;
        assert!((m.normal_n - want).abs() < 1e-12 * want, "{} vs {want}", m.normal_n);
        assert!(m.ti.norm() < 1e-12 * m.normal_n * 3e-3, "torque {}", m.ti);
        assert!((m.f - V3::new(0.0, 0.0, want)).norm() < 1e-12 * want);
    }

    /// A point that enters the manifold at zero overlap adds nothing: the total is continuous.
    #[test]
    fn a_new_point_at_zero_overlap_changes_nothing() {
        let pc = PairConst::new(&law(RollingModel::Cdt), 5e-3, 1e-3, f64::INFINITY, f64::INFINITY);
        let n = V3::new(0.0, 0.0, -1.0);
        let i = Motion { x: V3::zeros(), v: V3::new(0.01, 0.0, -0.2), w: V3::new(1.0, 2.0, 0.0), radius_m: 5e-3 };
        let p0 = Point { at: V3::new(1e-3, 0.0, -5e-3), overlap_m: 2e-5, features: 1 };
        let one = evaluate(&pc, n, &[p0], &i, &Motion::WALL, &mut History::default(), 1e-6);
        let p1 = Point { at: V3::new(-2e-3, 1e-3, -5e-3), overlap_m: 1e-24, features: 2 };
        let two = evaluate(&pc, n, &[p0, p1], &i, &Motion::WALL, &mut History::default(), 1e-6);
        // A point at 1e-24 m carries √(1e-24 / 2e-5) ≈ 2e-10 of the stiffness.
        assert!((one.f - two.f).norm() < 1e-8 * one.f.norm(), "{} vs {}", one.f, two.f);
        assert!((one.ti - two.ti).norm() < 1e-8 * one.ti.norm());
    }
}
