//! Full kinematic identification of 6- and 7-axis arms from artefacts and reference points.
//!
//! The paper corrects six angles with a reference CMM; an arm owner recalibrates the whole arm
//! with simple artefacts. This module identifies **every** geometric parameter of a
//! [`Machine`] from any mix of
//!
//! * **point** rows: a reference instrument read the probe-ball centre (its frame's pose is
//!   unknown and solved for, unless the artefacts say the instrument frame is the arm's
//!   reference frame);
//! * **nest** rows: the probe ball seated in a fixed nest (cone, socket); the nest's centre is
//!   unknown unless given;
//! * **sphere** rows: the probe ball touching a calibrated sphere; the residual is the distance
//!   to the sphere's (unknown) centre minus `(sphere + ball diameter) / 2`;
//! * **lengths**: calibrated distances between two nest or sphere centres (ball bars, bars of
//!   cones), each one residual `|c_a - c_b| - L`.
//!
//! The unknowns are the link parameters `theta_offset, d, b, a, alpha` (the twist is carried as
//! `dalpha`, so the written machine keeps its nominal `alpha` and shows the change), the probe
//! vector, the base pose, the target centres and the instrument pose. Which of them the data
//! can see is decided from the column-scaled Jacobian ([`observe`]): parameters that add
//! nothing the data resolve are **held at nominal** and named in plain words. The rest are
//! solved by Levenberg-Marquardt with analytic Jacobians ([`solve`]), and their uncertainty
//! comes from the covariance at the solution or by Monte Carlo ([`uncertainty`]).
//! [`simulate`] is the virtual arm that produces such data with known truth.
//!
//! Files are the business of `armcal-io`; everything here takes and returns values.

pub mod design;
mod design_relax;
pub mod model;
pub mod observe;
pub mod placement;
pub mod prior;
pub mod simulate;
pub mod solve;
pub mod uncertainty;
pub mod validate;

mod run;

pub use model::{ParamSelection, Unknown};
pub use prior::PriorOptions;
pub use run::{identify, limits, IdentifyOptions};

use crate::conventions::Real;
use crate::kinematics::Param;
use crate::machine::{Machine, Pose};
use nalgebra::DMatrix;
use thiserror::Error;

/// What an artefact target is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TargetKind {
    /// A nest (cone seat, socket, kinematic seat): the probe-ball centre is the same point in
    /// every seated posture.
    Nest,
    /// A calibrated sphere of this diameter, mm: the probe-ball centre lies on the sphere of
    /// radius `(diameter + ball) / 2` about its centre.
    Sphere {
        /// The sphere's calibrated diameter, mm.
        diameter_mm: Real,
    },
}

/// One nest or sphere.
#[derive(Debug, Clone, PartialEq)]
pub struct Target {
    /// Its name (unique among targets).
    pub name: String,
    /// Nest or sphere.
    pub kind: TargetKind,
    /// Its centre in the arm's reference frame, mm, when known (then it is not solved for).
    pub position_mm: Option<[Real; 3]>,
}

/// A calibrated distance between the centres of two targets.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Length {
    /// Indices of the two targets in [`Artefacts::targets`].
    pub between: [usize; 2],
    /// The calibrated distance, mm.
    pub length_mm: Real,
    /// Its standard uncertainty, mm (the weight of the length in a weighted identification).
    pub std_mm: Real,
}

/// The artefacts the data refer to.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Artefacts {
    /// Nests and spheres.
    pub targets: Vec<Target>,
    /// Calibrated lengths between targets.
    pub lengths: Vec<Length>,
    /// Whether the reference instrument's frame is the arm's reference frame (then its pose
    /// is not solved for).
    pub instrument_is_base: bool,
}

impl Artefacts {
    /// The index of a target by name.
    pub fn target_index(&self, name: &str) -> Option<usize> {
        self.targets.iter().position(|t| t.name == name)
    }
}

/// What one row of identification data says.
#[derive(Debug, Clone, PartialEq)]
pub enum ObsKind {
    /// The reference instrument read the probe-ball centre at `point_mm` (instrument frame).
    Point {
        /// The reading, mm.
        point_mm: [Real; 3],
    },
    /// The probe ball was seated in nest `target` (index into [`Artefacts::targets`]).
    Nest {
        /// The nest.
        target: usize,
    },
    /// The probe ball touched sphere `target`.
    Sphere {
        /// The sphere.
        target: usize,
    },
}

