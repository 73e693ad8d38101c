//! The relative direction angle α of thesis chapter 4 (eq 4.2–4.9).
//!
//! Coordinates are the thesis's: X along the (levelled) optical axis, Y
//! horizontal in the image plane, Z vertical; the image plane is X = 0 and
//! the camera centre c = (−f, 0, 0). The wing is assumed horizontal: the ray
//! through one wingtip is cut at the image plane (r = p, t = 1), the other at
//! the same height (s on the ray through q with u = p_z / q_z, eq 4.6–4.7),
//! and α is the angle between r − s and its projection p' − q onto the image's
//! horizontal (eq 4.8–4.9), folded into [−90°, 90°].
//!
//! Eq 4.6–4.8 as printed mix the coordinate order (u = p2/q2 equalises the
//! horizontal coordinate, which would put r and s at equal Y, not equal
//! height); the reading here is the one that makes the wing horizontal, and
//! it reproduces the thesis's error figures (see `tests/alpha.rs`).
//!
//! Sign: α > 0 when the wingtip that is further right in the image is also
//! further from the camera. An intruder whose course differs from the
//! camera's horizontal boresight by Δψ shows α ≡ −Δψ (mod 180°).

/// Why α cannot be computed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Unobservable {
    /// A wingtip lies (within the resolution) on the camera's horizontal
    /// plane: p = p' and the depth of the wing cannot be recovered (thesis 4.1).
    OnHorizontalPlane,
    /// The two wingtips coincide.
    NoWing,
    /// The silhouette is nearly as thick across the wingtip chord as the
    /// chord is long: the wing, foreshortened, no longer stands out from the
    /// fuselage and tail, and the chord may join a tail to a wingtip.
    WingNotDistinct,
}

/// α in radians from two wingtip points on the image plane of a levelled
/// camera, in focal-length units (`y` right, `z` down, as `(x − cx)/fx` and
/// `(v − cy)/fy` of a level camera). `min_height` is the smallest |z| of a
/// wingtip (same units, e.g. 1 px / f) below which α is reported unobservable.
pub fn relative_direction_angle(p: [f64; 2], q: [f64; 2], min_height: f64) -> Result<f64, Unobservable> {
    let [py, pz] = p;
    let [qy, qz] = q;
    if (py - qy).hypot(pz - qz) < 1e-12 {
        return Err(Unobservable::NoWing);
    }
    if pz.abs() < min_height.max(1e-12) || qz.abs() < min_height.max(1e-12) || pz.signum() != qz.signum() {
        return Err(Unobservable::OnHorizontalPlane);
    }
    let u = pz / qz; // eq 4.6, the ray through q cut at the height of p
    // r − s (eq 4.7) with f = 1: depth, horizontal, height.
    let rs = [1.0 - u, py - u * qy, 0.0];
    // p' − q (eq 4.8): the image's horizontal through q.
    let pq = [0.0, py - qy, 0.0];
    let dot = rs[1] * pq[1];
    let norms = (rs[0].hypot(rs[1])) * pq[1].abs();
    if norms < 1e-300 {
        // p and q one above the other: p' − q has no direction, the wing's does.
        return Ok((rs[0] / rs[1]).atan());
    }
    let mut alpha = (dot / norms).clamp(-1.0, 1.0).acos(); // eq 4.9, in [0, π]
    if alpha > std::f64::consts::FRAC_PI_2 {
        alpha = std::f64::consts::PI - alpha; // the 180° fold
    }
    // The sign is the depth order of the tips against their left/right order.
    let sign = if rs[0] * rs[1] >= 0.0 { 1.0 } else { -1.0 };
    Ok(sign * alpha)
}

/// Mean of the last `n` α values (the thesis averages 25 frames, 1 s) with
/// the 180° ambiguity handled: angles are averaged as doubled angles.
#[derive(Debug, Clone)]
pub struct AlphaAverage {
    n: usize,
    window: std::collections::VecDeque<f64>,
}

impl AlphaAverage {
    pub fn new(n: usize) -> Self {
        Self { n: n.max(1), window: std::collections::VecDeque::new() }
    }

    pub fn push(&mut self, alpha_rad: f64) -> f64 {
        if self.window.len() == self.n {
            self.window.pop_front();
        }
        self.window.push_back(alpha_rad);
        let (s, c) = self.window.iter().fold((0.0, 0.0), |(s, c), a| (s + (2.0 * a).sin(), c + (2.0 * a).cos()));
        0.5 * s.atan2(c)
    }

    pub fn len(&self) -> usize {
        self.window.len()
    }

    pub fn is_empty(&self) -> bool {
        self.window.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Tips of an 11 m horizontal wing at depth `x`, rotated by α, projected (f = 1).
    fn tips(x: f64, y: f64, z: f64, alpha: f64) -> ([f64; 2], [f64; 2]) {
        let (s, c) = alpha.sin_cos();
        let a = (x + 5.5 * s, y + 5.5 * c, z);
        let b = (x - 5.5 * s, y - 5.5 * c, z);
        ([a.1 / a.0, a.2 / a.0], [b.1 / b.0, b.2 / b.0])
    }

    #[test]
    fn exact_points_give_alpha_back() {
        for deg in -89..=89 {
            let a = f64::from(deg).to_radians();
            let (p, q) = tips(2000.0, 2000.0 * 7f64.to_radians().tan(), 2000.0 * 7f64.to_radians().tan(), a);
            let est = relative_direction_angle(p, q, 1e-9).unwrap_or(f64::NAN);
            assert!((est - a).abs().to_degrees() < 1e-9, "{deg}: {}", est.to_degrees());
            // Either tip first: the same line.
            let est2 = relative_direction_angle(q, p, 1e-9).unwrap_or(f64::NAN);
            assert!((est2 - a).abs().to_degrees() < 1e-9, "{deg} swapped: {}", est2.to_degrees());
        }
    }

    #[test]
    fn on_the_horizontal_plane_is_unobservable() {
        let (p, q) = tips(1000.0, 300.0, 0.0, 0.3);
        assert_eq!(relative_direction_angle(p, q, 1e-4), Err(Unobservable::OnHorizontalPlane));
        assert_eq!(relative_direction_angle(p, p, 1e-4), Err(Unobservable::NoWing));
    }

    #[test]
    fn averaging_handles_the_fold() {
        let mut avg = AlphaAverage::new(4);
        avg.push(89f64.to_radians());
        let m = avg.push(-89f64.to_radians());
        assert!((m.abs().to_degrees() - 90.0).abs() < 1e-9);
        let mut avg = AlphaAverage::new(2);
        avg.push(0.1);
        avg.push(0.2);
        let m = avg.push(0.3);
        assert!((m - 0.25).abs() < 1e-9);
    }
}
