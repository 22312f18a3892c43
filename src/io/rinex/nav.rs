//! RINEX navigation files: GPS broadcast ephemerides and the ionosphere/UTC header.
//!
//! Inputs: RINEX 2.10/2.11 GPS navigation files (`N: GPS NAV DATA`) and RINEX 3.0x navigation
//! files (`N: GNSS NAV DATA`, mixed or GPS-only; records of other systems are skipped).
//! Outputs: [`NavFile`] (ephemerides in SI units, Klobuchar alpha/beta, UTC parameters, leap
//! seconds) and, with [`NavFile::store`], an [`EphemerisStore`]. [`write_nav`] writes a RINEX
//! 3.04 GPS navigation file from decoded ephemerides.
//! Units: s, m, rad, rad/s as in RINEX (which already converts LNAV semicircles to radians).
//! References: RINEX 2.11 (Gurtner & Estey 2007) Tables A3 (header) and A4 (GPS record);
//! RINEX 3.05 (IGS/RTCM 2020) Tables A6 (header: IONOSPHERIC CORR, TIME SYSTEM CORR, LEAP
//! SECONDS) and A7 (GPS record). IS-GPS-200 20.3.3.3.1.3 (URA), 20.3.3.4.3.1 (fit interval).
//!
//! Conventions: the record epoch is toc in GPS time; the record's GPS week is continuous
//! (not modulo 1024) and belongs to toe: the stored [`Ephemeris::week`] is that week moved by
//! one when toe lies more than half a week from toc. The URA is given in metres in RINEX and
//! stored as the index of IS-GPS-200 20.3.3.3.1.3. Fit interval: more than 4 h gives flag 1.

use super::{format_rinex_f64, parse_rinex_f64, Dropped, OnDamage, Recovered, RinexError, Skipped};
use crate::navdata::{
    ura_index_from_m, ura_m_from_index, Ephemeris, EphemerisStore, IonoParams, UtcParams,
};
use crate::signal::Prn;
use crate::time::{CalendarTime, GpsTime, SECONDS_PER_WEEK};
use std::path::Path;

/// The content of a RINEX navigation file that a GPS L1 C/A receiver uses.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct NavFile {
    /// GPS ephemerides in file order (other systems are skipped).
    pub ephemerides: Vec<Ephemeris>,
    /// Klobuchar coefficients (v2 `ION ALPHA`/`ION BETA`, v3 `IONOSPHERIC CORR GPSA/GPSB`),
    /// present only when both alpha and beta are given.
    pub iono: Option<IonoParams>,
    /// GPS-UTC parameters (v2 `DELTA-UTC: A0,A1,T,W`, v3 `TIME SYSTEM CORR GPUT`), with the
    /// week stored modulo 256 as broadcast. Leap-second fields come from `LEAP SECONDS`
    /// (`delta_t_ls_s` is 0 when the file has no such line, see `leap_seconds`); when the file
    /// gives no future event, `delta_t_lsf_s = delta_t_ls_s`, `wn_lsf = wnt` and `dn = 1`.
    pub utc: Option<UtcParams>,
    /// Current GPS-UTC leap seconds (`LEAP SECONDS`).
    pub leap_seconds: Option<i32>,
}

impl NavFile {
    /// An [`EphemerisStore`] holding every ephemeris of the file.
    pub fn store(&self) -> EphemerisStore {
        self.ephemerides.iter().copied().collect()
    }
}

/// Read a RINEX 2 or 3 navigation file, stopping at the first damaged record.
pub fn read_nav(path: &Path) -> Result<NavFile, RinexError> {
    read_nav_with(path, OnDamage::Fail).map(|r| r.value)
}

/// Read a RINEX 2 or 3 navigation file; with [`OnDamage::Skip`] a damaged ephemeris record is
/// dropped whole (never half-read) and listed in [`Recovered::skipped`]. The header is always
/// read strictly.
pub fn read_nav_with(path: &Path, on_damage: OnDamage) -> Result<Recovered<NavFile>, RinexError> {
    let bytes = std::fs::read(path).map_err(|source| RinexError::Io {
        path: path.display().to_string(),
        source,
    })?;
    parse_nav_with(&bytes, &path.display().to_string(), on_damage)
}

