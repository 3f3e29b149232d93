//! The polyhedral engine on Rapier (rapier3d-f64): convex hulls from `shapes/` or balls, the
//! scene's walls as fixed solid colliders, rolling resistance. Two contact models:
//! - [`dem`] (`contact: Dem`, the default): the sphere engine's Hertz-Mindlin law on Rapier's
//!   broad phase and parry's manifolds, so both engines run one law;
//! - [`RapierEngine`] (`contact: Solver`, this module): Rapier's constraint solver, the fast
//!   approximate variant.
//!
//! # The solver model
//! Rapier solves contacts as velocity constraints with a soft position correction, not as a
//! force law. What each knob does, measured (tests in `tests/it/analytic_contacts.rs`, figures in
//! `hopper-dem verify`):
//! - **Restitution** is a velocity rule on newly touching points, applied after the substeps. A
//!   ball rebounds at exactly the input `e`, whatever the softness and dt; a cube landing
//!   face-down 1.3-2.2% below it (the four points of a face are solved in sequence and the cube
//!   picks up a little spin). It is not viscoelastic: no contact duration, no velocity
//!   dependence, and resting contacts get none.
//! - **Friction** is an exact Coulomb cone per manifold: a hull on an incline sticks below
//!   atan μ and slides above it, at the analytic acceleration.
//! - Each pair's friction and restitution: when the particles share one material, Rapier's
//!   Average combine rule reproduces the pair table exactly (grains c_g = pair(g, g), each wall
//!   material 2 pair(g, w) - c_g) and no collider carries a hook, so Rapier recycles contacts;
//!   otherwise a `MODIFY_SOLVER_CONTACTS` hook sets them (hooked pairs are never recycled).
//! - **Stiffness and damping** are one global spring on the penetration: the
//!   `contact_softness` natural frequency f and damping ratio ζ (the solver's CFM/ERP), for every
//!   pair alike; Rapier has no per-pair stiffness. We map the scene's materials onto it by the
//!   Hertz contact time: f = 1 / (2 t_c) of the softest, smallest class pair at the scene's
//!   largest speed (a linear spring with the same half period), limited to [`F_MIN_HZ`,
//!   `1 / (8 dt)`]. ζ = [`DAMPING_RATIO`] (critical): it only damps the position correction, since
//!   the rebound is set by the restitution rule, and ζ < 1 made settled beds ring. Contacts with
//!   walls use [`STATIC_STIFFNESS_FACTOR`] times f (at most 1 / (2 dt)).
//!
//! So the solver reproduces the input restitution and friction; what it cannot reproduce is a
//! Hertzian contact duration and stiffness per pair, or tangential history. Its steps are set by
//! the particles' travel alone, so it runs at steps several times the DEM law's.
//!
//! Rolling resistance (CDT or EPSD, as on the sphere engine) is computed after each step from
//! the manifolds' normal impulses and applied as torques during the next step (one step
//! stale). CDT is limited so it cannot reverse the rolling velocity within a step; EPSD's
//! rolling stiffness uses Rapier's contact spring k_n = m* (2π f)².
//!
//! Solver iterations grow with the particle mass ratio ([`solver_iterations`]).
//!
//! Settings that matter at the millimetre scale (see `docs/RAPIER-NOTES.md`): `length_unit`
//! is the smallest diameter, the velocity cap is lifted, sleeping is off, and the corrective
//! velocity is [`CORRECTIVE_SPEED_M_PER_S`].

mod contacts;
pub mod dem;
mod snapshot;
mod walls;

pub use contacts::{MaterialHooks, PairCoeffs, Side};

use super::{Engine, EngineError, Frame, InsertReport, NewParticle, ParticleId, StepStats, WallCommand};
use crate::scene::{ClassShape, Scene};
use contacts::{contact_pass, particle_tag, wall_tag, PassWorld, RollingState, SlotInfo};
use rapier3d_f64::glamx::{DQuat, DVec3};
use rapier3d_f64::prelude::*;
use std::collections::HashMap;

