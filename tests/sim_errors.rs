//! The simulator's error budget (`[errors]`, `sim::errors`): a truth that differs from the
//! broadcast models.
//!
//! - `ideal` (the default) and a non-ideal preset with every term overridden to zero give
//!   today's samples and truth bit for bit; `ideal`'s error columns are zero and its delays
//!   the receiver's models.
//! - `modern`: the orbit (radial/along/cross), SISRE, ionosphere-scale and troposphere
//!   residual statistics over many satellites, epochs, sites and seeds match the stated RMS
//!   within 20 %.
//! - Multipath: an in-phase -6 dB reflection at 0.25 chip, added to the IF, moves the
//!   receiver's tracked code phase (narrow correlator, 0.4 chip early-late) by what the
//!   error envelope predicts for an unfiltered front end, within 20 %; a fast-varying
//!   reflection's code error is reduced by the project's Hatch filter.
//!
//! Units: m, chips, s.

use gnssrx::atmosphere::{AtmosphereModel, TropoMapping, TropoModel};
use gnssrx::frames::Lla;
use gnssrx::observables::{ObservationEpoch, SatObservation};
use gnssrx::pvt::smoothing::{HatchConfig, HatchFilter};
use gnssrx::receiver::pump::Runner;
use gnssrx::signal::Prn;
use gnssrx::sim::constellation::{nominal_ephemerides, NOMINAL_IONO};
use gnssrx::sim::errors::{
    multipath_code_error_chips, niell_wet, ErrorPreset, ErrorsConfig, MultipathConfig, SatErrors,
    TruthAtmosphere, CHIP_M,
};
use gnssrx::sim::geometry::{LineOfSight, LinearClock, StaticAntenna, TruthModel};
use gnssrx::sim::run::{simulate_in_memory, simulate_to_memory};
use gnssrx::sim::scenario::Scenario;
use gnssrx::sim::truth::{SatTruthRow, Truth};
use gnssrx::time::GpsTime;
use gnssrx::tracking::{ChannelConfig, ChannelInit, ChannelState};
use gnssrx::units::SampleIndex;

/// Statistics within this fraction of the stated RMS.
const MAX_RELATIVE_ERROR: f64 = 0.2;
/// Correlator early-late spacing of the receiver after bit sync (`ChannelConfig::new`'s
/// narrow early offset 0.2 chip), chips.
const SPACING_CHIPS: f64 = 0.4;

fn short_scenario(duration_s: f64, sats: usize) -> Scenario {
    let mut sc = Scenario::default_static();
    sc.duration_s = duration_s;
    sc.satellites.max_count = Some(sats);
    sc.cn0.dbhz = Some(45.0);
    sc.cn0.zenith_dbhz = None;
    sc
}

fn rms(v: &[f64]) -> f64 {
    (v.iter().map(|x| x * x).sum::<f64>() / v.len().max(1) as f64).sqrt()
}

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len().max(1) as f64
}

fn std(v: &[f64]) -> f64 {
    let m = mean(v);
    (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / v.len().max(1) as f64).sqrt()
}

