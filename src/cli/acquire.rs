//! `gnssrx acquire FILE`: cold FFT acquisition of GPS L1 C/A satellites in a sample file.
//!
//! Inputs: a sample file and the shared source flags ([`SourceArgs`], including `--skip-s`),
//! the PRNs to search (`--prn 1-32`, lists and ranges), the search grid and detector settings
//! ([`AcqConfig`]: `--doppler-max --doppler-step --coherent-ms --noncoherent --pfa
//! --alternate-blocks --verify-blocks --verify-candidates`). The search reads
//! [`Acquirer::samples_needed`] samples from the start of the source window (sample index 0,
//! after the skip). By default the detector is the multiple dwell (20 verification blocks)
//! after a first dwell of 1 ms x 10. A file too short for that is still searched, with a note
//! on stderr naming the dwell used: first without the verification dwell (single dwell), then,
//! if the first dwell does not fit either, with the largest non-coherent count `K` that fits
//! (a 4 ms file: 1 ms x 4). Flags given explicitly (`--noncoherent`, `--verify-blocks`) are
//! not changed: a file too short for them is an error (exit 2) that names the largest `K`
//! that fits.
//!
//! Outputs: a table on stderr (PRN, Doppler, code phase, code offset, metric, threshold and
//! dwell, C/N0, then the PRNs not found with their metric and threshold); with `--json` one
//! document on stdout, also when nothing is found (exit code 1):
//! `{"elapsed_s", "coherent_ms", "noncoherent", "verify_blocks", "notes": [..],
//! "satellites": [{"prn", "doppler_hz", "code_phase_chips", "code_offset_samples", "metric",
//! "threshold", "dwell": {"name", "coherent_ms", "noncoherent"}, "cn0_dbhz"}],
//! "not_found": [{"prn", "metric", "threshold", "dwell", "cross_correlation_of"?}],
//! "cancelled_interferers": [{"signal", "doppler_hz", "code_offset_samples", "cn0_dbhz"}]}`.
//! Each PRN's `metric` (peak over mean noise cell) is the one its decision compared with
//! `threshold` (the CFAR threshold of that dwell for `--pfa`), from the dwell named in `dwell`
//! (`"first"`: the FFT search; `"verification"`: the verification dwell on fresh samples, see
//! [`crate::acquisition::DetectionTest`]); a found PRN has `metric > threshold`, one not
//! found `metric <= threshold` unless `cross_correlation_of` names the stronger satellite it
//! was taken for an image of. `cancelled_interferers` are not rejections: they are the strong
//! GPS, SBAS and QZSS signals removed from the verification dwell's samples before the
//! weaker PRNs were verified (multiple dwell only). `elapsed_s` is the wall time of the search
//! itself (plans and code spectra built beforehand, file reading excluded); `notes` repeat
//! the notes printed on stderr (dwell adaptations). With `--plot DIR`, one delay-Doppler
//! surface PNG per detected PRN (`DIR/acq_Gnn.png`, metric = power over the noise mean).
//! Exit code 1 when nothing is found.
//!
//! Units: Hz, chips, samples (at the file's rate), dB-Hz, seconds. Conventions of the code
//! offset and phase: [`crate::acquisition::AcqResult`].
//! References: see [`crate::acquisition`].

use crate::acquisition::{
    AcqConfig, AcqError, AcqOutcome, AcqSurface, Acquirer, BitTransitionMode, DetectionTest,
    DwellKind, SearchRequest,
};
use crate::cli::source_args::SourceArgs;
use crate::cli::{print_json, CliError, Outcome};
use crate::io::SampleSource;
use crate::report::plot::{draw_heatmap, Heatmap, PlotError, DEFAULT_SIZE_PX};
use crate::signal::{Prn, CA_CODE_LENGTH};
use crate::units::SampleIndex;
use clap::Args;
use num_complex::Complex32;
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Most columns of a surface plot (lags are merged by their maximum beyond this).
const MAX_PLOT_COLUMNS: usize = CA_CODE_LENGTH;

/// A list of PRNs given as numbers and ranges (`1-32`, `3,7,10-12`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PrnList(pub Vec<Prn>);

