//! Command-line flags, parsed and validated into typed values before any work starts.

use armcal::calib::plan::PlanOptions;
use armcal::machine::Pose;
use armcal_io::ident_data::JointLogKind;
use armcal_io::limits::{
    MAX_LENGTH_MM, MAX_MACHINE_ANGLE_DEG, MAX_POSTURES, MAX_REFERENCE_POINTS, MAX_REPEATS,
    MAX_SPHERE_POINTS, MAX_SWEEP_POINTS,
};
use clap::{Args, Parser, Subcommand, ValueEnum};
use std::path::PathBuf;
use thiserror::Error;

/// An option value that is syntactically fine but makes no sense (exit code 2).
#[derive(Debug, Error)]
#[error("{0}")]
pub struct UsageError(pub String);

/// armcal: calibrate articulated arm coordinate measuring machines.
///
/// Lengths are millimetres, angles on every interface degrees.
#[derive(Debug, Parser)]
#[command(name = "armcal", version, about, long_about = None)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Forward kinematics: probe-ball centres of the poses in a CSV file.
    Fk(FkArgs),
    /// Least-squares fit of a plane, line, circle or sphere to points.
    Fit(FitArgs),
    /// Print the six experiments of the paper's procedure (sections 3.1-3.6).
    Plan(PlanArgs),
    /// Simulate the procedure on a virtual arm with known true geometry.
    Simulate(SimulateArgs),
    /// Estimate the six perpendicularity errors from a measurement file.
    Calibrate(CalibrateArgs),
    /// Simulate probing a standard sphere with a virtual arm.
    SimulateSphere(SphereArgs),
    /// Standard-sphere verification: the sphere with the nominal and the corrected model.
    Verify(VerifyArgs),
    /// Identify every geometric parameter of the arm from nest, sphere, length and
    /// reference-point data.
    Identify(IdentifyArgs),
    /// Judge an identified machine on data it did not see: the predicted centres, spreads
    /// and calibrated lengths of held-out nests and spheres, with their predicted standard
    /// uncertainty and z.
    Validate(ValidateArgs),
    /// Simulate identification data: a virtual arm seats its probe in nests, touches
    /// spheres and shows its probe to a reference instrument.
    SimulateArtefacts(SimulateArtefactsArgs),
    /// What to measure: the postures per nest and sphere that identify the arm best for a
    /// task (a point, a length), the predicted uncertainty after each block, what stays
    /// unseen, and where the artefacts give no positions, where to put them (Markdown
    /// procedure, SVG curve, figures JSON, poses CSV, proposed artefacts TOML).
    Design(DesignArgs),
    /// ISO 10360-12 or ASME B89.4.22 figures from a test log (joint angles), with pass/fail
    /// against a specification.
    Test(TestArgs),
    /// Simulate the test logs of ISO 10360-12 or ASME B89.4.22 with a virtual arm.
    SimulateTest(SimulateTestArgs),
    /// The operator's procedure of the ISO 10360-12 or ASME B89.4.22 tests: where to put each
    /// artefact, how to probe it, which log rows to record (Markdown), and the postures that
    /// reach every point on the nominal machine (CSV).
    PlanTest(PlanTestArgs),
    /// A self-contained HTML report of an identification and the standards' figures.
    Report(ReportArgs),
    /// Recompute the paper's printed results from its printed inputs (its unit slip shown);
    /// with --sensitivities, what its formulas respond to on a virtual arm.
    PaperCheck(PaperCheckArgs),
    /// Import a machine from another description (a URDF robot model).
    #[command(subcommand)]
    Import(ImportCommand),
    /// Write a machine into another description: back into its URDF, or a DH table.
    #[command(subcommand)]
    Export(ExportCommand),
}

/// `armcal paper-check`.
#[derive(Debug, Args)]
pub struct PaperCheckArgs {
    /// Also derive, by differences of the paper's estimator on a virtual arm, what each of its
    /// results responds to (Eq. 5 and 6 term by term), for the aligned instrument, the turned
    /// one of the README and 100 random instrument poses.
    #[arg(long)]
    pub sensitivities: bool,
    /// The virtual arm for --sensitivities (default: the paper's arm, the geometry of
    /// machines/romer-infinite-2.0.toml).
    #[arg(long, requires = "sensitivities")]
    pub machine: Option<PathBuf>,
}

/// What `armcal import` reads.
#[derive(Debug, Subcommand)]
pub enum ImportCommand {
    /// A serial chain of revolute (and fixed) joints of a URDF file as an exact machine file.
    Urdf(ImportUrdfArgs),
}

/// `armcal import urdf`.
#[derive(Debug, Args)]
pub struct ImportUrdfArgs {
    /// The URDF file.
    pub urdf: PathBuf,
    /// The link the machine's reference frame is (the chain starts here).
    #[arg(long)]
    pub base: String,
    /// The link whose origin is the probe-ball centre (the chain ends here).
    #[arg(long)]
    pub tip: String,
    /// Probe-ball diameter, mm (URDF has none).
    #[arg(long, default_value_t = 0.0, value_parser = parse_nonneg)]
    pub ball_diameter_mm: f64,
    /// The machine file to write (TOML).
    #[arg(long)]
    pub output: PathBuf,
    /// Overwrite protection.
    #[command(flatten)]
    pub out: OutputFlags,
}

/// What `armcal export` writes.
#[derive(Debug, Subcommand)]
pub enum ExportCommand {
    /// The URDF the machine was imported from, with only the `<origin>`s of the chain's
    /// joints rewritten so that its forward kinematics from --base to --tip are the
    /// machine's; everything else kept byte for byte. Prints the changed joints (also as
    /// `<origin>` elements to paste into a xacro).
    Urdf(ExportUrdfArgs),
    /// The machine's parameters per link in armcal's convention (units in the column names).
    Dh(ExportDhArgs),
}

