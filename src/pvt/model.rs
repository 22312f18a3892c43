//! The measurement model of GPS L1 C/A code pseudorange and Doppler: the one implementation
//! that the least squares ([`super::solve_epoch`]), the navigation filters (the vector
//! tracking filter, the GNSS/INS EKF) and later RTK use.
//!
//! Inputs: a satellite's state ([`SatState`] from any [`OrbitSource`]) at its transmit time,
//! found either from a measured pseudorange ([`transmit_state_from_pseudorange`], as the
//! least squares does) or by light-time iteration from a receiver position when no
//! pseudorange is given ([`transmit_state_by_light_time`], as a filter predicting ranges
//! does); the receiver's position ([`ReceiverPoint`]), velocity and clock; the atmosphere
//! ([`AtmosphereModel`], the `atmosphere` room's functions).
//! Outputs: [`SatGeometry`] (light time, the satellite in the ECEF frame of reception
//! (Sagnac), range, line of sight, azimuth and elevation), [`PseudorangePrediction`] and
//! [`RangeRatePrediction`], each with its design row (partial derivatives).
//! Units: metres, seconds, m/s, Hz, radians. Receiver clock bias as c * dt_rx (m), drift as
//! c * d(dt_rx)/dt (m/s); the line of sight is the ECEF unit vector receiver -> satellite.
//! Cost: every function works on the stack (no allocation); one call per satellite and epoch.
//!
//! Equations (tau the light time, R3 the rotation about z, e the line of sight):
//! - `P = |R3(omega_e tau) r_sv(t_tx) - r_rx| + b - c dt_sv + I + T`;
//! - `dP/dt = e . (R3 v_sv - v_rx) + d - c ddt_sv/dt + omega_e / c (v_sv,y x_rx + r_sv,y v_rx,x
//!   - v_sv,x y_rx - r_sv,x v_rx,y)` (the last term the rate of the Sagnac correction; the
//!   satellite quantities rotated by R3), `D = -(dP/dt) / lambda_L1`;
//! - design rows: `dP/d(x, y, z, b) = (-e, 1)`, `d(dP/dt)/d(v_x, v_y, v_z, d) = (-e, 1)`.
//!
//! Far from the Earth's surface (|r_rx| outside 6000..7000 km, e.g. a first iteration that
//! has not converged) no elevation is defined: the satellite is taken at zenith and the
//! atmosphere is not applied.
//!
//! References: IS-GPS-200 20.3.3.3.3.1 (user time correction: t_tx from the pseudorange),
//! 20.3.3.4.3.4 (Earth rotation during propagation); P. Misra and P. Enge, "Global Positioning
//! System", 2nd ed., sections 6.1 (pseudorange linearisation) and 6.3 (Doppler); the Sagnac
//! rate term as in RTKLIB 2.4 `pntpos.c` `resdop()`.

use crate::atmosphere::AtmosphereModel;
use crate::frames::{Ecef, Lla, Position, Vector, OMEGA_EARTH_RAD_S};
use crate::navdata::{OrbitSource, SatState};
use crate::signal::{Prn, L1_WAVELENGTH_M};
use crate::time::GpsTime;
use crate::units::SPEED_OF_LIGHT_M_S;
use nalgebra::Vector3;

/// Receiver positions whose distance from the Earth's centre lies in this range (m) are near
/// the surface: elevation, mask and atmosphere apply.
const NEAR_EARTH_RADIUS_M: std::ops::Range<f64> = 6.0e6..7.0e6;
/// Light time of a GPS satellite at zenith-to-horizon distances, first guess, s.
const NOMINAL_LIGHT_TIME_S: f64 = 0.075;
/// Light-time iterations stop when the update is below this, s (3 um of range).
const LIGHT_TIME_TOLERANCE_S: f64 = 1e-14;
/// Most light-time iterations (it converges by a factor v_sv / c = 1e-5 per step).
const MAX_LIGHT_TIME_ITERATIONS: usize = 6;

/// The receiver position of one prediction, with what every satellite shares (geodetic
/// coordinates, whether it is near the Earth's surface). Build once per epoch.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReceiverPoint {
    pub position: Position<Ecef>,
    pub lla: Lla,
    /// Whether |position| is within 6000..7000 km (elevation and atmosphere defined).
    pub near_earth: bool,
}

