//! `hopper-dem tradeoff`: the knobs users turn to buy speed, each swept alone from the most
//! accurate setting, with each variant's cost (wall time) and error against that setting.
//!
//! Five families, each with its own reference (its most accurate member, or the default where
//! none is known to be more accurate):
//! - spheres on the sphere engine, reference dt = 0.05 T_R at the scene's shear moduli:
//!   dt at 0.1, 0.2, 0.35 and 0.5 T_R; shear modulus of the particle materials x0.1 and x0.01
//!   (dt 0.05 of the softer T_R, so the step grows as the contacts soften); and the same
//!   spheres on the rapier engine (Rapier balls with the same DEM law), the engine change;
//! - hulls on the rapier engine: one coke-like shape at 64, 32, 16 and 8 vertices (the 64-vertex
//!   hull generated with coke-a's parameters, the coarser ones its farthest-point subsets, so
//!   they are the same shape resolved more coarsely), reference 64;
//! - the contact model: coke-a hulls with Rapier's constraint solver (`contact: Solver`, at its
//!   own larger step) against the same hulls with the DEM law, the reference;
//! - manifold reuse: coke-a hulls with the DEM law (on the default depth, only the hulls' wall
//!   manifolds are reused), every touching pair searched again at every step unless it did not
//!   move (`hull_reuse_gap: 0`, the reference), against reuse bounded by
//!   gap errors of 1e-5, 1e-4 (the default) and 1e-3 of the smallest diameter; the reference
//!   reseeded is this family's own noise floor (hulls scatter otherwise than spheres);
//! - the hull pairs' overlap: coke-a hulls on parry's manifold (`hull_overlap: Manifold`)
//!   against the penetration depth (the default, the reference, reseeded as the family's noise
//!   floor). Neither is exact: the depth keeps an elastic contact's energy to the step's error
//!   and the manifold does not, so the row says what the choice moves and at what cost.
//!
//! Errors against the reference: RMS difference of the discharge curves (mean over classes),
//! the segregation-index difference and the relative mean-discharge-rate difference. The
//! reference rerun with another seed gives the noise floor of those measures: a flowing charge
//! is chaotic, so any change gives another realisation, and errors at the floor are chance. A
//! variant is marked Pareto when no variant of its family is both cheaper and more accurate.

pub mod report;

pub use report::{csv, mark_pareto, table, write_picture};

use super::status::Outcome;
use super::sweep::{Manifest, Study, Sweep};
use super::StudyError;
use crate::output::io_at;
use crate::scene::schema::{ContactModel, EngineChoice, HullOverlap, SceneFile, TimeStep};
use crate::scene::{self, Scene};
use crate::shape::{gen, ShapeFile};
use crate::study::compare::{self, curve_rms, folder};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The knobs `--only` may sweep (the others are a family's reference and its noise floor).
pub const SWEEPABLE: [Knob; 7] =
    [Knob::Dt, Knob::Stiffness, Knob::Engine, Knob::Hull, Knob::Contact, Knob::Reuse, Knob::Overlap];
/// Time steps of the dt sweep, fractions of T_R (the first is the reference).
pub const DT_FRACTIONS: [f64; 5] = [0.05, 0.1, 0.2, 0.35, 0.5];
/// Shear-modulus factors of the stiffness sweep.
pub const STIFFNESS_FACTORS: [f64; 2] = [0.1, 0.01];
/// Gap errors of hull manifold reuse, fractions of the smallest diameter (the first is the
/// reuse family's reference).
pub const REUSE_GAPS: [f64; 4] = [0.0, 1.0e-5, 1.0e-4, 1.0e-3];
/// Hull resolutions, vertices (the first is the hull family's reference).
pub const HULL_VERTICES: [usize; 4] = [64, 32, 16, 8];

/// A family of variants, each measured against the family's reference (its first member).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Family {
    /// Spheres: dt, stiffness and engine against spheres at dt 0.05 T_R.
    Sphere,
    /// Hulls: resolutions against the 64-vertex hull.
    Hull,
    /// Contact model: Rapier's solver against the DEM law on coke-a hulls.
    Contact,
    /// Manifold reuse: looser gap bounds against none on coke-a hulls.
    Reuse,
    /// Hull pairs' overlap: parry's manifold against the penetration depth on coke-a hulls.
    Overlap,
}

