//! IMU file input (`inertial::imu_file`): the simulator's file read back exactly, the shared
//! gnss-ins-sim file read with a stated clock, axes mapping, and each bad-input case named by
//! file, line and field; the mounting strings.

use gnssrx::inertial::imu_file::{
    gps_record, read_file, Axes, ImuClock, ImuMounting, ImuReadOptions, ImuStamp, Interval,
    TimeOrigin,
};
use gnssrx::sim::scenario::Scenario;
use gnssrx::testkit::shared_testdata;
use gnssrx::time::GpsTime;
use gnssrx::units::SampleIndex;
use std::path::{Path, PathBuf};

fn dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("gnssrx_imu_file_{name}"));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// `drive.toml` cut to 1 s at 2 MHz: the simulator writes `car_imu.csv` with GPS stamps.
#[test]
fn simulator_imu_file_declares_gps_time_and_reads_back_exactly() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let src = root.join("testdata/scenarios/drive.toml");
    let text = std::fs::read_to_string(&src).unwrap();
    let text = text
        .replacen("duration_s = 40.0", "duration_s = 1.0", 1)
        .replacen("sample_rate_hz = 4.0e6", "sample_rate_hz = 2.0e6", 1);
    let sc = Scenario::from_toml(&text, &src, src.parent().unwrap()).unwrap();
    let out = dir("sim");
    gnssrx::sim::run::simulate_to_dir(&sc, None, &out, &mut |_, _| {}).unwrap();
    let rx = &sc.receiver[0];
    let cfg = rx.imu.as_ref().expect("drive.toml has an IMU");
    let files: Vec<_> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .filter(|n| n.ends_with("_imu.csv"))
        .collect();
    assert_eq!(files.len(), 1, "{files:?}");
    let path = out.join(&files[0]);
    let head = std::fs::read_to_string(&path).unwrap();
    assert!(
        head.contains("gps_week,gps_tow_s,dt_s,dv_x_m_s"),
        "{head:.300}"
    );
    let file = read_file(&path, &ImuReadOptions::default()).unwrap();
    assert_eq!(file.clock, ImuClock::Gps);
    // The same samples, regenerated: the simulator's seed derivation is internal, so compare
    // the ideal file, which has no seed.
    let ideal_path = path.with_file_name(files[0].replace("_imu.csv", "_imu_ideal.csv"));
    let ideal = read_file(&ideal_path, &ImuReadOptions::default()).unwrap();
    let sim = gnssrx::sim::run::Simulation::new(&sc).unwrap();
    let traj = rx.trajectory.build().unwrap();
    let want = gnssrx::sim::imu::synthesize_ideal(traj.as_ref(), sc.duration_s, cfg.rate_hz);
    assert_eq!(ideal.records.len(), want.len());
    assert_eq!(file.records.len(), want.len());
    for (r, s) in ideal.records.iter().zip(&want) {
        assert_eq!(
            *r,
            gps_record(sim.start, s),
            "stamps, intervals and increments bit-exact"
        );
    }
    let back = ideal.samples_since(ImuStamp::Gps(sim.start)).unwrap();
    for (b, s) in back.iter().zip(&want) {
        assert!((b.t_s - s.t_s).abs() < 1e-9, "{} vs {}", b.t_s, s.t_s);
        assert_eq!(b.delta_angle_rad, s.delta_angle_rad);
    }
    // Rows of the measured file differ from the ideal ones (errors applied) on the same stamps.
    assert!(file
        .records
        .iter()
        .zip(&ideal.records)
        .all(|(a, b)| a.end == b.end && a.dt_s == b.dt_s));
}

