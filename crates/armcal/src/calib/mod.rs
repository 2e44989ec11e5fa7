//! The paper's calibration, end to end.
//!
//! * [`plan`]: the six two-point-symmetric experiments of the paper's sections 3.1-3.6 as a
//!   list of postures to record.
//! * [`Measurement`]: one recorded point (encoder angles and the reference instrument's reading).
//! * [`paper`]: the paper's closed forms, Eq. (4), (5), (6), and its plane-normal angles,
//!   exactly as published, plus a check that reproduces its printed numbers.
//! * [`model`]: the exact model-based estimator (nonlinear least squares over the six errors and
//!   the unknown pose of the arm in the instrument's frame), with uncertainties.
//! * [`simulate`]: the virtual arm that produces measurement files with known truth.
//! * [`verify`]: the standard-sphere verification of the paper's section 4.2.
//! * [`volume`]: the plan fitted into a reference instrument's measuring volume.
//! * [`design`]: what a plan can tell: each error's lever per experiment, the model method's
//!   uncertainties, predicted and simulated.

pub mod design;
pub mod model;
pub mod paper;
pub mod plan;
pub mod simulate;
pub mod verify;
pub mod volume;

use crate::conventions::Real;
use crate::fit::FitError;
use std::fmt;
use thiserror::Error;

/// One of the six experiments, named after the error the paper's section measures.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Experiment {
    /// Section 3.6: sweep joint 2 with joint 1 at 0 and at 180 deg; angle between plane normals.
    Da1,
    /// Section 3.5: all joints 0; then joints 1 and 5 at 180 deg; Eq. (6).
    Da2,
    /// Section 3.4: sweep joint 4 with joint 3 at 0 and 180 deg; angle between plane normals.
    Da3,
    /// Section 3.3: theta = (0, 90, 0, 0, 0, 0); then joints 3 and 5 at 180 deg; Eq. (5).
    Da4,
    /// Section 3.2: sweep joint 6 with joint 5 at 0 and 180 deg; angle between plane normals.
    Da5,
    /// Section 3.1: joints 5, 6 at 0; then joint 5 at 180 deg; Eq. (4).
    Da6,
}

impl Experiment {
    /// All six, da1 first.
    pub const ALL: [Experiment; 6] = [
        Experiment::Da1,
        Experiment::Da2,
        Experiment::Da3,
        Experiment::Da4,
        Experiment::Da5,
        Experiment::Da6,
    ];

    /// The code used in measurement files: `da1` .. `da6`.
    pub fn code(self) -> &'static str {
        ["da1", "da2", "da3", "da4", "da5", "da6"][self.index()]
    }

    /// Parse a code `da1` .. `da6`.
    pub fn from_code(s: &str) -> Option<Experiment> {
        Experiment::ALL.into_iter().find(|e| e.code() == s)
    }

    /// 0-based index of the error this experiment measures (da1 -> 0).
    pub fn index(self) -> usize {
        match self {
            Experiment::Da1 => 0,
            Experiment::Da2 => 1,
            Experiment::Da3 => 2,
            Experiment::Da4 => 3,
            Experiment::Da5 => 4,
            Experiment::Da6 => 5,
        }
    }

    /// The paper's section.
    pub fn section(self) -> &'static str {
        ["3.6", "3.5", "3.4", "3.3", "3.2", "3.1"][self.index()]
    }

    /// Whether the postures are sweeps of one joint (da1, da3, da5) rather than repeated
    /// readings of one point (da2, da4, da6).
    pub fn is_sweep(self) -> bool {
        matches!(self, Experiment::Da1 | Experiment::Da3 | Experiment::Da5)
    }

    /// The least number of points per posture the estimators need: 3 for a plane, 1 for a point.
    pub fn min_points_per_posture(self) -> usize {
        if self.is_sweep() {
            3
        } else {
            1
        }
    }
}

impl fmt::Display for Experiment {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.code())
    }
}

/// First posture (before the 180 degree turn) or second (after it).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Posture {
    /// Before the turn.
    A,
    /// After the turn.
    B,
}

impl Posture {
    /// `A` or `B`.
    pub fn code(self) -> &'static str {
        match self {
            Posture::A => "A",
            Posture::B => "B",
        }
    }
    /// Parse `A` or `B`.
    pub fn from_code(s: &str) -> Option<Posture> {
        match s {
            "A" => Some(Posture::A),
            "B" => Some(Posture::B),
            _ => None,
        }
    }
}

/// One recorded point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measurement {
    /// Which experiment.
    pub experiment: Experiment,
    /// Which posture.
    pub posture: Posture,
    /// Encoder readings, rad.
    pub joints_rad: [Real; 6],
    /// Probe-ball centre as the reference instrument measured it, mm, instrument frame.
    pub point_mm: [Real; 3],
}

