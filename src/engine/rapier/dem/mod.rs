//! The rapier engine with the DEM contact law (`contact: Dem`, the default): parry's contact
//! manifolds find the contacts, and the project's own Hertz-Mindlin law computes the forces,
//! the same law as on the sphere engine.
//!
//! # What runs where
//! - Detection: Verlet lists over every particle (a hull by its bounding sphere) find the
//!   candidate pairs ([`balls`]). Pairs of two hulls get their contact in the engine's own pair
//!   table ([`hulls`]) from the particles' poses: their penetration depth ([`sat`], the
//!   default) or parry's manifold. Hulls meet walls through the walls'
//!   convex pieces (the facets and slabs of [`super::walls`], indexed once in a parry BVH): at
//!   each build of the lists every hull takes the pieces it may reach, and the wall pair table
//!   ([`wall_pairs`]) gets their parry manifolds from the hulls' poses as well. Every point's
//!   gap is measured from the current poses, never a step stale; a manifold's points are kept
//!   from step to step only while that changes no gap by more than the scene's `hull_reuse_gap`
//!   ([`dispatcher`]);
//!   two polyhedra are searched by parry's own steps run in [`search`], which allocate less.
//!   Pairs recorded apart are not searched again until their relative motion could have closed
//!   the gap ([`dispatcher`]). No Rapier pipeline runs: no broad phase, narrow phase, solver or
//!   integrator of Rapier's, and no hook.
//! - The lists find every pair with a ball, with the pair's springs kept in them. Ball pairs
//!   get the sphere kernel ([`crate::material::contact::evaluate`], four at a time in the
//!   sphere engine's lane kernel) from the centres, as on the sphere engine; a ball on a hull
//!   gets the one point of the hull's surface nearest its centre
//!   ([`crate::shape::convex::ConvexSolid::closest`], exact, no GJK) and the polyhedral law with
//!   that point, which is the sphere law with the hull's lever arm. Balls meet walls through
//!   the analytic walls and the shared [`crate::engine::wall_contact::ball_on_walls`], tested
//!   only when within reach of one at the lists' last build.
//! - Hull-hull and hull-wall pairs go through parry's manifolds and the
//!   polyhedral law of [`crate::material::manifold`] (its docs give the normal law, the
//!   equivalent radius and how a manifold's points share the force). For hull pairs the law's
//!   normal and points are the pair's penetration depth's ([`sat`], `hull_overlap: Depth`, the
//!   default) or parry's clipped ones (`hull_overlap: Manifold`). A
//!   hull touching two facets of a faceted wall at a seam meets the same vertex in both
//!   manifolds: only the deeper point is kept, so a seam does not push twice.
//! - Integration is the sphere engine's velocity Verlet: half kick, drift, forces at the
//!   half-step velocities, half kick. Balls turn by [`crate::engine::motion::integrate_orientation`]
//!   with ω kicked by T / I; hulls carry their angular momentum, and ω follows from it and the
//!   orientation ([`crate::engine::motion::drift_rotation`]).
//! - Tangential and rolling springs are kept per contact (pairs with a ball in the lists,
//!   hull pairs in their table, hulls' wall contacts by wall and piece) and dropped
//!   when the contact ends.
//!
//! Detection runs in coordinates scaled by [`DemEngine::scale`] (1 / the smallest diameter), so
//! that particles are about one length unit: parry's tolerances assume that size (GJK's and
//! EPA's, and its manifold reuse while the points moved less than 1e-3).
//!
//! Contacts are summed in a fixed order after a parallel evaluation (the lists' pairs with a
//! ball, the hull pair table's, then the hull-wall pairs by slot, wall and piece), so a run is
//! bit-identical for any thread count and after a restore.

mod balls;
mod dispatcher;
mod forces;
mod hulls;
pub mod ledger;
mod manifolds;
mod sat;
mod search;
mod state;
mod wall_pairs;

pub use sat::ROUND_REACH;

use super::walls;
use crate::engine::motion::{angular_momentum, Inertia};
use crate::engine::wall_contact::WallHistory;
use crate::engine::{Engine, EngineError, Frame, InsertReport, NewParticle, ParticleId, StepStats, WallCommand};
use crate::geometry::Wall;
use crate::material::contact::{Law, PairConst};
use crate::material::manifold::History;
use crate::math::V3;
use crate::scene::schema::RollingModel;
use crate::scene::{ClassShape, Scene};
use crate::shape::convex::ConvexSolid;
use rapier3d_f64::glamx::{DQuat, DVec3};
use rapier3d_f64::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::sync::Arc;

