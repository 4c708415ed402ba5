//! Structured fuzzing of `lrfcal::calibrate`: a clean simulated 12-view Table-2 set, damaged by
//! the fuzz bytes (corners moved / set to NaN, inf, huge; corners dropped; views duplicated or
//! removed; ranges and spots corrupted; board size changed). Random JSON rarely gets past the
//! validation, this reaches the linear stages and the refinement.
#![no_main]
use libfuzzer_sys::fuzz_target;
use lrfcal::sim::{Noise, Rig};
use lrfcal::{Observations, Options};
use std::sync::OnceLock;

fn base() -> &'static Observations {
    static OBS: OnceLock<Observations> = OnceLock::new();
    OBS.get_or_init(|| {
        let noise = Noise {
            corner_px: 0.2,
            spot_px: 0.2,
            range_mm: 1.0,
        };
        let mut rig = Rig::table2();
        rig.board.cols = 6;
        rig.board.rows = 5;
        rig.simulate(12, noise, 7, false)
            .map(|(o, _)| o)
            .unwrap_or_else(|| std::process::abort())
    })
}

fn value(b: u8, c: u8) -> f64 {
    match b % 8 {
        0 => f64::NAN,
        1 => f64::INFINITY,
        2 => -f64::INFINITY,
        3 => 0.0,
        4 => -(c as f64),
        5 => 1e12,
        6 => c as f64 * 0.25,
        _ => c as f64 * 40.0,
    }
}

fuzz_target!(|data: &[u8]| {
    let mut obs = base().clone();
    let mut opts = Options {
        max_iter: 30,
        ..Options::default()
    };
    for op in data.chunks_exact(4) {
        let (k, a, b, c) = (op[0], op[1] as usize, op[2], op[3]);
        let nv = obs.views.len();
        if nv == 0 {
            break;
        }
        let v = a % nv;
        match k % 12 {
            0 => {
                let n = obs.views[v].corners.len().max(1);
                if let Some(p) = obs.views[v]
                    .corners
                    .get_mut(c as usize % n)
                    .and_then(|p| p.as_mut())
                {
                    p[(b & 1) as usize] = value(b >> 1, c);
                }
            }
            1 => {
                let n = obs.views[v].corners.len().max(1);
                if let Some(p) = obs.views[v].corners.get_mut(c as usize % n) {
                    *p = None;
                }
            }
            2 => obs.views[v].range_mm = Some(value(b, c)),
            3 => obs.views[v].range_mm = None,
            4 => obs.views[v].laser_px = Some([value(b, c), value(c, b)]),
            5 => obs.views[v].laser_px = None,
            6 => {
                let d = obs.views[v].clone();
                obs.views.push(d);
            }
            7 => {
                obs.views.remove(v);
            }
            8 => obs.board.square_mm = value(b, c),
            9 => {
                // shift every corner of the view by whole squares (a mislabelled grid)
                let cols = obs.board.cols.max(1);
                let shift = (b as usize % 3) + 1;
                let cs = &mut obs.views[v].corners;
                let old = cs.clone();
                for (i, p) in cs.iter_mut().enumerate() {
                    let (r, col) = (i / cols, i % cols);
                    *p = if col + shift < cols {
                        old[r * cols + col + shift]
                    } else {
                        None
                    };
                }
            }
            10 => {
                // move a corner by up to +-64 px
                let n = obs.views[v].corners.len().max(1);
                if let Some(p) = obs.views[v]
                    .corners
                    .get_mut(c as usize % n)
                    .and_then(|p| p.as_mut())
                {
                    p[(b & 1) as usize] += (b as f64 - 128.0) * 0.5;
                }
            }
            _ => match b % 6 {
                0 => opts.huber = Some(1.0 + c as f64 * 0.1),
                1 => opts.reject_outliers = !opts.reject_outliers,
                2 => opts.model.kind = lrfcal::camera::ModelKind::Brown,
                3 => opts.cost = lrfcal::calib::CostKind::Paper,
                4 => opts.linear_only = !opts.linear_only,
                _ => obs.image_size[(c & 1) as usize] = c as u32 * 8,
            },
        }
    }
    if let Ok(cal) = lrfcal::calibrate(&obs, &opts) {
        let _ = cal.summary();
    }
});
