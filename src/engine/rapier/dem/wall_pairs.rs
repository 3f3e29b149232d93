//! The engine's own table of hull-wall pairs: the walls' convex pieces (the facets and slabs of
//! [`crate::engine::rapier::walls`]), and each hull within reach of a piece with its parry
//! contact manifold, found by the engine's dispatcher from the hull's current pose.
//!
//! The pieces never move, so they are indexed once, in a parry BVH of their boxes. At each
//! build of the particles' Verlet lists ([`super::balls`]) every hull asks the BVH for the
//! pieces near it and keeps those it may reach before the next build: its centre is within its
//! reach plus a skin of every face plane of the piece (the piece lies inside all its face
//! planes, and no particle moves half a skin between builds).
//!
//! - A pair's manifold exists while the hull's centre is within the hull's reach of every face
//!   plane of the piece ([`Piece::within`]); farther out of one, no point of the hull can be on
//!   the piece's side of that plane, and the manifold is dropped. So, as in the hull pair table
//!   ([`super::hulls`]), a manifold depends only on the poses since the hull last came within
//!   reach, not on when the lists were built: a restored run goes on bit for bit from the saved
//!   manifolds.
//! - The table is read in (particle id, piece) order; the hull-wall pass sorts the manifolds by
//!   slot, wall and piece before it sums them.
//! - Pieces of a removed wall (an opened gate) are skipped, and their manifolds dropped.

use super::forces::{Contribution, Scratch, WallManifold};
use super::hulls::{manifold_bytes, update_boxed, Manifold};
use super::manifolds::{face_normals, penetrating_points, to_v3, Body};
use super::{pose, DemEngine};
use rapier3d_f64::glamx::DVec3;
use rapier3d_f64::parry::bounding_volume::Aabb;
use rapier3d_f64::parry::math::Pose;
use rapier3d_f64::parry::partitioning::{Bvh, BvhBuildStrategy};
use rapier3d_f64::parry::shape::SharedShape;
use std::collections::HashMap;

/// A convex piece of a wall, in detection units.
pub(super) struct Piece {
    /// The wall it belongs to.
    pub wall: usize,
    /// Its index among the wall's pieces (the history key's piece).
    pub index: u32,
    /// Its shape (a convex hull or a cuboid), detection units.
    pub shape: SharedShape,
    /// Its pose, detection units.
    pub pose: Pose,
    /// Outward face normals, piece frame.
    pub faces: Vec<DVec3>,
    /// Outward unit normals and offsets of its face planes, world frame: a point p is inside
    /// face f's plane when n_f · p <= o_f.
    planes: Vec<(DVec3, f64)>,
}

impl Piece {
    /// The piece of `shape` at `pose` (detection units), the `index`-th of wall `wall`; `None`
    /// for a shape that is neither a convex hull nor a cuboid (no support function or faces).
    pub fn new(wall: usize, index: u32, shape: SharedShape, pose: Pose) -> Option<Piece> {
        let faces = face_normals(&*shape);
        let support = shape.as_support_map()?;
        if faces.is_empty() {
            return None;
        }
        let planes = faces
            .iter()
            .map(|n| {
                let o = n.dot(support.local_support_point(*n));
                let nw = pose.rotation * *n;
                (nw, o + nw.dot(pose.translation))
            })
            .collect();
        Some(Piece { wall, index, shape, pose, faces, planes })
    }

    /// Whether a body whose points all lie within `r` of `c` (detection units, world frame) may
    /// reach the piece: `c` is within `r` of the inner side of every face plane.
    pub fn within(&self, c: DVec3, r: f64) -> bool {
        self.planes.iter().all(|(n, o)| n.dot(c) - o < r)
    }

    /// The piece's box, world frame, detection units.
    fn aabb(&self) -> Aabb {
        self.shape.compute_aabb(&self.pose)
    }
}

/// The walls' pieces and their BVH (built once with the walls).
#[derive(Default)]
pub(super) struct Pieces {
    /// Every piece of every wall, wall by wall.
    pub all: Vec<Piece>,
    bvh: Bvh,
}

