//! Tracking: channels that follow acquired satellites through noise and dynamics.
//!
//! Inputs: acquisition results (code phase, Doppler, sample), sample blocks, and in vector
//! mode the navigation filter's commands. Outputs: per-integration measurements
//! ([`TrackingEpoch`]: discriminators with their noise variances, C/N0, lock, state), hard
//! data bits ([`HardBit`]) for the LNAV decoder, and channel state for observables. Units:
//! chips, cycles, Hz, dB-Hz; [`SampleIndex`] time.
//! References: Kaplan & Hegarty, *Understanding GPS/GNSS*, 3rd ed. (2017), chapter 8;
//! IS-GPS-200 sections 3.2.1.3 (C/A code) and 20.3.2 (data bits).
//!
//! A channel is measurement plus steering ([`channel`]): the correlator
//! ([`crate::dsp::Correlator`]) takes an [`NcoCommand`]; the channel's scalar loops are one
//! producer of that command ([`Steering::Scalar`]) and an external filter another
//! ([`TrackingChannel::steer`], [`Steering::Vector`]); the measurement side and every piece of
//! bookkeeping run the same either way. The block pump that drives channels over a source
//! lives in [`crate::receiver`].
//!
//! [`SampleIndex`]: crate::units::SampleIndex

pub mod bitsync;
pub mod channel;
pub mod cn0;
pub mod config;
pub mod discriminators;
pub mod lock;
pub mod loop_filter;
pub mod measurement;
pub mod reacq;

pub use crate::dsp::{Correlations, NcoCommand, SampleBlock};
pub use channel::{
    CarrierLock, ChannelInit, PullInFll, SignalLevel, SteerError, Steering, TrackingChannel,
    VectorCommand,
};
pub use config::{ChannelConfig, ChannelError, LoopSettings};
pub use measurement::{
    ChannelOutput, ChannelState, CodeTrackingNoise, DiscriminatorNoise, HardBit, TrackingEpoch,
};
