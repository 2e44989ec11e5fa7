//! Judging an identified machine on data it did not see (`armcal validate`).
//!
//! The data are nest and sphere rows (and the calibrated lengths between their targets) from
//! positions the identification may never have seen. Everything below comes from the data's
//! own rows through the judged machine's forward kinematics, never from the training's fitted
//! centres.
//!
//! # The figures
//!
//! Per target, with `p_i = FK(q_i)` the predicted ball centres of its `n` rows:
//!
//! * **nest**: the centre `c` is the mean of the `p_i`; the spread is the RMS and the largest
//!   of `|p_i - c|`;
//! * **sphere**: the centre `c` is the least-squares centre of the `p_i` on a sphere of the
//!   known radius `rho = (D + ball) / 2`; the spread is the RMS and the largest of the radial
//!   deviations `| |p_i - c| - rho |`.
//!
//! Per calibrated length between two targets that have rows: the distance `|c_a - c_b|`, its
//! error against the certificate's `L`, `err = |c_a - c_b| - L`, its predicted standard
//! uncertainty and `z = err / std`.
//!
//! # The predicted uncertainty
//!
//! A held-out position is an extrapolation: what the identification knows there is what its
//! parameters carry over, plus what its model could not follow. The prediction is the sum of
//! two independent parts.
//!
//! **(a) The parameters.** The result's covariance `C` of the free machine parameters (the
//! block of the machine's rows and columns: the target centres and instrument unknowns of the
//! training are marginalised out, which for a Gaussian is taking the block) goes through the
//! parameter Jacobian of the forward kinematics at the validation rows,
//! `J_i = dFK(q_i)/dtheta` ([`crate::kinematics::param_column`]). A centre is a linear
//! function of its rows, `dc = sum_i G_i dp_i` (`G_i = I/n` for a nest; for a sphere
//! `G_i = H^-1 u_i u_i^T` with `u_i` the unit normal at row `i` and `H = sum u_i u_i^T`), so
//! `dc = A dtheta` with `A = sum_i G_i J_i` and `Cov_a(c) = A C A^T`; a length
//! `|c_a - c_b|` moves by `g^T dtheta`, `g = e^T (A_a - A_b)`, `e` the unit vector from `c_b`
//! to `c_a`, so `var_a = g^T C g`. When a weighted identification's residuals exceed its
//! noise model (chi2/dof `k > 1`) and its covariance was computed from the statement alone,
//! `C` is scaled by `k` (the Birge ratio: the residuals say the rows scatter more than
//! stated); a covariance that carries the residuals' scale already
//! ([`Training::covariance_scaled`]) is taken as it is.
//!
//! **(b) The misfit the training showed beyond what its parameters explain.** Training left
//! each row with a residual scatter; a new position's rows scatter as much. It enters in two
//! ways:
//!
//! * **scatter of the rows**: each row `i` scatters with covariance `S_i`. With a noise model
//!   stated for the identification (`--instrument-noise-mm` / `--encoder-noise-arcsec`),
//!   `S_i = k (s_p^2 I + s_e^2 J_q J_q^T)` at the row's own posture (the whitening of
//!   [`super::model`], scaled by `k = max(1, chi2/dof)`). Without one (unweighted, or the
//!   noise estimated from the residuals, which is the same figure), `S_i = s_row^2 I` with
//!   `s_row` the training's per-axis residual scatter of its kind:
//!   the RMS of the nest rows' 3-D residuals over `sqrt(3)` (sphere rows: the RMS of their
//!   radial residuals), times `sqrt(m / dof)` for the `m - dof` unknowns the fit absorbed.
//!   This gives the centre `sum_i G_i S_i G_i^T` (a nest: `s_row^2 / n` per axis) and the
//!   spread's prediction: the expected squared spread of a nest is
//!   `(n - 1)/n^2 sum_i tr S_i` (equal scatter: an RMS spread of `sqrt(3 (n - 1)/n) s_row`),
//!   of a sphere `(n - 3)/n^2 sum_i u_i^T S_i u_i`, plus what the parameters' uncertainty adds
//!   to it, `1/n sum_i tr((J_i - A) C (J_i - A)^T)` (sphere: along `u_i`).
//! * **a systematic displacement** of each new position's centre, per axis of the size of the
//!   training's misfit beyond noise, `s_sys^2 = x tr(N)/3`, with `N` the noise model's
//!   covariance of a row (the mean over the target's rows) and `x = k - 1 - 2 sqrt(2/dof)`
//!   (at least 0) what the residuals show beyond the noise: chi2/dof scatters about 1 by
//!   `sqrt(2/dof)` under the noise alone, and only what exceeds two such deviations is taken
//!   as misfit ([`Training::excess`]). In training this misfit varies from row to row of a nest
//!   (seating play, compliance, gear errors: functions of the posture that a geometric model
//!   cannot follow), and its mean over each nest's rows is taken up by the nest's own fitted
//!   centre, so it never shows in a training residual. At a new position nothing takes it up:
//!   the new centre is displaced by the mean of that misfit over its rows, a vector of
//!   unknown direction of the same order as the misfit itself. It does not shrink with `n`.
//!   The two ends of a length are taken as independent (`var = s_sys,a^2 + s_sys,b^2`): the
//!   cautious choice when two nests are seated in unlike postures.
//!
//!   Without a stated noise model the result cannot say how much of its misfit is noise and
//!   how much such misfit: a noise estimated from the residuals is the misfit itself, with
//!   chi2/dof 1 by construction. The whole per-axis misfit is then taken as a possible
//!   systematic displacement, `s_sys = s_row` (and as row scatter, entering with `1/n` as
//!   well: the double count is `1/n` of it). This is the cautious side, and on real arms the
//!   right one: a robot's misfit after identification is mostly posture-dependent geometry
//!   the model lacks, not noise. On the Franka Pandas of `shared/realdata/mukca` (85 splits,
//!   identified from some tool positions and judged at another) it puts 90 to 100 % of the
//!   held-out length errors within two standard uncertainties with an RMS z of 1.1, where
//!   taking the misfit as noise alone leaves half of them outside (RMS z 2.8); on pure noise
//!   it overstates the uncertainty (a z's standard deviation of 0.3), which a stated noise
//!   model avoids.
//!
//! A length adds its certificate's `std_mm`. So, per length,
//! `std^2 = var_a + e^T (Cov_b(c_a) + Cov_b(c_b)) e + s_sys,a^2 + s_sys,b^2 + std_mm^2`.
//!
//! The spread's standard uncertainty (its `z`) is that of an RMS of Gaussian deviations with
//! `f = 3 (n - 1)` (sphere: `n - 3`) degrees of freedom, `pred / sqrt(2 f)`; the expected
//! largest deviation and its standard deviation are those of the largest of `n` independent
//! deviations of the rows' predicted sizes (chi with 3 degrees of freedom for a nest, the
//! absolute value of a normal for a sphere), by numerical integration of their distribution.
//!
//! **Without a result** ([`Basis::OwnScatter`]) the parameters' part and the training's misfit
//! are unknown: each target's row scatter is estimated from the data's own spread
//! (`S = s^2 I`, `s^2 = sum |p_i - c|^2 / (3 (n - 1))`, sphere `sum r_i^2 / (n - 3)`), which
//! gives the centres' and the lengths' random part only; there is no predicted spread.
//! This is how another machine (`--against`, a nominal) is judged too.
//!
//! Files are the business of `armcal-io`; everything here takes and returns values.

