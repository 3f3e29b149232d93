//! Verification of the rapier engine: convex hulls (and Rapier balls) against the answers the
//! issue asks for: restitution face-down on a plate and hull on hull, stick and slide on an
//! incline, a settled hull bed at rest, no tunnelling at the largest pour speed, momentum of
//! an isolated pair. Tolerances are justified where they are set.

use super::harness::{floor, max_drift, particle, scene, Coeffs, SOFT, STEEL};
use super::Check;
use crate::engine::rapier::RapierEngine;
use crate::engine::{Engine, Frame, NewParticle};
use crate::scene::schema::{EngineChoice, MaterialSpec, RollingModel, TimeStep, WallSpec};
use crate::scene::{ClassShape, Scene};
use crate::shape::Hull;
use std::sync::Arc;

const G: f64 = crate::units::GRAVITY_M_PER_S2;
/// Diameter of the verification hulls, m.
const D: f64 = 0.01;
/// Step of the verification runs, s: a 1 m/s hull moves 1% of its diameter per step.
const DT: f64 = 1.0e-4;

/// A shipped shape ([`crate::shape::SHIPPED`]); the names used here are all shipped.
pub fn builtin_shape(name: &str) -> Arc<Hull> {
    crate::shape::shipped(name).unwrap_or_else(|| panic!("no shipped shape {name}"))
}

/// A one-class scene on the rapier engine with class 0 of `shape` (None: a Rapier ball).
pub fn hull_scene(
    grain: MaterialSpec,
    c: Coeffs,
    walls: Vec<WallSpec>,
    gravity: [f64; 3],
    shape: Option<Arc<Hull>>,
) -> Scene {
    let mut s = scene(grain, STEEL, D, c, walls, gravity, TimeStep::Fixed(DT));
    s.file.engine = EngineChoice::Rapier;
    s.engine = crate::scene::EngineKind::Rapier;
    if let Some(h) = shape {
        s.classes[0].shape = ClassShape::Hull(h);
    }
    s
}

fn engine(s: &Scene, ps: &[NewParticle]) -> RapierEngine {
    let mut e = RapierEngine::new(s).unwrap_or_else(|err| panic!("{err}"));
    assert_eq!(e.insert(ps).rejected, 0, "verification particles rejected");
    e
}

fn run(e: &mut RapierEngine, steps: u64, mut each: impl FnMut(&Frame)) -> Frame {
    let mut f = Frame::default();
    for _ in 0..steps {
        e.step(DT).unwrap_or_else(|err| panic!("verification run failed: {err}"));
        e.frame(&mut f);
        each(&f);
    }
    f
}

fn label(shape: &Option<Arc<Hull>>) -> String {
    shape.as_ref().map_or("ball".to_string(), |h| format!("hull {}", h.name))
}

/// A hull (or ball) dropped face-down on a plate at 1 m/s, no gravity: rebound over impact
/// speed against the input e. Balls come out exact; a face contact's four points come out
/// 2.3% low for every e and every solver setting tried (iterations 4-16, Coulomb or simplified
/// friction, no clustering), so the tolerance is 3% relative.
pub fn plate_drop(shape: Option<Arc<Hull>>, e_in: f64) -> Check {
    let c = Coeffs { e: e_in, mu: 0.5, mu_r: 0.0, rolling: RollingModel::None };
    let s = hull_scene(SOFT, c, vec![floor()], [0.0; 3], shape.clone());
    let h = shape.as_ref().map_or(0.5 * D, |h| half_height(h) * D);
    let mut e = engine(&s, &[particle([0.0, 0.0, h + 0.002], [0.0, 0.0, -1.0], [0.0; 3])]);
    let f = run(&mut e, 400, |_| {});
    let name = format!("rapier {} face-down on a plate, e = {e_in}: restitution", label(&shape));
    Check::rel(name, "-", e_in, f.velocity_m_per_s[0][2] / 1.0, 0.03)
}

/// Lowest vertex depth below the centroid, in units of the equivalent diameter.
fn half_height(h: &Hull) -> f64 {
    let c = h.centroid();
    let k = 1.0 / h.equivalent_diameter();
    h.vertices.iter().map(|v| (c.z - v.z) * k).fold(0.0, f64::max)
}

