//! The serde mirror of a scene file: field names are the contract of `docs/DESIGN.md`.
//!
//! Everything here is plain data, SI units (m, kg, s, Pa), as written in the file. Unknown
//! fields are refused (`deny_unknown_fields`); meaning is checked later by `validate`.

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// A 3-vector as written in a scene file, `(x, y, z)`.
pub type Vec3 = [f64; 3];

/// A whole scene file.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, rename = "Scene")]
pub struct SceneFile {
    /// Scene name, echoed in outputs.
    pub name: String,
    /// Seed of the run's one random generator.
    #[serde(default)]
    pub seed: u64,
    /// Which engine runs the scene.
    #[serde(default)]
    pub engine: EngineChoice,
    /// Gravity, m/s².
    #[serde(default = "default_gravity")]
    pub gravity: Vec3,
    /// Time step rule.
    pub dt: TimeStep,
    /// Materials by name.
    pub materials: BTreeMap<String, MaterialSpec>,
    /// Symmetric material-pair contact parameters.
    #[serde(default)]
    pub interactions: Vec<InteractionSpec>,
    /// Rolling-resistance model for every contact.
    #[serde(default)]
    pub rolling_model: RollingModel,
    /// Twisting resistance of every contact with friction (default none).
    #[serde(default)]
    pub twisting_model: TwistingModel,
    /// Contact model of the rapier engine (the sphere engine always runs the DEM law).
    #[serde(default)]
    pub contact: ContactModel,
    /// Largest gap error that reusing a hull contact manifold from step to step may cause, as a
    /// fraction of the smallest diameter (rapier engine, DEM law; default
    /// [`crate::scene::DEFAULT_HULL_REUSE_GAP`]; 0 reuses only a pair that has not moved).
    #[serde(default)]
    pub hull_reuse_gap: Option<f64>,
    /// How the DEM law measures two hulls' overlap (rapier engine; default their penetration
    /// depth).
    #[serde(default)]
    pub hull_overlap: HullOverlap,
    /// Size classes, finest first.
    pub classes: Vec<ClassSpec>,
    /// Total charge mass when classes give mass fractions, kg.
    #[serde(default)]
    pub total_mass: Option<f64>,
    /// Walls.
    #[serde(default)]
    pub walls: Vec<WallSpec>,
    /// Particles placed one by one (verification scenes).
    #[serde(default)]
    pub particles: Vec<PlacedParticle>,
    /// Stages, run in order.
    pub stages: Vec<StageSpec>,
    /// What to measure.
    #[serde(default)]
    pub measure: MeasureSpec,
    /// What to write.
    #[serde(default)]
    pub output: OutputSpec,
    /// Verlet-list skin of the sphere engine, m (default: half the smallest diameter).
    #[serde(default)]
    pub neighbor_skin: Option<f64>,
}

impl SceneFile {
    /// Magnitude of gravity, m/s².
    pub fn gravity_m_per_s2(&self) -> f64 {
        self.gravity.iter().map(|c| c * c).sum::<f64>().sqrt()
    }
}

fn one() -> f64 {
    1.0
}

fn default_gravity() -> Vec3 {
    [0.0, 0.0, -crate::units::GRAVITY_M_PER_S2]
}

/// How the rapier engine turns contacts into forces.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default)]
pub enum ContactModel {
    /// The DEM law of the sphere engine (Hertz-Mindlin, tangential history, rolling resistance)
    /// on parry's contact manifolds, explicit: dt is bound by the Rayleigh step.
    #[default]
    Dem,
    /// Rapier's velocity-level constraint solver with the pair's friction and restitution: the
    /// fast, approximate variant (no Hertzian stiffness or contact duration, no tangential
    /// history), stable at steps set by the particles' travel alone.
    Solver,
}

/// How the rapier engine's DEM law measures the overlap of two hulls and places its points.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default)]
pub enum HullOverlap {
    /// Parry's contact manifold: the points it clips, their gaps along its normal (snapped to a
    /// face normal within 1 degree) from the current poses; δ jumps where parry's normal turns.
    Manifold,
    /// The penetration depth (the default): the least overlap over the pair's separating axes
    /// (faces of either hull, pairs of edges), from the current poses, rounded by a soft
    /// minimum where several lie near the least; its points are the vertices below those
    /// faces, or the edges' closest points. Continuously differentiable in the poses, so an
    /// elastic contact keeps its energy to the step's error; each pair keeps its candidate
    /// axes between steps (exact), so it costs no more per step than the manifold.
    #[default]
    Depth,
}

/// Engine selection.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default)]
pub enum EngineChoice {
    /// `Sphere` when every class is a sphere, else `Rapier`.
    #[default]
    Auto,
    /// The soft-sphere Hertz-Mindlin engine.
    Sphere,
    /// The polyhedral engine on Rapier.
    Rapier,
}

