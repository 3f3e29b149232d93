//! Stability at the extremes, on both engines: dt at 0.01 and 0.5 of T_R, restitution 0.01
//! and 0.99, friction 0 and 2, rolling friction 0 and 1, size ratio 10, impacts at 10 m/s, one
//! particle and none, particles placed overlapping. Each case either runs and its physics
//! checks hold, or is refused with a message that names the cause; never a panic or a hang
//! (every case is a few thousand steps at most).

use hopper_dem::run::{run, Outcome, RunOptions};
use hopper_dem::scene::{self, Scene};
use std::path::Path;

/// The knobs of one case.
#[derive(Clone)]
struct Case {
    engine: &'static str,
    dt: String,
    restitution: f64,
    friction: f64,
    rolling_friction: f64,
    d_small_m: f64,
    d_large_m: f64,
    counts: (u32, u32),
    particles: String,
    time_s: f64,
}

impl Case {
    fn bed(engine: &'static str) -> Case {
        Case {
            engine,
            // Both engines run the explicit DEM law (rapier's default contact model).
            dt: "RayleighFraction(0.2)".into(),
            restitution: 0.5,
            friction: 0.5,
            rolling_friction: 0.1,
            d_small_m: 3e-3,
            d_large_m: 6e-3,
            counts: (120, 15),
            particles: String::new(),
            time_s: 0.02,
        }
    }

    fn text(&self) -> String {
        let shape = if self.engine == "Rapier" { r#"Hull("../../../shapes/coke-a.ron")"# } else { "Sphere" };
        let fill = if self.counts.0 + self.counts.1 > 0 {
            "Fill(source: Packed(region: Box(min: (0.0, 0.0, 0.0), max: (0.03, 0.03, 0.03)))),"
        } else {
            ""
        };
        let pair = |b: &str| {
            format!(
                r#"(a: "coke", b: "{b}", restitution: {}, friction: {}, rolling_friction: {})"#,
                self.restitution, self.friction, self.rolling_friction
            )
        };
        format!(
            r#"Scene(
    name: "extreme",
    engine: {engine},
    seed: 3,
    dt: {dt},
    materials: {{
        "coke": (density: 1000.0, shear_modulus: 1.0e7, poisson: 0.25),
        "steel": (density: 7800.0, shear_modulus: 7.0e9, poisson: 0.3),
    }},
    interactions: [ {pp}, {pw} ],
    rolling_model: Cdt,
    classes: [
        (name: "small", material: "coke", diameter: {ds}, shape: {shape}, count: {ns}),
        (name: "large", material: "coke", diameter: {dl}, count: {nl}),
    ],
    walls: [ Box(name: "box", material: "steel", min: (0.0, 0.0, 0.0), max: (0.03, 0.03, 0.2), open_top: true) ],
    particles: [ {parts} ],
    stages: [ {fill} Run(time: {t}) ],
)"#,
            engine = self.engine,
            dt = self.dt,
            pp = pair("coke"),
            pw = pair("steel"),
            ds = self.d_small_m,
            dl = self.d_large_m,
            ns = self.counts.0,
            nl = self.counts.1,
            parts = self.particles,
            t = self.time_s,
        )
    }

    fn scene(&self) -> Result<Scene, String> {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/scenes/good/extreme.ron");
        scene::load_str(&path, &self.text()).map_err(|e| e.to_string())
    }

    fn run(&self) -> Result<Outcome, String> {
        let s = self.scene().unwrap_or_else(|e| panic!("{}: scene refused: {e}", self.engine));
        run(&s, &RunOptions { quiet: true, ..Default::default() }).map_err(|e| e.to_string())
    }
}

/// What every run that finishes must show: mass conserved to the particle, nothing escaped,
/// overlaps below the instability limit, everything finite and inside the box.
fn sane(case: &Case, o: &Outcome) {
    let m = &o.summary.mass_balance;
    assert_eq!(m.inserted, m.in_bin + m.discharged + m.escaped, "{}: {m:?}", case.engine);
    assert_eq!(m.escaped, 0, "{}: escaped {m:?}", case.engine);
    assert!(o.summary.stability.max_overlap_ratio < 0.5, "{}: {:?}", case.engine, o.summary.stability);
    let r_max = 0.5 * case.d_large_m.max(case.d_small_m) * 1.5;
    for x in &o.frame.position_m {
        assert!(x.iter().all(|c| c.is_finite()), "{}: {x:?}", case.engine);
        let inside = (0..2).all(|k| x[k] > -r_max && x[k] < 0.03 + r_max) && x[2] > -r_max;
        assert!(inside, "{}: particle outside the box at {x:?}", case.engine);
    }
    assert!(o.summary.stability.final_kinetic_energy_j.is_finite());
}

fn runs_sanely(case: &Case) -> Outcome {
    let o = case.run().unwrap_or_else(|e| panic!("{}: {e}", case.engine));
    sane(case, &o);
    o
}

const ENGINES: [&str; 2] = ["Sphere", "Rapier"];