/// The knob a variant turns.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Knob {
    /// The family's reference.
    Reference,
    /// The sphere reference with another seed: the scatter of the measures.
    Noise,
    /// Time step.
    Dt,
    /// Shear modulus.
    Stiffness,
    /// Engine.
    Engine,
    /// Hull resolution.
    Hull,
    /// Contact model.
    Contact,
    /// Gap bound of hull manifold reuse.
    Reuse,
    /// Hull pairs' overlap (`hull_overlap`).
    Overlap,
}

macro_rules! named {
    ($t:ty { $($v:ident => $n:literal),* }) => {
        impl $t {
            /// The name, as in the files.
            pub fn name(self) -> &'static str {
                match self { $(Self::$v => $n),* }
            }
        }
        impl std::fmt::Display for $t {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.pad(self.name())
            }
        }
    };
}
named!(Family { Sphere => "sphere", Hull => "hull", Contact => "contact", Reuse => "reuse", Overlap => "overlap" });
named!(Knob { Reference => "reference", Noise => "noise", Dt => "dt", Stiffness => "stiffness", Engine => "engine", Hull => "hull", Contact => "contact", Reuse => "reuse", Overlap => "overlap" });

/// What a variant is, as the sweep manifest keeps it: what its row needs besides its summary.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct KnobMeta {
    /// Label, e.g. `dt 0.2 T_R`.
    pub label: String,
    /// Family.
    pub family: Family,
    /// Knob.
    pub knob: Knob,
    /// Engine that runs it.
    pub engine: String,
    /// Time step, s.
    pub dt_s: f64,
}

/// One variant to run.
#[derive(Debug, Clone)]
pub struct Knobbed {
    /// What it is.
    pub meta: KnobMeta,
    /// The scene to run.
    pub scene: Scene,
}

/// One row of the table.
#[derive(Debug, Clone, Serialize)]
pub struct TradeRow {
    /// Variant label.
    pub variant: String,
    /// Family.
    pub family: Family,
    /// Knob swept (`noise`: the reference with another seed, the scatter of the measures).
    pub knob: Knob,
    /// Engine that ran.
    pub engine: String,
    /// Time step, s.
    pub dt_s: f64,
    /// Particles.
    pub particles: usize,
    /// Wall time, s.
    pub wall_time_s: f64,
    /// Particle-steps per second.
    pub particle_steps_per_second: f64,
    /// Segregation index.
    pub segregation_index: Option<f64>,
    /// Mean discharge rate, kg/s.
    pub discharge_rate_kg_per_s: Option<f64>,
    /// RMS difference of the discharge curves from the reference (mean over classes).
    pub discharge_rms: Option<f64>,
    /// |segregation index - reference's|.
    pub segregation_diff: Option<f64>,
    /// |rate - reference's| / reference's.
    pub rate_rel_diff: Option<f64>,
    /// No variant of the family is both cheaper and more accurate.
    pub pareto: bool,
    /// Why the variant failed.
    pub error: Option<String>,
    /// Output folder.
    pub dir: PathBuf,
}

fn with_dt(mut f: SceneFile, fraction: f64) -> SceneFile {
    f.dt = TimeStep::RayleighFraction(fraction);
    f
}

/// Refuses a seed count without a noise floor and a knob that is not swept.
fn check_args(only: &[Knob], seeds: usize) -> Result<(), StudyError> {
    if seeds < 2 {
        return Err(StudyError::Arg {
            arg: "--seeds",
            reason: format!(
                "the noise floor needs the reference and at least one more seed (got {seeds}; give 2 or more)"
            ),
        });
    }
    if let Some(bad) = only.iter().find(|k| !SWEEPABLE.contains(k)) {
        let knobs: Vec<&str> = SWEEPABLE.iter().map(|k| k.name()).collect();
        return Err(StudyError::Arg {
            arg: "--only",
            reason: format!("{bad} is not swept; knobs: {}", knobs.join(", ")),
        });
    }
    Ok(())
}

