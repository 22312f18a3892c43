//! Criterion bench: cold search of all 32 PRNs over ±5 kHz (500 Hz step, 21 rows), 1 ms
//! coherent x 10 non-coherent, on 4 MHz complex samples (seeded noise plus one 45 dB-Hz
//! satellite): the default multiple-dwell detector (20-block verification dwell, 8 candidates
//! per PRN, the SBAS and QZSS codes searched for strong signals to cancel), as a first search
//! and as a later one (SBAS/QZSS states predicted), and the single dwell. Target: at most
//! 0.1 s per search on the 2-core build machine.
//!
//! Run: `cargo bench --bench acquisition -- --measurement-time 3 --warm-up-time 1`.

use criterion::{criterion_group, criterion_main, Criterion};
use gnssrx::acquisition::{AcqConfig, Acquirer};
use gnssrx::signal::{sampled_code, Prn};
use gnssrx::units::SampleIndex;
use num_complex::Complex32;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

const FS_HZ: f64 = 4e6;

/// Seeded unit-variance-per-component noise plus PRN 11 at 45 dB-Hz, +1234 Hz
/// (amplitude `sqrt(2·C/N0/fs)`, see `tests/acquisition_simulated.rs`).
fn samples(len: usize) -> Vec<Complex32> {
    let mut rng = ChaCha8Rng::seed_from_u64(0xBE7C);
    let code = sampled_code(Prn(11), FS_HZ, 0.0, len);
    let amp = (2.0 * 10f64.powf(4.5) / FS_HZ).sqrt() as f32;
    let w = 2.0 * std::f64::consts::PI * 1234.0 / FS_HZ;
    (0..len)
        .map(|n| {
            let noise = Complex32::new(rng.sample(StandardNormal), rng.sample(StandardNormal));
            let ph = w * n as f64;
            noise + Complex32::new(ph.cos() as f32, ph.sin() as f32) * (amp * code[n])
        })
        .collect()
}

fn cold_32(c: &mut Criterion) {
    let single = AcqConfig {
        verify_noncoherent: 0,
        ..AcqConfig::default()
    };
    let prns: Vec<Prn> = Prn::all().collect();
    // Default detector, first search of a recording: the SBAS and QZSS codes are searched too
    // (each iteration starts more than their refresh interval after the previous one).
    let mut acq = Acquirer::new(FS_HZ, &AcqConfig::default()).expect("config");
    let x = samples(acq.samples_needed());
    let mut at = 0u64;
    c.bench_function("acq_cold_32prn_5khz_1msx10_verify20_4MHz", |b| {
        b.iter(|| {
            at += 60 * FS_HZ as u64;
            acq.cold(&x, SampleIndex(at), &prns).expect("search")
        })
    });
    // Default detector, a later search within the refresh interval (SBAS/QZSS predicted).
    c.bench_function("acq_again_32prn_5khz_1msx10_verify20_4MHz", |b| {
        b.iter(|| acq.cold(&x, SampleIndex(at), &prns).expect("search"))
    });
    let mut acq = Acquirer::new(FS_HZ, &single).expect("config");
    c.bench_function("acq_cold_32prn_5khz_1msx10_single_4MHz", |b| {
        b.iter(|| acq.cold(&x, SampleIndex(0), &prns).expect("search"))
    });
}

criterion_group!(benches, cold_32);
criterion_main!(benches);
