//! Verification of the energy an elastic collision of two hulls keeps under the rapier
//! engine's DEM law: isolated pairs, each collision measured on its own, where the gas of
//! [`super::dem::hull_gases`] sums a few hundred collisions and walls into one figure per run.

use super::dem::{circumradius, dem, on_rapier, one_contact, Contact, D};
use super::harness::{particle, scene, Coeffs, SOFT, STEEL};
use super::hulls::builtin_shape;
use super::Check;
use crate::scene::schema::TimeStep;

/// Elastic (e = 1, μ = 0) collisions of two coke-a hulls, no gravity, `n` of them: random
/// orientations, spins of up to 40 rad/s about each axis, approach at 1 m/s along x with
/// sideways offsets up to 0.4 diameters. Each collision's relative change of the kinetic energy
/// from before to the first step without contact after it: the mean, the RMS and the worst
/// over those that touch; and how many still touched after 0.05 s (none may: an elastic pair
/// parts within a contact time, about 1 ms here).
///
/// The elastic law is the gradient of its energy while a manifold keeps its points, so what
/// moves the energy is where parry's clipping adds or drops a point at non-zero overlap (a
/// vertex sliding over an edge, the clipped faces changing): jumps up as often as down, so the
/// mean is small, and a few collisions carry most of the RMS. Measured on this law: mean
/// 5.0e-5, RMS 3.4e-3, worst 2.4e-2 over 200 collisions. The tolerances (1e-3, 5e-3 and 3e-2)
/// sit just above, so that a change of the law or of the manifolds that adds energy errors
/// fails here in 15 s, where the gas's scatter from run to run (0.07% to 0.80% over 12 runs)
/// hides a change of that size.
pub fn elastic_hull_pairs(n: usize) -> Vec<Check> {
    let coke = builtin_shape("coke-a");
    let base = scene(SOFT, STEEL, D, Coeffs::ELASTIC, vec![], [0.0; 3], TimeStep::RayleighFraction(0.05));
    let dt = base.dt_s;
    let s = on_rapier(base, Some(coke.clone()));
    let mut rng = rand_pcg::Pcg64::new(7, 0xa02bdbf7bb3c0a7);
    let reach = circumradius(&coke);
    let (mut changes, mut unfinished) = (vec![], 0);
    for _ in 0..n {
        let q = [(); 4].map(|_| crate::insert::random_orientation(&mut rng));
        let spin = |r: &[f64; 4], k: usize| [40.0 * r[k % 4], 40.0 * r[(k + 1) % 4], 40.0 * r[(k + 2) % 4]];
        let mut a = particle([0.0, 0.0, 0.0], [0.5, 0.0, 0.0], spin(&q[2], 3));
        a.orientation = q[0];
        let side = [2.0 * reach + 1e-4, 0.4 * D * q[2][1], 0.4 * D * q[2][2]];
        let mut b = particle(side, [-0.5, 0.0, 0.0], spin(&q[3], 1));
        b.orientation = q[1];
        match one_contact(&mut dem(&s, &[a, b]), dt, 0.05) {
            Contact::Parted { energy_change } => changes.push(energy_change),
            Contact::Held => unfinished += 1,
            Contact::Missed => {}
        }
    }
    let k = changes.len();
    let mean = changes.iter().sum::<f64>() / k as f64;
    let rms = (changes.iter().map(|c| c * c).sum::<f64>() / k as f64).sqrt();
    let worst = changes.iter().copied().fold(0.0f64, |w, c| if c.abs() > w.abs() { c } else { w });
    let name = |what: &str| format!("rapier (DEM) {k} elastic collisions of two coke-a hulls: {what}");
    vec![
        Check::abs(name("mean energy change"), "-", 0.0, mean, 1e-3),
        Check::abs(name("RMS energy change"), "-", 0.0, rms, 5e-3),
        Check::abs(name("worst energy change"), "-", 0.0, worst, 3e-2),
        Check::abs(name("pairs still touching after 0.05 s"), "-", 0.0, unfinished as f64, 0.5),
    ]
}
