//! The receiver: builds the stages from one configuration and runs them over a sample source
//! in one pass, in scalar or vector mode ([`Mode`]).
//!
//! Inputs: a [`SampleSource`] (any format, complex baseband at the door), a
//! [`ReceiverConfig`], optionally a RINEX navigation file for an assisted start.
//! Outputs: events handed to a [`ReceiverSink`] as they happen (tracking records, navigation
//! events, observation epochs, raw and carrier-smoothed PVT solutions) and a [`RunReport`] at
//! the end (acquisition, per-channel summary, time to first fix, decoded navigation data).
//! Units: seconds from the first sample of the source for `ttff_s` and `tracked_s`; everything
//! else as in the stages.
//! References: DESIGN.md (the stage chain); Kaplan & Hegarty, "Understanding GPS/GNSS", 3rd
//! ed., ch. 8 (receiver architecture) and section 9.3 (vector tracking).
//!
//! Rooms: [`slot`] (a channel with its decoder, anchors and start check), [`pump`] (the
//! double-buffered block reader; [`pump::Runner`] for tracking alone), [`search`] (the
//! periodic search), [`images`] (the cross-correlation image check), [`quick`] (the assisted
//! quick anchor), [`state`] (events between blocks), [`report`] (the run summary).
//!
//! Stage chain: cold acquisition on the first samples -> one tracking channel per satellite
//! found (parallel over channels) -> an LNAV [`FrameDecoder`] per channel ->
//! [`ObservablesBuilder`] at every `obs_interval_ms` (all channels at the same sample) ->
//! [`PvtSolver`] (raw, and on Hatch-smoothed pseudoranges when smoothing is on); each raw
//! solution's clock bias steers the observables' time tag in whole milliseconds
//! ([`ObservablesBuilder::steer_clock`]). With an
//! assisting navigation file the first fix comes as soon as the time of week is known;
//! otherwise once four healthy satellites have decoded subframes 1-3 (the frame decoder
//! synchronises on the first subframe whose ten words pass parity, and the channels replay
//! the bits since phase lock at bit sync, so no subframe is lost to a late bit sync).
//!
//! Channel management: a channel that loses lock re-acquires in a narrow window by itself
//! (tracking's local search, for up to `max_attempts x interval_ms` of the tracking
//! re-acquisition settings, 30 s by default) and then goes idle. Every `search_interval_ms`
//! the receiver runs a cold search ([`Acquirer::search_with_known`]) on the next samples for
//! up to `search_batch` of the PRNs that have no active channel, taken in turn, when a channel
//! slot is free (fewer than `max_channels` active, idle slots are reused); the locked
//! channels' signals are cancelled from its verification dwell, and the strongest detections
//! start new channels at the searched sample. Searches happen at fixed sample positions, so a run is deterministic whatever the
//! thread count. A channel started this way gives observations only from its first TOW anchor
//! (its slot's old anchor is not valid for the new code-period count), and its first
//! observation carries the loss-of-lock flag.
//!
//! Time tags and the week: the receive time comes from the first TOW anchor; its week is the
//! one of the first subframe 1 decoded on any channel ([`FrameDecoder::subframe1_time`]), or
//! of an assisting ephemeris. Until then the observation epochs are held (at most
//! [`MAX_HELD_EPOCHS`]), then sent out relabelled, so no epoch carries the reference week when
//! the signal says otherwise ([`RunReport::week_source`]). The solver starts with the default
//! Klobuchar coefficients until subframe 4 page 18 (or the assisting file) gives the broadcast
//! ones.
//!
//! Channel allocation and checks: healthy satellites first (health from the assisting file or
//! a decoded subframe 1); a known-unhealthy satellite keeps a channel only until a healthy
//! detection needs it. Detections that are cross-correlation images of a stronger signal
//! ([`images`]) get no channel. [`CHANNEL_CHECK_S`] after it starts, a channel that never
//! phase-locked, shows sign changes without a bit edge, or tracks far below its acquisition
//! C/N0 is dropped. Every satellite found is reported with its [`SatStatus`]; when no fix
//! comes, [`RunReport::no_fix_reason`] says why.
//!
//! Assisted start: with a navigation file the ephemerides are known, so only the time of week
//! is missing. The LNAV decoder synchronises on two preambles 300 bits apart (up to 12 s);
//! the receiver anchors a channel earlier, on the first subframe whose preamble and TLM/HOW
//! words pass parity (IS-GPS-200 20.3.3.1, 20.3.3.2, 20.3.5.2) in either polarity, once a
//! second channel gives the same subframe start time of week within
//! [`QUICK_ANCHOR_MAX_SPREAD_S`] of received time (satellite ranges differ by under 20 ms):
//! the first fix then comes about 1.2 s after the first complete subframe start, 1.3-7.3 s
//! into the file. The week comes from the assisting ephemeris of that satellite.

