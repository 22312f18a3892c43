//! Vehicle trajectories: position, velocity, acceleration, jerk, attitude and angular rate.
//!
//! Inputs: a [`TrajectoryConfig`] (TOML/serde, unknown keys rejected), and for waypoints a CSV
//! file `time_s,lat_deg,lon_deg,height_m`.
//! Outputs: [`BodyState`] at any time `t_s` (seconds from scenario start) through the
//! [`Trajectory`] trait.
//!
//! # Frames and conventions
//! - Every trajectory is laid out in the *local-level frame* `L`: the north-east-down (NED)
//!   tangent frame at the trajectory origin, fixed to the Earth. A point `p_L` maps to ECEF by
//!   the rigid transform `r_e = r_origin + C_L^e p_L`, so derivatives map exactly
//!   (`v_e = C_L^e v_L`, ...). "Down" is the origin's down: far from the origin the path follows
//!   the tangent plane, not the ellipsoid: it rises by d^2/(2R) above the ellipsoid at a
//!   distance d (0.08 m at 1 km, 7.8 m at 10 km).
//! - Body axes: x forward, y right, z down.
//! - [`BodyState::attitude`] rotates body vectors into ECEF (`v_e = q * v_b`, i.e. `C_b^e`).
//!   Heading, pitch and roll are the z-y-x Euler angles of the body relative to `L`
//!   ([`BodyState::euler_local_rad`]); [`BodyState::attitude_ned`] gives the attitude relative to
//!   the NED frame at the current position.
//! - [`BodyState::angular_rate_rad_s`] is the body's angular rate with respect to *inertial*
//!   space, in body axes (`omega_ib^b`, what a gyro measures); the rate with respect to the
//!   Earth is [`BodyState::angular_rate_wrt_earth_rad_s`].
//! - Attitude "follows the velocity" by default: heading = track angle − sideslip, pitch =
//!   flight-path angle, roll = coordinated-turn bank `atan(a_lat / g0)` with `a_lat` the
//!   horizontal acceleration to the right of the track and `g0` = 9.80665 m/s^2. It may instead be
//!   fixed (`attitude = { mode = "fixed", heading_deg, pitch_deg, roll_deg }`).
//! - All derivatives are analytic. Segments integrate their heading, flight-path angle and
//!   position with RK4 on a 20 ms node grid (5 ms sub-steps) and interpolate between nodes with
//!   quintic Hermite polynomials that use the analytic first and second derivatives, so position,
//!   velocity and acceleration agree to well below a micrometre.
//!
//! # Configuration examples (for scenario files)
//! Each block below is a complete `[trajectory]` table; a unit test parses and builds every
//! one of them. Accelerations carry over from one segment to the next unless set; jerks (and
//! turn-rate changes) are per segment and default to 0.
//!
//! Static antenna:
//! ```toml
//! [trajectory]
//! kind = "static"
//! lat_deg = 35.0
//! lon_deg = 139.0
//! height_m = 50.0
//! attitude = { mode = "fixed", heading_deg = 30.0 }   # optional; default heading 0, level
//! ```
//! Constant velocity (heading clockwise from north, climb = flight-path angle):
//! ```toml
//! [trajectory]
//! kind = "constant_velocity"
//! lat_deg = 35.0
//! lon_deg = 139.0
//! height_m = 50.0
//! speed_m_s = 20.0
//! heading_deg = 90.0
//! climb_deg = 0.0
//! ```
//! Urban car, turns up to 0.5 g (4.9 m/s^2) entered with a 2 m/s^3 jerk:
//! ```toml
//! [trajectory]
//! kind = "segments"
//! lat_deg = 35.0
//! lon_deg = 139.0
//! height_m = 50.0
//! initial_speed_m_s = 0.0
//! initial_heading_deg = 0.0
//! [[trajectory.segments]]
//! duration_s = 5.0
//! accel_m_s2 = 3.0            # 0 -> 15 m/s
//! [[trajectory.segments]]
//! duration_s = 2.45
//! accel_m_s2 = 0.0
//! lateral_jerk_m_s3 = 2.0     # into the right turn: 0 -> 4.9 m/s^2
//! [[trajectory.segments]]
//! duration_s = 3.0            # hold 0.5 g
//! [[trajectory.segments]]
//! duration_s = 2.45
//! lateral_jerk_m_s3 = -2.0    # roll out
//! [[trajectory.segments]]
//! duration_s = 6.0
//! turn_rate_deg_s = -15.0     # or a turn rate (negative = left), here constant
//! [[trajectory.segments]]
//! duration_s = 5.0
//! lateral_accel_m_s2 = 0.0    # straight again (a step back to 0)
//! accel_m_s2 = -3.0           # brake to a stop: 15 -> 0 m/s
//! ```
//! Aggressive: 5 g turns entered with 10 g/s jerk (98.0665 m/s^3) at 100 m/s:
//! ```toml
//! [trajectory]
//! kind = "segments"
//! lat_deg = 35.0
//! lon_deg = 139.0
//! height_m = 500.0
//! initial_speed_m_s = 100.0
//! [[trajectory.segments]]
//! duration_s = 0.5
//! lateral_jerk_m_s3 = 98.0665   # 0 -> 49.03 m/s^2 (5 g right)
//! [[trajectory.segments]]
//! duration_s = 3.0              # hold 5 g
//! [[trajectory.segments]]
//! duration_s = 1.0
//! lateral_jerk_m_s3 = -98.0665  # 5 g right -> 5 g left
//! [[trajectory.segments]]
//! duration_s = 3.0
//! [[trajectory.segments]]
//! duration_s = 0.5
//! lateral_jerk_m_s3 = 98.0665   # back to straight flight
//! [[trajectory.segments]]
//! duration_s = 2.0
//! jerk_m_s3 = 10.0              # and a longitudinal jerk: accelerate 0 -> 20 m/s^2
//! ```
//! High dynamics: 40 g/s jerk (392.266 m/s^3) pull-up and push-over, then a 10 g turn, at 250 m/s
//! (a skid-to-turn vehicle: no bank, so the roll rate stays 0 instead of reaching 40 rad/s):
//! ```toml
//! [trajectory]
//! kind = "segments"
//! lat_deg = 35.0
//! lon_deg = 139.0
//! height_m = 3000.0
//! initial_speed_m_s = 250.0
//! attitude = { mode = "velocity", bank = false }
//! [[trajectory.segments]]
//! duration_s = 0.25
//! vertical_jerk_m_s3 = 392.266  # 0 -> 10 g normal acceleration (pull-up)
//! [[trajectory.segments]]
//! duration_s = 0.25
//! vertical_jerk_m_s3 = -392.266 # back to 0: now climbing
//! [[trajectory.segments]]
//! duration_s = 0.5
//! vertical_jerk_m_s3 = -392.266 # push over ...
//! [[trajectory.segments]]
//! duration_s = 0.5
//! vertical_jerk_m_s3 = 392.266  # ... to level flight
//! [[trajectory.segments]]
//! duration_s = 0.25
//! lateral_jerk_m_s3 = 392.266   # 10 g right turn
//! [[trajectory.segments]]
//! duration_s = 2.0
//! [[trajectory.segments]]
//! duration_s = 0.25
//! lateral_jerk_m_s3 = -392.266
//! ```
//! Circle (origin = centre) with a sideslip for heading studies:
//! ```toml
//! [trajectory]
//! kind = "circle"
//! lat_deg = 35.0
//! lon_deg = 139.0
//! height_m = 50.0
//! radius_m = 50.0
//! speed_m_s = 15.0
//! clockwise = true              # default
//! start_bearing_deg = 0.0       # start point's bearing from the centre (default 0 = north)
//! attitude = { mode = "velocity", sideslip_deg = 2.0 }
//! ```
//! Figure-eight (origin = crossing point, lobes along `axis_heading_deg`):
//! ```toml
//! [trajectory]
//! kind = "figure_eight"
//! lat_deg = 35.0
//! lon_deg = 139.0
//! height_m = 50.0
//! radius_m = 100.0              # curvature radius at the lobe tips (= half-length of the eight)
//! speed_m_s = 20.0              # speed at the lobe tips (sqrt(2) x faster at the crossing)
//! ```
//! Waypoints (natural cubic spline through the points, C2):
//! ```toml
//! [trajectory]
//! kind = "waypoints"
//! file = "drive.csv"            # columns time_s,lat_deg,lon_deg,height_m; relative to the scenario
//! ```
//!
//! Units: SI (s, m, m/s, m/s^2, m/s^3, rad, rad/s) inside; degrees only in the configuration.
//! References: Groves, *Principles of GNSS, Inertial, and Multisensor Integrated Navigation
//! Systems*, 2nd ed., sec. 2.2 (frames), 2.4 (Euler angles, eq. 2.22 Euler-rate to body-rate
//! relation), 2.5 (kinematics); NIMA TR8350.2 (WGS-84).

