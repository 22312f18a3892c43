//! Streaming LNAV frame synchronisation and decoding for one satellite.
//!
//! Inputs: hard data-bit decisions from tracking, one per 20 ms bit, each with the
//! [`SampleIndex`] of the first sample of that bit (the C/A code epoch that starts it), in
//! transmission order; a reference [`GpsTime`] (file metadata or a flag) that resolves the
//! 10-bit week number. Outputs: [`NavEvent`]s: TOW anchors (pairing a sample with GPS time),
//! ephemerides (subframes 1-3 of one issue), ionosphere and UTC parameters, almanacs; counters
//! of decoded subframes and parity failures; the data polarity.
//! Units: seconds of GPS week, receiver samples.
//! References: IS-GPS-200 20.3.3.1 (preamble), 20.3.3.2 (HOW, TOW count), 20.3.5.2 (parity,
//! D29*/D30*), 20.3.4.3 (IODC/IODE).
//!
//! Synchronisation: while searching, each new bit makes two candidate subframe starts. The
//! bit 300 bits back is accepted as soon as the 8 bits there read the preamble in one
//! polarity and all ten words of the subframe it starts pass parity in that polarity (with
//! the two bits before the candidate as D29*, D30*, or 0, 0 when the stream starts later) and
//! decode (HOW subframe ID 1..5): 60 parity bits and the preamble make a false sync
//! negligible, so the first complete subframe synchronises and is used at once. The bit 308
//! bits back is accepted when its TLM and HOW words pass parity and the preamble appears
//! again 300 bits later (in either polarity): that synchronises on a subframe whose later
//! words failed parity (its content is dropped, its TOW anchor kept). Once synchronised, each
//! subframe is checked when its 60th bit (end of the HOW) arrives: a valid TLM+HOW gives a TOW
//! anchor at once; its content is used when its 300th bit arrives and all ten words pass
//! parity. A subframe with any parity failure is dropped (no content is used) and counted.
//! A TLM+HOW that passes only in the opposite polarity means a half-cycle slip of the carrier:
//! the polarity is flipped and reported with the anchor. Three failed subframes in a row
//! return the decoder to searching.
//!
//! Polarity: [`Polarity::Upright`] means the pushed `bit == true` is logic 1 of the
//! transmitted bit stream D (so the preamble reads 10001011 as pushed); [`Polarity::Inverted`]
//! means the pushed bits are complemented.

use super::{
    assemble_ephemeris, check_parity, decode_header, decode_subframe, Subframe1, Subframe2,
    Subframe3, SubframeData, PREAMBLE, SUBFRAME_BITS, WORD_BITS,
};
use crate::navdata::almanac::Almanac;
use crate::navdata::{Ephemeris, IonoParams, UtcParams};
use crate::signal::Prn;
use crate::time::GpsTime;
use crate::units::SampleIndex;
use std::collections::VecDeque;

/// Relation between the pushed bits and the transmitted data bits.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Polarity {
    /// Pushed `true` = data bit 1.
    Upright,
    /// Pushed `true` = data bit 0.
    Inverted,
}

impl Polarity {
    /// The other polarity (after a Costas half-cycle slip).
    pub fn flipped(self) -> Polarity {
        match self {
            Polarity::Upright => Polarity::Inverted,
            Polarity::Inverted => Polarity::Upright,
        }
    }
}

/// What the decoder reports.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum NavEvent {
    /// A subframe's TLM and HOW passed parity.
    ///
    /// `sample` is the [`SampleIndex`] pushed with bit D1 of this subframe's TLM word (the
    /// first bit of the subframe). The satellite transmitted that bit edge at GPS (SV) time
    /// `start_tow_s` = `tow_s - 6` (mod one week); `tow_s` = 6 x TOW count of the HOW is the SV
    /// time of the start of the NEXT subframe, 300 bits (6 s) later. A receiver forms the
    /// transmit time of a later sample from `start_tow_s` plus the bits, code periods and chips
    /// counted since `sample`. Both times are SV time (before the satellite clock correction).
    TowAnchor {
        tow_s: f64,
        start_tow_s: f64,
        sample: SampleIndex,
        subframe_id: u8,
        /// The full week of `start_tow_s`, known once a subframe 1 has been decoded.
        week: Option<i32>,
        polarity: Polarity,
    },
    /// A new ephemeris (subframes 1-3 with IODC low 8 bits = IODE = IODE).
    Ephemeris(Ephemeris),
    /// Subframe 4 page 18 ionosphere parameters.
    Iono(IonoParams),
    /// Subframe 4 page 18 UTC parameters (weeks modulo 256, as broadcast).
    Utc(UtcParams),
    /// An almanac page.
    Almanac(Almanac),
}

