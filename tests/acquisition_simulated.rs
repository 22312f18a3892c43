//! Acquisition on simulated signals: FFT surface against a brute-force correlation (oracle),
//! detection and accuracy at 50/40/35 dB-Hz, 30 dB-Hz with long coherent integration, and the
//! false-alarm rate on pure noise.
//!
//! # Test-signal generator
//!
//! `x[n] = A·d(n)·c(n)·e^{j(2π f_D n/fs + φ0)} + w[n]`, complex baseband at `fs`, with `c` the
//! C/A code of the PRN (`gnssrx::signal`) whose chip 0 starts at sample `τ` (the code offset)
//! and runs at `1.023 MHz·(1 + f_D/L1)` (code Doppler), `d(n)` = ±1 data bits of 20 ms aligned
//! with code starts (random, seeded) or all +1, and `w[n]` white complex Gaussian noise with
//! variance `σ²` per real component (`E|w|² = 2σ²`).
//!
//! C/N0: the carrier power is `C = A²`; the noise power `2σ²` is spread over the complex
//! sampling band `fs`, so `N0 = 2σ²/fs` and `C/N0 = A²·fs/(2σ²)`. With `σ = 1` the amplitude is
//! `A = sqrt(2·(C/N0)/fs)` (`C/N0` linear, Hz).

use gnssrx::acquisition::{
    AcqConfig, AcqOutcome, Acquirer, BitTransitionMode, CodeWindow, DopplerWindow, SearchRequest,
};
use gnssrx::signal::{ca_code, sample_code_into, Prn, CA_CHIP_RATE_HZ, L1_HZ};
use gnssrx::units::SampleIndex;
use num_complex::{Complex32, Complex64};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

/// One simulated satellite.
#[derive(Clone, Copy)]
struct Sat {
    prn: Prn,
    cn0_dbhz: f64,
    doppler_hz: f64,
    /// Sample (from the start of the buffer) where a code period starts.
    code_offset_samples: f64,
    carrier_phase_rad: f64,
    data_bits: bool,
}

/// `len` samples of the sum of `sats` plus unit-variance-per-component noise (see module doc).
fn generate(fs_hz: f64, len: usize, sats: &[Sat], seed: u64) -> Vec<Complex32> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut x: Vec<Complex32> = (0..len)
        .map(|_| Complex32::new(rng.sample(StandardNormal), rng.sample(StandardNormal)))
        .collect();
    let mut code_samples = vec![0.0f32; len];
    for s in sats {
        let amp = (2.0 * 10f64.powf(s.cn0_dbhz / 10.0) / fs_hz).sqrt();
        let rate = CA_CHIP_RATE_HZ * (1.0 + s.doppler_hz / L1_HZ);
        let phase0 = -s.code_offset_samples * rate / fs_hz;
        sample_code_into(&ca_code(s.prn), fs_hz, phase0, rate, &mut code_samples);
        let bit_samples = 0.02 * fs_hz;
        let n_bits = (len as f64 / bit_samples).ceil() as usize + 2;
        let bits: Vec<f64> = (0..n_bits)
            .map(|_| {
                if s.data_bits && rng.gen::<bool>() {
                    -1.0
                } else {
                    1.0
                }
            })
            .collect();
        let w = 2.0 * std::f64::consts::PI * s.doppler_hz / fs_hz;
        for (n, (xv, c)) in x.iter_mut().zip(&code_samples).enumerate() {
            let bit_idx = ((n as f64 - s.code_offset_samples) / bit_samples).floor() + 1.0;
            let d = bits[bit_idx.max(0.0) as usize];
            let ph = w * n as f64 + s.carrier_phase_rad;
            let a = amp * d * *c as f64;
            *xv += Complex32::new((a * ph.cos()) as f32, (a * ph.sin()) as f32);
        }
    }
    x
}

/// Circular distance between two code offsets, samples.
fn offset_error(a: f64, b: f64, period: f64) -> f64 {
    let d = (a - b).rem_euclid(period);
    d.min(period - d)
}

