//! `hopper-dem compare`: one scene run per shape and engine variant and per seed, with the same
//! feed, and the figures side by side with their seed scatter: what shape changes, whether that
//! exceeds the chaos of a flowing charge, and what it costs.
//!
//! A variant is a shape for every class (`coke-a`), or per class (`large=coke-a+medium=cube`),
//! on an engine. Spheres may run on the sphere engine or as Rapier balls, hulls only on the
//! rapier engine, so a table with `sphere@sphere`, `sphere@rapier` and `coke-a@rapier` separates
//! the engine's effect from the shape's. Both engines run the same DEM law, at the scene's dt
//! (on rapier at most half that engine's limit). With `contact: Solver` the rapier variants run
//! at half the solver's geometric limit (a particle moves at most 0.1 of the smallest radius
//! per step at the scene's largest speed); at the full limit the contact spring is capped at
//! 1/(8 dt) and a coarse coke-a hull landing on a fine one on the gate of the reduced hopper
//! drove it 0.5 d deep. Every variant runs with `--seeds K` seeds (the scene's seed, +1, ...),
//! each into its own folder `<variant>/seed-<seed>/`, as the tasks of a sweep
//! ([`crate::study::sweep`], run here or on Slurm); a run whose `summary.json` exists is not
//! rerun and an interrupted one resumes from its checkpoints. [`figures`] turns the runs into
//! means, intervals and verdicts; [`report`] prints and draws them.

pub mod figures;
pub mod report;

pub use figures::{Row, FIGURES};
pub use report::{csv, table, write_overlays};

use super::status::Outcome;
use super::sweep::{self, Manifest, Study, Sweep};
use super::StudyError;
use crate::output::io_at;
use crate::output::summary::Summary;
use crate::scene::derive::StiffestContact;
use crate::scene::schema::{ContactModel, EngineChoice, SceneFile, ShapeSpec, TimeStep};
use crate::scene::{self, EngineKind, Scene};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// dt of a rapier variant as a fraction of that engine's geometric limit.
pub const RAPIER_DT_FRACTION: f64 = 0.5;

/// One variant to run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Variant {
    /// Label, e.g. `coke-a@rapier`.
    pub label: String,
    /// Shape per class name ("sphere" or a shape name or file), `*` for every class.
    pub shapes: Vec<(String, String)>,
    /// Engine.
    pub engine: EngineChoice,
}

/// Parses `--shapes` and pairs each with `engines` into variants (no engines, or `Auto`: the
/// sphere engine for all-sphere shapes, else rapier). Hull shapes on the sphere engine are left
/// out (it runs spheres only).
pub fn variants(shapes: &[String], engines: &[EngineChoice]) -> Result<Vec<Variant>, StudyError> {
    let mut out = vec![];
    for spec in shapes {
        let mut per_class = vec![];
        for part in spec.split('+') {
            match part.split_once('=') {
                Some((class, shape)) => per_class.push((class.trim().to_string(), shape.trim().to_string())),
                None => per_class.push(("*".to_string(), part.trim().to_string())),
            }
        }
        let all_spheres = per_class.iter().all(|(_, s)| s == "sphere");
        let auto = if all_spheres { EngineChoice::Sphere } else { EngineChoice::Rapier };
        let engines = if engines.is_empty() { &[EngineChoice::Auto][..] } else { engines };
        for e in engines.iter().map(|&e| if e == EngineChoice::Auto { auto } else { e }) {
            if e == EngineChoice::Sphere && !all_spheres {
                continue;
            }
            let name = if e == EngineChoice::Sphere { "sphere" } else { "rapier" };
            out.push(Variant { label: format!("{spec}@{name}"), shapes: per_class.clone(), engine: e });
        }
    }
    if out.is_empty() {
        return Err(StudyError::Arg {
            arg: "--engines",
            reason: "no variant to run: hull shapes need the rapier engine (add rapier to --engines)".into(),
        });
    }
    Ok(out)
}

