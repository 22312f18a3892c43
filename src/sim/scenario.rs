//! Scenario files: everything the simulator needs, in one TOML document.
//!
//! Inputs: a TOML file (or string). Unknown keys are rejected: the error names the file, the
//! line and the key (toml's own position report), and every value is checked by
//! [`Scenario::validate`] with an error naming the field and what was expected.
//! Outputs: a [`Scenario`] value; [`Scenario::default_static`] builds the built-in scenario
//! used by `gnssrx demo` and by tests.
//! Units: SI, with the unit in every field name (`duration_s`, `sample_rate_hz`, `dbhz`);
//! angles in degrees at this edge.
//!
//! A complete, commented example is `testdata/scenarios/static.toml`. The tables:
//!
//! ```toml
//! name = "static"                 # optional label, copied into the outputs
//! duration_s = 40.0               # length of the IF file(s), s (0 < d <= 86400)
//! seed = 1                        # noise, clock and IMU random streams (same seed: same bytes)
//! nav_data = "lnav"               # "lnav" (subframes 1-5) or "pilot" (no data bits)
//! subframes_4_5 = "full"          # "full" (almanac, iono/UTC pages) or "empty": words 3-10
//!                                 # of subframes 4 and 5 all zero, as gps-sdr-sim writes them
//!
//! [start]                         # the receiver-clock reading of the first sample
//! week = 2190                     # full GPS week ...
//! tow_s = 518400.0                # ... and time of week, s
//! # utc = "2022-01-01T00:00:00"   # or a UTC date instead of week/tow_s
//! # leap_seconds = 18             # GPS - UTC for `utc` (default 18)
//!
//! [output]
//! sample_rate_hz = 4.0e6
//! if_hz = 0.0                     # centre of the signal in the file (real formats need > 1.1 MHz)
//! format = "ci8"                  # ci8, ci16, cf32, ri8, ri16, rf32, cu8, r2, c2, wav
//! bits = 8                        # optional: quantiser bits (<= the format's width)
//! agc_rms = 25.0                  # optional: RMS per component before quantisation, format units
//! lowpass_hz = 2.0e6              # optional: front-end low-pass one-sided bandwidth, Hz
//! noise = true                    # false: no thermal noise, the AGC scales the signal sum
//!
//! [constellation]
//! source = "nominal"              # 24-slot SPS PS constellation, or "rinex"
//! # rinex = "../../shared/testdata/rinex/brdc0010.22n"   # with source = "rinex"; relative
//!                                 # paths are taken from the scenario file's folder
//!
//! [satellites]
//! elevation_mask_deg = 5.0        # all satellites above this elevation at some time ...
//! # prns = [1, 5, 10]             # ... or exactly these
//! # max_count = 10                # keep the highest ones
//! # unhealthy = [7]               # broadcast SV health 63 for these (signals still sent)
//!
//! [cn0]
//! dbhz = 45.0                     # fixed C/N0 ...
//! # zenith_dbhz = 50.0            # ... or an elevation model: zenith - horizon_loss (1 - sin el)
//! # horizon_loss_db = 10.0
//! # staircase = { step_db = -2.0, every_s = 5.0, floor_dbhz = 15.0 }
//! # [[cn0.outage]]  start_s = 10.0, duration_s = 10.0, prns = []     # [] = all satellites
//! # [[cn0.fade]]    start_s = 5.0, duration_s = 1.0, depth_db = 10.0, prns = [3]
//!
//! [atmosphere]
//! iono = true                     # Klobuchar (code delay, carrier advance)
//! tropo = true                    # standard troposphere
//!
//! [errors]                        # optional: truth against the broadcast models (sim::errors)
//! preset = "ideal"                # "ideal" (default: broadcast orbits, the receiver's
//!                                 # atmosphere), "modern" or "seed-1996"; any field overrides:
//! # orbit_radial_rms_m = 0.2      # orbit error RMS (radial, along, cross), m
//! # orbit_along_rms_m = 0.8
//! # orbit_cross_rms_m = 0.5
//! # clock_rms_m = 0.5             # satellite clock error RMS, m
//! # iono_scale_rms = 0.25         # relative RMS of the truth ionosphere about Klobuchar
//! # tropo_zenith_rms_m = 0.06     # zenith wet delay variation RMS, m
//! # tropo_humidity = 0.6          # relative humidity of the truth troposphere
//! # [errors.multipath]            # one reflected ray per satellite, added to the IF
//! # amplitude_db = -24.0          # at 0 deg elevation, falling by slope_db_per_deg
//! # slope_db_per_deg = 0.2
//! # delay_chips = 0.1
//! # phase_rate_hz = 0.01          # relative carrier phase rate; phase_rad at the start
//! # spread = true                 # per-satellite random delay/rate factors and start phase
//! # enabled = false               # multipath off whatever the preset
//! # own_atmosphere = false        # (in [errors]) the receiver's models as the truth atmosphere
//!
//! [[fault]]                       # optional, any number: a satellite-side code anomaly
//! prn = 7                         # the satellite (must be one of the simulated ones)
//! start_s = 20.0                  # from this receiver time, s ...
//! # duration_s = 5.0              # ... for this long (default: to the end)
//! pseudorange_step_m = 50.0       # code delay step, m (carrier phase untouched)
//!
//! [[receiver]]                    # one or more; each gets its own clock and noise
//! name = "rx"
//! [receiver.trajectory]           # see sim::trajectory (static, segments, circle, ...)
//! kind = "static"
//! lat_deg = 35.0
//! lon_deg = 139.0
//! [receiver.clock]                # see sim::clock (bias_s, drift_s_s, preset = "tcxo"/"ocxo")
//! preset = "tcxo"
//! [receiver.imu]                  # optional; see sim::imu (rate_hz, grade)
//! rate_hz = 200.0
//! grade = "tactical"
//! [[receiver.antenna]]            # optional; default one antenna at the body origin
//! name = "main"
//! lever_arm_m = [0.0, 0.0, 0.0]   # body frame: x forward, y right, z down
//!
//! [truth]
//! receiver_rate_hz = 100.0
//! satellite_rate_hz = 10.0
//! ```
//!
//! References: TOML v1.0.0; the fields' physical meaning is defined in the modules that use
//! them (`geometry`, `synth`, `constellation`, motion's `trajectory` and `clock`).

