//! Thesis 7.4 (Fig 7.6–7.9): with the camera's rotation increments the pitch
//! bias of the GPS/IMU attitude goes away. A short version of
//! `saa-sim experiment attitude`: 30 s of the sinusoidal path, the 752×480
//! camera at 25 Hz, GPS only against GPS + camera, on the same seed.

use sim_server::attitude_experiment::{AttitudeOptions, Mode, run_attitude_experiment};

#[test]
fn camera_increments_remove_the_pitch_bias_of_the_gps_imu_solution() {
    let tmp = tempfile::tempdir().unwrap();
    let opts = AttitudeOptions {
        duration_s: 30.0,
        rate_hz: 25.0,
        jobs: 2,
        modes: vec![Mode::GpsOnly, Mode::GpsAndCamera],
        ..AttitudeOptions::new(tmp.path().to_owned())
    };
    let report = run_attitude_experiment(&opts).unwrap();
    println!("{}", report.human());
    let (gps, both) = (&report.modes[0], &report.modes[1]);
    assert_eq!((gps.mode, both.mode), (Mode::GpsOnly, Mode::GpsAndCamera));
    assert!(both.camera_updates > 200, "{} camera increments", both.camera_updates);
    assert!(gps.pitch_mean_first_20s_deg.abs() > 0.15, "GPS/IMU pitch bias {:.3}°", gps.pitch_mean_first_20s_deg);
    assert!(
        both.pitch_mean_first_20s_deg.abs() < 0.5 * gps.pitch_mean_first_20s_deg.abs(),
        "with the camera {:.3}° against {:.3}°",
        both.pitch_mean_first_20s_deg,
        gps.pitch_mean_first_20s_deg
    );
    assert!(both.pitch.rms < gps.pitch.rms);
    for f in ["attitude_errors.json", "attitude_pitch_error.svg", "attitude_roll_error.svg", "attitude_yaw_error.svg"] {
        assert!(tmp.path().join(f).is_file(), "{f} missing");
    }
}
