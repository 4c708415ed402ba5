//! The null distribution of the spot decision (issue 15): spot-free renders of BOTH renderers,
//! `sim::render::variation` (the study's conditions, half with glare, a quarter with a saturated
//! object, counted apart from the clean ones; red / green colour images and mono) and `sim::render` (the detector's own: blur
//! 0.3-1.5 px, noise 1-4 levels, vignetting 0-40 %, white albedo 0.6-0.95, black 0.03-0.2,
//! colour), each detected with `--laser visible` (the best candidate reported whatever its score)
//! and the colour image's spot colour `auto`:
//! `cargo run --release -p lrfcal --example spot_null -- [N_PER_RENDERER] [SEED]`.
//!
//! Per renderer and camera: renders with a board, renders with a candidate, and how many
//! candidates pass the decision's score threshold `spot::threshold(alpha, cells, channels)` at
//! the false-alarm rates alpha = 0.5, 0.1, 0.01, 1e-4 per image (before the colour and size
//! checks of `--laser auto`): a calibrated test passes at most about alpha N of them (the
//! Bonferroni count over every searched 2x2 block makes it conservative), then the largest
//! margin `score - threshold(1e-4)`. The last column: what `--laser auto` reports (false spots).
use lrfcal::detect::{
    detect_image_with, spot_threshold, ChessboardDetector, LaserMode, SpotColor, SpotParams,
};
use lrfcal::sim::render::variation::{render_variation, spot_free_case, VarColour};
use lrfcal::sim::render::{render, RenderOptions};
use lrfcal::sim::Rig;
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;

const ALPHAS: [f64; 4] = [0.5, 0.1, 0.01, 1e-4];

#[derive(Default)]
struct Tally {
    boards: usize,
    cands: usize,
    pass: [usize; 4],
    max_margin: f64,
    reported: usize,
}

impl Tally {
    fn add(&mut self, img: &image::RgbImage, rig: &Rig, det: &ChessboardDetector, what: &str) {
        let gray = img.pixels().all(|p| p[0] == p[1] && p[1] == p[2]);
        // colour images: red then green (2 channels), as `--spot-color auto`
        let nch = if gray { 1 } else { 2 };
        let params = SpotParams {
            color: SpotColor::Auto,
            ..SpotParams::default()
        };
        let Ok(d) = detect_image_with(img, &rig.board, LaserMode::Visible, true, det, &params)
        else {
            return;
        };
        self.boards += 1;
        if let Some(s) = d.spot {
            self.cands += 1;
            for (k, &a) in ALPHAS.iter().enumerate() {
                if s.score >= spot_threshold(a, s.cells, nch) {
                    self.pass[k] += 1;
                }
            }
            let m = s.score - spot_threshold(1e-4, s.cells, nch);
            if m >= 0.0 || s.lr_z >= s.score - m {
                eprintln!(
                    "  {what}: score or lr_z passes 1e-4: score {:.1} (threshold {:.1}, lr_z {:.1}, broad {:.2} mm), at ({:.0}, {:.0}), sigma {:.2} px {:.2} mm, {} clipped, colour {:?}",
                    s.score,
                    s.score - m,
                    s.lr_z,
                    s.broad_mm,
                    s.px[0],
                    s.px[1],
                    s.sigma_px,
                    s.sigma_mm,
                    s.saturated,
                    s.colour.map(|c| c.map(|v| v.round()))
                );
            }
            if self.cands == 1 || m > self.max_margin {
                self.max_margin = m;
            }
        }
        if let Ok(d) = detect_image_with(img, &rig.board, LaserMode::Auto, true, det, &params) {
            self.reported += usize::from(d.spot.is_some());
        }
    }

    fn print(&self, name: &str) {
        println!(
            "{name:<28} {:>6} {:>6} {:>6} {:>6} {:>6} {:>6} {:>10.2} {:>8}",
            self.boards,
            self.cands,
            self.pass[0],
            self.pass[1],
            self.pass[2],
            self.pass[3],
            self.max_margin,
            self.reported
        );
    }
}

#[path = "common/args.rs"]
mod args;

fn main() {
    let arg = args::arg_u64;
    let (n, seed) = (arg(1, 60), arg(2, 7));
    let det = ChessboardDetector::default();
    let rigs = [Rig::table2(), Rig::table2_1280()];
    let mut rng = Pcg64::seed_from_u64(seed);
    println!(
        "{:<28} {:>6} {:>6} {:>6} {:>6} {:>6} {:>6} {:>10} {:>8}",
        "renderer / camera", "board", "cand", "a=.5", "a=.1", "a=.01", "a=1e-4", "max marg", "auto"
    );
    // [colour, mono] x [clean, glare or object]
    let mut var: [[Tally; 2]; 2] = Default::default();
    for k in 0..n {
        let Some((rig, pose, o)) = spot_free_case(&rigs, k, &mut rng) else {
            continue;
        };
        let img = render_variation(rig, &pose, None, &o);
        let mono = usize::from(o.colour == VarColour::Nir);
        let clutter = usize::from(o.glare > 0.0 || o.object_r > 0.0);
        let what = format!(
            "variation {k} ({:?}, glare {:.0}, object {:.0} px)",
            o.colour, o.glare, o.object_r
        );
        var[mono][clutter].add(&img, rig, &det, &what);
    }
    for (m, cam) in ["colour", "mono"].iter().enumerate() {
        for (c, cl) in ["clean", "glare/object"].iter().enumerate() {
            var[m][c].print(&format!("variation, {cam}, {cl}"));
        }
    }
    let mut own = Tally::default();
    for k in 0..n {
        let rig = &rigs[rng.random_range(0..2)];
        let Some((pose, _)) = rig.sample_pose(&mut rng) else {
            continue;
        };
        let o = RenderOptions {
            blur_px: rng.random_range(0.3..=1.5),
            noise_sigma: rng.random_range(1.0..=4.0),
            vignetting: rng.random_range(0.0..=0.4),
            spot: None,
            albedo: [rng.random_range(0.6..=0.95), rng.random_range(0.03..=0.2)],
            seed: rng.random(),
            ..RenderOptions::default()
        };
        let img = render(rig, &pose, None, &o);
        own.add(&img, rig, &det, &format!("render {k}"));
    }
    own.print("render (own), colour");
}
