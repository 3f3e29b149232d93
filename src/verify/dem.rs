//! Verification of the rapier engine's DEM law (`contact: Dem`): the same sphere scenes on both
//! engines (one law, one integrator: they must agree to round-off), and convex hulls against
//! the analytic answers (restitution of face, edge and vertex impacts and a straight rebound,
//! Hertz contact duration of a vertex, incline stick and slide, momentum of a pair, no rocking,
//! a bed at rest, an elastic hull gas). Tolerances are justified where they are set.

use super::harness::{closed_box, floor, max_drift, particle, scene, scene_file, scene_of, Coeffs, SOFT, STEEL};
use super::hulls::builtin_shape;
use super::Check;
use crate::engine::rapier::dem::DemEngine;
use crate::engine::sphere::SphereEngine;
use crate::engine::{Engine, Frame, NewParticle, StepStats};
use crate::material::mixing::effective_youngs_modulus;
use crate::material::normal::hertz_contact_duration_s;
use crate::material::Material;
use crate::scene::schema::{EngineChoice, HullOverlap, MaterialSpec, RollingModel, TimeStep, TwistingModel, WallSpec};
use crate::scene::{ClassShape, EngineKind, Scene};
use crate::shape::Hull;
use std::sync::Arc;

const G: f64 = crate::units::GRAVITY_M_PER_S2;
/// Diameter of the verification hulls, m.
pub(super) const D: f64 = 0.01;

/// The scene on the rapier engine with the DEM law, class 0 made of `shape` if given.
pub(super) fn on_rapier(mut s: Scene, shape: Option<Arc<Hull>>) -> Scene {
    s.file.engine = EngineChoice::Rapier;
    s.engine = EngineKind::Rapier;
    if let Some(h) = shape {
        s.classes[0].shape = ClassShape::Hull(h);
    }
    s
}

pub(super) fn dem(s: &Scene, ps: &[NewParticle]) -> DemEngine {
    let mut e = DemEngine::new(s).unwrap_or_else(|err| panic!("{err}"));
    assert_eq!(e.insert(ps).rejected, 0, "verification particles rejected");
    e
}

/// Steps `e` `n` times, calling `each` after every step; returns the last frame.
pub(super) fn run(e: &mut dyn Engine, dt: f64, n: u64, mut each: impl FnMut(&Frame, &StepStats)) -> Frame {
    let mut f = Frame::default();
    for _ in 0..n {
        let st = e.step(dt).unwrap_or_else(|err| panic!("verification run failed: {err}"));
        e.frame(&mut f);
        each(&f, &st);
    }
    f
}

/// Largest difference between two frames of the same particles: positions over `d`,
/// velocities over `v`, angular velocities over `v / (d / 2)`.
fn frame_difference(a: &Frame, b: &Frame, d: f64, v: f64) -> f64 {
    let diff = |x: &[f64; 3], y: &[f64; 3]| (0..3).map(|k| (x[k] - y[k]).powi(2)).sum::<f64>().sqrt();
    (0..a.len())
        .map(|i| {
            let dx = diff(&a.position_m[i], &b.position_m[i]) / d;
            let dv = diff(&a.velocity_m_per_s[i], &b.velocity_m_per_s[i]) / v;
            let dw = diff(&a.angular_velocity_rad_per_s[i], &b.angular_velocity_rad_per_s[i]) * 0.5 * d / v;
            dx.max(dv).max(dw)
        })
        .fold(0.0, f64::max)
}

/// One placed scene on both engines, compared step by step: the largest difference over the
/// run, in units of the diameter and of the scene's speed `v`. Both engines evaluate ball pairs
/// and ball-wall contacts with the same kernel and integrate the same way; they differ only in
/// the order forces are summed, so the difference is round-off (1e-16) amplified by the
/// contacts, well below the 1e-6 the engines must agree to.
pub(super) fn equivalent(name: &str, s: Scene, ps: &[NewParticle], steps: u64, v: f64) -> Check {
    let d = s.classes[0].diameter_m;
    let mut sphere = SphereEngine::new(&s).unwrap_or_else(|err| panic!("{err}"));
    sphere.insert(ps);
    let r = on_rapier(s.clone(), None);
    let mut rapier = dem(&r, ps);
    let (mut fa, mut fb) = (Frame::default(), Frame::default());
    let mut worst = 0.0f64;
    let mut contacts = 0;
    for _ in 0..steps {
        let a = sphere.step(s.dt_s).unwrap_or_else(|e| panic!("{e}"));
        let b = rapier.step(s.dt_s).unwrap_or_else(|e| panic!("{e}"));
        contacts += a.contacts.min(b.contacts);
        sphere.frame(&mut fa);
        rapier.frame(&mut fb);
        worst = worst.max(frame_difference(&fa, &fb, d, v));
    }
    assert!(contacts > 0, "{name}: no contact in the equivalence run");
    Check::abs(format!("sphere vs rapier (DEM law), {name}: largest state difference"), "-", 0.0, worst, 1e-6)
}

