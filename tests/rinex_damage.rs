//! Damaged RINEX files: seeded random byte corruptions of the shared RINEX files and cuts at
//! chosen places.
//!
//! Inputs: `../shared/testdata/rinex/` (GSI RINEX 2.10 observation and navigation files,
//! receiver RINEX 3.04 files, `brdc0010.22n`); RTKLIB's `rnx2rtkp` as the reference reader
//! for the solve ratio (a skip with a message when missing, a failure under CI).
//! Outputs: assertions only; the `#[ignore]`d `solve_ratio_vs_rtklib_60_files` prints the
//! measurement for the closing note (`cargo test --release --test rinex_damage -- --ignored
//! --nocapture`).
//! Units: epochs counted by GPS time of week (s, rounded).

mod rtklib;

use gnssrx::io::rinex::nav::parse_nav_with;
use gnssrx::io::rinex::obs::{parse_obs, parse_obs_with, ObsFile};
use gnssrx::io::rinex::{text_of_bytes, Dropped, OnDamage};
use gnssrx::testkit::shared_testdata;
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::process::Command;

const OBS_FILES: [&str; 5] = [
    "rinex/gsi/07590920.05o",
    "rinex/gsi/30400920.05o",
    "rinex/rcv/javad_20110115.obs",
    "rinex/rcv/oemv_200911218.obs",
    "rinex/rcv/ubx_20080526.obs",
];
const NAV_FILES: [&str; 6] = [
    "rinex/gsi/07590920.05n",
    "rinex/gsi/30400920.05n",
    "rinex/rcv/javad_20110115.nav",
    "rinex/rcv/oemv_200911218.nav",
    "rinex/rcv/ubx_20080526.nav",
    "rinex/brdc0010.22n",
];

/// SplitMix64: a small seeded generator, so every corrupted copy can be rebuilt from its seed.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
}

/// `bytes` with 1-20 bytes (seeded) at or after offset `from` replaced by a different byte
/// drawn from `alphabet` (all 256 values when empty). Returns the copy and the corrupted
/// offsets.
fn corrupt_from(bytes: &[u8], from: usize, seed: u64, alphabet: &[u8]) -> (Vec<u8>, Vec<usize>) {
    let mut rng = Rng(seed);
    let mut out = bytes.to_vec();
    let n = 1 + rng.below(20);
    let mut at = Vec::with_capacity(n);
    for _ in 0..n {
        let i = from + rng.below(out.len() - from);
        let b = loop {
            let b = if alphabet.is_empty() {
                rng.below(256) as u8
            } else {
                alphabet[rng.below(alphabet.len())]
            };
            if b != out[i] {
                break b;
            }
        };
        out[i] = b;
        at.push(i);
    }
    (out, at)
}

/// [`corrupt_from`] anywhere in the file.
fn corrupt(bytes: &[u8], seed: u64, alphabet: &[u8]) -> (Vec<u8>, Vec<usize>) {
    corrupt_from(bytes, 0, seed, alphabet)
}

/// Bytes that can never be part of a RINEX number, blank or flag: a corruption into one of
/// them is always detectable.
const NEVER_VALID: &[u8] = b"x#?*Z!\x00\x7f\xff\xc3";

