//! Issue 12, vector tracking: `gnssrx process --mode vector` against `--mode scalar` on the
//! same simulated files, each started assisted by the simulator's nav.rnx (the first fix, and
//! so the vector filter, comes within about 8 s).
//!
//! - `static12.toml`: vector raw horizontal and vertical RMS within 10 % of scalar or better;
//!   every satellite stays in the vector loop (no search, no loss of lock) with a mean NIS
//!   near 1 (the discriminator noise model is consistent).
//! - `outage.toml` (every signal blocked from 15 s to 25 s): vector has every satellite tracked
//!   before the outage in the observations again within 1 s of the signals' return, with no
//!   search; scalar's figures are printed beside it.
//! - One satellite blocked 5 s while the others track: it resumes with no search and its
//!   pseudorange at resumption is within 10 m of the truth (single difference against a
//!   satellite that was never blocked, so the receiver clock cancels).
//! - `cn0_staircase.toml` shortened (36 dB-Hz falling 2 dB every 4 s, 48 s, so the first fix
//!   comes before the signals weaken), 5 seeds: the true C/N0 at which each satellite's
//!   observations stop (the end of their first continuous run), mean over satellites and
//!   seeds: vector at least 3 dB below scalar.
//! - `drive.toml` at 45 dB-Hz: vector raw RMS within 10 % of scalar or better.
//! - `highdyn.toml` (10 g pull-up and push-over, 10 g turns, 40 g/s jerks) with its straight
//!   first segment lengthened from 2 s to 9 s, so that the manoeuvres start after the assisted
//!   first fix (the vector filter starts from it): vector keeps every channel (no loss of lock,
//!   no search); scalar's losses are printed beside it.

mod cli_run;
mod scenario_run;

use cli_run::gnssrx_json;
use gnssrx::io::rinex::obs::read_obs;
use gnssrx::observables::ObservationEpoch;
use gnssrx::sim::scenario::{Outage, Scenario};
use scenario_run::{scenario_file, simulate, tmp};
use serde_json::Value;
use std::collections::BTreeMap;
use std::path::Path;

/// Issue 12: vector raw RMS at most 10 % above scalar's.
const MAX_VECTOR_RMS_RATIO: f64 = 1.10;
/// Issue 12: every satellite tracked again within 1 s of the signals' return.
const MAX_RETURN_DELAY_S: f64 = 1.0;
/// Issue 12: the pseudorange of a satellite resuming after a 5 s blockage, against truth, m.
const MAX_RESUME_PSEUDORANGE_ERROR_M: f64 = 10.0;
/// A mean NIS this far from 1 (either way, as a factor) means the noise model is wrong.
const MAX_NIS_FACTOR: f64 = 3.0;
/// Issue 12: vector keeps lock at least this much below scalar's C/N0, dB.
const MIN_VECTOR_CN0_ADVANTAGE_DB: f64 = 3.0;
/// Start of the simulated files' week time, s (every scenario used starts there).
const START_TOW_S: f64 = 518_760.0;

/// `gnssrx process` of the simulated receiver `stem` in `sim`, assisted, in `mode`.
fn process(sim: &Path, stem: &str, mode: &str, out: &Path) -> Value {
    process_with(sim, stem, mode, "static", out)
}

/// As [`process`] with the vector filter's `dynamics` model.
fn process_with(sim: &Path, stem: &str, mode: &str, dynamics: &str, out: &Path) -> Value {
    let p = |f: String| sim.join(f).display().to_string();
    gnssrx_json([
        "process".to_string(),
        p(format!("{stem}.ci8")),
        "--truth".into(),
        p(format!("{stem}_truth.csv")),
        "--nav".into(),
        p("nav.rnx".into()),
        "--mode".into(),
        mode.into(),
        "--dynamics".into(),
        dynamics.into(),
        "--json".into(),
        "--quiet".into(),
        "--out".into(),
        out.display().to_string(),
    ])
}

fn f(v: &Value, path: &[&str]) -> f64 {
    let mut x = v;
    for k in path {
        x = &x[*k];
    }
    x.as_f64()
        .unwrap_or_else(|| panic!("{path:?} not a number: {x}"))
}

/// Per satellite (PRN), the epochs' file times (s from the start) at which it is observed.
fn observed_times(obs: &[ObservationEpoch]) -> BTreeMap<u8, Vec<f64>> {
    let mut m: BTreeMap<u8, Vec<f64>> = BTreeMap::new();
    for e in obs {
        for s in &e.sats {
            m.entry(s.prn.0)
                .or_default()
                .push(e.t_rx.tow_s() - START_TOW_S);
        }
    }
    m
}

