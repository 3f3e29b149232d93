//! One step of the DEM rapier engine: half kick and drift, the contact forces on the new poses
//! (balls on walls, the lists' pairs with a ball, the hull pair table, the hull-wall pair
//! table), the closing half kick and the stability checks.

use super::balls::{BallHit, BallsView};
use super::ledger::Partner;
use super::wall_pairs::Reaching;
use super::{DemEngine, Histories, PairKey};
use crate::engine::motion::{angular_velocity, drift_rotation, integrate_orientation, inverse_inertia};
use crate::engine::sphere::batch::Balls;
use crate::engine::wall_contact::{ball_on_walls, may_reach};
use crate::engine::{EngineError, StepStats, MAX_OVERLAP_RATIO};
use crate::geometry::WallHit;
use crate::material::contact::{ContactOut, Kin};
use crate::material::manifold::{self, Motion, Point};
use crate::math::V3;
use rapier3d_f64::parry::shape::PackedFeatureId;
use rayon::prelude::*;

/// Particles per block of the parallel ball-wall pass.
const BLOCK: usize = 256;

/// Pairs of the hull pair table (and of the wall pair table) a thread takes at a time. Each run
/// is a task of its own (`with_max_len(1)`): left to itself, rayon splits the table into a few
/// long stretches, and the pairs' cost varies along it (a touching pair searches its manifold, one recorded apart
/// does not), so one thread could finish its stretch while the other still had most of one.
const RUN: usize = 256;

/// A hull's manifold with a wall piece, before the seam duplicates are dropped.
pub(super) struct WallManifold {
    slot: usize,
    wall: usize,
    /// The piece's index among the wall's pieces, for the history key.
    piece: u64,
    /// Normal from the particle towards the wall.
    n: V3,
    /// Points with the particle-side feature id.
    points: Vec<(u32, Point)>,
}

impl WallManifold {
    /// Hull `slot`'s manifold with piece `piece` of wall `wall`: normal `n` towards the wall,
    /// points with the hull-side feature id.
    pub(super) fn new(slot: usize, wall: usize, piece: u64, n: V3, points: Vec<(u32, Point)>) -> WallManifold {
        WallManifold { slot, wall, piece, n, points }
    }
}

/// What a pair of the hull pair table or of the wall pair table contributes this step.
pub(super) enum Contribution {
    /// Nothing: not touching.
    None,
    /// A pair of hulls: forces on i and j, its overlap ratio (its history stays in the table).
    Pair { i: usize, j: usize, c: ContactOut, ratio: f64 },
    /// A hull against a wall piece.
    Wall(WallManifold),
}

impl Contribution {
    /// Whether it contributes nothing.
    pub(super) fn is_none(&self) -> bool {
        matches!(self, Contribution::None)
    }
}

/// One thread's buffers of the pair pass, kept across its pairs: a manifold's points with
/// their features, and the points alone (allocated per pair, they cost two heap allocations
/// for every pair and step).
#[derive(Default)]
pub(super) struct Scratch {
    /// Points with the features they join.
    pub pts: Vec<(PackedFeatureId, PackedFeatureId, Point)>,
    /// The points alone, for the law.
    pub points: Vec<Point>,
    /// A hull pair's manifold, for the dispatcher.
    pub manifolds: Vec<super::hulls::Manifold>,
    /// A hull pair's two hulls in the world, for their penetration depth.
    pub world: (super::sat::World, super::sat::World),
    /// The points' own normals and shares on a rounded edge of the penetration depth.
    pub along: Vec<crate::material::manifold::Along>,
}

/// The deepest contact of a step.
#[derive(Clone, Copy, Default)]
struct Worst {
    ratio: f64,
    at: usize,
    /// The other particle, or a wall as `-(wall + 1)`.
    with: i64,
}

impl Worst {
    fn note(&mut self, ratio: f64, at: usize, with: i64) {
        if ratio > self.ratio {
            *self = Worst { ratio, at, with };
        }
    }
}

/// What the pair pass leaves for the hull-wall pass.
struct PairPass {
    /// Particle pairs in contact.
    count: usize,
    /// Their deepest contact.
    worst: Worst,
    /// Hulls' manifolds with wall pieces, evaluated by [`DemEngine::hull_wall_pass`].
    on_walls: Vec<WallManifold>,
    /// The wall contacts' histories of the last step.
    wall_history: Histories,
}

