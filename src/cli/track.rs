//! `gnssrx track FILE [source flags] [--prn LIST] --out DIR [--plot] [--json]`: acquire, then
//! track every found satellite through the file, decode LNAV, and write per-channel CSV, the
//! decoded navigation records (JSON) and optional PNG plots.
//!
//! Inputs: a sample file and the shared source flags (format, rate, IF, Q negation, skip,
//! duration). Outputs: `DIR/track_GNN.csv` per channel (one row per integration), `DIR/nav.json`
//! (decoded navigation events per PRN), `DIR/observables.json` (observation epochs every
//! `--obs-interval-ms`, once a TOW is decoded), with `--plot` `DIR/track_GNN.png` (C/N0, Doppler,
//! discriminators, prompt I/Q); stdout with `--json`: `{"elapsed_s", "signal_s", "channels":
//! [{"prn", "locked_s", "cn0_dbhz_mean", "bit_sync", "subframes_decoded", "parity_failures",
//! "ephemeris", "status"}]}` (every satellite found, with its own figures and what happened to it). Units: s, Hz, chips, cycles, dB-Hz.
//! References: Kaplan & Hegarty, 3rd ed., chapter 8; IS-GPS-200 20.3 (LNAV).
//!
//! The processing is [`crate::receiver::run`] with the PVT off (one code path for acquisition,
//! tracking, decoding and observables); this module is a [`ReceiverSink`] that writes the
//! files.

use crate::cli::source_args::SourceArgs;
use crate::cli::tracking_args::TrackingArgs;
use crate::cli::{print_json, CliError, Outcome};
use crate::io::SampleSource;
use crate::navdata::lnav::NavEvent;
use crate::observables::ObservationEpoch;
use crate::receiver::{self, ReceiverConfig, ReceiverSink, SatStatus};
use crate::report::plot::{draw_line_plot, LinePlot, Series, PALETTE};
use crate::signal::Prn;
use crate::tracking::{ChannelOutput, TrackingEpoch};
use clap::Args;
use serde::Serialize;
use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};

/// Block handed to the channels, ms.
const BLOCK_MS: u32 = 10;

/// Arguments of `gnssrx track`.
#[derive(Args, Debug, Clone)]
pub struct TrackArgs {
    /// The sample file
    pub file: PathBuf,
    #[command(flatten)]
    pub source: SourceArgs,
    /// PRNs to search and track (comma-separated, 1-32); default all
    #[arg(long, value_delimiter = ',', value_name = "LIST")]
    pub prn: Option<Vec<u8>>,
    /// Output folder for the CSV, navigation and plot files
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Draw per-channel PNG plots
    #[arg(long)]
    pub plot: bool,
    /// Write one JSON document to stdout
    #[arg(long)]
    pub json: bool,
    /// Observation epoch interval, ms (all channels at the same sample)
    #[arg(long = "obs-interval-ms", value_name = "MS", default_value_t = 100)]
    pub obs_interval_ms: u32,
    /// GPS week near the recording, to resolve the 10-bit broadcast week (default 2200, i.e.
    /// 2022; any week within +-511 of the truth resolves correctly)
    #[arg(long = "ref-week", value_name = "WEEK", default_value_t = 2200)]
    pub ref_week: i32,
    #[command(flatten)]
    pub tracking: TrackingArgs,
}

/// Bad `track` input.
#[derive(Debug, thiserror::Error)]
pub enum TrackError {
    /// A PRN outside 1-32 in `--prn`.
    #[error("--prn: {0} is not a GPS PRN (expected 1-32)")]
    Prn(u8),
    /// The output folder or a file in it could not be written.
    #[error("{path}: {source}")]
    Write {
        path: PathBuf,
        source: std::io::Error,
    },
}

