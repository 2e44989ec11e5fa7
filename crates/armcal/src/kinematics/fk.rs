//! Forward kinematics: the probe-ball centre from the joint angles of a 6- or 7-axis arm (the
//! paper's Eq. 3 with the link transform of Eq. 7), one pose at a time or in batches.
//!
//! [`Chain`] caches everything about a [`Machine`] that does not depend on the joint angles
//! (the constant factor `TransZ(d) TransY(b) TransX(a) RotX(alpha + dalpha)` of each link and the
//! base pose), so a pose costs six sine/cosine pairs and about a hundred flops. The point is
//! evaluated from the tip backwards (`v <- L_k v`), which needs no 4x4 products.
//!
//! ```
//! use armcal::kinematics::Chain;
//! use armcal::machine::{Link, Machine, Pose, Probe};
//! // a straight vertical arm: every alpha = 0, links 100 mm along Z
//! let link = Link::from_deg(0.0, 100.0, 0.0, 0.0, 0.0, 0.0, -180.0, 180.0);
//! let probe = Probe { tip_mm: [0.0, 0.0, 50.0], ball_diameter_mm: 6.0 };
//! let m = Machine::new("stick", Pose::IDENTITY, [link; 6], probe)?;
//! let p = Chain::new(&m).fk(&[0.0; 6]);
//! assert!((p[2] - 650.0).abs() < 1e-12);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use super::lanes::{sin_cos_kernel, sin_cos_kernel_n, Fused, Lanes, Scalar};
use crate::conventions::{Real, MAX_JOINTS};
use crate::machine::Machine;
use nalgebra::{Matrix3, Vector3};
use rayon::prelude::*;

/// The largest |angle| (rad, exclusive) the fast sine/cosine kernel takes; beyond it, and for
/// NaN, the standard library's reduction is used.
const KERNEL_LIMIT_RAD: Real = 1e5;

/// `(sin x, cos x)` to within about one ulp, several times faster than `f64::sin_cos` for the
/// angles that joints take: the kernel of [`sin_cos_kernel`]. Arguments beyond 1e5 rad, and
/// non-finite ones, fall back to the standard library. The tests compare it with
/// `f64::sin_cos` over a dense sweep.
#[inline]
pub(crate) fn sin_cos(x: Real) -> (Real, Real) {
    if x.is_nan() || x.abs() >= KERNEL_LIMIT_RAD {
        return x.sin_cos();
    }
    sin_cos_kernel(x)
}

/// The constant part of one link, in the kernel's number type (`f64`, or four lanes of it).
#[derive(Debug, Clone, Copy, Default)]
struct LinkConst<V = Real> {
    theta_offset_rad: V,
    /// (a, b, d): the translation TransZ(d) TransY(b) TransX(a) = (a, b, d).
    t: [V; 3],
    cos_beta: V,
    sin_beta: V,
    /// `-sin_beta`, so that the kernel's multiply-adds need no negation.
    neg_sin_beta: V,
}

impl LinkConst {
    /// Every constant in every lane.
    #[inline(always)]
    fn splat<V: Lanes>(&self) -> LinkConst<V> {
        LinkConst {
            theta_offset_rad: V::splat(self.theta_offset_rad),
            t: self.t.map(V::splat),
            cos_beta: V::splat(self.cos_beta),
            sin_beta: V::splat(self.sin_beta),
            neg_sin_beta: V::splat(self.neg_sin_beta),
        }
    }
}

/// Everything the kernel multiplies by, for `N` joints: built once per batch for the vector
/// lanes, so that the loop reads its constants from memory instead of broadcasting them.
#[derive(Clone, Copy)]
struct Consts<V, const N: usize> {
    links: [LinkConst<V>; N],
    tip: [V; 3],
    /// The base rotation, row-major.
    r: [[V; 3]; 3],
    t: [V; 3],
}

/// A machine prepared for fast forward kinematics.
///
/// The link constants live in a fixed array of [`MAX_JOINTS`] entries of which the first
/// `dof()` are used; every pose-dependent routine is generic over the joint count and
/// dispatched once per call, so the 6-axis loop is as tight as a hand-written one.
#[derive(Debug, Clone)]
pub struct Chain {
    n: usize,
    links: [LinkConst; MAX_JOINTS],
    tip: [Real; 3],
    base_r: Matrix3<Real>,
    base_t: Vector3<Real>,
}

