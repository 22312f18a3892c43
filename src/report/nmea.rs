//! NMEA 0183 sentences (GGA, RMC, GSA, GSV; version 4.10 field layout, "GP" talker: GPS only)
//! from PVT solutions, a streaming writer and a checksum validator.
//!
//! Inputs: a [`PvtSolution`] (position, velocity, DOP, satellites used, RAIM status, per
//! satellite azimuth/elevation in its residuals), optionally the [`ObservationEpoch`] it came
//! from (C/N0 per satellite for GSV), and the GPS - UTC leap-second count.
//! Outputs: ASCII sentences `$GPxxx,...*hh` terminated by CR LF.
//! Units: UTC `hhmmss.ss`; latitude `ddmm.mmmmm`, longitude `dddmm.mmmmm`; altitude in metres;
//! speed over ground in knots (1 kn = 1852 m / 3600 s); course over ground in degrees true
//! (clockwise from north); elevation/azimuth in whole degrees; SNR field = C/N0 in dB-Hz.
//!
//! Choices the standard leaves to the receiver:
//! - **Altitude**: the geoid is not modelled. GGA's altitude field holds the WGS-84 ellipsoidal
//!   height and the geoid separation field is written as `0.0`, which keeps the GGA identity
//!   ellipsoidal height = altitude + separation true. Readers that assume mean-sea-level
//!   altitude will be off by the local geoid undulation (tens of metres).
//! - **Integrity** (RAIM, from [`RaimStatus`]): RMC navigational status (4.10 field 13) is
//!   `S` safe (test passed), `C` caution (a satellite was excluded), `U` unsafe (test failed),
//!   `V` not valid (fewer than 5 satellites: no test). A fix that is not valid (a failed or
//!   unavailable test, or a horizontal protection level above the alert limit, see
//!   [`crate::pvt::integrity`]) sets GGA quality 0 (6 when the receiver reports dead
//!   reckoning), RMC status `V` / mode `N` and GSA fix type 1, because it must not be trusted.
//! - Course over ground is written whenever a velocity exists (also when nearly static, where
//!   it is noise); speed and course are empty fields without a velocity.
//! - The UTC time is the solution's GPS time minus the integer leap-second count, rounded to
//!   centiseconds; during an inserted leap second (23:59:60) the time reads as 00:00:00.
//!
//! References: NMEA 0183 version 4.10 (2012), sentences GGA, RMC, GSA, GSV; checksum = XOR of
//! all characters between `$` and `*`, two upper-case hex digits; at most 82 characters per
//! sentence including `$` and CR LF (NMEA 0183 section 5.3). GPS system ID 1 and L1 C/A signal
//! ID 1 (NMEA 4.10 Table 19/20). Leap seconds: IS-GPS-200 20.3.3.5.2.4.

use crate::frames::{Ecef, Position, Vector};
use crate::observables::ObservationEpoch;
use crate::pvt::{PvtSolution, RaimStatus};
use crate::signal::Prn;
use crate::time::GpsTime;
use std::fmt::Write as _;
use std::io::{self, Write};
use thiserror::Error;

/// Metres per second in one knot (1 international nautical mile = 1852 m, per hour).
pub const M_S_PER_KNOT: f64 = 1852.0 / 3600.0;
/// Longest sentence the standard allows, including `$` and CR LF (NMEA 0183 5.3).
pub const MAX_SENTENCE_LEN: usize = 82;
/// Satellites per GSV sentence (NMEA 0183 GSV).
pub const GSV_SATS_PER_SENTENCE: usize = 4;
/// Satellite IDs per GSA sentence (NMEA 0183 GSA).
pub const GSA_SATS_PER_SENTENCE: usize = 12;
/// NMEA 4.10 GNSS system ID of GPS (GSA field 18).
pub const SYSTEM_ID_GPS: u8 = 1;
/// NMEA 4.10 signal ID of GPS L1 C/A (GSV last field).
pub const SIGNAL_ID_GPS_L1CA: u8 = 1;