/// One channel in the JSON summary.
#[derive(Debug, Clone, Serialize)]
pub struct ChannelSummary {
    pub prn: u8,
    /// Time with phase lock, s.
    pub locked_s: f64,
    /// Mean reported C/N0 (None: not measurable).
    pub cn0_dbhz_mean: Option<f64>,
    /// What the receiver did with the satellite.
    pub status: SatStatus,
    pub bit_sync: bool,
    pub subframes_decoded: u64,
    pub parity_failures: u64,
    pub ephemeris: bool,
}

/// The JSON summary.
#[derive(Debug, Clone, Serialize)]
pub struct TrackSummary {
    /// Wall-clock processing time, s.
    pub elapsed_s: f64,
    /// Signal duration processed, s.
    pub signal_s: f64,
    pub channels: Vec<ChannelSummary>,
}

#[derive(Serialize)]
struct NavRecord {
    prn: u8,
    event: NavEvent,
}

fn write_err(path: &Path) -> impl Fn(std::io::Error) -> TrackError + '_ {
    move |source| TrackError::Write {
        path: path.to_path_buf(),
        source,
    }
}

const CSV_HEADER: &str = "t_s,start_sample,samples,prompt_i,prompt_q,early_power,late_power,\
code_rate_hz,carrier_freq_hz,code_phase_chips,code_periods,carrier_phase_cycles,\
pll_error_cycles,fll_error_hz,dll_error_chips,cn0_dbhz,cn0_noise_ref_dbhz,pld,phase_lock,\
freq_lock,code_lock,bit_sync,frame_sync,state";

fn csv_row(e: &TrackingEpoch, fs: f64, frame_sync: bool) -> String {
    let opt = |v: Option<f64>| v.map(|x| format!("{x:.3}")).unwrap_or_default();
    format!(
        "{:.6},{},{},{:.3},{:.3},{:.3},{:.3},{:.6},{:.4},{:.6},{},{:.5},{:.5},{:.3},{:.5},{},{},{},{},{},{},{},{},{:?}",
        e.start.0 as f64 / fs,
        e.start.0,
        e.samples,
        e.prompt_i,
        e.prompt_q,
        e.early_power,
        e.late_power,
        e.code_rate_hz,
        e.carrier_freq_hz,
        e.code_phase_chips,
        e.code_periods,
        e.carrier_phase_cycles,
        e.pll_error_cycles,
        e.fll_error_hz,
        e.dll_error_chips,
        opt(e.cn0_dbhz),
        opt(e.cn0_noise_ref_dbhz),
        opt(e.pld),
        e.phase_lock as u8,
        e.freq_lock as u8,
        e.code_lock as u8,
        e.bit_sync as u8,
        frame_sync as u8,
        e.state
    )
}

struct PlotData {
    cn0: Vec<(f64, f64)>,
    doppler: Vec<(f64, f64)>,
    pll: Vec<(f64, f64)>,
    dll: Vec<(f64, f64)>,
    iq: Vec<(f64, f64)>,
}

/// The per-satellite outputs of `track`, filled as `receiver::run` streams its events (keyed
/// by PRN: a channel slot can serve several satellites in turn).
struct TrackSink<'a> {
    fs_hz: f64,
    out: &'a Path,
    plot: bool,
    csv: BTreeMap<u8, std::io::BufWriter<std::fs::File>>,
    nav: Vec<NavRecord>,
    epochs: Vec<ObservationEpoch>,
    plots: BTreeMap<u8, PlotData>,
    io_error: Option<TrackError>,
}

impl TrackSink<'_> {
    fn channel(&mut self, prn: Prn) -> Result<(), TrackError> {
        if !self.csv.contains_key(&prn.0) {
            let path = self.out.join(csv_name(prn));
            let f = std::fs::File::create(&path).map_err(write_err(&path))?;
            let mut w = std::io::BufWriter::new(f);
            writeln!(w, "{CSV_HEADER}").map_err(write_err(&path))?;
            self.csv.insert(prn.0, w);
        }
        Ok(())
    }
}

