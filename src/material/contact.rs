//! The contact kernel of two spheres, or of a sphere and a wall: Hertz normal force with
//! calibrated damping (no tension), Mindlin tangential spring with Coulomb cap, and CDT or EPSD
//! rolling resistance and, where the pair has it, twisting resistance (formulas in
//! [`crate::material`]). Both engines call it for every
//! ball-ball and ball-wall contact, so they run one law; polyhedral contacts use
//! [`super::manifold`], which reduces to this kernel for a single point.
//!
//! Sign convention: `n` is the unit normal from body i towards body j (or the wall); the
//! force returned acts on i, and j gets its opposite. Relative velocities are those of i's
//! contact point with respect to j's.

use super::RollingModel;
use super::{rolling, tangential, twisting, PairLaw};

use crate::math::V3;

/// A pair law reduced to what the kernel reads in its inner loop.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Law {
    /// E*, Pa.
    pub e_star: f64,
    /// G*, Pa.
    pub g_star: f64,
    /// -2 √(5/6) β, dimensionless (≥ 0).
    pub damp: f64,
    /// μ.
    pub mu: f64,
    /// μ_r.
    pub mu_r: f64,
    /// Rolling model (None when μ_r = 0).
    pub rolling: RollingModel,
    /// Twist modulus G_τ, Pa (0: no twisting resistance).
    pub g_twist: f64,
}

impl Law {
    /// Reduces a pair law.
    pub fn from_pair(p: &PairLaw) -> Law {
        Law {
            e_star: p.e_star_pa,
            g_star: p.g_star_pa,
            damp: -2.0 * (5.0f64 / 6.0).sqrt() * p.beta,
            mu: p.friction,
            mu_r: p.rolling_friction,
            rolling: p.rolling,
            g_twist: p.g_twist_pa,
        }
    }
}

/// Everything about a contact between two classes (or a class and a wall material) that does
/// not depend on the overlap, so that a contact costs two square roots for its laws:
/// with s = √δ and q = √s, F_el = k_n δ s, F_damp = c_n q δ̇, S_n = s_n s, S_t = k_t s,
/// γ_t = c_t q.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PairConst {
    /// R*, m.
    pub r_star: f64,
    /// 4/3 E* √R*, N/m^1.5.
    pub kn: f64,
    /// 2 E* √R*, the normal stiffness per √δ.
    pub sn: f64,
    /// -2√(5/6) β √(2 E* √R* m*), normal damping per δ^¼.
    pub cn: f64,
    /// 8 G* √R*, tangential stiffness per √δ.
    pub kt: f64,
    /// -2√(5/6) β √(8 G* √R* m*), tangential damping per δ^¼.
    pub ct: f64,
    /// μ.
    pub mu: f64,
    /// μ_r.
    pub mu_r: f64,
    /// Rolling model.
    pub rolling: RollingModel,
    /// Rolling inertia I_r (EPSD), kg·m².
    pub inertia: f64,
    /// 16/3 G_τ R*^{3/2}, the twisting stiffness per δ^{3/2} (0, with the two fields below,
    /// when the pair does not resist twisting: [`PairConst::twists`]).
    pub ktw: f64,
    /// -2√(5/6) β √(k_τ I_τ) per δ^{3/4}, the twisting dashpot.
    pub ctw: f64,
    /// 3π/16 μ √R*, the full-slip twisting torque per newton of F_n and per √δ.
    pub twist_cap: f64,
}

impl PairConst {
    /// Constants of a contact between spheres of radii/masses (ri, mi) and (rj, mj); pass
    /// `f64::INFINITY` for a wall's radius and mass.
    pub fn new(law: &Law, ri: f64, mi: f64, rj: f64, mj: f64) -> PairConst {
        let r_star = crate::material::mixing::effective_radius(ri, rj);
        let m_star = crate::material::mixing::effective_mass(mi, mj);
        let sr = r_star.sqrt();
        PairConst {
            r_star,
            kn: 4.0 / 3.0 * law.e_star * sr,
            sn: 2.0 * law.e_star * sr,
            cn: law.damp * (2.0 * law.e_star * sr * m_star).sqrt(),
            kt: 8.0 * law.g_star * sr,
            ct: law.damp * (8.0 * law.g_star * sr * m_star).sqrt(),
            mu: law.mu,
            mu_r: law.mu_r,
            rolling: law.rolling,
            inertia: rolling::rolling_inertia(mi, ri, mj, rj),
            ktw: 0.0,
            ctw: 0.0,
            twist_cap: 0.0,
        }
        .with_twist(law, ri, mi, rj, mj)
    }

    /// Whether the pair resists twisting ([`twisting`]).
    #[inline]
    pub fn twists(&self) -> bool {
        self.ktw > 0.0
    }

    /// Fills the twisting constants when the law has them.
    fn with_twist(mut self, law: &Law, ri: f64, mi: f64, rj: f64, mj: f64) -> PairConst {
        if law.g_twist > 0.0 {
            self.ktw = twisting::stiffness_coefficient(law.g_twist, self.r_star);
            let inertia = twisting::twist_inertia(mi, ri, mj, rj);
            self.ctw = law.damp * (self.ktw * inertia).sqrt();
            self.twist_cap = twisting::cap_coefficient(law.mu, self.r_star);
        }
        self
    }
}

/// One body of a contact as the kernel sees it (a wall is [`Kin::WALL`]).
#[derive(Debug, Clone, Copy)]
pub struct Kin {
    /// Velocity, m/s.
    pub v: V3,
    /// Angular velocity, rad/s.
    pub w: V3,
    /// Distance from the body's centre to the contact point, m (the radius; 0 for a wall).
    pub lever: f64,
}