/// Parse `--prn`: comma-separated PRNs 1-32 and inclusive ranges `a-b`; sorted, deduplicated.
pub fn parse_prn_list(s: &str) -> Result<PrnList, String> {
    let mut prns = Vec::new();
    let bad = |item: &str, why: &str| {
        format!("{item:?} {why}: expected PRNs 1-32 and ranges such as 1-32 or 3,7,10-12")
    };
    let prn = |item: &str, t: &str| -> Result<Prn, String> {
        t.trim()
            .parse::<u8>()
            .ok()
            .and_then(Prn::new)
            .ok_or_else(|| bad(item, "is not a PRN 1-32"))
    };
    for item in s.split(',').filter(|t| !t.trim().is_empty()) {
        match item.split_once('-') {
            Some((a, b)) => {
                let (a, b) = (prn(item, a)?, prn(item, b)?);
                if a > b {
                    return Err(bad(item, "is a decreasing range"));
                }
                prns.extend((a.0..=b.0).map(Prn));
            }
            None => prns.push(prn(item, item)?),
        }
    }
    if prns.is_empty() {
        return Err(bad(s, "names no PRN"));
    }
    prns.sort();
    prns.dedup();
    Ok(PrnList(prns))
}

/// Arguments of `gnssrx acquire`.
#[derive(Args, Debug, Clone)]
pub struct AcquireArgs {
    /// The sample file
    pub file: PathBuf,
    #[command(flatten)]
    pub source: SourceArgs,
    /// PRNs to search: numbers and ranges, e.g. 1-32 or 3,7,10-12
    #[arg(long, value_name = "LIST", default_value = "1-32", value_parser = parse_prn_list)]
    pub prn: PrnList,
    /// Half-width of the Doppler search, Hz
    #[arg(long = "doppler-max", value_name = "HZ", default_value_t = 5000.0)]
    pub doppler_max_hz: f64,
    /// Doppler step, Hz [default: half a bin, 1/(2T)]
    #[arg(long = "doppler-step", value_name = "HZ")]
    pub doppler_step_hz: Option<f64>,
    /// Coherent integration, ms (1-20)
    #[arg(long = "coherent-ms", value_name = "N", default_value_t = 1)]
    pub coherent_ms: u32,
    /// Blocks summed non-coherently [default: 10, or the largest that fits a shorter file,
    /// with a note]
    #[arg(long, value_name = "K")]
    pub noncoherent: Option<u32>,
    /// False-alarm probability per PRN search
    #[arg(long, value_name = "P", default_value_t = 1e-3)]
    pub pfa: f64,
    /// Avoid data-bit transitions: two sets of blocks 10 ms apart, keep the better (coherent
    /// time at most 10 ms; reads 20*K ms)
    #[arg(long = "alternate-blocks")]
    pub alternate_blocks: bool,
    /// Blocks of the verification dwell on fresh samples after the first dwell (multiple-dwell
    /// detector; 0: single dwell, threshold on the first dwell) [default: 20, or 0 with a note
    /// when the file is too short for it]
    #[arg(long = "verify-blocks", value_name = "N")]
    pub verify_blocks: Option<u32>,
    /// First-dwell candidates per PRN taken to the verification dwell (1-64)
    #[arg(long = "verify-candidates", value_name = "M", default_value_t = 8)]
    pub verify_candidates: u32,
    /// Write one JSON document to stdout
    #[arg(long)]
    pub json: bool,
    /// Write a delay-Doppler surface PNG per detected PRN into this directory
    #[arg(long, value_name = "DIR")]
    pub plot: Option<PathBuf>,
}

/// `acquire` failures beyond the source's own errors.
#[derive(Debug, thiserror::Error)]
pub enum AcquireError {
    /// The configuration or the file does not allow a search.
    #[error("{path}: {source}")]
    Acquisition {
        /// The sample file.
        path: String,
        /// What the acquisition rejected.
        source: AcqError,
    },
    /// The plot directory could not be created.
    #[error("--plot {path}: cannot create the directory: {source}")]
    PlotDir {
        /// The directory.
        path: String,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The file is too short for the search asked for (an explicit `--noncoherent` or
    /// `--verify-blocks`, or not even one coherent block).
    #[error(
        "{path}: holds {available} samples ({available_ms:.1} ms at the file's rate), the \
         search needs {needed} ({what}); {hint}"
    )]
    TooShort {
        /// The sample file.
        path: String,
        /// Samples in the file (after `--skip-s`, within `--duration-s`).
        available: usize,
        /// The same in ms.
        available_ms: f64,
        /// Samples the search needs.
        needed: usize,
        /// The dwell that does not fit.
        what: String,
        /// What would fit.
        hint: String,
    },
    /// A plot could not be drawn.
    #[error(transparent)]
    Plot(#[from] PlotError),
}

/// The dwell a PRN's metric comes from, in the JSON report.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DwellJson {
    /// `"first"` (the FFT search) or `"verification"` (fresh samples after it).
    pub name: DwellKind,
    /// Coherent integration, ms.
    pub coherent_ms: u32,
    /// Blocks summed non-coherently.
    pub noncoherent: u32,
}

