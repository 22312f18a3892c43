//! One channel's correlator: carrier and code NCOs, E/P/L/noise taps, integration over the
//! channel's own code periods with partial sums carried across sample blocks.
//!
//! Inputs: [`SampleBlock`]s (complex baseband stamped with the [`SampleIndex`] of their first
//! sample) in increasing order, and an [`NcoCommand`] per call. Outputs: one
//! [`Correlations`] per integration (1 to 20 code periods, aligned to a chosen code-period
//! residue, e.g. the data-bit edge after bit synchronisation).
//! Units: chips, chips/s, cycles, Hz; correlation sums in input sample units.
//! References: Kaplan & Hegarty, 3rd ed., section 8.3 (correlators); IS-GPS-200 3.2.1.3
//! (C/A code period); 20.3.2 (20 code periods per data bit).
//!
//! The early-prompt offset is quantised to whole samples (`tap`), so the actual offset is
//! `tap * code_rate / fs` chips (0.5 chip at 4 MHz gives 2 samples = 0.511 chip; 0.2 chip
//! gives 1 sample = 0.256 chip); [`Correlations::early_offset_chips`] reports it. The noise
//! tap correlates with the same code about half a period away, at an offset where the C/A
//! autocorrelation is -1/1023 (-60 dB; [`noise_offset_chips`]), a signal-free reference for
//! noise power.

use crate::dsp::kernel::{self, CodeWindows, KernelIsa, SegmentSums};
use crate::dsp::nco::{CarrierNco, CodeNco, CODE_PERIOD_Q48};
use crate::signal::{ca_code, Prn, CA_CHIP_RATE_HZ, CA_CODE_LENGTH};
use crate::units::SampleIndex;
use num_complex::{Complex32, Complex64};

/// Longest coherent integration, code periods (one data bit, IS-GPS-200 20.3.2).
pub const MAX_COHERENT_PERIODS: usize = 20;
/// Where the search for the noise-tap code offset starts, chips (half a period away).
pub const NOISE_OFFSET_START_CHIPS: usize = 511;

/// The noise tap's code offset for `prn`: the first offset at or after 511 chips where the
/// C/A autocorrelation is -1/1023 (-60 dB), so the tap holds no signal at any C/N0.
pub fn noise_offset_chips(prn: Prn) -> usize {
    let code = ca_code(prn);
    (NOISE_OFFSET_START_CHIPS..NOISE_OFFSET_START_CHIPS + CA_CODE_LENGTH)
        .map(|o| o % CA_CODE_LENGTH)
        .find(|&o| {
            let r: i32 = (0..CA_CODE_LENGTH)
                .map(|i| code[i] as i32 * code[(i + o) % CA_CODE_LENGTH] as i32)
                .sum();
            r == -1
        })
        .unwrap_or(NOISE_OFFSET_START_CHIPS)
}

/// Samples handed to a correlator: `samples[0]` is sample `start`.
#[derive(Debug, Clone, Copy)]
pub struct SampleBlock<'a> {
    pub start: SampleIndex,
    pub samples: &'a [Complex32],
}

impl<'a> SampleBlock<'a> {
    /// The sample index one past the last sample.
    pub fn end(&self) -> SampleIndex {
        self.start + self.samples.len() as u64
    }
}

/// What drives the NCOs for the next samples: from the scalar loops or an external filter.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NcoCommand {
    /// Code rate, chips/s (nominal 1.023e6 plus code Doppler).
    pub code_rate_hz: f64,
    /// Carrier frequency at baseband, Hz (the Doppler for a zero-IF input).
    pub carrier_freq_hz: f64,
}

impl NcoCommand {
    /// A carrier-aided command: code rate = chip rate * (1 + Doppler / L1) + correction.
    pub fn carrier_aided(carrier_freq_hz: f64, code_correction_hz: f64) -> Self {
        NcoCommand {
            code_rate_hz: CA_CHIP_RATE_HZ * (1.0 + carrier_freq_hz / crate::signal::L1_HZ)
                + code_correction_hz,
            carrier_freq_hz,
        }
    }
}

/// Correlator settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CorrelatorConfig {
    /// Sample rate, Hz.
    pub fs_hz: f64,
    /// Early-prompt (= prompt-late) offset wanted, chips; quantised to whole samples, >= 1.
    pub early_offset_chips: f64,
    /// Coherent integration, code periods (1..=20).
    pub coherent_periods: u32,
}

impl Default for CorrelatorConfig {
    fn default() -> Self {
        CorrelatorConfig {
            fs_hz: 4e6,
            early_offset_chips: 0.5,
            coherent_periods: 1,
        }
    }
}

