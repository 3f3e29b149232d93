//! The pair pass of a step: every listed pair once, by its owner, in fixed blocks of owners.
//!
//! A block is done in two sweeps. The first tests each listed pair for contact and keeps the
//! touching ones, with no branch on the outcome (in a dense bed about half the listed pairs
//! touch, in no pattern a processor could predict). The second evaluates the touching pairs
//! four at a time with the lane kernel ([`super::lanes`]), or one at a time when the scene has
//! EPSD rolling or twisting. Contacts keep their owner-then-partner order, so every sum is the same as in
//! a single sweep with the scalar kernel, bit for bit. On x86-64 processors with AVX2 the
//! block function is compiled a second time for AVX2 and chosen at run time; both versions
//! perform the same operations, so results do not depend on the processor either.

use super::lanes::{by_lane, kernel, In4, Lane, Portable, K4, LANES, V};
use super::neighbors::{block_starts, split_at_ends};
use super::step::BlockStats;
use super::{Reaction, SphereEngine};
use crate::material::contact::{evaluate, Kin, PairConst, Springs};
use crate::math::V3;
use rayon::prelude::*;

/// What every block reads.
struct Shared<'a> {
    x: &'a [V3],
    v: &'a [V3],
    w: &'a [V3],
    r: &'a [f64],
    cls: &'a [u16],
    start: &'a [u32],
    lj: &'a [u32],
    consts: &'a [PairConst],
    n_class: usize,
    with_theta: bool,
    dt: f64,
}

/// What one block writes: its owners' forces and its pairs' history and reactions.
struct Block<'a> {
    /// First owner.
    lo: usize,
    /// First pair.
    pa: usize,
    f: &'a mut [V3],
    t: &'a mut [V3],
    xi: &'a mut [[f64; 3]],
    theta: &'a mut [[f64; 3]],
    active: &'a mut [bool],
    reaction: &'a mut [Reaction],
}

impl SphereEngine {
    /// Pair forces: owners' sums into `p.f`/`p.t`, partners' reactions into `reaction`.
    pub(super) fn pair_pass(&mut self, dt: f64) -> BlockStats {
        let n = self.p.len();
        let owners = block_starts(n);
        let pairs: Vec<usize> = owners.iter().map(|&o| self.lists.start[o] as usize).collect();
        let with_theta = self.lists.with_theta;
        let sh = Shared {
            x: &self.p.x,
            v: &self.p.v,
            w: &self.p.w,
            r: &self.p.r,
            cls: &self.p.class,
            start: &self.lists.start,
            lj: &self.lists.j,
            consts: &self.pair_consts,
            n_class: self.n_class,
            with_theta,
            dt,
        };
        let xi_b = split_at_ends(&mut self.lists.xi, &pairs);
        let th_b = if with_theta {
            split_at_ends(&mut self.lists.theta, &pairs)
        } else {
            owners.windows(2).map(|_| &mut [][..]).collect()
        };
        let act_b = split_at_ends(&mut self.lists.active, &pairs);
        let re_b = split_at_ends(&mut self.reaction, &pairs);
        let f_b = split_at_ends(&mut self.p.f, &owners);
        let t_b = split_at_ends(&mut self.p.t, &owners);
        let simd = simd();
        xi_b.into_par_iter()
            .zip(th_b)
            .zip(re_b)
            .zip(f_b.into_par_iter().zip(t_b).zip(act_b))
            .enumerate()
            .map(|(b, (((xi, theta), reaction), ((f, t), active)))| {
                let blk = Block { lo: owners[b], pa: pairs[b], f, t, xi, theta, active, reaction };
                run_block(&sh, blk, simd)
            })
            .collect::<Vec<_>>()
            .into_iter()
            .fold(BlockStats::default(), BlockStats::merge)
    }
}

/// The lanes this processor runs: AVX2's token if it has it.
#[cfg(target_arch = "x86_64")]
type Simd = Option<super::simd::Avx2>;
/// The lanes this processor runs: the portable ones only.
#[cfg(not(target_arch = "x86_64"))]
type Simd = ();

/// The lanes this processor runs (the feature check, once per pass).
fn simd() -> Simd {
    #[cfg(target_arch = "x86_64")]
    {
        super::simd::Avx2::detect()
    }
}

