//! Critical time steps: the Rayleigh step for explicit soft-sphere DEM.
//!
//! T_R = π R √(ρ/G) / (0.1631 ν + 0.8766) (Li et al. 2005; Thornton 2015), for the smallest
//! particle. The explicit sphere engine is stable only below it (practice: 0.1 to 0.3 T_R).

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
