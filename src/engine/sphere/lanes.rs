//! The particle-particle contact kernel over four contacts at once (Hertz-Mindlin with CDT or
//! no rolling resistance), for the pair pass.
//!
//! The kernel is written once over a [`Lane`] type: four f64, every operation lane by lane.
//! [`Portable`] is plain arrays (any processor); `Avx` is one 256-bit register, used only
//! inside the pair pass's AVX2 build. Branches of the scalar kernel become selects: both sides
//! are computed and each lane keeps its own. Each lane performs exactly the scalar kernel's
//! operations in the same order ([`super::contact::evaluate`]; no fused multiply-adds), so the
//! result is bit-identical to it on either type: the unit tests check that on random and on
//! edge-case contacts.

use super::contact::PairConst;
use crate::scene::schema::RollingModel;
use std::ops::{Add, Div, Mul, Neg, Sub};

/// Contacts evaluated together.
pub const LANES: usize = 4;

/// Four f64 in memory.
pub type A4 = [f64; LANES];

/// Four lanes of f64 and their comparisons.
pub trait Lane:
    Copy + Add<Output = Self> + Sub<Output = Self> + Mul<Output = Self> + Div<Output = Self> + Neg<Output = Self>
{
    /// One flag per lane.
    type Mask: Copy;
    /// The same value in every lane.
    fn splat(a: f64) -> Self;
    /// Loads four values.
    fn load(a: &A4) -> Self;
    /// Stores four values.
    fn store(self, to: &mut A4);
    /// Square root per lane.
    fn sqrt(self) -> Self;
    /// `a > b` per lane (false for NaN).
    fn gt(self, o: Self) -> Self::Mask;
    /// `a < b` per lane.
    fn lt(self, o: Self) -> Self::Mask;
    /// `a <= b` per lane.
    fn le(self, o: Self) -> Self::Mask;
    /// Flags from booleans.
    fn mask(b: [bool; LANES]) -> Self::Mask;
    /// Both flags.
    fn and(a: Self::Mask, b: Self::Mask) -> Self::Mask;
    /// `a` and not `b`.
    fn and_not(a: Self::Mask, b: Self::Mask) -> Self::Mask;
    /// Whether any flag is set.
    fn any(m: Self::Mask) -> bool;
    /// Per lane: `a` where `m` is set, `b` elsewhere.
    fn pick(m: Self::Mask, a: Self, b: Self) -> Self;
}

/// Four f64 as an array: the lanes for any processor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Portable(A4);

macro_rules! lanewise {
    ($t:ident, $tr:ident, $f:ident, $op:tt) => {
        impl $tr for $t {
            type Output = $t;
            #[inline(always)]
            fn $f(self, o: $t) -> $t {
                let (a, b) = (self.0, o.0);
                $t([a[0] $op b[0], a[1] $op b[1], a[2] $op b[2], a[3] $op b[3]])
            }
        }
    };
}
lanewise!(Portable, Add, add, +);
lanewise!(Portable, Sub, sub, -);
lanewise!(Portable, Mul, mul, *);
lanewise!(Portable, Div, div, /);

impl Neg for Portable {
    type Output = Portable;
    #[inline(always)]
    fn neg(self) -> Portable {
        Portable(self.0.map(|a| -a))
    }
}

impl Portable {
    #[inline(always)]
    fn cmp(self, o: Portable, f: impl Fn(f64, f64) -> bool) -> [bool; LANES] {
        let (a, b) = (self.0, o.0);
        [f(a[0], b[0]), f(a[1], b[1]), f(a[2], b[2]), f(a[3], b[3])]
    }
}

