//! `hopper-dem check SCENE`: what will run, with the derived figures, as text or JSON.

use hopper_dem::material::normal::linear_beta;
use hopper_dem::scene::schema::{ContactModel, FillSource, HullOverlap, RollingModel, StageSpec, TwistingModel};
use hopper_dem::scene::{ClassShape, EngineKind, Problem, Scene, StepLimit};
use serde::Serialize;
use std::path::PathBuf;
use std::process::ExitCode;

/// Particle-steps per second per thread assumed for run-time estimates: the settled bed of
/// record measured 1.9e6 to 2.6e6 on one thread here; flowing scenes run slower.
pub const SPHERE_STEPS_PER_S_PER_THREAD: f64 = 2.0e6;
/// Body-steps per second per thread assumed for the rapier engine's solver model (the 10k hull
/// bed without hook: 5.4e4 on one thread).
pub const RAPIER_STEPS_PER_S_PER_THREAD: f64 = 5.5e4;
/// Body-steps per second per thread assumed for the rapier engine's DEM law (the 10k hull bed:
/// 1.1e5 on one thread; the reduced hopper at 5% of its charge on coke-a hulls, flowing:
/// 1.2e5).
pub const RAPIER_DEM_STEPS_PER_S_PER_THREAD: f64 = 1.0e5;
/// Ball-steps per second per thread assumed for balls on the rapier engine's DEM law (their
/// own lists and the sphere kernel: hopper-small, all balls, measured 2.8e6 on one thread).
pub const RAPIER_DEM_BALL_STEPS_PER_S_PER_THREAD: f64 = 1.0e6;
/// Bytes per ball assumed for memory estimates, rapier engine's DEM law (hopper-small: 5.5 kB
/// per ball above the program).
pub const RAPIER_DEM_BYTES_PER_BALL: f64 = 8_000.0;
/// Bytes per particle assumed for memory estimates, sphere engine (measured 890 to 1,050 on
/// the benchmark beds; frames and records add some).
pub const SPHERE_BYTES_PER_PARTICLE: f64 = 1200.0;
/// Bytes per body assumed for memory estimates, rapier engine's solver model
/// (`docs/RAPIER-NOTES.md`: 240-300 MB / 10k).
pub const RAPIER_BYTES_PER_PARTICLE: f64 = 30_000.0;
/// Bytes per hull assumed for memory estimates, rapier engine's DEM law (the 10k hull bed: 77 MB
/// peak with the program, 7.7 kB per hull).
pub const RAPIER_DEM_BYTES_PER_HULL: f64 = 10_000.0;

/// One class as `check` reports it.
#[derive(Debug, Serialize)]
pub struct ClassReport {
    /// Class name.
    pub name: String,
    /// Material name.
    pub material: String,
    /// Diameter, m.
    pub diameter_m: f64,
    /// "sphere" or the hull's name.
    pub shape: String,
    /// Particles inserted by Fill stages.
    pub count: u64,
    /// Mass of one particle, kg.
    pub particle_mass_kg: f64,
    /// Mass of the class's fill, kg.
    pub mass_kg: f64,
    /// Share of the fill mass, dimensionless.
    pub mass_fraction: f64,
}

/// One material pair as `check` reports it.
#[derive(Debug, Serialize)]
pub struct PairReport {
    /// First material.
    pub a: String,
    /// Second material.
    pub b: String,
    /// Effective Young's modulus, Pa.
    pub e_star_pa: f64,
    /// Input restitution.
    pub restitution: f64,
    /// β of the linear formula, which Hertz without tension would not honour.
    pub beta_linear: f64,
    /// β calibrated for Hertz without tension.
    pub beta_calibrated: f64,
    /// Sliding friction.
    pub friction: f64,
    /// Rolling friction.
    pub rolling_friction: f64,
}

