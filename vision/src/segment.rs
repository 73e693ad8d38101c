//! Detection and segmentation (thesis Fig 3.9 / 3.16): pre-filter, adaptive
//! threshold over the frame or foveal windows, centroids of the objects, ROI
//! windows, dark and bright thresholds inside each ROI, OR, closing,
//! reconstruction seeded by the binary ROI, and the silhouette's measures.

use crate::components::{Component, label_runs};
use crate::filter::{Polarity, Run, ThresholdScratch, adaptive_threshold_runs, box_mean_excluding, gaussian3};
use crate::image::{GrayImage, Rect};
use serde::{Deserialize, Serialize};

/// Parameters of the detection chain.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DetectorConfig {
    /// σ of the 3×3 Gaussian pre-filter (eq 3.10), px.
    pub sigma_px: f64,
    /// Side of the adaptive threshold's box, px (odd).
    pub window_px: usize,
    /// Full-frame threshold: grey levels away from the local mean.
    pub offset: u8,
    /// Which side of the local mean the full-frame threshold keeps.
    pub polarity: Polarity,
    /// ROI dark/bright thresholds: grey levels away from the ROI's local mean.
    pub roi_offset: u8,
    /// Margin around the previous wingspan that sizes the ROI (thesis: 20 px).
    pub roi_margin_px: usize,
    /// Objects larger than this (either side, px) are background structure.
    pub max_size_px: u32,
    /// At most this many objects per frame are segmented, those that stand
    /// out most first (`standout`); 0: all of them.
    pub max_candidates: usize,
    /// The ROIs segmented per frame cover at most this many pixels together
    /// (in standout order, skipping those that no longer fit; objects where a
    /// track is expected are always segmented); 0: no limit.
    pub max_roi_area_px: usize,
    /// The speck channel's threshold, grey levels (0: off): a distant
    /// aircraft is a speck of a pixel or two whose pre-filtered contrast
    /// stays below `offset` until ~1.7 km with the Orca rig; objects of this
    /// lower threshold on the frame's 2×2 means (whatever the speck's
    /// sub-pixel position) no larger than `speck_max_px` either side, and not
    /// part of an object of the first threshold, are candidates too. Raised
    /// to `speck_noise_k` × the 2×2 means' noise σ where the sensor is
    /// noisier, so that noise does not make them.
    /// At most `max_specks` of them, those that stand out most (cloud
    /// texture makes many).
    pub speck_offset: u8,
    pub speck_max_px: u32,
    pub speck_noise_k: f64,
    pub max_specks: usize,
    /// The ROI margin of a speck not yet tracked, px (`roi_margin_px` once it is).
    pub speck_roi_margin_px: usize,
    /// Eq 4.10 refinement radius, px.
    pub refine_radius_px: usize,
    /// Silhouettes softer than this are background structure (see `Detection::sharpness`).
    pub min_sharpness: f64,
    /// How a detection's aircraft score is formed (`Detection::score`).
    pub score: ScoreConfig,
}

/// The aircraft score of a detection: the product of ramps (0 below `lo`, 1
/// above `hi`, linear between) on what a single image tells an aircraft from
/// clutter by — its peak contrast against the sensor noise, the hardness of
/// its edges, and its peak contrast against the background's own structure
/// around it (cloud texture, gradients) — halved when it reaches the image's
/// border (ground objects and cloud reaching in from the edge).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ScoreConfig {
    /// Peak contrast over the noise σ.
    pub snr: [f64; 2],
    /// `Detection::sharpness`.
    pub sharpness: [f64; 2],
    /// Peak contrast over the background structure's σ.
    pub over_clutter: [f64; 2],
    /// What `vision detect` lists by default (everything with `--all`).
    pub min_score: f64,
}

impl Default for ScoreConfig {
    fn default() -> Self {
        Self { snr: [4.0, 10.0], sharpness: [0.2, 0.5], over_clutter: [2.0, 5.0], min_score: 0.5 }
    }
}

impl ScoreConfig {
    /// The score of a detection's measures, 0–1.
    pub fn score(
        &self,
        peak_contrast: f64,
        noise_sigma: f64,
        clutter_sigma: f64,
        sharpness: f64,
        at_border: bool,
    ) -> f64 {
        let ramp = |x: f64, [lo, hi]: [f64; 2]| {
            if hi > lo { ((x - lo) / (hi - lo)).clamp(0.0, 1.0) } else { f64::from(u8::from(x >= lo)) }
        };
        let border = if at_border { 0.5 } else { 1.0 };
        ramp(peak_contrast / noise_sigma.max(1e-6), self.snr)
            * ramp(sharpness, self.sharpness)
            * ramp(peak_contrast / clutter_sigma.max(1e-6), self.over_clutter)
            * border
    }
}

impl Default for DetectorConfig {
    fn default() -> Self {
        Self {
            sigma_px: 0.8,
            window_px: 15,
            offset: 6,
            polarity: Polarity::Both,
            roi_offset: 3,
            roi_margin_px: 20,
            max_size_px: 400,
            max_candidates: 32,
            max_roi_area_px: 120_000,
            speck_offset: 3,
            speck_max_px: 4,
            speck_noise_k: 5.0,
            max_specks: 8,
            speck_roi_margin_px: 10,
            refine_radius_px: 1,
            min_sharpness: 0.0,
            score: ScoreConfig::default(),
        }
    }
}