use crate::io::SampleFormat;
use crate::sim::clock::ClockConfig;
use crate::sim::errors::ErrorsConfig;
use crate::sim::imu::ImuConfig;
use crate::sim::synth::Quantiser;
use crate::sim::trajectory::{StaticConfig, TrajectoryConfig};
use crate::time::{CalendarTime, GpsTime};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Longest scenario, s (one day: the synthetic ephemerides and the clock grid cover it).
pub const MAX_DURATION_S: f64 = 86_400.0;
/// Default GPS - UTC for a `utc` start (IS-GPS-200 20.3.3.5.2.4; 18 s since 2017-01-01).
pub const DEFAULT_LEAP_SECONDS: i32 = 18;

/// Why a scenario could not be used.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// The file could not be read.
    #[error("scenario {path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// The TOML is malformed, a key is unknown or a value has the wrong type (toml's message
    /// names the line, the column and the key).
    #[error("scenario {path}: {message}")]
    Parse { path: PathBuf, message: String },
    /// A value is out of range or inconsistent with another.
    #[error("scenario {path}: field `{field}`: {reason}")]
    Invalid {
        path: PathBuf,
        field: String,
        reason: String,
    },
}

/// The start of the scenario: the receiver-clock reading at the first sample.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct StartConfig {
    /// Full GPS week number (with `tow_s`).
    #[serde(default)]
    pub week: Option<i32>,
    /// Time of week, s (with `week`).
    #[serde(default)]
    pub tow_s: Option<f64>,
    /// UTC date and time `YYYY-MM-DDTHH:MM:SS[.fff][Z]` (instead of week/tow_s).
    #[serde(default)]
    pub utc: Option<String>,
    /// GPS - UTC, s, for `utc` (default 18).
    #[serde(default)]
    pub leap_seconds: Option<i32>,
}

/// The IF output.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutputConfig {
    /// Sample rate, Hz (complex samples per second for complex formats).
    pub sample_rate_hz: f64,
    /// Intermediate frequency: the frequency in the file of a zero-Doppler L1 signal, Hz.
    #[serde(default)]
    pub if_hz: f64,
    /// Sample format (io::SampleFormat names: ci8, ci16, cf32, ri8, ri16, rf32, cu8, r2, c2, wav).
    pub format: SampleFormat,
    /// Quantiser bits, at most the format's width (default: the format's width).
    #[serde(default)]
    pub bits: Option<u8>,
    /// AGC level: RMS per component of signal plus noise before quantisation, in the format's
    /// units (default: the quantiser's [`Quantiser::default_rms`]).
    #[serde(default)]
    pub agc_rms: Option<f64>,
    /// Front-end low-pass filter one-sided bandwidth, Hz (absent: no filter, white noise).
    #[serde(default)]
    pub lowpass_hz: Option<f64>,
    /// Thermal noise on (default). `false`: the samples are the sum of the signals alone, and
    /// the AGC scales that sum to `agc_rms` (C/N0 then sets only the satellites' relative
    /// amplitudes).
    #[serde(default = "default_true")]
    pub noise: bool,
}