use crate::frames::{Body, Ecef, Lla, Ned, Position, Rotation, Vector, OMEGA_EARTH_RAD_S};
use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Standard gravity used for the coordinated-turn bank angle, m/s^2 (CGPM 1901).
pub const STANDARD_GRAVITY_M_S2: f64 = 9.806_65;

/// Node spacing of the integrated (segments) trajectory, s.
const SEGMENT_NODE_STEP_S: f64 = 0.02;
/// RK4 sub-steps per node interval.
const SEGMENT_RK4_SUBSTEPS: usize = 4;
/// Lowest speed at which a lateral or vertical acceleration may act, m/s.
const MIN_TURNING_SPEED_M_S: f64 = 0.1;
/// Lowest horizontal speed for which heading can follow the velocity, m/s.
const MIN_FOLLOW_SPEED_M_S: f64 = 0.05;

/// Kinematic state of the vehicle body at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyState {
    /// Time from scenario start, s.
    pub t_s: f64,
    /// Position of the body origin (antenna reference point), ECEF.
    pub position: Position<Ecef>,
    /// Velocity with respect to the Earth, ECEF axes.
    pub velocity_m_s: Vector<Ecef>,
    /// Acceleration with respect to the Earth (second time derivative of the ECEF position).
    pub acceleration_m_s2: Vector<Ecef>,
    /// Jerk with respect to the Earth (third time derivative of the ECEF position).
    pub jerk_m_s3: Vector<Ecef>,
    /// Rotation body -> ECEF (`v_e = attitude * v_b`); body axes x forward, y right, z down.
    pub attitude: UnitQuaternion<f64>,
    /// Angular rate of the body with respect to inertial space, body axes (`omega_ib^b`).
    pub angular_rate_rad_s: Vector3<f64>,
}

impl BodyState {
    /// Angular rate of the body with respect to the Earth, body axes (`omega_eb^b`).
    pub fn angular_rate_wrt_earth_rad_s(&self) -> Vector3<f64> {
        self.angular_rate_rad_s
            - self.attitude.inverse() * Vector3::new(0.0, 0.0, OMEGA_EARTH_RAD_S)
    }

    /// Rotation body -> ECEF as a typed rotation (`C_b^e`).
    pub fn attitude_ecef(&self) -> Rotation<Body, Ecef> {
        Rotation::from_quaternion(self.attitude)
    }

    /// Rotation body -> local NED frame at the current position (`C_b^n`).
    pub fn attitude_ned(&self) -> Rotation<Body, Ned> {
        self.position.to_lla().ned_to_ecef().inverse() * self.attitude_ecef()
    }

    /// (roll, pitch, heading) of the body relative to the NED frame at the current position, rad.
    pub fn euler_ned_rad(&self) -> (f64, f64, f64) {
        self.attitude_ned().to_euler_rad()
    }

    /// Position and velocity (w.r.t. the Earth, ECEF) of a point fixed to the body at
    /// `lever_arm_body_m` (body axes x fwd, y right, z down) from the body origin, e.g. a second
    /// antenna: `r + C_b^e l`, `v + C_b^e (omega_eb x l)`.
    pub fn lever_arm_point(
        &self,
        lever_arm_body_m: &Vector3<f64>,
    ) -> (Position<Ecef>, Vector<Ecef>) {
        let l_e = self.attitude * lever_arm_body_m;
        let w = self.angular_rate_wrt_earth_rad_s();
        (
            self.position + Vector::from_vec(l_e),
            self.velocity_m_s + Vector::from_vec(self.attitude * w.cross(lever_arm_body_m)),
        )
    }

    /// (roll, pitch, heading) relative to the trajectory's local-level frame, given its origin.
    pub fn euler_local_rad(&self, origin: &Lla) -> (f64, f64, f64) {
        (origin.ned_to_ecef().inverse() * self.attitude_ecef()).to_euler_rad()
    }
}

/// A vehicle trajectory, evaluated at any time from scenario start.
pub trait Trajectory: Send + Sync {
    /// The body state at `t_s` seconds from scenario start. Defined for every `t_s`; outside
    /// the described motion the vehicle keeps its final (or initial) velocity.
    fn state(&self, t_s: f64) -> BodyState;
    /// Geodetic origin of the local-level frame the trajectory is laid out in.
    fn origin(&self) -> Lla;
    /// End of the described motion, s from scenario start (`None`: the motion is defined for
    /// all time, as for static, constant-velocity, circle and figure-eight trajectories).
    /// After the end, segments and waypoints continue at constant velocity with zero
    /// acceleration and the vehicle level, so a scenario should not outlast it.
    fn end_s(&self) -> Option<f64> {
        None
    }
    /// Sorted times (s) at which a derivative of the motion steps (segment boundaries, spline
    /// knots): acceleration or jerk, and with them the angular rate, may jump there. Anything
    /// that integrates the trajectory (IMU synthesis) splits its quadrature at these times.
    fn breakpoints_s(&self) -> &[f64] {
        &[]
    }
}

/// Why a trajectory configuration could not be built.
#[derive(Debug, thiserror::Error)]
pub enum TrajectoryError {
    /// A configuration field is out of range or inconsistent with another.
    #[error("trajectory field `{field}`: {reason}")]
    InvalidField { field: String, reason: String },
    /// The waypoint file could not be read.
    #[error("waypoint file {path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// The waypoints as a whole are unusable (too few, or the path they describe cannot be
    /// followed with the requested attitude).
    #[error("waypoint file {path}: {reason}")]
    Waypoints { path: PathBuf, reason: String },
    /// A waypoint line is malformed.
    #[error("waypoint file {path}, line {line}: {reason}")]
    Csv {
        path: PathBuf,
        line: usize,
        reason: String,
    },
}

fn invalid(field: impl Into<String>, reason: impl Into<String>) -> TrajectoryError {
    TrajectoryError::InvalidField {
        field: field.into(),
        reason: reason.into(),
    }
}

/// How the attitude is defined.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "mode", rename_all = "snake_case", deny_unknown_fields)]
pub enum AttitudeConfig {
    /// Heading = track − sideslip, pitch = flight-path angle, roll = coordinated-turn bank
    /// (or 0 with `bank = false`: a skid-to-turn vehicle that stays wings-level and feels the
    /// lateral acceleration as a side force).
    Velocity {
        /// Angle from the body x axis to the velocity, positive when the velocity points to the
        /// right of the nose, degrees.
        #[serde(default)]
        sideslip_deg: f64,
        /// Bank into turns (default true).
        #[serde(default = "default_true")]
        bank: bool,
    },
    /// A constant attitude relative to the local-level frame, degrees.
    Fixed {
        #[serde(default)]
        heading_deg: f64,
        #[serde(default)]
        pitch_deg: f64,
        #[serde(default)]
        roll_deg: f64,
    },
}

/// Trajectory configuration (the `[trajectory]` table of a scenario).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum TrajectoryConfig {
    Static(StaticConfig),
    ConstantVelocity(ConstantVelocityConfig),
    Segments(SegmentsConfig),
    Circle(CircleConfig),
    FigureEight(FigureEightConfig),
    Waypoints(WaypointsConfig),
}

