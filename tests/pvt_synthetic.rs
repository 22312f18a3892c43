//! The solver on synthetic geometry: a 24-satellite constellation of broadcast ephemerides
//! built here, exact pseudoranges and Dopplers computed by an independent forward model
//! (light-time iteration in the ECEF frame of the receive time, numerical range rates), and
//! the fixes compared with the truth.

use gnssrx::frames::{rotate_earth, Ecef, Lla, Position, Vector};
use gnssrx::navdata::{Ephemeris, EphemerisStore, IonoParams};
use gnssrx::observables::{ObservationEpoch, SatObservation};
use gnssrx::pvt::bancroft::bancroft;
use gnssrx::pvt::corrections::{iono_delay_m, tropo_delay_m};
use gnssrx::pvt::{
    solve_epoch, ErrorModel, NoFix, PvtConfig, PvtSolver, RaimStatus, TropoMapping, TropoModel,
};
use gnssrx::signal::{Prn, L1_WAVELENGTH_M};
use gnssrx::time::GpsTime;
use gnssrx::units::SPEED_OF_LIGHT_M_S;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

/// Exact data: the fix must match the truth to this (m, m/s).
const MAX_EXACT_POSITION_ERR_M: f64 = 1e-3;
const MAX_EXACT_CLOCK_ERR_M: f64 = 1e-3;
const MAX_EXACT_VELOCITY_ERR_M_S: f64 = 1e-3;
/// The solver's range-rate model omits the light-time rate factor (1 - d tau / dt), about
/// 3e-6 of the satellite speed (~1 cm/s), mostly common to all satellites: it lands in the drift.
const MAX_EXACT_DRIFT_ERR_M_S: f64 = 1e-2;
/// Bancroft (no Earth rotation correction) lands within this of the truth.
const MAX_BANCROFT_ERR_M: f64 = 100.0;
/// With 0.5 m code noise and a 50 m fault excluded, the fix stays within this.
const MAX_NOISY_POSITION_ERR_M: f64 = 5.0;
const SEED: u64 = 0x5EED_0006;

const WEEK: i32 = 2190;
const TOE_S: f64 = 518_400.0;

/// 24 satellites, 6 planes of 4, 55 deg inclination, nearly circular GPS orbits.
fn constellation() -> EphemerisStore {
    let mut store = EphemerisStore::new();
    for plane in 0..6 {
        for slot in 0..4 {
            let prn = Prn((plane * 4 + slot + 1) as u8);
            store.insert(Ephemeris {
                prn,
                week: WEEK,
                toe_s: TOE_S,
                toc_s: TOE_S,
                af0_s: 1e-5 * (prn.0 as f64 - 12.0),
                af1_s_s: 1e-12 * prn.0 as f64,
                af2_s_s2: 0.0,
                tgd_s: -5e-9,
                iode: 1,
                iodc: 1,
                sqrt_a_m: 5153.7,
                e: 0.004 + 0.001 * slot as f64,
                i0_rad: 55f64.to_radians(),
                omega0_rad: (60.0 * plane as f64).to_radians(),
                omega_rad: 0.3,
                m0_rad: (90.0 * slot as f64 + 15.0 * plane as f64).to_radians(),
                delta_n_rad_s: 4e-9,
                omega_dot_rad_s: -8e-9,
                idot_rad_s: 1e-10,
                cuc_rad: 1e-6,
                cus_rad: 5e-6,
                crc_m: 200.0,
                crs_m: 20.0,
                cic_rad: 1e-7,
                cis_rad: -1e-7,
                health: 0,
                ura_index: 0,
                fit_interval_flag: 0,
            });
        }
    }
    store
}

fn iono() -> IonoParams {
    IonoParams {
        alpha: [0.1211e-07, -0.7451e-08, -0.5960e-07, 0.1192e-06],
        beta: [0.1167e+06, -0.2458e+06, -0.6554e+05, 0.1114e+07],
    }
}

struct Truth {
    position: Position<Ecef>,
    velocity_m_s: Vector<Ecef>,
    clock_m: f64,
    drift_m_s: f64,
}

