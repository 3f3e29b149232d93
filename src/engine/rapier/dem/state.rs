//! The DEM rapier engine's checkpoint state: what a snapshot holds (the particles, every
//! contact history and the manifolds of the hull pairs and hull-wall pairs; the rest comes from
//! the scene), how it
//! is written, and how a restore checks it against the scene and hands each history back to
//! the part of the engine that keeps it.

use super::{forces, hulls, wall_pairs, DemEngine, PairKey, Parts};
use crate::engine::{Clock, EngineError};
use crate::material::manifold::History;
use crate::math::V3;
use serde::{Deserialize, Serialize};
use std::borrow::Cow;

/// The dynamic state (what a checkpoint holds; the rest comes from the scene): written with
/// everything borrowed, read back owned.
#[derive(Serialize, Deserialize)]
struct Snapshot<'a> {
    p: Cow<'a, Parts>,
    /// Every contact history (pairs with a ball, hull pairs, hulls' wall contacts), sorted by
    /// key (ball pairs' springs in slot 0).
    history: Vec<(PairKey, History)>,
    /// The manifolds of the hull pairs that hold one, sorted by pair.
    hull_manifolds: Vec<(PairKey, Vec<hulls::Manifold>)>,
    /// The manifolds of the hull-wall pairs that hold one, sorted by pair.
    wall_manifolds: Vec<(wall_pairs::WallKey, hulls::Manifold)>,
    walls_active: Vec<bool>,
    /// Force on each wall, N.
    wall_force: Cow<'a, [V3]>,
    clock: Clock,
}

impl DemEngine {
    /// Writes the dynamic state to `out` (postcard), every list sorted so that the bytes do not
    /// depend on hash-map order.
    pub(super) fn write_state(&self, out: &mut dyn std::io::Write) -> Result<(), EngineError> {
        // Sorted, so the file does not depend on the hash map's order.
        let mut history: Vec<(PairKey, History)> = self
            .history
            .iter()
            .map(|(k, v)| (*k, *v))
            .chain(self.balls.histories())
            .chain(self.hull_pairs.histories())
            .collect();
        history.sort_by_key(|(k, _)| *k);
        let snap = Snapshot {
            p: Cow::Borrowed(&self.p),
            history,
            hull_manifolds: self.hull_pairs.saved(),
            wall_manifolds: self.wall_pairs.saved(),
            walls_active: self.walls.iter().map(|w| w.active).collect(),
            wall_force: Cow::Borrowed(&self.wall_force),
            clock: Clock { time_s: self.time_s, steps: self.steps, next_id: self.next_id },
        };
        postcard::to_io(&snap, out)
            .map(|_| ())
            .map_err(|e| EngineError::Snapshot { engine: "rapier", what: e.to_string() })
    }

    /// Takes the state of a snapshot written by [`DemEngine::write_state`] for this scene;
    /// refuses one whose walls, particle columns, classes or wall pieces do not fit it.
    pub(super) fn restore_state(&mut self, bytes: &[u8]) -> Result<(), EngineError> {
        let bad = |what: String| EngineError::Snapshot { engine: "rapier", what };
        let s: Snapshot = postcard::from_bytes(bytes).map_err(|e| bad(e.to_string()))?;
        let Snapshot { p, history: hist, hull_manifolds, wall_manifolds, walls_active: active, wall_force, clock } = s;
        if active.len() != self.walls.len() || wall_force.len() != self.walls.len() {
            return Err(bad(format!("{} walls saved, the scene has {}", active.len(), self.walls.len())));
        }
        if wall_manifolds.iter().any(|((_, k), _)| *k as usize >= self.pieces.all.len()) {
            return Err(bad(format!(
                "a hull-wall pair names a wall piece the scene's {} do not",
                self.pieces.all.len()
            )));
        }
        let n = p.id.len();
        let lens = [p.class.len(), p.x.len(), p.v.len(), p.w.len(), p.l.len(), p.q.len()];
        if lens.iter().chain(&[p.f.len(), p.t.len(), p.wall_hist.len()]).any(|&l| l != n)
            || p.class.iter().any(|&c| c as usize >= self.classes.len())
        {
            return Err(bad("particle columns or classes do not fit the scene".into()));
        }
        self.p = p.into_owned();
        // The springs of pairs with a ball go back to the lists, those of hull pairs to their
        // table, hulls' wall contacts to the history map.
        let ball_ids: std::collections::HashSet<u64> = (0..self.p.id.len())
            .filter(|&k| self.classes[self.p.class[k] as usize].ball)
            .map(|k| self.p.id[k].0)
            .collect();
        let (of_balls, rest): (Vec<_>, Vec<_>) =
            hist.into_iter().partition(|(k, _)| ball_ids.contains(&k.0) || ball_ids.contains(&k.1));
        self.balls.restore(of_balls.into_iter());
        let (on_walls, of_hulls): (Vec<_>, Vec<_>) = rest.into_iter().partition(|(k, _)| forces::is_wall_key(k));
        self.hull_pairs.restore(hull_manifolds, of_hulls);
        self.wall_pairs.restore(wall_manifolds);
        self.history = on_walls.into_iter().collect();
        for (w, a) in self.walls.iter_mut().zip(active) {
            w.active = a;
        }
        self.wall_force = wall_force.into_owned();
        Clock { time_s: self.time_s, steps: self.steps, next_id: self.next_id } = clock;
        Ok(())
    }
}
