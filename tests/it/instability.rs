//! A run that goes unstable stops with an error that names the step, the particle and the
//! likely cause; it never runs on into nonsense.

use hopper_dem::run::{run, RunOptions};
use hopper_dem::scene;
use std::path::Path;

fn minimal_with(particles: &str) -> scene::Scene {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/scenes/good/minimal.ron");
    let text = std::fs::read_to_string(&path).unwrap();
    let start = text.find("    particles:").unwrap();
    let end = start + text[start..].find('\n').unwrap();
    let text = format!("{}    particles: [ {particles} ],{}", &text[..start], &text[end..]);
    scene::load_str(&path, &text).unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn particles_inserted_deep_into_each_other_stop_the_run_with_the_cause() {
    // Two 10 mm spheres 3 mm apart: 70% overlap.
    let s =
        minimal_with(r#"(class: "ball", position: (0.0, 0.0, 0.02)), (class: "ball", position: (0.003, 0.0, 0.02))"#);
    let err = run(&s, &RunOptions { quiet: true, ..Default::default() }).err().expect("must fail").to_string();
    for part in ["unstable at step", "overlap of 0.7", "particle", "Likely cause", "inserted overlapping"] {
        assert!(err.contains(part), "message lacks {part:?}: {err}");
    }
}

#[test]
fn a_slightly_overlapping_start_is_resolved_not_refused() {
    // 2% overlap: pushed apart by the contact law within a few steps, then a normal run.
    let s =
        minimal_with(r#"(class: "ball", position: (0.0, 0.0, 0.02)), (class: "ball", position: (0.0098, 0.0, 0.02))"#);
    let out = run(&s, &RunOptions { quiet: true, ..Default::default() }).unwrap_or_else(|e| panic!("{e}"));
    let p = out.summary.particles.unwrap();
    let gap = p[1].position[0] - p[0].position[0];
    assert!(gap > 0.01, "still overlapping: {gap}");
}

#[test]
fn a_run_that_blows_up_keeps_its_last_checkpoint_and_time_series() {
    // A 10 mm ball at 10 m/s onto a floor 100x softer than the minimal scene's glass: the
    // contact cannot stop it within half a diameter.
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/scenes/good/minimal.ron");
    let text = std::fs::read_to_string(&path)
        .unwrap()
        .replace("shear_modulus: 1.0e8", "shear_modulus: 1.0e5")
        .replace(
            "position: (0.0, 0.0, 0.02), velocity: (0.0, 0.0, -1.0)",
            "position: (0.0, 0.0, 0.03), velocity: (0.0, 0.0, -10.0)",
        )
        .replace("dt: Fixed(1.0e-5)", "dt: RayleighFraction(0.2)");
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("blows-up");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let scene = dir.join("soft.ron");
    std::fs::write(&scene, text).unwrap();
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_hopper-dem"))
        .args(["run", scene.to_str().unwrap(), "--quiet", "--checkpoint-every", "0.0005", "--out"])
        .arg(dir.join("out"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    for part in ["unstable at step", "in its contact with wall \"floor\"", "Likely cause", "last good checkpoint"] {
        assert!(err.contains(part), "message lacks {part:?}: {err}");
    }
    assert!(!hopper_dem::run::checkpoint::list(&dir.join("out")).is_empty(), "no checkpoint kept");
    let ts = std::fs::read_to_string(dir.join("out/timeseries-until-failure.csv")).expect("time series kept");
    assert!(ts.lines().count() >= 2, "{ts}");
    assert!(!dir.join("out/summary.json").exists());
}
