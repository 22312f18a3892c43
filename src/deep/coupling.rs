//! Loose and tight GNSS measurement updates of the error-state EKF ([`crate::deep::ekf`]).
//!
//! Inputs:
//! - loose: a GNSS position fix (ECEF, with its 3x3 covariance) and optionally a velocity fix
//!   (ECEF, with its covariance), of the antenna, at the filter's current time ([`LooseFix`]);
//! - tight: per satellite a pseudorange and optionally a range rate, with their 1-sigma, and
//!   the satellite's position, velocity and clock at the transmit time
//!   ([`crate::navdata::SatState`]), at the filter's current time ([`SatMeasurement`]). Any
//!   number of satellites, fewer than four included: the receiver clock states carry the
//!   filter through. A range rate from a Doppler measurement is `-lambda_L1 * doppler_hz`
//!   (positive Doppler = approaching satellite).
//!
//! Outputs: the corrected filter (closed loop, see [`crate::deep::ekf`]) and an
//! [`UpdateSummary`] of the measurements accepted and rejected by the NIS gate.
//! Units: m, m/s, m^2, (m/s)^2; clock bias in m, drift in m/s; satellite clock in s and s/s.
//!
//! # Measurement models (Groves 2nd ed. sec. 14.3; lever arm sec. 14.3.1.1 / 14.3.2.1)
//! With the antenna at `r_a = r + C l`, `v_a = v + C (w_eb^b x l)` (lever arm `l`, body axes)
//! and the error conventions of [`crate::deep::ekf`]:
//! - loose position: `r_gnss - r^_a = -dr + [(C^ l) x] dpsi + noise`;
//! - loose velocity: `v_gnss - v^_a = -dv + [(C^ (w x l)) x] dpsi + noise`;
//! - pseudorange: `rho - (range^ - c dt_s) = u^T dr - u^T [(C^ l) x] dpsi + b + noise`;
//! - range rate: `rate - (rate^ - c ddt_s) = u^T dv - u^T [(C^ (w x l)) x] dpsi + d + noise`,
//!
//! where `u` is the unit line of sight from the antenna to the satellite, `range^`, `rate^`
//! the predicted geometric range and range rate (Sagnac-corrected, computed in one place,
//! [`predicted_range`], the shared measurement model), `b`, `d` the receiver clock bias and drift.
//! A Doppler carries the oscillator's white frequency noise over its averaging time, common to
//! every satellite of the epoch: the drift's variance is opened by it before the range rates
//! ([`crate::deep::ekf::EkfConfig::frequency_averaging_s`]). Each block is gated on its
//! normalised innovation squared: a fix on chi-square(3), each pseudorange and range rate on
//! chi-square(1), at [`crate::deep::ekf::EkfConfig::gate_p_false_alarm`].
//!
//! References: P. D. Groves, *Principles of GNSS, Inertial, and Multisensor Integrated
//! Navigation Systems*, 2nd ed., Artech House 2013, sec. 14.3 (loosely and tightly coupled
//! measurement models); IS-GPS-200 20.3.3.4.3.4 (Earth rotation during the signal travel).

use crate::deep::ekf::{
    skew, Ekf, EkfError, Gate, ATT, CLOCK_BIAS, CLOCK_DRIFT, N_STATES, POS, VEL,
};
use crate::frames::{Ecef, Position, Vector};
use crate::navdata::SatState;
use crate::pvt::model;
use crate::units::SPEED_OF_LIGHT_M_S;
use nalgebra::{Matrix3, SMatrix, SVector, Vector3};

/// A GNSS position (and velocity) solution of the antenna, for the loose update.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LooseFix {
    pub position: Position<Ecef>,
    /// Position covariance, ECEF axes, m^2.
    pub position_cov_m2: Matrix3<f64>,
    /// Velocity and its covariance ((m/s)^2), ECEF axes, when the solution has one.
    pub velocity: Option<(Vector<Ecef>, Matrix3<f64>)>,
}

/// One satellite's measurements for the tight update.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SatMeasurement {
    /// The satellite's position, velocity and clock at the signal's transmit time.
    pub sat: SatState,
    /// Pseudorange, m (`c (t_rx - t_tx)` by the receiver and satellite clocks).
    pub pseudorange_m: f64,
    /// 1-sigma of the pseudorange, m.
    pub pseudorange_sigma_m: f64,
    /// Pseudorange rate (`-lambda * doppler`), m/s, when measured.
    pub range_rate_m_s: Option<f64>,
    /// 1-sigma of the range rate, m/s.
    pub range_rate_sigma_m_s: f64,
}

/// What one update did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct UpdateSummary {
    pub accepted: usize,
    pub rejected: usize,
}

