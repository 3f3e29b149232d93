//! The lane kernel ([`super::lanes`]) over a batch of touching ball contacts gathered by another
//! engine: the rapier engine's pairs of two balls, so that its fines cost what they cost here.
//!
//! A contact names its two balls and carries its tangential spring; the batch goes four at a
//! time through the kernel, on AVX2 where the processor has it, each contact's inputs read
//! straight from the balls' arrays into the lanes (as the pair pass does), and gives each
//! contact's force, torques, new spring and overlap. Every lane repeats
//! [`crate::material::contact::evaluate`]'s operations in its order, with n = d (1 / |d|) and
//! overlap = (r_i + r_j) - |d|, d = x_j - x_i, so a contact's result is bit-identical to the
//! scalar kernel's on the same inputs. Rolling is CDT or none: EPSD's rolling spring is not in
//! the lane kernel, and its contacts must go to the scalar kernel.

use super::lanes::{by_lane, kernel, In4, Lane, Portable, K4, LANES, V};
use crate::material::contact::{ContactOut, PairConst};
use crate::math::V3;
use crate::scene::schema::RollingModel;

/// The balls a batch reads, by slot, and their classes' radii and pair constants.
#[derive(Debug, Clone, Copy)]
pub struct Balls<'a> {
    /// Centres, m.
    pub x: &'a [V3],
    /// Velocities, m/s.
    pub v: &'a [V3],
    /// Angular velocities, rad/s.
    pub w: &'a [V3],
    /// Classes.
    pub class: &'a [u16],
    /// Radius of each class, m.
    pub radius_m: &'a [f64],
    /// Pair constants of classes a and b at `a * n_class + b`.
    pub consts: &'a [PairConst],
    /// Classes.
    pub n_class: usize,
}

impl Balls<'_> {
    /// The pair constants of balls `i` and `j`.
    #[inline(always)]
    pub fn konst(&self, i: usize, j: usize) -> &PairConst {
        &self.consts[self.class[i] as usize * self.n_class + self.class[j] as usize]
    }

    /// The radius of ball `i`, m.
    #[inline(always)]
    pub fn radius(&self, i: usize) -> f64 {
        self.radius_m[self.class[i] as usize]
    }
}

/// One touching contact: balls i (the owner) and j, and its tangential spring, m.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BallContact {
    /// Slot of i.
    pub i: u32,
    /// Slot of j.
    pub j: u32,
    /// Tangential spring, m.
    pub xi: [f64; 3],
}

/// One contact's result.
#[derive(Debug, Clone, Copy)]
pub struct BallResult {
    /// Force on i and torques on i and j.
    pub c: ContactOut,
    /// New tangential spring, m.
    pub xi: [f64; 3],
    /// Overlap, m.
    pub overlap_m: f64,
}

/// Whether contacts with these constants may go through [`evaluate_batch`]: the lane kernel
/// keeps no relative rotation, so neither EPSD rolling nor twisting.
pub fn in_lanes(pc: &PairConst) -> bool {
    pc.rolling != RollingModel::Epsd && !pc.twists()
}

/// Evaluates every contact of `contacts` (each pair's constants [`in_lanes`]) over a step of
/// `dt` seconds; the results go to `out`, in order.
pub fn evaluate_batch(balls: &Balls, contacts: &[BallContact], dt: f64, out: &mut Vec<BallResult>) {
    debug_assert!(contacts.iter().all(|c| in_lanes(balls.konst(c.i as usize, c.j as usize))));
    out.clear();
    #[cfg(target_arch = "x86_64")]
    if let Some(t) = super::simd::Avx2::detect() {
        // SAFETY: the token proves the processor has AVX2, which `batch_avx2` is compiled for.
        unsafe { batch_avx2(t, balls, contacts, dt, out) };
        return;
    }
    batch::<Portable>((), balls, contacts, dt, out);
}

/// [`batch`] compiled for AVX2, so that the lanes' intrinsics are inlined.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn batch_avx2(t: super::simd::Avx2, balls: &Balls, contacts: &[BallContact], dt: f64, out: &mut Vec<BallResult>) {
    batch::<super::lanes::Avx>(t, balls, contacts, dt, out);
}

