//! Effective (pair) quantities of Hertz-Mindlin contact mechanics.
//!
//! Standard definitions (Johnson 1985, *Contact Mechanics*; Di Renzo & Di Maio 2004):
//! R* = RiRj/(Ri+Rj), m* = mimj/(mi+mj), 1/E* = (1-νi²)/Ei + (1-νj²)/Ej,
//! 1/G* = (2-νi)/Gi + (2-νj)/Gj. A wall has infinite radius and mass: R* = Ri, m* = mi.

use super::Material;

/// Effective Young's modulus E*, Pa: 1/E* = (1-νa²)/Ea + (1-νb²)/Eb.
///
/// ```
/// use hopper_dem::material::{Material, mixing::effective_youngs_modulus};
/// let m = Material { density_kg_per_m3: 1000.0, shear_modulus_pa: 1.0e7, poisson: 0.25 };
/// // E = 2.5e7; E* = E / (2 (1 - 0.0625))
/// assert!((effective_youngs_modulus(&m, &m) - 2.5e7 / 1.875).abs() < 1e-3);
/// ```
pub fn effective_youngs_modulus(a: &Material, b: &Material) -> f64 {
    let inv =
        (1.0 - a.poisson * a.poisson) / a.youngs_modulus_pa() + (1.0 - b.poisson * b.poisson) / b.youngs_modulus_pa();
    1.0 / inv
}

/// Effective shear modulus G*, Pa: 1/G* = (2-νa)/Ga + (2-νb)/Gb.
pub fn effective_shear_modulus(a: &Material, b: &Material) -> f64 {
    let inv = (2.0 - a.poisson) / a.shear_modulus_pa + (2.0 - b.poisson) / b.shear_modulus_pa;
    1.0 / inv
}

/// Effective radius R*, m; pass `f64::INFINITY` for a wall.
pub fn effective_radius(ri_m: f64, rj_m: f64) -> f64 {
    if rj_m.is_infinite() {
        ri_m
    } else if ri_m.is_infinite() {
        rj_m
    } else {
        ri_m * rj_m / (ri_m + rj_m)
    }
}

/// Effective mass m*, kg; pass `f64::INFINITY` for a wall.
pub fn effective_mass(mi_kg: f64, mj_kg: f64) -> f64 {
    effective_radius(mi_kg, mj_kg)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wall_limits_are_the_particle_values() {
        assert_eq!(effective_radius(1.5e-3, f64::INFINITY), 1.5e-3);
        assert_eq!(effective_mass(2.0, f64::INFINITY), 2.0);
        assert!((effective_radius(1.0, 1.0) - 0.5).abs() < 1e-15);
    }
}
