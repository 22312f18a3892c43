//! GPS L1 C/A signal definition: constants and code replicas.
//!
//! Inputs: PRN numbers, sample rates (Hz), code phases (chips). Outputs: chip sequences (+1/-1)
//! and sampled replicas. References: IS-GPS-200 section 3.2.1.3 (C/A code), 3.3.1.1 (L1
//! carrier frequency), 20.3.2 (50 bit/s navigation data).

pub mod ca_code;

pub use ca_code::{
    ca_code, gold_code_g2_delay, other_l1ca_code, sample_code_into, sampled_code, CaCode, Prn,
    OTHER_L1CA_PRNS,
};

/// L1 carrier frequency, Hz (IS-GPS-200 3.3.1.1: 154 x 10.23 MHz).
pub const L1_HZ: f64 = 1_575_420_000.0;
/// L1 wavelength, m.
pub const L1_WAVELENGTH_M: f64 = crate::units::SPEED_OF_LIGHT_M_S / L1_HZ;
/// C/A chipping rate, chips/s (IS-GPS-200 3.2.1.3: 1.023 Mbps).
pub const CA_CHIP_RATE_HZ: f64 = 1_023_000.0;
/// C/A code length, chips (one period = 1 ms).
pub const CA_CODE_LENGTH: usize = 1023;
/// C/A code period, s.
pub const CA_CODE_PERIOD_S: f64 = 1e-3;
/// Navigation data bit duration, s (50 bit/s, 20 code periods; IS-GPS-200 20.3.2).
pub const NAV_BIT_PERIOD_S: f64 = 0.02;
/// Code periods per navigation data bit.
pub const CODE_PERIODS_PER_BIT: u32 = 20;
/// Carrier cycles per C/A chip (1540).
pub const CARRIER_CYCLES_PER_CHIP: f64 = L1_HZ / CA_CHIP_RATE_HZ;
