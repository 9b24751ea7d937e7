//! The serial wire frame from the pad receiver (Arduino Mega) to the host,
//! and a streaming decoder. Layout (little-endian), see `docs/wire-format.md`:
//!
//! | offset | size | field |
//! |---|---|---|
//! | 0 | 2 | sync `0xA5 0x5A` |
//! | 2 | 2 | sequence number, u16, +1 per frame, wraps |
//! | 4 | 1 | fresh mask: bit k set = count k is a new HX711 conversion |
//! | 5 | 18 | six signed 24-bit counts: left cells 0,1,2 then right cells 0,1,2 |
//! | 23 | 2 | CRC-16/CCITT-FALSE over bytes 2..23 |
//!
//! The decoder keeps at most one partial frame (a fixed 25-byte buffer): it
//! never allocates, never panics, and resynchronises on the next sync pair
//! after garbage or a CRC failure (it retries from the byte after a failed
//! sync, so a real frame hidden behind a false sync is not lost).

/// First sync byte.
pub const SYNC0: u8 = 0xA5;
/// Second sync byte.
pub const SYNC1: u8 = 0x5A;
/// Bytes per frame.
pub const FRAME_LEN: usize = 25;

/// One decoded frame: raw counts of both pads.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Frame {
    /// Sequence number (wraps at 2^16).
    pub seq: u16,
    /// Bit `3·pad + cell` set when that count is a fresh conversion.
    pub fresh: u8,
    /// Raw counts, `[pad][cell]`, pad 0 = left, 1 = right.
    pub counts: [[i32; 3]; 2],
}

const CRC_TABLE: [u16; 256] = {
    let mut t = [0u16; 256];
    let mut i = 0;
    while i < 256 {
        let mut c = (i as u16) << 8;
        let mut k = 0;
        while k < 8 {
            c = if c & 0x8000 != 0 {
                (c << 1) ^ 0x1021
            } else {
                c << 1
            };
            k += 1;
        }
        t[i] = c;
        i += 1;
    }
    t
};

/// CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF, no reflection, no xorout);
/// check value for "123456789" is 0x29B1.
pub fn crc16(bytes: &[u8]) -> u16 {
    let mut crc = 0xFFFFu16;
    for &b in bytes {
        crc = (crc << 8) ^ CRC_TABLE[usize::from((crc >> 8) as u8 ^ b)];
    }
    crc
}

fn put_i24(out: &mut [u8], v: i32) {
    let v = v.clamp(-(1 << 23), (1 << 23) - 1) as u32;
    out[0] = v as u8;
    out[1] = (v >> 8) as u8;
    out[2] = (v >> 16) as u8;
}

fn get_i24(b: &[u8]) -> i32 {
    let u = u32::from(b[0]) | (u32::from(b[1]) << 8) | (u32::from(b[2]) << 16);
    ((u << 8) as i32) >> 8
}

/// Encode a frame. Counts outside the signed 24-bit range saturate (as the
/// HX711 itself does).
pub fn encode(frame: &Frame) -> [u8; FRAME_LEN] {
    let mut b = [0u8; FRAME_LEN];
    b[0] = SYNC0;
    b[1] = SYNC1;
    b[2..4].copy_from_slice(&frame.seq.to_le_bytes());
    b[4] = frame.fresh & 0x3F;
    for pad in 0..2 {
        for cell in 0..3 {
            let o = 5 + 3 * (3 * pad + cell);
            put_i24(&mut b[o..o + 3], frame.counts[pad][cell]);
        }
    }
    let crc = crc16(&b[2..23]);
    b[23..25].copy_from_slice(&crc.to_le_bytes());
    b
}

enum Parse {
    Ok(Frame),
    NotSync,
    BadCrc,
}

