//! `gnssrx allan`: overlapping Allan deviation and noise-term fit of the columns of a CSV file
//! of sensor rates (IMU characterisation).
//!
//! Inputs: a CSV file, `#` lines first (skipped), then a header row of column names and one row
//! per sample; a time column (`t_s`, `time_s` or `gps_tow_s`, evenly spaced) or `--rate-hz`.
//! Columns `gps_week`, `dt_s` and `rx_sample` are not data. A column named as an increment
//! (`dv_*`, `dtheta_*`) is divided by the sample interval, so every curve is of a rate.
//! Outputs: a table on stderr (tau, oadev per column, then N, B, K with their tau ranges and
//! 95 % intervals); `--json`: `{"columns": [{"name", "tau_s", "oadev", "n_pairs", "fit"}]}` on
//! stdout; `--plot PNG`: log-log curves with the fitted slope lines; `--grade-out TOML`: a
//! `[receiver.imu.errors]` table (`inertial::imu::ImuErrorConfig`, datasheet units) from the fit
//! of the gyro columns (`gyro*`, `w_*`, `dtheta_*`, rad/s) and accelerometer columns (`acc*`,
//! `f_*`, `dv_*`, m/s^2), the largest value over each triad's columns.
//! Grade mapping: ARW/VRW = N (deg/sqrt(h), m/s/sqrt(h)); bias instability = B with the
//! correlation time set to the tau of the floor (a Gauss-Markov approximation of flicker
//! noise); turn-on bias, scale factor and misalignment are not observable from a static Allan
//! analysis and are written as 0; K has no field in the error model (given in a comment).
//! Units: s, Hz, the unit of each column.
//! References: see `inertial::allan`.

use crate::cli::{print_json, CliError, Outcome};
use crate::inertial::allan::{allan_deviation, fit_noise_terms, AllanCurve, NoiseFit, Overlap};
use crate::inertial::imu::ImuErrorConfig;
use clap::Args;
use serde::Serialize;
use std::path::{Path, PathBuf};

/// Arguments of `gnssrx allan`.
#[derive(Args, Debug)]
pub struct AllanArgs {
    /// CSV file with a header row.
    pub file: PathBuf,
    /// Columns to analyse, comma-separated (default: every data column).
    #[arg(long, value_delimiter = ',')]
    pub columns: Option<Vec<String>>,
    /// Sample rate, Hz (needed when the file has no time column).
    #[arg(long)]
    pub rate_hz: Option<f64>,
    /// Draw the log-log curves with the fitted lines into this PNG file.
    #[arg(long)]
    pub plot: Option<PathBuf>,
    /// Write one JSON document to stdout.
    #[arg(long)]
    pub json: bool,
    /// Write a simulator IMU grade (`[receiver.imu.errors]`) fitted to the data to this TOML.
    #[arg(long)]
    pub grade_out: Option<PathBuf>,
}

const TIME_COLUMNS: [&str; 3] = ["t_s", "time_s", "gps_tow_s"];
const NOT_DATA: [&str; 3] = ["gps_week", "dt_s", "rx_sample"];
/// Spacings may differ from the first one by this fraction (timestamp jitter).
const MAX_SPACING_DEVIATION: f64 = 0.01;
const RAD_TO_DEG: f64 = 180.0 / std::f64::consts::PI;
const G0_M_S2: f64 = 9.806_65;

/// One analysed column.
#[derive(Debug, Serialize)]
pub struct ColumnResult {
    pub name: String,
    pub tau_s: Vec<f64>,
    pub oadev: Vec<f64>,
    pub n_pairs: Vec<usize>,
    pub fit: NoiseFit,
}

#[derive(Debug, Serialize)]
struct Report {
    file: String,
    rate_hz: f64,
    samples: usize,
    columns: Vec<ColumnResult>,
}

/// The data of a CSV file: sample rate and the selected columns.
struct Table {
    rate_hz: f64,
    columns: Vec<(String, Vec<f64>)>,
}

