//! UAVCAN v0 (DroneCAN) bit packing: a field of N bits is written as its
//! little-endian bytes, each byte most significant bit first, the last
//! partial byte holding the top N mod 8 bits; fields follow each other with no
//! alignment. (The same rules as pydronecan's `le_from_be_bits`.)

/// Appends bit fields.
#[derive(Debug, Default)]
pub struct BitWriter {
    bytes: Vec<u8>,
    bits: usize,
}

impl BitWriter {
    pub fn new() -> Self {
        Self::default()
    }

    fn push_bits_msb_first(&mut self, value: u64, n: u32) {
        for i in (0..n).rev() {
            let bit = (value >> i) & 1;
            if self.bits.is_multiple_of(8) {
                self.bytes.push(0);
            }
            if bit == 1 {
                let last = self.bytes.len() - 1;
                self.bytes[last] |= 0x80 >> (self.bits % 8);
            }
            self.bits += 1;
        }
    }

    pub fn uint(&mut self, value: u64, n: u32) {
        let value = if n == 64 { value } else { value & ((1u64 << n) - 1) };
        for k in 0..n / 8 {
            self.push_bits_msb_first((value >> (8 * k)) & 0xff, 8);
        }
        let rest = n % 8;
        if rest > 0 {
            self.push_bits_msb_first(value >> (8 * (n / 8)), rest);
        }
    }

    pub fn int(&mut self, value: i64, n: u32) {
        self.uint(value as u64, n);
    }

    /// Saturated to the signed range of `n` bits.
    pub fn int_saturated(&mut self, value: i64, n: u32) {
        let max = (1i64 << (n - 1)) - 1;
        self.int(value.clamp(-max - 1, max), n);
    }

    pub fn f16(&mut self, value: f32) {
        self.uint(u64::from(f16_from_f32(value)), 16);
    }

    pub fn f32(&mut self, value: f32) {
        self.uint(u64::from(value.to_bits()), 32);
    }

    pub fn finish(self) -> Vec<u8> {
        self.bytes
    }
}

/// Reads bit fields; `None` past the end.
#[derive(Debug)]
pub struct BitReader<'a> {
    bytes: &'a [u8],
    bit: usize,
}

impl<'a> BitReader<'a> {
    pub fn new(bytes: &'a [u8]) -> Self {
        Self { bytes, bit: 0 }
    }

    pub fn remaining(&self) -> usize {
        self.bytes.len() * 8 - self.bit.min(self.bytes.len() * 8)
    }

    fn bits_msb_first(&mut self, n: u32) -> Option<u64> {
        if self.remaining() < n as usize {
            return None;
        }
        let mut v = 0u64;
        for _ in 0..n {
            let byte = self.bytes[self.bit / 8];
            let bit = (byte >> (7 - self.bit % 8)) & 1;
            v = (v << 1) | u64::from(bit);
            self.bit += 1;
        }
        Some(v)
    }

    pub fn uint(&mut self, n: u32) -> Option<u64> {
        let mut v = 0u64;
        for k in 0..n / 8 {
            v |= self.bits_msb_first(8)? << (8 * k);
        }
        let rest = n % 8;
        if rest > 0 {
            v |= self.bits_msb_first(rest)? << (8 * (n / 8));
        }
        Some(v)
    }

    pub fn int(&mut self, n: u32) -> Option<i64> {
        let v = self.uint(n)?;
        let sign = 1u64 << (n - 1);
        Some(if v & sign != 0 { (v as i64) - (1i64 << n) } else { v as i64 })
    }

    pub fn f16(&mut self) -> Option<f32> {
        Some(f32_from_f16(self.uint(16)? as u16))
    }

    pub fn f32(&mut self) -> Option<f32> {
        Some(f32::from_bits(self.uint(32)? as u32))
    }
}

