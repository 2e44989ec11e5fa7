//! The one place that fixes armcal's math conventions: scalar type, units, tolerances, frames.
//!
//! # Units
//! * Lengths are millimetres everywhere (`_mm` in names).
//! * Angles are **radians inside the library** (`_rad`), **degrees on every interface**
//!   (machine files, CSV files, the CLI: `_deg`). Arcseconds (`_arcsec`) appear only in
//!   reports and noise options. Convert with [`deg_to_rad`], [`rad_to_deg`], [`rad_to_arcsec`].
//!
//! # Frames and the link transform (the paper's Eq. 1, 3 and 7)
//! Frame 1 is the arm's base frame (joint 1 turns about Z1). Link *k* (k = 1..6) carries
//! frame *k* to frame *k+1*:
//!
//! ```text
//! L_k(theta_k) = RotZ(theta_k + theta0_k) * TransZ(d_k) * TransY(b_k) * TransX(a_k)
//!                * RotX(alpha_k + dalpha_k)
//! P_ref        = T_base * L_1 * L_2 * ... * L_6 * [p; 1]
//! ```
//!
//! * joint *k* turns about Z_k through the origin of frame *k* (the first factor of L_k);
//!   `d_k, b_k, a_k` are then applied along the axes of frame *k* turned by that rotation
//!   (written X_k', Y_k', Z_k below; `Frames::rot_theta` in [`crate::kinematics`]);
//! * `p` (`[probe] tip_mm`) is the probe-ball centre in frame 7, the frame of the probe;
//! * `T_base` is the pose of frame 1 in the reference (instrument) frame.
//!
//! The paper writes its transform `T(i -> i+1)` with `theta_i` and the structure parameters
//! `d_(i+1), b_(i+1), a_(i+1), alpha_(i+1)`; armcal indexes all of them by the joint, so the
//! paper's `b3, b5, a5` are armcal's `b_2, b_4, a_4`, and the probe's `b7, a7` are the tip
//! `[probe] tip_mm = [a7, 0, b7]` in frame 7 (link 6 has no translation; see
//! `machines/romer-infinite-2.0.toml` for the line-by-line mapping).
//!
//! # The six perpendicularity errors
//! `dalpha_k` is the perpendicularity error between the axis of joint *k* and the next axis
//! (joint *k+1*; for k = 6 the probe axis Z7): the tilt, **about X_(k+1)** (= X_k'), of
//! Z_(k+1) away from Y_k'. With the nominal `alpha_k = -90 deg`, `Z_(k+1) = Y_k'` exactly; a
//! positive `dalpha_k` turns Z_(k+1) from Y_k' towards Z_k (right-hand rule about X_(k+1)):
//! in frame *k* turned by its joint, `Z_(k+1) = (0, cos dalpha_k, sin dalpha_k)`. (With
//! `alpha_k = +90 deg` the nominal Z_(k+1) is -Y_k' and the same positive rotation about
//! X_(k+1) turns it towards -Z_k.)
//!
//! ```text
//!  Schematic side view, not to scale (joints 3 and 5 at 0, so the arm lies in the page):
//!  X1 to the right, Z1 up, Y1 into the page.   o frame origin   (x) axis into the page
//!  (.) axis out of the page   ' axis of frame k turned by joint k (it moves with link k)
//!
//!                     Z3 = Y2': joint 3 turns about arm 1's axis
//!                      ^
//!                     /            arm 2: b_4 along Y4'
//!       frames 3, 4  o--------------------------------+
//!          (elbow)  /(.) Z4 = Y3': the elbow hinge    | a_4 along X4' (elbow offset)
//!                  /                                  |
//!                 /                   frames 5, 6, 7  o-----> Z5 = Y4': joint 5 turns
//!        arm 1:  /                       (wrist)     (x) \     about arm 2's axis
//!     b_2 along /                   Z6 = Y5': the         \
//!          Y2' /                    wrist hinge            \  probe axis Z7 = Y6'
//!             /                                             *  p = probe-ball centre
//!    frame 2 o (x) Z2 = Y1': the shoulder hinge                ([a7, 0, b7] in frame 7)
//!            |
//!            | d_1 along Z1: joint 1 (the base swivel) turns about this vertical
//!    frame 1 o----> X1'
//!   =========+========= base
//!
//!   dalpha_1: Z2 vs Y1'  (joints 1-2, about X2)   dalpha_4: Z5 vs Y4'  (joints 4-5, about X5)
//!   dalpha_2: Z3 vs Y2'  (joints 2-3, about X3)   dalpha_5: Z6 vs Y5'  (joints 5-6, about X6)
//!   dalpha_3: Z4 vs Y3'  (joints 3-4, about X4)   dalpha_6: Z7 vs Y6'  (joint 6 - probe axis,
//!                                                                       about X7)
//! ```
//!
//! The tilt `RotX(dalpha_k)` comes after `TransY(b_k)`: it turns everything beyond the origin
//! of frame *k+1* (the next joint, or the probe), not link *k* itself.
//!
//! The figure `docs/frames.svg` draws the same thing to scale for the ROMER file;
//! `docs/conventions.md` derives the signs. The test `conventions_pin` in
//! `kinematics::fk` checks that a small `dalpha_6` moves the tip by `dalpha_6` times the part
//! of `p` perpendicular to X7, towards `X7 x p`.
//!
//! # Base pose
//! `rotation_deg = [rx, ry, rz]` means `R = RotZ(rz) * RotY(ry) * RotX(rx)` (fixed axes X, then
//! Y, then Z); the base translation is in the reference frame, mm.

