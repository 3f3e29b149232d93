//! Twisting resistance (`twisting_model: Patch`, [`crate::material::twisting`]) against its
//! analytic answers, on both engines: a ball resting on a floor and spinning about the
//! vertical slows at the full-slip torque M_max = 3π/16 μ m g a, so ω(t) = ω_0 - M_max t / I
//! until it stops, and stays stopped; a ball turned below the slip limit twists back and forth
//! at Ω = √(k_τ / I), k_τ = 16/3 G_τ a³, and with e < 1 stops first where the damped
//! oscillator does. Here a = √(r δ_0) is the radius of the contact patch at the resting
//! overlap δ_0 and I = 2/5 m r².
//!
//! The ball is placed at δ_0 so that it does not bounce, and the normal force stays m g to
//! round-off: a spin about the normal moves neither the contact point nor the overlap.

use super::cases::{mass, rest_overlap};
use super::dem::{dem, equivalent, on_rapier, run};
use super::harness::{engine, floor, particle, scene_file, scene_of, Coeffs, SOFT, STEEL};
use super::Check;
use crate::engine::{Engine, Frame, NewParticle};
use crate::material::twisting::twist_modulus_pa;
use crate::scene::schema::{RollingModel, TimeStep, TwistingModel};
use crate::scene::Scene;

const G: f64 = crate::units::GRAVITY_M_PER_S2;
/// Diameter of the ball, m.
const D: f64 = 0.01;
/// Friction coefficient of the ball on the floor.
const MU: f64 = 0.5;

/// The ball on a floor with twisting resistance, restitution `e`, rolling model `rolling`.
fn twisting_scene(e: f64, rolling: RollingModel) -> Scene {
    let mu_r = if rolling == RollingModel::None { 0.0 } else { 0.1 };
    let c = Coeffs { e, mu: MU, mu_r, rolling };
    let mut f = scene_file(SOFT, STEEL, D, c, vec![floor()], [0.0, 0.0, -G], TimeStep::RayleighFraction(0.1));
    f.twisting_model = TwistingModel::Patch;
    scene_of(f)
}

/// The resting ball spinning at `w0` (rad/s) about the vertical, for steps of `dt` (s). The
/// engines' first half kick has gravity but not yet the contact force (forces are evaluated
/// after the drift); an upward g dt / 2 makes up for it, so that the ball stays at δ_0 instead
/// of bouncing by g dt / (2 ω_n), 1.7% of δ_0 at 0.1 T_R, which would modulate k_τ ∝ δ^{3/2}.
fn spinning(w0: f64, dt: f64) -> NewParticle {
    let (r, m) = (0.5 * D, mass(&SOFT, D));
    particle([0.0, 0.0, r - rest_overlap(&SOFT, &STEEL, r, m, G)], [0.0, 0.0, 0.5 * G * dt], [0.0, 0.0, w0])
}

/// The patch radius a (m) and the ball's inertia I (kg m²) at rest on the floor.
fn patch_and_inertia() -> (f64, f64) {
    let (r, m) = (0.5 * D, mass(&SOFT, D));
    ((r * rest_overlap(&SOFT, &STEEL, r, m, G)).sqrt(), 0.4 * m * r * r)
}

/// The first time ω_z falls to zero, interpolated between steps, and the largest |ω_z| over
/// the `after_s` seconds that follow `hold_s` seconds after it.
fn first_zero(e: &mut dyn Engine, dt: f64, max_s: f64, hold_s: f64, after_s: f64) -> (f64, f64) {
    let (mut f, mut t, mut prev) = (Frame::default(), 0.0, f64::NAN);
    let mut zero = f64::NAN;
    while zero.is_nan() && t < max_s {
        e.step(dt).unwrap_or_else(|err| panic!("verification run failed: {err}"));
        e.frame(&mut f);
        let w = f.angular_velocity_rad_per_s[0][2];
        if w <= 0.0 {
            zero = t + dt * prev / (prev - w);
        }
        (t, prev) = (f.time_s, w);
    }
    run(e, dt, (hold_s / dt) as u64, |_, _| {});
    let mut after = 0.0f64;
    run(e, dt, (after_s / dt) as u64, |f, _| after = after.max(f.angular_velocity_rad_per_s[0][2].abs()));
    (zero, after)
}

