//! PNG plots of a PVT run: horizontal scatter with CEP and 2DRMS circles, ENU error against
//! time, C/N0 per satellite against time, sky plot, DOP and satellite count against time.
//!
//! Inputs: plain values the `process` and `solve` commands already hold: ENU errors
//! ([`EnuError`], made from solutions by [`enu_errors`]), [`AccuracyStats`], [`PvtSolution`]s
//! (DOP, satellites used, azimuth/elevation in the residuals), [`ObservationEpoch`]s (C/N0).
//! Every plot against time takes a [`TimeAxis`]: one labelled x axis for all the plots of a
//! run. For IF input it is seconds from the file's first sample ([`TimeAxis::from_file_start`],
//! the x range the whole file, so the plots of one run line up whatever their series cover);
//! for RINEX input, seconds since a given epoch ([`TimeAxis::since`]).
//! Outputs: PNG files ([`TIME_PLOT_SIZE_PX`], [`SQUARE_PLOT_SIZE_PX`], [`DOP_PLOT_SIZE_PX`]).
//! Lines break where a series has a gap longer than [`GAP_FACTOR`] times its median spacing.
//! Units: metres (errors), dB-Hz (C/N0), degrees (azimuth clockwise from north, elevation),
//! seconds (time); each axis label names its unit.
//! References: F. van Diggelen, "GNSS accuracy: lies, damn lies, and statistics", GPS World
//! 18(1), 2007 (CEP, 2DRMS); sky-plot convention: north up, east right, zenith at the centre,
//! radius proportional to 90 deg - elevation. Drawing: [`crate::report::plot`] (plotters,
//! embedded font).

use crate::frames::{Ecef, Position};
use crate::observables::ObservationEpoch;
use crate::pvt::{AccuracyStats, PvtSolution};
use crate::report::plot::{ensure_font, padded_range, PlotError, FONT_FAMILY, PALETTE};
use crate::time::GpsTime;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::borrow::Borrow;
use std::collections::BTreeMap;
use std::path::Path;

/// Size of the plots against time, pixels.
pub const TIME_PLOT_SIZE_PX: (u32, u32) = (1100, 600);
/// Size of the horizontal scatter and the sky plot, pixels.
pub const SQUARE_PLOT_SIZE_PX: (u32, u32) = (800, 800);
/// Size of the DOP / satellite-count plot (two panels), pixels.
pub const DOP_PLOT_SIZE_PX: (u32, u32) = (1100, 800);
/// A line breaks where consecutive samples are further apart than this many times the
/// series' median spacing.
pub const GAP_FACTOR: f64 = 2.5;
/// DOP values above this are drawn at this value (and the axis says so), so that the spikes
/// of a setting satellite do not flatten the useful range.
pub const DOP_PLOT_CAP: f64 = 10.0;
/// Width of the legend column right of a time plot, pixels.
const LEGEND_WIDTH_PX: u32 = 130;

/// Colours for up to twelve satellites (Okabe-Ito, then six darker/other hues); repeats after
/// twelve, so satellite lines also carry their PRN as a label.
const SAT_COLORS: [RGBColor; 12] = [
    PALETTE[0],
    PALETTE[1],
    PALETTE[2],
    PALETTE[3],
    PALETTE[4],
    PALETTE[5],
    RGBColor(0, 0, 0),
    RGBColor(140, 86, 75),
    RGBColor(127, 127, 127),
    RGBColor(148, 103, 189),
    RGBColor(188, 189, 34),
    RGBColor(214, 39, 40),
];

/// The x-axis label of plots timed from the file's first sample.
pub const FILE_START_LABEL: &str = "time from file start, s";

