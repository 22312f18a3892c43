//! RINEX observation files: a reader for versions 2.10/2.11 and 3.0x (GPS kept, other systems
//! skipped), and a RINEX 3.05 writer for GPS L1 C/A (C1C, L1C, D1C, S1C).
//!
//! Inputs: a RINEX observation file (text). Outputs: [`ObsFile`]: the header fields a solver
//! needs ([`ObsHeader`]: approximate position, antenna delta, interval, time of first
//! observation, GPS observation types) and one [`ObservationEpoch`] per epoch with, for each GPS
//! satellite, the L1 C/A pseudorange (C1/C1C; P1/C1P/C1W when no C/A code is given), L1
//! carrier phase, L1 Doppler, L1 signal strength and the L1 phase LLI bits.
//! Damaged records: [`read_obs_with`] with [`OnDamage::Skip`] drops a damaged satellite record
//! or epoch and reads on (see [`parse_obs_with`] for what counts as damage); the header is
//! always read strictly.
//! Units: metres (pseudorange), cycles (phase, grows with range), Hz (Doppler, positive when
//! approaching), dB-Hz (S1/S1C as recorded), seconds (epochs in GPS time).
//! References: RINEX 2.11 format description (Gurtner & Estey, IGS 2007), sections 5.1 and
//! A.1-A.4 (observation records, epoch flags, continuation lines); RINEX 3.05 (IGS/RTCM 2020),
//! sections 5.1-5.3 and Tables A2-A3 (header records, `>` epoch records, LLI and SSI flags).

use super::{text_of_bytes, Dropped, OnDamage, Recovered, Skipped};
use crate::frames::{Ecef, Position};
use crate::observables::{ObservationEpoch, SatObservation};
use crate::signal::Prn;
use crate::time::{CalendarTime, GpsTime};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Errors while reading or writing an observation file.
#[derive(Debug, thiserror::Error)]
pub enum ObsError {
    /// The file could not be opened, read or written.
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// A record does not follow the format: `line` is 1-based, `field` names the record field.
    #[error("{path}:{line}: {field}: expected {expected}, found {found:?}")]
    Parse {
        path: PathBuf,
        line: usize,
        field: &'static str,
        expected: &'static str,
        found: String,
    },
    /// The file is valid RINEX but not something this reader handles (e.g. a navigation file,
    /// version 1 or 4).
    #[error("{path}: unsupported: {what}")]
    Unsupported { path: PathBuf, what: String },
}

/// Header fields of an observation file.
#[derive(Debug, Clone, PartialEq)]
pub struct ObsHeader {
    /// Format version, e.g. 2.10 or 3.04.
    pub version: f64,
    /// Satellite system letter of `RINEX VERSION / TYPE` (`G`, `M`, ...; blank read as `G`).
    pub system: char,
    pub marker_name: String,
    /// `APPROX POSITION XYZ`, m (None when absent or all zero).
    pub approx_position: Option<Position<Ecef>>,
    /// `ANTENNA: DELTA H/E/N`, m: height, east, north of the antenna reference point above the
    /// marker.
    pub antenna_delta_hen_m: [f64; 3],
    /// `INTERVAL`, s.
    pub interval_s: Option<f64>,
    /// `TIME OF FIRST OBS` (GPS time system assumed; other systems are rejected).
    pub time_of_first_obs: Option<GpsTime>,
    /// Observation codes of GPS satellites in file order (`C1`, `L1`, ... for version 2;
    /// `C1C`, `L1C`, ... for version 3).
    pub gps_obs_types: Vec<String>,
    /// `LEAP SECONDS`, if given.
    pub leap_seconds: Option<i32>,
}

/// A whole observation file: header and GPS epochs in file order.
#[derive(Debug, Clone, PartialEq)]
pub struct ObsFile {
    pub header: ObsHeader,
    pub epochs: Vec<ObservationEpoch>,
    /// The epoch line's flag and receiver clock offset of each epoch in `epochs` (same
    /// length and order).
    pub epoch_info: Vec<EpochInfo>,
}

/// What an epoch line says besides time and satellites (RINEX 2.11 A.1, 3.05 Table A3).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EpochInfo {
    /// Epoch flag: 0 OK, 1 power failure between the previous epoch and this one (every
    /// phase may have slipped). Epochs with flags 2-6 carry no observations and are not kept.
    pub flag: u8,
    /// Receiver clock offset, s (version 2 F12.9 in columns 69-80, version 3 F15.12 in
    /// columns 42-56), when written; a field that is not a number is read as absent.
    pub clock_offset_s: Option<f64>,
}

/// Read the RINEX observation file at `path`, stopping at the first damaged record.
pub fn read_obs(path: impl AsRef<Path>) -> Result<ObsFile, ObsError> {
    read_obs_with(path, OnDamage::Fail).map(|r| r.value)
}

/// Read the RINEX observation file at `path`; `on_damage` says what to do with a damaged
/// epoch or satellite record (the header is always read strictly).
pub fn read_obs_with(
    path: impl AsRef<Path>,
    on_damage: OnDamage,
) -> Result<Recovered<ObsFile>, ObsError> {
    let path = path.as_ref();
    let bytes = std::fs::read(path).map_err(|source| ObsError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    parse_obs_with(&text_of_bytes(&bytes), path, on_damage)
}

/// Parse RINEX observation `text`, stopping at the first damaged record; `path` names the
/// source in errors.
pub fn parse_obs(text: &str, path: &Path) -> Result<ObsFile, ObsError> {
    parse_obs_with(text, path, OnDamage::Fail).map(|r| r.value)
}

/// Parse RINEX observation `text` (see [`read_obs_with`]).
///
/// Damage, as the reader sees it: a field that is neither blank nor what the format puts
/// there (an observation value that is not F14.3, an LLI that is not a digit 0-7, a signal
/// strength that is not a digit), a record line wider than the format allows, an epoch line
/// that does not parse, or an epoch whose satellite count does not match the record lines that
/// follow it before the next epoch line. A damaged value within an intact record structure
/// drops that satellite's record; any other damage drops the epoch, and reading resumes at
/// the next line that parses as an epoch line. A value corrupted into another valid number
/// cannot be detected.
pub fn parse_obs_with(
    text: &str,
    path: &Path,
    on_damage: OnDamage,
) -> Result<Recovered<ObsFile>, ObsError> {
    let mut p = Parser {
        path,
        lines: text.lines().collect(),
        pos: 0,
        on_damage,
        skipped: Vec::new(),
        sys_counts: Vec::new(),
    };
    let header = p.header()?;
    let map = ObsMap::new(&header.gps_obs_types, header.version >= 3.0);
    if map.code.is_none() {
        return Err(ObsError::Unsupported {
            path: path.to_path_buf(),
            what: format!(
                "no L1 pseudorange among the GPS observation types {:?}",
                header.gps_obs_types
            ),
        });
    }
    let layout = Layout {
        v3: header.version >= 3.0,
        n_types: header.gps_obs_types.len(),
    };
    let (epochs, epoch_info) = p.epochs(&map, layout)?;
    Ok(Recovered {
        value: ObsFile {
            header,
            epochs,
            epoch_info,
        },
        skipped: p.skipped,
    })
}

/// Where the L1 observables sit among a system's observation types.
#[derive(Debug, Clone, Default)]
struct ObsMap {
    code: Option<usize>,
    phase: Option<usize>,
    doppler: Option<usize>,
    snr: Option<usize>,
}

impl ObsMap {
    fn new(types: &[String], v3: bool) -> ObsMap {
        let find = |cands: &[&str]| cands.iter().find_map(|c| types.iter().position(|t| t == c));
        if v3 {
            ObsMap {
                code: find(&["C1C", "C1P", "C1W", "C1Y", "C1X"]),
                phase: find(&["L1C", "L1P", "L1W", "L1Y", "L1X"]),
                doppler: find(&["D1C", "D1P", "D1W", "D1Y", "D1X"]),
                snr: find(&["S1C", "S1P", "S1W", "S1Y", "S1X"]),
            }
        } else {
            ObsMap {
                code: find(&["C1", "P1"]),
                phase: find(&["L1"]),
                doppler: find(&["D1"]),
                snr: find(&["S1"]),
            }
        }
    }
}

struct Parser<'a> {
    path: &'a Path,
    lines: Vec<&'a str>,
    pos: usize,
    on_damage: OnDamage,
    skipped: Vec<Skipped>,
    /// Number of observation types per system letter (version 3 headers).
    sys_counts: Vec<(char, usize)>,
}

