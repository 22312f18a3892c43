//! One tracking channel: measurement (correlations -> discriminators with their noise, C/N0,
//! lock, bit sync, bits, state machine) plus a steering that turns the measurements into the
//! next NCO command.
//!
//! Inputs: an acquisition result ([`ChannelInit`]: sample, code phase, Doppler), sample blocks
//! in order, and in vector mode the external commands ([`VectorCommand`]). Outputs: one
//! [`TrackingEpoch`] per integration (the measurement) and [`HardBit`]s (with the sample at
//! which each bit starts) for the LNAV frame decoder.
//! Units: chips, chips/s, cycles, Hz, dB-Hz; times as [`SampleIndex`].
//! References: Kaplan & Hegarty, 3rd ed., chapter 8 (FLL-assisted PLL pull-in, carrier-aided
//! DLL, lock detectors, bit synchronisation) and section 9.3 (vector tracking: the navigation
//! filter closes the code loops, a residual PLL keeps the carrier phase); IS-GPS-200 20.3.2
//! (bit timing).
//!
//! # Steering
//! [`Steering::Scalar`]: the channel's own loops close on its discriminators (the states
//! below). [`Steering::Vector`]: an external navigation filter commands the code rate and the
//! carrier frequency aid; the channel's PLL adds a residual correction to the aid (so the
//! carrier phase stays the channel's), the DLL is open, and the measurement side (C/N0, lock,
//! bit sync, bits, the state machine) runs unchanged. A steered channel that fails the
//! signal-present test goes to `Coasting` instead of `Lost`: its NCOs keep following the
//! commands, no search runs, and it resumes bit-synchronised (the code was never lost) as soon
//! as the signal is present again, with its lock count incremented (the carrier phase may
//! have slipped). [`TrackingChannel::release`] hands it back to its own loops.
//!
//! # Scalar states
//! `PullIn` (first a wide first-order FLL alone, then the 3rd-order Costas PLL with a narrow
//! 2nd-order FLL assist, 1st-order DLL, 1 ms; if bit sync comes first, as for weak signals,
//! the pull-in continues with bit-aligned 5 ms integrations) -> `Tracking` (PLL only, 1 ms,
//! bit sync histogram running) -> `BitSynced` (coherent integration up to 20 ms aligned to bit
//! edges, narrow bandwidths and spacing) ; `Lost` when the signal-present test fails (NCOs
//! coast at the last frequency while a narrow local search runs every `reacq.interval_ms`) ->
//! `PullIn` on a hit ; `Idle` after too many failed attempts.
//!
//! Weak signals (noise-reference C/N0 below `weak_cn0_dbhz`, e.g. 30 dB-Hz where a 1 ms
//! prompt has an SNR of 0 dB, [`SignalLevel::Weak`]): `PullIn` restarts from its initial
//! Doppler with 5 ms integrations, the narrow PLL and the Costas FLL, and `Tracking` keeps the
//! 5 ms integrations, so the carrier stays phase-locked while the bit-sync histogram fills
//! from the 1 ms prompts. The phase-lock detector always works on 10 ms sums (whole bits after
//! bit sync), and in `BitSynced` a phase-lock failure first becomes a weak lock
//! ([`CarrierLock::Weak`]: loops and bits carry on, carrier phase flagged) for
//! `weak_lock_max_ms` before the pull-in restarts (never, while steered).
//!
//! Bit sync late in a lock (data without transitions at first, or a weak signal) loses no
//! data: the phase-locked 1 ms prompts since lock are kept (up to 12 s) and, once the edge is
//! known, demodulated into bits at once, ahead of the live ones.

use crate::dsp::{Correlations, Correlator, CorrelatorConfig, NcoCommand, SampleBlock};
use crate::signal::{Prn, CODE_PERIODS_PER_BIT};
use crate::tracking::bitsync::BitSync;
use crate::tracking::cn0::{Cn0Window, M2m4, NoiseReferenceCn0, Nwpr};
use crate::tracking::config::{ChannelConfig, ChannelError};
use crate::tracking::discriminators as disc;
use crate::tracking::lock::{Hysteresis, PhaseLockDetector};
use crate::tracking::loop_filter::{CarrierLoopFilter, CodeLoopFilter, LoopOrder};
use crate::tracking::measurement::{
    ChannelOutput, ChannelState, DiscriminatorNoise, HardBit, TrackingEpoch,
};
use crate::tracking::reacq::local_search;
use crate::units::SampleIndex;
use num_complex::{Complex32, Complex64};
use serde::Serialize;
use std::collections::VecDeque;

/// A wide-FLL reading further than this fraction of the integration rate from the running
/// average is taken for a data-bit flip (a flip offsets it by 1/(2T); the acquisition hands
/// over within 1/(4T)).
const WIDE_FLL_FLIP_FRACTION: f64 = 0.35;

/// Hysteresis of the weak-signal settings: they are left above `weak_cn0_dbhz` plus this, dB.
const WEAK_EXIT_MARGIN_DB: f64 = 4.0;

/// Phase-locked 1 ms prompts kept while bit sync is pending, code periods (12 s: two
/// subframes). When bit sync decides, the whole bits among them are demodulated at once, so a
/// subframe whose preamble came before the decision is not lost (bit sync can wait seconds
/// for the first data transition: gps-sdr-sim, for one, leaves subframe 4 and 5 words
/// empty).
const PROMPT_HISTORY_PERIODS: usize = 12_000;

/// One phase-locked prompt of the bit-sync history.
#[derive(Debug, Clone, Copy)]
struct PromptRecord {
    period: u64,
    sample: SampleIndex,
    prompt_i: f64,
}

