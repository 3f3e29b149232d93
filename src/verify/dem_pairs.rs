//! Verification of isolated pairs under the rapier engine's DEM law, each collision measured on
//! its own: the energy an elastic collision of two hulls keeps (where the gas of
//! [`super::dem::hull_gases`] sums a few hundred collisions and walls into one figure per run),
//! and a ball's contact with a hull (the nearest surface point, one point of the sphere law):
//! its energy, its restitution and the pair's momentum.

use super::dem::{circumradius, dem, momentum, on_rapier, one_contact, run, Contact, D};
use super::harness::{particle, scene, scene_file, scene_of, Coeffs, SOFT, STEEL};
use super::hulls::builtin_shape;
use super::Check;
use crate::engine::{Engine, Frame};
use crate::scene::schema::{HullOverlap, RollingModel, TimeStep};
use crate::scene::{ClassShape, Scene};
use crate::shape::Hull;
use std::sync::Arc;

/// Elastic (e = 1, μ = 0) collisions of two coke-a hulls, no gravity, `n` of them: random
/// orientations, spins of up to 40 rad/s about each axis, approach at 1 m/s along x with
/// sideways offsets up to 0.4 diameters. Each collision's relative change of the kinetic energy
/// from before to the first step without contact after it: the mean, the RMS and the worst
/// over those that touch; and how many still touched after 0.05 s (none may: an elastic pair
/// parts within a contact time, about 1 ms here).
///
/// What moves the energy is two parts that nearly cancel on average: a loss while a
/// manifold keeps its points (edge crossings' depths are not distances, so their force is not
/// the gradient of U), -2.5e-4 of a collision's energy per collision, and the jumps of δ where
/// parry's clipping adds or drops a point at non-zero overlap, +3.0e-4, most of it at a few
/// steps where parry's normal turns by 0.1 to 0.45 rad (`docs/polyhedral-law-energy.md`); a
/// few collisions carry most of the RMS. Measured on this law: mean 5.0e-5, RMS 3.4e-3, worst
/// 2.4e-2 over 200 collisions. The tolerances (1e-3, 5e-3 and 3e-2)
/// sit just above, so that a change of the law or of the manifolds that adds energy errors
/// fails here in 15 s, where the gas's scatter from run to run (0.07% to 0.80% over 12 runs)
/// hides a change of that size.
pub fn elastic_hull_pairs(n: usize) -> Vec<Check> {
    elastic_hull_pairs_of(n, HullOverlap::Manifold, "two coke-a hulls", [1e-3, 5e-3, 3e-2])
}

/// The collisions of [`elastic_hull_pairs`] with the penetration depth (`hull_overlap: Depth`).
/// Its δ is continuous where the contact's axis changes, and what is left is the force's turn
/// there within a step. Measured: mean -2.5e-6, RMS 9.2e-4, worst 9.3e-3 over the 200 (parry's
/// manifold: 5.0e-5, 3.4e-3, 2.4e-2). Tolerances: RMS 2e-3 and worst 1.5e-2, about twice the
/// measured and below the manifold's, so that this law keeps its gain; mean 1e-4, a tenth of
/// the manifold's, about the mean's own scatter over 200 collisions (RMS / √200 = 6.5e-5).
pub fn elastic_hull_pairs_on_depth(n: usize) -> Vec<Check> {
    elastic_hull_pairs_of(n, HullOverlap::Depth, "two coke-a hulls on their penetration depth", [1e-4, 2e-3, 1.5e-2])
}

/// [`elastic_hull_pairs`] with the overlap `overlap`, named `what`, within tolerances `tol`
/// (mean, RMS, worst).
fn elastic_hull_pairs_of(n: usize, overlap: HullOverlap, what: &str, tol: [f64; 3]) -> Vec<Check> {
    let coke = builtin_shape("coke-a");
    let mut base = scene(SOFT, STEEL, D, Coeffs::ELASTIC, vec![], [0.0; 3], TimeStep::RayleighFraction(0.05));
    base.file.hull_overlap = overlap;
    let dt = base.dt_s;
    let s = on_rapier(base, Some(coke.clone()));
    let mut rng = rand_pcg::Pcg64::new(7, 0xa02bdbf7bb3c0a7);
    let reach = circumradius(&coke);
    let mut tally = Tally::default();
    for _ in 0..n {
        let q = [(); 4].map(|_| crate::insert::random_orientation(&mut rng));
        let spin = |r: &[f64; 4], k: usize| [40.0 * r[k % 4], 40.0 * r[(k + 1) % 4], 40.0 * r[(k + 2) % 4]];
        let mut a = particle([0.0, 0.0, 0.0], [0.5, 0.0, 0.0], spin(&q[2], 3));
        a.orientation = q[0];
        let side = [2.0 * reach + 1e-4, 0.4 * D * q[2][1], 0.4 * D * q[2][2]];
        let mut b = particle(side, [-0.5, 0.0, 0.0], spin(&q[3], 1));
        b.orientation = q[1];
        tally.add(one_contact(&mut dem(&s, &[a, b]), dt, 0.05));
    }
    tally.checks(what, tol)
}

