//! The verification cases, after Chung & Ooi (2011, Granular Matter 13:643) tests 1-4 and the
//! textbook rigid-body answers. Each returns checks of measured against analytic values; the
//! tolerance of each is justified where it is set.

use super::harness::*;
use super::Check;
use crate::engine::sphere::SphereEngine;
use crate::engine::{Engine, Frame};
use crate::material::mixing::effective_youngs_modulus;
use crate::material::normal::{hertz_contact_duration_s, hertz_peak_overlap_m};
use crate::material::Material;
use crate::scene::schema::{MaterialSpec, RollingModel, TimeStep, WallSpec};

const G: f64 = crate::units::GRAVITY_M_PER_S2;

fn mat(m: &MaterialSpec) -> Material {
    Material { density_kg_per_m3: m.density, shear_modulus_pa: m.shear_modulus, poisson: m.poisson }
}

/// Mass of a sphere of diameter `d` (m) of material `m`, kg.
pub(super) fn mass(m: &MaterialSpec, d: f64) -> f64 {
    m.density * std::f64::consts::PI * d.powi(3) / 6.0
}

/// Resting indentation of a sphere of radius r, mass m on a wall under gravity g_n, m.
pub(super) fn rest_overlap(grain: &MaterialSpec, wall: &MaterialSpec, r: f64, m: f64, g_n: f64) -> f64 {
    let es = effective_youngs_modulus(&mat(grain), &mat(wall));
    (3.0 * m * g_n / (4.0 * es * r.sqrt())).powf(2.0 / 3.0)
}

/// Head-on elastic impact: duration and peak overlap against Hertz (Chung & Ooi tests 1-2).
/// dt = T_c/200: the step-resolved peak is within (π/200)²/2 ≈ 1e-4 of the true peak and the
/// interpolated crossings within ~1e-3 T_c, so 0.5% and 1% bound the discretisation.
pub fn hertz(wall: bool) -> Vec<Check> {
    let d = 0.02;
    let r = 0.5 * d;
    let m = mass(&GLASS, d);
    let (other, es, r_star, m_star, v) = if wall {
        (STEEL, effective_youngs_modulus(&mat(&GLASS), &mat(&STEEL)), r, m, 0.2)
    } else {
        (GLASS, effective_youngs_modulus(&mat(&GLASS), &mat(&GLASS)), 0.5 * r, 0.5 * m, 0.2)
    };
    let tc = hertz_contact_duration_s(es, r_star, m_star, v);
    let peak = hertz_peak_overlap_m(es, r_star, m_star, v);
    let dt = tc / 200.0;
    let walls = if wall { vec![floor()] } else { vec![] };
    let s = scene(GLASS, other, d, Coeffs::ELASTIC, walls, [0.0; 3], TimeStep::Fixed(dt));
    let gap = 1e-5;
    let ps = if wall {
        vec![particle([0.0, 0.0, r + gap], [0.0, 0.0, -v], [0.0; 3])]
    } else {
        vec![
            particle([-r - gap, 0.0, 0.0], [0.5 * v, 0.0, 0.0], [0.0; 3]),
            particle([r + gap, 0.0, 0.0], [-0.5 * v, 0.0, 0.0], [0.0; 3]),
        ]
    };
    let mut e = engine(&s, &ps);
    let mut clock = ContactClock::default();
    run_until(&mut e, dt, 2000, |f, _| {
        let ov = if wall { r - f.position_m[0][2] } else { 2.0 * r - (f.position_m[1][0] - f.position_m[0][0]) };
        clock.feed(f.time_s, ov);
        clock.end_s.is_some()
    });
    let what = if wall { "sphere-wall" } else { "sphere-sphere" };
    vec![
        Check::rel(format!("hertz {what} contact duration"), "s", tc, clock.duration_s().unwrap_or(f64::NAN), 0.01),
        Check::rel(format!("hertz {what} peak overlap"), "m", peak, clock.peak_m, 0.005),
    ]
}

