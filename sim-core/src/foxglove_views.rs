//! Foxglove's views of a run, in the official `foxglove` SDK's message types
//! (protobuf, the schemas Foxglove ships), so that a run opens in Foxglove's
//! 3D, Map, Image and Plot panels without a layout of ours:
//!
//! - the transform tree (`world` → `own`, `own/level`, `intruder/<name>`),
//!   the poses and every aircraft's position fix at 10 Hz;
//! - the scene: both aircraft as models (the mesh the renderer draws, as
//!   binary STL), their trails and the well-clear volume around ours, red
//!   while it is lost;
//! - per camera frame, the detections and tracks as image annotations.
//!
//! Not part of the fingerprint: views of the hashed truth (and, for the
//! annotations, of the adapter-dependent vision results).
//!
//! The 3D frame `world` is east-north-up at the scenario origin (Foxglove's
//! convention, z up); the bodies are x forward, y left, z up.

use foxglove::bytes::Bytes;
use foxglove::messages as fg;
use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use render::Mesh;
use saa_types::SimTime;

/// Simulation time as a Foxglove timestamp.
pub fn timestamp(t: SimTime) -> fg::Timestamp {
    let ns = t.nanos();
    fg::Timestamp::new((ns / 1_000_000_000) as u32, (ns % 1_000_000_000) as u32)
}

/// ENU ← NED.
fn enu_from_ned() -> Matrix3<f64> {
    Matrix3::new(0.0, 1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, -1.0)
}

/// A NED position in `world` (ENU).
pub fn enu(pos_ned_m: [f64; 3]) -> fg::Vector3 {
    let p = enu_from_ned() * Vector3::from(pos_ned_m);
    fg::Vector3 { x: p.x, y: p.y, z: p.z }
}

/// A NED position and a body attitude (roll, pitch, yaw; body x forward, y
/// right, z down) as a pose in `world` (ENU; body x forward, y left, z up).
pub fn pose_enu(pos_ned_m: [f64; 3], euler_rad: [f64; 3]) -> fg::Pose {
    let ned_from_frd = UnitQuaternion::from_euler_angles(euler_rad[0], euler_rad[1], euler_rad[2]).to_rotation_matrix();
    let frd_from_flu = Matrix3::from_diagonal(&Vector3::new(1.0, -1.0, -1.0));
    let r = enu_from_ned() * ned_from_frd.matrix() * frd_from_flu;
    let q = UnitQuaternion::from_matrix(&r);
    fg::Pose { position: Some(enu(pos_ned_m)), orientation: Some(fg::Quaternion { x: q.i, y: q.j, z: q.k, w: q.w }) }
}

/// A transform from `world` to a child frame at a pose.
pub fn transform(t: SimTime, child: &str, pose: &fg::Pose) -> fg::FrameTransform {
    fg::FrameTransform {
        timestamp: Some(timestamp(t)),
        parent_frame_id: "world".into(),
        child_frame_id: child.into(),
        translation: pose.position,
        rotation: pose.orientation,
    }
}

/// A position fix (the Map panel), exact: no covariance.
pub fn location_fix(t: SimTime, frame_id: &str, lat_deg: f64, lon_deg: f64, alt_m: f64) -> fg::LocationFix {
    fg::LocationFix {
        timestamp: Some(timestamp(t)),
        frame_id: frame_id.into(),
        latitude: lat_deg,
        longitude: lon_deg,
        altitude: alt_m,
        position_covariance: vec![0.0; 9],
        position_covariance_type: fg::location_fix::PositionCovarianceType::Unknown as i32,
        ..Default::default()
    }
}

/// The frame an intruder's body is in.
pub fn intruder_frame(name: &str) -> String {
    format!("intruder/{name}")
}

/// The frame at our position with the world's axes (the well-clear volume is level).
pub const OWN_LEVEL_FRAME: &str = "own/level";

