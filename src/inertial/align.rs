//! Initial alignment of an INS: is a window static, levelling, gyrocompassing, heading from
//! GNSS velocity or given, and the attitude's 1-sigma per axis.
//!
//! Inputs: a window of [`ImuSample`]s (body axes FRD), the geodetic position [`Lla`], the
//! sensors' 1-sigma error levels ([`SensorSigmas`], e.g. from an [`ImuErrorConfig`]) and an
//! [`AlignConfig`] (thresholds with documented defaults).
//! Outputs: [`WindowStats`] and [`Stillness`] (static, or the evidence of motion); an
//! [`Alignment`] (attitude body -> NED and body -> ECEF as typed rotations, roll/pitch/yaw and
//! their 1-sigma), or an [`AlignError`] that says why not (a gyrocompass refused because the
//! gyro grade cannot resolve the Earth rate is [`HeadingRefusal::GyroTooCoarse`]).
//! Units: s, m/s^2, rad, rad/s inside; the [`ImuErrorConfig`] datasheet units only in
//! [`SensorSigmas::from_error_config`].
//!
//! # Method (Groves 2nd ed. sec. 5.6.2, eqs. 5.101-5.103)
//! - Levelling: with the mean specific force `f` over a static window, `f_b = -C_n^b g_n`, so
//!   `roll = atan2(-f_y, -f_z)`, `pitch = atan(f_x / sqrt(f_y^2 + f_z^2))`. A residual
//!   accelerometer bias `b_a` tilts the result by `b_a / g`; white noise (VRW) by
//!   `VRW / (g sqrt(T))`; cross-coupling by the misalignment angle.
//! - Gyrocompassing: the mean angular rate resolved in the levelled (heading-free) frame is the
//!   Earth rate `w_ie (cos L cos yaw, -cos L sin yaw, -sin L)`, so `yaw = atan2(-w_y, w_x)`.
//!   Its sigma is `sqrt(b_g^2 + ARW^2 / T) / (w_ie cos L)` plus the tilt error times `tan L`;
//!   when that exceeds [`AlignConfig::max_gyrocompass_sigma_rad`] the heading is refused with
//!   the numbers, not guessed.
//! - GNSS velocity: once the horizontal speed `v_h` exceeds
//!   [`AlignConfig::min_gnss_speed_m_s`], `yaw = atan2(v_E, v_N)` (no sideslip) with sigma
//!   `sigma_v / v_h`.
//! - Static detection: the window is static when the mean specific-force magnitude is within
//!   [`AlignConfig::max_gravity_mismatch_m_s2`] of the WGS-84 normal gravity, the per-axis
//!   standard deviations of the specific force and the angular rate are below their limits,
//!   and the mean angular rate differs from the Earth rate by less than
//!   [`AlignConfig::max_mean_rate_excess_rad_s`].
//!
//! References: Groves, *Principles of GNSS, Inertial, and Multisensor Integrated Navigation
//! Systems*, 2nd ed. (2013), sec. 5.6 (initialisation and alignment), 14.2.1 (heading from
//! velocity); Titterton & Weston, *Strapdown Inertial Navigation Technology*, 2nd ed.,
//! sec. 10.2 (alignment on a stationary platform).

use crate::frames::{Body, Ecef, Lla, Ned, Rotation, Vector, OMEGA_EARTH_RAD_S};
use crate::inertial::imu::{ImuErrorConfig, ImuSample};
use crate::inertial::strapdown::normal_gravity_ecef;
use nalgebra::Vector3;

/// Seconds per hour.
const S_PER_H: f64 = 3600.0;
/// Standard gravity for converting micro-g, m/s^2 (as in [`crate::inertial::imu`]).
const G0_M_S2: f64 = 9.806_65;

/// Thresholds of the alignment.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AlignConfig {
    /// Largest |mean specific-force magnitude - normal gravity| of a static window, m/s^2.
    /// Default 0.2 (above a consumer accelerometer's 25 mg turn-on bias).
    pub max_gravity_mismatch_m_s2: f64,
    /// Largest per-axis standard deviation of the specific force of a static window, m/s^2.
    /// Default 0.05.
    pub max_accel_std_m_s2: f64,
    /// Largest per-axis standard deviation of the angular rate of a static window, rad/s.
    /// Default 0.01 (0.57 deg/s).
    pub max_gyro_std_rad_s: f64,
    /// Largest |mean angular rate| - Earth rate of a static window, rad/s. Default 0.005.
    pub max_mean_rate_excess_rad_s: f64,
    /// Largest gyrocompass heading 1-sigma accepted, rad. Default 3 deg.
    pub max_gyrocompass_sigma_rad: f64,
    /// Lowest horizontal speed for a heading from GNSS velocity, m/s. Default 3.
    pub min_gnss_speed_m_s: f64,
    /// Fewest samples in a window. Default 10.
    pub min_samples: usize,
}

