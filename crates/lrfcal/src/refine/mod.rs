//! Joint refinement (paper section 4.4): the joint problem with one laser block per sensor kind
//! ([`joint`]; the 1-D beam's in [`model`], a scanner's in [`crate::lrf::problem`]), the camera
//! block they share ([`camera_block`]), the Schur-complement Levenberg-Marquardt solver ([`lm`])
//! and the covariance of the solution; the outlier / noise policy ([`robust`]) and the data's
//! influence ([`influence`]).

pub mod camera_block;
pub mod counters;
pub mod influence;
pub mod joint;
pub mod lm;
pub mod model;
pub mod robust;
pub mod whiten;