fn read_table(
    path: &Path,
    want: Option<&[String]>,
    rate_arg: Option<f64>,
) -> Result<Table, String> {
    let p = path.display();
    let text = std::fs::read_to_string(path).map_err(|e| format!("{p}: {e}"))?;
    let mut lines = text
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim()))
        .filter(|(_, l)| !l.is_empty() && !l.starts_with('#'));
    let (header_line, header) = lines
        .next()
        .ok_or_else(|| format!("{p}: no header row (column names) found"))?;
    let names: Vec<&str> = header.split(',').map(str::trim).collect();
    let time_idx = names.iter().position(|n| TIME_COLUMNS.contains(n));
    let selected: Vec<usize> = match want {
        Some(w) => w
            .iter()
            .map(|c| {
                names.iter().position(|n| n == c).ok_or_else(|| {
                    format!(
                        "{p}, line {header_line}: no column `{c}` (columns: {})",
                        names.join(", ")
                    )
                })
            })
            .collect::<Result<_, _>>()?,
        None => (0..names.len())
            .filter(|&i| Some(i) != time_idx && !NOT_DATA.contains(&names[i]))
            .collect(),
    };
    if selected.is_empty() {
        return Err(format!("{p}, line {header_line}: no data column"));
    }
    let mut time = Vec::new();
    let mut data: Vec<Vec<f64>> = vec![Vec::new(); selected.len()];
    for (n, l) in lines {
        let fields: Vec<&str> = l.split(',').map(str::trim).collect();
        if fields.len() != names.len() {
            return Err(format!(
                "{p}, line {n}: {} fields, expected {} (one per column)",
                fields.len(),
                names.len()
            ));
        }
        let num = |i: usize| -> Result<f64, String> {
            let x: f64 = fields[i].parse().map_err(|_| {
                format!(
                    "{p}, line {n}, column `{}`: `{}` is not a number",
                    names[i], fields[i]
                )
            })?;
            if x.is_finite() {
                Ok(x)
            } else {
                Err(format!(
                    "{p}, line {n}, column `{}`: {x}: expected a finite number",
                    names[i]
                ))
            }
        };
        if let Some(t) = time_idx {
            let x = num(t)?;
            time.push((n, x));
        }
        for (d, &i) in data.iter_mut().zip(&selected) {
            d.push(num(i)?);
        }
    }
    let rate_hz = match (time_idx, rate_arg) {
        (_, Some(r)) if !(r.is_finite() && r > 0.0) => {
            return Err(format!("--rate-hz {r}: expected a rate > 0 in Hz"))
        }
        (Some(t), r) => {
            let name = names[t];
            if time.len() < 2 {
                return Err(format!("{p}: fewer than 2 rows"));
            }
            let span = time[time.len() - 1].1 - time[0].1;
            let mean = span / (time.len() - 1) as f64;
            let nominal = time[1].1 - time[0].1;
            for w in time.windows(2) {
                let s = w[1].1 - w[0].1;
                if s.is_nan() || s <= 0.0 {
                    return Err(format!(
                        "{p}, line {}, column `{name}`: time goes backwards or repeats",
                        w[1].0
                    ));
                }
                if (s - nominal).abs() > MAX_SPACING_DEVIATION * nominal {
                    let what = if s > nominal {
                        "a gap"
                    } else {
                        "uneven spacing"
                    };
                    return Err(format!(
                        "{p}, line {}, column `{name}`: {what}: {s} s after the previous row, \
                         expected {nominal} s",
                        w[1].0
                    ));
                }
            }
            let from_time = 1.0 / mean;
            match r {
                Some(r) if (r / from_time - 1.0).abs() > MAX_SPACING_DEVIATION => {
                    return Err(format!(
                        "{p}: --rate-hz {r} contradicts column `{name}` ({from_time} Hz)"
                    ))
                }
                Some(r) => r,
                None => from_time,
            }
        }
        (None, Some(r)) => r,
        (None, None) => {
            return Err(format!(
                "{p}, line {header_line}: no time column ({}): give --rate-hz",
                TIME_COLUMNS.join(", ")
            ))
        }
    };
    let columns = selected
        .iter()
        .zip(data)
        .map(|(&i, mut d)| {
            if names[i].starts_with("dv_") || names[i].starts_with("dtheta_") {
                d.iter_mut().for_each(|x| *x *= rate_hz);
            }
            (names[i].to_string(), d)
        })
        .collect();
    Ok(Table { rate_hz, columns })
}

/// Which triad a column belongs to (for `--grade-out`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Triad {
    Gyro,
    Accel,
}

fn triad(name: &str) -> Option<Triad> {
    let n = name.to_ascii_lowercase();
    if n.starts_with("gyro") || n.starts_with("w_") || n.starts_with("dtheta_") {
        Some(Triad::Gyro)
    } else if n.starts_with("acc") || n.starts_with("f_") || n.starts_with("dv_") {
        Some(Triad::Accel)
    } else {
        None
    }
}

