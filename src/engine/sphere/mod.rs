//! The sphere engine: explicit soft-sphere DEM with Hertz-Mindlin contacts, rolling
//! resistance, analytic walls, Verlet lists on linked cells, and rayon.
//!
//! Integration is velocity Verlet (LIGGGHTS `nve/sphere` form): half kick, drift, forces at
//! the half-step velocities, half kick. Every parallel loop works on fixed blocks and writes
//! only its own particles or pairs; reductions are summed in block order. Results are
//! therefore bit-identical for any thread count, and from run to run.

pub(crate) mod batch;
mod lanes;
pub(crate) mod neighbors;
mod pairs;
mod simd;
mod state;
mod step;

pub use crate::material::contact::{Law, PairConst};
pub use neighbors::PairLists;

use super::{Engine, EngineError, Frame, InsertReport, NewParticle, ParticleId, StepStats, WallCommand};
use crate::geometry::Wall;
use crate::scene::schema::RollingModel;
use crate::scene::Scene;
use state::{NearWalls, Particles};
use std::borrow::Cow;

use crate::math::V3;

/// Class data the engine needs per particle.
#[derive(Debug, Clone, Copy)]
struct ClassInfo {
    radius_m: f64,
    mass_kg: f64,
    material: u16,
}

/// A wall of the engine: geometry, material, whether it is present.
#[derive(Debug, Clone)]
struct EngineWall {
    name: String,
    wall: Wall,
    material: u16,
    active: bool,
}

/// The dynamic state of a [`SphereEngine`] (what a checkpoint holds; the rest comes from the
/// scene).
#[derive(serde::Serialize, serde::Deserialize)]
struct Snapshot<'a> {
    p: Cow<'a, Particles>,
    lists: Cow<'a, PairLists>,
    near: Cow<'a, NearWalls>,
    walls_active: Vec<bool>,
    rebuild_needed: bool,
    time_s: f64,
    steps: u64,
    next_id: u64,
    wall_force: Cow<'a, [V3]>,
    rebuilds: u64,
}

/// The force and torque a pair's owner leaves for its partner, in one record so that the
/// partner's gather reads one place per pair.
#[derive(Debug, Clone, Copy, Default)]
struct Reaction {
    /// Force on the partner, N.
    f: V3,
    /// Torque on the partner, N·m.
    t: V3,
}

/// The sphere engine.
pub struct SphereEngine {
    p: Particles,
    lists: PairLists,
    /// What each pair's partner receives (zero while the pair is apart).
    reaction: Vec<Reaction>,
    /// The particles that can touch an active wall before the next list rebuild, with their
    /// wall history (only these are tested against the walls: [`SphereEngine::mark_near_walls`]).
    near: NearWalls,
    classes: Vec<ClassInfo>,
    walls: Vec<EngineWall>,
    /// Contact constants by class pair, `[ci * n_class + cj]`.
    pair_consts: Vec<PairConst>,
    /// Contact constants of a class against a wall material, `[ci * n_mat + m]`.
    wall_consts: Vec<PairConst>,
    n_class: usize,
    n_mat: usize,
    gravity: V3,
    skin_m: f64,
    rebuild_needed: bool,
    time_s: f64,
    steps: u64,
    next_id: u64,
    max_dt_s: f64,
    wall_force: Vec<V3>,
    /// Lists rebuilt so far (for benchmarks).
    pub rebuilds: u64,
}

impl SphereEngine {
    /// Builds the engine for a scene (no particles yet).
    pub fn new(scene: &Scene) -> Result<SphereEngine, EngineError> {
        let n_mat = scene.materials.len();
        let mut laws = vec![
            Law {
                e_star: 0.0,
                g_star: 0.0,
                damp: 0.0,
                mu: 0.0,
                mu_r: 0.0,
                rolling: RollingModel::None,
                g_twist: 0.0
            };
            n_mat * n_mat
        ];
        for a in 0..n_mat {
            for b in 0..n_mat {
                if let Some(p) = scene.pair(a, b) {
                    laws[a * n_mat + b] = Law::from_pair(p);
                }
            }
        }
        let mut walls = vec![];
        for w in &scene.file.walls {
            let wall = w.wall().ok_or_else(|| EngineError::Unsupported {
                engine: "sphere",
                what: format!("wall \"{}\" of kind {} is not analytic", w.name(), w.kind()),
            })?;
            let material = scene.material_id(w.material()).unwrap_or(0) as u16;
            walls.push(EngineWall { name: w.name().to_string(), wall, material, active: true });
        }
        let with_theta = laws.iter().any(|l| l.rolling == RollingModel::Epsd || l.g_twist > 0.0);
        let classes: Vec<ClassInfo> = scene
            .classes
            .iter()
            .map(|c| ClassInfo { radius_m: c.radius_m(), mass_kg: c.mass_kg, material: c.material as u16 })
            .collect();
        let n_class = classes.len();
        let law = |a: u16, b: usize| &laws[a as usize * n_mat + b];
        let mut pair_consts = vec![];
        for a in &classes {
            for b in &classes {
                pair_consts.push(PairConst::new(
                    law(a.material, b.material as usize),
                    a.radius_m,
                    a.mass_kg,
                    b.radius_m,
                    b.mass_kg,
                ));
            }
        }
        let mut wall_consts = vec![];
        for a in &classes {
            for m in 0..n_mat {
                wall_consts.push(PairConst::new(
                    law(a.material, m),
                    a.radius_m,
                    a.mass_kg,
                    f64::INFINITY,
                    f64::INFINITY,
                ));
            }
        }
        let g = scene.file.gravity;
        Ok(SphereEngine {
            p: Particles::default(),
            lists: PairLists::new(0, with_theta),
            reaction: vec![],
            near: NearWalls::default(),
            classes,
            wall_force: vec![V3::zeros(); walls.len()],
            walls,
            n_class,
            pair_consts,
            wall_consts,
            n_mat,
            gravity: V3::new(g[0], g[1], g[2]),
            skin_m: scene.skin_m(),
            rebuild_needed: true,
            time_s: 0.0,
            steps: 0,
            next_id: 0,
            max_dt_s: scene.limit.rayleigh_s,
            rebuilds: 0,
        })
    }

