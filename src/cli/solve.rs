//! `gnssrx solve OBS NAV`: single-point positioning from another receiver's RINEX observation
//! file and a RINEX navigation file.
//!
//! Inputs: RINEX 2.1x/3.0x observation file (GPS L1 C/A code, optional phase for smoothing,
//! Doppler for velocity), RINEX navigation file (ephemerides, Klobuchar coefficients).
//! Options: `--iono on|off`, `--tropo off|saastamoinen`, `--tropo-mapping
//! black-eisner|cosecant`, `--mask DEG`, `--smoothing S`, `--ref-pos X,Y,Z | --ref-lla
//! LAT,LON,H`, `--out DIR`, `--strict`, `--json`.
//! Outputs: `pvt.csv` and `summary.json` in `--out DIR` (default [`DEFAULT_OUT_DIR`], as for
//! every command that writes files), the summary also on stdout with `--json`; a short human
//! summary on stderr. Exit code 1 when no epoch gives a fix.
//! Damaged records: by default a damaged observation epoch (or satellite record) or ephemeris
//! is skipped with one warning (file and line) per epoch or record, and counted in the summary
//! (`epochs_skipped`, `satellite_records_skipped`, `ephemerides_skipped`); `--strict` stops at
//! the first one instead. Damage in a file's header is always an error.
//! Units: metres, m/s, degrees at the interface.
//! References: see [`crate::pvt`] and [`crate::io::rinex::obs`].

use crate::cli::{print_json, CliError, Outcome, DEFAULT_OUT_DIR};
use crate::frames::{Ecef, Lla, Position, Vector};
use crate::io::rinex::nav::read_nav_with;
use crate::io::rinex::obs::read_obs_with;
use crate::io::rinex::{Dropped, OnDamage, Skipped};
use crate::pvt::stats::{accuracy, AccuracyStats, StatsReference};
use crate::pvt::{
    HatchConfig, HatchFilter, PvtConfig, PvtSolution, PvtSolver, RaimStatus, TropoMapping,
    TropoModel,
};
use crate::receiver::SolutionKind;
use clap::{Args, ValueEnum};
use serde::Serialize;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// `--iono on|off`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum OnOff {
    On,
    Off,
}

/// `--tropo off|saastamoinen`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum TropoArg {
    Off,
    Saastamoinen,
}

/// `--tropo-mapping black-eisner|cosecant`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum MappingArg {
    BlackEisner,
    Cosecant,
}

#[derive(Args, Debug, Clone)]
pub struct SolveArgs {
    /// RINEX observation file (2.10/2.11 or 3.0x).
    pub obs: PathBuf,
    /// RINEX navigation file (GPS ephemerides; Klobuchar coefficients from its header).
    pub nav: PathBuf,
    /// Broadcast (Klobuchar) ionosphere correction.
    #[arg(long, value_enum, default_value = "on")]
    pub iono: OnOff,
    /// Troposphere model.
    #[arg(long, value_enum, default_value = "saastamoinen")]
    pub tropo: TropoArg,
    /// Troposphere mapping function (cosecant = sec z, as RTKLIB applies Saastamoinen).
    #[arg(long, value_enum, default_value = "black-eisner")]
    pub tropo_mapping: MappingArg,
    /// Elevation mask, degrees.
    #[arg(long, default_value_t = 10.0)]
    pub mask: f64,
    /// Hatch carrier-smoothing window, s (0: off). With smoothing both the raw and the
    /// smoothed solutions are written.
    #[arg(long, default_value_t = 0.0)]
    pub smoothing: f64,
    /// Reference position for the statistics, ECEF metres `X,Y,Z`.
    #[arg(
        long,
        value_name = "X,Y,Z",
        conflicts_with = "ref_lla",
        allow_hyphen_values = true
    )]
    pub ref_pos: Option<String>,
    /// Reference position for the statistics, `LAT,LON,H` (degrees, degrees, metres).
    #[arg(long, value_name = "LAT,LON,H", allow_hyphen_values = true)]
    pub ref_lla: Option<String>,
    /// Output directory for pvt.csv and summary.json (created if missing).
    #[arg(long, value_name = "DIR", default_value = DEFAULT_OUT_DIR)]
    pub out: PathBuf,
    /// Horizontal alert limit, m: a fix whose horizontal protection level exceeds it is
    /// marked invalid (as is one whose RAIM test failed or was unavailable).
    #[arg(long, default_value_t = crate::pvt::integrity::DEFAULT_ALERT_LIMIT_M)]
    pub alert_limit_m: f64,
    /// C/N0 floor, dB-Hz: measurements below it are not used (default from the code-noise
    /// budget, see `pvt::integrity`; a negative value turns the floor off).
    #[arg(long, default_value_t = crate::pvt::integrity::DEFAULT_CN0_FLOOR_DBHZ, allow_hyphen_values = true)]
    pub cn0_floor: f64,
    /// Stop at the first damaged observation epoch or ephemeris instead of skipping it.
    #[arg(long)]
    pub strict: bool,
    /// Write the summary as one JSON document to stdout.
    #[arg(long)]
    pub json: bool,
}