impl DwellJson {
    fn of(t: &DetectionTest) -> DwellJson {
        DwellJson {
            name: t.dwell,
            coherent_ms: t.coherent_ms,
            noncoherent: t.noncoherent,
        }
    }

    /// `first 1 ms x 10`.
    fn label(&self) -> String {
        let name = match self.name {
            DwellKind::First => "first",
            DwellKind::Verification => "verification",
        };
        format!("{name} {} ms x {}", self.coherent_ms, self.noncoherent)
    }
}

/// One detection in the JSON report.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SatelliteJson {
    /// PRN number.
    pub prn: u8,
    /// Doppler, Hz.
    pub doppler_hz: f64,
    /// Code phase at the first sample, chips.
    pub code_phase_chips: f64,
    /// Samples from the first sample to the next code start.
    pub code_offset_samples: f64,
    /// Peak over mean noise cell of the dwell that decided (`dwell`).
    pub metric: f64,
    /// The detection threshold `metric` was compared with (CFAR, `--pfa`).
    pub threshold: f64,
    /// The dwell `metric` and `threshold` belong to.
    pub dwell: DwellJson,
    /// C/N0 estimate, dB-Hz.
    pub cn0_dbhz: f64,
}

/// A PRN below threshold in the JSON report.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct NotFoundJson {
    /// PRN number.
    pub prn: u8,
    /// Peak over mean noise cell of the dwell that decided (`dwell`; with a verification
    /// dwell, the candidate closest to its threshold).
    pub metric: f64,
    /// The detection threshold `metric` was compared with (CFAR, `--pfa`).
    pub threshold: f64,
    /// The dwell `metric` and `threshold` belong to.
    pub dwell: DwellJson,
    /// Set when the metric passed but the detection was taken for a cross-correlation image
    /// of this much stronger satellite (`G05`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub cross_correlation_of: Option<String>,
}

/// A strong signal removed from the verification dwell's samples before the weaker PRNs were
/// verified (an interferer taken out, not a rejected detection), in the JSON report.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CancelledJson {
    /// RINEX 3 name: `G05`, or `J02` for QZSS PRN 194.
    pub signal: String,
    /// Doppler, Hz.
    pub doppler_hz: f64,
    /// Samples from the first sample to the next code start.
    pub code_offset_samples: f64,
    /// C/N0 from its first dwell, dB-Hz.
    pub cn0_dbhz: f64,
}

/// The JSON document of `gnssrx acquire --json`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AcquireReport {
    /// Wall time of the search, s.
    pub elapsed_s: f64,
    /// Coherent integration of the first dwell, ms.
    pub coherent_ms: u32,
    /// Blocks summed non-coherently in the first dwell (adapted to a short file, see `notes`).
    pub noncoherent: u32,
    /// Detected satellites, by PRN.
    pub satellites: Vec<SatelliteJson>,
    /// PRNs searched but not found, by PRN.
    pub not_found: Vec<NotFoundJson>,
    /// Blocks of the verification dwell used (0: single dwell).
    pub verify_blocks: u32,
    /// How the dwell was adapted to the file (also printed on stderr); empty when the
    /// configured dwell fits.
    pub notes: Vec<String>,
    /// Strong signals removed from the verification dwell's samples before the weaker PRNs
    /// were verified (multiple dwell only): the strong GPS detections and strong SBAS and
    /// QZSS signals. Not rejections.
    pub cancelled_interferers: Vec<CancelledJson>,
}

/// Default non-coherent count of the first dwell (`--noncoherent`).
const DEFAULT_NONCOHERENT: u32 = 10;

