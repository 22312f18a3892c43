//! What a channel measures at each integration: discriminator outputs with their noise
//! variances, C/N0, lock indicators, bit sync and the channel's state ([`TrackingEpoch`]),
//! and the demodulated data bits ([`HardBit`]).
//!
//! Inputs: one integration's correlations and the channel's C/N0 estimate. Outputs: the
//! per-integration record that both steerings (the scalar loops, or an external navigation
//! filter) and the receiver's bookkeeping read. Units: chips, cycles, Hz, dB-Hz; variances
//! in the square of the discriminator's unit; times as [`SampleIndex`].
//! References: Kaplan & Hegarty, *Understanding GPS/GNSS*, 3rd ed. (2017), section 8.6
//! (thermal-noise tracking errors: Costas PLL, FLL and noncoherent early-minus-late DLL);
//! the variance of one discriminator output is the loop's variance divided by 2 Bn T.

use super::config::LoopSettings;
use crate::signal::Prn;
use crate::units::SampleIndex;
use serde::Serialize;
use std::f64::consts::TAU;

/// Channel state.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum ChannelState {
    /// FLL then FLL-assisted PLL pull-in (scalar loops).
    PullIn,
    /// Phase-locked 1 ms tracking, bit sync pending.
    Tracking,
    /// Bit-aligned coherent integration.
    BitSynced,
    /// Signal-present test failed; the NCOs coast while a narrow search runs (scalar loops).
    Lost,
    /// Signal-present test failed while an external filter steers the channel: the NCOs follow
    /// the filter's commands, no search runs, and tracking resumes as soon as the signal is
    /// present again.
    Coasting,
    /// Stopped.
    Idle,
}

/// Per-integration record: the channel's measurement.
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
    /// Discriminator outputs: carrier phase error (Costas), cycles; frequency error, Hz
    /// (received minus NCO); code error, chips (received code phase minus the replica's: a
    /// positive error means the signal is ahead of the replica).
    pub pll_error_cycles: f64,
    pub fll_error_hz: f64,
    pub dll_error_chips: f64,
    /// Thermal-noise variance of each discriminator output at the C/N0 below (None until a
    /// C/N0 is known), cycles^2, Hz^2, chips^2.
    pub pll_var_cycles2: Option<f64>,
    pub fll_var_hz2: Option<f64>,
    pub dll_var_chips2: Option<f64>,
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

impl TrackingEpoch {
    /// The sample after the last one integrated (the measurement's time tag).
    pub fn end(&self) -> SampleIndex {
        self.start + self.samples
    }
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

/// What a channel produced for a block (caller-owned, reused).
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

/// Thermal-noise variances of one integration's discriminator outputs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DiscriminatorNoise {
    /// Costas phase discriminator, cycles^2.
    pub pll_var_cycles2: f64,
    /// Frequency discriminator (phase change between consecutive integrations), Hz^2.
    pub fll_var_hz2: f64,
    /// Normalised early-minus-late envelope discriminator, chips^2.
    pub dll_var_chips2: f64,
}

impl DiscriminatorNoise {
    /// At C/N0 `cn0_dbhz`, integration `t_s` and early-prompt offset `offset_chips`
    /// (early-late spacing `D = 2 offset`), Kaplan & Hegarty 3rd ed. eqs. 8.31 (Costas PLL),
    /// 8.39 (FLL) and 8.46 (noncoherent DLL), each divided by `2 Bn T` to give one output:
    /// - PLL: `1/(2 T c) (1 + 1/(2 T c))` rad^2;
    /// - FLL: twice that (a phase difference), over `(2 pi T)^2`;
    /// - DLL: `D/(4 T c) (1 + 2/((2 - D) T c))` chips^2, where `c` is C/N0 in Hz.
    pub fn at(cn0_dbhz: f64, t_s: f64, offset_chips: f64) -> DiscriminatorNoise {
        let c = 10f64.powf(cn0_dbhz / 10.0);
        let tc = t_s * c;
        let phase_rad2 = 1.0 / (2.0 * tc) * (1.0 + 1.0 / (2.0 * tc));
        let d = (2.0 * offset_chips).clamp(1e-3, 1.999);
        DiscriminatorNoise {
            pll_var_cycles2: phase_rad2 / (TAU * TAU),
            fll_var_hz2: 2.0 * phase_rad2 / (TAU * t_s).powi(2),
            dll_var_chips2: d / (4.0 * tc) * (1.0 + 2.0 / ((2.0 - d) * tc)),
        }
    }
}

