//! Real data: track the PocketSDR 4 MHz IQ recording (0.5 s, ci8, Q negated) and check that
//! the channels lock and their C/N0 is within a few dB of PocketSDR's values
//! (`../shared/testdata/README.md`: PRN 26 +610 Hz 47.4, 31 -246 Hz 46.7, 29 -2206 Hz 44.1,
//! 16 +2568 Hz 44.0, 32 -3210 Hz 40.8 dB-Hz).
//!
//! The channels start from the acquisition stage's cold search (`acquisition::Acquirer`).

use gnssrx::acquisition::{AcqConfig, Acquirer};
use gnssrx::io::{SampleFormat, SampleSource, SourceConfig};
use gnssrx::receiver::pump::Runner;
use gnssrx::signal::Prn;
use gnssrx::tracking::{ChannelConfig, ChannelInit, TrackingEpoch};
use gnssrx::units::SampleIndex;

/// PocketSDR's detections (README): PRN, Doppler (Hz), C/N0 (dB-Hz).
const POCKETSDR: [(u8, f64, f64); 5] = [
    (26, 610.0, 47.4),
    (31, -246.0, 46.7),
    (29, -2206.0, 44.1),
    (16, 2568.0, 44.0),
    (32, -3210.0, 40.8),
];
/// Allowed Doppler difference from PocketSDR's acquisition estimate (10 ms search), Hz.
const MAX_DOPPLER_DIFF_HZ: f64 = 100.0;
/// Channels that must be phase-locked by the end of the 0.5 s file (pull-in takes 0.2-0.5 s;
/// measured 5 of 5 since the wide pull-in FLL reads suspected data flips with the Costas
/// discriminator, 1 of 5 before with the multiple-dwell handover, whose 2 Hz Doppler error the
/// flips pushed 20 Hz off).
const MIN_PHASE_LOCKED: usize = 4;
/// Allowed C/N0 difference from PocketSDR, dB.
const MAX_CN0_DIFF_DB: f64 = 3.0;

#[test]
fn pocketsdr_4mhz_channels_lock() {
    let Some(path) =
        gnssrx::testkit::shared_testdata("if/pocketsdr_L1_20211202_084700_4MHz_IQ.bin")
    else {
        return;
    };
    let mut cfg = SourceConfig::new(path)
        .with_format(SampleFormat::Ci8)
        .with_fs_hz(4e6);
    cfg.q_negate = true;
    let mut src = SampleSource::open(&cfg).unwrap();
    let fs = src.fs_hz();
    let mut acq = Acquirer::new(
        fs,
        &AcqConfig {
            verify_noncoherent: 0,
            ..AcqConfig::default()
        },
    )
    .unwrap();
    let mut head = vec![num_complex::Complex32::new(0.0, 0.0); acq.samples_needed()];
    let n = src.read_at(SampleIndex(0), &mut head);
    head.truncate(n);
    let prns: Vec<Prn> = POCKETSDR.iter().map(|p| Prn(p.0)).collect();
    let outcomes = acq.cold(&head, SampleIndex(0), &prns).unwrap();
    // Channels in the order of POCKETSDR (the outcomes come sorted by PRN).
    let inits: Vec<ChannelInit> = prns
        .iter()
        .map(|p| {
            let r = outcomes
                .iter()
                .find(|o| o.prn() == *p)
                .and_then(|o| o.found())
                .expect("PocketSDR's satellite not acquired");
            ChannelInit {
                prn: r.prn,
                at: r.at,
                code_phase_chips: r.code_phase_chips,
                doppler_hz: r.doppler_hz,
            }
        })
        .collect();
    let mut runner = Runner::new(&ChannelConfig::new(fs), &inits).unwrap();
    let mut epochs: Vec<Vec<TrackingEpoch>> = vec![Vec::new(); inits.len()];
    runner
        .run_source(&mut src, 10, |_, outs| {
            for (e, o) in epochs.iter_mut().zip(outs) {
                e.extend_from_slice(&o.epochs);
            }
        })
        .unwrap();
    for (k, &(prn, dop, cn0_ref)) in POCKETSDR.iter().enumerate() {
        let last = epochs[k].last().unwrap();
        let cn0 = last.cn0_noise_ref_dbhz.unwrap_or(f64::NAN);
        eprintln!(
            "PRN {prn}: state {:?}, phase lock {}, Doppler {:.1} Hz (PocketSDR {dop}), C/N0 {cn0:.1} (PocketSDR {cn0_ref})",
            last.state, last.phase_lock, last.carrier_freq_hz
        );
        assert!(last.code_lock, "PRN {prn}: no code lock");
        assert!(
            (last.carrier_freq_hz - dop).abs() < MAX_DOPPLER_DIFF_HZ,
            "PRN {prn}: Doppler"
        );
        assert!(
            (cn0 - cn0_ref).abs() < MAX_CN0_DIFF_DB,
            "PRN {prn}: C/N0 {cn0}"
        );
    }
    let locked = epochs
        .iter()
        .filter(|e| e.last().is_some_and(|x| x.phase_lock))
        .count();
    assert!(locked >= MIN_PHASE_LOCKED, "{locked} channels phase-locked");
}
