//! One time step of the sphere engine: half kick and drift, list maintenance, the pair pass
//! (each pair once, by its owner: [`super::pairs`]), the particle pass (reactions, walls,
//! gravity, half kick), and the stability checks.

use super::neighbors::{block_starts, split_at_ends};
use super::{Reaction, SphereEngine};
use crate::engine::motion::integrate_orientation;
use crate::engine::wall_contact::{ball_on_walls, may_reach};
use crate::engine::{EngineError, StepStats};
use crate::geometry::WallHit;
use crate::material::contact::{ContactOut, Kin};
use crate::math::V3;
use rayon::prelude::*;

use crate::engine::MAX_OVERLAP_RATIO;

/// Particles are re-sorted in space every this many list rebuilds (and after insertions).
pub const SORT_EVERY: u64 = 10;

/// Per-block figures of a pass, merged in block order.
#[derive(Clone, Default)]
pub(super) struct BlockStats {
    /// Contacts evaluated.
    pub contacts: usize,
    /// Deepest overlap over the smaller diameter.
    pub max_ratio: f64,
    /// Particle of the deepest contact.
    pub max_at: usize,
    /// The other side of the deepest contact: a particle index, or `-(wall + 1)`.
    pub max_with: i64,
    /// First particle found with a non-finite state.
    pub bad: Option<usize>,
    /// Force on each wall, N.
    pub wall_force: Vec<V3>,
}

impl BlockStats {
    pub(super) fn merge(mut self, o: BlockStats) -> BlockStats {
        self.contacts += o.contacts;
        if o.max_ratio > self.max_ratio {
            self.max_ratio = o.max_ratio;
            self.max_at = o.max_at;
            self.max_with = o.max_with;
        }
        self.bad = self.bad.or(o.bad);
        if self.wall_force.len() < o.wall_force.len() {
            self.wall_force.resize(o.wall_force.len(), V3::zeros());
        }
        for (a, b) in self.wall_force.iter_mut().zip(&o.wall_force) {
            *a += b;
        }
        self
    }
}

impl SphereEngine {
    /// Advances the state by `dt` seconds.
    pub(super) fn advance(&mut self, dt: f64) -> Result<StepStats, EngineError> {
        let n = self.p.len();
        if n == 0 {
            self.time_s += dt;
            self.steps += 1;
            return Ok(StepStats::default());
        }
        let kick = self.kick_factors(dt);
        let moved2 = self.kick_drift(dt, &kick);
        if self.rebuild_needed || moved2 > 0.25 * self.skin_m * self.skin_m {
            // Reactions are indexed by pair, and the new lists start with none (the pair pass
            // writes every touching pair's before the particle pass reads them): freed here,
            // so that the old and new lists, not the reactions as well, are the rebuild's peak.
            self.reaction = Vec::new();
            if self.rebuilds % SORT_EVERY == 0 || self.rebuild_needed {
                self.sort_spatially();
            }
            let ids: Vec<u64> = self.p.id.iter().map(|i| i.0).collect();
            self.lists.rebuild(&self.p.x, &self.p.r, &ids, self.skin_m);
            self.p.x_build.clone_from(&self.p.x);
            self.mark_near_walls();
            self.reaction = vec![Reaction::default(); self.lists.len()];
            self.rebuild_needed = false;
            self.rebuilds += 1;
        }
        let s1 = self.pair_pass(dt);
        let s2 = self.particle_pass(dt, &kick);
        self.time_s += dt;
        self.steps += 1;
        let stats = s1.merge(s2);
        self.wall_force = stats.wall_force.clone();
        self.wall_force.resize(self.walls.len(), V3::zeros());
        self.check(&stats)?;
        Ok(StepStats { contacts: stats.contacts, max_overlap_ratio: stats.max_ratio })
    }

    /// Marks the particles that can touch an active wall before the next list rebuild
    /// ([`may_reach`], at their positions of the last rebuild). Only these are tested against
    /// the walls, and only these keep wall history.
    pub(super) fn mark_near_walls(&mut self) {
        let skin_m = self.skin_m;
        let walls = &self.walls;
        let mut flags: Vec<bool> = Vec::with_capacity(self.p.len());
        self.p
            .x_build
            .par_iter()
            .zip(self.p.r.par_iter())
            .map_init(Vec::new, |tmp, (x, r)| walls.iter().any(|w| w.active && may_reach(&w.wall, x, *r, skin_m, tmp)))
            .collect_into_vec(&mut flags);
        self.near.remark(flags.into_iter(), &self.p.id);
    }

