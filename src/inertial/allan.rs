//! Allan deviation of inertial-sensor rate data, and the IEEE 952 noise-term fit.
//!
//! Inputs: evenly spaced rate samples `y_k` (rad/s for a gyro, m/s^2 for an accelerometer, or
//! any "frequency" quantity) and their rate `rate_hz`.
//! Outputs: [`AllanCurve`] (averaging times `tau_s`, deviations in the unit of the data,
//! number of second differences `n_pairs`) for the overlapping and the non-overlapping
//! estimator; [`NoiseFit`]: angle/velocity random walk `N` (unit * sqrt(s)), bias
//! instability `B` (unit of the data) and rate random walk `K` (unit / sqrt(s)), each with the
//! range of `tau` it was read from and a 95 % confidence interval from the equivalent degrees
//! of freedom.
//!
//! # Estimator
//! The rates are turned into a phase (integral) series once, `x_0 = 0`,
//! `x_k = dt * sum_{j<k} (y_j - mean(y))` (a cumulative sum, k = 0..=N; removing the mean changes
//! nothing in the second differences but keeps the sums small). For an averaging factor `m`
//! (`tau = m dt`) the Allan variance is
//! `sigma^2(tau) = sum_i (x_{i+2m} - 2 x_{i+m} + x_i)^2 / (2 n tau^2)`, over every start
//! `i` (overlapping, `n = N + 1 - 2m`) or every `m`-th one (non-overlapping,
//! `n = floor((N - 2m) / m) + 1`): O(N) per `tau`, no allocation per `tau` beyond the output.
//! Results with `n <= 1` are dropped.
//!
//! Octave averaging factors follow allantools (2024.06, `taus='octave'`): with `L = N + 1`
//! phase points, `tau_k = 2^k / rate` for `k = 0..=floor(log2 L)`, kept while `tau < L / rate`,
//! `m = floor(tau * rate)`, zero and duplicate `m` removed.
//!
//! # Noise-term fit (IEEE Std 952-1997 Annex C; El-Sheimy, Hou & Niu 2008)
//! Local log-log slopes `d_i` between neighbouring points are computed. The bias-instability
//! floor is the first local minimum (the first point whose right neighbour is higher; the last
//! point when the curve only falls): `B = sigma_min / sqrt(2 ln 2 / pi)` (= sigma_min / 0.664).
//! The random walk `N` is the line of slope -1/2 through the points left of the floor, read at
//! `tau = 1 s`; the rate random walk `K` the line of slope +1/2 through the points from the
//! floor on, read at `tau = 3 s`. Each line is fitted (intercept by least squares in log-log
//! with the slope fixed) over the longest run of consecutive segments whose slope is within
//! [`SLOPE_TOLERANCE`] of the line's; when no segment is, over the one segment whose slope is
//! closest (flagged `slope_matched = false`).
//!
//! # Confidence
//! The equivalent degrees of freedom (edf) of the overlapping Allan variance for white FM
//! (the `N` term) and random-walk FM (the `K` term) are the Howe-Allan-Barnes approximations
//! (NIST SP 1065, Riley 2008, sec. 5.3.3). A coefficient read from several points is a mean of
//! their log deviations, whose variance is at most the largest of theirs, so the interval uses
//! the smallest edf of the run (conservative): `sigma_true^2` lies in
//! `[edf s^2 / chi2_{0.975}(edf), edf s^2 / chi2_{0.025}(edf)]` with 95 % probability.
//!
//! Units: seconds for `tau`; deviations in the unit of the data.
//! References: IEEE Std 952-1997 (Annex C, Allan variance method); W. J. Riley, *Handbook of
//! Frequency Stability Analysis*, NIST SP 1065 (2008), eqs. 7 and 11 and sec. 5.3.3; D. W.
//! Allan, "Statistics of atomic frequency standards", Proc. IEEE 54(2), 1966; N. El-Sheimy,
//! H. Hou, X. Niu, "Analysis and modeling of inertial sensors using Allan variance", IEEE
//! Trans. Instrum. Meas. 57(1), 2008.

use serde::Serialize;

/// Bias-instability scale: the Allan deviation floor of flicker rate noise is
/// `B sqrt(2 ln 2 / pi)` = 0.664 B (IEEE Std 952-1997 C.1.3).
pub fn bias_instability_factor() -> f64 {
    (2.0 * std::f64::consts::LN_2 / std::f64::consts::PI).sqrt()
}

/// A segment belongs to a slope line when its log-log slope is within this of the line's.
pub const SLOPE_TOLERANCE: f64 = 0.25;
/// The random-walk line is read at this averaging time, s.
pub const N_READ_TAU_S: f64 = 1.0;
/// The rate-random-walk line is read at this averaging time, s.
pub const K_READ_TAU_S: f64 = 3.0;
/// Two-sided confidence level of the reported intervals.
pub const CONFIDENCE: f64 = 0.95;

