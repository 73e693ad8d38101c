//! Per-frame ground truth, analytic in f64: what a perfect vision pipeline
//! would report. Saved with every frame for tests and benchmarks; never fed
//! to the pipeline in a run.

use crate::camera::{Camera, CameraPose, Intrinsics};
use crate::mesh::Mesh;
use crate::scene::EARTH_RADIUS_M;
use nalgebra::{Matrix3, UnitQuaternion, Vector2, Vector3};
use serde::Serialize;

/// The renderer's near plane, m: an intruder mesh crossing it has no box.
pub const NEAR_M: f64 = 0.25;

/// An intruder as the renderer places it.
#[derive(Debug, Clone, PartialEq)]
pub struct IntruderPose {
    pub name: String,
    pub position_ned_m: Vector3<f64>,
    /// Roll, pitch, yaw, rad (body → NED, ZYX).
    pub euler_rad: [f64; 3],
    pub wingspan_m: f64,
}

impl IntruderPose {
    pub fn ned_from_body(&self) -> Matrix3<f64> {
        let [r, p, y] = self.euler_rad;
        UnitQuaternion::from_euler_angles(r, p, y).to_rotation_matrix().into_inner()
    }
}

#[derive(Debug, Clone, Serialize)]
pub struct PoseTruth {
    pub position_ned_m: [f64; 3],
    /// Row-major `R` of `x_cam = R (x_ned − position)`.
    pub cam_from_ned: [[f64; 3]; 3],
}

#[derive(Debug, Clone, Serialize)]
pub struct HorizonTruth {
    /// Depression of the horizon below the horizontal, rad.
    pub dip_rad: f64,
    /// Image points (u, v) on the horizon, left to right, where it crosses the image.
    pub points_px: Vec<[f64; 2]>,
    /// Angle of the chord through the outermost points, rad (0: level, + clockwise).
    pub angle_rad: Option<f64>,
}

#[derive(Debug, Clone, Serialize)]
pub struct IntruderFrameTruth {
    pub name: String,
    pub range_m: f64,
    pub position_cam_m: [f64; 3],
    /// Projection of the intruder's reference point.
    pub centroid_px: Option<[f64; 2]>,
    /// Left and right wingtip (middle of each tip chord).
    pub wingtips_px: [Option<[f64; 2]>; 2],
    /// Projected bounding box of the mesh (u_min, v_min, u_max, v_max), unclipped.
    pub bbox_px: Option<[f64; 4]>,
    /// Eq 3.8: φ = 2 atan(b / 2‖x_cam‖).
    pub subtended_angle_rad: f64,
    /// The mesh's silhouette area on the image, px² (from the view direction
    /// and range; no occlusion by the image border).
    pub silhouette_area_px: f64,
    /// In front of the camera and overlapping the image.
    pub in_view: bool,
    /// The line of sight hits the ground first.
    pub occluded_by_ground: bool,
    /// Fraction of the intruder's light passing the cloud layer in front of it.
    pub cloud_transmittance: f64,
    /// Haze: fraction of the intruder's contrast lost to the atmosphere.
    pub haze: f64,
    /// In view, not behind the ground, not fully behind cloud.
    pub visible: bool,
    /// Samples per pixel and axis its tile was drawn with (0: not drawn).
    pub supersample: u32,
}

#[derive(Debug, Clone, Serialize)]
pub struct FrameTruth {
    pub camera: String,
    pub t_s: f64,
    pub width: u32,
    pub height: u32,
    pub intrinsics: Intrinsics,
    pub pose: PoseTruth,
    /// Camera height above the ground, m.
    pub height_agl_m: f64,
    pub horizon: HorizonTruth,
    pub intruders: Vec<IntruderFrameTruth>,
}

impl FrameTruth {
    /// One camera's truth at `t_s`: its pose, height, horizon and the intruders' truths.
    pub fn new(
        camera: &Camera,
        pose: &CameraPose,
        t_s: f64,
        height_agl_m: f64,
        intruders: Vec<IntruderFrameTruth>,
    ) -> Self {
        Self {
            camera: camera.name.clone(),
            t_s,
            width: camera.width,
            height: camera.height,
            intrinsics: camera.intrinsics,
            pose: PoseTruth {
                position_ned_m: pose.position_ned_m.into(),
                cam_from_ned: [0, 1, 2].map(|r| [0, 1, 2].map(|c| pose.cam_from_ned[(r, c)])),
            },
            height_agl_m,
            horizon: horizon(camera, pose, height_agl_m),
            intruders,
        }
    }
}

/// Distance along a unit NED ray to a sphere of radius R below a point `h`
/// above it (the numerically stable root), if the ray hits it.
pub fn ground_hit_m(d_ned: &Vector3<f64>, h_m: f64) -> Option<f64> {
    let sin_e = -d_ned.z;
    let r = EARTH_RADIUS_M;
    let b = (r + h_m) * sin_e;
    let c = h_m * (2.0 * r + h_m);
    let disc = b * b - c;
    (sin_e < 0.0 && disc > 0.0).then(|| c / (-b + disc.sqrt()))
}

