//! The strapdown INS and the alignment checked against an outside reference: the 120 s car
//! trajectory of `../shared/testdata/ins/car` made with Aceinna's gnss-ins-sim (see its
//! README: FRD body axes, specific force and inertial rate, row k = the mean over
//! [t_k, t_k + 0.01 s), ZYX Euler angles NED -> body, WGS-84 normal gravity).
//!
//! The files are read by a small parser of this test (the project's IMU reader is a different
//! format). Each IMU row k becomes an [`ImuSample`] covering (t_k, t_k + 0.01]: `t_s = t_k +
//! 0.01`, increments = mean rate x 0.01 s.

use gnssrx::frames::{Body, Ecef, Lla, Ned, Position, Rotation, Vector};
use gnssrx::inertial::align::{
    align, heading_from_velocity, stillness, AlignConfig, AlignError, HeadingRefusal,
    HeadingSource, MotionEvidence, SensorSigmas, Stillness, WindowStats,
};
use gnssrx::inertial::imu::ImuSample;
use gnssrx::inertial::strapdown::{NavState, Strapdown};
use gnssrx::testkit::shared_testdata;
use std::path::{Path, PathBuf};

/// IMU interval of the files, s.
const DT_S: f64 = 0.01;
/// Ideal IMU, position error budget against the truth at 60 s and 120 s, m. Measured 0.0100 m
/// and 0.0101 m (the producer's RK4 check: 0.010 / 0.011 m; the bar: 1 m). All of it
/// is the truth file's own inconsistency: its positions differ from the integral of its
/// velocities by 0.0100 m, grown at 1 mm/s during the 2 m/s^2 acceleration of 10-20 s (a
/// position integrated with a first-order step at the producer's 1000 Hz: a dt / 2).
const MAX_IDEAL_POSITION_ERR_M: f64 = 0.015;
/// Ideal IMU, position error budget against the truth's start position plus the trapezoidal
/// integral of its velocity, m. Measured 1.2e-4 m at 60 s and 5.0e-4 m at 120 s.
const MAX_IDEAL_POSITION_VS_VELOCITY_INTEGRAL_M: f64 = 0.002;
/// Ideal IMU, velocity error budget, m/s. Measured 5.8e-6 m/s at 60 s, 8.7e-6 m/s at 120 s.
const MAX_IDEAL_VELOCITY_ERR_M_S: f64 = 5e-5;
/// Ideal IMU, attitude error budget, deg. Measured 6.3e-9 deg at 60 s, 1.1e-8 deg at 120 s.
const MAX_IDEAL_ATTITUDE_ERR_DEG: f64 = 1e-6;
/// Mid-accuracy IMU free-inertial position error bands at 60 s and 120 s, m. Measured 4.75 m
/// and 64.9 m (producer: 4.8 m and 65 m); the bands leave room for a different but equally
/// valid mechanisation (the error is the realisation of the sensor errors, common to both).
const MID_POSITION_BAND_60_M: (f64, f64) = (4.3, 5.3);
const MID_POSITION_BAND_120_M: (f64, f64) = (60.0, 70.0);

/// One row of truth.csv.
#[derive(Debug, Clone, Copy)]
struct Truth {
    t_s: f64,
    lla: Lla,
    ecef: Position<Ecef>,
    v_ned_m_s: Vector<Ned>,
    euler_rad: (f64, f64, f64),
    v_ecef_m_s: Vector<Ecef>,
}

impl Truth {
    fn attitude_ned(&self) -> Rotation<Body, Ned> {
        let (r, p, y) = self.euler_rad;
        Rotation::from_euler_rad(r, p, y)
    }
    fn attitude(&self) -> Rotation<Body, Ecef> {
        self.lla.ned_to_ecef() * self.attitude_ned()
    }
    fn nav_state(&self) -> NavState {
        NavState {
            t_s: self.t_s,
            position: self.lla.to_ecef(),
            velocity_m_s: self.lla.ned_to_ecef() * self.v_ned_m_s,
            attitude: self.attitude(),
        }
    }
}

