//! Integrity of a fix: per-satellite measurement validity before the solver (a C/N0 floor and
//! a check of each pseudorange against its own prediction), and protection levels (HPL, VPL)
//! with the alert limit that decides whether a fix is valid.
//!
//! Inputs: observation epochs (pseudorange m, Doppler Hz, C/N0 dB-Hz, receiver time), the
//! final least-squares geometry of a fix (ENU line-of-sight vectors) with each satellite's
//! measurement sigma (m), the RAIM false-alarm and missed-detection
//! probabilities. Outputs: the screened epoch with the excluded measurements and why
//! ([`ScreenedOut`]), [`ProtectionLevels`] (m) and the validity of a fix ([`Integrity`]).
//! Units: metres, seconds, dB-Hz.
//!
//! **C/N0 floor** ([`DEFAULT_CN0_FLOOR_DBHZ`], 27 dB-Hz). The thermal code noise of the
//! receiver's narrow DLL (non-coherent early-minus-late power, noise bandwidth B = 0.5 Hz,
//! early-late spacing d = 0.4 chip, coherent integration T = 10 ms; Kaplan & Hegarty 3rd ed.
//! eq. 8.69: sigma^2 = B d / (2 C/N0) (1 + 2 / (T C/N0 (2 - d))) chip^2, see
//! [`dll_code_sigma_m`]) is 0.52 m at 45 dB-Hz, 2.4 m at 32 dB-Hz, 4.6 m at 27, 6.2 m at 25.
//! The protection levels take each satellite's sigma from that noise at its own C/N0, so a
//! weak satellite raises the protection level rather than hiding in it, and the floor only has
//! to keep out what a false lock on noise looks like: on a noise-only signal (32 PRNs x 60 s,
//! 0.53 channel-hours, `tests/integrity.rs`) the falsely locked channels reported at most 26.2
//! dB-Hz. 27 dB-Hz is also where the weak-signal start is meant to use satellites. (A floor at
//! 32 dB-Hz, where the DLL noise reaches the error model's zenith sigma, ended every fix of a
//! 30 dB-Hz file that gives 3.6 m fixes without it.) `--cn0-floor` changes it (a measurement
//! without C/N0, as in a RINEX file with no S1C, is kept).
//!
//! **Prediction check.** Each satellite's pseudorange is predicted from its previous accepted
//! one and the range rate -lambda * Doppler (trapezoid of the two epochs' Dopplers, exact for
//! a constant range acceleration). The prediction errors of all the predicted satellites share
//! the receiver clock's change (including the whole-millisecond steps of the receiver's time
//! tag), so their median is removed; a satellite more than [`DEFAULT_PREDICTION_GATE_M`] from
//! the median is excluded. A satellite excluded [`RESEED_AFTER_EPOCHS`] epochs in a row is
//! re-seeded from its current pseudorange (it is still excluded in that epoch). With fewer
//! than 3 predicted satellites there is no median to trust and no check.
//!
//! **Protection levels** use the receiver's own measurement sigmas
//! ([`measurement_sigma_m`]: the DLL's thermal code noise at each satellite's C/N0), not the
//! solver's a-priori error model: they bound the position error a faulty or noisy tracking
//! measurement can cause without being detected, and grow as the C/N0 falls (at 45 dB-Hz a
//! satellite's sigma is 0.5 m, at 30 dB-Hz 2.9 m). Broadcast orbit/clock and ionosphere
//! residuals (the error model's SISRE 2.4 m and 50 % of the Klobuchar delay) are not in
//! them: with those, 6 satellites give an HPL near 70 m, above the 50 m alert limit at any
//! C/N0. (R. G. Brown and G. Y. Chin, "GPS RAIM: calculation of thresholds
//! and protection radius using chi-square methods - a geometric approach", RTCA
//! 491-94/SC159-584, 1994; T. Walter and P. Enge, "Weighted RAIM for precision approach",
//! ION GPS 1995): with the weighted solution A = (H^T W H)^-1 H^T W and the residual test
//! r^T W r (chi-square, N - 4 degrees of freedom, threshold for Pfa), a bias b on satellite i
//! moves the horizontal position by |A_H,i| b and the test's non-centrality by
//! lambda = b^2 (W (I - H A))_ii, so the horizontal slope is
//! |A_H,i| / sqrt((W (I - H A))_ii). HPL = max_i slope_H,i * sqrt(lambda_det), where
//! lambda_det is the non-centrality at which the test misses with probability Pmd
//! ([`DEFAULT_P_MISSED_DETECTION`], 1e-3); VPL likewise with the up component. Defined with
//! at least 5 satellites.
//!
//! **Validity.** A fix is valid when RAIM passed (or passed after excluding a satellite) and
//! HPL is at most the alert limit ([`DEFAULT_ALERT_LIMIT_M`], 50 m horizontal). A fix with
//! fewer than 5 satellites (RAIM unavailable) or a failed test is invalid.

