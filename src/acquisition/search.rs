//! The FFT parallel code-phase search engine: plans, code spectra, block spectra, the per-PRN
//! surface scan with CFAR detection, and refinement (method in [`crate::acquisition`]).
//!
//! Inputs: complex baseband samples, the sample rate (Hz), [`AcqConfig`], search requests.
//! Outputs: [`AcqOutcome`] per PRN, sorted by PRN; optionally the delay-Doppler surface.
//! Units: Hz, samples, chips. References: Borre et al. (2007) ch. 6; IS-GPS-200 3.2.1.3.

use super::{
    code_offset_moved, detect, refine, verify, AcqConfig, AcqError, AcqOutcome, AcqResult,
    BitTransitionMode, CancelledSignal, CodeWindow, DetectionTest, DopplerWindow, DwellKind,
    KnownSignal, L1Signal, SearchRequest,
};
use crate::signal::{
    ca_code, other_l1ca_code, sample_code_into, CaCode, Prn, CA_CHIP_RATE_HZ, CA_CODE_LENGTH,
    CA_CODE_PERIOD_S, L1_HZ, OTHER_L1CA_PRNS,
};
use crate::units::SampleIndex;
use num_complex::Complex32;
use rayon::prelude::*;
use rustfft::{Fft, FftPlanner};
use std::sync::{Arc, Mutex};

/// Largest number of fine residuals per FFT bin (Doppler step at least `bin/16`).
const MAX_SUB_BINS: usize = 16;
/// Half-width of the code band excluded from the noise estimate around the peak, chips.
const NOISE_EXCLUSION_CHIPS: f64 = 2.0;

/// A detection this much weaker (dB, in signal power) than another one, at a whole-kHz Doppler
/// offset from it, is taken for a cross-correlation image (worst C/A cross-correlation about
/// -21 dB, plus 3 dB margin).
const XCORR_POWER_RATIO_DB: f64 = 18.0;
/// Tolerance around whole-kHz Doppler offsets for cross-correlation images, Hz.
const XCORR_DOPPLER_TOL_HZ: f64 = 100.0;

/// Multiple dwell: a first dwell that passes the CFAR threshold for this false-alarm
/// probability is a strong detection, verified on the raw samples and then cancelled from the
/// others' verification dwell.
const STRONG_PFA: f64 = 1e-6;
/// Blocks of the first dwell of the SBAS and QZSS codes, which is searched on whole FFT bins
/// only (1 kHz at 1 ms; only strong signals matter).
const INTERFERER_BLOCKS: usize = 4;
/// The SBAS and QZSS codes are searched again when the last search of them is older than
/// this (s of samples) or later than the current one; in between, their states are predicted
/// with their Doppler (a 5 Hz error moves the code by 0.03 chip in 10 s).
const INTERFERER_REFRESH_S: f64 = 10.0;
/// The same when the last search found none (a sky without strong SBAS or QZSS signals, or
/// simulated data), s.
const INTERFERER_IDLE_REFRESH_S: f64 = 60.0;
/// Longest coherent time at which the SBAS and QZSS codes are searched (their search costs
/// as many rows as the GPS search; beyond 2 ms it would dominate).
const MAX_INTERFERER_COHERENT_MS: usize = 2;

/// Noise-cell histogram (values over their row's noise mean): bins and bin width.
const HIST_BINS: usize = 512;
const HIST_BIN_WIDTH: f64 = 0.025;
/// Fewest noise cells for the tail fit, and the fraction of cells above the fitted level.
const MIN_TAIL_CELLS: f64 = 2000.0;
const TAIL_FRACTION: f64 = 1e-3;
const MIN_TAIL_COUNT: f64 = 20.0;

/// The Gamma shape `k` (mean 1) whose survival `Q(k, k·x_q)` equals the empirical fraction `q`
/// of noise cells above a high level `x_q` of the histogram (the level with about
/// `max(TAIL_FRACTION·n, MIN_TAIL_COUNT)` cells above it), within `[MIN_K_EFF, k_max]`.
fn tail_matched_shape(hist: &[u32], total_cells: f64, k_max: f64) -> f64 {
    let want = (TAIL_FRACTION * total_cells).max(MIN_TAIL_COUNT);
    let mut above = 0.0f64;
    let mut level_bin = hist.len();
    for (b, &h) in hist.iter().enumerate().rev() {
        if above + h as f64 > want {
            break;
        }
        above += h as f64;
        level_bin = b;
    }
    if level_bin >= hist.len() || above <= 0.0 {
        return k_max;
    }
    let x_q = level_bin as f64 * HIST_BIN_WIDTH;
    let ln_q = (above / total_cells).ln();
    // Survival at x_q > 1 falls as k grows; bisect on ln k.
    let ln_surv = |k: f64| detect::gamma_ln_survival(k * x_q, k);
    if x_q <= 1.0 || ln_surv(k_max) >= ln_q {
        return k_max;
    }
    let (mut lo, mut hi) = (MIN_K_EFF.ln(), k_max.ln());
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if ln_surv(mid.exp()) > ln_q {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    (0.5 * (lo + hi)).exp()
}

/// Smallest effective number of non-coherent blocks the CFAR model accepts.
const MIN_K_EFF: f64 = 0.5;

/// Per-thread work buffers (allocated once in [`Acquirer::new`]).
struct Scratch {
    prod: Vec<Complex32>,
    fft: Vec<Complex32>,
    acc: Vec<f32>,
    hist: Vec<u32>,
    replica: Vec<f32>,
    /// Verification: carrier ramp and wiped block (`N + 2·lag_stride`, real and imaginary
    /// parts apart), first-dwell
    /// candidates, and the saved band around a row's peak while its second peak is found.
    ramp: Vec<Complex32>,
    wiped: Vec<f32>,
    cands: Vec<SetPeak>,
    saved: Vec<f32>,
}

/// The delay-Doppler surface of one PRN (for plots and tests).
#[derive(Debug, Clone, PartialEq)]
pub struct AcqSurface {
    /// Satellite.
    pub prn: Prn,
    /// Doppler of each row, Hz.
    pub doppler_hz: Vec<f64>,
    /// Lags per row (one code period of samples; lag = samples from `at` to a code start).
    pub lags: usize,
    /// Non-coherent power `S = Σ_k |y_k|²`, row-major (`doppler_hz.len() × lags`), of the set
    /// of blocks that was kept (see [`BitTransitionMode`]).
    pub power: Vec<f32>,
    /// Mean noise cell (same units as `power`).
    pub noise_mean: f64,
    /// The search outcome.
    pub outcome: AcqOutcome,
}

/// Everything fixed at construction (plans, tables, block layout).
struct Plan {
    fs_hz: f64,
    cfg: AcqConfig,
    n: usize,
    coherent_ms: usize,
    coherent_s: f64,
    lags: usize,
    lag_period: f64,
    sub: usize,
    step_hz: f64,
    inv: Arc<dyn Fft<f32>>,
    fwd: Arc<dyn Fft<f32>>,
    codes: Vec<CaCode>,
    /// The signal of each code: GPS PRN 1-32 at indices 0..32, then SBAS and QZSS.
    signals: Vec<L1Signal>,
    code_spectra: Vec<Complex32>,
    residual_phasors: Vec<Complex32>,
    block_starts: Vec<usize>,
    sets: Vec<(usize, usize)>,
    span: usize,
    exclusion_lags: usize,
    /// Verification dwell: blocks per set (0: single dwell), candidates, lag spacing of the
    /// verified cells (about a quarter chip), nominal block starts (`sets × verify_k`),
    /// replicas of `N` samples at `fs` per PRN, and the Doppler-hypothesis phasors.
    verify_k: usize,
    verify_m: usize,
    lag_stride: usize,
    verify_starts: Vec<usize>,
    first_span: usize,
    replicas: Vec<f32>,
    hyp_phasors: [[Complex32; verify::PARTS]; 4],
    /// The CPU has AVX2 and FMA (the first and verification dwells run their AVX2 builds).
    avx2: bool,
}

/// FFT acquisition engine: build once per sample rate and config, search many times.
pub struct Acquirer {
    plan: Plan,
    spectra: Vec<Complex32>,
    needed: Vec<bool>,
    pool: Vec<Mutex<Scratch>>,
    /// Mean sample power over the first dwell and over the verification dwell.
    powers: Powers,
    /// Multiple dwell: first-dwell candidates per request, the signals cancelled from the
    /// verification dwell, the verification span with them cancelled, and cancellation
    /// scratch (one code period).
    cands: Vec<Vec<SetPeak>>,
    cancelled: Vec<CancelledSignal>,
    /// The detection test of each outcome of the last search, sorted by PRN.
    tests: Vec<DetectionTest>,
    /// The strong SBAS and QZSS signals of the last search of their codes, and its first
    /// sample (they are searched again after [`INTERFERER_REFRESH_S`], or
    /// [`INTERFERER_IDLE_REFRESH_S`] if none was found, and predicted in between).
    others: Vec<CancelledSignal>,
    others_at: Option<SampleIndex>,
    clean: Vec<Complex32>,
    cancel: Vec<verify::CancelScratch>,
}

/// Mean `|x|²` of the first-dwell span and of the verification span (their ratio scales the
/// first dwell's noise floor to the verification dwell).
#[derive(Clone, Copy, Default)]
struct Powers {
    first: f64,
    verify: f64,
}

/// What the verification dwell saw for the candidate that passed: the Doppler hypothesis
/// with the most power (offset from the candidate row, Hz) and its powers at the three lags.
#[derive(Clone, Copy)]
struct Verified {
    offset_hz: f64,
    power: [f32; verify::LAGS],
    /// Mean noise cell of the verification dwell.
    noise_mean: f64,
}

/// The verification dwell of one request: the candidate that passed (if any) and the metric
/// and threshold of the test that decided (the passing candidate, or the one that came closest).
struct VerifyOutcome {
    passed: Option<(SetPeak, Verified)>,
    test: Option<(f64, f64)>,
}

/// Which part of a first dwell to compute: at most `max_blocks` blocks of each set, the rows
/// whose index is a multiple of `row_stride`; `full`: candidates for the verification dwell
/// and the tail-fitted noise shape (without: the peak and a moment-matched shape only, enough
/// to find strong signals).
#[derive(Clone, Copy)]
struct DwellShape {
    max_blocks: usize,
    row_stride: i64,
    full: bool,
}

impl DwellShape {
    /// Every block and row, candidates and tail fit.
    const FULL: DwellShape = DwellShape {
        max_blocks: usize::MAX,
        row_stride: 1,
        full: true,
    };
}

/// The first dwell of one request: its best peak, the set it is in, the cells searched.
#[derive(Clone, Copy)]
struct FirstDwell {
    peak: SetPeak,
    set: usize,
    cells: usize,
}

/// Samples `start..start + samples.len()` of a search (the raw samples from 0, or the
/// verification span with the known signals cancelled).
#[derive(Clone, Copy)]
struct SampleView<'a> {
    samples: &'a [Complex32],
    start: usize,
}