/// How GPS satellite records are laid out.
#[derive(Debug, Clone, Copy)]
struct Layout {
    v3: bool,
    n_types: usize,
}

impl Layout {
    /// Lines per satellite record: 5 observations a line in version 2, one line in version 3.
    fn lines_per_sat(self) -> usize {
        if self.v3 {
            1
        } else {
            self.n_types.div_ceil(5).max(1)
        }
    }
}

/// An epoch line (with its satellite-list continuation lines in version 2) that parsed.
struct EpochHead {
    /// 0-based index of the epoch line.
    line: usize,
    flag: u8,
    /// Receiver clock offset, s, when the epoch line gives one.
    clock_offset_s: Option<f64>,
    /// Satellites (flags 0, 1, 6) or special records (flags 2-5) that follow.
    count: usize,
    /// Epoch time; `None` only for an event (flags 2-5) with blank time fields.
    t: Option<GpsTime>,
    /// Version 2: the satellites listed, each parsed on its own (a damaged identifier is
    /// damage of that satellite's record only).
    sats: Vec<Result<(char, u8), ObsError>>,
    /// Index of the first line after the epoch line and its continuation lines.
    next: usize,
}

/// Is `s` (one 14-column value field, not blank) written as Fortran F14.3: right-justified,
/// an optional minus sign, digits, a point and three decimals?
fn is_f14_3(s: &str) -> bool {
    if s.len() != 14 {
        return false;
    }
    let t = s.trim_start_matches(' ');
    let t = t.strip_prefix('-').unwrap_or(t);
    match t.split_once('.') {
        Some((int, dec)) => {
            int.bytes().all(|b| b.is_ascii_digit())
                && dec.len() == 3
                && dec.bytes().all(|b| b.is_ascii_digit())
                && !(int.is_empty() && dec.is_empty())
        }
        None => false,
    }
}

/// Bytes `start..start+len` of `line` (clipped to its length), as text.
fn col(line: &str, start: usize, len: usize) -> &str {
    let b = line.as_bytes();
    let a = start.min(b.len());
    let e = (start + len).min(b.len());
    std::str::from_utf8(&b[a..e]).unwrap_or("\u{fffd}")
}

/// One observation field of 16 columns: value (F14.3), LLI digit, signal-strength digit.
#[derive(Debug, Clone, Copy, Default)]
struct Field {
    value: Option<f64>,
    lli: u8,
}

impl<'a> Parser<'a> {
    fn err(
        &self,
        line: usize,
        field: &'static str,
        expected: &'static str,
        found: &str,
    ) -> ObsError {
        ObsError::Parse {
            path: self.path.to_path_buf(),
            line: line + 1,
            field,
            expected,
            found: found.to_string(),
        }
    }

    fn num<T: std::str::FromStr>(
        &self,
        line: usize,
        s: &str,
        field: &'static str,
        expected: &'static str,
    ) -> Result<T, ObsError> {
        s.trim()
            .parse::<T>()
            .map_err(|_| self.err(line, field, expected, s))
    }

    fn float(&self, line: usize, s: &str, field: &'static str) -> Result<f64, ObsError> {
        let v: f64 = self.num(line, &s.replace(['D', 'd'], "E"), field, "a number")?;
        if v.is_finite() {
            Ok(v)
        } else {
            Err(self.err(line, field, "a finite number", s))
        }
    }