/// A fixed point. Attitude defaults to fixed at heading 0 (north), level.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StaticConfig {
    pub lat_deg: f64,
    pub lon_deg: f64,
    #[serde(default)]
    pub height_m: f64,
    #[serde(default)]
    pub attitude: Option<AttitudeConfig>,
}

/// Straight line at constant speed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ConstantVelocityConfig {
    pub lat_deg: f64,
    pub lon_deg: f64,
    #[serde(default)]
    pub height_m: f64,
    pub speed_m_s: f64,
    /// Track angle, clockwise from north, degrees.
    #[serde(default)]
    pub heading_deg: f64,
    /// Flight-path angle above the horizontal, degrees.
    #[serde(default)]
    pub climb_deg: f64,
    #[serde(default)]
    pub attitude: Option<AttitudeConfig>,
}

/// Piecewise constant-acceleration / constant-jerk motion in the path frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SegmentsConfig {
    pub lat_deg: f64,
    pub lon_deg: f64,
    #[serde(default)]
    pub height_m: f64,
    #[serde(default)]
    pub initial_speed_m_s: f64,
    /// Initial track angle, clockwise from north, degrees.
    #[serde(default)]
    pub initial_heading_deg: f64,
    /// Initial flight-path angle, degrees.
    #[serde(default)]
    pub initial_climb_deg: f64,
    #[serde(default)]
    pub attitude: Option<AttitudeConfig>,
    pub segments: Vec<SegmentConfig>,
}

/// One segment. Each acceleration starts from its value at the end of the previous segment
/// (0 at the start) unless set here, then changes linearly with the segment's jerk.
/// Longitudinal acceleration is along the velocity; lateral acceleration is horizontal,
/// positive to the right (a right turn); vertical acceleration is normal to the velocity in the
/// vertical plane, positive up (a pull-up). Instead of a lateral acceleration, a turn rate
/// (heading rate, positive clockwise seen from above) and its rate of change may be given.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SegmentConfig {
    pub duration_s: f64,
    #[serde(default)]
    pub accel_m_s2: Option<f64>,
    #[serde(default)]
    pub jerk_m_s3: f64,
    #[serde(default)]
    pub lateral_accel_m_s2: Option<f64>,
    #[serde(default)]
    pub lateral_jerk_m_s3: Option<f64>,
    #[serde(default)]
    pub turn_rate_deg_s: Option<f64>,
    #[serde(default)]
    pub turn_accel_deg_s2: Option<f64>,
    #[serde(default)]
    pub vertical_accel_m_s2: Option<f64>,
    #[serde(default)]
    pub vertical_jerk_m_s3: f64,
}

/// A horizontal circle at constant speed around the origin.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CircleConfig {
    pub lat_deg: f64,
    pub lon_deg: f64,
    #[serde(default)]
    pub height_m: f64,
    pub radius_m: f64,
    pub speed_m_s: f64,
    #[serde(default = "default_true")]
    pub clockwise: bool,
    /// Bearing of the start point from the centre, clockwise from north, degrees.
    #[serde(default)]
    pub start_bearing_deg: f64,
    #[serde(default)]
    pub attitude: Option<AttitudeConfig>,
}

/// A horizontal figure-eight (lemniscate of Gerono) through the origin.
/// Along the axis `x = R sin(w t)`, across it `y = (R/2) sin(2 w t)`, `w = speed / R`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FigureEightConfig {
    pub lat_deg: f64,
    pub lon_deg: f64,
    #[serde(default)]
    pub height_m: f64,
    /// Radius of curvature at the lobe tips (half the length of the eight), m.
    pub radius_m: f64,
    /// Speed at the lobe tips (sqrt(2) times this at the crossing), m/s.
    pub speed_m_s: f64,
    /// Direction of the long axis, clockwise from north, degrees.
    #[serde(default)]
    pub axis_heading_deg: f64,
    #[serde(default)]
    pub attitude: Option<AttitudeConfig>,
}

/// Waypoints from a CSV file, interpolated by a natural cubic spline (C2: continuous
/// acceleration, piecewise-constant jerk). Before the first / after the last point the
/// vehicle continues at the end velocity. The local-level origin is the first waypoint.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WaypointsConfig {
    /// CSV with columns `time_s,lat_deg,lon_deg,height_m` (an optional header line, `#`
    /// comments); relative paths are resolved against the base directory given to
    /// [`TrajectoryConfig::build_in`].
    pub file: PathBuf,
    #[serde(default)]
    pub attitude: Option<AttitudeConfig>,
}

fn default_true() -> bool {
    true
}

impl TrajectoryConfig {
    /// Build the trajectory; relative waypoint paths are taken from the working directory.
    pub fn build(&self) -> Result<Box<dyn Trajectory>, TrajectoryError> {
        self.build_in(Path::new("."))
    }

    /// Build the trajectory; relative waypoint paths are resolved against `base_dir`
    /// (normally the scenario file's directory).
    pub fn build_in(&self, base_dir: &Path) -> Result<Box<dyn Trajectory>, TrajectoryError> {
        match self {
            TrajectoryConfig::Static(c) => {
                let origin = origin(c.lat_deg, c.lon_deg, c.height_m)?;
                let att = attitude_mode(c.attitude, true)?;
                if let AttitudeMode::Velocity { .. } = att {
                    return Err(invalid(
                        "attitude.mode",
                        "a static trajectory has no velocity to follow; use mode = \"fixed\"",
                    ));
                }
                Ok(Box::new(LocalTrajectory::new(origin, Motion::Static, att)))
            }
            TrajectoryConfig::ConstantVelocity(c) => {
                let origin = origin(c.lat_deg, c.lon_deg, c.height_m)?;
                finite_nonneg("speed_m_s", c.speed_m_s)?;
                finite("heading_deg", c.heading_deg)?;
                if !(c.climb_deg.is_finite() && c.climb_deg.abs() < 90.0) {
                    return Err(invalid(
                        "climb_deg",
                        format!("expected |climb| < 90 deg, got {}", c.climb_deg),
                    ));
                }
                let att = attitude_mode(c.attitude, false)?;
                if c.speed_m_s < MIN_FOLLOW_SPEED_M_S
                    && matches!(att, AttitudeMode::Velocity { .. })
                {
                    return Err(invalid(
                        "speed_m_s",
                        "too slow for the attitude to follow the velocity; use attitude mode = \"fixed\"",
                    ));
                }
                let v =
                    c.speed_m_s * unit_path(c.heading_deg.to_radians(), c.climb_deg.to_radians());
                Ok(Box::new(LocalTrajectory::new(
                    origin,
                    Motion::ConstantVelocity { v },
                    att,
                )))
            }
            TrajectoryConfig::Circle(c) => {
                let origin = origin(c.lat_deg, c.lon_deg, c.height_m)?;
                finite_pos("radius_m", c.radius_m)?;
                finite_pos("speed_m_s", c.speed_m_s)?;
                finite("start_bearing_deg", c.start_bearing_deg)?;
                let att = attitude_mode(c.attitude, false)?;
                let sign = if c.clockwise { 1.0 } else { -1.0 };
                Ok(Box::new(LocalTrajectory::new(
                    origin,
                    Motion::Circle {
                        radius_m: c.radius_m,
                        rate_rad_s: sign * c.speed_m_s / c.radius_m,
                        bearing0_rad: c.start_bearing_deg.to_radians(),
                    },
                    att,
                )))
            }
            TrajectoryConfig::FigureEight(c) => {
                let origin = origin(c.lat_deg, c.lon_deg, c.height_m)?;
                finite_pos("radius_m", c.radius_m)?;
                finite_pos("speed_m_s", c.speed_m_s)?;
                finite("axis_heading_deg", c.axis_heading_deg)?;
                let att = attitude_mode(c.attitude, false)?;
                Ok(Box::new(LocalTrajectory::new(
                    origin,
                    Motion::FigureEight {
                        radius_m: c.radius_m,
                        rate_rad_s: c.speed_m_s / c.radius_m,
                        axis_rad: c.axis_heading_deg.to_radians(),
                    },
                    att,
                )))
            }
            TrajectoryConfig::Segments(c) => {
                let origin = origin(c.lat_deg, c.lon_deg, c.height_m)?;
                let att = attitude_mode(c.attitude, false)?;
                let seg = SegmentMotion::new(c)?;
                Ok(Box::new(LocalTrajectory::new(
                    origin,
                    Motion::Segments(Box::new(seg)),
                    att,
                )))
            }
            TrajectoryConfig::Waypoints(c) => {
                let path = if c.file.is_absolute() {
                    c.file.clone()
                } else {
                    base_dir.join(&c.file)
                };
                let points = read_waypoints(&path)?;
                let att = attitude_mode(c.attitude, false)?;
                let (origin, spline) = WaypointSpline::new(&path, &points)?;
                if matches!(att, AttitudeMode::Velocity { .. }) {
                    spline.check_moving(&path)?;
                }
                Ok(Box::new(LocalTrajectory::new(
                    origin,
                    Motion::Waypoints(Box::new(spline)),
                    att,
                )))
            }
        }
    }
}

