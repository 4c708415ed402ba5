//! Division distortion with its own centre (paper eq. 2):
//! `x_u - e = (x_d - e) / (1 + l1 r_d^2 + l2 r_d^4)`, `r_d = |x_d - e|` in pixels.
//!
//! Undistorting is closed form. Distorting (projecting) solves the 1-D equation
//! `r_d = r_u (1 + l1 r_d^2 + l2 r_d^4)` for the root nearest `r_u` (Newton from `r_u`, guarded by
//! bisection); where no root exists (strong pincushion far out) the point cannot be imaged.

use nalgebra::Vector2;
use serde::{Deserialize, Serialize};

/// Division model parameters. `l1` is in px^-2, `l2` in px^-4; barrel lenses have `l1 < 0`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Division {
    /// Distortion centre `e = (du, dv)` in pixels.
    pub center: [f64; 2],
    /// `r_d^2` coefficient (px^-2) of eq. 2.
    pub l1: f64,
    /// `r_d^4` coefficient (px^-4) of eq. 2.
    pub l2: f64,
}

impl Division {
    /// A division model about `center` with `l1`, `l2`.
    pub fn new(center: [f64; 2], l1: f64, l2: f64) -> Self {
        Self { center, l1, l2 }
    }

    /// Distortion factor `k(r_d) = 1 + l1 r_d^2 + l2 r_d^4`.
    #[inline]
    pub fn factor(&self, rd2: f64) -> f64 {
        1.0 + self.l1 * rd2 + self.l2 * rd2 * rd2
    }

    /// Closed-form undistortion of a distorted pixel (eq. 2). `None` when the factor vanishes
    /// (outside the model's valid region).
    pub fn undistort(&self, xd: &Vector2<f64>) -> Option<Vector2<f64>> {
        let e = Vector2::new(self.center[0], self.center[1]);
        let d = xd - e;
        let k = self.factor(d.norm_squared());
        if k <= 1e-9 {
            return None;
        }
        Some(e + d / k)
    }

    /// Distorted radius for an undistorted radius `r_u` (both from the centre): the root of
    /// `g(r) = r - r_u k(r)` on the branch nearest `r_u`. `None` where no real root exists.
    pub fn distort_radius(&self, ru: f64) -> Option<f64> {
        distort_radius(self.l1, self.l2, ru)
    }

    /// Distort an ideal pixel. `None` when the point lies beyond the model's image circle.
    pub fn distort(&self, xu: &Vector2<f64>) -> Option<Vector2<f64>> {
        let e = Vector2::new(self.center[0], self.center[1]);
        let d = xu - e;
        let ru = d.norm();
        let rd = self.distort_radius(ru)?;
        Some(e + d * self.factor(rd * rd))
    }

    /// Largest distorted radius up to which `r_u(r_d) = r_d / k(r_d)` is increasing (the monotonic
    /// region where distortion is invertible); `f64::INFINITY` when it always is.
    pub fn monotonic_radius(&self) -> f64 {
        // d r_u / d r_d = (k - r k') / k^2 = (1 - l1 r^2 - 3 l2 r^4) / k^2
        let (a, b) = (3.0 * self.l2, self.l1);
        // solve a t^2 + b t - 1 = 0 for t = r^2 > 0
        let t = if a.abs() < 1e-300 {
            if b > 0.0 {
                1.0 / b
            } else {
                f64::INFINITY
            }
        } else {
            let disc = b * b + 4.0 * a;
            if disc < 0.0 {
                f64::INFINITY
            } else {
                let s = disc.sqrt();
                let roots = [(-b + s) / (2.0 * a), (-b - s) / (2.0 * a)];
                roots
                    .into_iter()
                    .filter(|t| *t > 0.0)
                    .fold(f64::INFINITY, f64::min)
            }
        };
        let mut r = t.sqrt();
        // also stop where the factor itself vanishes (l1 < 0)
        let mut lo = 0.0;
        let mut hi = if r.is_finite() { r } else { 1e7 };
        if self.factor(hi * hi) <= 0.0 {
            for _ in 0..100 {
                let m = 0.5 * (lo + hi);
                if self.factor(m * m) > 0.0 {
                    lo = m
                } else {
                    hi = m
                }
            }
            r = lo;
        }
        r
    }
}

