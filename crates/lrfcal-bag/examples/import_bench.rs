//! Benchmark of the bag import (issue 17 target: a 2-minute 1280x1024 30 fps bag with ranges
//! imports at >= 20x real time on 2 cores).
//!
//! `cargo run --release -p lrfcal-bag --example import_bench [-- SECONDS [--keep]]`
//!
//! Writes a ROS 1 bag (uncompressed chunks, what `rosbag record` writes by default) into
//! `target/bench-bag/long.bag`: mono8 1280x1024 frames at 30 fps (4.7 GB for 120 s) and
//! sensor_msgs/Range 3 ms after every frame, plus an unrelated /imu-like topic. The recording
//! alternates 3 s still (the board at one pose, fresh sensor noise on every frame) and 2 s moving
//! (the image shifted a few pixels per frame). Then imports it and prints the wall time, the
//! process CPU time and the real-time factors (the bag's span over the wall time; and over
//! CPU / 2, the wall time 2 otherwise idle cores would need). The bag is deleted unless `--keep`.
//! Our writer here is only for the benchmark: the tests read bags written by another tool.

use std::io::Write;
use std::path::Path;

const W: usize = 1280;
const H: usize = 1024;
const FPS: i64 = 30;

fn render(rv: [f64; 3], t: [f64; 3]) -> Vec<u8> {
    // pinhole f = 1200 px looking at a 8 x 6 square board of 60 mm (7 x 5 inner corners)
    let (f, cx, cy) = (1200.0, 639.5, 511.5);
    let th = (rv[0] * rv[0] + rv[1] * rv[1] + rv[2] * rv[2]).sqrt();
    let k = if th > 0.0 {
        [rv[0] / th, rv[1] / th, rv[2] / th]
    } else {
        [0.0, 0.0, 1.0]
    };
    let (s, c) = th.sin_cos();
    let kx = [[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]];
    let mut r = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            let kk: f64 = (0..3).map(|m| kx[i][m] * kx[m][j]).sum();
            r[i][j] = if i == j { 1.0 } else { 0.0 } + s * kx[i][j] + (1.0 - c) * kk;
        }
    }
    let sq = 60.0;
    // board origin: first inner corner; centre the pattern on t
    let cen = [3.0 * sq, 2.0 * sq];
    let o = [
        t[0] - r[0][0] * cen[0] - r[0][1] * cen[1],
        t[1] - r[1][0] * cen[0] - r[1][1] * cen[1],
        t[2] - r[2][0] * cen[0] - r[2][1] * cen[1],
    ];
    let n = [r[0][2], r[1][2], r[2][2]];
    let no = n[0] * o[0] + n[1] * o[1] + n[2] * o[2];
    let mut img = vec![0u8; W * H];
    for y in 0..H {
        for x in 0..W {
            let mut acc = 0.0;
            for (sx, sy) in [(-0.25, -0.25), (0.25, -0.25), (-0.25, 0.25), (0.25, 0.25)] {
                let d = [(x as f64 + sx - cx) / f, (y as f64 + sy - cy) / f, 1.0];
                let lam = no / (n[0] * d[0] + n[1] * d[1] + n[2] * d[2]);
                let p = [d[0] * lam - o[0], d[1] * lam - o[1], d[2] * lam - o[2]];
                let bx = p[0] * r[0][0] + p[1] * r[1][0] + p[2] * r[2][0];
                let by = p[0] * r[0][1] + p[1] * r[1][1] + p[2] * r[2][1];
                let (i, j) = ((bx / sq).floor() as i64, (by / sq).floor() as i64);
                let on = bx > -1.8 * sq && bx < 7.8 * sq && by > -1.8 * sq && by < 5.8 * sq;
                let pat = (-1..=6).contains(&i) && (-1..=4).contains(&j);
                acc += if pat && (i + j).rem_euclid(2) == 0 {
                    30.0
                } else if on {
                    220.0
                } else {
                    100.0
                };
            }
            img[y * W + x] = (acc / 4.0) as u8;
        }
    }
    img
}

