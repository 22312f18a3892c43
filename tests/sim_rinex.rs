//! The simulator's truth geometry against an independent oracle: RTKLIB satellite states from
//! the real broadcast file brdc0010.22n (`../shared/testdata/orbits/satpos_brdc0010_rtklib.json`).
//!
//! For each oracle epoch a RINEX-constellation scenario starts so that the signals leave the
//! satellites within a few ms of that epoch. The oracle state is carried from its epoch to the
//! truth file's transmit time by a second-order Taylor step (ECEF gravity, Coriolis and
//! centrifugal acceleration; the third-order term over < 50 ms is below 1e-8 m), rotated into
//! the frame of reception, and the range and pseudorange are formed independently:
//! `rho = |r_rx - R3(omega tau) r_sv|`, `P = rho + c (dt_rx - dt_sv)` with
//! `dt_sv = clock_bias + drift dt - TGD` (the oracle's clock has no TGD) and an ideal receiver
//! clock (bias 0, no noise), ionosphere and troposphere off.

use gnssrx::frames::{Ecef, Position, GM_EARTH_M3_S2, OMEGA_EARTH_RAD_S};
use gnssrx::signal::Prn;
use gnssrx::sim::clock::ClockConfig;
use gnssrx::sim::run::simulate_to_memory;
use gnssrx::sim::scenario::{ConstellationSource, NavDataMode, Scenario};
use gnssrx::testkit::{rtklib_orbit_oracle, OrbitOracle};
use gnssrx::time::GpsTime;
use gnssrx::units::SPEED_OF_LIGHT_M_S;
use nalgebra::Vector3;

/// Satellite position budget against the oracle, m ("a few mm").
const MAX_SAT_POSITION_ERR_M: f64 = 0.005;
/// Pseudorange budget against the independent computation, m.
const MAX_PSEUDORANGE_ERR_M: f64 = 0.005;
/// Satellite clock budget, s.
const MAX_SAT_CLOCK_ERR_S: f64 = 1e-11;

#[test]
fn truth_geometry_matches_rtklib_states() {
    let Some(OrbitOracle {
        nav_path,
        store,
        states,
    }) = rtklib_orbit_oracle()
    else {
        return;
    };
    let mut epochs: Vec<(i64, f64)> = states
        .iter()
        .map(|s| (s["week"].as_i64().unwrap(), s["tow_s"].as_f64().unwrap()))
        .collect();
    epochs.sort_by(|a, b| a.partial_cmp(b).unwrap());
    epochs.dedup();
    let (mut max_pos, mut max_pr, mut max_clk) = (0.0f64, 0.0f64, 0.0f64);
    let mut checked = 0;
    for (week, tow) in epochs {
        let here: Vec<&serde_json::Value> = states
            .iter()
            .filter(|s| s["week"].as_i64() == Some(week) && s["tow_s"].as_f64() == Some(tow))
            .collect();
        let prns: Vec<u8> = here
            .iter()
            .map(|s| s["prn"].as_u64().unwrap() as u8)
            .collect();
        let mut sc = Scenario::default_static();
        sc.duration_s = 0.02;
        sc.nav_data = NavDataMode::Pilot;
        sc.start.week = Some(week as i32);
        // Receive about one light time after the oracle epoch.
        sc.start.tow_s = Some(tow + 0.075);
        sc.constellation.source = ConstellationSource::Rinex;
        sc.constellation.rinex = Some(nav_path.clone());
        sc.satellites.prns = Some(prns.clone());
        sc.satellites.elevation_mask_deg = -90.0;
        sc.atmosphere.iono = false;
        sc.atmosphere.tropo = false;
        sc.truth.satellite_rate_hz = 100.0;
        sc.receiver[0].clock = ClockConfig::noiseless(0.0, 0.0);
        let (_, truth) = simulate_to_memory(&sc).unwrap();
        let rx = truth.receivers[0].1[0].position;
        let t_rx = GpsTime::new(week as i32, tow + 0.075);
        for s in here {
            let prn = Prn(s["prn"].as_u64().unwrap() as u8);
            let row = truth.antennas[0]
                .rows_of(prn)
                .find(|r| r.t_rx_s == 0.0)
                .expect("truth row at t = 0");
            let v3 = |k: &str| -> Vector3<f64> {
                let a = s[k].as_array().unwrap();
                Vector3::new(
                    a[0].as_f64().unwrap(),
                    a[1].as_f64().unwrap(),
                    a[2].as_f64().unwrap(),
                )
            };
            let (p0, v0) = (v3("ecef_m"), v3("vel_m_s"));
            let dt = row.t_tx.seconds_since(GpsTime::new(week as i32, tow));
            assert!(
                dt.abs() < 0.05,
                "{prn}: transmit {dt} s from the oracle epoch"
            );
            let w = Vector3::new(0.0, 0.0, OMEGA_EARTH_RAD_S);
            let acc = -GM_EARTH_M3_S2 * p0 / p0.norm().powi(3)
                - 2.0 * w.cross(&v0)
                - w.cross(&w.cross(&p0));
            let p_tx = p0 + v0 * dt + acc * (dt * dt / 2.0);
            // Into the frame of reception: rotate by the Earth's turn during the flight.
            let tau = t_rx.seconds_since(row.t_tx);
            let (sn, cs) = (OMEGA_EARTH_RAD_S * tau).sin_cos();
            let p_rot = Vector3::new(
                cs * p_tx.x + sn * p_tx.y,
                -sn * p_tx.x + cs * p_tx.y,
                p_tx.z,
            );
            let pos_err = (row.sat_position.xyz_m - p_rot).norm();
            let eph = store.best(prn, row.t_tx).unwrap();
            let clk = s["clock_bias_s"].as_f64().unwrap()
                + s["clock_drift_s_s"].as_f64().unwrap() * dt
                - eph.tgd_s;
            let rho = (rx.xyz_m - p_rot).norm();
            let pr = rho - SPEED_OF_LIGHT_M_S * clk;
            let pr_err = row.pseudorange_m - pr;
            let clk_err = row.sat_clock_s - clk;
            let _: Position<Ecef> = row.sat_position;
            eprintln!(
                "{prn} tow {tow}: position {pos_err:.2e} m, pseudorange {pr_err:.2e} m, clock {clk_err:.2e} s"
            );
            max_pos = max_pos.max(pos_err);
            max_pr = max_pr.max(pr_err.abs());
            max_clk = max_clk.max(clk_err.abs());
            checked += 1;
        }
    }
    assert_eq!(checked, 18);
    assert!(max_pos < MAX_SAT_POSITION_ERR_M, "position {max_pos} m");
    assert!(max_pr < MAX_PSEUDORANGE_ERR_M, "pseudorange {max_pr} m");
    assert!(max_clk < MAX_SAT_CLOCK_ERR_S, "clock {max_clk} s");
}
