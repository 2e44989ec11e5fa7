//! A serial chain given as joint origins and rotation axes (the way URDF and most robot
//! descriptions give it) turned, exactly, into armcal links.
//!
//! # The input
//! Joint *j* (j = 1..N) has a constant pose `T_j` (its frame at q = 0, in the moving frame of
//! joint j-1, or for j = 1 in the base frame; fixed transforms between joints already
//! multiplied in) and a rotation axis `a_j` in its own frame; the joint angle `q_j` turns
//! everything after it by `q_j` about `a_j` (right-hand rule). The probe point `t` is given in
//! the moving frame of joint N. So
//!
//! ```text
//! P = T_1 Rot(a_1, q_1) T_2 Rot(a_2, q_2) ... T_N Rot(a_N, q_N) [t; 1]
//! ```
//!
//! # The conversion
//! For each joint a fixed rotation `A_j` with `A_j z = a_j` gives a frame `F_j = ... T_j A_j`
//! whose Z is the axis, and `Rot(a_j, q) = A_j RotZ(q) A_j^-1` (a negative axis is just
//! another `A_j`: the angle is the same number, measured about the axis as given). Then
//!
//! ```text
//! P = F_1 RotZ(q_1) G_1 RotZ(q_2) G_2 ... G_(N-1) RotZ(q_N) [A_N^-1 t; 1]
//! G_j = F_j^-1 F_(j+1) = A_j^-1 T_(j+1) A_(j+1)
//! ```
//!
//! and each constant `G_j` is written as `RotZ(phi) Trans(a, b, d) RotX(alpha) RotZ(psi)`: the
//! rotation of `G_j` as Z-X-Z Euler angles `(phi, alpha, psi)`, the translation turned back
//! by `phi` (`(a, b, d) = RotZ(-phi) t_G`). `RotZ(psi)` is moved into the next joint
//! (`RotZ(psi) RotZ(q + theta0) = RotZ(q + theta0 + psi)`), so link j is
//! `theta0_j = psi_(j-1) + phi_j`, `(d, b, a)`, `alpha_j`, exactly armcal's
//! `RotZ(q + theta0) TransZ(d) TransY(b) TransX(a) RotX(alpha)`. The last link has
//! `theta0_N = psi_(N-1)`, no translation, `alpha_N = 0`, and the probe tip is `A_N^-1 t`.
//! The base pose is `F_1`.
//!
//! * Parallel (`alpha = 0`) and antiparallel (`alpha = pi`) successive axes: only
//!   `phi +- psi` is defined; armcal takes `psi = 0`. Axes this close to parallel
//!   (sin alpha below [`PARALLEL_SIN`]) are treated as exactly parallel: the rotation dropped is
//!   below 1e-14 rad, 1e-11 mm at a metre.
//! * Otherwise the branch with `cos phi >= 0` is taken (so the usual arm gives
//!   `alpha = -90 deg` with no half-turn offsets), and `psi` is computed from what is left of
//!   the rotation once `phi` and `alpha` are taken out, so the product reproduces `G_j` to
//!   round-off even where the axes are nearly parallel and `phi` alone is ill-conditioned.
//! * `A_j` is the shortest rotation taking z to `a_j` (for an axis pointing into the lower
//!   half-space, the shortest rotation to `-a_j` followed by a half turn about x), except that
//!   frame 1 is turned about its Z, if needed, so that its X axis is no steeper than 30 deg
//!   in the base frame: the base pose's angles `[rx, ry, rz]` (`R = RotZ RotY RotX`) then stay
//!   away from their singularity `ry = +-90 deg`, where they would lose digits. The turn goes
//!   into `theta0_1`.
//!
//! Everything is computed in double precision; the tests compare the result with the product
//! above on random chains to 1e-9 mm.