/// Upper-bound cost estimates.
#[derive(Debug, Serialize)]
pub struct Estimate {
    /// Simulated time if every stage runs to its limit, s.
    pub simulated_time_s: f64,
    /// Steps.
    pub steps: f64,
    /// Particle-steps, assuming every particle is present throughout.
    pub particle_steps: f64,
    /// Memory, bytes.
    pub memory_bytes: f64,
    /// Wall time on one thread at the benchmark throughput, s.
    pub run_time_s_one_thread: f64,
}

/// Everything `check` prints.
#[derive(Debug, Serialize)]
pub struct CheckReport {
    /// Scene name.
    pub scene: String,
    /// Engine that will run.
    pub engine: EngineKind,
    /// Why.
    pub engine_reason: String,
    /// Normal and tangential law.
    pub contact_model: String,
    /// Rolling model in use.
    pub rolling_model: String,
    /// Twisting model in use.
    pub twisting_model: String,
    /// Bound of hull manifold reuse, or why none applies.
    pub hull_reuse: String,
    /// Classes.
    pub classes: Vec<ClassReport>,
    /// Particles placed by hand.
    pub placed_particles: usize,
    /// Total particles (fill + placed).
    pub total_particles: u64,
    /// Total mass (fill + placed), kg.
    pub total_mass_kg: f64,
    /// Time step, s.
    pub dt_s: f64,
    /// dt over the Rayleigh step, dimensionless.
    pub dt_over_rayleigh: f64,
    /// The limit applied.
    pub limit: StepLimit,
    /// Pair laws.
    pub pairs: Vec<PairReport>,
    /// Walls: name, kind, material.
    pub walls: Vec<[String; 3]>,
    /// Stages, one line each.
    pub stages: Vec<String>,
    /// Estimates.
    pub estimate: Estimate,
    /// Checkpoint interval of simulated time the scene asks for, s.
    pub checkpoint_every_s: Option<f64>,
    /// Wall time between the checkpoints `run` writes unasked, s.
    pub checkpoint_wall_s: f64,
    /// Warnings.
    pub warnings: Vec<Problem>,
}

/// Builds the report of a checked scene.
pub fn report(s: &Scene) -> CheckReport {
    let fill_mass: f64 = s.classes.iter().map(|c| c.fill_count as f64 * c.mass_kg).sum();
    let placed_mass: f64 =
        s.file.particles.iter().filter_map(|p| s.class_id(&p.class).map(|i| s.classes[i].mass_kg)).sum();
    let total_particles = particle_count(s, |_| true);
    CheckReport {
        scene: s.file.name.clone(),
        engine: s.engine,
        engine_reason: s.engine_reason.clone(),
        contact_model: contact_text(s),
        rolling_model: rolling_text(s),
        twisting_model: twisting_text(s),
        hull_reuse: reuse_text(s),
        classes: class_reports(s, fill_mass),
        placed_particles: s.file.particles.len(),
        total_particles,
        total_mass_kg: fill_mass + placed_mass,
        dt_s: s.dt_s,
        dt_over_rayleigh: s.dt_s / s.limit.rayleigh_s,
        limit: s.limit.clone(),
        pairs: pair_reports(s),
        walls: s
            .file
            .walls
            .iter()
            .map(|w| [w.name().to_string(), w.kind().to_string(), w.material().to_string()])
            .collect(),
        stages: s.file.stages.iter().map(describe_stage).collect(),
        estimate: estimate(s, total_particles as f64, fill_mass),
        checkpoint_every_s: s.file.output.checkpoint_every,
        checkpoint_wall_s: hopper_dem::run::AUTO_CHECKPOINT_WALL_S,
        warnings: s.warnings.clone(),
    }
}

/// Each class's row; `fill_mass` (kg) is the mass of all classes' fill counts.
fn class_reports(s: &Scene, fill_mass: f64) -> Vec<ClassReport> {
    s.classes
        .iter()
        .map(|c| ClassReport {
            name: c.name.clone(),
            material: s.materials[c.material].0.clone(),
            diameter_m: c.diameter_m,
            shape: match &c.shape {
                ClassShape::Sphere => "sphere".into(),
                ClassShape::Hull(h) => format!("hull {}", h.name),
            },
            count: c.fill_count,
            particle_mass_kg: c.mass_kg,
            mass_kg: c.fill_count as f64 * c.mass_kg,
            mass_fraction: if fill_mass > 0.0 { c.fill_count as f64 * c.mass_kg / fill_mass } else { 0.0 },
        })
        .collect()
}

