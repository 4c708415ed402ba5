//! Monte-Carlo study of a 2-D / 3-D scanner's extrinsic against the Cramer-Rao bound
//! (`lrfcal study --lrf 2d|3d`): simulated rigs of [`crate::lrf::sim`], calibrated by
//! [`crate::lrf::calibrate_scans`], errors of the 6-DOF extrinsic beside the bound of the true
//! noise model over the same data ([`crate::lrf::cramer_rao_of`]).

use super::StudyError;
use crate::geometry::Pose;
use crate::lrf::problem::{NoiseModel, I_ER, I_ET};
use crate::lrf::sim::LrfRig;
use crate::lrf::{calibrate_scans, cramer_rao_of, diagnose, extrinsic_errors, LrfKind, LrfOptions};
use nalgebra::{Matrix3, Rotation3};
use serde::{Deserialize, Serialize};
use std::fmt::Write;

/// Setting of a scanner study.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ScanStudyConfig {
    /// 2-D line scanner or 3-D LiDAR (the default scanner of each, see [`crate::lrf::sim::Scanner`]).
    pub kind: LrfKind,
    /// Views per trial.
    pub views: usize,
    /// Trials (seeds `1000 + k`).
    pub trials: usize,
    /// Corner noise (px, 1 sigma).
    pub corner_noise_px: f64,
    /// Scan range noise (mm, 1 sigma).
    pub scan_noise_mm: f64,
    /// Angular step of the scanner (deg); `None`: the scanner's own.
    pub step_deg: Option<f64>,
    /// Scan residual of the estimator (the bound always uses the true model, range noise).
    pub noise: NoiseModel,
    /// Also re-solve from the truth and with oracle board points (efficiency diagnostics).
    pub diag: bool,
}

impl ScanStudyConfig {
    /// The rig of this setting; [`StudyError::Config`] for a noise or step out of range.
    pub fn rig(&self) -> Result<LrfRig, StudyError> {
        crate::settings::ScannerSpec {
            step_deg: self.step_deg,
            ..crate::settings::ScannerSpec::of_kind(self.kind, self.scan_noise_mm)
        }
        .rig()
        .map_err(|e| StudyError::Config(e.to_string()))
    }
}

/// One trial: errors and bounds of the extrinsic, and the normalised errors `e' C^-1 e / 3`.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ScanTrial {
    /// Trial index (seed `1000 + trial`).
    pub trial: usize,
    /// Rotation error (deg).
    pub rot_err_deg: f64,
    /// Translation error (mm).
    pub trans_err_mm: f64,
    /// Root of the summed rotation variances of the bound (deg).
    pub crb_rot_deg: f64,
    /// Root of the summed translation variances of the bound (mm).
    pub crb_trans_mm: f64,
    /// `e' C^-1 e / 3` of the rotation (1 on average for an efficient estimator).
    #[serde(skip)]
    pub nees_rot: Option<f64>,
    /// `e' C^-1 e / 3` of the translation.
    #[serde(skip)]
    pub nees_trans: Option<f64>,
}

/// Sums of the efficiency diagnostics over the trials (squared errors and bounds).
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct ScanDiag {
    /// Squared errors re-solved from the truth (rotation deg^2, translation mm^2).
    pub from_truth: [f64; 2],
    /// Squared errors with oracle board points and true weights.
    pub oracle: [f64; 2],
    /// Squared bound of the oracle problem.
    pub oracle_crb: [f64; 2],
    /// Trials whose cost at the truth is below the cost at the estimate.
    pub truth_lower: usize,
    /// Trials where the solve from the truth found a lower minimum.
    pub better_minimum: usize,
}

/// Result of [`run`].
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ScanStudy {
    /// The setting.
    pub config: ScanStudyConfig,
    /// Trials that succeeded.
    pub trials: Vec<ScanTrial>,
    /// Trials that failed (simulation or calibration), with the reason.
    pub failed: Vec<String>,
    /// Diagnostics (with [`ScanStudyConfig::diag`]).
    pub diag: Option<ScanDiag>,
}

