//! Analytic Jacobians of the probe-ball centre: with respect to the six joint angles and with
//! respect to every model parameter ([`Param`]).
//!
//! Every column is a screw or a translation read off the chain's frames ([`Chain::frames`]):
//! a joint or zero offset turns about `Z_k` through `o_k`; `d, b, a` translate along
//! `Z_k, Y_k', X_k'`; `alpha, dalpha` turn about `X_(k+1)` through `o_(k+1)`. Units: mm per rad
//! for angles, mm per mm for lengths. Checked against central finite differences in the tests.

use super::fk::{sin_cos, Chain};
use super::lanes::Lanes;
use crate::conventions::{Real, MAX_JOINTS};
use crate::machine::Machine;
use nalgebra::{Matrix3, OMatrix, Vector3, U3};

/// The kind of a per-link parameter.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum LinkParam {
    /// Zero offset `theta0`, rad.
    ThetaOffset,
    /// `d`, mm.
    D,
    /// `b`, mm.
    B,
    /// `a`, mm.
    A,
    /// Nominal twist `alpha`, rad.
    Alpha,
    /// Perpendicularity error `dalpha`, rad (same column as `Alpha`).
    DAlpha,
}

impl LinkParam {
    /// All six kinds, in storage order.
    pub const ALL: [LinkParam; 6] = [
        LinkParam::ThetaOffset,
        LinkParam::D,
        LinkParam::B,
        LinkParam::A,
        LinkParam::Alpha,
        LinkParam::DAlpha,
    ];
    fn key(self) -> &'static str {
        match self {
            LinkParam::ThetaOffset => "theta_offset",
            LinkParam::D => "d",
            LinkParam::B => "b",
            LinkParam::A => "a",
            LinkParam::Alpha => "alpha",
            LinkParam::DAlpha => "dalpha",
        }
    }
}

/// One model parameter. Angles are rad, lengths mm.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Param {
    /// A parameter of link `k` (0-based index, joint k+1).
    Link(usize, LinkParam),
    /// Component `i` (0..3) of the probe tip in frame 7, mm.
    Tip(usize),
    /// Component `i` (0..3) of the base translation, mm.
    BaseTranslation(usize),
    /// Base rotation angle `i` (0 = rx, 1 = ry, 2 = rz), rad.
    BaseRotation(usize),
}

impl Param {
    /// Number of distinct parameters of an arm with `dof` joints.
    pub fn count(dof: usize) -> usize {
        6 * dof + 3 + 6
    }

    /// Every parameter of an arm with `dof` joints, in a fixed order (links 1..N x
    /// [`LinkParam::ALL`], tip, base).
    pub fn all(dof: usize) -> Vec<Param> {
        let mut v = Vec::with_capacity(Self::count(dof));
        for k in 0..dof {
            for p in LinkParam::ALL {
                v.push(Param::Link(k, p));
            }
        }
        v.extend((0..3).map(Param::Tip));
        v.extend((0..3).map(Param::BaseTranslation));
        v.extend((0..3).map(Param::BaseRotation));
        v
    }

    /// The parameter of an arm with `dof` joints named `name` as [`Param::name`] writes it,
    /// with or without its unit (`b_4`, `b_4_mm`, `dalpha_2`, `tip_x`, `base_tz`).
    pub fn from_name(name: &str, dof: usize) -> Option<Param> {
        Param::all(dof).into_iter().find(|q| {
            let n = q.name();
            let bare = n
                .strip_suffix("_mm")
                .or_else(|| n.strip_suffix("_rad"))
                .unwrap_or(&n);
            bare == name || n == name
        })
    }

    /// A readable name with its unit, e.g. `dalpha_3_rad`, `b_2_mm`, `base_rz_rad`.
    pub fn name(&self) -> String {
        match *self {
            Param::Link(k, p) => {
                let unit = match p {
                    LinkParam::D | LinkParam::B | LinkParam::A => "mm",
                    _ => "rad",
                };
                format!("{}_{}_{unit}", p.key(), k + 1)
            }
            Param::Tip(i) => format!("tip_{}_mm", ["x", "y", "z"][i.min(2)]),
            Param::BaseTranslation(i) => format!("base_t{}_mm", ["x", "y", "z"][i.min(2)]),
            Param::BaseRotation(i) => format!("base_r{}_rad", ["x", "y", "z"][i.min(2)]),
        }
    }

