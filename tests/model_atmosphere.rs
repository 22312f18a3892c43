//! One atmosphere for the simulator and the solver: the simulator's slant delays are, to the
//! bit, the `atmosphere` room's functions at the simulated geometry, and the least squares on
//! the simulator's exact pseudoranges (Klobuchar and Saastamoinen applied and corrected, a
//! receiver clock bias of 90 km) lands within a centimetre of the antenna, which a difference
//! of mapping function or of ionosphere model between the two would move by decimetres.

use gnssrx::atmosphere::{iono_delay_m, tropo_delay_m, AtmosphereModel, TropoMapping, TropoModel};
use gnssrx::frames::Lla;
use gnssrx::navdata::EphemerisStore;
use gnssrx::observables::{ObservationEpoch, SatObservation};
use gnssrx::pvt::{solve_epoch, PvtConfig};
use gnssrx::sim::constellation::{nominal_ephemerides, NOMINAL_IONO};
use gnssrx::sim::geometry::{LineOfSight, LinearClock, StaticAntenna};
use gnssrx::time::GpsTime;

/// Exact simulated pseudoranges solved with the same models: the fix within 1 cm.
const MAX_POSITION_ERROR_M: f64 = 0.01;
const RX_CLOCK_BIAS_S: f64 = 3.0e-4;

fn atmosphere() -> AtmosphereModel {
    AtmosphereModel {
        iono: Some(NOMINAL_IONO),
        tropo: TropoModel::Saastamoinen,
        tropo_mapping: TropoMapping::BlackEisner,
    }
}

#[test]
fn simulator_and_solver_share_the_atmosphere() {
    let t0 = GpsTime::new(2190, 518_760.0);
    let ephs = nominal_ephemerides(t0);
    let rx = Lla::from_deg(35.681, 139.767, 40.0).to_ecef();
    // The geodetic point the simulator computes from the antenna's ECEF position.
    let lla = rx.to_lla();
    let path = StaticAntenna(rx);
    let clock = LinearClock {
        bias_s: RX_CLOCK_BIAS_S,
        drift_s_s: 0.0,
    };
    let t_rx_s = 0.5;
    let mut sats = Vec::new();
    let mut store = EphemerisStore::new();
    for eph in &ephs {
        store.insert(*eph);
        let los = LineOfSight {
            eph: *eph,
            t0,
            path: &path,
            clock: &clock,
            atmosphere: atmosphere(),
        };
        let s = los.eval(t_rx_s);
        if s.elevation_rad < 10f64.to_radians() {
            continue;
        }
        let t = t0.add_seconds(s.t_gps_s);
        let (iono, tropo) = atmosphere().slant_delays_m(&lla, s.azimuth_rad, s.elevation_rad, t);
        assert_eq!(s.iono_m.to_bits(), iono.to_bits(), "{} ionosphere", eph.prn);
        assert_eq!(
            s.tropo_m.to_bits(),
            tropo.to_bits(),
            "{} troposphere",
            eph.prn
        );
        let klobuchar = iono_delay_m(Some(&NOMINAL_IONO), &lla, s.azimuth_rad, s.elevation_rad, t);
        let saas = tropo_delay_m(
            TropoModel::Saastamoinen,
            TropoMapping::BlackEisner,
            &lla,
            s.elevation_rad,
        );
        assert_eq!((iono, tropo), (klobuchar, saas));
        assert!((1.0..40.0).contains(&iono), "{} iono {iono} m", eph.prn);
        assert!((2.3..15.0).contains(&tropo), "{} tropo {tropo} m", eph.prn);
        sats.push(SatObservation {
            prn: eph.prn,
            pseudorange_m: s.pseudorange_m,
            carrier_phase_cycles: None,
            doppler_hz: None,
            cn0_dbhz: Some(45.0),
            lli: 0,
        });
    }
    assert!(sats.len() >= 6, "{} satellites", sats.len());
    let epoch = ObservationEpoch {
        t_rx: t0.add_seconds(t_rx_s),
        sample: None,
        sats,
    };
    let cfg = PvtConfig::default();
    let sol = solve_epoch(&cfg, &epoch, &store, Some(&NOMINAL_IONO), None).unwrap();
    let err = (sol.position - rx).norm();
    eprintln!(
        "{} satellites: fix {:.2} mm from the antenna, clock {:.3} m from truth",
        sol.sats_used.len(),
        err * 1e3,
        sol.clock_bias_m - RX_CLOCK_BIAS_S * gnssrx::units::SPEED_OF_LIGHT_M_S
    );
    assert!(err < MAX_POSITION_ERROR_M, "fix {err} m from the antenna");
    // The solver's corrections are the same functions at its own solution.
    for r in sol.residuals.iter().filter(|r| r.used) {
        let el = r.elevation_deg.to_radians();
        let tropo = tropo_delay_m(
            TropoModel::Saastamoinen,
            TropoMapping::BlackEisner,
            &sol.position.to_lla(),
            el,
        );
        assert!((r.tropo_m - tropo).abs() < 1e-6, "{}", r.prn);
    }
}
