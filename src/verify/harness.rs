//! Building blocks of the verification cases: small scenes made in code, and a driver that
//! steps the sphere engine while watching the quantities the analytic answers speak of.

use crate::engine::sphere::SphereEngine;
use crate::engine::{Engine, Frame, NewParticle};
use crate::scene::schema::*;
use crate::scene::{self, Scene};
use std::collections::BTreeMap;
use std::path::Path;

/// Glass: ρ 2500 kg/m³, G 2.0e10 Pa (E 4.8e10), ν 0.2 (Chung & Ooi 2011 test 1 uses glass).
pub const GLASS: MaterialSpec = MaterialSpec { density: 2500.0, shear_modulus: 2.0e10, poisson: 0.2 };
/// Steel wall: ρ 7800, G 7.9e10, ν 0.3.
pub const STEEL: MaterialSpec = MaterialSpec { density: 7800.0, shear_modulus: 7.9e10, poisson: 0.3 };
/// A soft grain (coke-like after DEM softening): ρ 1000, G 1e7, ν 0.25.
pub const SOFT: MaterialSpec = MaterialSpec { density: 1000.0, shear_modulus: 1.0e7, poisson: 0.25 };

/// Contact coefficients of a verification scene.
#[derive(Debug, Clone, Copy)]
pub struct Coeffs {
    /// Restitution.
    pub e: f64,
    /// Sliding friction.
    pub mu: f64,
    /// Rolling friction.
    pub mu_r: f64,
    /// Rolling model.
    pub rolling: RollingModel,
}

impl Coeffs {
    /// Elastic, frictionless.
    pub const ELASTIC: Coeffs = Coeffs { e: 1.0, mu: 0.0, mu_r: 0.0, rolling: RollingModel::None };
}

/// A one-class scene: particles of `diameter_m` of `grain`, walls of `wall`, no stages.
pub fn scene(
    grain: MaterialSpec,
    wall: MaterialSpec,
    diameter_m: f64,
    c: Coeffs,
    walls: Vec<WallSpec>,
    gravity: Vec3,
    dt: TimeStep,
) -> Scene {
    scene_of(scene_file(grain, wall, diameter_m, c, walls, gravity, dt))
}

/// The scene of a verification file (one of [`scene_file`]'s, changed by the case).
pub fn scene_of(file: SceneFile) -> Scene {
    scene::from_file(Path::new("<verify>"), file).unwrap_or_else(|e| panic!("verification scene is invalid: {e}"))
}

/// The file of [`scene`], for a case that adds to it (a second class, say).
pub fn scene_file(
    grain: MaterialSpec,
    wall: MaterialSpec,
    diameter_m: f64,
    c: Coeffs,
    walls: Vec<WallSpec>,
    gravity: Vec3,
    dt: TimeStep,
) -> SceneFile {
    let mut materials = BTreeMap::new();
    materials.insert("grain".to_string(), grain);
    materials.insert("wall".to_string(), wall);
    let it = |a: &str, b: &str| InteractionSpec {
        a: a.into(),
        b: b.into(),
        restitution: c.e,
        friction: c.mu,
        rolling_friction: c.mu_r,
    };
    SceneFile {
        name: "verify".into(),
        seed: 1,
        engine: EngineChoice::Sphere,
        gravity,
        dt,
        materials,
        interactions: vec![it("grain", "grain"), it("grain", "wall")],
        rolling_model: c.rolling,
        twisting_model: TwistingModel::None,
        contact: ContactModel::default(),
        classes: vec![ClassSpec {
            name: "p".into(),
            material: "grain".into(),
            diameter: diameter_m,
            shape: ShapeSpec::Sphere,
            count: None,
            mass_fraction: None,
        }],
        total_mass: None,
        walls,
        particles: vec![PlacedParticle {
            class: "p".into(),
            position: [0.0; 3],
            velocity: [0.0; 3],
            angular_velocity: [0.0; 3],
        }],
        stages: vec![StageSpec::Run { time: 1.0 }],
        measure: MeasureSpec::default(),
        output: OutputSpec::default(),
        neighbor_skin: None,
        hull_reuse_gap: None,
        hull_overlap: Default::default(),
    }
}

/// A floor plane at z = 0 of the wall material.
pub fn floor() -> WallSpec {
    WallSpec::Plane { name: "floor".into(), material: "wall".into(), point: [0.0; 3], normal: [0.0, 0.0, 1.0] }
}

/// A closed cube of side `l` (m) from the origin, of the wall material.
pub fn closed_box(l: f64) -> WallSpec {
    WallSpec::Box { name: "box".into(), material: "wall".into(), min: [0.0; 3], max: [l; 3], open_top: false }
}

/// A particle of class 0.
pub fn particle(x: Vec3, v: Vec3, w: Vec3) -> NewParticle {
    NewParticle {
        class: 0,
        position_m: x,
        velocity_m_per_s: v,
        angular_velocity_rad_per_s: w,
        orientation: [1.0, 0.0, 0.0, 0.0],
    }
}

/// A sphere engine with the given particles inserted.
pub fn engine(s: &Scene, ps: &[NewParticle]) -> SphereEngine {
    let mut e = SphereEngine::new(s).unwrap_or_else(|err| panic!("{err}"));
    let rep = e.insert(ps);
    assert_eq!(rep.rejected, 0, "verification particles rejected");
    e
}

/// Steps until `done(frame, step)` or `max_steps`; returns the frame at the end.
pub fn run_until(e: &mut SphereEngine, dt: f64, max_steps: u64, mut done: impl FnMut(&Frame, u64) -> bool) -> Frame {
    let mut f = Frame::default();
    for s in 0..max_steps {
        e.step(dt).unwrap_or_else(|err| panic!("verification run failed: {err}"));
        e.frame(&mut f);
        if done(&f, s) {
            break;
        }
    }
    f
}

/// Tracks one contact's start, end and peak overlap from a per-step overlap signal, with
/// linear interpolation of the zero crossings.
#[derive(Debug, Default, Clone, Copy)]
pub struct ContactClock {
    /// Time of first overlap, s.
    pub start_s: Option<f64>,
    /// Time of separation, s.
    pub end_s: Option<f64>,
    /// Peak overlap, m.
    pub peak_m: f64,
    last: Option<(f64, f64)>,
}

impl ContactClock {
    /// Feeds the overlap (negative for a gap) at time t.
    pub fn feed(&mut self, t: f64, overlap: f64) {
        if let Some((t0, o0)) = self.last {
            let cross = |t0: f64, o0: f64| t0 + (t - t0) * (o0 / (o0 - overlap));
            if self.start_s.is_none() && o0 <= 0.0 && overlap > 0.0 {
                self.start_s = Some(cross(t0, o0));
            } else if self.start_s.is_some() && self.end_s.is_none() && o0 > 0.0 && overlap <= 0.0 {
                self.end_s = Some(cross(t0, o0));
            }
        }
        self.peak_m = self.peak_m.max(overlap);
        self.last = Some((t, overlap));
    }

    /// Contact duration, s.
    pub fn duration_s(&self) -> Option<f64> {
        Some(self.end_s? - self.start_s?)
    }
}

/// Largest displacement of a particle's centre between frames `a` and `b` of the same
/// particles, m.
pub fn max_drift(a: &Frame, b: &Frame) -> f64 {
    (0..a.len())
        .map(|i| (0..3).map(|k| (a.position_m[i][k] - b.position_m[i][k]).powi(2)).sum::<f64>().sqrt())
        .fold(0.0, f64::max)
}