/// `armcal export urdf`.
#[derive(Debug, Args)]
pub struct ExportUrdfArgs {
    /// The (identified) machine file, imported from --urdf's chain by `armcal import urdf`.
    #[arg(long)]
    pub machine: PathBuf,
    /// The original URDF file.
    #[arg(long)]
    pub urdf: PathBuf,
    /// The chain's base link (as given to `armcal import urdf`).
    #[arg(long)]
    pub base: String,
    /// The chain's tip link (as given to `armcal import urdf`).
    #[arg(long)]
    pub tip: String,
    /// The calibrated URDF to write.
    #[arg(long)]
    pub output: PathBuf,
    /// Also write the changed joints as CSV (name, old and new xyz in m and rpy in rad).
    #[arg(long)]
    pub table: Option<PathBuf>,
    /// Overwrite protection.
    #[command(flatten)]
    pub out: OutputFlags,
}

/// The format of `armcal export dh`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum DhFormat {
    /// One row per link.
    Csv,
    /// The links, the base pose and the probe.
    Json,
}

/// `armcal export dh`.
#[derive(Debug, Args)]
pub struct ExportDhArgs {
    /// The machine file.
    #[arg(long)]
    pub machine: PathBuf,
    /// The table to write.
    #[arg(long)]
    pub output: PathBuf,
    /// csv (links only) or json (links, base pose, probe).
    #[arg(long, value_enum, default_value_t = DhFormat::Csv)]
    pub format: DhFormat,
    /// Overwrite protection.
    #[command(flatten)]
    pub out: OutputFlags,
}

/// Parse "x,y,z" as three finite numbers.
pub fn parse_vec3(s: &str) -> Result<[f64; 3], String> {
    let v = parse_list(s)?;
    <[f64; 3]>::try_from(v.as_slice())
        .map_err(|_| format!("expected three comma-separated numbers, got `{s}`"))
}

/// Parse "a,b,c,d" as four finite numbers.
pub fn parse_vec4(s: &str) -> Result<[f64; 4], String> {
    let v = parse_list(s)?;
    <[f64; 4]>::try_from(v.as_slice())
        .map_err(|_| format!("expected four comma-separated numbers, got `{s}`"))
}

/// Parse "x,y,z" as a position, mm, each within +-[`MAX_LENGTH_MM`].
pub fn parse_position_mm(s: &str) -> Result<[f64; 3], String> {
    let v = parse_vec3(s)?;
    for x in v {
        within("a coordinate", x, MAX_LENGTH_MM, "mm")?;
    }
    Ok(v)
}

/// Parse "a,b,c,d" as four joint angles, deg, each within +-[`MAX_MACHINE_ANGLE_DEG`].
pub fn parse_joints4_deg(s: &str) -> Result<[f64; 4], String> {
    let v = parse_vec4(s)?;
    for x in v {
        within("an angle", x, MAX_MACHINE_ANGLE_DEG, "deg")?;
    }
    Ok(v)
}

fn within(what: &str, v: f64, max: f64, unit: &str) -> Result<(), String> {
    if v.abs() <= max {
        Ok(())
    } else {
        Err(format!(
            "{what} of {v:?} {unit} is beyond the limit of +-{max} {unit}"
        ))
    }
}

/// Parse "tx,ty,tz,rx,ry,rz" (mm, deg) as a pose (translations within +-[`MAX_LENGTH_MM`],
/// angles within +-[`MAX_MACHINE_ANGLE_DEG`]).
pub fn parse_pose(s: &str) -> Result<Pose, String> {
    let v = parse_list(s)?;
    if v.len() != 6 {
        return Err(format!(
            "expected six comma-separated numbers tx_mm,ty_mm,tz_mm,rx_deg,ry_deg,rz_deg, got `{}`",
            armcal_io::error::echo(s)
        ));
    }
    for t in &v[..3] {
        within("a translation", *t, MAX_LENGTH_MM, "mm")?;
    }
    for r in &v[3..] {
        within("a rotation", *r, MAX_MACHINE_ANGLE_DEG, "deg")?;
    }
    Ok(Pose::from_deg([v[0], v[1], v[2]], [v[3], v[4], v[5]]))
}

fn parse_list(s: &str) -> Result<Vec<f64>, String> {
    s.split(',')
        .map(|p| {
            let p = p.trim();
            match p.parse::<f64>() {
                Ok(v) if v.is_finite() => Ok(v),
                _ => Err(format!(
                    "`{}` is not a finite number",
                    armcal_io::error::echo(p)
                )),
            }
        })
        .collect()
}

/// A finite number >= 0.
pub fn parse_nonneg(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() && v >= 0.0 => Ok(v),
        _ => Err(format!(
            "`{}` is not a finite number >= 0",
            armcal_io::error::echo(s)
        )),
    }
}

/// A finite number > 0.
pub fn parse_pos(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok(v),
        _ => Err(format!(
            "`{}` is not a finite number > 0",
            armcal_io::error::echo(s)
        )),
    }
}

/// A number in `0..=max` (`unit` for the message).
fn nonneg_at_most(s: &str, max: f64, unit: &str) -> Result<f64, String> {
    let v = parse_nonneg(s)?;
    if v > max {
        return Err(format!("{v:?} {unit} is beyond the limit of {max} {unit}"));
    }
    Ok(v)
}

/// A length (diameter) in `(0, MAX_LENGTH_MM]`, mm.
pub fn parse_length_mm(s: &str) -> Result<f64, String> {
    let v = parse_pos(s)?;
    within("a length", v, MAX_LENGTH_MM, "mm")?;
    Ok(v)
}

/// Reference-instrument noise, mm, at most
/// [`armcal_io::limits::MAX_INSTRUMENT_NOISE_MM`].
pub fn parse_instrument_noise_mm(s: &str) -> Result<f64, String> {
    // the rule is the library's, shared with the Python package
    armcal_io::limits::check_instrument_noise_mm(parse_nonneg(s)?)
}

/// Encoder noise, arcsec, at most [`armcal_io::limits::MAX_ENCODER_NOISE_ARCSEC`].
pub fn parse_encoder_noise_arcsec(s: &str) -> Result<f64, String> {
    armcal_io::limits::check_encoder_noise_arcsec(parse_nonneg(s)?)
}

/// An angle in `0..=180` deg (a margin or a spread: more than half a turn means nothing).
pub fn parse_half_turn_deg(s: &str) -> Result<f64, String> {
    nonneg_at_most(s, 180.0, "deg")
}

