//! The containers: ROS 1 `.bag` (the `rosbag` crate: uncompressed, bz2 and lz4 chunks), ROS 2
//! bags (a folder with `metadata.yaml` and sqlite3 (`rusqlite`) or MCAP (`mcap`) storage) and a
//! bare `.mcap` / `.db3` file. All give the same thing: topics with their types, and the messages
//! of chosen topics in file order with their serialised bytes borrowed.

use crate::error::{secs, BagError};
use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};

/// One topic of a bag.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TopicInfo {
    pub name: String,
    /// ROS 1 spelling (`sensor_msgs/Image`), also for ROS 2 bags.
    pub msg_type: String,
    pub count: u64,
}

/// One message: topic, the bag's record (log) time, serialised bytes.
pub struct RawMsg<'a> {
    pub topic: &'a str,
    pub log_ns: i64,
    pub data: &'a [u8],
}

enum Storage {
    Ros1(rosbag::RosBag),
    Mcap(Vec<u8>),
    Sqlite(rusqlite::Connection),
}

/// One storage file of a bag (a split ROS 2 bag has several, in recording order).
struct Part {
    /// The file, for messages about it.
    path: PathBuf,
    storage: Storage,
}

/// An opened bag.
pub struct Bag {
    pub path: PathBuf,
    parts: Vec<Part>,
    topics: Vec<TopicInfo>,
}

fn normalise_type(t: &str) -> String {
    t.replace("/msg/", "/")
}

fn cerr(bag: &Path, msg: impl Into<String>) -> BagError {
    BagError::Container {
        bag: bag.to_path_buf(),
        msg: msg.into(),
    }
}

/// The storage file(s) and kind named by a ROS 2 `metadata.yaml` (read line by line: we only need
/// `storage_identifier` and `relative_file_paths`).
fn ros2_metadata(dir: &Path) -> Result<(String, Vec<PathBuf>), BagError> {
    let mp = dir.join("metadata.yaml");
    let text = std::fs::read_to_string(&mp).map_err(|e| BagError::Io {
        bag: mp.clone(),
        source: e,
    })?;
    let mut storage = None;
    let mut files = vec![];
    let mut in_files = false;
    for line in text.lines() {
        let t = line.trim();
        if let Some(v) = t.strip_prefix("storage_identifier:") {
            storage = Some(v.trim().trim_matches('"').trim_matches('\'').to_string());
        }
        if t.starts_with("relative_file_paths:") {
            in_files = true;
            continue;
        }
        if in_files {
            if let Some(v) = t.strip_prefix("- ") {
                files.push(dir.join(v.trim().trim_matches('"').trim_matches('\'')));
                continue;
            }
            in_files = false;
        }
    }
    let storage = storage.ok_or_else(|| cerr(&mp, "no storage_identifier in metadata.yaml"))?;
    if files.is_empty() {
        return Err(cerr(&mp, "no relative_file_paths in metadata.yaml"));
    }
    Ok((storage, files))
}

impl Bag {
    /// Open a bag: a ROS 1 `.bag` file, a ROS 2 bag folder, or a bare `.mcap` / `.db3` file
    /// (told apart by their first bytes, not their names).
    pub fn open(path: &Path) -> Result<Bag, BagError> {
        let files = if path.is_dir() {
            let (storage, files) = ros2_metadata(path)?;
            if !matches!(storage.as_str(), "sqlite3" | "mcap") {
                return Err(cerr(
                    path,
                    format!("storage '{storage}' of metadata.yaml: only sqlite3 and mcap are read"),
                ));
            }
            files
        } else {
            vec![path.to_path_buf()]
        };
        let parts = files
            .iter()
            .map(|f| Part::open(f))
            .collect::<Result<Vec<_>, _>>()?;
        if parts.len() > 1 && parts.iter().any(|p| !p.is_cdr()) {
            return Err(cerr(
                path,
                "a ROS 2 bag folder names a ROS 1 bag among its files",
            ));
        }
        let mut bag = Bag {
            path: path.to_path_buf(),
            parts,
            topics: vec![],
        };
        let mut map = BTreeMap::new();
        for p in &bag.parts {
            p.read_topics(&mut map)?;
        }
        bag.topics = map.into_values().collect();
        Ok(bag)
    }