impl DemEngine {
    /// Advances the state by `dt` seconds.
    pub(super) fn advance(&mut self, dt: f64) -> Result<StepStats, EngineError> {
        self.kick(0.5 * dt);
        self.drift(dt);
        let (contacts, worst) = self.forces(dt);
        self.kick(0.5 * dt);
        self.time_s += dt;
        self.steps += 1;
        self.check(&worst)?;
        Ok(StepStats { contacts, max_overlap_ratio: worst.ratio })
    }

    /// Half kick by the stored forces over `h`: v += F h / m; balls ω += T h / I (the sphere
    /// engine's factors), hulls L += T h and ω from L.
    fn kick(&mut self, h: f64) {
        let classes = &self.classes;
        let factors: Vec<[f64; 2]> = classes.iter().map(|c| [h / c.mass_kg, h / c.ball_inertia_kg_m2]).collect();
        let p = &mut self.p;
        p.v.par_iter_mut()
            .zip(p.w.par_iter_mut())
            .zip(p.l.par_iter_mut())
            .zip(p.f.par_iter().zip(p.t.par_iter()))
            .zip(p.class.par_iter().zip(p.q.par_iter()))
            .for_each(|((((v, w), l), (f, t)), (c, q))| {
                let [kv, kw] = factors[*c as usize];
                *v += f * kv;
                let cl = &classes[*c as usize];
                if cl.ball {
                    *w += t * kw;
                } else {
                    *l += t * h;
                    *w = angular_velocity(l, q, &cl.inertia);
                }
            });
    }

    /// x += v dt, and the orientations turned.
    fn drift(&mut self, dt: f64) {
        let classes = &self.classes;
        let p = &mut self.p;
        p.x.par_iter_mut()
            .zip(p.q.par_iter_mut())
            .zip(p.w.par_iter_mut())
            .zip(p.v.par_iter().zip(p.l.par_iter()))
            .zip(p.class.par_iter())
            .for_each(|((((x, q), w), (v, l)), c)| {
                *x += *v * dt;
                let cl = &classes[*c as usize];
                if cl.ball {
                    integrate_orientation(q, w, dt);
                } else {
                    *w = drift_rotation(q, l, &cl.inertia, dt);
                }
            });
    }

    /// All contact forces into `p.f`, `p.t` (gravity included) and the walls' loads; returns the
    /// contact count and the deepest contact.
    fn forces(&mut self, dt: f64) -> (usize, Worst) {
        if self.balls.refresh(&self.p, &self.classes) {
            let ids = self.p.id.iter().map(|id| id.0).collect();
            self.hull_pairs.rebuild(self.balls.take_hull_pairs(), ids);
            self.mark_near_walls();
            self.rebuild_wall_pairs();
        }
        let (classes, p) = (&self.classes, &self.p);
        self.inv_inertia.resize(p.id.len(), nalgebra::Matrix3::zeros());
        self.inv_inertia
            .par_iter_mut()
            .zip(p.q.par_iter().zip(p.class.par_iter()))
            .for_each(|(m, (q, c))| *m = inverse_inertia(q, &classes[*c as usize].inertia));
        let (mut contacts, mut worst) = self.ball_wall_pass(dt);
        let pairs = self.pair_pass(dt);
        contacts += pairs.count;
        worst.note(pairs.worst.ratio, pairs.worst.at, pairs.worst.with);
        let (k, w) = self.hull_wall_pass(pairs.on_walls, &pairs.wall_history, dt);
        contacts += k;
        worst.note(w.ratio, w.at, w.with);
        (contacts, worst)
    }

    /// Marks the balls that can touch an active wall before the balls' next list build
    /// ([`may_reach`]). The others are out of every wall's reach, so their wall history is
    /// dropped, as their first step out of contact would clear it.
    fn mark_near_walls(&mut self) {
        let skin_m = self.balls.skin_m();
        let (classes, walls, p) = (&self.classes, &self.walls, &mut self.p);
        self.near_wall.resize(p.id.len(), false);
        self.near_wall
            .par_iter_mut()
            .zip(p.wall_hist.par_iter_mut())
            .zip(p.x.par_iter().zip(p.class.par_iter()))
            .for_each_init(Vec::new, |tmp, ((near, hist), (x, c))| {
                let c = &classes[*c as usize];
                *near = c.ball && walls.iter().any(|w| w.active && may_reach(&w.wall, x, c.radius_m, skin_m, tmp));
                if !*near {
                    *hist = None;
                }
            });
    }