/// A sentence that fails validation.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum NmeaError {
    #[error("NMEA sentence {sentence:?}: expected it to start with '$'")]
    NoStart { sentence: String },
    #[error("NMEA sentence {sentence:?}: expected '*' followed by two hex digits at the end")]
    NoChecksum { sentence: String },
    #[error(
        "NMEA sentence {sentence:?}: checksum field is {found:02X}, the data XOR to {computed:02X}"
    )]
    BadChecksum {
        sentence: String,
        found: u8,
        computed: u8,
    },
    #[error("NMEA sentence {sentence:?}: {len} characters with CR LF, at most 82 allowed")]
    TooLong { sentence: String, len: usize },
    #[error("NMEA sentence {sentence:?}: expected printable ASCII between '$' and '*'")]
    NotAscii { sentence: String },
}

/// XOR of the bytes of `body` (the text between `$` and `*`).
pub fn checksum(body: &str) -> u8 {
    body.bytes().fold(0, |acc, b| acc ^ b)
}

/// Wrap `body` (e.g. `GPGGA,...`) as `$body*hh` (no line ending).
pub fn sentence(body: &str) -> String {
    format!("${body}*{:02X}", checksum(body))
}

/// Check one sentence: `$`, printable ASCII, `*hh` matching the XOR, length within 82
/// characters counting CR LF. A trailing CR LF (or LF) on `s` is accepted and ignored.
pub fn validate(s: &str) -> Result<(), NmeaError> {
    let line = s.trim_end_matches(['\r', '\n']);
    let owned = || line.to_string();
    let Some(rest) = line.strip_prefix('$') else {
        return Err(NmeaError::NoStart { sentence: owned() });
    };
    let Some((body, hex)) = rest.rsplit_once('*') else {
        return Err(NmeaError::NoChecksum { sentence: owned() });
    };
    if hex.len() != 2 {
        return Err(NmeaError::NoChecksum { sentence: owned() });
    }
    let found =
        u8::from_str_radix(hex, 16).map_err(|_| NmeaError::NoChecksum { sentence: owned() })?;
    if !body
        .bytes()
        .all(|b| (0x20..0x7f).contains(&b) && b != b'$' && b != b'*')
    {
        return Err(NmeaError::NotAscii { sentence: owned() });
    }
    let computed = checksum(body);
    if found != computed {
        return Err(NmeaError::BadChecksum {
            sentence: owned(),
            found,
            computed,
        });
    }
    let len = line.len() + 2;
    if len > MAX_SENTENCE_LEN {
        return Err(NmeaError::TooLong {
            sentence: owned(),
            len,
        });
    }
    Ok(())
}

/// A UTC instant split into integer fields, the seconds' fraction as an integer count of
/// `10^-digits` s (rounded once, so that 59.999 never prints as 60).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct UtcFields {
    pub year: i32,
    pub month: u32,
    pub day: u32,
    pub hour: u32,
    pub minute: u32,
    pub second: u32,
    /// Fraction of the second in units of `10^-digits` s.
    pub fraction: u32,
    pub digits: u32,
}

/// UTC of GPS time `t` with `leap_seconds` = GPS - UTC, rounded to `digits` (0..=6) decimals.
pub fn utc_fields(t: GpsTime, leap_seconds: i32, digits: u32) -> UtcFields {
    let digits = digits.min(6);
    let scale = 10f64.powi(digits as i32);
    // Round the time of week first: a whole number of units is then exact in f64 after the
    // integer day/hour/minute subtractions, and carries into the date correctly.
    let tow_units = (t.tow_s() * scale).round();
    let rounded = GpsTime::new(t.week(), tow_units / scale);
    let c = rounded.to_utc(leap_seconds);
    let units = (c.second * scale).round() as u64;
    let per_second = scale as u64;
    UtcFields {
        year: c.year,
        month: c.month,
        day: c.day,
        hour: c.hour,
        minute: c.minute,
        second: (units / per_second) as u32,
        fraction: (units % per_second) as u32,
        digits,
    }
}

