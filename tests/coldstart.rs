//! Issue 11, cold start on any recording: end-to-end runs of `gnssrx process` and `track` on
//! simulated files that start at awkward times, with no `--ref-week` (the default reference
//! is the system clock's week, years after the 2021/2022 signals).
//!
//! - A static file 27 s into GPS week 2190 with empty subframe 4/5 words (no data transitions
//!   before the first subframe 1, 3.07 s in): first fix by 22 s, every time tag in week 2190;
//!   the same file assisted by the simulator's nav.rnx: first fix within 8 s.
//! - A file starting exactly at a frame boundary: first fix within 1 s of the fourth
//!   satellite's subframes 1-3 (36.08 s: the first subframe 1 is lost before phase lock).
//! - A car with 0.5 g turns: Doppler-derived velocity within 0.05 m/s RMS of the truth at the
//!   same instant.
//! - A noise-free file (no thermal noise at all) with a satellite blocked at the start: only
//!   simulated satellites are tracked, every other detection is reported with why it has no
//!   channel, no C/N0 is negative, and `track` gives each satellite its own figures.
//! - Thirteen satellites, one unhealthy, twelve channels: the healthy twelve are tracked and
//!   the unhealthy one is reported, not dropped silently.

mod cli_run;
mod scenario_run;

use cli_run::gnssrx_json;
use gnssrx::sim::scenario::{Outage, Scenario};
use scenario_run::{scenario_file, simulate, tmp};
use serde_json::Value;
use std::path::Path;

/// Issue 11: first fix of the 27-s-into-the-week file at most 22 s after its start (its
/// first subframe 1 arrives at 3.07 s; subframes 1-3 complete at 21.07 s).
const MAX_COLD_TTFF_S: f64 = 22.0;
/// Issue 6/21: assisted first fix within 8 s.
const MAX_ASSISTED_TTFF_S: f64 = 8.0;
/// Frame-boundary start: the fourth satellite's subframes 1-3 complete at about 36.08 s (the
/// second frame's subframe 1), and the first fix must follow within 1 s.
const MAX_FRAME_BOUNDARY_TTFF_S: f64 = 37.1;
/// Issue 11: Doppler-derived velocity against the truth at the same instant, 3-D RMS.
const MAX_VELOCITY_RMS_M_S: f64 = 0.05;
/// Raw horizontal RMS of the cold start at 2.6 MHz (measured 1.0 m over the 40 s file).
const MAX_COLD_RAW_HORIZONTAL_RMS_M: f64 = 2.0;
/// Issue 11: bit sync within 1 s of phase lock at 40 dB-Hz or more when the data has
/// transitions.
const MAX_BIT_SYNC_AFTER_LOCK_S: f64 = 1.0;

fn path(p: &Path) -> String {
    p.display().to_string()
}

/// `gnssrx process FILE --truth TRUTH --json --quiet --out OUT` plus `extra`.
fn process(sim: &Path, stem: &str, out: &Path, extra: &[&str]) -> Value {
    let mut args = vec![
        "process".to_string(),
        path(&sim.join(format!("{stem}.ci8"))),
        "--truth".into(),
        path(&sim.join(format!("{stem}_truth.csv"))),
        "--json".into(),
        "--quiet".into(),
        "--out".into(),
        path(out),
    ];
    args.extend(extra.iter().map(|s| s.to_string()));
    gnssrx_json(args)
}

/// A calendar date: year, month, day.
type Date = (i32, u32, u32);

/// The epoch dates of an obs.rnx, and its TIME OF FIRST OBS date.
fn obs_dates(obs: &Path) -> (Vec<Date>, Date) {
    let text = std::fs::read_to_string(obs).unwrap();
    let date = |l: &str| {
        let f: Vec<&str> = l.split_whitespace().collect();
        (
            f[0].parse().unwrap(),
            f[1].parse().unwrap(),
            f[2].parse().unwrap(),
        )
    };
    let first = text
        .lines()
        .find(|l| l.contains("TIME OF FIRST OBS"))
        .map(date)
        .expect("TIME OF FIRST OBS");
    let epochs = text
        .lines()
        .filter(|l| l.starts_with('>'))
        .map(|l| date(&l[1..]))
        .collect();
    (epochs, first)
}