/// A mesh as binary STL in the body frame Foxglove draws (x forward, y left,
/// z up): the renderer's mesh is x forward, y right, z down, a half turn
/// about x away, which keeps the triangles' winding.
pub fn stl(mesh: &Mesh) -> Vec<u8> {
    let flu = |v: [f32; 3]| [v[0], -v[1], -v[2]];
    let triangles = mesh.vertices.chunks_exact(3);
    let mut out = Vec::with_capacity(84 + 50 * triangles.len());
    let mut header = [0u8; 80];
    header[..22].copy_from_slice(b"saa-hil aircraft model");
    out.extend_from_slice(&header);
    out.extend_from_slice(&(triangles.len() as u32).to_le_bytes());
    for tri in triangles {
        for v in std::iter::once(flu(tri[0].normal)).chain(tri.iter().map(|v| flu(v.position))) {
            for c in v {
                out.extend_from_slice(&c.to_le_bytes());
            }
        }
        out.extend_from_slice(&0u16.to_le_bytes());
    }
    out
}

fn color(r: f64, g: f64, b: f64, a: f64) -> fg::Color {
    fg::Color { r, g, b, a }
}

/// One aircraft in the scene.
#[derive(Debug, Clone)]
pub struct SceneAircraft {
    /// Its scene entity id and body frame.
    pub id: String,
    pub frame_id: String,
    /// The model's scale (the mesh is drawn at `mesh_span_m`; the aircraft's span over it).
    pub scale: f64,
    pub rgb: [f64; 3],
}

/// The 3D scene: models, trails and the well-clear volume, as SceneUpdates.
#[derive(Debug)]
pub struct Scene {
    aircraft: Vec<(SceneAircraft, Bytes)>,
    trails: Vec<Vec<fg::Point3>>,
    well_clear_horizontal_m: f64,
    well_clear_vertical_m: f64,
}

/// Seconds between two trail points (the scene's update period).
pub const TRAIL_EVERY_S: f64 = 1.0;
/// Seconds between two copies of the models: a viewer that joins a live run,
/// or seeks in a file, has them within this.
pub const MODELS_EVERY_S: f64 = 10.0;

impl Scene {
    /// `aircraft`: ours first, with the STL of each model.
    pub fn new(
        aircraft: Vec<(SceneAircraft, Vec<u8>)>,
        well_clear_horizontal_m: f64,
        well_clear_vertical_m: f64,
    ) -> Self {
        let trails = vec![Vec::new(); aircraft.len()];
        let aircraft = aircraft.into_iter().map(|(a, stl)| (a, Bytes::from(stl))).collect();
        Self { aircraft, trails, well_clear_horizontal_m, well_clear_vertical_m }
    }

    /// The models, locked to the aircraft's body frames (they move with the transforms).
    pub fn models(&self, t: SimTime) -> fg::SceneUpdate {
        let entities = self
            .aircraft
            .iter()
            .map(|(a, stl)| {
                let [r, g, b] = a.rgb;
                fg::SceneEntity {
                    timestamp: Some(timestamp(t)),
                    frame_id: a.frame_id.clone(),
                    id: format!("{}/model", a.id),
                    frame_locked: true,
                    models: vec![fg::ModelPrimitive {
                        pose: Some(identity_pose()),
                        scale: Some(fg::Vector3 { x: a.scale, y: a.scale, z: a.scale }),
                        color: Some(color(r, g, b, 1.0)),
                        override_color: true,
                        media_type: "model/stl".into(),
                        data: stl.clone(),
                        ..Default::default()
                    }],
                    ..Default::default()
                }
            })
            .collect();
        fg::SceneUpdate { deletions: vec![], entities }
    }