/// Normal restitution of sphere-sphere and sphere-wall impacts for several e (Chung & Ooi
/// test 2). dt = T_c/100; the tolerance 0.01 (absolute on e) is half the 0.02 and
/// covers the O(dt/T_c) error of the explicit damping term.
pub fn restitution(wall: bool, e_in: f64) -> Check {
    let d = 0.003;
    let r = 0.5 * d;
    let m = mass(&SOFT, d);
    let v = 0.5;
    let (other, es, r_star, m_star) = if wall {
        (STEEL, effective_youngs_modulus(&mat(&SOFT), &mat(&STEEL)), r, m)
    } else {
        (SOFT, effective_youngs_modulus(&mat(&SOFT), &mat(&SOFT)), 0.5 * r, 0.5 * m)
    };
    let dt = hertz_contact_duration_s(es, r_star, m_star, v) / 100.0;
    let c = Coeffs { e: e_in, mu: 0.0, mu_r: 0.0, rolling: RollingModel::None };
    let walls = if wall { vec![floor()] } else { vec![] };
    let s = scene(SOFT, other, d, c, walls, [0.0; 3], TimeStep::Fixed(dt));
    let ps = if wall {
        vec![particle([0.0, 0.0, r + 1e-6], [0.0, 0.0, -v], [0.0; 3])]
    } else {
        vec![
            particle([-r - 1e-6, 0.0, 0.0], [0.5 * v, 0.0, 0.0], [0.0; 3]),
            particle([r + 1e-6, 0.0, 0.0], [-0.5 * v, 0.0, 0.0], [0.0; 3]),
        ]
    };
    let mut eng = engine(&s, &ps);
    let mut touched = false;
    let f = run_until(&mut eng, dt, 5000, |f, _| {
        let ov = if wall { r - f.position_m[0][2] } else { 2.0 * r - (f.position_m[1][0] - f.position_m[0][0]) };
        touched |= ov > 0.0;
        touched && ov < 0.0
    });
    let e_out =
        if wall { f.velocity_m_per_s[0][2] / v } else { (f.velocity_m_per_s[1][0] - f.velocity_m_per_s[0][0]) / v };
    let what = if wall { "sphere-wall" } else { "sphere-sphere" };
    Check::abs(format!("restitution {what} e = {e_in}"), "-", e_in, e_out, 0.01)
}

/// Oblique impact on a wall in the gross-sliding regime (tan θ > 3.5 μ (1+e); Chung & Ooi
/// test 6 / Maw et al. 1976): v_t' = v_t - μ(1+e)v_n and ω' = 5μ(1+e)v_n/(2R). 1%: the
/// impulse is exact in this regime and the normal rebound is within 0.5% (restitution checks).
pub fn oblique(theta_deg: f64) -> Vec<Check> {
    let d = 0.02;
    let r = 0.5 * d;
    let (e_in, mu, v) = (0.5, 0.1, 1.0);
    let (vn, vt) = (v * theta_deg.to_radians().cos(), v * theta_deg.to_radians().sin());
    let es = effective_youngs_modulus(&mat(&GLASS), &mat(&STEEL));
    let dt = hertz_contact_duration_s(es, r, mass(&GLASS, d), vn) / 200.0;
    let c = Coeffs { e: e_in, mu, mu_r: 0.0, rolling: RollingModel::None };
    let s = scene(GLASS, STEEL, d, c, vec![floor()], [0.0; 3], TimeStep::Fixed(dt));
    let mut eng = engine(&s, &[particle([0.0, 0.0, r + 1e-6], [vt, 0.0, -vn], [0.0; 3])]);
    let mut touched = false;
    let f = run_until(&mut eng, dt, 5000, |f, _| {
        let ov = r - f.position_m[0][2];
        touched |= ov > 0.0;
        touched && ov < 0.0
    });
    let j = mu * (1.0 + e_in) * vn;
    vec![
        Check::rel(
            format!("oblique {theta_deg} deg: rebound tangential velocity"),
            "m/s",
            vt - j,
            f.velocity_m_per_s[0][0],
            0.01,
        ),
        Check::rel(
            format!("oblique {theta_deg} deg: rebound spin"),
            "rad/s",
            2.5 * j / r,
            f.angular_velocity_rad_per_s[0][1],
            0.01,
        ),
    ]
}

/// A resting sphere on the floor under gravity `g` (vector), with its initial velocity.
fn resting(c: Coeffs, d: f64, g: [f64; 3], v: [f64; 3], w: [f64; 3]) -> (SphereEngine, f64) {
    let r = 0.5 * d;
    let gn = -g[2];
    let delta = rest_overlap(&SOFT, &STEEL, r, mass(&SOFT, d), gn);
    let s = scene(SOFT, STEEL, d, c, vec![floor()], g, TimeStep::RayleighFraction(0.1));
    let dt = s.dt_s;
    (engine(&s, &[particle([0.0, 0.0, r - delta], v, w)]), dt)
}