/// A whole number in `min..=max`.
fn count(s: &str, min: usize, max: usize) -> Result<usize, String> {
    match s.trim().parse::<usize>() {
        Ok(n) if (min..=max).contains(&n) => Ok(n),
        _ => Err(format!(
            "`{}` is not a whole number from {min} to {max}",
            armcal_io::error::echo(s)
        )),
    }
}

/// `--repeats`: 1 to [`MAX_REPEATS`].
pub fn parse_repeats(s: &str) -> Result<usize, String> {
    count(s, 1, MAX_REPEATS)
}

/// `--sweep-points`: 3 (a plane) to [`MAX_SWEEP_POINTS`].
pub fn parse_sweep_points(s: &str) -> Result<usize, String> {
    count(s, 3, MAX_SWEEP_POINTS)
}

/// `simulate-sphere --points`: 4 (a sphere) to [`MAX_SPHERE_POINTS`].
pub fn parse_sphere_points(s: &str) -> Result<usize, String> {
    count(s, 4, MAX_SPHERE_POINTS)
}

/// `simulate-artefacts --postures`: 1 to [`MAX_POSTURES`].
pub fn parse_postures(s: &str) -> Result<usize, String> {
    count(s, 1, MAX_POSTURES)
}

/// `simulate-artefacts --reference-points`: 0 to [`MAX_REFERENCE_POINTS`].
pub fn parse_reference_points(s: &str) -> Result<usize, String> {
    count(s, 0, MAX_REFERENCE_POINTS)
}

/// `identify --monte-carlo`: a whole number (the library says how many it accepts).
pub fn parse_trials(s: &str) -> Result<usize, String> {
    s.trim().parse::<usize>().map_err(|_| {
        format!(
            "`{}` is not a whole number of trials",
            armcal_io::error::echo(s)
        )
    })
}

/// Shared by the subcommands that write files.
#[derive(Debug, Args, Clone, Copy)]
pub struct OutputFlags {
    /// Let an output of this run replace one of its input files (refused otherwise: an
    /// output path that names an input, or a hard link to one, is an error).
    #[arg(long)]
    pub overwrite: bool,
}

/// `armcal fk`.
#[derive(Debug, Args)]
pub struct FkArgs {
    /// Machine file (TOML).
    #[arg(long)]
    pub machine: PathBuf,
    /// Pose file: CSV with theta1_deg..thetaN_deg (other columns are passed through).
    #[arg(long)]
    pub angles: PathBuf,
    /// Write the poses with x_mm,y_mm,z_mm appended (full precision) to this CSV file; an
    /// input's own x_mm, y_mm, z_mm columns are replaced by the computed ones.
    #[arg(long)]
    pub output: Option<PathBuf>,
    /// Output options.
    #[command(flatten)]
    pub out: OutputFlags,
}

/// The shape to fit.
#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum Shape {
    /// Sphere (free diameter, or fixed with --fixed-diameter-mm).
    Sphere,
    /// Plane.
    Plane,
    /// 3-D circle (least-squares plane, then a circle in it: NIST's method).
    Circle,
    /// 3-D line.
    Line,
}

/// `armcal fit`.
#[derive(Debug, Args)]
pub struct FitArgs {
    /// Which shape.
    #[arg(value_enum)]
    pub shape: Shape,
    /// Points: CSV with x_mm,y_mm,z_mm, or a NIST `.ds` file.
    #[arg(long)]
    pub points: PathBuf,
    /// The fit as one JSON object: `--json` (or `--json -`) prints it instead of the table,
    /// `--json PATH` writes it to PATH and prints the table.
    #[arg(long, value_name = "PATH", num_args = 0..=1, default_missing_value = "-")]
    pub json: Option<PathBuf>,
    /// Sphere only: fit the centre of a sphere of this known diameter (e.g. a probe ball), mm.
    #[arg(long, value_parser = parse_length_mm)]
    pub fixed_diameter_mm: Option<f64>,
    /// Output options.
    #[command(flatten)]
    pub out: OutputFlags,
}

/// Options that shape the plan (shared by `plan` and `simulate`).
#[derive(Debug, Args, Clone)]
pub struct PlanFlags {
    /// Repeated readings of each fixed posture (da2, da4, da6), 1 to 1000.
    #[arg(long, default_value_t = 5, value_parser = parse_repeats)]
    pub repeats: usize,
    /// Points per sweep (da1, da3, da5), 3 to 1000.
    #[arg(long, default_value_t = 15, value_parser = parse_sweep_points)]
    pub sweep_points: usize,
    /// Keep sweeps this far inside the joint ranges, deg (0 to 180).
    #[arg(long, default_value_t = 2.0, value_parser = parse_half_turn_deg)]
    pub sweep_margin_deg: f64,
    /// Joints 1-4 where the paper leaves them free (3.1, 3.2; joints 1-2 of 3.4), deg
    /// (default 0,90,0,0; with a measuring volume the planner chooses them).
    #[arg(long, value_parser = parse_joints4_deg, allow_hyphen_values = true)]
    pub free_joints_deg: Option<[f64; 4]>,
    /// Fit the plan into the reference instrument's measuring volume X,Y,Z (mm, a box from
    /// the origin along the instrument's axes; the paper's CMM: 900,1500,800): every planned
    /// probe position inside, checked with the nominal model.
    #[arg(long, value_parser = parse_volume_mm)]
    pub instrument_volume_mm: Option<[f64; 3]>,
    /// Where the arm's base stands in the volume, x,y,z mm, its axes along the instrument's
    /// (default: on the floor, centred across the shorter side, 1/8 of the longer side in).
    #[arg(long, value_parser = parse_position_mm, allow_hyphen_values = true, requires = "instrument_volume_mm")]
    pub base_in_volume_mm: Option<[f64; 3]>,
    /// Keep every probe-ball centre this far inside the volume's faces, mm.
    #[arg(long, default_value_t = armcal::calib::volume::DEFAULT_MARGIN_MM, value_parser = parse_margin_mm)]
    pub volume_margin_mm: f64,
}