/// Read a CSV file with the exact header `header`; every row must have that many numbers.
fn read_table(path: &Path, header: &[&str]) -> Vec<Vec<f64>> {
    let text = std::fs::read_to_string(path)
        .unwrap_or_else(|e| panic!("{}: cannot read ({e})", path.display()));
    let mut lines = text.lines();
    let first = lines.next().unwrap_or("");
    let got: Vec<&str> = first.split(',').map(str::trim).collect();
    assert_eq!(
        got,
        header,
        "{}, line 1: expected the header {header:?}",
        path.display()
    );
    lines
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
        .map(|(i, l)| {
            let row: Vec<f64> = l
                .split(',')
                .enumerate()
                .map(|(c, x)| {
                    x.trim().parse().unwrap_or_else(|e| {
                        panic!(
                            "{}, line {}, column `{}`: `{x}` is not a number ({e})",
                            path.display(),
                            i + 2,
                            header.get(c).unwrap_or(&"?")
                        )
                    })
                })
                .collect();
            assert_eq!(
                row.len(),
                header.len(),
                "{}, line {}: expected {} columns",
                path.display(),
                i + 2,
                header.len()
            );
            row
        })
        .collect()
}

fn car(file: &str) -> Option<PathBuf> {
    shared_testdata(&format!("ins/car/{file}"))
}

fn read_truth(path: &Path) -> Vec<Truth> {
    const H: [&str; 16] = [
        "time_s",
        "lat_deg",
        "lon_deg",
        "h_m",
        "x_ecef_m",
        "y_ecef_m",
        "z_ecef_m",
        "v_north_mps",
        "v_east_mps",
        "v_down_mps",
        "roll_deg",
        "pitch_deg",
        "yaw_deg",
        "vx_ecef_mps",
        "vy_ecef_mps",
        "vz_ecef_mps",
    ];
    read_table(path, &H)
        .into_iter()
        .map(|r| Truth {
            t_s: r[0],
            lla: Lla::from_deg(r[1], r[2], r[3]),
            ecef: Position::new(r[4], r[5], r[6]),
            v_ned_m_s: Vector::new(r[7], r[8], r[9]),
            euler_rad: (r[10].to_radians(), r[11].to_radians(), r[12].to_radians()),
            v_ecef_m_s: Vector::new(r[13], r[14], r[15]),
        })
        .collect()
}

/// Row k (mean over [t_k, t_k + DT_S)) as the project's sample ending at t_k + DT_S.
fn read_imu(path: &Path) -> Vec<ImuSample> {
    const H: [&str; 7] = [
        "time_s",
        "f_x_mps2",
        "f_y_mps2",
        "f_z_mps2",
        "w_x_radps",
        "w_y_radps",
        "w_z_radps",
    ];
    read_table(path, &H)
        .into_iter()
        .map(|r| ImuSample {
            t_s: r[0] + DT_S,
            dt_s: DT_S,
            delta_velocity_m_s: [r[1] * DT_S, r[2] * DT_S, r[3] * DT_S],
            delta_angle_rad: [r[4] * DT_S, r[5] * DT_S, r[6] * DT_S],
        })
        .collect()
}

/// Position (m), velocity (m/s) and attitude (deg) errors against truth.
#[derive(Debug, Clone, Copy)]
struct Errors {
    position_m: f64,
    /// Against the truth's start position plus the trapezoidal integral of its velocity.
    position_vs_velocity_integral_m: f64,
    velocity_m_s: f64,
    attitude_deg: f64,
}

fn errors(s: &NavState, t: &Truth, integrated: &Position<Ecef>) -> Errors {
    Errors {
        position_m: s.position.distance_m(&t.ecef),
        position_vs_velocity_integral_m: s.position.distance_m(integrated),
        velocity_m_s: (s.velocity_m_s - t.v_ecef_m_s).norm(),
        attitude_deg: s.attitude.angle_to(&t.attitude()).to_degrees(),
    }
}

