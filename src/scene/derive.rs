//! Derived quantities of a checked scene: shapes, pair laws, particle counts from mass
//! fractions, the engine `Auto` picks, and the time-step limit of that engine.

use super::diagnostics::{Problem, SceneError};
use super::schema::*;
use super::validate::Checker;
use super::{resolve_relative, Class, ClassShape, Scene};
use crate::material::timestep::{normal_stability, rayleigh_step_s, shear_modulus_for_step_pa, Body, NormalStability};
use crate::material::{Material, PairLaw};
use std::path::Path;
use std::sync::Arc;

/// Which engine runs a scene.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum EngineKind {
    /// Soft-sphere Hertz-Mindlin engine.
    Sphere,
    /// Polyhedral engine on Rapier.
    Rapier,
}

impl EngineKind {
    /// Name used in outputs: "sphere" or "rapier".
    pub fn name(self) -> &'static str {
        match self {
            EngineKind::Sphere => "sphere",
            EngineKind::Rapier => "rapier",
        }
    }
}

/// The time-step limit that binds the chosen engine.
#[derive(Debug, Clone, serde::Serialize)]
pub struct StepLimit {
    /// Which rule applied: "rayleigh" (the explicit DEM law: the sphere engine, and the rapier
    /// engine's `contact: Dem` when the Rayleigh step is the smaller) or "geometric" (the
    /// rapier engine's solver, or its DEM law when particles would travel too far first).
    pub rule: &'static str,
    /// Largest stable step under that rule, s.
    pub max_dt_s: f64,
    /// Rayleigh step of the smallest particle, s (reported for every engine).
    pub rayleigh_s: f64,
    /// The class whose particles set the Rayleigh step.
    pub rayleigh_class: String,
    /// Largest speed the scene can produce (free fall over its height plus inlet speeds), m/s.
    pub max_speed_m_per_s: f64,
    /// The normal contact nearest to its explicit stability limit at dt (the DEM law only).
    pub stiffest: Option<StiffestContact>,
}

/// The contact of a scene whose normal vibration is nearest to growing at the scene's step:
/// two classes, or a class and a wall material, meeting head-on at the scene's largest speed
/// with their lightest effective masses ([`normal_stability`]).
#[derive(Debug, Clone, serde::Serialize)]
pub struct StiffestContact {
    /// Which bodies: "class small on wall material plexiglass", "classes small and large".
    pub between: String,
    /// Lever factors of the two sides ([`crate::shape::lever`]; 1 for a ball or a wall).
    pub lever_factors: [f64; 2],
    /// Its stability figures at dt.
    pub stability: NormalStability,
    /// The step at which its ratio would be 1, s.
    pub dt_for_limit_s: f64,
}

/// Fraction of the smallest radius a particle may travel in one step on the rapier engine.
pub const RAPIER_TRAVEL_FRACTION: f64 = 0.2;
/// dt / T_R above which the sphere engine warns.
pub const RAYLEIGH_WARN_FRACTION: f64 = 0.4;

