//! The measurement model (`pvt::model`) against an independent computation: the simulator's
//! light-time geometry (`sim::geometry::LineOfSight`, its own iteration, clocks and time
//! bookkeeping). For a static receiver the predicted pseudorange (by light time from the true
//! receive time, and from the simulator's pseudorange as a measurement) must agree with the
//! simulator's within a millimetre, with and without the atmosphere; for a moving receiver with
//! a drifting clock the predicted range rate must agree with central differences of the
//! model's own predicted pseudoranges and of the simulator's; the design rows must be the
//! numerical partial derivatives.

use gnssrx::atmosphere::{AtmosphereModel, TropoMapping, TropoModel};
use gnssrx::frames::{rotate_earth, Ecef, Lla, Position, Vector, OMEGA_EARTH_RAD_S};
use gnssrx::navdata::{EphemerisStore, SatState};
use gnssrx::pvt::model::{
    predict_pseudorange, predict_range_rate, sat_geometry, transmit_state_by_light_time,
    transmit_state_from_pseudorange, ReceiverPoint,
};
use gnssrx::sim::constellation::{nominal_ephemerides, NOMINAL_IONO};
use gnssrx::sim::geometry::{AntennaPath, LineOfSight, LinearClock, StaticAntenna};
use gnssrx::time::GpsTime;
use gnssrx::units::SPEED_OF_LIGHT_M_S;
use nalgebra::Vector3;

/// Issue 12: the predicted range within a millimetre of the simulator's geometry.
const MAX_RANGE_ERROR_M: f64 = 1e-3;
/// Transmit times within 1 ns (f64 time of week resolves 0.1 ns; the atmospheric delay that
/// the model's light time leaves out is < 0.1 us, so the light-time case gets 0.1 us).
const MAX_TX_TIME_ERROR_FROM_PR_S: f64 = 1e-9;
const MAX_TX_TIME_ERROR_LIGHT_TIME_S: f64 = 1e-7;
/// The exact range rate (written out in the test) against central differences over +-0.5 s of
/// the model's and the simulator's pseudoranges, m/s: the rounding of 2e7 m ranges and the
/// third derivative of the range keep the difference below 1e-5 m/s.
const MAX_FD_ERROR_M_S: f64 = 1e-4;
/// The model's range rate (the formula `solve_velocity` has used: it adds the Sagnac rate to
/// already rotated vectors and leaves out the light-time rate, see `predict_range_rate`)
/// against the same differences, m/s (the two effects: up to ~6 and ~3 mm/s). Leaving out the velocity, the clock drift or the
/// satellite motion costs metres per second.
const MAX_MODEL_RATE_ERROR_M_S: f64 = 1e-2;
const FD_HALF_STEP_S: f64 = 0.5;
/// Satellites below this elevation are not checked, deg.
const MIN_ELEVATION_DEG: f64 = 5.0;

fn t0() -> GpsTime {
    GpsTime::new(2190, 518_760.0)
}

fn rx_site() -> Position<Ecef> {
    Lla::from_deg(35.681, 139.767, 40.0).to_ecef()
}

fn store() -> (EphemerisStore, Vec<gnssrx::navdata::Ephemeris>) {
    let ephs = nominal_ephemerides(t0());
    let mut store = EphemerisStore::new();
    for e in &ephs {
        store.insert(*e);
    }
    (store, ephs)
}

fn full_atmosphere() -> AtmosphereModel {
    AtmosphereModel {
        iono: Some(NOMINAL_IONO),
        tropo: TropoModel::Saastamoinen,
        tropo_mapping: TropoMapping::BlackEisner,
    }
}

