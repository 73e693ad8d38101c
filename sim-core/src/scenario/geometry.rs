//! From encounter geometry (time to CPA, miss distances, intruder speed and
//! track or bearing) to the intruder's initial state, assuming both aircraft
//! fly straight at constant velocity until the CPA.

use super::EncounterConfig;
use nalgebra::{Vector2, Vector3};

/// The intruder's state at t = 0 in the scenario's NED frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IntruderStart {
    pub position_ned_m: Vector3<f64>,
    pub velocity_ned_mps: Vector3<f64>,
}

fn wrap_deg(a: f64) -> f64 {
    (a + 180.0).rem_euclid(360.0) - 180.0
}

fn horizontal(v: Vector3<f64>) -> Vector2<f64> {
    Vector2::new(v.x, v.y)
}

/// Start state for a given intruder track (degrees true).
fn start_for_track(
    own_pos_ned_m: Vector3<f64>,
    own_vel_ned_mps: Vector3<f64>,
    own_heading_deg: f64,
    e: &EncounterConfig,
    track_deg: f64,
) -> IntruderStart {
    let (s, c) = track_deg.to_radians().sin_cos();
    let v_int = Vector3::new(e.speed_mps * c, e.speed_mps * s, -e.vertical_speed_mps);
    let v_rel = v_int - own_vel_ned_mps;
    let v_rel_h = horizontal(v_rel);

    // Miss direction: perpendicular to the horizontal relative velocity, signed
    // so that positive passes on the own right (or ahead, if that is ambiguous).
    let (hs, hc) = own_heading_deg.to_radians().sin_cos();
    let right = Vector2::new(-hs, hc);
    let ahead = Vector2::new(hc, hs);
    let mut n = match v_rel_h.try_normalize(1e-9) {
        Some(u) => Vector2::new(-u.y, u.x),
        None => right,
    };
    let side = n.dot(&right);
    if side < -1e-9 || (side.abs() <= 1e-9 && n.dot(&ahead) < 0.0) {
        n = -n;
    }
    let miss_h = n * e.horizontal_miss_m;
    let r_cpa = Vector3::new(miss_h.x, miss_h.y, -e.vertical_miss_m);
    let r0 = r_cpa - v_rel * e.time_to_cpa_s;
    IntruderStart { position_ned_m: own_pos_ned_m + r0, velocity_ned_mps: v_int }
}

