//! MAVLink v1/v2 frame parsing with resynchronisation, for byte streams and
//! datagrams. Message layouts and CRC_EXTRA come from the `mavlink` crate's
//! common dialect; the framing is ours so that garbage, bad CRCs, truncated
//! frames and unknown message ids are counted and skipped, never fatal.

use mavlink::dialects::common::MavMessage;
use mavlink::{MavHeader, MavlinkVersion, Message};

const STX_V1: u8 = 0xFE;
const STX_V2: u8 = 0xFD;
/// Longest v2 frame: 10 header + 255 payload + 2 CRC + 13 signature.
pub const MAX_FRAME: usize = 10 + 255 + 2 + 13;

/// What the parser has seen.
#[derive(Debug, Default, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub struct FrameStats {
    pub frames_ok: u64,
    pub crc_errors: u64,
    pub unknown_ids: u64,
    pub parse_errors: u64,
    /// Bytes skipped while hunting for a start marker.
    pub garbage_bytes: u64,
}

/// Incremental parser; memory bounded by one frame.
#[derive(Debug, Default)]
pub struct FrameParser {
    buf: Vec<u8>,
    pub stats: FrameStats,
}

/// A decoded message with its header.
#[derive(Debug, Clone, PartialEq)]
pub struct Received {
    pub header: MavHeader,
    pub message: MavMessage,
}

fn crc16_mcrf4xx(data: &[u8], extra: u8) -> u16 {
    mavlink::calculate_crc(data, extra)
}

impl FrameParser {
    pub fn new() -> Self {
        Self::default()
    }

    /// Consumes bytes; returns the messages completed by them.
    pub fn push(&mut self, bytes: &[u8], out: &mut Vec<Received>) {
        self.buf.extend_from_slice(bytes);
        loop {
            // Hunt for a start marker.
            match self.buf.iter().position(|b| *b == STX_V2 || *b == STX_V1) {
                Some(0) => {}
                Some(i) => {
                    self.stats.garbage_bytes += i as u64;
                    self.buf.drain(..i);
                }
                None => {
                    self.stats.garbage_bytes += self.buf.len() as u64;
                    self.buf.clear();
                    return;
                }
            }
            let v2 = self.buf[0] == STX_V2;
            let header_len = if v2 { 10 } else { 6 };
            if self.buf.len() < header_len {
                return;
            }
            let len = usize::from(self.buf[1]);
            let signed = v2 && self.buf[2] & 0x01 != 0;
            let total = header_len + len + 2 + if signed { 13 } else { 0 };
            if self.buf.len() < total {
                return; // wait for the rest
            }
            let msgid = if v2 {
                u32::from(self.buf[7]) | (u32::from(self.buf[8]) << 8) | (u32::from(self.buf[9]) << 16)
            } else {
                u32::from(self.buf[5])
            };
            let payload_end = header_len + len;
            let crc = u16::from_le_bytes([self.buf[payload_end], self.buf[payload_end + 1]]);
            if MavMessage::default_message_from_id(msgid).is_none() {
                // Unknown to our dialect: its CRC cannot be checked; skip its marker only.
                self.stats.unknown_ids += 1;
                self.buf.drain(..1);
                continue;
            }
            if crc16_mcrf4xx(&self.buf[1..payload_end], MavMessage::extra_crc(msgid)) != crc {
                // Corrupt, or a false start inside garbage: resynchronise after the marker.
                self.stats.crc_errors += 1;
                self.buf.drain(..1);
                continue;
            }
            let (seq, sysid, compid) =
                if v2 { (self.buf[4], self.buf[5], self.buf[6]) } else { (self.buf[2], self.buf[3], self.buf[4]) };
            let version = if v2 { MavlinkVersion::V2 } else { MavlinkVersion::V1 };
            match MavMessage::parse(version, msgid, &self.buf[header_len..payload_end]) {
                Ok(message) => {
                    self.stats.frames_ok += 1;
                    out.push(Received {
                        header: MavHeader { system_id: u32::from(sysid), component_id: compid, sequence: seq },
                        message,
                    });
                }
                Err(_) => self.stats.parse_errors += 1,
            }
            self.buf.drain(..total);
        }
    }
}