impl ReceiverPoint {
    pub fn new(position: Position<Ecef>) -> ReceiverPoint {
        ReceiverPoint {
            position,
            lla: position.to_lla(),
            near_earth: NEAR_EARTH_RADIUS_M.contains(&position.xyz_m.norm()),
        }
    }
}

/// The geometry of one satellite seen from one receiver position.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SatGeometry {
    /// The satellite at transmit time in the ECEF frame of reception (Sagnac-rotated), m.
    pub sat_position: Position<Ecef>,
    /// Signal travel time tau = range / c, s (geometric; without the atmospheric delay).
    pub light_time_s: f64,
    /// Geometric range |sat_position - receiver|, m.
    pub range_m: f64,
    /// Unit vector receiver -> satellite, ECEF.
    pub los: Vector3<f64>,
    /// Clockwise from north, rad (0 far from the Earth).
    pub azimuth_rad: f64,
    /// Above the local horizon, rad (pi/2 far from the Earth).
    pub elevation_rad: f64,
}

/// Light time, Sagnac rotation, range, line of sight, azimuth and elevation of satellite
/// `sat` (its state at transmit time) from `rx`. The light time is iterated twice from the
/// unrotated range (the second step changes it by ~1e-5 of the rotation's effect).
pub fn sat_geometry(sat: &SatState, rx: &ReceiverPoint) -> SatGeometry {
    let pos = &rx.position;
    let mut travel = (sat.position - *pos).norm() / SPEED_OF_LIGHT_M_S;
    let mut rotated = sagnac_rotate(&sat.position, travel);
    travel = (rotated - *pos).norm() / SPEED_OF_LIGHT_M_S;
    rotated = sagnac_rotate(&sat.position, travel);
    let d = rotated - *pos;
    let range_m = d.norm();
    let los = d.xyz / range_m;
    let (azimuth_rad, elevation_rad) = if rx.near_earth {
        pos.azimuth_elevation(&rotated)
    } else {
        (0.0, std::f64::consts::FRAC_PI_2)
    };
    SatGeometry {
        sat_position: rotated,
        light_time_s: travel,
        range_m,
        los,
        azimuth_rad,
        elevation_rad,
    }
}

/// The satellite position at transmit time expressed in the ECEF frame of the receive time
/// (rotation about z by omega_e * tau, tau the signal travel time; IS-GPS-200 20.3.3.4.3.4).
pub fn sagnac_rotate(sat: &Position<Ecef>, travel_time_s: f64) -> Position<Ecef> {
    crate::frames::rotate_earth(sat, travel_time_s)
}

/// The state of `prn` at the transmit time of a signal received at receiver time tag `t_rx`
/// with measured pseudorange `pseudorange_m`: t_sv = t_rx - P / c by the satellite clock,
/// then t_tx = t_sv - dt_sv(t_sv) in GPS time (IS-GPS-200 20.3.3.3.3.1). Returns the transmit
/// time and the state there, or `None` when `orbits` has nothing valid.
pub fn transmit_state_from_pseudorange(
    orbits: &dyn OrbitSource,
    prn: Prn,
    t_rx: GpsTime,
    pseudorange_m: f64,
) -> Option<(GpsTime, SatState)> {
    let t_sv = t_rx.add_seconds(-pseudorange_m / SPEED_OF_LIGHT_M_S);
    let first = orbits.sat_state(prn, t_sv)?;
    let t_tx = t_sv.add_seconds(-first.clock_bias_s);
    let state = orbits.sat_state(prn, t_tx)?;
    Some((t_tx, state))
}

