//! RTKLIB command-line tools (Debian package `rtklib`) as an independent RINEX reader for the
//! integration tests. `.ci/run` installs the package; under CI (`CI` set) a missing tool fails
//! the test, elsewhere the test prints why it skips.
#![allow(dead_code)] // each test crate that includes this module uses a part of it

use std::path::{Path, PathBuf};
use std::process::Command;

/// The path of RTKLIB tool `name` (`rnx2rtkp`, `convbin`) on PATH. None (with a message) when
/// it is missing locally; a panic when it is missing under CI, so CI never passes silently.
pub fn tool(name: &str) -> Option<PathBuf> {
    let found = std::env::var_os("PATH").and_then(|paths| {
        std::env::split_paths(&paths)
            .map(|d| d.join(name))
            .find(|p| p.is_file())
    });
    match found {
        Some(p) => Some(p),
        None if std::env::var_os("CI").is_some() => panic!(
            "CI is set but RTKLIB's {name} is not on PATH: .ci/run installs it (apt-get install rtklib)"
        ),
        None => {
            eprintln!("skipping: RTKLIB's {name} is not on PATH (apt-get install rtklib)");
            None
        }
    }
}

/// One epoch of an `rnx2rtkp` solution file written with `out-solformat=xyz` and
/// `out-timeform=tow`.
#[derive(Debug, Clone, Copy)]
pub struct SolutionRow {
    pub week: i32,
    pub tow_s: f64,
    pub ecef_m: [f64; 3],
    /// RTKLIB solution quality (5: single point).
    pub quality: u8,
    /// Satellites used.
    pub satellites: usize,
}

/// Single-point solution of `obs` with `nav` by `rnx2rtkp`: broadcast ionosphere,
/// Saastamoinen troposphere, GPS only, elevation mask `mask_deg`.
pub fn rnx2rtkp_spp(
    exe: &Path,
    obs: &Path,
    nav: &Path,
    mask_deg: f64,
    dir: &Path,
) -> Vec<SolutionRow> {
    std::fs::create_dir_all(dir).unwrap();
    let conf = dir.join("spp.conf");
    std::fs::write(
        &conf,
        format!(
            "pos1-posmode=single\npos1-elmask={mask_deg}\npos1-ionoopt=brdc\npos1-tropopt=saas\n\
             pos1-navsys=1\nout-solformat=xyz\nout-timeform=tow\n"
        ),
    )
    .unwrap();
    let out = dir.join(format!(
        "{}.pos",
        obs.file_stem().unwrap().to_string_lossy()
    ));
    let o = Command::new(exe)
        .arg("-k")
        .arg(&conf)
        .arg(obs)
        .arg(nav)
        .arg("-o")
        .arg(&out)
        .output()
        .expect("run rnx2rtkp");
    assert!(
        o.status.success(),
        "rnx2rtkp failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    std::fs::read_to_string(&out)
        .unwrap()
        .lines()
        .filter(|l| !l.starts_with('%') && !l.trim().is_empty())
        .map(|l| {
            let f: Vec<&str> = l.split_whitespace().collect();
            SolutionRow {
                week: f[0].parse().unwrap(),
                tow_s: f[1].parse().unwrap(),
                ecef_m: [
                    f[2].parse().unwrap(),
                    f[3].parse().unwrap(),
                    f[4].parse().unwrap(),
                ],
                quality: f[5].parse().unwrap(),
                satellites: f[6].parse().unwrap(),
            }
        })
        .collect()
}

/// `convbin -r rinex` rewrites `input` (observation or navigation RINEX) as RINEX 3.04 into
/// `dir`, observations with Doppler and signal strength (`-od -os`); returns the written file.
pub fn convbin_rewrite(exe: &Path, input: &Path, nav: bool, dir: &Path) -> PathBuf {
    std::fs::create_dir_all(dir).unwrap();
    let stem = input.file_stem().unwrap().to_string_lossy().to_string();
    let out = dir.join(format!("{stem}.rtklib.{}", if nav { "nav" } else { "obs" }));
    let o = Command::new(exe)
        .args(["-r", "rinex", "-v", "3.04", "-od", "-os", "-d"])
        .arg(dir)
        .arg(if nav { "-n" } else { "-o" })
        .arg(&out)
        .arg(input)
        .output()
        .expect("run convbin");
    assert!(
        o.status.success() && out.exists(),
        "convbin failed on {}: {}",
        input.display(),
        String::from_utf8_lossy(&o.stderr)
    );
    out
}