/// Derives everything from a scene whose fields passed the checks.
pub fn derive(path: &Path, file: SceneFile, mut c: Checker) -> Result<Scene, SceneError> {
    let materials: Vec<(String, Material)> = file
        .materials
        .iter()
        .map(|(n, m)| {
            let mat = Material { density_kg_per_m3: m.density, shear_modulus_pa: m.shear_modulus, poisson: m.poisson };
            (n.clone(), mat)
        })
        .collect();
    let mid = |name: &str| materials.iter().position(|(n, _)| n == name).unwrap_or(0);
    let nm = materials.len();
    let mut pairs = vec![None; nm * nm];
    for it in &file.interactions {
        let (a, b) = (mid(&it.a), mid(&it.b));
        let law = PairLaw::new(
            &materials[a].1,
            &materials[b].1,
            it.restitution,
            it.friction,
            it.rolling_friction,
            file.rolling_model,
        )
        .with_twisting(&materials[a].1, &materials[b].1, file.twisting_model);
        pairs[a * nm + b] = Some(law);
        pairs[b * nm + a] = Some(law);
    }
    let classes = derive_classes(path, &file, &materials, &mut c);
    let (engine, engine_reason) = choose_engine(&file, &classes, &mut c);
    let mut limit = step_limit(&file, &classes, &materials, engine);
    check_contact_model(&mut c, &file, engine);
    let dt_s = match file.dt {
        TimeStep::Fixed(dt) => dt,
        TimeStep::RayleighFraction(x) => x * limit.rayleigh_s,
    };
    check_step(&mut c, &classes, &materials, &limit, dt_s);
    let explicit = engine == EngineKind::Sphere || file.contact == ContactModel::Dem;
    if explicit {
        limit.stiffest = stiffest_contact(&file, &classes, &pairs, nm, &mid, limit.max_speed_m_per_s, dt_s);
        warn_unstable_contact(&mut c, &limit, dt_s);
    }
    let ratio = dt_s / limit.rayleigh_s;
    if explicit && limit.rule == "geometric" && ratio > RAYLEIGH_WARN_FRACTION {
        c.warnings.push(
            Problem::new("dt", format!("dt = {dt_s:.3e} s is {ratio:.2} T_R (T_R = {:.3e} s); the DEM contact law is explicit, and above {RAYLEIGH_WARN_FRACTION} T_R contacts are poorly resolved", limit.rayleigh_s))
                .help(format!("0.1 to 0.3 T_R is usual: dt <= {:.3e} s", 0.3 * limit.rayleigh_s)),
        );
    }
    if engine == EngineKind::Rapier && limit.rule == "rayleigh" && dt_s > limit.max_dt_s {
        if let Some(p) = c.errors.iter_mut().rev().find(|p| p.path == "dt") {
            p.help = p.help.take().map(|h| format!("{h}; or `contact: Solver` for Rapier's constraint solver, stable at larger steps (fast, approximate: no Hertzian stiffness or tangential history)"));
        }
    }
    check_openings(&mut c, &file);
    check_pours(&mut c, &file, &classes, &materials);
    if !c.errors.is_empty() {
        return Err(SceneError::Invalid { path: path.to_path_buf(), problems: c.errors });
    }
    Ok(Scene {
        file,
        path: path.to_path_buf(),
        materials,
        classes,
        pairs,
        engine,
        engine_reason,
        dt_s,
        limit,
        warnings: c.warnings,
    })
}

fn derive_classes(path: &Path, f: &SceneFile, materials: &[(String, Material)], c: &mut Checker) -> Vec<Class> {
    let mut out = Vec::with_capacity(f.classes.len());
    for (i, cl) in f.classes.iter().enumerate() {
        let material = materials.iter().position(|(n, _)| *n == cl.material).unwrap_or(0);
        let rho = materials[material].1.density_kg_per_m3;
        let mass_kg = rho * std::f64::consts::PI * cl.diameter.powi(3) / 6.0;
        let shape = match &cl.shape {
            ShapeSpec::Sphere => ClassShape::Sphere,
            ShapeSpec::Hull(p) => match crate::shape::load_hull(&resolve_relative(path, p)) {
                Ok(h) => {
                    let d = h.equivalent_diameter();
                    if (d - 1.0).abs() > 1e-3 {
                        c.warnings.push(Problem::new(
                            format!("classes[{i}].shape"),
                            format!("hull \"{p}\" has equivalent diameter {d:.4}, not 1; it is rescaled so the class diameter holds"),
                        ));
                    }
                    ClassShape::Hull(Arc::new(h))
                }
                Err(e) => {
                    c.errors.push(
                        Problem::new(format!("classes[{i}].shape"), e.to_string())
                            .help("check the path (relative to the scene file) and the shape file"),
                    );
                    ClassShape::Sphere
                }
            },
        };
        let fill_count = match (cl.count, cl.mass_fraction, f.total_mass) {
            (Some(n), _, _) => n,
            (None, Some(x), Some(m)) => (m * x / mass_kg).round() as u64,
            _ => 0,
        };
        if cl.mass_fraction.is_some() && fill_count == 0 {
            c.errors.push(
                Problem::new(
                    format!("classes[{i}].mass_fraction"),
                    format!(
                        "{} of {} kg is less than half a particle of {mass_kg:.3e} kg",
                        cl.mass_fraction.unwrap_or(0.0),
                        f.total_mass.unwrap_or(0.0)
                    ),
                )
                .help("raise total_mass or the fraction"),
            );
        }
        out.push(Class { name: cl.name.clone(), material, diameter_m: cl.diameter, mass_kg, shape, fill_count });
    }
    out
}

