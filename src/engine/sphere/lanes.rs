//! The particle-particle contact kernel over four contacts at once (Hertz-Mindlin with CDT or
//! no rolling resistance), for the pair pass.
//!
//! The kernel is written once over a [`Lane`] type ([`super::simd`]): four f64, every
//! operation lane by lane. [`Portable`] is plain arrays (any processor); `Avx` is one 256-bit
//! register, used only inside the pair pass's AVX2 build. The pair pass puts each contact's
//! inputs straight into the lanes ([`In4`], [`K4`]), never into memory a value at a time to be
//! read back four at once: a wide load of narrow stores just made cannot be forwarded from the
//! store buffer and waits for them to reach the cache. Branches of the
//! scalar kernel become selects: both sides are computed and each lane keeps its own. Each
//! lane performs exactly the scalar kernel's operations in the same order
//! ([`crate::material::contact::evaluate`]; no fused multiply-adds), so the result is bit-identical to
//! it on either type: the unit tests check that on random and on edge-case contacts.

#[cfg(target_arch = "x86_64")]
pub use super::simd::Avx;
pub use super::simd::{Lane, Portable, A4, LANES};
use crate::material::contact::PairConst;
use crate::scene::schema::RollingModel;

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
    /// The vector of lane `l`.
    #[inline(always)]
    pub fn get(&self, l: usize) -> [f64; 3] {
        [self.x[l], self.y[l], self.z[l]]
    }
}

/// A 3-vector per lane, in registers.
#[derive(Clone, Copy)]
pub struct V<L> {
    /// x components.
    pub x: L,
    /// y components.
    pub y: L,
    /// z components.
    pub z: L,
}

impl<L: Lane> V<L> {
    /// Lane l gets `v[l]`.
    #[inline(always)]
    pub fn from_lanes(t: L::Token, v: [[f64; 3]; LANES]) -> Self {
        V {
            x: L::from_lanes(t, [v[0][0], v[1][0], v[2][0], v[3][0]]),
            y: L::from_lanes(t, [v[0][1], v[1][1], v[2][1], v[3][1]]),
            z: L::from_lanes(t, [v[0][2], v[1][2], v[2][2], v[3][2]]),
        }
    }

    #[inline(always)]
    fn store(self, b: &mut B3) {
        self.x.store(&mut b.x);
        self.y.store(&mut b.y);
        self.z.store(&mut b.z);
    }

    #[inline(always)]
    fn zero(t: L::Token) -> Self {
        V { x: L::splat(t, 0.0), y: L::splat(t, 0.0), z: L::splat(t, 0.0) }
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
    /// New tangential spring, m.
    pub xi: B3,
}

/// Four contacts' inputs, in registers.
#[derive(Clone, Copy)]
pub struct In4<L> {
    /// Centre of j minus centre of i, m.
    pub d: V<L>,
    /// Velocity of i, m/s.
    pub vi: V<L>,
    /// Angular velocity of i, rad/s.
    pub wi: V<L>,
    /// Velocity of j, m/s.
    pub vj: V<L>,
    /// Angular velocity of j, rad/s.
    pub wj: V<L>,
    /// Tangential spring, m.
    pub xi: V<L>,
    /// Radius of i, m.
    pub ri: L,
    /// Radius of j (its lever arm), m.
    pub rj: L,
}

/// Four contacts' constants, in registers ([`PairConst`] per lane).
#[derive(Clone, Copy)]
pub struct K4<L: Lane> {
    /// Normal stiffness factor.
    pub kn: L,
    /// Normal damping factor.
    pub cn: L,
    /// Tangential stiffness factor.
    pub kt: L,
    /// Tangential damping factor.
    pub ct: L,
    /// μ.
    pub mu: L,
    /// μ_r.
    pub mu_r: L,
    /// Lanes with CDT rolling resistance (else none).
    pub cdt: L::Mask,
    /// The lanes' token, for the kernel's constants.
    pub t: L::Token,
}

impl<L: Lane> K4<L> {
    /// The same constants in every lane.
    #[inline(always)]
    pub fn splat(t: L::Token, pc: &PairConst) -> Self {
        debug_assert!(super::batch::in_lanes(pc));
        K4 {
            kn: L::splat(t, pc.kn),
            cn: L::splat(t, pc.cn),
            kt: L::splat(t, pc.kt),
            ct: L::splat(t, pc.ct),
            mu: L::splat(t, pc.mu),
            mu_r: L::splat(t, pc.mu_r),
            cdt: L::mask(t, [pc.rolling == RollingModel::Cdt; LANES]),
            t,
        }
    }