fn read(rel: &str) -> Option<(PathBuf, Vec<u8>)> {
    let p = shared_testdata(rel)?;
    let b = std::fs::read(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    Some((p, b))
}

/// Byte offset of the first line after `END OF HEADER`.
fn header_len(bytes: &[u8]) -> usize {
    let text = text_of_bytes(bytes);
    let at = text.find("END OF HEADER").expect("a header end");
    at + text[at..].find('\n').unwrap() + 1
}

/// Epoch time (rounded to 1 ms) -> observations by PRN.
type EpochMap = BTreeMap<i64, BTreeMap<u8, (f64, Option<f64>, Option<f64>, Option<f64>, u8)>>;

fn epoch_map(f: &ObsFile) -> EpochMap {
    f.epochs
        .iter()
        .map(|e| {
            let k = ((e.t_rx.week() as f64 * 604_800.0 + e.t_rx.tow_s()) * 1000.0).round() as i64;
            let sats = e
                .sats
                .iter()
                .map(|s| {
                    (
                        s.prn.0,
                        (
                            s.pseudorange_m,
                            s.carrier_phase_cycles,
                            s.doppler_hz,
                            s.cn0_dbhz,
                            s.lli,
                        ),
                    )
                })
                .collect();
            (k, sats)
        })
        .collect()
}

/// Byte offset of the start of every line of `text`.
fn line_starts(text: &str) -> Vec<usize> {
    std::iter::once(0)
        .chain(text.match_indices('\n').map(|(i, _)| i + 1))
        .collect()
}

/// Random bytes anywhere (including newlines and digits) never panic either reader, in
/// either mode; damage in the data section never makes the skipping reader fail.
#[test]
fn random_corruptions_never_panic() {
    for (k, rel) in OBS_FILES.iter().enumerate() {
        let Some((path, clean)) = read(rel) else {
            return;
        };
        let body = header_len(&clean);
        for s in 0..4u64 {
            let (bad, at) = corrupt(&clean, 1000 * k as u64 + s, &[]);
            let text = text_of_bytes(&bad);
            let _ = parse_obs(&text, &path);
            let r = parse_obs_with(&text, &path, OnDamage::Skip);
            if at.iter().all(|&i| i >= body) {
                let r = r.unwrap_or_else(|e| panic!("{rel} seed {s}: {e}"));
                assert!(!r.value.epochs.is_empty(), "{rel} seed {s}");
            }
        }
    }
    for (k, rel) in NAV_FILES.iter().enumerate() {
        let Some((_, clean)) = read(rel) else {
            return;
        };
        let body = header_len(&clean);
        for s in 0..4u64 {
            let (bad, at) = corrupt(&clean, 5000 + 1000 * k as u64 + s, &[]);
            let _ = parse_nav_with(&bad, rel, OnDamage::Fail);
            let r = parse_nav_with(&bad, rel, OnDamage::Skip);
            if at.iter().all(|&i| i >= body) {
                let r = r.unwrap_or_else(|e| panic!("{rel} seed {s}: {e}"));
                assert!(!r.value.ephemerides.is_empty(), "{rel} seed {s}");
            }
        }
    }
}

/// Corruptions into bytes that no field may hold are always detected: every epoch and every
/// satellite observation that the skipping reader returns equals the clean file's exactly,
/// each damage is listed with its line, and the strict reader fails at the first of them.
#[test]
fn detectable_damage_never_gives_a_wrong_value() {
    for (k, rel) in OBS_FILES.iter().enumerate() {
        let Some((path, clean)) = read(rel) else {
            return;
        };
        let reference = epoch_map(&parse_obs(&text_of_bytes(&clean), &path).unwrap());
        let body = header_len(&clean);
        let mut checked = 0;
        for s in 0..40u64 {
            let (bad, at) = corrupt(&clean, 77 + 100 * k as u64 + s, NEVER_VALID);
            if at.iter().any(|&i| i < body) {
                continue;
            }
            checked += 1;
            let text = text_of_bytes(&bad);
            let r = parse_obs_with(&text, &path, OnDamage::Skip).unwrap();
            let got = epoch_map(&r.value);
            for (t, sats) in &got {
                let clean_sats = reference
                    .get(t)
                    .unwrap_or_else(|| panic!("{rel} seed {s}: epoch {t} ms not in the file"));
                for (prn, v) in sats {
                    assert_eq!(
                        Some(v),
                        clean_sats.get(prn),
                        "{rel} seed {s}: epoch {t} ms PRN {prn}"
                    );
                }
            }
            assert!(
                !r.skipped.is_empty(),
                "{rel} seed {s}: damage at {at:?} not seen"
            );
            assert!(r
                .skipped
                .iter()
                .all(|d| d.line > 0 && d.error.contains(":")));
            let strict = parse_obs(&text, &path).unwrap_err().to_string();
            assert_eq!(strict, r.skipped[0].error, "{rel} seed {s}");
        }
        assert!(checked >= 20, "{rel}: only {checked} copies checked");
    }
    for (k, rel) in NAV_FILES.iter().enumerate() {
        let Some((_, clean)) = read(rel) else {
            return;
        };
        let reference = parse_nav_with(&clean, rel, OnDamage::Fail).unwrap().value;
        let body = header_len(&clean);
        for s in 0..20u64 {
            let (bad, at) = corrupt(&clean, 9000 + 100 * k as u64 + s, NEVER_VALID);
            if at.iter().any(|&i| i < body) {
                continue;
            }
            let r = parse_nav_with(&bad, rel, OnDamage::Skip).unwrap();
            for e in &r.value.ephemerides {
                assert!(
                    reference.ephemerides.contains(e),
                    "{rel} seed {s}: ephemeris of PRN {} not in the clean file",
                    e.prn.0
                );
            }
            assert!(
                r.value.ephemerides.len() < reference.ephemerides.len() || r.skipped.is_empty()
            );
        }
    }
}

/// The GSI rover file cut inside an epoch line, inside an observation record and inside the
/// header: the first two lose only the cut epoch (the skipping reader keeps every epoch
/// before it and warns with the cut's line); the strict reader and a header cut fail.
#[test]
fn cuts_inside_epoch_line_record_and_header() {
    let Some((path, clean)) = read("rinex/gsi/07590920.05o") else {
        return;
    };
    let text = text_of_bytes(&clean).into_owned();
    let full = parse_obs(&text, &path).unwrap();
    let starts = line_starts(&text);
    // The line index of the 50th epoch line (the GSI file lists fewer than 13 satellites an
    // epoch, so an epoch is its line and one line per satellite).
    let epoch_lines: Vec<usize> = (0..starts.len())
        .filter(|&i| text[starts[i]..].starts_with(" 05  4  2"))
        .collect();
    let e50 = epoch_lines[49];
    for (what, cut_line) in [("epoch line", e50), ("observation record", e50 + 3)] {
        let cut = starts[cut_line] + 30;
        let cut_line = cut_line + 1;
        let t = &text[..cut];
        let r = parse_obs_with(t, &path, OnDamage::Skip).unwrap();
        assert_eq!(r.value.epochs.len(), 49, "{what}");
        assert_eq!(r.value.epochs[..], full.epochs[..49], "{what}");
        assert_eq!(r.skipped.len(), 1, "{what}: {:?}", r.skipped);
        assert_eq!(r.skipped[0].dropped, Dropped::Epoch, "{what}");
        let e = &r.skipped[0].error;
        assert!(e.starts_with(&path.display().to_string()), "{what}: {e}");
        assert_eq!(
            r.skipped[0].line, cut_line,
            "{what}: warned at line {} for a cut on line {cut_line}: {e}",
            r.skipped[0].line
        );
        let strict = parse_obs(t, &path).unwrap_err().to_string();
        assert_eq!(&strict, e, "{what}");
    }
    let t = &text[..header_len(&clean) - 200];
    for mode in [OnDamage::Skip, OnDamage::Fail] {
        let e = parse_obs_with(t, &path, mode).unwrap_err().to_string();
        assert!(e.contains("END OF HEADER"), "{e}");
    }
}

/// GPS times of week (rounded s) of the epochs that `gnssrx solve` fixes, from its `pvt.csv`;
/// the error line when it exits with an error.
fn gnssrx_solved(
    obs: &Path,
    nav: &Path,
    dir: &Path,
    strict: bool,
) -> Result<BTreeSet<i64>, String> {
    let mut c = Command::new(env!("CARGO_BIN_EXE_gnssrx"));
    c.arg("solve").arg(obs).arg(nav);
    c.args(["--mask", "15", "--tropo-mapping", "cosecant", "--out"]);
    c.arg(dir);
    if strict {
        c.arg("--strict");
    }
    let o = c.output().expect("run gnssrx");
    if o.status.code() == Some(2) {
        return Err(String::from_utf8_lossy(&o.stderr).trim().to_string());
    }
    let csv = std::fs::read_to_string(dir.join("pvt.csv")).unwrap();
    Ok(csv
        .lines()
        .skip(1)
        .filter_map(|l| l.split(',').nth(1)?.parse::<f64>().ok())
        .map(|t| t.round() as i64)
        .collect())
}

/// Epochs (rounded time of week, s) that `rnx2rtkp` solves; empty when it fails.
fn rtklib_solved(exe: &Path, obs: &Path, nav: &Path, dir: &Path) -> BTreeSet<i64> {
    std::fs::create_dir_all(dir).unwrap();
    let conf = dir.join("spp.conf");
    std::fs::write(
        &conf,
        "pos1-posmode=single\npos1-elmask=15\npos1-ionoopt=brdc\npos1-tropopt=saas\n\
         pos1-navsys=1\nout-solformat=xyz\nout-timeform=tow\n",
    )
    .unwrap();
    let out = dir.join("rtklib.pos");
    let _ = std::fs::remove_file(&out);
    let _ = Command::new(exe)
        .arg("-k")
        .arg(&conf)
        .arg(obs)
        .arg(nav)
        .arg("-o")
        .arg(&out)
        .output();
    std::fs::read_to_string(&out)
        .unwrap_or_default()
        .lines()
        .filter(|l| !l.starts_with('%'))
        .filter_map(|l| l.split_whitespace().nth(1)?.parse::<f64>().ok())
        .map(|t| t.round() as i64)
        .collect()
}

/// Per corrupted copy: epochs RTKLIB solved, how many of those gnssrx solved, and whether
/// gnssrx stopped with an error.
struct Tally {
    rtklib: usize,
    both: usize,
    ours_total: usize,
    /// The error of `gnssrx solve`, when it stopped with one.
    error: Option<String>,
}

/// Corrupted copies of the GSI rover file (the navigation file as well with `corrupt_nav`),
/// anywhere or (`data_only`) in the data section only.
fn solve_ratio(
    seeds: std::ops::Range<u64>,
    corrupt_nav: bool,
    data_only: bool,
) -> Option<Vec<Tally>> {
    let exe = rtklib::tool("rnx2rtkp")?;
    let (obs_path, obs) = read("rinex/gsi/07590920.05o")?;
    let (nav_path, nav) = read("rinex/gsi/07590920.05n")?;
    let dir = std::env::temp_dir().join(format!("gnssrx_rinex_damage_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut out = Vec::new();
    for seed in seeds {
        let from = if data_only { header_len(&obs) } else { 0 };
        let (bad, _) = corrupt_from(&obs, from, seed, &[]);
        let o = dir.join(obs_path.file_name().unwrap());
        std::fs::write(&o, bad).unwrap();
        let n = if corrupt_nav {
            let (bad, _) = corrupt(&nav, seed ^ 0x5eed, &[]);
            let n = dir.join(nav_path.file_name().unwrap());
            std::fs::write(&n, bad).unwrap();
            n
        } else {
            nav_path.clone()
        };
        let theirs = rtklib_solved(&exe, &o, &n, &dir.join("rtklib"));
        let ours = gnssrx_solved(&o, &n, &dir.join("gnssrx"), false);
        out.push(Tally {
            rtklib: theirs.len(),
            both: ours.as_ref().map_or(0, |s| s.intersection(&theirs).count()),
            ours_total: ours.as_ref().map_or(0, |s| s.len()),
            error: ours.err(),
        });
    }
    let _ = std::fs::remove_dir_all(&dir);
    Some(out)
}

/// Six copies of the GSI rover file with 1-20 random bytes each in the data section (damage
/// in the header is an error by design, see `cuts_inside_epoch_line_record_and_header`):
/// `solve` fixes at least 95 % of the epochs that `rnx2rtkp` fixes on the same files.
#[test]
fn solve_keeps_up_with_rtklib_on_corrupted_files() {
    let Some(t) = solve_ratio(0..6, false, true) else {
        return;
    };
    let rtk: usize = t.iter().map(|x| x.rtklib).sum();
    let both: usize = t.iter().map(|x| x.both).sum();
    assert!(rtk > 500, "rnx2rtkp solved only {rtk} epochs of 6 files");
    assert!(
        both as f64 >= 0.95 * rtk as f64,
        "gnssrx solved {both} of the {rtk} epochs that rnx2rtkp solved"
    );
}

/// A damaged observation value: `--strict` exits with code 2 naming file and line; without it
/// `solve` warns with the same text and counts the loss in the summary.
#[test]
fn strict_stops_and_default_skips() {
    let (Some((_, obs)), Some(nav)) = (
        read("rinex/gsi/07590920.05o"),
        shared_testdata("rinex/gsi/07590920.05n"),
    ) else {
        return;
    };
    let text = text_of_bytes(&obs).into_owned();
    let starts = line_starts(&text);
    // Third satellite record of the tenth epoch: one letter in its C1 value.
    let e10 = (0..starts.len())
        .filter(|&i| text[starts[i]..].starts_with(" 05  4  2"))
        .nth(9)
        .unwrap();
    let mut bad = obs.clone();
    bad[starts[e10 + 3] + 16 + 6] = b'm';
    let line = e10 + 3 + 1;
    let dir = std::env::temp_dir().join(format!("gnssrx_rinex_strict_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let o = dir.join("o.rnx");
    std::fs::write(&o, &bad).unwrap();
    let run = |strict: bool| {
        let mut c = Command::new(env!("CARGO_BIN_EXE_gnssrx"));
        c.arg("solve")
            .arg(&o)
            .arg(&nav)
            .arg("--json")
            .arg("--out")
            .arg(dir.join("out"));
        if strict {
            c.arg("--strict");
        }
        c.output().unwrap()
    };
    let s = run(true);
    let err = String::from_utf8_lossy(&s.stderr);
    assert_eq!(s.status.code(), Some(2), "{err}");
    let want = format!("{}:{line}: observation value", o.display());
    assert!(err.contains(&want), "{err}");
    let d = run(false);
    let warn = String::from_utf8_lossy(&d.stderr);
    assert_eq!(d.status.code(), Some(0), "{warn}");
    assert!(
        warn.contains(&want) && warn.contains("1 satellite record of the epoch skipped"),
        "{warn}"
    );
    let j: serde_json::Value = serde_json::from_slice(&d.stdout).unwrap();
    assert_eq!(j["epochs"], 120);
    assert_eq!(j["epochs_skipped"], 0);
    assert_eq!(j["satellite_records_skipped"], 1);
    assert_eq!(j["ephemerides_skipped"], 0);
    let _ = std::fs::remove_dir_all(&dir);
}

/// The measurement for the closing note: 60 seeded corrupted copies of the GSI rover file
/// (and 60 with the navigation file corrupted as well).
#[test]
#[ignore]
fn solve_ratio_vs_rtklib_60_files() {
    for corrupt_nav in [false, true] {
        let Some(t) = solve_ratio(100..160, corrupt_nav, false) else {
            return;
        };
        let rtk: usize = t.iter().map(|x| x.rtklib).sum();
        let both: usize = t.iter().map(|x| x.both).sum();
        let ours: usize = t.iter().map(|x| x.ours_total).sum();
        let failed = t.iter().filter(|x| x.error.is_some()).count();
        for (k, x) in t.iter().enumerate() {
            if (x.both as f64) < 0.95 * x.rtklib as f64 {
                println!(
                    "  seed {}: rnx2rtkp {} epochs, gnssrx {} ({} of them){}",
                    100 + k,
                    x.rtklib,
                    x.ours_total,
                    x.both,
                    x.error
                        .as_deref()
                        .map_or(String::new(), |e| format!(": {e}"))
                );
            }
        }
        let rtk_files = t.iter().filter(|x| x.rtklib > 0).count();
        let ours_files = t.iter().filter(|x| x.ours_total > 0).count();
        let worst = t
            .iter()
            .filter(|x| x.rtklib > 0)
            .map(|x| x.both as f64 / x.rtklib as f64)
            .fold(1.0, f64::min);
        println!(
            "nav corrupted: {corrupt_nav}; {} files; rnx2rtkp: {rtk} epochs ({:.1}/file, {rtk_files} files with a fix); \
             gnssrx: {ours} epochs ({:.1}/file, {ours_files} files with a fix, {failed} errors), \
             {both} of rnx2rtkp's epochs = {:.2} %; worst file {:.1} %",
            t.len(),
            rtk as f64 / t.len() as f64,
            ours as f64 / t.len() as f64,
            100.0 * both as f64 / rtk as f64,
            100.0 * worst
        );
    }
}
