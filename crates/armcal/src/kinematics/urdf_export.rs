//! The inverse of [`super::urdf_chain`]: the constant transforms of a URDF-like chain that make
//! its forward kinematics equal a (calibrated) machine's, with the chain's own joint axes and
//! joint angles.
//!
//! # The method
//! The original chain is `T_1 Rot(a_1, q_1) T_2 Rot(a_2, q_2) ... T_N Rot(a_N, q_N) [t; 1]`
//! (see [`super::urdf_chain`]); its link frames at the joints are
//! `U_j(q) = T_1 Rot(a_1, q_1) ... T_j Rot(a_j, q_j)`. The machine imported from it,
//! `Base L_1(q_1) ... L_N(q_N) [p; 1]`, has the frames
//! `M_j(q) = Base L_1(q_1) ... L_(j-1)(q_(j-1)) RotZ(q_j + theta0_j)`, and since the import is
//! exact, `U_j(q) = M_j(q) X_j` for a constant rotation `X_j` with `X_j a_j = z` (the joint
//! frame of the URDF is the machine's frame turned about nothing but a constant). `X_j` is
//! taken from the nominal machine (the original chain converted by
//! [`super::urdf_chain::chain_geometry`]) at q = 0 and written exactly in that form,
//! `X_j = RotZ(gamma_j) A_j^T` with `A_j z = a_j`, so the axis maps to Z to round-off.
//!
//! The calibrated chain keeps every `X_j`: each URDF link frame moves rigidly with the
//! calibrated machine's frame, as it did with the nominal one (meshes, inertias and child
//! links stay attached where they were relative to their joint). Then the new constant
//! transforms are, with `C_k = Trans(a_k, b_k, d_k) RotX(alpha_k + dalpha_k)`,
//!
//! ```text
//! T'_1 = Base RotZ(theta0'_1) X_1
//! T'_j = X_(j-1)^-1 C'_(j-1) RotZ(theta0'_j) X_j          (j = 2..N)
//! t'   = X_N^-1 C'_N p'
//! ```
//!
//! and `T'_1 Rot(a_1, q_1) ... T'_N Rot(a_N, q_N) t'` is the calibrated machine's FK, for the
//! same joint angles (`RotZ(q) X_j = X_j Rot(a_j, q)` because `X_j a_j = z`). A zero-offset
//! change `dtheta0_j` becomes `T'_j = ... X_j Rot(a_j, dtheta0_j)`: a rotation about the joint
//! axis at the end of the joint's origin. `T'_1` uses the *nominal* base pose; the change of
//! the base pose is returned on its own, `D = Base' Base^-1` in the base link's frame
//! (`Base' = D Base`), for the caller to put where the robot's mount is.

use crate::conventions::Real;
use crate::kinematics::urdf_chain::{chain_geometry, z_to_axis, AxisJoint, ChainError};
use crate::machine::{Link, Machine, Pose};
use nalgebra::{IsometryMatrix3, Matrix3, Rotation3, Translation3, Vector3};
use thiserror::Error;

/// How far the nominal `X_j` may be from the exact form `RotZ(gamma) A_j^T` (Frobenius norm
/// of the difference; the import's round-off is about 1e-15) and its translation from zero
/// (mm; round-off about 1e-13 mm) before the original chain and its conversion are taken to
/// disagree (a bug, not bad input).
pub const FRAME_CONSISTENCY: Real = 1e-9;

/// Why the calibrated chain cannot be computed.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ExportError {
    /// The original chain cannot be converted.
    #[error(transparent)]
    Chain(#[from] ChainError),
    /// The machine has another number of joints than the chain.
    #[error("the machine has {machine} joints, the chain {chain}")]
    JointCount {
        /// The machine's.
        machine: usize,
        /// The chain's.
        chain: usize,
    },
    /// The nominal conversion does not reproduce the chain's frames (an internal error).
    #[error("joint {joint}: the chain's frame and the nominal machine's differ by {residual:e} (internal error)")]
    Inconsistent {
        /// The joint, 1-based.
        joint: usize,
        /// The residual.
        residual: Real,
    },
}

