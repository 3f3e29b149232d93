//! `hopper-dem compare`: one scene run once per shape and engine variant, with the same seed
//! and feed, and the figures side by side: what shape changes, and what it costs.
//!
//! A variant is a shape for every class (`coke-a`), or per class (`large=coke-a+medium=cube`),
//! on an engine. Spheres may run on the sphere engine or as Rapier balls, hulls only on the
//! rapier engine, so a table with `sphere@sphere`, `sphere@rapier` and `coke-a@rapier` separates
//! the engine's effect from the shape's. Both engines run the same DEM law, at the scene's dt
//! (on rapier at most half that engine's limit). With `contact: Solver` the rapier variants run
//! at half the solver's geometric limit (a particle moves at most 0.1 of the smallest radius
//! per step at the scene's largest speed); at the full limit the contact spring is capped at
//! 1/(8 dt) and a coarse coke-a hull landing on a fine one on the gate of the reduced hopper
//! drove it 0.5 d deep. Each variant writes its own folder; a variant whose `summary.json` exists is not
//! rerun, so an interrupted comparison resumes.

use crate::output::summary::Summary;
use crate::scene::schema::{ContactModel, EngineChoice, SceneFile, ShapeSpec, TimeStep};
use crate::scene::{self, Scene};
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

/// dt of a rapier variant as a fraction of that engine's geometric limit.
pub const RAPIER_DT_FRACTION: f64 = 0.5;

/// A finished variant (its summary and folder) or why it failed.
type Outcome = Result<(Summary, PathBuf), String>;
/// The curve of one variant for an overlay picture: abscissae and ordinates.
type Curve = Option<(Vec<f64>, Vec<f64>)>;

/// The shipped shapes, by name.
pub const BUILTIN_SHAPES: [&str; 5] = ["coke-a", "coke-b", "coke-c", "cube", "octahedron"];

/// One variant to run.
#[derive(Debug, Clone, PartialEq)]
pub struct Variant {
    /// Label, e.g. `coke-a@rapier`.
    pub label: String,
    /// Shape per class name ("sphere" or a shape name or file), `*` for every class.
    pub shapes: Vec<(String, String)>,
    /// Engine.
    pub engine: EngineChoice,
}

/// One row of the comparison.
#[derive(Debug, Clone, Serialize)]
pub struct Row {
    /// Variant label.
    pub variant: String,
    /// Engine that ran.
    pub engine: String,
    /// Particles inserted.
    pub particles: usize,
    /// Wall time, s.
    pub wall_time_s: f64,
    /// Particle-steps per second.
    pub particle_steps_per_second: f64,
    /// Segregation index of the discharge.
    pub segregation_index: Option<f64>,
    /// Mean discharge rate, kg/s.
    pub discharge_rate_kg_per_s: Option<f64>,
    /// Coefficient of variation of the discharge rate.
    pub discharge_rate_cv: Option<f64>,
    /// Longest stall, s.
    pub longest_stall_s: Option<f64>,
    /// Finest class's mass fraction in the centre annulus after filling.
    pub fines_centre: Option<f64>,
    /// Finest class's mass fraction in the wall annulus after filling.
    pub fines_wall: Option<f64>,
    /// RMS difference of each class's discharge curve from the first variant's.
    pub discharge_rms_vs_reference: Vec<f64>,
    /// Output folder of the variant.
    pub dir: PathBuf,
    /// Why the variant failed (its figures are then empty).
    pub error: Option<String>,
}

/// Parses `--shapes` and `--engines` into variants. Hull shapes on the sphere engine are left
/// out (it runs spheres only).
pub fn variants(shapes: &[String], engines: &[String]) -> Result<Vec<Variant>, String> {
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
        let engines: Vec<EngineChoice> = if engines.is_empty() {
            vec![if all_spheres { EngineChoice::Sphere } else { EngineChoice::Rapier }]
        } else {
            engines
                .iter()
                .map(|e| match e.as_str() {
                    "sphere" => Ok(EngineChoice::Sphere),
                    "rapier" => Ok(EngineChoice::Rapier),
                    other => Err(format!("--engines: no engine {other:?}; use sphere or rapier")),
                })
                .collect::<Result<_, _>>()?
        };
        for e in engines {
            if e == EngineChoice::Sphere && !all_spheres {
                continue;
            }
            let name = if e == EngineChoice::Sphere { "sphere" } else { "rapier" };
            out.push(Variant { label: format!("{spec}@{name}"), shapes: per_class.clone(), engine: e });
        }
    }
    if out.is_empty() {
        return Err("no variant to run: hull shapes need the rapier engine (add rapier to --engines)".into());
    }
    Ok(out)
}

