//! Multi-target tracking in the image (thesis 3.6.3, Fig 3.18): prediction,
//! distance, gating, association, correction and track management, with a
//! second-order (constant-velocity) Kalman filter on the centroid and the two
//! sides of the bounding box.

use crate::segment::Detection;
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrackerConfig {
    /// Largest distance between a prediction and its measurement, px (thesis: 30).
    pub gate_px: f64,
    /// Consecutive assigned frames before a track is confirmed (thesis: 8).
    pub fade_in_frames: u32,
    /// Consecutive frames without a measurement before a track is deleted (thesis: 20).
    pub fade_out_frames: u32,
    /// Tracks kept at most (thesis: 16).
    pub max_tracks: usize,
    /// White-acceleration noise of the image motion, px/s².
    pub accel_noise_pxps2: f64,
    /// Measurement noise of centroid and box sides, px.
    pub measurement_noise_px: f64,
    /// A new track starts only from a compact detection (silhouette box side
    /// ≤ this, px; the silhouette carries the pre-filter's one-pixel spread)
    /// with hard edges (`Detection::sharpness` ≥ `birth_min_sharpness`): an
    /// intruder enters as a distant speck, while cloud structure is large and
    /// soft. An aircraft first seen already larger than this (coming out of
    /// a cloud at short range) is not tracked: a known limitation. Nor is a
    /// silhouette cut by the image border (a cloud clipped there looks like a
    /// speck). All of it holds for every frame of the fade-in.
    pub birth_max_size_px: f64,
    pub birth_min_sharpness: f64,
    /// And with a dark or bright core: peak contrast ≥ this, grey levels (an
    /// aircraft's fuselage and engine stand out well above the first
    /// threshold; thin cloud filaments barely clear it).
    pub birth_min_peak_contrast: f64,
    /// Or, for a speck whose box side is at most `birth_speck_max_px`, a
    /// peak contrast ≥ `birth_min_speck_peak_contrast` and ≥
    /// `birth_min_speck_snr` × its noise σ: a distant aircraft straddling
    /// two pixels peaks at half its contrast in each (small cloud texture is
    /// smooth and peaks lower still; on a noisy sensor noise makes such
    /// specks). Off by default (`birth_speck_max_px` 0): under medium cloud
    /// enough small cloud pieces pass it.
    pub birth_speck_max_px: f64,
    pub birth_min_speck_peak_contrast: f64,
    pub birth_min_speck_snr: f64,
}

impl Default for TrackerConfig {
    fn default() -> Self {
        Self {
            gate_px: 30.0,
            fade_in_frames: 8,
            fade_out_frames: 20,
            max_tracks: 16,
            accel_noise_pxps2: 40.0,
            measurement_noise_px: 0.7,
            birth_max_size_px: 12.0,
            birth_min_sharpness: 0.6,
            birth_min_peak_contrast: 10.0,
            // Off: it confirms the C172 at 2.5 km in medium and high cloud
            // with the Orca rig, but confirmed 186 cloud specks in ten
            // intruder-free minutes under medium cloud.
            birth_speck_max_px: 0.0,
            birth_min_speck_peak_contrast: 5.0,
            birth_min_speck_snr: 8.0,
        }
    }
}

/// One coordinate's constant-velocity Kalman filter.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Axis {
    x: [f64; 2],
    p: [[f64; 2]; 2],
}

impl Axis {
    fn new(pos: f64, r: f64) -> Self {
        // Unknown rate at first: 20 px/frame-ish spread.
        Self { x: [pos, 0.0], p: [[r * r, 0.0], [0.0, 400.0]] }
    }

    fn predict(&mut self, dt: f64, q: f64) {
        let [x, v] = self.x;
        self.x = [x + v * dt, v];
        let p = self.p;
        let p00 = p[0][0] + dt * (p[1][0] + p[0][1]) + dt * dt * p[1][1];
        let p01 = p[0][1] + dt * p[1][1];
        let p11 = p[1][1];
        // Discrete white-acceleration noise.
        let (q00, q01, q11) = (q * dt.powi(4) / 4.0, q * dt.powi(3) / 2.0, q * dt * dt);
        self.p = [[p00 + q00, p01 + q01], [p01 + q01, p11 + q11]];
    }

    fn correct(&mut self, z: f64, r: f64) {
        let s = self.p[0][0] + r * r;
        let k = [self.p[0][0] / s, self.p[1][0] / s];
        let y = z - self.x[0];
        self.x = [self.x[0] + k[0] * y, self.x[1] + k[1] * y];
        let p = self.p;
        self.p =
            [[(1.0 - k[0]) * p[0][0], (1.0 - k[0]) * p[0][1]], [p[1][0] - k[1] * p[0][0], p[1][1] - k[1] * p[0][1]]];
    }
}

