//! Navigation data bit streams for the simulated signals (LNAV subframes 1-5).
//!
//! Inputs: the transmitting satellite's ephemeris, the constellation (for the almanac pages),
//! ionosphere and UTC parameters, the GPS time of the first subframe (a multiple of 6 s) and
//! a subframe count. Outputs: data bits as +1/-1, one per 20 ms of satellite time from that
//! first subframe (logic 0 -> +1, logic 1 -> -1, the level convention of the C/A code
//! generator in `signal`).
//! Units: seconds of GPS time; bits.
//!
//! The words come from `navdata::lnav::encode_subframes`, i.e. from the one LNAV field table the
//! decoder also reads (parity IS-GPS-200 20.3.5, HOW/TOW 20.3.3.2, subframes 1-3 20.3.3.3-4,
//! subframe 4 page 18 ionosphere and UTC 20.3.3.5.1.6-7, almanac pages 20.3.3.5.1.2). Bit edges
//! lie on code epochs of satellite time, and subframe k starts at `start + 6 k` s of satellite
//! time (IS-GPS-200 20.3.2 and 20.3.4.1: the TOW count refers to the SV time of the leading
//! edge of the next subframe).
//! References: IS-GPS-200 20.3.2, 20.3.3, 20.3.5; Table 20-I (subframe layout).

use crate::navdata::lnav::{
    assemble_ephemeris, check_parity, decode_subframe, encode_subframe, parity, subframe_bits,
    LnavContent, LnavError, SubframeData,
};
use crate::navdata::{Almanac, Ephemeris, IonoParams, UtcParams};
use crate::sim::scenario::Subframes45;
use crate::time::GpsTime;

/// Almanac reference times are multiples of 2^12 s (IS-GPS-200 Table 20-VI, toa scale 2^12).
const TOA_STEP_S: f64 = 4096.0;
/// Subframe length, s (IS-GPS-200 20.3.2).
const SUBFRAME_S: f64 = 6.0;
/// Frame length, s (five subframes).
const FRAME_S: f64 = 30.0;
/// Frame index (0-based, within the 25-frame page cycle) that carries subframe 4 page 18,
/// the ionosphere and UTC page (IS-GPS-200 20.3.3.5.1).
const PAGE18_FRAME: f64 = 17.0;

/// The reference time of the almanacs broadcast around `t`: the last multiple of 2^12 s.
pub fn almanac_toa(t: GpsTime) -> GpsTime {
    GpsTime::new(t.week(), (t.tow_s() / TOA_STEP_S).floor() * TOA_STEP_S)
}

/// The LNAV content `eph`'s satellite broadcasts around `start`: its ephemeris, the
/// ionosphere and UTC parameters, and the almanac of `constellation` with each satellite's
/// ephemeris health as its almanac health (IS-GPS-200 20.3.3.5.1.3; 63 = unusable).
pub fn lnav_content(
    eph: &Ephemeris,
    constellation: &[Ephemeris],
    iono: &IonoParams,
    utc: &UtcParams,
    start: GpsTime,
) -> LnavContent {
    let toa = almanac_toa(start);
    LnavContent {
        ephemeris: *eph,
        iono: *iono,
        utc: *utc,
        almanac: constellation
            .iter()
            .map(|e| Almanac {
                health: e.health,
                ..Almanac::from_ephemeris(e, toa)
            })
            .collect(),
        almanac_week: toa.week(),
        tlm_message: 0,
    }
}

/// The subframe ID (1..=5) of the subframe that starts at `start` (a multiple of 6 s).
fn subframe_id(start: GpsTime) -> u8 {
    ((start.tow_s() / SUBFRAME_S).round() as i64).rem_euclid(5) as u8 + 1
}

/// Words 3-10 of `words` replaced by all-zero source data, with parity chained from the HOW
/// (IS-GPS-200 20.3.5.2; word 10's bits 23-24 solved for D29 = D30 = 0 as 20.3.3.2 asks,
/// which after the HOW's D29 = D30 = 0 leaves them zero too).
fn blank_words_3_to_10(words: &mut [u32; 10]) {
    let (mut d29, mut d30) = ((words[1] >> 1) & 1 == 1, words[1] & 1 == 1);
    for (k, w) in words.iter_mut().enumerate().skip(2) {
        let data = if k == 9 {
            parity::solve_t_bits(0, d29, d30)
        } else {
            0
        };
        *w = parity::encode_word(data, d29, d30);
        d29 = (*w >> 1) & 1 == 1;
        d30 = *w & 1 == 1;
    }
}