/// One segmented object.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Detection {
    /// Contrast-weighted centroid of the silhouette, px (pixel centres at integers).
    pub centroid_px: [f64; 2],
    /// Binary centroid of the silhouette, px.
    pub binary_centroid_px: [f64; 2],
    /// Inclusive bounds of the silhouette (x_min, y_min, x_max, y_max), px.
    pub bbox_px: [u32; 4],
    pub pixels: u32,
    /// Left and right wingtip after the eq 4.10 refinement, px.
    pub wingtips_px: [[f64; 2]; 2],
    /// Sub-pixel distance between the wingtips, px.
    pub span_px: f64,
    /// Mean absolute difference from the background, grey levels.
    pub contrast: f64,
    /// Largest absolute difference from the background on the silhouette, grey levels.
    pub peak_contrast: f64,
    /// The background's noise around it (robust σ), grey levels.
    pub noise_sigma: f64,
    /// The steepest step between neighbouring pixels on the silhouette, along
    /// the rows and along the columns, the smaller of the two, over its peak
    /// contrast: ≈ 1 for an aircraft's hard edges, well below for soft cloud
    /// structure and for thin filaments that are sharp only across.
    pub sharpness: f64,
    /// The background's structure around it: robust σ of the ROI's background
    /// pixels about their least-squares plane (a sky gradient is not
    /// structure, cloud texture is), grey levels.
    pub clutter_sigma: f64,
    /// How aircraft-like it is, 0–1 (`ScoreConfig`); detections come out best first.
    pub score: f64,
    /// The silhouette's extent across the wingtip chord, px (pixel centres,
    /// +1 for the pixel's own size): a wing seen broadside is far longer than
    /// this; a wing foreshortened below the fuselage and tail is not.
    pub thickness_px: f64,
    /// Darker or brighter than the background, by the summed contrast.
    pub polarity: Polarity,
    /// The ROI window it was segmented in.
    pub roi: Rect,
    /// The silhouette reaches the image border: it may be cut there.
    pub at_image_border: bool,
}

/// The detector's state and buffers; one per camera.
#[derive(Debug, Clone, Default)]
pub struct Detector {
    pub config: DetectorConfig,
    filtered: GrayImage,
    scratch: ThresholdScratch,
    runs: Vec<Run>,
    speck_runs: Vec<Run>,
    /// The speck channel's image: 2×2 means (`box2_mean`).
    speck_image: GrayImage,
    /// The first threshold's pixels (the speck channel skips objects that hold any).
    marked: Vec<bool>,
}

/// Hints for one frame: where to look and what is known.
#[derive(Debug, Clone, Default)]
pub struct SearchPlan {
    /// Areas for the first threshold; empty = the full frame.
    pub areas: Vec<Rect>,
    /// Previous wingspans, px, near a position: the ROI is sized from them.
    pub span_hints: Vec<([f64; 2], f64)>,
}

impl Detector {
    pub fn new(config: DetectorConfig) -> Self {
        Self { config, ..Self::default() }
    }

    /// The pre-filtered image of the last frame.
    pub fn filtered(&self) -> &GrayImage {
        &self.filtered
    }

    /// Detects and segments the objects of one frame. `keep` sees each
    /// thresholded object's centroid and may reject it (e.g. below the horizon).
    /// With `plan.areas` (foveal windows) only those windows, grown by the
    /// threshold box's reach, are processed at all.
    pub fn detect(&mut self, img: &GrayImage, plan: &SearchPlan, keep: impl Fn([f64; 2]) -> bool) -> Vec<Detection> {
        if plan.areas.is_empty() {
            let mut out = self.detect_full(img, plan, &keep);
            sort_best_first(&mut out);
            return out;
        }
        // The windows already hold the ROI margin; the crop adds the threshold box's reach.
        let grow = self.config.window_px / 2 + 1;
        let mut out: Vec<Detection> = Vec::new();
        for area in merge_overlapping(&plan.areas) {
            let crop = Rect {
                x0: area.x0.saturating_sub(grow),
                y0: area.y0.saturating_sub(grow),
                x1: area.x1 + grow,
                y1: area.y1 + grow,
            }
            .clip(img.width, img.height);
            let sub = img.crop(crop);
            let (dx, dy) = (crop.x0 as f64, crop.y0 as f64);
            let sub_plan = SearchPlan {
                areas: Vec::new(),
                span_hints: plan.span_hints.iter().map(|(p, s)| ([p[0] - dx, p[1] - dy], *s)).collect(),
            };
            let found = self.detect_full(&sub, &sub_plan, &|c: [f64; 2]| {
                let (x, y) = (c[0] + dx, c[1] + dy);
                let inside = x >= area.x0 as f64 - 0.5
                    && x < area.x1 as f64 - 0.5
                    && y >= area.y0 as f64 - 0.5
                    && y < area.y1 as f64 - 0.5;
                inside && keep([x, y])
            });
            for d in found {
                let d = d.shifted(crop.x0, crop.y0);
                if !out.iter().any(|o| same_object(o, &d)) {
                    out.push(d);
                }
            }
        }
        sort_best_first(&mut out);
        out
    }

