//! IMU synthesis: ideal delta-velocity and delta-angle increments consistent with a
//! trajectory, optionally passed through a sensor error model.
//!
//! Inputs: a [`Trajectory`], a duration, an [`ImuConfig`] (rate 50-1000 Hz, grade preset or
//! explicit error parameters) and a seed.
//! Outputs: [`ImuSample`]s at `t_k = k / rate_hz`, k = 1..=N, each holding the integrals over
//! `(t_k - dt, t_k]` of
//! - the specific force in body axes, `f_b = C_e^b (a_e + 2 w_ie x v_e - g(r_e))` with `g` the
//!   WGS-84 normal gravity of [`crate::inertial::strapdown::normal_gravity_ecef`] (gravitation plus
//!   centrifugal; this is Groves eq. 5.35 rearranged), and
//! - the angular rate of the body with respect to inertial space in body axes
//!   ([`crate::sim::trajectory::BodyState::angular_rate_rad_s`]).
//!
//! Increments (not point rates) are generated because they are what a strapdown algorithm
//! integrates without loss: each is evaluated with a composite Gauss-Legendre rule (4
//! sub-intervals x 3 nodes, exact for polynomials of degree 5 on each sub-interval) on the
//! analytic trajectory, split at the trajectory's breakpoints
//! ([`Trajectory::breakpoints_s`], where the angular rate may step), so an error-free INS
//! reproduces the truth up to its own algorithm errors.
//! Units: s, m/s, rad.
//! References: Groves, *Principles of GNSS, Inertial, and Multisensor Integrated Navigation
//! Systems*, 2nd ed., sec. 2.5 (kinematics, Coriolis and centrifugal terms), 4.1-4.2 (what
//! accelerometers and gyros measure), 5.2.

use crate::frames::{Rotation, OMEGA_EARTH_RAD_S};
use crate::inertial::imu::{ImuError, ImuErrorConfig, ImuErrorModel, ImuGrade, ImuSample};
use crate::inertial::strapdown::{normal_gravity_ecef, NavState};
use crate::sim::trajectory::{BodyState, Trajectory};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// Lowest and highest supported IMU rates, Hz.
pub const MIN_IMU_RATE_HZ: f64 = 50.0;
pub const MAX_IMU_RATE_HZ: f64 = 1000.0;
/// Sub-intervals of the composite Gauss-Legendre rule per IMU interval.
const QUAD_SUBINTERVALS: usize = 4;

/// IMU configuration (the `[imu]` table of a scenario).
///
/// ```toml
/// [imu]
/// rate_hz = 200.0
/// grade = "tactical"      # ideal | consumer | automotive | tactical | navigation
/// # or, instead of grade, every field of inertial::imu::ImuErrorConfig under [imu.errors]
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ImuConfig {
    pub rate_hz: f64,
    #[serde(default)]
    pub grade: Option<ImuGrade>,
    #[serde(default)]
    pub errors: Option<ImuErrorConfig>,
}

impl ImuConfig {
    /// Check the rate and resolve the error parameters (grade or explicit; neither = ideal).
    pub fn error_config(&self) -> Result<ImuErrorConfig, ImuError> {
        if !(self.rate_hz.is_finite()
            && (MIN_IMU_RATE_HZ..=MAX_IMU_RATE_HZ).contains(&self.rate_hz))
        {
            return Err(ImuError::InvalidField {
                field: "rate_hz",
                reason: format!(
                    "expected {MIN_IMU_RATE_HZ}..={MAX_IMU_RATE_HZ} Hz, got {}",
                    self.rate_hz
                ),
            });
        }
        let cfg = match (self.grade, self.errors) {
            (Some(_), Some(_)) => {
                return Err(ImuError::InvalidField {
                    field: "grade",
                    reason: "give either a grade or an [imu.errors] table, not both".into(),
                })
            }
            (Some(g), None) => g.errors(),
            (None, Some(e)) => e,
            (None, None) => ImuGrade::Ideal.errors(),
        };
        cfg.validate()?;
        Ok(cfg)
    }
}

/// The INS navigation state equal to a trajectory state (to start an INS from the truth).
pub fn nav_state(s: &BodyState) -> NavState {
    NavState {
        t_s: s.t_s,
        position: s.position,
        velocity_m_s: s.velocity_m_s,
        attitude: Rotation::from_quaternion(s.attitude),
    }
}

/// Gauss-Legendre 3-point nodes on [-1, 1] and weights.
const GL3_X: [f64; 3] = [-0.774_596_669_241_483_4, 0.0, 0.774_596_669_241_483_4];
const GL3_W: [f64; 3] = [5.0 / 9.0, 8.0 / 9.0, 5.0 / 9.0];

/// Specific force and inertial angular rate in body axes at `t_s`.
pub fn body_rates(traj: &dyn Trajectory, t_s: f64) -> (Vector3<f64>, Vector3<f64>) {
    let s = traj.state(t_s);
    let omega = Vector3::new(0.0, 0.0, OMEGA_EARTH_RAD_S);
    let f_e = s.acceleration_m_s2.xyz + 2.0 * omega.cross(&s.velocity_m_s.xyz)
        - normal_gravity_ecef(&s.position);
    (s.attitude.inverse() * f_e, s.angular_rate_rad_s)
}

