//! Byte-stream framing (RS-232, USB CDC, ptys): each packet is sent as
//! `COBS(packet ‖ CRC-32 LE) ‖ 0x00`. COBS removes every zero from the frame,
//! so a zero always ends a frame: a receiver that joins mid-stream or sees
//! garbage resynchronises at the next zero and loses only the damaged frames.
//! A sender starts its stream with one 0x00, so line noise from before it
//! cannot merge into its first frame.

use super::CRC32;
use crate::protocol::{MAX_PACKET_LEN, Packet};

/// Longest encoded frame body (without the delimiter) a valid packet yields.
pub const MAX_FRAME_LEN: usize = cobs::max_encoding_length(MAX_PACKET_LEN + 4);

/// Encodes one packet's bytes into a delimited frame.
pub fn encode_frame(packet: &[u8]) -> Vec<u8> {
    let mut raw = Vec::with_capacity(packet.len() + 4);
    raw.extend_from_slice(packet);
    raw.extend_from_slice(&CRC32.checksum(packet).to_le_bytes());
    let mut out = vec![0u8; cobs::max_encoding_length(raw.len()) + 1];
    let n = cobs::encode(&raw, &mut out);
    out.truncate(n);
    out.push(0);
    out
}

/// What the decoder found in the stream so far.
#[derive(Debug, Default, Clone, Copy, PartialEq, Eq)]
pub struct StreamStats {
    pub frames_ok: u64,
    /// Frames dropped: COBS errors, CRC mismatches, oversize runs, undecodable packets.
    pub frames_bad: u64,
    pub bytes: u64,
}

/// Incremental decoder: feed it whatever the line delivers.
#[derive(Debug)]
pub struct FrameDecoder {
    buf: Vec<u8>,
    overflow: bool,
    pub stats: StreamStats,
}

impl Default for FrameDecoder {
    fn default() -> Self {
        Self::new()
    }
}

/// Result of one complete frame.
pub type FrameResult = Result<Packet, FrameError>;

#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum FrameError {
    #[error("frame longer than any packet ({0} bytes): garbage or a lost delimiter")]
    Oversize(usize),
    #[error("bad COBS encoding")]
    Cobs,
    #[error("CRC mismatch")]
    Crc,
    #[error("bad packet: {0}")]
    Packet(#[from] crate::protocol::DecodeError),
}

impl FrameDecoder {
    pub fn new() -> Self {
        Self { buf: Vec::with_capacity(MAX_FRAME_LEN), overflow: false, stats: StreamStats::default() }
    }

    /// Consumes bytes; calls `on_frame` for every complete frame (good or bad).
    /// Memory stays bounded by [`MAX_FRAME_LEN`] whatever arrives.
    pub fn push(&mut self, bytes: &[u8], mut on_frame: impl FnMut(FrameResult)) {
        self.stats.bytes += bytes.len() as u64;
        for &b in bytes {
            if b != 0 {
                if self.buf.len() < MAX_FRAME_LEN {
                    self.buf.push(b);
                } else {
                    self.overflow = true;
                }
                continue;
            }
            // A delimiter: an empty frame is just idle line (or a second zero).
            if self.buf.is_empty() && !self.overflow {
                continue;
            }
            let result =
                if self.overflow { Err(FrameError::Oversize(self.buf.len())) } else { Self::decode(&self.buf) };
            match &result {
                Ok(_) => self.stats.frames_ok += 1,
                Err(_) => self.stats.frames_bad += 1,
            }
            on_frame(result);
            self.buf.clear();
            self.overflow = false;
        }
    }

