//! The integration-test benchmark. In CI: the bed definitions are checked, and the reduced PW
//! hopper runs on each engine at a small scale (spheres on the sphere engine, spheres and
//! coke-a hulls on the rapier engine), asserting only physics and behaviour: mass conserved to
//! the particle, nothing escaped, the hopper emptied, and the direction of segregation.
//! `cargo test --release --test it benchmark:: -- --ignored --nocapture` runs the benchmark of
//! record (`docs/DESIGN.md`, Performance: the 10,000-particle beds on 1 and 2 threads, particle-steps
//! per second and peak memory) and the compare table of the reduced hopper. No test asserts a
//! time.

use hopper_dem::output::summary::Summary;
use hopper_dem::scene::{self, schema::EngineChoice};
use hopper_dem::study::bench;
use hopper_dem::study::compare::{self, Variant};
use std::path::Path;

fn reduced() -> scene::Scene {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/pw-hopper-reduced.ron");
    scene::load(&path).unwrap_or_else(|e| panic!("{e}"))
}

fn variant(shape: &str, engine: EngineChoice) -> Variant {
    let e = if engine == EngineChoice::Sphere { "sphere" } else { "rapier" };
    Variant { label: format!("{shape}@{e}"), shapes: vec![("*".into(), shape.into())], engine }
}

/// Runs the reduced hopper as `v` with its charge scaled by `mass_scale`.
fn run_reduced(v: &Variant, mass_scale: f64) -> Summary {
    run_reduced_with(&reduced(), v, mass_scale)
}

/// Runs `base` as `v` with its charge scaled by `mass_scale`.
fn run_reduced_with(base: &scene::Scene, v: &Variant, mass_scale: f64) -> Summary {
    let root = Path::new(env!("CARGO_TARGET_TMPDIR")).join("benchmark-reduced");
    let s = compare::variant_scene(base, v, &root, mass_scale).unwrap_or_else(|e| panic!("{e}"));
    let opts = hopper_dem::run::RunOptions { quiet: true, ..Default::default() };
    hopper_dem::run::run(&s, &opts).unwrap_or_else(|e| panic!("{}: {e}", v.label)).summary
}

/// Mass conserved to the particle, none escaped, the hopper emptied.
fn conserved(label: &str, s: &Summary) {
    let m = &s.mass_balance;
    assert_eq!(m.rejected, 0, "{label}: {m:?}");
    assert_eq!(m.escaped, 0, "{label}: escaped {m:?}");
    assert_eq!(m.inserted, m.in_bin + m.discharged, "{label}: {m:?}");
    assert!((m.inserted_kg - m.in_bin_kg - m.discharged_kg).abs() < 1e-12 * m.inserted_kg, "{label}: {m:?}");
    assert_eq!(m.discharged, m.inserted, "{label}: the hopper did not empty: {m:?}");
}

/// Fines' mass fraction in the first and the last 30% of the outflow.
fn fines_early_late(s: &Summary) -> (f64, f64) {
    let d = s.discharge.as_ref().expect("discharge curve");
    let n = d.mass_fraction.len();
    let mean = |rows: &[Vec<f64>]| rows.iter().map(|r| r[0]).sum::<f64>() / rows.len() as f64;
    (mean(&d.mass_fraction[..n * 3 / 10]), mean(&d.mass_fraction[n * 7 / 10..]))
}

#[test]
fn reduced_hopper_on_the_sphere_engine_conserves_mass_and_segregates_fines_to_the_core() {
    // 5% of the charge: 921 spheres of 3 / 9 / 14.16 mm.
    let s = run_reduced(&variant("sphere", EngineChoice::Sphere), 0.05);
    conserved("sphere@sphere", &s);
    let r = s.radial.as_ref().expect("radial profile");
    let n = r.mass_fraction.len();
    let (centre, wall) = (r.mass_fraction[0][0], r.mass_fraction[n - 1][0]);
    assert!(centre > wall, "fines at the centre {centre:.3}, at the wall {wall:.3}");
    let (early, late) = fines_early_late(&s);
    assert!(early > late, "fines early {early:.3}, late {late:.3}");
}

#[test]
fn reduced_hopper_on_the_rapier_solver_conserves_mass_and_discharges_fines_first() {
    // 2% of the charge (368 particles) with Rapier's solver (`contact: Solver`, at its larger
    // step): the DEM law at the scene's step takes about ten times as long, beyond CI's budget;
    // the DEM law's hopper runs are the ignored engine-equivalence benchmark below.
    let mut base = reduced();
    base.file.contact = hopper_dem::scene::schema::ContactModel::Solver;
    for v in [variant("sphere", EngineChoice::Rapier), variant("coke-a", EngineChoice::Rapier)] {
        let s = run_reduced_with(&base, &v, 0.02);
        conserved(&v.label, &s);
        let (early, late) = fines_early_late(&s);
        // Measured: balls 1.000 early / 0.511 late, hulls 0.900 / 0.346 (feed 0.377): core flow
        // takes the fines first on both, by a margin far above the ~18-particle sample noise.
        assert!(early > late + 0.1, "{}: fines early {early:.3}, late {late:.3}", v.label);
        assert!(s.stability.max_overlap_ratio < 0.5, "{}: {:?}", v.label, s.stability);
    }
}

