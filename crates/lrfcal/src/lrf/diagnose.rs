//! Diagnosis against a simulated truth ([`diagnose`]).

use super::*;

/// Diagnostics of one simulated trial (efficiency study): extrinsic errors (rotation deg,
/// translation mm) and costs of the estimator's own problem.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Diag {
    /// Cost of the estimator's final problem at its estimate and at the truth.
    pub cost_est: f64,
    /// Cost of the same problem at the true parameters.
    pub cost_truth: f64,
    /// Same problem re-minimised from the truth: errors (rotation deg, translation mm).
    pub from_truth_err: (f64, f64),
    /// Its cost.
    pub cost_from_truth: f64,
    /// Oracle: board points selected by their true position, true noise weights, started at the
    /// truth: errors and the bound over those points.
    pub oracle_err: (f64, f64),
    /// The Cramer-Rao bound over the oracle's points: rotation std (deg) and translation std
    /// (mm) about the camera axes.
    pub oracle_crb: ([f64; 3], [f64; 3]),
}

pub(super) fn truth_state(truth: &sim::LrfTruth, scale: f64) -> State {
    let g = CameraBlock::of_camera(&truth.camera, scale).0;
    let e = Pose::from(&truth.extrinsic);
    let poses: Vec<Pose> = truth.poses.iter().map(Pose::from).collect();
    State::of_parts(
        &g,
        &e,
        [0.0, 0.0],
        poses.iter().map(|p| p.r).collect(),
        poses.iter().map(|p| p.t).collect(),
    )
}

/// See [`Diag`].
pub fn diagnose(
    obs: &Observations,
    truth: &sim::LrfTruth,
    cal: &LrfCalibration,
    opts: &LrfOptions,
) -> Diag {
    let n = obs.views.len();
    let [w, h] = obs.image_size;
    let scale = crate::refine::camera_block::half_diagonal([w, h]);
    let tied = opts.camera.model.center == CenterMode::Tied;
    let fixed = scan_fixed(&opts.camera);
    let st = truth_state(truth, scale);
    let tp = Pose::from(&truth.extrinsic);
    let ep = cal.extrinsic();
    let se = State::of_parts(
        &cam_slots(&cal.camera, scale),
        &ep,
        [
            cal.laser.base.range_scale - 1.0,
            cal.laser.base.range_offset_mm,
        ],
        cal.views
            .iter()
            .map(|v| {
                v.pose
                    .as_ref()
                    .map(|p| Pose::from(p).r)
                    .unwrap_or_else(Matrix3::identity)
            })
            .collect(),
        cal.views
            .iter()
            .map(|v| v.pose.as_ref().map(|p| Pose::from(p).t).unwrap_or_default())
            .collect(),
    );
    let cfg = Config {
        kind: opts.camera.model.kind,
        tied,
        scale,
        fixed,
        w_corner: 1.0 / cal.metrics.sigma_corner_px,
        w_scan: 1.0 / cal.metrics.sigma_scan_mm,
        noise: opts.noise,
    };
    let pts: Vec<Vec<Vector3<f64>>> = (0..n)
        .map(|i| {
            cal.views[i]
                .board_point_indices
                .iter()
                .map(|&k| v3(&obs.views[i].scan_points[k]))
                .collect()
        })
        .collect();
    let use_c = cal.views.iter().map(|v| v.used).collect::<Vec<_>>();
    let p = ScanProblem::new(obs, cfg.clone(), use_c.clone(), pts);
    let cost_est = p.cost(&se);
    let cost_truth = p.cost(&st);
    let (s1, r1) = minimize(&p, st.clone(), 100);
    let e1 = s1.extrinsic();
    // oracle selection: the ray meets the true board plane inside the guarded pattern
    let sq = obs.board.square_mm;
    let g = opts.edge_guard_mm;
    let (x0, x1) = (-sq + g, obs.board.cols as f64 * sq - g);
    let (y0, y1) = (-sq + g, obs.board.rows as f64 * sq - g);
    let mut oidx: Vec<Vec<usize>> = vec![vec![]; n];
    let mut opts_pts: Vec<Vec<Vector3<f64>>> = vec![vec![]; n];
    for i in 0..n {
        let pose = Pose::from(&truth.poses[i]);
        let inv = pose.inverse();
        let (nn, d) = plane_of(&pose);
        for (k, q) in obs.views[i].scan_points.iter().enumerate() {
            let u = v3(q).normalize();
            let den = nn.dot(&(tp.r * u));
            if den.abs() < 1e-9 {
                continue;
            }
            let rho = (d - nn.dot(&tp.t)) / den;
            if rho <= 0.0 || (v3(q).norm() - rho).abs() > 5.0 * truth.noise_scan_mm {
                continue;
            }
            let b = inv.apply(&(tp.r * (u * rho) + tp.t));
            if b.x >= x0 && b.x <= x1 && b.y >= y0 && b.y <= y1 {
                oidx[i].push(k);
                opts_pts[i].push(v3(q));
            }
        }
    }
    let ocfg = Config {
        w_corner: 1.0 / truth.noise_corner_px,
        w_scan: 1.0 / truth.noise_scan_mm,
        ..cfg
    };
    let po = ScanProblem::new(obs, ocfg, vec![true; n], opts_pts);
    let (s2, _) = minimize(&po, st.clone(), 100);
    let e2 = s2.extrinsic();
    let crb = cramer_rao(obs, truth, &oidx, opts)
        .map(|x| (x.0, x.1))
        .unwrap_or_default();
    Diag {
        cost_est,
        cost_truth,
        from_truth_err: extrinsic_errors(&e1, &tp),
        cost_from_truth: r1.final_cost,
        oracle_err: extrinsic_errors(&e2, &tp),
        oracle_crb: crb,
    }
}