/// Where a shape name points: a shipped shape (written into `dir/shapes/`), or a file.
pub fn shape_file(name: &str, dir: &Path) -> Result<PathBuf, String> {
    if BUILTIN_SHAPES.contains(&name) {
        let h = crate::verify::hulls::builtin_shape(name);
        let f = crate::shape::ShapeFile {
            name: h.name.clone(),
            vertices: h.vertices.clone(),
            provenance: "shipped".into(),
        };
        let p = dir.join("shapes").join(format!("{name}.ron"));
        std::fs::create_dir_all(dir.join("shapes")).map_err(|e| format!("{}: {e}", dir.display()))?;
        crate::output::write_atomic(&p, crate::shape::gen::to_ron(&f).as_bytes()).map_err(|e| e.to_string())?;
        return std::fs::canonicalize(&p).map_err(|e| format!("{}: {e}", p.display()));
    }
    let p = PathBuf::from(name);
    if p.exists() {
        return std::fs::canonicalize(&p).map_err(|e| format!("{}: {e}", p.display()));
    }
    Err(format!("no shape {name:?}: use sphere, one of {}, or a shape file", BUILTIN_SHAPES.join(", ")))
}

/// The scene of a variant: shapes substituted, engine set, dt chosen, mass scaled.
pub fn variant_scene(base: &Scene, v: &Variant, dir: &Path, mass_scale: f64) -> Result<Scene, String> {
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
            return Err(format!("--shapes: no class {class:?} in the scene"));
        }
    }
    f.engine = v.engine;
    if mass_scale != 1.0 {
        f.total_mass = f.total_mass.map(|m| m * mass_scale);
        for c in &mut f.classes {
            c.count = c.count.map(|n| ((n as f64 * mass_scale).round() as u64).max(1));
        }
    }
    let s = scene::from_file(&base.path, f.clone()).map_err(|e| e.to_string())?;
    if v.engine == EngineChoice::Rapier {
        // The solver runs at half its travel limit; the DEM law at the scene's own dt (what the
        // sphere engine runs it at), capped at half the rapier limit.
        let cap = RAPIER_DT_FRACTION * s.limit.max_dt_s;
        f.dt = TimeStep::Fixed(if f.contact == ContactModel::Dem { base.dt_s.min(cap) } else { cap });
        return scene::from_file(&base.path, f).map_err(|e| e.to_string());
    }
    Ok(s)
}

/// Runs one variant into `dir` (or reads its summary if it finished before).
fn run_variant(
    base: &Scene,
    v: &Variant,
    root: &Path,
    mass_scale: f64,
    threads: usize,
) -> Result<(Summary, PathBuf), String> {
    let dir = root.join(folder(&v.label));
    if let Some(done) = finished(&v.label, &dir) {
        return Ok((done, dir));
    }
    crate::output::prepare_dir(&dir).map_err(|e| e.to_string())?;
    let s = variant_scene(base, v, root, mass_scale)?;
    run_in(&v.label, &s, &dir, threads)
}

/// The folder name of a variant label.
pub fn folder(label: &str) -> String {
    label.replace(['/', '=', ' '], "_")
}

/// The summary of a variant that finished before, if any (then it is not rerun).
pub fn finished(label: &str, dir: &Path) -> Option<Summary> {
    let s = std::fs::read(dir.join("summary.json")).ok().and_then(|b| serde_json::from_slice::<Summary>(&b).ok())?;
    eprintln!("{label}: finished before, not rerun ({})", dir.display());
    Some(s)
}

