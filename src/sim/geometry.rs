//! Signal geometry of one satellite seen by one antenna: light-time, clocks, atmosphere, and a
//! coarse grid with polynomial interpolation for the sample-rate synthesis.
//!
//! Inputs: the satellite's [`Ephemeris`], the antenna path (ECEF position and velocity as a
//! function of true GPS time since the scenario start), the receiver clock (bias and drift as a
//! function of the same time), the atmosphere ([`AtmosphereModel`]) and a receiver-clock
//! time `t_rx_s` (seconds since the first sample, as counted by the sample clock).
//! Outputs: [`LosSample`]: geometric range, pseudorange, carrier-phase range, ionosphere and
//! troposphere delays, clocks, azimuth and elevation; [`SatTrack`]: the same quantities on a
//! grid, interpolated to any receiver time with a cubic Lagrange polynomial.
//! Units: seconds, metres, radians.
//!
//! Definitions (the receiver clock reads `t_rx = t + dt_rx(t)` at true GPS time `t`; the
//! satellite clock reads `t_sv = t_tx + dt_sv(t_tx)`):
//! - `range_m` = |r_rx(t) - R3(omega_e tau) r_sv(t_tx)|: geometric range between the antenna at
//!   reception and the satellite at transmission, in the ECEF frame of reception (Sagnac).
//! - `t_tx = t - tau`, `tau = (range + iono + tropo) / c`, solved by light-time iteration.
//! - `pseudorange_m = c (t_rx - t_sv) = range + c (dt_rx - dt_sv) + iono + tropo`: what a
//!   perfect receiver measures with its own (biased) clock. `dt_sv` is the L1 C/A clock offset
//!   af0 + af1 dt + af2 dt^2 + relativistic term - TGD (IS-GPS-200 20.3.3.3.3.1-2).
//! - `phase_range_m = range + c (dt_rx - dt_sv) - iono + tropo`: the carrier phase in metres
//!   (RINEX sign: grows with range; the ionosphere advances the carrier).
//!
//! With a [`TruthModel`] (scenario `[errors]`, see `sim::errors`) the satellite flies its
//! broadcast orbit plus an error and its clock is the broadcast clock plus an error; the delays
//! are then the simulator's own atmosphere, and the receiver's models are kept beside them
//! (`iono_model_m`, `tropo_model_m`) so the truth shows what the broadcast correction leaves.
//!
//! References: IS-GPS-200 20.3.3.4.3.4 (Earth rotation during propagation), 20.3.3.3.3
//! (satellite clock, relativistic term, TGD); the delays are the `atmosphere` room's
//! ([`AtmosphereModel::slant_delays_m`]: Klobuchar, IS-GPS-200 20.3.3.5.2.5; Saastamoinen 1972
//! zenith delays with RTKLIB's standard atmosphere, 70 % humidity, and the Black-Eisner mapping
//! of RTCA DO-229), the same functions the receiver's solver corrects with. The light-time
//! geometry here is deliberately independent of `pvt::model` (it is that model's check).

pub use crate::atmosphere::AtmosphereModel;
use crate::frames::{rotate_earth, Ecef, Position, Vector};
use crate::navdata::Ephemeris;
use crate::sim::errors::{OrbitClockOffset, SatErrors, TruthAtmosphere};
use crate::time::GpsTime;
use crate::units::SPEED_OF_LIGHT_M_S;
use rayon::prelude::*;

/// Spacing of the exact-geometry grid, s. The interpolation test
/// (`interpolation_error_is_small`) bounds the code and carrier error at this spacing.
pub const GRID_STEP_S: f64 = 0.01;

/// The path of an antenna phase centre: ECEF position and velocity at true GPS time
/// `t_s` seconds after the scenario start.
pub trait AntennaPath: Sync {
    fn position_velocity(&self, t_s: f64) -> (Position<Ecef>, Vector<Ecef>);
}

/// A receiver clock: bias (receiver clock minus GPS time, s) and drift (s/s) at true GPS time
/// `t_s` seconds after the scenario start.
pub trait ClockModel: Sync {
    fn bias_drift(&self, t_s: f64) -> (f64, f64);
}