impl Default for AlignConfig {
    fn default() -> Self {
        AlignConfig {
            max_gravity_mismatch_m_s2: 0.2,
            max_accel_std_m_s2: 0.05,
            max_gyro_std_rad_s: 0.01,
            max_mean_rate_excess_rad_s: 0.005,
            max_gyrocompass_sigma_rad: 3f64.to_radians(),
            min_gnss_speed_m_s: 3.0,
            min_samples: 10,
        }
    }
}

impl AlignConfig {
    /// Every threshold finite and positive, at least two samples.
    pub fn validate(&self) -> Result<(), AlignError> {
        for (field, x) in [
            ("max_gravity_mismatch_m_s2", self.max_gravity_mismatch_m_s2),
            ("max_accel_std_m_s2", self.max_accel_std_m_s2),
            ("max_gyro_std_rad_s", self.max_gyro_std_rad_s),
            (
                "max_mean_rate_excess_rad_s",
                self.max_mean_rate_excess_rad_s,
            ),
            ("max_gyrocompass_sigma_rad", self.max_gyrocompass_sigma_rad),
            ("min_gnss_speed_m_s", self.min_gnss_speed_m_s),
        ] {
            if !(x.is_finite() && x > 0.0) {
                return Err(AlignError::InvalidConfig {
                    field,
                    reason: format!("expected a finite value > 0, got {x}"),
                });
            }
        }
        if self.min_samples < 2 {
            return Err(AlignError::InvalidConfig {
                field: "min_samples",
                reason: format!("expected at least 2, got {}", self.min_samples),
            });
        }
        Ok(())
    }
}

/// 1-sigma sensor error levels that limit an alignment (per axis, all axes equal).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SensorSigmas {
    /// Residual gyro bias over the window, rad/s.
    pub gyro_bias_rad_s: f64,
    /// Gyro angle random walk, rad/sqrt(s).
    pub gyro_arw_rad_rt_s: f64,
    /// Gyro misalignment / cross-coupling, rad.
    pub gyro_misalignment_rad: f64,
    /// Residual accelerometer bias over the window, m/s^2.
    pub accel_bias_m_s2: f64,
    /// Accelerometer velocity random walk, m/s/sqrt(s).
    pub accel_vrw_m_s_rt_s: f64,
    /// Accelerometer misalignment / cross-coupling, rad.
    pub accel_misalignment_rad: f64,
}

impl SensorSigmas {
    /// From the project's error model: bias = RSS of the turn-on bias and the in-run bias
    /// instability; scale-factor errors are left out (they do not tilt a static solution).
    pub fn from_error_config(cfg: &ImuErrorConfig) -> SensorSigmas {
        let deg_h = std::f64::consts::PI / 180.0 / S_PER_H;
        let ug = 1e-6 * G0_M_S2;
        SensorSigmas {
            gyro_bias_rad_s: cfg
                .gyro_turn_on_bias_deg_h
                .hypot(cfg.gyro_bias_instability_deg_h)
                * deg_h,
            gyro_arw_rad_rt_s: cfg.gyro_arw_deg_rt_h.to_radians() / S_PER_H.sqrt(),
            gyro_misalignment_rad: cfg.gyro_misalignment_mrad * 1e-3,
            accel_bias_m_s2: cfg
                .accel_turn_on_bias_ug
                .hypot(cfg.accel_bias_instability_ug)
                * ug,
            accel_vrw_m_s_rt_s: cfg.accel_vrw_m_s_rt_h / S_PER_H.sqrt(),
            accel_misalignment_rad: cfg.accel_misalignment_mrad * 1e-3,
        }
    }
}

