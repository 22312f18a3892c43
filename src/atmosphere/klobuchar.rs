//! Klobuchar broadcast ionosphere model for single-frequency GPS L1 users.
//!
//! Inputs: [`IonoParams`] (alpha, beta of subframe 4 page 18 or a RINEX header), the receiver's
//! geodetic latitude and longitude ([`Lla`], radians), the satellite's azimuth and elevation
//! (radians) and the GPS time of the measurement.
//! Outputs: the L1 ionospheric group delay in seconds (multiply by c for metres; the carrier
//! phase is advanced by the same amount).
//! Units: radians at the interface, semicircles inside (the model is defined in semicircles).
//! References: IS-GPS-200 20.3.3.5.2.5 and Figure 20-4 (the algorithm and its constants);
//! J. A. Klobuchar, "Ionospheric Time-Delay Algorithm for Single-Frequency GPS Users",
//! IEEE Trans. AES-23(3), 1987.

use crate::atmosphere::IonoParams;
use crate::frames::Lla;
use crate::time::GpsTime;
use std::f64::consts::PI;

/// Coefficients used until a broadcast set is decoded (subframe 4 page 18 arrives once every
/// 12.5 min): the broadcast values of 2004-01-01 that RTKLIB uses as its default
/// (`ion_default` in rtkcmn.c). A typical mid-latitude set removes about half the delay of a
/// day near solar minimum, where no correction removes none.
pub const DEFAULT_KLOBUCHAR: IonoParams = IonoParams {
    alpha: [0.1118e-07, -0.7451e-08, -0.5961e-07, 0.1192e-06],
    beta: [0.1167e+06, -0.2294e+06, -0.1311e+06, 0.1049e+07],
};

/// Night-time constant vertical delay DC, s (IS-GPS-200 Figure 20-4).
const NIGHT_DELAY_S: f64 = 5.0e-9;
/// Phase of the cosine: local time of the maximum delay, s (14:00 local, Figure 20-4).
const PEAK_LOCAL_TIME_S: f64 = 50_400.0;
/// Minimum period of the cosine, s (Figure 20-4).
const MIN_PERIOD_S: f64 = 72_000.0;
/// Latitude limit of the ionospheric pierce point, semicircles (Figure 20-4).
const MAX_IPP_LAT_SC: f64 = 0.416;
/// Geomagnetic pole: latitude term 0.064 and longitude 1.617 semicircles (Figure 20-4).
const GEOMAG_POLE_LAT_FACTOR: f64 = 0.064;
const GEOMAG_POLE_LON_SC: f64 = 1.617;
/// Seconds of local time per semicircle of longitude (4.32e4, Figure 20-4).
const SECONDS_PER_SEMICIRCLE: f64 = 4.32e4;
const SECONDS_PER_DAY: f64 = 86_400.0;