/// Key of a contact's history: the two particle ids, or a particle id and
/// `u64::MAX - (wall << 48 | piece)` for a hull's contact with a wall piece.
pub(crate) type PairKey = (u64, u64);

/// Contact histories by pair. The keys are integers the process does not choose, so a fixed
/// seed is safe, and nothing iterates the map in its own order (snapshots sort it).
pub(crate) type Histories = HashMap<PairKey, History, foldhash::fast::FixedState>;

/// Per-class data.
#[derive(Debug, Clone)]
struct DClass {
    shape: SharedShape,
    /// Outward face normals of the hull, body frame (none for a ball).
    faces: Vec<DVec3>,
    /// The hull in metres, body frame, for balls' contacts (none for a ball).
    solid: Option<Arc<ConvexSolid>>,
    /// The detection hull's data for the penetration depth's search (none for a ball).
    sat: Option<Arc<sat::Prepared>>,
    /// [`dispatcher::reach`] of `shape`, detection units.
    reach: f64,
    ball: bool,
    material: u16,
    radius_m: f64,
    mass_kg: f64,
    inertia: Inertia,
    /// ½ dt / m and ½ dt / I factors are computed per step from these (balls: I = 0.4 m r²).
    ball_inertia_kg_m2: f64,
}

/// A wall: its analytic geometry (for balls), whether present (its pieces, for hulls, are in
/// [`wall_pairs::Pieces`]).
struct DWall {
    name: String,
    wall: Wall,
    material: u16,
    active: bool,
}

/// Particle state, struct-of-arrays, SI.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub(crate) struct Parts {
    id: Vec<ParticleId>,
    class: Vec<u16>,
    /// Centres, m.
    x: Vec<V3>,
    /// Velocities, m/s.
    v: Vec<V3>,
    /// Angular velocities, rad/s.
    w: Vec<V3>,
    /// Angular momenta of hulls, kg m²/s (unused for balls).
    l: Vec<V3>,
    /// Orientations (w, x, y, z).
    q: Vec<[f64; 4]>,
    /// Forces of the last evaluation, N.
    f: Vec<V3>,
    /// Torques of the last evaluation, N·m.
    t: Vec<V3>,
    /// Wall-contact history of the balls within reach of a wall until the next list build
    /// (none for hulls, whose wall contacts are the wall pair table's, nor for balls out of
    /// reach).
    wall_hist: Vec<Option<Box<WallHistory>>>,
}

/// The rapier engine with the DEM law.
pub struct DemEngine {
    classes: Vec<DClass>,
    /// Radius of each class, m, and whether it is a ball: the force pass's views of the classes.
    class_radius_m: Vec<f64>,
    class_ball: Vec<bool>,
    p: Parts,
    walls: Vec<DWall>,
    /// Contact constants by class pair, `[ci * n_class + cj]`.
    pair_consts: Vec<PairConst>,
    /// Contact constants of a class against a wall material, `[ci * n_mat + m]`.
    wall_consts: Vec<PairConst>,
    n_class: usize,
    n_mat: usize,
    /// The hulls' wall contacts' histories.
    history: Histories,
    /// The particles' Verlet lists, holding the pairs with a ball (which never reach Rapier).
    balls: balls::BallPairs,
    /// The pairs of two hulls with their manifolds and histories.
    hull_pairs: hulls::HullPairs,
    /// The walls' convex pieces, for hulls.
    pieces: wall_pairs::Pieces,
    /// The pairs of a hull and a wall piece with their manifolds (their histories are in
    /// `history`).
    wall_pairs: wall_pairs::WallPairs,
    /// Inverse inertia tensors at this step's orientations, world frame (filled by the force
    /// pass, not part of the state).
    inv_inertia: Vec<nalgebra::Matrix3<f64>>,
    /// Per particle, whether it is a ball within reach of an active wall until the balls' next
    /// list build (marked at each build, not part of the state).
    near_wall: Vec<bool>,
    gravity: V3,
    /// Prediction distance of detection, in detection units.
    prediction: f64,
    /// Detection coordinates per metre (1 / the smallest diameter).
    pub scale: f64,
    /// The dispatcher of the hull pair table and the wall pair table.
    dispatcher: dispatcher::CoherentManifolds,
    time_s: f64,
    steps: u64,
    next_id: u64,
    max_dt_s: f64,
    wall_force: Vec<V3>,
    /// The manifolds of the last step, while asked for ([`DemEngine::keep_ledger`]).
    ledger: ledger::Ledger,
    /// Whether hull pairs' overlap is their penetration depth ([`sat`]), else parry's manifold's.
    depth: bool,
}

