//! `gnssrx process FILE`: the whole receiver in one pass, IF samples in, positions and standard
//! files out.
//!
//! Inputs: a sample file (source flags as every subcommand), optionally `--nav` RINEX
//! navigation file (assisted start), `--truth` simulator receiver truth CSV or `--ref-pos` /
//! `--ref-lla` for the statistics. Outputs in `--out DIR`: `obs.rnx` (RINEX 3.05 observations),
//! `nav.rnx` (RINEX 3 navigation from the decoded ephemerides), `pvt.csv`, `pvt.nmea`,
//! `pvt.gpx`, `pvt.kml`, `summary.json`, and with `--plot` PNG plots; the summary also as the
//! one JSON document on stdout with `--json`. Exit code 1 when no fix was made.
//! Units: metres, m/s, degrees at the interface; seconds from the first sample for `ttff_s`.
//! References: see [`crate::receiver`], [`crate::pvt`], RINEX 3.05, NMEA 0183.

use crate::acquisition::AcqConfig;
use crate::cli::acquire::parse_prn_list;
use crate::cli::solve::{
    reference_from_args, ArgError, IntegritySummary, OnOff, PvtCsvWriter, RaimCounts,
    SummaryPosition, TropoArg,
};
use crate::cli::source_args::SourceArgs;
use crate::cli::tracking_args::TrackingArgs;
use crate::cli::{print_json, CliError, Outcome};
use crate::deep::ekf::{nav_error, nav_nees, GYRO_GAIN};
use crate::deep::vector::{Dynamics, VectorConfig};
use crate::deep::Oscillator;
use crate::frames::{Body, Ned, Rotation};
use crate::frames::{Ecef, Position, Vector};
use crate::inertial::imu::ImuGrade;
use crate::inertial::imu_file::{read_file as read_imu_file, ImuMounting, ImuReadOptions};
use crate::inertial::strapdown::NavState;
use crate::io::rinex::nav::{write_nav, NavFile};
use crate::io::rinex::obs::{format_obs_v305, ObsWriterHeader};
use crate::io::SampleSource;
use crate::observables::ObservationEpoch;
use crate::pvt::stats::{accuracy, from_enu_errors, AccuracyStats, StatsReference};
use crate::pvt::{HatchConfig, PvtConfig, PvtSolution, TropoModel};
use crate::receiver::ins::{InsConfig, InsNavRecord, InsReport};
use crate::receiver::report::process_cpu_s;
use crate::receiver::{
    Mode, ReceiverConfig, ReceiverSink, RunReport, SatStatus, SolutionKind, WeakSearchConfig,
};
use crate::report::gpx::GpxWriter;
use crate::report::kml::KmlWriter;
use crate::report::nmea::NmeaWriter;
use crate::report::pvt_plots;
use crate::sim::truth::{read_receiver_csv, truth_at, ReceiverTruthRow};
use crate::time::{CalendarTime, GpsTime};
use clap::{Args, ValueEnum};
use nalgebra::Vector3;
use serde::Serialize;
use std::fs::File;
use std::io::{BufWriter, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// GPS - UTC used for NMEA/GPX/KML time stamps until a decoded UTC page says otherwise.
const DEFAULT_LEAP_SECONDS: i32 = 18;
/// Most points kept for each plot series; longer runs are thinned evenly (memory stays bounded
/// whatever the file length).
const MAX_PLOT_POINTS: usize = 4096;

/// Tracking architecture (`receiver::Mode`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ModeArg {
    /// Independent scalar DLL/PLL/FLL loops per channel.
    Scalar,
    /// A navigation filter closes every channel's code and frequency loops (after a first
    /// scalar fix); blocked satellites coast on it and resume without a search.
    Vector,
    /// Scalar tracking with the GNSS/INS EKF on the raw PVT position and velocity (`--imu`).
    Loose,
    /// Scalar tracking with the GNSS/INS EKF on each satellite's pseudorange and Doppler
    /// (`--imu`; works with fewer than four satellites).
    Tight,
}

impl ModeArg {
    /// The receiver's mode.
    pub fn mode(self) -> Mode {
        match self {
            ModeArg::Scalar => Mode::Scalar,
            ModeArg::Vector => Mode::Vector,
            ModeArg::Loose => Mode::Loose,
            ModeArg::Tight => Mode::Tight,
        }
    }
}

/// Receiver dynamics of the vector filter's process noise.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum DynamicsArg {
    Static,
    Pedestrian,
    Vehicle,
    Aircraft,
}

/// IMU error grade of the GNSS/INS filter's process noise (`inertial::imu::ImuGrade`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ImuGradeArg {
    Consumer,
    Automotive,
    Tactical,
    Navigation,
}

/// The receiver oscillator of the filters' clock model (Brown & Hwang Table 9.1).
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum OscillatorArg {
    Tcxo,
    Ocxo,
}

impl OscillatorArg {
    /// The model.
    pub fn oscillator(self) -> Oscillator {
        match self {
            OscillatorArg::Tcxo => Oscillator::TCXO,
            OscillatorArg::Ocxo => Oscillator::OCXO,
        }
    }
}

/// The weak-signal search schedule's flags (`receiver::schedule`).
#[derive(Args, Debug, Clone)]
pub struct WeakArgs {
    /// Weak-signal search schedule (10 ms coherent, alternate blocks) for the satellites the
    /// quick dwell missed.
    #[arg(long = "weak-search", value_enum, default_value = "on")]
    pub weak_search: OnOff,
    /// Weak search: blocks summed non-coherently (10 ms each).
    #[arg(long = "weak-noncoherent", value_name = "K", default_value_t = 10)]
    pub weak_noncoherent: u32,
    /// Weak search: CPU budget, s of CPU (one core, modelled) per s of signal.
    #[arg(long = "weak-budget", value_name = "S_PER_S", default_value_t = 1.0)]
    pub weak_budget: f64,
    /// Weak search: one cold pass over the PRNs without a channel while fewer channels than
    /// this are active (further passes only below four).
    #[arg(long = "weak-cold-until", value_name = "N", default_value_t = 4)]
    pub weak_cold_until: usize,
}

impl Default for WeakArgs {
    fn default() -> Self {
        WeakArgs {
            weak_search: OnOff::On,
            weak_noncoherent: 10,
            weak_budget: 1.0,
            weak_cold_until: 4,
        }
    }
}

impl WeakArgs {
    /// The schedule's settings (None when off), with the elevation mask `mask_deg`.
    fn config(&self, mask_deg: f64) -> Option<WeakSearchConfig> {
        (self.weak_search == OnOff::On).then(|| {
            let d = WeakSearchConfig::default();
            WeakSearchConfig {
                acquisition: AcqConfig {
                    noncoherent: self.weak_noncoherent,
                    ..d.acquisition.clone()
                },
                budget_cpu_s_per_s: self.weak_budget,
                cold_until_tracked: self.weak_cold_until,
                elevation_mask_deg: mask_deg,
                ..d
            }
        })
    }
}

