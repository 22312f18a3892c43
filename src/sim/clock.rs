//! Receiver clock: deterministic bias and drift with oscillator noise.
//!
//! Inputs: a [`ClockConfig`] (initial bias and drift, an oscillator preset or explicit
//! power-law coefficients h0, h-1, h-2), the duration to cover and a seed.
//! Outputs: [`ReceiverClock::bias_s`] and [`ReceiverClock::drift_s_s`] at any time from scenario
//! start. Convention: bias = receiver clock reading − true time, so a positive bias makes every
//! pseudorange longer by `c * bias`; drift is the time derivative of the bias (the fractional
//! frequency offset y(t)).
//! Units: seconds, seconds per second; h coefficients of the one-sided fractional-frequency
//! spectrum `S_y(f) = h0 + h-1/f + h-2/f^2` (1/Hz, dimensionless, Hz).
//!
//! # Model
//! The standard two-state clock model (Brown & Hwang, 4th ed., sec. 9.3; van Dierendonck,
//! McGraw & Brown 1984): the frequency y is a random walk of density `S_g = 2 pi^2 h-2`,
//! discretised exactly (phase/frequency covariance `[[S_g T^3/3, S_g T^2/2], [S_g T^2/2,
//! S_g T]]`), plus white frequency noise of one-sided density `h0`.
//!
//! White frequency noise is band-limited: it is realised as a first-order Gauss-Markov
//! frequency with time constant `tau_c` ([`PowerLaw::white_fm_tau_s`]) and variance
//! `h0 / (4 tau_c)`, whose spectrum equals `h0` below the corner 1 / (2 pi tau_c) and falls as
//! 1/f^2 above it. Its Allan variance is
//! `(h0 tau_c / (4 tau^2)) (2 tau/tau_c - 3 + 4 e^(-tau/tau_c) - e^(-2 tau/tau_c))`
//! ([`white_fm_allan_variance`]), i.e. `h0 / (2 tau) (1 - 3 tau_c / (2 tau))` for tau >> tau_c.
//! Why: the h-coefficients of Brown & Hwang Table 9.1 are fits to Allan deviations from about
//! 1 s up; read as white FM to infinite frequency they give the TCXO sigma_y(10 ms) = 3e-9, a
//! phase random walk of 0.05 L1 cycle per 10 ms and an L1 phase-noise density of
//! 0.5 rad^2/Hz / f^2 (-9 dBc/Hz at 1 Hz, -29 dBc/Hz at 10 Hz): tens of dB above the phase
//! noise of GNSS TCXOs (about -60 and -90 dBc/Hz at 1 and 10 Hz for a 26 MHz part, i.e.
//! -24 and -54 dBc/Hz scaled to L1) and more than a 15 Hz PLL holds through. Data sheets of
//! such TCXOs quote short-term stabilities sigma_y(0.01-1 s) of 1e-10..1e-9. The TCXO corner
//! is therefore at tau_c = 0.5 s (0.32 Hz; [`TCXO_WHITE_FM_TIME_CONSTANT_S`]), which gives
//! sigma_y = 1.9e-10 at 0.1 s and 4.2e-10 at 1 s (power law 4.9e-10, -14 %) and leaves 10 s
//! unchanged (-0.3 %). The OCXO, whose sigma_y(1 s) is dominated by white FM, keeps
//! tau_c = 0.05 s ([`WHITE_FM_TIME_CONSTANT_S`]; -4 % at 1 s), as do explicit coefficients.
//! The corners are this model's choice, set from those data-sheet levels and the 20 %
//! Allan-deviation tolerance of issue 3 at 1 s and 10 s.
//! Flicker frequency noise (h-1), which no finite-state model represents exactly, is added as
//! a sum of first-order Gauss-Markov frequency processes with time constants spaced three per
//! decade from 0.1 s to 10^4 s, each of variance `h-1 ln(10^(1/3))`, whose summed spectrum
//! approximates `h-1/f` in that band (the usual sum-of-relaxations construction).
//! The phase is generated on a grid of [`CLOCK_GRID_STEP_S`] and evaluated in between by cubic
//! Hermite interpolation with central-difference slopes (continuous bias and drift).
//! Analytic Allan variance of the power law: `sigma_y^2(tau) = h0/(2 tau) + 2 ln2 h-1 +
//! (2 pi^2/3) h-2 tau` ([`PowerLaw::allan_variance`]); the realised clock follows
//! [`PowerLaw::band_limited_allan_variance`], which differs from it by the white-FM corner.
//!
//! References: R. G. Brown, P. Y. C. Hwang, *Introduction to Random Signals and Applied Kalman
//! Filtering*, 4th ed., Wiley 2012, sec. 9.3 and Table 9.1 (oscillator h coefficients);
//! A. J. van Dierendonck, J. B. McGraw, R. G. Brown, "Relationship between Allan variances and
//! Kalman filter parameters", Proc. 16th PTTI, 1984; NIST TN 1337 (power-law noise, Allan
//! variance).

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