/// Lowest contact-spring frequency, Hz (below this, beds sink by more than a few % of d).
pub const F_MIN_HZ: f64 = 200.0;
/// Contact-spring frequency against walls over that between particles (capped at 1/(2 dt)).
/// Walls are steel or plexiglass, far stiffer than the grains, and Rapier's contact softness is
/// scaled by each constraint's effective mass, so a light grain pinned on the fixed gate under a
/// heavy one sinks by more the larger their mass ratio. At 4x, a ratio of 105 (the reduced
/// hopper's 14 mm cube on a 3 mm one) stays below the 0.5 d overlap stop; at 1x it reaches it.
/// Rapier's own defaults make static contacts 2x stiffer.
pub const STATIC_STIFFNESS_FACTOR: f64 = 4.0;
/// Damping ratio of the contact spring.
pub const DAMPING_RATIO: f64 = 1.0;
/// Largest speed at which the solver pushes overlapping bodies apart, m/s.
pub const CORRECTIVE_SPEED_M_PER_S: f64 = 0.3;
use super::MAX_OVERLAP_RATIO;

/// Per-class data: the collider shape, its mass properties, the material.
struct RClass {
    shape: SharedShape,
    material: u16,
    radius_m: f64,
    mass_kg: f64,
    inertia_mean_kg_m2: f64,
    density: f64,
}

/// One particle: its id, class and body.
#[derive(Debug, Clone, Copy)]
struct Body {
    id: ParticleId,
    class: u16,
    body: RigidBodyHandle,
}

/// A wall: its name, the fixed body that carries its pieces, whether it is present.
struct RWall {
    name: String,
    body: Option<RigidBodyHandle>,
}

/// The rapier engine.
pub struct RapierEngine {
    world: PhysicsWorld,
    hooks: MaterialHooks,
    /// Per-material friction and restitution whose Average combine rule reproduces the pair
    /// table, when there are such values: then no collider carries the hook.
    combined: Option<Vec<(f64, f64)>>,
    classes: Vec<RClass>,
    parts: Vec<Body>,
    walls: Vec<RWall>,
    roll: RollingState,
    torque: Vec<DVec3>,
    wall_force: Vec<DVec3>,
    time_s: f64,
    steps: u64,
    next_id: u64,
    max_dt_s: f64,
    any_rolling: bool,
    /// Contact spring natural frequency used, Hz.
    pub contact_frequency_hz: f64,
}

/// Gives the physics world a thread pool of its own, as large as the pool the engine is built
/// in. Rapier's step hands a BVH optimisation to a spare worker of the pool it runs in and waits
/// for it; in a pool whose every worker is such a step (several engines stepping in parallel, as
/// `hopper-dem verify` runs them) nobody is left to run it and all of them wait for ever. A pool
/// of its own always has the spare worker, or with one thread runs the task inline.
fn own_pool(world: &mut PhysicsWorld) -> Result<(), EngineError> {
    world.configure_thread_pool(rayon::current_num_threads()).map_err(|e| EngineError::Unsupported {
        engine: "rapier",
        what: format!("no thread pool for the physics world: {e}"),
    })
}

