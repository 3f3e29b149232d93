//! `hopper-dem tradeoff`: the knobs users turn to buy speed, each swept alone from the most
//! accurate setting, with each variant's cost (wall time) and error against that setting.
//!
//! Three families, each with its own reference (its most accurate member):
//! - spheres on the sphere engine, reference dt = 0.05 T_R at the scene's shear moduli:
//!   dt at 0.1, 0.2, 0.35 and 0.5 T_R; shear modulus of the particle materials x0.1 and x0.01
//!   (dt 0.05 of the softer T_R, so the step grows as the contacts soften); and the same
//!   spheres on the rapier engine (Rapier balls with the same DEM law), the engine change;
//! - hulls on the rapier engine: one coke-like shape at 64, 32, 16 and 8 vertices (the 64-vertex
//!   hull generated with coke-a's parameters, the coarser ones its farthest-point subsets, so
//!   they are the same shape resolved more coarsely), reference 64;
//! - the contact model: coke-a hulls with Rapier's constraint solver (`contact: Solver`, at its
//!   own larger step) against the same hulls with the DEM law, the reference.
//!
//! Errors against the reference: RMS difference of the discharge curves (mean over classes),
//! the segregation-index difference and the relative mean-discharge-rate difference. The
//! reference rerun with another seed gives the noise floor of those measures: a flowing charge
//! is chaotic, so any change gives another realisation, and errors at the floor are chance. A
//! variant is marked Pareto when no variant of its family is both cheaper and more accurate.

use crate::compare::{self, curve_rms, folder, run_in, run_parallel};
use crate::output::summary::Summary;
use crate::scene::schema::{ContactModel, EngineChoice, SceneFile, TimeStep};
use crate::scene::{self, Scene};
use crate::shape::{gen, ShapeFile};
use serde::Serialize;
use std::path::{Path, PathBuf};

/// Knob families, as `--only` names them.
pub const KNOBS: [&str; 5] = ["dt", "stiffness", "engine", "hull", "contact"];
/// Time steps of the dt sweep, fractions of T_R (the first is the reference).
pub const DT_FRACTIONS: [f64; 5] = [0.05, 0.1, 0.2, 0.35, 0.5];
/// Shear-modulus factors of the stiffness sweep.
pub const STIFFNESS_FACTORS: [f64; 2] = [0.1, 0.01];
/// Hull resolutions, vertices (the first is the hull family's reference).
pub const HULL_VERTICES: [usize; 4] = [64, 32, 16, 8];

/// One variant to run.
#[derive(Debug, Clone)]
pub struct Knobbed {
    /// Label, e.g. `dt 0.2 T_R`.
    pub label: String,
    /// Family: `sphere`, `hull` or `contact`.
    pub family: &'static str,
    /// Knob: `reference`, `noise` (the reference with another seed), `dt`, `stiffness`,
    /// `engine` or `hull`.
    pub knob: &'static str,
    /// The scene to run.
    pub scene: Scene,
}

