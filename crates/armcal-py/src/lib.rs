//! The `armcal` Python package: armcal's engine with numpy arrays in and out.
//!
//! A thin layer, like the CLI: files are read by `armcal-io` (so a bad file gives the CLI's
//! message, naming file, line and column), the computations are the library's, and errors
//! become two Python exceptions by the CLI's exit-code rule: `ArmcalError` (a `ValueError`,
//! the CLI's exit 2: bad input) and `ArmcalComputationError` (a `RuntimeError`, exit 1: a
//! computation failed). Angles cross the boundary in degrees (as in the files), lengths in mm.
//!
//! Forward kinematics of an `(n, dof)` array runs without the GIL, writing straight into the
//! numpy result, on the calling thread below [`PAR_MIN_POSES`] poses and on the rayon pool
//! above (the chunking of `Chain::fk_batch_par`, so the figures are the same to the bit).

use anyhow::Context;
use armcal::calib::verify::{verify as verify_sphere, PAPER_SPHERE_DIAMETER_MM};
use armcal::calib::{check_plausible, model, paper, CalibError};
use armcal::conventions::{rad_to_arcsec, rad_to_deg};
use armcal::fit;
use armcal::identify::{identify as run_identify, IdentifyOptions, NoiseModel};
use armcal::identify::{Identification, ParamSelection};
use armcal::kinematics::Chain;
use armcal::machine::Machine;
use armcal::standards::Suite;
use armcal_io::artefacts::{parse_artefacts, read_artefacts, ArtefactsFile};
use armcal_io::calib_result::read_result;
use armcal_io::error::{escape, escape_path};
use armcal_io::ident_data::{add_table, read_ident_data, IdentData};
use armcal_io::ident_result::{IdentInputs, IdentResult};
use armcal_io::machine_toml::{machine_to_toml, read_machine, write_machine};
use armcal_io::measurements::read_measurements_for;
use armcal_io::output::ensure_finite;
use armcal_io::poses::{angle_columns, parse_poses, read_poses, JointRangeCheck};
use armcal_io::table::{CsvOut, Table};
use armcal_io::test_log::{
    evaluate_log, figure_values, figures_to_json_u, parse_spec, parse_test_log, read_spec,
    read_test_log, suite_rows,
};
use armcal_io::verify_report::{check_verify_report, verify_to_json, verify_values};
use numpy::{
    PyArray1, PyArray2, PyArrayDyn, PyArrayMethods, PyReadonlyArrayDyn, PyUntypedArrayMethods,
};
use pyo3::create_exception;
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyString};
use rayon::prelude::*;
use std::path::{Path, PathBuf};

create_exception!(
    armcal,
    ArmcalError,
    PyValueError,
    "Bad input: a file, a value or an option (the CLI's exit code 2)."
);
create_exception!(
    armcal,
    ArmcalComputationError,
    PyRuntimeError,
    "A computation failed: no convergence, undetermined, implausible or non-finite (the \
     CLI's exit code 1)."
);

/// From this many poses on, `Machine.fk` runs on the rayon pool.
const PAR_MIN_POSES: usize = 10_000;

/// Poses per parallel task (that of `Chain::fk_batch_par`, a multiple of its 4 lanes).
const PAR_CHUNK: usize = 4096;

// ---------------------------------------------------------------------------------------
// errors

/// Whether an error is bad input (the CLI's exit code 2) rather than a failed computation
/// (exit code 1): the CLI's rule (`armcal_io::error::exit_code_of`), this API's own usage
/// errors being bad input.
fn is_bad_input(e: &anyhow::Error) -> bool {
    for cause in e.chain() {
        if cause.downcast_ref::<BadInput>().is_some() {
            return true;
        }
        if let Some(code) = armcal_io::error::exit_code_of(cause) {
            return code == 2;
        }
    }
    false
}

/// A usage error of the Python API (the CLI's `UsageError`).
#[derive(Debug)]
struct BadInput(String);

impl std::fmt::Display for BadInput {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for BadInput {}

/// The CLI's error text (its line `armcal: error: ...` and the causes it adds, escaped),
/// on one line: `message: cause: cause`.
fn message(e: &anyhow::Error) -> String {
    let top = e.to_string();
    let mut shown = vec![top.clone()];
    let mut out = escape(&top);
    for cause in e.chain().skip(1) {
        let c = cause.to_string();
        if !shown.iter().any(|s| s.contains(&c)) {
            out.push_str(": ");
            out.push_str(&escape(&c));
            shown.push(c);
        }
    }
    out
}

fn to_py(e: anyhow::Error) -> PyErr {
    let m = message(&e);
    if is_bad_input(&e) {
        ArmcalError::new_err(m)
    } else {
        ArmcalComputationError::new_err(m)
    }
}

fn err<E: std::error::Error + Send + Sync + 'static>(e: E) -> PyErr {
    to_py(anyhow::Error::new(e))
}

fn bad(msg: impl Into<String>) -> PyErr {
    to_py(anyhow::Error::new(BadInput(msg.into())))
}

/// A whole number argument `name` in `0..=max` (a seed, a count of trials): anything else,
/// a negative or too large int included, is bad input (`ArmcalError`, as the CLI's exit
/// code 2), never Python's `OverflowError` or `TypeError`.
fn whole_number(v: &Bound<'_, PyAny>, name: &str, max: u64) -> PyResult<u64> {
    let is_int =
        v.is_instance_of::<pyo3::types::PyInt>() && !v.is_instance_of::<pyo3::types::PyBool>();
    match v.extract::<u64>() {
        Ok(n) if is_int && n <= max => Ok(n),
        _ => {
            let shown = v
                .str()
                .map(|s| armcal_io::error::echo(&s.to_string_lossy()))
                .unwrap_or_else(|_| "?".into());
            Err(bad(format!(
                "{name}: `{shown}` is not a whole number from 0 to {max}"
            )))
        }
    }
}

/// The noise model of the optional `instrument_noise_mm` and `encoder_noise_arcsec`, by
/// the CLI's rules (`armcal_io::limits`): each a finite number from 0 to its limit.
fn noise_of(
    instrument_mm: Option<f64>,
    encoder_arcsec: Option<f64>,
) -> PyResult<Option<NoiseModel>> {
    use armcal_io::limits::{check_encoder_noise_arcsec, check_instrument_noise_mm};
    let i = instrument_mm
        .map(check_instrument_noise_mm)
        .transpose()
        .map_err(|m| bad(format!("instrument_noise_mm: {m}")))?;
    let e = encoder_arcsec
        .map(check_encoder_noise_arcsec)
        .transpose()
        .map_err(|m| bad(format!("encoder_noise_arcsec: {m}")))?;
    Ok(match (i, e) {
        (None, None) => None,
        (i, e) => Some(NoiseModel {
            instrument_mm: i.unwrap_or(0.0),
            encoder_arcsec: e.unwrap_or(0.0),
        }),
    })
}

// ---------------------------------------------------------------------------------------
// arrays

/// `x` as a C-contiguous float64 numpy array (a list, an int array, a DataFrame's values...).
fn as_f64_array<'py>(x: &Bound<'py, PyAny>) -> PyResult<PyReadonlyArrayDyn<'py, f64>> {
    let py = x.py();
    let np = py.import("numpy")?;
    let kw = PyDict::new(py);
    kw.set_item("dtype", np.getattr("float64")?)?;
    let a = np
        .call_method("ascontiguousarray", (x,), Some(&kw))
        .map_err(|e| bad(format!("not an array of numbers: {e}")))?;
    a.extract::<PyReadonlyArrayDyn<'py, f64>>()
        .map_err(Into::into)
}

/// Points from an `(n, 3)` array, mm.
fn points_of(x: &Bound<'_, PyAny>) -> PyResult<Vec<fit::Point3>> {
    let a = as_f64_array(x)?;
    let shape = a.shape();
    if shape.len() != 2 || shape[1] != 3 {
        return Err(bad(format!(
            "points must be an (n, 3) array of x_mm, y_mm, z_mm, got shape {shape:?}"
        )));
    }
    let s = a.as_slice().map_err(|e| bad(e.to_string()))?;
    // a point file's rule for its coordinates (a CSV of x_mm, y_mm, z_mm: row i on line i + 2)
    for (i, c) in s.chunks_exact(3).enumerate() {
        for (v, col) in c.iter().zip(["x_mm", "y_mm", "z_mm"]) {
            armcal_io::table::check_coordinate_mm(*v, || {
                armcal_io::Location::file(POINTS_ARRAY_NAME)
                    .at_line(i + 2)
                    .at_column(col)
            })
            .map_err(err)?;
        }
    }
    Ok(s.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect())
}

/// The name a point array gets in the fits' messages.
const POINTS_ARRAY_NAME: &str = "<points>";

// ---------------------------------------------------------------------------------------
// Machine

/// An arm: its links (DH-like parameters with Hayati twists), probe and base pose.
///
/// Read one with `Machine.from_toml(path)` or `Machine.from_urdf(path, base, tip)`.
#[pyclass(name = "Machine", module = "armcal", frozen)]
#[derive(Clone)]
struct PyMachine {
    m: Machine,
    /// The header comment `to_toml` writes.
    header: String,
    /// The machine file's `[prior]`, if it was read from one that has it (`design` uses it,
    /// as `armcal design` does).
    prior: Option<armcal::identify::PriorOptions>,
}

