//! The arm's geometry: six or seven links, the base pose and the probe, validated on
//! construction.
//!
//! A [`Machine`] is what a machine file describes (see `armcal-io` for the TOML adapter).
//! Internally angles are radians; the constructors from degrees exist because every interface
//! speaks degrees. See [`crate::conventions`] for the link transform.

use crate::conventions::{deg_to_rad, echo_num, rad_to_deg, Real};
use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use thiserror::Error;

/// Why a machine description is invalid.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum MachineError {
    /// A number is NaN or infinite.
    #[error("{what} is not a finite number ({})", echo_num(*value))]
    NonFinite {
        /// Which value, e.g. `link 3 d_mm`.
        what: String,
        /// The offending value.
        value: Real,
    },
    /// A joint range is empty or inverted.
    #[error("link {link}: min_deg ({}) is greater than max_deg ({})", echo_num(*min_deg), echo_num(*max_deg))]
    InvertedRange {
        /// Link (joint) number, 1-based.
        link: usize,
        /// The lower limit, degrees.
        min_deg: Real,
        /// The upper limit, degrees.
        max_deg: Real,
    },
    /// A probe ball cannot have a negative diameter.
    #[error("probe ball_diameter_mm must be >= 0, got {}", echo_num(*.0))]
    NegativeBall(Real),
    /// armcal models arms of [`MIN_JOINTS`]..=[`MAX_JOINTS`] revolute joints.
    #[error("a machine has {MIN_JOINTS} or {MAX_JOINTS} joints ([[link]] tables), got {0}")]
    JointCount(usize),
    /// A procedure sweep span is empty or leaves the joint's range.
    #[error(
        "link {link}: sweep_deg [{}, {}] must be ordered (lower first) and lie inside the \
         joint range [{}, {}]",
        echo_num(*lo_deg), echo_num(*hi_deg), echo_num(*min_deg), echo_num(*max_deg)
    )]
    SweepOutsideRange {
        /// Link (joint) number, 1-based.
        link: usize,
        /// The span's lower end, deg.
        lo_deg: Real,
        /// The span's upper end, deg.
        hi_deg: Real,
        /// The joint's lower limit, deg.
        min_deg: Real,
        /// The joint's upper limit, deg.
        max_deg: Real,
    },
    /// The number of sweep spans is not the number of joints.
    #[error("{got} sweep spans for a machine of {dof} joints")]
    SweepCount {
        /// Spans given.
        got: usize,
        /// Joints of the machine.
        dof: usize,
    },
    /// A length or a joint limit is beyond what any arm has (see [`limits`]).
    #[error("{what} = {} is implausible: its magnitude must be at most {}", echo_num(*value), echo_num(*limit))]
    Implausible {
        /// Which value, e.g. `link 3 d_mm`.
        what: String,
        /// The offending value (mm or deg, as named).
        value: Real,
        /// The limit, same unit.
        limit: Real,
    },
}

/// The fewest joints a machine may have.
pub const MIN_JOINTS: usize = 6;
/// The most joints a machine may have (7-axis arm CMMs and robots).
pub const MAX_JOINTS: usize = crate::conventions::MAX_JOINTS;

/// Plausibility limits of a machine description, so that garbage (a length of 1e308 mm) is
/// refused before it turns into NaN coordinates.
pub mod limits {
    use crate::conventions::Real;
    /// Largest magnitude of any length (link offsets, probe, base translation): 100 m, far
    /// beyond any arm or robot and far below where double-precision products overflow.
    pub const LENGTH_MM: Real = 1e5;
    /// Largest magnitude of a joint limit or offset: 10 turns.
    pub const ANGLE_DEG: Real = 3600.0;
}

/// The constant geometry of one link (the factors of `L_k` other than the joint angle).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Link {
    /// Zero offset added to the encoder reading, rad.
    pub theta_offset_rad: Real,
    /// Offset along Z_k, mm.
    pub d_mm: Real,
    /// Offset along Y_k (after the joint rotation), mm.
    pub b_mm: Real,
    /// Offset along X_k (after the joint rotation), mm.
    pub a_mm: Real,
    /// Nominal twist about X, rad (-pi/2 for perpendicular successive axes).
    pub alpha_rad: Real,
    /// Perpendicularity error, rad (added to `alpha_rad`).
    pub dalpha_rad: Real,
    /// Lower joint limit, rad.
    pub min_rad: Real,
    /// Upper joint limit, rad.
    pub max_rad: Real,
}

