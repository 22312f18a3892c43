//! The error-state GNSS/INS extended Kalman filter in the ECEF frame: 35 states, propagated
//! with the strapdown at the IMU rate, corrected in closed loop.
//!
//! Inputs: an [`EkfConfig`] (IMU error model [`ImuErrorConfig`], oscillator h-coefficients,
//! IMU-to-antenna lever arm, NIS gate), an [`EkfInit`] (initial navigation state, receiver
//! clock, 1-sigma uncertainties), then IMU samples ([`Ekf::propagate`]) and GNSS measurements
//! (the loose and tight updates of [`crate::deep::coupling`]).
//! Outputs: the corrected navigation state ([`Ekf::nav_state`]), the estimated sensor biases
//! and receiver clock, the 1-sigma of every state ([`Ekf::sigmas`], [`Ekf::snapshot`]), the
//! counts of accepted and rejected measurements ([`Ekf::gate_counts`]) and the normalised
//! estimation error squared against a truth state ([`Ekf::nees`]).
//! Units: s, m, m/s, rad; accelerometer bias m/s^2, gyro bias rad/s; receiver clock bias in
//! metres (c * dt) and drift in m/s (c * dt/dt).
//!
//! # States (indices [`POS`], [`VEL`], [`ATT`], [`ACCEL_BIAS`], [`GYRO_BIAS`], [`CLOCK_BIAS`],
//! [`CLOCK_DRIFT`], [`GYRO_GAIN`], [`ACCEL_GAIN`])
//! Every inertial error is *estimate minus truth*: position `dr = r^ - r`, velocity
//! `dv = v^ - v` (ECEF), attitude `dpsi` with `C^_b^e = (I + [dpsi x]) C_b^e` (small angle,
//! resolved in ECEF), accelerometer and gyro bias errors `db = b^ - b`. The two clock states are
//! totals, not errors: receiver clock bias (m) and drift (m/s). The gain errors are the
//! sensors' scale-factor and misalignment matrices `M` of [`crate::inertial::imu`]
//! (`measured = (I + M) true + b`), nine entries per triad in row-major order, `dM = M^ - M`:
//! an automotive MEMS gyro with 2 mrad of cross-coupling turns a 0.3 rad/s turn into 0.6
//! mrad/s of roll and pitch rate, more than its bias, and a filter without these states is
//! confident of an attitude its sensors do not give.
//!
//! # System model (Groves 2nd ed. sec. 14.2.3, eqs. 14.48-14.50, with the sign conventions
//! above)
//! - `d(dr)/dt = dv`;
//! - `d(dv)/dt = -[(C^ f^) x] dpsi - 2 Omega_ie dv + G dr - C^ db_a`, with the gravitation
//!   gradient of a point mass `G = mu/|r|^3 (3 u u^T - I)` (Groves keeps its vertical part
//!   `2 g / r_eS u u^T`; the horizontal part adds the Schuler terms);
//! - `d(dpsi)/dt = -Omega_ie dpsi - C^ db_g - C^ dM_g w`, with `w` the body angular rate;
//! - the velocity equation also gains `- C^ dM_a f` (`f` the body specific force);
//! - biases: first-order Gauss-Markov, `d(db)/dt = -db / tau + w` with `tau` the configured
//!   correlation time and steady-state sigma the bias instability;
//! - gain errors: random constants (initial sigma: the scale factor on the diagonal, the
//!   misalignment off it);
//! - clock: `d(bias)/dt = drift`, both driven by the oscillator noise.
//!
//! The transition matrix is `Phi = I + F T + (F T)^2 / 2` over the covariance interval `T` (one
//! IMU sample by default, or every [`EkfConfig::covariance_interval_samples`] samples, with the
//! mean specific force of the interval).
//!
//! # Process noise (Groves sec. 14.2.6, first order in `T`)
//! Attitude `ARW^2 T`, velocity `VRW^2 T` per axis (ARW in rad/sqrt(s), VRW in m/s/sqrt(s));
//! biases `sigma_BI^2 (1 - exp(-2 T / tau))`; the configuration has no rate random walk field,
//! so none is added. Clock (Brown & Hwang 4th ed. sec. 9.3, eq. 9.3.9 with `S_f = h0 / 2` and
//! `S_g = 2 pi^2 h_-2`, times c^2): `Q11 = c^2 (S_f T + S_g T^3/3)`, `Q12 = c^2 S_g T^2/2`,
//! `Q22 = c^2 S_g T`.
//!
//! # Closed loop (Groves sec. 14.1.1)
//! Every IMU sample is corrected with the current bias and gain estimates before the strapdown
//! (`(I - M^) (measured - b^ dt)`, first order in `M`); after
//! each measurement update the position, velocity and attitude errors are removed from the
//! strapdown state ([`Strapdown::set_state`]), the bias and gain errors from their estimates,
//! and every inertial error state is reset to zero (the covariance is kept).
//!
//! The per-sample path allocates nothing: fixed-size nalgebra matrices (`SMatrix<f64, 35, 35>`).
//!
//! References: P. D. Groves, *Principles of GNSS, Inertial, and Multisensor Integrated
//! Navigation Systems*, 2nd ed., Artech House 2013, ch. 14; R. G. Brown, P. Y. C. Hwang,
//! *Introduction to Random Signals and Applied Kalman Filtering*, 4th ed., Wiley 2012, sec. 9.3
//! and Table 9.1 (oscillator h-coefficients); Y. Bar-Shalom, X. R. Li, T. Kirubarajan,
//! *Estimation with Applications to Tracking and Navigation*, Wiley 2001, sec. 5.4 (NIS, NEES).

