//! The chain on synthetic frames: a hard-edged aircraft-like speck on a sky
//! gradient, soft cloud-like blobs, ground clutter below the horizon, and a
//! rotating camera.

use nalgebra::{Matrix3, Rotation3};
use vision::{CameraPipeline, Detector, GrayImage, OwnEstimate, PinholeCamera, PipelineConfig, SearchPlan};

const W: usize = 400;
const H: usize = 240;

/// Sky brightening downwards, plus the given drawing.
fn frame(draw: impl Fn(usize, usize) -> Option<f64>) -> GrayImage {
    let mut data = vec![0u8; W * H];
    for y in 0..H {
        for x in 0..W {
            let sky = 150.0 + 40.0 * y as f64 / H as f64;
            data[y * W + x] = draw(x, y).unwrap_or(sky).round().clamp(0.0, 255.0) as u8;
        }
    }
    GrayImage::from_vec(W, H, data).unwrap()
}

/// A 9 px "wing" one pixel high with a 3×2 "fuselage" below its middle, dark.
fn speck(cx: usize, cy: usize) -> impl Fn(usize, usize) -> Option<f64> {
    move |x, y| {
        let wing = y == cy && x + 4 >= cx && x <= cx + 4;
        let body = (y == cy + 1 || y == cy + 2) && x + 1 >= cx && x <= cx + 1;
        (wing || body).then_some(70.0)
    }
}

fn level_camera() -> PinholeCamera {
    PinholeCamera::from_hfov(W as u32, H as u32, 60f64.to_radians())
}

/// NED ← camera for a level camera looking north, yawed by `yaw`.
fn ned_from_cam(yaw: f64) -> Matrix3<f64> {
    // Camera (x right, y down, z fwd) → body (x fwd, y right, z down).
    let body_from_cam = Matrix3::new(0.0, 0.0, 1.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0);
    Rotation3::from_euler_angles(0.0, 0.0, yaw).into_inner() * body_from_cam
}

#[test]
fn a_speck_is_segmented_with_its_centroid_box_and_wingtips() {
    let img = frame(speck(200, 60));
    let found = Detector::default().detect(&img, &SearchPlan::default(), |_| true);
    assert_eq!(found.len(), 1, "{found:?}");
    let d = &found[0];
    // The object plus the one-pixel spread of the pre-filter (eq 3.10).
    assert_eq!(d.bbox_px, [195, 59, 205, 63]);
    assert!(d.pixels >= 15 && d.pixels <= 11 * 5, "{}", d.pixels);
    assert!((d.binary_centroid_px[0] - 200.0).abs() < 1e-9);
    assert!(
        (d.wingtips_px[0][0] - 195.5).abs() < 0.6 && (d.wingtips_px[1][0] - 204.5).abs() < 0.6,
        "{:?}",
        d.wingtips_px
    );
    assert!((d.span_px - 9.0).abs() < 1.0, "{}", d.span_px);
    assert!(d.sharpness > 0.9);
    // The same through a foveal window around it.
    let plan = SearchPlan { areas: vec![vision::Rect { x0: 160, y0: 30, x1: 240, y1: 90 }], span_hints: vec![] };
    let fov = Detector::default().detect(&img, &plan, |_| true);
    assert_eq!(fov.len(), 1);
    assert!((fov[0].centroid_px[0] - d.centroid_px[0]).abs() < 1e-9 && fov[0].bbox_px == d.bbox_px);
}

/// A cloud texture: a sum of smooth bumps at pseudo-random places (a fixed
/// LCG), ±30 grey levels, with the speck drawn over it.
fn cloudy(speck_at: (usize, usize)) -> GrayImage {
    let mut state = 12345u64;
    let mut next = || {
        state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (state >> 33) as f64 / (1u64 << 31) as f64
    };
    let bumps: Vec<(f64, f64, f64, f64)> =
        (0..160).map(|_| (next() * W as f64, next() * H as f64, 3.0 + 8.0 * next(), 60.0 * (next() - 0.5))).collect();
    let sp = speck(speck_at.0, speck_at.1);
    frame(|x, y| {
        sp(x, y).or_else(|| {
            let sky = 150.0 + 40.0 * y as f64 / H as f64;
            let tex: f64 = bumps
                .iter()
                .map(|&(bx, by, r, a)| a * (-((x as f64 - bx).powi(2) + (y as f64 - by).powi(2)) / (2.0 * r * r)).exp())
                .sum();
            Some(sky + tex)
        })
    })
}

#[test]
fn in_clutter_the_aircraft_scores_first_and_the_segmented_objects_are_capped() {
    let img = cloudy((200, 120));
    let mut uncapped = Detector::default();
    uncapped.config.max_candidates = 0;
    let all = uncapped.detect(&img, &SearchPlan::default(), |_| true);
    assert!(all.len() > 8, "the texture must make clutter: {}", all.len());
    // Best first, and the aircraft is the best.
    assert!(all.windows(2).all(|p| p[0].score >= p[1].score));
    let near = |d: &vision::Detection| (d.centroid_px[0] - 200.0).abs() < 2.0 && (d.centroid_px[1] - 120.6).abs() < 2.0;
    assert!(near(&all[0]), "{:?}", &all[0]);
    assert!(all[0].score >= vision::ScoreConfig::default().min_score);
    let above = all.iter().filter(|d| d.score >= vision::ScoreConfig::default().min_score).count();
    assert!(above <= 3, "{above} of {} above the threshold", all.len());
    // A cap of 4 segments four objects at most and still finds it (it stands out most).
    let mut capped = Detector::default();
    capped.config.max_candidates = 4;
    let few = capped.detect(&img, &SearchPlan::default(), |_| true);
    assert!(few.len() <= 4 && near(&few[0]), "{few:?}");
}

