//! Receiver autonomous integrity monitoring: the chi-square threshold of the weighted
//! residual test, and the integrity status that goes with every solution.
//!
//! Inputs: the number of degrees of freedom (satellites minus 4) and a false-alarm
//! probability. Outputs: the threshold for the sum of squared normalised residuals.
//! Units: dimensionless.
//! References: B. W. Parkinson and P. Axelrad, "Autonomous GPS integrity monitoring using the
//! pseudorange residual", Navigation 35(2), 1988 (the residual test); R. G. Brown, "A baseline
//! GPS RAIM scheme and a note on the equivalence of three RAIM methods", Navigation 39(3), 1992;
//! the chi-square quantile is [`crate::special::chi2_inverse_survival`].

use crate::signal::Prn;
use serde::{Serialize, Serializer};

/// Integrity of one solution.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RaimStatus {
    /// Fewer than 5 satellites: no redundancy, no test.
    Unavailable,
    /// The residual test passed with all satellites.
    Passed,
    /// The test failed with all satellites; excluding `prn` made it pass.
    Excluded { prn: Prn },
    /// The test failed and no single exclusion made it pass (or too few satellites to try):
    /// the solution must not be trusted.
    Failed,
}

impl RaimStatus {
    /// Short text used in CSV/JSON: `unavailable`, `ok`, `excluded`, `failed`.
    pub fn as_str(&self) -> &'static str {
        match self {
            RaimStatus::Unavailable => "unavailable",
            RaimStatus::Passed => "ok",
            RaimStatus::Excluded { .. } => "excluded",
            RaimStatus::Failed => "failed",
        }
    }
}

impl Serialize for RaimStatus {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.as_str())
    }
}

pub use crate::special::normal_quantile;

/// Threshold T with P(chi2(dof) > T) = `p_false_alarm` (exact quantile; `dof` at least 1).
pub fn chi2_threshold(dof: usize, p_false_alarm: f64) -> f64 {
    crate::special::chi2_inverse_survival(p_false_alarm, dof.max(1) as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_match_tables() {
        // chi-square tables (e.g. Abramowitz & Stegun Table 26.8): 99.9 % points.
        for (dof, exact) in [
            (1usize, 10.828),
            (2, 13.816),
            (4, 18.467),
            (8, 26.124),
            (20, 45.315),
        ] {
            let t = chi2_threshold(dof, 1e-3);
            assert!((t - exact).abs() < 2e-3, "dof {dof}: {t} vs {exact}");
        }
    }
}