/// Means and spreads of a window of samples.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WindowStats {
    /// Number of samples.
    pub n: usize,
    /// Total time covered (sum of the intervals), s.
    pub duration_s: f64,
    /// Mean specific force (total delta-velocity / duration), body axes, m/s^2.
    pub mean_specific_force_m_s2: Vector3<f64>,
    /// Mean angular rate w.r.t. inertial space (total delta-angle / duration), body, rad/s.
    pub mean_angular_rate_rad_s: Vector3<f64>,
    /// Per-axis standard deviation of the samples' specific force, m/s^2.
    pub specific_force_std_m_s2: Vector3<f64>,
    /// Per-axis standard deviation of the samples' angular rate, rad/s.
    pub angular_rate_std_rad_s: Vector3<f64>,
}

impl WindowStats {
    /// Statistics of `samples`; every sample must have a finite, positive `dt_s` and finite
    /// increments.
    pub fn of(samples: &[ImuSample]) -> Result<WindowStats, AlignError> {
        if samples.len() < 2 {
            return Err(AlignError::TooFewSamples {
                got: samples.len(),
                need: 2,
            });
        }
        let mut dv = Vector3::zeros();
        let mut dth = Vector3::zeros();
        let mut duration_s = 0.0;
        for (index, s) in samples.iter().enumerate() {
            if !(s.dt_s.is_finite() && s.dt_s > 0.0) {
                return Err(AlignError::BadSample {
                    index,
                    field: "dt_s",
                    reason: format!("expected a finite interval > 0 s, got {}", s.dt_s),
                });
            }
            let bad = |field, x: &[f64; 3]| {
                (!x.iter().all(|v| v.is_finite())).then(|| AlignError::BadSample {
                    index,
                    field,
                    reason: format!("expected finite values, got {x:?}"),
                })
            };
            if let Some(e) = bad("delta_velocity_m_s", &s.delta_velocity_m_s)
                .or_else(|| bad("delta_angle_rad", &s.delta_angle_rad))
            {
                return Err(e);
            }
            dv += Vector3::from(s.delta_velocity_m_s);
            dth += Vector3::from(s.delta_angle_rad);
            duration_s += s.dt_s;
        }
        let mean_f = dv / duration_s;
        let mean_w = dth / duration_s;
        let mut var_f = Vector3::zeros();
        let mut var_w = Vector3::zeros();
        for s in samples {
            let f = Vector3::from(s.specific_force_m_s2()) - mean_f;
            let w = Vector3::from(s.angular_rate_rad_s()) - mean_w;
            var_f += f.component_mul(&f);
            var_w += w.component_mul(&w);
        }
        let m = (samples.len() - 1) as f64;
        Ok(WindowStats {
            n: samples.len(),
            duration_s,
            mean_specific_force_m_s2: mean_f,
            mean_angular_rate_rad_s: mean_w,
            specific_force_std_m_s2: (var_f / m).map(f64::sqrt),
            angular_rate_std_rad_s: (var_w / m).map(f64::sqrt),
        })
    }
}

/// The evidence that a window is not static (the first test that failed).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum MotionEvidence {
    /// The mean specific-force magnitude is not the normal gravity (linear acceleration).
    GravityMismatch {
        measured_m_s2: f64,
        gravity_m_s2: f64,
        limit_m_s2: f64,
    },
    /// The specific force on one axis varies (vibration or changing acceleration).
    SpecificForceVaries {
        axis: usize,
        std_m_s2: f64,
        limit_m_s2: f64,
    },
    /// The angular rate on one axis varies.
    RateVaries {
        axis: usize,
        std_rad_s: f64,
        limit_rad_s: f64,
    },
    /// The mean angular rate exceeds the Earth rate (a steady turn).
    Rotating {
        mean_rate_rad_s: f64,
        limit_rad_s: f64,
    },
}