    fn detect_full(&mut self, img: &GrayImage, plan: &SearchPlan, keep: &dyn Fn([f64; 2]) -> bool) -> Vec<Detection> {
        gaussian3(img, self.config.sigma_px, &mut self.filtered);
        let area = img.rect();
        self.runs.clear();
        self.speck_runs.clear();
        let (window, polarity) = (self.config.window_px, self.config.polarity);
        adaptive_threshold_runs(
            &self.filtered,
            area,
            window,
            self.config.offset,
            polarity,
            &mut self.scratch,
            &mut self.runs,
        );
        let speck_offset = if self.config.speck_offset > 0 {
            box2_mean(img, &mut self.speck_image);
            self.speck_offset()
        } else {
            None
        };
        if let Some(o) = speck_offset {
            adaptive_threshold_runs(
                &self.speck_image,
                area,
                window,
                o,
                polarity,
                &mut self.scratch,
                &mut self.speck_runs,
            );
        }
        let max = self.config.max_size_px;
        let mut objects: Vec<(Component, bool)> = label_runs(&self.runs)
            .into_iter()
            .filter(|c| c.width() <= max && c.height() <= max && keep(c.centroid_px))
            .map(|c| (c, false))
            .collect();
        if speck_offset.is_some() {
            objects.extend(self.specks(img, keep).into_iter().map(|c| (c, true)));
        }
        // A bounded cost in clutter: the objects that stand out most from
        // what surrounds them are segmented first, and at most
        // `max_candidates`; only those get their runs copied out.
        let mut ranked: Vec<(f64, (Component, bool))> = objects
            .into_iter()
            .map(|(c, speck)| (standout(&self.filtered, &c, &self.runs, speck), (c, speck)))
            .collect();
        ranked.sort_by(|a, b| by_standout((a.0, &a.1.0), (b.0, &b.1.0)));
        if self.config.max_candidates > 0 {
            ranked.truncate(self.config.max_candidates);
        }
        let candidates: Vec<(Component, bool, Vec<Run>)> = ranked
            .into_iter()
            .map(|(_, (c, speck))| {
                let runs = c.runs.iter().map(|&i| self.runs[i as usize]).collect();
                (c, speck, runs)
            })
            .collect();
        let mut out: Vec<Detection> = Vec::new();
        let mut roi_area_px = 0usize;
        for (c, speck, runs) in &candidates {
            let span_hint = plan
                .span_hints
                .iter()
                .filter(|(p, _)| (p[0] - c.centroid_px[0]).hypot(p[1] - c.centroid_px[1]) < 30.0)
                .map(|h| h.1)
                .fold(0.0f64, f64::max);
            let size = f64::from(c.width().max(c.height())).max(span_hint);
            // A speck nobody tracks yet needs only the threshold box's reach around it.
            let margin =
                if *speck && span_hint == 0.0 { self.config.speck_roi_margin_px } else { self.config.roi_margin_px };
            let half = size / 2.0 + margin as f64;
            let roi = Rect::around(c.centroid_px[0], c.centroid_px[1], half, half, img.width, img.height);
            // The ROI chain costs in proportion to its area: past the frame's
            // budget, objects are segmented only while they fit in it — except
            // where a track is expected (a near intruder is large, and the
            // one that matters most).
            let area = roi.width() * roi.height();
            let tracked = span_hint > 0.0;
            if !tracked && self.config.max_roi_area_px > 0 && roi_area_px + area > self.config.max_roi_area_px {
                continue;
            }
            roi_area_px += area;
            let Some(d) = segment_roi(img, &self.filtered, roi, runs, &self.config) else { continue };
            // Two objects of the first threshold may reconstruct to one silhouette.
            if out.iter().any(|o| same_object(o, &d)) {
                continue;
            }
            out.push(d);
        }
        out
    }

    /// The speck channel's threshold for this frame (its 2×2 means in
    /// `speck_image`), if it is on and below the first threshold's.
    fn speck_offset(&self) -> Option<u8> {
        let cfg = &self.config;
        if cfg.speck_offset == 0 {
            return None;
        }
        let noise_floor = (cfg.speck_noise_k * noise_sigma_at(&self.speck_image, 2)).ceil();
        let offset = f64::from(cfg.speck_offset).max(noise_floor);
        (offset < f64::from(cfg.offset)).then_some(offset as u8)
    }

    /// The speck channel (`DetectorConfig::speck_offset`): small objects of
    /// the lower threshold on the 2×2 means (`self.speck_runs`) that hold no
    /// pixel of the first threshold's, the `max_specks` that stand out most,
    /// in the frame's pixels (each 2×2 mean covers its pixel and the ones
    /// right and below). Their runs are appended to `self.runs`, which their
    /// components index.
    fn specks(&mut self, img: &GrayImage, keep: &dyn Fn([f64; 2]) -> bool) -> Vec<Component> {
        let cfg = &self.config;
        let (w, h) = (img.width, img.height);
        self.marked.clear();
        self.marked.resize(w * h, false);
        for r in &self.runs {
            self.marked[r.y as usize * w + r.x0 as usize..r.y as usize * w + r.x1 as usize].fill(true);
        }
        let covered = |r: Run| {
            let x1 = (r.x1 + 1).min(w as u32);
            let below = (r.y as usize + 1 < h).then_some(Run { y: r.y + 1, x0: r.x0, x1 });
            std::iter::once(Run { x1, ..r }).chain(below)
        };
        let marked = &self.marked;
        let speck_runs = &self.speck_runs;
        let holds_marked = |c: &Component| {
            c.runs.iter().flat_map(|&i| covered(speck_runs[i as usize])).any(|r| {
                let row = r.y as usize * w;
                marked[row + r.x0 as usize..row + r.x1 as usize].iter().any(|&m| m)
            })
        };
        let mut ranked: Vec<(f64, Component)> = label_runs(speck_runs)
            .into_iter()
            .filter(|c| c.width() <= cfg.speck_max_px && c.height() <= cfg.speck_max_px)
            .filter(|c| keep([c.centroid_px[0] + 0.5, c.centroid_px[1] + 0.5]) && !holds_marked(c))
            .map(|c| (standout(&self.speck_image, &c, speck_runs, true), c))
            .collect();
        ranked.sort_by(|a, b| by_standout((a.0, &a.1), (b.0, &b.1)));
        ranked.truncate(cfg.max_specks);
        let mut out = Vec::with_capacity(ranked.len());
        for (_, mut c) in ranked {
            let first = self.runs.len() as u32;
            let runs: Vec<Run> = c.runs.iter().flat_map(|&i| covered(self.speck_runs[i as usize])).collect();
            self.runs.extend(runs);
            c.runs = (first..self.runs.len() as u32).collect();
            c.x_max = (c.x_max + 1).min(w as u32 - 1);
            c.y_max = (c.y_max + 1).min(h as u32 - 1);
            c.centroid_px = [c.centroid_px[0] + 0.5, c.centroid_px[1] + 0.5];
            out.push(c);
        }
        out
    }
}

/// Most standing out first; equal ones by position (a thread-independent order).
fn by_standout(a: (f64, &Component), b: (f64, &Component)) -> std::cmp::Ordering {
    b.0.total_cmp(&a.0).then(a.1.y_min.cmp(&b.1.y_min)).then(a.1.x_min.cmp(&b.1.x_min))
}

/// 2×2 means of `src` (rounded; the last row and column repeat the one
/// before): a speck's contrast whatever its sub-pixel position — the 3×3
/// pre-filter's peak falls by a third when a one-pixel target straddles two pixels.
fn box2_mean(src: &GrayImage, dst: &mut GrayImage) {
    let (w, h) = (src.width, src.height);
    if dst.width != w || dst.height != h {
        *dst = GrayImage::new(w, h);
    }
    for y in 0..h {
        let (a, b) = (src.row(y), src.row((y + 1).min(h - 1)));
        let out = &mut dst.data[y * w..(y + 1) * w];
        for (x, o) in out.iter_mut().enumerate() {
            let x1 = (x + 1).min(w - 1);
            let sum = u16::from(a[x]) + u16::from(a[x1]) + u16::from(b[x]) + u16::from(b[x1]);
            *o = ((sum + 2) / 4) as u8;
        }
    }
}