/// Time step rule.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
pub enum TimeStep {
    /// A fixed step, s.
    Fixed(f64),
    /// A fraction (dimensionless) of the Rayleigh step of the smallest particle.
    RayleighFraction(f64),
}

/// A material's bulk properties.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct MaterialSpec {
    /// Density, kg/m³.
    pub density: f64,
    /// Shear modulus G, Pa.
    pub shear_modulus: f64,
    /// Poisson's ratio, dimensionless.
    pub poisson: f64,
}

/// Contact parameters of one (unordered) material pair.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct InteractionSpec {
    /// First material.
    pub a: String,
    /// Second material.
    pub b: String,
    /// Coefficient of restitution, dimensionless, in (0, 1].
    pub restitution: f64,
    /// Coulomb sliding friction coefficient, dimensionless.
    pub friction: f64,
    /// Rolling friction coefficient, dimensionless.
    #[serde(default)]
    pub rolling_friction: f64,
}

/// Rolling- and twisting-resistance models (defined with the laws they select).
pub use crate::material::{RollingModel, TwistingModel};

/// One size class.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ClassSpec {
    /// Class name.
    pub name: String,
    /// Material name.
    pub material: String,
    /// Equivalent-volume diameter, m.
    pub diameter: f64,
    /// Particle shape.
    #[serde(default)]
    pub shape: ShapeSpec,
    /// Number of particles (exclusive with `mass_fraction`).
    #[serde(default)]
    pub count: Option<u64>,
    /// Mass fraction of the charge, dimensionless (exclusive with `count`).
    #[serde(default)]
    pub mass_fraction: Option<f64>,
}

/// Particle shape.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq, Default)]
pub enum ShapeSpec {
    /// A sphere.
    #[default]
    Sphere,
    /// A convex hull read from a shape file (path relative to the scene file or the working folder).
    Hull(String),
}

/// A wall.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub enum WallSpec {
    /// An infinite plane; particles stay on the side the normal points to.
    Plane {
        /// Wall name.
        name: String,
        /// Material name.
        material: String,
        /// A point of the plane, m.
        point: Vec3,
        /// Normal, pointing to the particles' side.
        normal: Vec3,
    },
    /// An axis-aligned box; particles stay inside.
    Box {
        /// Wall name.
        name: String,
        /// Material name.
        material: String,
        /// Lower corner, m.
        min: Vec3,
        /// Upper corner, m.
        max: Vec3,
        /// Leave the top face (z = max) out.
        #[serde(default)]
        open_top: bool,
    },
    /// The side of a vertical cylinder about the z axis.
    Cylinder {
        /// Wall name.
        name: String,
        /// Material name.
        material: String,
        /// Radius, m.
        radius: f64,
        /// Lower end, m.
        z_min: f64,
        /// Upper end, m.
        z_max: f64,
    },
    /// The side of a cone frustum about the z axis.
    Cone {
        /// Wall name.
        name: String,
        /// Material name.
        material: String,
        /// Height of the lower rim, m.
        z_bottom: f64,
        /// Radius of the lower rim, m.
        r_bottom: f64,
        /// Height of the upper rim, m.
        z_top: f64,
        /// Radius of the upper rim, m.
        r_top: f64,
    },
    /// A flat disk (a gate or floor), optionally with a central hole.
    Disk {
        /// Wall name.
        name: String,
        /// Material name.
        material: String,
        /// Centre, m.
        center: Vec3,
        /// Normal (either side is solid).
        normal: Vec3,
        /// Outer radius, m.
        radius: f64,
        /// Radius of a central hole, m.
        #[serde(default)]
        hole_radius: Option<f64>,
    },
    /// A Paul Wurth type top hopper: a cylinder over a cone frustum with a central outlet,
    /// closed by a gate. Expands at load into `NAME.bin` (Cylinder), `NAME.cone` (Cone) and
    /// `NAME.gate` (Disk); open `NAME.gate` to discharge.
    PwHopper {
        /// Group name (prefix of the three walls).
        name: String,
        /// Material of the cylinder and cone.
        material: String,
        /// Material of the gate.
        gate_material: String,
        /// Inner diameter of the cylinder, m.
        diameter: f64,
        /// Height of the cylinder above the cone, m.
        cylinder_height: f64,
        /// Cone half-angle from the vertical, degrees.
        cone_half_angle_deg: f64,
        /// Outlet diameter, m.
        outlet_diameter: f64,
        /// Height of the outlet (and gate), m.
        #[serde(default)]
        z_outlet: f64,
    },
    /// A triangle mesh read from an STL file (binary or ASCII), scaled then offset.
    Mesh {
        /// Wall name.
        name: String,
        /// Material name.
        material: String,
        /// STL file path, relative to the scene file.
        file: String,
        /// Factor from the file's units to m (e.g. 0.001 for a CAD file in mm).
        #[serde(default = "one")]
        scale: f64,
        /// Added to every vertex after scaling, m.
        #[serde(default)]
        offset: Vec3,
        /// The triangles, read when the scene is loaded (not part of the file).
        #[serde(skip)]
        data: Option<std::sync::Arc<crate::geometry::mesh::MeshData>>,
    },
}

