//! Scenario files: every shipped scenario builds; bad files fail naming the file, the key or
//! field, and the reason; the same seed gives the same bytes; several antennas and receivers.

use gnssrx::sim::run::{simulate_to_dir, simulate_to_memory, Simulation};
use gnssrx::sim::scenario::Scenario;
use std::path::{Path, PathBuf};

fn scenarios_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("testdata/scenarios")
}

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("gnssrx_sim_test_{}_{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

#[test]
fn shipped_scenarios_build() {
    let names = [
        "static",
        "drive",
        "aggressive",
        "highdyn",
        "cn0_staircase",
        "outage",
        "rtk_baseline",
        "dual_antenna",
        "static12",
        "coldstart",
        "coldstart_moving",
        "channels13",
    ];
    for name in names {
        let path = scenarios_dir().join(format!("{name}.toml"));
        let sc = Scenario::from_file(&path).unwrap_or_else(|e| panic!("{e}"));
        let sim = Simulation::new(&sc).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert!(
            sim.satellites.len() >= 5,
            "{name}: {} satellites",
            sim.satellites.len()
        );
    }
    // The many-satellite speed case.
    let sc = Scenario::from_file(&scenarios_dir().join("static12.toml")).unwrap();
    let n = Simulation::new(&sc).unwrap().satellites.len();
    assert!((11..=12).contains(&n), "static12: {n} satellites");
}

/// A valid scenario with `edit` applied to its text, parsed as file `bad.toml`.
fn parse_edited(edit: impl Fn(&str) -> String) -> Result<Scenario, String> {
    let text = std::fs::read_to_string(scenarios_dir().join("static.toml")).unwrap();
    Scenario::from_toml(&edit(&text), Path::new("bad.toml"), &scenarios_dir())
        .map_err(|e| e.to_string())
}

#[test]
fn bad_scenarios_name_file_key_and_reason() {
    // Unknown key, with its line.
    let e = parse_edited(|t| t.replace("seed = 1 ", "seed = 1\nsede = 2 ")).unwrap_err();
    assert!(
        e.contains("bad.toml") && e.contains("`sede`") && e.contains("line 8,"),
        "{e}"
    );
    assert!(e.contains("unknown field"), "{e}");
    // Unknown key in a nested table.
    let e = parse_edited(|t| t.replace("height_m = 40.0", "height_m = 40.0\nheigth_m = 1.0"))
        .unwrap_err();
    assert!(e.contains("heigth_m"), "{e}");
    // Wrong type.
    let e = parse_edited(|t| t.replace("duration_s = 40.0", "duration_s = \"long\"")).unwrap_err();
    assert!(
        e.contains("bad.toml") && e.contains("line 6,") && e.contains("invalid type"),
        "{e}"
    );
    // Out of range values name the field and what was expected.
    let e =
        parse_edited(|t| t.replace("sample_rate_hz = 4.0e6", "sample_rate_hz = 4.0")).unwrap_err();
    assert!(
        e.contains("output.sample_rate_hz") && e.contains("expected"),
        "{e}"
    );
    let e = parse_edited(|t| t.replace("dbhz = 45.0", "dbhz = 145.0")).unwrap_err();
    assert!(e.contains("cn0.dbhz") && e.contains("expected"), "{e}");
    let e = parse_edited(|t| t.replace("source = \"nominal\"", "source = \"rinex\"")).unwrap_err();
    assert!(e.contains("constellation.rinex"), "{e}");
    let e = parse_edited(|t| t.replace("tow_s = 518760.0", "tow_s = 700000.0")).unwrap_err();
    assert!(e.contains("start.tow_s"), "{e}");
    // A missing RINEX file is reported with its path.
    let text = std::fs::read_to_string(scenarios_dir().join("static.toml"))
        .unwrap()
        .replace(
            "source = \"nominal\"",
            "source = \"rinex\"\nrinex = \"missing.22n\"",
        );
    let sc = Scenario::from_toml(&text, Path::new("bad.toml"), &scenarios_dir()).unwrap();
    let e = Simulation::new(&sc)
        .err()
        .expect("missing file")
        .to_string();
    assert!(
        e.contains("missing.22n") && e.contains("constellation.rinex"),
        "{e}"
    );
}

fn short(name: &str, seconds: f64) -> Scenario {
    let mut sc = Scenario::from_file(&scenarios_dir().join(format!("{name}.toml"))).unwrap();
    sc.duration_s = seconds;
    sc
}

#[test]
fn same_seed_same_bytes() {
    let mut sc = short("static", 0.05);
    sc.satellites.max_count = Some(4);
    let (a, b, c) = (temp_dir("det_a"), temp_dir("det_b"), temp_dir("det_c"));
    simulate_to_dir(&sc, None, &a, &mut |_, _| {}).unwrap();
    simulate_to_dir(&sc, None, &b, &mut |_, _| {}).unwrap();
    let bytes_a = std::fs::read(a.join("rx.ci8")).unwrap();
    assert_eq!(bytes_a.len(), (0.05 * 4e6) as usize * 2);
    assert_eq!(bytes_a, std::fs::read(b.join("rx.ci8")).unwrap());
    assert!(a.join("rx.ci8.sigmf-meta").exists());
    assert!(a.join("scenario.toml").exists());
    // The file holds exactly the in-memory samples.
    let (mem, _) = simulate_to_memory(&sc).unwrap();
    let from_mem: Vec<u8> = mem
        .iter()
        .flat_map(|z| [z.re as i8 as u8, z.im as i8 as u8])
        .collect();
    assert_eq!(bytes_a, from_mem);
    // Another seed gives other noise.
    sc.seed += 1;
    simulate_to_dir(&sc, None, &c, &mut |_, _| {}).unwrap();
    assert_ne!(bytes_a, std::fs::read(c.join("rx.ci8")).unwrap());
    for d in [a, b, c] {
        let _ = std::fs::remove_dir_all(d);
    }
}

#[test]
fn truth_csv_has_units_in_header() {
    let mut sc = short("static", 0.2);
    sc.satellites.max_count = Some(3);
    let d = temp_dir("csv");
    let summary = simulate_to_dir(&sc, None, &d, &mut |_, _| {}).unwrap();
    assert_eq!(summary.satellites.len(), 3);
    let sats = std::fs::read_to_string(d.join("rx_sats.csv")).unwrap();
    let header = sats.lines().next().unwrap();
    for col in [
        "t_rx_s",
        "pseudorange_m",
        "carrier_phase_cycles",
        "doppler_hz",
        "cn0_dbhz",
    ] {
        assert!(header.split(',').any(|c| c == col), "{col} in {header}");
    }
    // 0.2 s at 10 Hz: rows at 0, 0.1, 0.2 for 3 satellites.
    assert_eq!(sats.lines().count(), 1 + 3 * 3);
    let rx = std::fs::read_to_string(d.join("rx_truth.csv")).unwrap();
    assert!(rx.lines().next().unwrap().starts_with("t_s,week,tow_s,x_m"));
    assert_eq!(rx.lines().count(), 1 + 21);
    let _ = std::fs::remove_dir_all(d);
}

#[test]
fn dual_antenna_ranges_differ_by_the_lever_arm() {
    let sc = short("dual_antenna", 0.05);
    let sim = Simulation::new(&sc).unwrap();
    let mut front = Vec::new();
    let mut rear = Vec::new();
    let tf = sim.run_antenna(0, 0, &mut front, &mut |_| {}).unwrap();
    let tr = sim.run_antenna(0, 1, &mut rear, &mut |_| {}).unwrap();
    assert_ne!(front, rear, "independent noise per antenna");
    let mut max_diff = 0.0f64;
    for (f, r) in tf.satellites.iter().zip(&tr.satellites) {
        assert_eq!(f.prn, r.prn);
        // Same receiver clock.
        assert_eq!(f.rx_clock_s, r.rx_clock_s);
        let d = f.range_m - r.range_m;
        // The antennas are 1 m apart: the range difference is the projection of the baseline.
        assert!(d.abs() <= 1.0 + 1e-6, "{}: {d}", f.prn);
        max_diff = max_diff.max(d.abs());
    }
    assert!(
        max_diff > 0.3,
        "some satellite sees the baseline: {max_diff}"
    );
}

#[test]
fn base_and_rover_have_independent_clocks_and_common_satellites() {
    let sc = short("rtk_baseline", 0.05);
    let d = temp_dir("rtk");
    let summary = simulate_to_dir(&sc, None, &d, &mut |_, _| {}).unwrap();
    assert!(summary.files.iter().any(|f| f.ends_with("base.ci8")));
    assert!(summary.files.iter().any(|f| f.ends_with("rover.ci8")));
    let read = |f: &str| std::fs::read_to_string(d.join(f)).unwrap();
    let (base, rover) = (read("base_sats.csv"), read("rover_sats.csv"));
    assert_eq!(base.lines().count(), rover.lines().count());
    let clock = |line: &str| line.split(',').nth(15).unwrap().parse::<f64>().unwrap();
    let (b1, r1) = (base.lines().nth(1).unwrap(), rover.lines().nth(1).unwrap());
    assert_eq!(b1.split(',').nth(2), r1.split(',').nth(2), "same PRN order");
    assert!(
        (clock(b1) - clock(r1)).abs() > 1e-4,
        "{} {}",
        clock(b1),
        clock(r1)
    );
    let _ = std::fs::remove_dir_all(d);
}

#[test]
fn imu_samples_beside_the_if_file() {
    let sc = short("aggressive", 0.1);
    let d = temp_dir("imu");
    let summary = simulate_to_dir(&sc, None, &d, &mut |_, _| {}).unwrap();
    assert!(summary.files.iter().any(|f| f.ends_with("jet_imu.csv")));
    // 200 Hz over 0.1 s: 20 samples plus the header.
    let imu = std::fs::read_to_string(d.join("jet_imu_ideal.csv")).unwrap();
    assert_eq!(imu.lines().count(), 1 + 20);
    let _ = std::fs::remove_dir_all(d);
}