impl ReceiverSink for TrackSink<'_> {
    fn tracking(&mut self, _k: usize, prn: Prn, out: &ChannelOutput, frame_sync: bool) {
        if self.io_error.is_some() {
            return;
        }
        if let Err(e) = self.channel(prn) {
            self.io_error = Some(e);
            return;
        }
        let fs = self.fs_hz;
        for e in &out.epochs {
            if let Some(w) = self.csv.get_mut(&prn.0) {
                if let Err(err) = writeln!(w, "{}", csv_row(e, fs, frame_sync)) {
                    self.io_error = Some(TrackError::Write {
                        path: self.out.join(csv_name(prn)),
                        source: err,
                    });
                    return;
                }
            }
            if self.plot {
                let t = e.start.0 as f64 / fs;
                let p = self.plots.entry(prn.0).or_insert_with(|| PlotData {
                    cn0: vec![],
                    doppler: vec![],
                    pll: vec![],
                    dll: vec![],
                    iq: vec![],
                });
                if let Some(c) = e.cn0_dbhz {
                    p.cn0.push((t, c));
                }
                p.doppler.push((t, e.carrier_freq_hz));
                p.pll.push((t, e.pll_error_cycles));
                p.dll.push((t, e.dll_error_chips));
                let norm = e.samples.max(1) as f64;
                p.iq.push((e.prompt_i / norm, e.prompt_q / norm));
            }
        }
    }

    fn nav_event(&mut self, prn: Prn, event: &NavEvent) {
        self.nav.push(NavRecord {
            prn: prn.0,
            event: event.clone(),
        });
    }

    fn observation(&mut self, epoch: &ObservationEpoch) {
        self.epochs.push(epoch.clone());
    }
}

fn csv_name(prn: Prn) -> String {
    format!("track_G{:02}.csv", prn.0)
}