    /// Renumbers particles in linked-cell order so that neighbours sit close in memory.
    fn sort_spatially(&mut self) {
        let order = super::neighbors::spatial_order(&self.p.x, &self.p.r, self.skin_m);
        let mut inv = vec![0u32; order.len()];
        for (new, &old) in order.iter().enumerate() {
            inv[old as usize] = new as u32;
        }
        self.p.permute(&order);
        self.lists.permute(&order, &inv);
    }

    fn check(&self, s: &BlockStats) -> Result<(), EngineError> {
        let unstable = |i: usize, what: String, cause: &str| EngineError::Unstable {
            step: self.steps,
            time_s: self.time_s,
            what,
            particle: self.p.id[i].0,
            position_m: [self.p.x[i].x, self.p.x[i].y, self.p.x[i].z],
            cause: cause.to_string(),
        };
        if let Some(i) = s.bad {
            return Err(unstable(i, "non-finite position or velocity".into(), "dt too large for the stiffest contact, or a material with extreme moduli; run `hopper-dem check` and keep dt <= 0.3 T_R"));
        }
        if s.max_ratio > MAX_OVERLAP_RATIO {
            return Err(unstable(
                s.max_at,
                format!("overlap of {:.2} diameters (limit {MAX_OVERLAP_RATIO}) {}", s.max_ratio, self.partner(s.max_with)),
                "contacts too soft for the impact speeds (raise shear_modulus), or dt above the stiffest contact's stability limit (lower dt: `hopper-dem check` warns and gives the step), or particles inserted overlapping",
            ));
        }
        Ok(())
    }

    /// Names the other side of a contact (`BlockStats::max_with`).
    fn partner(&self, with: i64) -> String {
        if with < 0 {
            let w = (-with - 1) as usize;
            format!("in its contact with wall \"{}\"", self.walls.get(w).map_or("?", |w| w.name.as_str()))
        } else {
            let j = with as usize;
            match (self.p.id.get(j), self.p.r.get(j)) {
                (Some(id), Some(r)) => format!("in its contact with particle {} (diameter {:.3e} m)", id.0, 2.0 * r),
                _ => String::new(),
            }
        }
    }

    /// Each class's half-kick factors for a step of `dt`: [½ dt / m, ½ dt / I], s/kg and
    /// s/(kg m²) (the same operations as per particle, so the same bits, without five
    /// divisions per particle and step).
    fn kick_factors(&self, dt: f64) -> Vec<[f64; 2]> {
        let h = 0.5 * dt;
        self.classes.iter().map(|c| [h / c.mass_kg, h / (0.4 * c.mass_kg * c.radius_m * c.radius_m)]).collect()
    }

    /// Half kick and drift; returns the largest squared displacement since the last list
    /// rebuild, m² (computed here, while the positions are at hand, rather than in a pass of
    /// its own).
    fn kick_drift(&mut self, dt: f64, kick: &[[f64; 2]]) -> f64 {
        let p = &mut self.p;
        p.v.par_iter_mut()
            .zip(p.w.par_iter_mut())
            .zip(p.x.par_iter_mut())
            .zip(p.q.par_iter_mut())
            .zip(p.f.par_iter().zip(p.t.par_iter()))
            .zip(p.class.par_iter().zip(p.x_build.par_iter()))
            .map(|(((((v, w), x), q), (f, t)), (c, x0))| {
                let [kv, kw] = kick[*c as usize];
                *v += f * kv;
                *w += t * kw;
                *x += *v * dt;
                integrate_orientation(q, w, dt);
                (*x - x0).norm_squared()
            })
            .reduce(|| 0.0, f64::max)
    }

