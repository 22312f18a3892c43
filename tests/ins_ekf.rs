//! The error-state GNSS/INS EKF (`gnssrx::deep`) on an independent car trajectory: the 120 s
//! gnss-ins-sim drive of `../shared/testdata/ins/car` (IMU rows are mean rates over
//! `[t_k, t_k + 0.01 s)`, body axes FRD; truth at 100 Hz; see `ins/README.md` there).
//!
//! (a) loose coupling with 1 Hz position/velocity fixes made from truth plus seeded Gaussian
//!     noise, the mid-accuracy IMU and a 3 deg initial heading error;
//! (b) tight coupling with pseudoranges and range rates synthesised here for seven satellites
//!     (straight-line ECEF motion at GPS distances, exact light-time solution with the Earth's
//!     rotation, satellite and receiver clocks, noise): (b1) a 10 s outage of every satellite
//!     at 20 m/s through the first turn, mid-accuracy and tactical IMUs; (b2) three satellites
//!     only for 30 s, against a loose filter that gets no fixes meanwhile.
//!
//! Every random draw is seeded. Run: `cargo test --test ins_ekf -- --nocapture` (numbers on
//! stderr).

use gnssrx::deep::{
    nav_error, Ekf, EkfConfig, EkfInit, InitialUncertainty, LooseFix, Oscillator, SatMeasurement,
};
use gnssrx::frames::{enu_rotation, rotate_earth, Body, Ecef, Lla, Position, Rotation, Vector};
use gnssrx::inertial::imu::{ImuErrorConfig, ImuErrorModel, ImuGrade, ImuSample};
use gnssrx::inertial::strapdown::NavState;
use gnssrx::navdata::SatState;
use gnssrx::testkit::shared_testdata;
use gnssrx::units::SPEED_OF_LIGHT_M_S;
use nalgebra::{Matrix3, Rotation3, SVector, UnitQuaternion, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

/// IMU and truth interval, s.
const DT_S: f64 = 0.01;
/// Truth rows per GNSS epoch (1 Hz).
const EPOCH_ROWS: usize = 100;
/// IMU to antenna, body axes FRD, m.
const LEVER_ARM_M: [f64; 3] = [0.8, -0.3, -1.4];
/// Loose fixes: 1-sigma per ECEF axis.
const FIX_SIGMA_M: f64 = 2.0;
const FIX_SIGMA_M_S: f64 = 0.1;
/// Tight measurements: 1-sigma.
const PSEUDORANGE_SIGMA_M: f64 = 2.0;
const RANGE_RATE_SIGMA_M_S: f64 = 0.05;
/// Initial heading error, deg, and the prior's 1-sigma of heading, deg.
const YAW_ERROR_DEG: f64 = 3.0;
const YAW_SIGMA_DEG: f64 = 3.0;

/// Budgets.
const MAX_TACTICAL_OUTAGE_ERROR_M: f64 = 2.0;
const MAX_THREE_SAT_HORIZONTAL_M: f64 = 10.0;
const MAX_ATTITUDE_RMS_AFTER_TURNS_DEG: f64 = 0.3;
const MAX_FINAL_YAW_ERROR_DEG: f64 = 0.3;
const MIN_NEES_FRACTION: f64 = 0.90;

struct Truth {
    lla: Lla,
    pos: Vector3<f64>,
    vel: Vector3<f64>,
    /// Roll, pitch, yaw (ZYX, NED to body), rad.
    rpy: [f64; 3],
}

fn parse_csv(path: &std::path::Path, columns: usize) -> Vec<Vec<f64>> {
    let text = std::fs::read_to_string(path)
        .unwrap_or_else(|e| panic!("{}: cannot read ({e})", path.display()));
    let mut rows = Vec::new();
    for (i, line) in text.lines().enumerate().skip(1) {
        if line.trim().is_empty() {
            continue;
        }
        let row: Vec<f64> = line
            .split(',')
            .map(|f| {
                f.trim().parse::<f64>().unwrap_or_else(|e| {
                    panic!(
                        "{} line {}: `{f}` is not a number ({e})",
                        path.display(),
                        i + 1
                    )
                })
            })
            .collect();
        assert_eq!(
            row.len(),
            columns,
            "{} line {}: expected {columns} columns",
            path.display(),
            i + 1
        );
        rows.push(row);
    }
    rows
}

/// The IMU file as samples: row k (mean over [t_k, t_k + dt)) is the interval ending t_k + dt.
fn read_imu(name: &str) -> Option<Vec<ImuSample>> {
    let path = shared_testdata(&format!("ins/car/{name}"))?;
    Some(
        parse_csv(&path, 7)
            .iter()
            .map(|r| ImuSample {
                t_s: r[0] + DT_S,
                dt_s: DT_S,
                delta_velocity_m_s: [r[1] * DT_S, r[2] * DT_S, r[3] * DT_S],
                delta_angle_rad: [r[4] * DT_S, r[5] * DT_S, r[6] * DT_S],
            })
            .collect(),
    )
}

fn read_truth() -> Option<Vec<Truth>> {
    let path = shared_testdata("ins/car/truth.csv")?;
    Some(
        parse_csv(&path, 16)
            .iter()
            .map(|r| Truth {
                lla: Lla::from_deg(r[1], r[2], r[3]),
                pos: Vector3::new(r[4], r[5], r[6]),
                vel: Vector3::new(r[13], r[14], r[15]),
                rpy: [r[10].to_radians(), r[11].to_radians(), r[12].to_radians()],
            })
            .collect(),
    )
}

/// Rotation NED -> ECEF at `lla`.
fn c_n_e(lla: &Lla) -> Matrix3<f64> {
    lla.ned_to_ecef_matrix()
}

fn quat(m: &Matrix3<f64>) -> UnitQuaternion<f64> {
    UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(*m))
}