impl Lane for Portable {
    type Mask = [bool; LANES];
    #[inline(always)]
    fn splat(a: f64) -> Self {
        Portable([a; LANES])
    }
    #[inline(always)]
    fn load(a: &A4) -> Self {
        Portable(*a)
    }
    #[inline(always)]
    fn store(self, to: &mut A4) {
        *to = self.0;
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        Portable(self.0.map(f64::sqrt))
    }
    #[inline(always)]
    fn gt(self, o: Self) -> Self::Mask {
        self.cmp(o, |a, b| a > b)
    }
    #[inline(always)]
    fn lt(self, o: Self) -> Self::Mask {
        self.cmp(o, |a, b| a < b)
    }
    #[inline(always)]
    fn le(self, o: Self) -> Self::Mask {
        self.cmp(o, |a, b| a <= b)
    }
    #[inline(always)]
    fn mask(b: [bool; LANES]) -> Self::Mask {
        b
    }
    #[inline(always)]
    fn and(a: Self::Mask, b: Self::Mask) -> Self::Mask {
        [a[0] & b[0], a[1] & b[1], a[2] & b[2], a[3] & b[3]]
    }
    #[inline(always)]
    fn and_not(a: Self::Mask, b: Self::Mask) -> Self::Mask {
        [a[0] & !b[0], a[1] & !b[1], a[2] & !b[2], a[3] & !b[3]]
    }
    #[inline(always)]
    fn any(m: Self::Mask) -> bool {
        m[0] | m[1] | m[2] | m[3]
    }
    #[inline(always)]
    fn pick(m: Self::Mask, a: Self, b: Self) -> Self {
        let f = |l: usize| if m[l] { a.0[l] } else { b.0[l] };
        Portable([f(0), f(1), f(2), f(3)])
    }
}

#[cfg(target_arch = "x86_64")]
pub use avx::Avx;

#[cfg(target_arch = "x86_64")]
mod avx {
    //! Four f64 in one AVX register. Every method calls AVX intrinsics, so this type may only
    //! be used inside functions compiled with `#[target_feature(enable = "avx2")]` that run on
    //! a processor that has it (the pair pass checks, then calls its AVX2 build).
    #![allow(unsafe_code)]

    use super::{Lane, A4, LANES};
    use std::arch::x86_64::*;
    use std::ops::{Add, Div, Mul, Neg, Sub};

    /// Four f64 in one AVX register.
    #[derive(Clone, Copy)]
    pub struct Avx(__m256d);

    macro_rules! op {
        ($tr:ident, $f:ident, $intr:ident) => {
            impl $tr for Avx {
                type Output = Avx;
                #[inline(always)]
                fn $f(self, o: Avx) -> Avx {
                    // SAFETY: see the module comment (AVX is present where this runs).
                    Avx(unsafe { $intr(self.0, o.0) })
                }
            }
        };
    }
    op!(Add, add, _mm256_add_pd);
    op!(Sub, sub, _mm256_sub_pd);
    op!(Mul, mul, _mm256_mul_pd);
    op!(Div, div, _mm256_div_pd);

    impl Neg for Avx {
        type Output = Avx;
        #[inline(always)]
        fn neg(self) -> Avx {
            // Flips the sign bit, as scalar negation does.
            // SAFETY: see the module comment.
            Avx(unsafe { _mm256_xor_pd(self.0, _mm256_set1_pd(-0.0)) })
        }
    }

    impl Lane for Avx {
        type Mask = __m256d;
        #[inline(always)]
        fn splat(a: f64) -> Self {
            // SAFETY: see the module comment.
            Avx(unsafe { _mm256_set1_pd(a) })
        }
        #[inline(always)]
        fn load(a: &A4) -> Self {
            // SAFETY: `a` holds four f64; AVX as in the module comment.
            Avx(unsafe { _mm256_loadu_pd(a.as_ptr()) })
        }
        #[inline(always)]
        fn store(self, to: &mut A4) {
            // SAFETY: `to` holds four f64; AVX as in the module comment.
            unsafe { _mm256_storeu_pd(to.as_mut_ptr(), self.0) }
        }
        #[inline(always)]
        fn sqrt(self) -> Self {
            // SAFETY: see the module comment.
            Avx(unsafe { _mm256_sqrt_pd(self.0) })
        }
        #[inline(always)]
        fn gt(self, o: Self) -> Self::Mask {
            // Ordered and quiet: false for NaN, like `>`.
            // SAFETY: see the module comment.
            unsafe { _mm256_cmp_pd::<_CMP_GT_OQ>(self.0, o.0) }
        }
        #[inline(always)]
        fn lt(self, o: Self) -> Self::Mask {
            // SAFETY: see the module comment.
            unsafe { _mm256_cmp_pd::<_CMP_LT_OQ>(self.0, o.0) }
        }
        #[inline(always)]
        fn le(self, o: Self) -> Self::Mask {
            // SAFETY: see the module comment.
            unsafe { _mm256_cmp_pd::<_CMP_LE_OQ>(self.0, o.0) }
        }
        #[inline(always)]
        fn mask(b: [bool; LANES]) -> Self::Mask {
            let m = |k: usize| -(b[k] as i64);
            // SAFETY: see the module comment.
            unsafe { _mm256_castsi256_pd(_mm256_set_epi64x(m(3), m(2), m(1), m(0))) }
        }
        #[inline(always)]
        fn and(a: Self::Mask, b: Self::Mask) -> Self::Mask {
            // SAFETY: see the module comment.
            unsafe { _mm256_and_pd(a, b) }
        }
        #[inline(always)]
        fn and_not(a: Self::Mask, b: Self::Mask) -> Self::Mask {
            // `_mm256_andnot_pd(x, y)` is (not x) and y.
            // SAFETY: see the module comment.
            unsafe { _mm256_andnot_pd(b, a) }
        }
        #[inline(always)]
        fn any(m: Self::Mask) -> bool {
            // SAFETY: see the module comment.
            unsafe { _mm256_movemask_pd(m) != 0 }
        }
        #[inline(always)]
        fn pick(m: Self::Mask, a: Self, b: Self) -> Self {
            // SAFETY: see the module comment.
            Avx(unsafe { _mm256_blendv_pd(b.0, a.0, m) })
        }
    }
}

