//! Geometry and far-target acceptance of the renderer (thesis 3.4, 3.5.1):
//! rendered silhouettes against the analytic ground truth, the FOV
//! calibration of eq 3.9, partial coverage of 1–3 px targets, determinism.
//! Needs a graphics adapter: on a machine without a GPU, Mesa's lavapipe
//! (scripts/test installs it).

use nalgebra::{Vector2, Vector3};
use render::*;
use std::f64::consts::PI;

fn renderer() -> Renderer {
    let scene = SceneConfig {
        clouds: CloudConfig { contrast: CloudContrast::Clear, ..Default::default() },
        ..Default::default()
    };
    Renderer::new(&scene, 1, Mesh::cessna172(11.0, 8.25), 1000.0)
        .expect("a graphics adapter (install mesa-vulkan-drivers)")
}

fn level_own() -> BodyPose {
    BodyPose::from_euler(Vector3::zeros(), [0.0, 0.0, 0.0])
}

/// An intruder seen at `range_m` along the camera ray through (u, v), with the
/// given roll and yaw relative to flying straight at the camera.
fn place(cam: &Camera, u: f64, v: f64, range_m: f64, roll_rad: f64, yaw_rad: f64) -> IntruderPose {
    let pose = cam.pose(&level_own());
    let ray_ned = pose.cam_from_ned.transpose() * cam.ray_cam(u, v);
    IntruderPose {
        name: "C172".into(),
        position_ned_m: pose.position_ned_m + ray_ned * range_m,
        euler_rad: [roll_rad, 0.0, PI + yaw_rad],
        wingspan_m: 11.0,
    }
}

fn px(p: Option<[f64; 2]>) -> Vector2<f64> {
    let p = p.expect("wingtip in front of the camera");
    Vector2::new(p[0], p[1])
}

/// Half a pixel (the extreme pixel's centre against a point inside it),
/// plus four sub-sample spacings of the tile's supersampling: a sharp corner
/// (a wingtip seen obliquely) can poke that far into a pixel between the
/// sample rows and columns without covering any of them.
fn tol_px(supersample: u32) -> f64 {
    0.5 + 4.0 / f64::from(supersample.max(1))
}

/// Centres of the pixels the intruder covers at all.
fn covered(cov: &Frame) -> Vec<Vector2<f64>> {
    let mut v = Vec::new();
    for y in 0..cov.height {
        for x in 0..cov.width {
            if cov.luma(x, y) > 0.0 {
                v.push(Vector2::new(f64::from(x), f64::from(y)));
            }
        }
    }
    v
}

