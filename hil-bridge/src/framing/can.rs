//! CAN transport of packets: the identifier plan and multi-frame transfers,
//! for classic CAN (8 data bytes) and CAN FD (up to 64).
//!
//! **Identifier** (29-bit extended):
//!
//! | bits | field |
//! |---|---|
//! | 28–26 | priority, 0 highest (see [`priority`]) |
//! | 25–18 | packet type code ([`Kind`]) |
//! | 17–11 | source node id (simulator 1, flight controller 10 by default) |
//! | 10–0 | 0 (reserved) |
//!
//! **Transfers** (the DroneCAN/UAVCAN-v0 pattern): the last data byte of every
//! frame is a tail byte — bit 7 start of transfer, bit 6 end of transfer, bit 5
//! toggle (0 in the first frame, alternating), bits 4–0 transfer id (per packet
//! type and sender, +1 per transfer, mod 32). A packet that fits one frame
//! beside the tail goes as is (the CAN CRC covers it); a longer one is sent as
//! `CRC-16/CCITT-FALSE(packet) LE ‖ packet`, split over as many frames as
//! needed. CAN FD frames are padded with zeros before the tail up to the next
//! valid FD length; the receiver strips the padding using the packet's fixed
//! length (known from its type byte).

use crate::protocol::{Kind, MAX_PACKET_LEN, Packet};
use crc::{CRC_16_IBM_3740, Crc};
use std::collections::HashMap;

const CRC16: Crc<u16> = Crc::<u16>::new(&CRC_16_IBM_3740);

pub const NODE_SIMULATOR: u8 = 1;
pub const NODE_FLIGHT_CONTROLLER: u8 = 10;

/// Classic CAN or CAN FD.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CanMode {
    Classic,
    Fd,
}

impl CanMode {
    /// Data bytes per frame.
    pub fn mtu(self) -> usize {
        match self {
            CanMode::Classic => 8,
            CanMode::Fd => 64,
        }
    }
}

/// One CAN frame with an extended identifier.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CanFrame {
    pub id: u32,
    pub len: u8,
    pub data: [u8; 64],
}

impl CanFrame {
    pub fn new(id: u32, bytes: &[u8]) -> Self {
        let mut data = [0u8; 64];
        let len = bytes.len().min(64);
        data[..len].copy_from_slice(&bytes[..len]);
        Self { id, len: len as u8, data }
    }

    pub fn bytes(&self) -> &[u8] {
        &self.data[..usize::from(self.len).min(64)]
    }
}

/// Priority of each packet type (0 = most urgent).
pub fn priority(kind: Kind) -> u32 {
    match kind {
        Kind::Sync | Kind::Actuator => 1,
        Kind::Imu | Kind::Guidance => 2,
        Kind::Mag | Kind::Baro | Kind::Airdata | Kind::Gps => 3,
        Kind::Hello | Kind::HelloAck | Kind::Engage | Kind::Bye => 4,
        Kind::FcStatus => 5,
        Kind::Heartbeat => 6,
    }
}

pub fn identifier(kind: Kind, node: u8) -> u32 {
    (priority(kind) << 26) | (u32::from(kind as u8) << 18) | (u32::from(node & 0x7f) << 11)
}

/// (packet type code, source node) of an identifier.
pub fn parse_identifier(id: u32) -> (u8, u8) {
    (((id >> 18) & 0xff) as u8, ((id >> 11) & 0x7f) as u8)
}

const SOT: u8 = 0x80;
const EOT: u8 = 0x40;
const TOGGLE: u8 = 0x20;

/// Valid CAN FD data lengths above 8.
const FD_LENGTHS: [usize; 7] = [12, 16, 20, 24, 32, 48, 64];

fn fd_length(n: usize) -> usize {
    if n <= 8 { n } else { FD_LENGTHS.into_iter().find(|l| *l >= n).unwrap_or(64) }
}

/// Splits packets into frames; keeps the transfer ids.
#[derive(Debug)]
pub struct Fragmenter {
    mode: CanMode,
    node: u8,
    transfer_ids: [u8; 256],
}