pub mod images;
pub mod ins;
pub mod pump;
pub mod quick;
pub mod report;
pub mod schedule;
pub mod search;
pub mod slot;
pub mod state;
pub mod vector;

use crate::acquisition::{AcqConfig, AcqError, AcqOutcome, AcqResult, Acquirer};
use crate::deep::vector::{VectorConfig, VectorError};
use crate::io::rinex::nav::NavFile;
use crate::io::{IoError, SampleSource};
use crate::navdata::lnav::NavEvent;
use crate::navdata::EphemerisStore;
use crate::observables::tracking::ObservablesBuilder;
use crate::observables::ObservationEpoch;
use crate::pvt::{ConfigError, HatchConfig, HatchFilter, PvtConfig, PvtSolution, PvtSolver};
use crate::signal::Prn;
use crate::time::GpsTime;
use crate::tracking::{ChannelConfig, ChannelError, ChannelOutput};
use num_complex::Complex32;
use pump::BlockPump;
pub use quick::QUICK_ANCHOR_MAX_SPREAD_S;
use rayon::prelude::*;
pub use report::{ChannelReport, RunReport, SatStatus, WeekSource};
pub use schedule::{WeakSearchConfig, WeakSearchReport};
use search::{periodic_search, reject_images, store_health};
use serde::Serialize;
use slot::Slot;
use state::State;
use std::collections::BTreeMap;

/// Seconds per GPS week (IS-GPS-200 20.3.3.2: TOW counts 0..100799 of 6 s).
pub(crate) const SECONDS_PER_WEEK: f64 = 604_800.0;
/// The sample rate the default [`ReceiverConfig::tracking`] is validated at, Hz (any rate
/// works: [`ReceiverConfig::channel_config`] puts in the source's).
const DEFAULT_TRACKING_FS_HZ: f64 = 4.0e6;
/// Default of [`ReceiverConfig::max_channels`].
pub const DEFAULT_MAX_CHANNELS: usize = 12;
/// Observation epochs held back while the GPS week is unknown (5 min at 10 Hz); past that
/// they go out labelled with the reference week.
pub const MAX_HELD_EPOCHS: usize = 3000;
/// A channel is checked this long after it starts, s: dropped if it never phase-locked, or
/// has no bit sync although
/// its prompts changed sign at least [`NO_BIT_SYNC_MIN_TRANSITIONS`] times (a strong
/// acquisition, at or above [`BIT_SYNC_STRONG_CN0_DBHZ`]), or tracks more than
/// [`DROP_BELOW_ACQ_DB`] below its acquisition C/N0. A channel whose prompts have not changed
/// sign yet is kept (the data may hold no transitions: empty subframe 4/5 words, or a data-less
/// signal) and checked again as the transitions come.
pub const CHANNEL_CHECK_S: f64 = 2.0;
/// Sign changes without a consistent bit edge that mark a false or cross-correlation
/// detection (a real 45 dB-Hz signal decides after about 10; noise alone adds almost none).
pub const NO_BIT_SYNC_MIN_TRANSITIONS: u32 = 40;
/// Acquisitions at or above this C/N0 must reach bit sync within [`CHANNEL_CHECK_S`], dB-Hz;
/// weaker ones get [`WEAK_BIT_SYNC_DEADLINE_S`] (the histogram needs up to about 4 s at 30
/// dB-Hz, see `tracking::bitsync`).
pub const BIT_SYNC_STRONG_CN0_DBHZ: f64 = 35.0;
/// Bit-sync deadline of a weak acquisition, s.
pub const WEAK_BIT_SYNC_DEADLINE_S: f64 = 10.0;
/// A channel tracking this far below its acquisition C/N0 at the check is dropped, dB.
pub const DROP_BELOW_ACQ_DB: f64 = 10.0;