fn gv(v: &V3) -> DVec3 {
    DVec3::new(v.x, v.y, v.z)
}

/// The detection pose of a particle at `x` (m) turned by `q`, in coordinates scaled by `k`.
fn pose(x: &V3, q: &[f64; 4], k: f64) -> Pose {
    Pose::from_parts(gv(x) * k, DQuat::from_xyzw(q[1], q[2], q[3], q[0]))
}

/// A collider builder's shape and position scaled by `k` (walls are built in metres).
fn scaled(b: ColliderBuilder, k: f64) -> Option<(SharedShape, Pose)> {
    let sh = &b.shape;
    let shape = if let Some(p) = sh.as_convex_polyhedron() {
        SharedShape::new(p.clone().scaled(DVec3::splat(k))?)
    } else if let Some(c) = sh.as_cuboid() {
        SharedShape::new(c.scaled(DVec3::splat(k)))
    } else {
        return None;
    };
    Some((shape, Pose::from_parts(b.position.translation * k, b.position.rotation)))
}

fn build_class(c: &crate::scene::Class, k: f64) -> Result<DClass, EngineError> {
    let shape = super::class_shape(c)?;
    let ball = matches!(c.shape, ClassShape::Sphere);
    let density = c.mass_kg / (std::f64::consts::PI * c.diameter_m.powi(3) / 6.0);
    let ball_inertia_kg_m2 = 0.4 * c.mass_kg * c.radius_m() * c.radius_m();
    let inertia = if ball {
        Inertia { moments_kg_m2: V3::repeat(ball_inertia_kg_m2), axes: nalgebra::UnitQuaternion::identity() }
    } else {
        let mp = shape.mass_properties(density);
        let (pi, fr) = (mp.principal_inertia(), mp.principal_inertia_local_frame);
        let axes = nalgebra::UnitQuaternion::new_normalize(nalgebra::Quaternion::new(fr.w, fr.x, fr.y, fr.z));
        Inertia { moments_kg_m2: V3::new(pi.x, pi.y, pi.z), axes }
    };
    // The same shape, in detection coordinates.
    let detect = if ball {
        SharedShape::ball(c.radius_m() * k)
    } else {
        let p = shape.as_convex_polyhedron().cloned().and_then(|p| p.scaled(DVec3::splat(k)));
        SharedShape::new(p.ok_or_else(|| EngineError::Unsupported {
            engine: "rapier",
            what: format!("class \"{}\": its hull could not be scaled for detection", c.name),
        })?)
    };
    let solid = shape.as_convex_polyhedron().filter(|_| !ball).map(|p| Arc::new(ConvexSolid::from_parry(p)));
    let sat = detect.as_convex_polyhedron().filter(|_| !ball).map(|p| Arc::new(sat::Prepared::new(p)));
    Ok(DClass {
        faces: manifolds::face_normals(&*shape),
        solid,
        sat,
        reach: dispatcher::reach(&*detect),
        shape: detect,
        ball,
        material: c.material as u16,
        radius_m: c.radius_m(),
        mass_kg: c.mass_kg,
        inertia,
        ball_inertia_kg_m2,
    })
}

impl DemEngine {
    /// Builds the engine for a scene (walls, no particles yet).
    pub fn new(scene: &Scene) -> Result<DemEngine, EngineError> {
        let n_mat = scene.materials.len();
        let none =
            Law { e_star: 0.0, g_star: 0.0, damp: 0.0, mu: 0.0, mu_r: 0.0, rolling: RollingModel::None, g_twist: 0.0 };
        let law = |a: u16, b: usize| scene.pair(a as usize, b).map_or(none, Law::from_pair);
        let scale = 1.0 / scene.min_diameter_m();
        let classes = scene.classes.iter().map(|c| build_class(c, scale)).collect::<Result<Vec<_>, _>>()?;
        let mut pair_consts = vec![];
        for a in &classes {
            for b in &classes {
                let l = law(a.material, b.material as usize);
                pair_consts.push(PairConst::new(&l, a.radius_m, a.mass_kg, b.radius_m, b.mass_kg));
            }
        }
        let mut wall_consts = vec![];
        for a in &classes {
            for m in 0..n_mat {
                let l = law(a.material, m);
                wall_consts.push(PairConst::new(&l, a.radius_m, a.mass_kg, f64::INFINITY, f64::INFINITY));
            }
        }
        let g = scene.file.gravity;
        let max_radius = classes.iter().map(|c| c.shape.compute_local_bounding_sphere().radius).fold(0.0, f64::max);
        // Detection runs at one unit per smallest diameter, so the fraction is in units.
        let dispatch = dispatcher::CoherentManifolds::new(max_radius, scene.hull_reuse_gap());
        let mut engine = DemEngine {
            n_class: classes.len(),
            class_radius_m: classes.iter().map(|c| c.radius_m).collect(),
            class_ball: classes.iter().map(|c| c.ball).collect(),
            classes,
            p: Parts::default(),
            walls: vec![],
            pair_consts,
            wall_consts,
            n_mat,
            history: Histories::default(),
            balls: balls::BallPairs::new(scene.skin_m()),
            hull_pairs: hulls::HullPairs::default(),
            pieces: wall_pairs::Pieces::default(),
            wall_pairs: wall_pairs::WallPairs::default(),
            inv_inertia: vec![],
            near_wall: vec![],
            gravity: V3::new(g[0], g[1], g[2]),
            // Gaps are measured from the current poses every step, so pairs only need to be
            // found before they touch: a tenth of the smallest diameter (detection units).
            prediction: 0.1,
            scale,
            dispatcher: dispatch,
            time_s: 0.0,
            steps: 0,
            next_id: 0,
            max_dt_s: scene.limit.max_dt_s,
            wall_force: vec![V3::zeros(); scene.file.walls.len()],
            ledger: ledger::Ledger::default(),
            depth: scene.file.hull_overlap == crate::scene::schema::HullOverlap::Depth,
        };
        engine.add_walls(scene)?;
        Ok(engine)
    }

