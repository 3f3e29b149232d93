//! A ball's contacts with the walls, shared by the engines: the wall hits go through the
//! sphere kernel ([`crate::material::contact::evaluate`]) with the tangential and rolling
//! history kept per wall feature, so a ball meets a wall the same way on either engine.

use crate::geometry::{drop_seam_duplicates, Wall, WallHit};
use crate::material::contact::{evaluate, ContactOut, Kin, PairConst, Springs};
use crate::math::V3;
use serde::{Deserialize, Serialize};

/// Up to this many wall contacts of one particle keep tangential history (a box corner has 3;
/// a further simultaneous contact still gets its force, with a fresh spring each step).
pub const WALL_SLOTS: usize = 3;

/// Whether a ball (centre `x`, radius `r`, m) at a list build can touch `wall` before the next
/// build, when lists are rebuilt once some ball has moved half the skin `skin_m` (m): it is
/// within half a skin of the wall now, since the distance to a wall changes no faster than the
/// position; the margin is widened by 1% against rounding. `tmp` is scratch space.
pub fn may_reach(wall: &Wall, x: &V3, r: f64, skin_m: f64, tmp: &mut Vec<WallHit>) -> bool {
    wall.may_touch(x, r + 0.505 * skin_m, tmp)
}

/// Tangential and rolling history of a particle's wall contacts, keyed by wall feature.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct WallHistory {
    /// Keys: `wall * 8 + feature + 1`; 0 marks a free slot.
    pub key: [u16; WALL_SLOTS],
    /// Tangential spring per slot, m.
    pub xi: [[f64; 3]; WALL_SLOTS],
    /// Rolling spring per slot, rad.
    pub theta: [[f64; 3]; WALL_SLOTS],
}

/// A ball (velocity, spin and radius as its lever arm in `ball`) against its wall `hits`
/// (wall index, hit): the kernel for each, with the constants `consts(wall)` and the history
/// in `hist` (replaced by this step's), over the step `dt` (s). `seen(wall, contact,
/// overlap)` is told of each contact. Returns `ft` (force and torque on the ball so far, N and
/// N·m) plus the walls' share, added in hit order.
#[inline(always)]
pub fn ball_on_walls<'c>(
    hits: &mut Vec<(u16, WallHit)>,
    consts: impl Fn(u16) -> &'c PairConst,
    ball: &Kin,
    hist: &mut WallHistory,
    dt: f64,
    ft: (V3, V3),
    mut seen: impl FnMut(u16, &ContactOut, f64),
) -> (V3, V3) {
    let (mut f, mut t) = ft;
    if hits.is_empty() {
        if hist.key[0] != 0 {
            *hist = WallHistory::default();
        }
        return (f, t);
    }
    let r = ball.lever;
    drop_seam_duplicates(hits);
    let old = *hist;
    let mut new = WallHistory::default();
    let mut slot = 0;
    for (wi, h) in hits.iter() {
        let key = *wi * 8 + h.feature as u16 + 1;
        let found = old.key.iter().position(|&k| k == key);
        let (mut hx, mut ht) = found.map_or(([0.0; 3], [0.0; 3]), |s| (old.xi[s], old.theta[s]));
        let overlap = r - h.distance_m;
        let c = evaluate(consts(*wi), h.normal, overlap, ball, &Kin::WALL, Springs { xi: &mut hx, theta: &mut ht }, dt);
        f += c.f;
        t += c.ti;
        if slot < WALL_SLOTS {
            new.key[slot] = key;
            new.xi[slot] = hx;
            new.theta[slot] = ht;
            slot += 1;
        }
        seen(*wi, &c, overlap);
    }
    *hist = new;
    (f, t)
}