/// The time axis shared by the plots of one run: how a receiver time tag maps to seconds on
/// it, its label, and (optionally) its fixed range.
///
/// The map is piecewise: from the latest anchor `(t_rx, x)` at or before a time tag (the
/// first anchor before them all), `x + (t - t_rx)`. Between anchors the receiver clock's drift
/// and its whole-millisecond steps shift a time by less than a few milliseconds.
#[derive(Debug, Clone, PartialEq)]
pub struct TimeAxis {
    /// Axis label, with its unit.
    pub label: String,
    /// Fixed x range, s; `None`: the data's range, padded.
    pub range_s: Option<(f64, f64)>,
    /// (receiver time tag, seconds on the axis), sorted by time.
    anchors: Vec<(GpsTime, f64)>,
}

impl TimeAxis {
    /// Seconds since `t0`, labelled `label` (with its unit), range from the data.
    pub fn since(t0: GpsTime, label: &str) -> TimeAxis {
        TimeAxis {
            label: label.to_string(),
            range_s: None,
            anchors: vec![(t0, 0.0)],
        }
    }

    /// Seconds from the first sample of an IF file of `duration_s` seconds at `fs_hz`, anchored
    /// on the epochs that carry their sample index ([`ObservationEpoch::sample`]); the x range
    /// is the whole file, `[0, duration_s]`, and the label [`FILE_START_LABEL`]. Without such an
    /// epoch no time tag can be placed ([`TimeAxis::seconds`] is NaN), but series timed by
    /// sample (seconds from the first sample) still can be drawn on it.
    pub fn from_file_start(epochs: &[ObservationEpoch], fs_hz: f64, duration_s: f64) -> TimeAxis {
        let mut anchors: Vec<(GpsTime, f64)> = epochs
            .iter()
            .filter_map(|e| Some((e.t_rx, e.sample?.0 as f64 / fs_hz)))
            .collect();
        anchors.sort_by(|a, b| a.0.seconds_since(b.0).total_cmp(&0.0));
        TimeAxis {
            label: FILE_START_LABEL.to_string(),
            range_s: (duration_s.is_finite() && duration_s > 0.0).then_some((0.0, duration_s)),
            anchors,
        }
    }

    /// A receiver time tag on this axis, s (NaN on a file axis without anchors).
    pub fn seconds(&self, t_rx: GpsTime) -> f64 {
        let i = self
            .anchors
            .partition_point(|a| a.0.seconds_since(t_rx) <= 0.0)
            .saturating_sub(1);
        match self.anchors.get(i) {
            Some(&(t, x)) => x + t_rx.seconds_since(t),
            None => f64::NAN,
        }
    }

    /// The x range for samples at `times`: the fixed range, or the padded range of the data.
    fn range_for(
        &self,
        path: &Path,
        times: impl Iterator<Item = f64>,
    ) -> Result<(f64, f64), PlotError> {
        match self.range_s {
            Some(r) => Ok(r),
            None => padded_range(times).ok_or_else(|| no_data(path, "no finite times")),
        }
    }
}

/// One fix's position error in the ENU frame at the reference, m, at `t_s` seconds on the
/// run's [`TimeAxis`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EnuError {
    pub t_s: f64,
    pub enu_m: [f64; 3],
}

/// ENU errors of `sols` about `reference`, at their epoch's time tag on `axis` (static
/// reference; for a moving truth build the [`EnuError`]s from the truth at each epoch
/// instead).
pub fn enu_errors<S: Borrow<PvtSolution>>(
    sols: &[S],
    reference: &Position<Ecef>,
    axis: &TimeAxis,
) -> Vec<EnuError> {
    let rot = reference.enu_rotation();
    sols.iter()
        .map(|s| {
            let s = s.borrow();
            let e = rot * (s.position.xyz_m - reference.xyz_m);
            EnuError {
                t_s: axis.seconds(s.t_rx),
                enu_m: [e.x, e.y, e.z],
            }
        })
        .collect()
}

/// C/N0 series per PRN: (seconds on the run's [`TimeAxis`], dB-Hz), in time order.
pub type Cn0Series = BTreeMap<u8, Vec<(f64, f64)>>;

