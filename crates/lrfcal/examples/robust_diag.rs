//! Diagnostics of the outlier tests on clean simulated sets of a `study robust` rig (issue 13):
//! the p-values of every range / spot test with nothing set aside (`reject_outliers = false`)
//! should be uniform; the estimated noise per group against the truth; why good data are set
//! aside with default options.
//! `cargo run --release -p lrfcal --example robust_diag -- RIG TRIALS [drops]`
use lrfcal::sim::quantise_ranges;

#[path = "common/robust_rig.rs"]
mod robust_rig;

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let rig = robust_rig::rig_arg(&a);
    let trials: usize = a.get(2).and_then(|s| s.parse().ok()).unwrap_or(50);
    let drops = a.get(3).is_some_and(|s| s == "drops");
    let (r, noise, invisible, quantum) = rig.setup();
    if a.get(3).is_some_and(|s| s == "study") {
        // the study with RANGE_SIGMA=mm imposed, PLANT=1 planted outliers, KEEP=1 no rejection,
        // START=0 the robust range start of an invisible beam off (`Options::robust_range_start`,
        // on by default)
        let env = |k: &str| std::env::var(k).ok();
        let mut options = lrfcal::Options::default();
        if let Some(s) = env("RANGE_SIGMA").and_then(|s| s.parse().ok()) {
            options.sigma_range_mm = s;
            options.estimate_range_noise = false;
        }
        options.reject_outliers = env("KEEP").is_none();
        if env("START").is_some_and(|s| s == "0") {
            options.robust_range_start = false;
        }
        let cfg = robust_rig::config(rig, trials, env("PLANT").is_some(), options);
        // ORACLE=1: the planted data left out instead (a perfect rejection)
        let oracle = env("ORACLE").is_some();
        println!(
            "{}",
            lrfcal::study::robust::run_with(&cfg, oracle).0.table()
        );
        return;
    }
    if a.get(3).is_some_and(|s| s == "factors") {
        factors(rig, trials, noise, quantum);
        return;
    }
    if a.get(3).is_some_and(|s| s == "planeres") {
        // the board poses of a camera-only calibration against the true beam and range: the
        // plane residual n.(t - o - r d) that the pose error alone makes, RMS by distance
        let opts = lrfcal::Options {
            camera_only: true,
            ..Default::default()
        };
        let cfg = robust_rig::config(rig, 1, false, opts.clone());
        let mut bins = [(0.0, 0usize); 5];
        for t in 0..trials {
            let seed = lrfcal::study::trial_seed(1, rig as usize, t);
            let Some(set) = lrfcal::study::robust::planted_set(&cfg, seed) else {
                continue;
            };
            let Ok(cal) = lrfcal::calibrate(&set.obs, &opts) else {
                continue;
            };
            let b = &set.truth.beam;
            let fz =
                (cal.camera().intrinsics.fu - set.truth.camera.intrinsics.fu) / cal.uncertainty.fx;
            println!(
                "trial {t}: fx {:.1} +- {:.1} (truth {:.1}, z {fz:.1})",
                cal.camera().intrinsics.fu,
                cal.uncertainty.fx,
                set.truth.camera.intrinsics.fu
            );
            for (i, v) in cal.views.iter().enumerate() {
                let Some(pose) = &v.pose else { continue };
                let n = nalgebra::Vector3::new(
                    pose.rotation[0][2],
                    pose.rotation[1][2],
                    pose.rotation[2][2],
                );
                let tv = nalgebra::Vector3::from(pose.translation);
                let r = set.truth.ranges_mm[i];
                let e = n.dot(&(tv - b.origin - b.direction * r));
                let tp = &set.truth.poses[i];
                let nt =
                    nalgebra::Vector3::new(tp.rotation[0][2], tp.rotation[1][2], tp.rotation[2][2]);
                let tt = nalgebra::Vector3::from(tp.translation);
                let et = nt.dot(&(tt - b.origin - b.direction * r));
                let k = ((r / 1000.0) as usize).min(4);
                if t < 2 && std::env::var_os("VERBOSE").is_some() {
                    println!("t {t} v {i} r {r:.0} e {e:.1} e_truth_pose {et:.2} dt {:.1} dn {:.4} fx {:.1} vs {:.1}", (tv - tt).norm(), (n - nt).norm(), cal.camera().intrinsics.fu, set.truth.camera.intrinsics.fu);
                }
                bins[k].0 += e * e;
                bins[k].1 += 1;
            }
        }
        for (k, (ss, c)) in bins.iter().enumerate() {
            println!(
                "{k}-{} m: n {c} rms plane residual {:.1} mm",
                k + 1,
                (ss / (*c).max(1) as f64).sqrt()
            );
        }
        return;
    }
    if a.get(3).is_some_and(|s| s == "gooddrops") {
        // clean sets: every good range set aside, its stage (warning) and its final test,
        // with the start on (the default) and whether the run with the start off drops it too
        // DEGEN=1: also the trials whose result is not determined (`allow_degenerate`)
        let on = lrfcal::Options {
            robust_range_start: true,
            allow_degenerate: std::env::var_os("DEGEN").is_some(),
            ..lrfcal::Options::default()
        };
        let off = lrfcal::Options {
            robust_range_start: false,
            ..on.clone()
        };
        let cfg = robust_rig::config(rig, 1, false, on.clone());
        let (mut tot, mut dropped, mut also_off) = (0, 0, 0);
        let first: usize = a.get(4).and_then(|s| s.parse().ok()).unwrap_or(0);
        for t in first..trials {
            let seed = lrfcal::study::trial_seed(1, rig as usize, t);
            let Some(set) = lrfcal::study::robust::planted_set(&cfg, seed) else {
                continue;
            };
            let Ok(cal) = lrfcal::calibrate(&set.obs, &on) else {
                continue;
            };
            if std::env::var_os("LRFCAL_TRACE_START").is_some() {
                for (i, v) in set.obs.views.iter().enumerate() {
                    eprintln!(
                        "view {i} r {:?} err {:.1}",
                        v.range_mm,
                        v.range_mm.unwrap_or(0.0) - set.truth.ranges_mm[i]
                    );
                }
            }
            let cal_off = lrfcal::calibrate(&set.obs, &off).ok();
            if cal.status != "ok" || cal_off.as_ref().is_some_and(|c| c.status != "ok") {
                let or = |c: &lrfcal::Calibration| {
                    c.laser.as_ref().map_or(String::new(), |l| {
                        format!("origin {:.0?} dir {:.3?}", l.origin, l.direction)
                    })
                };
                println!(
                    "trial {t:3} status: start {} {} | start off {} {}",
                    cal.status,
                    or(&cal),
                    cal_off.as_ref().map_or("failed", |c| c.status.as_str()),
                    cal_off.as_ref().map_or(String::new(), or)
                );
                if std::env::var_os("WARN").is_some() {
                    for w in &cal.warnings {
                        println!("   start on: {}", w.message);
                    }
                }
            }
            let rn = |c: &lrfcal::Calibration| {
                c.metrics
                    .noise
                    .as_ref()
                    .and_then(|n| n.range_mm.as_ref())
                    .map_or(String::new(), |l| {
                        format!(
                            "{:.2} mm ({}, r {:.1}, n {})",
                            l.value, l.source, l.redundancy, l.n
                        )
                    })
            };
            if cal.status != "ok"
                || cal
                    .views
                    .iter()
                    .any(|v| v.range_mm.is_some() && !v.range_used)
            {
                println!(
                    "trial {t:3} range noise: start {} | start off {}",
                    rn(&cal),
                    cal_off.as_ref().map_or(String::new(), rn)
                );
            }
            for (i, v) in cal.views.iter().enumerate() {
                let Some(r) = set.obs.views[i].range_mm else {
                    continue;
                };
                tot += 1;
                if v.range_used {
                    continue;
                }
                dropped += 1;
                let off_drop = cal_off.as_ref().is_some_and(|c| !c.views[i].range_used);
                also_off += usize::from(off_drop);
                let why: Vec<&str> = cal
                    .warnings
                    .iter()
                    .filter(|w| w.view.as_deref() == Some(set.obs.views[i].name.as_str()))
                    .map(|w| w.message.as_str())
                    .collect();
                let err = r - set.truth.ranges_mm[i];
                let tt = v.range_test.as_ref();
                println!(
                    "trial {t:3} view {i:2} r {r:6.0} err {err:6.1} F {:7.2} crit {:6.2} red {:.3} off-dropped {} | {}",
                    tt.map_or(f64::NAN, |t| t.statistic),
                    tt.map_or(f64::NAN, |t| t.critical),
                    tt.map_or(f64::NAN, |t| t.redundancy),
                    u8::from(off_drop),
                    why.join(" / ")
                );
            }
        }
        println!("good ranges {tot}, set aside {dropped} ({:.2} %), of them also with the start off {also_off}", 100.0 * dropped as f64 / tot.max(1) as f64);
        return;
    }
    if a.get(3).is_some_and(|s| s == "one") {
        // one planted set (trial TRIALS): warnings, noise, every range test
        let cfg = robust_rig::config(rig, 1, true, lrfcal::Options::default());
        let seed = lrfcal::study::trial_seed(1, rig as usize, trials);
        let Some(set) = lrfcal::study::robust::planted_set(&cfg, seed) else {
            return;
        };
        let cal = match lrfcal::calibrate(&set.obs, &cfg.options) {
            Ok(c) => c,
            Err(e) => {
                println!("{e}");
                return;
            }
        };
        for w in &cal.warnings {
            println!("{w}");
        }
        println!("{:?}", cal.metrics.noise);
        for (i, v) in cal.views.iter().enumerate() {
            let off = set.obs.views[i].range_mm.unwrap_or(0.0) - set.truth.ranges_mm[i];
            if let Some(t) = &v.range_test {
                println!(
                    "{i:2} planted {} off {off:8.1} used {} w {:7.2} F {:9.2} crit {:9.2} dof {:6.2} red {:.3} testable {}",
                    u8::from(set.bad_range[i]), u8::from(v.range_used), t.standardized, t.statistic, t.critical, t.dof[1], t.redundancy, t.testable
                );
            }
        }
        return;
    }
    if a.get(3).is_some_and(|s| s == "eff") {
        // clean efficiency per trial: error / bound per group, median, the worst trials' share
        // of the summed error, and whether the distortion centre fell back to tied
        let mut options = lrfcal::Options::default();
        if let Some(s) = std::env::var("RANGE_SIGMA")
            .ok()
            .and_then(|s| s.parse().ok())
        {
            options.sigma_range_mm = s;
            options.estimate_range_noise = false;
        }
        let cfg = robust_rig::config(rig, trials, false, options.clone());
        let (sum, recs) = lrfcal::study::robust::run(&cfg);
        println!("{}", sum.table());
        for (g, name) in lrfcal::study::robust::GROUPS.iter().enumerate() {
            let ok: Vec<_> = recs.iter().filter(|t| t.ok).collect();
            let mut r: Vec<(f64, usize)> = ok
                .iter()
                .enumerate()
                .map(|(k, t)| (t.errors[g] / t.bound[g], k))
                .collect();
            r.sort_by(|x, y| x.0.total_cmp(&y.0));
            let tot: f64 = ok.iter().map(|t| t.errors[g]).sum();
            let worst10: f64 = r
                .iter()
                .rev()
                .take(ok.len() / 10)
                .map(|x| ok[x.1].errors[g])
                .sum();
            let med = r.get(r.len() / 2).map_or(f64::NAN, |x| x.0);
            let top: Vec<String> = r
                .iter()
                .rev()
                .take(5)
                .map(|x| format!("{:.2}", x.0))
                .collect();
            println!(
                "{name}: median err/bound {med:.2} (a Gaussian: 0.85-0.95), worst 10 % of trials carry {:.0} % of the error; largest {top:?}",
                100.0 * worst10 / tot
            );
        }
        let mut fell = 0;
        for t in 0..trials {
            let seed = lrfcal::study::trial_seed(1, rig as usize, t);
            if let Some(set) = lrfcal::study::robust::planted_set(&cfg, seed) {
                if let Ok(c) = lrfcal::calibrate(&set.obs, &options) {
                    if let Some(w) = c.warnings.iter().find(|w| w.message.contains("Fell back")) {
                        if fell < 3 {
                            println!("trial {t}: {}", w.message);
                        }
                        fell += 1;
                    }
                }
            }
        }
        println!("distortion centre fell back to tied in {fell} of {trials} trials");
        return;
    }
    if a.get(3).is_some_and(|s| s == "loo") {
        loo(&r, noise, invisible, quantum, trials, rig as usize);
        return;
    }
    let mut pr = Vec::new();
    let mut ps = Vec::new();
    let (mut untestable_r, mut n_r) = (0usize, 0usize);
    let mut sig = [Vec::new(), Vec::new(), Vec::new()];
    let mut red = [Vec::new(), Vec::new(), Vec::new()];
    let mut leverage = Vec::new();
    for t in 0..trials {
        let seed = lrfcal::study::trial_seed(1, rig as usize, t);
        let Some((mut obs, _truth)) = r.simulate(12, noise, seed, invisible) else {
            continue;
        };
        quantise_ranges(&mut obs, quantum);
        let opts = lrfcal::Options {
            reject_outliers: drops,
            allow_degenerate: true,
            ..Default::default()
        };
        let cal = match lrfcal::calibrate(&obs, &opts) {
            Ok(c) => c,
            Err(e) => {
                println!("trial {t}: {e}");
                continue;
            }
        };
        if std::env::var_os("VERBOSE").is_some() {
            if let Some(l) = cal.metrics.noise.as_ref().and_then(|n| n.range_mm.as_ref()) {
                println!(
                    "trial {t}: range sigma {:.3} ({}, r {:.2}, n {})",
                    l.value, l.source, l.redundancy, l.n
                );
            }
        }
        if let Some(nr) = &cal.metrics.noise {
            for (k, l) in [&nr.corner_px, &nr.spot_px, &nr.range_mm]
                .iter()
                .enumerate()
            {
                if let Some(l) = l {
                    sig[k].push(l.value);
                    red[k].push(l.redundancy);
                }
            }
        }
        for v in &cal.views {
            if v.range_mm.is_some() {
                n_r += 1;
                match &v.range_test {
                    Some(tt) if tt.in_fit && !tt.testable => untestable_r += 1,
                    Some(tt) if tt.in_fit => {
                        pr.push(tt.p_value);
                        leverage.push(1.0 - tt.redundancy);
                    }
                    Some(_) => {}
                    None => untestable_r += 1,
                }
            }
            if let Some(tt) = &v.spot_test {
                if tt.in_fit && tt.testable {
                    ps.push(tt.p_value);
                }
            }
        }
        if drops {
            for w in &cal.warnings {
                if w.message.contains("not used") || w.message.contains("set aside") {
                    println!("trial {t}: {w}");
                }
            }
        }
    }
    let hist = |name: &str, p: &[f64]| {
        let n = p.len().max(1) as f64;
        let mut b = [0usize; 10];
        for &x in p {
            b[((x * 10.0) as usize).min(9)] += 1;
        }
        let lo = |c: f64| p.iter().filter(|&&x| x < c).count() as f64 / n;
        println!(
            "{name}: n {} deciles {:?}  P(p<1e-3) {:.4}  P(p<1e-2) {:.4}  P(p<0.05) {:.4}",
            p.len(),
            b,
            lo(1e-3),
            lo(1e-2),
            lo(0.05)
        );
    };
    hist("range p", &pr);
    hist("spot p", &ps);
    println!("ranges {n_r}, untestable {untestable_r}");
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
    let eff_r = (noise.range_mm.powi(2) + quantum * quantum / 12.0).sqrt();
    for (k, (name, truth)) in [
        ("corner px", noise.corner_px),
        ("spot px", noise.spot_px),
        ("range mm", eff_r),
    ]
    .iter()
    .enumerate()
    {
        let rms = (sig[k].iter().map(|x| x * x).sum::<f64>() / sig[k].len().max(1) as f64).sqrt();
        println!(
            "{name}: truth {truth:.3}, mean est {:.3}, rms est {rms:.3}, mean redundancy {:.2}",
            mean(&sig[k]),
            mean(&red[k])
        );
    }
    leverage.sort_by(|a, b| a.total_cmp(b));
    if !leverage.is_empty() {
        let q = |f: f64| leverage[((leverage.len() - 1) as f64 * f) as usize];
        println!(
            "range leverage h_ii: min {:.3} q25 {:.3} median {:.3} q75 {:.3} max {:.3}",
            q(0.0),
            q(0.25),
            q(0.5),
            q(0.75),
            q(1.0)
        );
    }
}

