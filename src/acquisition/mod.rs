//! Acquisition: FFT parallel code-phase search over a Doppler grid, CFAR detection and
//! refinement of the code phase and Doppler for the handover to tracking.
//!
//! Inputs: complex baseband samples (`I + jQ`, [`num_complex::Complex32`]; a real-IF recording
//! is mixed to 0 Hz by the reader, at the door) with the [`SampleIndex`] of the first sample, the
//! sample rate in Hz, an [`AcqConfig`] and the PRNs to search (each with a Doppler window and a
//! code window: cold search, narrow re-acquisition, periodic search for missing PRNs).
//!
//! Outputs: one [`AcqOutcome`] per PRN, sorted by PRN: [`AcqOutcome::Found`] with an
//! [`AcqResult`] (code offset in samples and code phase in chips at `at`, Doppler in Hz, the
//! detection metric and a C/N0 estimate in dB-Hz), or [`AcqOutcome::NotFound`] with the best
//! metric (an outcome, not an error).
//!
//! Units: Hz, samples, chips, dB-Hz; the metric is dimensionless (peak over mean noise cell).
//!
//! # Receiver API
//!
//! Build one [`Acquirer`] per sample rate and configuration ([`Acquirer::new`]: FFT plans,
//! code spectra of PRN 1-32, work buffers), then: [`Acquirer::cold`] at start (all PRNs, full
//! grid); [`Acquirer::search`] with [`SearchRequest::narrow`] to re-acquire a lost satellite
//! around its predicted state ([`AcqResult::code_offset_at`] moves a code offset to a later
//! sample); [`Acquirer::search_missing`] every few seconds for the PRNs not yet tracked, or
//! [`Acquirer::search_with_known`] with the tracked satellites' states, which the multiple
//! dwell cancels from its verification samples. Each
//! call reads [`Acquirer::samples_needed`] samples; nothing is allocated per block.
//!
//! # Method
//!
//! The signal is cut into blocks of `N = round(fs · T)` samples (`T` the coherent time, whole
//! code periods). The C/A code (IS-GPS-200 3.2.1.3) is resampled so that `T/1 ms` periods fill
//! exactly `N` samples, so any sample rate works, and its conjugate spectrum is stored once per
//! PRN. Each block is transformed once per *fine residual* (the Doppler grid step is `bin/M`
//! with `bin = fs/N`, so only `M` residual wipe-offs are needed); a Doppler `f = m·bin + j·bin/M`
//! then costs a circular shift of the residual-`j` spectrum by `m` bins, one multiply with the
//! code spectrum and one inverse FFT per PRN:
//! `y(τ) = Σ_n x(n+τ) e^{-j2πf(n+τ)/fs} c(n)` (circular within the block), whose peak lag `τ`
//! is the sample where a code period starts. `K` blocks are summed non-coherently,
//! `S = Σ_k |y_k|²`. For `T > 1 ms` the output is periodic in one code period, so only the lags
//! of one period are searched.
//!
//! # Detection (CFAR)
//!
//! In noise only, `y_k` is circular complex Gaussian with variance `σ²` per complex cell, so
//! `2S/σ²` is chi-square with `2K` degrees of freedom; its mean is `Kσ²`. The noise mean is
//! estimated per Doppler row from the surface away from the peak (the row's lags farther than
//! two chips from its peak lag; row-wise so that a Doppler-dependent floor cannot pose as a
//! signal), giving `metric = S_peak / mean_noise`, and under Gaussian noise
//! `2K·metric ~ χ²(2K)`, i.e. `metric ~ Gamma(shape K, scale 1/K)`. With `n` cells searched
//! (rows × lags × sets), the union bound `P(any cell > t) ≤ n·P(cell > t)` gives the threshold
//! `t = Q⁻¹(K, Pfa/n) / K` with `Q` the regularised upper incomplete gamma function (for
//! integer `K`, `Q(K, x) = e^{-x} Σ_{i<K} x^i / i!`, the χ²(2K) survival at `2x`;
//! [`detect`]). For independent cells (one sample per chip, Doppler step of a whole bin) the
//! realised false-alarm probability per search is `1-(1-Pfa/n)^n ≈ Pfa`; on oversampled grids
//! neighbouring cells are correlated and the realised rate is somewhat lower.
//!
//! Real recordings are not pure Gaussian noise: the cross-correlations of strong satellites
//! (about -21 to -24 dB below their peaks) add a deterministic part to many cells and widen
//! the tail. The shape is therefore estimated from the noise cells as well: `K_eff` is the
//! smaller of the moment-matched shape `1/var(S/mean)` and the tail-matched shape (the Gamma
//! whose survival equals the empirical exceedance fraction at the level exceeded by 0.1 % of
//! the noise cells), never above `K`; the threshold uses `K_eff`. For Gaussian noise
//! `K_eff ≈ K` and the threshold is the χ² one. Finally, a detection at least 18 dB weaker
//! than another detection in the same search and within 100 Hz of a whole-kHz Doppler offset
//! from it is taken for a cross-correlation image and reported as not found (this matters for
//! strong simulated or noise-free signals only).
//!
//! # Multiple dwell (verification, the default)
//!
//! With [`AcqConfig::verify_noncoherent`] `= K₂ > 0` (default 20) the search is a two-dwell
//! detector (Kaplan & Hegarty 2nd ed. 5.3, multiple-dwell search): the first dwell (the
//! surface above) has no threshold; its [`AcqConfig::verify_candidates`] `= M` strongest
//! distinct peaks (two per Doppler row, peaks within one row and the exclusion band merged)
//! go, strongest first, to a verification dwell of `K₂` blocks on fresh samples that follow
//! the first dwell. Each candidate is tested on 3 lags (about a quarter chip apart) × 4
//! Doppler offsets (±¼ and ±¾ of the grid step from its row) in the time domain; the noise
//! floor is the candidate row's first-dwell floor times `K₂/K` times the ratio of the mean
//! sample powers of the two dwells. Because the verification samples are independent of the
//! first dwell, the false-alarm probability conditional on any candidate set is at most
//! `n₂·P(cell > t₂)` with `n₂ = 12·(number of candidates)`, so `t₂ = Q⁻¹(K₂', Pfa/n₂)/K₂'`
//! (`K₂' = K₂·K_eff/K`) honours the configured Pfa. The first candidate that passes is
//! refined with both dwells (code: the summed powers, noise floor removed; Doppler: from the
//! best verified offset, then the chunk-phase estimate over both dwells).
//!
//! On Gaussian noise this detects 35 dB-Hz with 1 ms × 10 (+ 20 ms verification) in 45 of 50
//! trials where the single dwell detects 11 (the ideal single dwell at that threshold: 62 %),
//! at a false-alarm rate of 0.049 for Pfa 0.05.
//!
//! ## Cancelling strong L1 C/A-family signals
//!
//! Real signals are not Gaussian noise to each other: a strong signal of any code of the C/A
//! family (GPS, SBAS, QZSS L1 C/A and L1S: all `G1 ⊕ G2(delay)` Gold codes) cross-correlates
//! with every other code at up to about -21 dB, a deterministic pattern that repeats on the
//! fresh samples, so a verification dwell confirms it. On the PocketSDR 4 MHz recording
//! (Japan) a scan of all 1023 G2 delays shows QZSS PRN 184 (L1S, 48 dB-Hz), 194, 185, 189 and
//! SBAS PRN 143, 130, 140 besides the GPS satellites; with the verification alone, 30 of about
//! 1000 searches of absent PRNs over 46 windows of that file reported such images (Pfa 1e-3).
//! So before the verification dwell, its samples are cleaned: every signal known to be
//! strong is projected out, per code period, onto `2L+1` whole-sample shifts of its replica
//! (`L` ≈ half a chip; [`Acquirer::cancelled`] lists them). Strong means a first dwell that
//! passes the CFAR threshold for Pfa 1e-6; the candidates are
//! - the GPS PRNs of this search (strong ones are verified on the raw samples first),
//! - the signals the caller tracks ([`Acquirer::search_with_known`]; the receiver passes its
//!   locked channels),
//! - the SBAS PRN 120-158, QZSS L1S PRN 183-191 and QZSS L1 C/A PRN 193-202 codes, searched
//!   on whole-bin Doppler rows with 4 blocks (coherent times up to 2 ms) when the last such
//!   search is more than 10 s of samples old (60 s if it found none), and predicted with their
//!   Doppler in between (a receiver accelerating at several m/s² makes that prediction drift
//!   within the 10 s, and the cancellation weaker).
//!
//! The projection removes 13-16 dB of a signal whose code offset is within a few tenths of a
//! sample (what whole-sample shifts cannot represent is the front end's rounding of chip
//! edges between samples), which puts a 48 dB-Hz signal's cross-correlation near 14 dB-Hz,
//! far below what the verification detects. With it, the same 46 windows give no detection
//! that the halves check does not confirm as a satellite (G03 at 32 dB-Hz and G27 at 29 dB-Hz
//! among them). Cost (criterion, 4 MHz, 32 PRNs, 1 ms × 10 + 20): 64 ms for a first search,
//! 51 ms for a later one, against 36 ms for the single dwell.
//!
//! # Refinement
//!
//! Code: a triangle (the C/A autocorrelation near its peak) fitted through the amplitudes
//! `√S` at the peak lag and its two neighbours gives the sub-sample offset. Doppler: the
//! transition-free blocks are split into 1 ms chunks, each correlated with the replica at the
//! refined code phase after wiping off the coarse Doppler; the phase of
//! `Σ z_{q+1} z_q^*` over adjacent chunks gives the residual frequency (unambiguous within
//! ±500 Hz, robust to a data-bit flip, which affects one product only).
//!
//! # Data-bit transitions
//!
//! [`BitTransitionMode::AlternateBlocks`] (coherent time at most 10 ms) searches two sets of
//! `K` blocks, starting 20 ms apart and offset by 10 ms from each other. The navigation data
//! bit edges (every 20 ms, IS-GPS-200 20.3.2) fall at one phase, so every block of one of the
//! two sets is free of transitions; the set with the larger metric is kept and the number of
//! cells searched is doubled in the threshold.
//!
//! References: IS-GPS-200 3.2.1.3 (C/A code, 1.023 MHz, 1 ms), 20.3.2 (50 bit/s data);
//! Borre, Akos et al., *A Software-Defined GPS and Galileo Receiver* (2007), ch. 6 (parallel
//! code-phase search); Kaplan & Hegarty, *Understanding GPS* (2nd ed.) 5.3 (detection
//! statistics, non-coherent integration); Kay, "A fast and accurate single frequency
//! estimator", IEEE Trans. ASSP 37 (1989) (phase-difference frequency estimate); Press et al.,
//! *Numerical Recipes* (3rd ed.) 6.2 (incomplete gamma function).

