//! Issue 21, item 1: the simulator's `nav.rnx` makes any simulated file processable assisted.
//!
//! - `static.toml` (nominal constellation, no RINEX behind it): `process --nav` on the written
//!   nav.rnx gives the first fix within 8 s.
//! - `static12.toml` (built on the real brdc0010.22n): `process --nav` on the simulator's
//!   nav.rnx gives the same first fix as on the source RINEX file.

mod cli_run;

use cli_run::gnssrx_json;
use gnssrx::sim::run::simulate_to_dir;
use gnssrx::sim::scenario::Scenario;
use gnssrx::testkit::shared_testdata;
use serde_json::Value;
use std::path::{Path, PathBuf};

/// Issue 21: the assisted first fix within 8 s.
const MAX_ASSISTED_TTFF_S: f64 = 8.0;
/// Same first fix from the two navigation files: the simulator broadcasts the source records
/// rounded to the LNAV LSBs (satellite positions move by millimetres to a centimetre, see
/// `navdata_lnav_roundtrip`), so the first fixes come at the same epoch and agree within 1 cm
/// (measured 1.3 mm).
const MAX_FIRST_FIX_DIFFERENCE_M: f64 = 0.01;

fn simulate(name: &str, dir: &Path, duration_s: f64) {
    let file = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("testdata/scenarios")
        .join(name);
    let mut sc = Scenario::from_file(&file).unwrap();
    sc.duration_s = duration_s;
    sc.output.sample_rate_hz = 2.0e6;
    sc.truth.receiver_rate_hz = 10.0;
    sc.validate().unwrap();
    simulate_to_dir(&sc, None, dir, &mut |_, _| {}).unwrap();
}

fn process_assisted(dir: &Path, nav: &Path, out: &str) -> Value {
    let p = |p: PathBuf| p.display().to_string();
    gnssrx_json([
        "process".to_string(),
        p(dir.join("rx.ci8")),
        "--nav".into(),
        nav.display().to_string(),
        "--json".into(),
        "--quiet".into(),
        "--out".into(),
        p(dir.join(out)),
    ])
}

/// The first raw fix of a `process` output folder: (tow s, ECEF m).
fn first_fix(dir: &Path) -> (f64, [f64; 3]) {
    let csv = std::fs::read_to_string(dir.join("pvt.csv")).unwrap();
    let l = csv
        .lines()
        .skip(1)
        .find(|l| l.ends_with(",raw"))
        .expect("a raw fix");
    let f: Vec<f64> = l.split(',').take(5).map(|x| x.parse().unwrap()).collect();
    (f[1], [f[2], f[3], f[4]])
}

#[test]
fn nominal_constellation_file_processes_assisted_from_its_nav_rnx() {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("sim_nav_static");
    let _ = std::fs::remove_dir_all(&dir);
    simulate("static.toml", &dir, 10.0);
    let v = process_assisted(&dir, &dir.join("nav.rnx"), "rx");
    let ttff = v["ttff_s"].as_f64().expect("an assisted fix");
    eprintln!("static.toml assisted by its nav.rnx: TTFF {ttff:.2} s");
    assert!(ttff <= MAX_ASSISTED_TTFF_S, "TTFF {ttff} s");
    assert_eq!(v["week_source"], "assisted");
}

#[test]
fn simulator_nav_rnx_gives_the_same_first_fix_as_the_source_rinex() {
    let Some(brdc) = shared_testdata("rinex/brdc0010.22n") else {
        return;
    };
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("sim_nav_static12");
    let _ = std::fs::remove_dir_all(&dir);
    simulate("static12.toml", &dir, 10.0);
    let a = process_assisted(&dir, &brdc, "rx_brdc");
    let b = process_assisted(&dir, &dir.join("nav.rnx"), "rx_sim");
    let (ta, tb) = (a["ttff_s"].as_f64().unwrap(), b["ttff_s"].as_f64().unwrap());
    let ((ea, pa), (eb, pb)) = (
        first_fix(&dir.join("rx_brdc")),
        first_fix(&dir.join("rx_sim")),
    );
    let d = (0..3).map(|i| (pa[i] - pb[i]).powi(2)).sum::<f64>().sqrt();
    eprintln!("TTFF {ta:.2} s (brdc) vs {tb:.2} s (nav.rnx); first fixes {d:.4} m apart");
    assert_eq!(ta, tb);
    assert!((ea - eb).abs() < 1e-6, "first fix epochs {ea} vs {eb}");
    assert!(d <= MAX_FIRST_FIX_DIFFERENCE_M, "{d} m");
}
