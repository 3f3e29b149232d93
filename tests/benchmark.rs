//! The benchmark of record (DESIGN.md, Performance), sphere and rapier beds. In CI only the bed definitions are
//! checked; `cargo test --release --test benchmark -- --ignored --nocapture` settles the
//! 10,000-particle beds and prints particle-steps per second on 1 and 2 threads and peak
//! memory. No test asserts a time.

use hopper_dem::bench;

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
