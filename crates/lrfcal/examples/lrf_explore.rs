//! Debug: candidates of every view of a scan dataset next to the camera's board plane.
use lrfcal::geometry::Pose;
use lrfcal::lrf::{self, segment, LrfOptions};
use std::path::PathBuf;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dir = PathBuf::from(
        std::env::args()
            .nth(1)
            .unwrap_or("/work/shared/data/vlp16-odd".into()),
    );
    let (obs, _w) = lrf::dataset::load(&dir, None)?;
    let opts = LrfOptions::default();
    let mut cam = obs.clone();
    for v in &mut cam.views {
        v.scan_points.clear();
    }
    let cal = lrfcal::calibrate(&cam, &opts.camera)?;
    let gate = lrf::gate_of(&obs.board, &opts);
    for (i, v) in obs.views.iter().enumerate() {
        let Some(p) = cal.views[i].pose.as_ref().map(Pose::from) else {
            continue;
        };
        let n = p.r.column(2).into_owned();
        let d = n.dot(&p.t);
        let (n, d) = if d < 0.0 { (-n, -d) } else { (n, d) };
        let c = p.apply(&nalgebra::Vector3::new(3.0 * 95.0, 2.0 * 95.0, 0.0));
        println!(
            "{} cam n=({:.2},{:.2},{:.2}) d={:.0} centre=({:.0},{:.0},{:.0}) |c|={:.0}",
            v.name,
            n.x,
            n.y,
            n.z,
            d,
            c.x,
            c.y,
            c.z,
            c.norm()
        );
        let keep = vec![true; v.scan_points.len()];
        let cands = segment::candidates_3d(&v.scan_points, &keep, &gate, 150.0, 30.0);
        for c in &cands {
            if (c.centroid.norm() - 2500.0).abs() > 1500.0 {
                continue;
            }
            println!("   n=({:.2},{:.2},{:.2}) d={:.0} c=({:.0},{:.0},{:.0}) |c|={:.0} ext=({:.0},{:.0}) np={} rms={:.1}", c.normal.x, c.normal.y, c.normal.z, c.offset, c.centroid.x, c.centroid.y, c.centroid.z, c.centroid.norm(), c.extent[0], c.extent[1], c.indices.len(), c.rms);
        }
    }
    Ok(())
}
