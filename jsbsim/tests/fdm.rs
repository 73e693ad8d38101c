//! The FFI against the real JSBSim library, with the project's own aircraft.

use jsbsim::{Error, Fdm, TrimMode, data};

const FT: f64 = 0.3048;
const KT: f64 = 0.514_444;

/// saa_uav trimmed straight and level at `airspeed_mps`, 1000 m, heading north.
fn trimmed_uav(airspeed_mps: f64) -> Fdm {
    let root = data::default_root().expect("embedded JSBSim data unpacks");
    let mut fdm = Fdm::with_model(&root, "saa_uav").expect("saa_uav loads");
    fdm.set_dt(1.0 / 120.0).unwrap();
    fdm.set_by_name("ic/lat-geod-deg", 47.5).unwrap();
    fdm.set_by_name("ic/long-gc-deg", 19.0).unwrap();
    fdm.set_by_name("ic/h-sl-ft", 1000.0 / FT).unwrap();
    fdm.set_by_name("ic/vt-kts", airspeed_mps / KT).unwrap();
    fdm.set_by_name("ic/psi-true-deg", 0.0).unwrap();
    fdm.run_ic().unwrap();
    fdm.set_by_name("propulsion/set-running", -1.0).unwrap();
    fdm.trim(TrimMode::Full).expect("saa_uav trims at cruise");
    fdm
}

fn run_for(fdm: &mut Fdm, seconds: f64) {
    let steps = (seconds * 120.0).round() as usize;
    for _ in 0..steps {
        assert!(fdm.run().unwrap());
    }
}

#[test]
fn trims_straight_and_level_across_the_cruise_range() {
    for airspeed in [22.0, 28.0, 35.0] {
        let mut fdm = trimmed_uav(airspeed);
        let throttle = fdm.get_by_name("fcs/throttle-cmd-norm").unwrap();
        assert!(throttle > 0.05 && throttle < 0.98, "throttle {throttle} at {airspeed} m/s");
        run_for(&mut fdm, 20.0);
        let h_m = fdm.get_by_name("position/h-sl-ft").unwrap() * FT;
        let v_mps = fdm.get_by_name("velocities/vt-fps").unwrap() * FT;
        let phi_deg = fdm.get_by_name("attitude/phi-deg").unwrap();
        assert!((h_m - 1000.0).abs() < 2.0, "altitude drifted to {h_m} m at {airspeed} m/s");
        assert!((v_mps - airspeed).abs() < 0.2, "airspeed drifted to {v_mps} m/s");
        assert!(phi_deg.abs() < 0.5, "bank drifted to {phi_deg} deg");
    }
}

#[test]
fn elevator_step_pitches_with_the_right_sign() {
    // Negative elevator = trailing edge up = nose up (JSBSim's convention).
    for (step, nose_up) in [(-0.1, true), (0.1, false)] {
        let mut fdm = trimmed_uav(28.0);
        let theta0 = fdm.get_by_name("attitude/theta-deg").unwrap();
        fdm.set_by_name("fcs/elevator-cmd-norm", step).unwrap();
        run_for(&mut fdm, 1.0);
        let q = fdm.get_by_name("velocities/q-rad_sec").unwrap();
        let dtheta = fdm.get_by_name("attitude/theta-deg").unwrap() - theta0;
        if nose_up {
            assert!(dtheta > 1.0 && q > 0.0, "elevator {step}: dtheta {dtheta} deg, q {q}");
        } else {
            assert!(dtheta < -1.0 && q < 0.0, "elevator {step}: dtheta {dtheta} deg, q {q}");
        }
    }
}

