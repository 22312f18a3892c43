//! The a-priori error model that weights each corrected pseudorange in the least squares and
//! scales the RAIM test. The corrections themselves (Klobuchar ionosphere, Saastamoinen
//! troposphere, mapping functions) are the `atmosphere` room's and the Earth rotation during
//! travel is `pvt::model`'s; their old paths here are re-exports.
//!
//! Inputs: elevation (rad), C/N0 (dB-Hz), the applied ionospheric delay (m) and which
//! corrections are on. Outputs: variances in m^2.
//! Units: metres, radians.
//! References: error model after RTKLIB 2.4 `pntpos.c` (T. Takasu), signal-in-space error from
//! the URA of index 0 (IS-GPS-200 20.3.3.3.1.3).

pub use crate::atmosphere::{
    black_eisner_mapping, cosecant_mapping, iono_delay_m, saastamoinen_zenith_m, tropo_delay_m,
    TropoMapping, TropoModel,
};
pub use crate::pvt::model::sagnac_rotate;

use serde::{Deserialize, Serialize};

/// Default error model: standard deviation of the code measurement at zenith and its
/// elevation term, m (RTKLIB `pntpos.c` uses err = [100, 0.003, 0.003]: 0.3 m each for code).
pub const CODE_SIGMA_ZENITH_M: f64 = 0.3;
pub const CODE_SIGMA_ELEVATION_M: f64 = 0.3;
/// Relative error of the broadcast ionosphere model (RTKLIB ERR_BRDCI = 0.5).
pub const IONO_BROADCAST_REL_ERR: f64 = 0.5;
/// Ionosphere error without a model, m (RTKLIB ERR_ION = 5 m).
pub const IONO_UNMODELLED_ERR_M: f64 = 5.0;
/// Saastamoinen troposphere error at zenith, m (RTKLIB ERR_SAAS = 0.3 m).
pub const TROPO_MODEL_ERR_M: f64 = 0.3;
/// Troposphere error without a model, m (RTKLIB ERR_TROP = 3 m).
pub const TROPO_UNMODELLED_ERR_M: f64 = 3.0;
/// Broadcast orbit and clock error (signal-in-space range error), m.
pub const SISRE_M: f64 = 2.4;

/// A-priori error model of a corrected pseudorange (the weights of the least squares and the
/// scale of the RAIM test). Defaults: the constants above. When the data carries no
/// ionosphere or troposphere at all (a simulator without atmosphere) and the corrections are
/// off, set the `*_uncorrected_m` terms to 0 so that the residual test keeps its sensitivity.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ErrorModel {
    pub code_zenith_m: f64,
    pub code_elevation_m: f64,
    pub sisre_m: f64,
    /// Relative error of the Klobuchar delay.
    pub iono_broadcast_rel: f64,
    pub iono_uncorrected_m: f64,
    pub tropo_model_m: f64,
    pub tropo_uncorrected_m: f64,
}

impl Default for ErrorModel {
    fn default() -> Self {
        ErrorModel {
            code_zenith_m: CODE_SIGMA_ZENITH_M,
            code_elevation_m: CODE_SIGMA_ELEVATION_M,
            sisre_m: SISRE_M,
            iono_broadcast_rel: IONO_BROADCAST_REL_ERR,
            iono_uncorrected_m: IONO_UNMODELLED_ERR_M,
            tropo_model_m: TROPO_MODEL_ERR_M,
            tropo_uncorrected_m: TROPO_UNMODELLED_ERR_M,
        }
    }
}

/// How measurements are weighted in the least squares.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Weighting {
    /// All measurements equal (variance of a satellite at zenith).
    Uniform,
    /// Code variance a^2 + b^2 / sin^2(el), plus the atmosphere model errors.
    Elevation,
    /// Code variance from C/N0 (sigma^2 = a^2 + b^2 * 10^((45 - cn0) / 10)), elevation when
    /// C/N0 is missing, plus the atmosphere model errors.
    Cn0,
}

impl ErrorModel {
    /// Check that every term is finite and non-negative and the zenith code term positive.
    pub fn validate(&self) -> Result<(), super::ConfigError> {
        let terms = [
            ("errors.code_zenith_m", self.code_zenith_m),
            ("errors.code_elevation_m", self.code_elevation_m),
            ("errors.sisre_m", self.sisre_m),
            ("errors.iono_broadcast_rel", self.iono_broadcast_rel),
            ("errors.iono_uncorrected_m", self.iono_uncorrected_m),
            ("errors.tropo_model_m", self.tropo_model_m),
            ("errors.tropo_uncorrected_m", self.tropo_uncorrected_m),
        ];
        for (field, value) in terms {
            if !(value.is_finite() && value >= 0.0) {
                return Err(super::ConfigError {
                    field,
                    value,
                    expected: "a finite value >= 0",
                });
            }
        }
        if self.code_zenith_m <= 0.0 {
            return Err(super::ConfigError {
                field: "errors.code_zenith_m",
                value: self.code_zenith_m,
                expected: "a positive value",
            });
        }
        Ok(())
    }

    /// Variance (m^2) of one pseudorange after corrections.
    pub fn variance_m2(
        &self,
        weighting: Weighting,
        elevation_rad: f64,
        cn0_dbhz: Option<f64>,
        iono_delay_m: f64,
        iono_on: bool,
        tropo: TropoModel,
    ) -> f64 {
        let sin_el = elevation_rad.max(0.05).sin();
        let (a, b) = (self.code_zenith_m, self.code_elevation_m);
        let code = match (weighting, cn0_dbhz) {
            (Weighting::Uniform, _) => a * a + b * b,
            (Weighting::Cn0, Some(cn0)) => a * a + b * b * 10f64.powf((45.0 - cn0) / 10.0),
            _ => a * a + (b / sin_el).powi(2),
        };
        let sisre = self.sisre_m * self.sisre_m;
        if weighting == Weighting::Uniform {
            return code + sisre;
        }
        let iono = if iono_on {
            (self.iono_broadcast_rel * iono_delay_m).powi(2)
        } else {
            self.iono_uncorrected_m.powi(2)
        };
        let tropo = match tropo {
            TropoModel::Saastamoinen => (self.tropo_model_m / (sin_el + 0.1)).powi(2),
            TropoModel::Off => (self.tropo_uncorrected_m / (sin_el + 0.1)).powi(2),
        };
        code + iono + tropo + sisre
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn variance_grows_at_low_elevation() {
        let hi = ErrorModel::default().variance_m2(
            Weighting::Elevation,
            1.4,
            None,
            3.0,
            true,
            TropoModel::Saastamoinen,
        );
        let lo = ErrorModel::default().variance_m2(
            Weighting::Elevation,
            0.2,
            None,
            9.0,
            true,
            TropoModel::Saastamoinen,
        );
        assert!(lo > 2.0 * hi);
        let weak = ErrorModel::default().variance_m2(
            Weighting::Cn0,
            1.0,
            Some(30.0),
            3.0,
            true,
            TropoModel::Saastamoinen,
        );
        let strong = ErrorModel::default().variance_m2(
            Weighting::Cn0,
            1.0,
            Some(50.0),
            3.0,
            true,
            TropoModel::Saastamoinen,
        );
        assert!(weak > strong);
    }
}