    /// Adds a trail point per aircraft (`positions_enu`: ours first) and
    /// returns the trails and the well-clear volume (red while lost).
    pub fn step(&mut self, t: SimTime, positions_enu: &[fg::Vector3], well_clear_lost: bool) -> fg::SceneUpdate {
        for (trail, p) in self.trails.iter_mut().zip(positions_enu) {
            trail.push(fg::Point3 { x: p.x, y: p.y, z: p.z });
        }
        let mut entities: Vec<fg::SceneEntity> = self
            .aircraft
            .iter()
            .zip(&self.trails)
            .map(|((a, _), trail)| {
                let [r, g, b] = a.rgb;
                fg::SceneEntity {
                    timestamp: Some(timestamp(t)),
                    frame_id: "world".into(),
                    id: format!("{}/trail", a.id),
                    lines: vec![fg::LinePrimitive {
                        r#type: fg::line_primitive::Type::LineStrip as i32,
                        pose: Some(identity_pose()),
                        thickness: 2.0,
                        scale_invariant: true,
                        points: trail.clone(),
                        color: Some(color(r, g, b, 0.8)),
                        ..Default::default()
                    }],
                    ..Default::default()
                }
            })
            .collect();
        let c = if well_clear_lost { color(1.0, 0.15, 0.1, 0.25) } else { color(0.2, 0.55, 1.0, 0.12) };
        entities.push(fg::SceneEntity {
            timestamp: Some(timestamp(t)),
            frame_id: OWN_LEVEL_FRAME.into(),
            id: "own/well-clear".into(),
            frame_locked: true,
            cylinders: vec![fg::CylinderPrimitive {
                pose: Some(identity_pose()),
                size: Some(fg::Vector3 {
                    x: 2.0 * self.well_clear_horizontal_m,
                    y: 2.0 * self.well_clear_horizontal_m,
                    z: 2.0 * self.well_clear_vertical_m,
                }),
                bottom_scale: 1.0,
                top_scale: 1.0,
                color: Some(c),
            }],
            ..Default::default()
        });
        fg::SceneUpdate { deletions: vec![], entities }
    }
}

fn identity_pose() -> fg::Pose {
    fg::Pose {
        position: Some(fg::Vector3 { x: 0.0, y: 0.0, z: 0.0 }),
        orientation: Some(fg::Quaternion { x: 0.0, y: 0.0, z: 0.0, w: 1.0 }),
    }
}

/// A pixel box as a closed outline.
fn outline(t: SimTime, b: [f64; 4], c: fg::Color, thickness: f64) -> fg::PointsAnnotation {
    let [x0, y0, x1, y1] = b;
    fg::PointsAnnotation {
        timestamp: Some(timestamp(t)),
        r#type: fg::points_annotation::Type::LineLoop as i32,
        points: [(x0, y0), (x1, y0), (x1, y1), (x0, y1)].map(|(x, y)| fg::Point2 { x, y }).to_vec(),
        outline_color: Some(c),
        thickness,
        ..Default::default()
    }
}

fn label(t: SimTime, x: f64, y: f64, text: String, c: fg::Color) -> fg::TextAnnotation {
    fg::TextAnnotation {
        timestamp: Some(timestamp(t)),
        position: Some(fg::Point2 { x, y }),
        text,
        font_size: 12.0,
        text_color: Some(c),
        background_color: Some(color(0.0, 0.0, 0.0, 0.5)),
        ..Default::default()
    }
}

/// One camera frame's vision results on its image: detections (yellow boxes),
/// tracks (green when confirmed, grey while tentative, with their id), and
/// where each visible intruder truly is (a magenta ring with its range: this
/// is the scoring view, not what the SAA computer knows). Pixel centres are
/// at integers in ours, at +0.5 in Foxglove's.
pub fn image_annotations(t: SimTime, result: &vision::FrameResult, truth: &render::FrameTruth) -> fg::ImageAnnotations {
    let shift = |v: f64| v + 0.5;
    let mut points = Vec::new();
    let mut texts = Vec::new();
    for d in &result.detections {
        let [x0, y0, x1, y1] = d.detection.bbox_px.map(f64::from);
        points.push(outline(t, [x0, y0, x1 + 1.0, y1 + 1.0], color(1.0, 0.85, 0.0, 1.0), 1.0));
    }
    for tr in &result.tracks {
        let c = if tr.confirmed { color(0.1, 0.9, 0.2, 1.0) } else { color(0.7, 0.7, 0.7, 1.0) };
        let [x, y] = tr.position_px.map(shift);
        let [w, h] = tr.size_px.map(|s| s.max(4.0) / 2.0 + 3.0);
        points.push(outline(t, [x - w, y - h, x + w, y + h], c, 2.0));
        let state = if tr.confirmed { "" } else { "?" };
        texts.push(label(t, x - w, y - h - 14.0, format!("track {}{state}", tr.id), c));
    }
    let mut circles = Vec::new();
    for i in truth.intruders.iter().filter(|i| i.visible) {
        let Some([x, y]) = i.centroid_px.map(|c| c.map(shift)) else { continue };
        let diameter = i.bbox_px.map_or(0.0, |b| (b[2] - b[0]).max(b[3] - b[1])) + 16.0;
        let magenta = color(1.0, 0.2, 0.9, 0.9);
        circles.push(fg::CircleAnnotation {
            timestamp: Some(timestamp(t)),
            position: Some(fg::Point2 { x, y }),
            diameter,
            thickness: 1.0,
            fill_color: Some(color(0.0, 0.0, 0.0, 0.0)),
            outline_color: Some(magenta),
            ..Default::default()
        });
        texts.push(label(t, x + diameter / 2.0, y + diameter / 2.0, format!("{} {:.0} m", i.name, i.range_m), magenta));
    }
    fg::ImageAnnotations { circles, points, texts, ..Default::default() }
}

