//! SLCAN (the Lawicel serial-line CAN protocol of common USB-CAN adapters):
//! CAN frames as ASCII lines, e.g. `T0A1B2C3D8` + 16 hex data digits + CR for
//! an extended-id frame. Classic CAN only (SLCAN has no standard FD form).

use crate::framing::can::CanFrame;

/// `T` + 8 hex id + dlc + data + CR.
pub fn encode(frame: &CanFrame) -> String {
    let data = frame.bytes();
    let dlc = data.len().min(8);
    let mut s = String::with_capacity(11 + 2 * dlc);
    s.push('T');
    s.push_str(&format!("{:08X}{dlc}", frame.id & 0x1fff_ffff));
    for b in &data[..dlc] {
        s.push_str(&format!("{b:02X}"));
    }
    s.push('\r');
    s
}

/// One received line.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Line {
    Frame(CanFrame),
    /// A setup command (`S8`, `O`, `C`, `V`, …): adapters answer CR.
    Command(u8),
    /// An empty line: an adapter's acknowledgement.
    Ack,
    /// A frame that is not ours (standard id, remote frame).
    Foreign,
    /// Not SLCAN.
    Bad,
}

const MAX_LINE: usize = 1 + 8 + 1 + 16;

/// Splits a byte stream into SLCAN lines; memory bounded by the longest line.
#[derive(Debug, Default)]
pub struct LineDecoder {
    line: Vec<u8>,
    overflow: bool,
}

fn hex(b: &[u8]) -> Option<u32> {
    std::str::from_utf8(b).ok().and_then(|s| u32::from_str_radix(s, 16).ok())
}

fn parse(line: &[u8]) -> Line {
    match line.first() {
        None => Line::Ack,
        Some(b'T') => {
            if line.len() < 10 {
                return Line::Bad;
            }
            let (Some(id), Some(dlc)) = (hex(&line[1..9]), hex(&line[9..10])) else { return Line::Bad };
            let dlc = dlc as usize;
            if dlc > 8 || line.len() != 10 + 2 * dlc || id > 0x1fff_ffff {
                return Line::Bad;
            }
            let mut data = [0u8; 8];
            for (i, d) in data.iter_mut().enumerate().take(dlc) {
                match hex(&line[10 + 2 * i..12 + 2 * i]) {
                    Some(v) => *d = v as u8,
                    None => return Line::Bad,
                }
            }
            Line::Frame(CanFrame::new(id, &data[..dlc]))
        }
        Some(b't' | b'r' | b'R') => Line::Foreign,
        Some(c) if c.is_ascii_alphabetic() => Line::Command(*c),
        _ => Line::Bad,
    }
}

/// Commands a host sends an adapter to set it up: close, open, listen-only,
/// bit rate, bit timing, status flags. Adapters never send them.
pub fn is_host_setup_command(c: u8) -> bool {
    matches!(c, b'C' | b'O' | b'L' | b'S' | b's' | b'F')
}

/// How many setup commands a chunk of input holds (for an adapter's acks).
pub fn command_count(bytes: &[u8]) -> usize {
    bytes
        .split(|b| *b == b'\r')
        .filter(|l| matches!(l.first(), Some(c) if c.is_ascii_alphabetic() && !matches!(c, b'T' | b't' | b'r' | b'R')))
        .count()
}

impl LineDecoder {
    pub fn push(&mut self, bytes: &[u8], mut on_line: impl FnMut(Line)) {
        for &b in bytes {
            match b {
                b'\r' | b'\n' => {
                    if self.overflow {
                        on_line(Line::Bad);
                    } else if !(b == b'\n' && self.line.is_empty()) {
                        on_line(parse(&self.line));
                    }
                    self.line.clear();
                    self.overflow = false;
                }
                0x07 => {
                    // BEL: the adapter refused a command.
                    on_line(Line::Bad);
                }
                _ if self.line.len() < MAX_LINE => self.line.push(b),
                _ => self.overflow = true,
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn frames_round_trip() {
        let f = CanFrame::new(0x0a1b_2c3d, &[1, 2, 0xab, 0xff]);
        let s = encode(&f);
        assert_eq!(s, "T0A1B2C3D40102ABFF\r");
        let mut d = LineDecoder::default();
        let mut lines = Vec::new();
        d.push(s.as_bytes(), |l| lines.push(l));
        assert_eq!(lines, vec![Line::Frame(f)]);
    }

    #[test]
    fn commands_acks_and_junk_are_told_apart() {
        let mut d = LineDecoder::default();
        let mut lines = Vec::new();
        d.push(b"C\rS8\rO\r\rt1230\rzz\x01\rT12\r", |l| lines.push(l));
        assert_eq!(
            lines,
            vec![
                Line::Command(b'C'),
                Line::Command(b'S'),
                Line::Command(b'O'),
                Line::Ack,
                Line::Foreign,
                Line::Command(b'z'),
                Line::Bad
            ]
        );
        assert_eq!(command_count(b"C\rS8\rO\rT00000001"), 3);
    }

    proptest! {
        #[test]
        fn random_input_never_panics(bytes in proptest::collection::vec(any::<u8>(), 0..500)) {
            let mut d = LineDecoder::default();
            d.push(&bytes, |_| {});
            prop_assert!(d.line.len() <= MAX_LINE);
        }
    }
}
