//! Issue 20, integrity at low C/N0: never a kilometre-wrong fix marked valid.
//!
//! - The simulator's C/N0 staircase on `static12.toml` (11 satellites from the real
//!   brdc0010.22n): 45 dB-Hz falling 3 dB every 3 s down to 15 dB-Hz, 36 s at 2 MHz, processed
//!   assisted (`--nav`). (`cn0_staircase.toml` itself has 6 satellites, whose HPL of about
//!   68 m is above the 50 m alert limit at any C/N0.) no fix marked valid (raw or smoothed) has a
//!   horizontal error above the 50 m alert limit; every fix while the signals are at 36 dB-Hz
//!   or more is valid and has the same position (to 1 mm) as a run with the integrity screen
//!   turned off (`--cn0-floor -1`, the prediction check cannot exclude at that C/N0); fixes
//!   below the floor are marked invalid, counted in `fixes_invalid`, and GGA says quality 0
//!   for them.
//! - Lock indicators on noise: real tracking channels (every PRN, scalar loops) run on
//!   complex Gaussian noise at 2 MHz for 0.08 channel-hours by default
//!   (`GNSSRX_NOISE_CHANNEL_HOURS` sets more); a channel that gives up (idle, or lost for 2 s)
//!   restarts at a new code phase and Doppler. Counted: lock declarations (entering
//!   `Tracking`/`BitSynced`, from which the observables take measurements) and
//!   measurement-valid declarations (that, with the reported C/N0 at or above the 32 dB-Hz
//!   floor). Asserted: no measurement-valid declaration. Measured with
//!   `GNSSRX_NOISE_CHANNEL_HOURS=0.533` (60 s, every PRN): 30 lock declarations (56 per
//!   channel-hour: the channel's own indicators do lock on noise, at a reported C/N0 of at
//!   most 26.2 dB-Hz) and none measurement-valid, a rate below 3 / 0.53 h = 5.6 per
//!   channel-hour at 95 % confidence; the one per channel-hour needs 3 channel-hours
//!   with none.

mod cli_run;
mod scenario_run;

use cli_run::gnssrx_json;
use gnssrx::dsp::SampleBlock;
use gnssrx::frames::{Ecef, Lla, Position};
use gnssrx::signal::Prn;
use gnssrx::sim::scenario::{Scenario, Staircase};
use gnssrx::sim::trajectory::TrajectoryConfig;
use gnssrx::testkit::shared_testdata;
use gnssrx::tracking::{ChannelConfig, ChannelInit, ChannelOutput, ChannelState, TrackingChannel};
use gnssrx::units::SampleIndex;
use num_complex::Complex32;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use scenario_run::{scenario_file, simulate, tmp};
use serde_json::Value;
use std::path::Path;

/// Issue 20: the horizontal alert limit (the default of `--alert-limit-m`), m.
const ALERT_LIMIT_M: f64 = 50.0;
/// Fixes while the signals are at or above this C/N0 must all be valid and unchanged, dB-Hz.
const HIGH_CN0_DBHZ: f64 = 36.0;
/// The default C/N0 floor, dB-Hz.
const CN0_FLOOR_DBHZ: f64 = gnssrx::pvt::integrity::DEFAULT_CN0_FLOOR_DBHZ;
/// Time the reported C/N0 takes to follow a step, s.
const CN0_LAG_S: f64 = 1.0;
/// Two runs' positions agree to this, m.
const SAME_POSITION_M: f64 = 1e-3;
/// Channel time on noise of the default run, h (GNSSRX_NOISE_CHANNEL_HOURS overrides).
const DEFAULT_NOISE_CHANNEL_HOURS: f64 = 0.08;
/// Start of the scenario's week time, s.
const START_TOW_S: f64 = 518_760.0;
/// Length of the simulated staircase, s (15 dB-Hz from 30 s).
const DURATION_S: f64 = 36.0;
/// The staircase: start, step and interval.
const STAIR_START_DBHZ: f64 = 45.0;
const STAIR_STEP_DB: f64 = -3.0;
const STAIR_EVERY_S: f64 = 3.0;

/// One row of pvt.csv.
#[derive(Debug, Clone)]
struct Row {
    t_s: f64,
    position: Position<Ecef>,
    solution: String,
    valid: bool,
    hpl_m: Option<f64>,
}

