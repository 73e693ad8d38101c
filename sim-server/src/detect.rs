//! `saa-sim vision detect`: the detection chain on image files.

use crate::error::{Result, SimError};
use std::io::Write;
use std::path::{Path, PathBuf};
use vision::{Detector, GrayImage, PinholeCamera, SearchPlan};

/// Where the camera model comes from.
#[derive(Debug, Clone)]
pub enum Intrinsics {
    Hfov(f64),
    Preset(String),
    Given { fx: f64, fy: f64, cx: f64, cy: f64 },
}

impl Intrinsics {
    /// The pinhole model for an image of this size.
    pub fn camera(&self, width: u32, height: u32) -> Result<PinholeCamera> {
        match self {
            Intrinsics::Hfov(deg) => {
                if !(deg.is_finite() && *deg > 0.0 && *deg < 180.0) {
                    return Err(SimError::Setup(format!("--hfov-deg {deg}: must be in (0, 180)")));
                }
                Ok(PinholeCamera::from_hfov(width, height, deg.to_radians()))
            }
            Intrinsics::Preset(name) => {
                let preset: render::Preset =
                    serde_json::from_value(serde_json::Value::String(name.clone())).map_err(|_| {
                        SimError::Setup(format!("--preset {name}: not one of orca, cam752, hd1080, fg2200"))
                    })?;
                let cams = preset.cameras(render::ColorMode::Gray);
                let c = cams.iter().find(|c| c.width == width && c.height == height).ok_or_else(|| {
                    let sizes: Vec<String> = cams.iter().map(|c| format!("{}×{}", c.width, c.height)).collect();
                    SimError::Setup(format!("--preset {name} is {}, the image is {width}×{height}", sizes[0]))
                })?;
                let k = &c.intrinsics;
                Ok(PinholeCamera { width, height, fx: k.fx, fy: k.fy, cx: k.cx, cy: k.cy })
            }
            Intrinsics::Given { fx, fy, cx, cy } => {
                if ![fx, fy].iter().all(|f| f.is_finite() && **f > 0.0) || ![cx, cy].iter().all(|c| c.is_finite()) {
                    return Err(SimError::Setup("--fx/--fy must be positive, --cx/--cy finite".into()));
                }
                Ok(PinholeCamera { width, height, fx: *fx, fy: *fy, cx: *cx, cy: *cy })
            }
        }
    }
}

#[derive(serde::Serialize)]
struct Line<'a> {
    file: &'a str,
    centroid_px: [f64; 2],
    bbox_px: [u32; 4],
    pixels: u32,
    subtended_angle_rad: f64,
    wingtips_px: [[f64; 2]; 2],
    alpha_deg: Option<f64>,
    alpha_unobservable: Option<vision::Unobservable>,
    span_px: f64,
    contrast: f64,
    peak_contrast: f64,
    noise_sigma: f64,
    clutter_sigma: f64,
    sharpness: f64,
    thickness_px: f64,
    at_image_border: bool,
    score: f64,
    polarity: vision::Polarity,
    u_cam: [f64; 3],
}

/// Which detections `detect_files` lists.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Listing {
    /// Those scoring at least this (aircraft-like), best first.
    AtLeast(f64),
    /// Every segmented object, best first.
    All,
}

/// The largest image side the vision chain takes (the renderer's own limit):
/// a small compressed file can claim a huge image (20000×20000 px in 389 kB
/// decoded to 774 MiB), so the header is read first.
pub const MAX_IMAGE_SIDE_PX: u32 = 8192;

/// Reads an image as 8-bit gray; an error names the file.
pub fn load_gray(path: &Path) -> Result<GrayImage> {
    let cannot = |e: &dyn std::fmt::Display| SimError::Setup(format!("{}: cannot read the image: {e}", path.display()));
    let reader =
        || image::ImageReader::open(path).map_err(|e| cannot(&e))?.with_guessed_format().map_err(|e| cannot(&e));
    let (w, h) = reader()?.into_dimensions().map_err(|e| cannot(&e))?;
    if w > MAX_IMAGE_SIDE_PX || h > MAX_IMAGE_SIDE_PX {
        return Err(SimError::Setup(format!(
            "{}: {w}×{h} px is larger than the vision chain takes ({MAX_IMAGE_SIDE_PX} px a side at most)",
            path.display()
        )));
    }
    let img = reader()?.decode().map_err(|e| cannot(&e))?.into_luma8();
    let (w, h) = img.dimensions();
    GrayImage::from_vec(w as usize, h as usize, img.into_raw())
        .ok_or_else(|| SimError::Setup(format!("{}: unexpected pixel buffer", path.display())))
}