/// Brute-force leave-one-out of every range of one set (noise given, nothing rejected): the
/// prediction residual of the fit without range i against `e_i / (1 - h_ii)` of the full fit.
fn loo(
    r: &lrfcal::sim::Rig,
    noise: lrfcal::sim::Noise,
    invisible: bool,
    q: f64,
    t: usize,
    p: usize,
) {
    let seed = lrfcal::study::trial_seed(1, p, t);
    let Some((mut obs, _)) = r.simulate(12, noise, seed, invisible) else {
        return;
    };
    quantise_ranges(&mut obs, q);
    let opts = lrfcal::Options {
        reject_outliers: false,
        allow_degenerate: true,
        range_model_auto: false,
        estimate_range_noise: false,
        sigma_range_mm: (noise.range_mm.powi(2) + q * q / 12.0).sqrt(),
        ..Default::default()
    };
    let Ok(full) = lrfcal::calibrate(&obs, &opts) else {
        println!("full fit failed");
        return;
    };
    println!("view  e_full  1-h_ii  e_full/(1-h)  e_loo(brute)  ratio");
    for i in 0..obs.views.len() {
        let v = &full.views[i];
        let (Some(e), Some(tt)) = (v.range_residual_mm, &v.range_test) else {
            continue;
        };
        let mut o2 = obs.clone();
        let meas = o2.views[i].range_mm.take().unwrap_or(f64::NAN);
        let Ok(c2) = lrfcal::calibrate(&o2, &opts) else {
            continue;
        };
        let (Some(b), Some(pose)) = (c2.beam(), &c2.views[i].pose) else {
            continue;
        };
        let n = nalgebra::Vector3::new(
            pose.rotation[0][2],
            pose.rotation[1][2],
            pose.rotation[2][2],
        );
        let tv = nalgebra::Vector3::from(pose.translation);
        let rho = n.dot(&(tv - b.origin)) / n.dot(&b.direction);
        let e_loo = meas - rho;
        let pred = e / tt.redundancy;
        println!(
            "{i:4} {e:8.3} {:7.4} {pred:12.3} {e_loo:12.3} {:7.3}",
            tt.redundancy,
            pred / e_loo
        );
    }
}

