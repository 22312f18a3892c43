//! Simulator truth: what the receiver should measure, written as CSV beside the IF files.
//!
//! Inputs: rows filled by `sim::run` from the exact geometry ([`crate::sim::geometry`]) and the
//! trajectory. Outputs: [`Truth`] in memory, and CSV files with a header row whose column
//! names carry the units.
//! Units: s, m, m/s, m/s^2, deg (edge), cycles, Hz, dB-Hz, chips.
//!
//! Column definitions (per satellite, `*_sats.csv`, one row per satellite per epoch):
//! - `t_rx_s`: receiver-clock time since the first sample (sample index / sample rate).
//! - `tow_rx_s`: the same instant as a GPS time of week read on the receiver clock.
//! - `range_m`: geometric range (antenna at reception, satellite at transmission, Sagnac).
//! - `pseudorange_m` = c (t_rx - t_sv): receiver clock reading at reception minus the satellite
//!   clock reading at transmission; equals range + c (dt_rx - dt_sv) + iono + tropo
//!   + code_fault. A perfect receiver measures exactly this.
//! - `carrier_phase_cycles` = (range + c (dt_rx - dt_sv) - iono + tropo) / lambda_L1 (RINEX
//!   sign, zero integer ambiguity); `doppler_hz` = -d(carrier_phase_cycles)/d(t_rx).
//! - `code_phase_chips`: C/A code phase of the signal arriving at t_rx, in [0, 1023).
//! - `cn0_dbhz`: delivered C/N0; `signal_on` 0 during an outage or below the mask.
//! - `data_bit`: the LNAV bit (+1/-1) being received at t_rx.
//! - `sat_clock_s` (dt_sv, L1 C/A incl. relativistic and TGD), `rx_clock_s` (dt_rx).
//! - `sat_x_m..`: satellite position at transmission in the ECEF frame of reception.
//! - `code_fault_m`: the satellite code fault in force (scenario `[[fault]]`, a code delay
//!   with the carrier untouched), included in `pseudorange_m` and `code_phase_chips`; 0 when
//!   none. The carrier phase does not contain it, so code minus carrier shows the step.
//!
//! - Error terms (scenario `[errors]`; zero, or the receiver's model, under `ideal`):
//!   `orbit_radial_m`, `orbit_along_m`, `orbit_cross_m` (true minus broadcast orbit),
//!   `orbit_los_m` (its line-of-sight part), `sat_clock_error_m` (true minus broadcast clock,
//!   m), `iono_model_m` / `tropo_model_m` (the receiver's broadcast Klobuchar and Saastamoinen
//!   for the same line of sight), `iono_residual_m` / `tropo_residual_m` (truth minus model),
//!   `broadcast_residual_m` (orbit_los - clock error + both residuals: what a receiver using
//!   the broadcast models is left with), `mp_amplitude`, `mp_delay_chips`, `mp_phase_rad` (the
//!   reflected ray added to the IF) and `multipath_code_m` (its error envelope for a 0.4 chip
//!   coherent early-minus-late DLL, unfiltered; not part of `pseudorange_m`).
//!
//! Receiver truth (`*_truth.csv`): true GPS time since the start `t_s`, `tow_s`, the body
//! origin's ECEF position, velocity, acceleration, roll/pitch/heading relative to local NED,
//! and the receiver clock bias and drift at that instant.
//!
//! References: RINEX 3.04 section 5.2 (carrier phase sign), IS-GPS-200 20.3.3.3.3.

use crate::frames::{Ecef, Position, Vector};
use crate::signal::Prn;
use crate::sim::errors::Reflection;
use crate::time::GpsTime;
use std::io::Write;
use std::path::Path;

/// One receiver truth epoch.
#[derive(Debug, Clone, Copy)]
pub struct ReceiverTruthRow {
    /// True GPS time since the scenario start, s.
    pub t_s: f64,
    pub time: GpsTime,
    pub position: Position<Ecef>,
    pub velocity_m_s: Vector<Ecef>,
    pub acceleration_m_s2: Vector<Ecef>,
    /// Roll, pitch, heading relative to local NED, rad.
    pub roll_rad: f64,
    pub pitch_rad: f64,
    pub heading_rad: f64,
    pub clock_bias_s: f64,
    pub clock_drift_s_s: f64,
}