/// A fixed antenna (for tests and base stations).
#[derive(Debug, Clone, Copy)]
pub struct StaticAntenna(pub Position<Ecef>);

impl AntennaPath for StaticAntenna {
    fn position_velocity(&self, _t_s: f64) -> (Position<Ecef>, Vector<Ecef>) {
        (self.0, Vector::zero())
    }
}

/// A clock with constant drift: bias = bias0 + drift t.
#[derive(Debug, Clone, Copy)]
pub struct LinearClock {
    pub bias_s: f64,
    pub drift_s_s: f64,
}

impl ClockModel for LinearClock {
    fn bias_drift(&self, t_s: f64) -> (f64, f64) {
        (self.bias_s + self.drift_s_s * t_s, self.drift_s_s)
    }
}

/// The exact geometry of one satellite-antenna pair at one receiver time.
#[derive(Debug, Clone, Copy)]
pub struct LosSample {
    /// Receiver-clock time since the first sample, s.
    pub t_rx_s: f64,
    /// True GPS time of reception since the scenario start, s.
    pub t_gps_s: f64,
    /// True GPS time of transmission.
    pub t_tx: GpsTime,
    pub range_m: f64,
    pub pseudorange_m: f64,
    pub phase_range_m: f64,
    pub iono_m: f64,
    pub tropo_m: f64,
    /// Satellite clock offset dt_sv (L1 C/A), s.
    pub sat_clock_s: f64,
    /// Receiver clock bias dt_rx, s.
    pub rx_clock_s: f64,
    pub elevation_rad: f64,
    pub azimuth_rad: f64,
    /// Satellite position at transmission, in the ECEF frame of reception.
    pub sat_position: Position<Ecef>,
    /// Satellite velocity at transmission (ECEF of transmission), m/s.
    pub sat_velocity_m_s: Vector<Ecef>,
    /// Antenna position at reception.
    pub rx_position: Position<Ecef>,
    /// True minus broadcast orbit (radial, along-track, cross-track), m (0 without errors).
    pub orbit_rac_m: [f64; 3],
    /// The orbit error projected on the line of sight (true minus broadcast range), m.
    pub orbit_los_m: f64,
    /// True minus broadcast satellite clock, m.
    pub sat_clock_error_m: f64,
    /// The receiver's models (broadcast Klobuchar, Saastamoinen) for the same line of sight,
    /// m: `iono_m - iono_model_m` is what the broadcast correction leaves.
    pub iono_model_m: f64,
    pub tropo_model_m: f64,
}

/// A truth that differs from the broadcast models (scenario `[errors]`): one satellite's
/// orbit and clock errors and, optionally, the simulator's own atmosphere.
#[derive(Debug, Clone, Copy)]
pub struct TruthModel<'a> {
    pub sat: &'a SatErrors,
    /// `None`: the delays are the receiver's models ([`LineOfSight::atmosphere`]).
    pub atmosphere: Option<&'a TruthAtmosphere>,
}

/// One satellite-antenna pair.
pub struct LineOfSight<'a> {
    pub eph: Ephemeris,
    /// Receiver-clock reading at the first sample.
    pub t0: GpsTime,
    pub path: &'a dyn AntennaPath,
    pub clock: &'a dyn ClockModel,
    pub atmosphere: AtmosphereModel,
}

