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
//!
//! The default detector is the multiple dwell; on the 4 MHz file it is also run on twelve
//! windows 40 ms apart, where every detection outside the reference list must pass the same
//! check, and the strong SBAS and QZSS signals it cancels must include QZSS PRN 194 (J02) and
//! its L1S code PRN 184 (a wrong code table could not correlate at 45+ dB-Hz).

use gnssrx::acquisition::{AcqConfig, AcqOutcome, AcqResult, Acquirer, L1Signal, SearchRequest};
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

/// The PocketSDR 4 MHz IQ recording (Q sign-inverted), or `None` when skipped.
fn open_pocketsdr_4mhz() -> Option<(f64, Vec<num_complex::Complex32>)> {
    let path = shared_testdata("if/pocketsdr_L1_20211202_084700_4MHz_IQ.bin")?;
    let mut cfg = SourceConfig::new(path)
        .with_format(SampleFormat::Ci8)
        .with_fs_hz(4e6);
    cfg.q_negate = true;
    Some(open(cfg))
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

/// Search the two halves of `x` independently and check that `r` (found on the whole file or
/// a window of it) is seen in both with the same Doppler and code phase. Each half is searched
/// cold first; if that misses, with a narrow search at `r`'s state predicted to the half's
/// start (±250 Hz, ±1 chip: its threshold counts only those cells, so a weak genuine signal
/// shows while a false alarm repeats there with probability Pfa).
fn check_halves(fs_hz: f64, x: &[num_complex::Complex32], cfg: &AcqConfig, r: &AcqResult) {
    let half = x.len() / 2;
    // Each half is searched with as many 1 ms blocks as it holds (at most 100), single dwell.
    let half_ms = (half as f64 / (fs_hz * 1e-3)).floor() as u32;
    let cfg = AcqConfig {
        noncoherent: half_ms.clamp(1, HALVES_MAX_BLOCKS),
        verify_noncoherent: 0,
        ..cfg.clone()
    };
    let mut acq = Acquirer::new(fs_hz, &cfg).unwrap();
    let chip_samples = fs_hz / CA_CHIP_RATE_HZ;
    let to_chips = |offset: f64| (1023.0 - offset / chip_samples).rem_euclid(1023.0);
    let near = |a: &AcqResult, b: &AcqResult| {
        let dchip = chip_diff(to_chips(a.code_offset_at(b.at, fs_hz)), b.code_phase_chips);
        (a.doppler_hz - b.doppler_hz).abs() <= MAX_HALVES_DOPPLER_DIFF_HZ
            && dchip <= MAX_HALVES_CODE_DIFF_CHIPS
    };
    let mut search_half = |from: usize, to: usize| -> AcqResult {
        let at = SampleIndex(from as u64);
        let cold = acq.cold(&x[from..to], at, &[r.prn]).unwrap()[0];
        if let Some(c) = cold.found().filter(|c| near(r, c)) {
            return *c;
        }
        println!(
            "  halves {}: cold search from {from}: {cold:?}; narrow search",
            r.prn
        );
        let req = SearchRequest::narrow(
            r.prn,
            r.doppler_hz,
            MAX_HALVES_DOPPLER_DIFF_HZ,
            r.code_offset_at(at, fs_hz),
            MAX_HALVES_CODE_DIFF_CHIPS * chip_samples,
        );
        let out = acq.search(&x[from..to], at, &[req]).unwrap()[0];
        *out.found()
            .unwrap_or_else(|| panic!("{} not found in the half from {from}: {out:?}", r.prn))
    };
    let a = search_half(0, half);
    let b = search_half(half, x.len());
    let dchip = chip_diff(to_chips(a.code_offset_at(b.at, fs_hz)), b.code_phase_chips);
    println!(
        "  halves {}: Doppler {:+.1} / {:+.1} Hz, code diff {dchip:.3} chips",
        r.prn, a.doppler_hz, b.doppler_hz
    );
    assert!(near(&a, &b), "{}: halves disagree", r.prn);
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
    let Some((fs_hz, x)) = open_pocketsdr_4mhz() else {
        return;
    };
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

/// Default (multiple-dwell) searches of the 4 MHz file at 0, 40, ..., 440 ms: the reference
/// PRNs are found in every window; any other detection passes the halves check (each PRN
/// once, then its later detections must agree with it within 250 Hz); the cancelled signals
/// include J02 (QZSS PRN 194) and J02-L1S (PRN 184) above 44 dB-Hz.
#[test]
fn pocketsdr_4mhz_windows_multiple_dwell() {
    const WINDOW_STEP_S: f64 = 0.04;
    const WINDOWS: usize = 12;
    const MIN_J02_CN0_DBHZ: f64 = 44.0;
    let Some((fs_hz, x)) = open_pocketsdr_4mhz() else {
        return;
    };
    let acq_cfg = AcqConfig::default();
    let mut acq = Acquirer::new(fs_hz, &acq_cfg).unwrap();
    let prns: Vec<Prn> = Prn::all().collect();
    let reference = [16u8, 26, 29, 31, 32];
    let mut confirmed: Vec<AcqResult> = Vec::new();
    let mut others = 0usize;
    for w in 0..WINDOWS {
        let start = (w as f64 * WINDOW_STEP_S * fs_hz).round() as usize;
        let at = SampleIndex(start as u64);
        let out = acq.cold(&x[start..], at, &prns).unwrap();
        print(&format!("window {w}"), &out);
        let cancelled: Vec<String> = acq
            .cancelled()
            .iter()
            .map(|c| format!("{} {:.1}", c.signal, c.cn0_dbhz))
            .collect();
        println!("window {w}: cancelled {}", cancelled.join(", "));
        for name in [L1Signal::Qzss(194), L1Signal::Qzss(184)] {
            let c = acq.cancelled().iter().find(|c| c.signal == name);
            assert!(
                c.is_some_and(|c| c.cn0_dbhz > MIN_J02_CN0_DBHZ),
                "window {w}: {name} not cancelled at > {MIN_J02_CN0_DBHZ} dB-Hz: {c:?}"
            );
        }
        for &prn in &reference {
            assert!(
                out[prn as usize - 1].found().is_some(),
                "window {w}: G{prn:02} not found"
            );
        }
        for r in out.iter().filter_map(|o| o.found()) {
            if reference.contains(&r.prn.0) {
                continue;
            }
            others += 1;
            if let Some(c) = confirmed.iter().find(|c| c.prn == r.prn) {
                let df = (c.doppler_hz - r.doppler_hz).abs();
                assert!(
                    df <= MAX_HALVES_DOPPLER_DIFF_HZ,
                    "window {w}: {} at {:+.1} Hz, confirmed at {:+.1} Hz",
                    r.prn,
                    r.doppler_hz,
                    c.doppler_hz
                );
                continue;
            }
            println!(
                "window {w}: {} not in the reference list: halves check",
                r.prn
            );
            check_halves(fs_hz, &x, &acq_cfg, r);
            confirmed.push(*r);
        }
    }
    let list: Vec<String> = confirmed.iter().map(|c| c.prn.to_string()).collect();
    println!(
        "{others} detections outside the reference list over {WINDOWS} windows, all from \
         satellites confirmed by halves: {}",
        list.join(" ")
    );
}
