//! The identification model: the unknowns, the parameter selection of `--params`, and the
//! residuals with their analytic Jacobian.
//!
//! Residuals, mm, one block per row (see [`super`] for the data kinds):
//!
//! ```text
//! point   r = R_i FK(q) + t_i - x          (3)   instrument pose (R_i, t_i); R_i = R0 RotZ RotY RotX(w)
//!                                                or the identity when the instrument frame is the base
//! nest    r = FK(q) - c                    (3)   c the nest's centre
//! sphere  r = |FK(q) - c| - (D + ball)/2   (1)
//! length  r = |c_a - c_b| - L              (1)
//! ```
//!
//! `FK` is the machine in its reference frame (its `[base]` pose included). Every column is
//! analytic: the machine's from [`crate::kinematics::param_column`], the others by hand. With
//! a noise model each row is whitened (`Sigma^-1/2 r`), so the solver sees unit-variance
//! residuals.

use super::solve::{NormalAccumulator, NormalEquations, RowQr, SparseSpan};
use super::{Artefacts, IdentifyError, NoiseModel, ObsKind, Observation, TargetKind};
use crate::conventions::{arcsec_to_rad, Real};
use crate::kinematics::{param_value, with_param, Chain, Columns4, LinkParam, Param, ParamColumns};
use crate::machine::Machine;
use nalgebra::{DMatrix, DVector, Matrix3, Rotation3, Vector3};
use rayon::prelude::*;

/// Residual rows per block of [`Problem::normal_equations`] and [`Problem::r_factor`]: a
/// block of 40 to 60 columns then takes 40 to 60 kB, which stays in the core's L2 cache.
const BLOCK_ROWS: usize = 128;

/// The least standard uncertainty a calibrated length is weighted by, mm: a nanometre, below
/// any calibration (a smaller `std_mm` would weigh the length 1e24 per mm^2 and leave the
/// solver's steps below round-off).
pub const LENGTH_STD_FLOOR_MM: Real = 1e-6;

/// The least observation rows per chunk of [`Problem::normal_equations`], the unit of its
/// work on rayon's threads: 256 poses are 256 to 768 residuals, enough to pay for a chunk's
/// own sums. Larger data are cut into [`MAX_CHUNKS`] chunks (a multiple of 4 rows each, as
/// the parameter columns come four poses at a time); the cut depends on the data alone, not
/// on the number of threads.
const CHUNK_ROWS: usize = 256;

/// The most chunks of [`Problem::normal_equations`].
const MAX_CHUNKS: usize = 32;

/// The probe points of the rows (mm) by the batch kernel, a chunk of poses at a time on
/// rayon's threads: the same bits as one [`Chain::fk`] call per row (a joint vector of the
/// wrong length gets NaN, as from `fk`).
pub(crate) fn probe_points(chain: &Chain, data: &[Observation]) -> Vec<[Real; 3]> {
    const CHUNK: usize = 256;
    let dof = chain.dof();
    let parts: Vec<Vec<[Real; 3]>> = data
        .par_chunks(CHUNK)
        .map(|rows| {
            if rows.iter().all(|o| o.joints_rad.len() == dof) {
                let mut q = Vec::with_capacity(rows.len() * dof);
                for o in rows {
                    q.extend_from_slice(&o.joints_rad);
                }
                let mut pts = vec![[0.0; 3]; rows.len()];
                chain.fk_batch(&q, &mut pts);
                pts
            } else {
                rows.iter().map(|o| chain.fk(&o.joints_rad)).collect()
            }
        })
        .collect();
    let mut out: Vec<[Real; 3]> = Vec::with_capacity(data.len());
    for p in parts {
        out.extend_from_slice(&p);
    }
    out
}

/// What a sink of [`Problem::stream_rows`] does to the blocks it is given.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum BlockUse {
    /// Reads them (the normal equations).
    Read,
    /// Overwrites them (the triangular factor's reflections).
    Overwrite,
}

/// Make a block's rows (`n` values each) zero again for the next block, but for the
/// machine's columns, which every row rewrites: where the sink only read it, the columns each
/// row wrote (`spans`: a handful, not a `memset` call per row), else every column before the
/// machine's `tail` (all of them where the machine's columns are not the last ones).
fn clear_block(blk: &mut [Real], n: usize, tail: usize, spans: &[SparseSpan], use_: BlockUse) {
    for (row, span) in blk.chunks_exact_mut(n.max(1)).zip(spans) {
        match use_ {
            BlockUse::Read => {
                for v in &mut row[span.start..span.end] {
                    *v = 0.0;
                }
            }
            BlockUse::Overwrite => row[..n - tail].iter_mut().for_each(|v| *v = 0.0),
        }
    }
}

/// What the rows of one evaluation share ([`Problem::row`]).
struct EvalContext {
    s: State,
    /// The columns of the free machine parameters (in `machine_cols` order), pose by pose.
    kernel: ParamColumns,
    r: Matrix3<Real>,
    axes: [Vector3<Real>; 3],
    machine_cols: Vec<(usize, Param)>,
    inst_cols: Vec<(usize, Unknown)>,
    centre_cols: Vec<[Option<usize>; 3]>,
    /// [`machine_tail`] of the free unknowns.
    tail: usize,
}

/// How many of the last of `n` columns are the machine's, in order (as [`Problem`]'s free
/// unknowns list them: every observation row rewrites them), or 0 if they are not the last.
fn machine_tail(machine_cols: &[(usize, Param)], n: usize) -> usize {
    let nm = machine_cols.len();
    let tail = machine_cols
        .iter()
        .enumerate()
        .all(|(m, (j, _))| *j + nm == n + m);
    if tail {
        nm
    } else {
        0
    }
}

/// Whether every value is finite. `x * 0` is zero for a finite `x` and NaN otherwise, and a
/// sum with a NaN term is NaN: eight independent sums, so that the pass runs at the vector
/// units' throughput rather than one addition's latency per value (a single running sum
/// took a tenth of an identification), in AVX2 registers where the CPU has them.
fn all_finite(v: &[Real]) -> bool {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: `all_finite_avx2` only needs AVX2, which the CPU was just seen to have.
        return unsafe { all_finite_avx2(v) };
    }
    all_finite_portable(v)
}

/// [`all_finite`] compiled for AVX2.
///
/// # Safety
/// The CPU must support AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn all_finite_avx2(v: &[Real]) -> bool {
    all_finite_portable(v)
}

#[inline(always)]
fn all_finite_portable(v: &[Real]) -> bool {
    let mut acc = [0.0; 8];
    let mut chunks = v.chunks_exact(8);
    for c in &mut chunks {
        for l in 0..8 {
            acc[l] += c[l] * 0.0;
        }
    }
    let tail: Real = chunks.remainder().iter().map(|x| x * 0.0).sum();
    (acc.iter().sum::<Real>() + tail) == 0.0
}

/// One unknown of the identification.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Unknown {
    /// A machine parameter (link twists are carried as [`LinkParam::DAlpha`]).
    Machine(Param),
    /// Coordinate `axis` (0 = x) of the centre of target `target`, mm.
    TargetCentre {
        /// Index in [`Artefacts::targets`].
        target: usize,
        /// 0, 1, 2 for x, y, z.
        axis: usize,
    },
    /// Translation `i` of the instrument pose (the arm's reference frame in the instrument's),
    /// mm.
    InstrumentTranslation(usize),
    /// Small rotation `i` (about x, y, z, applied after the start rotation) of the instrument
    /// pose, rad.
    InstrumentRotation(usize),
}