/// Where the satellites come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum ConstellationSource {
    /// The nominal 24-slot constellation with synthetic ephemerides.
    #[default]
    Nominal,
    /// The ephemerides of a RINEX navigation file (`rinex`).
    Rinex,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct ConstellationConfig {
    #[serde(default)]
    pub source: ConstellationSource,
    /// RINEX 2/3 GPS navigation file (with `source = "rinex"`), relative to the scenario file.
    #[serde(default)]
    pub rinex: Option<PathBuf>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SatelliteSelection {
    /// Satellites above this elevation at some time during the scenario are simulated; each is
    /// silent while below it, deg.
    #[serde(default = "default_mask_deg")]
    pub elevation_mask_deg: f64,
    /// Exactly these PRNs (still silent while below the mask).
    #[serde(default)]
    pub prns: Option<Vec<u8>>,
    /// Keep at most this many, the highest at the start.
    #[serde(default)]
    pub max_count: Option<usize>,
    /// PRNs broadcast as unhealthy: SV health 63 in subframe 1, in their almanac pages and in
    /// `nav.rnx`; their signals are still transmitted. (A RINEX constellation keeps the health
    /// of its records in any case.)
    #[serde(default)]
    pub unhealthy: Vec<u8>,
}

fn default_mask_deg() -> f64 {
    5.0
}

impl Default for SatelliteSelection {
    fn default() -> Self {
        SatelliteSelection {
            elevation_mask_deg: default_mask_deg(),
            prns: None,
            max_count: None,
            unhealthy: Vec::new(),
        }
    }
}

/// A C/N0 staircase: `step_db` every `every_s` seconds from the start, not below `floor_dbhz`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Staircase {
    pub step_db: f64,
    pub every_s: f64,
    #[serde(default)]
    pub floor_dbhz: Option<f64>,
}

/// A complete signal blockage.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Outage {
    pub start_s: f64,
    pub duration_s: f64,
    /// Affected PRNs (empty: all).
    #[serde(default)]
    pub prns: Vec<u8>,
}

/// An attenuation of `depth_db`, raised-cosine shaped over `duration_s`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Fade {
    pub start_s: f64,
    pub duration_s: f64,
    pub depth_db: f64,
    #[serde(default)]
    pub prns: Vec<u8>,
}

/// Carrier-to-noise density of each satellite.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Cn0Config {
    /// Fixed C/N0, dB-Hz (or give `zenith_dbhz`).
    #[serde(default)]
    pub dbhz: Option<f64>,
    /// Elevation model: C/N0 = zenith_dbhz - horizon_loss_db (1 - sin el), dB-Hz.
    #[serde(default)]
    pub zenith_dbhz: Option<f64>,
    /// Loss towards the horizon of the elevation model, dB (default 10).
    #[serde(default)]
    pub horizon_loss_db: Option<f64>,
    #[serde(default)]
    pub staircase: Option<Staircase>,
    #[serde(default)]
    pub outage: Vec<Outage>,
    #[serde(default)]
    pub fade: Vec<Fade>,
}

impl Default for Cn0Config {
    fn default() -> Self {
        Cn0Config {
            dbhz: Some(45.0),
            zenith_dbhz: None,
            horizon_loss_db: None,
            staircase: None,
            outage: Vec::new(),
            fade: Vec::new(),
        }
    }
}

impl Cn0Config {
    /// C/N0 of `prn` at time `t_s` and elevation `el_rad`, dB-Hz; `None` during an outage.
    pub fn dbhz_at(&self, prn: u8, t_s: f64, el_rad: f64) -> Option<f64> {
        let applies = |prns: &[u8]| prns.is_empty() || prns.contains(&prn);
        if self
            .outage
            .iter()
            .any(|o| applies(&o.prns) && t_s >= o.start_s && t_s < o.start_s + o.duration_s)
        {
            return None;
        }
        let mut c = match (self.dbhz, self.zenith_dbhz) {
            (Some(d), _) => d,
            (None, Some(z)) => z - self.horizon_loss_db.unwrap_or(10.0) * (1.0 - el_rad.sin()),
            (None, None) => 45.0,
        };
        if let Some(s) = &self.staircase {
            c += s.step_db * (t_s / s.every_s).floor().max(0.0);
            if let Some(f) = s.floor_dbhz {
                c = c.max(f);
            }
        }
        for f in &self.fade {
            if applies(&f.prns) && t_s >= f.start_s && t_s < f.start_s + f.duration_s {
                let x = (t_s - f.start_s) / f.duration_s;
                c -= f.depth_db * 0.5 * (1.0 - (std::f64::consts::TAU * x).cos());
            }
        }
        Some(c)
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AtmosphereConfig {
    #[serde(default = "default_true")]
    pub iono: bool,
    #[serde(default = "default_true")]
    pub tropo: bool,
}

fn default_true() -> bool {
    true
}

impl Default for AtmosphereConfig {
    fn default() -> Self {
        AtmosphereConfig {
            iono: true,
            tropo: true,
        }
    }
}

/// Navigation data modulated on the signals.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum NavDataMode {
    /// LNAV subframes 1-5 (IS-GPS-200 20.3.2).
    #[default]
    Lnav,
    /// No data bits (every bit +1): for tests that isolate tracking.
    Pilot,
}

/// What words 3-10 of subframes 4 and 5 carry.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Subframes45 {
    /// Almanac pages, subframe 4 page 18 (ionosphere, UTC), page 25 (IS-GPS-200 20.3.3.5).
    #[default]
    Full,
    /// All-zero data bits in words 3-10, TLM and HOW as usual, as the simulator gps-sdr-sim
    /// writes them. The HOW's solved bits 23-24 end word 2 in D29 = D30 = 0, so words 3-10
    /// (parity IS-GPS-200 20.3.5.2 of zero data after D29* = D30* = 0) are all zero: no bit
    /// transitions from word 3 of subframe 4 to the end of subframe 5.
    Empty,
}