/// Each interaction's derived constants.
fn pair_reports(s: &Scene) -> Vec<PairReport> {
    let mut pairs = vec![];
    for it in &s.file.interactions {
        let (a, b) = (s.material_id(&it.a).unwrap_or(0), s.material_id(&it.b).unwrap_or(0));
        if let Some(l) = s.pair(a, b) {
            pairs.push(PairReport {
                a: it.a.clone(),
                b: it.b.clone(),
                e_star_pa: l.e_star_pa,
                restitution: l.restitution,
                beta_linear: linear_beta(l.restitution),
                beta_calibrated: l.beta,
                friction: l.friction,
                rolling_friction: l.rolling_friction,
            });
        }
    }
    pairs
}

/// The rolling model in words, "none" with the reason when no torque acts.
fn rolling_text(s: &Scene) -> String {
    let any_rolling = s.file.interactions.iter().any(|i| i.rolling_friction > 0.0);
    match (s.file.rolling_model, any_rolling) {
        (RollingModel::None, _) => "none (rolling_model: None)".to_string(),
        (_, false) => "none (every rolling_friction is 0)".to_string(),
        (RollingModel::Cdt, true) => "CDT: constant directional torque mu_r Fn R_i".to_string(),
        (RollingModel::Epsd, true) => "EPSD: elastic-plastic rolling spring, limit mu_r R* Fn".to_string(),
    }
}

/// The twisting model in words, "none" with the reason when no torque acts.
fn twisting_text(s: &Scene) -> String {
    let any_friction = s.file.interactions.iter().any(|i| i.friction > 0.0);
    match (s.file.twisting_model, any_friction) {
        (TwistingModel::None, _) => "none (twisting_model: None, the default)".to_string(),
        (TwistingModel::Patch, false) => "none (every friction is 0)".to_string(),
        (TwistingModel::Patch, true) => {
            "Patch: torsion of the Hertz patch, stiffness 16/3 G_t a^3, slip at 3 pi/16 mu Fn a (a = sqrt(R* delta))"
                .to_string()
        }
    }
}

/// Whether any class of the scene is a hull.
fn any_hull(s: &Scene) -> bool {
    s.classes.iter().any(|c| matches!(c.shape, ClassShape::Hull(_)))
}

/// How hull manifolds are reused from step to step, or why nothing is.
fn reuse_text(s: &Scene) -> String {
    let given = if s.file.hull_reuse_gap.is_some() { "" } else { ", the default" };
    match (s.engine, s.file.contact, any_hull(s)) {
        (EngineKind::Rapier, ContactModel::Dem, true) => format!(
            "a hull manifold is kept while that changes no gap by more than {:e} of the smallest diameter (hull_reuse_gap{given})",
            s.hull_reuse_gap()
        ),
        (EngineKind::Rapier, ContactModel::Dem, false) => "none (no hull classes: hull_reuse_gap is not used)".into(),
        (EngineKind::Rapier, ContactModel::Solver, _) => "Rapier's own (contact: Solver; hull_reuse_gap is not used)".into(),
        (EngineKind::Sphere, ..) => "none (the sphere engine has no manifolds; hull_reuse_gap is not used)".into(),
    }
}