pub use super::oscillator::Oscillator;
use crate::frames::{Position, Rotation, Vector, GM_EARTH_M3_S2, OMEGA_EARTH_RAD_S};
use crate::inertial::imu::{ImuErrorConfig, ImuSample};
use crate::inertial::strapdown::{NavState, Strapdown};
use nalgebra::{Matrix3, SMatrix, SVector, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

/// Number of filter states.
pub const N_STATES: usize = 35;
/// The filter state vector.
pub type StateVector = SVector<f64, N_STATES>;
/// The filter covariance.
pub type Covariance = SMatrix<f64, N_STATES, N_STATES>;

/// First index of the position error (3 states, m).
pub const POS: usize = 0;
/// First index of the velocity error (3 states, m/s).
pub const VEL: usize = 3;
/// First index of the attitude error (3 states, rad, ECEF axes).
pub const ATT: usize = 6;
/// First index of the accelerometer bias error (3 states, m/s^2, body axes).
pub const ACCEL_BIAS: usize = 9;
/// First index of the gyro bias error (3 states, rad/s, body axes).
pub const GYRO_BIAS: usize = 12;
/// Index of the receiver clock bias (m).
pub const CLOCK_BIAS: usize = 15;
/// Index of the receiver clock drift (m/s).
pub const CLOCK_DRIFT: usize = 16;
/// First index of the gyro gain error `dM_g` (9 states, row-major, dimensionless).
pub const GYRO_GAIN: usize = 17;
/// First index of the accelerometer gain error `dM_a` (9 states, row-major, dimensionless).
pub const ACCEL_GAIN: usize = 26;

/// Names of the states, in index order (with units), for reports.
pub const STATE_NAMES: [&str; N_STATES] = [
    "pos_x_m",
    "pos_y_m",
    "pos_z_m",
    "vel_x_m_s",
    "vel_y_m_s",
    "vel_z_m_s",
    "att_x_rad",
    "att_y_rad",
    "att_z_rad",
    "accel_bias_x_m_s2",
    "accel_bias_y_m_s2",
    "accel_bias_z_m_s2",
    "gyro_bias_x_rad_s",
    "gyro_bias_y_rad_s",
    "gyro_bias_z_rad_s",
    "clock_bias_m",
    "clock_drift_m_s",
    "gyro_gain_xx",
    "gyro_gain_xy",
    "gyro_gain_xz",
    "gyro_gain_yx",
    "gyro_gain_yy",
    "gyro_gain_yz",
    "gyro_gain_zx",
    "gyro_gain_zy",
    "gyro_gain_zz",
    "accel_gain_xx",
    "accel_gain_xy",
    "accel_gain_xz",
    "accel_gain_yx",
    "accel_gain_yy",
    "accel_gain_yz",
    "accel_gain_zx",
    "accel_gain_zy",
    "accel_gain_zz",
];

/// Standard gravity for converting micro-g, m/s^2.
const G0_M_S2: f64 = 9.806_65;
/// Seconds per hour.
const S_PER_H: f64 = 3600.0;
/// Floor of a gain-error variance (1 ppm squared): keeps the covariance positive definite for
/// an ideal IMU model.
const GAIN_VAR_FLOOR: f64 = 1e-12;

/// Filter settings. Defaults: the IMU model must be given; TCXO oscillator, no lever arm, a
/// NIS gate with a false-alarm probability of 1e-4, covariance propagated every IMU sample.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EkfConfig {
    /// The IMU's error model (ARW, VRW, bias instabilities and correlation times, turn-on
    /// biases for the initial bias uncertainty).
    pub imu: ImuErrorConfig,
    /// The receiver oscillator.
    pub oscillator: Oscillator,
    /// Position of the antenna phase centre relative to the IMU, body axes (x fwd, y right,
    /// z down), m.
    pub lever_arm_body_m: [f64; 3],
    /// Probability that a measurement consistent with the filter is rejected by the NIS gate
    /// (chi-square threshold with the measurement's dimension as degrees of freedom).
    pub gate_p_false_alarm: f64,
    /// Propagate the covariance every this many IMU samples (1 = every sample).
    pub covariance_interval_samples: usize,
    /// Averaging time of the receiver's Doppler measurements, s: the oscillator's white
    /// frequency noise over it ([`Oscillator::white_frequency_variance_m2_s2`]) is common to
    /// every range rate of an epoch and is added to the drift's variance before they update
    /// it. Default 1/60 s: a PLL of 15 Hz noise bandwidth averages over about `1 / (4 Bn)`.
    pub frequency_averaging_s: f64,
}

