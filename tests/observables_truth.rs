//! Observables against the simulator's truth: a static scenario at 45 dB-Hz (the built-in
//! `Scenario::default_static`, shortened), simulated into memory, written as a ci8 file, run
//! through `receiver::run` (acquisition, tracking, LNAV, observables, and PVT assisted by the
//! scenario's own broadcast ephemerides so that a fix comes as soon as the time of week is
//! known), and every observation epoch compared with the truth rows at the same
//! receiver-clock instant.
//!
//! Truth (`sim::truth`): `pseudorange_m` = c (t_rx - t_sv) on the receiver clock, and
//! `carrier_phase_cycles` = (range + c (dt_rx - dt_sv) - iono + tropo) / lambda, the RINEX
//! sign (grows with range), zero ambiguity. The receiver's receive-time tag carries its own
//! start offset (max transmit time + 75 ms), so a per-epoch offset common to all satellites
//! is removed from both observables; the carrier phase also keeps one integer per satellite
//! (the receiver's NCO starts at zero phase).
//!
//! Receiver-clock model: after the first fix the time tag is steered in whole milliseconds
//! toward GPS time, so every later epoch's tag is within half a millisecond (plus the clock
//! drift over one epoch and the fix error) of the true GPS time of its sample,
//! `start + sample / fs - dt_rx` (the truth's `rx_clock_s`).

use gnssrx::io::rinex::nav::NavFile;
use gnssrx::io::{SampleFormat, SampleSource, SampleWriter, SourceConfig};
use gnssrx::observables::ObservationEpoch;
use gnssrx::pvt::PvtSolution;
use gnssrx::receiver::{run, ReceiverConfig, ReceiverSink, SolutionKind};
use gnssrx::signal::Prn;
use gnssrx::sim::constellation::nominal_ephemerides;
use gnssrx::sim::run::{simulate_to_memory, Simulation};
use gnssrx::sim::scenario::Scenario;
use gnssrx::sim::truth::{sat_truth_at, SatTruthRow};
use std::collections::BTreeMap;

/// Signal simulated, s: frame sync needs two preambles a subframe apart after bit sync (those
/// of the subframes starting at about 6 s and 12 s), so the first TOW anchor arrives about
/// 12.7 s in, leaving about 20 epochs.
const DURATION_S: f64 = 15.0;
const CN0_DBHZ: f64 = 45.0;
/// Budget of the pseudorange error RMS after removing the per-epoch common offset, m (issue 5:
/// 1.5 m at 45 dB-Hz).
const MAX_PSEUDORANGE_RMS_M: f64 = 1.5;
/// Budget of the carrier-phase error RMS after removing the per-epoch common offset and one
/// integer per satellite, cycles (issue 5: 0.05 cycle).
const MAX_CARRIER_RMS_CYCLES: f64 = 0.05;
/// At least this many satellites must give observables (the scenario has 8-10 in view).
const MIN_SATS: usize = 5;
/// Budget of |time tag - GPS time| at the epochs after the first fix, s: half a 1 ms step,
/// plus 10 us for the drift (0.2 ppm) and the fix error.
const MAX_TAG_ERROR_S: f64 = 0.5e-3 + 10e-6;

#[derive(Default)]
struct Collect {
    epochs: Vec<ObservationEpoch>,
    /// Index in `epochs` of the first epoch with a raw fix.
    first_fix: Option<usize>,
}

impl ReceiverSink for Collect {
    fn observation(&mut self, epoch: &ObservationEpoch) {
        self.epochs.push(epoch.clone());
    }
    fn solution(&mut self, kind: SolutionKind, _sol: &PvtSolution, _epoch: &ObservationEpoch) {
        if kind == SolutionKind::Raw && self.first_fix.is_none() {
            self.first_fix = Some(self.epochs.len() - 1);
        }
    }
}

fn rms(v: &[f64]) -> f64 {
    (v.iter().map(|x| x * x).sum::<f64>() / v.len().max(1) as f64).sqrt()
}

/// Residuals of `d[epoch][sat]` after removing the per-epoch mean (over the satellites
/// present at that epoch).
fn remove_epoch_mean(d: &[Vec<(Prn, f64)>]) -> Vec<f64> {
    let mut out = Vec::new();
    for e in d {
        let m = e.iter().map(|(_, v)| v).sum::<f64>() / e.len() as f64;
        out.extend(e.iter().map(|(_, v)| v - m));
    }
    out
}