/// What the run writes of these views, and when: the transforms, poses and
/// fixes every `every_fdm` FDM steps (10 Hz), the scene every
/// [`TRAIL_EVERY_S`], the models every [`MODELS_EVERY_S`].
#[derive(Debug)]
pub struct Views {
    every_fdm: u64,
    scene: Scene,
    next_scene_ns: u64,
    next_models_ns: u64,
}

/// The truth of one instant that the views show.
#[derive(Debug, Clone, Copy)]
pub struct Instant<'a> {
    pub t: SimTime,
    pub fdm_step: u64,
    pub frame: &'a saa_types::geodesy::LocalFrame,
    pub own: &'a crate::own_aircraft::OwnTruth,
    pub intruders: &'a [crate::intruder::IntruderTruth],
    /// Whether any intruder is inside the well-clear volume now.
    pub well_clear_lost: bool,
}

impl Views {
    pub fn new(every_fdm: u64, scene: Scene) -> Self {
        Self { every_fdm: every_fdm.max(1), scene, next_scene_ns: 0, next_models_ns: 0 }
    }

    pub fn write(&mut self, log: &mut crate::telemetry::Telemetry, now: &Instant<'_>) -> crate::error::Result<()> {
        let t = now.t;
        if !now.fdm_step.is_multiple_of(self.every_fdm) {
            return Ok(());
        }
        let own = now.own;
        let pose = pose_enu(own.pos_ned_m, own.euler_rad);
        log.write_foxglove(
            "/foxglove/own/pose",
            t,
            &fg::PoseInFrame { timestamp: Some(timestamp(t)), frame_id: "world".into(), pose: Some(pose) },
        )?;
        let level = fg::Pose { position: pose.position, orientation: identity_pose().orientation };
        let mut transforms = vec![transform(t, "own", &pose), transform(t, OWN_LEVEL_FRAME, &level)];
        let poses: Vec<fg::Pose> = now.intruders.iter().map(|i| pose_enu(i.pos_ned_m, i.euler_rad)).collect();
        for (i, p) in now.intruders.iter().zip(&poses) {
            transforms.push(transform(t, &intruder_frame(&i.name), p));
        }
        log.write_foxglove("/foxglove/tf", t, &fg::FrameTransforms { transforms })?;
        let fix = location_fix(t, "own", own.lat_deg, own.lon_deg, own.alt_m);
        log.write_foxglove("/foxglove/own/location", t, &fix)?;
        if !poses.is_empty() {
            let msg = fg::PosesInFrame { timestamp: Some(timestamp(t)), frame_id: "world".into(), poses };
            log.write_foxglove("/foxglove/intruders/poses", t, &msg)?;
        }
        // Every aircraft on the Map panel, not only ours.
        for i in now.intruders {
            let g = now.frame.to_geodetic(Vector3::from(i.pos_ned_m));
            let fix =
                location_fix(t, &intruder_frame(&i.name), g.lat_rad.to_degrees(), g.lon_rad.to_degrees(), g.alt_m);
            log.write_foxglove(&format!("/foxglove/intruders/{}/location", i.name), t, &fix)?;
        }
        self.write_scene(log, now)
    }

