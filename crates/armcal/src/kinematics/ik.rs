//! Position-only inverse kinematics by damped least squares.
//!
//! The arm has six or seven joints and a point has three coordinates, so a target point has a
//! three- or four-dimensional family of solutions; the solver returns the one it reaches from the given
//! start (the simulator uses this to probe a sphere in varied postures). Each step solves
//! `(J J^T + lambda^2 I) y = e`, `dtheta = J^T y` (Wampler's damped least squares), limits the
//! step, and clamps every joint into its range.

use super::jacobian::ParamColumns;
use super::{LinkParam, Param};
use crate::conventions::{Real, MAX_JOINTS};
use crate::machine::Machine;
use nalgebra::{Matrix3, Vector3};
use thiserror::Error;

/// Why inverse kinematics failed.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum IkError {
    /// The iteration limit was reached before the tip came within tolerance of the target.
    #[error(
        "inverse kinematics did not converge: {residual_mm:.3e} mm from the target after \
         {iterations} iterations (tolerance {tolerance_mm:.1e} mm)"
    )]
    NotConverged {
        /// Iterations done.
        iterations: usize,
        /// Remaining distance, mm.
        residual_mm: Real,
        /// The tolerance asked for, mm.
        tolerance_mm: Real,
    },
    /// A target coordinate or start angle is not finite.
    #[error("inverse kinematics input is not finite")]
    NonFinite,
    /// The start vector does not have one angle per joint.
    #[error("inverse kinematics: {got} start angles for a {dof}-joint machine")]
    WrongLength {
        /// Angles given.
        got: usize,
        /// Joints of the machine.
        dof: usize,
    },
}

/// Options of the solver.
#[derive(Debug, Clone, Copy)]
pub struct IkOptions {
    /// Stop when the tip is this close to the target, mm.
    pub tolerance_mm: Real,
    /// Iteration limit.
    pub max_iterations: usize,
    /// Damping, mm (the `lambda` of damped least squares).
    pub damping_mm: Real,
    /// Largest change of any joint in one step, rad.
    pub max_step_rad: Real,
    /// Give up when this many iterations in a row have not brought the tip 1 % closer than
    /// the closest it has been (an unreachable target: out of reach, or behind a joint
    /// limit); `None` runs to `max_iterations`.
    pub give_up_after: Option<usize>,
}

impl Default for IkOptions {
    fn default() -> Self {
        IkOptions {
            tolerance_mm: 1e-9,
            max_iterations: 500,
            damping_mm: 1.0,
            max_step_rad: 0.2,
            give_up_after: None,
        }
    }
}

/// A converged solution.
#[derive(Debug, Clone, PartialEq)]
pub struct IkSolution {
    /// Joint angles, rad, inside the machine's ranges.
    pub joints_rad: Vec<Real>,
    /// Distance of the tip from the target, mm.
    pub residual_mm: Real,
    /// Iterations used.
    pub iterations: usize,
}