pub mod detect;
mod refine;
mod search;
mod verify;

pub use search::{AcqSurface, Acquirer};

use crate::signal::Prn;
use crate::units::SampleIndex;
use serde::Serialize;

/// How blocks are laid out with respect to navigation data-bit transitions.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
pub enum BitTransitionMode {
    /// `K` consecutive blocks; a data-bit transition inside a block costs coherent gain
    /// (negligible at 1 ms, up to a full loss of that block at 10-20 ms).
    #[default]
    Contiguous,
    /// Two interleaved sets of `K` blocks (starts 20 ms apart, sets 10 ms apart); one set is
    /// transition-free. Needs a coherent time of at most 10 ms and `20·K` ms of samples.
    AlternateBlocks,
}

/// Acquisition tunables. Defaults: 1 ms coherent, 10 blocks non-coherent, ±5 kHz, step
/// `1/(2T)` (500 Hz at 1 ms: worst-case loss `sinc²(1/4)` = 0.91 dB), Pfa 1e-3 per PRN search,
/// contiguous blocks, multiple dwell (8 candidates verified over 20 blocks).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AcqConfig {
    /// Coherent integration time in ms (whole C/A code periods), 1..=20. Default 1.
    pub coherent_ms: u32,
    /// Number of coherent blocks summed non-coherently (K), 1..=1000. Default 10.
    pub noncoherent: u32,
    /// Half-width of the cold Doppler search, Hz, in (0, 50 000]. Default 5000.
    pub doppler_max_hz: f64,
    /// Doppler grid step, Hz. `None` (default): half a bin, `fs/(2N)` ≈ `1/(2T)`. A given step
    /// is rounded to the nearest `bin/M` (integer `M >= 1`) and must not exceed one bin
    /// (`1/T`); use [`Acquirer::doppler_step_hz`] for the step in use.
    pub doppler_step_hz: Option<f64>,
    /// False-alarm probability per PRN search (over all its cells), in (0, 0.5]. Default 1e-3.
    pub pfa: f64,
    /// Data-bit transition handling. Default [`BitTransitionMode::Contiguous`].
    pub bit_mode: BitTransitionMode,
    /// Blocks of the verification dwell (multiple-dwell detector, see the module doc), 0..=1000;
    /// 0 is a single-dwell search with the CFAR threshold on the first dwell. Default 20
    /// (detects 35 dB-Hz at 1 ms x 10 in 90 % of trials; the search reads `K + 20` ms plus a
    /// code period).
    pub verify_noncoherent: u32,
    /// First-dwell candidates (distinct peaks, strongest first) taken to the verification
    /// dwell, 1..=64. Default 8.
    pub verify_candidates: u32,
}