impl EkfConfig {
    /// A configuration for the IMU model `imu` with the other fields at their defaults.
    pub fn new(imu: ImuErrorConfig) -> EkfConfig {
        EkfConfig {
            imu,
            oscillator: Oscillator::default(),
            lever_arm_body_m: [0.0; 3],
            gate_p_false_alarm: 1e-4,
            covariance_interval_samples: 1,
            frequency_averaging_s: 1.0 / 60.0,
        }
    }

    /// Check every field; the error names the field and what was expected.
    pub fn validate(&self) -> Result<(), EkfError> {
        self.imu.validate().map_err(|e| EkfError::InvalidConfig {
            field: "imu",
            reason: e.to_string(),
        })?;
        self.oscillator
            .validate()
            .map_err(|(field, x)| EkfError::InvalidConfig {
                field,
                reason: format!("expected a finite value >= 0, got {x}"),
            })?;
        if !self.lever_arm_body_m.iter().all(|x| x.is_finite()) {
            return Err(EkfError::InvalidConfig {
                field: "lever_arm_body_m",
                reason: format!("expected finite values, got {:?}", self.lever_arm_body_m),
            });
        }
        let p = self.gate_p_false_alarm;
        if !(p > 0.0 && p < 1.0) {
            return Err(EkfError::InvalidConfig {
                field: "gate_p_false_alarm",
                reason: format!("expected a probability in (0, 1), got {p}"),
            });
        }
        let t = self.frequency_averaging_s;
        if !(t.is_finite() && t >= 0.0) {
            return Err(EkfError::InvalidConfig {
                field: "frequency_averaging_s",
                reason: format!("expected a finite time >= 0 s, got {t}"),
            });
        }
        if self.covariance_interval_samples == 0 {
            return Err(EkfError::InvalidConfig {
                field: "covariance_interval_samples",
                reason: "expected at least 1".into(),
            });
        }
        Ok(())
    }
}

/// Initial 1-sigma uncertainties (the bias uncertainties come from the IMU model: turn-on
/// bias and bias instability combined).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InitialUncertainty {
    /// Per ECEF axis, m.
    pub position_m: f64,
    /// Per ECEF axis, m/s.
    pub velocity_m_s: f64,
    /// About the local north, east and down axes (roll-like, pitch-like, heading), rad.
    pub attitude_ned_rad: [f64; 3],
    /// Receiver clock bias, m.
    pub clock_bias_m: f64,
    /// Receiver clock drift, m/s.
    pub clock_drift_m_s: f64,
}

/// Where the filter starts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EkfInit {
    /// The IMU's navigation state.
    pub nav: NavState,
    /// Receiver clock bias, m.
    pub clock_bias_m: f64,
    /// Receiver clock drift, m/s.
    pub clock_drift_m_s: f64,
    pub sigma: InitialUncertainty,
}

/// Why the filter refused an input (the filter state is unchanged when this is returned).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EkfError {
    /// A configuration or initialisation field is out of range.
    #[error("EKF configuration field `{field}`: {reason}")]
    InvalidConfig { field: &'static str, reason: String },
    /// An IMU sample or a measurement is malformed (non-finite, non-positive interval or
    /// sigma).
    #[error("EKF input field `{field}`: {reason}")]
    InvalidInput { field: &'static str, reason: String },
}

/// Counts of measurements accepted and rejected by the NIS gate. A position or velocity fix
/// counts as one measurement each; a pseudorange and a range rate as one each.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct GateCounts {
    pub accepted: usize,
    pub rejected: usize,
}