impl Unknown {
    /// A readable name with unit.
    pub fn name(&self, artefacts: &Artefacts) -> String {
        const XYZ: [&str; 3] = ["x", "y", "z"];
        match *self {
            Unknown::Machine(p) => p.name(),
            Unknown::TargetCentre { target, axis } => {
                let t = &artefacts.targets[target];
                let kind = match t.kind {
                    TargetKind::Nest => "nest",
                    TargetKind::Sphere { .. } => "sphere",
                };
                // a target already named after its kind (`sphere_25`) is not prefixed again
                // (`sphere_25_x_mm`, not `sphere_sphere_25_x_mm`), unless a target of that
                // kind is named what is left (`25`): the names stay one per unknown
                let plain = t.name.strip_prefix(kind).and_then(|r| r.strip_prefix('_'));
                let clash = plain.is_some_and(|rest| {
                    artefacts.targets.iter().any(|o| {
                        o.name == rest
                            && std::mem::discriminant(&o.kind) == std::mem::discriminant(&t.kind)
                    })
                });
                if plain.is_some() && !clash {
                    format!("{}_{}_mm", t.name, XYZ[axis.min(2)])
                } else {
                    format!("{kind}_{}_{}_mm", t.name, XYZ[axis.min(2)])
                }
            }
            Unknown::InstrumentTranslation(i) => format!("instrument_t{}_mm", XYZ[i.min(2)]),
            Unknown::InstrumentRotation(i) => format!("instrument_w{}_rad", XYZ[i.min(2)]),
        }
    }

    /// Whether this is an angle (rad) rather than a length (mm).
    pub fn is_angle(&self) -> bool {
        match self {
            Unknown::Machine(p) => p.is_angle(),
            Unknown::InstrumentRotation(_) => true,
            _ => false,
        }
    }

    /// Whether this unknown belongs to the machine (what a calibration changes) rather than
    /// to the artefacts or the instrument.
    pub fn is_machine(&self) -> bool {
        matches!(self, Unknown::Machine(_))
    }
}

/// Which machine parameters may be identified (`--params`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ParamSelection {
    params: Vec<Param>,
}

/// The per-link keys of `--params`, with the parameter they select.
const LINK_KEYS: [(&str, LinkParam); 6] = [
    ("theta_offset", LinkParam::ThetaOffset),
    ("d", LinkParam::D),
    ("b", LinkParam::B),
    ("a", LinkParam::A),
    ("alpha", LinkParam::DAlpha),
    ("dalpha", LinkParam::DAlpha),
];

impl ParamSelection {
    /// Every geometric parameter of a `dof`-joint machine: per link `theta_offset, d, b, a`
    /// and the twist, the probe vector, the base pose.
    pub fn all(dof: usize) -> Self {
        let mut params = Vec::new();
        for k in 0..dof {
            for lp in [
                LinkParam::ThetaOffset,
                LinkParam::D,
                LinkParam::B,
                LinkParam::A,
                LinkParam::DAlpha,
            ] {
                params.push(Param::Link(k, lp));
            }
        }
        params.extend((0..3).map(Param::Tip));
        params.extend((0..3).map(Param::BaseTranslation));
        params.extend((0..3).map(Param::BaseRotation));
        ParamSelection { params }
    }

    /// Parse a comma-separated selection: `all`; a kind for every link (`theta_offset`, `d`,
    /// `b`, `a`, `alpha` or `dalpha` — the twist either way); `probe` (or `tip`); `base`;
    /// `linkK` (every parameter of link K); `linkK.KIND`. Kinds and links are 1-based.
    ///
    /// ```
    /// use armcal::identify::ParamSelection;
    /// let s = ParamSelection::parse("dalpha,link3.a,probe", 6)?;
    /// assert_eq!(s.params().len(), 6 + 1 + 3);
    /// assert!(ParamSelection::parse("link8.a", 7).is_err());
    /// # Ok::<(), String>(())
    /// ```
    pub fn parse(spec: &str, dof: usize) -> Result<Self, String> {
        let all = Self::all(dof).params;
        let mut chosen: Vec<Param> = Vec::new();
        let kinds = "theta_offset, d, b, a, alpha, dalpha";
        for raw in spec.split(',') {
            let tok = raw.trim();
            let add: Vec<Param> = if tok == "all" {
                all.clone()
            } else if tok == "probe" || tok == "tip" {
                (0..3).map(Param::Tip).collect()
            } else if tok == "base" {
                (0..3)
                    .map(Param::BaseTranslation)
                    .chain((0..3).map(Param::BaseRotation))
                    .collect()
            } else if let Some((_, lp)) = LINK_KEYS.iter().find(|(k, _)| *k == tok) {
                (0..dof).map(|k| Param::Link(k, *lp)).collect()
            } else if let Some(rest) = tok.strip_prefix("link") {
                let (num, kind) = match rest.split_once('.') {
                    Some((n, k)) => (n, Some(k)),
                    None => (rest, None),
                };
                let k: usize = num
                    .parse()
                    .ok()
                    .filter(|k| (1..=dof).contains(k))
                    .ok_or_else(|| {
                        format!("`{tok}`: the machine's links are link1 .. link{dof}")
                    })?;
                match kind {
                    None => all
                        .iter()
                        .copied()
                        .filter(|p| matches!(p, Param::Link(j, _) if *j == k - 1))
                        .collect(),
                    Some(kind) => {
                        let (_, lp) = LINK_KEYS
                            .iter()
                            .find(|(key, _)| *key == kind)
                            .ok_or_else(|| format!("`{tok}`: unknown kind `{kind}` ({kinds})"))?;
                        vec![Param::Link(k - 1, *lp)]
                    }
                }
            } else {
                return Err(format!(
                    "unknown parameter selection `{tok}` (all, {kinds}, probe, base, linkK, \
                     linkK.KIND)"
                ));
            };
            for p in add {
                if !chosen.contains(&p) {
                    chosen.push(p);
                }
            }
        }
        // keep the canonical order
        chosen.sort_by_key(|p| all.iter().position(|q| q == p));
        Ok(ParamSelection { params: chosen })
    }

    /// Exactly these parameters of a `dof`-joint machine (in canonical order, each once): for
    /// a caller that knows what to identify, such as the free parameters of an earlier
    /// identification ([`super::Identification::params`]). An error names a parameter the
    /// machine does not have.
    ///
    /// ```
    /// use armcal::identify::ParamSelection;
    /// use armcal::kinematics::{LinkParam, Param};
    /// let s = ParamSelection::of(&[Param::Tip(2), Param::Link(1, LinkParam::A)], 6)?;
    /// assert_eq!(s.params(), &[Param::Link(1, LinkParam::A), Param::Tip(2)]);
    /// assert!(ParamSelection::of(&[Param::Link(6, LinkParam::A)], 6).is_err());
    /// # Ok::<(), String>(())
    /// ```
    pub fn of(params: &[Param], dof: usize) -> Result<Self, String> {
        let all = Self::all(dof).params;
        if let Some(p) = params.iter().find(|p| !all.contains(p)) {
            return Err(format!("{p:?} is not a parameter of a {dof}-joint machine"));
        }
        let chosen: Vec<Param> = all.into_iter().filter(|p| params.contains(p)).collect();
        Ok(ParamSelection { params: chosen })
    }

    /// The selected parameters, in canonical order.
    pub fn params(&self) -> &[Param] {
        &self.params
    }
}

/// The full state of the model: the machine, every target centre, the instrument pose.
#[derive(Debug, Clone)]
pub struct State {
    /// The machine.
    pub machine: Machine,
    /// Centres of the targets (artefact order), mm.
    pub centres_mm: Vec<Vector3<Real>>,
    /// Instrument translation, mm.
    pub inst_t: Vector3<Real>,
    /// Instrument small rotation after `r0`, rad.
    pub inst_w: [Real; 3],
}

impl State {
    /// The value of one unknown.
    pub fn get(&self, u: Unknown) -> Real {
        match u {
            Unknown::Machine(p) => param_value(&self.machine, p),
            Unknown::TargetCentre { target, axis } => self.centres_mm[target][axis],
            Unknown::InstrumentTranslation(i) => self.inst_t[i],
            Unknown::InstrumentRotation(i) => self.inst_w[i],
        }
    }
}

/// Where each observation's residuals start, and how many it has.
#[derive(Debug, Clone)]
pub(crate) struct Layout {
    pub offsets: Vec<usize>,
    pub sizes: Vec<usize>,
    pub n_residuals: usize,
}

