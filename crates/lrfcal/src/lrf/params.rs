//! The camera block of the scanner problem: fixed mask, packing from the camera result, the
//! camera result and covariance blocks of the refined state; scan cleaning.

use super::*;

/// Fixed parameters of the scanner problem: the camera's as the options say, the range model's
/// unless `o.range_model` frees them.
pub(crate) fn scan_fixed(o: &Options) -> [bool; NG] {
    let mut f = [false; NG];
    let (off, sc) = match o.range_model {
        RangeModel::None => (false, false),
        RangeModel::Offset => (true, false),
        RangeModel::Scale => (false, true),
        RangeModel::OffsetScale => (true, true),
    };
    f[I_RS] = !sc;
    f[I_RB] = !off;
    f[..N_CAM].copy_from_slice(&o.model.fixed_camera());
    f
}

pub(crate) fn cam_slots(c: &CameraResult, scale: f64) -> [f64; N_CAM] {
    CameraBlock::of_camera(&c.camera(), scale).0
}

pub(super) fn camera_result(
    g: &[f64; N_CAM],
    kind: ModelKind,
    tied: bool,
    scale: f64,
    image_size: [u32; 2],
) -> CameraResult {
    CameraResult::of_camera(&CameraBlock(*g).camera(kind, tied, scale), image_size)
}

/// 17x17 covariance in the 1-D layout from the scanner's (camera and range model; the 1-D beam
/// slots stay 0).
pub(super) fn cov17(cov: &DMatrix<f64>) -> DMatrix<f64> {
    use crate::refine::model::{I_RB as J_RB, I_RS as J_RS};
    let map = |k: usize| match k {
        0..N_CAM => Some(k),
        I_RS => Some(J_RS),
        I_RB => Some(J_RB),
        _ => None,
    };
    let mut c = DMatrix::zeros(17, 17);
    for i in 0..NG {
        for j in 0..NG {
            if let (Some(a), Some(b)) = (map(i), map(j)) {
                c[(a, b)] = cov[(i, j)];
            }
        }
    }
    c
}

pub(super) fn model_cfg(o: &Options, scale: f64) -> crate::refine::model::Config {
    let mut fixed = [false; 17];
    fixed[..N_CAM].copy_from_slice(&scan_fixed(o)[..N_CAM]);
    crate::refine::model::Config {
        kind: o.model.kind,
        tied: o.model.center == CenterMode::Tied,
        scale,
        fixed,
        w_corner: 1.0,
        w_spot: 1.0,
        w_range: 1.0,
        view_corner_w: Vec::new(),
        huber: None,
    }
}

/// Extrinsic std and 6x6 covariance (rotation vector = 2 x CGR increment).
pub(super) fn extrinsic_cov(cov: &DMatrix<f64>) -> ([f64; 3], [f64; 3], Vec<Vec<f64>>) {
    let sc = |k: usize| if k < 3 { 2.0 } else { 1.0 };
    let c6: Vec<Vec<f64>> = (0..6)
        .map(|i| {
            (0..6)
                .map(|j| cov[(I_ER + i, I_ER + j)] * sc(i) * sc(j))
                .collect()
        })
        .collect();
    let rs = [0, 1, 2].map(|k| c6[k][k].max(0.0).sqrt().to_degrees());
    let ts = [3, 4, 5].map(|k| c6[k][k].max(0.0).sqrt());
    (rs, ts, c6)
}

/// Scans cleaned of NaN / inf / zero points (and z of a 2-D scan zeroed), each change warned:
/// the observations every stage after loading works on (board point indices refer to them).
pub(crate) fn clean_scans(
    obs_in: &Observations,
    kind: LrfKind,
    warnings: &mut Vec<Warning>,
) -> Observations {
    let mut obs = obs_in.clone();
    for v in &mut obs.views {
        let (pts, nf, nz) = io::clean_points(&v.scan_points);
        if nf + nz > 0 {
            warnings.push(Warning::new(
                WarningKind::DatasetEntry,
                Some(&v.name),
                format!("scan: {nf} NaN/inf and {nz} zero-range points dropped"),
            ));
            v.scan_points = pts;
        }
        if kind == LrfKind::TwoD && v.scan_points.iter().any(|p| p[2] != 0.0) {
            warnings.push(Warning::new(
                WarningKind::DatasetEntry,
                Some(&v.name),
                "2-D scan with non-zero z: z ignored".into(),
            ));
            for p in &mut v.scan_points {
                p[2] = 0.0;
            }
        }
    }
    obs
}