impl UpdateSummary {
    fn count(&mut self, g: Gate) {
        match g {
            Gate::Accepted => self.accepted += 1,
            Gate::Rejected => self.rejected += 1,
        }
    }
}

/// Predicted geometry of one satellite seen from the antenna.
#[derive(Debug, Clone, Copy)]
struct PredictedRange {
    /// Geometric range (transmit-time satellite position rotated into the receive-time ECEF
    /// frame), m.
    range_m: f64,
    /// Its rate of change, m/s.
    range_rate_m_s: f64,
    /// Unit vector from the antenna to the satellite, ECEF.
    los: Vector3<f64>,
}

/// The predicted geometric range and range rate from the antenna (position `rx_m`, velocity
/// `rx_vel_m_s`, ECEF at the receive time) to the satellite at its transmit time, by the one
/// measurement model ([`crate::pvt::model`]: light time and the Sagnac rotation of the
/// satellite's position and velocity); the range rate without the clock terms.
fn predicted_range(
    sat: &SatState,
    rx_m: &Vector3<f64>,
    rx_vel_m_s: &Vector3<f64>,
) -> PredictedRange {
    let rx = model::ReceiverPoint::new(Position::from_vec(*rx_m));
    let g = model::sat_geometry(sat, &rx);
    let rate =
        model::predict_range_rate(sat, &g, &rx.position, &Vector::from_vec(*rx_vel_m_s), 0.0);
    PredictedRange {
        range_m: g.range_m,
        // The model's rate includes -c (satellite clock drift); the caller applies the clocks.
        range_rate_m_s: rate.range_rate_m_s + SPEED_OF_LIGHT_M_S * sat.clock_drift_s_s,
        los: g.los,
    }
}

fn invalid(field: &'static str, reason: String) -> EkfError {
    EkfError::InvalidInput { field, reason }
}

fn check_cov(field: &'static str, m: &Matrix3<f64>) -> Result<(), EkfError> {
    let symmetric = (m - m.transpose()).abs().max() <= 1e-9 * m.abs().max();
    if m.iter().all(|x| x.is_finite()) && symmetric && m.cholesky().is_some() {
        Ok(())
    } else {
        Err(invalid(
            field,
            format!("expected a finite symmetric positive-definite 3x3 covariance, got {m:?}"),
        ))
    }
}

fn check_sigma(field: &'static str, x: f64) -> Result<(), EkfError> {
    if x.is_finite() && x > 0.0 {
        Ok(())
    } else {
        Err(invalid(
            field,
            format!("expected a finite sigma > 0, got {x}"),
        ))
    }
}

impl Ekf {
    /// Loose update with a GNSS position (and velocity) fix of the antenna at the filter's
    /// current time. Bad input is refused before anything changes.
    pub fn update_loose(&mut self, fix: &LooseFix) -> Result<UpdateSummary, EkfError> {
        if !fix.position.xyz_m.iter().all(|x| x.is_finite()) {
            return Err(invalid(
                "fix.position",
                format!(
                    "expected finite ECEF coordinates, got {:?}",
                    fix.position.to_array()
                ),
            ));
        }
        check_cov("fix.position_cov_m2", &fix.position_cov_m2)?;
        if let Some((v, cov)) = &fix.velocity {
            if !v.xyz.iter().all(|x| x.is_finite()) {
                return Err(invalid(
                    "fix.velocity",
                    format!("expected a finite ECEF velocity, got {:?}", v.to_array()),
                ));
            }
            check_cov("fix.velocity covariance", cov)?;
        }
        self.propagate_covariance();
        let (ra, va, cl, cwl) = self.antenna();
        let mut summary = UpdateSummary::default();
        let gate = self.gate_3dof();

        let mut h = SMatrix::<f64, 3, N_STATES>::zeros();
        h.fixed_view_mut::<3, 3>(0, POS)
            .copy_from(&(-Matrix3::identity()));
        h.fixed_view_mut::<3, 3>(0, ATT).copy_from(&skew(&cl));
        let y0 = fix.position.xyz_m - ra;
        summary.count(self.gated_update(&h, &y0, &fix.position_cov_m2, gate));

        if let Some((v, cov)) = &fix.velocity {
            let mut h = SMatrix::<f64, 3, N_STATES>::zeros();
            h.fixed_view_mut::<3, 3>(0, VEL)
                .copy_from(&(-Matrix3::identity()));
            h.fixed_view_mut::<3, 3>(0, ATT).copy_from(&skew(&cwl));
            let y0 = v.xyz - va;
            summary.count(self.gated_update(&h, &y0, cov, gate));
        }
        self.close_loop();
        Ok(summary)
    }