/// An angle in degrees as NMEA `(d)ddmm.mmmmm` with its hemisphere letter.
fn angle_field(deg: f64, deg_digits: usize, pos: char, neg: char) -> (String, char) {
    const UNITS_PER_MIN: u64 = 100_000;
    let units = (deg.abs() * 60.0 * UNITS_PER_MIN as f64).round() as u64;
    let whole_deg = units / (60 * UNITS_PER_MIN);
    let rem = units % (60 * UNITS_PER_MIN);
    let text = format!(
        "{whole_deg:0deg_digits$}{:02}.{:05}",
        rem / UNITS_PER_MIN,
        rem % UNITS_PER_MIN
    );
    (text, if deg < 0.0 { neg } else { pos })
}

/// Latitude `ddmm.mmmmm,N|S` (two fields).
pub fn lat_field(lat_deg: f64) -> String {
    let (t, h) = angle_field(lat_deg, 2, 'N', 'S');
    format!("{t},{h}")
}

/// Longitude `dddmm.mmmmm,E|W` (two fields).
pub fn lon_field(lon_deg: f64) -> String {
    let (t, h) = angle_field(lon_deg, 3, 'E', 'W');
    format!("{t},{h}")
}

fn time_field(u: &UtcFields) -> String {
    format!(
        "{:02}{:02}{:02}.{:02}",
        u.hour, u.minute, u.second, u.fraction
    )
}

/// Speed over ground (m/s) and course over ground (deg true, 0..360) from an ECEF velocity at
/// `position`.
pub fn speed_course(position: &Position<Ecef>, velocity: &Vector<Ecef>) -> (f64, f64) {
    let enu = position.to_enu(velocity).xyz;
    let speed = enu.x.hypot(enu.y);
    let course = enu.x.atan2(enu.y).to_degrees().rem_euclid(360.0);
    (speed, course)
}

/// GGA quality indicator (NMEA 0183 GGA field 6).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FixQuality {
    Invalid = 0,
    Gps = 1,
    Dgps = 2,
    RtkFixed = 4,
    RtkFloat = 5,
    DeadReckoning = 6,
}

/// RMC mode indicator (FAA mode) for a quality.
fn mode_char(q: FixQuality) -> char {
    match q {
        FixQuality::Invalid => 'N',
        FixQuality::Gps => 'A',
        FixQuality::Dgps => 'D',
        FixQuality::RtkFixed => 'R',
        FixQuality::RtkFloat => 'F',
        FixQuality::DeadReckoning => 'E',
    }
}

/// The quality to report for `sol` when the solver's own mode is `nominal`: `Invalid` when
/// the fix is not valid (RAIM failed or unavailable, or the horizontal protection level above
/// the alert limit: [`crate::pvt::integrity`]), except that a receiver coasting
/// (`nominal` = dead reckoning) keeps quality 6, estimated.
pub fn effective_quality(sol: &PvtSolution, nominal: FixQuality) -> FixQuality {
    if sol.raim == RaimStatus::Failed || !sol.valid() {
        match nominal {
            FixQuality::DeadReckoning => FixQuality::DeadReckoning,
            _ => FixQuality::Invalid,
        }
    } else {
        nominal
    }
}

/// RMC navigational status (NMEA 4.10) from the RAIM status.
pub fn nav_status(raim: RaimStatus) -> char {
    match raim {
        RaimStatus::Passed => 'S',
        RaimStatus::Excluded { .. } => 'C',
        RaimStatus::Failed => 'U',
        RaimStatus::Unavailable => 'V',
    }
}

/// GGA: time, position, quality, satellites used, HDOP, altitude (ellipsoidal, see the module
/// doc), geoid separation 0.0, no differential age/station.
pub fn gga(sol: &PvtSolution, leap_seconds: i32, quality: FixQuality) -> String {
    let lla = sol.position.to_lla();
    let u = utc_fields(sol.t, leap_seconds, 2);
    let q = effective_quality(sol, quality);
    sentence(&format!(
        "GPGGA,{},{},{},{},{:02},{:.2},{:.3},M,0.0,M,,",
        time_field(&u),
        lat_field(lla.lat_deg()),
        lon_field(lla.lon_deg()),
        q as u8,
        sol.sats_used.len().min(99),
        sol.dop.hdop,
        lla.height_m,
    ))
}