/// The calibrated chain: new constant transforms for the same axes and joint angles.
#[derive(Debug, Clone, PartialEq)]
pub struct CalibratedChain {
    /// `T'_j`, joint 1 first (translation mm), in the same frames as the original
    /// [`AxisJoint::origin`]s (fixed transforms before joint j included).
    pub origins: Vec<IsometryMatrix3<Real>>,
    /// `t'`, the probe point in the moving frame of the last joint, mm.
    pub tip_mm: Vector3<Real>,
    /// `D = Base' Base^-1`: the change of the base pose, in the base link's frame (identity
    /// when the base pose did not change).
    pub base_change: IsometryMatrix3<Real>,
}

fn rot_z(t: Real) -> Matrix3<Real> {
    let (s, c) = t.sin_cos();
    Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)
}

fn rot_x(t: Real) -> Matrix3<Real> {
    let (s, c) = t.sin_cos();
    Matrix3::new(1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c)
}

fn iso(r: Matrix3<Real>, t: Vector3<Real>) -> IsometryMatrix3<Real> {
    IsometryMatrix3::from_parts(Translation3::from(t), Rotation3::from_matrix_unchecked(r))
}

/// `C_k = Trans(a, b, d) RotX(alpha + dalpha)`.
fn link_constant(l: &Link) -> IsometryMatrix3<Real> {
    iso(
        rot_x(l.alpha_rad + l.dalpha_rad),
        Vector3::new(l.a_mm, l.b_mm, l.d_mm),
    )
}

fn pose_iso(p: &Pose) -> IsometryMatrix3<Real> {
    iso(p.rotation(), Vector3::from(p.translation_mm))
}

/// The frames `M_j(0)` of a machine given as base pose and links.
fn machine_frames(base: &Pose, links: &[Link]) -> Vec<IsometryMatrix3<Real>> {
    let mut out = Vec::with_capacity(links.len());
    let mut m = pose_iso(base);
    for (k, l) in links.iter().enumerate() {
        if k > 0 {
            m *= link_constant(&links[k - 1]);
        }
        m *= iso(rot_z(l.theta_offset_rad), Vector3::zeros());
        out.push(m);
    }
    out
}

/// The constant transforms that make the chain `original` (with probe point `tip_mm`, mm)
/// equal to `calibrated`, a machine imported from it and changed; see the module
/// documentation. The joint ranges of `calibrated` are not used.
pub fn calibrated_chain(
    original: &[AxisJoint],
    tip_mm: &Vector3<Real>,
    calibrated: &Machine,
) -> Result<CalibratedChain, ExportError> {
    let nominal = chain_geometry(original, tip_mm)?;
    let n = original.len();
    if calibrated.dof() != n {
        return Err(ExportError::JointCount {
            machine: calibrated.dof(),
            chain: n,
        });
    }
    // X_j from the nominal machine and the original chain at q = 0
    let m_nom = machine_frames(&nominal.base, &nominal.links);
    let mut u = IsometryMatrix3::identity();
    let mut x = Vec::with_capacity(n);
    for (k, j) in original.iter().enumerate() {
        u *= j.origin;
        let xk = m_nom[k].inverse() * u;
        let a = z_to_axis(&j.axis.normalize());
        let r = xk.rotation.matrix() * a; // ~ RotZ(gamma)
        let gamma = r[(1, 0)].atan2(r[(0, 0)]);
        let exact = rot_z(gamma) * a.transpose();
        let residual = (exact - xk.rotation.matrix()).norm() + xk.translation.vector.norm() * 1e-3;
        if residual.is_nan() || residual > FRAME_CONSISTENCY {
            return Err(ExportError::Inconsistent {
                joint: k + 1,
                residual,
            });
        }
        x.push(iso(exact, Vector3::zeros()));
    }
    let links = calibrated.links();
    let mut origins = Vec::with_capacity(n);
    for k in 0..n {
        let turn = iso(rot_z(links[k].theta_offset_rad), Vector3::zeros());
        let before = if k == 0 {
            pose_iso(&nominal.base)
        } else {
            x[k - 1].inverse() * link_constant(&links[k - 1])
        };
        origins.push(before * turn * x[k]);
    }
    let p = Vector3::from(calibrated.probe().tip_mm);
    let tip = x[n - 1].inverse() * (link_constant(&links[n - 1]) * nalgebra::Point3::from(p));
    let base_change = pose_iso(calibrated.base()) * pose_iso(&nominal.base).inverse();
    Ok(CalibratedChain {
        origins,
        tip_mm: tip.coords,
        base_change,
    })
}

