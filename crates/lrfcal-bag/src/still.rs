//! Pass 1 of a bag import ([`crate::import`]): which topics to read, the frames decoded on the
//! decimated stream, the board found on them, and the still segments between the moves.

use crate::container::{Bag, TopicInfo};
use crate::error::BagError;
use crate::import::ImportOptions;
use crate::msg::{self, Kind};
use crate::pixels::Gray;
use lrfcal::obs::Board;

/// The ROS message type of a kind, for messages.
pub(crate) fn kind_name(k: Kind) -> &'static str {
    match k {
        Kind::Image => "Image",
        Kind::CompressedImage => "CompressedImage",
        Kind::Range => "Range",
        Kind::LaserScan => "LaserScan",
        Kind::PointCloud2 => "PointCloud2",
        Kind::CameraInfo => "CameraInfo",
    }
}

/// Topics with their types and message counts, for messages.
pub(crate) fn list(ts: &[&TopicInfo]) -> String {
    ts.iter()
        .map(|t| format!("{} ({}, {} messages)", t.name, t.msg_type, t.count))
        .collect::<Vec<_>>()
        .join(", ")
}

/// Pick the topic named, or the only one of the kinds wanted.
pub(crate) fn choose<'a>(
    bag: &'a Bag,
    given: Option<&str>,
    kinds: &[Kind],
    what: &str,
    flag: &str,
) -> Result<Option<&'a TopicInfo>, BagError> {
    let terr = |msg: String| BagError::Topic {
        bag: bag.path.clone(),
        msg,
    };
    let all: Vec<&TopicInfo> = bag.topics().iter().collect();
    let fitting: Vec<&TopicInfo> = all
        .iter()
        .copied()
        .filter(|t| Kind::from_type(&t.msg_type).is_some_and(|k| kinds.contains(&k)))
        .collect();
    let names: Vec<String> = kinds
        .iter()
        .map(|k| format!("sensor_msgs/{}", kind_name(*k)))
        .collect();
    match given {
        Some(g) => {
            let t = all.iter().find(|t| t.name == g).ok_or_else(|| {
                terr(format!(
                    "no topic {g} in the bag (its topics: {})",
                    list(&all)
                ))
            })?;
            match Kind::from_type(&t.msg_type) {
                Some(k) if kinds.contains(&k) => Ok(Some(t)),
                _ => Err(terr(format!(
                    "topic {g} has type {}, which {flag} cannot take (expected {})",
                    t.msg_type,
                    names.join(" or ")
                ))),
            }
        }
        None => match fitting.len() {
            0 => Ok(None),
            1 => Ok(Some(fitting[0])),
            _ => Err(terr(format!(
                "{} {what} topics: choose one with {flag} ({})",
                fitting.len(),
                list(&fitting)
            ))),
        },
    }
}

/// One sampled frame of pass 1: its stamp and the corners found on it.
pub(crate) struct Sample {
    pub(crate) stamp: i64,
    pub(crate) corners: Option<Vec<[f64; 2]>>,
}

/// A maximal run of sampled frames (indices into the samples) where the board stays still.
pub(crate) fn still_runs(
    samples: &[Sample],
    opts: &ImportOptions,
    period_ns: i64,
) -> Vec<(usize, usize)> {
    // mean corner displacement: a board moves all its corners together, while the detector's
    // noise (larger on the decimated frames) averages out over the corners
    let maxd = |a: &[[f64; 2]], b: &[[f64; 2]]| {
        if a.len() != b.len() || a.is_empty() {
            return f64::INFINITY;
        }
        a.iter()
            .zip(b)
            .map(|(p, q)| ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2)).sqrt())
            .sum::<f64>()
            / a.len() as f64
    };
    let mut runs = vec![];
    let mut start: Option<usize> = None;
    let close = |s: Option<usize>, end: usize, runs: &mut Vec<(usize, usize)>| {
        if let Some(s) = s {
            if (samples[end].stamp - samples[s].stamp) as f64 >= opts.still_ms * 1e6 - 0.5 {
                runs.push((s, end));
            }
        }
    };
    for j in 0..samples.len() {
        let Some(cj) = &samples[j].corners else {
            if j > 0 {
                close(start, j - 1, &mut runs);
            }
            start = None;
            continue;
        };
        match start {
            Some(s) => {
                let prev = samples[j - 1].corners.as_deref().unwrap_or(&[]);
                let first = samples[s].corners.as_deref().unwrap_or(&[]);
                let gap = samples[j].stamp - samples[j - 1].stamp > 3 * period_ns.max(1);
                if gap || maxd(prev, cj) > opts.still_px || maxd(first, cj) > 3.0 * opts.still_px {
                    close(start, j - 1, &mut runs);
                    start = Some(j);
                }
            }
            None => start = Some(j),
        }
    }
    if let Some(last) = samples.len().checked_sub(1) {
        close(start, last, &mut runs);
    }
    runs
}