/// Runs (or resumes, from its own checkpoints) one scene into `dir` on `threads` workers and
/// writes its outputs there.
pub fn run_in(label: &str, s: &Scene, dir: &Path, threads: usize) -> Result<(Summary, PathBuf), String> {
    crate::output::prepare_dir(dir).map_err(|e| e.to_string())?;
    eprintln!("{label}: started ({} engine, dt {:.3e} s, {threads} threads)", s.engine.name(), s.dt_s);
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().map_err(|e| e.to_string())?;
    let opts = crate::run::RunOptions { quiet: true, run_dir: Some(dir.to_path_buf()), ..Default::default() };
    let out = pool.install(|| crate::run::run_or_resume(s, &opts)).map_err(|e| format!("{label}: {e}"))?;
    crate::output::write_run(dir, &out.summary, &out.samples).map_err(|e| e.to_string())?;
    let feed = crate::measure::feed_fractions(s);
    crate::output::write_pictures(dir, &out.summary, &out.samples, &feed).map_err(|e| e.to_string())?;
    eprintln!(
        "{label}: done in {:.1} s, {} particles, segregation index {}",
        out.summary.wall_time,
        out.summary.n_particles,
        out.summary.segregation_index.map_or("-".into(), |x| format!("{x:.4}"))
    );
    Ok((out.summary, dir.to_path_buf()))
}

/// Runs `n` jobs, `jobs` at a time, each on cores / jobs threads; `f(i, threads)` runs job i.
pub fn run_parallel<T: Send>(n: usize, jobs: usize, f: impl Fn(usize, usize) -> T + Sync) -> Vec<Option<T>> {
    let jobs = jobs.clamp(1, n.max(1));
    let cores = std::thread::available_parallelism().map_or(2, |n| n.get());
    let threads = (cores / jobs).max(1);
    let results: Mutex<Vec<Option<T>>> = Mutex::new((0..n).map(|_| None).collect());
    let next = Mutex::new(0usize);
    std::thread::scope(|sc| {
        for _ in 0..jobs {
            sc.spawn(|| loop {
                let i = {
                    let mut k = next.lock().unwrap_or_else(|e| e.into_inner());
                    let i = *k;
                    *k += 1;
                    i
                };
                if i >= n {
                    break;
                }
                let r = f(i, threads);
                results.lock().unwrap_or_else(|e| e.into_inner())[i] = Some(r);
            });
        }
    });
    results.into_inner().unwrap_or_else(|e| e.into_inner())
}

/// Runs every variant, `jobs` at a time, and returns the rows (first variant = reference) and
/// the summaries.
pub fn compare(
    base: &Scene,
    vs: &[Variant],
    root: &Path,
    mass_scale: f64,
    jobs: usize,
) -> Result<(Vec<Row>, Vec<Summary>), String> {
    let results = run_parallel(vs.len(), jobs, |i, threads| run_variant(base, &vs[i], root, mass_scale, threads));
    let done: Vec<Outcome> =
        vs.iter().zip(results).map(|(v, r)| r.unwrap_or_else(|| Err(format!("{}: not run", v.label)))).collect();
    if done.iter().all(|d| d.is_err()) {
        let why: Vec<String> = done.into_iter().filter_map(|d| d.err()).collect();
        return Err(format!("every variant failed:\n{}", why.join("\n")));
    }
    let rows = rows(vs, &done, root);
    let sums = done.into_iter().filter_map(|d| d.ok().map(|x| x.0)).collect();
    Ok((rows, sums))
}

