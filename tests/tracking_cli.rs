//! `gnssrx track` end to end on the PocketSDR 4 MHz IQ recording (0.5 s): acquisition finds
//! the requested PRNs, the channels code-lock with C/N0 near PocketSDR's values, and the CSV
//! and navigation files are written.

use gnssrx::cli::source_args::SourceArgs;
use gnssrx::cli::track::{run, TrackArgs};
use gnssrx::cli::Outcome;
use gnssrx::io::SampleFormat;

/// PocketSDR's C/N0 for PRN 26 and 31 (testdata README), dB-Hz.
const POCKETSDR_CN0: [(u8, f64); 2] = [(26, 47.4), (31, 46.7)];
/// Allowed difference of the last noise-reference C/N0 from PocketSDR's, dB.
const MAX_CN0_DIFF_DB: f64 = 3.0;

#[test]
fn track_cli_writes_channels() {
    let Some(path) =
        gnssrx::testkit::shared_testdata("if/pocketsdr_L1_20211202_084700_4MHz_IQ.bin")
    else {
        return;
    };
    let out = std::env::temp_dir().join(format!("gnssrx_track_cli_{}", std::process::id()));
    let args = TrackArgs {
        file: path,
        source: SourceArgs {
            format: Some(SampleFormat::Ci8),
            fs_hz: Some(4e6),
            if_hz: 0.0,
            q_negate: true,
            skip_s: 0.0,
            duration_s: None,
            two_bit_coding: None,
            two_bit_order: None,
        },
        prn: Some(POCKETSDR_CN0.iter().map(|p| p.0).collect()),
        out: out.clone(),
        plot: false,
        json: false,
        obs_interval_ms: 100,
        ref_week: 2200,
        tracking: Default::default(),
    };
    assert_eq!(run(args).unwrap(), Outcome::Done);
    for (prn, cn0_ref) in POCKETSDR_CN0 {
        let csv = std::fs::read_to_string(out.join(format!("track_G{prn:02}.csv"))).unwrap();
        let rows: Vec<&str> = csv.lines().skip(1).collect();
        // 0.5 s of 1 ms integrations (fewer once bit-synced).
        assert!(rows.len() > 100, "PRN {prn}: {} rows", rows.len());
        let last: Vec<&str> = rows.last().unwrap().split(',').collect();
        assert_eq!(last[20], "1", "PRN {prn}: code lock column");
        let cn0: f64 = last[16].parse().unwrap();
        assert!(
            (cn0 - cn0_ref).abs() < MAX_CN0_DIFF_DB,
            "PRN {prn}: C/N0 {cn0}"
        );
    }
    assert!(out.join("nav.json").exists());
    let _ = std::fs::remove_dir_all(&out);
}