/// How a set of isolated elastic collisions ended.
#[derive(Default)]
struct Tally {
    /// Relative energy change of each collision that parted.
    changes: Vec<f64>,
    /// Collisions still touching at the end.
    unfinished: usize,
}

impl Tally {
    fn add(&mut self, c: Contact) {
        match c {
            Contact::Parted { energy_change } => self.changes.push(energy_change),
            Contact::Held => self.unfinished += 1,
            Contact::Missed => {}
        }
    }

    /// The mean, RMS and worst energy change of the collisions of `what` within `tol`, and
    /// none still touching.
    fn checks(&self, what: &str, tol: [f64; 3]) -> Vec<Check> {
        let c = &self.changes;
        let k = c.len();
        let mean = c.iter().sum::<f64>() / k as f64;
        let rms = (c.iter().map(|c| c * c).sum::<f64>() / k as f64).sqrt();
        let worst = c.iter().copied().fold(0.0f64, |w, c| if c.abs() > w.abs() { c } else { w });
        let name = |m: &str| format!("rapier (DEM) {k} elastic collisions of {what}: {m}");
        vec![
            Check::abs(name("mean energy change"), "-", 0.0, mean, tol[0]),
            Check::abs(name("RMS energy change"), "-", 0.0, rms, tol[1]),
            Check::abs(name("worst energy change"), "-", 0.0, worst, tol[2]),
            Check::abs(name("pairs still touching after 0.05 s"), "-", 0.0, self.unfinished as f64, 0.5),
        ]
    }
}

/// A scene of balls of diameter D (class 0) and particles of `hull_d` (m, class 1), hulls of
/// `hull` if given (else balls), on the rapier engine with the DEM law.
fn ball_and_hull(c: Coeffs, hull: Option<Arc<Hull>>, hull_d: f64, dt: TimeStep) -> Scene {
    let mut f = scene_file(SOFT, STEEL, D, c, vec![], [0.0; 3], dt);
    let mut big = f.classes[0].clone();
    (big.name, big.diameter) = ("hull".into(), hull_d);
    f.classes.push(big);
    let mut placed = f.particles[0].clone();
    placed.class = "hull".into();
    f.particles.push(placed);
    let mut s = scene_of(f);
    if let Some(h) = hull {
        s.classes[1].shape = ClassShape::Hull(h);
    }
    on_rapier(s, None)
}

/// Elastic (e = 1, μ = 0) collisions of a ball of diameter D with a coke-a hull of 2 D, no
/// gravity, `n` of them: random orientations of the hull, its spin up to 40 rad/s about each
/// axis, the ball's approach at 1 m/s with sideways offsets up to the hull's size, so that it
/// meets faces, edges and vertices. Each collision's relative change of the kinetic energy:
/// mean, RMS and worst, and how many still touched after 0.05 s (none may).
///
/// The ball's one point is the hull's surface point nearest its centre, and its overlap the
/// radius less the centre's distance to the hull: a distance to a convex solid, continuously
/// differentiable outside it, so the elastic force is the gradient of its energy throughout
/// and what is left is the integrator's error, of order (ω dt)² at the step used (0.05 T_R).
/// Measured: mean -2.0e-7, RMS 1.1e-5, worst -4.4e-5 over the 184 of 200 that meet; tolerances
/// 2e-6, 3e-5 and 1e-4 just above (the hull pairs' RMS is 300 times larger).
pub fn elastic_ball_hull_pairs(n: usize) -> Vec<Check> {
    let coke = builtin_shape("coke-a");
    let s = ball_and_hull(Coeffs::ELASTIC, Some(coke.clone()), 2.0 * D, TimeStep::RayleighFraction(0.05));
    let dt = s.dt_s;
    let mut rng = rand_pcg::Pcg64::new(11, 0xa02bdbf7bb3c0a7);
    let reach = 2.0 * circumradius(&coke);
    let mut tally = Tally::default();
    for _ in 0..n {
        let q = [(); 3].map(|_| crate::insert::random_orientation(&mut rng));
        let mut hull = particle([0.0; 3], [0.0; 3], [40.0 * q[1][0], 40.0 * q[1][1], 40.0 * q[1][2]]);
        (hull.class, hull.orientation) = (1, q[0]);
        let side = [reach + 0.5 * D + 1e-4, 1.6 * D * q[2][1], 1.6 * D * q[2][2]];
        let ball = particle(side, [-1.0, 0.0, 0.0], [40.0 * q[2][3], 0.0, 0.0]);
        tally.add(one_contact(&mut dem(&s, &[ball, hull]), dt, 0.05));
    }
    // Most offsets must hit: the statistics are over the collisions, not the misses.
    assert!(tally.changes.len() > n / 2, "only {} of {n} balls met the hull", tally.changes.len());
    tally.checks("a ball with a coke-a hull", [2e-6, 3e-5, 1e-4])
}