/// Every class as the shape `shape` (a shipped name or a file) on the rapier engine.
fn on_rapier(shape: String) -> compare::Variant {
    compare::Variant { label: String::new(), shapes: vec![("*".into(), shape)], engine: EngineChoice::Rapier }
}

/// `base` with every class on coke-a hulls on the rapier engine, its file changed by `edit` and
/// its seed `k` past its own: a variant of the hull families that turn one scene field.
fn coke_a_reseeded(
    base: &Scene,
    k: u64,
    root: &Path,
    mass_scale: f64,
    edit: impl FnOnce(&mut SceneFile),
) -> Result<Scene, StudyError> {
    let mut b = base.clone();
    edit(&mut b.file);
    b.file.seed = b.file.seed.wrapping_add(k);
    compare::variant_scene(&b, &on_rapier("coke-a".into()), root, mass_scale)
}

/// `f` with the shear modulus of every material in `used` times `k`.
fn stiffer(mut f: SceneFile, used: &[String], k: f64) -> SceneFile {
    for (name, m) in f.materials.iter_mut() {
        if used.contains(name) {
            m.shear_modulus *= k;
        }
    }
    f
}

/// The variants for the chosen knobs (`only` empty: all).
pub fn variants(
    base: &Scene,
    root: &Path,
    mass_scale: f64,
    only: &[Knob],
    seeds: usize,
) -> Result<Vec<Knobbed>, StudyError> {
    check_args(only, seeds)?;
    let on = |k: Knob| only.is_empty() || only.contains(&k);
    let spheres = compare::Variant {
        label: String::new(),
        shapes: vec![("*".into(), "sphere".into())],
        engine: EngineChoice::Sphere,
    };
    let s0 = compare::variant_scene(base, &spheres, root, mass_scale)?;
    let load = |f: SceneFile| scene::from_file(&base.path, f);
    let mut out = vec![];
    let mut push = |label: String, family: Family, knob: Knob, scene: Scene| {
        let meta = KnobMeta { label, family, knob, engine: scene.engine.name().to_string(), dt_s: scene.dt_s };
        out.push(Knobbed { meta, scene })
    };
    let reference = load(with_dt(s0.file.clone(), DT_FRACTIONS[0]))?;
    push(format!("reference: dt {} T_R", DT_FRACTIONS[0]), Family::Sphere, Knob::Reference, reference);
    // The reference again with seeds + 1 ... + (seeds - 1): the seed scatter of the error
    // measures. Errors below it are differences a user cannot tell from chance.
    for k in 1..seeds as u64 {
        let mut reseeded = with_dt(s0.file.clone(), DT_FRACTIONS[0]);
        reseeded.seed = reseeded.seed.wrapping_add(k);
        push(format!("noise floor: seed + {k}"), Family::Sphere, Knob::Noise, load(reseeded)?);
    }
    if on(Knob::Dt) {
        for &x in &DT_FRACTIONS[1..] {
            push(format!("dt {x} T_R"), Family::Sphere, Knob::Dt, load(with_dt(s0.file.clone(), x))?);
        }
    }
    if on(Knob::Stiffness) {
        let used: Vec<String> = s0.file.classes.iter().map(|c| c.material.clone()).collect();
        for &k in &STIFFNESS_FACTORS {
            let f = stiffer(with_dt(s0.file.clone(), DT_FRACTIONS[0]), &used, k);
            push(format!("G x{k}"), Family::Sphere, Knob::Stiffness, load(f)?);
        }
    }
    if on(Knob::Engine) {
        let balls = compare::Variant { engine: EngineChoice::Rapier, ..spheres.clone() };
        push(
            "spheres on rapier".into(),
            Family::Sphere,
            Knob::Engine,
            compare::variant_scene(base, &balls, root, mass_scale)?,
        );
    }
    if on(Knob::Hull) {
        for (n, file) in HULL_VERTICES.iter().zip(hull_family(root)?) {
            let hulls = on_rapier(file.display().to_string());
            let knob = if *n == HULL_VERTICES[0] { Knob::Reference } else { Knob::Hull };
            push(
                format!("hull {n} vertices"),
                Family::Hull,
                knob,
                compare::variant_scene(base, &hulls, root, mass_scale)?,
            );
        }
    }
    if on(Knob::Contact) {
        // The contact model: coke-a hulls with the DEM law (the reference) and with Rapier's
        // solver (`contact: Solver`, at its own step), same seed and feed.
        let hulls = on_rapier("coke-a".into());
        let dem = compare::variant_scene(base, &hulls, root, mass_scale)?;
        push("coke-a, DEM law".into(), Family::Contact, Knob::Reference, dem);
        let mut solver_base = base.clone();
        solver_base.file.contact = ContactModel::Solver;
        let solver = compare::variant_scene(&solver_base, &hulls, root, mass_scale)?;
        push("coke-a, Rapier solver".into(), Family::Contact, Knob::Contact, solver);
    }
    if on(Knob::Reuse) {
        // The scene at gap bound `g` with the seed `k` past its own.
        let at = |g: f64, k: u64| coke_a_reseeded(base, k, root, mass_scale, |f| f.hull_reuse_gap = Some(g));
        let tight = REUSE_GAPS[0];
        push(format!("coke-a, reuse gap {tight}"), Family::Reuse, Knob::Reference, at(tight, 0)?);
        for k in 1..seeds as u64 {
            push(format!("reuse gap {tight}, seed + {k}"), Family::Reuse, Knob::Noise, at(tight, k)?);
        }
        for &g in &REUSE_GAPS[1..] {
            push(format!("coke-a, reuse gap {g:e}"), Family::Reuse, Knob::Reuse, at(g, 0)?);
        }
    }
    if on(Knob::Overlap) {
        // The scene on `overlap` with the seed `k` past its own.
        let at = |o: HullOverlap, k: u64| coke_a_reseeded(base, k, root, mass_scale, |f| f.hull_overlap = o);
        let depth = HullOverlap::Depth;
        push("coke-a, depth".into(), Family::Overlap, Knob::Reference, at(depth, 0)?);
        for k in 1..seeds as u64 {
            push(format!("depth, seed + {k}"), Family::Overlap, Knob::Noise, at(depth, k)?);
        }
        push("coke-a, manifold".into(), Family::Overlap, Knob::Overlap, at(HullOverlap::Manifold, 0)?);
    }
    Ok(out)
}

