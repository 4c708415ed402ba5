//! The two wire formats of ROS messages, read field by field without copying the payloads:
//! ROS 1 serialisation (little-endian, packed, `u32` length before strings and sequences) and
//! OMG CDR as ROS 2 writes it (a 4-byte encapsulation header giving the byte order, every
//! primitive aligned to its size relative to the end of that header, strings counted with their
//! terminating NUL).

/// A cursor over one serialised message.
pub struct Reader<'a> {
    buf: &'a [u8],
    pos: usize,
    /// Start of the aligned region (CDR: after the encapsulation header); `None` for ROS 1.
    cdr_origin: Option<usize>,
    little: bool,
}

/// Decoding failed: what was being read and where.
#[derive(Debug)]
pub struct WireError(pub String);

impl std::fmt::Display for WireError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

pub type WResult<T> = Result<T, WireError>;

impl<'a> Reader<'a> {
    /// A ROS 1 message.
    pub fn ros1(buf: &'a [u8]) -> Self {
        Self {
            buf,
            pos: 0,
            cdr_origin: None,
            little: true,
        }
    }

    /// A CDR message (with its encapsulation header: 00 00 big-endian, 00 01 little-endian).
    pub fn cdr(buf: &'a [u8]) -> WResult<Self> {
        if buf.len() < 4 {
            return Err(WireError(format!(
                "{} bytes: too short for a CDR message",
                buf.len()
            )));
        }
        let little = match buf[1] {
            0 => false,
            1 => true,
            k => {
                return Err(WireError(format!(
                    "CDR encapsulation {:02x} {k:02x} is neither CDR_BE nor CDR_LE",
                    buf[0]
                )))
            }
        };
        Ok(Self {
            buf,
            pos: 4,
            cdr_origin: Some(4),
            little,
        })
    }

    fn align(&mut self, n: usize) {
        if let Some(o) = self.cdr_origin {
            let r = (self.pos - o) % n;
            if r != 0 {
                self.pos += n - r;
            }
        }
    }

    pub fn bytes(&mut self, n: usize, what: &str) -> WResult<&'a [u8]> {
        let end = self.pos.checked_add(n).filter(|&e| e <= self.buf.len());
        match end {
            Some(e) => {
                let s = &self.buf[self.pos..e];
                self.pos = e;
                Ok(s)
            }
            None => Err(WireError(format!(
                "message ends inside {what} ({n} bytes wanted at byte {}, message is {} bytes)",
                self.pos,
                self.buf.len()
            ))),
        }
    }

    fn fixed<const N: usize>(&mut self, what: &str) -> WResult<[u8; N]> {
        self.align(N);
        let s = self.bytes(N, what)?;
        let mut a = [0u8; N];
        a.copy_from_slice(s);
        if !self.little {
            a.reverse();
        }
        Ok(a)
    }

    pub fn u8(&mut self, what: &str) -> WResult<u8> {
        Ok(self.bytes(1, what)?[0])
    }
    pub fn u32(&mut self, what: &str) -> WResult<u32> {
        Ok(u32::from_le_bytes(self.fixed::<4>(what)?))
    }
    pub fn i32(&mut self, what: &str) -> WResult<i32> {
        Ok(i32::from_le_bytes(self.fixed::<4>(what)?))
    }
    pub fn f32(&mut self, what: &str) -> WResult<f32> {
        Ok(f32::from_le_bytes(self.fixed::<4>(what)?))
    }
    pub fn f64(&mut self, what: &str) -> WResult<f64> {
        Ok(f64::from_le_bytes(self.fixed::<8>(what)?))
    }

    /// A string (ROS 1: `u32` length, no NUL; CDR: `u32` length counting the NUL).
    pub fn string(&mut self, what: &str) -> WResult<String> {
        let n = self.u32(what)? as usize;
        let s = self.bytes(n, what)?;
        let s = if self.cdr_origin.is_some() {
            s.strip_suffix(&[0]).unwrap_or(s)
        } else {
            s
        };
        Ok(String::from_utf8_lossy(s).into_owned())
    }

    /// A `uint8[]` sequence, borrowed.
    pub fn byte_seq(&mut self, what: &str) -> WResult<&'a [u8]> {
        let n = self.u32(what)? as usize;
        self.bytes(n, what)
    }

    /// A `float32[]` sequence.
    pub fn f32_seq(&mut self, what: &str) -> WResult<Vec<f32>> {
        let n = self.u32(what)? as usize;
        if n > self.buf.len() {
            return Err(WireError(format!(
                "{what}: {n} elements in a {}-byte message",
                self.buf.len()
            )));
        }
        (0..n).map(|_| self.f32(what)).collect()
    }

    /// `n` doubles (a fixed array).
    pub fn f64_array(&mut self, n: usize, what: &str) -> WResult<Vec<f64>> {
        (0..n).map(|_| self.f64(what)).collect()
    }

    /// A `float64[]` sequence.
    pub fn f64_seq(&mut self, what: &str) -> WResult<Vec<f64>> {
        let n = self.u32(what)? as usize;
        if n > self.buf.len() {
            return Err(WireError(format!(
                "{what}: {n} elements in a {}-byte message",
                self.buf.len()
            )));
        }
        self.f64_array(n, what)
    }

    pub fn is_ros1(&self) -> bool {
        self.cdr_origin.is_none()
    }

    /// std_msgs/Header: returns the stamp in ns (ROS 1 has a `seq` first).
    pub fn header(&mut self) -> WResult<i64> {
        if self.is_ros1() {
            self.u32("header.seq")?;
        }
        let sec = self.i32("header.stamp.sec")?;
        let nsec = self.u32("header.stamp.nsec")?;
        self.string("header.frame_id")?;
        Ok(sec as i64 * 1_000_000_000 + nsec as i64)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cdr_aligns_after_the_encapsulation_header_and_strips_the_nul() {
        // CDR_LE, string "ab" (len 3 with NUL), pad to 4, u32 7, pad to 8, f64 1.5
        let mut b = vec![0u8, 1, 0, 0];
        b.extend_from_slice(&3u32.to_le_bytes());
        b.extend_from_slice(b"ab\0");
        b.push(0); // pad: pos 11 -> 12 (offset 8 from the origin)
        b.extend_from_slice(&7u32.to_le_bytes());
        b.extend_from_slice(&[0; 4]); // offset 12 -> 16
        b.extend_from_slice(&1.5f64.to_le_bytes());
        let mut r = Reader::cdr(&b).unwrap();
        assert_eq!(r.string("s").unwrap(), "ab");
        assert_eq!(r.u32("u").unwrap(), 7);
        assert_eq!(r.f64("d").unwrap(), 1.5);
        assert!(r.u8("past the end").is_err());
    }

    #[test]
    fn big_endian_cdr_and_ros1_strings() {
        let mut b = vec![0u8, 0, 0, 0];
        b.extend_from_slice(&258u32.to_be_bytes());
        assert_eq!(Reader::cdr(&b).unwrap().u32("x").unwrap(), 258);
        let mut b = 2u32.to_le_bytes().to_vec();
        b.extend_from_slice(b"hi");
        assert_eq!(Reader::ros1(&b).string("s").unwrap(), "hi");
    }
}