/// Which estimator.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Overlap {
    /// Every start sample (allantools `oadev`).
    Overlapping,
    /// Starts `m` samples apart (allantools `adev`).
    NonOverlapping,
}

/// Why a curve could not be computed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum AllanError {
    /// The rate is not finite and positive.
    #[error("Allan deviation: sample rate {0} Hz: expected a finite rate > 0")]
    Rate(f64),
    /// Fewer samples than one Allan pair at the shortest tau needs.
    #[error("Allan deviation: {0} samples: expected at least 3")]
    TooShort(usize),
    /// A sample is NaN or infinite.
    #[error("Allan deviation: sample {index} is {value}: expected a finite number")]
    NotFinite {
        /// 0-based index of the sample.
        index: usize,
        /// Its value.
        value: f64,
    },
}

/// One Allan deviation curve.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AllanCurve {
    /// The estimator.
    pub overlap: Overlap,
    /// Rate of the input samples, Hz.
    pub rate_hz: f64,
    /// Number of input samples.
    pub samples: usize,
    /// Averaging factors (tau = m / rate).
    pub m: Vec<usize>,
    /// Averaging times, s.
    pub tau_s: Vec<f64>,
    /// Allan deviations, unit of the data.
    pub dev: Vec<f64>,
    /// Number of second differences averaged at each tau.
    pub n_pairs: Vec<usize>,
}

/// The octave averaging factors of allantools for `phase_points` phase samples.
pub fn octave_factors(phase_points: usize, rate_hz: f64) -> Vec<usize> {
    let len = phase_points as f64;
    let max_k = len.log2().floor() as i32;
    let mut out: Vec<usize> = (0..=max_k.max(0))
        .map(|k| 2f64.powi(k) / rate_hz)
        .filter(|&tau| tau > 0.0 && tau < len / rate_hz)
        .map(|tau| (tau * rate_hz).floor() as usize)
        .filter(|&m| m != 0)
        .collect();
    out.dedup();
    out
}

/// Allan deviation of `rates` (sampled at `rate_hz`) at the octave averaging times.
pub fn allan_deviation(
    rates: &[f64],
    rate_hz: f64,
    overlap: Overlap,
) -> Result<AllanCurve, AllanError> {
    if !(rate_hz.is_finite() && rate_hz > 0.0) {
        return Err(AllanError::Rate(rate_hz));
    }
    if let Some((index, &value)) = rates.iter().enumerate().find(|(_, y)| !y.is_finite()) {
        return Err(AllanError::NotFinite { index, value });
    }
    let n = rates.len();
    if n < 3 {
        return Err(AllanError::TooShort(n));
    }
    let dt = 1.0 / rate_hz;
    let mean = rates.iter().sum::<f64>() / n as f64;
    let mut phase = Vec::with_capacity(n + 1);
    phase.push(0.0);
    let mut acc = 0.0;
    for y in rates {
        acc += y - mean;
        phase.push(acc * dt);
    }
    let factors = octave_factors(n + 1, rate_hz);
    let mut curve = AllanCurve {
        overlap,
        rate_hz,
        samples: n,
        m: Vec::with_capacity(factors.len()),
        tau_s: Vec::with_capacity(factors.len()),
        dev: Vec::with_capacity(factors.len()),
        n_pairs: Vec::with_capacity(factors.len()),
    };
    for m in factors {
        if n < 2 * m {
            continue;
        }
        let stride = match overlap {
            Overlap::Overlapping => 1,
            Overlap::NonOverlapping => m,
        };
        let count = (n - 2 * m) / stride + 1;
        if count <= 1 {
            continue;
        }
        let mut sum = 0.0;
        let mut i = 0;
        while i + 2 * m <= n {
            let d = phase[i + 2 * m] - 2.0 * phase[i + m] + phase[i];
            sum += d * d;
            i += stride;
        }
        let dev = (sum / (2.0 * count as f64)).sqrt() / m as f64 * rate_hz;
        curve.m.push(m);
        curve.tau_s.push(m as f64 / rate_hz);
        curve.dev.push(dev);
        curve.n_pairs.push(count);
    }
    Ok(curve)
}

/// Equivalent degrees of freedom of the overlapping Allan variance of white FM noise
/// (`phase_points` = N + 1 phase samples, averaging factor `m`; NIST SP 1065 sec. 5.3.3).
pub fn edf_white_fm(phase_points: usize, m: usize) -> f64 {
    let n = phase_points as f64;
    let m = m as f64;
    (3.0 * (n - 1.0) / (2.0 * m) - 2.0 * (n - 2.0) / n) * 4.0 * m * m / (4.0 * m * m + 5.0)
}