#[inline]
fn parse(b: &[u8]) -> Parse {
    debug_assert!(b.len() >= FRAME_LEN);
    if b[0] != SYNC0 || b[1] != SYNC1 {
        return Parse::NotSync;
    }
    let crc = u16::from_le_bytes([b[23], b[24]]);
    if crc16(&b[2..23]) != crc {
        return Parse::BadCrc;
    }
    let mut counts = [[0i32; 3]; 2];
    for (pad, row) in counts.iter_mut().enumerate() {
        for (cell, c) in row.iter_mut().enumerate() {
            let o = 5 + 3 * (3 * pad + cell);
            *c = get_i24(&b[o..o + 3]);
        }
    }
    Parse::Ok(Frame {
        seq: u16::from_le_bytes([b[2], b[3]]),
        fresh: b[4],
        counts,
    })
}

/// Decoder statistics.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
pub struct DecoderStats {
    /// Frames decoded.
    pub frames: u64,
    /// Candidates with a sync pair whose CRC did not match.
    pub crc_failures: u64,
    /// Bytes discarded while searching for a frame (garbage, and the first
    /// byte of every failed candidate).
    pub skipped_bytes: u64,
    /// Sequence discontinuities (a frame whose seq is not last + 1).
    pub gaps: u64,
    /// Frames missing according to the sequence numbers (sum over gaps of
    /// the forward distance − 1; a backward jump or repeat counts as a gap
    /// with no missing frames).
    pub missing_frames: u64,
}

/// Streaming frame decoder: feed it byte chunks of any size.
#[derive(Debug, Clone)]
pub struct Decoder {
    buf: [u8; FRAME_LEN],
    len: usize,
    last_seq: Option<u16>,
    stats: DecoderStats,
}

impl Default for Decoder {
    fn default() -> Self {
        Self::new()
    }
}

impl Decoder {
    pub fn new() -> Self {
        Self {
            buf: [0; FRAME_LEN],
            len: 0,
            last_seq: None,
            stats: DecoderStats::default(),
        }
    }

    /// Counters so far.
    pub fn stats(&self) -> DecoderStats {
        self.stats
    }

    /// Bytes held back as the start of a possible frame (always < 25).
    pub fn pending(&self) -> usize {
        self.len
    }

    fn accept(&mut self, frame: Frame, on_frame: &mut impl FnMut(Frame)) {
        self.stats.frames += 1;
        if let Some(last) = self.last_seq {
            let ahead = frame.seq.wrapping_sub(last);
            if ahead != 1 {
                self.stats.gaps += 1;
                if ahead != 0 && ahead < 0x8000 {
                    self.stats.missing_frames += u64::from(ahead - 1);
                }
            }
        }
        self.last_seq = Some(frame.seq);
        on_frame(frame);
    }

    /// Index of the first possible frame start in `b` (a SYNC0 followed by
    /// SYNC1, or a SYNC0 as the last byte), or `b.len()`.
    fn candidate(b: &[u8]) -> usize {
        let mut k = 0;
        while k < b.len() {
            if b[k] == SYNC0 && (k + 1 == b.len() || b[k + 1] == SYNC1) {
                return k;
            }
            k += 1;
        }
        b.len()
    }

    /// Drop the held-back candidate's first byte and keep the rest from
    /// the next candidate on.
    fn resync(&mut self) {
        let k = 1 + Self::candidate(&self.buf[1..self.len]);
        self.stats.skipped_bytes += k as u64;
        self.buf.copy_within(k..self.len, 0);
        self.len -= k;
    }