/// Invalid correlator settings.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum CorrelatorError {
    /// The sample rate cannot carry the C/A code (needs > 1.023 MHz... 100 MHz).
    #[error("sample rate {fs_hz} Hz: expected 1.1e6 to 1e8 Hz for GPS L1 C/A")]
    SampleRate { fs_hz: f64 },
    /// The early-prompt offset is outside 0.05..1.5 chips.
    #[error("early-prompt offset {chips} chips: expected 0.05 to 1.5 chips")]
    Spacing { chips: f64 },
    /// The coherent integration is outside 1..=20 code periods.
    #[error("coherent integration {periods} code periods: expected 1 to 20")]
    Coherent { periods: u32 },
}

impl CorrelatorConfig {
    /// Check the settings.
    pub fn validate(&self) -> Result<(), CorrelatorError> {
        if !(1.1e6..=1e8).contains(&self.fs_hz) {
            return Err(CorrelatorError::SampleRate { fs_hz: self.fs_hz });
        }
        if !(0.05..=1.5).contains(&self.early_offset_chips) {
            return Err(CorrelatorError::Spacing {
                chips: self.early_offset_chips,
            });
        }
        if !(1..=MAX_COHERENT_PERIODS as u32).contains(&self.coherent_periods) {
            return Err(CorrelatorError::Coherent {
                periods: self.coherent_periods,
            });
        }
        Ok(())
    }
}

/// One integration's outputs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Correlations {
    pub early: Complex64,
    pub prompt: Complex64,
    pub late: Complex64,
    pub noise: Complex64,
    /// Prompt over the first and second half of the integration (for an FLL whose two
    /// samples never straddle a data-bit edge).
    pub prompt_halves: [Complex64; 2],
    /// Prompt of each code period (`periods` entries are valid).
    pub prompt_per_period: [Complex32; MAX_COHERENT_PERIODS],
    /// Code periods in this integration (fewer than the configured number for the first,
    /// partial integration and while re-aligning).
    pub periods: u32,
    /// Global count (since the channel started) of the first code period integrated.
    pub first_period: u64,
    /// First sample integrated.
    pub start: SampleIndex,
    /// Samples integrated.
    pub samples: u64,
    /// False for an integration that began inside a code period (the channel's first).
    pub complete: bool,
    /// Actual early-prompt offset, chips.
    pub early_offset_chips: f64,
    /// Total carrier NCO phase at the end of the integration, cycles.
    pub end_carrier_phase_cycles: f64,
}

/// The correlator of one channel (see the module doc).
#[derive(Debug, Clone)]
pub struct Correlator {
    prn: Prn,
    fs_hz: f64,
    isa: KernelIsa,
    tap: usize,
    code_bits: CodeWindows,
    noise_bits: CodeWindows,
    rep: Vec<f32>,
    nrep: Vec<f32>,
    carrier: CarrierNco,
    code: CodeNco,
    next_sample: SampleIndex,
    coherent: u32,
    align: u64,
    acc: Accum,
}

#[derive(Debug, Clone, Copy)]
struct Accum {
    sums: [Complex64; 4],
    first_half: Complex64,
    period_prompt: Complex64,
    per_period: [Complex32; MAX_COHERENT_PERIODS],
    periods: u32,
    expected: u32,
    half_period: u32,
    half_q48: u64,
    start: SampleIndex,
    first_period: u64,
    samples: u64,
    complete: bool,
    half_done: bool,
}

impl Correlator {
    /// A correlator for `prn` whose replica has code phase `code_phase_chips` at sample
    /// `start`, with carrier phase zero there; nothing is integrated before `start`.
    pub fn new(
        prn: Prn,
        config: &CorrelatorConfig,
        start: SampleIndex,
        code_phase_chips: f64,
    ) -> Result<Self, CorrelatorError> {
        config.validate()?;
        let code = CodeNco::new(code_phase_chips);
        let chips = ca_code(prn);
        let cap = (config.fs_hz * 1.2e-3) as usize + 64;
        let mut c = Correlator {
            prn,
            fs_hz: config.fs_hz,
            isa: kernel::detected_isa(),
            tap: 1,
            code_bits: CodeWindows::new(&chips, 0),
            noise_bits: CodeWindows::new(&chips, noise_offset_chips(prn)),
            rep: vec![0.0; cap],
            nrep: vec![0.0; cap],
            carrier: CarrierNco::new(),
            code,
            next_sample: start,
            coherent: config.coherent_periods,
            align: 0,
            acc: Accum {
                sums: [Complex64::new(0.0, 0.0); 4],
                first_half: Complex64::new(0.0, 0.0),
                period_prompt: Complex64::new(0.0, 0.0),
                per_period: [Complex32::new(0.0, 0.0); MAX_COHERENT_PERIODS],
                periods: 0,
                expected: 1,
                half_period: 0,
                half_q48: 0,
                start,
                first_period: 0,
                samples: 0,
                complete: code.phase_q48() == 0,
                half_done: true,
            },
        };
        c.set_early_offset_chips(config.early_offset_chips)?;
        c.acc.expected = c.expected_periods();
        if c.acc.complete {
            c.plan_half();
        }
        Ok(c)
    }