fn choose_engine(f: &SceneFile, classes: &[Class], c: &mut Checker) -> (EngineKind, String) {
    let hull = classes.iter().position(|c| matches!(c.shape, ClassShape::Hull(_)));
    match (f.engine, hull) {
        (EngineChoice::Auto, None) => (EngineKind::Sphere, "Auto: every class is a sphere".into()),
        (EngineChoice::Auto, Some(i)) => {
            (EngineKind::Rapier, format!("Auto: class \"{}\" is a convex hull", classes[i].name))
        }
        (EngineChoice::Sphere, Some(i)) => {
            c.errors.push(
                Problem::new(
                    "engine",
                    format!("the sphere engine cannot run class \"{}\", a convex hull", classes[i].name),
                )
                .help("use `engine: Rapier` or `engine: Auto`, or make the class a Sphere"),
            );
            (EngineKind::Sphere, "requested".into())
        }
        (EngineChoice::Sphere, None) => (EngineKind::Sphere, "requested in the scene".into()),
        (EngineChoice::Rapier, _) => (EngineKind::Rapier, "requested in the scene".into()),
    }
}

/// Lowest and highest z of everything in the scene, m: walls, placed particles, insertion
/// sources (both infinite, lowest above highest, when there is nothing).
pub fn z_extent_m(f: &SceneFile) -> (f64, f64) {
    let mut zs: Vec<f64> = vec![];
    for w in &f.walls {
        match w {
            WallSpec::Plane { point, .. } => zs.push(point[2]),
            WallSpec::Box { min, max, .. } => zs.extend([min[2], max[2]]),
            WallSpec::Cylinder { z_min, z_max, .. } => zs.extend([*z_min, *z_max]),
            WallSpec::Cone { z_bottom, z_top, .. } => zs.extend([*z_bottom, *z_top]),
            WallSpec::Disk { center, .. } => zs.push(center[2]),
            WallSpec::Mesh { data: Some(m), .. } => {
                let (lo, hi) = m.bounds();
                zs.extend([lo.z, hi.z])
            }
            WallSpec::Mesh { .. } | WallSpec::PwHopper { .. } => {}
        }
    }
    zs.extend(f.particles.iter().map(|p| p.position[2]));
    for s in &f.stages {
        match s {
            StageSpec::Fill { source: FillSource::Pour { center, .. }, .. } => zs.push(center[2]),
            StageSpec::Fill { source: FillSource::Packed { region: Region::Box { min, max } }, .. } => {
                zs.extend([min[2], max[2]])
            }
            StageSpec::Fill {
                source: FillSource::Packed { region: Region::Cylinder { z_min, z_max, .. } }, ..
            } => zs.extend([*z_min, *z_max]),
            _ => {}
        }
    }
    let lo = zs.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = zs.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    (lo, hi)
}

/// Height span of everything in the scene, m.
fn scene_height_m(f: &SceneFile) -> f64 {
    let (lo, hi) = z_extent_m(f);
    if hi > lo {
        hi - lo
    } else {
        0.0
    }
}

/// Fastest speed a particle enters with (pour inlets, placed particles), m/s.
pub fn entry_speed_m_per_s(f: &SceneFile) -> f64 {
    let inlet = f.stages.iter().filter_map(|s| match s {
        StageSpec::Fill { source: FillSource::Pour { speed, .. }, .. } => Some(*speed),
        _ => None,
    });
    let placed =
        f.particles.iter().map(|p| (p.velocity[0].powi(2) + p.velocity[1].powi(2) + p.velocity[2].powi(2)).sqrt());
    inlet.chain(placed).fold(0.0, f64::max)
}