/// `name` from testdata/scenarios with each `(from, to)` text replacement made (each must
/// match), written into `dir` and loaded.
fn edited_scenario(name: &str, edits: &[(&str, &str)], dir: &Path) -> Scenario {
    let mut text = std::fs::read_to_string(scenario_file(name)).unwrap();
    for (from, to) in edits {
        assert!(text.contains(from), "{name}: {from:?} not found");
        text = text.replacen(from, to, 1);
    }
    std::fs::create_dir_all(dir).unwrap();
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    Scenario::from_file(&p).unwrap()
}

/// Per tracked satellite: (PRN, lock losses, searches).
fn losses(j: &Value) -> Vec<(u64, u64, u64)> {
    j["satellites"]["tracked"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| {
            let n = |k: &str| c[k].as_u64().unwrap();
            (n("prn"), n("lock_losses"), n("searches"))
        })
        .collect()
}

/// The first time at or after `t` a satellite is observed.
fn first_at_or_after(times: &[f64], t: f64) -> Option<f64> {
    times.iter().copied().find(|&x| x >= t - 1e-6)
}

#[test]
fn vector_matches_or_beats_scalar_on_static12() {
    let sim = tmp("vector_static12_sim");
    let sc = Scenario::from_file(&scenario_file("static12.toml")).unwrap();
    simulate(&sc, &sim);
    let scalar = process(&sim, "rx", "scalar", &tmp("vector_static12_scalar"));
    let vector = process(&sim, "rx", "vector", &tmp("vector_static12_vector"));
    assert_eq!(vector["config"]["mode"], "vector");
    for k in ["horizontal_rms_m", "vertical_rms_m"] {
        let s = f(&scalar, &["stats_raw", k]);
        let v = f(&vector, &["stats_raw", k]);
        println!("static12 raw {k}: scalar {s:.3} m, vector {v:.3} m");
        assert!(
            v <= MAX_VECTOR_RMS_RATIO * s,
            "{k}: vector {v} vs scalar {s}"
        );
    }
    let tracked = vector["satellites"]["tracked"].as_array().unwrap();
    assert!(tracked.len() >= 10, "{tracked:?}");
    for c in tracked {
        let prn = &c["prn"];
        assert_eq!(c["searches"], 0, "G{prn}");
        assert_eq!(c["lock_losses"], 0, "G{prn}");
        let nis = f(c, &["innovations", "nis_mean"]);
        println!("G{prn}: mean NIS {nis:.2}, {}", c["innovations"]);
        assert!(
            nis < MAX_NIS_FACTOR && nis > 1.0 / MAX_NIS_FACTOR,
            "G{prn}: {nis}"
        );
    }
}

#[test]
fn vector_resumes_every_satellite_after_a_total_outage_without_a_search() {
    let sim = tmp("vector_outage_sim");
    let sc = Scenario::from_file(&scenario_file("outage.toml")).unwrap();
    let o = &sc.cn0.outage[0];
    let (blocked, back) = (o.start_s, o.start_s + o.duration_s);
    simulate(&sc, &sim);
    let mut delays: BTreeMap<&str, Vec<(u8, Option<f64>)>> = BTreeMap::new();
    for mode in ["scalar", "vector"] {
        let out = tmp(&format!("vector_outage_{mode}"));
        let j = process(&sim, "rx", mode, &out);
        let obs = read_obs(out.join("obs.rnx")).unwrap().epochs;
        let times = observed_times(&obs);
        let mut d = Vec::new();
        for (prn, ts) in &times {
            if ts.iter().any(|&t| t < blocked - 1.0) {
                d.push((*prn, first_at_or_after(ts, back).map(|t| t - back)));
            }
        }
        let searches: Vec<(u64, u64)> = j["satellites"]["tracked"]
            .as_array()
            .unwrap()
            .iter()
            .map(|c| (c["prn"].as_u64().unwrap(), c["searches"].as_u64().unwrap()))
            .collect();
        println!("{mode}: return delay per satellite (s) {d:?}; searches {searches:?}");
        if mode == "vector" {
            for (prn, n) in &searches {
                assert_eq!(*n, 0, "vector G{prn:02} searched");
            }
        }
        delays.insert(mode, d);
    }
    let v = &delays["vector"];
    assert!(v.len() >= 5, "{v:?}");
    for (prn, d) in v {
        let d = d.unwrap_or_else(|| panic!("G{prn:02} never observed again"));
        assert!(d <= MAX_RETURN_DELAY_S, "G{prn:02}: back after {d} s");
    }
}