    /// Parse the header up to `END OF HEADER`.
    fn header(&mut self) -> Result<ObsHeader, ObsError> {
        let mut h = ObsHeader {
            version: 0.0,
            system: 'G',
            marker_name: String::new(),
            approx_position: None,
            antenna_delta_hen_m: [0.0; 3],
            interval_s: None,
            time_of_first_obs: None,
            gps_obs_types: Vec::new(),
            leap_seconds: None,
        };
        let mut v2_count: Option<usize> = None;
        let mut v3_sys: Option<(char, usize)> = None;
        let mut v3_gps: Vec<String> = Vec::new();
        let mut first = true;
        loop {
            let Some(&line) = self.lines.get(self.pos) else {
                return Err(self.err(self.pos, "END OF HEADER", "a header end record", ""));
            };
            let n = self.pos;
            self.pos += 1;
            let label = col(line, 60, 20).trim();
            if first {
                first = false;
                if label != "RINEX VERSION / TYPE" {
                    return Err(self.err(
                        n,
                        "RINEX VERSION / TYPE",
                        "the first header record",
                        label,
                    ));
                }
                h.version = self.float(n, col(line, 0, 9), "RINEX VERSION / TYPE: version")?;
                let kind = col(line, 20, 1);
                if kind != "O" {
                    return Err(ObsError::Unsupported {
                        path: self.path.to_path_buf(),
                        what: format!("file type {kind:?} (an observation file has 'O')"),
                    });
                }
                if !(2.0..4.0).contains(&h.version) {
                    return Err(ObsError::Unsupported {
                        path: self.path.to_path_buf(),
                        what: format!("RINEX version {}", h.version),
                    });
                }
                h.system = col(line, 40, 1)
                    .chars()
                    .next()
                    .filter(|c| *c != ' ')
                    .unwrap_or('G');
                continue;
            }
            match label {
                "END OF HEADER" => break,
                "MARKER NAME" => h.marker_name = col(line, 0, 60).trim().to_string(),
                "APPROX POSITION XYZ" => {
                    let x = self.float(n, col(line, 0, 14), "APPROX POSITION XYZ: X")?;
                    let y = self.float(n, col(line, 14, 14), "APPROX POSITION XYZ: Y")?;
                    let z = self.float(n, col(line, 28, 14), "APPROX POSITION XYZ: Z")?;
                    if x != 0.0 || y != 0.0 || z != 0.0 {
                        h.approx_position = Some(Position::new(x, y, z));
                    }
                }
                "ANTENNA: DELTA H/E/N" => {
                    for (i, f) in [
                        "ANTENNA: DELTA H/E/N: H",
                        "ANTENNA: DELTA H/E/N: E",
                        "ANTENNA: DELTA H/E/N: N",
                    ]
                    .into_iter()
                    .enumerate()
                    {
                        h.antenna_delta_hen_m[i] = self.float(n, col(line, 14 * i, 14), f)?;
                    }
                }
                "INTERVAL" => {
                    h.interval_s = Some(self.float(n, col(line, 0, 10), "INTERVAL")?);
                }
                "LEAP SECONDS" => {
                    h.leap_seconds =
                        Some(self.num(n, col(line, 0, 6), "LEAP SECONDS", "an integer")?);
                }
                "TIME OF FIRST OBS" => {
                    let sys = col(line, 48, 3).trim();
                    if !(sys.is_empty() || sys == "GPS") {
                        return Err(ObsError::Unsupported {
                            path: self.path.to_path_buf(),
                            what: format!("time system {sys:?} (only GPS time is read)"),
                        });
                    }
                    let year: i32 =
                        self.num(n, col(line, 0, 6), "TIME OF FIRST OBS: year", "an integer")?;
                    let mut f = [0u32; 4];
                    for (i, v) in f.iter_mut().enumerate() {
                        *v = self.num(
                            n,
                            col(line, 6 + 6 * i, 6),
                            "TIME OF FIRST OBS: month/day/hour/minute",
                            "an integer",
                        )?;
                    }
                    let sec = self.float(n, col(line, 30, 13), "TIME OF FIRST OBS: second")?;
                    h.time_of_first_obs =
                        Some(self.calendar(n, year, f, sec, "TIME OF FIRST OBS")?);
                }
                "# / TYPES OF OBSERV" => {
                    let count = match v2_count {
                        Some(c) => c,
                        None => {
                            let c: usize = self.num(
                                n,
                                col(line, 0, 6),
                                "# / TYPES OF OBSERV: count",
                                "an integer",
                            )?;
                            v2_count = Some(c);
                            c
                        }
                    };
                    for i in 0..9 {
                        let t = col(line, 6 + 6 * i, 6).trim();
                        if !t.is_empty() {
                            if h.gps_obs_types.len() == count {
                                return Err(self.err(
                                    n,
                                    "# / TYPES OF OBSERV",
                                    "as many types as the count gives",
                                    col(line, 0, 60),
                                ));
                            }
                            h.gps_obs_types.push(t.to_string());
                        }
                    }
                }
                "SYS / # / OBS TYPES" => {
                    let sys_s = col(line, 0, 1);
                    let (sys, count) = if sys_s.trim().is_empty() {
                        match v3_sys {
                            Some(s) => s,
                            None => {
                                return Err(self.err(
                                    n,
                                    "SYS / # / OBS TYPES: system",
                                    "a system letter",
                                    sys_s,
                                ))
                            }
                        }
                    } else {
                        let c: usize = self.num(
                            n,
                            col(line, 3, 3),
                            "SYS / # / OBS TYPES: count",
                            "an integer",
                        )?;
                        let s = (sys_s.chars().next().unwrap_or(' '), c);
                        v3_sys = Some(s);
                        self.sys_counts.push(s);
                        s
                    };
                    if sys == 'G' {
                        for i in 0..13 {
                            let t = col(line, 7 + 4 * i, 3).trim();
                            if !t.is_empty() {
                                if v3_gps.len() == count {
                                    return Err(self.err(
                                        n,
                                        "SYS / # / OBS TYPES",
                                        "as many types as the count gives",
                                        col(line, 0, 60),
                                    ));
                                }
                                v3_gps.push(t.to_string());
                            }
                        }
                    }
                }
                _ => {}
            }
        }
        if h.version >= 3.0 {
            h.gps_obs_types = v3_gps;
        }
        let declared = if h.version >= 3.0 {
            self.sys_counts
                .iter()
                .find(|(s, _)| *s == 'G')
                .map(|(_, c)| *c)
        } else {
            v2_count
        };
        if let Some(c) = declared.filter(|c| *c != h.gps_obs_types.len()) {
            return Err(ObsError::Parse {
                path: self.path.to_path_buf(),
                line: self.pos,
                field: "OBS TYPES",
                expected: "as many GPS observation types as the count gives",
                found: format!("{} types for a count of {c}", h.gps_obs_types.len()),
            });
        }
        if h.gps_obs_types.is_empty() {
            return Err(self.err(
                self.pos.saturating_sub(1),
                "OBS TYPES",
                "GPS observation types in the header",
                "",
            ));
        }
        Ok(h)
    }

    /// A GPS time from calendar fields read from line `n`, validated.
    fn calendar(
        &self,
        n: usize,
        year: i32,
        f: [u32; 4],
        sec: f64,
        field: &'static str,
    ) -> Result<GpsTime, ObsError> {
        let cal = CalendarTime::new(year, f[0], f[1], f[2], f[3], sec);
        cal.validate()
            .map_err(|e| self.err(n, field, "a valid calendar date and time", &e))?;
        Ok(GpsTime::from_utc(cal, 0))
    }

    /// Read one 16-column observation field at `start` of line `n`: a blank or F14.3 value,
    /// a blank or 0-7 LLI digit, a blank or 0-9 signal-strength digit.
    fn field(&self, n: usize, line: &str, start: usize) -> Result<Field, ObsError> {
        let v = col(line, start, 14);
        let value = if v.trim().is_empty() {
            None
        } else if !is_f14_3(v) {
            return Err(self.err(
                n,
                "observation value",
                "a number written F14.3 (right-justified, three decimals)",
                v,
            ));
        } else {
            Some(self.float(n, v, "observation value")?)
        };
        let lli = match col(line, start + 14, 1) {
            "" | " " => 0,
            s => match s.as_bytes()[0] {
                d @ b'0'..=b'7' => d - b'0',
                _ => return Err(self.err(n, "LLI", "a digit 0-7 or blank", s)),
            },
        };
        match col(line, start + 15, 1) {
            "" | " " => {}
            s if s.as_bytes()[0].is_ascii_digit() => {}
            s => return Err(self.err(n, "signal strength", "a digit 0-9 or blank", s)),
        }
        Ok(Field { value, lli })
    }

    fn sat_obs(&self, prn: Prn, fields: &[Field], map: &ObsMap) -> Option<SatObservation> {
        let get = |i: Option<usize>| i.and_then(|i| fields.get(i)).copied().unwrap_or_default();
        let code = get(map.code).value?;
        if code == 0.0 {
            return None;
        }
        let phase = get(map.phase);
        Some(SatObservation {
            prn,
            pseudorange_m: code,
            carrier_phase_cycles: phase.value.filter(|v| *v != 0.0),
            doppler_hz: get(map.doppler).value,
            cn0_dbhz: get(map.snr).value.filter(|v| *v > 0.0),
            lli: phase.lli,
        })
    }

