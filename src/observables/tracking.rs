//! Observables from tracking channels at common receiver epochs.
//!
//! Inputs: per channel, the hard bits (with their code-period index and sample), the LNAV
//! decoder's [`NavEvent::TowAnchor`]s, and a [`ChannelSnapshot`] of the channel's exact NCO
//! state at the epoch sample (all channels at the same [`SampleIndex`]: the runner ends a block
//! exactly there). Outputs: [`ObservationEpoch`]s with pseudorange, accumulated carrier phase,
//! Doppler, C/N0 and LLI flags. Units: metres, cycles, Hz, dB-Hz, s.
//! References: IS-GPS-200 20.3.3.2 (HOW TOW count: SV time of the next subframe start),
//! 3.2.1.3 (1.023 Mchip/s in SV time); RINEX 3.05 section 5.2.13 (phase sign: grows with range;
//! LLI bits 0 and 1); Kaplan & Hegarty, 3rd ed., section 8.13 (pseudorange formation).
//!
//! Transmit time at the epoch sample S: `t_tx = start_tow_s + chips / 1.023e6`, where
//! `chips = (periods(S) - P_anchor) * 1023 + code_phase(S)`: the code periods and chips the
//! replica has counted since the code epoch that started the anchor subframe (P_anchor, from
//! the hard bit pushed with the anchor's sample). Receive time: at the first epoch with any
//! transmit time, `t_rx = max(t_tx) + NOMINAL_TRAVEL_S` (the solver then estimates the
//! receiver clock offset); afterwards `t_rx` advances by the samples elapsed / fs.
//!
//! Receiver-clock model ([`ObservablesBuilder::steer_clock`]): the epochs stay at fixed
//! sample intervals (the sample clock is never touched) and the time tag is steered in
//! whole-millisecond jumps. Each PVT solution's clock bias (tag minus GPS time) is fed back;
//! when it exceeds 0.5 ms the tag of the following epochs jumps by the nearest whole number
//! `k` of milliseconds, so the tag stays within 0.5 ms (plus the drift until the next fix) of
//! GPS time. A jump moves every pseudorange by `-c k` ms and every carrier phase by
//! `-k * 1 575 420` cycles (L1 cycles in 1 ms, an exact integer), so code and carrier stay
//! consistent, the phase has no fractional jump and no LLI bit is set; the observables keep
//! the (sub-millisecond) clock offset, i.e. RINEX `RCV CLOCK OFFS APPL` = 0. The carrier
//! phase is `-(NCO phase) + 0.5` when the decoder reports inverted polarity (the Costas
//! half-cycle), with LLI bit 1 set while the polarity is unknown and LLI bit 0 at the first
//! epoch after a re-lock, a loss of phase lock or a polarity change (a half-cycle slip).

use crate::navdata::lnav::{NavEvent, Polarity};
use crate::observables::{ObservationEpoch, SatObservation, LLI_HALF_CYCLE, LLI_SLIP};
use crate::signal::{Prn, CA_CHIP_RATE_HZ, CA_CODE_LENGTH, L1_HZ};
use crate::time::GpsTime;
use crate::tracking::{HardBit, TrackingChannel};
use crate::units::{SampleIndex, SPEED_OF_LIGHT_M_S};
use std::collections::VecDeque;

/// Travel time assumed for the first receive time, s (GPS ranges are 67-86 ms).
pub const NOMINAL_TRAVEL_S: f64 = 0.075;
/// Receiver-clock steps are whole milliseconds, s.
pub const CLOCK_STEP_S: f64 = 1e-3;
/// L1 carrier cycles in one clock step (1575.42 MHz x 1 ms = 1 575 420 cycles exactly,
/// IS-GPS-200 3.3.1.1), the carrier-phase shift of a 1 ms tag jump.
const L1_CYCLES_PER_STEP: f64 = L1_HZ * CLOCK_STEP_S;
/// Hard bits remembered to find an anchor's code period (one subframe and a margin).
const BIT_HISTORY: usize = 400;