impl std::fmt::Display for MotionEvidence {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        const AXES: [&str; 3] = ["x", "y", "z"];
        match *self {
            MotionEvidence::GravityMismatch {
                measured_m_s2,
                gravity_m_s2,
                limit_m_s2,
            } => write!(
                f,
                "mean specific force {measured_m_s2:.4} m/s^2 differs from gravity \
                 {gravity_m_s2:.4} m/s^2 by more than {limit_m_s2} m/s^2"
            ),
            MotionEvidence::SpecificForceVaries {
                axis,
                std_m_s2,
                limit_m_s2,
            } => write!(
                f,
                "specific force on body {} varies by {std_m_s2:.4} m/s^2 (1 sigma), above \
                 {limit_m_s2} m/s^2",
                AXES[axis.min(2)]
            ),
            MotionEvidence::RateVaries {
                axis,
                std_rad_s,
                limit_rad_s,
            } => write!(
                f,
                "angular rate on body {} varies by {std_rad_s:.3e} rad/s (1 sigma), above \
                 {limit_rad_s:.3e} rad/s",
                AXES[axis.min(2)]
            ),
            MotionEvidence::Rotating {
                mean_rate_rad_s,
                limit_rad_s,
            } => write!(
                f,
                "mean angular rate {mean_rate_rad_s:.3e} rad/s exceeds the Earth rate by more \
                 than {limit_rad_s:.3e} rad/s"
            ),
        }
    }
}

/// Whether a window is static.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Stillness {
    Static,
    Moving(MotionEvidence),
}

/// Decide whether the window with `stats` at `lla` is static under `cfg`.
pub fn stillness(stats: &WindowStats, lla: &Lla, cfg: &AlignConfig) -> Stillness {
    let gravity_m_s2 = normal_gravity_ecef(&lla.to_ecef()).norm();
    let measured_m_s2 = stats.mean_specific_force_m_s2.norm();
    if (measured_m_s2 - gravity_m_s2).abs() > cfg.max_gravity_mismatch_m_s2 {
        return Stillness::Moving(MotionEvidence::GravityMismatch {
            measured_m_s2,
            gravity_m_s2,
            limit_m_s2: cfg.max_gravity_mismatch_m_s2,
        });
    }
    for axis in 0..3 {
        let std_m_s2 = stats.specific_force_std_m_s2[axis];
        if std_m_s2 > cfg.max_accel_std_m_s2 {
            return Stillness::Moving(MotionEvidence::SpecificForceVaries {
                axis,
                std_m_s2,
                limit_m_s2: cfg.max_accel_std_m_s2,
            });
        }
    }
    for axis in 0..3 {
        let std_rad_s = stats.angular_rate_std_rad_s[axis];
        if std_rad_s > cfg.max_gyro_std_rad_s {
            return Stillness::Moving(MotionEvidence::RateVaries {
                axis,
                std_rad_s,
                limit_rad_s: cfg.max_gyro_std_rad_s,
            });
        }
    }
    let mean_rate_rad_s = stats.mean_angular_rate_rad_s.norm();
    if mean_rate_rad_s - OMEGA_EARTH_RAD_S > cfg.max_mean_rate_excess_rad_s {
        return Stillness::Moving(MotionEvidence::Rotating {
            mean_rate_rad_s,
            limit_rad_s: cfg.max_mean_rate_excess_rad_s,
        });
    }
    Stillness::Static
}

/// Why a heading could not be determined.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum HeadingRefusal {
    /// The gyro bias and noise over the window swamp the horizontal Earth rate.
    GyroTooCoarse {
        /// Heading 1-sigma the gyro grade would give, rad.
        heading_sigma_rad: f64,
        /// The accepted limit, rad.
        limit_rad: f64,
        /// Gyro error over the window (bias and averaged noise, RSS), rad/s.
        gyro_error_rad_s: f64,
        /// Horizontal Earth rate at the latitude, `w_ie cos L`, rad/s.
        horizontal_earth_rate_rad_s: f64,
    },
    /// The horizontal GNSS speed is too low for its direction to mean anything.
    TooSlow { speed_m_s: f64, min_speed_m_s: f64 },
}

impl std::fmt::Display for HeadingRefusal {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match *self {
            HeadingRefusal::GyroTooCoarse {
                heading_sigma_rad,
                limit_rad,
                gyro_error_rad_s,
                horizontal_earth_rate_rad_s,
            } => write!(
                f,
                "gyrocompassing refused: gyro error {:.3} deg/h against a horizontal Earth rate \
                 of {:.3} deg/h gives a heading sigma of {:.2} deg, above {:.2} deg",
                gyro_error_rad_s.to_degrees() * S_PER_H,
                horizontal_earth_rate_rad_s.to_degrees() * S_PER_H,
                heading_sigma_rad.to_degrees(),
                limit_rad.to_degrees()
            ),
            HeadingRefusal::TooSlow {
                speed_m_s,
                min_speed_m_s,
            } => write!(
                f,
                "heading from GNSS velocity refused: horizontal speed {speed_m_s:.3} m/s is \
                 below {min_speed_m_s} m/s"
            ),
        }
    }
}