/// Writes the hull family's shape files into `root/shapes/` and returns their paths, finest
/// first.
fn hull_family(root: &Path) -> Result<Vec<PathBuf>, StudyError> {
    let params = gen::GenParams {
        name: "coke-a-64".into(),
        seed: 11,
        vertices: HULL_VERTICES[0],
        aspect: [1.0, 0.8, 0.7],
        roughness: 0.3,
    };
    let fine = gen::generate(&params)?;
    let dir = root.join("shapes");
    std::fs::create_dir_all(&dir).map_err(io_at(&dir))?;
    let mut files = vec![];
    for &n in &HULL_VERTICES {
        let f = ShapeFile {
            name: format!("coke-a-{n}"),
            vertices: farthest_points(&fine.vertices, n),
            provenance: format!("the {n} farthest-point-sampled vertices of: {}", fine.provenance),
        };
        let p = dir.join(format!("coke-a-{n}.ron"));
        crate::output::write_atomic(&p, gen::to_ron(&f).as_bytes())?;
        files.push(std::fs::canonicalize(&p).map_err(io_at(&p))?);
    }
    Ok(files)
}

/// `n` of the points, chosen greedily each farthest from those already chosen (starting
/// from the one farthest from the centroid); in input order. Vertices of a convex polyhedron
/// stay in convex position, so every one chosen is a vertex of the coarser hull.
pub fn farthest_points(pts: &[[f64; 3]], n: usize) -> Vec<[f64; 3]> {
    let d2 = |a: &[f64; 3], b: &[f64; 3]| (0..3).map(|k| (a[k] - b[k]).powi(2)).sum::<f64>();
    let m = pts.len().max(1) as f64;
    let c = pts.iter().fold([0.0; 3], |s, p| [s[0] + p[0] / m, s[1] + p[1] / m, s[2] + p[2] / m]);
    let first = (0..pts.len()).max_by(|&i, &j| d2(&pts[i], &c).total_cmp(&d2(&pts[j], &c)));
    let Some(first) = first else { return vec![] };
    let mut chosen = vec![first];
    let mut near: Vec<f64> = pts.iter().map(|p| d2(p, &pts[first])).collect();
    while chosen.len() < n.min(pts.len()) {
        let next = (0..pts.len()).max_by(|&i, &j| near[i].total_cmp(&near[j])).expect("points left");
        chosen.push(next);
        for (k, p) in pts.iter().enumerate() {
            near[k] = near[k].min(d2(p, &pts[next]));
        }
    }
    chosen.sort_unstable();
    chosen.into_iter().map(|i| pts[i]).collect()
}

