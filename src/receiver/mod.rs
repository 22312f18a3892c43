//! The receiver: builds the stages from one configuration and runs them over a sample source
//! in one pass (scalar mode).
//!
//! Inputs: a [`SampleSource`] (any format, complex baseband at the door), a
//! [`ReceiverConfig`], optionally a RINEX navigation file for an assisted start.
//! Outputs: events handed to a [`ReceiverSink`] as they happen (tracking records, navigation
//! events, observation epochs, raw and carrier-smoothed PVT solutions) and a [`RunReport`] at
//! the end (acquisition, per-channel summary, time to first fix, decoded navigation data).
//! Units: seconds from the first sample of the source for `ttff_s` and `tracked_s`; everything
//! else as in the stages.
//! References: DESIGN.md (the stage chain); Kaplan & Hegarty, "Understanding GPS/GNSS", 3rd
//! ed., ch. 8 (receiver architecture).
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

use crate::acquisition::{
    AcqConfig, AcqError, AcqOutcome, AcqResult, Acquirer, KnownSignal, SearchRequest,
};
use crate::dsp::SampleBlock;
use crate::io::rinex::nav::NavFile;
use crate::io::{IoError, SampleSource};
use crate::navdata::lnav::{
    decode_header, parity::decode_word, FrameDecoder, NavEvent, Polarity, PREAMBLE, WORD_BITS,
};
use crate::navdata::{EphemerisStore, IonoParams, UtcParams};
use crate::observables::tracking::{ChannelSnapshot, ObservablesBuilder};
use crate::observables::{ObservationEpoch, LLI_SLIP};
use crate::pvt::{ConfigError, HatchConfig, HatchFilter, NoFix, PvtConfig, PvtSolution, PvtSolver};
use crate::signal::Prn;
use crate::time::GpsTime;
use crate::tracking::{
    ChannelConfig, ChannelError, ChannelInit, ChannelOutput, ChannelState, TrackingChannel,
};
use crate::units::SampleIndex;
use images::{explaining_emitter, SignalAt};
use num_complex::Complex32;
use rayon::prelude::*;
use serde::Serialize;
use std::collections::{BTreeMap, VecDeque};

/// Largest spread of received time between two channels' anchors of the same subframe for the
/// assisted quick anchor, s (GPS ranges 67-86 ms differ by at most about 20 ms).
pub const QUICK_ANCHOR_MAX_SPREAD_S: f64 = 0.03;
/// Bits the quick anchor looks at: D29*, D30* of the previous word, then TLM and HOW.
const QUICK_BITS: usize = 2 + 2 * WORD_BITS;
/// Seconds per GPS week (IS-GPS-200 20.3.3.2: TOW counts 0..100799 of 6 s).
const SECONDS_PER_WEEK: f64 = 604_800.0;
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

/// A subframe start found by the quick anchor: the anchor event it would give.
#[derive(Debug, Clone, Copy)]
struct QuickCandidate {
    start_tow_s: f64,
    tow_s: f64,
    sample: SampleIndex,
    subframe_id: u8,
    polarity: Polarity,
}

/// The last [`QUICK_BITS`] hard bits of one channel, for the assisted quick anchor.
#[derive(Debug, Clone, Default)]
struct QuickAnchor {
    bits: VecDeque<(bool, SampleIndex)>,
    candidate: Option<QuickCandidate>,
    done: bool,
}

impl QuickAnchor {
    /// Push one bit; returns a candidate when the window holds a valid TLM and HOW.
    fn push(&mut self, bit: bool, sample: SampleIndex) -> Option<QuickCandidate> {
        self.bits.push_back((bit, sample));
        if self.bits.len() > QUICK_BITS {
            self.bits.pop_front();
        }
        if self.bits.len() < QUICK_BITS {
            return None;
        }
        for polarity in [Polarity::Upright, Polarity::Inverted] {
            let flip = polarity == Polarity::Inverted;
            let word = |from: usize, n: usize| -> u32 {
                self.bits
                    .iter()
                    .skip(from)
                    .take(n)
                    .fold(0u32, |acc, &(b, _)| (acc << 1) | u32::from(b != flip))
            };
            let prev = word(0, 2);
            let (w0, w1) = (word(2, WORD_BITS), word(2 + WORD_BITS, WORD_BITS));
            if w0 >> 22 != PREAMBLE {
                continue;
            }
            let Some(d1) = decode_word(w0, prev & 2 != 0, prev & 1 != 0) else {
                continue;
            };
            let Some(d2) = decode_word(w1, w0 & 2 != 0, w0 & 1 != 0) else {
                continue;
            };
            let mut data = [0u32; 10];
            data[0] = d1;
            data[1] = d2;
            let Ok((_, how)) = decode_header(&data) else {
                continue;
            };
            return Some(QuickCandidate {
                start_tow_s: how.subframe_start_tow_s(),
                tow_s: how.next_subframe_tow_s(),
                sample: self.bits[2].1,
                subframe_id: how.subframe_id,
                polarity,
            });
        }
        None
    }
}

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

/// Receiver settings; stage settings keep their own documented defaults.
#[derive(Debug, Clone)]
pub struct ReceiverConfig {
    /// Satellites to search for (default: PRN 1-32).
    pub prns: Vec<Prn>,
    /// Cold-start acquisition.
    pub acquisition: AcqConfig,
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
}

