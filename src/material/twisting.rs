//! Twisting resistance: the torsion of a Hertz contact patch about its normal.
//!
//! A contact of radius a = √(R* δ) resists a relative spin ω_n = (ω_i - ω_j)·n about its
//! normal with the torsional stiffness of a circular patch that does not slip,
//! k_τ = 16/3 G_τ a³ with G_τ = (1/G_i + 1/G_j)⁻¹, and slips at the torque Coulomb friction
//! gives under the Hertz pressure, M_max = 3π/16 μ F_n a (Lubkin 1951; Johnson 1985 §7.4).
//! The spring acts on the accumulated twist φ (φ += ω_n dt), M = -k_τ φ - c_τ ω_n, with the
//! dashpot of the tangential law's damping ratio, c_τ = -2√(5/6) β √(k_τ I_τ), I_τ = (1/I_i +
//! 1/I_j)⁻¹ the pair's inertia about n (spheres of the pair's radii and masses, 0.4 m R²).
//! |M| is capped at M_max; on slip the spring is reset to the cap along the torque, as the
//! Mindlin spring is ([`super::tangential`]). A linear spring up to full slip is Mindlin's
//! simplification of the tangential law applied to torsion: Lubkin's exact curve softens
//! as a slip annulus grows, and meets the same limit.
//!
//! Without it nothing resists a spin about the normal of a single point: the spin neither
//! slides the point nor rolls it. A hull standing on one vertex then spins on like a top.
//!
//! The twist φ is kept as the component along n of the stored relative rotation θ, whose part
//! in the tangent plane is the EPSD rolling spring (zero under the other rolling models); so
//! twisting adds nothing to a contact's history or to the checkpoints, and a pair that twists
//! goes through the scalar kernel, which keeps θ. Each step splits θ along the current normal;
//! the split keeps |θ| and, as the normal turns by α within a step, moves a fraction of order α
//! between the two parts.

use super::contact::PairConst;

/// How a contact resists a relative spin about its normal.
#[derive(Debug, Clone, Copy, serde::Serialize, serde::Deserialize, PartialEq, Eq, Default)]
pub enum TwistingModel {
    /// No twisting resistance (as LIGGGHTS' rolling models with `torsionTorque off`).
    #[default]
    None,
    /// Torsion of the Hertz contact patch: stiffness 16/3 G_τ a³, slip at 3π/16 μ F_n a.
    Patch,
}

/// The twist modulus G_τ = (1/G_i + 1/G_j)⁻¹ of two shear moduli, Pa (a rigid wall has an
/// infinite one).
pub fn twist_modulus_pa(gi_pa: f64, gj_pa: f64) -> f64 {
    1.0 / (1.0 / gi_pa + 1.0 / gj_pa)
}

/// k_τ per δ^{3/2}: 16/3 G_τ R*^{3/2}, N·m/(rad·m^{3/2}).
pub fn stiffness_coefficient(g_twist_pa: f64, r_star_m: f64) -> f64 {
    16.0 / 3.0 * g_twist_pa * r_star_m * r_star_m.sqrt()
}

/// Full-slip torque per normal force and per √δ: 3π/16 μ √R*, m^{1/2}.
pub fn cap_coefficient(mu: f64, r_star_m: f64) -> f64 {
    3.0 * std::f64::consts::PI / 16.0 * mu * r_star_m.sqrt()
}

/// The pair's inertia about the normal I_τ, kg·m²: [1/(0.4 m_i R_i²) + 1/(0.4 m_j R_j²)]⁻¹;
/// pass `f64::INFINITY` as m_j for a wall.
pub fn twist_inertia(mi: f64, ri: f64, mj: f64, rj: f64) -> f64 {
    super::rolling::in_series(0.4, mi, ri, mj, rj)
}

/// Splits a stored relative rotation θ (rad) along the unit normal `n` into its part in the
/// tangent plane and its twist about `n`.
#[inline]
pub fn split(theta: [f64; 3], n: [f64; 3]) -> ([f64; 3], f64) {
    let phi = theta[0] * n[0] + theta[1] * n[1] + theta[2] * n[2];
    ([theta[0] - phi * n[0], theta[1] - phi * n[1], theta[2] - phi * n[2]], phi)
}

/// The part of a stored relative rotation θ (rad) that the EPSD rolling spring acts on, in
/// the plane normal to `n`: θ less its twist when the pair twists, else θ turned into the
/// plane with its length kept ([`super::tangential::rotate_into_plane`]).
#[inline]
pub fn rolling_part(theta: [f64; 3], n: [f64; 3], twist: bool) -> [f64; 3] {
    if twist {
        split(theta, n).0
    } else {
        super::tangential::rotate_into_plane(theta, n)
    }
}