impl<'a> SampleView<'a> {
    /// Samples `from..from + len` of the search, if the view holds them all.
    fn get(&self, from: usize, len: usize) -> Option<&'a [Complex32]> {
        let a = from.checked_sub(self.start)?;
        self.samples.get(a..a + len)
    }
}

/// After the first dwell: an outcome, or (multiple dwell) a verification still to run.
enum Stage {
    Done(AcqOutcome, DetectionTest),
    Pending(FirstDwell),
}

/// A refined detection: the [`AcqResult`] fields that do not name the signal.
#[derive(Clone, Copy)]
struct Refined {
    code_phase_chips: f64,
    code_offset_samples: f64,
    doppler_hz: f64,
    cn0_dbhz: f64,
}

/// Best cell of one set of blocks.
#[derive(Clone, Copy)]
struct SetPeak {
    value: f32,
    row: i64,
    lag: usize,
    left: f32,
    right: f32,
    noise_mean: f64,
    metric: f64,
    k_eff: f64,
    set: usize,
}

/// The block layout of a search (sample offsets from its first sample), fixed by the sample
/// rate and the configuration.
struct Layout {
    /// Coherent block length, samples.
    n: usize,
    /// First-dwell block starts and the block sets (`(first, end)` indices).
    block_starts: Vec<usize>,
    sets: Vec<(usize, usize)>,
    /// Samples of the first dwell.
    first_span: usize,
    /// Verification blocks per set, lag spacing of the verified cells, nominal starts.
    verify_k: usize,
    lag_stride: usize,
    verify_starts: Vec<usize>,
    /// Samples one search reads.
    span: usize,
}

/// The layout of a search at `fs_hz` with `cfg` (validated by the caller).
fn layout(fs_hz: f64, cfg: &AcqConfig) -> Layout {
    let coherent_ms = cfg.coherent_ms as usize;
    let n = (fs_hz * (coherent_ms as f64 * CA_CODE_PERIOD_S)).round() as usize;
    let k = cfg.noncoherent as usize;
    let at_ms = |ms: f64| (ms * 1e-3 * fs_hz).round() as usize;
    let (block_starts, sets): (Vec<usize>, Vec<(usize, usize)>) = match cfg.bit_mode {
        BitTransitionMode::Contiguous => (
            (0..k).map(|b| at_ms((b * coherent_ms) as f64)).collect(),
            vec![(0, k)],
        ),
        BitTransitionMode::AlternateBlocks => (
            (0..k)
                .map(|b| at_ms(20.0 * b as f64))
                .chain((0..k).map(|b| at_ms(20.0 * b as f64 + 10.0)))
                .collect(),
            vec![(0, k), (k, 2 * k)],
        ),
    };
    let first_span = block_starts.iter().max().copied().unwrap_or(0) + n;
    // Verification blocks after the first dwell, same layout (alternate sets keep their
    // phase with respect to the 20 ms data bits); each is moved to the first code start
    // at or after its nominal start, so it reads up to one code period further.
    let verify_k = cfg.verify_noncoherent as usize;
    let lag_stride = ((fs_hz / (4.0 * CA_CHIP_RATE_HZ)).round() as usize).max(1);
    // Nominal starts `lag_stride + 1` late so that no verified window reads a sample of
    // the first dwell.
    let fresh = lag_stride + 1;
    let verify_starts: Vec<usize> = match cfg.bit_mode {
        BitTransitionMode::Contiguous => {
            let v0_ms = (k * coherent_ms) as f64;
            (0..verify_k)
                .map(|b| at_ms(v0_ms + (b * coherent_ms) as f64) + fresh)
                .collect()
        }
        BitTransitionMode::AlternateBlocks => (0..2)
            .flat_map(|set| (0..verify_k).map(move |b| 20.0 * (k + b) as f64 + 10.0 * set as f64))
            .map(|ms| at_ms(ms) + fresh)
            .collect(),
    };
    let span = verify_starts
        .iter()
        .map(|&v| v + (fs_hz * CA_CODE_PERIOD_S).ceil() as usize + n + 2 * lag_stride + 2)
        .max()
        .unwrap_or(0)
        .max(first_span);
    Layout {
        n,
        block_starts,
        sets,
        first_span,
        verify_k,
        lag_stride,
        verify_starts,
        span,
    }
}

/// Check a configuration and a sample rate as [`Acquirer::new`] does.
fn check_rate_and_config(fs_hz: f64, cfg: &AcqConfig) -> Result<(), AcqError> {
    cfg.validate()?;
    if !(fs_hz.is_finite() && (CA_CHIP_RATE_HZ..=200e6).contains(&fs_hz)) {
        return Err(AcqError::SampleRate { fs_hz });
    }
    Ok(())
}