fn step_limit(f: &SceneFile, classes: &[Class], materials: &[(String, Material)], engine: EngineKind) -> StepLimit {
    let (rayleigh_s, rayleigh_class) = classes
        .iter()
        .map(|c| (rayleigh_step_s(c.radius_m(), &materials[c.material].1), c.name.clone()))
        .min_by(|a, b| a.0.total_cmp(&b.0))
        .unwrap_or((f64::INFINITY, String::new()));
    let g = f.gravity_m_per_s2();
    let v0 = entry_speed_m_per_s(f);
    let max_speed = ((2.0 * g * scene_height_m(f)).sqrt() + v0).max(1.0e-3);
    let r_min = classes.iter().map(|c| c.radius_m()).fold(f64::INFINITY, f64::min);
    let travel_s = RAPIER_TRAVEL_FRACTION * r_min / max_speed;
    let (rule, max_dt_s) = match (engine, f.contact) {
        (EngineKind::Sphere, _) => ("rayleigh", rayleigh_s),
        (EngineKind::Rapier, ContactModel::Dem) if rayleigh_s <= travel_s => ("rayleigh", rayleigh_s),
        (EngineKind::Rapier, _) => ("geometric", travel_s),
    };
    StepLimit { rule, max_dt_s, rayleigh_s, rayleigh_class, max_speed_m_per_s: max_speed, stiffest: None }
}

/// Of every pair of classes and every class on every wall material that has a pair law, the
/// contact with the largest stability ratio at `dt_s` and `speed` (m/s).
fn stiffest_contact(
    f: &SceneFile,
    classes: &[Class],
    pairs: &[Option<PairLaw>],
    nm: usize,
    mid: &dyn Fn(&str) -> usize,
    speed: f64,
    dt_s: f64,
) -> Option<StiffestContact> {
    let kappa = |c: &Class| match &c.shape {
        ClassShape::Sphere => 1.0,
        ClassShape::Hull(h) => crate::shape::lever::lever_factor(h),
    };
    let kappas: Vec<f64> = classes.iter().map(kappa).collect();
    let mut walls: Vec<usize> = f.walls.iter().map(|w| mid(w.material())).collect();
    walls.sort_unstable();
    walls.dedup();
    let mut best: Option<StiffestContact> = None;
    let mut consider = |between: String, law: &PairLaw, a: (&Class, f64), b: Option<(&Class, f64)>| {
        let body = |(c, k): (&Class, f64)| Body { radius_m: c.radius_m(), mass_kg: c.mass_kg, lever: k };
        let j = b.map_or(Body::WALL, body);
        let s = normal_stability(law, body(a), j, speed, dt_s);
        if best.as_ref().is_none_or(|b| s.ratio > b.stability.ratio) {
            let dt_for_limit_s = dt_s / s.ratio;
            best = Some(StiffestContact { between, lever_factors: [a.1, j.lever], stability: s, dt_for_limit_s });
        }
    };
    for (i, a) in classes.iter().enumerate() {
        for (j, b) in classes.iter().enumerate().skip(i) {
            if let Some(law) = &pairs[a.material * nm + b.material] {
                let between = if i == j {
                    format!("class {} on itself", a.name)
                } else {
                    format!("classes {} and {}", a.name, b.name)
                };
                consider(between, law, (a, kappas[i]), Some((b, kappas[j])));
            }
        }
        for &w in &walls {
            if let Some(law) = &pairs[a.material * nm + w] {
                let wall_material = f.materials.keys().nth(w).map_or("?", |k| k.as_str());
                consider(format!("class {} on wall material {wall_material}", a.name), law, (a, kappas[i]), None);
            }
        }
    }
    best
}