/// Where a shape name points: a shipped shape (written into `dir/shapes/`), or a file.
pub fn shape_file(name: &str, dir: &Path) -> Result<PathBuf, StudyError> {
    if let Some(h) = crate::shape::shipped(name) {
        let f = crate::shape::ShapeFile {
            name: h.name.clone(),
            vertices: h.vertices.iter().map(crate::math::arr).collect(),
            provenance: "shipped".into(),
        };
        let p = dir.join("shapes").join(format!("{name}.ron"));
        std::fs::create_dir_all(dir.join("shapes")).map_err(io_at(dir))?;
        crate::output::write_atomic(&p, crate::shape::gen::to_ron(&f).as_bytes())?;
        return Ok(std::fs::canonicalize(&p).map_err(io_at(&p))?);
    }
    let p = PathBuf::from(name);
    if p.exists() {
        return Ok(std::fs::canonicalize(&p).map_err(io_at(&p))?);
    }
    Err(StudyError::Arg {
        arg: "--shapes",
        reason: format!(
            "no shape {name:?}: use sphere, one of {}, or a shape file",
            crate::shape::SHIPPED.map(|(n, _)| n).join(", ")
        ),
    })
}

/// The scene of a variant: shapes substituted, engine set, dt chosen, mass scaled.
pub fn variant_scene(base: &Scene, v: &Variant, dir: &Path, mass_scale: f64) -> Result<Scene, StudyError> {
    let mut f: SceneFile = base.file.clone();
    for (class, shape) in &v.shapes {
        let spec = if shape == "sphere" {
            ShapeSpec::Sphere
        } else {
            ShapeSpec::Hull(shape_file(shape, dir)?.display().to_string())
        };
        let mut hit = false;
        for c in f.classes.iter_mut().filter(|c| class == "*" || c.name == *class) {
            c.shape = spec.clone();
            hit = true;
        }
        if !hit {
            return Err(StudyError::Arg { arg: "--shapes", reason: format!("no class {class:?} in the scene") });
        }
    }
    f.engine = v.engine;
    if mass_scale != 1.0 {
        f.total_mass = f.total_mass.map(|m| m * mass_scale);
        for c in &mut f.classes {
            c.count = c.count.map(|n| ((n as f64 * mass_scale).round() as u64).max(1));
        }
    }
    let s = scene::from_file(&base.path, f.clone())?;
    if v.engine == EngineChoice::Rapier {
        // The solver runs at half its travel limit; the DEM law at the scene's own dt (what the
        // sphere engine runs it at), capped at half the rapier limit.
        let cap = RAPIER_DT_FRACTION * s.limit.max_dt_s;
        f.dt = TimeStep::Fixed(if f.contact == ContactModel::Dem { base.dt_s.min(cap) } else { cap });
        return Ok(scene::from_file(&base.path, f)?);
    }
    Ok(s)
}

/// The folder of seed `seed` of a variant, relative to the comparison's root.
pub fn seed_dir(label: &str, seed: u64) -> PathBuf {
    PathBuf::from(folder(label)).join(format!("seed-{seed}"))
}

/// The folder name of a variant label.
pub fn folder(label: &str) -> String {
    label.replace(['/', '=', ' '], "_")
}