impl PyMachine {
    fn new(m: Machine, header: impl Into<String>) -> Self {
        PyMachine {
            prior: None,
            m,
            header: header.into(),
        }
    }
}

#[pymethods]
impl PyMachine {
    /// Read a machine file (TOML). Raises ArmcalError naming the file, line and column.
    #[staticmethod]
    fn from_toml(path: PathBuf) -> PyResult<Self> {
        let m = read_machine(&path).map_err(err)?;
        let prior = armcal_io::machine_toml::read_prior(&path, m.dof()).map_err(err)?;
        Ok(PyMachine {
            prior,
            ..PyMachine::new(
                m,
                format!(
                    "Written by the armcal Python package from {}",
                    escape_path(&path)
                ),
            )
        })
    }

    /// Import the serial chain from link `base` to link `tip` of a URDF file.
    #[staticmethod]
    #[pyo3(signature = (path, base, tip, ball_diameter_mm = 0.0))]
    fn from_urdf(path: PathBuf, base: &str, tip: &str, ball_diameter_mm: f64) -> PyResult<Self> {
        let imp = armcal_io::urdf::read_urdf(&path, base, tip, ball_diameter_mm).map_err(err)?;
        let header = imp.header_comment();
        Ok(PyMachine::new(imp.machine, header))
    }

    /// Write this machine back into the URDF `original` it was imported from (the chain
    /// `base` -> `tip`), as `armcal export urdf` does: the original text with only the
    /// chain's joint origins rewritten, written to `path` atomically (never over
    /// `original`). Returns the rewritten origins as dicts: joint, line, role, old_xyz_m,
    /// old_rpy_rad, new_xyz_m, new_rpy_rad (as written, strings of three numbers),
    /// moved_mm, turned_deg.
    fn export_urdf<'py>(
        &self,
        py: Python<'py>,
        original: PathBuf,
        base: &str,
        tip: &str,
        path: PathBuf,
    ) -> PyResult<Bound<'py, PyList>> {
        use armcal_io::urdf_export::{export_urdf, OriginRole};
        let mut outs = armcal_io::output::Outputs::new(false);
        outs.input("original", &original);
        let slot = outs.output("path", &path).map_err(err)?;
        let text = armcal_io::error::read_text(&original).map_err(err)?;
        let e = export_urdf(
            &original,
            &text,
            base,
            tip,
            &self.m,
            armcal_io::Location::file("<machine>"),
        )
        .map_err(err)?;
        outs.set(slot, e.text.into_bytes());
        outs.commit().map_err(err)?;
        let list = PyList::empty(py);
        for c in &e.changes {
            let d = PyDict::new(py);
            d.set_item("joint", &c.joint)?;
            d.set_item("line", c.line)?;
            let role = match c.role {
                OriginRole::Link(k) => format!("link {k}"),
                OriginRole::Tool => "tool".into(),
                OriginRole::Mount => "mount".into(),
            };
            d.set_item("role", role)?;
            d.set_item("old_xyz_m", &c.old_xyz_m)?;
            d.set_item("old_rpy_rad", &c.old_rpy_rad)?;
            d.set_item("new_xyz_m", &c.new_xyz_m)?;
            d.set_item("new_rpy_rad", &c.new_rpy_rad)?;
            d.set_item("moved_mm", c.moved_mm)?;
            d.set_item("turned_deg", c.turned_deg)?;
            list.append(d)?;
        }
        Ok(list)
    }

    /// Write the machine file (TOML), atomically; the same text as `toml()`.
    fn to_toml(&self, path: PathBuf) -> PyResult<()> {
        write_machine(&path, &self.m, &self.header).map_err(err)
    }

    /// The machine file's text (TOML).
    fn toml(&self) -> String {
        machine_to_toml(&self.m, &self.header)
    }

    /// The machine's name.
    #[getter]
    fn name(&self) -> &str {
        self.m.name()
    }

    /// Number of joints (6 or 7).
    #[getter]
    fn dof(&self) -> usize {
        self.m.dof()
    }

    /// The links, base to tip: dicts of theta_offset_deg, d_mm, b_mm, a_mm, alpha_deg,
    /// dalpha_deg, min_deg, max_deg.
    #[getter]
    fn links<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let out = PyList::empty(py);
        for l in self.m.links() {
            let d = PyDict::new(py);
            d.set_item("theta_offset_deg", rad_to_deg(l.theta_offset_rad))?;
            d.set_item("d_mm", l.d_mm)?;
            d.set_item("b_mm", l.b_mm)?;
            d.set_item("a_mm", l.a_mm)?;
            d.set_item("alpha_deg", rad_to_deg(l.alpha_rad))?;
            d.set_item("dalpha_deg", rad_to_deg(l.dalpha_rad))?;
            let (lo, hi) = l.range_deg();
            d.set_item("min_deg", lo)?;
            d.set_item("max_deg", hi)?;
            out.append(d)?;
        }
        Ok(out)
    }

    /// The probe-ball centre in the last link's frame, mm.
    #[getter]
    fn tip_mm(&self) -> [f64; 3] {
        self.m.probe().tip_mm
    }

    /// The probe ball's diameter, mm.
    #[getter]
    fn ball_diameter_mm(&self) -> f64 {
        self.m.probe().ball_diameter_mm
    }

    /// The base pose: dict of translation_mm and rotation_deg (x-y-z fixed axes).
    #[getter]
    fn base<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        d.set_item("translation_mm", self.m.base().translation_mm)?;
        d.set_item("rotation_deg", self.m.base().rotation_deg())?;
        Ok(d)
    }

    /// Probe-ball centres, mm, of poses in degrees: an `(n, dof)` array gives `(n, 3)`, one
    /// pose of shape `(dof,)` gives `(3,)`. The CLI's joint-angle rule applies: an angle
    /// that is not finite or beyond one turn either way is refused (`ArmcalError`, naming
    /// `<q_deg>`, the line pose i has in a pose file, i + 2, and the column); one outside
    /// its joint's declared range is accepted. Runs without the GIL, in parallel from
    /// 10 000 poses on; the result is the CLI's `armcal fk` to the bit.
    fn fk<'py>(&self, q_deg: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let py = q_deg.py();
        let a = as_f64_array(q_deg)?;
        let dof = self.m.dof();
        let shape = a.shape().to_vec();
        let n = match shape.as_slice() {
            [k] if *k == dof => 1,
            [n, k] if *k == dof => *n,
            [.., k] if shape.len() <= 2 && *k > 0 => return Err(joint_count_error(*k, dof)),
            _ => {
                return Err(bad(format!(
                    "joint angles must be an (n, {dof}) array (or one pose of {dof}) in \
                     degrees for machine `{}`, got shape {shape:?}",
                    escape(self.m.name())
                )))
            }
        };
        let q = a.as_slice().map_err(|e| bad(e.to_string()))?;
        let mut rule = JointRangeCheck::new(Path::new(Q_NAME), &self.m);
        for (i, pose) in q.chunks_exact(dof).enumerate() {
            rule.row(pose, i + 2).map_err(err)?;
        }
        let out = PyArray2::<f64>::zeros(py, [n, 3], false);
        {
            // SAFETY: `out` was just created here and is not shared with anyone yet
            let o = unsafe { out.as_slice_mut() }.map_err(|e| bad(e.to_string()))?;
            let chain = Chain::new(&self.m);
            py.detach(|| fk_into(&chain, q, o));
        }
        if shape.len() == 1 {
            Ok(out.reshape(vec![3])?.to_dyn().clone())
        } else {
            Ok(out.to_dyn().clone())
        }
    }

    /// The 3 x dof Jacobian of the probe-ball centre (mm) with respect to the joint angles
    /// (rad) at one pose given in degrees.
    fn jacobian<'py>(&self, q_deg: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let py = q_deg.py();
        let a = as_f64_array(q_deg)?;
        let dof = self.m.dof();
        if a.shape() != [dof] {
            return Err(bad(format!(
                "jacobian takes one pose of {dof} joint angles in degrees, got shape {:?}",
                a.shape()
            )));
        }
        let q: Vec<f64> = a
            .as_slice()
            .map_err(|e| bad(e.to_string()))?
            .iter()
            .map(|v| v.to_radians())
            .collect();
        let (_, j) = Chain::new(&self.m).joint_jacobian(&q);
        let rows: Vec<Vec<f64>> = (0..3)
            .map(|r| (0..dof).map(|c| j[(r, c)]).collect())
            .collect();
        Ok(PyArray2::from_vec2(py, &rows)?)
    }

    fn __repr__(&self) -> String {
        format!(
            "Machine(name={:?}, dof={})",
            escape(self.m.name()),
            self.m.dof()
        )
    }
}

/// The name an array of joint angles gets in `fk`'s messages.
const Q_NAME: &str = "<q_deg>";

