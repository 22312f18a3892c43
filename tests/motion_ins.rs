//! End to end: an error-free IMU synthesised from the trajectory of
//! `testdata/scenarios/aggressive.toml` (5 g turns entered and reversed with 10 g/s jerk) and
//! integrated by the ECEF strapdown INS from the true initial state reproduces the true
//! position to under 0.5 m over its 60 s (issue 3, item 8). A second profile (S-turns plus
//! speed changes and a pull-up) checks off-grid segment boundaries and the IMU error model.

use gnssrx::inertial::imu::{read_csv, write_csv, ImuGrade};
use gnssrx::inertial::strapdown::Strapdown;
use gnssrx::sim::imu::{nav_state, synthesize, synthesize_ideal, ImuConfig};
use gnssrx::sim::scenario::Scenario;
use gnssrx::sim::trajectory::{Trajectory, TrajectoryConfig, STANDARD_GRAVITY_M_S2};

/// Position error budget over the run (issue 3).
const MAX_INS_POSITION_ERR_M: f64 = 0.5;
/// Run length, s.
const DURATION_S: f64 = 60.0;
/// IMU rate used for the budget, Hz.
const IMU_RATE_HZ: f64 = 200.0;

/// 5 g S-turns at 100 m/s with 10 g/s lateral jerk, plus longitudinal jerk and a pull-up.
fn aggressive_toml() -> String {
    aggressive_toml_scaled(1.0)
}

/// The same profile with every segment duration multiplied by `k` (k != 1 puts the segment
/// boundaries between IMU sample times).
fn aggressive_toml_scaled(k: f64) -> String {
    let j = 10.0 * STANDARD_GRAVITY_M_S2;
    let mut s = String::from(
        "kind = \"segments\"\nlat_deg = 47.3\nlon_deg = 8.5\nheight_m = 2000.0\n\
         initial_speed_m_s = 100.0\ninitial_heading_deg = 20.0\n",
    );
    let seg = |s: &mut String, d: f64, extra: &str| {
        s.push_str(&format!("[[segments]]\nduration_s = {}\n{extra}", d * k));
    };
    for _ in 0..6 {
        seg(&mut s, 0.5, &format!("lateral_jerk_m_s3 = {j}\n"));
        seg(&mut s, 2.0, "lateral_jerk_m_s3 = 0.0\n");
        seg(&mut s, 1.0, &format!("lateral_jerk_m_s3 = {}\n", -j));
        seg(&mut s, 2.0, "lateral_jerk_m_s3 = 0.0\n");
        seg(&mut s, 0.5, &format!("lateral_jerk_m_s3 = {j}\n"));
        seg(&mut s, 1.0, "lateral_jerk_m_s3 = 0.0\njerk_m_s3 = 10.0\n");
        seg(&mut s, 1.0, "jerk_m_s3 = -10.0\n");
    }
    seg(
        &mut s,
        0.5,
        &format!(
            "jerk_m_s3 = 0.0\naccel_m_s2 = 0.0\nvertical_jerk_m_s3 = {}\n",
            0.5 * j
        ),
    );
    seg(&mut s, 1.0, "vertical_jerk_m_s3 = 0.0\n");
    seg(&mut s, 0.5, &format!("vertical_jerk_m_s3 = {}\n", -0.5 * j));
    seg(&mut s, 10.0, "vertical_jerk_m_s3 = 0.0\n");
    s
}

fn run_ins(tr: &dyn Trajectory, rate_hz: f64) -> (f64, f64, f64) {
    let samples = synthesize_ideal(tr, DURATION_S, rate_hz);
    let mut ins = Strapdown::new(nav_state(&tr.state(0.0)));
    let (mut max_pos, mut max_vel, mut max_att) = (0.0f64, 0.0f64, 0.0f64);
    for s in &samples {
        ins.update(s);
        let truth = tr.state(s.t_s);
        let st = ins.state();
        max_pos = max_pos.max(st.position.distance_m(&truth.position));
        max_vel = max_vel.max((st.velocity_m_s - truth.velocity_m_s).norm());
        max_att = max_att.max(st.attitude.angle_to(&truth.attitude_ecef()));
    }
    (max_pos, max_vel, max_att)
}