/// A track and its filter.
#[derive(Debug, Clone, PartialEq)]
pub struct Track {
    pub id: u32,
    /// Centroid x, y and bounding-box width, height.
    axes: [Axis; 4],
    /// Consecutive frames with a measurement.
    pub hits: u32,
    /// Consecutive frames without one.
    pub misses: u32,
    pub confirmed: bool,
    /// Frames since it started.
    pub age: u32,
    /// The detection assigned this frame, if any.
    pub detection: Option<Detection>,
}

impl Track {
    pub fn position_px(&self) -> [f64; 2] {
        [self.axes[0].x[0], self.axes[1].x[0]]
    }

    pub fn velocity_pxps(&self) -> [f64; 2] {
        [self.axes[0].x[1], self.axes[1].x[1]]
    }

    pub fn size_px(&self) -> [f64; 2] {
        [self.axes[2].x[0], self.axes[3].x[0]]
    }

    /// Moves the state by an image-space correction (ego-motion compensation).
    pub fn shift(&mut self, to: [f64; 2]) {
        self.axes[0].x[0] = to[0];
        self.axes[1].x[0] = to[1];
    }
}

fn box_size(d: &Detection) -> [f64; 2] {
    [f64::from(d.bbox_px[2] - d.bbox_px[0] + 1), f64::from(d.bbox_px[3] - d.bbox_px[1] + 1)]
}

#[derive(Debug, Clone, Default)]
pub struct Tracker {
    pub config: TrackerConfig,
    tracks: Vec<Track>,
    next_id: u32,
}

impl Tracker {
    pub fn new(config: TrackerConfig) -> Self {
        Self { config, tracks: Vec::new(), next_id: 1 }
    }

    pub fn tracks(&self) -> &[Track] {
        &self.tracks
    }

    /// Ego-motion compensation: each track's position moved by `f` (the image
    /// motion the own rotation since the last frame causes), before `step`.
    pub fn compensate(&mut self, f: impl Fn([f64; 2]) -> Option<[f64; 2]>) {
        for t in &mut self.tracks {
            if let Some(p) = f(t.position_px()) {
                t.shift(p);
            }
        }
    }

    /// Where each track is expected in the next frame, `dt_s` ahead (for foveal windows).
    pub fn predicted(&self, dt_s: f64) -> Vec<([f64; 2], [f64; 2])> {
        self.tracks
            .iter()
            .map(|t| {
                let [x, y] = t.position_px();
                let [vx, vy] = t.velocity_pxps();
                ([x + vx * dt_s, y + vy * dt_s], t.size_px())
            })
            .collect()
    }