/// The filter's estimate and its 1-sigma uncertainties.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EkfSnapshot {
    /// The IMU's navigation state (already corrected).
    pub nav: NavState,
    /// Accelerometer bias estimate, body axes, m/s^2.
    pub accel_bias_m_s2: [f64; 3],
    /// Gyro bias estimate, body axes, rad/s.
    pub gyro_bias_rad_s: [f64; 3],
    /// Receiver clock bias, m.
    pub clock_bias_m: f64,
    /// Receiver clock drift, m/s.
    pub clock_drift_m_s: f64,
    /// 1-sigma of each state, in [`STATE_NAMES`] order.
    pub sigma: [f64; N_STATES],
}

/// The outcome of one gated measurement block.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Gate {
    Accepted,
    Rejected,
}

/// The error-state GNSS/INS EKF (see the module documentation).
#[derive(Debug, Clone)]
pub struct Ekf {
    cfg: EkfConfig,
    ins: Strapdown,
    x: StateVector,
    p: Covariance,
    accel_bias_m_s2: Vector3<f64>,
    gyro_bias_rad_s: Vector3<f64>,
    /// Gain-error estimates `M^` of the gyro and accelerometer triads.
    gyro_gain: Matrix3<f64>,
    accel_gain: Matrix3<f64>,
    /// Corrected angular rate of the last sample, body axes, rad/s (lever-arm velocity).
    last_rate_rad_s: Vector3<f64>,
    pending_dt_s: f64,
    pending_dv_m_s: Vector3<f64>,
    pending_dtheta_rad: Vector3<f64>,
    pending_samples: usize,
    gate_1dof: f64,
    gate_3dof: f64,
    counts: GateCounts,
    /// Noise densities in SI: ARW rad/sqrt(s), VRW m/s/sqrt(s).
    arw: f64,
    vrw: f64,
    accel_bi_m_s2: f64,
    gyro_bi_rad_s: f64,
}

/// The skew-symmetric matrix `[a x]` with `[a x] b = a x b`.
pub(crate) fn skew(a: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -a.z, a.y, a.z, 0.0, -a.x, -a.y, a.x, 0.0)
}

fn check_finite(field: &'static str, values: &[f64]) -> Result<(), EkfError> {
    if values.iter().all(|x| x.is_finite()) {
        Ok(())
    } else {
        Err(EkfError::InvalidInput {
            field,
            reason: format!("expected finite values, got {values:?}"),
        })
    }
}