/// The noise σ of `img`, grey levels, at a spacing of `step` px: from the
/// median absolute second difference p(x−step) − 2p(x) + p(x+step) along
/// every eighth row (independent noise: variance 6σ²; smooth sky and cloud
/// add little), interpolated within its integer bin (at σ ~1 the plain
/// median moves in steps of 20 %). On the 2×2 means with a step of 2 the
/// means are of disjoint pixels: their σ counts the noise's correlation
/// between neighbouring pixels (optics blur, JPEG), which halving the
/// pixels' σ would not.
fn noise_sigma_at(img: &GrayImage, step: usize) -> f64 {
    let mut counts = [0u32; 1021];
    let mut n = 0u32;
    for y in (0..img.height).step_by(8) {
        let row = img.row(y);
        for x in step..row.len().saturating_sub(step) {
            let d = (i16::from(row[x - step]) - 2 * i16::from(row[x]) + i16::from(row[x + step])).unsigned_abs();
            counts[usize::from(d)] += 1;
            n += 1;
        }
    }
    if n == 0 {
        return 0.0;
    }
    // Bin k holds |d| in [k − ½, k + ½), bin 0 in [0, ½).
    let half = f64::from(n) / 2.0;
    let mut below = 0.0;
    let mut median = 0.0;
    for (k, &c) in counts.iter().enumerate() {
        let c = f64::from(c);
        if below + c >= half && c > 0.0 {
            let (lo, width) = if k == 0 { (0.0, 0.5) } else { (k as f64 - 0.5, 1.0) };
            median = lo + (half - below) / c * width;
            break;
        }
        below += c;
    }
    1.4826 * median / 6f64.sqrt()
}

/// How far an object of the first threshold stands out, cheaply: its largest
/// difference from the mean of a one-pixel frame two pixels outside its box
/// (the background it interrupts), discounted by that frame's spread σ as
/// 1 / (1 + σ/3) (a piece of a cloud's edge has bright cloud on one side of
/// its frame and sky on the other; an aircraft interrupts an even sky), and
/// over the square root of its box's longer
/// side (large structure — cloud edges, terrain — is rarely an aircraft and
/// costs most to segment); specks of one or two pixels come last — unless
/// they come from the speck channel (`speck`), whose threshold stands above
/// the noise.
fn standout(filtered: &GrayImage, c: &Component, all_runs: &[Run], speck: bool) -> f64 {
    let (w, h) = (filtered.width as i64, filtered.height as i64);
    let (x0, y0) = (i64::from(c.x_min) - 2, i64::from(c.y_min) - 2);
    let (x1, y1) = (i64::from(c.x_max) + 2, i64::from(c.y_max) + 2);
    let (mut sum, mut sum_sq, mut n) = (0u64, 0u64, 0u64);
    let mut add = |x: i64, y: i64| {
        if (0..w).contains(&x) && (0..h).contains(&y) {
            let v = u64::from(filtered.get(x as usize, y as usize));
            sum += v;
            sum_sq += v * v;
            n += 1;
        }
    };
    for x in x0..=x1 {
        add(x, y0);
        add(x, y1);
    }
    for y in y0 + 1..y1 {
        add(x0, y);
        add(x1, y);
    }
    if n == 0 {
        return 0.0;
    }
    let mean = sum as f64 / n as f64;
    let ring_sd = (sum_sq as f64 / n as f64 - mean * mean).max(0.0).sqrt();
    let peak = c
        .runs
        .iter()
        .map(|&i| all_runs[i as usize])
        .flat_map(|r| (r.x0..r.x1).map(move |x| (x as usize, r.y as usize)))
        .map(|(x, y)| (f64::from(filtered.get(x, y)) - mean).abs())
        .fold(0.0, f64::max);
    // One or two pixels over the threshold are mostly sensor noise: ranked after the rest.
    let noise_speck = if c.pixels < 3 && !speck { 1e-3 } else { 1.0 };
    noise_speck * peak / (1.0 + ring_sd / 3.0) / f64::from(c.width().max(c.height())).sqrt()
}

/// Best score first; equal scores by position (a stable, thread-independent order).
fn sort_best_first(out: &mut [Detection]) {
    out.sort_by(|a, b| {
        b.score
            .total_cmp(&a.score)
            .then(a.centroid_px[1].total_cmp(&b.centroid_px[1]))
            .then(a.centroid_px[0].total_cmp(&b.centroid_px[0]))
    });
}

impl Detection {
    /// The same detection in an image whose origin is `(-x0, -y0)` from this one's.
    pub fn shifted(mut self, x0: usize, y0: usize) -> Self {
        let (dx, dy) = (x0 as f64, y0 as f64);
        let [t0, t1] = &mut self.wingtips_px;
        for p in [&mut self.centroid_px, &mut self.binary_centroid_px, t0, t1] {
            p[0] += dx;
            p[1] += dy;
        }
        let (ux, uy) = (x0 as u32, y0 as u32);
        self.bbox_px = [self.bbox_px[0] + ux, self.bbox_px[1] + uy, self.bbox_px[2] + ux, self.bbox_px[3] + uy];
        self.roi = Rect { x0: self.roi.x0 + x0, y0: self.roi.y0 + y0, x1: self.roi.x1 + x0, y1: self.roi.y1 + y0 };
        self
    }
}

fn same_object(a: &Detection, b: &Detection) -> bool {
    let inside = |p: [f64; 2], bb: [u32; 4]| {
        p[0] >= f64::from(bb[0]) - 0.5
            && p[0] <= f64::from(bb[2]) + 0.5
            && p[1] >= f64::from(bb[1]) - 0.5
            && p[1] <= f64::from(bb[3]) + 0.5
    };
    inside(a.centroid_px, b.bbox_px) || inside(b.centroid_px, a.bbox_px)
}