/// The error of `k` angle columns for a `dof`-joint machine: the pose reader's for a file
/// whose header has `theta1_deg..theta<k>_deg` (so `fk` says what `armcal fk` says).
fn joint_count_error(k: usize, dof: usize) -> PyErr {
    let header = angle_columns(k).join(",") + "\n";
    let e = Table::parse(Path::new(Q_NAME), &header)
        .and_then(|t| armcal_io::poses::angle_indices(&t, dof).map(|_| ()));
    match e {
        Err(e) => err(e),
        Ok(()) => bad(format!(
            "{Q_NAME}: {k} joint angles per pose, the machine has {dof} joints"
        )),
    }
}

/// FK of the poses `q` (degrees, row-major) into `out` (x, y, z per pose): the CLI's
/// `to_radians` then `fk_batch`, over the rayon pool from [`PAR_MIN_POSES`] on.
fn fk_into(chain: &Chain, q_deg: &[f64], out: &mut [f64]) {
    let dof = chain.dof();
    // SAFETY: [f64; 3] has the alignment of f64 and no padding; `out` holds 3 n values
    let pts: &mut [[f64; 3]] =
        unsafe { std::slice::from_raw_parts_mut(out.as_mut_ptr().cast(), out.len() / 3) };
    let n = pts.len();
    let run = |q: &[f64], o: &mut [[f64; 3]]| {
        let rad: Vec<f64> = q.iter().map(|v| v.to_radians()).collect();
        chain.fk_batch(&rad, o);
    };
    if n >= PAR_MIN_POSES {
        pts.par_chunks_mut(PAR_CHUNK)
            .zip(q_deg.par_chunks(PAR_CHUNK * dof))
            .for_each(|(o, q)| run(q, o));
    } else {
        run(q_deg, pts);
    }
}

// ---------------------------------------------------------------------------------------
// fits

/// A least-squares fit: the feature, its statistics and (where determined) uncertainties.
///
/// Attributes depend on the shape: centre_mm, diameter_mm, normal, point_mm, direction,
/// std_* (None where the fit cannot give one), rms_mm, form_mm, n_points, residuals_mm
/// (signed, per point, numpy array).
#[pyclass(name = "FitResult", module = "armcal", frozen)]
struct PyFit {
    shape: &'static str,
    fields: Vec<(&'static str, FieldValue)>,
    stats: fit::FitStats,
}

enum FieldValue {
    V3([f64; 3]),
    F(f64),
    OptV3(Option<[f64; 3]>),
    OptV2(Option<[f64; 2]>),
    OptF(Option<f64>),
}

impl FieldValue {
    fn to_object<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        Ok(match self {
            FieldValue::V3(v) => PyArray1::from_slice(py, v).into_any(),
            FieldValue::F(v) => v.into_pyobject(py)?.into_any(),
            FieldValue::OptV3(Some(v)) => PyArray1::from_slice(py, v).into_any(),
            FieldValue::OptV2(Some(v)) => PyArray1::from_slice(py, v).into_any(),
            FieldValue::OptF(Some(v)) => v.into_pyobject(py)?.into_any(),
            _ => py.None().into_bound(py),
        })
    }
}

#[pymethods]
impl PyFit {
    /// `sphere`, `plane`, `line` or `circle`.
    #[getter]
    fn shape(&self) -> &str {
        self.shape
    }
    /// Points fitted.
    #[getter]
    fn n_points(&self) -> usize {
        self.stats.n_points
    }
    /// RMS of the residuals, mm.
    #[getter]
    fn rms_mm(&self) -> f64 {
        self.stats.rms_mm
    }
    /// Form error (max - min of the signed residuals), mm.
    #[getter]
    fn form_mm(&self) -> f64 {
        self.stats.form_mm
    }
    /// Signed residual of each point, mm.
    #[getter]
    fn residuals_mm<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.stats.residuals_mm)
    }
    fn __getattr__<'py>(&self, py: Python<'py>, name: &str) -> PyResult<Bound<'py, PyAny>> {
        match self.fields.iter().find(|(n, _)| *n == name) {
            Some((_, v)) => v.to_object(py),
            None => Err(pyo3::exceptions::PyAttributeError::new_err(format!(
                "a {} fit has no attribute `{name}`",
                self.shape
            ))),
        }
    }
    fn __dir__(&self) -> Vec<&'static str> {
        let mut d = vec![
            "shape",
            "n_points",
            "rms_mm",
            "form_mm",
            "residuals_mm",
            "as_dict",
        ];
        d.extend(self.fields.iter().map(|(n, _)| *n));
        d
    }
    /// Every attribute in a dict.
    fn as_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        d.set_item("shape", self.shape)?;
        for (n, v) in &self.fields {
            d.set_item(*n, v.to_object(py)?)?;
        }
        d.set_item("n_points", self.stats.n_points)?;
        d.set_item("rms_mm", self.stats.rms_mm)?;
        d.set_item("form_mm", self.stats.form_mm)?;
        d.set_item("residuals_mm", self.residuals_mm(py))?;
        Ok(d)
    }
    fn __repr__(&self) -> String {
        let main: Vec<String> = self
            .fields
            .iter()
            .filter_map(|(n, v)| match v {
                FieldValue::V3(x) => Some(format!("{n}=[{:.6}, {:.6}, {:.6}]", x[0], x[1], x[2])),
                FieldValue::F(x) => Some(format!("{n}={x:.6}")),
                _ => None,
            })
            .collect();
        format!(
            "FitResult(shape={:?}, {}, rms_mm={:.3e}, n_points={})",
            self.shape,
            main.join(", "),
            self.stats.rms_mm,
            self.stats.n_points
        )
    }
}

/// Least-squares sphere through `points` ((n, 3) array, mm): centre_mm, diameter_mm,
/// std_centre_mm, std_diameter_mm, rms_mm, form_mm, residuals_mm.
#[pyfunction]
fn fit_sphere(py: Python<'_>, points: &Bound<'_, PyAny>) -> PyResult<PyFit> {
    let p = points_of(points)?;
    let f = py.detach(|| fit::sphere(&p)).map_err(err)?;
    Ok(PyFit {
        shape: "sphere",
        fields: vec![
            ("centre_mm", FieldValue::V3(f.centre_mm)),
            ("diameter_mm", FieldValue::F(f.diameter_mm)),
            ("std_centre_mm", FieldValue::OptV3(f.std_centre_mm)),
            ("std_diameter_mm", FieldValue::OptF(f.std_diameter_mm)),
        ],
        stats: f.stats,
    })
}

/// Least-squares plane through `points` ((n, 3) array, mm): point_mm, normal,
/// std_offset_mm, std_tilt_rad (and std_tilt_deg), rms_mm, form_mm, residuals_mm.
#[pyfunction]
fn fit_plane(py: Python<'_>, points: &Bound<'_, PyAny>) -> PyResult<PyFit> {
    let p = points_of(points)?;
    let f = py.detach(|| fit::plane(&p)).map_err(err)?;
    Ok(PyFit {
        shape: "plane",
        fields: vec![
            ("point_mm", FieldValue::V3(f.point_mm)),
            ("normal", FieldValue::V3(f.normal)),
            ("std_offset_mm", FieldValue::OptF(f.std_offset_mm)),
            ("std_tilt_rad", FieldValue::OptV2(f.std_tilt_rad)),
            (
                "std_tilt_deg",
                FieldValue::OptV2(f.std_tilt_rad.map(|t| t.map(f64::to_degrees))),
            ),
        ],
        stats: f.stats,
    })
}

/// Least-squares line through `points` ((n, 3) array, mm): point_mm, direction,
/// std_offset_mm, std_tilt_rad (and std_tilt_deg), rms_mm, form_mm, residuals_mm (distances).
#[pyfunction]
fn fit_line(py: Python<'_>, points: &Bound<'_, PyAny>) -> PyResult<PyFit> {
    let p = points_of(points)?;
    let f = py.detach(|| fit::line(&p)).map_err(err)?;
    Ok(PyFit {
        shape: "line",
        fields: vec![
            ("point_mm", FieldValue::V3(f.point_mm)),
            ("direction", FieldValue::V3(f.direction)),
            ("std_offset_mm", FieldValue::OptV2(f.std_offset_mm)),
            ("std_tilt_rad", FieldValue::OptV2(f.std_tilt_rad)),
            (
                "std_tilt_deg",
                FieldValue::OptV2(f.std_tilt_rad.map(|t| t.map(f64::to_degrees))),
            ),
        ],
        stats: f.stats,
    })
}

/// Least-squares circle through `points` ((n, 3) array, mm; plane first, then the circle
/// in it, as NIST's reference fits): centre_mm, normal, diameter_mm, std_centre_mm,
/// std_diameter_mm, rms_mm, form_mm, residuals_mm.
#[pyfunction]
fn fit_circle(py: Python<'_>, points: &Bound<'_, PyAny>) -> PyResult<PyFit> {
    let p = points_of(points)?;
    let f = py.detach(|| fit::circle(&p)).map_err(err)?;
    Ok(PyFit {
        shape: "circle",
        fields: vec![
            ("centre_mm", FieldValue::V3(f.centre_mm)),
            ("normal", FieldValue::V3(f.normal)),
            ("diameter_mm", FieldValue::F(f.diameter_mm)),
            ("std_centre_mm", FieldValue::OptV3(f.std_centre_mm)),
            ("std_diameter_mm", FieldValue::OptF(f.std_diameter_mm)),
        ],
        stats: f.stats,
    })
}

// ---------------------------------------------------------------------------------------
// identify