fn run_block(sh: &Shared, blk: Block, simd: Simd) -> BlockStats {
    #[cfg(target_arch = "x86_64")]
    if let Some(t) = simd {
        // SAFETY: the token proves the processor has AVX2, which `block_avx2` is compiled for.
        return unsafe { block_avx2(t, sh, blk) };
    }
    let _ = simd;
    block::<Portable>((), sh, blk)
}

/// [`block`] compiled for AVX2, so that the lanes' intrinsics are inlined.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn block_avx2(t: super::simd::Avx2, sh: &Shared, blk: Block) -> BlockStats {
    block::<super::lanes::Avx>(t, sh, blk)
}

/// Both sweeps over one block.
#[inline(always)]
fn block<L: Lane>(t: L::Token, sh: &Shared, mut blk: Block) -> BlockStats {
    // Not `with_borrow_mut`: a closure would not be compiled for AVX2, nor the kernel in it.
    let mut buf = SCRATCH.take();
    let m = touching_pairs(sh, &mut blk, &mut buf);
    let st = contacts::<L>(t, sh, &mut blk, &buf.touching[..m]);
    SCRATCH.set(buf);
    st
}

/// A worker's lists of the pairs of one block that touch and that just came apart.
#[derive(Default)]
struct Scratch {
    /// (owner within the block, pair within the block) of each touching pair.
    touching: Vec<(u32, u32)>,
    /// Pair within the block of each pair that was in contact and is no longer.
    ended: Vec<u32>,
}

thread_local! {
    /// Each worker's scratch lists, kept from step to step so that they are not allocated and
    /// zeroed for every block.
    static SCRATCH: std::cell::RefCell<Scratch> = std::cell::RefCell::new(Scratch::default());
}

/// Second sweep: the touching pairs' forces.
#[inline(always)]
fn contacts<L: Lane>(t: L::Token, sh: &Shared, blk: &mut Block, touching: &[(u32, u32)]) -> BlockStats {
    let mut st = BlockStats { contacts: touching.len(), ..Default::default() };
    if sh.with_theta {
        for &(k, lp) in touching {
            one_contact(sh, blk, k as usize, lp as usize, &mut st);
        }
    } else {
        // One pair of classes (a bed of one size): the constants are set once for the block.
        let uniform = (sh.consts.len() == 1).then(|| K4::<L>::splat(t, &sh.consts[0]));
        for group in touching.chunks(LANES) {
            four_contacts::<L>(t, sh, blk, group, uniform.as_ref(), &mut st);
        }
    }
    st
}

/// First sweep: (owner, pair) within the block of each touching pair, in order, in `buf`
/// (grown as needed, never cleared: every slot up to the count returned is written); clears
/// the history and the reactions of pairs that came apart and zeroes the owners' sums.
#[inline(always)]
fn touching_pairs(sh: &Shared, blk: &mut Block, buf: &mut Scratch) -> usize {
    let n_pairs = blk.active.len();
    if buf.touching.len() < n_pairs {
        buf.touching.resize(n_pairs, (0, 0));
        buf.ended.resize(n_pairs, 0);
    }
    let touching = &mut buf.touching[..n_pairs];
    let ended = &mut buf.ended[..n_pairs];
    let (mut m, mut e) = (0, 0);
    for k in 0..blk.f.len() {
        let i = blk.lo + k;
        let (xi, ri) = (sh.x[i], sh.r[i]);
        let (p0, p1) = (sh.start[i] as usize, sh.start[i + 1] as usize);
        for (lp, &jj) in (p0 - blk.pa..p1 - blk.pa).zip(&sh.lj[p0..p1]) {
            let j = jj as usize;
            let rs = ri + sh.r[j];
            // "Not apart" rather than "closer than": a NaN distance is evaluated, and caught.
            let apart = (sh.x[j] - xi).norm_squared() >= rs * rs;
            let hit = !apart;
            // Both lists are written for every pair and their counts moved by the outcome:
            // a branch on it would be mispredicted about half the time.
            touching[m] = (k as u32, lp as u32);
            m += hit as usize;
            ended[e] = lp as u32;
            e += (blk.active[lp] & apart) as usize;
            blk.active[lp] = hit;
        }
        blk.f[k] = V3::zeros();
        blk.t[k] = V3::zeros();
    }
    for &lp in &ended[..e] {
        // Out of contact: forget the history once; the partner adds a zero reaction.
        let lp = lp as usize;
        blk.xi[lp] = [0.0; 3];
        blk.reaction[lp] = Reaction::default();
        if sh.with_theta {
            blk.theta[lp] = [0.0; 3];
        }
    }
    m
}