/// Integrate `imu` from the truth state at t = 0 and return the errors at 60 s and 120 s.
fn free_inertial(truth: &[Truth], imu: &[ImuSample]) -> [Errors; 2] {
    assert!(truth.len() >= 12_001 && imu.len() >= 12_000, "short files");
    let mut ins = Strapdown::new(truth[0].nav_state());
    let mut out = Vec::new();
    let mut integrated = truth[0].ecef;
    for (k, s) in imu[..12_000].iter().enumerate() {
        ins.update(s);
        let t = &truth[k + 1];
        assert!(
            (t.t_s - s.t_s).abs() < 1e-6,
            "truth {} vs imu {}",
            t.t_s,
            s.t_s
        );
        integrated = integrated + (t.v_ecef_m_s + truth[k].v_ecef_m_s) * (0.5 * DT_S);
        if k + 1 == 6_000 || k + 1 == 12_000 {
            out.push(errors(ins.state(), t, &integrated));
        }
    }
    [out[0], out[1]]
}

/// The truth file is self-consistent with the project's geodesy and typed frames: lat/lon/h
/// gives its ECEF column, and its NED velocity rotated by `ned_to_ecef` its ECEF velocity.
#[test]
fn truth_is_consistent_with_our_frames() {
    let Some(path) = car("truth.csv") else { return };
    let truth = read_truth(&path);
    let (mut dp, mut dv) = (0.0f64, 0.0f64);
    for t in truth.iter().step_by(50) {
        dp = dp.max(t.lla.to_ecef().distance_m(&t.ecef));
        dv = dv.max((t.lla.ned_to_ecef() * t.v_ned_m_s - t.v_ecef_m_s).norm());
    }
    eprintln!("truth: LLA->ECEF within {dp:.2e} m, NED->ECEF velocity within {dv:.2e} m/s");
    assert!(dp < 1e-3, "{dp} m");
    assert!(dv < 1e-6, "{dv} m/s");
}

#[test]
fn strapdown_follows_the_ideal_imu() {
    let (Some(tp), Some(ip)) = (car("truth.csv"), car("imu_ideal.csv")) else {
        return;
    };
    let truth = read_truth(&tp);
    let e = free_inertial(&truth, &read_imu(&ip));
    for (t, e) in [60, 120].iter().zip(e) {
        eprintln!(
            "ideal IMU at {t} s: position {:.4} m ({:.2e} m from the integral of the truth \
             velocity), velocity {:.2e} m/s, attitude {:.2e} deg",
            e.position_m, e.position_vs_velocity_integral_m, e.velocity_m_s, e.attitude_deg
        );
        assert!(e.position_m < MAX_IDEAL_POSITION_ERR_M, "{t} s: {e:?}");
        assert!(
            e.position_vs_velocity_integral_m < MAX_IDEAL_POSITION_VS_VELOCITY_INTEGRAL_M,
            "{t} s: {e:?}"
        );
        assert!(e.velocity_m_s < MAX_IDEAL_VELOCITY_ERR_M_S, "{t} s: {e:?}");
        assert!(e.attitude_deg < MAX_IDEAL_ATTITUDE_ERR_DEG, "{t} s: {e:?}");
    }
}

/// Reading row k as the interval that ends at t_k (one sample late) costs about 0.2 m
/// (README): the test above is sensitive to the sample timing.
#[test]
fn one_sample_late_is_visibly_worse() {
    let (Some(tp), Some(ip)) = (car("truth.csv"), car("imu_ideal.csv")) else {
        return;
    };
    let truth = read_truth(&tp);
    let mut imu = read_imu(&ip);
    // Shift the increments one interval later (the first one repeated).
    imu.rotate_right(1);
    imu[0] = imu[1];
    for (k, s) in imu.iter_mut().enumerate() {
        s.t_s = (k + 1) as f64 * DT_S;
    }
    let e = free_inertial(&truth, &imu);
    eprintln!(
        "one sample late: {:.3} m at 60 s, {:.3} m at 120 s",
        e[0].position_m, e[1].position_m
    );
    // Measured 0.190 m at 60 s and at 120 s.
    assert!(e[1].position_m > 0.1, "{e:?}");
}

#[test]
fn strapdown_free_inertial_with_the_mid_accuracy_imu() {
    let (Some(tp), Some(ip)) = (car("truth.csv"), car("imu_mid_accuracy.csv")) else {
        return;
    };
    let truth = read_truth(&tp);
    let e = free_inertial(&truth, &read_imu(&ip));
    for (t, e) in [60, 120].iter().zip(e) {
        eprintln!(
            "mid-accuracy IMU at {t} s: position {:.3} m, velocity {:.4} m/s, attitude {:.4} deg",
            e.position_m, e.velocity_m_s, e.attitude_deg
        );
    }
    let within = |x: f64, (lo, hi): (f64, f64)| lo < x && x < hi;
    assert!(within(e[0].position_m, MID_POSITION_BAND_60_M), "{e:?}");
    assert!(within(e[1].position_m, MID_POSITION_BAND_120_M), "{e:?}");
}

