//! Acquisition on real recordings from `../shared/testdata/if/` (read through
//! `gnssrx::io::SampleSource`), 1 ms coherent x 10 non-coherent over ±5 kHz, all 32 PRNs:
//!
//! - PocketSDR 12 MHz real file (2-bit values in int8, IF 3 MHz): finds
//!   {2,5,11,13,15,18,20,29,30}, each within 250 Hz of PocketSDR's Doppler (README of the data);
//! - PocketSDR 4 MHz IQ file (Q sign-inverted): finds {16,26,29,31,32} within 250 Hz;
//! - GNSS-SDR 2 ms cf32 file (1 ms x 2, all it holds): PRN 1 at 1680 ± 125 Hz, code offset
//!   524 ± 1 samples from the file start.
//!
//! Any further PRN above threshold must pass a consistency check: the first and the second
//! half of the file, searched independently, give the same Doppler (within 250 Hz) and code
//! phase (within 1 chip, after predicting the first half's code offset to the second half's
//! start with its Doppler). Every detection is printed.

use gnssrx::acquisition::{AcqConfig, AcqOutcome, AcqResult, Acquirer, SearchRequest};
use gnssrx::io::{SampleFormat, SampleSource, SourceConfig};
use gnssrx::signal::{Prn, CA_CHIP_RATE_HZ};
use gnssrx::testkit::shared_testdata;
use gnssrx::units::SampleIndex;

/// Doppler tolerance against the reference values, Hz.
const MAX_DOPPLER_ERR_HZ: f64 = 250.0;
/// First-half/second-half agreement for unexpected detections.
const MAX_HALVES_DOPPLER_DIFF_HZ: f64 = 250.0;
const MAX_HALVES_CODE_DIFF_CHIPS: f64 = 1.0;
/// Most 1 ms blocks used to search each half.
const HALVES_MAX_BLOCKS: u32 = 100;

fn open(cfg: SourceConfig) -> (f64, Vec<num_complex::Complex32>) {
    let src = SampleSource::open(&cfg).unwrap_or_else(|e| panic!("{}: {e}", cfg.path.display()));
    (src.fs_hz(), src.read_all())
}

fn search_all(fs_hz: f64, x: &[num_complex::Complex32], cfg: &AcqConfig) -> Vec<AcqOutcome> {
    let mut acq = Acquirer::new(fs_hz, cfg).unwrap();
    let prns: Vec<Prn> = Prn::all().collect();
    acq.cold(x, SampleIndex(0), &prns).unwrap()
}

fn print(label: &str, out: &[AcqOutcome]) {
    for o in out {
        if let AcqOutcome::Found(r) = o {
            println!(
                "{label}: {} Doppler {:+8.1} Hz  code {:7.2} chips ({:8.2} samples)  metric \
                 {:6.1}  C/N0 {:4.1} dB-Hz",
                r.prn,
                r.doppler_hz,
                r.code_phase_chips,
                r.code_offset_samples,
                r.metric,
                r.cn0_dbhz
            );
        }
    }
}

/// Circular difference in chips between two code phases.
fn chip_diff(a: f64, b: f64) -> f64 {
    let d = (a - b).rem_euclid(1023.0);
    d.min(1023.0 - d)
}

/// Search the two halves of `x` independently and check that `r` (found on the whole file)
/// is seen in both with the same Doppler and code phase.
fn check_halves(fs_hz: f64, x: &[num_complex::Complex32], cfg: &AcqConfig, r: &AcqResult) {
    let half = x.len() / 2;
    // Each half is searched with as many 1 ms blocks as it holds (at most 100), so that a
    // genuine weak satellite shows in both while a false alarm does not repeat.
    let half_ms = (half as f64 / (fs_hz * 1e-3)).floor() as u32;
    let cfg = AcqConfig {
        noncoherent: half_ms.clamp(1, HALVES_MAX_BLOCKS),
        verify_noncoherent: 0,
        ..cfg.clone()
    };
    let mut acq = Acquirer::new(fs_hz, &cfg).unwrap();
    let a = acq.cold(&x[..half], SampleIndex(0), &[r.prn]).unwrap()[0];
    let Some(a) = a.found() else {
        panic!(
            "{} found on the whole file but not in the first half: {a:?}",
            r.prn
        );
    };
    let b_at = SampleIndex(half as u64);
    let predicted = a.code_offset_at(b_at, fs_hz);
    let consistent = |b: &AcqResult| {
        let to_chips = |offset: f64| (1023.0 - offset * CA_CHIP_RATE_HZ / fs_hz).rem_euclid(1023.0);
        let dchip = chip_diff(to_chips(predicted), b.code_phase_chips);
        let df = (a.doppler_hz - b.doppler_hz).abs();
        println!(
            "  halves {}: Doppler {:+.1} / {:+.1} Hz, code diff {dchip:.3} chips",
            r.prn, a.doppler_hz, b.doppler_hz
        );
        df <= MAX_HALVES_DOPPLER_DIFF_HZ && dchip <= MAX_HALVES_CODE_DIFF_CHIPS
    };
    let b = acq.cold(&x[half..], b_at, &[r.prn]).unwrap()[0];
    if b.found().is_some_and(consistent) {
        return;
    }
    // Not (consistently) found by a cold search of the second half: a narrow search of the
    // second half in the consistency window itself (its threshold counts only those cells, so
    // a weak genuine signal shows while a false alarm repeats there with probability Pfa).
    println!("  halves {}: second half cold {b:?}; narrow search", r.prn);
    let chip_samples = fs_hz / CA_CHIP_RATE_HZ;
    let req = SearchRequest::narrow(
        r.prn,
        a.doppler_hz,
        MAX_HALVES_DOPPLER_DIFF_HZ,
        predicted,
        MAX_HALVES_CODE_DIFF_CHIPS * chip_samples,
    );
    let b = acq.search(&x[half..], b_at, &[req]).unwrap()[0];
    let Some(b) = b.found() else {
        panic!(
            "{} found in the first half but not in the second: {b:?}",
            r.prn
        );
    };
    assert!(consistent(b), "{}: halves disagree", r.prn);
}