/// The C/N0 of every satellite in `epochs`, at their time tags on `axis`.
pub fn cn0_series(epochs: &[ObservationEpoch], axis: &TimeAxis) -> Cn0Series {
    let mut per_prn = Cn0Series::new();
    for e in epochs {
        let t = axis.seconds(e.t_rx);
        for s in &e.sats {
            if let Some(c) = s.cn0_dbhz {
                per_prn.entry(s.prn.0).or_default().push((t, c));
            }
        }
    }
    per_prn
}

fn draw_err(path: &Path) -> impl Fn(String) -> PlotError + '_ {
    move |reason| PlotError::Draw {
        path: path.to_path_buf(),
        reason,
    }
}

fn no_data(path: &Path, what: &'static str) -> PlotError {
    PlotError::NoData {
        path: path.to_path_buf(),
        what,
    }
}

/// Split time-ordered samples `(t, value...)` into runs without gaps (see [`GAP_FACTOR`]).
fn split_at_gaps<T: Copy>(samples: &[(f64, T)]) -> Vec<Vec<(f64, T)>> {
    let mut dts: Vec<f64> = samples
        .windows(2)
        .map(|w| w[1].0 - w[0].0)
        .filter(|d| *d > 0.0)
        .collect();
    dts.sort_by(f64::total_cmp);
    let max_gap = dts
        .get(dts.len() / 2)
        .map_or(f64::INFINITY, |m| GAP_FACTOR * m);
    let mut runs: Vec<Vec<(f64, T)>> = Vec::new();
    for (i, s) in samples.iter().enumerate() {
        if i == 0 || s.0 - samples[i - 1].0 > max_gap {
            runs.push(Vec::new());
        }
        if let Some(r) = runs.last_mut() {
            r.push(*s);
        }
    }
    runs
}

/// Time (s) and (azimuth, elevation) in degrees.
type TimedAzEl = (f64, (f64, f64));

/// Axis tick text: whole numbers without decimals, others with up to three.
fn tick(v: &f64) -> String {
    if (v - v.round()).abs() < 1e-9 {
        format!("{:.0}", v.round())
    } else {
        let t = format!("{v:.3}");
        t.trim_end_matches('0').to_string()
    }
}

/// A fixed y axis for a panel: range and number of labels.
#[derive(Debug, Clone, Copy)]
struct YAxis {
    range: (f64, f64),
    labels: usize,
}

/// One named, coloured line (possibly in several runs) of a time panel.
struct Line {
    name: String,
    color: RGBColor,
    runs: Vec<Vec<(f64, f64)>>,
}

impl Line {
    fn from_samples(name: String, color: RGBColor, samples: &[(f64, f64)]) -> Line {
        let runs = split_at_gaps(samples)
            .into_iter()
            .map(|r| {
                r.into_iter()
                    .filter(|p| p.0.is_finite() && p.1.is_finite())
                    .collect()
            })
            .collect();
        Line { name, color, runs }
    }
}

/// Draw a legend column at pixel (`x`, `y`) of `area`.
fn draw_legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    entries: &[(String, RGBColor)],
    x: i32,
    y: i32,
) -> Result<(), String> {
    let style =
        TextStyle::from((FONT_FAMILY, 15).into_font()).pos(Pos::new(HPos::Left, VPos::Center));
    for (i, (name, color)) in entries.iter().enumerate() {
        let yi = y + 20 * i as i32;
        area.draw(&PathElement::new(
            vec![(x, yi), (x + 24, yi)],
            color.stroke_width(3),
        ))
        .map_err(|e| e.to_string())?;
        area.draw(&Text::new(name.clone(), (x + 30, yi), style.clone()))
            .map_err(|e| e.to_string())?;
    }
    Ok(())
}

/// The x axis of a time panel: range (s) and label.
#[derive(Clone, Copy)]
struct XAxis<'a> {
    range: (f64, f64),
    label: &'a str,
}