/// A bad command-line value.
#[derive(Debug, thiserror::Error)]
#[error("{option}: expected {expected}, found {found:?}")]
pub struct ArgError {
    pub option: &'static str,
    pub expected: &'static str,
    pub found: String,
}

fn parse_triplet(
    option: &'static str,
    expected: &'static str,
    s: &str,
) -> Result<[f64; 3], ArgError> {
    let err = || ArgError {
        option,
        expected,
        found: s.to_string(),
    };
    let v: Vec<f64> = s
        .split(',')
        .map(|t| t.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|_| err())?;
    match v.as_slice() {
        [a, b, c] if v.iter().all(|x| x.is_finite()) => Ok([*a, *b, *c]),
        _ => Err(err()),
    }
}

/// The statistics reference chosen by `--ref-pos` / `--ref-lla` (the mean when neither).
pub fn reference_from_args(
    ref_pos: Option<&str>,
    ref_lla: Option<&str>,
) -> Result<StatsReference, ArgError> {
    if let Some(s) = ref_pos {
        let [x, y, z] = parse_triplet("--ref-pos", "X,Y,Z in metres", s)?;
        return Ok(StatsReference::Position(Position::new(x, y, z)));
    }
    if let Some(s) = ref_lla {
        let [lat, lon, h] = parse_triplet("--ref-lla", "LAT,LON,H (deg, deg, m)", s)?;
        if !(-90.0..=90.0).contains(&lat) || !(-180.0..=360.0).contains(&lon) {
            return Err(ArgError {
                option: "--ref-lla",
                expected: "latitude within +-90 deg and longitude within -180..360 deg",
                found: s.to_string(),
            });
        }
        return Ok(StatsReference::Position(
            Lla::from_deg(lat, lon, h).to_ecef(),
        ));
    }
    Ok(StatsReference::Mean)
}

/// The header line of `pvt.csv`: `hpl_m`/`vpl_m` are the protection levels (empty with fewer
/// than 5 satellites) and `valid` is 1 for a fix that may be used, 0 otherwise (see
/// [`crate::pvt::integrity`]).
pub const PVT_CSV_HEADER: &str = "gps_week,tow_s,x_m,y_m,z_m,lat_deg,lon_deg,height_m,\
vel_e_m_s,vel_n_m_s,vel_u_m_s,clock_bias_m,clock_drift_m_s,gdop,pdop,hdop,vdop,tdop,\
hpl_m,vpl_m,valid,sats_used,raim,solution";

/// Write `pvt.csv` rows for `(kind, solution)` pairs (empty velocity fields when unknown).
pub fn write_pvt_csv(path: &Path, rows: &[(SolutionKind, &PvtSolution)]) -> std::io::Result<()> {
    let mut w = PvtCsvWriter::new(std::io::BufWriter::new(std::fs::File::create(path)?))?;
    for (kind, s) in rows {
        w.write_row(*kind, s)?;
    }
    w.finish().map(drop)
}