/// θ from its rolling part `rolled` (normal to `n`) and its twist `phi`, rad.
#[inline]
pub fn join(rolled: [f64; 3], phi: f64, n: [f64; 3]) -> [f64; 3] {
    [rolled[0] + phi * n[0], rolled[1] + phi * n[1], rolled[2] + phi * n[2]]
}

/// One twisting step of a contact with constants `pc` (it twists): `phi` the twist read
/// from θ before the step (rad), `w_n` the relative spin (ω_i - ω_j)·n (rad/s), `overlap` δ
/// (m), `fn_n` the normal force (N), `dt` the step (s). Returns the new twist (rad) and the
/// torque on i about n (N·m); j takes its opposite.
#[inline]
pub fn step(pc: &PairConst, phi: f64, w_n: f64, overlap: f64, fn_n: f64, dt: f64) -> (f64, f64) {
    let s = overlap.sqrt();
    let mut phi = phi + w_n * dt;
    let k = pc.ktw * overlap * s;
    let c = pc.ctw * s * s.sqrt();
    let m = torque(&mut phi, k, c, pc.twist_cap * fn_n * s, w_n);
    (phi, m)
}

/// One twisting update: `phi` is the twist (rad, already advanced by ω_n dt), `k` the
/// stiffness k_τ (N·m/rad), `c` the dashpot c_τ (N·m·s/rad), `cap` M_max (N·m), `w_n` the
/// relative spin about n (rad/s). Returns the torque on body i about n, N·m, and resets `phi`
/// on slip.
#[inline]
pub fn torque(phi: &mut f64, k: f64, c: f64, cap: f64, w_n: f64) -> f64 {
    let m = -k * *phi - c * w_n;
    if m.abs() > cap {
        let m = cap.copysign(m);
        if k > 0.0 {
            *phi = -m / k;
        }
        m
    } else {
        m
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The full-slip torque is the integral of μ p(r) r over the Hertz pressure p = p0 √(1 -
    /// r²/a²), with F_n = 2/3 π a² p0. With r = a sin t the integrand is 2π μ p0 a³ sin²t cos²t
    /// on [0, π/2], smooth and periodic, so a midpoint sum of 200 points is exact to round-off
    /// (1e-12 relative asked) and gives 3π/16 μ F_n a.
    #[test]
    fn the_cap_is_coulomb_friction_under_the_hertz_pressure() {
        let (mu, r_star, overlap): (f64, f64, f64) = (0.4, 3e-3, 2e-6);
        let a = (r_star * overlap).sqrt();
        let p0 = 1.0e6;
        let pi = std::f64::consts::PI;
        let f_n = 2.0 / 3.0 * pi * a * a * p0;
        let points = 200;
        let dt = 0.5 * pi / points as f64;
        let m: f64 = (0..points)
            .map(|k| {
                let t = (k as f64 + 0.5) * dt;
                let (r, dr) = (a * t.sin(), a * t.cos() * dt);
                mu * p0 * (1.0 - r * r / (a * a)).max(0.0).sqrt() * r * 2.0 * pi * r * dr
            })
            .sum();
        let cap = cap_coefficient(mu, r_star) * f_n * overlap.sqrt();
        assert!((m - cap).abs() < 1e-12 * cap, "{m} vs {cap}");
    }

    /// Below the cap the torque is the spring's and its dashpot's; above it, the cap with the
    /// torque's sign, and the spring then holds exactly the cap.
    #[test]
    fn the_spring_slips_at_the_cap() {
        let (k, c) = (2.0, 0.25);
        let mut phi = 0.5;
        assert_eq!(torque(&mut phi, k, c, 10.0, 2.0), -1.5);
        assert_eq!(phi, 0.5);
        let mut phi = -4.0;
        assert_eq!(torque(&mut phi, k, c, 1.5, 0.0), 1.5);
        assert_eq!(-k * phi, 1.5);
    }

    /// The split keeps the whole rotation: θ = t + φ n with t normal to n.
    #[test]
    fn the_split_is_exact() {
        let n = [0.6, 0.0, 0.8];
        let (t, phi) = split([0.1, -0.2, 0.3], n);
        assert!((t[0] * n[0] + t[1] * n[1] + t[2] * n[2]).abs() < 1e-17);
        for (k, want) in [0.1, -0.2, 0.3].iter().enumerate() {
            assert!((t[k] + phi * n[k] - want).abs() < 1e-17);
        }
    }
}
