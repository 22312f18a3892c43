//! `gnssrx rtk --base B --rover R --nav N [--base-pos X,Y,Z] [--mode dgps|static|kinematic]
//! --out DIR [--json] [--rover-ref X,Y,Z]`: relative positioning of a rover against a base
//! from two RINEX observation files.
//!
//! Inputs: base and rover RINEX 2.1x/3.0x observation files (GPS L1 code and phase), a RINEX
//! navigation file, the base position (ECEF, m; the base file's `APPROX POSITION XYZ` when
//! `--base-pos` is not given, with a warning), optionally the rover's reference position for
//! the statistics. Epochs are matched by GPS time (within [`EPOCH_MATCH_TOLERANCE_S`]).
//! Outputs in `--out DIR`: `rtk.pos` (RTKLIB's `.pos` layout, ECEF, GPST calendar time, Q 1
//! fixed / 2 float / 4 DGPS), `rtk.csv` (ENU baseline, status, ratio, satellites), `rtk.nmea`
//! (GGA quality 4 fixed / 5 float / 2 DGPS, ellipsoidal height) and `summary.json` (also on
//! stdout with `--json`): `epochs`, `fix_rate` (0-1, of the epochs with a solution), `first_fix_s`
//! (from the first matched epoch), `wrong_fixes` (fixed epochs farther than
//! [`WRONG_FIX_THRESHOLD_M`] from the reference), `baseline_error_enu_mean_m` and
//! `baseline_error_rms_m` (fixed epochs, E/N/U, m), timing and the filter's counters.
//! Exit code 1 when no epoch gives a solution.
//! Units: metres, seconds, degrees at the interface.
//! References: RTKLIB 2.4 manual, appendix B.2 (`.pos` format); see [`crate::rtk`].

use crate::cli::solve::ArgError;
use crate::cli::{print_json, CliError, Outcome, DEFAULT_OUT_DIR};
use crate::frames::{Ecef, Position};
use crate::io::rinex::nav::read_nav_with;
use crate::io::rinex::obs::read_obs_with;
use crate::io::rinex::OnDamage;
use crate::report::nmea;
use crate::rtk::dd::match_epochs;
use crate::rtk::filter::{FixStatus, RtkConfig, RtkCounters, RtkFilter, RtkMode, RtkSolution};
use clap::{Args, ValueEnum};
use serde::Serialize;
use std::fmt::Write as _;
use std::path::PathBuf;
use std::time::Instant;

/// A fixed epoch farther than this (3-D, m) from the rover reference counts as a wrong fix
/// (one cycle on one double difference moves the position by 19 cm or more).
pub const WRONG_FIX_THRESHOLD_M: f64 = 0.10;
/// Base and rover time tags closer than this are one epoch, s (RTKLIB 2.4.3's DTTOL): gnssrx
/// receivers' tags differ by up to 0.5 ms, receivers that let their clock drift between
/// millisecond steps by more (the GEONET Trimbles: up to 9 ms over the hour); each receiver's geometry is computed at its own
/// time tag, so the difference does not enter the double differences.
pub const EPOCH_MATCH_TOLERANCE_S: f64 = 0.025;
/// GPS - UTC for the NMEA time fields when the observation header gives none, s.
const DEFAULT_LEAP_SECONDS: i32 = 18;

/// `--mode`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ModeArg {
    Dgps,
    Static,
    Kinematic,
}