#[derive(Args, Debug, Clone)]
pub struct ProcessArgs {
    /// The sample file.
    pub file: PathBuf,
    #[command(flatten)]
    pub source: SourceArgs,
    /// RINEX navigation file: ephemerides for an assisted start (first fix once the time of
    /// week is known).
    #[arg(long)]
    pub nav: Option<PathBuf>,
    /// Tracking architecture.
    #[arg(long, value_enum, default_value = "scalar")]
    pub mode: ModeArg,
    /// Vector mode: the receiver's dynamics (the filter's acceleration noise).
    #[arg(long, value_enum, default_value = "vehicle")]
    pub dynamics: DynamicsArg,
    /// Vector, loose and tight modes: the receiver's oscillator (the filters' clock noise).
    #[arg(long, value_enum, default_value = "tcxo")]
    pub oscillator: OscillatorArg,
    #[command(flatten)]
    pub tracking: TrackingArgs,
    /// Loose/tight modes: IMU CSV (`inertial::imu_file`; the simulator's `<receiver>_imu.csv`).
    #[arg(long, value_name = "CSV")]
    pub imu: Option<PathBuf>,
    /// IMU position in body axes (x fwd, y right, z down) from the antenna, m `X,Y,Z`.
    #[arg(
        long = "imu-lever-arm",
        value_name = "X,Y,Z",
        allow_hyphen_values = true
    )]
    pub imu_lever_arm: Option<String>,
    /// Body-to-IMU rotation, deg `R,P,Y` (ZYX).
    #[arg(
        long = "imu-rotation",
        value_name = "R,P,Y",
        allow_hyphen_values = true
    )]
    pub imu_rotation: Option<String>,
    /// IMU error grade (the filter's process noise).
    #[arg(long = "imu-grade", value_enum, default_value = "automotive")]
    pub imu_grade: ImuGradeArg,
    /// Initial heading, deg from north (else gyrocompassing or the GNSS velocity).
    #[arg(long = "imu-heading", value_name = "DEG", allow_hyphen_values = true)]
    pub imu_heading_deg: Option<f64>,
    /// Rate of `nav.csv`, Hz.
    #[arg(long = "nav-rate-hz", value_name = "HZ", default_value_t = 100.0)]
    pub nav_rate_hz: f64,
    /// Satellites to search for: PRNs and ranges, e.g. 1-32 or 3,7,10-12.
    #[arg(long, value_name = "LIST", default_value = "1-32")]
    pub prn: String,
    /// Broadcast (Klobuchar) ionosphere correction.
    #[arg(long, value_enum, default_value = "on")]
    pub iono: OnOff,
    /// Troposphere model.
    #[arg(long, value_enum, default_value = "saastamoinen")]
    pub tropo: TropoArg,
    /// Hatch carrier-smoothing window, s (0: off). Raw and smoothed solutions are both written.
    #[arg(long = "smoothing", value_name = "S", default_value_t = 100.0)]
    pub smoothing_s: f64,
    /// Elevation mask, degrees.
    #[arg(long = "mask", value_name = "DEG", default_value_t = 10.0)]
    pub mask_deg: f64,
    /// Horizontal alert limit, m: a fix whose horizontal protection level exceeds it is
    /// marked invalid (as is one whose RAIM test failed or was unavailable).
    #[arg(long = "alert-limit-m", value_name = "M", default_value_t = crate::pvt::integrity::DEFAULT_ALERT_LIMIT_M)]
    pub alert_limit_m: f64,
    /// C/N0 floor, dB-Hz: measurements below it are not used (default from the code-noise
    /// budget, see `pvt::integrity`; a negative value turns the floor off).
    #[arg(long = "cn0-floor", value_name = "DBHZ", default_value_t = crate::pvt::integrity::DEFAULT_CN0_FLOOR_DBHZ, allow_hyphen_values = true)]
    pub cn0_floor_dbhz: f64,
    /// Observation epoch interval, ms (a multiple of 20).
    #[arg(long = "obs-interval-ms", value_name = "MS", default_value_t = 100)]
    pub obs_interval_ms: u32,
    /// Reference GPS week for the 10-bit week rollover [default: today's week]. Only resolves
    /// the rollover: the time tags carry the week of the decoded subframe 1.
    #[arg(long = "ref-week", value_name = "WEEK")]
    pub ref_week: Option<i32>,
    /// Most satellites tracked at once (healthy satellites first, then the strongest).
    #[arg(long = "max-channels", value_name = "N", default_value_t = crate::receiver::DEFAULT_MAX_CHANNELS)]
    pub max_channels: usize,
    #[command(flatten)]
    pub weak: WeakArgs,
    /// Simulator receiver truth CSV (`*_truth.csv`) for the statistics.
    #[arg(long, conflicts_with_all = ["ref_pos", "ref_lla"])]
    pub truth: Option<PathBuf>,
    /// Reference position for the statistics, ECEF metres `X,Y,Z`.
    #[arg(
        long,
        value_name = "X,Y,Z",
        allow_hyphen_values = true,
        conflicts_with = "ref_lla"
    )]
    pub ref_pos: Option<String>,
    /// Reference position for the statistics, `LAT,LON,H` (degrees, degrees, metres).
    #[arg(long, value_name = "LAT,LON,H", allow_hyphen_values = true)]
    pub ref_lla: Option<String>,
    /// Output directory.
    #[arg(long, default_value = crate::cli::DEFAULT_OUT_DIR)]
    pub out: PathBuf,
    /// Also draw PNG plots (scatter, ENU errors, C/N0, sky, DOP).
    #[arg(long)]
    pub plot: bool,
    /// Write the summary as one JSON document to stdout.
    #[arg(long)]
    pub json: bool,
    /// No progress bar and no human summary on stderr.
    #[arg(long)]
    pub quiet: bool,
}

/// The GPS week of the system clock (the default rollover reference).
pub fn current_gps_week() -> i32 {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs_f64())
        .unwrap_or(0.0);
    let days = (secs / 86_400.0).floor();
    // 1970-01-01 plus `days`: build the calendar date through GpsTime's own conversion.
    let unix_epoch = GpsTime::from_utc(CalendarTime::new(1970, 1, 1, 0, 0, 0.0), 0);
    unix_epoch.add_seconds(days * 86_400.0).week()
}

/// The system clock's UTC time as RINEX writes creation dates, `yyyymmdd hhmmss UTC`.
pub fn rinex_creation_date() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs_f64().floor())
        .unwrap_or(0.0);
    let unix_epoch = GpsTime::from_utc(CalendarTime::new(1970, 1, 1, 0, 0, 0.0), 0);
    let c = unix_epoch.add_seconds(secs).to_utc(0);
    format!(
        "{:04}{:02}{:02} {:02}{:02}{:02} UTC",
        c.year,
        c.month,
        c.day,
        c.hour,
        c.minute,
        c.second.floor() as u32
    )
}

/// A series thinned to at most `cap` items: every `stride`-th item is kept; when the series
/// is full every second item is dropped and the stride doubles. The latest item is kept too
/// (apart from the evenly spaced ones), so that a thinned series still reaches the end of the
/// run.
struct Decimated<T> {
    items: Vec<T>,
    /// The latest item pushed, when it is not in `items`.
    last: Option<T>,
    stride: u64,
    seen: u64,
    cap: usize,
}

impl<T> Decimated<T> {
    fn new(cap: usize) -> Decimated<T> {
        Decimated {
            items: Vec::new(),
            last: None,
            stride: 1,
            seen: 0,
            cap: cap.max(2),
        }
    }

    fn push(&mut self, item: T) {
        if self.seen % self.stride == 0 {
            self.items.push(item);
            self.last = None;
            if self.items.len() >= self.cap {
                let mut k = 0usize;
                self.items.retain(|_| {
                    k += 1;
                    k % 2 == 1
                });
                self.stride *= 2;
            }
        } else {
            self.last = Some(item);
        }
        self.seen += 1;
    }

    /// The kept items and the latest one, in push order.
    fn into_vec(self) -> Vec<T> {
        let mut v = self.items;
        v.extend(self.last);
        v
    }
}

/// Tracking C/N0 per PRN for the C/N0 plot: (sample at the end of the integration, dB-Hz),
/// thinned per PRN.
type Cn0Track = std::collections::BTreeMap<u8, Decimated<(u64, f64)>>;

/// What the statistics and plots need of one solution.
#[derive(Debug, Clone, Copy)]
struct Fix {
    t: GpsTime,
    position: Position<Ecef>,
    velocity_m_s: Option<Vector<Ecef>>,
    /// Whether the fix may be used (see [`crate::pvt::integrity`]).
    valid: bool,
}

impl Fix {
    fn of(s: &PvtSolution) -> Fix {
        Fix {
            t: s.t,
            position: s.position,
            velocity_m_s: s.velocity_m_s,
            valid: s.valid(),
        }
    }
}

