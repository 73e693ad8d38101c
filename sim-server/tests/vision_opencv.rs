//! The chain's pre-filter and first threshold against OpenCV (an independent
//! implementation) on a rendered frame: GaussianBlur and adaptiveThreshold.

use nalgebra::Vector3;
use render::{BodyPose, CloudConfig, CloudContrast, ColorMode, IntruderPose, Mesh, Preset, Renderer, SceneConfig};
use std::process::Command;
use vision::GrayImage;
use vision::filter::{Polarity, ThresholdScratch, adaptive_threshold_runs, gaussian3};

mod common;

#[test]
fn pre_filter_and_threshold_agree_with_opencv() {
    let Some(py) = common::python() else { return };
    let scene = SceneConfig {
        clouds: CloudConfig { contrast: CloudContrast::Medium, coverage: 0.4, ..CloudConfig::default() },
        ..SceneConfig::default()
    };
    let mut r = Renderer::new(&scene, 4, Mesh::cessna172(11.0, 8.25), 1000.0).unwrap();
    let cam = Preset::Cam752.cameras(ColorMode::Gray).remove(0);
    let own = BodyPose::from_euler(Vector3::new(0.0, 0.0, -1000.0), [0.0, 0.05, 0.0]);
    let intr = IntruderPose {
        name: "C172".into(),
        position_ned_m: Vector3::new(900.0, 60.0, -1050.0),
        euler_rad: [0.0, 0.0, 3.0],
        wingspan_m: 11.0,
    };
    let frame = r.render(std::slice::from_ref(&cam), &own, &[intr], 0.0).unwrap().remove(0);
    let (w, h) = (frame.width as usize, frame.height as usize);
    let tmp = tempfile::tempdir().unwrap();
    let src = tmp.path().join("in.png");
    image::GrayImage::from_raw(frame.width, frame.height, frame.pixels.clone()).unwrap().save(&src).unwrap();
    let (blur_p, mask_p) = (tmp.path().join("blur.png"), tmp.path().join("mask.png"));
    let o = Command::new(py)
        .arg(common::repo().join("tests/python/vision_reference_cv.py"))
        .args([src.to_str().unwrap(), "0.8", "15", "6", blur_p.to_str().unwrap(), mask_p.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let cv_blur = image::open(&blur_p).unwrap().into_luma8().into_raw();
    let cv_mask = image::open(&mask_p).unwrap().into_luma8().into_raw();

    let img = GrayImage::from_vec(w, h, frame.pixels).unwrap();
    let mut ours = GrayImage::default();
    gaussian3(&img, 0.8, &mut ours);
    let diff = ours.data.iter().zip(&cv_blur).map(|(a, b)| a.abs_diff(*b)).max().unwrap();
    let off_by_one = ours.data.iter().zip(&cv_blur).filter(|(a, b)| a != b).count();
    println!("blur: max |ours − OpenCV| = {diff}, {off_by_one} of {} pixels differ", w * h);
    // Same taps (eq 3.10 in 1/256), same rounding, same borders: bit-identical
    // with the pinned OpenCV (tests/python/requirements.txt).
    assert_eq!(diff, 0, "{off_by_one} pixels differ");

    // The threshold on OpenCV's own blurred image, so only the threshold differs.
    let blurred = GrayImage::from_vec(w, h, cv_blur).unwrap();
    let mut runs = Vec::new();
    adaptive_threshold_runs(
        &blurred,
        blurred.rect(),
        15,
        6,
        Polarity::Both,
        &mut ThresholdScratch::default(),
        &mut runs,
    );
    let mut mask = vec![false; w * h];
    for r in &runs {
        for x in r.x0..r.x1 {
            mask[r.y as usize * w + x as usize] = true;
        }
    }
    let set_cv = cv_mask.iter().filter(|&&v| v > 0).count();
    let differ = mask.iter().zip(&cv_mask).filter(|(a, b)| **a != (**b > 0)).count();
    println!("threshold: OpenCV sets {set_cv} pixels, ours differ at {differ}");
    assert!(set_cv > 100, "the frame has structure to threshold");
    // Both compare against the box mean rounded to a grey level.
    assert_eq!(differ, 0, "{differ} of {set_cv} pixels differ");
}
