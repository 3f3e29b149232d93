//! Critical time steps: the Rayleigh step for explicit soft-sphere DEM, and the stability of
//! the stiffest normal contact under the engines' explicit scheme.
//!
//! T_R = π R √(ρ/G) / (0.1631 ν + 0.8766) (Li et al. 2005; Thornton 2015), for the smallest
//! particle. The explicit sphere engine is stable only below it (practice: 0.1 to 0.3 T_R).
//! T_R does not see the mass a contact moves: a hull's vertex contact moves up to 1/κ of the
//! body's mass (its lever factor, [`crate::shape::lever`]), so at the same step it vibrates √κ
//! times faster than a ball's. [`normal_stability`] compares ω dt of a pair's stiffest normal
//! contact with the scheme's limit.

use super::Material;

/// Rayleigh critical step of a sphere of radius `radius_m` of a material, s.
///
/// ```
/// use hopper_dem::material::{Material, timestep::rayleigh_step_s};
/// let coke = Material { density_kg_per_m3: 1000.0, shear_modulus_pa: 1.0e9, poisson: 0.25 };
/// let t = rayleigh_step_s(0.75e-3, &coke);
/// assert!((t - 2.5685e-6).abs() < 1e-9);
/// ```
pub fn rayleigh_step_s(radius_m: f64, m: &Material) -> f64 {
    std::f64::consts::PI * radius_m * (m.density_kg_per_m3 / m.shear_modulus_pa).sqrt() / (0.1631 * m.poisson + 0.8766)
}

/// Shear modulus at which the Rayleigh step of this sphere equals `dt_s`, Pa
/// (T_R ∝ G^{-1/2}, so G = G₀ (T_R/dt)²).
pub fn shear_modulus_for_step_pa(radius_m: f64, m: &Material, dt_s: f64) -> f64 {
    let t = rayleigh_step_s(radius_m, m);
    m.shear_modulus_pa * (t / dt_s).powi(2)
}

/// The explicit stability of the stiffest normal contact of a pair, at its peak overlap.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct NormalStability {
    /// Peak overlap of a head-on impact at the given speed, m.
    pub peak_overlap_m: f64,
    /// ω dt of the contact at that overlap with the lightest effective mass, dimensionless.
    pub omega_dt: f64,
    /// The scheme's limit on ω dt at the law's damping ratio, dimensionless.
    pub limit: f64,
    /// omega_dt / limit: above 1 the contact's vibration grows step by step.
    pub ratio: f64,
}

/// The largest ω dt of the velocity-Verlet step (half kick, drift, forces with the
/// half-kicked velocities, half kick) under which a spring-dashpot of damping ratio `zeta`
/// does not grow: 2 (√(1 + ζ²) − ζ).
///
/// With u the half-step velocities, the step is u' = (1 − 2ζΩ) u − Ω X, X' = X + Ω u'
/// (X = ω x, Ω = ω dt): trace 2 − Ω² − 2ζΩ, determinant 1 − 2ζΩ, and the Jury conditions give
/// Ω ≤ 2 (√(1 + ζ²) − ζ) (the tighter one for ζ < 1) and Ω ≤ 1/ζ.
pub fn explicit_limit(zeta: f64) -> f64 {
    (2.0 * ((1.0 + zeta * zeta).sqrt() - zeta)).min(if zeta > 0.0 { 1.0 / zeta } else { f64::INFINITY })
}

/// One body of a contact, as the stability bound sees it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Body {
    /// Equivalent radius, m.
    pub radius_m: f64,
    /// Mass, kg (`f64::INFINITY` for a wall).
    pub mass_kg: f64,
    /// Lever factor κ ([`crate::shape::lever`]; 1 for a ball).
    pub lever: f64,
}

impl Body {
    /// A wall: infinite radius and mass.
    pub const WALL: Body = Body { radius_m: f64::INFINITY, mass_kg: f64::INFINITY, lever: 1.0 };
}