/// The exact state of one channel at an epoch sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChannelSnapshot {
    pub prn: Prn,
    /// Sample the state refers to (the channel's next sample).
    pub sample: SampleIndex,
    /// Completed code periods since the channel started.
    pub code_periods: u64,
    /// Code phase within the period, chips.
    pub code_phase_chips: f64,
    /// Total carrier NCO phase, cycles (grows with Doppler).
    pub carrier_nco_cycles: f64,
    /// Carrier NCO frequency (Doppler), Hz.
    pub doppler_hz: f64,
    pub cn0_dbhz: Option<f64>,
    /// Carrier continuity markers.
    pub lock_count: u32,
    pub phase_locked: bool,
    /// True only while the channel tracks (`Tracking` or `BitSynced`); no observation otherwise.
    pub code_locked: bool,
}

impl ChannelSnapshot {
    /// The snapshot of `ch` at its next sample.
    pub fn of(ch: &TrackingChannel) -> Self {
        let c = ch.correlator();
        ChannelSnapshot {
            prn: ch.prn(),
            sample: c.next_sample(),
            code_periods: c.code().periods(),
            code_phase_chips: c.code().phase_chips(),
            carrier_nco_cycles: c.carrier().phase_cycles(),
            doppler_hz: c.carrier().frequency_hz(c.fs_hz()),
            cn0_dbhz: ch.cn0_dbhz(),
            lock_count: ch.lock_count(),
            phase_locked: ch.phase_locked(),
            // Only a pulled-in channel gives observations: after a narrow re-acquisition the
            // channel is back in `PullIn` with its old anchor, and a hit on noise would give
            // pseudoranges kilometres off until the lock test fails (seen after a 10 s outage).
            code_locked: matches!(
                ch.state(),
                crate::tracking::ChannelState::Tracking | crate::tracking::ChannelState::BitSynced
            ),
        }
    }
}

#[derive(Debug, Clone, Copy)]
struct Anchor {
    period: u64,
    start_tow_s: f64,
}

#[derive(Debug, Clone)]
struct ChannelObs {
    bits: VecDeque<(SampleIndex, u64)>,
    anchor: Option<Anchor>,
    polarity: Option<Polarity>,
    /// The decoder reported the other polarity since the last epoch: a half-cycle slip.
    polarity_flipped: bool,
    last_lock_count: Option<u32>,
    was_phase_locked: bool,
    /// Carrier NCO phase (cycles) at the last epochs of continuous phase lock, with their
    /// samples (oldest first, at most [`DOPPLER_FIT_EPOCHS`]).
    phase_track: VecDeque<(SampleIndex, f64)>,
}

/// Builds observation epochs for a fixed set of channels (indexed as the runner's).
#[derive(Debug, Clone)]
pub struct ObservablesBuilder {
    fs_hz: f64,
    week: i32,
    chans: Vec<ChannelObs>,
    rx: Option<(SampleIndex, GpsTime)>,
    /// Whole-millisecond steps taken out of the time tag so far (positive: tag moved back).
    clock_steps: i64,
}

impl ObservablesBuilder {
    /// For `n` channels at sample rate `fs_hz`; `reference_week` labels the receive time until
    /// a decoded subframe 1 gives the full week.
    pub fn new(n: usize, fs_hz: f64, reference_week: i32) -> Self {
        ObservablesBuilder {
            fs_hz,
            week: reference_week,
            chans: vec![
                ChannelObs {
                    bits: VecDeque::with_capacity(BIT_HISTORY + 1),
                    anchor: None,
                    polarity: None,
                    polarity_flipped: false,
                    last_lock_count: None,
                    was_phase_locked: false,
                    phase_track: VecDeque::with_capacity(DOPPLER_FIT_EPOCHS + 1),
                };
                n
            ],
            rx: None,
            clock_steps: 0,
        }
    }

    /// Receiver-clock model input: the clock bias of the time tag (tag minus GPS time, s) that
    /// a PVT solution estimated at the latest epoch. When it exceeds half a step, the tag of
    /// the following epochs jumps by the nearest whole number of milliseconds (see the module
    /// doc); returns the jump in ms (positive: the tag moved back), 0 for none or before the
    /// first epoch, and ignores a non-finite bias.
    pub fn steer_clock(&mut self, clock_bias_s: f64) -> i64 {
        if !clock_bias_s.is_finite() {
            return 0;
        }
        let Some((s0, t0)) = self.rx else {
            return 0;
        };
        let k = (clock_bias_s / CLOCK_STEP_S).round() as i64;
        if k != 0 {
            self.rx = Some((s0, t0.add_seconds(-(k as f64) * CLOCK_STEP_S)));
            self.clock_steps += k;
        }
        k
    }

