//! One tracking channel: correlator + scalar loops + lock/C/N0 + bit sync + state machine.
//!
//! Inputs: an acquisition result ([`ChannelInit`]: sample, code phase, Doppler) and sample
//! blocks in order. Outputs: one [`TrackingEpoch`] per integration and [`HardBit`]s (with the
//! sample at which each bit starts) for the LNAV frame decoder.
//! Units: chips, chips/s, cycles, Hz, dB-Hz; times as [`SampleIndex`].
//! References: Kaplan & Hegarty, 3rd ed., chapter 8 (FLL-assisted PLL pull-in, carrier-aided
//! DLL, lock detectors, bit synchronisation); IS-GPS-200 20.3.2 (bit timing).
//!
//! States: `PullIn` (first a wide first-order FLL alone, then the 3rd-order Costas PLL with a
//! narrow 2nd-order FLL assist, 1st-order DLL, 1 ms; if bit sync comes first, as for weak
//! signals, the pull-in continues with bit-aligned 5 ms integrations) -> `Tracking` (PLL
//! only, 1 ms, bit sync histogram running) -> `BitSynced` (coherent integration up to 20 ms
//! aligned to bit edges, narrow bandwidths and spacing) ; `Lost` when the signal-present
//! test fails (NCOs coast at the last frequency while a narrow local search runs every
//! `reacq.interval_ms`) -> `PullIn` on a hit ; `Idle` after too many failed attempts.
//!
//! Weak signals (noise-reference C/N0 below `weak_cn0_dbhz`, e.g. 30 dB-Hz where a 1 ms
//! prompt has an SNR of 0 dB): `PullIn` restarts from its initial Doppler with 5 ms
//! integrations, the narrow PLL and the Costas FLL, and `Tracking` keeps the 5 ms
//! integrations, so the carrier stays phase-locked while the bit-sync histogram fills from
//! the 1 ms prompts. The phase-lock detector always works on 10 ms sums (whole bits after bit
//! sync), and in `BitSynced` a phase-lock failure first becomes a "weak lock" (loops and bits
//! carry on, carrier phase flagged) for `weak_lock_max_ms` before the pull-in restarts.
//!
//! Bit sync late in a lock (data without transitions at first, or a weak signal) loses no
//! data: the phase-locked 1 ms prompts since lock are kept (up to 12 s) and, once the edge is
//! known, demodulated into bits at once, ahead of the live ones.
//!
//! The loops are separate from the correlator: [`TrackingChannel::integrate`] takes any
//! [`NcoCommand`] (vector / ultra-tight steering), and [`TrackingChannel::process`] is the
//! scalar-loop driver that produces the command from the discriminators.

use crate::dsp::{
    Correlations, Correlator, CorrelatorConfig, CorrelatorError, NcoCommand, SampleBlock,
};
use crate::signal::{Prn, CODE_PERIODS_PER_BIT};
use crate::tracking::bitsync::BitSync;
use crate::tracking::cn0::{M2m4, NoiseReferenceCn0, Nwpr};
use crate::tracking::discriminators as disc;
use crate::tracking::lock::{Hysteresis, PhaseLockDetector};
use crate::tracking::loop_filter::{CarrierLoopFilter, CodeLoopFilter, LoopOrder};
use crate::tracking::reacq::{local_search, ReacqConfig};
use crate::units::SampleIndex;
use num_complex::{Complex32, Complex64};
use std::collections::VecDeque;

use serde::Serialize;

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

/// Loop bandwidths, spacing and integration of one channel phase.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LoopSettings {
    /// PLL noise bandwidth, Hz.
    pub pll_bn_hz: f64,
    /// FLL-assist noise bandwidth, Hz (0: no FLL).
    pub fll_bn_hz: f64,
    /// DLL noise bandwidth, Hz.
    pub dll_bn_hz: f64,
    /// Early-prompt offset, chips.
    pub early_offset_chips: f64,
    /// Coherent integration, ms (code periods).
    pub coherent_ms: u32,
}