/// Where a channel starts: from an acquisition result.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChannelInit {
    pub prn: Prn,
    /// The sample at which `code_phase_chips` holds.
    pub at: SampleIndex,
    /// Code phase of the received signal at `at`, chips in [0, 1023).
    pub code_phase_chips: f64,
    /// Doppler, Hz.
    pub doppler_hz: f64,
}

impl ChannelInit {
    /// From a code delay in samples (the first code epoch after `at` is `delay_samples`
    /// later, at the nominal chip rate).
    pub fn from_code_delay(
        prn: Prn,
        at: SampleIndex,
        delay_samples: f64,
        fs_hz: f64,
        doppler_hz: f64,
    ) -> Self {
        let chips = delay_samples * crate::signal::CA_CHIP_RATE_HZ / fs_hz;
        ChannelInit {
            prn,
            at,
            code_phase_chips: (1023.0 - chips).rem_euclid(1023.0),
            doppler_hz,
        }
    }
}

/// Which frequency discriminator the scalar pull-in uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum PullInFll {
    /// First-order four-quadrant FLL alone (range +-500 Hz at 1 ms).
    Wide,
    /// The PLL with the narrow, data-insensitive FLL assist.
    Narrow,
}

/// The settings family by signal level.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum SignalLevel {
    Normal,
    /// Below `weak_cn0_dbhz`: longer integrations, narrow PLL, Costas FLL.
    Weak,
}

/// Carrier lock quality in `BitSynced`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum CarrierLock {
    /// Phase-locked (or not yet judged).
    Normal,
    /// The phase-lock test failed while the signal is present: loops and bits carry on, the
    /// carrier phase is flagged.
    Weak,
}

/// An external filter's command for one channel (vector / ultra-tight tracking).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct VectorCommand {
    /// Code NCO rate, chips/s (the filter's code Doppler plus its code-phase correction).
    pub code_rate_hz: f64,
    /// Carrier frequency aid (the filter's Doppler), Hz; the channel's PLL adds its residual.
    pub carrier_aid_hz: f64,
}

/// What drives a channel's NCOs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub enum Steering {
    /// The channel's own FLL/PLL/DLL.
    Scalar,
    /// An external filter's latest command.
    Vector(VectorCommand),
}

/// Why a channel refused an external command.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum SteerError {
    /// Only a bit-synchronised, phase-locked channel enters the vector loop.
    #[error(
        "channel is {state:?} (phase locked: {phase_locked}): expected BitSynced and phase-locked"
    )]
    NotReady {
        state: ChannelState,
        phase_locked: bool,
    },
    /// A command must be finite with a positive code rate.
    #[error("command not finite or code rate not positive")]
    BadCommand,
}

/// Discriminator outputs of one integration.
#[derive(Debug, Clone, Copy)]
struct Discriminators {
    pll_cycles: f64,
    fll_hz: f64,
    dll_chips: f64,
}

/// One tracking channel (see the module doc).
#[derive(Debug, Clone)]
pub struct TrackingChannel {
    cfg: ChannelConfig,
    prn: Prn,
    corr: Correlator,
    nco: NcoCommand,
    state: ChannelState,
    steering: Steering,
    carrier: CarrierLoopFilter,
    code: CodeLoopFilter,
    /// The carrier loop's last output in vector mode (added to the aid), Hz.
    carrier_residual_hz: f64,
    ms_in_state: u64,
    bitsync: BitSync,
    /// Prompts since phase lock while bit sync is pending (replayed as bits once it decides).
    prompt_history: VecDeque<PromptRecord>,
    bit_residue: Option<u32>,
    bit_sum: f64,
    bit_start: Option<(u64, SampleIndex)>,
    bit_periods: u32,
    noise_ref: NoiseReferenceCn0,
    pld: PhaseLockDetector,
    pld_sum: Complex64,
    pld_periods: u32,
    carrier_lock: CarrierLock,
    weak_ms: u64,
    signal: SignalLevel,
    weak_aligned: bool,
    pull_in_doppler_hz: f64,
    m2m4: M2m4,
    nwpr: Nwpr,
    nwpr_aligned: bool,
    code_lock: Hysteresis,
    phase_lock: Hysteresis,
    last_pld: Option<f64>,
    cn0: Option<f64>,
    cn0_noise_ref: Option<f64>,
    fll_err_avg: f64,
    fll_costas_avg: f64,
    pull_in_fll: PullInFll,
    prev_prompt: Option<(u64, u32, Complex64)>,
    lock_count: u32,
    lock_losses: u32,
    reacquisitions: u32,
    coasted_ms: u64,
    /// The signal-present test a coasting channel resumes on (`lost_windows` in a row).
    coast_resume: Hysteresis,
    reacq_buf: Vec<Complex32>,
    reacq_start: Option<(SampleIndex, f64)>,
    reacq_wait_ms: u64,
    reacq_attempts: u32,
}

