//! The atmosphere room: the one implementation of the broadcast (Klobuchar) ionosphere, the
//! Saastamoinen troposphere and the mapping functions, used alike by the solver
//! (`pvt::model`) and by the simulator (`sim::geometry`), so neither imports the other.
//!
//! Inputs: the receiver's geodetic position ([`Lla`], radians and metres), the satellite's
//! azimuth (clockwise from north) and elevation (rad), the GPS time of the measurement, the
//! Klobuchar coefficients ([`IonoParams`]) and the troposphere choice ([`TropoModel`],
//! [`TropoMapping`]), gathered in [`AtmosphereModel`].
//! Outputs: slant L1 group delays in metres, to add to the geometric range (the carrier phase
//! is advanced by the ionospheric delay and retarded by the tropospheric one).
//! Units: metres, radians, seconds.
//! References: IS-GPS-200 20.3.3.5.2.5 (Klobuchar, see [`klobuchar`]); Saastamoinen 1972 and
//! Black & Eisner 1984 (see [`troposphere`]).

pub mod klobuchar;
pub mod troposphere;

pub use troposphere::{
    black_eisner_mapping, cosecant_mapping, saastamoinen_zenith_m, tropo_delay_m, TropoMapping,
    TropoModel,
};

use crate::frames::Lla;
use crate::time::GpsTime;
use crate::units::SPEED_OF_LIGHT_M_S;

/// Klobuchar ionosphere coefficients as broadcast in subframe 4 page 18 (IS-GPS-200
/// 20.3.3.5.1.7), in SI units: alpha in s, s/semicircle, s/semicircle^2, s/semicircle^3; beta
/// in s, s/semicircle, ... (the model keeps semicircles, as the ICD defines it).
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct IonoParams {
    pub alpha: [f64; 4],
    pub beta: [f64; 4],
}

/// Slant L1 ionospheric group delay, m, from the broadcast Klobuchar model, or 0 when no
/// coefficients are given.
pub fn iono_delay_m(
    params: Option<&IonoParams>,
    receiver: &Lla,
    azimuth_rad: f64,
    elevation_rad: f64,
    t: GpsTime,
) -> f64 {
    params.map_or(0.0, |p| {
        klobuchar::delay_s(p, receiver, azimuth_rad, elevation_rad, t) * SPEED_OF_LIGHT_M_S
    })
}

/// Which atmospheric delays are modelled, and how: what the simulator applies and what the
/// solver corrects. [`AtmosphereModel::NONE`] (also the `Default`) models none.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AtmosphereModel {
    /// Klobuchar coefficients, or `None` for no ionosphere.
    pub iono: Option<IonoParams>,
    pub tropo: TropoModel,
    pub tropo_mapping: TropoMapping,
}

impl AtmosphereModel {
    /// No ionosphere, no troposphere.
    pub const NONE: AtmosphereModel = AtmosphereModel {
        iono: None,
        tropo: TropoModel::Off,
        tropo_mapping: TropoMapping::BlackEisner,
    };

    /// Slant (ionosphere, troposphere) delays, m, for a satellite at `azimuth_rad`,
    /// `elevation_rad` seen from `receiver` at GPS time `t`.
    #[inline]
    pub fn slant_delays_m(
        &self,
        receiver: &Lla,
        azimuth_rad: f64,
        elevation_rad: f64,
        t: GpsTime,
    ) -> (f64, f64) {
        (
            iono_delay_m(self.iono.as_ref(), receiver, azimuth_rad, elevation_rad, t),
            tropo_delay_m(self.tropo, self.tropo_mapping, receiver, elevation_rad),
        )
    }
}

impl Default for AtmosphereModel {
    fn default() -> Self {
        AtmosphereModel::NONE
    }
}