#[test]
fn ideal_keeps_todays_samples_and_truth() {
    let base = short_scenario(0.4, 5);
    let (x0, t0) = simulate_to_memory(&base).unwrap();
    let text = "[errors]\npreset = \"ideal\"\n";
    let parsed: ErrorsConfig = toml::from_str::<toml::Table>(text).unwrap()["errors"]
        .clone()
        .try_into()
        .unwrap();
    assert_eq!(parsed, ErrorsConfig::default());
    // A non-ideal preset with every term zero goes through the truth path with zero errors.
    let mut zero = base.clone();
    zero.errors = ErrorsConfig {
        preset: ErrorPreset::Modern,
        orbit_radial_rms_m: Some(0.0),
        orbit_along_rms_m: Some(0.0),
        orbit_cross_rms_m: Some(0.0),
        clock_rms_m: Some(0.0),
        own_atmosphere: Some(false),
        multipath: MultipathConfig {
            enabled: Some(false),
            ..MultipathConfig::default()
        },
        ..ErrorsConfig::default()
    };
    let (x1, t1) = simulate_to_memory(&zero).unwrap();
    assert!(x0 == x1, "the zero budget changed the samples");
    let rows = |t: &Truth| t.antennas[0].satellites.clone();
    let (r0, r1) = (rows(&t0), rows(&t1));
    assert_eq!(r0.len(), r1.len());
    for (a, b) in r0.iter().zip(&r1) {
        assert_eq!(a.pseudorange_m.to_bits(), b.pseudorange_m.to_bits());
        assert_eq!(
            a.carrier_phase_cycles.to_bits(),
            b.carrier_phase_cycles.to_bits()
        );
        assert_eq!(a.iono_m.to_bits(), b.iono_m.to_bits());
        assert_eq!(a.orbit_los_m, 0.0);
        assert_eq!(a.sat_clock_error_m, 0.0);
        assert_eq!(a.iono_m, a.iono_model_m, "ideal: the broadcast Klobuchar");
        assert_eq!(
            a.tropo_m, a.tropo_model_m,
            "ideal: the receiver's troposphere"
        );
        assert!(a.reflection.is_none());
        assert!(a.iono_m > 0.5 && a.tropo_m > 2.0);
    }
    // And the modern preset does change them, consistently with its terms.
    let mut modern = base.clone();
    modern.errors.preset = ErrorPreset::Modern;
    let (x2, t2) = simulate_to_memory(&modern).unwrap();
    assert!(x0 != x2);
    let r2 = rows(&t2);
    for (a, b) in r0.iter().zip(&r2) {
        assert!(b.broadcast_residual_m() != 0.0 && b.reflection.is_some());
        // The geometric range moves by the line-of-sight orbit error (and the light time).
        let moved = (b.range_m - a.range_m) - b.orbit_los_m;
        assert!(moved.abs() < 0.05, "PRN {}: {moved} m", b.prn.0);
    }
}

#[test]
fn modern_residuals_match_their_stated_rms() {
    let cfg = ErrorsConfig {
        preset: ErrorPreset::Modern,
        ..ErrorsConfig::default()
    };
    let budget = cfg.resolve().unwrap();
    let t0 = GpsTime::new(2190, 518_400.0);
    let ephs = nominal_ephemerides(t0.add_seconds(43_200.0));
    let sites = [
        Lla::from_deg(35.68, 139.77, 40.0),
        Lla::from_deg(-0.74, -90.31, 10.0),
        Lla::from_deg(52.0, 5.0, 0.0),
        Lla::from_deg(-33.9, 18.4, 100.0),
    ];
    let clock = LinearClock {
        bias_s: 0.0,
        drift_s_s: 0.0,
    };
    let model = AtmosphereModel {
        iono: Some(NOMINAL_IONO),
        tropo: TropoModel::Saastamoinen,
        tropo_mapping: TropoMapping::BlackEisner,
    };
    let (mut radial, mut along, mut cross, mut sisre) = (vec![], vec![], vec![], vec![]);
    let (mut iono_rel, mut tropo_zenith) = (vec![], vec![]);
    for seed in 1..=5u64 {
        let atmo = TruthAtmosphere::new(&budget, seed, Some(NOMINAL_IONO), true);
        for site in &sites {
            let path = StaticAntenna(site.to_ecef());
            for eph in &ephs {
                let errs = SatErrors::new(&budget, seed, eph.prn.0);
                let los = LineOfSight {
                    eph: *eph,
                    t0,
                    path: &path,
                    clock: &clock,
                    atmosphere: model,
                };
                let truth = Some(TruthModel {
                    sat: &errs,
                    atmosphere: Some(&atmo),
                });
                for k in 0..96 {
                    let x = los.eval_with(k as f64 * 900.0, truth);
                    if x.elevation_rad < 10f64.to_radians() {
                        continue;
                    }
                    radial.push(x.orbit_rac_m[0]);
                    along.push(x.orbit_rac_m[1]);
                    cross.push(x.orbit_rac_m[2]);
                    sisre.push(x.orbit_los_m - x.sat_clock_error_m);
                    iono_rel.push((x.iono_m - x.iono_model_m) / x.iono_model_m);
                    tropo_zenith.push((x.tropo_m - x.tropo_model_m) / niell_wet(x.elevation_rad));
                }
            }
        }
    }
    let n = sisre.len();
    assert!(n > 5000, "{n} samples");
    let checks = [
        ("radial orbit", rms(&radial), budget.orbit_radial_rms_m),
        ("along-track orbit", rms(&along), budget.orbit_along_rms_m),
        ("cross-track orbit", rms(&cross), budget.orbit_cross_rms_m),
        ("SISRE", rms(&sisre), budget.sisre_m()),
        (
            "iono relative residual",
            rms(&iono_rel),
            budget.iono_scale_rms,
        ),
        (
            "tropo zenith residual",
            rms(&tropo_zenith),
            budget.tropo_zenith_rms_m,
        ),
    ];
    for (what, measured, stated) in checks {
        eprintln!("{what}: RMS {measured:.4} vs stated {stated:.4} ({n} samples)");
        assert!(
            (measured / stated - 1.0).abs() < MAX_RELATIVE_ERROR,
            "{what}: RMS {measured} vs stated {stated}"
        );
    }
}