    /// The PRN.
    pub fn prn(&self) -> Prn {
        self.prn
    }

    /// Sample rate, Hz.
    pub fn fs_hz(&self) -> f64 {
        self.fs_hz
    }

    /// Change the early-prompt offset (takes effect at once; quantised to whole samples).
    pub fn set_early_offset_chips(&mut self, chips: f64) -> Result<(), CorrelatorError> {
        if !(0.05..=1.5).contains(&chips) {
            return Err(CorrelatorError::Spacing { chips });
        }
        let samples_per_chip = self.fs_hz / CA_CHIP_RATE_HZ;
        self.tap = ((chips * samples_per_chip).round() as usize).max(1);
        let cap = self.rep.len().max(2 * self.tap + 64);
        self.rep.resize(cap, 0.0);
        self.nrep.resize(cap, 0.0);
        Ok(())
    }

    /// The actual early-prompt offset at the nominal chip rate, chips.
    pub fn early_offset_chips(&self) -> f64 {
        self.tap as f64 * CA_CHIP_RATE_HZ / self.fs_hz
    }

    /// Set the coherent integration (1..=20 periods) and the code-period residue its edges
    /// align to (integrations end where `periods % n == align % n`). Takes effect from the
    /// current integration: it ends early at the next aligned edge if needed.
    pub fn set_integration(&mut self, periods: u32, align: u64) -> Result<(), CorrelatorError> {
        if !(1..=MAX_COHERENT_PERIODS as u32).contains(&periods) {
            return Err(CorrelatorError::Coherent { periods });
        }
        self.coherent = periods;
        self.align = align;
        // An integration not begun yet (the usual case: the loops change the integration right
        // after one ends) is re-planned to end at the new alignment, so the periods up to the
        // first aligned edge form a complete (shorter) integration rather than a partial one
        // whose prompts the channel would drop (losing a data bit at every switch).
        if self.acc.samples == 0 && self.acc.complete {
            self.acc.expected = self.expected_periods();
            self.plan_half();
        }
        Ok(())
    }

    /// Coherent integration, code periods.
    pub fn coherent_periods(&self) -> u32 {
        self.coherent
    }

    /// The next sample this correlator will integrate.
    pub fn next_sample(&self) -> SampleIndex {
        self.next_sample
    }

    /// The carrier NCO (exact phase, frequency).
    pub fn carrier(&self) -> &CarrierNco {
        &self.carrier
    }

    /// The code NCO (exact phase, period count).
    pub fn code(&self) -> &CodeNco {
        &self.code
    }

    /// Shift the replica code phase by `chips` (positive advances the replica).
    pub fn shift_code_chips(&mut self, chips: f64) {
        self.code.shift_chips(chips);
    }

    /// Shift the carrier replica phase by `cycles`.
    pub fn shift_carrier_cycles(&mut self, cycles: f64) {
        self.carrier.shift_cycles(cycles);
    }

    /// Advance the NCOs over `n` samples without integrating (coasting across a gap),
    /// discarding the integration in progress.
    pub fn coast(&mut self, n: u64) {
        self.carrier.advance(n);
        self.code.advance(n);
        self.next_sample = self.next_sample + n;
        self.reset_accum(false);
    }

    fn expected_periods(&self) -> u32 {
        let n = self.coherent as u64;
        let r = (self.code.periods() + n - self.align % n) % n;
        (n - r) as u32
    }

    fn plan_half(&mut self) {
        let total = self.acc.expected as u128 * CODE_PERIOD_Q48 as u128 / 2;
        self.acc.half_period = (total / CODE_PERIOD_Q48 as u128) as u32;
        self.acc.half_q48 = (total % CODE_PERIOD_Q48 as u128) as u64;
        self.acc.half_done = false;
    }

