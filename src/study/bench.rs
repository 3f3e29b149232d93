//! The benchmark of record (`docs/DESIGN.md`, Performance): settled beds of 10,000 particles in a
//! 0.1 m x 0.1 m box, E = 2.5e7 Pa, ν = 0.25, e = 0.45, μ = 0.5, μ_r = 0.2 (CDT), dt = 1e-5 s,
//! skin 1.5 mm (the LIGGGHTS decks in `peers/liggghts`). Each bed is packed, settled
//! (untimed, at most 0.4 s as the peer deck does), then `steps` steps are timed inside the
//! engine. Figures are printed, never asserted. The hull beds (coke-a) are settled once with
//! Rapier's solver and then timed four ways: `bed-hull-10k` with the DEM law at the bed of
//! record's dt (1e-5 s), the hull pairs on their penetration depth (the default),
//! `bed-hull-10k-manifold` the same on parry's manifolds (`hull_overlap: Manifold`),
//! `bed-hull-10k-solver` with the solver model (`contact: Solver`) and
//! `bed-hull-10k-plain` with plain Rapier (solver contacts, no hook, no rolling), both at
//! 1e-4 s, the step the solver is used at. Since their steps differ, each row also gives the
//! simulated seconds per wall hour. `bed-rapier-ball-10k` is Rapier balls with the solver.
//!
//! `bed-tri-10k` (3 / 9 / 14.16 mm spheres, equal mass fractions) is timed on the rapier engine
//! too, with the DEM law: `bed-tri-10k-rapier` the same settled spheres, and
//! `bed-tri-10k-mixed` with coke-a medium and large grains among the sphere fines (the shape
//! study's mixed variant), packed and settled with the DEM law itself. Against `bed-tri-10k`
//! they give what the rapier engine costs for sphere fines, alone and among hulls.
//!
//! `bin-discharge-20k` is the flowing counterpart (the LIGGGHTS deck B2 in `peers/liggghts`):
//! 20,000 spheres of 3 mm, same material, packed in a cylinder of 0.05 m radius, settled on a
//! closed floor; then the gate over a 20 mm central orifice is removed, the flow runs 0.1 s
//! untimed to develop, and `steps` steps of the discharge are timed, particles that fall 0.05 m
//! below the floor removed every 1 ms (LIGGGHTS deletes them as they leave its box).

use crate::engine::{Frame, NewParticle};
use crate::run::{self, RunOptions};
use crate::scene::schema::*;
use crate::scene::{self, Scene};
use crate::study::StudyError;
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::Path;
use std::time::Instant;

/// One benchmark's figures.
#[derive(Debug, Clone, Serialize, serde::Deserialize)]
pub struct BenchResult {
    /// Bed name.
    pub name: String,
    /// Engine.
    pub engine: String,
    /// "sphere" or the hull's name.
    pub shape: String,
    /// Particles in the bed.
    pub particles: usize,
    /// Worker threads.
    pub threads: usize,
    /// Steps timed.
    pub steps: u64,
    /// Wall time of the timed steps, s.
    pub wall_time: f64,
    /// Particle-steps per second over the timed steps.
    pub particle_steps_per_second: f64,
    /// Peak resident memory of the process, bytes.
    pub peak_rss_bytes: u64,
    /// Kinetic energy per mass at the start of timing, J/kg (how settled the bed was).
    pub settled_ke_per_mass: f64,
    /// Simulation state (particles and contact lists) per particle, bytes.
    pub engine_bytes_per_particle: f64,
    /// Time step, s.
    #[serde(default)]
    pub dt: f64,
    /// Contact model: "dem" or "solver".
    #[serde(default)]
    pub contact: String,
    /// Simulated seconds per hour of wall time.
    #[serde(default)]
    pub simulated_s_per_wall_hour: f64,
}

/// Bed names `hopper-dem bench` knows, in order.
pub const BEDS: [&str; 12] = [
    "bed-mono-10k",
    "bed-mono-10k-norolling",
    "bed-mono-10k-epsd",
    "bed-tri-10k",
    "bed-tri-10k-rapier",
    "bed-tri-10k-mixed",
    "bed-hull-10k",
    "bed-hull-10k-manifold",
    "bed-hull-10k-solver",
    "bed-hull-10k-plain",
    "bed-rapier-ball-10k",
    "bin-discharge-20k",
];

/// Radius of the flowing bench's bin, m, and of its orifice (B2's D_o = 20 mm).
const BIN_RADIUS_M: f64 = 0.05;
const ORIFICE_RADIUS_M: f64 = 0.01;