#[test]
fn a_satellite_blocked_for_5_s_resumes_on_the_filter_without_a_search() {
    let sim = tmp("vector_one_blocked_sim");
    let mut sc = Scenario::from_file(&scenario_file("outage.toml")).unwrap();
    sc.duration_s = 26.0;
    let blocked_prn = 7u8;
    sc.cn0.outage = vec![Outage {
        start_s: 14.0,
        duration_s: 5.0,
        prns: vec![blocked_prn],
    }];
    let back = 19.0;
    simulate(&sc, &sim);
    let out = tmp("vector_one_blocked_vector");
    let j = process(&sim, "rx", "vector", &out);
    let c = j["satellites"]["tracked"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["prn"] == blocked_prn)
        .expect("the blocked satellite is tracked")
        .clone();
    assert_eq!(c["searches"], 0, "{c}");
    // Loss is declared after three 500 ms NWPR windows below 20 dB-Hz: the rest of the 5 s
    // is coasted.
    assert!(f(&c, &["coasted_s"]) >= 3.0, "{c}");
    let obs = read_obs(out.join("obs.rnx")).unwrap().epochs;
    let epoch = obs
        .iter()
        .find(|e| {
            e.t_rx.tow_s() - START_TOW_S >= back - 1e-6
                && e.sats.iter().any(|s| s.prn.0 == blocked_prn)
        })
        .expect("observed again");
    let t = epoch.t_rx.tow_s() - START_TOW_S;
    assert!(t - back <= MAX_RETURN_DELAY_S, "back at {t} s");
    let reference = epoch
        .sats
        .iter()
        .find(|s| s.prn.0 != blocked_prn)
        .expect("another satellite");
    let meas = |p: u8| {
        epoch
            .sats
            .iter()
            .find(|s| s.prn.0 == p)
            .unwrap()
            .pseudorange_m
    };
    let truth = truth_pseudoranges(&sim.join("rx_sats.csv"), t);
    let single_rx = meas(blocked_prn) - meas(reference.prn.0);
    let single_truth = truth[&blocked_prn] - truth[&reference.prn.0];
    let err = single_rx - single_truth;
    println!(
        "G{blocked_prn:02} back at {t:.1} s; pseudorange error against truth {err:.2} m (single difference with G{:02})",
        reference.prn.0
    );
    assert!(err.abs() <= MAX_RESUME_PSEUDORANGE_ERROR_M, "{err}");
}

/// The simulator's true pseudoranges at file time `t` (the nearest row of `*_sats.csv`).
fn truth_pseudoranges(path: &Path, t: f64) -> BTreeMap<u8, f64> {
    truth_column(path, t, "pseudorange_m")
}

/// Column `name` of the simulator's `*_sats.csv` per PRN at file time `t` (nearest row).
fn truth_column(path: &Path, t: f64, name: &str) -> BTreeMap<u8, f64> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |n: &str| header.iter().position(|h| *h == n).unwrap();
    let (ct, cp, cr) = (col("t_rx_s"), col("prn"), col(name));
    let mut best: BTreeMap<u8, (f64, f64)> = BTreeMap::new();
    for l in lines {
        let v: Vec<&str> = l.split(',').collect();
        let tt: f64 = v[ct].parse().unwrap();
        let prn: u8 = v[cp].parse().unwrap();
        let pr: f64 = v[cr].parse().unwrap();
        let e = best.entry(prn).or_insert((f64::INFINITY, 0.0));
        if (tt - t).abs() < e.0 {
            *e = ((tt - t).abs(), pr);
        }
    }
    best.into_iter().map(|(p, (_, pr))| (p, pr)).collect()
}

