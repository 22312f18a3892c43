//! IMU files with a stated clock, kind, body axes and interval convention; the simulator's
//! IMU file; the IMU mounting (lever arm and rotation) parsed from command-line strings.
//!
//! Inputs: a CSV file (optional `#` header lines, one column-name row, one row per sample) and
//! [`ImuReadOptions`] for what the file itself does not say.
//! Outputs: an [`ImuFile`]: the clock, and one [`ImuRecord`] per row (a typed [`ImuStamp`] at
//! the *end* of the interval the row covers, the interval length and the increments in FRD
//! body axes); [`ImuFile::samples_since`] gives the strapdown's [`ImuSample`]s relative to an
//! epoch on the same clock.
//!
//! # Format
//! ```text
//! # axes = FRD                   (FRD default; FLU and RFU are mapped to FRD)
//! # interval = ending            (the stamp ends the row's interval, default; or `starting`)
//! # gps_week = 2190              (only with a gps_tow_s column and no gps_week column)
//! # sample_rate_hz = 4000000     (required with rx_sample: the receiver's sample rate)
//! gps_week,gps_tow_s,dt_s,dv_x_m_s,dv_y_m_s,dv_z_m_s,dtheta_x_rad,dtheta_y_rad,dtheta_z_rad
//! ```
//! - Time column, which is also the clock: `gps_tow_s` (GPS time, with a `gps_week` column or
//!   the `# gps_week` line), `rx_sample` (the receiver's sample counter, an integer), or the
//!   untyped `time_s` / `t_s` (seconds from an origin the caller states in
//!   [`ImuReadOptions::time_s_origin`]; without it the file is refused).
//! - `dt_s` (optional): the interval length. Without it the interval is the spacing to the
//!   previous row (`ending`) or to the next one (`starting`); the first (last) row takes its
//!   neighbour's spacing.
//! - Exactly six sensor columns of one kind: increments `dv_{x,y,z}_m_s` and
//!   `dtheta_{x,y,z}_rad`, or mean rates `f_{x,y,z}_m_s2` (alias `_mps2`) and
//!   `w_{x,y,z}_rad_s` (alias `_radps`) over the interval.
//!
//! Any other column or header key, time not increasing, a gap (a spacing above 1.5 times the
//! interval), a non-number, NaN or infinity, or a mean rate at or above the saturation limit
//! of [`ImuReadOptions`] is an [`ImuError::Field`] naming the file, line and column.
//!
//! # Clocks
//! An IMU disciplined by the receiver's PPS stamps GPS time; one latched by the front end
//! stamps the receiver's sample counter. The simulator's `<receiver>_imu.csv`
//! ([`write_gps_file`]) is a perfectly synchronised IMU: true GPS time at the end of each
//! interval, `gps_week` and `gps_tow_s` columns, increments in FRD, so reading it back gives
//! the written stamps, intervals and increments bit for bit.
//!
//! # Mounting
//! [`ImuMounting`]: the lever arm from the body origin to the IMU in body FRD axes (m) and the
//! body-to-IMU rotation as roll, pitch, yaw (deg, aerospace ZYX: `C = Rz(yaw) Ry(pitch)
//! Rx(roll)`), parsed from `"X,Y,Z"` and `"R,P,Y"` (for `--imu-lever-arm`, `--imu-rotation`).
//!
//! Units: s, m/s, rad, m/s^2, rad/s; degrees only in the mounting strings.
//! References: IEEE Std 1293-2018 / 952-1997 (IMU output conventions); Groves, *Principles of
//! GNSS, Inertial, and Multisensor Integrated Navigation Systems*, 2nd ed., sec. 2.2 (body
//! frames), 4.1 (increments and rates); gnss-ins-sim's file conventions (shared
//! `ins/README.md`).

use crate::inertial::imu::{ImuError, ImuSample};
use crate::time::GpsTime;
use crate::units::SampleIndex;
use std::io::{BufRead, Write};
use std::path::Path;

