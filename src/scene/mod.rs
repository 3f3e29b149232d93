//! Scene files: RON schema (`schema`), field checks (`validate`), derived quantities
//! (`derive`) and diagnostics. [`load`] turns a file into a checked [`Scene`] or a
//! [`SceneError`] that lists every problem with its field path.

pub mod derive;
pub mod diagnostics;
pub mod schema;
pub mod validate;

pub use crate::format::ron_options;
pub use derive::{EngineKind, StepLimit};
pub use diagnostics::{Problem, SceneError};
pub use schema::SceneFile;

/// Default of `hull_reuse_gap`: a reused hull manifold changes no gap the law sees by more
/// than 1e-4 of the smallest diameter (why this bound: `engine::rapier::dem::dispatcher`).
pub const DEFAULT_HULL_REUSE_GAP: f64 = 1.0e-4;

/// Largest `hull_reuse_gap` a scene may give: 1e-2 of a diameter is the overlap of a flowing
/// collision, so a looser bound would let reuse change the overlaps themselves.
pub const MAX_HULL_REUSE_GAP: f64 = 1.0e-2;

use crate::geometry::Wall;
use crate::material::{Material, PairLaw};
use crate::math::V3;
use crate::shape::Hull;
use schema::WallSpec;
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Shape of a class, resolved.
#[derive(Debug, Clone, PartialEq)]
pub enum ClassShape {
    /// A sphere.
    Sphere,
    /// A convex hull (normalised to unit equivalent-volume diameter).
    Hull(Arc<Hull>),
}

/// A size class, resolved.
#[derive(Debug, Clone, PartialEq)]
pub struct Class {
    /// Class name.
    pub name: String,
    /// Index into [`Scene::materials`].
    pub material: usize,
    /// Equivalent-volume diameter, m.
    pub diameter_m: f64,
    /// Mass of one particle, kg (ρ π d³ / 6 for any normalised shape).
    pub mass_kg: f64,
    /// Shape.
    pub shape: ClassShape,
    /// Particles of this class inserted by Fill stages (from `count` or mass fractions).
    pub fill_count: u64,
}

impl Class {
    /// Equivalent-volume radius, m.
    pub fn radius_m(&self) -> f64 {
        0.5 * self.diameter_m
    }

    /// Radius of the bounding sphere about the centre of mass, m (the radius for spheres).
    pub fn bounding_radius_m(&self) -> f64 {
        match &self.shape {
            ClassShape::Sphere => self.radius_m(),
            ClassShape::Hull(h) => self.diameter_m * h.circumradius() / h.equivalent_diameter(),
        }
    }
}

/// A checked scene with everything derived from it.
#[derive(Debug, Clone)]
pub struct Scene {
    /// The file as written.
    pub file: SceneFile,
    /// Where it was read from (for relative paths and messages).
    pub path: PathBuf,
    /// Materials, in name order; indices are material ids.
    pub materials: Vec<(String, Material)>,
    /// Classes, in file order; indices are class ids.
    pub classes: Vec<Class>,
    /// Pair laws, `pairs[a * n + b]` for material ids a, b (symmetric).
    pub pairs: Vec<Option<PairLaw>>,
    /// The engine that will run, and why.
    pub engine: EngineKind,
    /// Why that engine.
    pub engine_reason: String,
    /// Time step, s.
    pub dt_s: f64,
    /// The stability limit that applies to the chosen engine.
    pub limit: StepLimit,
    /// Warnings (the scene still runs).
    pub warnings: Vec<Problem>,
}

impl Scene {
    /// Material id by name.
    pub fn material_id(&self, name: &str) -> Option<usize> {
        self.materials.iter().position(|(n, _)| n == name)
    }

    /// The law of a material pair (present for every pair the scene can produce).
    pub fn pair(&self, a: usize, b: usize) -> Option<&PairLaw> {
        self.pairs[a * self.materials.len() + b].as_ref()
    }

    /// Class id by name.
    pub fn class_id(&self, name: &str) -> Option<usize> {
        self.classes.iter().position(|c| c.name == name)
    }

    /// Whether an escaped particle fails the run (`measure.fail_on_escape`; by default only in
    /// scenes of placed particles with no fill, the verification scenes).
    pub fn fail_on_escape(&self) -> bool {
        let fills = self.file.stages.iter().any(|s| matches!(s, schema::StageSpec::Fill { .. }));
        self.file.measure.fail_on_escape.unwrap_or(!self.file.particles.is_empty() && !fills)
    }

    /// Smallest class diameter, m.
    pub fn min_diameter_m(&self) -> f64 {
        self.classes.iter().map(|c| c.diameter_m).fold(f64::INFINITY, f64::min)
    }

    /// Largest gap error of hull manifold reuse, fraction of the smallest diameter
    /// (`hull_reuse_gap`, default [`DEFAULT_HULL_REUSE_GAP`]).
    pub fn hull_reuse_gap(&self) -> f64 {
        self.file.hull_reuse_gap.unwrap_or(DEFAULT_HULL_REUSE_GAP)
    }