/// Check the expected PRNs against reference Dopplers and any other detection by halves.
fn check_file(
    label: &str,
    fs_hz: f64,
    x: &[num_complex::Complex32],
    cfg: &AcqConfig,
    expected: &[(u8, f64)],
) {
    let out = search_all(fs_hz, x, cfg);
    print(label, &out);
    for &(prn, doppler_hz) in expected {
        let r = out[prn as usize - 1]
            .found()
            .unwrap_or_else(|| panic!("{label}: G{prn:02} not found: {:?}", out[prn as usize - 1]));
        let df = (r.doppler_hz - doppler_hz).abs();
        assert!(
            df <= MAX_DOPPLER_ERR_HZ,
            "{label}: G{prn:02} Doppler off by {df} Hz"
        );
    }
    for r in out.iter().filter_map(|o| o.found()) {
        if !expected.iter().any(|&(p, _)| p == r.prn.0) {
            println!("{label}: {} not in the reference list: halves check", r.prn);
            check_halves(fs_hz, x, cfg, r);
        }
    }
}

#[test]
fn pocketsdr_12mhz_real_if() {
    let Some(path) = shared_testdata("if/pocketsdr_L1_20211125_004000_12MHz_I.bin") else {
        return;
    };
    let cfg = SourceConfig::new(path)
        .with_format(SampleFormat::Ri8)
        .with_fs_hz(12e6)
        .with_if_hz(3e6);
    let (fs_hz, x) = open(cfg);
    let expected = [
        (5, 152.0),
        (13, -252.0),
        (20, -1397.0),
        (15, 1710.0),
        (30, -1909.0),
        (2, -2713.0),
        (11, -3252.0),
        (18, 3189.0),
        (29, -2008.0),
    ];
    check_file("12 MHz", fs_hz, &x, &AcqConfig::default(), &expected);
}

#[test]
fn pocketsdr_4mhz_iq() {
    let Some(path) = shared_testdata("if/pocketsdr_L1_20211202_084700_4MHz_IQ.bin") else {
        return;
    };
    let mut cfg = SourceConfig::new(path)
        .with_format(SampleFormat::Ci8)
        .with_fs_hz(4e6);
    cfg.q_negate = true;
    let (fs_hz, x) = open(cfg);
    let expected = [
        (26, 610.0),
        (31, -246.0),
        (29, -2206.0),
        (16, 2568.0),
        (32, -3210.0),
    ];
    check_file("4 MHz", fs_hz, &x, &AcqConfig::default(), &expected);
}

#[test]
fn gnsssdr_2ms_prn1() {
    const DOPPLER_HZ: f64 = 1680.0;
    const MAX_DOPPLER_ERR_HZ: f64 = 125.0;
    const CODE_OFFSET_SAMPLES: f64 = 524.0;
    const MAX_CODE_ERR_SAMPLES: f64 = 1.0;
    let Some(path) = shared_testdata("if/gnsssdr_GPS_L1_CA_ID_1_Fs_4Msps_2ms.dat") else {
        return;
    };
    let cfg = SourceConfig::new(path)
        .with_format(SampleFormat::Cf32)
        .with_fs_hz(4e6);
    let (fs_hz, x) = open(cfg);
    let acq_cfg = AcqConfig {
        noncoherent: 2,
        verify_noncoherent: 0,
        ..AcqConfig::default()
    };
    let out = search_all(fs_hz, &x, &acq_cfg);
    print("GNSS-SDR 2 ms", &out);
    let r = out[0].found().expect("PRN 1 found");
    assert!(
        (r.doppler_hz - DOPPLER_HZ).abs() <= MAX_DOPPLER_ERR_HZ,
        "{r:?}"
    );
    assert!(
        (r.code_offset_samples - CODE_OFFSET_SAMPLES).abs() <= MAX_CODE_ERR_SAMPLES,
        "{r:?}"
    );
    // A noise-free single-satellite file: anything else reported must pass the halves check.
    for r in out[1..].iter().filter_map(|o| o.found()) {
        println!(
            "GNSS-SDR 2 ms: {} not in the reference list: halves check",
            r.prn
        );
        check_halves(fs_hz, &x, &acq_cfg, r);
    }
}
