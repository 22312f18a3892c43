//! The receiver's navigation-data chain on simulator files, end to end (issue 5 done-when):
//! IF samples from `sim` -> `receiver::run` (acquisition, tracking, bit sync, frame sync,
//! LNAV decoding, observables) compared with what the simulator put in.
//!
//! - Every ephemeris field decoded from a simulated 38 s file equals the simulator's input
//!   within half an LSB of its LNAV field (IS-GPS-200 Table 20-III), and IODE/IODC/week,
//!   health, URA and the fit flag exactly.
//! - At 30 dB-Hz, in every seeded trial, every satellite reaches bit sync and frame sync, and
//!   the synchronisation is right: each pseudorange built from the decoded TOW, bit and code
//!   counts agrees with the simulator's truth pseudorange after the common receiver-clock
//!   offset is removed. A bit-sync error would show as a multiple of 20 ms (6,000 km), a frame
//!   or TOW error as a multiple of 6 s, so the budget below separates right from wrong by
//!   five orders of magnitude while still bounding the code-tracking error.

use gnssrx::acquisition::AcqConfig;
use gnssrx::io::{SampleSource, SampleWriter, SourceConfig};
use gnssrx::navdata::lnav::table::{def, Field};
use gnssrx::navdata::lnav::NavEvent;
use gnssrx::navdata::Ephemeris;
use gnssrx::observables::ObservationEpoch;
use gnssrx::receiver::{self, ReceiverConfig, ReceiverSink, RunReport};
use gnssrx::signal::Prn;
use gnssrx::sim::run::Simulation;
use gnssrx::sim::scenario::Scenario;
use gnssrx::sim::truth::{sat_truth_at, AntennaTruth};
use gnssrx::tracking::{ChannelOutput, ChannelState};
use gnssrx::units::SPEED_OF_LIGHT_M_S;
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
/// Start of the sync trials: 2 s before a subframe boundary (subframe 2 at 2 s, subframe 3
/// at 8 s, subframe 4 at 14 s), and the length: frame sync needs a whole subframe plus the
/// next preamble (308 bits, 6.16 s) received after bit sync and phase lock. At 30 dB-Hz the
/// histogram needs some 120 data transitions (2.5-4 s of phase-locked prompts; the reserved
/// words of subframe 1 that open the file carry few), and a channel that drops phase lock
/// before bit sync starts again: over these seeds bit sync came between 1.8 s and 13.6 s
/// (measured). The file therefore holds the subframes starting at 8 s and at 14 s, so a
/// channel that misses the first (late bit sync, or a slip) gets a second: 14 + 6.16 s plus
/// margin.
const SYNC_START_TOW_S: f64 = 518_764.0;
const SYNC_DURATION_S: f64 = 20.5;
const SYNC_CN0_DBHZ: f64 = 30.0;
const SYNC_SEEDS: [u64; 4] = [11, 12, 13, 14];
/// Pseudorange residual budget after removing the common clock offset at 30 dB-Hz, m: the DLL
/// error at 30 dB-Hz with the default 2 Hz / 0.5-chip loop is a few metres (Kaplan & Hegarty
/// eq. 8.78); a wrong bit is 5,996 km.
const MAX_SYNC_RESIDUAL_M: f64 = 60.0;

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

/// Simulate `scn` into a ci8 file in `dir`; the simulator (for its inputs), the file and the
/// satellite truth.
fn simulate(scn: &Scenario, dir: &str) -> (Simulation, PathBuf, AntennaTruth) {
    let sim = Simulation::new(scn).unwrap();
    let mut samples: Vec<Complex32> = Vec::new();
    let truth = sim.run_antenna(0, 0, &mut samples, &mut |_| {}).unwrap();
    let path = tmp_dir(dir).join("rx.ci8");
    let mut w = SampleWriter::create(&path, scn.output.format, FS_HZ, None).unwrap();
    w.write_complex(&samples).unwrap();
    w.finish().unwrap();
    (sim, path, truth)
}

#[derive(Default)]
struct Collect {
    ephemerides: BTreeMap<Prn, Ephemeris>,
    anchors: BTreeMap<Prn, usize>,
    epochs: Vec<ObservationEpoch>,
    timeline: BTreeMap<Prn, Timeline>,
}