/// `n_subframes` on-air subframes (ten 30-bit words each) of `content` from `start`, with
/// subframes 4 and 5 as `subframes_4_5` says.
pub fn lnav_words(
    content: &LnavContent,
    start: GpsTime,
    n_subframes: usize,
    subframes_4_5: Subframes45,
) -> Result<Vec<[u32; 10]>, LnavError> {
    (0..n_subframes)
        .map(|k| {
            let t = start.add_seconds(SUBFRAME_S * k as f64);
            let mut words = encode_subframe(content, t)?;
            if subframes_4_5 == Subframes45::Empty && subframe_id(t) >= 4 {
                blank_words_3_to_10(&mut words);
            }
            Ok(words)
        })
        .collect()
}

/// `n_subframes` subframes of `eph`'s LNAV message from `start` as +1/-1 bits.
pub fn lnav_bits(
    eph: &Ephemeris,
    constellation: &[Ephemeris],
    iono: &IonoParams,
    utc: &UtcParams,
    start: GpsTime,
    n_subframes: usize,
    subframes_4_5: Subframes45,
) -> Result<Vec<i8>, LnavError> {
    let content = lnav_content(eph, constellation, iono, utc, start);
    let words = lnav_words(&content, start, n_subframes, subframes_4_5)?;
    Ok(words
        .iter()
        .flat_map(subframe_bits)
        .map(|b| if b == 0 { 1 } else { -1 })
        .collect())
}

/// Decode on-air words (after a word ending in D29 = D30 = 0, as every subframe is).
fn decode(words: &[u32; 10]) -> Result<SubframeData, String> {
    let data = check_parity(words, false, false).map_err(|e| e.to_string())?;
    Ok(decode_subframe(&data).map_err(|e| e.to_string())?.data)
}

/// The ephemeris exactly as a receiver decodes it from `content`'s subframes 1-3 of the frame
/// at or after `start` (every field at its LNAV resolution, IS-GPS-200 Table 20-III), through
/// the receiver's own subframe decoder.
pub fn broadcast_ephemeris(content: &LnavContent, start: GpsTime) -> Result<Ephemeris, String> {
    let frame = GpsTime::new(start.week(), (start.tow_s() / FRAME_S).ceil() * FRAME_S);
    let mut decoded = Vec::with_capacity(3);
    for k in 0..3 {
        let t = frame.add_seconds(SUBFRAME_S * k as f64);
        decoded.push(decode(
            &encode_subframe(content, t).map_err(|e| e.to_string())?,
        )?);
    }
    match decoded[..] {
        [SubframeData::Clock(s1), SubframeData::Ephemeris1(s2), SubframeData::Ephemeris2(s3)] => {
            assemble_ephemeris(content.ephemeris.prn, &s1, &s2, &s3, frame)
                .map_err(|e| e.to_string())
        }
        _ => Err(format!(
            "subframes 1-3 at TOW {} s did not decode as subframes 1-3",
            frame.tow_s()
        )),
    }
}