    /// Each lane's own constants.
    #[inline(always)]
    pub fn gather(t: L::Token, pc: [&PairConst; LANES]) -> Self {
        debug_assert!(pc.iter().all(|p| super::batch::in_lanes(p)));
        // Lane by lane: `array::map` is not inlined into the AVX2 build.
        let f = |g: fn(&PairConst) -> f64| L::from_lanes(t, [g(pc[0]), g(pc[1]), g(pc[2]), g(pc[3])]);
        let cdt = |l: usize| pc[l].rolling == RollingModel::Cdt;
        K4 {
            kn: f(|p| p.kn),
            cn: f(|p| p.cn),
            kt: f(|p| p.kt),
            ct: f(|p| p.ct),
            mu: f(|p| p.mu),
            mu_r: f(|p| p.mu_r),
            cdt: L::mask(t, [cdt(0), cdt(1), cdt(2), cdt(3)]),
            t,
        }
    }
}

/// Evaluates four touching contacts (see [`crate::material::contact::evaluate`], whose operations each
/// lane repeats, with n = d (1 / |d|) as the pair pass computes it).
#[inline(always)]
pub fn kernel<L: Lane>(a: &In4<L>, k: &K4<L>, dt: f64) -> Out4 {
    let t = k.t;
    let d = a.d;
    let dist = d.dot(d).sqrt();
    let n = d.scale(L::splat(t, 1.0) / dist);
    let (ri, rj) = (a.ri, a.rj);
    let overlap = ri + rj - dist;
    let (vi, wi, vj, wj) = (a.vi, a.wi, a.vj, a.wj);
    let v_rel = vi.sub(vj).add(wi.cross(n.scale(ri))).add(wj.cross(n.scale(rj)));
    let vn = v_rel.dot(n);
    let vt = v_rel.sub(n.scale(vn));
    let s = overlap.sqrt();
    let q = s.sqrt();
    let fn_raw = k.kn * overlap * s + k.cn * q * vn;
    let zero = L::splat(t, 0.0);
    let fn_n = L::pick(fn_raw.gt(zero), fn_raw, zero);
    let st = k.kt * s;
    let x = rotate_into_plane(t, a.xi, n);
    let dt = L::splat(t, dt);
    let x = V { x: x.x + vt.x * dt, y: x.y + vt.y * dt, z: x.z + vt.z * dt };
    let (ft, x) = mindlin_force(t, x, vt, st, k.ct * q, k.mu * fn_n);
    let f = ft.sub(n.scale(fn_n));
    let c = n.cross(ft);
    let mut ti = c.scale(ri);
    let mut tj = c.scale(rj);
    if L::any(k.cdt) {
        let w_rel = wi.sub(wj);
        let w_roll = w_rel.sub(n.scale(w_rel.dot(n)));
        let w = w_roll.dot(w_roll).sqrt();
        let kr = -k.mu_r * fn_n / w;
        let m = V::pick(w.le(L::splat(t, 1.0e-12)), V::zero(t), w_roll.scale(kr));
        ti = V::pick(k.cdt, ti.add(m.scale(ri)), ti);
        tj = V::pick(k.cdt, tj.sub(m.scale(rj)), tj);
    }
    let mut out = Out4::default();
    overlap.store(&mut out.overlap);
    f.store(&mut out.f);
    ti.store(&mut out.ti);
    tj.store(&mut out.tj);
    x.store(&mut out.xi);
    out
}

/// [`crate::material::tangential::rotate_into_plane`] per lane. The exact rescaling (a square
/// root) is computed only when some lane needs it: in a bed at rest no contact does.
#[inline(always)]
fn rotate_into_plane<L: Lane>(t: L::Token, xi: V<L>, n: V<L>) -> V<L> {
    let d = xi.dot(n);
    let p = xi.sub(n.scale(d));
    let new2 = p.dot(p);
    let lost = d * d;
    let zero = L::splat(t, 0.0);
    let eps = lost / new2;
    let taylor = L::splat(t, 1.0) + L::splat(t, 0.5) * eps;
    let small = eps.lt(L::splat(t, 1e-6));
    let rotated = L::and(new2.gt(zero), lost.gt(zero));
    let s = if L::any(L::and_not(rotated, small)) {
        L::pick(small, taylor, (L::splat(t, 1.0) + eps).sqrt())
    } else {
        taylor
    };
    V::pick(rotated, p.scale(s), p)
}

/// [`crate::material::tangential::mindlin_force`] per lane: the force and the new spring. The
/// capped force and the reset spring (a square root and four divisions) are computed only when
/// some lane slips.
#[inline(always)]
fn mindlin_force<L: Lane>(t: L::Token, x: V<L>, vt: V<L>, st: L, gamma_t: L, cap: L) -> (V<L>, V<L>) {
    let f = V { x: -st * x.x - gamma_t * vt.x, y: -st * x.y - gamma_t * vt.y, z: -st * x.z - gamma_t * vt.z };
    let f2 = f.dot(f);
    let slip = f2.gt(cap * cap);
    if !L::any(slip) {
        return (f, x);
    }
    let capped = f.scale(cap / f2.sqrt());
    let reset = V { x: -capped.x / st, y: -capped.y / st, z: -capped.z / st };
    let f = V::pick(slip, capped, f);
    let x = V::pick(L::and(slip, st.gt(L::splat(t, 0.0))), reset, x);
    (f, x)
}

/// `[f(a[0]), .., f(a[3])]`, inlined where `array::map` is not (the gathers into lanes of the
/// pair pass and of [`super::batch`]).
#[inline(always)]
pub fn by_lane<T: Copy, U>(a: &[T; LANES], f: impl Fn(T) -> U) -> [U; LANES] {
    [f(a[0]), f(a[1]), f(a[2]), f(a[3])]
}

#[cfg(test)]
mod tests {
    #[cfg(target_arch = "x86_64")]
    use super::super::simd::Avx2;
    use super::super::V3;
    use super::*;
    use crate::material::contact::{evaluate, Kin, Law, PairConst, Springs};