/// The placed verification scenes, each on both engines.
pub fn equivalence() -> Vec<Check> {
    let rough = |rolling| Coeffs { e: 0.45, mu: 0.5, mu_r: 0.2, rolling };
    let dt = TimeStep::RayleighFraction(0.1);
    let d = D;
    let r = 0.5 * d;
    let mut out = vec![];
    // Head-on and glancing impact of two balls, with friction and rolling resistance.
    let s = scene(SOFT, STEEL, d, rough(RollingModel::Cdt), vec![], [0.0; 3], dt);
    let ps = [
        particle([-r - 1e-4, 0.0, 0.0], [0.5, 0.0, 0.0], [0.0, 30.0, 0.0]),
        particle([r + 1e-4, 0.3 * r, 0.0], [-0.5, 0.0, 0.0], [0.0; 3]),
    ];
    let steps = (0.01 / s.dt_s) as u64;
    out.push(equivalent("glancing ball pair (CDT)", s, &ps, steps, 1.0));
    // Oblique wall impact in the sliding regime, with backspin.
    let s = scene(SOFT, STEEL, d, rough(RollingModel::Epsd), vec![floor()], [0.0, 0.0, -G], dt);
    let ps = [particle([0.0, 0.0, r + 1e-4], [0.8, 0.0, -0.6], [0.0, -50.0, 0.0])];
    let steps = (0.05 / s.dt_s) as u64;
    out.push(equivalent("oblique wall impact (EPSD)", s, &ps, steps, 1.0));
    // Rolling to rest on a floor, and rolling down an incline.
    let s = scene(SOFT, STEEL, d, rough(RollingModel::Cdt), vec![floor()], [0.0, 0.0, -G], dt);
    let ps = [particle([0.0, 0.0, r], [0.3, 0.0, 0.0], [0.0, 0.3 / r, 0.0])];
    let steps = (0.1 / s.dt_s) as u64;
    out.push(equivalent("rolling on a floor (CDT)", s, &ps, steps, 0.3));
    let a = 30f64.to_radians();
    let s = scene(SOFT, STEEL, d, rough(RollingModel::Epsd), vec![floor()], [G * a.sin(), 0.0, -G * a.cos()], dt);
    let steps = (0.1 / s.dt_s) as u64;
    out.push(equivalent("incline of 30 deg (EPSD)", s, &[particle([0.0, 0.0, r], [0.0; 3], [0.0; 3])], steps, 1.0));
    // A small bed falling into a box corner: many simultaneous ball and wall contacts.
    let walls = vec![WallSpec::Box {
        name: "box".into(),
        material: "wall".into(),
        min: [0.0; 3],
        max: [0.03, 0.03, 0.1],
        open_top: true,
    }];
    let s = scene(SOFT, STEEL, d, rough(RollingModel::Epsd), walls, [0.0, 0.0, -G], dt);
    let mut ps = vec![];
    for k in 0..3 {
        for j in 0..2 {
            for i in 0..2 {
                let off = if k % 2 == 0 { 0.0 } else { 0.3 * r };
                ps.push(particle(
                    [
                        r * 1.2 + i as f64 * 2.3 * r + off,
                        r * 1.2 + j as f64 * 2.3 * r + off,
                        r * 1.1 + k as f64 * 2.05 * r,
                    ],
                    [0.0; 3],
                    [0.0; 3],
                ));
            }
        }
    }
    let steps = (0.05 / s.dt_s) as u64;
    out.push(equivalent("12 balls falling into a box", s, &ps, steps, 0.5));
    out
}

/// Lowest vertex depth below the centroid in `q`'s orientation, m (hull of diameter `D`).
fn depth_below(h: &Hull, q: &[f64; 4]) -> f64 {
    let c = h.centroid();
    let rot = nalgebra::UnitQuaternion::new_normalize(nalgebra::Quaternion::new(q[0], q[1], q[2], q[3]));
    let k = D / h.equivalent_diameter();
    h.vertices.iter().map(|v| -rot.transform_vector(&(v - c)).z * k).fold(0.0, f64::max)
}

