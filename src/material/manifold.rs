//! The contact law of two convex bodies touching at several points (a contact manifold), built
//! from the same normal, tangential and rolling functions as the sphere kernel
//! ([`super::contact::evaluate`]).
//!
//! # The normal law for polyhedra
//! A manifold has one normal `n` (from body i towards body j) and points k with overlaps
//! δ_k > 0, measured from the bodies' current poses: parry's clipped manifold's (hulls on
//! walls, and hull pairs with `hull_overlap: Manifold`), or for two hulls with
//! `hull_overlap: Depth` (the default) the penetration depth's: `n` is the pair's separating axis of least
//! overlap, and the points the other hull's vertices below that face's plane, or for an axis of
//! two edges their closest points (twice, as a face counts an edge lying on it); where several
//! axes' overlaps lie near the least, their soft minimum, each point along its own axis's normal
//! ([`evaluate_along`], `engine::rapier::dem::sat`). The pair's
//! constants are those of two spheres of the bodies' equivalent-volume radii: R* = R_i R_j /
//! (R_i + R_j), m* = m_i m_j / (m_i + m_j) ([`super::contact::PairConst`]).
//! - The overlaps combine into one, their P-norm δ = (Σ δ_k^P)^{1/P} with P =
//!   [`NORM_EXPONENT`], and the elastic energy is the sphere law's at that overlap: U = 8/15 E*
//!   √R* δ^{5/2}. The law is the gradient of U: point k carries F_H(δ) s_k along -n on i, with
//!   F_H(δ) = 4/3 E* √R* δ^{3/2} and its share s_k = ∂δ/∂δ_k = (δ_k / δ)^{P-1}.
//! - The dashpot acts on the same coordinate: γ δ̇ s_k at point k, δ̇ = Σ s_k δ̇_k, γ = -2 √(5/6)
//!   β √(S_n m_eff), S_n = 2 E* √(R* δ), and m_eff the mass the contact moves along δ:
//!   1/m_eff = (Σ s_k)² (1/m_i + 1/m_j) + l_iᵀ I_i⁻¹ l_i + l_jᵀ I_j⁻¹ l_j, l = Σ s_k r_k × n.
//!   The sum F_H + γ δ̇ is cut at zero (no pull).
//!
//! Why this form:
//! - One point (a vertex on a face, or two balls) is exactly the sphere law: δ = δ_1, s_1 = 1,
//!   and for two balls the lever r × n is zero, so m_eff = m*.
//! - The elastic force is a gradient, so an elastic contact returns the energy it stored
//!   whenever its points' overlaps are continuous functions of the poses: a hull rocking on a
//!   plate between two vertices, which any law sharing one force by other weights makes gain
//!   or lose energy (single elastic coke-a impacts on a plate were off by up to 12% with
//!   normalised fourth-power weights; with this law 0.49% at worst and 4e-5 on average,
//!   `hopper-dem verify --only dem-impacts`).
//! - A point entering at zero overlap changes nothing (its share is zero), so the force does
//!   not jump when a vertex reaches a face. A point parry adds at non-zero overlap (an edge
//!   crossing when the clipped faces change) raises δ by (δ_k / δ)^P / P of itself: the large
//!   exponent keeps that small unless the new point is nearly the deepest. What still moves
//!   the energy of an elastic hull pair is two parts of like size and opposite sign: a loss
//!   while the points stay (edge crossings' depths are not distances) and the jumps of δ, most
//!   where parry's normal turns within a step (`hopper-dem verify --only dem-pairs`,
//!   `dem-gas`; `docs/polyhedral-law-energy.md`).
//! - Equal overlaps carry equal shares, so a face that lands flat is pushed at the centre of
//!   its points and rebounds straight. N points at one overlap act as one at N^{1/P} times it:
//!   a face on a face is N^{5/(2P)} times stiffer than a vertex at the same overlap (1.11 for
//!   four points), as a flat contact is.
//! - m_eff makes δ a one-degree-of-freedom Hertz oscillator with the sphere law's damping
//!   ratio, so restitution depends on β alone (see [`super::normal`]): a face, an edge or a
//!   vertex landing rebounds at the input e, off-centre ones included.
//!
use super::contact::PairConst;
use super::tangential;
use crate::math::V3;