/// Which solution a PVT record is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum SolutionKind {
    /// From the raw code pseudoranges.
    Raw,
    /// From Hatch carrier-smoothed pseudoranges.
    Smoothed,
}

impl SolutionKind {
    /// The name used in CSV and JSON outputs.
    pub fn as_str(self) -> &'static str {
        match self {
            SolutionKind::Raw => "raw",
            SolutionKind::Smoothed => "smoothed",
        }
    }
}

/// Tracking architecture.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Mode {
    /// Independent scalar DLL/PLL/FLL loops per channel.
    Scalar,
    /// A navigation filter closes every channel's code and frequency loops ([`vector`]).
    Vector,
    /// Scalar tracking; the GNSS/INS EKF updates with the raw PVT position and velocity
    /// ([`ins`]).
    Loose,
    /// Scalar tracking; the GNSS/INS EKF updates with each satellite's pseudorange and
    /// Doppler ([`ins`]).
    Tight,
}

impl Mode {
    /// The name used in the summary.
    pub fn as_str(self) -> &'static str {
        match self {
            Mode::Scalar => "scalar",
            Mode::Vector => "vector",
            Mode::Loose => "loose",
            Mode::Tight => "tight",
        }
    }
}

/// Receiver settings; stage settings keep their own documented defaults.
#[derive(Debug, Clone)]
pub struct ReceiverConfig {
    /// Tracking architecture (default scalar).
    pub mode: Mode,
    /// The vector filter's settings (vector mode).
    pub vector: VectorConfig,
    /// Satellites to search for (default: PRN 1-32).
    pub prns: Vec<Prn>,
    /// Cold-start acquisition.
    pub acquisition: AcqConfig,
    /// Channel settings (loop bandwidths, coherent integration, correlator spacing, lock
    /// thresholds; [`ChannelConfig::new`]'s defaults). Its `fs_hz` is the source's sample rate
    /// whatever it holds here ([`ReceiverConfig::channel_config`]).
    pub tracking: ChannelConfig,
    /// Most satellites tracked at once: healthy satellites first (health from the assisting
    /// file or the decoded subframe 1), then the strongest; a known-unhealthy satellite keeps
    /// a channel only while no healthy one needs it. Default [`DEFAULT_MAX_CHANNELS`].
    pub max_channels: usize,
    /// Observation epoch interval, ms (all channels at the same sample). Default 100.
    pub obs_interval_ms: u32,
    /// Block of samples handed to the channels at a time, ms. Default 20.
    pub block_ms: u32,
    /// Interval of the search for satellites without a channel (not found at the start, or
    /// lost and idle), ms of signal; 0 turns it off. Default 5000.
    pub search_interval_ms: u32,
    /// Most PRNs in one periodic search, taken in turn from the PRNs without a channel (a
    /// rotating cursor over `prns`, so every PRN is searched every
    /// `ceil(missing / search_batch)` intervals). Default 8: with 21 PRNs missing, each is
    /// searched every 15 s at a third of the cost of searching all of them every 5 s.
    pub search_batch: usize,
    /// Reference week for the 10-bit week rollover and the receive time until a subframe 1
    /// gives the full week.
    pub reference_week: i32,
    /// The position solver (None: tracking and observables only).
    pub pvt: Option<PvtConfig>,
    /// Hatch carrier smoothing (None: raw solutions only).
    pub smoothing: Option<HatchConfig>,
    /// The IMU and coupling settings (loose and tight modes; required there).
    pub ins: Option<ins::InsConfig>,
    /// The weak-signal search schedule ([`schedule`]; None: the quick dwell only). Default
    /// None here, so library callers keep their runs unchanged unless they opt in;
    /// `process` turns it on (`--weak-search on`) with [`WeakSearchConfig::default`].
    pub weak: Option<WeakSearchConfig>,
}