    fn reset_accum(&mut self, complete: bool) {
        let zero = Complex64::new(0.0, 0.0);
        self.acc.sums = [zero; 4];
        self.acc.first_half = zero;
        self.acc.period_prompt = zero;
        self.acc.periods = 0;
        self.acc.samples = 0;
        self.acc.start = self.next_sample;
        self.acc.first_period = self.code.periods();
        self.acc.complete = complete;
        self.acc.expected = self.expected_periods();
        if self.acc.complete {
            self.plan_half();
        } else {
            self.acc.half_done = true;
        }
    }

    fn run_segment(&mut self, x: &[Complex32]) -> SegmentSums {
        let n = x.len();
        let tap = self.tap;
        let step = self.code.step_q48();
        let start = self.code.phase_q48() as i64 - tap as i64 * step as i64;
        kernel::correlate_code(
            self.isa,
            x,
            (&self.code_bits, &self.noise_bits),
            start,
            step,
            tap,
            (self.carrier.phase_u32(), self.carrier.step_u32()),
            (&mut self.rep[..n + 2 * tap], &mut self.nrep[..n + 2 * tap]),
        )
    }

    /// Integrate from the correlator's next sample through `block` with the NCOs set by
    /// `nco`, until an integration completes (returned) or the block is used up (`None`; the
    /// partial sums are kept for the next block). Samples before the next sample are skipped;
    /// a gap between blocks is coasted over (the integration in progress is discarded).
    pub fn integrate(&mut self, block: &SampleBlock, nco: &NcoCommand) -> Option<Correlations> {
        self.carrier.set_frequency(nco.carrier_freq_hz, self.fs_hz);
        self.code.set_rate(nco.code_rate_hz, self.fs_hz);
        if block.end() <= self.next_sample {
            return None;
        }
        if block.start > self.next_sample {
            let gap = block.start.0 - self.next_sample.0;
            self.coast(gap);
        }
        let mut pos = (self.next_sample.0 - block.start.0) as usize;
        let cap = self.rep.len() - 2 * self.tap;
        while pos < block.samples.len() {
            let mut seg = self.code.samples_until(CODE_PERIOD_Q48);
            let in_half = !self.acc.half_done && self.acc.periods == self.acc.half_period;
            if in_half {
                let h = self.code.samples_until(self.acc.half_q48);
                if h == 0 {
                    self.acc.first_half = self.acc.sums[1] + self.acc.period_prompt;
                    self.acc.half_done = true;
                    continue;
                }
                seg = seg.min(h);
            }
            let seg = (seg as usize)
                .min(block.samples.len() - pos)
                .min(cap)
                .max(1);
            let s = self.run_segment(&block.samples[pos..pos + seg]);
            let before = self.code.periods();
            self.carrier.advance(seg as u64);
            self.code.advance(seg as u64);
            pos += seg;
            self.next_sample = self.next_sample + seg as u64;
            self.acc.samples += seg as u64;
            let c = |z: Complex32| Complex64::new(z.re as f64, z.im as f64);
            self.acc.sums[0] += c(s.early);
            self.acc.sums[2] += c(s.late);
            self.acc.sums[3] += c(s.noise);
            self.acc.period_prompt += c(s.prompt);
            if self.code.periods() > before {
                let p = self.acc.period_prompt;
                let i = self.acc.periods as usize;
                if i < MAX_COHERENT_PERIODS {
                    self.acc.per_period[i] = Complex32::new(p.re as f32, p.im as f32);
                }
                self.acc.sums[1] += p;
                self.acc.period_prompt = Complex64::new(0.0, 0.0);
                self.acc.periods += 1;
                let n = self.coherent as u64;
                let aligned = (self.code.periods() + n - self.align % n) % n == 0;
                if aligned || self.acc.periods as usize >= MAX_COHERENT_PERIODS {
                    let out = self.finish();
                    self.reset_accum(true);
                    return Some(out);
                }
            }
        }
        None
    }

