//! Scene files: every shipped and good scene loads; every deliberately broken scene under
//! `tests/scenes/bad/` is refused with an error that contains each `// expect:` line of the
//! file (the field path and the fix), and never panics.

use hopper_dem::scene;
use std::path::{Path, PathBuf};

fn ron_files(dir: &str) -> Vec<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join(dir);
    let mut v: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "ron"))
        .collect();
    v.sort();
    v
}

#[test]
fn shipped_and_good_scenes_load() {
    let files: Vec<PathBuf> = ron_files("scenes").into_iter().chain(ron_files("tests/scenes/good")).collect();
    assert!(files.len() >= 3);
    for f in files {
        if let Err(e) = scene::load(&f) {
            panic!("{} should load: {e}", f.display());
        }
    }
}

#[test]
fn broken_scenes_give_their_own_clear_message() {
    let files = ron_files("tests/scenes/bad");
    assert!(files.len() >= 15, "need at least 15 broken scenes, have {}", files.len());
    let mut seen_messages = std::collections::HashSet::new();
    for f in files {
        let text = std::fs::read_to_string(&f).unwrap();
        let expects: Vec<&str> = text.lines().filter_map(|l| l.strip_prefix("// expect: ")).collect();
        assert!(!expects.is_empty(), "{} has no `// expect:` line", f.display());
        let result = std::panic::catch_unwind(|| scene::load(&f).map(|_| ()).map_err(|e| e.to_string()));
        let err = match result {
            Ok(Ok(())) => panic!("{} should be refused", f.display()),
            Ok(Err(e)) => e,
            Err(_) => panic!("{} made the loader panic", f.display()),
        };
        let name = f.file_name().unwrap().to_string_lossy().to_string();
        assert!(err.contains(&name), "{}: message does not name the file: {err}", f.display());
        for e in expects {
            assert!(err.contains(e), "{}: message lacks `{e}`:\n{err}", f.display());
        }
        // Each broken file gets its own message, not a generic one.
        let body = err.replace(&f.display().to_string(), "");
        assert!(seen_messages.insert(body.clone()), "{}: same message as another file: {body}", f.display());
    }
}

#[test]
fn published_step_is_refused_with_the_stable_value() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/pw-hopper-paper.ron");
    let text = std::fs::read_to_string(&path).unwrap();
    let published = text
        .replace("dt: RayleighFraction(0.2)", "dt: Fixed(4.0e-5)")
        .replace("shear_modulus: 1.0e7, poisson: 0.25)", "shear_modulus: 1.0e9, poisson: 0.25)");
    assert_ne!(published, text);
    let err = scene::load_str(&path, &published).unwrap_err().to_string();
    // T_R of 1.5 mm coke at G = 1 GPa is 2.568e-6 s: the message must give it and the ratio.
    assert!(err.contains("2.568e-6"), "{err}");
    assert!(err.contains("15.57 times"), "{err}");
    assert!(err.contains("materials.coke.shear_modulus"), "{err}");
}

#[test]
fn step_near_the_limit_warns() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/scenes/good/minimal.ron");
    let text = std::fs::read_to_string(&path).unwrap();
    let s = scene::load_str(
        &path,
        &text.replace("RayleighFraction(0.2)", "x").replace("Fixed(1.0e-5)", "RayleighFraction(0.6)"),
    )
    .unwrap();
    assert!(s.warnings.iter().any(|w| w.path == "dt" && w.message.contains("0.60 T_R")), "{:?}", s.warnings);
}

#[test]
fn a_step_above_the_stiffest_vertex_contacts_limit_warns_with_the_step_that_is_not() {
    // The reduced hopper at 0.2 T_R: a 3 mm ball on the plexiglass at the scene's 3.38 m/s
    // peaks at ω dt = 0.476 against the scheme's 1.070 (e = 0.2); a coke-c vertex moves 1/8.54
    // of the mass (its lever factor), so √8.54 times that: 1.30 times the limit, which a
    // 0.154 T_R step brings to 1. The figures are those of `hopper-dem check` to its printed
    // digits (a change of the law's constants, the scene or the lever factor shows here).
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/pw-hopper-reduced.ron");
    let text = std::fs::read_to_string(&path).unwrap();
    let stable = |s: &scene::Scene| !s.warnings.iter().any(|w| w.path == "dt" && w.message.contains("stability limit"));
    let spheres = scene::load_str(&path, &text).unwrap();
    assert!(stable(&spheres), "{:?}", spheres.warnings);
    let st = spheres.limit.stiffest.as_ref().unwrap();
    assert!((st.stability.omega_dt - 0.476).abs() < 5e-4 && st.lever_factors == [1.0, 1.0], "{st:?}");
    let hulls = text.replace("shape: Sphere", r#"shape: Hull("../shapes/coke-c.ron")"#);
    let s = scene::load_str(&path, &hulls).unwrap();
    let w = s.warnings.iter().find(|w| w.path == "dt" && w.message.contains("stability limit")).expect("no warning");
    for part in ["class small on wall material plexiglass", "lever factors 8.54 and 1.00", "at 1.30 times"] {
        assert!(w.message.contains(part), "lacks {part:?}: {}", w.message);
    }
    assert!(w.help.as_deref().unwrap_or("").contains("(0.154 T_R)"), "{:?}", w.help);
    let smaller = scene::load_str(&path, &hulls.replace("RayleighFraction(0.2)", "RayleighFraction(0.15)")).unwrap();
    assert!(stable(&smaller), "{:?}", smaller.warnings);
}

#[test]
fn outlet_narrower_than_a_class_warns() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/pw-hopper-reduced.ron");
    let text = std::fs::read_to_string(&path).unwrap();
    let narrow = text.replace("outlet_diameter: 0.08", "outlet_diameter: 0.012");
    let s = scene::load_str(&path, &narrow).unwrap();
    assert!(
        s.warnings.iter().any(|w| w.path == "classes[2].diameter" && w.message.contains("cannot leave")),
        "{:?}",
        s.warnings
    );
}

#[test]
fn mass_fractions_give_counts() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/scenes/good/minimal.ron");
    let text = std::fs::read_to_string(&path).unwrap().replace(
        "shape: Sphere) ]",
        "shape: Sphere, mass_fraction: 0.5), (name: \"big\", material: \"glass\", diameter: 0.02, mass_fraction: 0.5) ],\n    total_mass: 1.0",
    );
    let text = text.replace(
        "stages: [ Run(time: 0.01) ]",
        "stages: [ Fill(source: Packed(region: Box(min: (-0.1, -0.1, 0.0), max: (0.1, 0.1, 0.1)))) ]",
    );
    let s = scene::load_str(&path, &text).unwrap();
    // m(10 mm glass) = 2500 pi 1e-6 / 6 = 1.309e-3 kg: 0.5 kg -> 382 particles; 20 mm: 47.7 -> 48.
    assert_eq!(s.classes[0].fill_count, 382);
    assert_eq!(s.classes[1].fill_count, 48);
}
