//! The weak-signal search schedule: satellites the quick dwell (1 ms x 10) did not find are
//! searched again with long coherent integration (10 ms, alternate blocks for the data-bit
//! edges, 10 blocks non-coherent by default), within a CPU budget per second of signal, and
//! their detections handed to tracking's weak pull-in (5 ms, narrow PLL).
//!
//! What is searched (every `interval_ms`, while a channel is free):
//! - after a raw fix, with an orbit source (the assisting `--nav` file or decoded
//!   ephemerides): the healthy satellites above the elevation mask without a channel, each in
//!   a narrow Doppler window (`assisted_half_width_hz`) around its Doppler predicted from the
//!   fix (position, velocity, clock drift; [`crate::pvt::model::predict_range_rate`], the same
//!   model the solver and the vector loop use);
//! - the other PRNs without a channel (no fix, or no orbit for them), in turn: one full pass
//!   when fewer than `cold_until_tracked` channels are active (default four: with four a fix
//!   comes and the assisted searches take over, and a cold pass over 25 PRNs costs some 14 s
//!   of CPU, six times the whole receiver on a 40 s file), further passes only while fewer
//!   than four are active; over the cold
//!   Doppler range narrowed by the tracked satellites' common clock offset
//!   ([`clock_window`]).
//!
//! The budget is a token bucket on a deterministic cost model ([`search_cost_s`], calibrated
//! on one core), so that a run does not depend on the machine's load; the CPU time the searches
//! actually took is measured and reported (`search_cpu_s`).
//!
//! A weak detection starts a channel with the search's refined Doppler; tracking switches to
//! its weak-signal settings from its first C/N0 window and restarts the pull-in from that
//! Doppler. A detection whose channel stops (the start check: no phase lock, no bit sync, far
//! weaker than acquired) before it reaches bit sync is counted as released.
//!
//! Inputs: the source (positioned reads after a block), the slots, the last raw fix, the
//! navigation store. Outputs: detections to start channels for, [`WeakSearchReport`].
//! Units: Hz, samples, s of signal, s of CPU.
//! References: Kaplan & Hegarty, 3rd ed., section 8.3 (acquisition, dwell time and the
//! coherent/non-coherent trade); Psiaki, "Block acquisition of weak GPS signals in a software
//! receiver", ION GPS 2001 (alternate blocks for data-bit transitions); van Diggelen,
//! "A-GPS" (2009), ch. 3 (Doppler windows from predicted satellite states).

use super::report::process_cpu_s;
use super::search::{known_signal, known_signals, reject_images};
use super::slot::Slot;
use super::ReceiverError;
use crate::acquisition::{AcqConfig, AcqResult, Acquirer, BitTransitionMode, SearchRequest};
use crate::io::SampleSource;
use crate::navdata::{EphemerisStore, OrbitSource};
use crate::pvt::{model, PvtSolution};
use crate::signal::Prn;
use crate::units::SampleIndex;
use num_complex::Complex32;
use serde::Serialize;

/// Largest Doppler of a GPS satellite seen from a static or slow receiver on the ground, Hz
/// (range rate up to about 800 m/s; Kaplan & Hegarty 3rd ed. section 8.3.1 gives +-4.2 kHz
/// plus margin for the receiver's motion).
pub const MAX_GEOMETRIC_DOPPLER_HZ: f64 = 4600.0;
/// CPU seconds per `N log2 N` point of one coherent block of the first dwell, for one Doppler
/// grid point (the inverse FFT and the accumulation dominate): measured with `acquire
/// --coherent-ms 10 --noncoherent 10 --alternate-blocks` on 32 PRNs at 2 MHz (10 s of CPU).
pub const CPU_S_PER_FFT_POINT: f64 = 2.7e-10;
/// Fewest channels for a fix (position and clock bias).
const MIN_FIX_CHANNELS: usize = 4;
/// Transmit time of a GPS signal, roughly, s (for the predicted satellite state).
const NOMINAL_TRAVEL_S: f64 = 0.075;