/// Ratio `sqrt(sum e_k / sum c_k)` of RMS error to RMS bound over trials (`e_k`, `c_k`: squared
/// error and squared bound of trial k) with its 95 % confidence interval by the delta method on
/// `log` of the ratio of means (trials are independent; the per-trial bound varies with the
/// random geometry, so the interval is wider than the chi-square one of a fixed bound).
pub fn ratio_ci(e: &[f64], c: &[f64]) -> (f64, f64, f64) {
    let n = e.len().min(c.len());
    if n < 2 {
        return (f64::NAN, f64::NAN, f64::NAN);
    }
    let me = e.iter().sum::<f64>() / n as f64;
    let mc = c.iter().sum::<f64>() / n as f64;
    let z: Vec<f64> = (0..n).map(|k| e[k] / me - c[k] / mc).collect();
    let mz = z.iter().sum::<f64>() / n as f64;
    let var = z.iter().map(|x| (x - mz).powi(2)).sum::<f64>() / (n - 1) as f64;
    // se of log(ratio) = se of log(me / mc) / 2
    let se = (var / n as f64).sqrt() / 2.0;
    let r = (me / mc).sqrt();
    (r, r * (-1.96 * se).exp(), r * (1.96 * se).exp())
}

/// Normalised error `e' C^-1 e` of `e` under the 3x3 block of `cov` at `i` (times `scale^2`:
/// the rotation parameters of the state are half the rotation vector, see
/// [`crate::lrf::problem`]).
fn nees(
    cov: &nalgebra::DMatrix<f64>,
    i: usize,
    scale: f64,
    e: &nalgebra::Vector3<f64>,
) -> Option<f64> {
    let c = Matrix3::from_fn(|r, s| cov[(i + r, i + s)] * scale * scale);
    c.try_inverse().map(|ic| (e.transpose() * ic * e)[0])
}

/// Run the study (trials in sequence; each one is a full calibration of many scan points).
pub fn run(cfg: &ScanStudyConfig) -> Result<ScanStudy, StudyError> {
    run_until(cfg, &std::sync::atomic::AtomicBool::new(false), &|| {})?
        .ok_or_else(|| StudyError::Config("stopped".into()))
}