use crate::conventions::{echo_num, Real};
use crate::machine::{Link, Machine, MachineError, Pose, Probe};
use nalgebra::{IsometryMatrix3, Matrix3, Vector3};
use std::f64::consts::PI;
use thiserror::Error;

/// Successive axes whose twist has a sine below this are taken as exactly parallel (or
/// antiparallel).
pub const PARALLEL_SIN: Real = 1e-14;

/// One revolute joint of a serial chain: its frame and its axis.
///
/// The origin is an isometry with a rotation *matrix* (not a quaternion), so that quarter
/// and half turns built from exact sines and cosines stay exact and come out as exact
/// twists (-90 deg, not -89.99999999999999).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxisJoint {
    /// The joint frame at q = 0 in the moving frame of the previous joint (for the first
    /// joint: in the base frame), translation in mm. Fixed transforms between the previous
    /// joint and this one are multiplied in.
    pub origin: IsometryMatrix3<Real>,
    /// The rotation axis in the joint frame, any nonzero length (normalised here).
    pub axis: Vector3<Real>,
    /// Lower joint limit, rad.
    pub min_rad: Real,
    /// Upper joint limit, rad.
    pub max_rad: Real,
}

/// Why a chain cannot be converted.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ChainError {
    /// There are no joints.
    #[error("the chain has no revolute joints")]
    Empty,
    /// An axis is zero or not finite.
    #[error("joint {joint}: the axis [{}, {}, {}] is not a nonzero finite vector", echo_num(axis[0]), echo_num(axis[1]), echo_num(axis[2]))]
    BadAxis {
        /// The joint, 1-based.
        joint: usize,
        /// The axis as given.
        axis: [Real; 3],
    },
    /// An origin or the tip is not finite.
    #[error("{0} is not finite")]
    NonFinite(String),
}

/// The chain as armcal's model: base pose, links (joint 1 first) and the probe tip in the
/// last frame. The joint angles are the chain's own `q_j`, unchanged.
#[derive(Debug, Clone, PartialEq)]
pub struct ChainGeometry {
    /// Pose of frame 1 in the base frame.
    pub base: Pose,
    /// One link per joint; `dalpha_rad` is 0.
    pub links: Vec<Link>,
    /// The probe point in frame N+1, mm.
    pub tip_mm: [Real; 3],
}

impl ChainGeometry {
    /// The machine (validated: six or seven joints, plausible numbers).
    pub fn machine(
        &self,
        name: impl Into<String>,
        ball_diameter_mm: Real,
    ) -> Result<Machine, MachineError> {
        Machine::new(
            name,
            self.base,
            self.links.clone(),
            Probe {
                tip_mm: self.tip_mm,
                ball_diameter_mm,
            },
        )
    }
}

fn rot_z(t: Real) -> Matrix3<Real> {
    let (s, c) = t.sin_cos();
    Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)
}

fn rot_x(t: Real) -> Matrix3<Real> {
    let (s, c) = t.sin_cos();
    Matrix3::new(1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c)
}

/// An angle in (-pi, pi].
fn wrap(x: Real) -> Real {
    if x > PI {
        x - 2.0 * PI
    } else if x <= -PI {
        x + 2.0 * PI
    } else {
        x
    }
}

/// The shortest rotation taking z to the unit vector `a` whose z component is >= 0.
fn z_to_upper(a: &Vector3<Real>) -> Matrix3<Real> {
    // Rodrigues with the unnormalised axis k = z x a = (-a_y, a_x, 0), |k| = sin, c = a_z:
    // R = I + [k]x + [k]x^2 / (1 + c), well-conditioned for c >= 0
    let (kx, ky) = (-a.y, a.x);
    let c = a.z;
    let kx_m = Matrix3::new(0.0, 0.0, ky, 0.0, 0.0, -kx, -ky, kx, 0.0);
    Matrix3::identity() + kx_m + kx_m * kx_m / (1.0 + c)
}