/// Overlapping windows become their bounding rectangle (runs must not repeat).
fn merge_overlapping(areas: &[Rect]) -> Vec<Rect> {
    let mut out: Vec<Rect> = Vec::new();
    for &a in areas.iter().filter(|a| !a.is_empty()) {
        let mut cur = a;
        loop {
            let hit = out.iter().position(|o| o.x0 < cur.x1 && cur.x0 < o.x1 && o.y0 < cur.y1 && cur.y0 < o.y1);
            match hit {
                Some(i) => {
                    let o = out.swap_remove(i);
                    cur =
                        Rect { x0: o.x0.min(cur.x0), y0: o.y0.min(cur.y0), x1: o.x1.max(cur.x1), y1: o.y1.max(cur.y1) };
                }
                None => break,
            }
        }
        out.push(cur);
    }
    out.sort_by_key(|r| (r.y0, r.x0));
    out
}

/// 3×3 binary dilation (`grow`) or erosion (`!grow`; outside counts as set),
/// separably: a 3-wide pass along the rows, then along the columns.
fn morph3(mask: &[bool], w: usize, h: usize, grow: bool) -> Vec<bool> {
    let combine = |a: bool, b: bool| if grow { a | b } else { a & b };
    let edge = !grow;
    let mut rows = vec![false; w * h];
    for y in 0..h {
        let m = &mask[y * w..(y + 1) * w];
        let out = &mut rows[y * w..(y + 1) * w];
        for x in 0..w {
            let l = if x > 0 { m[x - 1] } else { edge };
            let r = if x + 1 < w { m[x + 1] } else { edge };
            out[x] = combine(combine(l, m[x]), r);
        }
    }
    let mut out = vec![false; w * h];
    for y in 0..h {
        for x in 0..w {
            let u = if y > 0 { rows[(y - 1) * w + x] } else { edge };
            let d = if y + 1 < h { rows[(y + 1) * w + x] } else { edge };
            out[y * w + x] = combine(combine(u, rows[y * w + x]), d);
        }
    }
    out
}