/// Largest distance of a vertex from the centroid, m (the rim of a spin), at diameter `D`.
pub(super) fn circumradius(h: &Hull) -> f64 {
    h.circumradius() * (D / h.equivalent_diameter())
}

/// The cube's orientations that put a face, an edge and a vertex straight below its centre.
fn cube_landing(which: &str) -> [f64; 4] {
    let q = match which {
        "face" => nalgebra::UnitQuaternion::identity(),
        "edge" => nalgebra::UnitQuaternion::from_axis_angle(&nalgebra::Vector3::x_axis(), std::f64::consts::FRAC_PI_4),
        _ => nalgebra::UnitQuaternion::rotation_between(
            &nalgebra::Vector3::new(-1.0, -1.0, -1.0),
            &-nalgebra::Vector3::z(),
        )
        .expect("not opposite"),
    };
    [q.w, q.i, q.j, q.k]
}

/// A step that resolves the Hertz contact of a hull of diameter D at 1 m/s: 1/200 of the
/// vertex contact's duration, and at most a tenth of the Rayleigh step.
fn hull_dt(s: &Scene) -> f64 {
    let tc = vertex_contact_s(s, 1.0);
    (tc / 200.0).min(0.1 * s.limit.rayleigh_s)
}

/// Hertz duration of a single-point impact of a hull of diameter D (R* the equivalent-volume
/// radius, m* its mass) on a steel plate at `v`, s.
fn vertex_contact_s(s: &Scene, v: f64) -> f64 {
    let mat = |m: &MaterialSpec| Material {
        density_kg_per_m3: m.density,
        shear_modulus_pa: m.shear_modulus,
        poisson: m.poisson,
    };
    let es = effective_youngs_modulus(&mat(&SOFT), &mat(&STEEL));
    hertz_contact_duration_s(es, 0.5 * D, s.classes[0].mass_kg, v)
}

/// The cube dropped on a plate at 1 m/s with a face, an edge or a vertex straight below its
/// centre, no gravity. The rebound must be at the input e: the law is calibrated so that a
/// Hertz contact rebounds at e for any stiffness, and a symmetric landing is one such contact
/// (the points share the mass in proportion to their stiffness); 0.02 absolute allows for the
/// step (1/200 of the contact). It must rebound straight: sideways speed and the rim speed of
/// any spin below 1% of the impact speed (a symmetric law leaves none; round-off does).
pub fn cube_drop(which: &str, e_in: f64) -> Vec<Check> {
    let c = Coeffs { e: e_in, mu: 0.5, mu_r: 0.0, rolling: RollingModel::None };
    let cube = builtin_shape("cube");
    let base = scene(SOFT, STEEL, D, c, vec![floor()], [0.0; 3], TimeStep::RayleighFraction(0.1));
    let dt = hull_dt(&base);
    let s = on_rapier(base, Some(cube.clone()));
    let q = cube_landing(which);
    let mut p = particle([0.0, 0.0, depth_below(&cube, &q) + 1e-4], [0.0, 0.0, -1.0], [0.0; 3]);
    p.orientation = q;
    let mut e = dem(&s, &[p]);
    let steps = (4.0 * vertex_contact_s(&s, 1.0) / dt) as u64 + (2e-4 / dt) as u64;
    let f = run(&mut e, dt, steps, |_, _| {});
    let v = f.velocity_m_per_s[0];
    let w = f.angular_velocity_rad_per_s[0];
    let side = v[0].hypot(v[1]) + (w[0] * w[0] + w[1] * w[1] + w[2] * w[2]).sqrt() * circumradius(&cube);
    let name = format!("rapier (DEM) cube {which}-down on a plate, e = {e_in}");
    vec![
        Check::abs(format!("{name}: restitution"), "-", e_in, v[2], 0.02),
        Check::abs(format!("{name}: sideways + rim speed / impact speed"), "-", 0.0, side, 0.01),
    ]
}