impl ReceiverConfig {
    /// Defaults for all stages, with the rollover reference `reference_week`.
    pub fn new(reference_week: i32) -> ReceiverConfig {
        ReceiverConfig {
            mode: Mode::Scalar,
            vector: VectorConfig::default(),
            prns: Prn::all().collect(),
            acquisition: AcqConfig::default(),
            tracking: ChannelConfig::new(DEFAULT_TRACKING_FS_HZ),
            max_channels: DEFAULT_MAX_CHANNELS,
            obs_interval_ms: 100,
            block_ms: 20,
            search_interval_ms: 5000,
            search_batch: 8,
            reference_week,
            pvt: Some(PvtConfig::default()),
            smoothing: Some(HatchConfig::default()),
            ins: None,
            weak: None,
        }
    }

    /// The channel settings at sample rate `fs_hz`.
    pub fn channel_config(&self, fs_hz: f64) -> ChannelConfig {
        ChannelConfig {
            fs_hz,
            ..self.tracking
        }
    }

    /// Check every setting (and the stages' own settings).
    pub fn validate(&self) -> Result<(), ReceiverError> {
        let bad = |field: &'static str, expected: &'static str, found: String| {
            Err(ReceiverError::Config {
                field,
                expected,
                found,
            })
        };
        if self.prns.is_empty() {
            return bad("prns", "at least one PRN", "none".into());
        }
        if self.max_channels == 0 {
            return bad("max_channels", "at least 1", "0".into());
        }
        if !(1..=10_000).contains(&self.obs_interval_ms) || self.obs_interval_ms % 20 != 0 {
            return bad(
                "obs_interval_ms",
                "a multiple of 20 ms from 20 to 10000",
                self.obs_interval_ms.to_string(),
            );
        }
        if self.search_batch == 0 {
            return bad("search_batch", "at least 1", "0".into());
        }
        if !(1..=1000).contains(&self.block_ms) {
            return bad("block_ms", "1 to 1000 ms", self.block_ms.to_string());
        }
        if self.search_interval_ms != 0 && !(100..=3_600_000).contains(&self.search_interval_ms) {
            return bad(
                "search_interval_ms",
                "0 (off) or 100 to 3600000 ms",
                self.search_interval_ms.to_string(),
            );
        }
        self.acquisition.validate()?;
        self.tracking.validate()?;
        self.vector.validate()?;
        if let Some(p) = &self.pvt {
            p.validate()?;
        }
        if let Some(h) = &self.smoothing {
            h.validate()?;
        }
        if let Some(w) = &self.weak {
            w.validate()?;
        }
        if matches!(self.mode, Mode::Loose | Mode::Tight) {
            match &self.ins {
                None => return bad("ins", "an IMU file in loose and tight modes", "none".into()),
                Some(i)
                    if !(i.nav_rate_hz.is_finite()
                        && i.nav_rate_hz > 0.0
                        && i.nav_rate_hz <= 10_000.0) =>
                {
                    return bad(
                        "ins.nav_rate_hz",
                        "0 < rate <= 10000 Hz",
                        i.nav_rate_hz.to_string(),
                    )
                }
                Some(_) => {}
            }
        }
        Ok(())
    }
}