/// Four 3-vectors in memory.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct B3 {
    /// x components.
    pub x: A4,
    /// y components.
    pub y: A4,
    /// z components.
    pub z: A4,
}

impl B3 {
    /// Writes a vector into lane `l`.
    #[inline(always)]
    pub fn set(&mut self, l: usize, v: [f64; 3]) {
        (self.x[l], self.y[l], self.z[l]) = (v[0], v[1], v[2]);
    }

    /// The vector of lane `l`.
    #[inline(always)]
    pub fn get(&self, l: usize) -> [f64; 3] {
        [self.x[l], self.y[l], self.z[l]]
    }
}

/// A 3-vector per lane, in registers.
#[derive(Clone, Copy)]
struct V<L> {
    x: L,
    y: L,
    z: L,
}

impl<L: Lane> V<L> {
    #[inline(always)]
    fn load(b: &B3) -> Self {
        V { x: L::load(&b.x), y: L::load(&b.y), z: L::load(&b.z) }
    }

    #[inline(always)]
    fn store(self, b: &mut B3) {
        self.x.store(&mut b.x);
        self.y.store(&mut b.y);
        self.z.store(&mut b.z);
    }

    #[inline(always)]
    fn zero() -> Self {
        V { x: L::splat(0.0), y: L::splat(0.0), z: L::splat(0.0) }
    }

    #[inline(always)]
    fn add(self, o: Self) -> Self {
        V { x: self.x + o.x, y: self.y + o.y, z: self.z + o.z }
    }

    #[inline(always)]
    fn sub(self, o: Self) -> Self {
        V { x: self.x - o.x, y: self.y - o.y, z: self.z - o.z }
    }

    /// Each lane's vector times that lane's scalar (nalgebra's `v * s`).
    #[inline(always)]
    fn scale(self, s: L) -> Self {
        V { x: self.x * s, y: self.y * s, z: self.z * s }
    }

    /// nalgebra's order: (x x' + y y') + z z'.
    #[inline(always)]
    fn dot(self, o: Self) -> L {
        self.x * o.x + self.y * o.y + self.z * o.z
    }

    /// nalgebra's cross product, term for term.
    #[inline(always)]
    fn cross(self, b: Self) -> Self {
        V { x: self.y * b.z - self.z * b.y, y: self.z * b.x - self.x * b.z, z: self.x * b.y - self.y * b.x }
    }

    #[inline(always)]
    fn pick(m: L::Mask, a: Self, b: Self) -> Self {
        V { x: L::pick(m, a.x, b.x), y: L::pick(m, a.y, b.y), z: L::pick(m, a.z, b.z) }
    }
}