use super::{
    Artefacts, DataKind, Identification, IdentifyError, NoiseModel, Observation, TargetKind,
    Unknown,
};
use crate::conventions::{arcsec_to_rad, Real};
use crate::kinematics::{Chain, Param, ParamColumns};
use crate::machine::Machine;
use nalgebra::{DMatrix, Matrix3, Vector3};

/// The covariance of machine parameters (mm and rad, in the order of `params`).
#[derive(Debug, Clone, PartialEq)]
pub struct ParamCovariance {
    /// The parameters, each once.
    params: Vec<Param>,
    /// Their covariance, symmetric, finite, with a non-negative diagonal.
    matrix: DMatrix<Real>,
}

/// Relative asymmetry a covariance may have (of `sqrt(C_ii C_jj)`): round-off of a file
/// written by hand or by another program; armcal writes exact symmetry.
pub const SYMMETRY_TOL: Real = 1e-9;

impl ParamCovariance {
    /// A covariance of `params`: `matrix` must be square of their number, finite and
    /// symmetric (to [`SYMMETRY_TOL`]) with a non-negative diagonal and correlations of at
    /// most 1 (to the same tolerance); each parameter once. The error says which rule fails.
    pub fn new(params: Vec<Param>, matrix: DMatrix<Real>) -> Result<Self, String> {
        let n = params.len();
        if matrix.nrows() != n || matrix.ncols() != n {
            return Err(format!(
                "the covariance is {} x {} for {n} parameters",
                matrix.nrows(),
                matrix.ncols()
            ));
        }
        for (i, p) in params.iter().enumerate() {
            if params[..i].contains(p) {
                return Err(format!("{} is named twice", p.name()));
            }
        }
        for i in 0..n {
            for j in 0..n {
                let v = matrix[(i, j)];
                if !v.is_finite() {
                    return Err(format!(
                        "the entry of {} and {} is not finite ({v})",
                        params[i].name(),
                        params[j].name()
                    ));
                }
            }
            if matrix[(i, i)] < 0.0 {
                return Err(format!(
                    "the variance of {} is negative ({})",
                    params[i].name(),
                    matrix[(i, i)]
                ));
            }
        }
        for i in 0..n {
            for j in 0..i {
                let scale = (matrix[(i, i)] * matrix[(j, j)]).sqrt();
                let (a, b) = (matrix[(i, j)], matrix[(j, i)]);
                if (a - b).abs() > SYMMETRY_TOL * scale {
                    return Err(format!(
                        "it is not symmetric: the entry of {} and {} is {a} one way and {b} the \
                         other",
                        params[i].name(),
                        params[j].name()
                    ));
                }
                if a.abs() > scale * (1.0 + SYMMETRY_TOL) {
                    return Err(format!(
                        "the covariance of {} and {} ({a}) exceeds the product of their standard \
                         uncertainties ({scale}): not a covariance",
                        params[i].name(),
                        params[j].name()
                    ));
                }
            }
        }
        Ok(ParamCovariance { params, matrix })
    }

    /// The parameters, in the matrix's order.
    pub fn params(&self) -> &[Param] {
        &self.params
    }

    /// The matrix, mm and rad.
    pub fn matrix(&self) -> &DMatrix<Real> {
        &self.matrix
    }
}

/// The noise model a training's rows were weighted by, as stated by the user (not one
/// estimated from the residuals: that is the misfit itself, and cannot tell noise from a
/// misfit of the geometry), with the residuals' verdict on it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrainingNoise {
    /// Per-axis probing (seating) noise of a nest row, mm.
    pub nest_mm: Real,
    /// Per-axis probing noise of a sphere row, mm.
    pub sphere_mm: Real,
    /// Encoder noise per joint, arcsec.
    pub encoder_arcsec: Real,
    /// The whitened sum of squares per degree of freedom: 1 when the residuals are this noise.
    pub chi2_per_dof: Real,
}

impl TrainingNoise {
    /// A noise model, one probing noise for every kind.
    pub fn of_model(n: &NoiseModel, chi2_per_dof: Real) -> Self {
        TrainingNoise {
            nest_mm: n.instrument_mm,
            sphere_mm: n.instrument_mm,
            encoder_arcsec: n.encoder_arcsec,
            chi2_per_dof,
        }
    }

    /// The probing noise of a kind's rows, mm.
    pub fn probing_mm(&self, kind: &TargetKind) -> Real {
        match kind {
            TargetKind::Nest => self.nest_mm,
            TargetKind::Sphere { .. } => self.sphere_mm,
        }
    }
}

/// What an identification's result says of its own fit, as its JSON gives it.
#[derive(Debug, Clone, PartialEq)]
pub struct Training {
    /// The covariance of the free machine parameters (`None`: a result without one; then
    /// part (a) is left out).
    pub covariance: Option<ParamCovariance>,
    /// Whether the covariance already carries the residuals' scale (an unweighted fit's
    /// `s^2 (J^T J)^-1`, or a weighted one scaled by its chi2/dof); otherwise it is scaled by
    /// `k = max(1, chi2/dof)` here.
    pub covariance_scaled: bool,
    /// The noise model the rows were weighted by, if one was stated (`None`: unweighted, or
    /// the noise estimated from the residuals).
    pub noise: Option<TrainingNoise>,
    /// RMS of the nest rows' 3-D residuals, mm, if training had nest rows.
    pub nest_rms_mm: Option<Real>,
    /// RMS of the sphere rows' radial residuals, mm, if training had sphere rows.
    pub sphere_rms_mm: Option<Real>,
    /// RMS of all residual components, mm.
    pub residual_rms_mm: Real,
    /// Residual components minus free unknowns.
    pub dof: usize,
    /// Free unknowns (machine, targets, instrument).
    pub free: usize,
}

impl Training {
    /// `k = max(1, chi2/dof)` of a weighted identification, else 1.
    pub fn inflation(&self) -> Real {
        match self.noise {
            Some(n) if n.chi2_per_dof.is_finite() => n.chi2_per_dof.max(1.0),
            _ => 1.0,
        }
    }

