//! End to end on the driving scenario (`testdata/scenarios/drive.toml`: urban car, 0-15 m/s,
//! turns up to 0.5 g, elevation-dependent C/N0 48 dB-Hz at zenith), simulated at 2 MHz and
//! processed by `gnssrx process` without assistance: issue 6's driving budget, horizontal RMS
//! of the raw solutions against the simulator's truth at most 2 m.

mod cli_run;

use cli_run::gnssrx_json;
use std::path::{Path, PathBuf};

use gnssrx::sim::run::simulate_to_dir;
use gnssrx::sim::scenario::Scenario;

/// Issue 6: "a driving scenario: horizontal RMS at most 2 m raw".
const MAX_RAW_HORIZONTAL_RMS_M: f64 = 2.0;
/// Sanity bounds on the same run (not issue budgets): the vertical error stays within the
/// static case's 2 m budget doubled for the dynamics, and Doppler velocity within 0.2 m/s.
const MAX_RAW_VERTICAL_RMS_M: f64 = 4.0;
const MAX_VELOCITY_RMS_M_S: f64 = 0.2;
/// Test sample rate (the shipped file is 4 MHz; 2 MHz keeps the test short).
const FS_HZ: f64 = 2.0e6;

#[test]
fn drive_raw_horizontal_rms_within_2_m() {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("process_drive");
    let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("testdata/scenarios/drive.toml");
    let mut sc = Scenario::from_file(&file).unwrap();
    sc.output.sample_rate_hz = FS_HZ;
    sc.truth.receiver_rate_hz = 10.0;
    sc.validate().unwrap();
    simulate_to_dir(&sc, None, &dir.join("sim"), &mut |_, _| {}).unwrap();
    let path = |p: PathBuf| p.display().to_string();
    let v = gnssrx_json([
        "process".to_string(),
        path(dir.join("sim/car.ci8")),
        "--truth".into(),
        path(dir.join("sim/car_truth.csv")),
        "--ref-week".into(),
        "2190".into(),
        "--json".into(),
        "--quiet".into(),
        "--out".into(),
        path(dir.join("rx")),
    ]);
    let ttff = v["ttff_s"].as_f64().expect("a fix");
    let raw = &v["stats_raw"];
    let h = raw["horizontal_rms_m"].as_f64().unwrap();
    let vr = raw["vertical_rms_m"].as_f64().unwrap();
    let vel = raw["velocity_rms_m_s"].as_f64().unwrap();
    let epochs = raw["epochs"].as_u64().unwrap();
    eprintln!(
        "TTFF {ttff} s, {epochs} raw fixes: H RMS {h:.2} m, V RMS {vr:.2} m, velocity RMS {vel:.3} m/s"
    );
    assert!(epochs >= 10, "{epochs} fixes");
    assert!(h <= MAX_RAW_HORIZONTAL_RMS_M, "H RMS {h} m");
    assert!(vr <= MAX_RAW_VERTICAL_RMS_M, "V RMS {vr} m");
    assert!(vel <= MAX_VELOCITY_RMS_M_S, "velocity RMS {vel} m/s");
}