/// Parse the bytes of a RINEX navigation file, stopping at the first damaged record; `file`
/// names it in errors.
pub fn parse_nav(bytes: &[u8], file: &str) -> Result<NavFile, RinexError> {
    parse_nav_with(bytes, file, OnDamage::Fail).map(|r| r.value)
}

/// Parse the bytes of a RINEX navigation file (see [`read_nav_with`]).
pub fn parse_nav_with(
    bytes: &[u8],
    file: &str,
    on_damage: OnDamage,
) -> Result<Recovered<NavFile>, RinexError> {
    let lines: Vec<&[u8]> = bytes
        .split(|&b| b == b'\n')
        .map(|l| l.strip_suffix(b"\r").unwrap_or(l))
        .collect();
    let mut p = Parser {
        file,
        lines: &lines,
        on_damage,
        skipped: Vec::new(),
    };
    let header = p.header()?;
    let ephemerides = p.records(&header)?;
    let leap_seconds = header.leap.map(|l| l.0);
    let utc = header.utc.map(|(a0_s, a1_s_s, tot_s, week)| {
        let (dt_ls, dt_lsf, wn_lsf, dn) = match header.leap {
            Some((ls, Some(lsf), Some(wn), Some(dn))) => (ls, lsf, wn, dn),
            Some((ls, ..)) => (ls, ls, week, 1),
            None => (0, 0, week, 1),
        };
        UtcParams {
            a0_s,
            a1_s_s,
            tot_s,
            wnt: week.rem_euclid(256) as u16,
            delta_t_ls_s: dt_ls,
            wn_lsf: wn_lsf.rem_euclid(256) as u16,
            dn: dn.clamp(0, 7) as u8,
            delta_t_lsf_s: dt_lsf,
        }
    });
    let iono = match (header.alpha, header.beta) {
        (Some(alpha), Some(beta)) => Some(IonoParams { alpha, beta }),
        _ => None,
    };
    Ok(Recovered {
        value: NavFile {
            ephemerides,
            iono,
            utc,
            leap_seconds,
        },
        skipped: p.skipped,
    })
}

/// What the header says.
struct Header {
    major: u32,
    alpha: Option<[f64; 4]>,
    beta: Option<[f64; 4]>,
    /// A0 (s), A1 (s/s), t_ot (s), reference week (continuous).
    utc: Option<(f64, f64, f64, i32)>,
    /// The `LEAP SECONDS` line.
    leap: Option<LeapLine>,
    /// Index of the first line after `END OF HEADER`.
    body_start: usize,
}

/// Leap seconds now, future, week of the event (continuous), day number (RINEX 3 only for
/// the last three).
type LeapLine = (i32, Option<i32>, Option<i32>, Option<i32>);

/// Names of the 31 values of a GPS record, in file order (RINEX 2.11 Table A4, 3.05 A7).
const RECORD_FIELDS: [&str; 31] = [
    "SV clock bias af0",
    "SV clock drift af1",
    "SV clock drift rate af2",
    "IODE",
    "Crs",
    "Delta n",
    "M0",
    "Cuc",
    "e",
    "Cus",
    "sqrt(A)",
    "toe",
    "Cic",
    "OMEGA0",
    "Cis",
    "i0",
    "Crc",
    "omega",
    "OMEGA DOT",
    "IDOT",
    "codes on L2",
    "GPS week",
    "L2 P data flag",
    "SV accuracy",
    "SV health",
    "TGD",
    "IODC",
    "transmission time",
    "fit interval",
    "spare",
    "spare",
];

/// Values that may be blank (read as 0): L2 codes, L2P flag, the whole last line.
const OPTIONAL_FIELDS: [usize; 7] = [20, 22, 27, 28, 29, 30, 23];

struct Parser<'a> {
    file: &'a str,
    lines: &'a [&'a [u8]],
    on_damage: OnDamage,
    skipped: Vec<Skipped>,
}

