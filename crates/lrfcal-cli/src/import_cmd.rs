//! `lrfcal import BAG -o DATASET`: a ROS 1 / ROS 2 bag -> a dataset folder, one view per still
//! segment of the board (the work is in the `lrfcal-bag` crate); and the hook that lets
//! `lrfcal calibrate BAG` import into a temporary folder first.

use anyhow::{Context, Result};
use lrfcal_bag::{ImportOptions, LaserKind, LaserTopic};
use std::path::{Path, PathBuf};

/// The bag options shared by `import` and `calibrate BAG`.
#[derive(clap::Args, Clone, Debug, Default)]
pub struct BagFlags {
    /// Board of a bag import: COLSxROWSxSQUARE_MM, COLS and ROWS counting INNER corners (as in
    /// board.toml), e.g. 7x5x30.
    #[arg(long)]
    pub board: Option<String>,
    /// Image topic (sensor_msgs/Image or CompressedImage); default: the only one.
    #[arg(long)]
    pub image_topic: Option<String>,
    /// Range topic (sensor_msgs/Range, a 1-D LRF).
    #[arg(long, conflicts_with_all = ["scan_topic", "cloud_topic"])]
    pub range_topic: Option<String>,
    /// Scan topic (sensor_msgs/LaserScan, a 2-D LRF).
    #[arg(long, conflicts_with = "cloud_topic")]
    pub scan_topic: Option<String>,
    /// Cloud topic (sensor_msgs/PointCloud2, a 3-D LiDAR).
    #[arg(long)]
    pub cloud_topic: Option<String>,
    /// Laser data belongs to a frame within this many ms.
    #[arg(long, default_value_t = 20.0)]
    pub sync_ms: f64,
    /// The board must stay still this long (ms) for a view to be taken.
    #[arg(long, default_value_t = 300.0)]
    pub still_ms: f64,
}

impl BagFlags {
    pub fn options(&self) -> Result<ImportOptions> {
        let b = self.board.as_deref().context(
            "a bag import needs --board COLSxROWSxSQUARE_MM (inner corners, e.g. 7x5x30)",
        )?;
        let board = lrfcal_bag::parse_board(b).map_err(anyhow::Error::msg)?;
        for (n, v) in [("--sync-ms", self.sync_ms), ("--still-ms", self.still_ms)] {
            if !(v.is_finite() && v >= 0.0) {
                anyhow::bail!("{n} {v} must be a number of ms >= 0");
            }
        }
        let mut o = ImportOptions::new(board);
        o.image_topic = self.image_topic.clone();
        o.laser = match (&self.range_topic, &self.scan_topic, &self.cloud_topic) {
            (Some(t), _, _) => LaserTopic::Range(t.clone()),
            (_, Some(t), _) => LaserTopic::Scan(t.clone()),
            (_, _, Some(t)) => LaserTopic::Cloud(t.clone()),
            _ => LaserTopic::Auto,
        };
        o.sync_ms = self.sync_ms;
        o.still_ms = self.still_ms;
        Ok(o)
    }
}

/// Arguments of `lrfcal import`.
#[derive(clap::Args)]
pub struct Args {
    /// The bag: ROS 1 .bag, ROS 2 bag folder (metadata.yaml), or a .mcap / .db3 file.
    pub bag: PathBuf,
    /// Dataset folder to write (must not exist, or be empty).
    #[arg(short, long)]
    pub output: PathBuf,
    #[command(flatten)]
    pub flags: BagFlags,
}

/// Import `bag` into `out`, printing the per-view table to stderr (stdout stays the command's).
pub fn import_to(bag: &Path, out: &Path, flags: &BagFlags) -> Result<lrfcal_bag::ImportReport> {
    let opts = flags.options()?;
    let bar = crate::ui::progress(1, "importing");
    let t = std::time::Instant::now();
    let rep = lrfcal_bag::import(bag, out, &opts, &|done, total| {
        bar.set_length(total as usize);
        bar.set_position(done as usize);
    });
    bar.finish();
    let rep = rep?;
    let secs = t.elapsed().as_secs_f64();
    let rec = (rep.span_ns.1 - rep.span_ns.0) as f64 * 1e-9;
    eprintln!(
        "{}: {} frames of {} ({}x{}, {:.1} s), board searched in {} and found in {}; {} still segment(s), {} view(s), {} skipped as too similar to a view taken; {}",
        bag.display(),
        rep.frames,
        rep.image_topic,
        rep.image_size[0],
        rep.image_size[1],
        rec,
        rep.sampled,
        rep.detected,
        rep.segments,
        rep.views.len(),
        rep.skipped_similar,
        match &rep.laser_topic {
            Some((t, k)) => format!("laser: {t} ({})", match k {
                LaserKind::Range => "ranges",
                LaserKind::Scan => "2-D scans",
                LaserKind::Cloud => "3-D clouds",
            }),
            None => "no laser topic".into(),
        }
    );
    eprintln!(
        "{:<10} {:>18} {:>9} {:>7} {:>12} {:>9}",
        "view", "stamp (s)", "still (s)", "frames", "laser", "dt (ms)"
    );
    for v in &rep.views {
        let laser = match (v.range_mm, &rep.laser_topic) {
            (Some(r), _) => format!("{r:.1} mm"),
            (None, Some(_)) if v.laser_count > 0 => format!("{} pts", v.laser_count),
            _ => "-".into(),
        };
        eprintln!(
            "{:<10} {:>18.3} {:>9.3} {:>7} {:>12} {:>9}",
            v.name,
            v.stamp_ns as f64 * 1e-9,
            (v.segment_end_ns - v.segment_start_ns) as f64 * 1e-9,
            v.frames,
            laser,
            v.laser_offset_ms
                .map(|o| format!("{o:+.1}"))
                .unwrap_or_else(|| "-".into())
        );
    }
    for w in &rep.warnings {
        eprintln!("warning: {w}");
    }
    eprintln!(
        "imported in {secs:.2} s ({:.1}x real time)",
        if secs > 0.0 { rec / secs } else { 0.0 }
    );
    Ok(rep)
}

pub fn run(a: Args) -> Result<()> {
    import_to(&a.bag, &a.output, &a.flags)?;
    println!("wrote {}", a.output.display());
    Ok(())
}

/// A temporary dataset folder, removed when dropped.
pub struct TempDataset(pub PathBuf);

impl Drop for TempDataset {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// `lrfcal calibrate BAG`: when `input` is a bag, import it into a temporary folder and return
/// that folder (kept while the guard lives); else `None`.
pub fn dataset_of_bag(input: &Path, flags: &BagFlags) -> Result<Option<TempDataset>> {
    if !lrfcal_bag::is_bag(input) {
        return Ok(None);
    }
    let dir = std::env::temp_dir().join(format!(
        "lrfcal-import-{}-{}",
        std::process::id(),
        std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_nanos())
            .unwrap_or(0)
    ));
    let guard = TempDataset(dir.clone());
    import_to(input, &dir, flags)?;
    Ok(Some(guard))
}
