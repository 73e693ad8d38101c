//! The HTML reports as an engineer sees them: opened in headless Chromium
//! (scripts/setup-browser installs it), screenshotted, and the picture
//! checked for content. The screenshots stay in the target's tmp folder
//! (`target/tmp/report-*.png`) for a person to look at.

use std::path::{Path, PathBuf};
use std::process::Command;

mod common;
use common::saa_sim;

/// Chromium's screenshot of `page`, `width` px wide.
fn screenshot(page: &Path, name: &str, width: u32, height: u32) -> PathBuf {
    let shot = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("report-{name}.png"));
    let profile = tempfile::tempdir().unwrap();
    // The flags keep Chromium off the network (closed here) and off the GPU.
    let o = Command::new("chromium")
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--hide-scrollbars",
        ])
        .arg(format!("--user-data-dir={}", profile.path().display()))
        .arg(format!("--window-size={width},{height}"))
        .arg(format!("--screenshot={}", shot.display()))
        .arg(format!("file://{}", page.display()))
        .output()
        .expect("chromium is installed (scripts/setup-browser)");
    assert!(o.status.success() && shot.is_file(), "chromium: {}", String::from_utf8_lossy(&o.stderr));
    shot
}

/// Share of pixels that are not (near) white, and of strongly coloured ones.
fn ink(shot: &Path) -> (f64, f64) {
    let img = image::open(shot).unwrap().into_rgb8();
    let n = f64::from(img.width() * img.height());
    let mut dark = 0.0;
    let mut colour = 0.0;
    for p in img.pixels() {
        let [r, g, b] = p.0.map(i32::from);
        if r + g + b < 3 * 230 {
            dark += 1.0;
        }
        if (r - g).abs().max((g - b).abs()).max((r - b).abs()) > 80 {
            colour += 1.0;
        }
    }
    (dark / n, colour / n)
}

#[test]
fn the_run_and_suite_reports_render_with_their_plots() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("run");
    // Measurement fidelity: detections, estimates and avoidance, no frames to render.
    let o = saa_sim(&[
        "run",
        "scenarios/crossing.toml",
        "--fidelity",
        "measurement",
        "--allow-fail",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let page = out.join("report.html");
    let html = std::fs::read_to_string(&page).unwrap();
    for part in [
        "NMAC 152 m (500 ft)",
        "well clear 610 m (2000 ft)",
        "closest approach",
        "where the avoidance began",
        "mean NEES",
        "confirmed tracks",
    ] {
        assert!(html.contains(part), "report.html lacks {part}");
    }
    let shot = screenshot(&page, "run", 1400, 2000);
    let (dark, colour) = ink(&shot);
    // Six plots with coloured tracks: a blank or unstyled page has neither.
    assert!(dark > 0.05 && colour > 0.002, "{}: ink {dark:.3}, colour {colour:.4}", shot.display());

    let suite = tmp.path().join("suite");
    let o =
        saa_sim(&["suite", "scenarios/crossing.toml", "--fidelity", "measurement", "--out", suite.to_str().unwrap()]);
    assert!(matches!(o.status.code(), Some(0 | 3)), "{}", String::from_utf8_lossy(&o.stderr));
    let index = suite.join("index.html");
    assert!(std::fs::read_to_string(&index).unwrap().contains("Click a column's heading to sort"));
    let shot = screenshot(&index, "suite", 1400, 1400);
    let (dark, _) = ink(&shot);
    assert!(dark > 0.02, "{}: ink {dark:.3}", shot.display());
}