/// The result of `identify`.
#[pyclass(name = "Identification", module = "armcal", frozen)]
struct PyIdentification {
    id: Identification,
    /// The parameters as the result JSON holds them (`armcal identify --output`).
    params: serde_json::Value,
    corrected: PyMachine,
    target_names: Vec<String>,
    json: String,
}

#[pymethods]
impl PyIdentification {
    /// Every candidate parameter: the dicts of the result JSON's `params` (`armcal identify
    /// --output`; the same keys and values): name (with the unit of `nominal`, `value`,
    /// `change` and `std`: `_mm` or `_rad`, as in the JSON), group, unit, nominal, value,
    /// change, std (None when held), held, monte_carlo (None, or a dict of std, lo95, hi95),
    /// prior_std, and for angles the same in degrees, as every interface speaks them:
    /// nominal_deg, value_deg, change_deg, std_deg, prior_std_deg (None for lengths).
    #[getter]
    fn params<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        json_to_py(py, &self.params)
    }
    /// The combinations of parameters the data do not determine, in words.
    #[getter]
    fn unidentifiable(&self) -> Vec<String> {
        self.id.unidentifiable.clone()
    }
    /// The corrected machine (named `<nominal> (identified)`).
    #[getter]
    fn machine(&self) -> PyMachine {
        self.corrected.clone()
    }
    /// RMS of the residuals, mm.
    #[getter]
    fn residual_rms_mm(&self) -> f64 {
        self.id.residual_rms_mm
    }
    /// Condition number of the column-equilibrated Jacobian of the free unknowns.
    #[getter]
    fn condition_number(&self) -> f64 {
        self.id.condition_number
    }
    /// Observability index of the free unknowns.
    #[getter]
    fn observability_index(&self) -> f64 {
        self.id.observability_index
    }
    /// Singular values of the free unknowns' equilibrated Jacobian.
    #[getter]
    fn singular_values<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.id.singular_values)
    }
    /// The identified centre of each target, mm: dict name -> array.
    #[getter]
    fn target_centres_mm<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for (n, c) in self.target_names.iter().zip(&self.id.target_centres_mm) {
            d.set_item(n, PyArray1::from_slice(py, c))?;
        }
        Ok(d)
    }
    /// Residuals per target (and `instrument` for point rows): dicts of name, rows, rms_mm,
    /// max_mm.
    #[getter]
    fn residuals_by_target<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        groups(py, &self.id.residuals_by_target)
    }
    /// Residuals per kind of row (point, nest, sphere, length).
    #[getter]
    fn residuals_by_kind<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        groups(py, &self.id.residuals_by_kind)
    }
    /// Solver: dict of iterations, evaluations, converged, reason.
    #[getter]
    fn solver<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        d.set_item("iterations", self.id.solver.iterations)?;
        d.set_item("evaluations", self.id.solver.evaluations)?;
        d.set_item("converged", self.id.solver.converged)?;
        d.set_item("reason", &self.id.solver.reason)?;
        Ok(d)
    }
    /// Things a person should know.
    #[getter]
    fn warnings(&self) -> Vec<String> {
        self.id.warnings.clone()
    }
    /// The result file `armcal identify --output` writes (JSON text).
    fn to_json(&self) -> String {
        self.json.clone()
    }
    fn __repr__(&self) -> String {
        format!(
            "Identification(residual_rms_mm={:.4e}, condition_number={:.1}, params={}, \
             held={}, unidentifiable={})",
            self.id.residual_rms_mm,
            self.id.condition_number,
            self.id.params.len(),
            self.id.params.iter().filter(|p| p.held).count(),
            self.id.unidentifiable.len()
        )
    }
}

fn groups<'py>(
    py: Python<'py>,
    gs: &[armcal::identify::ResidualGroup],
) -> PyResult<Bound<'py, PyList>> {
    let out = PyList::empty(py);
    for g in gs {
        let d = PyDict::new(py);
        d.set_item("name", &g.name)?;
        d.set_item("rows", g.rows)?;
        d.set_item("rms_mm", g.rms_mm)?;
        d.set_item("max_mm", g.max_mm)?;
        out.append(d)?;
    }
    Ok(out)
}

/// `task` of [`design`]: `"point"` or `("length", L_mm)`.
fn design_task(task: &Bound<'_, PyAny>) -> PyResult<armcal::identify::design::Task> {
    use armcal::identify::design::Task;
    let form = "task: expected \"point\" or (\"length\", L_mm), e.g. (\"length\", 500)";
    if let Ok(t) = task.extract::<String>() {
        return match t.as_str() {
            "point" => Ok(Task::Point),
            other => Err(bad(format!(
                "{form}, got `{}`",
                armcal_io::error::echo(other)
            ))),
        };
    }
    let Ok((kind, l)) = task.extract::<(String, f64)>() else {
        return Err(bad(form));
    };
    if kind != "length" {
        return Err(bad(format!(
            "{form}, got (`{}`, ...)",
            armcal_io::error::echo(&kind)
        )));
    }
    if !(l.is_finite() && l > 0.0 && l <= armcal_io::limits::MAX_LENGTH_MM) {
        return Err(bad(format!(
            "task: the length must be a finite number of mm > 0 and at most {}, got {l}",
            armcal_io::limits::MAX_LENGTH_MM
        )));
    }
    Ok(Task::Length { length_mm: l })
}

/// A whole number argument in `lo..=hi`.
fn count_in(v: &Bound<'_, PyAny>, name: &str, lo: usize, hi: usize) -> PyResult<usize> {
    let n = whole_number(v, name, hi as u64)?;
    let n = usize::try_from(n).map_err(|e| bad(format!("{name}: {e}")))?;
    if n < lo {
        return Err(bad(format!(
            "{name}: {n} is below {lo} (from {lo} to {hi})"
        )));
    }
    Ok(n)
}

/// What to measure (`armcal design`): the postures that identify `machine` best for the
/// task with `artefacts` (a path to the artefacts TOML or a dict), chosen from `candidates`
/// postures per target, and where the artefacts file gives no positions, where to put them
/// (`layouts` candidate placements scored by the design).
///
/// `task`: `"point"` or `("length", L_mm)`. `postures`: how many (1 to 5000); or
/// `target_std_mm`: until the task's predicted standard uncertainty is this, within
/// `max_postures`. Returns a dict: `curve_mm` (the predicted standard uncertainty after k
/// designed postures, index 0 before any), `random_curve_mm` (the same for random
/// operator-like postures), `postures_deg` (n x dof, in the order chosen), `targets` (the
/// target of each posture), `unseen` (in words), `pool_sizes`, `point_std_max_mm`,
/// `length_500_std_max_mm`, and `placement` (None, or a dict of `layout`, `why`,
/// `artefacts_toml`, `layouts`: the name, figure_mm and refused of each). Invalid options
/// raise `ArmcalError`, as the CLI exits 2.
#[pyfunction]
#[pyo3(signature = (machine, artefacts, postures = None, task = None, seed = None,
    candidates = None, instrument_noise_mm = 0.005, encoder_noise_arcsec = 2.0,
    positions_known = false, target_std_mm = None, max_postures = None, layouts = None))]