/// Smallest positive radius where `k(r) = 1 + l1 r^2 + l2 r^4` vanishes (`INFINITY` if none).
pub fn first_factor_zero(l1: f64, l2: f64) -> f64 {
    // roots of l2 t^2 + l1 t + 1 = 0 in t = r^2
    let t = if l2.abs() < 1e-300 {
        if l1 < 0.0 {
            -1.0 / l1
        } else {
            f64::INFINITY
        }
    } else {
        let disc = l1 * l1 - 4.0 * l2;
        if disc < 0.0 {
            f64::INFINITY
        } else {
            let s = disc.sqrt();
            [(-l1 - s) / (2.0 * l2), (-l1 + s) / (2.0 * l2)]
                .into_iter()
                .filter(|t| *t > 0.0)
                .fold(f64::INFINITY, f64::min)
        }
    };
    t.sqrt()
}

/// [`distort_radius`] of many radii with the same coefficients, `out[j]` for `ru[j]`: the
/// same values, bit for bit. The common case (Halley's iteration lands on the main branch) runs
/// for all radii in one tight loop whose square roots and divisions overlap, instead of one
/// dependent chain per call; the others take the bracketing scan of [`distort_radius`].
pub fn distort_radii(l1: f64, l2: f64, ru: &[f64], out: &mut Vec<Option<f64>>) {
    let rc = factor_zero_for(l1, l2);
    out.clear();
    out.extend(ru.iter().map(|&r| {
        if r.is_finite() && r > 0.0 {
            distort_radius_halley(l1, l2, r, rc)
        } else {
            None
        }
    }));
    for (o, &r) in out.iter_mut().zip(ru) {
        if o.is_none() {
            *o = distort_radius(l1, l2, r);
        }
    }
}

/// The first zero of the factor where it can have one (`INFINITY` when `l1, l2 >= 0`).
#[inline(always)]
fn factor_zero_for(l1: f64, l2: f64) -> f64 {
    // k(r) = 1 + l1 r^2 + l2 r^4 >= 1 when both are >= 0: no zero to stay below
    if l1 >= 0.0 && l2 >= 0.0 {
        f64::INFINITY
    } else {
        first_factor_zero(l1, l2)
    }
}

/// The fast path of [`distort_radius`] for a finite `r_u > 0`: the start and Halley's
/// iteration, `None` where it does not converge on the main branch (`rc`: the factor's first
/// zero, [`factor_zero_for`]).
#[inline(always)]
fn distort_radius_halley(l1: f64, l2: f64, ru: f64, rc: f64) -> Option<f64> {
    let k = |r: f64| 1.0 + l1 * r * r + l2 * r * r * r * r;
    let g = |r: f64| r - ru * k(r);
    let dg = |r: f64| 1.0 - ru * (2.0 * l1 * r + 4.0 * l2 * r * r * r);
    // start from the exact root of the one-coefficient model (l2 = 0), in the stable
    // form r = 2 r_u / (1 + sqrt(1 - 4 l1 r_u^2)), then l2 folded in; Halley polishes it
    let disc = 1.0 - 4.0 * l1 * ru * ru;
    let mut r = if disc >= 0.0 {
        2.0 * ru / (1.0 + disc.sqrt())
    } else {
        ru
    };
    // fold l2 in as l1 + l2 r^2 at that root: the start is then exact to second order in l2
    if l2 != 0.0 && disc >= 0.0 {
        let disc2 = 1.0 - 4.0 * (l1 + l2 * r * r) * ru * ru;
        if disc2 >= 0.0 {
            r = 2.0 * ru / (1.0 + disc2.sqrt());
        }
    }
    if !(r.is_finite() && r > 0.0 && r < rc && dg(r) > 1e-12) {
        r = ru.min(0.5 * rc);
    }
    // Halley's method (cubic convergence: two or three steps from the l2 = 0 start)
    let d2g = |r: f64| -ru * (2.0 * l1 + 12.0 * l2 * r * r);
    for _ in 0..30 {
        let d = dg(r);
        if d <= 1e-12 {
            return None;
        }
        let gv = g(r);
        let den = 2.0 * d * d - gv * d2g(r);
        let step = if den.abs() > 1e-300 {
            2.0 * gv * d / den
        } else {
            gv / d
        };
        let next = r - step;
        if !next.is_finite() || next <= 0.0 {
            return None;
        }
        r = next;
        // cubic convergence: after a step of 1e-4 r the error is ~1e-12 r
        if step.abs() <= 1e-4 * r {
            let on_branch = r < rc && k(r) > 0.0 && dg(r) > 0.0;
            return (on_branch && g(r).abs() <= 1e-8 * (1.0 + ru)).then_some(r);
        }
    }
    None
}

