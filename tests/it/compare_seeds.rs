//! `compare --seeds`: the statistics machinery on a small comparison (the small hopper at 15% of
//! its charge, 343 particles, spheres on both engines, 2 seeds each). Every figure's mean, sd and
//! interval are the textbook ones of the per-seed values, the second variant gets a verdict
//! against the first, compare.csv carries every seed's value, and a comparison run twice gives
//! exactly the same figures (each run is on one thread, and both engines are deterministic).

use hopper_dem::measure::stats;
use hopper_dem::scene::schema::EngineChoice;
use hopper_dem::study::compare::{self, Row, FIGURES};
use std::path::Path;

fn small_hopper() -> hopper_dem::scene::Scene {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/scenes/good/hopper-small.ron");
    hopper_dem::scene::load(&path).unwrap_or_else(|e| panic!("{e}"))
}

fn run(dir: &str, engines: &[EngineChoice]) -> (Vec<Row>, Vec<Vec<hopper_dem::output::summary::Summary>>) {
    let root = Path::new(env!("CARGO_TARGET_TMPDIR")).join(dir);
    let _ = std::fs::remove_dir_all(&root);
    let vs = compare::variants(&["sphere".into()], engines).unwrap();
    compare::compare(&small_hopper(), &vs, &root, 0.15, 2, 2).unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn compare_with_seeds_gives_textbook_intervals_verdicts_and_every_seed_in_the_csv() {
    let (rows, sums) = run("compare-seeds", &[EngineChoice::Sphere, EngineChoice::Rapier]);
    assert_eq!(rows.len(), 2);
    let seed0 = small_hopper().file.seed;
    for (r, runs) in rows.iter().zip(&sums) {
        assert!(r.failures().is_empty(), "{}: {:?}", r.variant, r.failures());
        assert_eq!(r.seeds.iter().map(|s| s.seed).collect::<Vec<_>>(), [seed0, seed0 + 1]);
        assert_eq!(runs.len(), 2);
        assert_eq!(r.figures.len(), FIGURES.len());
        for f in &r.figures {
            let v: Vec<f64> = f.sample.values.iter().copied().filter(|x| x.is_finite()).collect();
            if v.len() < 2 {
                continue;
            }
            // Two values: mean (a + b) / 2, sd |a - b| / sqrt 2, half-width t(0.975, 1) sd / sqrt 2
            // with t = 12.7062047 (scipy.stats.t.ppf(0.975, 1)); statrs inverts the CDF
            // numerically, to about 1e-7 relative, hence 1e-6.
            let (a, b) = (v[0], v[1]);
            let tol = 1e-12 * (a.abs() + b.abs()).max(1e-300);
            assert!((f.sample.mean - (a + b) / 2.0).abs() <= tol, "{}: {f:?}", f.figure);
            assert!((f.sample.sd - (a - b).abs() / 2f64.sqrt()).abs() <= tol, "{}: {f:?}", f.figure);
            let ci = 12.7062047 * (a - b).abs() / 2.0;
            assert!((f.sample.ci95 - ci).abs() <= 1e-6 * ci + tol, "{f:?}");
        }
        // The segregation index of each seed is the summary's.
        let seg = r.figure("segregation index").unwrap();
        assert_eq!(seg.sample.values, runs.iter().map(|s| s.segregation_index.unwrap()).collect::<Vec<_>>());
    }
    // The first variant is the reference; the second is tested against it.
    assert_eq!(rows[1].reference, rows[0].variant);
    assert!(rows[0].figures.iter().all(|f| f.vs_reference.is_none()));
    let seg = rows[1].figure("segregation index").unwrap();
    let d = seg.vs_reference.as_ref().expect("a verdict");
    let again = stats::welch(&seg.sample, &rows[0].figure("segregation index").unwrap().sample);
    assert_eq!((d.p, d.t, d.verdict.as_str()), (again.p, again.t, again.verdict.as_str()));
    assert!(d.verdict == "differs" || d.verdict == "within scatter", "{d:?}");
    // The reference's discharge RMS is against its other seed (leave one out): not zero.
    let rms = rows[0].figure("discharge RMS vs reference").unwrap();
    assert!(rms.sample.values.iter().all(|x| *x > 0.0), "{rms:?}");
    // compare.csv: a header and one line per variant and figure, every seed's value in it.
    let csv = compare::csv(&rows).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines.len(), 1 + 2 * FIGURES.len(), "{csv}");
    assert!(lines[0].starts_with("variant,engine,reference,figure,unit,seeds,n,mean,sd,ci95,test"), "{}", lines[0]);
    let v = &seg.sample.values;
    assert!(csv.contains(&format!("{:e};{:e}", v[0], v[1])), "{csv}");
    assert!(compare::table(&rows).contains("against sphere@sphere"));
}

#[test]
fn a_comparison_run_twice_gives_exactly_the_same_figures() {
    let (a, _) = run("compare-repeat-a", &[EngineChoice::Sphere]);
    let (b, _) = run("compare-repeat-b", &[EngineChoice::Sphere]);
    let wall = FIGURES.iter().position(|f| f.0 == "wall time").unwrap();
    for (x, y) in a[0].seeds.iter().zip(&b[0].seeds) {
        let bits = |s: &compare::figures::SeedRun| -> Vec<u64> {
            s.figures.iter().enumerate().filter(|(k, _)| *k != wall).map(|(_, v)| v.to_bits()).collect()
        };
        assert_eq!(bits(x), bits(y), "seed {}", x.seed);
    }
    // And the two seeds are two realisations, not one.
    assert_ne!(a[0].seeds[0].figures[0], a[0].seeds[1].figures[0]);
}