/// A satellite-side code anomaly: the code of `prn` is delayed by `pseudorange_step_m` from
/// receiver time `start_s` (for `duration_s`, or to the end). Only the code (pseudorange and
/// code phase) moves; the carrier phase and Doppler are untouched, as for a satellite code
/// clock fault that the navigation message does not describe (the case RAIM must catch). Every
/// antenna and receiver of the scenario sees it. The step takes effect at the first sample at
/// or after `start_s`; the satellite truth's `pseudorange_m` and `code_phase_chips` include it,
/// and its `code_fault_m` column gives the step in force.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CodeFault {
    pub prn: u8,
    /// Receiver-clock time of the step, s after the first sample.
    pub start_s: f64,
    /// Length of the fault, s (absent: to the end of the scenario).
    #[serde(default)]
    pub duration_s: Option<f64>,
    /// Added code delay, m (positive: longer pseudorange).
    pub pseudorange_step_m: f64,
}

/// Largest code fault accepted, m (a few chips beyond any RAIM case; 1 ms of code is 300 km).
pub const MAX_CODE_FAULT_M: f64 = 10_000.0;

impl CodeFault {
    /// The step in force at receiver time `t_s`, m.
    pub fn step_at(&self, t_s: f64) -> f64 {
        let end = self.start_s + self.duration_s.unwrap_or(f64::INFINITY);
        if t_s >= self.start_s && t_s < end {
            self.pseudorange_step_m
        } else {
            0.0
        }
    }
}

/// One antenna of a receiver: its phase centre in the body frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AntennaConfig {
    pub name: String,
    /// Lever arm from the body origin, m, body axes (x forward, y right, z down).
    #[serde(default)]
    pub lever_arm_m: [f64; 3],
}

/// One receiver: a vehicle (trajectory), its oscillator and its antennas. Each antenna gets
/// its own IF file and noise; antennas of one receiver share its clock.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReceiverConfig {
    pub name: String,
    pub trajectory: TrajectoryConfig,
    #[serde(default)]
    pub clock: ClockConfig,
    #[serde(default)]
    pub antenna: Vec<AntennaConfig>,
    /// Optional IMU on the vehicle (see `sim::imu`): written as `<name>_imu.csv` (with the
    /// error model) and `<name>_imu_ideal.csv` (error-free).
    #[serde(default)]
    pub imu: Option<ImuConfig>,
}