/// One row of identification data: what was observed and the encoder angles, rad.
#[derive(Debug, Clone, PartialEq)]
pub struct Observation {
    /// What the row says.
    pub kind: ObsKind,
    /// Encoder readings, rad, one per joint.
    pub joints_rad: Vec<Real>,
}

/// A data kind, for per-kind statistics.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum DataKind {
    /// Reference-instrument points.
    Point,
    /// Nest seatings.
    Nest,
    /// Sphere touches.
    Sphere,
    /// Calibrated lengths.
    Length,
}

impl DataKind {
    /// `point`, `nest`, `sphere` or `length`.
    pub fn code(self) -> &'static str {
        match self {
            DataKind::Point => "point",
            DataKind::Nest => "nest",
            DataKind::Sphere => "sphere",
            DataKind::Length => "length",
        }
    }
}

/// What is known of the noise, for weighting the rows and for Monte Carlo (one standard
/// deviation each).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NoiseModel {
    /// Per-axis noise of the reference instrument's readings and of seating or probing the
    /// ball (nest and sphere rows), mm.
    pub instrument_mm: Real,
    /// Encoder noise per joint, arcsec.
    pub encoder_arcsec: Real,
}

/// The noise of one group of rows (a data kind, or the calibrated lengths).
#[derive(Debug, Clone, PartialEq)]
pub struct KindNoise {
    /// The data kind.
    pub kind: DataKind,
    /// Residual components of the group.
    pub components: usize,
    /// Per-axis probing noise the rows were weighted by, mm (`None` for the lengths, which are
    /// weighted by their own `std_mm`).
    pub sigma_mm: Option<Real>,
    /// Redundancy: components less the unknowns' worth the group determines.
    pub redundancy: Real,
    /// The group's whitened sum of squares over its redundancy.
    pub chi2_per_dof: Real,
}

/// The noise the rows were weighted by.
#[derive(Debug, Clone, PartialEq)]
pub struct NoiseReport {
    /// Given by the user (a noise model) rather than estimated from the residuals.
    pub given: bool,
    /// Every group of rows present.
    pub kinds: Vec<KindNoise>,
    /// Encoder noise, arcsec (0 when estimated: the probing noise takes it up).
    pub encoder_arcsec: Real,
    /// The data's whitened sum of squares over their redundancy.
    pub chi2_per_dof: Real,
    /// What the covariance was multiplied by: chi2/dof where a given noise model disagrees
    /// with the residuals, else 1.
    pub covariance_scale: Real,
    /// Solutions made to estimate the noise.
    pub rounds: usize,
    /// The scale of the prior's tolerances the solution used (estimated from the data unless
    /// fixed by the options).
    pub prior_scale: Real,
}

/// A row the robust weights down-weighted.
#[derive(Debug, Clone, PartialEq)]
pub struct DownWeighted {
    /// Index into the data.
    pub index: usize,
    /// Its weight (1: full), on its squared residual.
    pub weight: Real,
    /// How far out it was, in standard deviations per axis of its kind's bulk.
    pub sigma: Real,
}

/// A row the screening found beyond its threshold.
#[derive(Debug, Clone, PartialEq)]
pub struct BadRow {
    /// Index into the data.
    pub index: usize,
    /// The row's target, if a nest or sphere row.
    pub target: Option<usize>,
    /// Its residual, mm (3-D distance, or a sphere's radial one).
    pub residual_mm: Real,
    /// Per-axis residual in robust standard deviations of its kind.
    pub standardized: Real,
    /// A nest the row fits far better (mislabelled?).
    pub better_target: Option<usize>,
    /// Its distance from that nest's centre, mm.
    pub better_mm: Option<Real>,
}

/// One identified parameter.
#[derive(Debug, Clone, PartialEq)]
pub struct ParamReport {
    /// What it is.
    pub unknown: Unknown,
    /// Its name with unit, e.g. `b_2_mm`, `theta_offset_3_rad`, `nest_hole_0_x_mm`.
    pub name: String,
    /// Value in the nominal machine (or the start value of an artefact unknown), mm or rad.
    pub nominal: Real,
    /// Identified value, mm or rad.
    pub value: Real,
    /// Standard uncertainty from the covariance, mm or rad; `None` when held.
    pub std: Option<Real>,
    /// Whether it was held at its nominal value (an exact gauge freedom, or an artefact
    /// unknown the data cannot see).
    pub held: bool,
    /// The prior's tolerance (one standard deviation, mm or rad) of a free machine parameter.
    pub prior_std: Option<Real>,
    /// Monte Carlo standard uncertainty and 95 % interval `(std, lo, hi)`, if run.
    pub monte_carlo: Option<(Real, Real, Real)>,
}