/// `cfg` fitted to `available` samples at `fs_hz`: without the verification dwell when it
/// does not fit and `verify_explicit` is false, then with the largest non-coherent count that
/// fits when the first dwell does not fit and `k_explicit` is false. Returns the configuration
/// and the notes naming each change; `Err` when even that does not fit (or an explicit flag
/// does not).
pub fn fit_to_file(
    path: &str,
    fs_hz: f64,
    available: usize,
    mut cfg: AcqConfig,
    k_explicit: bool,
    verify_explicit: bool,
) -> Result<(AcqConfig, Vec<String>), CliError> {
    let acq_err = |source: AcqError| AcquireError::Acquisition {
        path: path.to_string(),
        source,
    };
    let needed = |c: &AcqConfig| Acquirer::samples_needed_for(fs_hz, c).map_err(acq_err);
    let available_ms = available as f64 / fs_hz * 1e3;
    let first_dwell = |c: &AcqConfig| {
        let layout = match c.bit_mode {
            BitTransitionMode::Contiguous => "",
            BitTransitionMode::AlternateBlocks => ", alternate blocks",
        };
        format!(
            "a first dwell of {} ms x {}{layout}",
            c.coherent_ms, c.noncoherent
        )
    };
    // The largest K (at most the configured one) whose single dwell fits.
    let largest_k = |c: &AcqConfig| -> Result<Option<u32>, CliError> {
        for k in (1..=c.noncoherent).rev() {
            let single = AcqConfig {
                noncoherent: k,
                verify_noncoherent: 0,
                ..c.clone()
            };
            if needed(&single)? <= available {
                return Ok(Some(k));
            }
        }
        Ok(None)
    };
    let too_short = |c: &AcqConfig, what: String, hint: String| -> Result<CliError, CliError> {
        Ok(AcquireError::TooShort {
            path: path.to_string(),
            available,
            available_ms,
            needed: needed(c)?,
            what,
            hint,
        }
        .into())
    };
    let mut notes = Vec::new();
    if cfg.verify_noncoherent > 0 && needed(&cfg)? > available {
        if verify_explicit {
            let hint = "try --verify-blocks 0 (single dwell) or fewer blocks".to_string();
            let what = format!(
                "{} and a verification dwell of {} blocks",
                first_dwell(&cfg),
                cfg.verify_noncoherent
            );
            return Err(too_short(&cfg, what, hint)?);
        }
        notes.push(format!(
            "{path} holds {available} samples ({available_ms:.1} ms), the {}-block \
             verification dwell needs {} samples: single dwell (--verify-blocks 0)",
            cfg.verify_noncoherent,
            needed(&cfg)?
        ));
        cfg.verify_noncoherent = 0;
    }
    if needed(&cfg)? > available {
        let hint = match largest_k(&cfg)? {
            Some(k) => format!("the largest --noncoherent that fits is {k}"),
            None => format!(
                "not even one block of {} ms fits (try a smaller --coherent-ms)",
                cfg.coherent_ms
            ),
        };
        match largest_k(&cfg)? {
            Some(k) if !k_explicit => {
                notes.push(format!(
                    "{path} holds {available} samples ({available_ms:.1} ms), {} needs {}: \
                     searching with {} ms coherent x {k} non-coherent (the largest K that fits)",
                    first_dwell(&cfg),
                    needed(&cfg)?,
                    cfg.coherent_ms
                ));
                cfg.noncoherent = k;
            }
            _ => return Err(too_short(&cfg, first_dwell(&cfg), hint)?),
        }
    }
    Ok((cfg, notes))
}