impl TrackingChannel {
    /// A channel started from `init`, on its own loops.
    pub fn new(cfg: &ChannelConfig, init: &ChannelInit) -> Result<Self, ChannelError> {
        cfg.validate()?;
        let p = &cfg.pull_in;
        let corr = Correlator::new(
            init.prn,
            &CorrelatorConfig {
                fs_hz: cfg.fs_hz,
                early_offset_chips: p.early_offset_chips,
                coherent_periods: 1,
            },
            init.at,
            init.code_phase_chips,
        )?;
        let lw = cfg.lock_window_ms as usize;
        let mut ch = TrackingChannel {
            cfg: *cfg,
            prn: init.prn,
            corr,
            nco: NcoCommand::carrier_aided(init.doppler_hz, 0.0),
            state: ChannelState::PullIn,
            steering: Steering::Scalar,
            carrier: CarrierLoopFilter::new(
                LoopOrder::Third,
                p.pll_bn_hz,
                p.fll_bn_hz,
                init.doppler_hz,
            ),
            code: CodeLoopFilter::new(LoopOrder::Second, p.dll_bn_hz),
            carrier_residual_hz: 0.0,
            ms_in_state: 0,
            bitsync: BitSync::default(),
            prompt_history: VecDeque::with_capacity(PROMPT_HISTORY_PERIODS),
            bit_residue: None,
            bit_sum: 0.0,
            bit_start: None,
            bit_periods: 0,
            noise_ref: NoiseReferenceCn0::new(lw, 1e-3, 0.05),
            pld: PhaseLockDetector::new(lw),
            pld_sum: Complex64::new(0.0, 0.0),
            pld_periods: 0,
            carrier_lock: CarrierLock::Normal,
            weak_ms: 0,
            signal: SignalLevel::Normal,
            weak_aligned: false,
            pull_in_doppler_hz: init.doppler_hz,
            m2m4: M2m4::new(cfg.cn0_window_ms as usize, 1e-3),
            nwpr: Nwpr::new(20, (cfg.cn0_window_ms / 20) as usize, 1e-3),
            nwpr_aligned: false,
            code_lock: Hysteresis::new(1, cfg.lost_windows, true),
            phase_lock: Hysteresis::new(2, 3, false),
            last_pld: None,
            cn0: None,
            cn0_noise_ref: None,
            fll_err_avg: 0.0,
            fll_costas_avg: 0.0,
            pull_in_fll: PullInFll::Wide,
            prev_prompt: None,
            lock_count: 0,
            lock_losses: 0,
            reacquisitions: 0,
            coasted_ms: 0,
            coast_resume: Hysteresis::new(cfg.lost_windows, 1, false),
            reacq_buf: Vec::new(),
            reacq_start: None,
            reacq_wait_ms: 0,
            reacq_attempts: 0,
        };
        ch.set_phase(ChannelState::PullIn);
        Ok(ch)
    }

    pub fn prn(&self) -> Prn {
        self.prn
    }
    pub fn state(&self) -> ChannelState {
        self.state
    }
    /// The NCO command applied to the next samples.
    pub fn nco(&self) -> NcoCommand {
        self.nco
    }
    /// What drives the NCOs.
    pub fn steering(&self) -> Steering {
        self.steering
    }
    /// The settings family in use.
    pub fn signal_level(&self) -> SignalLevel {
        self.signal
    }
    /// The correlator (exact NCO phases, period count, next sample).
    pub fn correlator(&self) -> &Correlator {
        &self.corr
    }
    /// The bit-start residue (code periods mod 20), once bit sync is declared.
    pub fn bit_residue(&self) -> Option<u32> {
        self.bit_residue
    }
    /// Latest reported C/N0, dB-Hz.
    pub fn cn0_dbhz(&self) -> Option<f64> {
        self.cn0
    }
    /// Noise-reference C/N0 of the last lock window (the signal-present test), dB-Hz.
    pub fn cn0_noise_ref_dbhz(&self) -> Option<f64> {
        self.cn0_noise_ref
    }
    /// Re-lock count (increments whenever carrier continuity is lost and regained).
    pub fn lock_count(&self) -> u32 {
        self.lock_count
    }
    /// Losses of the signal-present test so far (to `Lost` or `Coasting`).
    pub fn lock_losses(&self) -> u32 {
        self.lock_losses
    }
    /// Narrow re-acquisitions that found the signal again.
    pub fn reacquisitions(&self) -> u32 {
        self.reacquisitions
    }
    /// Time spent coasting (steered, signal absent) since the channel started, ms.
    pub fn coasted_ms(&self) -> u64 {
        self.coasted_ms
    }
    /// True while the carrier phase is continuous and usable (phase lock, not lost).
    pub fn phase_locked(&self) -> bool {
        self.phase_lock.get()
            && matches!(self.state, ChannelState::Tracking | ChannelState::BitSynced)
    }

    /// Prompt sign changes the bit synchroniser has counted (data transitions and noise).
    pub fn bit_sync_transitions(&self) -> u32 {
        self.bitsync.transitions()
    }

    /// Stop the channel for good (the receiver drops it: a cross-correlation image, a
    /// channel that never reached bit sync, or one released for a healthier satellite).
    pub fn stop(&mut self) {
        self.set_phase(ChannelState::Idle);
        self.prompt_history.clear();
    }

    /// Apply an external filter's command from the next sample on. A channel on its own loops
    /// enters the vector loop only when bit-synchronised and phase-locked; its carrier loop
    /// then carries on as the residual PLL on top of the aid.
    pub fn steer(&mut self, cmd: VectorCommand) -> Result<(), SteerError> {
        if !(cmd.code_rate_hz.is_finite()
            && cmd.code_rate_hz > 0.0
            && cmd.carrier_aid_hz.is_finite())
        {
            return Err(SteerError::BadCommand);
        }
        if self.steering == Steering::Scalar {
            if self.state != ChannelState::BitSynced || !self.phase_locked() {
                return Err(SteerError::NotReady {
                    state: self.state,
                    phase_locked: self.phase_locked(),
                });
            }
            let f = self.carrier.frequency_hz();
            self.carrier.reset(f - cmd.carrier_aid_hz);
            self.carrier_residual_hz = self.nco.carrier_freq_hz - cmd.carrier_aid_hz;
        }
        self.steering = Steering::Vector(cmd);
        self.nco = NcoCommand {
            code_rate_hz: cmd.code_rate_hz,
            carrier_freq_hz: cmd.carrier_aid_hz + self.carrier_residual_hz,
        };
        Ok(())
    }