/// One satellite truth row.
#[derive(Debug, Clone, Copy)]
pub struct SatTruthRow {
    pub t_rx_s: f64,
    pub prn: Prn,
    pub range_m: f64,
    /// Includes `code_fault_m`.
    pub pseudorange_m: f64,
    /// Satellite code fault in force (scenario `[[fault]]`), m; 0 without one.
    pub code_fault_m: f64,
    pub carrier_phase_cycles: f64,
    pub doppler_hz: f64,
    pub code_phase_chips: f64,
    pub elevation_rad: f64,
    pub azimuth_rad: f64,
    /// Delivered C/N0, dB-Hz; `None` while the signal is off.
    pub cn0_dbhz: Option<f64>,
    pub iono_m: f64,
    pub tropo_m: f64,
    pub sat_clock_s: f64,
    pub rx_clock_s: f64,
    pub data_bit: i8,
    pub t_tx: GpsTime,
    pub sat_position: Position<Ecef>,
    /// True minus broadcast orbit: radial, along-track, cross-track, m.
    pub orbit_rac_m: [f64; 3],
    /// The orbit error on the line of sight (true minus broadcast range), m.
    pub orbit_los_m: f64,
    /// True minus broadcast satellite clock, m.
    pub sat_clock_error_m: f64,
    /// The broadcast Klobuchar delay for this line of sight, m (`iono_m` minus this is the
    /// residual after the broadcast correction).
    pub iono_model_m: f64,
    /// The receiver's Saastamoinen / Black-Eisner delay for this line of sight, m.
    pub tropo_model_m: f64,
    /// The reflected ray in force (scenario `[errors.multipath]`), or `None`.
    pub reflection: Option<Reflection>,
    /// Code error that ray gives a coherent early-minus-late DLL of 0.4 chip spacing on an
    /// unfiltered signal (the multipath error envelope), m; not in `pseudorange_m`.
    pub multipath_code_m: f64,
}

impl SatTruthRow {
    /// What a receiver using the broadcast orbit, clock and atmosphere models is left with
    /// (true minus modelled pseudorange), m: orbit on the line of sight, minus the clock error,
    /// plus the ionosphere and troposphere residuals (multipath and noise excluded).
    pub fn broadcast_residual_m(&self) -> f64 {
        self.orbit_los_m - self.sat_clock_error_m
            + (self.iono_m - self.iono_model_m)
            + (self.tropo_m - self.tropo_model_m)
    }
}

/// Truth of one antenna (one IF file).
#[derive(Debug, Clone, Default)]
pub struct AntennaTruth {
    pub receiver: String,
    pub antenna: String,
    pub satellites: Vec<SatTruthRow>,
}

impl AntennaTruth {
    /// Rows of one PRN in time order.
    pub fn rows_of(&self, prn: Prn) -> impl Iterator<Item = &SatTruthRow> {
        self.satellites.iter().filter(move |r| r.prn == prn)
    }

    /// PRNs present, ascending.
    pub fn prns(&self) -> Vec<Prn> {
        let mut v: Vec<Prn> = self.satellites.iter().map(|r| r.prn).collect();
        v.sort();
        v.dedup();
        v
    }
}

/// All truth of a run.
#[derive(Debug, Clone, Default)]
pub struct Truth {
    /// Receiver-clock reading of the first sample.
    pub start: Option<GpsTime>,
    pub sample_rate_hz: f64,
    /// Per receiver name, its trajectory truth.
    pub receivers: Vec<(String, Vec<ReceiverTruthRow>)>,
    pub antennas: Vec<AntennaTruth>,
}

fn io_err(path: &Path, e: std::io::Error) -> std::io::Error {
    std::io::Error::new(e.kind(), format!("{}: {e}", path.display()))
}

/// Write receiver truth rows as CSV.
pub fn write_receiver_csv(path: &Path, rows: &[ReceiverTruthRow]) -> std::io::Result<()> {
    let f = std::fs::File::create(path).map_err(|e| io_err(path, e))?;
    let mut w = std::io::BufWriter::new(f);
    writeln!(
        w,
        "t_s,week,tow_s,x_m,y_m,z_m,vx_m_s,vy_m_s,vz_m_s,ax_m_s2,ay_m_s2,az_m_s2,\
         roll_deg,pitch_deg,heading_deg,clock_bias_s,clock_drift_s_s"
    )?;
    for r in rows {
        let p = r.position.xyz_m;
        let v = r.velocity_m_s.xyz;
        let a = r.acceleration_m_s2.xyz;
        writeln!(
            w,
            "{:.6},{},{:.9},{:.4},{:.4},{:.4},{:.5},{:.5},{:.5},{:.5},{:.5},{:.5},{:.6},{:.6},{:.6},{:.12e},{:.12e}",
            r.t_s,
            r.time.week(),
            r.time.tow_s(),
            p.x,
            p.y,
            p.z,
            v.x,
            v.y,
            v.z,
            a.x,
            a.y,
            a.z,
            r.roll_rad.to_degrees(),
            r.pitch_rad.to_degrees(),
            r.heading_rad.to_degrees(),
            r.clock_bias_s,
            r.clock_drift_s_s
        )?;
    }
    w.flush().map_err(|e| io_err(path, e))
}