impl WallSpec {
    /// The wall's name.
    pub fn name(&self) -> &str {
        match self {
            WallSpec::Plane { name, .. }
            | WallSpec::Box { name, .. }
            | WallSpec::Cylinder { name, .. }
            | WallSpec::Cone { name, .. }
            | WallSpec::Disk { name, .. }
            | WallSpec::PwHopper { name, .. }
            | WallSpec::Mesh { name, .. } => name,
        }
    }

    /// The wall's material name.
    pub fn material(&self) -> &str {
        match self {
            WallSpec::Plane { material, .. }
            | WallSpec::Box { material, .. }
            | WallSpec::Cylinder { material, .. }
            | WallSpec::Cone { material, .. }
            | WallSpec::Disk { material, .. }
            | WallSpec::PwHopper { material, .. }
            | WallSpec::Mesh { material, .. } => material,
        }
    }

    /// The variant's name as written in a scene file.
    pub fn kind(&self) -> &'static str {
        match self {
            WallSpec::Plane { .. } => "Plane",
            WallSpec::Box { .. } => "Box",
            WallSpec::Cylinder { .. } => "Cylinder",
            WallSpec::Cone { .. } => "Cone",
            WallSpec::Disk { .. } => "Disk",
            WallSpec::PwHopper { .. } => "PwHopper",
            WallSpec::Mesh { .. } => "Mesh",
        }
    }

    /// The primitives a wall group stands for (a primitive stands for itself).
    pub fn expand(&self) -> Vec<WallSpec> {
        let WallSpec::PwHopper {
            name,
            material,
            gate_material,
            diameter,
            cylinder_height,
            cone_half_angle_deg,
            outlet_diameter,
            z_outlet,
        } = self
        else {
            return vec![self.clone()];
        };
        let (r_top, r_out) = (0.5 * diameter, 0.5 * outlet_diameter);
        let z_top = z_outlet + (r_top - r_out) / cone_half_angle_deg.to_radians().tan();
        vec![
            WallSpec::Cylinder {
                name: format!("{name}.bin"),
                material: material.clone(),
                radius: r_top,
                z_min: z_top,
                z_max: z_top + cylinder_height,
            },
            WallSpec::Cone {
                name: format!("{name}.cone"),
                material: material.clone(),
                z_bottom: *z_outlet,
                r_bottom: r_out,
                z_top,
                r_top,
            },
            WallSpec::Disk {
                name: format!("{name}.gate"),
                material: gate_material.clone(),
                center: [0.0, 0.0, *z_outlet],
                normal: [0.0, 0.0, 1.0],
                radius: r_out + 0.25 * (r_top - r_out),
                hole_radius: None,
            },
        ]
    }
}

/// One particle placed by hand.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PlacedParticle {
    /// Class name.
    pub class: String,
    /// Centre, m.
    pub position: Vec3,
    /// Velocity, m/s.
    #[serde(default)]
    pub velocity: Vec3,
    /// Angular velocity, rad/s.
    #[serde(default)]
    pub angular_velocity: Vec3,
}

/// One stage of a run.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub enum StageSpec {
    /// Insert the classes' particles.
    Fill {
        /// Where particles come from.
        source: FillSource,
        /// Longest time the stage may take, s (default: long enough for the source).
        #[serde(default)]
        max_time: Option<f64>,
    },
    /// Let the charge come to rest.
    Settle {
        /// The rest criterion.
        until: SettleUntil,
        /// Longest time the stage may take, s.
        max_time: f64,
    },
    /// Remove gate walls and let particles flow out.
    Discharge {
        /// Names of the walls removed at the start of the stage.
        open: Vec<String>,
        /// When the stage ends.
        until: DischargeUntil,
        /// Longest time the stage may take, s.
        max_time: f64,
        /// Height below which particles count as discharged and are removed, m
        /// (default: two largest diameters below the lowest wall).
        #[serde(default)]
        capture_below: Option<f64>,
    },
    /// Run for a fixed time, s.
    Run {
        /// Duration, s.
        time: f64,
    },
}