    /// Satellite identifier `A1,I2` (blank system means GPS in version 2).
    fn sat_id(&self, n: usize, s: &str) -> Result<(char, u8), ObsError> {
        let sys = s.chars().next().unwrap_or(' ');
        let sys = if sys == ' ' { 'G' } else { sys };
        if !sys.is_ascii_uppercase() {
            return Err(self.err(n, "satellite system", "a system letter", s));
        }
        let num = col(s, 1, 2);
        if num.len() != 2 || !num.bytes().all(|b| b == b' ' || b.is_ascii_digit()) {
            return Err(self.err(n, "satellite number", "two digits", s));
        }
        let num: u8 = self.num(n, num, "satellite number", "two digits")?;
        Ok((sys, num))
    }

    fn is_blank(&self, n: usize) -> bool {
        self.lines[n].trim().is_empty()
    }

    /// Note damage: an error in [`OnDamage::Fail`] mode, a skipped record otherwise.
    fn damaged(&mut self, err: ObsError, dropped: Dropped) -> Result<(), ObsError> {
        match self.on_damage {
            OnDamage::Fail => Err(err),
            OnDamage::Skip => {
                let line = match &err {
                    ObsError::Parse { line, .. } => *line,
                    _ => 0,
                };
                self.skipped.push(Skipped {
                    line,
                    dropped,
                    error: err.to_string(),
                });
                Ok(())
            }
        }
    }

    /// Parse an epoch time from line `n`: `year_w` columns of year at `year_at` followed by
    /// month, day, hour, minute as ` I2` each and the seconds as F11.7; every separator blank.
    fn epoch_time(&self, n: usize, year_at: usize, year_w: usize) -> Result<GpsTime, ObsError> {
        let line = self.lines[n];
        let year_s = col(line, year_at, year_w);
        let mut year: i32 = self.num(n, year_s, "epoch year", "digits")?;
        if year_w == 2 {
            if !(0..100).contains(&year) {
                return Err(self.err(n, "epoch year", "two digits", year_s));
            }
            year += if year < 80 { 2000 } else { 1900 };
        }
        let mut f = [0u32; 4];
        let mut at = year_at + year_w;
        for v in f.iter_mut() {
            let s = col(line, at, 3);
            if !s.starts_with(' ') {
                return Err(self.err(n, "epoch time", "fields separated by blanks", s));
            }
            *v = self.num(n, s, "epoch month/day/hour/minute", "an integer")?;
            at += 3;
        }
        let sec_s = col(line, at, 11);
        // F11.7: three columns before the point, seven after.
        if sec_s.len() != 11 || sec_s.as_bytes()[3] != b'.' {
            return Err(self.err(n, "epoch second", "F11.7 seconds", sec_s));
        }
        let sec = self.float(n, sec_s, "epoch second")?;
        self.calendar(n, year, f, sec, "epoch time")
    }

    /// Parse the epoch line at `n` (and, in version 2, its satellite-list continuation lines).
    fn epoch_head(&self, n: usize, layout: Layout) -> Result<EpochHead, ObsError> {
        let line = self.lines[n];
        // Column layout: version 3 `>` A1,1X,I4,4(1X,I2.2),F11.7,2X,I1,I3; version 2
        // 1X,I2.2,4(1X,I2),F11.7,2X,I1,I3,12(A1,I2).
        let (year_at, year_w, time_w, flag_at) = if layout.v3 {
            (2, 4, 27, 31)
        } else {
            (1, 2, 25, 28)
        };
        if layout.v3 && col(line, 0, 1) != ">" {
            return Err(self.err(
                n,
                "epoch record",
                "a line starting with '>'",
                col(line, 0, 20),
            ));
        }
        // The column before the year is blank (the first of a version 2 line, the one after
        // `>` in version 3).
        if col(line, year_at - 1, 1) != " " {
            return Err(self.err(
                n,
                "epoch record",
                "a blank column before the year",
                col(line, 0, 20),
            ));
        }
        let flag: u8 = match col(line, flag_at, 1) {
            "" | " " => 0,
            s => match s.as_bytes()[0] {
                d @ b'0'..=b'6' => d - b'0',
                _ => return Err(self.err(n, "epoch flag", "a digit 0-6", s)),
            },
        };
        let gap = col(line, year_at + time_w, flag_at - year_at - time_w);
        if !gap.trim().is_empty() {
            return Err(self.err(n, "epoch record", "blanks before the epoch flag", gap));
        }
        let count: usize = self.num(
            n,
            col(line, flag_at + 1, 3),
            "number of satellites",
            "an integer",
        )?;
        let event = (2..=5).contains(&flag);
        let t = if event && col(line, year_at, time_w).trim().is_empty() {
            None
        } else {
            Some(self.epoch_time(n, year_at, year_w)?)
        };
        let clock_at = if layout.v3 { 41 } else { 68 };
        let clock_offset_s = col(line, clock_at, 15)
            .trim()
            .parse::<f64>()
            .ok()
            .filter(|v| v.is_finite());
        let mut head = EpochHead {
            line: n,
            flag,
            clock_offset_s,
            count,
            t,
            sats: Vec::new(),
            next: n + 1,
        };
        if event || layout.v3 {
            return Ok(head);
        }
        // Version 2 satellite list: 12 a line from column 33, continued on lines whose first
        // 32 columns are blank; the rest of the list field (to column 68) must be blank.
        let mut cur = n;
        for k in 0..count {
            if k > 0 && k % 12 == 0 {
                cur += 1;
                let Some(&cl) = self.lines.get(cur) else {
                    return Err(self.err(
                        cur,
                        "satellite list continuation",
                        "another line",
                        "end of file",
                    ));
                };
                if !col(cl, 0, 32).trim().is_empty() || cl.len() > 68 {
                    return Err(self.err(
                        cur,
                        "satellite list continuation",
                        "32 blank columns and up to 12 satellites",
                        cl,
                    ));
                }
            }
            let s = col(self.lines[cur], 32 + 3 * (k % 12), 3);
            head.sats.push(self.sat_id(cur, s));
        }
        let used = if count == 0 { 0 } else { (count - 1) % 12 + 1 };
        let rest = col(self.lines[cur], 32 + 3 * used, 36 - 3 * used);
        if !rest.trim().is_empty() {
            return Err(self.err(
                cur,
                "satellite list",
                "as many satellites as the epoch line counts",
                rest,
            ));
        }
        head.next = cur + 1;
        Ok(head)
    }

    /// Index of the first line at or after `from` that parses as an epoch line (or the end).
    fn next_head(&self, from: usize, layout: Layout) -> usize {
        (from..self.lines.len())
            .find(|&j| {
                (!layout.v3 || self.lines[j].starts_with('>'))
                    && !self.is_blank(j)
                    && self.epoch_head(j, layout).is_ok()
            })
            .unwrap_or(self.lines.len())
    }