#[allow(clippy::too_many_arguments)]
fn design<'py>(
    py: Python<'py>,
    machine: &PyMachine,
    artefacts: &Bound<'py, PyAny>,
    postures: Option<&Bound<'py, PyAny>>,
    task: Option<&Bound<'py, PyAny>>,
    seed: Option<&Bound<'py, PyAny>>,
    candidates: Option<&Bound<'py, PyAny>>,
    instrument_noise_mm: f64,
    encoder_noise_arcsec: f64,
    positions_known: bool,
    target_std_mm: Option<f64>,
    max_postures: Option<&Bound<'py, PyAny>>,
    layouts: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    use armcal::identify::design::{
        design as run_design, DesignOptions, Stop, MAX_DESIGN_POSTURES, MAX_POOL_PER_TARGET,
    };
    use armcal::identify::placement::{propose_placement, PlacementOptions, MAX_LAYOUTS};
    let nominal = &machine.m;
    let opt = |v: Option<&Bound<'py, PyAny>>, name: &str, lo: usize, hi: usize, d: usize| {
        v.map_or(Ok(d), |v| count_in(v, name, lo, hi))
    };
    let n = opt(postures, "postures", 1, MAX_DESIGN_POSTURES, 60)?;
    let max_postures = opt(max_postures, "max_postures", 1, MAX_DESIGN_POSTURES, 300)?;
    let pool = opt(candidates, "candidates", 4, MAX_POOL_PER_TARGET, 2000)?;
    let layouts = opt(layouts, "layouts", 1, MAX_LAYOUTS, 8)?;
    let seed = seed.map_or(Ok(1), |v| whole_number(v, "seed", u64::MAX))?;
    let task = task.map_or(Ok(armcal::identify::design::Task::Point), design_task)?;
    let Some(noise) = noise_of(Some(instrument_noise_mm), Some(encoder_noise_arcsec))? else {
        return Err(bad("the noise model is needed"));
    };
    if noise.instrument_mm == 0.0 {
        return Err(bad(
            "instrument_noise_mm must be > 0: a design weighs every posture by it",
        ));
    }
    let stop = match (postures, target_std_mm) {
        (Some(_), Some(_)) => {
            return Err(bad(
                "give postures or target_std_mm, not both (as --postures and --target-std-mm)",
            ))
        }
        (_, Some(s)) if !(s.is_finite() && s > 0.0) => {
            return Err(bad(format!(
                "target_std_mm: `{s}` is not a finite number > 0"
            )))
        }
        (_, Some(s)) => Stop::TargetStd {
            std_mm: s,
            max_postures,
        },
        (_, None) => Stop::Postures(n),
    };
    let n_max = match stop {
        Stop::Postures(n) => n,
        Stop::TargetStd { max_postures, .. } => max_postures,
    };
    let art = artefacts_of(artefacts)?;
    let opts = DesignOptions {
        stop,
        task,
        noise,
        prior: armcal::identify::PriorOptions {
            estimate_scale: false,
            ..machine.prior.clone().unwrap_or_default()
        },
        pool_per_target: pool,
        random_postures: 120.max(n_max.min(600)),
        positions_known,
        seed,
        ..DesignOptions::default()
    };
    let unplaced = art
        .artefacts
        .targets
        .iter()
        .any(|t| t.position_mm.is_none());
    let context = || {
        format!(
            "cannot design the measurements of `{}` with {}",
            escape(nominal.name()),
            escape_path(&art.path)
        )
    };
    let (proposal, d) = py
        .detach(|| -> anyhow::Result<_> {
            let proposal = if unplaced {
                let popts = PlacementOptions {
                    layouts,
                    design: DesignOptions {
                        pool_per_target: pool.min(300),
                        ..opts.clone()
                    },
                };
                Some(propose_placement(nominal, &art.artefacts, &popts)?)
            } else {
                None
            };
            let placed = proposal.as_ref().map_or(&art.artefacts, |p| &p.artefacts);
            let d = run_design(nominal, placed, &[], &opts)?;
            Ok((proposal, d))
        })
        .with_context(context)
        .map_err(to_py)?;
    let placed = proposal.as_ref().map_or(&art.artefacts, |p| &p.artefacts);
    let out = PyDict::new(py);
    out.set_item("curve_mm", PyArray1::from_slice(py, &d.curve_mm))?;
    out.set_item(
        "random_curve_mm",
        PyArray1::from_slice(py, &d.random_curve_mm),
    )?;
    let dof = nominal.dof();
    let flat: Vec<f64> = d
        .postures
        .iter()
        .flat_map(|o| o.joints_rad.iter().map(|v| rad_to_deg(*v)))
        .collect();
    let q = numpy::ndarray::Array2::from_shape_vec((d.postures.len(), dof), flat)
        .map_err(|e| bad(e.to_string()))?;
    out.set_item("postures_deg", PyArray2::from_owned_array(py, q))?;
    let targets: Vec<String> = d
        .postures
        .iter()
        .map(|o| match o.kind {
            armcal::identify::ObsKind::Nest { target }
            | armcal::identify::ObsKind::Sphere { target } => placed
                .targets
                .get(target)
                .map_or_else(String::new, |t| t.name.clone()),
            armcal::identify::ObsKind::Point { .. } => String::new(),
        })
        .collect();
    out.set_item("targets", targets)?;
    out.set_item("unseen", d.unseen.clone())?;
    out.set_item("pool_sizes", d.pool_sizes.clone())?;
    out.set_item("point_std_max_mm", d.point_std_max_mm)?;
    out.set_item("length_500_std_max_mm", d.length_500_std_max_mm)?;
    match &proposal {
        None => out.set_item("placement", py.None())?,
        Some(p) => {
            let pd = PyDict::new(py);
            pd.set_item("layout", &p.layouts[p.chosen].name)?;
            pd.set_item("why", p.why.clone())?;
            pd.set_item(
                "artefacts_toml",
                armcal_io::artefacts::artefacts_to_toml_with(
                    &p.artefacts,
                    &art.diameter_std_mm,
                    "proposed by armcal.design",
                ),
            )?;
            let ls = PyList::empty(py);
            for l in &p.layouts {
                let ld = PyDict::new(py);
                ld.set_item("name", &l.name)?;
                ld.set_item("figure_mm", l.figure_mm)?;
                ld.set_item("refused", l.refused.clone())?;
                ls.append(ld)?;
            }
            pd.set_item("layouts", ls)?;
            out.set_item("placement", pd)?;
        }
    }
    Ok(out)
}

/// The name data from Python get in messages (no file behind them).
const DATA_NAME: &str = "<data>";

/// Identification data from a path, or a DataFrame / dict of columns: the columns become
/// the CSV text armcal-io parses (so the messages are those of a file, named `<data>`, the
/// header its line 1).
fn ident_data(
    data: &Bound<'_, PyAny>,
    m: &Machine,
    art: &armcal_io::artefacts::ArtefactsFile,
) -> PyResult<(IdentData, Vec<PathBuf>)> {
    if is_path(data)? {
        let p: PathBuf = data.extract()?;
        let paths = vec![p];
        return Ok((read_ident_data(&paths, m, art).map_err(err)?, paths));
    }
    let text = columns_to_csv(data, DATA_NAME)?;
    let path = PathBuf::from(DATA_NAME);
    let t = Table::parse(&path, &text).map_err(err)?;
    let mut d = IdentData::default();
    add_table(&mut d, &t, m, art).map_err(err)?;
    Ok((d, vec![path]))
}

/// CSV text of a mapping of column name -> sequence (a dict of arrays, a DataFrame).
fn columns_to_csv(data: &Bound<'_, PyAny>, name: &str) -> PyResult<String> {
    if !data.hasattr("keys")? {
        return Err(bad(
            "data must be a path to a CSV file, a pandas DataFrame or a dict of columns \
             (kind, target, theta1_deg.., x_mm, y_mm, z_mm)",
        ));
    }
    let mut names = Vec::new();
    let mut cols: Vec<Vec<String>> = Vec::new();
    for k in data.call_method0("keys")?.try_iter()? {
        let k = k?;
        let name = k.str()?.to_string();
        let col = data.get_item(&k)?;
        let mut vals = Vec::new();
        for v in col.try_iter()? {
            let v = v?;
            vals.push(cell_text(&v)?);
        }
        names.push(name);
        cols.push(vals);
    }
    let n = cols.first().map_or(0, Vec::len);
    if let Some((k, c)) = names.iter().zip(&cols).find(|(_, c)| c.len() != n) {
        return Err(bad(format!(
            "{name}: column `{}` has {} values, column `{}` has {n}",
            escape(k),
            c.len(),
            escape(&names[0])
        )));
    }
    let heads: Vec<&str> = names.iter().map(String::as_str).collect();
    let mut w = CsvOut::new(&heads);
    for i in 0..n {
        w.row_str(cols.iter().map(|c| c[i].as_str()));
    }
    String::from_utf8(w.into_bytes()).map_err(|e| bad(e.to_string()))
}

/// A cell of a column as CSV text: integers (Python's, numpy's) as integers, floats in
/// full precision (Rust's shortest round-trip text), the rest (str, bool, ...) as `str()`.
fn cell_text(v: &Bound<'_, PyAny>) -> PyResult<String> {
    if v.is_instance_of::<PyString>() || v.is_instance_of::<pyo3::types::PyBool>() {
        return Ok(v.str()?.to_string());
    }
    if let Some(i) = as_integer(v)? {
        return Ok(i.to_string());
    }
    match v.extract::<f64>() {
        Ok(x) => Ok(format_number(x)),
        Err(_) => Ok(v.str()?.to_string()),
    }
}

/// An integer (Python's, numpy's: what has `__index__`) as i64; `None` for anything else,
/// floats in particular (on Python 3.9 `PyLong_AsLong` would still truncate a float through
/// `__int__`).
fn as_integer(v: &Bound<'_, PyAny>) -> PyResult<Option<i64>> {
    if v.is_instance_of::<pyo3::types::PyFloat>() || !v.hasattr("__index__")? {
        return Ok(None);
    }
    Ok(v.extract::<i64>().ok())
}

/// Below this magnitude a whole float is written as an integer (every integer up to 2^53 is
/// exact in f64, so the text reads back to the same bits).
const WHOLE_FLOAT_MAX: f64 = 9_007_199_254_740_992.0;

/// A number as CSV text: NaN (pandas' empty cell) as an empty field, so that the reader
/// says the cell is missing; a whole number as an integer (pandas turns an integer column
/// with an empty cell into floats: `position` 1.0 must read as the file's `1`); the rest in
/// shortest round-trip form (the same bits back).
fn format_number(x: f64) -> String {
    if x.is_nan() {
        String::new()
    } else if x.fract() == 0.0 && x.abs() < WHOLE_FLOAT_MAX && !(x == 0.0 && x.is_sign_negative()) {
        format!("{x:.0}")
    } else {
        format!("{x:?}")
    }
}

/// The CSV text of Python columns (a DataFrame, a dict of sequences), `what` naming the
/// argument in the message for anything else.
fn columns_text(data: &Bound<'_, PyAny>, name: &str, what: &str) -> PyResult<String> {
    if !data.hasattr("keys")? {
        return Err(bad(format!(
            "{what} must be a path to a CSV file, a pandas DataFrame or a dict of columns"
        )));
    }
    columns_to_csv(data, name)
}

