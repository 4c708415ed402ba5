//! Tests of [`super`]: the datum tests (their tails, the tau and studentized tests, serde).
use super::*;

#[test]
fn a_test_with_an_infinite_dof_survives_a_json_round_trip() {
    let t = DatumTest {
        standardized: 1.5,
        statistic: 2.25,
        critical: 10.8,
        dof: [1.0, f64::INFINITY],
        p_value: 0.13,
        redundancy: 0.4,
        in_fit: true,
        testable: true,
    };
    let j = serde_json::to_string(&t).unwrap();
    assert!(j.contains("[1.0,null]"), "{j}");
    let back: DatumTest = serde_json::from_str(&j).unwrap();
    assert_eq!(back, t);
}

#[test]
fn f_and_chi2_tails_match_known_values() {
    // chi-square(1) at 3.29^2: two-sided normal 0.1 %
    assert!((f_sf(3.2905f64.powi(2), 1.0, f64::INFINITY) - 1e-3).abs() < 2e-6);
    // chi-square(2) / 2 at -ln(1e-3)
    assert!((f_sf(-(1e-3f64).ln(), 2.0, f64::INFINITY) - 1e-3).abs() < 1e-9);
    // F(2, m) has a closed-form tail: (1 + 2x/m)^(-m/2)
    let (x, m) = (3.7f64, 9.0f64);
    assert!((f_sf(x, 2.0, m) - (1.0 + 2.0 * x / m).powf(-m / 2.0)).abs() < 1e-9);
    // t(10) two-sided 0.1 % critical value 4.587 -> F(1, 10) = 21.04
    assert!((f_crit(1e-3, 1.0, 10.0).sqrt() - 4.587).abs() < 2e-3);
    // large dof approaches chi-square
    assert!((f_crit(1e-3, 1.0, 1e6).sqrt() - 3.2905).abs() < 2e-3);
}

#[test]
fn externally_studentized_test_flags_a_gross_error_in_a_small_group() {
    // a residual of nearly all of the group's sum of squares (r = 8): internal w^2 near r
    let t = test_datum(&[2.7], &[[0.1, 0.0], [0.0, 0.0]], true, 8.0, true, 1e-3).unwrap();
    assert!(!t.passes(), "{t:?}");
    let t = test_datum(&[1.0], &[[0.1, 0.0], [0.0, 0.0]], true, 8.0, true, 1e-3).unwrap();
    assert!(t.passes(), "{t:?}");
}

/// One variance group of `n` scalar rows with the exact hat `H = A (A^T A)^-1 A^T` (no
/// other group): the leave-one-out downdate must give the single-group tau test
/// `T (r - 1) / (r - T) ~ F(1, r - 1)` with `r = n - u` (idempotent `I - H`), and a gross
/// error must fail while the others pass.
#[test]
fn group_test_reduces_to_the_single_group_tau_test() {
    let (n, u) = (12usize, 4usize);
    let a = DMatrix::from_fn(n, NG, |i, k| {
        if k < u {
            // distinct frequencies: independent columns (a constant, then sines)
            if k == 0 {
                1.0
            } else {
                ((i + 1) as f64 * (0.3 + 0.41 * k as f64)).sin()
            }
        } else {
            0.0
        }
    });
    let au = a.columns(0, u).into_owned();
    let inv = (au.transpose() * &au).try_inverse().unwrap();
    let mut cov = DMatrix::zeros(NG, NG);
    cov.view_mut((0, 0), (u, u)).copy_from(&inv);
    let h = &au * &inv * au.transpose();
    // residuals e = (I - H) y of some data with one gross error
    let y = DVector::from_fn(n, |i, _| {
        ((i * 13) as f64 * 0.71).cos() + if i == 5 { 25.0 } else { 0.0 }
    });
    let e = (DMatrix::identity(n, n) - &h) * &y;
    let hat = LaserHat {
        spot: vec![None; n],
        range: (0..n).map(|i| Some((e[i], h[(i, i)]))).collect(),
        cov,
        rows: (0..n)
            .map(|i| HatRow {
                view: i,
                kind: 2,
                a: SVector::<f64, NG>::from_fn(|k, _| a[(i, k)]),
                jp: SVector::zeros(),
                cjp: SVector::zeros(),
            })
            .collect(),
    };
    let t = group_tests(&hat, &[2], &vec![true; n], Reference::Estimated, 1e-3, None);
    let r = (n - u) as f64;
    let s2 = e.norm_squared() / r;
    for (i, ti) in t.iter().enumerate() {
        let ti = ti.as_ref().unwrap();
        let tt = e[i] * e[i] / (1.0 - h[(i, i)]) / s2;
        let want = tt * (r - 1.0) / (r - tt);
        assert!(
            (ti.statistic - want).abs() < 1e-6 * want.max(1.0),
            "{i}: {} vs {want}",
            ti.statistic
        );
        assert!((ti.dof[1] - (r - 1.0)).abs() < 1e-9, "{:?}", ti.dof);
        assert_eq!(ti.passes(), i != 5, "{i}: {ti:?}");
    }
}