/// The sweep of a comparison: every variant with `seeds` seeds (the scene's seed, +1, ...),
/// task `i` being variant `i / seeds`, seed `i % seeds`. Shipped shapes are written into
/// `root/shapes/`. Unless `keep_dt`, the DEM-law variants run at one step that keeps every
/// variant's stiffest contact within its stability limit ([`stable_step`]); the note says
/// when that lowered a step.
pub fn sweep(
    base: &Scene,
    vs: &[Variant],
    root: &Path,
    mass_scale: f64,
    seeds: usize,
    keep_dt: bool,
) -> Result<(Sweep, Option<String>), StudyError> {
    if seeds == 0 {
        return Err(StudyError::Arg {
            arg: "--seeds",
            reason: "a comparison needs at least one seed per variant (got 0)".into(),
        });
    }
    let seed_list: Vec<u64> = (0..seeds as u64).map(|k| base.file.seed + k).collect();
    let mut tasks = vec![];
    for v in vs {
        for &seed in &seed_list {
            let mut seeded = base.clone();
            seeded.file.seed = seed;
            let s = variant_scene(&seeded, v, root, mass_scale)?;
            tasks.push((format!("{} seed {seed}", v.label), seed_dir(&v.label, seed), s));
        }
    }
    let mut note = None;
    if !keep_dt {
        if let Some((dt, why)) = stable_step(tasks.iter().map(|t| (t.0.as_str(), &t.2))) {
            for t in tasks.iter_mut().filter(|t| explicit(&t.2) && t.2.dt_s > dt) {
                let mut f = t.2.file.clone();
                f.dt = TimeStep::Fixed(dt);
                t.2 = scene::from_file(&base.path, f)?;
            }
            note = Some(why);
        }
    }
    let study = Study::Compare { variants: vs.to_vec(), seeds: seed_list, mass_scale };
    Ok((Sweep::new(&base.path, study, tasks), note))
}

/// Whether a scene runs the explicit DEM law (the sphere engine, or the rapier engine's `Dem`).
fn explicit(s: &Scene) -> bool {
    s.engine == EngineKind::Sphere || s.file.contact == ContactModel::Dem
}

/// The step at which every explicit variant's stiffest normal contact is within its stability
/// limit, when some variant's step is above it, with the reason; `None` when every step is
/// already within. One step for all, not one per variant, so that a shape's effect is not
/// confounded with a step's.
pub fn stable_step<'a>(scenes: impl Iterator<Item = (&'a str, &'a Scene)>) -> Option<(f64, String)> {
    let mut worst: Option<(f64, &str, &Scene, &StiffestContact)> = None;
    let mut top = 0.0f64;
    for (label, s) in scenes.filter(|(_, s)| explicit(s)) {
        top = top.max(s.dt_s);
        if let Some(st) = &s.limit.stiffest {
            let dt = s.dt_s.min(st.dt_for_limit_s);
            if worst.is_none_or(|(w, ..)| dt < w) {
                worst = Some((dt, label, s, st));
            }
        }
    }
    let (dt, label, s, st) = worst?;
    (dt < top).then(|| {
        (dt, format!(
            "dt lowered from {top:.4e} s to {dt:.4e} s ({:.3} T_R) for every DEM-law variant: at {top:.4e} s the stiffest contact of {} ({}, lever factor {:.2}) is at {:.2} times the explicit stability limit (`--keep-dt` keeps the scene's step)",
            dt / s.limit.rayleigh_s, label, st.between, st.lever_factors[0].max(st.lever_factors[1]), st.stability.ratio * top / s.dt_s
        ))
    })
}

/// The rows and, per variant, the summaries of the seeds that finished, from the tasks'
/// outcomes (see [`crate::study::status::outcomes`]).
pub fn collect(root: &Path, m: &Manifest, done: Vec<Outcome>) -> Result<(Vec<Row>, Vec<Vec<Summary>>), StudyError> {
    let Study::Compare { variants: vs, seeds, .. } = &m.study else {
        return Err(StudyError::WrongStudy {
            dir: root.to_path_buf(),
            found: m.study.describe(),
            wanted: "comparison",
        });
    };
    let n = seeds.len();
    let dirs: Vec<Vec<PathBuf>> =
        (0..vs.len()).map(|i| (0..n).map(|k| root.join(&m.tasks[i * n + k].dir)).collect()).collect();
    let mut by_variant: Vec<Vec<Outcome>> = vs.iter().map(|_| Vec::with_capacity(n)).collect();
    for (j, d) in done.into_iter().enumerate() {
        by_variant[j / n].push(d);
    }
    let rows = figures::rows(vs, seeds, &by_variant, &dirs);
    let sums = by_variant.into_iter().map(|d| d.into_iter().filter_map(|x| x.ok().map(|x| x.0)).collect()).collect();
    Ok((rows, sums))
}