    /// Milliseconds steered out of the time tag so far (the sum of [`Self::steer_clock`]'s
    /// jumps).
    pub fn clock_steps_ms(&self) -> i64 {
        self.clock_steps
    }

    /// Record channel `k`'s hard bits (call before its nav events of the same block).
    pub fn on_bits(&mut self, k: usize, bits: &[HardBit]) {
        let c = &mut self.chans[k];
        for b in bits {
            c.bits.push_back((b.sample, b.period));
            if c.bits.len() > BIT_HISTORY {
                c.bits.pop_front();
            }
        }
    }

    /// Record a navigation event of channel `k` (TOW anchors and polarity).
    pub fn on_nav_event(&mut self, k: usize, ev: &NavEvent) {
        if let NavEvent::TowAnchor {
            start_tow_s,
            sample,
            week,
            polarity,
            ..
        } = ev
        {
            let c = &mut self.chans[k];
            if let Some(&(_, period)) = c.bits.iter().find(|(s, _)| s == sample) {
                c.anchor = Some(Anchor {
                    period,
                    start_tow_s: *start_tow_s,
                });
                c.polarity_flipped |= c.polarity.is_some_and(|p| p != *polarity);
                c.polarity = Some(*polarity);
            }
            if let Some(w) = week {
                self.set_gps_time(GpsTime::new(*w, *start_tow_s));
            }
        }
    }

    /// A full GPS time known near the signal (a decoded subframe 1, or an anchor whose week
    /// is known): the receive time, labelled with the reference week until now, moves to the
    /// week that puts it within half a week of `t` (its time of week is unchanged).
    pub fn set_gps_time(&mut self, t: GpsTime) {
        if let Some((s0, t0)) = self.rx {
            let relabelled = nearest_week(t0.tow_s(), t);
            if relabelled.week() != t0.week() {
                self.rx = Some((s0, relabelled));
            }
            self.week = relabelled.week();
        } else {
            self.week = t.week();
        }
    }

    /// The week the receive time is labelled with (the reference week until a full time is
    /// known through [`Self::set_gps_time`] or an anchor with a week).
    pub fn week(&self) -> i32 {
        self.week
    }

    /// The receive time tag at `sample` (None before the first epoch with a transmit time).
    pub fn receive_time(&self, sample: SampleIndex) -> Option<GpsTime> {
        self.rx
            .map(|(s0, t0)| t0.add_seconds((sample.0 as f64 - s0.0 as f64) / self.fs_hz))
    }

    /// Transmit time (SV time, s of week) of channel state `s`, if anchored.
    pub fn transmit_tow_s(&self, k: usize, s: &ChannelSnapshot) -> Option<f64> {
        let a = self.chans[k].anchor?;
        let periods = s.code_periods as f64 - a.period as f64;
        let chips = periods * CA_CODE_LENGTH as f64 + s.code_phase_chips;
        Some(a.start_tow_s + chips / CA_CHIP_RATE_HZ)
    }

