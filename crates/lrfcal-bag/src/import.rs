//! Bag -> dataset folder: topic choice, the still-segment search on a decimated stream, one view
//! per still segment (its middle frame, the laser data of its time window), and the atomic write.
//!
//! Pass 1 reads the image, laser and camera-info topics. Every image message's header is read;
//! only frames at least `detect_period` apart are converted to a half-resolution gray image and
//! searched for the board (in parallel, in batches). Ranges are decoded (a few bytes each); scans
//! and clouds only their stamps. Pass 2 reads the chosen frames and clouds in full.

use crate::container::{Bag, TopicInfo};
use crate::error::{secs, BagError};
use crate::msg::{self, Kind};
use crate::pixels::{self, Gray};
use crate::still::{
    choose, decimation, decode_compressed, detect, frame_of, list, still_runs, Sample,
};
use lrfcal::obs::Board;
use rayon::prelude::*;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Which laser topic to take.
#[derive(Clone, Debug, PartialEq, Eq, Default)]
pub enum LaserTopic {
    /// The one Range / LaserScan / PointCloud2 topic of the bag.
    #[default]
    Auto,
    Range(String),
    Scan(String),
    Cloud(String),
}

/// Import options (the CLI's flags).
#[derive(Clone, Debug)]
pub struct ImportOptions {
    pub board: Board,
    pub image_topic: Option<String>,
    pub laser: LaserTopic,
    /// Laser data belongs to a frame within this time (ms).
    pub sync_ms: f64,
    /// A still segment lasts at least this long (ms).
    pub still_ms: f64,
    /// Largest mean corner motion (full-resolution px) between two sampled frames of a still
    /// segment; 3 times this from the segment's first sampled frame.
    pub still_px: f64,
    /// Sampling period of the decimated stream (ms); `None`: `still_ms / 4` (at 30 fps and the
    /// default 300 ms: every third frame, 4 samples in the shortest still segment).
    pub detect_period_ms: Option<f64>,
    /// A view whose corners lie within this mean distance (px) of a view already taken is
    /// skipped; `None`: 0.5 % of the image diagonal (8 px at 1280 x 1024).
    pub similar_px: Option<f64>,
}

impl ImportOptions {
    pub fn new(board: Board) -> Self {
        Self {
            board,
            image_topic: None,
            laser: LaserTopic::Auto,
            sync_ms: 20.0,
            still_ms: 300.0,
            still_px: 0.5,
            detect_period_ms: None,
            similar_px: None,
        }
    }
}

/// What the laser topic holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LaserKind {
    Range,
    Scan,
    Cloud,
}

/// One view taken.
#[derive(Clone, Debug, PartialEq)]
pub struct ViewReport {
    /// Image file name in the dataset.
    pub name: String,
    /// Header stamp of the frame taken (the segment's middle frame), ns.
    pub stamp_ns: i64,
    pub segment_start_ns: i64,
    pub segment_end_ns: i64,
    /// Image frames inside the segment.
    pub frames: usize,
    /// Median range (mm) of the ranges inside the segment window, for a range topic.
    pub range_mm: Option<f64>,
    /// Ranges inside the window, or points of the cloud / scan taken.
    pub laser_count: usize,
    /// Laser stamp nearest the frame minus the frame stamp (ms).
    pub laser_offset_ms: Option<f64>,
}

/// What the import did.
#[derive(Clone, Debug, Default)]
pub struct ImportReport {
    pub image_topic: String,
    pub laser_topic: Option<(String, LaserKind)>,
    pub image_size: [u32; 2],
    pub frames: usize,
    /// Frames of the decimated stream searched for the board / where it was found.
    pub sampled: usize,
    pub detected: usize,
    pub segments: usize,
    pub skipped_similar: usize,
    pub views: Vec<ViewReport>,
    pub warnings: Vec<String>,
    /// First and last image stamp (ns).
    pub span_ns: (i64, i64),
}

use lrfcal::stats::median_mut as median;

