//! Weak-signal start (issue 19), end to end through `receiver::run`:
//! - `testdata/scenarios/weak30.toml` (static12's 11 satellites from `brdc0010.22n`, all at
//!   30 dB-Hz, 2 MHz) shortened to 12 s, assisted with the simulator's `nav.rnx`: the quick
//!   dwell finds none, the weak search schedule finds every simulated satellite within 10 s,
//!   and a fix comes;
//! - `testdata/scenarios/weak_noise.toml` (every signal blocked) shortened to 6 s: no detection of the
//!   weak schedule reaches the observables or the PVT, and the detections stay within what
//!   the configured false-alarm probability allows.

mod scenario_run;

use gnssrx::io::rinex::nav::read_nav;
use gnssrx::io::{SampleSource, SourceConfig};
use gnssrx::receiver::{run, NullSink, ReceiverConfig, RunReport, WeakSearchConfig};
use gnssrx::sim::scenario::Scenario;
use gnssrx::testkit::shared_testdata;
use scenario_run::{scenario_file, simulate, tmp};
use std::path::Path;

/// Issue 19: static at 30 dB-Hz, assisted: every satellite acquired within 10 s of the start.
const MAX_ACQUIRED_AT_S: f64 = 10.0;
/// A fix within about 12 s (1 s after the first four ephemerides, with `--nav`), plus margin.
const MAX_TTFF_S: f64 = 13.0;
const WEAK30_DURATION_S: f64 = 12.0;
/// Noise-only signal, s (every weak-search interval but the first sweeps about 3 PRNs).
const NOISE_DURATION_S: f64 = 6.0;
/// Allowed false detections over a noise-only file: three times the expectation of the
/// configured Pfa per PRN search, plus one.
const FALSE_ALARM_MARGIN: f64 = 3.0;

/// Simulate `name` (shortened to `duration_s`) into a fresh folder and run the receiver on
/// it, assisted with the simulator's `nav.rnx`. None when the shared broadcast file is missing
/// and `GNSSRX_SKIP_SHARED=1`.
fn simulate_and_run(name: &str, duration_s: f64) -> Option<(Scenario, RunReport, ReceiverConfig)> {
    shared_testdata("rinex/brdc0010.22n")?;
    let dir = tmp(&format!("weak_start_{name}"));
    let mut sc = Scenario::from_file(&scenario_file(&format!("{name}.toml"))).unwrap();
    sc.duration_s = duration_s;
    simulate(&sc, &dir);
    let nav = read_nav(&dir.join("nav.rnx")).unwrap();
    let mut src = SampleSource::open(&SourceConfig::new(dir.join("rx.ci8"))).unwrap();
    let cfg = ReceiverConfig {
        weak: Some(WeakSearchConfig::default()),
        ..ReceiverConfig::new(2190)
    };
    let report = run(&mut src, &cfg, Some(&nav), &mut NullSink).unwrap();
    let _ = std::fs::remove_dir_all(Path::new(&dir));
    Some((sc, report, cfg))
}

#[test]
fn weak30_assisted_acquires_every_satellite_within_10_s_and_fixes() {
    let Some((sc, report, _)) = simulate_and_run("weak30", WEAK30_DURATION_S) else {
        return;
    };
    let fs = report.fs_hz;
    let w = report.weak_search;
    let later: Vec<(u8, f64)> = report
        .acquired_later
        .iter()
        .map(|a| (a.prn.0, a.at.0 as f64 / fs))
        .collect();
    eprintln!(
        "quick dwell at the start: {:?}; later: {later:?}; TTFF {:?} s, {} raw fixes; weak: {w:?}",
        report.acquired.iter().map(|a| a.prn.0).collect::<Vec<_>>(),
        report.ttff_s,
        report.fixes_raw
    );
    let simulated = sc.satellites.prns.clone().expect("weak30 lists its PRNs");
    assert!(
        report.acquired.is_empty(),
        "the quick dwell should find nothing at 30 dB-Hz (else this tests nothing)"
    );
    for p in &simulated {
        let at = later.iter().find(|(q, _)| q == p).map(|&(_, t)| t);
        assert!(
            at.is_some_and(|t| t <= MAX_ACQUIRED_AT_S),
            "G{p:02}: acquired at {at:?} s, expected within {MAX_ACQUIRED_AT_S} s"
        );
    }
    let false_found = later.iter().filter(|(q, _)| !simulated.contains(q)).count();
    assert_eq!(
        false_found, 0,
        "detections of satellites not simulated: {later:?}"
    );
    let ttff = report.ttff_s.expect("a fix");
    assert!(ttff <= MAX_TTFF_S, "TTFF {ttff} s");
    assert!(report.fixes_raw > 0);
    assert!(w.search_cpu_s > 0.0 && w.detections as usize >= simulated.len());
}

#[test]
fn noise_only_gives_no_detection_to_the_pvt() {
    let Some((_, report, cfg)) = simulate_and_run("weak_noise", NOISE_DURATION_S) else {
        return;
    };
    let w = report.weak_search;
    eprintln!(
        "noise only: later {:?}, epochs {}, fixes {}; weak: {w:?}",
        report
            .acquired_later
            .iter()
            .map(|a| a.prn.0)
            .collect::<Vec<_>>(),
        report.epochs,
        report.fixes_raw
    );
    assert!(w.prns_searched > 0, "the weak schedule must have searched");
    let pfa = cfg.weak.as_ref().unwrap().acquisition.pfa;
    let allowed = FALSE_ALARM_MARGIN * pfa * w.prns_searched as f64 + 1.0;
    assert!(
        (w.detections as f64) <= allowed,
        "{} weak detections in {} PRN searches (allowed {allowed:.1})",
        w.detections,
        w.prns_searched
    );
    assert_eq!(report.epochs, 0, "an observation epoch formed from noise");
    assert_eq!(report.fixes_raw, 0, "a fix from noise");
    assert_eq!(w.locked, 0, "a channel on noise reached bit sync");
}