/// Write satellite truth rows as CSV; `start` is the receiver-clock time of the first sample.
pub fn write_satellite_csv(
    path: &Path,
    start: GpsTime,
    rows: &[SatTruthRow],
) -> std::io::Result<()> {
    let f = std::fs::File::create(path).map_err(|e| io_err(path, e))?;
    let mut w = std::io::BufWriter::new(f);
    writeln!(
        w,
        "t_rx_s,tow_rx_s,prn,range_m,pseudorange_m,carrier_phase_cycles,doppler_hz,\
         code_phase_chips,elevation_deg,azimuth_deg,cn0_dbhz,signal_on,iono_m,tropo_m,\
         sat_clock_s,rx_clock_s,data_bit,tow_tx_s,sat_x_m,sat_y_m,sat_z_m,code_fault_m,\
         orbit_radial_m,orbit_along_m,orbit_cross_m,orbit_los_m,sat_clock_error_m,\
         iono_model_m,tropo_model_m,iono_residual_m,tropo_residual_m,broadcast_residual_m,\
         mp_amplitude,mp_delay_chips,mp_phase_rad,multipath_code_m"
    )?;
    for r in rows {
        let s = r.sat_position.xyz_m;
        write!(
            w,
            "{:.6},{:.9},{},{:.4},{:.4},{:.4},{:.4},{:.5},{:.4},{:.4},{:.2},{},{:.4},{:.4},{:.12e},{:.12e},{},{:.12},{:.4},{:.4},{:.4},{:.4}",
            r.t_rx_s,
            start.add_seconds(r.t_rx_s).tow_s(),
            r.prn.0,
            r.range_m,
            r.pseudorange_m,
            r.carrier_phase_cycles,
            r.doppler_hz,
            r.code_phase_chips,
            r.elevation_rad.to_degrees(),
            r.azimuth_rad.to_degrees(),
            r.cn0_dbhz.unwrap_or(0.0),
            u8::from(r.cn0_dbhz.is_some()),
            r.iono_m,
            r.tropo_m,
            r.sat_clock_s,
            r.rx_clock_s,
            r.data_bit,
            r.t_tx.tow_s(),
            s.x,
            s.y,
            s.z,
            r.code_fault_m
        )?;
        let mp = r.reflection.unwrap_or(Reflection {
            amplitude: 0.0,
            delay_chips: 0.0,
            phase_rad: 0.0,
        });
        writeln!(
            w,
            ",{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.5},{:.5},{:.5},{:.4}",
            r.orbit_rac_m[0],
            r.orbit_rac_m[1],
            r.orbit_rac_m[2],
            r.orbit_los_m,
            r.sat_clock_error_m,
            r.iono_model_m,
            r.tropo_model_m,
            r.iono_m - r.iono_model_m,
            r.tropo_m - r.tropo_model_m,
            r.broadcast_residual_m(),
            mp.amplitude,
            mp.delay_chips,
            mp.phase_rad.rem_euclid(std::f64::consts::TAU),
            r.multipath_code_m
        )?;
    }
    w.flush().map_err(|e| io_err(path, e))
}

/// A receiver truth file that could not be read.
#[derive(Debug, thiserror::Error)]
pub enum TruthReadError {
    #[error("{path}: {source}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}:{line}: column '{column}': {reason}")]
    Field {
        path: String,
        line: usize,
        column: String,
        reason: String,
    },
}