/// The contact law the scene's engine runs, in words.
fn contact_text(s: &Scene) -> String {
    let law = "Hertz normal with restitution-calibrated damping (no tension), Mindlin tangential spring with history and Coulomb cap";
    match (s.engine, s.file.contact) {
        (EngineKind::Sphere, _) => format!("{law} (the sphere engine's only law)"),
        (EngineKind::Rapier, ContactModel::Dem) => format!(
            "DEM law (`contact: Dem`, the default): {law}, the sphere engine's; ball pairs and balls on walls from the centres and the analytic walls{}; explicit, so dt is bound by the Rayleigh step as well as by the travel limit",
            if any_hull(s) {
                let norm = hopper_dem::material::manifold::NORM_EXPONENT;
                let pairs = match s.file.hull_overlap {
                    HullOverlap::Depth => format!("hull pairs on their penetration depth (`hull_overlap: Depth`, the default: the least overlap over their separating axes from the current poses, the {norm}-norm of a face axis's vertex depths, rounded by a soft minimum over the axes within {} times the least, edge pairs' weights tapered where their axes appear)", hopper_dem::engine::rapier::dem::ROUND_REACH),
                    HullOverlap::Manifold => "hull pairs on parry's contact manifolds (`hull_overlap: Manifold`: the clipped points' gaps along parry's normal)".into(),
                };
                format!(
                    ", balls on hulls at the hull's surface point nearest the centre, {pairs}, hulls on walls on parry's contact manifolds; the sphere law's energy at the {norm}-norm of the points' overlaps, the force its gradient"
                )
            } else {
                String::new()
            }
        ),
        (EngineKind::Rapier, ContactModel::Solver) => format!(
            "Rapier constraint solver (`contact: Solver`: fast, approximate; no Hertzian stiffness or contact duration, no tangential history); each pair's friction and restitution {}; contact spring {:.0} Hz (walls x{}), damping ratio {} (from the Hertz contact time of the smallest class); {} solver iterations; stable at steps set by the travel limit alone",
            if !hopper_dem::engine::rapier::solver_needs_hook(s) {
                "by Rapier's Average combine rule (no hook: contact recycling on)"
            } else {
                "set by a hook (the particles have several materials; hooked pairs are never recycled)"
            },
            hopper_dem::engine::rapier::contact_frequency_hz(s),
            hopper_dem::engine::rapier::STATIC_STIFFNESS_FACTOR,
            hopper_dem::engine::rapier::DAMPING_RATIO,
            hopper_dem::engine::rapier::solver_iterations(s)
        ),
    }
}

fn estimate(s: &Scene, n: f64, fill_mass: f64) -> Estimate {
    let g = s.file.gravity_m_per_s2().max(1e-9);
    let fall = 2.0 * s.limit.max_speed_m_per_s / g;
    let simulated: f64 = s
        .file
        .stages
        .iter()
        .map(|st| match st {
            StageSpec::Fill { max_time: Some(t), .. } => *t,
            StageSpec::Fill { source: FillSource::Pour { mass_rate, .. }, .. } => fill_mass / mass_rate + fall,
            StageSpec::Fill { .. } => 0.0,
            StageSpec::Settle { max_time, .. } | StageSpec::Discharge { max_time, .. } => *max_time,
            StageSpec::Run { time } => *time,
        })
        .sum();
    let steps = (simulated / s.dt_s).ceil();
    // Rate and bytes of the other particles, and how many are balls on the DEM law, which cost
    // what their own lists cost, not what hulls cost.
    let (rate, bytes, balls) = match (s.engine, s.file.contact) {
        (EngineKind::Sphere, _) => (SPHERE_STEPS_PER_S_PER_THREAD, SPHERE_BYTES_PER_PARTICLE, 0.0),
        (EngineKind::Rapier, ContactModel::Dem) => {
            let balls = particle_count(s, |c| matches!(c.shape, ClassShape::Sphere)) as f64;
            (RAPIER_DEM_STEPS_PER_S_PER_THREAD, RAPIER_DEM_BYTES_PER_HULL, balls.min(n))
        }
        (EngineKind::Rapier, ContactModel::Solver) => (RAPIER_STEPS_PER_S_PER_THREAD, RAPIER_BYTES_PER_PARTICLE, 0.0),
    };
    let others = n - balls;
    Estimate {
        simulated_time_s: simulated,
        steps,
        particle_steps: steps * n,
        memory_bytes: 20.0e6 + bytes * others + RAPIER_DEM_BYTES_PER_BALL * balls,
        run_time_s_one_thread: steps * (others / rate + balls / RAPIER_DEM_BALL_STEPS_PER_S_PER_THREAD),
    }
}