/// (receiver time s, code error m, carrier error cycles).
type ErrorSample = (f64, f64, f64);

/// Track every satellite of `sc` from its true start state; per satellite, at every 10 ms
/// epoch after `from_s` while bit-synchronised (narrow correlator): (receiver time, code
/// error m (positive: the replica late, a longer pseudorange), carrier error cycles (range
/// sense, arbitrary constant)).
fn errors(sc: &Scenario, from_s: f64) -> Vec<(Prn, Vec<ErrorSample>)> {
    let (mem, truth) = simulate_in_memory(sc).unwrap();
    let fs = mem.sample_rate_hz;
    let ant = &truth.antennas[0];
    let rows: Vec<Vec<SatTruthRow>> = ant
        .prns()
        .iter()
        .map(|p| ant.rows_of(*p).copied().collect())
        .collect();
    let inits: Vec<ChannelInit> = rows
        .iter()
        .map(|r| ChannelInit {
            prn: r[0].prn,
            at: SampleIndex(0),
            code_phase_chips: r[0].code_phase_chips,
            doppler_hz: r[0].doppler_hz,
        })
        .collect();
    let mut src = mem.open("multipath").unwrap();
    let mut runner = Runner::new(&ChannelConfig::new(fs), &inits).unwrap();
    let mut out: Vec<(Prn, Vec<ErrorSample>)> =
        rows.iter().map(|r| (r[0].prn, Vec::new())).collect();
    let epoch_samples = (fs * 0.01).round() as u64;
    runner
        .run_source_epochs(
            &mut src,
            10,
            Some(epoch_samples),
            |_, _| {},
            |_, channels| {
                for ((ch, r), o) in channels.iter().zip(&rows).zip(out.iter_mut()) {
                    let c = ch.correlator();
                    let t = c.next_sample().0 as f64 / fs;
                    if t < from_s || ch.state() != ChannelState::BitSynced {
                        continue;
                    }
                    let Some((cp, phi)) = truth_at(r, t) else {
                        continue;
                    };
                    let d = (c.code().phase_chips() - cp + 511.5).rem_euclid(1023.0) - 511.5;
                    o.1.push((t, -d * CHIP_M, -c.carrier().phase_cycles() - phi));
                }
            },
        )
        .unwrap();
    out
}

/// Truth (code phase chips, carrier phase cycles) at receiver time `t` (linear between rows;
/// the code phase unwrapped across its 1023-chip period).
fn truth_at(rows: &[SatTruthRow], t: f64) -> Option<(f64, f64)> {
    let i = rows.partition_point(|r| r.t_rx_s <= t);
    if i == 0 || i >= rows.len() {
        return None;
    }
    let (a, b) = (&rows[i - 1], &rows[i]);
    let w = (t - a.t_rx_s) / (b.t_rx_s - a.t_rx_s);
    let dcp = (b.code_phase_chips - a.code_phase_chips + 511.5).rem_euclid(1023.0) - 511.5;
    Some((
        a.code_phase_chips + w * dcp,
        a.carrier_phase_cycles + w * (b.carrier_phase_cycles - a.carrier_phase_cycles),
    ))
}

fn multipath_scenario(amplitude_db: f64, phase_rate_hz: f64, duration_s: f64) -> Scenario {
    let mut sc = short_scenario(duration_s, 3);
    sc.errors.multipath = MultipathConfig {
        amplitude_db: Some(amplitude_db),
        slope_db_per_deg: Some(0.0),
        delay_chips: Some(0.25),
        phase_rate_hz: Some(phase_rate_hz),
        phase_rad: Some(0.0),
        spread: Some(false),
        enabled: Some(true),
    };
    sc.truth.satellite_rate_hz = 100.0;
    sc
}