    /// What an identification in memory says of its fit: the covariance's block of the free
    /// machine parameters, the stated noise model (if [`super::NoiseReport::given`]) with its
    /// chi2/dof, the residual statistics.
    pub fn from_identification(id: &Identification) -> Self {
        let idx: Vec<(usize, Param)> = id
            .free
            .iter()
            .enumerate()
            .filter_map(|(i, u)| match u {
                Unknown::Machine(p) => Some((i, *p)),
                _ => None,
            })
            .collect();
        let m = DMatrix::from_fn(idx.len(), idx.len(), |a, b| {
            id.covariance[(idx[a].0, idx[b].0)]
        });
        let kind = |k: DataKind| {
            id.residuals_by_kind
                .iter()
                .find(|g| g.name == k.code() && g.rows > 0)
                .map(|g| g.rms_mm)
        };
        let nr = &id.noise;
        let sigma = |k: DataKind| {
            nr.kinds
                .iter()
                .find(|g| g.kind == k)
                .and_then(|g| g.sigma_mm)
        };
        let noise = nr.given.then(|| {
            let probe = sigma(DataKind::Nest)
                .or(sigma(DataKind::Sphere))
                .or(sigma(DataKind::Point))
                .unwrap_or(0.0);
            TrainingNoise {
                nest_mm: sigma(DataKind::Nest).unwrap_or(probe),
                sphere_mm: sigma(DataKind::Sphere).unwrap_or(probe),
                encoder_arcsec: nr.encoder_arcsec,
                chi2_per_dof: nr.chi2_per_dof,
            }
        });
        Training {
            covariance: ParamCovariance::new(idx.iter().map(|(_, p)| *p).collect(), m).ok(),
            // an estimated noise carries the residuals' scale; a stated one where the
            // identification scaled it by chi2/dof
            covariance_scaled: !nr.given || nr.covariance_scale != 1.0,
            noise,
            nest_rms_mm: kind(DataKind::Nest),
            sphere_rms_mm: kind(DataKind::Sphere),
            residual_rms_mm: id.residual_rms_mm,
            dof: id.dof,
            free: id.free.len(),
        }
    }

    /// The part of `k - 1` the residuals show beyond noise: `k - 1` less two standard
    /// deviations of chi2/dof under the noise model alone (`2 sqrt(2 / dof)`), at least 0. A
    /// chi2/dof of 1.05 over 500 degrees of freedom is noise, not misfit.
    pub fn excess(&self) -> Real {
        let sd = if self.dof > 0 {
            (2.0 / self.dof as Real).sqrt()
        } else {
            0.0
        };
        (self.inflation() - 1.0 - 2.0 * sd).max(0.0)
    }

    /// `sqrt(m / dof)`: the residuals' RMS made an estimate of the rows' scatter.
    fn dof_factor(&self) -> Real {
        if self.dof == 0 {
            1.0
        } else {
            (((self.dof + self.free) as Real) / self.dof as Real).sqrt()
        }
    }

    /// The per-axis scatter of one row of this kind the training showed, mm (without a noise
    /// model): nest rows' 3-D RMS over `sqrt(3)`, sphere rows' radial RMS, else the RMS of all
    /// residual components; each times `sqrt(m / dof)`.
    pub fn row_scatter_mm(&self, kind: &TargetKind) -> Real {
        let per_axis = match kind {
            TargetKind::Nest => self.nest_rms_mm.map(|r| r / 3.0_f64.sqrt()),
            TargetKind::Sphere { .. } => self.sphere_rms_mm,
        }
        .unwrap_or(self.residual_rms_mm);
        per_axis * self.dof_factor()
    }
}

/// What the predicted uncertainty is built from.
#[derive(Debug, Clone, PartialEq)]
pub enum Basis {
    /// An identification's result: parts (a) and (b) of the module documentation.
    Training(Training),
    /// No result: each target's row scatter from the data's own spread (random part only).
    OwnScatter,
}

/// Where a row scatter came from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ScatterSource {
    /// The result's noise model at each row's posture, times `k = max(1, chi2/dof)`.
    NoiseModel,
    /// The training's residual RMS of the rows' kind.
    TrainingResiduals,
    /// The data's own spread.
    OwnSpread,
}

/// The figures of one target.
#[derive(Debug, Clone, PartialEq)]
pub struct TargetValidation {
    /// Index in [`Artefacts::targets`].
    pub target: usize,
    /// Rows of the data.
    pub rows: usize,
    /// The centre predicted from the rows, mm.
    pub centre_mm: [Real; 3],
    /// Its predicted covariance, mm^2: (a) + (b) scatter + (b) systematic.
    pub centre_cov_mm2: [[Real; 3]; 3],
    /// Per-axis standard uncertainty of the centre from (a), mm (zero without covariance).
    pub centre_std_params_mm: [Real; 3],
    /// Per-axis standard uncertainty of the centre from the rows' scatter, mm.
    pub centre_std_scatter_mm: [Real; 3],
    /// Per-axis size of the systematic displacement, mm.
    pub systematic_mm: Real,
    /// With a given `position_mm`: the centre minus it, mm, and per-axis z.
    pub position_error: Option<([Real; 3], [Option<Real>; 3])>,
    /// The rows' scatter, per axis, mm (RMS over the rows of `sqrt(tr S_i / 3)`).
    pub row_scatter_mm: Real,
    /// Where it came from.
    pub scatter_source: ScatterSource,
    /// RMS deviation of the rows (nest: from the centre; sphere: radial), mm.
    pub spread_rms_mm: Real,
    /// The largest deviation, mm.
    pub spread_max_mm: Real,
    /// The RMS deviation the model predicts, mm (`None` without a result).
    pub spread_rms_pred_mm: Option<Real>,
    /// `(spread - pred) / u(spread)` (`None` without a prediction or where it is zero).
    pub spread_rms_z: Option<Real>,
    /// The expected largest deviation, mm (`None` without a result).
    pub spread_max_pred_mm: Option<Real>,
    /// `(max - expected) / sd(max)`.
    pub spread_max_z: Option<Real>,
}

impl TargetValidation {
    /// Per-axis standard uncertainty of the centre (all parts), mm.
    pub fn centre_std_mm(&self) -> [Real; 3] {
        std::array::from_fn(|k| self.centre_cov_mm2[k][k].max(0.0).sqrt())
    }
}

/// The figures of one calibrated length.
#[derive(Debug, Clone, PartialEq)]
pub struct LengthValidation {
    /// Index in [`Artefacts::lengths`].
    pub length: usize,
    /// The two targets.
    pub between: [usize; 2],
    /// The certificate's length, mm.
    pub length_mm: Real,
    /// The distance of the two predicted centres, mm.
    pub measured_mm: Real,
    /// `measured - length`, mm.
    pub error_mm: Real,
    /// Predicted standard uncertainty of the error, mm (all parts).
    pub std_mm: Real,
    /// Its part (a), mm.
    pub std_params_mm: Real,
    /// Its part from the rows' scatter, mm.
    pub std_scatter_mm: Real,
    /// Its systematic part, mm.
    pub std_systematic_mm: Real,
    /// The certificate's standard uncertainty, mm.
    pub std_artefact_mm: Real,
    /// `error / std` (`None` where `std` is zero).
    pub z: Option<Real>,
}

