//! CFAR detection statistics for non-coherently summed correlator powers.
//!
//! Inputs: the (effective) number of non-coherent blocks, a false-alarm probability per search
//! and the number of cells searched. Outputs: the threshold on the metric `S / mean_noise` (see
//! the derivation in [`crate::acquisition`]). Units: dimensionless.
//!
//! References: Kaplan & Hegarty, *Understanding GPS* (2nd ed.) 5.3.1 (non-coherent detection,
//! chi-square statistics); the Gamma and chi-square functions are in [`crate::special`].

pub use crate::special::{gamma_inverse_survival, gamma_ln_survival};

/// Threshold on `metric = S / mean_noise` for a false-alarm probability `pfa` over `cells`
/// cells whose noise distribution is Gamma with shape `k_eff` and mean 1 (for Gaussian noise
/// `k_eff = K` and `2K·metric ~ χ²(2K)`): `Q⁻¹(k_eff, pfa / cells) / k_eff`.
pub fn metric_threshold(pfa: f64, cells: usize, k_eff: f64) -> f64 {
    let p_cell = pfa / cells.max(1) as f64;
    gamma_inverse_survival(p_cell, k_eff) / k_eff
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn threshold_grows_with_cells_and_falls_with_k() {
        let t1 = metric_threshold(1e-3, 1000, 10.0);
        let t2 = metric_threshold(1e-3, 100_000, 10.0);
        let t3 = metric_threshold(1e-3, 100_000, 100.0);
        let t4 = metric_threshold(1e-3, 100_000, 8.5);
        assert!(t2 > t1 && t3 < t2 && t3 > 1.0 && t4 > t2);
    }

    /// `2K·t` is the χ²(2K) critical value at `pfa/cells`: ν = 20 at 0.001 is 45.315 (NIST/SEMATECH
    /// e-Handbook table 1.3.6.7.4).
    #[test]
    fn threshold_is_the_chi_square_point() {
        let t = metric_threshold(1e-2, 10, 10.0);
        assert!((20.0 * t - 45.315).abs() < 2e-3, "{}", 20.0 * t);
    }
}