/// The schedule's settings.
#[derive(Debug, Clone, PartialEq)]
pub struct WeakSearchConfig {
    /// The long search (default: 10 ms coherent, 10 blocks, alternate blocks, Pfa 1e-3 per
    /// PRN search, 20 verification blocks; its Doppler range is the receiver's).
    pub acquisition: AcqConfig,
    /// Interval between two weak searches, ms of signal, >= 100. Default 1000.
    pub interval_ms: u32,
    /// CPU budget, s of CPU (one core, [`search_cost_s`]) per s of signal, in (0, 16].
    /// Default 1.0.
    pub budget_cpu_s_per_s: f64,
    /// The cold weak search makes one pass over the PRNs without a channel while fewer
    /// channels than this are active; more passes only while fewer than four are active.
    /// Default 4.
    pub cold_until_tracked: usize,
    /// Half-width of the Doppler window around a predicted Doppler (after a fix), Hz, in
    /// [0, 5000]. Default 300.
    pub assisted_half_width_hz: f64,
    /// Elevation mask of the satellites searched after a fix, degrees. Default 5.
    pub elevation_mask_deg: f64,
}

impl Default for WeakSearchConfig {
    fn default() -> Self {
        WeakSearchConfig {
            acquisition: AcqConfig {
                coherent_ms: 10,
                noncoherent: 10,
                bit_mode: BitTransitionMode::AlternateBlocks,
                ..AcqConfig::default()
            },
            interval_ms: 1000,
            budget_cpu_s_per_s: 1.0,
            cold_until_tracked: MIN_FIX_CHANNELS,
            assisted_half_width_hz: 300.0,
            elevation_mask_deg: 5.0,
        }
    }
}

impl WeakSearchConfig {
    /// Check every field against its documented range.
    pub fn validate(&self) -> Result<(), ReceiverError> {
        let bad = |field: &'static str, expected: &'static str, found: String| {
            Err(ReceiverError::Config {
                field,
                expected,
                found,
            })
        };
        if self.interval_ms < 100 {
            return bad(
                "weak.interval_ms",
                "at least 100 ms",
                self.interval_ms.to_string(),
            );
        }
        if !(self.budget_cpu_s_per_s > 0.0 && self.budget_cpu_s_per_s <= 16.0) {
            return bad(
                "weak.budget_cpu_s_per_s",
                "a budget in (0, 16] s of CPU per s of signal",
                self.budget_cpu_s_per_s.to_string(),
            );
        }
        if !(0.0..=5000.0).contains(&self.assisted_half_width_hz) {
            return bad(
                "weak.assisted_half_width_hz",
                "0 to 5000 Hz",
                self.assisted_half_width_hz.to_string(),
            );
        }
        if !(-90.0..=90.0).contains(&self.elevation_mask_deg) {
            return bad(
                "weak.elevation_mask_deg",
                "-90 to 90 degrees",
                self.elevation_mask_deg.to_string(),
            );
        }
        self.acquisition.validate()?;
        Ok(())
    }
}

/// What the schedule did (in the run summary).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct WeakSearchReport {
    /// Weak searches run.
    pub searches: u32,
    /// PRN searches in them (cold and assisted).
    pub prns_searched: u32,
    /// Of those, in a window around a predicted Doppler (after a fix).
    pub prns_assisted: u32,
    /// CPU the searches took, s (measured, all threads).
    pub search_cpu_s: f64,
    /// CPU the cost model charged to the budget, s.
    pub budget_charged_s: f64,
    /// Detections that got a channel.
    pub detections: u32,
    /// Of those, channels that reached bit sync.
    pub locked: u32,
    /// Of those, channels stopped before bit sync (released).
    pub released: u32,
    /// Detections rejected as cross-correlation images of tracked or stronger signals.
    pub images: u32,
}

/// The Doppler range of a new satellite given the tracked satellites' Dopplers: every Doppler
/// is a geometric part within +-[`MAX_GEOMETRIC_DOPPLER_HZ`] plus the common clock offset, so
/// the offset lies in `[max - G, min + G]` and a new satellite within `G` of that, clipped to
/// the cold range `+-doppler_max_hz`. Returns (centre, half-width), Hz.
pub fn clock_window(tracked_doppler_hz: &[f64], doppler_max_hz: f64) -> (f64, f64) {
    let g = MAX_GEOMETRIC_DOPPLER_HZ;
    if tracked_doppler_hz.is_empty() {
        return (0.0, doppler_max_hz);
    }
    let max = tracked_doppler_hz.iter().copied().fold(f64::MIN, f64::max);
    let min = tracked_doppler_hz.iter().copied().fold(f64::MAX, f64::min);
    let lo = (max - 2.0 * g).max(-doppler_max_hz);
    let hi = (min + 2.0 * g).min(doppler_max_hz);
    if hi <= lo {
        return (0.0, doppler_max_hz);
    }
    (0.5 * (lo + hi), 0.5 * (hi - lo))
}