pub use saa_types::geodesy::horizon_dip_rad;

pub fn horizon(camera: &Camera, pose: &CameraPose, h_m: f64) -> HorizonTruth {
    let dip = horizon_dip_rad(h_m);
    let ned_from_cam = pose.cam_from_ned.transpose();
    let f = |u: f64, v: f64| -(ned_from_cam * camera.ray_cam(u, v)).z + dip.sin();
    let (top, bottom) = (-0.5, f64::from(camera.height) - 0.5);
    let mut points = Vec::new();
    let n = 32;
    for k in 0..=n {
        let u = -0.5 + f64::from(camera.width) * f64::from(k) / f64::from(n);
        let (mut a, mut b) = (top, bottom);
        let (fa, fb) = (f(u, a), f(u, b));
        if fa.signum() == fb.signum() {
            continue;
        }
        for _ in 0..60 {
            let m = 0.5 * (a + b);
            if f(u, m).signum() == fa.signum() {
                a = m;
            } else {
                b = m;
            }
        }
        points.push([u, 0.5 * (a + b)]);
    }
    let angle = match (points.first(), points.last()) {
        (Some(p), Some(q)) if points.len() >= 2 => Some((q[1] - p[1]).atan2(q[0] - p[0])),
        _ => None,
    };
    HorizonTruth { dip_rad: dip, points_px: points, angle_rad: angle }
}

/// What the renderer needs besides the truth: the camera-frame transform and
/// the projected bounds.
#[derive(Debug, Clone)]
pub struct Placement {
    pub cam_from_body: Matrix3<f64>,
    pub position_cam_m: Vector3<f64>,
    /// Any mesh point at or behind `near_m`.
    pub crosses_near: bool,
    pub bbox_px: Option<[f64; 4]>,
}

pub fn place(camera: &Camera, pose: &CameraPose, intr: &IntruderPose, mesh: &Mesh, near_m: f64) -> Placement {
    let cam_from_body = pose.cam_from_ned * intr.ned_from_body();
    let position_cam_m = pose.to_cam(&intr.position_ned_m);
    let mut crosses_near = false;
    let mut bb = [f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY];
    for p in &mesh.hull_points {
        let q = cam_from_body * p + position_cam_m;
        if q.z <= near_m {
            crosses_near = true;
            continue;
        }
        if let Some(px) = camera.project(&q) {
            bb = [bb[0].min(px.x), bb[1].min(px.y), bb[2].max(px.x), bb[3].max(px.y)];
        }
    }
    let bbox_px = (!crosses_near && bb[0].is_finite()).then_some(bb);
    Placement { cam_from_body, position_cam_m, crosses_near, bbox_px }
}

/// The truth for one intruder; `cloud_transmittance` comes from the scene.
#[allow(clippy::too_many_arguments)] // each is one independent input of the truth
pub fn intruder_truth(
    camera: &Camera,
    pose: &CameraPose,
    intr: &IntruderPose,
    mesh: &Mesh,
    placement: &Placement,
    h_agl_m: f64,
    cloud_transmittance: f64,
    extinction_per_m: f64,
) -> IntruderFrameTruth {
    let p_cam = placement.position_cam_m;
    let range = p_cam.norm();
    let to_px = |p: Option<Vector2<f64>>| p.map(|p| [p.x, p.y]);
    let wingtips =
        mesh.wingtips_body_m.map(|t| to_px(camera.project(&(placement.cam_from_body * t + placement.position_cam_m))));
    let overlaps = placement.bbox_px.is_some_and(|b| {
        b[2] >= -0.5 && b[3] >= -0.5 && b[0] <= f64::from(camera.width) - 0.5 && b[1] <= f64::from(camera.height) - 0.5
    }) || (placement.crosses_near && p_cam.z > 0.0);
    let d_ned = (intr.position_ned_m - pose.position_ned_m) / range.max(1e-9);
    let occluded = ground_hit_m(&d_ned, h_agl_m).is_some_and(|t| t < range);
    let in_view = p_cam.z > 0.0 && overlaps;
    // Camera → intruder in the intruder's body frame.
    let view_body = placement.cam_from_body.transpose() * (p_cam / range.max(1e-9));
    let px_per_m = camera.intrinsics.fx / range.max(1e-9);
    let silhouette_area_px = mesh.silhouette_area_m2(&view_body) * px_per_m * px_per_m;
    IntruderFrameTruth {
        name: intr.name.clone(),
        range_m: range,
        position_cam_m: [p_cam.x, p_cam.y, p_cam.z],
        centroid_px: to_px(camera.project(&p_cam)),
        wingtips_px: wingtips,
        bbox_px: placement.bbox_px,
        subtended_angle_rad: 2.0 * (intr.wingspan_m / (2.0 * range)).atan(),
        silhouette_area_px,
        in_view,
        occluded_by_ground: occluded,
        cloud_transmittance,
        haze: 1.0 - (-extinction_per_m * range).exp(),
        visible: in_view && !occluded && cloud_transmittance > 0.02,
        supersample: 0,
    }
}
