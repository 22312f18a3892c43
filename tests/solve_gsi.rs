//! End to end on real data: `gnssrx solve` on the GEONET rover 0759 (Trimble 5700, RINEX 2.10,
//! 2005-04-02 00:00-00:59:30, 30 s) with the broadcast ephemerides of the same file set,
//! compared with the station's reference position (shared/testdata/README.md; RTKLIB 2.4.3 SPP
//! reaches 1.24 m horizontal and 2.20 m vertical RMS with the same settings).

use gnssrx::testkit::shared_testdata;
use std::process::Command;

/// Issue 6 budgets for this data set.
const MAX_SPP_HORIZONTAL_RMS_M: f64 = 1.5;
const MAX_SPP_VERTICAL_RMS_M: f64 = 3.0;
/// At least this share of the 120 epochs must give a fix (the last few have GDOP > 30 with
/// the 15 deg mask).
const MIN_FIX_FRACTION: f64 = 0.9;
const REFERENCE_ECEF_M: [f64; 3] = [-3976219.1871, 3382371.6040, 3652511.1410];

fn solve(iono: &str, extra: &[&str], out: &std::path::Path) -> (i32, serde_json::Value) {
    let obs = shared_testdata("rinex/gsi/07590920.05o").unwrap();
    let nav = shared_testdata("rinex/gsi/07590920.05n").unwrap();
    let r = REFERENCE_ECEF_M;
    let output = Command::new(env!("CARGO_BIN_EXE_gnssrx"))
        .arg("solve")
        .arg(&obs)
        .arg(&nav)
        .args([
            "--mask",
            "15",
            "--iono",
            iono,
            "--tropo",
            "saastamoinen",
            "--json",
        ])
        .arg(format!("--ref-pos={},{},{}", r[0], r[1], r[2]))
        .args(extra)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap();
    let doc: serde_json::Value = serde_json::from_slice(&output.stdout).unwrap_or_else(|e| {
        panic!(
            "stdout is not one JSON document ({e}); stderr: {}",
            String::from_utf8_lossy(&output.stderr)
        )
    });
    (output.status.code().unwrap_or(-1), doc)
}