/// The error-model fields fitted to the columns' curves.
pub fn grade_from_fit(columns: &[ColumnResult]) -> Result<ImuErrorConfig, String> {
    let pick = |t: Triad| -> Result<(f64, f64, f64), String> {
        let mut best: Option<(f64, f64, f64)> = None;
        for c in columns.iter().filter(|c| triad(&c.name) == Some(t)) {
            let n = c.fit.random_walk.as_ref().map(|l| l.coefficient);
            let b = c.fit.bias_instability.as_ref().map(|b| (b.value, b.tau_s));
            let (Some(n), Some((b, tau))) = (n, b) else {
                return Err(format!(
                    "column `{}`: no random-walk or bias-instability fit",
                    c.name
                ));
            };
            best = Some(match best {
                Some((n0, b0, t0)) if b0 >= b => (n0.max(n), b0, t0),
                Some((n0, _, _)) => (n0.max(n), b, tau),
                None => (n, b, tau),
            });
        }
        best.ok_or_else(|| {
            let what = match t {
                Triad::Gyro => "gyro (a name starting gyro, w_ or dtheta_)",
                Triad::Accel => "accelerometer (a name starting acc, f_ or dv_)",
            };
            format!("--grade-out needs at least one {what} column")
        })
    };
    let (gn, gb, gt) = pick(Triad::Gyro)?;
    let (an, ab, at) = pick(Triad::Accel)?;
    let cfg = ImuErrorConfig {
        gyro_arw_deg_rt_h: gn * RAD_TO_DEG * 60.0,
        gyro_bias_instability_deg_h: gb * RAD_TO_DEG * 3600.0,
        gyro_bias_corr_time_s: gt,
        gyro_turn_on_bias_deg_h: 0.0,
        gyro_scale_factor_ppm: 0.0,
        gyro_misalignment_mrad: 0.0,
        accel_vrw_m_s_rt_h: an * 60.0,
        accel_bias_instability_ug: ab / (1e-6 * G0_M_S2),
        accel_bias_corr_time_s: at,
        accel_turn_on_bias_ug: 0.0,
        accel_scale_factor_ppm: 0.0,
        accel_misalignment_mrad: 0.0,
    };
    cfg.validate().map_err(|e| e.to_string())?;
    Ok(cfg)
}

fn write_grade(
    path: &Path,
    source: &Path,
    columns: &[ColumnResult],
    cfg: &ImuErrorConfig,
) -> Result<(), String> {
    #[derive(Serialize)]
    struct Imu<'a> {
        errors: &'a ImuErrorConfig,
    }
    #[derive(Serialize)]
    struct Receiver<'a> {
        imu: Imu<'a>,
    }
    #[derive(Serialize)]
    struct Doc<'a> {
        receiver: Receiver<'a>,
    }
    let body = toml::to_string(&Doc {
        receiver: Receiver {
            imu: Imu { errors: cfg },
        },
    })
    .map_err(|e| format!("{}: {e}", path.display()))?;
    let mut text = format!(
        "# IMU grade fitted by `gnssrx allan` to {} (Allan deviation, IEEE 952).\n\
         # Turn-on bias, scale factor and misalignment are not observable from a static record: 0.\n",
        source.display()
    );
    for c in columns {
        if let Some(k) = &c.fit.rate_random_walk {
            text.push_str(&format!(
                "# {}: rate random walk K = {:e} per sqrt(s) (95 % {:e}..{:e}; no field in the model)\n",
                c.name, k.coefficient, k.interval[0], k.interval[1]
            ));
        }
    }
    text.push_str(&body);
    std::fs::write(path, text).map_err(|e| format!("{}: {e}", path.display()))
}

