//! The receiver's run state between blocks: decoders' events to the observables and the
//! navigation store, the week, held epochs, the solvers, per-satellite statistics, channel
//! allocation and the sink.
//!
//! Inputs: the slots after each block (their outputs), epoch samples. Outputs: events to the
//! [`ReceiverSink`], the statistics behind [`super::RunReport`]. Units: samples, s.
//! References: see [`super`] (the module doc of the receiver).

use super::quick::QUICK_ANCHOR_MAX_SPREAD_S;
use super::report::{SatStats, SatStatus, WeekSource};
use super::search::store_health;
use super::slot::Slot;
use super::{ReceiverError, ReceiverSink, SolutionKind, MAX_HELD_EPOCHS, SECONDS_PER_WEEK};
use crate::acquisition::AcqResult;
use crate::navdata::lnav::NavEvent;
use crate::navdata::{EphemerisStore, IonoParams, UtcParams};
use crate::observables::tracking::{ChannelSnapshot, ObservablesBuilder};
use crate::observables::{ObservationEpoch, LLI_SLIP};
use crate::pvt::{HatchFilter, NoFix, PvtSolution, PvtSolver};
use crate::signal::Prn;
use crate::time::GpsTime;
use crate::tracking::{ChannelConfig, HardBit};
use crate::units::SampleIndex;
use std::collections::BTreeMap;

/// The run state (see the module doc).
pub(super) struct State<'a> {
    pub(super) obs: ObservablesBuilder,
    pub(super) store: EphemerisStore,
    pub(super) decoded: EphemerisStore,
    pub(super) iono: Option<IonoParams>,
    pub(super) utc: Option<UtcParams>,
    pub(super) raw: Option<PvtSolver>,
    pub(super) smooth: Option<(PvtSolver, HatchFilter)>,
    /// An assisting navigation file is given (the slots run the quick anchor).
    pub(super) assisted: bool,
    pub(super) sats: BTreeMap<u8, SatStats>,
    pub(super) epochs: usize,
    pub(super) fixes_raw: usize,
    pub(super) fixes_smoothed: usize,
    /// Raw fixes that are not valid (counted in `fixes_raw` too).
    pub(super) fixes_invalid: usize,
    pub(super) ttff: Option<SampleIndex>,
    pub(super) reference: GpsTime,
    pub(super) max_channels: usize,
    /// Where the week of the time tags comes from, once known.
    pub(super) week: Option<WeekSource>,
    /// Epochs formed while the week is unknown (sent out relabelled once it is).
    pub(super) held: Vec<ObservationEpoch>,
    /// The last epoch's reason for no fix.
    pub(super) last_no_fix: Option<NoFix>,
    /// The latest raw solution (the vector filter starts from it).
    pub(super) last_raw: Option<PvtSolution>,
    pub(super) sink: &'a mut dyn ReceiverSink,
}

