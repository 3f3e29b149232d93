//! An optional record of every contact manifold the polyhedral law evaluated in a step (hull
//! pairs, hulls on walls, balls on hulls): its force and torques, elastic energy, normal, the
//! features of its points and the motions the law saw, for energy bookkeeping contact by
//! contact ([`crate::verify::ledger`]).
//!
//! Pairs of two balls and balls on walls run the sphere kernel, not the manifold law, and are
//! not recorded: a ledger books a step's work completely only when no such pair touched. The
//! record is no part of the engine's state (no snapshot keeps it) and costs one branch per
//! manifold while it is off.

use crate::material::manifold::{ManifoldOut, Motion, Point};
use crate::math::V3;
use std::sync::Mutex;

/// What a manifold's second body is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Partner {
    /// A particle, by id.
    Particle(u64),
    /// A wall piece, by its history key.
    Wall(u64),
}

/// One manifold evaluated at one step.
#[derive(Debug, Clone, Copy)]
pub struct ContactRecord {
    /// The first body's particle id.
    pub i: u64,
    /// The second body.
    pub j: Partner,
    /// What the law gave (force on i, torques, elastic energy).
    pub out: ManifoldOut,
    /// The first body's motion as the law saw it (mid-step velocities, current pose).
    pub mi: Motion,
    /// The second body's ([`Motion::WALL`] for a wall).
    pub mj: Motion,
    /// Unit normal from i to j.
    pub normal: V3,
    /// A hash of the points' feature pairs, in any order: it changes when a point is added,
    /// dropped or moves to other features.
    pub features: u64,
}

/// The records of the current step, kept while on.
#[derive(Debug, Default)]
pub struct Ledger {
    /// Whether manifolds are recorded.
    pub on: bool,
    records: Mutex<Vec<ContactRecord>>,
}

impl Ledger {
    /// Records manifold `out` of bodies `i`, `j` (motions `mi`, `mj`) with `points` along `normal`, if on.
    #[allow(clippy::too_many_arguments)]
    pub fn note(&self, i: u64, j: Partner, out: &ManifoldOut, points: &[Point], normal: V3, mi: &Motion, mj: &Motion) {
        if !self.on {
            return;
        }
        // Order-free: a sum of the features' mixes (FNV-style multiply of each).
        let features = points
            .iter()
            .fold(0u64, |h, p| h.wrapping_add((p.features ^ 0xcbf2_9ce4_8422_2325).wrapping_mul(0x100_0000_01b3)));
        let r = ContactRecord { i, j, out: *out, mi: *mi, mj: *mj, normal, features };
        self.records.lock().unwrap_or_else(|e| e.into_inner()).push(r);
    }

    /// The records since the last call, by (i, j).
    pub fn take(&self) -> Vec<ContactRecord> {
        let mut v = std::mem::take(&mut *self.records.lock().unwrap_or_else(|e| e.into_inner()));
        v.sort_by_key(|r| (r.i, r.j));
        v
    }
}