/// The cube landing elastically on a vertex: one contact point, so a Hertz impact of R* the
/// equivalent-volume radius and m* the cube's mass. Its duration, counted in steps of 1/200 of
/// it, must match Hertz within 1% (half a step at each end is 0.5%).
pub fn vertex_contact_duration() -> Check {
    let cube = builtin_shape("cube");
    let base = scene(SOFT, STEEL, D, Coeffs::ELASTIC, vec![floor()], [0.0; 3], TimeStep::RayleighFraction(0.1));
    let dt = hull_dt(&base);
    let s = on_rapier(base, Some(cube.clone()));
    let q = cube_landing("vertex");
    let mut p = particle([0.0, 0.0, depth_below(&cube, &q) + 1e-4], [0.0, 0.0, -1.0], [0.0; 3]);
    p.orientation = q;
    let mut e = dem(&s, &[p]);
    let tc = vertex_contact_s(&s, 1.0);
    let mut touching = 0u64;
    run(&mut e, dt, (3.0 * tc / dt) as u64, |_, st| touching += (st.contacts > 0) as u64);
    Check::rel(
        "rapier (DEM) cube vertex impact: contact duration vs Hertz (R* = R_eq)".into(),
        "s",
        tc,
        touching as f64 * dt,
        0.01,
    )
}

/// Linear momentum (kg m/s) and angular momentum about the origin (kg m²/s) of a frame whose
/// bodies have isotropic inertia (balls, cubes), so that a spin's angular momentum is I ω.
pub(super) fn momentum(f: &Frame) -> (nalgebra::Vector3<f64>, nalgebra::Vector3<f64>) {
    let (mut p, mut l) = (nalgebra::Vector3::zeros(), nalgebra::Vector3::zeros());
    for i in 0..f.len() {
        let v = nalgebra::Vector3::from(f.velocity_m_per_s[i]) * f.mass_kg[i];
        p += v;
        l += nalgebra::Vector3::from(f.position_m[i]).cross(&v)
            + nalgebra::Vector3::from(f.angular_velocity_rad_per_s[i]) * f.inertia_kg_m2[i];
    }
    (p, l)
}

/// Two cubes meeting face to face at 1 m/s each, aligned: the relative rebound against e, as
/// for the plate (0.02). Offset sideways by a fifth of their size, so that the impact turns
/// them: linear and angular momentum of the pair, which the law conserves to round-off (the
/// forces and torques on the two are equal and opposite about each contact point): 1e-9 of
/// m v and of m v D.
pub fn cube_pair(e_in: f64) -> Vec<Check> {
    let c = Coeffs { e: e_in, mu: 0.5, mu_r: 0.1, rolling: RollingModel::Cdt };
    let cube = builtin_shape("cube");
    let base = scene(SOFT, STEEL, D, c, vec![], [0.0; 3], TimeStep::RayleighFraction(0.1));
    let dt = hull_dt(&base);
    let s = on_rapier(base, Some(cube.clone()));
    let half = 0.5 * 0.806 * D;
    let steps = (6.0 * vertex_contact_s(&s, 1.0) / dt) as u64;
    let pair = |offset: f64| {
        [
            particle([-half - 1e-4, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0; 3]),
            particle([half + 1e-4, offset, 0.0], [-1.0, 0.0, 0.0], [0.0; 3]),
        ]
    };
    let mut e = dem(&s, &pair(0.0));
    let f = run(&mut e, dt, steps, |_, _| {});
    let rebound = f.velocity_m_per_s[1][0] - f.velocity_m_per_s[0][0];
    let mut e = dem(&s, &pair(0.2 * D));
    let f0 = run(&mut e, dt, 1, |_, _| {});
    let (p0, l0) = momentum(&f0);
    let f1 = run(&mut e, dt, steps, |_, _| {});
    let (p1, l1) = momentum(&f1);
    let turned = f1.angular_velocity_rad_per_s[0].iter().map(|w| w.abs()).fold(0.0, f64::max);
    assert!(turned > 1.0, "the offset impact should turn the cubes");
    let m = f.mass_kg[0];
    vec![
        Check::abs(
            format!("rapier (DEM) cube pair face to face, e = {e_in}: restitution"),
            "-",
            e_in,
            rebound / 2.0,
            0.02,
        ),
        Check::abs(
            format!("rapier (DEM) cube pair, offset impact, e = {e_in}: change of momentum / (m v)"),
            "-",
            0.0,
            (p1 - p0).norm() / m,
            1e-9,
        ),
        Check::abs(
            format!("rapier (DEM) cube pair, offset impact, e = {e_in}: change of angular momentum / (m v D)"),
            "-",
            0.0,
            (l1 - l0).norm() / (m * D),
            1e-9,
        ),
    ]
}