/// Pseudorange of `eph` seen at true GPS time `t` by a receiver at `truth` moved for `dt` s,
/// with the given atmosphere models (elevation from the true position).
fn pseudorange(
    eph: &Ephemeris,
    truth: &Truth,
    t: GpsTime,
    dt: f64,
    atmo: Option<&IonoParams>,
    tropo: TropoModel,
) -> Option<f64> {
    let t = t.add_seconds(dt);
    let r = truth.position + truth.velocity_m_s * dt;
    let mut tau = 0.07;
    let mut sat = eph.sat_state(t);
    for _ in 0..10 {
        sat = eph.sat_state(t.add_seconds(-tau));
        let rotated = rotate_earth(&sat.position, tau);
        tau = rotated.distance_m(&r) / SPEED_OF_LIGHT_M_S;
    }
    let rotated = rotate_earth(&sat.position, tau);
    let (az, el) = truth.position.azimuth_elevation(&rotated);
    if el < 5f64.to_radians() {
        return None;
    }
    let lla = truth.position.to_lla();
    let i = iono_delay_m(atmo, &lla, az, el, t);
    let tr = tropo_delay_m(tropo, TropoMapping::BlackEisner, &lla, el);
    let clock = truth.clock_m + truth.drift_m_s * dt;
    Some(SPEED_OF_LIGHT_M_S * tau + clock - SPEED_OF_LIGHT_M_S * sat.clock_bias_s + i + tr)
}

/// An epoch of exact observations at true time `t`.
fn observe(
    store: &EphemerisStore,
    truth: &Truth,
    t: GpsTime,
    atmo: Option<&IonoParams>,
    tropo: TropoModel,
) -> ObservationEpoch {
    let mut sats = Vec::new();
    for eph in store.iter() {
        let Some(p) = pseudorange(eph, truth, t, 0.0, atmo, tropo) else {
            continue;
        };
        let h = 1e-3;
        let rate = (pseudorange(eph, truth, t, h, atmo, tropo).unwrap()
            - pseudorange(eph, truth, t, -h, atmo, tropo).unwrap())
            / (2.0 * h);
        sats.push(SatObservation {
            prn: eph.prn,
            pseudorange_m: p,
            carrier_phase_cycles: None,
            doppler_hz: Some(-rate / L1_WAVELENGTH_M),
            cn0_dbhz: Some(45.0),
            lli: 0,
        });
    }
    ObservationEpoch {
        t_rx: t.add_seconds(truth.clock_m / SPEED_OF_LIGHT_M_S),
        sample: None,
        sats,
    }
}

fn truth() -> Truth {
    Truth {
        position: Lla::from_deg(35.71, 139.52, 80.0).to_ecef(),
        velocity_m_s: Vector::new(12.0, -7.0, 3.0),
        clock_m: 3.0e4,
        drift_m_s: 45.0,
    }
}

fn t0() -> GpsTime {
    GpsTime::new(WEEK, TOE_S + 1800.0)
}

fn plain_config() -> PvtConfig {
    PvtConfig {
        elevation_mask_deg: 5.0,
        iono: false,
        tropo: TropoModel::Off,
        ..Default::default()
    }
}

#[test]
fn exact_pseudoranges_give_the_truth() {
    let store = constellation();
    let tr = truth();
    let epoch = observe(&store, &tr, t0(), None, TropoModel::Off);
    assert!(epoch.sats.len() >= 7, "{} visible", epoch.sats.len());
    let s = solve_epoch(&plain_config(), &epoch, &store, None, None).unwrap();
    let err = s.position.distance_m(&tr.position);
    assert!(err < MAX_EXACT_POSITION_ERR_M, "position error {err} m");
    assert!((s.clock_bias_m - tr.clock_m).abs() < MAX_EXACT_CLOCK_ERR_M);
    let v = s.velocity_m_s.unwrap();
    let verr = (v - tr.velocity_m_s).norm();
    assert!(
        verr < MAX_EXACT_VELOCITY_ERR_M_S,
        "velocity error {verr} m/s"
    );
    let drift = s.clock_drift_m_s.unwrap();
    assert!(
        (drift - tr.drift_m_s).abs() < MAX_EXACT_DRIFT_ERR_M_S,
        "drift {drift}"
    );
    assert_eq!(s.raim, RaimStatus::Passed);
    assert!(s.chi2.unwrap() < 1e-6);
    assert_eq!(s.sats_used.len(), epoch.sats.len());
    // Fix time: the receiver tag minus the clock bias is the true time.
    assert!(s.t.seconds_since(t0()).abs() < 1e-11);
    assert!(s.dop.gdop >= s.dop.pdop && s.dop.pdop >= s.dop.hdop && s.dop.gdop < 10.0);
}