impl Layout {
    fn new(data: &[Observation], n_lengths: usize) -> Self {
        let mut offsets = Vec::with_capacity(data.len() + n_lengths);
        let mut sizes = Vec::with_capacity(data.len() + n_lengths);
        let mut at = 0;
        for o in data {
            let s = match o.kind {
                ObsKind::Sphere { .. } => 1,
                _ => 3,
            };
            offsets.push(at);
            sizes.push(s);
            at += s;
        }
        for _ in 0..n_lengths {
            offsets.push(at);
            sizes.push(1);
            at += 1;
        }
        Layout {
            offsets,
            sizes,
            n_residuals: at,
        }
    }
}

/// The whitening of one row: a 3x3 `L^-1` for 3-D rows, a scale for 1-D rows.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Whiten {
    M(Matrix3<Real>),
    S(Real),
}

/// The identification problem over a chosen set of free unknowns.
pub struct Problem<'a> {
    pub(crate) artefacts: &'a Artefacts,
    pub(crate) data: &'a [Observation],
    /// The free unknowns, in the order of the solution vector.
    pub(crate) free: Vec<Unknown>,
    /// The state the free unknowns are applied to (held ones keep these values).
    pub(crate) base: State,
    /// Start rotation of the instrument.
    pub(crate) r0: Matrix3<Real>,
    /// Whether point rows go through an instrument pose.
    pub(crate) has_instrument: bool,
    pub(crate) layout: Layout,
    /// Per row (observations then lengths); `None`: unweighted.
    pub(crate) weights: Option<Vec<Whiten>>,
}

/// How the machine's columns (derivatives of the probe point) become a row's.
enum Tip {
    /// As they are (a point in the machine's frame, a nest).
    Same,
    /// Turned by the instrument rotation (a point in the instrument's frame).
    Turned(Matrix3<Real>),
    /// Along a unit vector (a sphere's radial distance: one residual).
    Along(Vector3<Real>),
}

/// Pose `lane`'s column of one parameter, of four poses' columns.
#[inline(always)]
fn lane_column(c: &Columns4, lane: usize) -> Vector3<Real> {
    Vector3::new(c[0][lane], c[1][lane], c[2][lane])
}

/// Where [`Problem::row`] writes the machine's columns: `size` rows of `jac` (row-major, `n`
/// values each), from the columns of the row's pose: lane `lane` of `values`.
struct MachineOut<'j, 'c> {
    jac: &'j mut [Real],
    n: usize,
    size: usize,
    ctx: &'c EvalContext,
    values: &'c [Columns4],
    lane: usize,
}

impl MachineOut<'_, '_> {
    /// Write each column turned by `tip` and whitened by `whiten` (one pass over the
    /// columns; a specialised loop for each kind of row and weight).
    #[inline(always)]
    fn write_tip(self, tip: &Tip, whiten: impl Fn(Vector3<Real>) -> Vector3<Real>) {
        match tip {
            Tip::Same => self.write(whiten),
            Tip::Turned(r) => self.write(|c| whiten(r * c)),
            Tip::Along(u) => self.write(|c| whiten(Vector3::new(u.dot(&c), 0.0, 0.0))),
        }
    }

    /// Write `f` of each column into the row's residuals' rows.
    #[inline(always)]
    fn write(self, f: impl Fn(Vector3<Real>) -> Vector3<Real>) {
        let (n, tail) = (self.n, self.ctx.tail);
        if n == 0 {
            return;
        }
        if tail == 0 {
            // the machine's columns among the others
            for ((j, _), c) in self.ctx.machine_cols.iter().zip(self.values) {
                let v = f(lane_column(c, self.lane));
                for k in 0..self.size {
                    self.jac[k * n + j] = v[k];
                }
            }
            return;
        }
        // the usual layout: the machine's columns are the row's last ones, in order
        let cols = n - tail..n;
        if self.size == 3 {
            let (r0, rest) = self.jac.split_at_mut(n);
            let (r1, r2) = rest.split_at_mut(n);
            let dst = r0[cols.clone()]
                .iter_mut()
                .zip(r1[cols.clone()].iter_mut())
                .zip(r2[cols].iter_mut());
            for (((a, b), c), v) in dst.zip(self.values) {
                let w = f(lane_column(v, self.lane));
                *a = w[0];
                *b = w[1];
                *c = w[2];
            }
        } else {
            for (a, v) in self.jac[cols].iter_mut().zip(self.values) {
                *a = f(lane_column(v, self.lane))[0];
            }
        }
    }
}

impl<'a> Problem<'a> {
    /// Set up the problem. `base` holds the start values of every unknown.
    pub(crate) fn new(
        artefacts: &'a Artefacts,
        data: &'a [Observation],
        free: Vec<Unknown>,
        base: State,
        r0: Matrix3<Real>,
        has_instrument: bool,
    ) -> Self {
        Problem {
            artefacts,
            data,
            free,
            base,
            r0,
            has_instrument,
            layout: Layout::new(data, artefacts.lengths.len()),
            weights: None,
        }
    }

    /// Number of residuals.
    pub fn n_residuals(&self) -> usize {
        self.layout.n_residuals
    }

    /// The free unknowns.
    pub fn free(&self) -> &[Unknown] {
        &self.free
    }

    /// The values of the free unknowns in the base state.
    pub fn x0(&self) -> DVector<Real> {
        DVector::from_iterator(self.free.len(), self.free.iter().map(|u| self.base.get(*u)))
    }

    /// The state with the free unknowns set to `x`.
    pub fn state(&self, x: &DVector<Real>) -> Result<State, IdentifyError> {
        let mut s = self.base.clone();
        let mut m = s.machine.clone();
        for (u, v) in self.free.iter().zip(x.iter()) {
            match *u {
                Unknown::Machine(p) => m = with_param(&m, p, *v)?,
                Unknown::TargetCentre { target, axis } => s.centres_mm[target][axis] = *v,
                Unknown::InstrumentTranslation(i) => s.inst_t[i] = *v,
                Unknown::InstrumentRotation(i) => s.inst_w[i] = *v,
            }
        }
        s.machine = m;
        Ok(s)
    }

    /// The instrument rotation of a state and the axes of its small-rotation unknowns.
    pub(crate) fn instrument_rotation(&self, w: &[Real; 3]) -> (Matrix3<Real>, [Vector3<Real>; 3]) {
        let rz = Rotation3::from_axis_angle(&Vector3::z_axis(), w[2]);
        let ry = Rotation3::from_axis_angle(&Vector3::y_axis(), w[1]);
        let rx = Rotation3::from_axis_angle(&Vector3::x_axis(), w[0]);
        let r = self.r0 * (rz * ry * rx).matrix();
        let ax = self.r0 * (rz * ry * Vector3::x());
        let ay = self.r0 * (rz * Vector3::y());
        let az = self.r0 * Vector3::z();
        (r, [ax, ay, az])
    }

    /// Plain residuals (mm, not whitened) of a state: per observation its vector, then the
    /// lengths. Non-finite values make the state invalid (`None`).
    pub fn residual_blocks(&self, s: &State) -> Option<Vec<Vector3<Real>>> {
        let chain = Chain::new(&s.machine);
        let (r, _) = self.instrument_rotation(&s.inst_w);
        let mut out = Vec::with_capacity(self.layout.sizes.len());
        let chunk_of = probe_points(&chain, self.data);
        for (o, p) in self.data.iter().zip(&chunk_of) {
            let p = Vector3::from(*p);
            let e = match &o.kind {
                ObsKind::Point { point_mm } => {
                    let x = Vector3::from(*point_mm);
                    if self.has_instrument {
                        r * p + s.inst_t - x
                    } else {
                        p - x
                    }
                }
                ObsKind::Nest { target } => p - s.centres_mm[*target],
                ObsKind::Sphere { target } => {
                    let rho = self.sphere_radius(*target, &s.machine);
                    Vector3::new((p - s.centres_mm[*target]).norm() - rho, 0.0, 0.0)
                }
            };
            out.push(e);
        }
        for l in &self.artefacts.lengths {
            let d = (s.centres_mm[l.between[0]] - s.centres_mm[l.between[1]]).norm();
            out.push(Vector3::new(d - l.length_mm, 0.0, 0.0));
        }
        out.iter()
            .all(|e| e.iter().all(|v| v.is_finite()))
            .then_some(out)
    }