impl Default for AcqConfig {
    fn default() -> Self {
        AcqConfig {
            coherent_ms: 1,
            noncoherent: 10,
            doppler_max_hz: 5000.0,
            doppler_step_hz: None,
            pfa: 1e-3,
            bit_mode: BitTransitionMode::Contiguous,
            verify_noncoherent: 20,
            verify_candidates: 8,
        }
    }
}

impl AcqConfig {
    /// Check every field against its documented range.
    pub fn validate(&self) -> Result<(), AcqError> {
        let bad = |field: &'static str, value: String, expected: &'static str| {
            Err(AcqError::InvalidConfig {
                field,
                value,
                expected,
            })
        };
        if !(1..=20).contains(&self.coherent_ms) {
            return bad("coherent_ms", self.coherent_ms.to_string(), "1..=20 ms");
        }
        if !(1..=1000).contains(&self.noncoherent) {
            return bad(
                "noncoherent",
                self.noncoherent.to_string(),
                "1..=1000 blocks",
            );
        }
        if !(self.doppler_max_hz > 0.0 && self.doppler_max_hz <= 50_000.0) {
            return bad(
                "doppler_max_hz",
                self.doppler_max_hz.to_string(),
                "a value in (0, 50000] Hz",
            );
        }
        if let Some(step) = self.doppler_step_hz {
            let bin_hz = 1000.0 / self.coherent_ms as f64;
            if !(step.is_finite() && step > 0.0 && step <= bin_hz * 1.000_001) {
                return bad(
                    "doppler_step_hz",
                    step.to_string(),
                    "a step in (0, 1/T] Hz (1000 Hz at 1 ms coherent)",
                );
            }
        }
        if self.verify_noncoherent > 1000 {
            return bad(
                "verify_noncoherent",
                self.verify_noncoherent.to_string(),
                "0..=1000 blocks (0: single dwell)",
            );
        }
        if !(1..=64).contains(&self.verify_candidates) {
            return bad(
                "verify_candidates",
                self.verify_candidates.to_string(),
                "1..=64 candidates",
            );
        }
        if !(self.pfa > 0.0 && self.pfa <= 0.5) {
            return bad("pfa", self.pfa.to_string(), "a probability in (0, 0.5]");
        }
        if self.bit_mode == BitTransitionMode::AlternateBlocks && self.coherent_ms > 10 {
            return bad(
                "coherent_ms",
                self.coherent_ms.to_string(),
                "at most 10 ms with alternate-block bit-transition avoidance",
            );
        }
        Ok(())
    }
}