/// The ROI chain on one object; `None` when nothing survives.
fn segment_roi(
    raw: &GrayImage,
    filtered: &GrayImage,
    roi: Rect,
    object_runs: &[Run],
    cfg: &DetectorConfig,
) -> Option<Detection> {
    let (w, h) = (roi.width(), roi.height());
    if w == 0 || h == 0 {
        return None;
    }
    let gray = filtered.crop(roi);
    // The binary ROI of this object seeds the reconstruction.
    let mut marker = vec![false; w * h];
    for r in object_runs {
        let y = r.y as usize;
        if y < roi.y0 || y >= roi.y1 {
            continue;
        }
        for x in (r.x0 as usize).max(roi.x0)..(r.x1 as usize).min(roi.x1) {
            marker[(y - roi.y0) * w + (x - roi.x0)] = true;
        }
    }
    // The object and two pixels around it (the pre-filter's spread and partial coverage).
    let core = morph3(&morph3(&marker, w, h, true), w, h, true);
    let mean = box_mean_excluding(&gray, &core, cfg.window_px);
    let off = f32::from(cfg.roi_offset);
    // Darker and brighter pixels (the thesis thresholds the inverse image for the
    // bright ones: the same as the other side of the local mean), OR-ed.
    let or: Vec<bool> =
        gray.data.iter().zip(&mean).map(|(&g, &m)| f32::from(g) < m - off || f32::from(g) > m + off).collect();
    let closed = morph3(&morph3(&or, w, h, true), w, h, false);
    // Seeds: the binary ROI's pixels the ROI thresholds confirm. A strong
    // object drags the first threshold's box mean and lights a ring of sky
    // around itself on the other polarity; the ROI's thresholds, against a
    // mean without the object, do not, so that ring neither seeds nor joins.
    // Only when they confirm nothing does the binary ROI stand alone.
    let confirmed: Vec<bool> = closed.iter().zip(&marker).map(|(&c, &m)| c && m).collect();
    let silhouette = if confirmed.iter().any(|&c| c) {
        reconstruct(&confirmed, &closed, w, h)
    } else {
        reconstruct(&marker, &marker, w, h)
    };
    let pixels = silhouette.iter().filter(|&&s| s).count() as u32;
    if pixels == 0 {
        return None;
    }
    // The ROI holds the wingspan plus a margin: a silhouette that reaches its
    // border is background structure (terrain, cloud edge) grown by the
    // reconstruction, not an aircraft. The image's own edges do not count.
    let touches = |x: usize, y: usize| {
        (x == 0 && roi.x0 > 0)
            || (y == 0 && roi.y0 > 0)
            || (x + 1 == w && roi.x1 < raw.width)
            || (y + 1 == h && roi.y1 < raw.height)
    };
    if (0..h).any(|y| (0..w).any(|x| silhouette[y * w + x] && touches(x, y))) {
        return None;
    }
    // Background: per column, interpolated between the nearest pixels above
    // and below that are clear of the silhouette (sky gradients, haze bands);
    // the noise from the MAD of the same prediction on background pixels.
    let near = morph3(&morph3(&silhouette, w, h, true), w, h, true);
    let px = |x: usize, y: usize| f64::from(raw.get(roi.x0 + x, roi.y0 + y));
    let mut bg_map = vec![0f64; w * h];
    for x in 0..w {
        let mut above: Option<usize> = None;
        let mut below_of = vec![None; h];
        let mut next = None;
        for y in (0..h).rev() {
            below_of[y] = next;
            if !near[y * w + x] {
                next = Some(y);
            }
        }
        for (y, below) in below_of.iter().enumerate() {
            let i = y * w + x;
            bg_map[i] = if !near[i] {
                px(x, y)
            } else {
                match (above, *below) {
                    (Some(a), Some(b)) => px(x, a) + (px(x, b) - px(x, a)) * (y - a) as f64 / (b - a) as f64,
                    (Some(a), None) => px(x, a),
                    (None, Some(b)) => px(x, b),
                    (None, None) => px(x, y),
                }
            };
            if !near[i] {
                above = Some(y);
            }
        }
    }
    let mut residuals: Vec<f64> = Vec::with_capacity(w * h);
    for y in 2..h.saturating_sub(2) {
        for x in 0..w {
            if !near[y * w + x] && !near[(y - 2) * w + x] && !near[(y + 2) * w + x] {
                residuals.push((px(x, y) - (px(x, y - 2) + px(x, y + 2)) / 2.0).abs());
            }
        }
    }
    let noise_sigma = if residuals.is_empty() {
        1.0
    } else {
        let mid = residuals.len() / 2;
        1.4826 * *residuals.select_nth_unstable_by(mid, f64::total_cmp).1 / 1.5f64.sqrt()
    }
    // A smooth rendered sky has a MAD of zero; 8-bit quantisation and
    // rendering still leave ~half a grey level.
    .max(0.6);
    let clutter_sigma = plane_residual_sigma(&near, w, h, &px).max(noise_sigma);
    let background = |x: usize, y: usize| bg_map[y * w + x];
    let contrast: Vec<f64> = (0..w * h).map(|i| (px(i % w, i / w) - bg_map[i]).abs()).collect();
    // Centroid weights: the silhouette and its one-pixel ring (partial coverage).
    let ring = morph3(&silhouette, w, h, true);
    let (mut sw, mut swx, mut swy, mut signed) = (0.0, 0.0, 0.0, 0.0);
    let (mut bx, mut by) = (0.0, 0.0);
    let (mut x_min, mut y_min, mut x_max, mut y_max) = (usize::MAX, usize::MAX, 0, 0);
    for y in 0..h {
        for x in 0..w {
            let i = y * w + x;
            if silhouette[i] {
                bx += x as f64;
                by += y as f64;
                x_min = x_min.min(x);
                x_max = x_max.max(x);
                y_min = y_min.min(y);
                y_max = y_max.max(y);
            }
            if ring[i] {
                let d = f64::from(raw.get(roi.x0 + x, roi.y0 + y)) - background(x, y);
                signed += d;
                sw += d.abs();
                swx += d.abs() * x as f64;
                swy += d.abs() * y as f64;
            }
        }
    }
    let peak_contrast = (0..w * h).filter(|&i| silhouette[i]).map(|i| contrast[i]).fold(0.0, f64::max);
    // Steepest steps along the rows and along the columns: a speck falls off
    // steeply both ways, a thin cloud filament only across itself.
    let (mut steep_x, mut steep_y): (f64, f64) = (0.0, 0.0);
    for y in 0..h {
        for x in 0..w {
            if !ring[y * w + x] {
                continue;
            }
            let p = px(x, y);
            if x + 1 < w {
                steep_x = steep_x.max((px(x + 1, y) - p).abs());
            }
            if y + 1 < h {
                steep_y = steep_y.max((px(x, y + 1) - p).abs());
            }
        }
    }
    let sharpness = if peak_contrast > 0.0 { steep_x.min(steep_y) / peak_contrast } else { 0.0 };
    if sharpness < cfg.min_sharpness {
        return None;
    }
    let at_image_border = (roi.x0 + x_min == 0)
        || (roi.y0 + y_min == 0)
        || (roi.x0 + x_max + 1 >= raw.width)
        || (roi.y0 + y_max + 1 >= raw.height);
    let n = f64::from(pixels);
    let binary_centroid = [roi.x0 as f64 + bx / n, roi.y0 as f64 + by / n];
    let centroid = if sw > 0.0 { [roi.x0 as f64 + swx / sw, roi.y0 as f64 + swy / sw] } else { binary_centroid };
    let tip_px = wing_tips(&silhouette, &ring, w);
    let (tips, span) = wingtips(&silhouette, &contrast, w, tip_px, noise_sigma, cfg.refine_radius_px);
    let thickness_px = thickness_across(&silhouette, w, tips);
    let shift = |p: [f64; 2]| [p[0] + roi.x0 as f64, p[1] + roi.y0 as f64];
    Some(Detection {
        centroid_px: centroid,
        binary_centroid_px: binary_centroid,
        bbox_px: [(roi.x0 + x_min) as u32, (roi.y0 + y_min) as u32, (roi.x0 + x_max) as u32, (roi.y0 + y_max) as u32],
        pixels,
        wingtips_px: [shift(tips[0]), shift(tips[1])],
        span_px: span,
        contrast: sw / f64::from(ring.iter().filter(|&&r| r).count() as u32).max(1.0),
        peak_contrast,
        noise_sigma,
        sharpness,
        clutter_sigma,
        thickness_px,
        score: cfg.score.score(peak_contrast, noise_sigma, clutter_sigma, sharpness, at_image_border),
        polarity: if signed < 0.0 { Polarity::Dark } else { Polarity::Bright },
        roi,
        at_image_border,
    })
}

/// The extent of the silhouette across the chord between the tips, px.
fn thickness_across(silhouette: &[bool], w: usize, tips: [[f64; 2]; 2]) -> f64 {
    let (dx, dy) = (tips[1][0] - tips[0][0], tips[1][1] - tips[0][1]);
    let len = dx.hypot(dy);
    let (nx, ny) = if len > 1e-9 { (-dy / len, dx / len) } else { (0.0, 1.0) };
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for (i, _) in silhouette.iter().enumerate().filter(|(_, s)| **s) {
        let d = (i % w) as f64 * nx + (i / w) as f64 * ny;
        lo = lo.min(d);
        hi = hi.max(d);
    }
    if hi >= lo { hi - lo + 1.0 } else { 0.0 }
}

/// Robust σ (1.4826 × median absolute residual) of the pixels outside `exclude`
/// about their least-squares plane a + b·x + c·y; 0 with fewer than 8 pixels.
fn plane_residual_sigma(exclude: &[bool], w: usize, h: usize, px: &dyn Fn(usize, usize) -> f64) -> f64 {
    let mut m = nalgebra::Matrix3::<f64>::zeros();
    let mut rhs = nalgebra::Vector3::<f64>::zeros();
    let mut n = 0usize;
    for y in 0..h {
        for x in 0..w {
            if !exclude[y * w + x] {
                let a = nalgebra::Vector3::new(1.0, x as f64, y as f64);
                m += a * a.transpose();
                rhs += a * px(x, y);
                n += 1;
            }
        }
    }
    if n < 8 {
        return 0.0;
    }
    // A degenerate layout (one row or column of background) fits a constant.
    let coef = m.try_inverse().map_or(nalgebra::Vector3::new(rhs[0] / n as f64, 0.0, 0.0), |inv| inv * rhs);
    let mut residuals: Vec<f64> = Vec::with_capacity(n);
    for y in 0..h {
        for x in 0..w {
            if !exclude[y * w + x] {
                residuals.push((px(x, y) - coef[0] - coef[1] * x as f64 - coef[2] * y as f64).abs());
            }
        }
    }
    let mid = residuals.len() / 2;
    1.4826 * *residuals.select_nth_unstable_by(mid, f64::total_cmp).1
}

