//! Cross-correlation images: is a detection of one PRN only a strong satellite seen through
//! another PRN's code?
//!
//! Inputs: a candidate detection (PRN, code offset, Doppler, C/N0 estimate) and the stronger
//! signals present at the same sample (other detections of the same search, or tracked
//! channels), each with code offset, Doppler and C/N0. Output: the strong signal that explains
//! the candidate, if any. Units: samples, Hz, dB-Hz.
//! References: IS-GPS-200 3.3.2.3 and Table 3-Ia (Gold codes); Kaplan & Hegarty, 3rd ed.,
//! section 9.4 (C/A cross-correlation: peaks of -23.9 dB at the same Doppler, up to about
//! -21 dB at Doppler offsets that are multiples of the 1 kHz code rate).
//!
//! A C/A code correlated with another C/A code whose carrier is offset by a whole number of
//! kilohertz gives a correlation peak of about 24 dB below that signal's own; without noise to
//! hide it (noise-free simulated files) it passes any detector. The check predicts the image:
//! it correlates the candidate's replica (its code phase and Doppler) with a noise-free copy of
//! the strong signal (its code phase and Doppler) over [`IMAGE_CHECK_MS`] code periods, and
//! takes the mean power ratio as the image's level below the strong signal. A candidate within
//! [`IMAGE_MARGIN_DB`] of (or below) the predicted image C/N0 is the image. Only pairs whose
//! Doppler difference is within [`IMAGE_DOPPLER_TOLERANCE_HZ`] of a multiple of 1 kHz and
//! whose C/N0 difference exceeds [`IMAGE_MIN_DIFFERENCE_DB`] are checked.

use crate::signal::{ca_code, sample_code_into, Prn, CA_CHIP_RATE_HZ, CA_CODE_LENGTH, L1_HZ};

/// Code periods correlated for the image prediction (1 ms coherent each, powers averaged).
pub const IMAGE_CHECK_MS: usize = 4;
/// A candidate this close to (or below) the predicted image C/N0 is taken for the image, dB.
pub const IMAGE_MARGIN_DB: f64 = 6.0;
/// Doppler differences within this of a multiple of 1 kHz are checked, Hz (an acquisition
/// bin and its refinement error).
pub const IMAGE_DOPPLER_TOLERANCE_HZ: f64 = 150.0;
/// Pairs closer in C/N0 than this are not checked (images sit about 21-24 dB below), dB.
pub const IMAGE_MIN_DIFFERENCE_DB: f64 = 10.0;

/// A signal at a common sample: code offset (samples from that sample to the next code
/// start), Doppler and C/N0.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SignalAt {
    pub prn: Prn,
    pub code_offset_samples: f64,
    pub doppler_hz: f64,
    pub cn0_dbhz: f64,
}

/// The C/N0 at which `emitter`'s cross-correlation image appears in a search for
/// `candidate`'s PRN at the candidate's code offset and Doppler, dB-Hz.
pub fn image_cn0_dbhz(fs_hz: f64, emitter: &SignalAt, candidate: &SignalAt) -> f64 {
    let n = (fs_hz * 1e-3).round() as usize * IMAGE_CHECK_MS;
    let len = CA_CODE_LENGTH as f64;
    let phase_at = |s: &SignalAt| {
        let rate = CA_CHIP_RATE_HZ * (1.0 + s.doppler_hz / L1_HZ);
        (
            (len - s.code_offset_samples * rate / fs_hz).rem_euclid(len),
            rate,
        )
    };
    let (phase_e, rate_e) = phase_at(emitter);
    let (phase_c, rate_c) = phase_at(candidate);
    let mut code_e = vec![0.0f32; n];
    let mut code_c = vec![0.0f32; n];
    sample_code_into(&ca_code(emitter.prn), fs_hz, phase_e, rate_e, &mut code_e);
    sample_code_into(&ca_code(candidate.prn), fs_hz, phase_c, rate_c, &mut code_c);
    let per = n / IMAGE_CHECK_MS;
    let w = std::f64::consts::TAU * (emitter.doppler_hz - candidate.doppler_hz) / fs_hz;
    let mut power = 0.0;
    for p in 0..IMAGE_CHECK_MS {
        let (mut re, mut im) = (0.0f64, 0.0f64);
        for i in p * per..(p + 1) * per {
            let v = f64::from(code_e[i] * code_c[i]);
            let (s, c) = (w * i as f64).sin_cos();
            re += v * c;
            im += v * s;
        }
        power += (re * re + im * im) / (per * per) as f64;
    }
    let ratio = (power / IMAGE_CHECK_MS as f64).max(1e-12);
    emitter.cn0_dbhz + 10.0 * ratio.log10()
}

/// The strongest of `emitters` whose cross-correlation image explains `candidate` (see the
/// module doc), if any.
pub fn explaining_emitter(
    fs_hz: f64,
    candidate: &SignalAt,
    emitters: &[SignalAt],
) -> Option<SignalAt> {
    emitters
        .iter()
        .filter(|e| e.prn != candidate.prn)
        .filter(|e| e.cn0_dbhz - candidate.cn0_dbhz >= IMAGE_MIN_DIFFERENCE_DB)
        .filter(|e| {
            let df = e.doppler_hz - candidate.doppler_hz;
            let k = (df / 1000.0).round();
            (df - 1000.0 * k).abs() <= IMAGE_DOPPLER_TOLERANCE_HZ
        })
        .filter(|e| candidate.cn0_dbhz <= image_cn0_dbhz(fs_hz, e, candidate) + IMAGE_MARGIN_DB)
        .max_by(|a, b| a.cn0_dbhz.total_cmp(&b.cn0_dbhz))
        .copied()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Brute-force search of the image of PRN 1 in PRN 2's code space at a Doppler offset of
    /// 1 kHz: its strongest code offset gives an image 18-30 dB below, and the check calls a
    /// candidate there (at the image level) an image, but not a candidate 10 dB above it, nor
    /// one 500 Hz away from the multiple of 1 kHz.
    #[test]
    fn finds_the_image_level_of_a_strong_code() {
        let fs_hz = 2.046e6;
        let emitter = SignalAt {
            prn: Prn(1),
            code_offset_samples: 100.0,
            doppler_hz: 1500.0,
            cn0_dbhz: 55.0,
        };
        let period = fs_hz * 1e-3;
        let (best_offset, best) = (0..period as usize)
            .map(|o| {
                let c = SignalAt {
                    prn: Prn(2),
                    code_offset_samples: o as f64,
                    doppler_hz: 500.0,
                    cn0_dbhz: 0.0,
                };
                (o, image_cn0_dbhz(fs_hz, &emitter, &c))
            })
            .max_by(|a, b| a.1.total_cmp(&b.1))
            .unwrap();
        let below = emitter.cn0_dbhz - best;
        assert!((18.0..30.0).contains(&below), "image {below} dB below");
        let at_image = SignalAt {
            prn: Prn(2),
            code_offset_samples: best_offset as f64,
            doppler_hz: 500.0,
            cn0_dbhz: best,
        };
        assert_eq!(
            explaining_emitter(fs_hz, &at_image, &[emitter]).map(|e| e.prn),
            Some(Prn(1))
        );
        let strong = SignalAt {
            cn0_dbhz: best + IMAGE_MARGIN_DB + 4.0,
            ..at_image
        };
        assert_eq!(explaining_emitter(fs_hz, &strong, &[emitter]), None);
        let off_grid = SignalAt {
            doppler_hz: 1000.0,
            ..at_image
        };
        assert_eq!(explaining_emitter(fs_hz, &off_grid, &[emitter]), None);
    }
}