/// A point of a manifold: where it is, how deep, and which features touch there.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Point {
    /// Contact point (midway between the two surfaces), world frame, m.
    pub at: V3,
    /// Overlap, m (> 0; points that do not overlap are left out by the caller).
    pub overlap_m: f64,
    /// The pair of features that touch at this point, the key of its tangential spring (on the
    /// penetration depth a vertex below a face is keyed by the vertex and the face's hull, not
    /// the face, so that its spring outlives a change of the least axis).
    pub features: u64,
}

/// Exponent P of the norm that combines a manifold's overlaps: large enough that a point
/// parry adds below the deepest overlap barely moves the total (at 90% of it, by 1e-3 of it),
/// small enough that the shares of two near-equal points change over many steps (by e over a
/// 3% difference of overlap). Measured: P = 8 and 16 let an elastic hull gas drift 1-4% in
/// 0.5 s, P = 24 gained 0.6% on average over five seeds, P = 32 -0.2%.
pub const NORM_EXPONENT: i32 = 32;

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
    /// 1 / mass, 1/kg (0 for a wall).
    pub inv_mass: f64,
    /// Inverse inertia tensor, world frame, 1/(kg m²) (0 for a wall).
    pub inv_inertia: nalgebra::Matrix3<f64>,
}

impl Motion {
    /// A fixed wall: at rest, no lever arm.
    pub const WALL: Motion = Motion {
        x: V3::new(0.0, 0.0, 0.0),
        v: V3::new(0.0, 0.0, 0.0),
        w: V3::new(0.0, 0.0, 0.0),
        radius_m: 0.0,
        inv_mass: 0.0,
        inv_inertia: nalgebra::Matrix3::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    };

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
    /// Relative rotation, rad: the EPSD rolling spring in the tangent plane, the twist along n.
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
    /// Elastic energy stored, J: U = 8/15 E* √R* δ^{5/2} at the manifold's δ.
    pub elastic_j: f64,
}

/// The P-norm δ = (Σ δ_k^P)^{1/P} (P = [`NORM_EXPONENT`]) of positive overlaps `overlaps` (m),
/// scaled by the deepest so that no power under- or overflows.
pub fn p_norm(overlaps: impl Iterator<Item = f64> + Clone) -> f64 {
    p_norm_of_deepest(overlaps.clone().fold(0.0, f64::max), overlaps)
}

/// [`p_norm`] of `overlaps` (m) whose deepest, `deepest` (m), is known.
pub fn p_norm_of_deepest(deepest: f64, overlaps: impl Iterator<Item = f64>) -> f64 {
    let norm: f64 = overlaps.map(|d| (d / deepest).powi(NORM_EXPONENT)).sum();
    deepest * norm.powf(1.0 / NORM_EXPONENT as f64)
}

/// A point's own normal and share of δ, where δ is a soft minimum over several axes (the
/// penetration depth's rounded contacts, [`evaluate_along`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Along {
    /// Unit normal from i to j along which the point pushes.
    pub n: V3,
    /// ∂δ/∂ (the point's overlap along `n`): its share of F_H.
    pub share: f64,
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
    let overlap = p_norm(points.iter().map(|p| p.overlap_m));
    let along = |k: usize| ((points[k].overlap_m / overlap).powi(NORM_EXPONENT - 1), n);
    law(pc, (overlap, n, None), points, along, (i, j), h, dt)
}

/// Evaluates a contact whose overlap `overlap` (m) is given with each point's own normal and
/// share (`along[k]` of `points[k]`) and the couple ∂δ/∂θ_i (m) of a turn of i that moves no
/// point (j's is its negative): the gradient of U(δ) when the shares are ∂δ/∂δ_k. `n` is the
/// contact's mean normal (unit, from i to j), the axis of its rolling and twisting resistance.
/// Otherwise as [`evaluate`], which is this with every point along one normal and no couple.
pub fn evaluate_along(
    pc: &PairConst,
    (overlap, n, couple): (f64, V3, V3),
    (points, along): (&[Point], &[Along]),
    (i, j): (&Motion, &Motion),
    h: &mut History,
    dt: f64,
) -> ManifoldOut {
    debug_assert_eq!(points.len(), along.len());
    law(pc, (overlap, n, Some(couple)), points, |k| (along[k].share, along[k].n), (i, j), h, dt)
}

