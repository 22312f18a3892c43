//! `gnssrx acquire` on files shorter than the default dwell, and the detection threshold of
//! each PRN in its JSON document.
//!
//! - The GNSS-SDR 2 ms test signal (cf32, 4 MHz, PRN 1 at +1680 Hz, code offset 524 samples,
//!   see `../shared/testdata/README.md`) with the default flags: the search falls back to a
//!   single dwell of 1 ms x 2 (the largest non-coherent count that fits), says so in a note
//!   without the old run of blanks, and finds PRN 1; a search of absent PRNs exits 1 with the
//!   JSON document; an explicit `--noncoherent` that does not fit is an error naming the
//!   largest that does.
//! - A 4 ms cf32 file written by the simulator's library API (the built-in scenario, 45 dB-Hz):
//!   the search runs 1 ms x 4 and finds the simulated satellites at their true Doppler.
//! - The PocketSDR 4 MHz real recording: every PRN's metric is compared with the threshold of
//!   the dwell it names (found: above it, not found: at most it), for the default multiple
//!   dwell and for the single dwell.

use gnssrx::io::SampleFormat;
use gnssrx::signal::Prn;
use gnssrx::sim::run::{simulate_to_dir, simulate_to_memory};
use gnssrx::sim::scenario::Scenario;
use gnssrx::testkit::shared_testdata;
use serde_json::Value;
use std::path::Path;
use std::process::{Command, Output};

const GNSSSDR_FILE: &str = "if/gnsssdr_GPS_L1_CA_ID_1_Fs_4Msps_2ms.dat";
const POCKETSDR_FILE: &str = "if/pocketsdr_L1_20211202_084700_4MHz_IQ.bin";
/// Doppler and code-offset tolerances of a 1 ms search (half the 500 Hz grid step; a sample).
const MAX_DOPPLER_ERR_HZ: f64 = 250.0;
const MAX_CODE_ERR_SAMPLES: f64 = 1.0;

fn acquire(file: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_gnssrx"))
        .arg("acquire")
        .arg(file)
        .args(args)
        .output()
        .expect("run gnssrx")
}

fn json(out: &Output) -> Value {
    serde_json::from_slice(&out.stdout).unwrap_or_else(|e| {
        panic!(
            "stdout is not one JSON document ({e}); stderr:\n{}",
            String::from_utf8_lossy(&out.stderr)
        )
    })
}

/// Every entry names its dwell, and its metric is on the side of its threshold that its list
/// says (a not-found entry above it must name the satellite it is a cross-correlation of).
fn assert_metrics_against_thresholds(doc: &Value, dwell: &str, noncoherent: u64) {
    for (list, found) in [("satellites", true), ("not_found", false)] {
        for s in doc[list].as_array().unwrap() {
            let prn = &s["prn"];
            let metric = s["metric"].as_f64().unwrap();
            let threshold = s["threshold"].as_f64().unwrap();
            assert_eq!(s["dwell"]["name"], dwell, "{list} {prn}");
            assert_eq!(s["dwell"]["noncoherent"], noncoherent, "{list} {prn}");
            assert_eq!(s["dwell"]["coherent_ms"], 1, "{list} {prn}");
            assert!(threshold > 1.0, "{list} {prn}: threshold {threshold}");
            if found {
                assert!(metric > threshold, "found {prn}: {metric} <= {threshold}");
            } else if s.get("cross_correlation_of").is_none() {
                assert!(
                    metric <= threshold,
                    "not found {prn}: {metric} > {threshold}"
                );
            }
        }
    }
}

