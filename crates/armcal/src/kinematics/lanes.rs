//! The arithmetic the forward-kinematics kernel is written in, once: [`Lanes`] is either one
//! `f64` (one pose, [`super::Chain::fk`]) or, on x86-64, four `f64` in an AVX2 register (four
//! poses, [`super::Chain::fk_batch`]).
//!
//! Both instantiations perform the same IEEE operations in the same order (no fused
//! multiply-add, no reassociation), so a pose gets the same bits from the batch as from a
//! single call, on every CPU. The tests of `fk.rs` check this bit for bit.

use crate::conventions::Real;
use std::ops::{Add, Mul, Neg, Sub};

/// Numbers the kernel computes with: one or several `f64` lanes.
pub(crate) trait Lanes:
    Copy + Add<Output = Self> + Sub<Output = Self> + Mul<Output = Self> + Neg<Output = Self>
{
    /// Every lane `v`.
    fn splat(v: Real) -> Self;
    /// The quadrant step of [`sin_cos_kernel`]: from `t = x * 2/pi + 1.5 * 2^52`, whose low
    /// bits hold the quadrant `q`, and the kernels `s`, `c` of the reduced angle, the sine
    /// and cosine of `x` (swap for odd `q`, negate the sine for `q & 2`, the cosine for
    /// `(q + 1) & 2`).
    fn quadrant(t: Self, s: Self, c: Self) -> (Self, Self);
}

impl Lanes for Real {
    #[inline(always)]
    fn splat(v: Real) -> Self {
        v
    }
    #[inline(always)]
    fn quadrant(t: Self, s: Self, c: Self) -> (Self, Self) {
        let q = t.to_bits();
        let (s1, c1) = if q & 1 == 0 { (s, c) } else { (c, s) };
        let sin = if q & 2 == 0 { s1 } else { -s1 };
        let cos = if q.wrapping_add(1) & 2 == 0 { c1 } else { -c1 };
        (sin, cos)
    }
}

/// Sine and cosine of angles with |x| < 1e5 rad (the caller checks), to within about one
/// ulp: Cody-Waite reduction by pi/2 (two-part constant, exact for |x| < 2^20 * pi/2) and
/// the fdlibm minimax kernels on [-pi/4, pi/4] (the public-domain coefficients of `k_sin.c`
/// and `k_cos.c`), free of branches.
// the fdlibm coefficients are kept exactly as published
#[allow(clippy::excessive_precision)]
#[inline(always)]
pub(crate) fn sin_cos_kernel<V: Lanes>(x: V) -> (V, V) {
    const PIO2_1: Real = 1.570_796_326_734_125_614_17e+00;
    const PIO2_1T: Real = 6.077_100_506_506_192_249_32e-11;
    const S1: Real = -1.666_666_666_666_663_243_48e-01;
    const S2: Real = 8.333_333_333_322_489_461_24e-03;
    const S3: Real = -1.984_126_982_985_794_931_34e-04;
    const S4: Real = 2.755_731_370_707_006_767_89e-06;
    const S5: Real = -2.505_076_025_340_686_341_95e-08;
    const S6: Real = 1.589_690_995_211_550_102_21e-10;
    const C1: Real = 4.166_666_666_666_660_190_37e-02;
    const C2: Real = -1.388_888_888_887_410_957_49e-03;
    const C3: Real = 2.480_158_728_947_672_941_78e-05;
    const C4: Real = -2.755_731_435_139_066_330_35e-07;
    const C5: Real = 2.087_572_321_298_174_827_90e-09;
    const C6: Real = -1.135_964_755_778_819_482_65e-11;
    // round to nearest with the 1.5 * 2^52 trick: branch-free, and the quadrant is in the
    // low bits of the sum
    const MAGIC: Real = 6_755_399_441_055_744.0;
    let k = V::splat;
    let t = x * k(std::f64::consts::FRAC_2_PI) + k(MAGIC);
    let n = t - k(MAGIC);
    let r = (x - n * k(PIO2_1)) - n * k(PIO2_1T);
    let z = r * r;
    let s = r + r * z * (k(S1) + z * (k(S2) + z * (k(S3) + z * (k(S4) + z * (k(S5) + z * k(S6))))));
    let hz = k(0.5) * z;
    let w = k(1.0) - hz;
    let c = w
        + (((k(1.0) - w) - hz)
            + z * z * (k(C1) + z * (k(C2) + z * (k(C3) + z * (k(C4) + z * (k(C5) + z * k(C6)))))));
    V::quadrant(t, s, c)
}