/// A rotation `A` with `A z = a` (unit `a`): the shortest one, or for `a_z < 0` the
/// shortest one to `-a` after a half turn about x (both well-conditioned).
pub fn z_to_axis(a: &Vector3<Real>) -> Matrix3<Real> {
    if a.z >= 0.0 {
        z_to_upper(a)
    } else {
        // B z = -a, then A = B RotX(pi): A z = B (-z) = a
        let flip = Matrix3::new(1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0);
        z_to_upper(&(-a)) * flip
    }
}

/// Z-X-Z Euler angles `(phi, alpha, psi)` of a rotation, `R = RotZ(phi) RotX(alpha)
/// RotZ(psi)`, chosen as described in the module documentation (`psi = 0` for parallel or
/// antiparallel axes, else `cos phi >= 0`; `psi` from the remainder).
pub fn zxz(r: &Matrix3<Real>) -> (Real, Real, Real) {
    // R e_z = (sin phi sin alpha, -cos phi sin alpha, cos alpha)
    let s = r[(0, 2)].hypot(r[(1, 2)]);
    if s < PARALLEL_SIN {
        // R = RotZ(phi) (alpha = 0) or RotZ(phi) RotX(pi): the first column is
        // (cos phi, sin phi, 0) either way
        let phi = r[(1, 0)].atan2(r[(0, 0)]);
        let alpha = if r[(2, 2)] >= 0.0 { 0.0 } else { PI };
        return (phi, alpha, 0.0);
    }
    let mut phi = r[(0, 2)].atan2(-r[(1, 2)]);
    let mut alpha = s.atan2(r[(2, 2)]);
    if phi.cos() < 0.0 {
        // the other branch: (phi + pi, -alpha, psi + pi)
        phi = wrap(phi + PI);
        alpha = -alpha;
    }
    // what is left is RotZ(psi) up to round-off
    let rest = rot_x(-alpha) * rot_z(-phi) * r;
    let psi = rest[(1, 0)].atan2(rest[(0, 0)]);
    (phi, alpha, psi)
}

fn finite_iso(iso: &IsometryMatrix3<Real>) -> bool {
    iso.translation.vector.iter().all(|v| v.is_finite())
        && iso.rotation.matrix().iter().all(|v| v.is_finite())
}

/// `-0.0` as `0.0`, for tidy files.
fn tidy(x: Real) -> Real {
    x + 0.0
}