/// Position and orientation of every frame of the chain for one pose, in the reference frame.
///
/// For an arm of N joints, `origin[k]`, `rot[k]` for k = 0..=N are frames 1..N+1 (index 0 is
/// frame 1 = the base frame placed by `T_base`, index N the probe frame); `rot_theta[k]` for
/// k = 0..N is frame k+1 turned by its joint (the frame in which `d, b, a` are applied) and
/// `tip` is the probe-ball centre. Entries beyond N are unused (zero).
#[derive(Debug, Clone)]
pub struct Frames {
    /// Number of joints N.
    pub n: usize,
    /// Origins of frames 1..N+1, mm.
    pub origin: [Vector3<Real>; MAX_JOINTS + 1],
    /// Rotations of frames 1..N+1.
    pub rot: [Matrix3<Real>; MAX_JOINTS + 1],
    /// Rotations of frames 1..N after their joint's `RotZ(theta + theta0)`.
    pub rot_theta: [Matrix3<Real>; MAX_JOINTS],
    /// The probe-ball centre, mm.
    pub tip: Vector3<Real>,
}

impl Frames {
    /// The probe frame's rotation (frame N+1).
    pub fn probe_rot(&self) -> &Matrix3<Real> {
        &self.rot[self.n]
    }
}

/// Coordinates returned for a joint vector of the wrong length: the library never panics on
/// data, and NaN cannot pass the finiteness checks downstream.
const BAD_LENGTH: [Real; 3] = [Real::NAN; 3];

/// Poses per vector of the batch kernel: the four `f64` lanes of an AVX2 register (the
/// kernel takes two vectors, eight poses, at a time, then a last four, then one by one).
pub const BATCH_LANES: usize = 4;

impl Chain {
    /// Prepare a machine.
    pub fn new(m: &Machine) -> Self {
        let mut links = [LinkConst::default(); MAX_JOINTS];
        for (c, l) in links.iter_mut().zip(m.links()) {
            let beta = l.alpha_rad + l.dalpha_rad;
            *c = LinkConst {
                theta_offset_rad: l.theta_offset_rad,
                t: [l.a_mm, l.b_mm, l.d_mm],
                cos_beta: beta.cos(),
                sin_beta: beta.sin(),
                neg_sin_beta: -beta.sin(),
            };
        }
        Chain {
            n: m.dof(),
            links,
            tip: m.probe().tip_mm,
            base_r: m.base().rotation(),
            base_t: Vector3::from(m.base().translation_mm),
        }
    }

    /// The number of joints.
    #[inline]
    pub fn dof(&self) -> usize {
        self.n
    }

    /// The base's place (mm, reference frame) and a distance (mm) the probe-ball centre is
    /// never farther from it, in any posture: each link moves the next frame by its
    /// translation `Rz(theta) (a, b, d)`, of length `sqrt(a^2 + b^2 + d^2)` whatever the
    /// angles, and the probe adds its own length (the triangle inequality). A target farther
    /// than this is out of reach; nearer, it may still be (this is no reach test).
    pub fn reach_bound_mm(&self) -> (Vector3<Real>, Real) {
        let links: Real = self.links[..self.n]
            .iter()
            .map(|l| Vector3::from(l.t).norm())
            .sum();
        (self.base_t, links + Vector3::from(self.tip).norm())
    }

    /// Probe-ball centre (mm, reference frame) for joint angles in radians.
    ///
    /// `joints_rad` must hold exactly `dof()` angles; any other length gives NaN coordinates
    /// (the file readers check lengths, so this only guards against misuse).
    ///
    /// On x86-64 CPUs with FMA (asked at each call: one cached flag) the kernel's
    /// multiply-adds are fused, as in [`Chain::fk_batch`]; see [`lanes`](super::lanes).
    #[inline]
    pub fn fk(&self, joints_rad: &[Real]) -> [Real; 3] {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("fma") {
            // SAFETY: `fk_fma` only needs FMA, which the CPU was just seen to have.
            return unsafe { self.fk_fma(joints_rad) };
        }
        self.fk_with::<Real>(joints_rad)
    }

    /// [`Chain::fk`] with fused multiply-adds.
    ///
    /// # Safety
    /// The CPU must support FMA.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "fma")]
    unsafe fn fk_fma(&self, joints_rad: &[Real]) -> [Real; 3] {
        self.fk_with::<Fused>(joints_rad)
    }

    #[inline(always)]
    fn fk_with<V: Scalar>(&self, joints_rad: &[Real]) -> [Real; 3] {
        match (self.n, joints_rad.len()) {
            (6, 6) => self.fk_n::<V, 6>(joints_rad),
            (7, 7) => self.fk_n::<V, 7>(joints_rad),
            _ => BAD_LENGTH,
        }
    }