/// L1 C/A ionospheric delay in seconds (IS-GPS-200 20.3.3.5.2.5, Figure 20-4).
///
/// `receiver` latitude and longitude are used (height is ignored, as in the ICD model);
/// `azimuth_rad` is clockwise from north, `elevation_rad` above the local horizon (negative
/// elevations are treated as 0). `t` is GPS time; only its time of day enters the model.
pub fn delay_s(
    iono: &IonoParams,
    receiver: &Lla,
    azimuth_rad: f64,
    elevation_rad: f64,
    t: GpsTime,
) -> f64 {
    let phi_u = receiver.lat_rad / PI;
    let lam_u = receiver.lon_rad / PI;
    let el_sc = elevation_rad.max(0.0) / PI;
    // Earth-centred angle between user and pierce point, semicircles.
    let psi = 0.0137 / (el_sc + 0.11) - 0.022;
    let phi_i = (phi_u + psi * azimuth_rad.cos()).clamp(-MAX_IPP_LAT_SC, MAX_IPP_LAT_SC);
    let lam_i = lam_u + psi * azimuth_rad.sin() / (phi_i * PI).cos();
    let phi_m = phi_i + GEOMAG_POLE_LAT_FACTOR * ((lam_i - GEOMAG_POLE_LON_SC) * PI).cos();
    let local_time_s = (SECONDS_PER_SEMICIRCLE * lam_i + t.tow_s()).rem_euclid(SECONDS_PER_DAY);
    let obliquity = 1.0 + 16.0 * (0.53 - el_sc).powi(3);
    let poly = |c: &[f64; 4]| c[0] + phi_m * (c[1] + phi_m * (c[2] + phi_m * c[3]));
    let amplitude_s = poly(&iono.alpha).max(0.0);
    let period_s = poly(&iono.beta).max(MIN_PERIOD_S);
    let x = 2.0 * PI * (local_time_s - PEAK_LOCAL_TIME_S) / period_s;
    if x.abs() < 1.57 {
        let x2 = x * x;
        obliquity * (NIGHT_DELAY_S + amplitude_s * (1.0 - x2 / 2.0 + x2 * x2 / 24.0))
    } else {
        obliquity * NIGHT_DELAY_S
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The coefficients of the brdc0010.22n header (2022-01-01).
    fn brdc_iono() -> IonoParams {
        IonoParams {
            alpha: [0.1211e-07, -0.7451e-08, -0.5960e-07, 0.1192e-06],
            beta: [0.1167e+06, -0.2458e+06, -0.6554e+05, 0.1114e+07],
        }
    }

    /// Independent hand calculation (written out step by step in double precision, following
    /// Figure 20-4 line by line, outside this code base) for Tokyo (35.681298 N,
    /// 139.766247 E), azimuth 210 deg, elevation 30 deg, GPS TOW 518400 + 18123 s:
    /// E = 0.1666667 sc, psi = 0.02751807 sc, phi_i = 0.1743981 sc, lambda_i = 0.7603608 sc,
    /// phi_m = 0.1167801 sc, t = 50970.587 s, F = 1.7674246, AMP = 1.0616909e-8 s,
    /// PER = 88875.802 s, x = 0.04033839 rad, T_iono = 2.7586444e-8 s (8.2702 m).
    #[test]
    fn daytime_matches_hand_calculation() {
        const EXPECTED_S: f64 = 2.758_644_444_764_378_6e-8;
        let rx = Lla::from_deg(35.681298, 139.766247, 10.0);
        let t = GpsTime::new(2190, 518_400.0 + 18_123.0);
        let d = delay_s(
            &brdc_iono(),
            &rx,
            210f64.to_radians(),
            30f64.to_radians(),
            t,
        );
        assert!((d - EXPECTED_S).abs() < 1e-15, "delay {d} s");
    }

    /// Published worked value: Orekit's `KlobucharModelTest.compareExpectedValue` (Apache-2.0;
    /// the classic example of the ICD algorithm): alpha = (3.82e-8, 1.49e-8, -1.79e-7, 0),
    /// beta = (1.43e5, 0, -3.28e5, 1.13e5), receiver 40 N 100 W, elevation 20 deg, azimuth
    /// 210 deg, 20:45:00 -> 23.784 m (+- 0.001 m). Only the time of day enters the model.
    #[test]
    fn matches_published_worked_example() {
        const PUBLISHED_M: f64 = 23.784;
        const TOLERANCE_M: f64 = 0.001;
        let iono = IonoParams {
            alpha: [0.3820e-07, 0.1490e-07, -0.1790e-06, 0.0],
            beta: [0.1430e+06, 0.0, -0.3280e+06, 0.1130e+06],
        };
        let rx = Lla::from_deg(40.0, -100.0, 0.0);
        let t = GpsTime::new(1042, 20.0 * 3600.0 + 45.0 * 60.0);
        let d_m = delay_s(&iono, &rx, 210f64.to_radians(), 20f64.to_radians(), t)
            * crate::units::SPEED_OF_LIGHT_M_S;
        assert!((d_m - PUBLISHED_M).abs() < TOLERANCE_M, "delay {d_m} m");
    }

    /// At night (|x| >= 1.57) the delay is the obliquity factor times 5 ns: zenith gives
    /// F = 1 + 16 (0.53 - 0.5)^3 = 1.000432.
    #[test]
    fn night_is_constant_times_obliquity() {
        let rx = Lla::from_deg(35.681298, 139.766247, 10.0);
        let t = GpsTime::new(2190, 518_400.0 + 60_000.0);
        let d = delay_s(&brdc_iono(), &rx, 0.0, 90f64.to_radians(), t);
        let f = 1.0 + 16.0 * 0.03f64.powi(3);
        assert!((d - f * 5e-9).abs() < 1e-18, "delay {d} s");
    }

    /// The slant delay grows as the elevation falls (obliquity factor), here by about 3x
    /// from zenith to 5 deg.
    #[test]
    fn low_elevation_delay_is_larger() {
        let rx = Lla::from_deg(35.0, 139.0, 0.0);
        let t = GpsTime::new(2190, 518_400.0 + 5.0 * 3600.0);
        let zen = delay_s(&brdc_iono(), &rx, 0.0, 90f64.to_radians(), t);
        let low = delay_s(&brdc_iono(), &rx, 0.0, 5f64.to_radians(), t);
        assert!(
            low > 2.5 * zen && low < 3.5 * zen,
            "zenith {zen}, low {low}"
        );
    }
}
