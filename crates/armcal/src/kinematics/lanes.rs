//! The arithmetic the forward-kinematics kernel is written in, once: [`Lanes`] is one `f64`
//! ([`Real`], products and sums rounded apart; [`Fused`], multiply-adds fused), four `f64`
//! in an AVX2 register ([`avx2::F64x4Fma`], fused), or two of any of these side by side
//! ([`Pair`]).
//!
//! The kernel says where a product and a sum may fuse (`mul_add`, `mul_sub`) and never
//! reassociates. Every instantiation that fuses gives the same bits as every other that
//! fuses, and likewise for those that do not. [`super::Chain`] picks once per call:
//!
//! | CPU | `Chain::fk` (one pose) | `Chain::fk_batch` |
//! |---|---|---|
//! | x86-64 with AVX2 and FMA | [`Fused`] | [`avx2::F64x4Fma`], 8 poses at a time as a [`Pair`] |
//! | x86-64 with FMA, no AVX2 | [`Fused`] | one [`Fused`] pose at a time |
//! | any other | [`Real`] | one [`Real`] pose at a time |
//!
//! So on any one CPU a pose gets the same bits from the batch as from a single call (tested
//! bit for bit in `fk.rs`); between a CPU that fuses and one that does not, the coordinates
//! differ by rounding only (tested: below 1e-12 mm).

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
    /// `self * b + c`, fused (one rounding) or not, as the type says.
    fn mul_add(self, b: Self, c: Self) -> Self;
    /// `self * b - c`, fused or not as [`Lanes::mul_add`] (the negation is exact).
    #[inline(always)]
    fn mul_sub(self, b: Self, c: Self) -> Self {
        self.mul_add(b, -c)
    }
}

