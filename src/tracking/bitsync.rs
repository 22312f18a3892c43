//! Data-bit synchronisation: a histogram of prompt sign changes over the 20 code-period
//! positions of a data bit, with a confidence test.
//!
//! Inputs: consecutive 1 ms prompts with their global code-period index. Outputs: the
//! code-period residue (mod 20) at which data bits start, once the test passes.
//! References: IS-GPS-200 20.3.2 (50 bit/s data, 20 C/A periods per bit, bit edges on code
//! epochs); Kaplan & Hegarty, 3rd ed., section 8.12 (histogram bit synchronisation).
//!
//! A sign change between prompts `k-1` and `k` is counted at position `k mod 20`. Under
//! frequency lock only (no carrier phase reference) it is the differential test
//! `Re(P_k conj(P_(k-1))) < 0` (DPSK: per-pair false-change probability q = exp(-C T / N0) / 2,
//! 0.18 at 30 dB-Hz and T = 1 ms); under phase lock it is the coherent sign test
//! `Re(P_k) Re(P_(k-1)) < 0` (BPSK: q = 2 p (1 - p), p = Q(sqrt(2 C T / N0)), 0.15 at 30
//! dB-Hz), which needs about a fifth fewer bits. Decision rule: with `max` the fullest bin
//! and `second` the next, declare when `max >= min_count` and `max - second >= z *
//! sqrt(max + second)` (a Poisson-style margin, default z = 3): the edge bin fills at 1/2 per
//! bit (random data), a noise-only bin at q, so the margin keeps the chance of choosing a
//! wrong bin negligible; the unit tests measure the decision time and the error rate at
//! 30 dB-Hz (phase-locked: median 1.5 s, 90 % within 2.2 s; frequency-locked: median 2.2 s;
//! no error in 200 trials each). z = 4 needed (4.7 / 3.7)^2 = 1.6 times the bits, which on
//! the LNAV stream, whose reserved words carry few transitions, meant bit sync only after
//! 5-9 s at 30 dB-Hz in the receiver.

use num_complex::Complex64;

use crate::signal::CODE_PERIODS_PER_BIT;

/// Histogram bit synchroniser.
#[derive(Debug, Clone)]
pub struct BitSync {
    bins: [u32; CODE_PERIODS_PER_BIT as usize],
    prev: Option<(u64, Complex64)>,
    z: f64,
    min_count: u32,
    result: Option<u32>,
}

impl Default for BitSync {
    fn default() -> Self {
        Self::new(3.0, 10)
    }
}

impl BitSync {
    /// A synchroniser with margin `z` and minimum winning count `min_count`.
    pub fn new(z: f64, min_count: u32) -> Self {
        BitSync {
            bins: [0; CODE_PERIODS_PER_BIT as usize],
            prev: None,
            z,
            min_count,
            result: None,
        }
    }

    /// Forget everything.
    pub fn reset(&mut self) {
        *self = BitSync::new(self.z, self.min_count);
    }

    /// The histogram.
    pub fn bins(&self) -> &[u32; CODE_PERIODS_PER_BIT as usize] {
        &self.bins
    }

    /// Add the prompt of code period `period`; `phase_locked` selects the coherent sign test
    /// (the carrier phase is tracked, so the data sit on the I axis) over the differential
    /// one. Returns the bit-start residue once decided.
    pub fn push(&mut self, period: u64, p: Complex64, phase_locked: bool) -> Option<u32> {
        if self.result.is_some() {
            return self.result;
        }
        let (k, q) = self.prev.replace((period, p))?;
        let changed = if phase_locked {
            p.re * q.re < 0.0
        } else {
            (p * q.conj()).re < 0.0
        };
        if k + 1 != period || !changed {
            return None;
        }
        let bin = (period % CODE_PERIODS_PER_BIT as u64) as usize;
        self.bins[bin] += 1;
        // Only the bin that just grew can become the winner or widen its margin.
        let max = self.bins[bin];
        let second = self
            .bins
            .iter()
            .enumerate()
            .filter(|&(i, _)| i != bin)
            .map(|(_, &v)| v)
            .max()
            .unwrap_or(0);
        if max > second
            && max >= self.min_count
            && (max - second) as f64 >= self.z * ((max + second) as f64).sqrt()
        {
            self.result = Some(bin as u32);
        }
        self.result
    }

