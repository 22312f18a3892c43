//! End to end: the receiver's periodic search picks up a satellite that is blocked when the
//! recording starts, and its observations agree with the simulator's truth.
//!
//! Scenario: the static default (nominal constellation, 45 dB-Hz, atmosphere on), 24 s at
//! 2 MHz ci8, with PRN 15 completely blocked (`[[cn0.outage]]`) for the first 8 s. The cold
//! search at 0 s cannot find it, nor can any periodic search before 8 s; the first periodic
//! search after 8 s whose batch (`search_batch` PRNs without a channel, taken in turn) holds
//! PRN 15 must find it (at 10 s with the default batch of 8: the 5 s search takes the first
//! eight PRNs without a channel, 2-10, the 10 s one the next eight, from 11).

use gnssrx::io::{SampleSource, SourceConfig};
use gnssrx::observables::ObservationEpoch;
use gnssrx::receiver::{run, ReceiverConfig, ReceiverSink};
use gnssrx::signal::Prn;
use gnssrx::sim::run::simulate_to_dir;
use gnssrx::sim::scenario::Scenario;
use std::collections::HashMap;
use std::path::{Path, PathBuf};

const BLOCKED: Prn = Prn(15);
const OUTAGE_S: f64 = 8.0;
const DURATION_S: f64 = 24.0;
const SEARCH_INTERVAL_MS: u32 = 5000;
/// Pull-in time allowed between the search that finds it and phase lock, s.
const MAX_PULL_IN_S: f64 = 1.0;
/// Pseudorange difference to a satellite tracked from the start, against the simulator's
/// truth. Measured: worst 2.4 m over 58 epochs, slowly varying (code tracking errors of two
/// channels at 45 dB-Hz; larger than the DLL jitter formula, about 0.4 m each: left to the
/// tracking issue). A wrong TOW anchor or code-period count would give 293 m per chip or
/// 300 km per code period.
const MAX_PSEUDORANGE_DIFF_ERR_M: f64 = 4.0;

fn scenario_text() -> String {
    format!(
        r#"
name = "blocked_at_start"
duration_s = {DURATION_S}
seed = 3
nav_data = "lnav"
[start]
week = 2190
tow_s = 518760.0
[output]
sample_rate_hz = 2.0e6
if_hz = 0.0
format = "ci8"
[constellation]
source = "nominal"
[satellites]
elevation_mask_deg = 5.0
[cn0]
dbhz = 45.0
[[cn0.outage]]
start_s = 0.0
duration_s = {OUTAGE_S}
prns = [{}]
[atmosphere]
iono = true
tropo = true
[[receiver]]
name = "rx"
[receiver.trajectory]
kind = "static"
lat_deg = 35.681
lon_deg = 139.767
height_m = 40.0
[receiver.clock]
bias_s = 1.0e-4
drift_s_s = 2.0e-7
preset = "ocxo"
[truth]
receiver_rate_hz = 10.0
satellite_rate_hz = 10.0
"#,
        BLOCKED.0
    )
}

#[derive(Default)]
struct Epochs(Vec<ObservationEpoch>);
impl ReceiverSink for Epochs {
    fn observation(&mut self, epoch: &ObservationEpoch) {
        self.0.push(epoch.clone());
    }
}

/// True pseudorange (with the satellite and receiver clocks and the atmosphere), m, per
/// (receiver time in 0.1 s steps, PRN) from `rx_sats.csv`.
fn truth_pseudoranges(path: &Path) -> HashMap<(u64, u8), f64> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| head.iter().position(|h| *h == name).unwrap();
    let (t, prn, pr) = (col("t_rx_s"), col("prn"), col("pseudorange_m"));
    lines
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            let t_s: f64 = f[t].parse().unwrap();
            (
                ((t_s * 10.0).round() as u64, f[prn].parse().unwrap()),
                f[pr].parse().unwrap(),
            )
        })
        .collect()
}