use crate::observables::ObservationEpoch;
use crate::signal::{Prn, CA_CHIP_RATE_HZ, L1_WAVELENGTH_M};
use crate::time::GpsTime;
use crate::units::SPEED_OF_LIGHT_M_S;
use nalgebra::{DMatrix, Vector3};
use serde::Serialize;
use std::collections::BTreeMap;
use std::sync::Mutex;

/// Default horizontal alert limit, m (`--alert-limit-m`).
pub const DEFAULT_ALERT_LIMIT_M: f64 = 50.0;
/// Default probability of a missed detection for the protection levels.
pub const DEFAULT_P_MISSED_DETECTION: f64 = 1e-3;
/// Default C/N0 floor, dB-Hz (see the module doc for the derivation).
pub const DEFAULT_CN0_FLOOR_DBHZ: f64 = 27.0;
/// Default gate of the prediction check, m.
pub const DEFAULT_PREDICTION_GATE_M: f64 = 30.0;
/// Longest gap over which a pseudorange is predicted, s (longer: re-seeded).
pub const MAX_PREDICTION_GAP_S: f64 = 60.0;
/// Consecutive exclusions after which a satellite's prediction is re-seeded.
pub const RESEED_AFTER_EPOCHS: u32 = 10;

/// The receiver's narrow-DLL settings behind [`DEFAULT_CN0_FLOOR_DBHZ`]: noise bandwidth, Hz.
pub const FLOOR_DLL_BN_HZ: f64 = 0.5;
/// Early-late spacing, chips.
pub const FLOOR_DLL_SPACING_CHIPS: f64 = 0.4;
/// Coherent integration, s.
pub const FLOOR_DLL_COHERENT_S: f64 = 0.01;

/// Thermal code noise (1 sigma, m) of a non-coherent early-minus-late power DLL (Kaplan &
/// Hegarty 3rd ed. eq. 8.69) at `cn0_dbhz` with noise bandwidth `bn_hz`, early-late spacing
/// `spacing_chips` and coherent integration `t_s`.
pub fn dll_code_sigma_m(cn0_dbhz: f64, bn_hz: f64, spacing_chips: f64, t_s: f64) -> f64 {
    let loop_settings = crate::tracking::LoopSettings {
        pll_bn_hz: 0.0,
        fll_bn_hz: 0.0,
        dll_bn_hz: bn_hz,
        early_offset_chips: spacing_chips / 2.0,
        coherent_ms: (t_s * 1e3).round().max(1.0) as u32,
    };
    let n = crate::tracking::CodeTrackingNoise::at(cn0_dbhz, &loop_settings);
    n.var_chips2.sqrt() * SPEED_OF_LIGHT_M_S / CA_CHIP_RATE_HZ
}