/// A Doppler search window (Hz); grid points are multiples of the grid step inside it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DopplerWindow {
    /// Centre of the window, Hz.
    pub center_hz: f64,
    /// Half-width, Hz (0 searches the grid point nearest the centre).
    pub half_width_hz: f64,
}

/// A code search window.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CodeWindow {
    /// Every lag of one code period.
    Full,
    /// Lags within `half_width_samples` of `offset_samples` (a code offset in the
    /// [`AcqResult::code_offset_samples`] convention, relative to the search's `at`).
    Around {
        /// Expected code offset, samples from `at` to the next code start.
        offset_samples: f64,
        /// Half-width, samples.
        half_width_samples: f64,
    },
}

/// One PRN to search, with its windows.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SearchRequest {
    /// Satellite to search.
    pub prn: Prn,
    /// Doppler window.
    pub doppler: DopplerWindow,
    /// Code window.
    pub code: CodeWindow,
}

impl SearchRequest {
    /// A cold search: ±`doppler_max_hz` around 0, every code lag.
    pub fn cold(prn: Prn, doppler_max_hz: f64) -> SearchRequest {
        SearchRequest {
            prn,
            doppler: DopplerWindow {
                center_hz: 0.0,
                half_width_hz: doppler_max_hz,
            },
            code: CodeWindow::Full,
        }
    }