#[test]
fn every_bed_is_a_valid_scene_on_its_engine() {
    use hopper_dem::scene::schema::ContactModel;
    use hopper_dem::scene::{ClassShape, EngineKind};
    for name in bench::BEDS {
        let s = bench::bed_scene(name).unwrap_or_else(|e| panic!("{name}: {e}"));
        let n: u64 = s.classes.iter().map(|c| c.fill_count).sum();
        let flowing = name == "bin-discharge-20k";
        assert_eq!(n, if flowing { 20_000 } else { 10_000 }, "{name}");
        if flowing {
            // B2: a bin of 0.05 m radius, a floor with a 20 mm orifice, and the gate over it.
            let names: Vec<&str> = s.file.walls.iter().map(|w| w.name()).collect();
            assert_eq!(names, ["bin", "floor", "gate"], "{name}");
            assert!(s.file.walls.iter().any(|w| matches!(w,
                hopper_dem::scene::schema::WallSpec::Disk { hole_radius: Some(h), .. } if *h == 0.01)));
        }
        let hull = name.starts_with("bed-hull");
        let tri_on_rapier = name == "bed-tri-10k-rapier" || name == "bed-tri-10k-mixed";
        let rapier = hull || name == "bed-rapier-ball-10k" || tri_on_rapier;
        let dem_hulls = name == "bed-hull-10k" || name == "bed-hull-10k-manifold";
        let solver = rapier && !dem_hulls && !tri_on_rapier;
        assert_eq!(s.engine, if rapier { EngineKind::Rapier } else { EngineKind::Sphere }, "{name}");
        assert_eq!(s.file.contact == ContactModel::Solver, solver, "{name}");
        // The solver beds run at that model's step; the DEM law at the peer decks' 1e-5 s.
        assert_eq!(s.dt_s, if solver { 1.0e-4 } else { 1.0e-5 }, "{name}");
        assert!(s.dt_s <= s.limit.max_dt_s, "{name}: dt above the engine's limit");
        assert_eq!(matches!(s.classes[0].shape, ClassShape::Hull(_)), hull, "{name}");
        let manifold = s.file.hull_overlap == hopper_dem::scene::schema::HullOverlap::Manifold;
        assert_eq!(manifold, name == "bed-hull-10k-manifold", "{name}");
        // The mixed bed: sphere fines, coke-a medium and large grains.
        let hulls: Vec<bool> = s.classes.iter().map(|c| matches!(c.shape, ClassShape::Hull(_))).collect();
        if name == "bed-tri-10k-mixed" {
            assert_eq!(hulls, [false, true, true], "{name}");
        } else if !hull {
            assert!(hulls.iter().all(|h| !h), "{name}");
        }
        if !rapier {
            assert_eq!(s.skin_m(), 1.5e-3);
        }
    }
    assert!(bench::bed_scene("no-such-bed").unwrap_err().to_string().contains("known"));
}

#[test]
#[ignore = "full benchmark: minutes; run with --ignored --nocapture"]
fn benchmark_of_record() {
    let mut results = vec![];
    for name in bench::BEDS {
        for threads in [1, 2] {
            results.push(bench::run_bed(name, threads, 5000).unwrap_or_else(|e| panic!("{e}")));
        }
    }
    bench::print_table(&results);
    println!("(peak memory is of this test process, cumulative over the beds run so far)");
}

#[test]
#[ignore = "compare table of the reduced hopper: about 15 minutes; run with --ignored --nocapture"]
fn compare_table_of_the_reduced_hopper() {
    let root = Path::new(env!("CARGO_TARGET_TMPDIR")).join("benchmark-compare");
    let vs = compare::variants(
        &["sphere".into(), "coke-a".into(), "cube".into()],
        &[EngineChoice::Sphere, EngineChoice::Rapier],
    )
    .unwrap();
    let (rows, _) = compare::compare(&reduced(), &vs, &root, 0.05, 2, 3).unwrap_or_else(|e| panic!("{e}"));
    print!("{}", compare::table(&rows));
    for r in &rows {
        assert!(r.failures().is_empty(), "{}: {:?}", r.variant, r.failures());
    }
}