impl ReceiverConfig {
    /// The antennas, or one at the body origin named "main" when none is listed.
    pub fn antennas(&self) -> Vec<AntennaConfig> {
        if self.antenna.is_empty() {
            vec![AntennaConfig {
                name: "main".into(),
                lever_arm_m: [0.0; 3],
            }]
        } else {
            self.antenna.clone()
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TruthConfig {
    #[serde(default = "default_rx_rate")]
    pub receiver_rate_hz: f64,
    #[serde(default = "default_sat_rate")]
    pub satellite_rate_hz: f64,
}

fn default_rx_rate() -> f64 {
    100.0
}
fn default_sat_rate() -> f64 {
    10.0
}

impl Default for TruthConfig {
    fn default() -> Self {
        TruthConfig {
            receiver_rate_hz: default_rx_rate(),
            satellite_rate_hz: default_sat_rate(),
        }
    }
}

/// A complete scenario (see the module documentation for the file layout).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    #[serde(default)]
    pub name: Option<String>,
    pub duration_s: f64,
    #[serde(default)]
    pub seed: u64,
    #[serde(default)]
    pub nav_data: NavDataMode,
    /// Content of subframes 4 and 5 with `nav_data = "lnav"` (default "full").
    #[serde(default)]
    pub subframes_4_5: Subframes45,
    pub start: StartConfig,
    pub output: OutputConfig,
    #[serde(default)]
    pub constellation: ConstellationConfig,
    #[serde(default)]
    pub satellites: SatelliteSelection,
    #[serde(default)]
    pub cn0: Cn0Config,
    #[serde(default)]
    pub atmosphere: AtmosphereConfig,
    /// Error budget of the truth against the broadcast models (`[errors]`; default `ideal`).
    #[serde(default)]
    pub errors: ErrorsConfig,
    /// Satellite code faults (`[[fault]]` tables).
    #[serde(default)]
    pub fault: Vec<CodeFault>,
    pub receiver: Vec<ReceiverConfig>,
    #[serde(default)]
    pub truth: TruthConfig,
    /// Folder that relative paths are resolved against (the scenario file's folder).
    #[serde(skip)]
    pub base_dir: PathBuf,
    /// The file this scenario came from (for messages).
    #[serde(skip)]
    pub source_path: PathBuf,
}

fn parse_utc(s: &str) -> Option<CalendarTime> {
    let s = s.trim().trim_end_matches('Z');
    let (date, time) = s.split_once(['T', ' ']).unwrap_or((s, "00:00:00"));
    let mut d = date.split('-');
    let year = d.next()?.parse().ok()?;
    let month = d.next()?.parse().ok()?;
    let day = d.next()?.parse().ok()?;
    let mut t = time.split(':');
    let hour = t.next()?.parse().ok()?;
    let minute = t.next().unwrap_or("0").parse().ok()?;
    let second = t.next().unwrap_or("0").parse().ok()?;
    if d.next().is_some() || t.next().is_some() {
        return None;
    }
    let c = CalendarTime::new(year, month, day, hour, minute, second);
    c.validate().ok()?;
    Some(c)
}

impl Scenario {
    /// Read and validate a scenario file.
    pub fn from_file(path: &Path) -> Result<Scenario, ScenarioError> {
        let text = std::fs::read_to_string(path).map_err(|source| ScenarioError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let base = path.parent().unwrap_or(Path::new(".")).to_path_buf();
        Scenario::from_toml(&text, path, &base)
    }

    /// Parse and validate scenario text; `path` names it in messages, `base_dir` resolves
    /// relative paths.
    pub fn from_toml(text: &str, path: &Path, base_dir: &Path) -> Result<Scenario, ScenarioError> {
        let mut s: Scenario = toml::from_str(text).map_err(|e: toml::de::Error| {
            let message = match e.span() {
                Some(span) => {
                    let before = &text[..span.start.min(text.len())];
                    let line = before.matches('\n').count() + 1;
                    let column = before.len() - before.rfind('\n').map_or(0, |i| i + 1) + 1;
                    format!("line {line}, column {column}: {}", e.message())
                }
                None => e.message().to_string(),
            };
            ScenarioError::Parse {
                path: path.to_path_buf(),
                message,
            }
        })?;
        s.base_dir = base_dir.to_path_buf();
        s.source_path = path.to_path_buf();
        s.validate()?;
        Ok(s)
    }

    fn invalid(&self, field: &str, reason: impl Into<String>) -> ScenarioError {
        ScenarioError::Invalid {
            path: self.source_path.clone(),
            field: field.to_string(),
            reason: reason.into(),
        }
    }

    /// The GPS time (receiver clock) of the first sample.
    pub fn start_time(&self) -> Result<GpsTime, ScenarioError> {
        let st = &self.start;
        match (st.week, st.tow_s, &st.utc) {
            (Some(w), Some(tow), None) => {
                if !(0..=10_000).contains(&w) {
                    return Err(self.invalid("start.week", format!("expected 0..=10000, got {w}")));
                }
                if !(tow.is_finite() && (0.0..604_800.0).contains(&tow)) {
                    return Err(self.invalid(
                        "start.tow_s",
                        format!("expected 0 <= tow_s < 604800, got {tow}"),
                    ));
                }
                Ok(GpsTime::new(w, tow))
            }
            (None, None, Some(u)) => {
                let c = parse_utc(u).ok_or_else(|| {
                    self.invalid(
                        "start.utc",
                        format!("expected YYYY-MM-DDTHH:MM:SS (UTC), got {u:?}"),
                    )
                })?;
                Ok(GpsTime::from_utc(
                    c,
                    st.leap_seconds.unwrap_or(DEFAULT_LEAP_SECONDS),
                ))
            }
            _ => Err(self.invalid(
                "start",
                "give either `week` and `tow_s`, or `utc` (and optionally `leap_seconds`)",
            )),
        }
    }

    /// The quantiser of the output.
    pub fn quantiser(&self) -> Result<Quantiser, ScenarioError> {
        Quantiser::for_format(self.output.format, self.output.bits)
            .map_err(|r| self.invalid("output.bits", r))
    }

    /// Check every value; the error names the field and what was expected.
    pub fn validate(&self) -> Result<(), ScenarioError> {
        if !(self.duration_s.is_finite()
            && self.duration_s > 0.0
            && self.duration_s <= MAX_DURATION_S)
        {
            return Err(self.invalid(
                "duration_s",
                format!(
                    "expected 0 < duration_s <= {MAX_DURATION_S}, got {}",
                    self.duration_s
                ),
            ));
        }
        self.start_time()?;
        let o = &self.output;
        if !(o.sample_rate_hz.is_finite() && (1.0e6..=100.0e6).contains(&o.sample_rate_hz)) {
            return Err(self.invalid(
                "output.sample_rate_hz",
                format!("expected 1e6..=1e8 Hz, got {}", o.sample_rate_hz),
            ));
        }
        if !(o.if_hz.is_finite() && o.if_hz.abs() < o.sample_rate_hz / 2.0) {
            return Err(self.invalid(
                "output.if_hz",
                format!("expected |if_hz| < sample_rate_hz / 2, got {}", o.if_hz),
            ));
        }
        if !o.format.is_complex() {
            let band = 1.1e6;
            if o.if_hz < band || o.if_hz + band > o.sample_rate_hz / 2.0 {
                return Err(self.invalid(
                    "output.if_hz",
                    format!(
                        "a real format needs 1.1 MHz <= if_hz <= sample_rate_hz/2 - 1.1 MHz \
                         so the signal does not fold; got {} at {} Hz",
                        o.if_hz, o.sample_rate_hz
                    ),
                ));
            }
        }
        self.quantiser()?;
        if let Some(a) = o.agc_rms {
            if !(a.is_finite() && a > 0.0) {
                return Err(self.invalid("output.agc_rms", format!("expected > 0, got {a}")));
            }
        }
        if let Some(b) = o.lowpass_hz {
            if !(b.is_finite() && b >= 0.6e6 && b <= o.sample_rate_hz / 2.0) {
                return Err(self.invalid(
                    "output.lowpass_hz",
                    format!("expected 0.6 MHz <= lowpass_hz <= sample_rate_hz / 2, got {b}"),
                ));
            }
        }
        match (self.constellation.source, &self.constellation.rinex) {
            (ConstellationSource::Rinex, None) => {
                return Err(self.invalid(
                    "constellation.rinex",
                    "source = \"rinex\" needs the navigation file path `rinex`",
                ))
            }
            (ConstellationSource::Nominal, Some(_)) => {
                return Err(self.invalid(
                    "constellation.rinex",
                    "a RINEX path was given but source = \"nominal\"; set source = \"rinex\"",
                ))
            }
            _ => {}
        }
        let sel = &self.satellites;
        if !(sel.elevation_mask_deg.is_finite() && (-90.0..90.0).contains(&sel.elevation_mask_deg))
        {
            return Err(self.invalid(
                "satellites.elevation_mask_deg",
                format!("expected -90..90 deg, got {}", sel.elevation_mask_deg),
            ));
        }
        let check_prns = |field: &str, prns: &[u8]| -> Result<(), ScenarioError> {
            match prns.iter().find(|p| !(1..=32).contains(*p)) {
                Some(p) => Err(self.invalid(field, format!("expected PRNs in 1..=32, got {p}"))),
                None => Ok(()),
            }
        };
        if let Some(p) = &sel.prns {
            if p.is_empty() {
                return Err(self.invalid("satellites.prns", "the list is empty"));
            }
            check_prns("satellites.prns", p)?;
        }
        check_prns("satellites.unhealthy", &sel.unhealthy)?;
        if sel.max_count == Some(0) {
            return Err(self.invalid("satellites.max_count", "expected at least 1"));
        }
        let c = &self.cn0;
        match (c.dbhz, c.zenith_dbhz) {
            (Some(_), Some(_)) => {
                return Err(self.invalid(
                    "cn0",
                    "give either `dbhz` (fixed) or `zenith_dbhz` (elevation model), not both",
                ))
            }
            (Some(v), None) | (None, Some(v)) if !(v.is_finite() && (0.0..=80.0).contains(&v)) => {
                return Err(self.invalid("cn0.dbhz", format!("expected 0..=80 dB-Hz, got {v}")))
            }
            _ => {}
        }
        if let Some(s) = &c.staircase {
            if !(s.every_s.is_finite() && s.every_s > 0.0 && s.step_db.is_finite()) {
                return Err(
                    self.invalid("cn0.staircase", "expected every_s > 0 and a finite step_db")
                );
            }
        }
        for o in &c.outage {
            if !(o.duration_s.is_finite() && o.duration_s > 0.0 && o.start_s.is_finite()) {
                return Err(
                    self.invalid("cn0.outage", "expected duration_s > 0 and a finite start_s")
                );
            }
            check_prns("cn0.outage.prns", &o.prns)?;
        }
        for f in &c.fade {
            if !(f.duration_s.is_finite() && f.duration_s > 0.0 && f.depth_db.is_finite()) {
                return Err(
                    self.invalid("cn0.fade", "expected duration_s > 0 and a finite depth_db")
                );
            }
            check_prns("cn0.fade.prns", &f.prns)?;
        }
        for (i, f) in self.fault.iter().enumerate() {
            check_prns(&format!("fault[{i}].prn"), &[f.prn])?;
            if !(f.start_s.is_finite() && f.start_s >= 0.0) {
                return Err(self.invalid(
                    &format!("fault[{i}].start_s"),
                    format!("expected a finite start_s >= 0 s, got {}", f.start_s),
                ));
            }
            if let Some(d) = f.duration_s {
                if !(d.is_finite() && d > 0.0) {
                    return Err(self.invalid(
                        &format!("fault[{i}].duration_s"),
                        format!("expected duration_s > 0 s, got {d}"),
                    ));
                }
            }
            let m = f.pseudorange_step_m;
            if !(m.is_finite() && m.abs() <= MAX_CODE_FAULT_M) {
                return Err(self.invalid(
                    &format!("fault[{i}].pseudorange_step_m"),
                    format!("expected |pseudorange_step_m| <= {MAX_CODE_FAULT_M} m, got {m}"),
                ));
            }
        }
        if self.receiver.is_empty() {
            return Err(self.invalid("receiver", "at least one [[receiver]] is needed"));
        }
        let mut names = std::collections::BTreeSet::new();
        for (i, r) in self.receiver.iter().enumerate() {
            let ok_name = |n: &str| {
                !n.is_empty()
                    && n.chars()
                        .all(|ch| ch.is_ascii_alphanumeric() || ch == '_' || ch == '-')
            };
            if !ok_name(&r.name) {
                return Err(self.invalid(
                    &format!("receiver[{i}].name"),
                    format!("expected letters, digits, '_' or '-', got {:?}", r.name),
                ));
            }
            for a in r.antennas() {
                if !ok_name(&a.name) {
                    return Err(self.invalid(
                        &format!("receiver[{i}].antenna.name"),
                        format!("expected letters, digits, '_' or '-', got {:?}", a.name),
                    ));
                }
                if !names.insert(format!("{}_{}", r.name, a.name)) {
                    return Err(self.invalid(
                        &format!("receiver[{i}]"),
                        format!("duplicate receiver/antenna name {}/{}", r.name, a.name),
                    ));
                }
                if a.lever_arm_m
                    .iter()
                    .any(|x| !x.is_finite() || x.abs() > 1000.0)
                {
                    return Err(self.invalid(
                        &format!("receiver[{i}].antenna.lever_arm_m"),
                        "expected finite components within 1000 m",
                    ));
                }
            }
            r.clock
                .validate()
                .map_err(|e| self.invalid(&format!("receiver[{i}].clock"), e.to_string()))?;
            if let Some(imu) = &r.imu {
                imu.error_config()
                    .map_err(|e| self.invalid(&format!("receiver[{i}].imu"), e.to_string()))?;
            }
        }
        self.errors
            .resolve()
            .map_err(|(field, reason)| self.invalid(&field, reason))?;
        let t = &self.truth;
        for (field, v) in [
            ("truth.receiver_rate_hz", t.receiver_rate_hz),
            ("truth.satellite_rate_hz", t.satellite_rate_hz),
        ] {
            if !(v.is_finite() && (0.1..=1000.0).contains(&v)) {
                return Err(self.invalid(field, format!("expected 0.1..=1000 Hz, got {v}")));
            }
        }
        Ok(())
    }

    /// The built-in scenario (for `gnssrx demo` and tests): a static receiver, 40 s, the
    /// nominal constellation, 45 dB-Hz, 4 MHz ci8 at zero IF, LNAV data, atmosphere on, an
    /// OCXO clock with a 100 us bias and 0.2 ppm drift. It starts at week 2190, TOW 518760 s
    /// (2022-01-01 00:06:00 GPST) so that the first frame carries subframe 4 page 18
    /// (ionosphere and UTC; pages cycle every 25 frames from the week start, IS-GPS-200
    /// 20.3.3.5.1) and a 40 s run can apply the Klobuchar model.
    pub fn default_static() -> Scenario {
        Scenario {
            name: Some("default_static".into()),
            duration_s: 40.0,
            seed: 1,
            nav_data: NavDataMode::Lnav,
            subframes_4_5: Subframes45::Full,
            start: StartConfig {
                week: Some(2190),
                tow_s: Some(518_760.0),
                utc: None,
                leap_seconds: None,
            },
            output: OutputConfig {
                sample_rate_hz: 4.0e6,
                if_hz: 0.0,
                format: SampleFormat::Ci8,
                bits: None,
                agc_rms: None,
                lowpass_hz: None,
                noise: true,
            },
            constellation: ConstellationConfig::default(),
            satellites: SatelliteSelection::default(),
            cn0: Cn0Config::default(),
            atmosphere: AtmosphereConfig::default(),
            errors: ErrorsConfig::default(),
            fault: Vec::new(),
            receiver: vec![ReceiverConfig {
                name: "rx".into(),
                trajectory: TrajectoryConfig::Static(StaticConfig {
                    lat_deg: 35.681,
                    lon_deg: 139.767,
                    height_m: 40.0,
                    attitude: None,
                }),
                clock: ClockConfig {
                    bias_s: 1e-4,
                    drift_s_s: 2e-7,
                    preset: Some(crate::sim::clock::OscillatorPreset::Ocxo),
                    ..ClockConfig::default()
                },
                antenna: Vec::new(),
                imu: None,
            }],
            truth: TruthConfig::default(),
            base_dir: PathBuf::from("."),
            source_path: PathBuf::from("<built-in default scenario>"),
        }
    }

    /// Path `p` resolved against the scenario's folder.
    pub fn resolve(&self, p: &Path) -> PathBuf {
        if p.is_absolute() {
            p.to_path_buf()
        } else {
            self.base_dir.join(p)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MINIMAL: &str = r#"
duration_s = 1.0
[start]
week = 2190
tow_s = 518400.0
[output]
sample_rate_hz = 4e6
format = "ci8"
[[receiver]]
name = "rx"
[receiver.trajectory]
kind = "static"
lat_deg = 35.0
lon_deg = 139.0
"#;

    fn parse(text: &str) -> Result<Scenario, ScenarioError> {
        Scenario::from_toml(text, Path::new("test.toml"), Path::new("."))
    }

    #[test]
    fn minimal_parses_with_defaults() {
        let s = parse(MINIMAL).unwrap();
        assert_eq!(s.cn0.dbhz, Some(45.0));
        assert!(s.atmosphere.iono && s.atmosphere.tropo);
        assert_eq!(s.receiver[0].antennas().len(), 1);
        assert_eq!(s.start_time().unwrap(), GpsTime::new(2190, 518_400.0));
    }

    #[test]
    fn unknown_key_names_key_line_and_file() {
        let text = MINIMAL.replace("format = \"ci8\"", "format = \"ci8\"\nsample_rat = 3");
        let e = parse(&text).unwrap_err().to_string();
        assert!(e.contains("test.toml"), "{e}");
        assert!(e.contains("sample_rat"), "{e}");
        assert!(e.contains("line 9,"), "{e}");
    }

    #[test]
    fn bad_values_name_the_field() {
        let e = parse(&MINIMAL.replace("duration_s = 1.0", "duration_s = -1.0"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("duration_s") && e.contains("expected"), "{e}");
        let e = parse(&MINIMAL.replace("\"ci8\"", "\"ci9\""))
            .unwrap_err()
            .to_string();
        assert!(e.contains("ci9") && e.contains("line 8,"), "{e}");
        let e = parse(&MINIMAL.replace("format = \"ci8\"", "format = \"ci8\"\nbits = 12"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("output.bits"), "{e}");
        let e = parse(&MINIMAL.replace("format = \"ci8\"", "format = \"ri8\""))
            .unwrap_err()
            .to_string();
        assert!(e.contains("output.if_hz"), "{e}");
    }

    #[test]
    fn utc_start() {
        let text = MINIMAL.replace(
            "week = 2190\ntow_s = 518400.0",
            "utc = \"2022-01-01T00:00:00\"",
        );
        let s = parse(&text).unwrap();
        assert_eq!(s.start_time().unwrap(), GpsTime::new(2190, 518_418.0));
    }

    #[test]
    fn cn0_profiles() {
        let mut c = Cn0Config {
            dbhz: Some(50.0),
            staircase: Some(Staircase {
                step_db: -2.0,
                every_s: 5.0,
                floor_dbhz: Some(15.0),
            }),
            ..Cn0Config::default()
        };
        assert_eq!(c.dbhz_at(1, 4.9, 1.0), Some(50.0));
        assert_eq!(c.dbhz_at(1, 5.0, 1.0), Some(48.0));
        assert_eq!(c.dbhz_at(1, 500.0, 1.0), Some(15.0));
        c.outage.push(Outage {
            start_s: 10.0,
            duration_s: 10.0,
            prns: vec![],
        });
        assert_eq!(c.dbhz_at(3, 15.0, 1.0), None);
        assert!(c.dbhz_at(3, 20.0, 1.0).is_some());
    }

    #[test]
    fn code_faults_parse_and_validate() {
        let text = MINIMAL.replace(
            "[[receiver]]",
            "[[fault]]\nprn = 7\nstart_s = 20.0\npseudorange_step_m = 50.0\n\
             [[fault]]\nprn = 9\nstart_s = 1.0\nduration_s = 2.0\npseudorange_step_m = -5.0\n\
             [[receiver]]",
        );
        let s = parse(&text).unwrap();
        assert_eq!(s.fault.len(), 2);
        let f = &s.fault[0];
        assert_eq!((f.prn, f.start_s, f.pseudorange_step_m), (7, 20.0, 50.0));
        assert_eq!(f.step_at(19.999), 0.0);
        assert_eq!(f.step_at(20.0), 50.0);
        assert_eq!(f.step_at(1e6), 50.0);
        let g = &s.fault[1];
        assert_eq!(
            [g.step_at(0.5), g.step_at(1.5), g.step_at(3.0)],
            [0.0, -5.0, 0.0]
        );
        // Unknown key: named with its line.
        let bad = text.replace("start_s = 20.0", "start_s = 20.0\nstep_m = 1.0");
        let e = parse(&bad).unwrap_err().to_string();
        assert!(e.contains("step_m") && e.contains("line 12,"), "{e}");
        // Out-of-range values name the field.
        for (from, to, field) in [
            ("prn = 7", "prn = 40", "fault[0].prn"),
            ("start_s = 20.0", "start_s = -1.0", "fault[0].start_s"),
            (
                "duration_s = 2.0",
                "duration_s = 0.0",
                "fault[1].duration_s",
            ),
            ("= 50.0", "= 1e9", "fault[0].pseudorange_step_m"),
        ] {
            let e = parse(&text.replace(from, to)).unwrap_err().to_string();
            assert!(e.contains(field) && e.contains("expected"), "{e}");
        }
    }

    #[test]
    fn default_scenario_is_valid() {
        Scenario::default_static().validate().unwrap();
    }
}