impl Acquirer {
    /// Build the FFT plans, the conjugate code spectra of PRN 1-32, the residual wipe-off
    /// tables and the work buffers for samples at `fs_hz` (complex baseband).
    pub fn new(fs_hz: f64, cfg: &AcqConfig) -> Result<Acquirer, AcqError> {
        check_rate_and_config(fs_hz, cfg)?;
        let coherent_ms = cfg.coherent_ms as usize;
        let t_nominal_s = coherent_ms as f64 * CA_CODE_PERIOD_S;
        let Layout {
            n,
            block_starts,
            sets,
            first_span,
            verify_k,
            lag_stride,
            verify_starts,
            span,
        } = layout(fs_hz, cfg);
        let bin_hz = fs_hz / n as f64;
        let sub = match cfg.doppler_step_hz {
            None => 2,
            Some(step) => ((bin_hz / step).round() as usize).max(1),
        };
        if sub > MAX_SUB_BINS {
            return Err(AcqError::InvalidConfig {
                field: "doppler_step_hz",
                value: format!("{:?}", cfg.doppler_step_hz),
                expected: "a step of at least 1/(16 T) Hz",
            });
        }
        let step_hz = bin_hz / sub as f64;
        let lag_period = n as f64 / coherent_ms as f64;
        let lags = (lag_period.ceil() as usize).min(n);

        let mut planner = FftPlanner::<f32>::new();
        let fwd = planner.plan_fft_forward(n);
        let inv = planner.plan_fft_inverse(n);
        let fft_scratch = fwd
            .get_inplace_scratch_len()
            .max(inv.get_inplace_scratch_len());

        // Code resampled so that `coherent_ms` periods fill exactly n samples.
        let fs_eff = n as f64 / t_nominal_s;
        // GPS PRN 1-32 at indices 0..32, then the SBAS and QZSS codes (interferers only).
        let signals: Vec<L1Signal> = Prn::all()
            .map(L1Signal::Gps)
            .chain(other_signals())
            .collect();
        let codes: Vec<CaCode> = signals
            .iter()
            .map(|s| match *s {
                L1Signal::Gps(p) => ca_code(p),
                other => other_l1ca_code(other.prn_number()).expect("an SBAS or QZSS PRN"),
            })
            .collect();
        let mut code_spectra = vec![Complex32::new(0.0, 0.0); codes.len() * n];
        let mut replica = vec![0.0f32; n];
        let mut scratch = vec![Complex32::new(0.0, 0.0); fft_scratch];
        let scale = 1.0 / n as f32;
        for (code, spec) in codes.iter().zip(code_spectra.chunks_exact_mut(n)) {
            sample_code_into(code, fs_eff, 0.0, CA_CHIP_RATE_HZ, &mut replica);
            for (s, r) in spec.iter_mut().zip(&replica) {
                *s = Complex32::new(*r, 0.0);
            }
            fwd.process_with_scratch(spec, &mut scratch);
            for s in spec.iter_mut() {
                *s = s.conj() * scale;
            }
        }

        let mut residual_phasors = vec![Complex32::new(0.0, 0.0); sub * n];
        for (j, table) in residual_phasors.chunks_exact_mut(n).enumerate() {
            let w = -2.0 * std::f64::consts::PI * (j as f64 * step_hz) / fs_hz;
            for (a, p) in table.iter_mut().enumerate() {
                let (s, c) = (w * a as f64).sin_cos();
                *p = Complex32::new(c as f32, s as f32);
            }
        }

        let mut replicas = vec![0.0f32; 32 * n];
        for (code, r) in codes.iter().zip(replicas.chunks_exact_mut(n)) {
            sample_code_into(code, fs_hz, 0.0, CA_CHIP_RATE_HZ, r);
        }
        let exclusion_lags = ((NOISE_EXCLUSION_CHIPS * fs_hz / CA_CHIP_RATE_HZ).ceil() as usize)
            .clamp(1, lags.saturating_sub(1) / 4);

        let threads = rayon::current_num_threads().max(1);
        let pool = (0..threads)
            .map(|_| {
                Mutex::new(Scratch {
                    prod: vec![Complex32::new(0.0, 0.0); n],
                    fft: vec![Complex32::new(0.0, 0.0); fft_scratch],
                    acc: vec![0.0; lags],
                    hist: vec![0; HIST_BINS],
                    replica: vec![0.0; n],
                    ramp: vec![Complex32::new(0.0, 0.0); n + 2 * lag_stride],
                    wiped: vec![0.0; 2 * (n + 2 * lag_stride)],
                    cands: Vec::with_capacity(2 * cfg.verify_candidates as usize + 2),
                    saved: vec![0.0; 2 * exclusion_lags + 1],
                })
            })
            .collect();
        let spectra = vec![Complex32::new(0.0, 0.0); block_starts.len() * sub * n];
        let period_len = if verify_k > 0 {
            (fs_hz * CA_CODE_PERIOD_S * 1.001).ceil() as usize + 2
        } else {
            0
        };
        Ok(Acquirer {
            plan: Plan {
                fs_hz,
                cfg: cfg.clone(),
                n,
                coherent_ms,
                coherent_s: n as f64 / fs_hz,
                lags,
                lag_period,
                sub,
                step_hz,
                inv,
                fwd,
                codes,
                signals,
                code_spectra,
                residual_phasors,
                block_starts,
                sets,
                span,
                exclusion_lags,
                verify_k,
                verify_m: cfg.verify_candidates as usize,
                lag_stride,
                verify_starts,
                first_span,
                replicas,
                hyp_phasors: verify::hypothesis_phasors(step_hz, n, fs_hz),
                avx2: crate::dsp::kernel::detected_isa() != crate::dsp::kernel::KernelIsa::Portable,
            },
            spectra,
            needed: vec![false; sub],
            pool,
            powers: Powers::default(),
            cands: Vec::new(),
            cancelled: Vec::with_capacity(64),
            tests: Vec::with_capacity(32),
            others: Vec::with_capacity(32),
            others_at: None,
            clean: vec![Complex32::new(0.0, 0.0); if verify_k > 0 { span - first_span } else { 0 }],
            cancel: (0..2)
                .map(|_| verify::CancelScratch::new(period_len))
                .collect(),
        })
    }

    /// The signals the last multiple-dwell search cancelled from its verification dwell (its
    /// strong GPS detections, the known signals and strong QZSS L1 C/A signals), code offsets
    /// at that search's first sample.
    pub fn cancelled(&self) -> &[CancelledSignal] {
        &self.cancelled
    }

    /// The detection test behind each outcome of the last [`Acquirer::search_with_known`] (and
    /// its wrappers), sorted by PRN like the outcomes: the dwell that decided, its metric and
    /// the threshold it was compared with.
    pub fn detection_tests(&self) -> &[DetectionTest] {
        &self.tests
    }

    /// Samples one search reads (from the first sample given).
    pub fn samples_needed(&self) -> usize {
        self.plan.span
    }

    /// Samples one search with `cfg` at `fs_hz` reads, without building the engine (to fit a
    /// configuration to a short input before [`Acquirer::new`]); the same errors as `new`.
    pub fn samples_needed_for(fs_hz: f64, cfg: &AcqConfig) -> Result<usize, AcqError> {
        check_rate_and_config(fs_hz, cfg)?;
        Ok(layout(fs_hz, cfg).span)
    }
    /// The Doppler grid step in use, Hz (`fs / (N·M)`).
    pub fn doppler_step_hz(&self) -> f64 {
        self.plan.step_hz
    }
    /// Coherent block length, samples (`N = round(fs·T)`).
    pub fn block_len(&self) -> usize {
        self.plan.n
    }
    /// The configuration this engine was built with.
    pub fn config(&self) -> &AcqConfig {
        &self.plan.cfg
    }
    /// Sample rate, Hz.
    pub fn fs_hz(&self) -> f64 {
        self.plan.fs_hz
    }

    /// Cold search of `prns` over ±`doppler_max_hz` and every code lag.
    pub fn cold(
        &mut self,
        samples: &[Complex32],
        at: SampleIndex,
        prns: &[Prn],
    ) -> Result<Vec<AcqOutcome>, AcqError> {
        let max = self.plan.cfg.doppler_max_hz;
        let reqs: Vec<SearchRequest> = prns.iter().map(|&p| SearchRequest::cold(p, max)).collect();
        self.search(samples, at, &reqs)
    }

