//! A pour as dense as LIGGGHTS's `insert/stream`: 0.3 kg/s of 3 / 9 / 14.16 mm coke through an
//! inlet of 0.02 m radius at 0.5 m/s (inlet solid fraction 0.48, the radius bounding centres)
//! goes in whole and on time, in the feed's counts, on the sphere engine.

use hopper_dem::run::{run, RunOptions};
use std::path::Path;

#[test]
fn a_stream_at_an_inlet_solid_fraction_of_0_48_goes_in_whole_and_on_time() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/scenes/good/pour-dense-stream.ron");
    let s = hopper_dem::scene::load(&path).unwrap_or_else(|e| panic!("{e}"));
    let rho_v_area = 1000.0 * 0.5 * std::f64::consts::PI * 0.02f64.powi(2);
    assert!((0.3 / rho_v_area - 0.477).abs() < 1e-3);
    let out = run(&s, &RunOptions { quiet: true, ..Default::default() }).unwrap_or_else(|e| panic!("{e}")).summary;
    let fill = &out.stages[0];
    assert!(fill.completed && fill.ended_by.contains("(0 placements deferred for room)"), "{}", fill.ended_by);
    // Every class's count of the feed is in the bin: none rejected, none lost.
    let feed: u64 = s.classes.iter().map(|c| c.fill_count).sum();
    let m = &out.mass_balance;
    assert_eq!((m.inserted as u64, m.rejected, m.in_bin as u64), (feed, 0, feed), "{m:?}");
    let feed_kg: f64 = s.classes.iter().map(|c| c.fill_count as f64 * c.mass_kg).sum();
    assert!((m.inserted_kg - feed_kg).abs() < 1e-12 * feed_kg, "{m:?}");
    // On time: the stream lasts total / rate, then the last of it falls 0.15 m from the inlet
    // at 0.5 m/s (0.13 s) before the stage ends.
    let pour_s = feed_kg / 0.3;
    let fall_s = (-0.5 + (0.25f64 + 2.0 * 9.81 * 0.15).sqrt()) / 9.81;
    let took = fill.end_time - fill.start_time;
    assert!(took > pour_s && took < pour_s + fall_s + 0.05, "took {took} s for a {pour_s} s stream");
}
