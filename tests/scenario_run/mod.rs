//! Shared by the end-to-end tests that simulate a scenario from `testdata/scenarios` into a
//! fresh folder under the test target's temporary directory.

use gnssrx::sim::run::simulate_to_dir;
use gnssrx::sim::scenario::Scenario;
use std::path::{Path, PathBuf};

/// `testdata/scenarios/NAME`.
pub fn scenario_file(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("testdata/scenarios")
        .join(name)
}

/// An empty folder `NAME` under the test target's temporary directory.
pub fn tmp(name: &str) -> PathBuf {
    let d = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// Validate `sc` and simulate it into `dir`.
pub fn simulate(sc: &Scenario, dir: &Path) {
    sc.validate().unwrap();
    simulate_to_dir(sc, None, dir, &mut |_, _| {}).unwrap();
}
