//! What the rapier engine adds to Rapier's contacts: the material-pair hook, and the pass after
//! each step that turns the manifolds into rolling-resistance torques, wall forces and the
//! overlap check.
//!
//! Collider `user_data` tells the two sides apart: bits 0-15 material id, bits 16-47 the body
//! slot (particles) or wall index (walls), bit 64 set for walls.

use crate::material::rolling;
use crate::scene::schema::RollingModel;
use rapier3d_f64::glamx::DVec3;
use rapier3d_f64::prelude::*;
use std::collections::{HashMap, HashSet};

const WALL_BIT: u128 = 1 << 64;

/// Collider user data of a particle in body slot `slot`.
pub fn particle_tag(material: u16, slot: u32) -> u128 {
    material as u128 | (slot as u128) << 16
}

/// Collider user data of a piece of wall `wall`.
pub fn wall_tag(material: u16, wall: u32) -> u128 {
    material as u128 | (wall as u128) << 16 | WALL_BIT
}

/// One side of a contact, decoded from its collider's user data.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Side {
    /// A particle.
    Particle {
        /// Material id.
        material: u16,
        /// Body slot (index into the engine's particle list).
        slot: u32,
    },
    /// A wall.
    Wall {
        /// Material id.
        material: u16,
        /// Wall index, scene order.
        wall: u32,
    },
}

impl Side {
    /// Decodes a collider's user data.
    pub fn of(tag: u128) -> Side {
        let material = (tag & 0xFFFF) as u16;
        let idx = ((tag >> 16) & 0xFFFF_FFFF) as u32;
        if tag & WALL_BIT != 0 {
            Side::Wall { material, wall: idx }
        } else {
            Side::Particle { material, slot: idx }
        }
    }

    fn material(self) -> u16 {
        match self {
            Side::Particle { material, .. } | Side::Wall { material, .. } => material,
        }
    }
}

/// Friction, restitution and rolling law of a material pair.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PairCoeffs {
    /// Coulomb friction μ.
    pub friction: f64,
    /// Coefficient of restitution e.
    pub restitution: f64,
    /// Rolling friction μ_r.
    pub rolling_friction: f64,
    /// Rolling model (None when μ_r = 0).
    pub rolling: RollingModel,
}

/// The contact-modification hook: each manifold gets the friction and restitution of its
/// material pair (Rapier would otherwise combine per-collider values).
pub struct MaterialHooks {
    /// Pair coefficients, `[a * n_mat + b]`.
    pub pairs: Vec<PairCoeffs>,
    /// Number of materials.
    pub n_mat: usize,
}

impl MaterialHooks {
    /// Coefficients of the pair of two colliders' materials.
    pub fn coeffs(&self, a: u16, b: u16) -> &PairCoeffs {
        &self.pairs[a as usize * self.n_mat + b as usize]
    }
}

impl PhysicsHooks for MaterialHooks {
    fn modify_solver_contacts(&self, ctx: &mut ContactModificationContext) {
        let a = Side::of(ctx.colliders[ctx.collider1].user_data).material();
        let b = Side::of(ctx.colliders[ctx.collider2].user_data).material();
        let c = *self.coeffs(a, b);
        if let Some(m) = ctx.rigid_mut() {
            *m.friction = c.friction;
            *m.restitution = c.restitution;
        }
    }
}

/// Per-slot data the contact pass needs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SlotInfo {
    /// Rigid body.
    pub body: RigidBodyHandle,
    /// Equivalent-volume radius, m (the lever arm of rolling resistance).
    pub radius_m: f64,
    /// Mass, kg.
    pub mass_kg: f64,
    /// Mean principal moment of inertia, kg m².
    pub inertia_kg_m2: f64,
}

/// What the pass found.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PassStats {
    /// Pairs in contact.
    pub contacts: usize,
    /// Largest penetration over the smaller equivalent diameter of its pair.
    pub max_overlap_ratio: f64,
    /// Slot of the particle with the largest overlap.
    pub worst_slot: Option<u32>,
    /// The other side of that contact.
    pub worst_other: Option<Side>,
}