impl RapierEngine {
    /// Builds the engine for a scene (walls, no particles yet).
    pub fn new(scene: &Scene) -> Result<RapierEngine, EngineError> {
        let n_mat = scene.materials.len();
        let pairs = pair_table(scene);
        let any_rolling = pairs.iter().any(|p| p.rolling != crate::scene::schema::RollingModel::None);
        let classes = scene.classes.iter().map(build_class).collect::<Result<Vec<_>, _>>()?;
        let f_hz = contact_frequency_hz(scene);
        let d_min = scene.min_diameter_m();
        let mut world = PhysicsWorld::new();
        own_pool(&mut world)?;
        let g = scene.file.gravity;
        world.gravity = DVec3::new(g[0], g[1], g[2]);
        let ip = &mut world.integration_parameters;
        ip.dt = scene.dt_s;
        ip.length_unit = d_min;
        ip.normalized_max_linear_velocity = f64::MAX;
        ip.normalized_max_corrective_velocity = CORRECTIVE_SPEED_M_PER_S / d_min;
        ip.contact_softness = SpringCoefficients::new(f_hz, DAMPING_RATIO);
        let f_static = (STATIC_STIFFNESS_FACTOR * f_hz).min(0.5 / scene.dt_s);
        ip.static_contact_softness = SpringCoefficients::new(f_static, DAMPING_RATIO);
        ip.num_solver_iterations = solver_iterations(scene);
        let mut engine = RapierEngine {
            world,
            combined: combined_coefficients(scene, &pairs, n_mat),
            hooks: MaterialHooks { pairs, n_mat },
            classes,
            parts: vec![],
            walls: vec![],
            roll: RollingState { omega_contact: std::f64::consts::TAU * f_hz, ..Default::default() },
            torque: vec![],
            wall_force: vec![DVec3::ZERO; scene.file.walls.len()],
            time_s: 0.0,
            steps: 0,
            next_id: 0,
            max_dt_s: scene.limit.max_dt_s,
            any_rolling,
            contact_frequency_hz: f_hz,
        };
        engine.add_walls(scene)?;
        Ok(engine)
    }

    fn add_walls(&mut self, scene: &Scene) -> Result<(), EngineError> {
        let d_max = scene.classes.iter().map(|c| c.diameter_m).fold(0.0, f64::max);
        let thickness = 2.0 * d_max;
        let span = scene_span_m(scene);
        for (i, w) in scene.file.walls.iter().enumerate() {
            let unsupported = |what: String| EngineError::Unsupported { engine: "rapier", what };
            let wall = w
                .wall()
                .ok_or_else(|| unsupported(format!("wall \"{}\" of kind {} is not analytic", w.name(), w.kind())))?;
            let pieces = walls::colliders(&wall, thickness, span, scene.min_diameter_m())
                .ok_or_else(|| unsupported(format!("wall \"{}\": a facet hull failed", w.name())))?;
            let material = scene.material_id(w.material()).unwrap_or(0) as u16;
            let body = self.world.insert_body(RigidBodyBuilder::fixed());
            for p in pieces {
                let c = p.user_data(wall_tag(material, i as u32)).friction(0.0).restitution(0.0);
                let c = self.with_coefficients(c, material);
                self.world.insert_collider(c, Some(body));
            }
            self.walls.push(RWall { name: w.name().to_string(), body: Some(body) });
        }
        Ok(())
    }

    /// A collider with its material's combined coefficients, or with the hook that sets the
    /// pair's (a hook turns off Rapier's contact recycling for the pair, so it is used only
    /// when the combine rule cannot reproduce the table).
    fn with_coefficients(&self, c: ColliderBuilder, material: u16) -> ColliderBuilder {
        match self.combined.as_ref().and_then(|t| t.get(material as usize)) {
            Some(&(mu, e)) => c
                .friction(mu)
                .restitution(e)
                .friction_combine_rule(CoefficientCombineRule::Average)
                .restitution_combine_rule(CoefficientCombineRule::Average),
            None => c.active_hooks(ActiveHooks::MODIFY_SOLVER_CONTACTS),
        }
    }

    /// Whether the colliders carry the contact-modification hook.
    pub fn uses_hook(&self) -> bool {
        self.combined.is_none()
    }