/// 'mid-accuracy' grade of gnss-ins-sim (README): gyro bias instability 3.5 deg/h, ARW
/// 0.25 deg/sqrt(h); accelerometer bias instability 5e-5 m/s^2, VRW 0.03 m/s/sqrt(h).
fn mid_accuracy_sigmas() -> SensorSigmas {
    SensorSigmas {
        gyro_bias_rad_s: 3.5f64.to_radians() / 3600.0,
        gyro_arw_rad_rt_s: 0.25f64.to_radians() / 60.0,
        gyro_misalignment_rad: 0.0,
        accel_bias_m_s2: 5e-5,
        accel_vrw_m_s_rt_s: 0.03 / 60.0,
        accel_misalignment_rad: 0.0,
    }
}

/// The first 10 s (rows 0..999) are static.
const STATIC_ROWS: usize = 1000;

#[test]
fn static_window_is_detected_and_the_start_is_not() {
    let (Some(tp), Some(ip)) = (car("truth.csv"), car("imu_mid_accuracy.csv")) else {
        return;
    };
    let truth = read_truth(&tp);
    let imu = read_imu(&ip);
    let cfg = AlignConfig::default();
    let lla = truth[0].lla;
    let still = WindowStats::of(&imu[..STATIC_ROWS]).unwrap();
    assert_eq!(stillness(&still, &lla, &cfg), Stillness::Static);
    // 10-15 s: the car accelerates at 2 m/s^2 and its speed ramps.
    let start = WindowStats::of(&imu[STATIC_ROWS..STATIC_ROWS + 500]).unwrap();
    let verdict = stillness(&start, &lla, &cfg);
    eprintln!("10-15 s: {verdict:?}");
    assert!(
        matches!(
            verdict,
            Stillness::Moving(MotionEvidence::GravityMismatch { .. })
                | Stillness::Moving(MotionEvidence::SpecificForceVaries { axis: 0, .. })
        ),
        "{verdict:?}"
    );
    // Levelling refuses a moving window.
    let e = align(
        &imu[STATIC_ROWS..STATIC_ROWS + 500],
        &lla,
        &HeadingSource::Given {
            yaw_rad: 0.0,
            sigma_rad: 0.01,
        },
        &mid_accuracy_sigmas(),
        &cfg,
    )
    .unwrap_err();
    assert!(matches!(e, AlignError::NotStatic(_)), "{e}");
}