/// [`run`] that stops before the next trial once `stop` is set (`None`: stopped), for callers
/// that interrupt a long study (the Python package's Ctrl-C), calling `done` after each trial (a
/// progress bar).
pub fn run_until(
    cfg: &ScanStudyConfig,
    stop: &std::sync::atomic::AtomicBool,
    done: &(dyn Fn() + Sync),
) -> Result<Option<ScanStudy>, StudyError> {
    let rig = cfg.rig()?;
    let opts = LrfOptions {
        noise: cfg.noise,
        ..Default::default()
    };
    // the bound of the *true* noise model (range noise along the ray) over the same data
    let bound_opts = LrfOptions {
        noise: NoiseModel::Range,
        ..opts.clone()
    };
    let mut out = ScanStudy {
        config: cfg.clone(),
        trials: vec![],
        failed: vec![],
        diag: cfg.diag.then(ScanDiag::default),
    };
    for k in 0..cfg.trials {
        if stop.load(std::sync::atomic::Ordering::Relaxed) {
            return Ok(None);
        }
        if k > 0 {
            done();
        }
        let Some((obs, truth)) = rig.simulate(cfg.views, cfg.corner_noise_px, 1000 + k as u64)
        else {
            out.failed
                .push(format!("trial {k}: could not place the boards"));
            continue;
        };
        let cal = match calibrate_scans(&obs, &opts) {
            Ok(c) => c,
            Err(e) => {
                out.failed.push(format!("trial {k}: {e}"));
                continue;
            }
        };
        let tp = Pose::from(&truth.extrinsic);
        let ep = cal.extrinsic();
        let (er, et) = extrinsic_errors(&ep, &tp);
        let Some((rs, ts, cov)) = cramer_rao_of(&obs, &truth, &cal, &bound_opts) else {
            out.failed.push(format!("trial {k}: no Cramer-Rao bound"));
            continue;
        };
        let rv = Rotation3::from_matrix_unchecked(ep.r * tp.r.transpose()).scaled_axis();
        let dt = ep.t - tp.t;
        if let Some(d) = out.diag.as_mut() {
            let g = diagnose(&obs, &truth, &cal, &opts);
            d.from_truth[0] += g.from_truth_err.0.powi(2);
            d.from_truth[1] += g.from_truth_err.1.powi(2);
            d.oracle[0] += g.oracle_err.0.powi(2);
            d.oracle[1] += g.oracle_err.1.powi(2);
            d.oracle_crb[0] += g.oracle_crb.0.iter().map(|x| x * x).sum::<f64>();
            d.oracle_crb[1] += g.oracle_crb.1.iter().map(|x| x * x).sum::<f64>();
            d.truth_lower += usize::from(g.cost_truth < g.cost_est - 1e-6);
            d.better_minimum += usize::from(g.cost_from_truth < g.cost_est - 1e-3);
        }
        out.trials.push(ScanTrial {
            trial: k,
            rot_err_deg: er,
            trans_err_mm: et,
            crb_rot_deg: rs.iter().map(|x| x * x).sum::<f64>().sqrt(),
            crb_trans_mm: ts.iter().map(|x| x * x).sum::<f64>().sqrt(),
            nees_rot: nees(&cov, I_ER, 2.0, &rv).map(|x| x / 3.0),
            nees_trans: nees(&cov, I_ET, 1.0, &dt).map(|x| x / 3.0),
        });
    }
    if out.trials.is_empty() {
        let first = out.failed.first().cloned().unwrap_or_default();
        return Err(StudyError::NoTrial(first));
    }
    done();
    Ok(Some(out))
}

impl ScanStudy {
    /// RMS error and RMS bound: (rotation deg, bound deg, translation mm, bound mm).
    pub fn rms(&self) -> (f64, f64, f64, f64) {
        let n = self.trials.len().max(1) as f64;
        let m = |f: fn(&ScanTrial) -> f64| {
            (self.trials.iter().map(|t| f(t).powi(2)).sum::<f64>() / n).sqrt()
        };
        (
            m(|t| t.rot_err_deg),
            m(|t| t.crb_rot_deg),
            m(|t| t.trans_err_mm),
            m(|t| t.crb_trans_mm),
        )
    }

    /// 95 % intervals of the error / bound ratios (rotation, translation).
    pub fn ratio_ci95(&self) -> ([f64; 2], [f64; 2]) {
        let sq = |f: fn(&ScanTrial) -> f64| -> Vec<f64> {
            self.trials.iter().map(|t| f(t).powi(2)).collect()
        };
        let (_, rlo, rhi) = ratio_ci(&sq(|t| t.rot_err_deg), &sq(|t| t.crb_rot_deg));
        let (_, tlo, thi) = ratio_ci(&sq(|t| t.trans_err_mm), &sq(|t| t.crb_trans_mm));
        ([rlo, rhi], [tlo, thi])
    }

    /// The JSON the CLI writes (`-o`): the trials, RMS errors, bounds and ratio intervals.
    pub fn to_json(&self) -> serde_json::Value {
        let (rr, br, rt, bt) = self.rms();
        let (cr, ct) = self.ratio_ci95();
        serde_json::json!({
            "views": self.config.views, "trials": self.trials, "rms_rot_deg": rr,
            "crb_rot_deg": br, "rms_trans_mm": rt, "crb_trans_mm": bt,
            "ratio_rot_ci95": cr, "ratio_trans_ci95": ct,
        })
    }