/// Run `gnssrx acquire`.
pub fn run(args: AcquireArgs) -> Result<Outcome, CliError> {
    let path_str = args.file.display().to_string();
    let acq_err = |source: AcqError| AcquireError::Acquisition {
        path: path_str.clone(),
        source,
    };
    let src = SampleSource::open(&args.source.to_config(&args.file))?;
    let cfg = AcqConfig {
        coherent_ms: args.coherent_ms,
        noncoherent: args.noncoherent.unwrap_or(DEFAULT_NONCOHERENT),
        doppler_max_hz: args.doppler_max_hz,
        doppler_step_hz: args.doppler_step_hz,
        pfa: args.pfa,
        bit_mode: if args.alternate_blocks {
            BitTransitionMode::AlternateBlocks
        } else {
            BitTransitionMode::Contiguous
        },
        verify_noncoherent: args
            .verify_blocks
            .unwrap_or(AcqConfig::default().verify_noncoherent),
        verify_candidates: args.verify_candidates,
    };
    let available = src.len_samples().min(usize::MAX as u64) as usize;
    let (cfg, notes) = fit_to_file(
        &path_str,
        src.fs_hz(),
        available,
        cfg,
        args.noncoherent.is_some(),
        args.verify_blocks.is_some(),
    )?;
    for n in &notes {
        eprintln!("note: {n}");
    }
    let mut acq = Acquirer::new(src.fs_hz(), &cfg).map_err(acq_err)?;
    let mut samples = vec![Complex32::new(0.0, 0.0); acq.samples_needed()];
    let got = src.try_read_at(SampleIndex(0), &mut samples)?;
    samples.truncate(got);

    let start = Instant::now();
    let outcomes = acq
        .cold(&samples, SampleIndex(0), &args.prn.0)
        .map_err(acq_err)?;
    let elapsed_s = start.elapsed().as_secs_f64();

    let report = report(elapsed_s, &acq, &outcomes, notes);
    print_table(&path_str, src.fs_hz(), &acq, &report);
    if let Some(dir) = &args.plot {
        std::fs::create_dir_all(dir).map_err(|source| AcquireError::PlotDir {
            path: dir.display().to_string(),
            source,
        })?;
        for r in outcomes.iter().filter_map(|o| o.found()) {
            let req = SearchRequest::cold(r.prn, cfg.doppler_max_hz);
            let surface = acq
                .surface(&samples, SampleIndex(0), &req)
                .map_err(acq_err)?;
            let png = dir.join(format!("acq_G{:02}.png", r.prn.0));
            let name = args
                .file
                .file_name()
                .map_or_else(|| path_str.clone(), |n| n.to_string_lossy().into_owned());
            plot_surface(&png, &surface, &name)?;
            eprintln!("wrote {}", png.display());
        }
    }
    if args.json {
        print_json(&report)?;
    }
    Ok(if report.satellites.is_empty() {
        Outcome::NoResult
    } else {
        Outcome::Done
    })
}

/// The JSON report of a search.
fn report(
    elapsed_s: f64,
    acq: &Acquirer,
    outcomes: &[AcqOutcome],
    notes: Vec<String>,
) -> AcquireReport {
    let mut satellites = Vec::new();
    let mut not_found = Vec::new();
    for o in outcomes {
        // The detection test of this PRN (the outcomes and the tests are both sorted by PRN).
        let test = acq
            .detection_tests()
            .iter()
            .find(|t| t.prn == o.prn())
            .copied();
        let (metric, threshold, dwell) = match &test {
            Some(t) => (t.metric, t.threshold, DwellJson::of(t)),
            None => (
                match o {
                    AcqOutcome::Found(r) => r.metric,
                    AcqOutcome::NotFound { metric, .. } => *metric,
                },
                f64::NAN,
                DwellJson {
                    name: DwellKind::First,
                    coherent_ms: acq.config().coherent_ms,
                    noncoherent: acq.config().noncoherent,
                },
            ),
        };
        match o {
            AcqOutcome::Found(r) => satellites.push(SatelliteJson {
                prn: r.prn.0,
                doppler_hz: r.doppler_hz,
                code_phase_chips: r.code_phase_chips,
                code_offset_samples: r.code_offset_samples,
                metric,
                threshold,
                dwell,
                cn0_dbhz: r.cn0_dbhz,
            }),
            AcqOutcome::NotFound { prn, .. } => not_found.push(NotFoundJson {
                prn: prn.0,
                metric,
                threshold,
                dwell,
                cross_correlation_of: test.and_then(|t| t.image_of).map(|p| p.to_string()),
            }),
        }
    }
    AcquireReport {
        elapsed_s,
        coherent_ms: acq.config().coherent_ms,
        noncoherent: acq.config().noncoherent,
        verify_blocks: acq.config().verify_noncoherent,
        notes,
        satellites,
        not_found,
        cancelled_interferers: acq
            .cancelled()
            .iter()
            .map(|c| CancelledJson {
                signal: c.signal.to_string(),
                doppler_hz: c.doppler_hz,
                code_offset_samples: c.code_offset_samples,
                cn0_dbhz: c.cn0_dbhz,
            })
            .collect(),
    }
}

