//! The integration-test benchmark. In CI: the bed definitions are checked, and the reduced PW
//! hopper runs on each engine at a small scale (spheres on the sphere engine, spheres and
//! coke-a hulls on the rapier engine), asserting only physics and behaviour: mass conserved to
//! the particle, nothing escaped, the hopper emptied, and the direction of segregation.
//! `cargo test --release --test it benchmark:: -- --ignored --nocapture` runs the benchmark of
//! record (DESIGN.md, Performance: the 10,000-particle beds on 1 and 2 threads, particle-steps
//! per second and peak memory) and the compare table of the reduced hopper. No test asserts a
//! time.

use hopper_dem::bench;
use hopper_dem::compare::{self, Variant};
use hopper_dem::output::summary::Summary;
use hopper_dem::scene::{self, schema::EngineChoice};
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
    let root = Path::new(env!("CARGO_TARGET_TMPDIR")).join("benchmark-reduced");
    let s = compare::variant_scene(&reduced(), v, &root, mass_scale).unwrap_or_else(|e| panic!("{e}"));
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
fn reduced_hopper_on_the_rapier_engine_conserves_mass_and_discharges_fines_first() {
    // 2% of the charge (368 particles): the rapier engine runs at about 5e4 body-steps/s.
    for v in [variant("sphere", EngineChoice::Rapier), variant("coke-a", EngineChoice::Rapier)] {
        let s = run_reduced(&v, 0.02);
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
    use hopper_dem::scene::{ClassShape, EngineKind};
    for name in bench::BEDS {
        let s = bench::bed_scene(name).unwrap_or_else(|e| panic!("{name}: {e}"));
        let n: u64 = s.classes.iter().map(|c| c.fill_count).sum();
        assert_eq!(n, 10_000, "{name}");
        let rapier = name == "bed-hull-10k" || name == "bed-rapier-ball-10k";
        assert_eq!(s.engine, if rapier { EngineKind::Rapier } else { EngineKind::Sphere }, "{name}");
        // The rapier beds run at that engine's step; the sphere beds at the peer decks' 1e-5 s.
        assert_eq!(s.dt_s, if rapier { 1.0e-4 } else { 1.0e-5 }, "{name}");
        assert!(s.dt_s <= s.limit.max_dt_s, "{name}: dt above the engine's limit");
        assert_eq!(matches!(s.classes[0].shape, ClassShape::Hull(_)), name == "bed-hull-10k", "{name}");
        if !rapier {
            assert_eq!(s.skin_m(), 1.5e-3);
        }
    }
    assert!(bench::bed_scene("no-such-bed").unwrap_err().contains("known"));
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
    let vs = compare::variants(&["sphere".into(), "coke-a".into(), "cube".into()], &["sphere".into(), "rapier".into()])
        .unwrap();
    let (rows, _) = compare::compare(&reduced(), &vs, &root, 0.05, 2).unwrap_or_else(|e| panic!("{e}"));
    print!("{}", compare::table(&rows));
    for r in &rows {
        assert!(r.error.is_none(), "{}: {:?}", r.variant, r.error);
    }
}