/// A table from Python columns, parsed as the CSV file `name` would be: the header is
/// line 1, row i is line i + 2.
fn table_of_columns(data: &Bound<'_, PyAny>, name: &str, what: &str) -> PyResult<Table> {
    let text = columns_text(data, name, what)?;
    Table::parse(Path::new(name), &text).map_err(err)
}

/// Whether `x` names a file (a str or an os.PathLike).
fn is_path(x: &Bound<'_, PyAny>) -> PyResult<bool> {
    Ok(x.is_instance_of::<PyString>() || x.hasattr("__fspath__")?)
}

/// Identify every geometric parameter of `machine` from nest, sphere, length and
/// reference-point data (`armcal identify`).
///
/// `data`: a path to an identification CSV, or a pandas DataFrame / dict of columns with
/// its column names (kind, target, theta1_deg..thetaN_deg, x_mm, y_mm, z_mm). `artefacts`:
/// a path to the artefacts TOML. `params`: the selection (`all`, `dalpha,link3.a,probe`,
/// ...). The noise model weights the rows and is needed by `monte_carlo` trials; without
/// it each data kind's noise is estimated. `robust`: down-weight rows beyond the screening
/// threshold instead of refusing; `prior_scale`: fix the prior's scale (else estimated).
#[pyfunction]
#[pyo3(signature = (machine, data, artefacts, params = "all", instrument_noise_mm = None,
    encoder_noise_arcsec = None, monte_carlo = None, seed = None, robust = false, prior_scale = None))]
#[allow(clippy::too_many_arguments)]
fn identify(
    py: Python<'_>,
    machine: &PyMachine,
    data: &Bound<'_, PyAny>,
    artefacts: &Bound<'_, PyAny>,
    params: &str,
    instrument_noise_mm: Option<f64>,
    encoder_noise_arcsec: Option<f64>,
    monte_carlo: Option<&Bound<'_, PyAny>>,
    seed: Option<&Bound<'_, PyAny>>,
    robust: bool,
    prior_scale: Option<f64>,
) -> PyResult<PyIdentification> {
    let nominal = &machine.m;
    // the CLI's rules: --monte-carlo and --seed are whole numbers >= 0 (the library says
    // how many trials it runs); None: 0 trials, seed 1 (the CLI's defaults)
    let monte_carlo = match monte_carlo {
        None => 0,
        Some(v) => usize::try_from(whole_number(v, "monte_carlo", usize::MAX as u64)?)
            .map_err(|e| bad(format!("monte_carlo: {e}")))?,
    };
    let seed = seed.map_or(Ok(1), |v| whole_number(v, "seed", u64::MAX))?;
    if let Some(s) = prior_scale {
        if !(s.is_finite() && (1e-3..=1e3).contains(&s)) {
            return Err(bad(
                "prior_scale: the prior scale must lie between 0.001 and 1000",
            ));
        }
    }
    let noise = noise_of(instrument_noise_mm, encoder_noise_arcsec)?;
    if monte_carlo > 0 && noise.is_none() {
        return Err(bad(
            "monte_carlo re-simulates the data with the stated noise: give the noise model \
             (instrument_noise_mm and encoder_noise_arcsec)",
        ));
    }
    let selection =
        ParamSelection::parse(params, nominal.dof()).map_err(|m| bad(format!("params: {m}")))?;
    let art = artefacts_of(artefacts)?;
    let (data, files) = ident_data(data, nominal, &art)?;
    let opts = IdentifyOptions {
        params: selection,
        noise,
        // the machine file's [prior] as the CLI reads it, the scale as given
        prior: armcal::identify::PriorOptions {
            scale: prior_scale.unwrap_or(1.0),
            estimate_scale: prior_scale.is_none(),
            ..machine.prior.clone().unwrap_or_default()
        },
        robust,
        monte_carlo,
        seed,
        progress: None,
    };
    let files_shown: Vec<String> = files.iter().map(|p| escape_path(p)).collect();
    let id = py
        .detach(|| run_identify(nominal, &art.artefacts, &data.observations, &opts))
        .with_context(|| {
            format!(
                "cannot identify `{}` from {} (artefacts {})",
                escape(nominal.name()),
                files_shown.join(", "),
                escape_path(&art.path)
            )
        })
        .map_err(to_py)?;
    if monte_carlo > 0
        && id.params.iter().any(|p| {
            p.monte_carlo
                .is_some_and(|m| !(m.1.is_finite() && m.2.is_finite()))
        })
    {
        return Err(ArmcalComputationError::new_err(format!(
            "cannot identify `{}`: none of the {monte_carlo} Monte Carlo trials converged, so \
             the identification's uncertainty cannot be checked{}",
            escape(nominal.name()),
            id.warnings
                .iter()
                .find(|w| w.contains("Monte Carlo"))
                .map_or(String::new(), |w| format!(": {w}"))
        )));
    }
    let corrected = id
        .machine
        .with_name(format!("{} (identified)", nominal.name()));
    let header = format!(
        "Identified by armcal.identify (Python) from the nominal machine `{}`,\n\
         the data {} ({} rows) and the artefacts {}; --params {}.\n\
         Residual RMS {:.3e} mm.",
        escape(nominal.name()),
        files_shown.join(", "),
        data.observations.len(),
        escape_path(&art.path),
        escape(params),
        id.residual_rms_mm,
    );
    let toml = machine_to_toml(&corrected, &header);
    let result = IdentResult::new(IdentInputs {
        nominal,
        artefacts: &art,
        data: &data,
        id: &id,
        noise,
        monte_carlo_trials: monte_carlo,
        corrected_machine: toml,
    });
    let json_path = Path::new("<result>");
    let json = String::from_utf8(result.to_json(json_path).map_err(err)?)
        .map_err(|e| bad(e.to_string()))?;
    let params = serde_json::to_value(&result.params).map_err(|e| bad(e.to_string()))?;
    Ok(PyIdentification {
        params,
        target_names: art
            .artefacts
            .targets
            .iter()
            .map(|t| t.name.clone())
            .collect(),
        corrected: PyMachine::new(corrected, header),
        id,
        json,
    })
}

// ---------------------------------------------------------------------------------------
// artefacts, specifications and results as Python values

/// The name an artefacts dict gets in messages; the lines are those of the TOML text
/// `artefacts_toml(dict)` returns.
const ARTEFACTS_NAME: &str = "<artefacts>";

/// The name a specification dict gets in messages.
const SPEC_NAME: &str = "<spec>";

/// The name joint angles from Python get in `verify`'s messages.
const POINTS_NAME: &str = "<points>";

/// The name a test log from Python gets in messages.
const LOG_NAME: &str = "<log>";

/// A Python value (dict, list, str, int, float, bool, numpy array) as a TOML value; `None`
/// is `None` (a key left out). `at` is where, for the message.
fn py_to_toml(v: &Bound<'_, PyAny>, at: &str) -> PyResult<Option<toml::Value>> {
    use toml::Value;
    if v.is_none() {
        return Ok(None);
    }
    if v.is_instance_of::<pyo3::types::PyBool>() {
        return Ok(Some(Value::Boolean(v.extract()?)));
    }
    if v.is_instance_of::<PyString>() {
        return Ok(Some(Value::String(v.extract()?)));
    }
    if let Some(i) = as_integer(v)? {
        return Ok(Some(Value::Integer(i)));
    }
    if !v.hasattr("keys")? && !v.hasattr("__len__")? {
        if let Ok(x) = v.extract::<f64>() {
            return Ok(Some(Value::Float(x)));
        }
    }
    if v.hasattr("keys")? {
        let mut t = toml::Table::new();
        for k in v.call_method0("keys")?.try_iter()? {
            let k = k?;
            let key = k.str()?.to_string();
            if let Some(x) = py_to_toml(&v.get_item(&k)?, &format!("{at}.{key}"))? {
                t.insert(key, x);
            }
        }
        return Ok(Some(Value::Table(t)));
    }
    // a numpy array: its elements as Python numbers
    let seq = if v.hasattr("tolist")? {
        v.call_method0("tolist")?
    } else {
        v.clone()
    };
    if let Ok(x) = seq.extract::<f64>() {
        return Ok(Some(Value::Float(x)));
    }
    if seq.is_instance_of::<PyList>() || seq.is_instance_of::<pyo3::types::PyTuple>() {
        let mut out = Vec::new();
        for (i, x) in seq.try_iter()?.enumerate() {
            match py_to_toml(&x?, &format!("{at}[{i}]"))? {
                Some(x) => out.push(x),
                None => return Err(bad(format!("{at}[{i}]: None is not a TOML value"))),
            }
        }
        return Ok(Some(Value::Array(out)));
    }
    Err(bad(format!(
        "{at}: a {} is not a TOML value (dict, list, str, int, float or bool)",
        v.get_type().name()?
    )))
}

/// The TOML text of a dict (the file it stands for).
fn dict_to_toml_text(d: &Bound<'_, PyAny>, what: &str) -> PyResult<String> {
    if !d.hasattr("keys")? {
        return Err(bad(format!(
            "{what} must be a path to a TOML file or a dict of its tables, got a {}",
            d.get_type().name()?
        )));
    }
    match py_to_toml(d, what)? {
        Some(v @ toml::Value::Table(_)) => {
            toml::to_string(&v).map_err(|e| bad(format!("{what}: cannot be written as TOML: {e}")))
        }
        _ => Err(bad(format!("{what} must be a dict"))),
    }
}