/// Why a run could not be made (bad input or settings; "no fix" is not an error).
#[derive(Debug, thiserror::Error)]
pub enum ReceiverError {
    /// A receiver setting is out of range.
    #[error("receiver setting {field}: expected {expected}, found {found}")]
    Config {
        field: &'static str,
        expected: &'static str,
        found: String,
    },
    /// Reading the samples failed.
    #[error(transparent)]
    Io(#[from] IoError),
    /// The acquisition settings are invalid for this input.
    #[error(transparent)]
    Acquisition(#[from] AcqError),
    /// The tracking settings are invalid for this input.
    #[error(transparent)]
    Channel(#[from] ChannelError),
    /// The PVT or smoothing settings are invalid.
    #[error(transparent)]
    Pvt(#[from] ConfigError),
    /// The vector filter's settings are invalid.
    #[error(transparent)]
    Vector(#[from] VectorError),
}

/// Receives the run's events as they happen; every method has an empty default.
pub trait ReceiverSink {
    /// Channel `k` (satellite `prn`) produced these integrations and bits in a block.
    fn tracking(&mut self, _k: usize, _prn: Prn, _out: &ChannelOutput, _frame_sync: bool) {}
    /// A navigation event of `prn`.
    fn nav_event(&mut self, _prn: Prn, _event: &NavEvent) {}
    /// An observation epoch (all channels at one sample).
    fn observation(&mut self, _epoch: &ObservationEpoch) {}
    /// A solution of `epoch` (raw or smoothed).
    fn solution(&mut self, _kind: SolutionKind, _sol: &PvtSolution, _epoch: &ObservationEpoch) {}
    /// A GNSS/INS navigation output row (loose and tight modes).
    fn ins_nav(&mut self, _rec: &ins::InsNavRecord) {}
}

/// A sink that ignores everything (for runs where only the report matters).
pub struct NullSink;
impl ReceiverSink for NullSink {}

/// What the cold search at the start gave.
struct ColdStart {
    /// Detections that get a channel (sorted by PRN).
    acquired: Vec<AcqResult>,
    not_found: Vec<(Prn, f64)>,
    /// Cross-correlation images, with the satellite each images.
    images: Vec<(AcqResult, Prn)>,
    /// Found, but beyond `max_channels`.
    no_channel: Vec<AcqResult>,
}

/// The cold search on the first samples (`head`, from `start`): images rejected, healthy
/// satellites first (health from the assisting store), then the strongest, up to
/// `max_channels`.
fn cold_start(
    src: &SampleSource,
    cfg: &ReceiverConfig,
    acq: &mut Acquirer,
    head: &mut [Complex32],
    assist_store: &EphemerisStore,
) -> Result<ColdStart, ReceiverError> {
    let start = src.position();
    let n = src.try_read_at(start, head)?;
    let outcomes = if n < acq.samples_needed() {
        Vec::new()
    } else {
        acq.cold(head, start, &cfg.prns)?
    };
    let found: Vec<AcqResult> = outcomes.iter().filter_map(|o| o.found()).cloned().collect();
    let not_found: Vec<(Prn, f64)> = outcomes
        .iter()
        .filter_map(|o| match o {
            AcqOutcome::NotFound { prn, metric } => Some((*prn, *metric)),
            AcqOutcome::Found(_) => None,
        })
        .collect();
    let (mut acquired, images) = reject_images(src.fs_hz(), &head[..n.min(head.len())], found, &[]);
    let unhealthy = |p: Prn| store_health(assist_store, p).is_some_and(|h| h != 0);
    acquired.sort_by(|a, b| {
        unhealthy(a.prn)
            .cmp(&unhealthy(b.prn))
            .then(b.metric.total_cmp(&a.metric))
    });
    let no_channel: Vec<AcqResult> = acquired.split_off(acquired.len().min(cfg.max_channels));
    acquired.sort_by_key(|a| a.prn);
    Ok(ColdStart {
        acquired,
        not_found,
        images,
        no_channel,
    })
}

/// Run the receiver over `src` from its current position to the end.
///
/// `assist`: ephemerides and ionosphere/UTC parameters from a navigation file (the signal's
/// own decoded values are added as they arrive).
pub fn run(
    src: &mut SampleSource,
    cfg: &ReceiverConfig,
    assist: Option<&NavFile>,
    sink: &mut dyn ReceiverSink,
) -> Result<RunReport, ReceiverError> {
    cfg.validate()?;
    match (cfg.mode, &cfg.ins) {
        (Mode::Loose | Mode::Tight, Some(i)) => {
            let pvt = cfg.pvt.clone().unwrap_or_default();
            let mut driver =
                ins::InsDriver::new(sink, i, cfg.mode, assist, pvt, cfg.tracking.narrow);
            let mut report = run_with(src, cfg, assist, &mut driver)?;
            report.ins = Some(driver.finish());
            Ok(report)
        }
        _ => run_with(src, cfg, assist, sink),
    }
}

/// [`run`] with the sink (the caller's, or the coupling driver in front of it).
fn run_with(
    src: &mut SampleSource,
    cfg: &ReceiverConfig,
    assist: Option<&NavFile>,
    sink: &mut dyn ReceiverSink,
) -> Result<RunReport, ReceiverError> {
    let fs = src.fs_hz();
    let mut acq = Acquirer::new(fs, &cfg.acquisition)?;
    let start = src.position();
    let mut head = vec![Complex32::new(0.0, 0.0); acq.samples_needed()];
    let assist_store = assist.map(NavFile::store).unwrap_or_default();
    let cold = cold_start(src, cfg, &mut acq, &mut head, &assist_store)?;
    let mut report = RunReport {
        fs_hz: fs,
        mode: cfg.mode,
        signal_s: 0.0,
        acquired: cold.acquired.clone(),
        not_found: cold.not_found.clone(),
        acquired_later: Vec::new(),
        channels: Vec::new(),
        epochs: 0,
        fixes_raw: 0,
        fixes_smoothed: 0,
        fixes_invalid: 0,
        screened: Default::default(),
        ttff_s: None,
        decoded: EphemerisStore::new(),
        iono: assist.and_then(|a| a.iono),
        utc: assist.and_then(|a| a.utc),
        week_source: None,
        no_fix_reason: None,
        ins: None,
        weak_search: WeakSearchReport::default(),
    };
    if cold.acquired.is_empty() && cfg.search_interval_ms == 0 {
        report.no_fix_reason = Some("no satellite acquired".into());
        return Ok(report);
    }
    let ch_cfg = cfg.channel_config(fs);
    ch_cfg.validate()?;
    let mut st = new_state(cfg, assist_store, &report, assist.is_some(), sink)?;
    let mut slots: Vec<Slot> = Vec::new();
    for a in &cold.acquired {
        st.start_channel(&mut slots, &ch_cfg, a)?;
    }
    for (a, of) in &cold.images {
        st.note(a, SatStatus::Image { of_prn: of.0 });
    }
    for a in &cold.no_channel {
        st.note(a, SatStatus::NoFreeChannel);
    }
    let vector = match cfg.mode {
        Mode::Vector => Some(vector::VectorTracking::new(cfg.vector, fs)?),
        Mode::Scalar | Mode::Loose | Mode::Tight => None,
    };
    let weak = cfg
        .weak
        .as_ref()
        .map(|w| schedule::WeakSchedule::new(w, fs, cfg.acquisition.doppler_max_hz, start))
        .transpose()?;
    let mut run = Pass {
        cfg,
        ch_cfg,
        acq: &mut acq,
        head: &mut head,
        fs_hz: fs,
        vector,
        weak,
    };
    let total = run.pump(src, &mut st, &mut slots, &mut report.acquired_later)?;
    if let Some(w) = run.weak.as_mut() {
        w.check_pending(&slots);
        report.weak_search = w.report;
    }
    finish(st, &slots, report, total, start, run.vector.as_ref())
}

/// The run state before the first block.
fn new_state<'a>(
    cfg: &ReceiverConfig,
    store: EphemerisStore,
    report: &RunReport,
    assisted: bool,
    sink: &'a mut dyn ReceiverSink,
) -> Result<State<'a>, ReceiverError> {
    // Until subframe 4 page 18 (or the assisting file) gives the broadcast ionosphere, the
    // solver uses the default coefficients (the first fix can come 12 min before that page).
    let iono = report.iono;
    let solver_iono = Some(iono.unwrap_or(crate::navdata::klobuchar::DEFAULT_KLOBUCHAR));
    let make_solver = |p: &PvtConfig| PvtSolver::new(p.clone(), solver_iono);
    let raw = cfg.pvt.as_ref().map(make_solver).transpose()?;
    let smooth = match (&cfg.pvt, &cfg.smoothing) {
        (Some(p), Some(h)) => Some((make_solver(p)?, HatchFilter::new(*h))),
        _ => None,
    };
    Ok(State {
        obs: ObservablesBuilder::new(cfg.max_channels, report.fs_hz, cfg.reference_week),
        store,
        decoded: EphemerisStore::new(),
        iono,
        utc: report.utc,
        raw,
        smooth,
        assisted,
        sats: BTreeMap::new(),
        epochs: 0,
        fixes_raw: 0,
        fixes_smoothed: 0,
        fixes_invalid: 0,
        ttff: None,
        reference: GpsTime::new(cfg.reference_week, 0.0),
        max_channels: cfg.max_channels,
        week: None,
        held: Vec::new(),
        last_no_fix: None,
        last_raw: None,
        sink,
    })
}

/// One pass over the source: the settings and the search engine it uses.
struct Pass<'a> {
    cfg: &'a ReceiverConfig,
    ch_cfg: ChannelConfig,
    acq: &'a mut Acquirer,
    head: &'a mut [Complex32],
    fs_hz: f64,
    /// The vector loop (vector mode).
    vector: Option<vector::VectorTracking>,
    /// The weak-signal search schedule.
    weak: Option<schedule::WeakSchedule>,
}

impl Pass<'_> {
    /// Pump the blocks through the slots to the end of the source: after each block the
    /// events, the start checks, the epoch (when one ends there) and the periodic search (when
    /// one is due). Returns the samples processed.
    fn pump(
        &mut self,
        src: &mut SampleSource,
        st: &mut State<'_>,
        slots: &mut Vec<Slot>,
        acquired_later: &mut Vec<AcqResult>,
    ) -> Result<u64, ReceiverError> {
        let cfg = self.cfg;
        let fs = self.fs_hz;
        let epoch_n = ((fs * cfg.obs_interval_ms as f64 * 1e-3).round() as u64).max(1);
        let search_n = (fs * cfg.search_interval_ms as f64 * 1e-3).round() as u64;
        // The next search position after the one at or before `end` (searches run after the
        // block that ends at or past their position).
        let after = |next: u64, end: u64| -> u64 {
            let mut n = next;
            while search_n > 0 && n <= end {
                n += search_n;
            }
            n
        };
        let mut next_search = src.position().0.saturating_add(search_n);
        let mut search_cursor = 0usize;
        let mut pump = BlockPump::new(fs, cfg.block_ms, epoch_n);
        pump.start(src, (search_n > 0).then_some(next_search))?;
        let mut total = 0u64;
        loop {
            let stop =
                |end: crate::units::SampleIndex| (search_n > 0).then(|| after(next_search, end.0));
            let processed = pump.advance(src, stop, |block| {
                slots.par_iter_mut().for_each(|s| {
                    s.output.clear();
                    s.channel.process(block, &mut s.output);
                })
            })?;
            let Some((at, len)) = processed else {
                break;
            };
            let end = at + len as u64;
            st.on_block(slots, fs);
            st.check_channels(slots, end, fs);
            total += len as u64;
            if pump.is_epoch(end) {
                st.on_epoch(end, slots);
            }
            if let Some(v) = self.vector.as_mut() {
                let pvt = cfg.pvt.clone().unwrap_or_default();
                let fix = st.last_raw.as_ref().map(|s| (st.fixes_raw, s));
                v.on_block(end, slots, &st.obs, &st.store, st.iono.as_ref(), &pvt, fix);
            }
            if search_n > 0 && end.0 >= next_search {
                next_search = after(next_search, end.0);
                self.search(src, end, st, slots, &mut search_cursor, acquired_later)?;
            }
            self.weak_search(src, end, st, slots, acquired_later)?;
        }
        Ok(total)
    }

    /// The weak-signal schedule after the block ending at `end` ([`schedule`]), and the
    /// channels it starts.
    fn weak_search(
        &mut self,
        src: &SampleSource,
        end: crate::units::SampleIndex,
        st: &mut State<'_>,
        slots: &mut Vec<Slot>,
        acquired_later: &mut Vec<AcqResult>,
    ) -> Result<(), ReceiverError> {
        let Some(weak) = self.weak.as_mut() else {
            return Ok(());
        };
        let unhealthy = |p: Prn| st.unhealthy(slots, p);
        let ctx = schedule::Context {
            prns: &self.cfg.prns,
            max_channels: self.cfg.max_channels,
            doppler_max_hz: self.cfg.acquisition.doppler_max_hz,
            store: &st.store,
            last_fix: st.last_raw.as_ref(),
            unhealthy: &unhealthy,
        };
        let found = weak.after_block(src, end, slots, &ctx)?;
        for a in &found {
            st.start_channel(slots, &self.ch_cfg, a)?;
            acquired_later.push(*a);
        }
        weak.started(&found);
        Ok(())
    }

    /// The periodic search after the block ending at `end`, and the channels it starts.
    fn search(
        &mut self,
        src: &SampleSource,
        end: crate::units::SampleIndex,
        st: &mut State<'_>,
        slots: &mut Vec<Slot>,
        cursor: &mut usize,
        acquired_later: &mut Vec<AcqResult>,
    ) -> Result<(), ReceiverError> {
        let unhealthy: Vec<Prn> = slots
            .iter()
            .map(Slot::prn)
            .filter(|&p| st.unhealthy(slots, p))
            .collect();
        let search = periodic_search(
            src, end, self.acq, self.head, self.cfg, slots, &unhealthy, cursor,
        )?;
        for (a, of) in &search.images {
            st.note(a, SatStatus::Image { of_prn: of.0 });
        }
        for a in search.found {
            if !st.has_free_slot(slots) {
                if st.unhealthy(slots, a.prn) {
                    st.note(&a, SatStatus::NoFreeChannel);
                    continue;
                }
                st.release_unhealthy(slots);
            }
            st.start_channel(slots, &self.ch_cfg, &a)?;
            acquired_later.push(a);
        }
        Ok(())
    }
}

/// The end of the run: every slot retired into the statistics, held epochs released, the
/// report filled in.
fn finish(
    mut st: State<'_>,
    slots: &[Slot],
    mut report: RunReport,
    total: u64,
    start: crate::units::SampleIndex,
    vector: Option<&vector::VectorTracking>,
) -> Result<RunReport, ReceiverError> {
    let fs = report.fs_hz;
    for (k, slot) in slots.iter().enumerate() {
        if slot.is_active() && !slot.checked && slot.channel.bit_residue().is_none() {
            st.set_status(slot.prn(), SatStatus::Unconfirmed);
        }
        st.retire(slots, k);
    }
    st.release_held(WeekSource::Reference);
    report.week_source = st.week;
    report.no_fix_reason = (st.fixes_raw == 0).then(|| st.no_fix_reason(slots));
    report.signal_s = total as f64 / fs;
    report.epochs = st.epochs;
    report.fixes_raw = st.fixes_raw;
    report.fixes_smoothed = st.fixes_smoothed;
    report.fixes_invalid = st.fixes_invalid;
    if let Some(s) = st.raw.as_ref() {
        report.screened = s.screen_counts();
    }
    report.ttff_s = st.ttff.map(|s| (s - start) as f64 / fs);
    report.iono = st.iono;
    report.utc = st.utc;
    let healths: BTreeMap<u8, Option<u8>> = st
        .sats
        .keys()
        .map(|&p| (p, st.health(slots, Prn(p))))
        .collect();
    report.channels = st
        .sats
        .iter()
        .map(|(&prn, s)| {
            let mut r = s.report(prn, healths[&prn], start, fs);
            r.innovations = vector.and_then(|v| v.stats(prn));
            r
        })
        .collect();
    report.decoded = st.decoded;
    Ok(report)
}

#[cfg(test)]
mod tests {
    use super::search::nco_signal;
    use super::*;
    use crate::tracking::{ChannelInit, TrackingChannel};
    use crate::units::SampleIndex;

