//! DroneCAN (UAVCAN v0) message transfers on classic CAN: the 29-bit
//! identifier (priority, data type id, source node), tail bytes with start,
//! end, toggle and transfer id, and the transfer CRC (CRC-16/CCITT-FALSE seeded
//! with the data type signature) on multi-frame transfers.

use super::types::{DataType, by_id};
use crate::framing::can::CanFrame;
use crc::{CRC_16_IBM_3740, Crc};
use std::collections::HashMap;

const CRC16: Crc<u16> = Crc::<u16>::new(&CRC_16_IBM_3740);
const SOT: u8 = 0x80;
const EOT: u8 = 0x40;
const TOGGLE: u8 = 0x20;
const MAX_PAYLOAD: usize = 1024;

pub fn transfer_crc(dt: &DataType, payload: &[u8]) -> u16 {
    let mut d = CRC16.digest();
    d.update(&dt.signature.to_le_bytes());
    d.update(payload);
    d.finalize()
}

/// Message-frame identifier: priority (0 highest … 31), data type id, source node.
pub fn message_id(priority: u8, dt_id: u16, source_node: u8) -> u32 {
    (u32::from(priority & 0x1f) << 24) | (u32::from(dt_id) << 8) | u32::from(source_node & 0x7f)
}

/// Keeps the transfer ids per (data type, source node).
#[derive(Debug, Default)]
pub struct Transmitter {
    tids: HashMap<(u16, u8), u8>,
}

impl Transmitter {
    pub fn frames(&mut self, dt: &DataType, priority: u8, source_node: u8, payload: &[u8]) -> Vec<CanFrame> {
        let id = message_id(priority, dt.id, source_node);
        let tid = self.tids.entry((dt.id, source_node)).or_insert(0);
        let t = *tid & 0x1f;
        *tid = (t + 1) & 0x1f;
        if payload.len() <= 7 {
            let mut data = payload.to_vec();
            data.push(SOT | EOT | t);
            return vec![CanFrame::new(id, &data)];
        }
        let mut stream = transfer_crc(dt, payload).to_le_bytes().to_vec();
        stream.extend_from_slice(payload);
        let chunks: Vec<&[u8]> = stream.chunks(7).collect();
        chunks
            .iter()
            .enumerate()
            .map(|(i, c)| {
                let mut tail = t;
                if i == 0 {
                    tail |= SOT;
                }
                if i + 1 == chunks.len() {
                    tail |= EOT;
                }
                if i % 2 == 1 {
                    tail |= TOGGLE;
                }
                let mut data = c.to_vec();
                data.push(tail);
                CanFrame::new(id, &data)
            })
            .collect()
    }
}

/// A received message transfer.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Transfer {
    pub data_type_id: u16,
    pub source_node: u8,
    pub priority: u8,
    pub payload: Vec<u8>,
}

#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum TransferError {
    #[error("empty frame")]
    Empty,
    #[error("a frame without start of transfer and no transfer in progress")]
    NoStart,
    #[error("toggle bit or transfer id out of sequence (lost, repeated or reordered frame)")]
    Sequence,
    #[error("transfer CRC mismatch")]
    Crc,
    #[error("transfer longer than {MAX_PAYLOAD} bytes")]
    Oversize,
}

/// Counts of what the receiver saw.
#[derive(Debug, Default, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub struct ReceiverStats {
    pub frames: u64,
    pub transfers: u64,
    pub errors: u64,
    /// Service frames and message types we have no use for (another node's
    /// LogMessage, say): not malformed, just not ours.
    pub ignored: u64,
}

#[derive(Debug)]
struct Inflight {
    tid: u8,
    toggle: bool,
    buf: Vec<u8>,
}

#[derive(Debug, Default)]
pub struct Receiver {
    inflight: HashMap<(u16, u8), Inflight>,
    pub stats: ReceiverStats,
}

impl Receiver {
    pub fn new() -> Self {
        Self::default()
    }

    pub fn push(&mut self, frame: &CanFrame) -> Option<Result<Transfer, TransferError>> {
        self.stats.frames += 1;
        let r = self.push_inner(frame);
        match &r {
            Some(Ok(_)) => self.stats.transfers += 1,
            Some(Err(_)) => self.stats.errors += 1,
            None => {}
        }
        r
    }