fn truth_nav(t: &Truth) -> NavState {
    let [roll, pitch, yaw] = t.rpy;
    NavState {
        t_s: 0.0,
        position: Position::from_vec(t.pos),
        velocity_m_s: Vector::from_vec(t.vel),
        attitude: Rotation::from_quaternion(
            quat(&c_n_e(&t.lla)) * UnitQuaternion::from_euler_angles(roll, pitch, yaw),
        ),
    }
}

/// The antenna's true position at row `j`.
fn antenna(truth: &[Truth], j: usize) -> Vector3<f64> {
    let nav = truth_nav(&truth[j]);
    nav.position.xyz_m + nav.attitude.quaternion() * Vector3::from(LEVER_ARM_M)
}

/// The antenna's true velocity at row `j` (central difference of its positions).
fn antenna_velocity(truth: &[Truth], j: usize) -> Vector3<f64> {
    (antenna(truth, j + 1) - antenna(truth, j - 1)) / (2.0 * DT_S)
}

fn gauss(rng: &mut ChaCha8Rng) -> f64 {
    StandardNormal.sample(rng)
}

fn gauss3(rng: &mut ChaCha8Rng, sigma: f64) -> Vector3<f64> {
    Vector3::new(gauss(rng), gauss(rng), gauss(rng)) * sigma
}

/// The simulator's "mid-accuracy" grade as documented in `ins/README.md`.
fn mid_accuracy() -> ImuErrorConfig {
    ImuErrorConfig {
        gyro_arw_deg_rt_h: 0.25,
        gyro_bias_instability_deg_h: 3.5,
        gyro_bias_corr_time_s: 100.0,
        accel_vrw_m_s_rt_h: 0.03,
        accel_bias_instability_ug: 5e-5 / 9.806_65 * 1e6,
        accel_bias_corr_time_s: 100.0,
        ..ImuGrade::Ideal.errors()
    }
}

/// The tactical grade applied to the ideal IMU file (seeded).
fn tactical_samples(ideal: &[ImuSample]) -> Vec<ImuSample> {
    let mut model = ImuErrorModel::new(&ImuGrade::Tactical.errors(), 20_240_613).unwrap();
    ideal.iter().map(|s| model.corrupt(s)).collect()
}

const CLOCK0_M: f64 = 30_000.0;
const DRIFT0_M_S: f64 = 40.0;