/// URDF's `rpy` of a rotation, `R = RotZ(yaw) RotY(pitch) RotX(roll)`, as `[roll, pitch, yaw]`
/// (rad). Yaw first from the first column; roll and pitch then from what is left once it is
/// taken out, so the three reproduce `R` to round-off also at and near `pitch = +-90 deg`,
/// where yaw alone is ill-conditioned (the same idea as `urdf_chain::zxz`).
pub fn rpy_of(r: &Matrix3<Real>) -> [Real; 3] {
    let yaw = r[(1, 0)].atan2(r[(0, 0)]);
    // RotZ(-yaw) R = RotY(pitch) RotX(roll): row 1 is (0, cos roll, -sin roll)
    let rest = rot_z(-yaw) * r;
    let roll = (-rest[(1, 2)]).atan2(rest[(1, 1)]);
    // RotZ(-yaw) R RotX(-roll) = RotY(pitch): (0, 0) = cos, (0, 2) = sin
    let ry = rest * rot_x(-roll);
    let pitch = ry[(0, 2)].atan2(ry[(0, 0)]);
    [roll, pitch, yaw]
}

/// `RotZ(yaw) RotY(pitch) RotX(roll)` from `[roll, pitch, yaw]` (rad), as URDF defines it.
pub fn rpy_matrix(rpy: [Real; 3]) -> Matrix3<Real> {
    let [r, p, y] = rpy;
    let (sp, cp) = p.sin_cos();
    let ry = Matrix3::new(cp, 0.0, sp, 0.0, 1.0, 0.0, -sp, 0.0, cp);
    rot_z(y) * ry * rot_x(r)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kinematics::Chain;
    use nalgebra::{Matrix4, Unit};
    use std::f64::consts::PI;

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
        fn rotation(&mut self) -> Matrix3<Real> {
            *Rotation3::from_axis_angle(&Unit::new_normalize(self.unit()), self.range(-PI, PI))
                .matrix()
        }
    }

    fn reference(
        origins: &[IsometryMatrix3<Real>],
        axes: &[Vector3<Real>],
        tip: &Vector3<Real>,
        q: &[Real],
    ) -> Vector3<Real> {
        let mut t = Matrix4::identity();
        for ((o, a), qj) in origins.iter().zip(axes).zip(q) {
            let r = Rotation3::from_axis_angle(&Unit::new_normalize(*a), *qj);
            t = t * o.to_homogeneous() * r.to_homogeneous();
        }
        (t * tip.push(1.0)).xyz()
    }

    #[test]
    fn rpy_reconstructs_also_at_gimbal_lock() {
        let mut g = Rng(5);
        let mut cases: Vec<Matrix3<Real>> = (0..2000).map(|_| g.rotation()).collect();
        for p in [PI / 2.0, -PI / 2.0, PI / 2.0 - 1e-9, -PI / 2.0 + 1e-12] {
            for (r, y) in [(0.3, -1.2), (0.0, 0.0), (PI, 2.0)] {
                cases.push(rpy_matrix([r, p, y]));
            }
        }
        for r in &cases {
            let back = rpy_matrix(rpy_of(r));
            assert!((back - r).norm() < 1e-14, "{r}");
        }
    }

    #[test]
    fn calibrated_chain_reproduces_a_changed_machine() {
        let mut g = Rng(17);
        let mut worst_mm: Real = 0.0;
        for trial in 0..100 {
            let n = 6 + trial % 2;
            let joints: Vec<AxisJoint> = (0..n)
                .map(|_| AxisJoint {
                    origin: iso(
                        g.rotation(),
                        Vector3::new(
                            g.range(-300.0, 300.0),
                            g.range(-300.0, 300.0),
                            g.range(-300.0, 300.0),
                        ),
                    ),
                    axis: g.unit() * g.range(0.5, 2.0),
                    min_rad: -PI,
                    max_rad: PI,
                })
                .collect();
            let tip = Vector3::new(10.0, -20.0, 150.0);
            let nominal = chain_geometry(&joints, &tip)
                .unwrap()
                .machine("x", 0.0)
                .unwrap();
            // change every parameter a little
            let changed = nominal
                .modified(|links, probe| {
                    for l in links.iter_mut() {
                        l.theta_offset_rad += g.range(-0.01, 0.01);
                        l.d_mm += g.range(-1.0, 1.0);
                        l.b_mm += g.range(-1.0, 1.0);
                        l.a_mm += g.range(-1.0, 1.0);
                        l.dalpha_rad += g.range(-0.01, 0.01);
                    }
                    probe.tip_mm[0] += 0.5;
                })
                .unwrap();
            let cal = calibrated_chain(&joints, &tip, &changed).unwrap();
            assert!((cal.base_change.to_homogeneous() - Matrix4::identity()).norm() < 1e-12);
            let axes: Vec<Vector3<Real>> = joints.iter().map(|j| j.axis).collect();
            let chain = Chain::new(&changed);
            for _ in 0..20 {
                let q: Vec<Real> = (0..n).map(|_| g.range(-PI, PI)).collect();
                let d = (Vector3::from(chain.fk(&q))
                    - reference(&cal.origins, &axes, &cal.tip_mm, &q))
                .norm();
                worst_mm = worst_mm.max(d);
            }
            // the unchanged machine gives back the original chain
            let same = calibrated_chain(&joints, &tip, &nominal).unwrap();
            for (a, b) in same.origins.iter().zip(&joints) {
                assert!((a.to_homogeneous() - b.origin.to_homogeneous()).norm() < 1e-11);
            }
            assert!((same.tip_mm - tip).norm() < 1e-11);
        }
        println!("urdf_export: 100 random chains x 20 poses, worst {worst_mm:.3e} mm");
        // 1e-9 mm: the issue's bound; round-off of 8 products of ~300 mm is ~1e-12 mm
        assert!(worst_mm < 1e-9, "{worst_mm}");
    }

    #[test]
    fn base_change_and_joint_count() {
        let joints = vec![
            AxisJoint {
                origin: IsometryMatrix3::translation(0.0, 0.0, 100.0),
                axis: Vector3::z(),
                min_rad: -1.0,
                max_rad: 1.0,
            };
            6
        ];
        let tip = Vector3::new(0.0, 0.0, 10.0);
        let m = chain_geometry(&joints, &tip)
            .unwrap()
            .machine("x", 0.0)
            .unwrap();
        let moved = m
            .with_base(Pose {
                translation_mm: [1.0, 2.0, 3.0],
                rotation_rad: [0.0, 0.0, 0.1],
            })
            .unwrap();
        let cal = calibrated_chain(&joints, &tip, &moved).unwrap();
        let expect = pose_iso(moved.base()) * pose_iso(m.base()).inverse();
        assert!((cal.base_change.to_homogeneous() - expect.to_homogeneous()).norm() < 1e-14);
        assert_eq!(
            calibrated_chain(&joints[..5], &tip, &m),
            Err(ExportError::JointCount {
                machine: 6,
                chain: 5
            })
        );
    }
}