/// Draw a time panel (lines against time) with a legend column at its right.
fn draw_time_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    title: &str,
    y_label: &str,
    lines: &[Line],
    x_axis: XAxis<'_>,
    end_labels: bool,
    y_axis: Option<YAxis>,
) -> Result<(), String> {
    let ys = match y_axis {
        Some(y) => y.range,
        None => padded_range(
            lines
                .iter()
                .flat_map(|l| l.runs.iter().flatten().map(|p| p.1)),
        )
        .ok_or_else(|| "no finite values".to_string())?,
    };
    let (w, _) = area.dim_in_pixel();
    let (plot_area, legend_area) = area.split_horizontally(w.saturating_sub(LEGEND_WIDTH_PX));
    let mut chart = ChartBuilder::on(&plot_area)
        .caption(title, (FONT_FAMILY, 22))
        .margin(12)
        .x_label_area_size(50)
        .y_label_area_size(75)
        .build_cartesian_2d(x_axis.range.0..x_axis.range.1, ys.0..ys.1)
        .map_err(|e| e.to_string())?;
    chart
        .configure_mesh()
        .x_desc(x_axis.label)
        .y_desc(y_label)
        .x_label_formatter(&tick)
        .y_label_formatter(&tick)
        .y_labels(y_axis.map_or(10, |y| y.labels))
        .label_style((FONT_FAMILY, 15))
        .axis_desc_style((FONT_FAMILY, 17))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()
        .map_err(|e| e.to_string())?;
    let label_style =
        TextStyle::from((FONT_FAMILY, 13).into_font()).pos(Pos::new(HPos::Left, VPos::Center));
    for l in lines {
        for run in &l.runs {
            if run.len() == 1 {
                chart
                    .draw_series(std::iter::once(Circle::new(run[0], 2, l.color.filled())))
                    .map_err(|e| e.to_string())?;
            } else {
                chart
                    .draw_series(LineSeries::new(
                        run.iter().copied(),
                        l.color.stroke_width(2),
                    ))
                    .map_err(|e| e.to_string())?;
            }
        }
        if end_labels {
            if let Some(&last) = l.runs.last().and_then(|r| r.last()) {
                chart
                    .draw_series(std::iter::once(Text::new(
                        l.name.trim_start_matches("PRN ").to_string(),
                        last,
                        label_style.clone().color(&l.color),
                    )))
                    .map_err(|e| e.to_string())?;
            }
        }
    }
    let entries: Vec<(String, RGBColor)> =
        lines.iter().map(|l| (l.name.clone(), l.color)).collect();
    draw_legend(&legend_area, &entries, 8, 60)
}

/// The x range of `lines` on `axis`, or an error naming `path`.
fn time_range(path: &Path, lines: &[Line], axis: &TimeAxis) -> Result<(f64, f64), PlotError> {
    if lines.iter().all(|l| l.runs.iter().all(|r| r.is_empty())) {
        return Err(no_data(path, "no finite times"));
    }
    axis.range_for(
        path,
        lines
            .iter()
            .flat_map(|l| l.runs.iter().flatten().map(|p| p.0)),
    )
}