/// Initial state: truth plus errors drawn from the prior (position, velocity, roll/pitch)
/// and a fixed heading error; the clock slightly off.
fn init(truth: &Truth, rng: &mut ChaCha8Rng) -> EkfInit {
    let sigma = InitialUncertainty {
        position_m: 2.0,
        velocity_m_s: 0.1,
        attitude_ned_rad: [
            0.5f64.to_radians(),
            0.5f64.to_radians(),
            YAW_SIGMA_DEG.to_radians(),
        ],
        clock_bias_m: 10.0,
        clock_drift_m_s: 0.5,
    };
    let mut nav = truth_nav(truth);
    nav.position = Position::from_vec(nav.position.xyz_m + gauss3(rng, sigma.position_m));
    nav.velocity_m_s = Vector::from_vec(nav.velocity_m_s.xyz + gauss3(rng, sigma.velocity_m_s));
    let dpsi_ned = Vector3::new(
        gauss(rng) * sigma.attitude_ned_rad[0],
        gauss(rng) * sigma.attitude_ned_rad[1],
        YAW_ERROR_DEG.to_radians(),
    );
    nav.attitude = Rotation::from_quaternion(
        UnitQuaternion::from_scaled_axis(c_n_e(&truth.lla) * dpsi_ned) * nav.attitude.quaternion(),
    );
    EkfInit {
        nav,
        clock_bias_m: CLOCK0_M + gauss(rng) * sigma.clock_bias_m,
        clock_drift_m_s: DRIFT0_M_S + gauss(rng) * sigma.clock_drift_m_s,
        sigma,
    }
}

fn config(imu: ImuErrorConfig) -> EkfConfig {
    EkfConfig {
        lever_arm_body_m: LEVER_ARM_M,
        ..EkfConfig::new(imu)
    }
}

/// What was seen at one 1 Hz epoch.
struct Epoch {
    t_s: f64,
    /// Navigation error before and after the epoch's update (position, velocity, attitude).
    pre: SVector<f64, 9>,
    post: SVector<f64, 9>,
    /// Position covariance before the update, m^2.
    p_pre: Matrix3<f64>,
    /// NEES of the nine navigation states after the update.
    nees: f64,
    /// Heading error after the update (estimate minus truth), deg.
    yaw_err_deg: f64,
    /// Whether the epoch had an update.
    updated: bool,
}

fn yaw_of(att: &Rotation<Body, Ecef>, lla: &Lla) -> f64 {
    let c_b_n = c_n_e(lla).transpose() * att.matrix();
    c_b_n[(1, 0)].atan2(c_b_n[(0, 0)])
}

fn wrap_deg(x: f64) -> f64 {
    (x + 180.0).rem_euclid(360.0) - 180.0
}

/// Propagate through the file; at every whole second call `update` (which says whether it
/// updated) and record the errors against truth.
fn run(
    ekf: &mut Ekf,
    imu: &[ImuSample],
    truth: &[Truth],
    mut update: impl FnMut(&mut Ekf, usize) -> bool,
) -> Vec<Epoch> {
    let mut out = Vec::new();
    // The last epoch leaves one truth row for the antenna velocity's central difference.
    let rows = imu.len().min(truth.len() - 2);
    for (k, sample) in imu.iter().enumerate().take(rows) {
        ekf.propagate(sample).expect("valid IMU sample");
        let j = k + 1;
        if j % EPOCH_ROWS != 0 {
            continue;
        }
        let tn = truth_nav(&truth[j]);
        let pre = nav_error(ekf.nav_state(), &tn);
        let p_pre = ekf.covariance().fixed_view::<3, 3>(0, 0).into_owned();
        let updated = update(ekf, j);
        let post = nav_error(ekf.nav_state(), &tn);
        let nees = ekf.nees(&tn).expect("positive-definite covariance");
        let yaw_err_deg = wrap_deg(
            (yaw_of(&ekf.nav_state().attitude, &truth[j].lla) - truth[j].rpy[2]).to_degrees(),
        );
        out.push(Epoch {
            t_s: j as f64 * DT_S,
            pre,
            post,
            p_pre,
            nees,
            yaw_err_deg,
            updated,
        });
    }
    out
}