    /// Periodic search for the PRNs 1-32 that are not in `found` (cold windows).
    pub fn search_missing(
        &mut self,
        samples: &[Complex32],
        at: SampleIndex,
        found: &[Prn],
    ) -> Result<Vec<AcqOutcome>, AcqError> {
        let prns: Vec<Prn> = Prn::all().filter(|p| !found.contains(p)).collect();
        self.cold(samples, at, &prns)
    }

    /// Search each request (cold or narrow) on `samples`, whose first sample is `at`.
    /// The block spectra are computed once and shared by all PRNs; PRNs run in parallel;
    /// the outcomes are sorted by PRN.
    pub fn search(
        &mut self,
        samples: &[Complex32],
        at: SampleIndex,
        requests: &[SearchRequest],
    ) -> Result<Vec<AcqOutcome>, AcqError> {
        self.search_with_known(samples, at, requests, &[])
    }

    /// [`Acquirer::search`], with signals whose state is already known (satellites the
    /// receiver tracks) cancelled from the verification dwell as well as the strong
    /// detections of this search (multiple dwell only; see the module doc). A known signal
    /// whose PRN is among the requests is ignored.
    pub fn search_with_known(
        &mut self,
        samples: &[Complex32],
        at: SampleIndex,
        requests: &[SearchRequest],
        known: &[KnownSignal],
    ) -> Result<Vec<AcqOutcome>, AcqError> {
        for k in known {
            if Prn::new(k.prn.0).is_none() {
                return Err(AcqError::Prn(k.prn.0));
            }
            if !(k.code_offset_samples.is_finite() && k.doppler_hz.abs() <= 100_000.0) {
                return Err(AcqError::InvalidConfig {
                    field: "known signal",
                    value: format!(
                        "{}: code offset {} samples, Doppler {} Hz",
                        k.prn, k.code_offset_samples, k.doppler_hz
                    ),
                    expected: "a finite code offset and a Doppler within ±100 kHz",
                });
            }
        }
        let plan = &self.plan;
        let verifying = plan.verify_k > 0;
        let refresh_others = verifying
            && plan.coherent_ms <= MAX_INTERFERER_COHERENT_MS
            && self.others_at.map_or(true, |t| {
                let refresh_s = if self.others.is_empty() {
                    INTERFERER_IDLE_REFRESH_S
                } else {
                    INTERFERER_REFRESH_S
                };
                at < t || (at - t) as f64 / plan.fs_hz > refresh_s
            });
        self.prepare(samples, requests, refresh_others)?;
        let plan = &self.plan;
        let (spectra, pool, powers) = (&self.spectra, &self.pool, self.powers);
        let raw = SampleView { samples, start: 0 };

        if self.cands.len() < requests.len() {
            self.cands.resize_with(requests.len(), Vec::new);
        }
        // First dwell of every request; a single dwell decides here, a multiple dwell verifies
        // the strong detections on the raw samples and keeps the others' candidates. With a
        // multiple dwell, the SBAS and QZSS codes are searched too, for strong signals to cancel.
        let (stages, others): (Vec<Stage>, Vec<Option<CancelledSignal>>) = rayon::join(
            || {
                requests
                    .par_iter()
                    .zip(self.cands.par_iter_mut())
                    .map(|(req, cands)| {
                        let mut s = lock_scratch(pool);
                        let code = req.prn.0 as usize - 1;
                        let fd =
                            plan.first_dwell(spectra, &mut s, req, code, DwellShape::FULL, None);
                        if !verifying || plan.passes_first(&fd, STRONG_PFA) {
                            let out = plan.decide(raw, samples, at, req.prn, &fd, &mut s, powers);
                            return Stage::Done(out.0, out.3);
                        }
                        cands.clear();
                        cands.extend_from_slice(&s.cands);
                        Stage::Pending(fd)
                    })
                    .collect()
            },
            || {
                if !refresh_others {
                    return Vec::new();
                }
                let cold = SearchRequest::cold(Prn(1), plan.cfg.doppler_max_hz);
                let blocks = INTERFERER_BLOCKS.min(plan.cfg.noncoherent as usize);
                (32..plan.codes.len())
                    .into_par_iter()
                    .map(|code| {
                        let signal = plan.signals[code];
                        let mut s = lock_scratch(pool);
                        let shape = DwellShape {
                            max_blocks: blocks,
                            row_stride: plan.sub as i64,
                            full: false,
                        };
                        let fd = plan.first_dwell(spectra, &mut s, &cold, code, shape, None);
                        plan.passes_first(&fd, STRONG_PFA).then(|| {
                            let r = plan.refine(samples, code, &fd.peak, None, &mut s.replica);
                            CancelledSignal {
                                signal,
                                code_offset_samples: r.code_offset_samples,
                                doppler_hz: r.doppler_hz,
                                cn0_dbhz: r.cn0_dbhz,
                            }
                        })
                    })
                    .collect()
            },
        );
        if refresh_others {
            self.others.clear();
            self.others.extend(others.into_iter().flatten());
            self.others_at = Some(at);
        }
        let plan = &self.plan;
        let mut view = raw;
        let mut verify_powers = powers;
        self.cancelled.clear();
        if stages.iter().any(|st| matches!(st, Stage::Pending(_))) {
            let searched = |p: Prn| requests.iter().any(|r| r.prn == p);
            self.cancelled.extend(
                stages
                    .iter()
                    .filter_map(|st| match st {
                        Stage::Done(AcqOutcome::Found(r), _) => Some(CancelledSignal {
                            signal: L1Signal::Gps(r.prn),
                            code_offset_samples: r.code_offset_samples,
                            doppler_hz: r.doppler_hz,
                            cn0_dbhz: r.cn0_dbhz,
                        }),
                        _ => None,
                    })
                    .chain(
                        known
                            .iter()
                            .filter(|k| !searched(k.prn))
                            .map(|k| CancelledSignal {
                                signal: L1Signal::Gps(k.prn),
                                code_offset_samples: k.code_offset_samples,
                                doppler_hz: k.doppler_hz,
                                cn0_dbhz: f64::NAN,
                            }),
                    )
                    .chain(self.others.iter().map(|c| CancelledSignal {
                        code_offset_samples: code_offset_moved(
                            c.code_offset_samples,
                            c.doppler_hz,
                            self.others_at.unwrap_or(at),
                            at,
                            plan.fs_hz,
                        ),
                        ..*c
                    })),
            );
            if !self.cancelled.is_empty() {
                let lo = plan.first_span;
                self.clean.copy_from_slice(&samples[lo..plan.span]);
                // The two halves of the span in parallel (a code period across the middle is
                // projected in two parts, each on its own samples).
                let mid = self.clean.len() / 2;
                let (first, second) = self.clean.split_at_mut(mid);
                let (s0, s1) = self.cancel.split_at_mut(1);
                let cancelled = &self.cancelled;
                let cancel_all =
                    |buf: &mut [Complex32], at: usize, scratch: &mut verify::CancelScratch| {
                        for k in cancelled {
                            verify::cancel_known(
                                plan.avx2,
                                buf,
                                at,
                                plan.fs_hz,
                                &plan.codes[plan.code_index(k.signal)],
                                k.code_offset_samples,
                                k.doppler_hz,
                                scratch,
                            );
                        }
                    };
                rayon::join(
                    || cancel_all(first, lo, &mut s0[0]),
                    || cancel_all(second, lo + mid, &mut s1[0]),
                );
                verify_powers.verify = mean_power(&self.clean);
                view = SampleView {
                    samples: &self.clean,
                    start: lo,
                };
            }
        }
        let mut decided: Vec<(AcqOutcome, DetectionTest)> = stages
            .into_par_iter()
            .zip(requests.par_iter())
            .zip(self.cands.par_iter())
            .map(|((stage, req), cands)| match stage {
                Stage::Done(o, t) => (o, t),
                Stage::Pending(fd) => {
                    let mut s = lock_scratch(pool);
                    s.cands.clear();
                    s.cands.extend_from_slice(cands);
                    let d = plan.decide(view, samples, at, req.prn, &fd, &mut s, verify_powers);
                    (d.0, d.3)
                }
            })
            .collect();
        decided.sort_by_key(|(o, _)| o.prn());
        let (mut out, mut tests): (Vec<AcqOutcome>, Vec<DetectionTest>) =
            decided.into_iter().unzip();
        reject_cross_correlations(&mut out, &mut tests);
        self.tests = tests;
        Ok(out)
    }

