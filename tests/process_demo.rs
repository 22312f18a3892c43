//! End-to-end: the built-in scenario (shortened) simulated and processed by the `demo`
//! command, checked against named error budgets.
//!
//! The same 40 s run as the README's first command: no assisting navigation file, so the
//! first fix waits for LNAV subframes 1-3 of four satellites. The observation and navigation
//! files it writes are also read back by RTKLIB (an independent reader, see `rtklib/mod.rs`).

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

mod rtklib;

/// Issue 6 budgets for a static 40 s run at 45 dB-Hz with the atmosphere modelled and
/// corrected (the default scenario broadcasts the Klobuchar page in its first frame).
const MAX_SMOOTHED_HORIZONTAL_RMS_M: f64 = 0.3;
const MAX_RAW_HORIZONTAL_RMS_M: f64 = 1.0;
const MAX_RAW_VERTICAL_RMS_M: f64 = 2.0;
const MAX_VELOCITY_RMS_M_S: f64 = 0.05;
/// The demo starts 1 s before a frame boundary: subframes 1-3 of the first frame complete
/// the fourth satellite's ephemeris at about 19.08 s receive time (18 s of subframes plus the
/// 1 s lead and the travel time); the first fix must follow within 1 s (issue 11).
const MAX_TTFF_S: f64 = 20.1;
/// At least 20 s of fixes at 10 Hz in the 40 s run (issue 11), so the statistics are not
/// one short draw.
const MIN_FIXES: u64 = 200;
/// RTKLIB's single-point solution of our obs.rnx + nav.rnx against our raw solution at the
/// same epochs, 3-D. Both use broadcast Klobuchar and Saastamoinen; the difference is the
/// weighting (RTKLIB: its error model per elevation; gnssrx: elevation weights). Measured
/// 0.14 m; a misread observable or ephemeris field makes metres to kilometres.
const MAX_RTKLIB_POSITION_DIFF_M: f64 = 0.3;
/// Receive time (s of week) by which subframe 4 page 18 (the Klobuchar page: subframe 4 of
/// the frame that starts at 518 760 s) has been received, with the travel time.
const IONO_PAGE_RECEIVED_TOW_S: f64 = 518_784.2;
/// Observation values written with three decimals (RINEX F14.3).
const MAX_OBS_ROUNDTRIP: f64 = 1.5e-3;

/// The demo, run once for all tests of this file: its output folder and JSON summary.
fn demo() -> &'static (PathBuf, serde_json::Value) {
    static RUN: OnceLock<(PathBuf, serde_json::Value)> = OnceLock::new();
    RUN.get_or_init(|| {
        let out = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("process_demo");
        let _ = std::fs::remove_dir_all(&out);
        let o = Command::new(env!("CARGO_BIN_EXE_gnssrx"))
            .args(["demo", "--json", "--out"])
            .arg(&out)
            .output()
            .expect("run gnssrx demo");
        let stderr = String::from_utf8_lossy(&o.stderr);
        eprintln!("{stderr}");
        assert_eq!(o.status.code(), Some(0), "demo failed: {stderr}");
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("one JSON document");
        (out, v)
    })
}