/// Horizontal scatter (east, north about the statistics' reference, m) with the CEP and
/// 2DRMS circles of `stats`, equal scales on both axes.
pub fn plot_horizontal_scatter(
    path: &Path,
    errors: &[EnuError],
    stats: &AccuracyStats,
    title: &str,
) -> Result<(), PlotError> {
    ensure_font()?;
    let err = draw_err(path);
    let pts: Vec<(f64, f64)> = errors
        .iter()
        .map(|e| (e.enu_m[0], e.enu_m[1]))
        .filter(|p| p.0.is_finite() && p.1.is_finite())
        .collect();
    if pts.is_empty() {
        return Err(no_data(path, "no finite ENU errors"));
    }
    let extent = pts
        .iter()
        .map(|p| p.0.abs().max(p.1.abs()))
        .fold(stats.twice_drms_m, f64::max)
        .max(1e-3)
        * 1.15;
    let root = BitMapBackend::new(path, SQUARE_PLOT_SIZE_PX).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
    let caption = format!(
        "{title} ({} fixes, reference: {})",
        stats.epochs, stats.reference
    );
    let build = |ex: f64, ey: f64| {
        ChartBuilder::on(&root)
            .caption(&caption, (FONT_FAMILY, 20))
            .margin(15)
            .x_label_area_size(50)
            .y_label_area_size(75)
            .build_cartesian_2d(-ex..ex, -ey..ey)
    };
    // Equal metres per pixel on both axes: widen the longer side of the plotting area.
    let (w_px, h_px) = build(extent, extent)
        .map_err(|e| err(e.to_string()))?
        .plotting_area()
        .dim_in_pixel();
    root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
    let aspect = w_px as f64 / h_px.max(1) as f64;
    let (ex, ey) = if aspect >= 1.0 {
        (extent * aspect, extent)
    } else {
        (extent, extent / aspect)
    };
    let mut chart = build(ex, ey).map_err(|e| err(e.to_string()))?;
    chart
        .configure_mesh()
        .x_desc("east (m)")
        .y_desc("north (m)")
        .x_label_formatter(&tick)
        .y_label_formatter(&tick)
        .label_style((FONT_FAMILY, 15))
        .axis_desc_style((FONT_FAMILY, 17))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()
        .map_err(|e| err(e.to_string()))?;
    let dot = PALETTE[0].mix(0.6).filled();
    chart
        .draw_series(pts.iter().map(|&p| Circle::new(p, 2, dot)))
        .map_err(|e| err(e.to_string()))?
        .label("fix")
        .legend(move |(x, y)| Circle::new((x + 10, y), 3, PALETTE[0].filled()));
    let circle = |r: f64| {
        (0..=180).map(move |i| {
            let a = i as f64 * std::f64::consts::TAU / 180.0;
            (r * a.cos(), r * a.sin())
        })
    };
    for (name, r, color) in [
        (format!("CEP {:.2} m", stats.cep_m), stats.cep_m, PALETTE[1]),
        (
            format!("2DRMS {:.2} m", stats.twice_drms_m),
            stats.twice_drms_m,
            PALETTE[2],
        ),
    ] {
        if !(r.is_finite() && r > 0.0) {
            continue;
        }
        chart
            .draw_series(LineSeries::new(circle(r), color.stroke_width(2)))
            .map_err(|e| err(e.to_string()))?
            .label(name)
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
            });
    }
    chart
        .draw_series(std::iter::once(Cross::new(
            (0.0, 0.0),
            6,
            BLACK.stroke_width(2),
        )))
        .map_err(|e| err(e.to_string()))?
        .label("reference")
        .legend(|(x, y)| Cross::new((x + 10, y), 5, BLACK.stroke_width(2)));
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .label_font((FONT_FAMILY, 15))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(|e| err(e.to_string()))?;
    root.present().map_err(|e| err(e.to_string()))
}

/// East, north and up error against time (`errors` timed on `axis`).
pub fn plot_enu_errors(
    path: &Path,
    errors: &[EnuError],
    axis: &TimeAxis,
    title: &str,
) -> Result<(), PlotError> {
    ensure_font()?;
    let err = draw_err(path);
    let lines: Vec<Line> = ["east", "north", "up"]
        .iter()
        .enumerate()
        .map(|(k, name)| {
            let samples: Vec<(f64, f64)> = errors.iter().map(|e| (e.t_s, e.enu_m[k])).collect();
            Line::from_samples(name.to_string(), PALETTE[k], &samples)
        })
        .collect();
    let x_range = time_range(path, &lines, axis)?;
    let root = BitMapBackend::new(path, TIME_PLOT_SIZE_PX).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
    draw_time_panel(
        &root,
        title,
        "position error (m)",
        &lines,
        XAxis {
            range: x_range,
            label: &axis.label,
        },
        false,
        None,
    )
    .map_err(&err)?;
    root.present().map_err(|e| err(e.to_string()))
}

