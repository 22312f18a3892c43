//! Deep integration: the navigation filters that couple GNSS with inertial navigation (loose,
//! tight) and steer the tracking channels (vector, ultra-tight).
//!
//! Inputs: IMU samples and strapdown states from [`crate::inertial`], GNSS measurements.
//! Outputs: navigation solutions and NCO commands.
//! Units: SI (s, m, m/s, rad).
//! References: Groves, *Principles of GNSS, Inertial, and Multisensor Integrated Navigation
//! Systems*, 2nd ed. (2013), ch. 14 (INS/GNSS integration) and ch. 16 (deep integration).
//!
//! Built so far: the error-state GNSS/INS EKF in ECEF ([`ekf`]) with its loose and tight
//! measurement updates ([`coupling`]), and the vector-tracking navigation filter ([`vector`]).

pub mod coupling;
pub mod ekf;
pub mod oscillator;
pub mod vector;

pub use coupling::{LooseFix, SatMeasurement, UpdateSummary};
pub use ekf::{
    nav_error, nav_nees, Ekf, EkfConfig, EkfError, EkfInit, EkfSnapshot, GateCounts,
    InitialUncertainty,
};
pub use oscillator::Oscillator;