/// A loose fix of the antenna at row `j` from truth plus noise; returns the position noise.
fn loose_fix(truth: &[Truth], j: usize, rng: &mut ChaCha8Rng) -> (LooseFix, Vector3<f64>) {
    let noise = gauss3(rng, FIX_SIGMA_M);
    let vel = antenna_velocity(truth, j) + gauss3(rng, FIX_SIGMA_M_S);
    (
        LooseFix {
            position: Position::from_vec(antenna(truth, j) + noise),
            position_cov_m2: Matrix3::identity() * FIX_SIGMA_M.powi(2),
            velocity: Some((
                Vector::from_vec(vel),
                Matrix3::identity() * FIX_SIGMA_M_S.powi(2),
            )),
        },
        noise,
    )
}

fn rms(values: impl Iterator<Item = f64>) -> f64 {
    let (mut s, mut n) = (0.0, 0usize);
    for v in values {
        s += v * v;
        n += 1;
    }
    (s / n.max(1) as f64).sqrt()
}

/// Horizontal (east, north) part of an ECEF vector at `lla`, and of a covariance.
fn horizontal(lla: &Lla, v: &Vector3<f64>) -> f64 {
    let e = enu_rotation(lla) * v;
    e.x.hypot(e.y)
}

fn horizontal_sigma(lla: &Lla, p: &Matrix3<f64>) -> f64 {
    let r = enu_rotation(lla);
    let pe = r * p * r.transpose();
    (pe[(0, 0)] + pe[(1, 1)]).sqrt()
}

#[test]
fn loose_mid_accuracy_car() {
    let (Some(imu), Some(truth)) = (read_imu("imu_mid_accuracy.csv"), read_truth()) else {
        return;
    };
    let mut rng = ChaCha8Rng::seed_from_u64(13);
    let mut ekf = Ekf::new(config(mid_accuracy()), &init(&truth[0], &mut rng)).unwrap();
    let mut fix_noise = Vec::new();
    let epochs = run(&mut ekf, &imu, &truth, |ekf, j| {
        let (fix, noise) = loose_fix(&truth, j, &mut rng);
        fix_noise.push(noise);
        ekf.update_loose(&fix).expect("valid fix");
        true
    });
    let counts = ekf.gate_counts();

    let pos_rms = rms(epochs.iter().map(|e| e.post.fixed_rows::<3>(0).norm()));
    let fix_rms = rms(fix_noise.iter().map(|n| n.norm()));
    let after_turns = |e: &&Epoch| e.t_s >= 60.0;
    let att_rms_deg = rms(epochs
        .iter()
        .filter(after_turns)
        .map(|e| e.post.fixed_rows::<3>(6).norm().to_degrees()));
    let yaw_at = |t: f64| {
        epochs
            .iter()
            .find(|e| (e.t_s - t).abs() < 1e-6)
            .map(|e| e.yaw_err_deg)
            .expect("epoch")
    };
    let lo = gnssrx::special::chi2_inverse_survival(0.975, 9.0);
    let hi = gnssrx::special::chi2_inverse_survival(0.025, 9.0);
    let inside = epochs
        .iter()
        .filter(|e| (lo..=hi).contains(&e.nees))
        .count();
    let nees_fraction = inside as f64 / epochs.len() as f64;
    let final_yaw = yaw_at(119.0);
    eprintln!(
        "loose: {} epochs, position 3-D RMS {pos_rms:.3} m (fixes {fix_rms:.3} m), attitude RMS \
         after 60 s {att_rms_deg:.4} deg; yaw error at 10/20/30/45/65/119 s: {:.3} {:.3} {:.3} \
         {:.3} {:.3} {final_yaw:.3} deg; NEES in [{lo:.2}, {hi:.2}] at {:.1} % of epochs; gate \
         {} accepted, {} rejected",
        epochs.len(),
        yaw_at(10.0),
        yaw_at(20.0),
        yaw_at(30.0),
        yaw_at(45.0),
        yaw_at(65.0),
        100.0 * nees_fraction,
        counts.accepted,
        counts.rejected,
    );
    assert!(
        pos_rms < fix_rms,
        "position RMS {pos_rms} m not below the fixes' {fix_rms} m"
    );
    assert!(
        att_rms_deg < MAX_ATTITUDE_RMS_AFTER_TURNS_DEG,
        "attitude RMS after the turns {att_rms_deg} deg"
    );
    // Heading is unobservable while static (the error stays), then converges through the
    // acceleration and the turns.
    assert!(
        (yaw_at(10.0) - YAW_ERROR_DEG).abs() < 0.5,
        "{}",
        yaw_at(10.0)
    );
    assert!(yaw_at(65.0).abs() < yaw_at(10.0).abs() / 5.0);
    assert!(
        final_yaw.abs() < MAX_FINAL_YAW_ERROR_DEG,
        "final yaw error {final_yaw} deg"
    );
    assert!(
        nees_fraction >= MIN_NEES_FRACTION,
        "NEES within the 95 % bounds at only {:.1} % of epochs",
        100.0 * nees_fraction
    );
    assert!(counts.rejected <= 2, "{counts:?}");
}