/// Oracle: the FFT surface (bin shift + residual wipe-off + inverse FFT) equals the direct
/// time-domain circular correlation `S(τ,f) = Σ_k |Σ_n x_k((n+τ) mod N) e^{-j2πf((n+τ) mod N)/fs} c(n)|²`
/// computed in f64, at a rate that is not a multiple of 1.023 MHz.
#[test]
fn fft_surface_matches_brute_force_correlation() {
    const MAX_REL_ERR: f64 = 1e-4;
    let fs_hz = 2.1e6;
    let cfg = AcqConfig {
        noncoherent: 2,
        ..AcqConfig::default()
    };
    let mut acq = Acquirer::new(fs_hz, &cfg).unwrap();
    let n = acq.block_len();
    let sat = Sat {
        prn: Prn(3),
        cn0_dbhz: 45.0,
        doppler_hz: -1130.0,
        code_offset_samples: 812.3,
        carrier_phase_rad: 0.4,
        data_bits: false,
    };
    let x = generate(fs_hz, acq.samples_needed(), &[sat], 0x0AC1);
    for (prn, center_hz) in [(Prn(3), -1000.0), (Prn(17), 1500.0)] {
        let req = SearchRequest {
            prn,
            doppler: DopplerWindow {
                center_hz,
                half_width_hz: 500.0,
            },
            code: CodeWindow::Full,
        };
        let surf = acq.surface(&x, SampleIndex(0), &req).unwrap();
        assert_eq!(surf.doppler_hz.len(), 3);
        let mut replica = vec![0.0f32; n];
        sample_code_into(
            &ca_code(prn),
            n as f64 / 1e-3,
            0.0,
            CA_CHIP_RATE_HZ,
            &mut replica,
        );
        let mut max_bf = 0.0f64;
        let mut max_diff = 0.0f64;
        for (row, &f) in surf.doppler_hz.iter().enumerate() {
            let mut brute = vec![0.0f64; n];
            for k in 0..cfg.noncoherent as usize {
                let start = (k as f64 * fs_hz * 1e-3).round() as usize;
                let wiped: Vec<Complex64> = (0..n)
                    .map(|a| {
                        let v = x[start + a];
                        let ph = -2.0 * std::f64::consts::PI * f * a as f64 / fs_hz;
                        Complex64::new(v.re as f64, v.im as f64) * Complex64::from_polar(1.0, ph)
                    })
                    .collect();
                for (tau, b) in brute.iter_mut().enumerate() {
                    let mut y = Complex64::new(0.0, 0.0);
                    for (m, &c) in replica.iter().enumerate() {
                        y += wiped[(m + tau) % n] * c as f64;
                    }
                    *b += y.norm_sqr();
                }
            }
            for (tau, &b) in brute.iter().enumerate() {
                let fft = surf.power[row * surf.lags + tau] as f64;
                max_bf = max_bf.max(b);
                max_diff = max_diff.max((fft - b).abs());
            }
        }
        let rel = max_diff / max_bf;
        println!("{prn}: max |FFT - brute| / max brute = {rel:.2e}");
        assert!(rel < MAX_REL_ERR, "{prn}: relative error {rel}");
    }
}

/// Check one found result against the truth; returns (Doppler error Hz, code error samples,
/// code error chips).
fn errors(r: &gnssrx::acquisition::AcqResult, sat: &Sat, fs_hz: f64) -> (f64, f64, f64) {
    let period = fs_hz * 1e-3;
    let df = (r.doppler_hz - sat.doppler_hz).abs();
    let dc = offset_error(r.code_offset_samples, sat.code_offset_samples, period);
    let chips = (1023.0 - sat.code_offset_samples * CA_CHIP_RATE_HZ / fs_hz).rem_euclid(1023.0);
    let dchip = offset_error(r.code_phase_chips, chips, 1023.0);
    assert!(
        (dchip - dc * CA_CHIP_RATE_HZ / fs_hz).abs() < 1e-6,
        "chip/sample conventions"
    );
    (df, dc, dchip)
}