/// The batch four contacts at a time; a short group repeats its first contact in the spare
/// lanes and drops their results.
#[inline(always)]
fn batch<L: Lane>(t: L::Token, b: &Balls, contacts: &[BallContact], dt: f64, out: &mut Vec<BallResult>) {
    for group in contacts.chunks(LANES) {
        let lane = |l: usize| {
            let c = &group[if l < group.len() { l } else { 0 }];
            (c.i as usize, c.j as usize, c.xi)
        };
        let ls = [lane(0), lane(1), lane(2), lane(3)];
        let a = |v: V3| [v.x, v.y, v.z];
        // Lane by lane through `by_lane`: `array::map` is not inlined into the AVX2 build.
        let inp = In4 {
            d: V::<L>::from_lanes(t, by_lane(&ls, |(i, j, _)| a(b.x[j] - b.x[i]))),
            vi: V::from_lanes(t, by_lane(&ls, |(i, _, _)| a(b.v[i]))),
            wi: V::from_lanes(t, by_lane(&ls, |(i, _, _)| a(b.w[i]))),
            vj: V::from_lanes(t, by_lane(&ls, |(_, j, _)| a(b.v[j]))),
            wj: V::from_lanes(t, by_lane(&ls, |(_, j, _)| a(b.w[j]))),
            xi: V::from_lanes(t, by_lane(&ls, |(_, _, xi)| xi)),
            ri: L::from_lanes(t, by_lane(&ls, |(i, _, _)| b.radius(i))),
            rj: L::from_lanes(t, by_lane(&ls, |(_, j, _)| b.radius(j))),
        };
        let k = K4::gather(t, by_lane(&ls, |(i, j, _)| b.konst(i, j)));
        let o = kernel(&inp, &k, dt);
        for l in 0..group.len() {
            let c = ContactOut { f: V3::from(o.f.get(l)), ti: V3::from(o.ti.get(l)), tj: V3::from(o.tj.get(l)) };
            out.push(BallResult { c, xi: o.xi.get(l), overlap_m: o.overlap[l] });
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::material::contact::{evaluate, Kin, Law, Springs};
    use rand::{Rng, SeedableRng};

    /// Random touching contacts of balls of several sizes under three pair laws (no rolling
    /// resistance and CDT, springs that stick and that slide), in batches of every length from 0 to
    /// 11 (full and short groups): every result equals the scalar kernel's bit for bit, on the
    /// processor's lanes and on the portable ones.
    #[test]
    fn the_batch_is_the_scalar_kernel_bit_for_bit() {
        let mut g = rand_pcg::Pcg64::seed_from_u64(11);
        let law = |damp: f64, mu_r: f64, rolling: RollingModel| {
            let law = Law { e_star: 2.7e6, g_star: 1.1e6, damp, mu: 0.5, mu_r, rolling, g_twist: 0.0 };
            PairConst::new(&law, 3.0e-3, 1.1e-4, 1.5e-3, 1.4e-5)
        };
        let pcs =
            [law(0.54, 0.2, RollingModel::Cdt), law(1.2, 0.0, RollingModel::None), law(0.05, 0.1, RollingModel::Cdt)];
        let mut v = |s: f64| V3::new(g.random::<f64>() - 0.5, g.random::<f64>() - 0.5, g.random::<f64>() - 0.5) * s;
        // Balls 0..12 of three classes (radii 1.5, 3, 4.5 mm), each contact of ball k with ball
        // k + 12, placed at an overlap growing with k.
        let radius_m = [1.5e-3, 3.0e-3, 4.5e-3];
        let class: Vec<u16> = (0..24).map(|k| (k % 3) as u16).collect();
        let (mut x, mut vel, mut w) = (vec![V3::zeros(); 24], vec![V3::zeros(); 24], vec![V3::zeros(); 24]);
        for k in 0..12 {
            let (ri, rj) = (radius_m[k % 3], radius_m[(k + 12) % 3]);
            let overlap = (ri + rj) * 1e-3 * (1.0 + k as f64);
            x[k] = v(0.1);
            x[k + 12] = x[k] + v(1.0).normalize() * (ri + rj - overlap);
            for m in [k, k + 12] {
                vel[m] = v(0.02);
                w[m] = v(5.0);
            }
        }
        let consts: Vec<PairConst> = (0..9).map(|k| pcs[k % 3]).collect();
        let balls = Balls { x: &x, v: &vel, w: &w, class: &class, radius_m: &radius_m, consts: &consts, n_class: 3 };
        let (mut compared, mut slid) = (0, 0);
        for len in 0..12 {
            // Large springs slide (Coulomb cap), small ones stick.
            let contacts: Vec<BallContact> = (0..len)
                .map(|k| {
                    let xi = v(if k % 2 == 0 { 1e-7 } else { 1e-3 });
                    BallContact { i: k as u32, j: k as u32 + 12, xi: [xi.x, xi.y, xi.z] }
                })
                .collect();
            let mut out = vec![];
            evaluate_batch(&balls, &contacts, 2.3e-5, &mut out);
            assert_eq!(out.len(), len);
            // The portable lanes give the same bits as the processor's (AVX2 where present).
            let mut portable = vec![];
            batch::<Portable>((), &balls, &contacts, 2.3e-5, &mut portable);
            for (p, r) in portable.iter().zip(&out) {
                assert_eq!((p.c.f, p.c.ti, p.c.tj, p.xi), (r.c.f, r.c.ti, r.c.tj, r.xi));
                assert_eq!(p.overlap_m.to_bits(), r.overlap_m.to_bits());
            }
            for (c, r) in contacts.iter().zip(&out) {
                let (i, j) = (c.i as usize, c.j as usize);
                let pc = balls.konst(i, j);
                let (ri, rj) = (balls.radius(i), balls.radius(j));
                let d = x[j] - x[i];
                let dist = d.norm_squared().sqrt();
                let (mut xi, mut theta) = (c.xi, [0.0; 3]);
                let (bi, bj) = (Kin { v: vel[i], w: w[i], lever: ri }, Kin { v: vel[j], w: w[j], lever: rj });
                let springs = Springs { xi: &mut xi, theta: &mut theta };
                let s = evaluate(pc, d * (1.0 / dist), ri + rj - dist, &bi, &bj, springs, 2.3e-5);
                assert_eq!((r.c.f, r.c.ti, r.c.tj), (s.f, s.ti, s.tj));
                assert_eq!(r.xi, xi);
                assert_eq!(r.overlap_m.to_bits(), (ri + rj - dist).to_bits());
                let n = d / dist;
                let f_n = -s.f.dot(&n);
                assert!(f_n > 0.0, "a touching contact pushes");
                slid += ((s.f + n * f_n).norm() >= 0.5 * f_n * (1.0 - 1e-9)) as usize;
                compared += 1;
            }
        }
        assert_eq!(compared, 66);
        // Both branches of the Coulomb cap were compared.
        assert!(slid > 10 && slid < 56, "{slid} of 66 slid");
    }
}
