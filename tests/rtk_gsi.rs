//! RTK on real data: `gnssrx rtk` on the GEONET pair of `../shared/testdata/rinex/gsi/`
//! (base 3040, rover 0759, 3.3 km, Trimble 5700, L1 only, 30 s, 2005-04-02 00:00-00:59:30,
//! the whole hour: 120 epochs), kinematic, 15 deg mask, ratio 3, against the rover's
//! reference position (static L1+L2 fixed, shared/testdata/README.md); RTKLIB's `rnx2rtkp`
//! (kinematic, L1, continuous AR, ratio 3) runs on the same files and both figures are
//! printed. Without `rnx2rtkp` the RTKLIB half skips with a message (fails under CI).

#[path = "rtklib/mod.rs"]
mod rtklib;

use gnssrx::testkit::shared_testdata;
use std::process::Command;

const BASE_ECEF_M: [f64; 3] = [-3978241.958, 3382840.234, 3649900.853];
const ROVER_REFERENCE_ECEF_M: [f64; 3] = [-3976219.1871, 3382371.6040, 3652511.1410];
/// Issue 16 budgets (RTKLIB 2.4.3 reaches 99.1 % and its first fix at 30 s on these files).
const MIN_FIX_RATE: f64 = 0.99;
const MAX_FIRST_FIX_S: f64 = 30.0;
const MAX_MEAN_FIXED_ERROR_M: f64 = 0.02;

fn triplet(v: [f64; 3]) -> String {
    format!("{},{},{}", v[0], v[1], v[2])
}

fn out_dir(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("gnssrx_rtk_gsi_{name}_{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn run_rtk(mode: &str, out: &std::path::Path) -> serde_json::Value {
    let base = shared_testdata("rinex/gsi/30400920.05o").unwrap();
    let rover = shared_testdata("rinex/gsi/07590920.05o").unwrap();
    let nav = shared_testdata("rinex/gsi/07590920.05n").unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_gnssrx"))
        .arg("rtk")
        .arg("--base")
        .arg(&base)
        .arg("--rover")
        .arg(&rover)
        .arg("--nav")
        .arg(&nav)
        .arg(format!("--base-pos={}", triplet(BASE_ECEF_M)))
        .arg(format!("--rover-ref={}", triplet(ROVER_REFERENCE_ECEF_M)))
        .args(["--mode", mode, "--json", "--out"])
        .arg(out)
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "gnssrx rtk failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    serde_json::from_slice(&o.stdout).unwrap_or_else(|e| {
        panic!(
            "stdout is not one JSON document ({e}); stderr: {}",
            String::from_utf8_lossy(&o.stderr)
        )
    })
}

fn f(doc: &serde_json::Value, key: &str) -> f64 {
    doc[key]
        .as_f64()
        .unwrap_or_else(|| panic!("summary.json: {key}: expected a number, found {}", doc[key]))
}

fn enu(doc: &serde_json::Value, key: &str) -> [f64; 3] {
    let v: Vec<f64> = doc[key]
        .as_array()
        .unwrap_or_else(|| {
            panic!(
                "summary.json: {key}: expected [e, n, u], found {}",
                doc[key]
            )
        })
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    [v[0], v[1], v[2]]
}