/// `obs.rnx` written as epochs arrive: the header goes out with the first epoch, and its
/// fixed-width `APPROX POSITION XYZ` line is rewritten in place at the end (the last fix).
struct ObsStream {
    file: BufWriter<File>,
    header: ObsWriterHeader,
    /// Byte offset of the `APPROX POSITION XYZ` line, once the header is written.
    position_line_at: Option<u64>,
}

/// Byte range of the header line labelled `label` in `text`.
fn header_line_range(text: &str, label: &str) -> std::ops::Range<usize> {
    let at = text.find(label).unwrap_or(0);
    let start = text[..at].rfind('\n').map_or(0, |i| i + 1);
    let end = text[at..].find('\n').map_or(text.len(), |i| at + i + 1);
    start..end
}

impl ObsStream {
    fn write_epoch(&mut self, epoch: &ObservationEpoch) -> std::io::Result<()> {
        let text = format_obs_v305(&self.header, std::slice::from_ref(epoch));
        match self.position_line_at {
            None => {
                let line = header_line_range(&text, "APPROX POSITION XYZ");
                self.file.write_all(text.as_bytes())?;
                self.position_line_at = Some(line.start as u64);
            }
            Some(_) => {
                let body = header_line_range(&text, "END OF HEADER").end;
                self.file.write_all(&text.as_bytes()[body..])?;
            }
        }
        Ok(())
    }

    fn finish(mut self, approx: Option<Position<Ecef>>) -> std::io::Result<()> {
        self.header.approx_position = approx;
        let header = format_obs_v305(&self.header, &[]);
        match self.position_line_at {
            None => self.file.write_all(header.as_bytes())?,
            Some(at) => {
                let line = &header[header_line_range(&header, "APPROX POSITION XYZ")];
                self.file.flush()?;
                let f = self.file.get_mut();
                f.seek(SeekFrom::Start(at))?;
                f.write_all(line.as_bytes())?;
            }
        }
        self.file.flush()
    }
}

/// What `process` collects from the receiver while it runs. Every file is streamed to disk as
/// the epochs come; only what the statistics need (one [`Fix`] per solution) and thinned plot
/// series stay in memory.
struct Collector {
    obs: ObsStream,
    csv: PvtCsvWriter<BufWriter<File>>,
    raw: Vec<Fix>,
    smoothed: Vec<Fix>,
    primary: SolutionKind,
    last_primary: Option<PvtSolution>,
    raim: RaimCounts,
    integrity: IntegritySummary,
    /// Plot series (with `--plot`): primary solutions and observation epochs, thinned.
    plot_sols: Option<Decimated<PvtSolution>>,
    plot_epochs: Option<Decimated<ObservationEpoch>>,
    /// Plot series (with `--plot`): every channel's C/N0 from its first integration on.
    plot_cn0: Option<Cn0Track>,
    nmea: NmeaWriter<BufWriter<File>>,
    gpx: GpxWriter<BufWriter<File>>,
    kml: KmlWriter<BufWriter<File>>,
    write_error: Option<String>,
    progress: Option<indicatif::ProgressBar>,
    /// `nav.csv` and the statistics against truth (loose and tight modes).
    nav: Option<NavOutput>,
}

impl Collector {
    fn fail(&mut self, file: &str, e: impl std::fmt::Display) {
        if self.write_error.is_none() {
            self.write_error = Some(format!("{file}: {e}"));
        }
    }
}

impl ReceiverSink for Collector {
    fn ins_nav(&mut self, rec: &InsNavRecord) {
        if let Some(n) = self.nav.as_mut() {
            if let Err(e) = n.write(rec) {
                self.fail("nav.csv", e);
            }
        }
    }

    fn tracking(
        &mut self,
        _k: usize,
        prn: crate::signal::Prn,
        out: &crate::tracking::ChannelOutput,
        _frame_sync: bool,
    ) {
        if let Some(track) = self.plot_cn0.as_mut() {
            let series = track
                .entry(prn.0)
                .or_insert_with(|| Decimated::new(MAX_PLOT_POINTS));
            for e in &out.epochs {
                if let Some(c) = e.cn0_dbhz {
                    series.push((e.start.0 + e.samples, c));
                }
            }
        }
    }

    fn observation(&mut self, epoch: &ObservationEpoch) {
        if let (Some(pb), Some(s)) = (&self.progress, epoch.sample) {
            pb.set_position(s.0);
        }
        if self.write_error.is_none() {
            if let Err(e) = self.obs.write_epoch(epoch) {
                self.fail("obs.rnx", e);
            }
        }
        if let Some(p) = self.plot_epochs.as_mut() {
            p.push(epoch.clone());
        }
    }

    fn solution(&mut self, kind: SolutionKind, sol: &PvtSolution, epoch: &ObservationEpoch) {
        if self.write_error.is_none() {
            if let Err(e) = self.csv.write_row(kind, sol) {
                self.fail("pvt.csv", e);
            }
        }
        if kind == self.primary {
            if self.write_error.is_none() {
                let r = self
                    .nmea
                    .write_epoch(sol, Some(epoch))
                    .and_then(|_| self.gpx.write_point(sol))
                    .and_then(|_| self.kml.write_point(sol));
                if let Err(e) = r {
                    self.fail("pvt.nmea/gpx/kml", e);
                }
            }
            self.raim.add(sol.raim);
            self.integrity.add(sol);
            if let Some(p) = self.plot_sols.as_mut() {
                p.push(sol.clone());
            }
            self.last_primary = Some(sol.clone());
        }
        match kind {
            SolutionKind::Raw => self.raw.push(Fix::of(sol)),
            SolutionKind::Smoothed => self.smoothed.push(Fix::of(sol)),
        }
    }
}

#[derive(Debug, Serialize)]
struct InputSummary {
    file: String,
    format: String,
    sample_rate_hz: f64,
    if_hz: f64,
    samples: u64,
    duration_s: f64,
}

#[derive(Debug, Serialize)]
struct ConfigSummary {
    mode: Mode,
    nav: Option<String>,
    prns: Vec<u8>,
    obs_interval_ms: u32,
    smoothing_s: f64,
    reference_week: i32,
    max_channels: usize,
    pvt: PvtConfig,
}

#[derive(Debug, Serialize)]
struct AcquiredSummary {
    prn: u8,
    /// Time of the search from the first sample, s.
    at_s: f64,
    doppler_hz: f64,
    code_phase_chips: f64,
    cn0_dbhz: f64,
    metric: f64,
}

#[derive(Debug, Serialize)]
struct NotFoundSummary {
    prn: u8,
    metric: f64,
}

#[derive(Debug, Serialize)]
struct SatellitesSummary {
    acquired: Vec<AcquiredSummary>,
    /// Found by the periodic searches (not visible or too weak at the start, or lost).
    acquired_later: Vec<AcquiredSummary>,
    not_found: Vec<NotFoundSummary>,
    /// Every satellite found, with what happened to it (`status`) and its own figures.
    tracked: Vec<crate::receiver::ChannelReport>,
}

/// The `process` summary (`summary.json` and `--json`).
#[derive(Debug, Serialize)]
pub struct ProcessSummary {
    command: &'static str,
    input: InputSummary,
    config: ConfigSummary,
    satellites: SatellitesSummary,
    epochs: usize,
    /// Where the week of the time tags came from (decoded, assisted, reference).
    week_source: Option<crate::receiver::WeekSource>,
    ttff_s: Option<f64>,
    /// Why no fix came, when none did.
    no_fix_reason: Option<String>,
    /// Fixes of the primary solution, valid or not.
    fixes: usize,
    /// Fixes of the primary solution that are valid (the statistics are theirs).
    fixes_valid: usize,
    /// Fixes of the primary solution that are not valid (kept out of the statistics).
    fixes_invalid: usize,
    fixes_raw: usize,
    solution: SolutionKind,
    position: Option<SummaryPosition>,
    raim: RaimCounts,
    /// Valid/invalid counts, protection levels and screened measurements of the primary
    /// solution.
    integrity: IntegritySummary,
    stats: Option<AccuracyStats>,
    stats_raw: Option<AccuracyStats>,
    /// The GNSS/INS coupling (loose and tight modes).
    ins: Option<InsSummary>,
    ephemerides_decoded: usize,
    files: Vec<String>,
    elapsed_s: f64,
    cpu_s: Option<f64>,
    /// CPU of the weak-signal search schedule, s (measured).
    search_cpu_s: f64,
    /// What the weak-signal search schedule did (searches, detections, locked, released).
    weak_search: crate::receiver::WeakSearchReport,
    realtime_factor: f64,
}