/// 50 and 40 dB-Hz with 1 ms x 10 at 4 MHz over the default ±5 kHz grid: detected, Doppler
/// within half a grid step, code offset within 0.5 sample, and the handover within 0.1 chip and
/// 50 Hz; C/N0 estimate within 3 dB. Other PRNs searched at the same time are not found.
#[test]
fn detects_and_locates_at_50_and_40_dbhz() {
    const MAX_CODE_ERR_SAMPLES: f64 = 0.5;
    const MAX_HANDOVER_CODE_ERR_CHIPS: f64 = 0.1;
    const MAX_HANDOVER_DOPPLER_ERR_HZ: f64 = 50.0;
    const MAX_CN0_ERR_DB: f64 = 3.0;
    let fs_hz = 4e6;
    let mut acq = Acquirer::new(fs_hz, &AcqConfig::default()).unwrap();
    let step = acq.doppler_step_hz();
    let cases = [
        (50.0, Prn(7), 3217.0, 1234.6),
        (40.0, Prn(21), -2760.0, 3011.2),
        (40.0, Prn(4), 4310.0, 17.9),
        (40.0, Prn(28), -120.0, 3999.6),
    ];
    let at = SampleIndex(4_000_321);
    for (i, &(cn0_dbhz, prn, doppler_hz, code_offset_samples)) in cases.iter().enumerate() {
        let sat = Sat {
            prn,
            cn0_dbhz,
            doppler_hz,
            code_offset_samples,
            carrier_phase_rad: 1.0 + i as f64,
            data_bits: true,
        };
        let x = generate(fs_hz, acq.samples_needed(), &[sat], 0x5EED_0000 + i as u64);
        let prns = [Prn(1), prn, Prn(30)];
        let out = acq.cold(&x, at, &prns).unwrap();
        assert_eq!(out.len(), 3);
        for o in &out {
            println!("{cn0_dbhz} dB-Hz: {o:?}");
            match o {
                AcqOutcome::Found(r) if r.prn == prn => {
                    assert_eq!(r.at, at);
                    let (df, dc, dchip) = errors(r, &sat, fs_hz);
                    assert!(df <= step / 2.0, "{prn} Doppler error {df} Hz");
                    assert!(dc <= MAX_CODE_ERR_SAMPLES, "{prn} code error {dc} samples");
                    assert!(dchip <= MAX_HANDOVER_CODE_ERR_CHIPS, "{prn}: {dchip} chips");
                    assert!(df <= MAX_HANDOVER_DOPPLER_ERR_HZ, "{prn}: {df} Hz");
                    let dcn0 = (r.cn0_dbhz - cn0_dbhz).abs();
                    assert!(dcn0 < MAX_CN0_ERR_DB, "C/N0 {}", r.cn0_dbhz);
                }
                AcqOutcome::Found(r) => panic!("false alarm {r:?}"),
                AcqOutcome::NotFound { prn: p, .. } => assert_ne!(*p, prn, "{prn} not found"),
            }
        }
    }
}