/// Read a receiver truth CSV written by [`write_receiver_csv`] (columns found by name, so
/// files with extra columns are read too). Attitude and clock columns are optional.
pub fn read_receiver_csv(path: &Path) -> Result<Vec<ReceiverTruthRow>, TruthReadError> {
    let text = std::fs::read_to_string(path).map_err(|source| TruthReadError::Io {
        path: path.display().to_string(),
        source,
    })?;
    let field_err = |line: usize, column: &str, reason: String| TruthReadError::Field {
        path: path.display().to_string(),
        line,
        column: column.to_string(),
        reason,
    };
    let mut lines = text.lines();
    let header: Vec<&str> = lines
        .next()
        .ok_or_else(|| field_err(1, "header", "the file is empty".into()))?
        .split(',')
        .map(str::trim)
        .collect();
    let col = |name: &str| header.iter().position(|h| *h == name);
    let required = [
        "t_s", "week", "tow_s", "x_m", "y_m", "z_m", "vx_m_s", "vy_m_s", "vz_m_s",
    ];
    let mut idx = Vec::with_capacity(required.len());
    for name in required {
        idx.push(col(name).ok_or_else(|| field_err(1, name, "missing from the header".into()))?);
    }
    let optional = [
        "ax_m_s2",
        "ay_m_s2",
        "az_m_s2",
        "roll_deg",
        "pitch_deg",
        "heading_deg",
        "clock_bias_s",
        "clock_drift_s_s",
    ]
    .map(col);
    let mut rows = Vec::new();
    for (n, line) in lines.enumerate() {
        let line_no = n + 2;
        if line.trim().is_empty() {
            continue;
        }
        let cells: Vec<&str> = line.split(',').collect();
        let get = |i: usize, name: &str| -> Result<f64, TruthReadError> {
            let cell = cells
                .get(i)
                .ok_or_else(|| field_err(line_no, name, "missing".into()))?;
            cell.trim()
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| {
                    field_err(line_no, name, format!("expected a number, found '{cell}'"))
                })
        };
        let mut v = [0.0; 9];
        for (k, (&i, name)) in idx.iter().zip(required).enumerate() {
            v[k] = get(i, name)?;
        }
        let opt = |k: usize| -> Result<f64, TruthReadError> {
            match optional[k] {
                Some(i) => get(i, header[i]),
                None => Ok(0.0),
            }
        };
        rows.push(ReceiverTruthRow {
            t_s: v[0],
            time: GpsTime::new(v[1] as i32, v[2]),
            position: Position::new(v[3], v[4], v[5]),
            velocity_m_s: Vector::new(v[6], v[7], v[8]),
            acceleration_m_s2: Vector::new(opt(0)?, opt(1)?, opt(2)?),
            roll_rad: opt(3)?.to_radians(),
            pitch_rad: opt(4)?.to_radians(),
            heading_rad: opt(5)?.to_radians(),
            clock_bias_s: opt(6)?,
            clock_drift_s_s: opt(7)?,
        });
    }
    Ok(rows)
}

/// Pseudorange (m) and carrier phase (cycles) of one satellite at receiver-clock time
/// `t_rx_s` (s since the first sample), linear between its truth rows (`rows`: one PRN, in
/// time order, e.g. `AntennaTruth::rows_of(prn).collect()`); `None` outside their span. At the
/// 10 Hz default rate the range departs from linearity by well under 1 mm.
pub fn sat_truth_at(rows: &[&SatTruthRow], t_rx_s: f64) -> Option<(f64, f64)> {
    let i = rows.partition_point(|r| r.t_rx_s <= t_rx_s);
    if i == 0 || i >= rows.len() {
        return None;
    }
    let (a, b) = (rows[i - 1], rows[i]);
    let w = (t_rx_s - a.t_rx_s) / (b.t_rx_s - a.t_rx_s);
    let lerp = |x: f64, y: f64| x + w * (y - x);
    Some((
        lerp(a.pseudorange_m, b.pseudorange_m),
        lerp(a.carrier_phase_cycles, b.carrier_phase_cycles),
    ))
}

/// Truth position and velocity at GPS time `t`, interpolated linearly between the rows
/// around it (rows sorted by time); `None` outside the rows' span.
pub fn truth_at(rows: &[ReceiverTruthRow], t: GpsTime) -> Option<(Position<Ecef>, Vector<Ecef>)> {
    let after = rows.partition_point(|r| r.time.seconds_since(t) < 0.0);
    if after == rows.len() {
        let last = rows.last()?;
        return (last.time.seconds_since(t).abs() < 1e-6)
            .then_some((last.position, last.velocity_m_s));
    }
    let b = &rows[after];
    if after == 0 {
        return (b.time.seconds_since(t).abs() < 1e-6).then_some((b.position, b.velocity_m_s));
    }
    let a = &rows[after - 1];
    let span = b.time.seconds_since(a.time);
    let w = if span > 0.0 {
        t.seconds_since(a.time) / span
    } else {
        0.0
    };
    let p = a.position.xyz_m + (b.position.xyz_m - a.position.xyz_m) * w;
    let v = a.velocity_m_s.xyz + (b.velocity_m_s.xyz - a.velocity_m_s.xyz) * w;
    Some((Position::from_vec(p), Vector::from_vec(v)))
}