impl PlanFlags {
    /// The library's options.
    pub fn options(&self) -> Result<PlanOptions, UsageError> {
        let volume = match self.instrument_volume_mm {
            None => None,
            Some(size) => {
                if self.free_joints_deg.is_some() {
                    return Err(UsageError(
                        "--free-joints-deg and --instrument-volume-mm do not go together: in a \
                         measuring volume the planner chooses the free joints"
                            .into(),
                    ));
                }
                Some(
                    armcal::calib::volume::InstrumentVolume::new(
                        size,
                        self.base_in_volume_mm,
                        self.volume_margin_mm,
                    )
                    .map_err(|e| UsageError(e.to_string()))?,
                )
            }
        };
        Ok(PlanOptions {
            repeats: self.repeats,
            sweep_points: self.sweep_points,
            sweep_margin_deg: self.sweep_margin_deg,
            free_joints_deg: self
                .free_joints_deg
                .unwrap_or(PlanOptions::default().free_joints_deg),
            volume,
        })
    }
}

/// Parse "X,Y,Z" as the edge lengths of a measuring volume, mm: each > 0 and within
/// [`MAX_LENGTH_MM`].
pub fn parse_volume_mm(s: &str) -> Result<[f64; 3], String> {
    let v = parse_vec3(s)?;
    for x in v {
        if x <= 0.0 {
            return Err(format!("a volume's size must be > 0 mm, got {x:?} mm"));
        }
        within("a size", x, MAX_LENGTH_MM, "mm")?;
    }
    Ok(v)
}

/// A margin, mm: >= 0 and within [`MAX_LENGTH_MM`].
pub fn parse_margin_mm(s: &str) -> Result<f64, String> {
    let v = parse_nonneg(s)?;
    within("a margin", v, MAX_LENGTH_MM, "mm")?;
    Ok(v)
}

/// `armcal plan`.
#[derive(Debug, Args)]
pub struct PlanArgs {
    /// Machine file (TOML).
    #[arg(long)]
    pub machine: PathBuf,
    /// Also write the procedure (Markdown) to this file.
    #[arg(long)]
    pub output: Option<PathBuf>,
    /// Also write the planned poses as CSV (experiment, posture, step, theta1_deg..thetaN_deg).
    #[arg(long)]
    pub poses: Option<PathBuf>,
    /// Plan options.
    #[command(flatten)]
    pub plan: PlanFlags,
    /// With a measuring volume: the noise the uncertainty report assumes, reference
    /// instrument per axis, mm (at most 10).
    #[arg(long, default_value_t = 0.005, value_parser = parse_instrument_noise_mm)]
    pub instrument_noise_mm: f64,
    /// With a measuring volume: the encoder noise the report assumes, arcsec (at most 3600).
    #[arg(long, default_value_t = 2.0, value_parser = parse_encoder_noise_arcsec)]
    pub encoder_noise_arcsec: f64,
    /// With a measuring volume: also simulate both plans this many times (virtual arm with
    /// the paper's reported errors, the noise above) and report the model method's observed
    /// spread (0: only the first-order prediction), at most 1000.
    #[arg(long, default_value_t = 0, value_parser = parse_seeds)]
    pub monte_carlo_seeds: usize,
    /// Output options.
    #[command(flatten)]
    pub out: OutputFlags,
}

/// `--monte-carlo-seeds`: 0 to [`MAX_REPEATS`].
pub fn parse_seeds(s: &str) -> Result<usize, String> {
    count(s, 0, MAX_REPEATS)
}

/// `armcal simulate`.
#[derive(Debug, Args)]
pub struct SimulateArgs {
    /// Nominal machine file: its joint ranges shape the plan.
    #[arg(long)]
    pub machine: PathBuf,
    /// The virtual arm's true geometry (a machine file with errors in it).
    #[arg(long)]
    pub truth: PathBuf,
    /// Random seed; the same seed gives the same file.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Encoder noise, one standard deviation, arcsec (at most 3600).
    #[arg(long, default_value_t = 0.0, value_parser = parse_encoder_noise_arcsec)]
    pub encoder_noise_arcsec: f64,
    /// Reference-instrument noise per axis, one standard deviation, mm (at most 10).
    #[arg(long, default_value_t = 0.0, value_parser = parse_instrument_noise_mm)]
    pub instrument_noise_mm: f64,
    /// Pose of the arm's base in the instrument's frame: tx_mm,ty_mm,tz_mm,rx_deg,ry_deg,rz_deg
    /// (default: the identity, or with a measuring volume the base's place in it).
    #[arg(long, value_parser = parse_pose, allow_hyphen_values = true)]
    pub instrument_pose: Option<Pose>,
    /// Output measurement file (CSV).
    #[arg(long)]
    pub output: PathBuf,
    /// Plan options.
    #[command(flatten)]
    pub plan: PlanFlags,
    /// Output options.
    #[command(flatten)]
    pub out: OutputFlags,
}

/// The estimator.
#[derive(Debug, Clone, Copy, ValueEnum, PartialEq, Eq)]
pub enum Method {
    /// The paper's formulas, Eq. (4)-(6) and plane-normal angles, as published.
    Paper,
    /// Exact model-based nonlinear least squares (errors + instrument pose).
    Model,
}

/// `armcal calibrate`.
#[derive(Debug, Args)]
pub struct CalibrateArgs {
    /// Nominal machine file (TOML).
    #[arg(long)]
    pub machine: PathBuf,
    /// Measurement file (CSV).
    #[arg(long)]
    pub data: PathBuf,
    /// Estimator.
    #[arg(long, value_enum, default_value_t = Method::Model)]
    pub method: Method,
    /// Write the result as JSON.
    #[arg(long)]
    pub output: Option<PathBuf>,
    /// Write the corrected machine file (dalpha_deg filled in).
    #[arg(long)]
    pub write_machine: Option<PathBuf>,
    /// A virtual arm's true machine: also print each estimate's error against it.
    #[arg(long)]
    pub truth: Option<PathBuf>,
    /// Model method: weight the points by this reference-instrument noise (per axis, mm)...
    #[arg(long, value_parser = parse_instrument_noise_mm)]
    pub instrument_noise_mm: Option<f64>,
    /// ... and this encoder noise (per joint, arcsec). Give either or both.
    #[arg(long, value_parser = parse_encoder_noise_arcsec)]
    pub encoder_noise_arcsec: Option<f64>,
    /// Output options.
    #[command(flatten)]
    pub out: OutputFlags,
}