/// Binary reconstruction by dilation of `marker` under `mask` (8-connected):
/// the mask's objects that contain a marker pixel.
pub fn reconstruct(marker: &[bool], mask: &[bool], w: usize, h: usize) -> Vec<bool> {
    let mut out = vec![false; w * h];
    let mut stack: Vec<usize> = marker.iter().enumerate().filter(|(i, m)| **m && mask[*i]).map(|(i, _)| i).collect();
    for &i in &stack {
        out[i] = true;
    }
    while let Some(i) = stack.pop() {
        let (x, y) = ((i % w) as isize, (i / w) as isize);
        for dy in -1..=1 {
            for dx in -1..=1 {
                let (xx, yy) = (x + dx, y + dy);
                if xx < 0 || yy < 0 || xx >= w as isize || yy >= h as isize {
                    continue;
                }
                let j = yy as usize * w + xx as usize;
                if mask[j] && !out[j] {
                    out[j] = true;
                    stack.push(j);
                }
            }
        }
    }
    out
}

/// The wingtips: the two silhouette pixels farthest apart whose chord runs
/// over the silhouette (≥ 90 % of it on the silhouette or its one-pixel
/// ring) — the wing is the aircraft's longest straight part (11 m against
/// 8.25 m for a C172) — or, when no chord is covered, the two farthest apart.
/// Left one first. The thesis takes the extreme columns and rows "in the
/// appropriate order", which picks the tail when it sticks out further
/// sideways; the covered chord rejects tail-to-wingtip pairs, whose chord
/// crosses open sky.
fn wing_tips(silhouette: &[bool], ring: &[bool], w: usize) -> [[usize; 2]; 2] {
    let h = silhouette.len() / w;
    let on = |x: isize, y: isize| {
        x >= 0 && y >= 0 && (x as usize) < w && (y as usize) < h && silhouette[y as usize * w + x as usize]
    };
    let mut boundary: Vec<[usize; 2]> = (0..h)
        .flat_map(|y| (0..w).map(move |x| [x, y]))
        .filter(|&[x, y]| {
            let (x, y) = (x as isize, y as isize);
            on(x, y) && !(on(x - 1, y) && on(x + 1, y) && on(x, y - 1) && on(x, y + 1))
        })
        .collect();
    if boundary.is_empty() {
        return [[0, 0]; 2];
    }
    // Bounded work on large silhouettes: every k-th boundary pixel.
    let step = boundary.len().div_ceil(300);
    boundary = boundary.into_iter().step_by(step).collect();
    let mut pairs: Vec<(usize, usize, usize)> = Vec::with_capacity(boundary.len() * boundary.len() / 2);
    for i in 0..boundary.len() {
        for j in i..boundary.len() {
            let (a, b) = (boundary[i], boundary[j]);
            pairs.push((a[0].abs_diff(b[0]).pow(2) + a[1].abs_diff(b[1]).pow(2), i, j));
        }
    }
    pairs.sort_by(|p, q| q.0.cmp(&p.0).then(p.1.cmp(&q.1)).then(p.2.cmp(&q.2)));
    let covered = |a: [usize; 2], b: [usize; 2]| {
        let n = a[0].abs_diff(b[0]).max(a[1].abs_diff(b[1])).max(1);
        let hits = (0..=n)
            .filter(|&k| {
                let t = k as f64 / n as f64;
                let x = (a[0] as f64 + t * (b[0] as f64 - a[0] as f64)).round() as usize;
                let y = (a[1] as f64 + t * (b[1] as f64 - a[1] as f64)).round() as usize;
                ring[y * w + x]
            })
            .count();
        hits as f64 >= 0.9 * (n + 1) as f64
    };
    let (_, i, j) =
        pairs.iter().take(4000).find(|(_, i, j)| covered(boundary[*i], boundary[*j])).copied().unwrap_or(pairs[0]);
    let (a, b) = (boundary[i], boundary[j]);
    if (a[0], a[1]) <= (b[0], b[1]) { [a, b] } else { [b, a] }
}