/// A warning when the stiffest normal contact would vibrate with growing amplitude.
fn warn_unstable_contact(c: &mut Checker, lim: &StepLimit, dt_s: f64) {
    let Some(s) = &lim.stiffest else { return };
    if s.stability.ratio <= 1.0 {
        return;
    }
    let st = &s.stability;
    c.warnings.push(
        Problem::new("dt", format!(
            "dt = {dt_s:.3e} s leaves the stiffest normal contact ({}, lever factors {:.2} and {:.2}, head-on at {:.2} m/s: peak overlap {:.2e} m) at {:.2} times the explicit stability limit (omega dt = {:.3} against {:.3}); such a contact held under load vibrates with growing amplitude until the run stops on its overlap",
            s.between, s.lever_factors[0], s.lever_factors[1], lim.max_speed_m_per_s, st.peak_overlap_m, st.ratio, st.omega_dt, st.limit
        ))
        .help(format!("dt <= {:.3e} s ({:.3} T_R) keeps it at the limit; a hull's vertex contact moves less mass than a ball's (its lever factor, `hopper-dem shapes info`), so hulls need smaller steps than spheres of the same size", s.dt_for_limit_s, s.dt_for_limit_s / lim.rayleigh_s)),
    );
}

fn check_step(c: &mut Checker, classes: &[Class], materials: &[(String, Material)], lim: &StepLimit, dt: f64) {
    let Some(cl) = classes.iter().find(|c| c.name == lim.rayleigh_class) else {
        return;
    };
    let (mname, mat) = &materials[cl.material];
    let ratio = dt / lim.rayleigh_s;
    match lim.rule {
        "rayleigh" if dt > lim.max_dt_s => {
            let g_ok = shear_modulus_for_step_pa(cl.radius_m(), mat, dt);
            let g_good = shear_modulus_for_step_pa(cl.radius_m(), mat, dt / 0.2);
            c.errors.push(Problem::new("dt", format!(
                "dt = {dt:.3e} s is {ratio:.2} times the Rayleigh step T_R = {:.3e} s of class \"{}\" (d = {:.3e} m, material \"{mname}\", G = {:.3e} Pa); the explicit DEM contact law is unstable above T_R",
                lim.rayleigh_s, cl.name, cl.diameter_m, mat.shear_modulus_pa
            )).help(format!(
                "use dt <= {:.3e} s (0.2 T_R = {:.3e} s is usual, `dt: RayleighFraction(0.2)`), or lower materials.{mname}.shear_modulus to at most {g_ok:.3e} Pa for this dt ({g_good:.3e} Pa makes it 0.2 T_R)",
                lim.rayleigh_s, 0.2 * lim.rayleigh_s
            )));
        }
        "rayleigh" if ratio > RAYLEIGH_WARN_FRACTION => {
            c.warnings.push(Problem::new("dt", format!(
                "dt = {dt:.3e} s is {ratio:.2} T_R (T_R = {:.3e} s); above {RAYLEIGH_WARN_FRACTION} T_R contacts are poorly resolved", lim.rayleigh_s
            )).help(format!("0.1 to 0.3 T_R is usual: dt <= {:.3e} s", 0.3 * lim.rayleigh_s)));
        }
        "geometric" if dt > lim.max_dt_s => {
            c.errors.push(Problem::new("dt", format!(
                "dt = {dt:.3e} s lets a particle at {:.2} m/s (the largest speed this scene can produce) travel more than {RAPIER_TRAVEL_FRACTION} of the smallest radius per step",
                lim.max_speed_m_per_s
            )).help(format!("use dt <= {:.3e} s on the rapier engine", lim.max_dt_s)));
        }
        _ => {}
    }
}

/// `contact: Solver` names a rapier model: on the sphere engine it would be ignored silently.
fn check_contact_model(c: &mut Checker, f: &SceneFile, engine: EngineKind) {
    if f.contact == ContactModel::Solver && engine == EngineKind::Sphere {
        c.errors.push(
            Problem::new(
                "contact",
                "`contact: Solver` is Rapier's constraint solver, but this scene runs on the sphere engine",
            )
            .help("remove `contact` (the sphere engine always runs the DEM law), or set `engine: Rapier`"),
        );
    }
    if f.twisting_model != TwistingModel::None && f.contact == ContactModel::Solver && engine == EngineKind::Rapier {
        c.errors.push(
            Problem::new(
                "twisting_model",
                "`contact: Solver` runs Rapier's constraint solver, which has no twisting resistance",
            )
            .help("remove `twisting_model`, or remove `contact: Solver` to run the DEM law, which has it"),
        );
    }
}

