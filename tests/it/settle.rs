//! A settle waits for the bed: a charge packed at rest in the air (no kinetic energy at time
//! zero) with the README's criterion, `KineticEnergyPerMassBelow(1e-4)`, must have fallen and
//! packed before the discharge opens, on both engines.

use hopper_dem::output::summary::{StageKind, Summary};
use hopper_dem::run::{run, RunOptions};
use hopper_dem::scene::{self, schema::EngineChoice};
use std::path::Path;

fn packed_in_air(engine: EngineChoice) -> Summary {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/scenes/good/packed-bin-in-air.ron");
    let base = scene::load(&path).unwrap_or_else(|e| panic!("{e}"));
    let mut f = base.file.clone();
    f.engine = engine;
    let s = scene::from_file(&path, f).unwrap_or_else(|e| panic!("{e}"));
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
    pool.install(|| {
        run(&s, &RunOptions { quiet: true, ..Default::default() }).unwrap_or_else(|e| panic!("{e}")).summary
    })
}

fn settles_before_the_gate_opens(engine: EngineChoice) {
    let s = packed_in_air(engine);
    let settle = s.stages.iter().find(|st| st.kind == StageKind::Settle).expect("a settle stage");
    assert!(settle.completed, "{engine:?}: {}", settle.ended_by);
    // The lowest beads start 18 mm above the floor: sqrt(2 h / g) = 61 ms of free fall before
    // anything can rest on anything, and the top of the loose column falls 0.15 m.
    let fall_s = (2.0 * 0.018 / 9.81f64).sqrt();
    assert!(settle.end_time - settle.start_time > fall_s, "{engine:?}: ended after {} s", settle.end_time);
    let b = s.bulk_density.expect("bulk density after the settle");
    // Placed at a solid fraction of 0.21; a bed of frictional (mu = 0.3) monodisperse spheres at
    // rest packs at 0.55-0.64 (random loose to random close packing), and the centre column
    // excludes the wall's and the surface's looser layers. 0.5 separates a packed bed from a
    // falling one with a wide margin either way.
    assert!(b.solid_fraction > 0.5, "{engine:?}: solid fraction {} ({b:?})", b.solid_fraction);
    assert!((b.kg_per_m3 / b.solid_fraction - 2500.0).abs() < 1e-9, "{engine:?}: density {b:?}");
    let discharge = s.stages.iter().find(|st| st.kind == StageKind::Discharge).expect("a discharge stage");
    assert_eq!(discharge.start_time, settle.end_time);
    assert!(discharge.completed, "{engine:?}: {}", discharge.ended_by);
}

#[test]
fn a_bed_packed_in_the_air_settles_before_the_discharge_on_the_sphere_engine() {
    settles_before_the_gate_opens(EngineChoice::Sphere);
}

#[test]
fn a_bed_packed_in_the_air_settles_before_the_discharge_on_the_rapier_engine() {
    settles_before_the_gate_opens(EngineChoice::Rapier);
}

#[test]
fn check_warns_that_a_settle_after_a_packed_fill_starts_below_its_limit() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/scenes/good/packed-bin-in-air.ron");
    let s = scene::load(&path).unwrap_or_else(|e| panic!("{e}"));
    assert!(
        s.warnings.iter().any(|w| w.path == "stages[1].until" && w.message.contains("at time zero")),
        "{:?}",
        s.warnings
    );
    // A settle after a pour starts with the stream's energy: no warning.
    let poured =
        scene::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/scenes/good/hopper-small.ron")).unwrap();
    assert!(!poured.warnings.iter().any(|w| w.message.contains("at time zero")), "{:?}", poured.warnings);
}
