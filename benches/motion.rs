//! Cost of the motion models: trajectory evaluation (segments, closed form), ideal IMU
//! synthesis per sample, strapdown INS update per sample, receiver clock evaluation.

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use gnssrx::inertial::strapdown::Strapdown;
use gnssrx::sim::clock::{ClockConfig, ReceiverClock};
use gnssrx::sim::imu::{ideal_sample, nav_state, synthesize_ideal};
use gnssrx::sim::trajectory::TrajectoryConfig;

const SEGMENTS: &str = r#"
kind = "segments"
lat_deg = 35.0
lon_deg = 139.0
height_m = 500.0
initial_speed_m_s = 100.0
[[segments]]
duration_s = 0.5
lateral_jerk_m_s3 = 98.0665
[[segments]]
duration_s = 3.0
[[segments]]
duration_s = 1.0
lateral_jerk_m_s3 = -98.0665
[[segments]]
duration_s = 3.0
[[segments]]
duration_s = 0.5
lateral_jerk_m_s3 = 98.0665
"#;

const CIRCLE: &str = r#"
kind = "circle"
lat_deg = 35.0
lon_deg = 139.0
radius_m = 50.0
speed_m_s = 15.0
"#;

fn bench(c: &mut Criterion) {
    let seg = toml::from_str::<TrajectoryConfig>(SEGMENTS)
        .unwrap()
        .build()
        .unwrap();
    let circle = toml::from_str::<TrajectoryConfig>(CIRCLE)
        .unwrap()
        .build()
        .unwrap();
    let mut t = 0.0;
    c.bench_function("trajectory_state_segments", |b| {
        b.iter(|| {
            t = (t + 0.001234) % 8.0;
            black_box(seg.state(black_box(t)))
        })
    });
    c.bench_function("trajectory_state_circle", |b| {
        b.iter(|| {
            t = (t + 0.001234) % 8.0;
            black_box(circle.state(black_box(t)))
        })
    });
    c.bench_function("imu_ideal_sample_segments", |b| {
        b.iter(|| {
            t = (t + 0.005) % 7.9;
            black_box(ideal_sample(seg.as_ref(), 0.01 + t, 0.005))
        })
    });
    let samples = synthesize_ideal(seg.as_ref(), 8.0, 200.0);
    let start = nav_state(&seg.state(0.0));
    c.bench_function("ins_update", |b| {
        let mut ins = Strapdown::new(start);
        let mut k = 0;
        b.iter(|| {
            ins.update(black_box(&samples[k % samples.len()]));
            k += 1;
        })
    });
    let clock = ReceiverClock::new(&ClockConfig::default(), 100.0, 1).unwrap();
    c.bench_function("clock_bias_and_drift", |b| {
        b.iter(|| {
            t = (t + 0.000_977) % 100.0;
            black_box((clock.bias_s(black_box(t)), clock.drift_s_s(t)))
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