    /// The wall pair table for the lists just built: every hull with the pieces of active walls
    /// it may reach before the next build.
    fn rebuild_wall_pairs(&mut self) {
        let (p, classes, k) = (&self.p, &self.classes, self.scale);
        let hulls: Vec<Reaching> = (0..p.id.len())
            .filter(|&i| !classes[p.class[i] as usize].ball)
            .map(|i| Reaching { i: i as u32, c: super::gv(&p.x[i]) * k, r: classes[p.class[i] as usize].reach })
            .collect();
        let active: Vec<bool> = self.walls.iter().map(|w| w.active).collect();
        let ids = p.id.iter().map(|id| id.0).collect();
        self.wall_pairs.rebuild(&self.pieces, &hulls, self.balls.skin_m() * k, &active, ids);
    }

    /// Gravity for every particle, and the contacts with the analytic walls of the balls that
    /// can reach one (blocks of particles in parallel, merged in block order).
    fn ball_wall_pass(&mut self, dt: f64) -> (usize, Worst) {
        let (classes, walls, consts, nm, g) = (&self.classes, &self.walls, &self.wall_consts, self.n_mat, self.gravity);
        let p = &mut self.p;
        let (x, v, w, cls, near) = (&p.x, &p.v, &p.w, &p.class, &self.near_wall);
        let nw = walls.len();
        let blocks: Vec<(usize, Worst, Vec<V3>)> =
            p.f.par_chunks_mut(BLOCK)
                .zip(p.t.par_chunks_mut(BLOCK))
                .zip(p.wall_hist.par_chunks_mut(BLOCK))
                .enumerate()
                .map(|(b, ((fb, tb), hb))| {
                    let (mut count, mut worst, mut load) = (0, Worst::default(), vec![V3::zeros(); nw]);
                    let mut hits: Vec<(u16, WallHit)> = Vec::with_capacity(8);
                    let mut tmp: Vec<WallHit> = Vec::with_capacity(4);
                    for k in 0..fb.len() {
                        let i = b * BLOCK + k;
                        let c = &classes[cls[i] as usize];
                        fb[k] = g * c.mass_kg;
                        tb[k] = V3::zeros();
                        if !near[i] {
                            continue;
                        }
                        hits.clear();
                        for (wi, wall) in walls.iter().enumerate().filter(|(_, w)| w.active) {
                            tmp.clear();
                            wall.wall.contacts(&x[i], c.radius_m, &mut tmp);
                            hits.extend(tmp.iter().map(|h| (wi as u16, *h)));
                        }
                        let pc = |wi: u16| &consts[cls[i] as usize * nm + walls[wi as usize].material as usize];
                        let seen = |wi: u16, c: &ContactOut, overlap: f64| {
                            load[wi as usize] -= c.f;
                            count += 1;
                            worst.note(overlap / (2.0 * classes[cls[i] as usize].radius_m), i, -(wi as i64) - 1);
                        };
                        (fb[k], tb[k]) = ball_on_walls(
                            &mut hits,
                            pc,
                            &Kin { v: v[i], w: w[i], lever: c.radius_m },
                            // A ball that just came within reach starts from the default.
                            hb[k].get_or_insert_with(Box::default),
                            dt,
                            (fb[k], tb[k]),
                            seen,
                        );
                    }
                    (count, worst, load)
                })
                .collect();
        let mut total = (0, Worst::default());
        self.wall_force.iter_mut().for_each(|f| *f = V3::zeros());
        for (count, w, load) in blocks {
            total.0 += count;
            total.1.note(w.ratio, w.at, w.with);
            for (a, b) in self.wall_force.iter_mut().zip(&load) {
                *a += b;
            }
        }
        total
    }

