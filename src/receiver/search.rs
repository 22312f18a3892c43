//! The periodic search for satellites without a channel, with the tracked signals cancelled
//! from its verification and cross-correlation images rejected.
//!
//! Inputs: the source (positioned reads of the samples after a block), the slots, the
//! acquisition engine. Outputs: detections to start channels for, and the images rejected.
//! Units: samples, Hz.
//! References: Kaplan & Hegarty, 3rd ed., section 8.3.4 (cross-correlation false locks);
//! IS-GPS-200 3.3.2.1 (C/A code cross-correlation).

use super::images::{explaining_emitter, SignalAt};
use super::slot::Slot;
use super::{ReceiverConfig, ReceiverError};
use crate::acquisition::{AcqResult, Acquirer, KnownSignal, SearchRequest};
use crate::io::SampleSource;
use crate::navdata::EphemerisStore;
use crate::signal::Prn;
use crate::time::GpsTime;
use crate::tracking::{ChannelState, TrackingChannel};
use crate::units::SampleIndex;
use num_complex::Complex32;

/// The tracked channels' signals at sample `at`: for cancellation from a verification dwell,
/// and as positions for the image test.
pub(super) fn known_signals(slots: &[Slot], at: SampleIndex) -> (Vec<KnownSignal>, Vec<SignalAt>) {
    let known: Vec<KnownSignal> = slots
        .iter()
        .filter_map(|s| known_signal(&s.channel, at))
        .collect();
    let tracked = known
        .iter()
        .map(|k| SignalAt {
            prn: k.prn,
            code_offset_samples: k.code_offset_samples,
            doppler_hz: k.doppler_hz,
        })
        .collect();
    (known, tracked)
}

/// A locked channel's signal at sample `at`, for the acquisition to cancel: the code offset
/// (samples from `at` to the next code start, [`AcqResult::code_offset_samples`] convention)
/// from the code NCO's phase and the commanded code rate, and the commanded carrier frequency
/// as the Doppler.
pub(super) fn known_signal(ch: &TrackingChannel, at: SampleIndex) -> Option<KnownSignal> {
    if !matches!(ch.state(), ChannelState::Tracking | ChannelState::BitSynced) {
        return None;
    }
    nco_signal(ch, at)
}

/// The signal a channel's NCOs replicate, at sample `at` (see [`known_signal`]).
pub(super) fn nco_signal(ch: &TrackingChannel, at: SampleIndex) -> Option<KnownSignal> {
    let corr = ch.correlator();
    let fs_hz = corr.fs_hz();
    let nco = ch.nco();
    if nco.code_rate_hz.is_nan() || nco.code_rate_hz <= 0.0 {
        return None;
    }
    let len = crate::signal::CA_CODE_LENGTH as f64;
    let phase_at =
        corr.code().phase_chips() + (at - corr.next_sample()) as f64 * nco.code_rate_hz / fs_hz;
    Some(KnownSignal {
        prn: ch.prn(),
        code_offset_samples: (len - phase_at).rem_euclid(len) * fs_hz / nco.code_rate_hz,
        doppler_hz: nco.carrier_freq_hz,
    })
}

/// What a periodic search gives: detections that get a channel (strongest first) and the
/// detections rejected as cross-correlation images (with the satellite they image).
pub(super) struct PeriodicSearch {
    pub(super) found: Vec<AcqResult>,
    pub(super) images: Vec<(AcqResult, Prn)>,
}

