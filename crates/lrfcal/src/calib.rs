//! stub
pub struct Calibration;
pub struct Options;
pub fn calibrate() {}