    fn sphere_radius(&self, target: usize, m: &Machine) -> Real {
        match self.artefacts.targets[target].kind {
            TargetKind::Sphere { diameter_mm } => 0.5 * (diameter_mm + m.probe().ball_diameter_mm),
            TargetKind::Nest => 0.0,
        }
    }

    /// Residuals (whitened if weighted) at `x`, without the Jacobian: the forward kinematics
    /// alone, for the solver's trial steps.
    pub fn residuals(&self, x: &DVector<Real>) -> Option<DVector<Real>> {
        let s = self.state(x).ok()?;
        let blocks = self.residual_blocks(&s)?;
        let mut res = DVector::zeros(self.layout.n_residuals);
        for (i, (b, (off, size))) in blocks
            .iter()
            .zip(self.layout.offsets.iter().zip(&self.layout.sizes))
            .enumerate()
        {
            let w = match self.weights.as_ref().map(|w| w[i]) {
                Some(Whiten::M(l)) => l * b,
                Some(Whiten::S(k)) => b * k,
                None => *b,
            };
            for k in 0..*size {
                res[off + k] = w[k];
            }
        }
        Some(res)
    }

    /// What every row's evaluation at `x` shares: the state, its chain, the instrument
    /// rotation and where each free unknown sits; `None` if `x` is not a valid state.
    fn context(&self, x: &DVector<Real>) -> Option<EvalContext> {
        let s = self.state(x).ok()?;
        let (r, axes) = self.instrument_rotation(&s.inst_w);
        // where each free unknown sits, by kind
        let machine_cols: Vec<(usize, Param)> = self
            .free
            .iter()
            .enumerate()
            .filter_map(|(j, u)| match u {
                Unknown::Machine(p) => Some((j, *p)),
                _ => None,
            })
            .collect();
        let centre_col = |target: usize, axis: usize| {
            self.free
                .iter()
                .position(|u| *u == Unknown::TargetCentre { target, axis })
        };
        let inst_cols: Vec<(usize, Unknown)> = self
            .free
            .iter()
            .enumerate()
            .filter(|(_, u)| {
                matches!(
                    u,
                    Unknown::InstrumentTranslation(_) | Unknown::InstrumentRotation(_)
                )
            })
            .map(|(j, u)| (j, *u))
            .collect();
        let centre_cols: Vec<[Option<usize>; 3]> = (0..self.artefacts.targets.len())
            .map(|t| [centre_col(t, 0), centre_col(t, 1), centre_col(t, 2)])
            .collect();
        let params: Vec<Param> = machine_cols.iter().map(|(_, p)| *p).collect();
        let kernel = ParamColumns::new(&s.machine, &params);
        let tail = machine_tail(&machine_cols, self.free.len());
        Some(EvalContext {
            s,
            kernel,
            r,
            axes,
            machine_cols,
            tail,
            inst_cols,
            centre_cols,
        })
    }

    /// The whitened residuals (`res`, up to 3) and Jacobian rows (`jac`, row-major, `n`
    /// values per residual, zero where the row does not depend on an unknown: the caller
    /// passes zeros, except that the machine's columns may hold anything, as every row
    /// overwrites them) of row `i` (an observation, or a length for `i >= data.len()`). Returns
    /// how many residuals the row has and the span of the columns other than the machine's
    /// that it wrote (all the others it left as they were, or zeroed); `None` where the model
    /// cannot be evaluated (a probe ball at a sphere's centre, two length targets at one
    /// place). `extra` is scratch (the columns other than the machine's that the row touches).
    #[inline(always)]
    fn row(
        &self,
        ctx: &EvalContext,
        extra: &mut Vec<(usize, Vector3<Real>)>,
        i: usize,
        pose: (Vector3<Real>, &[Columns4], usize),
        res: &mut [Real; 3],
        jac: &mut [Real],
    ) -> Option<(usize, SparseSpan)> {
        let n = self.free.len();
        let nobs = self.data.len();
        let s = &ctx.s;
        if i >= nobs {
            let l = &self.artefacts.lengths[i - nobs];
            let [a, b] = l.between;
            let d = s.centres_mm[a] - s.centres_mm[b];
            let dist = d.norm();
            if dist <= 0.0 {
                return None;
            }
            let u = d / dist;
            let k = match self.weights.as_ref().map(|w| w[i]) {
                Some(Whiten::S(k)) => k,
                _ => 1.0,
            };
            res[0] = k * (dist - l.length_mm);
            // (a block's rows are not all zeroed between blocks: the machine's columns are
            // left to be rewritten, and a length has none)
            jac[..n].iter_mut().for_each(|v| *v = 0.0);
            let mut span = SparseSpan { start: n, end: 0 };
            for axis in 0..3 {
                for (t, sign) in [(a, 1.0), (b, -1.0)] {
                    if let Some(j) = ctx.centre_cols[t][axis] {
                        jac[j] += sign * (k * u[axis]);
                        span.start = span.start.min(j);
                        span.end = span.end.max(j + 1);
                    }
                }
            }
            if span.start >= span.end {
                span = SparseSpan::default();
            }
            return Some((1, span));
        }
        let o = &self.data[i];
        // the probe point and the machine's columns at this row's pose
        let (p, machine_values, lane) = pose;
        // the other columns the row touches (instrument or centre), after the machine's
        extra.clear();
        let r = &ctx.r;
        let (e, size, tf) = match &o.kind {
            ObsKind::Point { point_mm } => {
                let x = Vector3::from(*point_mm);
                if self.has_instrument {
                    let rp = r * p;
                    for (j, u) in &ctx.inst_cols {
                        let c = match u {
                            Unknown::InstrumentTranslation(k) => {
                                let mut e = Vector3::zeros();
                                e[*k] = 1.0;
                                e
                            }
                            Unknown::InstrumentRotation(k) => ctx.axes[*k].cross(&rp),
                            _ => Vector3::zeros(),
                        };
                        extra.push((*j, c));
                    }
                    (rp + s.inst_t - x, 3, Tip::Turned(*r))
                } else {
                    (p - x, 3, Tip::Same)
                }
            }
            ObsKind::Nest { target } => {
                for (axis, c) in ctx.centre_cols[*target].iter().enumerate() {
                    if let Some(j) = c {
                        let mut e = Vector3::zeros();
                        e[axis] = -1.0;
                        extra.push((*j, e));
                    }
                }
                (p - s.centres_mm[*target], 3, Tip::Same)
            }
            ObsKind::Sphere { target } => {
                let d = p - s.centres_mm[*target];
                let dist = d.norm();
                if dist <= 0.0 {
                    return None;
                }
                let u = d / dist;
                for (axis, c) in ctx.centre_cols[*target].iter().enumerate() {
                    if let Some(j) = c {
                        extra.push((*j, Vector3::new(-u[axis], 0.0, 0.0)));
                    }
                }
                let rho = self.sphere_radius(*target, &s.machine);
                (Vector3::new(dist - rho, 0.0, 0.0), 1, Tip::Along(u))
            }
        };
        let w = self.weights.as_ref().map(|w| w[i]);
        let put = |v: Vector3<Real>| -> Vector3<Real> {
            match w {
                Some(Whiten::M(l)) => l * v,
                Some(Whiten::S(k)) => v * k,
                None => v,
            }
        };
        let ew = put(e);
        // (element by element: a copy of one to three values is not worth a `memcpy` call)
        for k in 0..size {
            res[k] = ew[k];
        }
        // the machine's columns turned into the row's and whitened, straight into the block
        let out = MachineOut {
            jac,
            n,
            size,
            ctx,
            values: machine_values,
            lane,
        };
        match w {
            None => out.write_tip(&tf, |v| v),
            Some(Whiten::S(k)) => out.write_tip(&tf, move |v| v * k),
            Some(Whiten::M(l)) => out.write_tip(&tf, move |v| l * v),
        }
        let mut span = SparseSpan { start: n, end: 0 };
        for (j, c) in extra.iter() {
            let cw = put(*c);
            for k in 0..size {
                jac[k * n + j] = cw[k];
            }
            span.start = span.start.min(*j);
            span.end = span.end.max(*j + 1);
        }
        if span.start >= span.end {
            span = SparseSpan::default();
        }
        Some((size, span))
    }