impl Ekf {
    /// A filter with a validated configuration, starting from `init`.
    pub fn new(cfg: EkfConfig, init: &EkfInit) -> Result<Ekf, EkfError> {
        cfg.validate()?;
        let s = &init.sigma;
        for (field, x) in [
            ("sigma.position_m", s.position_m),
            ("sigma.velocity_m_s", s.velocity_m_s),
            ("sigma.attitude_ned_rad[0]", s.attitude_ned_rad[0]),
            ("sigma.attitude_ned_rad[1]", s.attitude_ned_rad[1]),
            ("sigma.attitude_ned_rad[2]", s.attitude_ned_rad[2]),
            ("sigma.clock_bias_m", s.clock_bias_m),
            ("sigma.clock_drift_m_s", s.clock_drift_m_s),
        ] {
            if !(x.is_finite() && x > 0.0) {
                return Err(EkfError::InvalidConfig {
                    field,
                    reason: format!("expected a finite sigma > 0, got {x}"),
                });
            }
        }
        let n = &init.nav;
        check_finite("init.nav.position", &n.position.to_array())?;
        check_finite("init.nav.velocity_m_s", &n.velocity_m_s.to_array())?;
        check_finite(
            "init.nav.attitude",
            n.attitude.quaternion().coords.as_slice(),
        )?;
        check_finite("init.clock", &[init.clock_bias_m, init.clock_drift_m_s])?;

        let imu = &cfg.imu;
        let deg_h = std::f64::consts::PI / 180.0 / S_PER_H;
        let ug = 1e-6 * G0_M_S2;
        let accel_bi = imu.accel_bias_instability_ug * ug;
        let gyro_bi = imu.gyro_bias_instability_deg_h * deg_h;
        let accel_b0 = imu.accel_turn_on_bias_ug * ug;
        let gyro_b0 = imu.gyro_turn_on_bias_deg_h * deg_h;

        let mut p = Covariance::zeros();
        for i in 0..3 {
            p[(POS + i, POS + i)] = s.position_m.powi(2);
            p[(VEL + i, VEL + i)] = s.velocity_m_s.powi(2);
            // A floor keeps the covariance positive definite for an ideal IMU model.
            p[(ACCEL_BIAS + i, ACCEL_BIAS + i)] = (accel_b0.powi(2) + accel_bi.powi(2)).max(1e-12);
            p[(GYRO_BIAS + i, GYRO_BIAS + i)] = (gyro_b0.powi(2) + gyro_bi.powi(2)).max(1e-16);
        }
        for r in 0..3 {
            for c in 0..3 {
                let (g, a) = if r == c {
                    (
                        imu.gyro_scale_factor_ppm * 1e-6,
                        imu.accel_scale_factor_ppm * 1e-6,
                    )
                } else {
                    (
                        imu.gyro_misalignment_mrad * 1e-3,
                        imu.accel_misalignment_mrad * 1e-3,
                    )
                };
                p[(GYRO_GAIN + 3 * r + c, GYRO_GAIN + 3 * r + c)] = (g * g).max(GAIN_VAR_FLOOR);
                p[(ACCEL_GAIN + 3 * r + c, ACCEL_GAIN + 3 * r + c)] = (a * a).max(GAIN_VAR_FLOOR);
            }
        }
        let lla = n.position.to_lla();
        let enu = crate::frames::enu_rotation(&lla);
        let c_n_e = Matrix3::from_columns(&[
            enu.row(1).transpose(),
            enu.row(0).transpose(),
            -enu.row(2).transpose(),
        ]);
        let att_ned = Matrix3::from_diagonal(&Vector3::from(s.attitude_ned_rad.map(|x| x * x)));
        p.fixed_view_mut::<3, 3>(ATT, ATT)
            .copy_from(&(c_n_e * att_ned * c_n_e.transpose()));
        p[(CLOCK_BIAS, CLOCK_BIAS)] = s.clock_bias_m.powi(2);
        p[(CLOCK_DRIFT, CLOCK_DRIFT)] = s.clock_drift_m_s.powi(2);

        let mut x = StateVector::zeros();
        x[CLOCK_BIAS] = init.clock_bias_m;
        x[CLOCK_DRIFT] = init.clock_drift_m_s;
        Ok(Ekf {
            cfg,
            ins: Strapdown::new(init.nav),
            x,
            p,
            accel_bias_m_s2: Vector3::zeros(),
            gyro_bias_rad_s: Vector3::zeros(),
            gyro_gain: Matrix3::zeros(),
            accel_gain: Matrix3::zeros(),
            last_rate_rad_s: Vector3::zeros(),
            pending_dt_s: 0.0,
            pending_dv_m_s: Vector3::zeros(),
            pending_dtheta_rad: Vector3::zeros(),
            pending_samples: 0,
            gate_1dof: crate::special::chi2_inverse_survival(cfg.gate_p_false_alarm, 1.0),
            gate_3dof: crate::special::chi2_inverse_survival(cfg.gate_p_false_alarm, 3.0),
            counts: GateCounts::default(),
            arw: imu.gyro_arw_deg_rt_h.to_radians() / S_PER_H.sqrt(),
            vrw: imu.accel_vrw_m_s_rt_h / S_PER_H.sqrt(),
            accel_bi_m_s2: accel_bi,
            gyro_bi_rad_s: gyro_bi,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &EkfConfig {
        &self.cfg
    }

    /// Integrate one raw IMU sample: bias-corrected (closed loop), through the strapdown; the
    /// covariance follows every [`EkfConfig::covariance_interval_samples`] samples.
    pub fn propagate(&mut self, s: &ImuSample) -> Result<(), EkfError> {
        if !(s.dt_s.is_finite() && s.dt_s > 0.0) {
            return Err(EkfError::InvalidInput {
                field: "imu.dt_s",
                reason: format!("expected a finite interval > 0 s, got {}", s.dt_s),
            });
        }
        check_finite("imu.t_s", &[s.t_s])?;
        check_finite("imu.delta_velocity_m_s", &s.delta_velocity_m_s)?;
        check_finite("imu.delta_angle_rad", &s.delta_angle_rad)?;
        let dv = Vector3::from(s.delta_velocity_m_s) - self.accel_bias_m_s2 * s.dt_s;
        let dv = dv - self.accel_gain * dv;
        let dtheta = Vector3::from(s.delta_angle_rad) - self.gyro_bias_rad_s * s.dt_s;
        let dtheta = dtheta - self.gyro_gain * dtheta;
        self.ins.update(&ImuSample {
            t_s: s.t_s,
            dt_s: s.dt_s,
            delta_velocity_m_s: dv.into(),
            delta_angle_rad: dtheta.into(),
        });
        self.last_rate_rad_s = dtheta / s.dt_s;
        self.pending_dt_s += s.dt_s;
        self.pending_dv_m_s += dv;
        self.pending_dtheta_rad += dtheta;
        self.pending_samples += 1;
        if self.pending_samples >= self.cfg.covariance_interval_samples {
            self.propagate_covariance();
        }
        Ok(())
    }

    /// Bring the covariance (and the clock states) up to the strapdown's time.
    pub(crate) fn propagate_covariance(&mut self) {
        let t = self.pending_dt_s;
        if t <= 0.0 {
            return;
        }
        let nav = *self.ins.state();
        let c = nav.attitude.matrix();
        let f_b = self.pending_dv_m_s / t;
        let w_b = self.pending_dtheta_rad / t;
        let f_e = c * f_b;
        let r = nav.position.xyz_m;
        let rn = r.norm();
        let u = r / rn;
        let gradient =
            GM_EARTH_M3_S2 / rn.powi(3) * (3.0 * u * u.transpose() - Matrix3::identity());
        let omega = skew(&Vector3::new(0.0, 0.0, OMEGA_EARTH_RAD_S));
        let imu = &self.cfg.imu;

        let mut f = Covariance::zeros();
        f.fixed_view_mut::<3, 3>(POS, VEL)
            .copy_from(&Matrix3::identity());
        f.fixed_view_mut::<3, 3>(VEL, POS).copy_from(&gradient);
        f.fixed_view_mut::<3, 3>(VEL, VEL)
            .copy_from(&(-2.0 * omega));
        f.fixed_view_mut::<3, 3>(VEL, ATT).copy_from(&(-skew(&f_e)));
        f.fixed_view_mut::<3, 3>(VEL, ACCEL_BIAS).copy_from(&(-c));
        f.fixed_view_mut::<3, 3>(ATT, ATT).copy_from(&(-omega));
        f.fixed_view_mut::<3, 3>(ATT, GYRO_BIAS).copy_from(&(-c));
        // d(M w)/dM_rc = w_c along body axis r.
        for r in 0..3 {
            for k in 0..3 {
                let (cg, ca) = (-c.column(r) * w_b[k], -c.column(r) * f_b[k]);
                f.fixed_view_mut::<3, 1>(ATT, GYRO_GAIN + 3 * r + k)
                    .copy_from(&cg);
                f.fixed_view_mut::<3, 1>(VEL, ACCEL_GAIN + 3 * r + k)
                    .copy_from(&ca);
            }
        }
        for i in 0..3 {
            f[(ACCEL_BIAS + i, ACCEL_BIAS + i)] = -1.0 / imu.accel_bias_corr_time_s;
            f[(GYRO_BIAS + i, GYRO_BIAS + i)] = -1.0 / imu.gyro_bias_corr_time_s;
        }
        f[(CLOCK_BIAS, CLOCK_DRIFT)] = 1.0;
        let ft = f * t;
        let phi = Covariance::identity() + ft + 0.5 * ft * ft;

        let mut q = Covariance::zeros();
        let qa = 1.0 - (-2.0 * t / imu.accel_bias_corr_time_s).exp();
        let qg = 1.0 - (-2.0 * t / imu.gyro_bias_corr_time_s).exp();
        for i in 0..3 {
            q[(VEL + i, VEL + i)] = self.vrw * self.vrw * t;
            q[(ATT + i, ATT + i)] = self.arw * self.arw * t;
            q[(ACCEL_BIAS + i, ACCEL_BIAS + i)] = self.accel_bi_m_s2.powi(2) * qa;
            q[(GYRO_BIAS + i, GYRO_BIAS + i)] = self.gyro_bi_rad_s.powi(2) * qg;
        }
        q.fixed_view_mut::<2, 2>(CLOCK_BIAS, CLOCK_BIAS)
            .copy_from(&self.cfg.oscillator.process_noise(t));

        self.x = phi * self.x;
        self.p = phi * self.p * phi.transpose() + q;
        self.p = 0.5 * (self.p + self.p.transpose());
        self.pending_dt_s = 0.0;
        self.pending_dv_m_s = Vector3::zeros();
        self.pending_dtheta_rad = Vector3::zeros();
        self.pending_samples = 0;
    }

    /// Apply one gated measurement block of dimension `D`: `y0` is the measurement minus the
    /// prediction made without the states (the model is `y0 = H x + noise`), `r` its noise
    /// covariance, `gate` the chi-square threshold. The state is updated in place; the
    /// inertial corrections are fed back by [`Ekf::close_loop`].
    pub(crate) fn gated_update<const D: usize>(
        &mut self,
        h: &SMatrix<f64, D, N_STATES>,
        y0: &SVector<f64, D>,
        r: &SMatrix<f64, D, D>,
        gate: f64,
    ) -> Gate {
        let innovation = y0 - h * self.x;
        let ph = self.p * h.transpose();
        let s = h * ph + r;
        let Some(s_inv) = s.try_inverse() else {
            self.counts.rejected += 1;
            return Gate::Rejected;
        };
        let nis = (innovation.transpose() * s_inv * innovation)[(0, 0)];
        if !(nis.is_finite() && nis <= gate) {
            self.counts.rejected += 1;
            return Gate::Rejected;
        }
        let k = ph * s_inv;
        self.x += k * innovation;
        self.p -= k * ph.transpose();
        self.p = 0.5 * (self.p + self.p.transpose());
        self.counts.accepted += 1;
        Gate::Accepted
    }

    /// Feed the inertial error estimates back (strapdown state, bias estimates) and reset them
    /// to zero (Groves sec. 14.1.1).
    pub(crate) fn close_loop(&mut self) {
        let mut nav = *self.ins.state();
        let dr = self.x.fixed_rows::<3>(POS).into_owned();
        let dv = self.x.fixed_rows::<3>(VEL).into_owned();
        let dpsi = self.x.fixed_rows::<3>(ATT).into_owned();
        nav.position = Position::from_vec(nav.position.xyz_m - dr);
        nav.velocity_m_s = Vector::from_vec(nav.velocity_m_s.xyz - dv);
        nav.attitude = Rotation::from_quaternion(
            UnitQuaternion::from_scaled_axis(-dpsi) * nav.attitude.quaternion(),
        );
        self.ins.set_state(nav);
        self.accel_bias_m_s2 -= self.x.fixed_rows::<3>(ACCEL_BIAS);
        self.gyro_bias_rad_s -= self.x.fixed_rows::<3>(GYRO_BIAS);
        for r in 0..3 {
            for k in 0..3 {
                self.gyro_gain[(r, k)] -= self.x[GYRO_GAIN + 3 * r + k];
                self.accel_gain[(r, k)] -= self.x[ACCEL_GAIN + 3 * r + k];
            }
        }
        // Every inertial error state; the clock states are totals.
        self.x.fixed_rows_mut::<CLOCK_BIAS>(POS).fill(0.0);
        self.x.fixed_rows_mut::<18>(GYRO_GAIN).fill(0.0);
    }

    pub(crate) fn gate_1dof(&self) -> f64 {
        self.gate_1dof
    }

    pub(crate) fn gate_3dof(&self) -> f64 {
        self.gate_3dof
    }

    /// The IMU's navigation state (corrected after every update).
    pub fn nav_state(&self) -> &NavState {
        self.ins.state()
    }

    /// The state vector: the inertial errors (zero between updates, closed loop) and the
    /// receiver clock bias (m) and drift (m/s).
    pub fn state(&self) -> &StateVector {
        &self.x
    }

    /// The covariance, as of the last covariance propagation or update.
    pub fn covariance(&self) -> &Covariance {
        &self.p
    }

    /// 1-sigma of each state, in [`STATE_NAMES`] order.
    pub fn sigmas(&self) -> [f64; N_STATES] {
        std::array::from_fn(|i| self.p[(i, i)].max(0.0).sqrt())
    }

    /// Gain-error estimates (scale factor on the diagonal, misalignment off it) of the gyro and
    /// accelerometer triads.
    pub fn gain_errors(&self) -> (Matrix3<f64>, Matrix3<f64>) {
        (self.gyro_gain, self.accel_gain)
    }

    /// Add the oscillator's white frequency noise over the Doppler averaging time to the
    /// drift's variance (before the range rates of an epoch update it).
    pub(crate) fn open_drift_for_doppler(&mut self) {
        self.p[(CLOCK_DRIFT, CLOCK_DRIFT)] += self
            .cfg
            .oscillator
            .white_frequency_variance_m2_s2(self.cfg.frequency_averaging_s);
    }

    /// Receiver clock bias (m) and drift (m/s).
    pub fn clock(&self) -> (f64, f64) {
        (self.x[CLOCK_BIAS], self.x[CLOCK_DRIFT])
    }

    /// The estimate with its 1-sigma uncertainties.
    pub fn snapshot(&self) -> EkfSnapshot {
        EkfSnapshot {
            nav: *self.ins.state(),
            accel_bias_m_s2: self.accel_bias_m_s2.into(),
            gyro_bias_rad_s: self.gyro_bias_rad_s.into(),
            clock_bias_m: self.x[CLOCK_BIAS],
            clock_drift_m_s: self.x[CLOCK_DRIFT],
            sigma: self.sigmas(),
        }
    }

    /// Measurements accepted and rejected by the NIS gate so far.
    pub fn gate_counts(&self) -> GateCounts {
        self.counts
    }

    /// Antenna position and velocity (ECEF) from the IMU state and the lever arm, with the
    /// lever arm resolved in ECEF (`C l`) and its velocity (`C (w_eb^b x l)`).
    pub(crate) fn antenna(&self) -> (Vector3<f64>, Vector3<f64>, Vector3<f64>, Vector3<f64>) {
        let nav = self.ins.state();
        let l = Vector3::from(self.cfg.lever_arm_body_m);
        let c = *nav.attitude.quaternion();
        let w_eb = self.last_rate_rad_s - c.inverse() * Vector3::new(0.0, 0.0, OMEGA_EARTH_RAD_S);
        let cl = c * l;
        let cwl = c * w_eb.cross(&l);
        (nav.position.xyz_m + cl, nav.velocity_m_s.xyz + cwl, cl, cwl)
    }

    /// Normalised estimation error squared of the nine navigation states (position, velocity,
    /// attitude) against `truth` (the IMU's true state at the same time): `e^T P9^-1 e`, chi-
    /// square with 9 degrees of freedom for a consistent filter. `None` if the 9x9 covariance
    /// block is not positive definite.
    pub fn nees(&self, truth: &NavState) -> Option<f64> {
        nav_nees(
            self.ins.state(),
            &self.p.fixed_view::<9, 9>(POS, POS).into_owned(),
            truth,
        )
    }
}

/// The navigation error of `estimate` against `truth`: position (m), velocity (m/s) and
/// attitude (rad, ECEF axes, `C^ C^T = I + [dpsi x]`), estimate minus truth.
pub fn nav_error(estimate: &NavState, truth: &NavState) -> SVector<f64, 9> {
    let dr = estimate.position.xyz_m - truth.position.xyz_m;
    let dv = estimate.velocity_m_s.xyz - truth.velocity_m_s.xyz;
    let dpsi =
        (estimate.attitude.quaternion() * truth.attitude.quaternion().inverse()).scaled_axis();
    let mut e = SVector::<f64, 9>::zeros();
    e.fixed_rows_mut::<3>(0).copy_from(&dr);
    e.fixed_rows_mut::<3>(3).copy_from(&dv);
    e.fixed_rows_mut::<3>(6).copy_from(&dpsi);
    e
}

/// NEES of the navigation error of `estimate` against `truth` under the 9x9 covariance
/// `p9` (position, velocity, attitude); `None` if `p9` is not positive definite.
pub fn nav_nees(estimate: &NavState, p9: &SMatrix<f64, 9, 9>, truth: &NavState) -> Option<f64> {
    let e = nav_error(estimate, truth);
    let chol = p9.cholesky()?;
    let w = chol.solve(&e);
    let nees = e.dot(&w);
    nees.is_finite().then_some(nees)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frames::Lla;
    use crate::inertial::imu::ImuGrade;

    /// The attitude uncertainty grows by ARW^2 T; a stationary bias error in velocity follows.
    #[test]
    fn covariance_growth_follows_arw() {
        let mut cfg = EkfConfig::new(ImuGrade::Ideal.errors());
        cfg.imu.gyro_arw_deg_rt_h = 0.6;
        let lla = Lla::from_deg(10.0, 20.0, 0.0);
        let init = EkfInit {
            nav: NavState {
                t_s: 0.0,
                position: lla.to_ecef(),
                velocity_m_s: Vector::zero(),
                attitude: Rotation::from_quaternion(UnitQuaternion::identity()),
            },
            clock_bias_m: 0.0,
            clock_drift_m_s: 0.0,
            sigma: InitialUncertainty {
                position_m: 1.0,
                velocity_m_s: 0.1,
                attitude_ned_rad: [1e-6; 3],
                clock_bias_m: 1.0,
                clock_drift_m_s: 0.1,
            },
        };
        let mut ekf = Ekf::new(cfg, &init).unwrap();
        let p0 = ekf.covariance()[(ATT + 2, ATT + 2)];
        for k in 1..=100 {
            ekf.propagate(&ImuSample {
                t_s: k as f64 * 0.01,
                dt_s: 0.01,
                delta_velocity_m_s: [0.0; 3],
                delta_angle_rad: [0.0; 3],
            })
            .unwrap();
        }
        let growth = ekf.covariance()[(ATT + 2, ATT + 2)] - p0;
        let want = (0.6f64.to_radians() / 60.0).powi(2);
        assert!((growth / want - 1.0).abs() < 0.01, "{growth} vs {want}");
        let bad = ImuSample {
            t_s: 1.0,
            dt_s: 0.0,
            delta_velocity_m_s: [0.0; 3],
            delta_angle_rad: [0.0; 3],
        };
        let e = ekf.propagate(&bad).unwrap_err().to_string();
        assert!(e.contains("imu.dt_s"), "{e}");
    }
}