#[test]
fn time_steps_of_a_hundredth_and_a_half_of_the_rayleigh_step_run() {
    for engine in ENGINES {
        // 0.01 T_R (about 2e-7 s here): a short run; 0.5 T_R: above the 0.4 T_R warning.
        for (f, time) in [(0.01, 0.001), (0.5, 0.02)] {
            let case = Case { dt: format!("RayleighFraction({f})"), time_s: time, ..Case::bed(engine) };
            let s = case.scene().unwrap_or_else(|e| panic!("{e}"));
            if f > 0.4 {
                assert!(
                    s.warnings.iter().any(|w| w.to_string().contains("T_R")),
                    "{engine}: no warning at {f} T_R: {:?}",
                    s.warnings
                );
            }
            runs_sanely(&case);
        }
    }
}

#[test]
fn restitution_friction_and_rolling_friction_at_their_extremes_run() {
    for engine in ENGINES {
        for (e, mu, mu_r) in [(0.01, 0.5, 0.1), (0.99, 0.5, 0.1), (0.5, 0.0, 0.0), (0.5, 2.0, 0.1), (0.5, 0.5, 1.0)] {
            let case = Case { restitution: e, friction: mu, rolling_friction: mu_r, ..Case::bed(engine) };
            runs_sanely(&case);
        }
    }
}

#[test]
fn a_size_ratio_of_ten_runs() {
    for engine in ENGINES {
        let case = Case { d_small_m: 1e-3, d_large_m: 1e-2, counts: (300, 4), time_s: 0.01, ..Case::bed(engine) };
        let o = runs_sanely(&case);
        assert_eq!(o.frame.len(), 304);
    }
}

#[test]
fn a_ten_metre_per_second_impact_on_the_floor_rebounds_at_the_restitution() {
    for engine in ENGINES {
        // One large sphere 1 mm above the floor at -10 m/s; 4 ms covers the impact (the sphere
        // engine's Hertz contact lasts about 0.4 ms here) and the rebound.
        let case = Case {
            counts: (0, 0),
            particles: r#"(class: "large", position: (0.015, 0.015, 0.004), velocity: (0.0, 0.0, -10.0))"#.into(),
            time_s: 0.004,
            dt: if engine == "Rapier" { "Fixed(2.0e-6)".into() } else { "RayleighFraction(0.1)".into() },
            ..Case::bed(engine)
        };
        let o = runs_sanely(&case);
        let vz = o.frame.velocity_m_per_s[0][2];
        // Rebound at e * 10 m/s less 4 ms of gravity (0.04 m/s). Measured: 4.924 on the sphere
        // engine (e off by 0.004: the damping calibration holds at 10 m/s too), and the same law
        // on rapier. 0.1 m/s is an error of 0.01 in e, half the verify tolerance.
        let want = 0.5 * 10.0 - 9.81 * 0.004;
        assert!((vz - want).abs() < 0.1, "{engine}: rebound {vz} m/s, want about {want}");
    }
}

#[test]
fn one_particle_comes_to_rest_on_the_floor_and_no_particles_run_empty() {
    for engine in ENGINES {
        let one = Case {
            counts: (0, 0),
            particles: r#"(class: "large", position: (0.015, 0.015, 0.01))"#.into(),
            time_s: 0.3,
            ..Case::bed(engine)
        };
        let o = runs_sanely(&one);
        let z = o.frame.position_m[0][2];
        // Resting on the floor: the centre at one radius, less the contact's static overlap.
        assert!((z - 3e-3).abs() < 0.1 * 3e-3, "{engine}: rests at z = {z}");
        assert!(o.frame.kinetic_energy_j() < 1e-9, "{engine}: still moving");
        let none = Case { counts: (0, 0), ..Case::bed(engine) };
        let o = runs_sanely(&none);
        assert_eq!(o.summary.mass_balance.inserted, 0);
        assert!(o.frame.is_empty());
    }
}

#[test]
fn deeply_overlapping_placed_particles_are_refused_with_the_cause_on_both_engines() {
    for engine in ENGINES {
        // Two large particles 2 mm apart at 6 mm diameter: 67% overlap.
        let case = Case {
            counts: (0, 0),
            particles:
                r#"(class: "large", position: (0.015, 0.015, 0.01)), (class: "large", position: (0.017, 0.015, 0.01))"#
                    .into(),
            ..Case::bed(engine)
        };
        let err = case.run().map(|_| ()).expect_err("a 67% overlap must stop the run");
        for part in ["unstable at step", "overlap", "particle", "in its contact with particle", "Likely cause"] {
            assert!(err.contains(part), "{engine}: message lacks {part:?}: {err}");
        }
    }
}

#[test]
fn slightly_overlapping_placed_particles_are_pushed_apart_on_both_engines() {
    for engine in ENGINES {
        // 5.9 mm apart at 6 mm: 1.7% overlap, resolved by the contact within a few steps.
        let case = Case {
            counts: (0, 0),
            particles: r#"(class: "large", position: (0.015, 0.015, 0.003)), (class: "large", position: (0.0209, 0.015, 0.003))"#
                .into(),
            time_s: 0.05,
            ..Case::bed(engine)
        };
        let o = runs_sanely(&case);
        let (a, b) = (o.frame.position_m[0], o.frame.position_m[1]);
        let gap = ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt();
        assert!(gap > 0.99 * 6e-3, "{engine}: centres {gap} m apart");
    }
}