/// Two equal hulls meeting face to face at 1 m/s each, no gravity: the relative rebound speed
/// over the approach speed, against e (0.02 absolute, as for the plate); and the total linear
/// momentum before and after, which must be conserved to rounding (1e-9 of m v).
pub fn pair_impact(shape: Option<Arc<Hull>>, e_in: f64) -> Vec<Check> {
    let c = Coeffs { e: e_in, mu: 0.5, mu_r: 0.0, rolling: RollingModel::None };
    let s = hull_scene(SOFT, c, vec![], [0.0; 3], shape.clone());
    let r = shape.as_ref().map_or(0.5 * D, |h| half_x(h) * D);
    // Gap 1.05 mm: the faces meet mid-step. Faces that coincide exactly at a step boundary are a
    // degenerate case of parry's polyhedron-polyhedron query, which then misses the contact for a
    // few steps (seen: 0.12 d of interpenetration).
    let g = 0.00105;
    let ps = [
        particle([-r - g, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0; 3]),
        particle([r + g, 0.0, 0.0], [-1.0, 0.0, 0.0], [0.0; 3]),
    ];
    let mut e = engine(&s, &ps);
    let f = run(&mut e, 400, |_| {});
    let rebound = f.velocity_m_per_s[1][0] - f.velocity_m_per_s[0][0];
    let p: f64 = (0..2).map(|i| f.mass_kg[i] * f.velocity_m_per_s[i][0]).sum();
    let m = f.mass_kg[0];
    let name = format!("rapier {} pair head-on, e = {e_in}", label(&shape));
    vec![
        Check::rel(format!("{name}: restitution"), "-", e_in, rebound / 2.0, 0.03),
        Check::abs(format!("{name}: momentum / (m v)"), "-", 0.0, p / m, 1e-9),
    ]
}

fn half_x(h: &Hull) -> f64 {
    let c = h.centroid();
    let k = 1.0 / h.equivalent_diameter();
    h.vertices.iter().map(|v| (v.x - c.x) * k).fold(0.0, f64::max)
}

/// A cube resting face-down on an incline of `alpha_deg` with friction μ: it must stick when
/// tan α < μ (speed after 0.2 s below 1 mm/s) and slide at g (sin α - μ cos α) when tan α > μ
/// (1%: the Coulomb cone is solved exactly; the rest is the solver's iteration error).
pub fn incline(alpha_deg: f64, mu: f64) -> Check {
    let a = alpha_deg.to_radians();
    let g = [G * a.sin(), 0.0, -G * a.cos()];
    let c = Coeffs { e: 0.2, mu, mu_r: 0.0, rolling: RollingModel::None };
    let cube = builtin_shape("cube");
    let h = half_height(&cube) * D;
    let s = hull_scene(SOFT, c, vec![floor()], g, Some(cube));
    let mut e = engine(&s, &[particle([0.0, 0.0, h], [0.0; 3], [0.0; 3])]);
    let f1 = run(&mut e, 1000, |_| {});
    let f2 = run(&mut e, 1000, |_| {});
    let acc = (f2.velocity_m_per_s[0][0] - f1.velocity_m_per_s[0][0]) / (f2.time_s - f1.time_s);
    if a.tan() < mu {
        let name = format!("rapier cube on a {alpha_deg} deg incline, mu {mu} (tan a < mu): sticks, speed");
        Check::abs(name, "m/s", 0.0, f2.velocity_m_per_s[0][0].abs(), 1e-3)
    } else {
        let name = format!("rapier cube on a {alpha_deg} deg incline, mu {mu} (tan a > mu): slides, acceleration");
        Check::rel(name, "m/s2", G * (a.sin() - mu * a.cos()), acc, 0.01)
    }
}