/// C/N0 of every satellite against time (`per_prn` timed on `axis`; [`cn0_series`] makes it
/// from observation epochs).
pub fn plot_cn0(
    path: &Path,
    per_prn: &Cn0Series,
    axis: &TimeAxis,
    title: &str,
) -> Result<(), PlotError> {
    ensure_font()?;
    let err = draw_err(path);
    let lines: Vec<Line> = per_prn
        .iter()
        .enumerate()
        .map(|(i, (prn, samples))| {
            Line::from_samples(
                format!("PRN {prn}"),
                SAT_COLORS[i % SAT_COLORS.len()],
                samples,
            )
        })
        .collect();
    if lines.is_empty() {
        return Err(no_data(path, "no C/N0 values"));
    }
    let x_range = time_range(path, &lines, axis)?;
    let root = BitMapBackend::new(path, TIME_PLOT_SIZE_PX).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
    draw_time_panel(
        &root,
        title,
        "C/N0 (dB-Hz)",
        &lines,
        XAxis {
            range: x_range,
            label: &axis.label,
        },
        true,
        None,
    )
    .map_err(&err)?;
    root.present().map_err(|e| err(e.to_string()))
}

/// Sky plot: each satellite's track (azimuth, elevation from the solutions' residuals), with
/// its PRN at the latest position; north up, east right, zenith at the centre, circles every
/// 30 deg of elevation.
pub fn plot_sky<S: Borrow<PvtSolution>>(
    path: &Path,
    sols: &[S],
    title: &str,
) -> Result<(), PlotError> {
    ensure_font()?;
    let err = draw_err(path);
    let mut per_prn: BTreeMap<u8, Vec<TimedAzEl>> = BTreeMap::new();
    for s in sols {
        let s = s.borrow();
        let t = s.t.total_seconds();
        for r in &s.residuals {
            if r.elevation_deg.is_finite() && r.azimuth_deg.is_finite() && r.elevation_deg >= 0.0 {
                per_prn
                    .entry(r.prn.0)
                    .or_default()
                    .push((t, (r.azimuth_deg, r.elevation_deg)));
            }
        }
    }
    if per_prn.is_empty() {
        return Err(no_data(path, "no satellite azimuth/elevation"));
    }
    let to_xy = |(az, el): (f64, f64)| {
        let r = 90.0 - el.min(90.0);
        let a = az.to_radians();
        (r * a.sin(), r * a.cos())
    };
    let root = BitMapBackend::new(path, SQUARE_PLOT_SIZE_PX).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
    let lim = 100.0;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, (FONT_FAMILY, 22))
        .margin(20)
        .build_cartesian_2d(-lim..lim, -lim..lim)
        .map_err(|e| err(e.to_string()))?;
    let grid = RGBColor(190, 190, 190);
    for el in [0.0, 30.0, 60.0] {
        let r = 90.0 - el;
        chart
            .draw_series(LineSeries::new(
                (0..=180).map(|i| {
                    let a = i as f64 * std::f64::consts::TAU / 180.0;
                    (r * a.sin(), r * a.cos())
                }),
                grid.stroke_width(1),
            ))
            .map_err(|e| err(e.to_string()))?;
    }
    for az in (0..360).step_by(30) {
        let a = (az as f64).to_radians();
        chart
            .draw_series(LineSeries::new(
                [(0.0, 0.0), (90.0 * a.sin(), 90.0 * a.cos())],
                grid.stroke_width(1),
            ))
            .map_err(|e| err(e.to_string()))?;
    }
    let centred =
        TextStyle::from((FONT_FAMILY, 15).into_font()).pos(Pos::new(HPos::Center, VPos::Center));
    let bold = TextStyle::from((FONT_FAMILY, 18, FontStyle::Bold).into_font())
        .pos(Pos::new(HPos::Center, VPos::Center));
    for (label, az) in [("N", 0.0f64), ("E", 90.0), ("S", 180.0), ("W", 270.0)] {
        let a = az.to_radians();
        chart
            .draw_series(std::iter::once(Text::new(
                label,
                (96.0 * a.sin(), 96.0 * a.cos()),
                bold.clone(),
            )))
            .map_err(|e| err(e.to_string()))?;
    }
    for el in [0.0f64, 30.0, 60.0] {
        let r = 90.0 - el;
        let a = 45f64.to_radians();
        chart
            .draw_series(std::iter::once(Text::new(
                format!("{el:.0}°"),
                (r * a.sin() + 3.0, r * a.cos() + 3.0),
                centred.clone().color(&RGBColor(110, 110, 110)),
            )))
            .map_err(|e| err(e.to_string()))?;
    }
    let label = TextStyle::from((FONT_FAMILY, 17, FontStyle::Bold).into_font())
        .pos(Pos::new(HPos::Left, VPos::Bottom));
    for (i, samples) in per_prn.values().enumerate() {
        let color = SAT_COLORS[i % SAT_COLORS.len()];
        for run in split_at_gaps(samples) {
            chart
                .draw_series(LineSeries::new(
                    run.iter().map(|&(_, ae)| to_xy(ae)),
                    color.stroke_width(2),
                ))
                .map_err(|e| err(e.to_string()))?;
        }
    }
    // Markers and PRNs after all tracks, so that no track hides a label.
    for (i, (prn, samples)) in per_prn.iter().enumerate() {
        let color = SAT_COLORS[i % SAT_COLORS.len()];
        if let Some(&(_, ae)) = samples.last() {
            let p = to_xy(ae);
            // Dot, then the PRN on a white box up and right of it (pixel offsets).
            let text = format!("{prn}");
            let box_w = 11 * text.len() as i32 + 4;
            chart
                .draw_series([EmptyElement::at(p)
                    + Circle::new((0, 0), 5, color.filled())
                    + Rectangle::new([(6, -24), (6 + box_w, -6)], WHITE.mix(0.85).filled())
                    + Text::new(text, (8, -6), label.clone().color(&color))])
                .map_err(|e| err(e.to_string()))?;
        }
    }
    let note =
        TextStyle::from((FONT_FAMILY, 14).into_font()).pos(Pos::new(HPos::Left, VPos::Bottom));
    let (_, h) = root.dim_in_pixel();
    root.draw(&Text::new(
        "azimuth clockwise from north; rings: elevation 0°, 30°, 60°; dot and PRN: last position",
        (12, h as i32 - 8),
        note,
    ))
    .map_err(|e| err(e.to_string()))?;
    root.present().map_err(|e| err(e.to_string()))
}