impl Kin {
    /// A fixed wall: at rest, with no lever arm (it takes no torque).
    pub const WALL: Kin = Kin { v: V3::new(0.0, 0.0, 0.0), w: V3::new(0.0, 0.0, 0.0), lever: 0.0 };
}

/// A contact's history springs, which [`evaluate`] advances in place.
#[derive(Debug)]
pub struct Springs<'a> {
    /// Tangential spring ξ, m.
    pub xi: &'a mut [f64; 3],
    /// Relative rotation θ, rad: its part in the tangent plane is the EPSD rolling spring, its
    /// part along n the twist (left as it is when the pair has neither).
    pub theta: &'a mut [f64; 3],
}

/// Result of one contact evaluation.
#[derive(Debug, Clone, Copy)]
pub struct ContactOut {
    /// Force on i, N.
    pub f: V3,
    /// Torque on i, N·m.
    pub ti: V3,
    /// Torque on j, N·m.
    pub tj: V3,
}

/// Evaluates one contact of overlap `overlap` (> 0, m) along the unit normal `n` from i to
/// j, advancing its history `springs` over the step `dt` (s).
#[inline(always)]
pub fn evaluate(pc: &PairConst, n: V3, overlap: f64, i: &Kin, j: &Kin, springs: Springs, dt: f64) -> ContactOut {
    let Springs { xi, theta } = springs;
    let (wi, ri) = (i.w, i.lever);
    // Velocity of i's contact point relative to j's.
    let v_rel = i.v - j.v + wi.cross(&(n * ri)) + j.w.cross(&(n * j.lever));
    let vn = v_rel.dot(&n); // approach speed, > 0 when closing
    let vt = v_rel - n * vn;
    let s = overlap.sqrt();
    let q = s.sqrt();
    // No tension (written as a select, which the lane kernel repeats bit for bit).
    let fn_raw = pc.kn * overlap * s + pc.cn * q * vn;
    let fn_n = if fn_raw > 0.0 { fn_raw } else { 0.0 };

    let st = pc.kt * s;
    let mut x = tangential::rotate_into_plane(*xi, [n.x, n.y, n.z]);
    x[0] += vt.x * dt;
    x[1] += vt.y * dt;
    x[2] += vt.z * dt;
    let ft = tangential::mindlin_force(&mut x, [vt.x, vt.y, vt.z], st, pc.ct * q, pc.mu * fn_n);
    *xi = x;
    let ft = V3::new(ft[0], ft[1], ft[2]);
    let f = ft - n * fn_n;
    let c = n.cross(&ft);
    let mut ti = c * ri;
    let mut tj = c * j.lever;
    resist_turning(pc, n, (wi - j.w, overlap, fn_n), (ri, j.lever), theta, (&mut ti, &mut tj), dt);
    ContactOut { f, ti, tj }
}

/// Rolling and twisting resistance of one contact, added to the torques `ti`, `tj` (N·m) of i
/// and j: the relative angular velocity `w_rel` (rad/s, i less j), overlap (m) and normal force
/// `fn_n` (N) of the contact along the unit normal `n`, the bodies' lever arms (m; 0 for a
/// wall, which takes no torque) for the CDT torque, and the stored relative rotation `theta`
/// (rad: the EPSD spring in the tangent plane, the twist along n), advanced over `dt` (s). One
/// function for the sphere kernel and the manifold law, so that both resist turning alike.
#[inline(always)]
pub(super) fn resist_turning(
    pc: &PairConst,
    n: V3,
    (w_rel, overlap, fn_n): (V3, f64, f64),
    (li, lj): (f64, f64),
    theta: &mut [f64; 3],
    (ti, tj): (&mut V3, &mut V3),
    dt: f64,
) {
    // The twist, read before the rolling spring replaces θ.
    let phi = if pc.twists() { twisting::split(*theta, [n.x, n.y, n.z]).1 } else { 0.0 };
    match pc.rolling {
        RollingModel::None => {}
        RollingModel::Cdt => {
            let w_roll = w_rel - n * w_rel.dot(&n);
            let m = rolling::cdt_torque(pc.mu_r, fn_n, 1.0, [w_roll.x, w_roll.y, w_roll.z]);
            let m = V3::new(m[0], m[1], m[2]);
            *ti += m * li;
            *tj -= m * lj;
        }
        RollingModel::Epsd => {
            let w_roll = w_rel - n * w_rel.dot(&n);
            let mut th = twisting::rolling_part(*theta, [n.x, n.y, n.z], pc.twists());
            th[0] += w_roll.x * dt;
            th[1] += w_roll.y * dt;
            th[2] += w_roll.z * dt;
            let kr = rolling::epsd_stiffness(pc.sn * overlap.sqrt(), pc.mu_r, pc.r_star);
            let cap = pc.mu_r * pc.r_star * fn_n;
            let m = rolling::epsd_torque(&mut th, kr, cap, pc.inertia, [w_roll.x, w_roll.y, w_roll.z]);
            *theta = th;
            let m = V3::new(m[0], m[1], m[2]);
            *ti += m;
            *tj -= m;
        }
    }
    if pc.twists() {
        let (phi, m) = twisting::step(pc, phi, w_rel.dot(&n), overlap, fn_n, dt);
        let rolled = if pc.rolling == RollingModel::Epsd { *theta } else { [0.0; 3] };
        *theta = twisting::join(rolled, phi, [n.x, n.y, n.z]);
        *ti += n * m;
        *tj -= n * m;
    }
}
