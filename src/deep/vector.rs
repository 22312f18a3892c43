//! The vector-tracking navigation filter: an extended Kalman filter of position, velocity,
//! receiver clock bias and drift (8 states, ECEF), updated with every channel's code and
//! frequency discriminator outputs turned into pseudorange and pseudorange-rate innovations.
//!
//! Inputs: an initial state (from a scalar fix), the time between updates, and per-channel
//! innovations ([`Innovation`]: measurement minus prediction, its noise variance, its row of
//! the measurement matrix). Outputs: the state and its covariance, and per innovation the
//! normalised innovation squared (NIS) and whether the gate accepted it.
//! Units: m, m/s, s; clock bias and drift in m and m/s (times c); PSDs in m^2/s^3.
//! References: Groves, *Principles of GNSS, Inertial, and Multisensor Integrated Navigation
//! Systems*, 2nd ed. (2013), sec. 9.4.2 (GNSS navigation filter: PV model, clock states) and
//! sec. 10.3.7 (vector tracking); Brown & Hwang, *Introduction to Random Signals and Applied
//! Kalman Filtering*, 4th ed. (2012), sec. 9.3 (clock model from h0 and h-2, Table 9.1);
//! Lashley, Bevly & Hung, "Performance analysis of vector tracking algorithms for weak GPS
//! signals in high dynamics", IEEE JSTSP 3(4), 2009.
//!
//! # Model
//! State `x = [r (3), v (3), b, d]`: `r(t+T) = r + T v`, `v` a random walk driven by white
//! acceleration of PSD `q_h` (east, north) and `q_v` (up) from the [`Dynamics`] model, rotated
//! into ECEF at the current position; `b(t+T) = b + T d` with the oscillator's white frequency
//! noise `S_f = c^2 h0 / 2` on `b` and random-walk frequency noise `S_g = c^2 2 pi^2 h-2` on
//! `d` ([`Oscillator`]). Measurements are scalar and processed one at a time (the channels'
//! noise is independent), each gated on its NIS against [`VectorConfig::nis_gate`].

pub use super::oscillator::Oscillator;
use crate::frames::{Ecef, Position, Vector};
use nalgebra::{Matrix3, SMatrix, SVector};
use serde::Serialize;

/// Number of filter states.
pub const STATES: usize = 8;
/// State vector.
pub type StateVector = SVector<f64, STATES>;
/// State covariance.
pub type Covariance = SMatrix<f64, STATES, STATES>;

/// Receiver dynamics: the white-acceleration PSDs of the velocity random walk.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Dynamics {
    /// A fixed antenna (a small PSD keeps the filter responsive to model errors).
    Static,
    /// Walking: about 1 m/s^2 horizontally.
    Pedestrian,
    /// A road vehicle: about 3 m/s^2 horizontally, 1 m/s^2 vertically.
    Vehicle,
    /// An aircraft or missile: several g in any direction.
    Aircraft,
}

impl Dynamics {
    /// `(horizontal, vertical)` acceleration PSD, m^2/s^3 (Groves Table 9.1 orders of
    /// magnitude: pedestrian 1, vehicle 10, aircraft 100; the aircraft value here is raised
    /// for the 40 g/s jerks of the high-dynamics scenarios).
    pub fn accel_psd_m2_s3(self) -> (f64, f64) {
        match self {
            Dynamics::Static => (1e-4, 1e-4),
            Dynamics::Pedestrian => (1.0, 0.1),
            Dynamics::Vehicle => (10.0, 1.0),
            Dynamics::Aircraft => (1000.0, 1000.0),
        }
    }

    /// The name used in the summary.
    pub fn as_str(self) -> &'static str {
        match self {
            Dynamics::Static => "static",
            Dynamics::Pedestrian => "pedestrian",
            Dynamics::Vehicle => "vehicle",
            Dynamics::Aircraft => "aircraft",
        }
    }
}