/// The shared gnss-ins-sim file: rates, FRD, row k the mean over [t_k, t_k + 0.01 s).
#[test]
fn shared_gnss_ins_sim_file_with_a_stated_clock() {
    let Some(path) = shared_testdata("ins/car/imu_ideal.csv") else {
        return;
    };
    // Without a clock for time_s the file is refused.
    let e = read_file(&path, &ImuReadOptions::default())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("imu_ideal.csv") && e.contains("line 1") && e.contains("time_s"),
        "{e}"
    );
    let t0 = GpsTime::new(2190, 518_400.0);
    let opts = ImuReadOptions {
        time_s_origin: Some(TimeOrigin::Gps(t0)),
        interval: Some(Interval::Starting),
        ..ImuReadOptions::default()
    };
    let file = read_file(&path, &opts).unwrap();
    assert_eq!(file.records.len(), 12_001);
    assert!(file.rates && file.axes == Axes::Frd);
    let r0 = &file.records[0];
    // The first row covers [0, 0.01): its end is the second row's stamp.
    assert_eq!(r0.end, ImuStamp::Gps(t0.add_seconds(0.01)));
    assert!((r0.dt_s - 0.01).abs() < 1e-12);
    assert!((r0.delta_velocity_m_s[2] / 0.01 + 9.797_886_217_728_394).abs() < 1e-9);
    assert!((r0.delta_angle_rad[0] / 0.01 - 5.923_195_114_520_542e-5).abs() < 1e-15);
    let last = file.records.last().unwrap();
    assert_eq!(last.end, ImuStamp::Gps(t0.add_seconds(120.01)));
    // The same file read on the receiver's clock: 4 MHz, time_s = 0 at sample 1000.
    let opts = ImuReadOptions {
        time_s_origin: Some(TimeOrigin::Receiver {
            at_zero: SampleIndex(1000),
            sample_rate_hz: 4e6,
        }),
        interval: Some(Interval::Starting),
        ..ImuReadOptions::default()
    };
    let rx = read_file(&path, &opts).unwrap();
    assert_eq!(rx.records[0].end, ImuStamp::Receiver(SampleIndex(41_000)));
    assert_eq!(rx.records[0].delta_velocity_m_s, r0.delta_velocity_m_s);
}

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

const HEAD: &str =
    "# axes = FRD\nrx_sample,w_x_rad_s,w_y_rad_s,w_z_rad_s,f_x_m_s2,f_y_m_s2,f_z_m_s2\n";

/// Every bad input names the file, the line and the field.
#[test]
fn bad_input_names_file_line_and_field() {
    let d = dir("bad");
    let rate = "# sample_rate_hz = 1000\n";
    let ok_row = |k: u64| format!("{},0.1,0.2,0.3,1,2,-9.8\n", k * 10);
    let body = |rows: &[String]| format!("{rate}{HEAD}{}", rows.concat());
    // A good file first: rates in FRD on the receiver's clock, 10 samples = 10 ms apart.
    let good = write(&d, "good.csv", &body(&[ok_row(1), ok_row(2), ok_row(3)]));
    let f = read_file(&good, &ImuReadOptions::default()).unwrap();
    assert_eq!(
        f.clock,
        ImuClock::Receiver {
            sample_rate_hz: 1000.0
        }
    );
    assert_eq!(f.records[1].end, ImuStamp::Receiver(SampleIndex(20)));
    assert!((f.records[1].delta_angle_rad[2] - 0.003).abs() < 1e-15);
    let cases: Vec<(&str, String, &str, &str)> = vec![
        (
            "backwards.csv",
            body(&[ok_row(2), ok_row(1)]),
            "line 5",
            "backwards",
        ),
        (
            "gap.csv",
            body(&[ok_row(1), ok_row(2), ok_row(5)]),
            "line 6",
            "gap",
        ),
        (
            "nan.csv",
            body(&[ok_row(1), "20,NaN,0,0,0,0,-9.8\n".into()]),
            "line 5, `w_x_rad_s`",
            "finite",
        ),
        (
            "text.csv",
            body(&[ok_row(1), "20,0,0,0,0,abc,-9.8\n".into()]),
            "line 5, `f_y_m_s2`",
            "not a number",
        ),
        (
            "saturated.csv",
            body(&[ok_row(1), "20,0,40,0,0,0,-9.8\n".into()]),
            "line 5, `w_y_rad_s`",
            "saturated",
        ),
        (
            "unknown.csv",
            format!("{rate}rx_sample,w_x_rad_s,w_y_rad_s,w_z_rad_s,f_x_m_s2,f_y_m_s2,mag_z_T\n"),
            "line 2, `mag_z_T`",
            "unknown column",
        ),
        (
            "axes.csv",
            format!("# axes = NED\n{HEAD}"),
            "line 1, `axes`",
            "FRD, FLU or RFU",
        ),
        (
            "norate.csv",
            HEAD.to_string(),
            "line 2, `rx_sample`",
            "sample_rate_hz",
        ),
        (
            "noweek.csv",
            "gps_tow_s,dv_x_m_s,dv_y_m_s,dv_z_m_s,dtheta_x_rad,dtheta_y_rad,dtheta_z_rad\n".into(),
            "line 1, `gps_tow_s`",
            "gps_week",
        ),
        (
            "short.csv",
            body(&[ok_row(1), "20,0,0\n".into()]),
            "line 5, `row`",
            "3 fields",
        ),
    ];
    for (name, text, at, what) in cases {
        let p = write(&d, name, &text);
        let e = read_file(&p, &ImuReadOptions::default())
            .unwrap_err()
            .to_string();
        assert!(
            e.contains(name) && e.contains(at) && e.contains(what),
            "{name}: {e}"
        );
    }
}