/// RMC: time, status, position, speed (kn) and course (deg), date, no magnetic variation,
/// mode indicator, navigational status.
pub fn rmc(sol: &PvtSolution, leap_seconds: i32, quality: FixQuality) -> String {
    let lla = sol.position.to_lla();
    let u = utc_fields(sol.t, leap_seconds, 2);
    let q = effective_quality(sol, quality);
    let status = if q == FixQuality::Invalid { 'V' } else { 'A' };
    let (sog, cog) = match &sol.velocity_m_s {
        Some(v) => {
            let (speed, course) = speed_course(&sol.position, v);
            // Round before wrapping so that 359.996 deg reads 0.00, never 360.00.
            let course = ((course * 100.0).round() / 100.0).rem_euclid(360.0);
            (
                format!("{:.3}", speed / M_S_PER_KNOT),
                format!("{course:.2}"),
            )
        }
        None => (String::new(), String::new()),
    };
    sentence(&format!(
        "GPRMC,{},{status},{},{},{sog},{cog},{:02}{:02}{:02},,,{},{}",
        time_field(&u),
        lat_field(lla.lat_deg()),
        lon_field(lla.lon_deg()),
        u.day,
        u.month,
        u.year.rem_euclid(100),
        mode_char(q),
        nav_status(sol.raim),
    ))
}

/// GSA: automatic 2D/3D, fix type, the used satellites (12 per sentence; more satellites give
/// more sentences, as NMEA 4.10 allows), PDOP, HDOP, VDOP, system ID 1 (GPS).
pub fn gsa(sol: &PvtSolution, quality: FixQuality) -> Vec<String> {
    let fix_type = if effective_quality(sol, quality) == FixQuality::Invalid {
        1
    } else {
        3
    };
    let mut prns: Vec<u8> = sol.sats_used.iter().map(|p| p.0).collect();
    prns.sort_unstable();
    let chunks: Vec<&[u8]> = if prns.is_empty() {
        vec![&[]]
    } else {
        prns.chunks(GSA_SATS_PER_SENTENCE).collect()
    };
    chunks
        .into_iter()
        .map(|chunk| {
            let mut body = format!("GPGSA,A,{fix_type}");
            for i in 0..GSA_SATS_PER_SENTENCE {
                match chunk.get(i) {
                    Some(p) => write!(body, ",{p:02}"),
                    None => write!(body, ","),
                }
                .expect("writing to a String cannot fail");
            }
            write!(
                body,
                ",{:.2},{:.2},{:.2},{SYSTEM_ID_GPS}",
                sol.dop.pdop, sol.dop.hdop, sol.dop.vdop
            )
            .expect("writing to a String cannot fail");
            sentence(&body)
        })
        .collect()
}

/// One satellite in view for GSV.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SatInView {
    pub prn: Prn,
    /// Elevation, deg (None: unknown, written as an empty field).
    pub elevation_deg: Option<f64>,
    /// Azimuth, deg true.
    pub azimuth_deg: Option<f64>,
    /// C/N0, dB-Hz (None: not tracked).
    pub cn0_dbhz: Option<f64>,
}