/// What [`validate`] found.
#[derive(Debug, Clone, PartialEq)]
pub struct Validation {
    /// Every target with rows, in the artefacts' order.
    pub targets: Vec<TargetValidation>,
    /// Every calibrated length whose two targets have rows, in the artefacts' order.
    pub lengths: Vec<LengthValidation>,
    /// Lengths left out: a target without rows.
    pub skipped_lengths: Vec<usize>,
    /// Point rows (not judged: they need the instrument's pose).
    pub point_rows: usize,
    /// Machine parameters whose covariance entered part (a) (0 without).
    pub covariance_params: usize,
    /// The factor `k = max(1, chi2/dof)` the noise model's row scatter was scaled by (1
    /// without one).
    pub inflation: Real,
    /// The factor the covariance of part (a) was scaled by (`k`, or 1 where the result's
    /// covariance carries the residuals' scale already).
    pub covariance_scale: Real,
    /// The misfit beyond noise, as a multiple of the noise's variance ([`Training::excess`]).
    pub excess: Real,
}

fn bad(msg: impl Into<String>) -> IdentifyError {
    IdentifyError::BadData(msg.into())
}

/// The rows a target needs to be judged: a nest 2, a sphere 4.
pub fn rows_needed(kind: &TargetKind) -> usize {
    match kind {
        TargetKind::Nest => 2,
        TargetKind::Sphere { .. } => 4,
    }
}

/// One target's rows, prepared.
struct TargetRows {
    points: Vec<Vector3<Real>>,
    /// Parameter columns per row (3 x np each), when a covariance is given.
    cols: Vec<DMatrix<Real>>,
    /// Row scatter covariances.
    scatter: Vec<Matrix3<Real>>,
}

/// Judge `machine` on `data` (nest and sphere rows of `artefacts`' targets) with the
/// predicted uncertainty of `basis` (module documentation).
///
/// # Errors
/// [`IdentifyError::BadData`]: a row of the wrong joint count, a non-finite angle, a row
/// whose target is unknown or of the other kind, a target with too few rows to be judged
/// ([`rows_needed`]), a sphere whose centre cannot be fitted, a covariance of parameters the
/// machine does not have; no row to judge.
pub fn validate(
    machine: &Machine,
    artefacts: &Artefacts,
    data: &[Observation],
    basis: &Basis,
) -> Result<Validation, IdentifyError> {
    let dof = machine.dof();
    let mut by_target: Vec<Vec<usize>> = vec![Vec::new(); artefacts.targets.len()];
    let mut point_rows = 0;
    for (i, o) in data.iter().enumerate() {
        let Some(t) = super::check_row(i, o, dof, artefacts)? else {
            point_rows += 1;
            continue;
        };
        by_target[t].push(i);
    }
    if by_target.iter().all(Vec::is_empty) {
        return Err(bad(
            "no nest or sphere rows to judge (validate judges nests, spheres and the lengths \
             between them)",
        ));
    }
    for (t, rows) in by_target.iter().enumerate() {
        let tg = &artefacts.targets[t];
        let need = rows_needed(&tg.kind);
        if !rows.is_empty() && rows.len() < need {
            return Err(bad(format!(
                "target `{}` has {} row(s): a {} needs at least {need} to be judged",
                tg.name,
                rows.len(),
                if need == 2 { "nest" } else { "sphere" }
            )));
        }
    }
    let training = match basis {
        Basis::Training(t) => Some(t),
        Basis::OwnScatter => None,
    };
    let k = training.map_or(1.0, Training::inflation);
    let cov = training.and_then(|t| t.covariance.as_ref());
    if let Some(c) = cov {
        let all = Param::all(dof);
        if let Some(p) = c.params.iter().find(|p| !all.contains(p)) {
            return Err(bad(format!(
                "the covariance names {}, which a {dof}-joint machine does not have",
                p.name()
            )));
        }
    }
    // the covariance of part (a), scaled by k unless it carries the residuals' scale
    let c_scale = match training {
        Some(t) if !t.covariance_scaled => k,
        _ => 1.0,
    };
    let c_mat: Option<DMatrix<Real>> = cov.map(|c| &c.matrix * c_scale);
    let kernel = cov.map(|c| ParamColumns::new(machine, &c.params));
    let np = cov.map_or(0, |c| c.params.len());
    let chain = Chain::new(machine);
    let points = super::model::probe_points(&chain, data);
    let noise = training.and_then(|t| t.noise);

    let mut targets = Vec::new();
    let mut sens: Vec<Option<DMatrix<Real>>> = vec![None; artefacts.targets.len()];
    let mut cov_random: Vec<Matrix3<Real>> = vec![Matrix3::zeros(); artefacts.targets.len()];
    for (t, rows) in by_target.iter().enumerate() {
        if rows.is_empty() {
            continue;
        }
        let tg = &artefacts.targets[t];
        let mut tr = TargetRows {
            points: rows.iter().map(|i| Vector3::from(points[*i])).collect(),
            cols: Vec::new(),
            scatter: Vec::new(),
        };
        if let Some(kernel) = &kernel {
            let mut out = vec![Vector3::zeros(); np];
            for i in rows {
                kernel.eval(&data[*i].joints_rad, &mut out);
                tr.cols.push(DMatrix::from_fn(3, np, |r, c| out[c][r]));
            }
        }
        let (v, sphere_rho) = fit_target(machine, tg, &tr.points)?;
        // the rows' scatter, and the systematic displacement of the centre per axis
        let (source, systematic) = match (training, noise) {
            (Some(tm), Some(nm)) => {
                let sp2 = nm.probing_mm(&tg.kind).powi(2);
                let se = arcsec_to_rad(nm.encoder_arcsec);
                let mut noise_trace = 0.0;
                for i in rows {
                    let mut n = Matrix3::identity() * sp2;
                    if se > 0.0 {
                        let (_, jq) = chain.joint_jacobian(&data[*i].joints_rad);
                        n += (&jq * jq.transpose()) * (se * se);
                    }
                    noise_trace += n.trace();
                    tr.scatter.push(n * k);
                }
                let mean_var = noise_trace / (3.0 * rows.len() as Real);
                (ScatterSource::NoiseModel, (tm.excess() * mean_var).sqrt())
            }
            (Some(tm), None) => {
                let s = tm.row_scatter_mm(&tg.kind);
                tr.scatter = vec![Matrix3::identity() * (s * s); rows.len()];
                // no statement of the noise: the whole misfit may be systematic
                (ScatterSource::TrainingResiduals, s)
            }
            (None, _) => {
                let n = rows.len() as Real;
                let ss: Real = v.dev.iter().map(|d| d * d).sum();
                let s2 = if sphere_rho.is_some() {
                    ss / (n - 3.0)
                } else {
                    ss / (3.0 * (n - 1.0))
                };
                tr.scatter = vec![Matrix3::identity() * s2; rows.len()];
                (ScatterSource::OwnSpread, 0.0)
            }
        };
        let tv = judge_target(
            t,
            tg,
            &tr,
            &v,
            source,
            c_mat.as_ref(),
            np,
            systematic,
            training.is_some(),
        );
        sens[t] = v.sens(&tr.cols, np);
        cov_random[t] = v.cov_scatter(&tr.scatter);
        targets.push(tv);
    }

    let mut lengths = Vec::new();
    let mut skipped_lengths = Vec::new();
    for (li, l) in artefacts.lengths.iter().enumerate() {
        let [a, b] = l.between;
        let (Some(ta), Some(tb)) = (
            targets.iter().find(|x| x.target == a),
            targets.iter().find(|x| x.target == b),
        ) else {
            skipped_lengths.push(li);
            continue;
        };
        let d = Vector3::from(ta.centre_mm) - Vector3::from(tb.centre_mm);
        let measured = d.norm();
        let e = if measured > 0.0 {
            d / measured
        } else {
            Vector3::zeros()
        };
        let var_params = match (&c_mat, &sens[a], &sens[b]) {
            (Some(c), Some(sa), Some(sb)) => {
                let diff = sa - sb;
                let g = diff.transpose() * e;
                (g.transpose() * c * &g)[(0, 0)].max(0.0)
            }
            _ => 0.0,
        };
        let var_scatter = (e.transpose() * (cov_random[a] + cov_random[b]) * e)[(0, 0)].max(0.0);
        let var_sys = ta.systematic_mm.powi(2) + tb.systematic_mm.powi(2);
        let var_art = l.std_mm * l.std_mm;
        let std = (var_params + var_scatter + var_sys + var_art).sqrt();
        let error = measured - l.length_mm;
        lengths.push(LengthValidation {
            length: li,
            between: l.between,
            length_mm: l.length_mm,
            measured_mm: measured,
            error_mm: error,
            std_mm: std,
            std_params_mm: var_params.sqrt(),
            std_scatter_mm: var_scatter.sqrt(),
            std_systematic_mm: var_sys.sqrt(),
            std_artefact_mm: l.std_mm,
            z: (std > 0.0).then(|| error / std),
        });
    }
    Ok(Validation {
        targets,
        lengths,
        skipped_lengths,
        point_rows,
        covariance_params: np,
        inflation: k,
        covariance_scale: c_scale,
        excess: training.map_or(0.0, Training::excess),
    })
}