/// Equivalent degrees of freedom of the overlapping Allan variance of random-walk FM noise
/// (NIST SP 1065 sec. 5.3.3).
pub fn edf_random_walk_fm(phase_points: usize, m: usize) -> f64 {
    let n = phase_points as f64;
    let m = m as f64;
    (n - 2.0) / m * ((n - 1.0).powi(2) - 3.0 * m * (n - 1.0) + 4.0 * m * m) / (n - 3.0).powi(2)
}

/// The factors `(lo, hi)` such that the true deviation lies in `[lo s, hi s]` with probability
/// [`CONFIDENCE`] for an estimate `s` with `edf` degrees of freedom.
pub fn deviation_interval_factors(edf: f64) -> (f64, f64) {
    let a = 1.0 - CONFIDENCE;
    let chi2_hi = crate::special::chi2_inverse_survival(a / 2.0, edf);
    let chi2_lo = crate::special::chi2_inverse_survival(1.0 - a / 2.0, edf);
    ((edf / chi2_hi).sqrt(), (edf / chi2_lo).sqrt())
}

/// A fixed-slope line on the log-log curve and the coefficient read from it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SlopeLine {
    /// The line's slope (-1/2 or +1/2).
    pub slope: f64,
    /// The line's value at `read_tau_s` (the noise coefficient), unit * s^-slope.
    pub coefficient: f64,
    /// Where the line is read, s.
    pub read_tau_s: f64,
    /// First and last tau of the points the line was fitted to, s.
    pub tau_range_s: [f64; 2],
    /// Number of curve points used.
    pub points: usize,
    /// Mean measured slope over the range.
    pub measured_slope: f64,
    /// Whether the range's segments matched the slope within [`SLOPE_TOLERANCE`].
    pub slope_matched: bool,
    /// Smallest equivalent degrees of freedom over the range.
    pub edf: f64,
    /// 95 % confidence interval of the coefficient.
    pub interval: [f64; 2],
}

/// The bias-instability floor.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BiasInstability {
    /// `sigma_min / 0.664`, unit of the data.
    pub value: f64,
    /// The Allan deviation at the floor.
    pub floor_dev: f64,
    /// Tau of the floor, s.
    pub tau_s: f64,
    /// True when the curve never turns up (the floor is the last point: an upper bound).
    pub at_last_tau: bool,
}

/// The three noise terms of a curve.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct NoiseFit {
    /// Angle / velocity random walk `N` (slope -1/2 at tau = 1 s), unit * sqrt(s).
    pub random_walk: Option<SlopeLine>,
    /// Bias instability `B`.
    pub bias_instability: Option<BiasInstability>,
    /// Rate random walk `K` (slope +1/2 at tau = 3 s), unit / sqrt(s).
    pub rate_random_walk: Option<SlopeLine>,
}

/// Fit the noise terms to an overlapping Allan deviation curve (see the module doc).
pub fn fit_noise_terms(curve: &AllanCurve) -> NoiseFit {
    let k = curve.dev.len();
    let positive = curve.dev.iter().all(|&d| d > 0.0 && d.is_finite());
    if k == 0 || !positive {
        return NoiseFit {
            random_walk: None,
            bias_instability: None,
            rate_random_walk: None,
        };
    }
    let floor = (0..k.saturating_sub(1))
        .find(|&i| curve.dev[i + 1] > curve.dev[i])
        .unwrap_or(k - 1);
    let bias_instability = Some(BiasInstability {
        value: curve.dev[floor] / bias_instability_factor(),
        floor_dev: curve.dev[floor],
        tau_s: curve.tau_s[floor],
        at_last_tau: floor == k - 1,
    });
    let phase_points = curve.samples + 1;
    // Segment i joins points i and i + 1.
    let random_walk = fit_line(curve, -0.5, N_READ_TAU_S, 0..floor, false, |m| {
        edf_white_fm(phase_points, m)
    });
    let rate_random_walk = fit_line(curve, 0.5, K_READ_TAU_S, floor..k - 1, true, |m| {
        edf_random_walk_fm(phase_points, m)
    });
    NoiseFit {
        random_walk,
        bias_instability,
        rate_random_walk,
    }
}

/// Log-log slope of segment `i`.
fn segment_slope(curve: &AllanCurve, i: usize) -> f64 {
    (curve.dev[i + 1] / curve.dev[i]).ln() / (curve.tau_s[i + 1] / curve.tau_s[i]).ln()
}