impl ReceiverConfig {
    /// Defaults for all stages, with the rollover reference `reference_week`.
    pub fn new(reference_week: i32) -> ReceiverConfig {
        ReceiverConfig {
            prns: Prn::all().collect(),
            acquisition: AcqConfig::default(),
            max_channels: DEFAULT_MAX_CHANNELS,
            obs_interval_ms: 100,
            block_ms: 20,
            search_interval_ms: 5000,
            search_batch: 8,
            reference_week,
            pvt: Some(PvtConfig::default()),
            smoothing: Some(HatchConfig::default()),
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
        if let Some(p) = &self.pvt {
            p.validate()?;
        }
        if let Some(h) = &self.smoothing {
            h.validate()?;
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
}

/// A sink that ignores everything (for runs where only the report matters).
pub struct NullSink;
impl ReceiverSink for NullSink {}

/// One satellite's summary (over all the channels that tracked it).
#[derive(Debug, Clone, Serialize)]
pub struct ChannelReport {
    pub prn: u8,
    /// First acquisition: Doppler, Hz, and its C/N0 estimate, dB-Hz.
    pub acq_doppler_hz: f64,
    pub acq_cn0_dbhz: f64,
    /// Time of the first acquisition from the first sample, s.
    pub acquired_at_s: f64,
    /// Acquisitions (1 + later searches that restarted it after it went idle).
    pub acquisitions: u32,
    /// Time with phase lock, s.
    pub tracked_s: f64,
    /// Mean reported C/N0 over the run, dB-Hz.
    pub cn0_dbhz_mean: Option<f64>,
    pub bit_sync: bool,
    pub subframes_decoded: u64,
    pub parity_failures: u64,
    /// Subframes 1-3 decoded into an ephemeris.
    pub ephemeris: bool,
    /// SV health from the decoded subframe 1 or the assisting file (0 = healthy).
    pub health: Option<u8>,
    /// What happened to the satellite.
    pub status: SatStatus,
}

/// What the receiver did with an acquired satellite.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum SatStatus {
    /// Tracked on a channel (until the end of the run or the loss of its signal).
    Tracked,
    /// Tracked, but unhealthy: excluded from the solution.
    Unhealthy,
    /// Found, but every channel was taken (by healthier or stronger satellites).
    NoFreeChannel,
    /// A cross-correlation image of a stronger satellite; no channel started.
    Image { of_prn: u8 },
    /// Started, then dropped: prompt sign changes without a consistent bit edge.
    NoBitSync,
    /// Started, then dropped: never phase-locked by the deadline.
    NoPhaseLock,
    /// Started, then dropped: tracking far below its acquisition C/N0.
    WeakerThanAcquired,
    /// Its channel was given to a healthy satellite.
    ReleasedForHealthy,
    /// Found too close to the end of the run for the start check, with no bit sync: not
    /// confirmed as a real signal.
    Unconfirmed,
}

impl SatStatus {
    /// One line for people.
    pub fn describe(&self) -> String {
        match self {
            SatStatus::Tracked => "tracked".into(),
            SatStatus::Unhealthy => "tracked, unhealthy: excluded from the solution".into(),
            SatStatus::NoFreeChannel => "found, no free channel".into(),
            SatStatus::Image { of_prn } => {
                format!("rejected: cross-correlation image of G{of_prn:02}")
            }
            SatStatus::NoBitSync => format!(
                "dropped: {NO_BIT_SYNC_MIN_TRANSITIONS} prompt sign changes but no bit sync (a cross-correlation or false detection)"
            ),
            SatStatus::NoPhaseLock => {
                "dropped: no phase lock by the start check (a cross-correlation or false detection)"
                    .into()
            }
            SatStatus::WeakerThanAcquired => format!(
                "dropped: tracked more than {DROP_BELOW_ACQ_DB} dB below its acquisition C/N0"
            ),
            SatStatus::ReleasedForHealthy => {
                "unhealthy: channel released for a healthy satellite".into()
            }
            SatStatus::Unconfirmed => format!(
                "unconfirmed: found less than {CHANNEL_CHECK_S} s before the end, no bit sync"
            ),
        }
    }
}

/// Where the week of the time tags came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum WeekSource {
    /// A subframe 1 decoded from the signal.
    Decoded,
    /// The assisting navigation file.
    Assisted,
    /// Only the reference week (no subframe 1 decoded): the tags may be whole weeks off.
    Reference,
}

/// What a run produced besides the streamed events.
#[derive(Debug, Clone)]
pub struct RunReport {
    pub fs_hz: f64,
    /// Signal processed, s.
    pub signal_s: f64,
    /// Satellites found by the cold search (sorted by PRN).
    pub acquired: Vec<AcqResult>,
    /// Satellites searched but not found at the start, with their best metric.
    pub not_found: Vec<(Prn, f64)>,
    /// Satellites found by the periodic searches, in the order found.
    pub acquired_later: Vec<AcqResult>,
    pub channels: Vec<ChannelReport>,
    /// Observation epochs formed.
    pub epochs: usize,
    pub fixes_raw: usize,
    pub fixes_smoothed: usize,
    /// Time of the first fix from the first sample, s.
    pub ttff_s: Option<f64>,
    /// Ephemerides decoded from the signal (not the assisting file's).
    pub decoded: EphemerisStore,
    pub iono: Option<IonoParams>,
    pub utc: Option<UtcParams>,
    /// The week of the time tags (None: no epoch was formed).
    pub week_source: Option<WeekSource>,
    /// Why no fix came, when none did.
    pub no_fix_reason: Option<String>,
}

/// Per-satellite run statistics.
#[derive(Debug, Clone)]
struct SatStats {
    first: AcqResult,
    acquisitions: u32,
    tracked_s: f64,
    cn0_sum: f64,
    cn0_n: usize,
    subframes: u64,
    parity_failures: u64,
    ephemeris: bool,
    bit_sync: bool,
    health: Option<u8>,
    status: SatStatus,
}

impl SatStats {
    fn new(first: AcqResult, status: SatStatus) -> SatStats {
        SatStats {
            first,
            acquisitions: 0,
            tracked_s: 0.0,
            cn0_sum: 0.0,
            cn0_n: 0,
            subframes: 0,
            parity_failures: 0,
            ephemeris: false,
            bit_sync: false,
            health: None,
            status,
        }
    }
}

/// One channel slot: its tracking channel and its per-block output.
struct Slot {
    channel: TrackingChannel,
    output: ChannelOutput,
    /// Acquisition that started the channel.
    started: AcqResult,
    /// The start check ([`CHANNEL_CHECK_S`]) is done.
    checked: bool,
    /// C/N0 sum and count over the second before the check.
    cn0_recent: (f64, usize),
    /// The channel has been phase-locked at some integration.
    phase_locked_once: bool,
}

struct State<'a> {
    decoders: Vec<FrameDecoder>,
    obs: ObservablesBuilder,
    store: EphemerisStore,
    decoded: EphemerisStore,
    iono: Option<IonoParams>,
    utc: Option<UtcParams>,
    raw: Option<PvtSolver>,
    smooth: Option<(PvtSolver, HatchFilter)>,
    /// Per slot: the satellite, whether its observations wait for a first TOW anchor (a
    /// restarted slot), and whether its next observation carries the loss-of-lock flag.
    prns: Vec<Prn>,
    awaiting_anchor: Vec<bool>,
    slip_pending: Vec<bool>,
    /// Per slot: the assisted quick anchor (None without an assisting navigation file).
    quick: Option<Vec<QuickAnchor>>,
    sats: BTreeMap<u8, SatStats>,
    epochs: usize,
    fixes_raw: usize,
    fixes_smoothed: usize,
    ttff: Option<SampleIndex>,
    reference: GpsTime,
    max_channels: usize,
    /// Where the week of the time tags comes from, once known.
    week: Option<WeekSource>,
    /// Epochs formed while the week is unknown (sent out relabelled once it is).
    held: Vec<ObservationEpoch>,
    /// The last epoch's reason for no fix.
    last_no_fix: Option<NoFix>,
    sink: &'a mut dyn ReceiverSink,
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
    let fs = src.fs_hz();
    let mut acq = Acquirer::new(fs, &cfg.acquisition)?;
    let start = src.position();
    let mut head = vec![Complex32::new(0.0, 0.0); acq.samples_needed()];
    let n = src.try_read_at(start, &mut head)?;
    let outcomes = if n < acq.samples_needed() {
        Vec::new()
    } else {
        acq.cold(&head, start, &cfg.prns)?
    };
    let found: Vec<AcqResult> = outcomes.iter().filter_map(|o| o.found()).cloned().collect();
    let not_found: Vec<(Prn, f64)> = outcomes
        .iter()
        .filter_map(|o| match o {
            AcqOutcome::NotFound { prn, metric } => Some((*prn, *metric)),
            AcqOutcome::Found(_) => None,
        })
        .collect();
    // Cross-correlation images of the stronger detections get no channel.
    let (mut acquired, images) = reject_images(fs, &head[..n.min(head.len())], found, &[]);
    // Healthy satellites first (health known from the assisting file), then the strongest.
    let assist_store = assist.map(NavFile::store).unwrap_or_default();
    let unhealthy = |p: Prn| store_health(&assist_store, p).is_some_and(|h| h != 0);
    acquired.sort_by(|a, b| {
        unhealthy(a.prn)
            .cmp(&unhealthy(b.prn))
            .then(b.metric.total_cmp(&a.metric))
    });
    let no_channel: Vec<AcqResult> = acquired.split_off(acquired.len().min(cfg.max_channels));
    acquired.sort_by_key(|a| a.prn);
    let mut report = RunReport {
        fs_hz: fs,
        signal_s: 0.0,
        acquired: acquired.clone(),
        not_found,
        acquired_later: Vec::new(),
        channels: Vec::new(),
        epochs: 0,
        fixes_raw: 0,
        fixes_smoothed: 0,
        ttff_s: None,
        decoded: EphemerisStore::new(),
        iono: assist.and_then(|a| a.iono),
        utc: assist.and_then(|a| a.utc),
        week_source: None,
        no_fix_reason: None,
    };
    if acquired.is_empty() && cfg.search_interval_ms == 0 {
        report.no_fix_reason = Some("no satellite acquired".into());
        return Ok(report);
    }
    let ch_cfg = ChannelConfig::new(fs);
    ch_cfg.validate()?;
    let reference = GpsTime::new(cfg.reference_week, 0.0);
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
    let mut st = State {
        decoders: Vec::new(),
        obs: ObservablesBuilder::new(cfg.max_channels, fs, cfg.reference_week),
        store: assist_store,
        decoded: EphemerisStore::new(),
        iono,
        utc: report.utc,
        raw,
        smooth,
        prns: Vec::new(),
        awaiting_anchor: Vec::new(),
        slip_pending: Vec::new(),
        quick: assist.map(|_| Vec::new()),
        sats: BTreeMap::new(),
        epochs: 0,
        fixes_raw: 0,
        fixes_smoothed: 0,
        ttff: None,
        reference,
        max_channels: cfg.max_channels,
        week: None,
        held: Vec::new(),
        last_no_fix: None,
        sink,
    };
    let mut slots: Vec<Slot> = Vec::new();
    for a in &acquired {
        st.start_channel(&mut slots, &ch_cfg, a)?;
    }
    for (a, of) in &images {
        st.note(a, SatStatus::Image { of_prn: of.0 });
    }
    for a in &no_channel {
        st.note(a, SatStatus::NoFreeChannel);
    }