/// Grid on which the clock phase is generated, s.
pub const CLOCK_GRID_STEP_S: f64 = 0.01;
/// Time constant of the band-limited white frequency noise of the OCXO preset and of explicit
/// coefficients, s (see the module doc).
pub const WHITE_FM_TIME_CONSTANT_S: f64 = 0.05;
/// Time constant of the TCXO preset's band-limited white frequency noise, s.
pub const TCXO_WHITE_FM_TIME_CONSTANT_S: f64 = 0.5;

/// Allan variance of white frequency noise of one-sided density `h0` band-limited by a
/// first-order Gauss-Markov process of time constant `tau_c_s`, at averaging time `tau_s`.
pub fn white_fm_allan_variance(h0: f64, tau_c_s: f64, tau_s: f64) -> f64 {
    let r = tau_s / tau_c_s;
    h0 * tau_c_s / (4.0 * tau_s * tau_s) * (2.0 * r - 3.0 + 4.0 * (-r).exp() - (-2.0 * r).exp())
}
/// Longest duration a clock may cover, s (memory bound: 8 bytes per grid point).
pub const MAX_CLOCK_DURATION_S: f64 = 86_400.0;

/// Oscillator presets.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum OscillatorPreset {
    /// Temperature-compensated crystal (Brown & Hwang Table 9.1, "compensated crystal"):
    /// h0 = 2e-19, h-1 = 7e-21, h-2 = 2e-20.
    Tcxo,
    /// Oven-controlled crystal (Brown & Hwang Table 9.1, "ovenized crystal"):
    /// h0 = 8e-20, h-1 = 2e-21, h-2 = 4e-23.
    Ocxo,
    /// A noiseless clock (bias and drift evolve deterministically).
    None,
}

/// Power-law coefficients of the one-sided fractional-frequency spectrum.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PowerLaw {
    /// White frequency noise, 1/Hz (s).
    pub h0: f64,
    /// Flicker frequency noise, dimensionless.
    pub h_minus1: f64,
    /// Random-walk frequency noise, Hz (1/s).
    pub h_minus2: f64,
    /// Time constant of the white-FM band limit, s (see the module doc).
    pub white_fm_tau_s: f64,
}

impl PowerLaw {
    /// Analytic Allan variance at averaging time `tau_s`.
    pub fn allan_variance(&self, tau_s: f64) -> f64 {
        self.h0 / (2.0 * tau_s)
            + 2.0 * std::f64::consts::LN_2 * self.h_minus1
            + 2.0 * std::f64::consts::PI.powi(2) / 3.0 * self.h_minus2 * tau_s
    }

    /// Analytic Allan deviation at averaging time `tau_s`.
    pub fn allan_deviation(&self, tau_s: f64) -> f64 {
        self.allan_variance(tau_s).sqrt()
    }