/// Clean-set efficiency, one factor at a time (issue 13 item 1): the default, then the default
/// with one step replaced by its oracle (range model none as in the bound, range noise given,
/// robust start off, nothing rejected), then all of them. Per variant and group: mean error /
/// mean bound (the study's ratio), the median of the per-trial ratio, the mean ratio without
/// the 3 worst trials, and the mean ratio split by whether auto chose a scale and whether the
/// free distortion centre fell back to tied. `VARIANTS=0,2` runs a subset.
fn factors(
    rig: lrfcal::study::robust::RobustRig,
    trials: usize,
    noise: lrfcal::sim::Noise,
    q: f64,
) {
    let eff = (noise.range_mm.powi(2) + q * q / 12.0).sqrt();
    let d = lrfcal::Options::default;
    let given = |o: lrfcal::Options| lrfcal::Options {
        estimate_range_noise: false,
        sigma_range_mm: eff,
        ..o
    };
    let none = |o: lrfcal::Options| lrfcal::Options {
        range_model_auto: false,
        ..o
    };
    let off = |o: lrfcal::Options| lrfcal::Options {
        robust_range_start: false,
        ..o
    };
    let keep = |o: lrfcal::Options| lrfcal::Options {
        reject_outliers: false,
        ..o
    };
    let variants: Vec<(&str, lrfcal::Options)> = vec![
        ("default", d()),
        ("range model none", none(d())),
        ("range noise given", given(d())),
        ("start off", off(d())),
        ("nothing rejected", keep(d())),
        ("none + given", none(given(d()))),
        ("all four", keep(off(none(given(d()))))),
        ("given + start off", off(given(d()))),
        ("given + nothing rejected", keep(given(d()))),
        ("estimated, start off, nothing rejected", keep(off(d()))),
    ];
    let pick: Option<Vec<usize>> = std::env::var("VARIANTS")
        .ok()
        .map(|s| s.split(',').filter_map(|x| x.parse().ok()).collect());
    for (k, (name, opts)) in variants.into_iter().enumerate() {
        if pick.as_ref().is_some_and(|p| !p.contains(&k)) {
            continue;
        }
        let cfg = robust_rig::config(rig, trials, false, opts);
        let (sum, recs) = lrfcal::study::robust::run(&cfg);
        let ok: Vec<_> = recs.iter().filter(|t| t.ok).collect();
        let pct = |f: &dyn Fn(&&lrfcal::study::robust::RobustTrial) -> bool| {
            100.0 * ok.iter().filter(|t| f(t)).count() as f64 / ok.len().max(1) as f64
        };
        println!(
            "== {name}: {} ok of {trials}, good dropped {:.2} %, scale chosen {:.0} %, centre tied {:.0} %, range sigma mean {:.2} mm",
            ok.len(),
            sum.good_ranges_dropped_pct,
            pct(&|t| t.range_scale_chosen),
            pct(&|t| t.centre_tied),
            sum.mean_range_sigma_mm
        );
        let ratio = |sel: &dyn Fn(&&&lrfcal::study::robust::RobustTrial) -> bool, g: usize| {
            let s: Vec<_> = ok.iter().filter(|t| sel(t)).collect();
            let e: f64 = s.iter().map(|t| t.errors[g]).sum();
            let b: f64 = s.iter().map(|t| t.bound[g]).sum();
            (e / b, s.len())
        };
        if std::env::var_os("WORST").is_some() {
            // the 6 trials of the largest summed origin + focal ratio
            let mut w: Vec<(usize, &lrfcal::study::robust::RobustTrial)> =
                recs.iter().enumerate().filter(|t| t.1.ok).collect();
            let score = |t: &lrfcal::study::robust::RobustTrial| {
                t.errors[0] / t.bound[0] + t.errors[2] / t.bound[2]
            };
            w.sort_by(|x, y| score(y.1).total_cmp(&score(x.1)));
            for (i, t) in w.iter().take(6) {
                println!(
                    "  trial {i:3}: origin {:.2} dir {:.2} focal {:.2}, good dropped {}, range sigma {:.2}, tied {}",
                    t.errors[0] / t.bound[0],
                    t.errors[1] / t.bound[1],
                    t.errors[2] / t.bound[2],
                    t.good_ranges_dropped,
                    t.range_sigma_mm.unwrap_or(f64::NAN),
                    u8::from(t.centre_tied)
                );
            }
        }
        for (g, gname) in lrfcal::study::robust::GROUPS.iter().enumerate().take(3) {
            let mut r: Vec<f64> = ok.iter().map(|t| t.errors[g] / t.bound[g]).collect();
            r.sort_by(f64::total_cmp);
            let med = r.get(r.len() / 2).copied().unwrap_or(f64::NAN);
            let mut by: Vec<(f64, f64)> = ok
                .iter()
                .map(|t| (t.errors[g] / t.bound[g], t.bound[g]))
                .collect();
            by.sort_by(|x, y| x.0.total_cmp(&y.0));
            let keep = by.len().saturating_sub(3);
            let trim = by[..keep].iter().map(|x| x.0 * x.1).sum::<f64>()
                / by[..keep].iter().map(|x| x.1).sum::<f64>();
            let (sc, nsc) = ratio(&|t| t.range_scale_chosen, g);
            let (ns, nns) = ratio(&|t| !t.range_scale_chosen, g);
            let (ct, nct) = ratio(&|t| t.centre_tied, g);
            let (cf, ncf) = ratio(&|t| !t.centre_tied, g);
            println!(
                "  {gname:<16} mean {:.2}  median {med:.2}  w/o worst 3 {trim:.2} | scale {sc:.2} ({nsc}) none {ns:.2} ({nns}) | tied {ct:.2} ({nct}) free {cf:.2} ({ncf})",
                sum.ratio[g]
            );
        }
    }
}