/// The state of `prn` at the transmit time of a signal that reaches `rx` at true GPS time
/// `t_receive` (the receiver's time tag minus its clock bias), by light-time iteration:
/// t_tx = t_receive - |R3(omega_e tau) r_sv(t_tx) - r_rx| / c. The atmospheric delay (< 100 m
/// of range, so < 0.33 us) is not part of tau: it moves the satellite by < 1.3 mm along its
/// orbit, and the predicted range by less than 0.3 mm. Returns the transmit time and the
/// state there, or `None` when `orbits` has nothing valid.
pub fn transmit_state_by_light_time(
    orbits: &dyn OrbitSource,
    prn: Prn,
    t_receive: GpsTime,
    rx: &Position<Ecef>,
) -> Option<(GpsTime, SatState)> {
    let mut tau = NOMINAL_LIGHT_TIME_S;
    let mut t_tx = t_receive.add_seconds(-tau);
    let mut state = orbits.sat_state(prn, t_tx)?;
    for _ in 0..MAX_LIGHT_TIME_ITERATIONS {
        let next = rx.distance_m(&sagnac_rotate(&state.position, tau)) / SPEED_OF_LIGHT_M_S;
        let step = next - tau;
        tau = next;
        t_tx = t_receive.add_seconds(-tau);
        state = orbits.sat_state(prn, t_tx)?;
        if step.abs() < LIGHT_TIME_TOLERANCE_S {
            break;
        }
    }
    Some((t_tx, state))
}

/// A predicted pseudorange and what it is made of.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PseudorangePrediction {
    pub geometry: SatGeometry,
    /// Slant ionospheric and tropospheric delays, m (0 far from the Earth).
    pub iono_m: f64,
    pub tropo_m: f64,
    /// range + receiver clock bias - c dt_sv + iono + tropo, m.
    pub pseudorange_m: f64,
}

impl PseudorangePrediction {
    /// Partial derivatives of the pseudorange with respect to the receiver's ECEF position
    /// (m/m) and clock bias c dt_rx (m/m): (-los, 1).
    #[inline]
    pub fn h_row(&self) -> [f64; 4] {
        design_row(&self.geometry.los)
    }
}

/// (-los, 1): the design row of both the pseudorange (position, clock bias) and the range
/// rate (velocity, clock drift).
#[inline]
pub fn design_row(los: &Vector3<f64>) -> [f64; 4] {
    [-los.x, -los.y, -los.z, 1.0]
}

/// Slant (ionosphere, troposphere) delays, m, of a satellite at `geometry` seen from `rx` at
/// GPS time `t`; (0, 0) far from the Earth.
#[inline]
pub fn atmosphere_delays_m(
    atmosphere: &AtmosphereModel,
    rx: &ReceiverPoint,
    geometry: &SatGeometry,
    t: GpsTime,
) -> (f64, f64) {
    if rx.near_earth {
        atmosphere.slant_delays_m(&rx.lla, geometry.azimuth_rad, geometry.elevation_rad, t)
    } else {
        (0.0, 0.0)
    }
}

/// Pseudorange of a satellite with geometry `geometry` (and state `sat`) from a receiver at
/// `rx` with clock bias `clock_bias_m` (c dt_rx), given its atmospheric delays.
#[inline]
pub fn pseudorange_from_parts(
    sat: &SatState,
    geometry: SatGeometry,
    clock_bias_m: f64,
    iono_m: f64,
    tropo_m: f64,
) -> PseudorangePrediction {
    let pseudorange_m =
        geometry.range_m + clock_bias_m - SPEED_OF_LIGHT_M_S * sat.clock_bias_s + iono_m + tropo_m;
    PseudorangePrediction {
        geometry,
        iono_m,
        tropo_m,
        pseudorange_m,
    }
}

/// The predicted pseudorange of satellite `sat` (state at transmit time) at receiver `rx`
/// with clock bias `clock_bias_m` (c dt_rx, m); `t` the GPS time for the ionosphere (its
/// diurnal term varies over hours, so the receiver's time tag serves).
pub fn predict_pseudorange(
    sat: &SatState,
    rx: &ReceiverPoint,
    clock_bias_m: f64,
    atmosphere: &AtmosphereModel,
    t: GpsTime,
) -> PseudorangePrediction {
    let geometry = sat_geometry(sat, rx);
    let (iono_m, tropo_m) = atmosphere_delays_m(atmosphere, rx, &geometry, t);
    pseudorange_from_parts(sat, geometry, clock_bias_m, iono_m, tropo_m)
}

/// A predicted pseudorange rate and Doppler.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RangeRatePrediction {
    /// d(pseudorange)/dt without the atmospheric rates, m/s.
    pub range_rate_m_s: f64,
    /// -range_rate / lambda_L1, Hz (positive for an approaching satellite).
    pub doppler_hz: f64,
    /// Partial derivatives of the range rate with respect to the receiver's ECEF velocity
    /// (m/s per m/s) and clock drift c d(dt_rx)/dt (m/s per m/s): (-los, 1).
    pub h_row: [f64; 4],
}