fn finite(field: &str, x: f64) -> Result<f64, TrajectoryError> {
    if x.is_finite() {
        Ok(x)
    } else {
        Err(invalid(field, "expected a finite number"))
    }
}

fn finite_nonneg(field: &str, x: f64) -> Result<f64, TrajectoryError> {
    if x.is_finite() && x >= 0.0 {
        Ok(x)
    } else {
        Err(invalid(
            field,
            format!("expected a finite number >= 0, got {x}"),
        ))
    }
}

fn finite_pos(field: &str, x: f64) -> Result<f64, TrajectoryError> {
    if x.is_finite() && x > 0.0 {
        Ok(x)
    } else {
        Err(invalid(
            field,
            format!("expected a finite number > 0, got {x}"),
        ))
    }
}

fn origin(lat_deg: f64, lon_deg: f64, height_m: f64) -> Result<Lla, TrajectoryError> {
    if !(lat_deg.is_finite() && (-90.0..=90.0).contains(&lat_deg)) {
        return Err(invalid(
            "lat_deg",
            format!("expected -90..=90, got {lat_deg}"),
        ));
    }
    if !(lon_deg.is_finite() && (-180.0..=360.0).contains(&lon_deg)) {
        return Err(invalid(
            "lon_deg",
            format!("expected -180..=360, got {lon_deg}"),
        ));
    }
    if !(height_m.is_finite() && (-10_000.0..=1.0e8).contains(&height_m)) {
        return Err(invalid(
            "height_m",
            format!("expected -10 km..100000 km, got {height_m}"),
        ));
    }
    Ok(Lla::from_deg(lat_deg, lon_deg, height_m))
}

/// Attitude definition resolved to radians.
#[derive(Debug, Clone, Copy, PartialEq)]
enum AttitudeMode {
    Velocity { sideslip_rad: f64, bank: bool },
    Fixed { roll: f64, pitch: f64, heading: f64 },
}

fn attitude_mode(
    cfg: Option<AttitudeConfig>,
    is_static: bool,
) -> Result<AttitudeMode, TrajectoryError> {
    match cfg {
        None if is_static => Ok(AttitudeMode::Fixed {
            roll: 0.0,
            pitch: 0.0,
            heading: 0.0,
        }),
        None => Ok(AttitudeMode::Velocity {
            sideslip_rad: 0.0,
            bank: true,
        }),
        Some(AttitudeConfig::Velocity { sideslip_deg, bank }) => {
            if !(sideslip_deg.is_finite() && sideslip_deg.abs() < 90.0) {
                return Err(invalid(
                    "attitude.sideslip_deg",
                    format!("expected |sideslip| < 90 deg, got {sideslip_deg}"),
                ));
            }
            Ok(AttitudeMode::Velocity {
                sideslip_rad: sideslip_deg.to_radians(),
                bank,
            })
        }
        Some(AttitudeConfig::Fixed {
            heading_deg,
            pitch_deg,
            roll_deg,
        }) => {
            finite("attitude.heading_deg", heading_deg)?;
            finite("attitude.roll_deg", roll_deg)?;
            if !(pitch_deg.is_finite() && pitch_deg.abs() < 90.0) {
                return Err(invalid(
                    "attitude.pitch_deg",
                    format!("expected |pitch| < 90 deg, got {pitch_deg}"),
                ));
            }
            Ok(AttitudeMode::Fixed {
                roll: roll_deg.to_radians(),
                pitch: pitch_deg.to_radians(),
                heading: heading_deg.to_radians(),
            })
        }
    }
}

/// Unit vector of a path with track `psi` and flight-path angle `gamma`, NED.
fn unit_path(psi: f64, gamma: f64) -> Vector3<f64> {
    let (sp, cp) = psi.sin_cos();
    let (sg, cg) = gamma.sin_cos();
    Vector3::new(cg * cp, cg * sp, -sg)
}

/// Local-level kinematics (NED at the origin) up to jerk.
#[derive(Debug, Clone, Copy)]
struct LocalKin {
    p: Vector3<f64>,
    v: Vector3<f64>,
    a: Vector3<f64>,
    j: Vector3<f64>,
}

/// Euler angles (z-y-x) relative to the local-level frame and their time derivatives.
#[derive(Debug, Clone, Copy)]
struct Euler {
    roll: f64,
    pitch: f64,
    heading: f64,
    roll_rate: f64,
    pitch_rate: f64,
    heading_rate: f64,
}

impl Euler {
    fn fixed(roll: f64, pitch: f64, heading: f64) -> Euler {
        Euler {
            roll,
            pitch,
            heading,
            roll_rate: 0.0,
            pitch_rate: 0.0,
            heading_rate: 0.0,
        }
    }

    /// Body rate with respect to the local-level frame, body axes (Groves eq. 2.56 inverse).
    fn body_rate(&self) -> Vector3<f64> {
        let (sr, cr) = self.roll.sin_cos();
        let (sp, cp) = self.pitch.sin_cos();
        Vector3::new(
            self.roll_rate - self.heading_rate * sp,
            self.pitch_rate * cr + self.heading_rate * cp * sr,
            -self.pitch_rate * sr + self.heading_rate * cp * cr,
        )
    }
}

/// Bank angle and its rate for a horizontal lateral acceleration `a_lat` and its rate.
fn bank(a_lat: f64, a_lat_rate: f64) -> (f64, f64) {
    let g = STANDARD_GRAVITY_M_S2;
    (a_lat.atan2(g), g * a_lat_rate / (g * g + a_lat * a_lat))
}

/// Attitude that follows the velocity of `k` (track, flight-path angle, coordinated bank).
fn follow_velocity(k: &LocalKin, sideslip_rad: f64) -> Euler {
    let (vn, ve, vd) = (k.v.x, k.v.y, k.v.z);
    let (an, ae, ad) = (k.a.x, k.a.y, k.a.z);
    let (jn, je) = (k.j.x, k.j.y);
    let vh2 = vn * vn + ve * ve;
    let vh = vh2.sqrt();
    if vh < 1e-9 {
        return Euler::fixed(0.0, 0.0, -sideslip_rad);
    }
    let heading = ve.atan2(vn);
    let cross = vn * ae - ve * an;
    let heading_rate = cross / vh2;
    let vh_rate = (vn * an + ve * ae) / vh;
    let pitch = (-vd).atan2(vh);
    let pitch_rate = (vh * (-ad) + vd * vh_rate) / (vh2 + vd * vd);
    let a_lat = cross / vh;
    let a_lat_rate = (vn * je - ve * jn) / vh - a_lat * vh_rate / vh;
    let (roll, roll_rate) = bank(a_lat, a_lat_rate);
    Euler {
        roll,
        pitch,
        heading: heading - sideslip_rad,
        roll_rate,
        pitch_rate,
        heading_rate,
    }
}