    /// The topics, sorted by name.
    pub fn topics(&self) -> &[TopicInfo] {
        &self.topics
    }

    /// A bag with these topics and no messages (unit tests of the topic choice).
    #[cfg(test)]
    pub(crate) fn with_topics(path: &str, topics: Vec<TopicInfo>) -> Bag {
        Bag {
            path: PathBuf::from(path),
            parts: vec![],
            topics,
        }
    }

    /// ROS 2 storage: messages are CDR.
    pub fn is_cdr(&self) -> bool {
        self.parts.iter().all(Part::is_cdr)
    }

    /// Call `f` on every message of `topics` (all topics when `None`), in file order (the files
    /// of a split bag one after the other, as recorded).
    pub fn for_each(
        &self,
        topics: Option<&[&str]>,
        f: &mut dyn FnMut(RawMsg<'_>) -> Result<(), BagError>,
    ) -> Result<(), BagError> {
        for p in &self.parts {
            p.for_each(topics, f)?;
        }
        Ok(())
    }
}

impl Part {
    fn open(file: &Path) -> Result<Part, BagError> {
        let io = |e| BagError::Io {
            bag: file.to_path_buf(),
            source: e,
        };
        let file = file.to_path_buf();
        let mut head = [0u8; 16];
        {
            use std::io::Read;
            let mut f = std::fs::File::open(&file).map_err(io)?;
            let mut n = 0;
            while n < head.len() {
                match f.read(&mut head[n..]).map_err(io)? {
                    0 => break,
                    k => n += k,
                }
            }
        }
        let storage = if head.starts_with(b"#ROSBAG V2.0") {
            ros1_check_index(&file)?;
            Storage::Ros1(rosbag::RosBag::new(&file).map_err(|e| {
                cerr(
                    &file,
                    format!("not a readable ROS 1 bag: {e} (truncated? try `rosbag reindex`)"),
                )
            })?)
        } else if head.starts_with(b"#ROSBAG") {
            return Err(cerr(
                &file,
                "ROS bag format older than 2.0: convert it with `rosbag fix`",
            ));
        } else if head.starts_with(b"\x89MCAP") {
            Storage::Mcap(std::fs::read(&file).map_err(io)?)
        } else if head.starts_with(b"SQLite format 3\0") {
            let c = rusqlite::Connection::open_with_flags(
                &file,
                rusqlite::OpenFlags::SQLITE_OPEN_READ_ONLY,
            )
            .map_err(|e| cerr(&file, format!("cannot open the sqlite3 bag: {e}")))?;
            Storage::Sqlite(c)
        } else {
            return Err(cerr(
                &file,
                "neither a ROS 1 bag (#ROSBAG V2.0), an MCAP file nor a ROS 2 sqlite3 database",
            ));
        };
        Ok(Part {
            path: file,
            storage,
        })
    }

    fn is_cdr(&self) -> bool {
        !matches!(self.storage, Storage::Ros1(_))
    }