/// Import `bag` into the dataset folder `out` (which must not exist). `progress(done, total)`
/// counts image frames over both passes.
pub fn import(
    bag_path: &Path,
    out: &Path,
    opts: &ImportOptions,
    progress: &(dyn Fn(u64, u64) + Sync),
) -> Result<ImportReport, BagError> {
    if out.exists()
        && std::fs::read_dir(out)
            .map(|mut d| d.next().is_some())
            .unwrap_or(true)
    {
        return Err(BagError::Write {
            path: out.to_path_buf(),
            msg: "exists and is not empty: the import writes a new dataset folder (remove it or choose another -o)".into(),
        });
    }
    let bag = Bag::open(bag_path)?;
    let cdr = bag.is_cdr();
    let bagp = bag.path.clone();
    let terr = |msg: String| BagError::Topic {
        bag: bagp.clone(),
        msg,
    };
    let img_t = choose(
        &bag,
        opts.image_topic.as_deref(),
        &[Kind::Image, Kind::CompressedImage],
        "image",
        "--image-topic",
    )?
    .ok_or_else(|| {
        terr(format!(
            "no sensor_msgs/Image or CompressedImage topic (topics: {})",
            list(&bag.topics().iter().collect::<Vec<_>>())
        ))
    })?
    .clone();
    let img_kind = Kind::from_type(&img_t.msg_type).unwrap_or(Kind::Image);
    let laser_t: Option<(TopicInfo, LaserKind)> = {
        let (given, kinds, flag): (Option<&str>, &[Kind], &str) = match &opts.laser {
            LaserTopic::Auto => (
                None,
                &[Kind::Range, Kind::LaserScan, Kind::PointCloud2],
                "--range-topic / --scan-topic / --cloud-topic",
            ),
            LaserTopic::Range(t) => (Some(t), &[Kind::Range], "--range-topic"),
            LaserTopic::Scan(t) => (Some(t), &[Kind::LaserScan], "--scan-topic"),
            LaserTopic::Cloud(t) => (Some(t), &[Kind::PointCloud2], "--cloud-topic"),
        };
        choose(&bag, given, kinds, "laser", flag)?.map(|t| {
            let k = match Kind::from_type(&t.msg_type) {
                Some(Kind::LaserScan) => LaserKind::Scan,
                Some(Kind::PointCloud2) => LaserKind::Cloud,
                _ => LaserKind::Range,
            };
            (t.clone(), k)
        })
    };
    // camera info: the one beside the image topic (same namespace), else the only one
    let infos: Vec<&TopicInfo> = bag
        .topics()
        .iter()
        .filter(|t| Kind::from_type(&t.msg_type) == Some(Kind::CameraInfo))
        .collect();
    let ns_of = |s: &str| {
        s.rsplit_once('/')
            .map(|(a, _)| a.to_string())
            .unwrap_or_default()
    };
    let info_t: Option<String> = infos
        .iter()
        .find(|t| img_t.name.starts_with(&format!("{}/", ns_of(&t.name))))
        .or(if infos.len() == 1 {
            infos.first()
        } else {
            None
        })
        .map(|t| t.name.clone());

    let mut rep = ImportReport {
        image_topic: img_t.name.clone(),
        laser_topic: laser_t.as_ref().map(|(t, k)| (t.name.clone(), *k)),
        ..Default::default()
    };
    let total = img_t.count.max(1) * 2;
    let period_ms = opts.detect_period_ms.unwrap_or(opts.still_ms / 4.0);
    let period_ns = (period_ms * 1e6) as i64;

    // ---- pass 1
    let mut frames: Vec<(i64, usize)> = vec![]; // (stamp, frame index)
    let mut samples: Vec<Sample> = vec![];
    let mut batch: Vec<(i64, Gray)> = vec![];
    let mut factor = 1usize;
    let mut size: Option<[u32; 2]> = None;
    let mut ranges: Vec<(i64, f64)> = vec![];
    let mut bad_ranges = 0usize;
    let mut laser_stamps: Vec<(i64, usize)> = vec![];
    let mut info_size: Option<(i64, u32, u32)> = None;
    let mut last_sample: Option<i64> = None;
    let board = opts.board;
    let flush = |batch: &mut Vec<(i64, Gray)>, samples: &mut Vec<Sample>, f: usize| {
        let done: Vec<Sample> = batch
            .par_iter()
            .map(|(s, g)| Sample {
                stamp: *s,
                corners: detect(g, f, &board),
            })
            .collect();
        samples.extend(done);
        batch.clear();
    };
    let laser_name = laser_t.as_ref().map(|(t, _)| t.name.clone());
    let mut topics: Vec<&str> = vec![&img_t.name];
    if let Some(l) = &laser_name {
        topics.push(l);
    }
    if let Some(i) = &info_t {
        topics.push(i);
    }
    let workers = rayon::current_num_threads().max(1);
    bag.for_each(Some(&topics), &mut |m| {
        let merr = |stamp_ns: i64, msg: String| BagError::Message {
            bag: bagp.clone(),
            topic: m.topic.to_string(),
            stamp_ns,
            msg,
        };
        if m.topic == img_t.name {
            let fr = frame_of(img_kind, m.data, cdr).map_err(|e| merr(m.log_ns, e))?;
            let stamp = fr.stamp_ns();
            let k = frames.len();
            frames.push((stamp, k));
            let due = last_sample.is_none_or(|l| stamp - l >= period_ns * 9 / 10);
            let mut this_size = None;
            let gray = match &fr {
                msg::Frame::Raw(r) => {
                    this_size = Some([r.width, r.height]);
                    if size.is_none() {
                        factor = decimation(r.width);
                    }
                    if due {
                        Some(pixels::decimated_gray(r, factor).map_err(|e| merr(stamp, e.0))?)
                    } else {
                        None
                    }
                }
                msg::Frame::Compressed(c) => {
                    if due || size.is_none() {
                        let img = decode_compressed(c).map_err(|e| merr(stamp, e))?;
                        this_size = Some([img.width(), img.height()]);
                        if size.is_none() {
                            factor = decimation(img.width());
                        }
                        Some(pixels::gray_of_dynamic(&img, factor))
                    } else {
                        None
                    }
                }
            };
            if let Some(s) = this_size {
                match size {
                    None => size = Some(s),
                    Some(s0) if s0 != s => {
                        return Err(merr(
                            stamp,
                            format!(
                                "frame is {}x{} but the first frames are {}x{}",
                                s[0], s[1], s0[0], s0[1]
                            ),
                        ))
                    }
                    _ => {}
                }
            }
            if due {
                if let Some(g) = gray {
                    // a Bayer frame is always halved
                    let f = if size.is_some_and(|s| g.w as u32 * 2 <= s[0]) {
                        2
                    } else {
                        1
                    };
                    batch.push((stamp, g));
                    last_sample = Some(stamp);
                    if batch.len() >= 4 * workers {
                        flush(&mut batch, &mut samples, f);
                    }
                }
            }
            progress(frames.len() as u64, total);
        } else if Some(m.topic) == info_t.as_deref() {
            if info_size.is_none() {
                let (s, w, h) = msg::camera_info(m.data, cdr).map_err(|e| merr(m.log_ns, e.0))?;
                info_size = Some((s, w, h));
            }
        } else if let Some((_, lk)) = &laser_t {
            match lk {
                LaserKind::Range => {
                    let (s, v, lo, hi) =
                        msg::range(m.data, cdr).map_err(|e| merr(m.log_ns, e.0))?;
                    if v.is_finite() && v >= lo && v <= hi && v > 0.0 {
                        ranges.push((s, v));
                    } else {
                        bad_ranges += 1;
                    }
                }
                _ => {
                    let s = msg::stamp_only(m.data, cdr).map_err(|e| merr(m.log_ns, e.0))?;
                    let k = laser_stamps.len();
                    laser_stamps.push((s, k));
                }
            }
        }
        Ok(())
    })?;
    let f_last = if size.is_some_and(|s| batch.first().is_some_and(|b| b.1.w as u32 * 2 <= s[0])) {
        2
    } else {
        1
    };
    flush(&mut batch, &mut samples, f_last);
    let Some(isz) = size else {
        return Err(BagError::NoViews {
            bag: bagp.clone(),
            msg: format!("topic {} has no message", img_t.name),
        });
    };
    rep.image_size = isz;
    rep.frames = frames.len();
    rep.sampled = samples.len();
    rep.detected = samples.iter().filter(|s| s.corners.is_some()).count();
    if let Some((s, w, h)) = info_size {
        if [w, h] != isz && w > 0 && h > 0 {
            return Err(BagError::Message {
                bag: bagp.clone(),
                topic: info_t.clone().unwrap_or_default(),
                stamp_ns: s,
                msg: format!(
                    "camera info says {w}x{h} but the images of {} are {}x{}",
                    img_t.name, isz[0], isz[1]
                ),
            });
        }
    }
    if bad_ranges > 0 {
        rep.warnings.push(format!(
            "{bad_ranges} range reading(s) outside [min_range, max_range] or not finite: left out"
        ));
    }
    frames.sort();
    samples.sort_by_key(|s| s.stamp);
    rep.span_ns = (
        frames.first().map_or(0, |f| f.0),
        frames.last().map_or(0, |f| f.0),
    );
    let span = |v: &[i64]| -> String {
        match (v.iter().min(), v.iter().max()) {
            (Some(a), Some(b)) => format!("{} .. {}", secs(*a), secs(*b)),
            _ => "no message".into(),
        }
    };

    // ---- still segments
    let runs = still_runs(&samples, opts, period_ns);
    rep.segments = runs.len();
    if std::env::var_os("LRFCAL_BAG_DEBUG").is_some() {
        for &(a, b) in &runs {
            eprintln!(
                "run {} .. {} ({} samples)",
                secs(samples[a].stamp - rep.span_ns.0),
                secs(samples[b].stamp - rep.span_ns.0),
                b - a + 1
            );
        }
    }
    if runs.is_empty() {
        let longest = {
            let mut o = opts.clone();
            o.still_ms = 0.0;
            still_runs(&samples, &o, period_ns)
                .iter()
                .map(|&(a, b)| (samples[b].stamp - samples[a].stamp) as f64 * 1e-6)
                .fold(0.0, f64::max)
        };
        return Err(BagError::NoViews {
            bag: bagp.clone(),
            msg: format!(
                "no still segment on {} ({} .. {}): the board was found in {} of {} sampled frames and never stayed still (corners within {} px) for --still-ms {} (longest still run {:.0} ms)",
                img_t.name,
                secs(rep.span_ns.0),
                secs(rep.span_ns.1),
                rep.detected,
                rep.sampled,
                opts.still_px,
                opts.still_ms,
                longest
            ),
        });
    }
    let diag = ((isz[0] as f64).powi(2) + (isz[1] as f64).powi(2)).sqrt();
    let similar = opts.similar_px.unwrap_or(0.005 * diag);
    let sync_ns = (opts.sync_ms * 1e6) as i64;
    struct Chosen {
        frame: usize,
        stamp: i64,
        start: i64,
        end: i64,
        frames: usize,
        laser: Option<usize>,
        range: Option<(f64, usize, f64)>,
    }
    let mut chosen: Vec<Chosen> = vec![];
    let mut taken_corners: Vec<Vec<[f64; 2]>> = vec![];
    for &(a, b) in &runs {
        let (t0, t1) = (samples[a].stamp, samples[b].stamp);
        let mid = t0 + (t1 - t0) / 2;
        let inside: Vec<&(i64, usize)> = frames.iter().filter(|f| f.0 >= t0 && f.0 <= t1).collect();
        let Some(&&(stamp, frame)) = inside.iter().min_by_key(|f| ((f.0 - mid).abs(), f.0)) else {
            continue;
        };
        // corners of the sample nearest the middle, to compare with the views taken
        let cs = (a..=b)
            .min_by_key(|&i| (samples[i].stamp - mid).abs())
            .and_then(|i| samples[i].corners.clone())
            .unwrap_or_default();
        let too_close = taken_corners.iter().any(|t| {
            let mean: f64 = t
                .iter()
                .zip(&cs)
                .map(|(p, q)| ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2)).sqrt())
                .sum::<f64>()
                / cs.len().max(1) as f64;
            t.len() == cs.len() && !cs.is_empty() && mean < similar
        });
        if too_close {
            rep.skipped_similar += 1;
            continue;
        }
        let mut c = Chosen {
            frame,
            stamp,
            start: t0,
            end: t1,
            frames: inside.len(),
            laser: None,
            range: None,
        };
        match laser_t.as_ref().map(|l| l.1) {
            Some(LaserKind::Range) => {
                let mut v: Vec<f64> = ranges
                    .iter()
                    .filter(|r| r.0 >= t0 - sync_ns && r.0 <= t1 + sync_ns)
                    .map(|r| r.1)
                    .collect();
                let n = v.len();
                let near = ranges
                    .iter()
                    .min_by_key(|r| (r.0 - stamp).abs())
                    .map(|r| (r.0 - stamp) as f64 * 1e-6);
                if let (Some(m), Some(o)) = (median(&mut v), near) {
                    c.range = Some((m, n, o));
                }
            }
            Some(_) => {
                c.laser = laser_stamps
                    .iter()
                    .filter(|l| (l.0 - stamp).abs() <= sync_ns)
                    .min_by_key(|l| (l.0 - stamp).abs())
                    .map(|l| l.1);
            }
            None => {}
        }
        taken_corners.push(cs);
        chosen.push(c);
    }
    if let Some((lt, lk)) = &laser_t {
        let have = chosen
            .iter()
            .filter(|c| c.range.is_some() || c.laser.is_some())
            .count();
        if have == 0 {
            let lst: Vec<i64> = if *lk == LaserKind::Range {
                ranges.iter().map(|r| r.0).collect()
            } else {
                laser_stamps.iter().map(|r| r.0).collect()
            };
            return Err(BagError::NoViews {
                bag: bagp.clone(),
                msg: format!(
                    "no {} message of {} lies within --sync-ms {} of any of the {} still segments of {} (images {} .. {}; {} {}): the topics do not overlap in time",
                    if *lk == LaserKind::Range { "Range" } else { "laser" },
                    lt.name,
                    opts.sync_ms,
                    chosen.len(),
                    img_t.name,
                    secs(rep.span_ns.0),
                    secs(rep.span_ns.1),
                    lt.name,
                    span(&lst)
                ),
            });
        }
        for c in &chosen {
            if c.range.is_none() && c.laser.is_none() {
                rep.warnings.push(format!(
                    "still segment {} .. {}: no {} message within {} ms: view kept without laser data",
                    secs(c.start),
                    secs(c.end),
                    lt.name,
                    opts.sync_ms
                ));
            }
        }
    }

    // ---- pass 2: the chosen frames and laser messages in full
    let want_frames: BTreeMap<usize, usize> = chosen
        .iter()
        .enumerate()
        .map(|(v, c)| (c.frame, v))
        .collect();
    let want_laser: BTreeMap<usize, usize> = chosen
        .iter()
        .enumerate()
        .filter_map(|(v, c)| c.laser.map(|l| (l, v)))
        .collect();
    let mut files: BTreeMap<usize, (Vec<u8>, &'static str)> = BTreeMap::new();
    let mut scans: ScanMap = BTreeMap::new();
    let mut fk = 0usize;
    let mut lk_i = 0usize;
    let mut topics2: Vec<&str> = vec![&img_t.name];
    let scan_topic = laser_t
        .as_ref()
        .filter(|l| l.1 != LaserKind::Range)
        .map(|l| (l.0.name.clone(), l.1));
    if let Some((n, _)) = &scan_topic {
        topics2.push(n);
    }
    let nframes = frames.len() as u64;
    bag.for_each(Some(&topics2), &mut |m| {
        let merr = |stamp_ns: i64, msg: String| BagError::Message {
            bag: bagp.clone(),
            topic: m.topic.to_string(),
            stamp_ns,
            msg,
        };
        if m.topic == img_t.name {
            if let Some(&v) = want_frames.get(&fk) {
                let fr = frame_of(img_kind, m.data, cdr).map_err(|e| merr(m.log_ns, e))?;
                let out = match &fr {
                    msg::Frame::Compressed(c) => {
                        // written as recorded: no second lossy encoding
                        let ext = if c.data.starts_with(b"\x89PNG") {
                            "png"
                        } else if c.data.starts_with(&[0xff, 0xd8]) {
                            "jpg"
                        } else {
                            return Err(merr(
                                c.stamp_ns,
                                format!(
                                    "compressed image of format '{}' is neither PNG nor JPEG",
                                    c.format
                                ),
                            ));
                        };
                        (c.data.to_vec(), ext)
                    }
                    msg::Frame::Raw(r) => {
                        let img = pixels::full_image(r).map_err(|e| merr(r.stamp_ns, e.0))?;
                        let mut bytes = vec![];
                        img.write_to(
                            &mut std::io::Cursor::new(&mut bytes),
                            image::ImageFormat::Png,
                        )
                        .map_err(|e| merr(r.stamp_ns, format!("PNG encoding failed: {e}")))?;
                        (bytes, "png")
                    }
                };
                files.insert(v, out);
            }
            fk += 1;
            progress(nframes + fk as u64, total.max(2 * nframes));
        } else if let Some((_, kind)) = &scan_topic {
            if let Some(&v) = want_laser.get(&lk_i) {
                match kind {
                    LaserKind::Scan => {
                        let (s, pts) =
                            msg::laser_scan(m.data, cdr).map_err(|e| merr(m.log_ns, e.0))?;
                        scans.insert(v, (s, pts, None, 0));
                    }
                    _ => {
                        let c = msg::point_cloud2(m.data, cdr).map_err(|e| merr(m.log_ns, e.0))?;
                        scans.insert(v, (c.stamp_ns, c.points, c.ring, c.dropped));
                    }
                }
            }
            lk_i += 1;
        }
        Ok(())
    })?;

    // ---- the dataset folder, written beside its final place and renamed
    for (v, c) in chosen.iter().enumerate() {
        let ext = files.get(&v).map_or("png", |f| f.1);
        let name = format!("{v:04}.{ext}");
        let (count, offset) = match (&c.range, scans.get(&v)) {
            (Some((_, n, o)), _) => (*n, Some(*o)),
            (None, Some(s)) => (s.1.len(), Some((s.0 - c.stamp) as f64 * 1e-6)),
            _ => (0, None),
        };
        if let Some(s) = scans.get(&v) {
            if s.3 > 0 {
                rep.warnings.push(format!(
                    "{name}: {} NaN / infinite point(s) of the cloud left out",
                    s.3
                ));
            }
        }
        rep.views.push(ViewReport {
            name,
            stamp_ns: c.stamp,
            segment_start_ns: c.start,
            segment_end_ns: c.end,
            frames: c.frames,
            range_mm: c.range.map(|r| r.0),
            laser_count: count,
            laser_offset_ms: offset,
        });
    }
    write_folder(out, opts, &rep, &files, &scans)?;
    Ok(rep)
}