    #[inline(always)]
    fn fk_n<V: Scalar, const N: usize>(&self, q: &[Real]) -> [Real; 3] {
        let Ok(q) = <&[Real; N]>::try_from(q) else {
            return BAD_LENGTH;
        };
        let mut x = [0.0; N];
        for k in 0..N {
            x[k] = q[k] + self.links[k].theta_offset_rad;
        }
        let (mut s, mut c) = ([V::splat(0.0); N], [V::splat(0.0); N]);
        if x.iter().all(|v| v.abs() < KERNEL_LIMIT_RAD) {
            let mut v = [V::splat(0.0); N];
            for k in 0..N {
                v[k] = V::splat(x[k]);
            }
            (s, c) = sin_cos_kernel_n(v);
        } else {
            // an angle the kernel does not take: each angle on its own
            for k in 0..N {
                let (sk, ck) = if x[k].abs() < KERNEL_LIMIT_RAD {
                    let ([sk], [ck]) = sin_cos_kernel_n([V::splat(x[k])]);
                    (sk, ck)
                } else {
                    let (sk, ck) = x[k].sin_cos();
                    (V::splat(sk), V::splat(ck))
                };
                (s[k], c[k]) = (sk, ck);
            }
        }
        point(&self.consts::<V, N>(), |j| (s[j], c[j])).map(V::real)
    }

    /// Probe-ball centre for joint angles in degrees.
    pub fn fk_deg(&self, joints_deg: &[Real]) -> [Real; 3] {
        let mut q = [0.0; MAX_JOINTS];
        let n = joints_deg.len().min(MAX_JOINTS);
        for (r, d) in q.iter_mut().zip(joints_deg) {
            *r = d.to_radians();
        }
        if joints_deg.len() > MAX_JOINTS {
            return BAD_LENGTH;
        }
        self.fk(&q[..n])
    }

    /// Forward kinematics of many poses (rad) on the calling thread.
    ///
    /// `joints_rad` holds the poses one after another, `dof()` angles each (row-major, as a
    /// numpy `(n, dof)` array); pose `i` goes to `out[i]`. Extra poses or outputs on either
    /// side are ignored (the shorter count wins); a trailing partial pose is ignored.
    ///
    /// On x86-64 CPUs with AVX2 and FMA (asked once per call), the poses are taken
    /// [`BATCH_LANES`] at a time, one per lane of the vector registers, two such blocks side
    /// by side so that their dependent chains overlap, through the kernel of [`Chain::fk`]
    /// written once over [`Lanes`](super::lanes); elsewhere one at a time. Both perform the
    /// same IEEE operations in the same order, so every pose gets the bits of a single `fk`
    /// call on the same CPU.
    pub fn fk_batch(&self, joints_rad: &[Real], out: &mut [[Real; 3]]) {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
        {
            // SAFETY: `fk_batch_avx2` only needs AVX2 and FMA, which the CPU was just seen to
            // have.
            unsafe { self.fk_batch_avx2(joints_rad, out) };
            return;
        }
        self.fk_batch_portable(joints_rad, out);
    }

    /// [`Chain::fk_batch`] one pose at a time, whatever the CPU: the reference that the
    /// vector kernel is tested and benchmarked against.
    pub fn fk_batch_portable(&self, joints_rad: &[Real], out: &mut [[Real; 3]]) {
        let n = self.n.max(1);
        for (q, o) in joints_rad.chunks_exact(n).zip(out.iter_mut()) {
            *o = self.fk(q);
        }
    }