#[derive(Args, Debug, Clone)]
pub struct RtkArgs {
    /// Base station RINEX observation file.
    #[arg(long)]
    pub base: PathBuf,
    /// Rover RINEX observation file.
    #[arg(long)]
    pub rover: PathBuf,
    /// RINEX navigation file (GPS ephemerides).
    #[arg(long)]
    pub nav: Option<PathBuf>,
    /// Base position, ECEF metres `X,Y,Z` (default: the base file's APPROX POSITION XYZ).
    #[arg(long, value_name = "X,Y,Z", allow_hyphen_values = true)]
    pub base_pos: Option<String>,
    /// Processing mode.
    #[arg(long, value_enum, default_value = "kinematic")]
    pub mode: ModeArg,
    /// Elevation mask, degrees.
    #[arg(long, default_value_t = 15.0)]
    pub mask: f64,
    /// Ratio-test threshold of the ambiguity validation.
    #[arg(long, default_value_t = 3.0)]
    pub ratio: f64,
    /// Rover reference position for the statistics, ECEF metres `X,Y,Z`.
    #[arg(long, value_name = "X,Y,Z", allow_hyphen_values = true)]
    pub rover_ref: Option<String>,
    /// Output directory (created if missing).
    #[arg(long, value_name = "DIR", default_value = DEFAULT_OUT_DIR)]
    pub out: PathBuf,
    /// Write the summary as one JSON document to stdout.
    #[arg(long)]
    pub json: bool,
}

fn triplet(option: &'static str, s: &str) -> Result<Position<Ecef>, ArgError> {
    let err = || ArgError {
        option,
        expected: "X,Y,Z in metres (ECEF)",
        found: s.to_string(),
    };
    let v: Vec<f64> = s
        .split(',')
        .map(|t| t.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|_| err())?;
    match v.as_slice() {
        [x, y, z] if v.iter().all(|c| c.is_finite()) => Ok(Position::new(*x, *y, *z)),
        _ => Err(err()),
    }
}

/// `summary.json`.
#[derive(Debug, Serialize)]
pub struct RtkSummary {
    pub command: &'static str,
    pub mode: RtkMode,
    pub base: String,
    pub rover: String,
    pub base_position_ecef_m: [f64; 3],
    pub rover_reference_ecef_m: Option<[f64; 3]>,
    /// Matched epochs processed.
    pub epochs: usize,
    pub solutions: usize,
    pub fixed: usize,
    pub float: usize,
    pub dgps: usize,
    /// Fixed epochs over epochs with a solution (0-1; RTKLIB's figure: epochs with fewer
    /// than 5 common satellites above the mask have no solution and are left out).
    pub fix_rate: f64,
    /// Seconds from the first matched epoch to the first fixed one.
    pub first_fix_s: Option<f64>,
    pub wrong_fixes: Option<usize>,
    pub wrong_fix_threshold_m: f64,
    /// Mean and RMS of the fixed baseline's error (E, N, U), m, against the reference.
    pub baseline_error_enu_mean_m: Option<[f64; 3]>,
    pub baseline_error_rms_m: Option<[f64; 3]>,
    /// Mean and RMS of the error of every solution (fixed or not), m.
    pub all_error_enu_mean_m: Option<[f64; 3]>,
    pub all_error_rms_m: Option<[f64; 3]>,
    /// Mean fixed baseline, E/N/U from the base, m, and its length.
    pub baseline_enu_mean_m: Option<[f64; 3]>,
    pub baseline_length_m: Option<f64>,
    pub counters: RtkCounters,
    pub elapsed_s: f64,
    /// Filter time per epoch (reading excluded), ms.
    pub ms_per_epoch: f64,
}

fn mean_rms(v: &[[f64; 3]]) -> Option<([f64; 3], [f64; 3])> {
    if v.is_empty() {
        return None;
    }
    let n = v.len() as f64;
    let mut mean = [0.0; 3];
    let mut rms = [0.0; 3];
    for e in v {
        for k in 0..3 {
            mean[k] += e[k] / n;
            rms[k] += e[k] * e[k] / n;
        }
    }
    Some((mean, rms.map(f64::sqrt)))
}