/// Why no alignment was produced.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum AlignError {
    /// A configuration threshold is out of range.
    #[error("alignment config field `{field}`: {reason}")]
    InvalidConfig { field: &'static str, reason: String },
    /// The window is shorter than the configured minimum.
    #[error("alignment window: {got} samples, expected at least {need}")]
    TooFewSamples { got: usize, need: usize },
    /// A sample of the window is malformed.
    #[error("alignment window, sample {index}, field `{field}`: {reason}")]
    BadSample {
        index: usize,
        field: &'static str,
        reason: String,
    },
    /// Levelling or gyrocompassing needs a static window.
    #[error("alignment window is not static: {0}")]
    NotStatic(MotionEvidence),
    /// The requested heading source cannot give a heading here.
    #[error("{0}")]
    HeadingRefused(HeadingRefusal),
    /// A given heading or velocity is not finite, or a sigma negative.
    #[error("alignment heading input `{field}`: {reason}")]
    BadHeadingInput { field: &'static str, reason: String },
}

/// Where the heading (yaw) comes from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum HeadingSource {
    /// From the Earth rate the gyros see over the static window.
    Gyrocompass,
    /// From a GNSS velocity (w.r.t. the Earth, NED) with its per-axis 1-sigma, m/s.
    GnssVelocity {
        velocity_m_s: Vector<Ned>,
        sigma_m_s: f64,
    },
    /// Given by the user or another sensor, with its 1-sigma.
    Given { yaw_rad: f64, sigma_rad: f64 },
}

/// A heading with its 1-sigma, rad.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Heading {
    pub yaw_rad: f64,
    pub sigma_rad: f64,
}

/// Roll and pitch with their 1-sigma, rad.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Level {
    pub roll_rad: f64,
    pub pitch_rad: f64,
    /// 1-sigma of roll and of pitch (equal for equal axes), rad.
    pub sigma_rad: f64,
}

/// The result of an alignment.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Alignment {
    /// Body -> local NED at the alignment position (`C_b^n`).
    pub attitude_ned: Rotation<Body, Ned>,
    /// Body -> ECEF (`C_b^e`), for [`crate::inertial::strapdown::NavState::attitude`].
    pub attitude: Rotation<Body, Ecef>,
    /// (roll, pitch, yaw), rad.
    pub euler_rad: [f64; 3],
    /// 1-sigma of (roll, pitch, yaw), rad.
    pub sigma_rad: [f64; 3],
    /// The window's statistics.
    pub stats: WindowStats,
}

/// Roll and pitch from the mean specific force of a static window.
pub fn level(
    stats: &WindowStats,
    lla: &Lla,
    sensors: &SensorSigmas,
    cfg: &AlignConfig,
) -> Result<Level, AlignError> {
    check_static(stats, lla, cfg)?;
    let f = stats.mean_specific_force_m_s2;
    let roll_rad = (-f.y).atan2(-f.z);
    let pitch_rad = f.x.atan2(f.y.hypot(f.z));
    let g = f.norm();
    let noise = sensors.accel_vrw_m_s_rt_s / stats.duration_s.sqrt();
    let sigma_rad =
        (sensors.accel_bias_m_s2.hypot(noise) / g).hypot(sensors.accel_misalignment_rad);
    Ok(Level {
        roll_rad,
        pitch_rad,
        sigma_rad,
    })
}