    /// Whether this is a parameter of a link (rather than the probe or the base).
    pub fn is_link(&self) -> bool {
        matches!(self, Param::Link(..))
    }

    /// Whether this is an angle (rad) rather than a length (mm).
    pub fn is_angle(&self) -> bool {
        matches!(
            self,
            Param::BaseRotation(_)
                | Param::Link(
                    _,
                    LinkParam::ThetaOffset | LinkParam::Alpha | LinkParam::DAlpha
                )
        )
    }
}

/// Read one parameter of a machine (rad or mm); a link index beyond the machine reads the
/// last link.
pub fn param_value(m: &Machine, p: Param) -> Real {
    match p {
        Param::Link(k, lp) => {
            let l = &m.links()[k.min(m.dof() - 1)];
            match lp {
                LinkParam::ThetaOffset => l.theta_offset_rad,
                LinkParam::D => l.d_mm,
                LinkParam::B => l.b_mm,
                LinkParam::A => l.a_mm,
                LinkParam::Alpha => l.alpha_rad,
                LinkParam::DAlpha => l.dalpha_rad,
            }
        }
        Param::Tip(i) => m.probe().tip_mm[i.min(2)],
        Param::BaseTranslation(i) => m.base().translation_mm[i.min(2)],
        Param::BaseRotation(i) => m.base().rotation_rad[i.min(2)],
    }
}

/// A copy of `m` with parameter `p` set to `value` (rad or mm).
pub fn with_param(
    m: &Machine,
    p: Param,
    value: Real,
) -> Result<Machine, crate::machine::MachineError> {
    match p {
        Param::BaseTranslation(i) => {
            let mut b = *m.base();
            b.translation_mm[i.min(2)] = value;
            m.with_base(b)
        }
        Param::BaseRotation(i) => {
            let mut b = *m.base();
            b.rotation_rad[i.min(2)] = value;
            m.with_base(b)
        }
        Param::Tip(i) => m.modified(|_, probe| probe.tip_mm[i.min(2)] = value),
        Param::Link(k, lp) => m.modified(|links, _| {
            let last = links.len() - 1;
            let l = &mut links[k.min(last)];
            match lp {
                LinkParam::ThetaOffset => l.theta_offset_rad = value,
                LinkParam::D => l.d_mm = value,
                LinkParam::B => l.b_mm = value,
                LinkParam::A => l.a_mm = value,
                LinkParam::Alpha => l.alpha_rad = value,
                LinkParam::DAlpha => l.dalpha_rad = value,
            }
        }),
    }
}

impl Chain {
    /// Jacobian of the tip (mm, reference frame) with respect to the joint angles (rad):
    /// column k is `Z_k x (P - o_k)`, one column per joint.
    pub fn joint_jacobian(&self, joints_rad: &[Real]) -> (Vector3<Real>, JointJacobian) {
        let f = self.frames(joints_rad);
        let mut j = JointJacobian::zeros(self.dof());
        for k in 0..self.dof() {
            let z = f.rot[k].column(2).into_owned();
            j.set_column(k, &z.cross(&(f.tip - f.origin[k])));
        }
        (f.tip, j)
    }
}

/// The 3 x N Jacobian of the tip with respect to the joint angles, mm/rad.
pub type JointJacobian = OMatrix<Real, U3, nalgebra::Dyn>;

/// Derivatives of the tip with respect to a list of parameters, for one pose.
///
/// Returns the tip (mm) and one column per parameter (mm/rad or mm/mm), in the order given.
pub fn param_jacobian(
    m: &Machine,
    chain: &Chain,
    joints_rad: &[Real],
    params: &[Param],
) -> (Vector3<Real>, Vec<Vector3<Real>>) {
    let f = chain.frames(joints_rad);
    let cols = params.iter().map(|p| param_column(m, &f, *p)).collect();
    (f.tip, cols)
}

