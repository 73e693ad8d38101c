//! `saa-sim experiment rotation --quick`: paths flown by the closed loop,
//! the four estimators on the point field, the JSON schema and the figures.

use serde_json::Value;

#[test]
fn the_quick_experiment_writes_the_table_the_json_and_the_figures() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("rot");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_saa-sim"))
        .args(["experiment", "rotation", "--quick", "--out", out.to_str().unwrap()])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    println!("{stdout}");
    assert!(stdout.contains("Table 3") && stdout.contains("Table 2"));
    let rows: Vec<Value> =
        serde_json::from_str(&std::fs::read_to_string(out.join("rotation_errors.json")).unwrap()).unwrap();
    // 2 paths × 2 cameras × 4 sample times × 4 precisions × 5 algorithms × 3 angles.
    assert_eq!(rows.len(), 2 * 2 * 4 * 4 * 5 * 3);
    for key in [
        "algorithm",
        "precision",
        "angle",
        "cpar_deg_per_px",
        "sample_time_s",
        "path",
        "mean_deg",
        "median_deg",
        "sd_deg",
    ] {
        assert!(rows.iter().all(|r| !r[key].is_null()), "{key} missing");
    }
    let cell = |alg: &str, prec: &str| -> Vec<&Value> {
        rows.iter().filter(|r| r["algorithm"] == alg && r["precision"] == prec && r["resolution"][0] == 752).collect()
    };
    // Exact projections: the epipolar methods are exact (median over the pairs).
    for alg in ["eight_point", "five_point", "mlesac"] {
        for r in cell(alg, "absolute") {
            assert!(r["median_deg"].as_f64().unwrap() < 1e-8, "{alg}: {r}");
        }
    }
    // The homography is biased by the translation, more so for longer steps.
    let pitch = |tau: f64| {
        cell("homography", "absolute")
            .into_iter()
            .filter(|r| {
                r["angle"] == "pitch"
                    && r["path"] == "sinusoidal"
                    && (r["sample_time_s"].as_f64().unwrap() - tau).abs() < 1e-9
            })
            .map(|r| r["mean_deg"].as_f64().unwrap())
            .next()
            .unwrap()
    };
    assert!(pitch(0.2) > 2.0 * pitch(0.02), "{} vs {}", pitch(0.2), pitch(0.02));
    // The two-view Cramér–Rao bound: given for every noisy cell, none without
    // noise. It bounds the variance under Gaussian pixel noise (subpixel; for
    // rounding the Gaussian of the same variance is not a lower bound), so no
    // unbiased estimator's mean of (error / bound σ)² is below 1: at the
    // bound, that mean over ~80 pairs scatters by ±0.16, so each cell must
    // stay above 0.5 and each estimator's mean over its cells above 0.9. The
    // corrected homography knows the speed and height, which the bound
    // (images only) does not.
    let mut per_algorithm: std::collections::BTreeMap<String, Vec<f64>> = Default::default();
    for r in &rows {
        let bound = r["bound_mean_deg"].as_f64();
        match r["precision"].as_str().unwrap() {
            "absolute" => assert!(bound.is_none(), "{r}"),
            prec => {
                let b = bound.unwrap_or_else(|| panic!("no bound: {r}"));
                assert!(b > 0.0 && b < 1.0, "{r}");
                if prec == "subpixel" && r["algorithm"] != "homography_corrected" {
                    let ratio = r["mse_over_bound"].as_f64().unwrap();
                    assert!(ratio >= 0.5, "below the bound: {r}");
                    per_algorithm.entry(r["algorithm"].as_str().unwrap().to_owned()).or_default().push(ratio);
                }
            }
        }
    }
    assert_eq!(per_algorithm.len(), 4, "{per_algorithm:?}");
    for (alg, v) in &per_algorithm {
        let mean = v.iter().sum::<f64>() / v.len() as f64;
        assert!(mean >= 0.9, "{alg}: mean (error / bound)² {mean} over {} cells", v.len());
    }
    assert!(stdout.contains("Cramér–Rao bound"), "{stdout}");
    // Noise costs accuracy.
    for r in cell("mlesac", "pixelized_noise") {
        assert!(r["mean_deg"].as_f64().unwrap() > 1e-4);
    }
    for f in [
        "fig5_8_roll_absolute.svg",
        "fig5_9_pitch_mean_vs_sample_time_absolute.svg",
        "fig5_13_roll_mean_vs_cpar_pixelized.svg",
        "paths.svg",
        "homography_correction.json",
    ] {
        let text = std::fs::read_to_string(out.join(f)).unwrap();
        assert!(text.len() > 500, "{f}");
    }
    // Deterministic: a second run prints the same tables (timings aside).
    let o2 = std::process::Command::new(env!("CARGO_BIN_EXE_saa-sim"))
        .args(["experiment", "rotation", "--quick"])
        .output()
        .unwrap();
    let strip = |s: &str| s.split("µs per estimate").next().unwrap_or("").to_owned();
    assert_eq!(strip(&stdout), strip(&String::from_utf8_lossy(&o2.stdout)));
}
