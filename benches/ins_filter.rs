//! Speed of the error-state GNSS/INS EKF (17 states): one tight update with 12 satellites
//! (pseudorange and range rate each, 24 gated scalar updates and the closed-loop feedback),
//! and one IMU propagation step (bias correction, strapdown, covariance `Phi P Phi^T + Q`).
//! Synthetic inputs: a static IMU at 35.7 N and 12 satellites at GPS distances whose
//! measurements agree with the filter's state (every one passes the NIS gate).
//! Run: `cargo bench --bench ins_filter -- --measurement-time 3 --warm-up-time 1`.

use criterion::{black_box, criterion_group, criterion_main, BatchSize, Criterion};
use gnssrx::deep::{Ekf, EkfConfig, EkfInit, InitialUncertainty, SatMeasurement};
use gnssrx::frames::{
    enu_rotation, rotate_earth, Lla, Position, Rotation, Vector, OMEGA_EARTH_RAD_S,
};
use gnssrx::inertial::imu::{ImuGrade, ImuSample};
use gnssrx::inertial::strapdown::{normal_gravity_ecef, NavState};
use gnssrx::navdata::SatState;
use gnssrx::units::SPEED_OF_LIGHT_M_S;
use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};

const DT_S: f64 = 0.01;

/// A level, north-facing, static IMU and the sample it measures.
fn static_start() -> (NavState, ImuSample) {
    let lla = Lla::from_deg(35.68, 139.77, 10.0);
    let r = enu_rotation(&lla);
    let c_n_e = Matrix3::from_columns(&[
        r.row(1).transpose(),
        r.row(0).transpose(),
        -r.row(2).transpose(),
    ]);
    let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(c_n_e));
    let p = lla.to_ecef();
    let f_b = -(q.inverse() * normal_gravity_ecef(&p));
    let w_b = q.inverse() * Vector3::new(0.0, 0.0, OMEGA_EARTH_RAD_S);
    let nav = NavState {
        t_s: 0.0,
        position: p,
        velocity_m_s: Vector::zero(),
        attitude: Rotation::from_quaternion(q),
    };
    let sample = ImuSample {
        t_s: DT_S,
        dt_s: DT_S,
        delta_velocity_m_s: (f_b * DT_S).into(),
        delta_angle_rad: (w_b * DT_S).into(),
    };
    (nav, sample)
}

fn filter(nav: NavState) -> Ekf {
    let cfg = EkfConfig {
        lever_arm_body_m: [0.5, 0.0, -1.0],
        ..EkfConfig::new(ImuGrade::Tactical.errors())
    };
    let init = EkfInit {
        nav,
        clock_bias_m: 1000.0,
        clock_drift_m_s: 10.0,
        sigma: InitialUncertainty {
            position_m: 2.0,
            velocity_m_s: 0.1,
            attitude_ned_rad: [0.01, 0.01, 0.05],
            clock_bias_m: 10.0,
            clock_drift_m_s: 0.5,
        },
    };
    Ekf::new(cfg, &init).expect("valid configuration")
}

/// Twelve satellites around the sky whose pseudoranges and range rates match the filter's
/// antenna position (static, so the range rate is the satellite's along the line of sight).
fn twelve_satellites(ekf: &Ekf) -> Vec<SatMeasurement> {
    let nav = ekf.nav_state();
    let rx = nav.position.xyz_m + nav.attitude.quaternion() * Vector3::new(0.5, 0.0, -1.0);
    let r_enu = enu_rotation(&nav.position.to_lla());
    let (clock_m, drift_m_s) = ekf.clock();
    (0..12)
        .map(|i| {
            let az = (i as f64 * 30.0).to_radians();
            let el = (15.0 + 6.0 * i as f64).to_radians();
            let u = r_enu.transpose()
                * Vector3::new(el.cos() * az.sin(), el.cos() * az.cos(), el.sin());
            let ou = rx.dot(&u);
            let rho = -ou + (ou * ou - rx.norm_squared() + 26_560_000.0f64.powi(2)).sqrt();
            let pos = rx + rho * u;
            let vel = 3000.0 * pos.cross(&Vector3::z()).normalize();
            let mut tau = rho / SPEED_OF_LIGHT_M_S;
            for _ in 0..3 {
                let rotated = rotate_earth(&Position::from_vec(pos), tau).xyz_m;
                tau = (rotated - rx).norm() / SPEED_OF_LIGHT_M_S;
            }
            let rotated = rotate_earth(&Position::from_vec(pos), tau).xyz_m;
            let rot_vel = rotate_earth(&Position::from_vec(vel), tau).xyz_m;
            let los = (rotated - rx).normalize();
            SatMeasurement {
                sat: SatState {
                    position: Position::from_vec(pos),
                    velocity_m_s: Vector::from_vec(vel),
                    clock_bias_s: 0.0,
                    clock_drift_s_s: 0.0,
                },
                pseudorange_m: tau * SPEED_OF_LIGHT_M_S + clock_m,
                pseudorange_sigma_m: 2.0,
                range_rate_m_s: Some(los.dot(&rot_vel) + drift_m_s),
                range_rate_sigma_m_s: 0.05,
            }
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let (nav, sample) = static_start();
    let mut ekf = filter(nav);
    for _ in 0..100 {
        ekf.propagate(&sample).expect("valid sample");
    }
    let meas = twelve_satellites(&ekf);
    let check = ekf.clone().update_tight(&meas).expect("valid measurements");
    assert_eq!(check.accepted, 24, "{check:?}");
    c.bench_function("ekf_tight_update_12_sats", |b| {
        b.iter_batched(
            || ekf.clone(),
            |mut e| e.update_tight(black_box(&meas)).map(|s| s.accepted),
            BatchSize::SmallInput,
        )
    });
    c.bench_function("ekf_propagate_one_imu_sample", |b| {
        // A fresh copy each time: without updates the covariance would grow without bound.
        b.iter_batched(
            || ekf.clone(),
            |mut e| e.propagate(black_box(&sample)).map(|_| e.clock().0),
            BatchSize::SmallInput,
        )
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
