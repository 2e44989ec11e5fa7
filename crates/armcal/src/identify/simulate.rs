//! Virtual artefacts: a virtual arm whose true geometry is known seats its probe in each nest
//! and probes each sphere in operator-like postures, and optionally shows its probe to a
//! reference instrument. This is how every data kind is tried without hardware.
//!
//! Postures: for every row, inverse kinematics from a random start drawn uniformly over the
//! joint ranges (each limited to +-170 deg), as a person who holds the arm differently each
//! time; starts that do not converge within the ranges are drawn again. Noise: the encoders
//! report the true angles plus Gaussian noise; a seated or touching ball sits off its ideal
//! place by Gaussian probing noise (nest: in 3-D; sphere: along the normal); the instrument
//! reads the true centre plus Gaussian noise. The same seed gives the same data (ChaCha8).

use super::{Artefacts, IdentifyError, ObsKind, Observation, TargetKind};
use crate::calib::simulate::{transform_point, Noise};
use crate::calib::verify::probe_directions;
use crate::conventions::{deg_to_rad, Real};
use crate::kinematics::{solve_position, Chain, IkOptions};
use crate::machine::{Machine, Pose};
use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The most rows one simulation may produce.
pub const MAX_ROWS: usize = 1_000_000;

/// Options of the artefact simulator.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArtefactSimOptions {
    /// Postures per nest and points per sphere.
    pub postures: usize,
    /// Reference-instrument points in random postures (0: none).
    pub reference_points: usize,
    /// Pose of the arm's reference frame in the instrument's frame.
    pub instrument_pose: Pose,
    /// Encoder noise, arcsec (one standard deviation).
    pub encoder_noise_arcsec: Real,
    /// Probing (seating) and instrument noise per axis, mm.
    pub probing_noise_mm: Real,
    /// Seed.
    pub seed: u64,
}

impl Default for ArtefactSimOptions {
    fn default() -> Self {
        ArtefactSimOptions {
            postures: 30,
            reference_points: 0,
            instrument_pose: Pose::IDENTITY,
            encoder_noise_arcsec: 0.0,
            probing_noise_mm: 0.0,
            seed: 1,
        }
    }
}

/// Joint-range-limited random start (each joint within +-170 deg), as an operator holds
/// the arm: the one definition of an operator-like start (`simulate-artefacts`, the
/// placement's reach test).
pub(crate) fn random_start(m: &Machine, rng: &mut ChaCha8Rng) -> Vec<Real> {
    let lim = deg_to_rad(170.0);
    m.links()
        .iter()
        .map(|l| {
            let lo = l.min_rad.max(-lim);
            let hi = l.max_rad.min(lim);
            if hi > lo {
                rng.random_range(lo..=hi)
            } else {
                lo
            }
        })
        .collect()
}

/// Joints that put the true probe-ball centre at `target`, from random starts.
fn reach(
    m: &Machine,
    target: Vector3<Real>,
    rng: &mut ChaCha8Rng,
    what: &str,
) -> Result<Vec<Real>, IdentifyError> {
    let ik = IkOptions::default();
    let mut last = None;
    for _ in 0..200 {
        let start = random_start(m, rng);
        match solve_position(m, [target.x, target.y, target.z], &start, &ik) {
            Ok(s) => return Ok(s.joints_rad),
            Err(e) => last = Some(e),
        }
    }
    match last {
        Some(e) => Err(IdentifyError::BadData(format!(
            "{what} at [{:.1}, {:.1}, {:.1}] mm is out of the arm's reach ({e})",
            target.x, target.y, target.z
        ))),
        None => Err(IdentifyError::BadData(format!("{what} cannot be reached"))),
    }
}

/// Simulate identification data: `postures` rows per nest and per sphere, and
/// `reference_points` instrument rows. Every nest and sphere needs a `position_mm` (the truth).
pub fn simulate_artefacts(
    truth: &Machine,
    artefacts: &Artefacts,
    opts: &ArtefactSimOptions,
) -> Result<Vec<Observation>, IdentifyError> {
    let rows = opts
        .postures
        .checked_mul(artefacts.targets.len())
        .and_then(|r| r.checked_add(opts.reference_points))
        .filter(|r| *r <= MAX_ROWS)
        .ok_or_else(|| {
            IdentifyError::InvalidOption(format!("a simulation writes at most {MAX_ROWS} rows"))
        })?;
    if rows == 0 {
        return Err(IdentifyError::InvalidOption(
            "nothing to simulate: no targets and no reference points".into(),
        ));
    }
    let ok = |v: Real| v.is_finite() && v >= 0.0;
    if !ok(opts.encoder_noise_arcsec) || !ok(opts.probing_noise_mm) {
        return Err(IdentifyError::InvalidOption(
            "noise levels must be finite numbers >= 0".into(),
        ));
    }
    let mut rng = ChaCha8Rng::seed_from_u64(opts.seed);
    let mut noise = Noise::new(opts.seed ^ 0xA57E, opts.encoder_noise_arcsec, 0.0);
    let s = opts.probing_noise_mm;
    let mut out = Vec::with_capacity(rows);
    for (t, tg) in artefacts.targets.iter().enumerate() {
        let Some(c) = tg.position_mm.map(Vector3::from) else {
            return Err(IdentifyError::BadData(format!(
                "target `{}` needs a position_mm to be simulated (the true centre)",
                tg.name
            )));
        };
        match tg.kind {
            TargetKind::Nest => {
                for _ in 0..opts.postures {
                    let off = Vector3::new(noise.normal(s), noise.normal(s), noise.normal(s));
                    let q = reach(truth, c + off, &mut rng, &format!("nest `{}`", tg.name))?;
                    out.push(Observation {
                        kind: ObsKind::Nest { target: t },
                        joints_rad: noise.encoders(&q),
                    });
                }
            }
            TargetKind::Sphere { diameter_mm } => {
                let rho = 0.5 * (diameter_mm + truth.probe().ball_diameter_mm);
                let az0: Real = rng.random_range(0.0..std::f64::consts::TAU);
                for d in probe_directions(opts.postures.max(4))
                    .iter()
                    .take(opts.postures)
                {
                    let (ca, sa) = (az0.cos(), az0.sin());
                    let u = Vector3::new(ca * d[0] - sa * d[1], sa * d[0] + ca * d[1], d[2]);
                    let p = c + u * (rho + noise.normal(s));
                    let q = reach(truth, p, &mut rng, &format!("sphere `{}`", tg.name))?;
                    out.push(Observation {
                        kind: ObsKind::Sphere { target: t },
                        joints_rad: noise.encoders(&q),
                    });
                }
            }
        }
    }
    let chain = Chain::new(truth);
    for _ in 0..opts.reference_points {
        let q = random_start(truth, &mut rng);
        let p = transform_point(&opts.instrument_pose, chain.fk(&q));
        let point_mm = [
            p[0] + noise.normal(s),
            p[1] + noise.normal(s),
            p[2] + noise.normal(s),
        ];
        out.push(Observation {
            kind: ObsKind::Point { point_mm },
            joints_rad: noise.encoders(&q),
        });
    }
    Ok(out)
}