/// The artefacts: a path to the TOML file, or a dict of the same structure (`nest`,
/// `sphere`, `length`: lists of dicts; `instrument`: a dict), read as the TOML text
/// [`artefacts_toml`] gives, so that the checks and messages are the file's.
fn artefacts_of(a: &Bound<'_, PyAny>) -> PyResult<ArtefactsFile> {
    if is_path(a)? {
        let p: PathBuf = a.extract()?;
        return read_artefacts(&p).map_err(err);
    }
    let text = dict_to_toml_text(a, "artefacts")?;
    parse_artefacts(Path::new(ARTEFACTS_NAME), &text).map_err(err)
}

/// The TOML text an artefacts dict is read as (``identify``, ``standards_test`` take the
/// dict as this file, named ``<artefacts>``: the lines their messages name are this text's).
/// Not checked here: the reader checks it when it is used.
#[pyfunction]
fn artefacts_toml(artefacts: &Bound<'_, PyAny>) -> PyResult<String> {
    dict_to_toml_text(artefacts, "artefacts")
}

/// A JSON value as Python objects (numbers keep their bits: serde_json holds the f64).
fn json_to_py<'py>(py: Python<'py>, v: &serde_json::Value) -> PyResult<Bound<'py, PyAny>> {
    use serde_json::Value;
    Ok(match v {
        Value::Null => py.None().into_bound(py),
        Value::Bool(b) => pyo3::types::PyBool::new(py, *b).to_owned().into_any(),
        Value::Number(n) => match (n.as_u64(), n.as_i64(), n.as_f64()) {
            (Some(u), _, _) if !n.is_f64() => u.into_pyobject(py)?.into_any(),
            (_, Some(i), _) if !n.is_f64() => i.into_pyobject(py)?.into_any(),
            (_, _, Some(x)) => x.into_pyobject(py)?.into_any(),
            _ => py.None().into_bound(py),
        },
        Value::String(s) => PyString::new(py, s).into_any(),
        Value::Array(a) => {
            let l = PyList::empty(py);
            for x in a {
                l.append(json_to_py(py, x)?)?;
            }
            l.into_any()
        }
        Value::Object(o) => {
            let d = PyDict::new(py);
            for (k, x) in o {
                d.set_item(k, json_to_py(py, x)?)?;
            }
            d.into_any()
        }
    })
}

// ---------------------------------------------------------------------------------------
// verify

/// An `(n, dof)` array of joint angles in degrees as the CSV text of the file `name` with the columns
/// `theta1_deg..` (as many as the array has), so the pose reader checks it as a file: a
/// wrong joint count, a NaN (an empty cell) and an angle out of range get the file's
/// message, the row i being line i + 2.
fn angle_array_text(x: &Bound<'_, PyAny>, name: &str) -> PyResult<String> {
    let a = as_f64_array(x)?;
    let shape = a.shape().to_vec();
    let cols = match shape.as_slice() {
        [_, k] if *k > 0 => *k,
        _ => {
            return Err(bad(format!(
                "{name}: joint angles must be an (n, dof) array in degrees (the columns \
                 theta1_deg..thetaN_deg of a log), got shape {shape:?}"
            )))
        }
    };
    let heads = angle_columns(cols);
    let heads: Vec<&str> = heads.iter().map(String::as_str).collect();
    let mut w = CsvOut::new(&heads);
    for row in a
        .as_slice()
        .map_err(|e| bad(e.to_string()))?
        .chunks_exact(cols)
    {
        let cells: Vec<String> = row.iter().map(|v| format_number(*v)).collect();
        w.row_str(cells.iter().map(String::as_str));
    }
    String::from_utf8(w.into_bytes()).map_err(|e| bad(e.to_string()))
}

/// Check a length argument as the CLI's `parse_length_mm` does.
fn length_arg(what: &str, v: f64) -> PyResult<f64> {
    use armcal_io::limits::MAX_LENGTH_MM;
    if !(v.is_finite() && v > 0.0) {
        return Err(bad(format!("{what}: `{v:?}` is not a finite number > 0")));
    }
    if v > MAX_LENGTH_MM {
        return Err(bad(format!(
            "{what}: a length of {v:?} mm is beyond the limit of +-{MAX_LENGTH_MM} mm"
        )));
    }
    Ok(v)
}

/// The paper's verification on a standard sphere (`armcal verify --json`): the probed
/// points' joint angles through the nominal model and, with `calibration`, the corrected
/// one; a least-squares sphere to each, less the probe ball.
///
/// `points`: a path to the joint-angle log (CSV with theta1_deg..), a DataFrame / dict of
/// its columns, or an `(n, dof)` array of degrees; arrays and dicts are read as the file
/// `<points>` (row i = line i + 2). `calibration`: None, a path to a calibration result
/// (JSON of `armcal calibrate --output`) or a `Calibration`; it must have been made for this
/// machine's name unless `force`. Returns the CLI's JSON as a dict.
#[pyfunction]
#[pyo3(signature = (machine, points, diameter_mm = PAPER_SPHERE_DIAMETER_MM, calibration = None,
    force = false))]
fn verify<'py>(
    py: Python<'py>,
    machine: &PyMachine,
    points: &Bound<'py, PyAny>,
    diameter_mm: f64,
    calibration: Option<&Bound<'py, PyAny>>,
    force: bool,
) -> PyResult<Bound<'py, PyAny>> {
    let nominal = &machine.m;
    let diameter_mm = length_arg("diameter_mm", diameter_mm)?;
    let corrected = match calibration {
        None => None,
        Some(c) if is_path(c)? => {
            let p: PathBuf = c.extract()?;
            let r = read_result(&p).map_err(err)?;
            r.check_use(&p, nominal, force).map_err(err)?;
            Some(nominal.with_dalpha_rad(&r.delta_alpha_rad).map_err(err)?)
        }
        Some(c) => {
            let cal = c.extract::<PyRef<'_, PyCalibration>>().map_err(|_| {
                bad(
                    "calibration must be a path to a calibration result (JSON) or an \
                     armcal.Calibration",
                )
            })?;
            if !force && cal.nominal_name != nominal.name() {
                return Err(bad(format!(
                    "the calibration was made for machine `{}`, not `{}`: give the machine \
                     it was made for, or force=True to apply it anyway",
                    escape(&cal.nominal_name),
                    escape(nominal.name())
                )));
            }
            Some(nominal.with_dalpha_rad(&cal.delta_alpha_rad).map_err(err)?)
        }
    };
    let (log, path) = if is_path(points)? {
        let p: PathBuf = points.extract()?;
        (read_poses(&p, nominal.dof()).map_err(err)?, p)
    } else {
        let text = if points.hasattr("keys")? {
            columns_text(points, POINTS_NAME, "points")?
        } else {
            angle_array_text(points, POINTS_NAME)?
        };
        (
            parse_poses(Path::new(POINTS_NAME), &text, nominal.dof()).map_err(err)?,
            PathBuf::from(POINTS_NAME),
        )
    };
    log.check_ranges(&path, nominal).map_err(err)?;
    let q: Vec<Vec<f64>> = log
        .joints_deg
        .iter()
        .map(|v| v.iter().map(|x| x.to_radians()).collect())
        .collect();
    let rep = py
        .detach(|| verify_sphere(nominal, corrected.as_ref(), &q, diameter_mm))
        .map_err(|e| {
            to_py(
                anyhow::Error::new(e)
                    .context(format!("fitting the sphere of {}", escape_path(&path))),
            )
        })?;
    check_verify_report(&rep, &path).map_err(err)?;
    ensure_finite(
        Path::new("<result>"),
        "a sphere diameter or centre",
        verify_values(&rep),
    )
    .map_err(err)?;
    json_to_py(py, &verify_to_json(&rep))
}

// ---------------------------------------------------------------------------------------
// the standards' tests