    fn check(&self, max_overlap: f64, worst: Option<u32>, other: Option<Side>) -> Result<(), EngineError> {
        let q = self.world.quarantine();
        let bad = self.parts.iter().find(|b| {
            let rb = &self.world.bodies[b.body];
            !rb.translation().is_finite() || !rb.linvel().is_finite() || !rb.angvel().is_finite()
        });
        // Rapier disables bodies whose state became non-finite (its quarantine): name the first.
        let quarantined = q.bodies().first().and_then(|h| self.parts.iter().find(|b| b.body == *h));
        if let Some(b) = bad.or(quarantined).or_else(|| if q.is_empty() { None } else { self.parts.first() }) {
            return Err(self.unstable(b, "non-finite position or velocity".into()));
        }
        if max_overlap > MAX_OVERLAP_RATIO {
            let b = worst.and_then(|s| self.parts.get(s as usize)).or(self.parts.first());
            if let Some(b) = b {
                return Err(self.unstable(
                    b,
                    format!(
                        "overlap {max_overlap:.3} of the smaller diameter (limit {MAX_OVERLAP_RATIO}) {}",
                        self.partner(other)
                    ),
                ));
            }
        }
        Ok(())
    }

    /// Names the other side of a contact.
    fn partner(&self, other: Option<Side>) -> String {
        match other {
            Some(Side::Wall { wall, .. }) => format!(
                "in its contact with wall \"{}\"",
                self.walls.get(wall as usize).map_or("?", |w| w.name.as_str())
            ),
            Some(Side::Particle { slot, .. }) => match self.parts.get(slot as usize) {
                Some(b) => format!("in its contact with particle {} (class {})", b.id.0, b.class),
                None => String::new(),
            },
            None => String::new(),
        }
    }

    fn unstable(&self, b: &Body, what: String) -> EngineError {
        let x = self.world.bodies[b.body].translation();
        EngineError::Unstable {
            step: self.steps,
            time_s: self.time_s,
            what,
            particle: b.id.0,
            position_m: [x.x, x.y, x.z],
            cause: format!(
                "a particle travels too far in one step or the contact spring ({:.0} Hz) is too soft for the load; lower dt",
                self.contact_frequency_hz
            ),
        }
    }
}

/// The contact-spring frequency for a scene, Hz: 1 / (2 t_c) of the Hertz contact time of the
/// smallest class against itself at the scene's largest speed, within [F_MIN_HZ, 1 / (8 dt)].
pub fn contact_frequency_hz(scene: &Scene) -> f64 {
    use crate::material::normal::hertz_contact_duration_s;
    let v = scene.limit.max_speed_m_per_s;
    let tc = scene
        .classes
        .iter()
        .filter_map(|c| {
            let law = scene.pair(c.material, c.material)?;
            Some(hertz_contact_duration_s(law.e_star_pa, 0.5 * c.radius_m(), 0.5 * c.mass_kg, v))
        })
        .fold(f64::INFINITY, f64::min);
    let f = if tc.is_finite() { 0.5 / tc } else { F_MIN_HZ };
    f.min(0.125 / scene.dt_s).max(F_MIN_HZ)
}

/// Whether the solver model needs the contact-modification hook for this scene (its pair table
/// is not reproduced by Rapier's Average combine rule).
pub fn solver_needs_hook(scene: &Scene) -> bool {
    let n_mat = scene.materials.len();
    combined_coefficients(scene, &pair_table(scene), n_mat).is_none()
}

/// Each material pair's coefficients, `[a * n_mat + b]` (zeros for a pair the scene lacks).
fn pair_table(scene: &Scene) -> Vec<PairCoeffs> {
    let n_mat = scene.materials.len();
    let mut pairs = Vec::with_capacity(n_mat * n_mat);
    for a in 0..n_mat {
        for b in 0..n_mat {
            pairs.push(match scene.pair(a, b) {
                Some(p) => PairCoeffs {
                    friction: p.friction,
                    restitution: p.restitution,
                    rolling_friction: p.rolling_friction,
                    rolling: p.rolling,
                },
                None => PairCoeffs {
                    friction: 0.0,
                    restitution: 0.0,
                    rolling_friction: 0.0,
                    rolling: crate::scene::schema::RollingModel::None,
                },
            });
        }
    }
    pairs
}