#[test]
fn a_bank_produces_a_turn() {
    let mut fdm = trimmed_uav(28.0);
    // Roll right with the ailerons, then hold the bank near 30 deg with a simple loop.
    let mut turned = false;
    for _ in 0..(120 * 20) {
        let phi = fdm.get_by_name("attitude/phi-rad").unwrap();
        let p = fdm.get_by_name("velocities/p-rad_sec").unwrap();
        let target = 30f64.to_radians();
        let aileron = (2.0 * (target - phi) - 0.3 * p).clamp(-1.0, 1.0);
        fdm.set_by_name("fcs/aileron-cmd-norm", aileron).unwrap();
        fdm.set_by_name("fcs/elevator-cmd-norm", -0.05).unwrap();
        assert!(fdm.run().unwrap());
        let psi_deg = fdm.get_by_name("attitude/psi-deg").unwrap();
        if psi_deg > 45.0 && psi_deg < 180.0 {
            turned = true;
            break;
        }
    }
    let phi_deg = fdm.get_by_name("attitude/phi-deg").unwrap();
    let r = fdm.get_by_name("velocities/r-rad_sec").unwrap();
    assert!(turned, "right bank did not turn the heading right by 45 deg in 20 s");
    assert!(phi_deg > 20.0 && r > 0.0, "bank {phi_deg} deg, yaw rate {r}");
}

#[test]
fn unknown_properties_are_errors_not_zeros() {
    let mut fdm = trimmed_uav(28.0);
    match fdm.get_by_name("velocities/no-such-thing") {
        Err(Error::UnknownProperty(name)) => assert_eq!(name, "velocities/no-such-thing"),
        other => panic!("expected UnknownProperty, got {other:?}"),
    }
    assert!(matches!(fdm.set_by_name("fcs/elevator-cmd-normm", 0.1), Err(Error::UnknownProperty(_))));
    assert!(fdm.has_property("fcs/elevator-cmd-norm").unwrap());
}

#[test]
fn read_only_properties_refuse_writes() {
    let mut fdm = trimmed_uav(28.0);
    let err = fdm.set_by_name("simulation/sim-time-sec", 5.0).unwrap_err();
    assert!(err.to_string().contains("cannot be written"), "{err}");
}

#[test]
fn handles_from_another_fdm_are_rejected() {
    let mut a = trimmed_uav(28.0);
    let b = trimmed_uav(28.0);
    let p = a.property("attitude/phi-rad").unwrap();
    assert!(a.get(p).is_ok());
    assert!(matches!(b.get(p), Err(Error::ForeignHandle)));
}

#[test]
fn bad_model_names_are_clean_errors() {
    let root = data::default_root().unwrap();
    for name in ["no_such_aircraft", "../escape", ""] {
        let err = Fdm::with_model(&root, name).unwrap_err();
        assert!(matches!(err, Error::ModelLoad { .. }), "{name}: {err}");
    }
}

#[test]
fn a_stock_aircraft_loads_and_trims_too() {
    let root = data::default_root().unwrap();
    let mut fdm = Fdm::with_model(&root, "c172x").unwrap();
    fdm.set_by_name("ic/h-sl-ft", 3000.0).unwrap();
    fdm.set_by_name("ic/vt-kts", 100.0).unwrap();
    fdm.run_ic().unwrap();
    fdm.set_by_name("propulsion/set-running", -1.0).unwrap();
    fdm.trim(TrimMode::Full).unwrap();
    run_for(&mut fdm, 5.0);
    let h_ft = fdm.get_by_name("position/h-sl-ft").unwrap();
    assert!((h_ft - 3000.0).abs() < 30.0, "c172x at {h_ft} ft");
}

#[test]
fn failed_trim_is_an_error_value() {
    // 8 m/s is far below the stall: the trim must fail, as a Result.
    let root = data::default_root().unwrap();
    let mut fdm = Fdm::with_model(&root, "saa_uav").unwrap();
    fdm.set_by_name("ic/h-sl-ft", 3000.0).unwrap();
    fdm.set_by_name("ic/vt-kts", 8.0 / KT).unwrap();
    fdm.run_ic().unwrap();
    let err = fdm.trim(TrimMode::Full).unwrap_err();
    assert!(matches!(err, Error::TrimFailed { .. }), "{err}");
    // The FDM stays usable after a C++ exception.
    assert!(fdm.get_by_name("attitude/phi-rad").is_ok());
}

#[test]
fn version_is_the_pinned_one() {
    assert_eq!(jsbsim::version(), "1.3.3");
    assert!(data::DATA_KEY.starts_with("1.3.3-"));
}