impl Lanes for Real {
    #[inline(always)]
    fn splat(v: Real) -> Self {
        v
    }
    /// Rounded apart: `self * b`, then `+ c`.
    #[inline(always)]
    fn mul_add(self, b: Self, c: Self) -> Self {
        self * b + c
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

/// One `f64` whose multiply-adds are fused (`f64::mul_add`, one rounding). Only fast inside
/// functions compiled with the `fma` target feature, which `Chain::fk` calls once the CPU
/// was seen to have it; elsewhere `f64::mul_add` is a correct but slow library call.
// only the x86-64 paths (and the tests) fuse
#[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
#[derive(Clone, Copy)]
pub(crate) struct Fused(pub(crate) Real);

impl Add for Fused {
    type Output = Self;
    #[inline(always)]
    fn add(self, o: Self) -> Self {
        Fused(self.0 + o.0)
    }
}
impl Sub for Fused {
    type Output = Self;
    #[inline(always)]
    fn sub(self, o: Self) -> Self {
        Fused(self.0 - o.0)
    }
}
impl Mul for Fused {
    type Output = Self;
    #[inline(always)]
    fn mul(self, o: Self) -> Self {
        Fused(self.0 * o.0)
    }
}
impl Neg for Fused {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        Fused(-self.0)
    }
}
impl Lanes for Fused {
    #[inline(always)]
    fn splat(v: Real) -> Self {
        Fused(v)
    }
    #[inline(always)]
    fn quadrant(t: Self, s: Self, c: Self) -> (Self, Self) {
        let (s, c) = Real::quadrant(t.0, s.0, c.0);
        (Fused(s), Fused(c))
    }
    #[inline(always)]
    fn mul_add(self, b: Self, c: Self) -> Self {
        Fused(self.0.mul_add(b.0, c.0))
    }
}

/// The one-lane kinds of [`Lanes`]: [`Real`] and [`Fused`].
pub(crate) trait Scalar: Lanes {
    /// The lane's value.
    fn real(self) -> Real;
}
impl Scalar for Real {
    #[inline(always)]
    fn real(self) -> Real {
        self
    }
}
impl Scalar for Fused {
    #[inline(always)]
    fn real(self) -> Real {
        self.0
    }
}

/// Sine and cosine of angles with |x| < 1e5 rad (the caller checks), to within about one
/// ulp: Cody-Waite reduction by pi/2 (two-part constant, exact for |x| < 2^20 * pi/2) and
/// the fdlibm minimax kernels on [-pi/4, pi/4] (the public-domain coefficients of `k_sin.c`
/// and `k_cos.c`), free of branches.
// the fdlibm coefficients are kept exactly as published
#[allow(clippy::excessive_precision)]
#[inline(always)]
pub(crate) fn sin_cos_kernel_n<V: Lanes, const N: usize>(x: [V; N]) -> ([V; N], [V; N]) {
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
    // each step for every angle before the next step: the angles' dependent chains of
    // about 60 cycles interleave, so the pipes stay busy (the order of the operations on
    // any one angle is unchanged)
    // (plain index loops: they unroll inside the vector kernel, where closures passed to
    // `array::map` would not be inlined)
    let z0 = k(0.0);
    let (mut t, mut r, mut z) = ([z0; N], [z0; N], [z0; N]);
    for i in 0..N {
        t[i] = x[i].mul_add(k(std::f64::consts::FRAC_2_PI), k(MAGIC));
    }
    for i in 0..N {
        let n = t[i] - k(MAGIC);
        r[i] = (-n).mul_add(k(PIO2_1T), (-n).mul_add(k(PIO2_1), x[i]));
    }
    for i in 0..N {
        z[i] = r[i] * r[i];
    }
    let (mut s, mut ps) = ([z0; N], [z0; N]);
    for i in 0..N {
        ps[i] = z[i].mul_add(k(S6), k(S5));
    }
    for c in [S4, S3, S2, S1] {
        for i in 0..N {
            ps[i] = z[i].mul_add(ps[i], k(c));
        }
    }
    for i in 0..N {
        s[i] = (r[i] * z[i]).mul_add(ps[i], r[i]);
    }
    let (mut c, mut pc, mut hz, mut w) = ([z0; N], [z0; N], [z0; N], [z0; N]);
    for i in 0..N {
        hz[i] = k(0.5) * z[i];
        w[i] = k(1.0) - hz[i];
        pc[i] = z[i].mul_add(k(C6), k(C5));
    }
    for cc in [C4, C3, C2, C1] {
        for i in 0..N {
            pc[i] = z[i].mul_add(pc[i], k(cc));
        }
    }
    for i in 0..N {
        c[i] = w[i] + (z[i] * z[i]).mul_add(pc[i], (k(1.0) - w[i]) - hz[i]);
    }
    let mut sin = [k(0.0); N];
    let mut cos = [k(0.0); N];
    for i in 0..N {
        (sin[i], cos[i]) = V::quadrant(t[i], s[i], c[i]);
    }
    (sin, cos)
}

/// [`sin_cos_kernel_n`] of one angle (one value of `V`).
#[inline(always)]
pub(crate) fn sin_cos_kernel<V: Lanes>(x: V) -> (V, V) {
    let ([s], [c]) = sin_cos_kernel_n([x]);
    (s, c)
}

/// Two independent sets of lanes computed side by side (two blocks of poses): the kernel's
/// dependent chains of two blocks interleave, which hides their latency.
// only the x86-64 batch pairs its blocks
#[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
#[derive(Clone, Copy)]
pub(crate) struct Pair<V>(pub(crate) V, pub(crate) V);

impl<V: Lanes> Add for Pair<V> {
    type Output = Self;
    #[inline(always)]
    fn add(self, o: Self) -> Self {
        Pair(self.0 + o.0, self.1 + o.1)
    }
}
impl<V: Lanes> Sub for Pair<V> {
    type Output = Self;
    #[inline(always)]
    fn sub(self, o: Self) -> Self {
        Pair(self.0 - o.0, self.1 - o.1)
    }
}
impl<V: Lanes> Mul for Pair<V> {
    type Output = Self;
    #[inline(always)]
    fn mul(self, o: Self) -> Self {
        Pair(self.0 * o.0, self.1 * o.1)
    }
}
impl<V: Lanes> Neg for Pair<V> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        Pair(-self.0, -self.1)
    }
}
impl<V: Lanes> Lanes for Pair<V> {
    #[inline(always)]
    fn splat(v: Real) -> Self {
        Pair(V::splat(v), V::splat(v))
    }
    #[inline(always)]
    fn quadrant(t: Self, s: Self, c: Self) -> (Self, Self) {
        let (s0, c0) = V::quadrant(t.0, s.0, c.0);
        let (s1, c1) = V::quadrant(t.1, s.1, c.1);
        (Pair(s0, s1), Pair(c0, c1))
    }
    #[inline(always)]
    fn mul_add(self, b: Self, c: Self) -> Self {
        Pair(self.0.mul_add(b.0, c.0), self.1.mul_add(b.1, c.1))
    }
}