/// rnx2rtkp kinematic L1 with continuous AR: (fixed, solutions, first fix s, mean fixed error
/// E/N/U m against the reference).
fn rtklib_kinematic(exe: &std::path::Path, dir: &std::path::Path) -> (usize, usize, f64, [f64; 3]) {
    let base = shared_testdata("rinex/gsi/30400920.05o").unwrap();
    let rover = shared_testdata("rinex/gsi/07590920.05o").unwrap();
    let nav = shared_testdata("rinex/gsi/07590920.05n").unwrap();
    let conf = dir.join("kin.conf");
    let b = BASE_ECEF_M;
    std::fs::write(
        &conf,
        format!(
            "pos1-posmode=kinematic\npos1-frequency=l1\npos1-elmask=15\npos1-navsys=1\n\
             pos2-armode=continuous\npos2-arthres=3\nant2-postype=xyz\nant2-pos1={}\n\
             ant2-pos2={}\nant2-pos3={}\nout-solformat=xyz\nout-timeform=tow\n",
            b[0], b[1], b[2]
        ),
    )
    .unwrap();
    let out = dir.join("rtklib_kin.pos");
    let o = Command::new(exe)
        .arg("-k")
        .arg(&conf)
        .arg(&rover)
        .arg(&base)
        .arg(&nav)
        .arg("-o")
        .arg(&out)
        .output()
        .expect("run rnx2rtkp");
    assert!(
        o.status.success(),
        "rnx2rtkp failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let text = std::fs::read_to_string(&out).unwrap();
    let rows: Vec<(f64, [f64; 3], u8)> = text
        .lines()
        .filter(|l| !l.starts_with('%') && !l.trim().is_empty())
        .map(|l| {
            let f: Vec<&str> = l.split_whitespace().collect();
            (
                f[1].parse().unwrap(),
                [
                    f[2].parse().unwrap(),
                    f[3].parse().unwrap(),
                    f[4].parse().unwrap(),
                ],
                f[5].parse().unwrap(),
            )
        })
        .collect();
    let t0 = rows.first().map_or(0.0, |r| r.0);
    let fixed: Vec<&(f64, [f64; 3], u8)> = rows.iter().filter(|r| r.2 == 1).collect();
    let first_fix = fixed.first().map_or(f64::NAN, |r| r.0 - t0);
    let refp = gnssrx::frames::Position::<gnssrx::frames::Ecef>::new(
        ROVER_REFERENCE_ECEF_M[0],
        ROVER_REFERENCE_ECEF_M[1],
        ROVER_REFERENCE_ECEF_M[2],
    );
    let mut mean = [0.0; 3];
    for r in &fixed {
        let d = gnssrx::frames::Vector::<gnssrx::frames::Ecef>::new(
            r.1[0] - ROVER_REFERENCE_ECEF_M[0],
            r.1[1] - ROVER_REFERENCE_ECEF_M[1],
            r.1[2] - ROVER_REFERENCE_ECEF_M[2],
        );
        let e = refp.to_enu(&d).xyz;
        for k in 0..3 {
            mean[k] += e[k] / fixed.len() as f64;
        }
    }
    (fixed.len(), rows.len(), first_fix, mean)
}

#[test]
fn gsi_kinematic_l1_fixes_like_rtklib() {
    if shared_testdata("rinex/gsi/07590920.05o").is_none() {
        return;
    }
    let dir = out_dir("kinematic");
    let doc = run_rtk("kinematic", &dir);
    let fix_rate = f(&doc, "fix_rate");
    let first_fix = f(&doc, "first_fix_s");
    let wrong = f(&doc, "wrong_fixes");
    let mean = enu(&doc, "baseline_error_enu_mean_m");
    let rms = enu(&doc, "baseline_error_rms_m");
    eprintln!(
        "gnssrx rtk kinematic L1: {} epochs, {} solutions, fix rate {:.1} %, first fix {first_fix} s, \
         wrong fixes {wrong}, fixed error mean E/N/U {:.4}/{:.4}/{:.4} m, RMS {:.4}/{:.4}/{:.4} m, \
         {:.3} ms/epoch",
        doc["epochs"],
        doc["solutions"],
        100.0 * fix_rate,
        mean[0],
        mean[1],
        mean[2],
        rms[0],
        rms[1],
        rms[2],
        f(&doc, "ms_per_epoch")
    );
    if let Some(exe) = rtklib::tool("rnx2rtkp") {
        let (fixed, sols, ff, m) = rtklib_kinematic(&exe, &dir);
        eprintln!(
            "RTKLIB rnx2rtkp kinematic L1: {fixed}/{sols} fixed ({:.1} %), first fix {ff} s, \
             fixed error mean E/N/U {:.4}/{:.4}/{:.4} m",
            100.0 * fixed as f64 / sols.max(1) as f64,
            m[0],
            m[1],
            m[2]
        );
    }
    assert!(
        fix_rate >= MIN_FIX_RATE,
        "fix rate {fix_rate} < {MIN_FIX_RATE}"
    );
    assert!(
        first_fix <= MAX_FIRST_FIX_S,
        "first fix at {first_fix} s > {MAX_FIRST_FIX_S} s"
    );
    assert_eq!(wrong, 0.0, "wrong fixes");
    let mean_norm = (mean[0] * mean[0] + mean[1] * mean[1] + mean[2] * mean[2]).sqrt();
    assert!(
        mean_norm <= MAX_MEAN_FIXED_ERROR_M,
        "mean fixed baseline {mean_norm} m from the reference (> {MAX_MEAN_FIXED_ERROR_M} m)"
    );
    // The outputs exist and agree with the summary.
    let pos = std::fs::read_to_string(dir.join("rtk.pos")).unwrap();
    let q1 = pos
        .lines()
        .filter(|l| !l.starts_with('%'))
        .filter(|l| l.split_whitespace().nth(5) == Some("1"))
        .count();
    assert_eq!(
        q1 as f64,
        f(&doc, "fixed"),
        "rtk.pos Q=1 rows vs summary fixed"
    );
    let nmea = std::fs::read_to_string(dir.join("rtk.nmea")).unwrap();
    assert!(
        nmea.lines().any(|l| l.split(',').nth(6) == Some("4")),
        "GGA quality 4 present"
    );
}

#[test]
fn gsi_dgps_is_metre_level_and_never_fixed() {
    if shared_testdata("rinex/gsi/07590920.05o").is_none() {
        return;
    }
    let dir = out_dir("dgps");
    let doc = run_rtk("dgps", &dir);
    assert_eq!(f(&doc, "fixed"), 0.0);
    let rms = enu(&doc, "all_error_rms_m");
    eprintln!(
        "gnssrx rtk dgps: error RMS E/N/U {:.3}/{:.3}/{:.3} m",
        rms[0], rms[1], rms[2]
    );
    let h = (rms[0] * rms[0] + rms[1] * rms[1]).sqrt();
    // RTKLIB's SPP of this rover reaches 1.24 m horizontal RMS; code differences over 3 km
    // remove the ionosphere and orbit errors.
    assert!(h < 1.0, "DGPS horizontal RMS {h} m");
}

/// A 5-cycle slip (0.95 m, below the code-minus-carrier threshold, no LLI) put into one
/// rover satellite's phase half-way through: the post-fit gate must catch it, and no fixed
/// epoch may move more than the wrong-fix threshold (10 cm) from the reference.
#[test]
fn gsi_unflagged_slip_is_caught_without_a_wrong_fix() {
    use gnssrx::frames::{Ecef, Position};
    use gnssrx::io::rinex::nav::read_nav;
    use gnssrx::io::rinex::obs::read_obs;
    use gnssrx::rtk::dd::match_epochs;
    use gnssrx::rtk::filter::{FixStatus, RtkConfig, RtkFilter};
    let (Some(b), Some(r), Some(n)) = (
        shared_testdata("rinex/gsi/30400920.05o"),
        shared_testdata("rinex/gsi/07590920.05o"),
        shared_testdata("rinex/gsi/07590920.05n"),
    ) else {
        return;
    };
    let base = read_obs(&b).unwrap();
    let mut rover = read_obs(&r).unwrap();
    let store = read_nav(&n).unwrap().store();
    let slipped = rover.epochs[60].sats[1].prn;
    for e in &mut rover.epochs[60..] {
        for s in &mut e.sats {
            if s.prn == slipped {
                s.carrier_phase_cycles = s.carrier_phase_cycles.map(|p| p + 5.0);
            }
        }
    }
    let rb = BASE_ECEF_M;
    let mut filter =
        RtkFilter::new(RtkConfig::default(), Position::new(rb[0], rb[1], rb[2])).unwrap();
    let refp = Position::<Ecef>::new(
        ROVER_REFERENCE_ECEF_M[0],
        ROVER_REFERENCE_ECEF_M[1],
        ROVER_REFERENCE_ECEF_M[2],
    );
    let (mut fixed, mut wrong) = (0, 0);
    for p in match_epochs(&base.epochs, &rover.epochs, 0.025) {
        if let Ok(s) = filter.step(&base.epochs[p.base], &rover.epochs[p.rover], &store) {
            if s.status == FixStatus::Fixed {
                fixed += 1;
                if s.rover.distance_m(&refp) > 0.10 {
                    wrong += 1;
                }
            }
        }
    }
    let c = filter.counters;
    eprintln!("slip on {slipped:?} at epoch 60: {fixed} fixed, {wrong} wrong, counters {c:?}");
    assert!(c.slips_residual >= 1, "the slip was not detected: {c:?}");
    assert_eq!(wrong, 0, "wrong fixes after an unflagged slip");
    assert!(fixed >= 100, "only {fixed} fixed epochs");
}