fn read_pvt(path: &Path) -> Vec<Row> {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lines = text.lines();
    let head: Vec<&str> = lines.next().expect("pvt.csv header").split(',').collect();
    let col = |name: &str| {
        head.iter()
            .position(|h| *h == name)
            .unwrap_or_else(|| panic!("pvt.csv: no column {name}"))
    };
    let (tow, x, y, z, sol, valid, hpl) = (
        col("tow_s"),
        col("x_m"),
        col("y_m"),
        col("z_m"),
        col("solution"),
        col("valid"),
        col("hpl_m"),
    );
    lines
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            let num = |i: usize| f[i].parse::<f64>().unwrap();
            Row {
                t_s: num(tow) - START_TOW_S,
                position: Position::new(num(x), num(y), num(z)),
                solution: f[sol].to_string(),
                valid: f[valid] == "1",
                hpl_m: f[hpl].parse().ok(),
            }
        })
        .collect()
}

fn horizontal_error_m(p: &Position<Ecef>, truth: &Position<Ecef>) -> f64 {
    let e = truth.enu_rotation() * (p.xyz_m - truth.xyz_m);
    e.x.hypot(e.y)
}

/// The staircase's C/N0 at file time `t_s`.
fn stair_cn0_dbhz(t_s: f64) -> f64 {
    (STAIR_START_DBHZ + STAIR_STEP_DB * (t_s / STAIR_EVERY_S).floor()).max(15.0)
}

fn process(sim: &Path, out: &Path, extra: &[&str]) -> Value {
    let p = |f: &str| sim.join(f).display().to_string();
    let mut args = vec![
        "process".to_string(),
        p("rx.ci8"),
        "--truth".into(),
        p("rx_truth.csv"),
        "--nav".into(),
        p("nav.rnx"),
        "--json".into(),
        "--quiet".into(),
        "--out".into(),
        out.display().to_string(),
    ];
    args.extend(extra.iter().map(|s| s.to_string()));
    gnssrx_json(args)
}

