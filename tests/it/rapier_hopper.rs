//! The hopper stages run unchanged on the rapier engine: a small funnel hopper charged with
//! coke-a hulls of two sizes (597 + 75) is poured, settled and discharged. Mass is conserved to
//! the particle, nothing escapes, overlaps stay small and the hopper empties. (The direction of
//! segregation on hulls is not asserted at this size: with 75 coarse hulls it is not yet
//! measured to be stable.)

use hopper_dem::output::summary::Summary;
use hopper_dem::run::{run, RunOptions};
use std::path::Path;
use std::sync::OnceLock;

fn summary() -> &'static Summary {
    static S: OnceLock<Summary> = OnceLock::new();
    S.get_or_init(|| {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/scenes/good/hopper-small-hulls.ron");
        let scene = hopper_dem::scene::load(&path).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(scene.engine, hopper_dem::scene::EngineKind::Rapier);
        run(&scene, &RunOptions { quiet: true, ..Default::default() }).unwrap_or_else(|e| panic!("{e}")).summary
    })
}

#[test]
fn hull_hopper_stages_complete_and_conserve_mass() {
    let s = summary();
    assert_eq!(s.engine, "rapier");
    for st in &s.stages {
        assert!(st.completed, "{} did not complete: {}", st.kind, st.ended_by);
    }
    let m = &s.mass_balance;
    assert_eq!(m.rejected, 0, "particles not inserted");
    assert_eq!(m.escaped, 0, "particles escaped the hopper");
    assert_eq!(m.inserted, m.in_bin + m.discharged);
    assert!((m.inserted_kg - m.in_bin_kg - m.discharged_kg).abs() < 1e-12 * m.inserted_kg);
    assert_eq!(m.discharged, m.inserted, "hopper did not empty: {m:?}");
}

#[test]
fn hull_hopper_overlaps_stay_small() {
    // Rapier's contact spring at this scene's frequency holds overlaps near 0.1 d (measured 0.098).
    let r = summary().stability.max_overlap_ratio;
    assert!(r < 0.2, "max overlap {r:.3} d");
}