/// The overlay pictures: the finest class's discharge curve and radial profile per variant
/// (`compare_discharge` and `compare_radial`, SVG and PNG).
pub fn write_overlays(dir: &Path, rows: &[Row], sums: &[Summary]) -> Result<(), String> {
    use crate::output::plot::{write, Chart, Series};
    let fines = sums.first().and_then(|s| s.discharge.as_ref().map(|d| d.classes[0].clone())).unwrap_or_default();
    let series = |f: &dyn Fn(&Summary) -> Curve| -> Vec<Series> {
        rows.iter()
            .filter(|r| r.error.is_none())
            .zip(sums)
            .filter_map(|(r, s)| {
                f(s).map(|(x, y)| Series { label: r.variant.clone(), x, y, dashed: false, color: None })
            })
            .collect()
    };
    let discharge = Chart {
        title: format!("outflow: mass fraction of {fines} per variant"),
        x_label: "discharged mass fraction (-)".into(),
        y_label: format!("{fines} mass fraction in sample (-)"),
        series: series(&|s| {
            s.discharge
                .as_ref()
                .map(|d| (d.discharged_fraction.clone(), d.mass_fraction.iter().map(|r| r[0]).collect()))
        }),
        y_range: Some((0.0, 1.0)),
    };
    write(&discharge, dir, "compare_discharge").map_err(|e| e.to_string())?;
    let radial = Chart {
        title: format!("after filling: mass fraction of {fines} across the bin"),
        x_label: "radius, outer edge of the annulus (m)".into(),
        y_label: format!("{fines} mass fraction (-)"),
        series: series(&|s| {
            s.radial.as_ref().map(|r| (r.r_outer.clone(), r.mass_fraction.iter().map(|row| row[0]).collect()))
        }),
        y_range: Some((0.0, 1.0)),
    };
    write(&radial, dir, "compare_radial").map_err(|e| e.to_string())
}

fn rows(vs: &[Variant], done: &[Outcome], root: &Path) -> Vec<Row> {
    // The reference is the first variant that finished.
    let reference = done.iter().find_map(|d| d.as_ref().ok().and_then(|d| d.0.discharge.clone()));
    vs.iter()
        .zip(done)
        .map(|(v, d)| {
            let (s, dir) = match d {
                Ok(x) => x,
                Err(e) => {
                    return Row {
                        variant: v.label.clone(),
                        engine: if v.engine == EngineChoice::Rapier { "rapier".into() } else { "sphere".into() },
                        particles: 0,
                        wall_time_s: 0.0,
                        particle_steps_per_second: 0.0,
                        segregation_index: None,
                        discharge_rate_kg_per_s: None,
                        discharge_rate_cv: None,
                        longest_stall_s: None,
                        fines_centre: None,
                        fines_wall: None,
                        discharge_rms_vs_reference: vec![],
                        dir: root.join(folder(&v.label)),
                        error: Some(e.clone()),
                    }
                }
            };
            let rms = match (&reference, &s.discharge) {
                (Some(a), Some(b)) => (0..a.classes.len()).map(|c| curve_rms(a, b, c)).collect(),
                _ => vec![],
            };
            let fines = |b: usize| s.radial.as_ref().and_then(|r| r.mass_fraction.get(b).map(|row| row[0]));
            let n_bins = s.radial.as_ref().map_or(0, |r| r.mass_fraction.len());
            Row {
                variant: v.label.clone(),
                engine: s.engine.clone(),
                particles: s.n_particles,
                wall_time_s: s.wall_time,
                particle_steps_per_second: s.particle_steps_per_second,
                segregation_index: s.segregation_index,
                discharge_rate_kg_per_s: s.discharge_rate.as_ref().map(|f| f.mean),
                discharge_rate_cv: s.discharge_rate.as_ref().map(|f| f.cv),
                longest_stall_s: s.discharge_rate.as_ref().map(|f| f.longest_stall_s),
                fines_centre: fines(0),
                fines_wall: if n_bins > 0 { fines(n_bins - 1) } else { None },
                discharge_rms_vs_reference: rms,
                dir: dir.clone(),
                error: None,
            }
        })
        .collect()
}

/// RMS difference of class `c`'s mass fraction between two discharge curves, sampled at the
/// reference's discharged fractions (linear interpolation in the other).
pub fn curve_rms(a: &crate::measure::Discharge, b: &crate::measure::Discharge, c: usize) -> f64 {
    let interp = |x: f64| {
        let xs = &b.discharged_fraction;
        let ys: Vec<f64> = b.mass_fraction.iter().map(|r| r[c]).collect();
        match xs.iter().position(|&xi| xi >= x) {
            Some(0) => ys[0],
            Some(k) => ys[k - 1] + (ys[k] - ys[k - 1]) * (x - xs[k - 1]) / (xs[k] - xs[k - 1]),
            None => *ys.last().unwrap_or(&f64::NAN),
        }
    };
    let n = a.discharged_fraction.len().max(1) as f64;
    let ss: f64 = a.discharged_fraction.iter().zip(&a.mass_fraction).map(|(&x, r)| (r[c] - interp(x)).powi(2)).sum();
    (ss / n).sqrt()
}