/// The measurement sigma of the protection levels, m: the thermal code noise of the narrow DLL
/// at the measurement's C/N0 ([`dll_code_sigma_m`]), or, without a C/N0, the code term of the
/// error model (a^2 + (b / sin el)^2).
pub fn measurement_sigma_m(
    cn0_dbhz: Option<f64>,
    elevation_rad: f64,
    errors: &super::ErrorModel,
) -> f64 {
    match cn0_dbhz {
        Some(c) => dll_code_sigma_m(
            c,
            FLOOR_DLL_BN_HZ,
            FLOOR_DLL_SPACING_CHIPS,
            FLOOR_DLL_COHERENT_S,
        ),
        None => {
            let s = elevation_rad.max(0.05).sin();
            errors.code_zenith_m.hypot(errors.code_elevation_m / s)
        }
    }
}

/// Horizontal and vertical protection levels of one fix, m.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ProtectionLevels {
    pub hpl_m: f64,
    pub vpl_m: f64,
}

/// The integrity verdict of one fix.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Integrity {
    /// Protection levels (None with fewer than 5 satellites: no redundancy).
    pub protection: Option<ProtectionLevels>,
    /// The horizontal alert limit applied, m.
    pub alert_limit_m: f64,
    /// Whether the fix may be used (see the module doc).
    pub valid: bool,
}

impl Integrity {
    /// The verdict for a fix with `protection`, RAIM outcome `raim_ok` (passed or excluded).
    pub fn judge(protection: Option<ProtectionLevels>, raim_ok: bool, alert_limit_m: f64) -> Self {
        let valid = raim_ok && protection.is_some_and(|p| p.hpl_m <= alert_limit_m);
        Integrity {
            protection,
            alert_limit_m,
            valid,
        }
    }

    pub fn hpl_m(&self) -> Option<f64> {
        self.protection.map(|p| p.hpl_m)
    }

    pub fn vpl_m(&self) -> Option<f64> {
        self.protection.map(|p| p.vpl_m)
    }
}

/// CDF of the non-central chi-square with `dof` degrees of freedom and non-centrality
/// `lambda` at `x`: the Poisson(lambda/2) mixture of central chi-square CDFs (Abramowitz &
/// Stegun 26.4.25).
pub fn noncentral_chi2_cdf(x: f64, dof: f64, lambda: f64) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    let half = lambda / 2.0;
    let centre = half.floor() as i64;
    let width = (10.0 * half.sqrt() + 30.0) as i64;
    let lo = (centre - width).max(0);
    let hi = centre + width;
    let mut sum = 0.0;
    for j in lo..=hi {
        let jf = j as f64;
        let ln_w = if half > 0.0 {
            -half + jf * half.ln() - crate::special::ln_gamma(jf + 1.0)
        } else if j == 0 {
            0.0
        } else {
            continue;
        };
        let q = crate::special::chi2_survival(x, dof + 2.0 * jf);
        sum += ln_w.exp() * (1.0 - q);
    }
    sum.clamp(0.0, 1.0)
}

type BiasKey = (usize, u64, u64);
static DETECTION_BIAS_CACHE: Mutex<Vec<(BiasKey, f64)>> = Mutex::new(Vec::new());

