//! Real-time kinematic positioning: double differences of two receivers' code and carrier,
//! a float filter over the baseline and the ambiguities, LAMBDA integer resolution with
//! validation, fix-and-hold.
//!
//! Inputs: base and rover [`crate::observables::ObservationEpoch`]s (RINEX or gnssrx), an
//! [`crate::navdata::OrbitSource`], the base position. Outputs: per epoch a baseline (ECEF
//! and ENU, m), fix status, ratio and satellites.
//! Units: metres, cycles (L1), seconds.
//! References: see each module.

pub mod dd;
pub mod filter;
pub mod lambda;