#[test]
fn pseudorange_and_carrier_phase_match_truth() {
    let mut sc = Scenario::default_static();
    sc.duration_s = DURATION_S;
    sc.cn0.dbhz = Some(CN0_DBHZ);
    sc.cn0.zenith_dbhz = None;
    let (samples, truth) = simulate_to_memory(&sc).unwrap();
    let start = truth.start.unwrap();
    let assist = NavFile {
        ephemerides: nominal_ephemerides(start.add_seconds(DURATION_S / 2.0)),
        iono: Some(Simulation::new(&sc).unwrap().iono),
        utc: None,
        leap_seconds: None,
    };
    let fs = sc.output.sample_rate_hz;
    assert_eq!(sc.output.format, SampleFormat::Ci8);
    let dir = std::env::temp_dir().join(format!("gnssrx_obs_truth_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("rx.ci8");
    let mut w = SampleWriter::create(&path, SampleFormat::Ci8, fs, None).unwrap();
    w.write_complex(&samples).unwrap();
    w.finish().unwrap();
    drop(samples);

    let ant = &truth.antennas[0];
    let prns = ant.prns();
    let mut cfg = ReceiverConfig::new(2190);
    cfg.prns = prns.clone();
    cfg.smoothing = None;
    let mut src_cfg = SourceConfig::new(&path);
    src_cfg.format = Some(SampleFormat::Ci8);
    src_cfg.fs_hz = Some(fs);
    let mut src = SampleSource::open(&src_cfg).unwrap();
    let mut sink = Collect::default();
    let report = run(&mut src, &cfg, Some(&assist), &mut sink).unwrap();
    std::fs::remove_dir_all(&dir).ok();

    let rows: BTreeMap<Prn, Vec<&SatTruthRow>> = prns
        .iter()
        .map(|&p| (p, ant.rows_of(p).collect()))
        .collect();
    // Per epoch: (prn, receiver - truth) for the pseudorange and the carrier phase.
    let mut d_pr: Vec<Vec<(Prn, f64)>> = Vec::new();
    let mut d_ph: Vec<Vec<(Prn, f64)>> = Vec::new();
    for e in &sink.epochs {
        let t_rx_s = e.sample.unwrap().0 as f64 / fs;
        let mut pr = Vec::new();
        let mut ph = Vec::new();
        for s in &e.sats {
            if s.lli != 0 {
                continue;
            }
            let Some((t_pr, t_ph)) = sat_truth_at(&rows[&s.prn], t_rx_s) else {
                continue;
            };
            pr.push((s.prn, s.pseudorange_m - t_pr));
            if let Some(phi) = s.carrier_phase_cycles {
                ph.push((s.prn, phi - t_ph));
            }
        }
        if pr.len() >= MIN_SATS && ph.len() == pr.len() {
            d_pr.push(pr);
            d_ph.push(ph);
        }
    }
    assert!(
        d_pr.len() >= 10,
        "only {} epochs with {MIN_SATS}+ satellites (report: {:?})",
        d_pr.len(),
        report.channels
    );

    let pr_res = remove_epoch_mean(&d_pr);
    let pr_rms = rms(&pr_res);

    // One integer per satellite: relative to the first satellite of each epoch, the phase
    // difference minus the truth's is an integer (the NCO started at an arbitrary phase per
    // channel) plus noise; estimate it as the rounded mean over the epochs.
    let reference = d_ph[0][0].0;
    let mut sums: BTreeMap<Prn, (f64, usize)> = BTreeMap::new();
    for e in &d_ph {
        let Some(&(_, r)) = e.iter().find(|(p, _)| *p == reference) else {
            continue;
        };
        for &(p, v) in e {
            let s = sums.entry(p).or_insert((0.0, 0));
            s.0 += v - r;
            s.1 += 1;
        }
    }
    let integer: BTreeMap<Prn, f64> = sums
        .iter()
        .map(|(&p, &(s, n))| (p, (s / n as f64).round()))
        .collect();
    let fixed: Vec<Vec<(Prn, f64)>> = d_ph
        .iter()
        .map(|e| e.iter().map(|&(p, v)| (p, v - integer[&p])).collect())
        .collect();
    let ph_res = remove_epoch_mean(&fixed);
    let ph_rms = rms(&ph_res);
    let ph_worst = ph_res.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let sats: std::collections::BTreeSet<Prn> = d_pr.iter().flatten().map(|(p, _)| *p).collect();
    eprintln!(
        "observables vs truth: {} epochs, {} satellites {:?}: pseudorange RMS {pr_rms:.3} m, \
         carrier phase RMS {ph_rms:.4} cycle (worst {ph_worst:.4})",
        d_pr.len(),
        sats.len(),
        sats
    );
    assert!(sats.len() >= MIN_SATS, "{sats:?}");

    // Time tags after the first fix against the true GPS time of their sample.
    let first_fix = sink.first_fix.expect("no fix");
    let any_rows = &rows[&prns[0]];
    let mut worst_tag_s = 0.0f64;
    let mut before_s = 0.0f64;
    for (i, e) in sink.epochs.iter().enumerate() {
        let t_rx_s = e.sample.unwrap().0 as f64 / fs;
        let k = any_rows.partition_point(|r| r.t_rx_s < t_rx_s - 1e-9);
        let dt_rx = any_rows[k.min(any_rows.len() - 1)].rx_clock_s;
        let gps = start.add_seconds(t_rx_s - dt_rx);
        let err = e.t_rx.seconds_since(gps);
        if i <= first_fix {
            before_s = err;
        } else {
            worst_tag_s = worst_tag_s.max(err.abs());
        }
    }
    let after = sink.epochs.len() - first_fix - 1;
    eprintln!(
        "time tag - GPS time: {:.6} ms at the first fix (epoch {first_fix}), worst {:.6} ms over the {after} epochs after it",
        before_s * 1e3,
        worst_tag_s * 1e3
    );
    assert!(after >= 10, "only {after} epochs after the first fix");
    // The run starts several ms off GPS time (max transmit time + 75 ms), so the epochs above
    // include a clock jump of several ms, and the pseudorange and phase checks span it.
    assert!(
        before_s.abs() > 1e-3,
        "no clock jump exercised: {before_s} s"
    );
    assert!(
        worst_tag_s < MAX_TAG_ERROR_S,
        "time tag {worst_tag_s} s from GPS time after the first fix"
    );
    assert!(
        pr_rms < MAX_PSEUDORANGE_RMS_M,
        "pseudorange RMS {pr_rms} m >= {MAX_PSEUDORANGE_RMS_M} m"
    );
    assert!(
        ph_rms < MAX_CARRIER_RMS_CYCLES,
        "carrier phase RMS {ph_rms} cycles >= {MAX_CARRIER_RMS_CYCLES}"
    );
}