    let block_n = ((fs * cfg.block_ms as f64 * 1e-3) as usize).max(1);
    let epoch_n = ((fs * cfg.obs_interval_ms as f64 * 1e-3).round() as u64).max(1);
    let search_n = (fs * cfg.search_interval_ms as f64 * 1e-3).round() as u64;
    let mut next_search = start.0.saturating_add(search_n);
    let mut search_cursor = 0usize;
    // Two block buffers: the next block is read (and decoded) while the channels work on the
    // current one, so the file input is off the critical path.
    let mut buf = vec![Complex32::new(0.0, 0.0); block_n];
    let mut next_buf = vec![Complex32::new(0.0, 0.0); block_n];
    // Samples in the block starting at `pos`: up to the next epoch and the next search.
    let block_len = |pos: u64, next_search: u64| -> usize {
        let mut want = block_n.min((epoch_n - pos % epoch_n) as usize);
        if search_n > 0 && next_search > pos {
            want = want.min((next_search - pos) as usize);
        }
        want
    };
    let mut total = 0u64;
    let first_pos = src.position().0;
    let mut current = src.read_block(&mut buf[..block_len(first_pos, next_search)])?;
    while let Some((at, len)) = current {
        let end = at + len as u64;
        // The search (if one is due at `end`) runs after this block, before the next one.
        let search_due = search_n > 0 && end.0 >= next_search;
        let mut next_search_after = next_search;
        while search_due && next_search_after <= end.0 {
            next_search_after += search_n;
        }
        let want = block_len(end.0, next_search_after);
        let block = SampleBlock {
            start: at,
            samples: &buf[..len],
        };
        let (_, next) = rayon::join(
            || {
                slots.par_iter_mut().for_each(|s| {
                    s.output.clear();
                    s.channel.process(&block, &mut s.output);
                })
            },
            || src.read_block(&mut next_buf[..want]),
        );
        st.on_block(&slots, fs);
        st.check_channels(&mut slots, end, fs);
        total += len as u64;
        if end.0 % epoch_n == 0 {
            st.on_epoch(end, &slots);
        }
        if search_due {
            next_search = next_search_after;
            let unhealthy: Vec<Prn> = slots
                .iter()
                .map(|s| s.channel.prn())
                .filter(|&p| st.unhealthy(p))
                .collect();
            let search = periodic_search(
                src,
                end,
                &mut acq,
                &mut head,
                cfg,
                &slots,
                &unhealthy,
                &mut search_cursor,
            )?;
            for (a, of) in &search.images {
                st.note(a, SatStatus::Image { of_prn: of.0 });
            }
            for a in search.found {
                if !st.has_free_slot(&slots) {
                    if st.unhealthy(a.prn) {
                        st.note(&a, SatStatus::NoFreeChannel);
                        continue;
                    }
                    st.release_unhealthy(&mut slots);
                }
                st.start_channel(&mut slots, &ch_cfg, &a)?;
                report.acquired_later.push(a);
            }
        }
        current = next?;
        std::mem::swap(&mut buf, &mut next_buf);
    }
    for (k, slot) in slots.iter().enumerate() {
        if is_active(&slot.channel) && !slot.checked && slot.channel.bit_residue().is_none() {
            st.set_status(k, SatStatus::Unconfirmed);
        }
        st.retire(k, &slot.channel);
    }
    st.release_held(WeekSource::Reference);
    report.week_source = st.week;
    report.no_fix_reason = (st.fixes_raw == 0).then(|| st.no_fix_reason(&slots));
    report.signal_s = total as f64 / fs;
    report.epochs = st.epochs;
    report.fixes_raw = st.fixes_raw;
    report.fixes_smoothed = st.fixes_smoothed;
    report.ttff_s = st.ttff.map(|s| (s - start) as f64 / fs);
    report.iono = st.iono;
    report.utc = st.utc;
    let healths: BTreeMap<u8, Option<u8>> =
        st.sats.keys().map(|&p| (p, st.health(Prn(p)))).collect();
    report.channels = st
        .sats
        .iter()
        .map(|(&prn, s)| ChannelReport {
            prn,
            acq_doppler_hz: s.first.doppler_hz,
            acq_cn0_dbhz: s.first.cn0_dbhz,
            acquired_at_s: (s.first.at - start) as f64 / fs,
            acquisitions: s.acquisitions,
            tracked_s: s.tracked_s,
            cn0_dbhz_mean: (s.cn0_n > 0).then(|| s.cn0_sum / s.cn0_n as f64),
            bit_sync: s.bit_sync,
            subframes_decoded: s.subframes,
            parity_failures: s.parity_failures,
            ephemeris: s.ephemeris,
            health: s.health.or(healths[&prn]),
            status: s.status,
        })
        .collect();
    report.decoded = st.decoded;
    Ok(report)
}