/// The periodic search on the samples from `at`: up to `search_batch` PRNs
/// without an active channel, in turn from `cursor` (an index into `cfg.prns`, advanced past
/// the last PRN taken), when a slot is free or held by an unhealthy satellite (`unhealthy`);
/// cross-correlation images of the tracked signals or of stronger detections are rejected.
#[allow(clippy::too_many_arguments)]
pub(super) fn periodic_search(
    src: &SampleSource,
    at: SampleIndex,
    acq: &mut Acquirer,
    head: &mut [Complex32],
    cfg: &ReceiverConfig,
    slots: &[Slot],
    unhealthy: &[Prn],
    cursor: &mut usize,
) -> Result<PeriodicSearch, ReceiverError> {
    let none = || PeriodicSearch {
        found: Vec::new(),
        images: Vec::new(),
    };
    let active: Vec<Prn> = slots
        .iter()
        .filter(|s| s.is_active())
        .map(|s| s.channel.prn())
        .collect();
    let releasable = active.iter().filter(|p| unhealthy.contains(p)).count();
    let free = cfg.max_channels.saturating_sub(active.len());
    if free + releasable == 0 {
        return Ok(none());
    }
    let n = cfg.prns.len();
    let taken: Vec<usize> = (0..n)
        .map(|i| (*cursor + i) % n)
        .filter(|&k| !active.contains(&cfg.prns[k]))
        .take(cfg.search_batch)
        .collect();
    if let Some(&last) = taken.last() {
        *cursor = (last + 1) % n;
    }
    let prns: Vec<Prn> = taken.iter().map(|&k| cfg.prns[k]).collect();
    if prns.is_empty() {
        return Ok(none());
    }
    if src.try_read_at(at, head)? < head.len() {
        return Ok(none());
    }
    // The tracked satellites' signals are cancelled from the verification dwell, so that their
    // cross-correlations cannot pass for the PRNs searched.
    let (known, tracked) = known_signals(slots, at);
    let reqs: Vec<SearchRequest> = prns
        .iter()
        .map(|&p| SearchRequest::cold(p, cfg.acquisition.doppler_max_hz))
        .collect();
    let detections: Vec<AcqResult> = acq
        .search_with_known(head, at, &reqs, &known)?
        .iter()
        .filter_map(|o| o.found())
        .copied()
        .collect();
    let (mut found, images) = reject_images(src.fs_hz(), head, detections, &tracked);
    found.sort_by(|a, b| b.metric.total_cmp(&a.metric).then(a.prn.cmp(&b.prn)));
    // A healthy detection may take an unhealthy satellite's channel; an unhealthy one only a
    // free channel (its health is unknown until it is decoded, so it counts as healthy).
    found.truncate(free + releasable);
    Ok(PeriodicSearch { found, images })
}

/// Split `detections` into the ones to track and the cross-correlation images (each with the
/// satellite it images) of a stronger detection or of a `tracked` signal (see
/// [`images`]). Detections are taken strongest first, so an image is never checked against
/// another image.
pub(super) fn reject_images(
    fs_hz: f64,
    samples: &[Complex32],
    mut detections: Vec<AcqResult>,
    tracked: &[SignalAt],
) -> (Vec<AcqResult>, Vec<(AcqResult, Prn)>) {
    detections.sort_by(|a, b| b.cn0_dbhz.total_cmp(&a.cn0_dbhz));
    let at = |a: &AcqResult| SignalAt {
        prn: a.prn,
        code_offset_samples: a.code_offset_samples,
        doppler_hz: a.doppler_hz,
    };
    let mut emitters: Vec<SignalAt> = tracked.to_vec();
    let mut kept = Vec::new();
    let mut images = Vec::new();
    for d in detections {
        match explaining_emitter(fs_hz, samples, &at(&d), &emitters) {
            Some(e) => images.push((d, e.prn)),
            None => {
                emitters.push(at(&d));
                kept.push(d);
            }
        }
    }
    (kept, images)
}

/// SV health of `prn` in `store` (its latest ephemeris), if it has one.
pub(super) fn store_health(store: &EphemerisStore, prn: Prn) -> Option<u8> {
    store
        .iter()
        .filter(|e| e.prn == prn)
        .max_by(|a, b| {
            GpsTime::new(a.week, a.toe_s)
                .seconds_since(GpsTime::new(b.week, b.toe_s))
                .total_cmp(&0.0)
        })
        .map(|e| e.health)
}