/// A cube resting face-down on an incline of `alpha_deg` with friction μ: it must stick when
/// tan α < μ (speed after 0.2 s below 1 mm/s: the tangential spring only creeps elastically)
/// and slide at g (sin α - μ cos α) when tan α > μ (1%: sliding at the Coulomb cap is exact;
/// what is left is the settling of the four corner forces as the cube leans downhill).
pub fn incline(alpha_deg: f64, mu: f64) -> Check {
    let a = alpha_deg.to_radians();
    let c = Coeffs { e: 0.2, mu, mu_r: 0.0, rolling: RollingModel::None };
    let cube = builtin_shape("cube");
    let g = [G * a.sin(), 0.0, -G * a.cos()];
    let base = scene(SOFT, STEEL, D, c, vec![floor()], g, TimeStep::RayleighFraction(0.1));
    let dt = 0.1 * base.limit.rayleigh_s;
    let s = on_rapier(base, Some(cube.clone()));
    let q = cube_landing("face");
    let mut p = particle([0.0, 0.0, depth_below(&cube, &q)], [0.0; 3], [0.0; 3]);
    p.orientation = q;
    let mut e = dem(&s, &[p]);
    let f1 = run(&mut e, dt, (0.1 / dt) as u64, |_, _| {});
    let f2 = run(&mut e, dt, (0.1 / dt) as u64, |_, _| {});
    let acc = (f2.velocity_m_per_s[0][0] - f1.velocity_m_per_s[0][0]) / (f2.time_s - f1.time_s);
    if a.tan() < mu {
        let name = format!("rapier (DEM) cube on a {alpha_deg} deg incline, mu {mu} (tan a < mu): sticks, speed");
        Check::abs(name, "m/s", 0.0, f2.velocity_m_per_s[0][0].abs(), 1e-3)
    } else {
        let name =
            format!("rapier (DEM) cube on a {alpha_deg} deg incline, mu {mu} (tan a > mu): slides, acceleration");
        Check::rel(name, "m/s2", G * (a.sin() - mu * a.cos()), acc, 0.01)
    }
}

/// A tilted cube dropped on a plate: it must settle on a face and stop rocking. Kinetic energy
/// per mass after 0.5 s below 1e-6 J/kg (a 1 cm grain at 1.4 mm/s), and its peak over the next
/// 0.1 s below that too (no rocking that goes on).
pub fn no_rocking() -> Vec<Check> {
    let c = Coeffs { e: 0.45, mu: 0.5, mu_r: 0.1, rolling: RollingModel::Epsd };
    let cube = builtin_shape("cube");
    let base = scene(SOFT, STEEL, D, c, vec![floor()], [0.0, 0.0, -G], TimeStep::RayleighFraction(0.1));
    let dt = 0.1 * base.limit.rayleigh_s;
    let s = on_rapier(base, Some(cube.clone()));
    let q = nalgebra::UnitQuaternion::from_euler_angles(0.35, 0.2, 0.1);
    let q = [q.w, q.i, q.j, q.k];
    let mut p = particle([0.0, 0.0, depth_below(&cube, &q) + 0.002], [0.1, 0.0, 0.0], [0.0; 3]);
    p.orientation = q;
    let mut e = dem(&s, &[p]);
    let ke = |f: &Frame| f.kinetic_energy_j() / f.total_mass_kg();
    let f1 = run(&mut e, dt, (0.5 / dt) as u64, |_, _| {});
    let mut peak = 0.0f64;
    run(&mut e, dt, (0.1 / dt) as u64, |f, _| peak = peak.max(ke(f)));
    vec![
        Check::abs(
            "rapier (DEM) tilted cube dropped on a plate, after 0.5 s: KE / m".into(),
            "J/kg",
            0.0,
            ke(&f1),
            1e-6,
        ),
        Check::abs("rapier (DEM) tilted cube on a plate, next 0.1 s: peak KE / m".into(), "J/kg", 0.0, peak, 1e-6),
    ]
}