/// Fit a line of slope `slope` over the best run of segments in `segments` (ties go to the
/// longest taus when `prefer_long`), read at `read_tau_s`.
fn fit_line(
    curve: &AllanCurve,
    slope: f64,
    read_tau_s: f64,
    segments: std::ops::Range<usize>,
    prefer_long: bool,
    edf: impl Fn(usize) -> f64,
) -> Option<SlopeLine> {
    if segments.is_empty() {
        return None;
    }
    let matches = |i: usize| (segment_slope(curve, i) - slope).abs() <= SLOPE_TOLERANCE;
    // Longest run of matching segments.
    let mut best: Option<(usize, usize)> = None;
    let mut start = None;
    for i in segments.clone().chain(std::iter::once(segments.end)) {
        let ok = i < segments.end && matches(i);
        match (ok, start) {
            (true, None) => start = Some(i),
            (false, Some(s)) => {
                let len = i - s;
                let better = match best {
                    None => true,
                    Some((bs, be)) => len > be - bs || (len == be - bs && prefer_long),
                };
                if better {
                    best = Some((s, i));
                }
                start = None;
            }
            _ => {}
        }
    }
    let (run, slope_matched) = match best {
        Some(r) => (r, true),
        None => {
            let i = segments.clone().min_by(|&a, &b| {
                let da = (segment_slope(curve, a) - slope).abs();
                let db = (segment_slope(curve, b) - slope).abs();
                da.total_cmp(&db)
            })?;
            ((i, i + 1), false)
        }
    };
    // Points run.0 ..= run.1 (segments run.0 .. run.1).
    let points = run.0..=run.1;
    let count = run.1 - run.0 + 1;
    let intercept = points
        .clone()
        .map(|j| curve.dev[j].ln() - slope * curve.tau_s[j].ln())
        .sum::<f64>()
        / count as f64;
    let coefficient = (intercept + slope * read_tau_s.ln()).exp();
    let measured_slope =
        (run.0..run.1).map(|i| segment_slope(curve, i)).sum::<f64>() / (run.1 - run.0) as f64;
    let edf_min = points
        .clone()
        .map(|j| edf(curve.m[j]))
        .fold(f64::INFINITY, f64::min);
    let (lo, hi) = deviation_interval_factors(edf_min);
    Some(SlopeLine {
        slope,
        coefficient,
        read_tau_s,
        tau_range_s: [curve.tau_s[run.0], curve.tau_s[run.1]],
        points: count,
        measured_slope,
        slope_matched,
        edf: edf_min,
        interval: [coefficient * lo, coefficient * hi],
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A straight ramp of rates (constant rate drift R): sigma(tau) = R tau / sqrt(2) exactly.
    #[test]
    fn rate_ramp_gives_the_textbook_drift_line() {
        let rate_hz = 10.0;
        let r = 1e-3;
        let y: Vec<f64> = (0..1000).map(|k| r * k as f64 / rate_hz).collect();
        for overlap in [Overlap::Overlapping, Overlap::NonOverlapping] {
            let c = allan_deviation(&y, rate_hz, overlap).unwrap();
            assert_eq!(c.m, vec![1, 2, 4, 8, 16, 32, 64, 128, 256]);
            for (t, d) in c.tau_s.iter().zip(&c.dev) {
                let want = r * t / 2f64.sqrt();
                assert!((d / want - 1.0).abs() < 1e-9, "tau {t}: {d} vs {want}");
            }
        }
    }

    #[test]
    fn bad_input_is_an_error() {
        assert!(matches!(
            allan_deviation(&[1.0, f64::NAN, 2.0], 1.0, Overlap::Overlapping),
            Err(AllanError::NotFinite { index: 1, .. })
        ));
        assert!(matches!(
            allan_deviation(&[1.0, 2.0], 1.0, Overlap::Overlapping),
            Err(AllanError::TooShort(2))
        ));
        assert!(matches!(
            allan_deviation(&[1.0; 8], 0.0, Overlap::Overlapping),
            Err(AllanError::Rate(_))
        ));
    }

    /// The edf formulas against values worked by hand from SP 1065 sec. 5.3.3.
    #[test]
    fn edf_values() {
        // White FM, N = 1025 phase points, m = 1: (3*1024/2 - 2*1023/1025) * 4/9.
        let want = (1536.0 - 2.0 * 1023.0 / 1025.0) * 4.0 / 9.0;
        assert!((edf_white_fm(1025, 1) - want).abs() < 1e-9);
        // Random-walk FM, m = (N - 1) / 4.
        let e = edf_random_walk_fm(1025, 256);
        let want = 1023.0 / 256.0 * (1024.0f64.powi(2) - 3.0 * 256.0 * 1024.0 + 4.0 * 65536.0)
            / 1022.0f64.powi(2);
        assert!((e - want).abs() < 1e-9);
        let (lo, hi) = deviation_interval_factors(1e6);
        assert!(lo < 1.0 && hi > 1.0 && hi - lo < 0.01, "{lo} {hi}");
    }
}