    /// The full delay-Doppler surface and outcome of one request (allocates the surface; for
    /// plots and tests, not for the receiver's loop).
    pub fn surface(
        &mut self,
        samples: &[Complex32],
        at: SampleIndex,
        request: &SearchRequest,
    ) -> Result<AcqSurface, AcqError> {
        self.prepare(samples, std::slice::from_ref(request), false)?;
        let mut all = Vec::new();
        let mut guard = self.pool[0].lock().unwrap_or_else(|e| e.into_inner());
        let fd = self.plan.first_dwell(
            &self.spectra,
            &mut guard,
            request,
            request.prn.0 as usize - 1,
            DwellShape::FULL,
            Some(&mut all),
        );
        let raw = SampleView { samples, start: 0 };
        let (outcome, set, noise_mean, _) =
            self.plan
                .decide(raw, samples, at, request.prn, &fd, &mut guard, self.powers);
        let (lo, hi) = self.plan.row_range(&request.doppler);
        let rows = (hi - lo + 1) as usize;
        let per_set = rows * self.plan.lags;
        Ok(AcqSurface {
            prn: request.prn,
            doppler_hz: (lo..=hi).map(|i| i as f64 * self.plan.step_hz).collect(),
            lags: self.plan.lags,
            power: all[set * per_set..(set + 1) * per_set].to_vec(),
            noise_mean,
            outcome,
        })
    }

    /// Check the input and compute the block spectra for the residuals the requests need.
    /// `whole_bins`: the residual-0 spectra are needed too (the SBAS and QZSS search).
    fn prepare(
        &mut self,
        samples: &[Complex32],
        requests: &[SearchRequest],
        whole_bins: bool,
    ) -> Result<(), AcqError> {
        let plan = &self.plan;
        if samples.len() < plan.span {
            return Err(AcqError::TooFewSamples {
                needed: plan.span,
                got: samples.len(),
            });
        }
        self.needed.iter_mut().for_each(|b| *b = false);
        self.needed[0] = whole_bins;
        for req in requests {
            if Prn::new(req.prn.0).is_none() {
                return Err(AcqError::Prn(req.prn.0));
            }
            let w = &req.doppler;
            if !(w.center_hz.is_finite()
                && w.half_width_hz.is_finite()
                && (0.0..=50_000.0).contains(&w.half_width_hz)
                && w.center_hz.abs() <= 100_000.0)
            {
                return Err(AcqError::InvalidConfig {
                    field: "doppler window",
                    value: format!("{} ± {} Hz", w.center_hz, w.half_width_hz),
                    expected: "a finite centre within ±100 kHz and half-width in [0, 50000] Hz",
                });
            }
            if let CodeWindow::Around {
                offset_samples,
                half_width_samples,
            } = req.code
            {
                if !(offset_samples.is_finite()
                    && half_width_samples.is_finite()
                    && half_width_samples >= 0.0)
                {
                    return Err(AcqError::InvalidConfig {
                        field: "code window",
                        value: format!("{offset_samples} ± {half_width_samples} samples"),
                        expected: "a finite offset and a non-negative half-width",
                    });
                }
            }
            let (lo, hi) = plan.row_range(w);
            if hi - lo + 1 >= plan.sub as i64 {
                self.needed.iter_mut().for_each(|b| *b = true);
            } else {
                for i in lo..=hi {
                    self.needed[i.rem_euclid(plan.sub as i64) as usize] = true;
                }
            }
        }
        if plan.verify_k > 0 {
            self.powers = Powers {
                first: mean_power(&samples[..plan.first_span]),
                verify: mean_power(&samples[plan.first_span..plan.span]),
            };
        }
        let (n, sub) = (plan.n, plan.sub);
        let (needed, pool) = (&self.needed, &self.pool);
        self.spectra
            .par_chunks_mut(n)
            .enumerate()
            .for_each(|(idx, out)| {
                let (block, j) = (idx / sub, idx % sub);
                if !needed[j] {
                    return;
                }
                let start = plan.block_starts[block];
                let x = &samples[start..start + n];
                let ph = &plan.residual_phasors[j * n..(j + 1) * n];
                for ((o, s), p) in out.iter_mut().zip(x).zip(ph) {
                    *o = s * p;
                }
                plan.fwd
                    .process_with_scratch(out, &mut lock_scratch(pool).fft);
            });
        Ok(())
    }
}

/// The SBAS and QZSS signals, in the order of their codes after GPS PRN 1-32.
fn other_signals() -> impl Iterator<Item = L1Signal> {
    OTHER_L1CA_PRNS.into_iter().flatten().map(|p| {
        if p < 183 {
            L1Signal::Sbas(p)
        } else {
            L1Signal::Qzss(p)
        }
    })
}

/// This thread's work buffers (a poisoned lock only means another search panicked; every
/// buffer is rewritten before it is read).
fn lock_scratch(pool: &[Mutex<Scratch>]) -> std::sync::MutexGuard<'_, Scratch> {
    let slot = rayon::current_thread_index().unwrap_or(0) % pool.len();
    pool[slot].lock().unwrap_or_else(|e| e.into_inner())
}

/// Mean `|x|²`.
fn mean_power(x: &[Complex32]) -> f64 {
    x.iter().map(|v| v.norm_sqr() as f64).sum::<f64>() / x.len().max(1) as f64
}

/// Turn detections that are cross-correlation images of a much stronger detection in the same
/// search into [`AcqOutcome::NotFound`]: the C/A codes' cross-correlation peaks are at most
/// about -21 dB (Kaplan & Hegarty 2nd ed. 3.2), and because the codes repeat every 1 ms they
/// appear at Doppler offsets that are whole multiples of 1 kHz from the strong signal. A
/// detection at least [`XCORR_POWER_RATIO_DB`] weaker (in `metric − 1`, proportional to the
/// signal power) within [`XCORR_DOPPLER_TOL_HZ`] of such an offset is rejected. With thermal
/// noise this only matters above ~55 dB-Hz (simulated or noise-free signals).
/// `tests` (the detection test of each outcome) get the stronger satellite in `image_of`.
fn reject_cross_correlations(out: &mut [AcqOutcome], tests: &mut [DetectionTest]) {
    let strong: Vec<AcqResult> = out.iter().filter_map(|o| o.found().copied()).collect();
    let ratio = 10f64.powf(-XCORR_POWER_RATIO_DB / 10.0);
    for (o, t) in out.iter_mut().zip(tests.iter_mut()) {
        let AcqOutcome::Found(r) = *o else { continue };
        let image = strong.iter().find(|s| {
            let df_khz = (r.doppler_hz - s.doppler_hz) / 1000.0;
            let off_line_hz = (df_khz - df_khz.round()).abs() * 1000.0;
            s.prn != r.prn
                && (r.metric - 1.0) <= (s.metric - 1.0) * ratio
                && off_line_hz <= XCORR_DOPPLER_TOL_HZ
        });
        if let Some(s) = image {
            *o = AcqOutcome::NotFound {
                prn: r.prn,
                metric: r.metric,
            };
            t.image_of = Some(s.prn);
        }
    }
}

/// Best lag in the searched window (two circular segments) and its value.
#[inline]
fn window_argmax(
    acc: &[f32],
    seg1: &std::ops::Range<usize>,
    seg2: &std::ops::Range<usize>,
) -> (usize, f32) {
    let (i1, v1) = argmax(&acc[seg1.clone()]);
    let (i2, v2) = argmax(&acc[seg2.clone()]);
    if v2 > v1 {
        (i2, v2)
    } else {
        (seg1.start + i1, v1)
    }
}