/// The derivative of the tip with respect to one parameter, from the frames of a pose.
pub fn param_column(m: &Machine, f: &super::Frames, p: Param) -> Vector3<Real> {
    match p {
        Param::Link(k, lp) => {
            let k = k.min(f.n - 1);
            let rt: &Matrix3<Real> = &f.rot_theta[k];
            match lp {
                LinkParam::ThetaOffset => {
                    let z = f.rot[k].column(2).into_owned();
                    z.cross(&(f.tip - f.origin[k]))
                }
                LinkParam::D => rt.column(2).into_owned(),
                LinkParam::B => rt.column(1).into_owned(),
                LinkParam::A => rt.column(0).into_owned(),
                LinkParam::Alpha | LinkParam::DAlpha => {
                    let x = rt.column(0).into_owned();
                    x.cross(&(f.tip - f.origin[k + 1]))
                }
            }
        }
        Param::Tip(i) => f.probe_rot().column(i.min(2)).into_owned(),
        Param::BaseTranslation(i) => {
            let mut e = Vector3::zeros();
            e[i.min(2)] = 1.0;
            e
        }
        Param::BaseRotation(i) => {
            // R = Rz Ry Rx: d/drx -> axis Rz Ry ex, d/dry -> Rz ey, d/drz -> ez
            let [_, ry, rz] = m.base().rotation_rad;
            let rot_z = nalgebra::Rotation3::from_axis_angle(&Vector3::z_axis(), rz);
            let rot_y = nalgebra::Rotation3::from_axis_angle(&Vector3::y_axis(), ry);
            let axis = match i {
                0 => rot_z * rot_y * Vector3::x(),
                1 => rot_z * Vector3::y(),
                _ => Vector3::z(),
            };
            axis.cross(&(f.tip - Vector3::from(m.base().translation_mm)))
        }
    }
}

/// One parameter's columns of four poses ([`ParamColumns::eval4`]): per axis (x, y, z) the
/// four poses' values, pose `l` in lane `l`.
pub(crate) type Columns4 = [[Real; 4]; 3];

/// The parameter columns of many poses of one machine, for a fixed list of parameters: what
/// [`param_column`] gives from [`Chain::frames`], computed in one pass per pose that keeps
/// only what the columns read (no [`super::Frames`] to fill and copy, no per-column look-up
/// of the machine). Every value is computed by the same operations in the same order as
/// `frames` and `param_column`, so the columns are the same bits (the tests check it).
#[derive(Debug, Clone)]
pub(crate) struct ParamColumns {
    n: usize,
    /// Per link: theta offset, (a, b, d), cos and sin of alpha + dalpha.
    links: [(Real, [Real; 3], Real, Real); MAX_JOINTS],
    tip: Vector3<Real>,
    base_r: Matrix3<Real>,
    base_t: Vector3<Real>,
    /// The axes of the base rotation unknowns (rx, ry, rz).
    base_axes: [Vector3<Real>; 3],
    params: Vec<Param>,
}

impl ParamColumns {
    /// Prepare the columns of `params` for machine `m`.
    pub(crate) fn new(m: &Machine, params: &[Param]) -> Self {
        let mut links = [(0.0, [0.0; 3], 1.0, 0.0); MAX_JOINTS];
        for (c, l) in links.iter_mut().zip(m.links()) {
            // as `Chain::new`
            let beta = l.alpha_rad + l.dalpha_rad;
            *c = (
                l.theta_offset_rad,
                [l.a_mm, l.b_mm, l.d_mm],
                beta.cos(),
                beta.sin(),
            );
        }
        // as `param_column` for `Param::BaseRotation`
        let [_, ry, rz] = m.base().rotation_rad;
        let rot_z = nalgebra::Rotation3::from_axis_angle(&Vector3::z_axis(), rz);
        let rot_y = nalgebra::Rotation3::from_axis_angle(&Vector3::y_axis(), ry);
        let base_axes = [
            rot_z * rot_y * Vector3::x(),
            rot_z * Vector3::y(),
            Vector3::z(),
        ];
        ParamColumns {
            n: m.dof().min(MAX_JOINTS),
            links,
            tip: Vector3::from(m.probe().tip_mm),
            base_r: m.base().rotation(),
            base_t: Vector3::from(m.base().translation_mm),
            base_axes,
            params: params.to_vec(),
        }
    }