/// Channel settings (defaults documented per field).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChannelConfig {
    /// Sample rate, Hz.
    pub fs_hz: f64,
    /// Pull-in: PLL 18 Hz + wide FLL 6 Hz, DLL 3 Hz, 0.5 chip, 1 ms.
    pub pull_in: LoopSettings,
    /// After phase lock: PLL 15 Hz, DLL 2 Hz, 0.5 chip, 1 ms.
    pub track: LoopSettings,
    /// After bit sync: PLL 10 Hz, DLL 0.5 Hz, 0.2 chip, 20 ms (Bn T = 0.2).
    pub narrow: LoopSettings,
    /// FLL-assist bandwidth once the wide FLL has converged, Hz (4).
    pub fll_narrow_bn_hz: f64,
    /// The wide FLL (consecutive 1 ms prompts, atan2, range +-500 Hz; a data edge between
    /// the two prompts gives an outlier, harmless while the error is large) hands over to the
    /// narrow one (Costas atan, data-insensitive, range +-250 Hz) when the smoothed Costas
    /// frequency error is below this and the smoothed wide one below four times this, Hz (15).
    pub fll_wide_exit_hz: f64,
    /// Coherent integration of the weak-signal pull-in (bit sync found before phase lock), ms
    /// (5: the Costas FLL's false-lock points are +-1/(2T) = +-100 Hz away, far outside the
    /// narrow FLL's residual error; 20 ms would put them at +-25 Hz).
    pub weak_pull_in_coherent_ms: u32,
    /// Below this noise-reference C/N0 the channel uses its weak-signal settings, dB-Hz (34;
    /// left again above it plus 4 dB, in `Tracking` only). At 30 dB-Hz a 1 ms prompt has an
    /// SNR of 0 dB: the 1 ms atan2 FLL then wanders by some 30 Hz rms (uniform discriminator
    /// output over +-500 Hz through a 6 Hz loop) and the 1 ms Costas PLL slips. The weak
    /// settings pull in and track with `weak_pull_in_coherent_ms` integrations (not yet
    /// aligned to bits: a data transition inside one costs amplitude, not phase), the narrow
    /// PLL and the Costas FLL, restarting from the Doppler the pull-in began with, and keep
    /// feeding the bit synchroniser from the 1 ms prompts.
    pub weak_cn0_dbhz: f64,
    /// Minimum pull-in duration before phase lock is accepted, ms (200).
    pub min_pull_in_ms: u32,
    /// Time in `Tracking` before the narrow settings apply (lets the wide DLL converge), ms
    /// (500).
    pub min_track_before_narrow_ms: u32,
    /// Lock-test window, ms (100).
    pub lock_window_ms: u32,
    /// Coherent sums the phase-lock detector is formed from before bit sync, ms (10; after
    /// bit sync it uses whole bits, 20 ms aligned to the edges). Van Dierendonck's NBD/NBP
    /// is a ratio of narrow-band sums: its spread over a window of total energy E falls with
    /// the SNR of each sum, sqrt(8 / N) / SNR for N sums, so at 30 dB-Hz a 100 ms window of
    /// 1 ms sums spreads by 0.14 (and the noise correction of 1 ms sums is as large as the
    /// signal), of 10 ms sums by 0.045, of 20 ms sums by 0.03. A sum that straddles a data
    /// transition loses amplitude, not phase, so the ratio stays unbiased.
    pub pld_coherent_ms: u32,
    /// After bit sync, a phase-lock failure keeps the loops and the bit-aligned integration
    /// running ("weak lock": bits are still emitted, so the frame decoder's bit count stays
    /// continuous; the carrier phase is flagged as not locked) for up to this long before
    /// falling back to the pull-in, ms (2000).
    pub weak_lock_max_ms: u32,
    /// Signal-present threshold on the noise-reference C/N0, dB-Hz (25).
    pub lock_cn0_dbhz: f64,
    /// Consecutive failing windows that declare loss of lock (3).
    pub lost_windows: u32,
    /// Phase-lock threshold on the noise-corrected cos 2 phi (0.6).
    pub pld_threshold: f64,
    /// Window of the reported C/N0 estimators (M2M4 before bit sync, NWPR after), ms (500).
    pub cn0_window_ms: u32,
    /// Narrow re-acquisition.
    pub reacq: ReacqConfig,
}