impl Link {
    /// A link from values in degrees and millimetres, as machine files write them.
    #[allow(clippy::too_many_arguments)]
    pub fn from_deg(
        theta_offset_deg: Real,
        d_mm: Real,
        b_mm: Real,
        a_mm: Real,
        alpha_deg: Real,
        dalpha_deg: Real,
        min_deg: Real,
        max_deg: Real,
    ) -> Self {
        Link {
            theta_offset_rad: deg_to_rad(theta_offset_deg),
            d_mm,
            b_mm,
            a_mm,
            alpha_rad: deg_to_rad(alpha_deg),
            dalpha_rad: deg_to_rad(dalpha_deg),
            min_rad: deg_to_rad(min_deg),
            max_rad: deg_to_rad(max_deg),
        }
    }

    /// The joint range in degrees `(min, max)`.
    pub fn range_deg(&self) -> (Real, Real) {
        (rad_to_deg(self.min_rad), rad_to_deg(self.max_rad))
    }

    /// Whether a joint angle (rad) lies inside the range (inclusive).
    pub fn in_range(&self, theta_rad: Real) -> bool {
        theta_rad >= self.min_rad && theta_rad <= self.max_rad
    }
}

/// A rigid pose: rotation `R = RotZ(rz) RotY(ry) RotX(rx)` then translation, as in machine files.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    /// Translation, mm, in the parent (reference) frame.
    pub translation_mm: [Real; 3],
    /// Fixed-axis angles `[rx, ry, rz]`, rad.
    pub rotation_rad: [Real; 3],
}

impl Default for Pose {
    fn default() -> Self {
        Pose::IDENTITY
    }
}

impl Pose {
    /// The identity pose.
    pub const IDENTITY: Pose = Pose {
        translation_mm: [0.0; 3],
        rotation_rad: [0.0; 3],
    };

    /// A pose from mm and degrees.
    pub fn from_deg(translation_mm: [Real; 3], rotation_deg: [Real; 3]) -> Self {
        Pose {
            translation_mm,
            rotation_rad: rotation_deg.map(deg_to_rad),
        }
    }

    /// Rotation angles in degrees `[rx, ry, rz]`.
    pub fn rotation_deg(&self) -> [Real; 3] {
        self.rotation_rad.map(rad_to_deg)
    }

    /// The rotation matrix `RotZ(rz) RotY(ry) RotX(rx)`.
    pub fn rotation(&self) -> Matrix3<Real> {
        let [rx, ry, rz] = self.rotation_rad;
        *(Rotation3::from_axis_angle(&Vector3::z_axis(), rz)
            * Rotation3::from_axis_angle(&Vector3::y_axis(), ry)
            * Rotation3::from_axis_angle(&Vector3::x_axis(), rx))
        .matrix()
    }

    /// As an nalgebra isometry.
    pub fn isometry(&self) -> Isometry3<Real> {
        let rot = Rotation3::from_matrix_unchecked(self.rotation());
        Isometry3::from_parts(
            Translation3::from(Vector3::from(self.translation_mm)),
            UnitQuaternion::from_rotation_matrix(&rot),
        )
    }

    /// The pose whose rotation is `m` (a proper rotation) and translation `t`.
    pub fn from_matrix(m: &Matrix3<Real>, t: &Vector3<Real>) -> Self {
        // R = Rz(rz) Ry(ry) Rx(rx): m[(2,0)] = -sin(ry)
        let ry = (-m[(2, 0)]).clamp(-1.0, 1.0).asin();
        let (rx, rz) = if m[(2, 0)].abs() < 1.0 - 1e-12 {
            (m[(2, 1)].atan2(m[(2, 2)]), m[(1, 0)].atan2(m[(0, 0)]))
        } else {
            // gimbal lock: put everything into rz
            (0.0, (-m[(0, 1)]).atan2(m[(1, 1)]))
        };
        Pose {
            translation_mm: [t.x, t.y, t.z],
            rotation_rad: [rx, ry, rz],
        }
    }
}

/// The probe: the ball centre in frame 7 and the ball size.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Probe {
    /// Probe-ball centre in frame 7, mm.
    pub tip_mm: [Real; 3],
    /// Probe-ball diameter, mm.
    pub ball_diameter_mm: Real,
}

