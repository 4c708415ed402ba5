//! Geometry underneath the models: homographies, rotations (CGR, eq. 34), rigid poses, lines and
//! planes.

#![warn(missing_docs)]

/// Plane-to-image homographies (Zhang's method).
pub mod homography;
/// Lines and planes fitted to points.
pub mod lines;
/// Rigid transforms.
pub mod pose;
/// Rotation parameterisations (Rodrigues).
pub mod rotation;

pub use pose::{Pose, PoseRecord};