    fn add_walls(&mut self, scene: &Scene) -> Result<(), EngineError> {
        let d_max = scene.classes.iter().map(|c| c.diameter_m).fold(0.0, f64::max);
        let span = super::scene_span_m(scene);
        let any_hull = self.classes.iter().any(|c| !c.ball);
        let mut pieces = vec![];
        for (i, w) in scene.file.walls.iter().enumerate() {
            let unsupported = |what: String| EngineError::Unsupported { engine: "rapier", what };
            let wall = w
                .wall()
                .ok_or_else(|| unsupported(format!("wall \"{}\" of kind {} is not analytic", w.name(), w.kind())))?;
            let material = scene.material_id(w.material()).unwrap_or(0) as u16;
            // Only hulls meet walls through parry; a scene of balls needs no wall pieces.
            if any_hull {
                let built = walls::colliders(&wall, 2.0 * d_max, span, scene.min_diameter_m())
                    .ok_or_else(|| unsupported(format!("wall \"{}\": a facet hull failed", w.name())))?;
                for (k, b) in built.into_iter().enumerate() {
                    let piece = scaled(b, self.scale)
                        .and_then(|(shape, at)| wall_pairs::Piece::new(i, k as u32, shape, at))
                        .ok_or_else(|| unsupported(format!("wall \"{}\": a piece could not be scaled", w.name())))?;
                    pieces.push(piece);
                }
            }
            self.walls.push(DWall { name: w.name().to_string(), wall, material, active: true });
        }
        self.pieces = wall_pairs::Pieces::new(pieces);
        Ok(())
    }

    /// Records every manifold the polyhedral law evaluates from now on (`on`), or stops.
    pub fn keep_ledger(&mut self, on: bool) {
        self.ledger.on = on;
    }

    /// The manifolds recorded since the last call, by (particle id, partner).
    pub fn take_ledger(&self) -> Vec<ledger::ContactRecord> {
        self.ledger.take()
    }

    /// Contacts with springs held: particle pairs and hulls on wall pieces (balls on walls keep
    /// theirs per particle).
    pub fn contact_count(&self) -> usize {
        self.history.len() + self.balls.touching() + self.hull_pairs.touching()
    }
}

