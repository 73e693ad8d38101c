//! Framing of packets on each medium: COBS + CRC-32 on byte streams (serial,
//! pty), one packet + CRC-32 per datagram (UDP, in-process), and the CAN
//! identifier plan with multi-frame transfers (classic CAN and CAN FD).

pub mod can;
pub mod serial;

use crc::{CRC_32_ISO_HDLC, Crc};

pub(crate) const CRC32: Crc<u32> = Crc::<u32>::new(&CRC_32_ISO_HDLC);

/// A packet followed by its CRC-32 (ISO-HDLC, little endian): the unit that
/// datagram media (UDP, the in-process channel) carry.
pub fn seal(packet: &[u8]) -> Vec<u8> {
    let mut out = Vec::with_capacity(packet.len() + 4);
    out.extend_from_slice(packet);
    out.extend_from_slice(&CRC32.checksum(packet).to_le_bytes());
    out
}

/// Checks and strips the CRC-32 of a sealed packet.
pub fn unseal(bytes: &[u8]) -> Option<&[u8]> {
    let (packet, crc) = bytes.split_at_checked(bytes.len().checked_sub(4)?)?;
    (CRC32.checksum(packet).to_le_bytes() == crc).then_some(packet)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn crc32_is_the_standard_one() {
        assert_eq!(CRC32.checksum(b"123456789"), 0xcbf4_3926);
    }

    proptest! {
        #[test]
        fn every_single_bit_error_is_rejected(packet in proptest::collection::vec(any::<u8>(), 1..80), bit in 0usize..2000) {
            let mut sealed = seal(&packet);
            prop_assert_eq!(unseal(&sealed), Some(packet.as_slice()));
            let bit = bit % (sealed.len() * 8);
            sealed[bit / 8] ^= 1 << (bit % 8);
            prop_assert_eq!(unseal(&sealed), None);
        }
    }
}
