//! Joint refinement (paper section 4.4): the problem ([`model`]), the Schur-complement
//! Levenberg-Marquardt solver ([`lm`]) and the covariance of the solution.

pub mod camera_block;
pub mod influence;
pub mod joint;
pub mod lm;
pub mod model;
pub mod robust;