/// Run `gnssrx track`: `receiver::run` with the PVT off, every found satellite on a channel.
pub fn run(args: TrackArgs) -> Result<Outcome, CliError> {
    let t0 = std::time::Instant::now();
    let prns: Vec<Prn> = match &args.prn {
        Some(list) => list
            .iter()
            .map(|&n| Prn::new(n).ok_or(TrackError::Prn(n)))
            .collect::<Result<_, _>>()?,
        None => Prn::all().collect(),
    };
    let mut src = SampleSource::open(&args.source.to_config(&args.file))?;
    let fs = src.fs_hz();
    std::fs::create_dir_all(&args.out).map_err(write_err(&args.out))?;

    let mut cfg = ReceiverConfig::new(args.ref_week);
    cfg.prns = prns.clone();
    cfg.max_channels = prns.len();
    cfg.obs_interval_ms = args.obs_interval_ms;
    cfg.block_ms = BLOCK_MS;
    cfg.pvt = None;
    cfg.smoothing = None;
    cfg.tracking = args.tracking.apply(cfg.tracking);
    let mut sink = TrackSink {
        fs_hz: fs,
        out: &args.out,
        plot: args.plot,
        csv: BTreeMap::new(),
        nav: Vec::new(),
        epochs: Vec::new(),
        plots: BTreeMap::new(),
        io_error: None,
    };
    let report = receiver::run(&mut src, &cfg, None, &mut sink)?;
    eprintln!(
        "gnssrx track: acquired {} of {} PRNs: {}",
        report.acquired.len(),
        prns.len(),
        report
            .acquired
            .iter()
            .map(|a| format!("{} {:+.0} Hz", a.prn, a.doppler_hz))
            .collect::<Vec<_>>()
            .join(", ")
    );
    if report.channels.is_empty() {
        if args.json {
            print_json(&TrackSummary {
                elapsed_s: t0.elapsed().as_secs_f64(),
                signal_s: src.duration_s(),
                channels: vec![],
            })?;
        }
        return Ok(Outcome::NoResult);
    }
    if let Some(e) = sink.io_error.take() {
        return Err(e.into());
    }
    for c in report.channels.iter().filter(|c| c.acquisitions > 0) {
        // A channel that never produced output still gets its (header-only) CSV.
        let prn = Prn(c.prn);
        sink.channel(prn)?;
        if let Some(w) = sink.csv.get_mut(&c.prn) {
            let path = args.out.join(csv_name(prn));
            w.flush().map_err(write_err(&path))?;
        }
    }
    let obs_path = args.out.join("observables.json");
    let s = serde_json::to_string(&sink.epochs)?;
    std::fs::write(&obs_path, s).map_err(write_err(&obs_path))?;
    let nav_path = args.out.join("nav.json");
    let s = serde_json::to_string_pretty(&sink.nav)?;
    std::fs::write(&nav_path, s).map_err(write_err(&nav_path))?;
    if args.plot {
        for (&prn, p) in &sink.plots {
            draw_channel_plots(&args.out, Prn(prn), p)?;
        }
    }
    // Each satellite's own figures, from the receiver's per-satellite report.
    let summary = TrackSummary {
        elapsed_s: t0.elapsed().as_secs_f64(),
        signal_s: report.signal_s,
        channels: report
            .channels
            .iter()
            .map(|c| ChannelSummary {
                prn: c.prn,
                locked_s: c.tracked_s,
                cn0_dbhz_mean: c.cn0_dbhz_mean,
                bit_sync: c.bit_sync,
                subframes_decoded: c.subframes_decoded,
                parity_failures: c.parity_failures,
                ephemeris: c.ephemeris,
                status: c.status,
            })
            .collect(),
    };
    for c in &summary.channels {
        eprintln!(
            "G{:02}: {}; locked {:.2} s, {}, bit sync {}, subframes {}, parity failures {}, ephemeris {}",
            c.prn,
            c.status.describe(),
            c.locked_s,
            crate::cli::process::cn0_text(c.cn0_dbhz_mean),
            c.bit_sync,
            c.subframes_decoded,
            c.parity_failures,
            c.ephemeris
        );
    }
    eprintln!(
        "gnssrx track: {:.2} s of signal in {:.2} s ({:.1}x real time)",
        summary.signal_s,
        summary.elapsed_s,
        summary.signal_s / summary.elapsed_s.max(1e-9)
    );
    if args.json {
        print_json(&summary)?;
    }
    Ok(Outcome::Done)
}

fn draw_channel_plots(dir: &Path, prn: Prn, p: &PlotData) -> Result<(), CliError> {
    let one =
        |name: &str, y: &str, pts: &[(f64, f64)], suffix: &str, color| -> Result<(), CliError> {
            let plot = LinePlot {
                title: format!("{prn} {name}"),
                x_label: "time (s)".into(),
                y_label: y.into(),
                series: vec![Series {
                    name: String::new(),
                    points: pts.to_vec(),
                    color,
                }],
                size_px: (900, 400),
            };
            draw_line_plot(
                &dir.join(format!("track_G{:02}_{suffix}.png", prn.0)),
                &plot,
            )?;
            Ok(())
        };
    one("C/N0", "C/N0 (dB-Hz)", &p.cn0, "cn0", PALETTE[0])?;
    one(
        "carrier Doppler",
        "Doppler (Hz)",
        &p.doppler,
        "doppler",
        PALETTE[1],
    )?;
    one(
        "PLL discriminator",
        "phase error (cycles)",
        &p.pll,
        "pll",
        PALETTE[2],
    )?;
    one(
        "DLL discriminator",
        "code error (chips)",
        &p.dll,
        "dll",
        PALETTE[3],
    )?;
    let plot = LinePlot {
        title: format!("{prn} prompt I/Q (per sample)"),
        x_label: "I".into(),
        y_label: "Q".into(),
        series: vec![Series {
            name: String::new(),
            points: p.iq.clone(),
            color: PALETTE[4],
        }],
        size_px: (600, 600),
    };
    draw_line_plot(&dir.join(format!("track_G{:02}_iq.png", prn.0)), &plot)?;
    Ok(())
}