/// A satellite in straight-line ECEF motion (plausible GPS distance, speed and clock).
struct Sat {
    p0: Vector3<f64>,
    v: Vector3<f64>,
    clock_s: f64,
    drift_s_s: f64,
}

/// Azimuth, elevation (deg) of the seven satellites seen from the start point; the three of
/// the reduced set come first.
const SKY: [(f64, f64); 7] = [
    (45.0, 35.0),
    (170.0, 25.0),
    (290.0, 30.0),
    (0.0, 80.0),
    (120.0, 55.0),
    (230.0, 45.0),
    (330.0, 60.0),
];

fn sky(origin: &Truth) -> Vec<Sat> {
    let r_enu = enu_rotation(&origin.lla);
    let o = origin.pos;
    SKY.iter()
        .enumerate()
        .map(|(i, &(az, el))| {
            let (az, el) = (f64::to_radians(az), f64::to_radians(el));
            let u = r_enu.transpose()
                * Vector3::new(el.cos() * az.sin(), el.cos() * az.cos(), el.sin());
            let radius = 26_560_000.0;
            let ou = o.dot(&u);
            let rho = -ou + (ou * ou - o.norm_squared() + radius * radius).sqrt();
            let p0 = o + rho * u;
            let axis = Vector3::new((i as f64).cos(), (i as f64).sin(), 1.5).normalize();
            Sat {
                p0,
                v: 3000.0 * p0.cross(&axis).normalize(),
                clock_s: (i as f64 - 3.0) * 1e-4,
                drift_s_s: (i as f64 - 3.0) * 1e-11,
            }
        })
        .collect()
}

/// The light-time solution: signal received at `t_s` by an antenna at `rx`; returns the
/// geometric range c*tau and the transmit time.
fn light_time(sat: &Sat, t_s: f64, rx: &Vector3<f64>) -> (f64, f64) {
    let mut tau = 0.07;
    for _ in 0..6 {
        let ps = sat.p0 + sat.v * (t_s - tau);
        let rotated = rotate_earth(&Position::from_vec(ps), tau).xyz_m;
        tau = (rotated - rx).norm() / SPEED_OF_LIGHT_M_S;
    }
    (tau * SPEED_OF_LIGHT_M_S, t_s - tau)
}

/// The receiver clock (bias m, drift m/s) at every truth row: the two-state TCXO model the
/// filter assumes, seeded.
fn receiver_clock(rows: usize) -> Vec<(f64, f64)> {
    let q = Oscillator::default().process_noise(DT_S);
    let l = q.cholesky().expect("positive-definite clock noise").l();
    let mut rng = ChaCha8Rng::seed_from_u64(99);
    let (mut b, mut d) = (CLOCK0_M, DRIFT0_M_S);
    (0..rows)
        .map(|_| {
            let out = (b, d);
            let w = l * nalgebra::Vector2::new(gauss(&mut rng), gauss(&mut rng));
            b += d * DT_S + w.x;
            d += w.y;
            out
        })
        .collect()
}