/// When a channel first reached bit sync, the bit-aligned state and frame sync (s since the
/// first sample), and how often its phase lock dropped.
#[derive(Default, Debug)]
struct Timeline {
    bit_sync_s: Option<f64>,
    narrow_s: Option<f64>,
    frame_sync_s: Option<f64>,
    phase_lock_drops: Vec<f64>,
    was_locked: bool,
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
                *self.anchors.entry(prn).or_default() += 1;
            }
            _ => {}
        }
    }
    fn tracking(&mut self, _k: usize, prn: Prn, out: &ChannelOutput, frame_sync: bool) {
        let tl = self.timeline.entry(prn).or_default();
        for e in &out.epochs {
            let t_s = e.start.0 as f64 / FS_HZ;
            if e.bit_sync {
                tl.bit_sync_s.get_or_insert(t_s);
            }
            if e.state == ChannelState::BitSynced {
                tl.narrow_s.get_or_insert(t_s);
            }
            if tl.was_locked && !e.phase_lock {
                tl.phase_lock_drops.push(t_s);
            }
            tl.was_locked = e.phase_lock;
        }
        if frame_sync {
            if let Some(e) = out.epochs.last() {
                tl.frame_sync_s.get_or_insert(e.start.0 as f64 / FS_HZ);
            }
        }
    }
    fn observation(&mut self, epoch: &ObservationEpoch) {
        self.epochs.push(epoch.clone());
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
    let (sim, path, _) = simulate(&scn, "lnav_sim_decode_eph");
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

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

#[test]
fn bit_and_frame_sync_are_right_in_every_trial_at_30_dbhz() {
    // 10 ms coherent x 10 finds 30 dB-Hz signals (the 1 ms default does not); the search is
    // limited to the simulated PRNs to keep the test short.
    let acq = AcqConfig {
        coherent_ms: 10,
        noncoherent: 10,
        doppler_max_hz: 5000.0,
        ..AcqConfig::default()
    };
    let mut failures = Vec::new();
    for seed in SYNC_SEEDS {
        let scn = scenario(seed, SYNC_START_TOW_S, SYNC_DURATION_S, SYNC_CN0_DBHZ);
        let (sim, path, truth) = simulate(&scn, &format!("lnav_sim_decode_sync_{seed}"));
        let prns: Vec<Prn> = sim.satellites.iter().map(|s| s.eph.prn).collect();
        let rows: BTreeMap<Prn, Vec<_>> = prns
            .iter()
            .map(|&p| (p, truth.rows_of(p).collect()))
            .collect();
        let (got, report) = process(&path, acq.clone(), prns.clone());
        let mut worst_m = 0.0f64;
        for prn in &prns {
            let ch = report.channels.iter().find(|c| c.prn == prn.0);
            match ch {
                None => failures.push(format!("seed {seed} {prn}: not acquired")),
                Some(c) if !c.bit_sync => failures.push(format!("seed {seed} {prn}: no bit sync")),
                Some(_) if !got.anchors.contains_key(prn) => {
                    failures.push(format!("seed {seed} {prn}: no frame sync (TOW anchor)"))
                }
                Some(_) => {}
            }
        }
        let mut checked = 0usize;
        for ep in &got.epochs {
            let Some(sample) = ep.sample else { continue };
            let t_rx_s = sample.0 as f64 / FS_HZ;
            let mut diffs: Vec<(Prn, f64)> = ep
                .sats
                .iter()
                .filter_map(|o| {
                    sat_truth_at(rows.get(&o.prn)?, t_rx_s)
                        .map(|(t, _)| (o.prn, o.pseudorange_m - t))
                })
                .collect();
            if diffs.len() < 2 {
                continue;
            }
            let common = median(&mut diffs.iter().map(|d| d.1).collect::<Vec<_>>());
            for (prn, d) in diffs.drain(..) {
                let r = d - common;
                worst_m = worst_m.max(r.abs());
                checked += 1;
                if r.abs() > MAX_SYNC_RESIDUAL_M {
                    failures.push(format!(
                        "seed {seed} {prn} at {t_rx_s:.1} s: residual {r:.1} m ({:.3} ms)",
                        r / SPEED_OF_LIGHT_M_S * 1e3
                    ));
                }
            }
        }
        eprintln!(
            "seed {seed}: {} satellites, {checked} pseudoranges checked, worst residual {worst_m:.2} m",
            prns.len()
        );
        for c in &report.channels {
            let tl = got.timeline.get(&Prn(c.prn));
            eprintln!(
                "  G{:02}: tracked {:.1} s, C/N0 {:.1}, subframes {}, anchors {}, bit sync at {:?} s, \
                 bit-aligned at {:?} s, frame sync at {:?} s, parity failures {}, phase lock dropped at {:.1?} s",
                c.prn,
                c.tracked_s,
                c.cn0_dbhz_mean.unwrap_or(f64::NAN),
                c.subframes_decoded,
                got.anchors.get(&Prn(c.prn)).copied().unwrap_or(0),
                tl.and_then(|t| t.bit_sync_s),
                tl.and_then(|t| t.narrow_s),
                tl.and_then(|t| t.frame_sync_s),
                c.parity_failures,
                tl.map_or(&[][..], |t| &t.phase_lock_drops[..])
            );
        }
        if checked == 0 {
            failures.push(format!("seed {seed}: no observation epoch formed"));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