/// Rolling-resistance state: EPSD springs by collider pair, and the contact stiffness that
/// sizes them.
#[derive(Debug, Default)]
pub struct RollingState {
    /// Accumulated relative rolling rotation per contact pair, rad.
    pub theta: HashMap<(ColliderHandle, ColliderHandle), [f64; 3]>,
    /// Angular frequency of Rapier's contact spring, rad/s: k_n = m* ω², the stiffness that EPSD's
    /// k_r = 2.25 k_n μ_r² R*² uses.
    pub omega_contact: f64,
}

/// What the contact pass reads of the world after a step.
pub struct PassWorld<'a> {
    /// The narrow phase, whose contact pairs the pass reads.
    pub narrow: &'a NarrowPhase,
    /// Colliders; their user data names each side.
    pub colliders: &'a ColliderSet,
    /// Bodies (angular velocities).
    pub bodies: &'a RigidBodySet,
    /// Per-slot data, by body slot.
    pub slots: &'a dyn Fn(u32) -> SlotInfo,
    /// The material-pair coefficients.
    pub hooks: &'a MaterialHooks,
}

/// A touching pair as the rolling law sees it.
struct Touch {
    /// Collider 1's side.
    s1: Side,
    /// Collider 2's side.
    s2: Side,
    /// The pair's key in [`RollingState::theta`].
    key: (ColliderHandle, ColliderHandle),
    /// Unit normal of the contact force on side 2.
    n: DVec3,
    /// Normal force, N (> 0).
    fn_n: f64,
}

/// Reads every active contact pair after a step: accumulates rolling torques per slot
/// (`torque`, N·m, applied at the next step), forces on walls (`wall_force`, N, on the wall),
/// and the overlap figures. `dt_s` is the step, s.
pub fn contact_pass(
    world: &PassWorld,
    roll: &mut RollingState,
    dt_s: f64,
    torque: &mut [DVec3],
    wall_force: &mut [DVec3],
) -> PassStats {
    let PassWorld { narrow, colliders, slots, hooks, .. } = *world;
    let mut st = PassStats::default();
    let mut seen = HashSet::with_capacity(roll.theta.len());
    for pair in narrow.contact_pairs() {
        if !pair.has_any_active_contact() {
            continue;
        }
        let (s1, s2) = (Side::of(colliders[pair.collider1].user_data), Side::of(colliders[pair.collider2].user_data));
        st.contacts += 1;
        // Penetration depth of the deepest contact point (narrow phase, start of the step).
        let depth = pair.manifolds().iter().flat_map(|m| m.points.iter()).fold(0.0f64, |a, c| a.max(-c.dist));
        let diam = |s: Side| match s {
            Side::Particle { slot, .. } => 2.0 * slots(slot).radius_m,
            Side::Wall { .. } => f64::INFINITY,
        };
        let ratio = depth / diam(s1).min(diam(s2));
        if ratio > st.max_overlap_ratio {
            st.max_overlap_ratio = ratio;
            (st.worst_slot, st.worst_other) = match (s1, s2) {
                (Side::Particle { slot, .. }, other) | (other, Side::Particle { slot, .. }) => {
                    (Some(slot), Some(other))
                }
                _ => (None, None),
            };
        }
        // Impulse on collider 2 along the manifold normal (from 1 towards 2); force = impulse / dt.
        let f2 = pair.total_impulse() / dt_s;
        match (s1, s2) {
            (Side::Wall { wall, .. }, _) => wall_force[wall as usize] -= f2,
            (_, Side::Wall { wall, .. }) => wall_force[wall as usize] += f2,
            _ => {}
        }
        let c = hooks.coeffs(s1.material(), s2.material());
        if c.rolling == RollingModel::None {
            continue;
        }
        let fn_n = f2.length();
        if fn_n <= 0.0 {
            continue;
        }
        let touch = Touch { s1, s2, key: (pair.collider1, pair.collider2), n: f2 / fn_n, fn_n };
        let m1 = rolling_torque(world, &touch, c, roll, dt_s, &mut seen);
        if let Side::Particle { slot, .. } = s1 {
            torque[slot as usize] += m1.0;
        }
        if let Side::Particle { slot, .. } = s2 {
            torque[slot as usize] += m1.1;
        }
    }
    roll.theta.retain(|k, _| seen.contains(k));
    st
}