/// Particles of the classes `keep` selects, filled and placed (a checked scene's placed
/// particles all name a class).
fn particle_count(s: &Scene, keep: impl Fn(&hopper_dem::scene::Class) -> bool) -> u64 {
    let filled: u64 = s.classes.iter().filter(|c| keep(c)).map(|c| c.fill_count).sum();
    let placed = s.file.particles.iter().filter(|p| s.class_id(&p.class).is_some_and(|i| keep(&s.classes[i]))).count();
    filled + placed as u64
}

fn describe_stage(st: &StageSpec) -> String {
    match st {
        StageSpec::Fill { source: FillSource::Pour { center, radius, mass_rate, speed, bound }, .. } => format!(
            "Fill: pour through a {radius} m inlet at ({}, {}, {}) m ({} within the radius), {mass_rate} kg/s, {speed} m/s down",
            center[0],
            center[1],
            center[2],
            if *bound == hopper_dem::scene::schema::InletBound::Centres { "centres" } else { "whole particles" }
        ),
        StageSpec::Fill { source: FillSource::Packed { region }, .. } => format!("Fill: packed in {region:?}"),
        StageSpec::Settle { until, max_time } => format!("Settle: until {until:?}, at most {max_time} s"),
        StageSpec::Discharge { open, until, max_time, .. } => {
            format!("Discharge: open {open:?}, until {until:?}, at most {max_time} s")
        }
        StageSpec::Run { time } => format!("Run: {time} s"),
    }
}

/// Human-readable form of the report.
pub fn print_text(r: &CheckReport) {
    println!("scene      {}", r.scene);
    println!("engine     {} ({})", r.engine.name(), r.engine_reason);
    println!("contact    {}", r.contact_model);
    println!("rolling    {}", r.rolling_model);
    println!("twisting   {}", r.twisting_model);
    println!("reuse      {}", r.hull_reuse);
    println!(
        "classes    {:<10} {:<10} {:>12} {:<16} {:>9} {:>12} {:>10}",
        "name", "material", "diameter m", "shape", "count", "mass kg", "fraction"
    );
    for c in &r.classes {
        println!(
            "           {:<10} {:<10} {:>12.4e} {:<16} {:>9} {:>12.4e} {:>10.4}",
            c.name, c.material, c.diameter_m, c.shape, c.count, c.mass_kg, c.mass_fraction
        );
    }
    println!("particles  {} in all ({} placed), {:.4e} kg", r.total_particles, r.placed_particles, r.total_mass_kg);
    println!(
        "time step  dt = {:.4e} s = {:.3} T_R; Rayleigh T_R = {:.4e} s (class \"{}\"); limit applied: {} ({:.4e} s: {})",
        r.dt_s,
        r.dt_over_rayleigh,
        r.limit.rayleigh_s,
        r.limit.rayleigh_class,
        r.limit.rule,
        r.limit.max_dt_s,
        if r.limit.rule == "rayleigh" {
            "the contact law is explicit and unstable above T_R"
        } else {
            "no particle may travel more than 0.2 of the smallest radius per step at the scene's largest speed"
        }
    );
    if let Some(c) = &r.limit.stiffest {
        let st = &c.stability;
        println!(
            "stiffest   {} (lever factors {:.2}, {:.2}), head-on at {:.2} m/s: omega dt = {:.3} against the explicit limit {:.3} (ratio {:.2}; 1 at dt = {:.4e} s)",
            c.between, c.lever_factors[0], c.lever_factors[1], r.limit.max_speed_m_per_s, st.omega_dt, st.limit, st.ratio, c.dt_for_limit_s
        );
    }
    for p in &r.pairs {
        println!(
            "pair       {}-{}: E* = {:.3e} Pa, e = {}, beta = {:.4} (linear formula {:.4}), mu = {}, mu_r = {}",
            p.a, p.b, p.e_star_pa, p.restitution, p.beta_calibrated, p.beta_linear, p.friction, p.rolling_friction
        );
    }
    for w in &r.walls {
        println!("wall       {} ({}, {})", w[0], w[1], w[2]);
    }
    for s in &r.stages {
        println!("stage      {s}");
    }
    let e = &r.estimate;
    println!(
        "estimate   at most {:.3} s simulated, {:.3e} steps, {:.3e} particle-steps; memory ~{:.0} MB; ~{:.0} s on one thread (~{:.1} h)",
        e.simulated_time_s, e.steps, e.particle_steps, e.memory_bytes / 1e6, e.run_time_s_one_thread, e.run_time_s_one_thread / 3600.0
    );
    println!("{}", checkpoint_line(r.checkpoint_every_s, r.checkpoint_wall_s, e.run_time_s_one_thread));
    for w in &r.warnings {
        println!("warning    {w}");
    }
}