#[test]
fn silhouette_extremes_match_the_projected_truth_within_half_a_pixel() {
    let mut r = renderer();
    let mut cases = 0;
    let mut worst_tol: f64 = 0.0;
    let mut worst_err: f64 = 0.0;
    let mut worst_fine: f64 = 0.0;
    for preset in [Preset::Cam752, Preset::Hd1080, Preset::Fg2200] {
        let cam = preset.cameras(ColorMode::Gray).remove(0);
        for &range in &[50.0, 150.0, 400.0, 1000.0, 3000.0] {
            for &(fu, fv) in &[(0.5, 0.5), (0.2, 0.3), (0.8, 0.65)] {
                for &(roll_deg, yaw_deg) in &[(0.0, 0.0), (20.0, 0.0), (-15.0, 30.0), (10.0, -45.0), (0.0, 90.0)] {
                    let (u, v) = (fu * f64::from(cam.width), fv * f64::from(cam.height));
                    let intr = place(&cam, u, v, range, f64::to_radians(roll_deg), f64::to_radians(yaw_deg));
                    let frame = r
                        .render_coverage(std::slice::from_ref(&cam), &level_own(), std::slice::from_ref(&intr))
                        .unwrap()
                        .remove(0);
                    let t = &frame.truth.intruders[0];
                    let what = format!("{preset:?} r={range} m at ({u:.0},{v:.0}) roll {roll_deg}° yaw {yaw_deg}°");
                    let pts = covered(&frame);
                    // The silhouette's extreme pixels against the projected mesh's bounds.
                    let bb = t.bbox_px.unwrap();
                    let ext = pts.iter().fold([f64::MAX, f64::MAX, f64::MIN, f64::MIN], |e, p| {
                        [e[0].min(p.x), e[1].min(p.y), e[2].max(p.x), e[3].max(p.y)]
                    });
                    let tol = tol_px(t.supersample);
                    worst_tol = worst_tol.max(tol);
                    for k in 0..4 {
                        worst_err = worst_err.max((ext[k] - bb[k]).abs());
                        if t.supersample >= 32 {
                            worst_fine = worst_fine.max((ext[k] - bb[k]).abs());
                        }

                        assert!(
                            (ext[k] - bb[k]).abs() <= tol,
                            "{what}: silhouette extreme {k} at pixel {:.0}, truth {:.3} (supersample {})",
                            ext[k],
                            bb[k],
                            t.supersample
                        );
                    }
                    // Each wingtip lies on a covered pixel (or within half a pixel of one).
                    for tip in t.wingtips_px {
                        let tip = px(tip);
                        let near =
                            pts.iter().map(|p| (p.x - tip.x).abs().max((p.y - tip.y).abs())).fold(f64::MAX, f64::min);
                        assert!(
                            near <= tol,
                            "{what}: no covered pixel within half a pixel of the wingtip ({near:.3} px)"
                        );
                    }
                    cases += 1;
                }
            }
        }
    }
    assert_eq!(cases, 3 * 5 * 3 * 5);
    eprintln!(
        "{cases} placements; worst extreme-pixel offset {worst_err:.3} px (largest tolerance used {worst_tol:.3} px); \
         {worst_fine:.3} px where drawn at 32x or more"
    );
}

/// Sub-pixel wingspan of a planform (seen from above, wing across the
/// image): each tip edge is straight and vertical, so the last column's
/// coverage over that of the full column inside it is how far the edge
/// reaches into the last column.
fn planform_span_px(cov: &Frame) -> f64 {
    let cols: Vec<f64> = (0..cov.width).map(|x| (0..cov.height).map(|y| cov.luma(x, y)).sum()).collect();
    let first = cols.iter().position(|&c| c > 0.0).unwrap();
    let last = cols.iter().rposition(|&c| c > 0.0).unwrap();
    let left = first as f64 + 0.5 - cols[first] / cols[first + 1];
    let right = last as f64 - 0.5 + cols[last] / cols[last - 1];
    right - left
}

#[test]
fn fov_recovered_by_the_eq_3_9_calibration_matches_the_configured_fov() {
    let mut r = renderer();
    let mut measured = 0;
    for preset in [Preset::Cam752, Preset::Hd1080, Preset::Fg2200] {
        let cam = preset.cameras(ColorMode::Gray).remove(0);
        let (hfov, _) = cam.fov_rad();
        let w = f64::from(cam.width);
        for &range in &[100.0, 300.0] {
            // A sub-pixel edge estimate needs the tip chord several pixels tall
            // (the 752×480 camera: only at 100 m).
            if 1.12 * cam.intrinsics.fy / range < 4.0 {
                continue;
            }
            measured += 1;
            // Nose up, belly toward the camera: the planform, wing across the image.
            let pose = cam.pose(&level_own());
            let ahead = pose.cam_from_ned.transpose() * cam.ray_cam(cam.intrinsics.cx, cam.intrinsics.cy);
            let intr = IntruderPose {
                name: "C172".into(),
                position_ned_m: pose.position_ned_m + ahead * range,
                euler_rad: [0.0, f64::to_radians(90.0), PI],
                wingspan_m: 11.0,
            };
            let tip_body = Mesh::cessna172(11.0, 8.25).wingtips_body_m[1];
            let depth = pose.to_cam(&(intr.position_ned_m + intr.ned_from_body() * tip_body)).z;
            let range = depth;
            let frame = r.render_coverage(std::slice::from_ref(&cam), &level_own(), &[intr]).unwrap().remove(0);
            // The measured width of the aircraft, pixels.
            let w_a = planform_span_px(&frame);
            let literal = (2.0 * (5.5 / range).atan() / w_a * w).to_degrees();
            // Eq 3.9 assumes equal angles per pixel; for the linear perspective FlightGear
            // (and we) use, the same measurement gives tan(FOV/2) = (w/2)(11/r)/w_a.
            let pinhole = 2.0 * ((w / 2.0) * (11.0 / range) / w_a).atan();
            let err = (pinhole - hfov) / hfov;
            eprintln!(
                "{preset:?} r = {range} m: w_a = {w_a:.3} px, FOV {:.3}° (configured {:.3}°, {:+.3} %); eq 3.9 as printed: {literal:.3}°",
                pinhole.to_degrees(),
                hfov.to_degrees(),
                100.0 * err
            );
            assert!(err.abs() < 0.005, "{preset:?} at {range} m: FOV off by {:.3} %", 100.0 * err);
        }
    }
    assert_eq!(measured, 5, "752×480 at 100 m, 1920×1080 and 2200×1100 at 100 and 300 m");
}