/// One message as MAVLink 2 bytes.
pub fn encode(header: MavHeader, message: &MavMessage) -> Vec<u8> {
    let mut raw = mavlink::MAVLinkV2MessageRaw::new();
    raw.serialize_message(header, message);
    raw.raw_bytes().to_vec()
}

#[cfg(test)]
mod tests {
    use super::*;
    use mavlink::dialects::common::{HEARTBEAT_DATA, HIL_SENSOR_DATA, HilSensorUpdatedFlags};
    use proptest::prelude::*;

    fn sample() -> MavMessage {
        MavMessage::HIL_SENSOR(HIL_SENSOR_DATA {
            time_usec: 123_456,
            xacc: 0.1,
            yacc: -0.2,
            zacc: -9.81,
            xgyro: 0.01,
            ygyro: 0.0,
            zgyro: -0.01,
            xmag: 0.2,
            ymag: 0.01,
            zmag: 0.43,
            abs_pressure: 898.75,
            diff_pressure: 5.1,
            pressure_alt: 1000.0,
            temperature: 8.5,
            fields_updated: HilSensorUpdatedFlags::all(),
        })
    }

    fn header(seq: u8) -> MavHeader {
        MavHeader { system_id: 1, component_id: 1, sequence: seq }
    }

    fn parse_all(bytes: &[u8]) -> (Vec<Received>, FrameStats) {
        let mut p = FrameParser::new();
        let mut out = Vec::new();
        p.push(bytes, &mut out);
        (out, p.stats)
    }

    #[test]
    fn frames_round_trip() {
        let bytes = encode(header(7), &sample());
        let (got, stats) = parse_all(&bytes);
        assert_eq!(got.len(), 1);
        assert_eq!(got[0].message, sample());
        assert_eq!(got[0].header.sequence, 7);
        assert_eq!(stats.frames_ok, 1);
    }

    #[test]
    fn bad_crc_truncated_and_unknown_ids_are_counted_and_skipped() {
        let good = encode(header(1), &sample());
        let mut bad_crc = good.clone();
        let n = bad_crc.len();
        bad_crc[n - 1] ^= 0xff;
        let truncated = good[..good.len() - 5].to_vec();
        let mut unknown = encode(header(2), &MavMessage::HEARTBEAT(HEARTBEAT_DATA::default()));
        unknown[7] = 0xaa; // msgid 0xaa?? → an id the common dialect lacks
        unknown[8] = 0xbb;
        let mut stream = Vec::new();
        stream.extend_from_slice(b"noise");
        stream.extend_from_slice(&bad_crc);
        stream.extend_from_slice(&unknown);
        stream.extend_from_slice(&truncated);
        stream.extend_from_slice(&good);
        let (got, stats) = parse_all(&stream);
        assert_eq!(got.iter().map(|r| r.message.clone()).collect::<Vec<_>>(), vec![sample()], "{stats:?}");
        assert!(stats.crc_errors >= 1 && stats.unknown_ids >= 1 && stats.garbage_bytes >= 5, "{stats:?}");
    }

    proptest! {
        #[test]
        fn random_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..3000)) {
            let mut p = FrameParser::new();
            let mut out = Vec::new();
            p.push(&bytes, &mut out);
            // Whatever came, at most one partial frame is kept.
            prop_assert!(p.buf.len() < MAX_FRAME);
        }

        #[test]
        fn any_single_bit_flip_is_rejected(bit in 0usize..1000) {
            let mut bytes = encode(header(1), &sample());
            let bit = bit % (bytes.len() * 8);
            bytes[bit / 8] ^= 1 << (bit % 8);
            let (got, _) = parse_all(&bytes);
            prop_assert!(got.is_empty(), "bit {} accepted", bit);
        }
    }
}