impl Pieces {
    /// The index of `all`.
    pub fn new(all: Vec<Piece>) -> Pieces {
        let boxes: Vec<Aabb> = all.iter().map(Piece::aabb).collect();
        Pieces { bvh: Bvh::from_leaves(BvhBuildStrategy::Binned, &boxes), all }
    }

    /// Into `out`, the pieces of active walls (`active` by wall) that a body of reach `r` about
    /// `c` may touch (detection units).
    fn near(&self, c: DVec3, r: f64, active: &[bool], out: &mut Vec<u32>) {
        let b = Aabb::new(c - DVec3::splat(r), c + DVec3::splat(r));
        out.clear();
        out.extend(self.bvh.intersect_aabb(&b).filter(|&k| {
            let p = &self.all[k as usize];
            active[p.wall] && p.within(c, r)
        }));
        out.sort_unstable();
    }
}

/// One hull within reach of a piece.
#[derive(Debug)]
pub(super) struct WallPair {
    /// The hull's slot.
    pub i: u32,
    /// The piece, in [`Pieces::all`].
    pub piece: u32,
    /// The pair's manifold, none while the hull is out of the piece's reach.
    pub manifold: Option<Box<Manifold>>,
}

/// Key of a hull-wall pair: the hull's particle id and the piece.
pub(super) type WallKey = (u64, u32);

/// The table of hull-wall pairs.
#[derive(Debug, Default)]
pub(super) struct WallPairs {
    /// The pairs, by key.
    pub pairs: Vec<WallPair>,
    /// Particle id of each slot at the last build.
    ids: Vec<u64>,
    /// Manifolds by key, given by a restore, taken at the next build.
    pending: Vec<(WallKey, Manifold)>,
}

/// A hull as the build sees it: its slot, centre and reach, detection units.
pub(super) struct Reaching {
    /// Slot.
    pub i: u32,
    /// Centre.
    pub c: DVec3,
    /// Reach about the centre.
    pub r: f64,
}

impl WallPairs {
    /// The table of the pairs of `hulls` with the pieces of active walls each may reach within
    /// `skin` (detection units) before the next build; `ids` are the particles' ids by slot.
    /// Each pair keeps the manifold it had (or a restore gave it).
    pub fn rebuild(&mut self, pieces: &Pieces, hulls: &[Reaching], skin: f64, active: &[bool], ids: Vec<u64>) {
        let old = std::mem::replace(&mut self.ids, ids);
        let mut held: HashMap<WallKey, Box<Manifold>, foldhash::fast::FixedState> = HashMap::default();
        held.extend(std::mem::take(&mut self.pending).into_iter().map(|(k, m)| (k, Box::new(m))));
        for p in self.pairs.drain(..) {
            if let Some(m) = p.manifold {
                held.insert((old[p.i as usize], p.piece), m);
            }
        }
        let mut near = vec![];
        let mut keyed: Vec<(WallKey, u32)> = vec![];
        for h in hulls {
            pieces.near(h.c, h.r + skin, active, &mut near);
            keyed.extend(near.iter().map(|&k| ((self.ids[h.i as usize], k), h.i)));
        }
        keyed.sort_unstable();
        self.pairs = Vec::with_capacity(keyed.len());
        self.pairs.extend(keyed.into_iter().map(|(k, i)| WallPair { i, piece: k.1, manifold: held.remove(&k) }));
    }

    /// The pairs that hold a manifold, by key, for a snapshot.
    pub fn saved(&self) -> Vec<(WallKey, Manifold)> {
        let held = self
            .pairs
            .iter()
            .filter_map(|p| Some(((self.ids[p.i as usize], p.piece), (**p.manifold.as_ref()?).clone())));
        let mut out: Vec<_> = held.chain(self.pending.iter().cloned()).collect();
        out.sort_by_key(|p| p.0);
        out
    }