/// The ionosphere and UTC parameters as a receiver decodes them from `content`'s subframe 4
/// page 18 in the 25-frame cycle that holds `start` (IS-GPS-200 20.3.3.5.1.6-7). With
/// `subframes_4_5 = "empty"` that page is not on the air; these are then the values it
/// would carry (the simulator's ionosphere model uses the unrounded ones).
pub fn broadcast_iono_utc(
    content: &LnavContent,
    start: GpsTime,
) -> Result<(IonoParams, UtcParams), String> {
    let cycle_s = 25.0 * FRAME_S;
    let cycle = (start.tow_s() / cycle_s).floor() * cycle_s;
    let page18 = GpsTime::new(
        start.week(),
        cycle + PAGE18_FRAME * FRAME_S + 3.0 * SUBFRAME_S,
    );
    match decode(&encode_subframe(content, page18).map_err(|e| e.to_string())?)? {
        SubframeData::IonoUtc { iono, utc } => Ok((iono, utc)),
        other => Err(format!(
            "subframe 4 at TOW {} s is not page 18: {other:?}",
            page18.tow_s()
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::navdata::lnav::{FrameDecoder, NavEvent};
    use crate::sim::constellation::{nominal_ephemerides, NOMINAL_IONO};
    use crate::units::SampleIndex;

    #[test]
    fn decoder_reads_back_the_ephemeris() {
        let start = GpsTime::new(2190, 518_400.0);
        let ephs = nominal_ephemerides(start);
        let utc = UtcParams {
            delta_t_ls_s: 18,
            delta_t_lsf_s: 18,
            dn: 1,
            ..UtcParams::default()
        };
        let bits = lnav_bits(
            &ephs[4],
            &ephs,
            &NOMINAL_IONO,
            &utc,
            start,
            6,
            Subframes45::Full,
        )
        .unwrap();
        assert_eq!(bits.len(), 1800);
        let mut dec = FrameDecoder::new(ephs[4].prn, start);
        let mut found = None;
        for (k, b) in bits.iter().enumerate() {
            for ev in dec.push(*b < 0, SampleIndex(k as u64)) {
                if let NavEvent::Ephemeris(e) = ev {
                    found = Some(e);
                }
            }
        }
        let e = found.expect("an ephemeris from 6 subframes");
        // The synthetic fields are LNAV-representable: they come back to within f64 rounding,
        // far below one LSB (2^-31 semicircles = 1.5e-9 rad, 2^-19 m^0.5, 2^-31 s).
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-12 * b.abs().max(1e-3);
        assert!(close(e.sqrt_a_m, ephs[4].sqrt_a_m));
        assert!(close(e.m0_rad, ephs[4].m0_rad));
        assert!(close(e.omega0_rad, ephs[4].omega0_rad));
        assert!(close(e.e, ephs[4].e));
        assert!(close(e.af0_s, ephs[4].af0_s));
        assert_eq!(e.toe_s, ephs[4].toe_s);
    }
}

#[cfg(test)]
mod empty_pages_tests {
    use super::*;
    use crate::navdata::lnav::{FrameDecoder, NavEvent, SUBFRAME_BITS, WORD_BITS};
    use crate::sim::constellation::{nominal_ephemerides, NOMINAL_IONO};
    use crate::units::SampleIndex;

    fn utc() -> UtcParams {
        UtcParams {
            delta_t_ls_s: 18,
            delta_t_lsf_s: 18,
            dn: 1,
            ..UtcParams::default()
        }
    }

    /// Everything the decoder reports for a bit stream (+1/-1).
    fn decode_all(prn: crate::signal::Prn, start: GpsTime, bits: &[i8]) -> Vec<NavEvent> {
        let mut dec = FrameDecoder::new(prn, start);
        let mut events = Vec::new();
        for (k, b) in bits.iter().enumerate() {
            events.extend(dec.push(*b < 0, SampleIndex(k as u64)));
        }
        events
    }

    /// Subframes 4 and 5 "empty": words 3-10 carry no transition (all zero bits, i.e. +1),
    /// subframes 1-3 are the same bits as with "full" and still decode into the ephemeris.
    #[test]
    fn empty_subframes_4_5_have_no_transitions_and_keep_subframes_1_to_3() {
        // Two frames from a frame start that carries page 18 (TOW 518760 s).
        let start = GpsTime::new(2190, 518_760.0);
        let ephs = nominal_ephemerides(start);
        let eph = &ephs[6];
        let full = lnav_bits(
            eph,
            &ephs,
            &NOMINAL_IONO,
            &utc(),
            start,
            10,
            Subframes45::Full,
        )
        .unwrap();
        let empty = lnav_bits(
            eph,
            &ephs,
            &NOMINAL_IONO,
            &utc(),
            start,
            10,
            Subframes45::Empty,
        )
        .unwrap();
        assert_eq!(full.len(), empty.len());
        for frame in 0..2 {
            let sf = |id: usize| (frame * 5 + id - 1) * SUBFRAME_BITS;
            // Subframes 1-3 and the TLM and HOW of subframes 4 and 5 are unchanged.
            assert_eq!(full[sf(1)..sf(4)], empty[sf(1)..sf(4)], "frame {frame}");
            for id in [4, 5] {
                let words_3_10 = sf(id) + 2 * WORD_BITS..sf(id) + SUBFRAME_BITS;
                assert_eq!(
                    full[sf(id)..words_3_10.start],
                    empty[sf(id)..words_3_10.start]
                );
                assert!(
                    empty[words_3_10.clone()].iter().all(|&b| b == 1),
                    "subframe {id} of frame {frame}: words 3-10 not all zero bits"
                );
                // The full pages do carry data there (so the check above means something).
                assert!(full[words_3_10].contains(&-1));
            }
        }
        let events = decode_all(eph.prn, start, &empty);
        let decoded: Vec<&Ephemeris> = events
            .iter()
            .filter_map(|e| match e {
                NavEvent::Ephemeris(x) => Some(x),
                _ => None,
            })
            .collect();
        assert!(!decoded.is_empty(), "subframes 1-3 decode: {events:?}");
        assert_eq!(decoded[0].toe_s, eph.toe_s);
        assert_eq!(decoded[0].iode, eph.iode);
        assert!((decoded[0].sqrt_a_m - eph.sqrt_a_m).abs() < 1e-9);
        // Every subframe, 4 and 5 included, passes parity and yields a TOW anchor.
        let anchors = events
            .iter()
            .filter(|e| matches!(e, NavEvent::TowAnchor { .. }))
            .count();
        assert!(anchors >= 9, "{anchors} TOW anchors");
        // No ionosphere or almanac from the empty pages.
        assert!(!events
            .iter()
            .any(|e| matches!(e, NavEvent::Iono(_) | NavEvent::Almanac(_))));
        let full_events = decode_all(eph.prn, start, &full);
        assert!(full_events.iter().any(|e| matches!(e, NavEvent::Iono(_))));
    }

    /// An unhealthy ephemeris (health 63) is broadcast with that health in subframe 1 and in
    /// the almanac pages every satellite sends.
    #[test]
    fn health_reaches_subframe_1_and_the_almanac() {
        let start = GpsTime::new(2190, 518_760.0);
        let mut ephs = nominal_ephemerides(start);
        // PRN 3 unhealthy; 25 frames carry the whole almanac (PRN 3: subframe 5 page 3).
        ephs[2].health = 63;
        let bits = lnav_bits(
            &ephs[2],
            &ephs,
            &NOMINAL_IONO,
            &utc(),
            start,
            125,
            Subframes45::Full,
        )
        .unwrap();
        let events = decode_all(ephs[2].prn, start, &bits);
        let eph = events.iter().find_map(|e| match e {
            NavEvent::Ephemeris(x) => Some(x),
            _ => None,
        });
        assert_eq!(eph.map(|e| e.health), Some(63));
        let alm: Vec<(u8, u8)> = events
            .iter()
            .filter_map(|e| match e {
                NavEvent::Almanac(a) => Some((a.prn.0, a.health)),
                _ => None,
            })
            .collect();
        assert!(alm.contains(&(3, 63)), "{alm:?}");
        assert!(alm.contains(&(4, 0)), "{alm:?}");
    }

    /// The broadcast ephemeris decoded from the words equals the encoded one to its LSBs.
    #[test]
    fn broadcast_ephemeris_is_the_decoded_one() {
        let start = GpsTime::new(2190, 518_754.0);
        let ephs = nominal_ephemerides(start);
        let c = lnav_content(&ephs[0], &ephs, &NOMINAL_IONO, &utc(), start);
        let b = broadcast_ephemeris(&c, start).unwrap();
        assert_eq!(
            (b.prn, b.week, b.toe_s, b.iode),
            (ephs[0].prn, 2190, ephs[0].toe_s, ephs[0].iode)
        );
        assert!((b.m0_rad - ephs[0].m0_rad).abs() < 1e-12);
        let (iono, u) = broadcast_iono_utc(&c, start).unwrap();
        assert!((iono.alpha[0] - NOMINAL_IONO.alpha[0]).abs() <= 2f64.powi(-30) / 2.0);
        assert_eq!(u.delta_t_ls_s, 18);
    }
}