/// A target's centre and its linear response to its rows.
struct Fitted {
    centre: Vector3<Real>,
    /// `G_i` per row (`I/n` for a nest).
    g: Vec<Matrix3<Real>>,
    /// Unit normals (spheres), for the radial deviations.
    normals: Option<Vec<Vector3<Real>>>,
    /// Deviations: nest `|p_i - c|`, sphere `|p_i - c| - rho` (signed).
    dev: Vec<Real>,
}

impl Fitted {
    /// `A = sum_i G_i J_i` (3 x np), if there are columns.
    fn sens(&self, cols: &[DMatrix<Real>], np: usize) -> Option<DMatrix<Real>> {
        if cols.is_empty() {
            return None;
        }
        let mut a = DMatrix::zeros(3, np);
        for (g, j) in self.g.iter().zip(cols) {
            let gd = DMatrix::from_fn(3, 3, |r, c| g[(r, c)]);
            a += gd * j;
        }
        Some(a)
    }

    /// `sum_i G_i S_i G_i^T`.
    fn cov_scatter(&self, s: &[Matrix3<Real>]) -> Matrix3<Real> {
        self.g
            .iter()
            .zip(s)
            .map(|(g, s)| g * s * g.transpose())
            .sum()
    }
}

/// The centre of a target's points, its response to them, the deviations; the sphere's
/// probe-centre radius if a sphere.
fn fit_target(
    machine: &Machine,
    tg: &super::Target,
    points: &[Vector3<Real>],
) -> Result<(Fitted, Option<Real>), IdentifyError> {
    let n = points.len();
    match tg.kind {
        TargetKind::Nest => {
            let centre = points.iter().sum::<Vector3<Real>>() / n as Real;
            let dev = points.iter().map(|p| (p - centre).norm()).collect();
            Ok((
                Fitted {
                    centre,
                    g: vec![Matrix3::identity() / n as Real; n],
                    normals: None,
                    dev,
                },
                None,
            ))
        }
        TargetKind::Sphere { diameter_mm } => {
            let d = diameter_mm + machine.probe().ball_diameter_mm;
            let pts: Vec<[Real; 3]> = points.iter().map(|p| [p.x, p.y, p.z]).collect();
            let f = crate::fit::sphere_fixed_diameter(&pts, d).map_err(|e| {
                bad(format!(
                    "sphere `{}`: the centre of its {n} rows cannot be fitted ({e})",
                    tg.name
                ))
            })?;
            let centre = Vector3::from(f.centre_mm);
            let rho = 0.5 * d;
            let normals: Vec<Vector3<Real>> = points
                .iter()
                .map(|p| {
                    (p - centre)
                        .try_normalize(0.0)
                        .unwrap_or_else(Vector3::zeros)
                })
                .collect();
            let h: Matrix3<Real> = normals.iter().map(|u| u * u.transpose()).sum();
            let hi = h.try_inverse().ok_or_else(|| {
                bad(format!(
                    "sphere `{}`: its {n} rows do not fix its centre",
                    tg.name
                ))
            })?;
            let g = normals.iter().map(|u| hi * (u * u.transpose())).collect();
            let dev = points.iter().map(|p| (p - centre).norm() - rho).collect();
            Ok((
                Fitted {
                    centre,
                    g,
                    normals: Some(normals),
                    dev,
                },
                Some(rho),
            ))
        }
    }
}