/// `armcal simulate-sphere`.
#[derive(Debug, Args)]
pub struct SphereArgs {
    /// The virtual arm's true geometry (machine file).
    #[arg(long)]
    pub truth: PathBuf,
    /// Centre of the sphere in the arm's base frame: x_mm,y_mm,z_mm.
    #[arg(long, default_value = "1300,0,0", value_parser = parse_position_mm, allow_hyphen_values = true)]
    pub centre_mm: [f64; 3],
    /// Diameter of the artefact, mm.
    #[arg(long, default_value_t = armcal::calib::verify::PAPER_SPHERE_DIAMETER_MM, value_parser = parse_length_mm)]
    pub diameter_mm: f64,
    /// Number of probed points (the paper: 4), 4 to 10000.
    #[arg(long, default_value_t = 4, value_parser = parse_sphere_points)]
    pub points: usize,
    /// Encoder noise, arcsec (at most 3600).
    #[arg(long, default_value_t = 0.0, value_parser = parse_encoder_noise_arcsec)]
    pub encoder_noise_arcsec: f64,
    /// How much the arm's posture varies between points: every joint within +- this of a
    /// reference posture, deg (0 to 180).
    #[arg(long, default_value_t = 30.0, value_parser = parse_half_turn_deg)]
    pub posture_spread_deg: f64,
    /// Random seed (postures and noise).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Output joint-angle log (CSV: point, theta1_deg..thetaN_deg).
    #[arg(long)]
    pub output: PathBuf,
    /// Output options.
    #[command(flatten)]
    pub out: OutputFlags,
}

/// `armcal verify`.
#[derive(Debug, Args)]
pub struct VerifyArgs {
    /// Nominal machine file (TOML).
    #[arg(long)]
    pub machine: PathBuf,
    /// A calibration result (JSON from `armcal calibrate --output`); its errors are applied
    /// to the machine. It must have been made for this machine (the same `name`).
    #[arg(long)]
    pub calibration: Option<PathBuf>,
    /// Apply the calibration even though it was made for a machine of another name.
    #[arg(long)]
    pub force: bool,
    /// Joint-angle log of the probed points (CSV with theta1_deg..thetaN_deg).
    #[arg(long)]
    pub points: PathBuf,
    /// Certified diameter of the artefact, mm.
    #[arg(long = "diameter-mm", alias = "diameter", default_value_t = armcal::calib::verify::PAPER_SPHERE_DIAMETER_MM, value_parser = parse_length_mm)]
    pub diameter_mm: f64,
    /// The verification as one JSON object: `--json` (or `--json -`) prints it instead of
    /// the table, `--json PATH` writes it to PATH and prints the table.
    #[arg(long, value_name = "PATH", num_args = 0..=1, default_missing_value = "-")]
    pub json: Option<PathBuf>,
    /// Output options.
    #[command(flatten)]
    pub out: OutputFlags,
}

/// The identification data options (`armcal identify`, and every command that reads the
/// same data): loaded by `cmd::ident_input::load`.
#[derive(Debug, Args, Clone)]
pub struct IdentDataArgs {
    /// Identification data (CSV: kind,target,theta1_deg..thetaN_deg,x_mm,y_mm,z_mm, or a
    /// calibration measurement file); give --data once per file.
    #[arg(long, required_unless_present = "joint_log")]
    pub data: Vec<PathBuf>,
    /// A robot's joint log (headerless CSV, radians, one posture a line, joint 1 first, as
    /// numpy's savetxt writes it): every line a nest (KIND `nest`, the default) or sphere
    /// (`sphere`) row of TARGET, a target of the artefacts file; repeatable.
    #[arg(long = "joint-log", value_name = "[KIND:]TARGET=PATH", value_parser = parse_joint_log)]
    pub joint_log: Vec<JointLogArg>,
}

/// One `--joint-log [KIND:]TARGET=PATH`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct JointLogArg {
    /// `nest` (the default) or `sphere`.
    pub kind: JointLogKind,
    /// The target's name in the artefacts file.
    pub target: String,
    /// The joint log.
    pub path: PathBuf,
    /// The option's value as given (for messages).
    pub spec: String,
}

/// `[KIND:]TARGET=PATH`: split at the first `=` (a target has none; a path may), KIND a
/// prefix `nest:` or `sphere:` of the left part (so a target may hold a colon).
pub fn parse_joint_log(s: &str) -> Result<JointLogArg, String> {
    let form = "expected [KIND:]TARGET=PATH, e.g. front/hole_0=data/front/hole_0.csv or \
                sphere:s1=log.csv (KIND nest, the default, or sphere)";
    let (left, path) = s.split_once('=').ok_or_else(|| form.to_string())?;
    let (kind, target) = match left.split_once(':') {
        Some((k, t)) => match JointLogKind::from_word(k.trim()) {
            Some(kind) => (kind, t),
            None => (JointLogKind::Nest, left),
        },
        None => (JointLogKind::Nest, left),
    };
    let target = target.trim();
    if target.is_empty() {
        return Err(format!("no TARGET: {form}"));
    }
    if path.is_empty() {
        return Err(format!("no PATH: {form}"));
    }
    Ok(JointLogArg {
        kind,
        target: target.to_string(),
        path: PathBuf::from(path),
        spec: s.to_string(),
    })
}