    /// Add this file's topics and message counts to `map`.
    fn read_topics(&self, map: &mut BTreeMap<String, TopicInfo>) -> Result<(), BagError> {
        match &self.storage {
            Storage::Ros1(b) => {
                let mut conns: HashMap<u32, (String, String)> = HashMap::new();
                let mut counts: HashMap<u32, u64> = HashMap::new();
                for r in b.index_records() {
                    match r {
                        Ok(rosbag::IndexRecord::Connection(c)) => {
                            conns.insert(c.id, (c.topic.to_string(), c.tp.to_string()));
                        }
                        Ok(rosbag::IndexRecord::ChunkInfo(ci)) => {
                            for e in ci.entries() {
                                *counts.entry(e.conn_id).or_default() += e.count as u64;
                            }
                        }
                        Ok(_) => {}
                        Err(e) => {
                            return Err(cerr(
                                &self.path,
                                format!(
                                    "its index cannot be read ({e}): the bag is truncated or was not closed{}",
                                    self.ros1_last_message()
                                ),
                            ))
                        }
                    }
                }
                for (id, (topic, tp)) in conns {
                    let e = map.entry(topic.clone()).or_insert(TopicInfo {
                        name: topic,
                        msg_type: normalise_type(&tp),
                        count: 0,
                    });
                    e.count += counts.get(&id).copied().unwrap_or(0);
                }
            }
            Storage::Mcap(buf) => {
                let summary = mcap::Summary::read(buf)
                    .map_err(|e| cerr(&self.path, format!("MCAP summary: {e}")))?;
                match summary {
                    Some(s) if !s.channels.is_empty() => {
                        for (id, ch) in &s.channels {
                            let tp = ch
                                .schema
                                .as_ref()
                                .map(|s| s.name.clone())
                                .unwrap_or_default();
                            let n = s
                                .stats
                                .as_ref()
                                .and_then(|st| st.channel_message_counts.get(id).copied())
                                .unwrap_or(0);
                            let e = map.entry(ch.topic.clone()).or_insert(TopicInfo {
                                name: ch.topic.clone(),
                                msg_type: normalise_type(&tp),
                                count: 0,
                            });
                            e.count += n;
                        }
                    }
                    _ => {
                        // no summary (a recording cut short): one pass over the messages
                        let stream = mcap::MessageStream::new(buf).map_err(|e| {
                            cerr(&self.path, format!("not a readable MCAP file: {e}"))
                        })?;
                        let mut last = None;
                        for m in stream {
                            let m = m.map_err(|e| {
                                cerr(
                                    &self.path,
                                    format!("MCAP file ends or is corrupt ({e}){}", last_at(&last)),
                                )
                            })?;
                            let tp = m
                                .channel
                                .schema
                                .as_ref()
                                .map(|s| s.name.clone())
                                .unwrap_or_default();
                            let e = map.entry(m.channel.topic.clone()).or_insert(TopicInfo {
                                name: m.channel.topic.clone(),
                                msg_type: normalise_type(&tp),
                                count: 0,
                            });
                            e.count += 1;
                            last = Some((m.channel.topic.clone(), m.log_time as i64));
                        }
                    }
                }
            }
            Storage::Sqlite(c) => {
                let q = "SELECT t.name, t.type, (SELECT COUNT(*) FROM messages m WHERE m.topic_id = t.id) FROM topics t";
                let mut st = c
                    .prepare(q)
                    .map_err(|e| cerr(&self.path, format!("not a ROS 2 sqlite3 bag: {e}")))?;
                let rows = st
                    .query_map([], |r| {
                        Ok((
                            r.get::<_, String>(0)?,
                            r.get::<_, String>(1)?,
                            r.get::<_, i64>(2)?,
                        ))
                    })
                    .map_err(|e| cerr(&self.path, format!("cannot list topics: {e}")))?;
                for r in rows {
                    let (name, tp, n) =
                        r.map_err(|e| cerr(&self.path, format!("cannot list topics: {e}")))?;
                    let e = map.entry(name.clone()).or_insert(TopicInfo {
                        name,
                        msg_type: normalise_type(&tp),
                        count: 0,
                    });
                    e.count += n.max(0) as u64;
                }
            }
        }
        Ok(())
    }

    /// ", last complete message: TOPIC at T" of a damaged ROS 1 bag (a pass over its chunks).
    fn ros1_last_message(&self) -> String {
        let mut last = None;
        let _ = self.for_each(None, &mut |m| {
            last = Some((m.topic.to_string(), m.log_ns));
            Ok(())
        });
        last_at(&last)
    }