/// Filter settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct VectorConfig {
    pub dynamics: Dynamics,
    pub oscillator: Oscillator,
    /// NIS above which a measurement is rejected (chi-square, 1 degree of freedom: 10.83 is
    /// the 0.999 quantile).
    pub nis_gate: f64,
    /// Measurement noise floor added to every code variance, m^2 (multipath and model errors:
    /// (1 m)^2).
    pub code_floor_m2: f64,
    /// Measurement noise floor added to every rate variance, (m/s)^2 ((0.05 m/s)^2).
    pub rate_floor_m2_s2: f64,
}

impl Default for VectorConfig {
    fn default() -> Self {
        VectorConfig {
            dynamics: Dynamics::Vehicle,
            oscillator: Oscillator::TCXO,
            nis_gate: 10.83,
            code_floor_m2: 1.0,
            rate_floor_m2_s2: 0.0025,
        }
    }
}

/// Invalid filter settings or start.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum VectorError {
    #[error("vector filter setting {field}: expected {expected}, found {found}")]
    Config {
        field: &'static str,
        expected: &'static str,
        found: f64,
    },
}

impl VectorConfig {
    /// Check the settings.
    pub fn validate(&self) -> Result<(), VectorError> {
        let check = |field, ok: bool, expected, found| {
            if ok {
                Ok(())
            } else {
                Err(VectorError::Config {
                    field,
                    expected,
                    found,
                })
            }
        };
        check("nis_gate", self.nis_gate > 0.0, "> 0", self.nis_gate)?;
        if let Err((field, x)) = self.oscillator.validate() {
            check(field, false, "a finite value >= 0", x)?;
        }
        check(
            "code_floor_m2",
            self.code_floor_m2 >= 0.0,
            ">= 0",
            self.code_floor_m2,
        )?;
        check(
            "rate_floor_m2_s2",
            self.rate_floor_m2_s2 >= 0.0,
            ">= 0",
            self.rate_floor_m2_s2,
        )
    }
}

/// One scalar measurement for the filter.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Innovation {
    /// Measurement minus prediction (m for code, m/s for rate).
    pub residual: f64,
    /// Its noise variance (without the configured floor).
    pub variance: f64,
    /// Its row of the measurement matrix.
    pub h: SVector<f64, STATES>,
}

impl Innovation {
    /// A pseudorange innovation: `residual_m`, `variance_m2`, unit line of sight
    /// receiver -> satellite (ECEF). H = [-los, 0, 1, 0].
    pub fn code(residual_m: f64, variance_m2: f64, los: &Vector<Ecef>) -> Innovation {
        let mut h = SVector::<f64, STATES>::zeros();
        h.fixed_rows_mut::<3>(0).copy_from(&(-los.xyz));
        h[6] = 1.0;
        Innovation {
            residual: residual_m,
            variance: variance_m2,
            h,
        }
    }

    /// A pseudorange-rate innovation. H = [0, -los, 0, 1].
    pub fn rate(residual_m_s: f64, variance_m2_s2: f64, los: &Vector<Ecef>) -> Innovation {
        let mut h = SVector::<f64, STATES>::zeros();
        h.fixed_rows_mut::<3>(3).copy_from(&(-los.xyz));
        h[7] = 1.0;
        Innovation {
            residual: residual_m_s,
            variance: variance_m2_s2,
            h,
        }
    }
}

/// What an update did with one innovation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UpdateOutcome {
    /// Normalised innovation squared (residual^2 / innovation variance).
    pub nis: f64,
    pub accepted: bool,
}

/// The filter (see the module doc).
#[derive(Debug, Clone)]
pub struct VectorFilter {
    cfg: VectorConfig,
    x: StateVector,
    p: Covariance,
}

