//! `gnssrx demo [--out DIR] [--json]`: simulate the built-in default scenario and process it
//! end to end, with no file from outside the project.
//!
//! Inputs: none (the scenario is [`Scenario::default_static`]: static receiver, 40 s, the
//! nominal 24-slot constellation, 45 dB-Hz, 4 MHz ci8, LNAV data, atmosphere on).
//! Outputs: `DIR/sim/` (IF file, SigMF metadata, truth CSVs, scenario copy) and `DIR/rx/`
//! (everything `process` writes, with plots); a short human summary on stderr; with `--json`
//! the `process` summary on stdout. Exit code 1 when the run made no fix.
//! Units: as `process`.
//! References: see [`crate::sim`] and [`crate::cli::process`].

use crate::cli::process::{print_human, process, ProcessArgs};
use crate::cli::solve::{OnOff, TropoArg};
use crate::cli::source_args::SourceArgs;
use crate::cli::{print_json, CliError, Outcome};
use crate::sim::run::simulate_to_dir;
use crate::sim::scenario::Scenario;
use clap::Args;
use std::path::PathBuf;
use std::time::Instant;

#[derive(Args, Debug, Clone)]
pub struct DemoArgs {
    /// Output directory (simulation in DIR/sim, receiver outputs in DIR/rx).
    #[arg(long, default_value = "gnssrx_demo")]
    pub out: PathBuf,
    /// Shorter run, s (default: the scenario's 40 s).
    #[arg(long = "duration-s", value_name = "S")]
    pub duration_s: Option<f64>,
    /// Write the process summary as one JSON document to stdout.
    #[arg(long)]
    pub json: bool,
}

/// Start of the demo, s of GPS week 2190: one second before a frame boundary (518 760 s,
/// whose frame carries subframe 4 page 18, the ionosphere and UTC page), so the receiver is
/// phase-locked when the first subframe 1 arrives and the first fix comes about 19 s in,
/// leaving over 20 s of fixes in the 40 s run.
pub const DEMO_START_TOW_S: f64 = 518_759.0;

pub fn run(args: DemoArgs) -> Result<Outcome, CliError> {
    let t0 = Instant::now();
    let mut scenario = Scenario::default_static();
    scenario.start.tow_s = Some(DEMO_START_TOW_S);
    if let Some(d) = args.duration_s {
        scenario.duration_s = d;
    }
    scenario.validate()?;
    let sim_dir = args.out.join("sim");
    eprintln!(
        "gnssrx demo: simulating the built-in scenario ({:.0} s, static, 45 dB-Hz, 4 MHz ci8) into {}",
        scenario.duration_s,
        sim_dir.display()
    );
    let sim = simulate_to_dir(&scenario, None, &sim_dir, &mut |_, _| {})?;
    eprintln!(
        "  simulated {} satellites in {:.2} s",
        sim.satellites.len(),
        t0.elapsed().as_secs_f64()
    );
    let ifile = sim_dir.join(format!("rx.{}", scenario.output.format.name()));
    let pargs = ProcessArgs {
        file: ifile,
        source: SourceArgs::default(),
        nav: None,
        mode: crate::cli::process::ModeArg::Scalar,
        dynamics: crate::cli::process::DynamicsArg::Vehicle,
        oscillator: crate::cli::process::OscillatorArg::Tcxo,
        tracking: Default::default(),
        imu: None,
        imu_lever_arm: None,
        imu_rotation: None,
        imu_grade: crate::cli::process::ImuGradeArg::Automotive,
        imu_heading_deg: None,
        nav_rate_hz: 100.0,
        prn: "1-32".into(),
        iono: OnOff::On,
        tropo: TropoArg::Saastamoinen,
        smoothing_s: 100.0,
        mask_deg: 10.0,
        alert_limit_m: crate::pvt::integrity::DEFAULT_ALERT_LIMIT_M,
        cn0_floor_dbhz: crate::pvt::integrity::DEFAULT_CN0_FLOOR_DBHZ,
        obs_interval_ms: 100,
        // No reference week: the week comes from the decoded subframe 1, as for any
        // recording (the system clock's week only resolves the 10-bit rollover).
        ref_week: None,
        max_channels: crate::receiver::DEFAULT_MAX_CHANNELS,
        weak: Default::default(),
        truth: Some(sim_dir.join("rx_truth.csv")),
        ref_pos: None,
        ref_lla: None,
        out: args.out.join("rx"),
        plot: true,
        json: false,
        quiet: true,
    };
    let (outcome, summary) = process(&pargs)?;
    print_human(&summary);
    eprintln!(
        "  simulation in {}, receiver outputs and plots in {}",
        sim_dir.display(),
        pargs.out.display()
    );
    if args.json {
        print_json(&summary)?;
    }
    Ok(outcome)
}