#[test]
fn satellite_blocked_at_start_is_acquired_and_tracked_later() {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("receiver_acquisition");
    let scenario = Scenario::from_toml(&scenario_text(), Path::new("blocked.toml"), &dir).unwrap();
    simulate_to_dir(&scenario, None, &dir, &mut |_, _| {}).unwrap();
    let mut src = SampleSource::open(&SourceConfig::new(dir.join("rx.ci8"))).unwrap();
    let fs = src.fs_hz();
    let cfg = ReceiverConfig {
        search_interval_ms: SEARCH_INTERVAL_MS,
        pvt: None,
        smoothing: None,
        ..ReceiverConfig::new(2190)
    };
    let mut sink = Epochs::default();
    let report = run(&mut src, &cfg, None, &mut sink).unwrap();

    let cold: Vec<u8> = report.acquired.iter().map(|a| a.prn.0).collect();
    eprintln!("cold start: {cold:?}");
    assert!(cold.len() >= 4, "{cold:?}");
    assert!(!cold.contains(&BLOCKED.0), "{cold:?}");
    let later: Vec<(u8, f64)> = report
        .acquired_later
        .iter()
        .map(|a| (a.prn.0, a.at.0 as f64 / fs))
        .collect();
    eprintln!("found later: {later:?}");
    let found = report
        .acquired_later
        .iter()
        .find(|a| a.prn == BLOCKED)
        .expect("the blocked satellite is found by a periodic search");
    let at_s = found.at.0 as f64 / fs;
    // The rotating search: which periodic search first takes PRN 15 after the outage.
    let batch = cfg.search_batch;
    let all: Vec<Prn> = cfg.prns.clone();
    let mut cursor = 0usize;
    let mut expected_s = None;
    for k in 1.. {
        let t_s = k as f64 * SEARCH_INTERVAL_MS as f64 * 1e-3;
        if t_s >= DURATION_S {
            break;
        }
        let mut taken = Vec::new();
        let first = cursor;
        for i in 0..all.len() {
            let j = (first + i) % all.len();
            if taken.len() == batch {
                break;
            }
            if !cold.contains(&all[j].0) {
                taken.push(all[j]);
                cursor = (j + 1) % all.len();
            }
        }
        if t_s >= OUTAGE_S && taken.contains(&BLOCKED) {
            expected_s = Some(t_s);
            break;
        }
    }
    let expected_s = expected_s.expect("a search takes the blocked PRN within the file");
    eprintln!("expected at the {expected_s} s search");
    assert!((at_s - expected_s).abs() < 1e-9, "found at {at_s} s");
    let min_tracked_s = DURATION_S - expected_s - MAX_PULL_IN_S;
    let ch = report.channels.iter().find(|c| c.prn == BLOCKED.0).unwrap();
    eprintln!("G{:02}: {ch:?}", BLOCKED.0);
    assert!(ch.tracked_s >= min_tracked_s, "tracked {} s", ch.tracked_s);
    assert!(ch.bit_sync);

    // Its observations, against a satellite tracked from the start.
    let truth = truth_pseudoranges(&dir.join("rx_sats.csv"));
    let reference = Prn(cold[0]);
    let mut n = 0;
    let mut worst: f64 = 0.0;
    for e in &sink.0 {
        let get = |p: Prn| e.sats.iter().find(|s| s.prn == p);
        let (Some(b), Some(r)) = (get(BLOCKED), get(reference)) else {
            continue;
        };
        let k = (e.sample.unwrap().0 as f64 / fs * 10.0).round() as u64;
        let expected_m = truth[&(k, BLOCKED.0)] - truth[&(k, reference.0)];
        let err = (b.pseudorange_m - r.pseudorange_m) - expected_m;
        worst = worst.max(err.abs());
        n += 1;
    }
    eprintln!(
        "G{:02}: {n} observations, worst pseudorange-difference error {worst:.2} m",
        BLOCKED.0
    );
    assert!(n >= 10, "{n} observations");
    assert!(worst <= MAX_PSEUDORANGE_DIFF_ERR_M, "{worst} m");
}