impl ChannelConfig {
    /// Defaults at sample rate `fs_hz`.
    pub fn new(fs_hz: f64) -> Self {
        ChannelConfig {
            fs_hz,
            pull_in: LoopSettings {
                pll_bn_hz: 18.0,
                fll_bn_hz: 6.0,
                dll_bn_hz: 3.0,
                early_offset_chips: 0.5,
                coherent_ms: 1,
            },
            track: LoopSettings {
                pll_bn_hz: 15.0,
                fll_bn_hz: 0.0,
                dll_bn_hz: 2.0,
                early_offset_chips: 0.5,
                coherent_ms: 1,
            },
            narrow: LoopSettings {
                pll_bn_hz: 15.0,
                fll_bn_hz: 0.0,
                dll_bn_hz: 0.5,
                early_offset_chips: 0.2,
                coherent_ms: 10,
            },
            fll_narrow_bn_hz: 4.0,
            fll_wide_exit_hz: 15.0,
            weak_pull_in_coherent_ms: 5,
            weak_cn0_dbhz: 34.0,
            min_pull_in_ms: 200,
            min_track_before_narrow_ms: 500,
            lock_window_ms: 100,
            pld_coherent_ms: 10,
            weak_lock_max_ms: 2000,
            lock_cn0_dbhz: 25.0,
            lost_windows: 3,
            pld_threshold: 0.6,
            cn0_window_ms: 500,
            reacq: ReacqConfig::default(),
        }
    }

    /// Check the settings.
    pub fn validate(&self) -> Result<(), ChannelError> {
        for s in [&self.pull_in, &self.track, &self.narrow] {
            CorrelatorConfig {
                fs_hz: self.fs_hz,
                early_offset_chips: s.early_offset_chips,
                coherent_periods: s.coherent_ms,
            }
            .validate()?;
            if CODE_PERIODS_PER_BIT % s.coherent_ms != 0 {
                return Err(ChannelError::CoherentNotDivisor {
                    coherent_ms: s.coherent_ms,
                });
            }
            if !(s.pll_bn_hz >= 0.0 && s.fll_bn_hz >= 0.0 && s.dll_bn_hz > 0.0) {
                return Err(ChannelError::Bandwidth);
            }
        }
        for ms in [self.weak_pull_in_coherent_ms, self.pld_coherent_ms] {
            if ms == 0 || CODE_PERIODS_PER_BIT % ms != 0 {
                return Err(ChannelError::CoherentNotDivisor { coherent_ms: ms });
            }
        }
        if self.pull_in.coherent_ms != 1 || self.track.coherent_ms != 1 {
            return Err(ChannelError::CoherentNotDivisor {
                coherent_ms: self.pull_in.coherent_ms.max(self.track.coherent_ms),
            });
        }
        if self.lock_window_ms < 20 || self.lock_window_ms % 20 != 0 || self.cn0_window_ms % 20 != 0
        {
            return Err(ChannelError::Window {
                window_ms: self.lock_window_ms,
            });
        }
        Ok(())
    }
}

/// Invalid channel settings.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum ChannelError {
    /// A correlator setting is out of range.
    #[error(transparent)]
    Correlator(#[from] CorrelatorError),
    /// Coherent integration must divide a data bit (1, 2, 4, 5, 10, 20 ms; 1 ms before bit
    /// sync).
    #[error(
        "coherent integration {coherent_ms} ms: expected 1, 2, 4, 5, 10 or 20 (1 before bit sync)"
    )]
    CoherentNotDivisor { coherent_ms: u32 },
    /// Bandwidths must be non-negative (DLL positive).
    #[error("loop bandwidths must be >= 0 Hz (DLL > 0 Hz)")]
    Bandwidth,
    /// Windows must be multiples of 20 ms.
    #[error("lock window {window_ms} ms: expected a multiple of 20 ms")]
    Window { window_ms: u32 },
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

/// Channel state.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum ChannelState {
    PullIn,
    Tracking,
    BitSynced,
    Lost,
    Idle,
}

/// Per-integration record.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TrackingEpoch {
    pub prn: Prn,
    /// First sample integrated.
    pub start: SampleIndex,
    /// Samples integrated.
    pub samples: u64,
    pub prompt_i: f64,
    pub prompt_q: f64,
    pub early_power: f64,
    pub late_power: f64,
    /// NCO settings used for this integration.
    pub code_rate_hz: f64,
    pub carrier_freq_hz: f64,
    /// Code phase at the end of the integration (chips in the period) and period count.
    pub code_phase_chips: f64,
    pub code_periods: u64,
    /// Total carrier NCO phase at the end, cycles (grows with Doppler).
    pub carrier_phase_cycles: f64,
    /// Discriminator outputs.
    pub pll_error_cycles: f64,
    pub fll_error_hz: f64,
    pub dll_error_chips: f64,
    /// Reported C/N0 (M2M4 before bit sync, NWPR after), dB-Hz.
    pub cn0_dbhz: Option<f64>,
    /// Noise-reference C/N0 of the last lock window (the signal-present test), dB-Hz.
    pub cn0_noise_ref_dbhz: Option<f64>,
    /// Noise-corrected phase-lock indicator (cos 2 phi) of the last window.
    pub pld: Option<f64>,
    pub phase_lock: bool,
    pub freq_lock: bool,
    pub code_lock: bool,
    pub bit_sync: bool,
    pub state: ChannelState,
    /// Increments at every re-lock (cycle-slip / LLI marker).
    pub lock_count: u32,
}