/// The coordinate δ as the law's dashpot sees it, for [`law`]'s arguments: Σ s_k, δ̇ and 1 / m_eff,
/// the inverse of the mass the contact moves along δ.
#[inline(always)]
fn coordinate(
    points: &[Point],
    along: &impl Fn(usize) -> (f64, V3),
    couple: Option<V3>,
    (i, j): (&Motion, &Motion),
) -> (f64, f64, f64) {
    let rel = |p: &Point| i.velocity_at(&p.at) - j.velocity_at(&p.at);
    let (mut sum_s, mut vn, mut lin, mut li, mut lj) = (0.0, 0.0, V3::zeros(), V3::zeros(), V3::zeros());
    for (k, p) in points.iter().enumerate() {
        let (sk, nk) = along(k);
        sum_s += sk;
        vn += sk * rel(p).dot(&nk);
        if couple.is_some() {
            lin += nk * sk;
        }
        li += (p.at - i.x).cross(&nk) * sk;
        lj += (p.at - j.x).cross(&nk) * sk;
    }
    if let Some(g) = couple {
        vn += g.dot(&(i.w - j.w));
        li += g;
        lj += g;
    }
    // |Σ s_k n_k|², which is (Σ s_k)² along one normal.
    let lin2 = if couple.is_none() { sum_s * sum_s } else { lin.dot(&lin) };
    let inv_eff = lin2 * (i.inv_mass + j.inv_mass) + li.dot(&(i.inv_inertia * li)) + lj.dot(&(j.inv_inertia * lj));
    (sum_s, vn, inv_eff)
}