#[test]
fn exact_with_atmosphere_corrected() {
    let store = constellation();
    let tr = truth();
    let ip = iono();
    let epoch = observe(&store, &tr, t0(), Some(&ip), TropoModel::Saastamoinen);
    let cfg = PvtConfig {
        elevation_mask_deg: 5.0,
        ..Default::default()
    };
    let s = solve_epoch(&cfg, &epoch, &store, Some(&ip), None).unwrap();
    let err = s.position.distance_m(&tr.position);
    assert!(err < MAX_EXACT_POSITION_ERR_M, "position error {err} m");
    assert!(s
        .residuals
        .iter()
        .all(|r| r.iono_m > 1.0 && r.tropo_m > 2.0));
    // Switched off, the same data is several metres off.
    let off = solve_epoch(&plain_config(), &epoch, &store, None, None).unwrap();
    assert!(off.position.distance_m(&tr.position) > 3.0);
}

#[test]
fn bancroft_start_agrees() {
    let store = constellation();
    let tr = truth();
    let epoch = observe(&store, &tr, t0(), None, TropoModel::Off);
    let mut sats = Vec::new();
    let mut pr = Vec::new();
    for o in &epoch.sats {
        let eph = store.best(o.prn, t0()).unwrap();
        let st = eph.sat_state(
            epoch
                .t_rx
                .add_seconds(-o.pseudorange_m / SPEED_OF_LIGHT_M_S),
        );
        sats.push(st.position);
        pr.push(o.pseudorange_m + SPEED_OF_LIGHT_M_S * st.clock_bias_s);
    }
    let (p, b) = bancroft(&sats, &pr).unwrap();
    assert!(
        p.distance_m(&tr.position) < MAX_BANCROFT_ERR_M,
        "{}",
        p.distance_m(&tr.position)
    );
    assert!((b - tr.clock_m).abs() < MAX_BANCROFT_ERR_M);
    // From Bancroft and from a prior 10 km away, the iteration ends at the same point.
    let a = solve_epoch(&plain_config(), &epoch, &store, None, None).unwrap();
    let prior = Position::from_vec(tr.position.xyz_m + nalgebra::Vector3::new(1e4, -5e3, 2e3));
    let c = solve_epoch(&plain_config(), &epoch, &store, None, Some((prior, 0.0))).unwrap();
    assert!(a.position.distance_m(&c.position) < 1e-4);
}

#[test]
fn raim_excludes_a_50_m_step() {
    let store = constellation();
    let tr = truth();
    let mut rng = ChaCha8Rng::seed_from_u64(SEED);
    let noise = Normal::new(0.0, 0.5).unwrap();
    let cfg = PvtConfig {
        elevation_mask_deg: 5.0,
        iono: false,
        tropo: TropoModel::Saastamoinen,
        ..Default::default()
    };
    let mut solver = PvtSolver::new(cfg, None).unwrap();
    for k in 0..20 {
        let t = t0().add_seconds(k as f64);
        let tr_k = Truth {
            position: tr.position + tr.velocity_m_s * k as f64,
            clock_m: tr.clock_m + tr.drift_m_s * k as f64,
            ..truth()
        };
        let mut epoch = observe(&store, &tr_k, t, None, TropoModel::Saastamoinen);
        for s in &mut epoch.sats {
            s.pseudorange_m += noise.sample(&mut rng);
        }
        let faulty = epoch.sats[2].prn;
        if k >= 10 {
            epoch.sats[2].pseudorange_m += 50.0;
        }
        let s = solver.solve(&epoch, &store).unwrap();
        let err = s.position.distance_m(&tr_k.position);
        assert!(err < MAX_NOISY_POSITION_ERR_M, "epoch {k}: error {err} m");
        if k >= 10 {
            // The step is caught first by the solver's prediction check (issue 20), which
            // keeps the satellite out of the solution; RAIM excludes what gets past it.
            assert!(!s.sats_used.contains(&faulty), "epoch {k}");
            if s.screened_out.iter().any(|o| o.prn == faulty) {
                assert_eq!(s.raim, RaimStatus::Passed, "epoch {k}");
            } else {
                assert_eq!(s.raim, RaimStatus::Excluded { prn: faulty }, "epoch {k}");
                let r = s.residuals.iter().find(|r| r.prn == faulty).unwrap();
                assert!(!r.used && r.residual_m.unwrap() > 30.0);
            }
        } else {
            assert_eq!(s.raim, RaimStatus::Passed, "epoch {k}");
        }
    }
}

#[test]
fn mask_and_too_few_satellites() {
    let store = constellation();
    let tr = truth();
    let mut epoch = observe(&store, &tr, t0(), None, TropoModel::Off);
    let cfg = PvtConfig {
        elevation_mask_deg: 30.0,
        ..plain_config()
    };
    if let Ok(s) = solve_epoch(&cfg, &epoch, &store, None, None) {
        assert!(s
            .residuals
            .iter()
            .filter(|r| r.used)
            .all(|r| r.elevation_deg >= 30.0));
        assert!(s.residuals.iter().any(|r| !r.used));
    }
    epoch.sats.truncate(3);
    assert_eq!(
        solve_epoch(&plain_config(), &epoch, &store, None, None).unwrap_err(),
        NoFix::TooFewSatellites { usable: 3 }
    );
}