impl Fragmenter {
    pub fn new(mode: CanMode, node: u8) -> Self {
        Self { mode, node, transfer_ids: [0; 256] }
    }

    pub fn fragment(&mut self, packet: &[u8]) -> Vec<CanFrame> {
        let Some(kind) = packet.first().copied().and_then(Kind::from_code) else { return Vec::new() };
        let id = identifier(kind, self.node);
        let tid = self.transfer_ids[kind as usize] & 0x1f;
        self.transfer_ids[kind as usize] = (tid + 1) & 0x1f;
        let per_frame = self.mode.mtu() - 1;
        let mut frames = Vec::new();
        let frame_bytes = |chunk: &[u8], tail: u8, frames: &mut Vec<CanFrame>| {
            let mut bytes = chunk.to_vec();
            if self.mode == CanMode::Fd {
                bytes.resize(fd_length(chunk.len() + 1) - 1, 0);
            }
            bytes.push(tail);
            frames.push(CanFrame::new(id, &bytes));
        };
        if packet.len() <= per_frame {
            frame_bytes(packet, SOT | EOT | tid, &mut frames);
            return frames;
        }
        let mut stream = Vec::with_capacity(packet.len() + 2);
        stream.extend_from_slice(&CRC16.checksum(packet).to_le_bytes());
        stream.extend_from_slice(packet);
        let chunks: Vec<&[u8]> = stream.chunks(per_frame).collect();
        for (i, chunk) in chunks.iter().enumerate() {
            let mut tail = tid;
            if i == 0 {
                tail |= SOT;
            }
            if i + 1 == chunks.len() {
                tail |= EOT;
            }
            if i % 2 == 1 {
                tail |= TOGGLE;
            }
            frame_bytes(chunk, tail, &mut frames);
        }
        frames
    }
}

/// What went wrong reassembling a transfer.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ReassemblyError {
    #[error("empty frame")]
    Empty,
    #[error("identifier names no packet type (0x{0:02x})")]
    UnknownKind(u8),
    #[error("frame without start-of-transfer and no transfer in progress")]
    NoStart,
    #[error("toggle or transfer-id sequence broken (lost or duplicated frame)")]
    Sequence,
    #[error("a new transfer started before the previous one ended")]
    Interrupted,
    #[error("transfer longer than any packet")]
    Oversize,
    #[error("transfer CRC mismatch")]
    Crc,
    #[error("bad packet: {0}")]
    Packet(#[from] crate::protocol::DecodeError),
}

#[derive(Debug)]
struct Transfer {
    tid: u8,
    toggle: bool,
    bytes: Vec<u8>,
}

/// Reassembles transfers, one in flight per (source node, packet type).
#[derive(Debug, Default)]
pub struct Reassembler {
    inflight: HashMap<(u8, u8), Transfer>,
    pub frames: u64,
    pub errors: u64,
}

const MAX_TRANSFER: usize = 2 + MAX_PACKET_LEN + 64;

impl Reassembler {
    pub fn new() -> Self {
        Self::default()
    }

    /// Takes one frame; returns a packet when a transfer completes, an error
    /// when one is broken (the broken transfer is dropped), `None` otherwise.
    pub fn push(&mut self, frame: &CanFrame) -> Option<Result<Packet, ReassemblyError>> {
        self.frames += 1;
        let result = self.push_inner(frame);
        if matches!(result, Some(Err(_))) {
            self.errors += 1;
        }
        result
    }