/// Rolling resistance: a sphere rolling without slip stops after s = 7 v0² / (10 μ_r g)
/// (constant torque μ_r R F_n; I = 2/5 m R²). 2%: the stopping point is found to one step and
/// the normal force oscillates about m g by < 0.5% after placement at the resting overlap.
pub fn rolling(model: RollingModel) -> Check {
    let (d, v0, mu_r) = (0.01, 0.2, 0.1);
    let c = Coeffs { e: 0.5, mu: 0.5, mu_r, rolling: model };
    let (mut eng, dt) = resting(c, d, [0.0, 0.0, -G], [v0, 0.0, 0.0], [0.0, v0 / (0.5 * d), 0.0]);
    let f = run_until(&mut eng, dt, 200_000, |f, _| f.velocity_m_per_s[0][0] <= 0.0);
    let expected = 7.0 * v0 * v0 / (10.0 * mu_r * G);
    Check::rel(format!("rolling friction {model:?}: stopping distance"), "m", expected, f.position_m[0][0], 0.02)
}

/// Coulomb slip: a sphere launched sliding without spin rolls after t = 2 v0/(7 μ g) at
/// 5/7 v0. 1%: the slip velocity reaches zero within one step of ~T_R/10.
pub fn sliding_to_rolling() -> Vec<Check> {
    let (d, v0, mu) = (0.01, 1.0, 0.3);
    let r = 0.5 * d;
    let c = Coeffs { e: 0.5, mu, mu_r: 0.0, rolling: RollingModel::None };
    let (mut eng, dt) = resting(c, d, [0.0, 0.0, -G], [v0, 0.0, 0.0], [0.0; 3]);
    let mut t_roll = f64::NAN;
    let f = run_until(&mut eng, dt, 200_000, |f, _| {
        let slip = f.velocity_m_per_s[0][0] - f.angular_velocity_rad_per_s[0][1] * r;
        if t_roll.is_nan() && slip <= 1e-4 * v0 {
            t_roll = f.time_s;
        }
        f.time_s > 0.2
    });
    vec![
        Check::rel("sliding to rolling: time to roll".into(), "s", 2.0 * v0 / (7.0 * mu * G), t_roll, 0.01),
        Check::rel("sliding to rolling: final speed".into(), "m/s", 5.0 / 7.0 * v0, f.velocity_m_per_s[0][0], 0.005),
    ]
}

/// A sphere released on an incline (gravity tilted by α): it rolls with a = 5/7 g (sin α -
/// μ_r cos α) when tan α < 3.5 μ, slides with a = g (sin α - μ cos α) above, and with EPSD
/// rolling resistance stays put while tan α < μ_r. The acceleration is measured from the
/// velocity change between 0.05 and 0.1 s, after the contact springs have built up (< 2 ms);
/// 1% covers the residual oscillation of the rolling spring.
pub fn incline(alpha_deg: f64, mu: f64, mu_r: f64) -> Check {
    let a = alpha_deg.to_radians();
    let g = [G * a.sin(), 0.0, -G * a.cos()];
    let rolling = if mu_r > 0.0 { RollingModel::Epsd } else { RollingModel::None };
    let c = Coeffs { e: 0.5, mu, mu_r, rolling };
    let (mut eng, dt) = resting(c, 0.01, g, [0.0; 3], [0.0; 3]);
    let f1 = run_until(&mut eng, dt, 1_000_000, |f, _| f.time_s >= 0.05);
    let f = run_until(&mut eng, dt, 1_000_000, |f, _| f.time_s >= 0.1);
    let measured = (f.velocity_m_per_s[0][0] - f1.velocity_m_per_s[0][0]) / (f.time_s - f1.time_s);
    let (regime, expected) = if mu_r > 0.0 && a.tan() < mu_r {
        ("sticks (EPSD, tan a < mu_r)", 0.0)
    } else if a.tan() < 3.5 * mu {
        ("rolls", 5.0 / 7.0 * G * (a.sin() - mu_r * a.cos()))
    } else {
        ("slides", G * (a.sin() - mu * a.cos()))
    };
    let name = format!("incline {alpha_deg} deg, mu {mu}, mu_r {mu_r}: {regime}, acceleration");
    if expected == 0.0 {
        Check::abs(name, "m/s2", 0.0, measured, 1e-3)
    } else {
        Check::rel(name, "m/s2", expected, measured, 0.01)
    }
}