/// Simulate identification data at given postures (a design's, `armcal design --poses`):
/// each nest row is seated in the true nest by inverse kinematics on `truth` started from
/// the row's posture (a design's postures reach the nominal nest with the nominal machine;
/// the true arm needs a slightly different posture to seat the ball, and the operator holds
/// it the way the procedure says), each sphere row touches the true sphere in the direction
/// the posture points to from its centre, and a point row is the truth's centre at the
/// posture read by the instrument. Noise as in [`simulate_artefacts`]; `opts.postures` and
/// `opts.reference_points` are not used. When the solution from the row's posture does not
/// converge, random starts are tried (as [`simulate_artefacts`] does).
pub fn simulate_at_postures(
    truth: &Machine,
    artefacts: &Artefacts,
    postures: &[Observation],
    opts: &ArtefactSimOptions,
) -> Result<Vec<Observation>, IdentifyError> {
    if postures.is_empty() || postures.len() > MAX_ROWS {
        return Err(IdentifyError::InvalidOption(format!(
            "a simulation at given postures needs 1 to {MAX_ROWS} of them"
        )));
    }
    let ok = |v: Real| v.is_finite() && v >= 0.0;
    if !ok(opts.encoder_noise_arcsec) || !ok(opts.probing_noise_mm) {
        return Err(IdentifyError::InvalidOption(
            "noise levels must be finite numbers >= 0".into(),
        ));
    }
    let mut rng = ChaCha8Rng::seed_from_u64(opts.seed);
    let mut noise = Noise::new(opts.seed ^ 0xA57E, opts.encoder_noise_arcsec, 0.0);
    let s = opts.probing_noise_mm;
    let chain = Chain::new(truth);
    let ik = IkOptions::default();
    let mut out = Vec::with_capacity(postures.len());
    for (i, o) in postures.iter().enumerate() {
        super::check_row(i, o, truth.dof(), artefacts)?;
        let centre = |t: usize| {
            let tg = &artefacts.targets[t];
            tg.position_mm.map(Vector3::from).ok_or_else(|| {
                IdentifyError::BadData(format!(
                    "target `{}` needs a position_mm to be simulated (the true centre)",
                    tg.name
                ))
            })
        };
        let target_point = match o.kind {
            ObsKind::Point { .. } => None,
            ObsKind::Nest { target } => {
                let off = Vector3::new(noise.normal(s), noise.normal(s), noise.normal(s));
                Some((target, centre(target)? + off))
            }
            ObsKind::Sphere { target } => {
                let c = centre(target)?;
                let TargetKind::Sphere { diameter_mm } = artefacts.targets[target].kind else {
                    return Err(IdentifyError::BadData(format!(
                        "row {}: not a sphere",
                        i + 1
                    )));
                };
                let rho = 0.5 * (diameter_mm + truth.probe().ball_diameter_mm);
                let d = Vector3::from(chain.fk(&o.joints_rad)) - c;
                let u = if d.norm() > 0.0 {
                    d.normalize()
                } else {
                    Vector3::z()
                };
                Some((target, c + u * (rho + noise.normal(s))))
            }
        };
        let row = match target_point {
            None => {
                let p = transform_point(&opts.instrument_pose, chain.fk(&o.joints_rad));
                Observation {
                    kind: ObsKind::Point {
                        point_mm: [
                            p[0] + noise.normal(s),
                            p[1] + noise.normal(s),
                            p[2] + noise.normal(s),
                        ],
                    },
                    joints_rad: noise.encoders(&o.joints_rad),
                }
            }
            Some((t, p)) => {
                let q = match solve_position(truth, [p.x, p.y, p.z], &o.joints_rad, &ik) {
                    Ok(sol) => sol.joints_rad,
                    Err(_) => reach(
                        truth,
                        p,
                        &mut rng,
                        &format!("target `{}`", artefacts.targets[t].name),
                    )?,
                };
                Observation {
                    kind: o.kind.clone(),
                    joints_rad: noise.encoders(&q),
                }
            }
        };
        out.push(row);
    }
    Ok(out)
}