    fn particle_pass(&mut self, dt: f64, kick: &[[f64; 2]]) -> BlockStats {
        let n = self.p.len();
        let owners = block_starts(n);
        let (x, r, m, cls) = (&self.p.x, &self.p.r, &self.p.m, &self.p.class);
        let (rev_start, rev_pair) = (&self.lists.rev_start, &self.lists.rev_pair);
        let reaction = &self.reaction;
        let near_index = &self.near.index;
        let (consts, nm, walls, g) = (&self.wall_consts, self.n_mat, &self.walls, self.gravity);
        let nw = walls.len();
        let near_ends: Vec<usize> = owners.iter().map(|&o| self.near.before(o)).collect();
        let f_b = split_at_ends(&mut self.p.f, &owners);
        let t_b = split_at_ends(&mut self.p.t, &owners);
        let v_b = split_at_ends(&mut self.p.v, &owners);
        let w_b = split_at_ends(&mut self.p.w, &owners);
        let h_b = split_at_ends(&mut self.near.hist, &near_ends);
        f_b.into_par_iter()
            .zip(t_b)
            .zip(v_b)
            .zip(w_b)
            .zip(h_b)
            .enumerate()
            .map(|(b, ((((fb, tb), vb), wb), hb))| {
                let lo = owners[b];
                let near = &near_index[near_ends[b]..near_ends[b + 1]];
                let mut st = BlockStats { wall_force: vec![V3::zeros(); nw], ..Default::default() };
                let mut hits: Vec<(u16, WallHit)> = Vec::with_capacity(8);
                let mut tmp: Vec<WallHit> = Vec::with_capacity(4);
                // Gravity and the partners' reactions first, in a loop of their own: in the
                // loop with the wall calls, the sums were kept on the stack.
                for k in 0..fb.len() {
                    let i = lo + k;
                    let rev = &rev_pair[rev_start[i] as usize..rev_start[i + 1] as usize];
                    (fb[k], tb[k]) = gather(fb[k] + g * m[i], tb[k], rev, reaction);
                }
                // Cursor into this block's particles near a wall (ascending, like k).
                let mut s = 0;
                for k in 0..fb.len() {
                    let i = lo + k;
                    let (mut fi, mut ti) = (fb[k], tb[k]);
                    // A particle not marked cannot reach a wall: it keeps its force and torque.
                    if near.get(s) == Some(&(i as u32)) {
                        hits.clear();
                        for (wi, wall) in walls.iter().enumerate() {
                            if wall.active {
                                tmp.clear();
                                wall.wall.contacts(&x[i], r[i], &mut tmp);
                                hits.extend(tmp.iter().map(|h| (wi as u16, *h)));
                            }
                        }
                        let consts_i = |wi: u16| &consts[cls[i] as usize * nm + walls[wi as usize].material as usize];
                        (fi, ti) = ball_on_walls(
                            &mut hits,
                            consts_i,
                            &Kin { v: vb[k], w: wb[k], lever: r[i] },
                            &mut hb[s],
                            dt,
                            (fi, ti),
                            |wi: u16, c: &ContactOut, overlap: f64| {
                                st.wall_force[wi as usize] -= c.f;
                                st.contacts += 1;
                                let ratio = overlap / (2.0 * r[i]);
                                if ratio > st.max_ratio {
                                    st.max_ratio = ratio;
                                    st.max_at = i;
                                    st.max_with = -(wi as i64) - 1;
                                }
                            },
                        );
                        s += 1;
                    }
                    fb[k] = fi;
                    tb[k] = ti;
                    // The new velocities from the values in registers, not read back from the
                    // arrays just written.
                    let [kv, kw] = kick[cls[i] as usize];
                    let v_new = vb[k] + fi * kv;
                    let w_new = wb[k] + ti * kw;
                    (vb[k], wb[k]) = (v_new, w_new);
                    // A NaN or infinity anywhere makes the sum non-finite.
                    let finite = (v_new.sum() + w_new.sum() + x[i].sum()).is_finite();
                    if !finite && st.bad.is_none() {
                        st.bad = Some(i);
                    }
                }
                st
            })
            .collect::<Vec<_>>()
            .into_iter()
            .fold(BlockStats::default(), BlockStats::merge)
    }
}

/// `f0` and `t0` plus the reactions of the pairs `rev`, in order. Pairs out of contact hold
/// zero (the pair pass clears them), so adding them changes nothing and saves a branch no
/// processor predicts.
#[inline(always)]
fn gather(f0: V3, t0: V3, rev: &[u32], reaction: &[Reaction]) -> (V3, V3) {
    let [mut fx, mut fy, mut fz] = [f0.x, f0.y, f0.z];
    let [mut tx, mut ty, mut tz] = [t0.x, t0.y, t0.z];
    for &p in rev {
        let r = &reaction[p as usize];
        (fx, fy, fz) = (fx + r.f.x, fy + r.f.y, fz + r.f.z);
        (tx, ty, tz) = (tx + r.t.x, ty + r.t.y, tz + r.t.z);
    }
    (V3::new(fx, fy, fz), V3::new(tx, ty, tz))
}