#[test]
fn levelling_and_gyrocompassing_on_the_static_start() {
    let (Some(tp), Some(ideal_p), Some(mid_p)) = (
        car("truth.csv"),
        car("imu_ideal.csv"),
        car("imu_mid_accuracy.csv"),
    ) else {
        return;
    };
    let truth = read_truth(&tp);
    let t0 = &truth[0];
    let (r0, p0, y0) = t0.euler_rad;
    let cfg = AlignConfig::default();

    // Ideal IMU: levelling and gyrocompass.
    let ideal = read_imu(&ideal_p);
    let a = align(
        &ideal[..STATIC_ROWS],
        &t0.lla,
        &HeadingSource::Gyrocompass,
        &SensorSigmas::default(),
        &cfg,
    )
    .unwrap();
    let [r, p, y] = a.euler_rad;
    eprintln!(
        "ideal: roll {:.2e} deg, pitch {:.2e} deg, yaw {:.2e} deg from truth",
        (r - r0).to_degrees(),
        (p - p0).to_degrees(),
        (y - y0).to_degrees()
    );
    assert!((r - r0).abs() < 1e-8 && (p - p0).abs() < 1e-8, "{a:?}");
    assert!((y - y0).abs().to_degrees() < 0.1, "{a:?}");
    assert!(a.attitude.angle_to(&t0.attitude()).to_degrees() < 0.1);

    // Mid-accuracy IMU: levelling within 3 sigma of the accelerometer grade.
    let mid = read_imu(&mid_p);
    let sig = mid_accuracy_sigmas();
    let yaw_given = HeadingSource::Given {
        yaw_rad: 0.0,
        sigma_rad: 1f64.to_radians(),
    };
    let a = align(&mid[..STATIC_ROWS], &t0.lla, &yaw_given, &sig, &cfg).unwrap();
    let [r, p, y] = a.euler_rad;
    let s = a.sigma_rad;
    eprintln!(
        "mid-accuracy: roll {:.2e} deg, pitch {:.2e} deg from truth; sigma {:.2e} deg",
        (r - r0).to_degrees(),
        (p - p0).to_degrees(),
        s[0].to_degrees()
    );
    assert!(
        (r - r0).abs() < 3.0 * s[0] && (p - p0).abs() < 3.0 * s[1],
        "{a:?}"
    );
    assert!(s[0] < 1e-4, "{s:?}");
    assert_eq!((y, s[2]), (0.0, 1f64.to_radians()));

    // Mid-accuracy IMU: gyrocompassing refused, with the gyro grade as the reason.
    let e = align(
        &mid[..STATIC_ROWS],
        &t0.lla,
        &HeadingSource::Gyrocompass,
        &sig,
        &cfg,
    )
    .unwrap_err();
    eprintln!("mid-accuracy gyrocompass: {e}");
    match e {
        AlignError::HeadingRefused(HeadingRefusal::GyroTooCoarse {
            heading_sigma_rad,
            limit_rad,
            ..
        }) => {
            // 3.5 deg/h bias and 4.7 deg/h averaged ARW against 12.2 deg/h: about 28 deg.
            assert!(heading_sigma_rad > limit_rad, "{heading_sigma_rad}");
            assert!(
                (20.0..40.0).contains(&heading_sigma_rad.to_degrees()),
                "{heading_sigma_rad}"
            );
        }
        other => panic!("expected a GyroTooCoarse refusal, got {other:?}"),
    }
}

/// Heading from the (truth) GNSS velocity once the car moves, with a seeded velocity noise:
/// within 3 sigma of the truth yaw through both turns; refused while it stands still.
#[test]
fn heading_from_gnss_velocity_once_moving() {
    let Some(tp) = car("truth.csv") else { return };
    let truth = read_truth(&tp);
    let cfg = AlignConfig::default();
    let sigma_v_m_s = 0.05;
    // A small deterministic noise source (xorshift, Box-Muller), seed fixed.
    let mut state = 0x2545_f491_4f6c_dd1du64;
    let mut uniform = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    let mut gauss = move || {
        let (u1, u2) = (uniform().max(1e-300), uniform());
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    };
    let mut checked = 0;
    let mut worst = 0.0f64;
    for t in truth.iter().step_by(25) {
        let v = t.v_ned_m_s;
        let noisy = v + Vector::new(gauss(), gauss(), gauss()) * sigma_v_m_s;
        match heading_from_velocity(&noisy, sigma_v_m_s, &cfg) {
            Ok(h) => {
                let d = (h.yaw_rad - t.euler_rad.2 + std::f64::consts::PI)
                    .rem_euclid(std::f64::consts::TAU)
                    - std::f64::consts::PI;
                worst = worst.max(d.abs() / h.sigma_rad);
                assert!(d.abs() < 4.0 * h.sigma_rad, "t {} s: {d} vs {h:?}", t.t_s);
                checked += 1;
            }
            Err(AlignError::HeadingRefused(HeadingRefusal::TooSlow { speed_m_s, .. })) => {
                assert!(speed_m_s < cfg.min_gnss_speed_m_s + 0.5, "t {} s", t.t_s)
            }
            Err(e) => panic!("t {} s: {e}", t.t_s),
        }
    }
    eprintln!("heading from velocity: {checked} epochs, worst {worst:.2} sigma");
    assert!(checked > 400, "{checked}");
    // Standing still (t = 5 s): refused.
    let e = heading_from_velocity(&truth[500].v_ned_m_s, sigma_v_m_s, &cfg).unwrap_err();
    assert!(e.to_string().contains("below"), "{e}");
}
