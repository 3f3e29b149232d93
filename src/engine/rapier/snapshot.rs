//! Checkpoint state of the rapier engine: the whole Rapier world (bodies, colliders, contact
//! manifolds with their warm-start impulses, broad phase, islands) and our own per-particle
//! data (slots, walls present, EPSD springs, the one-step-late rolling torques).

use super::{Body, RapierEngine};
use crate::engine::{Clock, EngineError, ParticleId};
use rapier3d_f64::glamx::DVec3;
use rapier3d_f64::prelude::*;
use serde::{Deserialize, Serialize};

type Spring = ((ColliderHandle, ColliderHandle), [f64; 3]);

/// The dynamic state: written with the world borrowed (`W = &PhysicsWorld`, so the world is
/// not copied), read back owned (`W = PhysicsWorld`).
#[derive(Serialize, Deserialize)]
struct Snapshot<W> {
    world: W,
    /// Each particle's id, class and body.
    parts: Vec<(u64, u16, RigidBodyHandle)>,
    walls: Vec<Option<RigidBodyHandle>>,
    /// EPSD rolling springs by collider pair, rad.
    theta: Vec<Spring>,
    /// The one-step-late rolling torques, N·m.
    torque: Vec<[f64; 3]>,
    /// Force on each wall, N.
    wall_force: Vec<[f64; 3]>,
    clock: Clock,
}

fn arr(v: &DVec3) -> [f64; 3] {
    [v.x, v.y, v.z]
}

fn bad(what: String) -> EngineError {
    EngineError::Snapshot { engine: "rapier", what }
}

impl RapierEngine {
    /// Writes the dynamic state into `out` as postcard bytes.
    pub(super) fn write_snapshot_into(&self, out: &mut dyn std::io::Write) -> Result<(), EngineError> {
        // Sorted, so the file does not depend on the hash map's order.
        let mut theta: Vec<Spring> = self.roll.theta.iter().map(|(k, v)| (*k, *v)).collect();
        theta.sort_by_key(|(k, _)| (k.0.into_raw_parts(), k.1.into_raw_parts()));
        let snap = Snapshot {
            world: &self.world,
            parts: self.parts.iter().map(|b| (b.id.0, b.class, b.body)).collect(),
            walls: self.walls.iter().map(|w| w.body).collect(),
            theta,
            torque: self.torque.iter().map(arr).collect(),
            wall_force: self.wall_force.iter().map(arr).collect(),
            clock: Clock { time_s: self.time_s, steps: self.steps, next_id: self.next_id },
        };
        postcard::to_io(&snap, out).map(|_| ()).map_err(|e| bad(e.to_string()))
    }

    /// Replaces the dynamic state by [`RapierEngine::write_snapshot_into`] output.
    pub(super) fn restore_bytes(&mut self, bytes: &[u8]) -> Result<(), EngineError> {
        let s: Snapshot<PhysicsWorld> = postcard::from_bytes(bytes).map_err(|e| bad(e.to_string()))?;
        if s.walls.len() != self.walls.len() || s.wall_force.len() != self.walls.len() {
            return Err(bad(format!("{} walls saved, the scene has {}", s.walls.len(), self.walls.len())));
        }
        if s.parts.iter().any(|p| p.1 as usize >= self.classes.len() || s.world.bodies.get(p.2).is_none()) {
            return Err(bad("particle classes or bodies do not fit the scene".into()));
        }
        if s.torque.len() != s.parts.len() {
            return Err(bad(format!("{} torques for {} particles", s.torque.len(), s.parts.len())));
        }
        let v = |a: &[f64; 3]| DVec3::new(a[0], a[1], a[2]);
        // The pool is not part of the state: the restored world keeps this engine's.
        let pool = self.world.thread_pool();
        self.world = s.world;
        self.world.set_thread_pool(pool);
        self.parts = s.parts.iter().map(|&(id, class, body)| Body { id: ParticleId(id), class, body }).collect();
        for (w, b) in self.walls.iter_mut().zip(s.walls) {
            w.body = b;
        }
        self.roll.theta = s.theta.into_iter().collect();
        self.torque = s.torque.iter().map(v).collect();
        self.wall_force = s.wall_force.iter().map(v).collect();
        Clock { time_s: self.time_s, steps: self.steps, next_id: self.next_id } = s.clock;
        Ok(())
    }
}