    fn finish(&self) -> Correlations {
        let a = &self.acc;
        let first = if a.half_done && a.complete {
            a.first_half
        } else {
            a.sums[1] * 0.5
        };
        Correlations {
            early: a.sums[0],
            prompt: a.sums[1],
            late: a.sums[2],
            noise: a.sums[3],
            prompt_halves: [first, a.sums[1] - first],
            prompt_per_period: a.per_period,
            periods: a.periods,
            first_period: a.first_period,
            start: a.start,
            samples: a.samples,
            complete: a.complete && a.periods == a.expected,
            early_offset_chips: self.early_offset_chips(),
            end_carrier_phase_cycles: self.carrier.phase_cycles(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// A test signal: PRN 7 code at rate/Doppler, plus noise (deterministic).
    fn signal(n: usize, code_phase: f64, doppler: f64, seed: u64) -> Vec<Complex32> {
        let fs = 4e6;
        let code = ca_code(Prn(7));
        let rate = CA_CHIP_RATE_HZ * (1.0 + doppler / crate::signal::L1_HZ);
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        (0..n)
            .map(|k| {
                let t = k as f64 / fs;
                let chip = ((code_phase + rate * t).rem_euclid(1023.0)) as usize;
                let ph = std::f64::consts::TAU * doppler * t + 0.3;
                let a = code[chip] as f64;
                Complex32::new(
                    (a * ph.cos() + rng.gen_range(-2.0..2.0)) as f32,
                    (a * ph.sin() + rng.gen_range(-2.0..2.0)) as f32,
                )
            })
            .collect()
    }

    fn run(x: &[Complex32], splits: &[usize], periods: u32) -> Vec<Correlations> {
        let cfg = CorrelatorConfig {
            coherent_periods: periods,
            ..CorrelatorConfig::default()
        };
        let mut c = Correlator::new(Prn(7), &cfg, SampleIndex(0), 100.0).unwrap();
        let cmd = NcoCommand::carrier_aided(1500.0, 0.0);
        let mut out = Vec::new();
        let mut start = 0usize;
        let mut bounds: Vec<usize> = splits.iter().copied().filter(|&s| s < x.len()).collect();
        bounds.sort_unstable();
        bounds.push(x.len());
        for end in bounds {
            if end <= start {
                continue;
            }
            let b = SampleBlock {
                start: SampleIndex(start as u64),
                samples: &x[start..end],
            };
            while let Some(r) = c.integrate(&b, &cmd) {
                out.push(r);
            }
            start = end;
        }
        out
    }

    #[test]
    fn locked_replica_gives_peak_prompt() {
        let x = signal(40_000, 100.0, 1500.0, 1);
        let out = run(&x, &[], 1);
        assert_eq!(out.len(), 10);
        assert!(!out[0].complete);
        for r in &out[1..] {
            assert!(r.complete);
            assert_eq!(r.periods, 1);
            // About 4000 samples per period, unit amplitude.
            assert!((r.prompt.norm() - 3910.0).abs() < 400.0, "{}", r.prompt);
            let phase = r.prompt.arg();
            assert!((phase - 0.3).abs() < 0.05, "{phase}");
            assert!(r.early.norm() < r.prompt.norm() && r.late.norm() < r.prompt.norm());
            assert!(r.noise.norm() < 0.15 * r.prompt.norm());
        }
    }

    #[test]
    fn alignment_and_halves() {
        let x = signal(120_000, 100.0, 1500.0, 2);
        let cfg = CorrelatorConfig::default();
        let mut c = Correlator::new(Prn(7), &cfg, SampleIndex(0), 100.0).unwrap();
        c.set_integration(10, 3).unwrap();
        let cmd = NcoCommand::carrier_aided(1500.0, 0.0);
        let b = SampleBlock {
            start: SampleIndex(0),
            samples: &x,
        };
        let mut v = Vec::new();
        while let Some(r) = c.integrate(&b, &cmd) {
            v.push(r);
        }
        for r in v.iter().skip(2) {
            assert_eq!(r.periods, 10);
            assert_eq!((r.first_period + r.periods as u64) % 10, 3);
            let h = r.prompt_halves;
            assert!((h[0].norm() - h[1].norm()).abs() < 0.1 * r.prompt.norm());
            let s: Complex64 = r.prompt_per_period[..10]
                .iter()
                .map(|z| Complex64::new(z.re as f64, z.im as f64))
                .sum();
            assert!((s - r.prompt).norm() < 1e-2);
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(24))]
        /// Block-split invariance: the same correlations whatever the block boundaries.
        #[test]
        fn block_split_invariance(splits in proptest::collection::vec(0usize..24_000, 0..12),
                                  periods in 1u32..6) {
            let x = signal(24_000, 100.0, 1500.0, 3);
            let whole = run(&x, &[], periods);
            let split = run(&x, &splits, periods);
            prop_assert_eq!(whole.len(), split.len());
            for (a, b) in whole.iter().zip(&split) {
                prop_assert_eq!(a.start, b.start);
                prop_assert_eq!(a.samples, b.samples);
                prop_assert_eq!(a.periods, b.periods);
                for (p, q) in [(a.early, b.early), (a.prompt, b.prompt), (a.late, b.late),
                               (a.noise, b.noise), (a.prompt_halves[0], b.prompt_halves[0])] {
                    prop_assert!((p - q).norm() < 1e-3 * (1.0 + p.norm()), "{} {}", p, q);
                }
            }
        }
    }
}
