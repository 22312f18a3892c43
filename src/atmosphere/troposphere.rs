//! Saastamoinen troposphere with a standard atmosphere, and the mapping functions.
//!
//! Inputs: the receiver's geodetic latitude (rad) and ellipsoidal height (m), the satellite's
//! elevation (rad). Outputs: zenith hydrostatic and wet delays and the slant delay, m.
//! Units: metres, radians; pressure hPa and temperature K/deg C inside.
//! References: J. Saastamoinen, "Atmospheric correction for the troposphere and stratosphere
//! in radio ranging of satellites", AGU Geophys. Monogr. 15, 1972, in the zenith form of J. L.
//! Davis et al., Radio Science 20(6), 1985, eq. (A11); standard atmosphere of Berg (1948) as
//! used by RTKLIB 2.4 `tropmodel()`; mapping by the formula's own sec z obliquity factor (as
//! RTKLIB applies it, without the B tan^2 z term) or by H. D. Black and A. Eisner, "Correcting
//! satellite Doppler data for tropospheric effects", J. Geophys. Res. 89(D2), 1984 (RTCA
//! DO-229 A.4.2.4; the default).

use crate::frames::Lla;
use serde::{Deserialize, Serialize};

/// Troposphere model choice (`--tropo off|saastamoinen`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TropoModel {
    /// No troposphere correction (e.g. to match a simulator that models none).
    Off,
    /// Saastamoinen zenith delays with a standard atmosphere, mapped by [`TropoMapping`].
    Saastamoinen,
}

/// How zenith delays are mapped to the satellite's elevation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TropoMapping {
    /// [`black_eisner_mapping`] (default): bounded at the horizon, within 2 % of sec z above
    /// 15 deg.
    BlackEisner,
    /// [`cosecant_mapping`], sec z: Saastamoinen's obliquity factor as RTKLIB applies it.
    Cosecant,
}

/// Relative humidity of the standard atmosphere (RTKLIB `tropmodel()` default).
const STD_RELATIVE_HUMIDITY: f64 = 0.7;
/// Sea-level pressure of the standard atmosphere, hPa.
const STD_PRESSURE_HPA: f64 = 1013.25;
/// Sea-level temperature of the standard atmosphere, deg C.
const STD_TEMPERATURE_C: f64 = 15.0;
/// Lowest elevation at which the cosecant mapping is evaluated (it diverges at the horizon), rad.
const MIN_MAPPING_ELEVATION_RAD: f64 = 0.035;

/// Zenith hydrostatic and wet delays (m) at ellipsoidal height `height_m` and latitude
/// `lat_rad` from the Saastamoinen model with a standard atmosphere. Outside -100 m .. 10 km
/// the standard atmosphere does not apply and both delays are 0.
pub fn saastamoinen_zenith_m(lat_rad: f64, height_m: f64) -> (f64, f64) {
    if !(-100.0..=1.0e4).contains(&height_m) {
        return (0.0, 0.0);
    }
    let h = height_m.max(0.0);
    let pressure_hpa = STD_PRESSURE_HPA * (1.0 - 2.2557e-5 * h).powf(5.2568);
    let temp_k = STD_TEMPERATURE_C - 6.5e-3 * h + 273.16;
    let e_hpa =
        6.108 * STD_RELATIVE_HUMIDITY * ((17.15 * temp_k - 4684.0) / (temp_k - 38.45)).exp();
    let zhd =
        0.002_276_8 * pressure_hpa / (1.0 - 0.002_66 * (2.0 * lat_rad).cos() - 0.000_28 * h * 1e-3);
    let zwd = 0.002_277 * (1255.0 / temp_k + 0.05) * e_hpa;
    (zhd, zwd)
}

/// Obliquity factor of the Saastamoinen formula, sec z = 1 / sin(el) (Saastamoinen 1972; the
/// form RTKLIB `tropmodel()` uses), with the elevation floored at 2 deg.
pub fn cosecant_mapping(elevation_rad: f64) -> f64 {
    1.0 / elevation_rad.max(MIN_MAPPING_ELEVATION_RAD).sin()
}

/// Black-Eisner mapping function m(el) = 1.001 / sqrt(0.002001 + sin^2 el) (RTCA DO-229
/// A.4.2.4; the project's simulator uses it).
pub fn black_eisner_mapping(elevation_rad: f64) -> f64 {
    let s = elevation_rad.max(0.0).sin();
    1.001 / (0.002_001 + s * s).sqrt()
}

/// Slant tropospheric delay, m (0 for [`TropoModel::Off`]).
pub fn tropo_delay_m(
    model: TropoModel,
    mapping: TropoMapping,
    receiver: &Lla,
    elevation_rad: f64,
) -> f64 {
    match model {
        TropoModel::Off => 0.0,
        TropoModel::Saastamoinen => {
            let (zhd, zwd) = saastamoinen_zenith_m(receiver.lat_rad, receiver.height_m);
            let m = match mapping {
                TropoMapping::BlackEisner => black_eisner_mapping(elevation_rad),
                TropoMapping::Cosecant => cosecant_mapping(elevation_rad),
            };
            (zhd + zwd) * m
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn saastamoinen_sea_level_values() {
        // Standard atmosphere at sea level, 45 deg latitude: ZHD = 0.0022768 * 1013.25 /
        // (1 - 0.00266 cos 90 deg) = 2.3070 m; ZWD with e = 0.7 * 17.0 hPa ~ 0.16 m.
        let (zhd, zwd) = saastamoinen_zenith_m(45f64.to_radians(), 0.0);
        assert!((zhd - 0.002_276_8 * 1013.25).abs() < 1e-9, "{zhd}");
        assert!((0.1..0.2).contains(&zwd), "{zwd}");
        // Higher sites see less troposphere.
        let (zhd2, _) = saastamoinen_zenith_m(45f64.to_radians(), 2000.0);
        assert!(zhd2 < 0.8 * zhd);
        assert_eq!(saastamoinen_zenith_m(0.0, 20_000.0), (0.0, 0.0));
        // About 2.4 m at zenith for a sea-level site (Misra & Enge, 2nd ed., sec. 5.3.3).
        let lla = Lla::from_deg(40.0, 10.0, 0.0);
        let zenith = tropo_delay_m(
            TropoModel::Saastamoinen,
            TropoMapping::BlackEisner,
            &lla,
            std::f64::consts::FRAC_PI_2,
        );
        assert!((2.3..2.6).contains(&zenith), "{zenith}");
    }

    #[test]
    fn mapping_function_limits() {
        assert!((cosecant_mapping(90f64.to_radians()) - 1.0).abs() < 1e-12);
        assert!((cosecant_mapping(30f64.to_radians()) - 2.0).abs() < 1e-12);
        assert!(cosecant_mapping(0.0) < 30.0);
        let be90 = black_eisner_mapping(90f64.to_radians());
        assert!((be90 - 1.001 / 1.002_001f64.sqrt()).abs() < 1e-12);
        assert!(black_eisner_mapping(0.0) < 23.0);
        let el = 15f64.to_radians();
        assert!((black_eisner_mapping(el) / cosecant_mapping(el) - 1.0).abs() < 0.02);
        let lla = Lla::from_deg(35.0, 139.0, 50.0);
        let be = TropoMapping::BlackEisner;
        assert_eq!(tropo_delay_m(TropoModel::Off, be, &lla, el), 0.0);
        let d = tropo_delay_m(TropoModel::Saastamoinen, be, &lla, el);
        assert!((8.5..10.5).contains(&d), "{d}");
    }
}
