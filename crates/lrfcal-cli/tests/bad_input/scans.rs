//! Bad-input cases: scan files, `calibrate --lrf 2d|3d`, units, undetermined parameters.

use super::fixtures::*;

pub fn cases() -> Vec<Case> {
    vec![
        // ---------------------------------------------------------------- scan files
        c(
            "scan file",
            "empty .xyz (read as 0 points; the calibration then names the view)",
            vec![file("scans/0001.xyz", "")],
            Run::Lib("lrfcal::lrf::io::read_scan(each scans/*)", read_scan_file),
            0,
            &["0001.xyz", "0 points"],
        ),
        c(
            "scan file",
            "text in a number (.csv)",
            vec![file("scans/0001.csv", "x,y\n1,2\n3,abc\n")],
            Run::Lib("lrfcal::lrf::io::read_scan(each scans/*)", read_scan_file),
            1,
            &["0001.csv", "line 3"],
        ),
        c(
            "scan file",
            "binary PCD shorter than its header says",
            vec![file("scans/0001.pcd", {
                let mut p = lrfcal::lrf::io::write_pcd(&[[1.0, 2.0, 3.0]; 10], true, false);
                p.truncate(p.len() - 20);
                p
            })],
            Run::Lib("lrfcal::lrf::io::read_scan(each scans/*)", read_scan_file),
            1,
            &["0001.pcd"],
        ),
        c(
            "scan file",
            "PLY without a vertex element",
            vec![file(
                "scans/0001.ply",
                "ply\nformat ascii 1.0\nelement face 0\nend_header\n",
            )],
            Run::Lib("lrfcal::lrf::io::read_scan(each scans/*)", read_scan_file),
            1,
            &["0001.ply"],
        ),
        c(
            "scan file",
            "unknown extension",
            vec![file("scans/0001.las", "1 2 3\n")],
            Run::Lib("lrfcal::lrf::io::read_scan(each scans/*)", read_scan_file),
            1,
            &["0001.las"],
        ),
        // ---------------------------------------------------------------- calibrate --lrf 2d|3d
        c("command line", "calibrate --lrf 3d: negative --scan-sigma", vec![file("obs.json", obs())],
          cli(&["calibrate", "--lrf", "3d", "--observations", "obs.json", "--scan-sigma=-2", "-o", "out.json"]), 1, &["--scan-sigma -2"]),
        c("command line", "calibrate --lrf 3d: --region-box with 3 numbers", vec![file("obs.json", obs())],
          cli(&["calibrate", "--lrf", "3d", "--observations", "obs.json", "--region-box", "1,2,3", "-o", "out.json"]), 2, &["--region-box"]),
        c("command line", "deprecated `lrf calibrate` (note naming the new spelling) with --lrf 1d", vec![file("obs.json", obs())],
          cli(&["lrf", "calibrate", "--observations", "obs.json", "--lrf", "1d", "-o", "out.json"]), 1, &["deprecated", "lrfcal calibrate --lrf 2d|3d", "--lrf 1d", "lrfcal calibrate` (single-beam"]),
        c("dataset folder", "calibrate --lrf 3d: dataset without board.toml", vec![file("ds/images/0001.png", png(64, 48))],
          cli(&["calibrate", "--lrf", "3d", "ds", "-o", "out.json"]), 1, &["board.toml"]),
        c("scan file", "calibrate: truncated binary PCD beside the observations (the reader's error, naming the file, comes before the calibration's)",
          vec![file("obs.json", obs()), file("scans/0001.pcd", {
              let mut p = lrfcal::lrf::io::write_pcd(&[[1.0, 2.0, 3.0]; 10], true, false);
              p.truncate(p.len() - 20);
              p
          })],
          cli(&["calibrate", "--observations", "obs.json", "-o", "out.json"]), 3, &["scans/0001.pcd", "truncated", "no view has scan points"]),
        // ---------------------------------------------------------------- units
        Case { outputs: vec!["out.json"], ..c(
            "observation JSON",
            "ranges in metres given as mm (a warning from the fitted residuals)",
            vec![file("obs.json", {
                let mut o = obs12();
                for v in &mut o.views {
                    v.range_mm = v.range_mm.map(|r| r / 1000.0);
                }
                serde_json::to_vec(&o).expect("json")
            })],
            calib(&[]),
            0,
            &["look like metres", "multiply them by 1000"],
        ) },
        // ---------------------------------------------------------------- undetermined (issue 13)
        c(
            "observation JSON",
            "all 12 views identical: the focal length is not determined (exit 3, no result file)",
            vec![file("obs.json", {
                let mut o = obs12();
                let first = o.views[0].clone();
                for (k, v) in o.views.iter_mut().enumerate() {
                    *v = lrfcal::obs::View { name: format!("{:04}", k + 1), ..first.clone() };
                }
                serde_json::to_vec(&o).expect("json")
            })],
            calib(&[]),
            3,
            &["not determined", "fx"],
        ),
        c(
            "observation JSON",
            "no range in any view (1-D laser): the beam is not determined (exit 3, no result file)",
            vec![file("obs.json", {
                let mut o = obs12();
                for v in &mut o.views {
                    v.range_mm = None;
                }
                serde_json::to_vec(&o).expect("json")
            })],
            calib(&[]),
            3,
            &["not determined", "laser beam", "--camera-only"],
        ),
        Case { outputs: vec!["out.json"], ..c(
            "observation JSON",
            "no range in any view with --camera-only: a camera calibration on purpose",
            vec![file("obs.json", {
                let mut o = obs12();
                for v in &mut o.views {
                    v.range_mm = None;
                }
                serde_json::to_vec(&o).expect("json")
            })],
            calib(&["--camera-only"]),
            0,
            &["camera-only"],
        ) },
        c(
            "observation JSON",
            "ranges in mm (control: no unit warning)",
            vec![file("obs.json", obs())],
            Run::Lib("lrfcal::checks::range_unit(obs.json)", ranges_in_metres),
            0,
            &[],
        ),
    ]
}