#[test]
fn raim_with_five_satellites_detects_but_cannot_exclude() {
    // Atmosphere modelled and corrected, so the a-priori errors are those of corrected data.
    let store = constellation();
    let tr = truth();
    let ip = iono();
    let cfg = PvtConfig {
        elevation_mask_deg: 5.0,
        ..Default::default()
    };
    let mut epoch = observe(&store, &tr, t0(), Some(&ip), TropoModel::Saastamoinen);
    epoch.sats.truncate(5);
    let clean = solve_epoch(&cfg, &epoch, &store, Some(&ip), None).unwrap();
    assert_eq!(clean.raim, RaimStatus::Passed);
    // With one redundant measurement a fault shows in the residuals only in proportion to
    // its satellite's observability; in this geometry the first satellite's 50 m step gives a
    // test statistic about 7 times the threshold, while others stay hidden (high slope).
    epoch.sats[0].pseudorange_m += 50.0;
    let s = solve_epoch(&cfg, &epoch, &store, Some(&ip), None).unwrap();
    assert_eq!(s.raim, RaimStatus::Failed);
    assert!(s.chi2.unwrap() > s.chi2_threshold.unwrap());
}

#[test]
fn raim_on_atmosphere_free_data_with_the_uncorrected_terms_zeroed() {
    // A simulator without atmosphere, corrections off: with the default error model the
    // unmodelled 5 m ionosphere and 3 m troposphere terms would hide a 50 m fault among 5
    // satellites; zeroed, the test sees it.
    let store = constellation();
    let mut epoch = observe(&store, &truth(), t0(), None, TropoModel::Off);
    epoch.sats.truncate(5);
    // In this geometry the second satellite's fault gives a statistic of 3.5 (threshold 21.7)
    // with the default model and 24 with the uncorrected terms zeroed.
    epoch.sats[1].pseudorange_m += 50.0;
    let default = solve_epoch(&plain_config(), &epoch, &store, None, None).unwrap();
    assert_eq!(default.raim, RaimStatus::Passed);
    let cfg = PvtConfig {
        errors: ErrorModel {
            iono_uncorrected_m: 0.0,
            tropo_uncorrected_m: 0.0,
            ..Default::default()
        },
        ..plain_config()
    };
    let s = solve_epoch(&cfg, &epoch, &store, None, None).unwrap();
    assert_eq!(s.raim, RaimStatus::Failed);
}

#[test]
fn solution_serialises_to_json() {
    let store = constellation();
    let epoch = observe(&store, &truth(), t0(), None, TropoModel::Off);
    let s = solve_epoch(&plain_config(), &epoch, &store, None, None).unwrap();
    let v: serde_json::Value = serde_json::to_value(&s).unwrap();
    assert_eq!(v["position_ecef_m"].as_array().unwrap().len(), 3);
    assert_eq!(v["velocity_m_s"].as_array().unwrap().len(), 3);
    assert_eq!(v["raim"], "ok");
    assert!(v["dop"]["gdop"].as_f64().unwrap() > 1.0);
    assert_eq!(v["sats_used"].as_array().unwrap().len(), s.sats_used.len());
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig::with_cases(24))]
    /// Anywhere on Earth, at any clock offset, exact data gives the truth.
    #[test]
    fn exact_anywhere(lat in -80.0f64..80.0, lon in -180.0f64..180.0, h in -100.0f64..3000.0,
                      clock_m in -3.0e5f64..3.0e5, dt in 0.0f64..3600.0) {
        let store = constellation();
        let tr = Truth {
            position: Lla::from_deg(lat, lon, h).to_ecef(),
            velocity_m_s: Vector::new(0.0, 0.0, 0.0),
            clock_m,
            drift_m_s: 0.0,
        };
        let t = t0().add_seconds(dt);
        let epoch = observe(&store, &tr, t, None, TropoModel::Off);
        proptest::prop_assume!(epoch.sats.len() >= 5);
        let s = solve_epoch(&plain_config(), &epoch, &store, None, None).unwrap();
        let err = s.position.distance_m(&tr.position);
        proptest::prop_assert!(err < MAX_EXACT_POSITION_ERR_M, "error {} m", err);
        proptest::prop_assert!((s.clock_bias_m - clock_m).abs() < MAX_EXACT_CLOCK_ERR_M);
    }
}