impl LineOfSight<'_> {
    /// True GPS time since the start for receiver-clock time `t_rx_s` (solves
    /// `t + dt_rx(t) = t_rx`).
    pub fn gps_time_of(&self, t_rx_s: f64) -> (f64, f64) {
        let mut t = t_rx_s;
        let mut bias = 0.0;
        for _ in 0..3 {
            bias = self.clock.bias_drift(t).0;
            t = t_rx_s - bias;
        }
        (t, bias)
    }

    /// The exact geometry at receiver-clock time `t_rx_s`, the satellite flying its broadcast
    /// orbit and clock.
    pub fn eval(&self, t_rx_s: f64) -> LosSample {
        self.eval_with(t_rx_s, None)
    }

    /// The exact geometry at receiver-clock time `t_rx_s`; with `truth` the satellite flies
    /// the broadcast orbit plus its errors and the delays are the truth atmosphere's.
    pub fn eval_with(&self, t_rx_s: f64, truth: Option<TruthModel<'_>>) -> LosSample {
        let (t_s, rx_clock_s) = self.gps_time_of(t_rx_s);
        let (rx, _) = self.path.position_velocity(t_s);
        let t_rx_gps = self.t0.add_seconds(t_s);
        let offset = |tau: f64| -> Option<OrbitClockOffset> {
            truth.map(|m| {
                let t = t_rx_gps.add_seconds(-tau);
                let (p, v) = self.eph.position_velocity(t);
                m.sat.orbit_clock(t, &p, &v)
            })
        };
        let light = |tau: f64| {
            let (p, v) = self.eph.position_velocity(t_rx_gps.add_seconds(-tau));
            let p = match truth {
                None => p,
                Some(m) => p + m.sat.orbit_clock(t_rx_gps.add_seconds(-tau), &p, &v).ecef_m,
            };
            (rotate_earth(&p, tau), v)
        };
        let mut tau = 0.075;
        let mut sat = light(tau);
        for _ in 0..10 {
            let next = rx.distance_m(&sat.0) / SPEED_OF_LIGHT_M_S;
            let done = (next - tau).abs() < 1e-13;
            tau = next;
            sat = light(tau);
            if done {
                break;
            }
        }
        let (azimuth_rad, elevation_rad) = rx.azimuth_elevation(&sat.0);
        let lla = rx.to_lla();
        let (iono_model_m, tropo_model_m) =
            self.atmosphere
                .slant_delays_m(&lla, azimuth_rad, elevation_rad, t_rx_gps);
        let (iono_m, tropo_m) = match truth.and_then(|m| m.atmosphere) {
            None => (iono_model_m, tropo_model_m),
            Some(a) => (
                a.iono_m(&lla, azimuth_rad, elevation_rad, t_rx_gps),
                a.tropo_m(&lla, elevation_rad, t_rx_gps),
            ),
        };
        // Transmission is earlier by the atmospheric delay as well: one more light-time step.
        let mut range_m = rx.distance_m(&sat.0);
        if iono_m + tropo_m != 0.0 {
            for _ in 0..2 {
                tau = (range_m + iono_m + tropo_m) / SPEED_OF_LIGHT_M_S;
                sat = light(tau);
                range_m = rx.distance_m(&sat.0);
            }
        } else {
            tau = range_m / SPEED_OF_LIGHT_M_S;
        }
        let t_tx = t_rx_gps.add_seconds(-tau);
        let off = offset(tau);
        let sat_clock_error_m = off.map_or(0.0, |o| o.clock_m);
        let (broadcast_clock_s, _) = self.eph.clock(t_tx);
        let sat_clock_s = if off.is_some() {
            broadcast_clock_s + sat_clock_error_m / SPEED_OF_LIGHT_M_S
        } else {
            broadcast_clock_s
        };
        let los_unit = (sat.0 - rx).xyz / range_m;
        let orbit_los_m = off.map_or(0.0, |o| los_unit.dot(&o.ecef_m.xyz));
        let clocks_m = SPEED_OF_LIGHT_M_S * (rx_clock_s - sat_clock_s);
        LosSample {
            t_rx_s,
            t_gps_s: t_s,
            t_tx,
            range_m,
            pseudorange_m: range_m + clocks_m + iono_m + tropo_m,
            phase_range_m: range_m + clocks_m - iono_m + tropo_m,
            iono_m,
            tropo_m,
            sat_clock_s,
            rx_clock_s,
            elevation_rad,
            azimuth_rad,
            sat_position: sat.0,
            sat_velocity_m_s: sat.1,
            rx_position: rx,
            orbit_rac_m: off.map_or([0.0; 3], |o| [o.radial_m, o.along_m, o.cross_m]),
            orbit_los_m,
            sat_clock_error_m,
            iono_model_m,
            tropo_model_m,
        }
    }
}