    /// The observation epoch at `sample` from the channels' snapshots there (`None` before any
    /// channel has a transmit time). Snapshots at another sample are skipped.
    pub fn epoch(
        &mut self,
        sample: SampleIndex,
        snaps: &[ChannelSnapshot],
    ) -> Option<ObservationEpoch> {
        let tx: Vec<Option<f64>> = snaps
            .iter()
            .enumerate()
            .map(|(k, s)| {
                if s.sample == sample && s.code_locked {
                    self.transmit_tow_s(k, s)
                } else {
                    None
                }
            })
            .collect();
        let t_rx = match self.rx {
            Some((s0, t0)) => t0.add_seconds((sample - s0) as f64 / self.fs_hz),
            None => {
                let first = tx
                    .iter()
                    .flatten()
                    .fold(f64::NEG_INFINITY, |m, &v| m.max(v));
                if !first.is_finite() {
                    return None;
                }
                let t = GpsTime::new(self.week, first + NOMINAL_TRAVEL_S);
                self.rx = Some((sample, t));
                t
            }
        };
        let phase_steps = self.clock_steps as f64 * L1_CYCLES_PER_STEP;
        let mut sats = Vec::new();
        for (k, (s, t)) in snaps.iter().zip(&tx).enumerate() {
            let c = &mut self.chans[k];
            let slip = match c.last_lock_count {
                Some(n) => n != s.lock_count || (c.was_phase_locked && !s.phase_locked),
                None => false,
            } || std::mem::take(&mut c.polarity_flipped);
            c.last_lock_count = Some(s.lock_count);
            c.was_phase_locked = s.phase_locked;
            // Doppler at the epoch instant from the carrier NCO phase of the last
            // DOPPLER_FIT_EPOCHS epochs of continuous phase lock: the slope at this epoch of
            // the least-squares quadratic through them (exact for a constant acceleration;
            // over 4 epochs at 10 Hz its noise is that of the mean rate over one interval,
            // and a jerk j biases it by 0.0078 s^2 x j). The mean rate since the previous
            // epoch would lag by half an interval (50 ms at 10 Hz: 0.25 m/s at 0.5 g). With
            // fewer than three such epochs, the NCO frequency of the last integration.
            if slip || !s.phase_locked || s.sample != sample {
                c.phase_track.clear();
            }
            if s.sample == sample && s.phase_locked {
                if c.phase_track.len() == DOPPLER_FIT_EPOCHS {
                    c.phase_track.pop_front();
                }
                c.phase_track.push_back((s.sample, s.carrier_nco_cycles));
            }
            let doppler_hz = endpoint_rate_hz(&c.phase_track, self.fs_hz).unwrap_or(s.doppler_hz);
            let Some(tx_tow) = t else { continue };
            let dt = GpsTime::tow_difference(t_rx.tow_s(), *tx_tow);
            let half = match c.polarity {
                Some(Polarity::Inverted) => 0.5,
                _ => 0.0,
            };
            let mut lli = 0u8;
            if slip {
                lli |= LLI_SLIP;
            }
            if c.polarity.is_none() {
                lli |= LLI_HALF_CYCLE;
            }
            sats.push(SatObservation {
                prn: s.prn,
                pseudorange_m: SPEED_OF_LIGHT_M_S * dt,
                carrier_phase_cycles: s
                    .phase_locked
                    .then_some(-s.carrier_nco_cycles + half - phase_steps),
                doppler_hz: Some(doppler_hz),
                cn0_dbhz: s.cn0_dbhz,
                lli,
            });
        }
        Some(ObservationEpoch {
            t_rx,
            sample: Some(sample),
            sats,
        })
    }
}

/// Epochs of carrier phase in the Doppler fit (see [`ObservablesBuilder::epoch`]).
pub const DOPPLER_FIT_EPOCHS: usize = 4;

/// Slope at the newest point of the least-squares quadratic through `points` (sample, phase
/// in cycles), Hz; `None` for fewer than three points.
fn endpoint_rate_hz(points: &VecDeque<(SampleIndex, f64)>, fs_hz: f64) -> Option<f64> {
    let &(last_sample, _) = points.back()?;
    fit_endpoint_slope(
        points
            .iter()
            .map(|&(sample, phase)| (-((last_sample - sample) as f64) / fs_hz, phase)),
    )
}

/// Slope at `t = 0` of the least-squares quadratic through `(t, value)` points (`t` in s,
/// the newest point at 0); `None` for fewer than three points. The Doppler estimator of the
/// observables: a filter that models a Doppler exactly applies it to its own predicted
/// ranges at the same epochs (under a jerk `j` it is `0.0078 s^2 x j` off the instantaneous
/// rate over 4 epochs at 10 Hz).
pub fn fit_endpoint_slope(points: impl Iterator<Item = (f64, f64)>) -> Option<f64> {
    // Normal equations of y - y_0 = a + b t + c t^2 (y_0 the first value, for precision).
    let mut m = nalgebra::Matrix3::<f64>::zeros();
    let mut v = nalgebra::Vector3::<f64>::zeros();
    let mut first = None;
    let mut n = 0;
    for (t, y) in points {
        let y0 = *first.get_or_insert(y);
        let row = nalgebra::Vector3::new(1.0, t, t * t);
        m += row * row.transpose();
        v += row * (y - y0);
        n += 1;
    }
    if n < 3 {
        return None;
    }
    let x = m.lu().solve(&v)?;
    Some(x[1])
}