#[test]
fn predicted_pseudorange_matches_simulator_geometry() {
    let (store, ephs) = store();
    let rx = rx_site();
    let path = StaticAntenna(rx);
    let clock = LinearClock {
        bias_s: 3.0e-4,
        drift_s_s: 1.0e-7,
    };
    let point = ReceiverPoint::new(rx);
    let mut checked = 0;
    let (mut worst_lt, mut worst_pr, mut worst_tx) = (0.0f64, 0.0f64, 0.0f64);
    for atmosphere in [AtmosphereModel::NONE, full_atmosphere()] {
        for eph in &ephs {
            let los = LineOfSight {
                eph: *eph,
                t0: t0(),
                path: &path,
                clock: &clock,
                atmosphere,
            };
            for t_rx_s in [0.0, 0.37, 2.5] {
                let s = los.eval(t_rx_s);
                if s.elevation_rad < MIN_ELEVATION_DEG.to_radians() {
                    continue;
                }
                let t_receive = t0().add_seconds(s.t_gps_s);
                let clock_bias_m = SPEED_OF_LIGHT_M_S * s.rx_clock_s;
                // No pseudorange: light-time iteration from the receiver position.
                let (t_tx, state) =
                    transmit_state_by_light_time(&store, eph.prn, t_receive, &rx).unwrap();
                let dt = t_tx.seconds_since(s.t_tx).abs();
                assert!(dt < MAX_TX_TIME_ERROR_LIGHT_TIME_S, "{} {dt} s", eph.prn);
                let p = predict_pseudorange(&state, &point, clock_bias_m, &atmosphere, t_receive);
                let e_lt = (p.pseudorange_m - s.pseudorange_m).abs();
                assert!(e_lt < MAX_RANGE_ERROR_M, "{} light time: {e_lt} m", eph.prn);
                assert!((p.iono_m - s.iono_m).abs() < 1e-6, "{}", eph.prn);
                assert!((p.tropo_m - s.tropo_m).abs() < 1e-6, "{}", eph.prn);
                // The simulator's pseudorange as the measurement: the least-squares path.
                let t_tag = t0().add_seconds(t_rx_s);
                let (t_tx2, state2) =
                    transmit_state_from_pseudorange(&store, eph.prn, t_tag, s.pseudorange_m)
                        .unwrap();
                let dt2 = t_tx2.seconds_since(s.t_tx).abs();
                assert!(dt2 < MAX_TX_TIME_ERROR_FROM_PR_S, "{} {dt2} s", eph.prn);
                let p2 = predict_pseudorange(&state2, &point, clock_bias_m, &atmosphere, t_receive);
                let e_pr = (p2.pseudorange_m - s.pseudorange_m).abs();
                assert!(
                    e_pr < MAX_RANGE_ERROR_M,
                    "{} from pseudorange: {e_pr} m",
                    eph.prn
                );
                let e_el = (p2.geometry.elevation_rad - s.elevation_rad).abs();
                assert!(e_el < 1e-9, "{} elevation {e_el} rad", eph.prn);
                worst_lt = worst_lt.max(e_lt);
                worst_pr = worst_pr.max(e_pr);
                worst_tx = worst_tx.max(dt2);
                checked += 1;
            }
        }
    }
    eprintln!(
        "{checked} predictions: max |model - sim| {:.3} mm (light time), {:.3} mm (from the \
         pseudorange); transmit time {:.2e} s",
        worst_lt * 1e3,
        worst_pr * 1e3,
        worst_tx
    );
    assert!(
        checked >= 30,
        "only {checked} satellite epochs above the mask"
    );
}

/// A receiver at constant ECEF velocity.
struct Moving {
    p0: Position<Ecef>,
    v: Vector<Ecef>,
}

impl AntennaPath for Moving {
    fn position_velocity(&self, t_s: f64) -> (Position<Ecef>, Vector<Ecef>) {
        (self.p0 + self.v * t_s, self.v)
    }
}