    fn decode(frame: &[u8]) -> FrameResult {
        let mut raw = [0u8; MAX_FRAME_LEN];
        let report = cobs::decode(frame, &mut raw).map_err(|_| FrameError::Cobs)?;
        let raw = &raw[..report.frame_size()];
        let (packet, crc) =
            raw.split_at_checked(raw.len().checked_sub(4).ok_or(FrameError::Crc)?).ok_or(FrameError::Crc)?;
        if CRC32.checksum(packet).to_le_bytes() != crc {
            return Err(FrameError::Crc);
        }
        Ok(Packet::decode(packet)?)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::protocol::tests_support::sample_packets;
    use proptest::prelude::*;

    fn decode_all(bytes: &[u8]) -> (Vec<Packet>, StreamStats) {
        let mut d = FrameDecoder::new();
        let mut out = Vec::new();
        d.push(bytes, |r| {
            if let Ok(p) = r {
                out.push(p)
            }
        });
        (out, d.stats)
    }

    #[test]
    fn frames_round_trip_and_contain_no_zero_but_the_delimiter() {
        for p in sample_packets() {
            let f = encode_frame(&p.encode());
            assert_eq!(*f.last().unwrap(), 0);
            assert!(!f[..f.len() - 1].contains(&0));
            assert!(f.len() - 1 <= MAX_FRAME_LEN);
            assert_eq!(decode_all(&f).0, vec![p]);
        }
    }

    #[test]
    fn garbage_between_frames_loses_only_the_damaged_frames() {
        let packets = sample_packets();
        // Line noise before the sender's opening delimiter (senders start with a 0x00).
        let mut stream = vec![0x55, 0xaa, 0x13, 0x00];
        for (i, p) in packets.iter().enumerate() {
            let mut f = encode_frame(&p.encode());
            if i == 3 {
                f[2] ^= 0x40; // damage this one
            }
            stream.extend_from_slice(&f);
            stream.extend_from_slice(&[0xde, 0xad, 0xbe, 0xef, 0x00]); // garbage, then a stray delimiter
        }
        let (got, stats) = decode_all(&stream);
        let want: Vec<Packet> = packets.iter().enumerate().filter(|(i, _)| *i != 3).map(|(_, p)| *p).collect();
        assert_eq!(got, want);
        assert_eq!(stats.frames_ok as usize, packets.len() - 1);
        assert!(stats.frames_bad > packets.len() as u64, "damaged frame and garbage runs counted: {stats:?}");
    }

    #[test]
    fn an_endless_run_without_delimiter_stays_bounded() {
        let mut d = FrameDecoder::new();
        let junk = vec![0x42u8; 1_000_000];
        let mut frames = 0;
        d.push(&junk, |_| frames += 1);
        assert_eq!(frames, 0);
        assert!(d.buf.capacity() <= 2 * MAX_FRAME_LEN);
        let good = sample_packets()[4];
        let mut results = Vec::new();
        d.push(&[0], |r| results.push(r));
        d.push(&encode_frame(&good.encode()), |r| results.push(r));
        assert!(matches!(results[0], Err(FrameError::Oversize(_))));
        assert_eq!(results[1], Ok(good));
    }

    proptest! {
        #[test]
        fn random_streams_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..2000)) {
            let _ = decode_all(&bytes);
        }

        #[test]
        fn split_points_do_not_matter(which in 0usize..14, split in 0usize..80) {
            let p = sample_packets()[which];
            let f = encode_frame(&p.encode());
            let split = split % f.len();
            let mut d = FrameDecoder::new();
            let mut out = Vec::new();
            d.push(&f[..split], |r| out.push(r));
            d.push(&f[split..], |r| out.push(r));
            prop_assert_eq!(out, vec![Ok(p)]);
        }

        #[test]
        fn every_single_bit_error_in_a_frame_is_caught(which in 0usize..14, bit in 0usize..1000) {
            let p = sample_packets()[which];
            let mut f = encode_frame(&p.encode());
            let body = f.len() - 1;
            let bit = bit % (body * 8);
            f[bit / 8] ^= 1 << (bit % 8);
            let (got, _) = decode_all(&f);
            // A flipped bit may split the frame (it became a zero) or garble it;
            // it never yields a packet different from the original.
            prop_assert!(got.is_empty() || got == vec![p]);
            prop_assert!(got.is_empty(), "bit {} accepted", bit);
        }
    }
}

#[cfg(test)]
mod doc_tests {
    #[test]
    fn the_documented_maximum_frame_length_is_right() {
        assert_eq!(super::MAX_FRAME_LEN, 69, "docs/hil-protocol.md says 69");
    }
}