/// A locked channel's signal at sample `at`, for the acquisition to cancel: the code offset
/// (samples from `at` to the next code start, [`AcqResult::code_offset_samples`] convention)
/// from the code NCO's phase and the commanded code rate, and the commanded carrier frequency
/// as the Doppler.
fn known_signal(ch: &TrackingChannel, at: SampleIndex) -> Option<KnownSignal> {
    if !matches!(ch.state(), ChannelState::Tracking | ChannelState::BitSynced) {
        return None;
    }
    nco_signal(ch, at)
}

/// The signal a channel's NCOs replicate, at sample `at` (see [`known_signal`]).
fn nco_signal(ch: &TrackingChannel, at: SampleIndex) -> Option<KnownSignal> {
    let corr = ch.correlator();
    let fs_hz = corr.fs_hz();
    let nco = ch.nco();
    if nco.code_rate_hz.is_nan() || nco.code_rate_hz <= 0.0 {
        return None;
    }
    let len = crate::signal::CA_CODE_LENGTH as f64;
    let phase_at =
        corr.code().phase_chips() + (at - corr.next_sample()) as f64 * nco.code_rate_hz / fs_hz;
    Some(KnownSignal {
        prn: ch.prn(),
        code_offset_samples: (len - phase_at).rem_euclid(len) * fs_hz / nco.code_rate_hz,
        doppler_hz: nco.carrier_freq_hz,
    })
}