/// The scalar type of every computation.
pub type Real = f64;

/// Convert degrees to radians.
///
/// ```
/// use armcal::conventions::deg_to_rad;
/// assert!((deg_to_rad(180.0) - std::f64::consts::PI).abs() < 1e-15);
/// ```
#[inline]
pub fn deg_to_rad(deg: Real) -> Real {
    deg.to_radians()
}

/// Convert radians to degrees.
#[inline]
pub fn rad_to_deg(rad: Real) -> Real {
    rad.to_degrees()
}

/// Arcseconds in one radian: 180 * 3600 / pi.
pub const ARCSEC_PER_RAD: Real = 180.0 * 3600.0 / std::f64::consts::PI;

/// Convert radians to arcseconds.
///
/// ```
/// use armcal::conventions::{rad_to_arcsec, arcsec_to_rad};
/// assert!((rad_to_arcsec(arcsec_to_rad(2.0)) - 2.0).abs() < 1e-12);
/// ```
#[inline]
pub fn rad_to_arcsec(rad: Real) -> Real {
    rad * ARCSEC_PER_RAD
}

/// Convert arcseconds to radians.
#[inline]
pub fn arcsec_to_rad(arcsec: Real) -> Real {
    arcsec / ARCSEC_PER_RAD
}

/// Tolerances used by the numerical algorithms, in one place.
pub mod tol {
    use super::Real;

    /// Relative singular-value threshold below which a direction of a least-squares problem is
    /// treated as undetermined (rank deficiency): `sigma_i < RANK_REL * sigma_max`.
    pub const RANK_REL: Real = 1e-10;

    /// A fit whose relative condition number exceeds this is reported as ill-conditioned
    /// (warnings, not errors).
    pub const ILL_CONDITIONED: Real = 1e8;

    /// Degenerate geometry: a point set whose spread along a needed direction, relative to
    /// its overall size, is below this is rejected (collinear points for a plane, coplanar
    /// points for a free sphere). 1e-9 relative is far below any real measurement noise
    /// (sub-micrometre over a metre) yet far above double-precision round-off (1e-16).
    pub const DEGENERATE_REL: Real = 1e-9;
}

/// The most joints an arm may have: machines have six or seven (`machine::MIN_JOINTS..=
/// MAX_JOINTS`). Joint vectors are slices `&[Real]` of exactly the machine's `dof()` angles,
/// radians, joint 1 first.
pub const MAX_JOINTS: usize = 7;

/// Plausibility limits of a calibration's result: beyond them the result is refused
/// ([`crate::calib::CalibError::Implausible`]) rather than reported, because it says that the
/// data do not fit the model (the wrong nominal machine, points that are not of this
/// procedure, a gross blunder), not that the arm has such errors.
pub mod limits {
    use super::Real;

    /// Largest plausible perpendicularity error, rad (5 deg). Manufactured arms are square to
    /// a few hundredths of a degree (the paper measures 0.03 to 0.09 deg); an estimate of
    /// degrees means the nominal geometry is wrong, and the small-error model with it.
    pub const MAX_DALPHA_RAD: Real = 5.0 * std::f64::consts::PI / 180.0;

    /// Largest plausible residual RMS per coordinate of a calibration, mm (1 mm). An arm CMM
    /// measures to some 0.02 to 0.1 mm; after its six errors are fitted, a millimetre left
    /// between model and measurements means the model does not describe the data.
    pub const MAX_RESIDUAL_RMS_MM: Real = 1.0;
}

/// A number as a message echoes it: its shortest round-trip form when that is short (at most
/// 24 characters: any double of moderate size), else in scientific notation with 7
/// significant digits (a 1e300 angle is `1.000000e300`, not 301 digits). Every message of the
/// library and the adapters that repeats a number goes through this.
///
/// ```
/// use armcal::conventions::echo_num;
/// assert_eq!(echo_num(400.0), "400");
/// assert_eq!(echo_num(1e300), "1.000000e300");
/// ```
pub fn echo_num(v: Real) -> String {
    let s = format!("{v}");
    if s.chars().count() <= 24 {
        s
    } else {
        format!("{v:.6e}")
    }
}