/// Modelled CPU cost of one PRN search with a Doppler half-width `half_width_hz`, s of one
/// core: grid points x first-dwell blocks x `N log2 N` x [`CPU_S_PER_FFT_POINT`].
pub fn search_cost_s(acq: &Acquirer, half_width_hz: f64) -> f64 {
    let cfg = acq.config();
    let points = (2.0 * half_width_hz / acq.doppler_step_hz()).floor() + 1.0;
    let sets = match cfg.bit_mode {
        BitTransitionMode::Contiguous => 1.0,
        BitTransitionMode::AlternateBlocks => 2.0,
    };
    let n = acq.block_len() as f64;
    points * sets * cfg.noncoherent as f64 * n * n.log2() * CPU_S_PER_FFT_POINT
}

/// The schedule's state over a run.
pub(super) struct WeakSchedule {
    cfg: WeakSearchConfig,
    acq: Acquirer,
    head: Vec<Complex32>,
    interval_n: u64,
    next_at: u64,
    /// Budget left, s of modelled CPU (may go below zero by one search).
    credit_s: f64,
    credit_max_s: f64,
    last_end: u64,
    cursor: usize,
    assisted_cursor: usize,
    /// A cold pass over the PRNs is under way; full passes done.
    in_pass: bool,
    passes_done: u32,
    /// Weak detections whose channel has not yet reached bit sync or stopped.
    pending: Vec<(Prn, SampleIndex)>,
    pub(super) report: WeakSearchReport,
}

/// What the receiver knows when a weak search is due.
pub(super) struct Context<'a> {
    pub(super) prns: &'a [Prn],
    pub(super) max_channels: usize,
    pub(super) doppler_max_hz: f64,
    pub(super) store: &'a EphemerisStore,
    pub(super) last_fix: Option<&'a PvtSolution>,
    /// Whether `prn` is known to be unhealthy.
    pub(super) unhealthy: &'a dyn Fn(Prn) -> bool,
}

impl WeakSchedule {
    /// The schedule for samples at `fs_hz`, first search `interval_ms` after `start`.
    pub(super) fn new(
        cfg: &WeakSearchConfig,
        fs_hz: f64,
        doppler_max_hz: f64,
        start: SampleIndex,
    ) -> Result<WeakSchedule, ReceiverError> {
        cfg.validate()?;
        let acq_cfg = AcqConfig {
            doppler_max_hz,
            ..cfg.acquisition.clone()
        };
        let acq = Acquirer::new(fs_hz, &acq_cfg)?;
        let head = vec![Complex32::new(0.0, 0.0); acq.samples_needed()];
        let interval_n = ((fs_hz * cfg.interval_ms as f64 * 1e-3).round() as u64).max(1);
        Ok(WeakSchedule {
            cfg: cfg.clone(),
            acq,
            head,
            interval_n,
            next_at: start.0 + interval_n,
            credit_s: 0.0,
            credit_max_s: cfg.budget_cpu_s_per_s * 5.0,
            last_end: start.0,
            cursor: 0,
            assisted_cursor: 0,
            in_pass: false,
            passes_done: 0,
            pending: Vec::new(),
            report: WeakSearchReport::default(),
        })
    }