    /// A narrow re-acquisition around a predicted state (Doppler, Hz; code offset at the
    /// search's `at`, samples; see [`AcqResult::code_offset_at`]).
    pub fn narrow(
        prn: Prn,
        doppler_hz: f64,
        doppler_half_width_hz: f64,
        code_offset_samples: f64,
        code_half_width_samples: f64,
    ) -> SearchRequest {
        SearchRequest {
            prn,
            doppler: DopplerWindow {
                center_hz: doppler_hz,
                half_width_hz: doppler_half_width_hz,
            },
            code: CodeWindow::Around {
                offset_samples: code_offset_samples,
                half_width_samples: code_half_width_samples,
            },
        }
    }
}

/// A GPS satellite whose state is known to the caller (one the receiver tracks), to be
/// cancelled from a multiple-dwell search ([`Acquirer::search_with_known`]): its code offset at
/// the search's first sample ([`AcqResult::code_offset_samples`] convention) and Doppler.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KnownSignal {
    /// Satellite.
    pub prn: Prn,
    /// Samples from the search's first sample to the next code start.
    pub code_offset_samples: f64,
    /// Doppler, Hz.
    pub doppler_hz: f64,
}

/// An L1 C/A-family signal: a GPS satellite, or an SBAS or QZSS signal, which the acquisition
/// only cancels.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum L1Signal {
    /// GPS PRN 1-32.
    Gps(Prn),
    /// SBAS PRN 120-158.
    Sbas(u8),
    /// QZSS L1S PRN 183-191 or L1 C/A PRN 193-202.
    Qzss(u8),
}

impl L1Signal {
    /// The PRN number.
    pub fn prn_number(&self) -> u8 {
        match *self {
            L1Signal::Gps(p) => p.0,
            L1Signal::Sbas(p) | L1Signal::Qzss(p) => p,
        }
    }
}

impl std::fmt::Display for L1Signal {
    /// RINEX 3 satellite names: `G05`, `S43` (SBAS PRN 143), `J02` (QZSS PRN 194); a QZSS
    /// L1S code is `J02-L1S` (PRN 184, from the same satellite).
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match *self {
            L1Signal::Gps(p) => write!(f, "{p}"),
            L1Signal::Sbas(p) => write!(f, "S{:02}", p.saturating_sub(100)),
            L1Signal::Qzss(p) if p < 193 => write!(f, "J{:02}-L1S", p.saturating_sub(182)),
            L1Signal::Qzss(p) => write!(f, "J{:02}", p.saturating_sub(192)),
        }
    }
}

/// A signal cancelled from a verification dwell (see [`Acquirer::cancelled`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CancelledSignal {
    /// Which signal.
    pub signal: L1Signal,
    /// Samples from the search's first sample to the next code start.
    pub code_offset_samples: f64,
    /// Doppler, Hz.
    pub doppler_hz: f64,
    /// C/N0 from its first dwell, dB-Hz (NaN for a signal given as known).
    pub cn0_dbhz: f64,
}

/// A detected satellite, ready for the handover to tracking.
///
/// Convention: `code_offset_samples` is the (fractional) number of samples from sample `at` to
/// the next start of a C/A code period (chip 0 edge) in the received signal, in
/// `[0, fs · 1 ms)`; `code_phase_chips` is the received code phase at sample `at`, in
/// `[0, 1023)`: `code_phase_chips = (1023 − code_offset_samples · 1.023 MHz / fs) mod 1023`.
/// Both refer to `at` itself (the code Doppler drift over the search span is taken out).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct AcqResult {
    /// Satellite.
    pub prn: Prn,
    /// The sample the code offset and phase refer to (the first sample of the search).
    pub at: SampleIndex,
    /// Received code phase at `at`, chips, in [0, 1023).
    pub code_phase_chips: f64,
    /// Samples from `at` to the next code start, in [0, fs·1 ms).
    pub code_offset_samples: f64,
    /// Refined Doppler, Hz (positive = approaching, received frequency above nominal).
    pub doppler_hz: f64,
    /// Detection metric: peak cell over mean noise cell (dimensionless, ≥ threshold).
    pub metric: f64,
    /// C/N0 estimated from the peak and the noise floor, dB-Hz.
    pub cn0_dbhz: f64,
}

