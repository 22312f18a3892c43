//! The receiver oscillator's noise model, shared by the navigation filters (the vector-tracking
//! filter and the GNSS/INS EKF): power-law coefficients of the one-sided fractional-frequency
//! spectrum `S_y(f) = h0 + h_-2 / f^2`.
//!
//! Inputs: the coefficients (presets [`Oscillator::TCXO`], [`Oscillator::OCXO`]).
//! Outputs: the clock states' process noise (bias m, drift m/s) over an interval, and the
//! variance that white frequency noise adds to a frequency measured over a short averaging
//! time (a Doppler, common to every satellite of an epoch).
//! Units: h0 in s, h_-2 in 1/s; outputs in m^2, m^2/s, (m/s)^2 (times c^2).
//!
//! Flicker noise (h_-1) has no two-state representation and is left out, as in Brown & Hwang.
//! References: R. G. Brown, P. Y. C. Hwang, *Introduction to Random Signals and Applied Kalman
//! Filtering*, 4th ed., Wiley 2012, sec. 9.3 (eq. 9.3.9, `S_f = h0 / 2`, `S_g = 2 pi^2 h_-2`)
//! and Table 9.1 (the presets); J. A. Barnes et al., "Characterization of frequency
//! stability", IEEE Trans. Instrum. Meas. 20 (1971) (white FM averaged over `T` has variance
//! `h0 / (2 T)`).

use crate::units::SPEED_OF_LIGHT_M_S;
use nalgebra::Matrix2;
use serde::{Deserialize, Serialize};

/// Power-law coefficients of a receiver oscillator. Default: [`Oscillator::TCXO`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Oscillator {
    /// White frequency noise, s (1/Hz).
    pub h0: f64,
    /// Random-walk frequency noise, 1/s (Hz).
    pub h_minus2: f64,
}

impl Default for Oscillator {
    fn default() -> Self {
        Oscillator::TCXO
    }
}

impl Oscillator {
    /// Temperature-compensated crystal, Brown & Hwang Table 9.1 (h0 2e-19, h-2 2e-20; the
    /// simulator's `tcxo` preset).
    pub const TCXO: Oscillator = Oscillator {
        h0: 2e-19,
        h_minus2: 2e-20,
    };
    /// Oven-controlled crystal, Brown & Hwang Table 9.1 (h0 8e-20, h-2 4e-23; the simulator's
    /// `ocxo` preset).
    pub const OCXO: Oscillator = Oscillator {
        h0: 8e-20,
        h_minus2: 4e-23,
    };

    /// `(S_f, S_g)`: the clock bias and drift noise PSDs, m^2/s and m^2/s^3.
    pub fn psd(&self) -> (f64, f64) {
        let c2 = SPEED_OF_LIGHT_M_S * SPEED_OF_LIGHT_M_S;
        (
            c2 * self.h0 / 2.0,
            c2 * 2.0 * std::f64::consts::PI.powi(2) * self.h_minus2,
        )
    }

    /// Discrete process noise of [clock bias m, clock drift m/s] over `dt_s` (Brown & Hwang
    /// eq. 9.3.9): `[[S_f T + S_g T^3/3, S_g T^2/2], [S_g T^2/2, S_g T]]`.
    pub fn process_noise(&self, dt_s: f64) -> Matrix2<f64> {
        let (sf, sg) = self.psd();
        let q11 = sf * dt_s + sg * dt_s.powi(3) / 3.0;
        let q12 = sg * dt_s * dt_s / 2.0;
        let q22 = sg * dt_s;
        Matrix2::new(q11, q12, q12, q22)
    }

    /// Variance of the clock frequency averaged over `averaging_s` that the white frequency
    /// noise adds, (m/s)^2: `c^2 h0 / (2 T)`. A drift state driven by the random walk alone
    /// does not carry it; every Doppler of an epoch shares it.
    pub fn white_frequency_variance_m2_s2(&self, averaging_s: f64) -> f64 {
        if averaging_s <= 0.0 {
            return 0.0;
        }
        SPEED_OF_LIGHT_M_S * SPEED_OF_LIGHT_M_S * self.h0 / (2.0 * averaging_s)
    }

    /// Check both coefficients: finite and >= 0; the error names the field.
    pub fn validate(&self) -> Result<(), (&'static str, f64)> {
        for (field, x) in [
            ("oscillator.h0", self.h0),
            ("oscillator.h_minus2", self.h_minus2),
        ] {
            if !(x.is_finite() && x >= 0.0) {
                return Err((field, x));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The process noise over 1 s matches Brown & Hwang's closed form for the TCXO; white FM
    /// of the OCXO averaged over 1/60 s gives sqrt(c^2 8e-20 * 30) = 0.46 m/s.
    #[test]
    fn tcxo_process_noise_and_ocxo_frequency_jitter() {
        let q = Oscillator::TCXO.process_noise(1.0);
        let c2 = SPEED_OF_LIGHT_M_S.powi(2);
        let sg = 2.0 * std::f64::consts::PI.powi(2) * 2e-20;
        assert!((q[(0, 0)] / (c2 * (1e-19 + sg / 3.0)) - 1.0).abs() < 1e-12);
        assert!((q[(1, 1)] / (c2 * sg) - 1.0).abs() < 1e-12);
        assert_eq!(q[(0, 1)], q[(1, 0)]);
        let v = Oscillator::OCXO.white_frequency_variance_m2_s2(1.0 / 60.0);
        assert!((v.sqrt() - 0.464).abs() < 0.001, "{}", v.sqrt());
        assert_eq!(Oscillator::OCXO.white_frequency_variance_m2_s2(0.0), 0.0);
        assert!(Oscillator {
            h0: -1.0,
            ..Oscillator::TCXO
        }
        .validate()
        .is_err());
    }
}