/// `pvt.csv` written row by row as solutions arrive (the header first).
pub struct PvtCsvWriter<W: Write> {
    w: W,
}

impl<W: Write> PvtCsvWriter<W> {
    /// Start the file: writes the header line.
    pub fn new(mut w: W) -> std::io::Result<PvtCsvWriter<W>> {
        writeln!(w, "{PVT_CSV_HEADER}")?;
        Ok(PvtCsvWriter { w })
    }

    /// One solution row (empty velocity fields when unknown).
    pub fn write_row(&mut self, kind: SolutionKind, s: &PvtSolution) -> std::io::Result<()> {
        let p = s.position.to_array();
        let lla = s.position.to_lla();
        let venu = s.velocity_m_s.map(|v| s.position.to_enu(&v).xyz);
        let opt = |v: Option<f64>, prec: usize| v.map_or(String::new(), |x| format!("{x:.prec$}"));
        writeln!(
            self.w,
            "{},{:.6},{:.4},{:.4},{:.4},{:.9},{:.9},{:.4},{},{},{},{:.4},{},{:.3},{:.3},{:.3},{:.3},{:.3},{},{},{},{},{},{}",
            s.t.week(),
            s.t.tow_s(),
            p[0],
            p[1],
            p[2],
            lla.lat_deg(),
            lla.lon_deg(),
            lla.height_m,
            opt(venu.map(|v| v.x), 4),
            opt(venu.map(|v| v.y), 4),
            opt(venu.map(|v| v.z), 4),
            s.clock_bias_m,
            opt(s.clock_drift_m_s, 4),
            s.dop.gdop,
            s.dop.pdop,
            s.dop.hdop,
            s.dop.vdop,
            s.dop.tdop,
            opt(s.integrity.hpl_m(), 2),
            opt(s.integrity.vpl_m(), 2),
            u8::from(s.valid()),
            s.sats_used.len(),
            s.raim.as_str(),
            kind.as_str(),
        )
    }

    /// Flush and hand back the writer.
    pub fn finish(mut self) -> std::io::Result<W> {
        self.w.flush()?;
        Ok(self.w)
    }
}

/// `"position"` of the summary: the last fix.
#[derive(Debug, Clone, Serialize)]
pub struct SummaryPosition {
    pub ecef_m: [f64; 3],
    pub lla_deg: [f64; 3],
}

impl SummaryPosition {
    pub fn of(p: &Position<Ecef>) -> SummaryPosition {
        let lla = p.to_lla();
        SummaryPosition {
            ecef_m: p.to_array(),
            lla_deg: [lla.lat_deg(), lla.lon_deg(), lla.height_m],
        }
    }
}

/// The integrity block of the summaries: valid and invalid fixes, protection levels (over the
/// fixes that have them; a level that is infinite counts in `*_max_m` only as `null`) and the
/// measurements the screen excluded.
#[derive(Debug, Clone, Default, Serialize)]
pub struct IntegritySummary {
    pub alert_limit_m: f64,
    pub fixes_valid: usize,
    pub fixes_invalid: usize,
    pub hpl_mean_m: Option<f64>,
    pub hpl_max_m: Option<f64>,
    pub vpl_mean_m: Option<f64>,
    pub vpl_max_m: Option<f64>,
    /// Measurements below the C/N0 floor (raw solver's screen, every epoch).
    pub excluded_cn0_floor: usize,
    /// Measurements that failed the prediction check (raw solver's screen, every epoch).
    pub excluded_prediction: usize,
    #[serde(skip)]
    sums: [f64; 2],
    #[serde(skip)]
    n_pl: usize,
}

impl IntegritySummary {
    pub fn new(alert_limit_m: f64) -> IntegritySummary {
        IntegritySummary {
            alert_limit_m,
            ..Default::default()
        }
    }

