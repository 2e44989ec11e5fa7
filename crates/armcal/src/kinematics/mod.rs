//! Kinematics of the arm: forward kinematics, Jacobians, position-only inverse kinematics.
//!
//! Nothing here touches files; machines come in as [`crate::machine::Machine`] values.

mod fk;
mod ik;
mod jacobian;
mod lanes;
pub mod urdf_chain;
pub mod urdf_export;

pub use fk::{Chain, Frames};
pub use ik::{solve_position, IkError, IkOptions, IkSolution};
pub use jacobian::{
    param_column, param_jacobian, param_value, with_param, JointJacobian, LinkParam, Param,
};
pub(crate) use jacobian::{Columns4, ParamColumns};