/// A ball of diameter D striking the centre of a face of a cube of 2 D head-on at 1 m/s: one
/// point on the line of centres (no lever arm, so the contact moves the mass m*), which is the
/// sphere law, so the rebound is that of the same ball striking a ball of the cube's
/// equivalent diameter and mass, to round-off (1e-9: the overlaps of the two pairs follow the
/// same sequence from the same gap), and the input e within the sphere engine's restitution
/// tolerance (0.01: the calibration's error at this step, 0.05 T_R, is 4e-3 at e = 0.2 on both).
/// Then offset by half the cube's half-size, with friction and EPSD rolling resistance, so that
/// the cube turns: the pair's linear and angular momentum change by round-off only, as for two
/// hulls (1e-9 of m v and m v D; the cube's inertia is isotropic, so its angular momentum is
/// I ω). CDT gives each body its own lever arm (model A), which does not conserve angular
/// momentum between unequal bodies by design; EPSD's torques are equal and opposite.
pub fn ball_on_cube(e_in: f64) -> Vec<Check> {
    let c = Coeffs { e: e_in, mu: 0.5, mu_r: 0.1, rolling: RollingModel::Epsd };
    let cube = builtin_shape("cube");
    // Half the side, as the engine scales the file (the same gap as the balls' to round-off).
    let half = cube.vertices.iter().map(|v| v.x - cube.centroid().x).fold(0.0, f64::max) * 2.0 * D
        / cube.equivalent_diameter();
    let dt_rule = TimeStep::RayleighFraction(0.05);
    let (s, balls) = (ball_and_hull(c, Some(cube), 2.0 * D, dt_rule), ball_and_hull(c, None, 2.0 * D, dt_rule));
    let dt = s.dt_s;
    let pair = |offset: f64, big_half: f64| {
        let mut big = particle([0.0; 3], [0.0; 3], [0.0; 3]);
        big.class = 1;
        [particle([big_half + 0.5 * D + 1e-4, offset, 0.0], [-1.0, 0.0, 0.0], [0.0; 3]), big]
    };
    let rebound = |s: &Scene, big_half: f64| {
        let mut e = dem(s, &pair(0.0, big_half));
        let mut f = Frame::default();
        match one_contact(&mut e, dt, 0.05) {
            Contact::Parted { .. } => {
                e.frame(&mut f);
                f.velocity_m_per_s[0][0] - f.velocity_m_per_s[1][0]
            }
            Contact::Held | Contact::Missed => f64::NAN,
        }
    };
    let (on_cube, on_ball) = (rebound(&s, half), rebound(&balls, D));
    let mut e = dem(&s, &pair(0.5 * half, half));
    let f0 = run(&mut e, dt, 1, |_, _| {});
    let (p0, l0) = momentum(&f0);
    let f1 = run(&mut e, dt, (0.01 / dt) as u64, |_, _| {});
    let (p1, l1) = momentum(&f1);
    let turned = f1.angular_velocity_rad_per_s[1].iter().map(|w| w.abs()).fold(0.0, f64::max);
    assert!(turned > 1.0, "the offset impact should turn the cube");
    let m = f1.mass_kg[0];
    let name = |what: &str| format!("rapier (DEM) ball on a cube's face, e = {e_in}: {what}");
    vec![
        Check::abs(name("head-on rebound against a ball's of the same size"), "-", on_ball, on_cube, 1e-9),
        Check::abs(name("restitution, head-on"), "-", e_in, on_cube, 0.01),
        Check::abs(name("offset impact, change of momentum / (m v)"), "-", 0.0, (p1 - p0).norm() / m, 1e-9),
        Check::abs(
            name("offset impact, change of angular momentum / (m v D)"),
            "-",
            0.0,
            (l1 - l0).norm() / (m * D),
            1e-9,
        ),
    ]
}
