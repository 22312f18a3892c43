//! Correlator throughput: E/P/L/noise with carrier wipe-off on 4 MHz complex data.
//!
//! Reports channel-samples/s (criterion "elements"): one channel integrating 10 ms blocks
//! through `Correlator::integrate` (replica synthesis + kernel), and the bare kernel on one
//! code period with a precomputed replica (`kernel_*`) and with the replica synthesised from
//! the code windows in the same call (`fused_*`, what the channel runs).

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use gnssrx::dsp::kernel::{correlate, correlate_code, detected_isa, CodeWindows, KernelIsa};
use gnssrx::dsp::{Correlator, CorrelatorConfig, NcoCommand, SampleBlock};
use gnssrx::signal::ca_code;
use gnssrx::signal::Prn;
use gnssrx::units::SampleIndex;
use num_complex::Complex32;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const FS_HZ: f64 = 4e6;
const BLOCK: usize = 40_000;

fn samples() -> Vec<Complex32> {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    (0..BLOCK)
        .map(|_| {
            Complex32::new(
                [-3.0, -1.0, 1.0, 3.0][rng.gen_range(0..4)],
                [-3.0, -1.0, 1.0, 3.0][rng.gen_range(0..4)],
            )
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let x = samples();
    let mut g = c.benchmark_group("correlator");
    g.throughput(Throughput::Elements(BLOCK as u64));
    g.bench_function("channel_10ms_4MHz", |b| {
        let cfg = CorrelatorConfig {
            fs_hz: FS_HZ,
            ..CorrelatorConfig::default()
        };
        let mut corr = Correlator::new(Prn(1), &cfg, SampleIndex(0), 12.3).unwrap();
        let cmd = NcoCommand::carrier_aided(1234.0, 0.0);
        let mut start = 0u64;
        b.iter(|| {
            let blk = SampleBlock {
                start: SampleIndex(start),
                samples: &x,
            };
            let mut n = 0;
            while let Some(r) = corr.integrate(&blk, &cmd) {
                n += r.periods;
            }
            start += BLOCK as u64;
            n
        })
    });
    let rep = vec![1.0f32; 4100];
    let nrep = vec![-1.0f32; 4100];
    for isa in [KernelIsa::Portable, KernelIsa::Avx2, detected_isa()] {
        g.bench_function(format!("kernel_{isa:?}"), |b| {
            b.iter(|| {
                let mut s = 0.0f32;
                for blk in x.chunks(4000) {
                    s += correlate(isa, blk, &rep, &nrep, 2, 12345, 1_327_000)
                        .prompt
                        .re;
                }
                s
            })
        });
    }
    let code = ca_code(Prn(1));
    let (w, wn) = (CodeWindows::new(&code, 0), CodeWindows::new(&code, 511));
    let step_q48 = (1.023e6 / FS_HZ * 2f64.powi(48)).round() as u64;
    let mut sa = vec![0.0f32; 4100];
    let mut sb = vec![0.0f32; 4100];
    for isa in [KernelIsa::Portable, KernelIsa::Avx2, detected_isa()] {
        g.bench_function(format!("fused_{isa:?}"), |b| {
            b.iter(|| {
                let mut s = 0.0f32;
                for (k, blk) in x.chunks(4000).enumerate() {
                    let start = (k as i64 * 37) << 40;
                    s += correlate_code(
                        isa,
                        blk,
                        (&w, &wn),
                        start,
                        step_q48,
                        2,
                        (12345, 1_327_000),
                        (&mut sa, &mut sb),
                    )
                    .prompt
                    .re;
                }
                s
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