/// A validated arm description.
#[derive(Debug, Clone, PartialEq)]
pub struct Machine {
    name: String,
    base: Pose,
    links: Vec<Link>,
    probe: Probe,
    /// Per joint, the span the two-point procedure sweeps it over (rad), if the machine file
    /// gives one (`sweep_deg`); `None`: the plan sweeps the joint's range less a margin.
    sweeps_rad: Vec<Option<[Real; 2]>>,
}

fn check_finite(what: impl FnOnce() -> String, v: Real) -> Result<(), MachineError> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(MachineError::NonFinite {
            what: what(),
            value: v,
        })
    }
}

impl Machine {
    /// Build a machine, checking that it has six or seven links, that every number is finite
    /// and plausible ([`limits`]) and that every range is ordered.
    pub fn new(
        name: impl Into<String>,
        base: Pose,
        links: impl Into<Vec<Link>>,
        probe: Probe,
    ) -> Result<Self, MachineError> {
        let links: Vec<Link> = links.into();
        if !(MIN_JOINTS..=MAX_JOINTS).contains(&links.len()) {
            return Err(MachineError::JointCount(links.len()));
        }
        let length = |what: &dyn Fn() -> String, v: Real| -> Result<(), MachineError> {
            check_finite(what, v)?;
            if v.abs() > limits::LENGTH_MM {
                return Err(MachineError::Implausible {
                    what: what(),
                    value: v,
                    limit: limits::LENGTH_MM,
                });
            }
            Ok(())
        };
        let angle = |what: &dyn Fn() -> String, v_rad: Real| -> Result<(), MachineError> {
            check_finite(what, v_rad)?;
            let deg = rad_to_deg(v_rad);
            if deg.abs() > limits::ANGLE_DEG {
                return Err(MachineError::Implausible {
                    what: what(),
                    value: deg,
                    limit: limits::ANGLE_DEG,
                });
            }
            Ok(())
        };
        for (i, t) in base.translation_mm.iter().enumerate() {
            length(&|| format!("base translation_mm[{i}]"), *t)?;
        }
        for (i, r) in base.rotation_rad.iter().enumerate() {
            angle(&|| format!("base rotation_deg[{i}]"), *r)?;
        }
        for (k, l) in links.iter().enumerate() {
            let n = k + 1;
            for (key, v) in [("d_mm", l.d_mm), ("b_mm", l.b_mm), ("a_mm", l.a_mm)] {
                length(&|| format!("link {n} {key}"), v)?;
            }
            let angles = [
                ("theta_offset_deg", l.theta_offset_rad),
                ("alpha_deg", l.alpha_rad),
                ("dalpha_deg", l.dalpha_rad),
                ("min_deg", l.min_rad),
                ("max_deg", l.max_rad),
            ];
            for (key, v) in angles {
                angle(&|| format!("link {n} {key}"), v)?;
            }
            if l.min_rad > l.max_rad {
                return Err(MachineError::InvertedRange {
                    link: n,
                    min_deg: rad_to_deg(l.min_rad),
                    max_deg: rad_to_deg(l.max_rad),
                });
            }
        }
        for (i, t) in probe.tip_mm.iter().enumerate() {
            length(&|| format!("probe tip_mm[{i}]"), *t)?;
        }
        length(&|| "probe ball_diameter_mm".into(), probe.ball_diameter_mm)?;
        if probe.ball_diameter_mm < 0.0 {
            return Err(MachineError::NegativeBall(probe.ball_diameter_mm));
        }
        let sweeps_rad = vec![None; links.len()];
        Ok(Machine {
            name: name.into(),
            base,
            links,
            probe,
            sweeps_rad,
        })
    }

    /// The arm's name.
    pub fn name(&self) -> &str {
        &self.name
    }
    /// The base pose in the reference frame.
    pub fn base(&self) -> &Pose {
        &self.base
    }
    /// The links, joint 1 first (six or seven).
    pub fn links(&self) -> &[Link] {
        &self.links
    }
    /// The number of joints (6 or 7).
    pub fn dof(&self) -> usize {
        self.links.len()
    }
    /// The probe.
    pub fn probe(&self) -> &Probe {
        &self.probe
    }