/// sqrt(lambda_det): the square root of the non-centrality at which the chi-square test with
/// `dof` degrees of freedom and false-alarm probability `p_fa` misses with probability
/// `p_md` (bisection; cached per arguments).
pub fn detection_bias(dof: usize, p_fa: f64, p_md: f64) -> f64 {
    let key = (dof, p_fa.to_bits(), p_md.to_bits());
    if let Ok(c) = DETECTION_BIAS_CACHE.lock() {
        if let Some(&(_, v)) = c.iter().find(|(k, _)| *k == key) {
            return v;
        }
    }
    let k = dof.max(1) as f64;
    let t = crate::special::chi2_inverse_survival(p_fa, k);
    let (mut lo, mut hi) = (0.0f64, 1.0f64);
    while noncentral_chi2_cdf(t, k, hi * hi) > p_md && hi < 1e4 {
        lo = hi;
        hi *= 2.0;
    }
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if noncentral_chi2_cdf(t, k, mid * mid) > p_md {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let v = 0.5 * (lo + hi);
    if let Ok(mut c) = DETECTION_BIAS_CACHE.lock() {
        c.push((key, v));
    }
    v
}

/// Protection levels from the ENU line-of-sight unit vectors (receiver to satellite) and the
/// weights (1/sigma^2, m^-2) of the used satellites; None with fewer than 5 or a singular
/// geometry. A satellite whose bias the test cannot see (no redundancy) gives infinite levels.
pub fn protection_levels(
    los_enu: &[Vector3<f64>],
    weights: &[f64],
    p_fa: f64,
    p_md: f64,
) -> Option<ProtectionLevels> {
    let n = los_enu.len();
    if n < 5 || weights.len() != n {
        return None;
    }
    let h = DMatrix::from_fn(n, 4, |i, j| if j < 3 { -los_enu[i][j] } else { 1.0 });
    let w = DMatrix::from_diagonal(&nalgebra::DVector::from_column_slice(weights));
    let ht_w = h.transpose() * &w;
    let ninv = (&ht_w * &h).try_inverse()?;
    let a = &ninv * &ht_w; // 4 x n
    let ha = &h * &a; // n x n
    let (mut slope_h, mut slope_v) = (0.0f64, 0.0f64);
    for i in 0..n {
        let ws = weights[i] * (1.0 - ha[(i, i)]);
        let (sh, sv) = if ws > 1e-12 * weights[i] {
            (
                a[(0, i)].hypot(a[(1, i)]) / ws.sqrt(),
                a[(2, i)].abs() / ws.sqrt(),
            )
        } else {
            (f64::INFINITY, f64::INFINITY)
        };
        slope_h = slope_h.max(sh);
        slope_v = slope_v.max(sv);
    }
    let k = detection_bias(n - 4, p_fa, p_md);
    Some(ProtectionLevels {
        hpl_m: slope_h * k,
        vpl_m: slope_v * k,
    })
}

/// Why a measurement was kept out of the solution.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ExclusionReason {
    /// C/N0 below the floor.
    Cn0Floor,
    /// Pseudorange more than the gate from its prediction.
    Prediction,
}

/// One measurement excluded before the solver.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ScreenedOut {
    pub prn: Prn,
    pub reason: ExclusionReason,
    /// C/N0 (floor) or the prediction error after the common part (prediction), dB-Hz or m.
    pub value: f64,
}

/// Settings of the measurement screen.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ScreenConfig {
    /// Measurements below this C/N0 are excluded, dB-Hz (None: no floor).
    pub cn0_floor_dbhz: Option<f64>,
    /// Gate of the prediction check, m (None: no check).
    pub prediction_gate_m: Option<f64>,
}

impl Default for ScreenConfig {
    fn default() -> Self {
        ScreenConfig {
            cn0_floor_dbhz: Some(DEFAULT_CN0_FLOOR_DBHZ),
            prediction_gate_m: Some(DEFAULT_PREDICTION_GATE_M),
        }
    }
}

#[derive(Debug, Clone, Copy)]
struct Reference {
    t_rx: GpsTime,
    pseudorange_m: f64,
    doppler_hz: Option<f64>,
    rejected_in_row: u32,
}

/// Measurements excluded by the screen so far, by reason.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct ScreenCounts {
    pub cn0_floor: usize,
    pub prediction: usize,
}

/// The per-satellite screen (see the module doc): keeps each satellite's last accepted
/// pseudorange and counts the exclusions.
#[derive(Debug, Clone, Default)]
pub struct MeasurementScreen {
    config: ScreenConfig,
    refs: BTreeMap<Prn, Reference>,
    counts: ScreenCounts,
}

impl MeasurementScreen {
    pub fn new(config: ScreenConfig) -> Self {
        MeasurementScreen {
            config,
            refs: BTreeMap::new(),
            counts: ScreenCounts::default(),
        }
    }

