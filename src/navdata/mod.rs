//! Navigation data: LNAV message fields, ephemerides, satellite states, ionosphere
//! coefficients and UTC (the Klobuchar model itself is in [`crate::atmosphere`]).
//!
//! Inputs: decoded LNAV subframes (from tracking or the golden vectors), RINEX navigation
//! records, or simulator truth. Outputs: [`Ephemeris`] records in SI units, satellite states
//! through the [`OrbitSource`] trait that PVT, RTK and the simulator all take.
//! Units: seconds, metres, radians (semicircles are converted at the LNAV/RINEX door).
//! References: IS-GPS-200 section 20.3 (LNAV), Table 20-IV (orbit equations), 20.3.3.5.2.4
//! (GPS-UTC offset).

pub mod almanac;
pub mod ephemeris;
pub mod lnav;

/// The Klobuchar model and its coefficients live in the atmosphere room; these paths remain.
pub use crate::atmosphere::{klobuchar, IonoParams};

pub use almanac::Almanac;
pub use ephemeris::{
    ura_index_from_m, ura_m_from_index, Ephemeris, EphemerisStore, OrbitSource, SatState,
};

use crate::time::GpsTime;

/// UTC parameters of subframe 4 page 18 (IS-GPS-200 20.3.3.5.1.6), SI units.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct UtcParams {
    /// Constant term A0, s.
    pub a0_s: f64,
    /// First-order term A1, s/s.
    pub a1_s_s: f64,
    /// Reference time of week t_ot, s.
    pub tot_s: f64,
    /// Reference week WN_t (as broadcast, 8 bits).
    pub wnt: u16,
    /// Current leap-second count delta t_LS, s.
    pub delta_t_ls_s: i32,
    /// Week of the future leap-second event WN_LSF (8 bits).
    pub wn_lsf: u16,
    /// Day number of that event DN (1-7).
    pub dn: u8,
    /// Leap-second count after the event delta t_LSF, s.
    pub delta_t_lsf_s: i32,
}

/// The full week nearest `reference` whose value modulo 256 is `week_8bit` (IS-GPS-200
/// 20.3.3.5.2.4: WN_t and WN_LSF are broadcast modulo 256).
pub fn resolve_week_8bit(week_8bit: u16, reference: GpsTime) -> i32 {
    let w = i32::from(week_8bit % 256);
    let base = reference.week() - reference.week().rem_euclid(256);
    [base - 256 + w, base + w, base + 256 + w]
        .into_iter()
        .min_by_key(|c| (c - reference.week()).abs())
        .unwrap_or(base + w)
}

impl UtcParams {
    /// Full week of the UTC reference time t_ot, nearest to `reference`.
    pub fn wnt_full(&self, reference: GpsTime) -> i32 {
        resolve_week_8bit(self.wnt, reference)
    }

    /// Full week of the leap-second event, nearest to `reference`.
    pub fn wn_lsf_full(&self, reference: GpsTime) -> i32 {
        resolve_week_8bit(self.wn_lsf, reference)
    }

    /// GPS time of the leap-second event: the end of day DN (1 = Sunday) of week WN_LSF
    /// (IS-GPS-200 20.3.3.5.2.4), with the 8-bit week resolved near `reference`.
    pub fn leap_event(&self, reference: GpsTime) -> GpsTime {
        GpsTime::new(self.wn_lsf_full(reference), f64::from(self.dn) * 86_400.0)
    }

    /// GPS minus UTC at GPS time `t`, s (IS-GPS-200 20.3.3.5.2.4): delta t_LS (or delta
    /// t_LSF once the leap-second event is past) + A0 + A1 (t - t_ot). UTC = GPS - this; during
    /// the inserted second itself UTC reads 23:59:60, which this offset does not express.
    pub fn gps_minus_utc_s(&self, t: GpsTime) -> f64 {
        let tot = GpsTime::new(self.wnt_full(t), self.tot_s);
        let leap = if t.seconds_since(self.leap_event(t)) >= 0.0 {
            self.delta_t_lsf_s
        } else {
            self.delta_t_ls_s
        };
        f64::from(leap) + self.a0_s + self.a1_s_s * t.seconds_since(tot)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The subframe 4 page 18 values broadcast on 2022-01-01 (golden vectors): 18 s plus
    /// A0 = 2.79 ns and A1 = 8e-15 s/s times (t - t_ot), t_ot = week 2191 + 147456 s.
    #[test]
    fn gps_minus_utc_2022() {
        let utc = UtcParams {
            a0_s: 2.793_967_723_846_435_5e-9,
            a1_s_s: 7.993_605_777_301_127e-15,
            tot_s: 147_456.0,
            wnt: 143,
            delta_t_ls_s: 18,
            wn_lsf: 137,
            dn: 7,
            delta_t_lsf_s: 18,
        };
        let t = GpsTime::new(2190, 518_400.0);
        let dt_s = -(604_800.0 + 147_456.0 - 518_400.0);
        let want = 18.0 + utc.a0_s + utc.a1_s_s * dt_s;
        assert!((utc.gps_minus_utc_s(t) - want).abs() < 1e-15);
        assert_eq!(utc.wnt_full(t), 2191);
        assert_eq!(utc.wn_lsf_full(t), 2185);
    }

    /// A scheduled leap second: 17 s before the end of day DN of week WN_LSF, 18 s after.
    #[test]
    fn leap_second_event_switches_the_count() {
        let utc = UtcParams {
            a0_s: 0.0,
            a1_s_s: 0.0,
            tot_s: 0.0,
            wnt: (1930 % 256) as u16,
            delta_t_ls_s: 17,
            wn_lsf: (1929 % 256) as u16,
            dn: 7,
            delta_t_lsf_s: 18,
        };
        let event = GpsTime::new(1930, 0.0);
        assert_eq!(utc.leap_event(event), event);
        assert_eq!(utc.gps_minus_utc_s(event.add_seconds(-1.0)), 17.0);
        assert_eq!(utc.gps_minus_utc_s(event.add_seconds(1.0)), 18.0);
    }
}