/// Move the probe-ball centre to `target_mm` starting from `start_rad`.
///
/// ```
/// use armcal::kinematics::{solve_position, IkOptions, Chain};
/// # use armcal::machine::{Link, Machine, Pose, Probe};
/// # let mut links = [Link::from_deg(0.0, 0.0, 300.0, 0.0, -90.0, 0.0, -180.0, 180.0); 6];
/// # let m = Machine::new("demo", Pose::IDENTITY, links,
/// #     Probe { tip_mm: [0.0, 0.0, 100.0], ball_diameter_mm: 6.0 })?;
/// let start = [0.1, 0.2, 0.3, 0.4, 0.5, 0.6];
/// let target = Chain::new(&m).fk(&[0.2, 0.1, 0.4, 0.3, 0.6, 0.5]);
/// let s = solve_position(&m, target, &start, &IkOptions::default())?;
/// assert!(s.residual_mm < 1e-9);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub fn solve_position(
    machine: &Machine,
    target_mm: [Real; 3],
    start_rad: &[Real],
    opts: &IkOptions,
) -> Result<IkSolution, IkError> {
    if start_rad.len() != machine.dof() {
        return Err(IkError::WrongLength {
            got: start_rad.len(),
            dof: machine.dof(),
        });
    }
    if target_mm
        .iter()
        .chain(start_rad.iter())
        .any(|v| !v.is_finite())
    {
        return Err(IkError::NonFinite);
    }
    // the joint Jacobian's columns are the zero offsets' parameter columns, Z_k x (P - o_k):
    // the one-pass kernel gives them with the tip (the bits of `Chain::joint_jacobian`)
    let dof = machine.dof();
    let joints: Vec<Param> = (0..dof)
        .map(|k| Param::Link(k, LinkParam::ThetaOffset))
        .collect();
    let kernel = ParamColumns::new(machine, &joints);
    let mut j = vec![Vector3::zeros(); dof];
    let links = machine.links();
    let target = Vector3::from(target_mm);
    let mut q = start_rad.to_vec();
    for (qi, l) in q.iter_mut().zip(links) {
        *qi = qi.clamp(l.min_rad, l.max_rad);
    }
    let mut residual = Real::INFINITY;
    let (mut closest, mut closest_at) = (Real::INFINITY, 0);
    for it in 0..opts.max_iterations {
        let p = kernel.eval(&q, &mut j);
        let e = target - p;
        residual = e.norm();
        if residual <= opts.tolerance_mm {
            return Ok(IkSolution {
                joints_rad: q.clone(),
                residual_mm: residual,
                iterations: it,
            });
        }
        if residual < 0.99 * closest {
            (closest, closest_at) = (residual, it);
        } else if opts.give_up_after.is_some_and(|k| it - closest_at >= k) {
            return Err(IkError::NotConverged {
                iterations: it,
                residual_mm: residual,
                tolerance_mm: opts.tolerance_mm,
            });
        }
        // damping fades as the target is approached so the last steps are Gauss-Newton
        let lambda = opts.damping_mm.min(residual);
        let mut a: Matrix3<Real> = Matrix3::identity() * (lambda * lambda);
        for c in &j {
            a += c * c.transpose();
        }
        let Some(y) = a.cholesky().map(|c| c.solve(&e)) else {
            break;
        };
        let mut dq = [0.0; MAX_JOINTS];
        for (d, c) in dq.iter_mut().zip(&j) {
            *d = c.dot(&y);
        }
        let m = dq.iter().fold(0.0, |m: Real, d| m.max(d.abs()));
        if m > opts.max_step_rad {
            for d in dq.iter_mut() {
                *d *= opts.max_step_rad / m;
            }
        }
        for (i, l) in links.iter().enumerate() {
            q[i] = (q[i] + dq[i]).clamp(l.min_rad, l.max_rad);
        }
    }
    Err(IkError::NotConverged {
        iterations: opts.max_iterations,
        residual_mm: residual,
        tolerance_mm: opts.tolerance_mm,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kinematics::Chain;
    use crate::test_machines::romer_like;

    /// The columns the solver steps on are the joint Jacobian's, bit for bit, with its tip.
    #[test]
    fn kernel_columns_are_the_joint_jacobian() {
        let m = romer_like();
        let c = Chain::new(&m);
        let joints: Vec<Param> = (0..m.dof())
            .map(|k| Param::Link(k, LinkParam::ThetaOffset))
            .collect();
        let kernel = ParamColumns::new(&m, &joints);
        let mut cols = vec![Vector3::zeros(); m.dof()];
        for q in [
            [0.5, 0.9, -0.6, 0.7, 1.2, -0.5],
            [-2.0, 0.1, 1.6, -3.0, 0.0, 2.9],
        ] {
            let p = kernel.eval(&q, &mut cols);
            let (tip, j) = c.joint_jacobian(&q);
            assert_eq!(p.map(Real::to_bits), tip.map(Real::to_bits));
            for (k, col) in cols.iter().enumerate() {
                assert_eq!(
                    col.map(Real::to_bits),
                    j.column(k).into_owned().map(Real::to_bits),
                    "joint {k}"
                );
            }
        }
    }

    #[test]
    fn reaches_reachable_targets_within_ranges() {
        let m = romer_like();
        let c = Chain::new(&m);
        let truth = [0.5, 0.9, -0.6, 0.7, 1.2, -0.5];
        let target = c.fk(&truth);
        let s = solve_position(
            &m,
            target,
            &[0.3, 1.2, -0.2, 0.4, 0.8, 0.0],
            &IkOptions::default(),
        )
        .unwrap();
        let p = Vector3::from(c.fk(&s.joints_rad));
        assert!((p - Vector3::from(target)).norm() < 1e-9);
        assert!(m.check_range(&s.joints_rad).is_ok());
    }

    #[test]
    fn unreachable_target_is_a_typed_error() {
        let m = romer_like();
        // 10 m away: farther than the arm's length
        let r = solve_position(&m, [1e4, 0.0, 0.0], &[0.0; 6], &IkOptions::default());
        match r {
            Err(IkError::NotConverged { residual_mm, .. }) => assert!(residual_mm > 1e3),
            other => panic!("expected NotConverged, got {other:?}"),
        }
        let r = solve_position(&m, [Real::NAN, 0.0, 0.0], &[0.0; 6], &IkOptions::default());
        assert_eq!(r, Err(IkError::NonFinite));
    }

    /// An unreachable target is given up once the tip stops closing in (10 iterations
    /// without coming 1 % closer), well before the iteration limit, with the same error; a
    /// reachable one is reached as without the option, in the same iterations.
    #[test]
    fn gives_up_on_an_unreachable_target_when_asked() {
        let m = romer_like();
        let opts = IkOptions {
            give_up_after: Some(10),
            ..IkOptions::default()
        };
        match solve_position(&m, [1e4, 0.0, 0.0], &[0.0; 6], &opts) {
            Err(IkError::NotConverged {
                iterations,
                residual_mm,
                ..
            }) => {
                assert!(iterations < 100, "{iterations}");
                assert!(residual_mm > 1e3, "{residual_mm}");
            }
            other => panic!("expected NotConverged, got {other:?}"),
        }
        let c = Chain::new(&m);
        let target = c.fk(&[0.5, 0.9, -0.6, 0.7, 1.2, -0.5]);
        let start = [0.3, 1.2, -0.2, 0.4, 0.8, 0.0];
        let with = solve_position(&m, target, &start, &opts).unwrap();
        let without = solve_position(&m, target, &start, &IkOptions::default()).unwrap();
        assert_eq!(with, without);
    }
}