    /// Hand a steered channel back to its own loops (sustained loss, or the filter stops): the
    /// carrier loop takes the full frequency again; a coasting channel starts the scalar
    /// re-acquisition.
    pub fn release(&mut self) {
        if self.steering == Steering::Scalar {
            return;
        }
        self.steering = Steering::Scalar;
        self.carrier.reset(self.nco.carrier_freq_hz);
        self.nco = NcoCommand::carrier_aided(self.nco.carrier_freq_hz, 0.0);
        self.code = CodeLoopFilter::new(LoopOrder::Second, self.code.bn_hz);
        if self.state == ChannelState::Coasting {
            self.start_reacq();
        } else if self.carrier_lock == CarrierLock::Weak {
            self.set_phase(ChannelState::PullIn);
        }
    }

    fn set_phase(&mut self, state: ChannelState) {
        let s = match state {
            ChannelState::PullIn => self.cfg.pull_in,
            ChannelState::Tracking => self.cfg.track,
            ChannelState::BitSynced => self.cfg.narrow,
            _ => {
                self.state = state;
                self.ms_in_state = 0;
                self.carrier_lock = CarrierLock::Normal;
                self.weak_ms = 0;
                return;
            }
        };
        self.carrier_lock = CarrierLock::Normal;
        self.weak_ms = 0;
        self.carrier.set_bandwidths(s.pll_bn_hz, s.fll_bn_hz);
        self.code.set_bandwidth(s.dll_bn_hz);
        let weak_signal = self.signal == SignalLevel::Weak && state != ChannelState::BitSynced;
        if weak_signal {
            // Weak signal: narrow PLL on longer integrations, Costas FLL while pulling in.
            let fll_bn_hz = if state == ChannelState::PullIn {
                self.cfg.fll_narrow_bn_hz
            } else {
                0.0
            };
            self.pull_in_fll = PullInFll::Narrow;
            self.carrier
                .set_bandwidths(self.cfg.narrow.pll_bn_hz, fll_bn_hz);
            self.carrier.fll_order = LoopOrder::Second;
            self.code.order = if state == ChannelState::PullIn {
                LoopOrder::First
            } else {
                LoopOrder::Second
            };
        } else if state == ChannelState::PullIn {
            // Restart point of a later weak-signal pull-in: the frequency of the last sound
            // lock (bit-aligned narrow tracking, or 1 ms tracking of a strong signal), else
            // the acquisition's. A 1 ms lock declared on a weak signal may sit on a noise- or
            // false-lock frequency (seen 190 Hz off at 30 dB-Hz), so it does not count.
            let sound = self.state == ChannelState::BitSynced
                || (self.state == ChannelState::Tracking && self.signal == SignalLevel::Normal);
            if sound {
                self.pull_in_doppler_hz = self.carrier.frequency_hz();
            }
            // Wide pull-in: first-order FLL alone; the PLL joins when the FLL hands over.
            self.pull_in_fll = PullInFll::Wide;
            self.fll_err_avg = 0.0;
            self.fll_costas_avg = 0.0;
            self.carrier.set_bandwidths(0.0, s.fll_bn_hz);
            self.carrier.fll_order = LoopOrder::First;
            // First-order code loop while pulling in (carrier aiding removes the dynamics;
            // no integrator to wind up and overshoot on a large initial error).
            self.code.order = LoopOrder::First;
        } else {
            self.carrier.fll_order = LoopOrder::Second;
            self.code.order = LoopOrder::Second;
        }
        // Settings were validated in `new`, so these cannot fail.
        let _ = self.corr.set_early_offset_chips(s.early_offset_chips);
        let align = self.bit_residue.unwrap_or(0) as u64;
        self.weak_aligned = self.bit_residue.is_some();
        let n = if state == ChannelState::BitSynced {
            s.coherent_ms
        } else if weak_signal {
            self.cfg.weak_pull_in_coherent_ms
        } else {
            1
        };
        let _ = self.corr.set_integration(n, align);
        self.state = state;
        self.ms_in_state = 0;
    }

    /// Integrate through `block` with the current steering: after every integration the
    /// measurement is formed and the steering produces the next command; appends epochs and
    /// bits to `out`.
    pub fn process(&mut self, block: &SampleBlock, out: &mut ChannelOutput) {
        if self.state == ChannelState::Idle {
            return;
        }
        if self.state == ChannelState::Lost {
            self.collect_reacq(block);
        }
        while let Some(c) = self.corr.integrate(block, &self.nco) {
            let nco_used = self.nco;
            let e = self.on_integration(&c, nco_used, out);
            out.epochs.push(e);
            if self.state == ChannelState::Lost {
                self.collect_reacq(block);
            }
        }
    }

