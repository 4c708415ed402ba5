//! Shared by the spot examples (`spot_noise`, `spot_study`): the scatter of a spot's error
//! over noise draws of one view (bias, sd per axis, RMS).

/// Sums of the per-axis errors (px) of the spots found.
#[derive(Default)]
pub struct ErrStats {
    s: [f64; 2],
    ss: [f64; 2],
    /// Spots added.
    pub n: f64,
}

impl ErrStats {
    /// Adds the spot at `px` of true position `t`.
    pub fn add(&mut self, px: [f64; 2], t: [f64; 2]) {
        for a in 0..2 {
            let e = px[a] - t[a];
            self.s[a] += e;
            self.ss[a] += e * e;
        }
        self.n += 1.0;
    }

    /// Mean error along axis `a`.
    pub fn mean(&self, a: usize) -> f64 {
        self.s[a] / self.n
    }

    /// Standard deviation along axis `a`.
    pub fn sd(&self, a: usize) -> f64 {
        (self.ss[a] / self.n - self.mean(a).powi(2)).max(0.0).sqrt()
    }

    /// Sum of squared radial errors.
    pub fn sse(&self) -> f64 {
        self.ss[0] + self.ss[1]
    }

    /// RMS radial error.
    pub fn rms(&self) -> f64 {
        (self.sse() / self.n).sqrt()
    }
}