    /// Verlet skin of the sphere engine, m (default: half the smallest diameter).
    pub fn skin_m(&self) -> f64 {
        self.file.neighbor_skin.unwrap_or(0.5 * self.min_diameter_m())
    }

    /// Resolves a path written in the scene (relative to the scene's folder, else as given).
    pub fn resolve_path(&self, p: &str) -> PathBuf {
        resolve_relative(&self.path, p)
    }
}

/// A path written in a scene: relative to the scene's folder if it exists there, else as given.
pub fn resolve_relative(scene_path: &Path, p: &str) -> PathBuf {
    let given = PathBuf::from(p);
    if given.is_absolute() {
        return given;
    }
    if let Some(dir) = scene_path.parent() {
        let cand = dir.join(&given);
        if cand.exists() {
            return cand;
        }
    }
    given
}

/// Reads, parses and checks a scene file.
pub fn load(path: &Path) -> Result<Scene, SceneError> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| SceneError::Unreadable { path: path.to_path_buf(), reason: e.to_string() })?;
    load_str(path, &text)
}

/// Parses and checks scene text; `path` names it in messages and anchors relative paths.
pub fn load_str(path: &Path, text: &str) -> Result<Scene, SceneError> {
    let file: SceneFile =
        ron_options().from_str(text).map_err(|e| SceneError::from_ron(path.to_path_buf(), text, e))?;
    from_file(path, file)
}

/// Reads the STL file of every `Mesh` wall (relative to the scene file), scaled and offset.
fn load_meshes(c: &mut validate::Checker, path: &Path, file: &mut SceneFile) {
    // The largest sphere radius; hulls meet meshes on the rapier engine, which has its own lookup.
    let reach_m = 0.5 * file.classes.iter().map(|k| k.diameter).fold(0.0, f64::max).max(1e-6);
    for (i, w) in file.walls.iter_mut().enumerate() {
        if let WallSpec::Mesh { file: f, scale, offset, data, .. } = w {
            if !(scale.is_finite() && *scale > 0.0) || data.is_some() {
                continue;
            }
            let p = resolve_relative(path, f);
            match crate::geometry::mesh::load_stl(&p, *scale, *offset, reach_m) {
                Ok(m) => *data = Some(std::sync::Arc::new(m)),
                Err(why) => c.err(
                    diagnostics::Problem::new(format!("walls[{i}].file"), format!("{}: {why}", p.display()))
                        .help("check the path (relative to the scene file) and that the file is an STL mesh"),
                ),
            }
        }
    }
}

/// Checks an already parsed scene (wall groups are checked, then expanded to primitives).
pub fn from_file(path: &Path, mut file: SceneFile) -> Result<Scene, SceneError> {
    let mut c = validate::Checker::default();
    validate::check_wall_groups(&mut c, &file);
    if !c.errors.is_empty() {
        return Err(SceneError::Invalid { path: path.to_path_buf(), problems: c.errors });
    }
    file.walls = file.walls.iter().flat_map(|w| w.expand()).collect();
    load_meshes(&mut c, path, &mut file);
    let mats: BTreeSet<String> = file.materials.keys().cloned().collect();
    validate::check_globals(&mut c, &file);
    validate::check_materials(&mut c, &file);
    validate::check_interactions(&mut c, &file, &mats);
    validate::check_classes(&mut c, &file, &mats);
    validate::check_pairs_present(&mut c, &file);
    validate::check_walls(&mut c, &file, &mats);
    validate::check_particles(&mut c, &file);
    validate::check_stages(&mut c, &file);
    if !c.errors.is_empty() {
        return Err(SceneError::Invalid { path: path.to_path_buf(), problems: c.errors });
    }
    derive::derive(path, file, c)
}

impl WallSpec {
    /// Builds the analytic wall of a scene wall (Mesh walls are not analytic: `None`).
    pub fn wall(&self) -> Option<Wall> {
        let v = |a: &[f64; 3]| V3::new(a[0], a[1], a[2]);
        Some(match self {
            WallSpec::Plane { point, normal, .. } => Wall::Plane { point: v(point), normal: v(normal).normalize() },
            WallSpec::Box { min, max, open_top, .. } => Wall::Box { min: v(min), max: v(max), open_top: *open_top },
            WallSpec::Cylinder { radius, z_min, z_max, .. } => {
                Wall::Cylinder { radius: *radius, z_min: *z_min, z_max: *z_max }
            }
            WallSpec::Cone { z_bottom, r_bottom, z_top, r_top, .. } => {
                Wall::Cone { z_bottom: *z_bottom, r_bottom: *r_bottom, z_top: *z_top, r_top: *r_top }
            }
            WallSpec::Disk { center, normal, radius, hole_radius, .. } => Wall::Disk {
                center: v(center),
                normal: v(normal).normalize(),
                radius: *radius,
                hole_radius: hole_radius.unwrap_or(0.0),
            },
            WallSpec::Mesh { data: Some(m), .. } => Wall::Mesh(m.clone()),
            WallSpec::Mesh { data: None, .. } | WallSpec::PwHopper { .. } => return None,
        })
    }
}