/// Particles of class 0 on an n x n x `layers` lattice of `pitch` from height `z0`, with random
/// orientations and velocities of about `v` in random directions (seeded).
fn lattice(n: usize, pitch: f64, layers: usize, z0: f64, v: f64, seed: u64) -> Vec<NewParticle> {
    let mut rng = rand_pcg::Pcg64::new(seed as u128, 0xa02bdbf7bb3c0a7);
    let mut ps = vec![];
    for k in 0..layers {
        for j in 0..n {
            for i in 0..n {
                let x = [(i as f64 + 0.5) * pitch, (j as f64 + 0.5) * pitch, z0 + (k as f64 + 0.5) * pitch];
                let dir = crate::insert::random_orientation(&mut rng);
                let vel = [v * (dir[1] - dir[2]), v * (dir[2] - dir[3]), v * (dir[3] - dir[1])];
                let mut p = particle(x, vel, [0.0; 3]);
                p.orientation = crate::insert::random_orientation(&mut rng);
                ps.push(p);
            }
        }
    }
    ps
}

/// Seed of the orientations of [`hull_bed_at_rest`]'s hulls.
pub const BED_SEED: u64 = 11;

/// A bed of 144 coke-a hulls with twisting resistance settles in a box and stays at rest
/// ([`hull_bed_at_rest_of`] on [`BED_SEED`], `twisting_model: Patch`, parry's manifold).
pub fn hull_bed_at_rest() -> Vec<Check> {
    hull_bed_at_rest_of(BED_SEED, TwistingModel::Patch, HullOverlap::Manifold)
}

/// The same bed with the hull pairs on their penetration depth (`hull_overlap: Depth`).
pub fn hull_bed_at_rest_on_the_depth() -> Vec<Check> {
    hull_bed_at_rest_of(BED_SEED, TwistingModel::Patch, HullOverlap::Depth)
}

/// A bed of 144 coke-a hulls, orientations from `seed`, hull pairs on `overlap`, dropped in 4
/// layers into a box, does not creep: the sphere bed's checks ([`super::cases::bed_at_rest`])
/// after the same 1.0 s of settling, over the next 0.2 s the largest displacement of a centre
/// below 1e-4 D and kinetic energy per mass below 1e-8 J/kg at the end and at its peak (no
/// jitter). On parry's manifold with twisting resistance (`Patch`) seeds 1 to 16 all come to
/// rest to round-off (4e-11 D at most); without it (`None`) 14 pass: a hull at its friction and
/// rolling limits still slides and rolls slowly, or one spins on a single vertex, which nothing
/// else resists (`docs/hull-bed-at-rest.md`). On the penetration depth, whose contacts are
/// rounded, all 16 stay within the limits as well (seed 6 at 4.0e-6 D, the others 2.9e-9 D or
/// less; `docs/polyhedral-law-energy.md`).
pub fn hull_bed_at_rest_of(seed: u64, twisting: TwistingModel, overlap: HullOverlap) -> Vec<Check> {
    let c = Coeffs { e: 0.45, mu: 0.5, mu_r: 0.1, rolling: RollingModel::Epsd };
    let l = 0.1;
    let walls = vec![WallSpec::Box {
        name: "box".into(),
        material: "wall".into(),
        min: [0.0; 3],
        max: [l, l, 0.2],
        open_top: true,
    }];
    let coke = builtin_shape("coke-a");
    let mut file = scene_file(SOFT, STEEL, D, c, walls, [0.0, 0.0, -G], TimeStep::RayleighFraction(0.2));
    file.twisting_model = twisting;
    file.hull_overlap = overlap;
    let base = scene_of(file);
    let dt = base.dt_s;
    let s = on_rapier(base, Some(coke));
    let pitch = 1.05 * 2.0 * 0.77 * D;
    let ps = lattice((l / pitch) as usize, pitch, 4, 0.1 * pitch, 0.0, seed);
    let mut e = dem(&s, &ps);
    let ke = |f: &Frame| f.kinetic_energy_j() / f.total_mass_kg();
    let f1 = run(&mut e, dt, (1.0 / dt) as u64, |_, _| {});
    let mut peak = 0.0f64;
    let f2 = run(&mut e, dt, (0.2 / dt) as u64, |f, _| peak = peak.max(ke(f)));
    let moved = max_drift(&f1, &f2);
    let n = ps.len();
    let name = |what: &str| {
        format!(
            "rapier (DEM) bed of {n} coke-a hulls, {overlap:?}, seed {seed}, {twisting:?} twist, after 1.0 s: {what}"
        )
    };
    vec![
        Check::abs(name("largest creep over 0.2 s / D"), "-", 0.0, moved / D, 1e-4),
        Check::abs(name("KE / m at 1.2 s"), "J/kg", 0.0, ke(&f2), 1e-8),
        Check::abs(name("peak KE / m over 0.2 s"), "J/kg", 0.0, peak, 1e-8),
    ]
}