#[test]
fn two_ms_file_is_searched_with_two_blocks() {
    let Some(path) = shared_testdata(GNSSSDR_FILE) else {
        return;
    };
    let out = acquire(&path, &["--format", "cf32", "--fs", "4e6", "--json"]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{stderr}");
    let doc = json(&out);
    assert_eq!(doc["noncoherent"], 2);
    assert_eq!(doc["verify_blocks"], 0);
    let notes = doc["notes"].as_array().unwrap();
    assert!(
        notes.iter().any(|n| n
            .as_str()
            .unwrap()
            .contains("1 ms coherent x 2 non-coherent")),
        "{notes:?}"
    );
    let note_lines: Vec<&str> = stderr.lines().filter(|l| l.starts_with("note:")).collect();
    assert_eq!(note_lines.len(), notes.len(), "{stderr}");
    assert!(note_lines.iter().all(|l| !l.contains("  ")), "{stderr}");
    let sats = doc["satellites"].as_array().unwrap();
    assert_eq!(sats.len(), 1, "{stderr}");
    let s = &sats[0];
    assert_eq!(s["prn"], 1);
    assert_eq!(s["dwell"]["name"], "first");
    assert_eq!(s["dwell"]["noncoherent"], 2);
    assert!((s["doppler_hz"].as_f64().unwrap() - 1680.0).abs() <= MAX_DOPPLER_ERR_HZ);
    assert!((s["code_offset_samples"].as_f64().unwrap() - 524.0).abs() <= MAX_CODE_ERR_SAMPLES);
    assert_metrics_against_thresholds(&doc, "first", 2);

    // Nothing to find: exit 1, still one JSON document.
    let out = acquire(
        &path,
        &["--format", "cf32", "--fs", "4e6", "--prn", "2-4", "--json"],
    );
    assert_eq!(out.status.code(), Some(1));
    let doc = json(&out);
    assert!(doc["satellites"].as_array().unwrap().is_empty());
    assert_eq!(doc["not_found"].as_array().unwrap().len(), 3);

    // An explicit dwell that does not fit is bad input, and the message says what fits.
    let out = acquire(
        &path,
        &["--format", "cf32", "--fs", "4e6", "--noncoherent", "5"],
    );
    assert_eq!(out.status.code(), Some(2));
    assert!(out.stdout.is_empty());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("the largest --noncoherent that fits is 2"),
        "{stderr}"
    );
}

#[test]
fn four_ms_simulated_file_is_searched_with_four_blocks() {
    let mut scenario = Scenario::default_static();
    scenario.duration_s = 0.004;
    scenario.output.format = SampleFormat::Cf32;
    let dir = std::env::temp_dir().join(format!("gnssrx-acquire-4ms-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    simulate_to_dir(&scenario, None, &dir, &mut |_, _| {}).expect("simulate 4 ms");
    let (_, truth) = simulate_to_memory(&scenario).expect("simulate truth");
    let file = dir.join("rx.cf32");
    assert_eq!(
        std::fs::metadata(&file).unwrap().len(),
        16_000 * 8,
        "4 ms of cf32 at 4 MHz"
    );

    let out = acquire(&file, &["--json"]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{stderr}");
    let doc = json(&out);
    assert_eq!(doc["noncoherent"], 4, "{stderr}");
    assert_metrics_against_thresholds(&doc, "first", 4);
    let ant = &truth.antennas[0];
    let simulated = ant.prns();
    let sats = doc["satellites"].as_array().unwrap();
    assert_eq!(sats.len(), simulated.len(), "{stderr}");
    for s in sats {
        let prn = Prn(s["prn"].as_u64().unwrap() as u8);
        let row = ant
            .rows_of(prn)
            .next()
            .unwrap_or_else(|| panic!("{prn} found but not simulated: {stderr}"));
        let err_hz = s["doppler_hz"].as_f64().unwrap() - row.doppler_hz;
        assert!(
            err_hz.abs() <= MAX_DOPPLER_ERR_HZ,
            "{prn}: Doppler error {err_hz} Hz"
        );
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn real_file_metrics_are_compared_with_their_dwell_threshold() {
    let Some(path) = shared_testdata(POCKETSDR_FILE) else {
        return;
    };
    let source = ["--format", "ci8", "--fs", "4e6", "--q-negate", "--json"];
    let out = acquire(&path, &source);
    assert_eq!(out.status.code(), Some(0));
    let doc = json(&out);
    assert!(doc["notes"].as_array().unwrap().is_empty());
    assert_eq!(doc["verify_blocks"], 20);
    assert_metrics_against_thresholds(&doc, "verification", 20);
    let found: Vec<u64> = doc["satellites"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["prn"].as_u64().unwrap())
        .collect();
    // The five strongest satellites PocketSDR detects in this file.
    for prn in [16, 26, 29, 31, 32] {
        assert!(found.contains(&prn), "G{prn:02} not found: {found:?}");
    }
    assert!(doc.get("cancelled").is_none());
    let removed = doc["cancelled_interferers"].as_array().unwrap();
    assert!(removed.iter().any(|c| c["signal"] == "G26"), "{removed:?}");

    let mut single = source.to_vec();
    single.extend(["--verify-blocks", "0"]);
    let out = acquire(&path, &single);
    assert_eq!(out.status.code(), Some(0));
    let doc = json(&out);
    assert_eq!(doc["verify_blocks"], 0);
    assert_metrics_against_thresholds(&doc, "first", 10);
}