impl Parser<'_> {
    fn err(&self, line_idx: usize, field: &str, reason: impl Into<String>) -> RinexError {
        RinexError::Field {
            file: self.file.to_string(),
            line: line_idx + 1,
            field: field.to_string(),
            reason: reason.into(),
        }
    }

    /// Columns `start..start+len` of line `idx` (shorter lines give what is there).
    fn cols(&self, idx: usize, start: usize, len: usize, field: &str) -> Result<&str, RinexError> {
        let line = self.lines.get(idx).copied().unwrap_or(&[]);
        let a = start.min(line.len());
        let b = (start + len).min(line.len());
        std::str::from_utf8(&line[a..b]).map_err(|_| self.err(idx, field, "non-ASCII text"))
    }

    fn f64_at(&self, idx: usize, start: usize, len: usize, field: &str) -> Result<f64, RinexError> {
        self.opt_f64_at(idx, start, len, field)?
            .ok_or_else(|| self.err(idx, field, "expected a number, found a blank field"))
    }

    fn opt_f64_at(
        &self,
        idx: usize,
        start: usize,
        len: usize,
        field: &str,
    ) -> Result<Option<f64>, RinexError> {
        parse_rinex_f64(self.cols(idx, start, len, field)?).map_err(|r| self.err(idx, field, r))
    }

    fn opt_int_at(
        &self,
        idx: usize,
        start: usize,
        len: usize,
        field: &str,
    ) -> Result<Option<i32>, RinexError> {
        let t = self.cols(idx, start, len, field)?.trim();
        if t.is_empty() {
            return Ok(None);
        }
        t.parse::<i32>()
            .map(Some)
            .map_err(|_| self.err(idx, field, format!("expected an integer, found '{t}'")))
    }

    fn int_at(&self, idx: usize, start: usize, len: usize, field: &str) -> Result<i32, RinexError> {
        self.opt_int_at(idx, start, len, field)?
            .ok_or_else(|| self.err(idx, field, "expected an integer, found a blank field"))
    }

    fn label(&self, idx: usize) -> String {
        let line = self.lines[idx];
        let a = 60.min(line.len());
        String::from_utf8_lossy(&line[a..]).trim().to_string()
    }

    fn header(&mut self) -> Result<Header, RinexError> {
        const VT: &str = "RINEX VERSION / TYPE";
        if self.lines.is_empty() || self.label(0) != VT {
            return Err(self.err(
                0,
                VT,
                "the first line must be the RINEX VERSION / TYPE line",
            ));
        }
        let version = self.f64_at(0, 0, 9, "RINEX version")?;
        let major = version.floor();
        if !(2.0..4.0).contains(&major) {
            return Err(RinexError::Unsupported {
                file: self.file.to_string(),
                reason: format!("RINEX version {version}: only 2.xx and 3.xx are read"),
            });
        }
        let major = major as u32;
        let file_type = self.cols(0, 20, 1, "file type")?;
        if file_type != "N" {
            return Err(RinexError::Unsupported {
                file: self.file.to_string(),
                reason: format!(
                    "file type '{file_type}': a GPS/GNSS navigation file ('N') is required"
                ),
            });
        }
        let mut h = Header {
            major,
            alpha: None,
            beta: None,
            utc: None,
            leap: None,
            body_start: 0,
        };
        let four =
            |p: &Self, idx: usize, start: usize, name: &str| -> Result<[f64; 4], RinexError> {
                let mut v = [0.0; 4];
                for (k, x) in v.iter_mut().enumerate() {
                    *x = p.f64_at(idx, start + 12 * k, 12, &format!("{name}[{k}]"))?;
                }
                Ok(v)
            };
        for idx in 1..self.lines.len() {
            let label = self.label(idx);
            match label.as_str() {
                "END OF HEADER" => {
                    h.body_start = idx + 1;
                    return Ok(h);
                }
                "ION ALPHA" => h.alpha = Some(four(self, idx, 2, "ION ALPHA")?),
                "ION BETA" => h.beta = Some(four(self, idx, 2, "ION BETA")?),
                "IONOSPHERIC CORR" => match self.cols(idx, 0, 4, "IONOSPHERIC CORR type")? {
                    "GPSA" => h.alpha = Some(four(self, idx, 5, "IONOSPHERIC CORR GPSA")?),
                    "GPSB" => h.beta = Some(four(self, idx, 5, "IONOSPHERIC CORR GPSB")?),
                    _ => {}
                },
                "DELTA-UTC: A0,A1,T,W" => {
                    let a0 = self.f64_at(idx, 3, 19, "DELTA-UTC A0")?;
                    let a1 = self.f64_at(idx, 22, 19, "DELTA-UTC A1")?;
                    let t = self.int_at(idx, 41, 9, "DELTA-UTC T")?;
                    let w = self.int_at(idx, 50, 9, "DELTA-UTC W")?;
                    h.utc = Some(self.check_utc(idx, a0, a1, t, w)?);
                }
                "TIME SYSTEM CORR" if self.cols(idx, 0, 4, "TIME SYSTEM CORR type")? == "GPUT" => {
                    let a0 = self.f64_at(idx, 5, 17, "TIME SYSTEM CORR GPUT a0")?;
                    let a1 = self.f64_at(idx, 22, 16, "TIME SYSTEM CORR GPUT a1")?;
                    let t = self.int_at(idx, 38, 7, "TIME SYSTEM CORR GPUT T")?;
                    let w = self.int_at(idx, 45, 5, "TIME SYSTEM CORR GPUT W")?;
                    h.utc = Some(self.check_utc(idx, a0, a1, t, w)?);
                }
                "LEAP SECONDS" => {
                    let ls = self.int_at(idx, 0, 6, "LEAP SECONDS")?;
                    let (lsf, wn, dn) = if major >= 3 {
                        (
                            self.opt_int_at(idx, 6, 6, "LEAP SECONDS delta t_LSF")?,
                            self.opt_int_at(idx, 12, 6, "LEAP SECONDS WN_LSF")?,
                            self.opt_int_at(idx, 18, 6, "LEAP SECONDS DN")?,
                        )
                    } else {
                        (None, None, None)
                    };
                    for (v, name) in [
                        (Some(ls), "LEAP SECONDS"),
                        (lsf, "LEAP SECONDS delta t_LSF"),
                    ] {
                        if v.is_some_and(|v| !(-100..=1000).contains(&v)) {
                            return Err(self.err(idx, name, "expected a count of -100..1000 s"));
                        }
                    }
                    if wn.is_some_and(|w| !(0..=99_999).contains(&w)) {
                        return Err(self.err(idx, "LEAP SECONDS WN_LSF", "expected a GPS week"));
                    }
                    h.leap = Some((ls, lsf, wn, dn));
                }
                _ => {}
            }
        }
        Err(self.err(
            self.lines.len(),
            "END OF HEADER",
            "the file ends inside the header",
        ))
    }

    fn check_utc(
        &self,
        idx: usize,
        a0: f64,
        a1: f64,
        t: i32,
        w: i32,
    ) -> Result<(f64, f64, f64, i32), RinexError> {
        if !(0..=604_800).contains(&t) {
            return Err(self.err(idx, "UTC reference time T", "expected 0..604800 s"));
        }
        if !(0..=99_999).contains(&w) {
            return Err(self.err(idx, "UTC reference week W", "expected a GPS week"));
        }
        Ok((a0, a1, f64::from(t), w))
    }

    fn is_blank(&self, idx: usize) -> bool {
        self.lines[idx].iter().all(|b| b.is_ascii_whitespace())
    }

    /// A continuation line starts with `indent` spaces and is not blank.
    fn is_continuation(&self, idx: usize, indent: usize) -> bool {
        let line = self.lines[idx];
        line.len() > indent && line[..indent].iter().all(|&b| b == b' ') && !self.is_blank(idx)
    }

    /// Note a damaged record: the error in [`OnDamage::Fail`] mode, a skipped ephemeris
    /// otherwise.
    fn damaged(&mut self, err: RinexError) -> Result<(), RinexError> {
        match self.on_damage {
            OnDamage::Fail => Err(err),
            OnDamage::Skip => {
                let line = match &err {
                    RinexError::Field { line, .. } => *line,
                    _ => 0,
                };
                self.skipped.push(Skipped {
                    line,
                    dropped: Dropped::Ephemeris,
                    error: err.to_string(),
                });
                Ok(())
            }
        }
    }

    fn records(&mut self, h: &Header) -> Result<Vec<Ephemeris>, RinexError> {
        let indent = if h.major >= 3 { 4 } else { 3 };
        let mut out = Vec::new();
        let mut idx = h.body_start;
        while idx < self.lines.len() {
            if self.is_blank(idx) {
                idx += 1;
                continue;
            }
            let start = idx;
            idx += 1;
            while idx < self.lines.len() && self.is_continuation(idx, indent) {
                idx += 1;
            }
            let n_cont = idx - start - 1;
            let is_gps = if h.major >= 3 {
                match self.lines[start].first() {
                    Some(b'G') => true,
                    Some(c) if c.is_ascii_uppercase() => false,
                    _ => {
                        let e = self.err(
                            start,
                            "satellite system",
                            "expected a record starting with a system letter (G, R, E, ...)",
                        );
                        self.damaged(e)?;
                        continue;
                    }
                }
            } else {
                true
            };
            if !is_gps {
                continue;
            }
            if !(6..=7).contains(&n_cont) {
                let e = self.err(
                    start,
                    "record",
                    format!("a GPS record has 7 continuation lines, found {n_cont}"),
                );
                self.damaged(e)?;
                continue;
            }
            match self.gps_record(start, h.major) {
                Ok(Some(eph)) => out.push(eph),
                Ok(None) => {}
                Err(e) => self.damaged(e)?,
            }
        }
        Ok(out)
    }

    /// One GPS record whose first line is `idx`; `None` for a PRN outside 1..32.
    fn gps_record(&self, idx: usize, major: u32) -> Result<Option<Ephemeris>, RinexError> {
        let (prn, epoch, first_col, cont_col) = if major >= 3 {
            let prn = self.int_at(idx, 1, 2, "PRN")?;
            let year = self.int_at(idx, 4, 4, "epoch year")?;
            let mut e = [0i32; 5];
            for (k, (x, name)) in e
                .iter_mut()
                .zip(["month", "day", "hour", "minute", "second"])
                .enumerate()
            {
                *x = self.int_at(idx, 9 + 3 * k, 2, &format!("epoch {name}"))?;
            }
            (prn, (year, e[0], e[1], e[2], e[3], f64::from(e[4])), 23, 4)
        } else {
            let prn = self.int_at(idx, 0, 2, "PRN")?;
            let yy = self.int_at(idx, 3, 2, "epoch year")?;
            let mut e = [0i32; 4];
            for (k, (x, name)) in e
                .iter_mut()
                .zip(["month", "day", "hour", "minute"])
                .enumerate()
            {
                *x = self.int_at(idx, 6 + 3 * k, 2, &format!("epoch {name}"))?;
            }
            let sec = self.f64_at(idx, 17, 5, "epoch second")?;
            if !(0..100).contains(&yy) {
                return Err(self.err(idx, "epoch year", "expected two digits"));
            }
            let year = if yy < 80 { 2000 + yy } else { 1900 + yy };
            (prn, (year, e[0], e[1], e[2], e[3], sec), 22, 3)
        };
        let Some(prn) = u8::try_from(prn).ok().and_then(Prn::new) else {
            return Ok(None);
        };
        let (year, month, day, hour, minute, second) = epoch;
        if !(1980..=2200).contains(&year) || [month, day, hour, minute].iter().any(|v| *v < 0) {
            return Err(self.err(idx, "epoch", "expected a date between 1980 and 2200"));
        }
        let cal = CalendarTime::new(
            year,
            month as u32,
            day as u32,
            hour as u32,
            minute as u32,
            second,
        );
        cal.validate().map_err(|r| self.err(idx, "epoch", r))?;
        let toc = GpsTime::from_utc(cal, 0);

        let mut v = [0.0f64; 31];
        for (k, slot) in v.iter_mut().enumerate() {
            let (line, col) = if k < 3 {
                (idx, first_col + 19 * k)
            } else {
                (idx + 1 + (k - 3) / 4, cont_col + 19 * ((k - 3) % 4))
            };
            let name = RECORD_FIELDS[k];
            let value =
                if k < 3 || (line < self.lines.len() && self.is_continuation(line, cont_col)) {
                    self.opt_f64_at(line, col, 19, name)?
                } else {
                    None
                };
            *slot = match value {
                Some(x) => x,
                None if OPTIONAL_FIELDS.contains(&k) => 0.0,
                None => return Err(self.err(line, name, "expected a number, found a blank")),
            };
        }
        let int_in = |k: usize, lo: f64, hi: f64| -> Result<f64, RinexError> {
            let x = v[k];
            let line = idx + 1 + (k - 3) / 4;
            if (x - x.round()).abs() > 1e-6 || x < lo || x > hi {
                return Err(self.err(
                    line,
                    RECORD_FIELDS[k],
                    format!("expected an integer {lo}..{hi}, found {x}"),
                ));
            }
            Ok(x.round())
        };
        let iode = int_in(3, 0.0, 255.0)? as u16;
        let week = int_in(21, 0.0, 9999.0)? as i32;
        let health = int_in(24, 0.0, 63.0)? as u8;
        let iodc = int_in(26, 0.0, 1023.0)? as u16;
        let toe_s = v[11];
        if !(0.0..SECONDS_PER_WEEK).contains(&toe_s) {
            return Err(self.err(
                idx + 3,
                "toe",
                format!("expected 0..604800 s, found {toe_s}"),
            ));
        }
        if !(0.0..1.0).contains(&v[8]) {
            return Err(self.err(idx + 2, "e", format!("expected 0 <= e < 1, found {}", v[8])));
        }
        if !(1.0..1.0e5).contains(&v[10]) {
            return Err(self.err(
                idx + 2,
                "sqrt(A)",
                format!("expected 1..1e5 sqrt(m), found {}", v[10]),
            ));
        }
        let mut toe = GpsTime::new(week, toe_s);
        let d = toe.seconds_since(toc);
        if d > SECONDS_PER_WEEK / 2.0 {
            toe = GpsTime::new(week - 1, toe_s);
        } else if d < -SECONDS_PER_WEEK / 2.0 {
            toe = GpsTime::new(week + 1, toe_s);
        }
        Ok(Some(Ephemeris {
            prn,
            week: toe.week(),
            toe_s,
            toc_s: toc.tow_s(),
            af0_s: v[0],
            af1_s_s: v[1],
            af2_s_s2: v[2],
            tgd_s: v[25],
            iode,
            iodc,
            sqrt_a_m: v[10],
            e: v[8],
            i0_rad: v[15],
            omega0_rad: v[13],
            omega_rad: v[17],
            m0_rad: v[6],
            delta_n_rad_s: v[5],
            omega_dot_rad_s: v[18],
            idot_rad_s: v[19],
            cuc_rad: v[7],
            cus_rad: v[9],
            crc_m: v[16],
            crs_m: v[4],
            cic_rad: v[12],
            cis_rad: v[14],
            health,
            ura_index: ura_index_from_m(v[23]),
            fit_interval_flag: u8::from(v[28] > 4.0),
        }))
    }
}