    /// Call `f` on every message of `topics` (all topics when `None`), in file order.
    fn for_each(
        &self,
        topics: Option<&[&str]>,
        f: &mut dyn FnMut(RawMsg<'_>) -> Result<(), BagError>,
    ) -> Result<(), BagError> {
        let wanted = |t: &str| topics.is_none_or(|ts| ts.contains(&t));
        match &self.storage {
            Storage::Ros1(b) => {
                let mut conns: HashMap<u32, String> = HashMap::new();
                let mut last: Option<(String, i64)> = None;
                let damaged = |e: &dyn std::fmt::Display, last: &Option<(String, i64)>| {
                    cerr(
                        &self.path,
                        format!("the bag is truncated or corrupt ({e}){}", last_at(last)),
                    )
                };
                for rec in b.chunk_records() {
                    let rec = rec.map_err(|e| damaged(&e, &last))?;
                    let rosbag::ChunkRecord::Chunk(ch) = rec else {
                        continue;
                    };
                    for m in ch.messages() {
                        match m.map_err(|e| damaged(&e, &last))? {
                            rosbag::MessageRecord::Connection(c) => {
                                conns.insert(c.id, c.topic.to_string());
                            }
                            rosbag::MessageRecord::MessageData(md) => {
                                let Some(topic) = conns.get(&md.conn_id) else {
                                    return Err(cerr(
                                        &self.path,
                                        format!(
                                            "message of unknown connection {} at {}",
                                            md.conn_id,
                                            secs(md.time as i64)
                                        ),
                                    ));
                                };
                                let log_ns = md.time as i64;
                                if wanted(topic) {
                                    f(RawMsg {
                                        topic,
                                        log_ns,
                                        data: md.data,
                                    })?;
                                }
                                last = Some((topic.clone(), log_ns));
                            }
                        }
                    }
                }
            }
            Storage::Mcap(buf) => {
                let stream = mcap::MessageStream::new(buf)
                    .map_err(|e| cerr(&self.path, format!("not a readable MCAP file: {e}")))?;
                let mut last: Option<(String, i64)> = None;
                for m in stream {
                    let m = m.map_err(|e| {
                        cerr(
                            &self.path,
                            format!("MCAP file ends or is corrupt ({e}){}", last_at(&last)),
                        )
                    })?;
                    if wanted(&m.channel.topic) {
                        f(RawMsg {
                            topic: &m.channel.topic,
                            log_ns: m.log_time as i64,
                            data: &m.data,
                        })?;
                    }
                    last = Some((m.channel.topic.clone(), m.log_time as i64));
                }
            }
            Storage::Sqlite(c) => {
                let q = "SELECT t.name, m.timestamp, m.data FROM messages m JOIN topics t ON m.topic_id = t.id ORDER BY m.timestamp, m.id";
                let mut st = c
                    .prepare(q)
                    .map_err(|e| cerr(&self.path, format!("not a ROS 2 sqlite3 bag: {e}")))?;
                let mut rows = st
                    .query([])
                    .map_err(|e| cerr(&self.path, format!("cannot read messages: {e}")))?;
                let mut last: Option<(String, i64)> = None;
                loop {
                    let row = rows.next().map_err(|e| {
                        cerr(
                            &self.path,
                            format!("cannot read messages ({e}){}", last_at(&last)),
                        )
                    })?;
                    let Some(row) = row else { break };
                    let rerr =
                        |e: rusqlite::Error| cerr(&self.path, format!("bad message row: {e}"));
                    let topic: String = row.get(0).map_err(rerr)?;
                    let log_ns: i64 = row.get(1).map_err(rerr)?;
                    if wanted(&topic) {
                        let data = row
                            .get_ref(2)
                            .map_err(rerr)?
                            .as_blob()
                            .map_err(|e| rerr(e.into()))?;
                        f(RawMsg {
                            topic: &topic,
                            log_ns,
                            data,
                        })?;
                    }
                    last = Some((topic, log_ns));
                }
            }
        }
        Ok(())
    }
}

/// The `rosbag` crate indexes its memory map with the header's `index_pos` unchecked (a panic on
/// a truncated bag): read the bag header record ourselves and refuse an index past the end.
fn ros1_check_index(file: &Path) -> Result<(), BagError> {
    let io = |e| BagError::Io {
        bag: file.to_path_buf(),
        source: e,
    };
    let mut f = std::fs::File::open(file).map_err(io)?;
    let len = f.metadata().map_err(io)?.len();
    let mut bytes = vec![];
    std::io::Read::read_to_end(&mut std::io::Read::take(&mut f, 8192), &mut bytes).map_err(io)?;
    let u32_at = |p: usize| -> Option<usize> {
        bytes
            .get(p..p + 4)
            .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as usize)
    };
    let mut index_pos = None;
    let start = 13; // "#ROSBAG V2.0\n"
    if let Some(hlen) = u32_at(start) {
        let mut p = start + 4;
        let end = (start + 4).saturating_add(hlen).min(bytes.len());
        while p + 4 <= end {
            let Some(flen) = u32_at(p) else { break };
            let f = bytes
                .get(p + 4..(p + 4).saturating_add(flen).min(end))
                .unwrap_or(&[]);
            if let Some(v) = f.strip_prefix(b"index_pos=") {
                if v.len() >= 8 {
                    index_pos = Some(u64::from_le_bytes([
                        v[0], v[1], v[2], v[3], v[4], v[5], v[6], v[7],
                    ]));
                }
            }
            p += 4 + flen;
        }
    }
    match index_pos {
        Some(ip) if ip > 0 && ip < len => Ok(()),
        Some(ip) => Err(cerr(
            file,
            format!(
                "the bag is truncated or was not closed: its index at byte {ip} lies beyond its end ({len} bytes){} (`rosbag reindex` can rebuild it)",
                ros1_scan_last(file)
            ),
        )),
        None => Err(cerr(file, "no index_pos in the ROS 1 bag header: corrupt bag")),
    }
}

/// The last complete message of a damaged ROS 1 bag, read record by record (connection and
/// message records, in chunks or not), as "; the last complete message is on T at S".
fn ros1_scan_last(file: &Path) -> String {
    let Ok(bytes) = std::fs::read(file) else {
        return String::new();
    };
    let mut conns: HashMap<u32, String> = HashMap::new();
    let mut last: Option<(String, i64)> = None;
    walk_records(&bytes, 13, &mut conns, &mut last, 0);
    last_at(&last)
}

fn walk_records(
    b: &[u8],
    mut p: usize,
    conns: &mut HashMap<u32, String>,
    last: &mut Option<(String, i64)>,
    depth: u8,
) {
    let u32_at = |p: usize| -> Option<usize> {
        b.get(p..p + 4)
            .map(|x| u32::from_le_bytes([x[0], x[1], x[2], x[3]]) as usize)
    };
    while let Some(hlen) = u32_at(p) {
        let hs = p + 4;
        let Some(he) = hs.checked_add(hlen).filter(|&e| e <= b.len()) else {
            return;
        };
        let Some(dlen) = u32_at(he) else { return };
        let ds = he + 4;
        // a record cut by the end of the file: only a chunk's complete part is still read
        let (de, cut) = match ds.checked_add(dlen).filter(|&e| e <= b.len()) {
            Some(e) => (e, false),
            None => (b.len(), true),
        };
        let (mut op, mut conn, mut time, mut topic, mut compression) =
            (0u8, None, None, None, None);
        let mut q = hs;
        while q + 4 <= he {
            let Some(fl) = u32_at(q) else { break };
            let Some(f) = b.get(q + 4..(q + 4).saturating_add(fl).min(he)) else {
                break;
            };
            if let Some(eq) = f.iter().position(|&c| c == b'=') {
                let (k, v) = (&f[..eq], &f[eq + 1..]);
                match k {
                    b"op" if !v.is_empty() => op = v[0],
                    b"conn" if v.len() >= 4 => {
                        conn = Some(u32::from_le_bytes([v[0], v[1], v[2], v[3]]))
                    }
                    b"time" if v.len() >= 8 => {
                        let s = u32::from_le_bytes([v[0], v[1], v[2], v[3]]) as i64;
                        let n = u32::from_le_bytes([v[4], v[5], v[6], v[7]]) as i64;
                        time = Some(s * 1_000_000_000 + n)
                    }
                    b"topic" => topic = Some(String::from_utf8_lossy(v).into_owned()),
                    b"compression" => compression = Some(v.to_vec()),
                    _ => {}
                }
            }
            q += 4 + fl;
        }
        match op {
            7 => {
                if let (Some(c), Some(t)) = (conn, topic) {
                    conns.insert(c, t);
                }
            }
            2 if !cut => {
                if let (Some(c), Some(t)) = (conn, time) {
                    if let Some(tp) = conns.get(&c) {
                        *last = Some((tp.clone(), t));
                    }
                }
            }
            5 if depth == 0 && compression.as_deref() == Some(b"none") => {
                walk_records(&b[ds..de], 0, conns, last, 1)
            }
            _ => {}
        }
        if cut {
            return;
        }
        p = de;
    }
}

fn last_at(last: &Option<(String, i64)>) -> String {
    match last {
        Some((t, ns)) => format!("; the last complete message is on {t} at {}", secs(*ns)),
        None => "; no complete message before the damage".into(),
    }
}
