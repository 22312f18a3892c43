//! gnssrx: a GNSS signal-level software receiver.
//!
//! Recorded IF samples in, GPS L1 C/A position, velocity and time out; a simulator that makes
//! IF samples, IMU samples and truth from a scenario. `DESIGN.md` in the repository maps the
//! modules (rooms) and the types between them (doors).

pub mod acquisition;
pub mod atmosphere;
pub mod cli;
pub mod deep;
pub mod dsp;
pub mod frames;
pub mod inertial;
pub mod io;
pub mod navdata;
pub mod observables;
pub mod pvt;
pub mod receiver;
pub mod report;
pub mod rtk;
pub mod signal;
pub mod sim;
pub mod special;
#[doc(hidden)]
pub mod testkit;
pub mod time;
pub mod tracking;
pub mod units;
