//! PVT plots: each one is drawn from a synthetic two-hour static run (seeded noise, nine
//! satellites on straight az/el tracks, a gap of four epochs) into a fresh temporary folder,
//! and must be a complete PNG of the documented size. Empty inputs give typed errors.

mod report_fixtures;

use gnssrx::frames::Lla;
use gnssrx::pvt::stats::{accuracy, StatsReference};
use gnssrx::pvt::PvtSolution;
use gnssrx::report::plot::PlotError;
use gnssrx::report::pvt_plots::{
    cn0_series, enu_errors, plot_cn0, plot_dop, plot_enu_errors, plot_horizontal_scatter, plot_sky,
    Cn0Series, TimeAxis, DOP_PLOT_SIZE_PX, SQUARE_PLOT_SIZE_PX, TIME_PLOT_SIZE_PX,
};
use gnssrx::units::SampleIndex;
use report_fixtures::{epoch_for, start, static_run};
use std::path::{Path, PathBuf};

const SEED: u64 = 0x706c_6f74;

/// A new empty folder under the system temp dir, unique to this test and process.
fn temp_dir(test: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("gnssrx-report-{test}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Check the PNG signature, that the chunks are complete up to IEND, the IHDR size, and that
/// the image decodes (CRCs and zlib stream checked by the `png` crate).
fn assert_png(path: &Path, size_px: (u32, u32)) {
    let b = std::fs::read(path).unwrap();
    assert_eq!(&b[..8], b"\x89PNG\r\n\x1a\n", "{}", path.display());
    let mut i = 8;
    let mut types = Vec::new();
    while i + 8 <= b.len() {
        let len = u32::from_be_bytes(b[i..i + 4].try_into().unwrap()) as usize;
        types.push(b[i + 4..i + 8].to_vec());
        i += 12 + len;
    }
    assert_eq!(i, b.len(), "chunks fill the file exactly");
    assert_eq!(types.first().map(Vec::as_slice), Some(&b"IHDR"[..]));
    assert_eq!(types.last().map(Vec::as_slice), Some(&b"IEND"[..]));
    let mut reader = png::Decoder::new(std::io::Cursor::new(&b))
        .read_info()
        .unwrap();
    let mut pixels = vec![0; reader.output_buffer_size()];
    let frame = reader.next_frame(&mut pixels).unwrap();
    assert_eq!((frame.width, frame.height), size_px, "{}", path.display());
    // Something was drawn: not every pixel is white.
    assert!(pixels[..frame.buffer_size()].iter().any(|&v| v < 128));
}

fn run() -> (Lla, Vec<PvtSolution>) {
    let reference = Lla::from_deg(35.2, 139.6, 40.0);
    let sols = static_run(&reference, 240, 30.0, 1.2, 2.5, 100..104, SEED);
    (reference, sols)
}

#[test]
fn scatter_and_enu_error() {
    let dir = temp_dir("scatter");
    let (reference, sols) = run();
    let r = reference.to_ecef();
    let positions: Vec<_> = sols.iter().map(|s| s.position).collect();
    let stats = accuracy(&positions, StatsReference::Position(r), &[]).unwrap();
    let axis = TimeAxis::since(start(), "time since the first fix, s");
    let errors = enu_errors(&sols, &r, &axis);
    assert_eq!(errors.len(), sols.len());
    let p = dir.join("horizontal.png");
    plot_horizontal_scatter(&p, &errors, &stats, "Horizontal error").unwrap();
    assert_png(&p, SQUARE_PLOT_SIZE_PX);
    let p = dir.join("enu_error.png");
    plot_enu_errors(
        &p,
        &errors,
        &axis,
        "Position error against the reference (ENU)",
    )
    .unwrap();
    assert_png(&p, TIME_PLOT_SIZE_PX);
    assert!(matches!(
        plot_enu_errors(&dir.join("empty.png"), &[], &axis, "x"),
        Err(PlotError::NoData { .. })
    ));
}

#[test]
fn cn0_sky_and_dop() {
    let dir = temp_dir("sky");
    let (_, sols) = run();
    let epochs: Vec<_> = sols.iter().map(epoch_for).collect();
    let axis = TimeAxis::since(start(), "time since the first fix, s");
    let p = dir.join("cn0.png");
    plot_cn0(&p, &cn0_series(&epochs, &axis), &axis, "C/N0 per satellite").unwrap();
    assert_png(&p, TIME_PLOT_SIZE_PX);
    let p = dir.join("sky.png");
    plot_sky(&p, &sols, "Sky plot").unwrap();
    assert_png(&p, SQUARE_PLOT_SIZE_PX);
    let refs: Vec<&PvtSolution> = sols.iter().collect();
    let p = dir.join("dop.png");
    plot_dop(&p, &refs, &axis, "Dilution of precision").unwrap();
    assert_png(&p, DOP_PLOT_SIZE_PX);
    assert!(matches!(
        plot_sky::<PvtSolution>(&dir.join("e.png"), &[], "x"),
        Err(PlotError::NoData { .. })
    ));
    assert!(matches!(
        plot_cn0(&dir.join("e.png"), &Cn0Series::new(), &axis, "x"),
        Err(PlotError::NoData { .. })
    ));
    println!("plots in {}", dir.display());
}

/// The same run as if it came from an IF file at 2 MHz whose first epoch is 100 s after the
/// first sample: on the file axis the C/N0 series start at 100 s, the range is the whole file,
/// and the plots are drawn.
#[test]
fn plots_on_the_file_axis() {
    const FS_HZ: f64 = 2e6;
    let dir = temp_dir("file-axis");
    let (reference, sols) = run();
    let epochs: Vec<_> = sols
        .iter()
        .map(|s| {
            let mut e = epoch_for(s);
            let x = 100.0 + s.t_rx.seconds_since(start());
            e.sample = Some(SampleIndex((x * FS_HZ).round() as u64));
            e
        })
        .collect();
    let duration_s = 100.0 + 240.0 * 30.0 + 50.0;
    let axis = TimeAxis::from_file_start(&epochs, FS_HZ, duration_s);
    assert_eq!(axis.range_s, Some((0.0, duration_s)));
    let cn0 = cn0_series(&epochs, &axis);
    let first = cn0.values().map(|c| c[0].0).fold(f64::INFINITY, f64::min);
    assert!((first - 100.0).abs() < 1e-6, "{first}");
    let last = cn0
        .values()
        .map(|c| c.last().unwrap().0)
        .fold(0.0, f64::max);
    let want_last = 100.0 + sols.last().unwrap().t_rx.seconds_since(start());
    assert!((last - want_last).abs() < 1e-6, "{last} vs {want_last}");
    let errors = enu_errors(&sols, &reference.to_ecef(), &axis);
    assert!((errors[0].t_s - 100.0).abs() < 1e-6);
    let p = dir.join("cn0.png");
    plot_cn0(&p, &cn0, &axis, "C/N0 per satellite").unwrap();
    assert_png(&p, TIME_PLOT_SIZE_PX);
    let p = dir.join("enu.png");
    plot_enu_errors(&p, &errors, &axis, "ENU").unwrap();
    assert_png(&p, TIME_PLOT_SIZE_PX);
    let p = dir.join("dop.png");
    plot_dop(&p, &sols, &axis, "DOP").unwrap();
    assert_png(&p, DOP_PLOT_SIZE_PX);
}