/// DOP (GDOP, PDOP, HDOP, VDOP, TDOP) and the number of satellites used, against the
/// solutions' epoch time tags on `axis`, in two panels; DOP above [`DOP_PLOT_CAP`] is drawn at
/// the cap.
pub fn plot_dop<S: Borrow<PvtSolution>>(
    path: &Path,
    sols: &[S],
    axis: &TimeAxis,
    title: &str,
) -> Result<(), PlotError> {
    ensure_font()?;
    let err = draw_err(path);
    let sols: Vec<&PvtSolution> = sols.iter().map(|s| s.borrow()).collect();
    let names = ["GDOP", "PDOP", "HDOP", "VDOP", "TDOP"];
    let max_dop = sols
        .iter()
        .map(|s| s.dop.gdop.max(s.dop.pdop).max(s.dop.tdop))
        .filter(|v| v.is_finite())
        .fold(0.0, f64::max);
    let clipped = max_dop > DOP_PLOT_CAP;
    let dop_label = if clipped {
        format!("dilution of precision (clipped at {DOP_PLOT_CAP:.0})")
    } else {
        "dilution of precision".to_string()
    };
    let dops: Vec<Line> = names
        .iter()
        .enumerate()
        .map(|(k, name)| {
            let samples: Vec<(f64, f64)> = sols
                .iter()
                .map(|s| {
                    let d = s.dop;
                    let v = [d.gdop, d.pdop, d.hdop, d.vdop, d.tdop][k];
                    (axis.seconds(s.t_rx), v.min(DOP_PLOT_CAP))
                })
                .collect();
            Line::from_samples(name.to_string(), PALETTE[k], &samples)
        })
        .collect();
    let count_samples: Vec<(f64, f64)> = sols
        .iter()
        .map(|s| (axis.seconds(s.t_rx), s.sats_used.len() as f64))
        .collect();
    let mut count = Line::from_samples("used".to_string(), PALETTE[0], &count_samples);
    // A count holds its value until the next epoch: draw it as steps.
    for run in &mut count.runs {
        let mut stepped = Vec::with_capacity(2 * run.len());
        for (i, &p) in run.iter().enumerate() {
            if i > 0 {
                stepped.push((p.0, run[i - 1].1));
            }
            stepped.push(p);
        }
        *run = stepped;
    }
    let max_count = count_samples.iter().map(|p| p.1).fold(0.0, f64::max);
    let count_axis = YAxis {
        range: (0.0, max_count + 1.0),
        labels: max_count as usize + 2,
    };
    let x_range = time_range(path, &dops, axis)?;
    let root = BitMapBackend::new(path, DOP_PLOT_SIZE_PX).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
    let (top, bottom) = root.split_vertically(DOP_PLOT_SIZE_PX.1 * 3 / 5);
    draw_time_panel(
        &top,
        title,
        &dop_label,
        &dops,
        XAxis {
            range: x_range,
            label: &axis.label,
        },
        false,
        clipped.then_some(YAxis {
            range: (0.0, DOP_PLOT_CAP * 1.02),
            labels: 11,
        }),
    )
    .map_err(&err)?;
    draw_time_panel(
        &bottom,
        "satellites in the solution",
        "satellites used",
        &[count],
        XAxis {
            range: x_range,
            label: &axis.label,
        },
        false,
        Some(count_axis),
    )
    .map_err(&err)?;
    root.present().map_err(|e| err(e.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn file_axis_places_time_tags_by_their_sample() {
        let t0 = GpsTime::new(2190, 518_772.5);
        // Epochs from 12.5 s into a 40 s file at 4 MHz, one every second.
        let epochs: Vec<ObservationEpoch> = (0..5)
            .map(|k| ObservationEpoch {
                t_rx: t0.add_seconds(k as f64),
                sample: Some(crate::units::SampleIndex(50_000_000 + k * 4_000_000)),
                sats: Vec::new(),
            })
            .collect();
        let axis = TimeAxis::from_file_start(&epochs, 4e6, 40.0);
        assert_eq!(axis.range_s, Some((0.0, 40.0)));
        assert_eq!(axis.label, FILE_START_LABEL);
        assert!((axis.seconds(t0) - 12.5).abs() < 1e-9);
        assert!((axis.seconds(t0.add_seconds(2.25)) - 14.75).abs() < 1e-9);
        assert!((axis.seconds(t0.add_seconds(-2.0)) - 10.5).abs() < 1e-9);
        assert!(TimeAxis::from_file_start(&[], 4e6, 40.0)
            .seconds(t0)
            .is_nan());
        let since = TimeAxis::since(t0, "time since the first epoch, s");
        assert_eq!(since.range_s, None);
        assert!((since.seconds(t0.add_seconds(3.0)) - 3.0).abs() < 1e-9);
    }

    #[test]
    fn gaps_split_runs() {
        let s: Vec<(f64, f64)> = [0.0, 1.0, 2.0, 3.0, 10.0, 11.0]
            .iter()
            .map(|&t| (t, t))
            .collect();
        let runs = split_at_gaps(&s);
        assert_eq!(runs.len(), 2);
        assert_eq!(runs[0].len(), 4);
        assert_eq!(runs[1].len(), 2);
        assert!(split_at_gaps::<f64>(&[]).is_empty());
    }
}