#[allow(clippy::too_many_arguments)]
fn judge_target(
    t: usize,
    tg: &super::Target,
    tr: &TargetRows,
    v: &Fitted,
    source: ScatterSource,
    c: Option<&DMatrix<Real>>,
    np: usize,
    systematic: Real,
    predict: bool,
) -> TargetValidation {
    let n = tr.points.len();
    let nf = n as Real;
    let sphere = v.normals.is_some();
    let a = v.sens(&tr.cols, np);
    // (a) on the centre
    let cov_a = match (&a, c) {
        (Some(a), Some(c)) => {
            let m = a * c * a.transpose();
            Matrix3::from_fn(|r, k| m[(r, k)])
        }
        _ => Matrix3::zeros(),
    };
    let cov_b = v.cov_scatter(&tr.scatter);
    let mut cov = cov_a + cov_b + Matrix3::identity() * systematic.powi(2);
    // symmetric to the bit (the products are up to round-off)
    cov = (cov + cov.transpose()) * 0.5;
    let std_of =
        |m: &Matrix3<Real>| -> [Real; 3] { std::array::from_fn(|k| m[(k, k)].max(0.0).sqrt()) };
    let position_error = tg.position_mm.map(|p| {
        let e: [Real; 3] = std::array::from_fn(|k| v.centre[k] - p[k]);
        let z = std::array::from_fn(|k| {
            let s = cov[(k, k)].max(0.0).sqrt();
            (s > 0.0).then(|| e[k] / s)
        });
        (e, z)
    });
    let spread_rms = (v.dev.iter().map(|d| d * d).sum::<Real>() / nf).sqrt();
    let spread_max = v.dev.iter().fold(0.0_f64, |m, d| m.max(d.abs()));
    let row_scatter = (tr.scatter.iter().map(|s| s.trace() / 3.0).sum::<Real>() / nf).sqrt();

    // the spread's prediction: per row the variance of its deviation (per axis for a nest,
    // along the normal for a sphere)
    let (spread_rms_pred, spread_rms_z, spread_max_pred, spread_max_z) = if predict {
        let mut row_var = Vec::with_capacity(n);
        for i in 0..n {
            let s = &tr.scatter[i];
            let param = match (&a, c, tr.cols.get(i)) {
                (Some(a), Some(c), Some(j)) => {
                    let dj = j - a;
                    match &v.normals {
                        Some(u) => {
                            let g = dj.transpose() * u[i];
                            (g.transpose() * c * &g)[(0, 0)]
                        }
                        None => (&dj * c * dj.transpose()).trace() / 3.0,
                    }
                }
                _ => 0.0,
            }
            .max(0.0);
            let scatter = match &v.normals {
                Some(u) => (u[i].transpose() * s * u[i])[(0, 0)] * (nf - 3.0) / nf,
                None => s.trace() / 3.0 * (nf - 1.0) / nf,
            };
            row_var.push(scatter + param);
        }
        let dims = if sphere { 1.0 } else { 3.0 };
        let pred = (row_var.iter().sum::<Real>() * dims / nf).sqrt();
        let f = if sphere { nf - 3.0 } else { 3.0 * (nf - 1.0) };
        let u = pred / (2.0 * f).sqrt();
        let z = (u > 0.0).then(|| (spread_rms - pred) / u);
        let sig: Vec<Real> = row_var.iter().map(|v| v.sqrt()).collect();
        let (mean_max, sd_max) = expected_max(&sig, if sphere { 1 } else { 3 });
        let zmax = (sd_max > 0.0).then(|| (spread_max - mean_max) / sd_max);
        (Some(pred), z, Some(mean_max), zmax)
    } else {
        (None, None, None, None)
    };
    TargetValidation {
        target: t,
        rows: n,
        centre_mm: [v.centre.x, v.centre.y, v.centre.z],
        centre_cov_mm2: std::array::from_fn(|r| std::array::from_fn(|k| cov[(r, k)])),
        centre_std_params_mm: std_of(&cov_a),
        centre_std_scatter_mm: std_of(&cov_b),
        systematic_mm: systematic,
        position_error,
        row_scatter_mm: row_scatter,
        scatter_source: source,
        spread_rms_mm: spread_rms,
        spread_max_mm: spread_max,
        spread_rms_pred_mm: spread_rms_pred,
        spread_rms_z,
        spread_max_pred_mm: spread_max_pred,
        spread_max_z,
    }
}

/// The complementary error function, fractional error below 1.2e-7 (Numerical Recipes'
/// Chebyshev fit `erfcc`).
fn erfc(x: Real) -> Real {
    let z = x.abs();
    let t = 1.0 / (1.0 + 0.5 * z);
    let r = t
        * (-z * z - 1.265_512_23
            + t * (1.000_023_68
                + t * (0.374_091_96
                    + t * (0.096_784_18
                        + t * (-0.186_288_06
                            + t * (0.278_868_07
                                + t * (-1.135_203_98
                                    + t * (1.488_515_87
                                        + t * (-0.822_152_23 + t * 0.170_872_77)))))))))
            .exp();
    if x >= 0.0 {
        r
    } else {
        2.0 - r
    }
}

/// `P(|X| <= x)` for a deviation of unit scale: `dims` 1 (the absolute value of a standard
/// normal) or 3 (the length of a 3-D standard normal vector, chi with 3 degrees of freedom).
fn deviation_cdf(x: Real, dims: usize) -> Real {
    if x <= 0.0 {
        return 0.0;
    }
    let e = 1.0 - erfc(x / std::f64::consts::SQRT_2);
    if dims == 1 {
        e
    } else {
        (e - (2.0 / std::f64::consts::PI).sqrt() * x * (-0.5 * x * x).exp()).clamp(0.0, 1.0)
    }
}

