//! Observation JSON -> `lrfcal::calibrate`. Bounded so that each input stays fast: inputs with more
//! than 50 views, boards of more than 400 corners or images larger than 8192 px are skipped.
#![no_main]
use libfuzzer_sys::fuzz_target;
use lrfcal::{Observations, Options};

fuzz_target!(|data: &[u8]| {
    let Ok(obs) = serde_json::from_slice::<Observations>(data) else {
        return;
    };
    if obs.views.len() > 50
        || obs.board.cols.saturating_mul(obs.board.rows) > 400
        || obs
            .views
            .iter()
            .any(|v| v.corners.len() > 400 || v.scan_points.len() > 1000)
        || obs.image_size[0] > 8192
        || obs.image_size[1] > 8192
    {
        return;
    }
    let opts = Options {
        max_iter: 30,
        ..Options::default()
    };
    if let Ok(cal) = lrfcal::calibrate(&obs, &opts) {
        let _ = cal.summary();
        let _ = serde_json::to_string(&cal);
    }
});