    fn collect_reacq(&mut self, block: &SampleBlock) {
        if self.reacq_wait_ms > 0 {
            return;
        }
        let need = (self.cfg.fs_hz * 1e-3) as usize * self.cfg.reacq.integrate_ms as usize;
        let next = self.corr.next_sample();
        if self.reacq_start.is_none() {
            if next < block.start || next >= block.end() {
                return;
            }
            self.reacq_buf.clear();
            self.reacq_buf.reserve(need);
            self.reacq_start = Some((next, self.corr.code().phase_chips()));
        }
        let Some((start, phase)) = self.reacq_start else {
            return;
        };
        let have = self.reacq_buf.len() as u64;
        let from = start + have;
        if from < block.start || from >= block.end() {
            if from < block.start {
                self.reacq_start = None;
            }
            return;
        }
        let i0 = (from.0 - block.start.0) as usize;
        let take = (need - self.reacq_buf.len()).min(block.samples.len() - i0);
        self.reacq_buf
            .extend_from_slice(&block.samples[i0..i0 + take]);
        if self.reacq_buf.len() < need {
            return;
        }
        let hit = local_search(
            self.prn,
            self.cfg.fs_hz,
            &self.reacq_buf,
            phase,
            self.carrier.frequency_hz(),
            &self.cfg.reacq,
        );
        self.reacq_start = None;
        self.reacq_attempts += 1;
        if hit.ratio >= self.cfg.reacq.threshold_ratio {
            let old_rate = self.nco.code_rate_hz;
            let new = NcoCommand::carrier_aided(hit.doppler_hz, 0.0);
            let dt = (self.corr.next_sample().0 - start.0) as f64 / self.cfg.fs_hz;
            self.corr
                .shift_code_chips(hit.code_offset_chips + (new.code_rate_hz - old_rate) * dt);
            self.carrier.reset(hit.doppler_hz);
            self.code = CodeLoopFilter::new(LoopOrder::Second, self.cfg.pull_in.dll_bn_hz);
            self.nco = new;
            self.code_lock.set(true);
            self.phase_lock.set(false);
            self.lock_count += 1;
            self.reacquisitions += 1;
            self.reacq_attempts = 0;
            self.set_phase(ChannelState::PullIn);
        } else if self.reacq_attempts >= self.cfg.reacq.max_attempts {
            self.set_phase(ChannelState::Idle);
        } else {
            self.reacq_wait_ms = self.cfg.reacq.interval_ms as u64;
        }
    }

    /// One integration: measurement, state machine, steering; returns its record.
    fn on_integration(
        &mut self,
        c: &Correlations,
        nco_used: NcoCommand,
        out: &mut ChannelOutput,
    ) -> TrackingEpoch {
        let t_s = c.samples as f64 / self.cfg.fs_hz;
        let periods = c.periods.max(1);
        let noise_per_period = c.noise.norm_sqr() / periods as f64;
        if let Some(weak) = self.measure_periods(c, noise_per_period, out) {
            self.switch_signal_level(weak);
        }
        if c.complete {
            self.update_phase_lock(c, noise_per_period);
            if self.carrier_lock == CarrierLock::Weak {
                self.weak_ms += c.periods as u64;
            }
            if self.state == ChannelState::Coasting {
                self.coasted_ms += c.periods as u64;
            }
        }
        let d = self.discriminate(c, t_s);
        self.fll_handover();
        self.step_state();
        if c.complete {
            self.close_loops(&d, t_s);
        }
        self.record(c, nco_used, &d, t_s)
    }

    /// The per-code-period measurements of one integration: the signal-present test, C/N0,
    /// bit sync and the bits. Returns a requested change of the signal level.
    fn measure_periods(
        &mut self,
        c: &Correlations,
        noise_per_period: f64,
        out: &mut ChannelOutput,
    ) -> Option<bool> {
        let mut switch_weak = None;
        for k in 0..c.periods as usize {
            let z = c.prompt_per_period[k];
            let p = Complex64::new(z.re as f64, z.im as f64);
            let period = c.first_period + k as u64;
            self.ms_in_state += 1;
            self.reacq_wait_ms = self.reacq_wait_ms.saturating_sub(1);
            if !c.complete {
                continue;
            }
            if let Some(v) = self.noise_ref.push(p, noise_per_period) {
                self.cn0_noise_ref = Some(v);
                let present = v >= self.cfg.lock_cn0_dbhz;
                if self.state == ChannelState::Coasting {
                    // Resume only on `lost_windows` passing windows in a row: noise alone
                    // passes one 100 ms window now and then.
                    if self.coast_resume.update(present) {
                        self.code_lock.set(true);
                    }
                } else if !self.vector_lock_test() {
                    self.code_lock.update(present);
                }
                let weak = if self.signal == SignalLevel::Weak {
                    v < self.cfg.weak_cn0_dbhz + WEAK_EXIT_MARGIN_DB
                } else {
                    v < self.cfg.weak_cn0_dbhz
                };
                let switchable = match self.state {
                    ChannelState::PullIn => weak,
                    ChannelState::Tracking => true,
                    _ => false,
                };
                if weak != (self.signal == SignalLevel::Weak) && switchable && present {
                    switch_weak = Some(weak);
                }
            }
            if matches!(self.state, ChannelState::Lost | ChannelState::Coasting) {
                continue;
            }
            if self.bit_residue.is_none() {
                self.pre_bit_sync_period(c, k, period, p, out);
            } else {
                self.bit_synced_period(c, k, period, p, out);
            }
        }
        switch_weak
    }

    /// A code period before bit sync: M2M4 C/N0, the prompt history, the bit-sync histogram
    /// (and the replay of the history into bits when it decides).
    fn pre_bit_sync_period(
        &mut self,
        c: &Correlations,
        k: usize,
        period: u64,
        p: Complex64,
        out: &mut ChannelOutput,
    ) {
        if let Some(m) = self.m2m4.push(p) {
            self.cn0 = Some(m);
        }
        let sample = period_start(c, k);
        self.record_prompt(period, sample, p.re);
        let freq_locked = self.state == ChannelState::Tracking
            || (self.state == ChannelState::PullIn && self.pull_in_fll == PullInFll::Narrow);
        if freq_locked {
            let coherent = self.phase_locked();
            if let Some(r) = self.bitsync.push(period, p, coherent) {
                self.bit_residue = Some(r);
                self.replay_bits(r, out);
            }
        }
    }