impl ProcessSummary {
    /// Time to first fix from the first sample, s.
    pub fn ttff_s(&self) -> Option<f64> {
        self.ttff_s
    }
    /// Statistics of the primary (smoothed when smoothing is on) solution.
    pub fn stats(&self) -> Option<&AccuracyStats> {
        self.stats.as_ref()
    }
    /// Statistics of the raw solution.
    pub fn stats_raw(&self) -> Option<&AccuracyStats> {
        self.stats_raw.as_ref()
    }
    /// Satellites tracked.
    pub fn tracked(&self) -> &[crate::receiver::ChannelReport] {
        &self.satellites.tracked
    }
    /// Number of fixes of the primary solution.
    pub fn fixes(&self) -> usize {
        self.fixes
    }
    /// Signal duration / wall time.
    pub fn realtime_factor(&self) -> f64 {
        self.realtime_factor
    }
    /// What the weak-signal search schedule did.
    pub fn weak_search(&self) -> &crate::receiver::WeakSearchReport {
        &self.weak_search
    }
    /// The satellites found by the searches after the start: (PRN, time from the first
    /// sample, s), in the order found.
    pub fn acquired_later(&self) -> Vec<(u8, f64)> {
        self.satellites
            .acquired_later
            .iter()
            .map(|a| (a.prn, a.at_s))
            .collect()
    }
    /// The GNSS/INS coupling's summary.
    pub fn ins(&self) -> Option<&InsSummary> {
        self.ins.as_ref()
    }
    /// Files written.
    pub fn files(&self) -> &[String] {
        &self.files
    }
}

/// Statistics of `fixes` against per-epoch truth (moving or static receivers).
fn truth_stats(fixes: &[Fix], truth: &[ReceiverTruthRow]) -> Option<AccuracyStats> {
    let mut enu = Vec::new();
    let mut vel = Vec::new();
    let mut first: Option<Position<Ecef>> = None;
    for s in fixes.iter().filter(|s| s.valid) {
        let Some((p, v)) = truth_at(truth, s.t) else {
            continue;
        };
        first.get_or_insert(p);
        enu.push(p.enu_rotation() * (s.position.xyz_m - p.xyz_m));
        if let Some(sv) = s.velocity_m_s {
            vel.push(Vector::<Ecef>::from_vec(sv.xyz - v.xyz));
        }
    }
    from_enu_errors("truth", first?.to_array(), &enu, &vel)
}

fn stats_for(
    fixes: &[Fix],
    truth: Option<&[ReceiverTruthRow]>,
    reference: StatsReference,
) -> Option<AccuracyStats> {
    match truth {
        Some(t) => truth_stats(fixes, t),
        None => {
            let good = || fixes.iter().filter(|s| s.valid);
            let pos: Vec<Position<Ecef>> = good().map(|s| s.position).collect();
            let vel: Vec<Vector<Ecef>> = good().filter_map(|s| s.velocity_m_s).collect();
            accuracy(&pos, reference, &vel)
        }
    }
}

fn create(path: &Path) -> Result<BufWriter<File>, CliError> {
    File::create(path)
        .map(BufWriter::new)
        .map_err(|e| format!("{}: {e}", path.display()).into())
}

/// The coupling settings from the flags: `--imu` is required in loose and tight modes and
/// refused in the others.
fn ins_config(args: &ProcessArgs) -> Result<Option<InsConfig>, CliError> {
    let coupled = matches!(args.mode, ModeArg::Loose | ModeArg::Tight);
    let path = match (&args.imu, coupled) {
        (None, false) => return Ok(None),
        (Some(_), false) => {
            return Err(Box::new(ArgError {
                option: "--imu",
                expected: "--mode loose or --mode tight with an IMU file",
                found: format!("--mode {}", args.mode.mode().as_str()),
            }))
        }
        (None, true) => {
            return Err(Box::new(ArgError {
                option: "--imu",
                expected: "an IMU CSV file in --mode loose/tight",
                found: "none".into(),
            }))
        }
        (Some(p), true) => p,
    };
    if !(args.nav_rate_hz.is_finite() && args.nav_rate_hz > 0.0 && args.nav_rate_hz <= 10_000.0) {
        return Err(Box::new(ArgError {
            option: "--nav-rate-hz",
            expected: "a rate in Hz, 0 < rate <= 10000",
            found: args.nav_rate_hz.to_string(),
        }));
    }
    if let Some(h) = args.imu_heading_deg {
        if !h.is_finite() {
            return Err(Box::new(ArgError {
                option: "--imu-heading",
                expected: "a finite heading in degrees",
                found: h.to_string(),
            }));
        }
    }
    let mounting = ImuMounting::parse(args.imu_lever_arm.as_deref(), args.imu_rotation.as_deref())?;
    let imu = read_imu_file(path, &ImuReadOptions::default())?;
    if imu.records.is_empty() {
        return Err(format!("--imu {}: no samples", path.display()).into());
    }
    let grade = match args.imu_grade {
        ImuGradeArg::Consumer => ImuGrade::Consumer,
        ImuGradeArg::Automotive => ImuGrade::Automotive,
        ImuGradeArg::Tactical => ImuGrade::Tactical,
        ImuGradeArg::Navigation => ImuGrade::Navigation,
    };
    Ok(Some(InsConfig {
        imu_path: path.clone(),
        imu: std::sync::Arc::new(imu),
        errors: grade.errors(),
        mounting,
        heading_rad: args.imu_heading_deg.map(f64::to_radians),
        oscillator: args.oscillator.oscillator(),
        nav_rate_hz: args.nav_rate_hz,
    }))
}

/// Two-sided 95 % bounds of a chi-square with 9 degrees of freedom (the NEES of position,
/// velocity and attitude of a consistent filter).
pub const NEES9_BOUNDS_95: (f64, f64) = (2.700, 19.023);

/// `nav.csv` and the accumulated errors against truth.
struct NavOutput {
    file: BufWriter<File>,
    truth: Option<Vec<ReceiverTruthRow>>,
    rows: usize,
    sum_pos2: [f64; 3],
    sum_vel2: f64,
    sum_att2: [f64; 3],
    nees_sum: f64,
    nees_in_bounds: usize,
    nees_n: usize,
    compared: usize,
}

/// The `ins` part of the summary.
#[derive(Debug, Serialize)]
pub struct InsSummary {
    #[serde(flatten)]
    pub report: InsReport,
    /// Rows of `nav.csv`.
    pub nav_rows: usize,
    /// Against `--truth` (every `nav.csv` row within 1 ms of a truth row).
    pub stats: Option<InsStats>,
}

/// The coupling's errors against truth.
#[derive(Debug, Clone, Serialize)]
pub struct InsStats {
    pub rows_compared: usize,
    /// ENU position RMS of the IMU (antenna with a zero lever arm), m.
    pub enu_rms_m: [f64; 3],
    pub horizontal_rms_m: f64,
    pub rms_3d_m: f64,
    pub velocity_rms_m_s: f64,
    /// Roll, pitch, yaw RMS, deg.
    pub attitude_rms_deg: [f64; 3],
    pub nees_mean: Option<f64>,
    /// Share of rows whose NEES lies within the chi-square(9) 95 % bounds.
    pub nees_in_bounds_fraction: Option<f64>,
}