    fn write_scene(&mut self, log: &mut crate::telemetry::Telemetry, now: &Instant<'_>) -> crate::error::Result<()> {
        let ns = now.t.nanos();
        if ns >= self.next_models_ns {
            log.write_foxglove("/foxglove/scene/models", now.t, &self.scene.models(now.t))?;
            self.next_models_ns = ns + (MODELS_EVERY_S * 1e9) as u64;
        }
        if ns >= self.next_scene_ns {
            let positions: Vec<fg::Vector3> =
                std::iter::once(now.own.pos_ned_m).chain(now.intruders.iter().map(|i| i.pos_ned_m)).map(enu).collect();
            let update = self.scene.step(now.t, &positions, now.well_clear_lost);
            log.write_foxglove("/foxglove/scene", now.t, &update)?;
            self.next_scene_ns = ns + (TRAIL_EVERY_S * 1e9) as u64;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn quat(p: &fg::Pose) -> UnitQuaternion<f64> {
        let o = p.orientation.unwrap();
        UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(o.w, o.x, o.y, o.z))
    }

    #[test]
    fn a_level_aircraft_heading_north_looks_along_enu_y() {
        let p = pose_enu([100.0, 20.0, -50.0], [0.0, 0.0, 0.0]);
        let pos = p.position.unwrap();
        assert_eq!((pos.x, pos.y, pos.z), (20.0, 100.0, 50.0));
        let q = quat(&p);
        assert!((q * Vector3::x() - Vector3::y()).norm() < 1e-12);
        assert!((q * Vector3::z() - Vector3::z()).norm() < 1e-12);
        // Heading east, banked right 30°: the left wing (body +y) points up-north.
        let q = quat(&pose_enu([0.0; 3], [30f64.to_radians(), 0.0, 90f64.to_radians()]));
        assert!((q * Vector3::x() - Vector3::x()).norm() < 1e-12);
        let left = q * Vector3::y();
        assert!(left.z > 0.49 && left.y > 0.86, "{left}");
    }

    #[test]
    fn the_stl_model_is_the_render_mesh_upright_in_flu() {
        let mesh = Mesh::cessna172(11.0, 8.25);
        let bytes = stl(&mesh);
        let n = u32::from_le_bytes(bytes[80..84].try_into().unwrap()) as usize;
        assert_eq!(n, mesh.vertices.len() / 3);
        assert_eq!(bytes.len(), 84 + 50 * n);
        let f = |o: usize| f32::from_le_bytes(bytes[o..o + 4].try_into().unwrap());
        // Every vertex: x kept, y and z negated; the high wing is above the
        // fuselage in FLU (its highest point has z > 0 where FRD had z < 0).
        let mut max_z = f32::MIN;
        for (k, tri) in mesh.vertices.chunks_exact(3).enumerate() {
            let base = 84 + 50 * k + 12;
            for (j, v) in tri.iter().enumerate() {
                let o = base + 12 * j;
                assert_eq!([f(o), f(o + 4), f(o + 8)], [v.position[0], -v.position[1], -v.position[2]]);
                max_z = max_z.max(f(o + 8));
            }
        }
        let min_z_frd = mesh.vertices.iter().map(|v| v.position[2]).fold(f32::MAX, f32::min);
        assert_eq!(max_z, -min_z_frd);
    }

    #[test]
    fn the_well_clear_volume_turns_red_when_lost_and_trails_grow() {
        let a = |id: &str| {
            (SceneAircraft { id: id.into(), frame_id: id.into(), scale: 1.0, rgb: [1.0, 1.0, 1.0] }, vec![0u8; 84])
        };
        let mut scene = Scene::new(vec![a("own"), a("intruder/x")], 609.6, 76.2);
        let p = fg::Vector3 { x: 1.0, y: 2.0, z: 3.0 };
        let clear = scene.step(SimTime::new(0, 1), &[p, p], false);
        let lost = scene.step(SimTime::new(1, 1), &[p, p], true);
        let wc = |u: &fg::SceneUpdate| u.entities.iter().find(|e| e.id == "own/well-clear").unwrap().cylinders[0];
        assert!(wc(&clear).color.unwrap().r < 0.5 && wc(&lost).color.unwrap().r > 0.9);
        assert_eq!(wc(&lost).size.unwrap().x, 1219.2);
        assert_eq!(wc(&lost).size.unwrap().z, 152.4);
        assert_eq!(lost.entities[0].lines[0].points.len(), 2);
        assert_eq!(scene.models(SimTime::new(0, 1)).entities.len(), 2);
    }
}