/// The satellites in view at a solution, sorted by PRN: every satellite in the residuals
/// (azimuth/elevation from the solution, C/N0 from `epoch` when given) and any satellite of
/// `epoch` the solver had no ephemeris for (elevation/azimuth unknown). Satellites below the
/// horizon are left out.
pub fn sats_in_view(sol: &PvtSolution, epoch: Option<&ObservationEpoch>) -> Vec<SatInView> {
    let cn0 = |prn: Prn| {
        epoch.and_then(|e| {
            e.sats
                .iter()
                .find(|s| s.prn == prn)
                .and_then(|s| s.cn0_dbhz)
        })
    };
    let mut out: Vec<SatInView> = sol
        .residuals
        .iter()
        .filter(|r| r.elevation_deg >= 0.0)
        .map(|r| SatInView {
            prn: r.prn,
            elevation_deg: Some(r.elevation_deg),
            azimuth_deg: Some(r.azimuth_deg),
            cn0_dbhz: cn0(r.prn),
        })
        .collect();
    if let Some(e) = epoch {
        for s in &e.sats {
            if !sol.residuals.iter().any(|r| r.prn == s.prn) {
                out.push(SatInView {
                    prn: s.prn,
                    elevation_deg: None,
                    azimuth_deg: None,
                    cn0_dbhz: s.cn0_dbhz,
                });
            }
        }
    }
    out.sort_by_key(|s| s.prn.0);
    out.dedup_by_key(|s| s.prn.0);
    out
}

/// GSV: satellites in view, 4 per sentence, each with elevation (0-90), azimuth (0-359) and
/// SNR (C/N0, 0-99 dB-Hz; empty when not tracked), followed by signal ID 1 (L1 C/A). With no
/// satellite in view, one sentence with a count of 0.
pub fn gsv(sats: &[SatInView]) -> Vec<String> {
    let n_msgs = sats.len().div_ceil(GSV_SATS_PER_SENTENCE).max(1);
    let total = sats.len().min(99);
    (0..n_msgs)
        .map(|i| {
            let mut body = format!("GPGSV,{n_msgs},{},{total:02}", i + 1);
            let from = i * GSV_SATS_PER_SENTENCE;
            let to = (from + GSV_SATS_PER_SENTENCE).min(sats.len());
            for s in &sats[from..to] {
                let el = s
                    .elevation_deg
                    .map(|e| format!("{:02}", e.round().clamp(0.0, 90.0) as u32))
                    .unwrap_or_default();
                let az = s
                    .azimuth_deg
                    .map(|a| format!("{:03}", (a.round().rem_euclid(360.0)) as u32))
                    .unwrap_or_default();
                let snr = s
                    .cn0_dbhz
                    .map(|c| format!("{:02}", c.round().clamp(0.0, 99.0) as u32))
                    .unwrap_or_default();
                write!(body, ",{:02},{el},{az},{snr}", s.prn.0)
                    .expect("writing to a String cannot fail");
            }
            write!(body, ",{SIGNAL_ID_GPS_L1CA}").expect("writing to a String cannot fail");
            sentence(&body)
        })
        .collect()
}

/// All sentences of one epoch, in the order RMC, GGA, GSA, GSV.
pub fn epoch_sentences(
    sol: &PvtSolution,
    epoch: Option<&ObservationEpoch>,
    leap_seconds: i32,
    quality: FixQuality,
) -> Vec<String> {
    let mut out = vec![
        rmc(sol, leap_seconds, quality),
        gga(sol, leap_seconds, quality),
    ];
    out.extend(gsa(sol, quality));
    out.extend(gsv(&sats_in_view(sol, epoch)));
    out
}

/// Streams NMEA sentences (CR LF terminated) for a sequence of solutions.
#[derive(Debug)]
pub struct NmeaWriter<W: Write> {
    out: W,
    leap_seconds: i32,
    quality: FixQuality,
}

impl<W: Write> NmeaWriter<W> {
    /// A writer for GPS-only single-point fixes (GGA quality 1), `leap_seconds` = GPS - UTC.
    pub fn new(out: W, leap_seconds: i32) -> NmeaWriter<W> {
        NmeaWriter {
            out,
            leap_seconds,
            quality: FixQuality::Gps,
        }
    }

    /// Report `quality` for valid fixes (e.g. RTK) instead of a plain GPS fix.
    pub fn with_quality(mut self, quality: FixQuality) -> NmeaWriter<W> {
        self.quality = quality;
        self
    }