    /// Number of observation types of system `sys` (version 3), `None` when the header has
    /// none.
    fn types_of(&self, sys: char) -> Option<usize> {
        self.sys_counts
            .iter()
            .find(|(s, _)| *s == sys)
            .map(|(_, c)| *c)
    }

    /// The fields of one record line `n` that holds `n_fields` observations from column
    /// `start`; anything after them must be blank.
    fn record_line(
        &self,
        n: usize,
        start: usize,
        n_fields: usize,
        fields: &mut [Field],
    ) -> Result<(), ObsError> {
        let line = self.lines[n];
        let end = start + 16 * n_fields;
        let after = col(line, end, line.len().saturating_sub(end));
        if !after.trim().is_empty() {
            return Err(self.err(
                n,
                "observation record",
                "no more columns than the observation types fill",
                after,
            ));
        }
        for (j, f) in fields.iter_mut().enumerate().take(n_fields) {
            *f = self.field(n, line, start + 16 * j)?;
        }
        Ok(())
    }

    /// Could line `n` be a satellite record line (used to tell a damaged epoch line from a
    /// record line that moved)?
    fn is_record_line(&self, n: usize, layout: Layout) -> bool {
        let mut scratch = [Field::default(); 64];
        if layout.v3 {
            let Ok((sys, _)) = self.sat_id(n, col(self.lines[n], 0, 3)) else {
                return false;
            };
            match self.types_of(sys) {
                Some(c) => self
                    .record_line(n, 3, c.min(scratch.len()), &mut scratch)
                    .is_ok(),
                None => false,
            }
        } else {
            self.record_line(n, 0, 5, &mut scratch).is_ok()
        }
    }

    /// The observations of one satellite whose record starts at line `first`; `None` for a
    /// satellite that is not GPS or has no L1 pseudorange.
    fn sat_record(
        &self,
        first: usize,
        id: &Result<(char, u8), ObsError>,
        layout: Layout,
        map: &ObsMap,
        fields: &mut [Field],
    ) -> Result<Option<SatObservation>, ObsError> {
        fields.iter_mut().for_each(|f| *f = Field::default());
        let (sys, num) = if layout.v3 {
            self.sat_id(first, col(self.lines[first], 0, 3))?
        } else {
            match id {
                Ok(id) => *id,
                Err(e) => return Err(self.err_copy(e)),
            }
        };
        // Records of other systems are checked too (damage is reported wherever it is), but
        // not kept.
        if layout.v3 {
            if sys == 'G' {
                self.record_line(first, 3, layout.n_types, fields)?;
            } else if let Some(c) = self.types_of(sys) {
                let mut scratch = vec![Field::default(); c];
                self.record_line(first, 3, c, &mut scratch)?;
            }
        } else {
            for l in 0..layout.lines_per_sat() {
                let n_fields = (layout.n_types - 5 * l).min(5);
                self.record_line(first + l, 0, n_fields, &mut fields[5 * l..])?;
            }
        }
        if sys != 'G' {
            return Ok(None);
        }
        Ok(Prn::new(num).and_then(|p| self.sat_obs(p, fields, map)))
    }

    fn err_copy(&self, e: &ObsError) -> ObsError {
        match e {
            ObsError::Parse {
                path,
                line,
                field,
                expected,
                found,
            } => ObsError::Parse {
                path: path.clone(),
                line: *line,
                field,
                expected,
                found: found.clone(),
            },
            other => ObsError::Unsupported {
                path: self.path.to_path_buf(),
                what: other.to_string(),
            },
        }
    }

    /// All epochs after the header.
    #[allow(clippy::type_complexity)]
    fn epochs(
        &mut self,
        map: &ObsMap,
        layout: Layout,
    ) -> Result<(Vec<ObservationEpoch>, Vec<EpochInfo>), ObsError> {
        let mut out = Vec::new();
        let mut info = Vec::new();
        let mut fields = vec![Field::default(); layout.n_types];
        let lps = layout.lines_per_sat();
        let end = self.lines.len();
        let mut i = self.pos;
        while i < end {
            if self.is_blank(i) {
                i += 1;
                continue;
            }
            let head = match self.epoch_head(i, layout) {
                Ok(h) => h,
                Err(e) => {
                    self.damaged(e, Dropped::Epoch)?;
                    i = self.next_head(i + 1, layout);
                    continue;
                }
            };
            if (2..=5).contains(&head.flag) {
                // Event: `count` header-type records follow; none of them is an epoch line.
                let stop = (head.next + head.count).min(end);
                if let Some(j) = (head.next..stop).find(|&j| self.epoch_head(j, layout).is_ok()) {
                    let e = self.err(
                        head.line,
                        "number of special records",
                        "as many header lines as the event counts",
                        &format!("an epoch line at line {}", j + 1),
                    );
                    self.damaged(e, Dropped::Epoch)?;
                    i = j;
                } else if head.next + head.count > end {
                    let e = self.err(end, "event record", "another record line", "end of file");
                    self.damaged(e, Dropped::Epoch)?;
                    i = end;
                } else {
                    i = stop;
                }
                continue;
            }
            let next = self.next_head(head.next, layout);
            let need = head.count * lps;
            let have = next - head.next;
            if have < need {
                let e = if next == end {
                    // Named at the last line of the file, where it was cut.
                    self.err(
                        end - 1,
                        "observation record",
                        "another record line",
                        "end of file",
                    )
                } else {
                    self.err(
                        head.line,
                        "observation record",
                        "as many record lines as the listed satellites need",
                        &format!(
                            "{have} lines (for {need}) before the epoch line at line {}",
                            next + 1
                        ),
                    )
                };
                self.damaged(e, Dropped::Epoch)?;
                i = next;
                continue;
            }
            // Lines beyond the records: blank lines at the end of the file, or a damaged epoch
            // line right after the records, followed by its own records (or by the end of the
            // file). Anything else means record lines were split, joined or added (a blank
            // record line cannot be told from a blank line between epochs): the epoch cannot
            // be read safely.
            let extra = (head.next + need < next).then_some(head.next + need);
            if let Some(x) = extra {
                let trailing_blanks = next == end && (x..end).all(|j| self.is_blank(j));
                let damaged_head = !self.is_blank(x)
                    && !self.is_record_line(x, layout)
                    && (next == end || next - (x + 1) >= lps);
                if !(trailing_blanks || damaged_head) {
                    let e = self.err(
                        x,
                        "observation record",
                        "the record lines of the satellites listed in the epoch line",
                        &format!(
                            "{} lines (for {need}) after the epoch line at line {}",
                            next - head.next,
                            head.line + 1
                        ),
                    );
                    self.damaged(e, Dropped::Epoch)?;
                    i = next;
                    continue;
                }
            }
            let extra = extra.filter(|&x| !self.is_blank(x));
            let mut epoch = head.t.map(|t| ObservationEpoch {
                t_rx: t,
                sample: None,
                sats: Vec::with_capacity(head.count),
            });
            let mut first_err = None;
            let mut n_bad = 0;
            for q in 0..head.count {
                let first = head.next + q * lps;
                let id = head.sats.get(q).map_or(Ok(('G', 0)), |id| match id {
                    Ok(v) => Ok(*v),
                    Err(e) => Err(self.err_copy(e)),
                });
                match self.sat_record(first, &id, layout, map, &mut fields) {
                    Ok(Some(obs)) => {
                        if let Some(ep) = epoch.as_mut() {
                            ep.sats.push(obs);
                        }
                    }
                    Ok(None) => {}
                    Err(e) => {
                        n_bad += 1;
                        first_err.get_or_insert(e);
                    }
                }
            }
            let all_bad = n_bad > 0 && n_bad == head.count;
            if let Some(e) = first_err {
                let dropped = if all_bad {
                    Dropped::Epoch
                } else {
                    Dropped::Satellites(n_bad)
                };
                self.damaged(e, dropped)?;
            }
            if head.flag != 6 && !all_bad {
                if let Some(e) = epoch {
                    out.push(e);
                    info.push(EpochInfo {
                        flag: head.flag,
                        clock_offset_s: head.clock_offset_s,
                    });
                }
            }
            if let Some(x) = extra {
                if let Err(e) = self.epoch_head(x, layout) {
                    self.damaged(e, Dropped::Epoch)?;
                }
            }
            i = next;
        }
        Ok((out, info))
    }
}

