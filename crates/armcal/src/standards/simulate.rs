//! Test logs from a virtual arm: the prescribed placements of each test reached by inverse
//! kinematics in operator-like postures.
//!
//! The placements are [`super::layout`]'s (the one generator `armcal plan-test` prints
//! too): this module only reaches them.
//!
//! Postures: inverse kinematics from a random start drawn over the joint ranges (each limited
//! to +-170 deg), as `identify::simulate` does, kept only when every joint is at least
//! [`END_STOP_CLEARANCE_DEG`] from its end stops; noise: encoders plus Gaussian noise, a seated
//! ball off by 3-D Gaussian probing noise, a touching ball along the surface normal. The same
//! seed gives the same rows (ChaCha8).

use super::layout::{layout, Contact, Layout};
use super::{StandardsError, Suite, TestKind, TestRow};
use crate::calib::simulate::Noise;
use crate::conventions::{deg_to_rad, Real};
use crate::identify::Artefacts;
use crate::kinematics::{solve_position, IkOptions};
use crate::machine::Machine;
use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Options of the test simulator.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TestSimOptions {
    /// Encoder noise, arcsec (one standard deviation).
    pub encoder_noise_arcsec: Real,
    /// Probing (seating) noise, mm (one standard deviation per axis).
    pub probing_noise_mm: Real,
    /// Seed.
    pub seed: u64,
}

impl Default for TestSimOptions {
    fn default() -> Self {
        TestSimOptions {
            encoder_noise_arcsec: 0.0,
            probing_noise_mm: 0.0,
            seed: 1,
        }
    }
}

pub use super::layout::reach_and_shoulder;

/// Every posture the simulator and the procedure use keeps each joint at least this far from
/// its end stops, deg: an arm at a hard stop loses a degree of freedom and measures badly
/// (FARO's manuals warn of it), and an operator keeps clear of the stops.
pub const END_STOP_CLEARANCE_DEG: Real = 2.0;

/// Whether every joint of `q` is at least [`END_STOP_CLEARANCE_DEG`] inside its range (a
/// joint whose range is a full turn or more has no stop).
pub fn clear_of_end_stops(m: &Machine, q: &[Real]) -> bool {
    let c = deg_to_rad(END_STOP_CLEARANCE_DEG);
    m.links().iter().zip(q).all(|(l, v)| {
        l.max_rad - l.min_rad >= std::f64::consts::TAU - 1e-9
            || (*v >= l.min_rad + c && *v <= l.max_rad - c)
    })
}

struct Sim<'a> {
    m: &'a Machine,
    rng: ChaCha8Rng,
    noise: Noise,
    probing_mm: Real,
    /// Turn each touched pattern about the vertical by a random angle.
    turn: bool,
    out: Vec<TestRow>,
}

impl Sim<'_> {
    fn random_start(&mut self) -> Vec<Real> {
        let lim = deg_to_rad(170.0);
        let m = self.m;
        m.links()
            .iter()
            .map(|l| {
                let lo = l.min_rad.max(-lim);
                let hi = l.max_rad.min(lim);
                if hi > lo {
                    self.rng.random_range(lo..=hi)
                } else {
                    lo
                }
            })
            .collect()
    }

    /// True joints putting the ball centre at `p`: from `start` if given, else (and if that
    /// fails) from random starts.
    fn reach(
        &mut self,
        p: Vector3<Real>,
        start: Option<&[Real]>,
    ) -> Result<Vec<Real>, StandardsError> {
        let ik = IkOptions::default();
        if let Some(s) = start {
            if let Ok(sol) = solve_position(self.m, [p.x, p.y, p.z], s, &ik) {
                if clear_of_end_stops(self.m, &sol.joints_rad) {
                    return Ok(sol.joints_rad);
                }
            }
        }
        for _ in 0..400 {
            let s = self.random_start();
            if let Ok(sol) = solve_position(self.m, [p.x, p.y, p.z], &s, &ik) {
                if clear_of_end_stops(self.m, &sol.joints_rad) {
                    return Ok(sol.joints_rad);
                }
            }
        }
        Err(StandardsError::Unreachable(format!(
            "[{:.1}, {:.1}, {:.1}] mm is out of the virtual arm's reach (or reachable only \
             within {END_STOP_CLEARANCE_DEG} deg of a joint's end stop)",
            p.x, p.y, p.z
        )))
    }

    fn push(
        &mut self,
        test: TestKind,
        position: u32,
        articulation: u32,
        target: usize,
        q: &[Real],
    ) {
        let joints_rad = self.noise.encoders(q);
        self.out.push(TestRow {
            test,
            position,
            articulation,
            target,
            joints_rad,
        });
    }

    /// Seat the ball in a nest at `c` in a fresh posture.
    fn seat(
        &mut self,
        test: TestKind,
        pos: u32,
        art: u32,
        target: usize,
        c: Vector3<Real>,
    ) -> Result<(), StandardsError> {
        let s = self.probing_mm;
        let off = Vector3::new(
            self.noise.normal(s),
            self.noise.normal(s),
            self.noise.normal(s),
        );
        let q = self.reach(c + off, None)?;
        self.push(test, pos, art, target, &q);
        Ok(())
    }

    /// Touch a sphere of ball-centre radius `rho` about `c` along the directions `dirs`; with
    /// `follow` each point starts from the previous posture (one articulation).
    #[allow(clippy::too_many_arguments)]
    fn touch(
        &mut self,
        test: TestKind,
        pos: u32,
        art: u32,
        target: usize,
        c: Vector3<Real>,
        rho: Real,
        dirs: &[[Real; 3]],
        follow: bool,
    ) -> Result<(), StandardsError> {
        let az0: Real = if self.turn {
            self.rng.random_range(0.0..std::f64::consts::TAU)
        } else {
            0.0
        };
        let (ca, sa) = (az0.cos(), az0.sin());
        let mut prev: Option<Vec<Real>> = None;
        for d in dirs {
            let u = Vector3::new(ca * d[0] - sa * d[1], sa * d[0] + ca * d[1], d[2]);
            let e = self.noise.normal(self.probing_mm);
            let q = self.reach(
                c + u * (rho + e),
                if follow { prev.as_deref() } else { None },
            )?;
            self.push(test, pos, art, target, &q);
            prev = Some(q);
        }
        Ok(())
    }
}