/// Runs a comparison on this machine, `jobs` runs at a time (finished runs are read back,
/// interrupted ones resume), and returns the rows and, per variant, the summaries of the
/// seeds that finished.
pub fn compare(
    base: &Scene,
    vs: &[Variant],
    root: &Path,
    mass_scale: f64,
    jobs: usize,
    seeds: usize,
) -> Result<(Vec<Row>, Vec<Vec<Summary>>), StudyError> {
    let (sw, _) = sweep(base, vs, root, mass_scale, seeds, false)?;
    let done = sweep::run_here(&sw, root, jobs, "run")?;
    let m = &sw.manifest;
    collect(root, m, done)
}

/// Class `c`'s mass fraction of discharge curve `d` at discharged fraction `x` (linear
/// interpolation, constant beyond the ends).
pub fn interp(d: &crate::measure::Discharge, c: usize, x: f64) -> f64 {
    let ys: Vec<f64> = d.mass_fraction.iter().map(|r| r[c]).collect();
    interp_xy(&d.discharged_fraction, &ys, x)
}

/// The piecewise-linear function through (`xs`, `ys`) (`xs` ascending) at `x`, constant beyond
/// the ends.
pub fn interp_xy(xs: &[f64], ys: &[f64], x: f64) -> f64 {
    match xs.iter().position(|&xi| xi >= x) {
        Some(0) => ys[0],
        Some(k) => ys[k - 1] + (ys[k] - ys[k - 1]) * (x - xs[k - 1]) / (xs[k] - xs[k - 1]),
        None => *ys.last().unwrap_or(&f64::NAN),
    }
}