#[test]
fn demo_runs_end_to_end_with_named_budgets() {
    let (out, v) = demo();
    let tracked = v["satellites"]["tracked"].as_array().unwrap();
    assert!(tracked.len() >= 5, "tracked {}", tracked.len());
    let ttff = v["ttff_s"].as_f64().expect("a first fix");
    assert!(ttff <= MAX_TTFF_S, "TTFF {ttff} s");
    let fixes = v["fixes"].as_u64().expect("fix count");
    assert!(fixes >= MIN_FIXES, "{fixes} fixes");
    let h = v["stats"]["horizontal_rms_m"].as_f64().unwrap();
    let hr = v["stats_raw"]["horizontal_rms_m"].as_f64().unwrap();
    let vr = v["stats_raw"]["vertical_rms_m"].as_f64().unwrap();
    let vel = v["stats_raw"]["velocity_rms_m_s"].as_f64().unwrap();
    eprintln!(
        "TTFF {ttff:.1} s, H RMS smoothed {h:.2} m raw {hr:.2} m, raw V RMS {vr:.2} m, velocity RMS {vel:.3} m/s"
    );
    assert!(
        h <= MAX_SMOOTHED_HORIZONTAL_RMS_M,
        "smoothed horizontal RMS {h} m"
    );
    assert!(hr <= MAX_RAW_HORIZONTAL_RMS_M, "raw horizontal RMS {hr} m");
    assert!(vr <= MAX_RAW_VERTICAL_RMS_M, "raw vertical RMS {vr} m");
    assert!(vel <= MAX_VELOCITY_RMS_M_S, "velocity RMS {vel} m/s");
    for sat in tracked {
        assert!(sat["ephemeris"].as_bool().unwrap(), "no ephemeris: {sat}");
    }
    for f in [
        "obs.rnx",
        "nav.rnx",
        "pvt.csv",
        "pvt.nmea",
        "pvt.gpx",
        "pvt.kml",
        "summary.json",
    ] {
        assert!(out.join("rx").join(f).exists(), "{f} missing");
    }
    let nmea = std::fs::read_to_string(out.join("rx/pvt.nmea")).unwrap();
    for line in nmea.lines() {
        gnssrx::report::nmea::validate(line).unwrap();
    }
    let obs = gnssrx::io::rinex::obs::read_obs(out.join("rx/obs.rnx")).expect("read back obs");
    assert!(!obs.epochs.is_empty());
    let nav = gnssrx::io::rinex::nav::read_nav(&out.join("rx/nav.rnx")).expect("read back nav");
    assert!(nav.ephemerides.len() >= 4);
}

/// Raw solutions of pvt.csv: (tow s, ECEF m).
fn raw_solutions(csv: &Path) -> Vec<(f64, [f64; 3])> {
    std::fs::read_to_string(csv)
        .unwrap()
        .lines()
        .skip(1)
        .filter(|l| l.ends_with(",raw"))
        .map(|l| {
            let f: Vec<f64> = l.split(',').take(5).map(|x| x.parse().unwrap()).collect();
            (f[1], [f[2], f[3], f[4]])
        })
        .collect()
}

#[test]
fn rtklib_solves_the_process_outputs_like_gnssrx() {
    let Some(exe) = rtklib::tool("rnx2rtkp") else {
        return;
    };
    let (out, _) = demo();
    let rx = out.join("rx");
    let obs = gnssrx::io::rinex::obs::read_obs(rx.join("obs.rnx")).unwrap();
    let rtk = rtklib::rnx2rtkp_spp(
        &exe,
        &rx.join("obs.rnx"),
        &rx.join("nav.rnx"),
        10.0,
        &out.join("rtklib"),
    );
    // nav.rnx holds every tracked satellite's ephemeris, valid over the whole file: RTKLIB
    // solves every epoch of obs.rnx with all its satellites (gnssrx solves only once the
    // ephemerides are decoded, near the end).
    assert_eq!(rtk.len(), obs.epochs.len());
    for (r, e) in rtk.iter().zip(&obs.epochs) {
        assert_eq!(r.quality, 5, "single-point solution at {}", r.tow_s);
        assert_eq!(r.satellites, e.sats.len(), "satellites at {}", r.tow_s);
    }
    let ours = raw_solutions(&rx.join("pvt.csv"));
    assert!(!ours.is_empty());
    let mut worst: f64 = 0.0;
    let mut compared = 0;
    // Before subframe 4 page 18 arrives gnssrx uses the default Klobuchar coefficients and
    // RTKLIB the broadcast ones of nav.rnx's header: compare from then on.
    for (tow, p) in ours.iter().filter(|(t, _)| *t >= IONO_PAGE_RECEIVED_TOW_S) {
        compared += 1;
        // RTKLIB prints the solution time (receiver time minus clock bias) to 1 ms.
        let r = rtk
            .iter()
            .find(|r| (r.tow_s - tow).abs() < 1.5e-3)
            .unwrap_or_else(|| panic!("no RTKLIB solution at tow {tow}"));
        let d = (0..3)
            .map(|i| (r.ecef_m[i] - p[i]).powi(2))
            .sum::<f64>()
            .sqrt();
        worst = worst.max(d);
    }
    eprintln!("RTKLIB vs gnssrx: {compared} common epochs, worst 3-D difference {worst:.3} m");
    assert!(compared >= 100, "{compared} epochs compared");
    assert!(worst <= MAX_RTKLIB_POSITION_DIFF_M, "{worst} m");
}