    /// After the block ending at `end`: the budget grows with the signal; the pending weak
    /// detections are checked; when a search is due, a channel is free and satellites are
    /// missing, the search runs. Returns the detections to start channels for (strongest
    /// first).
    pub(super) fn after_block(
        &mut self,
        src: &SampleSource,
        end: SampleIndex,
        slots: &[Slot],
        ctx: &Context<'_>,
    ) -> Result<Vec<AcqResult>, ReceiverError> {
        let fs = src.fs_hz();
        let dt_s = end.0.saturating_sub(self.last_end) as f64 / fs;
        self.last_end = end.0;
        self.credit_s = (self.credit_s + dt_s * self.cfg.budget_cpu_s_per_s).min(self.credit_max_s);
        self.check_pending(slots);
        if end.0 < self.next_at {
            return Ok(Vec::new());
        }
        while self.next_at <= end.0 {
            self.next_at += self.interval_n;
        }
        let active: Vec<Prn> = slots
            .iter()
            .filter(|s| s.is_active())
            .map(Slot::prn)
            .collect();
        let free = ctx.max_channels.saturating_sub(active.len());
        if free == 0 || self.credit_s <= 0.0 {
            return Ok(Vec::new());
        }
        let reqs = self.requests(ctx, slots, &active, end);
        if reqs.is_empty() {
            return Ok(Vec::new());
        }
        if src.try_read_at(end, &mut self.head)? < self.head.len() {
            return Ok(Vec::new());
        }
        let (known, tracked) = known_signals(slots, end);
        let cpu0 = process_cpu_s().unwrap_or(0.0);
        let outcomes = self.acq.search_with_known(&self.head, end, &reqs, &known)?;
        self.report.search_cpu_s += process_cpu_s().unwrap_or(0.0) - cpu0;
        self.report.searches += 1;
        let detections: Vec<AcqResult> =
            outcomes.iter().filter_map(|o| o.found()).copied().collect();
        let (mut found, images) = reject_images(fs, &self.head, detections, &tracked);
        self.report.images += images.len() as u32;
        found.sort_by(|a, b| b.metric.total_cmp(&a.metric).then(a.prn.cmp(&b.prn)));
        found.truncate(free);
        Ok(found)
    }

    /// The channels started for `found` (the receiver started one for each).
    pub(super) fn started(&mut self, found: &[AcqResult]) {
        for a in found {
            self.report.detections += 1;
            self.pending.push((a.prn, a.at));
        }
    }

    /// A pending detection whose channel reached bit sync is locked; one whose channel
    /// stopped (or whose slot went to another detection) is released.
    pub(super) fn check_pending(&mut self, slots: &[Slot]) {
        let report = &mut self.report;
        self.pending.retain(|&(prn, at)| {
            let slot = slots.iter().find(|s| s.prn() == prn && s.started.at == at);
            match slot {
                Some(s) if s.channel.bit_residue().is_some() => {
                    report.locked += 1;
                    false
                }
                Some(s) if s.is_active() => true,
                _ => {
                    report.released += 1;
                    false
                }
            }
        });
    }

    /// The PRN searches of this interval within the budget: assisted windows after a fix,
    /// then the cold PRNs in turn (see the module doc).
    fn requests(
        &mut self,
        ctx: &Context<'_>,
        slots: &[Slot],
        active: &[Prn],
        end: SampleIndex,
    ) -> Vec<SearchRequest> {
        let window = |prn: Prn, center_hz: f64, half_width_hz: f64| SearchRequest {
            prn,
            doppler: crate::acquisition::DopplerWindow {
                center_hz,
                half_width_hz,
            },
            code: crate::acquisition::CodeWindow::Full,
        };
        let mut reqs = Vec::new();
        // PRNs whose orbit is known at the fix's time: searched (or skipped, below the mask)
        // by their predicted Doppler.
        let mut predicted: Vec<Prn> = Vec::new();
        if let Some(fix) = ctx.last_fix {
            let mut assisted = Vec::new();
            for &p in ctx.prns {
                if ctx.store.sat_state(p, fix.t).is_some() {
                    predicted.push(p);
                }
                if active.contains(&p) || (ctx.unhealthy)(p) {
                    continue;
                }
                let mask = self.cfg.elevation_mask_deg;
                if let Some(d) = predicted_doppler_hz(ctx.store, p, fix, mask) {
                    assisted.push(window(p, d, self.cfg.assisted_half_width_hz));
                }
            }
            // Rotated, so that a short budget still reaches every one in turn.
            let n = assisted.len();
            if n > 0 {
                assisted.rotate_left(self.assisted_cursor % n);
            }
            let cost = search_cost_s(&self.acq, self.cfg.assisted_half_width_hz);
            for r in assisted {
                if self.credit_s <= 0.0 {
                    break;
                }
                self.credit_s -= cost;
                self.report.budget_charged_s += cost;
                self.report.prns_assisted += 1;
                self.assisted_cursor = self.assisted_cursor.wrapping_add(1);
                reqs.push(r);
            }
        }
        // A first full pass while few channels are active; more passes only while no fix is
        // possible (fewer than four channels).
        let cold = self.in_pass
            || (self.passes_done == 0 && active.len() < self.cfg.cold_until_tracked)
            || active.len() < MIN_FIX_CHANNELS;
        if cold {
            let tracked: Vec<f64> = slots
                .iter()
                .filter_map(|s| known_signal(&s.channel, end))
                .map(|k| k.doppler_hz)
                .collect();
            let (center_hz, half_width_hz) = clock_window(&tracked, ctx.doppler_max_hz);
            let cost = search_cost_s(&self.acq, half_width_hz);
            let n = ctx.prns.len();
            let mut scanned = 0;
            while scanned < n && self.credit_s > 0.0 {
                let p = ctx.prns[self.cursor % n];
                self.cursor = (self.cursor + 1) % n;
                scanned += 1;
                self.in_pass = self.cursor != 0;
                if self.cursor == 0 {
                    self.passes_done += 1;
                }
                if active.contains(&p) || (ctx.unhealthy)(p) || predicted.contains(&p) {
                    continue;
                }
                self.credit_s -= cost;
                self.report.budget_charged_s += cost;
                reqs.push(window(p, center_hz, half_width_hz));
                if !self.in_pass {
                    break;
                }
            }
        }
        self.report.prns_searched += reqs.len() as u32;
        reqs
    }
}