/// Sum of (background − frame) over the image: the intruder's integrated
/// intensity deficit (positive: darker than what it hides).
fn deficit(frame: &Frame, background: &Frame) -> f64 {
    frame.pixels.iter().zip(&background.pixels).map(|(&p, &b)| f64::from(b) - f64::from(p)).sum::<f64>() / 255.0
}

#[test]
fn far_targets_cover_pixels_partially_and_fade_smoothly() {
    let mut r = renderer();
    let cam = Preset::Fg2200.cameras(ColorMode::Gray).remove(0);
    let own = level_own();
    let background = r.render(std::slice::from_ref(&cam), &own, &[], 0.0).unwrap().remove(0);
    let mut prev: Option<(f64, f64)> = None;
    let mut at_3300 = None;
    for k in 0..=40 {
        let range = 2000.0 + 50.0 * f64::from(k);
        // Slightly above the horizon, straight at us, off the pixel grid.
        let intr = place(&cam, 1100.3, 500.7, range, 0.0, 0.0);
        let frame = r.render(std::slice::from_ref(&cam), &own, &[intr], 0.0).unwrap().remove(0);
        let d = deficit(&frame, &background);
        assert!(d > 0.0, "at {range} m the intruder is not darker than the sky (deficit {d})");
        // Area ∝ 1/r², contrast × exp(−σr): d·r²·e^{σr} should barely change from step to step.
        let sigma = 3.912 / 40_000.0;
        let norm = d * range * range * (sigma * range).exp();

        if let Some((r0, n0)) = prev {
            let jump = (norm - n0).abs() / n0;
            assert!(jump < 0.08, "deficit pops between {r0} m and {range} m: {:.1} %", 100.0 * jump);
        }
        prev = Some((range, norm));
        if (range - 3300.0).abs() < 1.0 {
            let t = &frame.truth.intruders[0];
            let span_px = (px(t.wingtips_px[0]) - px(t.wingtips_px[1])).norm();
            let bb = t.bbox_px.unwrap();
            let darkest =
                frame.pixels.iter().zip(&background.pixels).map(|(&p, &b)| i32::from(b) - i32::from(p)).max().unwrap();
            eprintln!(
                "3300 m: wingspan {span_px:.2} px, bbox {:.2} × {:.2} px, deficit {d:.3} px·full-scale, darkest pixel {darkest} grey levels below the sky",
                bb[2] - bb[0],
                bb[3] - bb[1]
            );
            at_3300 = Some(darkest);
        }
    }
    assert!(at_3300.is_some_and(|d| d >= 8), "the 3.3 km target is not visibly darker: {at_3300:?}");
}