    /// Tight update with the pseudoranges and range rates of any number of satellites at the
    /// filter's current time. Bad input is refused before anything changes.
    pub fn update_tight(&mut self, sats: &[SatMeasurement]) -> Result<UpdateSummary, EkfError> {
        for m in sats {
            let s = &m.sat;
            let finite = s.position.xyz_m.iter().all(|x| x.is_finite())
                && s.velocity_m_s.xyz.iter().all(|x| x.is_finite())
                && s.clock_bias_s.is_finite()
                && s.clock_drift_s_s.is_finite();
            if !finite {
                return Err(invalid(
                    "sat",
                    format!("expected a finite satellite state, got {s:?}"),
                ));
            }
            if !(m.pseudorange_m.is_finite() && m.pseudorange_m.abs() < 1e9) {
                return Err(invalid(
                    "pseudorange_m",
                    format!("expected a finite pseudorange, got {}", m.pseudorange_m),
                ));
            }
            check_sigma("pseudorange_sigma_m", m.pseudorange_sigma_m)?;
            if let Some(rate) = m.range_rate_m_s {
                if !rate.is_finite() {
                    return Err(invalid(
                        "range_rate_m_s",
                        format!("expected a finite range rate, got {rate}"),
                    ));
                }
                check_sigma("range_rate_sigma_m_s", m.range_rate_sigma_m_s)?;
            }
        }
        self.propagate_covariance();
        if sats.iter().any(|m| m.range_rate_m_s.is_some()) {
            self.open_drift_for_doppler();
        }
        let (ra, va, cl, cwl) = self.antenna();
        let skew_cl = skew(&cl);
        let skew_cwl = skew(&cwl);
        let gate = self.gate_1dof();
        let mut summary = UpdateSummary::default();
        for m in sats {
            let pred = predicted_range(&m.sat, &ra, &va);
            let u = pred.los.transpose();
            let mut h = SMatrix::<f64, 1, N_STATES>::zeros();
            h.fixed_view_mut::<1, 3>(0, POS).copy_from(&u);
            h.fixed_view_mut::<1, 3>(0, ATT).copy_from(&(-u * skew_cl));
            h[(0, CLOCK_BIAS)] = 1.0;
            let y0 = SVector::<f64, 1>::new(
                m.pseudorange_m - (pred.range_m - SPEED_OF_LIGHT_M_S * m.sat.clock_bias_s),
            );
            let r = SMatrix::<f64, 1, 1>::new(m.pseudorange_sigma_m.powi(2));
            summary.count(self.gated_update(&h, &y0, &r, gate));

            if let Some(rate) = m.range_rate_m_s {
                let mut h = SMatrix::<f64, 1, N_STATES>::zeros();
                h.fixed_view_mut::<1, 3>(0, VEL).copy_from(&u);
                h.fixed_view_mut::<1, 3>(0, ATT).copy_from(&(-u * skew_cwl));
                h[(0, CLOCK_DRIFT)] = 1.0;
                let y0 = SVector::<f64, 1>::new(
                    rate - (pred.range_rate_m_s - SPEED_OF_LIGHT_M_S * m.sat.clock_drift_s_s),
                );
                let r = SMatrix::<f64, 1, 1>::new(m.range_rate_sigma_m_s.powi(2));
                summary.count(self.gated_update(&h, &y0, &r, gate));
            }
        }
        self.close_loop();
        Ok(summary)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frames::rotate_earth;

    /// The Sagnac rotation: a satellite straight above the equator at 0 deg longitude is seen
    /// shifted west (negative y) by about omega * tau * r_sat; the range matches the light-time equation.
    #[test]
    fn predicted_range_solves_light_time() {
        let rx = Vector3::new(6_378_137.0, 0.0, 0.0);
        let sat = SatState {
            position: Position::new(26_560_000.0, 0.0, 0.0),
            velocity_m_s: Vector::new(0.0, 3000.0, 0.0),
            clock_bias_s: 0.0,
            clock_drift_s_s: 0.0,
        };
        let p = predicted_range(&sat, &rx, &Vector3::zeros());
        let tau = p.range_m / SPEED_OF_LIGHT_M_S;
        let rotated = rotate_earth(&sat.position, tau).xyz_m;
        assert!(((rotated - rx).norm() - p.range_m).abs() < 1e-6);
        assert!(rotated.y < -100.0, "{rotated}");
        // The rate of a satellite moving across the line of sight is the small projection of
        // its (rotated) velocity on it.
        assert!(p.range_rate_m_s.abs() < 1.0, "{}", p.range_rate_m_s);
    }
}
