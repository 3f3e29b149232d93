//! The shipped placed-particle scenes run through `hopper-dem run`'s driver and end where the
//! analytic answer says (final states come from summary.json's `particles`).

use hopper_dem::run::{run, RunOptions};
use std::path::Path;

fn final_velocities(name: &str) -> Vec<[f64; 3]> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes").join(name);
    let s = hopper_dem::scene::load(&path).unwrap_or_else(|e| panic!("{e}"));
    let out = run(&s, &RunOptions { quiet: true, ..Default::default() }).unwrap_or_else(|e| panic!("{e}"));
    out.summary.particles.expect("placed scenes report final states").iter().map(|p| p.velocity).collect()
}

#[test]
fn sphere_rebounds_from_the_plate_at_the_input_restitution() {
    let v = final_velocities("verify-wall-impact.ron");
    // e = 0.5 calibrated for Hertz without tension; 0.01 as in `verify` (dt = 0.1 T_R).
    assert!((v[0][2] - 0.5).abs() < 0.01, "{v:?}");
    assert!(v[0][0].abs() < 1e-12 && v[0][1].abs() < 1e-12);
}

#[test]
fn head_on_pair_separates_at_the_input_restitution_and_keeps_momentum() {
    let v = final_velocities("verify-head-on.ron");
    assert!(((v[1][0] - v[0][0]) / 1.0 - 0.7).abs() < 0.01, "{v:?}");
    // Equal masses: the momentum sum stays zero to rounding.
    assert!((v[0][0] + v[1][0]).abs() < 1e-12, "{v:?}");
}