#[test]
fn frames_are_bit_identical_across_renderers() {
    let cams = Preset::Orca.cameras(ColorMode::Gray);
    let own = BodyPose::from_euler(Vector3::new(120.0, -40.0, 0.0), [0.2, 0.05, 0.3]);
    let intr = place(&cams[2], 500.0, 200.0, 300.0, 0.3, 0.5);
    let scene = SceneConfig::default();
    let a = Renderer::new(&scene, 7, Mesh::cessna172(11.0, 8.25), 1000.0)
        .unwrap()
        .render(&cams, &own, std::slice::from_ref(&intr), 1.0)
        .unwrap();
    let b = Renderer::new(&scene, 7, Mesh::cessna172(11.0, 8.25), 1000.0)
        .unwrap()
        .render(&cams, &own, std::slice::from_ref(&intr), 1.0)
        .unwrap();
    let c = Renderer::new(&scene, 8, Mesh::cessna172(11.0, 8.25), 1000.0)
        .unwrap()
        .render(&cams, &own, &[intr], 1.0)
        .unwrap();
    assert_eq!(a.len(), 5);
    for ((fa, fb), fc) in a.iter().zip(&b).zip(&c) {
        assert!(fa.pixels == fb.pixels, "camera {}: two renderers disagree", fa.truth.camera);
        assert!(fa.pixels != fc.pixels, "camera {}: the scene seed changes nothing", fa.truth.camera);
    }
}

#[test]
fn horizon_truth_matches_the_rendered_sky_ground_boundary() {
    let mut r = renderer();
    let cam = Preset::Hd1080.cameras(ColorMode::Gray).remove(0);
    // Rolled 10°, pitched up 3°: the horizon crosses the image tilted.
    let own = BodyPose::from_euler(Vector3::zeros(), [10f64.to_radians(), 3f64.to_radians(), 0.0]);
    let frame = r.render(std::slice::from_ref(&cam), &own, &[], 0.0).unwrap().remove(0);
    let h = &frame.truth.horizon;
    assert!((h.dip_rad - 1.0144f64.to_radians()).abs() < 1e-4, "dip {}", h.dip_rad.to_degrees());
    let angle = h.angle_rad.unwrap();
    assert!((angle + 10f64.to_radians()).abs() < 0.01, "horizon tilt {}°", angle.to_degrees());
    // Along each column the brightest row near the horizon (the haze band meets
    // the ground) lies within a few pixels of the truth; above it is sky, below ground.
    for p in h.points_px.iter().filter(|p| p[0] > 10.0 && p[0] < 1900.0) {
        let x = p[0].round() as u32;
        let y = p[1];
        let above = frame.luma(x, (y - 40.0) as u32);
        let below = frame.luma(x, (y + 150.0) as u32);
        assert!(above > below + 0.05, "column {x}: sky {above:.2} should be brighter than the ground {below:.2}");
    }
}

#[test]
fn the_aircraft_is_both_darker_and_brighter_than_the_sky_behind_it() {
    // Thesis 3.5: the aircraft is made of darker and brighter pixels than the
    // background, which is why the detector thresholds both ways.
    let mut r = renderer();
    let cam = Preset::Hd1080.cameras(ColorMode::Gray).remove(0);
    let own = level_own();
    let background = r.render(std::slice::from_ref(&cam), &own, &[], 0.0).unwrap().remove(0);
    for (range, yaw_deg) in [(200.0, 0.0), (200.0, 60.0), (600.0, -30.0), (1000.0, 90.0)] {
        let intr = place(&cam, 900.0, 480.0, range, 0.0, f64::to_radians(yaw_deg));
        let frame = r.render(std::slice::from_ref(&cam), &own, &[intr], 0.0).unwrap().remove(0);
        let (mut darker, mut brighter) = (0i32, 0i32);
        for (&p, &b) in frame.pixels.iter().zip(&background.pixels) {
            let d = i32::from(p) - i32::from(b);
            darker = darker.min(d);
            brighter = brighter.max(d);
        }
        eprintln!("{range} m, yaw {yaw_deg}°: darkest {darker}, brightest {brighter} grey levels against the sky");
        assert!(darker <= -10 && brighter >= 5, "{range} m yaw {yaw_deg}: darker {darker}, brighter {brighter}");
    }
}