    /// Write RMC, GGA, GSA and GSV for one solution; `epoch` supplies C/N0 for GSV.
    pub fn write_epoch(
        &mut self,
        sol: &PvtSolution,
        epoch: Option<&ObservationEpoch>,
    ) -> io::Result<()> {
        for s in epoch_sentences(sol, epoch, self.leap_seconds, self.quality) {
            self.out.write_all(s.as_bytes())?;
            self.out.write_all(b"\r\n")?;
        }
        Ok(())
    }

    /// Flush and return the underlying writer.
    pub fn finish(mut self) -> io::Result<W> {
        self.out.flush()?;
        Ok(self.out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn published_checksum() {
        // The GGA example of the NMEA FAQ (gpsinformation.org, D. DePriest): "*47".
        let s = "$GPGGA,123519,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,*47";
        assert!(validate(s).is_ok());
        let body = &s[1..s.len() - 3];
        assert_eq!(checksum(body), 0x47);
        let bad = s.replace("*47", "*48");
        assert!(matches!(
            validate(&bad),
            Err(NmeaError::BadChecksum { found: 0x48, .. })
        ));
        assert!(matches!(
            validate("GPGGA*00"),
            Err(NmeaError::NoStart { .. })
        ));
        assert!(matches!(
            validate("$GPGGA,1"),
            Err(NmeaError::NoChecksum { .. })
        ));
    }

    #[test]
    fn angle_rounding_carries_into_degrees() {
        // 59.999999999 minutes rounds to the next whole degree, never to "60.00000".
        let deg = 12.0 + 59.999_999_999 / 60.0;
        assert_eq!(lat_field(deg), "1300.00000,N");
        assert_eq!(lon_field(-deg), "01300.00000,W");
        assert_eq!(lat_field(-(48.0 + 7.038 / 60.0)), "4807.03800,S");
    }

    #[test]
    fn course_just_west_of_north_wraps_to_zero() {
        use crate::frames::{Enu, Lla};
        let pos = Lla::from_deg(35.0, 139.0, 0.0).to_ecef();
        // 1 m/s north and 0.05 mm/s west: course 359.997 deg, written as 0.00.
        let v: Vector<Enu> = Vector::new(-5e-5, 1.0, 0.0);
        let (_, course) = speed_course(&pos, &v.to_ecef_at(&pos));
        assert!(course > 359.99);
        let sol = PvtSolution {
            t: GpsTime::new(2190, 518_418.0),
            t_rx: GpsTime::new(2190, 518_418.0),
            position: pos,
            velocity_m_s: Some(v.to_ecef_at(&pos)),
            clock_bias_m: 0.0,
            clock_drift_m_s: Some(0.0),
            dop: crate::pvt::Dop {
                gdop: 2.0,
                pdop: 1.8,
                hdop: 1.0,
                vdop: 1.5,
                tdop: 0.9,
            },
            sats_used: vec![],
            raim: RaimStatus::Unavailable,
            chi2: None,
            chi2_threshold: None,
            iterations: 1,
            residuals: vec![],
            integrity: crate::pvt::Integrity::judge(None, false, 50.0),
            screened_out: vec![],
        };
        let r = rmc(&sol, 18, FixQuality::Gps);
        assert_eq!(r.split(',').nth(8), Some("0.00"), "{r}");
    }

    #[test]
    fn utc_rounding_carries_into_the_date() {
        // 2022-01-01 00:00:00 UTC = GPS week 2190 tow 518418 with 18 leap seconds; one
        // millisecond before it rounds (to centiseconds) to midnight of the new day.
        let t = GpsTime::new(2190, 518_418.0 - 0.001);
        let u = utc_fields(t, 18, 2);
        assert_eq!((u.year, u.month, u.day), (2022, 1, 1));
        assert_eq!((u.hour, u.minute, u.second, u.fraction), (0, 0, 0, 0));
        let u = utc_fields(GpsTime::new(2190, 518_418.0 - 0.02), 18, 2);
        assert_eq!((u.year, u.month, u.day), (2021, 12, 31));
        assert_eq!((u.hour, u.minute, u.second, u.fraction), (23, 59, 59, 98));
    }
}
