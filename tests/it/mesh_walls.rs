//! STL mesh walls: the PW hopper shipped as an STL (`scenes/meshes/pw-hopper-reduced.stl`) is
//! the analytic hopper's surface; a sphere meets a mesh floor as it meets the analytic plane,
//! on both engines, also where it crosses triangle edges; and the reduced hopper discharges the
//! same way from the mesh as from the analytic walls, within the seed-to-seed scatter.

use hopper_dem::geometry::mesh;
use hopper_dem::math::V3;
use hopper_dem::run::{run, RunOptions};
use hopper_dem::scene::{self, schema::WallSpec, Scene};
use std::path::{Path, PathBuf};

/// Facets around the circles of the shipped mesh.
const FACETS: usize = 256;

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// The inner surface of the reduced hopper's bin and cone, from its analytic walls.
fn pw_hopper_triangles() -> Vec<[V3; 3]> {
    let s = scene::load(&root().join("scenes/pw-hopper-reduced.ron")).unwrap();
    let ring = |r: f64, z: f64| -> Vec<V3> {
        (0..FACETS)
            .map(|k| {
                let a = 2.0 * std::f64::consts::PI * k as f64 / FACETS as f64;
                V3::new(r * a.cos(), r * a.sin(), z)
            })
            .collect()
    };
    let mut tris = vec![];
    for w in &s.file.walls {
        let (lo, hi) = match w {
            WallSpec::Cylinder { radius, z_min, z_max, .. } => (ring(*radius, *z_min), ring(*radius, *z_max)),
            WallSpec::Cone { z_bottom, r_bottom, z_top, r_top, .. } => {
                (ring(*r_bottom, *z_bottom), ring(*r_top, *z_top))
            }
            _ => continue,
        };
        for k in 0..FACETS {
            let k1 = (k + 1) % FACETS;
            tris.push([lo[k], lo[k1], hi[k]]);
            tris.push([lo[k1], hi[k1], hi[k]]);
        }
    }
    tris
}

#[test]
#[ignore = "regenerates scenes/meshes/pw-hopper-reduced.stl"]
fn write_the_shipped_pw_hopper_stl() {
    mesh::write_stl(&root().join("scenes/meshes/pw-hopper-reduced.stl"), &pw_hopper_triangles()).unwrap();
}

#[test]
fn the_shipped_stl_is_the_analytic_hopper() {
    let m = mesh::load_stl(&root().join("scenes/meshes/pw-hopper-reduced.stl"), 1.0, [0.0; 3], 0.015).unwrap();
    let want = pw_hopper_triangles();
    assert_eq!(m.tris.len(), want.len());
    for (a, b) in m.tris.iter().zip(&want) {
        for k in 0..3 {
            // STL stores f32: 1e-8 m covers its rounding at 0.2 m.
            assert!((a[k] - b[k]).norm() < 1e-8, "{a:?} vs {b:?}");
        }
    }
}