/// Solves the encounter geometry. Errors are messages about the encounter table.
pub fn encounter_start(
    own_pos_ned_m: Vector3<f64>,
    own_vel_ned_mps: Vector3<f64>,
    own_heading_deg: f64,
    e: &EncounterConfig,
) -> Result<IntruderStart, String> {
    if let Some(track) = e.track_deg {
        return Ok(start_for_track(own_pos_ned_m, own_vel_ned_mps, own_heading_deg, e, track));
    }
    if let Some(rel) = e.relative_track_deg {
        return Ok(start_for_track(own_pos_ned_m, own_vel_ned_mps, own_heading_deg, e, own_heading_deg + rel));
    }
    let Some(bearing) = e.bearing_deg else {
        return Err("give exactly one of track_deg, relative_track_deg, bearing_deg".into());
    };
    // Solve for the track that puts the intruder at the wanted relative bearing
    // at t = 0: scan for sign changes of the bearing error, refine by bisection,
    // keep the solution with the highest closing speed.
    let bearing_error = |track: f64| {
        let st = start_for_track(own_pos_ned_m, own_vel_ned_mps, own_heading_deg, e, track);
        let r = st.position_ned_m - own_pos_ned_m;
        let seen = r.y.atan2(r.x).to_degrees() - own_heading_deg;
        (wrap_deg(seen - bearing), st)
    };
    let closing = |st: &IntruderStart| {
        let r = st.position_ned_m - own_pos_ned_m;
        -(r.dot(&(st.velocity_ned_mps - own_vel_ned_mps))) / r.norm().max(1e-9)
    };
    let mut best: Option<IntruderStart> = None;
    let step = 0.25;
    let mut a = 0.0;
    let (mut ea, _) = bearing_error(a);
    while a < 360.0 {
        let b = a + step;
        let (eb, _) = bearing_error(b);
        // A genuine root, not the ±180° wrap discontinuity.
        if ea.signum() != eb.signum() && (ea - eb).abs() < 90.0 {
            let (mut lo, mut hi, mut elo) = (a, b, ea);
            for _ in 0..60 {
                let mid = 0.5 * (lo + hi);
                let (em, _) = bearing_error(mid);
                if em.signum() == elo.signum() {
                    lo = mid;
                    elo = em;
                } else {
                    hi = mid;
                }
            }
            let (err, st) = bearing_error(0.5 * (lo + hi));
            if err.abs() < 1e-6 && closing(&st) > 0.0 && best.as_ref().is_none_or(|b| closing(&st) > closing(b)) {
                best = Some(st);
            }
        }
        a = b;
        ea = eb;
    }
    best.ok_or_else(|| {
        format!(
            "no intruder track at {} m/s reaches the CPA in {} s from a relative bearing of {bearing}° (too slow to catch up?)",
            e.speed_mps, e.time_to_cpa_s
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn enc() -> EncounterConfig {
        EncounterConfig {
            time_to_cpa_s: 40.0,
            horizontal_miss_m: 0.0,
            vertical_miss_m: 0.0,
            speed_mps: 70.0,
            vertical_speed_mps: 0.0,
            track_deg: None,
            relative_track_deg: Some(180.0),
            bearing_deg: None,
        }
    }

    /// Propagates both straight to the CPA and measures the miss.
    fn miss_at_cpa(st: &IntruderStart, own_vel: Vector3<f64>, t: f64) -> Vector3<f64> {
        st.position_ned_m + st.velocity_ned_mps * t - own_vel * t
    }

    #[test]
    fn head_on_starts_ahead_at_closing_speed_times_tcpa() {
        let own_v = Vector3::new(30.0, 0.0, 0.0);
        let st = encounter_start(Vector3::zeros(), own_v, 0.0, &enc()).unwrap();
        assert!((st.position_ned_m - Vector3::new(4000.0, 0.0, 0.0)).norm() < 1e-9);
        assert!((st.velocity_ned_mps - Vector3::new(-70.0, 0.0, 0.0)).norm() < 1e-9);
    }

    #[test]
    fn miss_distances_and_sign_conventions() {
        let own_v = Vector3::new(0.0, 25.0, 0.0); // heading east
        let mut e = enc();
        e.relative_track_deg = Some(90.0); // crossing from the own left
        e.horizontal_miss_m = 150.0;
        e.vertical_miss_m = 50.0;
        e.vertical_speed_mps = 2.0;
        let st = encounter_start(Vector3::new(10.0, 20.0, -1000.0), own_v, 90.0, &e).unwrap();
        let r = miss_at_cpa(&st, own_v, 40.0) - Vector3::new(10.0, 20.0, -1000.0);
        assert!((r.xy().norm() - 150.0).abs() < 1e-6, "{r:?}");
        assert!((-r.z - 50.0).abs() < 1e-9);
        // At the CPA the horizontal relative position is perpendicular to the relative velocity.
        let v_rel = st.velocity_ned_mps - own_v;
        assert!(r.xy().dot(&v_rel.xy()).abs() < 1e-6);
        // Own heading east: its right is south, and a positive miss passes on that side.
        assert!(r.xy().dot(&Vector2::new(-1.0, 0.0)) > 10.0, "{r:?}");
    }

    #[test]
    fn bearing_is_solved_for() {
        let own_v = Vector3::new(30.0, 0.0, 0.0);
        let mut e = enc();
        e.relative_track_deg = None;
        e.bearing_deg = Some(45.0);
        let st = encounter_start(Vector3::zeros(), own_v, 0.0, &e).unwrap();
        let r = st.position_ned_m;
        assert!((r.y.atan2(r.x).to_degrees() - 45.0).abs() < 1e-6);
        assert!(miss_at_cpa(&st, own_v, 40.0).norm() < 1e-6, "collision course");
        // An overtaken slow intruder behind us cannot reach us.
        e.bearing_deg = Some(180.0);
        e.speed_mps = 10.0;
        assert!(encounter_start(Vector3::zeros(), own_v, 0.0, &e).is_err());
    }
}