/// Notes a contact's overlap ratio if it is the deepest so far.
#[inline(always)]
fn note_overlap(st: &mut BlockStats, overlap: f64, ri: f64, rj: f64, i: usize, j: usize) {
    let ratio = overlap / (2.0 * ri.min(rj));
    if ratio > st.max_ratio {
        st.max_ratio = ratio;
        st.max_at = i;
        st.max_with = j as i64;
    }
}

/// One contact with the scalar kernel (EPSD scenes).
#[inline(always)]
fn one_contact(sh: &Shared, blk: &mut Block, k: usize, lp: usize, st: &mut BlockStats) {
    let (i, j) = (blk.lo + k, sh.lj[blk.pa + lp] as usize);
    let ri = sh.r[i];
    let d = sh.x[j] - sh.x[i];
    let dist = d.norm_squared().sqrt();
    let overlap = ri + sh.r[j] - dist;
    let (bi, bj) = (Kin { v: sh.v[i], w: sh.w[i], lever: ri }, Kin { v: sh.v[j], w: sh.w[j], lever: sh.r[j] });
    let pc = &sh.consts[sh.cls[i] as usize * sh.n_class + sh.cls[j] as usize];
    let springs = Springs { xi: &mut blk.xi[lp], theta: &mut blk.theta[lp] };
    let c = evaluate(pc, d * (1.0 / dist), overlap, &bi, &bj, springs, sh.dt);
    blk.f[k] += c.f;
    blk.t[k] += c.ti;
    blk.reaction[lp] = Reaction { f: -c.f, t: c.tj };
    note_overlap(st, overlap, ri, sh.r[j], i, j);
}

/// Up to four contacts with the lane kernel, their inputs gathered straight into registers; a
/// short group repeats its first contact in the spare lanes and drops their results.
#[inline(always)]
fn four_contacts<L: Lane>(
    t: L::Token,
    sh: &Shared,
    blk: &mut Block,
    group: &[(u32, u32)],
    uniform: Option<&K4<L>>,
    st: &mut BlockStats,
) {
    let lane = |l: usize| {
        let (k, lp) = group[if l < group.len() { l } else { 0 }];
        (k as usize, lp as usize, blk.lo + k as usize, sh.lj[blk.pa + lp as usize] as usize)
    };
    let ls = [lane(0), lane(1), lane(2), lane(3)];
    let a = |v: V3| [v.x, v.y, v.z];
    // Lane by lane through `by_lane`: `array::map` is not inlined into the AVX2 build.
    let inp = In4 {
        d: V::<L>::from_lanes(t, by_lane(&ls, |(_, _, i, j)| a(sh.x[j] - sh.x[i]))),
        vi: V::from_lanes(t, by_lane(&ls, |(_, _, i, _)| a(sh.v[i]))),
        wi: V::from_lanes(t, by_lane(&ls, |(_, _, i, _)| a(sh.w[i]))),
        vj: V::from_lanes(t, by_lane(&ls, |(_, _, _, j)| a(sh.v[j]))),
        wj: V::from_lanes(t, by_lane(&ls, |(_, _, _, j)| a(sh.w[j]))),
        xi: V::from_lanes(t, by_lane(&ls, |(_, lp, _, _)| blk.xi[lp])),
        ri: L::from_lanes(t, by_lane(&ls, |(_, _, i, _)| sh.r[i])),
        rj: L::from_lanes(t, by_lane(&ls, |(_, _, _, j)| sh.r[j])),
    };
    let konst = |i: usize, j: usize| &sh.consts[sh.cls[i] as usize * sh.n_class + sh.cls[j] as usize];
    let gathered;
    let k = match uniform {
        Some(k) => k,
        None => {
            gathered = K4::gather(t, by_lane(&ls, |(_, _, i, j)| konst(i, j)));
            &gathered
        }
    };
    let out = kernel(&inp, k, sh.dt);
    for (l, &(k, lp, i, j)) in ls.iter().enumerate().take(group.len()) {
        let f = V3::from(out.f.get(l));
        blk.f[k] += f;
        blk.t[k] += V3::from(out.ti.get(l));
        blk.reaction[lp] = Reaction { f: -f, t: V3::from(out.tj.get(l)) };
        blk.xi[lp] = out.xi.get(l);
        note_overlap(st, out.overlap[l], sh.r[i], sh.r[j], i, j);
    }
}