    /// A code period after bit sync: NWPR C/N0 over whole bits and the bit accumulation.
    fn bit_synced_period(
        &mut self,
        c: &Correlations,
        k: usize,
        period: u64,
        p: Complex64,
        out: &mut ChannelOutput,
    ) {
        let r = self.bit_residue.unwrap_or(0) as u64;
        let at_edge = (period + 20 - r % 20) % 20 == 0;
        if at_edge {
            self.nwpr_aligned = true;
            self.nwpr.align();
        }
        if self.nwpr_aligned {
            let w = self.nwpr.push_window(p);
            if let Cn0Window::Estimate(m) = w {
                self.cn0 = Some(m);
            }
            if self.vector_lock_test() {
                match w {
                    Cn0Window::Estimate(m) => {
                        self.code_lock.update(m >= self.cfg.vector_lock_cn0_dbhz);
                    }
                    Cn0Window::NoSignal => {
                        self.code_lock.update(false);
                    }
                    Cn0Window::NoNoise => {
                        self.code_lock.update(true);
                    }
                    Cn0Window::Pending => {}
                }
            }
        }
        if at_edge {
            if let Some((bp, bs)) = self.bit_start {
                let timed = self.phase_locked() || self.carrier_lock == CarrierLock::Weak;
                if self.bit_periods == CODE_PERIODS_PER_BIT && timed {
                    out.bits.push(HardBit {
                        sample: bs,
                        period: bp,
                        bit: self.bit_sum < 0.0,
                        soft: self.bit_sum,
                    });
                }
            }
            self.bit_start = Some((period, period_start(c, k)));
            self.bit_sum = 0.0;
            self.bit_periods = 0;
        }
        self.bit_sum += p.re;
        self.bit_periods += 1;
    }

    /// Whether the signal-present test is the steered one (NWPR against
    /// `vector_lock_cn0_dbhz`) rather than the 1 ms noise-reference test: while a navigation
    /// filter steers a bit-synchronised channel. A coasting channel resumes on the
    /// noise-reference test.
    fn vector_lock_test(&self) -> bool {
        self.steering != Steering::Scalar && self.state == ChannelState::BitSynced
    }

    /// Switch to (or from) the weak-signal settings.
    fn switch_signal_level(&mut self, weak: bool) {
        self.signal = if weak {
            SignalLevel::Weak
        } else {
            SignalLevel::Normal
        };
        if self.state == ChannelState::PullIn && weak {
            // The 1 ms FLL (wide or narrow) only added noise at this C/N0, and a 5 ms
            // Costas FLL started far off can settle on its false lock at +-1/(2T) =
            // +-100 Hz (seen at 30 dB-Hz): restart from the pull-in's Doppler.
            self.carrier.reset(self.pull_in_doppler_hz);
        }
        self.set_phase(self.state);
    }

    /// The phase-lock detector over coherent sums of `pld_coherent_ms` (whole data bits after
    /// bit sync).
    fn update_phase_lock(&mut self, c: &Correlations, noise_per_period: f64) {
        let noise_1ms = self.noise_ref.noise_power().unwrap_or(noise_per_period);
        let (block, r) = match self.bit_residue {
            Some(r) => (CODE_PERIODS_PER_BIT as u64, r as u64),
            None => (self.cfg.pld_coherent_ms as u64, 0),
        };
        for k in 0..c.periods as usize {
            let z = c.prompt_per_period[k];
            self.pld_sum += Complex64::new(z.re as f64, z.im as f64);
            self.pld_periods += 1;
            let next = c.first_period + k as u64 + 1;
            if (next + CODE_PERIODS_PER_BIT as u64 - r) % block == 0 {
                let n = self.pld_periods;
                let sum = std::mem::replace(&mut self.pld_sum, Complex64::new(0.0, 0.0));
                self.pld_periods = 0;
                if let Some(v) = self.pld.push(sum, noise_1ms * n as f64, n as usize) {
                    self.last_pld = Some(v);
                    self.phase_lock.update(v >= self.cfg.pld_threshold);
                }
            }
        }
    }

    /// The discriminator outputs of integration `c` (and the FLL's running averages).
    fn discriminate(&mut self, c: &Correlations, t_s: f64) -> Discriminators {
        let pll_cycles = disc::costas_atan(c.prompt) / std::f64::consts::TAU;
        let (fll_wide_err, fll_costas_err) = match self.prev_prompt {
            Some((end, n, q)) if c.complete && end == c.first_period && n == c.periods => (
                disc::fll_atan2(q, c.prompt, t_s),
                disc::fll_costas_atan(q, c.prompt, t_s),
            ),
            _ => (0.0, 0.0),
        };
        // A data-bit flip between the two integrations turns the wide reading into the error
        // plus or minus 1/(2T) (wrapped), always away from the error's sign: taken as it is,
        // one flip moved a 2 Hz handover error 12 Hz off. A wide reading that far from the
        // running average is read by the data-insensitive discriminator instead (the same
        // value for errors within 1/(4T), which the acquisition's handover is).
        let flip_suspected = (fll_wide_err - self.fll_err_avg).abs() > WIDE_FLL_FLIP_FRACTION / t_s;
        let fll_hz = if self.pull_in_fll == PullInFll::Wide && !flip_suspected {
            fll_wide_err
        } else {
            fll_costas_err
        };
        // The data-insensitive discriminator's average decides the hand-over: the wide one is
        // biased near zero by data edges (a flip reads as +-1/(2T)).
        self.fll_costas_avg += 0.05 * (fll_costas_err - self.fll_costas_avg);
        self.prev_prompt = Some((c.first_period + c.periods as u64, c.periods, c.prompt));
        let dll_chips = disc::dll_eml_envelope(c.early, c.late, c.early_offset_chips);
        self.fll_err_avg += 0.05 * (fll_hz - self.fll_err_avg);
        Discriminators {
            pll_cycles,
            fll_hz,
            dll_chips,
        }
    }