/// The ideal increment over `(t_end_s - dt_s, t_end_s]`. The interval is split at the
/// trajectory's breakpoints (where the angular rate may step) and each piece is integrated
/// with the composite Gauss-Legendre rule.
pub fn ideal_sample(traj: &dyn Trajectory, t_end_s: f64, dt_s: f64) -> ImuSample {
    let t0 = t_end_s - dt_s;
    let breaks = traj.breakpoints_s();
    let first = breaks.partition_point(|&b| b <= t0);
    let last = breaks.partition_point(|&b| b < t_end_s);
    let mut dv = Vector3::zeros();
    let mut dth = Vector3::zeros();
    let mut a = t0;
    for &b in breaks[first..last].iter().chain(std::iter::once(&t_end_s)) {
        if b > a {
            let (v, th) = integrate_piece(traj, a, b);
            dv += v;
            dth += th;
            a = b;
        }
    }
    ImuSample {
        t_s: t_end_s,
        dt_s,
        delta_velocity_m_s: dv.into(),
        delta_angle_rad: dth.into(),
    }
}

/// Composite Gauss-Legendre integral of (specific force, angular rate) over `[a, b]`.
fn integrate_piece(traj: &dyn Trajectory, a: f64, b: f64) -> (Vector3<f64>, Vector3<f64>) {
    let h = (b - a) / QUAD_SUBINTERVALS as f64;
    let mut dv = Vector3::zeros();
    let mut dth = Vector3::zeros();
    for m in 0..QUAD_SUBINTERVALS {
        let mid = a + (m as f64 + 0.5) * h;
        for (x, w) in GL3_X.iter().zip(GL3_W) {
            let (f, om) = body_rates(traj, mid + 0.5 * h * x);
            dv += f * (0.5 * h * w);
            dth += om * (0.5 * h * w);
        }
    }
    (dv, dth)
}

/// Ideal samples at `rate_hz` covering `(0, duration_s]`.
pub fn synthesize_ideal(traj: &dyn Trajectory, duration_s: f64, rate_hz: f64) -> Vec<ImuSample> {
    let dt = 1.0 / rate_hz;
    let n = (duration_s * rate_hz).floor() as usize;
    (1..=n)
        .map(|k| ideal_sample(traj, k as f64 * dt, dt))
        .collect()
}

/// Samples per `cfg` covering `(0, duration_s]`: the ideal increments passed through the
/// error model seeded with `seed`. Returns (ideal, measured).
pub fn synthesize(
    traj: &dyn Trajectory,
    duration_s: f64,
    cfg: &ImuConfig,
    seed: u64,
) -> Result<(Vec<ImuSample>, Vec<ImuSample>), ImuError> {
    let errors = cfg.error_config()?;
    if !(duration_s.is_finite() && duration_s >= 0.0) {
        return Err(ImuError::InvalidField {
            field: "duration_s",
            reason: format!("expected a finite duration >= 0, got {duration_s}"),
        });
    }
    let mut model = ImuErrorModel::new(&errors, seed)?;
    let ideal = synthesize_ideal(traj, duration_s, cfg.rate_hz);
    let measured = ideal.iter().map(|s| model.corrupt(s)).collect();
    Ok((ideal, measured))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::trajectory::TrajectoryConfig;

    /// At rest the accelerometers read the reaction to gravity (up, i.e. -z body for a level
    /// vehicle: about -9.8 m/s^2) and the gyros the Earth rate.
    #[test]
    fn static_imu_reads_gravity_and_earth_rate() {
        let cfg: TrajectoryConfig =
            toml::from_str("kind = \"static\"\nlat_deg = 45.0\nlon_deg = 0.0\n").unwrap();
        let tr = cfg.build().unwrap();
        let s = ideal_sample(tr.as_ref(), 1.0, 0.01);
        let f = s.specific_force_m_s2();
        assert!(f[0].abs() < 1e-5 && f[1].abs() < 1e-9, "{f:?}");
        assert!((f[2] + 9.806).abs() < 0.01, "{f:?}");
        let w = s.angular_rate_rad_s();
        assert!((Vector3::from(w).norm() - OMEGA_EARTH_RAD_S).abs() < 1e-12);
    }

    /// In a coordinated level turn the lateral specific force vanishes.
    #[test]
    fn coordinated_turn_has_no_side_force() {
        let cfg: TrajectoryConfig = toml::from_str(
            "kind = \"circle\"\nlat_deg = 30.0\nlon_deg = 0.0\nradius_m = 100.0\nspeed_m_s = 30.0\n",
        )
        .unwrap();
        let tr = cfg.build().unwrap();
        let (f, _) = body_rates(tr.as_ref(), 3.0);
        // Earth-rate and gravity-model effects leave a few mm/s^2.
        assert!(f.y.abs() < 0.02, "{f:?}");
        let a = 30.0f64 * 30.0 / 100.0;
        assert!(
            (f.z + (a * a + 9.79f64.powi(2)).sqrt()).abs() < 0.05,
            "{f:?}"
        );
    }

    #[test]
    fn rate_out_of_range_is_rejected() {
        let e = ImuConfig {
            rate_hz: 20.0,
            grade: None,
            errors: None,
        }
        .error_config()
        .unwrap_err()
        .to_string();
        assert!(e.contains("rate_hz"), "{e}");
    }
}