/// Both engines' spin-down and twisting oscillation, and the two engines step by step.
pub fn twisting() -> Vec<Check> {
    let (a, inertia) = patch_and_inertia();
    let weight = mass(&SOFT, D) * G;
    let m_max = 3.0 * std::f64::consts::PI / 16.0 * MU * weight * a;
    let k = 16.0 / 3.0 * twist_modulus_pa(SOFT.shear_modulus, STEEL.shear_modulus) * a.powi(3);
    let omega = (k / inertia).sqrt();
    // Spin-down: ω_0 = 10 rad/s stops after ω_0 I / M_max ≈ 0.4 s.
    let w0 = 10.0;
    let slow = twisting_scene(0.45, RollingModel::Epsd);
    // Twist below the slip limit: ω_0 = 0.05 rad/s turns the spring by ω_0 / Ω, 1/6 of it.
    let (w1, elastic) = (0.05, twisting_scene(1.0, RollingModel::None));
    let mut out = vec![];
    for name in ["sphere engine", "rapier engine (DEM law)"] {
        let make = |s: &Scene, p: NewParticle| -> Box<dyn Engine> {
            match name {
                "sphere engine" => Box::new(engine(s, &[p])),
                _ => Box::new(dem(&on_rapier(s.clone(), None), &[p])),
            }
        };
        // At the cap ω falls linearly, so the interpolated stop is exact but for the start:
        // the first half kick comes before any torque, so the stop is dt/2 late (2e-5 of it
        // at 0.1 T_R, halving with dt): 1e-4. Afterwards the spring holds the ball: its twist
        // oscillation (Ω ≈ 86 rad/s, damping ratio 0.24) has decayed by e^-6 after 0.3 s,
        // leaving below 1e-3 ω_0.
        let mut e = make(&slow, spinning(w0, slow.dt_s));
        let (t_stop, after) = first_zero(e.as_mut(), slow.dt_s, 1.0, 0.3, 0.1);
        out.push(Check::rel(format!("twisting, {name}: spin-down time"), "s", w0 * inertia / m_max, t_stop, 1e-4));
        out.push(Check::abs(format!("twisting, {name}: |w_z| after stopping"), "rad/s", 0.0, after, 1e-3 * w0));
        // A quarter period of the elastic twist: Verlet's phase error (Ω dt)²/24 ~ 1e-7, and
        // the interpolated crossing's of like order: 1e-6.
        let mut e = make(&elastic, spinning(w1, elastic.dt_s));
        let (quarter, _) = first_zero(e.as_mut(), elastic.dt_s, 0.1, 0.0, 0.0);
        let want = 0.5 * std::f64::consts::PI / omega;
        out.push(Check::rel(format!("twisting, {name}: quarter period of the twist"), "s", want, quarter, 1e-6));
        // The damped twist first stops at atan2(√(1-ζ²), ζ) / Ω_d, ζ the tangential law's
        // damping ratio √(5/6) |β|. The dashpot acts on the mid-step spin, dt/2 behind the
        // spring, which moves the stop by about ζ Ω dt / 2 of itself (2.3e-4 at 0.1 T_R,
        // halving with dt): 1e-3.
        let mut e = make(&slow, spinning(w1, slow.dt_s));
        let (zero, _) = first_zero(e.as_mut(), slow.dt_s, 0.1, 0.0, 0.0);
        let zeta = (5.0f64 / 6.0).sqrt() * -crate::material::normal::calibrated_beta(0.45);
        let root = (1.0 - zeta * zeta).sqrt();
        let want = root.atan2(zeta) / (omega * root);
        out.push(Check::rel(format!("twisting, {name}: first stop of the damped twist"), "s", want, zero, 1e-3));
    }
    let (steps, ball) = ((0.5 / slow.dt_s) as u64, spinning(w0, slow.dt_s));
    out.push(equivalent("ball spinning down on a floor (EPSD, twisting)", slow, &[ball], steps, w0 * 0.5 * D));
    out
}
