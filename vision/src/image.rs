//! 8-bit grayscale images and rectangles on them.

/// A row-major 8-bit grayscale image, top row first.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct GrayImage {
    pub width: usize,
    pub height: usize,
    pub data: Vec<u8>,
}

impl GrayImage {
    pub fn new(width: usize, height: usize) -> Self {
        Self { width, height, data: vec![0; width * height] }
    }

    /// Wraps pixels; `None` when the buffer does not match the size.
    pub fn from_vec(width: usize, height: usize, data: Vec<u8>) -> Option<Self> {
        (data.len() == width * height).then_some(Self { width, height, data })
    }

    /// Luma (ITU-R BT.601, as OpenCV's `cvtColor(RGB2GRAY)`) of an RGB buffer.
    pub fn from_rgb(width: usize, height: usize, rgb: &[u8]) -> Option<Self> {
        if rgb.len() != width * height * 3 {
            return None;
        }
        // Fixed point with OpenCV's coefficients (R 4899, G 9617, B 1868 / 2^14).
        let data = rgb
            .chunks_exact(3)
            .map(|p| ((u32::from(p[0]) * 4899 + u32::from(p[1]) * 9617 + u32::from(p[2]) * 1868 + 8192) >> 14) as u8)
            .collect();
        Some(Self { width, height, data })
    }

    #[inline]
    pub fn get(&self, x: usize, y: usize) -> u8 {
        self.data[y * self.width + x]
    }

    pub fn row(&self, y: usize) -> &[u8] {
        &self.data[y * self.width..(y + 1) * self.width]
    }

    pub fn rect(&self) -> Rect {
        Rect { x0: 0, y0: 0, x1: self.width, y1: self.height }
    }

    /// A copy of the pixels inside `r` (clipped to the image).
    pub fn crop(&self, r: Rect) -> GrayImage {
        let r = r.clip(self.width, self.height);
        let mut out = GrayImage::new(r.width(), r.height());
        for y in r.y0..r.y1 {
            out.data[(y - r.y0) * out.width..(y - r.y0 + 1) * out.width].copy_from_slice(&self.row(y)[r.x0..r.x1]);
        }
        out
    }
}

/// A half-open pixel rectangle `[x0, x1) × [y0, y1)`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
pub struct Rect {
    pub x0: usize,
    pub y0: usize,
    pub x1: usize,
    pub y1: usize,
}

impl Rect {
    pub fn width(&self) -> usize {
        self.x1.saturating_sub(self.x0)
    }

    pub fn height(&self) -> usize {
        self.y1.saturating_sub(self.y0)
    }

    pub fn is_empty(&self) -> bool {
        self.width() == 0 || self.height() == 0
    }

    pub fn clip(&self, width: usize, height: usize) -> Rect {
        let x0 = self.x0.min(width);
        let y0 = self.y0.min(height);
        Rect { x0, y0, x1: self.x1.clamp(x0, width), y1: self.y1.clamp(y0, height) }
    }

    /// The rectangle of half-size `half_w × half_h` around a point, clipped.
    pub fn around(cx: f64, cy: f64, half_w: f64, half_h: f64, width: usize, height: usize) -> Rect {
        let lo = |c: f64, h: f64| (c - h).floor().max(0.0) as usize;
        let hi = |c: f64, h: f64| ((c + h).ceil() + 1.0).max(0.0) as usize;
        Rect { x0: lo(cx, half_w), y0: lo(cy, half_h), x1: hi(cx, half_w), y1: hi(cy, half_h) }.clip(width, height)
    }

    pub fn contains(&self, x: usize, y: usize) -> bool {
        x >= self.x0 && x < self.x1 && y >= self.y0 && y < self.y1
    }
}