impl VectorFilter {
    /// Start at `position`, `velocity`, clock bias and drift (m, m/s) with 1-sigma
    /// uncertainties `sigma_pos_m`, `sigma_vel_m_s`, `sigma_clock_m`, `sigma_drift_m_s`.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        cfg: VectorConfig,
        position: &Position<Ecef>,
        velocity: &Vector<Ecef>,
        clock_bias_m: f64,
        clock_drift_m_s: f64,
        sigma_pos_m: f64,
        sigma_vel_m_s: f64,
        sigma_clock: (f64, f64),
    ) -> Result<VectorFilter, VectorError> {
        cfg.validate()?;
        let mut x = StateVector::zeros();
        x.fixed_rows_mut::<3>(0).copy_from(&position.xyz_m);
        x.fixed_rows_mut::<3>(3).copy_from(&velocity.xyz);
        x[6] = clock_bias_m;
        x[7] = clock_drift_m_s;
        let mut p = Covariance::zeros();
        for i in 0..3 {
            p[(i, i)] = sigma_pos_m * sigma_pos_m;
            p[(i + 3, i + 3)] = sigma_vel_m_s * sigma_vel_m_s;
        }
        p[(6, 6)] = sigma_clock.0 * sigma_clock.0;
        p[(7, 7)] = sigma_clock.1 * sigma_clock.1;
        Ok(VectorFilter { cfg, x, p })
    }

    pub fn config(&self) -> &VectorConfig {
        &self.cfg
    }
    pub fn position(&self) -> Position<Ecef> {
        Position::from_vec(self.x.fixed_rows::<3>(0).into_owned())
    }
    pub fn velocity(&self) -> Vector<Ecef> {
        Vector::from_vec(self.x.fixed_rows::<3>(3).into_owned())
    }
    pub fn clock_bias_m(&self) -> f64 {
        self.x[6]
    }
    pub fn clock_drift_m_s(&self) -> f64 {
        self.x[7]
    }
    pub fn covariance(&self) -> &Covariance {
        &self.p
    }

    /// Move the clock bias by `delta_m` (the observables' time tag stepped by whole
    /// milliseconds: the bias relative to the tag moves by the step).
    pub fn shift_clock_m(&mut self, delta_m: f64) {
        self.x[6] += delta_m;
    }

    /// Propagate over `dt_s` (>= 0).
    pub fn predict(&mut self, dt_s: f64) {
        if dt_s <= 0.0 {
            return;
        }
        let t = dt_s;
        let mut f = Covariance::identity();
        for i in 0..3 {
            f[(i, i + 3)] = t;
        }
        f[(6, 7)] = t;
        self.x = f * self.x;
        let q = self.process_noise(t);
        self.p = f * self.p * f.transpose() + q;
        self.p = 0.5 * (self.p + self.p.transpose());
    }

    /// The discrete process noise over `t` seconds (Groves eq. 9.150 with the clock terms of
    /// Brown & Hwang eq. 9.3.11).
    fn process_noise(&self, t: f64) -> Covariance {
        let (qh, qv) = self.cfg.dynamics.accel_psd_m2_s3();
        // Acceleration PSD in ENU, rotated into ECEF at the current position.
        let r = self.position().enu_rotation();
        let s_enu = Matrix3::from_diagonal(&nalgebra::Vector3::new(qh, qh, qv));
        let s = r.transpose() * s_enu * r;
        let mut q = Covariance::zeros();
        let (t2, t3) = (t * t, t * t * t);
        for i in 0..3 {
            for j in 0..3 {
                q[(i, j)] = s[(i, j)] * t3 / 3.0;
                q[(i, j + 3)] = s[(i, j)] * t2 / 2.0;
                q[(i + 3, j)] = s[(i, j)] * t2 / 2.0;
                q[(i + 3, j + 3)] = s[(i, j)] * t;
            }
        }
        let (sf, sg) = self.cfg.oscillator.psd();
        q[(6, 6)] = sf * t + sg * t3 / 3.0;
        q[(6, 7)] = sg * t2 / 2.0;
        q[(7, 6)] = sg * t2 / 2.0;
        q[(7, 7)] = sg * t;
        q
    }

    /// The innovation variance `H P H^T + R` of `m` (with the floor of its kind).
    fn innovation_variance(&self, m: &Innovation) -> f64 {
        let floor = if m.h[6] != 0.0 {
            self.cfg.code_floor_m2
        } else {
            self.cfg.rate_floor_m2_s2
        };
        (m.h.transpose() * self.p * m.h)[(0, 0)] + m.variance + floor
    }

    /// The NIS `m` would have, without updating.
    pub fn nis(&self, m: &Innovation) -> f64 {
        m.residual * m.residual / self.innovation_variance(m)
    }

    /// One scalar update (Joseph form), gated on the NIS. The residual must be formed against
    /// the current state: after an accepted update, the next measurement's prediction changes
    /// by `H (x_new - x_old)` (linear rows), which the caller applies ([`Self::state`]).
    pub fn update(&mut self, m: &Innovation) -> UpdateOutcome {
        let s = self.innovation_variance(m);
        let nis = m.residual * m.residual / s;
        if !nis.is_finite() || nis > self.cfg.nis_gate {
            return UpdateOutcome {
                nis,
                accepted: false,
            };
        }
        let r = s - (m.h.transpose() * self.p * m.h)[(0, 0)];
        let k = self.p * m.h / s;
        self.x += k * m.residual;
        let i_kh = Covariance::identity() - k * m.h.transpose();
        self.p = i_kh * self.p * i_kh.transpose() + k * k.transpose() * r;
        UpdateOutcome {
            nis,
            accepted: true,
        }
    }

    /// The state vector.
    pub fn state(&self) -> &StateVector {
        &self.x
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frames::Lla;

    fn start() -> VectorFilter {
        let p = Lla::from_deg(35.681, 139.767, 40.0).to_ecef();
        VectorFilter::new(
            VectorConfig {
                dynamics: Dynamics::Static,
                ..Default::default()
            },
            &p,
            &Vector::zero(),
            100.0,
            1.0,
            10.0,
            1.0,
            (30.0, 1.0),
        )
        .unwrap()
    }

    /// With the range rows of four satellites in a good geometry, repeated code updates with
    /// zero residual shrink the position sigma below the measurement noise; a residual on one
    /// satellite moves the position along its line of sight with the expected sign.
    #[test]
    fn code_updates_converge_and_move_along_the_line_of_sight() {
        let mut f = start();
        let los: Vec<Vector<Ecef>> = [
            [0.0, 0.0, 1.0],
            [0.7, 0.0, 0.714],
            [-0.35, 0.6, 0.72],
            [-0.35, -0.6, 0.72],
        ]
        .iter()
        .map(|v| {
            let n: f64 = v[0] * v[0] + v[1] * v[1] + v[2] * v[2];
            Vector::new(v[0] / n.sqrt(), v[1] / n.sqrt(), v[2] / n.sqrt())
        })
        .collect();
        for _ in 0..50 {
            f.predict(0.02);
            for l in &los {
                let o = f.update(&Innovation::code(0.0, 4.0, l));
                assert!(o.accepted);
            }
        }
        let sigma_x = f.covariance()[(0, 0)].sqrt();
        assert!(sigma_x < 1.0, "{sigma_x}");
        let before = f.position();
        // Measured range 3 m longer than predicted on satellite 0 (zenith in ECEF z): the
        // receiver is 3 m further from it, i.e. lower in z.
        let o = f.update(&Innovation::code(3.0, 4.0, &los[0]));
        assert!(o.accepted);
        let dz = f.position().xyz_m.z - before.xyz_m.z;
        assert!(dz < -0.1, "{dz}");
    }

    /// A residual far outside the innovation variance is gated out and leaves the state.
    #[test]
    fn outliers_are_gated() {
        let mut f = start();
        let los = Vector::new(0.0, 0.0, 1.0);
        let x0 = *f.state();
        let o = f.update(&Innovation::code(1000.0, 1.0, &los));
        assert!(!o.accepted && o.nis > 100.0);
        assert_eq!(*f.state(), x0);
    }

    /// Prediction: position moves with velocity, bias with drift; the clock variance grows by
    /// the oscillator's S_f T + S_g T^3 / 3.
    #[test]
    fn prediction_follows_the_model() {
        let mut f = start();
        let p0 = f.covariance()[(6, 6)];
        f.predict(1.0);
        assert!((f.clock_bias_m() - 101.0).abs() < 1e-12);
        let (sf, sg) = f.config().oscillator.psd();
        let grow = f.covariance()[(6, 6)] - p0;
        let want = 1.0 + sf + sg / 3.0; // drift variance 1 m^2/s^2 x 1 s^2 + noise
        assert!(
            (grow - want).abs() < 1e-9 * want.max(1.0),
            "{grow} vs {want}"
        );
    }
}