    fn rng(seed: u64) -> impl FnMut() -> f64 {
        use rand::{Rng, SeedableRng};
        let mut g = rand_pcg::Pcg64::seed_from_u64(seed);
        move || g.random::<f64>()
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
        let law =
            Law { e_star: 1.3e7, g_star: 5.0e6, damp: 0.54, mu: 0.5 * rnd(), mu_r: 0.3 * rnd(), rolling, g_twist: 0.0 };
        let pc = PairConst::new(&law, ri, 1e-4, rj, 2e-4);
        // Centres (ri + rj - overlap) apart along n.
        let d = n * (ri + rj - (1e-6 + 1e-4 * rnd()));
        (pc, [d, vi, wi, vj, wj, xi], ri, rj, [xi.x, xi.y, xi.z])
    }

    fn bits(v: [f64; 3]) -> [u64; 3] {
        v.map(f64::to_bits)
    }

    /// One random contact: constants, [d, vi, wi, vj, wj, spring], ri, rj, spring.
    type Case = (PairConst, [V3; 6], f64, f64, [f64; 3]);

    /// The kernel on four contacts, their inputs put into registers as the pair pass does;
    /// `uniform` takes lane 0's constants for every lane.
    #[inline(always)]
    fn run<L: Lane>(t: L::Token, c: &[Case], uniform: bool, dt: f64) -> Out4 {
        let a = |v: &V3| [v.x, v.y, v.z];
        let each = |k: usize| V::<L>::from_lanes(t, [0, 1, 2, 3].map(|l| a(&c[l].1[k])));
        let inp = In4 {
            d: each(0),
            vi: each(1),
            wi: each(2),
            vj: each(3),
            wj: each(4),
            xi: V::from_lanes(t, [0, 1, 2, 3].map(|l| c[l].4)),
            ri: L::from_lanes(t, [0, 1, 2, 3].map(|l| c[l].2)),
            rj: L::from_lanes(t, [0, 1, 2, 3].map(|l| c[l].3)),
        };
        let k = if uniform { K4::splat(t, &c[0].0) } else { K4::gather(t, [&c[0].0, &c[1].0, &c[2].0, &c[3].0]) };
        kernel(&inp, &k, dt)
    }