/// Seeds of the elastic hull gases (their orientations).
const GAS_SEEDS: [u64; 5] = [1, 2, 3, 4, 5];

/// The hull gases' step, a fraction of the Rayleigh time.
const GAS_STEP_T_R: f64 = 0.05;

/// Elastic (e = 1, μ = 0) gases of 27 coke-a hulls in a closed box, no gravity, one per seed
/// of their orientations ([`hull_gases_of`] on [`GAS_SEEDS`]), on both overlaps of hull pairs.
/// - On the penetration depth (the default) the law is the exact gradient of a continuously
///   differentiable energy, so what is left is the explicit step's error, which falls as the
///   step squared: each gas within 0.5% (the bound). The five seeds measure -0.11%,
///   -0.01%, -0.07%, -0.18% and -0.05%, -0.08% on average; seeds 1 to 25 (an ignored test)
///   have an RMS of 0.22% at this step, seed 25 at -0.52%, and 0.05% at half of it, none beyond.
/// - On parry's manifold what moves the energy is the two parts described at
///   [`super::dem_pairs::elastic_hull_pairs`], a loss while a manifold keeps its points and the
///   jumps where its points change (most where parry's normal turns within a step), which
///   nearly cancel on average: summed over a few hundred collisions the error is not smaller at
///   a half or a quarter of the step, it differs in sign from seed to seed, and the five seeds
///   measure -0.45%, -0.42%, -0.16%, -0.10% and -0.10%, -0.25% on average; each is held to 1%.
pub fn hull_gases() -> Vec<Check> {
    [
        hull_gases_of(&GAS_SEEDS, HullOverlap::Depth, 1.0, 0.005),
        hull_gases_of(&GAS_SEEDS, HullOverlap::Manifold, 1.0, 0.01),
    ]
    .concat()
}

/// The gases of [`hull_gases`], one per seed of `seeds`, hull pairs on `overlap`, at
/// `step_factor` times their step (0.05 T_R): the total energy after 0.5 s, read at the first
/// step from then on with no contact (so that it is all kinetic), within `each` (relative) of
/// the start for each and within 0.5% on average.
pub fn hull_gases_of(seeds: &[u64], overlap: HullOverlap, step_factor: f64, each: f64) -> Vec<Check> {
    let runs: Vec<(usize, f64, f64)> = seeds.iter().map(|&seed| hull_gas(seed, overlap, step_factor)).collect();
    // The verification step goes unnamed, so that `verify`'s names stay as they were.
    let step = if step_factor == 1.0 { String::new() } else { format!(" at {:.4} T_R", GAS_STEP_T_R * step_factor) };
    let mut out: Vec<Check> = seeds
        .iter()
        .zip(&runs)
        .map(|(seed, (n, e0, e1))| {
            Check::rel(
                format!(
                    "rapier (DEM) elastic gas of {n} coke-a hulls, {overlap:?}{step}, seed {seed}: energy after 0.5 s"
                ),
                "J",
                *e0,
                *e1,
                each,
            )
        })
        .collect();
    let mean = runs.iter().map(|(_, e0, e1)| e1 / e0 - 1.0).sum::<f64>() / runs.len() as f64;
    let name = format!("rapier (DEM) elastic hull gases, {overlap:?}{step}: mean relative energy change");
    out.push(Check::abs(name, "-", 0.0, mean, 0.005));
    out
}

/// The number of hulls, and the energy (J) at the start and, at the first step with no contact
/// after 0.5 s, at the end of an elastic gas of coke-a hulls in a closed box, orientations from
/// `seed`, at `step_factor` times its step.
fn hull_gas(seed: u64, overlap: HullOverlap, step_factor: f64) -> (usize, f64, f64) {
    let (mut e, dt) = hull_gas_engine_of(seed, overlap);
    let dt = dt * step_factor;
    let mut f0 = Frame::default();
    e.frame(&mut f0);
    let e0 = f0.kinetic_energy_j();
    run(&mut e, dt, (0.5 / dt) as u64, |_, _| {});
    let mut end = None;
    run(&mut e, dt, (0.1 / dt) as u64, |f, st| {
        if end.is_none() && st.contacts == 0 {
            end = Some(f.kinetic_energy_j());
        }
    });
    (f0.len(), e0, end.expect("a step without contact after 0.5 s"))
}