fn field(buf: &mut Vec<u8>, name: &str, val: &[u8]) {
    buf.extend_from_slice(&((name.len() + 1 + val.len()) as u32).to_le_bytes());
    buf.extend_from_slice(name.as_bytes());
    buf.push(b'=');
    buf.extend_from_slice(val);
}

fn record(out: &mut Vec<u8>, header: &[u8], data: &[u8]) {
    out.extend_from_slice(&(header.len() as u32).to_le_bytes());
    out.extend_from_slice(header);
    out.extend_from_slice(&(data.len() as u32).to_le_bytes());
    out.extend_from_slice(data);
}

fn time(ns: i64) -> [u8; 8] {
    let mut t = [0u8; 8];
    t[..4].copy_from_slice(&((ns / 1_000_000_000) as u32).to_le_bytes());
    t[4..].copy_from_slice(&((ns % 1_000_000_000) as u32).to_le_bytes());
    t
}

fn conn_record(id: u32, topic: &str, tp: &str, md5: &str) -> Vec<u8> {
    let mut h = vec![];
    field(&mut h, "op", &[7]);
    field(&mut h, "conn", &id.to_le_bytes());
    field(&mut h, "topic", topic.as_bytes());
    let mut d = vec![];
    field(&mut d, "topic", topic.as_bytes());
    field(&mut d, "type", tp.as_bytes());
    field(&mut d, "md5sum", md5.as_bytes());
    field(&mut d, "message_definition", b"");
    let mut out = vec![];
    record(&mut out, &h, &d);
    out
}

fn ros1_header(ns: i64, frame: &str) -> Vec<u8> {
    let mut b = 0u32.to_le_bytes().to_vec();
    b.extend_from_slice(&time(ns));
    b.extend_from_slice(&(frame.len() as u32).to_le_bytes());
    b.extend_from_slice(frame.as_bytes());
    b
}

