//! `process --imu --mode loose|tight` on the simulator's drive scenario with a tactical-grade
//! IMU (issue 13): a 10 s outage of every satellite bridged to within 2 m, and tight coupling
//! through 30 s with only three satellites to within 10 m where loose and scalar have no fix.
//! The filter's own 1-sigma at the end of each window is reported beside the error (what the
//! calibrated biases and attitude predict).

mod cli_run;

use cli_run::gnssrx_json;
use gnssrx::frames::{enu_rotation, Ecef, Position};
use gnssrx::inertial::imu::ImuGrade;
use gnssrx::sim::run::simulate_to_dir;
use gnssrx::sim::scenario::{Outage, Scenario};
use gnssrx::time::GpsTime;
use serde_json::Value;
use std::path::{Path, PathBuf};

/// Start of the drive scenario (GPS time of week), s.
const START_TOW_S: f64 = 518_760.0;
/// Horizontal error at the end of a 10 s total outage, tactical IMU, m (issue 13).
const MAX_OUTAGE_ERROR_M: f64 = 2.0;
/// Horizontal error after 30 s with three satellites, tight, tactical IMU, m (issue 13).
const MAX_THREE_SAT_ERROR_M: f64 = 10.0;

fn tmp(name: &str) -> PathBuf {
    let d = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// drive.toml with a tactical IMU, `duration_s` long, with `outage`.
fn drive_tactical(duration_s: f64, outage: Vec<Outage>, dir: &Path) {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("testdata/scenarios/drive.toml");
    let mut sc = Scenario::from_file(&p).unwrap();
    sc.duration_s = duration_s;
    sc.cn0.outage = outage;
    let imu = sc.receiver[0].imu.as_mut().expect("drive.toml has an IMU");
    imu.grade = Some(ImuGrade::Tactical);
    imu.errors = None;
    sc.validate().unwrap();
    simulate_to_dir(&sc, None, dir, &mut |_, _| {}).unwrap();
}

fn process(sim: &Path, mode: &str, out: &Path) -> Value {
    let p = |f: &str| sim.join(f).display().to_string();
    let mut args: Vec<String> = [
        "process",
        &p("car.ci8"),
        "--truth",
        &p("car_truth.csv"),
        "--nav",
        &p("nav.rnx"),
        "--mode",
        mode,
        "--oscillator",
        "ocxo",
        "--out",
        &out.display().to_string(),
        "--quiet",
        "--json",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    if mode != "scalar" {
        args.extend(["--imu".into(), p("car_imu.csv")]);
        args.extend(["--imu-grade".into(), "tactical".into()]);
    }
    gnssrx_json(args)
}

/// Horizontal error against truth and the filter's horizontal 1-sigma of the `nav.csv` row at
/// GPS time of week `tow_s`, m.
fn nav_error_at(out: &Path, sim: &Path, tow_s: f64) -> (f64, f64) {
    let nav = std::fs::read_to_string(out.join("nav.csv")).unwrap();
    let mut lines = nav.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let row: Vec<f64> = lines
        .map(|l| {
            l.split(',')
                .map(|x| x.parse::<f64>().unwrap())
                .collect::<Vec<f64>>()
        })
        .find(|r| (r[col("gps_tow_s")] - tow_s).abs() < 5e-3)
        .unwrap_or_else(|| panic!("no nav.csv row at tow {tow_s}"));
    let truth = gnssrx::sim::truth::read_receiver_csv(&sim.join("car_truth.csv")).unwrap();
    let t = GpsTime::new(row[col("gps_week")] as i32, row[col("gps_tow_s")]);
    let (p, _) = gnssrx::sim::truth::truth_at(&truth, t).unwrap();
    let est: Position<Ecef> = Position::new(row[col("x_m")], row[col("y_m")], row[col("z_m")]);
    let enu = enu_rotation(&p.to_lla()) * (est.xyz_m - p.xyz_m);
    let sigma = row[col("sd_n_m")].hypot(row[col("sd_e_m")]);
    (enu[0].hypot(enu[1]), sigma)
}

/// Raw fixes whose time lies strictly inside `(from_tow, to_tow)`.
fn raw_fixes_between(out: &Path, from_tow: f64, to_tow: f64) -> usize {
    let pvt = std::fs::read_to_string(out.join("pvt.csv")).unwrap();
    let mut lines = pvt.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let tow = header.iter().position(|h| *h == "tow_s").unwrap();
    let sol = header.iter().position(|h| *h == "solution").unwrap();
    lines
        .map(|l| l.split(',').collect::<Vec<&str>>())
        .filter(|r| r[sol] == "raw")
        .filter(|r| {
            let t: f64 = r[tow].parse().unwrap();
            t > from_tow && t < to_tow
        })
        .count()
}

/// Every satellite blocked for 10 s (14-24 s) after about 7 s of coupled updates: loose and
/// tight bridge it to within 2 m horizontally.
#[test]
fn tactical_bridges_a_10_s_outage_within_2_m() {
    let sim = tmp("ins_tactical_outage");
    drive_tactical(
        26.0,
        vec![Outage {
            start_s: 14.0,
            duration_s: 10.0,
            prns: Vec::new(),
        }],
        &sim,
    );
    for mode in ["loose", "tight"] {
        let out = sim.join(format!("rx_{mode}"));
        let s = process(&sim, mode, &out);
        assert!(
            s["ins"]["epochs_updated"].as_u64().unwrap() > 50,
            "{}",
            s["ins"]
        );
        let (h, sigma) = nav_error_at(&out, &sim, START_TOW_S + 24.0);
        eprintln!("{mode}: horizontal error at the end of the outage {h:.2} m (filter 1-sigma {sigma:.2} m)");
        assert!(h <= MAX_OUTAGE_ERROR_M, "{mode}: {h} m");
        assert!(
            sigma.is_finite() && sigma > 0.0 && h <= 4.0 * sigma.max(0.1),
            "{mode}: {h} m vs 1-sigma {sigma} m"
        );
    }
}

/// Only three satellites from 9 s to 39 s: tight keeps the horizontal error within 10 m; the
/// scalar receiver (and so loose coupling) has no fix inside the window.
#[test]
fn tight_with_three_satellites_for_30_s() {
    let base = tmp("ins_tactical3_base");
    drive_tactical(9.0, Vec::new(), &base);
    let scalar = process(&base, "scalar", &base.join("rx"));
    let mut tracked: Vec<(f64, u64)> = scalar["satellites"]["tracked"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|t| Some((t["cn0_dbhz_mean"].as_f64()?, t["prn"].as_u64()?)))
        .collect();
    tracked.sort_by(|a, b| b.0.total_cmp(&a.0));
    let keep: Vec<u64> = tracked.iter().take(3).map(|t| t.1).collect();
    assert_eq!(keep.len(), 3, "{}", scalar["satellites"]["tracked"]);
    let blocked: Vec<u8> = (1..=32u8)
        .filter(|p| !keep.contains(&u64::from(*p)))
        .collect();
    let sim = tmp("ins_tactical3");
    drive_tactical(
        40.0,
        vec![Outage {
            start_s: 9.0,
            duration_s: 30.0,
            prns: blocked,
        }],
        &sim,
    );
    let scalar = process(&sim, "scalar", &sim.join("rx_scalar"));
    let inside = raw_fixes_between(
        &sim.join("rx_scalar"),
        START_TOW_S + 9.5,
        START_TOW_S + 39.0,
    );
    assert_eq!(
        inside, 0,
        "scalar fixes with three satellites: {}",
        scalar["fixes"]
    );
    let s = process(&sim, "tight", &sim.join("rx_tight"));
    assert!(
        s["ins"]["epochs_updated"].as_u64().unwrap() > 250,
        "{}",
        s["ins"]
    );
    let (h, sigma) = nav_error_at(&sim.join("rx_tight"), &sim, START_TOW_S + 39.0);
    let loose = process(&sim, "loose", &sim.join("rx_loose"));
    let (hl, sl) = nav_error_at(&sim.join("rx_loose"), &sim, START_TOW_S + 39.0);
    eprintln!(
        "three satellites {keep:?} for 30 s: tight {h:.2} m (1-sigma {sigma:.2} m), loose (no fix) {hl:.2} m (1-sigma {sl:.2} m, {} updates)",
        loose["ins"]["epochs_updated"]
    );
    assert!(h <= MAX_THREE_SAT_ERROR_M, "tight: {h} m");
    assert!(
        sigma < sl,
        "tight 1-sigma {sigma} m should be below loose's {sl} m"
    );
}