/// Heading from the Earth rate seen over a static window, given its levelling; refused with
/// [`HeadingRefusal::GyroTooCoarse`] when the gyro grade cannot resolve it.
pub fn gyrocompass(
    stats: &WindowStats,
    lla: &Lla,
    level: &Level,
    sensors: &SensorSigmas,
    cfg: &AlignConfig,
) -> Result<Heading, AlignError> {
    check_static(stats, lla, cfg)?;
    let horizontal_earth_rate_rad_s = OMEGA_EARTH_RAD_S * lla.lat_rad.cos();
    let noise = sensors.gyro_arw_rad_rt_s / stats.duration_s.sqrt();
    let gyro_error_rad_s = sensors.gyro_bias_rad_s.hypot(noise);
    let tan_lat = lla.lat_rad.tan().abs();
    let heading_sigma_rad = (gyro_error_rad_s / horizontal_earth_rate_rad_s)
        .hypot(tan_lat * level.sigma_rad.hypot(sensors.gyro_misalignment_rad));
    if heading_sigma_rad.is_nan() || heading_sigma_rad > cfg.max_gyrocompass_sigma_rad {
        return Err(AlignError::HeadingRefused(HeadingRefusal::GyroTooCoarse {
            heading_sigma_rad,
            limit_rad: cfg.max_gyrocompass_sigma_rad,
            gyro_error_rad_s,
            horizontal_earth_rate_rad_s,
        }));
    }
    // Resolve the mean rate in the levelled (heading-free) frame: C = Ry(pitch) Rx(roll).
    let tilt = Rotation::<Body, Ned>::from_euler_rad(level.roll_rad, level.pitch_rad, 0.0);
    let w = tilt.quaternion() * stats.mean_angular_rate_rad_s;
    Ok(Heading {
        yaw_rad: (-w.y).atan2(w.x),
        sigma_rad: heading_sigma_rad,
    })
}

/// Heading (track) from a GNSS velocity in NED with per-axis 1-sigma `sigma_m_s`, refused
/// below the configured speed.
pub fn heading_from_velocity(
    velocity_m_s: &Vector<Ned>,
    sigma_m_s: f64,
    cfg: &AlignConfig,
) -> Result<Heading, AlignError> {
    if !velocity_m_s.xyz.iter().all(|x| x.is_finite()) {
        return Err(AlignError::BadHeadingInput {
            field: "velocity_m_s",
            reason: format!("expected finite values, got {:?}", velocity_m_s.to_array()),
        });
    }
    if !(sigma_m_s.is_finite() && sigma_m_s >= 0.0) {
        return Err(AlignError::BadHeadingInput {
            field: "sigma_m_s",
            reason: format!("expected a finite value >= 0, got {sigma_m_s}"),
        });
    }
    let (n, e) = (velocity_m_s.xyz.x, velocity_m_s.xyz.y);
    let speed_m_s = n.hypot(e);
    if speed_m_s < cfg.min_gnss_speed_m_s {
        return Err(AlignError::HeadingRefused(HeadingRefusal::TooSlow {
            speed_m_s,
            min_speed_m_s: cfg.min_gnss_speed_m_s,
        }));
    }
    Ok(Heading {
        yaw_rad: e.atan2(n),
        sigma_rad: sigma_m_s / speed_m_s,
    })
}

/// The result of [`in_motion`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotionAlignment {
    /// Body -> local NED (`C_b^n`).
    pub attitude_ned: Rotation<Body, Ned>,
    /// (roll, pitch, yaw), rad.
    pub euler_rad: [f64; 3],
    /// 1-sigma of (roll, pitch, yaw), rad.
    pub sigma_rad: [f64; 3],
}