/// Transmission time written for decoded ephemerides, whose transmission time is not kept
/// (RINEX 3 navigation records mark an unknown transmission time with .9999E+09).
pub const UNKNOWN_TRANSMISSION_TIME_S: f64 = 0.9999e9;

/// Write `nav` as a RINEX 3.04 GPS navigation file.
pub fn write_nav(path: &Path, nav: &NavFile) -> Result<(), RinexError> {
    let text = format_nav(nav)?;
    std::fs::write(path, text).map_err(|source| RinexError::Io {
        path: path.display().to_string(),
        source,
    })
}

fn header_line(content: &str, label: &str) -> String {
    format!("{content:<60}{label:<20}\n")
}

/// The text of a RINEX 3.04 GPS navigation file holding `nav` (records in the given order).
pub fn format_nav(nav: &NavFile) -> Result<String, RinexError> {
    let mut s = String::new();
    s.push_str(&header_line(
        &format!(
            "{:>9}{:11}{:<20}{:<20}",
            "3.04", "", "N: GNSS NAV DATA", "G: GPS"
        ),
        "RINEX VERSION / TYPE",
    ));
    s.push_str(&header_line(
        &format!("{:<20}{:<20}{:<20}", "gnssrx", "", ""),
        "PGM / RUN BY / DATE",
    ));
    if let Some(iono) = &nav.iono {
        for (name, c) in [("GPSA", &iono.alpha), ("GPSB", &iono.beta)] {
            let mut line = format!("{name} ");
            for (k, x) in c.iter().enumerate() {
                line.push_str(&format_rinex_f64(*x, 12, 4, &format!("{name}[{k}]"))?);
            }
            s.push_str(&header_line(&line, "IONOSPHERIC CORR"));
        }
    }
    let reference = nav
        .ephemerides
        .first()
        .map(|e| GpsTime::new(e.week, e.toe_s));
    if let Some(utc) = &nav.utc {
        let week = reference.map_or(i32::from(utc.wnt), |r| utc.wnt_full(r));
        let line = format!(
            "GPUT {}{}{:>7}{:>5}",
            format_rinex_f64(utc.a0_s, 17, 10, "GPUT a0")?,
            format_rinex_f64(utc.a1_s_s, 16, 9, "GPUT a1")?,
            utc.tot_s.round() as i64,
            week
        );
        s.push_str(&header_line(&line, "TIME SYSTEM CORR"));
    }
    match (&nav.utc, nav.leap_seconds) {
        (Some(utc), ls) => {
            let wn_lsf = reference.map_or(i32::from(utc.wn_lsf), |r| utc.wn_lsf_full(r));
            let line = format!(
                "{:>6}{:>6}{:>6}{:>6}GPS",
                ls.unwrap_or(utc.delta_t_ls_s),
                utc.delta_t_lsf_s,
                wn_lsf,
                utc.dn
            );
            s.push_str(&header_line(&line, "LEAP SECONDS"));
        }
        (None, Some(ls)) => s.push_str(&header_line(&format!("{ls:>6}"), "LEAP SECONDS")),
        (None, None) => {}
    }
    s.push_str(&header_line("", "END OF HEADER"));
    for eph in &nav.ephemerides {
        write_record(&mut s, eph)?;
    }
    Ok(s)
}

