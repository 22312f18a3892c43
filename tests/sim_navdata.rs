//! The simulator's navigation file (`nav.rnx` beside the IF files) and the health it
//! broadcasts.
//!
//! - `nav.rnx` read back with the project's RINEX reader holds, for every simulated
//!   satellite, the ephemeris its signal carries: equal to what the receiver's `FrameDecoder`
//!   decodes from the simulated bit stream (to RINEX print precision) and to the ephemeris the
//!   simulator encoded (within half an LNAV LSB, IS-GPS-200 Table 20-III); the header carries
//!   the subframe 4 page 18 ionosphere and UTC parameters.
//! - With the constellation from `brdc0010.22n` (`static12.toml`) every written ephemeris
//!   agrees with its source record to the LNAV LSB.
//! - `[satellites] unhealthy` and a RINEX record's health 63 (G11 in `channels13.toml`) reach
//!   subframe 1 and `nav.rnx`.
//! - RTKLIB (when installed; required under CI): `convbin` reads nav.rnx with the same values
//!   and `rnx2rtkp` solves a position from it with pseudoranges from the simulator's truth.

mod cli_run;
mod rtklib;

use gnssrx::io::rinex::nav::{read_nav, NavFile};
use gnssrx::io::rinex::obs::{write_obs_v305, ObsWriterHeader};
use gnssrx::navdata::lnav::{FrameDecoder, NavEvent};
use gnssrx::navdata::{Ephemeris, IonoParams, UtcParams};
use gnssrx::observables::{ObservationEpoch, SatObservation};
use gnssrx::sim::navbits::lnav_bits;
use gnssrx::sim::run::{simulate_to_dir, simulate_to_memory, Simulation, NAV_FILE};
use gnssrx::sim::scenario::Scenario;
use gnssrx::testkit::shared_testdata;
use gnssrx::units::SampleIndex;
use std::ffi::OsStr;
use std::path::{Path, PathBuf};

/// The ICD's pi for semicircles (IS-GPS-200 20.3.3.4.3), as the LNAV table uses it.
use gnssrx::navdata::lnav::table::GPS_PI;
/// Relative print precision of a RINEX D19.12 value (12 significant digits, with margin).
const RINEX_RELATIVE_PRECISION: f64 = 1e-11;
/// rnx2rtkp's single-point position from nav.rnx and the simulator's truth pseudoranges
/// against the truth position, m (broadcast Klobuchar and Saastamoinen corrections against
/// the simulator's own models of the same: a few metres at most).
const MAX_RTKLIB_POSITION_ERR_M: f64 = 10.0;

fn scenarios_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("testdata/scenarios")
}

fn out_dir(name: &str) -> PathBuf {
    let d = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("sim_navdata_{name}"));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn short(name: &str, seconds: f64) -> Scenario {
    let mut sc = Scenario::from_file(&scenarios_dir().join(format!("{name}.toml"))).unwrap();
    sc.duration_s = seconds;
    sc.output.sample_rate_hz = 2.0e6;
    sc
}