/// IEEE half from single, as libuavcan (and pydronecan) round it.
pub fn f16_from_f32(value: f32) -> u16 {
    const F32_INFTY: u32 = 255 << 23;
    const F16_INFTY: u32 = 31 << 23;
    let magic = f32::from_bits(15 << 23);
    const SIGN_MASK: u32 = 0x8000_0000;
    const ROUND_MASK: u32 = !0xfff;
    let mut bits = value.to_bits();
    let sign = bits & SIGN_MASK;
    bits ^= sign;
    let out = if bits >= F32_INFTY {
        if bits > F32_INFTY { 0x7fff } else { 0x7c00 }
    } else {
        bits &= ROUND_MASK;
        let mut u = (f32::from_bits(bits) * magic).to_bits();
        u = u.wrapping_sub(ROUND_MASK);
        if u > F16_INFTY {
            u = F16_INFTY;
        }
        (u >> 13) & 0xffff
    };
    (out | ((sign >> 16) & 0xffff)) as u16
}

/// IEEE single from half.
pub fn f32_from_f16(h: u16) -> f32 {
    let sign = u32::from(h >> 15) << 31;
    let exp = u32::from((h >> 10) & 0x1f);
    let frac = u32::from(h & 0x3ff);
    let bits = match (exp, frac) {
        (0, 0) => sign,
        (0, f) => {
            // Subnormal: normalise.
            let mut e = 127 - 15 + 1;
            let mut f = f;
            while f & 0x400 == 0 {
                f <<= 1;
                e -= 1;
            }
            sign | ((e as u32) << 23) | ((f & 0x3ff) << 13)
        }
        (31, 0) => sign | 0x7f80_0000,
        (31, f) => sign | 0x7f80_0000 | (f << 13),
        (e, f) => sign | ((e + 127 - 15) << 23) | (f << 13),
    };
    f32::from_bits(bits)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn fields_pack_as_pydronecan_does() {
        // NodeStatus{uptime 0x01020304, health 2, mode 5, sub_mode 1, vendor 0xabcd}:
        // bytes LE for the u32, then 2+3+3 bits MSB first, then the u16 LE.
        let mut w = BitWriter::new();
        w.uint(0x0102_0304, 32);
        w.uint(2, 2);
        w.uint(5, 3);
        w.uint(1, 3);
        w.uint(0xabcd, 16);
        assert_eq!(w.finish(), vec![0x04, 0x03, 0x02, 0x01, 0b10_101_001, 0xcd, 0xab]);
        // int14 = -2: two's complement 0x3ffe → low byte 0xfe, then the top 6 bits 111111.
        let mut w = BitWriter::new();
        w.int(-2, 14);
        w.int(3, 14);
        let b = w.finish();
        assert_eq!(b[0], 0xfe);
        let mut r = BitReader::new(&b);
        assert_eq!((r.int(14), r.int(14)), (Some(-2), Some(3)));
    }

    #[test]
    fn half_floats_round_trip_the_usual_values() {
        for v in [0.0f32, 1.0, -2.5, 0.25, 9.80665, 65504.0, -0.0001] {
            let back = f32_from_f16(f16_from_f32(v));
            assert!((back - v).abs() <= v.abs() * 1e-3 + 1e-4, "{v} -> {back}");
        }
        assert_eq!(f16_from_f32(1.0), 0x3c00);
        assert_eq!(f16_from_f32(f32::INFINITY), 0x7c00);
        assert_eq!(f16_from_f32(1e9), 0x7c00);
    }

    proptest! {
        #[test]
        fn any_field_sequence_round_trips(fields in proptest::collection::vec((1u32..=64, any::<u64>()), 0..40)) {
            let mut w = BitWriter::new();
            for (n, v) in &fields {
                w.uint(*v, *n);
            }
            let bytes = w.finish();
            let mut r = BitReader::new(&bytes);
            for (n, v) in &fields {
                let mask = if *n == 64 { u64::MAX } else { (1u64 << n) - 1 };
                prop_assert_eq!(r.uint(*n), Some(v & mask));
            }
        }
    }
}