    /// A channel started from an acquisition result replicates, at the result's sample, the
    /// code offset of that result (the convention the acquisition cancels known signals in),
    /// and one code period later the same offset minus the period.
    #[test]
    fn nco_signal_follows_the_acquisition_convention() {
        let fs_hz = 4e6;
        let a = AcqResult {
            prn: Prn(9),
            at: SampleIndex(123_456),
            code_phase_chips: 0.0,
            code_offset_samples: 1234.56,
            doppler_hz: 2345.0,
            metric: 10.0,
            cn0_dbhz: 45.0,
        };
        let a = AcqResult {
            code_phase_chips: (1023.0 - a.code_offset_samples * 1.023e6 / fs_hz).rem_euclid(1023.0),
            ..a
        };
        let init = ChannelInit {
            prn: a.prn,
            at: a.at,
            code_phase_chips: a.code_phase_chips,
            doppler_hz: a.doppler_hz,
        };
        let ch = TrackingChannel::new(&ChannelConfig::new(fs_hz), &init).unwrap();
        for later in [0u64, 4000, 40_001] {
            let at = SampleIndex(a.at.0 + later);
            let k = nco_signal(&ch, at).expect("code rate above zero");
            let want = a.code_offset_at(at, fs_hz);
            let period = fs_hz * 1e-3 / (1.0 + a.doppler_hz / crate::signal::L1_HZ);
            let d = (k.code_offset_samples - want).rem_euclid(period);
            assert!(
                d.min(period - d) < 0.01,
                "{later}: {} vs {want}",
                k.code_offset_samples
            );
            assert!((k.doppler_hz - a.doppler_hz).abs() < 0.01);
        }
    }
}