/// RMS difference of class `c`'s mass fraction between two discharge curves, sampled at the
/// reference's discharged fractions (linear interpolation in the other).
pub fn curve_rms(a: &crate::measure::Discharge, b: &crate::measure::Discharge, c: usize) -> f64 {
    let n = a.discharged_fraction.len().max(1) as f64;
    let ss: f64 =
        a.discharged_fraction.iter().zip(&a.mass_fraction).map(|(&x, r)| (r[c] - interp(b, c, x)).powi(2)).sum();
    (ss / n).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::measure::Discharge;

    use EngineChoice::{Rapier, Sphere};

    fn strings(v: &[&str]) -> Vec<String> {
        v.iter().map(|s| s.to_string()).collect()
    }

    #[test]
    fn variants_pair_shapes_with_the_engines_that_can_run_them() {
        let v = variants(&strings(&["sphere", "coke-a"]), &[Sphere, Rapier]).unwrap();
        let labels: Vec<&str> = v.iter().map(|v| v.label.as_str()).collect();
        assert_eq!(labels, ["sphere@sphere", "sphere@rapier", "coke-a@rapier"]);
        let v = variants(&strings(&["large=cube+small=sphere"]), &[]).unwrap();
        assert_eq!(variants(&strings(&["large=cube+small=sphere"]), &[EngineChoice::Auto]).unwrap(), v);
        assert_eq!(v[0].engine, EngineChoice::Rapier);
        assert_eq!(v[0].shapes, vec![("large".into(), "cube".into()), ("small".into(), "sphere".into())]);
        let e = variants(&strings(&["coke-a"]), &[Sphere]).unwrap_err();
        assert!(matches!(&e, StudyError::Arg { arg: "--engines", .. }) && e.to_string().contains("rapier"), "{e}");
    }

    #[test]
    fn curve_rms_is_zero_for_equal_curves_and_the_offset_for_shifted_ones() {
        let a = Discharge {
            classes: vec!["f".into(), "c".into()],
            discharged_fraction: vec![0.25, 0.5, 0.75],
            mass_fraction: vec![vec![0.6, 0.4], vec![0.5, 0.5], vec![0.4, 0.6]],
            time_s: vec![0.1, 0.2, 0.3],
        };
        assert_eq!(curve_rms(&a, &a, 0), 0.0);
        let mut b = a.clone();
        b.mass_fraction.iter_mut().for_each(|r| r[0] += 0.1);
        assert!((curve_rms(&a, &b, 0) - 0.1).abs() < 1e-12);
    }

    #[test]
    fn variant_scene_substitutes_shapes_and_picks_the_engine_step() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/scenes/good/hopper-small.ron");
        let base = scene::load(&path).unwrap();
        let dir = std::env::temp_dir().join(format!("hopper-dem-compare-unit-{}", std::process::id()));
        let v = &variants(&strings(&["coarse=coke-b"]), &[]).unwrap()[0];
        let s = variant_scene(&base, v, &dir, 0.5).unwrap();
        assert!(matches!(s.classes[1].shape, crate::scene::ClassShape::Hull(_)));
        assert!(matches!(s.classes[0].shape, crate::scene::ClassShape::Sphere));
        assert_eq!(s.engine, crate::scene::EngineKind::Rapier);
        // The DEM law runs at the scene's dt, at most half the rapier limit...
        assert_eq!(s.dt_s, base.dt_s.min(RAPIER_DT_FRACTION * s.limit.max_dt_s));
        // ...the solver at half its own (travel) limit.
        let mut solver_base = base.clone();
        solver_base.file.contact = ContactModel::Solver;
        let s = variant_scene(&solver_base, v, &dir, 0.5).unwrap();
        assert_eq!(s.dt_s, RAPIER_DT_FRACTION * s.limit.max_dt_s);
        assert!((s.file.total_mass.unwrap() - 0.5 * base.file.total_mass.unwrap()).abs() < 1e-15);
        assert!(variant_scene(&base, &variants(&strings(&["huge=cube"]), &[]).unwrap()[0], &dir, 1.0).is_err());
        let _ = std::fs::remove_dir_all(dir);
    }

    #[test]
    fn one_step_keeps_every_variant_within_its_stability_limit() {
        // The reduced hopper at 0.2 T_R: coke-c's vertex contact on the plexiglass is at 1.30
        // times its limit (check's figures), coke-a's at 0.98 and the spheres' at 0.45.
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/pw-hopper-reduced.ron");
        let base = scene::load(&path).unwrap();
        let dir = std::env::temp_dir().join(format!("hopper-dem-compare-step-{}", std::process::id()));
        let vs = variants(&strings(&["sphere", "coke-a", "coke-c"]), &[Sphere, Rapier]).unwrap();
        let labels: Vec<&str> = vs.iter().map(|v| v.label.as_str()).collect();
        assert_eq!(labels, ["sphere@sphere", "sphere@rapier", "coke-a@rapier", "coke-c@rapier"]);
        let (sw, note) = sweep(&base, &vs[..3], &dir, 0.01, 1, false).unwrap();
        assert!(note.is_none(), "spheres and coke-a need no smaller step: {note:?}");
        assert!(sw.scenes.iter().all(|s| s.dt_s == base.dt_s));
        let (sw, note) = sweep(&base, &vs, &dir, 0.01, 1, false).unwrap();
        let note = note.expect("coke-c needs a smaller step");
        assert!(note.contains("coke-c@rapier") && note.contains("1.30 times") && note.contains("0.154 T_R"), "{note}");
        // Every variant at the one step, which puts coke-c at its limit.
        let dt = sw.scenes[3].dt_s;
        assert!(
            sw.scenes.iter().all(|s| s.dt_s == dt) && dt < base.dt_s,
            "{:?}",
            sw.scenes.iter().map(|s| s.dt_s).collect::<Vec<_>>()
        );
        let ratio = sw.scenes[3].limit.stiffest.as_ref().unwrap().stability.ratio;
        assert!((ratio - 1.0).abs() < 1e-9, "{ratio}");
        let (kept, note) = sweep(&base, &vs, &dir, 0.01, 1, true).unwrap();
        assert!(note.is_none() && kept.scenes.iter().all(|s| s.dt_s == base.dt_s));
        let _ = std::fs::remove_dir_all(dir);
    }
}
