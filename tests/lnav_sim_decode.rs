//! The receiver's navigation-data chain on simulator files, end to end (issue 5 done-when):
//! IF samples from `sim` -> `receiver::run` (acquisition, tracking, bit sync, frame sync,
//! LNAV decoding, observables) compared with what the simulator put in.
//!
//! - Every ephemeris field decoded from a simulated 38 s file equals the simulator's input
//!   within half an LSB of its LNAV field (IS-GPS-200 Table 20-III), and IODE/IODC/week,
//!   health, URA and the fit flag exactly.

use gnssrx::acquisition::AcqConfig;
use gnssrx::io::{SampleSource, SampleWriter, SourceConfig};
use gnssrx::navdata::lnav::table::{def, Field};
use gnssrx::navdata::lnav::NavEvent;
use gnssrx::navdata::Ephemeris;
use gnssrx::receiver::{self, ReceiverConfig, ReceiverSink, RunReport};
use gnssrx::signal::Prn;
use gnssrx::sim::run::Simulation;
use gnssrx::sim::scenario::Scenario;
use num_complex::Complex32;
use std::collections::BTreeMap;
use std::path::PathBuf;

/// Sample rate of the test files: the lowest rate the receiver's defaults are meant for keeps
/// the test short (6 satellites x 38 s at 2 MHz).
const FS_HZ: f64 = 2.0e6;
/// Start of the ephemeris test: a frame boundary (TOW 518760 = 17292 x 30 s). Subframe 1 of
/// the first frame is lost to acquisition and bit sync; subframes 2-3 of the first frame (6-18
/// s) and subframe 1 of the second (30-36 s) complete the ephemeris.
const EPH_START_TOW_S: f64 = 518_760.0;
const EPH_DURATION_S: f64 = 38.0;
fn tmp_dir(name: &str) -> PathBuf {
    let d = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(name);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn scenario(seed: u64, start_tow_s: f64, duration_s: f64, cn0_dbhz: f64) -> Scenario {
    let mut s = Scenario::default_static();
    s.seed = seed;
    s.start.tow_s = Some(start_tow_s);
    s.duration_s = duration_s;
    s.output.sample_rate_hz = FS_HZ;
    s.cn0.dbhz = Some(cn0_dbhz);
    s
}

/// Simulate `scn` into a ci8 file in `dir`; the simulator (for its inputs) and the file.
fn simulate(scn: &Scenario, dir: &str) -> (Simulation, PathBuf) {
    let sim = Simulation::new(scn).unwrap();
    let mut samples: Vec<Complex32> = Vec::new();
    sim.run_antenna(0, 0, &mut samples, &mut |_| {}).unwrap();
    let path = tmp_dir(dir).join("rx.ci8");
    let mut w = SampleWriter::create(&path, scn.output.format, FS_HZ, None).unwrap();
    w.write_complex(&samples).unwrap();
    w.finish().unwrap();
    (sim, path)
}

#[derive(Default)]
struct Collect {
    ephemerides: BTreeMap<Prn, Ephemeris>,
}

impl ReceiverSink for Collect {
    fn nav_event(&mut self, prn: Prn, event: &NavEvent) {
        match event {
            NavEvent::Ephemeris(e) => {
                self.ephemerides.insert(prn, *e);
            }
            NavEvent::TowAnchor { start_tow_s, .. } => {
                assert!(
                    (start_tow_s / 6.0 - (start_tow_s / 6.0).round()).abs() < 1e-9,
                    "{prn}: subframe start {start_tow_s} s is not on the 6 s grid"
                );
            }
            _ => {}
        }
    }
}

fn process(path: &PathBuf, acquisition: AcqConfig, prns: Vec<Prn>) -> (Collect, RunReport) {
    let mut src = SampleSource::open(
        &SourceConfig::new(path)
            .with_format(gnssrx::io::SampleFormat::Ci8)
            .with_fs_hz(FS_HZ),
    )
    .unwrap();
    let mut cfg = ReceiverConfig::new(2190);
    cfg.pvt = None;
    cfg.smoothing = None;
    cfg.acquisition = acquisition;
    cfg.prns = prns;
    let mut sink = Collect::default();
    let report = receiver::run(&mut src, &cfg, None, &mut sink).unwrap();
    (sink, report)
}

fn within_half_lsb(field: Field, got: f64, want: f64) -> Result<(), String> {
    let half = 0.5 * def(field).lsb() * (1.0 + 1e-9);
    if (got - want).abs() <= half {
        Ok(())
    } else {
        Err(format!(
            "{field:?}: decoded {got:e}, simulated {want:e}, |diff| {:e} > LSB/2 {half:e}",
            (got - want).abs()
        ))
    }
}

fn compare(got: &Ephemeris, want: &Ephemeris) -> Vec<String> {
    let pairs = [
        (Field::Toe, got.toe_s, want.toe_s),
        (Field::Toc, got.toc_s, want.toc_s),
        (Field::Af0, got.af0_s, want.af0_s),
        (Field::Af1, got.af1_s_s, want.af1_s_s),
        (Field::Af2, got.af2_s_s2, want.af2_s_s2),
        (Field::Tgd, got.tgd_s, want.tgd_s),
        (Field::SqrtA, got.sqrt_a_m, want.sqrt_a_m),
        (Field::E, got.e, want.e),
        (Field::I0, got.i0_rad, want.i0_rad),
        (Field::Omega0, got.omega0_rad, want.omega0_rad),
        (Field::Omega, got.omega_rad, want.omega_rad),
        (Field::M0, got.m0_rad, want.m0_rad),
        (Field::DeltaN, got.delta_n_rad_s, want.delta_n_rad_s),
        (Field::OmegaDot, got.omega_dot_rad_s, want.omega_dot_rad_s),
        (Field::Idot, got.idot_rad_s, want.idot_rad_s),
        (Field::Cuc, got.cuc_rad, want.cuc_rad),
        (Field::Cus, got.cus_rad, want.cus_rad),
        (Field::Crc, got.crc_m, want.crc_m),
        (Field::Crs, got.crs_m, want.crs_m),
        (Field::Cic, got.cic_rad, want.cic_rad),
        (Field::Cis, got.cis_rad, want.cis_rad),
    ];
    let mut errors: Vec<String> = pairs
        .iter()
        .filter_map(|&(f, g, w)| within_half_lsb(f, g, w).err())
        .collect();
    let exact = [
        ("week", got.week as i64, want.week as i64),
        ("iode", got.iode as i64, want.iode as i64),
        ("iodc", got.iodc as i64, want.iodc as i64),
        ("health", got.health as i64, want.health as i64),
        ("ura_index", got.ura_index as i64, want.ura_index as i64),
        (
            "fit_interval_flag",
            got.fit_interval_flag as i64,
            want.fit_interval_flag as i64,
        ),
    ];
    errors.extend(
        exact
            .iter()
            .filter(|(_, g, w)| g != w)
            .map(|(n, g, w)| format!("{n}: decoded {g}, simulated {w}")),
    );
    errors
}

#[test]
fn decoded_ephemerides_equal_the_simulator_input() {
    let scn = scenario(1, EPH_START_TOW_S, EPH_DURATION_S, 45.0);
    let (sim, path) = simulate(&scn, "lnav_sim_decode_eph");
    let (got, report) = process(&path, AcqConfig::default(), Prn::all().collect());
    assert_eq!(
        report.acquired.len(),
        sim.satellites.len(),
        "acquired {:?}",
        report.acquired.iter().map(|a| a.prn).collect::<Vec<_>>()
    );
    for s in &sim.satellites {
        let prn = s.eph.prn;
        let e = got
            .ephemerides
            .get(&prn)
            .unwrap_or_else(|| panic!("{prn}: no ephemeris decoded in {EPH_DURATION_S} s"));
        let errors = compare(e, &s.eph);
        eprintln!("{prn}: ephemeris decoded, {} field errors", errors.len());
        assert!(errors.is_empty(), "{prn}:\n{}", errors.join("\n"));
    }
}