/// `armcal identify`.
#[derive(Debug, Args)]
pub struct IdentifyArgs {
    /// Nominal machine file (TOML): the start, and the value of every parameter the data
    /// cannot see.
    #[arg(long)]
    pub machine: PathBuf,
    /// The data: --data files and --joint-log recordings.
    #[command(flatten)]
    pub input: IdentDataArgs,
    /// Artefacts file (TOML: [[nest]], [[sphere]], [[length]], [instrument]); positions
    /// given there are held known.
    #[arg(long)]
    pub artefacts: PathBuf,
    /// Which machine parameters may change: all; theta_offset, d, b, a, alpha (every link);
    /// probe; base; linkK; linkK.KIND; comma-separated.
    #[arg(long, default_value = "all")]
    pub params: String,
    /// Weight the rows by this instrument and probing noise (per axis, mm, at most 10)...
    #[arg(long, value_parser = parse_instrument_noise_mm)]
    pub instrument_noise_mm: Option<f64>,
    /// ... and this encoder noise (per joint, arcsec, at most 3600).
    #[arg(long, value_parser = parse_encoder_noise_arcsec)]
    pub encoder_noise_arcsec: Option<f64>,
    /// Monte Carlo trials (re-simulate the data with the noise model and identify again);
    /// needs a noise model. 0: none.
    #[arg(long, default_value_t = 0, value_parser = parse_trials)]
    pub monte_carlo: usize,
    /// Seed of the Monte Carlo and of the postures the uncertainties are evaluated at.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Down-weight rows beyond the screening threshold (Huber weights) instead of refusing
    /// the run.
    #[arg(long)]
    pub robust: bool,
    /// The prior: multiply every parameter's tolerance by this and keep it (the tolerances
    /// are link lengths 1 mm, zero offsets 0.5 deg, twists 0.2 deg, probe 2 mm, base 100 mm
    /// and 10 deg). Without it the scale is estimated from the data (evidence maximisation).
    #[arg(long, value_parser = parse_prior_scale)]
    pub prior_scale: Option<f64>,
    /// The prior tolerance of one parameter, NAME=TOL (mm for lengths, deg for angles), e.g.
    /// b_4=5 or dalpha_2=0.05; repeatable. Names as in the result (without the unit).
    #[arg(long = "prior", value_name = "NAME=TOL")]
    pub prior: Vec<String>,
    /// The result (JSON): parameters, uncertainties, covariance, residuals; what `report`
    /// and `validate` read.
    #[arg(long)]
    pub output: Option<PathBuf>,
    /// Also write the identified machine file (TOML).
    #[arg(long)]
    pub write_machine: Option<PathBuf>,
    /// Output options.
    #[command(flatten)]
    pub out: OutputFlags,
}

/// `armcal validate`.
#[derive(Debug, Args)]
pub struct ValidateArgs {
    /// The machine judged (TOML): an identified machine (`armcal identify --write-machine`).
    #[arg(long)]
    pub machine: PathBuf,
    /// The identification's result (JSON from `armcal identify --output`): its covariance and
    /// residuals give the predicted uncertainty. Without it only the figures and the data's
    /// own scatter are given.
    #[arg(long)]
    pub result: Option<PathBuf>,
    /// The held-out data: --data files and --joint-log recordings (nest and sphere rows).
    #[command(flatten)]
    pub input: IdentDataArgs,
    /// Artefacts file (TOML) naming the data's nests and spheres and the calibrated lengths
    /// between them.
    #[arg(long)]
    pub artefacts: PathBuf,
    /// Another machine (e.g. the nominal) judged on the same rows, side by side (without
    /// covariance).
    #[arg(long)]
    pub against: Option<PathBuf>,
    /// Also write every figure as JSON.
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Output options.
    #[command(flatten)]
    pub out: OutputFlags,
}

/// `armcal simulate-artefacts`.
#[derive(Debug, Args)]
pub struct SimulateArtefactsArgs {
    /// The virtual arm's true geometry (a machine file).
    #[arg(long)]
    pub truth: PathBuf,
    /// Artefacts file; every nest and sphere needs its true position_mm.
    #[arg(long)]
    pub artefacts: PathBuf,
    /// Postures per nest and points per sphere, 1 to 10000.
    #[arg(long, value_parser = parse_postures, required_unless_present = "poses", conflicts_with = "poses")]
    pub postures: Option<usize>,
    /// Simulate at exactly these postures instead (identification data rows, e.g. `armcal
    /// design --poses`): each nest and sphere row re-seated on the true arm by inverse
    /// kinematics from its posture.
    #[arg(long)]
    pub poses: Option<PathBuf>,
    /// Random seed; the same seed gives the same file.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Encoder noise, one standard deviation, arcsec (at most 3600).
    #[arg(long, default_value_t = 0.0, value_parser = parse_encoder_noise_arcsec)]
    pub encoder_noise_arcsec: f64,
    /// Seating, probing and instrument noise per axis, one standard deviation, mm (at most 10).
    #[arg(long = "instrument-noise-mm", alias = "probing-noise-mm", default_value_t = 0.0, value_parser = parse_instrument_noise_mm)]
    pub probing_noise_mm: f64,
    /// Reference-instrument points in random postures, 0 to 100000.
    #[arg(long, default_value_t = 0, value_parser = parse_reference_points)]
    pub reference_points: usize,
    /// Pose of the arm's reference frame in the instrument's frame:
    /// tx_mm,ty_mm,tz_mm,rx_deg,ry_deg,rz_deg.
    #[arg(long, default_value = "0,0,0,0,0,0", value_parser = parse_pose, allow_hyphen_values = true)]
    pub instrument_pose: Pose,
    /// Output identification data (CSV).
    #[arg(long)]
    pub output: PathBuf,
    /// Output options.
    #[command(flatten)]
    pub out: OutputFlags,
}

/// `armcal design --task`: `point` or `length:L_MM`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum DesignTask {
    /// A measured point.
    Point,
    /// A measured length, mm.
    Length(f64),
}

/// `point` or `length:L_MM` (L in mm, positive, at most the length limit).
pub fn parse_design_task(s: &str) -> Result<DesignTask, String> {
    let form = "expected `point` or `length:L_MM` (e.g. length:500)";
    match s.trim() {
        "point" => Ok(DesignTask::Point),
        t => match t.strip_prefix("length:") {
            Some(l) => Ok(DesignTask::Length(
                parse_length_mm(l.trim()).map_err(|e| format!("{e}; {form}"))?,
            )),
            None => Err(format!("`{}`: {form}", armcal_io::error::echo(s))),
        },
    }
}