/// Four contacts' inputs: geometry, kinematics, history and constants.
#[derive(Debug, Clone, Copy, Default)]
pub struct Batch {
    /// Centre of j minus centre of i, m.
    pub d: B3,
    /// Velocity of i, m/s.
    pub vi: B3,
    /// Angular velocity of i, rad/s.
    pub wi: B3,
    /// Radius of i, m.
    pub ri: A4,
    /// Velocity of j, m/s.
    pub vj: B3,
    /// Angular velocity of j, rad/s.
    pub wj: B3,
    /// Radius of j (its lever arm), m.
    pub rj: A4,
    /// Tangential spring, m (updated in place).
    pub xi: B3,
    /// [`PairConst::kn`].
    pub kn: A4,
    /// [`PairConst::cn`].
    pub cn: A4,
    /// [`PairConst::kt`].
    pub kt: A4,
    /// [`PairConst::ct`].
    pub ct: A4,
    /// μ.
    pub mu: A4,
    /// μ_r.
    pub mu_r: A4,
    /// Whether the lane's pair has CDT rolling resistance (else none).
    pub cdt: [bool; LANES],
    /// Whether every lane has lane 0's constants (then only lane 0's are read).
    pub uniform: bool,
}

impl Batch {
    /// Copies a pair's constants into lane `l`. EPSD pairs are not for this kernel.
    #[inline(always)]
    pub fn set_consts(&mut self, l: usize, pc: &PairConst) {
        debug_assert!(pc.rolling != RollingModel::Epsd);
        self.kn[l] = pc.kn;
        self.cn[l] = pc.cn;
        self.kt[l] = pc.kt;
        self.ct[l] = pc.ct;
        self.mu[l] = pc.mu;
        self.mu_r[l] = pc.mu_r;
        self.cdt[l] = pc.rolling == RollingModel::Cdt;
    }
}

/// Four contacts' results.
#[derive(Debug, Clone, Copy, Default)]
pub struct Out4 {
    /// Overlap, m: (r_i + r_j) - |d|.
    pub overlap: A4,
    /// Force on i, N.
    pub f: B3,
    /// Torque on i, N·m.
    pub ti: B3,
    /// Torque on j, N·m.
    pub tj: B3,
}

/// Evaluates four touching contacts (see [`super::contact::evaluate`], whose operations each
/// lane repeats, with n = d (1 / |d|) as the pair pass computes it), updating `b.xi`.
#[inline(always)]
pub fn evaluate4<L: Lane>(b: &mut Batch, dt: f64) -> Out4 {
    let d = V::<L>::load(&b.d);
    let dist = d.dot(d).sqrt();
    let n = d.scale(L::splat(1.0) / dist);
    let (ri, rj) = (L::load(&b.ri), L::load(&b.rj));
    let overlap = ri + rj - dist;
    let (vi, wi, vj, wj) = (V::load(&b.vi), V::load(&b.wi), V::load(&b.vj), V::load(&b.wj));
    let v_rel = vi.sub(vj).add(wi.cross(n.scale(ri))).add(wj.cross(n.scale(rj)));
    let vn = v_rel.dot(n);
    let vt = v_rel.sub(n.scale(vn));
    let s = overlap.sqrt();
    let q = s.sqrt();
    // One pair of classes (a bed of one size): the constants are set once, in lane 0.
    let pc = |a: &A4| if b.uniform { L::splat(a[0]) } else { L::load(a) };
    let fn_raw = pc(&b.kn) * overlap * s + pc(&b.cn) * q * vn;
    let zero = L::splat(0.0);
    let fn_n = L::pick(fn_raw.gt(zero), fn_raw, zero);
    let st = pc(&b.kt) * s;
    let x = rotate_into_plane(V::load(&b.xi), n);
    let dt = L::splat(dt);
    let x = V { x: x.x + vt.x * dt, y: x.y + vt.y * dt, z: x.z + vt.z * dt };
    let (ft, x) = mindlin_force(x, vt, st, pc(&b.ct) * q, pc(&b.mu) * fn_n);
    x.store(&mut b.xi);
    let f = ft.sub(n.scale(fn_n));
    let c = n.cross(ft);
    let mut ti = c.scale(ri);
    let mut tj = c.scale(rj);
    let cdt = L::mask(if b.uniform { [b.cdt[0]; LANES] } else { b.cdt });
    if L::any(cdt) {
        let w_rel = wi.sub(wj);
        let w_roll = w_rel.sub(n.scale(w_rel.dot(n)));
        let w = w_roll.dot(w_roll).sqrt();
        let k = -pc(&b.mu_r) * fn_n / w;
        let m = V::pick(w.le(L::splat(1.0e-12)), V::zero(), w_roll.scale(k));
        ti = V::pick(cdt, ti.add(m.scale(ri)), ti);
        tj = V::pick(cdt, tj.sub(m.scale(rj)), tj);
    }
    let mut out = Out4::default();
    overlap.store(&mut out.overlap);
    f.store(&mut out.f);
    ti.store(&mut out.ti);
    tj.store(&mut out.tj);
    out
}