/// Stability of the normal law of `law` for bodies `i` and `j` meeting head-on at `speed`
/// (m/s), at step `dt_s`.
///
/// The peak overlap of a Hertz impact is δ = (15 m* v² / (16 E* √R*))^{2/5}; there the
/// stiffness is S_n = 2 E* √(R* δ), and the lightest mass it moves 1/m_eff = κ_i/m_i +
/// κ_j/m_j, so ω = √(S_n / m_eff). The dashpot γ = -2√(5/6) β √(S_n m_eff) has damping ratio
/// ζ = -√(5/6) β. Only the normal mode is bounded here: the tangential force is capped by
/// Coulomb friction, so an excess there makes it chatter at the cap instead of growing.
pub fn normal_stability(law: &super::PairLaw, i: Body, j: Body, speed: f64, dt_s: f64) -> NormalStability {
    let r_star = super::mixing::effective_radius(i.radius_m, j.radius_m);
    let m_star = super::mixing::effective_mass(i.mass_kg, j.mass_kg);
    let peak = (15.0 * m_star * speed * speed / (16.0 * law.e_star_pa * r_star.sqrt())).powf(0.4);
    let s_n = super::normal::normal_stiffness_n_per_m(law.e_star_pa, r_star, peak);
    let inv_eff = i.lever / i.mass_kg + j.lever / j.mass_kg;
    let omega_dt = (s_n * inv_eff).sqrt() * dt_s;
    let limit = explicit_limit(-(5.0f64 / 6.0).sqrt() * law.beta);
    NormalStability { peak_overlap_m: peak, omega_dt, limit, ratio: omega_dt / limit }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Steps of the damped oscillator x'' = -ω² x - 2ζω x' by the engines' scheme, from x = 1;
    /// returns |x| + |v|/ω after `n` steps.
    fn kdk(omega_dt: f64, zeta: f64, n: usize) -> f64 {
        let (omega, dt) = (1.0, omega_dt);
        let (mut x, mut v) = (1.0f64, 0.0f64);
        let accel = |x: f64, v: f64| -omega * omega * x - 2.0 * zeta * omega * v;
        let mut a = accel(x, v);
        for _ in 0..n {
            if x.abs() > 1e6 {
                break;
            }
            v += 0.5 * dt * a;
            x += dt * v;
            a = accel(x, v);
            v += 0.5 * dt * a;
        }
        x.abs() + v.abs() / omega
    }

    #[test]
    fn the_explicit_limit_is_where_the_scheme_starts_to_grow() {
        // Just below the limit the amplitude decays over 2000 steps, just above it grows: the
        // margin (±2%) is far wider than the round-off, and growth at +2% is by orders of
        // magnitude over that many steps.
        for zeta in [0.0, 0.1, 0.275, 0.5, 0.667, 0.9] {
            let l = explicit_limit(zeta);
            let below = kdk(0.98 * l, zeta, 2000);
            let above = kdk(1.02 * l, zeta, 2000);
            assert!(below < 2.5, "zeta {zeta}: below the limit {l} it grew to {below}");
            assert!(above > 1e3, "zeta {zeta}: above the limit {l} it stayed at {above}");
        }
        assert!((explicit_limit(0.0) - 2.0).abs() < 1e-15);
    }

    #[test]
    fn the_peak_overlap_stores_the_impact_energy() {
        // 8/15 E* √R* δ^{5/2} (the Hertz energy at the peak) equals ½ m* v².
        let coke = Material { density_kg_per_m3: 1000.0, shear_modulus_pa: 2.0e6, poisson: 0.25 };
        let law = super::super::PairLaw::new(&coke, &coke, 0.45, 0.5, 0.0, super::super::RollingModel::None);
        let (r, m) = (1.5e-3, 1.4137e-5);
        let ball = Body { radius_m: r, mass_kg: m, lever: 1.0 };
        let s = normal_stability(&law, ball, ball, 2.4, 2.3e-5);
        let energy = 8.0 / 15.0 * law.e_star_pa * (0.5 * r).sqrt() * s.peak_overlap_m.powf(2.5);
        let kinetic = 0.5 * (0.5 * m) * 2.4 * 2.4;
        assert!((energy / kinetic - 1.0).abs() < 1e-12, "{energy} {kinetic}");
        // A lever factor κ on both bodies makes ω √κ times larger.
        let hull = Body { lever: 4.0, ..ball };
        let k = normal_stability(&law, hull, hull, 2.4, 2.3e-5);
        assert!((k.omega_dt / s.omega_dt - 2.0).abs() < 1e-12);
    }
}