/// Why a calibration step failed.
#[derive(Debug, Error)]
pub enum CalibError {
    /// An experiment has too few points in one posture.
    #[error("experiment {experiment} posture {posture}: {got} point(s), at least {needed} needed")]
    TooFewPoints {
        /// The experiment.
        experiment: Experiment,
        /// `A` or `B`.
        posture: &'static str,
        /// Points found.
        got: usize,
        /// Points needed.
        needed: usize,
    },
    /// A plan posture lies outside the machine's joint range.
    #[error(
        "experiment {experiment}: joint {joint} at {angle_deg} deg is outside its range \
         [{min_deg}, {max_deg}] deg"
    )]
    OutOfRange {
        /// The experiment.
        experiment: Experiment,
        /// Joint number 1..6.
        joint: usize,
        /// Angle asked for, deg.
        angle_deg: Real,
        /// Range, deg.
        min_deg: Real,
        /// Range, deg.
        max_deg: Real,
    },
    /// No posture of an experiment fits the reference instrument's measuring volume.
    #[error("experiment {experiment} (section {}): {detail}", experiment.section())]
    OutsideVolume {
        /// The experiment.
        experiment: Experiment,
        /// What was tried, and how close it came.
        detail: String,
    },
    /// A geometric fit inside an estimator failed.
    #[error("experiment {experiment} posture {posture}: {source}")]
    Fit {
        /// The experiment.
        experiment: Experiment,
        /// `A` or `B`.
        posture: &'static str,
        /// The fit's error.
        #[source]
        source: FitError,
    },
    /// The measurements cannot determine the unknowns.
    #[error(
        "the measurements cannot separate the unknowns: condition number {condition_number:.3e} \
         ({detail})"
    )]
    Unidentifiable {
        /// Condition number of the column-scaled Jacobian.
        condition_number: Real,
        /// Which combination is undetermined.
        detail: String,
    },
    /// The nonlinear solver stopped without converging.
    #[error(
        "the least-squares solver did not converge after {evaluations} evaluations: \
         residual RMS {residual_rms_mm:.4e} mm ({reason})"
    )]
    NotConverged {
        /// Function evaluations.
        evaluations: usize,
        /// Residual RMS at the end, mm.
        residual_rms_mm: Real,
        /// The solver's reason.
        reason: String,
    },
    /// An option is invalid.
    #[error("invalid option: {0}")]
    InvalidOption(String),
    /// The paper's procedure is defined for 6-axis arms only.
    #[error(
        "the paper's two-point procedure is defined for 6-axis arms; this machine has {dof} \
         joints (for any arm: `armcal design` for what to measure, `armcal simulate-artefacts` \
         for a virtual arm's data, `armcal identify` for full identification, `armcal \
         plan-test` for the standards' tests)"
    )]
    NotSixAxis {
        /// The machine's joint count.
        dof: usize,
    },
    /// The machine is invalid.
    #[error(transparent)]
    Machine(#[from] crate::machine::MachineError),
    /// Inverse kinematics failed.
    #[error(transparent)]
    Ik(#[from] crate::kinematics::IkError),
    /// The estimate is beyond a plausibility limit ([`crate::conventions::limits`]): the
    /// data do not fit the model, and the numbers must not be used.
    #[error(
        "implausible calibration: {what} = {value:.4} {unit}, beyond the plausible {limit:.3} \
         {unit} (is the nominal machine the arm that was measured, and are the measurements \
         of this procedure?)"
    )]
    Implausible {
        /// Which quantity, e.g. "|dalpha_3|" or "the residual RMS".
        what: String,
        /// Its value, in `unit` (NaN or infinite if it is not finite).
        value: Real,
        /// The limit, in `unit`.
        limit: Real,
        /// "deg" or "mm".
        unit: &'static str,
    },
}

/// Check an estimate against the plausibility limits of [`crate::conventions::limits`]:
/// every error finite and within `MAX_DALPHA_RAD` and, if given, the residual RMS finite and
/// within `MAX_RESIDUAL_RMS_MM`.
///
/// # Errors
/// [`CalibError::Implausible`] naming the first quantity beyond its limit (errors in deg).
pub fn check_plausible(
    delta_alpha_rad: &[Real; 6],
    residual_rms_mm: Option<Real>,
) -> Result<(), CalibError> {
    use crate::conventions::limits::{MAX_DALPHA_RAD, MAX_RESIDUAL_RMS_MM};
    use crate::conventions::rad_to_deg;
    for (k, d) in delta_alpha_rad.iter().enumerate() {
        if d.is_nan() || d.abs() > MAX_DALPHA_RAD {
            return Err(CalibError::Implausible {
                what: format!("|dalpha_{}|", k + 1),
                value: rad_to_deg(d.abs()),
                limit: rad_to_deg(MAX_DALPHA_RAD),
                unit: "deg",
            });
        }
    }
    if let Some(rms) = residual_rms_mm {
        if rms.is_nan() || rms > MAX_RESIDUAL_RMS_MM {
            return Err(CalibError::Implausible {
                what: "the residual RMS".into(),
                value: rms,
                limit: MAX_RESIDUAL_RMS_MM,
                unit: "mm",
            });
        }
    }
    Ok(())
}

/// Refuse a machine that is not a 6-axis arm (the paper's procedure and estimators).
pub fn require_six_axes(m: &crate::machine::Machine) -> Result<(), CalibError> {
    if m.dof() == 6 {
        Ok(())
    } else {
        Err(CalibError::NotSixAxis { dof: m.dof() })
    }
}

/// The points of one experiment and posture, in file order.
pub fn select(data: &[Measurement], experiment: Experiment, posture: Posture) -> Vec<&Measurement> {
    data.iter()
        .filter(|m| m.experiment == experiment && m.posture == posture)
        .collect()
}

/// Check that every experiment present has enough points in both postures and that all six are
/// present. Returns the counts `[experiment][posture]`.
pub fn check_counts(data: &[Measurement]) -> Result<[[usize; 2]; 6], CalibError> {
    let mut counts = [[0usize; 2]; 6];
    for m in data {
        counts[m.experiment.index()][m.posture as usize] += 1;
    }
    for e in Experiment::ALL {
        for (p, code) in [(Posture::A, "A"), (Posture::B, "B")] {
            let got = counts[e.index()][p as usize];
            let needed = e.min_points_per_posture();
            if got < needed {
                return Err(CalibError::TooFewPoints {
                    experiment: e,
                    posture: code,
                    got,
                    needed,
                });
            }
        }
    }
    Ok(counts)
}