/// Bits kept: one subframe, the next preamble and two bits before the subframe.
const HISTORY_BITS: usize = SUBFRAME_BITS + 8 + 2;
/// Failed subframes in a row that end synchronisation.
const MAX_CONSECUTIVE_FAILURES: u32 = 3;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum State {
    Searching,
    /// Synchronised; the current subframe starts at absolute bit `start`.
    Locked {
        start: u64,
        header_ok: bool,
    },
}

/// Streaming decoder for one satellite (see the module documentation).
#[derive(Debug, Clone)]
pub struct FrameDecoder {
    prn: Prn,
    reference: GpsTime,
    history: VecDeque<(bool, SampleIndex)>,
    total_bits: u64,
    state: State,
    polarity: Polarity,
    consecutive_failures: u32,
    parity_failures: u64,
    subframes_decoded: u64,
    sf1: Option<(Subframe1, GpsTime)>,
    sf2: Option<Subframe2>,
    sf3: Option<Subframe3>,
    ephemeris: Option<Ephemeris>,
    events: Vec<NavEvent>,
}

impl FrameDecoder {
    /// A decoder for `prn`; `reference` is any GPS time within ~9.8 years of the signal
    /// (it resolves the 10-bit week number).
    pub fn new(prn: Prn, reference: GpsTime) -> FrameDecoder {
        FrameDecoder {
            prn,
            reference,
            history: VecDeque::with_capacity(HISTORY_BITS + 1),
            total_bits: 0,
            state: State::Searching,
            polarity: Polarity::Upright,
            consecutive_failures: 0,
            parity_failures: 0,
            subframes_decoded: 0,
            sf1: None,
            sf2: None,
            sf3: None,
            ephemeris: None,
            events: Vec::with_capacity(8),
        }
    }

