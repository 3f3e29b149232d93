//! The contact law of two convex bodies touching at several points (a contact manifold), built
//! from the same normal, tangential and rolling functions as the sphere kernel
//! ([`super::contact::evaluate`]).
//!
//! # The normal law for polyhedra
//! A manifold has one normal `n` (from body i towards body j) and points k with overlaps
//! δ_k > 0, measured from the bodies' current poses. The pair's constants are those of two
//! spheres of the bodies' equivalent-volume radii: R* = R_i R_j / (R_i + R_j), m* = m_i m_j /
//! (m_i + m_j) ([`super::contact::PairConst`]). With s_k = √δ_k:
//! - each point carries a Hertz force of its own, F_k = max(0, 4/3 E* √R* δ_k^{3/2} + γ_k δ̇_k),
//!   applied at the point along -n on i;
//! - the effective mass is shared among the points in proportion to their stiffness,
//!   m_k = m* s_k / Σ s, and each point's dashpot is γ_k = -2 √(5/6) β √(S_k m_k) with
//!   S_k = 2 E* √(R* δ_k).
//!
//! Why this form:
//! - One point (a vertex on a face, or two balls) is exactly the sphere law: m_1 = m*.
//! - N points at equal depth (a face landing flat) are one Hertz contact N times as stiff with
//!   the damping √(N S m*) of that contact. Restitution depends on β alone for a Hertz contact
//!   (the law is scale-free, see [`super::normal`]), so a flat landing rebounds at the input e.
//! - A point enters a manifold at zero overlap and leaves it at zero: its force, stiffness and
//!   mass share all start and end at zero, so the total force does not jump when a vertex-face
//!   contact becomes edge-face or face-face.
//! - The elastic part is the gradient of Σ_k 4/3 E* √R* (2/5) δ_k^{5/2}, a function of the two
//!   poses: an elastic (e = 1) hull gas conserves energy up to the integrator's error.
//!
//! # Tangential and rolling
//! Each point has a Mindlin spring of its own, S_t,k = 8 G* √(R* δ_k), with the dashpot
//! -2 √(5/6) β √(S_t,k m_k) of its mass share and the Coulomb cap μ F_k, kept across manifold
//! updates by the point's pair of features (vertex-face, edge-edge, ...). Friction at several
//! points also resists twisting about the normal: a cube spinning flat on a plate stops, which
//! one spring at the manifold's centre could not do. Rolling resistance (CDT, EPSD) takes the
//! total normal force and the equivalent radii, as for spheres. For one point each of these is
//! the sphere kernel's expression.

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
    let sum_s: f64 = points.iter().map(|p| p.overlap_m.sqrt()).sum();
    let mut f = V3::zeros();
    let (mut ti, mut tj) = (V3::zeros(), V3::zeros());
    let mut fn_total = 0.0;
    let old = *h;
    let mut slot = 0;
    h.features = [0; SPRINGS];
    for p in points {
        let v_rel = i.velocity_at(&p.at) - j.velocity_at(&p.at);
        let vn = v_rel.dot(&n);
        let s = p.overlap_m.sqrt();
        let q = s.sqrt();
        // Mass share s / Σs: the dashpot of this point is damp · √(2 E* √R* m* s/Σs) · δ^¼.
        let share = (s / sum_s).sqrt();
        let raw = pc.kn * p.overlap_m * s + pc.cn * share * q * vn;
        let fk = if raw > 0.0 { raw } else { 0.0 };
        // This point's spring, found by its features.
        let found = old.features.iter().position(|&k| k == p.features && k != 0);
        let mut x = tangential::rotate_into_plane(found.map_or([0.0; 3], |k| old.xi[k]), [n.x, n.y, n.z]);
        let vt = v_rel - n * vn;
        x[0] += vt.x * dt;
        x[1] += vt.y * dt;
        x[2] += vt.z * dt;
        let ft = tangential::mindlin_force(&mut x, [vt.x, vt.y, vt.z], pc.kt * s, pc.ct * share * q, pc.mu * fk);
        if slot < SPRINGS && p.features != 0 {
            h.features[slot] = p.features;
            h.xi[slot] = x;
            slot += 1;
        }
        let fv = V3::new(ft[0], ft[1], ft[2]) - n * fk;
        f += fv;
        ti += (p.at - i.x).cross(&fv);
        tj -= (p.at - j.x).cross(&fv);
        fn_total += fk;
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
            let kr = rolling::epsd_stiffness(pc.sn * sum_s, pc.mu_r, pc.r_star);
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

    /// Four points at one depth are one contact four times as stiff, with the damping of that
    /// contact: the force is 4 k δ^1.5 + √4 c δ^¼ δ̇ (to round-off).
    #[test]
    fn equal_points_share_the_mass() {
        let pc = PairConst::new(&law(RollingModel::None), 5e-3, 1e-3, f64::INFINITY, f64::INFINITY);
        let n = V3::new(0.0, 0.0, -1.0);
        let i = Motion { x: V3::zeros(), v: V3::new(0.0, 0.0, -0.5), w: V3::zeros(), radius_m: 5e-3 };
        let d = 1e-5;
        let pts: Vec<Point> = [(1.0, 1.0), (-1.0, 1.0), (-1.0, -1.0), (1.0, -1.0)]
            .iter()
            .map(|(x, y)| Point { at: V3::new(x * 3e-3, y * 3e-3, -5e-3), overlap_m: d, features: 1 })
            .collect();
        let m = evaluate(&pc, n, &pts, &i, &Motion::WALL, &mut History::default(), 1e-6);
        let want = 4.0 * pc.kn * d * d.sqrt() + 2.0 * pc.cn * d.sqrt().sqrt() * 0.5;
        assert!((m.normal_n - want).abs() < 1e-12 * want, "{} vs {want}", m.normal_n);
        // Symmetric: no torque, force straight up.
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