/// The `.pos` file text (RTKLIB 2.4 `outsol` layout with `out-solformat=xyz`).
pub fn format_pos(
    sols: &[RtkSolution],
    base: &Position<Ecef>,
    mode: RtkMode,
    inputs: &[String],
) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "% program   : gnssrx rtk {}", env!("CARGO_PKG_VERSION"));
    for i in inputs {
        let _ = writeln!(s, "% inp file  : {i}");
    }
    let mode = match mode {
        RtkMode::Dgps => "dgps",
        RtkMode::Static => "static",
        RtkMode::Kinematic => "kinematic",
    };
    let _ = writeln!(s, "% pos mode  : {mode}");
    let _ = writeln!(s, "% freqs     : L1");
    let b = base.to_array();
    let _ = writeln!(s, "% ref pos   :{:14.4}{:15.4}{:15.4}", b[0], b[1], b[2]);
    let _ = writeln!(s, "%");
    let _ = writeln!(
        s,
        "% (x/y/z-ecef=WGS84,Q=1:fix,2:float,4:dgps,ns=# of satellites)"
    );
    let _ = writeln!(
        s,
        "%  GPST                      x-ecef(m)      y-ecef(m)      z-ecef(m)   Q  ns   sdx(m)   sdy(m)   sdz(m)  sdxy(m)  sdyz(m)  sdzx(m) age(s)  ratio"
    );
    for sol in sols {
        let c = sol.t.to_utc(0);
        let p = sol.rover.to_array();
        let v = sol.position_covariance_m2;
        let sd = |x: f64| x.abs().sqrt();
        let sgn = |x: f64| if x < 0.0 { -sd(x) } else { sd(x) };
        let _ = writeln!(
            s,
            "{:04}/{:02}/{:02} {:02}:{:02}:{:06.3} {:14.4} {:14.4} {:14.4} {:3} {:3} {:8.4} {:8.4} {:8.4} {:8.4} {:8.4} {:8.4} {:6.2} {:6.1}",
            c.year, c.month, c.day, c.hour, c.minute, c.second,
            p[0], p[1], p[2],
            sol.status.rtklib_q(), sol.sats,
            sd(v[0][0]), sd(v[1][1]), sd(v[2][2]), sgn(v[0][1]), sgn(v[1][2]), sgn(v[2][0]),
            0.0, sol.ratio.min(999.9),
        );
    }
    s
}

/// One GGA sentence of an RTK solution.
fn gga(sol: &RtkSolution, leap_seconds: i32) -> String {
    let lla = sol.rover.to_lla();
    let u = nmea::utc_fields(sol.t, leap_seconds, 2);
    nmea::sentence(&format!(
        "GPGGA,{:02}{:02}{:02}.{:02},{},{},{},{:02},,{:.3},M,0.0,M,,",
        u.hour,
        u.minute,
        u.second,
        u.fraction,
        nmea::lat_field(lla.lat_deg()),
        nmea::lon_field(lla.lon_deg()),
        sol.status.gga_quality(),
        sol.sats.min(99),
        lla.height_m,
    ))
}