fn write_bag(path: &Path, seconds: i64) -> std::io::Result<(u64, usize)> {
    let poses: Vec<([f64; 3], [f64; 3])> = (0..64)
        .map(|k| {
            let a = k as f64 * 1.3;
            (
                [0.35 * a.sin(), 0.35 * (1.3 * a).cos(), 0.1 * a.sin()],
                [
                    40.0 * a.cos(),
                    30.0 * a.sin(),
                    1300.0 + 200.0 * (0.5 * a).sin(),
                ],
            )
        })
        .collect();
    let period = 5 * FPS; // 3 s still + 2 s moving
    let mut f = std::io::BufWriter::with_capacity(1 << 22, std::fs::File::create(path)?);
    let mut pos: u64 = 0;
    let put = |f: &mut std::io::BufWriter<std::fs::File>,
               b: &[u8],
               pos: &mut u64|
     -> std::io::Result<()> {
        f.write_all(b)?;
        *pos += b.len() as u64;
        Ok(())
    };
    // bag header placeholder (4096 bytes), patched at the end
    put(&mut f, b"#ROSBAG V2.0\n", &mut pos)?;
    put(&mut f, &vec![0u8; 4096], &mut pos)?;
    let t0: i64 = 1_700_000_000_000_000_000;
    let n = seconds * FPS;
    let mut chunk_infos: Vec<(u64, i64, i64, [u32; 3])> = vec![];
    let mut rng = 0x2545F4914F6CDD1Du64;
    let mut cur = (usize::MAX, Vec::new());
    let mut stills = 0;
    for k in 0..n {
        let ns = t0 + k * 1_000_000_000 / FPS;
        let seg = (k / period) as usize % poses.len();
        let phase = k % period;
        if cur.0 != seg {
            cur = (seg, render(poses[seg].0, poses[seg].1));
        }
        let moving = phase >= 3 * FPS;
        if !moving && phase == 0 {
            stills += 1;
        }
        let shift = if moving {
            (phase - 3 * FPS + 1) as usize * 3
        } else {
            0
        };
        let mut px = vec![0u8; W * H];
        for y in 0..H {
            let src = &cur.1[y * W..(y + 1) * W];
            let dst = &mut px[y * W..(y + 1) * W];
            dst[shift.min(W)..].copy_from_slice(&src[..W - shift.min(W)]);
            // sensor noise, +-2 gray levels, fresh on every frame (8 values per random draw)
            for chunk in dst.chunks_mut(8) {
                rng ^= rng << 13;
                rng ^= rng >> 7;
                rng ^= rng << 17;
                for (i, v) in chunk.iter_mut().enumerate() {
                    let d = ((rng >> (8 * i)) & 3) as i16 - 1;
                    *v = (*v as i16 + d).clamp(0, 255) as u8;
                }
            }
        }
        // one chunk per frame: connections (first chunk), the image, its range, 3 imu-ish messages
        let mut body = vec![];
        if k == 0 {
            body.extend(conn_record(
                0,
                "/camera/image_raw",
                "sensor_msgs/Image",
                "060021388200f6f0f447d0fcd9c64743",
            ));
            body.extend(conn_record(
                1,
                "/lrf/range",
                "sensor_msgs/Range",
                "c005c34273dc426c67a020a87bc24148",
            ));
            body.extend(conn_record(
                2,
                "/chatter",
                "std_msgs/String",
                "992ce8a1687cec8c8bd883ec73ca41d1",
            ));
        }
        let msg = |conn: u32, t: i64, data: &[u8], body: &mut Vec<u8>| {
            let mut h = vec![];
            field(&mut h, "op", &[2]);
            field(&mut h, "conn", &conn.to_le_bytes());
            field(&mut h, "time", &time(t + 5_000_000));
            record(body, &h, data);
        };
        let mut im = ros1_header(ns, "camera");
        im.extend_from_slice(&(H as u32).to_le_bytes());
        im.extend_from_slice(&(W as u32).to_le_bytes());
        im.extend_from_slice(&5u32.to_le_bytes());
        im.extend_from_slice(b"mono8");
        im.push(0);
        im.extend_from_slice(&(W as u32).to_le_bytes());
        im.extend_from_slice(&((W * H) as u32).to_le_bytes());
        im.extend_from_slice(&px);
        msg(0, ns, &im, &mut body);
        let mut r = ros1_header(ns + 3_000_000, "lrf");
        r.push(1);
        for v in [0.01f32, 0.05, 40.0, 1.3 + 0.0001 * seg as f32] {
            r.extend_from_slice(&v.to_le_bytes());
        }
        msg(1, ns + 3_000_000, &r, &mut body);
        for q in 0..3 {
            let s = format!("tick {k} {q}");
            let mut d = (s.len() as u32).to_le_bytes().to_vec();
            d.extend_from_slice(s.as_bytes());
            msg(2, ns + q * 10_000_000, &d, &mut body);
        }
        let mut h = vec![];
        field(&mut h, "op", &[5]);
        field(&mut h, "compression", b"none");
        field(&mut h, "size", &(body.len() as u32).to_le_bytes());
        let mut rec = vec![];
        record(&mut rec, &h, &body);
        chunk_infos.push((pos, ns, ns + 25_000_000, [1, 1, 3]));
        put(&mut f, &rec, &mut pos)?;
    }
    let index_pos = pos;
    let mut tail = vec![];
    tail.extend(conn_record(
        0,
        "/camera/image_raw",
        "sensor_msgs/Image",
        "060021388200f6f0f447d0fcd9c64743",
    ));
    tail.extend(conn_record(
        1,
        "/lrf/range",
        "sensor_msgs/Range",
        "c005c34273dc426c67a020a87bc24148",
    ));
    tail.extend(conn_record(
        2,
        "/chatter",
        "std_msgs/String",
        "992ce8a1687cec8c8bd883ec73ca41d1",
    ));
    for (cp, st, en, counts) in &chunk_infos {
        let mut h = vec![];
        field(&mut h, "op", &[6]);
        field(&mut h, "ver", &1u32.to_le_bytes());
        field(&mut h, "chunk_pos", &cp.to_le_bytes());
        field(&mut h, "start_time", &time(*st));
        field(&mut h, "end_time", &time(*en));
        field(&mut h, "count", &3u32.to_le_bytes());
        let mut d = vec![];
        for (c, n) in counts.iter().enumerate() {
            d.extend_from_slice(&(c as u32).to_le_bytes());
            d.extend_from_slice(&n.to_le_bytes());
        }
        record(&mut tail, &h, &d);
    }
    put(&mut f, &tail, &mut pos)?;
    f.flush()?;
    drop(f);
    // the bag header record, padded to 4096 bytes
    let mut h = vec![];
    field(&mut h, "op", &[3]);
    field(&mut h, "index_pos", &index_pos.to_le_bytes());
    field(&mut h, "conn_count", &3u32.to_le_bytes());
    field(
        &mut h,
        "chunk_count",
        &(chunk_infos.len() as u32).to_le_bytes(),
    );
    let pad = 4096 - 8 - h.len();
    let mut hdr = vec![];
    record(&mut hdr, &h, &vec![b' '; pad]);
    let mut file = std::fs::OpenOptions::new().write(true).open(path)?;
    use std::io::Seek;
    file.seek(std::io::SeekFrom::Start(13))?;
    file.write_all(&hdr)?;
    Ok((pos, stills))
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let seconds: i64 = args.iter().find_map(|a| a.parse().ok()).unwrap_or(120);
    let keep = args.iter().any(|a| a == "--keep");
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../target/bench-bag");
    std::fs::create_dir_all(&dir)?;
    let bag = dir.join(format!("long{seconds}.bag"));
    let stills = if bag.is_file() {
        ((seconds * FPS + 5 * FPS - 1) / (5 * FPS)) as usize
    } else {
        let t = std::time::Instant::now();
        let (bytes, stills) = write_bag(&bag, seconds)?;
        println!(
            "wrote {} ({:.2} GB, {seconds} s of 1280x1024 mono8 at 30 fps + ranges) in {:.1} s",
            bag.display(),
            bytes as f64 / 1e9,
            t.elapsed().as_secs_f64()
        );
        stills
    };
    let out = dir.join("long-ds");
    let _ = std::fs::remove_dir_all(&out);
    let opts = lrfcal_bag::ImportOptions::new(lrfcal::obs::Board {
        cols: 7,
        rows: 5,
        square_mm: 60.0,
    });
    let cpu0 = lrfcal::cputime::process_cpu_seconds();
    let t = std::time::Instant::now();
    let rep = lrfcal_bag::import(&bag, &out, &opts, &|_, _| {})?;
    let wall = t.elapsed().as_secs_f64();
    let cpu = lrfcal::cputime::process_cpu_seconds() - cpu0;
    let span = (rep.span_ns.1 - rep.span_ns.0) as f64 * 1e-9 + 1.0 / FPS as f64;
    println!(
        "imported {} frames ({} searched for the board, found in {}), {} still segments of {stills} recorded, {} views ({} skipped as similar)",
        rep.frames, rep.sampled, rep.detected, rep.segments, rep.views.len(), rep.skipped_similar
    );
    println!(
        "wall {wall:.2} s, process CPU {cpu:.2} s ({} rayon threads): real-time factor {:.1}x by wall time, {:.1}x by CPU time / 2 cores",
        rayon::current_num_threads(),
        span / wall,
        span / (cpu / 2.0)
    );
    for v in &rep.views {
        println!(
            "  {} stamp {:.3} s, still {:.3} .. {:.3} s, {} frames, range {:?} mm",
            v.name,
            (v.stamp_ns - rep.span_ns.0) as f64 * 1e-9,
            (v.segment_start_ns - rep.span_ns.0) as f64 * 1e-9,
            (v.segment_end_ns - rep.span_ns.0) as f64 * 1e-9,
            v.frames,
            v.range_mm
        );
    }
    let _ = std::fs::remove_dir_all(&out);
    if !keep {
        std::fs::remove_file(&bag)?;
    }
    Ok(())
}
