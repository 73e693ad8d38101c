//! WGS-84 geodesy and the local NED frame of thesis 3.1.

use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

const A_M: f64 = 6_378_137.0;
const F: f64 = 1.0 / 298.257_223_563;
const E2: f64 = F * (2.0 - F);

/// Mean earth radius for the horizon (a sphere: the horizon dips below the
/// horizontal by `acos(R / (R + h))`, 1.0° at 1000 m).
pub const EARTH_RADIUS_M: f64 = 6_371_000.0;

/// Depression of the horizon below the horizontal at height `h_m`, rad.
pub fn horizon_dip_rad(h_m: f64) -> f64 {
    (EARTH_RADIUS_M / (EARTH_RADIUS_M + h_m.max(0.01))).clamp(-1.0, 1.0).acos()
}

/// A geodetic position on the WGS-84 ellipsoid.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Geodetic {
    pub lat_rad: f64,
    pub lon_rad: f64,
    /// Height above the ellipsoid, m.
    pub alt_m: f64,
}

impl Geodetic {
    pub fn from_degrees(lat_deg: f64, lon_deg: f64, alt_m: f64) -> Self {
        Self { lat_rad: lat_deg.to_radians(), lon_rad: lon_deg.to_radians(), alt_m }
    }

    pub fn to_ecef(self) -> Vector3<f64> {
        let (sl, cl) = self.lat_rad.sin_cos();
        let (so, co) = self.lon_rad.sin_cos();
        let n = A_M / (1.0 - E2 * sl * sl).sqrt();
        Vector3::new((n + self.alt_m) * cl * co, (n + self.alt_m) * cl * so, (n * (1.0 - E2) + self.alt_m) * sl)
    }

    /// Inverse of [`Geodetic::to_ecef`] (fixed-point iteration on latitude, sub-millimetre).
    pub fn from_ecef(ecef: Vector3<f64>) -> Self {
        let p = ecef.x.hypot(ecef.y);
        let lon_rad = ecef.y.atan2(ecef.x);
        let mut lat_rad = ecef.z.atan2(p * (1.0 - E2));
        let mut alt_m = 0.0;
        for _ in 0..8 {
            let sl = lat_rad.sin();
            let n = A_M / (1.0 - E2 * sl * sl).sqrt();
            alt_m = if lat_rad.cos().abs() > 1e-9 { p / lat_rad.cos() - n } else { ecef.z.abs() - n * (1.0 - E2) };
            lat_rad = ecef.z.atan2(p * (1.0 - E2 * n / (n + alt_m)));
        }
        Self { lat_rad, lon_rad, alt_m }
    }

    /// Rotation taking ECEF vectors into this point's NED axes.
    pub fn ned_from_ecef(self) -> Matrix3<f64> {
        let (sl, cl) = self.lat_rad.sin_cos();
        let (so, co) = self.lon_rad.sin_cos();
        Matrix3::new(-sl * co, -sl * so, cl, -so, co, 0.0, -cl * co, -cl * so, -sl)
    }
}

/// The local NED tangent frame at a fixed origin: the thesis's inertial earth frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LocalFrame {
    pub origin: Geodetic,
    origin_ecef: Vector3<f64>,
    ned_from_ecef: Matrix3<f64>,
}

impl LocalFrame {
    pub fn new(origin: Geodetic) -> Self {
        Self { origin, origin_ecef: origin.to_ecef(), ned_from_ecef: origin.ned_from_ecef() }
    }

    pub fn to_ned(&self, p: Geodetic) -> Vector3<f64> {
        self.ned_from_ecef * (p.to_ecef() - self.origin_ecef)
    }

    pub fn to_geodetic(&self, ned_m: Vector3<f64>) -> Geodetic {
        Geodetic::from_ecef(self.origin_ecef + self.ned_from_ecef.transpose() * ned_m)
    }

    /// Rotation from the NED axes at `p` to this frame's NED axes (identity at the
    /// origin; 0.01° per km of separation).
    pub fn origin_ned_from_local_ned(&self, p: Geodetic) -> Matrix3<f64> {
        self.ned_from_ecef * p.ned_from_ecef().transpose()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ecef_round_trip_is_sub_millimetre() {
        for (lat, lon, alt) in [(47.5, 19.0, 1000.0), (-33.9, 151.2, 10.0), (89.9, -120.0, 5000.0), (0.0, 0.0, 0.0)] {
            let g = Geodetic::from_degrees(lat, lon, alt);
            let back = Geodetic::from_ecef(g.to_ecef());
            assert!((back.lat_rad - g.lat_rad).abs() < 1e-11);
            assert!((back.lon_rad - g.lon_rad).abs() < 1e-11);
            assert!((back.alt_m - g.alt_m).abs() < 1e-3, "{alt} -> {}", back.alt_m);
        }
    }

    #[test]
    fn ned_axes_point_north_east_down() {
        let frame = LocalFrame::new(Geodetic::from_degrees(47.5, 19.0, 0.0));
        let north = frame.to_ned(Geodetic::from_degrees(47.5 + 0.001, 19.0, 0.0));
        let east = frame.to_ned(Geodetic::from_degrees(47.5, 19.0 + 0.001, 0.0));
        let up = frame.to_ned(Geodetic::from_degrees(47.5, 19.0, 100.0));
        assert!(north.x > 111.0 && north.x < 111.3 && north.y.abs() < 1e-6);
        assert!(east.y > 75.0 && east.y < 75.5 && east.x.abs() < 1e-3);
        assert!((up.z + 100.0).abs() < 1e-6);
        let p = Vector3::new(1234.0, -567.0, -890.0);
        assert!((frame.to_ned(frame.to_geodetic(p)) - p).norm() < 1e-6);
    }
}