#[test]
fn predicted_range_rate_matches_finite_differences() {
    let (store, ephs) = store();
    let moving = Moving {
        p0: rx_site(),
        v: Vector::new(20.0, -15.0, 8.0),
    };
    let clock = LinearClock {
        bias_s: 1.0e-4,
        drift_s_s: 2.0e-7,
    };
    let drift_m_s = SPEED_OF_LIGHT_M_S * clock.drift_s_s;
    let atmosphere = AtmosphereModel::NONE;
    // The model's pseudorange at true time t (s from t0), as a filter would predict it.
    let model_pr = |prn, t: f64| {
        let (p, _) = moving.position_velocity(t);
        let t_receive = t0().add_seconds(t);
        let (_, state) = transmit_state_by_light_time(&store, prn, t_receive, &p).unwrap();
        let bias_m = SPEED_OF_LIGHT_M_S * (clock.bias_s + clock.drift_s_s * t);
        predict_pseudorange(
            &state,
            &ReceiverPoint::new(p),
            bias_m,
            &atmosphere,
            t_receive,
        )
        .pseudorange_m
    };
    let (mut worst_model, mut worst_fd, mut checked) = (0.0f64, 0.0f64, 0);
    for eph in &ephs {
        let los = LineOfSight {
            eph: *eph,
            t0: t0(),
            path: &moving,
            clock: &clock,
            atmosphere,
        };
        let t_rx_s = 1.0;
        let s = los.eval(t_rx_s);
        if s.elevation_rad < MIN_ELEVATION_DEG.to_radians() {
            continue;
        }
        let t = s.t_gps_s;
        let (p, v) = moving.position_velocity(t);
        let (_, state) =
            transmit_state_by_light_time(&store, eph.prn, t0().add_seconds(t), &p).unwrap();
        let geometry = sat_geometry(&state, &ReceiverPoint::new(p));
        let rate = predict_range_rate(&state, &geometry, &p, &v, drift_m_s);
        // The exact derivative of |R3(omega tau) r_sv(t - tau) - r_rx(t)| + clocks, written
        // out independently: the satellite velocity rotated into the frame of reception and
        // scaled by 1 - d(tau)/dt, plus the rate of the rotation itself, no further Sagnac term.
        let w = OMEGA_EARTH_RAD_S;
        let rs = geometry.sat_position.xyz_m;
        let vs = rotate_earth(
            &Position::from_vec(state.velocity_m_s.xyz),
            geometry.light_time_s,
        )
        .xyz_m;
        let e = geometry.los;
        let tau_dot = (rate.range_rate_m_s - drift_m_s) / SPEED_OF_LIGHT_M_S;
        let exact = e.dot(&(vs * (1.0 - tau_dot) - v.xyz))
            + w * tau_dot * e.dot(&Vector3::new(rs.y, -rs.x, 0.0))
            + drift_m_s
            - SPEED_OF_LIGHT_M_S * state.clock_drift_s_s;
        // The exact rate against the model's own pseudoranges (d/d true time) ...
        let h = FD_HALF_STEP_S;
        let fd_model = (model_pr(eph.prn, t + h) - model_pr(eph.prn, t - h)) / (2.0 * h);
        let e_fd = (exact - fd_model).abs();
        assert!(e_fd < MAX_FD_ERROR_M_S, "{}: {e_fd} m/s", eph.prn);
        // ... and against the simulator's (d/d receiver time = d/dt / (1 + drift)).
        let fd_sim =
            (los.eval(t_rx_s + h).pseudorange_m - los.eval(t_rx_s - h).pseudorange_m) / (2.0 * h);
        let e_sim = (exact / (1.0 + clock.drift_s_s) - fd_sim).abs();
        assert!(e_sim < MAX_FD_ERROR_M_S, "{}: {e_sim} m/s", eph.prn);
        // The model (solve_velocity's formula) within its documented approximation.
        let e_model = (rate.range_rate_m_s - fd_model).abs();
        assert!(
            e_model < MAX_MODEL_RATE_ERROR_M_S,
            "{}: model {e_model} m/s",
            eph.prn
        );
        worst_fd = worst_fd.max(e_fd).max(e_sim);
        let doppler = -rate.range_rate_m_s / gnssrx::signal::L1_WAVELENGTH_M;
        assert_eq!(rate.doppler_hz, doppler);
        worst_model = worst_model.max(e_model);
        checked += 1;
    }
    eprintln!(
        "{checked} satellites: max |exact rate - finite difference| {:.2e} m/s (model's and \
         simulator's pseudoranges); max |model rate - finite difference| {:.2e} m/s",
        worst_fd, worst_model
    );
    assert!(checked >= 6, "only {checked} satellites above the mask");
}

#[test]
fn design_rows_are_the_partial_derivatives() {
    let (store, ephs) = store();
    let rx = rx_site();
    let atmosphere = AtmosphereModel::NONE;
    let t = t0();
    let v = Vector::<Ecef>::new(10.0, 5.0, -3.0);
    for eph in ephs.iter().take(8) {
        let (_, state): (_, SatState) =
            transmit_state_by_light_time(&store, eph.prn, t, &rx).unwrap();
        let p = predict_pseudorange(&state, &ReceiverPoint::new(rx), 100.0, &atmosphere, t);
        let h = p.h_row();
        let geometry = p.geometry;
        let rate = predict_range_rate(&state, &geometry, &rx, &v, 3.0);
        let step_m = 1.0;
        for (axis, (h_pos, h_vel)) in h.iter().zip(&rate.h_row).take(3).enumerate() {
            let mut d = Vector::<Ecef>::zero();
            d.xyz[axis] = step_m;
            let pr = |q: Position<Ecef>| {
                predict_pseudorange(&state, &ReceiverPoint::new(q), 100.0, &atmosphere, t)
                    .pseudorange_m
            };
            let num = (pr(rx + d) - pr(rx - d)) / (2.0 * step_m);
            assert!((num - h_pos).abs() < 1e-6, "{} axis {axis}", eph.prn);
            let rr = |w: Vector<Ecef>| {
                predict_range_rate(&state, &geometry, &rx, &w, 3.0).range_rate_m_s
            };
            let num_v = (rr(v + d) - rr(v - d)) / (2.0 * step_m);
            // The Sagnac rate adds omega_e |r_sv| / c < 1e-5 to the velocity partials.
            assert!((num_v - h_vel).abs() < 1e-5, "{} axis {axis}", eph.prn);
        }
        let clock = predict_pseudorange(&state, &ReceiverPoint::new(rx), 101.0, &atmosphere, t);
        assert!((clock.pseudorange_m - p.pseudorange_m - h[3]).abs() < 1e-6);
        let drift = predict_range_rate(&state, &geometry, &rx, &v, 4.0).range_rate_m_s;
        assert!((drift - rate.range_rate_m_s - rate.h_row[3]).abs() < 1e-9);
    }
}