/// The sweep of a tradeoff: one task per variant, in its own folder.
pub fn sweep(base: &Scene, vs: Vec<Knobbed>, mass_scale: f64) -> Sweep {
    let knobs = vs.iter().map(|v| v.meta.clone()).collect();
    let tasks = vs.into_iter().map(|v| (v.meta.label.clone(), PathBuf::from(folder(&v.meta.label)), v.scene)).collect();
    Sweep::new(&base.path, Study::Tradeoff { knobs, mass_scale }, tasks)
}

/// The rows from the tasks' outcomes (see [`crate::study::status::outcomes`]).
pub fn collect(root: &Path, m: &Manifest, done: &[Outcome]) -> Result<Vec<TradeRow>, StudyError> {
    let Study::Tradeoff { knobs, .. } = &m.study else {
        return Err(StudyError::WrongStudy { dir: root.to_path_buf(), found: m.study.describe(), wanted: "tradeoff" });
    };
    Ok(rows(knobs, done, root))
}

/// Runs a tradeoff on this machine, `jobs` variants at a time (finished ones are read back,
/// interrupted ones resume), and returns the rows.
pub fn tradeoff(
    base: &Scene,
    vs: Vec<Knobbed>,
    mass_scale: f64,
    root: &Path,
    jobs: usize,
) -> Result<Vec<TradeRow>, StudyError> {
    let sw = sweep(base, vs, mass_scale);
    let done = crate::study::sweep::run_here(&sw, root, jobs, "variant")?;
    let m = &sw.manifest;
    collect(root, m, &done)
}