    /// Residuals and Jacobian (whitened if weighted) at `x`; `None` if the model cannot be
    /// evaluated there (an invalid machine, non-finite values).
    pub fn eval(&self, x: &DVector<Real>) -> Option<(DVector<Real>, DMatrix<Real>)> {
        let ctx = self.context(x)?;
        let mut extra = Vec::new();
        let n = self.free.len();
        let m = self.layout.n_residuals;
        let mut res = DVector::zeros(m);
        let mut jac = DMatrix::zeros(m, n);
        let mut row_jac = vec![0.0; 3 * n];
        let mut row_res = [0.0; 3];
        let mut values = vec![[[0.0; 4]; 3]; ctx.kernel.len()];
        let mut tips = [Vector3::zeros(); 4];
        let jm = jac.as_mut_slice();
        for i in 0..self.layout.sizes.len() {
            row_jac.iter_mut().for_each(|v| *v = 0.0);
            let tip = match self.data.get(i) {
                Some(o) => {
                    let q = o.joints_rad.as_slice();
                    ctx.kernel.eval4([q; 4], &mut values, &mut tips);
                    tips[0]
                }
                None => Vector3::zeros(),
            };
            let (size, _) = self.row(
                &ctx,
                &mut extra,
                i,
                (tip, &values, 0),
                &mut row_res,
                &mut row_jac,
            )?;
            let row = self.layout.offsets[i];
            res.as_mut_slice()[row..row + size].copy_from_slice(&row_res[..size]);
            // column-major: entry (row, j) is at j * m + row
            for k in 0..size {
                for j in 0..n {
                    jm[j * m + row + k] = row_jac[k * n + j];
                }
            }
        }
        (all_finite(res.as_slice()) && all_finite(jac.as_slice())).then_some((res, jac))
    }

