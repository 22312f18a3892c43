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
//! hide it (noise-free simulated files) it passes any detector, and its C/N0 estimate, made
//! against a floor of cross-correlations, is meaningless. The check therefore works on the
//! samples themselves: it measures the power of the candidate's replica (its code phase and
//! Doppler) and of each stronger signal's replica in the same [`IMAGE_CHECK_MS`] code periods
//! (1 ms coherent, powers averaged), predicts the image level by correlating the candidate's
//! replica with a noise-free copy of the strong signal, and calls the candidate an image when
//! its measured power is within [`IMAGE_MARGIN_DB`] of (or below) the strong signal's measured
//! power times the predicted ratio. Only signals whose Doppler differs from the candidate's by
//! a multiple of 1 kHz within [`IMAGE_DOPPLER_TOLERANCE_HZ`], and whose measured power is at
//! least [`IMAGE_MIN_DIFFERENCE_DB`] above the candidate's, are checked.

use crate::signal::{ca_code, sample_code_into, Prn, CA_CHIP_RATE_HZ, CA_CODE_LENGTH, L1_HZ};
use num_complex::{Complex32, Complex64};

/// Code periods correlated for the image prediction (1 ms coherent each, powers averaged).
pub const IMAGE_CHECK_MS: usize = 4;
/// A candidate this close to (or below) the predicted image power is taken for the image, dB.
pub const IMAGE_MARGIN_DB: f64 = 6.0;
/// Doppler differences within this of a multiple of 1 kHz are checked, Hz (an acquisition
/// bin and its refinement error).
pub const IMAGE_DOPPLER_TOLERANCE_HZ: f64 = 150.0;
/// Signals less than this above the candidate in measured power are not checked (images sit
/// about 21-24 dB below), dB.
pub const IMAGE_MIN_DIFFERENCE_DB: f64 = 10.0;

/// A signal at a common sample (the first of the samples checked): code offset (samples to
/// the next code start) and Doppler.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SignalAt {
    pub prn: Prn,
    pub code_offset_samples: f64,
    pub doppler_hz: f64,
}

/// The replica of `s` over `n` samples at `fs_hz`: its code (+-1) and carrier, as the
/// complex conjugate a correlation multiplies by.
fn replica(fs_hz: f64, s: &SignalAt, n: usize) -> Vec<Complex32> {
    let len = CA_CODE_LENGTH as f64;
    let rate = CA_CHIP_RATE_HZ * (1.0 + s.doppler_hz / L1_HZ);
    let phase = (len - s.code_offset_samples * rate / fs_hz).rem_euclid(len);
    let mut code = vec![0.0f32; n];
    sample_code_into(&ca_code(s.prn), fs_hz, phase, rate, &mut code);
    let w = -std::f64::consts::TAU * s.doppler_hz / fs_hz;
    code.iter()
        .enumerate()
        .map(|(i, &c)| {
            let (sn, cs) = (w * i as f64).sin_cos();
            Complex32::new(c * cs as f32, c * sn as f32)
        })
        .collect()
}

/// Mean power of 1 ms coherent correlations of `x` with `r` over [`IMAGE_CHECK_MS`] periods of
/// `per` samples (each normalised by the period length squared).
fn mean_power(x: &[Complex32], r: &[Complex32], per: usize) -> f64 {
    (0..IMAGE_CHECK_MS)
        .map(|p| {
            let z: Complex64 = x[p * per..(p + 1) * per]
                .iter()
                .zip(&r[p * per..(p + 1) * per])
                .map(|(a, b)| {
                    Complex64::new(a.re as f64, a.im as f64)
                        * Complex64::new(b.re as f64, b.im as f64)
                })
                .sum();
            z.norm_sqr() / (per * per) as f64
        })
        .sum::<f64>()
        / IMAGE_CHECK_MS as f64
}

/// Samples per code period at `fs_hz` and the samples the check needs.
fn check_len(fs_hz: f64) -> (usize, usize) {
    let per = (fs_hz * 1e-3).round() as usize;
    (per, per * IMAGE_CHECK_MS)
}