    /// Sign changes counted so far (all bins).
    pub fn transitions(&self) -> u32 {
        self.bins.iter().sum()
    }

    /// The decided bit-start residue.
    pub fn result(&self) -> Option<u32> {
        self.result
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, StandardNormal};

    #[test]
    fn finds_bit_edges_in_clean_prompts() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut bs = BitSync::default();
        let edge = 7u64;
        let mut bit = 1.0;
        let mut got = None;
        for k in 0..4000u64 {
            if k % 20 == edge && rng.gen::<bool>() {
                bit = -bit;
            }
            got = bs.push(k, Complex64::new(bit, 0.05), false);
            if got.is_some() {
                break;
            }
        }
        assert_eq!(got, Some(edge as u32));
    }

    /// Trials of 1 ms prompts at `cn0_dbhz` (unit complex noise variance, random data bits,
    /// a residual carrier frequency `df_hz` when only frequency-locked): the decision time of
    /// each trial, ms, or `None` for a wrong or missing decision within 10 s.
    fn trials(cn0_dbhz: f64, phase_locked: bool, df_hz: f64, seed: u64) -> Vec<Option<u64>> {
        const TRIALS: u64 = 200;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let amp = (10f64.powf(cn0_dbhz / 10.0) * 1e-3).sqrt();
        let sd = std::f64::consts::FRAC_1_SQRT_2;
        (0..TRIALS)
            .map(|t| {
                let edge = t % 20;
                let mut bs = BitSync::default();
                let mut bit = 1.0;
                for k in 0..10_000u64 {
                    if k % 20 == edge && rng.gen::<bool>() {
                        bit = -bit;
                    }
                    let n_i: f64 = StandardNormal.sample(&mut rng);
                    let n_q: f64 = StandardNormal.sample(&mut rng);
                    let ph = std::f64::consts::TAU * df_hz * k as f64 * 1e-3;
                    let p = Complex64::from_polar(amp * bit, ph) + Complex64::new(n_i, n_q) * sd;
                    if let Some(r) = bs.push(1_000_000 + k, p, phase_locked) {
                        return (r as u64 == edge).then_some(k);
                    }
                }
                None
            })
            .collect()
    }

    /// At 30 dB-Hz the histogram is right in every one of 200 trials, in either mode; under
    /// phase lock 90 % decide within 3.5 s (the coherent test's advantage over the
    /// differential one shows in the medians).
    #[test]
    fn right_in_every_trial_at_30_dbhz() {
        const MAX_P90_PHASE_LOCKED_MS: u64 = 3500;
        for (locked, df_hz, seed) in [(true, 0.0, 5), (false, 3.0, 6)] {
            let got = trials(30.0, locked, df_hz, seed);
            let mut ms: Vec<u64> = got.iter().map(|t| t.unwrap_or(u64::MAX)).collect();
            ms.sort_unstable();
            let wrong = got.iter().filter(|t| t.is_none()).count();
            eprintln!(
                "phase locked {locked}: median {} ms, 90 % {} ms, max {} ms, {wrong} wrong",
                ms[ms.len() / 2],
                ms[ms.len() * 9 / 10],
                ms[ms.len() - 1]
            );
            assert_eq!(
                wrong, 0,
                "phase locked {locked}: {wrong} wrong or undecided"
            );
            if locked {
                assert!(ms[ms.len() * 9 / 10] <= MAX_P90_PHASE_LOCKED_MS);
            }
        }
    }
}
