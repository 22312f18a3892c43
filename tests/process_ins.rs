//! `process --imu --mode loose|tight` on the simulator's drive scenario (automotive IMU):
//! the coupled position against scalar on the same file, the attitude after alignment, the
//! NEES reported, and tight with only three satellites for part of the run.

mod cli_run;

use cli_run::gnssrx_json;
use gnssrx::sim::run::simulate_to_dir;
use gnssrx::sim::scenario::{Outage, Scenario};
use serde_json::Value;
use std::path::{Path, PathBuf};

/// Attitude RMS after alignment, automotive IMU, deg.
const MAX_ATTITUDE_RMS_DEG: f64 = 0.5;
/// Fraction of the epochs whose NEES (position, velocity, attitude) lies inside the 95 %
/// chi-square(9) bounds (issue 13: at least 90 %).
const MIN_NEES_IN_BOUNDS: f64 = 0.9;
/// Run length, s (the first fix with `--nav` comes within ~8 s).
const DURATION_S: f64 = 26.0;

fn tmp(name: &str) -> PathBuf {
    let d = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn drive(outage: Vec<Outage>, dir: &Path) {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("testdata/scenarios/drive.toml");
    let mut sc = Scenario::from_file(&p).unwrap();
    sc.duration_s = DURATION_S;
    sc.cn0.outage = outage;
    sc.validate().unwrap();
    simulate_to_dir(&sc, None, dir, &mut |_, _| {}).unwrap();
}

fn process(sim: &Path, mode: &str, out: &Path) -> Value {
    let p = |f: &str| sim.join(f).display().to_string();
    let mut args = vec![
        "process".to_string(),
        p("car.ci8"),
        "--truth".into(),
        p("car_truth.csv"),
        "--nav".into(),
        p("nav.rnx"),
        "--mode".into(),
        mode.into(),
        "--out".into(),
        out.display().to_string(),
        "--quiet".into(),
        "--json".into(),
    ];
    if mode != "scalar" {
        args.extend(["--imu".into(), p("car_imu.csv")]);
    }
    gnssrx_json(args)
}

fn f(v: &Value, path: &[&str]) -> f64 {
    let mut x = v;
    for k in path {
        x = &x[*k];
    }
    x.as_f64()
        .unwrap_or_else(|| panic!("{path:?} missing in {v}"))
}

/// Loose and tight: position RMS no worse than scalar's raw fixes on the same file;
/// roll/pitch/yaw RMS <= 0.5 deg; NEES inside its 95 % bounds at >= 90 % of the epochs and
/// no measurement rejected by the NIS gate.
#[test]
fn loose_and_tight_beat_scalar_on_drive() {
    let sim = tmp("ins_drive");
    drive(Vec::new(), &sim);
    let scalar = process(&sim, "scalar", &sim.join("rx_scalar"));
    let scalar_h = f(&scalar, &["stats_raw", "horizontal_rms_m"]);
    for mode in ["loose", "tight"] {
        let s = process(&sim, mode, &sim.join(format!("rx_{mode}")));
        let st = &s["ins"]["stats"];
        let h = f(st, &["horizontal_rms_m"]);
        let att: Vec<f64> = (0..3)
            .map(|i| st["attitude_rms_deg"][i].as_f64().unwrap())
            .collect();
        let nees = f(st, &["nees_mean"]);
        eprintln!("{mode}: horizontal RMS {h:.3} m (scalar raw {scalar_h:.3} m), attitude RMS {att:?} deg, NEES mean {nees:.1}, in bounds {}", st["nees_in_bounds_fraction"]);
        assert!(h <= scalar_h, "{mode}: {h} m vs scalar {scalar_h} m");
        assert!(
            att.iter().all(|&a| a <= MAX_ATTITUDE_RMS_DEG),
            "{mode}: {att:?}"
        );
        assert!(f(&s["ins"], &["epochs_updated"]) > 100.0);
        let in_bounds = f(st, &["nees_in_bounds_fraction"]);
        assert!(
            in_bounds >= MIN_NEES_IN_BOUNDS,
            "{mode}: NEES in its 95 % bounds at {in_bounds} of the epochs (mean {nees})"
        );
        assert_eq!(
            s["ins"]["gate"]["rejected"].as_u64(),
            Some(0),
            "{mode}: a consistent filter rejects nothing here: {}",
            s["ins"]["gate"]
        );
        assert!(sim.join(format!("rx_{mode}/nav.csv")).exists());
    }
}

/// Tight with only three satellites from 14 s to 24 s: the filter keeps updating and the
/// horizontal error at the end of the window is reported (automotive grade: no 10 m bound).
#[test]
fn tight_with_three_satellites() {
    let base = tmp("ins_drive3_base");
    drive(Vec::new(), &base);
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
        .filter(|p| !keep.contains(&(*p as u64)))
        .collect();
    let sim = tmp("ins_drive3");
    drive(
        vec![Outage {
            start_s: 14.0,
            duration_s: 10.0,
            prns: blocked,
        }],
        &sim,
    );
    let s = process(&sim, "tight", &sim.join("rx"));
    assert!(f(&s["ins"], &["epochs_updated"]) > 50.0, "{}", s["ins"]);
    let nav = std::fs::read_to_string(sim.join("rx/nav.csv")).unwrap();
    let truth = gnssrx::sim::truth::read_receiver_csv(&sim.join("car_truth.csv")).unwrap();
    let end_tow = 518_760.0 + 24.0;
    let row = nav
        .lines()
        .skip(1)
        .map(|l| {
            l.split(',')
                .map(|x| x.parse::<f64>().unwrap())
                .collect::<Vec<f64>>()
        })
        .find(|r| r[1] >= end_tow - 1e-6)
        .expect("a nav.csv row at the end of the window");
    let t = gnssrx::time::GpsTime::new(row[0] as i32, row[1]);
    let (p, _) = gnssrx::sim::truth::truth_at(&truth, t).unwrap();
    let est: gnssrx::frames::Position<gnssrx::frames::Ecef> =
        gnssrx::frames::Position::new(row[2], row[3], row[4]);
    let d = est.xyz_m - p.xyz_m;
    let lla = p.to_lla();
    let enu = gnssrx::frames::enu_rotation(&lla) * d;
    let horizontal = enu[0].hypot(enu[1]);
    eprintln!(
        "tight, 3 satellites {keep:?} for 10 s: horizontal error at the end {horizontal:.2} m"
    );
    assert!(horizontal.is_finite() && horizontal < 100.0, "{horizontal}");
}