pub fn run(args: RtkArgs) -> Result<Outcome, CliError> {
    let start = Instant::now();
    let Some(nav_path) = args.nav.clone() else {
        return Err(Box::new(ArgError {
            option: "--nav",
            expected: "a RINEX navigation file (required with RINEX observation input)",
            found: String::new(),
        }));
    };
    let rover_ref = args
        .rover_ref
        .as_deref()
        .map(|s| triplet("--rover-ref", s))
        .transpose()?;
    let base_read = read_obs_with(&args.base, OnDamage::Skip)?;
    let rover_read = read_obs_with(&args.rover, OnDamage::Skip)?;
    let nav_read = read_nav_with(&nav_path, OnDamage::Skip)?;
    for s in base_read
        .skipped
        .iter()
        .chain(&rover_read.skipped)
        .chain(&nav_read.skipped)
    {
        eprintln!("rtk: warning: {s}");
    }
    let (base, rover, nav) = (base_read.value, rover_read.value, nav_read.value);
    let store = nav.store();
    if store.is_empty() {
        return Err(format!("{}: no GPS ephemerides", nav_path.display()).into());
    }
    let base_pos = match args.base_pos.as_deref() {
        Some(s) => triplet("--base-pos", s)?,
        None => match base.header.approx_position {
            Some(p) => {
                eprintln!(
                    "rtk: warning: no --base-pos: using {}'s APPROX POSITION XYZ (its error goes into the baseline)",
                    args.base.display()
                );
                p
            }
            None => {
                return Err(format!(
                    "{}: APPROX POSITION XYZ: expected a base position (or give --base-pos X,Y,Z)",
                    args.base.display()
                )
                .into())
            }
        },
    };
    let mode = match args.mode {
        ModeArg::Dgps => RtkMode::Dgps,
        ModeArg::Static => RtkMode::Static,
        ModeArg::Kinematic => RtkMode::Kinematic,
    };
    let mut config = RtkConfig {
        mode,
        elevation_mask_deg: args.mask,
        ..Default::default()
    };
    config.ar.ratio_threshold = args.ratio;
    let mut filter = RtkFilter::new(config, base_pos)?;
    let pairs = match_epochs(&base.epochs, &rover.epochs, EPOCH_MATCH_TOLERANCE_S);
    let filter_start = Instant::now();
    let mut sols: Vec<RtkSolution> = Vec::with_capacity(pairs.len());
    for p in &pairs {
        let power_failure = |f: &crate::io::rinex::obs::ObsFile, i: usize| {
            f.epoch_info.get(i).is_some_and(|e| e.flag == 1)
        };
        if power_failure(&base, p.base) || power_failure(&rover, p.rover) {
            filter.reset_ambiguities();
        }
        match filter.step(&base.epochs[p.base], &rover.epochs[p.rover], &store) {
            Ok(s) => sols.push(s),
            Err(e) => eprintln!(
                "rtk: epoch {}: no solution: {e}",
                rover.epochs[p.rover].t_rx
            ),
        }
    }
    let filter_s = filter_start.elapsed().as_secs_f64();
    std::fs::create_dir_all(&args.out).map_err(|e| format!("{}: {e}", args.out.display()))?;
    let inputs = [
        args.rover.display().to_string(),
        args.base.display().to_string(),
        nav_path.display().to_string(),
    ];
    let pos_path = args.out.join("rtk.pos");
    std::fs::write(&pos_path, format_pos(&sols, &base_pos, mode, &inputs))
        .map_err(|e| format!("{}: {e}", pos_path.display()))?;
    let enu = |v: nalgebra::Vector3<f64>| base_pos.to_enu(&crate::frames::Vector::from_vec(v)).xyz;
    let mut csv = String::from(
        "gps_week,tow_s,e_m,n_m,u_m,x_m,y_m,z_m,status,q,ratio,sats,fixed_ambiguities\n",
    );
    let leap = rover.header.leap_seconds.unwrap_or(DEFAULT_LEAP_SECONDS);
    let mut nmea_text = String::new();
    for s in &sols {
        let b = enu(s.baseline_ecef_m);
        let p = s.rover.to_array();
        let _ = writeln!(
            csv,
            "{},{:.3},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{},{},{:.2},{},{}",
            s.t.week(),
            s.t.tow_s(),
            b.x,
            b.y,
            b.z,
            p[0],
            p[1],
            p[2],
            match s.status {
                FixStatus::Fixed => "fixed",
                FixStatus::Float => "float",
                FixStatus::Dgps => "dgps",
            },
            s.status.rtklib_q(),
            s.ratio,
            s.sats,
            s.fixed_ambiguities
        );
        let _ = writeln!(nmea_text, "{}", gga(s, leap));
    }
    let csv_path = args.out.join("rtk.csv");
    std::fs::write(&csv_path, csv).map_err(|e| format!("{}: {e}", csv_path.display()))?;
    let nmea_path = args.out.join("rtk.nmea");
    std::fs::write(&nmea_path, nmea_text).map_err(|e| format!("{}: {e}", nmea_path.display()))?;
    // Statistics.
    let fixed: Vec<&RtkSolution> = sols
        .iter()
        .filter(|s| s.status == FixStatus::Fixed)
        .collect();
    let t0 = pairs.first().map(|p| rover.epochs[p.rover].t_rx);
    let first_fix_s = match (t0, fixed.first()) {
        (Some(t0), Some(f)) => Some(f.t.seconds_since(t0)),
        _ => None,
    };
    let err_of = |s: &RtkSolution| -> Option<[f64; 3]> {
        rover_ref.map(|r| {
            let e = enu(s.rover.xyz_m - r.xyz_m);
            [e.x, e.y, e.z]
        })
    };
    let fixed_errors: Vec<[f64; 3]> = fixed.iter().filter_map(|s| err_of(s)).collect();
    let all_errors: Vec<[f64; 3]> = sols.iter().filter_map(err_of).collect();
    let wrong = rover_ref.map(|_| {
        fixed_errors
            .iter()
            .filter(|e| (e[0] * e[0] + e[1] * e[1] + e[2] * e[2]).sqrt() > WRONG_FIX_THRESHOLD_M)
            .count()
    });
    let fixed_baselines: Vec<[f64; 3]> = fixed
        .iter()
        .map(|s| {
            let b = enu(s.baseline_ecef_m);
            [b.x, b.y, b.z]
        })
        .collect();
    let bl_mean = mean_rms(&fixed_baselines).map(|m| m.0);
    let count = |st: FixStatus| sols.iter().filter(|s| s.status == st).count();
    let summary = RtkSummary {
        command: "rtk",
        mode,
        base: args.base.display().to_string(),
        rover: args.rover.display().to_string(),
        base_position_ecef_m: base_pos.to_array(),
        rover_reference_ecef_m: rover_ref.map(|r| r.to_array()),
        epochs: pairs.len(),
        solutions: sols.len(),
        fixed: fixed.len(),
        float: count(FixStatus::Float),
        dgps: count(FixStatus::Dgps),
        fix_rate: if sols.is_empty() {
            0.0
        } else {
            fixed.len() as f64 / sols.len() as f64
        },
        first_fix_s,
        wrong_fixes: wrong,
        wrong_fix_threshold_m: WRONG_FIX_THRESHOLD_M,
        baseline_error_enu_mean_m: mean_rms(&fixed_errors).map(|m| m.0),
        baseline_error_rms_m: mean_rms(&fixed_errors).map(|m| m.1),
        all_error_enu_mean_m: mean_rms(&all_errors).map(|m| m.0),
        all_error_rms_m: mean_rms(&all_errors).map(|m| m.1),
        baseline_enu_mean_m: bl_mean,
        baseline_length_m: bl_mean.map(|b| (b[0] * b[0] + b[1] * b[1] + b[2] * b[2]).sqrt()),
        counters: filter.counters,
        elapsed_s: start.elapsed().as_secs_f64(),
        ms_per_epoch: if pairs.is_empty() {
            0.0
        } else {
            1e3 * filter_s / pairs.len() as f64
        },
    };
    let sum_path = args.out.join("summary.json");
    std::fs::write(&sum_path, serde_json::to_string_pretty(&summary)?)
        .map_err(|e| format!("{}: {e}", sum_path.display()))?;
    eprintln!(
        "rtk: {} epochs, {} fixed ({:.1} %), first fix {}, {} wrong fixes",
        summary.epochs,
        summary.fixed,
        100.0 * summary.fix_rate,
        summary
            .first_fix_s
            .map_or("none".to_string(), |s| format!("{s:.0} s")),
        summary
            .wrong_fixes
            .map_or("?".to_string(), |w| w.to_string())
    );
    if args.json {
        print_json(&summary)?;
    }
    Ok(if sols.is_empty() {
        Outcome::NoResult
    } else {
        Outcome::Done
    })
}