/// Where a fill stage's particles come from.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub enum FillSource {
    /// A stream through a horizontal disk-shaped inlet.
    Pour {
        /// Centre of the inlet, m.
        center: Vec3,
        /// Radius of the inlet, m.
        radius: f64,
        /// Mass rate, kg/s.
        mass_rate: f64,
        /// Downward speed at the inlet, m/s.
        speed: f64,
        /// Whether the inlet radius bounds the particles' centres (default, as LIGGGHTS's
        /// `insert/stream` with `all_in no`) or whole particles.
        #[serde(default)]
        bound: InletBound,
    },
    /// Random non-overlapping placement in a region, all at once.
    Packed {
        /// The region.
        region: Region,
    },
}

/// What a pour inlet's radius bounds.
#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize, PartialEq, Eq)]
pub enum InletBound {
    /// Particle centres lie within the radius (particles may reach past it by their radius).
    #[default]
    Centres,
    /// Whole particles lie within the radius.
    Whole,
}

/// Highest inlet solid fraction a pour may need when its radius bounds the particle centres:
/// the solid volume flux Q/ρ over the inlet area times the speed the insertion slab moves at.
pub const MAX_INLET_SOLID_FRACTION_CENTRES: f64 = 0.5;

/// The same when the radius bounds whole particles (the slab is shrunk by a radius all round,
/// and random sequential insertion jams near 0.38; 0.3 leaves room for the wall tests).
pub const MAX_INLET_SOLID_FRACTION_WHOLE: f64 = 0.3;

/// An insertion region.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub enum Region {
    /// A vertical cylinder about the z axis.
    Cylinder {
        /// Radius, m.
        radius: f64,
        /// Lower end, m.
        z_min: f64,
        /// Upper end, m.
        z_max: f64,
    },
    /// An axis-aligned box.
    Box {
        /// Lower corner, m.
        min: Vec3,
        /// Upper corner, m.
        max: Vec3,
    },
}

/// Rest criterion of a settle stage.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
pub enum SettleUntil {
    /// Translational + rotational kinetic energy per unit mass below this, J/kg.
    KineticEnergyPerMassBelow(f64),
}

/// End criterion of a discharge stage.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
pub enum DischargeUntil {
    /// Until no particle is left above the capture plane.
    Empty,
    /// Until this mass fraction (dimensionless) of the charge has left.
    DischargedFraction(f64),
}

/// What to measure.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct MeasureSpec {
    /// Number of equal-area annuli for the radial profile.
    #[serde(default = "default_radial_bins")]
    pub radial_bins: usize,
    /// Number of equal-mass samples of the outflow.
    #[serde(default = "default_discharge_samples")]
    pub discharge_samples: usize,
    /// Whether a particle that escapes the walls (tunnelling) fails the run; default: yes for
    /// scenes of placed particles only (verification scenes), else escapes are counted.
    #[serde(default)]
    pub fail_on_escape: Option<bool>,
    /// An interval with no particle discharged longer than this counts as a stall, s
    /// (default 0.02).
    #[serde(default = "default_stall_threshold")]
    pub stall_threshold: f64,
    /// Window of the discharge rate's fixed-window cv, s (default 0.05).
    #[serde(default = "default_rate_window")]
    pub rate_window: f64,
}

/// Default stall threshold, s: 20 capture checks. The reduced hopper's steady flow (about 1.2
/// kg/s of 3-14 mm coke) lets a particle out every 0.3 ms on average, so a 20 ms gap is a
/// blocked orifice, not a fluctuation.
pub const STALL_THRESHOLD_S: f64 = 0.02;

/// Default window of the discharge rate's fixed-window cv, s.
pub const RATE_WINDOW_S: f64 = 0.05;

fn default_stall_threshold() -> f64 {
    STALL_THRESHOLD_S
}

fn default_rate_window() -> f64 {
    RATE_WINDOW_S
}

fn default_radial_bins() -> usize {
    8
}

fn default_discharge_samples() -> usize {
    20
}

impl Default for MeasureSpec {
    fn default() -> Self {
        MeasureSpec {
            radial_bins: default_radial_bins(),
            discharge_samples: default_discharge_samples(),
            fail_on_escape: None,
            stall_threshold: STALL_THRESHOLD_S,
            rate_window: RATE_WINDOW_S,
        }
    }
}

/// What to write.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Default)]
#[serde(deny_unknown_fields)]
pub struct OutputSpec {
    /// Interval between time-series rows and frames, s.
    #[serde(default)]
    pub every: Option<f64>,
    /// Write ParaView frames (also `hopper-dem run --vtk`).
    #[serde(default)]
    pub vtk: bool,
    /// Interval between ParaView frames, s (default 0.05).
    #[serde(default)]
    pub frame_every: Option<f64>,
    /// Interval between checkpoints, s.
    #[serde(default)]
    pub checkpoint_every: Option<f64>,
}