#[test]
fn soft_blobs_never_confirm_and_the_speck_does() {
    let blob = |x: usize, y: usize| {
        let r2 = (x as f64 - 300.0).powi(2) + (y as f64 - 50.0).powi(2);
        let sky = 150.0 + 40.0 * y as f64 / H as f64;
        Some(sky - 25.0 * (-r2 / (2.0 * 9.0 * 9.0)).exp())
    };
    let mut p = CameraPipeline::new(level_camera(), PipelineConfig::default());
    for k in 0..30 {
        let sp = speck(100 + k / 3, 80);
        let img = frame(|x, y| sp(x, y).or_else(|| if x > 250 { blob(x, y) } else { None }));
        let r = p.process(&img, f64::from(k as u32) * 0.1, None);
        let confirmed: Vec<_> = r.tracks.iter().filter(|t| t.confirmed).collect();
        if k >= 7 {
            assert_eq!(confirmed.len(), 1, "frame {k}: {:?}", r.tracks);
            assert!((confirmed[0].position_px[1] - 80.6).abs() < 1.5);
        } else {
            assert!(confirmed.is_empty(), "frame {k}");
        }
    }
}

#[test]
fn ground_objects_below_the_horizon_are_dropped() {
    // Level camera at 1000 m: the horizon 1.01° below the image centre row.
    let cam = level_camera();
    let mut p = CameraPipeline::new(cam, PipelineConfig::default());
    let own = OwnEstimate { ned_from_cam: ned_from_cam(0.0), height_agl_m: 1000.0 };
    let below = speck(200, 200); // ~20° below the horizon
    let r = p.process(&frame(below), 0.0, Some(&own));
    assert!(r.detections.is_empty());
    assert!(r.below_horizon >= 1);
    let above = speck(200, 100);
    let r = p.process(&frame(above), 0.1, Some(&own));
    assert_eq!(r.detections.len(), 1);
    let u = r.detections[0].measurement.u_ned.unwrap();
    assert!(u[0] > 0.99 && u[2] < 0.0, "up and ahead: {u:?}");
}

#[test]
fn ego_motion_compensation_keeps_a_track_through_a_turn() {
    // The camera yaws 0.5°/frame right; a target fixed in NED slides left by
    // f·tan(0.5°) ≈ 3 px per frame. Compensated, the track's image velocity
    // stays near zero and it confirms on schedule.
    let cam = level_camera();
    let mut p = CameraPipeline::new(cam, PipelineConfig::default());
    for k in 0..12 {
        let yaw = (0.5 * f64::from(k)).to_radians();
        // The target's direction: 10° right, 5° up in NED.
        let d_ned = nalgebra::Vector3::new(1.0, 10f64.to_radians().tan(), -5f64.to_radians().tan());
        let r_nc = ned_from_cam(yaw);
        let px = cam.project(&(r_nc.transpose() * d_ned)).unwrap();
        let img = frame(speck(px[0].round() as usize, px[1].round() as usize));
        let own = OwnEstimate { ned_from_cam: r_nc, height_agl_m: 1000.0 };
        let r = p.process(&img, f64::from(k) * 0.1, Some(&own));
        assert_eq!(r.tracks.len(), 1, "frame {k}: one track throughout, {:?}", r.tracks);
        if k >= 7 {
            let t = &r.tracks[0];
            assert!(t.confirmed);
            assert!(t.velocity_pxps[0].abs() < 10.0, "image velocity {:?} px/s", t.velocity_pxps);
        }
    }
}

#[test]
fn a_faint_speck_below_the_first_threshold_is_found_by_the_speck_channel() {
    // 2×2 px, 8 grey levels darker than the sky: ~4.6 after the pre-filter,
    // below the first threshold's 6 (a C172 at ~2.2 km in the Orca camera).
    let img = frame(|x, y| {
        let sky = 150.0 + 40.0 * y as f64 / H as f64;
        ((200..202).contains(&x) && (100..102).contains(&y)).then_some(sky - 8.0)
    });
    let near = |d: &vision::Detection| (d.centroid_px[0] - 200.5).abs() < 0.5 && (d.centroid_px[1] - 100.5).abs() < 0.5;
    let found = Detector::default().detect(&img, &SearchPlan::default(), |_| true);
    assert_eq!(found.len(), 1, "{found:?}");
    assert!(near(&found[0]), "{:?}", found[0]);
    let mut first_only = Detector::default();
    first_only.config.speck_offset = 0;
    assert!(first_only.detect(&img, &SearchPlan::default(), |_| true).is_empty());
    // A speck inside an object of the first threshold is that object, not a second one.
    let both = frame(|x, y| speck(100, 60)(x, y).or_else(|| (x == 106 && y == 60).then_some(150.0)));
    assert_eq!(Detector::default().detect(&both, &SearchPlan::default(), |_| true).len(), 1);
}