    /// The number of parameters (columns per pose).
    pub(crate) fn len(&self) -> usize {
        self.params.len()
    }

    /// The tip (mm) at `joints_rad` and the columns of the parameters, in their order, into
    /// `out` (which must hold one per parameter). Angles beyond the machine's joints are
    /// ignored; missing ones count as zero (as in [`Chain::frames`]).
    pub(crate) fn eval(&self, joints_rad: &[Real], out: &mut [Vector3<Real>]) -> Vector3<Real> {
        let n = self.n;
        let mut s = [0.0; MAX_JOINTS];
        let mut c = [0.0; MAX_JOINTS];
        for k in 0..n {
            let q = joints_rad.get(k).copied().unwrap_or(0.0);
            (s[k], c[k]) = sin_cos(q + self.links[k].0);
        }
        let tip = self.lanes::<Real>(&s, &c, &mut OnePose(out));
        Vector3::from(tip)
    }

    /// [`ParamColumns::eval`] of four poses at once, one per lane of the AVX2 registers where
    /// the CPU has them (the same IEEE operations in the same order: the same bits): the
    /// columns go to `out`, one [`Columns4`] per parameter (pose `l`'s column of parameter
    /// `i` is `out[i][axis][l]`, as the lanes hold them: no transposing), the tips to `tips`.
    pub(crate) fn eval4(
        &self,
        joints_rad: [&[Real]; 4],
        out: &mut [Columns4],
        tips: &mut [Vector3<Real>; 4],
    ) {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: `eval4_avx2` only needs AVX2, which the CPU was just seen to have.
            unsafe { self.eval4_avx2(joints_rad, out, tips) };
            return;
        }
        self.eval4_one_by_one(joints_rad, out, tips);
    }

    /// [`ParamColumns::eval4`] one pose at a time (no AVX2, or an angle beyond the vector
    /// kernel's range).
    fn eval4_one_by_one(
        &self,
        joints_rad: [&[Real]; 4],
        out: &mut [Columns4],
        tips: &mut [Vector3<Real>; 4],
    ) {
        let mut one = vec![Vector3::zeros(); self.params.len()];
        for (l, q) in joints_rad.iter().enumerate() {
            tips[l] = self.eval(q, &mut one);
            for (o, c) in out.iter_mut().zip(&one) {
                for axis in 0..3 {
                    o[axis][l] = c[axis];
                }
            }
        }
    }

    /// # Safety
    /// The CPU must support AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn eval4_avx2(
        &self,
        joints_rad: [&[Real]; 4],
        out: &mut [Columns4],
        tips: &mut [Vector3<Real>; 4],
    ) {
        use super::lanes::{avx2::F64x4, sin_cos_kernel};
        let n = self.n;
        let np = self.params.len();
        // (loops, not `array::from_fn`: its closure was compiled apart, without AVX2, and
        // each joint's four angles went through memory in a call of their own)
        let mut x = [[0.0; 4]; MAX_JOINTS];
        for (k, xk) in x.iter_mut().enumerate().take(n) {
            for (l, q) in joints_rad.iter().enumerate() {
                xk[l] = q.get(k).copied().unwrap_or(0.0) + self.links[k].0;
            }
        }
        // NaN compares false: such poses take the scalar path with its fallback
        let in_range = x[..n]
            .iter()
            .flatten()
            .fold(true, |ok, v| ok & (v.abs() < 1e5));
        if !in_range {
            self.eval4_one_by_one(joints_rad, out, tips);
            return;
        }
        let mut s = [F64x4::splat(0.0); MAX_JOINTS];
        let mut c = [F64x4::splat(0.0); MAX_JOINTS];
        for k in 0..n {
            (s[k], c[k]) = sin_cos_kernel(F64x4::from_array(x[k]));
        }
        let tip = self.lanes::<F64x4>(&s, &c, &mut FourPoses(&mut out[..np]));
        let tip = tip.map(F64x4::to_array);
        for (l, t) in tips.iter_mut().enumerate() {
            *t = Vector3::new(tip[0][l], tip[1][l], tip[2][l]);
        }
    }

    /// The frames and columns of one pose per lane from the joints' sines and cosines (of
    /// `theta + theta0`): `put(i, column)` for every parameter `i`; returns the tip. The
    /// operations are those of `Chain::frames`, `param_column` and nalgebra's `Vector3`
    /// arithmetic, in their order.
    // no closures inside: a closure is compiled without the AVX2 of its caller, and its
    // vector operations would become calls
    #[inline(always)]
    fn lanes<V: Lanes>(
        &self,
        s: &[V; MAX_JOINTS],
        c: &[V; MAX_JOINTS],
        put: &mut impl ColumnSink<V>,
    ) -> [V; 3] {
        let k = V::splat;
        let n = self.n;
        let zero = [k(0.0); 3];
        let mut origin = [zero; MAX_JOINTS + 1];
        let mut xs = [zero; MAX_JOINTS];
        let mut ys = [zero; MAX_JOINTS];
        let mut zs = [zero; MAX_JOINTS];
        let m = &self.base_r;
        let mut x = [k(m[(0, 0)]), k(m[(1, 0)]), k(m[(2, 0)])];
        let mut y = [k(m[(0, 1)]), k(m[(1, 1)]), k(m[(2, 1)])];
        let mut z = [k(m[(0, 2)]), k(m[(1, 2)]), k(m[(2, 2)])];
        origin[0] = [k(self.base_t.x), k(self.base_t.y), k(self.base_t.z)];
        for j in 0..n {
            let (_, t, cb, sb) = self.links[j];
            let (sj, cj) = (s[j], c[j]);
            let (xt, yt) = turn3(x, y, cj, sj);
            xs[j] = xt;
            ys[j] = yt;
            zs[j] = z;
            let o = origin[j];
            let (ta, tb, td) = (k(t[0]), k(t[1]), k(t[2]));
            origin[j + 1] = [
                o[0] + xt[0] * ta + yt[0] * tb + z[0] * td,
                o[1] + xt[1] * ta + yt[1] * tb + z[1] * td,
                o[2] + xt[2] * ta + yt[2] * tb + z[2] * td,
            ];
            let (y1, z1) = turn3(yt, z, k(cb), k(sb));
            x = xt;
            y = y1;
            z = z1;
        }
        let (t0, t1, t2) = (k(self.tip.x), k(self.tip.y), k(self.tip.z));
        let on = origin[n];
        let tip = [
            on[0] + (x[0] * t0 + y[0] * t1 + z[0] * t2),
            on[1] + (x[1] * t0 + y[1] * t1 + z[1] * t2),
            on[2] + (x[2] * t0 + y[2] * t1 + z[2] * t2),
        ];
        let base_t = [k(self.base_t.x), k(self.base_t.y), k(self.base_t.z)];
        for (i, p) in self.params.iter().enumerate() {
            let v = match *p {
                Param::Link(j, lp) => {
                    let j = j.min(n.max(1) - 1);
                    match lp {
                        LinkParam::ThetaOffset => cross3(zs[j], sub3(tip, origin[j])),
                        LinkParam::D => zs[j],
                        LinkParam::B => ys[j],
                        LinkParam::A => xs[j],
                        LinkParam::Alpha | LinkParam::DAlpha => {
                            cross3(xs[j], sub3(tip, origin[j + 1]))
                        }
                    }
                }
                Param::Tip(0) => x,
                Param::Tip(1) => y,
                Param::Tip(_) => z,
                Param::BaseTranslation(a) => {
                    let mut e = zero;
                    e[a.min(2)] = k(1.0);
                    e
                }
                Param::BaseRotation(a) => {
                    let ax = self.base_axes[a.min(2)];
                    cross3([k(ax.x), k(ax.y), k(ax.z)], sub3(tip, base_t))
                }
            };
            put.put(i, v);
        }
        tip
    }
}