/// Mean and standard deviation of the largest of independent deviations of scales `sigma`
/// (see [`deviation_cdf`]): `E M = int (1 - prod F_i)`, `E M^2 = int 2x (1 - prod F_i)`,
/// by Simpson's rule up to 12 of the largest scale.
fn expected_max(sigma: &[Real], dims: usize) -> (Real, Real) {
    let smax = sigma.iter().fold(0.0_f64, |m, s| m.max(*s));
    if smax <= 0.0 || sigma.is_empty() {
        return (0.0, 0.0);
    }
    const STEPS: usize = 2000;
    let top = 12.0 * smax;
    let h = top / STEPS as Real;
    let (mut m1, mut m2) = (0.0, 0.0);
    for s in 0..=STEPS {
        let x = s as Real * h;
        let mut log_p = 0.0;
        for sg in sigma {
            if *sg > 0.0 {
                let f = deviation_cdf(x / sg, dims);
                log_p += if f > 0.0 { f.ln() } else { Real::NEG_INFINITY };
            }
        }
        let tail = 1.0 - log_p.exp();
        let w = if s == 0 || s == STEPS {
            1.0
        } else if s % 2 == 1 {
            4.0
        } else {
            2.0
        };
        m1 += w * tail;
        m2 += w * 2.0 * x * tail;
    }
    m1 *= h / 3.0;
    m2 *= h / 3.0;
    (m1, (m2 - m1 * m1).max(0.0).sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::identify::simulate::{simulate_artefacts, ArtefactSimOptions};
    use crate::identify::ObsKind;
    use crate::identify::{identify, IdentifyOptions, Length, ParamSelection, Target};
    use crate::kinematics::{param_value, with_param};
    use crate::test_machines::arm7_like;

    /// The machine with an error in every parameter (lengths 0.1 to 0.5 mm, angles 0.01 to
    /// 0.1 deg), as the identification's integration tests have it.
    fn with_errors(m: &Machine) -> Machine {
        let mut out = m.clone();
        for (i, p) in ParamSelection::all(m.dof()).params().iter().enumerate() {
            let v = param_value(&out, *p);
            let d = if p.is_angle() {
                (0.01 + 0.015 * (i % 7) as Real).to_radians()
            } else {
                0.1 + 0.05 * (i % 9) as Real
            };
            let s = if i % 3 == 0 { -1.0 } else { 1.0 };
            out = with_param(&out, *p, v + s * d).expect("valid");
        }
        out
    }

    /// Two bars of two nests each (true positions), with their lengths.
    fn bars(name: &str, nests: [[Real; 3]; 4], std_mm: Real) -> Artefacts {
        let targets = nests
            .iter()
            .enumerate()
            .map(|(i, p)| Target {
                name: format!("{name}{i}"),
                kind: TargetKind::Nest,
                position_mm: Some(*p),
            })
            .collect();
        let d = |a: usize, b: usize| (Vector3::from(nests[a]) - Vector3::from(nests[b])).norm();
        Artefacts {
            targets,
            lengths: vec![
                Length {
                    between: [0, 1],
                    length_mm: d(0, 1),
                    std_mm,
                },
                Length {
                    between: [2, 3],
                    length_mm: d(2, 3),
                    std_mm,
                },
            ],
            instrument_is_base: false,
        }
    }

    fn unknown(a: &Artefacts) -> Artefacts {
        let mut u = a.clone();
        for t in u.targets.iter_mut() {
            t.position_mm = None;
        }
        u
    }

    /// Where the training seats the ball, and the held-out nests it never sees.
    fn train_art() -> Artefacts {
        bars(
            "t",
            [
                [800.0, 200.0, 100.0],
                [800.0, -400.0, 100.0],
                [1000.0, 300.0, 350.0],
                [500.0, 300.0, 350.0],
            ],
            0.001,
        )
    }
    fn held_out_art() -> Artefacts {
        bars(
            "v",
            [
                [-200.0, 900.0, 300.0],
                [400.0, 900.0, 300.0],
                [700.0, -500.0, 600.0],
                [700.0, -500.0, 100.0],
            ],
            // the true distances: no certificate's uncertainty
            1e-9,
        )
    }

    fn sim(
        truth: &Machine,
        a: &Artefacts,
        postures: usize,
        noise: Option<NoiseModel>,
        seed: u64,
    ) -> Vec<Observation> {
        let opts = ArtefactSimOptions {
            postures,
            encoder_noise_arcsec: noise.map_or(0.0, |n| n.encoder_arcsec),
            probing_noise_mm: noise.map_or(0.0, |n| n.instrument_mm),
            seed,
            ..ArtefactSimOptions::default()
        };
        simulate_artefacts(truth, a, &opts).expect("simulation")
    }

    /// Identified from four nests (15 postures each, 5 um probing and 2 arcsec encoder
    /// noise, weighted by that noise model), judged at four other nests (30 postures each,
    /// the same noise) over 100 seeds: the lengths' z have mean near 0 and a standard
    /// deviation within [0.7, 1.4]; the spreads are as predicted.
    ///
    /// Tolerances: about 200 z values (two lengths per seed); if the model is right they are
    /// standard normal, so their mean has a standard error of 0.07 (0.1 if the two of a seed
    /// were fully correlated, as they share one identification) and their standard
    /// deviation one of 0.05 (0.07): |mean| < 0.3 is three of the larger, and [0.7, 1.4] is
    /// the band, four standard errors or more either side of 1. It is a band that
    /// tells: the parameters' part (a) and the rows' scatter are of the same size here, so
    /// leaving out either would put the z's standard deviation near 1.4 or beyond. The RMS
    /// spreads' ratio to their prediction averages 1 within 5 % (400 spreads of 30 rows,
    /// each with a relative sampling deviation of 1/sqrt(174) = 0.08; an RMS's mean is below
    /// the root of its mean square by 1/(4 f) = 0.6 %).
    #[test]
    fn held_out_lengths_are_within_their_predicted_uncertainty() {
        let nominal = arm7_like();
        let truth = with_errors(&nominal);
        let noise = NoiseModel {
            instrument_mm: 0.005,
            encoder_arcsec: 2.0,
        };
        let (ta, va) = (train_art(), held_out_art());
        let train_unknown = unknown(&ta);
        let opts = IdentifyOptions {
            noise: Some(noise),
            ..IdentifyOptions::all(nominal.dof())
        };
        let mut z = Vec::new();
        let mut spread_ratio = Vec::new();
        let mut parts = [0.0; 3];
        let mut failed = 0;
        for seed in 0..100 {
            let train = sim(&truth, &ta, 15, Some(noise), 100 + seed);
            // a seed whose identification refuses its data (the screening's threshold met by
            // chance) is left out: what is judged here is the prediction of the ones that ran
            let Ok(id) = identify(&nominal, &train_unknown, &train, &opts) else {
                failed += 1;
                continue;
            };
            let basis = Basis::Training(Training::from_identification(&id));
            let held = sim(&truth, &va, 30, Some(noise), 5000 + seed);
            let v = validate(&id.machine, &va, &held, &basis).expect("validated");
            assert_eq!(v.lengths.len(), 2);
            assert!(v.covariance_params > 10, "{}", v.covariance_params);
            for l in &v.lengths {
                z.push(l.z.expect("a std"));
                parts[0] += l.std_params_mm.powi(2);
                parts[1] += l.std_scatter_mm.powi(2);
                parts[2] += l.std_systematic_mm.powi(2);
            }
            for t in &v.targets {
                spread_ratio.push(t.spread_rms_mm / t.spread_rms_pred_mm.expect("predicted"));
            }
        }
        assert!(failed <= 10, "{failed} of 100 identifications failed");
        let n = z.len() as Real;
        let mean = z.iter().sum::<Real>() / n;
        let sd = (z.iter().map(|v| (v - mean).powi(2)).sum::<Real>() / (n - 1.0)).sqrt();
        let ratio = spread_ratio.iter().sum::<Real>() / spread_ratio.len() as Real;
        let rms = |v: Real| (v / n).sqrt();
        println!(
            "held-out length z over {n} lengths ({failed} seeds left out): mean {mean:.3}, std \
             {sd:.3}; RMS std parts: \
             parameters {:.2e} mm, scatter {:.2e} mm, systematic {:.2e} mm; spread / \
             predicted {ratio:.3}",
            rms(parts[0]),
            rms(parts[1]),
            rms(parts[2])
        );
        assert!(mean.abs() < 0.3, "mean z {mean}");
        assert!((0.7..=1.4).contains(&sd), "std of z {sd}");
        assert!((ratio - 1.0).abs() < 0.05, "spread ratio {ratio}");
    }

    /// The truth judged on its own noise-free rows: nothing spreads, every length is right
    /// (to 1e-6 mm), with or without a result, nests and a sphere alike; a noise-free
    /// training shows no row scatter.
    #[test]
    fn noise_free_truth_has_no_spread_and_no_error() {
        let nominal = arm7_like();
        let truth = with_errors(&nominal);
        let mut va = held_out_art();
        va.targets.push(Target {
            name: "ball".into(),
            kind: TargetKind::Sphere { diameter_mm: 25.0 },
            position_mm: Some([900.0, -100.0, 200.0]),
        });
        let held = sim(&truth, &va, 12, None, 3);
        let train = sim(&truth, &train_art(), 12, None, 4);
        let id = identify(
            &nominal,
            &unknown(&train_art()),
            &train,
            &IdentifyOptions::all(nominal.dof()),
        )
        .expect("identified");
        for basis in [
            Basis::OwnScatter,
            Basis::Training(Training::from_identification(&id)),
        ] {
            let v = validate(&truth, &va, &held, &basis).expect("validated");
            assert_eq!(v.targets.len(), 5);
            assert_eq!(v.lengths.len(), 2);
            for t in &v.targets {
                assert!(t.spread_rms_mm < 1e-6 && t.spread_max_mm < 1e-6, "{t:?}");
                // the centres are the true ones: the truth's frame is the data's
                let (e, _) = t.position_error.expect("a given position");
                assert!(e.iter().all(|v| v.abs() < 1e-6), "{e:?}");
            }
            for l in &v.lengths {
                assert!(l.error_mm.abs() < 1e-6, "{l:?}");
            }
            if let Basis::Training(_) = basis {
                assert!(v.covariance_params > 10);
                for t in &v.targets {
                    // the rows' scatter the training showed: none
                    assert!(t.row_scatter_mm < 1e-6, "{t:?}");
                    assert!(t.spread_rms_pred_mm.is_some(), "{t:?}");
                }
            } else {
                assert_eq!(v.covariance_params, 0);
                assert!(v.targets.iter().all(|t| t.spread_rms_pred_mm.is_none()));
            }
        }
        // the nominal machine is far off on the same rows
        let v = validate(&nominal, &va, &held, &Basis::OwnScatter).expect("validated");
        assert!(v.targets.iter().all(|t| t.spread_rms_mm > 0.1));
    }

    /// The largest of n deviations: the closed forms for one (chi with 3 degrees of freedom:
    /// mean 2 sqrt(2/pi), variance 3 - mean^2; a half-normal: sqrt(2/pi), 1 - 2/pi), and a
    /// Monte Carlo of 30 unequal ones.
    #[test]
    fn expected_largest_deviation() {
        use rand::SeedableRng;
        use rand_distr::{Distribution, StandardNormal};
        let pi = std::f64::consts::PI;
        let (m, sd) = expected_max(&[2.0], 3);
        let m3 = 2.0 * (2.0 / pi).sqrt();
        assert!((m - 2.0 * m3).abs() < 1e-5, "{m}");
        assert!((sd - 2.0 * (3.0 - m3 * m3).sqrt()).abs() < 1e-5, "{sd}");
        let (m, sd) = expected_max(&[1.0], 1);
        assert!((m - (2.0 / pi).sqrt()).abs() < 1e-5, "{m}");
        assert!((sd - (1.0 - 2.0 / pi).sqrt()).abs() < 1e-5, "{sd}");
        assert_eq!(expected_max(&[0.0, 0.0], 3), (0.0, 0.0));
        let sig: Vec<Real> = (0..30).map(|i| 0.5 + 0.05 * i as Real).collect();
        let (m, sd) = expected_max(&sig, 3);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let trials = 20_000;
        let maxima: Vec<Real> = (0..trials)
            .map(|_| {
                sig.iter()
                    .map(|s| {
                        let v: [Real; 3] = std::array::from_fn(|_| StandardNormal.sample(&mut rng));
                        s * (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
                    })
                    .fold(0.0, Real::max)
            })
            .collect();
        let mc = maxima.iter().sum::<Real>() / trials as Real;
        let mc_sd = (maxima.iter().map(|v| (v - mc).powi(2)).sum::<Real>() / trials as Real).sqrt();
        // the Monte Carlo mean's standard error is sd / sqrt(20000) = 0.004
        assert!((m - mc).abs() < 0.02, "{m} {mc}");
        assert!((sd - mc_sd).abs() < 0.02, "{sd} {mc_sd}");
    }

    #[test]
    fn a_covariance_must_be_one() {
        use crate::kinematics::LinkParam;
        let p = vec![Param::Link(0, LinkParam::A), Param::Tip(2)];
        let ok = DMatrix::from_row_slice(2, 2, &[1e-4, 1e-5, 1e-5, 4e-4]);
        assert!(ParamCovariance::new(p.clone(), ok.clone()).is_ok());
        let refused = |p: Vec<Param>, m: DMatrix<Real>, want: &str| {
            let e = ParamCovariance::new(p, m).unwrap_err();
            assert!(e.contains(want), "{want}: {e}");
        };
        refused(p.clone(), DMatrix::zeros(2, 3), "2 x 3 for 2 parameters");
        refused(vec![p[0], p[0]], ok.clone(), "named twice");
        let mut m = ok.clone();
        m[(0, 1)] = f64::NAN;
        refused(p.clone(), m, "not finite");
        let mut m = ok.clone();
        m[(1, 0)] = 2e-5;
        refused(p.clone(), m, "not symmetric");
        let mut m = ok.clone();
        m[(1, 1)] = -1.0;
        refused(p.clone(), m, "negative");
        let mut m = ok.clone();
        m[(0, 1)] = 1e-3;
        m[(1, 0)] = 1e-3;
        refused(p.clone(), m, "exceeds the product");
        // a parameter the machine lacks is refused by validate
        let c = ParamCovariance::new(vec![Param::Link(8, LinkParam::A)], DMatrix::identity(1, 1))
            .expect("a covariance");
        let nominal = arm7_like();
        let held = sim(&nominal, &held_out_art(), 3, None, 1);
        let basis = Basis::Training(Training {
            covariance: Some(c),
            covariance_scaled: true,
            noise: None,
            nest_rms_mm: Some(0.01),
            sphere_rms_mm: None,
            residual_rms_mm: 0.01,
            dof: 100,
            free: 30,
        });
        let e = validate(&nominal, &held_out_art(), &held, &basis).unwrap_err();
        assert!(e.to_string().contains("a_9_mm"), "{e}");
    }

    /// Bad rows: too few for a target, the wrong kind, nothing to judge.
    #[test]
    fn bad_rows_are_refused() {
        let m = arm7_like();
        let a = held_out_art();
        let rows = sim(&m, &a, 3, None, 2);
        let e = validate(&m, &a, &rows[..4], &Basis::OwnScatter).unwrap_err();
        assert!(e.to_string().contains("`v1` has 1 row(s)"), "{e}");
        let mut wrong = rows.clone();
        wrong[0].kind = ObsKind::Sphere { target: 0 };
        let e = validate(&m, &a, &wrong, &Basis::OwnScatter).unwrap_err();
        assert!(
            e.to_string().contains("is a nest but the row says sphere"),
            "{e}"
        );
        let points = vec![Observation {
            kind: ObsKind::Point { point_mm: [0.0; 3] },
            joints_rad: vec![0.0; 7],
        }];
        let e = validate(&m, &a, &points, &Basis::OwnScatter).unwrap_err();
        assert!(e.to_string().contains("no nest or sphere rows"), "{e}");
        let mut short = rows.clone();
        short[2].joints_rad.pop();
        assert!(validate(&m, &a, &short, &Basis::OwnScatter).is_err());
        // a length with a target without rows is left out, and said to be
        let v = validate(&m, &a, &rows[..6], &Basis::OwnScatter).expect("validated");
        assert_eq!((v.lengths.len(), v.skipped_lengths.clone()), (1, vec![1]));
    }
}