    /// Allan variance of the realised clock: the power law with its white FM band-limited
    /// by `white_fm_tau_s` (flicker and random walk as in the power law).
    pub fn band_limited_allan_variance(&self, tau_s: f64) -> f64 {
        white_fm_allan_variance(self.h0, self.white_fm_tau_s, tau_s)
            + 2.0 * std::f64::consts::LN_2 * self.h_minus1
            + 2.0 * std::f64::consts::PI.powi(2) / 3.0 * self.h_minus2 * tau_s
    }
}

impl OscillatorPreset {
    /// The preset's coefficients.
    pub fn power_law(self) -> PowerLaw {
        match self {
            OscillatorPreset::Tcxo => PowerLaw {
                h0: 2e-19,
                h_minus1: 7e-21,
                h_minus2: 2e-20,
                white_fm_tau_s: TCXO_WHITE_FM_TIME_CONSTANT_S,
            },
            OscillatorPreset::Ocxo => PowerLaw {
                h0: 8e-20,
                h_minus1: 2e-21,
                h_minus2: 4e-23,
                white_fm_tau_s: WHITE_FM_TIME_CONSTANT_S,
            },
            OscillatorPreset::None => PowerLaw {
                h0: 0.0,
                h_minus1: 0.0,
                h_minus2: 0.0,
                white_fm_tau_s: WHITE_FM_TIME_CONSTANT_S,
            },
        }
    }
}

/// Receiver clock configuration (the `[clock]` table of a scenario).
///
/// ```toml
/// [clock]
/// bias_s = 1e-4          # initial bias (receiver minus true time)
/// drift_s_s = 2e-7       # initial drift (fractional frequency offset)
/// preset = "tcxo"        # or "ocxo", "none"; or give h0 / h_minus1 / h_minus2 instead
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClockConfig {
    #[serde(default)]
    pub bias_s: f64,
    #[serde(default)]
    pub drift_s_s: f64,
    #[serde(default)]
    pub preset: Option<OscillatorPreset>,
    #[serde(default)]
    pub h0: Option<f64>,
    #[serde(default)]
    pub h_minus1: Option<f64>,
    #[serde(default)]
    pub h_minus2: Option<f64>,
}

impl ClockConfig {
    /// A clock with an initial bias (s) and a constant drift (s/s) and no oscillator noise
    /// (tests that compare a signal with its truth sample by sample).
    pub fn noiseless(bias_s: f64, drift_s_s: f64) -> ClockConfig {
        ClockConfig {
            bias_s,
            drift_s_s,
            preset: None,
            h0: Some(0.0),
            h_minus1: None,
            h_minus2: None,
        }
    }
}

impl Default for ClockConfig {
    fn default() -> Self {
        ClockConfig {
            bias_s: 0.0,
            drift_s_s: 0.0,
            preset: Some(OscillatorPreset::Tcxo),
            h0: None,
            h_minus1: None,
            h_minus2: None,
        }
    }
}

/// Why a clock could not be built.
#[derive(Debug, thiserror::Error)]
pub enum ClockError {
    /// A field is out of range or conflicts with another.
    #[error("clock field `{field}`: {reason}")]
    InvalidField { field: &'static str, reason: String },
}

impl ClockConfig {
    /// The noise coefficients this configuration selects (a preset, or the explicit h values
    /// with missing ones 0; neither means a TCXO).
    pub fn power_law(&self) -> Result<PowerLaw, ClockError> {
        let explicit = self.h0.is_some() || self.h_minus1.is_some() || self.h_minus2.is_some();
        let law = match (self.preset, explicit) {
            (Some(_), true) => {
                return Err(ClockError::InvalidField {
                    field: "preset",
                    reason: "give either a preset or explicit h0/h_minus1/h_minus2, not both"
                        .into(),
                })
            }
            (Some(p), false) => p.power_law(),
            (None, true) => PowerLaw {
                h0: self.h0.unwrap_or(0.0),
                h_minus1: self.h_minus1.unwrap_or(0.0),
                h_minus2: self.h_minus2.unwrap_or(0.0),
                white_fm_tau_s: WHITE_FM_TIME_CONSTANT_S,
            },
            (None, false) => OscillatorPreset::Tcxo.power_law(),
        };
        for (field, x) in [
            ("h0", law.h0),
            ("h_minus1", law.h_minus1),
            ("h_minus2", law.h_minus2),
        ] {
            if !(x.is_finite() && (0.0..1e-10).contains(&x)) {
                return Err(ClockError::InvalidField {
                    field,
                    reason: format!("expected a finite value in [0, 1e-10), got {x}"),
                });
            }
        }
        Ok(law)
    }