/// [`crate::material::tangential::rotate_into_plane`] per lane. The exact rescaling (a square
/// root) is computed only when some lane needs it: in a bed at rest no contact does.
#[inline(always)]
fn rotate_into_plane<L: Lane>(xi: V<L>, n: V<L>) -> V<L> {
    let d = xi.dot(n);
    let p = xi.sub(n.scale(d));
    let new2 = p.dot(p);
    let lost = d * d;
    let zero = L::splat(0.0);
    let eps = lost / new2;
    let taylor = L::splat(1.0) + L::splat(0.5) * eps;
    let small = eps.lt(L::splat(1e-6));
    let rotated = L::and(new2.gt(zero), lost.gt(zero));
    let s =
        if L::any(L::and_not(rotated, small)) { L::pick(small, taylor, (L::splat(1.0) + eps).sqrt()) } else { taylor };
    V::pick(rotated, p.scale(s), p)
}

/// [`crate::material::tangential::mindlin_force`] per lane: the force and the new spring. The
/// capped force and the reset spring (a square root and four divisions) are computed only when
/// some lane slips.
#[inline(always)]
fn mindlin_force<L: Lane>(x: V<L>, vt: V<L>, st: L, gamma_t: L, cap: L) -> (V<L>, V<L>) {
    let f = V { x: -st * x.x - gamma_t * vt.x, y: -st * x.y - gamma_t * vt.y, z: -st * x.z - gamma_t * vt.z };
    let f2 = f.dot(f);
    let slip = f2.gt(cap * cap);
    if !L::any(slip) {
        return (f, x);
    }
    let capped = f.scale(cap / f2.sqrt());
    let reset = V { x: -capped.x / st, y: -capped.y / st, z: -capped.z / st };
    let f = V::pick(slip, capped, f);
    let x = V::pick(L::and(slip, st.gt(L::splat(0.0))), reset, x);
    (f, x)
}

#[cfg(test)]
mod tests {
    use super::super::contact::{evaluate, Law, Other, PairConst};
    use super::super::V3;
    use super::*;

    fn rng(seed: u64) -> impl FnMut() -> f64 {
        let mut s = seed;
        move || {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64
        }
    }

    /// A random touching contact; `k` picks the edge cases: no rolling resistance, a new
    /// contact (no spring), a spring out of the tangent plane, a spring large enough to slip,
    /// no spin (below the CDT threshold), no sliding.
    fn case(rnd: &mut impl FnMut() -> f64, k: usize) -> (PairConst, [V3; 6], f64, f64, [f64; 3]) {
        let mut v = |s: f64| V3::new(rnd() - 0.5, rnd() - 0.5, rnd() - 0.5) * s;
        let n = v(1.0).normalize();
        let (vi, mut wi, mut vj, mut wj) = (v(0.5), v(200.0), v(0.5), v(200.0));
        let xi = match k % 4 {
            0 => V3::zeros(),
            1 => {
                let a = v(1e-5);
                a - n * a.dot(&n)
            }
            2 => v(1e-5),
            _ => v(1e-2),
        };
        if k % 7 == 0 {
            (wi, wj) = (V3::zeros(), V3::zeros());
        }
        if k % 5 == 0 {
            vj = vi;
        }
        let (ri, rj) = (1e-3 + 5e-3 * rnd(), 1e-3 + 5e-3 * rnd());
        let rolling = if k % 3 == 0 { RollingModel::None } else { RollingModel::Cdt };
        let law = Law { e_star: 1.3e7, g_star: 5.0e6, damp: 0.54, mu: 0.5 * rnd(), mu_r: 0.3 * rnd(), rolling };
        let pc = PairConst::new(&law, ri, 1e-4, rj, 2e-4);
        // Centres (ri + rj - overlap) apart along n.
        let d = n * (ri + rj - (1e-6 + 1e-4 * rnd()));
        (pc, [d, vi, wi, vj, wj, xi], ri, rj, [xi.x, xi.y, xi.z])
    }

    fn bits(v: [f64; 3]) -> [u64; 3] {
        v.map(f64::to_bits)
    }