/// Predicted power of `emitter`'s image in `candidate`'s replica, relative to the emitter's own
/// correlation power (a noise-free copy of the emitter correlated with both replicas).
pub fn image_ratio(fs_hz: f64, emitter: &SignalAt, candidate: &SignalAt) -> f64 {
    let (per, n) = check_len(fs_hz);
    let r_e = replica(fs_hz, emitter, n);
    let r_c = replica(fs_hz, candidate, n);
    let copy: Vec<Complex32> = r_e.iter().map(|z| z.conj()).collect();
    mean_power(&copy, &r_c, per) / mean_power(&copy, &r_e, per).max(1e-30)
}

/// The strongest of `emitters` whose cross-correlation image explains `candidate` in
/// `samples` (which start at the common sample the signals refer to; see the module doc), if
/// any. `None` too when `samples` is shorter than [`IMAGE_CHECK_MS`] code periods.
pub fn explaining_emitter(
    fs_hz: f64,
    samples: &[Complex32],
    candidate: &SignalAt,
    emitters: &[SignalAt],
) -> Option<SignalAt> {
    let (per, n) = check_len(fs_hz);
    if samples.len() < n {
        return None;
    }
    let x = &samples[..n];
    let p_c = mean_power(x, &replica(fs_hz, candidate, n), per);
    let min_ratio = 10f64.powf(IMAGE_MIN_DIFFERENCE_DB / 10.0);
    let margin = 10f64.powf(IMAGE_MARGIN_DB / 10.0);
    emitters
        .iter()
        .filter(|e| e.prn != candidate.prn)
        .filter(|e| {
            let df = e.doppler_hz - candidate.doppler_hz;
            let k = (df / 1000.0).round();
            (df - 1000.0 * k).abs() <= IMAGE_DOPPLER_TOLERANCE_HZ
        })
        .map(|e| (e, mean_power(x, &replica(fs_hz, e, n), per)))
        .filter(|(_, p_e)| *p_e >= min_ratio * p_c)
        .filter(|(e, p_e)| p_c <= margin * p_e * image_ratio(fs_hz, e, candidate))
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .map(|(e, _)| *e)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A noise-free PRN 1 alone: the strongest image in PRN 2's code space at a Doppler
    /// offset of 1 kHz (found by brute force over every code offset) lies 18-30 dB below it
    /// and is called an image of PRN 1; the same cell with a real PRN 2 signal added 10 dB
    /// above the image is not, nor is a candidate 500 Hz off the kilohertz grid.
    #[test]
    fn finds_the_image_of_a_strong_code() {
        let fs_hz = 2.046e6;
        let emitter = SignalAt {
            prn: Prn(1),
            code_offset_samples: 100.0,
            doppler_hz: 1500.0,
        };
        let (per, n) = check_len(fs_hz);
        let x: Vec<Complex32> = replica(fs_hz, &emitter, n)
            .iter()
            .map(|z| z.conj())
            .collect();
        let at = |o: usize| SignalAt {
            prn: Prn(2),
            code_offset_samples: o as f64,
            doppler_hz: 500.0,
        };
        let (best, power) = (0..per)
            .map(|o| (o, mean_power(&x, &replica(fs_hz, &at(o), n), per)))
            .max_by(|a, b| a.1.total_cmp(&b.1))
            .unwrap();
        let own = mean_power(&x, &replica(fs_hz, &emitter, n), per);
        let below_db = 10.0 * (own / power).log10();
        assert!(
            (18.0..30.0).contains(&below_db),
            "image {below_db} dB below"
        );
        let predicted = image_ratio(fs_hz, &emitter, &at(best));
        assert!((predicted * own / power - 1.0).abs() < 1e-3);
        assert_eq!(
            explaining_emitter(fs_hz, &x, &at(best), &[emitter]).map(|e| e.prn),
            Some(Prn(1))
        );
        // A real PRN 2 at the image's cell, 10 dB above the image.
        let amp = (10.0 * power).sqrt() as f32;
        let real: Vec<Complex32> = x
            .iter()
            .zip(replica(fs_hz, &at(best), n))
            .map(|(a, b)| a + b.conj() * amp)
            .collect();
        assert_eq!(
            explaining_emitter(fs_hz, &real, &at(best), &[emitter]),
            None
        );
        let off_grid = SignalAt {
            doppler_hz: 1000.0,
            ..at(best)
        };
        assert_eq!(explaining_emitter(fs_hz, &x, &off_grid, &[emitter]), None);
    }
}