/// Simulate the logs of every test of `suite` with the true arm `truth`, the artefacts placed
/// by [`layout`] for `truth`'s size. Needs a sphere for `p_size`, `l_dia`,
/// `effective_diameter`, a nest for `spat`, a length for `e_uni` and `volumetric`; tests whose
/// artefact is missing are left out (an error if none is left).
///
/// # Errors
/// [`StandardsError::InvalidOption`] (negative or non-finite noise, nothing to simulate),
/// [`StandardsError::Unreachable`] (a placement out of reach).
pub fn simulate_suite(
    truth: &Machine,
    artefacts: &Artefacts,
    suite: Suite,
    opts: &TestSimOptions,
) -> Result<Vec<TestRow>, StandardsError> {
    simulate_layout(truth, &layout(truth, artefacts, suite)?, opts)
}

/// Simulate the rows of a given [`Layout`] (e.g. the one `armcal plan-test` printed for the
/// nominal machine) with the true arm `truth`: every placement reached by inverse kinematics,
/// in the layout's order.
///
/// # Errors
/// As [`simulate_suite`].
pub fn simulate_layout(
    truth: &Machine,
    lay: &Layout,
    opts: &TestSimOptions,
) -> Result<Vec<TestRow>, StandardsError> {
    let ok = |v: Real| v.is_finite() && v >= 0.0;
    if !ok(opts.encoder_noise_arcsec) || !ok(opts.probing_noise_mm) {
        return Err(StandardsError::InvalidOption(
            "noise levels must be finite numbers >= 0".into(),
        ));
    }
    let mut sim = Sim {
        m: truth,
        rng: ChaCha8Rng::seed_from_u64(opts.seed),
        noise: Noise::new(opts.seed ^ 0x5747, opts.encoder_noise_arcsec, 0.0),
        probing_mm: opts.probing_noise_mm,
        turn: true,
        out: Vec::new(),
    };
    sim.run(lay)?;
    Ok(sim.out)
}

/// The postures of the operator's procedure (`armcal plan-test`): every point of the layout
/// reached by inverse kinematics on `m` (the nominal machine), noise-free, with the touched
/// patterns not turned, so each row's ball centre is exactly the point the procedure lists.
/// Rows in the layout's order; `seed` draws the random starts of the inverse kinematics.
///
/// # Errors
/// [`StandardsError::Unreachable`] (a point out of reach).
pub fn procedure_postures(
    m: &Machine,
    lay: &Layout,
    seed: u64,
) -> Result<Vec<TestRow>, StandardsError> {
    let mut sim = Sim {
        m,
        rng: ChaCha8Rng::seed_from_u64(seed),
        noise: Noise::new(seed ^ 0x5747, 0.0, 0.0),
        probing_mm: 0.0,
        turn: false,
        out: Vec::new(),
    };
    sim.run(lay)?;
    Ok(sim.out)
}

impl Sim<'_> {
    /// Reach every placement of the layout, in its order.
    fn run(&mut self, lay: &Layout) -> Result<(), StandardsError> {
        for p in &lay.placements {
            let at = Vector3::from(p.centre_mm);
            match &p.contact {
                Contact::Seat { postures } => {
                    for _ in 0..*postures {
                        self.seat(p.test, p.position, p.articulation, p.target, at)?;
                    }
                }
                Contact::Touch {
                    radius_mm,
                    directions,
                    follow,
                } => self.touch(
                    p.test,
                    p.position,
                    p.articulation,
                    p.target,
                    at,
                    *radius_mm,
                    directions,
                    *follow,
                )?,
            }
        }
        if self.out.is_empty() {
            return Err(StandardsError::InvalidOption(format!(
                "nothing to simulate for {}: the layout has no placements",
                lay.suite.code()
            )));
        }
        Ok(())
    }
}