    /// The perpendicularity errors `dalpha_1..N`, rad, joint 1 first.
    pub fn dalpha_rad(&self) -> Vec<Real> {
        self.links.iter().map(|l| l.dalpha_rad).collect()
    }

    /// The first six perpendicularity errors, rad: the paper's `da1..da6`.
    pub fn dalpha6_rad(&self) -> [Real; 6] {
        std::array::from_fn(|k| self.links[k].dalpha_rad)
    }

    /// A copy whose first `dalpha_rad.len()` perpendicularity errors are replaced (rad).
    /// Always valid if finite.
    pub fn with_dalpha_rad(&self, dalpha_rad: &[Real]) -> Result<Self, MachineError> {
        let mut links = self.links.clone();
        for (l, d) in links.iter_mut().zip(dalpha_rad) {
            l.dalpha_rad = *d;
        }
        Machine::new(self.name.clone(), self.base, links, self.probe)?.keeping_sweeps(self)
    }

    /// A copy with another base pose.
    pub fn with_base(&self, base: Pose) -> Result<Self, MachineError> {
        Machine::new(self.name.clone(), base, self.links.clone(), self.probe)?.keeping_sweeps(self)
    }

    /// The sweep spans of `other` carried over (checked against this machine's ranges).
    fn keeping_sweeps(mut self, other: &Machine) -> Result<Self, MachineError> {
        self.set_sweeps_rad(other.sweeps_rad.clone())?;
        Ok(self)
    }

    fn set_sweeps_rad(&mut self, spans_rad: Vec<Option<[Real; 2]>>) -> Result<(), MachineError> {
        if spans_rad.len() != self.dof() {
            return Err(MachineError::SweepCount {
                got: spans_rad.len(),
                dof: self.dof(),
            });
        }
        for (k, s) in spans_rad.iter().enumerate() {
            if let Some([lo, hi]) = *s {
                let l = &self.links[k];
                // NaN fails every comparison, so it is refused here too
                if !(lo < hi && l.in_range(lo) && l.in_range(hi)) {
                    let (min_deg, max_deg) = l.range_deg();
                    return Err(MachineError::SweepOutsideRange {
                        link: k + 1,
                        lo_deg: rad_to_deg(lo),
                        hi_deg: rad_to_deg(hi),
                        min_deg,
                        max_deg,
                    });
                }
            }
        }
        self.sweeps_rad = spans_rad;
        Ok(())
    }

    /// A copy with a sweep span per joint (deg, `None` for a joint without one): the spans
    /// the two-point procedure sweeps the joints over (a machine file's `sweep_deg`).
    ///
    /// # Errors
    /// [`MachineError::SweepCount`] unless there is one entry per joint;
    /// [`MachineError::SweepOutsideRange`] for a span that is not finite, not ordered or not
    /// inside its joint's range.
    pub fn with_sweeps_deg(&self, sweeps_deg: &[Option<[Real; 2]>]) -> Result<Self, MachineError> {
        let mut out = self.clone();
        out.set_sweeps_rad(
            sweeps_deg
                .iter()
                .map(|s| s.map(|v| v.map(deg_to_rad)))
                .collect(),
        )?;
        Ok(out)
    }

    /// The procedure's sweep span of joint `joint` (1-based), rad, if the machine gives one.
    pub fn sweep_rad(&self, joint: usize) -> Option<[Real; 2]> {
        self.sweeps_rad
            .get(joint.wrapping_sub(1))
            .copied()
            .flatten()
    }

    /// The procedure's sweep span of joint `joint` (1-based), deg, if the machine gives one.
    pub fn sweep_deg(&self, joint: usize) -> Option<[Real; 2]> {
        self.sweep_rad(joint).map(|s| s.map(rad_to_deg))
    }

    /// A copy with another name.
    pub fn with_name(&self, name: impl Into<String>) -> Self {
        let mut m = self.clone();
        m.name = name.into();
        m
    }

    /// A copy whose geometry is changed by `f`, validated again.
    pub fn modified(&self, f: impl FnOnce(&mut [Link], &mut Probe)) -> Result<Self, MachineError> {
        let mut links = self.links.clone();
        let mut probe = self.probe;
        f(&mut links, &mut probe);
        Machine::new(self.name.clone(), self.base, links, probe)?.keeping_sweeps(self)
    }