    /// The residuals and the Jacobian's rows of rows `rows_of` (observations, then lengths)
    /// in blocks of at most [`BLOCK_ROWS`] residuals: `sink(jac, res, spans)` gets each block
    /// (`jac` row-major, `n` values per row, `spans` the columns other than the machine's that
    /// each row may be non-zero in; the block is writable, but only a sink that says so,
    /// [`BlockUse::Overwrite`], may change it), and `res` gets the residuals (from the first
    /// row's offset on). The Jacobian is never held whole. `block` is the block's scratch
    /// ([`BLOCK_ROWS`] `* n` values, zero but for the machine's columns, and left so) with
    /// what the sink does to it. `None` if the model cannot be evaluated or a residual (or,
    /// for [`BlockUse::Overwrite`], a Jacobian value) is not finite.
    fn stream_rows(
        &self,
        ctx: &EvalContext,
        rows_of: std::ops::Range<usize>,
        res: &mut [Real],
        block: (&mut [Real], BlockUse),
        sink: impl FnMut(&mut [Real], &[Real], &[SparseSpan]),
    ) -> Option<()> {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: `stream_rows_avx2` only needs AVX2, which the CPU was just seen to have.
            return unsafe { self.stream_rows_avx2(ctx, rows_of, res, block, sink) };
        }
        self.stream_rows_portable(ctx, rows_of, res, block, sink)
    }

    /// [`Problem::stream_rows`] compiled for AVX2 (the same IEEE operations, in wider
    /// registers: the same bits).
    ///
    /// # Safety
    /// The CPU must support AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn stream_rows_avx2(
        &self,
        ctx: &EvalContext,
        rows_of: std::ops::Range<usize>,
        res: &mut [Real],
        block: (&mut [Real], BlockUse),
        sink: impl FnMut(&mut [Real], &[Real], &[SparseSpan]),
    ) -> Option<()> {
        self.stream_rows_portable(ctx, rows_of, res, block, sink)
    }

    #[inline(always)]
    fn stream_rows_portable(
        &self,
        ctx: &EvalContext,
        rows_of: std::ops::Range<usize>,
        res: &mut [Real],
        (blk, block_use): (&mut [Real], BlockUse),
        mut sink: impl FnMut(&mut [Real], &[Real], &[SparseSpan]),
    ) -> Option<()> {
        let n = self.free.len();
        let mut extra = Vec::with_capacity(ctx.machine_cols.len() + 6);
        let blk = &mut blk[..BLOCK_ROWS * n];
        let mut blk_res = [0.0; BLOCK_ROWS];
        let mut spans = [SparseSpan::default(); BLOCK_ROWS];
        let mut rows = 0;
        let mut row_res = [0.0; 3];
        let end = rows_of.end;
        let base = self.layout.offsets.get(rows_of.start).copied().unwrap_or(0);
        // the machine's columns four poses at a time (from the range's start; a last group
        // of fewer repeats its last pose in the lanes left over, which are not read)
        let mut values = vec![[[0.0; 4]; 3]; ctx.kernel.len()];
        let mut tips = [Vector3::zeros(); 4];
        let nobs = self.data.len();
        for i in rows_of.clone() {
            let l = (i - rows_of.start) % 4;
            if i < nobs && l == 0 {
                let last = nobs.min(end) - 1;
                let q = |d: usize| self.data[(i + d).min(last)].joints_rad.as_slice();
                ctx.kernel
                    .eval4([q(0), q(1), q(2), q(3)], &mut values, &mut tips);
            }
            let pose = (tips[l], values.as_slice(), l);
            let (size, span) = self.row(
                ctx,
                &mut extra,
                i,
                pose,
                &mut row_res,
                &mut blk[rows * n..(rows + 3) * n],
            )?;
            let at = self.layout.offsets[i] - base;
            // (element by element: a copy of one to three values is not worth a `memcpy` call)
            #[allow(clippy::manual_memcpy)]
            for k in 0..size {
                res[at + k] = row_res[k];
                blk_res[rows + k] = row_res[k];
                spans[rows + k] = span;
            }
            rows += size;
            if rows + 3 > BLOCK_ROWS || i + 1 == end {
                // the residuals are checked here, and so is the Jacobian where the sink
                // overwrites the block; a sink that only sums it has its sums checked instead
                // (a non-finite value makes its column's sum of squares non-finite:
                // `Problem::normal_equations`)
                let jac_checked = block_use == BlockUse::Read || all_finite(&blk[..rows * n]);
                if !(jac_checked && all_finite(&blk_res[..rows])) {
                    return None;
                }
                sink(&mut blk[..rows * n], &blk_res[..rows], &spans[..rows]);
                clear_block(&mut blk[..rows * n], n, ctx.tail, &spans[..rows], block_use);
                rows = 0;
            }
        }
        Some(())
    }

    /// The rows in chunks of at least [`CHUNK_ROWS`], at most [`MAX_CHUNKS`] of them (the
    /// last chunk takes the lengths too), each with the place of its first residual.
    fn chunks(&self) -> Vec<(std::ops::Range<usize>, usize)> {
        let total = self.layout.sizes.len();
        let nobs = self.data.len();
        let size = CHUNK_ROWS.max(nobs.div_ceil(MAX_CHUNKS).div_ceil(4) * 4);
        let mut out = Vec::with_capacity(MAX_CHUNKS + 1);
        let mut i = 0;
        while i < total {
            let mut end = (i + size).min(total);
            if end >= nobs {
                end = total;
            }
            out.push((i..end, self.layout.offsets[i]));
            i = end;
        }
        out
    }

    /// Residuals (whitened if weighted) and the normal equations `J^T J`, `J^T r` at `x`,
    /// summed over blocks of rows without holding the Jacobian; `None` if the model cannot be
    /// evaluated there. The chunks of rows ([`CHUNK_ROWS`]) are summed on rayon's threads, each
    /// into sums of its own, which are then added in the chunks' order: the bits do not depend
    /// on the number of threads.
    pub fn normal_equations(&self, x: &DVector<Real>) -> Option<(DVector<Real>, NormalEquations)> {
        let ctx = self.context(x)?;
        // the leading artefact centres are sparse columns (the free unknowns list them first)
        let n_sparse = self
            .free
            .iter()
            .take_while(|u| matches!(u, Unknown::TargetCentre { .. }))
            .count();
        let n = self.free.len();
        let m = self.layout.n_residuals;
        let chunks = self.chunks();
        let mut res = DVector::zeros(m);
        // each residual's group (a data kind, or the lengths): the sums are kept per group,
        // so that the noise of each can be estimated from the same pass
        let group_of = |i: usize| {
            if i < self.data.len() {
                kind_index(&self.data[i].kind)
            } else {
                3
            }
        };
        let mut present = [false; 4];
        for i in 0..self.layout.sizes.len() {
            present[group_of(i)] = true;
        }
        let split = present.iter().filter(|p| **p).count() > 1;
        let parts: Vec<Option<[Option<NormalAccumulator>; 4]>> = {
            // the residual vector cut at the chunks' first residuals
            let mut slices = Vec::with_capacity(chunks.len());
            let mut rest = res.as_mut_slice();
            for (k, (_, at)) in chunks.iter().enumerate() {
                let next = chunks.get(k + 1).map_or(m, |c| c.1);
                let (head, tail) = rest.split_at_mut(next - at);
                slices.push(head);
                rest = tail;
            }
            chunks
                .par_iter()
                .zip(slices.into_par_iter())
                // (each of rayon's jobs keeps one block for all its chunks: it is left zero
                // but for the machine's columns, which every row rewrites)
                .map_init(
                    || vec![0.0; BLOCK_ROWS * n],
                    |blk, ((rows, _), out)| {
                        let mut accs: [Option<NormalAccumulator>; 4] = [None, None, None, None];
                        // the group of each residual of the chunk, in order
                        let groups: Vec<u8> = rows
                            .clone()
                            .flat_map(|i| {
                                std::iter::repeat(group_of(i) as u8).take(self.layout.sizes[i])
                            })
                            .collect();
                        let mut at = 0;
                        let block = (blk.as_mut_slice(), BlockUse::Read);
                        self.stream_rows(&ctx, rows.clone(), out, block, |jac, r, spans| {
                            let k = spans.len();
                            let mut s = 0;
                            while s < k {
                                let g = if split { groups[at + s] } else { 0 };
                                let mut e = s + 1;
                                while e < k && (!split || groups[at + e] == g) {
                                    e += 1;
                                }
                                accs[g as usize]
                                    .get_or_insert_with(|| NormalAccumulator::new(n, n_sparse))
                                    .add_rows_spanned(&jac[s * n..e * n], &r[s..e], &spans[s..e]);
                                s = e;
                            }
                            at += k;
                        })?;
                        Some(accs)
                    },
                )
                .collect()
        };
        let mut by_group: [Option<NormalAccumulator>; 4] = [None, None, None, None];
        for p in parts {
            for (g, acc) in p?.into_iter().enumerate() {
                if let Some(acc) = acc {
                    match &mut by_group[g] {
                        Some(t) => t.merge(&acc),
                        slot => *slot = Some(acc),
                    }
                }
            }
        }
        let mut total = NormalAccumulator::new(n, n_sparse);
        for acc in by_group.iter().flatten() {
            total.merge(acc);
        }
        let mut ne = total.finish();
        // a non-finite value of the Jacobian shows in its column's sum of squares (squares
        // cannot cancel it): the rows' own check (`stream_rows`) left it to this one
        if !(all_finite(ne.g.as_slice()) && (0..n).all(|k| ne.a[(k, k)].is_finite())) {
            return None;
        }
        if split {
            ne.groups = by_group
                .into_iter()
                .enumerate()
                .filter_map(|(g, acc)| {
                    acc.map(|a| {
                        let f = a.finish();
                        (g, f.a, f.g)
                    })
                })
                .collect();
        }
        Some((res, ne))
    }

    /// The triangular factor `R` of the (whitened) Jacobian at `x` (`J = Q R`), by Householder
    /// reflections block of rows by block of rows ([`RowQr`]) without holding the Jacobian;
    /// `None` if the model cannot be evaluated there.
    pub fn r_factor(&self, x: &DVector<Real>) -> Option<DMatrix<Real>> {
        let ctx = self.context(x)?;
        let mut qr = RowQr::new(self.free.len());
        let mut res = vec![0.0; self.layout.n_residuals];
        let mut blk = vec![0.0; BLOCK_ROWS * self.free.len()];
        self.stream_rows(
            &ctx,
            0..self.layout.sizes.len(),
            &mut res,
            (&mut blk, BlockUse::Overwrite),
            |jac, _, spans| qr.add_rows(jac, spans.len()),
        )?;
        Some(qr.finish())
    }

    /// Whiten every row by a noise model, with the joint Jacobians of the state `s` (fixed
    /// weights: the noise's effect barely changes with small geometry changes).
    pub(crate) fn set_noise(&mut self, noise: &NoiseModel) -> Result<(), IdentifyError> {
        let ok = |v: Real| v.is_finite() && v >= 0.0;
        if !ok(noise.instrument_mm) || !ok(noise.encoder_arcsec) {
            return Err(IdentifyError::InvalidOption(
                "noise levels must be finite numbers >= 0".into(),
            ));
        }
        if noise.instrument_mm == 0.0 {
            return Err(IdentifyError::InvalidOption(
                "a noise model needs a non-zero instrument (probing) noise: encoder noise \
                 alone leaves a point's covariance singular at some postures"
                    .into(),
            ));
        }
        self.set_kind_noise([noise.instrument_mm; 3], noise.encoder_arcsec)
    }

    /// Whiten every row by a probing noise per data kind (`[point, nest, sphere]`, mm per
    /// axis; each > 0) and an encoder noise, and each length by its `std_mm`.
    pub(crate) fn set_kind_noise(
        &mut self,
        probe_mm: [Real; 3],
        encoder_arcsec: Real,
    ) -> Result<(), IdentifyError> {
        if probe_mm.iter().any(|v| !(v.is_finite() && *v > 0.0)) {
            return Err(IdentifyError::InvalidOption(
                "each data kind's noise must be a positive number of mm".into(),
            ));
        }
        let s = &self.base;
        let chain = Chain::new(&s.machine);
        let (r, _) = self.instrument_rotation(&s.inst_w);
        let s_enc = arcsec_to_rad(encoder_arcsec);
        let mut w = Vec::with_capacity(self.layout.sizes.len());
        if s_enc == 0.0 {
            // no encoder noise: every row's covariance is its kind's sigma^2 times the identity,
            // whatever the posture (a sphere row's too, along any direction), so each row is
            // whitened by 1 / sigma with no Jacobian to evaluate
            w.extend(
                self.data
                    .iter()
                    .map(|o| Whiten::S(1.0 / probe_mm[kind_index(&o.kind)])),
            );
        } else {
            // each row's covariance through its joint Jacobian, the rows on rayon's threads
            // (each row's weight is its own: the same bits on any number of threads)
            let has_instrument = self.has_instrument;
            let row_weight = |o: &Observation| -> Option<Whiten> {
                let s2 = probe_mm[kind_index(&o.kind)].powi(2);
                let (p, j) = chain.joint_jacobian(&o.joints_rad);
                let jr = match o.kind {
                    ObsKind::Point { .. } if has_instrument => r * &j,
                    _ => j,
                };
                let cov = Matrix3::identity() * s2 + &jr * jr.transpose() * (s_enc * s_enc);
                match o.kind {
                    ObsKind::Sphere { target } => {
                        let u = (Vector3::from(p) - s.centres_mm[target]).normalize();
                        let var = (u.transpose() * cov * u)[0];
                        Some(Whiten::S(1.0 / var.sqrt()))
                    }
                    _ => cov
                        .cholesky()
                        .and_then(|c| c.l().try_inverse())
                        .map(Whiten::M),
                }
            };
            let rows: Option<Vec<Whiten>> = self.data.par_iter().map(row_weight).collect();
            w.extend(rows.ok_or_else(|| {
                IdentifyError::InvalidOption(
                    "the noise model gives a singular row covariance".into(),
                )
            })?);
        }
        for l in &self.artefacts.lengths {
            if !(l.std_mm.is_finite() && l.std_mm > 0.0) {
                return Err(IdentifyError::InvalidOption(format!(
                    "a weighted identification needs each length's std_mm > 0 (got {})",
                    l.std_mm
                )));
            }
            w.push(Whiten::S(1.0 / l.std_mm.max(LENGTH_STD_FLOOR_MM)));
        }
        self.weights = Some(w);
        Ok(())
    }
}

