//! The output-folder rule for `solve`: without `--out` it writes into `gnssrx_out/` under the
//! current folder, never into the current folder itself; `--help` states the rule.
//!
//! Inputs: the GSI RINEX 2.10 rover files of `../shared/testdata/rinex/gsi/`.
//! Outputs: assertions on the files a run leaves behind.

use gnssrx::testkit::shared_testdata;
use std::process::Command;

#[test]
fn solve_without_out_writes_into_gnssrx_out() {
    let (Some(obs), Some(nav)) = (
        shared_testdata("rinex/gsi/07590920.05o"),
        shared_testdata("rinex/gsi/07590920.05n"),
    ) else {
        return;
    };
    let cwd = std::env::temp_dir().join(format!("gnssrx_solve_cwd_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&cwd);
    std::fs::create_dir_all(&cwd).unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_gnssrx"))
        .current_dir(&cwd)
        .arg("solve")
        .arg(&obs)
        .arg(&nav)
        .output()
        .unwrap();
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let mut left: Vec<String> = std::fs::read_dir(&cwd)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
        .collect();
    left.sort();
    assert_eq!(left, ["gnssrx_out"]);
    for f in ["pvt.csv", "summary.json"] {
        assert!(cwd.join("gnssrx_out").join(f).is_file(), "{f}");
    }
    let _ = std::fs::remove_dir_all(&cwd);
    let help = Command::new(env!("CARGO_BIN_EXE_gnssrx"))
        .args(["solve", "--help"])
        .output()
        .unwrap();
    let help = String::from_utf8_lossy(&help.stdout);
    assert!(help.contains("[default: gnssrx_out]"), "{help}");
    assert!(help.contains("never into the current folder"), "{help}");
}