const NAV_CSV_HEADER: &str = "gps_week,gps_tow_s,x_m,y_m,z_m,lat_deg,lon_deg,h_m,\
vn_m_s,ve_m_s,vd_m_s,roll_deg,pitch_deg,yaw_deg,\
ba_x_m_s2,ba_y_m_s2,ba_z_m_s2,bg_x_rad_s,bg_y_rad_s,bg_z_rad_s,clock_bias_m,clock_drift_m_s,\
sd_n_m,sd_e_m,sd_d_m,sd_vn_m_s,sd_ve_m_s,sd_vd_m_s,sd_roll_deg,sd_pitch_deg,sd_yaw_deg,\
sd_ba_x_m_s2,sd_ba_y_m_s2,sd_ba_z_m_s2,sd_bg_x_rad_s,sd_bg_y_rad_s,sd_bg_z_rad_s,\
sd_clock_bias_m,sd_clock_drift_m_s";

impl NavOutput {
    fn new(
        path: &std::path::Path,
        truth: Option<Vec<ReceiverTruthRow>>,
    ) -> Result<NavOutput, CliError> {
        let mut file = create(path)?;
        writeln!(file, "{NAV_CSV_HEADER}").map_err(|e| format!("{}: {e}", path.display()))?;
        Ok(NavOutput {
            file,
            truth,
            rows: 0,
            sum_pos2: [0.0; 3],
            sum_vel2: 0.0,
            sum_att2: [0.0; 3],
            nees_sum: 0.0,
            nees_in_bounds: 0,
            nees_n: 0,
            compared: 0,
        })
    }

    fn write(&mut self, rec: &InsNavRecord) -> std::io::Result<()> {
        let s = &rec.snapshot;
        let lla = s.nav.position.to_lla();
        let c_e_n = lla.ned_to_ecef_matrix().transpose();
        let block = |i: usize| {
            let p = rec.p9.fixed_view::<3, 3>(i, i).into_owned();
            let q = c_e_n * p * c_e_n.transpose();
            [q[(0, 0)], q[(1, 1)], q[(2, 2)]].map(|x| x.max(0.0).sqrt())
        };
        let (sp, sv, sa) = (block(0), block(3), block(6));
        let v = (lla.ned_to_ecef().inverse() * s.nav.velocity_m_s).to_array();
        let (r, p, y) = rec.euler_rad();
        let mut line = format!(
            "{},{:.4},{:.4},{:.4},{:.4},{:.9},{:.9},{:.4},{:.4},{:.4},{:.4},{:.5},{:.5},{:.5}",
            rec.time.week(),
            rec.time.tow_s(),
            s.nav.position.xyz_m.x,
            s.nav.position.xyz_m.y,
            s.nav.position.xyz_m.z,
            lla.lat_rad.to_degrees(),
            lla.lon_rad.to_degrees(),
            lla.height_m,
            v[0],
            v[1],
            v[2],
            r.to_degrees(),
            p.to_degrees(),
            y.to_degrees().rem_euclid(360.0)
        );
        for x in s.accel_bias_m_s2.iter().chain(s.gyro_bias_rad_s.iter()) {
            line += &format!(",{x:.6e}");
        }
        line += &format!(",{:.4},{:.5}", s.clock_bias_m, s.clock_drift_m_s);
        for x in sp.iter().chain(sv.iter()) {
            line += &format!(",{x:.4}");
        }
        for x in sa {
            line += &format!(",{:.5}", x.to_degrees());
        }
        for x in &s.sigma[9..GYRO_GAIN] {
            line += &format!(",{x:.4e}");
        }
        writeln!(self.file, "{line}")?;
        self.rows += 1;
        self.compare(rec);
        Ok(())
    }

