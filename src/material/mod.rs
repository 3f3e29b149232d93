//! Contact laws and material-pair parameters: pure functions and plain data, no engine types.
//!
//! A contact between bodies i and j combines a normal law (`normal`, Hertz with calibrated
//! viscous damping), a tangential law (`tangential`, Mindlin no-slip spring with history and a
//! Coulomb cap) and a rolling law (`rolling`, CDT or EPSD). `mixing` holds the effective
//! quantities E*, G*, R*, m*; `timestep` the Rayleigh critical step.

pub mod contact;
pub mod manifold;
pub mod mixing;
pub mod normal;
pub mod rolling;
pub mod tangential;
pub mod timestep;

/// Rolling-resistance model.
#[derive(Debug, Clone, Copy, serde::Serialize, serde::Deserialize, PartialEq, Eq, Default)]
pub enum RollingModel {
    /// Constant directional torque (Zhou et al. 1999).
    Cdt,
    /// Elastic-plastic spring-dashpot (Ai et al. 2011).
    #[default]
    Epsd,
    /// No rolling resistance.
    None,
}

/// A material's bulk properties, SI.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Material {
    /// Density, kg/m³.
    pub density_kg_per_m3: f64,
    /// Shear modulus G, Pa.
    pub shear_modulus_pa: f64,
    /// Poisson's ratio ν, dimensionless.
    pub poisson: f64,
}

impl Material {
    /// Young's modulus E = 2G(1+ν), Pa.
    pub fn youngs_modulus_pa(&self) -> f64 {
        2.0 * self.shear_modulus_pa * (1.0 + self.poisson)
    }
}

/// Everything a contact law needs about one material pair, precomputed once per scene.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PairLaw {
    /// Effective Young's modulus E*, Pa.
    pub e_star_pa: f64,
    /// Effective shear modulus G*, Pa.
    pub g_star_pa: f64,
    /// Input coefficient of restitution, dimensionless.
    pub restitution: f64,
    /// Damping coefficient β used in the law, dimensionless (≤ 0), calibrated so that a Hertz
    /// contact without tension rebounds at `restitution`.
    pub beta: f64,
    /// Coulomb friction coefficient μ, dimensionless.
    pub friction: f64,
    /// Rolling friction coefficient μ_r, dimensionless.
    pub rolling_friction: f64,
    /// Rolling model for this pair (`None` when μ_r = 0).
    pub rolling: RollingModel,
}

impl PairLaw {
    /// Builds the law of a material pair from the two materials and the pair's coefficients.
    pub fn new(
        a: &Material,
        b: &Material,
        restitution: f64,
        friction: f64,
        rolling_friction: f64,
        rolling: RollingModel,
    ) -> PairLaw {
        let rolling = if rolling_friction > 0.0 { rolling } else { RollingModel::None };
        PairLaw {
            e_star_pa: mixing::effective_youngs_modulus(a, b),
            g_star_pa: mixing::effective_shear_modulus(a, b),
            restitution,
            beta: normal::calibrated_beta(restitution),
            friction,
            rolling_friction,
            rolling,
        }
    }
}