/// Runs the detector on each image and writes one JSON line per listed
/// detection, best score first; per image, a line on stderr with the counts
/// and the detector's time.
pub fn detect_files(
    images: &[PathBuf],
    intrinsics: &Intrinsics,
    listing: Listing,
    max_objects: Option<usize>,
    speck_offset: Option<u8>,
    out: &mut impl Write,
) -> Result<()> {
    if let Listing::AtLeast(s) = listing
        && !(0.0..=1.0).contains(&s)
    {
        return Err(SimError::Setup(format!("--min-score {s}: must be in [0, 1]")));
    }
    let mut detector = Detector::default();
    if let Some(n) = max_objects {
        detector.config.max_candidates = n;
        // Every object means every object: no area budget either.
        if n == 0 {
            detector.config.max_roi_area_px = 0;
        }
    }
    if let Some(o) = speck_offset {
        detector.config.speck_offset = o;
    }
    for path in images {
        let img = load_gray(path)?;
        let cam = intrinsics.camera(img.width as u32, img.height as u32)?;
        let name = path.display().to_string();
        #[allow(clippy::disallowed_methods)] // the detector's wall time, printed, never fed back
        let started = std::time::Instant::now();
        let found = detector.detect(&img, &SearchPlan::default(), |_| true);
        let took_ms = started.elapsed().as_secs_f64() * 1e3;
        let listed: Vec<_> = match listing {
            Listing::All => found.iter().collect(),
            Listing::AtLeast(s) => found.iter().filter(|d| d.score >= s).collect(),
        };
        eprintln!("{name}: {} listed of {} objects, {took_ms:.1} ms", listed.len(), found.len());
        for d in listed {
            let m = vision::measure(d, &cam, None, 1.0);
            let line = Line {
                file: &name,
                centroid_px: d.centroid_px,
                bbox_px: d.bbox_px,
                pixels: d.pixels,
                subtended_angle_rad: m.subtended_angle_rad,
                wingtips_px: d.wingtips_px,
                alpha_deg: m.alpha_rad.map(f64::to_degrees),
                alpha_unobservable: m.alpha_unobservable,
                span_px: d.span_px,
                contrast: d.contrast,
                peak_contrast: d.peak_contrast,
                noise_sigma: d.noise_sigma,
                clutter_sigma: d.clutter_sigma,
                sharpness: d.sharpness,
                thickness_px: d.thickness_px,
                at_image_border: d.at_image_border,
                score: d.score,
                polarity: d.polarity,
                u_cam: m.u_cam,
            };
            let text = serde_json::to_string(&line).map_err(|e| SimError::Setup(e.to_string()))?;
            writeln!(out, "{text}").map_err(|source| SimError::Io { path: PathBuf::from("stdout"), source })?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn crc32(bytes: &[u8]) -> u32 {
        let mut c = 0xffff_ffffu32;
        for b in bytes {
            c ^= u32::from(*b);
            for _ in 0..8 {
                c = if c & 1 != 0 { 0xedb8_8320 ^ (c >> 1) } else { c >> 1 };
            }
        }
        !c
    }

    /// A PNG file whose header claims `w`×`h` greyscale (its pixel data cut short).
    fn png_claiming(w: u32, h: u32) -> Vec<u8> {
        let mut f = b"\x89PNG\r\n\x1a\n".to_vec();
        let mut ihdr = b"IHDR".to_vec();
        ihdr.extend(w.to_be_bytes());
        ihdr.extend(h.to_be_bytes());
        ihdr.extend([8, 0, 0, 0, 0]); // 8-bit grey, deflate, no interlace
        f.extend(13u32.to_be_bytes());
        f.extend(&ihdr);
        f.extend(crc32(&ihdr).to_be_bytes());
        // The start of the pixel data (a zlib header), so that the header is whole.
        let idat = b"IDAT\x78\x9c";
        f.extend(2u32.to_be_bytes());
        f.extend(idat);
        f.extend(crc32(idat).to_be_bytes());
        f
    }

    #[test]
    fn a_huge_image_is_refused_from_its_header() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("huge.png");
        std::fs::write(&p, png_claiming(20_000, 20_000)).unwrap();
        let e = load_gray(&p).unwrap_err().to_string();
        assert!(e.contains("20000×20000 px is larger") && e.contains("huge.png"), "{e}");
        // A normal size gets past the guard to the (here missing) pixel data.
        std::fs::write(&p, png_claiming(640, 480)).unwrap();
        let e = load_gray(&p).unwrap_err().to_string();
        assert!(e.contains("cannot read the image"), "{e}");
    }
}
