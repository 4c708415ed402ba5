//! Geometry underneath the models: homographies, rotations (CGR, eq. 34), rigid poses, lines and
//! planes.

pub mod homography;
pub mod lines;
pub mod pose;
pub mod rotation;

pub use pose::{Pose, PoseRecord};