    /// Runs `kernel` on batches of random contacts and checks each lane against the scalar
    /// kernel; `uniform` gives every lane lane 0's constants.
    fn check_lanes(kernel: impl Fn(&[Case], bool, f64) -> Out4, uniform: bool) {
        let mut rnd = rng(7);
        let dt = 2e-6;
        let (mut slipped, mut calm_batches) = (0, 0);
        for round in 0..2000 {
            // Every fourth batch has only new and in-plane springs, which mostly stick, so the
            // kernel's paths for a batch with no slip and no exact rescaling are checked too.
            let calm = round % 4 == 0;
            let pick = |l: usize| if calm { 4 * (round * LANES + l) + l % 2 } else { round * LANES + l };
            let mut cases: Vec<Case> = (0..LANES).map(|l| case(&mut rnd, pick(l))).collect();
            let slipped_before = slipped;
            if uniform {
                let pc0 = cases[0].0;
                cases.iter_mut().for_each(|c| c.0 = pc0);
            }
            let out = kernel(&cases, uniform, dt);
            for (l, (pc, [d, vi, wi, vj, wj, _], ri, rj, xi0)) in cases.iter().enumerate() {
                let (mut xi, mut th) = (*xi0, [0.0; 3]);
                let dist = d.norm_squared().sqrt();
                let (bi, bj) = (Kin { v: *vi, w: *wi, lever: *ri }, Kin { v: *vj, w: *wj, lever: *rj });
                let springs = Springs { xi: &mut xi, theta: &mut th };
                let want = evaluate(pc, d * (1.0 / dist), ri + rj - dist, &bi, &bj, springs, dt);
                let a = |v: V3| [v.x, v.y, v.z];
                assert_eq!(out.overlap[l].to_bits(), (ri + rj - dist).to_bits(), "overlap, round {round} lane {l}");
                assert_eq!(bits(out.f.get(l)), bits(a(want.f)), "force, round {round} lane {l}");
                assert_eq!(bits(out.ti.get(l)), bits(a(want.ti)), "torque on i, round {round} lane {l}");
                assert_eq!(bits(out.tj.get(l)), bits(a(want.tj)), "torque on j, round {round} lane {l}");
                assert_eq!(bits(out.xi.get(l)), bits(xi), "spring, round {round} lane {l}");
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
        check_lanes(|c, u, dt| run::<Portable>((), c, u, dt), false);
        check_lanes(|c, u, dt| run::<Portable>((), c, u, dt), true);
    }

    /// [`run`] compiled for AVX2, as the pair pass's AVX2 build is.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn run_avx(t: Avx2, c: &[Case], uniform: bool, dt: f64) -> Out4 {
        run::<Avx>(t, c, uniform, dt)
    }

    #[cfg(target_arch = "x86_64")]
    #[test]
    fn avx_lanes_are_bit_identical_to_the_scalar_kernel() {
        let Some(t) = Avx2::detect() else {
            eprintln!("no AVX2 on this processor: nothing to check");
            return;
        };
        // SAFETY: the token proves the processor has AVX2.
        check_lanes(|c, u, dt| unsafe { run_avx(t, c, u, dt) }, false);
        // SAFETY: as above.
        check_lanes(|c, u, dt| unsafe { run_avx(t, c, u, dt) }, true);
    }
}
