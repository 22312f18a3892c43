//! What a run reports besides its streamed events: per-satellite summaries with what happened
//! to each satellite, the week source, time to first fix and the decoded navigation data.
//!
//! Inputs: the receiver's per-satellite statistics. Outputs: [`RunReport`], [`ChannelReport`],
//! [`SatStatus`], [`WeekSource`]. Units: s from the first sample, Hz, dB-Hz.
//! References: DESIGN.md (run summary).

use super::vector::InnovationStats;
use super::{Mode, CHANNEL_CHECK_S, DROP_BELOW_ACQ_DB, NO_BIT_SYNC_MIN_TRANSITIONS};
use crate::acquisition::AcqResult;
use crate::navdata::{EphemerisStore, IonoParams, UtcParams};
use crate::signal::Prn;
use crate::units::SampleIndex;
use serde::Serialize;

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
    /// Losses of the signal-present test (to the scalar re-acquisition or to coasting).
    pub lock_losses: u32,
    /// Acquisitions after the first: the channel's own narrow re-acquisitions plus the periodic
    /// searches that restarted it.
    pub searches: u32,
    /// Time the vector filter carried the satellite without its signal, s.
    pub coasted_s: f64,
    /// The vector filter's innovation statistics of this satellite (vector mode).
    pub innovations: Option<InnovationStats>,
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
    /// Tracking architecture of the run.
    pub mode: Mode,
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
    /// Raw fixes that are not valid (RAIM failed or unavailable, or HPL above the alert
    /// limit: [`crate::pvt::integrity`]); included in `fixes_raw`.
    pub fixes_invalid: usize,
    /// Measurements the raw solver's screen excluded (C/N0 floor, prediction check).
    pub screened: crate::pvt::ScreenCounts,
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
    /// What the GNSS/INS coupling did (loose and tight modes).
    pub ins: Option<super::ins::InsReport>,
    /// What the weak-signal search schedule did (its CPU as `search_cpu_s`).
    pub weak_search: super::WeakSearchReport,
}

/// Per-satellite run statistics.
#[derive(Debug, Clone)]
pub(super) struct SatStats {
    pub(super) first: AcqResult,
    pub(super) acquisitions: u32,
    pub(super) tracked_s: f64,
    pub(super) cn0_sum: f64,
    pub(super) cn0_n: usize,
    pub(super) subframes: u64,
    pub(super) parity_failures: u64,
    pub(super) ephemeris: bool,
    pub(super) bit_sync: bool,
    pub(super) health: Option<u8>,
    pub(super) status: SatStatus,
    pub(super) lock_losses: u32,
    pub(super) reacquisitions: u32,
    pub(super) coasted_ms: u64,
}

impl SatStats {
    pub(super) fn new(first: AcqResult, status: SatStatus) -> SatStats {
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
            lock_losses: 0,
            reacquisitions: 0,
            coasted_ms: 0,
        }
    }

    /// The summary of satellite `prn` (`health`: its health known at the end of the run;
    /// times from `start`).
    pub(super) fn report(
        &self,
        prn: u8,
        health: Option<u8>,
        start: SampleIndex,
        fs_hz: f64,
    ) -> ChannelReport {
        ChannelReport {
            prn,
            acq_doppler_hz: self.first.doppler_hz,
            acq_cn0_dbhz: self.first.cn0_dbhz,
            acquired_at_s: (self.first.at - start) as f64 / fs_hz,
            acquisitions: self.acquisitions,
            tracked_s: self.tracked_s,
            cn0_dbhz_mean: (self.cn0_n > 0).then(|| self.cn0_sum / self.cn0_n as f64),
            bit_sync: self.bit_sync,
            subframes_decoded: self.subframes,
            parity_failures: self.parity_failures,
            ephemeris: self.ephemeris,
            health: self.health.or(health),
            status: self.status,
            lock_losses: self.lock_losses,
            searches: self.acquisitions.saturating_sub(1) + self.reacquisitions,
            coasted_s: self.coasted_ms as f64 * 1e-3,
            innovations: None,
        }
    }
}

/// CPU time of this process so far, s (Linux `/proc/self/stat`; None elsewhere).
pub fn process_cpu_s() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    let rest = stat.rsplit_once(')')?.1;
    let f: Vec<&str> = rest.split_whitespace().collect();
    let utime: f64 = f.get(11)?.parse().ok()?;
    let stime: f64 = f.get(12)?.parse().ok()?;
    // USER_HZ is 100 on every Linux ABI in use.
    Some((utime + stime) / 100.0)
}
