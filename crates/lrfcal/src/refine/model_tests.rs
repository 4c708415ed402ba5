//! Tests of [`super`]: the analytic laser and division Jacobians against dual numbers.
use super::*;

/// The analytic laser rows against the dual-number ones at random states: both camera
/// models (division free and tied, Brown), spot and range, whitened spots, with and without
/// Huber, nonzero direction increments and range model; 1e-9 relative.
#[test]
fn analytic_laser_rows_match_dual_numbers() {
    use crate::geometry::rotation::cgr;
    use rand::{Rng, SeedableRng};
    let noise = crate::sim::Noise::new(0.5, 0.5, 1.0);
    let (mut obs, _) = crate::sim::Rig::table2()
        .simulate(4, noise, 3, false)
        .expect("sim");
    // a non-trivial spot covariance on two views (whitened rows)
    obs.views[1].laser_px_cov = Some([[0.8, 0.3], [0.3, 0.5]]);
    obs.views[2].laser_px_cov = Some([[0.2, -0.05], [-0.05, 0.9]]);
    let mut rng = rand_pcg::Pcg64::seed_from_u64(7);
    let mut u = |a: f64| rng.random_range(-a..a);
    let n = obs.views.len();
    let mut checked = 0;
    for trial in 0..12 {
        let kind = if trial % 3 == 2 {
            ModelKind::Brown
        } else {
            ModelKind::Division
        };
        let tied = trial % 3 == 1;
        let huber = (trial % 2 == 1).then_some(0.7);
        let mut g = [0.0; NG];
        g[..5].copy_from_slice(&[
            850.0 + u(30.0),
            845.0 + u(30.0),
            u(1.0),
            512.0 + u(20.0),
            384.0 + u(20.0),
        ]);
        if kind == ModelKind::Division {
            g[5] = -0.2 + u(0.1);
            g[6] = 0.02 + u(0.01);
            g[7] = 509.0 + u(10.0);
            g[8] = 380.0 + u(10.0);
        } else {
            g[5..10].copy_from_slice(&[-0.1 + u(0.05), 0.02 + u(0.01), u(1e-3), u(1e-3), u(1e-3)]);
        }
        for k in 0..3 {
            g[I_O + k] = u(40.0);
        }
        g[I_DIR] = u(0.05);
        g[I_DIR + 1] = u(0.05);
        g[I_RS] = u(0.01);
        g[I_RB] = u(5.0);
        let orient = Vector3::new(u(0.1), u(0.1), 1.0).normalize();
        let rot = (0..n)
            .map(|_| cgr(&Vector3::new(u(0.3), u(0.3), u(0.3))))
            .collect();
        let trans = (0..n)
            .map(|_| Vector3::new(u(80.0), u(80.0), 600.0 + u(200.0)))
            .collect();
        let s = State {
            g,
            orient,
            rot,
            trans,
        };
        let cfg = Config {
            kind,
            tied,
            scale: 640.0,
            fixed: [false; NG],
            w_corner: 1.0,
            w_spot: 1.3,
            w_range: 0.8,
            huber,
            view_corner_w: Vec::new(),
        };
        let usage = Usage {
            corners: vec![true; n],
            spot: vec![true; n],
            range: vec![true; n],
        };
        let p = JointProblem::new(&obs, cfg, usage);
        for i in 0..n {
            let (a, ma) = p.laser_rows(&s, i, true, true);
            let (b, mb) = p.laser_rows_dual(&s, i, true, true);
            assert_eq!(ma, mb);
            assert_eq!(a.len(), b.len());
            for ((ra, va, ja), (rb, vb, jb)) in a.iter().zip(&b) {
                assert_eq!(ra, rb);
                assert!((va - vb).abs() <= 1e-9 * (1.0 + vb.abs()), "{va} vs {vb}");
                let scale = jb.amax().max(1e-300);
                for k in 0..NL {
                    assert!(
                        (ja[k] - jb[k]).abs() <= 1e-9 * (jb[k].abs() + 1e-3 * scale),
                        "trial {trial} view {i} {ra:?} col {k}: {} vs {}",
                        ja[k],
                        jb[k]
                    );
                }
                checked += 1;
            }
        }
    }
    // every trial gave rows (else the check would be vacuous)
    assert!(checked >= 12 * n * 2, "{checked}");
}

#[test]
fn analytic_division_jacobian_matches_autodiff() {
    let scale = 640.0;
    for tied in [false, true] {
        for (l1, l2) in [(6.15e-7, 1.6e-13), (-1.2e-6, 3e-13)] {
            let cam = [
                850.0,
                845.0,
                0.3,
                512.0,
                384.0,
                l1 * scale * scale,
                l2 * scale.powi(4),
                509.0,
                380.0,
                0.0,
            ];
            let p = Vector3::new(80.0, -45.0, 400.0);
            let (x, jc, jp) = division_project_jac(&cam, tied, scale, &p).unwrap();
            let cd: Vec<DualSVec64<13>> = (0..10)
                .map(|k| DualSVec64::from_re(cam[k]).derivative(k))
                .collect();
            let pd = [0, 1, 2].map(|k| DualSVec64::<13>::from_re(p[k]).derivative(10 + k));
            let xd = project_generic(&cd, ModelKind::Division, tied, scale, pd).unwrap();
            for r in 0..2 {
                assert!((xd[r].re - x[r]).abs() < 1e-9);
                let j = jac(&xd[r]);
                for k in 0..10 {
                    assert!(
                        (j[k] - jc[(r, k)]).abs() < 1e-7 * (1.0 + j[k].abs()),
                        "tied {tied} r {r} k {k}: {} vs {}",
                        j[k],
                        jc[(r, k)]
                    );
                }
                for k in 0..3 {
                    assert!((j[10 + k] - jp[(r, k)]).abs() < 1e-7 * (1.0 + j[10 + k].abs()));
                }
            }
        }
    }
}