#[test]
fn vector_matches_or_beats_scalar_on_a_drive_at_45_dbhz() {
    let sim = tmp("vector_drive_sim");
    let sc = edited_scenario(
        "drive.toml",
        &[
            ("zenith_dbhz = 48.0", "dbhz = 45.0"),
            ("horizon_loss_db = 10.0", ""),
        ],
        &sim,
    );
    simulate(&sc, &sim);
    let scalar = process_with(
        &sim,
        "car",
        "scalar",
        "vehicle",
        &tmp("vector_drive_scalar"),
    );
    let vector = process_with(
        &sim,
        "car",
        "vector",
        "vehicle",
        &tmp("vector_drive_vector"),
    );
    for k in ["horizontal_rms_m", "vertical_rms_m"] {
        let s = f(&scalar, &["stats_raw", k]);
        let v = f(&vector, &["stats_raw", k]);
        println!("drive at 45 dB-Hz, raw {k}: scalar {s:.3} m, vector {v:.3} m");
        assert!(
            v <= MAX_VECTOR_RMS_RATIO * s,
            "{k}: vector {v} vs scalar {s}"
        );
    }
    println!(
        "velocity RMS: scalar {:.3} m/s, vector {:.3} m/s",
        f(&scalar, &["stats_raw", "velocity_rms_m_s"]),
        f(&vector, &["stats_raw", "velocity_rms_m_s"])
    );
}

#[test]
fn vector_keeps_every_channel_through_10_g_and_40_g_per_s() {
    let sim = tmp("vector_highdyn_sim");
    let sc = edited_scenario(
        "highdyn.toml",
        &[
            ("duration_s = 15.0", "duration_s = 22.0"),
            (
                "[[receiver.trajectory.segments]]\nduration_s = 2.0\n",
                "[[receiver.trajectory.segments]]\nduration_s = 9.0\n",
            ),
        ],
        &sim,
    );
    simulate(&sc, &sim);
    let scalar = process_with(
        &sim,
        "missile",
        "scalar",
        "aircraft",
        &tmp("vector_hd_scalar"),
    );
    let vector = process_with(
        &sim,
        "missile",
        "vector",
        "aircraft",
        &tmp("vector_hd_vector"),
    );
    let (s, v) = (losses(&scalar), losses(&vector));
    println!("highdyn (PRN, lock losses, searches): scalar {s:?}; vector {v:?}");
    assert!(v.len() >= 5, "{v:?}");
    for (prn, lost, searched) in &v {
        assert_eq!((*lost, *searched), (0, 0), "vector G{prn:02}");
    }
    println!(
        "raw horizontal RMS: scalar {:.1} m, vector {:.2} m",
        f(&scalar, &["stats_raw", "horizontal_rms_m"]),
        f(&vector, &["stats_raw", "horizontal_rms_m"])
    );
}

/// Per satellite, the end of its first continuous run of observations (no gap over 1 s), s
/// from the file start.
fn end_of_first_run(obs: &[ObservationEpoch]) -> BTreeMap<u8, f64> {
    observed_times(obs)
        .into_iter()
        .map(|(prn, ts)| {
            let mut last = ts[0];
            for &t in &ts[1..] {
                if t - last > 1.0 {
                    break;
                }
                last = t;
            }
            (prn, last)
        })
        .collect()
}

#[test]
fn vector_holds_lock_3_db_below_scalar_on_a_cn0_staircase() {
    let mut sums = BTreeMap::new();
    for seed in 1..=5u64 {
        let sim = tmp(&format!("vector_staircase_{seed}_sim"));
        let mut sc = edited_scenario(
            "cn0_staircase.toml",
            &[
                ("duration_s = 95.0", "duration_s = 48.0"),
                ("dbhz = 50.0", "dbhz = 36.0"),
                ("every_s = 5.0", "every_s = 4.0"),
            ],
            &sim,
        );
        sc.seed = seed;
        simulate(&sc, &sim);
        for mode in ["scalar", "vector"] {
            let out = tmp(&format!("vector_staircase_{seed}_{mode}"));
            process(&sim, "rx", mode, &out);
            let obs = read_obs(out.join("obs.rnx")).unwrap().epochs;
            let ends = end_of_first_run(&obs);
            let mut cn0s = Vec::new();
            for (prn, t) in &ends {
                let cn0 = truth_column(&sim.join("rx_sats.csv"), *t, "cn0_dbhz")[prn];
                cn0s.push((*prn, cn0));
            }
            println!("seed {seed} {mode}: C/N0 at loss of lock {cn0s:?}");
            let e: &mut (f64, usize) = sums.entry(mode).or_insert((0.0, 0));
            for (_, c) in cn0s {
                e.0 += c;
                e.1 += 1;
            }
        }
    }
    let mean = |m: &str| sums[m].0 / sums[m].1 as f64;
    let (s, v) = (mean("scalar"), mean("vector"));
    println!("mean C/N0 at loss of lock: scalar {s:.2} dB-Hz, vector {v:.2} dB-Hz");
    assert!(
        s - v >= MIN_VECTOR_CN0_ADVANTAGE_DB,
        "scalar {s}, vector {v}"
    );
}
