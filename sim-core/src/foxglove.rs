//! Foxglove's standard schemas in the telemetry: the own aircraft's pose and
//! position fix, the intruders' poses and the transform tree, at 10 Hz, so
//! that a run opens in Foxglove's 3D, Map and Plot panels without a layout
//! of ours. JSON encoding with the schemas named as Foxglove's well-known
//! ones (`foxglove.PoseInFrame`, …; the JSON schemas here carry the fields
//! we write). Not part of the fingerprint: a view of the hashed truth.
//!
//! The 3D frame `world` is east-north-up at the scenario origin (Foxglove's
//! convention, z up); the bodies are x forward, y left, z up.

use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use serde::Serialize;

pub const POSE_IN_FRAME: &str = "foxglove.PoseInFrame";
pub const POSES_IN_FRAME: &str = "foxglove.PosesInFrame";
pub const FRAME_TRANSFORM: &str = "foxglove.FrameTransform";
pub const LOCATION_FIX: &str = "foxglove.LocationFix";
pub const COMPRESSED_IMAGE: &str = "foxglove.CompressedImage";

const TIME: &str = r#"{"type":"object","properties":{"sec":{"type":"integer"},"nsec":{"type":"integer"}}}"#;
const VEC3: &str =
    r#"{"type":"object","properties":{"x":{"type":"number"},"y":{"type":"number"},"z":{"type":"number"}}}"#;
const QUAT: &str = r#"{"type":"object","properties":{"x":{"type":"number"},"y":{"type":"number"},"z":{"type":"number"},"w":{"type":"number"}}}"#;

/// The JSON schema text of a Foxglove schema name.
pub fn schema(name: &str) -> Option<String> {
    let pose = format!(r#"{{"type":"object","properties":{{"position":{VEC3},"orientation":{QUAT}}}}}"#);
    let props = match name {
        POSE_IN_FRAME => format!(r#""timestamp":{TIME},"frame_id":{{"type":"string"}},"pose":{pose}"#),
        POSES_IN_FRAME => {
            format!(r#""timestamp":{TIME},"frame_id":{{"type":"string"}},"poses":{{"type":"array","items":{pose}}}"#)
        }
        FRAME_TRANSFORM => format!(
            r#""timestamp":{TIME},"parent_frame_id":{{"type":"string"}},"child_frame_id":{{"type":"string"}},"translation":{VEC3},"rotation":{QUAT}"#
        ),
        LOCATION_FIX => format!(
            r#""timestamp":{TIME},"frame_id":{{"type":"string"}},"latitude":{{"type":"number"}},"longitude":{{"type":"number"}},"altitude":{{"type":"number"}},"position_covariance":{{"type":"array","items":{{"type":"number"}}}},"position_covariance_type":{{"type":"integer"}}"#
        ),
        COMPRESSED_IMAGE => format!(
            r#""timestamp":{TIME},"frame_id":{{"type":"string"}},"format":{{"type":"string"}},"data":{{"type":"string","contentEncoding":"base64"}}"#
        ),
        _ => return None,
    };
    Some(format!(r#"{{"title":"{name}","type":"object","properties":{{{props}}}}}"#))
}

#[derive(Debug, Clone, Copy, Serialize, PartialEq)]
pub struct Time {
    pub sec: u64,
    pub nsec: u32,
}

impl Time {
    pub fn from_nanos(ns: u64) -> Self {
        Self { sec: ns / 1_000_000_000, nsec: (ns % 1_000_000_000) as u32 }
    }
}

#[derive(Debug, Clone, Copy, Serialize, PartialEq)]
pub struct Vec3 {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

#[derive(Debug, Clone, Copy, Serialize, PartialEq)]
pub struct Quat {
    pub x: f64,
    pub y: f64,
    pub z: f64,
    pub w: f64,
}

#[derive(Debug, Clone, Copy, Serialize, PartialEq)]
pub struct Pose {
    pub position: Vec3,
    pub orientation: Quat,
}

#[derive(Debug, Serialize)]
pub struct PoseInFrame<'a> {
    pub timestamp: Time,
    pub frame_id: &'a str,
    pub pose: Pose,
}

#[derive(Debug, Serialize)]
pub struct PosesInFrame<'a> {
    pub timestamp: Time,
    pub frame_id: &'a str,
    pub poses: Vec<Pose>,
}

#[derive(Debug, Serialize)]
pub struct FrameTransform<'a> {
    pub timestamp: Time,
    pub parent_frame_id: &'a str,
    pub child_frame_id: &'a str,
    pub translation: Vec3,
    pub rotation: Quat,
}

#[derive(Debug, Serialize)]
pub struct LocationFix<'a> {
    pub timestamp: Time,
    pub frame_id: &'a str,
    pub latitude: f64,
    pub longitude: f64,
    pub altitude: f64,
    pub position_covariance: [f64; 9],
    /// 0: unknown.
    pub position_covariance_type: u8,
}

/// ENU ← NED.
fn enu_from_ned() -> Matrix3<f64> {
    Matrix3::new(0.0, 1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, -1.0)
}

/// A NED position and a body attitude (roll, pitch, yaw; body x forward, y
/// right, z down) as a pose in `world` (ENU; body x forward, y left, z up).
pub fn pose_enu(pos_ned_m: [f64; 3], euler_rad: [f64; 3]) -> Pose {
    let p = enu_from_ned() * Vector3::from(pos_ned_m);
    let ned_from_frd = UnitQuaternion::from_euler_angles(euler_rad[0], euler_rad[1], euler_rad[2]).to_rotation_matrix();
    let frd_from_flu = Matrix3::from_diagonal(&Vector3::new(1.0, -1.0, -1.0));
    let r = enu_from_ned() * ned_from_frd.matrix() * frd_from_flu;
    let q = UnitQuaternion::from_matrix(&r);
    Pose { position: Vec3 { x: p.x, y: p.y, z: p.z }, orientation: Quat { x: q.i, y: q.j, z: q.k, w: q.w } }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_level_aircraft_heading_north_looks_along_enu_y() {
        let p = pose_enu([100.0, 20.0, -50.0], [0.0, 0.0, 0.0]);
        assert_eq!((p.position.x, p.position.y, p.position.z), (20.0, 100.0, 50.0));
        let q = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
            p.orientation.w,
            p.orientation.x,
            p.orientation.y,
            p.orientation.z,
        ));
        let fwd = q * Vector3::x();
        let up = q * Vector3::z();
        assert!((fwd - Vector3::y()).norm() < 1e-12, "{fwd}");
        assert!((up - Vector3::z()).norm() < 1e-12, "{up}");
        // Heading east, banked right 30°: the left wing (body +y) points up-north.
        let p = pose_enu([0.0; 3], [30f64.to_radians(), 0.0, 90f64.to_radians()]);
        let o = p.orientation;
        let q = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(o.w, o.x, o.y, o.z));
        assert!((q * Vector3::x() - Vector3::x()).norm() < 1e-12);
        let left = q * Vector3::y();
        assert!(left.z > 0.49 && left.y > 0.86, "{left}");
    }

    #[test]
    fn schemas_are_json_and_name_themselves() {
        for n in [POSE_IN_FRAME, POSES_IN_FRAME, FRAME_TRANSFORM, LOCATION_FIX, COMPRESSED_IMAGE] {
            let v: serde_json::Value = serde_json::from_str(&schema(n).unwrap()).unwrap();
            assert_eq!(v["title"], n);
        }
        assert!(schema("foxglove.Nope").is_none());
    }
}