/// FLU and RFU columns come out in FRD; a `# interval = starting` line shifts the stamps.
#[test]
fn axes_and_interval_are_mapped() {
    let d = dir("axes");
    let cols = "gps_tow_s,dv_x_m_s,dv_y_m_s,dv_z_m_s,dtheta_x_rad,dtheta_y_rad,dtheta_z_rad\n";
    let rows = "10,1,2,3,0.1,0.2,0.3\n20,1,2,3,0.1,0.2,0.3\n";
    for (axes, dv) in [
        ("FRD", [1.0, 2.0, 3.0]),
        ("FLU", [1.0, -2.0, -3.0]),
        ("RFU", [2.0, 1.0, -3.0]),
    ] {
        let head = format!("# axes = {axes}\n# interval = starting\n# gps_week = 5\n");
        let p = write(&d, "a.csv", &format!("{head}{cols}{rows}"));
        let f = read_file(&p, &ImuReadOptions::default()).unwrap();
        assert_eq!(f.records[0].delta_velocity_m_s, dv, "{axes}");
        assert_eq!(
            f.records[0].end,
            ImuStamp::Gps(GpsTime::new(5, 20.0)),
            "{axes}"
        );
        assert_eq!(
            f.records[1].end,
            ImuStamp::Gps(GpsTime::new(5, 30.0)),
            "{axes}"
        );
        assert_eq!(f.records[0].dt_s, 10.0);
    }
}

#[test]
fn mounting_strings() {
    let m = ImuMounting::parse(Some("0.5, -0.1,1.2"), Some("0,0,90")).unwrap();
    assert_eq!(m.lever_arm_m, [0.5, -0.1, 1.2]);
    // Yaw 90 deg turns body x onto y.
    let v = m.body_to_imu() * nalgebra::Vector3::new(1.0, 0.0, 0.0);
    assert!((v - nalgebra::Vector3::new(0.0, 1.0, 0.0)).norm() < 1e-12);
    let e = ImuMounting::parse(Some("1,2"), None)
        .unwrap_err()
        .to_string();
    assert!(e.contains("--imu-lever-arm") && e.contains("three"), "{e}");
    let e = ImuMounting::parse(None, Some("0,x,0"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("--imu-rotation") && e.contains("`x`"), "{e}");
    let e = ImuMounting::parse(None, Some("0,100,0"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("--imu-rotation") && e.contains("pitch"), "{e}");
}