fn check_openings(c: &mut Checker, f: &SceneFile) {
    let mut openings: Vec<(String, f64)> = vec![];
    for (i, w) in f.walls.iter().enumerate() {
        match w {
            WallSpec::Cone { r_bottom, .. } if *r_bottom > 0.0 => {
                openings.push((format!("walls[{i}] (\"{}\")", w.name()), 2.0 * r_bottom))
            }
            WallSpec::Disk { hole_radius: Some(h), .. } if *h > 0.0 => {
                openings.push((format!("walls[{i}] (\"{}\")", w.name()), 2.0 * h))
            }
            _ => {}
        }
    }
    let Some((wall, d_open)) = openings.into_iter().min_by(|a, b| a.1.total_cmp(&b.1)) else {
        return;
    };
    for (i, cl) in f.classes.iter().enumerate() {
        if cl.diameter > d_open {
            c.warnings.push(
                Problem::new(
                    format!("classes[{i}].diameter"),
                    format!(
                        "diameter {} m is larger than the opening of {wall}, {d_open} m: these particles cannot leave",
                        cl.diameter
                    ),
                )
                .help("widen the outlet (at least 5 to 6 largest diameters for steady flow) or reduce the diameter"),
            );
        }
    }
}

/// A pour stream must fit: its inlet wider than the largest particle, and its solid volume
/// flux Q/ρ below the inlet area x the speed its insertion slab moves at x the densest fill
/// random insertion reaches there (0.5 with the radius bounding centres, 0.3 whole particles).
fn check_pours(c: &mut Checker, f: &SceneFile, classes: &[Class], materials: &[(String, Material)]) {
    let mass: f64 = classes.iter().map(|c| c.fill_count as f64 * c.mass_kg).sum();
    let volume: f64 =
        classes.iter().map(|c| c.fill_count as f64 * c.mass_kg / materials[c.material].1.density_kg_per_m3).sum();
    let d_max = classes.iter().map(|c| c.diameter_m).fold(0.0, f64::max);
    for (i, st) in f.stages.iter().enumerate() {
        let StageSpec::Fill { source: FillSource::Pour { radius, mass_rate, speed, bound, .. }, .. } = st else {
            continue;
        };
        let p = format!("stages[{i}].source");
        if *radius < d_max {
            c.errors.push(
                Problem::new(
                    format!("{p}.radius"),
                    format!("inlet radius {radius} m is smaller than the largest diameter {d_max} m"),
                )
                .help(format!("use an inlet radius of at least {:.4} m", 1.5 * d_max)),
            );
            continue;
        }
        if mass <= 0.0 || volume <= 0.0 {
            continue;
        }
        let rho = mass / volume;
        let (inlet_r, limit, what) = match bound {
            InletBound::Centres => (*radius, MAX_INLET_SOLID_FRACTION_CENTRES, "centres within the radius"),
            InletBound::Whole => {
                (radius - 0.5 * d_max, MAX_INLET_SOLID_FRACTION_WHOLE, "whole particles within the radius")
            }
        };
        let area = std::f64::consts::PI * inlet_r.powi(2);
        let g = f.gravity_m_per_s2();
        // The slab the stream is inserted into moves at least at `speed` (plus free fall).
        let slab_speed = speed.max((g * d_max).sqrt());
        let needed = mass_rate / (rho * area * slab_speed);
        if needed > limit {
            let max_rate = limit * rho * area * slab_speed;
            let other = if *bound == InletBound::Whole {
                ", or let the radius bound the centres (`bound: Centres`)"
            } else {
                ""
            };
            c.errors.push(Problem::new(format!("{p}.mass_rate"), format!(
                "{mass_rate} kg/s through a {radius} m inlet at {speed} m/s ({what}) needs a solid fraction of {needed:.2} in the inlet; random insertion reaches about {limit}"
            )).help(format!("lower mass_rate to at most {max_rate:.3} kg/s, or raise speed or radius{other}")));
        }
    }
}
