use lrfcal::detect::{imgops, subpix, ChessboardDetector, Detector};
use std::collections::HashMap;
fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let det = ChessboardDetector::default();
    for p in &args {
        let img = image::open(p).unwrap().to_rgb8();
        let (w, h) = (img.width() as usize, img.height() as usize);
        let cg = imgops::Plane::from_rgb(&img, [0.0, 0.5, 0.5]);
        let g8 = cg.to_u8();
        for (name, buf, f) in [
            ("1x-gam", imgops::gamma(&imgops::stretch(&g8), 2.2), 1usize),
            ("1x", g8.clone(), 1),
            ("2x", imgops::upscale2(&g8, w, h), 2),
        ] {
            let g = det.grid(&buf, w * f, h * f);
            if g.len() < 40 {
                continue;
            }
            let ff = f as f64;
            let at: HashMap<(i32, i32), [f64; 2]> = g
                .iter()
                .map(|c| ((c.u, c.v), [(c.x + 0.5) / ff - 0.5, (c.y + 0.5) / ff - 0.5]))
                .collect();
            println!("{p} {name}: {}", g.len());
            for v in 0..6 {
                for u in 0..8 {
                    if at.contains_key(&(u, v)) {
                        continue;
                    }
                    let gg = |du: i32, dv: i32| at.get(&(u + du, v + dv)).copied();
                    let mut pr = None;
                    for d in [(1, 0), (-1, 0), (0, 1), (0, -1)] {
                        if let (Some(a), Some(b)) = (gg(d.0, d.1), gg(2 * d.0, 2 * d.1)) {
                            pr = Some(([2.0 * a[0] - b[0], 2.0 * a[1] - b[1]], a));
                            break;
                        }
                    }
                    let Some((pp, a)) = pr else {
                        println!("  ({u},{v}) no prediction");
                        continue;
                    };
                    let du = gg(1, 0).or(gg(-1, 0));
                    let dv = gg(0, 1).or(gg(0, -1));
                    let s = (a[0] - pp[0]).hypot(a[1] - pp[1]);
                    println!(
                        "  ({u},{v}) pred {:.1},{:.1} s {:.1} du {} dv {}",
                        pp[0],
                        pp[1],
                        s,
                        du.is_some(),
                        dv.is_some()
                    );
                    if let (Some(du), Some(dv)) = (du, dv) {
                        for rad in [(0.45 * s).clamp(2.5, 8.0), 0.3 * s, 0.6 * s] {
                            let r = subpix::refine(
                                &cg,
                                pp,
                                [
                                    [du[0] - pp[0], du[1] - pp[1]],
                                    [dv[0] - pp[0], dv[1] - pp[1]],
                                ],
                                rad,
                                None,
                            );
                            println!(
                                "     rad {rad:.1}: {:?}",
                                r.map(|r| (
                                    r.pos,
                                    r.rms,
                                    r.contrast,
                                    r.width,
                                    (r.pos[0] - pp[0]).hypot(r.pos[1] - pp[1])
                                ))
                            );
                        }
                    }
                }
            }
        }
    }
}