/// Every floating-point field of an ephemeris with its LNAV LSB in SI units
/// (IS-GPS-200 Table 20-III; semicircles times the ICD's pi).
fn fields(e: &Ephemeris) -> [(&'static str, f64, f64); 21] {
    let sc = GPS_PI;
    let p = |k: i32| 2f64.powi(k);
    [
        ("toe_s", e.toe_s, 16.0),
        ("toc_s", e.toc_s, 16.0),
        ("af0_s", e.af0_s, p(-31)),
        ("af1_s_s", e.af1_s_s, p(-43)),
        ("af2_s_s2", e.af2_s_s2, p(-55)),
        ("tgd_s", e.tgd_s, p(-31)),
        ("sqrt_a_m", e.sqrt_a_m, p(-19)),
        ("e", e.e, p(-33)),
        ("i0_rad", e.i0_rad, p(-31) * sc),
        ("omega0_rad", e.omega0_rad, p(-31) * sc),
        ("omega_rad", e.omega_rad, p(-31) * sc),
        ("m0_rad", e.m0_rad, p(-31) * sc),
        ("delta_n_rad_s", e.delta_n_rad_s, p(-43) * sc),
        ("omega_dot_rad_s", e.omega_dot_rad_s, p(-43) * sc),
        ("idot_rad_s", e.idot_rad_s, p(-43) * sc),
        ("cuc_rad", e.cuc_rad, p(-29)),
        ("cus_rad", e.cus_rad, p(-29)),
        ("cic_rad", e.cic_rad, p(-29)),
        ("cis_rad", e.cis_rad, p(-29)),
        ("crc_m", e.crc_m, p(-5)),
        ("crs_m", e.crs_m, p(-5)),
    ]
}

fn integers(e: &Ephemeris) -> (u8, i32, u16, u16, u8, u8, u8) {
    (
        e.prn.0,
        e.week,
        e.iode,
        e.iodc,
        e.health,
        e.ura_index,
        e.fit_interval_flag,
    )
}

/// Largest |a - b| / LSB over the fields (the integer fields must be equal).
fn worst_lsb(a: &Ephemeris, b: &Ephemeris) -> (f64, &'static str) {
    assert_eq!(integers(a), integers(b), "{a:?}\n{b:?}");
    fields(a)
        .iter()
        .zip(fields(b))
        .map(|(&(name, x, lsb), (_, y, _))| ((x - y).abs() / lsb, name))
        .fold((0.0, ""), |acc, v| if v.0 > acc.0 { v } else { acc })
}

/// Equal to RINEX print precision (values that went through a D19.12 field).
fn assert_printed_equal(a: &Ephemeris, b: &Ephemeris) {
    assert_eq!(integers(a), integers(b), "{a:?}\n{b:?}");
    for (&(name, x, _), (_, y, _)) in fields(a).iter().zip(fields(b)) {
        assert!(
            (x - y).abs() <= RINEX_RELATIVE_PRECISION * x.abs().max(1e-300),
            "PRN {} {name}: {x} vs {y}",
            a.prn.0
        );
    }
}

/// What the receiver's decoder gets from 30 subframes of a satellite's simulated message
/// (the function and inputs the simulator uses, long enough for page 18).
fn decode_broadcast(sim: &Simulation, eph: &Ephemeris) -> (Ephemeris, IonoParams, UtcParams) {
    let bits = lnav_bits(
        eph,
        &sim.constellation,
        &sim.iono,
        &sim.utc,
        sim.nav_start,
        30,
        sim.scenario.subframes_4_5,
    )
    .unwrap();
    let mut dec = FrameDecoder::new(eph.prn, sim.nav_start);
    let (mut e, mut i, mut u) = (None, None, None);
    for (k, b) in bits.iter().enumerate() {
        for ev in dec.push(*b < 0, SampleIndex(k as u64)) {
            match ev {
                NavEvent::Ephemeris(x) => e = e.or(Some(x)),
                NavEvent::Iono(x) => i = i.or(Some(x)),
                NavEvent::Utc(x) => u = u.or(Some(x)),
                _ => {}
            }
        }
    }
    (
        e.expect("an ephemeris from 30 subframes"),
        i.expect("page 18 ionosphere within 30 subframes"),
        u.expect("page 18 UTC within 30 subframes"),
    )
}

fn simulate(sc: &Scenario, name: &str) -> (Simulation, NavFile, PathBuf) {
    let dir = out_dir(name);
    let summary = simulate_to_dir(sc, None, &dir, &mut |_, _| {}).unwrap();
    let path = dir.join(NAV_FILE);
    assert!(
        summary.files.iter().any(|f| Path::new(f) == path.as_path()),
        "{:?}",
        summary.files
    );
    let nav = read_nav(&path).unwrap_or_else(|e| panic!("{e}"));
    (Simulation::new(sc).unwrap(), nav, dir)
}

#[test]
fn nav_rnx_holds_what_the_signals_carry() {
    let sc = short("static", 0.02);
    let (sim, nav, _) = simulate(&sc, "static");
    assert_eq!(nav.ephemerides.len(), sim.satellites.len());
    assert!(sim.satellites.len() >= 6);
    let (mut worst, mut worst_field) = (0.0f64, "");
    for (s, written) in sim.satellites.iter().zip(&nav.ephemerides) {
        let (decoded, iono, utc) = decode_broadcast(&sim, &s.eph);
        // nav.rnx = the decoder's reading of the signal, to print precision.
        assert_printed_equal(written, &decoded);
        // ... = what the simulator encoded, within half an LSB of every field.
        let (w, f) = worst_lsb(written, &s.eph);
        if w > worst {
            (worst, worst_field) = (w, f);
        }
        // Header: subframe 4 page 18 as decoded.
        let written_iono = nav.iono.expect("IONOSPHERIC CORR");
        for k in 0..4 {
            let close = |a: f64, b: f64| (a - b).abs() <= 1e-4 * b.abs().max(1e-30);
            assert!(close(written_iono.alpha[k], iono.alpha[k]), "alpha{k}");
            assert!(close(written_iono.beta[k], iono.beta[k]), "beta{k}");
            // The broadcast alpha/beta are the simulator's within an LSB (alpha0 2^-30 s ...).
            let lsb_a = 2f64.powi([-30, -27, -24, -24][k]);
            let lsb_b = 2f64.powi([11, 14, 16, 16][k]);
            assert!((iono.alpha[k] - sim.iono.alpha[k]).abs() <= lsb_a / 2.0 + 1e-20);
            assert!((iono.beta[k] - sim.iono.beta[k]).abs() <= lsb_b / 2.0 + 1e-6);
        }
        let written_utc = nav.utc.expect("TIME SYSTEM CORR");
        // GPUT prints A0 with 10 and A1 with 9 significant digits.
        assert!((written_utc.a0_s - utc.a0_s).abs() <= 1e-9 * utc.a0_s.abs() + 1e-30);
        assert!((written_utc.a1_s_s - utc.a1_s_s).abs() <= 1e-8 * utc.a1_s_s.abs() + 1e-30);
        assert_eq!(written_utc.tot_s, utc.tot_s);
        assert_eq!(written_utc.wnt, utc.wnt);
        assert_eq!(
            (written_utc.delta_t_ls_s, written_utc.delta_t_lsf_s),
            (utc.delta_t_ls_s, utc.delta_t_lsf_s)
        );
        assert_eq!(nav.leap_seconds, Some(sim.utc.delta_t_ls_s));
    }
    eprintln!("nav.rnx vs encoded ephemerides: worst {worst:.3} LSB ({worst_field})");
    assert!(worst <= 0.5 + 1e-6, "{worst} LSB in {worst_field}");
}

#[test]
fn static12_ephemerides_agree_with_the_source_rinex_to_the_lsb() {
    let Some(source_path) = shared_testdata("rinex/brdc0010.22n") else {
        return;
    };
    let sc = short("static12", 0.02);
    let (sim, nav, _) = simulate(&sc, "static12");
    let source = read_nav(&source_path).unwrap();
    assert_eq!(nav.ephemerides.len(), 11);
    let mut worst = (0.0f64, "");
    for written in &nav.ephemerides {
        let src = source
            .ephemerides
            .iter()
            .find(|e| e.prn == written.prn && e.toe_s == written.toe_s && e.iode == written.iode)
            .unwrap_or_else(|| panic!("no source record for {written:?}"));
        let w = worst_lsb(written, src);
        if w.0 > worst.0 {
            worst = w;
        }
        // The IONOSPHERIC CORR and UTC of the file, to the LNAV LSB.
        let (a, b) = (nav.iono.unwrap(), source.iono.unwrap());
        assert!((a.alpha[0] - b.alpha[0]).abs() <= 2f64.powi(-30));
        assert!((a.beta[3] - b.beta[3]).abs() <= 2f64.powi(16));
        let (u, v) = (nav.utc.unwrap(), source.utc.unwrap());
        assert!((u.a0_s - v.a0_s).abs() <= 2f64.powi(-30));
        assert!((u.a1_s_s - v.a1_s_s).abs() <= 2f64.powi(-50));
        assert_eq!((u.tot_s, u.wnt), (v.tot_s, v.wnt));
    }
    eprintln!(
        "static12 nav.rnx vs brdc0010.22n: worst {:.3} LSB ({})",
        worst.0, worst.1
    );
    assert!(worst.0 <= 1.0, "{} LSB in {}", worst.0, worst.1);
    assert_eq!(sim.satellites.len(), 11);
}

/// Health 63 in subframe 1 of a listed PRN (and only of it), and in nav.rnx.
#[test]
fn unhealthy_prns_broadcast_health_63() {
    let mut sc = short("static", 0.02);
    let probe = Simulation::new(&sc).unwrap();
    let target = probe.satellites[1].eph.prn.0;
    sc.satellites.unhealthy = vec![target];
    let (sim, nav, _) = simulate(&sc, "unhealthy");
    for (s, written) in sim.satellites.iter().zip(&nav.ephemerides) {
        let expected = if s.eph.prn.0 == target { 63 } else { 0 };
        let (decoded, _, _) = decode_broadcast(&sim, &s.eph);
        assert_eq!(decoded.health, expected, "PRN {}", s.eph.prn.0);
        assert_eq!(written.health, expected, "PRN {}", s.eph.prn.0);
    }
    // The signal is still transmitted (it is among the simulated satellites).
    assert!(sim.satellites.iter().any(|s| s.eph.prn.0 == target));
    // A PRN outside the constellation is an error naming the field.
    sc.satellites.unhealthy = vec![31];
    let e = Simulation::new(&sc).err().expect("PRN 31 is not nominal");
    assert!(e.to_string().contains("satellites.unhealthy"), "{e}");
}

/// brdc0010.22n gives G11 health 63: channels13 simulates 13 satellites, G11 among them with
/// that health in subframe 1 and in nav.rnx.
#[test]
fn rinex_health_is_kept_g11_in_channels13() {
    if shared_testdata("rinex/brdc0010.22n").is_none() {
        return;
    }
    let sc = short("channels13", 0.02);
    let (sim, nav, _) = simulate(&sc, "channels13");
    let prns: Vec<u8> = sim.satellites.iter().map(|s| s.eph.prn.0).collect();
    assert_eq!(
        prns,
        [2, 3, 4, 6, 9, 11, 12, 17, 19, 20, 25, 29, 31],
        "the satellites the file's header lists"
    );
    for s in &sim.satellites {
        let expected = if s.eph.prn.0 == 11 { 63 } else { 0 };
        let (decoded, _, _) = decode_broadcast(&sim, &s.eph);
        assert_eq!(decoded.health, expected, "PRN {}", s.eph.prn.0);
    }
    let g11 = nav.ephemerides.iter().find(|e| e.prn.0 == 11).unwrap();
    assert_eq!(g11.health, 63);
    // Above the mask for the whole run (elevation at the start), transmitted like the others.
    let summary = sim.satellite_summary();
    assert!(summary
        .iter()
        .all(|s| s.elevation_deg > 5.0 && s.cn0_dbhz == 45.0));
}

/// `gnssrx simulate` on (a 0.05 s copy of) static.toml lists DIR/nav.rnx in `--json` files.
#[test]
fn simulate_cli_writes_nav_rnx() {
    let dir = out_dir("cli");
    std::fs::create_dir_all(&dir).unwrap();
    let text = std::fs::read_to_string(scenarios_dir().join("static.toml"))
        .unwrap()
        .replace("duration_s = 40.0", "duration_s = 0.05");
    let scenario = dir.join("static_short.toml");
    std::fs::write(&scenario, text).unwrap();
    let out = dir.join("out");
    let v = cli_run::gnssrx_json([
        OsStr::new("simulate"),
        scenario.as_os_str(),
        OsStr::new("--out"),
        out.as_os_str(),
        OsStr::new("--json"),
    ]);
    let nav = out.join("nav.rnx");
    assert!(
        v["files"]
            .as_array()
            .unwrap()
            .iter()
            .any(|f| f.as_str() == Some(nav.to_str().unwrap())),
        "{v}"
    );
    let n = v["satellites"].as_array().unwrap().len();
    assert_eq!(read_nav(&nav).unwrap().ephemerides.len(), n);
}

#[test]
fn rtklib_reads_nav_rnx_and_solves_with_it() {
    let (Some(convbin), Some(rnx2rtkp)) = (rtklib::tool("convbin"), rtklib::tool("rnx2rtkp"))
    else {
        return;
    };
    let mut sc = short("static", 3.0);
    sc.truth.satellite_rate_hz = 1.0;
    let (_, nav, dir) = simulate(&sc, "rtklib");
    let nav_path = dir.join(NAV_FILE);
    // convbin: the same ephemerides, field by field, after RTKLIB's reader and writer.
    let back = read_nav(&rtklib::convbin_rewrite(
        &convbin,
        &nav_path,
        true,
        &dir.join("convbin"),
    ))
    .unwrap();
    assert_eq!(back.ephemerides.len(), nav.ephemerides.len());
    for (a, b) in nav.ephemerides.iter().zip(&back.ephemerides) {
        assert_printed_equal(a, b);
    }
    // rnx2rtkp: a single-point solution from nav.rnx and the truth pseudoranges.
    let (_, truth) = simulate_to_memory(&sc).unwrap();
    let start = truth.start.unwrap();
    let rows = &truth.antennas[0].satellites;
    let mut epochs: Vec<ObservationEpoch> = Vec::new();
    for r in rows {
        let t = start.add_seconds(r.t_rx_s);
        if epochs.last().map(|e| e.t_rx) != Some(t) {
            epochs.push(ObservationEpoch {
                t_rx: t,
                sample: None,
                sats: Vec::new(),
            });
        }
        let e = epochs.last_mut().unwrap();
        e.sats.push(SatObservation {
            prn: r.prn,
            pseudorange_m: r.pseudorange_m,
            carrier_phase_cycles: None,
            doppler_hz: Some(r.doppler_hz),
            cn0_dbhz: r.cn0_dbhz,
            lli: 0,
        });
    }
    let obs = dir.join("truth.obs");
    write_obs_v305(&obs, &ObsWriterHeader::default(), &epochs).unwrap();
    let sols = rtklib::rnx2rtkp_spp(&rnx2rtkp, &obs, &nav_path, 5.0, &dir.join("rnx2rtkp"));
    assert_eq!(sols.len(), epochs.len(), "a solution per epoch");
    let rx = truth.receivers[0].1[0].position.xyz_m;
    for s in &sols {
        let d = ((s.ecef_m[0] - rx.x).powi(2)
            + (s.ecef_m[1] - rx.y).powi(2)
            + (s.ecef_m[2] - rx.z).powi(2))
        .sqrt();
        assert!(d <= MAX_RTKLIB_POSITION_ERR_M, "{d} m at {}", s.tow_s);
    }
}