/// Pseudorange and range rate of each of the first `n` satellites at row `j`.
fn measurements(
    truth: &[Truth],
    sats: &[Sat],
    clock: &[(f64, f64)],
    j: usize,
    n: usize,
    rng: &mut ChaCha8Rng,
) -> Vec<SatMeasurement> {
    let t = j as f64 * DT_S;
    let rx = antenna(truth, j);
    let (b, d) = clock[j];
    sats.iter()
        .take(n)
        .map(|s| {
            let (range, t_tx) = light_time(s, t, &rx);
            let ahead = light_time(s, t + DT_S, &antenna(truth, j + 1)).0;
            let behind = light_time(s, t - DT_S, &antenna(truth, j - 1)).0;
            let rate = (ahead - behind) / (2.0 * DT_S);
            SatMeasurement {
                sat: SatState {
                    position: Position::from_vec(s.p0 + s.v * t_tx),
                    velocity_m_s: Vector::from_vec(s.v),
                    clock_bias_s: s.clock_s + s.drift_s_s * t_tx,
                    clock_drift_s_s: s.drift_s_s,
                },
                pseudorange_m: range + b - SPEED_OF_LIGHT_M_S * (s.clock_s + s.drift_s_s * t_tx)
                    + PSEUDORANGE_SIGMA_M * gauss(rng),
                pseudorange_sigma_m: PSEUDORANGE_SIGMA_M,
                range_rate_m_s: Some(
                    rate + d - SPEED_OF_LIGHT_M_S * s.drift_s_s + RANGE_RATE_SIGMA_M_S * gauss(rng),
                ),
                range_rate_sigma_m_s: RANGE_RATE_SIGMA_M_S,
            }
        })
        .collect()
}

/// A tight run; `sats_at(t)` gives how many satellites are visible at epoch `t` (0: none).
fn tight_run(
    imu: &[ImuSample],
    imu_cfg: ImuErrorConfig,
    truth: &[Truth],
    sats_at: impl Fn(f64) -> usize,
) -> (Vec<Epoch>, Ekf) {
    let sats = sky(&truth[0]);
    let clock = receiver_clock(truth.len());
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    let mut ekf = Ekf::new(config(imu_cfg), &init(&truth[0], &mut rng)).unwrap();
    let epochs = run(&mut ekf, imu, truth, |ekf, j| {
        let n = sats_at(j as f64 * DT_S);
        if n == 0 {
            return false;
        }
        let m = measurements(truth, &sats, &clock, j, n, &mut rng);
        let s = ekf.update_tight(&m).expect("valid measurements");
        assert_eq!(s.accepted + s.rejected, 2 * n);
        true
    });
    (epochs, ekf)
}

/// A loose run with fixes at the epochs where `fix_at(t)` holds.
fn loose_run(
    imu: &[ImuSample],
    imu_cfg: ImuErrorConfig,
    truth: &[Truth],
    fix_at: impl Fn(f64) -> bool,
) -> Vec<Epoch> {
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    let mut ekf = Ekf::new(config(imu_cfg), &init(&truth[0], &mut rng)).unwrap();
    run(&mut ekf, imu, truth, |ekf, j| {
        if !fix_at(j as f64 * DT_S) {
            return false;
        }
        ekf.update_loose(&loose_fix(truth, j, &mut rng).0)
            .expect("valid fix");
        true
    })
}

fn epoch_at(epochs: &[Epoch], t: f64) -> &Epoch {
    epochs
        .iter()
        .find(|e| (e.t_s - t).abs() < 1e-6)
        .expect("an epoch at that time")
}