/// Four `f64` lanes in an AVX2 register, and the loads and stores of the batch kernel.
///
/// The operations are `#[inline(always)]` wrappers of the AVX, AVX2 and FMA intrinsics; they
/// are only used inside functions compiled with `#[target_feature(enable = "avx2,fma")]`,
/// which are only called after the CPU was seen to have both (`fk_batch`).
#[cfg(target_arch = "x86_64")]
pub(crate) mod avx2 {
    use super::Lanes;
    use crate::conventions::Real;
    use std::arch::x86_64::*;
    use std::ops::{Add, Mul, Neg, Sub};

    // SAFETY (every `unsafe` block of this module): the intrinsics need AVX, AVX2 and, for
    // the fused type, FMA; these functions are only reached from functions compiled with
    // those features enabled (`Chain::fk_batch_avx2`: AVX2 and FMA), which are only called
    // once `is_x86_feature_detected!` said yes to each; the loads and stores check the
    // lengths of their slices first.

    /// A type of four lanes in an AVX2 register; `$fused` says whether its multiply-adds
    /// are fused.
    macro_rules! four_lanes {
        ($(#[$doc:meta])* $name:ident, fused: $fused:literal) => {
            $(#[$doc])*
            #[derive(Clone, Copy)]
            pub(crate) struct $name(__m256d);

            impl Add for $name {
                type Output = Self;
                #[inline(always)]
                fn add(self, o: Self) -> Self {
                    unsafe { $name(_mm256_add_pd(self.0, o.0)) }
                }
            }
            impl Sub for $name {
                type Output = Self;
                #[inline(always)]
                fn sub(self, o: Self) -> Self {
                    unsafe { $name(_mm256_sub_pd(self.0, o.0)) }
                }
            }
            impl Mul for $name {
                type Output = Self;
                #[inline(always)]
                fn mul(self, o: Self) -> Self {
                    unsafe { $name(_mm256_mul_pd(self.0, o.0)) }
                }
            }
            impl Neg for $name {
                type Output = Self;
                /// The sign bit flipped, as `-x` does for an `f64`.
                #[inline(always)]
                fn neg(self) -> Self {
                    unsafe { $name(_mm256_xor_pd(self.0, _mm256_set1_pd(-0.0))) }
                }
            }

            impl Lanes for $name {
                #[inline(always)]
                fn splat(v: Real) -> Self {
                    unsafe { $name(_mm256_set1_pd(v)) }
                }
                #[inline(always)]
                fn mul_add(self, b: Self, c: Self) -> Self {
                    unsafe {
                        if $fused {
                            $name(_mm256_fmadd_pd(self.0, b.0, c.0))
                        } else {
                            $name(_mm256_add_pd(_mm256_mul_pd(self.0, b.0), c.0))
                        }
                    }
                }
                #[inline(always)]
                fn quadrant(t: Self, s: Self, c: Self) -> (Self, Self) {
                    let (s, c) = quadrant(t.0, s.0, c.0);
                    ($name(s), $name(c))
                }
            }
        };
    }

    four_lanes!(
        /// Four lanes, multiply-adds rounded apart, as [`Real`](crate::conventions::Real):
        /// for functions compiled with AVX2 (the parameter columns of `jacobian.rs`, which
        /// give the bits of `Chain::frames`).
        F64x4,
        fused: false
    );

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

    four_lanes!(
        /// Four lanes, multiply-adds fused (`vfmadd`), as [`super::Fused`]: for functions
        /// compiled with AVX2 and FMA.
        F64x4Fma,
        fused: true
    );

    /// The quadrant step of `sin_cos_kernel` on four lanes. blendv looks at the sign bit
    /// only, and a negation is a flip of the sign bit: the quadrant's bits are shifted there
    /// (the same bits as the scalar branches give).
    #[inline(always)]
    fn quadrant(t: __m256d, s: __m256d, c: __m256d) -> (__m256d, __m256d) {
        unsafe {
            let q = _mm256_castpd_si256(t);
            let odd = _mm256_castsi256_pd(_mm256_slli_epi64::<63>(q));
            let s1 = _mm256_blendv_pd(s, c, odd);
            let c1 = _mm256_blendv_pd(c, s, odd);
            let sign = _mm256_set1_pd(-0.0);
            let sin_flip = _mm256_and_pd(_mm256_castsi256_pd(_mm256_slli_epi64::<62>(q)), sign);
            let q1 = _mm256_add_epi64(q, _mm256_set1_epi64x(1));
            let cos_flip = _mm256_and_pd(_mm256_castsi256_pd(_mm256_slli_epi64::<62>(q1)), sign);
            (_mm256_xor_pd(s1, sin_flip), _mm256_xor_pd(c1, cos_flip))
        }
    }

    /// `true` if every lane of every vector has `|x| < limit` (NaN is not below anything).
    #[inline(always)]
    pub(crate) fn all_abs_below<const N: usize>(x: &[F64x4Fma; N], limit: Real) -> bool {
        unsafe {
            let lim = _mm256_set1_pd(limit);
            let sign = _mm256_set1_pd(-0.0);
            let mut ok = _mm256_castsi256_pd(_mm256_set1_epi64x(-1));
            for v in x {
                let below = _mm256_cmp_pd::<_CMP_LT_OQ>(_mm256_andnot_pd(sign, v.0), lim);
                ok = _mm256_and_pd(ok, below);
            }
            _mm256_movemask_pd(ok) == 0b1111
        }
    }

    /// The 4 x 4 transpose of four rows (row `l` = lane `l` of every output).
    #[inline(always)]
    fn transpose(r: [__m256d; 4]) -> [__m256d; 4] {
        unsafe {
            let t0 = _mm256_unpacklo_pd(r[0], r[1]);
            let t1 = _mm256_unpackhi_pd(r[0], r[1]);
            let t2 = _mm256_unpacklo_pd(r[2], r[3]);
            let t3 = _mm256_unpackhi_pd(r[2], r[3]);
            [
                _mm256_permute2f128_pd::<0x20>(t0, t2),
                _mm256_permute2f128_pd::<0x20>(t1, t3),
                _mm256_permute2f128_pd::<0x31>(t0, t2),
                _mm256_permute2f128_pd::<0x31>(t1, t3),
            ]
        }
    }

    /// Joint `k` of four poses stored one after another (`N` angles each, 4 <= N <= 8), one
    /// pose per lane: two 4 x 4 transposes, of joints `0..4` and of joints `N-4..N`. `None`
    /// unless `block` holds exactly `4 N` angles.
    #[inline(always)]
    pub(crate) fn load_joints<const N: usize>(block: &[Real]) -> Option<[F64x4Fma; N]> {
        if block.len() != 4 * N || !(4..=8).contains(&N) {
            return None;
        }
        let p = block.as_ptr();
        // SAFETY: every load reads four angles at `l N + o` with `l < 4` and
        // `o + 4 <= N`, inside the `4 N` angles of `block`
        let rows = |o: usize| unsafe { [0, 1, 2, 3].map(|l| _mm256_loadu_pd(p.add(l * N + o))) };
        let head = transpose(rows(0));
        let tail = transpose(rows(N - 4));
        Some(std::array::from_fn(|k| {
            F64x4Fma(if k < 4 { head[k] } else { tail[k + 4 - N] })
        }))
    }

    /// Store the points of four poses, `p[axis]` lane `l` to `out[l][axis]`: three
    /// shuffles of the 12 coordinates into three vector stores. Nothing is written unless
    /// `out` holds exactly four points.
    #[inline(always)]
    pub(crate) fn store_points(p: [F64x4Fma; 3], out: &mut [[Real; 3]]) {
        if out.len() != 4 {
            return;
        }
        unsafe {
            let [x, y, z] = p.map(|v| v.0);
            let a = _mm256_unpacklo_pd(x, y); // x0 y0 | x2 y2
            let b = _mm256_unpackhi_pd(x, y); // x1 y1 | x3 y3
            let c = _mm256_shuffle_pd::<0b0000>(z, b); // z0 x1 | z2 x3
            let e = _mm256_shuffle_pd::<0b1111>(b, z); // y1 z1 | y3 z3
            let o = out.as_mut_ptr().cast::<Real>();
            // SAFETY: `out` is four `[f64; 3]`, twelve contiguous `f64`
            _mm256_storeu_pd(o, _mm256_permute2f128_pd::<0x20>(a, c)); // x0 y0 z0 x1
            _mm256_storeu_pd(o.add(4), _mm256_permute2f128_pd::<0x30>(e, a)); // y1 z1 x2 y2
            _mm256_storeu_pd(o.add(8), _mm256_permute2f128_pd::<0x31>(c, e)); // z2 x3 y3 z3
        }
    }
}