fn plot(path: &Path, columns: &[ColumnResult]) -> Result<(), String> {
    use crate::report::plot::{ensure_font, FONT_FAMILY, PALETTE};
    use plotters::prelude::*;
    ensure_font().map_err(|e| e.to_string())?;
    let err = |e: String| format!("{}: cannot draw plot: {e}", path.display());
    let taus = columns.iter().flat_map(|c| c.tau_s.iter().copied());
    let devs = columns.iter().flat_map(|c| c.oadev.iter().copied());
    let (t0, t1) = taus.fold((f64::INFINITY, 0.0f64), |(a, b), t| (a.min(t), b.max(t)));
    let (d0, d1) = devs
        .filter(|d| *d > 0.0)
        .fold((f64::INFINITY, 0.0f64), |(a, b), d| (a.min(d), b.max(d)));
    if !(t0.is_finite() && d0.is_finite() && t1 > t0) {
        return Err(format!("{}: nothing to plot", path.display()));
    }
    let (x0, x1, y0, y1) = (t0 / 1.5, t1 * 1.5, d0 / 3.0, d1 * 3.0);
    let root = BitMapBackend::new(path, (1000, 700)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
    let mut chart = ChartBuilder::on(&root)
        .caption("Overlapping Allan deviation", (FONT_FAMILY, 22))
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(80)
        .build_cartesian_2d((x0..x1).log_scale(), (y0..y1).log_scale())
        .map_err(|e| err(e.to_string()))?;
    chart
        .configure_mesh()
        .x_desc("tau (s)")
        .y_desc("Allan deviation (unit of the column)")
        .label_style((FONT_FAMILY, 15))
        .axis_desc_style((FONT_FAMILY, 17))
        .light_line_style(RGBColor(235, 235, 235))
        .y_label_formatter(&|y| format!("{y:.0e}"))
        .draw()
        .map_err(|e| err(e.to_string()))?;
    for (k, c) in columns.iter().enumerate() {
        let color = PALETTE[k % PALETTE.len()];
        let pts: Vec<(f64, f64)> = c
            .tau_s
            .iter()
            .copied()
            .zip(c.oadev.iter().copied())
            .collect();
        chart
            .draw_series(LineSeries::new(pts.clone(), color.stroke_width(2)))
            .map_err(|e| err(e.to_string()))?
            .label(c.name.clone())
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
            });
        chart
            .draw_series(pts.iter().map(|&p| Circle::new(p, 3, color.filled())))
            .map_err(|e| err(e.to_string()))?;
        for line in [&c.fit.random_walk, &c.fit.rate_random_walk]
            .into_iter()
            .flatten()
        {
            let at = |t: f64| line.coefficient * (t / line.read_tau_s).powf(line.slope);
            let seg = vec![(x0, at(x0)), (x1, at(x1))];
            chart
                .draw_series(LineSeries::new(seg, color.mix(0.5).stroke_width(1)))
                .map_err(|e| err(e.to_string()))?;
            chart
                .draw_series(std::iter::once(Cross::new(
                    (line.read_tau_s, line.coefficient),
                    6,
                    color.stroke_width(2),
                )))
                .map_err(|e| err(e.to_string()))?;
        }
        if let Some(b) = &c.fit.bias_instability {
            let seg = vec![(x0, b.floor_dev), (x1, b.floor_dev)];
            chart
                .draw_series(LineSeries::new(seg, color.mix(0.3).stroke_width(1)))
                .map_err(|e| err(e.to_string()))?;
        }
    }
    chart
        .configure_series_labels()
        .label_font((FONT_FAMILY, 15))
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()
        .map_err(|e| err(e.to_string()))?;
    root.present().map_err(|e| err(e.to_string()))
}

fn fmt_line(l: &Option<crate::inertial::allan::SlopeLine>) -> String {
    match l {
        Some(l) => format!(
            "{:.4e} [{:.3e}, {:.3e}] from tau {}..{} s{}",
            l.coefficient,
            l.interval[0],
            l.interval[1],
            l.tau_range_s[0],
            l.tau_range_s[1],
            if l.slope_matched {
                ""
            } else {
                " (slope not reached)"
            }
        ),
        None => "-".into(),
    }
}

/// Run `gnssrx allan`.
pub fn run(args: AllanArgs) -> Result<Outcome, CliError> {
    let table = read_table(&args.file, args.columns.as_deref(), args.rate_hz)?;
    let mut results = Vec::new();
    let mut samples = 0;
    for (name, data) in &table.columns {
        let curve: AllanCurve = allan_deviation(data, table.rate_hz, Overlap::Overlapping)
            .map_err(|e| format!("{}, column `{name}`: {e}", args.file.display()))?;
        samples = curve.samples;
        let fit = fit_noise_terms(&curve);
        results.push(ColumnResult {
            name: name.clone(),
            tau_s: curve.tau_s,
            oadev: curve.dev,
            n_pairs: curve.n_pairs,
            fit,
        });
    }
    eprintln!(
        "{}: {} samples at {} Hz",
        args.file.display(),
        samples,
        table.rate_hz
    );
    let mut head = format!("{:>12}", "tau_s");
    for c in &results {
        head.push_str(&format!(" {:>16}", c.name));
    }
    eprintln!("{head}");
    for (k, tau) in results[0].tau_s.iter().enumerate() {
        let mut row = format!("{tau:>12}");
        for c in &results {
            row.push_str(&format!(" {:>16.6e}", c.oadev[k]));
        }
        eprintln!("{row}");
    }
    for c in &results {
        eprintln!("{}:", c.name);
        eprintln!("  N (tau = 1 s):  {}", fmt_line(&c.fit.random_walk));
        match &c.fit.bias_instability {
            Some(b) => eprintln!(
                "  B:              {:.4e} at tau {} s{}",
                b.value,
                b.tau_s,
                if b.at_last_tau {
                    " (curve still falling: an upper bound)"
                } else {
                    ""
                }
            ),
            None => eprintln!("  B:              -"),
        }
        eprintln!("  K (tau = 3 s):  {}", fmt_line(&c.fit.rate_random_walk));
    }
    if let Some(p) = &args.plot {
        plot(p, &results)?;
    }
    if let Some(p) = &args.grade_out {
        let cfg = grade_from_fit(&results).map_err(|e| format!("{}: {e}", args.file.display()))?;
        write_grade(p, &args.file, &results, &cfg)?;
    }
    if args.json {
        print_json(&Report {
            file: args.file.display().to_string(),
            rate_hz: table.rate_hz,
            samples,
            columns: results,
        })?;
    }
    Ok(Outcome::Done)
}