    /// The exclusions so far.
    pub fn counts(&self) -> ScreenCounts {
        self.counts
    }

    /// The epoch without the measurements that fail, and those that failed.
    pub fn screen(&mut self, epoch: &ObservationEpoch) -> (ObservationEpoch, Vec<ScreenedOut>) {
        let mut out = Vec::new();
        let mut kept = Vec::with_capacity(epoch.sats.len());
        for s in &epoch.sats {
            match (self.config.cn0_floor_dbhz, s.cn0_dbhz) {
                (Some(floor), Some(c)) if c < floor => out.push(ScreenedOut {
                    prn: s.prn,
                    reason: ExclusionReason::Cn0Floor,
                    value: c,
                }),
                _ => kept.push(*s),
            }
        }
        if let Some(gate) = self.config.prediction_gate_m {
            let errors: Vec<Option<f64>> = kept
                .iter()
                .map(|s| {
                    let r = self.refs.get(&s.prn)?;
                    let dt = epoch.t_rx.seconds_since(r.t_rx);
                    if !(dt > 0.0 && dt <= MAX_PREDICTION_GAP_S) {
                        return None;
                    }
                    let d = match (r.doppler_hz, s.doppler_hz) {
                        (Some(a), Some(b)) => 0.5 * (a + b),
                        _ => return None,
                    };
                    let predicted = r.pseudorange_m - L1_WAVELENGTH_M * d * dt;
                    Some(s.pseudorange_m - predicted)
                })
                .collect();
            let mut known: Vec<f64> = errors.iter().flatten().copied().collect();
            let median = (known.len() >= 3).then(|| {
                known.sort_by(f64::total_cmp);
                let m = known.len();
                if m % 2 == 1 {
                    known[m / 2]
                } else {
                    0.5 * (known[m / 2 - 1] + known[m / 2])
                }
            });
            let mut passed = Vec::with_capacity(kept.len());
            for (s, e) in kept.into_iter().zip(errors) {
                let off = match (median, e) {
                    (Some(m), Some(e)) => Some(e - m),
                    _ => None,
                };
                let bad = off.is_some_and(|o| o.abs() > gate || !o.is_finite());
                let reference = Reference {
                    t_rx: epoch.t_rx,
                    pseudorange_m: s.pseudorange_m,
                    doppler_hz: s.doppler_hz,
                    rejected_in_row: 0,
                };
                if bad {
                    out.push(ScreenedOut {
                        prn: s.prn,
                        reason: ExclusionReason::Prediction,
                        value: off.unwrap_or(f64::NAN),
                    });
                    if let Some(r) = self.refs.get_mut(&s.prn) {
                        r.rejected_in_row += 1;
                        if r.rejected_in_row >= RESEED_AFTER_EPOCHS {
                            *r = reference;
                        }
                    }
                } else {
                    self.refs.insert(s.prn, reference);
                    passed.push(s);
                }
            }
            kept = passed;
        }
        for o in &out {
            match o.reason {
                ExclusionReason::Cn0Floor => self.counts.cn0_floor += 1,
                ExclusionReason::Prediction => self.counts.prediction += 1,
            }
        }
        (
            ObservationEpoch {
                t_rx: epoch.t_rx,
                sample: epoch.sample,
                sats: kept,
            },
            out,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::observables::SatObservation;

    #[test]
    fn detection_bias_matches_the_central_limit() {
        // With lambda = 0 the test misses with probability 1 - Pfa: a bias of zero misses at
        // Pmd = 1 - Pfa.
        assert!(
            (noncentral_chi2_cdf(10.0, 3.0, 0.0)
                - (1.0 - crate::special::chi2_survival(10.0, 3.0)))
            .abs()
                < 1e-12
        );
        // dof 1: the statistic is (z + b)^2, so P(miss) = Phi(sqrt(T) - b) - Phi(-sqrt(T) - b);
        // at Pfa 1e-5 (sqrt(T) = 4.417) and Pmd 1e-3 the bias is 4.417 + 3.090 = 7.507.
        let b = detection_bias(1, 1e-5, 1e-3);
        assert!((b - 7.507).abs() < 0.01, "{b}");
        assert!(detection_bias(6, 1e-5, 1e-3) > b);
    }

    #[test]
    fn protection_levels_grow_with_weaker_geometry() {
        // Six satellites at alternating elevations (one elevation for all would leave the
        // zenith satellite alone to separate height from clock: no redundancy) and one at
        // zenith.
        let ring =
            |el: f64, az: f64| Vector3::new(el.cos() * az.sin(), el.cos() * az.cos(), el.sin());
        let mut los: Vec<Vector3<f64>> = (0..6)
            .map(|k| {
                ring(
                    0.3 + 0.3 * (k % 2) as f64,
                    k as f64 * std::f64::consts::TAU / 6.0,
                )
            })
            .collect();
        los.push(Vector3::new(0.0, 0.0, 1.0));
        let w = vec![1.0 / 9.0; los.len()];
        let good = protection_levels(&los, &w, 1e-5, 1e-3).unwrap();
        let weak = protection_levels(&los[..5], &w[..5], 1e-5, 1e-3).unwrap();
        assert!(good.hpl_m.is_finite() && good.hpl_m > 0.0);
        assert!(weak.hpl_m > good.hpl_m, "{weak:?} {good:?}");
        assert!(protection_levels(&los[..4], &w[..4], 1e-5, 1e-3).is_none());
    }

    #[test]
    fn screen_excludes_a_jump_and_a_weak_satellite() {
        let obs = |prn: u8, pr: f64, cn0: f64| SatObservation {
            prn: Prn(prn),
            pseudorange_m: pr,
            carrier_phase_cycles: None,
            doppler_hz: Some(0.0),
            cn0_dbhz: Some(cn0),
            lli: 0,
        };
        let mut screen = MeasurementScreen::new(ScreenConfig::default());
        let t0 = GpsTime::new(2190, 1000.0);
        let e0 = ObservationEpoch {
            t_rx: t0,
            sample: None,
            sats: (1..=5).map(|p| obs(p, 2.0e7 + p as f64, 45.0)).collect(),
        };
        assert!(screen.screen(&e0).1.is_empty());
        // One second later: every range grows by a common 300 km (a clock step), PRN 3 by
        // 2 km more, PRN 5 is weak.
        let mut e1 = e0.clone();
        e1.t_rx = t0.add_seconds(1.0);
        for s in e1.sats.iter_mut() {
            s.pseudorange_m += 3.0e5;
        }
        e1.sats[2].pseudorange_m += 2000.0;
        e1.sats[4].cn0_dbhz = Some(20.0);
        let (kept, out) = screen.screen(&e1);
        let prns: Vec<u8> = kept.sats.iter().map(|s| s.prn.0).collect();
        assert_eq!(prns, vec![1, 2, 4]);
        assert_eq!(out.len(), 2);
        assert!(out
            .iter()
            .any(|o| o.prn == Prn(3) && o.reason == ExclusionReason::Prediction));
        assert!(out
            .iter()
            .any(|o| o.prn == Prn(5) && o.reason == ExclusionReason::Cn0Floor));
    }

    #[test]
    fn floor_derivation() {
        let s = |c| {
            dll_code_sigma_m(
                c,
                FLOOR_DLL_BN_HZ,
                FLOOR_DLL_SPACING_CHIPS,
                FLOOR_DLL_COHERENT_S,
            )
        };
        assert!((s(45.0) - 0.52).abs() < 0.02, "{}", s(45.0));
        assert!((s(32.0) - 2.42).abs() < 0.01, "{}", s(32.0));
        assert!(
            (s(DEFAULT_CN0_FLOOR_DBHZ) - 4.63).abs() < 0.01,
            "{}",
            s(27.0)
        );
    }
}