    /// Bytes held by particle state and contact lists (for memory reports).
    pub fn bytes(&self) -> usize {
        self.p.bytes()
            + self.lists.bytes()
            + self.reaction.capacity() * std::mem::size_of::<Reaction>()
            + self.near.bytes()
    }

    /// Pairs currently in the Verlet lists.
    pub fn pair_count(&self) -> usize {
        self.lists.len()
    }
}

impl Engine for SphereEngine {
    fn name(&self) -> &'static str {
        "sphere"
    }

    fn max_stable_dt_s(&self) -> f64 {
        self.max_dt_s
    }

    fn insert(&mut self, batch: &[NewParticle]) -> InsertReport {
        let mut rep = InsertReport::default();
        self.p.reserve(batch.len());
        for np in batch {
            let ok = (np.class as usize) < self.classes.len() && np.motion_is_finite();
            if !ok {
                rep.rejected += 1;
                continue;
            }
            let c = self.classes[np.class as usize];
            self.p.push(ParticleId(self.next_id), np, c.radius_m, c.mass_kg, c.material);
            // Inserted without contacts: the first half kick sees gravity alone.
            if let Some(f) = self.p.f.last_mut() {
                *f = self.gravity * c.mass_kg;
            }
            self.next_id += 1;
            rep.placed += 1;
        }
        self.lists.grow(rep.placed);
        self.rebuild_needed = true;
        rep
    }

    fn remove(&mut self, ids: &[ParticleId]) {
        if ids.is_empty() {
            return;
        }
        let map = self.p.remove(ids);
        self.lists.compact(&map);
        self.rebuild_needed = true;
    }

    fn command(&mut self, cmd: &WallCommand) -> Result<(), EngineError> {
        match cmd {
            WallCommand::Remove(name) => {
                let w = self
                    .walls
                    .iter_mut()
                    .find(|w| &w.name == name)
                    .ok_or_else(|| EngineError::NoSuchWall(name.clone()))?;
                w.active = false;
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
        self.p.len()
    }

    fn memory_bytes(&self) -> usize {
        self.bytes()
    }

    fn snapshot(&self) -> Result<Vec<u8>, EngineError> {
        let mut out = vec![];
        self.write_snapshot(&mut out)?;
        Ok(out)
    }

    fn write_snapshot(&self, out: &mut dyn std::io::Write) -> Result<(), EngineError> {
        let snap = Snapshot {
            // Borrowed: a checkpoint of a large charge does not copy its particles and pairs.
            p: Cow::Borrowed(&self.p),
            lists: Cow::Borrowed(&self.lists),
            near: Cow::Borrowed(&self.near),
            walls_active: self.walls.iter().map(|w| w.active).collect(),
            rebuild_needed: self.rebuild_needed,
            time_s: self.time_s,
            steps: self.steps,
            next_id: self.next_id,
            wall_force: Cow::Borrowed(&self.wall_force),
            rebuilds: self.rebuilds,
        };
        postcard::to_io(&snap, out)
            .map(|_| ())
            .map_err(|e| EngineError::Snapshot { engine: "sphere", what: e.to_string() })
    }

    fn restore(&mut self, bytes: &[u8]) -> Result<(), EngineError> {
        let bad = |what: String| EngineError::Snapshot { engine: "sphere", what };
        let s: Snapshot = postcard::from_bytes(bytes).map_err(|e| bad(e.to_string()))?;
        if s.walls_active.len() != self.walls.len() || s.wall_force.len() != self.walls.len() {
            return Err(bad(format!("{} walls saved, the scene has {}", s.walls_active.len(), self.walls.len())));
        }
        if s.p.class.iter().any(|&c| c as usize >= self.n_class)
            || s.lists.start.len() != s.p.len() + 1
            || !s.near.fits(s.p.len())
        {
            return Err(bad("particle classes or contact lists do not fit the scene".into()));
        }
        for (w, a) in self.walls.iter_mut().zip(&s.walls_active) {
            w.active = *a;
        }
        self.reaction = vec![Reaction::default(); s.lists.len()];
        self.p = s.p.into_owned();
        self.lists = s.lists.into_owned();
        self.rebuild_needed = s.rebuild_needed;
        self.time_s = s.time_s;
        self.steps = s.steps;
        self.next_id = s.next_id;
        self.wall_force = s.wall_force.into_owned();
        self.rebuilds = s.rebuilds;
        self.near = s.near.into_owned();
        Ok(())
    }

    fn frame(&self, out: &mut Frame) {
        self.p.frame(out);
        out.time_s = self.time_s;
        out.wall_force_n = self.wall_force.iter().map(|f| [f.x, f.y, f.z]).collect();
    }
}