/// The elastic gas of [`hull_gases`] at its start, orientations from `seed`: 27 coke-a hulls at
/// 1 m/s in a closed 6 cm box, none touching, no gravity, hull pairs on `overlap`; and its
/// step, s (0.05 T_R).
pub fn hull_gas_engine_of(seed: u64, overlap: HullOverlap) -> (DemEngine, f64) {
    let l = 0.06;
    let walls = vec![closed_box(l)];
    let coke = builtin_shape("coke-a");
    let mut base = scene(SOFT, STEEL, D, Coeffs::ELASTIC, walls, [0.0; 3], TimeStep::RayleighFraction(GAS_STEP_T_R));
    base.file.hull_overlap = overlap;
    let dt = base.dt_s;
    let s = on_rapier(base, Some(coke));
    let ps = lattice(3, l / 3.0, 3, 0.0, 1.0, seed);
    (dem(&s, &ps), dt)
}

/// How an isolated contact of a verification run ended.
pub(super) enum Contact {
    /// The bodies never touched.
    Missed,
    /// They touched and parted; relative change of the kinetic energy from the start to the
    /// first step without contact.
    Parted {
        /// (KE after) / (KE before) - 1.
        energy_change: f64,
    },
    /// They still touched at the end of the run.
    Held,
}

/// Steps `e` by `dt` for at most `seconds` (s) until its bodies, having touched, part.
pub(super) fn one_contact(e: &mut DemEngine, dt: f64, seconds: f64) -> Contact {
    let mut f = Frame::default();
    e.frame(&mut f);
    let e0 = f.kinetic_energy_j();
    let mut touched = false;
    for _ in 0..(seconds / dt) as u64 {
        let st = e.step(dt).unwrap_or_else(|err| panic!("{err}"));
        touched |= st.contacts > 0;
        if touched && st.contacts == 0 {
            e.frame(&mut f);
            return Contact::Parted { energy_change: f.kinetic_energy_j() / e0 - 1.0 };
        }
    }
    if touched {
        Contact::Held
    } else {
        Contact::Missed
    }
}

/// Elastic (e = 1, μ = 0) single impacts of a coke-a hull on a floor at 1 m/s, in `n` random
/// orientations, spins (up to 40 rad/s) and sideways speeds, no gravity: the relative change
/// of the kinetic energy from before to after an impact, at worst within 1% and on average
/// within 1e-4. Each impact's overlaps are continuous functions of the pose (vertices on a
/// plane), so the law is exactly the gradient of its energy and what is left is the
/// integrator's error where the shares of two vertices cross (200 impacts measured 0.49% at
/// worst, 4e-5 on average; a law that shares one force by normalised weights measured 12%).
pub fn elastic_hull_impacts(n: usize) -> Vec<Check> {
    let coke = builtin_shape("coke-a");
    let base = scene(SOFT, STEEL, D, Coeffs::ELASTIC, vec![floor()], [0.0; 3], TimeStep::RayleighFraction(0.05));
    let dt = base.dt_s;
    let s = on_rapier(base, Some(coke.clone()));
    let mut rng = rand_pcg::Pcg64::new(5, 0xa02bdbf7bb3c0a7);
    let (mut worst, mut sum) = (0.0f64, 0.0);
    let reach = circumradius(&coke);
    for _ in 0..n {
        let q = crate::insert::random_orientation(&mut rng);
        let r = crate::insert::random_orientation(&mut rng);
        let mut p = particle([0.0, 0.0, reach + 1e-4], [0.3 * r[1], 0.3 * r[2], -1.0], [40.0 * r[3], 40.0 * r[0], 0.0]);
        p.orientation = q;
        // An impact that misses or never ends counts as NaN, which fails the mean.
        let rel = match one_contact(&mut dem(&s, &[p]), dt, 0.05) {
            Contact::Parted { energy_change } => energy_change,
            Contact::Missed | Contact::Held => f64::NAN,
        };
        worst = if rel.abs() > worst.abs() { rel } else { worst };
        sum += rel;
    }
    vec![
        Check::abs(
            format!("rapier (DEM) {n} elastic coke-a impacts on a plate: worst energy change"),
            "-",
            0.0,
            worst,
            0.01,
        ),
        Check::abs(
            format!("rapier (DEM) {n} elastic coke-a impacts on a plate: mean energy change"),
            "-",
            0.0,
            sum / n as f64,
            1e-4,
        ),
    ]
}