    pub fn of<'a>(alert_limit_m: f64, sols: impl Iterator<Item = &'a PvtSolution>) -> Self {
        let mut c = IntegritySummary::new(alert_limit_m);
        for s in sols {
            c.add(s);
        }
        c
    }

    /// With the screen's exclusion counts.
    pub fn with_screen(mut self, c: crate::pvt::ScreenCounts) -> Self {
        self.excluded_cn0_floor = c.cn0_floor;
        self.excluded_prediction = c.prediction;
        self
    }

    /// Count one more solution.
    pub fn add(&mut self, s: &PvtSolution) {
        if s.valid() {
            self.fixes_valid += 1;
        } else {
            self.fixes_invalid += 1;
        }
        if let Some(p) = s.integrity.protection {
            if p.hpl_m.is_finite() && p.vpl_m.is_finite() {
                self.sums[0] += p.hpl_m;
                self.sums[1] += p.vpl_m;
                self.n_pl += 1;
                let n = self.n_pl as f64;
                self.hpl_mean_m = Some(self.sums[0] / n);
                self.vpl_mean_m = Some(self.sums[1] / n);
            }
            let max = |m: Option<f64>, v: f64| Some(m.map_or(v, |m: f64| m.max(v)));
            self.hpl_max_m = max(self.hpl_max_m, p.hpl_m).filter(|v| v.is_finite());
            self.vpl_max_m = max(self.vpl_max_m, p.vpl_m).filter(|v| v.is_finite());
        }
    }
}

/// Counts of the integrity outcomes.
#[derive(Debug, Clone, Default, Serialize)]
pub struct RaimCounts {
    pub passed: usize,
    pub excluded: usize,
    pub failed: usize,
    pub unavailable: usize,
}

impl RaimCounts {
    pub fn of<'a>(sols: impl Iterator<Item = &'a PvtSolution>) -> RaimCounts {
        let mut c = RaimCounts::default();
        for s in sols {
            c.add(s.raim);
        }
        c
    }

    /// Count one more solution.
    pub fn add(&mut self, status: RaimStatus) {
        match status {
            RaimStatus::Passed => self.passed += 1,
            RaimStatus::Excluded { .. } => self.excluded += 1,
            RaimStatus::Failed => self.failed += 1,
            RaimStatus::Unavailable => self.unavailable += 1,
        }
    }
}

#[derive(Debug, Serialize)]
struct SolveInput {
    obs: String,
    nav: String,
    rinex_version: f64,
    ephemerides: usize,
    iono_params: bool,
}

#[derive(Debug, Serialize)]
struct SolveSummary {
    command: &'static str,
    input: SolveInput,
    config: PvtConfig,
    smoothing_s: f64,
    epochs: usize,
    /// Observation epochs dropped because they were damaged.
    epochs_skipped: usize,
    /// Satellite records dropped from epochs that were otherwise kept.
    satellite_records_skipped: usize,
    /// Navigation records dropped because they were damaged.
    ephemerides_skipped: usize,
    /// Fixes of the primary solution, valid or not.
    fixes: usize,
    /// Fixes of the primary solution that are valid (the statistics are theirs).
    fixes_valid: usize,
    /// Fixes of the primary solution that are not valid (excluded from the statistics).
    fixes_invalid: usize,
    fixes_raw: usize,
    position: Option<SummaryPosition>,
    raim: RaimCounts,
    integrity: IntegritySummary,
    stats: Option<AccuracyStats>,
    stats_raw: Option<AccuracyStats>,
    elapsed_s: f64,
}

/// What the readers skipped, by kind.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
struct DamageCounts {
    epochs: usize,
    satellites: usize,
    ephemerides: usize,
}

impl DamageCounts {
    fn of<'a>(skipped: impl Iterator<Item = &'a Skipped>) -> DamageCounts {
        let mut c = DamageCounts::default();
        for s in skipped {
            match s.dropped {
                Dropped::Epoch => c.epochs += 1,
                Dropped::Satellites(n) => c.satellites += n,
                Dropped::Ephemeris => c.ephemerides += 1,
            }
        }
        c
    }
}