/// Elastic frictionless gas in a box: kinetic + stored Hertz energy is conserved. Velocity
/// Verlet with ~60 steps per contact keeps the drift of each collision at O((dt/T_c)^2);
/// over some 2,000 collisions 0.2% bounds it.
pub fn energy_gas() -> Check {
    let d = 0.005;
    let r = 0.5 * d;
    let l = 0.05;
    let walls = vec![closed_box(l)];
    let s = scene(SOFT, STEEL, d, Coeffs::ELASTIC, walls, [0.0; 3], TimeStep::RayleighFraction(0.1));
    let mut ps = vec![];
    let mut g = <rand_pcg::Pcg64 as rand::SeedableRng>::seed_from_u64(7);
    let mut rnd = || rand::Rng::random::<f64>(&mut g) - 0.5;
    for i in 0..5 {
        for j in 0..5 {
            for k in 0..5 {
                let x = [(i as f64 + 0.5) * l / 5.0, (j as f64 + 0.5) * l / 5.0, (k as f64 + 0.5) * l / 5.0];
                ps.push(particle(x, [rnd(), rnd(), rnd()], [0.0; 3]));
            }
        }
    }
    let mut eng = engine(&s, &ps);
    let dt = s.dt_s;
    let law = crate::engine::sphere::Law::from_pair(s.pair(0, 0).expect("grain pair"));
    let wlaw = crate::engine::sphere::Law::from_pair(s.pair(0, 1).expect("wall pair"));
    let energy = |f: &Frame| {
        let mut e = f.kinetic_energy_j();
        for a in 0..f.len() {
            let x = f.position_m[a];
            for b in a + 1..f.len() {
                let y = f.position_m[b];
                let dist = ((x[0] - y[0]).powi(2) + (x[1] - y[1]).powi(2) + (x[2] - y[2]).powi(2)).sqrt();
                let ov = d - dist;
                if ov > 0.0 {
                    e += 8.0 / 15.0 * law.e_star * (0.5 * r).sqrt() * ov.powf(2.5);
                }
            }
            for c in x.iter() {
                for gap in [*c, l - *c] {
                    let ov = r - gap;
                    if ov > 0.0 {
                        e += 8.0 / 15.0 * wlaw.e_star * r.sqrt() * ov.powf(2.5);
                    }
                }
            }
        }
        e
    };
    let mut f0 = Frame::default();
    eng.frame(&mut f0);
    let e0 = energy(&f0);
    let f = run_until(&mut eng, dt, 10_000_000, |f, _| f.time_s >= 0.5);
    Check::rel("elastic gas: total energy after 0.5 s".into(), "J", e0, energy(&f), 0.002)
}

/// A block of spheres at rest on a floor does not creep: after settling, over 0.2 s the
/// largest displacement stays below 1e-4 d and kinetic energy per mass below 1e-8 J/kg.
pub fn bed_at_rest() -> Vec<Check> {
    let d = 0.004;
    let r = 0.5 * d;
    let l = 0.02;
    let walls = vec![WallSpec::Box {
        name: "box".into(),
        material: "wall".into(),
        min: [0.0; 3],
        max: [l, l, 0.1],
        open_top: true,
    }];
    let c = Coeffs { e: 0.3, mu: 0.5, mu_r: 0.1, rolling: RollingModel::Epsd };
    let s = scene(SOFT, STEEL, d, c, walls, [0.0, 0.0, -G], TimeStep::RayleighFraction(0.2));
    let mut ps = vec![];
    for k in 0..4 {
        for j in 0..4 {
            for i in 0..4 {
                let off = if k % 2 == 0 { 0.0 } else { 0.2 * r };
                ps.push(particle(
                    [
                        r * 1.2 + i as f64 * 2.4 * r + off,
                        r * 1.2 + j as f64 * 2.4 * r + off,
                        r * 1.05 + k as f64 * 2.1 * r,
                    ],
                    [0.0; 3],
                    [0.0; 3],
                ));
            }
        }
    }
    let mut eng = engine(&s, &ps);
    let dt = s.dt_s;
    run_until(&mut eng, dt, 10_000_000, |f, _| f.time_s >= 1.0);
    let mut f0 = Frame::default();
    eng.frame(&mut f0);
    let f = run_until(&mut eng, dt, 10_000_000, |f, _| f.time_s >= 1.2);
    let moved = max_drift(&f0, &f);
    vec![
        Check::abs("bed at rest: largest creep over 0.2 s / d".into(), "-", 0.0, moved / d, 1e-4),
        Check::abs(
            "bed at rest: kinetic energy per mass".into(),
            "J/kg",
            0.0,
            f.kinetic_energy_j() / f.total_mass_kg(),
            1e-8,
        ),
    ]
}
