//! The RINEX observation reader on real files from other receivers (shared test data):
//! GEONET RINEX 2.10 (Trimble 5700, teqc) and RINEX 3.04 from RTKLIB convbin (u-blox, NovAtel,
//! Javad; mixed GPS/GLONASS/SBAS/QZSS, of which only GPS is kept).

use gnssrx::io::rinex::obs::read_obs;
use gnssrx::signal::Prn;
use gnssrx::testkit::shared_testdata;
use gnssrx::time::{CalendarTime, GpsTime};

mod rtklib;

#[test]
fn gsi_rover_rinex2() {
    let Some(path) = shared_testdata("rinex/gsi/07590920.05o") else {
        return;
    };
    let f = read_obs(&path).unwrap();
    assert_eq!(f.header.gps_obs_types, ["L1", "C1", "L2", "P2"]);
    assert_eq!(f.header.interval_s, Some(30.0));
    let p = f.header.approx_position.unwrap().to_array();
    assert_eq!(p, [-3976219.5082, 3382372.5671, 3652512.9849]);
    let t0 = GpsTime::from_utc(CalendarTime::new(2005, 4, 2, 0, 0, 0.0), 0);
    assert_eq!(f.header.time_of_first_obs, Some(t0));
    // 120 epochs, 30 s apart (README).
    assert_eq!(f.epochs.len(), 120);
    for (k, e) in f.epochs.iter().enumerate() {
        // Epoch tags drift from nominal by up to 5 ms (receiver clock; e.g. 00:09:30.001).
        assert!((e.t_rx.seconds_since(t0) - 30.0 * k as f64).abs() <= 5.001e-3);
        assert!(e.sats.len() >= 6, "epoch {k}: {} satellites", e.sats.len());
    }
    let e0 = &f.epochs[0];
    let prns: Vec<u8> = e0.sats.iter().map(|s| s.prn.0).collect();
    assert_eq!(prns, [3, 7, 8, 11, 19, 20, 24, 28]);
    let s = e0.sats[0];
    assert_eq!(s.prn, Prn(3));
    assert_eq!(s.pseudorange_m, 24767686.375);
    assert_eq!(s.carrier_phase_cycles, Some(55923622.160));
    assert_eq!(s.lli, 0);
}

#[test]
fn rinex3_mixed_files_keep_gps_only() {
    // (file, GPS satellites at the first epoch as listed in the file)
    let cases = [
        ("rinex/rcv/ubx_20080526.obs", 9usize),
        ("rinex/rcv/oemv_200911218.obs", 9),
        ("rinex/rcv/javad_20110115.obs", 12),
    ];
    for (name, gps_first) in cases {
        let Some(path) = shared_testdata(name) else {
            return;
        };
        let f = read_obs(&path).unwrap();
        assert!(f.header.version >= 3.0);
        assert_eq!(f.header.gps_obs_types[0], "C1C", "{name}");
        assert!(f.header.approx_position.is_some());
        assert!(!f.epochs.is_empty());
        assert_eq!(f.epochs[0].sats.len(), gps_first, "{name}");
        assert_eq!(Some(f.epochs[0].t_rx), f.header.time_of_first_obs, "{name}");
        for e in &f.epochs {
            for s in &e.sats {
                assert!((1..=32).contains(&s.prn.0));
                assert!((1.5e7..3.0e7).contains(&s.pseudorange_m), "{name}: {:?}", s);
            }
        }
        let steps: Vec<f64> = f
            .epochs
            .windows(2)
            .map(|w| w[1].t_rx.seconds_since(w[0].t_rx))
            .collect();
        assert!(
            steps.iter().all(|d| *d > 0.0),
            "{name}: epochs not increasing"
        );
    }
}

#[test]
fn gsi_through_the_rinex305_writer_and_back() {
    use gnssrx::io::rinex::obs::{parse_obs, write_obs_v305, ObsWriterHeader};
    let Some(path) = shared_testdata("rinex/gsi/07590920.05o") else {
        return;
    };
    let f = read_obs(&path).unwrap();
    let out = std::env::temp_dir().join(format!("gnssrx_obs305_{}.obs", std::process::id()));
    let header = ObsWriterHeader {
        marker_name: "0759".into(),
        approx_position: f.header.approx_position,
        interval_s: f.header.interval_s,
        ..Default::default()
    };
    write_obs_v305(&out, &header, &f.epochs).unwrap();
    let text = std::fs::read_to_string(&out).unwrap();
    let back = parse_obs(&text, &out).unwrap();
    assert_eq!(back.header.version, 3.05);
    assert_eq!(back.header.approx_position, f.header.approx_position);
    assert_eq!(back.epochs.len(), f.epochs.len());
    for (a, b) in back.epochs.iter().zip(&f.epochs) {
        // Epoch times are written to 0.1 us (F11.7).
        assert!(a.t_rx.seconds_since(b.t_rx).abs() < 1e-7);
        let mut bs = b.sats.clone();
        bs.sort_by_key(|s| s.prn);
        assert_eq!(a.sats.len(), bs.len());
        for (x, y) in a.sats.iter().zip(&bs) {
            assert_eq!(x.prn, y.prn);
            assert!((x.pseudorange_m - y.pseudorange_m).abs() < 5e-4);
            match (x.carrier_phase_cycles, y.carrier_phase_cycles) {
                (Some(p), Some(q)) => assert!((p - q).abs() < 5e-4),
                (p, q) => assert_eq!(p, q),
            }
            assert_eq!(x.lli, y.lli);
        }
    }
    std::fs::remove_file(&out).ok();
}

/// Independent reader: RTKLIB's `rnx2rtkp` solves the file written by gnssrx exactly as it
/// solves the original RINEX 2.10 file (measured: identical positions at all 115 epochs).
/// Needs RTKLIB on PATH (Debian: `apt-get install rtklib`, which `.ci/run` does); under CI a
/// missing tool fails the test.
#[test]
fn rtklib_reads_the_rinex305_writer_output() {
    use gnssrx::io::rinex::obs::{write_obs_v305, ObsWriterHeader};
    let Some(exe) = rtklib::tool("rnx2rtkp") else {
        return;
    };
    let (Some(obs), Some(nav)) = (
        shared_testdata("rinex/gsi/07590920.05o"),
        shared_testdata("rinex/gsi/07590920.05n"),
    ) else {
        return;
    };
    let dir = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("pvt_obs_files_rtklib");
    std::fs::create_dir_all(&dir).unwrap();
    let f = read_obs(&obs).unwrap();
    let written = dir.join("0759.obs");
    let header = ObsWriterHeader {
        marker_name: "0759".into(),
        approx_position: f.header.approx_position,
        interval_s: f.header.interval_s,
        ..Default::default()
    };
    write_obs_v305(&written, &header, &f.epochs).unwrap();
    let original = rtklib::rnx2rtkp_spp(&exe, &obs, &nav, 15.0, &dir.join("orig"));
    let ours = rtklib::rnx2rtkp_spp(&exe, &written, &nav, 15.0, &dir.join("ours"));
    assert_eq!(original.len(), 115);
    assert_eq!(original.len(), ours.len());
    for (a, b) in original.iter().zip(&ours) {
        assert_eq!((a.week, a.tow_s), (b.week, b.tow_s));
        assert_eq!(a.ecef_m, b.ecef_m, "at {} s", a.tow_s);
        assert_eq!(a.satellites, b.satellites, "at {} s", a.tow_s);
    }
}