/// A demodulated data bit.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct HardBit {
    /// First sample of the bit (a code epoch).
    pub sample: SampleIndex,
    /// Global code-period index of the bit's first period.
    pub period: u64,
    /// Bit value (sign of the prompt I sum; true = negative). Costas leaves the polarity
    /// ambiguous: the frame decoder resolves it from the preamble.
    pub bit: bool,
    /// Soft value (prompt I sum over the bit, input units).
    pub soft: f64,
}

/// What [`TrackingChannel::process`] produced for a block (caller-owned, reused).
#[derive(Debug, Clone, Default)]
pub struct ChannelOutput {
    pub epochs: Vec<TrackingEpoch>,
    pub bits: Vec<HardBit>,
}

impl ChannelOutput {
    /// Empty both lists (keeping their capacity).
    pub fn clear(&mut self) {
        self.epochs.clear();
        self.bits.clear();
    }
}

/// One tracking channel (see the module doc).
#[derive(Debug, Clone)]
pub struct TrackingChannel {
    cfg: ChannelConfig,
    prn: Prn,
    corr: Correlator,
    nco: NcoCommand,
    state: ChannelState,
    carrier: CarrierLoopFilter,
    code: CodeLoopFilter,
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
    weak: bool,
    weak_ms: u64,
    weak_signal: bool,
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
    fll_wide: bool,
    prev_prompt: Option<(u64, u32, Complex64)>,
    lock_count: u32,
    reacq_buf: Vec<Complex32>,
    reacq_start: Option<(SampleIndex, f64)>,
    reacq_wait_ms: u64,
    reacq_attempts: u32,
}