/// Header values for [`write_obs_v305`].
#[derive(Debug, Clone, PartialEq)]
pub struct ObsWriterHeader {
    pub marker_name: String,
    /// Program that wrote the file (`PGM / RUN BY / DATE`).
    pub program: String,
    pub run_by: String,
    /// Creation date text, `yyyymmdd hhmmss UTC`.
    pub date: String,
    pub observer: String,
    pub agency: String,
    pub receiver_number: String,
    pub receiver_type: String,
    pub receiver_version: String,
    pub antenna_number: String,
    pub antenna_type: String,
    pub approx_position: Option<Position<Ecef>>,
    pub antenna_delta_hen_m: [f64; 3],
    pub interval_s: Option<f64>,
}

impl Default for ObsWriterHeader {
    fn default() -> Self {
        ObsWriterHeader {
            marker_name: "GNSSRX".into(),
            program: "gnssrx".into(),
            run_by: String::new(),
            date: "19800106 000000 UTC".into(),
            observer: String::new(),
            agency: String::new(),
            receiver_number: String::new(),
            receiver_type: "gnssrx".into(),
            receiver_version: env!("CARGO_PKG_VERSION").into(),
            antenna_number: String::new(),
            antenna_type: String::new(),
            approx_position: None,
            antenna_delta_hen_m: [0.0; 3],
            interval_s: None,
        }
    }
}

/// RINEX 3 signal-strength indicator (RINEX 3.05 section 5.7): 1 (<12 dB-Hz) ... 9 (>=54 dB-Hz),
/// `ssi = min(max(floor(cn0 / 6), 1), 9)`.
pub fn signal_strength_indicator(cn0_dbhz: f64) -> u8 {
    ((cn0_dbhz / 6.0).floor()).clamp(1.0, 9.0) as u8
}

fn header_line(out: &mut String, content: &str, label: &str) {
    let c: String = content.chars().take(60).collect();
    let _ = writeln!(out, "{c:<60}{label:<20}");
}

fn fmt_obs(out: &mut String, value: Option<f64>, lli: u8, ssi: Option<u8>) {
    let text = value
        .filter(|v| v.is_finite())
        .map(|v| format!("{v:14.3}"))
        .filter(|t| t.len() == 14);
    match text {
        Some(t) => {
            out.push_str(&t);
            if lli != 0 {
                let _ = write!(out, "{}", lli & 0x07);
            } else {
                out.push(' ');
            }
            match ssi {
                Some(s) => {
                    let _ = write!(out, "{s}");
                }
                None => out.push(' '),
            }
        }
        _ => out.push_str("                "),
    }
}

/// Render a RINEX 3.05 GPS observation file with the types C1C, L1C, D1C, S1C (LLI on L1C,
/// signal-strength indicators on C1C and L1C). Satellites within an epoch are written in PRN
/// order; a value that does not fit F14.3 is written blank.
pub fn format_obs_v305(header: &ObsWriterHeader, epochs: &[ObservationEpoch]) -> String {
    let mut out = String::new();
    header_line(
        &mut out,
        &format!(
            "{:9.2}{:11}{:<20}{:<20}",
            3.05, "", "OBSERVATION DATA", "G: GPS"
        ),
        "RINEX VERSION / TYPE",
    );
    header_line(
        &mut out,
        &format!(
            "{:<20}{:<20}{:<20}",
            header.program, header.run_by, header.date
        ),
        "PGM / RUN BY / DATE",
    );
    header_line(&mut out, &header.marker_name, "MARKER NAME");
    header_line(&mut out, "GEODETIC", "MARKER TYPE");
    header_line(
        &mut out,
        &format!("{:<20}{:<40}", header.observer, header.agency),
        "OBSERVER / AGENCY",
    );
    header_line(
        &mut out,
        &format!(
            "{:<20}{:<20}{:<20}",
            header.receiver_number, header.receiver_type, header.receiver_version
        ),
        "REC # / TYPE / VERS",
    );
    header_line(
        &mut out,
        &format!("{:<20}{:<20}", header.antenna_number, header.antenna_type),
        "ANT # / TYPE",
    );
    let p = header
        .approx_position
        .map(|p| p.to_array())
        .unwrap_or([0.0; 3]);
    header_line(
        &mut out,
        &format!("{:14.4}{:14.4}{:14.4}", p[0], p[1], p[2]),
        "APPROX POSITION XYZ",
    );
    let d = header.antenna_delta_hen_m;
    header_line(
        &mut out,
        &format!("{:14.4}{:14.4}{:14.4}", d[0], d[1], d[2]),
        "ANTENNA: DELTA H/E/N",
    );
    header_line(
        &mut out,
        &format!("G{:2}{:3} C1C L1C D1C S1C", "", 4),
        "SYS / # / OBS TYPES",
    );
    header_line(&mut out, "DBHZ", "SIGNAL STRENGTH UNIT");
    if let Some(i) = header.interval_s {
        header_line(&mut out, &format!("{i:10.3}"), "INTERVAL");
    }
    if let Some(first) = epochs.first() {
        let c = first.t_rx.to_utc(0);
        header_line(
            &mut out,
            &format!(
                "{:6}{:6}{:6}{:6}{:6}{:13.7}{:5}{:<3}",
                c.year, c.month, c.day, c.hour, c.minute, c.second, "", "GPS"
            ),
            "TIME OF FIRST OBS",
        );
    } else {
        header_line(
            &mut out,
            &format!(
                "{:6}{:6}{:6}{:6}{:6}{:13.7}{:5}{:<3}",
                1980, 1, 6, 0, 0, 0.0, "", "GPS"
            ),
            "TIME OF FIRST OBS",
        );
    }
    header_line(&mut out, "G L1C  0.00000", "SYS / PHASE SHIFT");
    header_line(&mut out, "  0", "GLONASS SLOT / FRQ #");
    header_line(
        &mut out,
        " C1C    0.000 C1P    0.000 C2C    0.000 C2P    0.000",
        "GLONASS COD/PHS/BIS",
    );
    header_line(&mut out, "", "END OF HEADER");
    for e in epochs {
        let c = e.t_rx.to_utc(0);
        let mut sats: Vec<&SatObservation> = e.sats.iter().collect();
        sats.sort_by_key(|s| s.prn);
        let _ = writeln!(
            out,
            "> {:4} {:02} {:02} {:02} {:02}{:11.7}  0{:3}",
            c.year,
            c.month,
            c.day,
            c.hour,
            c.minute,
            c.second,
            sats.len()
        );
        for s in sats {
            let ssi = s.cn0_dbhz.map(signal_strength_indicator);
            let _ = write!(out, "G{:02}", s.prn.0);
            fmt_obs(&mut out, Some(s.pseudorange_m), 0, ssi);
            fmt_obs(&mut out, s.carrier_phase_cycles, s.lli, ssi);
            fmt_obs(&mut out, s.doppler_hz, 0, None);
            fmt_obs(&mut out, s.cn0_dbhz, 0, None);
            let trimmed = out.trim_end_matches(' ').len();
            out.truncate(trimmed);
            out.push('\n');
        }
    }
    out
}