/// Default saturation limit of the accelerometers, m/s^2 (16 g, a common MEMS full scale).
pub const DEFAULT_MAX_SPECIFIC_FORCE_M_S2: f64 = 16.0 * 9.806_65;
/// Default saturation limit of the gyros, rad/s (2000 deg/s, a common MEMS full scale).
pub const DEFAULT_MAX_ANGULAR_RATE_RAD_S: f64 = 2000.0 * std::f64::consts::PI / 180.0;
/// A spacing above this many intervals is a gap.
pub const MAX_SPACING_INTERVALS: f64 = 1.5;

/// Which clock stamped the samples.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ImuClock {
    /// GPS system time.
    Gps,
    /// The receiver's sample counter at `sample_rate_hz`.
    Receiver { sample_rate_hz: f64 },
}

/// A time on one of the two clocks.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ImuStamp {
    /// GPS time.
    Gps(GpsTime),
    /// A sample of the receiver's clock.
    Receiver(SampleIndex),
}

/// Body axes of a file's columns.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Axes {
    /// x forward, y right, z down (the project's body frame).
    Frd,
    /// x forward, y left, z up.
    Flu,
    /// x right, y forward, z up.
    Rfu,
}

impl Axes {
    /// The vector `v` given in these axes, in FRD.
    pub fn to_frd(self, v: [f64; 3]) -> [f64; 3] {
        match self {
            Axes::Frd => v,
            Axes::Flu => [v[0], -v[1], -v[2]],
            Axes::Rfu => [v[1], v[0], -v[2]],
        }
    }
}

/// Whether a row's stamp ends or starts the interval it covers.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Interval {
    /// The row covers `(t - dt, t]`.
    Ending,
    /// The row covers `[t, t + dt)`.
    Starting,
}

/// The clock of an untyped `time_s` column: the stamp of `time_s = 0`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TimeOrigin {
    /// `time_s` is seconds of GPS time after this instant.
    Gps(GpsTime),
    /// `time_s` is seconds of the receiver's clock after this sample.
    Receiver {
        at_zero: SampleIndex,
        sample_rate_hz: f64,
    },
}

/// What the caller states about a file that does not say it itself.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImuReadOptions {
    /// Clock of an untyped `time_s` / `t_s` column.
    pub time_s_origin: Option<TimeOrigin>,
    /// Interval convention when the file has no `# interval` line (default: ending).
    pub interval: Option<Interval>,
    /// Axes when the file has no `# axes` line (default: FRD).
    pub axes: Option<Axes>,
    /// Accelerometer saturation, m/s^2.
    pub max_specific_force_m_s2: f64,
    /// Gyro saturation, rad/s.
    pub max_angular_rate_rad_s: f64,
}

impl Default for ImuReadOptions {
    fn default() -> Self {
        ImuReadOptions {
            time_s_origin: None,
            interval: None,
            axes: None,
            max_specific_force_m_s2: DEFAULT_MAX_SPECIFIC_FORCE_M_S2,
            max_angular_rate_rad_s: DEFAULT_MAX_ANGULAR_RATE_RAD_S,
        }
    }
}

/// One row: increments over the interval ending at `end`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImuRecord {
    /// End of the interval.
    pub end: ImuStamp,
    /// Interval length, s.
    pub dt_s: f64,
    /// Delta-velocity, FRD, m/s.
    pub delta_velocity_m_s: [f64; 3],
    /// Delta-angle, FRD, rad.
    pub delta_angle_rad: [f64; 3],
}

/// A read IMU file.
#[derive(Debug, Clone, PartialEq)]
pub struct ImuFile {
    /// The clock of every stamp.
    pub clock: ImuClock,
    /// The axes the file was written in (the records are in FRD).
    pub axes: Axes,
    /// The file's interval convention (the records are normalised to interval ends).
    pub interval: Interval,
    /// True when the file held mean rates (converted to increments).
    pub rates: bool,
    /// The rows.
    pub records: Vec<ImuRecord>,
}

impl ImuStamp {
    /// Seconds from `epoch` to `self`; `None` when the clocks differ.
    pub fn seconds_since(self, epoch: ImuStamp, clock: ImuClock) -> Option<f64> {
        match (self, epoch, clock) {
            (ImuStamp::Gps(a), ImuStamp::Gps(b), _) => Some(a.seconds_since(b)),
            (
                ImuStamp::Receiver(a),
                ImuStamp::Receiver(b),
                ImuClock::Receiver { sample_rate_hz },
            ) => Some((a.0 as i128 - b.0 as i128) as f64 / sample_rate_hz),
            _ => None,
        }
    }
}