    /// Check the fields without building a clock.
    pub fn validate(&self) -> Result<(), ClockError> {
        if !(self.bias_s.is_finite() && self.bias_s.abs() < 1.0) {
            return Err(ClockError::InvalidField {
                field: "bias_s",
                reason: format!("expected |bias| < 1 s, got {}", self.bias_s),
            });
        }
        if !(self.drift_s_s.is_finite() && self.drift_s_s.abs() < 1e-3) {
            return Err(ClockError::InvalidField {
                field: "drift_s_s",
                reason: format!("expected |drift| < 1e-3 s/s, got {}", self.drift_s_s),
            });
        }
        self.power_law().map(|_| ())
    }
}

/// Flicker-noise Gauss-Markov time constants: three per decade from 0.1 s to 1e4 s.
fn flicker_time_constants() -> Vec<f64> {
    (0..=15).map(|i| 0.1 * 10f64.powf(i as f64 / 3.0)).collect()
}

/// A realised receiver clock covering `[0, duration]` (linear extrapolation outside).
#[derive(Debug, Clone)]
pub struct ReceiverClock {
    step_s: f64,
    /// Phase (bias) at grid points, s.
    bias: Vec<f64>,
    law: PowerLaw,
}

impl ReceiverClock {
    /// Generate a clock for `duration_s` seconds from `seed`.
    pub fn new(
        config: &ClockConfig,
        duration_s: f64,
        seed: u64,
    ) -> Result<ReceiverClock, ClockError> {
        config.validate()?;
        if !(duration_s.is_finite() && (0.0..=MAX_CLOCK_DURATION_S).contains(&duration_s)) {
            return Err(ClockError::InvalidField {
                field: "duration_s",
                reason: format!("expected 0..={MAX_CLOCK_DURATION_S} s, got {duration_s}"),
            });
        }
        let law = config.power_law()?;
        let t = CLOCK_GRID_STEP_S;
        // One grid point beyond each end so central differences exist everywhere.
        let n = (duration_s / t).ceil() as usize + 3;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut gauss = move || -> f64 { StandardNormal.sample(&mut rng) };

        // Exact discretisation of the random-walk frequency (Brown & Hwang sec. 9.3).
        let s_g = 2.0 * std::f64::consts::PI.powi(2) * law.h_minus2;
        let q11 = s_g * t.powi(3) / 3.0;
        let q12 = s_g * t * t / 2.0;
        let q22 = s_g * t;
        // Cholesky of [[q11, q12], [q12, q22]].
        let l11 = q11.sqrt();
        let l21 = if l11 > 0.0 { q12 / l11 } else { 0.0 };
        let l22 = (q22 - l21 * l21).max(0.0).sqrt();

        let taus = flicker_time_constants();
        let var_gm = law.h_minus1 * (10f64.ln() / 3.0);
        let phis: Vec<f64> = taus.iter().map(|tau| (-t / tau).exp()).collect();
        let sig_w: Vec<f64> = phis
            .iter()
            .map(|phi| (var_gm * (1.0 - phi * phi)).sqrt())
            .collect();
        let mut gm: Vec<f64> = (0..taus.len()).map(|_| var_gm.sqrt() * gauss()).collect();
        // Band-limited white FM: one Gauss-Markov frequency.
        let var_w = law.h0 / (4.0 * law.white_fm_tau_s);
        let phi_w = (-t / law.white_fm_tau_s).exp();
        let sig_w_white = (var_w * (1.0 - phi_w * phi_w)).sqrt();
        let mut white = var_w.sqrt() * gauss();

        let mut bias = Vec::with_capacity(n);
        // Grid index 0 is t = -step; index 1 is t = 0.
        let mut x = config.bias_s - config.drift_s_s * t;
        let mut y = config.drift_s_s;
        let mut flick: f64 = gm.iter().sum::<f64>() + white;
        bias.push(x);
        for _ in 1..n {
            let (w1, w2) = (gauss(), gauss());
            let dx = l11 * w1;
            let dy = l21 * w1 + l22 * w2;
            // Flicker: Gauss-Markov frequencies, phase by the trapezoid over the step.
            let mut flick_next = 0.0;
            for ((g, phi), s) in gm.iter_mut().zip(&phis).zip(&sig_w) {
                *g = phi * *g + s * gauss();
                flick_next += *g;
            }
            white = phi_w * white + sig_w_white * gauss();
            flick_next += white;
            x += y * t + dx + 0.5 * (flick + flick_next) * t;
            y += dy;
            flick = flick_next;
            bias.push(x);
        }
        // Re-reference so that bias(0) and the mean drift over the first step match the config.
        let offset = bias[1] - config.bias_s;
        for b in &mut bias {
            *b -= offset;
        }
        Ok(ReceiverClock {
            step_s: t,
            bias,
            law,
        })
    }