#[test]
fn no_valid_fix_beyond_the_alert_limit_on_a_cn0_staircase() {
    let Some(_) = shared_testdata("rinex/brdc0010.22n") else {
        return;
    };
    let sim = tmp("integrity_staircase_sim");
    let mut sc = Scenario::from_file(&scenario_file("static12.toml")).unwrap();
    sc.duration_s = DURATION_S;
    sc.output.sample_rate_hz = 2.0e6;
    sc.cn0.dbhz = Some(STAIR_START_DBHZ);
    sc.cn0.staircase = Some(Staircase {
        step_db: STAIR_STEP_DB,
        every_s: STAIR_EVERY_S,
        floor_dbhz: Some(15.0),
    });
    simulate(&sc, &sim);
    let truth = match &sc.receiver[0].trajectory {
        TrajectoryConfig::Static(c) => Lla::from_deg(c.lat_deg, c.lon_deg, c.height_m).to_ecef(),
        _ => panic!("static12.toml: expected a static receiver"),
    };

    let out = tmp("integrity_staircase_rx");
    let j = process(&sim, &out, &[]);
    let rows = read_pvt(&out.join("pvt.csv"));
    let plain_out = tmp("integrity_staircase_nofloor");
    let j_plain = process(&sim, &plain_out, &["--cn0-floor", "-1"]);
    let plain = read_pvt(&plain_out.join("pvt.csv"));

    // Per 3 s step: valid / invalid counts, RMS of the valid fixes, mean HPL (raw).
    let mut worst_valid = 0.0f64;
    for (label, rows) in [("default", &rows), ("--cn0-floor -1", &plain)] {
        println!("{label}:");
        for step in 0..12 {
            let (t0, t1) = (
                step as f64 * STAIR_EVERY_S,
                (step + 1) as f64 * STAIR_EVERY_S,
            );
            let raw: Vec<&Row> = rows
                .iter()
                .filter(|r| r.solution == "raw" && r.t_s >= t0 && r.t_s < t1)
                .collect();
            if raw.is_empty() {
                continue;
            }
            let valid: Vec<f64> = raw
                .iter()
                .filter(|r| r.valid)
                .map(|r| horizontal_error_m(&r.position, &truth))
                .collect();
            let all: Vec<f64> = raw
                .iter()
                .map(|r| horizontal_error_m(&r.position, &truth))
                .collect();
            let rms =
                |v: &[f64]| (v.iter().map(|x| x * x).sum::<f64>() / v.len().max(1) as f64).sqrt();
            let hpls: Vec<f64> = raw
                .iter()
                .filter_map(|r| r.hpl_m)
                .filter(|h| h.is_finite())
                .collect();
            println!(
            "{:4.1} dB-Hz, t {t0:4.1}-{t1:4.1} s: {} valid, {} invalid, valid H RMS {:.2} m, all H RMS {:.2} m, mean HPL {:.1} m",
            stair_cn0_dbhz(t0),
            valid.len(),
            raw.len() - valid.len(),
            rms(&valid),
            rms(&all),
            hpls.iter().sum::<f64>() / hpls.len().max(1) as f64
        );
        }
    }
    for r in rows.iter().chain(&plain).filter(|r| r.valid) {
        let h = horizontal_error_m(&r.position, &truth);
        worst_valid = worst_valid.max(h);
        assert!(
            h <= ALERT_LIMIT_M,
            "{} fix at {:.1} s ({:.0} dB-Hz) marked valid with a horizontal error of {h:.1} m",
            r.solution,
            r.t_s,
            stair_cn0_dbhz(r.t_s)
        );
    }
    println!("largest horizontal error of a valid fix: {worst_valid:.2} m");

    // The high-C/N0 start: every fix valid, the same as without the screen.
    let high: Vec<&Row> = rows
        .iter()
        .filter(|r| stair_cn0_dbhz(r.t_s) >= HIGH_CN0_DBHZ)
        .collect();
    assert!(
        high.len() >= 20,
        "only {} fixes at >= {HIGH_CN0_DBHZ} dB-Hz",
        high.len()
    );
    for r in &high {
        assert!(
            r.valid,
            "{} fix at {:.1} s invalid at high C/N0",
            r.solution, r.t_s
        );
        let twin = plain
            .iter()
            .find(|p| p.solution == r.solution && (p.t_s - r.t_s).abs() < 1e-6)
            .unwrap_or_else(|| {
                panic!("no {} fix at {:.1} s without the screen", r.solution, r.t_s)
            });
        let d = (twin.position.xyz_m - r.position.xyz_m).norm();
        assert!(
            d <= SAME_POSITION_M,
            "{} fix at {:.1} s moved {d} m",
            r.solution,
            r.t_s
        );
    }

    // With the floor, measurements below it are excluded and counted, and no fix comes from
    // them; without it, the fixes whose RAIM fails or whose HPL is too large are marked:
    // invalid, counted apart, GGA quality 0.
    assert!(j["integrity"]["excluded_cn0_floor"].as_u64().unwrap() > 0);
    assert!(j["integrity"]["hpl_mean_m"].as_f64().is_some());
    // (The reported C/N0 is a 500 ms average: allow it 1 s to follow a step.)
    for r in &rows {
        assert!(
            stair_cn0_dbhz(r.t_s - CN0_LAG_S) >= CN0_FLOOR_DBHZ,
            "{} fix at {:.1} s from measurements below the floor",
            r.solution,
            r.t_s
        );
    }
    let j = j_plain;
    let out = plain_out;
    let rows = plain;
    let invalid = j["fixes_invalid"].as_u64().expect("summary: fixes_invalid");
    assert!(
        invalid > 0,
        "no invalid fix without the floor on a staircase down to 15 dB-Hz"
    );
    assert_eq!(j["integrity"]["fixes_invalid"].as_u64(), Some(invalid));
    let nmea = std::fs::read_to_string(out.join("pvt.nmea")).unwrap();
    let gga_quality: Vec<&str> = nmea
        .lines()
        .filter(|l| l.starts_with("$GPGGA"))
        .map(|l| l.split(',').nth(6).unwrap())
        .collect();
    let primary_invalid = rows
        .iter()
        .filter(|r| r.solution == "smoothed" && !r.valid)
        .count();
    assert_eq!(
        gga_quality.iter().filter(|q| **q == "0").count(),
        primary_invalid,
        "GGA quality 0 on exactly the invalid fixes"
    );
}

/// Complex Gaussian noise, unit variance per component, in blocks of `len` samples.
struct Noise {
    rng: ChaCha8Rng,
    next: u64,
}