/// Per-material (friction, restitution) whose averages reproduce every pair a scene can
/// produce, if the scene's particles share one material: c_g = pair(g, g) for the grains' g,
/// c_w = 2 pair(g, w) - c_g for each wall material w (walls never meet walls), within [0, ∞)
/// for friction and [0, 1] for restitution. `None` otherwise (the hook is needed).
fn combined_coefficients(scene: &Scene, pairs: &[PairCoeffs], n_mat: usize) -> Option<Vec<(f64, f64)>> {
    let g = scene.classes.first()?.material;
    if scene.classes.iter().any(|c| c.material != g) {
        return None;
    }
    let gg = pairs[g * n_mat + g];
    let mut out = vec![(gg.friction, gg.restitution); n_mat];
    for (m, o) in out.iter_mut().enumerate().filter(|(m, _)| *m != g) {
        let gw = pairs[g * n_mat + m];
        *o = (2.0 * gw.friction - gg.friction, 2.0 * gw.restitution - gg.restitution);
        let exact = (0.5 * (o.0 + gg.friction) - gw.friction).abs() <= 1e-12
            && (0.5 * (o.1 + gg.restitution) - gw.restitution).abs() <= 1e-12;
        if o.0 < 0.0 || !(0.0..=1.0).contains(&o.1) || !exact {
            return None;
        }
    }
    Some(out)
}

/// Solver iterations: Rapier's 4, plus 2 per decade of the largest to smallest particle mass
/// ratio, at most 16. Projected Gauss-Seidel converges slowly when a light grain is pinned under
/// a heavy one: with 4 iterations a 14 mm hull landing on a 3 mm one on the gate (mass ratio 105)
/// drove it 0.5 d deep.
pub fn solver_iterations(scene: &Scene) -> usize {
    let m = |f: fn(f64, f64) -> f64, x: f64| scene.classes.iter().map(|c| c.mass_kg).fold(x, f);
    let ratio = m(f64::max, 0.0) / m(f64::min, f64::INFINITY);
    let extra = if ratio.is_finite() && ratio > 1.0 { (2.0 * ratio.log10()).ceil() as usize } else { 0 };
    (4 + extra).min(16)
}

/// Size of the scene (for plane extents), m.
pub(super) fn scene_span_m(scene: &Scene) -> f64 {
    2.0 * (scene.limit.max_speed_m_per_s.powi(2) / scene.file.gravity_m_per_s2().max(1e-9)).max(0.5)
}

/// The collider shape of a class: a ball, or its hull scaled to the class's equivalent
/// diameter about its centroid.
pub(super) fn class_shape(c: &crate::scene::Class) -> Result<SharedShape, EngineError> {
    Ok(match &c.shape {
        ClassShape::Sphere => SharedShape::ball(c.radius_m()),
        ClassShape::Hull(h) => {
            let s = c.diameter_m / h.equivalent_diameter();
            let com = h.centroid();
            let pts: Vec<DVec3> = h.vertices.iter().map(|v| walls::dv(&((v - com) * s))).collect();
            SharedShape::convex_hull(&pts).ok_or_else(|| EngineError::Unsupported {
                engine: "rapier",
                what: format!("class \"{}\": the hull of \"{}\" failed to build", c.name, h.name),
            })?
        }
    })
}

fn build_class(c: &crate::scene::Class) -> Result<RClass, EngineError> {
    let density = c.mass_kg / (std::f64::consts::PI * c.diameter_m.powi(3) / 6.0);
    let shape = class_shape(c)?;
    let mp = shape.mass_properties(density);
    let pi = mp.principal_inertia();
    Ok(RClass {
        shape,
        material: c.material as u16,
        radius_m: c.radius_m(),
        mass_kg: mp.mass(),
        inertia_mean_kg_m2: (pi.x + pi.y + pi.z) / 3.0,
        density,
    })
}