    /// Every pair of particles (the lists' pairs with a ball, then the hull pair table's) and
    /// every pair of the wall pair table, evaluated in parallel and summed in that order. Hulls'
    /// manifolds with wall pieces and the wall contacts' histories of the last step are
    /// returned for [`DemEngine::hull_wall_pass`].
    fn pair_pass(&mut self, dt: f64) -> PairPass {
        // Pairs with a ball first, in (owner, partner) order, then the hull pairs', then the
        // hull-wall pairs'.
        let mut listed = std::mem::take(&mut self.balls);
        let p = &self.p;
        let (consts, n_class, radius_m) = (&self.pair_consts, self.n_class, &self.class_radius_m);
        let balls = Balls { x: &p.x, v: &p.v, w: &p.w, class: &p.class, radius_m, consts, n_class };
        let on = BallsView { balls, ball: &self.class_ball, dt };
        listed.evaluate(&on, |i, j, springs| self.listed_pair(i, j, springs, dt));
        // Only what contributes is kept (in order): most listed hull pairs do not touch.
        let mut hulls = std::mem::take(&mut self.hull_pairs);
        let mut out: Vec<Contribution> = hulls
            .pairs
            .par_chunks_mut(RUN)
            .with_max_len(1)
            .map_init(Scratch::default, |s, run| self.hull_run(run, dt, s))
            .flatten_iter()
            .collect();
        self.hull_pairs = hulls;
        let mut table = std::mem::take(&mut self.wall_pairs);
        out.par_extend(
            table
                .pairs
                .par_chunks_mut(RUN)
                .with_max_len(1)
                .map_init(Scratch::default, |s, run| self.wall_run(run, s))
                .flatten_iter(),
        );
        self.wall_pairs = table;
        let (mut count, mut worst, mut on_walls) = (0, Worst::default(), vec![]);
        let p = &mut self.p;
        for &BallHit { i, j, c, ratio } in listed.hits() {
            p.f[i] += c.f;
            p.t[i] += c.ti;
            p.f[j] -= c.f;
            p.t[j] += c.tj;
            count += 1;
            worst.note(ratio, i, j as i64);
        }
        self.balls = listed;
        for c in out {
            match c {
                Contribution::None => {}
                Contribution::Pair { i, j, c, ratio } => {
                    p.f[i] += c.f;
                    p.t[i] += c.ti;
                    p.f[j] -= c.f;
                    p.t[j] += c.tj;
                    count += 1;
                    worst.note(ratio, i, j as i64);
                }
                Contribution::Wall(w) => on_walls.push(w),
            }
        }
        // The map holds the hulls' wall contacts only (pairs keep theirs): the wall pass's.
        let wall_history = std::mem::take(&mut self.history);
        debug_assert!(wall_history.keys().all(is_wall_key));
        self.history = Histories::with_capacity_and_hasher(wall_history.len(), Default::default());
        PairPass { count, worst, on_walls, wall_history }
    }

    /// Particle `k`'s motion as the law sees it.
    pub(super) fn motion(&self, k: usize) -> Motion {
        let c = &self.classes[self.p.class[k] as usize];
        Motion {
            x: self.p.x[k],
            v: self.p.v[k],
            w: self.p.w[k],
            radius_m: c.radius_m,
            inv_mass: 1.0 / c.mass_kg,
            inv_inertia: self.inv_inertia[k],
        }
    }

    /// Hulls against wall pieces, in (particle, wall, piece) order, each with its history of the
    /// last step from `last`. Where a hull touches two pieces of one wall at a seam, a vertex
    /// seen in both keeps only its deeper point.
    fn hull_wall_pass(&mut self, mut ms: Vec<WallManifold>, last: &Histories, dt: f64) -> (usize, Worst) {
        ms.sort_by_key(|m| (m.slot, m.wall, m.piece));
        let mut start = 0;
        while start < ms.len() {
            let end =
                start + ms[start..].iter().take_while(|m| m.slot == ms[start].slot && m.wall == ms[start].wall).count();
            drop_seam_duplicates(&mut ms[start..end]);
            start = end;
        }
        let (mut count, mut worst) = (0, Worst::default());
        for m in &ms {
            if m.points.is_empty() {
                continue;
            }
            let k = m.slot;
            let cl = &self.classes[self.p.class[k] as usize];
            let pc = &self.wall_consts[self.p.class[k] as usize * self.n_mat + self.walls[m.wall].material as usize];
            let key = (self.p.id[k].0, wall_key(m.wall, m.piece));
            let mut hist = last.get(&key).copied().unwrap_or_default();
            let points: Vec<Point> = m.points.iter().map(|(_, p)| *p).collect();
            let mk = self.motion(k);
            let out = manifold::evaluate(pc, m.n, &points, &mk, &Motion::WALL, &mut hist, dt);
            self.ledger.note(self.p.id[k].0, Partner::Wall(key.1), &out, &points, m.n, &mk, &Motion::WALL);
            self.p.f[k] += out.f;
            self.p.t[k] += out.ti;
            self.wall_force[m.wall] -= out.f;
            self.history.insert(key, hist);
            count += 1;
            let deepest = points.iter().map(|p| p.overlap_m).fold(0.0, f64::max);
            worst.note(deepest / (2.0 * cl.radius_m), k, -(m.wall as i64) - 1);
        }
        // Wall contacts not met this step were left in `last`: their history goes with it.
        (count, worst)
    }