    /// The wide FLL hands over to the FLL-assisted PLL once the frequency error is small.
    fn fll_handover(&mut self) {
        if self.state == ChannelState::PullIn
            && self.pull_in_fll == PullInFll::Wide
            && self.ms_in_state >= 30
            && self.fll_err_avg.abs() < 4.0 * self.cfg.fll_wide_exit_hz
            && self.fll_costas_avg.abs() < self.cfg.fll_wide_exit_hz
        {
            self.pull_in_fll = PullInFll::Narrow;
            self.carrier
                .set_bandwidths(self.cfg.pull_in.pll_bn_hz, self.cfg.fll_narrow_bn_hz);
            self.carrier.fll_order = LoopOrder::Second;
            let f = self.carrier.frequency_hz();
            self.carrier.reset(f);
        }
    }

    /// The state machine after an integration (see the module doc).
    fn step_state(&mut self) {
        let steered = self.steering != Steering::Scalar;
        match self.state {
            ChannelState::PullIn | ChannelState::Tracking | ChannelState::BitSynced => {
                if !self.code_lock.get() {
                    if steered {
                        self.enter_coasting();
                    } else {
                        self.enter_lost();
                    }
                } else if self.state == ChannelState::PullIn {
                    self.step_pull_in();
                } else if !self.phase_lock.get() {
                    let weak_lock_allowed = self.state == ChannelState::BitSynced
                        && (steered || self.weak_ms < self.cfg.weak_lock_max_ms as u64);
                    if weak_lock_allowed {
                        // Weak lock: the signal is present and the bits are timed; the PLD
                        // dips below its threshold when the phase error (thermal plus
                        // oscillator noise, some 15 degrees rms at 30 dB-Hz) makes an
                        // excursion. The loop carries on unchanged and bits keep flowing (the
                        // frame decoder's parity catches any that a slip corrupts). A steered
                        // channel never falls back to the scalar pull-in.
                        self.carrier_lock = CarrierLock::Weak;
                    } else if !steered {
                        self.set_phase(ChannelState::PullIn);
                    }
                } else if self.carrier_lock == CarrierLock::Weak {
                    // Phase lock regained: the carrier phase may have slipped meanwhile.
                    self.carrier_lock = CarrierLock::Normal;
                    self.weak_ms = 0;
                    self.lock_count += 1;
                } else if self.state == ChannelState::Tracking
                    && self.bit_residue.is_some()
                    && self.ms_in_state >= self.cfg.min_track_before_narrow_ms as u64
                {
                    self.set_phase(ChannelState::BitSynced);
                }
            }
            ChannelState::Coasting if self.code_lock.get() => {
                // The signal is back: the code never left the filter's prediction and the bit
                // edges are where they were; only the carrier phase must re-lock.
                self.set_phase(ChannelState::BitSynced);
                self.carrier_lock = CarrierLock::Weak;
                self.lock_count += 1;
            }
            _ => {}
        }
    }

    /// The pull-in's transitions: to `Tracking` (or straight to narrow when bit-aligned) on
    /// phase lock, or to the bit-aligned weak-signal pull-in when bit sync came first.
    fn step_pull_in(&mut self) {
        if self.ms_in_state >= self.cfg.min_pull_in_ms as u64 && self.phase_lock.get() {
            let next = if self.bit_residue.is_some() && self.corr.coherent_periods() > 1 {
                ChannelState::BitSynced
            } else {
                ChannelState::Tracking
            };
            self.set_phase(next);
        } else if self.pull_in_fll == PullInFll::Narrow
            && self.bit_residue.is_some()
            && (self.corr.coherent_periods() == 1 || !self.weak_aligned)
        {
            // Weak signal: FLL-locked bit sync came first; pull the PLL in with bit-aligned
            // coherent integration (narrow PLL, Costas FLL on consecutive integrations).
            let n = self.cfg.narrow;
            let r = self.bit_residue.unwrap_or(0) as u64;
            let _ = self
                .corr
                .set_integration(self.cfg.weak_pull_in_coherent_ms, r);
            self.weak_aligned = true;
            self.carrier
                .set_bandwidths(n.pll_bn_hz, self.cfg.fll_narrow_bn_hz);
        }
    }

    /// Steering: the loops close on the discriminators (frozen while lost or coasting: the
    /// NCOs then coast at the last frequency, or follow the external command).
    fn close_loops(&mut self, d: &Discriminators, t_s: f64) {
        if !matches!(
            self.state,
            ChannelState::PullIn | ChannelState::Tracking | ChannelState::BitSynced
        ) {
            return;
        }
        let fll_in = if self.carrier.fll_bn_hz > 0.0 {
            d.fll_hz
        } else {
            0.0
        };
        let f = self.carrier.update(d.pll_cycles, fll_in, t_s);
        match self.steering {
            Steering::Scalar => {
                let dc = self.code.update(d.dll_chips, t_s);
                self.nco = NcoCommand::carrier_aided(f, dc);
            }
            Steering::Vector(cmd) => {
                // Without phase lock below the scalar signal-present level the residual PLL
                // would only wander on noise: the carrier then follows the filter's Doppler
                // (the VFLL) with the residual held, and the PLL runs again (to re-lock) once
                // the C/N0 is back above that level.
                let hold = self.carrier_lock == CarrierLock::Weak
                    && self.cn0.map_or(true, |c| c < self.cfg.lock_cn0_dbhz);
                let f = if hold {
                    self.carrier.reset(self.carrier_residual_hz);
                    self.carrier_residual_hz
                } else {
                    f
                };
                self.carrier_residual_hz = f;
                self.nco = NcoCommand {
                    code_rate_hz: cmd.code_rate_hz,
                    carrier_freq_hz: cmd.carrier_aid_hz + f,
                };
            }
        }
    }