/// Insert a first-dwell candidate into `cands` (sorted strongest first, at most `max`): a
/// candidate within one Doppler row and `band` lags of a kept one is the same peak, and only
/// the stronger of the two is kept.
fn push_candidate(cands: &mut Vec<SetPeak>, c: SetPeak, max: usize, band: usize, lags: usize) {
    if !c.metric.is_finite() {
        return;
    }
    let same = cands.iter().position(|k| {
        let d = (k.lag + lags - c.lag) % lags;
        k.set == c.set && (k.row - c.row).abs() <= 1 && d.min(lags - d) <= band
    });
    match same {
        Some(i) if cands[i].metric >= c.metric => return,
        Some(i) => {
            cands.remove(i);
        }
        None if cands.len() >= max && cands[max - 1].metric >= c.metric => return,
        None => {}
    }
    let at = cands.partition_point(|k| k.metric >= c.metric);
    cands.insert(at, c);
    cands.truncate(max);
}

/// `out[k] = x[(k + shift) mod n] · code[k]`: the spectrum shifted down by `shift` bins (a
/// wipe-off of `shift·fs/N` Hz) times the conjugate code spectrum.
#[inline]
fn shifted_product(x: &[Complex32], shift: usize, code: &[Complex32], out: &mut [Complex32]) {
    let n = x.len();
    let (head, tail) = out.split_at_mut(n - shift);
    for ((o, xv), c) in head.iter_mut().zip(&x[shift..]).zip(&code[..n - shift]) {
        *o = xv * c;
    }
    for ((o, xv), c) in tail.iter_mut().zip(&x[..shift]).zip(&code[n - shift..]) {
        *o = xv * c;
    }
}

/// Index and value of the largest element (first index on ties; `(0, -inf)` when empty). The
/// maximum is found with eight independent lanes (vectorisable), then its first position.
#[inline]
fn argmax(v: &[f32]) -> (usize, f32) {
    let mut lanes = [f32::NEG_INFINITY; 8];
    let chunks = v.chunks_exact(8);
    let rest = chunks.remainder();
    for c in chunks {
        for (m, &x) in lanes.iter_mut().zip(c) {
            *m = if x > *m { x } else { *m };
        }
    }
    let mut max = lanes.iter().copied().fold(f32::NEG_INFINITY, f32::max);
    for &x in rest {
        max = if x > max { x } else { max };
    }
    match v.iter().position(|&x| x == max) {
        Some(i) => (i, max),
        None => (0, f32::NEG_INFINITY),
    }
}

impl Plan {
    /// Index of a signal's code in [`Plan::codes`].
    fn code_index(&self, signal: L1Signal) -> usize {
        self.signals.iter().position(|&s| s == signal).unwrap_or(0)
    }

    /// Grid rows (indices of `step_hz`) inside a Doppler window; at least the nearest one.
    fn row_range(&self, w: &DopplerWindow) -> (i64, i64) {
        let lo = ((w.center_hz - w.half_width_hz) / self.step_hz - 1e-9).ceil() as i64;
        let hi = ((w.center_hz + w.half_width_hz) / self.step_hz + 1e-9).floor() as i64;
        if hi < lo {
            let c = (w.center_hz / self.step_hz).round() as i64;
            (c, c)
        } else {
            (lo, hi)
        }
    }

    /// The searched lags as a circular range `(start, len)` in `[0, lags)`.
    fn lag_window(&self, code: &CodeWindow) -> (usize, usize) {
        match *code {
            CodeWindow::Full => (0, self.lags),
            CodeWindow::Around {
                offset_samples,
                half_width_samples,
            } => {
                let len = ((2.0 * half_width_samples).ceil() as usize + 1).min(self.lags);
                let start = (offset_samples - half_width_samples)
                    .floor()
                    .rem_euclid(self.lag_period) as usize;
                (start.min(self.lags - 1), len)
            }
        }
    }

    /// Scan the first-dwell surface of one request: the best peak over the sets, its set and
    /// the cells searched; with a verification dwell, its candidates are left in `s.cands`.
    /// `shape` limits the blocks and rows (see [`DwellShape`]). With `surface`, every row of
    /// every set is appended to it. Runs the AVX2 build when the CPU has it.
    fn first_dwell(
        &self,
        spectra: &[Complex32],
        s: &mut Scratch,
        req: &SearchRequest,
        code: usize,
        shape: DwellShape,
        surface: Option<&mut Vec<f32>>,
    ) -> FirstDwell {
        #[cfg(target_arch = "x86_64")]
        if self.avx2 {
            // SAFETY: AVX2 and FMA were detected at construction.
            return unsafe { self.first_dwell_avx2(spectra, s, req, code, shape, surface) };
        }
        self.first_dwell_body(spectra, s, req, code, shape, surface)
    }