/// Simulated time the flowing bench's discharge runs untimed before timing, s.
const FLOW_WARM_UP_S: f64 = 0.1;

/// The scene of a bed, or why it cannot be built.
pub fn bed_scene(name: &str) -> Result<Scene, StudyError> {
    let (rolling, mu_r) = match name {
        "bed-mono-10k" | "bed-tri-10k" | "bed-tri-10k-rapier" | "bed-tri-10k-mixed" => (RollingModel::Cdt, 0.2),
        "bed-mono-10k-norolling" => (RollingModel::None, 0.0),
        "bed-mono-10k-epsd" => (RollingModel::Epsd, 0.2),
        "bed-hull-10k" | "bed-hull-10k-manifold" | "bed-hull-10k-solver" | "bed-rapier-ball-10k" => {
            (RollingModel::Cdt, 0.2)
        }
        "bed-hull-10k-plain" => (RollingModel::None, 0.0),
        "bin-discharge-20k" => (RollingModel::Cdt, 0.2),
        _ => {
            return Err(StudyError::Arg {
                arg: "--only",
                reason: format!("no bed named {name}; known: {}", BEDS.join(", ")),
            })
        }
    };
    let tri = name.starts_with("bed-tri-10k");
    let classes = if tri {
        // Equal mass fractions of 3 / 9 / 14.16 mm, N = 10,000 (gen_init.py b1_poly).
        vec![("small", 3.0e-3, 9555), ("medium", 9.0e-3, 354), ("large", 14.16e-3, 91)]
    } else if name == "bin-discharge-20k" {
        vec![("small", 3.0e-3, 20_000)]
    } else {
        vec![("small", 3.0e-3, 10_000)]
    };
    let mixed = name == "bed-tri-10k-mixed";
    let rapier = name.starts_with("bed-hull") || name.starts_with("bed-rapier") || (tri && name != "bed-tri-10k");
    let hull = name.starts_with("bed-hull");
    // Hulls are packed by their bounding spheres (coke-a: 0.77 d), so they need a taller region.
    let z_top = match name {
        "bed-tri-10k-mixed" => 0.3,
        _ if tri => 0.16,
        _ if hull => 0.15,
        _ => 0.06,
    };
    // Rapier's constraint solver holds this bed at 1e-4 s (its geometric limit here is 1.07e-4 s);
    // the DEM law (every tri bed's) runs at the bed of record's 1e-5 s.
    let dem_hulls = name == "bed-hull-10k" || name == "bed-hull-10k-manifold";
    let solver = rapier && !dem_hulls && !tri;
    let dt = if solver { 1.0e-4 } else { 1.0e-5 };
    let mut materials = BTreeMap::new();
    materials.insert("grain".to_string(), MaterialSpec { density: 1000.0, shear_modulus: 2.5e7 / 2.5, poisson: 0.25 });
    let file = SceneFile {
        name: name.to_string(),
        seed: 1,
        engine: if rapier { EngineChoice::Rapier } else { EngineChoice::Sphere },
        gravity: [0.0, 0.0, -9.81],
        dt: TimeStep::Fixed(dt),
        materials,
        interactions: vec![InteractionSpec {
            a: "grain".into(),
            b: "grain".into(),
            restitution: 0.45,
            friction: 0.5,
            rolling_friction: mu_r,
        }],
        rolling_model: rolling,
        twisting_model: TwistingModel::None,
        contact: if solver { ContactModel::Solver } else { ContactModel::Dem },
        classes: classes
            .iter()
            .map(|(n, d, c)| ClassSpec {
                name: n.to_string(),
                material: "grain".into(),
                diameter: *d,
                shape: ShapeSpec::Sphere,
                count: Some(*c),
                mass_fraction: None,
            })
            .collect(),
        total_mass: None,
        walls: bed_walls(name),
        particles: vec![],
        stages: vec![
            StageSpec::Fill { source: FillSource::Packed { region: bed_region(name, z_top) }, max_time: None },
            StageSpec::Settle { until: SettleUntil::KineticEnergyPerMassBelow(1.0e-6), max_time: 0.4 },
        ],
        measure: MeasureSpec::default(),
        output: OutputSpec::default(),
        neighbor_skin: Some(1.5e-3),
        hull_reuse_gap: None,
        hull_overlap: if name == "bed-hull-10k-manifold" { HullOverlap::Manifold } else { Default::default() },
    };
    let mut scene = scene::from_file(Path::new(name), file)?;
    let coke_a = || crate::scene::ClassShape::Hull(crate::verify::hulls::builtin_shape("coke-a"));
    if hull {
        scene.classes[0].shape = coke_a();
    }
    if mixed {
        // Sphere fines with coke-a medium and large grains, the shape study's mixed variant.
        scene.classes[1].shape = coke_a();
        scene.classes[2].shape = coke_a();
    }
    Ok(scene)
}