/// (b1) Every satellite lost for 10 s at 20 m/s through the first 90 deg turn (30-40 s).
#[test]
fn tight_outage_10s_at_full_speed() {
    let (Some(mid), Some(ideal), Some(truth)) = (
        read_imu("imu_mid_accuracy.csv"),
        read_imu("imu_ideal.csv"),
        read_truth(),
    ) else {
        return;
    };
    let (t0, t1) = (30.0, 40.0);
    let visible = |t: f64| if t > t0 && t < t1 { 0 } else { 7 };
    let tactical = tactical_samples(&ideal);
    for (name, imu, cfg) in [
        ("mid-accuracy", &mid, mid_accuracy()),
        ("tactical", &tactical, ImuGrade::Tactical.errors()),
    ] {
        let (epochs, ekf) = tight_run(imu, cfg, &truth, visible);
        let before = epoch_at(&epochs, t0);
        let end = epoch_at(&epochs, t1);
        assert!(before.updated && end.updated);
        assert!(!epochs.iter().any(|e| e.t_s > t0 && e.t_s < t1 && e.updated));
        let err = end.pre.fixed_rows::<3>(0).norm();
        let sigma = end.p_pre.trace().sqrt();
        let lla = &truth[(t1 / DT_S) as usize].lla;
        let h_err = horizontal(lla, &end.pre.fixed_rows::<3>(0).into_owned());
        let h_sigma = horizontal_sigma(lla, &end.p_pre);
        eprintln!(
            "outage {name}: 3-D error at the end {err:.3} m (filter 1-sigma 3-D {sigma:.3} m), \
             horizontal {h_err:.3} m (1-sigma {h_sigma:.3} m); at the start {:.3} m; after \
             the first fix {:.3} m; gate {:?}",
            before.post.fixed_rows::<3>(0).norm(),
            end.post.fixed_rows::<3>(0).norm(),
            ekf.gate_counts()
        );
        assert!(
            err <= 3.0 * sigma,
            "{name}: outage error {err} m against a predicted 1-sigma of {sigma} m"
        );
        if name == "tactical" {
            assert!(
                err <= MAX_TACTICAL_OUTAGE_ERROR_M,
                "tactical outage error {err} m"
            );
        }
    }
}

/// (b2) Three satellites only for 30 s (60-90 s: braking to 5 m/s and back to 20 m/s): the
/// tight filter keeps updating, a loose filter gets no fix (no four-satellite PVT).
#[test]
fn tight_three_satellites_30s() {
    let (Some(ideal), Some(truth)) = (read_imu("imu_ideal.csv"), read_truth()) else {
        return;
    };
    let (t0, t1) = (60.0, 90.0);
    let tactical = tactical_samples(&ideal);
    let cfg = ImuGrade::Tactical.errors();
    let (tight, ekf) = tight_run(&tactical, cfg, &truth, |t| {
        if t > t0 && t <= t1 {
            3
        } else {
            7
        }
    });
    let loose = loose_run(&tactical, cfg, &truth, |t| !(t > t0 && t <= t1));
    let lla = &truth[(t1 / DT_S) as usize].lla;
    let end = epoch_at(&tight, t1);
    let h_tight = horizontal(lla, &end.pre.fixed_rows::<3>(0).into_owned());
    let end_loose = epoch_at(&loose, t1);
    let h_loose = horizontal(lla, &end_loose.pre.fixed_rows::<3>(0).into_owned());
    let worst_tight = tight
        .iter()
        .filter(|e| e.t_s > t0 && e.t_s <= t1)
        .map(|e| horizontal(lla, &e.pre.fixed_rows::<3>(0).into_owned()))
        .fold(0.0, f64::max);
    eprintln!(
        "three satellites (tactical): horizontal error at the end {h_tight:.3} m (worst in the \
         window {worst_tight:.3} m, filter 1-sigma {:.3} m); loose without fixes {h_loose:.3} m \
         (1-sigma {:.3} m); gate {:?}",
        horizontal_sigma(lla, &end.p_pre),
        horizontal_sigma(lla, &end_loose.p_pre),
        ekf.gate_counts()
    );
    assert!(tight
        .iter()
        .filter(|e| e.t_s > t0 && e.t_s <= t1)
        .all(|e| e.updated));
    assert!(
        h_tight <= MAX_THREE_SAT_HORIZONTAL_M,
        "horizontal error {h_tight} m with three satellites"
    );
    // The three satellites are used: better than coasting on the IMU alone.
    assert!(
        h_tight < 0.5 * h_loose,
        "three-satellite tight {h_tight} m against {h_loose} m without fixes"
    );
}