    fn push_inner(&mut self, frame: &CanFrame) -> Option<Result<Transfer, TransferError>> {
        if frame.id & 0x80 != 0 {
            self.stats.ignored += 1; // a service frame: not ours
            return None;
        }
        let Some((&tail, body)) = frame.bytes().split_last() else { return Some(Err(TransferError::Empty)) };
        let dt_id = ((frame.id >> 8) & 0xffff) as u16;
        let Some(dt) = by_id(dt_id) else {
            self.stats.ignored += 1;
            return None;
        };
        let source_node = (frame.id & 0x7f) as u8;
        let priority = ((frame.id >> 24) & 0x1f) as u8;
        let key = (dt_id, source_node);
        let (sot, eot, toggle, tid) = (tail & SOT != 0, tail & EOT != 0, tail & TOGGLE != 0, tail & 0x1f);
        let done = |payload: Vec<u8>| Some(Ok(Transfer { data_type_id: dt_id, source_node, priority, payload }));
        if sot {
            let interrupted = self.inflight.remove(&key).is_some();
            if toggle {
                return Some(Err(TransferError::Sequence));
            }
            if eot {
                return done(body.to_vec());
            }
            self.inflight.insert(key, Inflight { tid, toggle: false, buf: body.to_vec() });
            return interrupted.then_some(Err(TransferError::Sequence));
        }
        let Some(t) = self.inflight.get_mut(&key) else { return Some(Err(TransferError::NoStart)) };
        if t.tid != tid || t.toggle == toggle {
            self.inflight.remove(&key);
            return Some(Err(TransferError::Sequence));
        }
        t.toggle = toggle;
        if t.buf.len() + body.len() > MAX_PAYLOAD + 2 {
            self.inflight.remove(&key);
            return Some(Err(TransferError::Oversize));
        }
        t.buf.extend_from_slice(body);
        if !eot {
            return None;
        }
        let t = self.inflight.remove(&key)?;
        if t.buf.len() < 2 {
            return Some(Err(TransferError::Crc));
        }
        let crc = u16::from_le_bytes([t.buf[0], t.buf[1]]);
        let payload = t.buf[2..].to_vec();
        if transfer_crc(&dt, &payload) != crc {
            return Some(Err(TransferError::Crc));
        }
        done(payload)
    }
}

#[cfg(test)]
mod tests {
    use super::super::types::{RAW_COMMAND, RAW_IMU, RawImu};
    use super::*;
    use proptest::prelude::*;

    fn imu_payload() -> Vec<u8> {
        RawImu {
            timestamp_usec: 123,
            integration_interval_s: 0.01,
            rate_gyro_latest_radps: [0.1, 0.2, 0.3],
            rate_gyro_integral_rad: [0.001, 0.002, 0.003],
            accelerometer_latest_mps2: [0.0, 0.0, -9.8],
            accelerometer_integral_mps: [0.0, 0.0, -0.098],
        }
        .encode()
    }

    #[test]
    fn multi_frame_transfers_round_trip() {
        let mut tx = Transmitter::default();
        let frames = tx.frames(&RAW_IMU, 8, 20, &imu_payload());
        assert_eq!(frames.len(), (2 + imu_payload().len()).div_ceil(7));
        let mut rx = Receiver::new();
        let out: Vec<_> = frames.iter().filter_map(|f| rx.push(f)).collect();
        assert_eq!(
            out,
            vec![Ok(Transfer { data_type_id: 1003, source_node: 20, priority: 8, payload: imu_payload() })]
        );
        // The next transfer gets the next transfer id.
        let again = tx.frames(&RAW_IMU, 8, 20, &imu_payload());
        assert_eq!(again[0].bytes().last().unwrap() & 0x1f, 1);
    }

    #[test]
    fn bad_toggle_wrong_crc_and_reordering_are_caught() {
        let mut tx = Transmitter::default();
        let good = tx.frames(&RAW_IMU, 8, 20, &imu_payload());
        // A flipped toggle bit.
        let mut f = good.clone();
        let last = usize::from(f[1].len) - 1;
        f[1].data[last] ^= TOGGLE;
        let mut rx = Receiver::new();
        assert!(f.iter().filter_map(|x| rx.push(x)).any(|r| r == Err(TransferError::Sequence)));
        // A payload bit flip: CRC.
        let mut f = good.clone();
        f[2].data[0] ^= 0x10;
        let mut rx = Receiver::new();
        assert_eq!(f.iter().filter_map(|x| rx.push(x)).collect::<Vec<_>>(), vec![Err(TransferError::Crc)]);
        // Two frames swapped.
        let mut f = good.clone();
        f.swap(1, 2);
        let mut rx = Receiver::new();
        assert!(f.iter().filter_map(|x| rx.push(x)).all(|r| r.is_err()));
        assert!(rx.stats.errors >= 1);
        // A short single-frame command passes without a CRC.
        let mut rx = Receiver::new();
        let short = tx.frames(&RAW_COMMAND, 16, 10, &[1, 2, 3]);
        assert_eq!(short.len(), 1);
        assert!(matches!(rx.push(&short[0]), Some(Ok(_))));
    }

    #[test]
    fn types_we_do_not_use_are_ignored_not_errors() {
        // uavcan.protocol.debug.LogMessage (16383) in three frames, CRC unknowable to us.
        let mut rx = Receiver::new();
        for tail in [0x80u8, 0x20, 0x40] {
            assert_eq!(rx.push(&CanFrame::new(message_id(24, 16383, 10), &[1, 2, 3, tail])), None);
        }
        assert_eq!((rx.stats.errors, rx.stats.ignored), (0, 3));
    }

    proptest! {
        #[test]
        fn random_frames_never_panic(
            frames in proptest::collection::vec(
                (any::<u32>(), 0..super::super::types::ALL.len(), proptest::collection::vec(any::<u8>(), 0..9)),
                0..100,
            )
        ) {
            let mut rx = Receiver::new();
            for (bits, kind, data) in frames {
                // Mostly known types (so reassembly is exercised), some arbitrary ids.
                let id = if bits & 3 == 0 {
                    bits & 0x1fff_ffff
                } else {
                    message_id((bits >> 24) as u8, super::super::types::ALL[kind].id, (bits & 0x7f) as u8)
                };
                let _ = rx.push(&CanFrame::new(id, &data));
            }
            prop_assert!(rx.inflight.values().all(|t| t.buf.len() <= MAX_PAYLOAD + 9));
        }
    }
}