/// Distorted radius of an undistorted radius: the root of `g(r) = r - r_u k(r)` on the main branch
/// (the smallest positive root, where `r_u(r_d) = r_d / k(r_d)` is increasing and `k > 0`).
/// Newton from a first-order start, checked to be on that branch; else a bracketing scan from 0
/// and bisection. `None` where the main branch does not reach `r_u` (outside the image circle).
#[inline]
pub fn distort_radius(l1: f64, l2: f64, ru: f64) -> Option<f64> {
    if !ru.is_finite() || ru < 0.0 {
        return None;
    }
    if ru == 0.0 {
        return Some(0.0);
    }
    let k = |r: f64| 1.0 + l1 * r * r + l2 * r * r * r * r;
    let g = |r: f64| r - ru * k(r);
    let dg = |r: f64| 1.0 - ru * (2.0 * l1 * r + 4.0 * l2 * r * r * r);
    let rc = factor_zero_for(l1, l2);
    if let Some(r) = distort_radius_halley(l1, l2, ru, rc) {
        return Some(r);
    }
    // slow path: scan outward from 0 for the first sign change of g while g still increases
    let mut lo = 0.0;
    let mut hi = (ru / 64.0).max(1e-9);
    let mut found = false;
    for _ in 0..400 {
        if hi >= rc {
            hi = rc * (1.0 - 1e-12);
        }
        if g(hi) > 0.0 {
            found = true;
            break;
        }
        if dg(hi) <= 0.0 || hi >= rc * (1.0 - 1e-11) {
            break; // g turned down (or k vanished) before crossing zero: no root on the branch
        }
        lo = hi;
        hi *= 1.2;
    }
    if !found {
        return None;
    }
    for _ in 0..200 {
        let m = 0.5 * (lo + hi);
        if g(m) > 0.0 {
            hi = m
        } else {
            lo = m
        }
        if hi - lo <= 1e-14 * hi {
            break;
        }
    }
    Some(0.5 * (lo + hi))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_both_signs() {
        for &(l1, l2) in &[(6.15e-7, 1.6e-13), (-8e-7, 2e-13), (0.0, 0.0), (-3e-6, 0.0)] {
            let d = Division::new([509.0, 380.0], l1, l2);
            let rmax = d.monotonic_radius().min(700.0) * 0.95;
            for i in 0..50 {
                let a = i as f64 * 0.37;
                let r = rmax * (i as f64 / 50.0);
                let xd = Vector2::new(509.0 + r * a.cos(), 380.0 + r * a.sin());
                let xu = d.undistort(&xd).unwrap();
                let back = d.distort(&xu).unwrap();
                assert!((back - xd).norm() < 1e-7, "{l1} {l2} {xd} {back}");
            }
        }
    }

    #[test]
    fn batched_radii_are_the_scalar_ones_bit_for_bit() {
        for &(l1, l2) in &[
            (6.15e-7, 1.6e-13),
            (-8e-7, 2e-13),
            (0.0, 0.0),
            (-3e-6, 0.0),
            (1e-5, 0.0),
            (-1.6e-6, -4e-13),
        ] {
            // from the centre out past the image circle, plus the odd inputs
            let mut ru: Vec<f64> = (0..400).map(|i| i as f64 * 2.5).collect();
            ru.extend([f64::NAN, -1.0, f64::INFINITY, 1e-12]);
            let mut out = Vec::new();
            distort_radii(l1, l2, &ru, &mut out);
            for (r, o) in ru.iter().zip(&out) {
                let want = distort_radius(l1, l2, *r);
                assert_eq!(o.map(f64::to_bits), want.map(f64::to_bits), "{l1} {l2} {r}");
            }
            // the fast path must be the common one (else the batch saves nothing)
            let fast = ru[1..200]
                .iter()
                .filter(|r| distort_radius_halley(l1, l2, **r, f64::INFINITY).is_some())
                .count();
            if l1 >= 0.0 && l2 >= 0.0 && l1 < 1e-6 {
                assert!(fast == 199, "{l1} {l2}: {fast}");
            }
        }
    }

    #[test]
    fn no_root_beyond_image_circle() {
        // Strong pincushion-type division: r_u(r_d) peaks, beyond the peak nothing is imaged.
        let d = Division::new([0.0, 0.0], 1e-5, 0.0);
        let rmax = d.monotonic_radius();
        let ru_max = rmax / d.factor(rmax * rmax);
        assert!(d.distort_radius(ru_max * 1.01).is_none());
        assert!(d.distort_radius(ru_max * 0.99).is_some());
    }
}
