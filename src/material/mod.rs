//! Contact laws and material-pair parameters: pure functions and plain data, no engine types.
//!
//! A contact between bodies i and j combines a normal law (`normal`, Hertz with calibrated
//! viscous damping), a tangential law (`tangential`, Mindlin no-slip spring with history and a
//! Coulomb cap), a rolling law (`rolling`, CDT or EPSD) and, when a scene asks, a twisting law
//! (`twisting`, the torsion of the Hertz patch). `mixing` holds the effective
//! quantities E*, G*, R*, m*; `timestep` the Rayleigh critical step.

pub mod contact;
pub mod manifold;
pub mod mixing;
pub mod normal;
pub mod rolling;
pub mod tangential;
pub mod timestep;
pub mod twisting;

pub use twisting::TwistingModel;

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
    /// Twist modulus G_τ = (1/G_a + 1/G_b)⁻¹ of the pair, Pa, when the pair resists twisting
    /// ([`twisting`]); 0 otherwise.
    pub g_twist_pa: f64,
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
            g_twist_pa: 0.0,
        }
    }

    /// The same law resisting twisting under `model` (left without it when the pair has no
    /// friction, whose cap would be zero).
    pub fn with_twisting(mut self, a: &Material, b: &Material, model: TwistingModel) -> PairLaw {
        self.g_twist_pa = match model {
            TwistingModel::Patch if self.friction > 0.0 => {
                twisting::twist_modulus_pa(a.shear_modulus_pa, b.shear_modulus_pa)
            }
            _ => 0.0,
        };
        self
    }
}