/// The walls of a bed: the benchmark of record's open box, or B2's bin with a gated orifice.
fn bed_walls(name: &str) -> Vec<WallSpec> {
    if name != "bin-discharge-20k" {
        return vec![WallSpec::Box {
            name: "box".into(),
            material: "grain".into(),
            min: [0.0; 3],
            max: [0.1, 0.1, 0.4],
            open_top: true,
        }];
    }
    let disk = |name: &str, radius: f64, hole: Option<f64>| WallSpec::Disk {
        name: name.into(),
        material: "grain".into(),
        center: [0.0; 3],
        normal: [0.0, 0.0, 1.0],
        radius,
        hole_radius: hole,
    };
    vec![
        WallSpec::Cylinder {
            name: "bin".into(),
            material: "grain".into(),
            radius: BIN_RADIUS_M,
            z_min: 0.0,
            z_max: 0.3,
        },
        disk("floor", BIN_RADIUS_M, Some(ORIFICE_RADIUS_M)),
        disk("gate", ORIFICE_RADIUS_M + 0.002, None),
    ]
}

/// Where a bed is packed: B2's cylinder (gen_init.py b2: 0.2 mm margin, up to 0.13 m), else the
/// box up to `z_top`.
fn bed_region(name: &str, z_top: f64) -> Region {
    if name == "bin-discharge-20k" {
        Region::Cylinder { radius: BIN_RADIUS_M - 0.0002, z_min: 0.0002, z_max: 0.13 }
    } else {
        Region::Box { min: [0.0002, 0.0002, 0.0002], max: [0.0998, 0.0998, z_top] }
    }
}

/// Peak resident set size of this process, bytes (Linux `VmHWM`; 0 elsewhere).
pub fn peak_rss_bytes() -> u64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmHWM:"))
                .and_then(|l| l.split_whitespace().nth(1))
                .and_then(|k| k.parse::<u64>().ok())
        })
        .map_or(0, |kb| kb * 1024)
}

/// The settled bed: packed and settled once, then kept in the system's temporary folder
/// (`hopper-dem-bench/<name>.json`) so repeated benchmarks skip the untimed settling. Every hull
/// bed starts from the one settled with the solver (settling 0.4 s at the DEM law's 1e-5 s would
/// take hours and time nothing).
fn settled_bed(s: &Scene) -> Result<Frame, StudyError> {
    if s.file.name.starts_with("bed-hull") && s.file.name != "bed-hull-10k-solver" {
        return settled_bed(&bed_scene("bed-hull-10k-solver")?);
    }
    // The same spheres under the same law: the sphere engine's settled bed.
    if s.file.name == "bed-tri-10k-rapier" {
        return settled_bed(&bed_scene("bed-tri-10k")?);
    }
    let dir = std::env::temp_dir().join("hopper-dem-bench");
    let path = dir.join(format!("{}-v{}.json", s.file.name, env!("CARGO_PKG_VERSION")));
    if let Some(f) = std::fs::read(&path).ok().and_then(|b| serde_json::from_slice::<Frame>(&b).ok()) {
        return Ok(f);
    }
    let (outcome, _) = run::run_keep(s, &RunOptions { quiet: true, ..Default::default() })?;
    let _ = std::fs::create_dir_all(&dir);
    if let Ok(bytes) = serde_json::to_vec(&outcome.frame) {
        let _ = crate::output::write_atomic(&path, &bytes);
    }
    Ok(outcome.frame)
}