/// The trajectory of the shipped `aggressive.toml`.
fn shipped_aggressive() -> Box<dyn Trajectory> {
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("testdata/scenarios/aggressive.toml");
    let sc = Scenario::from_file(&path).unwrap_or_else(|e| panic!("{e}"));
    assert!(
        sc.duration_s >= DURATION_S,
        "aggressive.toml lasts {} s",
        sc.duration_s
    );
    sc.receiver[0]
        .trajectory
        .build_in(&sc.base_dir)
        .unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn error_free_imu_reproduces_aggressive_trajectory() {
    let tr = shipped_aggressive();
    // The trajectory really is aggressive.
    let peak_g = (0..6000)
        .map(|k| tr.state(k as f64 * 0.01).acceleration_m_s2.norm())
        .fold(0.0f64, f64::max)
        / STANDARD_GRAVITY_M_S2;
    assert!(peak_g > 4.9, "peak {peak_g} g");
    let (pos, vel, att) = run_ins(tr.as_ref(), IMU_RATE_HZ);
    eprintln!(
        "INS at {IMU_RATE_HZ} Hz over {DURATION_S} s: max position error {pos:.4} m, velocity \
         {vel:.5} m/s, attitude {:.3e} rad (peak {peak_g:.2} g)",
        att
    );
    assert!(pos < MAX_INS_POSITION_ERR_M, "position error {pos} m");
    // The residual is the two-sample coning/sculling error at the trajectory's angular-rate
    // steps (segment boundaries), which falls with the square of the IMU interval.
    let (pos2, _, _) = run_ins(tr.as_ref(), 2.0 * IMU_RATE_HZ);
    eprintln!(
        "INS at {} Hz: max position error {pos2:.4} m",
        2.0 * IMU_RATE_HZ
    );
    assert!(pos2 < 0.35 * pos, "{pos2} vs {pos}");
}

/// Segment boundaries (where the angular rate steps) between IMU sample times: the synthesis
/// splits its quadrature there, so the budget still holds.
#[test]
fn off_grid_segment_boundaries_keep_the_budget() {
    let cfg: TrajectoryConfig = toml::from_str(&aggressive_toml_scaled(1.0123457)).unwrap();
    let tr = cfg.build().unwrap();
    let (pos, vel, att) = run_ins(tr.as_ref(), IMU_RATE_HZ);
    eprintln!("off-grid boundaries at {IMU_RATE_HZ} Hz: {pos:.4} m, {vel:.5} m/s, {att:.3e} rad");
    assert!(pos < MAX_INS_POSITION_ERR_M, "position error {pos} m");
}

#[test]
fn imu_csv_round_trip_and_graded_errors() {
    let cfg: TrajectoryConfig = toml::from_str(&aggressive_toml()).unwrap();
    let tr = cfg.build().unwrap();
    let imu = ImuConfig {
        rate_hz: 100.0,
        grade: Some(ImuGrade::Consumer),
        errors: None,
    };
    let (ideal, measured) = synthesize(tr.as_ref(), 2.0, &imu, 1234).unwrap();
    assert_eq!(ideal.len(), 200);
    assert_ne!(ideal, measured);
    let (_, again) = synthesize(tr.as_ref(), 2.0, &imu, 1234).unwrap();
    assert_eq!(measured, again);
    let dir = std::env::temp_dir().join("gnssrx_motion_ins");
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("imu.csv");
    write_csv(&path, &measured).unwrap();
    assert_eq!(read_csv(&path).unwrap(), measured);
    std::fs::write(&path, "t_s,dt_s\n1,2\n").unwrap();
    let e = read_csv(&path).unwrap_err().to_string();
    assert!(e.contains("imu.csv") && e.contains("line 1"), "{e}");
}
/// Position error budget on smooth (closed-form, 5 g) trajectories at 100 Hz, where only the
/// algorithm's higher-order terms remain.
const MAX_SMOOTH_POSITION_ERR_M: f64 = 0.005;

#[test]
fn error_free_imu_reproduces_smooth_high_g_trajectories() {
    for (name, text) in [
        (
            "figure_eight",
            "kind = \"figure_eight\"\nlat_deg = 10.0\nlon_deg = 100.0\nheight_m = 0.0\n\
             radius_m = 150.0\nspeed_m_s = 60.0\n",
        ),
        (
            "circle 5 g",
            "kind = \"circle\"\nlat_deg = 60.0\nlon_deg = 100.0\nheight_m = 0.0\n\
             radius_m = 200.0\nspeed_m_s = 99.0\n",
        ),
    ] {
        let cfg: TrajectoryConfig = toml::from_str(text).unwrap();
        let tr = cfg.build().unwrap();
        let (pos, vel, att) = run_ins(tr.as_ref(), 100.0);
        eprintln!("{name} at 100 Hz: {pos:.5} m, {vel:.6} m/s, {att:.2e} rad");
        assert!(pos < MAX_SMOOTH_POSITION_ERR_M, "{name}: {pos} m");
    }
}

/// The error model's units reach the INS correctly: a turn-on accelerometer bias b on a
/// stationary IMU gives the INS a position error of b t^2 / 2, a turn-on gyro bias an attitude
/// error of |b_g| t (Schuler and Earth-rate coupling are below 0.1 % over 60 s).
#[test]
fn turn_on_biases_propagate_as_expected() {
    let cfg: TrajectoryConfig =
        toml::from_str("kind = \"static\"\nlat_deg = 52.0\nlon_deg = 4.0\nheight_m = 10.0\n")
            .unwrap();
    let tr = cfg.build().unwrap();
    let mut accel_only = ImuGrade::Ideal.errors();
    accel_only.accel_turn_on_bias_ug = 1000.0;
    let mut gyro_only = ImuGrade::Ideal.errors();
    gyro_only.gyro_turn_on_bias_deg_h = 10.0;
    for (name, errors) in [("accel", accel_only), ("gyro", gyro_only)] {
        let imu = ImuConfig {
            rate_hz: 100.0,
            grade: None,
            errors: Some(errors),
        };
        let (_, measured) = synthesize(tr.as_ref(), DURATION_S, &imu, 42).unwrap();
        let model = gnssrx::inertial::imu::ImuErrorModel::new(&errors, 42).unwrap();
        let mut ins = Strapdown::new(nav_state(&tr.state(0.0)));
        for s in &measured {
            ins.update(s);
        }
        let truth = tr.state(DURATION_S);
        let st = ins.state();
        if name == "accel" {
            let b = nalgebra::Vector3::from(model.accel_bias_m_s2()).norm();
            let want = 0.5 * b * DURATION_S * DURATION_S;
            let got = st.position.distance_m(&truth.position);
            eprintln!(
                "accel bias {:.1} ug: INS error {got:.3} m, b t^2/2 = {want:.3} m",
                b / 9.80665e-6
            );
            assert!((got / want - 1.0).abs() < 0.01, "{got} vs {want}");
        } else {
            let b = nalgebra::Vector3::from(model.gyro_bias_rad_s()).norm();
            let want = b * DURATION_S;
            let got = st.attitude.angle_to(&truth.attitude_ecef());
            eprintln!(
                "gyro bias {:.2} deg/h: attitude error {got:.3e} rad, b t = {want:.3e}",
                b.to_degrees() * 3600.0
            );
            assert!((got / want - 1.0).abs() < 0.01, "{got} vs {want}");
        }
    }
}

/// Alignment on the simulator's own IMU (static trajectory, rolled, pitched and turned to
/// 30 deg): a navigation-grade IMU levels and gyrocompasses within 3 sigma of its grade; a
/// tactical-grade IMU levels within 3 sigma but its gyrocompass is refused for its gyro grade.
#[test]
fn alignment_on_the_simulated_static_imu() {
    use gnssrx::inertial::align::{
        align, stillness, AlignConfig, AlignError, HeadingRefusal, HeadingSource, SensorSigmas,
        Stillness, WindowStats,
    };
    let cfg: TrajectoryConfig = toml::from_str(
        "kind = \"static\"\nlat_deg = 45.0\nlon_deg = 7.0\nheight_m = 300.0\n\
         attitude = { mode = \"fixed\", heading_deg = 30.0, pitch_deg = -2.0, roll_deg = 3.0 }\n",
    )
    .unwrap();
    let tr = cfg.build().unwrap();
    let lla = tr.origin();
    let (r0, p0, y0) = tr.state(0.0).euler_ned_rad();
    assert!((y0.to_degrees() - 30.0).abs() < 1e-9 && (r0.to_degrees() - 3.0).abs() < 1e-9);
    let acfg = AlignConfig::default();
    for grade in [ImuGrade::Navigation, ImuGrade::Tactical] {
        let imu = ImuConfig {
            rate_hz: 100.0,
            grade: Some(grade),
            errors: None,
        };
        let (_, measured) = synthesize(tr.as_ref(), 60.0, &imu, 77).unwrap();
        let stats = WindowStats::of(&measured).unwrap();
        assert_eq!(
            stillness(&stats, &lla, &acfg),
            Stillness::Static,
            "{grade:?}"
        );
        let sig = SensorSigmas::from_error_config(&grade.errors());
        let given = HeadingSource::Given {
            yaw_rad: y0,
            sigma_rad: 0.01,
        };
        let a = align(&measured, &lla, &given, &sig, &acfg).unwrap();
        let [r, p, _] = a.euler_rad;
        eprintln!(
            "{grade:?}: roll {:.2e} deg, pitch {:.2e} deg from truth, sigma {:.2e} deg",
            (r - r0).to_degrees(),
            (p - p0).to_degrees(),
            a.sigma_rad[0].to_degrees()
        );
        assert!((r - r0).abs() < 3.0 * a.sigma_rad[0], "{grade:?} {a:?}");
        assert!((p - p0).abs() < 3.0 * a.sigma_rad[1], "{grade:?} {a:?}");
        let gc = align(&measured, &lla, &HeadingSource::Gyrocompass, &sig, &acfg);
        match (grade, gc) {
            (ImuGrade::Navigation, Ok(a)) => {
                let dy = a.euler_rad[2] - y0;
                eprintln!(
                    "Navigation gyrocompass: yaw {:.3} deg from truth, sigma {:.3} deg",
                    dy.to_degrees(),
                    a.sigma_rad[2].to_degrees()
                );
                assert!(dy.abs() < 3.0 * a.sigma_rad[2], "{a:?}");
                assert!(a.sigma_rad[2].to_degrees() < 0.5, "{a:?}");
                let truth = tr.state(60.0).attitude_ecef();
                assert!(a.attitude.angle_to(&truth) < 3.0 * a.sigma_rad[2]);
            }
            (
                ImuGrade::Tactical,
                Err(AlignError::HeadingRefused(HeadingRefusal::GyroTooCoarse {
                    heading_sigma_rad,
                    ..
                })),
            ) => {
                eprintln!(
                    "Tactical gyrocompass refused: sigma {:.1} deg",
                    heading_sigma_rad.to_degrees()
                );
                assert!(heading_sigma_rad > acfg.max_gyrocompass_sigma_rad);
            }
            (g, other) => panic!("{g:?}: unexpected {other:?}"),
        }
    }
}