/// The law of the module doc on δ = `overlap` (m) with point k's share and normal `along(k)`;
/// `n` is the mean normal. With no `couple` every point's normal is `n` (the mass the contact
/// moves along δ is then taken from Σ s_k alone, as the sphere law's); a couple g = ∂δ/∂θ_i (m)
/// adds g·(ω_i - ω_j) to δ̇, g to both levers, and -g and g times the force per share to the
/// torques.
fn law(
    pc: &PairConst,
    (overlap, n, couple): (f64, V3, Option<V3>),
    points: &[Point],
    along: impl Fn(usize) -> (f64, V3),
    (i, j): (&Motion, &Motion),
    h: &mut History,
    dt: f64,
) -> ManifoldOut {
    let rel = |p: &Point| i.velocity_at(&p.at) - j.velocity_at(&p.at);
    let (sum_s, vn, inv_eff) = coordinate(points, &along, couple, (i, j));
    let inv_star = i.inv_mass + j.inv_mass;
    // γ with m_eff instead of m*: √(m_eff / m*) = √(1/m* / (1/m_eff)).
    let damping = pc.cn * (inv_star / inv_eff).sqrt();
    let s = overlap.sqrt();
    let q = s.sqrt();
    let raw = pc.kn * overlap * s + damping * q * vn;
    let per_share = if raw > 0.0 { raw } else { 0.0 };
    let fn_total = per_share * sum_s;
    let mut f = V3::zeros();
    let (mut ti, mut tj) = (V3::zeros(), V3::zeros());
    // The springs are rewritten in place, slot by slot, so that no step copies the whole
    // 280-byte history: slot s < `slot` holds this step's spring, and its last step's is in
    // `displaced[s]`, kept as the slot was overwritten.
    let old_features = h.features;
    let mut displaced = [[0.0; 3]; SPRINGS];
    let mut slot = 0;
    h.features = [0; SPRINGS];
    for (k, p) in points.iter().enumerate() {
        let (sk, nk) = along(k);
        let w = sk / sum_s;
        let v_rel = rel(p);
        let fk = w * fn_total;
        // This point's spring, found by its features.
        let found = old_features.iter().position(|&key| key == p.features && key != 0);
        let last = found.map_or([0.0; 3], |f| if f < slot { displaced[f] } else { h.xi[f] });
        let mut x = tangential::rotate_into_plane(last, [nk.x, nk.y, nk.z]);
        let vt = v_rel - nk * v_rel.dot(&nk);
        x[0] += vt.x * dt;
        x[1] += vt.y * dt;
        x[2] += vt.z * dt;
        // Stiffness share w, mass share w: the dashpot scales as √(w · w) = w.
        let ft = tangential::mindlin_force(&mut x, [vt.x, vt.y, vt.z], w * pc.kt * s, w * pc.ct * q, pc.mu * fk);
        if slot < SPRINGS && p.features != 0 {
            h.features[slot] = p.features;
            displaced[slot] = h.xi[slot];
            h.xi[slot] = x;
            slot += 1;
        }
        let fv = V3::new(ft[0], ft[1], ft[2]) - nk * fk;
        f += fv;
        ti += (p.at - i.x).cross(&fv);
        tj -= (p.at - j.x).cross(&fv);
    }
    if let Some(g) = couple {
        ti -= g * per_share;
        tj += g * per_share;
    }
    let turning = (i.w - j.w, overlap, fn_total);
    super::contact::resist_turning(pc, n, turning, (i.radius_m, j.radius_m), &mut h.theta, (&mut ti, &mut tj), dt);
    // 8/15 E* √R* = 2/5 k_n, the potential of F_H = k_n δ^{3/2}.
    ManifoldOut { f, ti, tj, normal_n: fn_total, elastic_j: 0.4 * pc.kn * overlap * overlap * s }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::material::contact::{self, Kin, Law, Springs};
    use crate::material::RollingModel;

    fn law(rolling: RollingModel) -> Law {
        Law { e_star: 1.3e7, g_star: 5.1e6, damp: 0.8, mu: 0.5, mu_r: 0.2, rolling, g_twist: 0.0 }
    }

    /// A ball of radius `r` (m) and mass `m` (kg) at `x` moving at `v`, turning at `w`.
    fn ball(x: V3, v: V3, w: V3, r: f64, m: f64) -> Motion {
        let inv_inertia = nalgebra::Matrix3::identity() / (0.4 * m * r * r);
        Motion { x, v, w, radius_m: r, inv_mass: 1.0 / m, inv_inertia }
    }

    /// One point between two balls is the sphere kernel: same force and torques to round-off
    /// (the two differ only in the order of a few additions and in the lever arm, here taken
    /// at the same point), for every rolling model and in slip; the spring is found by its
    /// features; with twisting too, whose twist θ keeps along n.
    #[test]
    fn one_point_is_the_sphere_kernel() {
        let models = [RollingModel::None, RollingModel::Cdt, RollingModel::Epsd];
        for (rolling, g_twist) in models.iter().flat_map(|&r| [(r, 0.0), (r, 4.0e6)]) {
            let (ri, rj) = (1.5e-3, 2.5e-3);
            let pc = PairConst::new(&Law { g_twist, ..law(rolling) }, ri, 1.4e-5, rj, 6.5e-5);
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
                let (bi, bj) = (Kin { v: vi, w: wi, lever: ri }, Kin { v: vj, w: wj, lever: rj });
                let springs = Springs { xi: &mut x1, theta: &mut t1 };
                let k = contact::evaluate(&pc, n, overlap, &bi, &bj, springs, 1e-6);
                let mut h = History { theta: [1e-4, 0.0, -2e-4], ..Default::default() };
                (h.features[0], h.xi[0]) = (7, xi0);
                let pts = [Point { at, overlap_m: overlap, features: 7 }];
                let mi = ball(xi_c, vi, wi, ri, 1.4e-5);
                let mj = ball(xj_c, vj, wj, rj, 6.5e-5);
                let m = evaluate(&pc, n, &pts, &mi, &mj, &mut h, 1e-6);
                let close = |a: V3, b: V3| (a - b).norm() <= 1e-12 * b.norm().max(1e-30);
                assert!(close(m.f, k.f), "{rolling:?}: {} vs {}", m.f, k.f);
                assert!(close(m.ti, k.ti), "{rolling:?}: {} vs {}", m.ti, k.ti);
                assert!(close(m.tj, k.tj), "{rolling:?}: {} vs {}", m.tj, k.tj);
                assert!(close(V3::from(h.xi[0]), V3::from(x1)));
                assert!(close(V3::from(h.theta), V3::from(t1)), "{rolling:?}, G_t {g_twist}");
            }
        }
    }

    /// Four points at one depth push straight through their centre, with no torque, as one
    /// point at 4^{1/P} times their overlap: Σ s_k = 4^{1/P}, and the lever terms of m_eff
    /// cancel, so the dashpot is the sphere law's at that overlap over Σ s_k.
    #[test]
    fn equal_points_push_straight_through_their_centre() {
        let pc = PairConst::new(&law(RollingModel::None), 5e-3, 1e-3, f64::INFINITY, f64::INFINITY);
        let n = V3::new(0.0, 0.0, -1.0);
        let i = ball(V3::zeros(), V3::new(0.0, 0.0, -0.5), V3::zeros(), 5e-3, 1e-3);
        let d = 1e-5;
        let pts: Vec<Point> = [(1.0, 1.0), (-1.0, 1.0), (-1.0, -1.0), (1.0, -1.0)]
            .iter()
            .map(|(x, y)| Point { at: V3::new(x * 3e-3, y * 3e-3, -5e-3), overlap_m: d, features: 1 })
            .collect();
        let m = evaluate(&pc, n, &pts, &i, &Motion::WALL, &mut History::default(), 1e-6);
        let sum_s = 4f64.powf(1.0 / NORM_EXPONENT as f64);
        let o = d * sum_s;
        let want = sum_s * (pc.kn * o * o.sqrt() + pc.cn / sum_s * o.sqrt().sqrt() * 0.5 * sum_s);
        assert!((m.normal_n - want).abs() < 1e-12 * want, "{} vs {want}", m.normal_n);
        assert!(m.ti.norm() < 1e-12 * m.normal_n * 3e-3, "torque {}", m.ti);
        assert!((m.f - V3::new(0.0, 0.0, want)).norm() < 1e-12 * want);
    }

    /// The elastic force and torque are the gradient of U = 8/15 E* √R* δ^{5/2}: three vertices
    /// of a body below a plane within 1% of one overlap (so that all three carry shares), the
    /// body moved up and turned about x, compared with central
    /// differences of U (step 1e-9 m and 1e-7 rad: the differences' error, of order step², is
    /// below 1e-8 of the force).
    #[test]
    fn elastic_force_is_the_gradient_of_its_energy() {
        let mut l = law(RollingModel::None);
        l.damp = 0.0;
        let pc = PairConst::new(&l, 5e-3, 1e-3, f64::INFINITY, f64::INFINITY);
        let verts =
            [V3::new(2e-3, 1e-3, -4.0e-3), V3::new(-1e-3, 2.5e-3, -4.0002e-3), V3::new(0.5e-3, -3e-3, -3.99995e-3)];
        let n = V3::new(0.0, 0.0, -1.0);
        // The body's centre at height z (m), turned by a about x; the plane is z = -4e-3 + 2e-5.
        let points = |z: f64, a: f64| -> Vec<Point> {
            let rot = nalgebra::Rotation3::from_axis_angle(&V3::x_axis(), a);
            verts
                .iter()
                .enumerate()
                .map(|(k, v)| (k, V3::new(0.0, 0.0, z) + rot * v))
                .filter(|(_, p)| p.z < -4e-3 + 2e-5)
                .map(|(k, p)| Point { at: p, overlap_m: -4e-3 + 2e-5 - p.z, features: k as u64 + 1 })
                .collect()
        };
        let energy = |z: f64, a: f64| {
            let pts = points(z, a);
            let d = pts.iter().map(|p| p.overlap_m.powi(NORM_EXPONENT)).sum::<f64>().powf(1.0 / NORM_EXPONENT as f64);
            0.4 * pc.kn * d.powf(2.5)
        };
        let pts = points(0.0, 0.0);
        assert_eq!(pts.len(), 3);
        let i = ball(V3::zeros(), V3::zeros(), V3::zeros(), 5e-3, 1e-3);
        let m = evaluate(&pc, n, &pts, &i, &Motion::WALL, &mut History::default(), 1e-6);
        let (hz, ha) = (1e-9, 1e-7);
        let fz = -(energy(hz, 0.0) - energy(-hz, 0.0)) / (2.0 * hz);
        let tx = -(energy(0.0, ha) - energy(0.0, -ha)) / (2.0 * ha);
        assert!((m.f.z - fz).abs() < 1e-6 * fz.abs(), "force {} vs {fz}", m.f.z);
        assert!(
            (m.elastic_j - energy(0.0, 0.0)).abs() < 1e-12 * m.elastic_j,
            "U {} vs {}",
            m.elastic_j,
            energy(0.0, 0.0)
        );
        assert!((m.ti.x - tx).abs() < 1e-6 * m.f.z * 3e-3, "torque {} vs {tx}", m.ti.x);
    }

    /// A point that enters the manifold at zero overlap adds nothing: the total is continuous.
    #[test]
    fn a_new_point_at_zero_overlap_changes_nothing() {
        let pc = PairConst::new(&law(RollingModel::Cdt), 5e-3, 1e-3, f64::INFINITY, f64::INFINITY);
        let n = V3::new(0.0, 0.0, -1.0);
        let i = ball(V3::zeros(), V3::new(0.01, 0.0, -0.2), V3::new(1.0, 2.0, 0.0), 5e-3, 1e-3);
        let p0 = Point { at: V3::new(1e-3, 0.0, -5e-3), overlap_m: 2e-5, features: 1 };
        let one = evaluate(&pc, n, &[p0], &i, &Motion::WALL, &mut History::default(), 1e-6);
        let p1 = Point { at: V3::new(-2e-3, 1e-3, -5e-3), overlap_m: 1e-24, features: 2 };
        let two = evaluate(&pc, n, &[p0, p1], &i, &Motion::WALL, &mut History::default(), 1e-6);
        // A point at 1e-24 m carries √(1e-24 / 2e-5) ≈ 2e-10 of the stiffness.
        assert!((one.f - two.f).norm() < 1e-8 * one.f.norm(), "{} vs {}", one.f, two.f);
        assert!((one.ti - two.ti).norm() < 1e-8 * one.ti.norm());
    }

    /// A point keeps its own spring whatever the order the points come in, also where a new
    /// point takes the slot of a spring that a later point still reads: four sliding points,
    /// then the same with one replaced by a new feature and the order turned, against the same
    /// step in the first order (the springs' updates differ by round-off at most, a point given
    /// another's spring by its full size).
    #[test]
    fn each_point_keeps_its_spring_in_any_order() {
        let pc = PairConst::new(&law(RollingModel::Cdt), 5e-3, 1e-3, f64::INFINITY, f64::INFINITY);
        let n = V3::new(0.0, 0.0, -1.0);
        let i = ball(V3::zeros(), V3::new(1e-3, -2e-3, -0.01), V3::new(0.5, -0.3, 0.2), 5e-3, 1e-3);
        let at = |k: u64| V3::new(1e-3 * (k as f64 - 2.5), 1e-3 * (k as f64 % 2.0), -5e-3);
        let point = |k: u64| Point { at: at(k), overlap_m: 2e-5, features: k };
        let mut h = History::default();
        let first: Vec<Point> = (1..=4).map(point).collect();
        evaluate(&pc, n, &first, &i, &Motion::WALL, &mut h, 1e-4);
        let spring = |h: &History, f: u64| h.features.iter().position(|&k| k == f).map(|s| h.xi[s]);
        let in_order: Vec<Point> = [1, 3, 4, 5].map(point).to_vec();
        let turned: Vec<Point> = [5, 4, 3, 1].map(point).to_vec();
        let (mut a, mut b) = (h, h);
        evaluate(&pc, n, &in_order, &i, &Motion::WALL, &mut a, 1e-4);
        evaluate(&pc, n, &turned, &i, &Motion::WALL, &mut b, 1e-4);
        for f in [1, 3, 4, 5] {
            let (xa, xb) = (spring(&a, f).expect("kept"), spring(&b, f).expect("kept"));
            let size = xa.iter().map(|x| x.abs()).fold(0.0, f64::max);
            assert!(size > 0.0, "feature {f}: no spring");
            for c in 0..3 {
                assert!((xa[c] - xb[c]).abs() <= 1e-12 * size, "feature {f}: {xa:?} against {xb:?}");
            }
        }
        assert!(spring(&b, 2).is_none(), "the spring of a point gone is dropped");
        // Springs kept from the first step differ from one another, so a mix-up would show.
        assert!((spring(&a, 1).unwrap()[0] - spring(&a, 4).unwrap()[0]).abs() > 1e-3 * spring(&a, 1).unwrap()[0].abs());
    }
}
