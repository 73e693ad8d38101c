//! Thesis 4.3.1 reproduced: α from pinhole projections of an 11 m wing,
//! exact and rounded to pixels, 1920×1080, 50° HFOV, intruder at 24° azimuth.

use vision::relative_direction_angle;

const W: f64 = 1920.0;
const H: f64 = 1080.0;

fn focal_px() -> f64 {
    (W / 2.0) / 25f64.to_radians().tan()
}

/// Largest |α error| over α = −90…90° in 1° steps, degrees. Pixel
/// coordinates are counted from the image corner (principal point W/2, H/2)
/// and rounded to integers when `rounded`.
fn max_error_deg(distance_m: f64, elevation_deg: f64, rounded: bool) -> f64 {
    let f = focal_px();
    let (cx, cy) = (W / 2.0, H / 2.0);
    // Thesis coordinates: X along the axis, Y right, Z down (the image's v).
    let centre = [
        distance_m,
        distance_m * 24f64.to_radians().tan(),
        -distance_m * elevation_deg.to_radians().tan(), // above the axis
    ];
    let mut worst: f64 = 0.0;
    for deg in -90..=90 {
        let a = f64::from(deg).to_radians();
        let (s, c) = a.sin_cos();
        let tip = |sign: f64| {
            let p = [centre[0] + sign * 5.5 * s, centre[1] + sign * 5.5 * c, centre[2]];
            let (mut u, mut v) = (cx + f * p[1] / p[0], cy + f * p[2] / p[0]);
            if rounded {
                u = u.round();
                v = v.round();
            }
            [(u - cx) / f, (v - cy) / f]
        };
        let est = relative_direction_angle(tip(1.0), tip(-1.0), 0.5 / f).map_or(f64::NAN, f64::to_degrees);
        let err = (est - f64::from(deg) + 90.0).rem_euclid(180.0) - 90.0;
        worst = worst.max(if err.is_nan() { 90.0 } else { err.abs() });
    }
    worst
}

#[test]
fn exact_pinhole_points_are_exact() {
    for (d, el) in [(1000.0, 14.0), (1000.0, 7.0), (1000.0, 3.5), (2000.0, 14.0), (2000.0, 7.0)] {
        let e = max_error_deg(d, el, false);
        println!("exact, {d} m, elevation {el}°: max |error| {e:.3e}°");
        assert!(e < 1e-9, "{e}");
    }
}

#[test]
fn rounded_points_match_fig_4_3_to_4_8() {
    // (distance along X, elevation, the thesis's max |error|, figure)
    let cases = [
        (1000.0, 14.0, 6.0, "4.3"),
        (1000.0, 7.0, 11.0, "4.4"),
        (1000.0, 3.5, 37.0, "4.5"),
        (2000.0, 14.0, 13.0, "4.7"),
    ];
    println!("{:>8} {:>10} {:>12} {:>12}", "dist m", "elev deg", "ours deg", "thesis deg");
    let mut worse = Vec::new();
    for (d, el, thesis, fig) in cases {
        let ours = max_error_deg(d, el, true);
        println!("{d:>8} {el:>10} {ours:>12.2} {thesis:>12.1}   (Fig {fig})");
        // "About ±6°": the thesis reads its maxima off plots; 10 % + 0.5° margin.
        if ours > thesis * 1.10 + 0.5 {
            worse.push(format!("Fig {fig}: {ours:.2}° vs {thesis}°"));
        }
        // And not suspiciously better: rounding alone costs that much.
        assert!(ours > thesis * 0.6, "Fig {fig}: {ours:.2}° is far below the thesis's {thesis}°");
    }
    assert!(worse.is_empty(), "worse than the thesis: {worse:?}");
}

#[test]
fn error_grows_towards_the_horizontal_plane_and_with_distance() {
    // Fig 4.6 / 4.8: not monotonic point by point (pixel rounding), but the trend.
    let e = |d, el| max_error_deg(d, el, true);
    assert!(e(1000.0, 14.0) < e(1000.0, 7.0) && e(1000.0, 7.0) < e(1000.0, 3.5));
    assert!(e(1000.0, 14.0) < e(2000.0, 14.0));
}