/// The table as text.
pub fn table(rows: &[Row]) -> String {
    let opt = |x: Option<f64>, p: usize| x.map_or("-".to_string(), |v| format!("{v:.p$}"));
    let mut s = format!(
        "{:<24} {:>7} {:>9} {:>9} {:>10} {:>7} {:>9} {:>6} {:>8} {:>8} {:>8}  {}\n",
        "variant",
        "engine",
        "particles",
        "wall s",
        "p-steps/s",
        "seg idx",
        "rate kg/s",
        "cv",
        "stall s",
        "fines c",
        "fines w",
        "discharge RMS vs first (per class)"
    );
    for r in rows {
        if let Some(e) = &r.error {
            s += &format!("{:<24} {:>7} FAILED: {}\n", r.variant, r.engine, e.replace('\n', " "));
            continue;
        }
        s += &format!(
            "{:<24} {:>7} {:>9} {:>9.1} {:>10.3e} {:>7} {:>9} {:>6} {:>8} {:>8} {:>8}  {}\n",
            r.variant,
            r.engine,
            r.particles,
            r.wall_time_s,
            r.particle_steps_per_second,
            opt(r.segregation_index, 4),
            opt(r.discharge_rate_kg_per_s, 4),
            opt(r.discharge_rate_cv, 3),
            opt(r.longest_stall_s, 4),
            opt(r.fines_centre, 3),
            opt(r.fines_wall, 3),
            r.discharge_rms_vs_reference.iter().map(|x| format!("{x:.4}")).collect::<Vec<_>>().join(" ")
        );
    }
    s
}

/// `compare.csv`.
pub fn csv(rows: &[Row]) -> String {
    let opt = |x: Option<f64>| x.map_or(String::new(), |v| format!("{v:.6e}"));
    let mut s = String::from("variant,engine,particles,wall_time_s,particle_steps_per_second,segregation_index,discharge_rate_kg_per_s,discharge_rate_cv,longest_stall_s,fines_centre,fines_wall,discharge_rms_vs_reference,error\n");
    for r in rows {
        s += &format!(
            "{},{},{},{:.3},{:.6e},{},{},{},{},{},{},{},\"{}\"\n",
            r.variant,
            r.engine,
            r.particles,
            r.wall_time_s,
            r.particle_steps_per_second,
            opt(r.segregation_index),
            opt(r.discharge_rate_kg_per_s),
            opt(r.discharge_rate_cv),
            opt(r.longest_stall_s),
            opt(r.fines_centre),
            opt(r.fines_wall),
            r.discharge_rms_vs_reference.iter().map(|x| format!("{x:.6e}")).collect::<Vec<_>>().join(";"),
            r.error.as_deref().unwrap_or("").replace('"', "'").replace('\n', " ")
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::measure::Discharge;

    fn strings(v: &[&str]) -> Vec<String> {
        v.iter().map(|s| s.to_string()).collect()
    }

    #[test]
    fn variants_pair_shapes_with_the_engines_that_can_run_them() {
        let v = variants(&strings(&["sphere", "coke-a"]), &strings(&["sphere", "rapier"])).unwrap();
        let labels: Vec<&str> = v.iter().map(|v| v.label.as_str()).collect();
        assert_eq!(labels, ["sphere@sphere", "sphere@rapier", "coke-a@rapier"]);
        let v = variants(&strings(&["large=cube+small=sphere"]), &[]).unwrap();
        assert_eq!(v[0].engine, EngineChoice::Rapier);
        assert_eq!(v[0].shapes, vec![("large".into(), "cube".into()), ("small".into(), "sphere".into())]);
        assert!(variants(&strings(&["coke-a"]), &strings(&["sphere"])).unwrap_err().contains("rapier"));
        assert!(variants(&strings(&["sphere"]), &strings(&["lammps"])).unwrap_err().contains("lammps"));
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
}