fn quat(q: &[f64; 4]) -> DQuat {
    let n = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt();
    if n > 0.0 && n.is_finite() {
        DQuat::from_xyzw(q[1] / n, q[2] / n, q[3] / n, q[0] / n)
    } else {
        DQuat::IDENTITY
    }
}

impl Engine for RapierEngine {
    fn name(&self) -> &'static str {
        "rapier"
    }

    fn snapshot(&self) -> Result<Vec<u8>, EngineError> {
        let mut out = vec![];
        self.write_snapshot_into(&mut out)?;
        Ok(out)
    }

    fn write_snapshot(&self, out: &mut dyn std::io::Write) -> Result<(), EngineError> {
        self.write_snapshot_into(out)
    }

    fn restore(&mut self, bytes: &[u8]) -> Result<(), EngineError> {
        self.restore_bytes(bytes)
    }

    fn max_stable_dt_s(&self) -> f64 {
        self.max_dt_s
    }

    fn insert(&mut self, batch: &[NewParticle]) -> InsertReport {
        let mut rep = InsertReport::default();
        for np in batch {
            let finite = np.pose_is_finite();
            let Some(c) = self.classes.get(np.class as usize).filter(|_| finite) else {
                rep.rejected += 1;
                continue;
            };
            let v = |a: &[f64; 3]| DVec3::new(a[0], a[1], a[2]);
            let rb = RigidBodyBuilder::dynamic()
                .pose(Pose::from_parts(v(&np.position_m), quat(&np.orientation)))
                .linvel(v(&np.velocity_m_per_s))
                .angvel(v(&np.angular_velocity_rad_per_s))
                .can_sleep(false);
            let body = self.world.insert_body(rb);
            let slot = self.parts.len() as u32;
            let col =
                ColliderBuilder::new(c.shape.clone()).density(c.density).user_data(particle_tag(c.material, slot));
            let col = self.with_coefficients(col, c.material);
            self.world.insert_collider(col, Some(body));
            self.parts.push(Body { id: ParticleId(self.next_id), class: np.class, body });
            self.next_id += 1;
            rep.placed += 1;
        }
        self.torque.resize(self.parts.len(), DVec3::ZERO);
        rep
    }

    fn remove(&mut self, ids: &[ParticleId]) {
        if ids.is_empty() {
            return;
        }
        let gone: std::collections::HashSet<ParticleId> = ids.iter().copied().collect();
        let mut kept = Vec::with_capacity(self.parts.len());
        let mut kept_torque = Vec::with_capacity(self.parts.len());
        for (b, t) in self.parts.iter().zip(&self.torque) {
            if gone.contains(&b.id) {
                self.world.remove_body(b.body);
            } else {
                kept.push(*b);
                kept_torque.push(*t);
            }
        }
        self.parts = kept;
        self.torque = kept_torque;
        // Slots moved: retag the colliders so contacts find their particles.
        let mut moved: HashMap<RigidBodyHandle, u32> = HashMap::with_capacity(self.parts.len());
        for (s, b) in self.parts.iter().enumerate() {
            moved.insert(b.body, s as u32);
        }
        for (_, col) in self.world.colliders.iter_mut() {
            if let (Some(p), Side::Particle { material, .. }) = (col.parent(), Side::of(col.user_data)) {
                if let Some(&s) = moved.get(&p) {
                    col.user_data = particle_tag(material, s);
                }
            }
        }
    }

    fn command(&mut self, cmd: &WallCommand) -> Result<(), EngineError> {
        match cmd {
            WallCommand::Remove(name) => {
                let w = self
                    .walls
                    .iter_mut()
                    .find(|w| &w.name == name)
                    .ok_or_else(|| EngineError::NoSuchWall(name.clone()))?;
                if let Some(b) = w.body.take() {
                    self.world.remove_body(b);
                }
                Ok(())
            }
        }
    }

    fn step(&mut self, dt_s: f64) -> Result<StepStats, EngineError> {
        self.world.integration_parameters.dt = dt_s;
        if self.any_rolling {
            for (b, t) in self.parts.iter().zip(&self.torque) {
                let rb = &mut self.world.bodies[b.body];
                rb.reset_torques(false);
                rb.add_torque(*t, false);
            }
        }
        self.world.step_with_events(&self.hooks, &());
        self.time_s += dt_s;
        self.steps += 1;
        // Per-slot data, looked up on demand (no per-step copy of every particle).
        let (parts, classes) = (&self.parts, &self.classes);
        let slot = |i: u32| {
            let b = &parts[i as usize];
            let c = &classes[b.class as usize];
            SlotInfo { body: b.body, radius_m: c.radius_m, mass_kg: c.mass_kg, inertia_kg_m2: c.inertia_mean_kg_m2 }
        };
        self.torque.iter_mut().for_each(|t| *t = DVec3::ZERO);
        self.wall_force.iter_mut().for_each(|f| *f = DVec3::ZERO);
        let world = PassWorld {
            narrow: &self.world.narrow_phase,
            colliders: &self.world.colliders,
            bodies: &self.world.bodies,
            slots: &slot,
            hooks: &self.hooks,
        };
        let st = contact_pass(&world, &mut self.roll, dt_s, &mut self.torque, &mut self.wall_force);
        self.check(st.max_overlap_ratio, st.worst_slot, st.worst_other)?;
        Ok(StepStats { contacts: st.contacts, max_overlap_ratio: st.max_overlap_ratio })
    }

    fn time_s(&self) -> f64 {
        self.time_s
    }

    fn steps(&self) -> u64 {
        self.steps
    }

    fn len(&self) -> usize {
        self.parts.len()
    }

    fn frame(&self, out: &mut Frame) {
        out.time_s = self.time_s;
        out.id.clear();
        out.class.clear();
        out.position_m.clear();
        out.velocity_m_per_s.clear();
        out.angular_velocity_rad_per_s.clear();
        out.orientation.clear();
        out.radius_m.clear();
        out.mass_kg.clear();
        out.inertia_kg_m2.clear();
        for b in &self.parts {
            let rb = &self.world.bodies[b.body];
            let c = &self.classes[b.class as usize];
            let (x, v, w, q) = (rb.translation(), rb.linvel(), rb.angvel(), *rb.rotation());
            out.id.push(b.id);
            out.class.push(b.class);
            out.position_m.push([x.x, x.y, x.z]);
            out.velocity_m_per_s.push([v.x, v.y, v.z]);
            out.angular_velocity_rad_per_s.push([w.x, w.y, w.z]);
            out.orientation.push([q.w, q.x, q.y, q.z]);
            out.radius_m.push(c.radius_m);
            out.mass_kg.push(rb.mass());
            out.inertia_kg_m2.push(axis_inertia(rb, w, c.inertia_mean_kg_m2));
        }
        out.wall_force_n = self.wall_force.iter().map(|f| [f.x, f.y, f.z]).collect();
    }

    fn memory_bytes(&self) -> usize {
        let per_body = std::mem::size_of::<RigidBody>() + std::mem::size_of::<Collider>() + std::mem::size_of::<Body>();
        let pairs = self.world.narrow_phase.contact_pairs().count();
        self.parts.len() * per_body + pairs * (std::mem::size_of::<ContactPair>() + 4 * 128)
    }
}

/// Moment of inertia about the current rotation axis, kg m² (so that ½ I ω² is the rotational
/// energy of a body whose inertia is not isotropic); the mean principal moment when at rest.
fn axis_inertia(rb: &RigidBody, w: DVec3, mean: f64) -> f64 {
    let wn = w.length();
    if wn <= 0.0 {
        return mean;
    }
    let mp = &rb.mass_properties().local_mprops;
    let frame = *rb.rotation() * mp.principal_inertia_local_frame;
    let local = frame.inverse() * (w / wn);
    let pi = mp.principal_inertia();
    local.x * local.x * pi.x + local.y * local.y * pi.y + local.z * local.z * pi.z
}