/// The motion models, all in the local-level frame.
enum Motion {
    Static,
    ConstantVelocity {
        v: Vector3<f64>,
    },
    Circle {
        radius_m: f64,
        rate_rad_s: f64,
        bearing0_rad: f64,
    },
    FigureEight {
        radius_m: f64,
        rate_rad_s: f64,
        axis_rad: f64,
    },
    Segments(Box<SegmentMotion>),
    Waypoints(Box<WaypointSpline>),
}

impl Motion {
    /// Kinematics and, when the motion defines it (segments), its own path-following attitude.
    fn eval(&self, t: f64, sideslip_rad: f64) -> (LocalKin, Option<Euler>) {
        let z = Vector3::zeros();
        match self {
            Motion::Static => (
                LocalKin {
                    p: z,
                    v: z,
                    a: z,
                    j: z,
                },
                None,
            ),
            Motion::ConstantVelocity { v } => (
                LocalKin {
                    p: v * t,
                    v: *v,
                    a: z,
                    j: z,
                },
                None,
            ),
            Motion::Circle {
                radius_m,
                rate_rad_s,
                bearing0_rad,
            } => {
                let (r, w) = (*radius_m, *rate_rad_s);
                let (s, c) = (bearing0_rad + w * t).sin_cos();
                let u = Vector3::new(c, s, 0.0);
                let du = Vector3::new(-s, c, 0.0);
                (
                    LocalKin {
                        p: r * u,
                        v: r * w * du,
                        a: -r * w * w * u,
                        j: -r * w * w * w * du,
                    },
                    None,
                )
            }
            Motion::FigureEight {
                radius_m,
                rate_rad_s,
                axis_rad,
            } => {
                let (r, w) = (*radius_m, *rate_rad_s);
                let (s1, c1) = (w * t).sin_cos();
                let (s2, c2) = (2.0 * w * t).sin_cos();
                // Along-axis x and cross-axis y (to the right of the axis).
                let x = [r * s1, r * w * c1, -r * w * w * s1, -r * w * w * w * c1];
                let y = [
                    0.5 * r * s2,
                    r * w * c2,
                    -2.0 * r * w * w * s2,
                    -4.0 * r * w * w * w * c2,
                ];
                let (sa, ca) = axis_rad.sin_cos();
                let along = Vector3::new(ca, sa, 0.0);
                let right = Vector3::new(-sa, ca, 0.0);
                let m = |i: usize| along * x[i] + right * y[i];
                (
                    LocalKin {
                        p: m(0),
                        v: m(1),
                        a: m(2),
                        j: m(3),
                    },
                    None,
                )
            }
            Motion::Segments(s) => {
                let (k, e) = s.eval(t, sideslip_rad);
                (k, Some(e))
            }
            Motion::Waypoints(w) => (w.eval(t), None),
        }
    }
}

/// A motion laid out in the local-level frame at `origin`, mapped to ECEF.
struct LocalTrajectory {
    origin: Lla,
    origin_ecef: Position<Ecef>,
    c_l_e: Matrix3<f64>,
    q_l_e: UnitQuaternion<f64>,
    motion: Motion,
    attitude: AttitudeMode,
    breakpoints: Vec<f64>,
}

impl LocalTrajectory {
    fn new(origin: Lla, motion: Motion, attitude: AttitudeMode) -> LocalTrajectory {
        let c_l_e = origin.ned_to_ecef_matrix();
        let breakpoints = match &motion {
            Motion::Segments(s) => {
                let mut b: Vec<f64> = s.segments.iter().map(|g| g.t0).collect();
                b.push(s.end_t);
                b
            }
            Motion::Waypoints(w) => w.times.clone(),
            _ => Vec::new(),
        };
        LocalTrajectory {
            breakpoints,
            origin,
            origin_ecef: origin.to_ecef(),
            c_l_e,
            q_l_e: *origin.ned_to_ecef().quaternion(),
            motion,
            attitude,
        }
    }
}

impl Trajectory for LocalTrajectory {
    fn state(&self, t_s: f64) -> BodyState {
        let sideslip = match self.attitude {
            AttitudeMode::Velocity { sideslip_rad, .. } => sideslip_rad,
            AttitudeMode::Fixed { .. } => 0.0,
        };
        let (k, own) = self.motion.eval(t_s, sideslip);
        let euler = match self.attitude {
            AttitudeMode::Fixed {
                roll,
                pitch,
                heading,
            } => Euler::fixed(roll, pitch, heading),
            AttitudeMode::Velocity { sideslip_rad, bank } => {
                let mut e = own.unwrap_or_else(|| follow_velocity(&k, sideslip_rad));
                if !bank {
                    e.roll = 0.0;
                    e.roll_rate = 0.0;
                }
                e
            }
        };
        let q_b_l = *Rotation::<Body, Ned>::from_euler_rad(euler.roll, euler.pitch, euler.heading)
            .quaternion();
        let attitude = self.q_l_e * q_b_l;
        let omega_lb = euler.body_rate();
        let omega_ie_b = attitude.inverse() * Vector3::new(0.0, 0.0, OMEGA_EARTH_RAD_S);
        BodyState {
            t_s,
            position: self.origin_ecef + Vector::from_vec(self.c_l_e * k.p),
            velocity_m_s: Vector::from_vec(self.c_l_e * k.v),
            acceleration_m_s2: Vector::from_vec(self.c_l_e * k.a),
            jerk_m_s3: Vector::from_vec(self.c_l_e * k.j),
            attitude,
            angular_rate_rad_s: omega_lb + omega_ie_b,
        }
    }

    fn origin(&self) -> Lla {
        self.origin
    }

    fn breakpoints_s(&self) -> &[f64] {
        &self.breakpoints
    }