    /// Errors of `rec` against the truth row at its time (within 1 ms).
    fn compare(&mut self, rec: &InsNavRecord) {
        let Some(truth) = self.truth.as_ref() else {
            return;
        };
        let k = truth.partition_point(|r| r.time.seconds_since(rec.time) < -1e-3);
        let Some(t) = truth
            .get(k)
            .filter(|r| r.time.seconds_since(rec.time).abs() <= 1e-3)
        else {
            return;
        };
        let lla = t.position.to_lla();
        let att_ned = Rotation::<Body, Ned>::from_euler_rad(t.roll_rad, t.pitch_rad, t.heading_rad);
        let truth_nav = NavState {
            t_s: rec.snapshot.nav.t_s,
            position: t.position,
            velocity_m_s: t.velocity_m_s,
            attitude: lla.ned_to_ecef() * att_ned,
        };
        let e = nav_error(&rec.snapshot.nav, &truth_nav);
        let enu = crate::frames::enu_rotation(&lla) * Vector3::new(e[0], e[1], e[2]);
        for i in 0..3 {
            self.sum_pos2[i] += enu[i] * enu[i];
        }
        self.sum_vel2 += e[3] * e[3] + e[4] * e[4] + e[5] * e[5];
        let (r, p, y) = rec.euler_rad();
        let wrap = |d: f64| {
            (d + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI
        };
        let d = [
            wrap(r - t.roll_rad),
            wrap(p - t.pitch_rad),
            wrap(y - t.heading_rad),
        ];
        for (sum, x) in self.sum_att2.iter_mut().zip(d) {
            *sum += x * x;
        }
        if let Some(n) = nav_nees(&rec.snapshot.nav, &rec.p9, &truth_nav) {
            self.nees_sum += n;
            self.nees_n += 1;
            if (NEES9_BOUNDS_95.0..=NEES9_BOUNDS_95.1).contains(&n) {
                self.nees_in_bounds += 1;
            }
        }
        self.compared += 1;
    }

    fn finish(mut self, report: InsReport) -> std::io::Result<InsSummary> {
        self.file.flush()?;
        let n = self.compared as f64;
        let stats = (self.compared > 0).then(|| {
            let enu = self.sum_pos2.map(|x| (x / n).sqrt());
            InsStats {
                rows_compared: self.compared,
                enu_rms_m: enu,
                horizontal_rms_m: enu[0].hypot(enu[1]),
                rms_3d_m: (enu[0].powi(2) + enu[1].powi(2) + enu[2].powi(2)).sqrt(),
                velocity_rms_m_s: (self.sum_vel2 / n).sqrt(),
                attitude_rms_deg: self.sum_att2.map(|x| (x / n).sqrt().to_degrees()),
                nees_mean: (self.nees_n > 0).then(|| self.nees_sum / self.nees_n as f64),
                nees_in_bounds_fraction: (self.nees_n > 0)
                    .then(|| self.nees_in_bounds as f64 / self.nees_n as f64),
            }
        });
        Ok(InsSummary {
            report,
            nav_rows: self.rows,
            stats,
        })
    }
}

/// Run `process`; returns the outcome and the summary (also used by `demo`).
pub fn process(args: &ProcessArgs) -> Result<(Outcome, ProcessSummary), CliError> {
    let t0 = Instant::now();
    let reference = reference_from_args(args.ref_pos.as_deref(), args.ref_lla.as_deref())?;
    if args.smoothing_s < 0.0 || !args.smoothing_s.is_finite() {
        return Err(Box::new(ArgError {
            option: "--smoothing",
            expected: "a window in seconds >= 0",
            found: args.smoothing_s.to_string(),
        }));
    }
    let prns = parse_prn_list(&args.prn)
        .map_err(|e| format!("--prn: {e}"))?
        .0;
    let truth = match &args.truth {
        Some(p) => Some(read_receiver_csv(p)?),
        None => None,
    };
    let assist: Option<NavFile> = match &args.nav {
        Some(p) => Some(crate::io::rinex::nav::read_nav(p)?),
        None => None,
    };
    let mut src = SampleSource::open(&args.source.to_config(&args.file))?;
    for w in src.warnings() {
        if !args.quiet {
            eprintln!("gnssrx process: warning: {w}");
        }
    }
    let reference_week = args.ref_week.unwrap_or_else(current_gps_week);
    let pvt = PvtConfig {
        elevation_mask_deg: args.mask_deg,
        iono: args.iono == OnOff::On,
        tropo: match args.tropo {
            TropoArg::Off => TropoModel::Off,
            TropoArg::Saastamoinen => TropoModel::Saastamoinen,
        },
        alert_limit_m: args.alert_limit_m,
        screen: crate::pvt::ScreenConfig {
            cn0_floor_dbhz: (args.cn0_floor_dbhz >= 0.0).then_some(args.cn0_floor_dbhz),
            ..Default::default()
        },
        ..Default::default()
    };
    pvt.validate()?;
    let smoothing = (args.smoothing_s > 0.0).then(|| HatchConfig {
        window_s: args.smoothing_s,
        ..Default::default()
    });
    let cfg = ReceiverConfig {
        prns: prns.clone(),
        obs_interval_ms: args.obs_interval_ms,
        max_channels: args.max_channels,
        mode: args.mode.mode(),
        vector: VectorConfig {
            dynamics: match args.dynamics {
                DynamicsArg::Static => Dynamics::Static,
                DynamicsArg::Pedestrian => Dynamics::Pedestrian,
                DynamicsArg::Vehicle => Dynamics::Vehicle,
                DynamicsArg::Aircraft => Dynamics::Aircraft,
            },
            oscillator: args.oscillator.oscillator(),
            ..VectorConfig::default()
        },
        tracking: args
            .tracking
            .apply(ReceiverConfig::new(reference_week).tracking),
        pvt: Some(pvt.clone()),
        smoothing,
        weak: args.weak.config(args.mask_deg),
        ..ReceiverConfig::new(reference_week)
    };
    let cfg = ReceiverConfig {
        ins: ins_config(args)?,
        ..cfg
    };
    cfg.validate()?;
    std::fs::create_dir_all(&args.out).map_err(|e| format!("{}: {e}", args.out.display()))?;
    let leap = assist
        .as_ref()
        .and_then(|a| a.leap_seconds)
        .unwrap_or(DEFAULT_LEAP_SECONDS);
    let name = args
        .file
        .file_stem()
        .map(|s| s.to_string_lossy().to_string())
        .unwrap_or_else(|| "gnssrx".into());
    let path_of = |f: &str| args.out.join(f);
    let progress =
        (!args.quiet && std::io::IsTerminal::is_terminal(&std::io::stderr())).then(|| {
            let pb = indicatif::ProgressBar::new(src.len_samples());
            pb.set_style(
                indicatif::ProgressStyle::with_template("{bar:40} {percent:>3}% {elapsed} / {eta}")
                    .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
            );
            pb
        });
    let header = ObsWriterHeader {
        marker_name: name.clone(),
        date: rinex_creation_date(),
        interval_s: Some(args.obs_interval_ms as f64 * 1e-3),
        ..Default::default()
    };
    let csv_path = path_of("pvt.csv");
    let mut sink = Collector {
        obs: ObsStream {
            file: create(&path_of("obs.rnx"))?,
            header,
            position_line_at: None,
        },
        csv: PvtCsvWriter::new(create(&csv_path)?)
            .map_err(|e| format!("{}: {e}", csv_path.display()))?,
        raw: Vec::new(),
        smoothed: Vec::new(),
        primary: if cfg.smoothing.is_some() {
            SolutionKind::Smoothed
        } else {
            SolutionKind::Raw
        },
        last_primary: None,
        raim: RaimCounts::default(),
        integrity: IntegritySummary::new(args.alert_limit_m),
        plot_sols: args.plot.then(|| Decimated::new(MAX_PLOT_POINTS)),
        plot_epochs: args.plot.then(|| Decimated::new(MAX_PLOT_POINTS)),
        plot_cn0: args.plot.then(Cn0Track::new),
        nmea: NmeaWriter::new(create(&path_of("pvt.nmea"))?, leap),
        gpx: GpxWriter::new(create(&path_of("pvt.gpx"))?, &name, leap)?,
        kml: KmlWriter::new(create(&path_of("pvt.kml"))?, &name, leap)?,
        write_error: None,
        progress,
        nav: match cfg.ins {
            Some(_) => Some(NavOutput::new(&path_of("nav.csv"), truth.clone())?),
            None => None,
        },
    };
    let report: RunReport = crate::receiver::run(&mut src, &cfg, assist.as_ref(), &mut sink)?;
    let acquired_summary = |a: &crate::acquisition::AcqResult| AcquiredSummary {
        prn: a.prn.0,
        at_s: a.at.0 as f64 / report.fs_hz,
        doppler_hz: a.doppler_hz,
        code_phase_chips: a.code_phase_chips,
        cn0_dbhz: a.cn0_dbhz,
        metric: a.metric,
    };
    if let Some(pb) = &sink.progress {
        pb.finish_and_clear();
    }
    let Collector {
        obs,
        csv,
        raw,
        smoothed,
        primary,
        last_primary,
        raim,
        integrity,
        plot_sols,
        plot_epochs,
        plot_cn0,
        nmea,
        gpx,
        kml,
        write_error,
        nav,
        ..
    } = sink;
    if let Some(e) = write_error {
        return Err(format!("{}: {e}", args.out.display()).into());
    }
    if let Some(u) = report.ins.as_ref().and_then(|i| i.uncovered.as_ref()) {
        return Err(format!("--imu: {u}").into());
    }
    let ins = match (nav, report.ins.clone()) {
        (Some(n), Some(r)) => {
            let path = path_of("nav.csv");
            let s = n
                .finish(r)
                .map_err(|e| format!("{}: {e}", path.display()))?;
            Some(s)
        }
        _ => None,
    };
    nmea.finish()?;
    gpx.finish()?;
    kml.finish()?;
    let mut files: Vec<String> = ["pvt.nmea", "pvt.gpx", "pvt.kml"]
        .iter()
        .map(|f| path_of(f).display().to_string())
        .collect();
    if ins.is_some() {
        files.push(path_of("nav.csv").display().to_string());
    }
    csv.finish()
        .map_err(|e| format!("{}: {e}", csv_path.display()))?;
    files.push(csv_path.display().to_string());
    let obs_path = path_of("obs.rnx");
    obs.finish(last_primary.as_ref().map(|s| s.position))
        .map_err(|e| format!("{}: {e}", obs_path.display()))?;
    files.push(obs_path.display().to_string());
    let primary_fixes = if primary == SolutionKind::Smoothed {
        &smoothed
    } else {
        &raw
    };
    if !report.decoded.is_empty() {
        let nav_path = path_of("nav.rnx");
        let nav = NavFile {
            ephemerides: report.decoded.iter().copied().collect(),
            iono: report.iono,
            utc: report.utc,
            leap_seconds: report.utc.map(|u| u.delta_t_ls_s).or(Some(leap)),
        };
        write_nav(&nav_path, &nav)?;
        files.push(nav_path.display().to_string());
    }

    let truth_rows = truth.as_deref();
    let stats = stats_for(primary_fixes, truth_rows, reference);
    let stats_raw = stats_for(&raw, truth_rows, reference);
    if let (Some(sols), Some(epochs), Some(cn0)) = (plot_sols, plot_epochs, plot_cn0) {
        let cn0: std::collections::BTreeMap<u8, Vec<(u64, f64)>> = cn0
            .into_iter()
            .map(|(prn, d)| (prn, d.into_vec()))
            .collect();
        let series = plot_series(
            primary_fixes,
            &epochs.into_vec(),
            &cn0,
            stats.as_ref(),
            truth_rows,
            report.fs_hz,
            src.duration_s(),
        );
        files.extend(draw_plots(
            &args.out,
            &series,
            &sols.into_vec(),
            stats.as_ref(),
        )?);
    }
    let elapsed_s = t0.elapsed().as_secs_f64();
    let summary = ProcessSummary {
        command: "process",
        input: InputSummary {
            file: args.file.display().to_string(),
            format: src.format().to_string(),
            sample_rate_hz: report.fs_hz,
            if_hz: src.if_hz(),
            samples: src.len_samples(),
            duration_s: src.duration_s(),
        },
        config: ConfigSummary {
            mode: report.mode,
            nav: args.nav.as_ref().map(|p| p.display().to_string()),
            prns: prns.iter().map(|p| p.0).collect(),
            obs_interval_ms: args.obs_interval_ms,
            smoothing_s: args.smoothing_s,
            reference_week,
            max_channels: args.max_channels,
            pvt,
        },
        satellites: SatellitesSummary {
            acquired: report.acquired.iter().map(acquired_summary).collect(),
            acquired_later: report.acquired_later.iter().map(acquired_summary).collect(),
            not_found: report
                .not_found
                .iter()
                .map(|(p, m)| NotFoundSummary {
                    prn: p.0,
                    metric: *m,
                })
                .collect(),
            tracked: report.channels.clone(),
        },
        epochs: report.epochs,
        week_source: report.week_source,
        ttff_s: report.ttff_s,
        no_fix_reason: report.no_fix_reason.clone(),
        fixes: primary_fixes.len(),
        fixes_valid: primary_fixes.iter().filter(|f| f.valid).count(),
        fixes_invalid: primary_fixes.iter().filter(|f| !f.valid).count(),
        fixes_raw: raw.len(),
        solution: primary,
        position: primary_fixes
            .iter()
            .rev()
            .find(|f| f.valid)
            .map(|f| SummaryPosition::of(&f.position)),
        raim,
        integrity: integrity.with_screen(report.screened),
        stats,
        stats_raw,
        ins,
        ephemerides_decoded: report.decoded.len(),
        files: {
            files.push(path_of("summary.json").display().to_string());
            files
        },
        elapsed_s,
        cpu_s: process_cpu_s(),
        search_cpu_s: report.weak_search.search_cpu_s,
        weak_search: report.weak_search,
        realtime_factor: report.signal_s / elapsed_s.max(1e-9),
    };
    let json = serde_json::to_string_pretty(&summary)?;
    let summary_path = path_of("summary.json");
    std::fs::write(&summary_path, format!("{json}\n"))
        .map_err(|e| format!("{}: {e}", summary_path.display()))?;
    let outcome = if summary.fixes == 0 {
        Outcome::NoResult
    } else {
        Outcome::Done
    };
    Ok((outcome, summary))
}

/// The time series of a run's plots, on one axis: seconds from the file's first sample.
struct PlotSeries {
    axis: pvt_plots::TimeAxis,
    /// ENU error of every fix (empty without statistics).
    errors: Vec<pvt_plots::EnuError>,
    /// Every channel's C/N0 from its first integration.
    cn0: pvt_plots::Cn0Series,
}

/// The plot series of a run: `fixes` (every primary fix) against the truth or the statistics'
/// reference, the tracking C/N0 `cn0` (per PRN: sample at the end of each integration, dB-Hz),
/// placed on the file's time axis with the (thinned) observation `epochs` as anchors.
fn plot_series(
    fixes: &[Fix],
    epochs: &[ObservationEpoch],
    cn0: &std::collections::BTreeMap<u8, Vec<(u64, f64)>>,
    stats: Option<&AccuracyStats>,
    truth: Option<&[ReceiverTruthRow]>,
    fs_hz: f64,
    duration_s: f64,
) -> PlotSeries {
    let axis = pvt_plots::TimeAxis::from_file_start(epochs, fs_hz, duration_s);
    let errors: Vec<pvt_plots::EnuError> = match (truth, stats) {
        (_, None) => Vec::new(),
        (Some(t), Some(_)) => fixes
            .iter()
            .filter_map(|s| {
                let (p, _) = truth_at(t, s.t)?;
                let e = p.enu_rotation() * (s.position.xyz_m - p.xyz_m);
                Some(pvt_plots::EnuError {
                    t_s: axis.seconds(s.t),
                    enu_m: [e.x, e.y, e.z],
                })
            })
            .collect(),
        (None, Some(stats)) => {
            let r = stats.reference_ecef_m;
            let reference = Position::<Ecef>::new(r[0], r[1], r[2]);
            let rot = reference.enu_rotation();
            fixes
                .iter()
                .map(|s| {
                    let e = rot * (s.position.xyz_m - reference.xyz_m);
                    pvt_plots::EnuError {
                        t_s: axis.seconds(s.t),
                        enu_m: [e.x, e.y, e.z],
                    }
                })
                .collect()
        }
    };
    let cn0 = cn0
        .iter()
        .map(|(&prn, points)| {
            let timed = points
                .iter()
                .map(|&(sample, c)| (sample as f64 / fs_hz, c))
                .collect();
            (prn, timed)
        })
        .collect();
    PlotSeries { axis, errors, cn0 }
}

/// The PNG plots: C/N0 of every channel; with fixes, the errors of every fix, and sky and DOP
/// from the thinned solutions; every plot against time on the series' one axis.
fn draw_plots(
    dir: &Path,
    series: &PlotSeries,
    sols: &[PvtSolution],
    stats: Option<&AccuracyStats>,
) -> Result<Vec<String>, CliError> {
    let mut out: Vec<PathBuf> = Vec::new();
    let axis = &series.axis;
    if !series.cn0.is_empty() {
        let p = dir.join("cn0.png");
        pvt_plots::plot_cn0(&p, &series.cn0, axis, "C/N0 (tracking)")?;
        out.push(p);
    }
    if let (Some(stats), false) = (stats, series.errors.is_empty()) {
        let p = dir.join("scatter.png");
        pvt_plots::plot_horizontal_scatter(&p, &series.errors, stats, "Horizontal error")?;
        out.push(p);
        let p = dir.join("enu_errors.png");
        pvt_plots::plot_enu_errors(&p, &series.errors, axis, "ENU error")?;
        out.push(p);
    }
    if !sols.is_empty() {
        let p = dir.join("sky.png");
        pvt_plots::plot_sky(&p, sols, "Sky plot")?;
        out.push(p);
        let p = dir.join("dop.png");
        pvt_plots::plot_dop(&p, sols, axis, "DOP and satellites")?;
        out.push(p);
    }
    Ok(out.iter().map(|p| p.display().to_string()).collect())
}

/// Print the human summary of a run on stderr.
/// A mean C/N0 for people: the value, or why there is none.
pub fn cn0_text(cn0_dbhz: Option<f64>) -> String {
    cn0_dbhz.map_or("C/N0 not measurable".into(), |v| format!("{v:.1} dB-Hz"))
}

pub fn print_human(summary: &ProcessSummary) {
    let s = summary;
    eprintln!(
        "gnssrx process: {} ({:.1} s at {:.3} MHz)",
        s.input.file,
        s.input.duration_s,
        s.input.sample_rate_hz * 1e-6
    );
    let tracked: Vec<String> = s
        .satellites
        .tracked
        .iter()
        .filter(|c| c.status == SatStatus::Tracked)
        .map(|c| format!("G{:02} {}", c.prn, cn0_text(c.cn0_dbhz_mean)))
        .collect();
    eprintln!(
        "  satellites: {} found ({} at the start, {} later), tracked: {}",
        s.satellites.tracked.len(),
        s.satellites.acquired.len(),
        s.satellites.acquired_later.len(),
        tracked.join(", ")
    );
    for c in s
        .satellites
        .tracked
        .iter()
        .filter(|c| c.status != SatStatus::Tracked)
    {
        eprintln!(
            "    G{:02} (acquired at {:.1} dB-Hz, {:.1} s): {}",
            c.prn,
            c.acq_cn0_dbhz,
            c.acquired_at_s,
            c.status.describe()
        );
    }
    eprintln!(
        "  fixes: {} ({}), time to first fix: {}",
        s.fixes,
        s.solution.as_str(),
        s.ttff_s.map_or("none".into(), |t| format!("{t:.1} s"))
    );
    if let Some(r) = &s.no_fix_reason {
        eprintln!("  no fix: {r}");
    }
    if s.week_source == Some(crate::receiver::WeekSource::Reference) {
        eprintln!(
            "  warning: no subframe 1 decoded: time tags carry the reference week {} (--ref-week)",
            s.config.reference_week
        );
    }
    if let Some(p) = &s.position {
        eprintln!(
            "  last position: {:.7} deg, {:.7} deg, {:.2} m",
            p.lla_deg[0], p.lla_deg[1], p.lla_deg[2]
        );
    }
    for (label, st) in [("", &s.stats), (" (raw)", &s.stats_raw)] {
        if let Some(st) = st {
            eprintln!(
                "  accuracy{label} against {}: horizontal RMS {:.2} m, vertical RMS {:.2} m, CEP {:.2} m, 2DRMS {:.2} m{}",
                st.reference,
                st.horizontal_rms_m,
                st.vertical_rms_m,
                st.cep_m,
                st.twice_drms_m,
                st.velocity_rms_m_s
                    .map_or(String::new(), |v| format!(", velocity RMS {v:.3} m/s"))
            );
        }
    }
    eprintln!(
        "  {:.2} s wall, {} CPU, {:.1}x real time",
        s.elapsed_s,
        s.cpu_s.map_or("-".into(), |c| format!("{c:.2} s")),
        s.realtime_factor
    );
}

pub fn run(args: ProcessArgs) -> Result<Outcome, CliError> {
    let (outcome, summary) = process(&args)?;
    if !args.quiet {
        print_human(&summary);
        eprintln!("  files in {}", args.out.display());
    }
    if args.json {
        print_json(&summary)?;
    }
    Ok(outcome)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::observables::SatObservation;
    use crate::signal::Prn;

    #[test]
    fn decimated_series_stays_bounded_and_evenly_spaced() {
        let mut d = Decimated::new(8);
        for k in 0..1000u64 {
            d.push(k);
        }
        assert!(d.items.len() < 8);
        let step = d.items[1] - d.items[0];
        assert_eq!(step, d.stride);
        assert!(d.items.windows(2).all(|w| w[1] - w[0] == step));
        assert_eq!(d.items[0], 0);
    }

    #[test]
    fn decimated_series_keeps_its_latest_item() {
        let mut d = Decimated::new(8);
        for k in 0..1000u64 {
            d.push(k);
        }
        let v = d.into_vec();
        assert_eq!(v.last(), Some(&999));
        assert!(v.len() <= 8);
        let mut d = Decimated::new(8);
        d.push(5u64);
        assert_eq!(d.into_vec(), vec![5]);
    }

    /// A 40 s run at 4 MHz whose observation epochs start at 12.5 s (the TOW anchor) and whose
    /// fixes start at 36 s: the C/N0 series runs from the first integration to the last, the
    /// ENU errors sit at their seconds from the file start, every plot shares the axis
    /// `[0, 40] s`, and the PNGs are written.
    #[test]
    fn plot_series_cover_the_run_on_the_file_axis() {
        const FS_HZ: f64 = 4e6;
        const DURATION_S: f64 = 40.0;
        let t_anchor = GpsTime::new(2190, 518_772.5);
        let at_s = |x: f64| t_anchor.add_seconds(x - 12.5);
        let epochs: Vec<ObservationEpoch> = (0..276)
            .map(|k| {
                let x = 12.5 + 0.1 * k as f64;
                ObservationEpoch {
                    t_rx: at_s(x),
                    sample: Some(crate::units::SampleIndex((x * FS_HZ).round() as u64)),
                    sats: Vec::new(),
                }
            })
            .collect();
        let reference = Position::<Ecef>::new(-3959694.6649, 3350112.6228, 3699521.7917);
        let fixes: Vec<Fix> = (0..40)
            .map(|k| Fix {
                t: at_s(36.0 + 0.1 * k as f64),
                position: Position::<Ecef>::new(
                    reference.xyz_m.x + 0.5,
                    reference.xyz_m.y,
                    reference.xyz_m.z - 0.2 * k as f64 / 40.0,
                ),
                velocity_m_s: None,
                valid: true,
            })
            .collect();
        let positions: Vec<_> = fixes.iter().map(|f| f.position).collect();
        let stats = accuracy(&positions, StatsReference::Position(reference), &[]).unwrap();
        // Tracking C/N0 of two channels from 0.1 s (PRN 7 from a later acquisition), thinned
        // as `process` thins it.
        let mut track = Cn0Track::new();
        for ms in 100..40_000u64 {
            for (prn, from_ms) in [(3u8, 100u64), (7, 2_000)] {
                if ms >= from_ms {
                    track
                        .entry(prn)
                        .or_insert_with(|| Decimated::new(MAX_PLOT_POINTS))
                        .push((ms * 4000, 44.0 + (ms % 7) as f64 * 0.1));
                }
            }
        }
        let cn0: std::collections::BTreeMap<u8, Vec<(u64, f64)>> = track
            .into_iter()
            .map(|(prn, d)| (prn, d.into_vec()))
            .collect();
        let series = plot_series(&fixes, &epochs, &cn0, Some(&stats), None, FS_HZ, DURATION_S);
        assert_eq!(series.axis.range_s, Some((0.0, DURATION_S)));
        assert_eq!(series.axis.label, pvt_plots::FILE_START_LABEL);
        for (prn, from_s) in [(3u8, 0.1), (7, 2.0)] {
            let c = &series.cn0[&prn];
            assert!((c[0].0 - from_s).abs() < 1e-9, "{prn}: {:?}", c[0]);
            let last = c.last().unwrap().0;
            assert!((last - 39.999).abs() < 1e-9, "{prn}: ends at {last} s");
        }
        assert_eq!(series.errors.len(), fixes.len());
        for (k, e) in series.errors.iter().enumerate() {
            let want_s = 36.0 + 0.1 * k as f64;
            assert!((e.t_s - want_s).abs() < 1e-6, "fix {k}: {} s", e.t_s);
        }

        let dir = std::env::temp_dir().join(format!("gnssrx-plot-series-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let files = draw_plots(&dir, &series, &[], Some(&stats)).unwrap();
        for name in ["cn0.png", "scatter.png", "enu_errors.png"] {
            let p = dir.join(name);
            assert!(files.contains(&p.display().to_string()), "{files:?}");
            let bytes = std::fs::read(&p).unwrap();
            assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "{}", p.display());
        }
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn streamed_obs_file_equals_the_whole_file_rendered_at_once() {
        let t0 = GpsTime::new(2190, 518_772.306);
        let epochs: Vec<ObservationEpoch> = (0..3)
            .map(|k| ObservationEpoch {
                t_rx: t0.add_seconds(0.1 * k as f64),
                sample: None,
                sats: vec![SatObservation {
                    prn: Prn(7),
                    pseudorange_m: 2.2e7 + k as f64,
                    carrier_phase_cycles: Some(-1000.25 * k as f64),
                    doppler_hz: Some(1500.5),
                    cn0_dbhz: Some(44.0),
                    lli: u8::from(k == 1),
                }],
            })
            .collect();
        let header = ObsWriterHeader {
            marker_name: "rx".into(),
            interval_s: Some(0.1),
            ..Default::default()
        };
        let position = Position::<Ecef>::new(-3959694.6649, 3350112.6228, 3699521.7917);
        let path = std::env::temp_dir().join(format!("gnssrx_obs_stream_{}", std::process::id()));
        let mut stream = ObsStream {
            file: create(&path).unwrap(),
            header: header.clone(),
            position_line_at: None,
        };
        for e in &epochs {
            stream.write_epoch(e).unwrap();
        }
        stream.finish(Some(position)).unwrap();
        let whole = format_obs_v305(
            &ObsWriterHeader {
                approx_position: Some(position),
                ..header
            },
            &epochs,
        );
        assert_eq!(std::fs::read_to_string(&path).unwrap(), whole);
        std::fs::remove_file(&path).ok();
    }
}