/// `armcal design --candidates`: 4 to 50000 per target.
pub fn parse_candidates(s: &str) -> Result<usize, String> {
    count(s, 4, 50_000)
}

/// `armcal design --postures` and `--max-postures`: 1 to 5000.
pub fn parse_design_postures(s: &str) -> Result<usize, String> {
    count(s, 1, 5_000)
}

/// `armcal design --layouts`: 1 to 64 candidate placements.
pub fn parse_layouts(s: &str) -> Result<usize, String> {
    count(s, 1, 64)
}

/// `armcal design --block`: 1 to 1000 postures per block.
pub fn parse_block(s: &str) -> Result<usize, String> {
    count(s, 1, 1_000)
}

/// `armcal design`.
#[derive(Debug, Args)]
pub struct DesignArgs {
    /// The nominal machine file (TOML): its inverse kinematics reaches the targets, its
    /// Jacobian and [prior] give the information.
    #[arg(long)]
    pub machine: PathBuf,
    /// Artefacts file: nests, spheres (with the position_mm where each will stand, in the
    /// arm's frame) and calibrated lengths. Without positions a placement is proposed
    /// (written beside the procedure as `<stem>-artefacts.toml`).
    #[arg(long)]
    pub artefacts: PathBuf,
    /// Candidate placements scored when the artefacts give no positions.
    #[arg(long, default_value_t = 8, value_parser = parse_layouts)]
    pub layouts: usize,
    /// Postures per block of the procedure (the predicted uncertainty is given after each).
    #[arg(long, default_value_t = 10, value_parser = parse_block)]
    pub block: usize,
    /// Postures to choose (default 60 without --target-std-mm).
    #[arg(long, value_parser = parse_design_postures, conflicts_with = "target_std_mm")]
    pub postures: Option<usize>,
    /// Choose until the task's predicted standard uncertainty is this, mm ...
    #[arg(long, value_parser = parse_pos)]
    pub target_std_mm: Option<f64>,
    /// ... within this many postures (exit 1 if not reached).
    #[arg(long, default_value_t = 300, value_parser = parse_design_postures)]
    pub max_postures: usize,
    /// The task: `point` (a measured point over the working volume) or `length:L_MM` (a
    /// measured length of L mm).
    #[arg(long, default_value = "point", value_parser = parse_design_task)]
    pub task: DesignTask,
    /// Data already measured (identification CSV): the next postures that help most are
    /// proposed (sequential design); give --data once per file.
    #[arg(long)]
    pub data: Vec<PathBuf>,
    /// Candidate postures per target.
    #[arg(long, default_value_t = 2000, value_parser = parse_candidates)]
    pub candidates: usize,
    /// The noise the identification will weight by: seating and probing per axis, mm ...
    #[arg(long, default_value_t = 0.005, value_parser = parse_instrument_noise_mm)]
    pub instrument_noise_mm: f64,
    /// ... and the encoders, arcsec.
    #[arg(long, default_value_t = 2.0, value_parser = parse_encoder_noise_arcsec)]
    pub encoder_noise_arcsec: f64,
    /// The identification will hold the positions of the artefacts file known (default: it
    /// solves for them, the artefacts file for `identify` without positions).
    #[arg(long)]
    pub positions_known: bool,
    /// Seed of the candidates and of the random comparison.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// The procedure to write (Markdown); the curve goes beside it as `<stem>-curve.svg`,
    /// the figures for `armcal report --design` as `<stem>-design.json`.
    #[arg(long)]
    pub output: PathBuf,
    /// Also write the postures as identification data rows (`simulate-artefacts --poses`
    /// turns them into a virtual arm's data).
    #[arg(long)]
    pub poses: Option<PathBuf>,
    /// Output options.
    #[command(flatten)]
    pub out: OutputFlags,
}

/// A standard whose tests `armcal test` computes.
#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum SuiteArg {
    /// ISO 10360-12: P_Size, P_Form, L_Dia, E_Uni.
    #[value(name = "iso10360-12")]
    Iso10360_12,
    /// ASME B89.4.22: single-point articulation, effective diameter, volumetric.
    #[value(name = "b89.4.22")]
    B89_4_22,
}

impl SuiteArg {
    /// The library's suite.
    pub fn suite(self) -> armcal::standards::Suite {
        match self {
            SuiteArg::Iso10360_12 => armcal::standards::Suite::Iso10360_12,
            SuiteArg::B89_4_22 => armcal::standards::Suite::B89_4_22,
        }
    }
}

/// `armcal test`.
#[derive(Debug, Args)]
pub struct TestArgs {
    /// The standard.
    #[arg(value_enum)]
    pub suite: SuiteArg,
    /// The machine file (TOML) whose model computes the probe-ball centres.
    #[arg(long)]
    pub machine: PathBuf,
    /// The test log (CSV: test,position,articulation,target,theta1_deg..thetaN_deg).
    #[arg(long)]
    pub log: PathBuf,
    /// Artefacts file (TOML): the spheres' diameters and the calibrated lengths.
    #[arg(long)]
    pub artefacts: PathBuf,
    /// Limits per figure (TOML, mm: e.g. `p_form_mm = 0.02`); adds pass/fail.
    #[arg(long)]
    pub spec: Option<PathBuf>,
    /// Write the figures (JSON).
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Output options.
    #[command(flatten)]
    pub out: OutputFlags,
}

/// `armcal report`.
#[derive(Debug, Args)]
pub struct ReportArgs {
    /// The identification result (JSON from `armcal identify --output`).
    #[arg(long)]
    pub result: PathBuf,
    /// Figures of the standards' tests (JSON from `armcal test --json`); give it once per
    /// file, e.g. the nominal and the identified model.
    #[arg(long)]
    pub test: Vec<PathBuf>,
    /// Identification data (CSV with theta1_deg..thetaN_deg), for a histogram of each joint's
    /// coverage; give it once per file.
    #[arg(long)]
    pub data: Vec<PathBuf>,
    /// The design the data came from (`<stem>-design.json` of `armcal design`): its
    /// predicted uncertainty and its curve are shown.
    #[arg(long)]
    pub design: Option<PathBuf>,
    /// The report to write (HTML).
    #[arg(long)]
    pub output: PathBuf,
    /// Output options.
    #[command(flatten)]
    pub out: OutputFlags,
}

