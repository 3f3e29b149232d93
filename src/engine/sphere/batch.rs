//! The lane kernel ([`super::lanes`]) over a batch of touching ball contacts gathered by another
//! engine: the rapier engine's pairs of two balls, so that its fines cost what they cost here.
//!
//! Each contact comes with its centres' difference, both bodies' motion, its tangential spring
//! and its pair constants; the batch goes four at a time through the kernel, on AVX2 where the
//! processor has it, and gives each contact's force, torques, new spring and overlap. Every
//! lane repeats [`crate::material::contact::evaluate`]'s operations in its order, with
//! n = d (1 / |d|) and overlap = (r_i + r_j) - |d|, so a contact's result is bit-identical to
//! the scalar kernel's on the same inputs. Rolling is CDT or none: EPSD's rolling spring is not
//! in the lane kernel, and its contacts must go to the scalar kernel.

use super::lanes::{kernel, In4, Lane, Portable, K4, LANES, V};
use crate::material::contact::{ContactOut, PairConst};
use crate::math::V3;
use crate::scene::schema::RollingModel;

/// One touching contact of balls i and j.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BallContact {
    /// Centre of j minus centre of i, m.
    pub d: V3,
    /// Velocity of i, m/s.
    pub vi: V3,
    /// Angular velocity of i, rad/s.
    pub wi: V3,
    /// Velocity of j, m/s.
    pub vj: V3,
    /// Angular velocity of j, rad/s.
    pub wj: V3,
    /// Tangential spring, m.
    pub xi: [f64; 3],
    /// Radius of i, m.
    pub ri: f64,
    /// Radius of j, m.
    pub rj: f64,
    /// Index of its pair constants in the slice given to [`evaluate_batch`].
    pub konst: u32,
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

/// Whether contacts with these constants may go through [`evaluate_batch`].
pub fn in_lanes(pc: &PairConst) -> bool {
    pc.rolling != RollingModel::Epsd
}

/// Evaluates every contact of `contacts`, each with its constants `consts[konst]` (each
/// [`in_lanes`]), over a step of `dt` seconds; the results go to `out`, in order.
pub fn evaluate_batch(contacts: &[BallContact], consts: &[PairConst], dt: f64, out: &mut Vec<BallResult>) {
    debug_assert!(contacts.iter().all(|c| in_lanes(&consts[c.konst as usize])));
    out.clear();
    #[cfg(target_arch = "x86_64")]
    if let Some(t) = super::simd::Avx2::detect() {
        // SAFETY: the token proves the processor has AVX2, which `batch_avx2` is compiled for.
        unsafe { batch_avx2(t, contacts, consts, dt, out) };
        return;
    }
    batch::<Portable>((), contacts, consts, dt, out);
}

/// [`batch`] compiled for AVX2, so that the lanes' intrinsics are inlined.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn batch_avx2(
    t: super::simd::Avx2,
    contacts: &[BallContact],
    consts: &[PairConst],
    dt: f64,
    out: &mut Vec<BallResult>,
) {
    batch::<super::lanes::Avx>(t, contacts, consts, dt, out);
}

/// The batch four contacts at a time; a short group repeats its first contact in the spare
/// lanes and drops their results.
#[inline(always)]
fn batch<L: Lane>(t: L::Token, contacts: &[BallContact], consts: &[PairConst], dt: f64, out: &mut Vec<BallResult>) {
    for group in contacts.chunks(LANES) {
        let at = |l: usize| if l < group.len() { l } else { 0 };
        let ls = [at(0), at(1), at(2), at(3)];
        let a = |v: V3| [v.x, v.y, v.z];
        // Lane by lane: `array::map` is not inlined into the AVX2 build.
        let by = |f: &dyn Fn(&BallContact) -> [f64; 3]| {
            [f(&group[ls[0]]), f(&group[ls[1]]), f(&group[ls[2]]), f(&group[ls[3]])]
        };
        let inp = In4 {
            d: V::<L>::from_lanes(t, by(&|c| a(c.d))),
            vi: V::from_lanes(t, by(&|c| a(c.vi))),
            wi: V::from_lanes(t, by(&|c| a(c.wi))),
            vj: V::from_lanes(t, by(&|c| a(c.vj))),
            wj: V::from_lanes(t, by(&|c| a(c.wj))),
            xi: V::from_lanes(t, by(&|c| c.xi)),
            ri: L::from_lanes(t, [group[ls[0]].ri, group[ls[1]].ri, group[ls[2]].ri, group[ls[3]].ri]),
            rj: L::from_lanes(t, [group[ls[0]].rj, group[ls[1]].rj, group[ls[2]].rj, group[ls[3]].rj]),
        };
        let pc = |l: usize| &consts[group[ls[l]].konst as usize];
        let k = K4::gather(t, [pc(0), pc(1), pc(2), pc(3)]);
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
    /// 11 (full and short groups): every result equals the scalar kernel's bit for bit.
    #[test]
    fn the_batch_is_the_scalar_kernel_bit_for_bit() {
        let mut g = rand_pcg::Pcg64::seed_from_u64(11);
        let law = |damp: f64, mu_r: f64, rolling: RollingModel| {
            let law = Law { e_star: 2.7e6, g_star: 1.1e6, damp, mu: 0.5, mu_r, rolling };
            PairConst::new(&law, 3.0e-3, 1.1e-4, 1.5e-3, 1.4e-5)
        };
        let pcs =
            [law(0.54, 0.2, RollingModel::Cdt), law(1.2, 0.0, RollingModel::None), law(0.05, 0.1, RollingModel::Cdt)];
        let mut v = |s: f64| V3::new(g.random::<f64>() - 0.5, g.random::<f64>() - 0.5, g.random::<f64>() - 0.5) * s;
        let (mut compared, mut slid) = (0, 0);
        for len in 0..12 {
            let mut contacts = vec![];
            for k in 0..len {
                let (ri, rj) = (1.5e-3 * (1.0 + (k % 3) as f64), 1.5e-3);
                let dir = v(1.0).normalize();
                let overlap = (ri + rj) * 1e-3 * (1.0 + k as f64);
                // Large springs slide (Coulomb cap), small ones stick.
                let xi = v(if k % 2 == 0 { 1e-7 } else { 1e-3 });
                contacts.push(BallContact {
                    d: dir * (ri + rj - overlap),
                    vi: v(0.02),
                    wi: v(5.0),
                    vj: v(0.02),
                    wj: v(5.0),
                    xi: [xi.x, xi.y, xi.z],
                    ri,
                    rj,
                    konst: (k % 3) as u32,
                });
            }
            let mut out = vec![];
            evaluate_batch(&contacts, &pcs, 2.3e-5, &mut out);
            assert_eq!(out.len(), len);
            for (c, r) in contacts.iter().zip(&out) {
                let pc = &pcs[c.konst as usize];
                let dist = c.d.norm_squared().sqrt();
                let (mut xi, mut theta) = (c.xi, [0.0; 3]);
                let (bi, bj) = (Kin { v: c.vi, w: c.wi, lever: c.ri }, Kin { v: c.vj, w: c.wj, lever: c.rj });
                let springs = Springs { xi: &mut xi, theta: &mut theta };
                let s = evaluate(pc, c.d * (1.0 / dist), c.ri + c.rj - dist, &bi, &bj, springs, 2.3e-5);
                assert_eq!((r.c.f, r.c.ti, r.c.tj), (s.f, s.ti, s.tj));
                assert_eq!(r.xi, xi);
                assert_eq!(r.overlap_m.to_bits(), (c.ri + c.rj - dist).to_bits());
                let n = c.d / dist;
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
