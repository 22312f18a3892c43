//! End to end with the TCXO oscillator preset: `static.toml` with `preset = "tcxo"` is
//! simulated and processed by the CLI, and the receiver decodes the ephemerides and fixes
//! within the budgets. (At 2 MHz the raw horizontal RMS is 1.0 m, at the budget, so the test
//! keeps the scenario's 4 MHz: about 4 s of CPU.)
//!
//! The TCXO's short-term noise is band-limited (see `sim::clock`); before that, its white FM
//! to 50 Hz made the scalar PLL lose lock every few seconds and no ephemeris was decoded.

mod cli_run;

use cli_run::gnssrx_json as gnssrx;
use std::path::PathBuf;

/// Budgets for a static 40 s run at 45 dB-Hz with a TCXO: the horizontal one is the
/// demo's (issue 6); measured 0.63 m horizontal and 1.93 m vertical, so the vertical budget
/// is looser than the demo's 2.0 m (the TCXO's random-walk frequency adds clock noise the
/// single-epoch solution absorbs mostly in height).
const MAX_RAW_HORIZONTAL_RMS_M: f64 = 1.0;
const MAX_RAW_VERTICAL_RMS_M: f64 = 2.5;
/// Fewest satellites with a decoded ephemeris (static.toml shows 6).
const MIN_SATELLITES_WITH_EPHEMERIS: usize = 5;

#[test]
fn tcxo_scenario_processes_to_a_fix() {
    let dir = std::env::temp_dir().join(format!("gnssrx_tcxo_test_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let src = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("testdata/scenarios/static.toml");
    let text = std::fs::read_to_string(src).unwrap();
    let edited = text.replacen("preset = \"ocxo\"", "preset = \"tcxo\"", 1);
    assert!(edited.contains("preset = \"tcxo\""));
    let scenario = dir.join("tcxo.toml");
    std::fs::write(&scenario, edited).unwrap();
    let sim_dir = dir.join("sim");
    let s = |p: &PathBuf| p.display().to_string();
    gnssrx(["simulate", &s(&scenario), "--out", &s(&sim_dir), "--json"]);
    let v = gnssrx([
        "process",
        &s(&sim_dir.join("rx.ci8")),
        "--truth",
        &s(&sim_dir.join("rx_truth.csv")),
        "--json",
        "--out",
        &s(&dir.join("proc")),
    ]);
    let tracked = v["satellites"]["tracked"].as_array().unwrap();
    let with_eph = tracked
        .iter()
        .filter(|t| t["ephemeris"].as_bool() == Some(true))
        .count();
    let hr = v["stats_raw"]["horizontal_rms_m"].as_f64().expect("a fix");
    let vr = v["stats_raw"]["vertical_rms_m"].as_f64().unwrap();
    eprintln!(
        "TCXO: {} tracked, {with_eph} with ephemeris, TTFF {:?} s, raw H RMS {hr:.2} m, V RMS {vr:.2} m",
        tracked.len(),
        v["ttff_s"].as_f64()
    );
    assert!(
        with_eph >= MIN_SATELLITES_WITH_EPHEMERIS,
        "{with_eph} ephemerides"
    );
    assert!(hr <= MAX_RAW_HORIZONTAL_RMS_M, "raw horizontal RMS {hr} m");
    assert!(vr <= MAX_RAW_VERTICAL_RMS_M, "raw vertical RMS {vr} m");
    let _ = std::fs::remove_dir_all(&dir);
}