#[test]
fn cold_start_27_s_into_the_week_fixes_by_22_s_with_the_decoded_week() {
    let dir = tmp("coldstart27");
    let mut sc = Scenario::from_file(&scenario_file("coldstart.toml")).unwrap();
    sc.duration_s = 24.0;
    sc.truth.receiver_rate_hz = 10.0;
    simulate(&sc, &dir.join("sim"));
    let v = process(&dir.join("sim"), "rx", &dir.join("rx"), &[]);
    let ttff = v["ttff_s"].as_f64().expect("a fix without --ref-week");
    let h = v["stats_raw"]["horizontal_rms_m"].as_f64().unwrap();
    eprintln!(
        "cold: TTFF {ttff:.2} s, {} fixes, raw H {h:.2} m",
        v["fixes"]
    );
    assert!(ttff <= MAX_COLD_TTFF_S, "TTFF {ttff} s");
    assert!(h <= MAX_COLD_RAW_HORIZONTAL_RMS_M, "raw H RMS {h} m");
    assert_eq!(v["week_source"], "decoded");
    assert!(v["no_fix_reason"].is_null());
    // Week 2190 starts 2021-12-26: every epoch (and the header) carries it, none the
    // system clock's week.
    let (epochs, first) = obs_dates(&dir.join("rx/obs.rnx"));
    assert!(!epochs.is_empty());
    assert!(epochs.iter().all(|&d| d == (2021, 12, 26)), "{epochs:?}");
    assert_eq!(first, (2021, 12, 26));
    let csv = std::fs::read_to_string(dir.join("rx/pvt.csv")).unwrap();
    assert!(csv.lines().skip(1).all(|l| l.starts_with("2190,")));

    // The same file assisted by the simulator's own navigation file.
    let v = process(
        &dir.join("sim"),
        "rx",
        &dir.join("rx_assisted"),
        &["--nav", &path(&dir.join("sim/nav.rnx"))],
    );
    let ttff = v["ttff_s"].as_f64().expect("an assisted fix");
    eprintln!("assisted: TTFF {ttff:.2} s");
    assert!(ttff <= MAX_ASSISTED_TTFF_S, "assisted TTFF {ttff} s");
    assert_eq!(v["week_source"], "assisted");
}

#[test]
fn cold_start_at_a_frame_boundary_fixes_within_1_s_of_the_ephemerides() {
    let dir = tmp("coldstart_frame");
    let mut sc = Scenario::from_file(&scenario_file("coldstart.toml")).unwrap();
    sc.start.tow_s = Some(30.0);
    sc.duration_s = 37.5;
    sc.output.sample_rate_hz = 2.0e6;
    sc.truth.receiver_rate_hz = 10.0;
    simulate(&sc, &dir.join("sim"));
    let v = process(&dir.join("sim"), "rx", &dir.join("rx"), &[]);
    let ttff = v["ttff_s"].as_f64().expect("a fix");
    eprintln!("frame boundary: TTFF {ttff:.2} s");
    assert!(ttff <= MAX_FRAME_BOUNDARY_TTFF_S, "TTFF {ttff} s");
}

#[test]
fn moving_receiver_velocity_belongs_to_its_epoch() {
    let dir = tmp("coldstart_drive");
    let mut sc = Scenario::from_file(&scenario_file("drive.toml")).unwrap();
    // One second before the frame boundary: fixes from about 19 s, through both turns.
    sc.start.tow_s = Some(518_759.0);
    sc.truth.receiver_rate_hz = 100.0;
    simulate(&sc, &dir.join("sim"));
    let v = process(&dir.join("sim"), "car", &dir.join("rx"), &[]);
    let vel = v["stats_raw"]["velocity_rms_m_s"].as_f64().unwrap();
    let fixes = v["fixes_raw"].as_u64().unwrap();
    eprintln!("drive: {fixes} fixes, velocity RMS {vel:.3} m/s");
    assert!(fixes >= 200, "{fixes} fixes");
    assert!(vel <= MAX_VELOCITY_RMS_M_S, "velocity RMS {vel} m/s");
}