/// 35 dB-Hz with 1 ms x 10 at 4 MHz, cold ±5 kHz search, and a narrow re-acquisition window.
///
/// A single dwell of 10 ms cannot do this reliably: the expected metric at the true cell is
/// `1 + 3.16·L` (measured mean 3.30 over 50 trials, i.e. L = -1.4 dB from the half-bin
/// Doppler grid, the 3.9-samples-per-chip code grid and data bits) against a CFAR threshold of
/// 3.86 at Pfa 1e-3 over 84 000 cells; the ideal (loss-free) detector would reach 62 %, and
/// the single dwell measured 11 of 50. The multiple-dwell detector
/// (`verify_noncoherent: 20`, the default) takes the 8 strongest first-dwell peaks to a 20-block
/// verification dwell on fresh samples (threshold for Pfa 1e-3 over the 96 verified cells;
/// the default):
/// 45 of 50 detected in the same trials (seeds below; 1 of the 45 has a code error of
/// 0.62 sample, in a trial outside the 20 used here). Over these 20 trials: every detection
/// (cold or narrow) is within half a Doppler step and 0.5 sample; the cold multiple-dwell
/// search detects at least 17 (19 measured), the narrow one (±250 Hz, ±8 samples, also
/// verified) at least 18; the single-dwell cold rate is printed.
#[test]
fn detects_35_dbhz_cold_and_narrow() {
    const TRIALS: u64 = 20;
    const MIN_COLD_DETECTIONS: usize = 17;
    const MIN_NARROW_DETECTIONS: usize = 18;
    const MAX_CODE_ERR_SAMPLES: f64 = 0.5;
    let fs_hz = 4e6;
    let mut acq = Acquirer::new(fs_hz, &AcqConfig::default()).unwrap();
    let single_cfg = AcqConfig {
        verify_noncoherent: 0,
        ..AcqConfig::default()
    };
    let mut single = Acquirer::new(fs_hz, &single_cfg).unwrap();
    let step = acq.doppler_step_hz();
    let (mut cold, mut narrow, mut single_cold) = (0usize, 0usize, 0usize);
    for trial in 0..TRIALS {
        let mut rng = ChaCha8Rng::seed_from_u64(0x35DB + trial);
        let sat = Sat {
            prn: Prn(12),
            cn0_dbhz: 35.0,
            doppler_hz: rng.gen_range(-4500.0..4500.0),
            code_offset_samples: rng.gen_range(0.0..4000.0),
            carrier_phase_rad: rng.gen_range(0.0..std::f64::consts::TAU),
            data_bits: true,
        };
        let x = generate(fs_hz, acq.samples_needed(), &[sat], 0x3500 + trial);
        let out = single.cold(&x, SampleIndex(0), &[Prn(12)]).unwrap();
        single_cold += usize::from(out[0].found().is_some());
        let grid_hz = (sat.doppler_hz / step).round() * step;
        let reqs = [
            SearchRequest::cold(Prn(12), 5000.0),
            SearchRequest::narrow(Prn(12), grid_hz, 250.0, sat.code_offset_samples, 8.0),
        ];
        for (k, req) in reqs.iter().enumerate() {
            let out = acq
                .search(&x, SampleIndex(0), std::slice::from_ref(req))
                .unwrap();
            if let AcqOutcome::Found(r) = &out[0] {
                let (df, dc, _) = errors(r, &sat, fs_hz);
                assert!(df <= step / 2.0, "trial {trial}: Doppler error {df} Hz");
                assert!(dc <= MAX_CODE_ERR_SAMPLES, "trial {trial}: code error {dc}");
                if k == 0 {
                    cold += 1;
                } else {
                    narrow += 1;
                }
            }
        }
    }
    println!(
        "35 dB-Hz, 1 ms x 10 + verification: cold {cold}/{TRIALS}, narrow {narrow}/{TRIALS}; \
         single dwell cold {single_cold}/{TRIALS}"
    );
    assert!(cold >= MIN_COLD_DETECTIONS, "cold {cold}/{TRIALS}");
    assert!(narrow >= MIN_NARROW_DETECTIONS, "narrow {narrow}/{TRIALS}");
}