    /// Feed the next hard bit and the sample index of its first sample; returns the events
    /// this bit completes (drop the iterator to discard them).
    pub fn push(&mut self, bit: bool, sample: SampleIndex) -> std::vec::Drain<'_, NavEvent> {
        self.history.push_back((bit, sample));
        if self.history.len() > HISTORY_BITS {
            self.history.pop_front();
        }
        self.total_bits += 1;
        match self.state {
            State::Searching => self.search(),
            State::Locked { start, header_ok } => self.advance(start, header_ok),
        }
        self.events.drain(..)
    }

    /// Forget the bit history and the synchronisation (call it when tracking loses lock and
    /// the next pushed bit does not follow the last one); decoded subframes 1-3 and the
    /// counters are kept, so an ephemeris can still complete after re-acquisition.
    pub fn reset(&mut self) {
        self.history.clear();
        self.state = State::Searching;
        self.consecutive_failures = 0;
        self.events.clear();
    }

    /// Data polarity once synchronised.
    pub fn polarity(&self) -> Option<Polarity> {
        self.is_synchronised().then_some(self.polarity)
    }

    pub fn is_synchronised(&self) -> bool {
        matches!(self.state, State::Locked { .. })
    }

    /// Subframes dropped for a parity failure (or an invalid TLM/HOW after synchronisation).
    pub fn parity_failures(&self) -> u64 {
        self.parity_failures
    }

    /// Subframes whose ten words all passed parity.
    pub fn subframes_decoded(&self) -> u64 {
        self.subframes_decoded
    }

    /// GPS time (full week) of the start of the latest decoded subframe 1 (`None` before
    /// one): from then on this satellite's signal fixes the week of every time tag.
    pub fn subframe1_time(&self) -> Option<GpsTime> {
        self.sf1.map(|(_, t)| t)
    }

    /// SV health of the latest decoded subframe 1 (IS-GPS-200 20.3.3.3.1.4: 0 = all signals
    /// OK), `None` before one.
    pub fn health(&self) -> Option<u8> {
        self.sf1.map(|(s, _)| s.health)
    }

    /// The latest assembled ephemeris.
    pub fn ephemeris(&self) -> Option<&Ephemeris> {
        self.ephemeris.as_ref()
    }

    pub fn prn(&self) -> Prn {
        self.prn
    }

    /// Bit at absolute index `abs` (as pushed), if still held.
    fn raw_bit(&self, abs: u64) -> Option<(bool, SampleIndex)> {
        let first = self.total_bits - self.history.len() as u64;
        if abs < first || abs >= self.total_bits {
            return None;
        }
        self.history.get((abs - first) as usize).copied()
    }

    /// `n` bits from `abs` as an integer (first bit most significant), corrected for
    /// polarity `pol`.
    fn bits(&self, abs: u64, n: usize, pol: Polarity) -> Option<u32> {
        let mut v = 0u32;
        for k in 0..n as u64 {
            let (b, _) = self.raw_bit(abs + k)?;
            v = (v << 1) | u32::from(b ^ (pol == Polarity::Inverted));
        }
        Some(v)
    }

    /// D29*, D30* before a subframe at `abs` (0, 0 when not held: IS-GPS-200 guarantees it).
    fn prev_bits(&self, abs: u64, pol: Polarity) -> (bool, bool) {
        match abs.checked_sub(2).and_then(|a| self.bits(a, 2, pol)) {
            Some(v) => (v & 2 != 0, v & 1 != 0),
            None => (false, false),
        }
    }

    fn words(&self, abs: u64, n_words: usize, pol: Polarity) -> Option<[u32; 10]> {
        let mut w = [0u32; 10];
        for (k, slot) in w.iter_mut().enumerate().take(n_words) {
            *slot = self.bits(abs + (k * WORD_BITS) as u64, WORD_BITS, pol)?;
        }
        Some(w)
    }

    /// TLM and HOW at `abs` pass the preamble, parity and subframe-ID checks in `pol`.
    fn header_valid(&self, abs: u64, pol: Polarity) -> Option<(u32, u32)> {
        let w = self.words(abs, 2, pol)?;
        if w[0] >> 22 != PREAMBLE {
            return None;
        }
        let (d29, d30) = self.prev_bits(abs, pol);
        let d1 = super::parity::decode_word(w[0], d29, d30)?;
        let d2 = super::parity::decode_word(w[1], w[0] & 2 != 0, w[0] & 1 != 0)?;
        let mut data = [0u32; 10];
        data[0] = d1;
        data[1] = d2;
        decode_header(&data).ok().map(|_| (d1, d2))
    }

    fn search(&mut self) {
        if self.search_complete_subframe() {
            return;
        }
        let span = (SUBFRAME_BITS + 8) as u64;
        if self.total_bits < span {
            return;
        }
        let cand = self.total_bits - span;
        for pol in [Polarity::Upright, Polarity::Inverted] {
            if self.header_valid(cand, pol).is_none() {
                continue;
            }
            // The next preamble confirms the 300-bit spacing in either polarity: a Costas
            // half-cycle slip inside the subframe inverts the bits after it (IS-GPS-200
            // 20.3.5.2: the parity algorithm itself is polarity-transparent through D30*).
            let next_pol = match self.bits(cand + SUBFRAME_BITS as u64, 8, pol) {
                Some(PREAMBLE) => pol,
                Some(v) if v == !PREAMBLE & 0xFF => pol.flipped(),
                _ => continue,
            };
            self.polarity = pol;
            self.consecutive_failures = 0;
            self.state = State::Locked {
                start: cand + SUBFRAME_BITS as u64,
                header_ok: false,
            };
            // A subframe whose later words fail parity is dropped (and counted), but its
            // TLM and HOW passed parity and the next preamble confirms the frame: the TOW
            // anchor is as sound as one from a header after synchronisation.
            if !self.process_subframe(cand, true) {
                self.emit_anchor(cand);
            }
            self.polarity = next_pol;
            return;
        }
    }

    /// The subframe whose last bit just arrived, accepted when all ten words pass parity and
    /// decode in one polarity: synchronise on it and use it at once (see the module doc).
    fn search_complete_subframe(&mut self) -> bool {
        let Some(cand) = self.total_bits.checked_sub(SUBFRAME_BITS as u64) else {
            return false;
        };
        for pol in [Polarity::Upright, Polarity::Inverted] {
            if self.header_valid(cand, pol).is_none() {
                continue;
            }
            let Some(words) = self.words(cand, 10, pol) else {
                continue;
            };
            let (d29, d30) = self.prev_bits(cand, pol);
            if check_parity(&words, d29, d30)
                .and_then(|data| decode_subframe(&data))
                .is_err()
            {
                continue;
            }
            self.polarity = pol;
            self.consecutive_failures = 0;
            self.state = State::Locked {
                start: self.total_bits,
                header_ok: false,
            };
            self.process_subframe(cand, true);
            return true;
        }
        false
    }

    fn advance(&mut self, start: u64, header_ok: bool) {
        let received = self.total_bits - start;
        if received == 2 * WORD_BITS as u64 {
            let mut ok = self.header_valid(start, self.polarity).is_some();
            if !ok {
                let other = self.polarity.flipped();
                if self.header_valid(start, other).is_some() {
                    self.polarity = other;
                    ok = true;
                }
            }
            if ok {
                self.emit_anchor(start);
            }
            self.state = State::Locked {
                start,
                header_ok: ok,
            };
        } else if received == SUBFRAME_BITS as u64 {
            let used = header_ok && self.process_subframe(start, false);
            if !used && !header_ok {
                self.parity_failures += 1;
            }
            if used {
                self.consecutive_failures = 0;
            } else {
                self.consecutive_failures += 1;
            }
            self.state = if self.consecutive_failures >= MAX_CONSECUTIVE_FAILURES {
                State::Searching
            } else {
                State::Locked {
                    start: start + SUBFRAME_BITS as u64,
                    header_ok: false,
                }
            };
        }
    }

    /// GPS time of a subframe start `start_tow_s`, from the latest subframe 1 (`None` before).
    fn full_time(&self, start_tow_s: f64) -> Option<GpsTime> {
        self.sf1
            .map(|(_, t1)| t1.add_seconds(GpsTime::tow_difference(start_tow_s, t1.tow_s())))
    }

    fn emit_anchor(&mut self, start: u64) {
        let Some((_, d2)) = self.header_valid(start, self.polarity) else {
            return;
        };
        let Some((_, sample)) = self.raw_bit(start) else {
            return;
        };
        let mut data = [0u32; 10];
        data[0] = PREAMBLE << 16;
        data[1] = d2;
        let Ok((_, how)) = decode_header(&data) else {
            return;
        };
        let start_tow_s = how.subframe_start_tow_s();
        self.events.push(NavEvent::TowAnchor {
            tow_s: how.next_subframe_tow_s(),
            start_tow_s,
            sample,
            subframe_id: how.subframe_id,
            week: self.full_time(start_tow_s).map(|t| t.week()),
            polarity: self.polarity,
        });
    }

    /// Check and use the subframe starting at absolute bit `start`; `anchor` also emits its
    /// TOW anchor. Returns whether the subframe was used (all parity passed).
    fn process_subframe(&mut self, start: u64, anchor: bool) -> bool {
        let pol = self.polarity;
        let Some(words) = self.words(start, 10, pol) else {
            return false;
        };
        let (d29, d30) = self.prev_bits(start, pol);
        let decoded = check_parity(&words, d29, d30).and_then(|data| decode_subframe(&data));
        let Ok(sf) = decoded else {
            self.parity_failures += 1;
            return false;
        };
        self.subframes_decoded += 1;
        let start_tow_s = sf.how.subframe_start_tow_s();
        if let SubframeData::Clock(s1) = sf.data {
            let week = GpsTime::resolve_week_rollover(s1.week_10bit, self.reference);
            self.sf1 = Some((s1, GpsTime::new(week, start_tow_s)));
        }
        if anchor {
            self.emit_anchor(start);
        }
        match sf.data {
            SubframeData::Clock(_) => self.try_assemble(),
            SubframeData::Ephemeris1(s2) => {
                self.sf2 = Some(s2);
                self.try_assemble();
            }
            SubframeData::Ephemeris2(s3) => {
                self.sf3 = Some(s3);
                self.try_assemble();
            }
            SubframeData::Almanac(a) => self.events.push(NavEvent::Almanac(a)),
            SubframeData::IonoUtc { iono, utc } => {
                self.events.push(NavEvent::Iono(iono));
                self.events.push(NavEvent::Utc(utc));
            }
            SubframeData::AlmanacReference { .. } | SubframeData::OtherPage { .. } => {}
        }
        true
    }

    fn try_assemble(&mut self) {
        let (Some((s1, t1)), Some(s2), Some(s3)) = (self.sf1, self.sf2, self.sf3) else {
            return;
        };
        let Ok(eph) = assemble_ephemeris(self.prn, &s1, &s2, &s3, t1) else {
            return;
        };
        if self.ephemeris.as_ref() != Some(&eph) {
            self.ephemeris = Some(eph);
            self.events.push(NavEvent::Ephemeris(eph));
        }
    }
}
