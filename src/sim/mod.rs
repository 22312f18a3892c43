//! Simulator: scenario in, IF samples, IMU samples and truth out.
//!
//! Inputs: a scenario (trajectory, receiver clock, constellation, signal settings).
//! Outputs: the vehicle's kinematic truth ([`trajectory`]), the receiver clock's bias and drift
//! ([`clock`]), ideal inertial measurements ([`imu`]) and, in the modules the signal side adds,
//! IF samples and per-satellite truth.
//! Units: SI throughout (s, m, m/s, rad); degrees only in configuration files.
//! References: Groves, *Principles of GNSS, Inertial, and Multisensor Integrated Navigation
//! Systems*, 2nd ed. (2013), ch. 2 (frames, kinematics, gravity) and ch. 5 (strapdown
//! mechanisation); Brown & Hwang, *Introduction to Random Signals and Applied Kalman Filtering*,
//! 4th ed. (2012), sec. 9.3 (two-state clock model).

pub mod clock;
pub mod constellation;
pub mod errors;
pub mod geometry;
pub mod imu;
pub mod navbits;
pub mod run;
pub mod scenario;
pub mod synth;
pub mod trajectory;
pub mod truth;