    /// Starts afresh from a snapshot's manifolds: the next build takes them.
    pub fn restore(&mut self, saved: Vec<(WallKey, Manifold)>) {
        *self = WallPairs { pairs: vec![], ids: vec![], pending: saved };
    }

    /// Bytes held, for memory reports.
    pub fn bytes(&self) -> usize {
        self.pairs.capacity() * size_of::<WallPair>()
            + self.ids.capacity() * 8
            + self.pairs.iter().filter_map(|p| p.manifold.as_deref()).map(manifold_bytes).sum::<usize>()
            + self.pending.iter().map(|p| size_of::<(WallKey, Manifold)>() + manifold_bytes(&p.1)).sum::<usize>()
    }
}

impl DemEngine {
    /// What the pairs of `run` contribute this step, in order, without the pairs that do not
    /// touch (`s`: this thread's buffers).
    pub(super) fn wall_run(&self, run: &mut [WallPair], s: &mut Scratch) -> Vec<Contribution> {
        run.iter_mut().map(|wp| self.wall_pair(wp, s)).filter(|c| !c.is_none()).collect()
    }

    /// What hull-wall pair `wp` contributes this step: its manifold brought to the hull's
    /// current pose and its penetrating points, for [`DemEngine::hull_wall_pass`].
    fn wall_pair(&self, wp: &mut WallPair, s: &mut Scratch) -> Contribution {
        let (p, i) = (&self.p, wp.i as usize);
        let piece = &self.pieces.all[wp.piece as usize];
        let cl = &self.classes[p.class[i] as usize];
        let c = super::gv(&p.x[i]) * self.scale;
        if !self.walls[piece.wall].active || !piece.within(c, cl.reach) {
            wp.manifold = None;
            return Contribution::None;
        }
        // The piece is the manifold's first shape, the hull its second: parry's search then
        // works in the piece's frame (in the hull's, a floor slab is a huge rotated box whose
        // contact with a spinning hull the search misses; `verify --only dem-impacts` checks
        // it), and a separation record bounds the motion by the hull's reach, not the slab's.
        let at = pose(&p.x[i], &p.q[i], self.scale);
        let pos12 = piece.pose.inv_mul(&at);
        // It records apart empty manifolds only (see `CoherentManifolds::recording_near` for
        // why not near ones).
        let d = self.dispatcher.reaching(cl.reach);
        update_boxed(&d, &pos12, &*piece.shape, &*cl.shape, self.prediction, &mut wp.manifold, &mut s.manifolds);
        let Some(m) = wp.manifold.as_deref() else {
            return Contribution::None;
        };
        let bw = Body { pose: piece.pose, shape: &*piece.shape, faces: &piece.faces };
        let bi = Body { pose: at, shape: &*cl.shape, faces: &cl.faces };
        // The manifold's normal points from the piece to the hull.
        let Some(n) = penetrating_points(m, &bw, &bi, 1.0 / self.scale, &mut s.pts) else {
            return Contribution::None;
        };
        let points = s.pts.iter().map(|(_, f2, q)| (f2.0, *q)).collect();
        Contribution::Wall(WallManifold::new(i, piece.wall, piece.index as u64, to_v3(-n), points))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::rapier::walls::colliders;
    use crate::geometry::Wall;
    use crate::math::V3;
    use rand::{Rng, SeedableRng};

    /// The pieces of one wall of every kind the engine builds (cuboids and convex hulls, in
    /// metres: the test works at one unit per metre).
    fn pieces() -> Pieces {
        let walls = [
            Wall::Plane { point: V3::new(0.0, 0.0, -0.05), normal: V3::new(0.0, 0.3, 1.0).normalize() },
            Wall::Box { min: V3::zeros(), max: V3::new(0.1, 0.1, 0.2), open_top: true },
            Wall::Cylinder { radius: 0.09, z_min: 0.1, z_max: 0.3 },
            Wall::Cone { z_bottom: 0.0, r_bottom: 0.04, z_top: 0.1, r_top: 0.09 },
            Wall::Disk { center: V3::zeros(), normal: V3::z(), radius: 0.05, hole_radius: 0.012 },
        ];
        let mut all = vec![];
        for (w, wall) in walls.iter().enumerate() {
            for (k, b) in colliders(wall, 0.01, 0.5, 0.003).expect("pieces").into_iter().enumerate() {
                all.push(Piece::new(w, k as u32, b.shape.clone(), b.position).expect("a convex piece"));
            }
        }
        Pieces::new(all)
    }

    /// A body of reach r about c that touches a piece (the ball of radius r about c meets it:
    /// parry's exact point distance below r) is always found: by the per-step test and by the
    /// BVH query the build makes. 6,000 random balls about the walls, a third of them touching.
    #[test]
    fn a_piece_within_reach_is_never_missed() {
        let ps = pieces();
        let active = vec![true; 5];
        let mut rng = rand_pcg::Pcg64::seed_from_u64(7);
        let (mut touching, mut near) = (0, vec![]);
        for _ in 0..6_000 {
            let c =
                DVec3::new(rng.random_range(-0.12..0.12), rng.random_range(-0.12..0.12), rng.random_range(-0.08..0.32));
            let r = rng.random_range(0.001..0.02);
            ps.near(c, r, &active, &mut near);
            for (k, p) in ps.all.iter().enumerate() {
                let d = p.shape.distance_to_point(&p.pose, c, true);
                if d < r {
                    touching += 1;
                    assert!(p.within(c, r), "piece {k} of wall {} at distance {d} < {r} not within", p.wall);
                    assert!(near.contains(&(k as u32)), "piece {k} of wall {} not found near {c}", p.wall);
                }
            }
        }
        assert!(touching > 1_500, "only {touching} touching");
    }

    /// Pieces of a wall that is not active are not listed.
    #[test]
    fn an_inactive_wall_lists_no_piece() {
        let ps = pieces();
        let mut near = vec![];
        let c = DVec3::new(0.05, 0.05, 0.001);
        ps.near(c, 0.02, &[true; 5], &mut near);
        assert!(near.iter().any(|&k| ps.all[k as usize].wall == 1), "the box floor is near");
        ps.near(c, 0.02, &[true, false, true, true, true], &mut near);
        assert!(near.iter().all(|&k| ps.all[k as usize].wall != 1));
    }

    /// Particles are removed and the slots shift: a rebuild carries each pair's manifold by the
    /// particle's id and the piece, and a restore's manifolds come back at the next build.
    #[test]
    fn a_rebuild_carries_manifolds_by_id_and_piece() {
        let ps = pieces();
        let floor = ps.all.iter().position(|p| p.wall == 1 && p.within(DVec3::new(0.05, 0.05, 0.001), 0.002));
        let floor = floor.expect("the box floor") as u32;
        let at = |i: u32| Reaching { i, c: DVec3::new(0.05, 0.05, 0.001), r: 0.002 };
        let mut t = WallPairs::default();
        t.rebuild(&ps, &[at(0), at(1)], 0.001, &[true; 5], vec![30, 10]);
        let keys = |t: &WallPairs| t.pairs.iter().map(|p| (t.ids[p.i as usize], p.piece)).collect::<Vec<_>>();
        assert_eq!(keys(&t), vec![(10, floor), (30, floor)]);
        t.pairs[1].manifold = Some(Box::new(Manifold::with_data(7, 9, Default::default())));
        // Id 10 is removed: id 30 moves to slot 0.
        t.rebuild(&ps, &[at(0)], 0.001, &[true; 5], vec![30]);
        assert_eq!(keys(&t), vec![(30, floor)]);
        assert_eq!(t.pairs[0].manifold.as_ref().map(|m| m.subshape1), Some(7));
        let saved = t.saved();
        t.restore(saved);
        assert!(t.pairs.is_empty());
        t.rebuild(&ps, &[at(0)], 0.001, &[true; 5], vec![30]);
        assert_eq!(t.pairs[0].manifold.as_ref().map(|m| m.subshape2), Some(9));
    }
}
