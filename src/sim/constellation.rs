//! Satellite constellations for the simulator: the nominal 24-slot GPS constellation with
//! synthetic broadcast ephemerides, or the records of a RINEX navigation file.
//!
//! Inputs: a GPS time (the scenario start), for RINEX an [`EphemerisStore`] already read.
//! Outputs: one [`Ephemeris`] per PRN valid at that time, plus ionosphere coefficients.
//! Units: SI (s, m, rad); the slot table is in degrees at the edge.
//!
//! The nominal constellation is the baseline 24-slot constellation of the GPS SPS Performance
//! Standard (Table 3.1-1 of the 2008 edition, Table 3-1 of the 2001 edition): six planes
//! A-F, RAAN and argument of latitude per slot at the defined epoch 1993-07-01 00:00:00 UTC
//! (Greenwich hour angle 18 h 36 min 14.4 s), inclination 55 deg. Slots are given PRN 1-24 in
//! table order (A1 = PRN 1, A2 = PRN 2, ..., F4 = PRN 24).
//!
//! Propagation: each satellite keeps a repeating ground track, i.e. its mean motion is
//! `n = 2 (omega_e - Omega_dot)` (two revolutions while the node turns once relative to the
//! Earth), which keeps the slot geometry of the table valid at any later date. Every broadcast
//! field is rounded to its LNAV scale factor (IS-GPS-200 Table 20-III) so that a receiver
//! decoding the simulated navigation message computes exactly the orbits the simulator used.
//! Small eccentricities and clock terms are set per PRN (deterministically) so that the
//! relativistic correction, the clock polynomial and TGD are all exercised.
//!
//! References: GPS SPS Performance Standard (2001, 2008, 2020 editions), section 3.1;
//! IS-GPS-200 Table 20-III (scale factors), Table 20-IV (orbit model), 20.3.3.3.3 (clock).

use crate::frames::{GM_EARTH_M3_S2, OMEGA_EARTH_RAD_S};
use crate::navdata::{Ephemeris, EphemerisStore, IonoParams};
use crate::signal::Prn;
use crate::time::{CalendarTime, GpsTime, SECONDS_PER_WEEK};
use std::f64::consts::PI;

/// Baseline 24-slot constellation: (slot, RAAN deg, argument of latitude deg) at the defined
/// epoch (GPS SPS Performance Standard, Table 3.1-1 / Table 3-1).
pub const SLOT_TABLE: [(&str, f64, f64); 24] = [
    ("A1", 272.847, 268.126),
    ("A2", 272.847, 161.786),
    ("A3", 272.847, 11.676),
    ("A4", 272.847, 41.806),
    ("B1", 332.847, 80.956),
    ("B2", 332.847, 173.336),
    ("B3", 332.847, 309.976),
    ("B4", 332.847, 204.376),
    ("C1", 32.847, 111.876),
    ("C2", 32.847, 11.796),
    ("C3", 32.847, 339.666),
    ("C4", 32.847, 241.556),
    ("D1", 92.847, 135.226),
    ("D2", 92.847, 265.446),
    ("D3", 92.847, 35.156),
    ("D4", 92.847, 167.356),
    ("E1", 152.847, 197.046),
    ("E2", 152.847, 302.596),
    ("E3", 152.847, 66.066),
    ("E4", 152.847, 333.686),
    ("F1", 212.847, 238.886),
    ("F2", 212.847, 345.226),
    ("F3", 212.847, 105.206),
    ("F4", 212.847, 135.346),
];

/// Inclination of the nominal orbits, deg (SPS PS section 3.1: 55 deg).
pub const NOMINAL_INCLINATION_DEG: f64 = 55.0;
/// Greenwich hour angle at the slot-table epoch: 18 h 36 min 14.4 s, in degrees.
const GHA_AT_EPOCH_DEG: f64 = (18.0 + 36.0 / 60.0 + 14.4 / 3600.0) * 15.0;
/// GPS - UTC at the slot-table epoch 1993-07-01 (the leap second of 1993-06-30 made it 9 s).
const LEAP_SECONDS_AT_EPOCH: i32 = 9;
/// Rate of right ascension of the nominal orbits, rad/s (a typical broadcast value).
const NOMINAL_OMEGA_DOT_RAD_S: f64 = -8.0e-9;
/// Spacing of the synthetic reference times toe/toc, s (2 h, as the control segment uploads).
const TOE_SPACING_S: f64 = 7200.0;