/// `armcal plan-test`.
#[derive(Debug, Args)]
pub struct PlanTestArgs {
    /// The standard.
    #[arg(value_enum)]
    pub suite: SuiteArg,
    /// The machine file (TOML): the nominal arm whose size sets the placements and whose
    /// inverse kinematics gives the postures.
    #[arg(long)]
    pub machine: PathBuf,
    /// Artefacts file: spheres, nests and calibrated lengths (positions given there are not
    /// used: the procedure places the artefacts).
    #[arg(long)]
    pub artefacts: PathBuf,
    /// The procedure to write (Markdown).
    #[arg(long)]
    pub output: PathBuf,
    /// Also write the postures (CSV in the test log's columns: the nominal machine's joint
    /// angles reaching every point; `armcal test` reads it).
    #[arg(long)]
    pub poses: Option<PathBuf>,
    /// Seed of the inverse kinematics' random starts (the postures).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Output options.
    #[command(flatten)]
    pub out: OutputFlags,
}

/// `armcal simulate-test`.
#[derive(Debug, Args)]
pub struct SimulateTestArgs {
    /// The standard.
    #[arg(value_enum)]
    pub suite: SuiteArg,
    /// The virtual arm's true geometry (a machine file).
    #[arg(long)]
    pub truth: PathBuf,
    /// Artefacts file: spheres, nests and calibrated lengths (positions are not needed: the
    /// simulator places the artefacts).
    #[arg(long)]
    pub artefacts: PathBuf,
    /// Random seed; the same seed gives the same file.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Place the artefacts by this machine's size (the nominal machine `armcal plan-test`
    /// was given), so the log follows that procedure's positions exactly; default: the
    /// truth's size.
    #[arg(long)]
    pub machine: Option<PathBuf>,
    /// Encoder noise, one standard deviation, arcsec (at most 3600).
    #[arg(long, default_value_t = 0.0, value_parser = parse_encoder_noise_arcsec)]
    pub encoder_noise_arcsec: f64,
    /// Seating and probing noise per axis, one standard deviation, mm (at most 10).
    #[arg(long = "instrument-noise-mm", alias = "probing-noise-mm", default_value_t = 0.0, value_parser = parse_instrument_noise_mm)]
    pub probing_noise_mm: f64,
    /// The test log to write (CSV).
    #[arg(long)]
    pub output: PathBuf,
    /// Output options.
    #[command(flatten)]
    pub out: OutputFlags,
}

/// A prior scale: a positive number from 1e-3 to 1e3.
fn parse_prior_scale(s: &str) -> Result<f64, String> {
    let v: f64 = s.trim().parse().map_err(|_| {
        format!(
            "`{}` is not a number",
            s.chars().take(40).collect::<String>()
        )
    })?;
    if !(v.is_finite() && (1e-3..=1e3).contains(&v)) {
        return Err("the prior scale must lie between 0.001 and 1000".into());
    }
    Ok(v)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn vectors_and_poses() {
        assert_eq!(parse_vec3("1, 2,-3").unwrap(), [1.0, 2.0, -3.0]);
        assert!(parse_vec3("1,2").is_err());
        assert!(parse_vec3("1,NaN,2").is_err());
        let p = parse_pose("1,2,3,0,0,90").unwrap();
        assert!((p.rotation_rad[2] - std::f64::consts::FRAC_PI_2).abs() < 1e-15);
        assert!(parse_pose("1,2,3").is_err());
        assert!(parse_nonneg("-1").is_err() && parse_pos("0").is_err());
        assert!(parse_pose("1e300,0,0,0,0,0").is_err());
        assert!(parse_pose("0,0,0,0,0,400").is_err());
    }

    #[test]
    fn joint_log_specs() {
        let j = parse_joint_log("front/hole_0=data/a=b.csv").unwrap();
        assert_eq!(
            (j.kind, j.target.as_str(), j.path.to_str()),
            (JointLogKind::Nest, "front/hole_0", Some("data/a=b.csv"))
        );
        let j = parse_joint_log("sphere:s1=log.csv").unwrap();
        assert_eq!((j.kind, j.target.as_str()), (JointLogKind::Sphere, "s1"));
        let j = parse_joint_log("nest:a:b=log.csv").unwrap();
        assert_eq!((j.kind, j.target.as_str()), (JointLogKind::Nest, "a:b"));
        // a colon that is no kind belongs to the target
        assert_eq!(parse_joint_log("a:b=l.csv").unwrap().target, "a:b");
        for bad in ["log.csv", "=log.csv", "hole_0=", "sphere:=x.csv"] {
            let e = parse_joint_log(bad).unwrap_err();
            assert!(e.contains("[KIND:]TARGET=PATH"), "{bad}: {e}");
        }
    }

    #[test]
    fn counts_and_noise_are_bounded() {
        assert_eq!(parse_repeats("5").unwrap(), 5);
        for bad in ["0", "1001", "18446744073709551615", "-1", "2e9", "x"] {
            let e = parse_repeats(bad).unwrap_err();
            assert!(e.contains("from 1 to 1000"), "{e}");
        }
        assert!(parse_sweep_points("2").is_err() && parse_sweep_points("1000").is_ok());
        assert!(parse_sphere_points("10001").is_err() && parse_sphere_points("4").is_ok());
        assert!(parse_instrument_noise_mm("1e300")
            .unwrap_err()
            .contains("limit of 10 mm"));
        assert!(parse_encoder_noise_arcsec("3601").is_err());
        assert!(parse_length_mm("1e6").is_err() && parse_length_mm("15.8754").is_ok());
        assert!(parse_postures("0").is_err() && parse_postures("10001").is_err());
        assert_eq!(parse_postures("10000").unwrap(), MAX_POSTURES);
        assert!(parse_reference_points("100001").is_err());
        assert_eq!(parse_reference_points("0").unwrap(), 0);
        assert!(parse_trials("-1").is_err() && parse_trials("1e3").is_err());
    }
}