impl ImuFile {
    /// The strapdown's samples, `t_s` counted from `epoch` (which must be on the file's clock).
    pub fn samples_since(&self, epoch: ImuStamp) -> Option<Vec<ImuSample>> {
        self.records
            .iter()
            .map(|r| {
                Some(ImuSample {
                    t_s: r.end.seconds_since(epoch, self.clock)?,
                    dt_s: r.dt_s,
                    delta_velocity_m_s: r.delta_velocity_m_s,
                    delta_angle_rad: r.delta_angle_rad,
                })
            })
            .collect()
    }
}

/// The columns of the simulator's IMU file.
pub const GPS_FILE_COLUMNS: &str =
    "gps_week,gps_tow_s,dt_s,dv_x_m_s,dv_y_m_s,dv_z_m_s,dtheta_x_rad,dtheta_y_rad,dtheta_z_rad";

/// Write `records` (stamped on `clock`) as an increment file in FRD with `ending` intervals
/// (shortest round-trip decimals: reading it back gives the same numbers).
pub fn write_records(path: &Path, clock: ImuClock, records: &[ImuRecord]) -> Result<(), ImuError> {
    let io_err = |source| ImuError::Io {
        path: path.to_path_buf(),
        source,
    };
    let file = std::fs::File::create(path).map_err(io_err)?;
    let mut w = std::io::BufWriter::new(file);
    // FRD and `ending` are the defaults, so the GPS-stamped file needs no `#` line and stays one
    // header row plus one row per sample.
    let sensors = "dv_x_m_s,dv_y_m_s,dv_z_m_s,dtheta_x_rad,dtheta_y_rad,dtheta_z_rad";
    match clock {
        ImuClock::Gps => writeln!(w, "gps_week,gps_tow_s,dt_s,{sensors}"),
        ImuClock::Receiver { sample_rate_hz } => {
            writeln!(
                w,
                "# sample_rate_hz = {sample_rate_hz}\nrx_sample,dt_s,{sensors}"
            )
        }
    }
    .map_err(io_err)?;
    for r in records {
        match (r.end, clock) {
            (ImuStamp::Gps(t), ImuClock::Gps) => write!(w, "{},{},", t.week(), t.tow_s()),
            (ImuStamp::Receiver(s), ImuClock::Receiver { .. }) => write!(w, "{},", s.0),
            _ => {
                return Err(ImuError::InvalidField {
                    field: "end",
                    reason: format!("a stamp {:?} not on the file's clock {clock:?}", r.end),
                })
            }
        }
        .map_err(io_err)?;
        let [a, b, c] = r.delta_velocity_m_s;
        let [d, e, f] = r.delta_angle_rad;
        writeln!(w, "{},{a},{b},{c},{d},{e},{f}", r.dt_s).map_err(io_err)?;
    }
    w.flush().map_err(io_err)
}

/// The simulator's IMU file: `samples` (stamped in true GPS time since `start`) written with
/// GPS stamps `start + t_s`.
pub fn write_gps_file(path: &Path, start: GpsTime, samples: &[ImuSample]) -> Result<(), ImuError> {
    let records: Vec<ImuRecord> = samples.iter().map(|s| gps_record(start, s)).collect();
    write_records(path, ImuClock::Gps, &records)
}

/// The record of a sample stamped `t_s` seconds after `start` (GPS time).
pub fn gps_record(start: GpsTime, s: &ImuSample) -> ImuRecord {
    ImuRecord {
        end: ImuStamp::Gps(start.add_seconds(s.t_s)),
        dt_s: s.dt_s,
        delta_velocity_m_s: s.delta_velocity_m_s,
        delta_angle_rad: s.delta_angle_rad,
    }
}

/// Which column a name is.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Col {
    Week,
    Tow,
    RxSample,
    TimeS,
    Dt,
    /// (sensor 0 = accel, 1 = gyro; axis; rate?)
    Sensor(usize, usize, bool),
}