/// Four `f64` lanes in an AVX2 register.
///
/// Its operations are `#[inline(always)]` wrappers of the AVX/AVX2 intrinsics; they are only
/// used inside functions compiled with `#[target_feature(enable = "avx2")]`, which are only
/// called after the CPU was seen to have AVX2 (`fk_batch`).
#[cfg(target_arch = "x86_64")]
pub(crate) mod avx2 {
    use super::Lanes;
    use crate::conventions::Real;
    use std::arch::x86_64::*;
    use std::ops::{Add, Mul, Neg, Sub};

    /// Four lanes.
    #[derive(Clone, Copy)]
    pub(crate) struct F64x4(__m256d);

    // SAFETY (every `unsafe` block of this module): the intrinsics need AVX and AVX2, and
    // these functions are only reached from `Chain::fk_batch_avx2`, which is compiled with
    // AVX2 enabled and only called once `is_x86_feature_detected!("avx2")` said yes; the
    // loads and stores go through arrays of exactly four lanes.

    impl F64x4 {
        /// Lanes from an array (lane 0 first).
        #[inline(always)]
        pub(crate) fn from_array(a: [Real; 4]) -> Self {
            unsafe { F64x4(_mm256_loadu_pd(a.as_ptr())) }
        }
        /// The lanes as an array (lane 0 first).
        #[inline(always)]
        pub(crate) fn to_array(self) -> [Real; 4] {
            let mut a = [0.0; 4];
            unsafe { _mm256_storeu_pd(a.as_mut_ptr(), self.0) };
            a
        }
    }

    impl Add for F64x4 {
        type Output = Self;
        #[inline(always)]
        fn add(self, o: Self) -> Self {
            unsafe { F64x4(_mm256_add_pd(self.0, o.0)) }
        }
    }
    impl Sub for F64x4 {
        type Output = Self;
        #[inline(always)]
        fn sub(self, o: Self) -> Self {
            unsafe { F64x4(_mm256_sub_pd(self.0, o.0)) }
        }
    }
    impl Mul for F64x4 {
        type Output = Self;
        #[inline(always)]
        fn mul(self, o: Self) -> Self {
            unsafe { F64x4(_mm256_mul_pd(self.0, o.0)) }
        }
    }
    impl Neg for F64x4 {
        type Output = Self;
        /// The sign bit flipped, as `-x` does for an `f64`.
        #[inline(always)]
        fn neg(self) -> Self {
            unsafe { F64x4(_mm256_xor_pd(self.0, _mm256_set1_pd(-0.0))) }
        }
    }

    impl Lanes for F64x4 {
        #[inline(always)]
        fn splat(v: Real) -> Self {
            unsafe { F64x4(_mm256_set1_pd(v)) }
        }
        #[inline(always)]
        fn quadrant(t: Self, s: Self, c: Self) -> (Self, Self) {
            unsafe {
                let q = _mm256_castpd_si256(t.0);
                let one = _mm256_set1_epi64x(1);
                let two = _mm256_set1_epi64x(2);
                // all-ones where the bit is set
                let odd = _mm256_castsi256_pd(_mm256_cmpeq_epi64(_mm256_and_si256(q, one), one));
                let s1 = _mm256_blendv_pd(s.0, c.0, odd);
                let c1 = _mm256_blendv_pd(c.0, s.0, odd);
                let neg_sin =
                    _mm256_castsi256_pd(_mm256_cmpeq_epi64(_mm256_and_si256(q, two), two));
                let q1 = _mm256_add_epi64(q, one);
                let neg_cos =
                    _mm256_castsi256_pd(_mm256_cmpeq_epi64(_mm256_and_si256(q1, two), two));
                let sin = _mm256_blendv_pd(s1, (-F64x4(s1)).0, neg_sin);
                let cos = _mm256_blendv_pd(c1, (-F64x4(c1)).0, neg_cos);
                (F64x4(sin), F64x4(cos))
            }
        }
    }
}