/// Pseudorange and carrier-phase range of one satellite on a uniform receiver-time grid,
/// interpolated by cubic Lagrange polynomials (four nearest grid points).
#[derive(Debug, Clone)]
pub struct SatTrack {
    /// Receiver time of grid point 0, s (one step before the start).
    t_first_s: f64,
    step_s: f64,
    pseudorange_m: Vec<f64>,
    phase_range_m: Vec<f64>,
    elevation_rad: Vec<f64>,
}

impl SatTrack {
    /// Evaluate `los` exactly every `step_s` from one step before 0 to two steps after
    /// `duration_s` (in parallel).
    pub fn build(los: &LineOfSight<'_>, duration_s: f64, step_s: f64) -> SatTrack {
        SatTrack::build_with(los, None, duration_s, step_s)
    }

    /// [`SatTrack::build`] with the truth of `[errors]` ([`LineOfSight::eval_with`]).
    pub fn build_with(
        los: &LineOfSight<'_>,
        truth: Option<TruthModel<'_>>,
        duration_s: f64,
        step_s: f64,
    ) -> SatTrack {
        let n = (duration_s / step_s).ceil() as usize + 4;
        let t_first_s = -step_s;
        let samples: Vec<LosSample> = (0..n)
            .into_par_iter()
            .map(|k| los.eval_with(t_first_s + k as f64 * step_s, truth))
            .collect();
        SatTrack {
            t_first_s,
            step_s,
            pseudorange_m: samples.iter().map(|s| s.pseudorange_m).collect(),
            phase_range_m: samples.iter().map(|s| s.phase_range_m).collect(),
            elevation_rad: samples.iter().map(|s| s.elevation_rad).collect(),
        }
    }

    /// Index of the first of the four points and the Lagrange weights at `t_rx_s`.
    #[inline]
    fn weights(&self, t_rx_s: f64) -> (usize, [f64; 4]) {
        let x = (t_rx_s - self.t_first_s) / self.step_s;
        let last = self.pseudorange_m.len() - 3;
        let k = (x.floor() as isize).clamp(1, last as isize - 1) as usize;
        // Local coordinate u in [0, 1) between points k and k+1; nodes at -1, 0, 1, 2.
        let u = x - k as f64;
        let w = [
            -u * (u - 1.0) * (u - 2.0) / 6.0,
            (u + 1.0) * (u - 1.0) * (u - 2.0) / 2.0,
            -(u + 1.0) * u * (u - 2.0) / 2.0,
            (u + 1.0) * u * (u - 1.0) / 6.0,
        ];
        (k - 1, w)
    }

    #[inline]
    fn interp(v: &[f64], i: usize, w: &[f64; 4]) -> f64 {
        w[0] * v[i] + w[1] * v[i + 1] + w[2] * v[i + 2] + w[3] * v[i + 3]
    }

    /// Interpolated (pseudorange m, carrier-phase range m) at receiver time `t_rx_s`.
    #[inline]
    pub fn ranges_m(&self, t_rx_s: f64) -> (f64, f64) {
        let (i, w) = self.weights(t_rx_s);
        (
            Self::interp(&self.pseudorange_m, i, &w),
            Self::interp(&self.phase_range_m, i, &w),
        )
    }

