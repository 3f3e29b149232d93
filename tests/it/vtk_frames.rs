//! ParaView frames are valid: written during a run and read back by an independent reader
//! (`meshio`, from PyPI, installed into `target/pylib` by this test when the machine lacks it),
//! with the right number of particles, the fields, hulls as polyhedra, and walls.

use hopper_dem::engine::Frame;
use hopper_dem::run::{run, RunOptions};
use std::path::{Path, PathBuf};
use std::process::Command;

/// A `PYTHONPATH` under which `import meshio` works, installing it if needed (once per test
/// process: the tests run in parallel and must not run two pip installs into one folder).
fn meshio_path() -> String {
    static PATH: std::sync::OnceLock<String> = std::sync::OnceLock::new();
    PATH.get_or_init(install_meshio).clone()
}

fn install_meshio() -> String {
    let lib = Path::new(env!("CARGO_MANIFEST_DIR")).join("target/pylib");
    let lib = lib.to_string_lossy().to_string();
    let ok = |pp: &str| {
        Command::new("python3").args(["-c", "import meshio"]).env("PYTHONPATH", pp).status().is_ok_and(|s| s.success())
    };
    if ok(&lib) {
        return lib;
    }
    let st = Command::new("python3")
        .args(["-m", "pip", "install", "--quiet", "--disable-pip-version-check", "--target", &lib, "meshio"])
        .status()
        .expect("python3 must be installed to check the VTK frames");
    assert!(st.success() && ok(&lib), "could not install meshio into {lib} (pip install --target {lib} meshio)");
    lib
}

fn run_with_frames(scene_file: &str) -> (Frame, PathBuf, serde_json::Value) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/scenes/good").join(scene_file);
    let s = hopper_dem::scene::load(&path).unwrap_or_else(|e| panic!("{e}"));
    let dir = std::env::temp_dir().join(format!("hopper-dem-vtk-{}-{}", std::process::id(), scene_file));
    let _ = std::fs::remove_dir_all(&dir);
    let opts = RunOptions { quiet: true, vtk_dir: Some(dir.clone()), ..Default::default() };
    let frame = run(&s, &opts).unwrap_or_else(|e| panic!("{e}")).frame;
    let out = Command::new("python3")
        .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/py/read_vtk.py"))
        .arg(&dir)
        .env("PYTHONPATH", meshio_path())
        .output()
        .expect("run python3");
    assert!(out.status.success(), "meshio could not read the frames: {}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("reader prints JSON");
    (frame, dir, v)
}

fn check_particles(v: &serde_json::Value, f: &Frame) {
    let p = &v["particles"];
    assert!(p["frames"].as_u64().unwrap() >= 2, "frames: {p}");
    assert_eq!(p["points"].as_u64().unwrap() as usize, f.len(), "particles in the last frame");
    assert_eq!(p["cells"]["vertex"].as_u64().unwrap() as usize, f.len());
    let pd = &p["point_data"];
    for (name, comps) in
        [("diameter", 1), ("class", 1), ("id", 1), ("velocity", 3), ("angular_velocity", 3), ("orientation", 4)]
    {
        let shape = pd[name].as_array().unwrap_or_else(|| panic!("no field {name}: {pd}"));
        assert_eq!(shape[0].as_u64().unwrap() as usize, f.len(), "{name}");
        if comps > 1 {
            assert_eq!(shape[1].as_u64().unwrap(), comps, "{name} components");
        }
    }
    let times: Vec<f64> = p["times"].as_array().unwrap().iter().map(|t| t.as_f64().unwrap()).collect();
    assert!(times.windows(2).all(|w| w[1] > w[0]), "times not increasing: {times:?}");
    assert!(
        (times.last().unwrap() - f.time_s).abs() < 1e-6,
        "last frame at {:?}, run ended at {}",
        times.last(),
        f.time_s
    );
}

#[test]
fn sphere_engine_frames_read_back_with_meshio() {
    let (f, dir, v) = run_with_frames("small-bed.ron");
    check_particles(&v, &f);
    assert!(v.get("hulls").is_none(), "an all-sphere scene writes no hull frames");
    assert_eq!(v["walls"]["cells"]["triangle"].as_u64().unwrap(), 10, "open box: five faces of two triangles");
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn rapier_engine_frames_have_hulls_as_polyhedra() {
    let (f, dir, v) = run_with_frames("small-bed-hulls.ron");
    check_particles(&v, &f);
    let hull = hopper_dem::verify::hulls::builtin_shape("coke-b");
    let n_hulls = f.class.iter().filter(|&&c| c == 0).count();
    let h = &v["hulls"];
    assert_eq!(h["cells"]["triangle"].as_u64().unwrap() as usize, n_hulls * hull.triangles.len());
    assert_eq!(h["points"].as_u64().unwrap() as usize, n_hulls * hull.vertices.len());
    assert!(h["cell_data"]["id"].is_array() && h["cell_data"]["class"].is_array());
    let _ = std::fs::remove_dir_all(dir);
}
