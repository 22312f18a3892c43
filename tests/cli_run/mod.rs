//! Shared by the end-to-end tests that drive the `gnssrx` binary: run one subcommand with
//! `--json` among its arguments, require exit code 0 (stderr in the failure message) and
//! parse the one JSON document it writes to stdout.

use std::ffi::{OsStr, OsString};
use std::process::Command;

pub fn gnssrx_json<I, S>(args: I) -> serde_json::Value
where
    I: IntoIterator<Item = S>,
    S: AsRef<OsStr>,
{
    let args: Vec<OsString> = args.into_iter().map(|a| a.as_ref().to_owned()).collect();
    let o = Command::new(env!("CARGO_BIN_EXE_gnssrx"))
        .args(&args)
        .output()
        .expect("run gnssrx");
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(0), "gnssrx {args:?}: {stderr}");
    serde_json::from_slice(&o.stdout).expect("one JSON document on stdout")
}
