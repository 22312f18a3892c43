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
//! found (parallel over channels, [`Runner`]) -> an LNAV [`FrameDecoder`] per channel ->
//! [`ObservablesBuilder`] at every `obs_interval_ms` (all channels at the same sample) ->
//! [`PvtSolver`] (raw, and on Hatch-smoothed pseudoranges when smoothing is on); each raw
//! solution's clock bias steers the observables' time tag in whole milliseconds
//! ([`ObservablesBuilder::steer_clock`]). With an
//! assisting navigation file the first fix comes as soon as the time of week is known;
//! otherwise once four satellites have decoded subframes 1-3.

use crate::acquisition::{AcqConfig, AcqError, AcqOutcome, AcqResult, Acquirer};
use crate::io::rinex::nav::NavFile;
use crate::io::{IoError, SampleSource};
use crate::navdata::lnav::{FrameDecoder, NavEvent};
use crate::navdata::{EphemerisStore, IonoParams, UtcParams};
use crate::observables::tracking::{ChannelSnapshot, ObservablesBuilder};
use crate::observables::ObservationEpoch;
use crate::pvt::{ConfigError, HatchConfig, HatchFilter, PvtConfig, PvtSolution, PvtSolver};
use crate::signal::Prn;
use crate::time::GpsTime;
use crate::tracking::{ChannelConfig, ChannelError, ChannelInit, ChannelOutput, Runner};
use crate::units::SampleIndex;
use num_complex::Complex32;
use serde::Serialize;
use std::cell::RefCell;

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
    /// Most satellites tracked at once (the strongest acquisitions win). Default 12.
    pub max_channels: usize,
    /// Observation epoch interval, ms (all channels at the same sample). Default 100.
    pub obs_interval_ms: u32,
    /// Block of samples handed to the channels at a time, ms. Default 20.
    pub block_ms: u32,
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
            max_channels: 12,
            obs_interval_ms: 100,
            block_ms: 20,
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
        if !(1..=1000).contains(&self.block_ms) {
            return bad("block_ms", "1 to 1000 ms", self.block_ms.to_string());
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

/// One channel's summary.
#[derive(Debug, Clone, Serialize)]
pub struct ChannelReport {
    pub prn: u8,
    /// Acquisition Doppler, Hz, and its C/N0 estimate, dB-Hz.
    pub acq_doppler_hz: f64,
    pub acq_cn0_dbhz: f64,
    /// Time with phase lock, s.
    pub tracked_s: f64,
    /// Mean reported C/N0 over the run, dB-Hz.
    pub cn0_dbhz_mean: Option<f64>,
    pub bit_sync: bool,
    pub subframes_decoded: u64,
    pub parity_failures: u64,
    /// Subframes 1-3 decoded into an ephemeris.
    pub ephemeris: bool,
}

/// What a run produced besides the streamed events.
#[derive(Debug, Clone)]
pub struct RunReport {
    pub fs_hz: f64,
    /// Signal processed, s.
    pub signal_s: f64,
    /// Satellites found by the cold search (sorted by PRN).
    pub acquired: Vec<AcqResult>,
    /// Satellites searched but not found, with their best metric.
    pub not_found: Vec<(Prn, f64)>,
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
    prns: Vec<Prn>,
    tracked_s: Vec<f64>,
    cn0_sum: Vec<(f64, usize)>,
    epochs: usize,
    fixes_raw: usize,
    fixes_smoothed: usize,
    ttff: Option<SampleIndex>,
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
    head.truncate(n);
    let outcomes = if head.len() < acq.samples_needed() {
        Vec::new()
    } else {
        acq.cold(&head, start, &cfg.prns)?
    };
    drop(head);
    let mut acquired: Vec<AcqResult> = outcomes.iter().filter_map(|o| o.found()).cloned().collect();
    let not_found: Vec<(Prn, f64)> = outcomes
        .iter()
        .filter_map(|o| match o {
            AcqOutcome::NotFound { prn, metric } => Some((*prn, *metric)),
            AcqOutcome::Found(_) => None,
        })
        .collect();
    if acquired.len() > cfg.max_channels {
        acquired.sort_by(|a, b| b.metric.total_cmp(&a.metric));
        acquired.truncate(cfg.max_channels);
        acquired.sort_by_key(|a| a.prn);
    }
    let inits: Vec<ChannelInit> = acquired
        .iter()
        .map(|r| ChannelInit {
            prn: r.prn,
            at: r.at,
            code_phase_chips: r.code_phase_chips,
            doppler_hz: r.doppler_hz,
        })
        .collect();
    let mut report = RunReport {
        fs_hz: fs,
        signal_s: 0.0,
        acquired: acquired.clone(),
        not_found,
        channels: Vec::new(),
        epochs: 0,
        fixes_raw: 0,
        fixes_smoothed: 0,
        ttff_s: None,
        decoded: EphemerisStore::new(),
        iono: assist.and_then(|a| a.iono),
        utc: assist.and_then(|a| a.utc),
    };
    if inits.is_empty() {
        return Ok(report);
    }
    let mut runner = Runner::new(&ChannelConfig::new(fs), &inits)?;
    let reference = GpsTime::new(cfg.reference_week, 0.0);
    let iono = report.iono;
    let make_solver = |p: &PvtConfig| PvtSolver::new(p.clone(), iono);
    let raw = cfg.pvt.as_ref().map(make_solver).transpose()?;
    let smooth = match (&cfg.pvt, &cfg.smoothing) {
        (Some(p), Some(h)) => Some((make_solver(p)?, HatchFilter::new(*h))),
        _ => None,
    };
    let state = RefCell::new(State {
        decoders: inits
            .iter()
            .map(|i| FrameDecoder::new(i.prn, reference))
            .collect(),
        obs: ObservablesBuilder::new(inits.len(), fs, cfg.reference_week),
        store: assist.map(NavFile::store).unwrap_or_default(),
        decoded: EphemerisStore::new(),
        iono,
        utc: report.utc,
        raw,
        smooth,
        prns: inits.iter().map(|i| i.prn).collect(),
        tracked_s: vec![0.0; inits.len()],
        cn0_sum: vec![(0.0, 0); inits.len()],
        epochs: 0,
        fixes_raw: 0,
        fixes_smoothed: 0,
        ttff: None,
        sink,
    });
    let epoch_samples = (fs * cfg.obs_interval_ms as f64 * 1e-3).round() as u64;
    let total = runner.run_source_epochs(
        src,
        cfg.block_ms,
        Some(epoch_samples),
        |_, outs| state.borrow_mut().on_block(outs, fs),
        |sample, chans| {
            let snaps: Vec<ChannelSnapshot> = chans.iter().map(ChannelSnapshot::of).collect();
            state.borrow_mut().on_epoch(sample, &snaps);
        },
    )?;
    let st = state.into_inner();
    report.signal_s = total as f64 / fs;
    report.epochs = st.epochs;
    report.fixes_raw = st.fixes_raw;
    report.fixes_smoothed = st.fixes_smoothed;
    report.ttff_s = st.ttff.map(|s| (s - start) as f64 / fs);
    report.iono = st.iono;
    report.utc = st.utc;
    report.channels = acquired
        .iter()
        .enumerate()
        .map(|(k, a)| ChannelReport {
            prn: a.prn.0,
            acq_doppler_hz: a.doppler_hz,
            acq_cn0_dbhz: a.cn0_dbhz,
            tracked_s: st.tracked_s[k],
            cn0_dbhz_mean: (st.cn0_sum[k].1 > 0).then(|| st.cn0_sum[k].0 / st.cn0_sum[k].1 as f64),
            bit_sync: runner.channels()[k].bit_residue().is_some(),
            subframes_decoded: st.decoders[k].subframes_decoded() as u64,
            parity_failures: st.decoders[k].parity_failures() as u64,
            ephemeris: st.decoders[k].ephemeris().is_some(),
        })
        .collect();
    report.decoded = st.decoded;
    Ok(report)
}

impl State<'_> {
    fn on_block(&mut self, outs: &[ChannelOutput], fs_hz: f64) {
        for (k, out) in outs.iter().enumerate() {
            self.obs.on_bits(k, &out.bits);
            let prn = self.prns[k];
            for b in &out.bits {
                let events: Vec<NavEvent> = self.decoders[k].push(b.bit, b.sample).collect();
                for ev in events {
                    self.obs.on_nav_event(k, &ev);
                    self.on_nav_event(&ev);
                    self.sink.nav_event(prn, &ev);
                }
            }
            for e in &out.epochs {
                if e.phase_lock {
                    self.tracked_s[k] += e.samples as f64 / fs_hz;
                }
                if let Some(c) = e.cn0_dbhz {
                    self.cn0_sum[k].0 += c;
                    self.cn0_sum[k].1 += 1;
                }
            }
            let frame_sync = self.decoders[k].is_synchronised();
            self.sink.tracking(k, prn, out, frame_sync);
        }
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

    fn on_epoch(&mut self, sample: SampleIndex, snaps: &[ChannelSnapshot]) {
        let Some(epoch) = self.obs.epoch(sample, snaps) else {
            return;
        };
        self.epochs += 1;
        self.sink.observation(&epoch);
        if let Some(solver) = self.raw.as_mut() {
            if let Ok(sol) = solver.solve(&epoch, &self.store) {
                self.fixes_raw += 1;
                self.ttff.get_or_insert(sample);
                self.sink.solution(SolutionKind::Raw, &sol, &epoch);
                // Receiver-clock model: the tag steps in whole ms toward GPS time.
                self.obs
                    .steer_clock(sol.clock_bias_m / crate::units::SPEED_OF_LIGHT_M_S);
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
