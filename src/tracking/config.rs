//! Channel settings: loop bandwidths, spacing and integration of each channel phase, lock and
//! C/N0 windows, thresholds and the narrow re-acquisition, with their documented defaults.
//!
//! Inputs: the sample rate. Outputs: a validated [`ChannelConfig`]. Units: Hz, chips, ms,
//! dB-Hz. References: Kaplan & Hegarty, 3rd ed., ch. 8 (loop bandwidths, Bn T below 1; lock
//! detectors); IS-GPS-200 20.3.2 (20 code periods per data bit).

use crate::dsp::{CorrelatorConfig, CorrelatorError};
use crate::signal::CODE_PERIODS_PER_BIT;
use crate::tracking::reacq::ReacqConfig;
use serde::Serialize;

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
    /// Signal-present threshold of a bit-synchronised channel steered by a navigation filter,
    /// on the reported (NWPR, `cn0_window_ms`) C/N0, dB-Hz (20). The filter carries code and
    /// frequency, so the channel only has to tell signal from noise: NWPR over 500 ms of
    /// whole bits (25 bits of 3 dB SNR at 20 dB-Hz) does that far below the 1 ms
    /// noise-reference test's 25 dB-Hz.
    pub vector_lock_cn0_dbhz: f64,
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
            vector_lock_cn0_dbhz: 20.0,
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