/// Thermal-noise error of a DLL's code-phase estimate (the pseudorange's tracking noise):
/// Kaplan & Hegarty 3rd ed. eq. 8.46 for the loop (one discriminator output's variance times
/// `2 Bn T`), and its correlation time. A loop of noise bandwidth `Bn` leaves an error that is
/// close to a first-order Gauss-Markov process of time constant `1 / (4 Bn)` (the first-order
/// loop's, `Bn = K / 4`), so pseudoranges sampled faster than that are not independent.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CodeTrackingNoise {
    /// Variance of the code-phase error, chips^2.
    pub var_chips2: f64,
    /// Correlation time of the error, s.
    pub correlation_s: f64,
}

impl CodeTrackingNoise {
    /// At C/N0 `cn0_dbhz` with the loop settings `s` (DLL bandwidth, early offset, coherent
    /// integration).
    pub fn at(cn0_dbhz: f64, s: &LoopSettings) -> CodeTrackingNoise {
        let t_s = f64::from(s.coherent_ms.max(1)) * 1e-3;
        let bn = s.dll_bn_hz.max(1e-3);
        let one = DiscriminatorNoise::at(cn0_dbhz, t_s, s.early_offset_chips);
        CodeTrackingNoise {
            var_chips2: one.dll_var_chips2 * 2.0 * bn * t_s,
            correlation_s: 1.0 / (4.0 * bn),
        }
    }

    /// Variance of white noise, sampled every `interval_s`, that carries the information of
    /// this correlated error sampled at that interval: `var (1 + r) / (1 - r)`, `r =
    /// exp(-interval / tau)` (the long-run variance of the mean of a first-order Gauss-Markov
    /// sequence equals that of white samples of this variance). For a filter that takes each
    /// sample as independent. `var` and the result are in the same unit.
    pub fn white_equivalent(var: f64, correlation_s: f64, interval_s: f64) -> f64 {
        if !(correlation_s > 0.0 && interval_s > 0.0) {
            return var;
        }
        let r = (-interval_s / correlation_s).exp();
        var * (1.0 + r) / (1.0 - r)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// At 45 dB-Hz, 20 ms, 0.5 chip offset (1 chip spacing): the DLL output's sigma is
    /// sqrt(1/(4 * 632.5) (1 + 2/632.5)) = 0.0199 chips; the PLL's sqrt(1/1265) / 2 pi = 0.0045
    /// cycles. Halving the C/N0 (3 dB) doubles each variance at high C/N0.
    #[test]
    fn variances_follow_the_thermal_noise_formulas() {
        let n = DiscriminatorNoise::at(45.0, 0.02, 0.5);
        assert!((n.dll_var_chips2.sqrt() - 0.019_91).abs() < 1e-4, "{n:?}");
        assert!((n.pll_var_cycles2.sqrt() - 0.004_476).abs() < 1e-5, "{n:?}");
        let m = DiscriminatorNoise::at(45.0 - 10.0 * 2f64.log10(), 0.02, 0.5);
        assert!((m.dll_var_chips2 / n.dll_var_chips2 - 2.0).abs() < 0.01);
        assert!((m.fll_var_hz2 / n.fll_var_hz2 - 2.0).abs() < 0.01);
    }

    /// The narrow settings (0.5 Hz, 0.2 chip offset, 10 ms) at 45 dB-Hz: sqrt(Bn D / (2 c)
    /// (1 + 2 / (T c (2 - D)))) = 0.00178 chips (0.52 m), correlated over 0.5 s; sampled at
    /// 10 Hz that weighs as white noise of about 10 times the variance.
    #[test]
    fn code_tracking_noise_of_the_narrow_loop() {
        let s = LoopSettings {
            pll_bn_hz: 15.0,
            fll_bn_hz: 0.0,
            dll_bn_hz: 0.5,
            early_offset_chips: 0.2,
            coherent_ms: 10,
        };
        let n = CodeTrackingNoise::at(45.0, &s);
        let c = 10f64.powf(4.5);
        let want = 0.5 * 0.4 / (2.0 * c) * (1.0 + 2.0 / (0.01 * c * 1.6));
        assert!((n.var_chips2 / want - 1.0).abs() < 1e-12, "{n:?}");
        assert!((n.var_chips2.sqrt() - 0.001_78).abs() < 1e-5);
        assert_eq!(n.correlation_s, 0.5);
        let w = CodeTrackingNoise::white_equivalent(1.0, 0.5, 0.1);
        assert!((w - 1.0 / (0.1f64).tanh()).abs() < 1e-9 && (w - 10.03).abs() < 0.01);
        assert_eq!(CodeTrackingNoise::white_equivalent(2.0, 0.5, 0.0), 2.0);
    }
}
