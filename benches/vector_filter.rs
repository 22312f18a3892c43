//! Speed of the vector-tracking navigation filter: one 20 ms step with 12 channels (a
//! prediction, then a code and a rate update per channel), the work `process --mode vector`
//! does 50 times per second of signal besides the satellite predictions.
//! Run: `cargo bench --bench vector_filter -- --measurement-time 3 --warm-up-time 1`.

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use gnssrx::deep::vector::{Dynamics, Innovation, VectorConfig, VectorFilter};
use gnssrx::frames::{Lla, Vector};

fn bench(c: &mut Criterion) {
    let p = Lla::from_deg(35.681, 139.767, 40.0).to_ecef();
    let cfg = VectorConfig {
        dynamics: Dynamics::Vehicle,
        ..Default::default()
    };
    let start = VectorFilter::new(cfg, &p, &Vector::zero(), 100.0, 1.0, 5.0, 0.5, (5.0, 0.5))
        .expect("valid settings");
    // Twelve lines of sight spread over the sky (azimuth 30 deg apart, elevations 15-75 deg).
    let rot = p.enu_rotation().transpose();
    let los: Vec<Vector<_>> = (0..12)
        .map(|k| {
            let az = (30.0 * k as f64).to_radians();
            let el = (15.0 + 5.0 * k as f64).to_radians();
            let enu = nalgebra::Vector3::new(el.cos() * az.sin(), el.cos() * az.cos(), el.sin());
            Vector::from_vec(rot * enu)
        })
        .collect();
    let code: Vec<Innovation> = los
        .iter()
        .enumerate()
        .map(|(k, l)| Innovation::code(0.1 * k as f64 - 0.5, 4.0, l))
        .collect();
    let rate: Vec<Innovation> = los
        .iter()
        .enumerate()
        .map(|(k, l)| Innovation::rate(0.01 * k as f64 - 0.05, 0.01, l))
        .collect();
    c.bench_function("vector_filter_step_12_channels", |b| {
        b.iter(|| {
            let mut f = start.clone();
            f.predict(0.02);
            for m in code.iter().chain(&rate) {
                black_box(f.update(m));
            }
            f
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