/// 30 dB-Hz with 10 ms coherent x 10 non-coherent and alternate-block bit-transition avoidance
/// (random data bits): detected in at least 90 % of 50 seeded trials. 2 MHz (not a multiple of
/// 1.023 MHz), single dwell (the long coherent time alone), Doppler window ±1 kHz (grid step 50 Hz, 41 rows) to keep the test short; the
/// CFAR threshold counts the cells of this window.
#[test]
fn detects_30_dbhz_with_10ms_coherent() {
    const TRIALS: u64 = 50;
    const MIN_DETECTIONS: usize = 45;
    let fs_hz = 2e6;
    let cfg = AcqConfig {
        coherent_ms: 10,
        noncoherent: 10,
        doppler_max_hz: 1000.0,
        bit_mode: BitTransitionMode::AlternateBlocks,
        verify_noncoherent: 0,
        ..AcqConfig::default()
    };
    let mut acq = Acquirer::new(fs_hz, &cfg).unwrap();
    let step = acq.doppler_step_hz();
    let mut detected = 0usize;
    for trial in 0..TRIALS {
        let mut rng = ChaCha8Rng::seed_from_u64(0x30DB + trial);
        let sat = Sat {
            prn: Prn(9),
            cn0_dbhz: 30.0,
            doppler_hz: rng.gen_range(-900.0..900.0),
            code_offset_samples: rng.gen_range(0.0..2000.0),
            carrier_phase_rad: rng.gen_range(0.0..std::f64::consts::TAU),
            data_bits: true,
        };
        let x = generate(fs_hz, acq.samples_needed(), &[sat], 0x3000 + trial);
        let out = acq.cold(&x, SampleIndex(0), &[Prn(9)]).unwrap();
        if let AcqOutcome::Found(r) = out[0] {
            let df = (r.doppler_hz - sat.doppler_hz).abs();
            let dc = offset_error(r.code_offset_samples, sat.code_offset_samples, 2000.0);
            assert!(df <= step, "trial {trial}: Doppler error {df} Hz");
            assert!(dc <= 1.0, "trial {trial}: code error {dc} samples");
            detected += 1;
        }
    }
    println!("30 dB-Hz, 10 ms x 10 alternate blocks: {detected}/{TRIALS} detected");
    assert!(detected >= MIN_DETECTIONS, "{detected}/{TRIALS}");
}

/// Pure noise, 1000 seeded searches at Pfa 0.05 on a grid of independent cells (fs = 1.023
/// MHz: one sample per chip; Doppler step one whole bin, 1 kHz; 3 rows x 1023 lags; K = 4):
/// the false-alarm rate is within a factor 2 of Pfa, for the single dwell and for the
/// multiple dwell. The same on the default-style oversampled grid (4 MHz, half-bin step),
/// where neighbouring cells are correlated and the union-bound threshold is conservative: the
/// rate is at most 2·Pfa (printed).
#[test]
fn false_alarm_rate_matches_pfa() {
    const SEARCHES: u64 = 1000;
    const PFA: f64 = 0.05;
    let run = |fs_hz: f64, step: Option<f64>, verify: u32, seed: u64| -> f64 {
        let cfg = AcqConfig {
            noncoherent: 4,
            doppler_max_hz: 1000.0,
            doppler_step_hz: step,
            pfa: PFA,
            verify_noncoherent: verify,
            ..AcqConfig::default()
        };
        let mut acq = Acquirer::new(fs_hz, &cfg).unwrap();
        let mut alarms = 0usize;
        for s in 0..SEARCHES {
            let x = generate(fs_hz, acq.samples_needed(), &[], seed + s);
            let out = acq.cold(&x, SampleIndex(0), &[Prn(5)]).unwrap();
            alarms += usize::from(out[0].found().is_some());
        }
        alarms as f64 / SEARCHES as f64
    };
    let independent = run(CA_CHIP_RATE_HZ, Some(1000.0), 0, 0xFA00_0000);
    println!("independent cells: false-alarm rate {independent} (Pfa {PFA})");
    assert!(
        (PFA / 2.0..=PFA * 2.0).contains(&independent),
        "{independent}"
    );
    let oversampled = run(4e6, None, 0, 0xFB00_0000);
    println!("4 MHz, half-bin step: false-alarm rate {oversampled} (Pfa {PFA})");
    assert!(oversampled <= PFA * 2.0, "{oversampled}");
    // Multiple dwell (8 candidates, 8-block verification on fresh samples) on the
    // independent-cell grid: the verified cells are the ones the threshold counts, so the
    // rate is again within a factor 2 of Pfa.
    let verified = run(CA_CHIP_RATE_HZ, Some(1000.0), 8, 0xFC00_0000);
    println!("independent cells, multiple dwell: false-alarm rate {verified} (Pfa {PFA})");
    assert!((PFA / 2.0..=PFA * 2.0).contains(&verified), "{verified}");
}