#[test]
fn noise_free_file_tracks_only_real_satellites_each_with_its_own_figures() {
    const BLOCKED_PRN: u8 = 19;
    let dir = tmp("coldstart_noise_free");
    let mut sc = Scenario::from_file(&scenario_file("static.toml")).unwrap();
    // One second before a frame boundary, so the run ends with fixes (exit code 0).
    sc.start.tow_s = Some(518_759.0);
    sc.duration_s = 21.0;
    sc.output.sample_rate_hz = 2.0e6;
    sc.output.noise = false;
    sc.truth.receiver_rate_hz = 10.0;
    sc.cn0.outage.push(Outage {
        start_s: 0.0,
        duration_s: 6.0,
        prns: vec![BLOCKED_PRN],
    });
    simulate(&sc, &dir.join("sim"));
    let sats = std::fs::read_to_string(dir.join("sim/rx_sats.csv")).unwrap();
    let mut simulated: Vec<u64> = sats
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(2).unwrap().parse().unwrap())
        .collect();
    simulated.sort_unstable();
    simulated.dedup();
    assert!(simulated.contains(&u64::from(BLOCKED_PRN)));

    let v = process(&dir.join("sim"), "rx", &dir.join("rx"), &[]);
    let found = v["satellites"]["tracked"].as_array().unwrap();
    for c in found {
        let prn = c["prn"].as_u64().unwrap();
        let status = c["status"]["kind"].as_str().unwrap();
        eprintln!("G{prn:02}: {status} {}", c["cn0_dbhz_mean"]);
        if let Some(cn0) = c["cn0_dbhz_mean"].as_f64() {
            assert!(cn0 > 0.0, "G{prn:02} C/N0 {cn0}");
        }
        if simulated.contains(&prn) {
            assert_eq!(status, "tracked", "G{prn:02} is simulated");
        } else {
            assert_ne!(status, "tracked", "G{prn:02} is a ghost");
        }
    }
    for prn in &simulated {
        assert!(
            found.iter().any(|c| c["prn"] == *prn),
            "G{prn:02} not found"
        );
    }

    // `track`: each satellite's own figures, also for the one found mid-file.
    let t = gnssrx_json([
        "track".to_string(),
        path(&dir.join("sim/rx.ci8")),
        "--json".into(),
        "--out".into(),
        path(&dir.join("track")),
    ]);
    for c in t["channels"].as_array().unwrap() {
        let prn = c["prn"].as_u64().unwrap();
        if !simulated.contains(&prn) {
            continue;
        }
        let locked = c["locked_s"].as_f64().unwrap();
        let cn0 = c["cn0_dbhz_mean"]
            .as_f64()
            .expect("C/N0 of a tracked satellite");
        eprintln!("track G{prn:02}: locked {locked:.2} s, {cn0:.1} dB-Hz");
        assert!(cn0 > 40.0, "G{prn:02}: {cn0} dB-Hz");
        assert!(c["bit_sync"].as_bool().unwrap(), "G{prn:02}");
        if prn == u64::from(BLOCKED_PRN) {
            // Blocked for the first 6 s: found by a periodic search, locked for the rest.
            assert!((1.0..15.0).contains(&locked), "G{prn:02} locked {locked} s");
        } else {
            assert!(locked > 20.0, "G{prn:02} locked {locked} s");
        }
    }
}

#[test]
fn twelve_channels_go_to_the_healthy_satellites_and_none_is_dropped_silently() {
    let dir = tmp("coldstart_channels13");
    let Some(_) = gnssrx::testkit::shared_testdata("rinex/brdc0010.22n") else {
        return;
    };
    let mut sc = Scenario::from_file(&scenario_file("channels13.toml")).unwrap();
    sc.duration_s = 8.0;
    sc.truth.receiver_rate_hz = 10.0;
    simulate(&sc, &dir.join("sim"));
    let nav = path(&dir.join("sim/nav.rnx"));
    let v = process(
        &dir.join("sim"),
        "rx",
        &dir.join("rx"),
        &["--nav", &nav, "--max-channels", "12"],
    );
    let found = v["satellites"]["tracked"].as_array().unwrap();
    let status = |prn: u64| {
        found
            .iter()
            .find(|c| c["prn"] == prn)
            .map(|c| c["status"]["kind"].as_str().unwrap().to_string())
    };
    for c in found {
        eprintln!("G{:02}: {}", c["prn"], c["status"]);
    }
    assert_eq!(found.len(), 13, "every satellite found is listed");
    let tracked = found.iter().filter(|c| c["status"]["kind"] == "tracked");
    assert_eq!(tracked.count(), 12);
    assert_eq!(status(11).as_deref(), Some("no_free_channel"));
    assert_eq!(found.iter().find(|c| c["prn"] == 11).unwrap()["health"], 63);
    assert!(v["ttff_s"].as_f64().is_some());
}

#[test]
fn bit_sync_within_1_s_of_phase_lock_at_45_dbhz() {
    let dir = tmp("coldstart_bitsync");
    let mut sc = Scenario::from_file(&scenario_file("static.toml")).unwrap();
    sc.duration_s = 4.0;
    sc.output.sample_rate_hz = 2.0e6;
    simulate(&sc, &dir.join("sim"));
    let t = gnssrx_json([
        "track".to_string(),
        path(&dir.join("sim/rx.ci8")),
        "--json".into(),
        "--out".into(),
        path(&dir.join("track")),
    ]);
    let channels = t["channels"].as_array().unwrap();
    assert!(channels.len() >= 5);
    for c in channels {
        let prn = c["prn"].as_u64().unwrap();
        let csv = std::fs::read_to_string(dir.join(format!("track/track_G{prn:02}.csv"))).unwrap();
        let mut lines = csv.lines();
        let head: Vec<&str> = lines.next().unwrap().split(',').collect();
        let col = |name: &str| head.iter().position(|h| *h == name).unwrap();
        let (t_col, lock_col, sync_col) = (col("t_s"), col("phase_lock"), col("bit_sync"));
        let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
        let first = |c: usize| {
            rows.iter()
                .find(|r| r[c] == "1")
                .map(|r| r[t_col].parse::<f64>().unwrap())
        };
        let lock = first(lock_col).expect("phase lock");
        let sync = first(sync_col).expect("bit sync");
        eprintln!("G{prn:02}: phase lock {lock:.2} s, bit sync {sync:.2} s");
        assert!(sync - lock <= MAX_BIT_SYNC_AFTER_LOCK_S, "G{prn:02}");
    }
}