fn classify(name: &str) -> Option<Col> {
    let axis = |c: &str| match c {
        "x" => Some(0),
        "y" => Some(1),
        "z" => Some(2),
        _ => None,
    };
    Some(match name {
        "gps_week" => Col::Week,
        "gps_tow_s" => Col::Tow,
        "rx_sample" => Col::RxSample,
        "time_s" | "t_s" => Col::TimeS,
        "dt_s" => Col::Dt,
        _ => {
            let (stem, unit) = name.split_at(name.find('_')?);
            let rest = &unit[1..];
            let (ax, unit) = rest.split_at(rest.find('_')?);
            let a = axis(ax)?;
            match (stem, &unit[1..]) {
                ("dv", "m_s") => Col::Sensor(0, a, false),
                ("dtheta", "rad") => Col::Sensor(1, a, false),
                ("f", "m_s2" | "mps2") => Col::Sensor(0, a, true),
                ("w", "rad_s" | "radps") => Col::Sensor(1, a, true),
                _ => return None,
            }
        }
    })
}

/// The raw stamp of a row before the interval convention is applied.
#[derive(Debug, Clone, Copy)]
enum Raw {
    Gps(GpsTime),
    Rx(u64),
}

/// A parsed row: line, stamp, `dt_s` column, the six sensor values, the untyped `time_s`.
type RawRow = (usize, Raw, Option<f64>, [f64; 6], Option<f64>);