/// The ISO 10360-12 or ASME B89.4.22 figures of a test log (`armcal test SUITE --json`).
///
/// `log`: a path to the test log (CSV: test, position, articulation, target,
/// theta1_deg..thetaN_deg), or a DataFrame / dict of its columns (read as the file `<log>`,
/// row i = line i + 2). `artefacts`: a path to the artefacts TOML or a dict of its tables.
/// `suite`: `iso10360-12` or `b89.4.22`. `spec`: None, a path to the limits TOML or a dict
/// of limits (`{"p_form_mm": 0.02}`). Returns the CLI's JSON as a dict: `machine`, `suite`,
/// one key per figure with data (`p_size_mm`, `p_form_mm`, `l_dia_mm`, `e_uni_mm`,
/// `spat_max_mm`, `spat_2sigma_mm`, `effective_diameter_mm`, `volumetric_max_mm`,
/// `volumetric_2sigma_mm`), `per_position`, `uncertainty` (per figure; the spheres'
/// `diameter_std_mm` and the spec's `[uncertainty]` noise counted as the CLI counts them),
/// `noise_basis`, `decision_rule`, and `spec` when limits are given.
#[pyfunction]
#[pyo3(signature = (machine, log, artefacts, suite, spec = None))]
fn standards_test<'py>(
    py: Python<'py>,
    machine: &PyMachine,
    log: &Bound<'py, PyAny>,
    artefacts: &Bound<'py, PyAny>,
    suite: &str,
    spec: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyAny>> {
    let m = &machine.m;
    let suite = Suite::from_code(suite).ok_or_else(|| {
        bad(format!(
            "suite must be one of {}, got `{}`",
            Suite::ALL.map(Suite::code).join(", "),
            escape(suite)
        ))
    })?;
    let art = artefacts_of(artefacts)?;
    let spec = match spec {
        None => None,
        Some(s) if is_path(s)? => Some(read_spec(&s.extract::<PathBuf>()?).map_err(err)?),
        Some(s) => {
            let text = dict_to_toml_text(s, "spec")?;
            Some(parse_spec(Path::new(SPEC_NAME), &text).map_err(err)?)
        }
    };
    let (log, path) = if is_path(log)? {
        let p: PathBuf = log.extract()?;
        (read_test_log(&p, m, &art).map_err(err)?, p)
    } else {
        let t = table_of_columns(log, LOG_NAME, "log")?;
        (
            parse_test_log(&t, m, &art).map_err(err)?,
            PathBuf::from(LOG_NAME),
        )
    };
    suite_rows(&log, &path, suite).map_err(err)?;
    let f = py
        .detach(|| evaluate_log(m, &art, &log, &path, suite))
        .map_err(err)?;
    ensure_finite(&path, "a test figure", figure_values(&f)).map_err(err)?;
    // the spheres' calibration uncertainties (`diameter_std_mm`) as `armcal test` passes them
    let v = figures_to_json_u(
        &f,
        &art.artefacts,
        &art.diameter_std_mm,
        m.name(),
        suite.code(),
        spec.as_ref(),
    );
    json_to_py(py, &v)
}

// ---------------------------------------------------------------------------------------
// calibrate

/// The result of `calibrate`: the six perpendicularity errors of a 6-axis arm.
#[pyclass(name = "Calibration", module = "armcal", frozen, get_all)]
struct PyCalibration {
    /// `model` or `paper`.
    method: String,
    /// The six errors da1..da6, rad.
    delta_alpha_rad: [f64; 6],
    /// Their standard uncertainties, rad (model method only).
    delta_alpha_std_rad: Option<[f64; 6]>,
    /// The errors in degrees.
    delta_alpha_deg: [f64; 6],
    /// The errors in arcseconds.
    delta_alpha_arcsec: [f64; 6],
    /// Correlation matrix of the errors (model method only), rows of 6.
    delta_alpha_correlation: Option<[[f64; 6]; 6]>,
    /// RMS residual per coordinate, mm.
    residual_rms_mm: f64,
    /// Points used.
    n_points: usize,
    /// Condition number (model method only).
    condition_number: Option<f64>,
    /// Weighted fit: chi^2 per degree of freedom (about 1 if the noise model fits).
    chi2_per_dof: Option<f64>,
    /// The arm's base in the instrument's frame: translation_mm, rotation_deg.
    base_translation_mm: [f64; 3],
    /// The base rotation, degrees (x-y-z fixed axes).
    base_rotation_deg: [f64; 3],
    /// Things a person should know.
    warnings: Vec<String>,
    /// The corrected machine (dalpha filled in).
    machine: PyMachine,
    /// The name of the nominal machine it was made for (`verify` checks it).
    nominal_name: String,
}

#[pymethods]
impl PyCalibration {
    fn __repr__(&self) -> String {
        format!(
            "Calibration(method={:?}, delta_alpha_arcsec=[{}], residual_rms_mm={:.4e})",
            self.method,
            self.delta_alpha_arcsec
                .iter()
                .map(|v| format!("{v:.2}"))
                .collect::<Vec<_>>()
                .join(", "),
            self.residual_rms_mm
        )
    }
}

/// The paper's calibration of the six perpendicularity errors (`armcal calibrate`) from a
/// measurement CSV; `method` is `model` (exact nonlinear least squares) or `paper` (the
/// paper's first-order formulas).
#[pyfunction]
#[pyo3(signature = (machine, measurements, method = "model", instrument_noise_mm = None,
    encoder_noise_arcsec = None))]
fn calibrate(
    py: Python<'_>,
    machine: &PyMachine,
    measurements: PathBuf,
    method: &str,
    instrument_noise_mm: Option<f64>,
    encoder_noise_arcsec: Option<f64>,
) -> PyResult<PyCalibration> {
    let nominal = &machine.m;
    let noise = noise_of(instrument_noise_mm, encoder_noise_arcsec)?.map(|n| model::NoiseModel {
        instrument_mm: n.instrument_mm,
        encoder_arcsec: n.encoder_arcsec,
    });
    if method != "model" && method != "paper" {
        return Err(bad(format!(
            "method must be `model` or `paper`, got `{}`",
            escape(method)
        )));
    }
    if noise.is_some() && method == "paper" {
        return Err(bad("noise weights apply to method `model` only"));
    }
    // angles beyond a joint's declared range are accepted; their notes are not shown here
    let (data, _range_notes) = read_measurements_for(&measurements, nominal).map_err(err)?;
    let from_data = |e: CalibError| {
        to_py(anyhow::Error::new(e).context(format!(
            "{}: cannot calibrate `{}` from these measurements",
            escape_path(&measurements),
            escape(nominal.name())
        )))
    };
    let out = py.detach(|| -> Result<_, CalibError> {
        if method == "model" {
            let r = model::estimate_weighted(nominal, &data, noise.as_ref())?;
            Ok((
                r.delta_alpha_rad,
                Some(r.delta_alpha_std_rad),
                Some(r.condition_number),
                Some(r.delta_alpha_correlation),
                r.base_in_instrument,
                r.residual_rms_mm,
                r.warnings,
                r.chi2_per_dof,
            ))
        } else {
            let r = paper::estimate(nominal, &data)?;
            let (rms, pose) = model::residual_rms_with(nominal, r.delta_alpha_rad, &data)?;
            check_plausible(&r.delta_alpha_rad, None)?;
            if let Err(e @ CalibError::Implausible { .. }) = model::estimate(nominal, &data) {
                return Err(e);
            }
            let mut w = vec![
                "the paper's formulas are first-order, tied to the ideal geometry, take dY in the \
                 instrument's own Y axis, and give no sign for da1, da3, da5; compare with \
                 --method model"
                    .to_string(),
            ];
            if rms > 0.05 {
                w.push(format!(
                    "these errors leave {rms:.3} mm RMS between the model and the measurements"
                ));
            }
            Ok((r.delta_alpha_rad, None, None, None, pose, rms, w, None))
        }
    });
    let (da, std, cond, corr, pose, rms, warnings, chi2) = out.map_err(from_data)?;
    let corrected = nominal
        .with_dalpha_rad(&da)
        .map_err(err)?
        .with_name(format!("{} (calibrated)", nominal.name()));
    let header = format!(
        "Corrected by armcal.calibrate(method={method:?}) (Python) from {}; dalpha_deg filled in.",
        escape_path(&measurements)
    );
    Ok(PyCalibration {
        method: method.to_string(),
        delta_alpha_rad: da,
        delta_alpha_std_rad: std,
        delta_alpha_deg: da.map(rad_to_deg),
        delta_alpha_arcsec: da.map(rad_to_arcsec),
        delta_alpha_correlation: corr,
        residual_rms_mm: rms,
        n_points: data.len(),
        condition_number: cond,
        chi2_per_dof: chi2,
        base_translation_mm: pose.translation_mm,
        base_rotation_deg: pose.rotation_deg(),
        warnings,
        machine: PyMachine::new(corrected, header),
        nominal_name: nominal.name().to_string(),
    })
}

// ---------------------------------------------------------------------------------------

/// armcal: calibration of articulated-arm coordinate measuring machines (Rust engine).
#[pymodule(name = "armcal")]
fn armcal_py(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("ArmcalError", py.get_type::<ArmcalError>())?;
    m.add(
        "ArmcalComputationError",
        py.get_type::<ArmcalComputationError>(),
    )?;
    m.add_class::<PyMachine>()?;
    m.add_class::<PyFit>()?;
    m.add_class::<PyIdentification>()?;
    m.add_class::<PyCalibration>()?;
    m.add_function(wrap_pyfunction!(fit_sphere, m)?)?;
    m.add_function(wrap_pyfunction!(fit_plane, m)?)?;
    m.add_function(wrap_pyfunction!(fit_line, m)?)?;
    m.add_function(wrap_pyfunction!(fit_circle, m)?)?;
    m.add_function(wrap_pyfunction!(identify, m)?)?;
    m.add_function(wrap_pyfunction!(design, m)?)?;
    m.add_function(wrap_pyfunction!(calibrate, m)?)?;
    m.add_function(wrap_pyfunction!(verify, m)?)?;
    m.add_function(wrap_pyfunction!(standards_test, m)?)?;
    m.add_function(wrap_pyfunction!(artefacts_toml, m)?)?;
    m.add("PAPER_SPHERE_DIAMETER_MM", PAPER_SPHERE_DIAMETER_MM)?;
    Ok(())
}
