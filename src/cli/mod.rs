//! Command-line interface (clap derive): one file per subcommand.
//!
//! Every subcommand that reports results takes `--json` and then writes exactly one JSON
//! document to stdout; human text goes to stderr. Exit codes: 0 ok, 1 ran but produced no
//! result (e.g. no fix, no satellite found), 2 bad input or usage. This module is the only place
//! that prints errors.
//!
//! Output files: see [`OUTPUT_RULE`]. No command writes into the current folder unless that
//! folder is named on the command line.

pub mod acquire;
pub mod allan;
pub mod demo;
pub mod info;
pub mod process;
pub mod rtk;
pub mod simulate;
pub mod solve;
pub mod source_args;
pub mod track;
pub mod tracking_args;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

/// Folder for the files of `process` and `solve` when `--out` is not given.
pub const DEFAULT_OUT_DIR: &str = "gnssrx_out";

/// The one rule for where commands write files, shown in `gnssrx --help`.
pub const OUTPUT_RULE: &str = "Output files: a command that writes files writes them only into \
the folder given with --out DIR (created if missing), never into the current folder unless it is \
named. Without --out, process and solve write into gnssrx_out/ and demo into gnssrx_demo/; \
simulate and track require --out. Plots of acquire (--plot DIR) and info (--plot FILE.png) go \
where the flag says.";

/// What a subcommand achieved, when it did not fail.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    /// It ran and produced its result.
    Done,
    /// It ran but produced no result (exit code 1).
    NoResult,
}

/// Any failure of a subcommand; printed once, as one line, with exit code 2.
pub type CliError = Box<dyn std::error::Error + Send + Sync>;

#[derive(Parser, Debug)]
#[command(
    name = "gnssrx",
    version,
    about = "GNSS L1 C/A software receiver and simulator",
    after_help = OUTPUT_RULE
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands (parsed once; the size of the largest, `process`, does not matter).
#[allow(clippy::large_enum_variant)]
#[derive(Subcommand, Debug)]
pub enum Command {
    #[command(about = "Find GPS L1 C/A satellites in a sample file (FFT code-phase search)", after_help = OUTPUT_RULE)]
    Acquire(acquire::AcquireArgs),
    #[command(about = "Allan deviation and noise-term fit (N, B, K) of IMU rate columns of a CSV file", after_help = OUTPUT_RULE)]
    Allan(allan::AllanArgs),
    #[command(about = "Describe a sample file: format, rate, length, statistics, spectrum", after_help = OUTPUT_RULE)]
    Info(info::InfoArgs),
    #[command(about = "Simulate the built-in scenario and process it end to end", after_help = OUTPUT_RULE)]
    Demo(demo::DemoArgs),
    #[command(
        about = "Process a sample file end to end: acquisition, tracking, navigation data, PVT, outputs", after_help = OUTPUT_RULE
    )]
    Process(process::ProcessArgs),
    #[command(about = "RTK: relative positioning of a rover against a base (double differences, float filter, LAMBDA)", after_help = OUTPUT_RULE)]
    Rtk(rtk::RtkArgs),
    #[command(about = "Single-point positioning from RINEX observation and navigation files", after_help = OUTPUT_RULE)]
    Solve(solve::SolveArgs),
    #[command(about = "Simulate a scenario: IF samples, truth CSV and SigMF metadata", after_help = OUTPUT_RULE)]
    Simulate(simulate::SimulateArgs),
    #[command(about = "Acquire and track satellites in a sample file; per-channel CSV, LNAV", after_help = OUTPUT_RULE)]
    Track(track::TrackArgs),
}

/// Parse the command line, run the subcommand, print any error, and return the exit code.
pub fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            let code = if e.use_stderr() { 2 } else { 0 };
            let _ = e.print();
            return ExitCode::from(code);
        }
    };
    match run(cli.command) {
        Ok(Outcome::Done) => ExitCode::SUCCESS,
        Ok(Outcome::NoResult) => ExitCode::from(1),
        Err(e) => {
            eprintln!("gnssrx: error: {e}");
            ExitCode::from(2)
        }
    }
}

fn run(command: Command) -> Result<Outcome, CliError> {
    match command {
        Command::Acquire(args) => acquire::run(args),
        Command::Allan(args) => allan::run(args),
        Command::Info(args) => info::run(args),
        Command::Demo(args) => demo::run(args),
        Command::Process(args) => process::run(args),
        Command::Rtk(args) => rtk::run(args),
        Command::Solve(args) => solve::run(args),
        Command::Simulate(args) => simulate::run(args),
        Command::Track(args) => track::run(args),
    }
}

/// Write `value` as the one JSON document of this run to stdout.
pub fn print_json<T: serde::Serialize>(value: &T) -> Result<(), CliError> {
    let s = serde_json::to_string_pretty(value)?;
    println!("{s}");
    Ok(())
}