/// In-motion alignment by TRIAD (M. D. Shuster, S. D. Oh, "Three-axis attitude determination
/// from vector observations", J. Guidance Control 4 (1981)): the body axes from two vector
/// pairs, the specific force (primary: the accelerometers' mean over a window, rotated into
/// the body axes at its end, against the one the GNSS velocity change gives, `a - g + 2 W x
/// v` in NED) and the velocity direction (secondary: along body x, no sideslip or angle of
/// attack, against the GNSS velocity in NED). Returns `C_b^n`, (roll, pitch, yaw) and their
/// 1-sigma: tilt `sigma_f / |f|`, yaw from the velocity sigma over the speed and
/// `sideslip_sigma_rad` (a road vehicle in a turn slips by a degree or two).
pub fn in_motion(
    specific_force_body_m_s2: &Vector3<f64>,
    specific_force_ned_m_s2: &Vector3<f64>,
    velocity_ned_m_s: &Vector3<f64>,
    sigma_specific_force_m_s2: f64,
    sigma_velocity_m_s: f64,
    sideslip_sigma_rad: f64,
    cfg: &AlignConfig,
) -> Result<MotionAlignment, AlignError> {
    let all = [
        specific_force_body_m_s2.as_slice(),
        specific_force_ned_m_s2.as_slice(),
        velocity_ned_m_s.as_slice(),
        &[
            sigma_specific_force_m_s2,
            sigma_velocity_m_s,
            sideslip_sigma_rad,
        ],
    ]
    .concat();
    if !all.iter().all(|x| x.is_finite()) {
        return Err(AlignError::BadHeadingInput {
            field: "in_motion",
            reason: format!("expected finite vectors and sigmas, got {all:?}"),
        });
    }
    let speed_m_s = velocity_ned_m_s.norm();
    if speed_m_s < cfg.min_gnss_speed_m_s {
        return Err(AlignError::HeadingRefused(HeadingRefusal::TooSlow {
            speed_m_s,
            min_speed_m_s: cfg.min_gnss_speed_m_s,
        }));
    }
    let fb = specific_force_body_m_s2;
    let fn_ = specific_force_ned_m_s2;
    let triad = |a: &Vector3<f64>, b: &Vector3<f64>| -> Option<nalgebra::Matrix3<f64>> {
        let t1 = a.try_normalize(1e-9)?;
        let t2 = a.cross(b).try_normalize(1e-9)?;
        Some(nalgebra::Matrix3::from_columns(&[t1, t2, t1.cross(&t2)]))
    };
    let (Some(mb), Some(mn)) = (triad(fb, &Vector3::x()), triad(fn_, velocity_ned_m_s)) else {
        return Err(AlignError::BadHeadingInput {
            field: "in_motion",
            reason: "the specific force is zero or parallel to the velocity".into(),
        });
    };
    let c = Rotation::<Body, Ned>::from_matrix_orthonormal(&(mn * mb.transpose()));
    let (r, p, y) = c.to_euler_rad();
    let tilt = sigma_specific_force_m_s2 / fn_.norm().max(1e-3);
    let yaw = ((sigma_velocity_m_s / speed_m_s).powi(2) + sideslip_sigma_rad.powi(2)).sqrt();
    Ok(MotionAlignment {
        attitude_ned: c,
        euler_rad: [r, p, y],
        sigma_rad: [tilt, tilt, yaw.max(tilt)],
    })
}

/// Align from a static window at `lla`: levelling, then the heading from `heading`.
pub fn align(
    window: &[ImuSample],
    lla: &Lla,
    heading: &HeadingSource,
    sensors: &SensorSigmas,
    cfg: &AlignConfig,
) -> Result<Alignment, AlignError> {
    cfg.validate()?;
    if window.len() < cfg.min_samples {
        return Err(AlignError::TooFewSamples {
            got: window.len(),
            need: cfg.min_samples,
        });
    }
    let stats = WindowStats::of(window)?;
    let lv = level(&stats, lla, sensors, cfg)?;
    let hd = match *heading {
        HeadingSource::Gyrocompass => gyrocompass(&stats, lla, &lv, sensors, cfg)?,
        HeadingSource::GnssVelocity {
            velocity_m_s,
            sigma_m_s,
        } => heading_from_velocity(&velocity_m_s, sigma_m_s, cfg)?,
        HeadingSource::Given { yaw_rad, sigma_rad } => {
            if !(yaw_rad.is_finite() && sigma_rad.is_finite() && sigma_rad >= 0.0) {
                return Err(AlignError::BadHeadingInput {
                    field: "Given",
                    reason: format!(
                        "expected a finite yaw and a finite sigma >= 0, got {yaw_rad}, \
                         {sigma_rad}"
                    ),
                });
            }
            Heading { yaw_rad, sigma_rad }
        }
    };
    let attitude_ned = Rotation::<Body, Ned>::from_euler_rad(lv.roll_rad, lv.pitch_rad, hd.yaw_rad);
    Ok(Alignment {
        attitude_ned,
        attitude: lla.ned_to_ecef() * attitude_ned,
        euler_rad: [lv.roll_rad, lv.pitch_rad, hd.yaw_rad],
        sigma_rad: [lv.sigma_rad, lv.sigma_rad, hd.sigma_rad],
        stats,
    })
}