/// Where [`ParamColumns`] puts the columns (a trait, not a closure: a closure is compiled
/// without the AVX2 of its caller).
trait ColumnSink<V> {
    fn put(&mut self, i: usize, v: [V; 3]);
}

/// The columns of one pose.
struct OnePose<'a>(&'a mut [Vector3<Real>]);

impl ColumnSink<Real> for OnePose<'_> {
    #[inline(always)]
    fn put(&mut self, i: usize, v: [Real; 3]) {
        self.0[i] = Vector3::from(v);
    }
}

/// The columns of four poses, one per lane, as the lanes hold them.
#[cfg(target_arch = "x86_64")]
struct FourPoses<'a>(&'a mut [Columns4]);

#[cfg(target_arch = "x86_64")]
impl ColumnSink<super::lanes::avx2::F64x4> for FourPoses<'_> {
    #[inline(always)]
    fn put(&mut self, i: usize, v: [super::lanes::avx2::F64x4; 3]) {
        self.0[i] = [v[0].to_array(), v[1].to_array(), v[2].to_array()];
    }
}

/// Two axes `a`, `b` turned by the angle of cosine `c` and sine `s` in their plane:
/// `(a c + b s, b c - a s)` per lane (the joint's turn about z, then the twist about x).
#[inline(always)]
fn turn3<V: Lanes>(a: [V; 3], b: [V; 3], c: V, s: V) -> ([V; 3], [V; 3]) {
    (
        [
            a[0] * c + b[0] * s,
            a[1] * c + b[1] * s,
            a[2] * c + b[2] * s,
        ],
        [
            b[0] * c - a[0] * s,
            b[1] * c - a[1] * s,
            b[2] * c - a[2] * s,
        ],
    )
}