    /// The batch on AVX2 with FMA.
    ///
    /// # Safety
    /// The CPU must support AVX2 and FMA.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn fk_batch_avx2(&self, joints_rad: &[Real], out: &mut [[Real; 3]]) {
        match self.n {
            6 => self.fk_batch_avx2_n::<6>(joints_rad, out),
            7 => self.fk_batch_avx2_n::<7>(joints_rad, out),
            _ => out.iter_mut().for_each(|o| *o = BAD_LENGTH),
        }
    }

    #[cfg(target_arch = "x86_64")]
    #[inline(always)]
    fn fk_batch_avx2_n<const N: usize>(&self, joints_rad: &[Real], out: &mut [[Real; 3]]) {
        use super::lanes::avx2::{self, F64x4Fma};
        use super::lanes::Pair;
        const L: usize = BATCH_LANES;
        let n = (joints_rad.len() / N).min(out.len());
        let (qs, outs) = (&joints_rad[..n * N], &mut out[..n]);
        let k4 = self.consts::<F64x4Fma, N>();
        let k8 = self.consts::<Pair<F64x4Fma>, N>();
        // two blocks side by side (eight poses), then a last block of four, then one by one
        let mut chunks_q = qs.chunks_exact(2 * L * N);
        let mut chunks_o = outs.chunks_exact_mut(2 * L);
        for (cq, co) in (&mut chunks_q).zip(&mut chunks_o) {
            let (q0, q1) = cq.split_at(L * N);
            let (o0, o1) = co.split_at_mut(L);
            match (avx2_angles(&k4, q0), avx2_angles(&k4, q1)) {
                (Some(x0), Some(x1)) => {
                    let mut x = [Pair(x0[0], x1[0]); N];
                    for j in 0..N {
                        x[j] = Pair(x0[j], x1[j]);
                    }
                    let (s, c) = sin_cos_kernel_n(x);
                    let [px, py, pz] = point(&k8, |j| (s[j], c[j]));
                    avx2::store_points([px.0, py.0, pz.0], o0);
                    avx2::store_points([px.1, py.1, pz.1], o1);
                }
                _ => {
                    self.avx2_block(&k4, q0, o0);
                    self.avx2_block(&k4, q1, o1);
                }
            }
        }
        let mut rest_q = chunks_q.remainder().chunks_exact(L * N);
        let mut rest_o = chunks_o.into_remainder().chunks_exact_mut(L);
        for (cq, co) in (&mut rest_q).zip(&mut rest_o) {
            self.avx2_block(&k4, cq, co);
        }
        self.one_by_one::<N>(rest_q.remainder(), rest_o.into_remainder());
    }

    /// Four poses on AVX2, or one by one if an angle is out of the kernel's range.
    #[cfg(target_arch = "x86_64")]
    #[inline(always)]
    fn avx2_block<const N: usize>(
        &self,
        k: &Consts<super::lanes::avx2::F64x4Fma, N>,
        cq: &[Real],
        co: &mut [[Real; 3]],
    ) {
        match avx2_angles(k, cq) {
            Some(x) => {
                let (s, c) = sin_cos_kernel_n(x);
                super::lanes::avx2::store_points(point(k, |j| (s[j], c[j])), co);
            }
            None => self.one_by_one::<N>(cq, co),
        }
    }

    /// `fk` of each pose.
    #[inline(always)]
    fn one_by_one<const N: usize>(&self, cq: &[Real], co: &mut [[Real; 3]]) {
        for (q, o) in cq.chunks_exact(N).zip(co.iter_mut()) {
            *o = self.fk_n::<Fused, N>(q);
        }
    }

    /// The constants of the first `N` links, the tip and the base, in `V`.
    #[inline(always)]
    fn consts<V: Lanes, const N: usize>(&self) -> Consts<V, N> {
        let r = &self.base_r;
        Consts {
            links: std::array::from_fn(|j| self.links[j].splat()),
            tip: self.tip.map(V::splat),
            r: std::array::from_fn(|i| std::array::from_fn(|j| V::splat(r[(i, j)]))),
            t: [self.base_t.x, self.base_t.y, self.base_t.z].map(V::splat),
        }
    }

    /// Forward kinematics of many poses (the layout of [`Chain::fk_batch`]), spread over the
    /// rayon thread pool.
    pub fn fk_batch_par(&self, joints_rad: &[Real]) -> Vec<[Real; 3]> {
        const CHUNK: usize = 4096;
        let n = self.n.max(1);
        let mut out = vec![[0.0; 3]; joints_rad.len() / n];
        out.par_chunks_mut(CHUNK)
            .zip(joints_rad.par_chunks(CHUNK * n))
            .for_each(|(o, q)| self.fk_batch(q, o));
        out
    }

    /// Every frame of the chain for one pose (rad): what the Jacobians are built from.
    /// Angles beyond `dof()` are ignored; missing ones count as zero.
    pub fn frames(&self, joints_rad: &[Real]) -> Frames {
        // entries beyond the machine's joints stay zero (documented as unused)
        let mut origin = [Vector3::zeros(); MAX_JOINTS + 1];
        let mut rot = [Matrix3::zeros(); MAX_JOINTS + 1];
        let mut rot_theta = [Matrix3::zeros(); MAX_JOINTS];
        origin[0] = self.base_t;
        rot[0] = self.base_r;
        for k in 0..self.n {
            let l = &self.links[k];
            let q = joints_rad.get(k).copied().unwrap_or(0.0);
            let (s, c) = sin_cos(q + l.theta_offset_rad);
            // R RotZ(theta) and then RotX(beta), column by column: 12 products of a column
            // by a scalar instead of two 3x3 matrix products
            let (x, y, z) = (rot[k].column(0), rot[k].column(1), rot[k].column(2));
            let xt = x * c + y * s;
            let yt = y * c - x * s;
            let rt = Matrix3::from_columns(&[xt, yt, z.into_owned()]);
            rot_theta[k] = rt;
            origin[k + 1] = origin[k] + xt * l.t[0] + yt * l.t[1] + z * l.t[2];
            let (cb, sb) = (l.cos_beta, l.sin_beta);
            rot[k + 1] = Matrix3::from_columns(&[xt, yt * cb + z * sb, z * cb - yt * sb]);
        }
        let tip = origin[self.n] + rot[self.n] * Vector3::from(self.tip);
        Frames {
            n: self.n,
            origin,
            rot,
            rot_theta,
            tip,
        }
    }
}