fn rows(vs: &[KnobMeta], done: &[Outcome], root: &Path) -> Vec<TradeRow> {
    // Each family's reference is its first member.
    let reference = |family: Family| {
        vs.iter().zip(done).find(|(v, _)| v.family == family).and_then(|(_, d)| d.as_ref().ok().map(|d| &d.0))
    };
    let mut rows: Vec<TradeRow> = vs
        .iter()
        .zip(done)
        .map(|(v, d)| {
            let mut row = TradeRow {
                variant: v.label.clone(),
                family: v.family,
                knob: v.knob,
                engine: v.engine.clone(),
                dt_s: v.dt_s,
                particles: 0,
                wall_time_s: 0.0,
                particle_steps_per_second: 0.0,
                segregation_index: None,
                discharge_rate_kg_per_s: None,
                discharge_rms: None,
                segregation_diff: None,
                rate_rel_diff: None,
                pareto: false,
                error: None,
                dir: root.join(folder(&v.label)),
            };
            let (s, dir) = match d {
                Ok(x) => x,
                Err(e) => {
                    row.error = Some(e.clone());
                    return row;
                }
            };
            let r = reference(v.family);
            row.particles = s.n_particles;
            row.wall_time_s = s.wall_time;
            row.particle_steps_per_second = s.particle_steps_per_second;
            row.segregation_index = s.segregation_index;
            row.discharge_rate_kg_per_s = s.discharge_rate.as_ref().map(|f| f.mean);
            row.dir = dir.clone();
            if let Some(r) = r {
                row.discharge_rms = match (&r.discharge, &s.discharge) {
                    (Some(a), Some(b)) if !a.classes.is_empty() => {
                        Some((0..a.classes.len()).map(|c| curve_rms(a, b, c)).sum::<f64>() / a.classes.len() as f64)
                    }
                    _ => None,
                };
                row.segregation_diff = r.segregation_index.zip(s.segregation_index).map(|(a, b)| (a - b).abs());
                row.rate_rel_diff = r
                    .discharge_rate
                    .as_ref()
                    .zip(s.discharge_rate.as_ref())
                    .map(|(a, b)| (a.mean - b.mean).abs() / a.mean.abs().max(1e-300));
            }
            row
        })
        .collect();
    mark_pareto(&mut rows);
    rows
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(label: &str, family: Family, t: f64, e: f64) -> TradeRow {
        TradeRow {
            variant: label.into(),
            family,
            knob: if label == "noise" { Knob::Noise } else { Knob::Dt },
            engine: "sphere".into(),
            dt_s: 1e-5,
            particles: 1,
            wall_time_s: t,
            particle_steps_per_second: 1.0,
            segregation_index: None,
            discharge_rate_kg_per_s: None,
            discharge_rms: Some(e),
            segregation_diff: None,
            rate_rel_diff: None,
            pareto: false,
            error: None,
            dir: PathBuf::new(),
        }
    }

    #[test]
    fn pareto_marks_only_rows_no_other_row_of_the_family_beats_on_both() {
        let mut r = vec![
            row("ref", Family::Sphere, 100.0, 0.0),
            row("fast-good", Family::Sphere, 10.0, 0.01),
            row("slow-bad", Family::Sphere, 50.0, 0.05),
            row("fastest-worst", Family::Sphere, 5.0, 0.2),
            row("hull", Family::Hull, 500.0, 0.3),
            row("noise", Family::Sphere, 1.0, 0.001),
        ];
        mark_pareto(&mut r);
        let marked: Vec<&str> = r.iter().filter(|r| r.pareto).map(|r| r.variant.as_str()).collect();
        assert_eq!(marked, ["ref", "fast-good", "fastest-worst", "hull"]);
    }

    #[test]
    fn farthest_points_keep_the_extremes_and_the_count() {
        let pts: Vec<[f64; 3]> = (0..20).map(|i| [i as f64, 0.0, 0.0]).collect();
        let p = farthest_points(&pts, 3);
        assert_eq!(p.len(), 3);
        assert!(p.contains(&[0.0, 0.0, 0.0]) && p.contains(&[19.0, 0.0, 0.0]), "{p:?}");
        assert_eq!(farthest_points(&pts, 50).len(), 20);
    }

    /// The variants of `family` that `--only knob` makes of the reduced hopper with `seeds`
    /// seeds (their scenes written under a folder named after `knob`, removed before the
    /// return), and the hopper's own seed. Each is coke-a hulls on the DEM law.
    fn family_of(knob: Knob, family: Family, seeds: usize) -> (Vec<Knobbed>, u64) {
        let base = crate::scene::load(std::path::Path::new("scenes/pw-hopper-reduced.ron")).unwrap();
        let dir = std::env::temp_dir().join(format!("hopper-dem-tradeoff-{knob}-{}", std::process::id()));
        let vs = variants(&base, &dir, 0.05, &[knob], seeds).unwrap();
        let _ = std::fs::remove_dir_all(dir);
        let fam: Vec<Knobbed> = vs.into_iter().filter(|v| v.meta.family == family).collect();
        for v in &fam {
            assert_eq!(v.scene.engine, crate::scene::EngineKind::Rapier, "{}", v.meta.label);
            assert_eq!(v.scene.file.contact, ContactModel::Dem, "{}", v.meta.label);
            assert!(v.scene.classes.iter().all(|c| matches!(c.shape, crate::scene::ClassShape::Hull(_))));
        }
        (fam, base.file.seed)
    }

    /// `--only reuse` turns the gap bound alone: coke-a hulls on the DEM law at each bound of
    /// [`REUSE_GAPS`], the tightest first as the reference, and the reference reseeded as the
    /// family's noise floor; the scenes differ in nothing else.
    #[test]
    fn the_reuse_family_turns_the_gap_bound_alone() {
        let (reuse, seed) = family_of(Knob::Reuse, Family::Reuse, 2);
        let knobs: Vec<Knob> = reuse.iter().map(|v| v.meta.knob).collect();
        assert_eq!(knobs, [Knob::Reference, Knob::Noise, Knob::Reuse, Knob::Reuse, Knob::Reuse]);
        let gaps: Vec<Option<f64>> = reuse.iter().map(|v| v.scene.file.hull_reuse_gap).collect();
        assert_eq!(gaps, [Some(0.0), Some(0.0), Some(1.0e-5), Some(1.0e-4), Some(1.0e-3)]);
        let seeds: Vec<u64> = reuse.iter().map(|v| v.scene.file.seed).collect();
        assert_eq!(seeds, [seed, seed + 1, seed, seed, seed]);
        for v in &reuse {
            let mut same = v.scene.file.clone();
            (same.hull_reuse_gap, same.seed) = (reuse[0].scene.file.hull_reuse_gap, seed);
            assert_eq!(same, reuse[0].scene.file, "{} differs in more than its bound", v.meta.label);
        }
    }

    /// `--only overlap` turns the hull pairs' overlap alone: coke-a hulls on the DEM law on
    /// the penetration depth (the reference), reseeded as the family's noise floor, and on
    /// parry's manifold; the scenes differ in nothing else.
    #[test]
    fn the_overlap_family_turns_the_overlap_alone() {
        use HullOverlap::{Depth, Manifold};
        let (fam, seed) = family_of(Knob::Overlap, Family::Overlap, 3);
        let knobs: Vec<Knob> = fam.iter().map(|v| v.meta.knob).collect();
        assert_eq!(knobs, [Knob::Reference, Knob::Noise, Knob::Noise, Knob::Overlap]);
        let overlaps: Vec<HullOverlap> = fam.iter().map(|v| v.scene.file.hull_overlap).collect();
        assert_eq!(overlaps, [Depth, Depth, Depth, Manifold]);
        let seeds: Vec<u64> = fam.iter().map(|v| v.scene.file.seed).collect();
        assert_eq!(seeds, [seed, seed + 1, seed + 2, seed]);
        for v in &fam {
            let mut same = v.scene.file.clone();
            (same.hull_overlap, same.seed) = (Depth, seed);
            assert_eq!(same, fam[0].scene.file, "{} differs in more than its overlap", v.meta.label);
        }
    }

    #[test]
    fn the_hull_family_is_one_shape_at_four_resolutions() {
        let dir = std::env::temp_dir().join(format!("hopper-dem-tradeoff-unit-{}", std::process::id()));
        let files = hull_family(&dir).unwrap();
        let hulls: Vec<_> = files.iter().map(|f| crate::shape::load_hull(f).unwrap()).collect();
        for (h, n) in hulls.iter().zip(HULL_VERTICES) {
            assert_eq!(h.vertices.len(), n, "{}", h.name);
        }
        // Coarser hulls are inside the finer ones: their volume (before normalisation) shrinks.
        assert!(hulls.windows(2).all(|w| w[1].volume < w[0].volume));
        let _ = std::fs::remove_dir_all(dir);
    }
}