impl AcqResult {
    /// The code offset (samples to the next code start) predicted at sample `at`, following the
    /// code Doppler (`1.023 MHz · (1 + f_D / L1)`). For narrow re-acquisition windows.
    pub fn code_offset_at(&self, at: SampleIndex, fs_hz: f64) -> f64 {
        code_offset_moved(
            self.code_offset_samples,
            self.doppler_hz,
            self.at,
            at,
            fs_hz,
        )
    }
}

/// A code offset (samples from `from` to the next code start) moved to sample `to`, following
/// the code Doppler (`1.023 MHz · (1 + f_D / L1)`).
pub(crate) fn code_offset_moved(
    code_offset_samples: f64,
    doppler_hz: f64,
    from: SampleIndex,
    to: SampleIndex,
    fs_hz: f64,
) -> f64 {
    let period_samples =
        fs_hz * crate::signal::CA_CODE_PERIOD_S / (1.0 + doppler_hz / crate::signal::L1_HZ);
    (code_offset_samples + (from - to) as f64).rem_euclid(period_samples)
}

/// The outcome of one PRN search.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub enum AcqOutcome {
    /// Metric above the CFAR threshold.
    Found(AcqResult),
    /// Below threshold: the best metric seen.
    NotFound {
        /// Satellite.
        prn: Prn,
        /// Best metric (peak over mean noise cell).
        metric: f64,
    },
}

impl AcqOutcome {
    /// The PRN this outcome is about.
    pub fn prn(&self) -> Prn {
        match self {
            AcqOutcome::Found(r) => r.prn,
            AcqOutcome::NotFound { prn, .. } => *prn,
        }
    }
    /// The result if found.
    pub fn found(&self) -> Option<&AcqResult> {
        match self {
            AcqOutcome::Found(r) => Some(r),
            AcqOutcome::NotFound { .. } => None,
        }
    }
}

/// Which dwell a PRN's detection metric comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum DwellKind {
    /// The first dwell (the FFT surface): the decision of a single-dwell search.
    First,
    /// The verification dwell on fresh samples after the first dwell (multiple dwell).
    Verification,
}

/// The detection test behind one PRN's outcome of the last search
/// ([`Acquirer::detection_tests`]): which dwell decided, its length, the metric compared and
/// the CFAR threshold it was compared with.
///
/// Single dwell: the first dwell's best peak against the threshold for the configured Pfa.
/// Multiple dwell: the candidate that passed the verification (its verification metric), or,
/// when none passed, the verified candidate that came closest (largest metric over its
/// threshold); a search whose candidates could not be verified at all reports its first dwell.
/// So `metric > threshold` for a found PRN and `metric <= threshold` for one not found, except
/// for a detection rejected as a cross-correlation image (`image_of`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct DetectionTest {
    /// Satellite.
    pub prn: Prn,
    /// The dwell the metric comes from.
    pub dwell: DwellKind,
    /// Coherent time of that dwell, ms.
    pub coherent_ms: u32,
    /// Blocks of that dwell summed non-coherently.
    pub noncoherent: u32,
    /// Peak cell over the mean noise cell of that dwell (dimensionless).
    pub metric: f64,
    /// The CFAR threshold on `metric` for that dwell (dimensionless).
    pub threshold: f64,
    /// The metric passed, but the detection was taken for a cross-correlation image of this
    /// much stronger satellite and reported as not found.
    pub image_of: Option<Prn>,
}

/// Acquisition errors (bad configuration or input, never "not found").
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum AcqError {
    /// A configuration field is out of its documented range.
    #[error("acquisition config: {field} = {value}, expected {expected}")]
    InvalidConfig {
        /// Field name.
        field: &'static str,
        /// The value given.
        value: String,
        /// What was expected.
        expected: &'static str,
    },
    /// The sample rate cannot hold the C/A code (below 1.023 MHz) or is not finite.
    #[error("acquisition: sample rate {fs_hz} Hz, expected a finite rate >= 1.023 MHz")]
    SampleRate {
        /// Rate given, Hz.
        fs_hz: f64,
    },
    /// The sample buffer is shorter than the search span.
    #[error("acquisition: {got} samples given, the search needs {needed}")]
    TooFewSamples {
        /// Samples the configured search needs.
        needed: usize,
        /// Samples given.
        got: usize,
    },
    /// A PRN outside 1-32.
    #[error("acquisition: PRN {0}, expected 1-32")]
    Prn(u8),
}
