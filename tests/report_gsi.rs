//! Report outputs from real data: the GEONET rover 0759 (RINEX 2.10, 2005-04-02 00:00-00:59:30
//! GPS time, 30 s) solved with its broadcast ephemerides; NMEA, GPX, KML and every PVT plot are
//! written, the NMEA sentences validate and carry the UTC date/time of 2005 (13 leap
//! seconds: 00:00:00 GPST = 2005-04-01 23:59:47 UTC), the XML is well formed.

mod report_fixtures;

use gnssrx::frames::Position;
use gnssrx::io::rinex::nav::read_nav;
use gnssrx::io::rinex::obs::read_obs;
use gnssrx::pvt::stats::{accuracy, StatsReference};
use gnssrx::pvt::{PvtConfig, PvtSolver};
use gnssrx::report::gpx::GpxWriter;
use gnssrx::report::kml::KmlWriter;
use gnssrx::report::nmea::{validate, NmeaWriter};
use gnssrx::report::plot::PlotError;
use gnssrx::report::pvt_plots::{
    cn0_series, enu_errors, plot_cn0, plot_dop, plot_enu_errors, plot_horizontal_scatter, plot_sky,
    TimeAxis,
};
use gnssrx::testkit::shared_testdata;
use report_fixtures::check_xml;

/// GPS - UTC from 1999-01-01 to 2005-12-31 (IS-GPS-200 20.3.3.5.2.4; USNO leap-second table).
const LEAP_2005_S: i32 = 13;
/// Reference position of the rover (shared/testdata/README.md).
const REFERENCE_ECEF_M: [f64; 3] = [-3976219.1871, 3382371.6040, 3652511.1410];

#[test]
fn gsi_rover_outputs() {
    let (Some(obs_path), Some(nav_path)) = (
        shared_testdata("rinex/gsi/07590920.05o"),
        shared_testdata("rinex/gsi/07590920.05n"),
    ) else {
        return;
    };
    let obs = read_obs(&obs_path).unwrap();
    let nav = read_nav(&nav_path).unwrap();
    let store = nav.store();
    let config = PvtConfig {
        elevation_mask_deg: 15.0,
        ..Default::default()
    };
    let mut solver = PvtSolver::new(config, nav.iono).unwrap();
    let mut pairs = Vec::new();
    for e in &obs.epochs {
        if let Ok(s) = solver.solve(e, &store) {
            pairs.push((s, e));
        }
    }
    assert!(pairs.len() > 100, "{} fixes", pairs.len());
    let dir = std::env::temp_dir().join(format!("gnssrx-report-gsi-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();

    let mut nmea = NmeaWriter::new(Vec::new(), LEAP_2005_S);
    let mut gpx = GpxWriter::new(Vec::new(), "GEONET 0759", LEAP_2005_S).unwrap();
    let mut kml = KmlWriter::new(Vec::new(), "GEONET 0759", LEAP_2005_S).unwrap();
    for (s, e) in &pairs {
        nmea.write_epoch(s, Some(e)).unwrap();
        gpx.write_point(s).unwrap();
        kml.write_point(s).unwrap();
    }
    let text = String::from_utf8(nmea.finish().unwrap()).unwrap();
    let mut gsv_with_sats = 0;
    for line in text.split_terminator("\r\n") {
        validate(line).unwrap_or_else(|e| panic!("{e}"));
        if line.starts_with("$GPGSV") && line.split(',').count() > 5 {
            gsv_with_sats += 1;
        }
    }
    assert!(gsv_with_sats > 0);
    let first_rmc = text.lines().find(|l| l.starts_with("$GPRMC")).unwrap();
    let f: Vec<&str> = first_rmc.split(',').collect();
    assert!(f[1].starts_with("235947"), "{first_rmc}");
    assert_eq!(f[9], "010405", "{first_rmc}");
    std::fs::write(dir.join("solution.nmea"), &text).unwrap();
    for (name, bytes) in [
        ("track.gpx", gpx.finish().unwrap()),
        ("track.kml", kml.finish().unwrap()),
    ] {
        let xml = String::from_utf8(bytes).unwrap();
        check_xml(&xml);
        std::fs::write(dir.join(name), xml).unwrap();
    }

    let sols: Vec<_> = pairs.iter().map(|(s, _)| s.clone()).collect();
    let epochs: Vec<_> = obs.epochs.clone();
    let reference = Position::new(
        REFERENCE_ECEF_M[0],
        REFERENCE_ECEF_M[1],
        REFERENCE_ECEF_M[2],
    );
    let positions: Vec<_> = sols.iter().map(|s| s.position).collect();
    let stats = accuracy(&positions, StatsReference::Position(reference), &[]).unwrap();
    let t0 = obs.epochs[0].t_rx;
    let axis = TimeAxis::since(t0, "time since the first epoch, s");
    let errors = enu_errors(&sols, &reference, &axis);
    plot_horizontal_scatter(
        &dir.join("horizontal.png"),
        &errors,
        &stats,
        "GEONET 0759 SPP horizontal error",
    )
    .unwrap();
    plot_enu_errors(
        &dir.join("enu_error.png"),
        &errors,
        &axis,
        "GEONET 0759 SPP error (ENU)",
    )
    .unwrap();
    // The file holds C1 L1 L2 P2 only: no signal strength to plot, a typed error instead.
    assert!(matches!(
        plot_cn0(
            &dir.join("cn0.png"),
            &cn0_series(&epochs, &axis),
            &axis,
            "GEONET 0759 C/N0"
        ),
        Err(PlotError::NoData { .. })
    ));
    plot_sky(&dir.join("sky.png"), &sols, "GEONET 0759 sky plot").unwrap();
    plot_dop(&dir.join("dop.png"), &sols, &axis, "GEONET 0759 DOP").unwrap();
    eprintln!("GSI report outputs in {}", dir.display());
}