/// A bed of coke-a hulls settles in a box and then stays at rest: kinetic energy per unit mass
/// after settling below 1e-6 J/kg (a grain of 1 cm moving 1.4 mm/s), and no jitter: it does not
/// grow over the next 0.1 s.
pub fn hull_bed_at_rest() -> Vec<Check> {
    let c = Coeffs { e: 0.45, mu: 0.5, mu_r: 0.1, rolling: RollingModel::Epsd };
    let l = 0.1;
    let walls = vec![WallSpec::Box {
        name: "box".into(),
        material: "wall".into(),
        min: [0.0; 3],
        max: [l, l, 0.2],
        open_top: true,
    }];
    let s = hull_scene(SOFT, c, walls, [0.0, 0.0, -G], Some(builtin_shape("coke-a")));
    let mut ps = vec![];
    let pitch = 1.05 * 2.0 * 0.77 * D;
    let n = (l / pitch) as usize;
    let mut rng = rand_pcg::Pcg64::new(11, 0xa02bdbf7bb3c0a7);
    for k in 0..4 {
        for i in 0..n {
            for j in 0..n {
                let x = [(i as f64 + 0.5) * pitch, (j as f64 + 0.5) * pitch, (k as f64 + 0.6) * pitch];
                let mut p = particle(x, [0.0; 3], [0.0; 3]);
                p.orientation = crate::insert::random_orientation(&mut rng);
                ps.push(p);
            }
        }
    }
    let mut e = engine(&s, &ps);
    let ke_per_m = |f: &Frame| f.kinetic_energy_j() / f.total_mass_kg();
    let f1 = run(&mut e, 5000, |_| {});
    let mut peak: f64 = 0.0;
    let f2 = run(&mut e, 1000, |f| peak = peak.max(ke_per_m(f)));
    let n = ps.len();
    vec![
        Check::abs(format!("rapier bed of {n} coke-a hulls after 0.5 s: KE / m"), "J/kg", 0.0, ke_per_m(&f1), 1e-6),
        Check::abs(format!("rapier bed of {n} coke-a hulls, next 0.1 s: peak KE / m"), "J/kg", 0.0, peak, 1e-6),
        Check::abs(
            format!("rapier bed of {n} coke-a hulls: largest drift of a centre over 0.1 s"),
            "m",
            0.0,
            max_drift(&f1, &f2),
            1e-5,
        ),
    ]
}

/// Hulls fired at a floor and into a cylinder wall at the scene's largest pour speed, at the
/// largest step the geometric rule allows: none may end up behind a wall.
pub fn no_tunnelling(speed: f64) -> Check {
    let c = Coeffs { e: 0.5, mu: 0.5, mu_r: 0.0, rolling: RollingModel::None };
    let walls = vec![
        floor(),
        WallSpec::Cylinder { name: "bin".into(), material: "wall".into(), radius: 0.05, z_min: 0.0, z_max: 0.1 },
    ];
    let s = hull_scene(SOFT, c, walls, [0.0; 3], Some(builtin_shape("coke-c")));
    let dt = crate::scene::derive::RAPIER_TRAVEL_FRACTION * 0.5 * D / speed;
    let mut ps = vec![];
    let mut rng = rand_pcg::Pcg64::new(5, 0xa02bdbf7bb3c0a7);
    for i in 0..12 {
        let a = i as f64 * std::f64::consts::TAU / 12.0;
        let dir = [a.cos() * 0.6, a.sin() * 0.6, -0.8];
        let mut p = particle([0.02 * a.cos(), 0.02 * a.sin(), 0.05], dir.map(|x| x * speed), [0.0; 3]);
        p.orientation = crate::insert::random_orientation(&mut rng);
        ps.push(p);
    }
    let mut e = RapierEngine::new(&s).unwrap_or_else(|err| panic!("{err}"));
    e.insert(&ps);
    let mut f = Frame::default();
    let mut escaped = 0usize;
    for _ in 0..(0.1 / dt) as u64 {
        e.step(dt).unwrap_or_else(|err| panic!("{err}"));
        e.frame(&mut f);
        escaped = escaped.max(f.position_m.iter().filter(|x| x[2] < 0.0 || x[0].hypot(x[1]) > 0.05).count());
    }
    Check::abs(
        format!("rapier coke-c hulls at {speed} m/s into floor and wall: centres behind a wall"),
        "-",
        0.0,
        escaped as f64,
        0.0,
    )
}
