//! The limits armcal puts on what it reads and on the options it takes, in one place, each
//! with its reason. A value beyond a limit is refused with a message naming the file, line
//! and column (or the option) and exit code 2; the README's "Safety rules" lists them.
//!
//! The limits of a calibration's result (how large a perpendicularity error or a residual
//! can plausibly be) are the library's: [`armcal::conventions::limits`].

use armcal::conventions::Real;

/// Largest magnitude of a length in a machine file (link lengths and offsets, the base
/// translation, the probe tip and ball), mm: 100 m. The largest arm CMMs reach 4.5 m; a
/// length of 1e308 mm makes forward kinematics overflow to NaN.
pub const MAX_LENGTH_MM: Real = 1e5;

/// Largest magnitude of an angle in a machine file (offsets, twists, joint ranges, base
/// rotation), deg: one full turn either way, as for the encoder readings.
pub const MAX_MACHINE_ANGLE_DEG: Real = 360.0;

/// Largest magnitude of a measured coordinate in a point or measurement file, mm: 1 km. An
/// arm CMM measures within a few metres of its base and a laser tracker within 100 m; points
/// near 1e160 mm overflow the fits' sums of squares.
pub const MAX_COORDINATE_MM: Real = 1e6;

/// Readings this far outside a joint's `[min_deg, max_deg]` are still accepted, deg (36
/// arcsec): encoder noise where the procedure puts a joint exactly at its limit (the 180 deg
/// turns of sections 3.1, 3.3, 3.5 end at the +-180 deg limit of a full-turn joint).
pub const JOINT_RANGE_TOLERANCE_DEG: Real = 0.01;

/// Largest magnitude of a joint angle read from a file, deg: one full turn either way. An
/// angle beyond its joint's declared range but within this is accepted with a warning (a
/// URDF's limits are not always the robot's: a Kinova Gen3 lite's joint 6 is recorded at
/// +-155 deg against +-119.75 deg declared); beyond it the value is not an encoder reading.
pub const MAX_JOINT_ANGLE_DEG: Real = 360.0;

/// Most data rows of a CSV file, and most points of a NIST `.ds` file: one million (a
/// calibration has about a hundred points, a sphere log tens; larger batches of poses are
/// split into several files). Bounds the memory a file can make armcal allocate.
pub const MAX_ROWS: usize = 1_000_000;

/// Most repeated readings of a fixed posture (`--repeats`): an operator records each one by
/// hand; the paper reads once, the default is 5.
pub const MAX_REPEATS: usize = 1000;

/// Most points per sweep (`--sweep-points`), for the same reason; the default is 15.
pub const MAX_SWEEP_POINTS: usize = 1000;

/// Most points on the standard sphere (`simulate-sphere --points`); the paper uses 4, and
/// each point is an inverse-kinematics solve.
pub const MAX_SPHERE_POINTS: usize = 10_000;

/// Most postures per nest and points per sphere of `simulate-artefacts --postures`: a person
/// seats a nest 20 to 30 times; each posture is an inverse-kinematics solve.
pub const MAX_POSTURES: usize = 10_000;

/// Most reference-instrument points of `simulate-artefacts --reference-points` (a laser
/// tracker logs thousands; each point is one forward-kinematics evaluation and one row).
pub const MAX_REFERENCE_POINTS: usize = 100_000;

/// Largest reference-instrument noise an option accepts, mm per axis: 10 mm. A calibration
/// of arcsecond errors with a worse instrument means nothing, and a huge noise turns the
/// simulated points into infinities.
pub const MAX_INSTRUMENT_NOISE_MM: Real = 10.0;

/// Largest encoder noise an option accepts, arcsec (1 deg); real encoders are good to a few
/// arcsec.
pub const MAX_ENCODER_NOISE_ARCSEC: Real = 3600.0;

/// The rule of a reference-instrument noise, mm per axis, one standard deviation, for every
/// interface (the CLI's `--instrument-noise-mm`, the Python package's
/// `instrument_noise_mm`): a finite number from 0 to [`MAX_INSTRUMENT_NOISE_MM`]. The error
/// is the message (without the option's name).
///
/// ```
/// use armcal_io::limits::check_instrument_noise_mm;
/// assert_eq!(check_instrument_noise_mm(0.005), Ok(0.005));
/// assert_eq!(check_instrument_noise_mm(11.0).unwrap_err(), "11 mm is beyond the limit of 10 mm");
/// assert!(check_instrument_noise_mm(-1.0).is_err());
/// ```
pub fn check_instrument_noise_mm(v: Real) -> Result<Real, String> {
    nonneg_at_most(v, MAX_INSTRUMENT_NOISE_MM, "mm")
}

/// The rule of an encoder noise, arcsec per joint, one standard deviation, for every
/// interface: a finite number from 0 to [`MAX_ENCODER_NOISE_ARCSEC`].
///
/// ```
/// use armcal_io::limits::check_encoder_noise_arcsec;
/// assert_eq!(check_encoder_noise_arcsec(2.0), Ok(2.0));
/// assert_eq!(
///     check_encoder_noise_arcsec(4000.0).unwrap_err(),
///     "4000 arcsec is beyond the limit of 3600 arcsec"
/// );
/// ```
pub fn check_encoder_noise_arcsec(v: Real) -> Result<Real, String> {
    nonneg_at_most(v, MAX_ENCODER_NOISE_ARCSEC, "arcsec")
}

/// A finite number in `0..=max` (`unit` for the message).
fn nonneg_at_most(v: Real, max: Real, unit: &str) -> Result<Real, String> {
    if !(v.is_finite() && v >= 0.0) {
        return Err(format!(
            "{} {unit} is not a finite number >= 0",
            crate::error::echo_num(v)
        ));
    }
    if v > max {
        return Err(format!(
            "{} {unit} is beyond the limit of {max} {unit}",
            crate::error::echo_num(v)
        ));
    }
    Ok(v)
}

/// Longest value from a file that a message repeats, in characters; longer ones are cut and
/// end in an ellipsis (a 1 MB field must not fill the terminal).
pub const MAX_ECHO_CHARS: usize = 40;