#[test]
fn rtklib_convbin_reads_the_process_outputs_with_the_same_values() {
    use gnssrx::io::rinex::nav::read_nav;
    use gnssrx::io::rinex::obs::read_obs;
    let Some(exe) = rtklib::tool("convbin") else {
        return;
    };
    let (out, _) = demo();
    let rx = out.join("rx");
    let dir = out.join("convbin");

    // Observations: every epoch and satellite, every value, through RTKLIB's reader and writer.
    let ours = read_obs(rx.join("obs.rnx")).unwrap();
    let back = read_obs(rtklib::convbin_rewrite(
        &exe,
        &rx.join("obs.rnx"),
        false,
        &dir,
    ))
    .unwrap();
    assert_eq!(back.epochs.len(), ours.epochs.len());
    let mut seen = std::collections::HashSet::new();
    for (a, b) in ours.epochs.iter().zip(&back.epochs) {
        assert!(a.t_rx.seconds_since(b.t_rx).abs() < 1e-7);
        assert_eq!(a.sats.len(), b.sats.len());
        for (x, y) in a.sats.iter().zip(&b.sats) {
            assert_eq!(x.prn, y.prn);
            let close = |p: Option<f64>, q: Option<f64>| match (p, q) {
                (Some(p), Some(q)) => (p - q).abs() <= MAX_OBS_ROUNDTRIP,
                (p, q) => p == q,
            };
            assert!((x.pseudorange_m - y.pseudorange_m).abs() <= MAX_OBS_ROUNDTRIP);
            assert!(
                close(x.carrier_phase_cycles, y.carrier_phase_cycles),
                "{x:?} {y:?}"
            );
            assert!(close(x.doppler_hz, y.doppler_hz), "{x:?} {y:?}");
            assert!(close(x.cn0_dbhz, y.cn0_dbhz), "{x:?} {y:?}");
            // RTKLIB sets the slip bit on a satellite's first epoch; compare the rest.
            if !seen.insert(x.prn) {
                assert_eq!(x.lli, y.lli, "{x:?} {y:?}");
            }
        }
    }

    // Navigation: every ephemeris field.
    let nav = read_nav(&rx.join("nav.rnx")).unwrap();
    let back = read_nav(&rtklib::convbin_rewrite(
        &exe,
        &rx.join("nav.rnx"),
        true,
        &dir,
    ))
    .unwrap();
    assert_eq!(back.ephemerides.len(), nav.ephemerides.len());
    for (a, b) in nav.ephemerides.iter().zip(&back.ephemerides) {
        assert_eq!(
            (a.prn, a.week, a.iode, a.iodc, a.health),
            (b.prn, b.week, b.iode, b.iodc, b.health)
        );
        let fields = |e: &gnssrx::navdata::Ephemeris| {
            [
                e.toe_s,
                e.toc_s,
                e.af0_s,
                e.af1_s_s,
                e.af2_s_s2,
                e.tgd_s,
                e.sqrt_a_m,
                e.e,
                e.i0_rad,
                e.omega0_rad,
                e.omega_rad,
                e.m0_rad,
                e.delta_n_rad_s,
                e.omega_dot_rad_s,
                e.idot_rad_s,
                e.cuc_rad,
                e.cus_rad,
                e.crc_m,
                e.crs_m,
                e.cic_rad,
                e.cis_rad,
            ]
        };
        for (k, (x, y)) in fields(a).iter().zip(fields(b)).enumerate() {
            // Both files carry 12 significant digits.
            assert!(
                (x - y).abs() <= 1e-11 * x.abs().max(1e-12),
                "{:?} field {k}: {x} vs {y}",
                a.prn
            );
        }
    }
}