/// One row of the table.
#[derive(Debug, Clone, Serialize)]
pub struct TradeRow {
    /// Variant label.
    pub variant: String,
    /// Family (`sphere`: vs the sphere reference; `hull`: vs the 64-vertex hull; `contact`: the
    /// solver model vs the DEM law on coke-a hulls).
    pub family: String,
    /// Knob swept (`noise`: the reference with another seed, the scatter of the measures).
    pub knob: String,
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

/// The variants for the chosen knobs (`only` empty: all).
pub fn variants(
    base: &Scene,
    root: &Path,
    mass_scale: f64,
    only: &[String],
    seeds: usize,
) -> Result<Vec<Knobbed>, String> {
    if seeds < 2 {
        return Err(format!(
            "--seeds {seeds}: the noise floor needs the reference and at least one more seed (2 or more)"
        ));
    }
    if let Some(bad) = only.iter().find(|k| !KNOBS.contains(&k.as_str())) {
        return Err(format!("--only: no knob {bad:?}; knobs: {}", KNOBS.join(", ")));
    }
    let on = |k: &str| only.is_empty() || only.iter().any(|o| o == k);
    let spheres = compare::Variant {
        label: String::new(),
        shapes: vec![("*".into(), "sphere".into())],
        engine: EngineChoice::Sphere,
    };
    let s0 = compare::variant_scene(base, &spheres, root, mass_scale)?;
    let load = |f: SceneFile| scene::from_file(&base.path, f).map_err(|e| e.to_string());
    let mut out = vec![];
    let mut push = |label: String, family: &'static str, knob: &'static str, scene: Scene| {
        out.push(Knobbed { label, family, knob, scene })
    };
    let reference = load(with_dt(s0.file.clone(), DT_FRACTIONS[0]))?;
    push(format!("reference: dt {} T_R", DT_FRACTIONS[0]), "sphere", "reference", reference);
    // The reference again with seeds + 1 ... + (seeds - 1): the seed scatter of the error
    // measures. Errors below it are differences a user cannot tell from chance.
    for k in 1..seeds as u64 {
        let mut reseeded = with_dt(s0.file.clone(), DT_FRACTIONS[0]);
        reseeded.seed = reseeded.seed.wrapping_add(k);
        push(format!("noise floor: seed + {k}"), "sphere", "noise", load(reseeded)?);
    }
    if on("dt") {
        for &x in &DT_FRACTIONS[1..] {
            push(format!("dt {x} T_R"), "sphere", "dt", load(with_dt(s0.file.clone(), x))?);
        }
    }
    if on("stiffness") {
        let used: Vec<String> = s0.file.classes.iter().map(|c| c.material.clone()).collect();
        for &k in &STIFFNESS_FACTORS {
            let mut f = with_dt(s0.file.clone(), DT_FRACTIONS[0]);
            for (name, m) in f.materials.iter_mut() {
                if used.contains(name) {
                    m.shear_modulus *= k;
                }
            }
            push(format!("G x{k}"), "sphere", "stiffness", load(f)?);
        }
    }
    if on("engine") {
        let balls = compare::Variant { engine: EngineChoice::Rapier, ..spheres.clone() };
        push("spheres on rapier".into(), "sphere", "engine", compare::variant_scene(base, &balls, root, mass_scale)?);
    }
    if on("hull") {
        for (n, file) in HULL_VERTICES.iter().zip(hull_family(root)?) {
            let hulls = compare::Variant {
                label: String::new(),
                shapes: vec![("*".into(), file.display().to_string())],
                engine: EngineChoice::Rapier,
            };
            let knob = if *n == HULL_VERTICES[0] { "reference" } else { "hull" };
            push(format!("hull {n} vertices"), "hull", knob, compare::variant_scene(base, &hulls, root, mass_scale)?);
        }
    }
    if on("contact") {
        // The contact model: coke-a hulls with the DEM law (the reference) and with Rapier's
        // solver (`contact: Solver`, at its own step), same seed and feed.
        let hulls = compare::Variant {
            label: String::new(),
            shapes: vec![("*".into(), "coke-a".into())],
            engine: EngineChoice::Rapier,
        };
        let dem = compare::variant_scene(base, &hulls, root, mass_scale)?;
        push("coke-a, DEM law".into(), "contact", "reference", dem);
        let mut solver_base = base.clone();
        solver_base.file.contact = ContactModel::Solver;
        let solver = compare::variant_scene(&solver_base, &hulls, root, mass_scale)?;
        push("coke-a, Rapier solver".into(), "contact", "contact", solver);
    }
    Ok(out)
}

/// Writes the hull family's shape files into `root/shapes/` and returns their paths, finest
/// first.
fn hull_family(root: &Path) -> Result<Vec<PathBuf>, String> {
    let params = gen::GenParams {
        name: "coke-a-64".into(),
        seed: 11,
        vertices: HULL_VERTICES[0],
        aspect: [1.0, 0.8, 0.7],
        roughness: 0.3,
    };
    let fine = gen::generate(&params)?;
    let dir = root.join("shapes");
    std::fs::create_dir_all(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let mut files = vec![];
    for &n in &HULL_VERTICES {
        let f = ShapeFile {
            name: format!("coke-a-{n}"),
            vertices: farthest_points(&fine.vertices, n),
            provenance: format!("the {n} farthest-point-sampled vertices of: {}", fine.provenance),
        };
        let p = dir.join(format!("coke-a-{n}.ron"));
        crate::output::write_atomic(&p, gen::to_ron(&f).as_bytes()).map_err(|e| e.to_string())?;
        files.push(std::fs::canonicalize(&p).map_err(|e| format!("{}: {e}", p.display()))?);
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

/// Runs the variants `jobs` at a time (finished ones are read back, interrupted ones resume)
/// and returns the rows.
pub fn tradeoff(vs: &[Knobbed], root: &Path, jobs: usize) -> Result<Vec<TradeRow>, String> {
    let done = run_parallel(vs.len(), jobs, |i, threads| {
        let dir = root.join(folder(&vs[i].label));
        match compare::finished(&vs[i].label, &dir) {
            Some(s) => Ok((s, dir)),
            None => run_in(&vs[i].label, &vs[i].scene, &dir, threads),
        }
    });
    let done: Vec<Result<(Summary, PathBuf), String>> =
        done.into_iter().map(|d| d.unwrap_or_else(|| Err("not run".into()))).collect();
    if done.iter().all(|d| d.is_err()) {
        let why: Vec<String> = done.into_iter().filter_map(|d| d.err()).collect();
        return Err(format!("every variant failed:\n{}", why.join("\n")));
    }
    Ok(rows(vs, &done, root))
}

fn rows(vs: &[Knobbed], done: &[Result<(Summary, PathBuf), String>], root: &Path) -> Vec<TradeRow> {
    // Each family's reference is its first member.
    let reference = |family: &str| {
        vs.iter().zip(done).find(|(v, _)| v.family == family).and_then(|(_, d)| d.as_ref().ok().map(|d| &d.0))
    };
    let mut rows: Vec<TradeRow> = vs
        .iter()
        .zip(done)
        .map(|(v, d)| {
            let mut row = TradeRow {
                variant: v.label.clone(),
                family: v.family.to_string(),
                knob: v.knob.to_string(),
                engine: v.scene.engine.name().to_string(),
                dt_s: v.scene.dt_s,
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

/// Marks the rows that no row of the same family beats on both wall time and discharge RMS
/// (the noise-floor row is a measure of scatter, not a setting: never marked, never counted).
pub fn mark_pareto(rows: &mut [TradeRow]) {
    let pts: Vec<Option<(f64, f64, String)>> = rows
        .iter()
        .map(|r| {
            r.discharge_rms
                .filter(|_| r.error.is_none() && r.knob != "noise")
                .map(|e| (r.wall_time_s, e, r.family.clone()))
        })
        .collect();
    for (i, r) in rows.iter_mut().enumerate() {
        let Some((t, e, fam)) = &pts[i] else { continue };
        r.pareto = !pts.iter().enumerate().any(|(j, p)| {
            p.as_ref().is_some_and(|(t2, e2, f2)| j != i && f2 == fam && t2 <= t && e2 <= e && (t2 < t || e2 < e))
        });
    }
}

/// The table as text.
pub fn table(rows: &[TradeRow]) -> String {
    let opt = |x: Option<f64>, p: usize| x.map_or("-".to_string(), |v| format!("{v:.p$}"));
    let mut s = format!(
        "{:<24} {:>6} {:>7} {:>10} {:>9} {:>9} {:>10} {:>7} {:>9} {:>9} {:>8} {:>8}  {}\n",
        "variant",
        "family",
        "engine",
        "dt s",
        "particles",
        "wall s",
        "p-steps/s",
        "seg idx",
        "rate kg/s",
        "disch RMS",
        "d seg",
        "d rate",
        "pareto"
    );
    for r in rows {
        if let Some(e) = &r.error {
            s += &format!("{:<24} {:>6} {:>7} FAILED: {}\n", r.variant, r.family, r.engine, e.replace('\n', " "));
            continue;
        }
        s += &format!(
            "{:<24} {:>6} {:>7} {:>10.3e} {:>9} {:>9.1} {:>10.3e} {:>7} {:>9} {:>9} {:>8} {:>8}  {}\n",
            r.variant,
            r.family,
            r.engine,
            r.dt_s,
            r.particles,
            r.wall_time_s,
            r.particle_steps_per_second,
            opt(r.segregation_index, 4),
            opt(r.discharge_rate_kg_per_s, 4),
            opt(r.discharge_rms, 4),
            opt(r.segregation_diff, 4),
            r.rate_rel_diff.map_or("-".into(), |x| format!("{:.1}%", 100.0 * x)),
            if r.pareto { "*" } else { "" }
        );
    }
    s
}

/// `tradeoff.csv`.
pub fn csv(rows: &[TradeRow]) -> String {
    let opt = |x: Option<f64>| x.map_or(String::new(), |v| format!("{v:.6e}"));
    let mut s = String::from("variant,family,engine,dt_s,particles,wall_time_s,particle_steps_per_second,segregation_index,discharge_rate_kg_per_s,discharge_rms,segregation_diff,rate_rel_diff,pareto,error\n");
    for r in rows {
        s += &format!(
            "\"{}\",{},{},{:.6e},{},{:.3},{:.6e},{},{},{},{},{},{},\"{}\"\n",
            r.variant,
            r.family,
            r.engine,
            r.dt_s,
            r.particles,
            r.wall_time_s,
            r.particle_steps_per_second,
            opt(r.segregation_index),
            opt(r.discharge_rate_kg_per_s),
            opt(r.discharge_rms),
            opt(r.segregation_diff),
            opt(r.rate_rel_diff),
            r.pareto,
            r.error.as_deref().unwrap_or("").replace('"', "'").replace('\n', " ")
        );
    }
    s
}

/// The cost-versus-error picture (`tradeoff.svg` / `.png`): one point per variant, wall time
/// (log scale) against discharge-curve RMS, Pareto variants starred and each family's Pareto
/// front dashed.
pub fn write_picture(dir: &Path, rows: &[TradeRow]) -> Result<(), String> {
    use crate::output::plot::{write, Chart, Series};
    let ok: Vec<&TradeRow> =
        rows.iter().filter(|r| r.error.is_none() && r.discharge_rms.is_some() && r.wall_time_s > 0.0).collect();
    let (noise, ok): (Vec<&TradeRow>, Vec<&TradeRow>) = ok.into_iter().partition(|r| r.knob == "noise");
    let xs: Vec<f64> = ok.iter().map(|r| r.wall_time_s.log10()).collect();
    let (x0, x1) =
        (xs.iter().copied().fold(f64::INFINITY, f64::min), xs.iter().copied().fold(f64::NEG_INFINITY, f64::max));
    let mut series: Vec<Series> = ok
        .iter()
        .enumerate()
        .map(|(k, r)| Series {
            label: format!("{}{}", r.variant, if r.pareto { " *" } else { "" }),
            x: vec![r.wall_time_s.log10()],
            y: vec![r.discharge_rms.unwrap_or(f64::NAN)],
            dashed: false,
            color: Some(k),
            band: None,
        })
        .collect();
    for fam in ["sphere", "hull", "contact"] {
        let mut front: Vec<(f64, f64)> = ok
            .iter()
            .filter(|r| r.pareto && r.family == fam)
            .map(|r| (r.wall_time_s.log10(), r.discharge_rms.unwrap_or(f64::NAN)))
            .collect();
        front.sort_by(|a, b| a.0.total_cmp(&b.0));
        if front.len() > 1 {
            series.push(Series {
                label: format!("Pareto front ({fam})"),
                x: front.iter().map(|p| p.0).collect(),
                y: front.iter().map(|p| p.1).collect(),
                dashed: true,
                color: Some(if fam == "sphere" { 0 } else { 1 }),
                band: None,
            });
        }
    }
    // The noise floor as a level (the mean over the reseeded references): errors near it are
    // chance.
    let floor: Vec<f64> = noise.iter().filter_map(|r| r.discharge_rms).collect();
    if x1 > x0 && !floor.is_empty() {
        let e = floor.iter().sum::<f64>() / floor.len() as f64;
        series.push(Series {
            label: format!("noise floor ({} reseeds)", floor.len()),
            x: vec![x0, x1],
            y: vec![e, e],
            dashed: true,
            color: Some(7),
            band: None,
        });
    }
    let chart = Chart {
        title: "what accuracy costs: error against the family's reference".into(),
        x_label: "wall time, log10 of s".into(),
        y_label: "discharge-curve RMS difference (-)".into(),
        series,
        y_range: None,
    };
    write(&chart, dir, "tradeoff").map_err(|e| e.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(label: &str, family: &str, t: f64, e: f64) -> TradeRow {
        TradeRow {
            variant: label.into(),
            family: family.into(),
            knob: if label == "noise" { "noise".into() } else { "dt".into() },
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
            row("ref", "sphere", 100.0, 0.0),
            row("fast-good", "sphere", 10.0, 0.01),
            row("slow-bad", "sphere", 50.0, 0.05),
            row("fastest-worst", "sphere", 5.0, 0.2),
            row("hull", "hull", 500.0, 0.3),
            row("noise", "sphere", 1.0, 0.001),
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