impl TrackingChannel {
    /// A channel started from `init`.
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
        Ok(TrackingChannel {
            cfg: *cfg,
            prn: init.prn,
            corr,
            nco: NcoCommand::carrier_aided(init.doppler_hz, 0.0),
            state: ChannelState::PullIn,
            carrier: CarrierLoopFilter::new(
                LoopOrder::Third,
                p.pll_bn_hz,
                p.fll_bn_hz,
                init.doppler_hz,
            ),
            code: CodeLoopFilter::new(LoopOrder::Second, p.dll_bn_hz),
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
            weak: false,
            weak_ms: 0,
            weak_signal: false,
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
            fll_wide: true,
            prev_prompt: None,
            lock_count: 0,
            reacq_buf: Vec::new(),
            reacq_start: None,
            reacq_wait_ms: 0,
            reacq_attempts: 0,
        })
        .map(|mut ch: TrackingChannel| {
            ch.set_phase(ChannelState::PullIn);
            ch
        })
    }

    pub fn prn(&self) -> Prn {
        self.prn
    }
    pub fn state(&self) -> ChannelState {
        self.state
    }
    /// The NCO command the loops will apply next.
    pub fn nco(&self) -> NcoCommand {
        self.nco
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
    /// Re-lock count (increments whenever carrier continuity is lost and regained).
    pub fn lock_count(&self) -> u32 {
        self.lock_count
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

    /// The correlator seam: integrate with an externally chosen command (vector/ultra-tight
    /// modes). Returns a completed integration, or `None` when the block is used up.
    pub fn integrate(&mut self, block: &SampleBlock, nco: &NcoCommand) -> Option<Correlations> {
        self.corr.integrate(block, nco)
    }

    fn set_phase(&mut self, state: ChannelState) {
        let s = match state {
            ChannelState::PullIn => self.cfg.pull_in,
            ChannelState::Tracking => self.cfg.track,
            ChannelState::BitSynced => self.cfg.narrow,
            _ => {
                self.state = state;
                self.ms_in_state = 0;
                self.weak = false;
                self.weak_ms = 0;
                return;
            }
        };
        self.weak = false;
        self.weak_ms = 0;
        self.carrier.set_bandwidths(s.pll_bn_hz, s.fll_bn_hz);
        self.code.set_bandwidth(s.dll_bn_hz);
        let weak_signal = self.weak_signal && state != ChannelState::BitSynced;
        if weak_signal {
            // Weak signal: narrow PLL on longer integrations, Costas FLL while pulling in.
            let fll_bn_hz = if state == ChannelState::PullIn {
                self.cfg.fll_narrow_bn_hz
            } else {
                0.0
            };
            self.fll_wide = false;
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
                || (self.state == ChannelState::Tracking && !self.weak_signal);
            if sound {
                self.pull_in_doppler_hz = self.carrier.frequency_hz();
            }
            // Wide pull-in: first-order FLL alone; the PLL joins when the FLL hands over.
            self.fll_wide = true;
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

    /// Scalar-loop driver: integrate through `block`, close the loops after every
    /// integration, and append epochs and bits to `out`.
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
            self.reacq_attempts = 0;
            self.set_phase(ChannelState::PullIn);
        } else if self.reacq_attempts >= self.cfg.reacq.max_attempts {
            self.set_phase(ChannelState::Idle);
        } else {
            self.reacq_wait_ms = self.cfg.reacq.interval_ms as u64;
        }
    }

    fn on_integration(
        &mut self,
        c: &Correlations,
        nco_used: NcoCommand,
        out: &mut ChannelOutput,
    ) -> TrackingEpoch {
        let t_s = c.samples as f64 / self.cfg.fs_hz;
        let periods = c.periods.max(1);
        let noise_per_period = c.noise.norm_sqr() / periods as f64;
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
                self.code_lock.update(present);
                let weak = if self.weak_signal {
                    v < self.cfg.weak_cn0_dbhz + WEAK_EXIT_MARGIN_DB
                } else {
                    v < self.cfg.weak_cn0_dbhz
                };
                let switchable = match self.state {
                    ChannelState::PullIn => weak,
                    ChannelState::Tracking => true,
                    _ => false,
                };
                if weak != self.weak_signal && switchable && present {
                    switch_weak = Some(weak);
                }
            }
            if self.state == ChannelState::Lost {
                continue;
            }
            if self.bit_residue.is_none() {
                if let Some(m) = self.m2m4.push(p) {
                    self.cn0 = Some(m);
                }
                let sample = period_start(c, k);
                self.record_prompt(period, sample, p.re);
                let freq_locked = self.state == ChannelState::Tracking
                    || (self.state == ChannelState::PullIn && !self.fll_wide);
                if freq_locked {
                    let coherent = self.phase_locked();
                    if let Some(r) = self.bitsync.push(period, p, coherent) {
                        self.bit_residue = Some(r);
                        self.replay_bits(r, out);
                    }
                }
            } else {
                let r = self.bit_residue.unwrap_or(0) as u64;
                let at_edge = (period + 20 - r % 20) % 20 == 0;
                if at_edge {
                    self.nwpr_aligned = true;
                    self.nwpr.align();
                }
                if self.nwpr_aligned {
                    if let Some(m) = self.nwpr.push(p) {
                        self.cn0 = Some(m);
                    }
                }
                if at_edge {
                    if let Some((bp, bs)) = self.bit_start {
                        let timed = self.phase_locked() || self.weak;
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
        }
        if let Some(weak) = switch_weak {
            self.weak_signal = weak;
            if self.state == ChannelState::PullIn && weak {
                // The 1 ms FLL (wide or narrow) only added noise at this C/N0, and a 5 ms
                // Costas FLL started far off can settle on its false lock at +-1/(2T) =
                // +-100 Hz (seen at 30 dB-Hz): restart from the pull-in's Doppler.
                self.carrier.reset(self.pull_in_doppler_hz);
            }
            self.set_phase(self.state);
        }
        if c.complete {
            // Phase-lock detector over coherent sums of `pld_coherent_ms` (whole data bits
            // after bit sync).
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
            if self.weak {
                self.weak_ms += c.periods as u64;
            }
        }
        // Discriminators.
        let pll_err = disc::costas_atan(c.prompt) / std::f64::consts::TAU;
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
        let fll_err = if self.fll_wide && !flip_suspected {
            fll_wide_err
        } else {
            fll_costas_err
        };
        // The data-insensitive discriminator's average decides the hand-over: the wide one is
        // biased near zero by data edges (a flip reads as +-1/(2T)).
        self.fll_costas_avg += 0.05 * (fll_costas_err - self.fll_costas_avg);
        self.prev_prompt = Some((c.first_period + c.periods as u64, c.periods, c.prompt));
        let d = c.early_offset_chips;
        let dll_err = disc::dll_eml_envelope(c.early, c.late, d);
        self.fll_err_avg += 0.05 * (fll_err - self.fll_err_avg);
        if self.state == ChannelState::PullIn
            && self.fll_wide
            && self.ms_in_state >= 30
            && self.fll_err_avg.abs() < 4.0 * self.cfg.fll_wide_exit_hz
            && self.fll_costas_avg.abs() < self.cfg.fll_wide_exit_hz
        {
            self.fll_wide = false;
            self.carrier
                .set_bandwidths(self.cfg.pull_in.pll_bn_hz, self.cfg.fll_narrow_bn_hz);
            self.carrier.fll_order = LoopOrder::Second;
            let f = self.carrier.frequency_hz();
            self.carrier.reset(f);
        }
        // State machine.
        match self.state {
            ChannelState::PullIn | ChannelState::Tracking | ChannelState::BitSynced => {
                if !self.code_lock.get() {
                    self.enter_lost();
                } else if self.state == ChannelState::PullIn {
                    if self.ms_in_state >= self.cfg.min_pull_in_ms as u64 && self.phase_lock.get() {
                        // The bit-aligned pull-in goes straight to narrow.
                        let next = if self.bit_residue.is_some() && self.corr.coherent_periods() > 1
                        {
                            ChannelState::BitSynced
                        } else {
                            ChannelState::Tracking
                        };
                        self.set_phase(next);
                    } else if !self.fll_wide
                        && self.bit_residue.is_some()
                        && (self.corr.coherent_periods() == 1 || !self.weak_aligned)
                    {
                        // Weak signal: FLL-locked bit sync came first; pull the PLL in with
                        // bit-aligned coherent integration (narrow PLL, Costas FLL on
                        // consecutive integrations).
                        let n = self.cfg.narrow;
                        let r = self.bit_residue.unwrap_or(0) as u64;
                        let _ = self
                            .corr
                            .set_integration(self.cfg.weak_pull_in_coherent_ms, r);
                        self.weak_aligned = true;
                        self.carrier
                            .set_bandwidths(n.pll_bn_hz, self.cfg.fll_narrow_bn_hz);
                    }
                } else if !self.phase_lock.get() {
                    if self.state == ChannelState::BitSynced
                        && self.weak_ms < self.cfg.weak_lock_max_ms as u64
                    {
                        // Weak lock: the signal is present and the bits are timed; the PLD
                        // dips below its threshold when the phase error (thermal plus
                        // oscillator noise, some 15 degrees rms at 30 dB-Hz) makes an
                        // excursion. The loop carries on unchanged and bits keep flowing (the
                        // frame decoder's parity catches any that a slip corrupts).
                        self.weak = true;
                    } else {
                        self.set_phase(ChannelState::PullIn);
                    }
                } else if self.weak {
                    // Phase lock regained: the carrier phase may have slipped meanwhile.
                    self.weak = false;
                    self.weak_ms = 0;
                    self.lock_count += 1;
                } else if self.state == ChannelState::Tracking
                    && self.bit_residue.is_some()
                    && self.ms_in_state >= self.cfg.min_track_before_narrow_ms as u64
                {
                    self.set_phase(ChannelState::BitSynced);
                }
            }
            _ => {}
        }
        // Loops (frozen while lost: NCOs coast at the last frequency).
        if c.complete
            && matches!(
                self.state,
                ChannelState::PullIn | ChannelState::Tracking | ChannelState::BitSynced
            )
        {
            let fll_in = if self.carrier.fll_bn_hz > 0.0 {
                fll_err
            } else {
                0.0
            };
            let f = self.carrier.update(pll_err, fll_in, t_s);
            let dc = self.code.update(dll_err, t_s);
            self.nco = NcoCommand::carrier_aided(f, dc);
        }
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
            pll_error_cycles: pll_err,
            fll_error_hz: fll_err,
            dll_error_chips: dll_err,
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
        self.set_phase(ChannelState::Lost);
        self.weak_signal = false;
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
}

/// First sample of period `k` of integration `c` (interpolated within the integration).
fn period_start(c: &Correlations, k: usize) -> SampleIndex {
    if k == 0 {
        c.start
    } else {
        c.start + (c.samples * k as u64) / c.periods.max(1) as u64
    }
}