/// The index of a row's data kind among `[point, nest, sphere]`.
pub(crate) fn kind_index(k: &ObsKind) -> usize {
    match k {
        ObsKind::Point { .. } => 0,
        ObsKind::Nest { .. } => 1,
        ObsKind::Sphere { .. } => 2,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::identify::observe;
    use crate::identify::simulate::{simulate_artefacts, ArtefactSimOptions};
    use crate::identify::solve::{
        levenberg_marquardt, levenberg_marquardt_normal, r_factor, LmOptions,
    };
    use crate::identify::{Length, Target};
    use crate::test_machines::arm7_like;

    /// A sum of `m` products computed in another order differs from the dense product's by
    /// at most about `m * eps` times the sum of the terms' magnitudes (`m` is 600 here, so
    /// about 7e-14); 1e-12 leaves room for the fused multiply-adds of the matrix product.
    const SUM_TOL: Real = 1e-12;

    /// The 7-axis arm with errors in every parameter (0.05 to 0.3 mm, 0.005 to 0.04 deg).
    fn truth() -> Machine {
        let mut m = arm7_like();
        for (i, p) in ParamSelection::all(7).params().iter().enumerate() {
            let d = if p.is_angle() {
                (0.005 + 0.005 * (i % 7) as Real).to_radians()
            } else {
                0.05 + 0.03 * (i % 9) as Real
            };
            let s = if i % 3 == 0 { -1.0 } else { 1.0 };
            m = with_param(&m, *p, param_value(&m, *p) + s * d).unwrap();
        }
        m
    }

    /// Three nests, a sphere, a length and reference points: every row kind, and the
    /// artefacts as the problem sees them (positions unknown).
    fn artefacts(known: bool) -> Artefacts {
        let at = |p: [Real; 3]| known.then_some(p);
        let nests = [
            [1000.0, 200.0, 300.0],
            [800.0, -650.0, 150.0],
            [1050.0, 300.0, 650.0],
        ];
        let mut targets: Vec<Target> = nests
            .iter()
            .enumerate()
            .map(|(i, p)| Target {
                name: format!("n{i}"),
                kind: TargetKind::Nest,
                position_mm: at(*p),
            })
            .collect();
        targets.push(Target {
            name: "s".into(),
            kind: TargetKind::Sphere { diameter_mm: 25.0 },
            position_mm: at([1050.0, -200.0, 450.0]),
        });
        let d01 = (Vector3::from(nests[0]) - Vector3::from(nests[1])).norm();
        Artefacts {
            targets,
            lengths: vec![Length {
                between: [0, 1],
                length_mm: d01,
                std_mm: 0.001,
            }],
            instrument_is_base: false,
        }
    }

    fn data() -> Vec<Observation> {
        let opts = ArtefactSimOptions {
            postures: 40,
            reference_points: 40,
            encoder_noise_arcsec: 2.0,
            probing_noise_mm: 0.005,
            seed: 3,
            ..ArtefactSimOptions::default()
        };
        simulate_artefacts(&truth(), &artefacts(true), &opts).unwrap()
    }

    /// Every candidate unknown (centres first, as `identify` orders them), and the start: the
    /// nominal machine, the centres 0.3 mm off.
    fn candidates_and_start(a: &Artefacts) -> (Vec<Unknown>, State) {
        let mut u: Vec<Unknown> = (0..a.targets.len())
            .flat_map(|target| (0..3).map(move |axis| Unknown::TargetCentre { target, axis }))
            .collect();
        u.extend((0..3).map(Unknown::InstrumentTranslation));
        u.extend((0..3).map(Unknown::InstrumentRotation));
        u.extend(
            ParamSelection::all(7)
                .params()
                .iter()
                .map(|p| Unknown::Machine(*p)),
        );
        let known = artefacts(true);
        let centres = known
            .targets
            .iter()
            .map(|t| Vector3::from(t.position_mm.unwrap()) + Vector3::new(0.3, -0.2, 0.1))
            .collect();
        let start = State {
            machine: arm7_like(),
            centres_mm: centres,
            inst_t: Vector3::zeros(),
            inst_w: [0.0; 3],
        };
        (u, start)
    }

    fn problems<'a>(a: &'a Artefacts, d: &'a [Observation]) -> Vec<Problem<'a>> {
        let (cands, start) = candidates_and_start(a);
        let plain = Problem::new(
            a,
            d,
            cands.clone(),
            start.clone(),
            Matrix3::identity(),
            true,
        );
        let mut weighted = Problem::new(a, d, cands, start, Matrix3::identity(), true);
        weighted
            .set_noise(&NoiseModel {
                instrument_mm: 0.005,
                encoder_arcsec: 2.0,
            })
            .unwrap();
        vec![plain, weighted]
    }

    /// The block finite check: every length around its 8-wide chunks, a non-finite value
    /// (NaN, +inf, -inf) at every place, in a chunk and in the tail, is seen; huge and
    /// negative-zero finite values are not taken for non-finite.
    /// A target named after its kind is not prefixed twice, unless that would give two
    /// unknowns one name (issue 19, stale text: `sphere_sphere_25_x_mm`).
    #[test]
    fn target_names_are_not_prefixed_twice() {
        let t = |name: &str, kind| Target {
            name: name.into(),
            kind,
            position_mm: None,
        };
        let sphere = TargetKind::Sphere { diameter_mm: 25.0 };
        let art = |targets| Artefacts {
            targets,
            lengths: vec![],
            instrument_is_base: true,
        };
        let name = |a: &Artefacts, target| Unknown::TargetCentre { target, axis: 1 }.name(a);
        let a = art(vec![t("sphere_25", sphere), t("hole_0", TargetKind::Nest)]);
        assert_eq!(name(&a, 0), "sphere_25_y_mm");
        assert_eq!(name(&a, 1), "nest_hole_0_y_mm");
        // `sphere_25` beside a sphere `25`: both keep the prefix, so the names stay distinct
        let a = art(vec![t("sphere_25", sphere), t("25", sphere)]);
        assert_eq!(name(&a, 0), "sphere_sphere_25_y_mm");
        assert_eq!(name(&a, 1), "sphere_25_y_mm");
        // a nest named `sphere_1` is a nest
        let a = art(vec![t("sphere_1", TargetKind::Nest)]);
        assert_eq!(name(&a, 0), "nest_sphere_1_y_mm");
    }

    #[test]
    fn all_finite_sees_every_non_finite_value() {
        for len in [0, 1, 7, 8, 9, 17, 130] {
            let ok: Vec<Real> = (0..len)
                .map(|i| if i % 2 == 0 { 1e300 } else { -0.0 })
                .collect();
            assert!(all_finite(&ok), "{len}");
            for at in 0..len {
                for bad in [Real::NAN, Real::INFINITY, Real::NEG_INFINITY] {
                    let mut v = ok.clone();
                    v[at] = bad;
                    assert!(!all_finite(&v), "{len} {at} {bad}");
                }
            }
        }
    }

    /// The normal equations summed over blocks of rows (sparse centre columns apart) are the
    /// dense Jacobian's `J^T J`, `J^T r` and column norms, and the residuals are the same bits.
    #[test]
    fn streamed_normal_equations_equal_the_dense_product() {
        let (a, d) = (artefacts(false), data());
        for p in problems(&a, &d) {
            let x = p.x0();
            assert!(p.n_residuals() > 400, "{}", p.n_residuals());
            assert_streamed_equals_dense(&p, &x);
        }
    }

    /// The streamed residuals are the dense evaluation's bit for bit, and the streamed
    /// normal equations its products to [`SUM_TOL`].
    fn assert_streamed_equals_dense(p: &Problem<'_>, x: &DVector<Real>) {
        let (r, j) = p.eval(x).unwrap();
        let (rs, ne) = p.normal_equations(x).unwrap();
        assert_eq!(r.len(), p.n_residuals());
        assert!(r
            .iter()
            .zip(rs.iter())
            .all(|(u, v)| u.to_bits() == v.to_bits()));
        let dense = NormalEquations::from_dense(&j, &r);
        let n = j.ncols();
        let (aj, ar) = (j.abs(), r.abs());
        let bound_a = aj.tr_mul(&aj);
        let bound_g = aj.tr_mul(&ar);
        for i in 0..n {
            let dg = (ne.g[i] - dense.g[i]).abs();
            assert!(dg <= SUM_TOL * bound_g[i], "g[{i}]: {dg:e}");
            let dn = (ne.col_norms[i] - dense.col_norms[i]).abs();
            assert!(dn <= SUM_TOL * dense.col_norms[i], "norm {i}: {dn:e}");
            for k in 0..n {
                let da = (ne.a[(i, k)] - dense.a[(i, k)]).abs();
                assert!(da <= SUM_TOL * bound_a[(i, k)], "a[{i}, {k}]: {da:e}");
                assert_eq!(ne.a[(i, k)].to_bits(), ne.a[(k, i)].to_bits());
            }
        }
    }

    /// Data long enough for several chunks of rows (and a last chunk of an odd length, with
    /// the lengths at its end): the normal equations are the dense products' to [`SUM_TOL`],
    /// and the same bits on 1, 2 and 3 threads (each chunk has sums of its own, added in the
    /// chunks' order).
    #[test]
    fn chunked_normal_equations_do_not_depend_on_the_threads() {
        let a = artefacts(false);
        let one = data();
        let mut d = Vec::new();
        while d.len() < 2 * CHUNK_ROWS + 3 {
            d.extend(one.iter().cloned());
        }
        d.truncate(2 * CHUNK_ROWS + 3);
        for p in problems(&a, &d) {
            assert!(p.chunks().len() >= 3, "{} chunks", p.chunks().len());
            let x = p.x0();
            assert_streamed_equals_dense(&p, &x);
            let on = |threads: usize| {
                let pool = rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .build()
                    .unwrap();
                pool.install(|| p.normal_equations(&x).unwrap())
            };
            let (r1, ne1) = on(1);
            for threads in [2, 3] {
                let (r, ne) = on(threads);
                let same = |u: &[Real], v: &[Real]| {
                    u.iter().zip(v).all(|(a, b)| a.to_bits() == b.to_bits())
                };
                assert!(same(r1.as_slice(), r.as_slice()), "{threads} threads");
                assert!(same(ne1.a.as_slice(), ne.a.as_slice()), "{threads} threads");
                assert!(same(ne1.g.as_slice(), ne.g.as_slice()), "{threads} threads");
            }
        }
    }

    /// The triangular factor by Householder row updates has `R^T R = J^T J` to round-off,
    /// the diagonal of the dense TSQR factor up to signs, and gives the same choice of
    /// unknowns.
    #[test]
    fn streamed_r_factor_equals_the_dense_qr() {
        let (a, d) = (artefacts(false), data());
        for p in problems(&a, &d) {
            let x = p.x0();
            let (_, j) = p.eval(&x).unwrap();
            let dense = r_factor(&j);
            let r = p.r_factor(&x).unwrap();
            let n = j.ncols();
            for i in 0..n {
                for k in 0..i {
                    assert_eq!(r[(i, k)], 0.0);
                }
            }
            let rr = r.tr_mul(&r);
            let jj = j.tr_mul(&j);
            assert!((rr - &jj).norm() <= 1e-13 * j.norm_squared());
            // R is unique (up to the signs of its rows) up to the first dependent column; after
            // it, the rows depend on the round-off that the dependent pivot turned
            let dmax = (0..n).map(|i| dense[(i, i)].abs()).fold(0.0, Real::max);
            for i in 0..n {
                let (u, v) = (r[(i, i)].abs(), dense[(i, i)].abs());
                if v <= 1e-6 * dmax {
                    assert!(u <= 1e-6 * dmax, "R[{i}, {i}]: {u:e} vs {v:e}");
                    break;
                }
                assert!((u - v).abs() <= 1e-9 * v, "R[{i}, {i}]: {u:e} vs {v:e}");
            }
            let values: Vec<Real> = x.iter().copied().collect();
            let s_new = observe::select(&r, &p.free, &values);
            let s_old = observe::select(&dense, &p.free, &values);
            assert_eq!(s_new.free, s_old.free);
            assert!(
                s_new.free.len() > 30 && s_new.free.len() < n,
                "{}",
                s_new.free.len()
            );
        }
    }

    /// The solver on the streamed normal equations reaches the solution of the solver on the
    /// dense Jacobian (the previous algorithm) on the free unknowns `identify` would choose,
    /// to within what the solver's own stopping rules resolve.
    ///
    /// Both stop where no step lowers the cost by more than round-off (`4 eps` of it) or the
    /// cost stops decreasing, so either stops anywhere within `|J dx|^2 <~ 4 eps |r|^2` of the
    /// minimum: `|dx_k| <~ std_k sqrt(4 eps m)`, about 5e-7 standard uncertainties for the
    /// 521 residuals here (the two differ by a few 1e-8 mm on the centres). Two orders of
    /// summation may differ by twice that; the bound asserted is 1e-5 standard uncertainties.
    /// (On the benchmark's 3,000 rows the two agree to 3e-14 mm.)
    #[test]
    fn streamed_solution_equals_the_dense_solution() {
        let (a, d) = (artefacts(false), data());
        // the unweighted problem (the whitened rows are checked above)
        for full in problems(&a, &d).into_iter().take(1) {
            let x_all = full.x0();
            let r = full.r_factor(&x_all).unwrap();
            let values: Vec<Real> = x_all.iter().copied().collect();
            let sel = observe::select(&r, &full.free, &values);
            let free: Vec<Unknown> = sel.free.iter().map(|i| full.free[*i]).collect();
            let mut p = Problem::new(&a, &d, free, full.base.clone(), full.r0, true);
            p.weights = full.weights.clone();
            let lm = LmOptions::default();
            let dense =
                levenberg_marquardt(|x| p.eval(x), |x| p.residuals(x), p.x0(), &lm).unwrap();
            let streamed = levenberg_marquardt_normal(
                |x| p.normal_equations(x),
                |x| p.residuals(x),
                p.x0(),
                &lm,
            )
            .unwrap();
            assert!(
                dense.converged && streamed.converged,
                "{} ({} it) | {} ({} it)",
                dense.reason,
                dense.iterations,
                streamed.reason,
                streamed.iterations
            );
            // the start is 0.1 to 0.5 mm off: the solution moved
            let moved = (&dense.x - p.x0()).amax();
            assert!(moved > 1e-2, "{moved}");
            // standard uncertainties from the dense Jacobian at the solution
            let jj = dense.jacobian.tr_mul(&dense.jacobian);
            let inv = jj.try_inverse().unwrap();
            let dof = (dense.residuals.len() - p.free.len()) as Real;
            let s2 = if p.weights.is_some() {
                1.0
            } else {
                dense.residuals.norm_squared() / dof
            };
            for (k, u) in p.free.iter().enumerate() {
                let std = (s2 * inv[(k, k)]).sqrt();
                let dx = (dense.x[k] - streamed.x[k]).abs();
                assert!(dx <= 1e-5 * std, "{}: {dx:e} (std {std:e})", u.name(&a));
            }
        }
    }
}