    /// The printed summary.
    pub fn table(&self) -> String {
        let c = &self.config;
        let n = self.trials.len();
        let (rr, br, rt, bt) = self.rms();
        let ([rlo, rhi], [tlo, thi]) = self.ratio_ci95();
        let mut s = String::new();
        let _ = writeln!(
            s,
            "{} views, {} trials ({n} ok), corner noise {} px, scan noise {} mm",
            c.views, c.trials, c.corner_noise_px, c.scan_noise_mm
        );
        let _ = writeln!(
            s,
            "rotation:    RMS error {rr:.4} deg, Cramer-Rao {br:.4} deg, ratio {:.3} (95 % CI {rlo:.3}-{rhi:.3})",
            rr / br
        );
        let _ = writeln!(
            s,
            "translation: RMS error {rt:.3} mm, Cramer-Rao {bt:.3} mm, ratio {:.3} (95 % CI {tlo:.3}-{thi:.3})",
            rt / bt
        );
        if let Some(d) = &self.diag {
            let m = |x: f64| (x / n as f64).sqrt();
            let _ = writeln!(
                s,
                "diag: re-solved from the truth: rotation {:.4} deg ({:.3} of CRB), translation {:.3} mm ({:.3}); cost at truth < at estimate in {} trials, lower minimum from the truth in {}",
                m(d.from_truth[0]), m(d.from_truth[0]) / br, m(d.from_truth[1]), m(d.from_truth[1]) / bt, d.truth_lower, d.better_minimum
            );
            let _ = writeln!(
                s,
                "diag: oracle points + true weights: rotation {:.4} deg, CRB {:.4} (ratio {:.3}); translation {:.3} mm, CRB {:.3} (ratio {:.3})",
                m(d.oracle[0]), m(d.oracle_crb[0]), m(d.oracle[0]) / m(d.oracle_crb[0]),
                m(d.oracle[1]), m(d.oracle_crb[1]), m(d.oracle[1]) / m(d.oracle_crb[1])
            );
        }
        let (ner, net): (Vec<f64>, Vec<f64>) = self
            .trials
            .iter()
            .filter_map(|t| t.nees_rot.zip(t.nees_trans))
            .unzip();
        let ones = vec![1.0; ner.len()];
        let (nr, nrlo, nrhi) = ratio_ci(&ner, &ones);
        let (nt, ntlo, nthi) = ratio_ci(&net, &ones);
        let _ = writeln!(
            s,
            "normalised (sqrt(mean e' C_crb^-1 e / 3), 1 = efficient): rotation {nr:.3} (95 % CI {nrlo:.3}-{nrhi:.3}), translation {nt:.3} (95 % CI {ntlo:.3}-{nthi:.3})",
        );
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ratio_ci_of_equal_errors_and_bounds_is_one_with_a_zero_width_interval() {
        let (r, lo, hi) = ratio_ci(&[4.0, 4.0, 4.0], &[4.0, 4.0, 4.0]);
        assert!((r - 1.0).abs() < 1e-12 && (lo - 1.0).abs() < 1e-12 && (hi - 1.0).abs() < 1e-12);
        let (r, lo, hi) = ratio_ci(&[1.0, 9.0, 4.0, 16.0], &[1.0, 1.0, 1.0, 1.0]);
        assert!((r - 7.5f64.sqrt()).abs() < 1e-12);
        assert!(lo < r && r < hi);
        assert!(ratio_ci(&[1.0], &[1.0]).0.is_nan());
    }

    #[test]
    fn a_bad_setting_is_an_error_not_a_panic() {
        let cfg = ScanStudyConfig {
            kind: LrfKind::TwoD,
            views: 4,
            trials: 1,
            corner_noise_px: 0.3,
            scan_noise_mm: -1.0,
            step_deg: None,
            noise: NoiseModel::Range,
            diag: false,
        };
        assert!(matches!(run(&cfg), Err(StudyError::Config(_))));
        let cfg = ScanStudyConfig {
            scan_noise_mm: 10.0,
            step_deg: Some(20.0),
            ..cfg
        };
        assert!(matches!(cfg.rig(), Err(StudyError::Config(_))));
    }
}