    /// The noise coefficients in use.
    pub fn power_law(&self) -> PowerLaw {
        self.law
    }

    /// Grid step of the generated phase, s.
    pub fn step_s(&self) -> f64 {
        self.step_s
    }

    /// Cell index and fraction for time `t_s` (grid index 1 is t = 0), clamped to the table.
    fn locate(&self, t_s: f64) -> (usize, f64, f64) {
        let u = t_s / self.step_s + 1.0;
        let last = self.bias.len() - 3;
        let k = (u.floor().max(1.0) as usize).min(last);
        (k, u - k as f64, t_s - (k as f64 - 1.0) * self.step_s)
    }

    fn slope(&self, k: usize) -> f64 {
        (self.bias[k + 1] - self.bias[k - 1]) / (2.0 * self.step_s)
    }

    /// Receiver clock bias at `t_s` (receiver reading minus true time), s.
    pub fn bias_s(&self, t_s: f64) -> f64 {
        let (k, s, dt) = self.locate(t_s);
        let h = self.step_s;
        let (p0, p1) = (self.bias[k], self.bias[k + 1]);
        let (m0, m1) = (self.slope(k) * h, self.slope(k + 1) * h);
        if !(0.0..=1.0).contains(&s) {
            // Outside the generated span: continue linearly with the end slope.
            let (pe, me) = if s < 0.0 { (p0, m0) } else { (p1, m1) };
            let base = if s < 0.0 { 0.0 } else { h };
            return pe + me / h * (dt - base);
        }
        let s2 = s * s;
        let s3 = s2 * s;
        (2.0 * s3 - 3.0 * s2 + 1.0) * p0
            + (s3 - 2.0 * s2 + s) * m0
            + (-2.0 * s3 + 3.0 * s2) * p1
            + (s3 - s2) * m1
    }