    fn end_s(&self) -> Option<f64> {
        match &self.motion {
            Motion::Segments(s) => Some(s.end_t),
            Motion::Waypoints(w) => w.times.last().copied(),
            _ => None,
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Segments
// ---------------------------------------------------------------------------------------------

/// How the lateral channel of a segment is specified.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Lateral {
    /// Lateral acceleration `a0 + jerk * tau`, m/s^2.
    Accel { a0: f64, jerk: f64 },
    /// Turn rate `r0 + rate * tau`, rad/s.
    TurnRate { r0: f64, rate: f64 },
}

/// One segment resolved to SI, with its start time and initial integrated state.
#[derive(Debug, Clone)]
struct Segment {
    t0: f64,
    duration: f64,
    v0: f64,
    a0: f64,
    jerk: f64,
    lateral: Lateral,
    n0: f64,
    n_jerk: f64,
    /// Integrated state [psi, gamma, pN, pE, pD] at nodes `t0 + k * node_step`, the last
    /// node at the segment end.
    nodes: Vec<[f64; 5]>,
    node_step: f64,
}

/// Path-frame scalars and their derivatives at one instant of a segment.
#[derive(Debug, Clone, Copy)]
struct PathScalars {
    v: f64,
    a_long: f64,
    j_long: f64,
    a_lat: f64,
    a_lat_rate: f64,
    a_nrm: f64,
    a_nrm_rate: f64,
}

impl Segment {
    fn scalars(&self, tau: f64, gamma: f64) -> PathScalars {
        let v = self.v0 + self.a0 * tau + 0.5 * self.jerk * tau * tau;
        let a_long = self.a0 + self.jerk * tau;
        let a_nrm = self.n0 + self.n_jerk * tau;
        let (a_lat, a_lat_rate) = match self.lateral {
            Lateral::Accel { a0, jerk } => (a0 + jerk * tau, jerk),
            Lateral::TurnRate { r0, rate } => {
                let r = r0 + rate * tau;
                let cg = gamma.cos();
                let gamma_rate = if v > 0.0 { a_nrm / v } else { 0.0 };
                let vh_rate = a_long * cg - v * gamma.sin() * gamma_rate;
                (v * cg * r, vh_rate * r + v * cg * rate)
            }
        };
        PathScalars {
            v,
            a_long,
            j_long: self.jerk,
            a_lat,
            a_lat_rate,
            a_nrm,
            a_nrm_rate: self.n_jerk,
        }
    }

    /// Heading and flight-path angle rates.
    fn angle_rates(&self, tau: f64, gamma: f64, s: &PathScalars) -> (f64, f64) {
        let psi_rate = match self.lateral {
            Lateral::TurnRate { r0, rate } => r0 + rate * tau,
            Lateral::Accel { .. } => {
                let vh = s.v * gamma.cos();
                if vh > 0.0 {
                    s.a_lat / vh
                } else {
                    0.0
                }
            }
        };
        let gamma_rate = if s.v > 0.0 { s.a_nrm / s.v } else { 0.0 };
        (psi_rate, gamma_rate)
    }

    fn rhs(&self, tau: f64, y: &[f64; 5]) -> [f64; 5] {
        let s = self.scalars(tau, y[1]);
        let (pr, gr) = self.angle_rates(tau, y[1], &s);
        let v = s.v * unit_path(y[0], y[1]);
        [pr, gr, v.x, v.y, v.z]
    }

    fn rk4(&self, tau: f64, y: &[f64; 5], h: f64) -> [f64; 5] {
        let add = |a: &[f64; 5], b: &[f64; 5], s: f64| {
            let mut o = [0.0; 5];
            for i in 0..5 {
                o[i] = a[i] + s * b[i];
            }
            o
        };
        let k1 = self.rhs(tau, y);
        let k2 = self.rhs(tau + 0.5 * h, &add(y, &k1, 0.5 * h));
        let k3 = self.rhs(tau + 0.5 * h, &add(y, &k2, 0.5 * h));
        let k4 = self.rhs(tau + h, &add(y, &k3, h));
        let mut o = [0.0; 5];
        for i in 0..5 {
            o[i] = y[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
        o
    }

    /// Fill the node table from the initial state `y0`.
    fn integrate(&mut self, y0: [f64; 5]) {
        let n = (self.duration / SEGMENT_NODE_STEP_S).ceil().max(1.0) as usize;
        self.node_step = self.duration / n as f64;
        self.nodes.clear();
        self.nodes.push(y0);
        let h = self.node_step / SEGMENT_RK4_SUBSTEPS as f64;
        let mut y = y0;
        for k in 0..n {
            for m in 0..SEGMENT_RK4_SUBSTEPS {
                let tau = k as f64 * self.node_step + m as f64 * h;
                y = self.rk4(tau, &y, h);
            }
            self.nodes.push(y);
        }
    }

    /// First and second derivatives of the integrated state at (`tau`, `y`).
    fn derivs(&self, tau: f64, y: &[f64; 5]) -> ([f64; 5], [f64; 5]) {
        let (k, e) = self.kinematics(tau, y[0], y[1], 0.0);
        let d1 = [e.heading_rate, e.pitch_rate, k.v.x, k.v.y, k.v.z];
        let s = self.scalars(tau, y[1]);
        let (pr, gr) = (e.heading_rate, e.pitch_rate);
        // psi'' and gamma'' by the chain rule.
        let psi_acc = match self.lateral {
            Lateral::TurnRate { rate, .. } => rate,
            Lateral::Accel { .. } => {
                let cg = y[1].cos();
                let vh = s.v * cg;
                if vh > 0.0 {
                    let vh_rate = s.a_long * cg - s.v * y[1].sin() * gr;
                    (s.a_lat_rate - pr * vh_rate) / vh
                } else {
                    0.0
                }
            }
        };
        let gamma_acc = if s.v > 0.0 {
            (s.a_nrm_rate - gr * s.a_long) / s.v
        } else {
            0.0
        };
        let d2 = [psi_acc, gamma_acc, k.a.x, k.a.y, k.a.z];
        (d1, d2)
    }

    /// Velocity, acceleration, jerk and path attitude for heading `psi`, flight-path `gamma`.
    fn kinematics(&self, tau: f64, psi: f64, gamma: f64, sideslip: f64) -> (LocalKin, Euler) {
        let s = self.scalars(tau, gamma);
        let (pr, gr) = self.angle_rates(tau, gamma, &s);
        let (sp, cp) = psi.sin_cos();
        let (sg, cg) = gamma.sin_cos();
        let u = Vector3::new(cg * cp, cg * sp, -sg);
        let e_r = Vector3::new(-sp, cp, 0.0);
        let e_n = Vector3::new(-sg * cp, -sg * sp, -cg);
        let u_dot = pr * Vector3::new(-cg * sp, cg * cp, 0.0) + gr * e_n;
        let e_r_dot = pr * Vector3::new(-cp, -sp, 0.0);
        let e_n_dot =
            pr * Vector3::new(sg * sp, -sg * cp, 0.0) + gr * Vector3::new(-cg * cp, -cg * sp, sg);
        let v = s.v * u;
        let a = s.a_long * u + s.a_lat * e_r + s.a_nrm * e_n;
        let j = s.j_long * u
            + s.a_long * u_dot
            + s.a_lat_rate * e_r
            + s.a_lat * e_r_dot
            + s.a_nrm_rate * e_n
            + s.a_nrm * e_n_dot;
        let (roll, roll_rate) = bank(s.a_lat, s.a_lat_rate);
        (
            LocalKin {
                p: Vector3::zeros(),
                v,
                a,
                j,
            },
            Euler {
                roll,
                pitch: gamma,
                heading: psi - sideslip,
                roll_rate,
                pitch_rate: gr,
                heading_rate: pr,
            },
        )
    }

    /// State at `tau` in [0, duration] by quintic Hermite interpolation between nodes.
    fn eval(&self, tau: f64, sideslip: f64) -> (LocalKin, Euler) {
        let n = self.nodes.len() - 1;
        let k = ((tau / self.node_step).floor().max(0.0) as usize).min(n - 1);
        let ta = k as f64 * self.node_step;
        let tb = if k + 1 == n {
            self.duration
        } else {
            (k + 1) as f64 * self.node_step
        };
        let h = tb - ta;
        let ya = &self.nodes[k];
        let yb = &self.nodes[k + 1];
        let (da1, da2) = self.derivs(ta, ya);
        let (db1, db2) = self.derivs(tb, yb);
        let s = ((tau - ta) / h).clamp(0.0, 1.0);
        let mut y = [0.0; 5];
        for i in 0..5 {
            y[i] = quintic_hermite(s, h, [ya[i], da1[i], da2[i]], [yb[i], db1[i], db2[i]]);
        }
        let (mut kin, euler) = self.kinematics(tau, y[0], y[1], sideslip);
        kin.p = Vector3::new(y[2], y[3], y[4]);
        (kin, euler)
    }

    fn end_state(&self) -> [f64; 5] {
        self.nodes[self.nodes.len() - 1]
    }
}

/// Quintic Hermite interpolation at `s` in [0, 1] over an interval of length `h`, from value,
/// first and second derivative at both ends.
fn quintic_hermite(s: f64, h: f64, a: [f64; 3], b: [f64; 3]) -> f64 {
    let s2 = s * s;
    let s3 = s2 * s;
    let s4 = s3 * s;
    let s5 = s4 * s;
    let h00 = 1.0 - 10.0 * s3 + 15.0 * s4 - 6.0 * s5;
    let h10 = s - 6.0 * s3 + 8.0 * s4 - 3.0 * s5;
    let h20 = 0.5 * (s2 - 3.0 * s3 + 3.0 * s4 - s5);
    let h01 = 10.0 * s3 - 15.0 * s4 + 6.0 * s5;
    let h11 = -4.0 * s3 + 7.0 * s4 - 3.0 * s5;
    let h21 = 0.5 * (s3 - 2.0 * s4 + s5);
    h00 * a[0]
        + h10 * h * a[1]
        + h20 * h * h * a[2]
        + h01 * b[0]
        + h11 * h * b[1]
        + h21 * h * h * b[2]
}

/// Piecewise path-frame motion.
struct SegmentMotion {
    segments: Vec<Segment>,
    /// [psi, gamma, p] at t = 0 and at the end, and the speed at both ends.
    start: [f64; 5],
    v_start: f64,
    end_t: f64,
    end: [f64; 5],
    v_end: f64,
}

impl SegmentMotion {
    fn new(c: &SegmentsConfig) -> Result<SegmentMotion, TrajectoryError> {
        finite_nonneg("initial_speed_m_s", c.initial_speed_m_s)?;
        finite("initial_heading_deg", c.initial_heading_deg)?;
        if !(c.initial_climb_deg.is_finite() && c.initial_climb_deg.abs() < 90.0) {
            return Err(invalid("initial_climb_deg", "expected |climb| < 90 deg"));
        }
        let mut y = [
            c.initial_heading_deg.to_radians(),
            c.initial_climb_deg.to_radians(),
            0.0,
            0.0,
            0.0,
        ];
        let start = y;
        let mut t0 = 0.0;
        let mut v = c.initial_speed_m_s;
        let (mut a_long, mut a_lat, mut a_nrm, mut turn_rate) = (0.0, 0.0, 0.0, 0.0);
        let mut segments = Vec::with_capacity(c.segments.len());
        for (i, sc) in c.segments.iter().enumerate() {
            let f = |name: &str| format!("segments[{i}].{name}");
            finite_pos(&f("duration_s"), sc.duration_s)?;
            if let Some(x) = sc.accel_m_s2 {
                a_long = finite(&f("accel_m_s2"), x)?;
            }
            finite(&f("jerk_m_s3"), sc.jerk_m_s3)?;
            if let Some(x) = sc.vertical_accel_m_s2 {
                a_nrm = finite(&f("vertical_accel_m_s2"), x)?;
            }
            finite(&f("vertical_jerk_m_s3"), sc.vertical_jerk_m_s3)?;
            let turn_mode = sc.turn_rate_deg_s.is_some() || sc.turn_accel_deg_s2.is_some();
            let lat_mode = sc.lateral_accel_m_s2.is_some() || sc.lateral_jerk_m_s3.is_some();
            if turn_mode && lat_mode {
                return Err(invalid(
                    f("turn_rate_deg_s"),
                    "give either a turn rate (turn_rate_deg_s/turn_accel_deg_s2) or a lateral \
                     acceleration (lateral_accel_m_s2/lateral_jerk_m_s3), not both",
                ));
            }
            let lateral = if turn_mode {
                let r0 = match sc.turn_rate_deg_s {
                    Some(x) => finite(&f("turn_rate_deg_s"), x)?.to_radians(),
                    None => turn_rate,
                };
                let rate = finite(&f("turn_accel_deg_s2"), sc.turn_accel_deg_s2.unwrap_or(0.0))?
                    .to_radians();
                Lateral::TurnRate { r0, rate }
            } else {
                if let Some(x) = sc.lateral_accel_m_s2 {
                    a_lat = finite(&f("lateral_accel_m_s2"), x)?;
                }
                let jerk = finite(&f("lateral_jerk_m_s3"), sc.lateral_jerk_m_s3.unwrap_or(0.0))?;
                Lateral::Accel { a0: a_lat, jerk }
            };
            let mut seg = Segment {
                t0,
                duration: sc.duration_s,
                v0: v,
                a0: a_long,
                jerk: sc.jerk_m_s3,
                lateral,
                n0: a_nrm,
                n_jerk: sc.vertical_jerk_m_s3,
                nodes: Vec::new(),
                node_step: sc.duration_s,
            };
            // Speed must stay >= 0, and > MIN_TURNING_SPEED wherever the path bends.
            let bends = |tau: f64| {
                let s = seg.scalars(tau, 0.0);
                let lat = match seg.lateral {
                    Lateral::Accel { a0, jerk } => a0 + jerk * tau,
                    Lateral::TurnRate { .. } => 0.0,
                };
                lat.abs() > 0.0 || s.a_nrm.abs() > 0.0
            };
            let mut taus = vec![0.0, sc.duration_s];
            if sc.jerk_m_s3 != 0.0 {
                let tmin = -a_long / sc.jerk_m_s3;
                if tmin > 0.0 && tmin < sc.duration_s {
                    taus.push(tmin);
                }
            }
            let scan = 64;
            taus.extend((1..scan).map(|m| sc.duration_s * m as f64 / scan as f64));
            for &tau in &taus {
                let s = seg.scalars(tau, 0.0);
                if s.v < -1e-9 {
                    return Err(invalid(
                        f("accel_m_s2"),
                        format!(
                            "the speed becomes negative ({:.3} m/s at {:.3} s into the segment); \
                             reversing is not modelled",
                            s.v, tau
                        ),
                    ));
                }
                if s.v < MIN_TURNING_SPEED_M_S && bends(tau) {
                    return Err(invalid(
                        f("lateral_accel_m_s2"),
                        format!(
                            "a lateral or vertical acceleration acts at {:.3} m/s ({:.3} s into \
                             the segment); turning needs at least {MIN_TURNING_SPEED_M_S} m/s",
                            s.v, tau
                        ),
                    ));
                }
            }
            seg.integrate(y);
            y = seg.end_state();
            if y[1].abs() >= 0.5 * std::f64::consts::PI - 1e-3 {
                return Err(invalid(
                    f("vertical_accel_m_s2"),
                    "the flight-path angle reaches +-90 deg (vertical flight is not modelled)",
                ));
            }
            let end = seg.scalars(seg.duration, y[1]);
            v = end.v.max(0.0);
            a_long = end.a_long;
            a_nrm = end.a_nrm;
            a_lat = end.a_lat;
            turn_rate = seg.angle_rates(seg.duration, y[1], &end).0;
            t0 += sc.duration_s;
            segments.push(seg);
        }
        Ok(SegmentMotion {
            segments,
            start,
            v_start: c.initial_speed_m_s,
            end_t: t0,
            end: y,
            v_end: v,
        })
    }

    fn eval(&self, t: f64, sideslip: f64) -> (LocalKin, Euler) {
        if self.segments.is_empty() || t <= 0.0 || t >= self.end_t {
            let (y, v, dt) = if self.segments.is_empty() || t <= 0.0 {
                (self.start, self.v_start, t)
            } else {
                (self.end, self.v_end, t - self.end_t)
            };
            let u = unit_path(y[0], y[1]);
            let z = Vector3::zeros();
            let kin = LocalKin {
                p: Vector3::new(y[2], y[3], y[4]) + v * dt * u,
                v: v * u,
                a: z,
                j: z,
            };
            return (kin, Euler::fixed(0.0, y[1], y[0] - sideslip));
        }
        let i = self
            .segments
            .partition_point(|s| s.t0 <= t)
            .saturating_sub(1);
        let seg = &self.segments[i];
        seg.eval((t - seg.t0).min(seg.duration), sideslip)
    }
}

// ---------------------------------------------------------------------------------------------
// Waypoints
// ---------------------------------------------------------------------------------------------

fn read_waypoints(path: &Path) -> Result<Vec<[f64; 4]>, TrajectoryError> {
    let text = std::fs::read_to_string(path).map_err(|source| TrajectoryError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let csv_err = |line: usize, reason: String| TrajectoryError::Csv {
        path: path.to_path_buf(),
        line,
        reason,
    };
    let mut points = Vec::new();
    let mut past_first_line = false;
    for (n, raw) in text.lines().enumerate() {
        let line = raw.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        let parsed: Result<Vec<f64>, _> = fields.iter().map(|f| f.parse::<f64>()).collect();
        match parsed {
            Err(_)
                if !past_first_line
                    && points.is_empty()
                    && fields
                        .first()
                        .map(|f| f.starts_with("time"))
                        .unwrap_or(false) =>
            {
                // Header line.
                past_first_line = true;
            }
            Err(e) => {
                return Err(csv_err(
                    n + 1,
                    format!("expected 4 numbers time_s,lat_deg,lon_deg,height_m: {e}"),
                ))
            }
            Ok(vals) => {
                past_first_line = true;
                if vals.len() != 4 {
                    return Err(csv_err(
                        n + 1,
                        format!(
                            "expected 4 columns time_s,lat_deg,lon_deg,height_m, got {}",
                            vals.len()
                        ),
                    ));
                }
                if vals.iter().any(|x| !x.is_finite()) {
                    return Err(csv_err(n + 1, "non-finite value".into()));
                }
                if !(-90.0..=90.0).contains(&vals[1]) {
                    return Err(csv_err(
                        n + 1,
                        format!("lat_deg {} outside -90..=90", vals[1]),
                    ));
                }
                if let Some(prev) = points.last() {
                    let prev: &[f64; 4] = prev;
                    if vals[0] <= prev[0] {
                        return Err(csv_err(
                            n + 1,
                            format!("time_s {} not after the previous {}", vals[0], prev[0]),
                        ));
                    }
                }
                points.push([vals[0], vals[1], vals[2], vals[3]]);
            }
        }
    }
    if points.len() < 2 {
        return Err(TrajectoryError::Waypoints {
            path: path.to_path_buf(),
            reason: format!("need at least 2 waypoints, got {}", points.len()),
        });
    }
    Ok(points)
}

/// Natural cubic spline through local-level positions.
struct WaypointSpline {
    times: Vec<f64>,
    /// Positions (NED at the first waypoint).
    p: Vec<Vector3<f64>>,
    /// Second derivatives at the knots.
    m: Vec<Vector3<f64>>,
}

impl WaypointSpline {
    fn new(path: &Path, pts: &[[f64; 4]]) -> Result<(Lla, WaypointSpline), TrajectoryError> {
        let origin = Lla::from_deg(pts[0][1], pts[0][2], pts[0][3]);
        let c_e_l = origin.ned_to_ecef_matrix().transpose();
        let o = origin.to_ecef();
        let times: Vec<f64> = pts.iter().map(|q| q[0]).collect();
        let p: Vec<Vector3<f64>> = pts
            .iter()
            .map(|q| c_e_l * (Lla::from_deg(q[1], q[2], q[3]).to_ecef() - o).xyz)
            .collect();
        let n = times.len();
        if times[0] < -1e-9 {
            return Err(TrajectoryError::Waypoints {
                path: path.to_path_buf(),
                reason: format!("first time_s {} is before the scenario start", times[0]),
            });
        }
        // Tridiagonal system for the knot second derivatives (natural ends: m0 = mn = 0).
        let mut m = vec![Vector3::zeros(); n];
        if n > 2 {
            let k = n - 2;
            let mut diag = vec![0.0; k];
            let mut sup = vec![0.0; k];
            let mut rhs = vec![Vector3::zeros(); k];
            for i in 1..n - 1 {
                let h0 = times[i] - times[i - 1];
                let h1 = times[i + 1] - times[i];
                diag[i - 1] = 2.0 * (h0 + h1);
                sup[i - 1] = h1;
                rhs[i - 1] = 6.0 * ((p[i + 1] - p[i]) / h1 - (p[i] - p[i - 1]) / h0);
            }
            // Thomas algorithm (sub-diagonal of row r is h_{r} = times[r+1]-times[r]).
            for r in 1..k {
                let sub = times[r + 1] - times[r];
                let w = sub / diag[r - 1];
                diag[r] -= w * sup[r - 1];
                let prev = rhs[r - 1];
                rhs[r] -= w * prev;
            }
            let mut x = vec![Vector3::zeros(); k];
            x[k - 1] = rhs[k - 1] / diag[k - 1];
            for r in (0..k - 1).rev() {
                x[r] = (rhs[r] - sup[r] * x[r + 1]) / diag[r];
            }
            m[1..(k + 1)].copy_from_slice(&x[..k]);
        }
        Ok((origin, WaypointSpline { times, p, m }))
    }

    fn eval(&self, t: f64) -> LocalKin {
        let n = self.times.len();
        let z = Vector3::zeros();
        let end_linear = |i: usize, t_end: f64| {
            let k = self.eval_piece(if i == 0 { 0 } else { n - 2 }, t_end);
            LocalKin {
                p: k.p + k.v * (t - t_end),
                v: k.v,
                a: z,
                j: z,
            }
        };
        if t <= self.times[0] {
            return end_linear(0, self.times[0]);
        }
        if t >= self.times[n - 1] {
            return end_linear(1, self.times[n - 1]);
        }
        let i = self
            .times
            .partition_point(|&x| x <= t)
            .saturating_sub(1)
            .min(n - 2);
        self.eval_piece(i, t)
    }

    fn eval_piece(&self, i: usize, t: f64) -> LocalKin {
        let (t0, t1) = (self.times[i], self.times[i + 1]);
        let h = t1 - t0;
        let (a, b) = (t1 - t, t - t0);
        let (p0, p1, m0, m1) = (self.p[i], self.p[i + 1], self.m[i], self.m[i + 1]);
        let p = m0 * (a * a * a / (6.0 * h))
            + m1 * (b * b * b / (6.0 * h))
            + (p0 / h - m0 * (h / 6.0)) * a
            + (p1 / h - m1 * (h / 6.0)) * b;
        let v = -m0 * (a * a / (2.0 * h)) + m1 * (b * b / (2.0 * h)) - (p0 / h - m0 * (h / 6.0))
            + (p1 / h - m1 * (h / 6.0));
        let acc = m0 * (a / h) + m1 * (b / h);
        let j = (m1 - m0) / h;
        LocalKin { p, v, a: acc, j }
    }

    /// Velocity-following attitude needs horizontal motion throughout.
    fn check_moving(&self, path: &Path) -> Result<(), TrajectoryError> {
        let n = self.times.len();
        for i in 0..n - 1 {
            let steps = 200;
            for s in 0..=steps {
                let t =
                    self.times[i] + (self.times[i + 1] - self.times[i]) * s as f64 / steps as f64;
                let v = self.eval_piece(i, t).v;
                if v.x.hypot(v.y) < MIN_FOLLOW_SPEED_M_S {
                    return Err(TrajectoryError::Waypoints {
                        path: path.to_path_buf(),
                        reason: format!(
                            "the interpolated path (almost) stops at t = {t:.3} s, so the attitude \
                             cannot follow the velocity; set attitude = {{ mode = \"fixed\" }}"
                        ),
                    });
                }
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Deserialize)]
    #[serde(deny_unknown_fields)]
    struct Scenario {
        trajectory: TrajectoryConfig,
    }

    /// Every `toml` block of this module's documentation parses and builds.
    #[test]
    fn documented_examples_build() {
        let src = include_str!("trajectory.rs");
        let dir = std::env::temp_dir().join("gnssrx_traj_doc");
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(
            dir.join("drive.csv"),
            "time_s,lat_deg,lon_deg,height_m\n0,35,139,50\n10,35.001,139,50\n20,35.001,139.001,50\n",
        )
        .unwrap();
        let mut blocks = 0;
        let mut lines = src.lines();
        while let Some(line) = lines.next() {
            if line.trim() != "//! ```toml" {
                continue;
            }
            let body: Vec<&str> = lines
                .by_ref()
                .take_while(|l| l.trim() != "//! ```")
                .map(|l| l.trim_start_matches("//!").trim_start_matches(' '))
                .collect();
            let text = body.join("\n");
            let sc: Scenario = toml::from_str(&text).unwrap_or_else(|e| panic!("{text}\n{e}"));
            let tr = sc
                .trajectory
                .build_in(&dir)
                .unwrap_or_else(|e| panic!("{text}\n{e}"));
            let s = tr.state(1.0);
            assert!(s.position.xyz_m.norm() > 6.3e6);
            blocks += 1;
        }
        assert_eq!(blocks, 8);
    }
}