    /// Interpolated elevation, rad.
    pub fn elevation_rad(&self, t_rx_s: f64) -> f64 {
        let (i, w) = self.weights(t_rx_s);
        Self::interp(&self.elevation_rad, i, &w)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frames::Lla;
    use crate::signal::{CA_CHIP_RATE_HZ, L1_WAVELENGTH_M};
    use crate::sim::constellation::nominal_ephemerides;

    /// Interpolation budget of issue 3: code < 0.001 chip, carrier < 0.01 cycle.
    const MAX_CODE_ERROR_CHIPS: f64 = 0.001;
    const MAX_CARRIER_ERROR_CYCLES: f64 = 0.01;

    /// A path with 40 g/s jerk switching sign every 0.37 s (a harsher case than any shipped
    /// scenario: jerk steps inside grid intervals), plus 5 g of acceleration.
    struct Jerky(Position<Ecef>);
    impl AntennaPath for Jerky {
        fn position_velocity(&self, t: f64) -> (Position<Ecef>, Vector<Ecef>) {
            let j = 40.0 * 9.80665;
            let period = 0.37;
            // Piecewise constant jerk +j, -j, ... integrated exactly interval by interval.
            let (mut p, mut v, mut a) = (0.0, 0.0, 49.0);
            let mut t0 = 0.0;
            let mut sign = 1.0;
            loop {
                let dt = (t - t0).min(period);
                let jk = sign * j;
                let pe = p + v * dt + a * dt * dt / 2.0 + jk * dt.powi(3) / 6.0;
                let ve = v + a * dt + jk * dt * dt / 2.0;
                let ae = a + jk * dt;
                if t - t0 <= period {
                    let dir = Vector::<Ecef>::new(0.6, 0.8, 0.0);
                    return (self.0 + dir * pe, dir * ve);
                }
                (p, v, a) = (pe, ve, ae);
                t0 += period;
                sign = -sign;
            }
        }
    }

    #[test]
    fn interpolation_error_is_small() {
        let t0 = GpsTime::new(2190, 518_400.0);
        let ephs = nominal_ephemerides(t0);
        let rx = Lla::from_deg(45.0, 10.0, 200.0).to_ecef();
        let path = Jerky(rx);
        let clock = LinearClock {
            bias_s: 1e-4,
            drift_s_s: 2e-7,
        };
        let atmosphere = AtmosphereModel {
            iono: Some(crate::sim::constellation::NOMINAL_IONO),
            tropo: crate::atmosphere::TropoModel::Saastamoinen,
            tropo_mapping: crate::atmosphere::TropoMapping::BlackEisner,
        };
        for eph in ephs.iter().take(6) {
            let los = LineOfSight {
                eph: *eph,
                t0,
                path: &path,
                clock: &clock,
                atmosphere,
            };
            let track = SatTrack::build(&los, 2.0, GRID_STEP_S);
            let mut max_code = 0.0f64;
            let mut max_carrier = 0.0f64;
            for k in 0..1000 {
                let t = k as f64 * 0.001_937;
                let exact = los.eval(t);
                let (p, phi) = track.ranges_m(t);
                max_code = max_code.max((p - exact.pseudorange_m).abs());
                max_carrier = max_carrier.max((phi - exact.phase_range_m).abs());
            }
            let code_chips = max_code / SPEED_OF_LIGHT_M_S * CA_CHIP_RATE_HZ;
            let carrier_cycles = max_carrier / L1_WAVELENGTH_M;
            assert!(
                code_chips < MAX_CODE_ERROR_CHIPS,
                "{}: {code_chips}",
                eph.prn
            );
            assert!(
                carrier_cycles < MAX_CARRIER_ERROR_CYCLES,
                "{}: {carrier_cycles}",
                eph.prn
            );
        }
    }

    #[test]
    fn light_time_closes_and_pseudorange_adds_up() {
        let t0 = GpsTime::new(2190, 518_400.0);
        let eph = nominal_ephemerides(t0)[3];
        let rx = Lla::from_deg(45.0, 10.0, 200.0).to_ecef();
        let path = StaticAntenna(rx);
        let clock = LinearClock {
            bias_s: 3e-4,
            drift_s_s: 0.0,
        };
        let los = LineOfSight {
            eph,
            t0,
            path: &path,
            clock: &clock,
            atmosphere: AtmosphereModel::NONE,
        };
        let s = los.eval(0.5);
        // Reception at true time t0 + 0.5 - bias; transmit time closes the light-time equation.
        let t_rx_gps = t0.add_seconds(0.5 - 3e-4);
        let tau = t_rx_gps.seconds_since(s.t_tx);
        // GpsTime holds the time of week in f64: about 1e-10 s (3 cm) resolution.
        assert!((tau * SPEED_OF_LIGHT_M_S - s.range_m).abs() < 0.05);
        let (p, _) = eph.position_velocity(s.t_tx);
        let sagnac = rotate_earth(&p, tau);
        assert!((rx.distance_m(&sagnac) - s.range_m).abs() < 1e-6);
        let expected = s.range_m + SPEED_OF_LIGHT_M_S * (3e-4 - eph.clock(s.t_tx).0);
        assert!((s.pseudorange_m - expected).abs() < 1e-6);
    }
}
