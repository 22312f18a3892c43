//! Allan deviation against an independent implementation (allantools 2024.06, in
//! `../shared/testdata/allan/`), the noise-term fit against the true coefficients of that
//! synthetic IMU, and the `gnssrx allan` command on the same file.

mod cli_run;

use gnssrx::inertial::allan::{allan_deviation, fit_noise_terms, AllanCurve, Overlap};
use gnssrx::testkit::shared_testdata;
use serde_json::Value;
use std::path::Path;

/// The definition is exact: only floating-point summation order differs.
const MAX_REL_ERR: f64 = 1e-9;
/// Random walk within 5 % of the truth (shared data README).
const MAX_N_REL_ERR: f64 = 0.05;

fn columns(path: &Path) -> (Vec<f64>, Vec<f64>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    assert_eq!(
        lines.next().unwrap().trim(),
        "t_s,gyro_z_rad_s,accel_x_m_s2"
    );
    let (mut g, mut a) = (Vec::new(), Vec::new());
    for l in lines.filter(|l| !l.trim().is_empty()) {
        let v: Vec<f64> = l.split(',').map(|f| f.trim().parse().unwrap()).collect();
        g.push(v[1]);
        a.push(v[2]);
    }
    (g, a)
}

fn f64s(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

fn compare(name: &str, curve: &AllanCurve, reference: &Value) -> f64 {
    let tau = f64s(&reference["tau_s"]);
    let dev = f64s(&reference["dev"]);
    let n_pairs = f64s(&reference["n_pairs"]);
    assert_eq!(curve.tau_s.len(), tau.len(), "{name}: tau count");
    let mut worst: f64 = 0.0;
    for k in 0..tau.len() {
        assert!(
            (curve.tau_s[k] - tau[k]).abs() <= 1e-12 * tau[k],
            "{name}: tau {} vs {}",
            curve.tau_s[k],
            tau[k]
        );
        assert_eq!(
            curve.n_pairs[k] as f64, n_pairs[k],
            "{name}: n at tau {}",
            tau[k]
        );
        let rel = (curve.dev[k] / dev[k] - 1.0).abs();
        assert!(
            rel < MAX_REL_ERR,
            "{name}: tau {} dev {} vs {} ({rel:e})",
            tau[k],
            curve.dev[k],
            dev[k]
        );
        worst = worst.max(rel);
    }
    worst
}

#[test]
fn oadev_and_adev_match_allantools_and_the_fit_recovers_the_noise_terms() {
    let Some(csv) = shared_testdata("allan/imu_static_50hz.csv") else {
        return;
    };
    let Some(json) = shared_testdata("allan/allan_reference.json") else {
        return;
    };
    let reference: Value = serde_json::from_str(&std::fs::read_to_string(json).unwrap()).unwrap();
    let (gyro, accel) = columns(&csv);
    assert_eq!(gyro.len(), 100_000);
    let started = std::time::Instant::now();
    let mut curves = Vec::new();
    let mut worst: f64 = 0.0;
    for (name, data) in [("gyro_z", &gyro), ("accel_x", &accel)] {
        for (key, overlap) in [
            ("oadev", Overlap::Overlapping),
            ("adev", Overlap::NonOverlapping),
        ] {
            let c = allan_deviation(data, 50.0, overlap).unwrap();
            worst = worst.max(compare(&format!("{name} {key}"), &c, &reference[name][key]));
            if overlap == Overlap::Overlapping {
                curves.push(c);
            }
        }
    }
    let elapsed = started.elapsed();
    eprintln!("4 curves of 100000 samples in {elapsed:?}; max relative error {worst:e}");

    let truth = &reference["true_coefficients"];
    let gyro_fit = fit_noise_terms(&curves[0]);
    let accel_fit = fit_noise_terms(&curves[1]);
    eprintln!("gyro fit: {gyro_fit:#?}\naccel fit: {accel_fit:#?}");
    for (name, fit, key) in [
        ("gyro_z", &gyro_fit, "arw_rad_per_sqrt_s"),
        ("accel_x", &accel_fit, "vrw_m_per_s_per_sqrt_s"),
    ] {
        let want = truth[name][key].as_f64().unwrap();
        let n = fit.random_walk.as_ref().expect("random walk line");
        let rel = (n.coefficient / want - 1.0).abs();
        eprintln!(
            "{name}: N = {:e} (true {want:e}, {:.2} %) over tau {:?} s",
            n.coefficient,
            100.0 * rel,
            n.tau_range_s
        );
        assert!(rel < MAX_N_REL_ERR, "{name}: N {} vs {want}", n.coefficient);
        assert!(n.slope_matched && n.tau_range_s[0] < 1.0 && n.tau_range_s[1] > 1.0);
        // The interval, from thousands of degrees of freedom, is tight and holds the truth.
        assert!(n.interval[0] <= n.coefficient && n.coefficient <= n.interval[1]);
    }
    // Rate random walk of the gyro: the truth must lie in the 95 % interval the edf gives.
    let k_true = truth["gyro_z"]["rrw_rad_per_s_per_sqrt_s"]
        .as_f64()
        .unwrap();
    let k = gyro_fit
        .rate_random_walk
        .as_ref()
        .expect("rate random walk line");
    eprintln!(
        "gyro_z: K = {:e} (true {k_true:e}), 95 % interval {:?} from edf {:.2} over tau {:?} s",
        k.coefficient, k.interval, k.edf, k.tau_range_s
    );
    assert!(k.interval[0] <= k_true && k_true <= k.interval[1], "{k:?}");
    assert!(
        k.tau_range_s[0] > 100.0,
        "K read from the long-tau end: {k:?}"
    );
    // Bias instability: the gyro has none, so its floor is where N and K meet (the long-tau
    // end); the accelerometer's Gauss-Markov bias makes a floor before its 60 s bump.
    let b = accel_fit.bias_instability.as_ref().unwrap();
    eprintln!(
        "accel_x: B = {:e} at tau {} s; gyro_z: B = {:e} at {} s",
        b.value,
        b.tau_s,
        gyro_fit.bias_instability.as_ref().unwrap().value,
        gyro_fit.bias_instability.as_ref().unwrap().tau_s
    );
    assert!(!b.at_last_tau && b.tau_s < 60.0, "{b:?}");
}

/// `gnssrx allan` on the reference file: the JSON curves match allantools, the plot is a PNG,
/// the grade is a valid `[receiver.imu.errors]` table carrying the fitted N and B.
#[test]
fn allan_command_prints_json_plots_and_writes_a_grade() {
    let Some(csv) = shared_testdata("allan/imu_static_50hz.csv") else {
        return;
    };
    let Some(json) = shared_testdata("allan/allan_reference.json") else {
        return;
    };
    let reference: Value = serde_json::from_str(&std::fs::read_to_string(json).unwrap()).unwrap();
    let dir = std::env::temp_dir().join("gnssrx_allan_cli");
    std::fs::create_dir_all(&dir).unwrap();
    let png = dir.join("allan.png");
    let grade = dir.join("grade.toml");
    let _ = std::fs::remove_file(&png);
    let _ = std::fs::remove_file(&grade);
    let started = std::time::Instant::now();
    let args: Vec<std::ffi::OsString> = vec![
        "allan".into(),
        csv.clone().into(),
        "--json".into(),
        "--plot".into(),
        png.clone().into(),
        "--grade-out".into(),
        grade.clone().into(),
    ];
    let out = cli_run::gnssrx_json(args);
    eprintln!("gnssrx allan: {:?}", started.elapsed());
    assert_eq!(out["rate_hz"].as_f64().unwrap(), 50.0);
    let cols = out["columns"].as_array().unwrap();
    assert_eq!(cols.len(), 2);
    for (c, name) in cols.iter().zip(["gyro_z", "accel_x"]) {
        let unit = if name == "gyro_z" { "rad_s" } else { "m_s2" };
        assert_eq!(c["name"].as_str().unwrap(), format!("{name}_{unit}"));
        let want = f64s(&reference[name]["oadev"]["dev"]);
        let got = f64s(&c["oadev"]);
        assert_eq!(got.len(), want.len());
        for (g, w) in got.iter().zip(&want) {
            assert!((g / w - 1.0).abs() < MAX_REL_ERR, "{name}: {g} vs {w}");
        }
        assert!(c["fit"]["random_walk"]["coefficient"].as_f64().unwrap() > 0.0);
    }
    let bytes = std::fs::read(&png).unwrap();
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
    #[derive(serde::Deserialize)]
    struct Doc {
        receiver: Rx,
    }
    #[derive(serde::Deserialize)]
    struct Rx {
        imu: Imu,
    }
    #[derive(serde::Deserialize)]
    #[serde(deny_unknown_fields)]
    struct Imu {
        errors: gnssrx::inertial::imu::ImuErrorConfig,
    }
    let doc: Doc = toml::from_str(&std::fs::read_to_string(&grade).unwrap()).unwrap();
    let e = doc.receiver.imu.errors;
    e.validate().unwrap();
    let n_gyro = cols[0]["fit"]["random_walk"]["coefficient"]
        .as_f64()
        .unwrap();
    let b_accel = cols[1]["fit"]["bias_instability"]["value"]
        .as_f64()
        .unwrap();
    assert!((e.gyro_arw_deg_rt_h / (n_gyro.to_degrees() * 60.0) - 1.0).abs() < 1e-12);
    assert!((e.accel_bias_instability_ug / (b_accel / 9.806_65e-6) - 1.0).abs() < 1e-12);
    // ARW 3e-4 rad/sqrt(s) = 1.03 deg/sqrt(h); VRW 1e-3 m/s/sqrt(s) = 0.06 m/s/sqrt(h).
    assert!(
        (e.gyro_arw_deg_rt_h - 1.031).abs() < 0.06,
        "{}",
        e.gyro_arw_deg_rt_h
    );
    assert!(
        (e.accel_vrw_m_s_rt_h - 0.06).abs() < 0.003,
        "{}",
        e.accel_vrw_m_s_rt_h
    );
}

/// Bad input: the error names the file, the line and the column; exit code 2.
#[test]
fn allan_command_errors_name_file_line_and_column() {
    let dir = std::env::temp_dir().join("gnssrx_allan_cli_bad");
    std::fs::create_dir_all(&dir).unwrap();
    let run = |name: &str, text: &str, extra: &[&str]| -> String {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        let o = std::process::Command::new(env!("CARGO_BIN_EXE_gnssrx"))
            .arg("allan")
            .arg(&p)
            .args(extra)
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(2), "{name}");
        String::from_utf8_lossy(&o.stderr).into_owned()
    };
    let e = run("nan.csv", "t_s,gyro_x\n0,1\n0.1,x\n0.2,3\n", &[]);
    assert!(e.contains("nan.csv, line 3, column `gyro_x`"), "{e}");
    let e = run("gap.csv", "t_s,gyro_x\n0,1\n0.1,2\n0.5,3\n", &[]);
    assert!(
        e.contains("gap.csv, line 4, column `t_s`") && e.contains("gap"),
        "{e}"
    );
    let e = run(
        "cols.csv",
        "t_s,gyro_x\n0,1\n0.1,2\n",
        &["--columns", "gyro_y"],
    );
    assert!(
        e.contains("cols.csv, line 1") && e.contains("`gyro_y`"),
        "{e}"
    );
    let e = run("norate.csv", "a,b\n1,2\n3,4\n5,6\n", &[]);
    assert!(
        e.contains("norate.csv, line 1") && e.contains("--rate-hz"),
        "{e}"
    );
}