    /// Check that joint angles (rad) lie inside the machine's ranges; the first joint out of
    /// range is returned as `(joint number 1..N, angle_deg, min_deg, max_deg)`. Only the
    /// first `dof()` angles are looked at.
    pub fn check_range(&self, joints_rad: &[Real]) -> Result<(), (usize, Real, Real, Real)> {
        for (k, (l, t)) in self.links.iter().zip(joints_rad).enumerate() {
            if !l.in_range(*t) {
                let (lo, hi) = l.range_deg();
                return Err((k + 1, rad_to_deg(*t), lo, hi));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn link() -> Link {
        Link::from_deg(0.0, 0.0, 100.0, 0.0, -90.0, 0.0, -180.0, 180.0)
    }
    fn probe() -> Probe {
        Probe {
            tip_mm: [0.0, 0.0, 100.0],
            ball_diameter_mm: 6.0,
        }
    }

    #[test]
    fn rejects_nan_and_inverted_ranges() {
        let mut links = [link(); 6];
        links[2].d_mm = 1e308;
        let e = Machine::new("x", Pose::IDENTITY, links, probe()).unwrap_err();
        assert!(matches!(e, MachineError::Implausible { ref what, .. } if what == "link 3 d_mm"));
        assert!(Machine::new("x", Pose::IDENTITY, [link(); 5], probe()).is_err());
        assert!(Machine::new("x", Pose::IDENTITY, [link(); 8], probe()).is_err());
        assert!(Machine::new("x", Pose::IDENTITY, [link(); 7], probe()).is_ok());
        let mut links = [link(); 6];
        links[2].d_mm = Real::NAN;
        let e = Machine::new("x", Pose::IDENTITY, links, probe()).unwrap_err();
        assert!(matches!(e, MachineError::NonFinite { ref what, .. } if what == "link 3 d_mm"));
        let mut links = [link(); 6];
        links[4] = Link::from_deg(0.0, 0.0, 0.0, 0.0, -90.0, 0.0, 10.0, -10.0);
        let e = Machine::new("x", Pose::IDENTITY, links, probe()).unwrap_err();
        assert!(matches!(e, MachineError::InvertedRange { link: 5, .. }));
        let mut p = probe();
        p.ball_diameter_mm = -1.0;
        assert!(Machine::new("x", Pose::IDENTITY, [link(); 6], p).is_err());
    }

    /// `rotation_deg = [rx, ry, rz]` means R = RotZ(rz) RotY(ry) RotX(rx): checked against the
    /// three elementary matrices written out by hand.
    #[test]
    fn base_rotation_order_is_z_y_x() {
        let (rx, ry, rz) = (0.3_f64, -0.5_f64, 1.2_f64);
        let (cx, sx, cy, sy, cz, sz) = (rx.cos(), rx.sin(), ry.cos(), ry.sin(), rz.cos(), rz.sin());
        let mx = Matrix3::new(1.0, 0.0, 0.0, 0.0, cx, -sx, 0.0, sx, cx);
        let my = Matrix3::new(cy, 0.0, sy, 0.0, 1.0, 0.0, -sy, 0.0, cy);
        let mz = Matrix3::new(cz, -sz, 0.0, sz, cz, 0.0, 0.0, 0.0, 1.0);
        let p = Pose {
            translation_mm: [0.0; 3],
            rotation_rad: [rx, ry, rz],
        };
        assert!((p.rotation() - mz * my * mx).norm() < 1e-15);
        // and not another order
        assert!((p.rotation() - mx * my * mz).norm() > 0.1);
    }

    #[test]
    fn pose_matrix_round_trip() {
        let p = Pose::from_deg([1.0, 2.0, 3.0], [10.0, -35.0, 120.0]);
        let m = p.rotation();
        // proper rotation
        assert!((m.determinant() - 1.0).abs() < 1e-14);
        let q = Pose::from_matrix(&m, &Vector3::new(1.0, 2.0, 3.0));
        for i in 0..3 {
            assert!((q.rotation_rad[i] - p.rotation_rad[i]).abs() < 1e-13);
        }
        // R = Rz Ry Rx: rotating X by a pure rz turns it towards Y
        let z = Pose::from_deg([0.0; 3], [0.0, 0.0, 90.0]).rotation();
        let x = z * Vector3::x();
        assert!((x - Vector3::y()).norm() < 1e-15);
    }
}
