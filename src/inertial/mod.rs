//! Inertial navigation: IMU samples and sensor error models with grade presets, IMU files,
//! strapdown mechanisation in the ECEF frame, and initial alignment.
//!
//! Inputs: IMU samples ([`imu::ImuSample`]: delta-velocity and delta-angle increments in body
//! axes), an initial position/velocity/attitude.
//! Outputs: navigation states ([`strapdown::NavState`]) in ECEF; an initial attitude with its
//! 1-sigma ([`align::Alignment`]).
//! Units: SI (s, m, m/s, rad); conventional sensor units (deg/sqrt(h), micro-g, ppm) only in
//! error-model configuration.
//! References: Groves, *Principles of GNSS, Inertial, and Multisensor Integrated Navigation
//! Systems*, 2nd ed. (2013), ch. 4 (inertial sensors and their errors) and ch. 5 (inertial
//! navigation); Savage, "Strapdown inertial navigation integration algorithm design", J.
//! Guidance, Control and Dynamics 21(1-2), 1998.

pub mod align;
pub mod allan;
pub mod imu;
pub mod imu_file;
pub mod strapdown;