/// What `run` will checkpoint: by simulated time if the scene asks, and by wall time unless
/// `--no-auto-checkpoint`.
fn checkpoint_line(every_s: Option<f64>, wall: f64, estimate_s: f64) -> String {
    let sim = every_s.map_or(String::new(), |e| format!("every {e} s simulated (output.checkpoint_every) and "));
    let note = if estimate_s > wall {
        format!(
            "the estimate exceeds {:.0} min, so an interrupted run resumes from at most {:.0} min back",
            wall / 60.0,
            wall / 60.0
        )
    } else {
        "a run shorter than that writes none".to_string()
    };
    format!(
        "checkpoint {sim}every {:.0} min of wall time ({note}; run --no-auto-checkpoint turns that off)",
        wall / 60.0
    )
}

/// `check`'s arguments.
#[derive(Debug, clap::Args)]
pub struct CheckArgs {
    /// Scene file (RON).
    pub scene: PathBuf,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

/// `check`.
pub fn cmd(a: CheckArgs) -> miette::Result<ExitCode> {
    let s = hopper_dem::scene::load(&a.scene)?;
    let r = report(&s);
    if a.json {
        println!("{}", serde_json::to_string_pretty(&r).map_err(|e| miette::miette!("{e}"))?);
    } else {
        print_text(&r);
    }
    Ok(ExitCode::SUCCESS)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn hopper_small() -> Scene {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/scenes/good/hopper-small.ron");
        hopper_dem::scene::load(&path).unwrap_or_else(|e| panic!("{e}"))
    }

    /// Spheres on the rapier engine's DEM law are estimated at what their own lists cost
    /// (measured 2.3 times the sphere engine's time on this scene), not at a hull's rate; hull
    /// coarse grains with sphere fines lie between.
    #[test]
    fn balls_on_the_rapier_dem_law_are_estimated_at_the_ball_rate() {
        let sphere = hopper_small();
        let n = sphere.classes.iter().map(|c| c.fill_count).sum::<u64>() as f64;
        let time = |s: &Scene| estimate(s, n, 0.06).run_time_s_one_thread;
        let mut balls = hopper_small();
        balls.engine = EngineKind::Rapier;
        let mut mixed = balls.clone();
        mixed.classes[1].shape = ClassShape::Hull(hopper_dem::verify::hulls::builtin_shape("coke-a"));
        let mut hulls = mixed.clone();
        hulls.classes[0].shape = mixed.classes[1].shape.clone();
        let (t_sphere, t_balls, t_mixed, t_hulls) = (time(&sphere), time(&balls), time(&mixed), time(&hulls));
        assert!(t_balls > t_sphere && t_balls < 3.0 * t_sphere, "{t_balls} s against {t_sphere} s");
        assert!(t_mixed > t_balls && t_mixed < t_hulls, "{t_mixed} s between {t_balls} and {t_hulls} s");
        // All hulls: the hull rate alone (to round-off: n / rate is taken before the product).
        let at_hull_rate = estimate(&hulls, n, 0.06).steps * n / RAPIER_DEM_STEPS_PER_S_PER_THREAD;
        assert!((t_hulls / at_hull_rate - 1.0).abs() < 1e-12, "{t_hulls} s against {at_hull_rate} s");
    }
}