#[test]
fn in_phase_reflection_gives_the_envelope_error() {
    const DURATION_S: f64 = 7.0;
    const FROM_S: f64 = 4.0;
    let clean = errors(&short_scenario(DURATION_S, 3), FROM_S);
    let reflected = errors(&multipath_scenario(-6.0, 0.0, DURATION_S), FROM_S);
    let alpha = 10f64.powf(-6.0 / 20.0);
    let expected_m = multipath_code_error_chips(alpha, 0.25, 0.0, SPACING_CHIPS) * CHIP_M;
    for ((prn, c), (_, m)) in clean.iter().zip(&reflected) {
        assert!(
            c.len() > 100 && m.len() > 100,
            "PRN {}: too few epochs",
            prn.0
        );
        let clean_m = mean(&c.iter().map(|x| x.1).collect::<Vec<_>>());
        let with_m = mean(&m.iter().map(|x| x.1).collect::<Vec<_>>());
        let measured = with_m - clean_m;
        eprintln!(
            "PRN {}: code error {with_m:.3} m with the reflection, {clean_m:.3} m without: \
             {measured:.3} m vs envelope {expected_m:.3} m",
            prn.0
        );
        assert!(
            (measured / expected_m - 1.0).abs() < MAX_RELATIVE_ERROR,
            "PRN {}: {measured} m vs {expected_m} m",
            prn.0
        );
    }
}

#[test]
fn hatch_smoothing_reduces_a_fast_reflection() {
    const DURATION_S: f64 = 12.0;
    const FROM_S: f64 = 3.0;
    // -10 dB at 0.25 chip, relative phase turning at 0.5 Hz.
    let series = errors(&multipath_scenario(-10.0, 0.5, DURATION_S), FROM_S);
    let start = GpsTime::new(2190, 518_760.0);
    // The default reset on a 10 m code-carrier jump would fire on this reflection's swings.
    let mut hatch = HatchFilter::new(HatchConfig {
        max_code_carrier_jump_m: 100.0,
        ..HatchConfig::default()
    });
    let mut raw: Vec<Vec<f64>> = vec![Vec::new(); series.len()];
    let mut smoothed: Vec<Vec<f64>> = vec![Vec::new(); series.len()];
    let n = series.iter().map(|s| s.1.len()).min().unwrap();
    // Epochs every 100 ms (every tenth 10 ms integration).
    for k in (0..n).step_by(10) {
        let epoch = ObservationEpoch {
            t_rx: start.add_seconds(series[0].1[k].0),
            sample: None,
            sats: series
                .iter()
                .map(|(prn, v)| SatObservation {
                    prn: *prn,
                    // The errors alone: the filter is linear, so smoothing the truth plus
                    // the errors gives the truth plus the smoothed errors.
                    pseudorange_m: v[k].1,
                    carrier_phase_cycles: Some(v[k].2),
                    doppler_hz: None,
                    cn0_dbhz: None,
                    lli: 0,
                })
                .collect(),
        };
        let out = hatch.smooth(&epoch);
        for (i, s) in out.sats.iter().enumerate() {
            raw[i].push(epoch.sats[i].pseudorange_m);
            smoothed[i].push(s.pseudorange_m);
        }
    }
    for (i, (prn, _)) in series.iter().enumerate() {
        // Compare over the second half, once the filter has averaged several fading cycles.
        let half = raw[i].len() / 2;
        let (r, s) = (&raw[i][half..], &smoothed[i][half..]);
        let (raw_std, smooth_std) = (std(r), std(s));
        eprintln!(
            "PRN {}: code error std {raw_std:.3} m raw, {smooth_std:.3} m smoothed; mean {:.3} / {:.3} m",
            prn.0,
            mean(r),
            mean(s)
        );
        assert!(raw_std > 1.0, "PRN {}: the reflection hardly shows", prn.0);
        assert!(
            smooth_std < raw_std / 3.0,
            "PRN {}: smoothing left {smooth_std} of {raw_std} m",
            prn.0
        );
        assert!(rms(s) < rms(r), "PRN {}", prn.0);
    }
}
