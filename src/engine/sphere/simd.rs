//! Four f64 lanes for the contact kernel ([`super::lanes`]): the [`Lane`] operations, on plain
//! arrays ([`Portable`], any processor) or on one AVX register (`Avx`, x86-64 with AVX2). Both
//! perform IEEE operations lane by lane with no fused multiply-adds, so they give the same bits.
//!
//! Every lane value comes from a constructor that takes the type's [`Lane::Token`]: `()` for
//! `Portable`, and for `Avx` an `Avx2`, which only `Avx2::detect` makes, on a processor that
//! has AVX2. So no `Avx` value, and no AVX instruction, can exist where the processor lacks
//! them: that is what makes the intrinsics' `unsafe` blocks sound.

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
    /// Proof that this processor runs these lanes' instructions.
    type Token: Copy;
    /// The same value in every lane.
    fn splat(t: Self::Token, a: f64) -> Self;
    /// Four values held in registers (no round trip through memory).
    fn from_lanes(t: Self::Token, a: A4) -> Self;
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
    fn mask(t: Self::Token, b: [bool; LANES]) -> Self::Mask;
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
    type Token = ();
    #[inline(always)]
    fn splat((): (), a: f64) -> Self {
        Portable([a; LANES])
    }
    #[inline(always)]
    fn from_lanes((): (), a: A4) -> Self {
        Portable(a)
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
    fn mask((): (), b: [bool; LANES]) -> Self::Mask {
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
pub use avx::{Avx, Avx2};

#[cfg(target_arch = "x86_64")]
mod avx {
    //! Four f64 in one AVX register. Every method calls AVX intrinsics, which are sound only
    //! on a processor with AVX: an `Avx` is made only from an [`Avx2`] token, and a token only
    //! by [`Avx2::detect`] on a processor that has AVX2. For speed, the code that uses it is
    //! compiled with `#[target_feature(enable = "avx2")]`, so the intrinsics are inlined.
    #![allow(unsafe_code)]

    use super::{Lane, A4, LANES};
    use std::arch::x86_64::*;
    use std::ops::{Add, Div, Mul, Neg, Sub};

    /// Four f64 in one AVX register.
    #[derive(Clone, Copy)]
    pub struct Avx(__m256d);

    /// Proof that this processor has AVX2 (and so AVX): made only by [`Avx2::detect`].
    #[derive(Debug, Clone, Copy)]
    pub struct Avx2(());

    impl Avx2 {
        /// The token, if this processor has AVX2.
        pub fn detect() -> Option<Avx2> {
            std::is_x86_feature_detected!("avx2").then_some(Avx2(()))
        }
    }

    macro_rules! op {
        ($tr:ident, $f:ident, $intr:ident) => {
            impl $tr for Avx {
                type Output = Avx;
                #[inline(always)]
                fn $f(self, o: Avx) -> Avx {
                    // SAFETY: an `Avx` exists, so AVX is present (module comment).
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
            // SAFETY: AVX is present (a token or an `Avx` exists: module comment).
            Avx(unsafe { _mm256_xor_pd(self.0, _mm256_set1_pd(-0.0)) })
        }
    }

    impl Lane for Avx {
        type Mask = __m256d;
        type Token = Avx2;
        #[inline(always)]
        fn splat(_: Avx2, a: f64) -> Self {
            // SAFETY: AVX is present (a token or an `Avx` exists: module comment).
            Avx(unsafe { _mm256_set1_pd(a) })
        }
        #[inline(always)]
        fn from_lanes(_: Avx2, a: A4) -> Self {
            // SAFETY: AVX is present (a token or an `Avx` exists: module comment).
            Avx(unsafe { _mm256_set_pd(a[3], a[2], a[1], a[0]) })
        }
        #[inline(always)]
        fn store(self, to: &mut A4) {
            // SAFETY: `to` holds four f64; AVX is present (module comment).
            unsafe { _mm256_storeu_pd(to.as_mut_ptr(), self.0) }
        }
        #[inline(always)]
        fn sqrt(self) -> Self {
            // SAFETY: AVX is present (a token or an `Avx` exists: module comment).
            Avx(unsafe { _mm256_sqrt_pd(self.0) })
        }
        #[inline(always)]
        fn gt(self, o: Self) -> Self::Mask {
            // Ordered and quiet: false for NaN, like `>`.
            // SAFETY: AVX is present (a token or an `Avx` exists: module comment).
            unsafe { _mm256_cmp_pd::<_CMP_GT_OQ>(self.0, o.0) }
        }
        #[inline(always)]
        fn lt(self, o: Self) -> Self::Mask {
            // SAFETY: AVX is present (a token or an `Avx` exists: module comment).
            unsafe { _mm256_cmp_pd::<_CMP_LT_OQ>(self.0, o.0) }
        }
        #[inline(always)]
        fn le(self, o: Self) -> Self::Mask {
            // SAFETY: AVX is present (a token or an `Avx` exists: module comment).
            unsafe { _mm256_cmp_pd::<_CMP_LE_OQ>(self.0, o.0) }
        }
        #[inline(always)]
        fn mask(_: Avx2, b: [bool; LANES]) -> Self::Mask {
            let m = |k: usize| -(b[k] as i64);
            // SAFETY: AVX is present (a token or an `Avx` exists: module comment).
            unsafe { _mm256_castsi256_pd(_mm256_set_epi64x(m(3), m(2), m(1), m(0))) }
        }
        #[inline(always)]
        fn and(a: Self::Mask, b: Self::Mask) -> Self::Mask {
            // SAFETY: AVX is present (a token or an `Avx` exists: module comment).
            unsafe { _mm256_and_pd(a, b) }
        }
        #[inline(always)]
        fn and_not(a: Self::Mask, b: Self::Mask) -> Self::Mask {
            // `_mm256_andnot_pd(x, y)` is (not x) and y.
            // SAFETY: AVX is present (a token or an `Avx` exists: module comment).
            unsafe { _mm256_andnot_pd(b, a) }
        }
        #[inline(always)]
        fn any(m: Self::Mask) -> bool {
            // SAFETY: AVX is present (a token or an `Avx` exists: module comment).
            unsafe { _mm256_movemask_pd(m) != 0 }
        }
        #[inline(always)]
        fn pick(m: Self::Mask, a: Self, b: Self) -> Self {
            // SAFETY: AVX is present (a token or an `Avx` exists: module comment).
            Avx(unsafe { _mm256_blendv_pd(b.0, a.0, m) })
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Lanes put into registers come back in their order, on either type.
    fn round_trip<L: Lane>(t: L::Token) {
        let a = [1.5, -0.0, f64::MIN_POSITIVE, 3.0e300];
        let mut out = [0.0; LANES];
        L::from_lanes(t, a).store(&mut out);
        assert_eq!(out.map(f64::to_bits), a.map(f64::to_bits));
    }

    #[test]
    fn lanes_keep_their_order() {
        round_trip::<Portable>(());
        #[cfg(target_arch = "x86_64")]
        if let Some(t) = Avx2::detect() {
            round_trip::<Avx>(t);
        }
    }
}