/// Decimation of the stream searched for the still segments: the largest power of 2 that keeps
/// the frame at least 320 px wide (1280 px: 4, a 320 x 256 search image).
pub(crate) fn decimation(width: u32) -> usize {
    let mut f = 1;
    while width as usize / (2 * f) >= 320 && f < 8 {
        f *= 2;
    }
    f
}

/// Detect the board on a decimated gray frame; corners in full-resolution pixels.
pub(crate) fn detect(g: &Gray, f: usize, board: &Board) -> Option<Vec<[f64; 2]>> {
    let mut rgb = Vec::with_capacity(3 * g.px.len());
    for &v in &g.px {
        rgb.extend_from_slice(&[v, v, v]);
    }
    let img = image::RgbImage::from_raw(g.w as u32, g.h as u32, rgb)?;
    let det = lrfcal::detect::ChessboardDetector::default();
    let d = lrfcal::detect::detect_image(
        &img,
        board,
        lrfcal::detect::LaserMode::Invisible,
        false,
        &det,
    )
    .ok()?;
    let s = f as f64;
    // pixel centres: half-resolution pixel i covers full-resolution pixels f i .. f i + f - 1
    let off = (s - 1.0) / 2.0;
    d.corners
        .iter()
        .map(|c| c.map(|c| [c[0] * s + off, c[1] * s + off]))
        .collect()
}

/// Frame decode of pass 1: stamp, size and (when sampled) the decimated gray.
pub(crate) fn frame_of<'a>(
    kind: Kind,
    data: &'a [u8],
    cdr: bool,
) -> Result<msg::Frame<'a>, String> {
    match kind {
        Kind::Image => msg::image(data, cdr).map(msg::Frame::Raw).map_err(|e| e.0),
        _ => msg::compressed(data, cdr)
            .map(msg::Frame::Compressed)
            .map_err(|e| e.0),
    }
}

/// Decode a compressed image message.
pub(crate) fn decode_compressed(c: &msg::Compressed) -> Result<image::DynamicImage, String> {
    image::load_from_memory(c.data).map_err(|e| format!("{} image does not decode: {e}", c.format))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn t(name: &str, ty: &str) -> TopicInfo {
        TopicInfo {
            name: name.into(),
            msg_type: ty.into(),
            count: 10,
        }
    }

    /// The topic of a kind is taken when it is the only one; two candidates are an error listing
    /// both and the flag that chooses; a named topic must exist and be of a kind the flag takes.
    #[test]
    fn topic_choice_automatic_ambiguous_and_named() {
        let img = [Kind::Image, Kind::CompressedImage];
        let one = Bag::with_topics(
            "one.bag",
            vec![
                t("/cam/image", "sensor_msgs/msg/Image"),
                t("/range", "sensor_msgs/Range"),
                t("/imu", "sensor_msgs/Imu"),
            ],
        );
        let got = choose(&one, None, &img, "image", "--image-topic").unwrap();
        assert_eq!(got.map(|t| t.name.as_str()), Some("/cam/image"));
        assert!(
            choose(&one, None, &[Kind::PointCloud2], "cloud", "--cloud-topic")
                .unwrap()
                .is_none()
        );

        let two = Bag::with_topics(
            "two.bag",
            vec![
                t("/left/image_raw", "sensor_msgs/Image"),
                t("/right/image_raw/compressed", "sensor_msgs/CompressedImage"),
            ],
        );
        let e = choose(&two, None, &img, "image", "--image-topic")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("two.bag")
                && e.contains("2 image topics")
                && e.contains("--image-topic")
                && e.contains("/left/image_raw (sensor_msgs/Image, 10 messages)")
                && e.contains("/right/image_raw/compressed"),
            "{e}"
        );
        let got = choose(
            &two,
            Some("/left/image_raw"),
            &img,
            "image",
            "--image-topic",
        )
        .unwrap();
        assert_eq!(got.map(|t| t.name.as_str()), Some("/left/image_raw"));

        let e = choose(&one, Some("/nope"), &img, "image", "--image-topic")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("no topic /nope") && e.contains("/cam/image"),
            "{e}"
        );
        let e = choose(&one, Some("/imu"), &img, "image", "--image-topic")
            .unwrap_err()
            .to_string();
        assert!(e.contains("/imu has type sensor_msgs/Imu"), "{e}");
    }
}