fn write_record(s: &mut String, e: &Ephemeris) -> Result<(), RinexError> {
    let toe = GpsTime::new(e.week, e.toe_s);
    let toc = toe.add_seconds(GpsTime::tow_difference(e.toc_s, e.toe_s));
    let cal = toc.add_seconds(0.5 - (toc.tow_s() + 0.5).fract()).to_utc(0);
    let fit_h = if e.fit_interval_flag == 0 { 4.0 } else { 6.0 };
    let values: [f64; 31] = [
        e.af0_s,
        e.af1_s_s,
        e.af2_s_s2,
        f64::from(e.iode),
        e.crs_m,
        e.delta_n_rad_s,
        e.m0_rad,
        e.cuc_rad,
        e.e,
        e.cus_rad,
        e.sqrt_a_m,
        e.toe_s,
        e.cic_rad,
        e.omega0_rad,
        e.cis_rad,
        e.i0_rad,
        e.crc_m,
        e.omega_rad,
        e.omega_dot_rad_s,
        e.idot_rad_s,
        0.0,
        f64::from(e.week),
        0.0,
        ura_m_from_index(e.ura_index),
        f64::from(e.health),
        e.tgd_s,
        f64::from(e.iodc),
        UNKNOWN_TRANSMISSION_TIME_S,
        fit_h,
        0.0,
        0.0,
    ];
    s.push_str(&format!(
        "G{:02} {:04} {:02} {:02} {:02} {:02} {:02}",
        e.prn.0,
        cal.year,
        cal.month,
        cal.day,
        cal.hour,
        cal.minute,
        cal.second.round() as i64
    ));
    for (k, x) in values.iter().enumerate().take(29) {
        if k >= 3 && (k - 3) % 4 == 0 {
            s.push_str("\n    ");
        }
        s.push_str(&format_rinex_f64(*x, 19, 12, RECORD_FIELDS[k])?);
    }
    s.push('\n');
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    const V3_HEADER: &str =
        "     3.04           N: GNSS NAV DATA    M: Mixed            RINEX VERSION / TYPE
GPSA   1.1176D-08  2.2352D-08 -5.9605D-08 -1.1921D-07       IONOSPHERIC CORR
GPSB   1.1059D+05  1.3107D+05 -6.5536D+04 -5.2429D+05       IONOSPHERIC CORR
GAL    2.5500D+01  0.0000D+00  0.0000D+00  0.0000D+00       IONOSPHERIC CORR
GPUT -1.8626451492D-09-1.776356839D-15 233472 1930          TIME SYSTEM CORR
    18    18  1929     7                                    LEAP SECONDS
                                                            END OF HEADER
";

    const G01: &str =
        "G01 2011 01 14 22 00 00 -.200101174414D-03 -.318323145621D-11  .000000000000D+00
      .500000000000D+01 -.625937500000D+02  .416445918073D-08  .300878414321D+01
     -.320188701153D-05  .442624557763D-02  .906549394131D-05  .515355247879D+04
      .511200000000D+06  .596046447754D-07 -.583672318146D+00 -.223517417908D-07
      .967644255250D+00  .209593750000D+03  .902996581386D+00 -.770246369567D-08
      .265725354242D-09  .100000000000D+01  .161800000000D+04  .000000000000D+00
      .200000000000D+01  .630000000000D+02 -.190921127796D-07  .500000000000D+01
      .504030000000D+06  .000000000000D+00
";

    const R01: &str =
        "R01 2011 01 14 23 45 00  .474974513054D-07 -.100044417195D-10  .527057000000D+06
     -.323317464800D+05 -.105999994278D-02 -.374999981432D-07  .000000000000D+00
      .270479301600D+05 -.118437492847D-02  .499999987369D-07  .160000000000D+02
      .255388000000D+02 -.349200010300D-02 -.125000005937D-06  .000000000000D+00
";

    #[test]
    fn v3_header_and_mixed_records() {
        let text = format!("{V3_HEADER}{R01}{G01}{R01}");
        let nav = parse_nav(text.as_bytes(), "mem.nav").unwrap();
        let iono = nav.iono.unwrap();
        assert_eq!(
            iono.alpha,
            [1.1176e-08, 2.2352e-08, -5.9605e-08, -1.1921e-07]
        );
        assert_eq!(iono.beta[3], -5.2429e5);
        let utc = nav.utc.unwrap();
        assert_eq!(utc.a0_s, -1.8626451492e-09);
        assert_eq!(utc.a1_s_s, -1.776356839e-15);
        assert_eq!(utc.tot_s, 233472.0);
        assert_eq!(utc.wnt, (1930 % 256) as u16);
        assert_eq!((utc.delta_t_ls_s, utc.delta_t_lsf_s), (18, 18));
        assert_eq!((utc.wn_lsf, utc.dn), ((1929 % 256) as u16, 7));
        assert_eq!(nav.leap_seconds, Some(18));
        assert_eq!(nav.ephemerides.len(), 1);
        let e = nav.ephemerides[0];
        assert_eq!(e.prn, Prn(1));
        assert_eq!((e.iode, e.iodc, e.health), (5, 5, 63));
        assert_eq!(e.week, 1618);
        assert_eq!(e.toe_s, 511200.0);
        // 2011-01-14 22:00:00 GPST is Friday: 5 * 86400 + 79200.
        assert_eq!(e.toc_s, 511200.0);
        assert_eq!(e.ura_index, 0);
        assert_eq!(e.sqrt_a_m, 0.515355247879e4);
    }

    #[test]
    fn errors_name_line_and_field() {
        let bad = G01.replace(".442624557763D-02", ".44262455776XD-02");
        let text = format!("{V3_HEADER}{bad}");
        let err = parse_nav(text.as_bytes(), "bad.nav")
            .unwrap_err()
            .to_string();
        assert!(err.contains("bad.nav:10"), "{err}");
        assert!(err.contains("'e'"), "{err}");
        let short: String = G01.lines().take(4).map(|l| format!("{l}\n")).collect();
        let err = parse_nav(format!("{V3_HEADER}{short}").as_bytes(), "s.nav").unwrap_err();
        assert!(err.to_string().contains("7 continuation lines"), "{err}");
        let err = parse_nav(b"garbage\n", "g.nav").unwrap_err();
        assert!(err.to_string().contains("RINEX VERSION / TYPE"), "{err}");
        let glo = V3_HEADER.replace("N: GNSS NAV DATA", "G: GLONASS NAV  ");
        let err = parse_nav(glo.as_bytes(), "glo.nav").unwrap_err();
        assert!(matches!(err, RinexError::Unsupported { .. }), "{err}");
    }

    #[test]
    fn format_then_parse_is_identity_to_print_precision() {
        let text = format!("{V3_HEADER}{G01}");
        let nav = parse_nav(text.as_bytes(), "mem.nav").unwrap();
        let out = format_nav(&nav).unwrap();
        let back = parse_nav(out.as_bytes(), "out.nav").unwrap();
        assert_eq!(back.ephemerides, nav.ephemerides);
        assert_eq!(back.leap_seconds, nav.leap_seconds);
        assert_eq!(back.utc, nav.utc);
    }

    /// Decoded LNAV data carry the leap seconds inside `UtcParams` only: the writer still
    /// writes them, so the file reads back with the same UTC parameters.
    #[test]
    fn utc_without_leap_line_keeps_its_leap_seconds() {
        let text = format!("{V3_HEADER}{G01}");
        let mut nav = parse_nav(text.as_bytes(), "mem.nav").unwrap();
        nav.leap_seconds = None;
        let back = parse_nav(format_nav(&nav).unwrap().as_bytes(), "out.nav").unwrap();
        assert_eq!(back.utc, nav.utc);
        assert_eq!(back.leap_seconds, Some(18));
    }
}
