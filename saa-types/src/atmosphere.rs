//! International Standard Atmosphere (troposphere), used by the flight
//! controller side to turn pressures into altitude and airspeed.

/// Sea-level standard pressure, Pa.
pub const P0_PA: f64 = 101_325.0;
/// Sea-level standard temperature, K.
pub const T0_K: f64 = 288.15;
/// Sea-level standard density, kg/m³.
pub const RHO0_KGM3: f64 = 1.225;
/// Temperature lapse rate, K/m.
pub const LAPSE_K_PER_M: f64 = 0.0065;
const EXPONENT: f64 = 5.255_877; // g0 / (R · L)

/// Pressure altitude above the 1013.25 hPa datum for a static pressure, m.
pub fn pressure_altitude_m(static_pa: f64) -> f64 {
    T0_K / LAPSE_K_PER_M * (1.0 - (static_pa / P0_PA).powf(1.0 / EXPONENT))
}

/// Static pressure at a pressure altitude, Pa (inverse of [`pressure_altitude_m`]).
pub fn pressure_at_altitude_pa(altitude_m: f64) -> f64 {
    P0_PA * (1.0 - LAPSE_K_PER_M * altitude_m / T0_K).powf(EXPONENT)
}

/// Calibrated airspeed from impact pressure q_c = p_total − p_static (subsonic, isentropic), m/s.
pub fn calibrated_airspeed_mps(impact_pa: f64) -> f64 {
    let a0 = 340.294; // sea-level speed of sound, m/s
    let q = impact_pa.max(0.0);
    a0 * (5.0 * ((q / P0_PA + 1.0).powf(2.0 / 7.0) - 1.0)).sqrt()
}

/// Impact pressure q_c for a Mach number at a static pressure (inverse of the above at altitude), Pa.
pub fn impact_pressure_pa(mach: f64, static_pa: f64) -> f64 {
    static_pa * ((1.0 + 0.2 * mach * mach).powf(3.5) - 1.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn altitude_and_pressure_are_inverse() {
        for h in [0.0, 500.0, 1000.0, 3000.0, 10_000.0] {
            let back = pressure_altitude_m(pressure_at_altitude_pa(h));
            assert!((back - h).abs() < 1e-6, "{h} -> {back}");
        }
        // ISA table value: 1000 m ↔ 89 875 Pa.
        assert!((pressure_at_altitude_pa(1000.0) - 89_875.0).abs() < 5.0);
    }

    #[test]
    fn calibrated_airspeed_at_sea_level_is_true_airspeed() {
        for v in [10.0, 30.0, 60.0] {
            let mach = v / 340.294;
            let cas = calibrated_airspeed_mps(impact_pressure_pa(mach, P0_PA));
            assert!((cas - v).abs() < 1e-6, "{v} -> {cas}");
        }
    }
}