    fn push_inner(&mut self, frame: &CanFrame) -> Option<Result<Packet, ReassemblyError>> {
        let bytes = frame.bytes();
        let Some((&tail, body)) = bytes.split_last() else { return Some(Err(ReassemblyError::Empty)) };
        let (code, node) = parse_identifier(frame.id);
        let Some(kind) = Kind::from_code(code) else { return Some(Err(ReassemblyError::UnknownKind(code))) };
        let key = (node, code);
        let (sot, eot, toggle, tid) = (tail & SOT != 0, tail & EOT != 0, tail & TOGGLE != 0, tail & 0x1f);
        if sot {
            let interrupted = self.inflight.remove(&key).is_some();
            if eot {
                // Single frame: the packet (plus FD padding).
                let n = kind.packet_len().min(body.len());
                return Some(Packet::decode(&body[..n]).map_err(Into::into));
            }
            if toggle {
                return Some(Err(ReassemblyError::Sequence));
            }
            self.inflight.insert(key, Transfer { tid, toggle: false, bytes: body.to_vec() });
            return interrupted.then_some(Err(ReassemblyError::Interrupted));
        }
        let Some(t) = self.inflight.get_mut(&key) else { return Some(Err(ReassemblyError::NoStart)) };
        if t.tid != tid || t.toggle == toggle {
            self.inflight.remove(&key);
            return Some(Err(ReassemblyError::Sequence));
        }
        t.toggle = toggle;
        if t.bytes.len() + body.len() > MAX_TRANSFER {
            self.inflight.remove(&key);
            return Some(Err(ReassemblyError::Oversize));
        }
        t.bytes.extend_from_slice(body);
        if !eot {
            return None;
        }
        let t = self.inflight.remove(&key)?;
        let need = 2 + kind.packet_len();
        if t.bytes.len() < need {
            return Some(Err(ReassemblyError::Packet(crate::protocol::DecodeError::Short(
                t.bytes.len() - 2.min(t.bytes.len()),
            ))));
        }
        let (crc, rest) = t.bytes.split_at(2);
        let packet = &rest[..kind.packet_len()];
        if CRC16.checksum(packet).to_le_bytes() != crc {
            return Some(Err(ReassemblyError::Crc));
        }
        Some(Packet::decode(packet).map_err(Into::into))
    }
}