/// Whether a channel still holds (or is re-acquiring) its satellite.
fn is_active(ch: &TrackingChannel) -> bool {
    ch.state() != ChannelState::Idle
}

/// What a periodic search gives: detections that get a channel (strongest first) and the
/// detections rejected as cross-correlation images (with the satellite they image).
struct PeriodicSearch {
    found: Vec<AcqResult>,
    images: Vec<(AcqResult, Prn)>,
}

/// The periodic search on the samples from `at`: up to `search_batch` PRNs
/// without an active channel, in turn from `cursor` (an index into `cfg.prns`, advanced past
/// the last PRN taken), when a slot is free or held by an unhealthy satellite (`unhealthy`);
/// cross-correlation images of the tracked signals or of stronger detections are rejected.
#[allow(clippy::too_many_arguments)]
fn periodic_search(
    src: &SampleSource,
    at: SampleIndex,
    acq: &mut Acquirer,
    head: &mut [Complex32],
    cfg: &ReceiverConfig,
    slots: &[Slot],
    unhealthy: &[Prn],
    cursor: &mut usize,
) -> Result<PeriodicSearch, ReceiverError> {
    let none = || PeriodicSearch {
        found: Vec::new(),
        images: Vec::new(),
    };
    let active: Vec<Prn> = slots
        .iter()
        .filter(|s| is_active(&s.channel))
        .map(|s| s.channel.prn())
        .collect();
    let releasable = active.iter().filter(|p| unhealthy.contains(p)).count();
    let free = cfg.max_channels.saturating_sub(active.len());
    if free + releasable == 0 {
        return Ok(none());
    }
    let n = cfg.prns.len();
    let taken: Vec<usize> = (0..n)
        .map(|i| (*cursor + i) % n)
        .filter(|&k| !active.contains(&cfg.prns[k]))
        .take(cfg.search_batch)
        .collect();
    if let Some(&last) = taken.last() {
        *cursor = (last + 1) % n;
    }
    let prns: Vec<Prn> = taken.iter().map(|&k| cfg.prns[k]).collect();
    if prns.is_empty() {
        return Ok(none());
    }
    if src.try_read_at(at, head)? < head.len() {
        return Ok(none());
    }
    // The tracked satellites' signals are cancelled from the verification dwell, so that their
    // cross-correlations cannot pass for the PRNs searched.
    let known: Vec<KnownSignal> = slots
        .iter()
        .filter_map(|s| known_signal(&s.channel, at))
        .collect();
    let tracked: Vec<SignalAt> = known
        .iter()
        .map(|k| SignalAt {
            prn: k.prn,
            code_offset_samples: k.code_offset_samples,
            doppler_hz: k.doppler_hz,
        })
        .collect();
    let reqs: Vec<SearchRequest> = prns
        .iter()
        .map(|&p| SearchRequest::cold(p, cfg.acquisition.doppler_max_hz))
        .collect();
    let detections: Vec<AcqResult> = acq
        .search_with_known(head, at, &reqs, &known)?
        .iter()
        .filter_map(|o| o.found())
        .copied()
        .collect();
    let (mut found, images) = reject_images(src.fs_hz(), head, detections, &tracked);
    found.sort_by(|a, b| b.metric.total_cmp(&a.metric).then(a.prn.cmp(&b.prn)));
    // A healthy detection may take an unhealthy satellite's channel; an unhealthy one only a
    // free channel (its health is unknown until it is decoded, so it counts as healthy).
    found.truncate(free + releasable);
    Ok(PeriodicSearch { found, images })
}

/// Split `detections` into the ones to track and the cross-correlation images (each with the
/// satellite it images) of a stronger detection or of a `tracked` signal (see
/// [`images`]). Detections are taken strongest first, so an image is never checked against
/// another image.
fn reject_images(
    fs_hz: f64,
    samples: &[Complex32],
    mut detections: Vec<AcqResult>,
    tracked: &[SignalAt],
) -> (Vec<AcqResult>, Vec<(AcqResult, Prn)>) {
    detections.sort_by(|a, b| b.cn0_dbhz.total_cmp(&a.cn0_dbhz));
    let at = |a: &AcqResult| SignalAt {
        prn: a.prn,
        code_offset_samples: a.code_offset_samples,
        doppler_hz: a.doppler_hz,
    };
    let mut emitters: Vec<SignalAt> = tracked.to_vec();
    let mut kept = Vec::new();
    let mut images = Vec::new();
    for d in detections {
        match explaining_emitter(fs_hz, samples, &at(&d), &emitters) {
            Some(e) => images.push((d, e.prn)),
            None => {
                emitters.push(at(&d));
                kept.push(d);
            }
        }
    }
    (kept, images)
}

/// SV health of `prn` in `store` (its latest ephemeris), if it has one.
fn store_health(store: &EphemerisStore, prn: Prn) -> Option<u8> {
    store
        .iter()
        .filter(|e| e.prn == prn)
        .max_by(|a, b| {
            GpsTime::new(a.week, a.toe_s)
                .seconds_since(GpsTime::new(b.week, b.toe_s))
                .total_cmp(&0.0)
        })
        .map(|e| e.health)
}