impl State<'_> {
    /// Start a channel for `a`: in the idle slot that last tracked the same satellite, else in
    /// a new slot while fewer than `max_channels` exist, else in the first idle slot (so a
    /// satellite has at most one slot).
    pub(super) fn start_channel(
        &mut self,
        slots: &mut Vec<Slot>,
        ch_cfg: &ChannelConfig,
        a: &AcqResult,
    ) -> Result<(), ReceiverError> {
        let reuse = slots
            .iter()
            .position(|s| !s.is_active() && s.prn() == a.prn)
            .or_else(|| {
                (slots.len() >= self.max_channels)
                    .then(|| slots.iter().position(|s| !s.is_active()))
                    .flatten()
            });
        match reuse {
            Some(k) => {
                self.retire(slots, k);
                slots[k] = Slot::new(ch_cfg, a, self.reference, self.assisted, true)?;
            }
            None => slots.push(Slot::new(ch_cfg, a, self.reference, self.assisted, false)?),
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
    pub(super) fn note(&mut self, a: &AcqResult, status: SatStatus) {
        let s = self
            .sats
            .entry(a.prn.0)
            .or_insert_with(|| SatStats::new(*a, status));
        if s.acquisitions == 0 {
            s.status = status;
        }
    }

    /// SV health of `prn`: from a decoded subframe 1 on any slot, else the navigation store.
    pub(super) fn health(&self, slots: &[Slot], prn: Prn) -> Option<u8> {
        slots
            .iter()
            .filter(|s| s.prn() == prn)
            .find_map(|s| s.decoder.health())
            .or_else(|| store_health(&self.store, prn))
    }

    /// Whether `prn` is known to be unhealthy.
    pub(super) fn unhealthy(&self, slots: &[Slot], prn: Prn) -> bool {
        self.health(slots, prn).is_some_and(|h| h != 0)
    }

    /// Whether a new channel can start without taking one from another satellite.
    pub(super) fn has_free_slot(&self, slots: &[Slot]) -> bool {
        slots.len() < self.max_channels || slots.iter().any(|s| !s.is_active())
    }

    /// Stop the weakest channel of a known-unhealthy satellite, so a healthy one can start.
    pub(super) fn release_unhealthy(&mut self, slots: &mut [Slot]) {
        let victim = (0..slots.len())
            .filter(|&k| slots[k].is_active() && self.unhealthy(slots, slots[k].prn()))
            .min_by(|&a, &b| {
                let c = |k: usize| slots[k].channel.cn0_dbhz().unwrap_or(f64::NEG_INFINITY);
                c(a).total_cmp(&c(b))
            });
        if let Some(k) = victim {
            slots[k].channel.stop();
            self.set_status(slots[k].prn(), SatStatus::ReleasedForHealthy);
        }
    }

    pub(super) fn set_status(&mut self, prn: Prn, status: SatStatus) {
        if let Some(s) = self.sats.get_mut(&prn.0) {
            s.status = status;
        }
    }

    /// The start check of every channel (see [`Slot::start_check`]).
    pub(super) fn check_channels(&mut self, slots: &mut [Slot], end: SampleIndex, fs_hz: f64) {
        for slot in slots.iter_mut() {
            if let Some(status) = slot.start_check(end, fs_hz) {
                self.set_status(slot.prn(), status);
            }
        }
    }

    /// The GPS week became known (`source`): label every held epoch and the receive time
    /// with it, and send the held epochs out.
    pub(super) fn week_known(&mut self, t: GpsTime, source: WeekSource) {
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
    pub(super) fn release_held(&mut self, source: WeekSource) {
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
    pub(super) fn no_fix_reason(&self, slots: &[Slot]) -> String {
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
    pub(super) fn retire(&mut self, slots: &[Slot], k: usize) {
        let slot = &slots[k];
        let health = self.health(slots, slot.prn());
        if let Some(s) = self.sats.get_mut(&slot.prn().0) {
            let d = &slot.decoder;
            s.subframes += d.subframes_decoded();
            s.parity_failures += d.parity_failures();
            s.ephemeris |= d.ephemeris().is_some();
            s.bit_sync |= slot.channel.bit_residue().is_some();
            s.lock_losses += slot.channel.lock_losses();
            s.reacquisitions += slot.channel.reacquisitions();
            s.coasted_ms += slot.channel.coasted_ms();
            s.health = health.or(s.health);
            if s.status == SatStatus::Tracked && s.health.is_some_and(|h| h != 0) {
                s.status = SatStatus::Unhealthy;
            }
        }
    }

    /// After a block: every slot's bits through its decoder (events to the observables, the
    /// store, the week and the sink), the statistics, and the sink's tracking records.
    pub(super) fn on_block(&mut self, slots: &mut [Slot], fs_hz: f64) {
        for k in 0..slots.len() {
            let bits = std::mem::take(&mut slots[k].output.bits);
            for b in &bits {
                self.on_bit(slots, k, b, fs_hz);
            }
            slots[k].output.bits = bits;
            let slot = &slots[k];
            let prn = slot.prn();
            if let Some(s) = self.sats.get_mut(&prn.0) {
                for e in &slot.output.epochs {
                    if e.phase_lock {
                        s.tracked_s += e.samples as f64 / fs_hz;
                    }
                    if let Some(c) = e.cn0_dbhz {
                        s.cn0_sum += c;
                        s.cn0_n += 1;
                    }
                }
            }
            let frame_sync = slot.decoder.is_synchronised();
            self.sink.tracking(k, prn, &slot.output, frame_sync);
        }
    }

    /// One hard bit of slot `k`, one at a time: a replay at bit sync can hand over seconds of
    /// bits, and an anchor must find its bit in the observables' history.
    fn on_bit(&mut self, slots: &mut [Slot], k: usize, b: &HardBit, fs_hz: f64) {
        let (bit, sample) = (b.bit, b.sample);
        let prn = slots[k].prn();
        self.obs.on_bits(k, std::slice::from_ref(b));
        let events: Vec<NavEvent> = slots[k].decoder.push(bit, sample).collect();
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
                slots[k].awaiting_anchor = false;
                if let (Some(w), None) = (week, slots[k].decoder.subframe1_time()) {
                    self.week_known(GpsTime::new(w, start_tow_s), WeekSource::Assisted);
                }
            }
            self.on_nav_event(&ev);
            self.sink.nav_event(prn, &ev);
        }
        if self.week.is_none() {
            if let Some(t) = slots[k].decoder.subframe1_time() {
                self.week_known(t, WeekSource::Decoded);
            }
        }
        self.quick_anchor(slots, k, bit, sample, fs_hz);
    }

    /// The assisted quick anchor of slot `k` (see the module doc): a candidate confirmed by
    /// another channel's candidate for the same subframe anchors both.
    fn quick_anchor(
        &mut self,
        slots: &mut [Slot],
        k: usize,
        bit: bool,
        sample: SampleIndex,
        fs_hz: f64,
    ) {
        let synchronised = slots[k].decoder.is_synchronised();
        let Some(quick) = slots[k].quick.as_mut() else {
            return;
        };
        if quick.done || synchronised {
            quick.done = true;
            return;
        }
        let Some(c) = quick.push(bit, sample) else {
            return;
        };
        quick.candidate = Some(c);
        let spread = (QUICK_ANCHOR_MAX_SPREAD_S * fs_hz) as u64;
        let mut confirmed: Vec<usize> = (0..slots.len())
            .filter(|&j| j != k)
            .filter(|&j| {
                slots[j].quick.as_ref().is_some_and(|q| {
                    q.candidate.is_some_and(|o| {
                        o.start_tow_s == c.start_tow_s && o.sample.0.abs_diff(c.sample.0) <= spread
                    })
                })
            })
            .collect();
        if confirmed.is_empty() {
            return;
        }
        confirmed.push(k);
        for j in confirmed {
            let Some(q) = slots[j].quick.as_mut() else {
                continue;
            };
            if q.done {
                continue;
            }
            q.done = true;
            let Some(c) = q.candidate else {
                continue;
            };
            let week = self.store_week(slots[j].prn(), c.start_tow_s);
            let ev = NavEvent::TowAnchor {
                tow_s: c.tow_s,
                start_tow_s: c.start_tow_s,
                sample: c.sample,
                subframe_id: c.subframe_id,
                week,
                polarity: c.polarity,
            };
            self.obs.on_nav_event(j, &ev);
            slots[j].awaiting_anchor = false;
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

    /// An observation epoch at `sample` (every channel's NCO state is exactly there): held
    /// while the week is unknown, else to the sink and the solvers.
    pub(super) fn on_epoch(&mut self, sample: SampleIndex, slots: &mut [Slot]) {
        let snaps: Vec<ChannelSnapshot> = slots
            .iter()
            .map(|s| {
                let mut snap = ChannelSnapshot::of(&s.channel);
                if s.awaiting_anchor {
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
            if let Some(slot) = slots.iter_mut().find(|s| s.prn() == sat.prn) {
                if slot.slip_pending && !slot.awaiting_anchor {
                    sat.lli |= LLI_SLIP;
                    slot.slip_pending = false;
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
                    if !sol.valid() {
                        self.fixes_invalid += 1;
                    }
                    self.ttff.get_or_insert(sample);
                    self.sink.solution(SolutionKind::Raw, &sol, &epoch);
                    // Receiver-clock model: the tag steps in whole ms toward GPS time.
                    self.obs
                        .steer_clock(sol.clock_bias_m / crate::units::SPEED_OF_LIGHT_M_S);
                    self.last_raw = Some(sol);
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