/// Convert a chain of revolute joints and a probe point (in the moving frame of the last
/// joint, mm) into armcal's model; see the module documentation for the method.
///
/// ```
/// use armcal::kinematics::urdf_chain::{chain_geometry, AxisJoint};
/// use armcal::kinematics::Chain;
/// use nalgebra::{IsometryMatrix3, Vector3};
/// // six joints 100 mm apart along z, axes alternating between z and -y
/// let joints: Vec<AxisJoint> = (0..6)
///     .map(|k| AxisJoint {
///         origin: IsometryMatrix3::translation(0.0, 0.0, 100.0),
///         axis: if k % 2 == 0 { Vector3::z() } else { -Vector3::y() },
///         min_rad: -3.0,
///         max_rad: 3.0,
///     })
///     .collect();
/// let g = chain_geometry(&joints, &Vector3::new(0.0, 0.0, 50.0))?;
/// let m = g.machine("stick", 6.0)?;
/// let p = Chain::new(&m).fk(&[0.0; 6]);
/// assert!((p[2] - 650.0).abs() < 1e-12 && p[0].abs() < 1e-12);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub fn chain_geometry(
    joints: &[AxisJoint],
    tip_mm: &Vector3<Real>,
) -> Result<ChainGeometry, ChainError> {
    if joints.is_empty() {
        return Err(ChainError::Empty);
    }
    if !tip_mm.iter().all(|v| v.is_finite()) {
        return Err(ChainError::NonFinite("the probe tip".into()));
    }
    // A_j for every joint
    let mut a_rot = Vec::with_capacity(joints.len());
    for (k, j) in joints.iter().enumerate() {
        if !finite_iso(&j.origin) {
            return Err(ChainError::NonFinite(format!(
                "the origin of joint {}",
                k + 1
            )));
        }
        let n = j.axis.norm();
        if !(n.is_finite() && n > 0.0) {
            return Err(ChainError::BadAxis {
                joint: k + 1,
                axis: [j.axis.x, j.axis.y, j.axis.z],
            });
        }
        a_rot.push(z_to_axis(&(j.axis / n)));
    }
    // frame 1: X no steeper than 30 deg (see the module documentation)
    let t1 = *joints[0].origin.rotation.matrix();
    let f1 = t1 * a_rot[0];
    let (x1, y1, z1) = (f1.column(0), f1.column(1), f1.column(2));
    if x1[2].abs() > 0.5 {
        // the horizontal direction perpendicular to Z1; |Z1 x k| >= sqrt(1 - 0.75) here
        let h = Vector3::new(z1[1], -z1[0], 0.0).normalize();
        let (mut cx, mut cy) = (x1.dot(&h), y1.dot(&h));
        if cx < 0.0 {
            (cx, cy) = (-cx, -cy);
        }
        a_rot[0] *= rot_z(cy.atan2(cx));
    }
    let f1 = t1 * a_rot[0];
    let mut base = Pose::from_matrix(&f1, &joints[0].origin.translation.vector);
    base.translation_mm = base.translation_mm.map(tidy);
    base.rotation_rad = base.rotation_rad.map(tidy);

    let n = joints.len();
    let mut links = Vec::with_capacity(n);
    let mut psi_prev = 0.0;
    for k in 0..n {
        let j = &joints[k];
        let link = if k + 1 < n {
            let next = &joints[k + 1];
            let t_r = *next.origin.rotation.matrix();
            let g_r = a_rot[k].transpose() * t_r * a_rot[k + 1];
            let g_t = a_rot[k].transpose() * next.origin.translation.vector;
            let (phi, alpha, psi) = zxz(&g_r);
            let (s, c) = phi.sin_cos();
            let link = Link {
                theta_offset_rad: tidy(wrap(psi_prev + phi)),
                d_mm: tidy(g_t.z),
                b_mm: tidy(-s * g_t.x + c * g_t.y),
                a_mm: tidy(c * g_t.x + s * g_t.y),
                alpha_rad: tidy(alpha),
                dalpha_rad: 0.0,
                min_rad: j.min_rad,
                max_rad: j.max_rad,
            };
            psi_prev = psi;
            link
        } else {
            Link {
                theta_offset_rad: tidy(wrap(psi_prev)),
                d_mm: 0.0,
                b_mm: 0.0,
                a_mm: 0.0,
                alpha_rad: 0.0,
                dalpha_rad: 0.0,
                min_rad: j.min_rad,
                max_rad: j.max_rad,
            }
        };
        links.push(link);
    }
    let tip = a_rot[n - 1].transpose() * tip_mm;
    Ok(ChainGeometry {
        base,
        links,
        tip_mm: [tip.x, tip.y, tip.z].map(tidy),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kinematics::Chain;
    use nalgebra::{Matrix4, Rotation3, Translation3, Unit};

    /// A small deterministic generator (xorshift64*), uniform in [0, 1).
    struct Rng(u64);
    impl Rng {
        fn next(&mut self) -> Real {
            self.0 ^= self.0 >> 12;
            self.0 ^= self.0 << 25;
            self.0 ^= self.0 >> 27;
            (self.0.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11) as Real / (1u64 << 53) as Real
        }
        fn range(&mut self, lo: Real, hi: Real) -> Real {
            lo + (hi - lo) * self.next()
        }
        fn unit(&mut self) -> Vector3<Real> {
            loop {
                let v = Vector3::new(
                    self.range(-1.0, 1.0),
                    self.range(-1.0, 1.0),
                    self.range(-1.0, 1.0),
                );
                let n = v.norm();
                if n > 0.1 && n < 1.0 {
                    return v / n;
                }
            }
        }
    }

    /// The chain's own product, with 4x4 matrices and axis-angle rotations.
    fn reference(joints: &[AxisJoint], tip: &Vector3<Real>, q: &[Real]) -> Vector3<Real> {
        let mut t = Matrix4::identity();
        for (j, qj) in joints.iter().zip(q) {
            let r = Rotation3::from_axis_angle(&Unit::new_normalize(j.axis), *qj);
            t = t * j.origin.to_homogeneous() * r.to_homogeneous();
        }
        (t * tip.push(1.0)).xyz()
    }

    fn rz(t: Real) -> Matrix3<Real> {
        rot_z(t)
    }

    #[test]
    fn zxz_reconstructs() {
        let mut g = Rng(7);
        let mut cases: Vec<Matrix3<Real>> = (0..2000)
            .map(|_| {
                Rotation3::from_axis_angle(&Unit::new_normalize(g.unit()), g.range(-PI, PI))
                    .into_inner()
            })
            .collect();
        // parallel, antiparallel, nearly so, quarter turns
        for t in [0.0, 1e-15, 1e-13, 1e-9, PI - 1e-13, PI, PI / 2.0, -PI / 2.0] {
            for ph in [0.0, 0.3, -2.0, PI] {
                cases.push(rz(ph) * rot_x(t) * rz(0.7));
                cases.push(rz(ph) * rot_x(-t) * rz(-2.9));
            }
        }
        for r in &cases {
            let (phi, alpha, psi) = zxz(r);
            let back = rz(phi) * rot_x(alpha) * rz(psi);
            assert!((back - r).norm() < 2e-14, "{r} -> {phi} {alpha} {psi}");
            if r[(0, 2)].hypot(r[(1, 2)]) >= PARALLEL_SIN {
                assert!(phi.cos() >= 0.0);
            } else {
                assert_eq!(psi, 0.0);
            }
        }
        // the usual arm: RotX(-90 deg) is alpha = -90 deg with no half turns
        let (phi, alpha, psi) = zxz(&rot_x(-PI / 2.0));
        assert_eq!((phi, psi), (0.0, 0.0));
        assert!((alpha + PI / 2.0).abs() < 1e-15);
        let (phi, alpha, psi) = zxz(&rot_x(PI / 2.0));
        assert_eq!((phi, psi), (0.0, 0.0));
        assert!((alpha - PI / 2.0).abs() < 1e-15);
    }

    #[test]
    fn z_to_axis_maps_z() {
        let mut g = Rng(3);
        let mut axes: Vec<Vector3<Real>> = (0..500).map(|_| g.unit()).collect();
        axes.extend([
            Vector3::z(),
            -Vector3::z(),
            Vector3::x(),
            -Vector3::x(),
            Vector3::y(),
            -Vector3::y(),
            Vector3::new(1e-17, 0.0, -1.0).normalize(),
        ]);
        for a in axes {
            let m = z_to_axis(&a);
            assert!((m * Vector3::z() - a).norm() < 1e-15, "{a}");
            assert!((m.transpose() * m - Matrix3::identity()).norm() < 1e-15);
            assert!((m.determinant() - 1.0).abs() < 1e-15);
        }
    }

    fn random_chain(g: &mut Rng, n: usize, special: bool) -> (Vec<AxisJoint>, Vector3<Real>) {
        let joints = (0..n)
            .map(|_| {
                let rot = if special {
                    // nothing, a quarter turn or a half turn: parallel, perpendicular and
                    // antiparallel axes
                    let m = (g.next() * 3.0).floor();
                    Rotation3::from_matrix_unchecked(rot_x(m * PI / 2.0))
                } else {
                    Rotation3::from_axis_angle(&Unit::new_normalize(g.unit()), g.range(-PI, PI))
                };
                let axis = if special {
                    [Vector3::z(), -Vector3::z(), Vector3::x(), -Vector3::y()]
                        [(g.next() * 4.0).floor() as usize]
                } else {
                    g.unit() * g.range(0.5, 2.0)
                };
                AxisJoint {
                    origin: IsometryMatrix3::from_parts(
                        Translation3::new(
                            g.range(-500.0, 500.0),
                            g.range(-500.0, 500.0),
                            g.range(-500.0, 500.0),
                        ),
                        rot,
                    ),
                    axis,
                    min_rad: -PI,
                    max_rad: PI,
                }
            })
            .collect();
        let tip = Vector3::new(
            g.range(-200.0, 200.0),
            g.range(-200.0, 200.0),
            g.range(-200.0, 200.0),
        );
        (joints, tip)
    }

    #[test]
    fn conversion_is_exact() {
        let mut g = Rng(11);
        let mut worst: Real = 0.0;
        for trial in 0..200 {
            let n = 6 + trial % 2;
            let (joints, tip) = random_chain(&mut g, n, trial % 4 == 3);
            let geo = chain_geometry(&joints, &tip).unwrap();
            let m = geo.machine("random", 0.0).unwrap();
            // the base angles keep away from their singularity
            assert!(m.base().rotation_rad[1].abs() <= PI / 3.0 + 1e-12);
            let chain = Chain::new(&m);
            for _ in 0..20 {
                let q: Vec<Real> = (0..n).map(|_| g.range(-PI, PI)).collect();
                let p = chain.fk(&q);
                let r = reference(&joints, &tip, &q);
                worst = worst.max((Vector3::from(p) - r).norm());
            }
        }
        println!("urdf_chain: 200 random chains x 20 poses, worst difference {worst:.3e} mm");
        assert!(worst < 1e-9, "worst {worst} mm");
    }

    #[test]
    fn steep_first_frame_is_turned() {
        // joint 1 about x: the shortest A takes x to -z, a gimbal lock of the base angles
        let mut joints = vec![
            AxisJoint {
                origin: IsometryMatrix3::translation(0.0, 0.0, 100.0),
                axis: Vector3::x(),
                min_rad: -1.0,
                max_rad: 1.0,
            };
            6
        ];
        joints[0].origin = IsometryMatrix3::from_parts(
            Translation3::new(1.0, 2.0, 3.0),
            Rotation3::from_axis_angle(&Vector3::y_axis(), 1e-7),
        );
        let tip = Vector3::new(10.0, 20.0, 30.0);
        let geo = chain_geometry(&joints, &tip).unwrap();
        assert!(geo.base.rotation_rad[1].abs() < 1e-6, "{:?}", geo.base);
        let m = geo.machine("x", 0.0).unwrap();
        let q = [0.1, -0.2, 0.3, 0.4, -0.5, 0.6];
        let d = (Vector3::from(Chain::new(&m).fk(&q)) - reference(&joints, &tip, &q)).norm();
        assert!(d < 1e-11, "{d}");
    }

    #[test]
    fn bad_input() {
        let j = AxisJoint {
            origin: IsometryMatrix3::identity(),
            axis: Vector3::zeros(),
            min_rad: 0.0,
            max_rad: 0.0,
        };
        assert_eq!(
            chain_geometry(&[j], &Vector3::zeros()),
            Err(ChainError::BadAxis {
                joint: 1,
                axis: [0.0; 3]
            })
        );
        assert_eq!(
            chain_geometry(&[], &Vector3::zeros()),
            Err(ChainError::Empty)
        );
        let j = AxisJoint {
            axis: Vector3::z(),
            ..j
        };
        assert!(chain_geometry(&[j], &Vector3::new(Real::NAN, 0.0, 0.0)).is_err());
    }
}
