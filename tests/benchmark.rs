//! The benchmark of record (DESIGN.md, Performance). In CI only the bed definitions are
//! checked; `cargo test --release --test benchmark -- --ignored --nocapture` settles the
//! 10,000-particle beds and prints particle-steps per second on 1 and 2 threads and peak
//! memory. No test asserts a time.

use hopper_dem::bench;

#[test]
fn every_sphere_bed_is_a_valid_scene_and_others_say_why_not() {
    for name in bench::BEDS {
        match bench::bed_scene(name) {
            Ok(s) => {
                let n: u64 = s.classes.iter().map(|c| c.fill_count).sum();
                assert_eq!(n, 10_000, "{name}");
                assert_eq!(s.dt_s, 1.0e-5);
                assert_eq!(s.skin_m(), 1.5e-3);
            }
            Err(why) => assert!(why.contains("rapier"), "{name}: {why}"),
        }
    }
    assert!(bench::bed_scene("no-such-bed").unwrap_err().contains("known"));
}

#[test]
#[ignore = "full benchmark: minutes; run with --ignored --nocapture"]
fn benchmark_of_record() {
    let mut results = vec![];
    for name in bench::BEDS {
        if bench::bed_scene(name).is_err() {
            println!("{name}: skipped (engine not built)");
            continue;
        }
        for threads in [1, 2] {
            results.push(bench::run_bed(name, threads, 5000).unwrap_or_else(|e| panic!("{e}")));
        }
    }
    bench::print_table(&results);
    println!("(peak memory is of this test process, cumulative over the beds run so far)");
}