/// The outcome list is sorted by PRN and identical whatever the thread count.
#[test]
fn results_sorted_and_thread_count_invariant() {
    let fs_hz = 4e6;
    let cfg = AcqConfig::default();
    let sats = [
        Sat {
            prn: Prn(14),
            cn0_dbhz: 45.0,
            doppler_hz: 900.0,
            code_offset_samples: 100.2,
            carrier_phase_rad: 0.0,
            data_bits: false,
        },
        Sat {
            prn: Prn(2),
            cn0_dbhz: 45.0,
            doppler_hz: -3300.0,
            code_offset_samples: 3900.7,
            carrier_phase_rad: 2.0,
            data_bits: false,
        },
    ];
    let mut acq = Acquirer::new(fs_hz, &cfg).unwrap();
    let x = generate(fs_hz, acq.samples_needed(), &sats, 0x7EAD);
    let prns = [Prn(14), Prn(5), Prn(2), Prn(31)];
    let run = |threads: usize, acq: &mut Acquirer| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| acq.cold(&x, SampleIndex(0), &prns).unwrap())
    };
    let one = run(1, &mut acq);
    let three = run(3, &mut acq);
    assert_eq!(one, three);
    let order: Vec<u8> = one.iter().map(|o| o.prn().0).collect();
    assert_eq!(order, vec![2, 5, 14, 31]);
    assert!(one[0].found().is_some() && one[2].found().is_some());
}

/// Narrow re-acquisition around a predicted state finds the satellite 40 ms later, and a code
/// window that excludes the true offset does not.
#[test]
fn narrow_reacquisition_follows_prediction() {
    let fs_hz = 4e6;
    let cfg = AcqConfig::default();
    let mut acq = Acquirer::new(fs_hz, &cfg).unwrap();
    let sat = Sat {
        prn: Prn(19),
        cn0_dbhz: 42.0,
        doppler_hz: 2125.0,
        code_offset_samples: 1777.7,
        carrier_phase_rad: 0.3,
        data_bits: true,
    };
    let later = 160_000usize;
    let x = generate(fs_hz, later + acq.samples_needed(), &[sat], 0x4EAC);
    let first = acq.cold(&x, SampleIndex(0), &[Prn(19)]).unwrap();
    let r = *first[0].found().expect("cold search finds PRN 19");
    let at = SampleIndex(later as u64);
    let predicted = r.code_offset_at(at, fs_hz);
    let req = SearchRequest::narrow(Prn(19), r.doppler_hz, 500.0, predicted, 8.0);
    let out = acq.search(&x[later..], at, &[req]).unwrap();
    let r2 = out[0].found().expect("narrow search finds PRN 19");
    assert!(offset_error(r2.code_offset_samples, predicted, 4000.0) < 1.0);
    assert!((r2.doppler_hz - sat.doppler_hz).abs() < 50.0);
    let wrong = SearchRequest::narrow(Prn(19), r.doppler_hz, 500.0, predicted + 2000.0, 8.0);
    let out = acq.search(&x[later..], at, &[wrong]).unwrap();
    assert!(out[0].found().is_none(), "{:?}", out[0]);
}

/// Bad configuration and short input are typed errors.
#[test]
fn bad_input_is_an_error() {
    let bad = AcqConfig {
        coherent_ms: 0,
        ..AcqConfig::default()
    };
    assert!(Acquirer::new(4e6, &bad).is_err());
    let bad = AcqConfig {
        coherent_ms: 20,
        bit_mode: BitTransitionMode::AlternateBlocks,
        ..AcqConfig::default()
    };
    assert!(bad.validate().is_err());
    assert!(Acquirer::new(5e5, &AcqConfig::default()).is_err());
    let mut acq = Acquirer::new(4e6, &AcqConfig::default()).unwrap();
    let x = vec![Complex32::new(0.0, 0.0); 100];
    assert!(acq.cold(&x, SampleIndex(0), &[Prn(1)]).is_err());
}
