//! The assisted quick anchor: with a navigation file, a channel's time of week from the first
//! subframe whose preamble and TLM/HOW words pass parity, once a second channel confirms it.
//!
//! Inputs: each channel's hard bits with their samples. Outputs: candidate anchors (the
//! subframe start's time of week, sample, subframe id, polarity). Units: s, samples.
//! References: IS-GPS-200 20.3.3.1 (TLM), 20.3.3.2 (HOW), 20.3.5.2 (parity).

use crate::navdata::lnav::{decode_header, parity::decode_word, Polarity, PREAMBLE, WORD_BITS};
use crate::units::SampleIndex;
use std::collections::VecDeque;

/// Largest spread of received time between two channels' anchors of the same subframe for the
/// assisted quick anchor, s (GPS ranges 67-86 ms differ by at most about 20 ms).
pub const QUICK_ANCHOR_MAX_SPREAD_S: f64 = 0.03;
/// Bits the quick anchor looks at: D29*, D30* of the previous word, then TLM and HOW.
const QUICK_BITS: usize = 2 + 2 * WORD_BITS;

/// A subframe start found by the quick anchor: the anchor event it would give.
#[derive(Debug, Clone, Copy)]
pub(super) struct QuickCandidate {
    pub(super) start_tow_s: f64,
    pub(super) tow_s: f64,
    pub(super) sample: SampleIndex,
    pub(super) subframe_id: u8,
    pub(super) polarity: Polarity,
}

/// The last [`QUICK_BITS`] hard bits of one channel, for the assisted quick anchor.
#[derive(Debug, Clone, Default)]
pub(super) struct QuickAnchor {
    pub(super) bits: VecDeque<(bool, SampleIndex)>,
    pub(super) candidate: Option<QuickCandidate>,
    pub(super) done: bool,
}

impl QuickAnchor {
    /// Push one bit; returns a candidate when the window holds a valid TLM and HOW.
    pub(super) fn push(&mut self, bit: bool, sample: SampleIndex) -> Option<QuickCandidate> {
        self.bits.push_back((bit, sample));
        if self.bits.len() > QUICK_BITS {
            self.bits.pop_front();
        }
        if self.bits.len() < QUICK_BITS {
            return None;
        }
        for polarity in [Polarity::Upright, Polarity::Inverted] {
            let flip = polarity == Polarity::Inverted;
            let word = |from: usize, n: usize| -> u32 {
                self.bits
                    .iter()
                    .skip(from)
                    .take(n)
                    .fold(0u32, |acc, &(b, _)| (acc << 1) | u32::from(b != flip))
            };
            let prev = word(0, 2);
            let (w0, w1) = (word(2, WORD_BITS), word(2 + WORD_BITS, WORD_BITS));
            if w0 >> 22 != PREAMBLE {
                continue;
            }
            let Some(d1) = decode_word(w0, prev & 2 != 0, prev & 1 != 0) else {
                continue;
            };
            let Some(d2) = decode_word(w1, w0 & 2 != 0, w0 & 1 != 0) else {
                continue;
            };
            let mut data = [0u32; 10];
            data[0] = d1;
            data[1] = d2;
            let Ok((_, how)) = decode_header(&data) else {
                continue;
            };
            return Some(QuickCandidate {
                start_tow_s: how.subframe_start_tow_s(),
                tow_s: how.next_subframe_tow_s(),
                sample: self.bits[2].1,
                subframe_id: how.subframe_id,
                polarity,
            });
        }
        None
    }
}