/// Write a RINEX 3.05 observation file (see [`format_obs_v305`]).
pub fn write_obs_v305(
    path: impl AsRef<Path>,
    header: &ObsWriterHeader,
    epochs: &[ObservationEpoch],
) -> Result<(), ObsError> {
    let path = path.as_ref();
    std::fs::write(path, format_obs_v305(header, epochs)).map_err(|source| ObsError::Io {
        path: path.to_path_buf(),
        source,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// A RINEX 2.10 file with 6 observation types (two lines per satellite), a satellite list
    /// continued on a second line, a GLONASS satellite, an event record and a blank-system PRN.
    fn v2_text() -> String {
        let mut t = String::from(
            "     2.10           OBSERVATION DATA    M (MIXED)           RINEX VERSION / TYPE
 -3976219.5082  3382372.5671  3652512.9849                  APPROX POSITION XYZ
        1.5000        0.0000        0.0000                  ANTENNA: DELTA H/E/N
     6    L1    C1    L2    P2    D1    S1                  # / TYPES OF OBSERV
    30.0000                                                 INTERVAL
  2005     4     2     0     0    0.0000000     GPS         TIME OF FIRST OBS
                                                            END OF HEADER
 05  4  2  0  0  0.0000000  0 13G 3G 7G 8G11G19G20G24G28G01G02G04G05
                                R01
",
        );
        // PRN 3: L1 with LLI 1, L2/P2 with LLI 4, Doppler, S1 on the continuation line.
        t.push_str(
            "  55923622.1601   24767686.375    43647388.2424   24767684.8224      -1234.567\n",
        );
        t.push_str("        45.000\n");
        t.push_str("   -691177.898    24361933.475\n");
        t.push_str("         2.000\n");
        for k in 0..11 {
            t.push_str(&format!(
                "{:14.3}  {:14.3}\n\n",
                k as f64,
                20_000_000.0 + k as f64
            ));
        }
        t.push_str(" 05  4  2  0  0 30.0000000  4  1\n");
        t.push_str("                    A COMMENT INSIDE THE DATA               COMMENT\n");
        t.push_str(" 05  4  2  0  0 30.0000000  0  2G 3  3\n");
        t.push_str("  55923622.160    24767686.375\n\n");
        t.push_str("        -1.000    21000000.000\n\n");
        t
    }

    #[test]
    fn epoch_flag_and_clock_offset_are_kept() {
        let mut t = String::from(
            "     2.10           OBSERVATION DATA    G (GPS)             RINEX VERSION / TYPE
     2    C1    L1                                          # / TYPES OF OBSERV
                                                            END OF HEADER
",
        );
        t.push_str(&format!(
            "{:<68}{:12.9}\n",
            " 05  4  2  0  0  0.0000000  0  1G03", 1.23456e-4
        ));
        t.push_str("  20000000.000    10000000.000\n");
        t.push_str(" 05  4  2  0  0 30.0000000  1  1G03\n");
        t.push_str("  20000001.000    10000005.000\n");
        let f = parse_obs(&t, Path::new("t.05o")).unwrap();
        assert_eq!(f.epochs.len(), 2);
        assert_eq!(
            f.epoch_info,
            vec![
                EpochInfo {
                    flag: 0,
                    clock_offset_s: Some(1.23456e-4)
                },
                EpochInfo {
                    flag: 1,
                    clock_offset_s: None
                }
            ]
        );
    }

    #[test]
    fn reads_v2_with_continuations_and_events() {
        let f = parse_obs(&v2_text(), Path::new("t.05o")).unwrap();
        assert_eq!(f.header.gps_obs_types, ["L1", "C1", "L2", "P2", "D1", "S1"]);
        assert_eq!(f.header.interval_s, Some(30.0));
        assert_eq!(f.header.antenna_delta_hen_m, [1.5, 0.0, 0.0]);
        let t0 = f.header.time_of_first_obs.unwrap();
        assert_eq!(t0.week(), 1316);
        assert_eq!(t0.tow_s(), 6.0 * 86400.0);
        assert_eq!(f.epochs.len(), 2);
        let e = &f.epochs[0];
        assert_eq!(e.t_rx, t0);
        // 12 GPS satellites kept, the GLONASS one skipped.
        assert_eq!(e.sats.len(), 12);
        let s3 = e.sats[0];
        assert_eq!(s3.prn, Prn(3));
        assert_eq!(s3.pseudorange_m, 24767686.375);
        assert_eq!(s3.carrier_phase_cycles, Some(55923622.160));
        assert_eq!(s3.lli, 1);
        assert_eq!(s3.doppler_hz, Some(-1234.567));
        assert_eq!(s3.cn0_dbhz, Some(45.0));
        assert_eq!(e.sats[1].cn0_dbhz, Some(2.0));
        assert_eq!(e.sats[11].prn, Prn(5));
        assert_eq!(e.sats[11].pseudorange_m, 20000009.0);
        // The blank-system satellite " 3" is GPS.
        let e1 = &f.epochs[1];
        assert_eq!(e1.sats.len(), 2);
        assert_eq!(e1.sats[1].prn, Prn(3));
        assert_eq!(e1.t_rx.seconds_since(t0), 30.0);
    }

    #[test]
    fn errors_name_line_and_field() {
        let bad = v2_text().replace("    20000002.000", "    2000x002.000");
        let e = parse_obs(&bad, Path::new("bad.05o")).unwrap_err();
        let msg = e.to_string();
        assert!(msg.starts_with("bad.05o:18: observation value"), "{msg}");
        let nav =
            "     2.10           N: GPS NAV DATA                         RINEX VERSION / TYPE\n";
        assert!(matches!(
            parse_obs(nav, Path::new("n")).unwrap_err(),
            ObsError::Unsupported { .. }
        ));
        let v2 = v2_text();
        let truncated = &v2[..v2.find("   -691177").unwrap()];
        let msg = parse_obs(truncated, Path::new("t"))
            .unwrap_err()
            .to_string();
        assert!(msg.contains("observation record"), "{msg}");
    }

    /// A damaged value drops one satellite; a damaged epoch line drops its epoch only; a split
    /// record line drops the epoch it is in (never a value read from the wrong columns).
    #[test]
    fn skips_damage_by_kind() {
        let v2 = v2_text();
        let clean = parse_obs(&v2, Path::new("t")).unwrap();
        let value = v2.replace("    20000002.000", "    2000x002.000");
        let r = parse_obs_with(&value, Path::new("t"), OnDamage::Skip).unwrap();
        assert_eq!(r.value.epochs.len(), 2);
        assert_eq!(r.value.epochs[0].sats.len(), 11);
        assert_eq!(r.value.epochs[1], clean.epochs[1]);
        assert_eq!(r.skipped.len(), 1);
        assert_eq!(
            (r.skipped[0].line, r.skipped[0].dropped),
            (18, Dropped::Satellites(1))
        );
        let head = v2.replace(
            " 05  4  2  0  0 30.0000000  0  2",
            " 05  4  2  0  0 30.00x0000  0  2",
        );
        let r = parse_obs_with(&head, Path::new("t"), OnDamage::Skip).unwrap();
        assert_eq!(r.value.epochs, clean.epochs[..1]);
        assert_eq!(r.skipped[0].dropped, Dropped::Epoch);
        assert!(
            r.skipped[0].error.contains("epoch second"),
            "{:?}",
            r.skipped
        );
        let split = v2.replacen("  24767686.375    4", "  24767\n686.375    4", 1);
        let r = parse_obs_with(&split, Path::new("t"), OnDamage::Skip).unwrap();
        assert_eq!(r.value.epochs, clean.epochs[1..]);
        assert_eq!(r.skipped.len(), 1);
        assert_eq!(r.skipped[0].dropped, Dropped::Epoch);
        assert!(parse_obs(&split, Path::new("t")).is_err());
        let v3 = format_obs_v305(&ObsWriterHeader::default(), &sample_epochs());
        let clean3 = parse_obs(&v3, Path::new("w")).unwrap();
        let second = v3.match_indices("\n> ").nth(1).unwrap().0 + 1;
        let bad3 = format!("{}){}", &v3[..second], &v3[second + 1..]);
        let r = parse_obs_with(&bad3, Path::new("w"), OnDamage::Skip).unwrap();
        assert_eq!(
            r.value.epochs,
            [clean3.epochs[0].clone(), clean3.epochs[2].clone()]
        );
        assert_eq!(r.skipped.len(), 1);
        assert_eq!(r.skipped[0].dropped, Dropped::Epoch);
    }

    fn sample_epochs() -> Vec<ObservationEpoch> {
        let t = GpsTime::new(2190, 518400.5);
        (0..3)
            .map(|k| ObservationEpoch {
                t_rx: t.add_seconds(k as f64),
                sample: None,
                sats: vec![
                    SatObservation {
                        prn: Prn(24),
                        pseudorange_m: 21_000_000.123 + k as f64,
                        carrier_phase_cycles: Some(110_000_000.456),
                        doppler_hz: Some(-1234.567),
                        cn0_dbhz: Some(45.25),
                        lli: if k == 1 { 1 } else { 0 },
                    },
                    SatObservation {
                        prn: Prn(3),
                        pseudorange_m: 23_000_000.5,
                        carrier_phase_cycles: None,
                        doppler_hz: Some(2500.0),
                        cn0_dbhz: None,
                        lli: 0,
                    },
                ],
            })
            .collect()
    }

    #[test]
    fn v305_write_read_back() {
        let epochs = sample_epochs();
        let hdr = ObsWriterHeader {
            approx_position: Some(Position::new(-3976219.1, 3382371.6, 3652511.1)),
            interval_s: Some(1.0),
            ..Default::default()
        };
        let text = format_obs_v305(&hdr, &epochs);
        for l in text.lines().take_while(|l| !l.contains("END OF HEADER")) {
            assert!(l.len() <= 80, "{l:?}");
        }
        let f = parse_obs(&text, Path::new("w.obs")).unwrap();
        assert_eq!(f.header.version, 3.05);
        assert_eq!(f.header.gps_obs_types, ["C1C", "L1C", "D1C", "S1C"]);
        assert_eq!(f.header.time_of_first_obs, Some(epochs[0].t_rx));
        assert_eq!(f.epochs.len(), 3);
        for (a, b) in f.epochs.iter().zip(&epochs) {
            assert!((a.t_rx.seconds_since(b.t_rx)).abs() < 1e-7);
            let mut bs = b.sats.clone();
            bs.sort_by_key(|s| s.prn);
            assert_eq!(a.sats.len(), bs.len());
            for (x, y) in a.sats.iter().zip(&bs) {
                assert_eq!(x.prn, y.prn);
                assert!((x.pseudorange_m - y.pseudorange_m).abs() < 1e-3);
                assert_eq!(
                    x.carrier_phase_cycles.is_some(),
                    y.carrier_phase_cycles.is_some()
                );
                assert_eq!(x.lli, y.lli);
                assert_eq!(x.doppler_hz, y.doppler_hz);
                assert_eq!(x.cn0_dbhz, y.cn0_dbhz);
            }
        }
        assert!(
            text.contains("G24  21000000.123 7 110000000.456 7     -1234.567          45.250\n")
        );
        assert!(text.contains("G24  21000001.123 7 110000000.45617"));
    }

    #[test]
    fn values_beyond_f14_3_are_blank() {
        let mut s = String::new();
        fmt_obs(&mut s, Some(1.0e11), 1, Some(7));
        fmt_obs(&mut s, Some(f64::NAN), 0, None);
        fmt_obs(&mut s, Some(-123456789.125), 1, Some(5));
        assert_eq!(s, format!("{:32}-123456789.12515", ""));
    }

    #[test]
    fn ssi_scale() {
        assert_eq!(signal_strength_indicator(5.0), 1);
        assert_eq!(signal_strength_indicator(45.0), 7);
        assert_eq!(signal_strength_indicator(60.0), 9);
    }

    proptest! {
        #[test]
        fn arbitrary_text_never_panics(s in "\\PC{0,400}") {
            let _ = parse_obs(&s, Path::new("p"));
        }

        #[test]
        fn mangled_files_never_panic(cut in 0usize..2000, junk in "[ -~\\n]{0,40}") {
            let v2 = v2_text();
            let mut t: String = v2.chars().take(cut).collect();
            t.push_str(&junk);
            t.push_str(&v2.chars().skip(cut).collect::<String>());
            let _ = parse_obs(&t, Path::new("p"));
        }
    }
}