/// Residual statistics of one group of rows.
#[derive(Debug, Clone, PartialEq)]
pub struct ResidualGroup {
    /// A data kind code or a target name.
    pub name: String,
    /// Rows in the group.
    pub rows: usize,
    /// RMS of the residual's length per row (3-D distance for points and nests, signed
    /// distance for spheres and lengths), mm.
    pub rms_mm: Real,
    /// The largest residual length, mm.
    pub max_mm: Real,
}

/// One row's residual, for the worst-rows list.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RowResidual {
    /// Index of the observation in the input (or, for lengths, `n_observations + index`).
    pub index: usize,
    /// The data kind.
    pub kind: DataKind,
    /// Length of its residual, mm.
    pub residual_mm: Real,
}

/// Why the solver stopped.
#[derive(Debug, Clone, PartialEq)]
pub struct SolverReport {
    /// Iterations (accepted or rejected steps).
    pub iterations: usize,
    /// Residual and Jacobian evaluations.
    pub evaluations: usize,
    /// Whether it met a convergence criterion.
    pub converged: bool,
    /// Why it stopped, for a person.
    pub reason: String,
}

/// The result of an identification.
#[derive(Debug, Clone)]
pub struct Identification {
    /// The identified machine (nominal values where held).
    pub machine: Machine,
    /// Every unknown, free and held, in a fixed order.
    pub params: Vec<ParamReport>,
    /// The instrument pose (arm reference frame in the instrument frame), if solved for.
    pub instrument: Option<Pose>,
    /// The fitted centre of every target, mm (given ones as given).
    pub target_centres_mm: Vec<[Real; 3]>,
    /// What the data cannot see, in plain words.
    pub unidentifiable: Vec<String>,
    /// The held unknowns with the kept ones whose combination has the same effect
    /// (`J_h = sum k_i J_i`): what the words of `unidentifiable` say, as numbers.
    pub held: Vec<observe::Held>,
    /// Singular values of the column-scaled Jacobian of the free unknowns at the solution,
    /// largest first (dimensionless).
    pub singular_values: Vec<Real>,
    /// Singular values of the column-scaled Jacobian of all candidate unknowns at the start,
    /// largest first: the zeros are what was held.
    pub candidate_singular_values: Vec<Real>,
    /// Condition number of the column-scaled Jacobian of the free unknowns.
    pub condition_number: Real,
    /// Observability index O1 of Borm and Menq: the geometric mean of the scaled singular
    /// values over the square root of the number of residuals (larger is better).
    pub observability_index: Real,
    /// The solver's report.
    pub solver: SolverReport,
    /// Residual statistics per data kind.
    pub residuals_by_kind: Vec<ResidualGroup>,
    /// Residual statistics per target (and per point label `instrument`).
    pub residuals_by_target: Vec<ResidualGroup>,
    /// The worst rows, largest residual first.
    pub worst_rows: Vec<RowResidual>,
    /// Every row's residual length, mm, in the data's order, then one per calibrated length
    /// (the sphere rows' and the lengths' absolute values): the report's per-row plot.
    pub row_residuals_mm: Vec<Real>,
    /// RMS of all residual components, mm.
    pub residual_rms_mm: Real,
    /// With a noise model: the whitened sum of squares per degree of freedom.
    pub chi2_per_dof: Option<Real>,
    /// Residuals minus free unknowns.
    pub dof: usize,
    /// The largest standard uncertainty of a measured point over postures spread across the
    /// joint ranges, mm (along the worst direction).
    pub point_std_mm: Real,
    /// The largest standard uncertainty of a measured 500 mm length over such postures, mm.
    pub length_500_std_mm: Real,
    /// Things a person should know.
    pub warnings: Vec<String>,
    /// The rows the robust weights down-weighted (`robust`), in data order.
    pub down_weighted: Vec<DownWeighted>,
    /// The noise the rows were weighted by: given, or estimated per data kind.
    pub noise: NoiseReport,
    /// The free unknowns, in the order of [`Identification::covariance`].
    pub free: Vec<Unknown>,
    /// The covariance of the free unknowns (mm and rad, in the order of `free`): the
    /// posterior covariance of the estimate, so that a lab can propagate it to its own task.
    pub covariance: DMatrix<Real>,
}