    /// One frame: predict, gate, associate (global nearest neighbour), correct, manage.
    pub fn step(&mut self, dt_s: f64, detections: &[Detection]) {
        let cfg = &self.config;
        let q = cfg.accel_noise_pxps2 * cfg.accel_noise_pxps2;
        let r = cfg.measurement_noise_px;
        for t in &mut self.tracks {
            for a in &mut t.axes {
                a.predict(dt_s, q);
            }
            t.detection = None;
            t.age += 1;
        }
        let mut pairs: Vec<(f64, usize, usize)> = Vec::new();
        for (i, t) in self.tracks.iter().enumerate() {
            let p = t.position_px();
            for (j, d) in detections.iter().enumerate() {
                let dist = (p[0] - d.centroid_px[0]).hypot(p[1] - d.centroid_px[1]);
                if dist <= cfg.gate_px {
                    pairs.push((dist, i, j));
                }
            }
        }
        pairs.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
        let compact = |d: &Detection| {
            let [w, h] = box_size(d);
            w.max(h) <= cfg.birth_max_size_px
                && !d.at_image_border
                && d.sharpness >= cfg.birth_min_sharpness
                && (d.peak_contrast >= cfg.birth_min_peak_contrast
                    || (w.max(h) <= cfg.birth_speck_max_px
                        && d.peak_contrast >= cfg.birth_min_speck_peak_contrast
                        && d.peak_contrast >= cfg.birth_min_speck_snr * d.noise_sigma))
        };
        let mut track_used = vec![false; self.tracks.len()];
        let mut det_used = vec![false; detections.len()];
        for (_, i, j) in pairs {
            if track_used[i] || det_used[j] {
                continue;
            }
            track_used[i] = true;
            det_used[j] = true;
            let d = &detections[j];
            let t = &mut self.tracks[i];
            let [w, h] = box_size(d);
            for (a, z) in t.axes.iter_mut().zip([d.centroid_px[0], d.centroid_px[1], w, h]) {
                a.correct(z, r);
            }
            t.misses = 0;
            t.detection = Some(d.clone());
            // Fade-in counts consecutive compact, hard-edged detections: a
            // cloud fragment may look like a speck now and then, not eight
            // frames running (and a cloud edge grows past the size).
            if t.confirmed || compact(d) {
                t.hits += 1;
            } else {
                t.hits = 0;
            }
            if t.hits >= cfg.fade_in_frames {
                t.confirmed = true;
            }
        }
        for (t, used) in self.tracks.iter_mut().zip(&track_used) {
            if !used {
                t.misses += 1;
                // Fade-in needs consecutive frames.
                if !t.confirmed {
                    t.hits = 0;
                }
            }
        }
        let fade_out = cfg.fade_out_frames;
        self.tracks.retain(|t| t.misses < fade_out && (t.confirmed || t.misses < fade_out.clamp(1, 3)));
        for (j, d) in detections.iter().enumerate() {
            let [w, h] = box_size(d);
            if det_used[j] || !compact(d) || self.tracks.len() >= cfg.max_tracks {
                continue;
            }
            let axes =
                [Axis::new(d.centroid_px[0], r), Axis::new(d.centroid_px[1], r), Axis::new(w, r), Axis::new(h, r)];
            self.tracks.push(Track {
                id: self.next_id,
                axes,
                hits: 1,
                misses: 0,
                confirmed: cfg.fade_in_frames <= 1,
                age: 0,
                detection: Some(d.clone()),
            });
            self.next_id += 1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::filter::Polarity;
    use crate::image::Rect;

    fn det(x: f64, y: f64) -> Detection {
        Detection {
            centroid_px: [x, y],
            binary_centroid_px: [x, y],
            bbox_px: [x as u32 - 2, y as u32 - 1, x as u32 + 2, y as u32 + 1],
            pixels: 9,
            wingtips_px: [[x - 2.5, y], [x + 2.5, y]],
            span_px: 5.0,
            contrast: 20.0,
            peak_contrast: 30.0,
            noise_sigma: 1.0,
            sharpness: 1.0,
            clutter_sigma: 1.0,
            score: 1.0,
            thickness_px: 2.0,
            polarity: Polarity::Dark,
            roi: Rect::default(),
            at_image_border: false,
        }
    }

    #[test]
    fn confirms_after_fade_in_and_deletes_after_fade_out() {
        let mut tr = Tracker::new(TrackerConfig::default());
        for k in 0..7 {
            tr.step(0.1, &[det(100.0 + f64::from(k), 50.0)]);
            assert!(!tr.tracks()[0].confirmed, "frame {k}");
        }
        tr.step(0.1, &[det(107.0, 50.0)]);
        assert!(tr.tracks()[0].confirmed);
        let v = tr.tracks()[0].velocity_pxps();
        assert!((v[0] - 10.0).abs() < 3.0, "{v:?}");
        for _ in 0..19 {
            tr.step(0.1, &[]);
        }
        assert_eq!(tr.tracks().len(), 1, "coasts through 19 missed frames");
        tr.step(0.1, &[]);
        assert!(tr.tracks().is_empty());
    }

    #[test]
    fn gating_and_a_cap_of_sixteen_tracks() {
        let mut tr = Tracker::new(TrackerConfig::default());
        tr.step(0.1, &[det(100.0, 100.0)]);
        // 40 px away: outside the 30 px gate, a second track.
        tr.step(0.1, &[det(140.0, 100.0)]);
        assert_eq!(tr.tracks().len(), 2);
        let many: Vec<Detection> = (0..30).map(|k| det(10.0 + 60.0 * f64::from(k), 400.0)).collect();
        tr.step(0.1, &many);
        assert_eq!(tr.tracks().len(), 16);
    }

    #[test]
    fn a_faint_speck_is_born_at_half_the_peak_contrast_a_larger_object_needs() {
        let speck = |peak: f64, side: u32| {
            let mut d = det(200.0, 100.0);
            d.bbox_px = [200, 100, 199 + side, 99 + side];
            d.peak_contrast = peak;
            // A clean sensor: the detector's floor.
            d.noise_sigma = 0.6;
            d
        };
        let confirms = |d: &Detection| {
            let mut tr = Tracker::new(TrackerConfig { birth_speck_max_px: 3.0, ..TrackerConfig::default() });
            for _ in 0..8 {
                tr.step(0.1, std::slice::from_ref(d));
            }
            tr.tracks().iter().any(|t| t.confirmed)
        };
        // Straddling two pixels, a distant aircraft peaks at 5–9 grey levels.
        assert!(confirms(&speck(6.0, 2)));
        assert!(!confirms(&speck(4.0, 2)), "smooth cloud texture peaks lower");
        // A larger object still needs the full peak contrast.
        assert!(!confirms(&speck(6.0, 5)));
        assert!(confirms(&speck(10.0, 5)));
        // On a noisier sensor the speck needs 8 σ.
        let mut noisy = speck(6.0, 2);
        noisy.noise_sigma = 1.2;
        assert!(!confirms(&noisy));
        noisy.peak_contrast = 10.0;
        assert!(confirms(&noisy));
    }

    #[test]
    fn a_flicker_never_confirms() {
        let mut tr = Tracker::new(TrackerConfig::default());
        for k in 0..40 {
            let d = if k % 4 == 3 { vec![] } else { vec![det(300.0, 200.0)] };
            tr.step(0.1, &d);
        }
        assert!(tr.tracks().iter().all(|t| !t.confirmed));
    }
}