/// Statistics of the valid solutions (static receiver: velocity error = velocity).
pub fn solution_stats(sols: &[&PvtSolution], reference: StatsReference) -> Option<AccuracyStats> {
    let good: Vec<&&PvtSolution> = sols.iter().filter(|s| s.valid()).collect();
    let pos: Vec<Position<Ecef>> = good.iter().map(|s| s.position).collect();
    let vel: Vec<Vector<Ecef>> = good.iter().filter_map(|s| s.velocity_m_s).collect();
    accuracy(&pos, reference, &vel)
}

pub fn run(args: SolveArgs) -> Result<Outcome, CliError> {
    let start = Instant::now();
    let reference = reference_from_args(args.ref_pos.as_deref(), args.ref_lla.as_deref())?;
    let config = PvtConfig {
        elevation_mask_deg: args.mask,
        iono: args.iono == OnOff::On,
        tropo: match args.tropo {
            TropoArg::Off => TropoModel::Off,
            TropoArg::Saastamoinen => TropoModel::Saastamoinen,
        },
        tropo_mapping: match args.tropo_mapping {
            MappingArg::BlackEisner => TropoMapping::BlackEisner,
            MappingArg::Cosecant => TropoMapping::Cosecant,
        },
        alert_limit_m: args.alert_limit_m,
        screen: crate::pvt::ScreenConfig {
            cn0_floor_dbhz: (args.cn0_floor >= 0.0).then_some(args.cn0_floor),
            ..Default::default()
        },
        ..Default::default()
    };
    config.validate()?;
    let alert_limit_m = config.alert_limit_m;
    let smoothing = if args.smoothing > 0.0 {
        let c = HatchConfig {
            window_s: args.smoothing,
            ..Default::default()
        };
        c.validate()?;
        Some(c)
    } else if args.smoothing == 0.0 {
        None
    } else {
        return Err(Box::new(ArgError {
            option: "--smoothing",
            expected: "a window in seconds >= 0",
            found: args.smoothing.to_string(),
        }));
    };
    let on_damage = if args.strict {
        OnDamage::Fail
    } else {
        OnDamage::Skip
    };
    let obs_read = read_obs_with(&args.obs, on_damage)?;
    let nav_read = read_nav_with(&args.nav, on_damage)?;
    for s in obs_read.skipped.iter().chain(&nav_read.skipped) {
        eprintln!("solve: warning: {s}");
    }
    let damage = DamageCounts::of(obs_read.skipped.iter().chain(&nav_read.skipped));
    let (obs, nav) = (obs_read.value, nav_read.value);
    let store = nav.store();
    if store.is_empty() {
        return Err(format!("{}: no GPS ephemerides", args.nav.display()).into());
    }
    if config.iono && nav.iono.is_none() {
        eprintln!(
            "solve: warning: {} has no Klobuchar coefficients: the ionosphere is not corrected",
            args.nav.display()
        );
    }
    let mut raw_solver = PvtSolver::new(config.clone(), nav.iono)?;
    let mut smooth_solver = PvtSolver::new(config.clone(), nav.iono)?;
    let mut hatch = smoothing.map(HatchFilter::new);
    let mut raw = Vec::new();
    let mut smoothed = Vec::new();
    for epoch in &obs.epochs {
        if let Ok(s) = raw_solver.solve(epoch, &store) {
            raw.push(s);
        }
        if let Some(h) = hatch.as_mut() {
            let e = h.smooth(epoch);
            if let Ok(s) = smooth_solver.solve(&e, &store) {
                smoothed.push(s);
            }
        }
    }
    std::fs::create_dir_all(&args.out).map_err(|e| format!("{}: {e}", args.out.display()))?;
    let mut rows: Vec<(SolutionKind, &PvtSolution)> =
        raw.iter().map(|s| (SolutionKind::Raw, s)).collect();
    rows.extend(smoothed.iter().map(|s| (SolutionKind::Smoothed, s)));
    let csv_path = args.out.join("pvt.csv");
    write_pvt_csv(&csv_path, &rows).map_err(|e| format!("{}: {e}", csv_path.display()))?;
    let raw_refs: Vec<&PvtSolution> = raw.iter().collect();
    let stats_raw = solution_stats(&raw_refs, reference);
    let primary: &[PvtSolution] = if hatch.is_some() { &smoothed } else { &raw };
    let primary_refs: Vec<&PvtSolution> = primary.iter().collect();
    let stats = if hatch.is_some() {
        solution_stats(&primary_refs, reference)
    } else {
        stats_raw.clone()
    };
    let summary = SolveSummary {
        command: "solve",
        input: SolveInput {
            obs: args.obs.display().to_string(),
            nav: args.nav.display().to_string(),
            rinex_version: obs.header.version,
            ephemerides: store.len(),
            iono_params: nav.iono.is_some(),
        },
        config,
        smoothing_s: args.smoothing,
        epochs: obs.epochs.len(),
        epochs_skipped: damage.epochs,
        satellite_records_skipped: damage.satellites,
        ephemerides_skipped: damage.ephemerides,
        fixes: primary.len(),
        fixes_valid: primary.iter().filter(|s| s.valid()).count(),
        fixes_invalid: primary.iter().filter(|s| !s.valid()).count(),
        fixes_raw: raw.len(),
        position: primary
            .iter()
            .rev()
            .find(|s| s.valid())
            .map(|s| SummaryPosition::of(&s.position)),
        raim: RaimCounts::of(primary.iter()),
        integrity: IntegritySummary::of(alert_limit_m, primary.iter())
            .with_screen(raw_solver.screen_counts()),
        stats,
        stats_raw,
        elapsed_s: start.elapsed().as_secs_f64(),
    };
    let json = serde_json::to_string_pretty(&summary)?;
    let summary_path = args.out.join("summary.json");
    std::fs::write(&summary_path, format!("{json}\n"))
        .map_err(|e| format!("{}: {e}", summary_path.display()))?;
    eprintln!(
        "solve: {} epochs, {} fixes ({} valid, {} invalid){}",
        summary.epochs,
        summary.fixes,
        summary.fixes_valid,
        summary.fixes_invalid,
        if hatch.is_some() { " (smoothed)" } else { "" }
    );
    if damage != DamageCounts::default() {
        eprintln!(
            "  skipped as damaged: {} epochs, {} satellite records, {} ephemerides",
            damage.epochs, damage.satellites, damage.ephemerides
        );
    }
    if let Some(st) = &summary.stats {
        eprintln!(
            "  against {}: horizontal RMS {:.2} m, vertical RMS {:.2} m, CEP {:.2} m, 2DRMS {:.2} m",
            st.reference, st.horizontal_rms_m, st.vertical_rms_m, st.cep_m, st.twice_drms_m
        );
    }
    eprintln!(
        "  wrote {} and {}",
        csv_path.display(),
        summary_path.display()
    );
    if args.json {
        print_json(&summary)?;
    }
    Ok(if summary.fixes == 0 {
        Outcome::NoResult
    } else {
        Outcome::Done
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reference_parsing() {
        assert!(matches!(
            reference_from_args(None, None),
            Ok(StatsReference::Mean)
        ));
        let r = reference_from_args(Some("-3976219.1871,3382371.6040,3652511.1410"), None).unwrap();
        assert_eq!(
            r,
            StatsReference::Position(Position::new(-3976219.1871, 3382371.6040, 3652511.1410))
        );
        assert!(reference_from_args(Some("1,2"), None).is_err());
        assert!(reference_from_args(None, Some("95,0,0")).is_err());
        let e = reference_from_args(Some("a,b,c"), None)
            .unwrap_err()
            .to_string();
        assert!(e.contains("--ref-pos"), "{e}");
    }
}