impl Engine for DemEngine {
    fn name(&self) -> &'static str {
        "rapier"
    }

    fn max_stable_dt_s(&self) -> f64 {
        self.max_dt_s
    }

    fn insert(&mut self, batch: &[NewParticle]) -> InsertReport {
        let mut rep = InsertReport::default();
        self.balls.invalidate();
        for np in batch {
            let finite = np.pose_is_finite();
            let Some(c) = self.classes.get(np.class as usize).filter(|_| finite) else {
                rep.rejected += 1;
                continue;
            };
            let n = np.orientation.iter().map(|c| c * c).sum::<f64>().sqrt();
            let q = if n > 0.0 { np.orientation.map(|c| c / n) } else { [1.0, 0.0, 0.0, 0.0] };
            let v3 = |a: &[f64; 3]| V3::new(a[0], a[1], a[2]);
            let x = v3(&np.position_m);
            let w = v3(&np.angular_velocity_rad_per_s);
            let p = &mut self.p;
            p.id.push(ParticleId(self.next_id));
            p.class.push(np.class);
            p.x.push(x);
            p.v.push(v3(&np.velocity_m_per_s));
            p.w.push(w);
            p.l.push(if c.ball { V3::zeros() } else { angular_momentum(&w, &q, &c.inertia) });
            p.q.push(q);
            // Inserted without contacts: the first half kick sees gravity alone.
            p.f.push(self.gravity * c.mass_kg);
            p.t.push(V3::zeros());
            p.wall_hist.push(None);
            self.next_id += 1;
            rep.placed += 1;
        }
        rep
    }

    fn remove(&mut self, ids: &[ParticleId]) {
        if ids.is_empty() {
            return;
        }
        self.balls.invalidate();
        let gone: std::collections::HashSet<ParticleId> = ids.iter().copied().collect();
        let keep: Vec<bool> = self.p.id.iter().map(|i| !gone.contains(i)).collect();
        fn retain<T>(v: &mut Vec<T>, keep: &[bool]) {
            let mut k = keep.iter();
            v.retain(|_| *k.next().unwrap_or(&true));
        }
        let p = &mut self.p;
        retain(&mut p.id, &keep);
        retain(&mut p.class, &keep);
        retain(&mut p.x, &keep);
        retain(&mut p.v, &keep);
        retain(&mut p.w, &keep);
        retain(&mut p.l, &keep);
        retain(&mut p.q, &keep);
        retain(&mut p.f, &keep);
        retain(&mut p.t, &keep);
        retain(&mut p.wall_hist, &keep);
    }

    fn command(&mut self, cmd: &WallCommand) -> Result<(), EngineError> {
        match cmd {
            WallCommand::Remove(name) => {
                let wall = self
                    .walls
                    .iter_mut()
                    .find(|w| &w.name == name)
                    .ok_or_else(|| EngineError::NoSuchWall(name.clone()))?;
                // Its pieces stay indexed; the wall pair table skips them from now on.
                wall.active = false;
                Ok(())
            }
        }
    }

    fn step(&mut self, dt_s: f64) -> Result<StepStats, EngineError> {
        self.advance(dt_s)
    }

    fn time_s(&self) -> f64 {
        self.time_s
    }

    fn steps(&self) -> u64 {
        self.steps
    }

    fn len(&self) -> usize {
        self.p.id.len()
    }

    fn frame(&self, out: &mut Frame) {
        let p = &self.p;
        out.time_s = self.time_s;
        out.id.clone_from(&p.id);
        out.class.clone_from(&p.class);
        let a = |v: &V3| [v.x, v.y, v.z];
        out.position_m = p.x.iter().map(a).collect();
        out.velocity_m_per_s = p.v.iter().map(a).collect();
        out.angular_velocity_rad_per_s = p.w.iter().map(a).collect();
        out.orientation.clone_from(&p.q);
        out.radius_m = p.class.iter().map(|&c| self.classes[c as usize].radius_m).collect();
        out.mass_kg = p.class.iter().map(|&c| self.classes[c as usize].mass_kg).collect();
        out.inertia_kg_m2 = (0..p.id.len())
            .map(|k| {
                let c = &self.classes[p.class[k] as usize];
                let w2 = p.w[k].norm_squared();
                // About the rotation axis: ω·L / ω², so that ½ I ω² is the rotational energy.
                if c.ball || w2 <= 0.0 {
                    c.inertia.moments_kg_m2.mean()
                } else {
                    p.w[k].dot(&p.l[k]) / w2
                }
            })
            .collect();
        out.wall_force_n = self.wall_force.iter().map(a).collect();
    }

    fn memory_bytes(&self) -> usize {
        use std::mem::size_of;
        let per = 11 * 24 + size_of::<Option<Box<WallHistory>>>() + 16;
        let wall_histories = self.p.wall_hist.iter().filter(|h| h.is_some()).count() * size_of::<WallHistory>();
        self.p.id.len() * per
            + wall_histories
            + self.history.capacity() * (size_of::<(PairKey, History)>() + 1)
            + self.balls.bytes()
            + self.hull_pairs.bytes()
            + self.wall_pairs.bytes()
    }

    fn snapshot(&self) -> Result<Vec<u8>, EngineError> {
        let mut out = vec![];
        self.write_snapshot(&mut out)?;
        Ok(out)
    }

    fn write_snapshot(&self, out: &mut dyn std::io::Write) -> Result<(), EngineError> {
        self.write_state(out)
    }

    fn restore(&mut self, bytes: &[u8]) -> Result<(), EngineError> {
        self.restore_state(bytes)
    }
}
