//! Speed of the RTK filter: one epoch (double differences, EKF update, LAMBDA with the ratio
//! test, the fixed-solution check and the hold) of the GEONET pair 3040/0759 at the epoch with
//! the most common satellites (0 deg mask), the filter warmed up (fixed) on the epochs before.
//! Target: <= 0.5 ms per epoch (issue 16; RTKLIB takes about 0.5 ms).
//! Run: `cargo bench --bench rtk -- --measurement-time 3 --warm-up-time 1`.

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use gnssrx::frames::Position;
use gnssrx::io::rinex::nav::read_nav;
use gnssrx::io::rinex::obs::read_obs;
use gnssrx::rtk::dd::match_epochs;
use gnssrx::rtk::filter::{RtkConfig, RtkFilter};
use gnssrx::testkit::shared_testdata;

/// Satellites the target is stated for (the file has at most this many in common).
const SATELLITES: usize = 10;

fn bench(c: &mut Criterion) {
    let (Some(base_path), Some(rover_path), Some(nav_path)) = (
        shared_testdata("rinex/gsi/30400920.05o"),
        shared_testdata("rinex/gsi/07590920.05o"),
        shared_testdata("rinex/gsi/07590920.05n"),
    ) else {
        return;
    };
    let base = read_obs(&base_path).expect("base observation file");
    let rover = read_obs(&rover_path).expect("rover observation file");
    let store = read_nav(&nav_path).expect("navigation file").store();
    let config = RtkConfig {
        elevation_mask_deg: 0.0,
        ..Default::default()
    };
    let base_pos = Position::new(-3978241.958, 3382840.234, 3649900.853);
    let mut filter = RtkFilter::new(config, base_pos).expect("valid config");
    let pairs = match_epochs(&base.epochs, &rover.epochs, 0.025);
    // The epoch (after the first fix) with the most common satellites.
    let mut chosen: Option<(usize, RtkFilter, usize)> = None;
    for (k, p) in pairs.iter().enumerate() {
        let warm = filter.clone();
        if let Ok(s) = filter.step(&base.epochs[p.base], &rover.epochs[p.rover], &store) {
            if k > 5 && chosen.as_ref().map_or(true, |c| s.sats > c.0) {
                chosen = Some((s.sats, warm, k));
            }
        }
    }
    let (sats, warm, k) = chosen.expect("an epoch with a solution");
    eprintln!("benchmarked epoch {k}: {sats} common satellites (target {SATELLITES})");
    let (b, r) = (&base.epochs[pairs[k].base], &rover.epochs[pairs[k].rover]);
    c.bench_function(&format!("rtk_epoch_{sats}_satellites"), |bch| {
        bch.iter(|| {
            let mut f = warm.clone();
            f.step(black_box(b), black_box(r), &store)
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