/// The shape study of the reduced hopper in the README (issue #16): spheres on both engines,
/// the three coke shapes, and coke with the fines kept as spheres, 3 seeds each, at 10% of the
/// charge (1,840 particles), the largest charge the study fits in 2 hours on 2 cores, every
/// variant at the step `compare` picks for coke-c (0.154 T_R). Prints the table with intervals
/// and verdicts; no run may fail. About 80 minutes on 2 cores:
/// `cargo test --release --test it benchmark::shape_study -- --ignored --nocapture`; the runs
/// resume from their folders when interrupted.
#[test]
#[ignore = "shape study of the reduced hopper: about 80 minutes; run with --ignored --nocapture"]
fn shape_study_of_the_reduced_hopper() {
    let root = Path::new(env!("CARGO_TARGET_TMPDIR")).join("benchmark-shape-study");
    let shapes: Vec<String> =
        ["sphere", "coke-a", "coke-b", "coke-c", "medium=coke-a+large=coke-a"].iter().map(|s| s.to_string()).collect();
    let vs = compare::variants(&shapes, &[EngineChoice::Sphere, EngineChoice::Rapier]).unwrap();
    assert_eq!(vs.len(), 6, "{vs:?}");
    let (rows, _) = compare::compare(&reduced(), &vs, &root, 0.10, 2, 3).unwrap_or_else(|e| panic!("{e}"));
    print!("{}", compare::table(&rows));
    for r in &rows {
        assert!(r.failures().is_empty(), "{}: {:?}", r.variant, r.failures());
        assert_eq!(r.figure("segregation index").map(|f| f.sample.n), Some(3), "{}", r.variant);
        if r.variant != "sphere@sphere" {
            assert!(r.figures.iter().all(|f| f.vs_reference.is_some()), "{}: a verdict per figure", r.variant);
        }
    }
}

/// Issue #15's acceptance benchmark: the reduced hopper at 20% of its charge (3,682 spheres),
/// three seeds on each engine. Both run the same law, so the engines must agree within the
/// sphere engine's own seed-to-seed scatter, on the discharge-curve RMS (against the sphere
/// engine's first seed), the segregation index, the fines fraction at the centre and at the
/// wall, and the mean rate: the difference of the engines' means is at most the range of the
/// sphere engine's seeds. The discharge RMS of the sphere engine's first seed is against itself
/// (zero), so that figure's sphere side is its other two seeds: how far another realisation
/// of the same charge on the same engine lies from the first, against which the rapier runs'
/// distance from it is measured. About 2 minutes on 2 cores.
#[test]
#[ignore = "engine equivalence of the reduced hopper at 20%: about 2 minutes; run with --ignored --nocapture"]
fn engine_equivalence_of_the_reduced_hopper() {
    let mut runs: Vec<(String, Vec<Summary>)> = vec![];
    for engine in [EngineChoice::Sphere, EngineChoice::Rapier] {
        let mut seeds = vec![];
        for k in 0..3 {
            let mut base = reduced();
            base.file.seed += k;
            seeds.push(run_reduced_with(&base, &variant("sphere", engine), 0.2));
        }
        runs.push((variant("sphere", engine).label, seeds));
    }
    let reference = runs[0].1[0].clone();
    let figures = |s: &Summary| -> [f64; 5] {
        let (d0, d) = (reference.discharge.as_ref().expect("curve"), s.discharge.as_ref().expect("curve"));
        let rms = (0..d0.classes.len()).map(|c| compare::curve_rms(d0, d, c)).sum::<f64>() / d0.classes.len() as f64;
        let radial = s.radial.as_ref().expect("radial profile");
        let fines = |bin: usize| radial.mass_fraction[bin][0];
        [
            rms,
            s.segregation_index.unwrap_or(f64::NAN),
            fines(0),
            fines(radial.mass_fraction.len() - 1),
            s.discharge_rate.as_ref().map_or(f64::NAN, |f| f.mean),
        ]
    };
    let names = ["discharge RMS", "segregation index", "fines at centre", "fines at wall", "mean rate kg/s"];
    for (label, seeds) in &runs {
        for (k, s) in seeds.iter().enumerate() {
            println!("{label} seed +{k}: {:?}, wall time {:.0} s", figures(s), s.wall_time);
        }
    }
    for (f, name) in names.iter().enumerate() {
        let col = |e: usize| runs[e].1.iter().map(|s| figures(s)[f]).collect::<Vec<f64>>();
        let (mut a, b) = (col(0), col(1));
        if f == 0 {
            a.remove(0);
        }
        let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
        let range = |v: &[f64]| {
            v.iter().copied().fold(f64::NEG_INFINITY, f64::max) - v.iter().copied().fold(f64::INFINITY, f64::min)
        };
        let (diff, scatter) = ((mean(&a) - mean(&b)).abs(), range(&a));
        println!(
            "{name}: sphere {:.4} (range {:.4}), rapier {:.4} (range {:.4}), difference {diff:.4}",
            mean(&a),
            range(&a),
            mean(&b),
            range(&b)
        );
        assert!(
            diff <= scatter,
            "{name}: engines differ by {diff:.4}, beyond the sphere engine's seed range {scatter:.4}"
        );
    }
}