/// The minimal scene (a 10 mm glass ball) with its floor as the given wall text.
fn ball_scene(dir: &Path, floor: &str, engine: &str, velocity: [f64; 3], time_s: f64) -> Scene {
    let text = std::fs::read_to_string(root().join("tests/scenes/good/minimal.ron")).unwrap();
    let text = text
        .replace(
            r#"walls: [ Plane(name: "floor", material: "glass", point: (0.0, 0.0, 0.0), normal: (0.0, 0.0, 1.0)) ],"#,
            &format!("walls: [ {floor} ],"),
        )
        .replace(
            "velocity: (0.0, 0.0, -1.0)",
            &format!("velocity: ({}, {}, {})", velocity[0], velocity[1], velocity[2]),
        )
        .replace("Run(time: 0.01)", &format!("Run(time: {time_s})"))
        .replace(r#"name: "minimal","#, &format!(r#"name: "minimal", engine: {engine},"#));
    let path = dir.join("ball.ron");
    std::fs::write(&path, &text).unwrap();
    scene::load(&path).unwrap_or_else(|e| panic!("{e}"))
}

/// A 0.4 m square floor at z = 0 of 8 x 8 cells, two triangles each.
fn floor_stl(dir: &Path) -> PathBuf {
    let mut tris = vec![];
    let n = 8;
    let h = 0.4 / n as f64;
    for i in 0..n {
        for j in 0..n {
            let p = |a: usize, b: usize| V3::new(-0.2 + a as f64 * h, -0.2 + b as f64 * h, 0.0);
            tris.push([p(i, j), p(i + 1, j), p(i + 1, j + 1)]);
            tris.push([p(i, j), p(i + 1, j + 1), p(i, j + 1)]);
        }
    }
    let path = dir.join("floor.stl");
    mesh::write_stl(&path, &tris).unwrap();
    path
}

fn final_state(s: &Scene) -> ([f64; 3], [f64; 3]) {
    let o = run(s, &RunOptions { quiet: true, ..Default::default() }).unwrap_or_else(|e| panic!("{e}"));
    let p = &o.summary.particles.unwrap()[0];
    (p.position, p.velocity)
}

#[test]
fn a_ball_bounces_and_slides_on_a_mesh_floor_as_on_the_analytic_plane_on_both_engines() {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("mesh-floor");
    std::fs::create_dir_all(&dir).unwrap();
    let stl = floor_stl(&dir);
    let plane = r#"Plane(name: "floor", material: "glass", point: (0.0, 0.0, 0.0), normal: (0.0, 0.0, 1.0))"#;
    let mesh = format!(r#"Mesh(name: "floor", material: "glass", file: "{}")"#, stl.display());
    for engine in ["Sphere", "Rapier"] {
        // Head-on bounce, then an oblique impact that slides and rolls across several triangle
        // edges (0.4 m/s for 0.2 s: 5 cells of 50 mm).
        for (v, t) in [([0.0, 0.0, -1.0], 0.01), ([0.4, 0.13, -1.0], 0.2)] {
            let (xa, va) = final_state(&ball_scene(&dir, plane, engine, v, t));
            let (xm, vm) = final_state(&ball_scene(&dir, &mesh, engine, v, t));
            // The same face contact: the same law, distance and normal, so the same state up to
            // rounding; edges crossed reset the tangential spring (1e-6 m/s covers it: the ball
            // rolls without slip by then, and the spring is small).
            for k in 0..3 {
                assert!((xa[k] - xm[k]).abs() < 1e-7, "{engine} {v:?}: position {xa:?} vs {xm:?}");
                assert!((va[k] - vm[k]).abs() < 1e-6, "{engine} {v:?}: velocity {va:?} vs {vm:?}");
            }
        }
    }
}

/// Fines' discharge curve of a run, and its mass balance checked.
fn discharge_of(path: &Path, seed_offset: u64) -> hopper_dem::measure::Discharge {
    let base = scene::load(path).unwrap_or_else(|e| panic!("{e}"));
    let v = hopper_dem::study::compare::Variant {
        label: "small".into(),
        shapes: vec![("*".into(), "sphere".into())],
        engine: hopper_dem::scene::schema::EngineChoice::Sphere,
    };
    let root = Path::new(env!("CARGO_TARGET_TMPDIR")).join("mesh-hopper");
    let mut s = hopper_dem::study::compare::variant_scene(&base, &v, &root, 0.05).unwrap();
    if seed_offset > 0 {
        let mut f = s.file.clone();
        f.seed += seed_offset;
        s = scene::from_file(&s.path, f).unwrap();
    }
    let o = run(&s, &RunOptions { quiet: true, ..Default::default() }).unwrap_or_else(|e| panic!("{e}"));
    let m = &o.summary.mass_balance;
    assert_eq!((m.escaped, m.in_bin, m.discharged), (0, 0, m.inserted), "{}: {m:?}", path.display());
    o.summary.discharge.unwrap()
}

#[test]
fn the_mesh_hopper_discharges_as_the_analytic_one_within_the_seed_scatter() {
    let analytic = root().join("scenes/pw-hopper-reduced.ron");
    let a = discharge_of(&analytic, 0);
    let b = discharge_of(&analytic, 1);
    let m = discharge_of(&root().join("scenes/pw-hopper-reduced-stl.ron"), 0);
    let rms = |x, y| (0..3).map(|c| hopper_dem::study::compare::curve_rms(x, y, c)).sum::<f64>() / 3.0;
    let (mesh_vs, seed_vs) = (rms(&a, &m), rms(&a, &b));
    eprintln!("discharge RMS: mesh vs analytic {mesh_vs:.4}, analytic seed 1 vs seed 2 {seed_vs:.4}");
    // At 5% of the charge (921 particles, 20 samples of 46) a flowing charge is chaotic: the
    // mesh's 7 um smaller radius and its facets give another realisation, as another seed does.
    // The tolerance is that scatter, with a factor 2 for the scatter of the scatter.
    assert!(mesh_vs <= 2.0 * seed_vs.max(0.02), "mesh {mesh_vs:.4} vs seed scatter {seed_vs:.4}");
}