    /// The measurement record of integration `c`.
    fn record(
        &self,
        c: &Correlations,
        nco_used: NcoCommand,
        d: &Discriminators,
        t_s: f64,
    ) -> TrackingEpoch {
        let noise = self
            .cn0
            .or(self.cn0_noise_ref)
            .map(|cn0| DiscriminatorNoise::at(cn0, t_s, c.early_offset_chips));
        TrackingEpoch {
            prn: self.prn,
            start: c.start,
            samples: c.samples,
            prompt_i: c.prompt.re,
            prompt_q: c.prompt.im,
            early_power: c.early.norm_sqr(),
            late_power: c.late.norm_sqr(),
            code_rate_hz: nco_used.code_rate_hz,
            carrier_freq_hz: nco_used.carrier_freq_hz,
            code_phase_chips: self.corr.code().phase_chips(),
            code_periods: self.corr.code().periods(),
            carrier_phase_cycles: c.end_carrier_phase_cycles,
            pll_error_cycles: d.pll_cycles,
            fll_error_hz: d.fll_hz,
            dll_error_chips: d.dll_chips,
            pll_var_cycles2: noise.map(|n| n.pll_var_cycles2),
            fll_var_hz2: noise.map(|n| n.fll_var_hz2),
            dll_var_chips2: noise.map(|n| n.dll_var_chips2),
            cn0_dbhz: self.cn0,
            cn0_noise_ref_dbhz: self.cn0_noise_ref,
            pld: self.last_pld,
            phase_lock: self.phase_lock.get(),
            freq_lock: self.fll_err_avg.abs() < 10.0 && self.code_lock.get(),
            code_lock: self.code_lock.get(),
            bit_sync: self.bit_residue.is_some(),
            state: self.state,
            lock_count: self.lock_count,
        }
    }

    /// Keep a phase-locked prompt for the replay at bit sync; a prompt without phase lock
    /// (or after a gap) breaks the run, so the history holds one continuous lock.
    fn record_prompt(&mut self, period: u64, sample: SampleIndex, prompt_i: f64) {
        let contiguous = match self.prompt_history.back() {
            Some(r) => r.period + 1 == period,
            None => true,
        };
        if !self.phase_locked() || !contiguous {
            self.prompt_history.clear();
            if !self.phase_locked() {
                return;
            }
        }
        if self.prompt_history.len() == PROMPT_HISTORY_PERIODS {
            self.prompt_history.pop_front();
        }
        self.prompt_history.push_back(PromptRecord {
            period,
            sample,
            prompt_i,
        });
    }

    /// Bit sync just decided on residue `r`: demodulate the whole bits held in the prompt
    /// history (all phase-locked and contiguous) into `out`, and carry the bit in progress on
    /// into the live bit accumulation.
    fn replay_bits(&mut self, r: u32, out: &mut ChannelOutput) {
        let per_bit = CODE_PERIODS_PER_BIT as u64;
        let mut current: Option<(u64, SampleIndex, f64, u32)> = None;
        for rec in self.prompt_history.drain(..) {
            if (rec.period + per_bit - r as u64 % per_bit) % per_bit == 0 {
                if let Some((bp, bs, sum, n)) = current {
                    if n == CODE_PERIODS_PER_BIT {
                        out.bits.push(HardBit {
                            sample: bs,
                            period: bp,
                            bit: sum < 0.0,
                            soft: sum,
                        });
                    }
                }
                current = Some((rec.period, rec.sample, 0.0, 0));
            }
            if let Some((_, _, sum, n)) = current.as_mut() {
                *sum += rec.prompt_i;
                *n += 1;
            }
        }
        if let Some((bp, bs, sum, n)) = current {
            self.bit_start = Some((bp, bs));
            self.bit_sum = sum;
            self.bit_periods = n;
        }
    }

    fn enter_lost(&mut self) {
        self.lock_losses += 1;
        self.start_reacq();
    }

    /// `Lost`: the NCOs coast at the last frequency and the narrow re-acquisition starts.
    fn start_reacq(&mut self) {
        self.set_phase(ChannelState::Lost);
        self.signal = SignalLevel::Normal;
        let _ = self.corr.set_integration(1, 0);
        self.phase_lock.set(false);
        self.bit_start = None;
        self.nwpr_aligned = false;
        self.nwpr.reset();
        self.cn0 = None;
        self.reacq_wait_ms = 0;
        self.reacq_start = None;
        self.reacq_attempts = 0;
    }

    /// A steered channel lost the signal: keep the bit-aligned integration and follow the
    /// commands; no bits and no C/N0 until the signal is present again.
    fn enter_coasting(&mut self) {
        self.lock_losses += 1;
        self.coast_resume = Hysteresis::new(self.cfg.lost_windows, 1, false);
        self.set_phase(ChannelState::Coasting);
        self.phase_lock.set(false);
        self.bit_start = None;
        self.nwpr_aligned = false;
        self.nwpr.reset();
        self.cn0 = None;
    }
}

/// First sample of period `k` of integration `c` (interpolated within the integration).
fn period_start(c: &Correlations, k: usize) -> SampleIndex {
    if k == 0 {
        c.start
    } else {
        c.start + (c.samples * k as u64) / c.periods.max(1) as u64
    }
}