    /// [`Plan::first_dwell`] compiled for AVX2 and FMA.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn first_dwell_avx2(
        &self,
        spectra: &[Complex32],
        s: &mut Scratch,
        req: &SearchRequest,
        code: usize,
        shape: DwellShape,
        surface: Option<&mut Vec<f32>>,
    ) -> FirstDwell {
        self.first_dwell_body(spectra, s, req, code, shape, surface)
    }

    #[inline(always)]
    fn first_dwell_body(
        &self,
        spectra: &[Complex32],
        s: &mut Scratch,
        req: &SearchRequest,
        code: usize,
        shape: DwellShape,
        mut surface: Option<&mut Vec<f32>>,
    ) -> FirstDwell {
        let DwellShape {
            max_blocks,
            row_stride,
            full,
        } = shape;
        let (n, lags, sub) = (self.n, self.lags, self.sub as i64);
        let code_spec = &self.code_spectra[code * n..(code + 1) * n];
        let (lo, hi) = self.row_range(&req.doppler);
        let row_stride = row_stride.max(1);
        let in_stride = move |i: &i64| i.rem_euclid(row_stride) == 0;
        let rows = (lo..=hi).filter(in_stride).count().max(1);
        let (w_start, w_len) = self.lag_window(&req.code);
        let seg1 = w_start..(w_start + w_len).min(lags);
        let seg2 = 0..(w_start + w_len).saturating_sub(lags);
        let verifying = self.verify_k > 0 && full;
        s.cands.clear();

        let mut best_set = 0usize;
        let mut best: Option<SetPeak> = None;
        for (set_idx, &(b0, b1)) in self.sets.iter().enumerate() {
            let b1 = b1.min(b0.saturating_add(max_blocks.max(1)));
            let k = (b1 - b0) as f64;
            let mut peak = SetPeak {
                value: f32::NEG_INFINITY,
                row: lo,
                lag: w_start,
                left: 0.0,
                right: 0.0,
                noise_mean: 0.0,
                metric: f64::NEG_INFINITY,
                k_eff: k,
                set: set_idx,
            };
            let e = self.exclusion_lags;
            let k_start = peak.k_eff;
            // Pooled second moment of the noise cells, each normalised by its row mean.
            let mut norm_second_moment = 0.0f64;
            s.hist.iter_mut().for_each(|h| *h = 0);
            let noise_cells = (lags - (2 * e + 1)) as f64;
            for i in (lo..=hi).filter(in_stride) {
                let shift = i.div_euclid(sub).rem_euclid(n as i64) as usize;
                let j = i.rem_euclid(sub) as usize;
                s.acc.iter_mut().for_each(|a| *a = 0.0);
                for b in b0..b1 {
                    let off = (b * self.sub + j) * n;
                    shifted_product(&spectra[off..off + n], shift, code_spec, &mut s.prod);
                    self.inv.process_with_scratch(&mut s.prod, &mut s.fft);
                    for (a, y) in s.acc.iter_mut().zip(&s.prod[..lags]) {
                        *a += y.norm_sqr();
                    }
                }
                let (lag, value) = window_argmax(&s.acc, &seg1, &seg2);
                // Noise floor of this row: its lags farther than the exclusion band from its
                // peak (row-wise, so a Doppler-dependent floor, e.g. from a DC offset or a
                // narrow-band interferer, does not masquerade as a signal).
                let (total, total_sq) = s.acc.iter().fold((0.0f64, 0.0f64), |(t, q), &a| {
                    let a = a as f64;
                    (t + a, q + a * a)
                });
                let (excluded, excluded_sq) = (0..=2 * e)
                    .map(|d| s.acc[(lag + lags + d - e) % lags] as f64)
                    .fold((0.0f64, 0.0f64), |(t, q), a| (t + a, q + a * a));
                let noise_mean = (total - excluded) / noise_cells;
                if noise_mean > 0.0 {
                    norm_second_moment +=
                        (total_sq - excluded_sq) / (noise_cells * noise_mean * noise_mean);
                }
                if noise_mean > 0.0 && full {
                    let scale = (1.0 / (noise_mean * HIST_BIN_WIDTH)) as f32;
                    let top = (HIST_BINS - 1) as f32;
                    for &a in s.acc.iter() {
                        s.hist[(a * scale).min(top) as usize] += 1;
                    }
                    for d in 0..=2 * e {
                        let a = s.acc[(lag + lags + d - e) % lags];
                        s.hist[(a * scale).min(top) as usize] -= 1;
                    }
                }
                let cell = |lag: usize, value: f32, acc: &[f32]| SetPeak {
                    value,
                    row: i,
                    lag,
                    left: acc[(lag + lags - 1) % lags],
                    right: acc[(lag + 1) % lags],
                    noise_mean,
                    metric: if noise_mean > 0.0 {
                        value as f64 / noise_mean
                    } else {
                        0.0
                    },
                    k_eff: k_start,
                    set: set_idx,
                };
                let row_peak = cell(lag, value, &s.acc);
                if row_peak.metric > peak.metric {
                    peak = row_peak;
                }
                if let Some(surf) = surface.as_deref_mut() {
                    surf.extend_from_slice(&s.acc);
                }
                if verifying {
                    push_candidate(&mut s.cands, row_peak, self.verify_m, e, lags);
                    // The row's second peak, outside the band of its first.
                    for d in 0..=2 * e {
                        let k = (lag + lags + d - e) % lags;
                        s.saved[d] = s.acc[k];
                        s.acc[k] = f32::NEG_INFINITY;
                    }
                    let (lag2, value2) = window_argmax(&s.acc, &seg1, &seg2);
                    if value2.is_finite() {
                        let second = cell(lag2, value2, &s.acc);
                        push_candidate(&mut s.cands, second, self.verify_m, e, lags);
                    }
                    for d in 0..=2 * e {
                        s.acc[(lag + lags + d - e) % lags] = s.saved[d];
                    }
                }
            }
            // Moment-matched Gamma shape of the noise cells: K for Gaussian noise, fewer when
            // strong satellites' cross-correlations or non-stationary noise widen the spread.
            let variance = norm_second_moment / rows as f64 - 1.0;
            if variance > 0.0 {
                peak.k_eff = (1.0 / variance).clamp(MIN_K_EFF, k);
            }
            // Tail-matched shape: the Gamma whose survival equals the empirical exceedance
            // fraction at a high level of the noise histogram; keep the smaller (heavier) one.
            let total_cells = noise_cells * rows as f64;
            if total_cells >= MIN_TAIL_CELLS && full {
                let k_tail = tail_matched_shape(&s.hist, total_cells, k);
                peak.k_eff = peak.k_eff.min(k_tail);
            }
            for c in s.cands.iter_mut().filter(|c| c.set == set_idx) {
                c.k_eff = peak.k_eff;
            }
            if best.map_or(true, |b| peak.metric > b.metric) {
                best = Some(peak);
                best_set = set_idx;
            }
        }
        FirstDwell {
            peak: best.expect("at least one block set"),
            set: best_set,
            cells: rows * w_len * self.sets.len(),
        }
    }

    /// Whether the first dwell alone passes the CFAR threshold for `pfa`.
    fn passes_first(&self, fd: &FirstDwell, pfa: f64) -> bool {
        let threshold = detect::metric_threshold(pfa, fd.cells, fd.peak.k_eff);
        fd.peak.metric.is_finite() && fd.peak.metric > threshold
    }

    /// The outcome of one request after its first dwell: single dwell, the CFAR threshold on
    /// the first dwell; multiple dwell, the verification of `s.cands` on `view`. Returns the
    /// outcome, the kept set, its noise mean and the detection test that decided.
    #[allow(clippy::too_many_arguments)]
    fn decide(
        &self,
        view: SampleView,
        samples: &[Complex32],
        at: SampleIndex,
        prn: Prn,
        fd: &FirstDwell,
        s: &mut Scratch,
        powers: Powers,
    ) -> (AcqOutcome, usize, f64, DetectionTest) {
        // The first dwell's test (its threshold is computed only when that dwell decides).
        let first_test = || DetectionTest {
            prn,
            dwell: DwellKind::First,
            coherent_ms: self.cfg.coherent_ms,
            noncoherent: self.cfg.noncoherent,
            metric: fd.peak.metric,
            threshold: detect::metric_threshold(self.cfg.pfa, fd.cells, fd.peak.k_eff),
            image_of: None,
        };
        let (chosen, test) = if self.verify_k > 0 {
            let v = self.verify_candidates(view, prn, s, powers);
            let test = match v.test {
                Some((metric, threshold)) => DetectionTest {
                    prn,
                    dwell: DwellKind::Verification,
                    coherent_ms: self.cfg.coherent_ms,
                    noncoherent: self.verify_k as u32,
                    metric,
                    threshold,
                    image_of: None,
                },
                None => first_test(),
            };
            (v.passed.map(|(c, v)| (c, Some(v))), test)
        } else {
            let test = first_test();
            let passed = test.metric.is_finite() && test.metric > test.threshold;
            (passed.then_some((fd.peak, None)), test)
        };
        match chosen {
            None => (
                AcqOutcome::NotFound {
                    prn,
                    metric: fd.peak.metric,
                },
                fd.set,
                fd.peak.noise_mean,
                test,
            ),
            Some((c, v)) => {
                let r = self.refine(samples, prn.0 as usize - 1, &c, v, &mut s.replica);
                let result = AcqResult {
                    prn,
                    at,
                    code_phase_chips: r.code_phase_chips,
                    code_offset_samples: r.code_offset_samples,
                    doppler_hz: r.doppler_hz,
                    metric: c.metric,
                    cn0_dbhz: r.cn0_dbhz,
                };
                (AcqOutcome::Found(result), c.set, c.noise_mean, test)
            }
        }
    }

    /// The verification dwell: the candidates in `s.cands` (strongest first) are tested on
    /// fresh samples, each over `LAGS × HYPOTHESES` cells around it, against the threshold for
    /// the configured Pfa over all the cells of all candidates; the first that passes is
    /// returned. The noise floor is the candidate row's first-dwell floor scaled by the number
    /// of blocks and by the ratio of the mean sample powers of the two dwells. Runs the AVX2
    /// build when the CPU has it.
    fn verify_candidates(
        &self,
        view: SampleView,
        prn: Prn,
        s: &mut Scratch,
        powers: Powers,
    ) -> VerifyOutcome {
        #[cfg(target_arch = "x86_64")]
        if self.avx2 {
            // SAFETY: AVX2 and FMA were detected at construction.
            return unsafe { self.verify_candidates_avx2(view, prn, s, powers) };
        }
        self.verify_candidates_body(view, prn, s, powers)
    }

    /// [`Plan::verify_candidates`] compiled for AVX2 and FMA.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn verify_candidates_avx2(
        &self,
        view: SampleView,
        prn: Prn,
        s: &mut Scratch,
        powers: Powers,
    ) -> VerifyOutcome {
        self.verify_candidates_body(view, prn, s, powers)
    }

    #[inline(always)]
    fn verify_candidates_body(
        &self,
        view: SampleView,
        prn: Prn,
        s: &mut Scratch,
        powers: Powers,
    ) -> VerifyOutcome {
        let (n, stride) = (self.n, self.lag_stride);
        let k1 = self.cfg.noncoherent as f64;
        let k2 = self.verify_k as f64;
        let cells = s.cands.len() * verify::LAGS * verify::HYPOTHESES.len();
        let power_ratio = if powers.first > 0.0 {
            powers.verify / powers.first
        } else {
            1.0
        };
        let p = prn.0 as usize - 1;
        let replica = &self.replicas[p * n..(p + 1) * n];
        let period_ms = self.fs_hz * CA_CODE_PERIOD_S;
        let cands = std::mem::take(&mut s.cands);
        let mut found = None;
        // The failed test that came closest: (metric, threshold).
        let mut closest: Option<(f64, f64)> = None;
        for c in &cands {
            let noise = c.noise_mean * (k2 / k1) * power_ratio;
            if noise.is_nan() || noise <= 0.0 {
                continue;
            }
            let threshold =
                detect::metric_threshold(self.cfg.pfa, cells, (k2 * c.k_eff / k1).max(MIN_K_EFF));
            let doppler_hz = c.row as f64 * self.step_hz;
            verify::fill_ramp(doppler_hz, self.fs_hz, &mut s.ramp);
            // Code starts: the candidate lag referred to `at` (code Doppler drift over the
            // first dwell taken out), then every code period of the Doppler-shifted code.
            let (b0, b1) = self.sets[c.set];
            let t_mid_samples = (b0..b1)
                .map(|b| self.block_starts[b] as f64 + 0.5 * n as f64)
                .sum::<f64>()
                / (b1 - b0) as f64;
            let c0 = c.lag as f64 + doppler_hz / L1_HZ * t_mid_samples;
            let period = period_ms / (1.0 + doppler_hz / L1_HZ);
            let mut power = [[0.0f32; verify::LAGS]; 4];
            let starts = &self.verify_starts[c.set * self.verify_k..(c.set + 1) * self.verify_k];
            for &nominal in starts {
                let m = ((nominal as f64 - c0) / period).ceil();
                let cs = (c0 + m * period).round() as usize;
                let Some(x) = view.get(cs - stride, n + 2 * stride) else {
                    continue;
                };
                verify::accumulate_block(
                    x,
                    &s.ramp,
                    replica,
                    stride,
                    &self.hyp_phasors,
                    &mut s.wiped,
                    &mut power,
                );
            }
            let (h, best) = power
                .iter()
                .enumerate()
                .map(|(h, r)| (h, r.iter().fold(0.0f32, |a, &b| a.max(b))))
                .fold((0, 0.0f32), |a, b| if b.1 > a.1 { b } else { a });
            let metric = best as f64 / noise;
            if metric > threshold {
                let v = Verified {
                    offset_hz: verify::HYPOTHESES[h] * self.step_hz,
                    power: power[h],
                    noise_mean: noise,
                };
                found = Some((*c, v, metric, threshold));
                break;
            }
            if closest.map_or(true, |(m, t)| metric / threshold > m / t) {
                closest = Some((metric, threshold));
            }
        }
        s.cands = cands;
        match found {
            Some((c, v, metric, threshold)) => VerifyOutcome {
                passed: Some((c, v)),
                test: Some((metric, threshold)),
            },
            None => VerifyOutcome {
                passed: None,
                test: closest,
            },
        }
    }

    /// Sub-sample code offset, residual Doppler, code-drift correction to the first sample,
    /// C/N0, for the code at index `code` of [`Plan::codes`].
    fn refine(
        &self,
        samples: &[Complex32],
        code: usize,
        peak: &SetPeak,
        verified: Option<Verified>,
        replica: &mut [f32],
    ) -> Refined {
        let set = peak.set;
        let (delta_first, peak_power) = refine::triangle_peak(peak.left, peak.value, peak.right);
        // With a verification dwell on the same lag grid (stride 1), both dwells' powers go
        // into the code fit, and the Doppler starts from the verified hypothesis.
        // The noise floor of the summed cells is taken out before the fit (it flattens the
        // triangle).
        let delta = match verified {
            Some(v) if self.lag_stride == 1 => {
                let floor = (peak.noise_mean + v.noise_mean) as f32;
                refine::triangle_peak_any(
                    peak.left + v.power[0] - floor,
                    peak.value + v.power[1] - floor,
                    peak.right + v.power[2] - floor,
                )
            }
            _ => delta_first,
        };
        let lag = (peak.lag as f64 + delta).rem_euclid(self.lag_period);
        let row_hz = peak.row as f64 * self.step_hz;
        let coarse_hz = row_hz + verified.map_or(0.0, |v| v.offset_hz);
        let max_residual_hz = if verified.is_some() {
            0.5 * self.step_hz
        } else {
            self.step_hz
        };
        let (b0, b1) = self.sets[set];
        let period_samples = self.fs_hz * CA_CODE_PERIOD_S;
        let chunk_len = (period_samples.floor() as usize).min(self.n);
        let verify_blocks: &[usize] = if verified.is_some() {
            &self.verify_starts[set * self.verify_k..(set + 1) * self.verify_k]
        } else {
            &[]
        };
        let chunk_starts = (b0..b1)
            .map(|b| self.block_starts[b])
            .chain(verify_blocks.iter().copied())
            .flat_map(|start| {
                (0..self.coherent_ms)
                    .map(move |q| start + (q as f64 * period_samples).round() as usize)
            });
        let residual_hz = refine::residual_doppler_hz(
            samples,
            chunk_starts,
            chunk_len,
            period_samples,
            self.fs_hz,
            coarse_hz,
            lag,
            &self.codes[code],
            replica,
        )
        .unwrap_or(0.0)
        .clamp(-max_residual_hz, max_residual_hz);
        let doppler_hz = coarse_hz + residual_hz;

        // The lag is the average over the kept blocks; the code runs fast by f_D/L1, so the
        // code start moves earlier by (f_D/L1)·fs samples per second: refer it back to `at`.
        let t_mid_s = (b0..b1)
            .map(|b| (self.block_starts[b] as f64 + 0.5 * self.n as f64) / self.fs_hz)
            .sum::<f64>()
            / (b1 - b0) as f64;
        let code_offset_samples =
            (lag + doppler_hz / L1_HZ * t_mid_s * self.fs_hz).rem_euclid(period_samples);
        let code_phase_chips = (CA_CODE_LENGTH as f64
            - code_offset_samples * CA_CHIP_RATE_HZ / self.fs_hz)
            .rem_euclid(CA_CODE_LENGTH as f64);

        // C/N0: E[metric] = 1 + (C/N0)·T at the true cell; undo the Doppler scalloping of the
        // peak row and use the interpolated peak.
        let x = (doppler_hz - row_hz) * self.coherent_s;
        let sinc = if x.abs() < 1e-9 {
            1.0
        } else {
            (std::f64::consts::PI * x).sin() / (std::f64::consts::PI * x)
        };
        let metric_corrected = peak_power / peak.noise_mean / (sinc * sinc).max(0.1);
        let cn0_dbhz = 10.0 * ((metric_corrected - 1.0).max(1e-3) / self.coherent_s).log10();
        Refined {
            code_phase_chips,
            code_offset_samples,
            doppler_hz,
            cn0_dbhz,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn argmax_first_of_ties_and_tail() {
        let v: Vec<f32> = (0..37).map(|i| ((i * 7) % 11) as f32).collect();
        let (i, m) = argmax(&v);
        assert_eq!(m, 10.0);
        assert_eq!(i, v.iter().position(|&x| x == 10.0).unwrap());
        let mut w = vec![0.0f32; 19];
        w[18] = 5.0;
        assert_eq!(argmax(&w), (18, 5.0));
        assert_eq!(argmax(&[]).1, f32::NEG_INFINITY);
    }

    #[test]
    fn shifted_product_is_a_circular_shift() {
        let n = 10;
        let x: Vec<Complex32> = (0..n).map(|k| Complex32::new(k as f32, 1.0)).collect();
        let c: Vec<Complex32> = (0..n).map(|k| Complex32::new(1.0, k as f32)).collect();
        let mut out = vec![Complex32::new(0.0, 0.0); n];
        for shift in 0..n {
            shifted_product(&x, shift, &c, &mut out);
            for k in 0..n {
                assert_eq!(out[k], x[(k + shift) % n] * c[k]);
            }
        }
    }
}