/// Packs and settles a bed, then times `steps` steps on `threads` threads.
pub fn run_bed(name: &str, threads: usize, steps: u64) -> Result<BenchResult, StudyError> {
    let s = bed_scene(name)?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|source| StudyError::Threads { threads, source })?;
    pool.install(|| {
        let f = settled_bed(&s)?;
        let ke = f.kinetic_energy_j() / f.total_mass_kg().max(1e-300);
        let mut engine = crate::engine::build(&s)?;
        // The solver's settled bed overlaps by up to a few % of d, several times the Hertz
        // overlap of this stiffness: under the DEM law it would burst. Spread 3% in height, it
        // starts with the contacts just open and falls back together in the warm-up.
        let spread =
            if s.file.contact == ContactModel::Dem && s.file.name.starts_with("bed-hull") { 1.03 } else { 1.0 };
        let batch: Vec<NewParticle> = (0..f.len())
            .map(|i| NewParticle {
                class: f.class[i],
                position_m: [f.position_m[i][0], f.position_m[i][1], f.position_m[i][2] * spread],
                velocity_m_per_s: f.velocity_m_per_s[i],
                angular_velocity_rad_per_s: f.angular_velocity_rad_per_s[i],
                orientation: f.orientation[i],
            })
            .collect();
        engine.insert(&batch);
        // Warm up: the first steps rebuild lists and rebuild contact history (a spread bed
        // falls back together: 2,000 steps, 0.02 s). The flowing bench opens its gate and lets
        // the flow develop.
        let flowing = name == "bin-discharge-20k";
        let warm_up = if flowing {
            engine.command(&crate::engine::WallCommand::Remove("gate".into()))?;
            (FLOW_WARM_UP_S / s.dt_s).round() as u64
        } else if spread > 1.0 {
            2000
        } else {
            50
        };
        let capture_every = ((1.0e-3 / s.dt_s).round() as u64).max(1);
        let mut frame = Frame::default();
        let mut step = |k: u64, engine: &mut Box<dyn crate::engine::Engine>| -> Result<(), StudyError> {
            engine.step(s.dt_s)?;
            if flowing && k % capture_every == 0 {
                engine.frame(&mut frame);
                let out: Vec<_> =
                    (0..frame.len()).filter(|&i| frame.position_m[i][2] < -0.05).map(|i| frame.id[i]).collect();
                engine.remove(&out);
            }
            Ok(())
        };
        for k in 1..=warm_up {
            step(k, &mut engine)?;
        }
        let n0 = engine.len();
        let t = Instant::now();
        let mut particle_steps = 0.0;
        for k in 1..=steps {
            particle_steps += engine.len() as f64;
            step(k, &mut engine)?;
        }
        let wall = t.elapsed().as_secs_f64();
        Ok(BenchResult {
            name: name.to_string(),
            engine: engine.name().to_string(),
            shape: shapes(&s),
            particles: n0,
            threads,
            steps,
            wall_time: wall,
            particle_steps_per_second: particle_steps / wall,
            peak_rss_bytes: peak_rss_bytes(),
            settled_ke_per_mass: ke,
            engine_bytes_per_particle: engine.memory_bytes() as f64 / engine.len().max(1) as f64,
            dt: s.dt_s,
            contact: match (s.engine, s.file.contact) {
                (crate::scene::EngineKind::Rapier, ContactModel::Solver) => "solver".into(),
                _ => "dem".into(),
            },
            simulated_s_per_wall_hour: steps as f64 * s.dt_s / wall * 3600.0,
        })
    })
}

/// The shapes of a bed's classes, each once, in class order ("sphere+coke-a").
fn shapes(s: &Scene) -> String {
    let mut names: Vec<String> = vec![];
    for c in &s.classes {
        let n = match &c.shape {
            crate::scene::ClassShape::Sphere => "sphere".to_string(),
            crate::scene::ClassShape::Hull(h) => h.name.clone(),
        };
        if !names.contains(&n) {
            names.push(n);
        }
    }
    names.join("+")
}

/// Prints results as a table.
pub fn print_table(results: &[BenchResult]) {
    println!(
        "{:<24} {:<7} {:<7} {:>8} {:>9} {:>7} {:>6} {:>9} {:>14} {:>9} {:>10} {:>10} {:>8}",
        "bed",
        "engine",
        "contact",
        "dt s",
        "particles",
        "threads",
        "steps",
        "wall s",
        "particle-st/s",
        "sim s/h",
        "peak MB",
        "KE/m J/kg",
        "B/part"
    );
    for r in results {
        println!(
            "{:<24} {:<7} {:<7} {:>8.1e} {:>9} {:>7} {:>6} {:>9.3} {:>14.3e} {:>9.3} {:>10.1} {:>10.1e} {:>8.0}",
            r.name,
            r.engine,
            r.contact,
            r.dt,
            r.particles,
            r.threads,
            r.steps,
            r.wall_time,
            r.particle_steps_per_second,
            r.simulated_s_per_wall_hour,
            r.peak_rss_bytes as f64 / 1e6,
            r.settled_ke_per_mass,
            r.engine_bytes_per_particle
        );
    }
}