/// Wingtips (thesis 4.2, 3) from the two tip pixels: each tip's row set to
/// the grey-level weighted mean of eq 4.10 over its column ± `radius`, its
/// outer edge placed sub-pixel by the tip column's share of the next inner
/// column's contrast; on small silhouettes, where the thresholds lose the
/// faint wing ends, each tip is first followed outward along its rows while
/// the raw contrast stays above the noise. Returns the tips (ROI coordinates)
/// and the distance between them.
fn wingtips(
    silhouette: &[bool],
    contrast: &[f64],
    w: usize,
    tips_px: [[usize; 2]; 2],
    noise_sigma: f64,
    radius: usize,
) -> ([[f64; 2]; 2], f64) {
    let h = silhouette.len() / w;
    // The tip's rows: the run of silhouette rows through it in its column, ± radius.
    let band_of = |x: usize, y: usize| -> (usize, usize) {
        let (mut lo, mut hi) = (y, y);
        while lo > 0 && silhouette[(lo - 1) * w + x] {
            lo -= 1;
        }
        while hi + 1 < h && silhouette[(hi + 1) * w + x] {
            hi += 1;
        }
        (lo.saturating_sub(radius), (hi + radius).min(h - 1))
    };
    let width = tips_px[1][0].abs_diff(tips_px[0][0]) + 1;
    let reach = if width <= 12 { 3 } else { 0 };
    let tip = |[start, y]: [usize; 2], outward: isize| -> [f64; 2] {
        let band = band_of(start, y);
        let threshold = 1.5 * noise_sigma + 0.5;
        let strongest = |x: usize| (band.0..=band.1).map(|r| contrast[r * w + x]).fold(0.0, f64::max);
        // The silhouette's outer column may be the pre-filter's spread with no
        // contrast of its own: the tip's column is the outermost with contrast.
        let mut c0 = start;
        for back in 0..=2usize {
            let x = start as isize - outward * back as isize;
            if x < 0 || x >= w as isize {
                break;
            }
            c0 = x as usize;
            if strongest(c0) > threshold {
                break;
            }
        }
        // The wing's row there, followed outward pixel by pixel while the
        // contrast stands above the noise; the row moves by up to one per
        // column, so a wing sloping with the own aircraft's roll (up to 45°)
        // is followed to its end.
        let mut row =
            (band.0..=band.1).max_by(|a, b| contrast[a * w + c0].total_cmp(&contrast[b * w + c0])).unwrap_or(y);
        let best_near = |x: usize, r: usize| {
            (r.saturating_sub(1)..=(r + 1).min(h - 1))
                .map(|rr| (rr, contrast[rr * w + x]))
                .fold((r, f64::NEG_INFINITY), |a, b| if b.1 > a.1 { b } else { a })
        };
        let mut end = c0;
        let mut rows = vec![row];
        for step in 1..=reach {
            let x = c0 as isize + outward * step as isize;
            if x < 0 || x >= w as isize {
                break;
            }
            let (r, c) = best_near(x as usize, row);
            if c <= threshold {
                break;
            }
            end = x as usize;
            row = r;
            rows.push(row);
        }
        let at_end = best_near(end, row).1;
        let inner = end as isize - outward;
        let inner_row = rows.get(rows.len().wrapping_sub(2)).copied().unwrap_or(row);
        let reference = if inner >= 0 && (inner as usize) < w { best_near(inner as usize, inner_row).1 } else { 0.0 };
        let cover = if reference > 0.0 { (at_end / reference).clamp(0.0, 1.0) } else { 1.0 };
        let edge = end as f64 + outward as f64 * (cover - 0.5);
        let band = if end == c0 { band } else { (row.saturating_sub(radius), (row + radius).min(h - 1)) };
        // Eq 4.10 on the row of the tip column.
        let (mut s, mut sy) = (0.0, 0.0);
        for y in band.0..=band.1 {
            s += contrast[y * w + end];
            sy += contrast[y * w + end] * y as f64;
        }
        [edge, if s > 0.0 { sy / s } else { (band.0 + band.1) as f64 / 2.0 }]
    };
    // Left tip extends left, right tip right (a vertical wing: both by x order).
    let left = tip(tips_px[0], -1);
    let right = tip(tips_px[1], 1);
    ([left, right], (right[0] - left[0]).hypot(right[1] - left[1]))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// White Gaussian noise of σ on a smooth sky gradient (Box–Muller over a fixed LCG).
    fn noisy_sky(sigma: f64) -> GrayImage {
        let (w, h) = (400usize, 240usize);
        let mut state = 99u64;
        let mut uniform = || {
            state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            ((state >> 11) as f64 + 0.5) / (1u64 << 53) as f64
        };
        let data = (0..w * h)
            .map(|i| {
                let g = (-2.0 * uniform().ln()).sqrt() * (std::f64::consts::TAU * uniform()).cos();
                let sky = 120.0 + 40.0 * (i / w) as f64 / h as f64;
                (sky + sigma * g).round().clamp(0.0, 255.0) as u8
            })
            .collect();
        GrayImage::from_vec(w, h, data).unwrap()
    }

    #[test]
    fn the_frame_noise_estimate_follows_the_sensor_noise() {
        assert!(noise_sigma_at(&noisy_sky(0.0), 1) < 0.2);
        for sigma in [2.0, 4.0] {
            let img = noisy_sky(sigma);
            let est = noise_sigma_at(&img, 1);
            // The median of integer second differences: within ~15 %.
            assert!((est / sigma - 1.0).abs() < 0.15, "σ {sigma}: estimated {est}");
            // The 2×2 means of white noise: half of it.
            let mut means = GrayImage::default();
            box2_mean(&img, &mut means);
            let est = noise_sigma_at(&means, 2);
            assert!((est / (sigma / 2.0) - 1.0).abs() < 0.2, "σ {sigma}: 2×2 means' {est}");
        }
        // Blurred noise (each pixel the mean of itself and its right neighbour):
        // the pixels' σ falls by √2, the 2×2 means' by much less.
        let img = noisy_sky(4.0);
        let blurred = GrayImage::from_vec(
            img.width,
            img.height,
            (0..img.width * img.height)
                .map(|i| {
                    let j = if (i + 1) % img.width == 0 { i } else { i + 1 };
                    (u16::from(img.data[i]) + u16::from(img.data[j])).div_ceil(2) as u8
                })
                .collect(),
        )
        .unwrap();
        let mut means = GrayImage::default();
        box2_mean(&blurred, &mut means);
        let pixels = noise_sigma_at(&blurred, 1);
        let of_means = noise_sigma_at(&means, 2);
        assert!(of_means > 0.75 * pixels, "pixels {pixels}, 2×2 means {of_means}");
    }

    #[test]
    fn the_speck_channel_stands_down_where_the_noise_would_make_specks() {
        let offset = |img: GrayImage, cfg: DetectorConfig| {
            let mut det = Detector::new(cfg);
            box2_mean(&img, &mut det.speck_image);
            det.speck_offset()
        };
        let cfg = DetectorConfig::default();
        // σ 1: 5 × ~0.6 (the means' own rounding adds to their 0.5) → 3 or 4
        // grey levels; σ 3: 5 × 1.5 → 8, above the first threshold's 6.
        assert_eq!(offset(noisy_sky(0.0), cfg.clone()), Some(3));
        assert!(matches!(offset(noisy_sky(1.0), cfg.clone()), Some(3 | 4)));
        assert_eq!(offset(noisy_sky(3.0), cfg.clone()), None);
        assert_eq!(offset(noisy_sky(0.0), DetectorConfig { speck_offset: 0, ..cfg }), None);
    }
}