/// Joint j of four poses stored one after another, one pose per lane, with its offset;
/// `None` if the block is short or an angle is out of the kernel's range.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
fn avx2_angles<const N: usize>(
    k: &Consts<super::lanes::avx2::F64x4Fma, N>,
    cq: &[Real],
) -> Option<[super::lanes::avx2::F64x4Fma; N]> {
    use super::lanes::avx2;
    let mut x = avx2::load_joints::<N>(cq)?;
    for (xj, l) in x.iter_mut().zip(&k.links) {
        *xj = *xj + l.theta_offset_rad;
    }
    avx2::all_abs_below(&x, KERNEL_LIMIT_RAD).then_some(x)
}

/// The chain for one pose (or one per lane), given the sine and cosine of each joint's
/// `theta + theta0` by `sin_cos(j)`, asked once per joint from the last to the first: the
/// point is carried from the tip backwards (`v <- L_k v`), then placed by the base pose.
#[inline(always)]
fn point<V: Lanes, const N: usize>(
    k: &Consts<V, N>,
    mut sin_cos: impl FnMut(usize) -> (V, V),
) -> [V; 3] {
    let [mut x, mut y, mut z] = k.tip;
    for j in (0..N).rev() {
        let l = &k.links[j];
        let (s, c) = sin_cos(j);
        // RotX(beta), then + (a, b, d), then RotZ(theta)
        let y2 = l.cos_beta.mul_add(y, l.neg_sin_beta.mul_add(z, l.t[1]));
        let z2 = l.sin_beta.mul_add(y, l.cos_beta.mul_add(z, l.t[2]));
        let x2 = x + l.t[0];
        x = c.mul_sub(x2, s * y2);
        y = s.mul_add(x2, c * y2);
        z = z2;
    }
    let (r, t) = (&k.r, &k.t);
    let row = |i: usize| r[i][0].mul_add(x, r[i][1].mul_add(y, r[i][2].mul_add(z, t[i])));
    [row(0), row(1), row(2)]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::machine::{Link, Pose, Probe};
    use crate::test_machines::{arm7_like, romer_like};

    /// No posture of a spread over the joints puts the probe beyond the reach bound, and on
    /// the ROMER-like and the 7-axis arms the farthest sampled tip comes within 25 % of it (a
    /// bound, but not a loose one).
    #[test]
    fn the_reach_bound_holds_and_is_near() {
        for m in [romer_like(), arm7_like()] {
            reach_bound_on(&m);
        }
    }

    fn reach_bound_on(m: &Machine) {
        let c = Chain::new(m);
        let (base, bound_mm) = c.reach_bound_mm();
        let mut farthest_mm: Real = 0.0;
        for i in 0..20_000 {
            let q: Vec<Real> = (0..m.dof())
                .map(|k| {
                    let f = ((i * 7919 + k * 104_729) % 10_007) as Real / 10_007.0;
                    (2.0 * f - 1.0) * std::f64::consts::PI
                })
                .collect();
            let d = (Vector3::from(c.fk(&q)) - base).norm();
            assert!(
                d <= bound_mm,
                "{d} mm beyond the bound {bound_mm} mm at {q:?}"
            );
            farthest_mm = farthest_mm.max(d);
        }
        assert!(
            farthest_mm >= 0.75 * bound_mm,
            "{farthest_mm} of {bound_mm} mm"
        );
    }

    /// Reference FK: the literal product of 4x4 homogeneous matrices of the paper's Eq. 7.
    fn fk_reference(m: &Machine, q: &[Real]) -> Vector3<Real> {
        use nalgebra::Matrix4;
        let rz = |t: Real| {
            let (s, c) = t.sin_cos();
            Matrix4::new(c, -s, 0., 0., s, c, 0., 0., 0., 0., 1., 0., 0., 0., 0., 1.)
        };
        let rx = |t: Real| {
            let (s, c) = t.sin_cos();
            Matrix4::new(1., 0., 0., 0., 0., c, -s, 0., 0., s, c, 0., 0., 0., 0., 1.)
        };
        let tr = |x: Real, y: Real, z: Real| {
            Matrix4::new(1., 0., 0., x, 0., 1., 0., y, 0., 0., 1., z, 0., 0., 0., 1.)
        };
        let b = m.base();
        let r = b.rotation();
        let mut t = Matrix4::identity();
        t.fixed_view_mut::<3, 3>(0, 0).copy_from(&r);
        t[(0, 3)] = b.translation_mm[0];
        t[(1, 3)] = b.translation_mm[1];
        t[(2, 3)] = b.translation_mm[2];
        for (l, th) in m.links().iter().zip(q) {
            t = t
                * rz(th + l.theta_offset_rad)
                * tr(0., 0., l.d_mm)
                * tr(0., l.b_mm, 0.)
                * tr(l.a_mm, 0., 0.)
                * rx(l.alpha_rad + l.dalpha_rad);
        }
        let p = m.probe().tip_mm;
        let v = t * nalgebra::Vector4::new(p[0], p[1], p[2], 1.0);
        Vector3::new(v.x, v.y, v.z)
    }

    #[test]
    fn fast_fk_matches_matrix_product() {
        let m = romer_like()
            .with_dalpha_rad(&[1e-3, -2e-3, 3e-4, 5e-4, -7e-4, 9e-4])
            .unwrap()
            .with_base(Pose::from_deg([100.0, -20.0, 5.0], [3.0, -40.0, 170.0]))
            .unwrap();
        let c = Chain::new(&m);
        let poses = [
            [0.0; 6],
            [0.3, -1.0, 2.0, 0.5, -2.5, 1.0],
            [3.0, 1.2, -0.4, -1.1, 0.9, -2.0],
        ];
        for q in &poses {
            let a = Vector3::from(c.fk(q));
            let b = fk_reference(&m, q);
            let f = c.frames(q).tip;
            // both sides are a dozen double-precision products of lengths ~1e3 mm: 1e-9 mm
            // is ~1e-12 relative, a few hundred ulps.
            assert!((a - b).norm() < 1e-9, "{a} vs {b}");
            assert!((f - b).norm() < 1e-9);
        }
    }

    /// A 7-axis arm (issue 7): the fast FK, the batch and the frames agree with the literal
    /// matrix product, and a joint vector of the wrong length gives NaN, never a panic.
    #[test]
    fn seven_axes_match_matrix_product() {
        let m = arm7_like()
            .with_dalpha_rad(&[1e-3, -2e-3, 3e-4, 5e-4, -7e-4, 9e-4, 2e-4])
            .unwrap()
            .with_base(Pose::from_deg([10.0, -20.0, 5.0], [3.0, -40.0, 170.0]))
            .unwrap();
        let c = Chain::new(&m);
        assert_eq!(c.dof(), 7);
        let qs: Vec<[Real; 7]> = (0..9)
            .map(|i| {
                let t = i as Real * 0.37;
                [t, -t, 0.5 * t, t.sin(), t.cos(), 0.1, -t]
            })
            .collect();
        let mut out = vec![[0.0; 3]; qs.len()];
        c.fk_batch(qs.as_flattened(), &mut out);
        for (q, o) in qs.iter().zip(&out) {
            let b = fk_reference(&m, q);
            // the same budget as the 6-axis test: a dozen products of ~1e3 mm lengths
            assert!((Vector3::from(c.fk(q)) - b).norm() < 1e-9);
            assert!((c.frames(q).tip - b).norm() < 1e-9);
            assert_eq!(*o, c.fk(q));
        }
        assert!(c.fk(&[0.0; 6]).iter().all(|v| v.is_nan()));
        assert!(Chain::new(&romer_like()).fk(&[0.0; 7])[0].is_nan());
    }

    /// Pins the convention of dalpha_6 (issue #2): a small dalpha_6 moves the tip by
    /// dalpha_6 times the part of p perpendicular to X7, in the direction X7 x p.
    #[test]
    fn conventions_pin() {
        let m = romer_like();
        let q = [0.4, -0.7, 1.1, 0.3, -0.9, 0.6];
        let eps = 1e-7;
        let mut d = [0.0; 6];
        d[5] = eps;
        let m2 = m.with_dalpha_rad(&d).unwrap();
        let f = Chain::new(&m).frames(&q);
        let moved = Vector3::from(Chain::new(&m2).fk(&q)) - f.tip;
        let x7 = f.rot[6].column(0).into_owned();
        let p_ref = f.rot[6] * Vector3::from(m.probe().tip_mm);
        let perp = p_ref - x7 * x7.dot(&p_ref);
        let expected = x7.cross(&p_ref) * eps;
        // first-order: the second-order term is eps^2 |p| / 2 ~ 1e-12 mm
        assert!((moved - expected).norm() < 1e-10, "{moved} vs {expected}");
        assert!((moved.norm() - eps * perp.norm()).abs() < 1e-10);
        // and with alpha_6 = -90 deg, a positive dalpha_6 turns Z7 from Y6 towards Z6
        let z7 = f.rot[6].column(2).into_owned();
        let f2 = Chain::new(&m2).frames(&q);
        let dz7 = f2.rot[6].column(2) - z7;
        let z6 = f.rot_theta[5].column(2).into_owned();
        assert!(dz7.dot(&z6) > 0.9 * eps);
    }

    /// The sign of every dalpha_k (k = 1..6): with alpha_k = -90 deg, a small positive dalpha_k
    /// turns Z_(k+1) from Y_k' towards Z_k by dalpha_k, about X_(k+1) (docs/conventions.md).
    #[test]
    fn every_dalpha_turns_the_next_axis_towards_z_k() {
        let m = romer_like();
        let q = [0.4, -0.7, 1.1, 0.3, -0.9, 0.6];
        let eps = 1e-7;
        let f0 = Chain::new(&m).frames(&q);
        for k in 0..6 {
            assert!((m.links()[k].alpha_rad + std::f64::consts::FRAC_PI_2).abs() < 1e-15);
            let mut d = [0.0; 6];
            d[k] = eps;
            let f1 = Chain::new(&m.with_dalpha_rad(&d).unwrap()).frames(&q);
            let dz = f1.rot[k + 1].column(2) - f0.rot[k + 1].column(2);
            let z_k = f0.rot_theta[k].column(2);
            let y_k = f0.rot_theta[k].column(1);
            // Z_(k+1) = Y_k' before the tilt, and it moves along Z_k by eps (first order)
            assert!(
                (f0.rot[k + 1].column(2) - y_k).norm() < 1e-12,
                "k = {}",
                k + 1
            );
            assert!(
                (dz.dot(&z_k) - eps).abs() < 1e-12,
                "k = {}: {}",
                k + 1,
                dz.dot(&z_k)
            );
            // X_(k+1), the tilt axis, does not move
            assert!((f1.rot[k + 1].column(0) - f0.rot[k + 1].column(0)).norm() < 1e-15);
        }
    }

    #[test]
    fn joint_turns_about_its_axis() {
        // turning joint k by 180 deg maps the tip to its mirror through the axis of joint k
        let m = romer_like();
        let c = Chain::new(&m);
        let q = [0.2, 0.5, -0.3, 0.8, 0.1, -0.4];
        for k in 0..6 {
            let f = c.frames(&q);
            let mut q2 = q;
            q2[k] += std::f64::consts::PI;
            let p2 = Vector3::from(c.fk(&q2));
            let z = f.rot[k].column(2).into_owned();
            let o = f.origin[k];
            let r = f.tip - o;
            let mirrored = o + z * (2.0 * z.dot(&r)) - r;
            assert!((p2 - mirrored).norm() < 1e-9);
        }
    }

    #[test]
    fn fast_sin_cos_agrees_with_std() {
        // values are <= 1, so 2.3e-16 is about two ulps of 1.0
        let mut worst: Real = 0.0;
        let n = 2_000_000;
        for i in 0..=n {
            let x = -40.0 + 80.0 * i as Real / n as Real;
            let (s, c) = sin_cos(x);
            let (s0, c0) = x.sin_cos();
            worst = worst.max((s - s0).abs()).max((c - c0).abs());
        }
        assert!(worst < 2.3e-16, "worst {worst:e}");
        // the fused kernel (fk and fk_batch on a CPU with FMA), to the same bound; fewer
        // points, as `f64::mul_add` is a library call in this test build
        let mut worst_fused: Real = 0.0;
        let n = 200_000;
        for i in 0..=n {
            let x = -40.0 + 80.0 * i as Real / n as Real;
            let ([s], [c]) = sin_cos_kernel_n([Fused(x)]);
            let (s0, c0) = x.sin_cos();
            worst_fused = worst_fused.max((s.0 - s0).abs()).max((c.0 - c0).abs());
        }
        assert!(worst_fused < 2.3e-16, "worst fused {worst_fused:e}");
        for x in [0.0, -0.0, 1e-300, 1e6, -3e7, Real::NAN, Real::INFINITY] {
            let (s, c) = sin_cos(x);
            let (s0, c0) = x.sin_cos();
            assert!((s - s0).abs() < 2.3e-16 || (s.is_nan() && s0.is_nan()));
            assert!((c - c0).abs() < 2.3e-16 || (c.is_nan() && c0.is_nan()));
        }
    }

    #[test]
    fn batch_equals_single() {
        let m = romer_like();
        let c = Chain::new(&m);
        let qs: Vec<[Real; 6]> = (0..50)
            .map(|i| {
                let t = i as Real * 0.1;
                [t, -t, 0.5 * t, t.sin(), t.cos(), 0.1]
            })
            .collect();
        let mut out = vec![[0.0; 3]; qs.len()];
        c.fk_batch(qs.as_flattened(), &mut out);
        let par = c.fk_batch_par(qs.as_flattened());
        for ((q, a), b) in qs.iter().zip(&out).zip(&par) {
            assert_eq!(*a, c.fk(q));
            assert_eq!(a, b);
        }
    }

    /// Issue 10: the vectorised batch (dispatched and baseline builds) gives every pose the
    /// bits of a single `fk` call, for 6 and 7 axes, for counts that leave a partial block,
    /// and for blocks that hold an angle the fast reduction does not take (NaN, 1e6 rad),
    /// which fall back to one pose at a time without disturbing their neighbours.
    #[test]
    fn vector_batch_is_bit_identical_to_single_poses() {
        for m in [romer_like(), arm7_like()] {
            let c = Chain::new(&m);
            let dof = c.dof();
            for n in [0, 1, 7, 8, 9, 16, 61] {
                let mut q: Vec<Real> = (0..n * dof)
                    .map(|i| ((i as Real) * 0.731).sin() * 3.5 + 0.01 * i as Real)
                    .collect();
                if n > 10 {
                    q[3 * dof + 2] = Real::NAN;
                    q[9 * dof + 1] = 1e6;
                }
                let mut fast = vec![[0.0; 3]; n];
                let mut base = vec![[0.0; 3]; n];
                c.fk_batch(&q, &mut fast);
                c.fk_batch_portable(&q, &mut base);
                for (i, (a, b)) in fast.iter().zip(&base).enumerate() {
                    let one = c.fk(&q[i * dof..(i + 1) * dof]);
                    let bits = |p: &[Real; 3]| p.map(Real::to_bits);
                    assert_eq!(bits(a), bits(&one), "dof {dof}, n {n}, pose {i}");
                    assert_eq!(bits(b), bits(&one), "dof {dof}, n {n}, pose {i} (baseline)");
                }
            }
        }
    }

    /// Issue 10: the kernel with its multiply-adds fused (what `fk` and `fk_batch` use on a
    /// CPU with FMA) and rounded apart (every other CPU) agree to rounding: below 1e-12 mm
    /// (about 20 ulp of a 2 m coordinate; seven links of a few products each round a few
    /// times), and both agree with the literal matrix product of the paper's Eq. 7 to 1e-9 mm
    /// as the other tests require.
    #[test]
    fn fused_and_unfused_kernels_agree_to_rounding() {
        const ROUNDING_MM: Real = 1e-12;
        for m in [romer_like(), arm7_like()] {
            let c = Chain::new(&m);
            let dof = c.dof();
            let mut worst: Real = 0.0;
            for i in 0..2000 {
                let q: Vec<Real> = (0..dof)
                    .map(|k| ((i * dof + k) as Real * 0.618).sin() * 3.1)
                    .collect();
                let plain = c.fk_with::<Real>(&q);
                let fused = c.fk_with::<Fused>(&q);
                let reference = fk_reference(&m, &q);
                for a in 0..3 {
                    worst = worst.max((plain[a] - fused[a]).abs());
                    assert!(
                        (plain[a] - reference[a]).abs() < 1e-9,
                        "dof {dof}, pose {i}"
                    );
                    assert!(
                        (fused[a] - reference[a]).abs() < 1e-9,
                        "dof {dof}, pose {i}"
                    );
                }
            }
            assert!(worst < ROUNDING_MM, "dof {dof}: {worst:e} mm");
            // the two really are different arithmetic (else this test would prove nothing)
            assert!(
                worst > 0.0,
                "dof {dof}: fused and unfused gave the same bits everywhere"
            );
        }
    }

    #[test]
    fn simple_planar_closed_form() {
        // two 100 mm links along Y, all twists zero: a planar arm in the XY plane.
        let mut links = [Link::from_deg(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -180.0, 180.0); 6];
        links[0].b_mm = 100.0;
        links[1].b_mm = 100.0;
        let m = Machine::new(
            "planar",
            Pose::IDENTITY,
            links,
            Probe {
                tip_mm: [0.0; 3],
                ball_diameter_mm: 0.0,
            },
        )
        .unwrap();
        let (t1, t2) = (0.3_f64, 0.5_f64);
        let p = Chain::new(&m).fk(&[t1, t2, 0.0, 0.0, 0.0, 0.0]);
        // Y rotated by theta: (-sin, cos)
        let ex = -100.0 * t1.sin() - 100.0 * (t1 + t2).sin();
        let ey = 100.0 * t1.cos() + 100.0 * (t1 + t2).cos();
        assert!((p[0] - ex).abs() < 1e-12 && (p[1] - ey).abs() < 1e-12 && p[2].abs() < 1e-12);
    }
}