impl Identification {
    /// The report of a machine parameter, if it was a candidate.
    pub fn param(&self, p: Param) -> Option<&ParamReport> {
        self.params
            .iter()
            .find(|r| r.unknown == Unknown::Machine(p))
    }
}

/// Why an identification failed.
#[derive(Debug, Error)]
pub enum IdentifyError {
    /// The data or the artefacts are inconsistent (a row's target is of the wrong kind, a
    /// joint vector of the wrong length, too few rows).
    #[error("{0}")]
    BadData(String),
    /// An option is invalid.
    #[error("invalid option: {0}")]
    InvalidOption(String),
    /// Rows beyond the screening threshold (the run is refused; `robust` down-weights them).
    #[error("{}", bad_rows_text(.0))]
    BadRows(Vec<BadRow>),
    /// The solver did not converge.
    #[error(
        "the identification did not converge after {iterations} iterations: residual RMS \
         {residual_rms_mm:.4e} mm ({reason})"
    )]
    NotConverged {
        /// Iterations done.
        iterations: usize,
        /// Residual RMS at the end, mm.
        residual_rms_mm: Real,
        /// Why it stopped.
        reason: String,
    },
    /// The result is not believable (the wrong machine, garbage data).
    #[error(
        "the identification result is implausible: {what} (residual RMS {residual_rms_mm:.4e} \
         mm); check that the data belong to this machine and these artefacts"
    )]
    Implausible {
        /// What is implausible.
        what: String,
        /// Residual RMS, mm.
        residual_rms_mm: Real,
    },
    /// The data determine none of the chosen parameters.
    #[error("the data determine none of the selected parameters: {0}")]
    NothingIdentifiable(String),
    /// The machine is invalid after the update.
    #[error(transparent)]
    Machine(#[from] crate::machine::MachineError),
    /// Inverse kinematics failed (simulation, Monte Carlo).
    #[error(transparent)]
    Ik(#[from] crate::kinematics::IkError),
}

/// The checks every row of data passes (identification and validation alike): the machine's
/// joint count, finite angles and points, a known target of the row's kind. `i` is the
/// row's index (said 1-based). Returns the row's target, `None` for a point row.
pub(crate) fn check_row(
    i: usize,
    o: &Observation,
    dof: usize,
    artefacts: &Artefacts,
) -> Result<Option<usize>, IdentifyError> {
    let bad = |m: String| IdentifyError::BadData(m);
    if o.joints_rad.len() != dof {
        return Err(bad(format!(
            "row {}: {} joint angles for a {dof}-joint machine",
            i + 1,
            o.joints_rad.len()
        )));
    }
    if o.joints_rad.iter().any(|v| !v.is_finite()) {
        return Err(bad(format!("row {}: a joint angle is not finite", i + 1)));
    }
    let (t, want_nest) = match o.kind {
        ObsKind::Point { point_mm } => {
            if point_mm.iter().any(|v| !v.is_finite()) {
                return Err(bad(format!("row {}: the point is not finite", i + 1)));
            }
            return Ok(None);
        }
        ObsKind::Nest { target } => (target, true),
        ObsKind::Sphere { target } => (target, false),
    };
    let Some(tg) = artefacts.targets.get(t) else {
        return Err(bad(format!("row {}: unknown target {t}", i + 1)));
    };
    let is_nest = matches!(tg.kind, TargetKind::Nest);
    if is_nest != want_nest {
        return Err(bad(format!(
            "row {}: target `{}` is a {} but the row says {}",
            i + 1,
            tg.name,
            if is_nest { "nest" } else { "sphere" },
            if want_nest { "nest" } else { "sphere" }
        )));
    }
    Ok(Some(t))
}

/// The text of [`IdentifyError::BadRows`] with row numbers (a reader of files names the file
/// and line instead).
fn bad_rows_text(rows: &[BadRow]) -> String {
    let list: Vec<String> = rows
        .iter()
        .take(10)
        .map(|b| {
            format!(
                "row {} ({:.3} mm, {:.1} sigma)",
                b.index + 1,
                b.residual_mm,
                b.standardized
            )
        })
        .collect();
    format!(
        "{} row(s) beyond the screening threshold (outliers or mislabelled rows): {}{}; check \
         them, remove them, or give --robust to down-weight them",
        rows.len(),
        list.join(", "),
        if rows.len() > 10 { ", ..." } else { "" }
    )
}