impl State<'_> {
    /// Start a channel for `a`: in the idle slot that last tracked the same satellite, else in
    /// a new slot while fewer than `max_channels` exist, else in the first idle slot (so a
    /// satellite has at most one slot).
    fn start_channel(
        &mut self,
        slots: &mut Vec<Slot>,
        ch_cfg: &ChannelConfig,
        a: &AcqResult,
    ) -> Result<(), ReceiverError> {
        let init = ChannelInit {
            prn: a.prn,
            at: a.at,
            code_phase_chips: a.code_phase_chips,
            doppler_hz: a.doppler_hz,
        };
        let slot = Slot {
            channel: TrackingChannel::new(ch_cfg, &init)?,
            output: ChannelOutput::default(),
            started: *a,
            checked: false,
            cn0_recent: (0.0, 0),
            phase_locked_once: false,
        };
        let idle = |s: &Slot| !is_active(&s.channel);
        let reuse = slots
            .iter()
            .position(|s| idle(s) && s.channel.prn() == a.prn)
            .or_else(|| {
                (slots.len() >= self.max_channels)
                    .then(|| slots.iter().position(idle))
                    .flatten()
            });
        match reuse {
            Some(k) => {
                self.retire(k, &slots[k].channel);
                slots[k] = slot;
                self.decoders[k] = FrameDecoder::new(a.prn, self.reference);
                self.prns[k] = a.prn;
                self.awaiting_anchor[k] = true;
                self.slip_pending[k] = true;
                if let Some(q) = self.quick.as_mut() {
                    q[k] = QuickAnchor::default();
                }
            }
            None => {
                slots.push(slot);
                self.decoders.push(FrameDecoder::new(a.prn, self.reference));
                self.prns.push(a.prn);
                self.awaiting_anchor.push(false);
                self.slip_pending.push(false);
                if let Some(q) = self.quick.as_mut() {
                    q.push(QuickAnchor::default());
                }
            }
        }
        let stats = self
            .sats
            .entry(a.prn.0)
            .or_insert_with(|| SatStats::new(*a, SatStatus::Tracked));
        if stats.acquisitions == 0 {
            // Found before without a channel (or rejected): this is its first channel.
            stats.first = *a;
        }
        stats.acquisitions += 1;
        stats.status = SatStatus::Tracked;
        Ok(())
    }

    /// Record a satellite found but given no channel (`status` says why); a satellite that
    /// had a channel keeps its record.
    fn note(&mut self, a: &AcqResult, status: SatStatus) {
        let s = self
            .sats
            .entry(a.prn.0)
            .or_insert_with(|| SatStats::new(*a, status));
        if s.acquisitions == 0 {
            s.status = status;
        }
    }

    /// SV health of `prn`: from a decoded subframe 1 on any slot, else the navigation store.
    fn health(&self, prn: Prn) -> Option<u8> {
        self.prns
            .iter()
            .zip(&self.decoders)
            .filter(|(p, _)| **p == prn)
            .find_map(|(_, d)| d.health())
            .or_else(|| store_health(&self.store, prn))
    }

    /// Whether `prn` is known to be unhealthy.
    fn unhealthy(&self, prn: Prn) -> bool {
        self.health(prn).is_some_and(|h| h != 0)
    }

    /// Whether a new channel can start without taking one from another satellite.
    fn has_free_slot(&self, slots: &[Slot]) -> bool {
        slots.len() < self.max_channels || slots.iter().any(|s| !is_active(&s.channel))
    }

    /// Stop the weakest channel of a known-unhealthy satellite, so a healthy one can start.
    fn release_unhealthy(&mut self, slots: &mut [Slot]) {
        let victim = (0..slots.len())
            .filter(|&k| is_active(&slots[k].channel) && self.unhealthy(self.prns[k]))
            .min_by(|&a, &b| {
                let c = |k: usize| slots[k].channel.cn0_dbhz().unwrap_or(f64::NEG_INFINITY);
                c(a).total_cmp(&c(b))
            });
        if let Some(k) = victim {
            slots[k].channel.stop();
            self.set_status(k, SatStatus::ReleasedForHealthy);
        }
    }

    fn set_status(&mut self, k: usize, status: SatStatus) {
        if let Some(s) = self.sats.get_mut(&self.prns[k].0) {
            s.status = status;
        }
    }

    /// The start check of every channel [`CHANNEL_CHECK_S`] after it started (see the
    /// constants): a channel without bit sync, or tracking far below its acquisition C/N0, is
    /// a false or cross-correlation detection and is dropped.
    fn check_channels(&mut self, slots: &mut [Slot], end: SampleIndex, fs_hz: f64) {
        for (k, slot) in slots.iter_mut().enumerate() {
            if slot.checked || !is_active(&slot.channel) {
                continue;
            }
            let age_s = (end - slot.started.at) as f64 / fs_hz;
            slot.phase_locked_once |= slot.output.epochs.iter().any(|e| e.phase_lock);
            if age_s >= CHANNEL_CHECK_S - 1.0 {
                for e in &slot.output.epochs {
                    if let Some(c) = e.cn0_dbhz {
                        slot.cn0_recent.0 += c;
                        slot.cn0_recent.1 += 1;
                    }
                }
            }
            let strong = slot.started.cn0_dbhz >= BIT_SYNC_STRONG_CN0_DBHZ;
            let bit_sync_due = if strong {
                CHANNEL_CHECK_S
            } else {
                WEAK_BIT_SYNC_DEADLINE_S
            };
            let mut drop = None;
            if age_s >= CHANNEL_CHECK_S {
                let (sum, n) = slot.cn0_recent;
                if n > 0 && sum / (n as f64) < slot.started.cn0_dbhz - DROP_BELOW_ACQ_DB {
                    drop = Some(SatStatus::WeakerThanAcquired);
                }
            }
            if drop.is_none() && age_s >= bit_sync_due && !slot.phase_locked_once {
                drop = Some(SatStatus::NoPhaseLock);
            }
            if drop.is_none() && age_s >= bit_sync_due {
                if slot.channel.bit_residue().is_some() {
                    slot.checked = true;
                } else if slot.channel.bit_sync_transitions() >= NO_BIT_SYNC_MIN_TRANSITIONS {
                    drop = Some(SatStatus::NoBitSync);
                }
            }
            if let Some(status) = drop {
                slot.checked = true;
                slot.channel.stop();
                self.set_status(k, status);
            }
        }
    }

    /// The GPS week became known (`source`): label every held epoch and the receive time
    /// with it, and send the held epochs out.
    fn week_known(&mut self, t: GpsTime, source: WeekSource) {
        if self.week.is_some() {
            return;
        }
        self.obs.set_gps_time(t);
        for e in self.held.iter_mut() {
            e.t_rx = crate::observables::tracking::nearest_week(e.t_rx.tow_s(), t);
        }
        self.release_held(source);
    }

    /// Send the held epochs out and stop holding (`source`: the week they carry).
    fn release_held(&mut self, source: WeekSource) {
        if self.week.is_none() && (!self.held.is_empty() || source != WeekSource::Reference) {
            self.week = Some(source);
        }
        for e in std::mem::take(&mut self.held) {
            self.sink.observation(&e);
            if let Some((_, hatch)) = self.smooth.as_mut() {
                hatch.smooth(&e);
            }
        }
    }

    /// Why the run gave no fix (for the summary).
    fn no_fix_reason(&self, slots: &[Slot]) -> String {
        if self.sats.values().all(|s| s.acquisitions == 0) {
            return "no satellite acquired".into();
        }
        if self.epochs == 0 {
            let synced = slots
                .iter()
                .filter(|s| s.channel.bit_residue().is_some())
                .count();
            return format!(
                "no time of week decoded (no subframe passed parity; {synced} channels reached bit sync)"
            );
        }
        if self.week.is_none() || self.week == Some(WeekSource::Reference) {
            return "GPS week unknown: no subframe 1 decoded".into();
        }
        let mut healthy: Vec<Prn> = self
            .store
            .iter()
            .filter(|e| e.health == 0)
            .map(|e| e.prn)
            .collect();
        healthy.dedup();
        if healthy.len() < 4 {
            let mut unhealthy: Vec<String> = self
                .store
                .iter()
                .filter(|e| e.health != 0)
                .map(|e| e.prn.to_string())
                .collect();
            unhealthy.dedup();
            let mut r = format!(
                "ephemerides of {} healthy satellites (4 needed)",
                healthy.len()
            );
            if !unhealthy.is_empty() {
                r += &format!("; unhealthy: {}", unhealthy.join(", "));
            }
            return r;
        }
        match self.last_no_fix {
            Some(NoFix::TooFewSatellites { usable }) => format!(
                "{usable} healthy satellites with an ephemeris above the mask at the last epoch (4 needed)"
            ),
            Some(e) => format!("last epoch: {e}"),
            None => "no solution attempted".into(),
        }
    }

    /// Fold slot `k`'s decoder and channel into its satellite's statistics (before the slot
    /// is reused, and at the end).
    fn retire(&mut self, k: usize, ch: &TrackingChannel) {
        let health = self.health(self.prns[k]);
        if let Some(s) = self.sats.get_mut(&self.prns[k].0) {
            let d = &self.decoders[k];
            s.subframes += d.subframes_decoded();
            s.parity_failures += d.parity_failures();
            s.ephemeris |= d.ephemeris().is_some();
            s.bit_sync |= ch.bit_residue().is_some();
            s.health = health.or(s.health);
            if s.status == SatStatus::Tracked && s.health.is_some_and(|h| h != 0) {
                s.status = SatStatus::Unhealthy;
            }
        }
    }

    fn on_block(&mut self, slots: &[Slot], fs_hz: f64) {
        for (k, slot) in slots.iter().enumerate() {
            let out = &slot.output;
            let prn = self.prns[k];
            for b in &out.bits {
                // One bit at a time: a replay at bit sync can hand over seconds of bits, and
                // an anchor must find its bit in the observables' history.
                self.obs.on_bits(k, std::slice::from_ref(b));
                let events: Vec<NavEvent> = self.decoders[k].push(b.bit, b.sample).collect();
                for mut ev in events {
                    if let NavEvent::TowAnchor {
                        week: week @ None,
                        start_tow_s,
                        ..
                    } = &mut ev
                    {
                        // The week of an assisting ephemeris of this satellite.
                        *week = self.store_week(prn, *start_tow_s);
                    }
                    self.obs.on_nav_event(k, &ev);
                    if let NavEvent::TowAnchor {
                        week, start_tow_s, ..
                    } = ev
                    {
                        self.awaiting_anchor[k] = false;
                        if let (Some(w), None) = (week, self.decoders[k].subframe1_time()) {
                            self.week_known(GpsTime::new(w, start_tow_s), WeekSource::Assisted);
                        }
                    }
                    self.on_nav_event(&ev);
                    self.sink.nav_event(prn, &ev);
                }
                if self.week.is_none() {
                    if let Some(t) = self.decoders[k].subframe1_time() {
                        self.week_known(t, WeekSource::Decoded);
                    }
                }
                self.quick_anchor(k, b.bit, b.sample, fs_hz);
            }
            if let Some(s) = self.sats.get_mut(&prn.0) {
                for e in &out.epochs {
                    if e.phase_lock {
                        s.tracked_s += e.samples as f64 / fs_hz;
                    }
                    if let Some(c) = e.cn0_dbhz {
                        s.cn0_sum += c;
                        s.cn0_n += 1;
                    }
                }
            }
            let frame_sync = self.decoders[k].is_synchronised();
            self.sink.tracking(k, prn, out, frame_sync);
        }
    }

    /// The assisted quick anchor of slot `k` (see the module doc): a candidate confirmed by
    /// another channel's candidate for the same subframe anchors both.
    fn quick_anchor(&mut self, k: usize, bit: bool, sample: SampleIndex, fs_hz: f64) {
        let Some(quick) = self.quick.as_mut() else {
            return;
        };
        if quick[k].done || self.decoders[k].is_synchronised() {
            quick[k].done = true;
            return;
        }
        let Some(c) = quick[k].push(bit, sample) else {
            return;
        };
        quick[k].candidate = Some(c);
        let spread = (QUICK_ANCHOR_MAX_SPREAD_S * fs_hz) as u64;
        let mut confirmed: Vec<usize> = (0..quick.len())
            .filter(|&j| j != k)
            .filter(|&j| {
                quick[j].candidate.is_some_and(|o| {
                    o.start_tow_s == c.start_tow_s && o.sample.0.abs_diff(c.sample.0) <= spread
                })
            })
            .collect();
        if confirmed.is_empty() {
            return;
        }
        confirmed.push(k);
        for j in confirmed {
            if self.quick.as_ref().is_some_and(|q| q[j].done) {
                continue;
            }
            let Some(c) = self.quick.as_mut().and_then(|q| {
                q[j].done = true;
                q[j].candidate
            }) else {
                continue;
            };
            let week = self.store_week(self.prns[j], c.start_tow_s);
            let ev = NavEvent::TowAnchor {
                tow_s: c.tow_s,
                start_tow_s: c.start_tow_s,
                sample: c.sample,
                subframe_id: c.subframe_id,
                week,
                polarity: c.polarity,
            };
            self.obs.on_nav_event(j, &ev);
            self.awaiting_anchor[j] = false;
            if let Some(w) = week {
                self.week_known(GpsTime::new(w, c.start_tow_s), WeekSource::Assisted);
            }
        }
    }

    /// The week of time of week `start_tow_s` from an ephemeris of `prn` in the navigation
    /// store (assisting file or decoded), if one lies within a day of it.
    fn store_week(&self, prn: Prn, start_tow_s: f64) -> Option<i32> {
        self.store.iter().find(|e| e.prn == prn).and_then(|e| {
            let weeks = ((start_tow_s - e.toe_s) / SECONDS_PER_WEEK).round() as i32;
            let week = e.week - weeks;
            let dt = GpsTime::new(week, start_tow_s).seconds_since(GpsTime::new(e.week, e.toe_s));
            (dt.abs() < 86_400.0).then_some(week)
        })
    }

    fn on_nav_event(&mut self, ev: &NavEvent) {
        match ev {
            NavEvent::Ephemeris(e) => {
                self.store.insert(*e);
                self.decoded.insert(*e);
            }
            NavEvent::Iono(p) => {
                self.iono = Some(*p);
                if let Some(s) = self.raw.as_mut() {
                    s.set_iono(self.iono);
                }
                if let Some((s, _)) = self.smooth.as_mut() {
                    s.set_iono(self.iono);
                }
            }
            NavEvent::Utc(u) => self.utc = Some(*u),
            _ => {}
        }
    }

    fn on_epoch(&mut self, sample: SampleIndex, slots: &[Slot]) {
        let snaps: Vec<ChannelSnapshot> = slots
            .iter()
            .enumerate()
            .map(|(k, s)| {
                let mut snap = ChannelSnapshot::of(&s.channel);
                if self.awaiting_anchor[k] {
                    snap.code_locked = false;
                    snap.phase_locked = false;
                }
                snap
            })
            .collect();
        let Some(mut epoch) = self.obs.epoch(sample, &snaps) else {
            return;
        };
        for sat in epoch.sats.iter_mut() {
            if let Some(k) = self.prns.iter().position(|p| *p == sat.prn) {
                if self.slip_pending[k] && !self.awaiting_anchor[k] {
                    sat.lli |= LLI_SLIP;
                    self.slip_pending[k] = false;
                }
            }
        }
        self.epochs += 1;
        if self.week.is_none() {
            // The week is unknown (no subframe 1, no assisting ephemeris): hold the epoch
            // until it is, so that no time tag carries a week the signal contradicts. No
            // ephemeris can be complete before its subframe 1, so nothing could be solved.
            self.held.push(epoch);
            if self.held.len() >= MAX_HELD_EPOCHS {
                self.release_held(WeekSource::Reference);
            }
            return;
        }
        self.sink.observation(&epoch);
        if let Some(solver) = self.raw.as_mut() {
            match solver.solve(&epoch, &self.store) {
                Ok(sol) => {
                    self.fixes_raw += 1;
                    self.ttff.get_or_insert(sample);
                    self.sink.solution(SolutionKind::Raw, &sol, &epoch);
                    // Receiver-clock model: the tag steps in whole ms toward GPS time.
                    self.obs
                        .steer_clock(sol.clock_bias_m / crate::units::SPEED_OF_LIGHT_M_S);
                }
                Err(e) => self.last_no_fix = Some(e),
            }
        }
        if let Some((solver, hatch)) = self.smooth.as_mut() {
            let smoothed = hatch.smooth(&epoch);
            if let Ok(sol) = solver.solve(&smoothed, &self.store) {
                self.fixes_smoothed += 1;
                self.sink.solution(SolutionKind::Smoothed, &sol, &smoothed);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