/// Rolling torques on sides 1 and 2 (N·m), CDT or EPSD as in [`crate::material::rolling`].
/// CDT is limited so that one step cannot reverse the relative rolling velocity: without the
/// limit it flips sign every step at rest (chatter).
fn rolling_torque(
    world: &PassWorld,
    touch: &Touch,
    c: &PairCoeffs,
    roll: &mut RollingState,
    dt_s: f64,
    seen: &mut HashSet<(ColliderHandle, ColliderHandle)>,
) -> (DVec3, DVec3) {
    let &Touch { s1, s2, key, n, fn_n } = touch;
    let info = |s: Side| match s {
        Side::Particle { slot, .. } => {
            let sl = (world.slots)(slot);
            (world.bodies[sl.body].angvel(), sl.radius_m, sl.mass_kg, sl.inertia_kg_m2)
        }
        Side::Wall { .. } => (DVec3::ZERO, f64::INFINITY, f64::INFINITY, f64::INFINITY),
    };
    let (w1, r1, m1, i1) = info(s1);
    let (w2, r2, m2, i2) = info(s2);
    let w_rel = w1 - w2;
    let w_roll = w_rel - n * w_rel.dot(n);
    let arr = |v: DVec3| [v.x, v.y, v.z];
    let vec = |a: [f64; 3]| DVec3::new(a[0], a[1], a[2]);
    match c.rolling {
        RollingModel::Cdt => {
            let w = w_roll.length();
            if w <= 1.0e-12 {
                return (DVec3::ZERO, DVec3::ZERO);
            }
            let lever = |r: f64| if r.is_finite() { r } else { 0.0 };
            let inv = |r: f64, i: f64| if i.is_finite() { lever(r) / i } else { 0.0 };
            // Change of |w_roll| in one step under the full torque; scale it down to at most |w_roll|.
            let dw = dt_s * c.rolling_friction * fn_n * (inv(r1, i1) + inv(r2, i2));
            let s = if dw > w { w / dw } else { 1.0 };
            let t1 = vec(rolling::cdt_torque(c.rolling_friction, fn_n, lever(r1), arr(w_roll))) * s;
            let t2 = -vec(rolling::cdt_torque(c.rolling_friction, fn_n, lever(r2), arr(w_roll))) * s;
            (t1, t2)
        }
        RollingModel::Epsd => {
            seen.insert(key);
            // Against a wall (infinite radius and mass) R* and m* are the particle's own.
            let both = r1.is_finite() && r2.is_finite();
            let r_star = if both { r1 * r2 / (r1 + r2) } else { r1.min(r2) };
            let m_star = if both { m1 * m2 / (m1 + m2) } else { m1.min(m2) };
            let kn = m_star * roll.omega_contact * roll.omega_contact;
            let kr = rolling::epsd_stiffness(kn, c.rolling_friction, r_star);
            let ir = if m1.is_finite() {
                rolling::rolling_inertia(m1, r1, m2, r2)
            } else {
                rolling::rolling_inertia(m2, r2, m1, r1)
            };
            let th = roll.theta.entry(key).or_insert([0.0; 3]);
            let mut t = vec(*th);
            t = t - n * t.dot(n) + w_roll * dt_s;
            *th = arr(t);
            let m = vec(rolling::epsd_torque(th, kr, c.rolling_friction * r_star * fn_n, ir, arr(w_roll)));
            (m, -m)
        }
        RollingModel::None => (DVec3::ZERO, DVec3::ZERO),
    }
}