/// Read an IMU file (see the module doc for the format).
pub fn read_file(path: &Path, opts: &ImuReadOptions) -> Result<ImuFile, ImuError> {
    let file = std::fs::File::open(path).map_err(|source| ImuError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let err = |line: usize, field: &str, reason: String| ImuError::Field {
        path: path.to_path_buf(),
        line,
        field: field.to_string(),
        reason,
    };
    let mut axes: Option<Axes> = None;
    let mut interval: Option<Interval> = None;
    let mut header_week: Option<i32> = None;
    let mut rate: Option<f64> = None;
    let mut cols: Vec<(String, Col)> = Vec::new();
    let mut raw: Vec<RawRow> = Vec::new();
    let mut has_rates = None;
    for (i, line) in std::io::BufReader::new(file).lines().enumerate() {
        let n = i + 1;
        let line = line.map_err(|source| ImuError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let t = line.trim();
        if t.is_empty() {
            continue;
        }
        if cols.is_empty() {
            if let Some(h) = t.strip_prefix('#') {
                let Some((k, v)) = h.split_once('=') else {
                    continue; // a comment
                };
                let (k, v) = (k.trim(), v.trim());
                match k {
                    "axes" => {
                        axes = Some(match v {
                            "FRD" => Axes::Frd,
                            "FLU" => Axes::Flu,
                            "RFU" => Axes::Rfu,
                            _ => return Err(err(n, k, format!("`{v}`: expected FRD, FLU or RFU"))),
                        })
                    }
                    "interval" => {
                        interval = Some(match v {
                            "ending" => Interval::Ending,
                            "starting" => Interval::Starting,
                            _ => {
                                return Err(err(
                                    n,
                                    k,
                                    format!("`{v}`: expected ending or starting"),
                                ))
                            }
                        })
                    }
                    "gps_week" => {
                        header_week = Some(v.parse().map_err(|_| {
                            err(n, k, format!("`{v}`: expected a full GPS week number"))
                        })?)
                    }
                    "sample_rate_hz" => {
                        let r: f64 = v.parse().unwrap_or(f64::NAN);
                        if !(r.is_finite() && r > 0.0) {
                            return Err(err(n, k, format!("`{v}`: expected a rate > 0 in Hz")));
                        }
                        rate = Some(r);
                    }
                    _ => {
                        return Err(err(
                            n,
                            k,
                            "unknown header key: expected axes, interval, gps_week or \
                             sample_rate_hz"
                                .into(),
                        ))
                    }
                }
                continue;
            }
            for name in t.split(',').map(str::trim) {
                let c = classify(name).ok_or_else(|| {
                    err(
                        n,
                        name,
                        "unknown column: expected gps_week, gps_tow_s, rx_sample, time_s, dt_s, \
                         dv_{x,y,z}_m_s, dtheta_{x,y,z}_rad, f_{x,y,z}_m_s2 or w_{x,y,z}_rad_s"
                            .into(),
                    )
                })?;
                if cols.iter().any(|(_, d)| *d == c) {
                    return Err(err(n, name, "column given twice".into()));
                }
                if let Col::Sensor(_, _, r) = c {
                    if has_rates.is_some_and(|h| h != r) {
                        return Err(err(n, name, "mixes rates and increments".into()));
                    }
                    has_rates = Some(r);
                }
                cols.push((name.to_string(), c));
            }
            check_columns(&cols, header_week, rate, opts).map_err(|(f, r)| err(n, &f, r))?;
            continue;
        }
        let fields: Vec<&str> = t.split(',').map(str::trim).collect();
        if fields.len() != cols.len() {
            return Err(err(
                n,
                "row",
                format!(
                    "{} fields, expected {} (one per column)",
                    fields.len(),
                    cols.len()
                ),
            ));
        }
        let mut week = header_week;
        let (mut tow, mut rx, mut time_s, mut dt) = (None, None, None, None);
        let mut v = [0.0; 6];
        for ((name, c), f) in cols.iter().zip(&fields) {
            if *c == Col::RxSample || *c == Col::Week {
                let x: i64 = f
                    .parse()
                    .map_err(|_| err(n, name, format!("`{f}` is not an integer")))?;
                if x < 0 {
                    return Err(err(n, name, format!("{x}: expected >= 0")));
                }
                if *c == Col::Week {
                    week = Some(x as i32);
                } else {
                    rx = Some(x as u64);
                }
                continue;
            }
            let x: f64 = f
                .parse()
                .map_err(|_| err(n, name, format!("`{f}` is not a number")))?;
            if !x.is_finite() {
                return Err(err(n, name, format!("{x}: expected a finite number")));
            }
            match *c {
                Col::Tow => tow = Some(x),
                Col::TimeS => time_s = Some(x),
                Col::Dt => {
                    if x <= 0.0 {
                        return Err(err(n, name, format!("{x}: expected an interval > 0")));
                    }
                    dt = Some(x)
                }
                Col::Sensor(s, a, _) => v[3 * s + a] = x,
                _ => {}
            }
        }
        let stamp = match (tow, rx, time_s, opts.time_s_origin) {
            (Some(tow), _, _, _) => {
                if !(0.0..604_800.0).contains(&tow) {
                    return Err(err(
                        n,
                        "gps_tow_s",
                        format!("{tow}: expected 0 <= tow < 604800"),
                    ));
                }
                Raw::Gps(GpsTime::new(week.unwrap_or(0), tow))
            }
            (_, Some(s), _, _) => Raw::Rx(s),
            (_, _, Some(t), Some(TimeOrigin::Gps(t0))) => Raw::Gps(t0.add_seconds(t)),
            (
                _,
                _,
                Some(t),
                Some(TimeOrigin::Receiver {
                    at_zero,
                    sample_rate_hz,
                }),
            ) => {
                let s = at_zero.0 as f64 + (t * sample_rate_hz).round();
                if s < 0.0 {
                    return Err(err(
                        n,
                        "time_s",
                        format!("{t}: before the receiver's sample 0"),
                    ));
                }
                Raw::Rx(s as u64)
            }
            _ => unreachable_columns(),
        };
        raw.push((n, stamp, dt, v, time_s));
    }
    if cols.is_empty() {
        return Err(err(1, "header", "no column-name row".into()));
    }
    let clock = match raw.first().map(|r| r.1) {
        Some(Raw::Rx(_)) => ImuClock::Receiver {
            sample_rate_hz: rate
                .or(match opts.time_s_origin {
                    Some(TimeOrigin::Receiver { sample_rate_hz, .. }) => Some(sample_rate_hz),
                    _ => None,
                })
                .unwrap_or(1.0),
        },
        _ => ImuClock::Gps,
    };
    let axes = axes.or(opts.axes).unwrap_or(Axes::Frd);
    let interval = interval.or(opts.interval).unwrap_or(Interval::Ending);
    let rates = has_rates.unwrap_or(false);
    let secs = |a: Raw, b: Raw| match (a, b, clock) {
        (Raw::Gps(a), Raw::Gps(b), _) => a.seconds_since(b),
        (Raw::Rx(a), Raw::Rx(b), ImuClock::Receiver { sample_rate_hz }) => {
            (a as i128 - b as i128) as f64 / sample_rate_hz
        }
        _ => f64::NAN,
    };
    let time_field = cols
        .iter()
        .find(|(_, c)| matches!(c, Col::Tow | Col::RxSample | Col::TimeS))
        .map(|(name, _)| name.clone())
        .unwrap_or_default();
    // Spacings and their checks.
    let k = raw.len();
    // An untyped time column is differenced as written (small numbers, no GPS-week rounding).
    let spacing: Vec<f64> = (1..k)
        .map(|j| match (raw[j].4, raw[j - 1].4) {
            (Some(b), Some(a)) => b - a,
            _ => secs(raw[j].1, raw[j - 1].1),
        })
        .collect();
    let nominal = spacing.first().copied();
    for j in 1..k {
        let s = spacing[j - 1];
        let (line, _, dt, _, _) = raw[j];
        if s.is_nan() || s <= 0.0 {
            return Err(err(
                line,
                &time_field,
                format!("time goes backwards or repeats ({s} s after the previous row)"),
            ));
        }
        let expected = dt.or(nominal).unwrap_or(s);
        if s > MAX_SPACING_INTERVALS * expected {
            return Err(err(
                line,
                &time_field,
                format!("a gap of {s} s after the previous row (expected {expected} s)"),
            ));
        }
    }
    let mut records = Vec::with_capacity(k);
    for j in 0..k {
        let (line, stamp, dt_col, v, _) = raw[j];
        let neighbour = match interval {
            Interval::Ending => spacing.get(j.wrapping_sub(1)).or(spacing.first()),
            Interval::Starting => spacing.get(j).or(spacing.last()),
        };
        let Some(dt_s) = dt_col.or(neighbour.copied()) else {
            return Err(err(
                line,
                "dt_s",
                "one row and no dt_s column: no interval".into(),
            ));
        };
        let end = match interval {
            Interval::Ending => stamp,
            Interval::Starting => match (raw.get(j + 1).map(|r| r.1), stamp) {
                (Some(next), _) if dt_col.is_none() => next,
                (_, Raw::Gps(t)) => Raw::Gps(t.add_seconds(dt_s)),
                (_, Raw::Rx(s)) => {
                    let ImuClock::Receiver { sample_rate_hz } = clock else {
                        unreachable_columns()
                    };
                    Raw::Rx(s + (dt_s * sample_rate_hz).round() as u64)
                }
            },
        };
        let scale = if rates { dt_s } else { 1.0 };
        for (s, limit) in [
            (0, opts.max_specific_force_m_s2),
            (1, opts.max_angular_rate_rad_s),
        ] {
            for a in 0..3 {
                let mean_rate = v[3 * s + a] * if rates { 1.0 } else { 1.0 / dt_s };
                if mean_rate.abs() >= limit {
                    let name = cols
                        .iter()
                        .find(|(_, c)| matches!(c, Col::Sensor(ss, aa, _) if *ss == s && *aa == a))
                        .map(|(n, _)| n.as_str())
                        .unwrap_or("");
                    return Err(err(
                        line,
                        name,
                        format!("saturated: mean rate {mean_rate} at or above the limit {limit}"),
                    ));
                }
            }
        }
        let dv = axes.to_frd([v[0] * scale, v[1] * scale, v[2] * scale]);
        let dth = axes.to_frd([v[3] * scale, v[4] * scale, v[5] * scale]);
        records.push(ImuRecord {
            end: match end {
                Raw::Gps(t) => ImuStamp::Gps(t),
                Raw::Rx(s) => ImuStamp::Receiver(SampleIndex(s)),
            },
            dt_s,
            delta_velocity_m_s: dv,
            delta_angle_rad: dth,
        });
    }
    Ok(ImuFile {
        clock,
        axes,
        interval,
        rates,
        records,
    })
}

/// [`check_columns`] guarantees a time column; this marks the arms it excludes.
fn unreachable_columns() -> ! {
    unreachable!("the column check guarantees one time column")
}

/// Check the column set: one time column with what it needs, six sensor columns.
fn check_columns(
    cols: &[(String, Col)],
    header_week: Option<i32>,
    rate: Option<f64>,
    opts: &ImuReadOptions,
) -> Result<(), (String, String)> {
    let has = |c: Col| cols.iter().any(|(_, d)| *d == c);
    let times = [Col::Tow, Col::RxSample, Col::TimeS]
        .iter()
        .filter(|c| has(**c))
        .count();
    if times != 1 {
        return Err((
            "time".into(),
            "expected exactly one time column: gps_tow_s, rx_sample or time_s".into(),
        ));
    }
    if has(Col::Tow) && !has(Col::Week) && header_week.is_none() {
        return Err((
            "gps_tow_s".into(),
            "needs a gps_week column or a `# gps_week = W` header line".into(),
        ));
    }
    if has(Col::Week) && !has(Col::Tow) {
        return Err(("gps_week".into(), "without a gps_tow_s column".into()));
    }
    if has(Col::RxSample) && rate.is_none() {
        return Err((
            "rx_sample".into(),
            "needs a `# sample_rate_hz = R` header line (the receiver's sample rate)".into(),
        ));
    }
    if has(Col::TimeS) && opts.time_s_origin.is_none() {
        return Err((
            "time_s".into(),
            "does not say its clock: state the GPS time or receiver sample of time_s = 0 \
             (ImuReadOptions::time_s_origin)"
                .into(),
        ));
    }
    let sensors = cols
        .iter()
        .filter(|(_, c)| matches!(c, Col::Sensor(..)))
        .count();
    if sensors != 6 {
        return Err((
            "sensors".into(),
            format!("{sensors} sensor columns: expected three accelerometer and three gyro axes"),
        ));
    }
    Ok(())
}

/// Where the IMU sits on the body and how it is turned.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImuMounting {
    /// From the body origin to the IMU, body FRD axes, m.
    pub lever_arm_m: [f64; 3],
    /// Body-to-IMU rotation: roll, pitch, yaw, deg (ZYX).
    pub rotation_deg: [f64; 3],
}

/// A mounting string could not be parsed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{flag} `{value}`: {reason}")]
pub struct MountingError {
    /// The command-line flag.
    pub flag: &'static str,
    /// What was given.
    pub value: String,
    /// What was expected.
    pub reason: String,
}

fn three(flag: &'static str, value: &str, unit: &str) -> Result<[f64; 3], MountingError> {
    let e = |reason: String| MountingError {
        flag,
        value: value.to_string(),
        reason,
    };
    let parts: Vec<&str> = value.split(',').map(str::trim).collect();
    if parts.len() != 3 {
        return Err(e(format!(
            "expected three comma-separated numbers in {unit}"
        )));
    }
    let mut out = [0.0; 3];
    for (o, p) in out.iter_mut().zip(&parts) {
        *o = p
            .parse::<f64>()
            .ok()
            .filter(|x| x.is_finite())
            .ok_or_else(|| e(format!("`{p}` is not a finite number ({unit})")))?;
    }
    Ok(out)
}

impl ImuMounting {
    /// Parse `--imu-lever-arm X,Y,Z` (m) and `--imu-rotation R,P,Y` (deg); `None` is zero.
    pub fn parse(lever_arm: Option<&str>, rotation: Option<&str>) -> Result<Self, MountingError> {
        let lever_arm_m = match lever_arm {
            Some(s) => three("--imu-lever-arm", s, "m")?,
            None => [0.0; 3],
        };
        let rotation_deg = match rotation {
            Some(s) => three("--imu-rotation", s, "deg")?,
            None => [0.0; 3],
        };
        if rotation_deg[1].abs() > 90.0 {
            return Err(MountingError {
                flag: "--imu-rotation",
                value: rotation.unwrap_or_default().to_string(),
                reason: format!("pitch {} deg: expected -90..=90", rotation_deg[1]),
            });
        }
        Ok(ImuMounting {
            lever_arm_m,
            rotation_deg,
        })
    }

    /// The body-to-IMU rotation `C = Rz(yaw) Ry(pitch) Rx(roll)`.
    pub fn body_to_imu(&self) -> nalgebra::Rotation3<f64> {
        let [r, p, y] = self.rotation_deg.map(f64::to_radians);
        nalgebra::Rotation3::from_euler_angles(r, p, y)
    }
}