/// The Doppler of `prn` predicted from `fix` (position, velocity, clock drift at its time)
/// with the orbits in `store`, when it is above `mask_deg`.
pub fn predicted_doppler_hz(
    store: &EphemerisStore,
    prn: Prn,
    fix: &PvtSolution,
    mask_deg: f64,
) -> Option<f64> {
    let t_tx = fix.t.add_seconds(-NOMINAL_TRAVEL_S);
    let sat = store.sat_state(prn, t_tx)?;
    let rx = model::ReceiverPoint::new(fix.position);
    let geometry = model::sat_geometry(&sat, &rx);
    if geometry.elevation_rad < mask_deg.to_radians() {
        return None;
    }
    let v = fix.velocity_m_s.unwrap_or_else(crate::frames::Vector::zero);
    let drift = fix.clock_drift_m_s.unwrap_or(0.0);
    let rate = model::predict_range_rate(&sat, &geometry, &fix.position, &v, drift);
    Some(rate.doppler_hz)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// With no tracked satellite the window is the cold range; with tracked Dopplers spread
    /// over the sky it is clipped by the clock-offset bound, and always holds every Doppler
    /// a satellite can have with the offset the tracked ones allow.
    #[test]
    fn clock_window_bounds_the_offset() {
        assert_eq!(clock_window(&[], 5000.0), (0.0, 5000.0));
        // A large clock offset (+3 kHz): tracked at -1.4 .. +7.4 kHz, range +-10 kHz.
        let tracked = [-1400.0, 2000.0, 7400.0];
        let (c, h) = clock_window(&tracked, 10_000.0);
        let (lo, hi) = (c - h, c + h);
        assert!((lo - (7400.0 - 9200.0)).abs() < 1e-9, "lo {lo}");
        assert!((hi - (-1400.0 + 9200.0)).abs() < 1e-9, "hi {hi}");
        assert!(h < 5000.0, "narrower than the cold range: {h}");
        // Any offset consistent with the tracked Dopplers keeps every new satellite inside.
        for off in [2800.0, 3000.0, 3200.0] {
            for geo in [-4600.0, 0.0, 4600.0] {
                let d: f64 = off + geo;
                if d.abs() <= 10_000.0 {
                    assert!(d >= lo - 1e-9 && d <= hi + 1e-9, "{d} outside {lo}..{hi}");
                }
            }
        }
    }

    #[test]
    fn default_config_is_valid_and_costs_scale_with_the_window() {
        let cfg = WeakSearchConfig::default();
        cfg.validate().unwrap();
        let acq = Acquirer::new(2e6, &cfg.acquisition).unwrap();
        let wide = search_cost_s(&acq, 5000.0);
        let narrow = search_cost_s(&acq, 300.0);
        assert!(wide > 10.0 * narrow, "{wide} vs {narrow}");
        let bad = WeakSearchConfig {
            budget_cpu_s_per_s: 0.0,
            ..WeakSearchConfig::default()
        };
        assert!(bad.validate().is_err());
    }
}
