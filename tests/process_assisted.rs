//! End to end with an assisting navigation file (`--nav`) on the 11-satellite scenario
//! (`testdata/scenarios/static12.toml`, real broadcast orbits of 2022-01-01), shortened to
//! 12 s at 2 MHz: the first fix within 8 s of the file start, and RAIM detecting and excluding
//! a 50 m pseudorange step on one satellite.

mod cli_run;

use cli_run::gnssrx_json;
use gnssrx::frames::Lla;
use gnssrx::io::rinex::nav::read_nav;
use gnssrx::io::{SampleSource, SourceConfig};
use gnssrx::observables::ObservationEpoch;
use gnssrx::pvt::{PvtConfig, PvtSolution, RaimStatus};
use gnssrx::receiver::{run, ReceiverConfig, ReceiverSink, SolutionKind};
use gnssrx::sim::run::simulate_to_dir;
use gnssrx::sim::scenario::{CodeFault, Scenario};
use gnssrx::testkit::shared_testdata;
use std::path::{Path, PathBuf};

/// Issue 6: with `--nav` the first fix within 8 s of the file start.
const MAX_ASSISTED_TTFF_S: f64 = 8.0;
/// Issue 6 raw budgets of the static case (atmosphere modelled and corrected; the Klobuchar
/// parameters come from the navigation file). Measured on the full 40 s file: 0.59 / 1.10 m.
const MAX_RAW_HORIZONTAL_RMS_M: f64 = 1.0;
const MAX_RAW_VERTICAL_RMS_M: f64 = 2.0;
const DURATION_S: f64 = 12.0;
const FAULT_PRN: u8 = 9;
const FAULT_START_S: f64 = 9.0;
const FAULT_STEP_M: f64 = 50.0;
/// Solutions right after the step may still pass: the code step reaches the pseudorange
/// through the DLL (0.5 Hz after bit sync: time constant about 0.5 s). After this the step
/// must be excluded at every epoch.
const DETECTION_DELAY_S: f64 = 1.5;

fn scenario(dir: &Path, fault: bool) -> Option<(Scenario, PathBuf)> {
    let nav = shared_testdata("rinex/brdc0010.22n")?;
    let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("testdata/scenarios/static12.toml");
    let mut sc = Scenario::from_file(&file).unwrap();
    sc.duration_s = DURATION_S;
    sc.output.sample_rate_hz = 2.0e6;
    sc.truth.receiver_rate_hz = 10.0;
    if fault {
        sc.fault.push(CodeFault {
            prn: FAULT_PRN,
            start_s: FAULT_START_S,
            duration_s: None,
            pseudorange_step_m: FAULT_STEP_M,
        });
    }
    sc.validate().unwrap();
    simulate_to_dir(&sc, None, dir, &mut |_, _| {}).unwrap();
    Some((sc, nav))
}

#[test]
fn assisted_start_fixes_within_8_s() {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("process_assisted");
    let Some((_, nav)) = scenario(&dir.join("sim"), false) else {
        return;
    };
    let path = |p: PathBuf| p.display().to_string();
    let v = gnssrx_json([
        "process".to_string(),
        path(dir.join("sim/rx.ci8")),
        "--nav".into(),
        path(nav),
        "--truth".into(),
        path(dir.join("sim/rx_truth.csv")),
        "--ref-week".into(),
        "2190".into(),
        "--json".into(),
        "--quiet".into(),
        "--out".into(),
        path(dir.join("rx")),
    ]);
    let ttff = v["ttff_s"].as_f64().expect("a fix");
    let tracked = v["satellites"]["tracked"].as_array().unwrap().len();
    let h = v["stats_raw"]["horizontal_rms_m"].as_f64().unwrap();
    let vr = v["stats_raw"]["vertical_rms_m"].as_f64().unwrap();
    eprintln!("{tracked} satellites, TTFF {ttff} s, raw H RMS {h:.2} m, V RMS {vr:.2} m");
    assert!(tracked >= 10, "{tracked} satellites");
    assert!(ttff <= MAX_ASSISTED_TTFF_S, "TTFF {ttff} s");
    assert!(h <= MAX_RAW_HORIZONTAL_RMS_M, "{h} m");
    assert!(vr <= MAX_RAW_VERTICAL_RMS_M, "{vr} m");
}

/// Raw fixes with the time of their epoch sample from the file start, s.
struct Fixes {
    fs_hz: f64,
    fixes: Vec<(f64, PvtSolution)>,
}
impl ReceiverSink for Fixes {
    fn solution(&mut self, kind: SolutionKind, sol: &PvtSolution, epoch: &ObservationEpoch) {
        if let (SolutionKind::Raw, Some(sample)) = (kind, epoch.sample) {
            self.fixes.push((sample.0 as f64 / self.fs_hz, sol.clone()));
        }
    }
}

#[test]
fn raim_detects_and_excludes_a_50_m_pseudorange_step() {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("process_assisted_fault");
    let Some((_, nav)) = scenario(&dir, true) else {
        return;
    };
    let nav = read_nav(&nav).unwrap();
    let mut src = SampleSource::open(&SourceConfig::new(dir.join("rx.ci8"))).unwrap();
    let cfg = ReceiverConfig {
        pvt: Some(PvtConfig::default()),
        smoothing: None,
        ..ReceiverConfig::new(2190)
    };
    let mut sink = Fixes {
        fs_hz: src.fs_hz(),
        fixes: Vec::new(),
    };
    run(&mut src, &cfg, Some(&nav), &mut sink).unwrap();
    let truth = Lla::from_deg(-0.74, -90.31, 10.0).to_ecef();
    let rot = truth.enu_rotation();
    let (mut passed, mut excluded) = (0, 0);
    let (mut h2, mut v2) = (0.0, 0.0);
    for (t_s, s) in &sink.fixes {
        let enu = rot * (s.position.xyz_m - truth.xyz_m);
        if *t_s < FAULT_START_S {
            assert_eq!(s.raim, RaimStatus::Passed, "before the step at {t_s} s");
            passed += 1;
        } else if *t_s >= FAULT_START_S + DETECTION_DELAY_S {
            assert_eq!(
                s.raim,
                RaimStatus::Excluded {
                    prn: gnssrx::signal::Prn(FAULT_PRN)
                },
                "at {t_s} s"
            );
            assert!(!s.sats_used.iter().any(|p| p.0 == FAULT_PRN));
            h2 += enu.x * enu.x + enu.y * enu.y;
            v2 += enu.z * enu.z;
            excluded += 1;
        }
    }
    let first_exclusion = sink
        .fixes
        .iter()
        .find(|(_, s)| matches!(s.raim, RaimStatus::Excluded { .. }))
        .map(|(t, _)| *t);
    assert!(passed > 0 && excluded >= 10, "{passed} {excluded}");
    // After exclusion the solution is held to the no-fault budgets.
    let h_rms = (h2 / excluded as f64).sqrt();
    let v_rms = (v2 / excluded as f64).sqrt();
    eprintln!(
        "{} fixes: {passed} passed before the step, {excluded} excluded G{FAULT_PRN:02} after; first exclusion at {first_exclusion:?} s; after exclusion H RMS {h_rms:.2} m, V RMS {v_rms:.2} m",
        sink.fixes.len()
    );
    assert!(h_rms <= MAX_RAW_HORIZONTAL_RMS_M, "{h_rms} m");
    assert!(v_rms <= MAX_RAW_VERTICAL_RMS_M, "{v_rms} m");
}