    /// Receiver clock drift (d bias / dt, fractional frequency offset) at `t_s`, s/s.
    pub fn drift_s_s(&self, t_s: f64) -> f64 {
        let (k, s, _) = self.locate(t_s);
        let h = self.step_s;
        let (p0, p1) = (self.bias[k], self.bias[k + 1]);
        let (m0, m1) = (self.slope(k) * h, self.slope(k + 1) * h);
        if !(0.0..=1.0).contains(&s) {
            return if s < 0.0 { m0 / h } else { m1 / h };
        }
        let s2 = s * s;
        ((6.0 * s2 - 6.0 * s) * p0
            + (3.0 * s2 - 4.0 * s + 1.0) * m0
            + (-6.0 * s2 + 6.0 * s) * p1
            + (3.0 * s2 - 2.0 * s) * m1)
            / h
    }
}

/// Overlapping Allan deviation of phase samples `x` (s) spaced `tau0_s`, at `tau = m tau0`
/// (NIST TN 1337; Riley, *Handbook of Frequency Stability Analysis*, eq. 11).
pub fn overlapping_allan_deviation(x: &[f64], tau0_s: f64, m: usize) -> Option<f64> {
    if m == 0 || x.len() < 2 * m + 1 {
        return None;
    }
    let tau = m as f64 * tau0_s;
    let n = x.len() - 2 * m;
    let sum: f64 = (0..n)
        .map(|i| {
            let d = x[i + 2 * m] - 2.0 * x[i + m] + x[i];
            d * d
        })
        .sum();
    Some((sum / (2.0 * tau * tau * n as f64)).sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn noiseless_clock_is_linear() {
        let cfg = ClockConfig {
            bias_s: 1e-3,
            drift_s_s: 2e-7,
            preset: Some(OscillatorPreset::None),
            ..ClockConfig::default()
        };
        let c = ReceiverClock::new(&cfg, 10.0, 1).unwrap();
        for &t in &[0.0, 0.005, 1.234, 9.999, 10.5, -0.5] {
            assert!((c.bias_s(t) - (1e-3 + 2e-7 * t)).abs() < 1e-15, "t={t}");
            assert!((c.drift_s_s(t) - 2e-7).abs() < 1e-15, "t={t}");
        }
    }

    #[test]
    fn drift_is_derivative_of_bias_and_same_seed_same_clock() {
        let cfg = ClockConfig::default();
        let a = ReceiverClock::new(&cfg, 5.0, 7).unwrap();
        let b = ReceiverClock::new(&cfg, 5.0, 7).unwrap();
        let h = 1e-5;
        for i in 0..200 {
            let t = 0.0123 + i as f64 * 0.0241;
            assert_eq!(a.bias_s(t), b.bias_s(t));
            let d = (a.bias_s(t + h) - a.bias_s(t - h)) / (2.0 * h);
            assert!(
                (d - a.drift_s_s(t)).abs() < 1e-11,
                "t={t} {d} {}",
                a.drift_s_s(t)
            );
        }
        assert!((a.bias_s(0.0)).abs() < 1e-18);
    }

    /// The TCXO's short-term stability is that of real TCXOs (1e-10..1e-9 below 1 s), and
    /// the realised clock follows the band-limited model's Allan deviation there.
    #[test]
    fn tcxo_short_term_stability() {
        const MAX_REL_ERR: f64 = 0.2;
        let cfg = ClockConfig::default();
        let law = cfg.power_law().unwrap();
        let tau0 = 0.01;
        let mut var = [0.0; 3];
        let seeds = [3u64, 4, 5, 6];
        for seed in seeds {
            let c = ReceiverClock::new(&cfg, 200.0, seed).unwrap();
            let x: Vec<f64> = (0..20_000).map(|i| c.bias_s(i as f64 * tau0)).collect();
            for (v, m) in var.iter_mut().zip([10, 30, 100]) {
                *v += overlapping_allan_deviation(&x, tau0, m).unwrap().powi(2);
            }
        }
        for (v, tau) in var.iter().zip([0.1, 0.3, 1.0]) {
            let got = (v / seeds.len() as f64).sqrt();
            let want = law.band_limited_allan_variance(tau).sqrt();
            assert!((1e-10..1e-9).contains(&got), "tau {tau}: {got:e}");
            assert!(
                (got / want - 1.0).abs() < MAX_REL_ERR,
                "tau {tau}: {got:e} vs {want:e}"
            );
        }
    }

    #[test]
    fn preset_and_explicit_conflict_is_rejected() {
        let cfg = ClockConfig {
            h0: Some(1e-19),
            ..ClockConfig::default()
        };
        let e = cfg.validate().unwrap_err().to_string();
        assert!(e.contains("preset"), "{e}");
        let bad: Result<ClockConfig, _> = toml::from_str("bias_s = 0.0\nfoo = 1\n");
        assert!(bad.unwrap_err().to_string().contains("foo"));
    }
}
