//! A channel slot: one satellite's tracking channel with everything the receiver keeps beside
//! it (its LNAV frame decoder, its anchor and slip flags, the assisted quick anchor, the start
//! check), so that a slot is started, checked, reused and retired as one thing.
//!
//! Inputs: the acquisition that started the channel, the channel's per-block output.
//! Outputs: the start check's verdict ([`Slot::start_check`]). Units: s, dB-Hz.
//! References: Kaplan & Hegarty, 3rd ed., section 8.1 (receiver channel architecture).

use super::quick::QuickAnchor;
use super::report::SatStatus;
use super::{
    BIT_SYNC_STRONG_CN0_DBHZ, CHANNEL_CHECK_S, DROP_BELOW_ACQ_DB, NO_BIT_SYNC_MIN_TRANSITIONS,
    WEAK_BIT_SYNC_DEADLINE_S,
};
use crate::acquisition::AcqResult;
use crate::navdata::lnav::FrameDecoder;
use crate::signal::Prn;
use crate::time::GpsTime;
use crate::tracking::{
    ChannelConfig, ChannelError, ChannelInit, ChannelOutput, ChannelState, TrackingChannel,
};
use crate::units::SampleIndex;

/// One channel slot.
pub(super) struct Slot {
    pub(super) channel: TrackingChannel,
    pub(super) output: ChannelOutput,
    pub(super) decoder: FrameDecoder,
    /// Acquisition that started the channel.
    pub(super) started: AcqResult,
    /// A restarted slot's observations wait for its first TOW anchor (the old anchor is not
    /// valid for the new code-period count).
    pub(super) awaiting_anchor: bool,
    /// The next observation carries the loss-of-lock flag.
    pub(super) slip_pending: bool,
    /// The assisted quick anchor (None without an assisting navigation file).
    pub(super) quick: Option<QuickAnchor>,
    /// The start check ([`CHANNEL_CHECK_S`]) is done.
    pub(super) checked: bool,
    /// C/N0 sum and count over the second before the check.
    cn0_recent: (f64, usize),
    /// The channel has been phase-locked at some integration.
    phase_locked_once: bool,
}

impl Slot {
    /// A slot for a channel started from `a`; `restarted` for a slot that held a channel
    /// before.
    pub(super) fn new(
        cfg: &ChannelConfig,
        a: &AcqResult,
        reference: GpsTime,
        assisted: bool,
        restarted: bool,
    ) -> Result<Slot, ChannelError> {
        let init = ChannelInit {
            prn: a.prn,
            at: a.at,
            code_phase_chips: a.code_phase_chips,
            doppler_hz: a.doppler_hz,
        };
        Ok(Slot {
            channel: TrackingChannel::new(cfg, &init)?,
            output: ChannelOutput::default(),
            decoder: FrameDecoder::new(a.prn, reference),
            started: *a,
            awaiting_anchor: restarted,
            slip_pending: restarted,
            quick: assisted.then(QuickAnchor::default),
            checked: false,
            cn0_recent: (0.0, 0),
            phase_locked_once: false,
        })
    }

    pub(super) fn prn(&self) -> Prn {
        self.channel.prn()
    }

    /// Whether the channel still holds (or is re-acquiring or coasting on) its satellite.
    pub(super) fn is_active(&self) -> bool {
        self.channel.state() != ChannelState::Idle
    }

    /// The start check after this block (ending at `end`): `Some(status)` when the channel
    /// must be dropped (a false or cross-correlation detection, see the constants). Marks the
    /// slot checked once it passes or fails.
    pub(super) fn start_check(&mut self, end: SampleIndex, fs_hz: f64) -> Option<SatStatus> {
        if self.checked || !self.is_active() {
            return None;
        }
        let age_s = (end - self.started.at) as f64 / fs_hz;
        self.phase_locked_once |= self.output.epochs.iter().any(|e| e.phase_lock);
        if age_s >= CHANNEL_CHECK_S - 1.0 {
            for e in &self.output.epochs {
                if let Some(c) = e.cn0_dbhz {
                    self.cn0_recent.0 += c;
                    self.cn0_recent.1 += 1;
                }
            }
        }
        let strong = self.started.cn0_dbhz >= BIT_SYNC_STRONG_CN0_DBHZ;
        let bit_sync_due = if strong {
            CHANNEL_CHECK_S
        } else {
            WEAK_BIT_SYNC_DEADLINE_S
        };
        let mut drop = None;
        if age_s >= CHANNEL_CHECK_S {
            let (sum, n) = self.cn0_recent;
            if n > 0 && sum / (n as f64) < self.started.cn0_dbhz - DROP_BELOW_ACQ_DB {
                drop = Some(SatStatus::WeakerThanAcquired);
            }
        }
        if drop.is_none() && age_s >= bit_sync_due && !self.phase_locked_once {
            drop = Some(SatStatus::NoPhaseLock);
        }
        if drop.is_none() && age_s >= bit_sync_due {
            if self.channel.bit_residue().is_some() {
                self.checked = true;
            } else if self.channel.bit_sync_transitions() >= NO_BIT_SYNC_MIN_TRANSITIONS {
                drop = Some(SatStatus::NoBitSync);
            }
        }
        if drop.is_some() {
            self.checked = true;
            self.channel.stop();
        }
        drop
    }
}