fn out_dir(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("gnssrx_solve_gsi_{name}_{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn gsi_rover_spp_within_budget() {
    if shared_testdata("rinex/gsi/07590920.05o").is_none() {
        return;
    }
    let dir = out_dir("raw");
    let (code, doc) = solve("on", &[], &dir);
    assert_eq!(code, 0);
    let stats = &doc["stats"];
    let h = stats["horizontal_rms_m"].as_f64().unwrap();
    let v = stats["vertical_rms_m"].as_f64().unwrap();
    eprintln!("GSI 0759 SPP: horizontal RMS {h:.3} m, vertical RMS {v:.3} m");
    assert!(h <= MAX_SPP_HORIZONTAL_RMS_M, "horizontal RMS {h} m");
    assert!(v <= MAX_SPP_VERTICAL_RMS_M, "vertical RMS {v} m");
    assert_eq!(stats["reference"], "ref-pos");
    for key in [
        "rms_3d_m",
        "cep_m",
        "drms_m",
        "twice_drms_m",
        "h95_m",
        "v95_m",
    ] {
        assert!(stats[key].as_f64().unwrap() > 0.0, "{key}");
    }
    assert!(stats.get("velocity_rms_m_s").is_some());
    let epochs = doc["epochs"].as_u64().unwrap();
    let fixes = doc["fixes"].as_u64().unwrap();
    assert_eq!(epochs, 120);
    assert!(
        fixes as f64 >= MIN_FIX_FRACTION * epochs as f64,
        "{fixes} fixes"
    );
    let ecef = doc["position"]["ecef_m"].as_array().unwrap();
    let lla = doc["position"]["lla_deg"].as_array().unwrap();
    assert_eq!(ecef.len(), 3);
    assert!((lla[0].as_f64().unwrap() - 35.16).abs() < 0.01);
    assert!(doc["elapsed_s"].as_f64().unwrap() >= 0.0);
    // The files on disk: summary.json equals the stdout document; pvt.csv has one row a fix.
    let on_disk: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(on_disk["stats"], doc["stats"]);
    let csv = std::fs::read_to_string(dir.join("pvt.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(header[0], "gps_week");
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len() as u64, fixes);
    assert!(rows
        .iter()
        .all(|r| r.len() == header.len() && r[header.len() - 1] == "raw"));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn gsi_smoothed_and_switches() {
    if shared_testdata("rinex/gsi/07590920.05o").is_none() {
        return;
    }
    let dir = out_dir("smooth");
    let (code, doc) = solve("on", &["--smoothing", "100"], &dir);
    assert_eq!(code, 0);
    let s = doc["stats"]["horizontal_rms_m"].as_f64().unwrap();
    let r = doc["stats_raw"]["horizontal_rms_m"].as_f64().unwrap();
    eprintln!("GSI 0759 horizontal RMS: smoothed {s:.3} m, raw {r:.3} m");
    assert!(s <= MAX_SPP_HORIZONTAL_RMS_M && r <= MAX_SPP_HORIZONTAL_RMS_M);
    let csv = std::fs::read_to_string(dir.join("pvt.csv")).unwrap();
    assert!(csv.lines().any(|l| l.ends_with(",smoothed")));
    assert!(csv.lines().any(|l| l.ends_with(",raw")));
    // Without the ionosphere correction the same data is worse (vertically, the broadcast
    // model removes several metres of delay). Without it the error model's 5 m ionosphere
    // term puts every HPL above the default 50 m alert limit, so the limit is raised to
    // compare the fixes.
    let (_, off) = solve("off", &["--alert-limit-m", "10000"], &dir);
    let v_on = doc["stats_raw"]["vertical_rms_m"].as_f64().unwrap();
    let v_off = off["stats"]["vertical_rms_m"].as_f64().unwrap();
    eprintln!("GSI 0759 vertical RMS: iono on {v_on:.3} m, off {v_off:.3} m");
    assert!(v_off > v_on);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn bad_input_exit_codes() {
    let Some(obs) = shared_testdata("rinex/gsi/07590920.05o") else {
        return;
    };
    // The observation file given as navigation file: a typed error naming the file, exit 2.
    let out = Command::new(env!("CARGO_BIN_EXE_gnssrx"))
        .arg("solve")
        .arg(&obs)
        .arg(&obs)
        .args(["--out"])
        .arg(out_dir("bad"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("07590920.05o"), "{err}");
    let out = Command::new(env!("CARGO_BIN_EXE_gnssrx"))
        .args(["solve", "a.obs", "b.nav", "--ref-pos", "1,2"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
}

#[test]
fn gsi_base_spp_within_the_same_budget() {
    // The base station 3040 (same receiver type and span) against its fixed RTKLIB position.
    let (Some(obs), Some(nav)) = (
        shared_testdata("rinex/gsi/30400920.05o"),
        shared_testdata("rinex/gsi/30400920.05n"),
    ) else {
        return;
    };
    let dir = out_dir("base");
    let output = Command::new(env!("CARGO_BIN_EXE_gnssrx"))
        .arg("solve")
        .arg(&obs)
        .arg(&nav)
        .args([
            "--mask",
            "15",
            "--json",
            "--ref-pos=-3978241.958,3382840.234,3649900.853",
        ])
        .arg("--out")
        .arg(&dir)
        .output()
        .unwrap();
    assert!(output.status.success());
    let doc: serde_json::Value = serde_json::from_slice(&output.stdout).unwrap();
    let h = doc["stats"]["horizontal_rms_m"].as_f64().unwrap();
    let v = doc["stats"]["vertical_rms_m"].as_f64().unwrap();
    eprintln!("GSI 3040 SPP: horizontal RMS {h:.3} m, vertical RMS {v:.3} m");
    assert!(
        h <= MAX_SPP_HORIZONTAL_RMS_M && v <= MAX_SPP_VERTICAL_RMS_M,
        "{h} {v}"
    );
    std::fs::remove_dir_all(&dir).ok();
}