fn print_table(path: &str, fs_hz: f64, acq: &Acquirer, report: &AcquireReport) {
    let cfg = acq.config();
    let dwell = match cfg.verify_noncoherent {
        0 => "single dwell".to_string(),
        k => format!("verified over {k} blocks"),
    };
    eprintln!(
        "{path}: fs {:.6} MHz, {} ms coherent x {} ({dwell}), Doppler ±{} Hz step {:.1} Hz, \
         Pfa {:e}; search {:.3} s",
        fs_hz / 1e6,
        cfg.coherent_ms,
        cfg.noncoherent,
        cfg.doppler_max_hz,
        acq.doppler_step_hz(),
        cfg.pfa,
        report.elapsed_s
    );
    eprintln!(
        " PRN  Doppler(Hz)  code(chips)  offset(samples)  metric  threshold  dwell                    \
         C/N0(dB-Hz)"
    );
    for s in &report.satellites {
        eprintln!(
            " G{:02}  {:+11.1}  {:11.3}  {:15.2}  {:6.1}  {:9.2}  {:<23}  {:11.1}",
            s.prn,
            s.doppler_hz,
            s.code_phase_chips,
            s.code_offset_samples,
            s.metric,
            s.threshold,
            s.dwell.label(),
            s.cn0_dbhz
        );
    }
    if !report.not_found.is_empty() {
        let list: Vec<String> = report
            .not_found
            .iter()
            .map(|n| {
                let image = n
                    .cross_correlation_of
                    .as_ref()
                    .map_or(String::new(), |p| format!(", cross-correlation of {p}"));
                format!(
                    "G{:02} {:.2}/{:.2} ({}{image})",
                    n.prn,
                    n.metric,
                    n.threshold,
                    n.dwell.label()
                )
            })
            .collect();
        eprintln!("not found (metric/threshold, dwell): {}", list.join(", "));
    }
    if !report.cancelled_interferers.is_empty() {
        let list: Vec<String> = report
            .cancelled_interferers
            .iter()
            .map(|c| {
                format!(
                    "{} {:+.0} Hz {:.1} dB-Hz",
                    c.signal, c.doppler_hz, c.cn0_dbhz
                )
            })
            .collect();
        eprintln!(
            "strong signals removed from the verification samples (interferers, not \
             rejections): {}",
            list.join(", ")
        );
    }
    eprintln!(
        "{} of {} PRNs found",
        report.satellites.len(),
        report.satellites.len() + report.not_found.len()
    );
}

/// Draw the surface as a heatmap: x = code phase (chips, lags merged by their maximum),
/// y = Doppler (Hz), colour = power over the noise mean.
fn plot_surface(png: &Path, s: &AcqSurface, source: &str) -> Result<(), PlotError> {
    let group = s.lags.div_ceil(MAX_PLOT_COLUMNS);
    let scale = if s.noise_mean > 0.0 {
        1.0 / s.noise_mean
    } else {
        1.0
    };
    let values: Vec<Vec<f64>> = s
        .power
        .chunks(s.lags)
        .map(|row| {
            row.chunks(group)
                .map(|g| g.iter().fold(0.0f64, |m, &v| m.max(v as f64)) * scale)
                .collect()
        })
        .collect();
    let step = if s.doppler_hz.len() > 1 {
        s.doppler_hz[1] - s.doppler_hz[0]
    } else {
        1.0
    };
    let first = s.doppler_hz.first().copied().unwrap_or(0.0);
    let last = s.doppler_hz.last().copied().unwrap_or(0.0);
    let title = match &s.outcome {
        AcqOutcome::Found(r) => format!(
            "{} {source}: {:+.0} Hz, {:.1} chips, metric {:.1}",
            s.prn, r.doppler_hz, r.code_phase_chips, r.metric
        ),
        AcqOutcome::NotFound { metric, .. } => format!("{} {source}: metric {metric:.1}", s.prn),
    };
    draw_heatmap(
        png,
        &Heatmap {
            title,
            x_label: "code lag (chips from the first sample to a code start)".into(),
            y_label: "Doppler (Hz)".into(),
            x_range: (0.0, CA_CODE_LENGTH as f64),
            y_range: (first - step / 2.0, last + step / 2.0),
            values,
            size_px: DEFAULT_SIZE_PX,
        },
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn prn_lists_and_ranges() {
        let l = parse_prn_list("1-3,7, 5,2").unwrap();
        assert_eq!(l.0, vec![Prn(1), Prn(2), Prn(3), Prn(5), Prn(7)]);
        assert_eq!(parse_prn_list("1-32").unwrap().0.len(), 32);
        for bad in ["0", "33", "5-2", "a", "", "1-", "1--3"] {
            assert!(parse_prn_list(bad).is_err(), "{bad}");
        }
    }
}