impl Noise {
    fn fill(&mut self, buf: &mut [Complex32]) -> SampleIndex {
        for z in buf.iter_mut() {
            *z = Complex32::new(
                StandardNormal.sample(&mut self.rng),
                StandardNormal.sample(&mut self.rng),
            );
        }
        let start = SampleIndex(self.next);
        self.next += buf.len() as u64;
        start
    }
}

#[test]
fn lock_indicators_do_not_declare_valid_measurements_on_noise() {
    const FS_HZ: f64 = 2.0e6;
    const BLOCK: usize = 2000;
    let channel_hours: f64 = std::env::var("GNSSRX_NOISE_CHANNEL_HOURS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(DEFAULT_NOISE_CHANNEL_HOURS);
    let prns: Vec<u8> = (1..=32).collect();
    let seconds_per_prn = channel_hours * 3600.0 / prns.len() as f64;
    let cfg = ChannelConfig::new(FS_HZ);
    let mut rng = ChaCha8Rng::seed_from_u64(20);
    let mut noise = Noise {
        rng: ChaCha8Rng::seed_from_u64(2020),
        next: 0,
    };
    let mut buf = vec![Complex32::new(0.0, 0.0); BLOCK];
    let mut out = ChannelOutput::default();
    let (mut locks, mut valid_locks, mut starts) = (0u64, 0u64, 0u64);
    let mut max_cn0 = f64::NEG_INFINITY;
    // All channels see the same noise, as on one front end.
    let mut chans: Vec<(TrackingChannel, bool, bool, u64)> = Vec::new();
    let mut start_channel = |prn: u8, at: SampleIndex, rng: &mut ChaCha8Rng| {
        starts += 1;
        let init = ChannelInit {
            prn: Prn(prn),
            at,
            code_phase_chips: rng.gen_range(0.0..1023.0),
            doppler_hz: rng.gen_range(-5000.0..5000.0),
        };
        (
            TrackingChannel::new(&cfg, &init).unwrap(),
            false,
            false,
            0u64,
        )
    };
    for &p in &prns {
        chans.push(start_channel(p, SampleIndex(0), &mut rng));
    }
    let blocks = (seconds_per_prn * FS_HZ / BLOCK as f64).ceil() as u64;
    let mut restart = Vec::new();
    for _ in 0..blocks {
        let start = noise.fill(&mut buf);
        let block = SampleBlock {
            start,
            samples: &buf,
        };
        for (k, (ch, locked, valid, lost_ms)) in chans.iter_mut().enumerate() {
            out.clear();
            ch.process(&block, &mut out);
            let state = ch.state();
            let now_locked = matches!(state, ChannelState::Tracking | ChannelState::BitSynced);
            let cn0 = ch.cn0_dbhz();
            if now_locked {
                if let Some(c) = cn0 {
                    max_cn0 = max_cn0.max(c);
                }
            }
            let now_valid = now_locked && cn0.is_some_and(|c| c >= CN0_FLOOR_DBHZ);
            if now_locked && !*locked {
                locks += 1;
            }
            if now_valid && !*valid {
                valid_locks += 1;
            }
            *locked = now_locked;
            *valid = now_valid;
            *lost_ms = if state == ChannelState::Lost {
                *lost_ms + (BLOCK as f64 / FS_HZ * 1e3) as u64
            } else {
                0
            };
            if state == ChannelState::Idle || *lost_ms >= 2000 {
                restart.push(k);
            }
        }
        for k in restart.drain(..) {
            chans[k] = start_channel(prns[k], block.end(), &mut rng);
        }
    }
    let hours = blocks as f64 * BLOCK as f64 / FS_HZ * prns.len() as f64 / 3600.0;
    println!(
        "noise: {hours:.2} channel-hours, {starts} channel starts, {locks} lock declarations \
         ({:.1} per channel-hour), {valid_locks} measurement-valid declarations (C/N0 >= \
         {CN0_FLOOR_DBHZ} dB-Hz); highest C/N0 reported while declared locked: {max_cn0:.1} dB-Hz",
        locks as f64 / hours
    );
    assert_eq!(
        valid_locks, 0,
        "measurement-valid declarations on noise over {hours:.2} channel-hours"
    );
}