    /// Runs `kernel` on batches of random contacts and checks each lane against the scalar
    /// kernel; `uniform` gives every lane lane 0's constants, set in lane 0 only.
    fn check_lanes(kernel: impl Fn(&mut Batch, f64) -> Out4, uniform: bool) {
        let mut rnd = rng(7);
        let dt = 2e-6;
        let (mut slipped, mut calm_batches) = (0, 0);
        for round in 0..2000 {
            // Every fourth batch has only new and in-plane springs, which mostly stick, so the
            // kernel's paths for a batch with no slip and no exact rescaling are checked too.
            let calm = round % 4 == 0;
            let pick = |l: usize| if calm { 4 * (round * LANES + l) + l % 2 } else { round * LANES + l };
            let mut cases: Vec<_> = (0..LANES).map(|l| case(&mut rnd, pick(l))).collect();
            let slipped_before = slipped;
            let mut b = Batch { uniform, ..Default::default() };
            if uniform {
                let pc0 = cases[0].0;
                cases.iter_mut().for_each(|c| c.0 = pc0);
                // Lanes 1-3 must not be read.
                for a in [&mut b.kn, &mut b.cn, &mut b.kt, &mut b.ct, &mut b.mu, &mut b.mu_r] {
                    *a = [f64::NAN; LANES];
                }
            }
            for (l, (pc, [d, vi, wi, vj, wj, _], ri, rj, xi)) in cases.iter().enumerate() {
                let a = |v: &V3| [v.x, v.y, v.z];
                b.d.set(l, a(d));
                b.vi.set(l, a(vi));
                b.wi.set(l, a(wi));
                b.vj.set(l, a(vj));
                b.wj.set(l, a(wj));
                (b.ri[l], b.rj[l]) = (*ri, *rj);
                b.xi.set(l, *xi);
                if !uniform || l == 0 {
                    b.set_consts(l, pc);
                }
            }
            let out = kernel(&mut b, dt);
            for (l, (pc, [d, vi, wi, vj, wj, _], ri, rj, xi0)) in cases.iter().enumerate() {
                let (mut xi, mut th) = (*xi0, [0.0; 3]);
                let dist = d.norm_squared().sqrt();
                let other = Other { v: *vj, w: *wj, lever: *rj };
                let want = evaluate(pc, d * (1.0 / dist), ri + rj - dist, *vi, *wi, *ri, &other, &mut xi, &mut th, dt);
                let a = |v: V3| [v.x, v.y, v.z];
                assert_eq!(out.overlap[l].to_bits(), (ri + rj - dist).to_bits(), "overlap, round {round} lane {l}");
                assert_eq!(bits(out.f.get(l)), bits(a(want.f)), "force, round {round} lane {l}");
                assert_eq!(bits(out.ti.get(l)), bits(a(want.ti)), "torque on i, round {round} lane {l}");
                assert_eq!(bits(out.tj.get(l)), bits(a(want.tj)), "torque on j, round {round} lane {l}");
                assert_eq!(bits(b.xi.get(l)), bits(xi), "spring, round {round} lane {l}");
                slipped += (V3::from(xi).norm() < 0.9 * V3::from(*xi0).norm()) as usize;
            }
            calm_batches += (slipped == slipped_before) as usize;
        }
        assert!(calm_batches > 100, "only {calm_batches} batches with no slip");
        // The cases must reach the slip branch often, or the test proves little.
        assert!(slipped > 500, "only {slipped} slipping contacts");
    }

    #[test]
    fn portable_lanes_are_bit_identical_to_the_scalar_kernel() {
        check_lanes(evaluate4::<Portable>, false);
        check_lanes(evaluate4::<Portable>, true);
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn evaluate_avx(b: &mut Batch, dt: f64) -> Out4 {
        evaluate4::<Avx>(b, dt)
    }

    #[cfg(target_arch = "x86_64")]
    #[test]
    fn avx_lanes_are_bit_identical_to_the_scalar_kernel() {
        if !std::is_x86_feature_detected!("avx2") {
            eprintln!("no AVX2 on this processor: nothing to check");
            return;
        }
        // SAFETY: AVX2 is present (checked above).
        check_lanes(|b, dt| unsafe { evaluate_avx(b, dt) }, false);
        // SAFETY: as above.
        check_lanes(|b, dt| unsafe { evaluate_avx(b, dt) }, true);
    }
}