fn check_static(stats: &WindowStats, lla: &Lla, cfg: &AlignConfig) -> Result<(), AlignError> {
    match stillness(stats, lla, cfg) {
        Stillness::Static => Ok(()),
        Stillness::Moving(e) => Err(AlignError::NotStatic(e)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn static_window(lla: &Lla, c_b_n: &Rotation<Body, Ned>, n: usize) -> Vec<ImuSample> {
        let c_b_e = lla.ned_to_ecef() * *c_b_n;
        let g_e = normal_gravity_ecef(&lla.to_ecef());
        let f_b = c_b_e.inverse().quaternion() * (-g_e);
        let w_b = c_b_e.inverse().quaternion() * Vector3::new(0.0, 0.0, OMEGA_EARTH_RAD_S);
        let dt = 0.01;
        (1..=n)
            .map(|k| ImuSample {
                t_s: k as f64 * dt,
                dt_s: dt,
                delta_velocity_m_s: (f_b * dt).into(),
                delta_angle_rad: (w_b * dt).into(),
            })
            .collect()
    }

    /// Exact static increments give the attitude back (levelling and gyrocompass).
    #[test]
    fn exact_static_window_gives_the_attitude() {
        let lla = Lla::from_deg(-33.0, 151.0, 50.0);
        let (r, p, y) = (3f64.to_radians(), -5f64.to_radians(), 130f64.to_radians());
        let c = Rotation::<Body, Ned>::from_euler_rad(r, p, y);
        let w = static_window(&lla, &c, 500);
        let a = align(
            &w,
            &lla,
            &HeadingSource::Gyrocompass,
            &SensorSigmas::default(),
            &AlignConfig::default(),
        )
        .unwrap();
        let [r2, p2, y2] = a.euler_rad;
        // Normal gravity 50 m above the ellipsoid leans 4e-8 rad north of the normal.
        assert!((r2 - r).abs() < 1e-7 && (p2 - p).abs() < 1e-7, "{r2} {p2}");
        assert!((y2 - y).abs() < 1e-6, "{y2} vs {y}");
        assert!(a.attitude_ned.angle_to(&c) < 1e-6);
    }

    #[test]
    fn bad_input_is_an_error_not_a_panic() {
        let lla = Lla::from_deg(10.0, 10.0, 0.0);
        let mut w = static_window(&lla, &Rotation::identity(), 20);
        w[3].dt_s = 0.0;
        let e = WindowStats::of(&w).unwrap_err().to_string();
        assert!(e.contains("sample 3") && e.contains("dt_s"), "{e}");
        w[3].dt_s = 0.01;
        w[4].delta_angle_rad[1] = f64::NAN;
        let e = WindowStats::of(&w).unwrap_err().to_string();
        assert!(e.contains("delta_angle_rad"), "{e}");
        let e = align(
            &w[..3],
            &lla,
            &HeadingSource::Gyrocompass,
            &SensorSigmas::default(),
            &AlignConfig::default(),
        )
        .unwrap_err();
        assert!(matches!(e, AlignError::TooFewSamples { got: 3, .. }), "{e}");
        let e = heading_from_velocity(
            &Vector::new(f64::INFINITY, 0.0, 0.0),
            0.1,
            &AlignConfig::default(),
        )
        .unwrap_err();
        assert!(e.to_string().contains("velocity_m_s"), "{e}");
    }

    /// TRIAD recovers a banked, pitched, yawed attitude from its own specific force and
    /// velocity (velocity along body x).
    #[test]
    fn in_motion_recovers_the_attitude() {
        let c = Rotation::<Body, Ned>::from_euler_rad(-1.2, 0.1, 2.0);
        let fb = Vector3::new(0.5, 0.2, -48.0);
        let fn_ = c.matrix() * fb;
        let vn = c.matrix() * Vector3::new(100.0, 0.0, 0.0);
        let a = in_motion(&fb, &fn_, &vn, 0.1, 0.03, 0.0, &AlignConfig::default()).unwrap();
        let (e, s) = (a.euler_rad, a.sigma_rad);
        assert!(
            (e[0] + 1.2).abs() < 1e-9 && (e[1] - 0.1).abs() < 1e-9 && (e[2] - 2.0).abs() < 1e-9,
            "{e:?}"
        );
        assert!((a.attitude_ned.matrix() - c.matrix()).norm() < 1e-9);
        assert!(
            (s[0] - 0.1 / 48.0_f64.hypot(0.5_f64.hypot(0.2))).abs() < 1e-6,
            "{s:?}"
        );
        let slow = in_motion(
            &fb,
            &fn_,
            &(vn * 1e-3),
            0.1,
            0.03,
            0.0,
            &AlignConfig::default(),
        );
        assert!(
            matches!(slow, Err(AlignError::HeadingRefused(_))),
            "{slow:?}"
        );
    }
}