/// `a - b` per lane.
#[inline(always)]
fn sub3<V: Lanes>(a: [V; 3], b: [V; 3]) -> [V; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

/// `a x b` per lane, in the order of nalgebra's `Vector3::cross`.
#[inline(always)]
fn cross3<V: Lanes>(a: [V; 3], b: [V; 3]) -> [V; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::machine::Pose;
    use crate::test_machines::romer_like;

    fn test_machine() -> Machine {
        romer_like()
            .with_dalpha_rad(&[1e-3, -2e-3, 3e-4, 5e-4, -7e-4, 9e-4])
            .unwrap()
            .with_base(Pose::from_deg([100.0, -20.0, 5.0], [13.0, -40.0, 170.0]))
            .unwrap()
    }

    /// Central differences with step h have truncation error ~ h^2 |P'''| / 6; with
    /// h = 1e-6 (rad or mm) and |P'''| <~ 2e3 mm that is ~3e-10, and round-off is
    /// ~ 1e-16 * 2e3 / 1e-6 = 2e-7 mm per unit. 1e-6 bounds both comfortably.
    const FD_TOL: Real = 1e-6;

    #[test]
    fn joint_jacobian_matches_finite_differences() {
        let m = test_machine();
        let c = Chain::new(&m);
        let q = [0.3, -0.8, 1.3, 0.6, -1.9, 0.7];
        let (_, j) = c.joint_jacobian(&q);
        let h = 1e-6;
        for k in 0..6 {
            let (mut qp, mut qm) = (q, q);
            qp[k] += h;
            qm[k] -= h;
            let fd = (Vector3::from(c.fk(&qp)) - Vector3::from(c.fk(&qm))) / (2.0 * h);
            assert!((fd - j.column(k)).norm() < FD_TOL, "joint {k}");
        }
    }

    #[test]
    fn param_jacobian_matches_finite_differences() {
        let m = test_machine();
        let c = Chain::new(&m);
        let params = Param::all(6);
        assert_eq!(params.len(), Param::count(6));
        for q in [[0.3, -0.8, 1.3, 0.6, -1.9, 0.7], [0.0; 6]] {
            let (_, cols) = param_jacobian(&m, &c, &q, &params);
            let h = 1e-6;
            for (p, col) in params.iter().zip(&cols) {
                let v = param_value(&m, *p);
                let mp = with_param(&m, *p, v + h).unwrap();
                let mm = with_param(&m, *p, v - h).unwrap();
                let fd = (Vector3::from(Chain::new(&mp).fk(&q))
                    - Vector3::from(Chain::new(&mm).fk(&q)))
                    / (2.0 * h);
                assert!((fd - col).norm() < FD_TOL, "{}: {fd} vs {col}", p.name());
            }
        }
    }

    /// The one-pass columns are the bits of `frames` + `param_column`, for 6 and 7 axes and
    /// every parameter (base pose included).
    #[test]
    fn param_columns_are_bit_identical_to_param_column() {
        let m7 = crate::test_machines::arm7_like()
            .with_base(Pose::from_deg([10.0, 20.0, -30.0], [1.0, -2.0, 30.0]))
            .unwrap();
        for m in [test_machine(), m7] {
            let c = Chain::new(&m);
            let params = Param::all(m.dof());
            let kernel = ParamColumns::new(&m, &params);
            let mut out = vec![Vector3::zeros(); params.len()];
            for i in 0..20 {
                let q: Vec<Real> = (0..m.dof())
                    .map(|k| ((i * 7 + k * 3) as Real * 0.37).sin() * 2.5)
                    .collect();
                let tip = kernel.eval(&q, &mut out);
                // four poses at once (this one in lane 2): the same bits
                let q1: Vec<Real> = q.iter().map(|v| v * 0.5 - 0.1).collect();
                let mut out4 = vec![[[0.0; 4]; 3]; params.len()];
                let mut tips = [Vector3::zeros(); 4];
                kernel.eval4([&q1, &q1, &q, &q1], &mut out4, &mut tips);
                assert_eq!(tips[2].map(Real::to_bits), tip.map(Real::to_bits));
                for (a, b) in out4.iter().zip(&out) {
                    let lane2 = Vector3::new(a[0][2], a[1][2], a[2][2]);
                    assert_eq!(lane2.map(Real::to_bits), b.map(Real::to_bits));
                }
                // and one pose at a time (the path without AVX2): the same bits
                let mut one4 = vec![[[0.0; 4]; 3]; params.len()];
                let mut tips1 = [Vector3::zeros(); 4];
                kernel.eval4_one_by_one([&q1, &q1, &q, &q1], &mut one4, &mut tips1);
                assert_eq!(
                    one4.iter()
                        .flatten()
                        .flatten()
                        .map(|v| v.to_bits())
                        .collect::<Vec<_>>(),
                    out4.iter()
                        .flatten()
                        .flatten()
                        .map(|v| v.to_bits())
                        .collect::<Vec<_>>()
                );
                assert_eq!(
                    tips1.map(|t| t.map(Real::to_bits)),
                    tips.map(|t| t.map(Real::to_bits))
                );
                let f = c.frames(&q);
                assert_eq!(tip.map(Real::to_bits), f.tip.map(Real::to_bits));
                for (p, col) in params.iter().zip(&out) {
                    let want = param_column(&m, &f, *p);
                    assert_eq!(
                        col.map(Real::to_bits),
                        want.map(Real::to_bits),
                        "{}",
                        p.name()
                    );
                }
            }
        }
    }

    #[test]
    fn names_carry_units() {
        for p in Param::all(7) {
            let n = p.name();
            assert!(n.ends_with("_mm") || n.ends_with("_rad"), "{n}");
            assert_eq!(p.is_angle(), n.ends_with("_rad"), "{n}");
        }
    }
}
