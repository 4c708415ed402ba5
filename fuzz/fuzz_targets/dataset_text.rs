//! The dataset folder's text files: `board.toml` and `ranges.csv` (first byte picks the parser),
//! and an observation file through the dataset layer's validating reader's parser path.
#![no_main]
use libfuzzer_sys::fuzz_target;
use std::path::Path;

fuzz_target!(|data: &[u8]| {
    let Some((&sel, rest)) = data.split_first() else {
        return;
    };
    let Ok(text) = std::str::from_utf8(rest) else {
        return;
    };
    match sel % 2 {
        0 => {
            if let Ok(b) = lrfcal::io::parse_board_toml(text, Path::new("board.toml")) {
                let _ = b.points();
            }
        }
        _ => {
            let _ = lrfcal::io::parse_ranges_csv(text, Path::new("ranges.csv"));
        }
    }
});