/// Worst-case bits on the wire of one extended-id frame with `n` data bytes:
/// classic CAN, including the worst-case bit stuffing (one stuff bit per 4
/// bits of SOF…CRC) and 3 bits of interframe space.
pub fn classic_frame_bits(n: usize) -> usize {
    let stuffed = 54 + 8 * n; // SOF, 29-bit id, SRR, IDE, RTR, r1, r0, DLC, data, 15-bit CRC
    let stuffing = (stuffed - 1) / 4;
    stuffed + stuffing + 1 + 2 + 7 + 3 // CRC delimiter, ACK slot+delimiter, EOF, IFS
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::protocol::tests_support::sample_packets;
    use proptest::prelude::*;

    fn through(mode: CanMode, p: &Packet) -> (Vec<CanFrame>, Vec<Result<Packet, ReassemblyError>>) {
        let mut f = Fragmenter::new(mode, NODE_SIMULATOR);
        let frames = f.fragment(&p.encode());
        let mut r = Reassembler::new();
        let out = frames.iter().filter_map(|fr| r.push(fr)).collect();
        (frames, out)
    }

    #[test]
    fn every_packet_crosses_classic_and_fd() {
        for mode in [CanMode::Classic, CanMode::Fd] {
            for p in sample_packets() {
                let (frames, out) = through(mode, &p);
                assert_eq!(out, vec![Ok(p)], "{mode:?} {:?}", p.kind());
                for fr in &frames {
                    assert!(usize::from(fr.len) <= mode.mtu());
                    if mode == CanMode::Fd {
                        assert!(
                            fr.len <= 8 || FD_LENGTHS.contains(&usize::from(fr.len)),
                            "invalid FD length {}",
                            fr.len
                        );
                    }
                    assert_eq!(parse_identifier(fr.id), (p.kind() as u8, NODE_SIMULATOR));
                }
            }
        }
    }

    #[test]
    fn imu_is_six_classic_frames_and_one_fd_frame() {
        let imu = sample_packets().into_iter().find(|p| p.kind() == Kind::Imu).unwrap();
        assert_eq!(through(CanMode::Classic, &imu).0.len(), 6); // 2 + 40 bytes over 7-byte chunks
        assert_eq!(through(CanMode::Fd, &imu).0.len(), 1);
    }

    #[test]
    fn interleaved_transfers_of_different_types_reassemble() {
        let ps = sample_packets();
        let mut f = Fragmenter::new(CanMode::Classic, NODE_SIMULATOR);
        let a = f.fragment(&ps[4].encode());
        let b = f.fragment(&ps[8].encode());
        let mut r = Reassembler::new();
        let mut out = Vec::new();
        for i in 0..a.len().max(b.len()) {
            for frames in [&a, &b] {
                if let Some(fr) = frames.get(i)
                    && let Some(res) = r.push(fr)
                {
                    out.push(res.unwrap());
                }
            }
        }
        assert_eq!(out.len(), 2);
        assert!(out.contains(&ps[4]) && out.contains(&ps[8]));
    }

    #[test]
    fn a_lost_frame_breaks_only_its_transfer() {
        let ps = sample_packets();
        let mut f = Fragmenter::new(CanMode::Classic, NODE_SIMULATOR);
        let mut frames = f.fragment(&ps[4].encode());
        frames.remove(2);
        frames.extend(f.fragment(&ps[4].encode()));
        let mut r = Reassembler::new();
        let out: Vec<_> = frames.iter().filter_map(|fr| r.push(fr)).collect();
        assert!(out.iter().any(|o| o.is_err()));
        assert_eq!(out.last(), Some(&Ok(ps[4])));
    }

    #[test]
    fn bus_load_of_the_default_sensor_stream_on_1_mbit_classic_can() {
        // 250 Hz IMU + 40 Hz mag, baro, airdata + 5 Hz GPS, worst-case stuffing.
        let mut f = Fragmenter::new(CanMode::Classic, NODE_SIMULATOR);
        let bits = |p: &Packet, f: &mut Fragmenter| {
            f.fragment(&p.encode()).iter().map(|fr| classic_frame_bits(usize::from(fr.len))).sum::<usize>()
        };
        let ps = sample_packets();
        let by = |k: Kind| ps.iter().find(|p| p.kind() == k).unwrap();
        let load = 250 * bits(by(Kind::Imu), &mut f)
            + 40 * (bits(by(Kind::Mag), &mut f) + bits(by(Kind::Baro), &mut f) + bits(by(Kind::Airdata), &mut f))
            + 5 * bits(by(Kind::Gps), &mut f);
        let fraction = load as f64 / 1e6;
        assert!(fraction < 0.5, "bus load {fraction}");
    }

    proptest! {
        #[test]
        fn random_frames_never_panic(frames in proptest::collection::vec((any::<u32>(), proptest::collection::vec(any::<u8>(), 0..65)), 0..50)) {
            let mut r = Reassembler::new();
            for (id, bytes) in frames {
                let _ = r.push(&CanFrame::new(id & 0x1fff_ffff, &bytes));
            }
            prop_assert!(r.inflight.values().all(|t| t.bytes.len() <= MAX_TRANSFER));
        }

        #[test]
        fn every_single_bit_error_in_a_multi_frame_transfer_is_rejected(which in 0usize..14, frame in 0usize..10, bit in 0usize..64) {
            let p = sample_packets()[which];
            let mut f = Fragmenter::new(CanMode::Classic, NODE_SIMULATOR);
            let mut frames = f.fragment(&p.encode());
            prop_assume!(frames.len() > 1);
            let k = frame % frames.len();
            let len = usize::from(frames[k].len);
            // Flip a payload bit (the tail's sequence bits are checked separately).
            let bit = bit % ((len - 1) * 8);
            frames[k].data[bit / 8] ^= 1 << (bit % 8);
            let mut r = Reassembler::new();
            let out: Vec<_> = frames.iter().filter_map(|fr| r.push(fr)).collect();
            prop_assert!(out.iter().all(|o| o.is_err()), "{:?}", out);
        }
    }
}