    /// Feed a chunk; `on_frame` is called for every complete valid frame.
    pub fn feed(&mut self, mut chunk: &[u8], mut on_frame: impl FnMut(Frame)) {
        // 1. Complete a held-back partial candidate.
        while self.len > 0 && !chunk.is_empty() {
            if self.len == 1 {
                // A lone SYNC0: its next byte decides whether it starts a frame.
                self.buf[1] = chunk[0];
                chunk = &chunk[1..];
                self.len = 2;
                if self.buf[1] != SYNC1 {
                    self.resync();
                }
                continue;
            }
            let take = (FRAME_LEN - self.len).min(chunk.len());
            self.buf[self.len..self.len + take].copy_from_slice(&chunk[..take]);
            self.len += take;
            chunk = &chunk[take..];
            if self.len < FRAME_LEN {
                break;
            }
            match parse(&self.buf) {
                Parse::Ok(f) => {
                    self.len = 0;
                    self.accept(f, &mut on_frame);
                }
                bad => {
                    if matches!(bad, Parse::BadCrc) {
                        self.stats.crc_failures += 1;
                    }
                    self.resync();
                }
            }
        }
        if chunk.is_empty() {
            return;
        }
        // 2. Fast path over the chunk itself.
        let mut i = 0;
        while i + FRAME_LEN <= chunk.len() {
            match parse(&chunk[i..]) {
                Parse::Ok(f) => {
                    i += FRAME_LEN;
                    self.accept(f, &mut on_frame);
                }
                Parse::BadCrc => {
                    self.stats.crc_failures += 1;
                    self.stats.skipped_bytes += 1;
                    i += 1;
                }
                Parse::NotSync => {
                    self.stats.skipped_bytes += 1;
                    i += 1;
                }
            }
        }
        // 3. Hold back the tail from its first candidate.
        let tail = &chunk[i..];
        let k = Self::candidate(tail);
        self.stats.skipped_bytes += k as u64;
        self.buf[..tail.len() - k].copy_from_slice(&tail[k..]);
        self.len = tail.len() - k;
    }

    /// Decode a whole byte buffer into frames (convenience for replays).
    pub fn decode_all(&mut self, bytes: &[u8]) -> Vec<Frame> {
        let mut out = Vec::with_capacity(bytes.len() / FRAME_LEN);
        self.feed(bytes, |f| out.push(f));
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crc_check_value() {
        // CRC-16/CCITT-FALSE catalogue check value.
        assert_eq!(crc16(b"123456789"), 0x29B1);
    }

    #[test]
    fn i24_round_trip_and_saturation() {
        let mut b = [0u8; 3];
        for v in [0, 1, -1, 8_388_607, -8_388_608, 123_456, -654_321] {
            put_i24(&mut b, v);
            assert_eq!(get_i24(&b), v);
        }
        put_i24(&mut b, 9_000_000);
        assert_eq!(get_i24(&b), 8_388_607);
        put_i24(&mut b, -9_000_000);
        assert_eq!(get_i24(&b), -8_388_608);
    }

    #[test]
    fn frame_round_trip_and_gap_count() {
        let frames: Vec<Frame> = [0u16, 1, 2, 5, 6]
            .iter()
            .map(|&seq| Frame {
                seq,
                fresh: 0x3F,
                counts: [[1, -2, 3], [i32::from(seq), -8_388_608, 8_388_607]],
            })
            .collect();
        let bytes: Vec<u8> = frames.iter().flat_map(encode).collect();
        let mut d = Decoder::new();
        assert_eq!(d.decode_all(&bytes), frames);
        let s = d.stats();
        assert_eq!(
            (s.frames, s.gaps, s.missing_frames, s.crc_failures),
            (5, 1, 2, 0)
        );
    }

    #[test]
    fn corrupted_frame_is_counted_and_next_one_found() {
        let a = encode(&Frame {
            seq: 7,
            ..Frame::default()
        });
        let mut b = encode(&Frame {
            seq: 8,
            ..Frame::default()
        });
        b[10] ^= 0x40;
        let c = encode(&Frame {
            seq: 9,
            ..Frame::default()
        });
        let bytes = [&a[..], &b[..], &c[..]].concat();
        let mut d = Decoder::new();
        let got = d.decode_all(&bytes);
        assert_eq!(got.iter().map(|f| f.seq).collect::<Vec<_>>(), vec![7, 9]);
        let s = d.stats();
        assert_eq!(s.crc_failures, 1);
        assert_eq!((s.gaps, s.missing_frames), (1, 1));
        assert_eq!(s.skipped_bytes, FRAME_LEN as u64);
    }
}