type ScanMap = BTreeMap<usize, (i64, Vec<[f64; 3]>, Option<Vec<u16>>, usize)>;

fn write_folder(
    out: &Path,
    opts: &ImportOptions,
    rep: &ImportReport,
    files: &BTreeMap<usize, (Vec<u8>, &'static str)>,
    scans: &ScanMap,
) -> Result<(), BagError> {
    let parent = match out.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let wr = |p: &Path, e: std::io::Error| BagError::Write {
        path: p.to_path_buf(),
        msg: e.to_string(),
    };
    std::fs::create_dir_all(&parent).map_err(|e| wr(&parent, e))?;
    let fname = out
        .file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "dataset".into());
    let tmp = parent.join(format!(".{fname}.import-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&tmp);
    let res = (|| -> Result<(), BagError> {
        std::fs::create_dir_all(tmp.join("images")).map_err(|e| wr(&tmp, e))?;
        let scanning = rep
            .laser_topic
            .as_ref()
            .is_some_and(|l| l.1 != LaserKind::Range);
        let mut board = format!(
            "cols = {}\nrows = {}\nsquare_mm = {}\n",
            opts.board.cols, opts.board.rows, opts.board.square_mm
        );
        if scanning {
            board.push_str("scan_unit = \"m\"\n");
        }
        let put = |p: PathBuf, b: &[u8]| std::fs::write(&p, b).map_err(|e| wr(&p, e));
        put(tmp.join("board.toml"), board.as_bytes())?;
        let mut csv = String::from("image,range_mm\n");
        let mut log = String::from("image,stamp_ns,segment_start_ns,segment_end_ns,frames,laser_count,laser_offset_ms,range_mm\n");
        for (v, vr) in rep.views.iter().enumerate() {
            let f = files.get(&v).ok_or_else(|| BagError::Write {
                path: out.to_path_buf(),
                msg: format!(
                    "frame of view {} at {} not found in the second pass",
                    vr.name,
                    secs(vr.stamp_ns)
                ),
            })?;
            put(tmp.join("images").join(&vr.name), &f.0)?;
            let r = vr.range_mm.map(|r| format!("{r}")).unwrap_or_default();
            csv.push_str(&format!("{},{r}\n", vr.name));
            log.push_str(&format!(
                "{},{},{},{},{},{},{},{r}\n",
                vr.name,
                vr.stamp_ns,
                vr.segment_start_ns,
                vr.segment_end_ns,
                vr.frames,
                vr.laser_count,
                vr.laser_offset_ms
                    .map(|o| format!("{o:.3}"))
                    .unwrap_or_default()
            ));
            if let Some((_, pts, ring, _)) = scans.get(&v) {
                std::fs::create_dir_all(tmp.join("scans")).map_err(|e| wr(&tmp, e))?;
                let stem = Path::new(&vr.name)
                    .file_stem()
                    .map(|s| s.to_string_lossy().into_owned())
                    .unwrap_or_default();
                let planar = rep
                    .laser_topic
                    .as_ref()
                    .is_some_and(|l| l.1 == LaserKind::Scan);
                let mut s = String::from(match (planar, ring.is_some()) {
                    (true, _) => "x_m,y_m\n",
                    (false, true) => "x_m,y_m,z_m,ring\n",
                    (false, false) => "x_m,y_m,z_m\n",
                });
                for (i, p) in pts.iter().enumerate() {
                    match (planar, ring) {
                        (true, _) => s.push_str(&format!("{},{}\n", p[0], p[1])),
                        (false, Some(r)) => s.push_str(&format!(
                            "{},{},{},{}\n",
                            p[0],
                            p[1],
                            p[2],
                            r.get(i).copied().unwrap_or(0)
                        )),
                        (false, None) => s.push_str(&format!("{},{},{}\n", p[0], p[1], p[2])),
                    }
                }
                put(tmp.join("scans").join(format!("{stem}.csv")), s.as_bytes())?;
            }
        }
        if !scanning {
            put(tmp.join("ranges.csv"), csv.as_bytes())?;
        }
        put(tmp.join("import.csv"), log.as_bytes())?;
        if out.exists() {
            std::fs::remove_dir(out).map_err(|e| wr(out, e))?;
        }
        std::fs::rename(&tmp, out).map_err(|e| wr(out, e))
    })();
    if res.is_err() {
        let _ = std::fs::remove_dir_all(&tmp);
    }
    res
}