    fn check(&self, worst: &Worst) -> Result<(), EngineError> {
        let p = &self.p;
        let bad = (0..p.id.len()).find(|&k| !(p.x[k].sum() + p.v[k].sum() + p.w[k].sum()).is_finite());
        let unstable = |k: usize, what: String, cause: &str| EngineError::Unstable {
            step: self.steps,
            time_s: self.time_s,
            what,
            particle: p.id[k].0,
            position_m: [p.x[k].x, p.x[k].y, p.x[k].z],
            cause: cause.into(),
        };
        if let Some(k) = bad {
            return Err(unstable(k, "non-finite position or velocity".into(), "dt too large for the stiffest contact (the DEM law is explicit: keep dt <= 0.3 T_R, see `hopper-dem check`)"));
        }
        if worst.ratio > MAX_OVERLAP_RATIO && worst.at < p.id.len() {
            let with = if worst.with < 0 {
                let w = (-worst.with - 1) as usize;
                format!("in its contact with wall \"{}\"", self.walls.get(w).map_or("?", |w| w.name.as_str()))
            } else {
                let j = worst.with as usize;
                p.id.get(j)
                    .map_or(String::new(), |id| format!("in its contact with particle {} (class {})", id.0, p.class[j]))
            };
            return Err(unstable(
                worst.at,
                format!("overlap {:.3} of the smaller diameter (limit {MAX_OVERLAP_RATIO}) {with}", worst.ratio),
                "contacts too soft for the impact speeds (raise shear_modulus), or dt above the stiffest contact's stability limit (lower dt: `hopper-dem check` warns and gives the step), or particles inserted overlapping",
            ));
        }
        Ok(())
    }
}

/// The second half of a wall history key: far above any particle id.
fn wall_key(wall: usize, piece: u64) -> u64 {
    u64::MAX - ((wall as u64) << 48 | (piece & 0xFFFF_FFFF_FFFF))
}

/// Whether history key `k` is a hull's contact with a wall piece (else a pair of particles).
pub(super) fn is_wall_key(k: &PairKey) -> bool {
    k.1 > u64::MAX / 2
}

/// Within the manifolds of one hull against one wall: a particle-side feature (a vertex) met
/// by two pieces whose normals are within the seam angle ([`crate::geometry::SEAM_COS`]) keeps
/// only its deeper point. At a seam of a faceted wall the two depths are equal, so the force
/// stays continuous as a vertex crosses it; pieces at a real corner (a box's floor and side)
/// both push. Points of unknown feature (parry's witness points) are left alone.
fn drop_seam_duplicates(ms: &mut [WallManifold]) {
    if ms.len() < 2 {
        return;
    }
    let mut drop: Vec<(usize, u32)> = vec![];
    for a in 0..ms.len() {
        for b in 0..ms.len() {
            if a == b || ms[a].n.dot(&ms[b].n) <= crate::geometry::SEAM_COS {
                continue;
            }
            for (fid, p) in ms[a].points.iter().filter(|(f, _)| *f != PackedFeatureId::UNKNOWN.0) {
                let deeper = ms[b]
                    .points
                    .iter()
                    .find(|(f, _)| f == fid)
                    .is_some_and(|(_, q)| q.overlap_m > p.overlap_m || (q.overlap_m == p.overlap_m && b < a));
                if deeper {
                    drop.push((a, *fid));
                }
            }
        }
    }
    for (m, fid) in drop {
        ms[m].points.retain(|(f, _)| *f != fid);
    }
}