/// The GPS time with time of week `tow_s` nearest to `t` (within half a week).
pub fn nearest_week(tow_s: f64, t: GpsTime) -> GpsTime {
    t.add_seconds(GpsTime::tow_difference(tow_s, t.tow_s()))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn snap(prn: u8, periods: u64, phase: f64, sample: u64) -> ChannelSnapshot {
        ChannelSnapshot {
            prn: Prn(prn),
            sample: SampleIndex(sample),
            code_periods: periods,
            code_phase_chips: phase,
            carrier_nco_cycles: 1000.25,
            doppler_hz: 1234.0,
            cn0_dbhz: Some(45.0),
            lock_count: 0,
            phase_locked: true,
            code_locked: true,
        }
    }

    fn bit(sample: u64, period: u64) -> HardBit {
        HardBit {
            sample: SampleIndex(sample),
            period,
            bit: true,
            soft: 1.0,
        }
    }

    fn anchor(sample: u64, start_tow_s: f64, polarity: Polarity) -> NavEvent {
        NavEvent::TowAnchor {
            tow_s: start_tow_s + 6.0,
            start_tow_s,
            sample: SampleIndex(sample),
            subframe_id: 1,
            week: Some(2190),
            polarity,
        }
    }

    /// Two satellites whose transmit times at the epoch differ by a known amount: the
    /// pseudorange difference is c times it; the receive time starts at the latest transmit
    /// time plus the nominal travel time and advances with the samples.
    #[test]
    fn pseudoranges_from_anchor_and_code_state() {
        let fs = 4e6;
        let mut b = ObservablesBuilder::new(2, fs, 2000);
        b.on_bits(0, &[bit(100, 40), bit(80_100, 60)]);
        b.on_bits(1, &[bit(300, 7)]);
        b.on_nav_event(0, &anchor(80_100, 1000.0, Polarity::Upright));
        b.on_nav_event(1, &anchor(300, 1000.0, Polarity::Inverted));
        // Channel 0: 1000 periods + 100.5 chips after its anchor; channel 1: 1001 + 20 chips.
        let s0 = snap(5, 60 + 1000, 100.5, 4_000_000);
        let s1 = snap(9, 7 + 1001, 20.0, 4_000_000);
        let e = b.epoch(SampleIndex(4_000_000), &[s0, s1]).unwrap();
        let tx0 = 1000.0 + (1000.0 * 1023.0 + 100.5) / 1.023e6;
        let tx1 = 1000.0 + (1001.0 * 1023.0 + 20.0) / 1.023e6;
        assert!((e.t_rx.tow_s() - (tx1 + NOMINAL_TRAVEL_S)).abs() < 1e-9);
        assert_eq!(e.t_rx.week(), 2190);
        let d = e.sats[0].pseudorange_m - e.sats[1].pseudorange_m;
        assert!((d - SPEED_OF_LIGHT_M_S * (tx1 - tx0)).abs() < 1e-3, "{d}");
        assert_eq!(e.sats[0].carrier_phase_cycles, Some(-1000.25));
        assert_eq!(e.sats[1].carrier_phase_cycles, Some(-1000.25 + 0.5));
        assert_eq!(e.sats[0].lli, 0);
        // 0.1 s later (400 000 samples) the receive time has advanced by exactly 0.1 s.
        let mut s0b = s0;
        s0b.sample = SampleIndex(4_400_000);
        s0b.code_periods += 100;
        s0b.lock_count = 1;
        let e2 = b.epoch(SampleIndex(4_400_000), &[s0b]).unwrap();
        assert!((e2.t_rx.seconds_since(e.t_rx) - 0.1).abs() < 1e-12);
        assert_eq!(e2.sats[0].lli & LLI_SLIP, LLI_SLIP);
        // f64 seconds of week carry ~1e-13 s: compare at the millimetre.
        assert!((e2.sats[0].pseudorange_m - e.sats[0].pseudorange_m).abs() < 1e-3);
    }

    /// Clock steering: a bias under half a millisecond changes nothing; a bias of 2.3 ms
    /// moves the following tags back by 2 ms, every pseudorange by c * 2 ms and every carrier
    /// phase by 2 * 1 575 420 cycles (an integer: no fractional slip), with no LLI bit.
    #[test]
    fn clock_steering_jumps_whole_milliseconds_consistently() {
        let fs = 4e6;
        let mut b = ObservablesBuilder::new(1, fs, 2190);
        assert_eq!(b.steer_clock(5e-3), 0, "no epoch yet: nothing to steer");
        b.on_bits(0, &[bit(100, 40)]);
        b.on_nav_event(0, &anchor(100, 1000.0, Polarity::Upright));
        let at = |n: u64| snap(3, 140 + 100 * n, 0.0, 400_000 * (n + 1));
        let e0 = b.epoch(SampleIndex(400_000), &[at(0)]).unwrap();
        assert_eq!(b.steer_clock(4.9e-4), 0);
        assert_eq!(b.steer_clock(f64::NAN), 0);
        let e1 = b.epoch(SampleIndex(800_000), &[at(1)]).unwrap();
        assert!((e1.t_rx.seconds_since(e0.t_rx) - 0.1).abs() < 1e-12);
        assert_eq!(b.steer_clock(2.3e-3), 2);
        assert_eq!(b.clock_steps_ms(), 2);
        let e2 = b.epoch(SampleIndex(1_200_000), &[at(2)]).unwrap();
        assert!((e2.t_rx.seconds_since(e1.t_rx) - (0.1 - 2e-3)).abs() < 1e-12);
        let dpr = e2.sats[0].pseudorange_m - e1.sats[0].pseudorange_m;
        let want = -SPEED_OF_LIGHT_M_S * 2e-3;
        // The snapshots advance 100 code periods per 0.1 s: the code adds no range change.
        assert!((dpr - want).abs() < 1e-3, "{dpr} vs {want}");
        let dphi =
            e2.sats[0].carrier_phase_cycles.unwrap() - e1.sats[0].carrier_phase_cycles.unwrap();
        assert_eq!(dphi, -2.0 * 1_575_420.0);
        // Code and carrier moved by the same range: (c * 2 ms) / lambda = 2 * 1 575 420.
        assert!((want / crate::signal::L1_WAVELENGTH_M - dphi).abs() < 1e-6);
        assert_eq!(e2.sats[0].lli, 0);
    }

    /// The first epochs are labelled with the reference week; a subframe 1 decoded later
    /// moves the receive time to the broadcast week, keeping its time of week.
    #[test]
    fn receive_time_moves_to_the_decoded_week() {
        let fs = 4e6;
        let mut b = ObservablesBuilder::new(1, fs, 2448);
        b.on_bits(0, &[bit(100, 40)]);
        let mut no_week = anchor(100, 1000.0, Polarity::Upright);
        if let NavEvent::TowAnchor { week, .. } = &mut no_week {
            *week = None;
        }
        b.on_nav_event(0, &no_week);
        let e = b
            .epoch(SampleIndex(400_000), &[snap(3, 140, 0.0, 400_000)])
            .unwrap();
        assert_eq!(e.t_rx.week(), 2448);
        b.on_bits(0, &[bit(24_000_100, 6040)]);
        b.on_nav_event(0, &anchor(24_000_100, 1006.0, Polarity::Upright));
        let e2 = b
            .epoch(SampleIndex(24_400_000), &[snap(3, 6140, 0.0, 24_400_000)])
            .unwrap();
        assert_eq!(e2.t_rx.week(), 2190);
        assert!((e2.t_rx.tow_s() - e.t_rx.tow_s() - 6.0).abs() < 1e-9);
        assert!((e2.sats[0].pseudorange_m - e.sats[0].pseudorange_m).abs() < 1e-3);
    }
}
