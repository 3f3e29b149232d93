//! Rolling resistance: constant directional torque (CDT) and elastic-plastic spring-dashpot
//! (EPSD).
//!
//! CDT (Zhou et al. 1999, model A of Ai et al. 2011): M_r,i = -μ_r F_n R_i ω̂_rel, with
//! ω_rel = ω_i - ω_j, applied to each body with its own lever arm R_i (`docs/DESIGN.md`). It chatters
//! at rest because ω̂ flips; use EPSD for static beds.
//! EPSD (Ai et al. 2011, model C, as LIGGGHTS `epsd`): a rolling spring k_r = 2.25 S_n μ_r² R*²
//! on the accumulated relative rotation, M_k = -k_r θ_r, capped at μ_r R* F_n (the plastic
//! limit; on reaching it the spring is reset to the cap), plus a viscous torque
//! M_d = -η_r 2√(I_r k_r) ω_r in the elastic regime only (f = 0 at the limit), with
//! η_r = 0.3 and I_r = [1/(I_i + m_i R_i²) + 1/(I_j + m_j R_j²)]⁻¹. The dashpot damps the
//! rocking of resting grains, so beds come to rest without chatter.

/// CDT torque on body i (N·m), for the relative angular velocity ω_i - ω_j.
#[inline]
pub fn cdt_torque(mu_r: f64, fn_n: f64, lever_m: f64, w_rel: [f64; 3]) -> [f64; 3] {
    let w = (w_rel[0] * w_rel[0] + w_rel[1] * w_rel[1] + w_rel[2] * w_rel[2]).sqrt();
    if w <= 1.0e-12 {
        return [0.0; 3];
    }
    let s = -mu_r * fn_n * lever_m / w;
    [s * w_rel[0], s * w_rel[1], s * w_rel[2]]
}

/// EPSD rolling stiffness k_r = 2.25 S_n μ_r² R*², N·m/rad (Iwashita & Oda 1998 as used by
/// Ai et al. 2011).
#[inline]
pub fn epsd_stiffness(sn_n_per_m: f64, mu_r: f64, r_star_m: f64) -> f64 {
    2.25 * sn_n_per_m * mu_r * mu_r * r_star_m * r_star_m
}

/// Viscous damping ratio η_r of the EPSD rolling dashpot (Ai et al. 2011 recommend 0.3).
pub const EPSD_DAMPING_RATIO: f64 = 0.3;

/// Rolling inertia I_r of a pair, kg·m²: [1/(1.4 m_i R_i²) + 1/(1.4 m_j R_j²)]⁻¹ for spheres
/// (I + m R² = 1.4 m R²); pass `f64::INFINITY` as m_j for a wall.
#[inline]
pub fn rolling_inertia(mi: f64, ri: f64, mj: f64, rj: f64) -> f64 {
    in_series(1.4, mi, ri, mj, rj)
}

/// [1/(c m_i R_i²) + 1/(c m_j R_j²)]⁻¹, kg·m²: two spheres' inertias of factor `c` in series
/// (m_j infinite for a wall: the first alone).
#[inline]
pub fn in_series(c: f64, mi: f64, ri: f64, mj: f64, rj: f64) -> f64 {
    let a = c * mi * ri * ri;
    if mj.is_infinite() {
        return a;
    }
    let b = c * mj * rj * rj;
    a * b / (a + b)
}

/// One EPSD update: `theta` is the stored relative rotation (rad, rotated into the tangent
/// plane and advanced by ω_rel dt by the caller), `w_roll` the relative rolling velocity,
/// `inertia` the rolling inertia I_r. Returns the torque on body i.
#[inline]
pub fn epsd_torque(theta: &mut [f64; 3], kr: f64, cap_nm: f64, inertia: f64, w_roll: [f64; 3]) -> [f64; 3] {
    let mut m = [-kr * theta[0], -kr * theta[1], -kr * theta[2]];
    let m2 = m[0] * m[0] + m[1] * m[1] + m[2] * m[2];
    if m2 > cap_nm * cap_nm {
        let s = cap_nm / m2.sqrt();
        m = [m[0] * s, m[1] * s, m[2] * s];
        if kr > 0.0 {
            *theta = [-m[0] / kr, -m[1] / kr, -m[2] / kr];
        }
        m
    } else {
        let c = EPSD_DAMPING_RATIO * 2.0 * (inertia * kr).sqrt();
        [m[0] - c * w_roll[0], m[1] - c * w_roll[1], m[2] - c * w_roll[2]]
    }
}