/// Typical Klobuchar coefficients used with the nominal constellation (the header of the IGS
/// broadcast file brdc0010.22n, 2022-01-01), SI units (IS-GPS-200 20.3.3.5.1.7).
pub const NOMINAL_IONO: IonoParams = IonoParams {
    alpha: [0.1211e-07, -0.7451e-08, -0.5960e-07, 0.1192e-06],
    beta: [0.1167e+06, -0.2458e+06, -0.6554e+05, 0.1114e+07],
};

/// Round `value` to a multiple of `lsb` (LNAV quantisation, IS-GPS-200 Table 20-III).
fn quantise(value: f64, lsb: f64) -> f64 {
    (value / lsb).round() * lsb
}

/// 2^k as f64.
fn pow2(k: i32) -> f64 {
    2f64.powi(k)
}

/// Deterministic value in [-1, 1) from a PRN and a salt (a splitmix64 hash), for the
/// per-satellite clock terms and eccentricities of the synthetic constellation.
fn prn_unit(prn: u8, salt: u64) -> f64 {
    let mut z = (prn as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ salt;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    (z >> 11) as f64 / (1u64 << 52) as f64 - 1.0
}

/// The GPS time of the slot-table epoch (1993-07-01 00:00:00 UTC).
pub fn slot_table_epoch() -> GpsTime {
    GpsTime::from_utc(
        CalendarTime::new(1993, 7, 1, 0, 0, 0.0),
        LEAP_SECONDS_AT_EPOCH,
    )
}

/// The reference time (toe = toc) used for the synthetic ephemerides around `t`: the nearest
/// 2-hour boundary of the week (a multiple of 16 s, as LNAV requires).
pub fn nominal_toe(t: GpsTime) -> GpsTime {
    let toe_tow = (t.tow_s() / TOE_SPACING_S).round() * TOE_SPACING_S;
    let toe_tow = toe_tow.min(SECONDS_PER_WEEK - TOE_SPACING_S);
    GpsTime::new(t.week(), toe_tow)
}

/// Synthetic broadcast ephemerides of the 24 nominal slots, with reference time
/// [`nominal_toe`]`(t)`. All fields are representable in LNAV (rounded to Table 20-III).
pub fn nominal_ephemerides(t: GpsTime) -> Vec<Ephemeris> {
    let toe = nominal_toe(t);
    let epoch = slot_table_epoch();
    let dt_s = toe.seconds_since(epoch);
    // Scale factors, IS-GPS-200 Table 20-III (semicircle quantities converted to radians).
    let sc = PI;
    let lsb_sqrt_a = pow2(-19);
    let lsb_e = pow2(-33);
    let lsb_angle = pow2(-31) * sc;
    let lsb_rate = pow2(-43) * sc;
    let lsb_af0 = pow2(-31);
    let lsb_af1 = pow2(-43);
    let lsb_tgd = pow2(-31);
    let omega_dot = quantise(NOMINAL_OMEGA_DOT_RAD_S, lsb_rate);
    // Repeating ground track: two revolutions per turn of the node relative to the Earth.
    let n_target = 2.0 * (OMEGA_EARTH_RAD_S - omega_dot);
    let a_target = (GM_EARTH_M3_S2 / (n_target * n_target)).cbrt();
    let sqrt_a = quantise(a_target.sqrt(), lsb_sqrt_a);
    let n0 = (GM_EARTH_M3_S2 / sqrt_a.powi(6)).sqrt();
    let delta_n = quantise(n_target - n0, lsb_rate);
    let n = n0 + delta_n;
    let iode = ((toe.tow_s() / TOE_SPACING_S) as u16) % 256;
    SLOT_TABLE
        .iter()
        .enumerate()
        .map(|(i, &(_, raan_deg, u_deg))| {
            let prn = (i + 1) as u8;
            let e = quantise(0.004 + 0.004 * prn_unit(prn, 1).abs(), lsb_e);
            let omega = quantise(PI * prn_unit(prn, 2), lsb_angle);
            // Mean argument of latitude and longitude of the node at toe.
            let u_mean = u_deg.to_radians() + n * dt_s;
            let m0 = quantise((u_mean - omega + PI).rem_euclid(2.0 * PI) - PI, lsb_angle);
            let node_lon =
                (raan_deg - GHA_AT_EPOCH_DEG).to_radians() + (omega_dot - OMEGA_EARTH_RAD_S) * dt_s;
            // Broadcast Omega0: longitude of the node at toe plus omega_e * toe (Table 20-IV).
            let omega0_raw = node_lon + OMEGA_EARTH_RAD_S * toe.tow_s();
            let omega0 = quantise((omega0_raw + PI).rem_euclid(2.0 * PI) - PI, lsb_angle);
            Ephemeris {
                prn: Prn(prn),
                week: toe.week(),
                toe_s: toe.tow_s(),
                toc_s: toe.tow_s(),
                af0_s: quantise(2.0e-4 * prn_unit(prn, 3), lsb_af0),
                af1_s_s: quantise(5.0e-12 * prn_unit(prn, 4), lsb_af1),
                af2_s_s2: 0.0,
                tgd_s: quantise(-5.0e-9 - 5.0e-9 * prn_unit(prn, 5).abs(), lsb_tgd),
                iode,
                iodc: iode,
                sqrt_a_m: sqrt_a,
                e,
                i0_rad: quantise(NOMINAL_INCLINATION_DEG.to_radians(), lsb_angle),
                omega0_rad: omega0,
                omega_rad: omega,
                m0_rad: m0,
                delta_n_rad_s: delta_n,
                omega_dot_rad_s: omega_dot,
                idot_rad_s: 0.0,
                cuc_rad: 0.0,
                cus_rad: 0.0,
                crc_m: 0.0,
                crs_m: 0.0,
                cic_rad: 0.0,
                cis_rad: 0.0,
                health: 0,
                ura_index: 0,
                fit_interval_flag: 0,
            }
        })
        .collect()
}

/// The record of every PRN in `store` for time `t`, in PRN order: the nearest toe within the
/// fit interval (plus one minute, as `EphemerisStore::best`), whatever its health. An
/// unhealthy satellite (e.g. health 63) is kept with its health, so the simulator broadcasts
/// it as the real satellite did; a healthy record is preferred when both are in force.
pub fn ephemerides_at(store: &EphemerisStore, t: GpsTime) -> Vec<Ephemeris> {
    store
        .prns()
        .filter_map(|p| {
            store.best(p, t).copied().or_else(|| {
                store
                    .iter()
                    .filter(|e| e.prn == p && e.tk_s(t).abs() <= e.fit_interval_s() / 2.0 + 60.0)
                    .min_by(|a, b| a.tk_s(t).abs().total_cmp(&b.tk_s(t).abs()))
                    .copied()
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frames::Lla;

    #[test]
    fn nominal_orbits_have_gps_period_and_radius() {
        let t = GpsTime::new(2190, 518_400.0);
        let ephs = nominal_ephemerides(t);
        assert_eq!(ephs.len(), 24);
        for e in &ephs {
            let a = e.sqrt_a_m * e.sqrt_a_m;
            // SPS PS: semi-major axis 26 559.7 km +- 50 km.
            assert!((a - 26_559_700.0).abs() < 50_000.0, "a = {a}");
            let p = e.sat_state(t).position.xyz_m.norm();
            assert!((p - a).abs() < 0.02 * a);
        }
    }

    #[test]
    fn ground_track_repeats_after_a_sidereal_day() {
        // Repeating ground track: the ECEF position one node-relative day later is the same.
        let t = GpsTime::new(2190, 518_400.0);
        let e = nominal_ephemerides(t)[0];
        let day = 2.0 * PI / (OMEGA_EARTH_RAD_S - e.omega_dot_rad_s);
        let p0 = e.sat_state(t).position;
        let p1 = e.sat_state(t.add_seconds(day)).position;
        assert!(p0.distance_m(&p1) < 2_000.0, "{}", p0.distance_m(&p1));
    }

    #[test]
    fn enough_satellites_visible_anywhere() {
        let t = GpsTime::new(2300, 345_600.0);
        let ephs = nominal_ephemerides(t);
        for (lat, lon) in [(0.0, 0.0), (45.0, 10.0), (-33.9, 151.2), (70.0, -100.0)] {
            let rx = Lla::from_deg(lat, lon, 0.0).to_ecef();
            let visible = ephs
                .iter()
                .filter(|e| rx.azimuth_elevation(&e.sat_state(t).position).1 > 5f64.to_radians())
                .count();
            assert!(visible >= 6, "{lat},{lon}: {visible}");
        }
    }

    #[test]
    fn fields_are_lnav_representable() {
        let e = nominal_ephemerides(GpsTime::new(2190, 1000.0))[5];
        let is_multiple = |v: f64, lsb: f64| ((v / lsb) - (v / lsb).round()).abs() < 1e-6;
        assert!(is_multiple(e.sqrt_a_m, pow2(-19)));
        assert!(is_multiple(e.e, pow2(-33)));
        assert!(is_multiple(e.m0_rad, pow2(-31) * PI));
        assert!(is_multiple(e.omega0_rad, pow2(-31) * PI));
        assert!(is_multiple(e.delta_n_rad_s, pow2(-43) * PI));
        assert!(is_multiple(e.af0_s, pow2(-31)));
        assert!(is_multiple(e.toe_s, 16.0));
    }
}
