//! Same scene, same seed: bit-identical final frames run to run on one thread, and on one
//! against two threads (every parallel loop works on fixed blocks and sums in a fixed order).
//! The rapier engine too, with either contact model (Rapier's `parallel` pipeline is
//! deterministic across thread counts).

use hopper_dem::engine::Frame;
use hopper_dem::run::{run, RunOptions};
use hopper_dem::scene;
use std::path::Path;

fn final_frame(threads: usize) -> Frame {
    final_frame_of("small-bed.ron", threads)
}

fn final_frame_of(scene_file: &str, threads: usize) -> Frame {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/scenes/good").join(scene_file);
    let s = scene::load(&path).unwrap_or_else(|e| panic!("{e}"));
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
    pool.install(|| run(&s, &RunOptions { quiet: true, ..Default::default() }).unwrap_or_else(|e| panic!("{e}")).frame)
}

fn bits(f: &Frame) -> Vec<u64> {
    f.position_m
        .iter()
        .chain(&f.velocity_m_per_s)
        .chain(&f.angular_velocity_rad_per_s)
        .flat_map(|v| v.map(f64::to_bits))
        .collect()
}

#[test]
fn same_seed_is_bit_identical_run_to_run() {
    let (a, b) = (final_frame(1), final_frame(1));
    assert!(a.len() > 300, "bed too small: {}", a.len());
    assert_eq!(bits(&a), bits(&b));
}

#[test]
fn one_and_two_threads_are_bit_identical() {
    let (a, b) = (final_frame(1), final_frame(2));
    assert_eq!(a.id, b.id);
    assert_eq!(bits(&a), bits(&b));
    assert_eq!(a.wall_force_n, b.wall_force_n);
}

#[test]
fn rapier_engine_is_bit_identical_run_to_run_and_across_threads() {
    let a = final_frame_of("small-bed-hulls.ron", 1);
    let b = final_frame_of("small-bed-hulls.ron", 1);
    let c = final_frame_of("small-bed-hulls.ron", 2);
    // Hulls are packed by their bounding spheres: about 250 of the 450 find room.
    assert!(a.len() > 200, "bed too small: {}", a.len());
    assert_eq!(bits(&a), bits(&b), "rapier: run to run");
    assert_eq!(bits(&a), bits(&c), "rapier: one against two threads");
}

/// The rapier engine's DEM law (issue #15): contacts are evaluated in parallel and summed in
/// the pair tables' order, so one and two threads agree to the bit.
#[test]
fn rapier_dem_law_is_bit_identical_run_to_run_and_across_threads() {
    let a = final_frame_of("small-bed-hulls-dem.ron", 1);
    let b = final_frame_of("small-bed-hulls-dem.ron", 1);
    let c = final_frame_of("small-bed-hulls-dem.ron", 2);
    assert!(a.len() > 100, "bed too small: {}", a.len());
    assert_eq!(bits(&a), bits(&b), "rapier DEM: run to run");
    assert_eq!(bits(&a), bits(&c), "rapier DEM: one against two threads");
    assert_eq!(a.wall_force_n, c.wall_force_n);
}

/// Sphere fines and hulls poured together: the pairs with a ball are evaluated from the lists
/// in parallel blocks and summed in (owner, partner) order, before Rapier's hull pairs, so one
/// and two threads agree to the bit here too.
#[test]
fn rapier_dem_law_with_balls_and_hulls_is_bit_identical_run_to_run_and_across_threads() {
    let a = final_frame_of("small-pour-mixed-dem.ron", 1);
    let b = final_frame_of("small-pour-mixed-dem.ron", 1);
    let c = final_frame_of("small-pour-mixed-dem.ron", 2);
    assert_eq!(a.len(), 264, "the pour should insert every particle");
    assert_eq!(bits(&a), bits(&b), "rapier DEM, balls and hulls: run to run");
    assert_eq!(bits(&a), bits(&c), "rapier DEM, balls and hulls: one against two threads");
}