/// The predicted pseudorange rate (and Doppler) of satellite `sat` with geometry `geometry`
/// from a receiver at `rx_position` moving at `rx_velocity_m_s` (ECEF) with clock drift
/// `clock_drift_m_s` (c d(dt_rx)/dt): the range rate along the line of sight, the clock
/// drifts and the rate of the Sagnac correction (see the module equations), as the Doppler
/// velocity solution has always computed it.
///
/// Accuracy: up to ~1 cm/s (0.05 Hz) from the exact derivative of the predicted pseudorange
/// (`tests/model_check.rs` measures 3.6 mm/s): the Sagnac rate is added to vectors already
/// rotated into the frame of reception, and the light-time rate (satellite velocity term
/// times d(tau)/dt = range rate / c, and the rotation's own rate) is left out. The exact form,
/// `e . (R3 v_sv (1 - dtau/dt) - v_rx) + omega_e dtau/dt e . (y_sv, -x_sv, 0) + clocks`,
/// agrees with the finite difference to 1e-6 m/s; switching to it changes the velocity of
/// `solve` at the mm/s level.
pub fn predict_range_rate(
    sat: &SatState,
    geometry: &SatGeometry,
    rx_position: &Position<Ecef>,
    rx_velocity_m_s: &Vector<Ecef>,
    clock_drift_m_s: f64,
) -> RangeRatePrediction {
    let (s, co) = (OMEGA_EARTH_RAD_S * geometry.light_time_s).sin_cos();
    let vs0 = sat.velocity_m_s.xyz;
    let vs = Vector3::new(co * vs0.x + s * vs0.y, -s * vs0.x + co * vs0.y, vs0.z);
    let rs = geometry.sat_position.xyz_m;
    let rr = rx_position.xyz_m;
    let vr = rx_velocity_m_s.xyz;
    let sagnac_rate = OMEGA_EARTH_RAD_S / SPEED_OF_LIGHT_M_S
        * (vs.y * rr.x + rs.y * vr.x - vs.x * rr.y - rs.x * vr.y);
    let range_rate_m_s = geometry.los.dot(&(vs - vr)) + clock_drift_m_s
        - SPEED_OF_LIGHT_M_S * sat.clock_drift_s_s
        + sagnac_rate;
    RangeRatePrediction {
        range_rate_m_s,
        doppler_hz: -range_rate_m_s / L1_WAVELENGTH_M,
        h_row: design_row(&geometry.los),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sagnac_rotation_size() {
        // A satellite 20 000 km east of the z axis, 70 ms travel: moves ~ omega * tau * r = 102 m.
        let p = Position::<Ecef>::new(0.0, 20_000_000.0, 15_000_000.0);
        let q = sagnac_rotate(&p, 0.07);
        let d = (q - p).norm();
        assert!((d - 7.292_115_146_7e-5 * 0.07 * 2.0e7).abs() < 1e-3, "{d}");
    }

    #[test]
    fn far_from_earth_is_zenith_without_atmosphere() {
        let sat = SatState {
            position: Position::new(1.5e7, 1.0e7, 1.8e7),
            velocity_m_s: Vector::zero(),
            clock_bias_s: 1e-4,
            clock_drift_s_s: 0.0,
        };
        let rx = ReceiverPoint::new(Position::new(0.0, 0.0, 0.0));
        assert!(!rx.near_earth);
        let atm = AtmosphereModel {
            iono: Some(crate::navdata::klobuchar::DEFAULT_KLOBUCHAR),
            tropo: crate::atmosphere::TropoModel::Saastamoinen,
            tropo_mapping: crate::atmosphere::TropoMapping::BlackEisner,
        };
        let p = predict_pseudorange(&sat, &rx, 10.0, &atm, GpsTime::new(2190, 1000.0));
        assert_eq!((p.iono_m, p.tropo_m), (0.0, 0.0));
        assert_eq!(p.geometry.elevation_rad, std::f64::consts::FRAC_PI_2);
        let expected = p.geometry.range_m + 10.0 - SPEED_OF_LIGHT_M_S * 1e-4;
        assert!((p.pseudorange_m - expected).abs() < 1e-6);
    }
}
